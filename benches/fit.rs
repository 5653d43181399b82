//! Fitting benchmark (issue 4): wall time and solves per second on 1 and 2 threads of
//! (a) the fit of all eight webs at the paper's μ0 (both 10 × 10 sweeps and the profile
//! intervals) and (b) the whole study (four further μ0 values, refinement, intervals,
//! predictions); then (c) one web's fit taken apart on one thread: per phase the
//! evaluations, solves, Newton iterations per solve (coupled and quiescent) and time.
//!
//! Run: `cargo bench --bench fit`. With `FIT_BENCH_WEB=web5` only (a) for that web on one
//! thread (a short, load-independent workload for `valgrind --tool=callgrind`).

use std::path::Path;
use std::time::Instant;

use webtraction::fit::profile::profile;
use webtraction::fit::study::{run, web_problem, StudyConfig, PROFILE_POINTS, SWEEP_PATHS_PER_WEB};
use webtraction::fit::{argmin, linspace, Evaluation, Evaluator, FIT_STEP_TOLERANCE};
use webtraction::measure::Measurements;
use webtraction::pipeline::ingest::measure;

/// Counters of one phase of (c).
#[derive(Default)]
struct Phase {
    evaluations: usize,
    solves: usize,
    coupled: u64,
    quiescent: u64,
    seconds: f64,
}

impl Phase {
    fn add(&mut self, ev: &Evaluator, evals: &[Evaluation], seconds: f64) {
        if let Some((c, q)) = ev.factor_counts() {
            self.coupled += c.unpivoted + c.pivoted_fallbacks + c.pivoted;
            self.quiescent += q.ldlt + q.pivoted_fallbacks + q.pivoted;
        }
        self.evaluations += evals.len();
        self.solves += evals.iter().map(|e| e.ratios.len()).sum::<usize>();
        self.seconds += seconds;
    }

    fn print(&self, label: &str, n: usize) {
        let s = self.solves.max(1) as f64;
        println!(
            "  {label:24} {:5} evaluations {:6} solves  {:5.2} coupled + {:5.2} quiescent \
             factorisations/solve  {:6.3} s  {:6.1} us/solve  ({:4.1} us per coupled \
             factorisation per 1000 nodes, N = {n})",
            self.evaluations,
            self.solves,
            self.coupled as f64 / s,
            self.quiescent as f64 / s,
            self.seconds,
            self.seconds * 1e6 / s,
            self.seconds * 1e6 / (self.coupled.max(1) as f64) / (n as f64 / 1000.0),
        );
    }
}

/// (c): sweep 1 as the study runs it (one evaluator per α column), then both profiles
/// about the sweep's optimum.
fn taken_apart(m: &Measurements, cfg: &StudyConfig, web: &str) {
    let fc = &cfg.fit;
    let Some(p) = web_problem(m, web, fc) else {
        println!("  {web}: no problem");
        return;
    };
    let mu0 = m.mu_low_speed(web).map_or(0.2, |s| s.mean);
    let (alo, ahi) = (fc.alpha_um[0] * 1e-6, fc.alpha_um[1] * 1e-6);
    let (blo, bhi) = (fc.beta_pa[0], fc.beta_pa[1]);
    let a1 = linspace(alo, ahi, fc.grid_points);
    let b1 = linspace(blo, bhi, fc.grid_points);
    let mut n = 0;
    let mut sweep = Phase::default();
    let mut cells = Vec::new();
    // As the study walks it: serpentine over the columns, SWEEP_PATHS_PER_WEB paths.
    let mut path: Vec<(f64, f64)> = Vec::new();
    for (k, &a) in a1.iter().enumerate() {
        let col = b1.iter().map(|&b| (a, b));
        if k % 2 == 0 {
            path.extend(col);
        } else {
            path.extend(col.rev());
        }
    }
    let per_path = path.len().div_ceil(SWEEP_PATHS_PER_WEB);
    for part in path.chunks(per_path) {
        let mut ev = Evaluator::new(&p).with_step_tolerance(FIT_STEP_TOLERANCE);
        let t = Instant::now();
        let evals: Vec<Evaluation> = part.iter().map(|&(a, b)| ev.eval(a, b)).collect();
        sweep.add(&ev, &evals, t.elapsed().as_secs_f64());
        n = ev.grid_points().unwrap_or(0);
        cells.extend(
            evals
                .iter()
                .map(|e| (e.alpha, e.beta, e.error2(&p.points, mu0))),
        );
    }
    sweep.print(&format!("{web} sweep 1 (10 x 10)"), n);
    let errs: Vec<Option<f64>> = cells.iter().map(|c| c.2).collect();
    let Some(k) = argmin(&errs) else {
        println!("  {web}: no optimum");
        return;
    };
    let best = (cells[k].0, cells[k].1, cells[k].2.unwrap_or(f64::NAN));
    let alpha_axis = linspace(alo, ahi, PROFILE_POINTS);
    let beta_axis: Vec<f64> = linspace(blo.ln(), bhi.ln(), PROFILE_POINTS)
        .into_iter()
        .map(f64::exp)
        .collect();
    for which in 0..2 {
        let mut phase = Phase::default();
        let mut ev = Evaluator::new(&p).with_step_tolerance(FIT_STEP_TOLERANCE);
        let mut seen = Vec::new();
        let t = Instant::now();
        let mut chi2 = |a: f64, b: f64| {
            let e = ev.eval(a, b);
            let r = e.error2(&p.points, mu0);
            seen.push(e);
            r
        };
        if which == 0 {
            profile(&mut chi2, best, &alpha_axis, (blo, bhi), true);
        } else {
            let mut swapped = |b: f64, a: f64| chi2(a, b);
            profile(
                &mut swapped,
                (best.1, best.0, best.2),
                &beta_axis,
                (alo, ahi),
                false,
            );
        }
        let dt = t.elapsed().as_secs_f64();
        phase.add(&ev, &seen, dt);
        phase.print(&format!("{web} profile {}", ["alpha", "beta"][which]), n);
    }
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/paper-1999");
    let mut m = measure(&root, &Default::default()).expect("dataset");
    let only = std::env::var("FIT_BENCH_WEB").ok();
    if let Some(web) = &only {
        m.webs.retain(|w| &w.web_id == web);
    }
    let mut full = StudyConfig::default();
    full.fit.mu0_override.insert("web1".into(), 0.33);
    let mut paper = full.clone();
    paper.fit.mu0_sensitivity.clear();
    paper.fit.refine = false;
    paper.predict.points = 0;
    println!("webtraction fit benchmark: data/paper-1999, 8 webs, 50 um grid");
    let parts: &[(&str, &StudyConfig)] = if only.is_some() {
        &[("(a) paper mu0, both sweeps", &paper)]
    } else {
        &[
            ("(a) paper mu0, both sweeps", &paper),
            ("(b) whole study", &full),
        ]
    };
    let threads: &[usize] = if only.is_some() { &[1] } else { &[1, 2] };
    for &(label, cfg) in parts {
        for &threads in threads {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("pool");
            let t = Instant::now();
            let s = pool.install(|| run(&m, cfg));
            let dt = t.elapsed().as_secs_f64();
            println!(
                "  {label:28} {threads} thread(s): {dt:6.2} s, {:6} solves, {:7.0} solves/s, {} failed",
                s.solves,
                s.solves as f64 / dt,
                s.failed_solves
            );
        }
    }
    if only.is_some() {
        return;
    }
    println!("(c) one web's fit taken apart (one thread):");
    for web in ["web5", "web1"] {
        taken_apart(&m, &paper, web);
    }
}
