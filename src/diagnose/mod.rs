//! The diagnosis: where the 1999 model misfits measured traction data, which catalogued
//! physical cause explains it, and what the extended model gains out of sample.
//!
//! Flow: the contact-parameter study's two grid sweeps (`fit::study`) give each web's
//! starting (α, β) → [`data`] gathers the points, their standard errors and
//! covariates → every [`models::Candidate`] is fitted by Levenberg–Marquardt from the
//! baseline and predicts each point held out ([`select`]) → the baseline's residuals are
//! tested for structure ([`residuals`]) → the decision rule below names a cause per scope
//! (the dataset, then each web).
//!
//! **Decision rule.** At a scope (all points of the dataset, or one web's), a candidate is
//! *named* when all three hold:
//! 1. its held-out squared errors beat the baseline's: the one-sided Wilcoxon
//!    signed-rank test on dᵢ = (e²_base,i − e²_cand,i)/seᵢ² over the held-out points
//!    (robust to the heavy tails of squared-error differences) gives p < `level` (5 %)
//!    after Holm's correction over the candidates tried;
//! 2. ΔAICc = AICc_cand − AICc_base < `delta_aicc` (−2), AICc = N ln(SSE/N) + 2k +
//!    2k(k+1)/(N − k − 1) with SSE the weighted in-sample residual sum and k the fitted
//!    parameters plus the variance;
//! 3. the held-out RMSE falls (gain > 0).
//!
//! The winner is the named candidate with the largest gain; every other named candidate
//! whose held-out squared errors the winner's do not beat (the same test, at `level`) is
//! listed in the evidence as one this design cannot tell apart. With none named, the cause is
//! `unexplained` when the baseline's residual structure is real (the Holm family of
//! `residuals`), with the covariate the residuals follow, and `none` otherwise.

pub mod data;
pub mod models;
pub mod residuals;
pub mod select;

use crate::units::longest_first_mut;
use serde::Deserialize;
use thiserror::Error;

use crate::fit::study::{self, FitConfig, StudyConfig};
use crate::measure::Measurements;
use crate::physics::Extension;
use crate::stats::hypothesis::{holm, wilcoxon_greater};
use data::WebData;
use models::{
    AirTemperature, Baseline, Candidate, ContactGt, FrictionLoad, Permeability, Physics, Switched,
    WebEngine,
};
use residuals::{ResidualRow, Structure};
pub use select::CvMethod;
use select::{run_candidate, CandidateFit, FitLimits};

/// `[diagnose]` of a pipeline file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DiagnoseConfig {
    /// Family-wise significance level of the paired CV test and of the structure tests.
    pub level: f64,
    /// ΔAICc a named cause must reach (below this).
    pub delta_aicc: f64,
    /// Allowed range of the friction-load exponent n.
    pub exponent: [f64; 2],
    /// Allowed range of the permeability k (m²).
    pub permeability_m2: [f64; 2],
    /// Allowed range of the Greenwood–Tripp composite roughness σ (µm).
    pub gt_sigma_um: [f64; 2],
    /// Allowed range of the Greenwood–Tripp scale K (Pa).
    pub gt_scale_pa: [f64; 2],
    /// Catalogue entries to try (default: every one), by their kebab-case ids.
    #[serde(deserialize_with = "extensions")]
    pub candidates: Vec<Extension>,
    pub full_iterations: usize,
    pub cv_iterations: usize,
    /// How a held-out fold is refitted (`one-step` or `refit`; see [`select`]).
    pub cv: CvMethod,
    /// Points per axis of the baseline's two grid sweeps that start the LM fits (the
    /// `fit` command keeps the paper's 10 × 10).
    pub grid_points: usize,
}

/// A list of extension ids (an unknown id is an error that lists the catalogue).
fn extensions<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<Extension>, D::Error> {
    Vec::<String>::deserialize(d)?
        .iter()
        .map(|s| s.parse().map_err(serde::de::Error::custom))
        .collect()
}

impl Default for DiagnoseConfig {
    fn default() -> Self {
        Self {
            level: 0.05,
            delta_aicc: -2.0,
            exponent: [0.2, 2.0],
            permeability_m2: [1e-22, 1e-13],
            gt_sigma_um: [0.1, 5.0],
            gt_scale_pa: [1e3, 1e12],
            candidates: Extension::ALL.to_vec(),
            full_iterations: 40,
            cv_iterations: 12,
            cv: CvMethod::OneStep,
            grid_points: 6,
        }
    }
}

#[derive(Debug, Error)]
pub enum DiagnoseError {
    #[error("residual table: {0}")]
    Table(#[from] polars::error::PolarsError),
}

/// One row of the `diagnosis` table.
#[derive(Debug, Clone, PartialEq)]
pub struct DiagnosisRow {
    /// `dataset` or a web id.
    pub scope: String,
    /// A catalogue identifier, `none` or `unexplained`.
    pub cause: String,
    pub parameter: Option<String>,
    pub unit: Option<String>,
    pub estimate: Option<f64>,
    pub ci95_low: Option<f64>,
    pub ci95_high: Option<f64>,
    /// Held-out RMSE of μd, baseline and the named cause (the best candidate otherwise).
    pub baseline_cv_rmse: Option<f64>,
    pub extended_cv_rmse: Option<f64>,
    pub gain_pct: Option<f64>,
    pub delta_aicc: Option<f64>,
    pub covariate: Option<String>,
    pub evidence: String,
}

/// Every candidate at every scope.
#[derive(Debug, Clone, PartialEq)]
pub struct CandidateRow {
    pub scope: String,
    pub candidate: &'static str,
    pub points: usize,
    pub baseline_cv_rmse: f64,
    pub cv_rmse: f64,
    pub gain_pct: f64,
    pub p_value: Option<f64>,
    pub p_holm: Option<f64>,
    pub delta_aicc: Option<f64>,
    pub named: bool,
    /// Parameters (physical units) at this scope: (name, unit, value).
    pub parameters: Vec<(String, String, f64)>,
}

/// Everything the diagnosis produced.
#[derive(Debug, Clone)]
pub struct Diagnosis {
    pub rows: Vec<DiagnosisRow>,
    pub candidates: Vec<CandidateRow>,
    pub residuals: Vec<ResidualRow>,
    pub structure: Structure,
    /// (candidate, why the design cannot separate it).
    pub design_notes: Vec<(String, String)>,
    pub webs: usize,
    pub points: usize,
    pub solves: usize,
    pub failed_solves: usize,
    pub evaluations: usize,
    /// Held-out folds by the one-step update and by an LM refit (over every fit).
    pub folds_one_step: usize,
    pub folds_refit: usize,
}

fn make_candidates(
    fit: &FitConfig,
    cfg: &DiagnoseConfig,
) -> Result<Vec<Box<dyn Candidate>>, DiagnoseError> {
    let (a, b) = (fit.alpha_um, fit.beta_pa);
    let switched = |id: Extension| -> Box<dyn Candidate> {
        Box::new(Switched {
            id,
            alpha_um: a,
            beta_pa: b,
        })
    };
    let mut out: Vec<Box<dyn Candidate>> = Vec::new();
    for &e in &cfg.candidates {
        out.push(match e {
            Extension::FrictionLoad => Box::new(FrictionLoad {
                alpha_um: a,
                beta_pa: b,
                exponent: cfg.exponent,
            }),
            Extension::AirTemperature => Box::new(AirTemperature {
                alpha_um: a,
                beta_pa: b,
            }),
            Extension::EntryTension | Extension::SideLeakage | Extension::Inertia => switched(e),
            Extension::Permeability => Box::new(Permeability {
                alpha_um: a,
                beta_pa: b,
                k_m2: cfg.permeability_m2,
                k_start: (cfg.permeability_m2[0] * cfg.permeability_m2[1]).sqrt(),
            }),
            Extension::ContactGt => Box::new(ContactGt {
                sigma_um: cfg.gt_sigma_um,
                scale_pa: cfg.gt_scale_pa,
            }),
        });
    }
    Ok(out)
}

/// Points of a scope where both fits have held-out and in-sample predictions:
/// (held-out error base, held-out error candidate, fitted residual base, candidate, se).
fn paired(
    base: &CandidateFit,
    c: &CandidateFit,
    data: &[WebData],
    webs: &[usize],
) -> Vec<[f64; 5]> {
    let mut out = Vec::new();
    for &w in webs {
        for (i, p) in data[w].points.iter().enumerate() {
            if let (Some(hb), Some(hc), Some(fb), Some(fc)) = (
                base.held_out[w][i],
                c.held_out[w][i],
                base.fitted[w][i],
                c.fitted[w][i],
            ) {
                out.push([p.mu_d - hb, p.mu_d - hc, p.mu_d - fb, p.mu_d - fc, p.se]);
            }
        }
    }
    out
}

fn aicc(sse: f64, n: usize, k: usize) -> Option<f64> {
    let (nf, kf) = (n as f64, k as f64);
    (n > k + 1 && sse > 0.0)
        .then(|| nf * (sse / nf).ln() + 2.0 * kf + 2.0 * kf * (kf + 1.0) / (nf - kf - 1.0))
}

fn rmse(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
    (s / n.max(1) as f64).sqrt()
}

/// Parameters of a fitted candidate at a scope, physical units; with the 95 % interval
/// (covariance scaled by the Birge ratio where the fit misfits).
/// Within 0.1 % of the allowed range from either bound.
fn at_bound(s: &models::ParamSpec, v: f64) -> bool {
    let w = 1e-3 * (s.hi - s.lo);
    (v - s.lo).abs() < w || (s.hi - v).abs() < w
}

type ScopeParameter = (String, String, f64, Option<(f64, f64)>, bool);

/// (name, unit, value, 95 % interval, at a bound of its allowed range).
fn scope_parameters(c: &CandidateFit, data: &[WebData], web: Option<usize>) -> Vec<ScopeParameter> {
    let mut out = Vec::new();
    let chi2: f64 = (0..data.len())
        .flat_map(|w| {
            data[w]
                .points
                .iter()
                .enumerate()
                .filter_map(move |(i, p)| c.fitted[w][i].map(|m| ((p.mu_d - m) / p.se).powi(2)))
        })
        .sum();
    let n: usize = data.iter().map(|w| w.points.len()).sum();
    let k = c.shared_params.len() + data.len() * c.web_params.len();
    let birge = if n > k {
        (chi2 / (n - k) as f64).max(1.0)
    } else {
        1.0
    };
    for (j, s) in c.shared_params.iter().enumerate() {
        let v = c.shared[j];
        let ci = c.shared_cov.as_ref().map(|m| {
            let h = 1.96 * (m[(j, j)] * birge).max(0.0).sqrt();
            ((s.to_physical)(v - h), (s.to_physical)(v + h))
        });
        out.push((
            s.name.to_string(),
            s.unit.to_string(),
            (s.to_physical)(v),
            ci,
            at_bound(s, v),
        ));
    }
    if let Some(w) = web {
        // Per-web parameters beyond the contact law (α, β are reported by `fit`).
        for (j, s) in c.web_params.iter().enumerate().skip(c.reported_from) {
            if let Some(th) = &c.theta[w] {
                let ci = c.web_cov[w].as_ref().map(|m| {
                    let h = 1.96 * (m[(j, j)] * birge).max(0.0).sqrt();
                    ((s.to_physical)(th[j] - h), (s.to_physical)(th[j] + h))
                });
                out.push((
                    s.name.to_string(),
                    s.unit.to_string(),
                    (s.to_physical)(th[j]),
                    ci,
                    at_bound(s, th[j]),
                ));
            }
        }
    }
    out
}

/// A parameter value: 4 significant digits, in e-notation outside [10⁻³, 10⁵).
fn fmt_v(v: f64) -> String {
    if v != 0.0 && !(1e-3..1e5).contains(&v.abs()) {
        format!("{v:.3e}")
    } else {
        format!("{v:.4}")
    }
}

fn fmt_p(p: f64) -> String {
    if p < 1e-3 {
        format!("{p:.1e}")
    } else {
        format!("{p:.3}")
    }
}

/// Run the diagnosis on measured data.
pub fn run(
    m: &Measurements,
    study_cfg: &StudyConfig,
    cfg: &DiagnoseConfig,
) -> Result<Diagnosis, DiagnoseError> {
    let candidates = make_candidates(&study_cfg.fit, cfg)?;
    // Baseline starts: the paper's two grid sweeps (coarser), no Nelder–Mead (LM refines),
    // no sensitivity study, predictions or profiles (the `fit` command reports those).
    let mut scfg = study_cfg.clone();
    scfg.fit.grid_points = cfg.grid_points;
    scfg.fit.refine = false;
    scfg.fit.mu0_sensitivity.clear();
    scfg.fit.mu0_sensitivity_override.clear();
    scfg.fit.profiles = false;
    scfg.predict.points = 0;
    let st = study::run(m, &scfg);
    let mu0s: Vec<(String, f64)> = st
        .fits
        .iter()
        .filter(|f| f.best.is_some())
        .map(|f| (f.web_id.clone(), f.mu0))
        .collect();
    let data = data::web_data(m, &mu0s, &study_cfg.fit);
    let starts: Vec<Vec<f64>> = data
        .iter()
        .map(|w| {
            let b = st
                .fits
                .iter()
                .find(|f| f.web_id == w.web_id)
                .and_then(|f| f.best)
                .expect("web data only for fitted webs");
            vec![b.alpha * 1e6, b.beta.ln()]
        })
        .collect();
    let limits = FitLimits {
        full_iterations: cfg.full_iterations,
        cv_iterations: cfg.cv_iterations,
        cv: cfg.cv,
        ..FitLimits::default()
    };
    let baseline = Baseline {
        alpha_um: study_cfg.fit.alpha_um,
        beta_pa: study_cfg.fit.beta_pa,
    };
    let mut standard: Vec<WebEngine> = data
        .iter()
        .map(|w| WebEngine::new(w, Physics::Standard))
        .collect();
    let base = run_candidate(&baseline, &mut standard, &starts, limits);
    let base_starts: Vec<Vec<f64>> = (0..data.len())
        .map(|w| base.theta[w].clone().unwrap_or_else(|| starts[w].clone()))
        .collect();
    let mut tester: Vec<Vec<WebEngine>> = Vec::new();
    let mut fits: Vec<CandidateFit> = Vec::new();
    for c in &candidates {
        // One simulator per web and candidate: its warm starts stay with its own cases.
        let engines = match c.physics() {
            Physics::Standard => &mut standard,
            Physics::Tester => {
                let k = tester.len();
                tester.push(
                    data.iter()
                        .map(|w| WebEngine::new(w, Physics::Tester))
                        .collect(),
                );
                &mut tester[k]
            }
        };
        let st: Vec<Vec<f64>> = longest_first_mut(engines, select::points, |w, eng| {
            let starts = c.web_starts(eng.web, &base_starts[w]);
            select::best_start(c.as_ref(), eng, &starts)
        });
        fits.push(run_candidate(c.as_ref(), engines, &st, limits));
    }
    let mut solves = 0;
    let mut failed = 0;
    for e in standard.iter().chain(tester.iter().flatten()) {
        solves += e.solves;
        failed += e.failed_solves;
    }
    let evaluations = base.evaluations + fits.iter().map(|f| f.evaluations).sum::<usize>();
    let folds_one_step = base.folds_one_step + fits.iter().map(|f| f.folds_one_step).sum::<usize>();
    let folds_refit = base.folds_refit + fits.iter().map(|f| f.folds_refit).sum::<usize>();
    // What the baseline gets wrong.
    let rows = residuals::rows(&data, &base.fitted, &base.held_out);
    let structure = residuals::structure(&rows, data.len() * 2)?;
    let design_notes: Vec<(String, String)> = candidates
        .iter()
        .filter_map(|c| c.design_note(&data).map(|n| (c.id().to_string(), n)))
        .collect();
    // Scopes: the dataset, then each web.
    let mut scopes: Vec<(String, Vec<usize>)> = vec![("dataset".into(), (0..data.len()).collect())];
    scopes.extend(
        data.iter()
            .enumerate()
            .map(|(w, d)| (d.web_id.clone(), vec![w])),
    );
    let mut cand_rows = Vec::new();
    let mut diag_rows = Vec::new();
    let level = cfg.level;
    for (scope, webs) in &scopes {
        let np = 2;
        let mut per: Vec<CandidateRow> = Vec::new();
        for f in &fits {
            let pts = paired(&base, f, &data, webs);
            if pts.is_empty() {
                continue;
            }
            let base_cv = rmse(pts.iter().map(|p| p[0]));
            let cv = rmse(pts.iter().map(|p| p[1]));
            let d: Vec<f64> = pts
                .iter()
                .map(|p| (p[0] * p[0] - p[1] * p[1]) / (p[4] * p[4]))
                .collect();
            let test = wilcoxon_greater(&d);
            let sse_b: f64 = pts.iter().map(|p| (p[2] / p[4]).powi(2)).sum();
            let sse_c: f64 = pts.iter().map(|p| (p[3] / p[4]).powi(2)).sum();
            let kb = webs.len() * np + 1;
            let kc = webs.len() * f.web_params.len() + f.shared_params.len() + 1;
            let da = match (aicc(sse_c, pts.len(), kc), aicc(sse_b, pts.len(), kb)) {
                (Some(a), Some(b)) => Some(a - b),
                _ => None,
            };
            let params = scope_parameters(f, &data, (webs.len() == 1).then(|| webs[0]));
            per.push(CandidateRow {
                scope: scope.clone(),
                candidate: f.id,
                points: pts.len(),
                baseline_cv_rmse: base_cv,
                cv_rmse: cv,
                gain_pct: 100.0 * (1.0 - cv / base_cv),
                p_value: test.map(|t| t.p_value),
                p_holm: None,
                delta_aicc: da,
                named: false,
                parameters: params
                    .iter()
                    .map(|p| (p.0.clone(), p.1.clone(), p.2))
                    .collect(),
            });
        }
        let adj = holm(&per.iter().map(|r| r.p_value).collect::<Vec<_>>());
        for (r, a) in per.iter_mut().zip(&adj) {
            r.p_holm = *a;
            r.named = a.is_some_and(|p| p < level)
                && r.delta_aicc.is_some_and(|d| d < cfg.delta_aicc)
                && r.gain_pct > 0.0;
        }
        let winner = per
            .iter()
            .filter(|r| r.named)
            .max_by(|a, b| a.gain_pct.total_cmp(&b.gain_pct))
            .cloned();
        let best = per
            .iter()
            .max_by(|a, b| a.gain_pct.total_cmp(&b.gain_pct))
            .cloned();
        let base_cv_scope = {
            let held = &base.held_out;
            let e: Vec<f64> = webs
                .iter()
                .flat_map(|&w| {
                    data[w]
                        .points
                        .iter()
                        .enumerate()
                        .filter_map(move |(i, p)| held[w][i].map(|h| p.mu_d - h))
                })
                .collect();
            (!e.is_empty()).then(|| rmse(e.into_iter()))
        };
        let notes: Vec<String> = design_notes
            .iter()
            .map(|(c, n)| format!("{c}: {n}"))
            .collect();
        let tail = if scope != "dataset" {
            String::new()
        } else {
            let mut t = String::new();
            if !notes.is_empty() {
                t.push_str(&format!("; design: {}", notes.join("; ")));
            }
            t
        };
        // A web inherits the dataset's named cause where that cause gains there too.
        let inherited = (winner.is_none() && scope != "dataset")
            .then(|| {
                let dataset_cause = diag_rows.first().map(|r: &DiagnosisRow| r.cause.clone())?;
                per.iter()
                    .find(|r| r.candidate == dataset_cause && r.gain_pct > 0.0)
                    .cloned()
            })
            .flatten();
        let alone = inherited.is_some();
        let row = if let Some(wr) = winner.or(inherited) {
            let f = fits
                .iter()
                .find(|f| f.id == wr.candidate)
                .expect("winner is a fit");
            let params = scope_parameters(f, &data, (webs.len() == 1).then(|| webs[0]));
            let p0 = params.first();
            // Other named causes the design cannot tell from the winner: the winner's
            // held-out squared errors are not significantly below theirs (the same
            // one-sided Wilcoxon signed-rank test at `level`).
            let rivals: Vec<String> = per
                .iter()
                .filter(|r| r.named && r.candidate != wr.candidate)
                .filter_map(|r| {
                    let other = fits.iter().find(|g| g.id == r.candidate)?;
                    let pts = paired(other, f, &data, webs);
                    let d: Vec<f64> = pts
                        .iter()
                        .map(|p| (p[0] * p[0] - p[1] * p[1]) / (p[4] * p[4]))
                        .collect();
                    let p = wilcoxon_greater(&d).map_or(1.0, |t| t.p_value);
                    (p >= level).then(|| format!("{} (p = {})", r.candidate, fmt_p(p)))
                })
                .collect();
            let rivals_txt = if rivals.is_empty() {
                String::new()
            } else {
                format!(
                    "; this design cannot tell it apart from {} (held-out errors not significantly larger)",
                    rivals.join(", ")
                )
            };
            DiagnosisRow {
                scope: scope.clone(),
                cause: wr.candidate.to_string(),
                parameter: p0.map(|p| p.0.clone()),
                unit: p0.map(|p| p.1.clone()),
                estimate: p0.map(|p| p.2),
                ci95_low: p0.and_then(|p| p.3.map(|c| c.0)),
                ci95_high: p0.and_then(|p| p.3.map(|c| c.1)),
                baseline_cv_rmse: Some(wr.baseline_cv_rmse),
                extended_cv_rmse: Some(wr.cv_rmse),
                gain_pct: Some(wr.gain_pct),
                delta_aicc: wr.delta_aicc,
                covariate: None,
                evidence: format!(
                    "{}{}: held-out RMSE {:.4} -> {:.4} ({:+.0} %) over {} points, Wilcoxon signed-rank p = {} (Holm over {} candidates), dAICc = {}{}{}{}",
                    if alone { "named at dataset scope, not significant at this web alone; " } else { "" },
                    wr.candidate,
                    wr.baseline_cv_rmse,
                    wr.cv_rmse,
                    -wr.gain_pct,
                    wr.points,
                    fmt_p(wr.p_holm.unwrap_or(1.0)),
                    per.len(),
                    wr.delta_aicc.map_or("n/a".into(), |d| format!("{d:.1}")),
                    p0.map(|p| format!("; {} = {}{}{}", p.0, fmt_v(p.2), p.3.map(|c| format!(" [{}, {}]", fmt_v(c.0), fmt_v(c.1))).unwrap_or_default(), if p.4 { " (at the bound of its allowed range: not determined)" } else { "" })).unwrap_or_default(),
                    rivals_txt,
                    tail
                ),
            }
        } else {
            let web_struct = (webs.len() == 1)
                .then(|| structure.per_web.iter().find(|w| &w.web_id == scope))
                .flatten();
            let (real, covariate) = match web_struct {
                None => (structure.real, structure.covariate.map(str::to_string)),
                Some(w) => {
                    // A web's own structure: χ² and runs of its residuals (Holm over two).
                    let dof = w.points as f64 - np as f64;
                    let chi = crate::stats::hypothesis::chi_square_test(&[w.chi2.sqrt()], dof);
                    let fam = holm(&[chi.map(|c| c.p_value), w.runs.map(|r| r.p_value)]);
                    let real = fam.iter().flatten().any(|p| *p < level);
                    let cov = if real {
                        structure
                            .covariate
                            .map(str::to_string)
                            .or_else(|| fam[1].filter(|p| *p < level).map(|_| "speed".to_string()))
                    } else {
                        None
                    };
                    (real, cov)
                }
            };
            let best_txt = best
                .as_ref()
                .map(|b| {
                    format!(
                        "best candidate {}: held-out RMSE {:.4} -> {:.4} ({:+.0} %), p_holm = {}, dAICc = {}",
                        b.candidate,
                        b.baseline_cv_rmse,
                        b.cv_rmse,
                        -b.gain_pct,
                        b.p_holm.map_or("n/a".into(), fmt_p),
                        b.delta_aicc.map_or("n/a".into(), |d| format!("{d:.1}"))
                    )
                })
                .unwrap_or_else(|| "no candidate fitted".into());
            let chi_txt = match web_struct {
                None => structure
                    .chi2
                    .map(|c| {
                        format!(
                            "chi2 = {:.1} on {:.0} dof (p_holm = {})",
                            c.statistic,
                            structure.chi2_dof,
                            fmt_p(structure.chi2_p_holm.unwrap_or(1.0))
                        )
                    })
                    .unwrap_or_default(),
                Some(w) => format!("chi2 = {:.1} over {} points", w.chi2, w.points),
            };
            let cause = if real { "unexplained" } else { "none" };
            let evidence = if real {
                let cov_txt = match (&covariate, web_struct) {
                    (Some(c), None) => structure
                        .covariates
                        .iter()
                        .find(|t| t.covariate == c)
                        .map(|t| {
                            format!(
                                "residuals follow {c} (r = {:+.2}, p_holm = {})",
                                t.r,
                                fmt_p(t.p_holm)
                            )
                        })
                        .unwrap_or_else(|| {
                            format!(
                                "residual signs cluster along {c} (runs p_holm = {})",
                                fmt_p(structure.runs_p_holm.unwrap_or(1.0))
                            )
                        }),
                    (Some(c), Some(_)) => format!("residuals follow {c}"),
                    (None, _) => "scatter beyond the tester's noise along no covariate".into(),
                };
                format!("{cov_txt}; {chi_txt}; no catalogue entry explains it ({best_txt}){tail}")
            } else {
                format!("residuals consistent with the tester's noise ({chi_txt}); no candidate beats the baseline out of sample ({best_txt}){tail}")
            };
            DiagnosisRow {
                scope: scope.clone(),
                cause: cause.into(),
                parameter: None,
                unit: None,
                estimate: None,
                ci95_low: None,
                ci95_high: None,
                baseline_cv_rmse: base_cv_scope,
                extended_cv_rmse: best.as_ref().map(|b| b.cv_rmse),
                gain_pct: best.as_ref().map(|b| b.gain_pct),
                delta_aicc: best.as_ref().and_then(|b| b.delta_aicc),
                covariate: if real { covariate } else { None },
                evidence,
            }
        };
        diag_rows.push(row);
        cand_rows.extend(per);
    }
    Ok(Diagnosis {
        rows: diag_rows,
        candidates: cand_rows,
        residuals: rows,
        structure,
        design_notes,
        webs: data.len(),
        points: data.iter().map(|w| w.points.len()).sum(),
        solves,
        failed_solves: failed,
        evaluations,
        folds_one_step,
        folds_refit,
    })
}
