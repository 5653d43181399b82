//! The decision rule's statistics: how much of each candidate's effect the baseline's own
//! refit cannot absorb, and how strongly the residuals point along it.
//!
//! **Frame.** At a web's baseline fit, r = (μd − μb)/se are the standardised residuals and
//! J the Jacobian of μb/se in the free contact parameters (those not on a bound). A
//! candidate changes the prediction by δ (standardised) at the same α, β; a refit of α, β
//! absorbs the part of δ in the column space of J, so what the data can see is
//! u = (I − P_J) δ, and the noncentrality of the most powerful test of the candidate
//! against the baseline is λ = Σ_webs ‖u‖² (Gallant 1975; the T-optimality criterion of
//! Atkinson & Fedorov 1975 maximises it). Its one-sided power at level a is Φ(√λ − z₁₋ₐ).
//!
//! **Statistics** (the likelihood-ratio Δχ² of the candidate against the baseline, with
//! α, β refitted to first order and the candidate's own parameter exactly on a ladder of
//! values): a vector u gives Δχ² = 2⟨u, r⟩ − ‖u‖² (a monotone function of the standardised
//! projection ⟨u, r⟩/‖u‖, the Neyman–Pearson test along u).
//! - [`Shape::Switch`] (no parameter: entry tension, side leakage, inertia, air
//!   temperature): one vector per web, the webs of the scope stacked: S = Σ_w (2⟨u_w, r_w⟩
//!   − ‖u_w‖²).
//! - [`Shape::Shared`] (one parameter for every web, e.g. the friction-load exponent): the
//!   best value of the ladder, S = max_j Σ_w (2⟨u_wj, r_w⟩ − ‖u_wj‖²), and 0 (the baseline)
//!   where the family passes through it.
//! - [`Shape::PerWeb`] (a parameter per web, e.g. the permeability): each web's best,
//!   S_w = max(0, max_j (2⟨u_wj, r_w⟩ − ‖u_wj‖²)), combined over the webs of a scope both by
//!   their sum (an effect at every web) and by their maximum (an effect at one web), and
//!   the smaller of the two calibrated p-values is the candidate's statistic ([`SUM_WEIGHT`]).
//! - [`Shape::Linear`] (a free coefficient per web, the rival `free-mu0`): S_w = ‖P_U r_w‖².
//!
//! **Noise scale.** Every statistic is divided by s² = max(1, min over the baseline and the
//! candidates of χ²/dof after the candidate's effect is removed): 1 when the stated noise
//! explains the best model's residuals, larger when even the best leaves scatter beyond it
//! (an uncatalogued effect), so a candidate is not named for catching part of that.
//!
//! **Calibration.** The null distribution of every statistic is simulated jointly: r* =
//! (I − P_J) ε per web with ε standard normal, the same statistics and the same scale
//! computed from each draw. p-values are the fraction of draws at least as extreme
//! (B = [`DRAWS`]), and the family-wise correction over the candidates of a scope is
//! Westfall & Young's min-P step-down (1993), which, unlike Holm's, uses the correlation of
//! candidates that point in similar directions.
//!
//! **Separation.** Whether candidate A explains the data better than a rival B can by
//! chance: under B (r = B's fitted effect + s·(I − P_J) ε) the difference S_A − S_B is
//! simulated and compared with the observed one.
//!
//! **Power.** [`detection_power`] runs the same statistics, scale and adjustment on a
//! noise-free truth's residuals plus (I − P_J) ε: the power of the first step (the
//! candidate's adjusted p below the level) in the linear model the rule is built on,
//! beside the limits of `docs/power.md`.

use nalgebra::{DMatrix, DVector};
use statrs::distribution::{ChiSquared, ContinuousCDF, Normal};

use crate::rng::Rng;

/// Draws of the null simulation.
pub const DRAWS: usize = 8000;
/// Draws of a separation test.
pub const SEPARATION_DRAWS: usize = 4000;

/// How a p-value simulated with `draws` draws (Westfall–Young's: [`DRAWS`]; a
/// separation's: [`SEPARATION_DRAWS`]) relates to the truth: "≤" at the least value its
/// simulation can give, 1/(draws + 1), "=" above it.
pub fn simulated_p_relation(p: f64, draws: usize) -> &'static str {
    if p <= (1.0 + 1e-9) / (draws + 1) as f64 {
        "≤"
    } else {
        "="
    }
}

/// The baseline linearised at one web's fit.
#[derive(Debug, Clone)]
pub struct Frame {
    /// Standardised residuals (μd − μb)/se.
    pub r: DVector<f64>,
    /// Orthonormal basis of the columns of J of the free parameters.
    q: DMatrix<f64>,
}

impl Frame {
    /// From the fit's residuals (model − data)/se, its Jacobian (n × p, of the same
    /// residuals) and which parameters are free (not on a bound).
    pub fn new(model_minus_data: &[f64], jac: &DMatrix<f64>, free: &[bool]) -> Self {
        let n = model_minus_data.len();
        let r = DVector::from_iterator(n, model_minus_data.iter().map(|v| -v));
        let cols: Vec<usize> = (0..jac.ncols()).filter(|&k| free[k]).collect();
        let q = if cols.is_empty() || n == 0 {
            DMatrix::zeros(n, 0)
        } else {
            let j = DMatrix::from_fn(n, cols.len(), |i, k| jac[(i, cols[k])]);
            orthonormal_columns(&j)
        };
        Self { r, q }
    }

    /// Test points.
    pub fn points(&self) -> usize {
        self.r.len()
    }

    /// Rank of the free parameters' Jacobian.
    pub fn rank(&self) -> usize {
        self.q.ncols()
    }

    /// (I − P_J) v.
    pub fn residualise(&self, v: &[f64]) -> DVector<f64> {
        let v = DVector::from_column_slice(v);
        if self.q.ncols() == 0 {
            return v;
        }
        let c = self.q.transpose() * &v;
        v - &self.q * c
    }

    /// χ² of the residuals.
    pub fn chi2(&self) -> f64 {
        self.r.norm_squared()
    }

    /// ‖(I − P_J) e‖² = ‖e‖² − ‖Qᵀe‖².
    fn residual_norm2(&self, e: &[f64]) -> f64 {
        let total: f64 = e.iter().map(|x| x * x).sum();
        let proj: f64 = (0..self.q.ncols())
            .map(|k| {
                let c: f64 = self.q.column(k).iter().zip(e).map(|(a, b)| a * b).sum();
                c * c
            })
            .sum();
        total - proj
    }
}

/// An orthonormal basis of the column space of `a` (thin SVD; singular values below
/// 10⁻⁹ of the largest dropped).
pub(crate) fn orthonormal_columns(a: &DMatrix<f64>) -> DMatrix<f64> {
    let svd = a.clone().svd(true, false);
    let Some(u) = svd.u else {
        return DMatrix::zeros(a.nrows(), 0);
    };
    let smax = svd.singular_values.iter().cloned().fold(0.0, f64::max);
    let keep: Vec<usize> = (0..svd.singular_values.len())
        .filter(|&k| smax > 0.0 && svd.singular_values[k] > 1e-9 * smax)
        .collect();
    DMatrix::from_fn(a.nrows(), keep.len(), |i, k| u[(i, keep[k])])
}

/// How a candidate's parameter enters its effect.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// No parameter: one effect vector per web.
    Switch,
    /// One parameter shared by the webs, on a ladder of values; `through_zero` when the
    /// family contains the baseline (its statistic is then at least 0).
    Shared { through_zero: bool },
    /// One parameter per web, on a ladder of values.
    PerWeb { through_zero: bool },
    /// A free linear coefficient per web along given directions.
    Linear,
}

/// A candidate's effects, residualised in each web's frame.
#[derive(Debug, Clone)]
pub struct Family {
    pub shape: Shape,
    /// Per web: one vector per ladder value (one for a switch; an orthonormal basis of the
    /// residualised directions for a linear family). None: not evaluated there.
    pub webs: Vec<Option<Vec<DVector<f64>>>>,
    /// Ladder length (1 for a switch, 0 for a linear family).
    pub ladder: usize,
}

impl Family {
    /// From raw standardised effect vectors δ (per web, per ladder value), residualised in
    /// each web's frame.
    pub fn new(shape: Shape, frames: &[Frame], raw: Vec<Option<Vec<Vec<f64>>>>) -> Self {
        let mut ladder = 0;
        let webs = raw
            .into_iter()
            .zip(frames)
            .map(|(v, f)| {
                let v = v?;
                let mut us: Vec<DVector<f64>> = v.iter().map(|d| f.residualise(d)).collect();
                if shape == Shape::Linear {
                    let n = f.points();
                    let m = DMatrix::from_fn(n, us.len(), |i, k| us[k][i]);
                    let q = orthonormal_columns(&m);
                    us = (0..q.ncols()).map(|k| q.column(k).into_owned()).collect();
                } else {
                    ladder = us.len();
                }
                Some(us)
            })
            .collect();
        Self {
            shape,
            webs,
            ladder,
        }
    }

    /// Add the candidate's own nonlinear fit as a member of the family: `fitted[w]` is
    /// (μ_candidate − μ_baseline)/se at the two full fits (each with its own α, β), so a
    /// large effect that the baseline's first-order refit absorbs badly is weighed at the
    /// linearisation point the candidate's own fit chose. A switch's single vector is
    /// replaced by it; a ladder gains it as one more value (shared: only where every web
    /// of the family has it). The null simulation then calibrates the statistic with this
    /// member in it.
    pub fn with_fitted(mut self, frames: &[Frame], fitted: &[Option<Vec<f64>>]) -> Self {
        let both =
            |webs: &[Option<Vec<DVector<f64>>>], w: usize| webs[w].is_some() && fitted[w].is_some();
        let extend = match self.shape {
            Shape::Linear => return self,
            Shape::Switch | Shape::PerWeb { .. } => true,
            // A shared value only where every web of the family has its fitted effect.
            Shape::Shared { .. } => {
                let n = self.webs.len();
                (0..n).all(|w| self.webs[w].is_none() || both(&self.webs, w))
                    && (0..n).any(|w| both(&self.webs, w))
            }
        };
        if !extend {
            return self;
        }
        for (w, (vs, d)) in self.webs.iter_mut().zip(fitted).enumerate() {
            if let (Some(vs), Some(d)) = (vs.as_mut(), d) {
                let u = frames[w].residualise(d);
                if self.shape == Shape::Switch {
                    *vs = vec![u];
                } else {
                    vs.push(u);
                }
            }
        }
        if matches!(self.shape, Shape::Shared { .. }) {
            self.ladder += 1;
        }
        self
    }

    /// A family with no webs (a placeholder while one is rebuilt).
    pub fn empty() -> Self {
        Self {
            shape: Shape::Switch,
            webs: Vec::new(),
            ladder: 0,
        }
    }

    /// Free parameters the family adds over the baseline at a scope.
    pub fn extra_parameters(&self, scope: &[usize]) -> usize {
        match self.shape {
            Shape::Switch => 0,
            Shape::Shared { .. } => 1,
            Shape::PerWeb { .. } => scope.iter().filter(|&&w| self.webs[w].is_some()).count(),
            Shape::Linear => scope
                .iter()
                .filter_map(|&w| self.webs[w].as_ref())
                .map(Vec::len)
                .sum(),
        }
    }

    /// Noncentrality of ladder value j at the scope: Σ_w ‖u_wj‖² (a switch: j = 0).
    pub fn lambda(&self, scope: &[usize], j: usize) -> f64 {
        scope
            .iter()
            .filter_map(|&w| self.webs[w].as_ref())
            .filter_map(|v| v.get(j))
            .map(|u| u.norm_squared())
            .sum()
    }

    /// The largest noncentrality over the ladder (a linear family: unbounded).
    pub fn lambda_max(&self, scope: &[usize]) -> f64 {
        if self.shape == Shape::Linear {
            return f64::INFINITY;
        }
        (0..self.ladder.max(1))
            .map(|j| self.lambda(scope, j))
            .fold(0.0, f64::max)
    }

    /// Rule 1: the design detects the family at its strongest with power ≥ ½ at the
    /// first step's critical value `z` (λ_max ≥ z²).
    pub fn testable(&self, scope: &[usize], z: f64) -> bool {
        self.evaluated(scope) && self.lambda_max(scope) >= z * z
    }

    /// Whether any web of the scope has the family's effects.
    pub fn evaluated(&self, scope: &[usize]) -> bool {
        scope.iter().any(|&w| self.webs[w].is_some())
    }
}

/// A family's statistic at a scope for given residuals: the sum over webs and, for per-web
/// families, the maximum; with the ladder index chosen (shared) or per web.
#[derive(Debug, Clone, PartialEq)]
pub struct Stat {
    pub sum: f64,
    pub max: Option<f64>,
    /// Shared: the chosen ladder index (None: the baseline itself).
    pub shared: Option<usize>,
    /// Per web: the chosen ladder index (None: the baseline).
    pub per_web: Vec<Option<usize>>,
}

fn llr(u: &DVector<f64>, r: &DVector<f64>) -> f64 {
    2.0 * u.dot(r) - u.norm_squared()
}

/// The statistic of `f` on residuals `r` (per web) at `scope` (unscaled Δχ²).
pub fn statistic(f: &Family, scope: &[usize], r: &[DVector<f64>]) -> Stat {
    let n = r.len();
    let mut per_web = vec![None; n];
    match f.shape {
        Shape::Switch => {
            let mut s = 0.0;
            for &w in scope {
                if let Some(v) = &f.webs[w] {
                    s += llr(&v[0], &r[w]);
                    per_web[w] = Some(0);
                }
            }
            Stat {
                sum: s,
                max: None,
                shared: Some(0),
                per_web,
            }
        }
        Shape::Shared { through_zero } => {
            let mut best = if through_zero {
                (0.0, None)
            } else {
                (f64::NEG_INFINITY, None)
            };
            for j in 0..f.ladder {
                let a: f64 = scope
                    .iter()
                    .filter_map(|&w| f.webs[w].as_ref().map(|v| llr(&v[j], &r[w])))
                    .sum();
                if a > best.0 {
                    best = (a, Some(j));
                }
            }
            if best.1.is_some() {
                for &w in scope {
                    if f.webs[w].is_some() {
                        per_web[w] = best.1;
                    }
                }
            }
            Stat {
                sum: best.0,
                max: None,
                shared: best.1,
                per_web,
            }
        }
        Shape::PerWeb { through_zero } => {
            let (mut sum, mut max) = (0.0, f64::NEG_INFINITY);
            for &w in scope {
                let Some(v) = &f.webs[w] else { continue };
                let mut best = if through_zero {
                    (0.0, None)
                } else {
                    (f64::NEG_INFINITY, None)
                };
                for (j, u) in v.iter().enumerate() {
                    let a = llr(u, &r[w]);
                    if a > best.0 {
                        best = (a, Some(j));
                    }
                }
                per_web[w] = best.1;
                sum += best.0;
                max = max.max(best.0);
            }
            Stat {
                sum,
                max: (scope.len() > 1).then_some(max),
                shared: None,
                per_web,
            }
        }
        Shape::Linear => {
            let (mut sum, mut max) = (0.0, f64::NEG_INFINITY);
            for &w in scope {
                let Some(v) = &f.webs[w] else { continue };
                let a: f64 = v.iter().map(|q| q.dot(&r[w]).powi(2)).sum();
                sum += a;
                max = max.max(a);
            }
            Stat {
                sum,
                max: (scope.len() > 1).then_some(max),
                shared: None,
                per_web,
            }
        }
    }
}

/// The effect vector a family fitted at each web of the scope (zero where it chose the
/// baseline), given residuals `r`.
pub fn fitted_effect(f: &Family, scope: &[usize], r: &[DVector<f64>]) -> Vec<DVector<f64>> {
    let st = statistic(f, scope, r);
    (0..r.len())
        .map(|w| {
            let zero = DVector::zeros(r[w].len());
            if !scope.contains(&w) {
                return zero;
            }
            let Some(v) = &f.webs[w] else { return zero };
            match f.shape {
                Shape::Linear => v.iter().fold(zero, |acc, q| acc + q * q.dot(&r[w])),
                _ => st.per_web[w].map_or(zero, |j| v[j].clone()),
            }
        })
        .collect()
}

/// Scale s² of a scope: max(1, min over the baseline and the families of χ²/dof with the
/// family's fitted effect removed), over fits that keep at least 3 degrees of freedom.
fn scale2(chi2_base: f64, dof_base: usize, removed: &[(f64, usize)]) -> f64 {
    let mut best = f64::INFINITY;
    if dof_base >= 3 {
        best = chi2_base / dof_base as f64;
    }
    for &(s, k) in removed {
        if dof_base >= k + 3 {
            best = best.min((chi2_base - s.max(0.0)) / (dof_base - k) as f64);
        }
    }
    if best.is_finite() {
        best.max(1.0)
    } else {
        1.0
    }
}

/// ⟨u, v_w⟩ for every vector u of `f` at every web of the scope.
fn shifts(f: &Family, scope: &[usize], v: &[DVector<f64>]) -> Vec<Vec<f64>> {
    (0..v.len())
        .map(|w| match (&f.webs[w], scope.contains(&w)) {
            (Some(us), true) => us.iter().map(|u| u.dot(&v[w])).collect(),
            _ => Vec::new(),
        })
        .collect()
}

fn dot(u: &DVector<f64>, e: &[f64]) -> f64 {
    u.as_slice().iter().zip(e).map(|(a, b)| a * b).sum()
}

/// [`statistic`]'s (sum, max) for residuals r_w = shift_w + scale·ε_w seen through the
/// family's vectors (which are orthogonal to J): ⟨u, r⟩ = shift + scale ⟨u, ε⟩. No
/// allocation: the inner loop of the simulations.
fn draw_statistic(
    f: &Family,
    scope: &[usize],
    eps: &[Vec<f64>],
    shift: Option<&[Vec<f64>]>,
    scale: f64,
) -> (f64, Option<f64>) {
    let ur = |w: usize, j: usize, u: &DVector<f64>| {
        shift.map_or(0.0, |s| s[w][j]) + scale * dot(u, &eps[w])
    };
    match f.shape {
        Shape::Switch => {
            let mut s = 0.0;
            for &w in scope {
                if let Some(v) = &f.webs[w] {
                    s += 2.0 * ur(w, 0, &v[0]) - v[0].norm_squared();
                }
            }
            (s, None)
        }
        Shape::Shared { through_zero } => {
            let mut best = if through_zero { 0.0 } else { f64::NEG_INFINITY };
            for j in 0..f.ladder {
                let mut a = 0.0;
                for &w in scope {
                    if let Some(v) = &f.webs[w] {
                        a += 2.0 * ur(w, j, &v[j]) - v[j].norm_squared();
                    }
                }
                best = best.max(a);
            }
            (best, None)
        }
        Shape::PerWeb { through_zero } => {
            let (mut sum, mut max) = (0.0, f64::NEG_INFINITY);
            for &w in scope {
                let Some(v) = &f.webs[w] else { continue };
                let mut best = if through_zero { 0.0 } else { f64::NEG_INFINITY };
                for (j, u) in v.iter().enumerate() {
                    best = best.max(2.0 * ur(w, j, u) - u.norm_squared());
                }
                sum += best;
                max = max.max(best);
            }
            (sum, (scope.len() > 1).then_some(max))
        }
        Shape::Linear => {
            let (mut sum, mut max) = (0.0, f64::NEG_INFINITY);
            for &w in scope {
                let Some(v) = &f.webs[w] else { continue };
                let a: f64 = v.iter().enumerate().map(|(j, q)| ur(w, j, q).powi(2)).sum();
                sum += a;
                max = max.max(a);
            }
            (sum, (scope.len() > 1).then_some(max))
        }
    }
}

/// One candidate's evidence at a scope.
#[derive(Debug, Clone, PartialEq)]
pub struct Evidence {
    /// The candidate could be detected on this design at its strongest (power ≥ 1/2 at
    /// the family-wise first-step level): it is in the tested family.
    pub testable: bool,
    /// Largest noncentrality over the candidate's allowed range at this scope.
    pub lambda_max: f64,
    /// Observed statistic (Δχ² over s²; per-web families: the sum).
    pub statistic: f64,
    /// Per-web families: the maximum over webs (over s²).
    pub statistic_max: Option<f64>,
    /// Calibrated marginal p-value (None: not testable).
    pub p_value: Option<f64>,
    /// Westfall–Young adjusted p-value over the testable candidates of the scope.
    pub p_adjusted: Option<f64>,
    /// The fitted statistic's ladder choice.
    pub stat: Stat,
}

/// The evidence of every family at one scope.
#[derive(Debug, Clone, PartialEq)]
pub struct ScopeEvidence {
    pub candidates: Vec<Evidence>,
    /// s of the noise scale.
    pub scale: f64,
    /// Baseline χ² and residual degrees of freedom at the scope.
    pub chi2: f64,
    pub dof: usize,
    /// Critical value z of the first step (Bonferroni over the testable candidates).
    pub first_step_z: f64,
}

/// Standard normal quantile.
pub fn z_quantile(p: f64) -> f64 {
    Normal::standard().inverse_cdf(p)
}

/// Standard normal distribution function.
pub fn phi(x: f64) -> f64 {
    Normal::standard().cdf(x)
}

/// Noncentrality at which a one-sided test at critical value `z` has power `power`.
pub fn lambda_for_power(power: f64, z: f64) -> f64 {
    (z_quantile(power) + z).powi(2)
}

/// Critical value z of the family-wise test's first step: Bonferroni over the tested
/// families.
pub fn first_step_z(tested: &[bool], level: f64) -> f64 {
    let m = tested.iter().filter(|t| **t).count().max(1);
    z_quantile(1.0 - level / m as f64)
}

/// Observed and simulated statistics of the families at a scope, tested at family-wise
/// level `level`; `tested[c]` marks the families in the family-wise test (the others,
/// such as rivals, get statistics only); `nonlinear[c]` is a family's full nonlinear fit
/// at the scope, (χ², parameters added), which enters the observed noise scale beside the
/// first-order removal (a large effect is removed better by the real fit). Deterministic
/// in `seed`.
pub fn analyse(
    frames: &[Frame],
    families: &[Family],
    tested: &[bool],
    nonlinear: &[Option<(f64, usize)>],
    scope: &[usize],
    level: f64,
    seed: u64,
) -> ScopeEvidence {
    let first_step_z = first_step_z(tested, level);
    let chi2: f64 = scope.iter().map(|&w| frames[w].chi2()).sum();
    let dof = scope_dof(frames, scope);
    let r_obs = residuals(frames);
    let stats_obs: Vec<Stat> = families
        .iter()
        .map(|f| statistic(f, scope, &r_obs))
        .collect();
    let removed = |st: &[Stat]| -> Vec<(f64, usize)> {
        st.iter()
            .zip(families)
            .filter(|(_, f)| f.evaluated(scope))
            .map(|(s, f)| (s.sum, f.extra_parameters(scope)))
            .collect()
    };
    let mut removed_obs = removed(&stats_obs);
    removed_obs.extend(nonlinear.iter().flatten().map(|&(c2, k)| (chi2 - c2, k)));
    let s2_obs = scale2(chi2, dof, &removed_obs);
    let testable = testable_families(families, tested, scope, first_step_z);
    let null = simulate_null(frames, families, &testable, scope, dof, seed);
    let cal = Calibration::new(&null, SUM_WEIGHT);
    let p_obs: Vec<Option<f64>> = (0..families.len())
        .map(|c| {
            cal.p(
                c,
                stats_obs[c].sum / s2_obs,
                stats_obs[c].max.map(|x| x / s2_obs),
            )
        })
        .collect();
    let p_draws = &cal.p_draws;
    let p_adj = westfall_young(&p_obs, p_draws);
    let candidates = families
        .iter()
        .enumerate()
        .map(|(c, f)| Evidence {
            testable: testable[c],
            lambda_max: f.lambda_max(scope),
            statistic: stats_obs[c].sum / s2_obs,
            statistic_max: stats_obs[c].max.map(|x| x / s2_obs),
            p_value: p_obs[c],
            p_adjusted: p_adj[c],
            stat: stats_obs[c].clone(),
        })
        .collect();
    ScopeEvidence {
        candidates,
        scale: s2_obs.sqrt(),
        chi2,
        dof,
        first_step_z,
    }
}

/// Every frame's baseline residuals r_w.
pub fn residuals(frames: &[Frame]) -> Vec<DVector<f64>> {
    frames.iter().map(|f| f.r.clone()).collect()
}

/// Rule 4's penalised statistic of a family: its Δχ²/s² less twice its parameters
/// (AIC), by which the rule chooses among the named families.
pub fn penalised(statistic: f64, extra_parameters: usize) -> f64 {
    statistic - 2.0 * extra_parameters as f64
}

/// Fills the scope's webs of `eps` with standard normal draws.
fn draw_noise(eps: &mut [Vec<f64>], scope: &[usize], rng: &mut Rng) {
    for &w in scope {
        for e in eps[w].iter_mut() {
            *e = rng.normal();
        }
    }
}

/// Weight of the sum in a per-web family's combination of its two tests: the statistic
/// is min(p_sum / w, p_max / (1 − w)), calibrated again (w = ½: the smaller p).
pub const SUM_WEIGHT: f64 = 0.5;

/// Residual degrees of freedom of a scope: each web's points less its free parameters.
fn scope_dof(frames: &[Frame], scope: &[usize]) -> usize {
    scope
        .iter()
        .map(|&w| frames[w].points().saturating_sub(frames[w].rank()))
        .sum()
}

/// Rule 1 over the families: tested and detectable at the first step.
fn testable_families(families: &[Family], tested: &[bool], scope: &[usize], z: f64) -> Vec<bool> {
    families
        .iter()
        .zip(tested)
        .map(|(f, t)| *t && f.testable(scope, z))
        .collect()
}

/// Every testable family's statistics (sum, max; over the scale s²) on null draws.
struct NullDraws {
    testable: Vec<bool>,
    sums: Vec<Vec<f64>>,
    maxs: Vec<Vec<f64>>,
}

/// Null draws: every family's statistics and the scale from r* = (I − P) ε. The effect
/// vectors are orthogonal to J, so ⟨u, r*⟩ = ⟨u, ε⟩ and only χ² needs the projection.
fn simulate_null(
    frames: &[Frame],
    families: &[Family],
    testable: &[bool],
    scope: &[usize],
    dof: usize,
    seed: u64,
) -> NullDraws {
    let mut rng = Rng::new(seed);
    let nf = families.len();
    let mut sums = vec![Vec::with_capacity(DRAWS); nf];
    let mut maxs = vec![Vec::with_capacity(DRAWS); nf];
    if testable.iter().any(|t| *t) {
        let mut eps: Vec<Vec<f64>> = frames.iter().map(|f| vec![0.0; f.points()]).collect();
        let mut st = vec![(0.0, None); nf];
        let mut rem = Vec::with_capacity(nf);
        for _ in 0..DRAWS {
            draw_noise(&mut eps, scope, &mut rng);
            let chi2_b: f64 = scope
                .iter()
                .map(|&w| frames[w].residual_norm2(&eps[w]))
                .sum();
            rem.clear();
            for c in 0..nf {
                if testable[c] {
                    st[c] = draw_statistic(&families[c], scope, &eps, None, 1.0);
                    rem.push((st[c].0, families[c].extra_parameters(scope)));
                }
            }
            let s2 = scale2(chi2_b, dof, &rem);
            for c in 0..nf {
                if testable[c] {
                    sums[c].push(st[c].0 / s2);
                    maxs[c].push(st[c].1.map_or(f64::NAN, |x: f64| x / s2));
                }
            }
        }
    }
    NullDraws {
        testable: testable.to_vec(),
        sums,
        maxs,
    }
}

/// The marginal p-values of the testable families, calibrated on the null draws: each
/// draw's own p (for Westfall–Young) and the tails an observation is read against.
struct Calibration {
    weight: f64,
    sum: Vec<Option<Tail>>,
    /// Per-web families: the maximum's tail and the combination's.
    max: Vec<Option<(Tail, LowerTail)>>,
    p_draws: Vec<Vec<f64>>,
}

impl Calibration {
    fn new(null: &NullDraws, weight: f64) -> Self {
        let nf = null.testable.len();
        let (mut sum, mut max) = (Vec::with_capacity(nf), Vec::with_capacity(nf));
        let mut p_draws = vec![Vec::new(); nf];
        for c in 0..nf {
            if !null.testable[c] {
                sum.push(None);
                max.push(None);
                continue;
            }
            let sum_tail = Tail::new(&null.sums[c]);
            let mut p_d: Vec<f64> = null.sums[c].iter().map(|&x| sum_tail.p_within(x)).collect();
            let mut comb = None;
            if null.maxs[c].iter().any(|x| !x.is_nan()) {
                let max_tail = Tail::new(&null.maxs[c]);
                let comb_d: Vec<f64> = p_d
                    .iter()
                    .zip(&null.maxs[c])
                    .map(|(&a, &x)| combine(a, max_tail.p_within(x), weight))
                    .collect();
                // Calibrate the combination: the fraction of draws at most as large.
                let lower = LowerTail::new(&comb_d);
                p_d = comb_d.iter().map(|&x| lower.p_within(x)).collect();
                comb = Some((max_tail, lower));
            }
            sum.push(Some(sum_tail));
            max.push(comb);
            p_draws[c] = p_d;
        }
        Self {
            weight,
            sum,
            max,
            p_draws,
        }
    }

    /// Family c's calibrated p of an observation (its sum and, per-web, maximum, over s²).
    fn p(&self, c: usize, obs_sum: f64, obs_max: Option<f64>) -> Option<f64> {
        let p_sum = self.sum[c].as_ref()?.p(obs_sum);
        Some(match (&self.max[c], obs_max) {
            (Some((max_tail, lower)), Some(m)) => {
                lower.p(combine(p_sum, max_tail.p(m), self.weight))
            }
            _ => p_sum,
        })
    }
}

/// A per-web family's combination of its sum's and its maximum's p-values.
fn combine(p_sum: f64, p_max: f64, weight: f64) -> f64 {
    (p_sum / weight).min(p_max / (1.0 - weight))
}

/// The power of the rule's test of family `target` at a scope, at family-wise level
/// `level`, in the linear model the statistics are built on: the residuals are the frames'
/// own (a noise-free truth's baseline residuals) plus (I − P) ε, ε standard normal, the
/// statistics, the scale and Westfall–Young's adjustment as [`analyse`] computes them
/// (first-order noise scale only). One power per sum weight of `combine` (the null draws
/// shared): what the decision's first step would find on data of this truth, and what a
/// different combination would; and the target's marginal p of every draw at the first
/// weight (sorted), the distribution an observed p of data of this truth is read against;
/// with `observed_noise` (per web, standardised), the target's p for that noise.
/// Deterministic in `seed`.
#[allow(clippy::too_many_arguments)]
pub fn detection_power(
    frames: &[Frame],
    families: &[Family],
    tested: &[bool],
    scope: &[usize],
    level: f64,
    target: usize,
    weights: &[f64],
    draws: usize,
    seed: u64,
    observed_noise: Option<&[Vec<f64>]>,
) -> FirstStep {
    let z = first_step_z(tested, level);
    let testable = testable_families(families, tested, scope, z);
    if !testable[target] {
        return FirstStep {
            power: vec![0.0; weights.len()],
            marginal_p: Vec::new(),
            observed_p: None,
        };
    }
    let truth = LinearTruth::new(frames, families, scope);
    let null = simulate_null(frames, families, &testable, scope, truth.dof, seed);
    let cals: Vec<Calibration> = weights
        .iter()
        .map(|&w| Calibration::new(&null, w))
        .collect();
    // Every family's marginal p per weight for residuals truth + (I − P) ε.
    let evaluate = |eps: &[Vec<f64>]| -> Vec<Vec<Option<f64>>> {
        let draw = truth.draw(eps);
        cals.iter().map(|cal| draw.p_values(cal)).collect()
    };
    let mut rng = Rng::new(seed ^ 0x0a17_0a17);
    let mut eps: Vec<Vec<f64>> = frames.iter().map(|f| vec![0.0; f.points()]).collect();
    let mut hits = vec![0usize; weights.len()];
    let mut marginal_p = Vec::with_capacity(draws);
    for _ in 0..draws {
        draw_noise(&mut eps, scope, &mut rng);
        let ps = evaluate(&eps);
        marginal_p.extend(ps[0][target]);
        for ((cal, p_obs), hit) in cals.iter().zip(&ps).zip(hits.iter_mut()) {
            if westfall_young(p_obs, &cal.p_draws)[target].is_some_and(|p| p < level) {
                *hit += 1;
            }
        }
    }
    marginal_p.sort_by(|a, b| a.total_cmp(b));
    FirstStep {
        power: hits
            .iter()
            .map(|&h| h as f64 / draws.max(1) as f64)
            .collect(),
        marginal_p,
        observed_p: observed_noise.and_then(|e| evaluate(e)[0][target]),
    }
}

/// What [`detection_power`] simulates.
#[derive(Debug, Clone, PartialEq)]
pub struct FirstStep {
    /// Per sum weight: the fraction of draws whose adjusted p is below the level.
    pub power: Vec<f64>,
    /// The target's marginal p of every draw (first weight), sorted.
    pub marginal_p: Vec<f64>,
    /// The target's marginal p (first weight) for a given noise: the truth's residuals
    /// plus (I − P) ε with ε a noisy dataset's own standardised noise, in the truth's
    /// frames (what that dataset would give if the model were linear).
    pub observed_p: Option<f64>,
}

impl FirstStep {
    /// Where an observed marginal p lies in the simulated ones: the mid-rank, the
    /// fraction of draws below it plus half of those equal (p-values pile up at the
    /// calibration's floor 1/(B + 1)); its mean over datasets of the truth is ½ where the
    /// linear model holds, above ½ where the data carry less of the effect than it says.
    pub fn rank_of(&self, p: f64) -> f64 {
        let below = self.marginal_p.partition_point(|x| *x < p);
        let equal = self.marginal_p.partition_point(|x| *x <= p) - below;
        (below as f64 + 0.5 * equal as f64) / self.marginal_p.len().max(1) as f64
    }
}

/// A noise-free truth's residuals in the frames (orthogonal to J) and every family's view
/// of them: the linear model the simulations of the rule's steps draw from, residuals
/// truth + (I − P) ε with ε standard normal.
struct LinearTruth<'a> {
    frames: &'a [Frame],
    families: &'a [Family],
    scope: &'a [usize],
    dof: usize,
    truth: Vec<DVector<f64>>,
    /// ⟨u, truth⟩ for every vector u of every family.
    shift: Vec<Vec<Vec<f64>>>,
}

/// One draw of a [`LinearTruth`].
struct LinearDraw {
    /// Every family's statistic (sum, max), unscaled.
    st: Vec<(f64, Option<f64>)>,
    /// The scope's χ² of the baseline.
    chi2: f64,
    /// The draw's noise scale s² (first-order removal, as the null draws compute it).
    s2: f64,
}

impl<'a> LinearTruth<'a> {
    fn new(frames: &'a [Frame], families: &'a [Family], scope: &'a [usize]) -> Self {
        let truth: Vec<DVector<f64>> = frames
            .iter()
            .map(|f| f.residualise(f.r.as_slice()))
            .collect();
        let shift = families.iter().map(|f| shifts(f, scope, &truth)).collect();
        Self {
            frames,
            families,
            scope,
            dof: scope_dof(frames, scope),
            truth,
            shift,
        }
    }

    fn draw(&self, eps: &[Vec<f64>]) -> LinearDraw {
        let chi2: f64 = self
            .scope
            .iter()
            .map(|&w| {
                self.truth[w].norm_squared()
                    + 2.0 * dot(&self.truth[w], &eps[w])
                    + self.frames[w].residual_norm2(&eps[w])
            })
            .sum();
        let st: Vec<(f64, Option<f64>)> = self
            .families
            .iter()
            .zip(&self.shift)
            .map(|(f, s)| draw_statistic(f, self.scope, eps, Some(s), 1.0))
            .collect();
        let rem: Vec<(f64, usize)> = self
            .families
            .iter()
            .zip(&st)
            .filter(|(f, _)| f.evaluated(self.scope))
            .map(|(f, s)| (s.0, f.extra_parameters(self.scope)))
            .collect();
        let s2 = scale2(chi2, self.dof, &rem);
        LinearDraw { st, chi2, s2 }
    }

    /// The residuals truth + (I − P) ε of every web.
    fn residuals(&self, eps: &[Vec<f64>]) -> Vec<DVector<f64>> {
        self.frames
            .iter()
            .zip(&self.truth)
            .zip(eps)
            .map(|((f, t), e)| t + f.residualise(e))
            .collect()
    }
}

impl LinearDraw {
    /// Every family's calibrated marginal p.
    fn p_values(&self, cal: &Calibration) -> Vec<Option<f64>> {
        self.st
            .iter()
            .enumerate()
            .map(|(c, st)| cal.p(c, st.0 / self.s2, st.1.map(|x| x / self.s2)))
            .collect()
    }
}

/// The power of the rule's naming stage at a scope for family `target`, in the linear
/// model of [`detection_power`] (residuals truth + (I − P) ε): per draw, the first step
/// (the target's adjusted p below `level`), rule 3's goodness-of-fit check to first order
/// (χ² less the family's Δχ², on the scope's degrees of freedom less its parameters, at
/// `fit_level`), rule 4's choice (the named family of the best penalised Δχ²) and the
/// [`separation`] of the target from every rival (each other testable family and those
/// marked in `rival`, such as `free-mu0`), the test the rule runs, with its own draws. Not
/// simulated: the held-out guards, which need the full fits. Deterministic in `seed`.
///
/// Beside it, on the same draws, the oracle that knows the truth: the intersection of the
/// most powerful tests, each at `level`, of the truth against the baseline and against
/// each rival's nearest point (its first-order fit to the noise-free truth), d = truth −
/// that point, rejecting where ⟨d, ε⟩ > ‖d‖ (z − ‖d‖). A rule that must reject each rival
/// at `level` can do no better than the smallest of these powers ([`NamingStep::bound`]);
/// the oracle's rate is what their intersection reaches.
#[allow(clippy::too_many_arguments)]
pub fn naming_power(
    frames: &[Frame],
    families: &[Family],
    tested: &[bool],
    rival: &[bool],
    scope: &[usize],
    level: f64,
    fit_level: f64,
    target: usize,
    draws: usize,
    seed: u64,
) -> NamingStep {
    let nf = families.len();
    let testable = testable_families(families, tested, scope, first_step_z(tested, level));
    let rivals: Vec<usize> = (0..nf)
        .filter(|&k| is_rival(k, target, testable[k], rival[k], &families[k], scope))
        .collect();
    let mut out = NamingStep {
        draws,
        first: 0,
        chosen: 0,
        named: 0,
        oracle: 0,
        bound: 0.0,
        beaten: vec![0; nf],
        unfit: 0,
        passed_over: 0,
        separated: (0..nf).map(|k| rivals.contains(&k).then_some(0)).collect(),
    };
    if !testable[target] || draws == 0 {
        return out;
    }
    let truth = LinearTruth::new(frames, families, scope);
    let null = simulate_null(frames, families, &testable, scope, truth.dof, seed);
    let cal = Calibration::new(&null, SUM_WEIGHT);
    // The oracle's directions: the truth against the baseline, and against each rival's
    // nearest point.
    let z = z_quantile(1.0 - level);
    let oracle: Vec<(Vec<DVector<f64>>, f64)> = std::iter::once(truth.truth.clone())
        .chain(rivals.iter().map(|&k| {
            let near = fitted_effect(&families[k], scope, &truth.truth);
            truth.truth.iter().zip(near).map(|(t, u)| t - u).collect()
        }))
        .map(|d: Vec<DVector<f64>>| {
            let n = scope
                .iter()
                .map(|&w| d[w].norm_squared())
                .sum::<f64>()
                .sqrt();
            (d, n)
        })
        .collect();
    out.bound = oracle.iter().map(|(_, n)| phi(n - z)).fold(1.0, f64::min);
    let extra: Vec<usize> = families.iter().map(|f| f.extra_parameters(scope)).collect();
    let fits_within_noise = |d: &LinearDraw, c: usize| {
        let Some(dof) = truth.dof.checked_sub(extra[c]).filter(|d| *d >= 1) else {
            return false;
        };
        let chi2 = (d.chi2 - d.st[c].0.max(0.0)).max(0.0);
        ChiSquared::new(dof as f64).is_ok_and(|x| x.sf(chi2) >= fit_level)
    };
    let mut rng = Rng::new(seed ^ 0x5e9a_0a17);
    let mut eps: Vec<Vec<f64>> = frames.iter().map(|f| vec![0.0; f.points()]).collect();
    for _ in 0..draws {
        draw_noise(&mut eps, scope, &mut rng);
        let passes = |(d, n): &(Vec<DVector<f64>>, f64)| {
            let along: f64 = scope.iter().map(|&w| dot(&d[w], &eps[w])).sum();
            *n > 0.0 && along > n * (z - n)
        };
        out.oracle += oracle.iter().all(passes) as usize;
        let d = truth.draw(&eps);
        let adj = westfall_young(&d.p_values(&cal), &cal.p_draws);
        let significant = |c: usize| adj[c].is_some_and(|p| p < level);
        if !significant(target) {
            continue;
        }
        out.first += 1;
        let pen = |c: usize| penalised(d.st[c].0 / d.s2, extra[c]);
        let winner = (0..nf)
            .filter(|&c| testable[c] && significant(c) && fits_within_noise(&d, c))
            .max_by(|&a, &b| pen(a).total_cmp(&pen(b)));
        let separates = |sep_seed: u64, tally: Option<&mut Vec<Option<usize>>>| {
            let r = truth.residuals(&eps);
            let hits: Vec<bool> = rivals
                .iter()
                .map(|&k| {
                    let s = separation(
                        &r,
                        &families[target],
                        &families[k],
                        scope,
                        d.s2.sqrt(),
                        sep_seed.wrapping_add(k as u64),
                    );
                    s.p_value < level
                })
                .collect();
            if let Some(t) = tally {
                for (&k, _) in rivals.iter().zip(&hits).filter(|(_, h)| **h) {
                    if let Some(h) = t[k].as_mut() {
                        *h += 1;
                    }
                }
            }
            hits.iter().all(|h| *h)
        };
        match winner {
            Some(w) if w == target => {
                out.chosen += 1;
                let sep_seed = rng.next_u64();
                out.named += separates(sep_seed, Some(&mut out.separated)) as usize;
            }
            Some(w) => {
                out.beaten[w] += 1;
                // Whether the target, passed over by rule 4, would still have separated
                // from every rival (the winner among them).
                if fits_within_noise(&d, target) {
                    let sep_seed = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ out.first as u64;
                    out.passed_over += separates(sep_seed, None) as usize;
                }
            }
            None => out.unfit += 1,
        }
    }
    out
}

/// What [`naming_power`] simulates: counts of draws.
#[derive(Debug, Clone, PartialEq)]
pub struct NamingStep {
    pub draws: usize,
    /// The target's adjusted p below the level (the first step).
    pub first: usize,
    /// …and the target is the named family of the best penalised fit (rule 4's choice),
    /// its fit within the noise (rule 3).
    pub chosen: usize,
    /// …and separated from every rival: the cause named (held-out guards aside).
    pub named: usize,
    /// The oracle's draws: every most powerful test, against the baseline and each
    /// rival's nearest point, rejects.
    pub oracle: usize,
    /// The smallest of those tests' powers, Φ(‖d‖ − z): the naming stage's upper bound.
    pub bound: f64,
    /// Per family: of the draws past the first step, those where rule 4 chose it.
    pub beaten: Vec<usize>,
    /// Of the draws past the first step, those where no named family fits within the
    /// noise (rule 3 refuses every one).
    pub unfit: usize,
    /// Of the draws where rule 4 chose another family, those where the target fits within
    /// the noise and separates from every rival, the chosen one included: what a rule that
    /// names the family separated from all the others would gain.
    pub passed_over: usize,
    /// Per family: of the `chosen` draws, those separated from it (None: not a rival).
    pub separated: Vec<Option<usize>>,
}

impl NamingStep {
    /// A count as a fraction of the draws.
    pub fn rate(&self, count: usize) -> f64 {
        count as f64 / self.draws.max(1) as f64
    }
}

/// Upper-tail p-values against a sample of draws.
struct Tail {
    sorted: Vec<f64>,
}

impl Tail {
    fn new(draws: &[f64]) -> Self {
        let mut sorted: Vec<f64> = draws.iter().copied().filter(|x| !x.is_nan()).collect();
        sorted.sort_by(|a, b| a.total_cmp(b));
        Self { sorted }
    }
    /// Fraction of draws ≥ x.
    fn count_ge(&self, x: f64) -> usize {
        self.sorted.len() - self.sorted.partition_point(|v| *v < x)
    }
    /// An observation's p: (1 + #{draws ≥ x})/(B + 1).
    fn p(&self, x: f64) -> f64 {
        (1 + self.count_ge(x)) as f64 / (self.sorted.len() + 1) as f64
    }
    /// A draw's own p among the draws: #{draws ≥ x}/B.
    fn p_within(&self, x: f64) -> f64 {
        self.count_ge(x) as f64 / self.sorted.len().max(1) as f64
    }
}

/// Lower-tail p-values (for minima of p-values).
struct LowerTail {
    sorted: Vec<f64>,
}

impl LowerTail {
    fn new(draws: &[f64]) -> Self {
        let mut sorted = draws.to_vec();
        sorted.sort_by(|a, b| a.total_cmp(b));
        Self { sorted }
    }
    fn count_le(&self, x: f64) -> usize {
        self.sorted.partition_point(|v| *v <= x)
    }
    fn p(&self, x: f64) -> f64 {
        (1 + self.count_le(x)) as f64 / (self.sorted.len() + 1) as f64
    }
    fn p_within(&self, x: f64) -> f64 {
        self.count_le(x) as f64 / self.sorted.len().max(1) as f64
    }
}

/// Westfall & Young's min-P step-down adjustment: for the tests ordered by observed p,
/// p̃₍ᵢ₎ = max over k ≤ i of P*(min over the tests from the k-th on of p* ≤ p₍ₖ₎), with
/// p* each draw's marginal p-values.
pub fn westfall_young(p_obs: &[Option<f64>], p_draws: &[Vec<f64>]) -> Vec<Option<f64>> {
    let mut order: Vec<usize> = (0..p_obs.len()).filter(|&c| p_obs[c].is_some()).collect();
    order.sort_by(|&a, &b| p_obs[a].unwrap().total_cmp(&p_obs[b].unwrap()));
    let mut out = vec![None; p_obs.len()];
    let Some(b) = order.first().map(|&c| p_draws[c].len()) else {
        return out;
    };
    let mut running = 0.0f64;
    for (i, &c) in order.iter().enumerate() {
        let rest = &order[i..];
        let p = p_obs[c].unwrap();
        let hits = (0..b)
            .filter(|&d| {
                rest.iter()
                    .map(|&k| p_draws[k][d])
                    .fold(f64::INFINITY, f64::min)
                    <= p
            })
            .count();
        let adj = ((1 + hits) as f64 / (b + 1) as f64).max(p);
        running = running.max(adj);
        out[c] = Some(running.min(1.0));
    }
    out
}

/// Whether family `k` is a rival the cause `winner` must be separated from at `scope`
/// (rule 4): another family, testable there or a rival whatever its power (`always`:
/// `free-mu0`), and evaluated at the scope. The rule ([`crate::diagnose`]'s rows) and its
/// simulation ([`naming_power`]) both ask this.
pub fn is_rival(
    k: usize,
    winner: usize,
    testable: bool,
    always: bool,
    family: &Family,
    scope: &[usize],
) -> bool {
    k != winner && (testable || always) && family.evaluated(scope)
}

/// Whether family `a` explains the scope's residuals better than rival `b` can by chance:
/// the p-value of the observed S_a − S_b under b (the data = b's fitted effect plus noise
/// at scale `scale`), with the cosine between the two fitted effects; `r_obs` the
/// scope's residuals per web ([`residuals`] of the frames). Deterministic in `seed`.
pub fn separation(
    r_obs: &[DVector<f64>],
    a: &Family,
    b: &Family,
    scope: &[usize],
    scale: f64,
    seed: u64,
) -> Separation {
    let d_obs = statistic(a, scope, r_obs).sum - statistic(b, scope, r_obs).sum;
    let ua = fitted_effect(a, scope, r_obs);
    let ub = fitted_effect(b, scope, r_obs);
    let (mut dot, mut na, mut nb) = (0.0, 0.0, 0.0);
    for &w in scope {
        dot += ua[w].dot(&ub[w]);
        na += ua[w].norm_squared();
        nb += ub[w].norm_squared();
    }
    let cosine = if na > 0.0 && nb > 0.0 {
        dot / (na * nb).sqrt()
    } else {
        0.0
    };
    // Under b: r = ũ_b + scale (I − P) ε, so ⟨u, r⟩ = ⟨u, ũ_b⟩ + scale ⟨u, ε⟩.
    let shift_a = shifts(a, scope, &ub);
    let shift_b = shifts(b, scope, &ub);
    let mut rng = Rng::new(seed);
    let mut eps: Vec<Vec<f64>> = r_obs.iter().map(|r| vec![0.0; r.len()]).collect();
    let mut hits = 0usize;
    for _ in 0..SEPARATION_DRAWS {
        draw_noise(&mut eps, scope, &mut rng);
        let d = draw_statistic(a, scope, &eps, Some(&shift_a), scale).0
            - draw_statistic(b, scope, &eps, Some(&shift_b), scale).0;
        if d >= d_obs {
            hits += 1;
        }
    }
    Separation {
        p_value: (1 + hits) as f64 / (SEPARATION_DRAWS + 1) as f64,
        cosine,
        difference: d_obs,
    }
}

/// The outcome of [`separation`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Separation {
    /// P(S_a − S_b ≥ observed | b).
    pub p_value: f64,
    /// Cosine between the two fitted (residualised) effects.
    pub cosine: f64,
    /// Observed S_a − S_b.
    pub difference: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A web of `n` points whose baseline is linear in two parameters (1, t), with
    /// residuals y − fit for data y.
    fn linear_frame(t: &[f64], y: &[f64]) -> Frame {
        let n = t.len();
        let x = DMatrix::from_fn(n, 2, |i, k| if k == 0 { 1.0 } else { t[i] });
        let b = DVector::from_column_slice(y);
        let beta = (x.transpose() * &x)
            .cholesky()
            .unwrap()
            .solve(&(x.transpose() * &b));
        let fit = &x * beta;
        let model_minus_data: Vec<f64> = (0..n).map(|i| fit[i] - y[i]).collect();
        Frame::new(&model_minus_data, &x, &[true, true])
    }

    fn design(n: usize) -> Vec<f64> {
        (0..n).map(|i| i as f64 / (n - 1) as f64).collect()
    }

    /// An effect orthogonal-ish to (1, t): a bump in t of height h.
    fn bump(t: &[f64], h: f64) -> Vec<f64> {
        t.iter()
            .map(|x| h * (-(x - 0.5).powi(2) / 0.02).exp())
            .collect()
    }

    #[test]
    fn a_switch_has_the_neyman_pearson_level_and_power() {
        // Level and power of the directional test against Φ(√λ − z), by simulation on a
        // linear model where the statistic is exact.
        let t = design(16);
        let mut rng = Rng::new(7);
        let delta = bump(&t, 1.6);
        let (mut rej0, mut rej1) = (0, 0);
        let trials = 400;
        let mut lambda = 0.0;
        for k in 0..trials {
            for (truth, rej) in [(0.0, &mut rej0), (1.0, &mut rej1)] {
                let y: Vec<f64> = t
                    .iter()
                    .zip(&delta)
                    .map(|(x, d)| 1.0 + 0.3 * x + truth * d + rng.normal())
                    .collect();
                let f = linear_frame(&t, &y);
                let fam = Family::new(
                    Shape::Switch,
                    std::slice::from_ref(&f),
                    vec![Some(vec![delta.clone()])],
                );
                lambda = fam.lambda(&[0], 0);
                let ev = analyse(&[f], &[fam], &[true], &[None], &[0], 0.05, 100 + k);
                if ev.candidates[0].p_adjusted.unwrap() < 0.05 {
                    *rej += 1;
                }
            }
        }
        let np = phi(lambda.sqrt() - z_quantile(0.95));
        let (level, power) = (rej0 as f64 / trials as f64, rej1 as f64 / trials as f64);
        // Binomial sd over 400 trials ≈ 0.011 at 5 %, ≤ 0.025 at the power.
        assert!(level < 0.085, "level {level}");
        assert!(
            (power - np).abs() < 0.08,
            "power {power} vs NP {np} (λ {lambda})"
        );
    }

    #[test]
    fn westfall_young_lies_between_the_marginal_and_bonferroni() {
        // Two identical tests: the adjustment pays nothing for the copy; Bonferroni would
        // double the p-value.
        let draws: Vec<f64> = (0..1000).map(|i| (i as f64 + 0.5) / 1000.0).collect();
        let adj = westfall_young(&[Some(0.02), Some(0.02)], &[draws.clone(), draws.clone()]);
        let a = adj[0].unwrap();
        assert!((0.02..0.03).contains(&a), "{a}");
        // Two independent tests: close to 1 − (1 − p)², below 2p.
        let mut rng = Rng::new(3);
        let d1: Vec<f64> = (0..4000).map(|_| rng.uniform()).collect();
        let d2: Vec<f64> = (0..4000).map(|_| rng.uniform()).collect();
        let adj = westfall_young(&[Some(0.02), Some(0.5)], &[d1, d2]);
        let a = adj[0].unwrap();
        assert!(
            (a - (1.0 - 0.98f64.powi(2))).abs() < 0.01 && a <= 0.04,
            "{a}"
        );
        assert!(adj[1].unwrap() >= 0.5);
    }

    #[test]
    fn an_effect_at_one_web_of_four_keeps_its_power_through_the_maximum() {
        // A per-web family with the effect at web 0 only: the max over webs carries it
        // where the sum dilutes it over three null webs.
        let t = design(20);
        let mut rng = Rng::new(11);
        let ladder: Vec<f64> = vec![1.0, 2.0, 3.0, 4.0];
        let (mut hits, trials) = (0, 200);
        let mut np = 0.0;
        for k in 0..trials {
            let mut frames = Vec::new();
            let mut raw = Vec::new();
            for w in 0..4 {
                let h = if w == 0 { 2.0 } else { 0.0 };
                let y: Vec<f64> = t
                    .iter()
                    .zip(bump(&t, h))
                    .map(|(x, d)| 2.0 - x + d + rng.normal())
                    .collect();
                frames.push(linear_frame(&t, &y));
                raw.push(Some(ladder.iter().map(|&a| bump(&t, a)).collect()));
            }
            let fam = Family::new(Shape::PerWeb { through_zero: true }, &frames, raw);
            let scope = [0, 1, 2, 3];
            let lam = fam.lambda(&[0], 1);
            let ev = analyse(&frames, &[fam], &[true], &[None], &scope, 0.05, 900 + k);
            if ev.candidates[0].p_adjusted.unwrap() < 0.05 {
                hits += 1;
            }
            np = phi(lam.sqrt() - z_quantile(0.95));
        }
        // The most powerful test knows the web and the strength; the rule pays for four
        // webs and a ladder of four strengths, and keeps most of it.
        let rate = hits as f64 / trials as f64;
        assert!(
            np > 0.8 && rate > 0.8 * np,
            "one-web effect found {rate}, NP {np}"
        );
    }

    #[test]
    fn the_first_steps_simulated_power_of_one_direction_is_neyman_pearsons() {
        // One switch family, one web: the first step is the one-sided test along u, whose
        // power is Φ(√λ − z₀.₉₅) in closed form (the scale s² = max(1, ·) can only lower
        // it); the simulation must find that at three strengths, and the level at none.
        let t = design(16);
        let base: Vec<f64> = t.iter().map(|x| 1.0 + 0.3 * x).collect();
        for (h, seed) in [(0.0, 1), (0.8, 2), (1.3, 3), (1.8, 4)] {
            let y: Vec<f64> = base.iter().zip(bump(&t, h)).map(|(b, d)| b + d).collect();
            let f = linear_frame(&t, &y);
            let fam = Family::new(
                Shape::Switch,
                std::slice::from_ref(&f),
                vec![Some(vec![bump(&t, 1.6)])],
            );
            // The direction is the truth's shape; λ is the truth's own unabsorbed size.
            let lambda = f.chi2();
            let sim = detection_power(
                &[f],
                &[fam],
                &[true],
                &[0],
                0.05,
                0,
                &[0.5],
                4000,
                seed,
                None,
            );
            let np = phi(lambda.sqrt() - z_quantile(0.95));
            eprintln!(
                "h {h}: λ {lambda:.2}, simulated {}, NP {np:.4}",
                sim.power[0]
            );
            // Binomial sd over 4000 draws ≤ 0.008.
            assert!(
                sim.power[0] <= np + 0.025 && sim.power[0] >= np - 0.06,
                "h {h}: simulated power {} against Φ(√λ − z) = {np} (λ {lambda})",
                sim.power[0]
            );
        }
    }

    #[test]
    fn the_naming_stages_power_between_two_switches_is_neyman_pearsons() {
        // The truth a and a rival b, both switches (no parameter), a strong enough that the
        // first step always passes: S_a − S_b = 2⟨u_a − u_b, r⟩ − ‖u_a‖² + ‖u_b‖² is then
        // the Neyman–Pearson statistic between the two simple hypotheses, and the naming
        // stage's power is Φ(‖u_a − u_b‖ − z₀.₉₅) in closed form (the scale s² ≥ 1 can only
        // lower it). Three rivals, the bump moved further each time.
        let t = design(16);
        let shifted = |c: f64, h: f64| -> Vec<f64> {
            t.iter()
                .map(|x| h * (-(x - c).powi(2) / 0.02).exp())
                .collect()
        };
        let y: Vec<f64> = t
            .iter()
            .zip(bump(&t, 3.5))
            .map(|(x, d)| 1.0 + 0.3 * x + d)
            .collect();
        let frames = vec![linear_frame(&t, &y)];
        let a = Family::new(Shape::Switch, &frames, vec![Some(vec![bump(&t, 3.5)])]);
        for (k, c) in [0.53, 0.56, 0.6].into_iter().enumerate() {
            let b = Family::new(Shape::Switch, &frames, vec![Some(vec![shifted(c, 3.5)])]);
            let gap = (&a.webs[0].as_ref().unwrap()[0] - &b.webs[0].as_ref().unwrap()[0]).norm();
            let np = phi(gap - z_quantile(0.95));
            let sim = naming_power(
                &frames,
                &[a.clone(), b],
                &[true, true],
                &[false, false],
                &[0],
                0.05,
                0.0,
                0,
                1500,
                10 + k as u64,
            );
            let named = sim.rate(sim.named);
            eprintln!(
                "rival at {c}: ‖u_a − u_b‖ {gap:.2}, first {}, chosen {}, passed over yet separated {}, named {named:.3}, oracle {:.3}, NP {np:.3}",
                sim.rate(sim.first),
                sim.rate(sim.chosen),
                sim.rate(sim.passed_over),
                sim.rate(sim.oracle)
            );
            assert!(sim.rate(sim.first) > 0.99, "{sim:?}");
            // Rule 4 chooses a when S_a > S_b (no parameters, the same s²): D = S_a − S_b
            // ~ N(‖Δ‖², 4‖Δ‖²) under a, so P(chosen) = Φ(‖Δ‖/2).
            let chosen = phi(gap / 2.0);
            assert!(
                (sim.rate(sim.chosen) - chosen).abs() < 0.04,
                "chosen {} against Φ(‖Δ‖/2) = {chosen}",
                sim.rate(sim.chosen)
            );
            // Passed over (D < 0) yet separated from b (D above b's 95 % quantile, at least
            // q = −‖Δ‖² + 2‖Δ‖z as s ≥ 1): none where q > 0, at most
            // Φ(−‖Δ‖/2) − Φ((q − ‖Δ‖²)/2‖Δ‖) where q < 0.
            let q = -gap * gap + 2.0 * gap * z_quantile(0.95);
            let most = if q < 0.0 {
                phi(-gap / 2.0) - phi((q - gap * gap) / (2.0 * gap))
            } else {
                0.0
            };
            assert!(
                sim.rate(sim.passed_over) <= most + 0.008,
                "passed over yet separated {} against at most {most}",
                sim.rate(sim.passed_over)
            );
            // The oracle is the most powerful test against b (the baseline is far): its
            // rate is Φ(‖Δ‖ − z) within the draws' noise, and its bound is that exactly.
            assert!(
                (sim.bound - np).abs() < 1e-9,
                "bound {} against {np}",
                sim.bound
            );
            assert!(
                (sim.rate(sim.oracle) - np).abs() < 0.04,
                "oracle {} against {np}",
                sim.rate(sim.oracle)
            );
            // Binomial sd over 1500 draws ≤ 0.013.
            assert!(
                named <= np + 0.04 && named >= np - 0.07,
                "rival at {c}: named {named} against Φ(‖Δ‖ − z) = {np}"
            );
        }
    }

    #[test]
    fn the_first_steps_power_is_the_rules_rate_where_the_model_is_linear() {
        // Where the baseline is linear in its parameters the frames of noisy data are the
        // truth's frames plus (I − P) ε exactly, so the first step's simulated power on
        // the noise-free truth must be the rate at which `analyse` rejects on noisy data.
        // A per-web family with the effect at one web of three, and a shared ladder.
        let t = design(18);
        let ladder: Vec<f64> = vec![0.5, 1.0, 1.5, 2.0];
        let heights = [1.4, 0.0, 0.7];
        let raw: Vec<Option<Vec<Vec<f64>>>> = (0..3)
            .map(|_| Some(ladder.iter().map(|&a| bump(&t, a)).collect()))
            .collect();
        let web = |w: usize, noise: &mut dyn FnMut() -> f64| -> Frame {
            let y: Vec<f64> = t
                .iter()
                .zip(bump(&t, heights[w]))
                .map(|(x, d)| 1.0 + 0.5 * x + d + noise())
                .collect();
            linear_frame(&t, &y)
        };
        let truth: Vec<Frame> = (0..3).map(|w| web(w, &mut || 0.0)).collect();
        let scope = [0, 1, 2];
        let shapes = [
            Shape::PerWeb { through_zero: true },
            Shape::Shared { through_zero: true },
        ];
        let families = |frames: &[Frame]| {
            shapes
                .map(|sh| Family::new(sh, frames, raw.clone()))
                .to_vec()
        };
        let tested = [true, true];
        let power = detection_power(
            &truth,
            &families(&truth),
            &tested,
            &scope,
            0.05,
            0,
            &[SUM_WEIGHT],
            4000,
            3,
            None,
        )
        .power[0];
        let mut rng = Rng::new(17);
        let trials = 300;
        let hits = (0..trials)
            .filter(|&k| {
                let frames: Vec<Frame> = (0..3).map(|w| web(w, &mut || rng.normal())).collect();
                let fams = families(&frames);
                let ev = analyse(&frames, &fams, &tested, &[None, None], &scope, 0.05, 40 + k);
                ev.candidates[0].p_adjusted.unwrap() < 0.05
            })
            .count();
        let rate = hits as f64 / trials as f64;
        eprintln!("first step: rate {rate} over {trials} datasets, simulated power {power}");
        // Binomial sd of the rate ≤ 0.029 over 300 trials, of the power ≤ 0.008.
        assert!(
            (0.2..0.95).contains(&power) && (rate - power).abs() < 0.09,
            "rate {rate} against the simulated power {power}"
        );
    }

    #[test]
    fn separation_sees_a_rival_that_explains_the_same_thing() {
        let t = design(14);
        let mut rng = Rng::new(5);
        let y: Vec<f64> = t
            .iter()
            .zip(bump(&t, 2.0))
            .map(|(x, d)| 1.0 + x + d + 0.3 * rng.normal())
            .collect();
        let f = linear_frame(&t, &y);
        let frames = vec![f];
        let a = Family::new(Shape::Switch, &frames, vec![Some(vec![bump(&t, 2.0)])]);
        // The same shape, slightly smaller: not separable.
        let same = Family::new(Shape::Switch, &frames, vec![Some(vec![bump(&t, 1.9)])]);
        let s = separation(&residuals(&frames), &a, &same, &[0], 1.0, 1);
        assert!(s.p_value > 0.05 && s.cosine > 0.99, "{s:?}");
        // An orthogonal rival (a sine across the range): separable.
        let other: Vec<f64> = t.iter().map(|x| 1.5 * (6.0 * x).sin()).collect();
        let b = Family::new(Shape::Switch, &frames, vec![Some(vec![other])]);
        let s = separation(&residuals(&frames), &a, &b, &[0], 1.0, 2);
        assert!(s.p_value < 0.01, "{s:?}");
    }
}
