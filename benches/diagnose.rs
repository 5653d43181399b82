//! Diagnosis benchmark (issue 8): wall time of `diagnose::run` on a designed dataset of
//! 5 webs with 7–18 test points each and on data/paper-1999, on 1 and 2 threads, and the
//! finite-difference noise of the model's Fc/Fb against the step (which sets the LM steps).
//!
//! Run: `cargo bench --bench diagnose`.

use std::path::Path;
use std::time::Instant;

use webtraction::diagnose::{self, data::web_data, DiagnoseConfig};
use webtraction::fit::study::StudyConfig;
use webtraction::fit::Evaluator;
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
    let design = Design {
        webs: 5,
        points: vec![7, 10, 12, 15, 18],
        seed: 5,
        effect: Effect::None,
    };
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
    // Finite-difference noise: d(Fc/Fb)/d(alpha) by forward differences of relative step h
    // at one web's points; the spread between steps shows truncation (large h) and
    // solver noise (small h).
    let m = measure(&dir, &Default::default()).expect("dataset");
    let data = web_data(&m, &[("web1".to_string(), 0.2)], &cfg.fit);
    let w = &data[0];
    let mut ev = Evaluator::new(&w.problem);
    let (a, b) = (4e-6, 25e3);
    let base = ev.eval(a, b);
    println!(
        "  FD derivative of Fc/Fb in alpha (um) at web1's points, alpha = 4 um, beta = 25 kPa:"
    );
    for h in [1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7] {
        let e = ev.eval(a * (1.0 + h), b);
        let d: Vec<String> = base
            .ratios
            .iter()
            .zip(&e.ratios)
            .take(4)
            .map(|(r0, r1)| match (r0, r1) {
                (Some(r0), Some(r1)) => format!("{:10.6}", (r1 - r0) / (a * h * 1e6)),
                _ => "    failed".into(),
            })
            .collect();
        println!("    relative step {h:7.0e}: {}", d.join(" "));
    }
    let _ = std::fs::remove_dir_all(&dir);
}
