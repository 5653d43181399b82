//! Fitting a candidate and measuring it out of sample.
//!
//! - Full fit: per-web parameters by Levenberg–Marquardt per web (webs in parallel),
//!   warm-started from the baseline fit; with shared parameters, one joint fit over
//!   [shared, web 1, web 2, …] (each residual evaluation runs the webs in parallel; a
//!   finite-difference column of one web's parameter costs only that web's solves).
//! - Out of sample: leave-one-test-point-out per web (every parameter refitted on the
//!   other points, from the full fit). Where a parameter is shared, it is first estimated
//!   leaving the whole web out, then held fixed in that web's leave-one-point-out refits:
//!   no point ever informs its own prediction. The estimate without a web is the
//!   Gauss–Newton step from the joint fit with that web's rows removed (the joint fit's
//!   Jacobian held fixed, as the chord update below): linear algebra on the joint
//!   Jacobian, no solves, so the leave-one-web-out stage costs the same per web at any
//!   number of webs.
//!
//! The leave-one-point-out refit is by default a Levenberg–Marquardt fit of the other
//! points ([`CvMethod::Refit`]): started from the full fit, it converges to the fold's own
//! optimum, so a point's held-out prediction does not move with its own measurement (to
//! the optimiser's tolerance; `tests/it/diagnose.rs` raises one point's μd by 0.05). The
//! cheaper alternative, [`CvMethod::OneStep`], is Gauss–Newton from the web's fit on all its
//! points with that fit's Jacobian J held fixed (a chord
//! iteration): θ ← θ − (J₋ᵢᵀJ₋ᵢ)⁻¹ J₋ᵢᵀ r₋ᵢ(θ) from θ̂ (parameters on a bound held
//! there), at most three steps, each one evaluation of the model, kept while the χ² of the
//! other points falls; the held-out prediction is the *model* at the last θ, not its
//! linearisation. For a model linear in θ the first step is the exact refit (the PRESS
//! residual). When not even the first step lowers the other points' χ² below its value at
//! θ̂, or an evaluation fails, that fold is refitted by Levenberg–Marquardt as with
//! [`CvMethod::Refit`] (counted). A fold costs at most three evaluations instead of an LM
//! run (`tests/it/diagnose.rs` compares the two). A web whose folds keep fewer than three
//! residual degrees of freedom (points − 1 − parameters) is always refitted: there the
//! fold's fit is nearly an interpolation, far from the linearisation (on the paper's
//! webs with 3–5 points the chord update halved web 6's held-out RMSE).

use nalgebra::DMatrix;

use super::models::{Candidate, Hypothesis, ParamSpec, WebEngine};
use crate::fit::lm::{minimise, LmOptions, LmResult, Termination};
use crate::units::longest_first_mut;

/// How a leave-one-point-out fold is refitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CvMethod {
    /// Guarded Gauss–Newton (chord) steps from the fit on all points (module doc).
    OneStep,
    /// A Levenberg–Marquardt refit of every fold.
    Refit,
}

/// Iteration limits of the fits.
#[derive(Debug, Clone, Copy)]
pub struct FitLimits {
    pub full_iterations: usize,
    pub cv_iterations: usize,
    /// Relative fall of χ² that ends an LM run.
    pub f_tol: f64,
    pub cv: CvMethod,
}

impl Default for FitLimits {
    fn default() -> Self {
        Self {
            full_iterations: 40,
            cv_iterations: 12,
            f_tol: 1e-7,
            cv: CvMethod::Refit,
        }
    }
}

/// A candidate fitted to every web, with its held-out predictions.
#[derive(Debug, Clone)]
pub struct CandidateFit {
    pub id: Hypothesis,
    pub web_params: Vec<ParamSpec>,
    pub shared_params: Vec<ParamSpec>,
    /// Per web: fitted parameters (fit coordinates); None where the fit failed.
    pub theta: Vec<Option<Vec<f64>>>,
    pub shared: Vec<f64>,
    /// Covariance of the shared parameters (fit coordinates, residuals in units of se).
    pub shared_cov: Option<DMatrix<f64>>,
    /// Per web: covariance of its parameters.
    pub web_cov: Vec<Option<DMatrix<f64>>>,
    /// Per web and point: fitted μd.
    pub fitted: Vec<Vec<Option<f64>>>,
    /// Per web: residuals (model − data)/se at the full fit and their Jacobian in the
    /// web's own parameters.
    pub residuals: Vec<Option<Vec<f64>>>,
    pub jacobians: Vec<Option<DMatrix<f64>>>,
    /// Per web and point: μd predicted with the point held out.
    pub held_out: Vec<Vec<Option<f64>>>,
    /// Per web: the shared parameters estimated without that web.
    pub shared_without: Vec<Option<Vec<f64>>>,
    pub terminations: Vec<Termination>,
    pub evaluations: usize,
    /// Held-out folds predicted by the chord update, and refitted by LM instead.
    pub folds_one_step: usize,
    pub folds_refit: usize,
    /// First per-web parameter reported at a web's scope.
    pub reported_from: usize,
}

fn options(specs: &[ParamSpec], iterations: usize, f_tol: f64) -> LmOptions {
    LmOptions {
        max_iterations: iterations,
        fd_step: specs.iter().map(|s| s.fd_step).collect(),
        f_tol,
        x_tol: specs.iter().map(|s| s.x_tol).collect(),
        lambda0: 1e-3,
    }
}

fn bounds(specs: &[ParamSpec]) -> (Vec<f64>, Vec<f64>) {
    (
        specs.iter().map(|s| s.lo).collect(),
        specs.iter().map(|s| s.hi).collect(),
    )
}

/// Standardised residuals of `mu` at the points in `subset`.
fn residuals(eng: &WebEngine, mu: &[f64], subset: &[usize]) -> Vec<f64> {
    subset
        .iter()
        .map(|&i| {
            let p = &eng.web.points[i];
            (mu[i] - p.mu_d) / p.se
        })
        .collect()
}

/// The start with the lowest χ² over the web's points (the shared parameters at their
/// starting values); the first when none can be evaluated.
pub fn best_start(c: &dyn Candidate, eng: &mut WebEngine, starts: &[Vec<f64>]) -> Vec<f64> {
    if starts.len() == 1 {
        return starts[0].clone();
    }
    let shared = c.shared_start();
    let all: Vec<usize> = (0..eng.web.points.len()).collect();
    starts
        .iter()
        .filter_map(|s| {
            let mu = c.predict(eng, s, &shared)?;
            let chi2: f64 = residuals(eng, &mu, &all).iter().map(|r| r * r).sum();
            Some((chi2, s))
        })
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map_or_else(|| starts[0].clone(), |(_, s)| s.clone())
}

/// Fit one web's parameters on `subset` with the shared parameters fixed.
pub fn fit_web(
    c: &dyn Candidate,
    eng: &mut WebEngine,
    start: &[f64],
    shared: &[f64],
    subset: &[usize],
    iterations: usize,
    f_tol: f64,
) -> LmResult {
    fit_web_holding(c, eng, start, shared, subset, None, iterations, f_tol)
}

/// [`fit_web`] with the web's own parameter `held` = (j, v) fixed at v (the profile of
/// [`super::profile`]); the result in the full coordinates, without a Jacobian when a
/// parameter is held.
#[allow(clippy::too_many_arguments)]
pub fn fit_web_holding(
    c: &dyn Candidate,
    eng: &mut WebEngine,
    start: &[f64],
    shared: &[f64],
    subset: &[usize],
    held: Option<(usize, f64)>,
    iterations: usize,
    f_tol: f64,
) -> LmResult {
    let mut specs = c.web_params();
    let mut start = start.to_vec();
    if let Some((j, _)) = held {
        specs.remove(j);
        start.remove(j);
    }
    let full = |free: &[f64]| -> Vec<f64> {
        let mut t = free.to_vec();
        if let Some((j, v)) = held {
            t.insert(j, v);
        }
        t
    };
    let (lo, hi) = bounds(&specs);
    let mut f = |th: &[f64]| {
        let mu = c.predict(eng, &full(th), shared)?;
        Some(residuals(eng, &mu, subset))
    };
    let mut r = minimise(
        &mut f,
        &start,
        &lo,
        &hi,
        &options(&specs, iterations, f_tol),
    );
    if held.is_some() {
        r.theta = full(&r.theta);
        r.jacobian = None;
    }
    r
}

/// Joint fit of shared and per-web parameters over the webs marked in `include`.
/// Returns the LM result over [shared, web parameters of each included web].
pub fn fit_joint(
    c: &dyn Candidate,
    engines: &mut [WebEngine],
    starts: &[Vec<f64>],
    shared_start: &[f64],
    include: &[bool],
    iterations: usize,
    f_tol: f64,
) -> LmResult {
    let (ws, ss) = (c.web_params(), c.shared_params());
    let (np, ns) = (ws.len(), ss.len());
    let webs: Vec<usize> = (0..engines.len()).filter(|&w| include[w]).collect();
    let mut specs = ss.clone();
    let mut start = shared_start.to_vec();
    for &w in &webs {
        specs.extend(ws.iter().cloned());
        start.extend_from_slice(&starts[w]);
    }
    let (lo, hi) = bounds(&specs);
    let mut f = |th: &[f64]| {
        let shared = &th[..ns];
        let parts: Vec<Option<Vec<f64>>> = longest_first_mut(engines, points, |w, eng| {
            let slot = webs.iter().position(|&x| x == w)?;
            let own = &th[ns + slot * np..ns + (slot + 1) * np];
            let mu = c.predict(eng, own, shared)?;
            let all: Vec<usize> = (0..mu.len()).collect();
            Some(residuals(eng, &mu, &all))
        });
        let mut r = Vec::new();
        for &w in &webs {
            r.extend(parts[w].as_ref()?);
        }
        Some(r)
    };
    minimise(
        &mut f,
        &start,
        &lo,
        &hi,
        &options(&specs, iterations, f_tol),
    )
}

/// A web's work-unit cost: its test points.
pub(crate) fn points(eng: &WebEngine) -> f64 {
    eng.web.points.len() as f64
}

/// Fit candidate `c` to every web from `starts` (per web, fit coordinates) and predict
/// every point held out.
pub fn run_candidate(
    c: &dyn Candidate,
    engines: &mut [WebEngine],
    starts: &[Vec<f64>],
    limits: FitLimits,
) -> CandidateFit {
    let (mut fit, full) = full_fit(c, engines, starts, limits);
    for (w, eng) in engines.iter_mut().enumerate() {
        if let Some(th) = &fit.theta[w] {
            if let Some(mu) = c.predict(eng, th, &fit.shared) {
                fit.fitted[w] = mu.into_iter().map(Some).collect();
            }
        }
    }
    fit.evaluations += leave_points_out(c, engines, starts, limits, &mut fit, full);
    fit
}

/// Fit candidate `c` to every web from `starts`, without the held-out folds (the
/// parameters, residuals and Jacobians only).
pub fn fit_only(
    c: &dyn Candidate,
    engines: &mut [WebEngine],
    starts: &[Vec<f64>],
    limits: FitLimits,
) -> CandidateFit {
    full_fit(c, engines, starts, limits).0
}

/// The full fit (each web on its own, or jointly with the shared parameters) and, without
/// shared parameters, each web's LM result for the held-out step.
fn full_fit(
    c: &dyn Candidate,
    engines: &mut [WebEngine],
    starts: &[Vec<f64>],
    limits: FitLimits,
) -> (CandidateFit, Vec<Option<LmResult>>) {
    let mut fit = unfitted(c, engines);
    let mut full: Vec<Option<LmResult>> = vec![None; engines.len()];
    fit.evaluations = if fit.shared_params.is_empty() {
        fit_each_web(c, engines, starts, limits, &mut fit, &mut full)
    } else {
        fit_all_webs(c, engines, starts, limits, &mut fit)
    };
    (fit, full)
}

/// Candidate `c` before any fit: its parameters named, every estimate and prediction
/// missing.
fn unfitted(c: &dyn Candidate, engines: &[WebEngine]) -> CandidateFit {
    let nw = engines.len();
    CandidateFit {
        id: c.hypothesis(),
        web_params: c.web_params(),
        shared_params: c.shared_params(),
        theta: vec![None; nw],
        shared: c.shared_start(),
        shared_cov: None,
        web_cov: vec![None; nw],
        fitted: engines
            .iter()
            .map(|e| vec![None; e.web.points.len()])
            .collect(),
        residuals: vec![None; nw],
        jacobians: vec![None; nw],
        held_out: engines
            .iter()
            .map(|e| vec![None; e.web.points.len()])
            .collect(),
        shared_without: vec![None; nw],
        terminations: Vec::new(),
        evaluations: 0,
        folds_one_step: 0,
        folds_refit: 0,
        reported_from: c.reported_web_params(),
    }
}

/// The full fit of a candidate without shared parameters: each web on its own, its LM
/// result kept in `full` for the held-out step. The evaluations it took.
fn fit_each_web(
    c: &dyn Candidate,
    engines: &mut [WebEngine],
    starts: &[Vec<f64>],
    limits: FitLimits,
    fit: &mut CandidateFit,
    full: &mut [Option<LmResult>],
) -> usize {
    let mut evaluations = 0;
    let results: Vec<LmResult> = longest_first_mut(engines, points, |w, eng| {
        let all: Vec<usize> = (0..eng.web.points.len()).collect();
        let st = &starts[w];
        fit_web(c, eng, st, &[], &all, limits.full_iterations, limits.f_tol)
    });
    for (w, r) in results.into_iter().enumerate() {
        evaluations += r.evaluations;
        fit.terminations.push(r.termination);
        if r.termination != Termination::FailedStart {
            fit.web_cov[w] = r.covariance();
            fit.theta[w] = Some(r.theta.clone());
            fit.residuals[w] = Some(r.residuals.clone());
            fit.jacobians[w] = r.jacobian.clone();
            full[w] = Some(r);
        }
    }
    evaluations
}

/// The joint full fit of a candidate with shared parameters over every web, and the
/// shared parameters without each web in turn. The evaluations it took.
fn fit_all_webs(
    c: &dyn Candidate,
    engines: &mut [WebEngine],
    starts: &[Vec<f64>],
    limits: FitLimits,
    fit: &mut CandidateFit,
) -> usize {
    let nw = engines.len();
    let (np, ns) = (fit.web_params.len(), fit.shared_params.len());
    let include = vec![true; nw];
    let r = fit_joint(
        c,
        engines,
        starts,
        &c.shared_start(),
        &include,
        limits.full_iterations,
        limits.f_tol,
    );
    fit.terminations.push(r.termination);
    if r.termination != Termination::FailedStart {
        let cov = r.covariance();
        fit.shared = r.theta[..ns].to_vec();
        fit.shared_cov = cov.as_ref().map(|m| m.view((0, 0), (ns, ns)).into_owned());
        let mut row = 0;
        for (w, eng) in engines.iter().enumerate() {
            let o = ns + w * np;
            let n = eng.web.points.len();
            fit.theta[w] = Some(r.theta[o..o + np].to_vec());
            fit.web_cov[w] = cov.as_ref().map(|m| m.view((o, o), (np, np)).into_owned());
            fit.residuals[w] = r.residuals.get(row..row + n).map(<[f64]>::to_vec);
            fit.jacobians[w] = r
                .jacobian
                .as_ref()
                .map(|j| j.view((row, o), (n, np)).into_owned());
            row += n;
        }
        if nw > 1 {
            fit.shared_without = shared_without_each_web(&r, engines, ns, np, &fit.shared_params);
        }
    }
    r.evaluations
}

/// A web's leave-one-point-out work: the shared parameters for its folds (None: no
/// estimate without the web), its start, its full fit (without shared parameters).
struct Folds {
    shared: Option<Vec<f64>>,
    start: Vec<f64>,
    full: Option<LmResult>,
}

/// Leave one point out per web into `fit.held_out`. With no shared parameter the
/// one-step update starts from the full fit; otherwise the web is first refitted on all
/// its points with the shared parameters estimated without it. The evaluations it took.
fn leave_points_out(
    c: &dyn Candidate,
    engines: &mut [WebEngine],
    starts: &[Vec<f64>],
    limits: FitLimits,
    fit: &mut CandidateFit,
    mut full: Vec<Option<LmResult>>,
) -> usize {
    let ns = fit.shared_params.len();
    let jobs: Vec<Folds> = (0..engines.len())
        .map(|w| Folds {
            shared: if ns == 0 {
                Some(Vec::new())
            } else {
                fit.shared_without[w].clone()
            },
            start: fit.theta[w].clone().unwrap_or_else(|| starts[w].clone()),
            full: if ns == 0 { full[w].take() } else { None },
        })
        .collect();
    let mut units: Vec<(&mut WebEngine, Folds)> = engines.iter_mut().zip(jobs).collect();
    let cv: Vec<HeldOut> = longest_first_mut(
        &mut units,
        |(eng, _)| points(eng),
        |_, (eng, folds)| match &folds.shared {
            None => HeldOut::none(eng.web.points.len()),
            Some(shared) => held_out(c, eng, &folds.start, shared, folds.full.take(), limits),
        },
    );
    let mut evaluations = 0;
    for (w, h) in cv.into_iter().enumerate() {
        fit.held_out[w] = h.mu;
        evaluations += h.evaluations;
        fit.folds_one_step += h.one_step;
        fit.folds_refit += h.refit;
    }
    evaluations
}

/// The shared parameters estimated without each web in turn: from the joint fit θ̂ with
/// Jacobian J and residuals r over [shared, web 1, web 2, …], the Gauss–Newton step with
/// web w's rows removed. With each web's own parameters eliminated (their columns J_v
/// projected out, P_v = J_v J_v⁺), the shared step is s = −[Σ_{v≠w} A_v]⁻¹ Σ_{v≠w} g_v,
/// A_v = J_s,vᵀ (I − P_v) J_s,v, g_v = J_s,vᵀ (I − P_v) r_v: the per-web terms are formed
/// once, so all webs cost linear time. Clamped to the shared parameters' box; exact for a
/// model linear in θ.
fn shared_without_each_web(
    r: &LmResult,
    engines: &[WebEngine],
    ns: usize,
    np: usize,
    specs: &[ParamSpec],
) -> Vec<Option<Vec<f64>>> {
    let nw = engines.len();
    let Some(j) = r.jacobian.as_ref() else {
        return vec![None; nw];
    };
    let mut terms: Vec<(DMatrix<f64>, nalgebra::DVector<f64>)> = Vec::with_capacity(nw);
    let mut row = 0;
    for (w, e) in engines.iter().enumerate() {
        let n = e.web.points.len();
        let js = j.view((row, 0), (n, ns)).into_owned();
        let jw = j.view((row, ns + w * np), (n, np)).into_owned();
        let rw = nalgebra::DVector::from_column_slice(&r.residuals[row..row + n]);
        let q = super::evidence::orthonormal_columns(&jw);
        let js_perp = &js - &q * (q.transpose() * &js);
        let r_perp = &rw - &q * (q.transpose() * &rw);
        terms.push((js.transpose() * &js_perp, js.transpose() * r_perp));
        row += n;
    }
    let total_a = terms
        .iter()
        .fold(DMatrix::zeros(ns, ns), |acc, t| acc + &t.0);
    let total_g = terms
        .iter()
        .fold(nalgebra::DVector::zeros(ns), |acc, t| acc + &t.1);
    (0..nw)
        .map(|out| {
            let a = &total_a - &terms[out].0;
            let g = &total_g - &terms[out].1;
            let delta = a.cholesky()?.solve(&g);
            Some(
                (0..ns)
                    .map(|k| (r.theta[k] - delta[k]).clamp(specs[k].lo, specs[k].hi))
                    .collect(),
            )
        })
        .collect()
}

/// Chord steps of a held-out fold at most (each one evaluation).
const CHORD_STEPS: usize = 3;
/// Residual degrees of freedom a fold needs (points − 1 − parameters) for the chord
/// update; webs with fewer are refitted by LM.
const MIN_CHORD_DOF: usize = 3;

/// One web's held-out predictions.
struct HeldOut {
    mu: Vec<Option<f64>>,
    evaluations: usize,
    one_step: usize,
    refit: usize,
}

impl HeldOut {
    fn none(n: usize) -> Self {
        Self {
            mu: vec![None; n],
            evaluations: 0,
            one_step: 0,
            refit: 0,
        }
    }
}

/// θ̂ − (J₋ᵢᵀJ₋ᵢ)⁻¹ J₋ᵢᵀ r₋ᵢ over the parameters not on a bound (those stay), clamped
/// to the box; None when J₋ᵢᵀJ₋ᵢ is singular.
pub fn one_step(
    theta: &[f64],
    jac: &DMatrix<f64>,
    r: &[f64],
    drop: usize,
    specs: &[ParamSpec],
) -> Option<Vec<f64>> {
    let free: Vec<usize> = (0..theta.len())
        .filter(|&k| {
            let s = &specs[k];
            theta[k] - s.lo > s.x_tol && s.hi - theta[k] > s.x_tol
        })
        .collect();
    let mut out = theta.to_vec();
    if free.is_empty() {
        return Some(out);
    }
    // J and r without row `drop`, restricted to the free parameters.
    let rows: Vec<usize> = (0..jac.nrows()).filter(|&i| i != drop).collect();
    let j = DMatrix::from_fn(rows.len(), free.len(), |i, x| jac[(rows[i], free[x])]);
    let rv = nalgebra::DVector::from_iterator(rows.len(), rows.iter().map(|&i| r[i]));
    let delta = (j.transpose() * &j)
        .cholesky()?
        .solve(&(j.transpose() * rv));
    for (x, &k) in free.iter().enumerate() {
        out[k] = (theta[k] - delta[x]).clamp(specs[k].lo, specs[k].hi);
    }
    Some(out)
}

/// Every point of one web predicted with it held out (module doc), from the web's fit on
/// all its points (`full`, refitted here when None) with the shared parameters fixed.
fn held_out(
    c: &dyn Candidate,
    eng: &mut WebEngine,
    start: &[f64],
    shared: &[f64],
    full: Option<LmResult>,
    limits: FitLimits,
) -> HeldOut {
    let n = eng.web.points.len();
    let specs = c.web_params();
    let np = specs.len();
    let mut h = HeldOut::none(n);
    let all: Vec<usize> = (0..n).collect();
    // With fewer than MIN_CHORD_DOF residual degrees of freedom in a fold the refit is
    // nearly an interpolation, far from the full fit's linearisation: refit those.
    let chord = limits.cv == CvMethod::OneStep && n >= np + 1 + MIN_CHORD_DOF;
    let full = match (chord, full) {
        (false, _) => None,
        (true, Some(f)) => Some(f),
        (true, None) => {
            let r = fit_web(
                c,
                eng,
                start,
                shared,
                &all,
                limits.cv_iterations,
                limits.f_tol,
            );
            h.evaluations += r.evaluations;
            (r.termination != Termination::FailedStart).then_some(r)
        }
    };
    let start = full.as_ref().map_or(start, |f| &f.theta[..]).to_vec();
    for i in 0..n {
        let subset: Vec<usize> = (0..n).filter(|&k| k != i).collect();
        if subset.len() < np {
            continue;
        }
        // The guarded update: Gauss–Newton steps with the full fit's Jacobian (a chord
        // iteration: each step one evaluation), kept while the other points' χ² falls.
        if let Some((f, jac)) = full
            .as_ref()
            .and_then(|f| f.jacobian.as_ref().map(|j| (f, j)))
        {
            let mut best: Option<(f64, f64)> = None; // (χ² of the others, μ_i)
            let mut th = f.theta.clone();
            let mut r = f.residuals.clone();
            let mut prev = f.cost - f.residuals[i] * f.residuals[i];
            for _ in 0..CHORD_STEPS {
                let Some(next) = one_step(&th, jac, &r, i, &specs) else {
                    break;
                };
                h.evaluations += 1;
                let Some(mu) = c.predict(eng, &next, shared) else {
                    break;
                };
                let rn = residuals(eng, &mu, &all);
                let cost: f64 = rn
                    .iter()
                    .enumerate()
                    .filter(|(k, _)| *k != i)
                    .map(|(_, v)| v * v)
                    .sum();
                if cost > prev * (1.0 + 1e-9) + 1e-12 {
                    break;
                }
                let small = next
                    .iter()
                    .zip(&th)
                    .zip(&specs)
                    .all(|((a, b), s)| (a - b).abs() < s.x_tol);
                best = Some((cost, mu[i]));
                prev = cost;
                th = next;
                r = rn;
                if small {
                    break;
                }
            }
            if let Some((_, mu_i)) = best {
                h.mu[i] = Some(mu_i);
                h.one_step += 1;
                continue;
            }
        }
        let r = fit_web(
            c,
            eng,
            &start,
            shared,
            &subset,
            limits.cv_iterations,
            limits.f_tol,
        );
        h.evaluations += r.evaluations;
        if r.termination == Termination::FailedStart {
            continue;
        }
        h.refit += 1;
        h.mu[i] = c.predict(eng, &r.theta, shared).map(|mu| mu[i]);
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DVector;

    #[test]
    fn one_step_is_the_exact_refit_of_a_linear_model() {
        // y = a + b t + c t² with noise: for a model linear in θ the one-step update
        // without point i is the least-squares fit to the other points (PRESS).
        let t: Vec<f64> = (0..9).map(|k| k as f64 * 0.3).collect();
        let noise = [0.3, -0.2, 0.5, -0.4, 0.1, 0.25, -0.35, 0.05, -0.15];
        let y: Vec<f64> = t
            .iter()
            .zip(noise)
            .map(|(t, e)| 1.0 + 2.0 * t - 0.5 * t * t + e)
            .collect();
        let design = DMatrix::from_fn(t.len(), 3, |i, k| t[i].powi(k as i32));
        let fit = |rows: &[usize]| -> DVector<f64> {
            let a = DMatrix::from_fn(rows.len(), 3, |i, k| design[(rows[i], k)]);
            let b = DVector::from_iterator(rows.len(), rows.iter().map(|&i| y[i]));
            (a.transpose() * &a)
                .cholesky()
                .unwrap()
                .solve(&(a.transpose() * b))
        };
        let all: Vec<usize> = (0..t.len()).collect();
        let th = fit(&all);
        let r: Vec<f64> = (0..t.len())
            .map(|i| (design.row(i) * &th)[(0, 0)] - y[i])
            .collect();
        let specs = vec![ParamSpec::plain(-1e3, 1e3); 3];
        for drop in 0..t.len() {
            let step = one_step(th.as_slice(), &design, &r, drop, &specs).unwrap();
            let rows: Vec<usize> = all.iter().copied().filter(|&i| i != drop).collect();
            let exact = fit(&rows);
            for k in 0..3 {
                assert!(
                    (step[k] - exact[k]).abs() < 1e-9,
                    "{drop}: {step:?} vs {exact}"
                );
            }
        }
    }

    #[test]
    fn one_step_holds_a_parameter_on_its_bound() {
        // Two parameters, the second on its upper bound: it stays there and the first
        // is refitted alone.
        let jac = DMatrix::from_row_slice(3, 2, &[1.0, 1.0, 1.0, 2.0, 1.0, 3.0]);
        let r = [0.5, -0.1, 0.2];
        let specs = [ParamSpec::plain(-10.0, 10.0), ParamSpec::plain(0.0, 1.0)];
        let s = one_step(&[0.0, 1.0], &jac, &r, 0, &specs).unwrap();
        assert_eq!(s[1], 1.0);
        // Without point 0: min over x of (x − 0.1)² + (x + 0.2)² → δ = −(−0.1 + 0.2)/2.
        assert!((s[0] - (-0.05)).abs() < 1e-12, "{s:?}");
    }
}
