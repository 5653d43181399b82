//! The physical extensions of the diagnosis stage (issue 8), each against physics: the
//! limit where it vanishes, a closed form or a conservation law, and the direction of
//! its effect stated in the model notes; and the grooved (vented) roller, against the
//! same kind of limits.

use webtraction::physics::groove::{GrooveModel, VENTING_TOLERANCE};
use webtraction::physics::params::{GT_CUTOFF, GT_F52_COEFFICIENT, GT_F52_EXPONENT};
use webtraction::physics::system::{p_index, w_index};
use webtraction::physics::{
    Air, Case, Extensions, FrictionLoad, GreenwoodTripp, GroovePressure, Grooves, Parabolic,
    Simulator, SolveError, SpeedPoint, TensionRule, TestPoint, Venting,
};

use crate::common::*;

const TE: f64 = 175.0;

fn point(speed: f64) -> TestPoint {
    TestPoint {
        speed,
        exit_tension: TE,
        measured_mu: None,
    }
}

fn predict(case: Case, speeds: &[f64]) -> Vec<SpeedPoint> {
    let mut sim = Simulator::new(case, TensionRule::ExitHeld(TE)).unwrap();
    speeds
        .iter()
        .map(|&v| sim.solve_test_point(&point(v)).unwrap())
        .collect()
}

fn with(mut case: Case, ext: Extensions) -> Case {
    case.extensions = ext;
    case
}

/// Web 1 (272 µm paper, μ0 0.33) with its Table 4 contact parameters.
fn web1() -> Case {
    let mut c = table1_case(0, 9.5e-6, 20e3);
    c.mu0 = 0.33;
    c
}

#[test]
fn entry_tension_is_the_capstan_law_at_rest_and_conserves_the_tension_rise() {
    let ext = Extensions {
        entry_tension: true,
        ..Default::default()
    };
    let case = with(web1(), ext);
    let theta = case.roller.wrap_angle;
    let r = case.roller.radius;
    let mu0 = case.mu0;
    let mut sim = Simulator::new(case, TensionRule::ExitHeld(TE)).unwrap();
    // At rest the asperities carry the whole belt-wrap load: the tester reads μ0 and the
    // tension follows the classical capstan law T = Te e^{−μ0 (x_D − x)/R}.
    let p0 = sim.solve_test_point(&point(0.0)).unwrap();
    assert!((p0.mu_tester / mu0 - 1.0).abs() < 2e-3, "{}", p0.mu_tester);
    let g = &sim.model.grid;
    let mut worst = 0.0f64;
    for i in 0..g.n {
        let x = g.x[i];
        if x > g.x_entry + 5e-3 && x < g.x_exit - 5e-3 {
            let capstan = TE * (-mu0 * (g.x_exit - x) / r).exp();
            worst = worst.max((p0.profiles.tension[i] / capstan - 1.0).abs());
        }
    }
    eprintln!("entry-tension at rest: mu_tester {:.5}, largest departure from the capstan law {worst:.2e}", p0.mu_tester);
    assert!(worst < 2e-3, "capstan law off by {worst}");
    // At speed: the tension rise is the friction of the contact force, Te − Ti = μ0 Fc
    // (to the discrete quadrature), and the entry tension is where the film forms.
    let p = sim.solve_test_point(&point(2.54)).unwrap();
    let ti = p.profiles.tension[0];
    let rise = TE - ti;
    assert!(
        (rise / (mu0 * p.contact_force) - 1.0).abs() < 5e-3,
        "rise {rise} vs mu0 Fc {}",
        mu0 * p.contact_force
    );
    assert!((p.mu_tester - (TE / ti).ln() / theta).abs() < 1e-12);
}

#[test]
fn entry_tension_lowers_traction_where_the_film_forms_at_the_entry() {
    // The film is set near the entry, at Ti < Ta: it is thicker, and traction is lower
    // than the paper's model predicts (bias +), most for high-μ0 webs at low speed.
    let speeds = [0.25, 0.51, 2.54, 5.08];
    let base = predict(web1(), &speeds);
    let ext = predict(
        with(
            web1(),
            Extensions {
                entry_tension: true,
                ..Default::default()
            },
        ),
        &speeds,
    );
    for (b, e) in base.iter().zip(&ext) {
        eprintln!(
            "V {:.2}: baseline mu {:.4}, entry-tension {:.4} ({:+.1} %)",
            b.speed,
            b.mu_tester,
            e.mu_tester,
            100.0 * (e.mu_tester / b.mu_tester - 1.0)
        );
        assert!(e.mu_tester < b.mu_tester, "V = {}", b.speed);
    }
    // No contact, no friction, no tension change: far above lift-off both models agree.
    let high = predict(
        with(
            table1_case(7, 2e-6, 40e3),
            Extensions {
                entry_tension: true,
                ..Default::default()
            },
        ),
        &[5.0],
    );
    assert!(
        high[0].mu_tester < 1e-6
            && high[0]
                .profiles
                .tension
                .iter()
                .all(|&t| (t - TE).abs() < 1e-6)
    );
}

#[test]
fn friction_load_is_the_baseline_at_n_1_and_the_power_law_at_rest() {
    let tref = 103.0;
    let mut case = table1_case(4, 4e-6, 22.5e3);
    let speeds = [0.0, 0.28, 0.51];
    let base = predict(case.clone(), &speeds);
    case.extensions.friction_load = Some(FrictionLoad::try_new(1.0, tref).unwrap());
    let same = predict(case.clone(), &speeds);
    for (a, b) in base.iter().zip(&same) {
        assert!((a.mu_tester - b.mu_tester).abs() < 1e-12);
    }
    // At rest the tester reads μ0 (Ta/Tref)^(n − 1) at the fixed point of eq. 10.
    let n = 0.8;
    case.extensions.friction_load = Some(FrictionLoad::try_new(n, tref).unwrap());
    let p = predict(case.clone(), &[0.0]).remove(0);
    let theta = case.roller.wrap_angle;
    let ta = 0.5 * TE * (1.0 + (-p.mu_tester * theta).exp());
    let expected = case.mu0 * (ta / tref).powf(n - 1.0);
    eprintln!(
        "friction-load n = {n}: mu at rest {:.5} (mu0 {:.3}, Ta {ta:.1} N/m, closed form {expected:.5})",
        p.mu_tester, case.mu0
    );
    assert!((p.mu_tester / expected - 1.0).abs() < 2e-3);
    assert!(p.mu_tester < case.mu0, "n < 1 and Ta > Tref lower mu");
}

/// Mid-wrap clearance (m) of a smooth web at speed, no contact: the air film alone.
/// Solved to a tight Newton tolerance, so that discrete balances hold to roundoff.
fn film(case: &Case, speed: f64) -> (f64, SpeedPoint, Simulator) {
    let mut sim = Simulator::new(case.clone(), TensionRule::Fixed(TE)).unwrap();
    sim.model.newton.step_tolerance = 1e-12;
    let p = sim.solve(speed).unwrap();
    assert_eq!(p.contact_fraction, 0.0);
    (p.mid_wrap_clearance, p, sim)
}

fn smooth_fig2() -> Case {
    let mut c = fig2_case(50e-6);
    c.contact = Parabolic::try_new(0.3e-6, 10e6).unwrap().into();
    c
}

/// Discrete mass balance: (entry face flux − exit face flux, the air lost through the
/// sinks, the entry flux).
fn mass_balance(sim: &Simulator, p: &SpeedPoint) -> (f64, f64, f64) {
    let m = &sim.model;
    let n = m.grid.n;
    let mut x = vec![0.0; 2 * n];
    for i in 0..n {
        x[p_index(i)] = p.profiles.air_pressure[i] / m.case.air.ambient_pressure;
        x[w_index(i)] = p.profiles.displacement[i] / 1e-6;
    }
    let g = m.face_fluxes(p.speed, &x);
    let sinks: f64 = m.sink_fluxes(&x).iter().sum();
    (g[0] - g[n - 2], sinks, g[0])
}

#[test]
fn side_leakage_vanishes_on_wide_webs_conserves_mass_and_lowers_the_film_on_narrow_ones() {
    let base = smooth_fig2();
    let (h0, ..) = film(&base, 2.0);
    let leak = |w: f64| {
        let mut c = base.clone();
        c.web.width = w;
        c.extensions.side_leakage = true;
        c
    };
    let (h_wide, ..) = film(&leak(1e4), 2.0);
    assert!((h_wide / h0 - 1.0).abs() < 1e-8, "{h_wide} vs {h0}");
    let (h_narrow, p, sim) = film(&leak(0.025), 2.0);
    let (net, sinks, inflow) = mass_balance(&sim, &p);
    eprintln!(
        "side leakage, 25 mm web at 2 m/s: mid-wrap gap {:.3} um (0.75 m web {:.3}); flux in {inflow:.4e}, in - out {net:.4e}, through the sides {sinks:.4e}",
        h_narrow * 1e6,
        h0 * 1e6
    );
    // Air leaves over the wrap and is drawn in where the exit region is sub-ambient;
    // the balance holds to roundoff of the entry flux.
    assert!(
        (net - sinks).abs() < 1e-9 * inflow.abs(),
        "{net} vs {sinks}"
    );
    // Squeeze-film estimate of the model notes: h = h0 (1 + S)^(−1/2),
    // S = 2 T θ h0²/(μa V W²): the same size of reduction (within a factor of 2).
    let (mu_a, theta) = (1.81e-5, std::f64::consts::FRAC_PI_2);
    let s = 2.0 * TE * theta * h0 * h0 / (mu_a * 2.0 * 0.025 * 0.025);
    let estimate = 1.0 - (1.0 + s).powf(-0.5);
    let model = 1.0 - h_narrow / h0;
    eprintln!("  relative gap reduction: model {model:.3}, squeeze-film estimate {estimate:.3}");
    assert!(model > 0.5 * estimate && model < 2.0 * estimate);
    // Less air support, more traction: a narrow web keeps traction to higher speed.
    let rough = |w: f64, on: bool| {
        let mut c = table1_case(4, 4e-6, 22.5e3);
        c.web.width = w;
        c.extensions.side_leakage = on;
        predict(c, &[0.51]).remove(0).mu_tester
    };
    assert!(rough(0.025, true) > rough(0.025, false) + 0.005);
}

#[test]
fn permeability_vanishes_at_k_0_conserves_mass_and_keeps_traction_to_higher_speed() {
    let base = smooth_fig2();
    let (h0, ..) = film(&base, 2.0);
    let porous = |k: f64| {
        let mut c = base.clone();
        c.extensions.permeability = Some(k);
        c
    };
    let (h_zero, ..) = film(&porous(0.0), 2.0);
    assert_eq!(h_zero, h0);
    // k/c = 10^-14 m for the 10 µm web.
    let (h_k, p, sim) = film(&porous(1e-19), 2.0);
    let (net, sinks, inflow) = mass_balance(&sim, &p);
    eprintln!(
        "permeability 1e-19 m^2 at 2 m/s: mid-wrap gap {:.3} um (film {:.3}); flux in {inflow:.4e}, in - out {net:.4e}, through the web {sinks:.4e}",
        h_k * 1e6,
        h0 * 1e6
    );
    assert!(h_k < h0);
    // 1.4 % of the inflow leaves through the web, accounted for to 10^-6 of the inflow
    // (the Newton iteration stops at its roundoff floor here, residual p.residual_norm).
    assert!(
        sinks > 0.01 * inflow && (net - sinks).abs() < 1e-5 * inflow,
        "{net} vs {sinks} (residual {:e})",
        p.residual_norm
    );
    // On the 272 µm paper web 1 (k/c = 3.7·10^-12 m) traction persists to higher speed.
    let mu = |k: Option<f64>| {
        let mut c = web1();
        c.extensions.permeability = k;
        predict(c, &[2.54]).remove(0).mu_tester
    };
    assert!(mu(Some(1e-15)) > mu(None) + 0.005);
}

#[test]
fn air_from_logged_conditions_follows_sutherland_and_kinetic_theory() {
    let a0 = Air::from_conditions(0.0, 101_325.0).unwrap();
    assert!((a0.viscosity - 1.716e-5).abs() < 1e-12);
    let a15 = Air::from_conditions(15.0, 101_325.0).unwrap();
    let a35 = Air::from_conditions(35.0, 101_325.0).unwrap();
    eprintln!(
        "mean free path {:.2} nm at 15 C, {:.2} nm at 35 C; viscosity {:.4e}, {:.4e} Pa s",
        a15.mean_free_path * 1e9,
        a35.mean_free_path * 1e9,
        a15.viscosity,
        a35.viscosity
    );
    assert!((a15.mean_free_path * 1e9 - 63.7).abs() < 0.2);
    assert!((a35.mean_free_path * 1e9 - 69.3).abs() < 0.2);
    assert!(Air::from_conditions(-300.0, 101_325.0).is_err());
    // The film scales as the foil bearing's μa^(2/3): 15 → 35 °C thickens it by ≈ 3.5 %.
    let gap = |air: Air| {
        let mut c = smooth_fig2();
        c.air = air;
        film(&c, 3.0).0
    };
    let ratio = gap(a35) / gap(a15);
    let foil = (a35.viscosity / a15.viscosity).powf(2.0 / 3.0);
    eprintln!("  film 35 C / 15 C: {ratio:.4} (foil-bearing mu^(2/3): {foil:.4})");
    assert!((ratio / foil - 1.0).abs() < 0.01);
}

#[test]
fn greenwood_tripp_fit_matches_its_integral_and_carries_the_wrap_load_at_rest() {
    // F5/2(H) = (2π)^(−1/2) ∫_H^∞ (s − H)^(5/2) e^(−s²/2) ds against the fit.
    let f52 = |h: f64| {
        let (m, top) = (20_000, h + 12.0);
        let ds = (top - h) / m as f64;
        (0..m)
            .map(|k| {
                let s = h + (k as f64 + 0.5) * ds;
                (s - h).powf(2.5) * (-0.5 * s * s).exp() * ds
            })
            .sum::<f64>()
            / (2.0 * std::f64::consts::PI).sqrt()
    };
    // The fit is within 12 % over the separations that carry load (H ≤ 2); towards its
    // cut-off at H = 4 it falls below the Gaussian tail (by 4x at H = 3, where the
    // pressure is already 10^-4 of K).
    for h in [0.0, 1.0, 2.0, 3.0] {
        let fit = GT_F52_COEFFICIENT * (GT_CUTOFF - h).powf(GT_F52_EXPONENT);
        let exact = f52(h);
        eprintln!("F5/2({h}): fit {fit:.4e}, integral {exact:.4e}");
        if h <= 2.0 {
            assert!((fit / exact - 1.0).abs() < 0.12, "H = {h}");
        } else {
            assert!(fit < exact && fit > 0.1 * exact, "H = {h}");
        }
    }
    let mut case = table1_case(4, 4e-6, 22.5e3);
    case.contact = GreenwoodTripp::try_new(2e5, 0.8e-6).unwrap().into();
    let r = case.roller.radius;
    let mut sim = Simulator::new(case, TensionRule::Fixed(147.0)).unwrap();
    let q = sim.quiescent(147.0).unwrap().clone();
    let g = &sim.model.grid;
    let pc_mid = g.interpolate(&q.contact_pressure, g.x_mid());
    assert!((pc_mid / (147.0 / r) - 1.0).abs() < 1e-6);
    let p0 = sim.solve(0.0).unwrap();
    assert!((p0.mu_ratio - 1.0).abs() < 1e-3);
}

/// Speeds (m/s) where μ/μ0 falls through 0.3 and 0.01, by interpolation in log V.
fn loss_band(case: Case) -> (f64, f64) {
    let speeds = log_speeds(0.02, 20.0, 60);
    let mu0 = case.mu0;
    let p = predict(case, &speeds);
    let cross = |level: f64| {
        (1..p.len())
            .find(|&k| p[k - 1].mu_tester >= level * mu0 && p[k].mu_tester < level * mu0)
            .map(|k| {
                let (a, b) = (p[k - 1].mu_tester / mu0, p[k].mu_tester / mu0);
                let t = (a - level) / (a - b);
                (speeds[k - 1].ln() + t * (speeds[k].ln() - speeds[k - 1].ln())).exp()
            })
            .unwrap()
    };
    (cross(0.3), cross(0.01))
}

#[test]
fn greenwood_tripp_spreads_the_traction_loss_over_a_wider_band_of_speed() {
    // The parabolic law cuts off sharply at h = α: the last 30 % of the traction go
    // within a factor 1.7 in speed. The Gaussian summit heights of Greenwood–Tripp leave
    // a tail of contacts that lift off gradually.
    let parabolic = loss_band(table1_case(4, 4e-6, 22.5e3));
    let mut case = table1_case(4, 4e-6, 22.5e3);
    case.contact = GreenwoodTripp::try_new(2e4, 1.5e-6).unwrap().into();
    let gt = loss_band(case);
    eprintln!(
        "mu/mu0 from 0.3 to 0.01: parabolic {:.3} -> {:.3} m/s ({:.1}x), Greenwood-Tripp {:.3} -> {:.3} m/s ({:.1}x)",
        parabolic.0,
        parabolic.1,
        parabolic.1 / parabolic.0,
        gt.0,
        gt.1,
        gt.1 / gt.0
    );
    assert!(gt.1 / gt.0 > 1.5 * (parabolic.1 / parabolic.0));
}

#[test]
fn inertia_vanishes_without_mass_and_is_the_centrifugal_capstan_without_air() {
    // Massless web: identical to the baseline.
    let mut fig2 = fig2_case(50e-6);
    let base = predict(fig2.clone(), &[0.5, 0.8]);
    fig2.extensions.inertia = true;
    let same = predict(fig2, &[0.5, 0.8]);
    for (a, b) in base.iter().zip(&same) {
        assert!((a.mu_tester - b.mu_tester).abs() < 1e-12);
    }
    // Without air (no film can form) the asperities carry (T − ρV²)/R: the web's own
    // friction is μ0 and the tester reads ln(Te/Ti)/θ with
    // (Te − ρV²)/(Ti − ρV²) = e^{μ0 θ}.
    let mut heavy = web1();
    heavy.air = Air::try_new(1e-12, 0.0635e-6, 101_325.0).unwrap();
    heavy.extensions.inertia = true;
    let rho = heavy.web.areal_mass();
    let (mu0, theta) = (heavy.mu0, heavy.roller.wrap_angle);
    let v = 10.0;
    let p = predict(heavy, &[v]).remove(0);
    let c = rho * v * v;
    let ti = c + (TE - c) * (-mu0 * theta).exp();
    let expected = (TE / ti).ln() / theta;
    eprintln!(
        "inertia, web 1 at {v} m/s without air: rho V^2 = {c:.1} N/m, tester reads {:.4} (closed form {expected:.4}, mu0 {mu0})",
        p.mu_tester
    );
    assert!((p.mu / mu0 - 1.0).abs() < 2e-3, "web friction {}", p.mu);
    assert!((p.mu_tester / expected - 1.0).abs() < 2e-3);
}

// --- Grooved (vented) rollers ---------------------------------------------------------

/// `case` on a roller with grooves of pitch P, width g and depth d (m).
fn grooved(mut case: Case, pitch: f64, width: f64, depth: f64, venting: Venting) -> Case {
    let grooves = Grooves::try_new(pitch, width, depth).unwrap();
    case.roller = case.roller.with_grooves(grooves.with_venting(venting));
    case
}

/// Web 5 (183 µm PET) with its Table 4 contact parameters.
fn web5() -> Case {
    table1_case(4, 4e-6, 22.5e3)
}

fn branch(case: &Case) -> GroovePressure {
    GrooveModel::of(case).unwrap().branch
}

/// max |p_g − Patm| / max (p − Patm) over the domain at the simulator's last state.
fn groove_to_land_pressure(sim: &Simulator) -> f64 {
    let m = &sim.model;
    let x = &sim.state().unwrap().x;
    let patm = m.case.air.ambient_pressure;
    let pg = m.groove_pressure(x).unwrap();
    let lay = m.layout();
    let groove = pg.iter().map(|p| (p - patm).abs()).fold(0.0, f64::max);
    let land = (0..m.grid.n)
        .map(|i| (x[lay.p(i)] - 1.0) * patm)
        .fold(0.0, f64::max);
    groove / land
}

#[test]
fn vanishing_grooves_reproduce_the_nonvented_roller() {
    // g → 0 at a fixed pitch: the land fraction goes to 1 and the groove, whose capacity
    // goes to 0, fills to the land pressure, so the sink vanishes. The criterion must
    // solve the groove pressure there (ideal venting would leave the sink 12 A p/P²).
    let speeds = [0.1, 0.3, 0.5, 0.8, 1.2, 3.0];
    let smooth = predict(web5(), &speeds);
    let mut last = (f64::INFINITY, f64::INFINITY);
    for fraction in [1e-2, 1e-4, 1e-6, 1e-9] {
        let case = grooved(web5(), 2e-3, fraction * 2e-3, 0.1e-3, Venting::Auto);
        assert_eq!(branch(&case), GroovePressure::Solved);
        let pts = predict(case, &speeds);
        let (mut dmu, mut dh) = (0.0f64, 0.0f64);
        for (a, b) in smooth.iter().zip(&pts) {
            dmu = dmu.max((a.mu_tester - b.mu_tester).abs() / 0.18);
            dh = dh.max((a.min_clearance - b.min_clearance).abs());
        }
        eprintln!(
            "grooves g/P = {fraction:e}: largest change of mu/mu0 {dmu:.2e}, of h_min {:.2e} um",
            dh * 1e6
        );
        last = (dmu, dh);
    }
    // The difference falls in proportion to g/P, down to the solver's own tolerance
    // (1e-6 in scaled units: 1e-12 m on w, 0.1 Pa on p).
    assert!(last.0 < 1e-8 && last.1 < 1e-12, "{last:?}");
}

#[test]
fn land_film_follows_the_squeeze_film_estimate_with_the_land_width() {
    // A smooth web, ideal venting: the land film leaks sideways to ambient over half a
    // land, as a web of width ℓ does by side leakage. The squeeze-film estimate with
    // W → ℓ and the lands carrying T/(R φ): h = h₀ (1 + S)^(−1/2),
    // S = 2 (T/φ) θ h₀²/(μa V ℓ²).
    let base = smooth_fig2();
    let v = 2.0;
    let (h0, ..) = film(&base, v);
    let (mu_a, theta) = (1.81e-5, std::f64::consts::FRAC_PI_2);
    let mut previous = 0.0;
    for land in [50e-3, 25e-3, 10e-3] {
        let g = 0.1e-3;
        let case = grooved(base.clone(), land + g, g, 0.5e-3, Venting::Ideal);
        let phi = land / (land + g);
        let (h, ..) = film(&case, v);
        let s = 2.0 * TE / phi * theta * h0 * h0 / (mu_a * v * land * land);
        let estimate = 1.0 - (1.0 + s).powf(-0.5);
        let model = 1.0 - h / h0;
        eprintln!(
            "lands {:.0} mm at {v} m/s: mid-wrap gap {:.3} um (nonvented {:.3}), reduction {model:.3}, squeeze-film estimate {estimate:.3}",
            land * 1e3,
            h * 1e6,
            h0 * 1e6
        );
        assert!(model > 0.5 * estimate && model < 2.0 * estimate);
        assert!(model > previous, "narrower lands vent more");
        previous = model;
    }
}

#[test]
fn narrow_ideally_vented_lands_keep_mu_at_mu0_while_they_touch() {
    // As ℓ → 0 (at a fixed land fraction φ = 1/4, grooves three lands wide) the land sink
    // 12 A (p − Patm)/ℓ² holds the land film at ambient: no air carries the web, the
    // lands' asperities carry T/(R φ) (12.6 kPa, below β: the lands touch without being
    // crushed) and μ = μ0 at any speed, while the nonvented roller has lost its traction.
    let speeds = [0.5, 2.0, 5.0, 10.0];
    let smooth = predict(web5(), &[5.0]).remove(0);
    assert!(smooth.mu_tester < 0.01 * 0.18);
    let mut previous = f64::INFINITY;
    for land in [1e-3, 0.3e-3, 0.1e-3] {
        let case = grooved(web5(), 4.0 * land, 3.0 * land, 0.5e-3, Venting::Ideal);
        let mu0 = case.mu0;
        let pts = predict(case, &speeds);
        let ratios: Vec<f64> = pts.iter().map(|p| p.mu_tester / mu0).collect();
        let worst = ratios.iter().map(|r| (r - 1.0).abs()).fold(0.0, f64::max);
        let touching = pts.iter().map(|p| p.contact_fraction).fold(1.0, f64::min);
        eprintln!(
            "lands {:.1} mm (phi 1/4), ideal venting: mu/mu0 {ratios:.5?} at {speeds:?} m/s, least wrap fraction in contact {touching:.3}",
            land * 1e3
        );
        assert!(worst < previous, "narrower lands hold μ closer to μ0");
        previous = worst;
        assert!(touching > 0.99, "the lands touch");
    }
    // μm(0) itself is μ0 to 1.5e-4 (the membrane slope at the supports).
    assert!(previous < 1e-3, "{previous}");
}

#[test]
fn grooved_roller_is_grid_and_domain_independent() {
    // As the baseline's test: 50 → 25 µm finest spacing, free spans +50 %; for an ideally
    // vented and a solved groove (whose pressure is held at ambient at the domain ends).
    let speeds = [0.5, 1.5, 3.0, 6.0];
    for (depth, expect) in [
        (0.5e-3, GroovePressure::Ideal),
        (0.1e-3, GroovePressure::Solved),
    ] {
        let [base, fine, long] = grid_and_span_mu(
            |numerics| {
                let case = Case {
                    numerics,
                    ..grooved(web5(), 4e-3, 1e-3, depth, Venting::Auto)
                };
                assert_eq!(branch(&case), expect);
                case
            },
            &speeds,
        );
        for k in 0..speeds.len() {
            let (dg, ds) = ((fine[k] - base[k]).abs(), (long[k] - base[k]).abs());
            eprintln!(
                "grooves d {:.1} mm ({expect:?}), V = {}: mu {:.5}, grid change {dg:.2e}, span change {ds:.2e}",
                depth * 1e3,
                speeds[k],
                base[k]
            );
            assert!(dg < 0.005, "50 -> 25 um changes mu by {dg}");
            assert!(ds < 0.002, "spans +50 % change mu by {ds}");
        }
    }
}

#[test]
fn traction_falls_monotonically_as_the_lands_widen() {
    // Fixed grooves (1 mm wide, 0.5 mm deep), lands from 0.25 to 16 mm: wider lands hold
    // more air, so μ falls at every speed, towards the nonvented roller; in each branch.
    let speeds = [1.0, 3.0, 6.0];
    let smooth = predict(web5(), &speeds);
    for venting in [Venting::Solved, Venting::Ideal] {
        let mut previous: Option<Vec<f64>> = None;
        for land in [0.25e-3, 0.5e-3, 1e-3, 2e-3, 4e-3, 8e-3, 16e-3] {
            let case = grooved(web5(), land + 1e-3, 1e-3, 0.5e-3, venting);
            let mu: Vec<f64> = predict(case, &speeds).iter().map(|p| p.mu_tester).collect();
            eprintln!("{venting:?}, lands {:5.2} mm: mu {mu:.4?}", land * 1e3);
            if let Some(prev) = &previous {
                for k in 0..speeds.len() {
                    assert!(
                        mu[k] <= prev[k] + 1e-6,
                        "V = {}: {} after {}",
                        speeds[k],
                        mu[k],
                        prev[k]
                    );
                }
            }
            for k in 0..speeds.len() {
                assert!(mu[k] >= smooth[k].mu_tester - 1e-6);
            }
            previous = Some(mu);
        }
    }
}

#[test]
fn a_web_that_would_sag_into_the_grooves_is_rejected() {
    // The Figure-2 web (10 µm) across 1 mm grooves: its bending length at 175 N/m is
    // 50 µm, and under T/R it sags by T g⁴/(384 D R) ≈ 18 µm into each groove, far more
    // than the 0.1 α the flat-web model allows.
    let case = grooved(fig2_case(50e-6), 4e-3, 1e-3, 0.5e-3, Venting::Auto);
    match Simulator::new(case, TensionRule::Fixed(TE)) {
        Err(SolveError::GrooveSag(s)) => {
            eprintln!("rejected: {s}");
            assert!(s.sag > 10.0 * s.limit);
            assert!(s.groove_width > 10.0 * s.bending_length);
            assert!(s.to_string().contains("sags"));
        }
        Err(e) => panic!("wrong error {e}"),
        Ok(_) => panic!("a web sagging into the grooves was accepted"),
    }
    // The same grooves under the 183 µm web 5 (bending length 4.3 mm): accepted.
    let case = grooved(web5(), 4e-3, 1e-3, 0.5e-3, Venting::Auto);
    assert!(Simulator::new(case, TensionRule::ExitHeld(TE)).is_ok());
    // The sag's two limits: a clamped beam for narrow grooves, the wrapped shell sinking
    // until its hoop stress carries T/R for wide ones.
    let web = web5().web;
    let (r, t) = (0.0508, TE);
    let narrow = Grooves::try_new(2e-3, 0.5e-3, 0.5e-3).unwrap();
    let beam = t / r * 0.5e-3f64.powi(4) / (384.0 * web.bending_stiffness());
    assert!((narrow.sag(&web, r, t) / beam - 1.0).abs() < 0.01);
    let wide = Grooves::try_new(0.2, 0.1, 0.5e-3).unwrap();
    let hoop = t * r * (1.0 - 0.09) / (web.youngs_modulus * web.thickness);
    assert!((wide.sag(&web, r, t) / hoop - 1.0).abs() < 0.01);
}

#[test]
fn ideal_venting_is_chosen_where_the_groove_pressure_is_negligible() {
    // The groove pressure, solved, over grooves 1 mm wide at a 4 mm pitch from 50 µm to
    // 1 mm deep: it falls towards ambient as the groove deepens; where the criterion
    // picks ideal venting it is below 2·VENTING_TOLERANCE of the land overpressure and
    // ideal venting gives the same μ to 5·10⁻³ μ0; on the shallowest groove ideal venting
    // would be wrong. The estimate follows the solved ratio within a factor of 3 where it
    // is small.
    let mut previous = f64::INFINITY;
    for depth in [0.05e-3, 0.1e-3, 0.2e-3, 0.5e-3, 1e-3] {
        let auto = grooved(web5(), 4e-3, 1e-3, depth, Venting::Auto);
        let model = GrooveModel::of(&auto).unwrap();
        let mut solved = Simulator::new(
            grooved(web5(), 4e-3, 1e-3, depth, Venting::Solved),
            TensionRule::ExitHeld(TE),
        )
        .unwrap();
        let mut ideal = Simulator::new(
            grooved(web5(), 4e-3, 1e-3, depth, Venting::Ideal),
            TensionRule::ExitHeld(TE),
        )
        .unwrap();
        let (mut ratio, mut dmu) = (0.0f64, 0.0f64);
        for v in [1.0, 3.0, 6.0] {
            let s = solved.solve(v).unwrap();
            let i = ideal.solve(v).unwrap();
            ratio = ratio.max(groove_to_land_pressure(&solved));
            dmu = dmu.max((s.mu - i.mu).abs() / 0.18);
        }
        eprintln!(
            "groove depth {:.2} mm: estimate {:.2e} ({:?}), solved |p_g - Patm|/(p - Patm) {ratio:.2e}, ideal venting moves mu by {dmu:.2e} mu0",
            depth * 1e3,
            model.venting_ratio,
            model.branch
        );
        assert!(ratio < previous, "p_g tends to Patm as the groove deepens");
        previous = ratio;
        if model.venting_ratio < 1e-2 {
            assert!(ratio / model.venting_ratio > 1.0 / 3.0 && ratio / model.venting_ratio < 3.0);
        }
        match model.branch {
            GroovePressure::Ideal => {
                assert!(
                    ratio < 2.0 * VENTING_TOLERANCE && dmu < 5e-3,
                    "{ratio} {dmu}"
                );
            }
            GroovePressure::Solved if depth < 0.06e-3 => assert!(dmu > 0.05, "{dmu}"),
            GroovePressure::Solved => {}
        }
    }
    assert!(previous < 2e-3);
}

#[test]
fn solved_grooves_conserve_the_air_of_lands_and_grooves() {
    // What leaves the land film sideways arrives in the groove: per pitch, ℓ (land entry
    // flux − exit flux) = ℓ Σ sinks = groove exit flux − groove entry flux, to roundoff.
    let case = grooved(web5(), 4e-3, 1e-3, 0.1e-3, Venting::Auto);
    assert_eq!(branch(&case), GroovePressure::Solved);
    let land = 3e-3;
    let mut sim = Simulator::new(case, TensionRule::Fixed(147.0)).unwrap();
    sim.model.newton.step_tolerance = 1e-12;
    let v = 3.0;
    sim.solve(v).unwrap();
    let m = &sim.model;
    let x = &sim.state().unwrap().x;
    let n = m.grid.n;
    let film = m.face_fluxes(v, x);
    let sinks: f64 = m.sink_fluxes(x).iter().sum();
    let groove = m.groove_fluxes(v, x).unwrap();
    let land_net = land * (film[0] - film[n - 2]);
    let groove_gain = groove[n - 2] - groove[0];
    eprintln!(
        "solved grooves at {v} m/s: land flux in {:.4e}, land in - out {land_net:.4e}, sideways {:.4e}, groove gain {groove_gain:.4e}, groove flux in {:.4e} (Pa m^3/s per pitch)",
        land * film[0],
        land * sinks,
        groove[0]
    );
    let scale = (land * film[0]).abs() + groove[0].abs();
    assert!(land * sinks > 1e-3 * scale, "the lands do vent");
    assert!((land_net - land * sinks).abs() < 1e-8 * scale);
    assert!((groove_gain - land * sinks).abs() < 1e-8 * scale);
}
