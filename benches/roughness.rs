//! Roughness-stage benchmark (issue 3): 100 height maps of 512 × 512 through levelling,
//! height parameters and the watershed feature parameters, on 1 and 2 threads; then the
//! cost per pixel against map size (the segmentation is one sort plus union–find).
//!
//! Peak memory: for maps of 1024², 2048² and 4096² points (and of
//! `ROUGHNESS_BENCH_LARGEST` points a side, when set), the whole ingest path of one map —
//! an X3P file read with the ingest reader, then levelling, height and feature parameters
//! — with the peak resident set (`VmHWM` of /proc/self/status, reset through
//! /proc/self/clear_refs before each map) above the resident set before it, per megapixel.
//!
//! Run: `cargo bench --bench roughness`.

use std::time::Instant;

use rayon::prelude::*;
use webtraction::ingest::read_x3p;
use webtraction::rng::Rng;
use webtraction::stats::roughness::{roughness, roughness_owned, FeatureOptions};

/// A rough surface: white noise smoothed by a 5-point box filter twice, plus 200 bumps.
fn surface(n: usize, seed: u64) -> Vec<f64> {
    let mut r = Rng::new(seed);
    let mut z: Vec<f64> = (0..n * n).map(|_| r.normal() * 1e-7).collect();
    for _ in 0..2 {
        let src = z.clone();
        for y in 1..n - 1 {
            for x in 1..n - 1 {
                let k = y * n + x;
                z[k] = (src[k] + src[k - 1] + src[k + 1] + src[k - n] + src[k + n]) / 5.0;
            }
        }
    }
    for _ in 0..200 {
        let (cx, cy, h) = (
            r.uniform() * n as f64,
            r.uniform() * n as f64,
            (r.uniform() - 0.4) * 2e-6,
        );
        let (x0, x1) = ((cx as usize).saturating_sub(8), (cx as usize + 9).min(n));
        let (y0, y1) = ((cy as usize).saturating_sub(8), (cy as usize + 9).min(n));
        for y in y0..y1 {
            for x in x0..x1 {
                let d2 = (x as f64 - cx).powi(2) + (y as f64 - cy).powi(2);
                z[y * n + x] += h * (-d2 / 9.0).exp();
            }
        }
    }
    z
}

fn run(maps: &[Vec<f64>], n: usize, threads: usize) -> f64 {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    let opts = FeatureOptions::default();
    let t = Instant::now();
    let found: usize = pool.install(|| {
        maps.par_iter()
            .map(|z| roughness(n, n, 1e-6, 1e-6, z, &opts).map_or(0, |r| r.peaks_found))
            .sum()
    });
    assert!(found > 0);
    t.elapsed().as_secs_f64()
}

/// A `VmRSS`/`VmHWM`-style line of /proc/self/status, in bytes.
fn status_bytes(key: &str) -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with(key))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Peak resident bytes above the start of `f` (None where /proc is not Linux's).
fn peak_above(f: impl FnOnce() -> usize) -> Option<(u64, usize)> {
    std::fs::write("/proc/self/clear_refs", "5").ok()?;
    let before = status_bytes("VmRSS:")?;
    let r = f();
    let peak = status_bytes("VmHWM:")?;
    Some((peak.saturating_sub(before), r))
}

/// Peak memory of reading and reducing one n × n X3P map (int16 heights, as the
/// instruments and the embedded dataset write them).
fn memory(n: usize, dir: &std::path::Path) {
    let z = surface(n, 7);
    let bytes = webtraction::synth::writers::x3p_bytes(n, n, 1e-6, 1e-6, &z, "2026-01-01");
    drop(z);
    let path = dir.join(format!("map{n}.x3p"));
    std::fs::write(&path, &bytes).expect("temp file");
    drop(bytes);
    let opts = FeatureOptions::default();
    let t = Instant::now();
    let r = peak_above(|| {
        // As ingest does it: the map is read, then reduced in place.
        let m = read_x3p(&path).expect("own X3P");
        roughness_owned(m.nx, m.ny, m.dx, m.dy, m.z, &opts).map_or(0, |r| r.peaks_found)
    });
    let secs = t.elapsed().as_secs_f64();
    let _ = std::fs::remove_file(&path);
    let mp = (n * n) as f64 / 1e6;
    match r {
        Some((peak, found)) => println!(
            "  {n:5} x {n:<5} peak {:8.1} MB  {:6.1} MB per megapixel ({:4.1} bytes/pixel)  {secs:6.1} s  {found} peaks",
            peak as f64 / 1e6,
            peak as f64 / 1e6 / mp,
            peak as f64 / (n * n) as f64
        ),
        None => println!("  {n:5} x {n:<5} peak memory: /proc/self/status not available"),
    }
}

fn main() {
    let n = 512;
    let maps: Vec<Vec<f64>> = (0..100).map(|k| surface(n, k)).collect();
    println!("webtraction roughness benchmark: 100 maps of {n} x {n}");
    for threads in [1, 2] {
        let best = (0..3)
            .map(|_| run(&maps, n, threads))
            .fold(f64::INFINITY, f64::min);
        println!(
            "  {threads} thread(s): {:.2} s, {:.1} maps/s",
            best,
            100.0 / best
        );
    }
    println!("cost against map size (1 thread, 10 maps each):");
    for n in [256usize, 512, 1024, 2048] {
        let maps: Vec<Vec<f64>> = (0..10).map(|k| surface(n, 100 + k)).collect();
        let t = run(&maps, n, 1) / 10.0;
        let px = (n * n) as f64;
        println!(
            "  {n:5} x {n:<5} {:8.1} ms/map  {:6.1} ns/pixel  {:6.2} ns/(pixel log2 N)",
            t * 1e3,
            t * 1e9 / px,
            t * 1e9 / px / px.log2()
        );
    }
    println!(
        "peak memory of read + roughness per map (1 thread; above the resident set before it):"
    );
    let dir = std::env::temp_dir().join(format!("webtraction-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let mut sizes = vec![1024usize, 2048, 4096];
    if let Some(n) = std::env::var("ROUGHNESS_BENCH_LARGEST")
        .ok()
        .and_then(|v| v.parse().ok())
    {
        sizes.push(n);
    }
    for n in sizes {
        memory(n, &dir);
    }
    let _ = std::fs::remove_dir_all(&dir);
}
