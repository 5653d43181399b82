//! `docs/validation.md`: the paper's Tables 4 and 5, its μ0 study of web 5 and Fig. 10
//! beside a run's results, generated from the run's tables. Every sentence that
//! interprets a number is computed with that number (counts, ranges, the webs that
//! miss), so the text cannot drift from the tables.

use std::fmt::Write;

use super::{f64s, strs, RunResults};
use crate::output::parquet::{OutputError, Table};
use crate::output::schema::natural_cmp;
use crate::paper;

/// The paper's text on web 5 (Fig. 4): μ0 → optimal β (kPa), α staying at 4 µm.
pub const WEB5_MU0_STUDY: [(f64, f64); 4] = [(0.15, 45.0), (0.20, 15.0), (0.25, 10.0), (0.30, 5.0)];
pub const WEB5_MU0_STUDY_ALPHA_UM: f64 = 4.0;

/// Index of a paper web (`web1` → 0), if the id is one.
fn paper_index(web: &str) -> Option<usize> {
    (0..8).find(|&k| paper::web_id(k) == web)
}

fn col(t: &Table, c: &str) -> Result<Vec<Option<f64>>, OutputError> {
    f64s(t, c)
}

fn need<'a>(r: &'a RunResults, name: &str) -> Result<&'a Table, OutputError> {
    r.table(name).ok_or_else(|| OutputError::MissingColumn {
        table: name.into(),
        column: "(the whole table)".into(),
        expected: "a table of the run",
    })
}

fn f2(v: Option<f64>, scale: f64) -> String {
    v.map_or("—".into(), |x| format!("{:.2}", x * scale))
}

fn open_range(lo: Option<f64>, hi: Option<f64>, scale: f64) -> String {
    open_range_dec(lo, hi, scale, 2)
}

fn open_range_dec(lo: Option<f64>, hi: Option<f64>, scale: f64, dec: usize) -> String {
    format!(
        "{}–{}",
        lo.map_or("open".into(), |x| format!("{:.dec$}", x * scale)),
        hi.map_or("open".into(), |x| format!("{:.dec$}", x * scale))
    )
}

fn list(items: &[String]) -> String {
    match items.len() {
        0 => "none".into(),
        1 => items[0].clone(),
        n => format!("{} and {}", items[..n - 1].join(", "), items[n - 1]),
    }
}

fn web_no(w: &str) -> String {
    w.strip_prefix("web").unwrap_or(w).to_string()
}

/// The search ranges and μ0 protocol from the run's `pipeline.config`.
struct Protocol {
    alpha_um: (f64, f64),
    beta_pa: (f64, f64),
    grid_points: usize,
    sensitivity: Vec<f64>,
    overrides: Vec<(String, f64)>,
    sensitivity_overrides: Vec<(String, Vec<f64>)>,
    ci95: f64,
    predict: Predictions,
}

/// The speeds of the predictions: from, to (m/s) and how many.
struct Predictions {
    from: f64,
    to: f64,
    points: usize,
}

fn protocol(r: &RunResults) -> Protocol {
    let v: serde_json::Value = r
        .tables
        .iter()
        .find_map(|t| t.get_meta("pipeline.config"))
        .and_then(|c| serde_json::from_str(c).ok())
        .unwrap_or_default();
    let f = &v["fit"];
    let pair = |x: &serde_json::Value, d: (f64, f64)| {
        (x[0].as_f64().unwrap_or(d.0), x[1].as_f64().unwrap_or(d.1))
    };
    let nums = |x: &serde_json::Value| -> Vec<f64> {
        x.as_array()
            .map_or(vec![], |a| a.iter().filter_map(|y| y.as_f64()).collect())
    };
    let map = |x: &serde_json::Value| -> Vec<(String, serde_json::Value)> {
        let mut m: Vec<_> = x.as_object().map_or(vec![], |o| {
            o.iter().map(|(k, v)| (k.clone(), v.clone())).collect()
        });
        m.sort_by(|a, b| natural_cmp(&a.0, &b.0));
        m
    };
    let p = &v["predict"];
    let sp = pair(&p["speeds_m_per_s"], (0.05, 10.0));
    Protocol {
        alpha_um: pair(&f["alpha_um"], (1.0, 10.0)),
        beta_pa: pair(&f["beta_Pa"], (5e3, 45e3)),
        grid_points: f["grid_points"].as_u64().unwrap_or(10) as usize,
        sensitivity: nums(&f["mu0_sensitivity"]),
        overrides: map(&f["mu0_override"])
            .into_iter()
            .filter_map(|(k, v)| Some((k, v.as_f64()?)))
            .collect(),
        sensitivity_overrides: map(&f["mu0_sensitivity_override"])
            .into_iter()
            .map(|(k, v)| (k, nums(&v)))
            .collect(),
        ci95: f["measurement_ci95"].as_f64().unwrap_or(0.01),
        predict: Predictions {
            from: sp.0,
            to: sp.1,
            points: p["points"].as_u64().unwrap_or(30) as usize,
        },
    }
}

fn mu_list(v: &[f64]) -> String {
    match (v.first(), v.last()) {
        (Some(a), Some(b)) if v.len() > 1 => format!("{a:.2}–{b:.2}"),
        (Some(a), _) => format!("{a:.2}"),
        _ => "none".into(),
    }
}

/// `docs/validation.md` for the run `r`: the protocol, the paper's tables beside ours, the
/// reading of them and the diagnosis, one function per section.
pub fn markdown(r: &RunResults) -> Result<String, OutputError> {
    let fits = Fits::read(need(r, "contact_fits")?)?;
    let eng = need(r, "engagement_heights")?;
    let sens = need(r, "mu0_sensitivity")?;
    let loss = need(r, "traction_loss_speeds")?;
    let pr = protocol(r);
    let step_um = 2.0 * (pr.alpha_um.1 - pr.alpha_um.0)
        / (pr.grid_points.max(2) - 1) as f64
        / (pr.grid_points.max(2) - 1) as f64;
    let mut s = String::new();
    intro(&mut s, &pr, step_um);
    let t4 = table4(&mut s, &fits, step_um);
    let eng = Engagement::read(eng)?;
    let t5 = table5(&mut s, &eng);
    let w5 = web5_study(&mut s, sens)?;
    let loss = Loss::read(loss)?;
    let errs = fig10(&mut s, &loss);
    s.push_str("\n## Reading the tables\n\n");
    table4_reading(&mut s, &t4, step_um);
    mu0_spread_reading(&mut s, &pr, &fits, step_um);
    uncertainty_reading(&mut s, &pr, &fits);
    web5_reading(&mut s, &w5);
    table5_reading(&mut s, &t5);
    fig10_reading(&mut s, &errs, &eng, &fits, &loss);
    diagnosis_section(&mut s, r);
    next_tests_section(&mut s, r);
    Ok(s)
}

/// The title, what generated the file, and the protocol of the run.
fn intro(s: &mut String, pr: &Protocol, step_um: f64) {
    s.push_str("# Validation against the paper\n\n");
    s.push_str(
        "Rice, Cole & Müftü (1999) beside this implementation. Generated from the tables of the \
         default run (`webtraction run`: `pipelines/paper-1999.toml` on `data/paper-1999`) by \
         `webtraction::report::validation::markdown`; do not edit by hand. A test checks that \
         this file equals what the run generates; regenerate it with\n\n\
         ```sh\nUPDATE_DOCS=1 cargo test --release --test it docs_validation_md_is_current\n```\n\n\
         The dataset is synthesised to reduce back to the paper's Tables 2 and 3 and stack β \
         (`tests/it/dataset.rs`). The fits and predictions below are outputs of the model on \
         those data: nothing in the synthesis knows α_m or the traction-loss speeds.\n\n",
    );
    let overrides: Vec<String> = pr
        .overrides
        .iter()
        .map(|(w, v)| format!("{v:.2} for {w}"))
        .collect();
    let sens_over: Vec<String> = pr
        .sensitivity_overrides
        .iter()
        .map(|(w, v)| format!("{w}: {}", mu_list(v)))
        .collect();
    let _ = writeln!(
        s,
        "Protocol (from the run's `pipeline.config`): μ0 from the low-speed test{}; first sweep \
         {n} × {n} over α {:.0}–{:.0} µm, β {:.0}–{:.0} kPa; second sweep {n} × {n} spanning one \
         first-sweep step either side of the first optimum (α step {:.2} µm); μ0 study at {}{}; \
         the tester's stated 95 % on μd ±{}; predictions over {}–{} m/s ({} speeds) with the exit \
         tension held.\n",
        if overrides.is_empty() {
            String::new()
        } else {
            format!(", overridden: {}", list(&overrides))
        },
        pr.alpha_um.0,
        pr.alpha_um.1,
        pr.beta_pa.0 / 1e3,
        pr.beta_pa.1 / 1e3,
        step_um,
        mu_list(&pr.sensitivity),
        if sens_over.is_empty() {
            String::new()
        } else {
            format!(" ({})", sens_over.join("; "))
        },
        pr.ci95,
        pr.predict.from,
        pr.predict.to,
        pr.predict.points,
        n = pr.grid_points,
    );
}

/// The columns of `contact_fits` the sections read (m, Pa; None where the table has a null).
struct Fits {
    web: Vec<String>,
    alpha: Vec<Option<f64>>,
    beta: Vec<Option<f64>>,
    alpha_refined: Vec<Option<f64>>,
    alpha_range: (Vec<Option<f64>>, Vec<Option<f64>>),
    beta_range: (Vec<Option<f64>>, Vec<Option<f64>>),
    alpha_ci: (Vec<Option<f64>>, Vec<Option<f64>>),
    beta_ci: (Vec<Option<f64>>, Vec<Option<f64>>),
    alpha_ci_scaled: (Vec<Option<f64>>, Vec<Option<f64>>),
    beta_ci_scaled: (Vec<Option<f64>>, Vec<Option<f64>>),
    birge: Vec<Option<f64>>,
}

impl Fits {
    fn read(t: &Table) -> Result<Self, OutputError> {
        let pair = |lo: &str, hi: &str| Ok::<_, OutputError>((col(t, lo)?, col(t, hi)?));
        Ok(Fits {
            web: strs(t, "web_id")?,
            alpha: col(t, "alpha_fit_m")?,
            beta: col(t, "beta_fit_Pa")?,
            alpha_refined: col(t, "alpha_refined_m")?,
            alpha_range: pair("alpha_range_low_m", "alpha_range_high_m")?,
            beta_range: pair("beta_range_low_Pa", "beta_range_high_Pa")?,
            alpha_ci: pair("alpha_ci95_low_m", "alpha_ci95_high_m")?,
            beta_ci: pair("beta_ci95_low_Pa", "beta_ci95_high_Pa")?,
            alpha_ci_scaled: pair("alpha_ci95_scaled_low_m", "alpha_ci95_scaled_high_m")?,
            beta_ci_scaled: pair("beta_ci95_scaled_low_Pa", "beta_ci95_scaled_high_Pa")?,
            birge: col(t, "birge_ratio")?,
        })
    }
}

/// What Table 4 says in words: the paper webs whose α_m lies inside the paper's range,
/// within a refined step of it, or further away, and β_m's ratio to the paper's.
struct Table4Reading {
    papers: usize,
    inside: Vec<String>,
    edge: Vec<String>,
    beta_ratio: Vec<(f64, String)>,
}

/// Table 4 of the paper beside our fits.
fn table4(s: &mut String, fits: &Fits, step_um: f64) -> Table4Reading {
    let Fits {
        web: w,
        alpha: am,
        beta: bm,
        alpha_refined: ar,
        alpha_range: (arl, arh),
        beta_range: (brl, brh),
        alpha_ci: (acl, ach),
        beta_ci: (bcl, bch),
        alpha_ci_scaled: (asl, ash),
        beta_ci_scaled: (bsl, bsh),
        birge,
    } = fits;
    s.push_str("## Table 4\n\n| web | α_m paper (µm) | α_m ours | β_m paper (Pa) | β_m ours | α range paper | α range ours | β range paper (kPa) | β range ours (kPa) | α refined | α 95 % (profile) | β 95 % (profile, kPa) | Birge ratio | α 95 % scaled | β 95 % scaled (kPa) |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    let mut inside = Vec::new();
    let mut edge = Vec::new();
    let mut beta_ratio: Vec<(f64, String)> = Vec::new();
    for k in 0..w.len() {
        let Some(i) = paper_index(&w[k]) else {
            continue;
        };
        let (pa, pb, (plo, phi), (pblo, pbhi), _) = paper::TABLE4[i];
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {}–{} | {} | {}–{} | {} | {} | {} | {} | {} | {} | {} |",
            web_no(&w[k]),
            super::svg::fmt_num(pa),
            f2(am[k], 1e6),
            pb,
            am[k].and(bm[k]).map_or("—".into(), |b| format!("{b:.0}")),
            super::svg::fmt_num(plo),
            super::svg::fmt_num(phi),
            open_range(arl[k], arh[k], 1e6),
            super::svg::fmt_num(pblo / 1e3),
            super::svg::fmt_num(pbhi / 1e3),
            open_range_dec(brl[k], brh[k], 1e-3, 1),
            f2(ar[k], 1e6),
            open_range(acl[k], ach[k], 1e6),
            open_range(bcl[k], bch[k], 1e-3),
            birge[k].map_or("—".into(), |b| format!("{b:.1}")),
            open_range(asl[k], ash[k], 1e6),
            open_range(bsl[k], bsh[k], 1e-3),
        );
        if let Some(a) = am[k] {
            let a = a * 1e6;
            if a >= plo - 1e-9 && a <= phi + 1e-9 {
                inside.push(web_no(&w[k]));
            } else if a >= plo - step_um - 1e-9 && a <= phi + step_um + 1e-9 {
                edge.push(format!(
                    "{} ({:.2} against {}–{})",
                    web_no(&w[k]),
                    a,
                    plo,
                    phi
                ));
            }
        }
        if let Some(b) = bm[k] {
            beta_ratio.push(((b / pb).max(pb / b), web_no(&w[k])));
        }
    }
    Table4Reading {
        papers: w.iter().filter(|x| paper_index(x).is_some()).count(),
        inside,
        edge,
        beta_ratio,
    }
}

/// The columns of `engagement_heights` the sections read.
struct Engagement {
    web: Vec<String>,
    sum: Vec<Option<f64>>,
    rms: Vec<Option<f64>>,
    alpha_web: Vec<Option<f64>>,
    rz_over_rpm: Vec<Option<f64>>,
    rule: Vec<String>,
}

impl Engagement {
    fn read(t: &Table) -> Result<Self, OutputError> {
        Ok(Engagement {
            web: strs(t, "web_id")?,
            sum: col(t, "alpha_c_sum_m")?,
            rms: col(t, "alpha_c_rms_m")?,
            alpha_web: col(t, "alpha_web_m")?,
            rz_over_rpm: col(t, "Rz_over_Rpm_web")?,
            rule: strs(t, "selected_rule")?,
        })
    }
}

/// What Table 5 says in words: the largest deviation from the paper (µm) and for how many
/// of the paper webs the rule agrees with the paper's.
struct Table5Reading {
    deviation_um: f64,
    rule_agrees: usize,
    webs: usize,
}

/// Table 5 of the paper beside the engagement heights from the measured roughness.
fn table5(s: &mut String, eng: &Engagement) -> Table5Reading {
    let Engagement {
        web: ew,
        sum: es,
        rms: er,
        alpha_web: ea,
        rz_over_rpm: ratio,
        rule,
    } = eng;
    let mut t5 = String::from("## Table 5 (from the measured roughness of the run's dataset)\n\n| web | α_c sum paper | ours | α_c rms paper | ours | α_w paper | ours | Rz/Rpm | rule |\n|---|---|---|---|---|---|---|---|---|\n");
    let mut dev5: f64 = 0.0;
    let mut rule_agrees = 0;
    let mut n5 = 0;
    for k in 0..ew.len() {
        let Some(i) = paper_index(&ew[k]) else {
            continue;
        };
        let (ps, prm, pw) = paper::TABLE5[i];
        let _ = writeln!(
            t5,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            web_no(&ew[k]),
            ps,
            f2(es[k], 1e6),
            prm,
            f2(er[k], 1e6),
            pw,
            f2(ea[k], 1e6),
            ratio[k].map_or("—".into(), |x| format!("{x:.2}")),
            if rule[k].is_empty() { "none" } else { &rule[k] },
        );
        for (ours, theirs) in [(es[k], ps), (er[k], prm), (ea[k], pw)] {
            if let Some(o) = ours {
                dev5 = dev5.max((o * 1e6 - theirs).abs());
            }
        }
        let paper_rule = if [0, 4, 7].contains(&i) { "rms" } else { "sum" };
        rule_agrees += usize::from(rule[k] == paper_rule);
        n5 += 1;
    }
    s.push('\n');
    s.push_str(&t5);
    Table5Reading {
        deviation_um: dev5,
        rule_agrees,
        webs: n5,
    }
}

/// One point of web 5's μ0 study: the fit at that μ0 (m, Pa).
struct Mu0Fit {
    mu0: f64,
    alpha: Option<f64>,
    beta: Option<f64>,
}

/// The paper's μ0 study of web 5 (Fig. 4) beside ours; web 5's points in order of μ0.
fn web5_study(s: &mut String, sens: &Table) -> Result<Vec<Mu0Fit>, OutputError> {
    let sw = strs(sens, "web_id")?;
    let (smu, sa, sb) = (
        col(sens, "mu0")?,
        col(sens, "alpha_fit_m")?,
        col(sens, "beta_fit_Pa")?,
    );
    let mut w5: Vec<Mu0Fit> = (0..sw.len())
        .filter(|&k| sw[k] == "web5")
        .filter_map(|k| {
            Some(Mu0Fit {
                mu0: smu[k]?,
                alpha: sa[k],
                beta: sb[k],
            })
        })
        .collect();
    w5.sort_by(|a, b| a.mu0.total_cmp(&b.mu0));
    if !w5.is_empty() {
        s.push_str("\n## Web 5, μ0 study (the paper's Fig. 4)\n\n| μ0 | α paper | α ours | β paper (kPa) | β ours (kPa) |\n|---|---|---|---|---|\n");
        for Mu0Fit { mu0, alpha, beta } in &w5 {
            let paper_b = WEB5_MU0_STUDY
                .iter()
                .find(|p| (p.0 - mu0).abs() < 1e-9)
                .map_or("—".into(), |p| super::svg::fmt_num(p.1));
            let _ = writeln!(
                s,
                "| {mu0:.2} | {} | {} | {paper_b} | {} |",
                super::svg::fmt_num(WEB5_MU0_STUDY_ALPHA_UM),
                f2(*alpha, 1e6),
                beta.map_or("—".into(), |x| format!("{:.1}", x / 1e3))
            );
        }
    }
    Ok(w5)
}

/// The columns of `traction_loss_speeds` the sections read (m/s), at the roller each web
/// was fitted on (`fitted_roller`): the paper's comparison; other rollers are predictions
/// out of sample, in `roller_transfer`.
struct Loss {
    web: Vec<String>,
    mu0: Vec<Option<f64>>,
    measured: Vec<Option<f64>>,
    fitted: Vec<Option<f64>>,
    sum: Vec<Option<f64>>,
    rms: Vec<Option<f64>>,
    max: Vec<Option<f64>>,
    selected: Vec<Option<f64>>,
    rule: Vec<String>,
}

impl Loss {
    fn read(t: &Table) -> Result<Self, OutputError> {
        fn on<T>(v: Vec<T>, fitted_roller: &[Option<bool>]) -> Vec<T> {
            v.into_iter()
                .zip(fitted_roller)
                .filter(|(_, f)| **f == Some(true))
                .map(|(x, _)| x)
                .collect()
        }
        let fitted_roller = t.bools("fitted_roller")?;
        let keep = |v| on(v, fitted_roller);
        let keep_s = |v| on(v, fitted_roller);
        Ok(Loss {
            web: keep_s(strs(t, "web_id")?),
            mu0: keep(col(t, "mu0")?),
            measured: keep(col(t, "measured_speed_m_per_s")?),
            fitted: keep(col(t, "fitted_speed_m_per_s")?),
            sum: keep(col(t, "sum_speed_m_per_s")?),
            rms: keep(col(t, "rms_speed_m_per_s")?),
            max: keep(col(t, "max_speed_m_per_s")?),
            selected: keep(col(t, "selected_speed_m_per_s")?),
            rule: keep_s(strs(t, "selected_rule")?),
        })
    }
}

/// A web's predicted traction-loss speed against the measured one, with the selected rule.
struct LossError {
    web: String,
    /// predicted / measured − 1.
    error: f64,
    rule: String,
}

/// The speeds at 50 % traction loss (Fig. 10); the relative error of each web that has one.
fn fig10(s: &mut String, loss: &Loss) -> Vec<LossError> {
    s.push_str("\n## Speed at 50 % traction loss (Fig. 10)\n\n| web | μ0 | measured (m/s) | fitted | sum | rms | max | selected rule | selected error |\n|---|---|---|---|---|---|---|---|---|\n");
    let speed = |v: &[Option<f64>], k: usize| v[k].map_or("—".into(), |x| format!("{x:.3}"));
    let mut errs = Vec::new();
    for k in 0..loss.web.len() {
        let err = loss.measured[k]
            .zip(loss.selected[k])
            .map(|(m, p)| p / m - 1.0);
        let rule = &loss.rule[k];
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            web_no(&loss.web[k]),
            loss.mu0[k].map_or("—".into(), |x| format!("{x:.3}")),
            speed(&loss.measured, k),
            speed(&loss.fitted, k),
            speed(&loss.sum, k),
            speed(&loss.rms, k),
            speed(&loss.max, k),
            if rule.is_empty() { "none" } else { rule },
            err.map_or("—".into(), |e| format!("{:+.0} %", 100.0 * e)),
        );
        if let Some(error) = err {
            errs.push(LossError {
                web: loss.web[k].clone(),
                error,
                rule: rule.clone(),
            });
        }
    }
    errs
}

/// Table 4 in words: where α_m lies against the paper's ranges, how far β_m is.
fn table4_reading(s: &mut String, t4: &Table4Reading, step_um: f64) {
    let Table4Reading {
        papers: n_paper,
        inside,
        edge,
        beta_ratio,
    } = t4;
    let outside = n_paper - inside.len() - edge.len();
    let _ = write!(
        s,
        "**Table 4.** α_m is the second-sweep optimum, as in the paper. Of {n_paper} webs, {} \
         lie inside the paper's α range ({}){}{}. ",
        inside.len(),
        if inside.is_empty() {
            "none".into()
        } else {
            format!("webs {}", list(inside))
        },
        if edge.is_empty() {
            String::new()
        } else {
            format!(
                "; {} within one refined grid step ({:.2} µm) of it: {}",
                edge.len(),
                step_um,
                list(edge)
            )
        },
        if outside > 0 {
            format!("; {outside} further away")
        } else {
            String::new()
        },
    );
    let mut beta_ratio: Vec<&(f64, String)> = beta_ratio.iter().collect();
    beta_ratio.sort_by(|a, b| b.0.total_cmp(&a.0));
    if let Some((r0, web)) = beta_ratio.first() {
        let _ = write!(
            s,
            "β_m differs from the paper's by up to a factor of {r0:.1} (web {web}). "
        );
    }
}

/// The smallest and the largest of `v` (±∞ for an empty list).
fn minmax(v: &[f64]) -> (f64, f64) {
    (
        v.iter().cloned().fold(f64::INFINITY, f64::min),
        v.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
    )
}

/// The μ0 study in words: how far β_m and α_m move over it, against the searched ranges.
fn mu0_spread_reading(s: &mut String, pr: &Protocol, fits: &Fits, step_um: f64) {
    let (w, (arl, arh), (brl, brh)) = (&fits.web, &fits.alpha_range, &fits.beta_range);
    let beta_span = pr.beta_pa.1 - pr.beta_pa.0;
    let mut bfr = Vec::new();
    let mut amove: Vec<f64> = Vec::new();
    for k in 0..w.len() {
        if let (Some(bl), Some(bh)) = (brl[k], brh[k]) {
            bfr.push((bh - bl) / beta_span);
        }
        if let (Some(al), Some(ah)) = (arl[k], arh[k]) {
            amove.push((ah - al) * 1e6 / step_um);
        }
    }
    let alpha_span_m = (pr.alpha_um.1 - pr.alpha_um.0) * 1e-6;
    let afr: Vec<f64> = (0..w.len())
        .filter_map(|k| Some((arh[k]? - arl[k]?) / alpha_span_m))
        .collect();
    if !bfr.is_empty() && !afr.is_empty() {
        let (blo, bhi) = minmax(&bfr);
        let (_, ahi) = minmax(&amove);
        let (_, afhi) = minmax(&afr);
        let still = amove.iter().filter(|m| **m < 0.01).count();
        let _ = writeln!(
            s,
            "Over the μ0 study, β_m spans {:.0}–{:.0} % of the searched β range while α_m spans at \
             most {:.0} % of the searched α range (at most {:.1} refined steps; {} of {} webs not \
             at all): {}.\n",
            100.0 * blo,
            100.0 * bhi,
            100.0 * afhi,
            ahi,
            still,
            amove.len(),
            if afhi < 0.5 * blo {
                "β is weakly determined and α is not, as the paper found"
            } else {
                "the paper's finding (β weakly determined, α well determined) is not reproduced on this run"
            }
        );
    }
}

/// The intervals in words: the Birge ratio and the scaled intervals against the ranges.
fn uncertainty_reading(s: &mut String, pr: &Protocol, fits: &Fits) {
    let (w, (asl, ash), (bsl, bsh)) = (&fits.web, &fits.alpha_ci_scaled, &fits.beta_ci_scaled);
    let (alpha_span, bsp) = (pr.alpha_um.1 - pr.alpha_um.0, pr.beta_pa.1 - pr.beta_pa.0);
    let mut afrac = Vec::new();
    let mut bfrac = Vec::new();
    let mut beta_open = 0;
    for k in 0..w.len() {
        let a = (
            asl[k].map_or(pr.alpha_um.0, |x| x * 1e6),
            ash[k].map_or(pr.alpha_um.1, |x| x * 1e6),
        );
        let b = (
            bsl[k].unwrap_or(pr.beta_pa.0),
            bsh[k].unwrap_or(pr.beta_pa.1),
        );
        afrac.push((a.1 - a.0) / alpha_span);
        bfrac.push((b.1 - b.0) / bsp);
        beta_open += usize::from(bsl[k].is_none() || bsh[k].is_none());
    }
    let bir: Vec<f64> = fits.birge.iter().flatten().cloned().collect();
    if !bir.is_empty() {
        let ((b0, b1), (a0, a1), (f0, f1)) = (minmax(&bir), minmax(&afrac), minmax(&bfrac));
        let _ = writeln!(
            s,
            "**Uncertainty.** The profile-likelihood intervals use the tester's stated ±{} (95 %) as \
             the measurement error. {} (χ²_min/dof, the Birge ratio, is {b0:.1}–{b1:.1}), so the \
             second set of intervals scales Δχ² by it. As a fraction of the searched range, the \
             scaled α interval is {:.0}–{:.0} %, the β interval {:.0}–{:.0} %, and β's interval \
             reaches a search bound for {beta_open} of the {} webs.\n",
            pr.ci95,
            if b1 > 1.0 { "The model misfits beyond that" } else { "The model fits within it" },
            100.0 * a0,
            100.0 * a1,
            100.0 * f0,
            100.0 * f1,
            w.len(),
        );
    }
}

/// Web 5's μ0 study in words, when it has the paper's four points.
fn web5_reading(s: &mut String, w5: &[Mu0Fit]) {
    if w5.len() != WEB5_MU0_STUDY.len() {
        return;
    }
    let alphas: Vec<f64> = w5.iter().filter_map(|x| x.alpha).map(|a| a * 1e6).collect();
    let (alo, ahi) = minmax(&alphas);
    let betas: Vec<String> = w5
        .iter()
        .map(|x| x.beta.map_or("—".into(), |b| format!("{:.1}", b / 1e3)))
        .collect();
    let falling = w5.windows(2).all(|p| match (p[0].beta, p[1].beta) {
        (Some(a), Some(b)) => b < a,
        _ => false,
    });
    let _ = writeln!(
        s,
        "**Web 5 μ0 study.** Over μ0 {}, α_m stays within {:.2}–{:.2} µm (paper: 4 µm) while β \
         {} {} kPa (paper: 45, 15, 10, 5).\n",
        mu_list(&w5.iter().map(|x| x.mu0).collect::<Vec<_>>()),
        alo,
        ahi,
        if falling { "falls" } else { "goes" },
        betas.join(" → "),
    );
}

/// Table 5 in words.
fn table5_reading(s: &mut String, t5: &Table5Reading) {
    let Table5Reading {
        deviation_um: dev5,
        rule_agrees,
        webs: n5,
    } = t5;
    if *n5 > 0 {
        let _ = writeln!(
            s,
            "**Table 5.** From the measured roughness, every engagement height is within {dev5:.2} µm \
             of the paper's printed value, and the paper's rule selects the rule the paper \
             underlines (rms for webs 1, 5, 8, sum for the others) for {rule_agrees} of {n5} webs.\n"
        );
    }
}

/// Fig. 10 in words: the webs within ±25 %, each miss beside α_m, and web 8.
fn fig10_reading(s: &mut String, errs: &[LossError], eng: &Engagement, fits: &Fits, loss: &Loss) {
    if errs.is_empty() {
        return;
    }
    let within = errs.iter().filter(|e| e.error.abs() <= 0.25).count();
    let mut misses: Vec<String> = errs
        .iter()
        .filter(|e| e.error.abs() > 0.25)
        .map(|e| {
            format!(
                "web {} ({}, {:+.0} %)",
                web_no(&e.web),
                e.rule,
                100.0 * e.error
            )
        })
        .collect();
    misses.sort();
    let w8 = errs.iter().find(|e| e.web == "web8");
    let _ = write!(
        s,
        "**Fig. 10.** Measured speeds interpolate μd = μ0/2 in log V between test points; \
         predicted speeds bisect the model's μ(V) (exit tension held, α_c by each rule, β from \
         stack compression where the web has a compression test, β_m otherwise, as the paper \
         did). With the selected rule, {} of {} webs are within ±25 %; outside: {}.",
        within,
        errs.len(),
        list(&misses)
    );
    // Each miss beside α_m and the fitted-parameter prediction.
    for LossError {
        web,
        error: e,
        rule,
    } in errs.iter().filter(|e| e.error.abs() > 0.25)
    {
        let ac = eng
            .web
            .iter()
            .position(|x| x == web)
            .and_then(|k| match rule.as_str() {
                "sum" => eng.sum[k],
                "rms" => eng.rms[k],
                _ => None,
            });
        let a_m = fits
            .web
            .iter()
            .position(|x| x == web)
            .and_then(|k| fits.alpha[k]);
        let lk = loss.web.iter().position(|x| x == web);
        let fitted = lk
            .and_then(|k| loss.measured[k].zip(loss.fitted[k]))
            .map(|(m, p)| p / m - 1.0);
        if let (Some(ac), Some(a_m)) = (ac, a_m) {
            let _ = write!(
                s,
                " Web {}: α_c by {rule} is {:.2} µm against α_m = {:.2} µm ({} than the fit), {:+.0} % with the rule{}.",
                web_no(web),
                ac * 1e6,
                a_m * 1e6,
                if ac > a_m { "larger" } else { "smaller" },
                100.0 * e,
                fitted.map_or(String::new(), |f| format!(", {:+.0} % with the fitted parameters", 100.0 * f)),
            );
        }
    }
    if let Some(LossError { error: e, .. }) = w8 {
        let _ = write!(
            s,
            " Web 8 is {} by a factor of {:.1}{}.",
            if *e > 0.0 {
                "over-predicted"
            } else {
                "under-predicted"
            },
            (1.0 + e).max(1.0 / (1.0 + e)),
            if *e > 0.25 {
                ", as the paper reports"
            } else {
                ""
            }
        );
    }
    s.push('\n');
}

/// The diagnosis section from the run's `diagnosis` table, or why there is none.
fn diagnosis_section(s: &mut String, r: &RunResults) {
    s.push_str("\n## Diagnosis\n\n");
    match r.table("diagnosis").map(diagnosis_markdown) {
        Some(d) => s.push_str(d.trim_end()),
        None => s.push_str(
            "This run has no diagnosis stage: the residuals beyond the tester's error (the Birge \
             ratio above) are not attributed to a cause here.",
        ),
    }
    s.push('\n');
}

/// What the diagnosis proposes to measure next, from the `next_tests` table and its
/// metadata (nothing when the run has no such table).
fn next_tests_section(s: &mut String, r: &RunResults) {
    let Some(t) = r.table("next_tests") else {
        return;
    };
    s.push_str("\n## The next test\n\n");
    s.push_str(&super::next::NextTests::read(t).markdown());
}

/// The diagnosis section from the run's `diagnosis` table: one row per scope (the dataset
/// first) and the evidence of each, and where the power study lives.
fn diagnosis_markdown(t: &Table) -> String {
    let text = |name: &str, k: usize| -> String {
        t.columns
            .iter()
            .find(|c| c.name == name)
            .map(|c| match c.data.json(k) {
                serde_json::Value::Null => "–".to_string(),
                serde_json::Value::String(x) => x,
                v => v.to_string(),
            })
            .unwrap_or_else(|| "–".into())
    };
    let num = |name: &str, k: usize, fmt: &dyn Fn(f64) -> String| -> String {
        t.columns
            .iter()
            .find(|c| c.name == name)
            .and_then(|c| c.data.json(k).as_f64())
            .map_or("–".into(), fmt)
    };
    let sig = |x: f64| {
        if x != 0.0 && !(1e-3..1e5).contains(&x.abs()) {
            format!("{x:.3e}")
        } else {
            format!("{x:.4}")
        }
    };
    let mut s = String::from(
        "What the paper's model gets wrong on these data, which catalogued physical cause \
         explains it, and the gain out of sample (the `diagnosis` table; decision rule in its \
         metadata `diagnosis.decision_rule` and in `src/diagnose/mod.rs`). A cause is named \
         on the size of the improvement (Δχ² over the noise scale, calibrated by simulation, \
         Westfall–Young adjusted over the testable candidates); `ambiguous` lists the \
         candidates this design cannot tell apart. Held-out RMSE: leave \
         one test point out per web, every parameter refitted on the other points (a \
         Levenberg–Marquardt fit of each fold, so no point informs its own prediction; \
         `[diagnose] cv`). How often the rule finds each \
         hidden effect, and how often it names a cause on null data, is measured in \
         [docs/power.md](power.md).\n\n\
         | scope | cause | confounded with | parameter | estimate | 95 % CI | Δχ²/s² | p (adjusted) | baseline CV RMSE | extended CV RMSE | gain % | covariate |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for k in 0..t.rows() {
        let ci = match (
            num("ci95_low", k, &|x| sig(x)),
            num("ci95_high", k, &|x| sig(x)),
        ) {
            (a, b) if a != "–" && b != "–" => format!("{a}–{b}"),
            _ => "–".into(),
        };
        let param = match text("parameter_unit", k).as_str() {
            "–" => text("parameter", k),
            u => format!("{} [{u}]", text("parameter", k)),
        };
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            text("scope", k),
            text("cause", k),
            text("confounded_with", k),
            param,
            num("estimate", k, &|x| sig(x)),
            ci,
            num("statistic", k, &|x| format!("{x:.1}")),
            num("p_adjusted", k, &|x| sig(x)),
            num("baseline_cv_rmse", k, &|x| format!("{x:.4}")),
            num("extended_cv_rmse", k, &|x| format!("{x:.4}")),
            num("gain_pct", k, &|x| format!("{x:.1}")),
            text("covariate", k),
        ));
    }
    s.push_str("\nEvidence:\n\n");
    for k in 0..t.rows() {
        s.push_str(&format!(
            "- **{}** ({}): {}\n",
            text("scope", k),
            text("cause", k),
            text("evidence", k)
        ));
    }
    s.push_str(&power_summary());
    s
}

/// docs/power.md, built into the binary: the measured power of the decision rule.
const POWER_MD: &str = include_str!("../../docs/power.md");

/// The results of the power study (the part of docs/power.md between its `results`
/// markers), under a heading of its own.
fn power_summary() -> String {
    let (start, end) = ("<!-- results -->", "<!-- /results -->");
    let body = POWER_MD
        .find(start)
        .and_then(|a| {
            let from = a + start.len();
            POWER_MD[from..]
                .find(end)
                .map(|b| &POWER_MD[from..from + b])
        })
        .unwrap_or("\n(docs/power.md has no results section)\n");
    format!(
        "\n### Power of the decision rule\n\nMeasured on designed datasets by `examples/power.rs` ([docs/power.md](power.md): designs, seeds, what counts as found):\n{body}"
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_power_summary_is_docs_power_md_results() {
        // The section is the measured table of docs/power.md: one row per effect of
        // examples/power.rs, the null first.
        let s = power_summary();
        assert!(!s.contains("has no results section"), "{s}");
        for effect in [
            "| none |",
            "| friction-load |",
            "| humidity",
            "| air-temperature |",
            "| entry-tension |",
            "| side-leakage |",
            "| permeability |",
            "| contact-gt |",
            "| inertia |",
        ] {
            assert!(s.contains(effect), "no row {effect} in {s}");
        }
    }
}
