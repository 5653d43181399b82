//! `webtraction roller`: size the grooves a line needs for one web. The web's files (and
//! the catalogs and the rollers' maps) are measured and the web is fitted exactly as
//! `fit` does ([`super::fit::fit_view`], [`crate::fit::study::run`] without profiles,
//! sensitivity fits or predicted curves); its fit (the grid optimum (α_m, β_m) that the
//! predictions use, and μ0) then goes to [`crate::fit::sizing::search`] over the stated
//! range of pitch, width and depth.

use std::path::Path;

use serde_json::{json, Value};

use super::dataset::FileRole;
use super::ingest::measure_files;
use super::run::{scan_dataset, RunError};
use crate::fit::sizing::{self, DesignResult, Sizing, SizingRequest};
use crate::fit::study::{web_problem, StudyConfig};
use crate::ingest::MemoryBudget;
use crate::physics::{GroovePressure, Parabolic};
use crate::stats::roughness::FeatureOptions;

/// What `roller` was asked.
#[derive(Debug, Clone)]
pub struct RollerRequest {
    pub web_id: String,
    pub speed: f64,
    pub keep: f64,
    /// Web tension at the roller (N/m); None: the exit tension of the web's traction logs.
    pub tension: Option<f64>,
}

/// The fitted web and the search.
#[derive(Debug, Clone)]
pub struct RollerAnswer {
    pub web_id: String,
    pub roller_id: String,
    pub alpha: f64,
    pub beta: f64,
    pub mu0: f64,
    pub request: SizingRequest,
    pub sizing: Sizing,
}

/// The allowed ranges of the arguments: (flag, low, high, unit).
pub const SPEED_RANGE: (f64, f64) = (0.05, 30.0);
pub const KEEP_RANGE: (f64, f64) = (0.05, 0.99);
pub const TENSION_RANGE: (f64, f64) = (10.0, 5000.0);

/// Check an argument against its range: the message names the flag and the range.
pub fn check_range(flag: &str, v: f64, range: (f64, f64), unit: &str) -> Result<(), String> {
    if v.is_finite() && v >= range.0 && v <= range.1 {
        return Ok(());
    }
    Err(format!(
        "{flag} {v}: must lie in [{}, {}]{unit}",
        range.0, range.1
    ))
}

/// Measure the web's files, fit it as `fit` does and search the grooves.
pub fn roller(
    dataset: &Path,
    cfg: &StudyConfig,
    req: &RollerRequest,
) -> Result<RollerAnswer, RunError> {
    let files = scan_dataset(dataset)?;
    // Only this web's files, the catalogs and the maps of surfaces that are no web's
    // (the rollers').
    let webs: std::collections::BTreeSet<String> = files
        .iter()
        .filter_map(|(_, r)| match r {
            FileRole::Traction { web_id }
            | FileRole::Friction { web_id }
            | FileRole::Compression { web_id } => Some(web_id.clone()),
            _ => None,
        })
        .collect();
    if !webs.contains(&req.web_id) {
        return Err(RunError::Dataset(format!(
            "--web {}: no such web with files in {} (webs: {})",
            req.web_id,
            dataset.display(),
            webs.iter().cloned().collect::<Vec<_>>().join(", ")
        )));
    }
    let files: Vec<_> = files
        .into_iter()
        .filter(|(_, r)| match r {
            FileRole::WebCatalog | FileRole::RollerCatalog => true,
            FileRole::HeightMap { surface_id, .. } => {
                surface_id == &req.web_id || !webs.contains(surface_id)
            }
            FileRole::Traction { web_id }
            | FileRole::Friction { web_id }
            | FileRole::Compression { web_id } => web_id == &req.web_id,
            _ => false,
        })
        .collect();
    let m = measure_files(
        dataset,
        files,
        &FeatureOptions::default(),
        &MemoryBudget::from_option(None),
    )
    .map_err(|e| RunError::Dataset(format!("{}: {e}", dataset.display())))?;
    let (mut view, left_out) = super::fit::fit_view(&m, &cfg.fit);
    let unfit =
        |why: String| RunError::Dataset(format!("--web {}: cannot be fitted: {why}", req.web_id));
    if let Some(r) = left_out
        .iter()
        .find(|r| r.severity == crate::measure::Severity::Error)
    {
        return Err(unfit(format!("{}: {}", r.file, r.reason)));
    }
    view.webs.retain(|w| w.web_id == req.web_id);
    let mut fit_cfg = cfg.clone();
    fit_cfg.fit.profiles = false;
    fit_cfg.fit.mu0_sensitivity.clear();
    fit_cfg.fit.mu0_sensitivity_override.clear();
    fit_cfg.predict.points = 0;
    let study = crate::fit::study::run(&view, &fit_cfg);
    let fit = study
        .fits
        .iter()
        .find(|f| f.web_id == req.web_id)
        .ok_or_else(|| {
            unfit("no fit (no mu0, or no traction point on a nonvented roller)".into())
        })?;
    let best = fit
        .second
        .ok_or_else(|| unfit("every solve of its grid failed".into()))?;
    let problem = web_problem(&view, &req.web_id, &fit_cfg.fit)
        .ok_or_else(|| unfit("its catalog entries or points were refused".into()))?;
    let roller_id = crate::fit::study::fit_roller(&view, &req.web_id)
        .unwrap_or_default()
        .to_string();
    let mut case = problem.case;
    case.contact = Parabolic {
        alpha: best.alpha,
        beta: best.beta,
    }
    .into();
    case.mu0 = fit.mu0;
    let tension = req.tension.unwrap_or_else(|| {
        view.traction
            .iter()
            .find(|t| t.web_id == req.web_id && t.roller_id == roller_id)
            .map_or(crate::paper::EXIT_TENSION_N_PER_M, |t| {
                t.exit_tension_setpoint
            })
    });
    let composite_rq = match (
        view.surface(&req.web_id),
        view.surfaces.iter().find(|s| s.is_roller),
    ) {
        (Some(w), Some(r)) => Some((w.sq.mean * w.sq.mean + r.sq.mean * r.sq.mean).sqrt()),
        _ => None,
    };
    let request = SizingRequest {
        case,
        speed: req.speed,
        keep: req.keep,
        tension,
        composite_rq,
    };
    let sizing = sizing::search(&request);
    Ok(RollerAnswer {
        web_id: req.web_id.clone(),
        roller_id,
        alpha: best.alpha,
        beta: best.beta,
        mu0: fit.mu0,
        request,
        sizing,
    })
}

fn branch_name(b: Option<GroovePressure>) -> &'static str {
    match b {
        None => "nonvented",
        Some(GroovePressure::Ideal) => "ideal venting",
        Some(GroovePressure::Solved) => "groove pressure solved",
    }
}

/// One design as JSON (SI units in the keys; `keep_lost_above_m_per_s` is set by
/// [`answer_json`], which knows the scan's top).
pub fn design_json(d: &DesignResult) -> Value {
    json!({
        "groove_pitch_m": d.grooves.map(|g| g.pitch),
        "groove_width_m": d.grooves.map(|g| g.width),
        "groove_depth_m": d.grooves.map(|g| g.depth),
        "land_width_m": d.grooves.map(|g| g.land_width()),
        "groove_pressure": branch_name(d.branch),
        "keeps": d.keeps,
        "mu_ratio_at_speed": d.mu_ratio_at_speed,
        "min_mu_ratio_to_speed": d.min_mu_ratio,
        "keep_lost_at_m_per_s": d.loss_speed,
        "keep_lost_above_m_per_s": Value::Null,
        "land_film_m": d.land_film,
        "rule_keeps": d.rule_keeps,
        "newton_iterations": d.newton_iterations,
        "error": d.error,
    })
}

/// The whole answer as one JSON object: the fit, the search range, the smooth roller,
/// the designs that keep traction (listing order), and the designs on which the rule of
/// thumb and the model disagree.
pub fn answer_json(a: &RollerAnswer) -> Value {
    let r = &a.request;
    let top = sizing::SCAN_TOP_FACTOR * r.speed;
    let with_top = |d: &DesignResult| {
        let mut v = design_json(d);
        v["keep_lost_above_m_per_s"] = if d.loss_speed_above_top {
            json!(top)
        } else {
            Value::Null
        };
        v
    };
    let keeping: Vec<Value> = a.sizing.keeping().map(with_top).collect();
    let disagree: Vec<Value> = a
        .sizing
        .designs
        .iter()
        .filter(|d| d.error.is_none() && d.rule_keeps.is_some_and(|k| k != d.keeps))
        .map(with_top)
        .collect();
    let refused: Vec<Value> = a
        .sizing
        .designs
        .iter()
        .filter(|d| d.error.is_some())
        .map(with_top)
        .collect();
    json!({
        "web_id": a.web_id,
        "fit_roller_id": a.roller_id,
        "alpha_m": a.alpha,
        "beta_Pa": a.beta,
        "mu0": a.mu0,
        "speed_m_per_s": r.speed,
        "keep_fraction": r.keep,
        "tension_N_per_m": r.tension,
        "composite_rq_m": r.composite_rq,
        "rule": format!("film over the lands at V <= {} x composite Rq", sizing::RULE_ROUGHNESS_MULTIPLE),
        "search_range": {
            "groove_pitch_m": sizing::PITCHES_M,
            "groove_width_m": sizing::WIDTHS_M,
            "groove_depth_m": sizing::DEPTHS_M,
            "land": "land width >= groove width",
            "designs": a.sizing.designs.len(),
        },
        "smooth": with_top(&a.sizing.smooth),
        "designs": keeping,
        "rule_disagrees": disagree,
        "refused": refused,
    })
}

/// A readable table of the answer.
pub fn readable(a: &RollerAnswer) -> String {
    let r = &a.request;
    let top = sizing::SCAN_TOP_FACTOR * r.speed;
    let mut s = format!(
        "web {} fitted on {}: alpha {:.3} um, beta {:.0} Pa, mu0 {:.4}; line: V = {} m/s, T = {} N/m, keep mu >= {} mu0\n",
        a.web_id,
        a.roller_id,
        a.alpha * 1e6,
        a.beta,
        a.mu0,
        r.speed,
        r.tension,
        r.keep
    );
    let rq = r
        .composite_rq
        .map_or("no roughness maps: rule unknown".to_string(), |q| {
            format!(
                "composite Rq {:.3} um, rule film <= {:.3} um",
                q * 1e6,
                3.0 * q * 1e6
            )
        });
    s.push_str(&format!(
        "search: pitch 1-20 mm, width 0.3-5 mm, depth 0.1-1 mm, land >= width ({} designs); {rq}\n",
        a.sizing.designs.len()
    ));
    let margin = |d: &DesignResult| match (d.loss_speed, d.loss_speed_above_top) {
        (Some(v), _) => format!("{v:.3}"),
        (None, true) => format!("> {top:.3}"),
        _ => "-".into(),
    };
    let opt = |v: Option<f64>, k: f64| v.map_or("-".into(), |x| format!("{:.3}", x * k));
    let rule = |d: &DesignResult| match d.rule_keeps {
        Some(true) => "keeps",
        Some(false) => "loses",
        None => "-",
    };
    let sm = &a.sizing.smooth;
    s.push_str(&format!(
        "smooth roller: {} (mu/mu0 at V {}, falls to {} at {} m/s; land film {} um; rule: {}){}\n",
        if sm.keeps {
            "keeps traction"
        } else {
            "loses traction"
        },
        opt(sm.mu_ratio_at_speed, 1.0),
        r.keep,
        margin(sm),
        opt(sm.land_film, 1e6),
        rule(sm),
        sm.error
            .as_ref()
            .map_or(String::new(), |e| format!(" error: {e}"))
    ));
    s.push_str(
        "pitch_mm  width_mm  depth_mm  land_mm  groove pressure          mu/mu0@V  lost at (m/s)  land film (um)  rule\n",
    );
    let mut n = 0;
    for (d, g) in a.sizing.keeping().filter_map(|d| Some((d, d.grooves?))) {
        n += 1;
        s.push_str(&format!(
            "{:>8.1}  {:>8.2}  {:>8.2}  {:>7.2}  {:<24}  {:>8}  {:>13}  {:>14}  {}\n",
            g.pitch * 1e3,
            g.width * 1e3,
            g.depth * 1e3,
            g.land_width() * 1e3,
            branch_name(d.branch),
            opt(d.mu_ratio_at_speed, 1.0),
            margin(d),
            opt(d.land_film, 1e6),
            rule(d)
        ));
    }
    if n == 0 {
        s.push_str("(no design of the range keeps traction to V)\n");
    }
    let disagree = a
        .sizing
        .designs
        .iter()
        .filter(|d| d.error.is_none() && d.rule_keeps.is_some_and(|k| k != d.keeps))
        .count();
    let refused = a
        .sizing
        .designs
        .iter()
        .filter(|d| d.error.is_some())
        .count();
    s.push_str(&format!(
        "{n} of {} designs keep traction; the rule of thumb disagrees with the model on {disagree}; {refused} refused by the model (sag into the grooves or a failed solve; --json lists them with the reason)\n",
        a.sizing.designs.len()
    ));
    s
}
