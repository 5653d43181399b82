//! Diagnosis benchmark: wall time of `diagnose::run` on a designed dataset of 5 webs with
//! 7–18 test points each and on data/paper-1999, on 1 and 2 threads, and its growth with
//! the number of webs (4, 8, 16). With `whole`, instead: the whole `webtraction run`
//! (ingest, fits, predictions, diagnosis, next tests, tables) on designed null datasets of
//! 8, 32, 64 and 128 webs of 8 points, its wall and CPU time per web and peak memory.
//!
//! Run: `cargo bench --bench diagnose` (about 4 min), `cargo bench --bench diagnose --
//! whole [N ...] [--keep]` (the sizes; 8 to 64 webs take about 12 min on 2 cores).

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

/// The whole run at 8, 32, 64 and 128 webs (the binary, as a lab runs it; CPU time and
/// peak memory from the child's resource usage).
fn whole_run_scaling(sizes: &[usize], keep: bool) {
    println!("webtraction run on designed null datasets, 8 points per web, all threads:");
    let exe = env!("CARGO_BIN_EXE_webtraction");
    for &webs in sizes {
        let base = std::env::temp_dir().join(format!(
            "webtraction-bench-whole-{webs}-{}",
            std::process::id()
        ));
        let (data, out) = (base.join("data"), base.join("out"));
        build_designed_dataset(&data, &Design::new(webs, vec![8], 9, Effect::None))
            .expect("designed dataset");
        let t = Instant::now();
        let status = std::process::Command::new("/usr/bin/time")
            .args(["-f", "%U %S %M", "-o"])
            .arg(base.join("usage"))
            .arg(exe)
            .args(["run", "--quiet", "--dataset"])
            .arg(&data)
            .arg("--out")
            .arg(&out)
            .stdout(std::process::Stdio::null())
            .status()
            .expect("webtraction run (needs /usr/bin/time)");
        let secs = t.elapsed().as_secs_f64();
        let usage = std::fs::read_to_string(base.join("usage")).unwrap_or_default();
        let f: Vec<f64> = usage
            .lines()
            .last()
            .unwrap_or("")
            .split_whitespace()
            .filter_map(|v| v.parse().ok())
            .collect();
        let (cpu, mb) = match f.as_slice() {
            [u, s, kb] => (u + s, kb / 1024.0),
            _ => (f64::NAN, f64::NAN),
        };
        println!(
            "  {webs:4} webs: {secs:7.1} s wall ({:.2} s per web), {cpu:7.1} s CPU ({:.2} s per web), {mb:6.0} MB peak, exit {}",
            secs / webs as f64,
            cpu / webs as f64,
            status.code().unwrap_or(-1)
        );
        if keep {
            println!("        dataset kept: {}", data.display());
        } else {
            let _ = std::fs::remove_dir_all(&base);
        }
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.iter().any(|a| a == "whole") {
        // `whole [N ...] [--keep]`: the sizes to run (default 8 32 64 128); --keep leaves
        // the datasets in the temporary folder (to profile a run).
        let sizes: Vec<usize> = args.iter().filter_map(|a| a.parse().ok()).collect();
        let sizes = if sizes.is_empty() {
            vec![8, 32, 64, 128]
        } else {
            sizes
        };
        return whole_run_scaling(&sizes, args.iter().any(|a| a == "--keep"));
    }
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
