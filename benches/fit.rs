//! Fitting benchmark (issue 4): wall time and solves per second on 1 and 2 threads of
//! (a) the fit of all eight webs at the paper's μ0 (both 10 × 10 sweeps) and
//! (b) the whole study (four further μ0 values, refinement, intervals, predictions).
//!
//! Run: `cargo bench --bench fit`.

use std::path::Path;
use std::time::Instant;

use webtraction::fit::study::{run, StudyConfig};
use webtraction::pipeline::ingest::measure;

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/paper-1999");
    let m = measure(&root, &Default::default()).expect("dataset");
    let mut full = StudyConfig::default();
    full.fit.mu0_override.insert("web1".into(), 0.33);
    let mut paper = full.clone();
    paper.fit.mu0_sensitivity.clear();
    paper.fit.refine = false;
    paper.predict.points = 0;
    println!("webtraction fit benchmark: data/paper-1999, 8 webs, 50 um grid");
    for (label, cfg) in [
        ("(a) paper mu0, both sweeps", &paper),
        ("(b) whole study", &full),
    ] {
        for threads in [1, 2] {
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
}
