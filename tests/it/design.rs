//! `webtraction design`, the next test to run. On designed data where friction-load
//! (n = 0.7) is confounded with μ0 — one exit-tension set point, so the load varies only
//! through μ itself — the diagnosis cannot name it; the points `design` proposes,
//! synthesised with the same hidden truth (`synth dataset --add-points`) and added, let
//! it name friction-load with n within ±0.1. And the λ it predicts for a proposal is the
//! noncentrality the data then have: on noise-free data the baseline's χ² after its refit
//! is the exact λ of "friction-load true, baseline refitted". Last, the designed datasets'
//! strength by web (the power study's "by web" designs) against the physics it scales.

use serde_json::Value;
use webtraction::diagnose::{self, DiagnoseConfig};
use webtraction::fit::study::StudyConfig;
use webtraction::pipeline::ingest::measure;
use webtraction::synth::design::{build_designed_dataset, Design, Effect, PlannedPoint, MU_SIGMA};

use crate::common::{bin, parse_json_lines, solved, synth_args, TempDir};

/// The confounded design: 3 webs × 9 points at one exit tension.
fn confounded(dir: &std::path::Path, seed: u64) -> Vec<String> {
    let mut args = synth_args(dir, seed, "friction-load", 0.7, 3, 9);
    args.extend(["--exit-tensions".into(), "175".into()]);
    args
}

fn named_with_n(row: &Value) -> bool {
    row["cause"] == "friction-load"
        && row["estimate"]
            .as_f64()
            .is_some_and(|n| (n - 0.7).abs() <= 0.1)
}

/// One seed: (named before, named after, the proposal).
fn before_and_after(seed: u64) -> (bool, bool, Value) {
    let dir = TempDir::new();
    let (data, data2) = (dir.path().join("data"), dir.path().join("data2"));
    let csv = dir.path().join("design.csv");
    solved(bin().args(confounded(&data, seed)));
    let out = solved(bin().args([
        "design",
        "--dataset",
        data.to_str().unwrap(),
        "--points",
        "6",
        "--csv",
        csv.to_str().unwrap(),
        "--json",
    ]));
    let proposal: Value = serde_json::from_slice(&out.stdout).unwrap();
    let before = proposal["dataset_cause"] == "friction-load";
    // The CSV carries the proposal, one row per point, inside the feasible range.
    let text = std::fs::read_to_string(&csv).unwrap();
    let points = proposal["points"].as_array().unwrap();
    assert_eq!(text.lines().count(), 1 + points.len());
    let f = &proposal["feasible"];
    for p in points {
        let (v, t) = (
            p["speed_m_per_s"].as_f64().unwrap(),
            p["exit_tension_N_per_m"].as_f64().unwrap(),
        );
        let within = |x: f64, r: &Value| {
            x >= r[0].as_f64().unwrap() * (1.0 - 1e-9) && x <= r[1].as_f64().unwrap() * (1.0 + 1e-9)
        };
        assert!(within(v, &f["speed_m_per_s"]), "{p}");
        assert!(within(t, &f["exit_tension_N_per_m"]), "{p}");
    }
    // A condition proposed again says so: its replicate counts the proposal's earlier
    // points at the same web, width, tension and speed (the same grid point, the same
    // bits), and the CSV carries it.
    let at = |p: &Value| {
        [
            "web_id",
            "web_width_m",
            "exit_tension_N_per_m",
            "speed_m_per_s",
        ]
        .map(|k| p[k].to_string())
    };
    // And it counts the points the dataset already has there, read from the logs: the
    // design's grid holds the one set point 175 N/m and the end speeds it ran.
    let logged = measure(&data, &Default::default()).unwrap().traction;
    let near = |x: f64, y: f64| (x - y).abs() <= 0.005 * x.max(y);
    for (k, p) in points.iter().enumerate() {
        let earlier = points[..k].iter().filter(|q| at(q) == at(p)).count();
        assert_eq!(p["replicate"].as_u64(), Some(1 + earlier as u64), "{p}");
        let there = logged
            .iter()
            .filter(|t| {
                t.point.mu_d.is_some()
                    && p["web_id"] == t.web_id.as_str()
                    && (p["web_width_m"].as_f64().unwrap() - t.web_width_m).abs() < 1e-6
                    && near(
                        p["exit_tension_N_per_m"].as_f64().unwrap(),
                        t.exit_tension_setpoint,
                    )
                    && near(p["speed_m_per_s"].as_f64().unwrap(), t.speed_setpoint)
            })
            .count();
        assert_eq!(p["tested_points"].as_u64(), Some(there as u64), "{p}");
        // Beyond the tested range: outside the logged set points' tensions or speeds.
        let range = |f: fn(&webtraction::measure::TractionRow) -> f64| {
            let v = logged.iter().filter(|t| t.point.mu_d.is_some()).map(f);
            (
                v.clone().fold(f64::INFINITY, f64::min),
                v.fold(0.0, f64::max),
            )
        };
        let (t, v) = (
            range(|t| t.exit_tension_setpoint),
            range(|t| t.speed_setpoint),
        );
        let outside = |x: f64, r: (f64, f64)| x < r.0 * 0.995 || x > r.1 * 1.005;
        assert_eq!(
            p["beyond_tested"].as_bool(),
            Some(
                outside(p["exit_tension_N_per_m"].as_f64().unwrap(), t)
                    || outside(p["speed_m_per_s"].as_f64().unwrap(), v)
            ),
            "{p}"
        );
    }
    assert!(text
        .lines()
        .next()
        .unwrap()
        .ends_with(",replicate,tested_points,separates_at,beyond_tested"));
    let mut add = confounded(&data2, seed);
    add.extend(["--add-points".into(), csv.to_str().unwrap().into()]);
    solved(bin().args(add));
    let out = solved(bin().args([
        "diagnose",
        "--dataset",
        data2.to_str().unwrap(),
        "--out",
        dir.path().join("out2").to_str().unwrap(),
        "--json",
    ]));
    let rows = parse_json_lines(&out.stdout);
    eprintln!(
        "seed {seed}: before {} | after {} n = {} | {}",
        proposal["dataset_cause"], rows[0]["cause"], rows[0]["estimate"], rows[0]["evidence"]
    );
    (before, named_with_n(&rows[0]), proposal)
}

/// Four seeds: named in none before; the proposal raises the separation of
/// friction-load from free-mu0 (the confounded pair) in each; named with n within ±0.1
/// in at least 3 of 4 after. Observed 4 of 4 on 2026-12-25 (n = 0.674, 0.692, 0.702,
/// 0.678), once the proposal also separates what each web's own row could not; 3 of 4
/// before (seed 21 stayed unexplained: the guard that the extended model fits within the
/// noise refused the true cause there, fit p = 0.040).
#[test]
fn the_proposed_points_separate_friction_load_from_mu0() {
    let runs: Vec<(bool, bool, Value)> = [21, 22, 23, 24].map(before_and_after).to_vec();
    assert!(
        runs.iter().all(|r| !r.0),
        "named before any point was added"
    );
    for (_, _, p) in &runs {
        let hyps: Vec<&str> = p["hypotheses"]
            .as_array()
            .unwrap()
            .iter()
            .filter_map(Value::as_str)
            .collect();
        assert!(hyps.contains(&"friction-load"), "{hyps:?}");
        let pair = p["pairs"]
            .as_array()
            .unwrap()
            .iter()
            .find(|s| s["truth"] == "friction-load" && s["rival"] == "free-mu0");
        if let Some(s) = pair {
            let (now, after) = (
                s["lambda_now"].as_f64().unwrap(),
                s["lambda_after"].as_f64().unwrap(),
            );
            assert!(after > now + 1.0, "λ {now} -> {after}");
        }
    }
    let after = runs.iter().filter(|r| r.1).count();
    assert!(after >= 3, "named with n ±0.1 in {after} of 4 seeds after");
}

fn noise_free(seed: u64, extra: Vec<PlannedPoint>) -> Design {
    let mut d = Design::new(3, vec![9], seed, Effect::FrictionLoad { n: 0.7 });
    d.noise = 0.0;
    d.exit_tensions = Some(vec![175.0]);
    d.extra = extra;
    d
}

/// The predicted λ of (friction-load true, baseline refitted) with the proposal added
/// against the baseline's χ² on the noise-free data with those points: the linearised
/// criterion against a real refit.
#[test]
fn the_predicted_noncentrality_is_the_refit_misfit() {
    let dir = TempDir::new();
    let study = StudyConfig::default();
    let cfg = DiagnoseConfig::default();
    let data = dir.path().join("nf");
    build_designed_dataset(&data, &noise_free(22, Vec::new())).unwrap();
    let d = diagnose::run(&measure(&data, &Default::default()).unwrap(), &study, &cfg).unwrap();
    let p = d.design.as_ref().unwrap();
    let pair = |truth: &str, rival: &str| {
        p.pairs
            .iter()
            .find(|s| s.truth.id() == truth && s.rival.id() == rival)
            .cloned()
    };
    let fl = pair("friction-load", "baseline").expect("friction-load among the hypotheses");
    // Before: the baseline's residual is orthogonal to its Jacobian, so λ is its χ².
    let rel_now = fl.lambda_now / d.baseline_chi2() - 1.0;
    eprintln!("λ now {} vs χ² {}", fl.lambda_now, d.baseline_chi2());
    assert!(
        rel_now.abs() < 0.02,
        "λ now {} vs χ² {}",
        fl.lambda_now,
        d.baseline_chi2()
    );
    let extra: Vec<PlannedPoint> = p
        .points
        .iter()
        .map(|q| PlannedPoint {
            web_id: q.web_id.clone(),
            speed: q.speed_m_per_s,
            exit_tension: q.exit_tension_n_per_m,
            web_width_m: q.web_width_m,
        })
        .collect();
    let data2 = dir.path().join("nf2");
    build_designed_dataset(&data2, &noise_free(22, extra)).unwrap();
    let cfg0 = DiagnoseConfig {
        next_tests: 0,
        ..DiagnoseConfig::default()
    };
    let d2 = diagnose::run(
        &measure(&data2, &Default::default()).unwrap(),
        &study,
        &cfg0,
    )
    .unwrap();
    eprintln!(
        "λ predicted with the proposal {} vs the refit's χ² {}",
        fl.lambda_after,
        d2.baseline_chi2()
    );
    assert!(
        d2.baseline_chi2() > d.baseline_chi2(),
        "the points add separation"
    );
    let rel = fl.lambda_after / d2.baseline_chi2() - 1.0;
    assert!(
        rel.abs() < 0.25,
        "λ predicted {} vs χ² after the refit {}",
        fl.lambda_after,
        d2.baseline_chi2()
    );
}

/// Mean μd of each web of a noise-free designed dataset (in web order).
fn web_mean_mu(d: &Design) -> Vec<f64> {
    let dir = TempDir::new();
    let data = dir.path().join("data");
    build_designed_dataset(&data, d).unwrap();
    let m = measure(&data, &Default::default()).unwrap();
    let mut webs: Vec<(String, f64, usize)> = Vec::new();
    for t in &m.traction {
        let mu = t.point.mu_d.as_ref().expect("a slip onset").mean;
        match webs.iter_mut().find(|w| w.0 == t.web_id) {
            Some(w) => {
                w.1 += mu;
                w.2 += 1;
            }
            None => webs.push((t.web_id.clone(), mu, 1)),
        }
    }
    webs.sort_by(|a, b| webtraction::measure::natural_cmp(&a.0, &b.0));
    webs.iter().map(|w| w.1 / w.2 as f64).collect()
}

/// A strength by web (`Design::strength_factors`, the power study's "by web" designs)
/// against physics: air that escapes through a more permeable web leaves a thinner film
/// and more traction, so on noise-free data the web given half the permeability keeps
/// less traction than in the one-strength design, the web given twice as much keeps
/// more, and the web at factor 1 is that design's web.
#[test]
fn a_strength_by_web_orders_each_webs_traction_by_its_permeability() {
    let mut uniform = Design::new(3, vec![9], 31, Effect::Permeability { k_m2: 1e-17 });
    uniform.noise = 0.0;
    let mut by_web = uniform.clone();
    by_web.strength_factors = vec![0.5, 1.0, 2.0];
    let (a, b) = (web_mean_mu(&uniform), web_mean_mu(&by_web));
    eprintln!("mean μd per web: one strength {a:?}, by web {b:?}");
    assert_eq!(a.len(), 3);
    // Measured: −0.012 and +0.017 (seed 31); required: 0.3 of the tester's σ on μd.
    let margin = 0.3 * MU_SIGMA;
    assert!(
        b[0] < a[0] - margin,
        "k × 0.5 keeps less traction: {b:?} vs {a:?}"
    );
    assert!(
        (b[1] - a[1]).abs() < 1e-12,
        "k × 1 is the same web: {b:?} vs {a:?}"
    );
    assert!(
        b[2] > a[2] + margin,
        "k × 2 keeps more traction: {b:?} vs {a:?}"
    );
}
