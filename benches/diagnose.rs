//! Diagnosis benchmark: wall time of `diagnose::run` on a designed dataset of 5 webs with
//! 7–18 test points each and on data/paper-1999, on 1 and 2 threads, and its growth with
//! the number of webs (4, 8, 16). With `whole`, instead: the whole `webtraction run`
//! (ingest, fits, predictions, diagnosis, next tests, tables) on designed null datasets of
//! 8, 32, 64 and 128 webs of 8 points, its wall and CPU time per web and peak memory.
//! With `incremental`: `webtraction run` on a copy of data/paper-1999 after one new
//! traction log, against a full run of the same files, wall and CPU time.
//!
//! Run: `cargo bench --bench diagnose` (about 4 min), `cargo bench --bench diagnose --
//! whole [N ...] [--keep]` (the sizes; 8 to 64 webs took 3.7 min and 128 webs 4.4 min on
//! 2 cores on 2026-12-24),
//! `cargo bench --bench diagnose -- incremental [R]` (R rounds, default 3; about 1 min
//! each).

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
    for &webs in sizes {
        let base = std::env::temp_dir().join(format!(
            "webtraction-bench-whole-{webs}-{}",
            std::process::id()
        ));
        let (data, out) = (base.join("data"), base.join("out"));
        build_designed_dataset(&data, &Design::new(webs, vec![8], 9, Effect::None))
            .expect("designed dataset");
        let args: Vec<&std::ffi::OsStr> = vec![
            "--quiet".as_ref(),
            "--dataset".as_ref(),
            data.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
        ];
        let (secs, cpu, mb, code) = timed_run(&args, &base.join("usage"));
        println!(
            "  {webs:4} webs: {secs:7.1} s wall ({:.2} s per web), {cpu:7.1} s CPU ({:.2} s per web), {mb:6.0} MB peak, exit {}",
            secs / webs as f64,
            cpu / webs as f64,
            code
        );
        if keep {
            println!("        dataset kept: {}", data.display());
        } else {
            let _ = std::fs::remove_dir_all(&base);
        }
    }
}

/// Wall and CPU seconds and peak MB of `webtraction run` with `args`, and its exit code
/// (CPU time and peak memory from the child's resource usage).
fn timed_run(args: &[&std::ffi::OsStr], usage: &Path) -> (f64, f64, f64, i32) {
    let t = Instant::now();
    let status = std::process::Command::new("/usr/bin/time")
        .args(["-f", "%U %S %M", "-o"])
        .arg(usage)
        .arg(env!("CARGO_BIN_EXE_webtraction"))
        .arg("run")
        .args(args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .expect("webtraction run (needs /usr/bin/time)");
    let secs = t.elapsed().as_secs_f64();
    let text = std::fs::read_to_string(usage).unwrap_or_default();
    let f: Vec<f64> = text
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
    (secs, cpu, mb, status.code().unwrap_or(-1))
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("folder");
    for e in std::fs::read_dir(from).expect("dataset folder") {
        let p = e.expect("entry").path();
        let dst = to.join(p.file_name().expect("name"));
        if p.is_dir() {
            copy_dir(&p, &dst);
        } else {
            std::fs::copy(&p, &dst).expect("copy");
        }
    }
}

/// The paper's run after one new traction log (web 1 tested again at 0.51 m/s under a
/// new test id) against a full run of the same files, `rounds` times, alternating.
fn incremental(rounds: usize) {
    println!(
        "webtraction run on data/paper-1999 (pipelines/paper-1999.toml), all threads: one new \
         traction log, incremental against full"
    );
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    let pipeline = repo.join("pipelines/paper-1999.toml");
    let mut ratios = Vec::new();
    for round in 0..rounds {
        let base = std::env::temp_dir().join(format!(
            "webtraction-bench-incremental-{}-{round}",
            std::process::id()
        ));
        let ds = base.join("data");
        copy_dir(&repo.join("data/paper-1999"), &ds);
        let (inc, full) = (base.join("inc"), base.join("full"));
        let usage = base.join("usage");
        let run = |out: &Path, extra: &[&str]| {
            let mut a: Vec<&std::ffi::OsStr> = vec![
                pipeline.as_os_str(),
                "--dataset".as_ref(),
                ds.as_os_str(),
                "--out".as_ref(),
                out.as_os_str(),
            ];
            a.extend(extra.iter().map(|s| s.as_ref() as &std::ffi::OsStr));
            timed_run(&a, &usage)
        };
        let first = run(&inc, &[]);
        let log = std::fs::read_to_string(ds.join("traction/web1/web1-v0.51.csv")).expect("log");
        std::fs::write(
            ds.join("traction/web1/web1-v0.51-again.csv"),
            log.replace("test_id = web1-v0.51", "test_id = web1-v0.51-again"),
        )
        .expect("new log");
        let again = run(&inc, &[]);
        let all = run(&full, &["--full"]);
        let manifest =
            std::fs::read_to_string(inc.join("current/manifest.json")).unwrap_or_default();
        let reused = serde_json::from_str::<serde_json::Value>(&manifest)
            .ok()
            .and_then(|m| m["run"]["reused"].as_array().map(|v| v.len()))
            .unwrap_or(0);
        println!(
            "  round {round}: first run {:5.1} s; after the new log {:5.1} s wall, {:5.1} s CPU \
             ({reused} webs reused, exit {}); full run {:5.1} s wall, {:5.1} s CPU (exit {}): \
             {:4.1} % of the wall time, {:4.1} % of the CPU time",
            first.0,
            again.0,
            again.1,
            again.3,
            all.0,
            all.1,
            all.3,
            100.0 * again.0 / all.0,
            100.0 * again.1 / all.1
        );
        ratios.push((again.0 / all.0, again.1 / all.1));
        let _ = std::fs::remove_dir_all(&base);
    }
    let mean = |f: fn(&(f64, f64)) -> f64| ratios.iter().map(f).sum::<f64>() / ratios.len() as f64;
    println!(
        "  mean: {:.1} % of the wall time, {:.1} % of the CPU time of a full run",
        100.0 * mean(|r| r.0),
        100.0 * mean(|r| r.1)
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.iter().any(|a| a == "incremental") {
        let rounds = args
            .iter()
            .filter_map(|a| a.parse().ok())
            .next()
            .unwrap_or(3);
        return incremental(rounds);
    }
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
