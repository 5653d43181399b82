//! Fitting a candidate and measuring it out of sample.
//!
//! - Full fit: per-web parameters by Levenberg–Marquardt per web (webs in parallel),
//!   warm-started from the baseline fit; with shared parameters, one joint fit over
//!   [shared, web 1, web 2, …] (each residual evaluation runs the webs in parallel; a
//!   finite-difference column of one web's parameter costs only that web's solves).
//! - Out of sample: leave-one-test-point-out per web (every parameter refitted on the
//!   other points, from the full fit). Where a parameter is shared, it is first estimated
//!   leaving the whole web out (a joint fit over the other webs), then held fixed in that
//!   web's leave-one-point-out refits: no point ever informs its own prediction.

use nalgebra::DMatrix;
use rayon::prelude::*;

use super::models::{Candidate, ParamSpec, WebEngine};
use crate::fit::lm::{minimise, LmOptions, LmResult, Termination};

/// Iteration limits of the fits.
#[derive(Debug, Clone, Copy)]
pub struct FitLimits {
    pub full_iterations: usize,
    pub cv_iterations: usize,
    /// Relative fall of χ² that ends an LM run.
    pub f_tol: f64,
}

impl Default for FitLimits {
    fn default() -> Self {
        Self {
            full_iterations: 40,
            cv_iterations: 12,
            f_tol: 1e-7,
        }
    }
}

/// A candidate fitted to every web, with its held-out predictions.
#[derive(Debug, Clone)]
pub struct CandidateFit {
    pub id: &'static str,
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
    /// Per web and point: μd predicted with the point held out.
    pub held_out: Vec<Vec<Option<f64>>>,
    /// Per web: the shared parameters estimated without that web.
    pub shared_without: Vec<Option<Vec<f64>>>,
    pub terminations: Vec<Termination>,
    pub evaluations: usize,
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
    let specs = c.web_params();
    let (lo, hi) = bounds(&specs);
    let mut f = |th: &[f64]| {
        let mu = c.predict(eng, th, shared)?;
        Some(residuals(eng, &mu, subset))
    };
    minimise(&mut f, start, &lo, &hi, &options(&specs, iterations, f_tol))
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
        let parts: Vec<Option<Vec<f64>>> = engines
            .par_iter_mut()
            .enumerate()
            .map(|(w, eng)| {
                let slot = webs.iter().position(|&x| x == w)?;
                let own = &th[ns + slot * np..ns + (slot + 1) * np];
                let mu = c.predict(eng, own, shared)?;
                let all: Vec<usize> = (0..mu.len()).collect();
                Some(residuals(eng, &mu, &all))
            })
            .collect();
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

/// Fit candidate `c` to every web from `starts` (per web, fit coordinates) and predict
/// every point held out.
pub fn run_candidate(
    c: &dyn Candidate,
    engines: &mut [WebEngine],
    starts: &[Vec<f64>],
    limits: FitLimits,
) -> CandidateFit {
    let nw = engines.len();
    let (ws, ss) = (c.web_params(), c.shared_params());
    let (np, ns) = (ws.len(), ss.len());
    let mut evaluations = 0;
    let mut fit = CandidateFit {
        id: c.id(),
        web_params: ws.clone(),
        shared_params: ss.clone(),
        theta: vec![None; nw],
        shared: c.shared_start(),
        shared_cov: None,
        web_cov: vec![None; nw],
        fitted: engines
            .iter()
            .map(|e| vec![None; e.web.points.len()])
            .collect(),
        held_out: engines
            .iter()
            .map(|e| vec![None; e.web.points.len()])
            .collect(),
        shared_without: vec![None; nw],
        terminations: Vec::new(),
        evaluations: 0,
        reported_from: c.reported_web_params(),
    };
    // Full fit.
    if ns == 0 {
        let results: Vec<LmResult> = engines
            .par_iter_mut()
            .zip(starts)
            .map(|(eng, st)| {
                let all: Vec<usize> = (0..eng.web.points.len()).collect();
                fit_web(c, eng, st, &[], &all, limits.full_iterations, limits.f_tol)
            })
            .collect();
        for (w, r) in results.into_iter().enumerate() {
            evaluations += r.evaluations;
            fit.terminations.push(r.termination);
            if r.termination != Termination::FailedStart {
                fit.web_cov[w] = r.covariance();
                fit.theta[w] = Some(r.theta);
            }
        }
    } else {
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
        evaluations += r.evaluations;
        fit.terminations.push(r.termination);
        if r.termination != Termination::FailedStart {
            let cov = r.covariance();
            fit.shared = r.theta[..ns].to_vec();
            fit.shared_cov = cov.as_ref().map(|m| m.view((0, 0), (ns, ns)).into_owned());
            for w in 0..nw {
                let o = ns + w * np;
                fit.theta[w] = Some(r.theta[o..o + np].to_vec());
                fit.web_cov[w] = cov.as_ref().map(|m| m.view((o, o), (np, np)).into_owned());
            }
        }
    }
    for (w, eng) in engines.iter_mut().enumerate() {
        if let Some(th) = &fit.theta[w] {
            if let Some(mu) = c.predict(eng, th, &fit.shared) {
                fit.fitted[w] = mu.into_iter().map(Some).collect();
            }
        }
    }
    // Shared parameters without each web.
    if ns > 0 && nw > 1 {
        let starts_now: Vec<Vec<f64>> = (0..nw)
            .map(|w| fit.theta[w].clone().unwrap_or_else(|| starts[w].clone()))
            .collect();
        for out in 0..nw {
            let include: Vec<bool> = (0..nw).map(|w| w != out).collect();
            let r = fit_joint(
                c,
                engines,
                &starts_now,
                &fit.shared,
                &include,
                limits.cv_iterations,
                limits.f_tol,
            );
            evaluations += r.evaluations;
            if r.termination != Termination::FailedStart {
                fit.shared_without[out] = Some(r.theta[..ns].to_vec());
            }
        }
    }
    // Leave one point out per web.
    let jobs: Vec<(Option<Vec<f64>>, Vec<f64>)> = (0..nw)
        .map(|w| {
            let shared = if ns == 0 {
                Some(Vec::new())
            } else {
                fit.shared_without[w].clone()
            };
            (
                shared,
                fit.theta[w].clone().unwrap_or_else(|| starts[w].clone()),
            )
        })
        .collect();
    let cv: Vec<(Vec<Option<f64>>, usize)> = engines
        .par_iter_mut()
        .zip(&jobs)
        .map(|(eng, (shared, start))| {
            let n = eng.web.points.len();
            let mut out = vec![None; n];
            let mut evals = 0;
            let Some(shared) = shared else {
                return (out, evals);
            };
            for i in 0..n {
                let subset: Vec<usize> = (0..n).filter(|&k| k != i).collect();
                if subset.len() < np {
                    continue;
                }
                let r = fit_web(
                    c,
                    eng,
                    start,
                    shared,
                    &subset,
                    limits.cv_iterations,
                    limits.f_tol,
                );
                evals += r.evaluations;
                if r.termination == Termination::FailedStart {
                    continue;
                }
                out[i] = c.predict(eng, &r.theta, shared).map(|mu| mu[i]);
            }
            (out, evals)
        })
        .collect();
    for (w, (out, e)) in cv.into_iter().enumerate() {
        fit.held_out[w] = out;
        evaluations += e;
    }
    fit.evaluations = evaluations;
    fit
}
