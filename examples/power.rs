//! Power study of the diagnosis (issue 8): the false-positive rate over null seeds, the
//! detection rate of each hidden effect at its test strength, and the smallest strength at
//! which each effect is still found 9 times in 10, in units of the point standard
//! deviation (RMS over the design points of the effect's change in μd, over σ = 0.0051).
//! Prints a markdown table.
//!
//! Run: `cargo run --release --example power -- [--seeds 20] [--scan-seeds 10]
//! [--effects none,friction-load,humidity,air-temperature,entry-tension,side-leakage,
//! permeability,contact-gt,inertia] [--no-scan] [--up]` (`--up`: only the scan towards
//! stronger effects, for those a full run found less than 9 in 10 at the test strength).

use rayon::prelude::*;
use webtraction::diagnose::{self, DiagnoseConfig};
use webtraction::fit::study::StudyConfig;
use webtraction::pipeline::ingest::measure;
use webtraction::synth::design::{build_designed_dataset, Design, DesignSummary, Effect};

/// (effect, test strength, webs, points per web, weaker strengths to scan (strongest
/// first), stronger strengths to scan when the test strength is found less than 9 in 10
/// (weakest first)).
type Row = (&'static str, f64, usize, usize, [f64; 4], [f64; 3]);
const EFFECTS: [Row; 9] = [
    ("none", 0.0, 3, 8, [0.0; 4], [0.0; 3]),
    (
        "friction-load",
        0.7,
        3,
        9,
        [0.8, 0.85, 0.9, 0.95],
        [0.6, 0.5, 0.4],
    ),
    (
        "humidity",
        0.04,
        3,
        8,
        [0.03, 0.02, 0.015, 0.01],
        [0.06, 0.08, 0.1],
    ),
    (
        "air-temperature",
        60.0,
        4,
        12,
        [45.0, 30.0, 20.0, 10.0],
        [80.0, 100.0, 120.0],
    ),
    (
        "entry-tension",
        0.45,
        3,
        8,
        [0.4, 0.35, 0.3, 0.25],
        [0.5, 0.55, 0.6],
    ),
    (
        "side-leakage",
        0.025,
        3,
        8,
        [0.035, 0.05, 0.07, 0.1],
        [0.02, 0.015, 0.01],
    ),
    (
        "permeability",
        1e-17,
        3,
        9,
        [5e-18, 3e-18, 2e-18, 1e-18],
        [1.5e-17, 2e-17, 3e-17],
    ),
    (
        "contact-gt",
        2.5,
        3,
        10,
        [2.0, 1.5, 1.0, 0.75],
        [3.0, 3.5, 4.0],
    ),
    ("inertia", 4.0, 4, 12, [3.0, 2.0, 1.5, 1.0], [4.5, 5.0, 6.0]),
];

/// Found: the cause (and parameter) the test of that effect requires.
fn found(effect: &str, strength: f64, d: &diagnose::Diagnosis) -> bool {
    let r = &d.rows[0];
    match effect {
        "none" => r.cause == "none",
        "friction-load" => {
            r.cause == "friction-load" && r.estimate.is_some_and(|n| (n - strength).abs() <= 0.1)
        }
        "humidity" => {
            r.cause == "unexplained" && r.covariate.as_deref() == Some("relative_humidity")
        }
        // Named for the dataset, and k within a factor of 2 at every web.
        "permeability" => {
            r.cause == "permeability"
                && d.rows[1..].iter().all(|w| {
                    w.cause == "permeability"
                        && w.estimate
                            .is_some_and(|k| k / strength < 2.0 && strength / k < 2.0)
                })
        }
        other => r.cause == other,
    }
}

fn trial(
    effect: &str,
    strength: f64,
    webs: usize,
    points: usize,
    seed: u64,
) -> (bool, DesignSummary, String) {
    let dir = std::env::temp_dir().join(format!(
        "webtraction-power-{}-{effect}-{strength}-{seed}",
        std::process::id()
    ));
    let design = Design {
        webs,
        points: vec![points],
        seed,
        effect: Effect::parse(effect, strength).expect("known effect"),
    };
    let s = build_designed_dataset(&dir, &design).expect("dataset");
    let m = measure(&dir, &Default::default()).expect("measure");
    let d =
        diagnose::run(&m, &StudyConfig::default(), &DiagnoseConfig::default()).expect("diagnosis");
    let _ = std::fs::remove_dir_all(&dir);
    (found(effect, strength, &d), s, d.rows[0].cause.clone())
}

/// One strength of a scan: (seeds found, mean effect RMS / σ) over seeds 5001….
fn scan_step(effect: &str, st: f64, webs: usize, points: usize, seeds: u64) -> (usize, f64) {
    let trials: Vec<_> = (1..=seeds)
        .into_par_iter()
        .map(|seed| trial(effect, st, webs, points, 5000 + seed))
        .collect();
    let h = trials.iter().filter(|t| t.0).count();
    let r = trials
        .iter()
        .map(|t| t.1.effect_rms_over_sigma)
        .sum::<f64>()
        / seeds as f64;
    eprintln!("  {effect} at {st}: {h}/{seeds} (RMS/sigma {r:.2})");
    (h, r)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |k: &str| {
        args.iter()
            .position(|a| a == k)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let seeds: u64 = arg("--seeds").and_then(|v| v.parse().ok()).unwrap_or(20);
    let scan_seeds: u64 = arg("--scan-seeds")
        .and_then(|v| v.parse().ok())
        .unwrap_or(10);
    let scan = !args.iter().any(|a| a == "--no-scan");
    // `--up`: only the stronger strengths (for effects whose test strength a full run
    // found less than 9 in 10); no rates.
    let up_only = args.iter().any(|a| a == "--up");
    let seeds = if up_only { 0 } else { seeds };
    let wanted: Vec<String> = arg("--effects")
        .map(|v| v.split(',').map(str::to_string).collect())
        .unwrap_or_else(|| EFFECTS.iter().map(|e| e.0.to_string()).collect());
    let t0 = std::time::Instant::now();
    println!("| effect | test strength | effect RMS / σ (mean) | seeds | found | rate | causes named | smallest strength found ≥ 9/10 (RMS / σ) |");
    println!("|---|---|---|---|---|---|---|---|");
    for (effect, strength, webs, points, ladder, up) in EFFECTS {
        if !wanted.iter().any(|w| w == effect) {
            continue;
        }
        let te = std::time::Instant::now();
        let mut hits = 0;
        let mut rms = 0.0;
        let mut causes: std::collections::BTreeMap<String, usize> = Default::default();
        // Seeds in parallel (each diagnosis is deterministic for any number of threads).
        let trials: Vec<_> = (1..=seeds)
            .into_par_iter()
            .map(|seed| trial(effect, strength, webs, points, 1000 + seed))
            .collect();
        for (ok, s, cause) in trials {
            hits += ok as usize;
            rms += s.effect_rms_over_sigma;
            *causes.entry(cause).or_default() += 1;
        }
        eprintln!(
            "  {effect} at {strength}: {hits}/{seeds} ({:.0} s)",
            te.elapsed().as_secs_f64()
        );
        // The smallest strength found 9 in 10: the test strength when its own rate reaches
        // 90 %, then down the ladder while it holds.
        let reached = !up_only && hits as f64 >= 0.9 * seeds as f64;
        let mut smallest = if reached {
            format!("{strength} ({:.1})", rms / seeds as f64)
        } else {
            format!("above {}", up[up.len() - 1])
        };
        // Below 9 in 10 at the test strength: stronger, until 9 in 10 is reached.
        if scan && effect != "none" {
            // Towards stronger effects until 9 in 10 holds, or weaker while it does.
            let steps: &[f64] = if reached { &ladder } else { &up };
            for &st in steps {
                let (h, r) = scan_step(effect, st, webs, points, scan_seeds);
                let holds = h as f64 >= 0.9 * scan_seeds as f64;
                if holds {
                    smallest = format!("{st} ({r:.1})");
                }
                if holds != reached {
                    break;
                }
            }
        }
        let named: Vec<String> = causes.iter().map(|(c, n)| format!("{c} {n}")).collect();
        let per = |x: f64| {
            if seeds == 0 {
                "–".to_string()
            } else {
                format!("{:.2}", x / seeds as f64)
            }
        };
        println!(
            "| {effect} | {strength} | {} | {seeds} | {hits} | {} % | {} | {} |",
            per(rms),
            per(100.0 * hits as f64),
            named.join(", "),
            if effect == "none" {
                "–".to_string()
            } else {
                smallest
            }
        );
    }
    eprintln!("power study: {:.0} s", t0.elapsed().as_secs_f64());
}
