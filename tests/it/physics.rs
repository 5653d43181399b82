//! Physics checks of the solver (issue 2): the paper's Figure 2, the foil-bearing
//! limit, discrete and continuous mass conservation, the quiescent limit, grid and
//! domain independence, monotone traction loss, and robustness over the lab's range.

use webtraction::physics::newton::NewtonStatus;
use webtraction::physics::reference::foil_bearing_clearance;
use webtraction::physics::solver::lift_off_speed;
use webtraction::physics::system::{p_index, w_index};
use webtraction::physics::{
    Case, Numerics, Parabolic, PhysicsOptions, Roller, Simulator, SolveError, TensionRule, Web,
};

use crate::common::*;

const UM: f64 = 1e-6;

#[test]
fn fig2_contact_then_lift_off_between_075_and_082() {
    let mut sim = fig2_sim(50e-6);
    for v in [0.70, 0.75] {
        let p = sim.solve(v).unwrap();
        let mid = p.mid_wrap_clearance / UM;
        eprintln!(
            "fig2 V = {v}: mid-wrap {mid:.4} um, exit min {:.4} um",
            p.exit_min_clearance / UM
        );
        assert!(
            (mid - 2.98).abs() < 0.02,
            "V = {v}: mid-wrap {mid} um, paper 2.98"
        );
        assert!(p.mid_wrap_clearance < 3.0 * UM && p.contact_fraction > 0.9);
        assert!(p.exit_min_clearance < p.mid_wrap_clearance);
    }
    let p = sim.solve(0.80).unwrap();
    assert!(
        p.exit_min_clearance < p.mid_wrap_clearance,
        "trailing edge must fly lower"
    );
    assert!(p.mid_wrap_clearance > 3.0 * UM, "lifted off at 0.80 m/s");
    let v_lift = lift_off_speed(&mut sim, 0.70, 0.90, 1e-4).unwrap();
    eprintln!("fig2 lift-off speed {v_lift:.4} m/s");
    assert!(v_lift > 0.75 && v_lift < 0.82, "lift-off at {v_lift} m/s");
}

/// Mid-wrap clearance / foil-bearing clearance over 1–10 m/s, with terms switched off.
fn foil_ratios(options: PhysicsOptions) -> Vec<f64> {
    let mut case = fig2_case(50e-6);
    // A smooth web: asperities 0.5 µm high never touch at these speeds.
    case.contact = Parabolic::try_new(0.5e-6, 10e6).unwrap().into();
    case.options = options;
    let mut sim = Simulator::new(case, TensionRule::Fixed(175.0)).unwrap();
    [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|&v| {
            let p = sim.solve(v).unwrap();
            assert_eq!(p.contact_fraction, 0.0, "no contact at {v} m/s");
            p.mid_wrap_clearance / foil_bearing_clearance(0.0508, 1.81e-5, 2.0 * v, 175.0)
        })
        .collect()
}

#[test]
fn foil_bearing_limit_and_what_moves_it() {
    let full = foil_ratios(PhysicsOptions::default());
    let no_slip = foil_ratios(PhysicsOptions {
        slip: false,
        ..Default::default()
    });
    let no_shell = foil_ratios(PhysicsOptions {
        shell_stiffness: false,
        ..Default::default()
    });
    let neither = foil_ratios(PhysicsOptions {
        slip: false,
        shell_stiffness: false,
    });
    eprintln!("h_mid/h_foil at 1, 2, 5, 10 m/s:");
    eprintln!("  full model        {full:.4?}");
    eprintln!("  no slip           {no_slip:.4?}");
    eprintln!("  no shell          {no_shell:.4?}");
    eprintln!("  no slip, no shell {neither:.4?}");
    for k in 0..4 {
        // The full model sits a few per cent below the formula.
        assert!(full[k] > 0.88 && full[k] < 0.96, "full ratio {}", full[k]);
        // Without slip and shell stiffness, what is left is compressibility and the
        // finite wrap: within 3 % of Eshel & Elrod's incompressible membrane.
        assert!(
            neither[k] > 0.97 && neither[k] < 1.0,
            "membrane ratio {}",
            neither[k]
        );
        // Slip lets air leak faster: it lowers the gap, most where the gap is small.
        assert!(no_slip[k] > full[k]);
        // Shell stiffness resists the radial lift: it lowers the gap, more at speed.
        assert!(no_shell[k] > full[k]);
    }
    let slip_effect: Vec<f64> = (0..4).map(|k| no_slip[k] / full[k] - 1.0).collect();
    assert!(
        slip_effect[0] > 0.01 && slip_effect[0] < 0.05,
        "{slip_effect:?}"
    );
    assert!(
        slip_effect[3] < slip_effect[0],
        "slip matters less as h grows"
    );
    let shell_effect: Vec<f64> = (0..4).map(|k| no_shell[k] / full[k] - 1.0).collect();
    assert!(
        shell_effect[0] > 0.01 && shell_effect[3] > shell_effect[0],
        "{shell_effect:?}"
    );
}

#[test]
fn air_mass_flux_is_constant_along_the_gap() {
    for v in [0.8, 5.0] {
        let mut sim = fig2_sim(50e-6);
        let p = sim.solve(v).unwrap();
        let model = &sim.model;
        // The discrete flux through every face, from the solver's own state.
        let mut x = vec![0.0; 2 * model.grid.n];
        for i in 0..model.grid.n {
            x[p_index(i)] = p.profiles.air_pressure[i] / 101_325.0;
            x[w_index(i)] = p.profiles.displacement[i] / UM;
        }
        let g = model.face_fluxes(v, &x);
        // The lubrication film: faces where the gap is below 100 µm. Beyond that the
        // "film" is the open span (gaps of millimetres), where the Poiseuille
        // coefficient p h³ reaches 10¹¹ µm³ and the flux of an exactly ambient pressure
        // is roundoff times that coefficient.
        let film: Vec<usize> = (0..g.len())
            .filter(|&f| p.profiles.clearance[f].max(p.profiles.clearance[f + 1]) < 100e-6)
            .collect();
        let mean = film.iter().map(|&f| g[f]).sum::<f64>() / film.len() as f64;
        let spread = film
            .iter()
            .map(|&f| (g[f] - mean).abs())
            .fold(0.0, f64::max)
            / mean.abs();
        eprintln!(
            "V = {v}: discrete flux {mean:.4e} Pa m^2/s over {} film faces, max relative spread {spread:.2e}",
            film.len()
        );
        assert!(film.len() > 300, "{} film faces", film.len());
        assert!(spread < 1e-8, "discrete flux varies by {spread}");
        // Independent check: the continuous flux p h U − p h³ Q p'/(12 μa) from the
        // profiles with central differences, on the wrap, against the Couette flux.
        let (mu_a, lam, patm) = (1.81e-5, 0.0635e-6, 101_325.0);
        let pr = &p.profiles;
        let mut worst = 0.0f64;
        let mut reference = None;
        for i in 1..model.grid.n - 1 {
            let xi = pr.x[i];
            if xi < model.grid.x_entry || xi > model.grid.x_exit {
                continue;
            }
            let (pp, h) = (pr.air_pressure[i], pr.clearance[i]);
            let dp =
                (pr.air_pressure[i + 1] - pr.air_pressure[i - 1]) / (pr.x[i + 1] - pr.x[i - 1]);
            let q = pp * h * v - (pp * h.powi(3) + 6.0 * lam * patm * h * h) * dp / (12.0 * mu_a);
            let r = *reference.get_or_insert(q);
            worst = worst.max((q / r - 1.0).abs());
        }
        eprintln!("V = {v}: continuous flux over the wrap varies by {worst:.2e}");
        assert!(worst < 0.02, "continuous flux varies by {worst}");
        assert!((mean - reference.unwrap()).abs() / mean < 0.02);
    }
}

#[test]
fn zero_speed_is_the_quiescent_state_and_mu_equals_mu0() {
    for (label, case, t) in [
        ("fig2", fig2_case(50e-6), 175.0),
        ("web1", table1_case(0, 9.5e-6, 20e3), 147.0),
        ("web8", table1_case(7, 2e-6, 40e3), 147.0),
    ] {
        let r = case.roller.radius;
        let mut sim = Simulator::new(case, TensionRule::Fixed(t)).unwrap();
        let q = sim.quiescent(t).unwrap().clone();
        let p = sim.solve(0.0).unwrap();
        let dw = p
            .profiles
            .displacement
            .iter()
            .zip(&q.displacement)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(
            dw < 1e-15,
            "{label}: coupled V = 0 differs from quiescent by {dw} m"
        );
        assert!(p.profiles.air_pressure.iter().all(|&a| a == 101_325.0));
        assert!(
            (p.mu_ratio - 1.0).abs() < 1e-3,
            "{label}: mu_m(0)/mu0 = {}",
            p.mu_ratio
        );
        // Mid-wrap: the asperities carry the belt-wrap pressure T/R.
        let pc_mid = sim
            .model
            .grid
            .interpolate(&q.contact_pressure, sim.model.grid.x_mid());
        assert!(
            (pc_mid / (t / r) - 1.0).abs() < 1e-6,
            "{label}: Pc mid {pc_mid} vs {}",
            t / r
        );
    }
}

#[test]
fn grid_and_domain_independence() {
    // Web 5 over the speeds where traction is lost.
    let speeds = [0.1, 0.3, 0.5, 0.8, 1.2];
    let [base, fine, long] = grid_and_span_mu(
        |numerics| Case {
            numerics,
            ..table1_case(4, 4e-6, 22.5e3)
        },
        &speeds,
    );
    for k in 0..speeds.len() {
        let (dg, ds) = ((fine[k] - base[k]).abs(), (long[k] - base[k]).abs());
        eprintln!(
            "V = {}: mu {:.5}, grid change {dg:.2e}, span change {ds:.2e}",
            speeds[k], base[k]
        );
        assert!(
            dg < 0.005,
            "50 -> 25 um changes mu by {dg} at {} m/s",
            speeds[k]
        );
        assert!(
            ds < 0.002,
            "spans +50 % change mu by {ds} at {} m/s",
            speeds[k]
        );
    }
    let v50 = lift_off_speed(&mut fig2_sim(50e-6), 0.7, 0.9, 1e-5).unwrap();
    let v25 = lift_off_speed(&mut fig2_sim(25e-6), 0.7, 0.9, 1e-5).unwrap();
    eprintln!("lift-off: {v50:.5} m/s at 50 um, {v25:.5} m/s at 25 um");
    assert!((v25 / v50 - 1.0).abs() < 0.01);
}

#[test]
fn traction_never_recovers_with_speed_for_table1_webs() {
    let speeds = log_speeds(0.05, 10.0, 14);
    let mut worst = f64::NEG_INFINITY;
    for web in 0..8 {
        for alpha in [2e-6, 6e-6, 10e-6] {
            for beta in [5e3, 45e3] {
                let case = table1_case(web, alpha, beta);
                let mut sim = Simulator::new(case, TensionRule::ExitHeld(175.0)).unwrap();
                let mu: Vec<f64> = speeds.iter().map(|&v| sim.solve(v).unwrap().mu).collect();
                for k in 1..mu.len() {
                    let rise = mu[k] - mu[k - 1];
                    worst = worst.max(rise);
                    assert!(
                        rise <= 0.002,
                        "web {} alpha {alpha} beta {beta}: mu rises by {rise} at {} m/s",
                        web + 1,
                        speeds[k]
                    );
                }
            }
        }
    }
    eprintln!("largest rise of mu between neighbouring speeds: {worst:.2e}");
}

#[test]
fn corners_of_the_lab_range() {
    let mut failures = Vec::new();
    let mut total = 0;
    for bits in 0..128u32 {
        let b = |k: u32| bits >> k & 1 == 1;
        let alpha = if b(0) { 12e-6 } else { 0.5e-6 };
        let beta = if b(1) { 20e6 } else { 5e3 };
        let v = if b(2) { 15.0 } else { 0.005 };
        let c = if b(3) { 300e-6 } else { 10e-6 };
        let t = if b(4) { 400.0 } else { 50.0 };
        let theta: f64 = if b(5) { 180.0 } else { 10.0 };
        let r = if b(6) { 0.15 } else { 0.01 };
        let mut case = fig2_case(50e-6);
        case.roller = Roller::try_new(r, theta.to_radians()).unwrap();
        case.web = Web::try_new(c, 4.83e9, 0.3, 1358.0, 0.75).unwrap();
        case.contact = Parabolic::try_new(alpha, beta).unwrap().into();
        let mut sim = Simulator::new(case, TensionRule::Fixed(t)).unwrap();
        total += 1;
        match sim.solve(v) {
            Ok(p) => {
                let values = [
                    p.mu_ratio,
                    p.min_clearance,
                    p.mid_wrap_clearance,
                    p.residual_norm,
                ];
                assert!(
                    values.iter().all(|a| a.is_finite()),
                    "non-finite result {p:?}"
                );
                assert!(
                    p.mu_ratio >= 0.0 && p.mu_ratio < 1.5,
                    "mu ratio {}",
                    p.mu_ratio
                );
            }
            Err(e) => {
                // A failure is data: typed, with iterations and a finite residual.
                match &e {
                    SolveError::NotConverged {
                        iterations,
                        residual_norm,
                        ..
                    } => assert!(*iterations > 0 && residual_norm.is_finite()),
                    other => panic!("unexpected error kind {other}"),
                }
                failures.push(format!(
                    "alpha {alpha:e} beta {beta:e} V {v} c {c:e} T {t} theta {theta} R {r}: {e}"
                ));
            }
        }
    }
    let rate = failures.len() as f64 / total as f64;
    eprintln!(
        "corner sweep: {} of {total} failed ({:.1} %)",
        failures.len(),
        100.0 * rate
    );
    for f in &failures {
        eprintln!("  {f}");
    }
    assert!(rate <= 0.10, "failure rate {rate}");
}

#[test]
fn speed_order_does_not_change_the_answer() {
    let up = [0.005, 0.3, 0.7, 0.75, 0.8, 2.0, 15.0];
    let order = [6usize, 0, 3, 5, 1, 4, 2];
    let mut a = fig2_sim(50e-6);
    let mut b = fig2_sim(50e-6);
    let ra: Vec<f64> = up
        .iter()
        .map(|&v| a.solve(v).unwrap().mid_wrap_clearance)
        .collect();
    for &k in &order {
        let h = b.solve(up[k]).unwrap().mid_wrap_clearance;
        assert!((h - ra[k]).abs() < 1e-11, "V = {}: {h} vs {}", up[k], ra[k]);
    }
}

#[test]
fn exit_held_tension_is_a_fixed_point_of_eq_10() {
    let mut sim =
        Simulator::new(table1_case(4, 4e-6, 22.5e3), TensionRule::ExitHeld(175.0)).unwrap();
    let theta = std::f64::consts::FRAC_PI_2;
    for v in [0.0, 0.28, 0.51] {
        let p = sim.solve(v).unwrap();
        let ta = 0.5 * 175.0 * (1.0 + (-p.mu * theta).exp());
        assert!(
            (p.tension - ta).abs() < 1e-4,
            "V = {v}: T {} vs {ta}",
            p.tension
        );
    }
    // At V = 0 the paper's ASTM average tension for mu0 = 0.18: 175 (1 + e^{-0.18 π/2})/2.
    let p0 = sim.solve(0.0).unwrap();
    assert!((p0.mu - 0.18).abs() < 1e-3 * 0.18);
}

#[test]
fn non_convergence_is_reported_with_iterations_and_residual() {
    let mut sim = fig2_sim(50e-6);
    sim.model.newton.max_iterations = 1;
    match sim.solve(0.75) {
        Err(SolveError::NotConverged {
            status,
            iterations,
            residual_norm,
            ..
        }) => {
            assert_eq!(status, NewtonStatus::MaxIterations);
            assert!(iterations >= 1 && residual_norm.is_finite() && residual_norm > 0.0);
        }
        other => panic!("expected NotConverged, got {other:?}"),
    }
}

#[test]
fn results_do_not_depend_on_solver_tolerance_or_air_gap_floor() {
    let speeds = [0.5, 0.75, 0.8, 3.0];
    let run = |tol: f64, floor: f64| -> Vec<(f64, f64)> {
        let mut case = fig2_case(50e-6);
        case.numerics.air_gap_floor = floor;
        let mut sim = Simulator::new(case, TensionRule::Fixed(175.0)).unwrap();
        sim.model.newton.step_tolerance = tol;
        speeds
            .iter()
            .map(|&v| {
                let p = sim.solve(v).unwrap();
                (p.mu, p.mid_wrap_clearance)
            })
            .collect()
    };
    let base = run(1e-6, 0.05e-6);
    let tight = run(1e-11, 0.05e-6);
    let floor = run(1e-6, 0.025e-6);
    for k in 0..speeds.len() {
        assert!(
            (base[k].0 - tight[k].0).abs() < 1e-7,
            "tolerance moves mu at {}",
            speeds[k]
        );
        assert!((base[k].1 - tight[k].1).abs() < 1e-12);
        assert!(
            (base[k].0 - floor[k].0).abs() < 1e-4,
            "floor moves mu at {}",
            speeds[k]
        );
    }
}

#[test]
fn pressures_do_not_oscillate_at_15_m_per_s() {
    // The foil bearing's exit region has a physical, damped ripple of wavelength
    // ~2π h (T/6μaU)^(1/3) (millimetres). A numerical oscillation would put local
    // extrema (turns of more than 1 Pa) on neighbouring nodes; require them to be at
    // least 20 nodes apart, and the same ripple on a grid twice as fine.
    let extrema_positions = |dx: f64, web: Option<usize>| -> Vec<f64> {
        let (mut case, t) = match web {
            None => (fig2_case(dx), 175.0),
            Some(w) => (table1_case(w, 4e-6, 22.5e3), 147.0),
        };
        case.numerics.grid_spacing = dx;
        let mut sim = Simulator::new(case, TensionRule::Fixed(t)).unwrap();
        let p = sim.solve(15.0).unwrap();
        let pr = &p.profiles.air_pressure;
        assert!(pr.iter().all(|&a| a > 0.0));
        // Extrema with hysteresis: a turn counts once the pressure has moved back by more
        // than 1 Pa (the solver resolves p to ~0.1 Pa; flat plateaus wiggle below that).
        let mut out = Vec::new();
        let (mut ext, mut ext_i, mut dir) = (pr[0], 0usize, 0i8);
        for (i, &v) in pr.iter().enumerate() {
            match dir {
                0 if (v - ext).abs() > 1.0 => dir = if v > ext { 1 } else { -1 },
                1 if v > ext => {}
                -1 if v < ext => {}
                1 | -1 if (v - ext).abs() > 1.0 => {
                    out.push(p.profiles.x[ext_i]);
                    dir = -dir;
                }
                _ => {}
            }
            if (dir == 1 && v >= ext) || (dir == -1 && v <= ext) || dir == 0 {
                ext = v;
                ext_i = i;
            }
        }
        out
    };
    for web in [None, Some(4usize)] {
        let coarse = extrema_positions(50e-6, web);
        let fine = extrema_positions(25e-6, web);
        let min_gap = coarse
            .windows(2)
            .map(|w| w[1] - w[0])
            .fold(f64::INFINITY, f64::min);
        eprintln!(
            "15 m/s, web {web:?}: {} extrema, closest pair {:.2} mm apart; {} on the 25 um grid",
            coarse.len(),
            min_gap * 1e3,
            fine.len()
        );
        assert!(min_gap > 20.0 * 50e-6, "extrema {min_gap} m apart");
        assert!((coarse.len() as i64 - fine.len() as i64).abs() <= 2);
    }
}

/// The 38 operating points of the grid study: Fig. 2 at 0.70, 0.75 and 0.80 m/s, and
/// every web of Table 2 at its test points with Table 4's α_m, β_m and Ta from the
/// measured μd (exit tension 175 N/m).
fn paper_points() -> Vec<(Option<usize>, f64, f64, f64, f64)> {
    let theta = std::f64::consts::FRAC_PI_2;
    let mut pts = vec![
        (None, 3e-6, 10e6, 0.70, 175.0),
        (None, 3e-6, 10e6, 0.75, 175.0),
        (None, 3e-6, 10e6, 0.80, 175.0),
    ];
    for k in 0..8 {
        let (a, b, ..) = webtraction::paper::TABLE4[k];
        for (v, mus) in webtraction::paper::TRACTION.iter() {
            if let Some(mu) = mus[k] {
                let ta = 0.5 * 175.0 * (1.0 + (-mu * theta).exp());
                pts.push((Some(k), a * 1e-6, b, *v, ta));
            }
        }
    }
    pts
}

/// (μm/μ0, minimum clearance) at every paper point on the given grid.
fn solve_paper_points(num: Numerics) -> Vec<(f64, f64, usize)> {
    paper_points()
        .iter()
        .map(|&(web, alpha, beta, v, t)| {
            let mut case = match web {
                None => fig2_case(50e-6),
                Some(k) => table1_case(k, alpha, beta),
            };
            case.contact = Parabolic::try_new(alpha, beta).unwrap().into();
            case.numerics = num;
            let mut sim = Simulator::new(case, TensionRule::Fixed(t)).unwrap();
            let n = sim.model.grid.n;
            let p = sim.solve(v).unwrap();
            (p.mu_ratio, p.min_clearance, n)
        })
        .collect()
}

fn worst(a: &[(f64, f64, usize)], b: &[(f64, f64, usize)]) -> (f64, f64) {
    a.iter().zip(b).fold((0.0f64, 0.0f64), |m, (x, y)| {
        (m.0.max((x.0 - y.0).abs()), m.1.max((x.1 - y.1).abs()))
    })
}

#[test]
fn graded_grid_meets_its_accuracy_target() {
    let grid = |h: f64, tol: f64| Numerics::with_tolerance(h, 1.0, 0.05e-6, tol).unwrap();
    let reference = solve_paper_points(grid(12.5e-6, 0.0));
    let default = solve_paper_points(Numerics::default());
    let uniform25 = solve_paper_points(grid(25e-6, 0.0));
    let uniform50 = solve_paper_points(grid(50e-6, 0.0));
    let nodes = |r: &[(f64, f64, usize)]| r.iter().map(|p| p.2).sum::<usize>() / r.len();
    let (dmu, dh) = worst(&default, &reference);
    let (dmu50, dh50) = worst(&uniform50, &reference);
    eprintln!(
        "against uniform 12.5 um (mean {} nodes) over {} points:",
        nodes(&reference),
        reference.len()
    );
    eprintln!(
        "  default graded grid (mean {} nodes): mu_m/mu0 within {dmu:.2e}, h_min within {:.2} nm",
        nodes(&default),
        dh * 1e9
    );
    eprintln!(
        "  paper's uniform 50 um (mean {} nodes): {dmu50:.2e}, {:.2} nm",
        nodes(&uniform50),
        dh50 * 1e9
    );
    // The acceptance: within 3e-4 and 5 nm of the uniform 12.5 µm solution.
    assert!(dmu <= 3e-4 && dh <= 5e-9, "{dmu:e} {dh:e}");
    assert!(nodes(&default) * 3 < nodes(&uniform50));
    // The grading's own error against the uniform grid at the finest spacing stays below
    // the stated target, at the default and at a 4x tighter target.
    for tol in [2e-4, 5e-5] {
        let graded = solve_paper_points(grid(25e-6, tol));
        let (g, gh) = worst(&graded, &uniform25);
        eprintln!(
            "  grading at target {tol:e} (mean {} nodes): {g:.2e} from uniform 25 um, {:.2} nm",
            nodes(&graded),
            gh * 1e9
        );
        assert!(g <= tol, "target {tol}: grading error {g}");
    }
}
