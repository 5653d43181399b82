//! Roughness-stage benchmark: 100 height maps of 512 × 512 through levelling, height
//! parameters and the watershed feature parameters, on 1 and 2 threads; then the cost
//! per pixel against map size (the segmentation is linear in the points).
//!
//! The ingest path by map size: for maps of 1024², 2048², 4096², 8192² and 16384²
//! points (up to `ROUGHNESS_BENCH_LARGEST` points a side, when set), generated here and
//! written to a temporary X3P file, the whole path of one map — the X3P read with the
//! ingest reader, levelling, height parameters, the peaks, the pits — on a pool of 2
//! threads (`ROUGHNESS_BENCH_THREADS`, when set), with the time of each phase and the
//! peak resident set (`VmHWM` of /proc/self/status, reset through
//! /proc/self/clear_refs before each map) above the resident set before it, per
//! megapixel; with the CPU time of each phase (all threads, from /proc/self/stat), which
//! says how much of the wall time both threads worked on a machine shared with other
//! work. Each map goes through the path twice, a small one more often (16 Mpx in all), and
//! the fastest pass is shown;
//! the last line is the cost per pixel of the largest map against the smallest.
//! `ROUGHNESS_BENCH_INGEST_ONLY=1` runs the ingest path alone.
//!
//! Run: `cargo bench --bench roughness`.

use std::time::Instant;

use rayon::prelude::*;
use webtraction::ingest::read_x3p;
use webtraction::rng::Rng;
use webtraction::stats::roughness::{
    height_parameters, level_in_place, roughness, significant_peaks, significant_pits,
    FeatureOptions,
};

/// A rough surface: white noise smoothed by a 5-point box filter twice, plus 200 bumps.
fn surface(n: usize, seed: u64) -> Vec<f64> {
    let mut r = Rng::new(seed);
    let mut z: Vec<f64> = (0..n * n).map(|_| r.normal() * 1e-7).collect();
    // Each pass reads the heights before it (the rows above and the current row are
    // kept as they were; the row below is not yet written).
    for _ in 0..2 {
        let mut above = z[..n].to_vec();
        for y in 1..n - 1 {
            let row = z[y * n..(y + 1) * n].to_vec();
            for x in 1..n - 1 {
                let k = y * n + x;
                z[k] = (row[x] + row[x - 1] + row[x + 1] + above[x] + z[k + n]) / 5.0;
            }
            above = row;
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

/// CPU time of the process so far, user and system, all threads (s; 0 where /proc is
/// not Linux's). The clock ticks of /proc/self/stat are USER_HZ = 100 a second.
fn cpu_seconds() -> f64 {
    std::fs::read_to_string("/proc/self/stat")
        .ok()
        .and_then(|s| {
            // The fields after the command name (which may hold spaces): state is
            // field 3, utime 14 and stime 15.
            let rest: Vec<&str> = s[s.rfind(')')? + 1..].split_whitespace().collect();
            let ticks = |k: usize| rest.get(k)?.parse::<f64>().ok();
            Some((ticks(11)? + ticks(12)?) / 100.0)
        })
        .unwrap_or(0.0)
}

/// Peak resident bytes above the start of `f` (None where /proc is not Linux's).
fn peak_above<T>(f: impl FnOnce() -> T) -> (Option<u64>, T) {
    let before = std::fs::write("/proc/self/clear_refs", "5")
        .ok()
        .and_then(|()| status_bytes("VmRSS:"));
    let r = f();
    let peak = before.and_then(|b| Some(status_bytes("VmHWM:")?.saturating_sub(b)));
    (peak, r)
}

/// Phases and peak memory of reading and reducing one n × n X3P map (int16 heights, as
/// the instruments and the embedded dataset write them), as ingest does it: the map is
/// read, then reduced in place.
///
/// A map is read and reduced twice, a small one more often (at least [`POINTS_PER_SIZE`] points in
/// all) and the fastest pass is reported, so that the cost per pixel of a 1024² map is
/// not one tenth of a second on a shared machine. Returns the wall time per pixel (ns).
fn ingest_path(n: usize, dir: &std::path::Path, pool: &rayon::ThreadPool) -> f64 {
    let z = surface(n, 7);
    let bytes = webtraction::synth::writers::x3p_bytes(n, n, 1e-6, 1e-6, &z, "2026-01-01");
    drop(z);
    let path = dir.join(format!("map{n}.x3p"));
    std::fs::write(&path, &bytes).expect("temp file");
    drop(bytes);
    let opts = FeatureOptions::default();
    let passes = POINTS_PER_SIZE.div_ceil(n * n).max(2);
    let pass = || {
        peak_above(|| {
            pool.install(|| {
                let (mut t, mut cpu) = ([0.0; 5], [0.0; 5]);
                let (mut clock, mut used) = (Instant::now(), cpu_seconds());
                let mut lap = |k: usize| {
                    t[k] = clock.elapsed().as_secs_f64();
                    cpu[k] = cpu_seconds() - used;
                    clock = Instant::now();
                    used = cpu_seconds();
                };
                let m = read_x3p(&path).expect("own X3P");
                lap(0);
                let mut z = m.z;
                assert!(level_in_place(m.nx, m.ny, m.dx, m.dy, &mut z));
                lap(1);
                let threshold = opts.wolf_fraction * height_parameters(&z).sz;
                lap(2);
                let peaks = significant_peaks(m.nx, m.ny, &z, threshold, opts.exclude_border);
                lap(3);
                let pits = significant_pits(m.nx, m.ny, &z, threshold, opts.exclude_border);
                lap(4);
                let top5 = |v: &[f64]| v.iter().take(5).sum::<f64>() / v.len().clamp(1, 5) as f64;
                let found = format!(
                    "{} peaks, {} pits, S5p {:.6} um, S5v {:.6} um",
                    peaks.len(),
                    pits.len(),
                    top5(&peaks) * 1e6,
                    top5(&pits) * 1e6
                );
                (t, cpu, found)
            })
        })
    };
    // The peak of the first pass: later ones find the memory already resident.
    let (peak, first) = pass();
    let wall = |r: &([f64; 5], [f64; 5], String)| r.0.iter().sum::<f64>();
    let (t, cpu, found) =
        (1..passes).map(|_| pass().1).fold(
            first,
            |best, r| if wall(&r) < wall(&best) { r } else { best },
        );
    let _ = std::fs::remove_file(&path);
    let mp = (n * n) as f64 / 1e6;
    let total: f64 = t.iter().sum();
    let phases = |t: &[f64; 5]| {
        format!(
            "read {:6.2} level {:5.2} heights {:5.2} peaks {:6.2} pits {:6.2} s",
            t[0], t[1], t[2], t[3], t[4]
        )
    };
    let cpu_total: f64 = cpu.iter().sum();
    let per_pixel = total * 1e9 / (n * n) as f64;
    println!(
        "  {n:5} x {n:<5} {total:6.2} s {per_pixel:5.0} ns/pixel | {} | {found} | best of {passes}",
        phases(&t)
    );
    println!(
        "  {:13} cpu {cpu_total:6.2} s ({:3.1} per s) | {}",
        "",
        cpu_total / total,
        phases(&cpu)
    );
    match peak {
        Some(peak) => println!(
            "  {:13} peak {:8.1} MB  {:6.1} MB per megapixel ({:4.1} bytes/pixel)",
            "",
            peak as f64 / 1e6,
            peak as f64 / 1e6 / mp,
            peak as f64 / (n * n) as f64
        ),
        None => println!("  {:13} peak memory: /proc/self/status not available", ""),
    }
    per_pixel
}

/// The points read and reduced at each size of the ingest path: a 1024² map 16 times.
const POINTS_PER_SIZE: usize = 1 << 24;

fn main() {
    let n = 512;
    if std::env::var("ROUGHNESS_BENCH_INGEST_ONLY").is_err() {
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
    }
    let threads = std::env::var("ROUGHNESS_BENCH_THREADS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2usize);
    println!(
        "the ingest path of one map by size ({threads} thread(s); peak above the resident set before it):"
    );
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    let dir = std::env::temp_dir().join(format!("webtraction-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let largest = std::env::var("ROUGHNESS_BENCH_LARGEST")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(16384usize);
    let sizes: Vec<(usize, f64)> = [1024usize, 2048, 4096, 8192, 16384]
        .into_iter()
        .filter(|&n| n <= largest)
        .map(|n| (n, ingest_path(n, &dir, &pool)))
        .collect();
    if let [(n0, first), .., (n1, last)] = sizes[..] {
        println!(
            "cost per pixel at {n1}^2 against {n0}^2: {:.2} (1 is linear in the points)",
            last / first
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
