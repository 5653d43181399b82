//! Contact parameters (α, β) from traction data, as the paper did and beyond it.
//!
//! For a web, the model's equivalent friction at a measured point (V, Ta) is
//! μm = μ0 · Fc/Fb, and Fc/Fb does not depend on μ0 (Ta comes from the measured μd), so
//! one set of solves serves every μ0 of the sensitivity study. The objective is the
//! paper's ε² = Σ (μd − μm)² (eq. 11).
//!
//! - [`evaluate_path`]: the work unit — a path of (α, β), every test point of a web —
//!   with warm starts (each point starts from its own solutions at earlier (α, β));
//!   the grid sweeps walk a web's columns in serpentine order;
//! - grid search: a 10 × 10 sweep, then a 10 × 10 sweep one first-sweep step either side
//!   of the optimum, shifted so that it contains the first optimum itself;
//! - refinement: Nelder–Mead in (α, ln β) from the grid optimum;
//! - uncertainty: profile likelihood about the best point found, each parameter's axis
//!   over its whole allowed range with the other minimised (`profile`), with the tester's
//!   stated 95 % confidence ±0.01 as measurement error (σ = 0.01/1.96), Δχ² = 3.84;
//! - `lm`: bounded Levenberg–Marquardt with finite-difference Jacobians (the diagnosis).
//!
//! Solver failures are counted per evaluation; an evaluation with a failed point has no
//! ε² (it is never treated as a bad fit).

pub mod lm;
pub mod profile;
pub mod sizing;
pub mod study;
pub mod web_profiles;

use crate::physics::{Case, Continuation, Parabolic, Simulator, TensionRule};

/// One measured traction point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TractionDatum {
    pub speed: f64,
    pub mu_d: f64,
    /// Midwrap tension from the measured μd: Ta = Te (1 + e^{−μd θ})/2 (N/m).
    pub tension: f64,
}

/// A web's fitting problem.
#[derive(Debug, Clone)]
pub struct WebProblem {
    pub web_id: String,
    /// Web, roller, air, numerics; the contact law is set per evaluation.
    pub case: Case,
    pub points: Vec<TractionDatum>,
}

/// Model Fc/Fb at every point for one (α, β).
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    pub alpha: f64,
    pub beta: f64,
    /// None where the solve failed.
    pub ratios: Vec<Option<f64>>,
    pub failures: usize,
    pub newton_iterations: usize,
}

impl Evaluation {
    /// ε² at μ0; None when a point failed.
    pub fn error2(&self, points: &[TractionDatum], mu0: f64) -> Option<f64> {
        self.ratios
            .iter()
            .zip(points)
            .map(|(r, p)| r.map(|r| (p.mu_d - mu0 * r).powi(2)))
            .sum()
    }
}

fn contact(alpha: f64, beta: f64) -> Parabolic {
    Parabolic { alpha, beta }
}

/// Newton step tolerance of the study's fit solves (scaled units, relative to
/// 1 + ‖x‖∞), against the solver's default 10⁻⁶: measured on webs 1, 3, 5 and 8 over a
/// 6 × 6 (α, β) grid, it moves μm/μ0 by at most 8·10⁻⁶ (a twenty-fifth of the graded
/// grid's accuracy target, 2·10⁻⁴) and takes 2.1–2.2 coupled and 2.4 quiescent Newton
/// iterations per solve instead of 2.6–2.8 and 3.0.
pub const FIT_STEP_TOLERANCE: f64 = 5e-5;

/// Converged states kept per point as warm starts (most recent last).
pub const WARM_STATES: usize = 24;

/// Solves a web's points for successive contact laws, each point warm-started from its
/// own earlier solutions: a secant along the parameter that changed, else the solution
/// at the nearest (α, β) solved so far.
pub struct Evaluator<'a> {
    problem: &'a WebProblem,
    sim: Option<Simulator>,
    /// Per point: the last [`WARM_STATES`] solutions with the (α, β) they were solved for.
    warm: Vec<Vec<(f64, f64, Continuation)>>,
    /// Newton step tolerance of the solves (the solver's default unless set).
    step_tolerance: f64,
}

impl<'a> Evaluator<'a> {
    /// Factorisations so far (coupled, quiescent), by kind: Newton iterations of each.
    pub fn factor_counts(
        &self,
    ) -> Option<(
        crate::physics::banded::FactorCounts,
        crate::physics::banded::FactorCounts,
    )> {
        self.sim.as_ref().map(|s| s.factor_counts())
    }

    /// Nodes of the grid the points are solved on (once the first evaluation ran).
    pub fn grid_points(&self) -> Option<usize> {
        self.sim.as_ref().map(|s| s.model.grid.n)
    }

    pub fn new(problem: &'a WebProblem) -> Self {
        Self {
            problem,
            sim: None,
            warm: vec![Vec::new(); problem.points.len()],
            step_tolerance: crate::physics::newton::NewtonOptions::default().step_tolerance,
        }
    }

    /// Solve with another Newton step tolerance (before the first evaluation; the study
    /// uses [`FIT_STEP_TOLERANCE`]).
    pub fn with_step_tolerance(mut self, tol: f64) -> Self {
        self.step_tolerance = tol;
        self
    }

    fn failed(&self, alpha: f64, beta: f64) -> Evaluation {
        let n = self.problem.points.len();
        Evaluation {
            alpha,
            beta,
            ratios: vec![None; n],
            failures: n,
            newton_iterations: 0,
        }
    }

    /// Model Fc/Fb at every point for (α, β).
    pub fn eval(&mut self, alpha: f64, beta: f64) -> Evaluation {
        let problem = self.problem;
        if self.sim.is_none() {
            let mut case = problem.case.clone();
            case.contact = contact(alpha, beta).into();
            let t_min = problem
                .points
                .iter()
                .map(|p| p.tension)
                .fold(f64::INFINITY, f64::min);
            self.sim = Simulator::with_min_tension(case, TensionRule::Fixed(t_min), t_min).ok();
            if let Some(sim) = self.sim.as_mut() {
                sim.model.newton.step_tolerance = self.step_tolerance;
                sim.keep_profiles(false);
            }
        }
        let Some(sim) = self.sim.as_mut() else {
            return self.failed(alpha, beta);
        };
        if !(alpha > 0.0 && beta > 0.0) || sim.set_contact(contact(alpha, beta)).is_err() {
            return self.failed(alpha, beta);
        }
        let mut ev = Evaluation {
            alpha,
            beta,
            ratios: Vec::with_capacity(problem.points.len()),
            failures: 0,
            newton_iterations: 0,
        };
        for (i, p) in problem.points.iter().enumerate() {
            if let Some(seed) = secant_seed(&self.warm[i], alpha, beta) {
                // The quiescent state under the new contact law starts from the secant
                // extrapolation of this point's own quiescent states (not the cached state
                // of another contact law); a failure here is retried cold inside.
                if let Some(wq) = seed.quiescent.as_deref() {
                    let _ = sim.quiescent_with_guess(p.tension, Some(wq));
                }
                sim.seed(seed);
            }
            match sim.solve_at_tension(p.speed, p.tension) {
                Ok(pt) => {
                    ev.ratios.push(Some(pt.mu_ratio));
                    ev.newton_iterations += pt.newton_iterations;
                    if let Some(st) = sim.state() {
                        let w = &mut self.warm[i];
                        w.push((alpha, beta, st.clone()));
                        if w.len() > WARM_STATES {
                            w.remove(0);
                        }
                    }
                }
                Err(e) => {
                    ev.ratios.push(None);
                    ev.failures += 1;
                    if let crate::physics::SolveError::NotConverged { iterations, .. } = e {
                        ev.newton_iterations += iterations;
                    }
                    sim.reset();
                }
            }
        }
        ev
    }
}

/// Warm start for (α, β) from a point's earlier solutions (most recent last): a secant
/// through two earlier solutions on a coordinate line through (α, β) (the same α, as down
/// a grid column or in a profile's inner minimisation, or the same β, as from one
/// profile point's coarse scan to the next): the one nearest to (α, β) on that line and
/// the next nearest, extrapolating at most 1.5 of their spacing or interpolating between
/// them; the line whose nearest solution is nearer wins, in (ln α, ln β). Without such a
/// pair, or when the nearest solution anywhere is nearer still, the solution at the
/// nearest (α, β) (the most recent on ties).
fn secant_seed(prev: &[(f64, f64, Continuation)], alpha: f64, beta: f64) -> Option<Continuation> {
    if prev.is_empty() {
        return None;
    }
    let distance = |a: f64, b: f64| (a / alpha).ln().powi(2) + (b / beta).ln().powi(2);
    let mut nearest = prev.len() - 1;
    for (k, (a, b, _)) in prev.iter().enumerate() {
        if distance(*a, *b) < distance(prev[nearest].0, prev[nearest].1) {
            nearest = k;
        }
    }
    // (distance of s1, indices and Lagrange weights of two or three solutions on the line).
    let mut line: Option<(f64, Vec<(usize, f64)>)> = None;
    for along_beta in [true, false] {
        let coord = |k: usize| if along_beta { prev[k].1 } else { prev[k].0 };
        let on: Vec<usize> = (0..prev.len())
            .filter(|&k| {
                if along_beta {
                    prev[k].0 == alpha
                } else {
                    prev[k].1 == beta
                }
            })
            .collect();
        let c = if along_beta { beta } else { alpha };
        let gap = |k: usize| (coord(k) / c).ln().abs();
        // Nearest on the line (the most recent on ties), then the nearest other value.
        let Some(&k1) = on.iter().rev().min_by(|&&x, &&y| gap(x).total_cmp(&gap(y))) else {
            continue;
        };
        let Some(&k0) = on
            .iter()
            .rev()
            .filter(|&&k| coord(k) != coord(k1))
            .min_by(|&&x, &&y| gap(x).total_cmp(&gap(y)))
        else {
            continue;
        };
        let t = (c - coord(k1)) / (coord(k1) - coord(k0));
        if !(-1.0..=1.5).contains(&t) {
            continue;
        }
        let (c1, c0) = (coord(k1), coord(k0));
        // A third value beyond k0 on the same side makes it quadratic when the target
        // lies within the span of the three or just outside it.
        let km = on
            .iter()
            .rev()
            .filter(|&&k| coord(k) != c1 && coord(k) != c0)
            .filter(|&&k| (coord(k) - c0).signum() == (c0 - c1).signum())
            .min_by(|&&x, &&y| gap(x).total_cmp(&gap(y)));
        let weights = match km {
            Some(&km) => {
                let cm = coord(km);
                let l = |a: f64, b: f64, e: f64| (c - b) * (c - e) / ((a - b) * (a - e));
                vec![
                    (k1, l(c1, c0, cm)),
                    (k0, l(c0, c1, cm)),
                    (km, l(cm, c1, c0)),
                ]
            }
            _ => vec![(k1, 1.0 + t), (k0, -t)],
        };
        let d = distance(prev[k1].0, prev[k1].1);
        if line.as_ref().is_none_or(|l| d < l.0) {
            line = Some((d, weights));
        }
    }
    let Some((d1, weights)) = line else {
        return Some(prev[nearest].2.clone());
    };
    if distance(prev[nearest].0, prev[nearest].1) < d1 {
        return Some(prev[nearest].2.clone());
    }
    let s1 = &prev[weights[0].0].2;
    let mut seed = s1.clone();
    let combine = |get: &dyn Fn(&Continuation) -> Option<&Vec<f64>>| -> Option<Vec<f64>> {
        let parts: Option<Vec<(&Vec<f64>, f64)>> = weights
            .iter()
            .map(|&(k, w)| get(&prev[k].2).map(|v| (v, w)))
            .collect();
        let parts = parts?;
        let mut out = vec![0.0; parts[0].0.len()];
        for (v, w) in parts {
            for (o, x) in out.iter_mut().zip(v) {
                *o += w * x;
            }
        }
        Some(out)
    };
    if let Some(x) = combine(&|s| Some(&s.x)) {
        seed.x = x;
    }
    // Extrapolate the quiescent state alongside, so the solver shifts the seed by the true
    // change of w_q and the coupled part u follows the secant.
    if let Some(q) = combine(&|s| s.quiescent.as_ref()) {
        seed.quiescent = Some(q);
    }
    // Pressures (odd entries) must stay positive.
    if seed.x.iter().skip(1).step_by(2).any(|&p| p <= 0.0) {
        seed.x.clone_from(&s1.x);
        seed.quiescent.clone_from(&s1.quiescent);
    }
    Some(seed)
}

/// The work unit: every point of `problem` for one α and each β in order.
pub fn evaluate_column(problem: &WebProblem, alpha: f64, betas: &[f64]) -> Vec<Evaluation> {
    let mut e = Evaluator::new(problem);
    betas.iter().map(|&b| e.eval(alpha, b)).collect()
}

/// A work unit along a path of (α, β): each evaluation warm-started from the earlier ones.
pub fn evaluate_path(problem: &WebProblem, path: &[(f64, f64)]) -> Vec<Evaluation> {
    let mut e = Evaluator::new(problem).with_step_tolerance(FIT_STEP_TOLERANCE);
    path.iter().map(|&(a, b)| e.eval(a, b)).collect()
}

/// n points evenly over [lo, hi].
pub fn linspace(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if n == 1 {
        return vec![lo];
    }
    (0..n)
        .map(|k| lo + (hi - lo) * k as f64 / (n - 1) as f64)
        .collect()
}

/// The second sweep: `n` points spaced 2·step/(n − 1) covering one first-sweep step
/// either side of `centre`, shifted so that `centre` is a grid point and the grid stays
/// inside [lo, hi].
pub fn refined_axis(centre: f64, step: f64, n: usize, lo: f64, hi: f64) -> Vec<f64> {
    let h = 2.0 * step / (n - 1) as f64;
    let below = (n - 1) / 2; // points below the centre when nothing clips
    let mut first = below.min(((centre - lo) / h + 1e-9).floor() as usize);
    let above_room = ((hi - centre) / h + 1e-9).floor() as usize;
    if n - 1 - first > above_room {
        first = (n - 1 - above_room).min(((centre - lo) / h + 1e-9).floor() as usize);
    }
    (0..n)
        .map(|k| centre + (k as f64 - first as f64) * h)
        .filter(|v| *v >= lo - 1e-12 && *v <= hi + 1e-12)
        .collect()
}

/// Index of the smallest ε² (first in order on ties).
pub fn argmin(values: &[Option<f64>]) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for (k, v) in values.iter().enumerate() {
        if let Some(v) = v {
            if best.is_none_or(|(_, b)| *v < b) {
                best = Some((k, *v));
            }
        }
    }
    best.map(|b| b.0)
}

/// Nelder–Mead minimisation in two dimensions (Lagarias et al. 1998 coefficients).
pub fn nelder_mead(
    f: &mut dyn FnMut([f64; 2]) -> Option<f64>,
    start: [f64; 2],
    scale: [f64; 2],
    max_evals: usize,
    xtol: [f64; 2],
) -> ([f64; 2], f64, usize) {
    let big = f64::MAX / 4.0;
    let mut eval = |x: [f64; 2], n: &mut usize| {
        *n += 1;
        f(x).unwrap_or(big)
    };
    let mut n = 0;
    let mut s = [
        start,
        [start[0] + scale[0], start[1]],
        [start[0], start[1] + scale[1]],
    ];
    let mut v = [eval(s[0], &mut n), eval(s[1], &mut n), eval(s[2], &mut n)];
    while n < max_evals {
        let mut idx = [0, 1, 2];
        idx.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
        s = [s[idx[0]], s[idx[1]], s[idx[2]]];
        v = [v[idx[0]], v[idx[1]], v[idx[2]]];
        let spread = (0..2).all(|d| {
            let (mn, mx) = s
                .iter()
                .fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p[d]), a.1.max(p[d])));
            mx - mn < xtol[d]
        });
        if spread {
            break;
        }
        let c = [(s[0][0] + s[1][0]) / 2.0, (s[0][1] + s[1][1]) / 2.0];
        let at = |t: f64| [c[0] + t * (s[2][0] - c[0]), c[1] + t * (s[2][1] - c[1])];
        let xr = at(-1.0);
        let fr = eval(xr, &mut n);
        if fr < v[0] {
            let xe = at(-2.0);
            let fe = eval(xe, &mut n);
            if fe < fr {
                s[2] = xe;
                v[2] = fe;
            } else {
                s[2] = xr;
                v[2] = fr;
            }
        } else if fr < v[1] {
            s[2] = xr;
            v[2] = fr;
        } else {
            let (xc, fc) = if fr < v[2] {
                let x = at(-0.5);
                (x, eval(x, &mut n))
            } else {
                let x = at(0.5);
                (x, eval(x, &mut n))
            };
            if fc < v[2].min(fr) {
                s[2] = xc;
                v[2] = fc;
            } else {
                for k in 1..3 {
                    s[k] = [(s[0][0] + s[k][0]) / 2.0, (s[0][1] + s[k][1]) / 2.0];
                    v[k] = eval(s[k], &mut n);
                }
            }
        }
    }
    let k = (0..3).min_by(|&a, &b| v[a].total_cmp(&v[b])).unwrap_or(0);
    (s[k], v[k], n)
}

/// A 95 % profile-likelihood interval from (parameter, χ²) points: the range where the
/// profile (minimum over the other parameter) stays within `delta` of its minimum,
/// interpolated linearly between evaluated values. Each end is None when the profile
/// has not risen by `delta` there within the searched range (parameter not determined).
pub fn profile_interval(points: &[(f64, f64)], delta: f64) -> (Option<f64>, Option<f64>, f64) {
    let mut by: Vec<(f64, f64)> = Vec::new();
    let mut sorted = points.to_vec();
    sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
    for (x, c) in sorted {
        match by.last_mut() {
            Some(l) if (l.0 - x).abs() <= 1e-12 * x.abs().max(1e-300) => l.1 = l.1.min(c),
            _ => by.push((x, c)),
        }
    }
    let Some(k) = (0..by.len()).min_by(|&a, &b| by[a].1.total_cmp(&by[b].1)) else {
        return (None, None, 0.0);
    };
    let limit = by[k].1 + delta;
    let cross = |a: (f64, f64), b: (f64, f64)| a.0 + (limit - a.1) / (b.1 - a.1) * (b.0 - a.0);
    let lo = (0..k)
        .rev()
        .find(|&j| by[j].1 > limit)
        .map(|j| cross(by[j], by[j + 1]));
    let hi = (k + 1..by.len())
        .find(|&j| by[j].1 > limit)
        .map(|j| cross(by[j - 1], by[j]));
    let rise = by.iter().map(|p| p.1).fold(f64::MIN, f64::max) - by[k].1;
    (lo, hi, rise)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refined_axis_contains_centre_and_stays_in_range() {
        let a = refined_axis(4e-6, 1e-6, 10, 1e-6, 10e-6);
        assert_eq!(a.len(), 10);
        assert!(a.iter().any(|v| (v - 4e-6).abs() < 1e-15));
        let b = refined_axis(5e3, 40e3 / 9.0, 10, 5e3, 45e3);
        assert_eq!(b.len(), 10);
        assert!((b[0] - 5e3).abs() < 1e-9 && b.iter().all(|v| *v <= 45e3 + 1e-9));
        let c = refined_axis(45e3, 40e3 / 9.0, 10, 5e3, 45e3);
        assert!((c[9] - 45e3).abs() < 1e-6, "{c:?}");
    }

    #[test]
    fn nelder_mead_finds_a_quadratic_minimum() {
        let mut f = |x: [f64; 2]| Some((x[0] - 1.5).powi(2) + 3.0 * (x[1] + 0.5).powi(2));
        let (x, v, _) = nelder_mead(&mut f, [0.0, 0.0], [0.5, 0.5], 400, [1e-6, 1e-6]);
        assert!((x[0] - 1.5).abs() < 1e-5 && (x[1] + 0.5).abs() < 1e-5 && v < 1e-9);
    }

    #[test]
    fn profile_interval_of_a_parabola() {
        // χ² = (x − 2)²/0.25: Δχ² = 3.84 at x = 2 ± 0.98.
        let pts: Vec<(f64, f64)> = (0..81)
            .map(|k| {
                let x = k as f64 * 0.05;
                (x, (x - 2.0).powi(2) / 0.25)
            })
            .collect();
        let (lo, hi, _) = profile_interval(&pts, 3.84);
        assert!((lo.unwrap() - (2.0 - 0.98)).abs() < 0.01 && (hi.unwrap() - 2.98).abs() < 0.01);
        let flat: Vec<(f64, f64)> = (0..10).map(|k| (k as f64, 1.0 + 0.01 * k as f64)).collect();
        let (lo, hi, rise) = profile_interval(&flat, 3.84);
        assert!(lo.is_none() && hi.is_none() && rise < 3.84);
    }
}
