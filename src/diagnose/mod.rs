//! The diagnosis: where the 1999 model misfits measured traction data, which catalogued
//! physical cause explains it, what the extended model gains out of sample, what this
//! design could not have seen and what it cannot tell apart.
//!
//! Flow ([`run`]): the contact-parameter study's two grid sweeps (`fit::study`) give each
//! web's starting (α, β) → [`data`] gathers the points, their standard errors and their
//! logged covariates → the baseline is fitted per web by Levenberg–Marquardt, every
//! prediction the model's own with the exit tension held ([`models`], [`select`]) → each
//! candidate is *probed* at the baseline's fit along a ladder of its own parameter and
//! fitted in full with its held-out predictions → [`evidence`] weighs the probes against
//! the residuals per scope (the dataset, then each web) → the decision rule below names
//! a cause → [`profile`] gives the parameters of the causes each scope names or cannot
//! tell apart their profile-likelihood intervals → [`rows`] writes the tables' rows and
//! the evidence in words.
//!
//! **Decision rule** (also in the `diagnosis` table's metadata), at a scope:
//! 1. A candidate is *testable* when the design could detect it at the strongest value of
//!    its allowed range with power ≥ ½ at the first step of the family-wise test
//!    (λ_max ≥ z²₁₋ₐ/ₘ, m the candidates tried); the others are reported with their λ and
//!    not tested.
//! 2. Each testable candidate's statistic is its likelihood-ratio Δχ² against the
//!    baseline with α, β refitted to first order (a switch: the standardised projection of
//!    the residuals on (I − P_J)δ, the Neyman–Pearson test; a parameter: the best value of
//!    its ladder; a per-web parameter: the sum and the maximum over webs), over the noise
//!    scale s² ([`evidence`]). The candidate's own full fit enters as one more member of
//!    its family (δ = its fitted μd − the baseline's), so a large effect is weighed where
//!    the linearisation holds. Its null distribution is simulated jointly for all
//!    candidates, and Westfall & Young's min-P step-down gives family-wise adjusted
//!    p-values.
//! 3. A candidate is *named* when its adjusted p < `level`, its held-out RMSE at the
//!    scope is below the baseline's (the held-out gain is the reported effect size and a
//!    guard) and the extended model fits the scope within the stated noise (χ² on its
//!    residual degrees of freedom, p ≥ `level`/m, m as in rule 1): a candidate that
//!    removes part of a misfit and leaves the rest is not its cause. The goodness-of-fit
//!    test is Bonferroni over the candidates because its rejection is a claim too (that
//!    something outside the catalogue is there, `unexplained`): at `level` itself it
//!    refused the true cause in a fraction `level` of datasets however strong the effect
//!    (the power study's side-leakage 4 × 12, λ ≈ 560, seed 7002: fit p = 0.011; its
//!    air-temperature 4 × 12, seeds 7001 and 7002: p = 0.022 and 0.046, where the noise-free
//!    truth is fitted to χ² ≈ 0.03), so no rate could exceed 1 − `level`.
//! 4. Of the named candidates, the one with the best penalised fit (Δχ²/s² − 2 × its extra
//!    parameters) is the cause, unless a rival — any other testable candidate, or
//!    `free-mu0` (μ0 free per web: the low-speed test does not carry over) — explains the
//!    data as well: when the observed advantage over the rival is not beyond what the rival
//!    itself would produce by chance (separation p ≥ `level`), or a testable catalogue
//!    candidate predicts the held-out points better than it (the held-out errors, the
//!    rule's guard and effect size, do not favour it), the cause is `ambiguous` and both
//!    are listed in `confounded_with`.
//! 5. With none named, the cause is `unexplained` when the baseline's residual structure
//!    is real (the Holm family of [`residuals`]), with the logged covariate the residuals
//!    follow, and `none` otherwise; every candidate then reports the strengths the design
//!    would have detected with 90 % power: every strength beyond a bound, and for a
//!    family that is or mimics the baseline inside its range (friction-load's n = 1,
//!    contact-gt's σ) every one on both sides of that band ([`rows::Detectable`]).
//!
//! A web's own scope inherits the dataset's cause where the cause gains there too.

pub mod data;
pub mod design;
pub mod evidence;
pub mod memo;
pub mod models;
pub mod profile;
pub mod residuals;
pub mod rows;
pub mod select;

use nalgebra::DMatrix;
use serde::Deserialize;
use thiserror::Error;

use crate::fit::study::{self, FitConfig, StudyConfig};
use crate::fit::WebProblem;
use crate::measure::Measurements;
use crate::physics::Extension;
use crate::units::longest_first_mut;
use data::WebData;
use evidence::{Family, FirstStep, Frame, NamingStep, ScopeEvidence};
use memo::Memo;
use models::{
    AirTemperature, Baseline, Candidate, ContactGt, FreeMu0, FrictionLoad, Hypothesis,
    Permeability, Probe, Switched, WebEngine,
};
use residuals::{ResidualRow, Structure};
pub use rows::{CandidateRow, DiagnosisRow, Interval, ParamValue};
pub use select::CvMethod;
use select::{run_candidate, CandidateFit, FitLimits};

/// `[diagnose]` of a pipeline file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DiagnoseConfig {
    /// Family-wise significance level of the candidate tests, of the separation from a
    /// rival and of the structure tests.
    pub level: f64,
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
    /// Test points the diagnosis proposes to run next ([`design`]; 0: none).
    pub next_tests: usize,
    /// The tester's exit-tension range [low, high] (N/m) the next tests are chosen from
    /// (empty: from the dataset, see [`design`]).
    pub tester_exit_tension_n_per_m: Vec<f64>,
    /// The tester's speed range [low, high] (m/s) (empty: the speeds the dataset ran).
    pub tester_speed_m_per_s: Vec<f64>,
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
            exponent: [0.2, 2.0],
            permeability_m2: [1e-22, 1e-13],
            gt_sigma_um: [0.1, 5.0],
            gt_scale_pa: [1e3, 1e12],
            candidates: Extension::ALL.to_vec(),
            full_iterations: 40,
            cv_iterations: 12,
            cv: CvMethod::Refit,
            grid_points: 6,
            next_tests: 6,
            tester_exit_tension_n_per_m: Vec::new(),
            tester_speed_m_per_s: Vec::new(),
        }
    }
}

#[derive(Debug, Error)]
pub enum DiagnoseError {
    #[error("residual table: {0}")]
    Table(#[from] polars::error::PolarsError),
}

/// Everything the diagnosis produced.
#[derive(Debug, Clone)]
pub struct Diagnosis {
    pub rows: Vec<DiagnosisRow>,
    pub candidates: Vec<CandidateRow>,
    pub residuals: Vec<ResidualRow>,
    pub structure: Structure,
    /// The baseline's χ² of each web (residuals in units of each point's standard error),
    /// with its web id, in the diagnosis's web order (0 for a web whose fit has no
    /// Jacobian). On noise-free data, web w's share λ_w of the noncentrality.
    pub baseline_chi2_by_web: Vec<(String, f64)>,
    pub webs: usize,
    pub points: usize,
    pub solves: usize,
    pub failed_solves: usize,
    pub evaluations: usize,
    /// Held-out folds by the one-step update and by an LM refit (over every fit).
    pub folds_one_step: usize,
    pub folds_refit: usize,
    /// The test points proposed to run next (None: `next_tests` = 0).
    pub design: Option<design::Proposal>,
    /// Webs with traction points that the diagnosis left out because its baseline sweep
    /// found no fit (no grid point of α, β solved every point), in natural order.
    pub skipped_webs: Vec<String>,
}

impl Diagnosis {
    /// The baseline's χ² over every web: on noise-free data, the noncentrality λ of the
    /// most powerful test of the truth against the baseline.
    pub fn baseline_chi2(&self) -> f64 {
        self.baseline_chi2_by_web.iter().map(|(_, c)| c).sum()
    }
}

/// The catalogue's candidates named in `cfg`, in catalogue order.
fn make_candidates(fit: &FitConfig, cfg: &DiagnoseConfig) -> Vec<Box<dyn Candidate>> {
    let (a, b) = (fit.alpha_um, fit.beta_pa);
    let mut ids = cfg.candidates.clone();
    ids.sort();
    ids.dedup();
    ids.into_iter()
        .map(|e| -> Box<dyn Candidate> {
            match e {
                Extension::FrictionLoad => Box::new(FrictionLoad {
                    alpha_um: a,
                    beta_pa: b,
                    exponent: cfg.exponent,
                }),
                Extension::AirTemperature => Box::new(AirTemperature {
                    alpha_um: a,
                    beta_pa: b,
                }),
                Extension::EntryTension | Extension::SideLeakage | Extension::Inertia => {
                    Box::new(Switched {
                        extension: e,
                        alpha_um: a,
                        beta_pa: b,
                    })
                }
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
            }
        })
        .collect()
}

/// One candidate (or the rival) after the fitting phase.
pub struct Fitted {
    pub hypothesis: Hypothesis,
    pub probe: Probe,
    /// The full fit and held-out predictions (None for the rival, which is only probed).
    pub fit: Option<CandidateFit>,
    /// Per web: standardised effect at the baseline's fit per ladder value.
    pub effects: Vec<Option<Vec<Vec<f64>>>>,
    /// The family in the baseline's frames.
    pub family: Family,
}

/// What the fitting phase produced.
pub struct Fits {
    pub data: Vec<WebData>,
    pub base: CandidateFit,
    pub frames: Vec<Frame>,
    /// The catalogue's candidates, then the rival `free-mu0` last.
    pub candidates: Vec<Fitted>,
    pub solves: usize,
    pub failed_solves: usize,
}

/// Each web's data and its baseline start (α µm, ln β) from the study's grid sweeps.
fn prepare(
    m: &Measurements,
    study_cfg: &StudyConfig,
    cfg: &DiagnoseConfig,
    memo: &Memo,
) -> Prepared {
    // Baseline starts: the paper's two grid sweeps (coarser), no Nelder–Mead (LM refines).
    // Each web's depends on its own problem and μ0 alone, so the memo keeps it: a web
    // whose data did not change costs no sweep.
    let mut fc = study_cfg.fit.clone();
    fc.grid_points = cfg.grid_points;
    let targets = study::web_targets(m, &fc);
    let keys: Vec<memo::Key> = targets
        .iter()
        .map(|(p, mu0)| {
            let grid = (fc.alpha_um, fc.beta_pa, fc.grid_points);
            memo::key_of("baseline-start", &format!("{p:?} {mu0:?} {grid:?}"))
        })
        .collect();
    let known: Vec<Option<Option<Vec<f64>>>> = keys.iter().map(|k| memo.get(k)).collect();
    let unknown: Vec<(WebProblem, f64)> = targets
        .iter()
        .zip(&known)
        .filter(|(_, k)| k.is_none())
        .map(|(t, _)| t.clone())
        .collect();
    let swept = study::grid_optima(&unknown, &fc);
    let cost = (swept.solves, swept.failed_solves);
    let mut swept = swept.optima.into_iter();
    let optima: Vec<Option<(f64, f64)>> = known
        .into_iter()
        .zip(&keys)
        .map(|(k, key)| match k {
            Some(v) => v.map(|v| (v[0], v[1])),
            None => {
                let o = swept.next().flatten().map(|o| (o.alpha, o.beta));
                memo.put(*key, o.map(|(a, b)| vec![a, b]));
                o
            }
        })
        .collect();
    let mu0s: Vec<(String, f64)> = targets
        .iter()
        .zip(&optima)
        .filter(|(_, o)| o.is_some())
        .map(|((p, mu0), _)| (p.web_id.clone(), *mu0))
        .collect();
    let data = data::web_data(m, &mu0s, &study_cfg.fit);
    let starts = data
        .iter()
        .map(|w| {
            let (alpha, beta) = targets
                .iter()
                .zip(&optima)
                .find(|((p, _), _)| p.web_id == w.web_id)
                .and_then(|(_, o)| *o)
                .expect("web data only for fitted webs");
            vec![alpha * 1e6, beta.ln()]
        })
        .collect();
    Prepared {
        data,
        starts,
        solves: cost.0,
        failed_solves: cost.1,
    }
}

/// The webs the diagnosis fits and the baseline's starts, with the solves the starts'
/// sweeps took.
struct Prepared {
    data: Vec<WebData>,
    starts: Vec<Vec<f64>>,
    solves: usize,
    failed_solves: usize,
}

/// Webs with traction points and a catalog entry that are missing from `data`: those the
/// baseline sweep gave no start.
fn prepare_unstarted(m: &Measurements, data: &[WebData]) -> Vec<String> {
    m.traction
        .iter()
        .map(|t| t.web_id.clone())
        .filter(|w| !data.iter().any(|d| &d.web_id == w))
        .filter(|w| m.webs.iter().any(|e| &e.web_id == w))
        .collect()
}

/// The baseline linearised at each web's fit (parameters on a bound held there).
fn frames(base: &CandidateFit, data: &[WebData]) -> Vec<Frame> {
    (0..data.len())
        .map(|w| {
            let specs = &base.web_params;
            match (&base.theta[w], &base.residuals[w], &base.jacobians[w]) {
                (Some(th), Some(r), Some(j)) => {
                    let free: Vec<bool> = th
                        .iter()
                        .zip(specs)
                        .map(|(v, s)| v - s.lo > s.x_tol && s.hi - v > s.x_tol)
                        .collect();
                    Frame::new(r, j, &free)
                }
                _ => Frame::new(&[], &DMatrix::zeros(0, 0), &[]),
            }
        })
        .collect()
}

/// A candidate's standardised effect at each web's baseline fit, per ladder value (a
/// failed probe repeats its nearest successful neighbour; a web with none is left out).
fn probe_effects(
    c: &dyn Candidate,
    engines: &mut [WebEngine],
    base: &CandidateFit,
) -> Vec<Option<Vec<Vec<f64>>>> {
    let probe = c.probe();
    let values: Vec<Option<f64>> = if probe.values.is_empty() {
        vec![None]
    } else {
        probe.values.iter().map(|v| Some(*v)).collect()
    };
    let step = models::linear_step(c.hypothesis());
    longest_first_mut(engines, select::points, |w, eng| {
        let th = base.theta[w].as_ref()?;
        let mu_b: Vec<f64> = base.fitted[w].iter().copied().collect::<Option<_>>()?;
        let web = eng.web;
        let mut out: Vec<Option<Vec<f64>>> = values
            .iter()
            .map(|v| {
                let (own, shared) = c.at_baseline(web, th, *v);
                let mu = c.predict(eng, &own, &shared)?;
                Some(
                    mu.iter()
                        .zip(&mu_b)
                        .zip(&web.points)
                        .map(|((m, b), p)| (m - b) / (p.se * step))
                        .collect(),
                )
            })
            .collect();
        let ok: Vec<usize> = (0..out.len()).filter(|&j| out[j].is_some()).collect();
        if ok.is_empty() {
            return None;
        }
        for j in 0..out.len() {
            if out[j].is_none() {
                let near = *ok
                    .iter()
                    .min_by_key(|&&k| k.abs_diff(j))
                    .expect("non-empty");
                out[j] = out[near].clone();
            }
        }
        out.into_iter().collect()
    })
}

/// Phase 1: the baseline's fit, then every candidate probed at it, and those the design
/// could detect somewhere ([`testable_somewhere`]) fitted in full with their held-out
/// predictions (a fit of a candidate the design cannot see would only cost time: it is
/// never tested).
///
/// `all` is the catalogue's candidates, then the rival `free-mu0` last.
fn fit_all(
    data: Vec<WebData>,
    starts: &[Vec<f64>],
    all: &[&dyn Candidate],
    limits: FitLimits,
    alpha_beta: ([f64; 2], [f64; 2]),
    level: f64,
    memo: &Memo,
) -> Fits {
    let baseline = Baseline {
        alpha_um: alpha_beta.0,
        beta_pa: alpha_beta.1,
    };
    let engines_of = |c: &dyn Candidate| -> Vec<WebEngine> {
        data.iter()
            .map(|d| WebEngine::memoised(d, memo, c.id()))
            .collect()
    };
    let mut base_engines = engines_of(&baseline);
    let base = run_candidate(&baseline, &mut base_engines, starts, limits);
    let frames = frames(&base, &data);
    let base_starts: Vec<Vec<f64>> = (0..data.len())
        .map(|w| base.theta[w].clone().unwrap_or_else(|| starts[w].clone()))
        .collect();
    let (mut solves, mut failed) = count(&base_engines);
    // One simulator per web and candidate: its warm starts stay with its own cases.
    let mut engines: Vec<Vec<WebEngine>> = all.iter().map(|c| engines_of(*c)).collect();
    // Candidates side by side (each its own engines, so the results do not depend on the
    // threads); within one, webs side by side.
    let mut fitted: Vec<Fitted> = longest_first_mut(
        &mut engines,
        |_| 1.0,
        |k, engines| {
            let c = all[k];
            let effects = probe_effects(c, engines, &base);
            let probe = c.probe();
            let family = Family::new(probe.shape, &frames, effects.clone());
            Fitted {
                hypothesis: c.hypothesis(),
                probe,
                fit: None,
                effects,
                family,
            }
        },
    );
    let tested: Vec<bool> = fitted.iter().map(|f| f.hypothesis.is_cause()).collect();
    let families: Vec<&Family> = fitted.iter().map(|f| &f.family).collect();
    let detectable = testable_somewhere(&families, &tested, &scopes(&data), level);
    // A candidate's cost, for the order of the work: its parameters (per web and shared).
    let cost = |k: usize| (all[k].web_params().len() + all[k].shared_params().len()) as f64;
    let mut jobs: Vec<(usize, &mut Vec<WebEngine>)> = engines
        .iter_mut()
        .enumerate()
        .filter(|(k, _)| detectable[*k])
        .collect();
    let fits: Vec<(usize, CandidateFit)> = longest_first_mut(
        &mut jobs,
        |(k, _)| cost(*k),
        |_, (k, engines)| {
            let c = all[*k];
            let st: Vec<Vec<f64>> = longest_first_mut(engines, select::points, |w, eng| {
                let starts = c.web_starts(eng.web, &base_starts[w]);
                select::best_start(c, eng, &starts)
            });
            (*k, run_candidate(c, engines, &st, limits))
        },
    );
    for (k, fit) in fits {
        let delta: Vec<Option<Vec<f64>>> = (0..data.len())
            .map(|w| fitted_shift(&base, &fit, &data[w], w))
            .collect();
        let family = std::mem::replace(&mut fitted[k].family, Family::empty());
        fitted[k].family = family.with_fitted(&frames, &delta);
        fitted[k].fit = Some(fit);
    }
    for engines in &engines {
        let (s, f) = count(engines);
        solves += s;
        failed += f;
    }
    Fits {
        data,
        base,
        frames,
        candidates: fitted,
        solves,
        failed_solves: failed,
    }
}

/// (μ_candidate − μ_baseline)/se at one web's two full fits (None where either failed).
fn fitted_shift(
    base: &CandidateFit,
    c: &CandidateFit,
    web: &WebData,
    w: usize,
) -> Option<Vec<f64>> {
    web.points
        .iter()
        .enumerate()
        .map(|(i, p)| Some((c.fitted[w][i]? - base.fitted[w][i]?) / p.se))
        .collect()
}

/// Which families are testable at some scope (the dataset or a web): rule 1 depends on the
/// design only, so it is known before any candidate is fitted.
fn testable_somewhere(
    families: &[&Family],
    tested: &[bool],
    scopes: &[(String, Vec<usize>)],
    level: f64,
) -> Vec<bool> {
    let z = evidence::first_step_z(tested, level);
    families
        .iter()
        .zip(tested)
        .map(|(f, t)| *t && scopes.iter().any(|(_, webs)| f.testable(webs, z)))
        .collect()
}

fn count(engines: &[WebEngine]) -> (usize, usize) {
    engines
        .iter()
        .fold((0, 0), |(s, f), e| (s + e.solves, f + e.failed_solves))
}

/// The scopes: the dataset (every web), then each web.
fn scopes(data: &[WebData]) -> Vec<(String, Vec<usize>)> {
    let mut s: Vec<(String, Vec<usize>)> = vec![("dataset".into(), (0..data.len()).collect())];
    s.extend(
        data.iter()
            .enumerate()
            .map(|(w, d)| (d.web_id.clone(), vec![w])),
    );
    s
}

/// A full fit's χ² at a scope and the parameters it adds over the baseline there (None
/// where a web of the scope failed).
pub(crate) fn fit_chi2(f: &CandidateFit, family: &Family, webs: &[usize]) -> Option<(f64, usize)> {
    let mut chi2 = 0.0;
    for &w in webs {
        chi2 += f.residuals[w].as_ref()?.iter().map(|r| r * r).sum::<f64>();
    }
    Some((chi2, family.extra_parameters(webs)))
}

/// Phase 2: the evidence of every candidate at every scope (scopes in parallel, each with
/// its own seed, so the result does not depend on the threads).
fn test_scopes(fits: &Fits, level: f64) -> Vec<ScopeEvidence> {
    let families: Vec<Family> = fits.candidates.iter().map(|c| c.family.clone()).collect();
    let tested: Vec<bool> = fits
        .candidates
        .iter()
        .map(|c| c.hypothesis.is_cause())
        .collect();
    let mut units: Vec<(usize, Vec<usize>)> = scopes(&fits.data)
        .into_iter()
        .enumerate()
        .map(|(k, (_, webs))| (k, webs))
        .collect();
    longest_first_mut(
        &mut units,
        |u| {
            u.1.iter()
                .map(|&w| fits.data[w].points.len())
                .sum::<usize>() as f64
        },
        |_, (k, webs)| {
            let nonlinear: Vec<Option<(f64, usize)>> = fits
                .candidates
                .iter()
                .map(|c| c.fit.as_ref().and_then(|f| fit_chi2(f, &c.family, webs)))
                .collect();
            evidence::analyse(
                &fits.frames,
                &families,
                &tested,
                &nonlinear,
                webs,
                level,
                0x5eed_0000 + *k as u64,
            )
        },
    )
}

/// The extension a diagnosis row shows beside the baseline: its cause, or when it is
/// ambiguous the best of the explanations it cannot tell apart (the first of
/// `confounded_with`, always a fitted cause); None when the row names nothing. A web's
/// residual rows carry its own row's, else the dataset row's.
fn shown_extension<'a>(
    fits: &'a Fits,
    dataset: &DiagnosisRow,
) -> Option<(&'static str, &'a CandidateFit)> {
    let id = match dataset.cause.as_str() {
        "ambiguous" => dataset.confounded_with.first()?.as_str(),
        c => c,
    };
    fits.candidates
        .iter()
        .find(|c| c.hypothesis.is_cause() && c.hypothesis.id() == id)
        .and_then(|c| Some((c.hypothesis.id(), c.fit.as_ref()?)))
}

/// Run the diagnosis on measured data.
pub fn run(
    m: &Measurements,
    study_cfg: &StudyConfig,
    cfg: &DiagnoseConfig,
) -> Result<Diagnosis, DiagnoseError> {
    run_memoised(m, study_cfg, cfg, &Memo::new())
}

/// [`run`], reading the predictions `memo` already holds and adding those it solves
/// ([`memo`]: a memo filled by an earlier run of the same program and settings makes
/// the webs whose data did not change cost no solves).
pub fn run_memoised(
    m: &Measurements,
    study_cfg: &StudyConfig,
    cfg: &DiagnoseConfig,
    memo: &Memo,
) -> Result<Diagnosis, DiagnoseError> {
    let (fits, mut d) = analyse(m, study_cfg, cfg, memo)?;
    if cfg.next_tests > 0 {
        let req = design::DesignRequest {
            points: cfg.next_tests,
            exit_tension_n_per_m: range(&cfg.tester_exit_tension_n_per_m),
            speed_m_per_s: range(&cfg.tester_speed_m_per_s),
            ..design::DesignRequest::default()
        };
        let p = design::propose(&fits, &d, study_cfg, cfg, &req, memo);
        d.solves += p.solves;
        d.failed_solves += p.failed_solves;
        d.design = Some(p);
    }
    Ok(d)
}

/// The power of the decision's first step to detect `cause` at the dataset scope, on
/// data whose noise-free truth is `m` ([`evidence::detection_power`]: the truth's
/// baseline residuals plus noise, in the linear model the statistics are built on), per
/// sum weight of the per-web families' combination (no weights: no first step); with
/// the diagnosis of `m` itself.
/// Two powers per weight: the families as the rule builds them (the candidate's own fit
/// to the truth among their members, which knows the truth's direction) and their probe
/// ladders alone (which do not). With `noisy` (a noisy dataset of the same design and
/// seed; a point it lacks counts as noise 0), each also carries the target's p for that
/// dataset's own noise in the truth's frames. With `naming_draws` > 0, the naming stage
/// too ([`evidence::naming_power`], the families as built, the rivals the rule separates
/// the cause from: every other testable candidate and `free-mu0`). None: `cause` is not a
/// candidate.
#[allow(clippy::too_many_arguments)]
pub fn detection_power(
    m: &Measurements,
    study_cfg: &StudyConfig,
    cfg: &DiagnoseConfig,
    cause: &str,
    weights: &[f64],
    draws: usize,
    naming_draws: usize,
    seed: u64,
    noisy: Option<&Measurements>,
) -> Result<(Diagnosis, Option<PowerOfTruth>), DiagnoseError> {
    let (fits, d) = analyse(m, study_cfg, cfg, &Memo::new())?;
    let Some(target) = fits
        .candidates
        .iter()
        .position(|c| c.hypothesis.is_cause() && c.hypothesis.id() == cause)
    else {
        return Ok((d, None));
    };
    // A noisy dataset of the same design: its standardised noise per point of the truth.
    let noise: Option<Vec<Vec<f64>>> = noisy.map(|n| {
        let mu: std::collections::HashMap<(&str, &str), f64> = n
            .traction
            .iter()
            .filter_map(|t| Some(((t.web_id.as_str(), t.test_id.as_str()), t.point.mu_d?.mean)))
            .collect();
        fits.data
            .iter()
            .map(|w| {
                w.points
                    .iter()
                    .map(|p| {
                        mu.get(&(p.web_id.as_str(), p.test_id.as_str()))
                            .map_or(0.0, |m| (m - p.mu_d) / p.se)
                    })
                    .collect()
            })
            .collect()
    });
    let tested: Vec<bool> = fits
        .candidates
        .iter()
        .map(|c| c.hypothesis.is_cause())
        .collect();
    let scope: Vec<usize> = (0..fits.data.len()).collect();
    let power = |families: &[Family]| {
        evidence::detection_power(
            &fits.frames,
            families,
            &tested,
            &scope,
            cfg.level,
            target,
            weights,
            draws,
            seed,
            noise.as_deref(),
        )
    };
    let with_fit: Vec<Family> = fits.candidates.iter().map(|c| c.family.clone()).collect();
    let ladders = || -> Vec<Family> {
        fits.candidates
            .iter()
            .map(|c| Family::new(c.probe.shape, &fits.frames, c.effects.clone()))
            .collect()
    };
    let rival: Vec<bool> = fits
        .candidates
        .iter()
        .map(|c| c.hypothesis.always_rival())
        .collect();
    let naming = (naming_draws > 0).then(|| {
        evidence::naming_power(
            &fits.frames,
            &with_fit,
            &tested,
            &rival,
            &scope,
            cfg.level,
            rows::fit_level(&fits, cfg.level),
            target,
            naming_draws,
            seed,
        )
    });
    let first_step = !weights.is_empty();
    let out = PowerOfTruth {
        built: first_step.then(|| power(&with_fit)),
        ladders: first_step.then(|| power(&ladders())),
        naming,
        ids: fits
            .candidates
            .iter()
            .map(|c| c.hypothesis.id().to_string())
            .collect(),
    };
    Ok((d, Some(out)))
}

/// What [`detection_power`] simulates on a truth.
#[derive(Debug, Clone)]
pub struct PowerOfTruth {
    /// The first step, the families as the rule builds them (None: no sum weight asked).
    pub built: Option<FirstStep>,
    /// The first step, the families' probe ladders alone (None: no sum weight asked).
    pub ladders: Option<FirstStep>,
    /// The naming stage (the families as built), when asked for.
    pub naming: Option<NamingStep>,
    /// Each family's id, in the order of [`NamingStep::separated`].
    pub ids: Vec<String>,
}

/// A `[low, high]` setting (empty: none).
fn range(v: &[f64]) -> Option<[f64; 2]> {
    match v {
        [lo, hi] => Some([*lo, *hi]),
        _ => None,
    }
}

/// The diagnosis and the fits it was decided from.
fn analyse(
    m: &Measurements,
    study_cfg: &StudyConfig,
    cfg: &DiagnoseConfig,
    memo: &Memo,
) -> Result<(Fits, Diagnosis), DiagnoseError> {
    let candidates = make_candidates(&study_cfg.fit, cfg);
    let rival = FreeMu0 {
        alpha_um: study_cfg.fit.alpha_um,
        beta_pa: study_cfg.fit.beta_pa,
    };
    let Prepared {
        data,
        starts,
        solves: sweep_solves,
        failed_solves: sweep_failed,
    } = prepare(m, study_cfg, cfg, memo);
    // A web with no catalog entry is not blamed on the sweep (ingest rejects it).
    let mut skipped_webs = prepare_unstarted(m, &data);
    skipped_webs.sort_by(|a, b| crate::measure::natural_cmp(a, b));
    skipped_webs.dedup();
    let limits = FitLimits {
        full_iterations: cfg.full_iterations,
        cv_iterations: cfg.cv_iterations,
        cv: cfg.cv,
        ..FitLimits::default()
    };
    let all: Vec<&dyn Candidate> = candidates
        .iter()
        .map(|c| c.as_ref())
        .chain([&rival as &dyn Candidate])
        .collect();
    let fits = fit_all(
        data,
        &starts,
        &all,
        limits,
        (study_cfg.fit.alpha_um, study_cfg.fit.beta_pa),
        cfg.level,
        memo,
    );
    let evidence = test_scopes(&fits, cfg.level);
    // What the baseline gets wrong.
    let mut residual_rows = residuals::rows(&fits.data, &fits.base.fitted, &fits.base.held_out);
    let structure = residuals::structure(&residual_rows, fits.data.len() * 2)?;
    // The rule decides on the fits alone; a first pass finds the parameters it acts on
    // (and at which noise scales), whose profiles are then computed in parallel.
    let mut profiler = profile::Profiler::new(&fits, &all, memo, limits);
    let mut wanted = Vec::new();
    rows::decide(
        &fits,
        &evidence,
        &structure,
        cfg.level,
        &mut |c, webs, s, wald| {
            wanted.push((c, webs.to_vec(), s, wald.to_vec()));
            wald.to_vec()
        },
    );
    profiler.prepare(&wanted);
    let (diag_rows, cand_rows) = rows::decide(
        &fits,
        &evidence,
        &structure,
        cfg.level,
        &mut |c, webs, s, wald| profiler.parameters(c, webs, s, wald),
    );
    let (profile_solves, profile_failed) = profiler.solves();
    let profile_evaluations = profiler.evaluations();
    drop(profiler);
    // Each web's points carry its own row's extension, else the dataset row's.
    let dataset = diag_rows
        .iter()
        .find(|r| r.scope == "dataset")
        .and_then(|d| shown_extension(&fits, d));
    for (w, web) in fits.data.iter().enumerate() {
        let shown = diag_rows
            .iter()
            .find(|r| r.scope == web.web_id)
            .and_then(|r| shown_extension(&fits, r))
            .or(dataset);
        if let Some((id, f)) = shown {
            residuals::add_extension(
                &mut residual_rows,
                &web.web_id,
                id,
                &f.fitted[w],
                &f.held_out[w],
            );
        }
    }
    let all_fits =
        || std::iter::once(&fits.base).chain(fits.candidates.iter().filter_map(|c| c.fit.as_ref()));
    let d = Diagnosis {
        rows: diag_rows,
        candidates: cand_rows,
        residuals: residual_rows,
        structure,
        baseline_chi2_by_web: fits
            .data
            .iter()
            .zip(&fits.frames)
            .map(|(w, f)| (w.web_id.clone(), f.chi2()))
            .collect(),
        webs: fits.data.len(),
        points: fits.data.iter().map(|w| w.points.len()).sum(),
        solves: sweep_solves + fits.solves + profile_solves,
        failed_solves: sweep_failed + fits.failed_solves + profile_failed,
        evaluations: all_fits().map(|f| f.evaluations).sum::<usize>() + profile_evaluations,
        folds_one_step: all_fits().map(|f| f.folds_one_step).sum(),
        folds_refit: all_fits().map(|f| f.folds_refit).sum(),
        design: None,
        skipped_webs,
    };
    Ok((fits, d))
}
