//! Damped Newton iteration on a banded system, with its convergence policy kept apart.
//!
//! Damping is Deuflhard's natural-monotonicity test (Deuflhard, *Newton Methods for
//! Nonlinear Problems*, 2004, §3.3): a step λ·Δ is accepted when the simplified Newton
//! correction Δ̄ = −J(x)⁻¹F(x + λΔ), computed with the *same* factorisation, satisfies
//! ‖Δ̄‖ ≤ (1 − λ/4)‖Δ‖; otherwise λ is halved. Trial points that the problem declares
//! inadmissible (e.g. a non-positive absolute pressure) are halved away too.
//! Every solve returns a [`NewtonReport`]: status, iterations and final norms.

use super::banded::{BandMatrix, BandedError, FactorCounts};

/// A square nonlinear system F(x) = 0 whose Jacobian is banded.
pub trait BandedSystem {
    /// Number of unknowns.
    fn dim(&self) -> usize;
    /// (sub-diagonals, super-diagonals) of the Jacobian.
    fn bandwidths(&self) -> (usize, usize);
    /// F(x) into `r`; with `jac`, also the analytic Jacobian (the matrix arrives cleared).
    fn assemble(&self, x: &[f64], r: &mut [f64], jac: Option<&mut BandMatrix>);
    /// False when x lies outside the physical domain (the step is then shortened).
    fn admissible(&self, _x: &[f64]) -> bool {
        true
    }
    /// True when the Jacobian is symmetric (it is then factored by LDLᵀ).
    fn symmetric(&self) -> bool {
        false
    }
    /// True when `assemble` writes every band entry of every row; otherwise the matrix
    /// is cleared before each assembly and entries may be accumulated with `add`.
    fn writes_full_rows(&self) -> bool {
        false
    }
}

/// Tolerances and limits of the iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewtonOptions {
    /// Converged when the max-norm of the (scaled) Newton correction is below
    /// `step_tolerance · (1 + ‖x‖∞)`.
    pub step_tolerance: f64,
    pub max_iterations: usize,
    /// Smallest damping factor tried before the step is declared failed.
    pub min_damping: f64,
    /// When a full step and its simplified correction are both below this (scaled:
    /// 10⁻⁴ µm, 10⁻⁴ Patm ≈ 10 Pa) but the ratio test fails, the iteration has reached
    /// the roundoff floor of the discrete operator (D/Δx⁴ grows as Δx⁻⁴ on fine grids):
    /// it stops with [`NewtonStatus::RoundoffLimited`].
    pub stagnation_tolerance: f64,
}

impl Default for NewtonOptions {
    fn default() -> Self {
        Self {
            step_tolerance: 1e-6,
            max_iterations: 30,
            min_damping: 1.0 / 1024.0,
            stagnation_tolerance: 1e-4,
        }
    }
}

/// Why the iteration stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NewtonStatus {
    Converged,
    /// Converged to working precision: the correction stagnated below
    /// `stagnation_tolerance` at the roundoff floor.
    RoundoffLimited,
    /// The iteration limit was reached.
    MaxIterations,
    /// No damping factor ≥ `min_damping` gave an acceptable step.
    DampingFailed,
    /// The Jacobian had a zero pivot.
    SingularJacobian,
    /// The residual at the starting point was not finite.
    NonFiniteResidual,
}

/// Outcome of one Newton solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewtonReport {
    pub status: NewtonStatus,
    pub iterations: usize,
    /// Max-norm of the scaled residual at the last evaluated iterate.
    pub residual_norm: f64,
    /// Max-norm of the last Newton correction.
    pub step_norm: f64,
}

impl NewtonReport {
    pub fn converged(&self) -> bool {
        matches!(
            self.status,
            NewtonStatus::Converged | NewtonStatus::RoundoffLimited
        )
    }
}

/// Reusable work arrays, so repeated solves of one size do not allocate.
#[derive(Debug, Clone)]
pub struct NewtonWorkspace {
    jac: BandMatrix,
    /// Jacobian assembled at the trial point; becomes `jac` when the step is accepted.
    jac_trial: BandMatrix,
    r: Vec<f64>,
    r_trial: Vec<f64>,
    dx: Vec<f64>,
    dbar: Vec<f64>,
    trial: Vec<f64>,
}

impl NewtonWorkspace {
    pub fn new(n: usize, kl: usize, ku: usize) -> Self {
        Self::with_matrix(BandMatrix::zeros(n, kl, ku))
    }

    /// Work arrays for a symmetric system of half-bandwidth `k` (LDLᵀ).
    pub fn new_symmetric(n: usize, k: usize) -> Self {
        Self::with_matrix(BandMatrix::zeros_symmetric(n, k))
    }

    /// Work arrays shaped for `sys` (symmetric storage when it declares symmetry).
    pub fn for_system<S: BandedSystem>(sys: &S) -> Self {
        let (kl, ku) = sys.bandwidths();
        if sys.symmetric() && kl == ku {
            Self::with_matrix(BandMatrix::zeros_symmetric(sys.dim(), kl))
        } else {
            Self::new(sys.dim(), kl, ku)
        }
    }

    fn with_matrix(m: BandMatrix) -> Self {
        let n = m.order();
        Self {
            jac: m.clone(),
            jac_trial: m,
            r: vec![0.0; n],
            r_trial: vec![0.0; n],
            dx: vec![0.0; n],
            dbar: vec![0.0; n],
            trial: vec![0.0; n],
        }
    }

    fn fits<S: BandedSystem>(&self, sys: &S) -> bool {
        self.jac.order() == sys.dim()
            && self.jac.bandwidths() == sys.bandwidths()
            && self.jac.is_symmetric() == sys.symmetric()
    }

    /// Factorisations done with these work arrays, by kind.
    pub fn factor_counts(&self) -> FactorCounts {
        let (a, b) = (self.jac.counts, self.jac_trial.counts);
        FactorCounts {
            unpivoted: a.unpivoted + b.unpivoted,
            ldlt: a.ldlt + b.ldlt,
            pivoted_fallbacks: a.pivoted_fallbacks + b.pivoted_fallbacks,
            pivoted: a.pivoted + b.pivoted,
        }
    }

    /// Use only the partially pivoted LU (benchmarks and tests of the fallback).
    pub fn force_pivoting(&mut self, on: bool) {
        self.jac.force_pivoting = on;
        self.jac_trial.force_pivoting = on;
    }
}

/// Newton corrections at most this many step tolerances long have their trial point
/// assembled without the Jacobian. Measured over the fits (`cargo bench --bench fit`,
/// part (a)) of webs 1, 5 and 8, 11 700 trial points: of the corrections whose trial
/// point ended the solve, 97.5 % were below 2⁷ tolerances; of those followed by a
/// further iteration, 92 % were above.
pub const LAZY_JACOBIAN_STEP: f64 = 128.0;

/// Max-norm; NaN when any entry is NaN (`f64::max` would skip it and hide a broken
/// residual).
/// Four running maxima (`if a > m` is one `maxpd` lane; a NaN never wins it and is
/// flagged apart): the maximum is exact in any order, and the loop is not one chain of
/// dependent compares.
fn max_norm(v: &[f64]) -> f64 {
    let (mut m, mut nan) = ([0.0f64; 4], false);
    let chunks = v.chunks_exact(4);
    let rest = chunks.remainder();
    for c in chunks {
        for k in 0..4 {
            let a = c[k].abs();
            m[k] = if a > m[k] { a } else { m[k] };
            nan |= a.is_nan();
        }
    }
    for (k, a) in rest.iter().enumerate() {
        let a = a.abs();
        m[k] = if a > m[k] { a } else { m[k] };
        nan |= a.is_nan();
    }
    if nan {
        f64::NAN
    } else {
        m[0].max(m[1]).max(m[2].max(m[3]))
    }
}

/// A Newton step to be damped: its norm, the tolerance, whether its trial points skip
/// the Jacobian, and the first damping factor to try.
#[derive(Clone, Copy)]
struct Step {
    ndx: f64,
    tol: f64,
    lazy: bool,
    lambda: f64,
}

/// How the damping of one step ended.
enum Damped {
    /// The trial point `ws.trial` passed the natural monotonicity test: its residual
    /// norm, its simplified correction's norm and the factor taken.
    Accepted { rn: f64, nbar: f64, lambda: f64 },
    /// Step and correction both below the stagnation tolerance at the full step: the
    /// iterate is at roundoff (the answer is `ws.trial + ws.dbar`).
    Roundoff { rn: f64, nbar: f64 },
    /// The factor fell below the minimum.
    Failed,
}

/// Halve the factor along `ws.dx` from `step.lambda` until the trial point's simplified
/// correction (solved with the current factorisation) is smaller than the step
/// (Deuflhard's natural monotonicity test). Leaves the trial point, its residual and (when
/// not lazy) its Jacobian in `ws`.
fn damped_step<S: BandedSystem>(
    sys: &S,
    x: &[f64],
    opts: &NewtonOptions,
    ws: &mut NewtonWorkspace,
    step: Step,
) -> Damped {
    let n = sys.dim();
    let full_rows = sys.writes_full_rows();
    let Step {
        ndx,
        tol,
        lazy,
        mut lambda,
    } = step;
    loop {
        if lambda < opts.min_damping {
            return Damped::Failed;
        }
        for i in 0..n {
            ws.trial[i] = x[i] + lambda * ws.dx[i];
        }
        if !sys.admissible(&ws.trial) {
            lambda *= 0.5;
            continue;
        }
        if lazy {
            sys.assemble(&ws.trial, &mut ws.r_trial, None);
        } else {
            if !full_rows {
                ws.jac_trial.clear();
            }
            sys.assemble(&ws.trial, &mut ws.r_trial, Some(&mut ws.jac_trial));
        }
        let rn = max_norm(&ws.r_trial);
        if !rn.is_finite() {
            lambda *= 0.5;
            continue;
        }
        for (d, r) in ws.dbar.iter_mut().zip(&ws.r_trial) {
            *d = -*r;
        }
        ws.jac.solve_in_place(&mut ws.dbar);
        let nbar = max_norm(&ws.dbar);
        // Below tolerance the ratio test only sees roundoff: accept.
        if nbar.is_finite() && (nbar <= (1.0 - 0.25 * lambda) * ndx || nbar <= tol) {
            return Damped::Accepted { rn, nbar, lambda };
        }
        if lambda == 1.0 && ndx <= opts.stagnation_tolerance && nbar <= opts.stagnation_tolerance {
            return Damped::Roundoff { rn, nbar };
        }
        lambda *= 0.5;
    }
}

/// Solve `sys` from the starting point `x` (overwritten with the last iterate).
pub fn solve<S: BandedSystem>(
    sys: &S,
    x: &mut [f64],
    opts: &NewtonOptions,
    ws: &mut NewtonWorkspace,
) -> NewtonReport {
    if !ws.fits(sys) {
        let force = ws.jac.force_pivoting;
        *ws = NewtonWorkspace::for_system(sys);
        ws.force_pivoting(force);
    }
    let full_rows = sys.writes_full_rows();
    let n = sys.dim();
    let mut report = NewtonReport {
        status: NewtonStatus::MaxIterations,
        iterations: 0,
        residual_norm: f64::INFINITY,
        step_norm: f64::INFINITY,
    };
    let mut lambda_prev: f64 = 1.0;
    // The trial point of an accepted step is assembled with its Jacobian, which the next
    // iteration then reuses: one assembly per iteration instead of two.
    if !full_rows {
        ws.jac.clear();
    }
    sys.assemble(x, &mut ws.r, Some(&mut ws.jac));
    // ‖F(x)‖ of the current iterate: an accepted trial point's norm is carried over.
    let mut residual_norm = max_norm(&ws.r);
    for it in 0..opts.max_iterations {
        report.iterations = it + 1;
        report.residual_norm = residual_norm;
        if !report.residual_norm.is_finite() {
            report.status = NewtonStatus::NonFiniteResidual;
            return report;
        }
        // On a rejected unpivoted factorisation the Jacobian is assembled again (same x)
        // for the pivoted LU, instead of copying every matrix before factoring.
        let refill = |m: &mut BandMatrix| {
            if !full_rows {
                m.clear();
            }
            sys.assemble(x, &mut ws.r, Some(m))
        };
        if let Err(BandedError::Singular { .. }) = ws.jac.factor_with_refill(refill) {
            report.status = NewtonStatus::SingularJacobian;
            return report;
        }
        for i in 0..n {
            ws.dx[i] = -ws.r[i];
        }
        ws.jac.solve_in_place(&mut ws.dx);
        let ndx = max_norm(&ws.dx);
        report.step_norm = ndx;
        if !ndx.is_finite() {
            report.status = NewtonStatus::SingularJacobian;
            return report;
        }
        let tol = opts.step_tolerance * (1.0 + max_norm(x));
        if ndx <= tol {
            for i in 0..n {
                x[i] += ws.dx[i];
            }
            report.status = NewtonStatus::Converged;
            return report;
        }
        // A step this close to the tolerance is almost always the last: its trial point
        // is assembled without the Jacobian, which is assembled only if the iteration
        // goes on (the iterates are the same either way; only the cost differs).
        let lazy = ndx <= LAZY_JACOBIAN_STEP * tol;
        // Damping: start from a cautious guess after a damped step, full step otherwise.
        let step = Step {
            ndx,
            tol,
            lazy,
            lambda: (2.0 * lambda_prev).min(1.0),
        };
        let (nbar, lambda) = match damped_step(sys, x, opts, ws, step) {
            Damped::Accepted { rn, nbar, lambda } => {
                report.residual_norm = rn;
                (nbar, lambda)
            }
            Damped::Roundoff { rn, nbar } => {
                for i in 0..n {
                    x[i] = ws.trial[i] + ws.dbar[i];
                }
                report.residual_norm = rn;
                report.step_norm = nbar;
                report.status = NewtonStatus::RoundoffLimited;
                return report;
            }
            Damped::Failed => {
                report.status = NewtonStatus::DampingFailed;
                return report;
            }
        };
        x.copy_from_slice(&ws.trial);
        std::mem::swap(&mut ws.r, &mut ws.r_trial);
        std::mem::swap(&mut ws.jac, &mut ws.jac_trial);
        residual_norm = report.residual_norm;
        lambda_prev = lambda;
        // A full step whose simplified correction is already tiny: take it and stop.
        if lambda == 1.0 && nbar <= tol {
            for i in 0..n {
                x[i] += ws.dbar[i];
            }
            report.step_norm = nbar;
            report.status = NewtonStatus::Converged;
            return report;
        }
        if lazy {
            // Same x, so the same residual: `assemble` computes F identically with or
            // without the Jacobian.
            if !full_rows {
                ws.jac.clear();
            }
            sys.assemble(x, &mut ws.r, Some(&mut ws.jac));
        }
    }
    report
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Discretised Bratu problem −u'' = e^u on (0,1), u(0)=u(1)=0: a classic with a
    /// known solution branch (u(1/2) ≈ 0.140419 for the lower branch, λ = 1).
    struct Bratu {
        n: usize,
    }
    impl BandedSystem for Bratu {
        fn dim(&self) -> usize {
            self.n
        }
        fn bandwidths(&self) -> (usize, usize) {
            (1, 1)
        }
        fn assemble(&self, x: &[f64], r: &mut [f64], mut jac: Option<&mut BandMatrix>) {
            let h = 1.0 / (self.n + 1) as f64;
            for i in 0..self.n {
                let l = if i > 0 { x[i - 1] } else { 0.0 };
                let rr = if i + 1 < self.n { x[i + 1] } else { 0.0 };
                r[i] = (-l + 2.0 * x[i] - rr) / (h * h) - x[i].exp();
                if let Some(j) = jac.as_deref_mut() {
                    j.add(i, i, 2.0 / (h * h) - x[i].exp());
                    if i > 0 {
                        j.add(i, i - 1, -1.0 / (h * h));
                    }
                    if i + 1 < self.n {
                        j.add(i, i + 1, -1.0 / (h * h));
                    }
                }
            }
        }
    }

    #[test]
    fn max_norm_sees_nan() {
        assert!(max_norm(&[1.0, f64::NAN, 2.0]).is_nan());
        assert_eq!(max_norm(&[1.0, -3.0, 2.0]), 3.0);
        assert_eq!(max_norm(&[]), 0.0);
        // The largest entry, or a NaN, at every position of every length (in the
        // four-wide body and in the remainder).
        for n in 1..12 {
            for k in 0..n {
                let mut v: Vec<f64> = (0..n).map(|i| 0.5 + 0.01 * i as f64).collect();
                v[k] = -7.0;
                assert_eq!(max_norm(&v), 7.0, "n = {n}, k = {k}");
                v[k] = f64::NAN;
                assert!(max_norm(&v).is_nan(), "n = {n}, k = {k}");
                v[k] = f64::INFINITY;
                assert_eq!(max_norm(&v), f64::INFINITY, "n = {n}, k = {k}");
            }
        }
    }

    #[test]
    fn bratu_lower_branch() {
        let sys = Bratu { n: 199 };
        let mut x = vec![0.0; 199];
        let mut ws = NewtonWorkspace::new(199, 1, 1);
        let rep = solve(&sys, &mut x, &NewtonOptions::default(), &mut ws);
        assert!(rep.converged(), "{rep:?}");
        assert!(rep.iterations <= 8);
        // Exact: u(x) = −2 ln[cosh((x−½)θ/2)/cosh(θ/4)] with θ = 1.5171645990507543.
        let th: f64 = 1.517_164_599_050_754_3;
        let exact = -2.0 * (1.0 / (th / 4.0).cosh()).ln();
        assert!((x[99] - exact).abs() < 1e-5, "{} vs {exact}", x[99]);
    }
}
