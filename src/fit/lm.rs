//! Bounded Levenberg–Marquardt least squares with finite-difference Jacobians (nalgebra).
//!
//! Minimises S(θ) = Σ r_i(θ)² for residuals r(θ) ∈ ℝᵐ (already divided by their standard
//! errors) over a box lo ≤ θ ≤ hi. Each iteration solves the damped normal equations
//! (JᵀJ + λ diag(JᵀJ)) δ = −Jᵀr (Marquardt's scaling, Nocedal & Wright §10.3) in the
//! parameters not held on a bound, projects the step onto the box and accepts it when S
//! falls; λ shrinks by 3 after a success and grows by 4 after a failure. A parameter on
//! its bound is held there while the descent direction −Jᵀr points out of the box (the
//! active set of a projected Newton method, Bertsekas 1982): projecting the step of
//! every parameter instead keeps the others' share of a move the held one cannot make,
//! and with correlated parameters (α and β against the β bound, `entry-tension` on the
//! designed null data) that crawled along the bound for 30–40 iterations. The Jacobian
//! is by forward differences with a step per parameter chosen by the caller: the solver
//! behind r converges to a residual far below the step's effect (measured in
//! `diagnose`), so forward differences of relative size 10⁻⁴ carry no visible noise.
//!
//! The residual function may fail (a solve that did not converge): a failed trial step
//! counts as a rise of S. Every run ends with a [`Termination`].

use nalgebra::{DMatrix, DVector};

/// Why the iteration stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Termination {
    /// Relative fall of S below `f_tol` over an accepted step.
    Converged,
    /// Every step component below `x_tol` of its scale, or every parameter held on its
    /// bound (the descent direction points out of the box in each).
    SmallStep,
    /// λ grew past 10¹⁰ without a successful step: at a (possibly bounded) minimum.
    Stalled,
    MaxIterations,
    /// The residual failed at the starting point.
    FailedStart,
}

/// Options of a run.
#[derive(Debug, Clone)]
pub struct LmOptions {
    pub max_iterations: usize,
    /// Forward-difference step per parameter (absolute, in the parameter's units).
    pub fd_step: Vec<f64>,
    pub f_tol: f64,
    /// Step tolerance per parameter (absolute).
    pub x_tol: Vec<f64>,
    pub lambda0: f64,
}

/// The outcome: the best point found, with its residuals and Jacobian.
#[derive(Debug, Clone)]
pub struct LmResult {
    pub theta: Vec<f64>,
    pub residuals: Vec<f64>,
    /// S = Σ r².
    pub cost: f64,
    /// Jacobian at `theta` (m × p); None when it could not be evaluated.
    pub jacobian: Option<DMatrix<f64>>,
    pub iterations: usize,
    /// Residual-function evaluations (each one vector of solves).
    pub evaluations: usize,
    pub termination: Termination,
}

impl LmResult {
    /// Covariance (JᵀJ)⁻¹ of the parameters (residuals in units of their standard error);
    /// None when JᵀJ is singular.
    pub fn covariance(&self) -> Option<DMatrix<f64>> {
        let j = self.jacobian.as_ref()?;
        (j.transpose() * j).try_inverse()
    }

    /// Leverages h_ii = [J (JᵀJ)⁻¹ Jᵀ]_ii of each residual.
    pub fn leverages(&self) -> Option<Vec<f64>> {
        let j = self.jacobian.as_ref()?;
        let c = self.covariance()?;
        Some(
            (0..j.nrows())
                .map(|i| {
                    let row = j.row(i);
                    (row * &c * row.transpose())[(0, 0)]
                })
                .collect(),
        )
    }
}

fn cost(r: &[f64]) -> f64 {
    r.iter().map(|v| v * v).sum()
}

/// Forward-difference Jacobian at `theta` with residuals `r0`; a parameter at its upper
/// bound is differenced backwards.
pub fn fd_jacobian(
    f: &mut dyn FnMut(&[f64]) -> Option<Vec<f64>>,
    theta: &[f64],
    r0: &[f64],
    step: &[f64],
    hi: &[f64],
    evals: &mut usize,
) -> Option<DMatrix<f64>> {
    let (m, p) = (r0.len(), theta.len());
    let mut j = DMatrix::zeros(m, p);
    for k in 0..p {
        let mut t = theta.to_vec();
        let h = if t[k] + step[k] > hi[k] {
            -step[k]
        } else {
            step[k]
        };
        t[k] += h;
        *evals += 1;
        let r = f(&t)?;
        for i in 0..m {
            j[(i, k)] = (r[i] - r0[i]) / h;
        }
    }
    Some(j)
}

/// Minimise Σ r(θ)² over lo ≤ θ ≤ hi from `start`.
pub fn minimise(
    f: &mut dyn FnMut(&[f64]) -> Option<Vec<f64>>,
    start: &[f64],
    lo: &[f64],
    hi: &[f64],
    opts: &LmOptions,
) -> LmResult {
    let p = start.len();
    let clamp = |t: &mut [f64]| {
        for k in 0..p {
            t[k] = t[k].clamp(lo[k], hi[k]);
        }
    };
    let mut theta = start.to_vec();
    clamp(&mut theta);
    let mut evals = 1;
    let Some(mut r) = f(&theta) else {
        return LmResult {
            theta,
            residuals: Vec::new(),
            cost: f64::INFINITY,
            jacobian: None,
            iterations: 0,
            evaluations: evals,
            termination: Termination::FailedStart,
        };
    };
    let mut s = cost(&r);
    let mut lambda = opts.lambda0;
    let mut jac = fd_jacobian(f, &theta, &r, &opts.fd_step, hi, &mut evals);
    let mut termination = Termination::MaxIterations;
    let mut iterations = 0;
    'outer: while iterations < opts.max_iterations {
        iterations += 1;
        let Some(j) = jac.as_ref() else {
            termination = Termination::Stalled;
            break;
        };
        let jt = j.transpose();
        let a = &jt * j;
        let g = &jt * DVector::from_column_slice(&r);
        // A parameter on a bound that the descent direction −g pushes outward is held
        // there: the step is solved in the others alone. (Clamping the full step instead
        // keeps the part of the others' step that only made sense together with the
        // held parameter's move, and crawls along the bound.)
        let free: Vec<usize> = (0..p)
            .filter(|&k| !((theta[k] <= lo[k] && g[k] > 0.0) || (theta[k] >= hi[k] && g[k] < 0.0)))
            .collect();
        if free.is_empty() {
            termination = Termination::SmallStep;
            break;
        }
        let nf = free.len();
        let a = DMatrix::from_fn(nf, nf, |x, y| a[(free[x], free[y])]);
        let g = DVector::from_iterator(nf, free.iter().map(|&k| g[k]));
        loop {
            let mut damped = a.clone();
            for k in 0..nf {
                damped[(k, k)] += lambda * a[(k, k)].max(1e-12);
            }
            let Some(step) = damped.lu().solve(&(-&g)) else {
                lambda *= 4.0;
                if lambda > 1e10 {
                    termination = Termination::Stalled;
                    break 'outer;
                }
                continue;
            };
            let mut delta = vec![0.0; p];
            for (x, &k) in free.iter().enumerate() {
                delta[k] = step[x];
            }
            let mut trial: Vec<f64> = (0..p).map(|k| theta[k] + delta[k]).collect();
            clamp(&mut trial);
            let moved: Vec<f64> = (0..p).map(|k| trial[k] - theta[k]).collect();
            if moved.iter().zip(&opts.x_tol).all(|(d, tol)| d.abs() < *tol) {
                termination = Termination::SmallStep;
                break 'outer;
            }
            evals += 1;
            let rt = f(&trial);
            let st = rt.as_deref().map_or(f64::INFINITY, cost);
            if st < s {
                let fall = (s - st) / s.max(1e-300);
                theta = trial;
                r = rt.expect("finite cost implies a residual");
                s = st;
                lambda = (lambda / 3.0).max(1e-9);
                jac = fd_jacobian(f, &theta, &r, &opts.fd_step, hi, &mut evals);
                if fall < opts.f_tol {
                    termination = Termination::Converged;
                    break 'outer;
                }
                break;
            }
            lambda *= 4.0;
            if lambda > 1e10 {
                termination = Termination::Stalled;
                break 'outer;
            }
        }
    }
    LmResult {
        theta,
        residuals: r,
        cost: s,
        jacobian: jac,
        iterations,
        evaluations: evals,
        termination,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn opts(p: usize) -> LmOptions {
        LmOptions {
            max_iterations: 100,
            fd_step: vec![1e-7; p],
            f_tol: 1e-14,
            x_tol: vec![1e-12; p],
            lambda0: 1e-3,
        }
    }

    #[test]
    fn recovers_an_exponential_decay_and_its_covariance() {
        // y = a e^{−b t} exactly at (a, b) = (2, 0.7), σ = 0.01: the fit returns them and
        // the covariance equals (JᵀJ)⁻¹ of the analytic Jacobian.
        let t: Vec<f64> = (0..12).map(|k| k as f64 * 0.4).collect();
        let sigma = 0.01;
        let y: Vec<f64> = t.iter().map(|t| 2.0 * (-0.7 * t).exp()).collect();
        let mut f = |th: &[f64]| {
            Some(
                t.iter()
                    .zip(&y)
                    .map(|(t, y)| (th[0] * (-th[1] * t).exp() - y) / sigma)
                    .collect(),
            )
        };
        let r = minimise(&mut f, &[1.0, 0.2], &[0.0, 0.0], &[10.0, 5.0], &opts(2));
        assert!((r.theta[0] - 2.0).abs() < 1e-6 && (r.theta[1] - 0.7).abs() < 1e-6);
        let mut ja = DMatrix::zeros(t.len(), 2);
        for (i, t) in t.iter().enumerate() {
            ja[(i, 0)] = (-0.7 * t).exp() / sigma;
            ja[(i, 1)] = -2.0 * t * (-0.7 * t).exp() / sigma;
        }
        let ca = (ja.transpose() * &ja).try_inverse().unwrap();
        let c = r.covariance().unwrap();
        for k in 0..4 {
            assert!((c[k] - ca[k]).abs() < 1e-4 * ca[k].abs(), "{c} vs {ca}");
        }
        // Leverages of a p-parameter fit sum to p.
        let h: f64 = r.leverages().unwrap().iter().sum();
        assert!((h - 2.0).abs() < 1e-6);
    }

    #[test]
    fn stops_on_an_active_bound() {
        // min (θ − 3)² over θ ≤ 1: the answer is the bound.
        let mut f = |th: &[f64]| Some(vec![th[0] - 3.0]);
        let r = minimise(&mut f, &[0.0], &[-5.0], &[1.0], &opts(1));
        assert!((r.theta[0] - 1.0).abs() < 1e-12, "{:?}", r.theta);
        assert!((r.cost - 4.0).abs() < 1e-9);
    }

    #[test]
    fn a_correlated_parameter_on_its_bound_is_held_and_the_other_refitted_at_once() {
        // r = A θ − b with strongly correlated columns; the unconstrained minimum has
        // θ₂ > 1, so over θ₂ ≤ 1 the answer is θ₂ = 1 and θ₁ the one-parameter fit
        // a₁ᵀ(b − a₂)/a₁ᵀa₁. Clamping the joint step would keep θ₁'s share of the move
        // that θ₂ cannot make (here of the wrong sign) and crawl along the bound.
        let a = [[1.0, 0.9], [1.0, 1.1], [1.0, 1.0], [1.0, 0.95]];
        let b = [3.0, 3.4, 3.2, 3.1];
        let mut f = |th: &[f64]| {
            Some(
                a.iter()
                    .zip(&b)
                    .map(|(row, b)| row[0] * th[0] + row[1] * th[1] - b)
                    .collect(),
            )
        };
        let mut o = opts(2);
        o.max_iterations = 40;
        o.f_tol = 1e-12;
        o.x_tol = vec![1e-10; 2];
        let r = minimise(&mut f, &[0.0, 0.0], &[-10.0, -10.0], &[10.0, 1.0], &o);
        let num: f64 = a.iter().zip(&b).map(|(row, b)| row[0] * (b - row[1])).sum();
        let den: f64 = a.iter().map(|row| row[0] * row[0]).sum();
        assert_eq!(r.theta[1], 1.0);
        assert!((r.theta[0] - num / den).abs() < 1e-8, "{:?}", r.theta);
        assert!(r.iterations <= 6, "{} iterations", r.iterations);
    }

    #[test]
    fn failing_trial_points_count_as_a_rise() {
        // The residual fails for θ > 2; the minimum at 1.5 is still found.
        let mut f = |th: &[f64]| (th[0] <= 2.0).then(|| vec![th[0] - 1.5, 0.1 * th[0]]);
        let r = minimise(&mut f, &[0.0], &[-5.0], &[5.0], &opts(1));
        let exact = 1.5 / 1.01;
        assert!((r.theta[0] - exact).abs() < 1e-6, "{:?}", r.theta);
        let mut g = |_: &[f64]| None;
        assert_eq!(
            minimise(&mut g, &[0.0], &[-1.0], &[1.0], &opts(1)).termination,
            Termination::FailedStart
        );
    }
}
