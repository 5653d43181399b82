//! The diagnosis finds hidden effects (issue 8): each test writes a designed dataset with
//! `webtraction synth dataset` (real file formats, the lab's ±0.01 noise on μd, a seed
//! fixed here), runs `webtraction diagnose --json` on it without telling it the effect,
//! and checks the named cause and the recovered parameter. Tolerances: n within ±0.1, k
//! (per web) within a factor of 2.

use serde_json::Value;
use webtraction::output::parquet::{read_table, ColumnData};

use crate::common::{
    bin, json_lines, parquet_reader, parse_json_lines, solved, synth_args, TempDir,
};

/// Write a designed dataset (`synth dataset` with `args`, see [`synth_args`], and
/// further options `extra`) and return its summary line.
fn synth(args: Vec<String>, extra: &[&str]) -> Value {
    let lines = json_lines(bin().args(args).args(extra));
    assert_eq!(lines.len(), 1);
    lines[0].clone()
}

/// Write a designed dataset with `effect` hidden at `strength`, diagnose it, and return
/// the rows as JSON objects (dataset row first).
fn hidden(seed: u64, effect: &str, strength: f64, webs: usize, points: usize) -> Vec<Value> {
    let dir = TempDir::new();
    let data = dir.path().join("data");
    let s = synth(synth_args(&data, seed, effect, strength, webs, points), &[]);
    eprintln!("effect {} sigma (RMS)", s["effect_rms_over_sigma"]);
    let out = dir.path().join("out");
    diagnose_with(&data, &["--out", out.to_str().unwrap()])
}

fn diagnose_with(dir: &std::path::Path, extra: &[&str]) -> Vec<Value> {
    let mut cmd = bin();
    cmd.args(["diagnose", "--dataset", dir.to_str().unwrap(), "--json"]);
    cmd.args(extra);
    let out = solved(&mut cmd);
    let rows = parse_json_lines(&out.stdout);
    for r in &rows {
        eprintln!("  {} {} | {}", r["scope"], r["cause"], r["evidence"]);
    }
    rows
}

const COLUMNS: [&str; 18] = [
    "scope",
    "cause",
    "confounded_with",
    "parameter",
    "parameter_unit",
    "estimate",
    "ci95_low",
    "ci95_high",
    "determined",
    "parameters",
    "statistic_of",
    "statistic",
    "p_adjusted",
    "baseline_cv_rmse",
    "extended_cv_rmse",
    "gain_pct",
    "covariate",
    "evidence",
];

#[test]
fn null_dataset_gives_none() {
    let dir = TempDir::new();
    let data = dir.path().join("data");
    let out = dir.path().join("out");
    let s = synth(synth_args(&data, 11, "none", 0.0, 3, 8), &[]);
    assert!(s["effect_rms_over_sigma"].as_f64().unwrap() < 1e-6);
    let rows = diagnose_with(&data, &["--out", out.to_str().unwrap()]);
    // The tables: the diagnosis columns in order, a unit on every field, one residual row
    // per test point; the JSON rows carry the same keys.
    let r = parquet_reader(&out.join("diagnosis.parquet"));
    let names: Vec<String> = r
        .schema()
        .fields()
        .iter()
        .map(|f| f.name().clone())
        .collect();
    assert_eq!(names, COLUMNS);
    for t in ["diagnosis", "diagnosis_candidates", "residuals"] {
        let r = parquet_reader(&out.join(format!("{t}.parquet")));
        for f in r.schema().fields() {
            assert!(f.metadata().contains_key("unit"), "{t}.{}", f.name());
        }
    }
    let res = parquet_reader(&out.join("residuals.parquet"));
    assert_eq!(res.metadata().file_metadata().num_rows(), 24);
    assert_eq!(rows.len(), 4, "dataset row and one per web");
    for r in &rows {
        for k in COLUMNS {
            assert!(r.get(k).is_some(), "missing key {k}");
        }
    }
    assert_eq!(rows[0]["scope"], "dataset");
    assert_eq!(rows[0]["cause"], "none", "{}", rows[0]["evidence"]);
    assert!(rows[0]["covariate"].is_null());
    // Nothing named, so the statistic shown is the best testable candidate's: the one of
    // least adjusted p among the dataset scope's candidate rows (of those tied, the
    // largest statistic), and its statistic.
    let best = dataset_candidates(&out.join("diagnosis_candidates.parquet"))
        .into_iter()
        .filter(|c| c.2.is_some())
        .min_by(|a, b| {
            a.2.unwrap()
                .total_cmp(&b.2.unwrap())
                .then(b.1.total_cmp(&a.1))
        })
        .expect("a testable candidate");
    assert_eq!(rows[0]["statistic_of"], best.0.as_str());
    assert_eq!(rows[0]["statistic"].as_f64(), Some(best.1));
    assert_eq!(rows[0]["p_adjusted"].as_f64(), best.2);
}

/// The dataset scope's rows of `diagnosis_candidates`: (candidate, statistic, p_adjusted).
fn dataset_candidates(path: &std::path::Path) -> Vec<(String, f64, Option<f64>)> {
    use arrow_array::{Array, Float64Array, StringArray};
    let mut v = Vec::new();
    for b in parquet_reader(path).build().unwrap() {
        let b = b.unwrap();
        let col = |n: &str| {
            b.column_by_name(n)
                .unwrap_or_else(|| panic!("no column {n}"))
                .clone()
        };
        let (scope, cand, stat, p) = (
            col("scope"),
            col("candidate"),
            col("statistic"),
            col("p_adjusted"),
        );
        let strs = |a: &std::sync::Arc<dyn Array>| {
            a.as_any().downcast_ref::<StringArray>().unwrap().clone()
        };
        let nums = |a: &std::sync::Arc<dyn Array>| {
            a.as_any().downcast_ref::<Float64Array>().unwrap().clone()
        };
        let (scope, cand, stat, p) = (strs(&scope), strs(&cand), nums(&stat), nums(&p));
        for i in (0..b.num_rows()).filter(|&i| scope.value(i) == "dataset") {
            v.push((
                cand.value(i).to_string(),
                stat.value(i),
                (!p.is_null(i)).then(|| p.value(i)),
            ));
        }
    }
    v
}

/// How many of `seeds` name the effect: the first seed's rows are returned for the
/// detailed checks, the others are counted with `found`. The data are generated with
/// finer numerics than the fit (`synth::design`), so a recovery is the physics read back.
fn found_in_seeds(
    seeds: &[u64],
    effect: &str,
    strength: f64,
    webs: usize,
    points: usize,
    found: fn(&[Value]) -> bool,
) -> (Vec<Value>, usize) {
    let runs: Vec<Vec<Value>> = seeds
        .iter()
        .map(|&s| hidden(s, effect, strength, webs, points))
        .collect();
    let n = runs.iter().filter(|r| found(r)).count();
    eprintln!("{effect}: found in {n} of {} seeds", seeds.len());
    (runs.into_iter().next().unwrap(), n)
}

fn names(rows: &[Value], cause: &str) -> bool {
    rows[0]["cause"] == cause
}

/// Three seeds; the power study finds friction-load at n = 0.85 in every seed (NP power
/// 1.00), and n = 0.7 is the stronger effect: at least 2 of 3 with n within ±0.1.
#[test]
fn friction_load_is_named_with_its_exponent() {
    let (rows, n_found) = found_in_seeds(&[21, 22, 23], "friction-load", 0.7, 3, 9, |r| {
        names(r, "friction-load")
            && r[0]["estimate"]
                .as_f64()
                .is_some_and(|n| (n - 0.7).abs() <= 0.1)
    });
    assert!(n_found >= 2, "friction-load found in {n_found} of 3 seeds");
    assert_eq!(rows[0]["scope"], "dataset");
    assert_eq!(rows[0]["cause"], "friction-load", "{}", rows[0]["evidence"]);
    assert_eq!(rows[0]["parameter"], "n");
    let n = rows[0]["estimate"].as_f64().unwrap();
    assert!((n - 0.7).abs() <= 0.1, "n = {n}");
    let (lo, hi) = (
        rows[0]["ci95_low"].as_f64().unwrap(),
        rows[0]["ci95_high"].as_f64().unwrap(),
    );
    assert!(lo < n && n < hi);
    assert_eq!(rows[0]["parameters"][0]["interval"], "profile");
    assert!(rows[0]["gain_pct"].as_f64().unwrap() > 0.0);
    assert!(rows[0]["p_adjusted"].as_f64().unwrap() < 0.05);
    assert_eq!(rows[0]["confounded_with"], serde_json::json!([]));
}

#[test]
fn air_temperature_is_named() {
    // The power study: 6 of 6 at NP power 0.99 (λ ≈ 23); these seeds gave 2 of 3 on
    // 2026-12-23, and the test keeps a margin of one: at least 1 of 3.
    let (rows, n_found) = found_in_seeds(&[31, 32, 33], "air-temperature", 60.0, 4, 12, |r| {
        names(r, "air-temperature")
    });
    assert!(
        n_found >= 1,
        "air-temperature found in {n_found} of 3 seeds"
    );
    assert!(rows[0]["parameter"].is_null(), "no parameter of its own");
}

#[test]
fn humidity_drift_is_unexplained_and_points_at_humidity() {
    let rows = hidden(41, "humidity", 0.04, 3, 8);
    assert_eq!(rows[0]["cause"], "unexplained", "{}", rows[0]["evidence"]);
    assert_eq!(rows[0]["covariate"], "relative_humidity");
}

/// The dataset row names `cause`; the evidence is printed by `diagnose_with`.
fn assert_named(rows: &[Value], cause: &str) {
    assert_eq!(rows[0]["scope"], "dataset");
    assert_eq!(rows[0]["cause"], cause, "{}", rows[0]["evidence"]);
    assert!(rows[0]["gain_pct"].as_f64().unwrap() > 0.0);
    assert!(rows[0]["p_adjusted"].as_f64().unwrap() < 0.05);
    assert_eq!(rows[0]["confounded_with"], serde_json::json!([]));
}

#[test]
fn entry_tension_is_named_on_high_friction_webs_at_low_speed() {
    // The power study: 6 of 6 at NP power 1.00; at least 2 of 3 here.
    let (rows, n_found) = found_in_seeds(&[51, 52, 53], "entry-tension", 0.45, 3, 8, |r| {
        names(r, "entry-tension")
    });
    assert!(n_found >= 2, "entry-tension found in {n_found} of 3 seeds");
    assert_named(&rows, "entry-tension");
    assert!(rows[0]["parameter"].is_null(), "no parameter of its own");
}

#[test]
fn side_leakage_is_named_on_narrow_slits() {
    // The power study: 6 of 6 at NP power 1.00; at least 2 of 3 here.
    let (rows, n_found) = found_in_seeds(&[61, 62, 63], "side-leakage", 0.025, 3, 8, |r| {
        names(r, "side-leakage")
    });
    assert!(n_found >= 2, "side-leakage found in {n_found} of 3 seeds");
    assert_named(&rows, "side-leakage");
}

/// The case that opened the rule's rework: of four webs only one (12 of 48 points) runs
/// on narrow slits (20, 40, 80 mm), the others on the paper's 0.75 m, where the side flow
/// is negligible. A statistic that counted signs over all points drowned the 12 in the 36
/// unaffected ones; the likelihood-ratio statistic weighs their size (the power study's
/// 4 × 12 one-affected design, 6 of 6 at λ ≈ 150 at 20 mm).
#[test]
fn side_leakage_in_one_web_of_four_is_named() {
    let dir = TempDir::new();
    let data = dir.path().join("data");
    let summary = synth(
        synth_args(&data, 64, "side-leakage", 0.02, 4, 12),
        &["--affected-webs", "1"],
    );
    assert_eq!(summary["affected_webs"], 1);
    // The unaffected webs' logs name the paper's slit, the affected web's the narrow ones.
    let width = |web: &str| -> Vec<f64> {
        let mut w: Vec<f64> = std::fs::read_dir(data.join("traction").join(web))
            .unwrap()
            .map(|e| {
                let text = std::fs::read_to_string(e.unwrap().path()).unwrap();
                let line = text
                    .lines()
                    .find(|l| l.starts_with("# web_width_m = "))
                    .unwrap()
                    .to_string();
                line["# web_width_m = ".len()..].parse().unwrap()
            })
            .collect();
        w.sort_by(f64::total_cmp);
        w.dedup();
        w
    };
    assert_eq!(width("web1"), vec![0.02, 0.04, 0.08]);
    for web in ["web2", "web3", "web4"] {
        assert_eq!(width(web), vec![0.75], "{web}");
    }
    let out = dir.path().join("out");
    let rows = diagnose_with(&data, &["--out", out.to_str().unwrap()]);
    assert_named(&rows, "side-leakage");
}

/// k = 10⁻¹⁷ m² (10.7 σ RMS before the refit), in the range where the film is partly
/// vented: at 10⁻¹⁵ m² (20 σ) it is fully vented over the design's speeds, the predictions
/// no longer depend on k and every k above about 10⁻¹⁶ fits as well (seed 71 ran to the
/// upper bound on two webs of three, and contact-gt's free σ, K matched the vented curve).
///
/// The power study finds it in 17 of 20 seeds (the misses `ambiguous`, their nearest
/// rival free-mu0 separated from it with power 0.92–0.95 only); at least 1 of 3 here, and on
/// seed 71 every web's k within a factor of 2.
#[test]
fn permeability_is_named_with_k_per_web_within_a_factor_of_2() {
    let k = 1e-17;
    let (rows, n_found) = found_in_seeds(&[71, 72, 73], "permeability", k, 3, 9, |r| {
        names(r, "permeability")
    });
    assert!(n_found >= 1, "permeability found in {n_found} of 3 seeds");
    assert_named(&rows, "permeability");
    for r in &rows[1..] {
        assert_eq!(r["cause"], "permeability", "{}", r["evidence"]);
        assert_eq!(r["parameter"], "k");
        let est = r["estimate"].as_f64().unwrap();
        assert!(
            est / k < 2.0 && k / est < 2.0,
            "{}: k = {est:e}",
            r["scope"]
        );
    }
}

/// The power study: 16 of 20 at NP power 0.99 (λ ≈ 23; one miss `ambiguous` with
/// permeability, three `none`); at least 1 of 3 here and no other catalogue entry named.
#[test]
fn contact_gt_is_named_from_the_shape_over_load_and_speed() {
    let seeds = [81, 82, 83];
    let runs: Vec<Vec<Value>> = seeds
        .iter()
        .map(|&s| hidden(s, "contact-gt", 2.5, 3, 10))
        .collect();
    let n_found = runs.iter().filter(|r| names(r, "contact-gt")).count();
    eprintln!("contact-gt: found in {n_found} of 3 seeds");
    assert!(n_found >= 1, "contact-gt found in {n_found} of 3 seeds");
    for r in &runs {
        let cause = r[0]["cause"].as_str().unwrap();
        assert!(
            matches!(cause, "contact-gt" | "ambiguous" | "unexplained" | "none"),
            "a wrong cause named: {cause}: {}",
            r[0]["evidence"]
        );
    }
    assert_named(&runs[0], "contact-gt");
}

/// 4 kg/m² (3.2 σ RMS before the refit) over a tension sweep, on 4 webs × 12 points (the
/// power study's design: found in 6 of 6 seeds, λ ≈ 41); at least 2 of 3 here.
#[test]
fn inertia_is_named_on_a_heavy_web_at_high_speed() {
    let (rows, n_found) = found_in_seeds(&[91, 92, 93], "inertia", 4.0, 4, 12, |r| {
        names(r, "inertia")
    });
    assert!(n_found >= 2, "inertia found in {n_found} of 3 seeds");
    assert_named(&rows, "inertia");
}

/// The held-out predictions of the default one-step (chord) update against a
/// Levenberg–Marquardt refit of every fold, on the null design: per point within 0.2 σ of
/// the tester's noise, and the held-out RMSE within 3 %.
#[test]
fn one_step_held_out_predictions_match_refits() {
    let dir = TempDir::new();
    let data = dir.path().join("data");
    synth(synth_args(&data, 11, "none", 0.0, 3, 8), &[]);
    let mut held: Vec<Vec<(String, f64)>> = Vec::new();
    let mut rmse = Vec::new();
    for cv in ["one-step", "refit"] {
        let cfg = dir.path().join(format!("{cv}.toml"));
        std::fs::write(
            &cfg,
            format!("[diagnose]\ncv = \"{cv}\"\ncandidates = [\"friction-load\"]\n"),
        )
        .unwrap();
        let out = dir.path().join(cv);
        let rows = diagnose_with(
            &data,
            &[
                "--out",
                out.to_str().unwrap(),
                "--config",
                cfg.to_str().unwrap(),
            ],
        );
        rmse.push(rows[0]["baseline_cv_rmse"].as_f64().unwrap());
        let t = read_table(&out.join("residuals.parquet")).unwrap();
        let (Some(ColumnData::Str(ids)), Some(ColumnData::F64(mu))) = (
            t.column("test_id").map(|c| &c.data),
            t.column("mu_held_out").map(|c| &c.data),
        ) else {
            panic!("residuals: test_id and mu_held_out columns");
        };
        held.push(
            ids.iter()
                .zip(mu)
                .map(|(id, v)| (id.clone().unwrap(), v.expect("every point held out")))
                .collect(),
        );
    }
    let sigma = 0.01 / 1.96;
    assert_eq!(held[0].len(), 24);
    for ((id, a), (id2, b)) in held[0].iter().zip(&held[1]) {
        assert_eq!(id, id2);
        assert!(
            (a - b).abs() < 0.2 * sigma,
            "{id}: one-step {a} vs refit {b}"
        );
    }
    assert!((rmse[0] / rmse[1] - 1.0).abs() < 0.03, "{rmse:?}");
}

/// Per test id of one web: (measured μd, held-out prediction) from a residuals table.
fn held_out_by_test(out: &std::path::Path, web: &str) -> Vec<(String, f64, f64)> {
    let t = read_table(&out.join("residuals.parquet")).unwrap();
    let col = |name: &str| t.column(name).map(|c| &c.data);
    let (
        Some(ColumnData::Str(webs)),
        Some(ColumnData::Str(ids)),
        Some(ColumnData::F64(mu)),
        Some(ColumnData::F64(held)),
    ) = (
        col("web_id"),
        col("test_id"),
        col("mu_d"),
        col("mu_held_out"),
    )
    else {
        panic!("residuals: web_id, test_id, mu_d and mu_held_out columns");
    };
    (0..ids.len())
        .filter(|&i| webs[i].as_deref() == Some(web))
        .map(|i| {
            (
                ids[i].clone().unwrap(),
                mu[i].expect("measured"),
                held[i].expect("every point held out"),
            )
        })
        .collect()
}

/// Inputs are exogenous: a held-out prediction never uses its own point's measurement.
/// One test point's measured μd is raised by 0.05 (≈ 10 σ of the tester: its log's entry
/// tension scaled by e^(−0.05 θ), the logged torque moved with it so the torque check
/// still holds) and the dataset diagnosed again. That point's held-out prediction stays
/// put, within the fits' convergence tolerance; the same web's other held-out predictions,
/// which do see the changed point, move (so the comparison can fail).
#[test]
fn a_held_out_prediction_ignores_its_own_measurement() {
    let dir = TempDir::new();
    let data = dir.path().join("data");
    synth(synth_args(&data, 11, "none", 0.0, 3, 8), &[]);
    let cfg = dir.path().join("fl.toml");
    std::fs::write(&cfg, "[diagnose]\ncandidates = [\"friction-load\"]\n").unwrap();
    let run = |out: &std::path::Path| {
        diagnose_with(
            &data,
            &[
                "--out",
                out.to_str().unwrap(),
                "--config",
                cfg.to_str().unwrap(),
            ],
        );
        held_out_by_test(out, "web1")
    };
    let before = run(&dir.path().join("before"));
    // The changed point: the web's fourth of eight speeds.
    let target = before[3].0.clone();
    let log = data.join("traction/web1").join(format!("{target}.csv"));
    let radius: f64 = std::fs::read_to_string(data.join("catalog/rollers.csv"))
        .unwrap()
        .lines()
        .nth(1)
        .and_then(|l| l.split(',').nth(2))
        .and_then(|v| v.parse().ok())
        .expect("catalog/rollers.csv: radius_m of the first roller");
    let text = std::fs::read_to_string(&log).unwrap();
    let theta = text
        .lines()
        .find_map(|l| l.strip_prefix("# wrap_angle_deg = "))
        .and_then(|v| v.trim().parse::<f64>().ok())
        .expect("wrap_angle_deg")
        .to_radians();
    let factor = (-0.05 * theta).exp();
    let changed: Vec<String> = text
        .lines()
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            match (f.len(), f.get(5).and_then(|v| v.parse::<f64>().ok())) {
                (7, Some(entry)) => {
                    let torque: f64 = f[4].parse().unwrap();
                    let new_entry = entry * factor;
                    let new_torque = torque + (entry - new_entry) * radius;
                    format!(
                        "{},{},{},{},{new_torque:.6},{new_entry:.6},{}",
                        f[0], f[1], f[2], f[3], f[6]
                    )
                }
                _ => l.to_string(),
            }
        })
        .collect();
    std::fs::write(&log, changed.join("\n") + "\n").unwrap();
    let after = run(&dir.path().join("after"));
    assert_eq!(before.len(), after.len());
    let mut others_moved: f64 = 0.0;
    for ((id, mu0, held0), (id1, mu1, held1)) in before.iter().zip(&after) {
        assert_eq!(id, id1);
        if *id == target {
            assert!(
                (mu1 - mu0 - 0.05).abs() < 2e-3,
                "{id}: measured μd {mu0} → {mu1}, not +0.05"
            );
            assert!(
                (held1 - held0).abs() < 2e-4,
                "{id}: its held-out prediction moved {held0} → {held1} with its own measurement"
            );
        } else {
            assert!((mu1 - mu0).abs() < 1e-12, "{id}: unchanged log, μd moved");
            others_moved = others_moved.max((held1 - held0).abs());
        }
    }
    assert!(
        others_moved > 2e-3,
        "no other held-out prediction of the web moved ({others_moved}): the change did not reach the fits"
    );
}

/// On the paper's data, the parameters of every cause a scope names or cannot tell apart
/// carry profile intervals, every other candidate's Wald ones. friction-load's n sits on
/// its allowed bound 2 at web2: not determined, its interval open above and closed below,
/// below the estimate. Every closed end lies on its side of the estimate.
#[test]
fn acting_causes_carry_profile_intervals_open_at_a_bound() {
    use webtraction::diagnose::Interval;
    let d = crate::report::paper_diagnosis();
    let acting = |scope: &str, cand: &str| {
        d.rows.iter().any(|r| {
            r.scope == scope && (r.cause == cand || r.confounded_with.iter().any(|c| c == cand))
        })
    };
    let mut profiled = 0;
    for c in d.candidates.iter().filter(|c| !c.parameters.is_empty()) {
        let want = if acting(&c.scope, c.candidate) {
            Interval::Profile
        } else {
            Interval::Wald
        };
        for p in &c.parameters {
            assert_eq!(p.interval, want, "{} {} {}", c.scope, c.candidate, p.name);
            assert!(p.ci95_low.is_none_or(|l| l <= p.value), "{} {p:?}", c.scope);
            assert!(
                p.ci95_high.is_none_or(|h| h >= p.value),
                "{} {p:?}",
                c.scope
            );
            profiled += usize::from(want == Interval::Profile);
        }
    }
    assert!(profiled >= 5, "{profiled} profiled parameters");
    let web2 = d.rows.iter().find(|r| r.scope == "web2").unwrap();
    assert_eq!(web2.cause, "friction-load", "{}", web2.evidence);
    let n = &web2.parameters[0];
    assert_eq!((n.name.as_str(), n.interval), ("n", Interval::Profile));
    assert!((n.value - 2.0).abs() < 1e-3 && !n.determined(), "{n:?}");
    assert!(n.ci95_high.is_none(), "{n:?}");
    let lo = n.ci95_low.expect("the profile closes below the bound");
    assert!(lo > 1.0 && lo < n.value - 0.05, "{n:?}");
    assert!(
        web2.evidence.contains("profile interval"),
        "{}",
        web2.evidence
    );
    // The bound is named with the setting that sets it (the data may lie beyond it).
    let (b, setting) = n.on_bound.expect("n on its bound");
    assert_eq!((b, setting), (2.0, "[diagnose] exponent"));
    assert!(
        web2.evidence
            .contains("on the bound 2.0000 of its allowed range, which `[diagnose] exponent` sets"),
        "{}",
        web2.evidence
    );
}

/// On the paper's data the dataset row names nothing, and each web's residual rows carry
/// the extension its own row shows (its cause, or the first it cannot be told from):
/// friction-load at web2–4, contact-gt at web5–7, none at web1 and web8. Where a web's
/// row names friction-load the extension's fit follows the points more closely than the
/// baseline's (its held-out error fell 82 % at web2).
#[test]
fn each_web_shows_the_extension_its_own_row_names() {
    let d = crate::report::paper_diagnosis();
    let shown = |r: &webtraction::diagnose::DiagnosisRow| match r.cause.as_str() {
        "none" | "unexplained" => None,
        "ambiguous" => r.confounded_with.first().cloned(),
        c => Some(c.to_string()),
    };
    let dataset = shown(&d.rows[0]);
    let mut drawn = Vec::new();
    for row in &d.rows[1..] {
        let want = shown(row).or(dataset.clone());
        let mine: Vec<_> = d
            .residuals
            .iter()
            .filter(|r| r.web_id == row.scope)
            .collect();
        assert!(!mine.is_empty(), "{}", row.scope);
        for r in &mine {
            assert_eq!(r.extension, want, "{} {}", row.scope, r.test_id);
            assert_eq!(r.mu_extension.is_some(), want.is_some(), "{}", r.test_id);
        }
        drawn.push((row.scope.clone(), want));
    }
    let at = |w: &str| drawn.iter().find(|(s, _)| s == w).unwrap().1.clone();
    assert_eq!(dataset, None, "{}", d.rows[0].cause);
    assert_eq!(at("web2").as_deref(), Some("friction-load"));
    assert_eq!(at("web5").as_deref(), Some("contact-gt"));
    assert_eq!(at("web1"), None);
    let web2: Vec<_> = d.residuals.iter().filter(|r| r.web_id == "web2").collect();
    let ss = |f: &dyn Fn(&webtraction::diagnose::residuals::ResidualRow) -> f64| {
        web2.iter().map(|r| (r.mu_d - f(r)).powi(2)).sum::<f64>()
    };
    let (base, ext) = (
        ss(&|r| r.mu_baseline.unwrap()),
        ss(&|r| r.mu_extension.unwrap()),
    );
    assert!(
        ext < 0.5 * base,
        "web2: extension SS {ext} against baseline {base}"
    );
}

/// A confounded rival without held-out evidence says why. On the paper's data web6 and
/// web7 have three points each, and permeability's three parameters per web (α, β, k)
/// fit them exactly: nothing is left to hold out, so its candidate row has no held-out
/// point and no fit p, and its clause in the ambiguous row says so; free-mu0, never
/// refitted, is judged on its first-order fit. Every rival clause of every ambiguous row
/// without held-out evidence carries one of the reasons.
#[test]
fn a_confounded_rival_without_held_out_points_says_why() {
    let d = crate::report::paper_diagnosis();
    for web in ["web6", "web7"] {
        let row = d.rows.iter().find(|r| r.scope == web).unwrap();
        assert_eq!(row.cause, "ambiguous", "{}", row.evidence);
        assert!(
            row.confounded_with.iter().any(|c| c == "permeability"),
            "{web}"
        );
        let perm = d
            .candidates
            .iter()
            .find(|c| c.scope == web && c.candidate == "permeability")
            .unwrap();
        assert_eq!(perm.held_out_points, 0, "{web}");
        assert!(perm.fit.as_ref().is_none_or(|f| f.dof == 0), "{web}");
        let clause = format!("its 3 parameters per web fit {web} (3 points) exactly");
        assert!(row.evidence.contains(&clause), "{}", row.evidence);
    }
    for row in d.rows.iter().filter(|r| r.cause == "ambiguous") {
        for rival in &row.confounded_with[1..] {
            let c = d
                .candidates
                .iter()
                .find(|c| c.scope == row.scope && c.candidate == rival)
                .unwrap();
            let start = row
                .evidence
                .find(&format!("{rival} (separation p"))
                .unwrap();
            let clause = &row.evidence[start..start + row.evidence[start..].find(')').unwrap()];
            assert_eq!(
                c.held_out_points == 0,
                clause.contains("no held-out check"),
                "{} {rival}: {clause}",
                row.scope
            );
        }
    }
}

/// A second diagnosis of the same data with the first one's memo solves nothing: every
/// candidate's readings, every profile, the next-test design and each web's baseline
/// start (its grid sweeps) come from the memo, and the rows are the same.
#[test]
fn a_rediagnosis_with_the_memo_solves_nothing() {
    use webtraction::diagnose::{memo::Memo, run_memoised, DiagnoseConfig};
    use webtraction::fit::study::StudyConfig;
    use webtraction::synth::design::{build_designed_dataset, Design, Effect};
    let dir = TempDir::new();
    let data = dir.path().join("data");
    let effect = Effect::FrictionLoad { n: 0.7 };
    build_designed_dataset(&data, &Design::new(2, vec![6], 41, effect)).unwrap();
    let m = webtraction::pipeline::ingest::measure(&data, &Default::default()).unwrap();
    let (study, cfg) = (StudyConfig::default(), DiagnoseConfig::default());
    let memo = Memo::new();
    let first = run_memoised(&m, &study, &cfg, &memo).unwrap();
    assert!(first.solves > 0);
    let (hits, _) = memo.counts();
    let again = run_memoised(&m, &study, &cfg, &memo).unwrap();
    assert_eq!(again.solves, 0, "{} solves the second time", again.solves);
    assert!(memo.counts().0 > hits, "the second diagnosis read the memo");
    assert_eq!(again.rows, first.rows);
    assert_eq!(again.candidates, first.candidates);
}
