//! Solver benchmark: prints numbers, asserts nothing about time.
//!
//! Web 5 of the paper's Table 1 (183 µm PET, α 4 µm, β 22.5 kPa, T 147 N/m fixed,
//! R 50.8 mm, θ 90°):
//! 1. a 40-point sweep 0.05–10 m/s with continuation, and the same speeds cold (each from
//!    the quiescent state): time (fastest of the repeats' medians) and Newton iterations
//!    per point, on the default graded grid, the paper's uniform 50 µm grid and the
//!    uniform grid at the graded grid's finest spacing;
//! 2. one Newton iteration taken apart at a converged state: assembly, factorisation
//!    (structure-aware and partially pivoted), the two solves, against a minimal generic
//!    band LU of the same shape (unpivoted, every band entry touched), timed beside them;
//! 3. time per continuation point against the number of grid points N;
//! 4. grooved rollers: the same sweep on a roller with ideally vented grooves (4 mm pitch,
//!    1 mm wide, 0.5 mm deep) and with grooves whose pressure is solved (0.1 mm deep),
//!    each point's cost against the nonvented roller's, one Newton iteration of the
//!    solved system taken apart, and a predicting sweep to 6 m/s (tester rule, exit
//!    tension 175 N/m): convergence and iterations.
//!
//! Run: `cargo bench --bench solver` (one thread; the solver itself is serial);
//! `cargo bench --bench solver -- grooved` runs section 4 alone.

use std::time::Instant;

use webtraction::physics::banded::BandMatrix;
use webtraction::physics::groove::{GrooveModel, GroovedSystem};
use webtraction::physics::newton::BandedSystem;
use webtraction::physics::{
    Air, Case, Grooves, Numerics, Parabolic, PhysicsOptions, Roller, Simulator, TensionRule, Web,
};

fn web5(numerics: Numerics) -> Case {
    Case {
        roller: Roller::try_new(0.0508, 90f64.to_radians()).expect("valid roller"),
        web: Web::try_new(183e-6, 4.83e9, 0.3, 1358.0, 0.75).expect("valid web"),
        contact: Parabolic::try_new(4e-6, 22.5e3)
            .expect("valid contact")
            .into(),
        mu0: 0.18,
        air: Air::STANDARD,
        numerics,
        options: PhysicsOptions::default(),
        extensions: Default::default(),
    }
}

fn speeds() -> Vec<f64> {
    let (lo, hi, n) = (0.05f64, 10.0f64, 40);
    (0..n)
        .map(|i| lo * (hi / lo).powf(i as f64 / (n - 1) as f64))
        .collect()
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        0.5 * (v[m - 1] + v[m])
    }
}

struct SweepStats {
    n: usize,
    median_ms: f64,
    mean_iterations: f64,
    failures: usize,
    fallbacks: u64,
    factorisations: u64,
}

/// Time a sweep; `cold` resets continuation before every speed. The fastest of the
/// repeats' medians (other processes only ever slow a run down).
fn run(numerics: Numerics, cold: bool, pivoting: bool, repeats: usize) -> SweepStats {
    run_case(&web5(numerics), cold, pivoting, repeats)
}

/// [`run`] for any case.
fn run_case(case: &Case, cold: bool, pivoting: bool, repeats: usize) -> SweepStats {
    let mut best = f64::INFINITY;
    let mut stats = None;
    for _ in 0..repeats {
        let mut sim = Simulator::new(case.clone(), TensionRule::Fixed(147.0)).expect("case");
        sim.force_pivoting(pivoting);
        sim.quiescent(147.0).expect("quiescent converges");
        let (mut times, mut iters, mut failures) = (Vec::new(), Vec::new(), 0);
        for v in speeds() {
            if cold {
                sim.reset();
            }
            let t = Instant::now();
            let r = sim.solve(v);
            let dt = t.elapsed().as_secs_f64() * 1e3;
            match r {
                Ok(p) => {
                    times.push(dt);
                    iters.push(p.newton_iterations as f64);
                }
                Err(_) => failures += 1,
            }
        }
        let m = median(&mut times);
        if m < best {
            best = m;
            let (c, _) = sim.factor_counts();
            stats = Some(SweepStats {
                n: sim.model.grid.n,
                median_ms: m,
                mean_iterations: iters.iter().sum::<f64>() / iters.len().max(1) as f64,
                failures,
                fallbacks: c.pivoted_fallbacks,
                factorisations: c.unpivoted + c.pivoted_fallbacks + c.pivoted,
            });
        }
    }
    stats.expect("at least one repeat")
}

/// Fastest time (µs) of `reps` calls of `f`, over 5 rounds.
fn time_us(reps: usize, mut f: impl FnMut()) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let t = Instant::now();
        for _ in 0..reps {
            f();
        }
        best = best.min(t.elapsed().as_secs_f64() * 1e6 / reps as f64);
    }
    best
}

/// One Newton iteration taken apart at the converged 0.5 m/s state.
fn iteration_parts(numerics: Numerics, label: &str) {
    iteration_parts_of(&web5(numerics), label)
}

/// [`iteration_parts`] for any case (the grooved system when its groove pressure is
/// solved).
fn iteration_parts_of(case: &Case, label: &str) {
    let mut sim = Simulator::new(case.clone(), TensionRule::Fixed(147.0)).expect("case");
    sim.solve(0.5).expect("converges");
    let x = sim.state().expect("state").x.clone();
    let q = sim.quiescent(147.0).expect("quiescent").clone();
    let model = &sim.model;
    let base = webtraction::physics::system::System {
        grid: &model.grid,
        coef: model.coefficients(),
        speed: 0.5,
        tension: &q.field.face,
        w_ref: &q.displacement,
        pc_ref: &q.contact_pressure,
    };
    let sys: Box<dyn BandedSystem + '_> = match model.groove_coefficients() {
        Some(groove) => Box::new(GroovedSystem { base, groove }),
        None => Box::new(base),
    };
    let m = sys.dim();
    let (kl, ku) = sys.bandwidths();
    let mut r = vec![0.0; m];
    let mut jac = BandMatrix::zeros(m, kl, ku);
    let reps = (200_000 / m).max(20);
    let assemble = time_us(reps, || sys.assemble(&x, &mut r, Some(&mut jac)));
    let residual = time_us(reps, || sys.assemble(&x, &mut r, None));
    sys.assemble(&x, &mut r, Some(&mut jac));
    let original = jac.clone();
    let mut work = original.clone();
    let factor = time_us(reps, || {
        work.clone_from(&original);
        work.factor().expect("factors");
    });
    let copy = time_us(reps, || work.clone_from(&original));
    work.clone_from(&original);
    work.factor().expect("factors");
    let mut pivoted = original.clone();
    pivoted.force_pivoting = true;
    let factor_pivoted = time_us(reps, || {
        pivoted.clone_from(&original);
        pivoted.force_pivoting = true;
        pivoted.factor().expect("factors");
    });
    pivoted.clone_from(&original);
    pivoted.force_pivoting = true;
    pivoted.factor().expect("factors");
    let mut b = r.clone();
    let solve = time_us(reps, || {
        b.copy_from_slice(&r);
        work.solve_in_place(&mut b);
    });
    let solve_pivoted = time_us(reps, || {
        b.copy_from_slice(&r);
        pivoted.solve_in_place(&mut b);
    });
    // A reference measured here: the same band shape factored and solved by a minimal
    // generic kernel (no pivoting, no checks, fixed loops, every band entry touched).
    let mut tight = TightBand::new(m, kl, ku);
    let bf = time_us(reps, || tight.factor());
    let mut y = vec![1.0; m];
    let bs = time_us(reps, || {
        y.fill(1.0);
        tight.solve(&mut y);
    });
    println!(
        "  {label:34} rows {m:5}: assemble {assemble:6.1} us (residual only {residual:5.1}), \
         factor {:6.1} us ({:?}; pivoted {:6.1}), solve {solve:5.1} us (pivoted {solve_pivoted:5.1}); \
         iteration = assemble + factor + 2 solves = {:6.1} us; minimal generic band LU {:.1} + 2 x {:.1} us",
        factor - copy,
        work.factor_kind(),
        factor_pivoted - copy,
        assemble + factor - copy + 2.0 * solve,
        bf,
        bs
    );
}

/// A diagonally dominant band matrix (row i holds columns i − kl ..= i + ku) with the
/// minimal LU without pivoting: what a generic band factorisation of the same shape costs
/// on this machine, the reference the solver's structure-aware one is compared with.
struct TightBand {
    m: usize,
    kl: usize,
    ku: usize,
    a: Vec<f64>,
    original: Vec<f64>,
}

impl TightBand {
    fn new(m: usize, kl: usize, ku: usize) -> Self {
        let w = kl + ku + 1;
        let mut a = vec![0.0; m * w];
        for i in 0..m {
            for (k, v) in a[i * w..(i + 1) * w].iter_mut().enumerate() {
                *v = if k == kl { 4.0 + w as f64 } else { -1.0 };
            }
        }
        Self {
            m,
            kl,
            ku,
            original: a.clone(),
            a,
        }
    }

    /// Doolittle elimination in the band (restored from the original first).
    fn factor(&mut self) {
        let (m, kl, ku, w) = (self.m, self.kl, self.ku, self.kl + self.ku + 1);
        self.a.copy_from_slice(&self.original);
        let a = &mut self.a;
        for k in 0..m {
            let pivot = a[k * w + kl];
            for i in k + 1..(k + kl + 1).min(m) {
                let l = a[i * w + k + kl - i] / pivot;
                a[i * w + k + kl - i] = l;
                for j in k + 1..(k + ku + 1).min(m) {
                    a[i * w + j + kl - i] -= l * a[k * w + j + kl - k];
                }
            }
        }
        std::hint::black_box(&self.a);
    }

    /// Forward and back substitution in place.
    fn solve(&self, b: &mut [f64]) {
        let (m, kl, ku, w) = (self.m, self.kl, self.ku, self.kl + self.ku + 1);
        let a = &self.a;
        for i in 0..m {
            let mut s = b[i];
            for k in i.saturating_sub(kl)..i {
                s -= a[i * w + k + kl - i] * b[k];
            }
            b[i] = s;
        }
        for i in (0..m).rev() {
            let mut s = b[i];
            for j in i + 1..(i + ku + 1).min(m) {
                s -= a[i * w + j + kl - i] * b[j];
            }
            b[i] = s / a[i * w + kl];
        }
        std::hint::black_box(&*b);
    }
}

/// Web 5 on the bench's roller with grooves of pitch, width and depth (mm).
fn grooved(pitch_mm: f64, width_mm: f64, depth_mm: f64) -> Case {
    let mut case = web5(Numerics::default());
    let grooves =
        Grooves::try_new(pitch_mm * 1e-3, width_mm * 1e-3, depth_mm * 1e-3).expect("valid grooves");
    case.roller = case.roller.with_grooves(grooves);
    case
}

/// Section 4: grooved rollers against the nonvented one.
fn grooved_rollers() {
    println!("grooved rollers (web 5, T = 147 N/m, the 40 speeds, continuation, graded grid):");
    let smooth = web5(Numerics::default());
    let cases = [
        ("nonvented", smooth.clone()),
        ("grooves 4/1/0.5 mm (ideal venting)", grooved(4.0, 1.0, 0.5)),
        ("grooves 4/1/0.1 mm (p_g solved)", grooved(4.0, 1.0, 0.1)),
    ];
    // Rounds interleaved over the three cases, so that other load on the machine slows
    // them alike; the fastest round's median per case.
    let mut best: Vec<Option<SweepStats>> = cases.iter().map(|_| None).collect();
    for _ in 0..9 {
        for (k, (_, case)) in cases.iter().enumerate() {
            let s = run_case(case, false, false, 1);
            if best[k].as_ref().is_none_or(|b| s.median_ms < b.median_ms) {
                best[k] = Some(s);
            }
        }
    }
    let best: Vec<SweepStats> = best.into_iter().map(|s| s.expect("nine rounds")).collect();
    let base = &best[0];
    for ((label, case), s) in cases.iter().zip(&best) {
        let branch = GrooveModel::of(case).map(|g| (g.branch, g.venting_ratio));
        println!(
            "  {label:36} N = {:5}  {:.3} ms/point  {:.2} Newton iterations/point  failures {}  \
             cost/nonvented {:.2} (per iteration {:.2}){}",
            s.n,
            s.median_ms,
            s.mean_iterations,
            s.failures,
            s.median_ms / base.median_ms,
            (s.median_ms / s.mean_iterations) / (base.median_ms / base.mean_iterations),
            branch.map_or(String::new(), |(b, e)| format!(
                "  [{b:?}, venting ratio {e:.2e}]"
            ))
        );
    }
    println!("  one Newton iteration at 0.5 m/s:");
    iteration_parts_of(&smooth, "nonvented");
    iteration_parts_of(&grooved(4.0, 1.0, 0.1), "grooves, p_g solved");
    println!("  predicting sweep 0.05-6 m/s (30 speeds, tester rule, Te = 175 N/m):");
    for (label, case) in &cases {
        let speeds: Vec<f64> = (0..30)
            .map(|i| 0.05 * (6.0f64 / 0.05).powf(i as f64 / 29.0))
            .collect();
        let mut sim = Simulator::new(case.clone(), TensionRule::ExitHeld(175.0)).expect("case");
        let t = Instant::now();
        let results = sim.sweep(&speeds);
        let ms = t.elapsed().as_secs_f64() * 1e3;
        let ok: Vec<_> = results.iter().filter_map(|r| r.as_ref().ok()).collect();
        let iterations: Vec<usize> = ok.iter().map(|p| p.newton_iterations).collect();
        let solves: usize = ok.iter().map(|p| p.coupled_solves).sum();
        let last = ok.last().map_or(f64::NAN, |p| p.mu / case.mu0);
        println!(
            "    {label:36} converged {}/{}  Newton iterations/point mean {:.1} max {}  coupled solves {solves}  {:.1} ms  mu/mu0 at 6 m/s {last:.3}",
            ok.len(),
            speeds.len(),
            iterations.iter().sum::<usize>() as f64 / iterations.len().max(1) as f64,
            iterations.iter().max().unwrap_or(&0),
            ms
        );
    }
}

fn main() {
    if std::env::args().any(|a| a == "grooved") {
        return grooved_rollers();
    }
    println!("webtraction solver benchmark: web 5, T = 147 N/m, 40 speeds 0.05-10 m/s");
    let graded = Numerics::default();
    let uniform50 = Numerics::with_tolerance(50e-6, 1.0, 0.05e-6, 0.0).expect("numerics");
    let uniform25 = Numerics::with_tolerance(25e-6, 1.0, 0.05e-6, 0.0).expect("numerics");
    for (label, num) in [
        ("graded (default, 25 um finest)", graded),
        ("uniform 50 um (the paper's)", uniform50),
        ("uniform 25 um", uniform25),
    ] {
        for (mode, cold, pivoting) in [
            ("continuation", false, false),
            ("continuation, pivoted LU", false, true),
            ("cold", true, false),
        ] {
            if pivoting && label.starts_with("uniform 25") {
                continue;
            }
            let s = run(num, cold, pivoting, if cold { 3 } else { 7 });
            println!(
                "{label:32} {mode:26} N = {:5}  {:.3} ms/point  {:.2} Newton iterations/point  failures {}  LU fallbacks {} of {}",
                s.n, s.median_ms, s.mean_iterations, s.failures, s.fallbacks, s.factorisations
            );
        }
    }
    println!("one Newton iteration at 0.5 m/s:");
    iteration_parts(graded, "graded (default)");
    iteration_parts(uniform50, "uniform 50 um");
    println!("scaling with grid points (continuation sweep, graded grid, finest spacing varied):");
    println!(
        "  {:>6} {:>10} {:>12} {:>12} {:>18}",
        "N", "finest um", "ms/point", "iter/point", "us/(point*N/1000)"
    );
    for finest in [100e-6, 50e-6, 25e-6, 12.5e-6, 6.25e-6] {
        let num = Numerics::try_new(finest, 1.0, 0.05e-6).expect("numerics");
        let s = run(num, false, false, 3);
        println!(
            "  {:>6} {:>10.2} {:>12.3} {:>12.2} {:>18.1}",
            s.n,
            finest * 1e6,
            s.median_ms,
            s.mean_iterations,
            s.median_ms * 1e3 / (s.n as f64 / 1000.0)
        );
    }
    grooved_rollers();
}
