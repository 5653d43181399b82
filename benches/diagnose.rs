//! Diagnosis benchmark: wall time of `diagnose::run` on a designed dataset of 5 webs with
//! 7–18 test points each and on data/paper-1999, on 1 and 2 threads, and its growth with
//! the number of webs (4, 8, 16).
//!
//! Run: `cargo bench --bench diagnose`.

use std::path::Path;
use std::time::Instant;

use webtraction::diagnose::{self, DiagnoseConfig};
use webtraction::fit::study::StudyConfig;
use webtraction::pipeline::ingest::measure;
use webtraction::synth::design::{build_designed_dataset, Design, Effect};

fn time(label: &str, root: &Path, cfg: &StudyConfig, dcfg: &DiagnoseConfig) {
    let m = measure(root, &Default::default()).expect("dataset");
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        let t = Instant::now();
        let d = pool
            .install(|| diagnose::run(&m, cfg, dcfg))
            .expect("diagnosis");
        println!(
            "  {label:34} {threads} thread(s): {:6.1} s, {} webs, {} points, {} solves ({} failed), dataset cause {}",
            t.elapsed().as_secs_f64(),
            d.webs,
            d.points,
            d.solves,
            d.failed_solves,
            d.rows[0].cause
        );
    }
}

fn main() {
    println!("webtraction diagnose benchmark");
    let dir =
        std::env::temp_dir().join(format!("webtraction-bench-diagnose-{}", std::process::id()));
    let design = Design::new(5, vec![7, 10, 12, 15, 18], 5, Effect::None);
    build_designed_dataset(&dir, &design).expect("designed dataset");
    time(
        "designed: 5 webs, 7-18 points each",
        &dir,
        &StudyConfig::default(),
        &DiagnoseConfig::default(),
    );
    let paper = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/paper-1999");
    let pipeline = webtraction::config::pipeline::load(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/paper-1999.toml"),
    )
    .expect("pipeline file");
    let cfg = pipeline.study();
    time(
        "data/paper-1999 (8 webs)",
        &paper,
        &cfg,
        &pipeline.config.diagnose,
    );
    // Scaling in the number of webs (8 points each, null data, 2 threads): the fits are
    // per web, the shared parameters' held-out estimates a Schur-complement step per web
    // and the null simulation per scope, so the time per web should stay flat.
    for webs in [4, 8, 16] {
        let d = std::env::temp_dir().join(format!(
            "webtraction-bench-diagnose-{webs}-{}",
            std::process::id()
        ));
        build_designed_dataset(&d, &Design::new(webs, vec![8], 9, Effect::None))
            .expect("designed dataset");
        let m = measure(&d, &Default::default()).expect("dataset");
        let t = Instant::now();
        let r = diagnose::run(&m, &StudyConfig::default(), &DiagnoseConfig::default())
            .expect("diagnosis");
        let secs = t.elapsed().as_secs_f64();
        println!(
            "  scaling: {webs:3} webs x 8 points: {secs:6.1} s ({:.2} s per web), dataset cause {}",
            secs / webs as f64,
            r.rows[0].cause
        );
        let _ = std::fs::remove_dir_all(&d);
    }
    let _ = std::fs::remove_dir_all(&dir);
}
