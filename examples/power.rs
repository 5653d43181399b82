//! Power study of the diagnosis: the rate at which the rule names a cause on null data
//! (its level) and the rate at which it names each hidden effect, beside the power of the
//! most powerful test of that very effect against the baseline (Neyman–Pearson: the truth
//! known, one-sided at the same level). That limit is computed per seed from the
//! noise-free dataset: its baseline χ² (α, β refitted, in units of each point's standard
//! error) is the noncentrality λ, and the limit's power is Φ(√λ − z₀.₉₅). The rule pays
//! for not knowing the alternative (seven candidates, Westfall–Young) and for telling it
//! from its rivals, so its rate is below that limit; the ratio says how far.
//!
//! Run: `cargo run --release --example power -- [--seeds 6] [--null-seeds 40]
//! [--effects none,friction-load,...]`. Prints a markdown table (docs/power.md).

use rayon::prelude::*;
use webtraction::diagnose::{self, DiagnoseConfig};
use webtraction::fit::study::StudyConfig;
use webtraction::pipeline::ingest::measure;
use webtraction::synth::design::{build_designed_dataset, Design, DesignSummary, Effect};

/// (effect, strength, webs, points per web). The designs differ from the integration
/// tests' seeds (these use 7001…, the tests 11…91) and, for side leakage, put the only
/// affected web among four.
type Row = (&'static str, f64, usize, usize);
const EFFECTS: [Row; 10] = [
    ("none", 0.0, 3, 8),
    ("friction-load", 0.85, 3, 9),
    ("humidity", 0.04, 3, 8),
    ("air-temperature", 60.0, 4, 12),
    ("entry-tension", 0.45, 3, 8),
    ("side-leakage", 0.025, 3, 8),
    ("side-leakage", 0.02, 4, 12),
    ("permeability", 1e-17, 3, 9),
    ("contact-gt", 2.5, 3, 10),
    ("inertia", 4.0, 4, 12),
];

/// Found: the cause (and parameter) the test of that effect requires.
fn found(effect: &str, strength: f64, d: &diagnose::Diagnosis) -> bool {
    let r = &d.rows[0];
    let estimate = r.parameters.first().map(|p| p.value);
    match effect {
        "none" => r.cause == "none",
        "friction-load" => {
            r.cause == "friction-load" && estimate.is_some_and(|n| (n - strength).abs() <= 0.1)
        }
        "humidity" => {
            r.cause == "unexplained" && r.covariate.as_deref() == Some("relative_humidity")
        }
        other => r.cause == other,
    }
}

struct Trial {
    found: bool,
    /// Any catalogue cause named at the dataset scope (the level's event).
    named: bool,
    cause: String,
    summary: DesignSummary,
    lambda: f64,
}

fn design(effect: &str, strength: f64, webs: usize, points: usize, seed: u64) -> Design {
    let e = Effect::parse(effect, strength).expect("known effect");
    Design::new(webs, vec![points], seed, e)
}

fn diagnose_design(
    d: &Design,
    tag: &str,
    cfg: &DiagnoseConfig,
) -> (diagnose::Diagnosis, DesignSummary) {
    let dir = std::env::temp_dir().join(format!("webtraction-power-{}-{tag}", std::process::id()));
    let s = build_designed_dataset(&dir, d).expect("dataset");
    let m = measure(&dir, &Default::default()).expect("measure");
    let out = diagnose::run(&m, &StudyConfig::default(), cfg).expect("diagnosis");
    let _ = std::fs::remove_dir_all(&dir);
    (out, s)
}

fn trial(effect: &str, strength: f64, webs: usize, points: usize, seed: u64) -> Trial {
    let tag = format!("{effect}-{strength}-{webs}-{seed}");
    let mut truth = design(effect, strength, webs, points, seed);
    truth.noise = 0.0;
    // The limit needs only the baseline's misfit of the truth: no candidates.
    let baseline_only = DiagnoseConfig {
        candidates: Vec::new(),
        ..DiagnoseConfig::default()
    };
    let lambda = if effect == "none" {
        0.0
    } else {
        diagnose_design(&truth, &format!("{tag}-truth"), &baseline_only)
            .0
            .baseline_chi2
    };
    let (d, summary) = diagnose_design(
        &design(effect, strength, webs, points, seed),
        &tag,
        &DiagnoseConfig::default(),
    );
    let r = &d.rows[0];
    Trial {
        found: found(effect, strength, &d),
        named: !matches!(r.cause.as_str(), "none" | "unexplained"),
        cause: r.cause.clone(),
        summary,
        lambda,
    }
}

fn phi(x: f64) -> f64 {
    use statrs::distribution::{ContinuousCDF, Normal};
    Normal::standard().cdf(x)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |k: &str| {
        args.iter()
            .position(|a| a == k)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let seeds: u64 = arg("--seeds").and_then(|v| v.parse().ok()).unwrap_or(6);
    let null_seeds: u64 = arg("--null-seeds")
        .and_then(|v| v.parse().ok())
        .unwrap_or(40);
    let wanted: Vec<String> = arg("--effects")
        .map(|v| v.split(',').map(str::to_string).collect())
        .unwrap_or_else(|| EFFECTS.iter().map(|e| e.0.to_string()).collect());
    let z = 1.644_853_626_951_472_2; // z₀.₉₅
    let t0 = std::time::Instant::now();
    println!("| effect | strength | webs × points | effect RMS / σ (mean) | λ (mean) | seeds | found | rate | NP limit (mean power) | rate / limit | causes named (dataset row) |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    for (effect, strength, webs, points) in EFFECTS {
        if !wanted.iter().any(|w| w == effect) {
            continue;
        }
        let n = if effect == "none" { null_seeds } else { seeds };
        let te = std::time::Instant::now();
        let trials: Vec<Trial> = (1..=n)
            .into_par_iter()
            .map(|seed| trial(effect, strength, webs, points, 7000 + seed))
            .collect();
        let hits = trials.iter().filter(|t| t.found).count();
        let mean = |f: &dyn Fn(&Trial) -> f64| trials.iter().map(f).sum::<f64>() / n as f64;
        let rms = mean(&|t| t.summary.effect_rms_over_sigma);
        let lambda = mean(&|t| t.lambda);
        let limit = mean(&|t| phi(t.lambda.sqrt() - z));
        let mut causes: std::collections::BTreeMap<&str, usize> = Default::default();
        for t in &trials {
            *causes.entry(t.cause.as_str()).or_default() += 1;
        }
        let named: Vec<String> = causes.iter().map(|(c, k)| format!("{c} {k}")).collect();
        let rate = hits as f64 / n as f64;
        let (limit_s, ratio_s) = if effect == "none" {
            let fp = trials.iter().filter(|t| t.named).count();
            (
                format!("level 0.05; named a cause {fp}/{n}"),
                "–".to_string(),
            )
        } else {
            (
                format!("{limit:.2}"),
                format!("{:.2}", rate / limit.max(1e-9)),
            )
        };
        eprintln!(
            "  {effect} {strength}: {hits}/{n} ({:.0} s)",
            te.elapsed().as_secs_f64()
        );
        println!(
            "| {effect} | {strength} | {webs} × {points} | {rms:.2} | {lambda:.1} | {n} | {hits} | {:.0} % | {limit_s} | {ratio_s} | {} |",
            100.0 * rate,
            named.join(", ")
        );
    }
    eprintln!("power study: {:.0} s", t0.elapsed().as_secs_f64());
}
