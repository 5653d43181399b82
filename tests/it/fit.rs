//! The contact-parameter study against the paper (issue 4): Table 5 from Table 3, the μ0
//! study of web 5, every web's α inside Table 4's range, the 50 % traction-loss speeds,
//! and identical results on 1 and 2 threads.

use std::sync::OnceLock;

use webtraction::fit::study::{engagement_row, run, Study, StudyConfig};
use webtraction::paper;

/// The committed pipeline file (μ0 = 0.33 for web 1, its μ0 range 0.30–0.45).
pub fn pipeline() -> webtraction::config::pipeline::Pipeline {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/paper-1999.toml");
    webtraction::config::pipeline::load(&path).unwrap()
}

pub fn config() -> StudyConfig {
    pipeline().study()
}

pub fn study() -> &'static Study {
    static S: OnceLock<Study> = OnceLock::new();
    S.get_or_init(|| run(crate::dataset::measurements(), &config()))
}

#[test]
fn table5_from_table3_to_the_printed_tenth() {
    let (rp, _, rz, _) = paper::ROUGHNESS[8];
    for k in 0..8 {
        let (wp, _, wz, _) = paper::ROUGHNESS[k];
        let row = engagement_row(&paper::web_id(k), (wp, wz), (rp, rz));
        let (sum, rms, aw) = paper::TABLE5[k];
        let r1 = |v: f64| (v * 10.0).round() / 10.0;
        assert_eq!(r1(row.sum), sum, "web {} sum", k + 1);
        assert_eq!(r1(row.rms), rms, "web {} rms", k + 1);
        assert_eq!(r1(row.alpha_web), aw, "web {} alpha_w", k + 1);
        assert!((row.alpha_roller - paper::ROLLER_ALPHA_UM).abs() < 0.005);
        // The paper underlines rms for webs 1, 5 and 8 and sum for the others.
        let expected = if [0, 4, 7].contains(&k) { "rms" } else { "sum" };
        assert_eq!(row.rule.map(|r| r.name()), Some(expected), "web {}", k + 1);
    }
    // The last two columns of Table 5 (Rz sum and rms) for web 1: 18.6 and 13.3.
    let row = engagement_row("web1", (6.08, 10.88), (rp, rz));
    assert_eq!(
        (
            (row.rz_sum * 10.0).round() / 10.0,
            (row.rz_rms * 10.0).round() / 10.0
        ),
        (18.6, 13.3)
    );
}

#[test]
fn web5_alpha_stays_at_4_while_beta_falls_with_mu0() {
    let s = study();
    let mut rows: Vec<(f64, f64, f64)> = s
        .sensitivity
        .iter()
        .filter(|f| f.web_id == "web5")
        .filter_map(|f| f.second.map(|o| (f.mu0, o.alpha, o.beta)))
        .collect();
    rows.sort_by(|a, b| a.0.total_cmp(&b.0));
    eprintln!("web 5, mu0 -> (alpha um, beta kPa): paper 45, 15, 10, 5 kPa at alpha 4");
    for r in &rows {
        eprintln!("  {:.2} -> ({:.2}, {:.1})", r.0, r.1 * 1e6, r.2 / 1e3);
    }
    assert_eq!(rows.len(), 4);
    for r in &rows {
        assert!((r.1 - 4e-6).abs() < 1e-9, "alpha {} at mu0 {}", r.1, r.0);
    }
    for w in rows.windows(2) {
        assert!(w[1].2 < w[0].2, "beta must fall as mu0 rises: {rows:?}");
    }
}

#[test]
fn every_fitted_alpha_lies_in_table4_range_widened_by_one_refined_step() {
    let s = study();
    let step = 2.0 * 1e-6 / 9.0; // refined grid step: two first-sweep steps over nine
    for k in 0..8 {
        let f = s
            .fits
            .iter()
            .find(|f| f.web_id == paper::web_id(k))
            .unwrap();
        let a = f.second.unwrap().alpha;
        let (lo, hi) = paper::TABLE4[k].2;
        eprintln!(
            "web {}: alpha_m {:.2} um (paper {} in {lo}-{hi}), beta_m {:.0} Pa (paper {}), beta determined: {}",
            k + 1,
            a * 1e6,
            paper::TABLE4[k].0,
            f.second.unwrap().beta,
            paper::TABLE4[k].1,
            f.beta_ci.0.is_some() && f.beta_ci.1.is_some()
        );
        assert!(
            a >= lo * 1e-6 - step - 1e-12 && a <= hi * 1e-6 + step + 1e-12,
            "web {}: {a}",
            k + 1
        );
        assert_eq!(f.failed_solves, 0);
    }
}

#[test]
fn beta_is_weakly_determined_and_alpha_is_not() {
    // The paper: the error contours run parallel to the β axis. Quantified with the
    // profile intervals scaled by the Birge ratio (the model misfits beyond the stated
    // ±0.01): as a fraction of the searched range, α's interval is narrower than β's for
    // every web, and β's interval reaches a search bound for most webs.
    let s = study();
    let (alo, ahi, blo, bhi) = (1e-6, 10e-6, 5e3, 45e3);
    let mut open_beta = 0;
    for f in &s.fits {
        let a = (
            f.alpha_ci_scaled.0.unwrap_or(alo),
            f.alpha_ci_scaled.1.unwrap_or(ahi),
        );
        let b = (
            f.beta_ci_scaled.0.unwrap_or(blo),
            f.beta_ci_scaled.1.unwrap_or(bhi),
        );
        let (wa, wb) = ((a.1 - a.0) / (ahi - alo), (b.1 - b.0) / (bhi - blo));
        eprintln!(
            "{}: alpha interval {:.0} % of its range, beta {:.0} %",
            f.web_id,
            100.0 * wa,
            100.0 * wb
        );
        assert!(wa < wb, "{}: alpha {wa} vs beta {wb}", f.web_id);
        if f.beta_ci_scaled.0.is_none() || f.beta_ci_scaled.1.is_none() {
            open_beta += 1;
        }
    }
    assert!(
        open_beta >= 4,
        "beta undetermined for {open_beta} of 8 webs"
    );
}

#[test]
fn half_traction_speeds_with_the_selected_rule() {
    let s = study();
    let mut within = 0;
    eprintln!("50 % traction loss speed (m/s): measured, selected rule prediction");
    for l in &s.loss_speeds {
        let m = l.measured.unwrap();
        let rule = l.selected_rule.unwrap();
        let p = l
            .predicted
            .iter()
            .find(|p| p.0 == rule)
            .and_then(|p| p.1)
            .unwrap();
        let err = p / m - 1.0;
        eprintln!(
            "  {}: {m:.3} vs {p:.3} ({rule}, {:+.0} %)",
            l.web_id,
            100.0 * err
        );
        if err.abs() <= 0.25 {
            within += 1;
        }
    }
    assert!(within >= 6, "only {within} of 8 within 25 %");
    // Web 8 is over-predicted, as the paper reports.
    let w8 = s.loss_speeds.iter().find(|l| l.web_id == "web8").unwrap();
    let p8 = w8
        .predicted
        .iter()
        .find(|p| p.0 == "rms")
        .and_then(|p| p.1)
        .unwrap();
    assert!(p8 > w8.measured.unwrap());
}

#[test]
fn results_are_identical_on_one_and_two_threads() {
    let m = crate::dataset::measurements();
    let mut cfg = config();
    cfg.fit.mu0_sensitivity = vec![0.25];
    cfg.fit.refine = false;
    cfg.predict.points = 4;
    let on = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| run(m, &cfg))
    };
    let (a, b) = (on(1), on(2));
    assert_eq!(a.surface.len(), b.surface.len());
    for (x, y) in a.surface.iter().zip(&b.surface) {
        assert_eq!(
            (x.alpha.to_bits(), x.beta.to_bits()),
            (y.alpha.to_bits(), y.beta.to_bits())
        );
        assert_eq!(
            x.error2.map(f64::to_bits),
            y.error2.map(f64::to_bits),
            "{} {} {}",
            x.web_id,
            x.alpha,
            x.beta
        );
    }
    for (x, y) in a.predictions.iter().zip(&b.predictions) {
        assert_eq!(x.mu.map(f64::to_bits), y.mu.map(f64::to_bits));
    }
}

#[test]
fn issue8_intervals_contain_the_best_point_and_open_at_a_bound() {
    // Issue 8, item 2: the profile is taken about the best point found (Nelder–Mead can
    // beat the grid optimum) over the whole allowed range, so every interval contains
    // that point, and a parameter whose best value sits at a range bound is not
    // determined (its interval stays open on that side).
    let s = study();
    let (alo, ahi, blo, bhi) = (1e-6, 10e-6, 5e3, 45e3);
    for f in &s.fits {
        let b = f.best.expect("best point");
        let r = f.refined.unwrap();
        assert!(
            b.error2 <= r.error2 + 1e-15,
            "{}: best above refined",
            f.web_id
        );
        let inside = |v: f64, ci: (Option<f64>, Option<f64>), lo: f64, hi: f64| {
            ci.0.unwrap_or(lo) <= v + 1e-9 * v && v <= ci.1.unwrap_or(hi) * (1.0 + 1e-9)
        };
        assert!(
            inside(b.alpha, f.alpha_ci, alo, ahi),
            "{}: alpha {} vs {:?}",
            f.web_id,
            b.alpha,
            f.alpha_ci
        );
        assert!(
            inside(b.beta, f.beta_ci, blo, bhi),
            "{}: beta {} vs {:?}",
            f.web_id,
            b.beta,
            f.beta_ci
        );
        assert!(inside(b.alpha, f.alpha_ci_scaled, alo, ahi));
        assert!(inside(b.beta, f.beta_ci_scaled, blo, bhi));
        if b.beta > bhi * (1.0 - 1e-3) {
            assert!(
                f.beta_ci.1.is_none(),
                "{}: beta at the bound must stay open",
                f.web_id
            );
        }
        // The whole axis was profiled (the best point is added to it).
        assert!(f.profile_alpha.len() >= webtraction::fit::study::PROFILE_POINTS);
        assert!(f.profile_beta.len() >= webtraction::fit::study::PROFILE_POINTS);
    }
}

/// Every value of a column of a Parquet table as f64 (null: None; booleans as 0/1).
pub fn column(path: &std::path::Path, col: &str) -> Vec<Option<f64>> {
    use arrow_array::{Array, BooleanArray, Float64Array};
    let mut v = Vec::new();
    for b in crate::common::parquet_reader(path).build().unwrap() {
        let b = b.unwrap();
        let a = b
            .column_by_name(col)
            .unwrap_or_else(|| panic!("no column {col}"));
        if let Some(f) = a.as_any().downcast_ref::<Float64Array>() {
            v.extend((0..f.len()).map(|i| (!f.is_null(i)).then(|| f.value(i))));
        } else {
            let f = a.as_any().downcast_ref::<BooleanArray>().unwrap();
            v.extend((0..f.len()).map(|i| (!f.is_null(i)).then(|| f.value(i) as u8 as f64)));
        }
    }
    v
}

/// A web measured on the paper's smooth roller and on a grooved one, its truth solved
/// with finer, uniform numerics and a tighter Newton tolerance than the fit's: the fit on
/// the smooth roller alone predicts the grooved roller's 50 % loss speed within 10 % of
/// the truth's, and the grooved roller's points out of sample within their stated noise.
#[test]
fn a_smooth_roller_fit_predicts_the_grooved_roller() {
    use webtraction::synth::design::build_grooved_dataset;
    let dir = crate::common::TempDir::new();
    let ds = dir.path().join("grooved");
    let truth = build_grooved_dataset(&ds, 19, 8).unwrap();
    assert_eq!(truth.failed_points, 0);
    eprintln!(
        "true 50 % loss speeds: smooth {:.4} m/s, grooved {:.4} m/s (alpha {:.3} um, beta {:.0} Pa, mu0 {:.4})",
        truth.smooth_loss_speed,
        truth.grooved_loss_speed,
        truth.web.alpha * 1e6,
        truth.web.beta,
        truth.web.mu0
    );
    // Grooves that matter: the grooved roller keeps traction to clearly higher speeds.
    assert!(
        truth.grooved_loss_speed > 1.5 * truth.smooth_loss_speed,
        "{truth:?}"
    );
    let out = dir.path().join("out");
    // Predicted curves over the tester's whole speed range.
    let cfg = dir.path().join("grooved.toml");
    std::fs::write(
        &cfg,
        format!(
            "[pipeline]\ndataset = {:?}\n[predict]\nspeeds_m_per_s = [0.05, 20.0]\n",
            ds.display().to_string()
        ),
    )
    .unwrap();
    let o = crate::common::bin()
        .args(["fit", "--jobs", "2", "--quiet", "--dataset"])
        .arg(&ds)
        .arg("--config")
        .arg(&cfg)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cur = out.join("current");
    // Loss speeds: a row per roller; the grooved one predicted from the smooth fit.
    let ls = cur.join("traction_loss_speeds.parquet");
    let (fitted, speed) = (
        column(&ls, "fitted_roller"),
        column(&ls, "fitted_speed_m_per_s"),
    );
    assert_eq!(
        fitted,
        [Some(1.0), Some(0.0)],
        "roller1 fitted, roller2 predicted"
    );
    let smooth = speed[0].expect("a predicted loss speed on the smooth roller");
    let grooved = speed[1].expect("a predicted loss speed on the grooved roller");
    eprintln!("predicted from the smooth fit: smooth {smooth:.4} m/s, grooved {grooved:.4} m/s");
    let err = grooved / truth.grooved_loss_speed - 1.0;
    assert!(
        err.abs() < 0.10,
        "grooved loss speed off the truth by {:+.1} %",
        100.0 * err
    );
    // The transfer table: every grooved point, out of sample, within its stated noise:
    // χ² of the normalised residuals within the 99.9 % point of χ²(n), and no point beyond
    // 3.5 σ.
    let tr = cur.join("roller_transfer.parquet");
    let z: Vec<f64> = column(&tr, "residual_over_sigma")
        .into_iter()
        .map(|x| x.expect("every transfer solve converged"))
        .collect();
    assert_eq!(z.len(), 8);
    let chi2: f64 = z.iter().map(|x| x * x).sum();
    eprintln!(
        "out-of-sample residuals / sigma: {z:.2?}, chi2 = {chi2:.2} over {} points",
        z.len()
    );
    assert!(chi2 < 26.1, "chi2 {chi2} > chi2(8) 99.9 % point 26.1");
    assert!(z.iter().all(|x| x.abs() < 3.5), "{z:?}");
    let rollers = column(&tr, "grooved");
    assert!(rollers.iter().all(|g| *g == Some(1.0)));
}

/// The diagnosis keeps each web's baseline start under that web's own inputs (its memo),
/// which holds only if a web's grid optimum does not depend on the webs swept beside it:
/// web 5 and web 8 swept together give, bit for bit, what each gives alone (grid point and
/// ε²), inside the allowed ranges, for the solves of the two alone.
#[test]
fn a_webs_grid_optimum_does_not_depend_on_the_webs_swept_with_it() {
    use webtraction::fit::study::{grid_optima, web_targets};
    let mut fc = config().fit;
    fc.grid_points = 5;
    let all = web_targets(crate::dataset::measurements(), &fc);
    let pick: Vec<_> = all
        .iter()
        .filter(|(p, _)| p.web_id == "web5" || p.web_id == "web8")
        .cloned()
        .collect();
    assert_eq!(pick.len(), 2);
    let together = grid_optima(&pick, &fc);
    // The optimum's ε² too: warm starts leaking from one web's path into another's would
    // move it in its last digits before they moved the grid point.
    let bits = |o: Option<webtraction::fit::study::Optimum>| {
        o.map(|o| (o.alpha.to_bits(), o.beta.to_bits(), o.error2.to_bits()))
    };
    let mut alone_solves = 0;
    for (k, t) in pick.iter().enumerate() {
        let alone = grid_optima(std::slice::from_ref(t), &fc);
        alone_solves += alone.solves;
        assert_eq!(
            bits(alone.optima[0]),
            bits(together.optima[k]),
            "{}",
            t.0.web_id
        );
        let o = alone.optima[0].expect("an optimum");
        let (a, b) = (o.alpha, o.beta);
        assert!(
            a >= fc.alpha_um[0] * 1e-6 && a <= fc.alpha_um[1] * 1e-6,
            "α {a}"
        );
        assert!(b >= fc.beta_pa[0] && b <= fc.beta_pa[1], "β {b}");
    }
    // Each sweep solves every point of every grid point once: 5 × 5 first, then the
    // second sweep's new points, nothing shared between the webs.
    assert_eq!(alone_solves, together.solves);
    let points: usize = pick.iter().map(|t| t.0.points.len()).sum();
    assert!(together.solves >= 25 * points, "{} solves", together.solves);
}
