//! The decision at each scope (the rule of the module doc of [`super`]) and the rows of the
//! `diagnosis` and `diagnosis_candidates` tables, with the evidence in words.

use super::evidence::{self, Evidence, ScopeEvidence, Shape};
use super::models::{Hypothesis, SWITCH_STRENGTH};
use super::residuals::Structure;
use super::select::CandidateFit;
use super::{scopes, Fits, Fitted};
use crate::stats::hypothesis::{chi_square_test, holm};

/// How a parameter's interval was computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interval {
    /// The profile likelihood ([`super::profile`]): the parameters of the causes a scope
    /// names or cannot tell apart.
    Profile,
    /// Estimate ± 1.96 s √var from the full fit's covariance, in the fit's coordinates
    /// (ln K, ln k): every other candidate's, whose fits the rule did not act on.
    Wald,
}

impl Interval {
    pub fn as_str(self) -> &'static str {
        match self {
            Interval::Profile => "profile",
            Interval::Wald => "wald",
        }
    }
}

/// A fitted parameter with its 95 % interval ([`Interval`]), cut where it leaves the
/// allowed range.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamValue {
    pub name: String,
    pub unit: String,
    pub value: f64,
    /// 95 % interval within the allowed range; None where it does not close before the
    /// range's end (open on that side).
    pub ci95_low: Option<f64>,
    pub ci95_high: Option<f64>,
    pub interval: Interval,
    /// The bound of the allowed range the estimate sits on, and the setting that sets
    /// the range ("" where it is fixed).
    pub on_bound: Option<(f64, &'static str)>,
}

impl ParamValue {
    /// Off a bound of the allowed range and the interval closed on both sides.
    pub fn determined(&self) -> bool {
        self.on_bound.is_none() && self.ci95_low.is_some() && self.ci95_high.is_some()
    }
}

/// One row of the `diagnosis` table.
#[derive(Debug, Clone, PartialEq)]
pub struct DiagnosisRow {
    /// `dataset` or a web id.
    pub scope: String,
    /// A catalogue identifier, `ambiguous`, `none` or `unexplained`.
    pub cause: String,
    /// `ambiguous`: the explanations the design cannot tell apart (the best first).
    pub confounded_with: Vec<String>,
    /// The named cause's own parameters at this scope.
    pub parameters: Vec<ParamValue>,
    /// The candidate `statistic`, `p_adjusted`, `extended_cv_rmse` and `gain_pct` are
    /// of: the named cause (for `ambiguous` the first of `confounded_with`), or where
    /// nothing is named the best testable candidate (least adjusted p, ties to the larger
    /// statistic), which was not named.
    pub statistic_of: Option<String>,
    /// Δχ²/s² of that candidate and its adjusted p-value.
    pub statistic: Option<f64>,
    pub p_adjusted: Option<f64>,
    /// Held-out RMSE of μd, baseline and the named cause (the best candidate otherwise).
    pub baseline_cv_rmse: Option<f64>,
    pub extended_cv_rmse: Option<f64>,
    pub gain_pct: Option<f64>,
    pub covariate: Option<String>,
    pub evidence: String,
}

/// The goodness of fit of a candidate's full fit at a scope.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitTest {
    /// χ² of the residuals in units of each point's standard error.
    pub chi2: f64,
    /// Residual degrees of freedom.
    pub dof: usize,
    /// P(χ² ≥ observed) on `dof`.
    pub p: f64,
}

/// Every candidate at every scope.
#[derive(Debug, Clone, PartialEq)]
pub struct CandidateRow {
    pub scope: String,
    pub candidate: &'static str,
    /// `cause` (a catalogue entry the rule may name) or `rival` (`free-mu0`).
    pub role: &'static str,
    pub testable: bool,
    /// Largest noncentrality over the allowed range at this scope (None: a rival, whose
    /// free coefficient has no bound).
    pub lambda_max: Option<f64>,
    pub statistic: f64,
    pub statistic_max: Option<f64>,
    pub p_value: Option<f64>,
    pub p_adjusted: Option<f64>,
    pub held_out_points: usize,
    pub baseline_cv_rmse: Option<f64>,
    pub cv_rmse: Option<f64>,
    pub gain_pct: Option<f64>,
    pub delta_aicc: Option<f64>,
    /// Goodness of fit of the extended model at the scope (None: not fitted).
    pub fit: Option<FitTest>,
    pub named: bool,
    /// p of the scope's named cause beating this candidate by chance alone (the
    /// separation test; None: no named cause, or this is it).
    pub separation_p: Option<f64>,
    pub confounded_with: Vec<String>,
    pub parameters: Vec<ParamValue>,
    /// Every allowed strength at or above it is detected with 90 % power, in
    /// `detectable_unit` of `detectable_strength_of` ([`Detectable::above`]).
    pub detectable_strength: Option<f64>,
    /// Two-sided families (friction-load's n, contact-gt's σ): every allowed strength at
    /// or below it is detected too; between it and `detectable_strength` lies the band
    /// the design cannot vouch for ([`Detectable::below`]).
    pub detectable_strength_below: Option<f64>,
    pub detectable_strength_of: &'static str,
    pub detectable_unit: &'static str,
}

/// Held-out comparison of a candidate with the baseline at a scope.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Gain {
    points: usize,
    baseline: f64,
    candidate: f64,
    pct: f64,
    delta_aicc: Option<f64>,
}

fn rmse(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
    (s / n.max(1) as f64).sqrt()
}

fn aicc(sse: f64, n: usize, k: usize) -> Option<f64> {
    let (nf, kf) = (n as f64, k as f64);
    (n > k + 1 && sse > 0.0)
        .then(|| nf * (sse / nf).ln() + 2.0 * kf + 2.0 * kf * (kf + 1.0) / (nf - kf - 1.0))
}

/// Held-out RMSE of the baseline and of `c` over the scope's points both predicted, and
/// ΔAICc of their in-sample fits.
fn gain(base: &CandidateFit, c: &CandidateFit, fits: &Fits, webs: &[usize]) -> Option<Gain> {
    let mut pts: Vec<[f64; 5]> = Vec::new();
    for &w in webs {
        for (i, p) in fits.data[w].points.iter().enumerate() {
            if let (Some(hb), Some(hc), Some(fb), Some(fc)) = (
                base.held_out[w][i],
                c.held_out[w][i],
                base.fitted[w][i],
                c.fitted[w][i],
            ) {
                pts.push([p.mu_d - hb, p.mu_d - hc, p.mu_d - fb, p.mu_d - fc, p.se]);
            }
        }
    }
    if pts.is_empty() {
        return None;
    }
    let b = rmse(pts.iter().map(|p| p[0]));
    let k = rmse(pts.iter().map(|p| p[1]));
    let sse_b: f64 = pts.iter().map(|p| (p[2] / p[4]).powi(2)).sum();
    let sse_c: f64 = pts.iter().map(|p| (p[3] / p[4]).powi(2)).sum();
    let kb = webs.len() * base.web_params.len() + 1;
    let kc = webs.len() * c.web_params.len() + c.shared_params.len() + 1;
    Some(Gain {
        points: pts.len(),
        baseline: b,
        candidate: k,
        pct: 100.0 * (1.0 - k / b),
        delta_aicc: match (aicc(sse_c, pts.len(), kc), aicc(sse_b, pts.len(), kb)) {
            (Some(a), Some(b)) => Some(a - b),
            _ => None,
        },
    })
}

/// Held-out RMSE of the baseline alone at a scope.
fn baseline_cv(fits: &Fits, webs: &[usize]) -> Option<f64> {
    let e: Vec<f64> = webs
        .iter()
        .flat_map(|&w| {
            fits.data[w]
                .points
                .iter()
                .enumerate()
                .filter_map(move |(i, p)| fits.base.held_out[w][i].map(|h| p.mu_d - h))
        })
        .collect();
    (!e.is_empty()).then(|| rmse(e.into_iter()))
}

/// The candidate's own parameters at a scope: the full fit's estimates with Wald 95 %
/// intervals from the fit's covariance scaled by s² (in fit coordinates, so ln K and ln k
/// get intervals symmetric in the log), an end beyond the allowed range left open. The
/// causes a scope names or cannot tell apart get profile intervals in their place
/// ([`decide`]'s `profile`).
fn own_parameters(c: &Fitted, webs: &[usize], ev: &ScopeEvidence) -> Vec<ParamValue> {
    let Some(fit) = &c.fit else {
        return Vec::new();
    };
    let mut out = Vec::new();
    let mut push = |spec: &super::models::ParamSpec, v: f64, var: Option<f64>| {
        let half = var
            .filter(|x| x.is_finite() && *x >= 0.0)
            .map(|x| crate::stats::Z95 * ev.scale * x.sqrt());
        let lo = half.map(|h| v - h).filter(|l| *l >= spec.lo);
        let hi = half.map(|h| v + h).filter(|h| *h <= spec.hi);
        out.push(ParamValue {
            name: spec.name.to_string(),
            unit: spec.unit.to_string(),
            value: (spec.to_physical)(v),
            ci95_low: lo.map(spec.to_physical),
            ci95_high: hi.map(spec.to_physical),
            interval: Interval::Wald,
            on_bound: spec.bound_at(v).map(|b| (b, spec.setting)),
        });
    };
    for (j, spec) in fit.shared_params.iter().enumerate() {
        let var = fit.shared_cov.as_ref().map(|m| m[(j, j)]);
        push(spec, fit.shared[j], var);
    }
    if let [w] = webs {
        if let Some(th) = &fit.theta[*w] {
            for (j, spec) in fit.web_params.iter().enumerate().skip(fit.reported_from) {
                let var = fit.web_cov[*w].as_ref().map(|m| m[(j, j)]);
                push(spec, th[j], var);
            }
        }
    }
    out
}

/// Where the design detects a candidate with 90 % power at the first step of the
/// family-wise test, along its probe: every allowed strength at or above `above`, and,
/// for a family whose effect grows on both sides of a value that is or mimics the
/// baseline (friction-load's n about 1; contact-gt's σ, the Greenwood–Tripp law nearest
/// the parabolic one), every allowed strength at or below `below` as well. Between the
/// two lies the band the design cannot vouch for. The noncentrality along a probe need not grow with the strength (the
/// baseline's refit of α, β takes up more of some strengths than of weaker ones), so each
/// bound is where λ crosses the target for the last time on its side, not the first:
/// "nothing is there beyond these strengths" then holds at every ladder value beyond them.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Detectable {
    /// Every allowed strength at or above it is detected (None: the largest allowed
    /// value is not).
    pub above: Option<f64>,
    /// Two-sided families: every allowed strength at or below it is detected too (None:
    /// the smallest allowed value is not, or the family has no lower side).
    pub below: Option<f64>,
}

fn detectable(c: &Fitted, webs: &[usize], ev: &ScopeEvidence) -> Detectable {
    let target = evidence::lambda_for_power(0.9, ev.first_step_z);
    let f = &c.family;
    // λ at each of the probe's values (empty for switches and linear families).
    let pts: Vec<(f64, f64)> = c
        .probe
        .values
        .iter()
        .enumerate()
        .map(|(j, v)| (*v, f.lambda(webs, j)))
        .collect();
    match f.shape {
        Shape::Linear => Detectable::default(),
        Shape::Switch => {
            let l = f.lambda(webs, 0);
            Detectable {
                above: (l > 0.0).then(|| (target / l).sqrt()),
                below: None,
            }
        }
        Shape::Shared { .. } => about_one(&pts, target),
        Shape::PerWeb { through_zero: true } => Detectable {
            above: detected_above(&pts, target, true),
            below: None,
        },
        Shape::PerWeb {
            through_zero: false,
        } => two_sided(&pts, target),
    }
}

/// A family through the baseline at n = 1 along `pts` (n, λ): λ grows from 0 there on
/// each side; the band around it the design cannot vouch for (a side without ladder
/// values, or whose farthest value is not detected, has no bound).
fn about_one(pts: &[(f64, f64)], target: f64) -> Detectable {
    let side = |upper: bool| {
        let mut p: Vec<(f64, f64)> = pts
            .iter()
            .copied()
            .filter(|v| (v.0 > 1.0) == upper)
            .collect();
        p.sort_by(|a, b| (a.0 - 1.0).abs().total_cmp(&(b.0 - 1.0).abs()));
        if p.is_empty() {
            return None;
        }
        let p: Vec<_> = [(1.0, 0.0)].into_iter().chain(p).collect();
        detected_above(&p, target, false)
    };
    Detectable {
        above: side(true),
        below: side(false),
    }
}

/// A family with no baseline member along `pts` (strength, λ; increasing strength): λ
/// falls towards the strength that mimics the baseline and rises again beyond it; each
/// side of its smallest λ has its own bound (every strength detected where that λ reaches
/// `target`).
fn two_sided(pts: &[(f64, f64)], target: f64) -> Detectable {
    let Some(m) = (0..pts.len()).min_by(|&a, &b| pts[a].1.total_cmp(&pts[b].1)) else {
        return Detectable::default();
    };
    if pts[m].1 >= target {
        return Detectable {
            above: Some(pts[0].0),
            below: None,
        };
    }
    let lower: Vec<_> = pts[..=m].iter().rev().copied().collect();
    Detectable {
        above: detected_above(&pts[m..], target, true),
        below: detected_above(&lower, target, true),
    }
}

/// A candidate's [`Detectable`] in words (the dataset row's evidence and the report):
/// "contact-gt at sigma ≤ a or ≥ b m", numbers by `fmt`.
pub fn detection_words(
    id: &str,
    of: &str,
    unit: &str,
    d: Detectable,
    fmt: fn(f64) -> String,
) -> String {
    match detection_bounds(of, unit, d, fmt) {
        Some(b) => format!("{id} at {b}"),
        None => format!("{id} at no strength within its allowed range"),
    }
}

/// The bounds of a [`Detectable`]: "sigma ≤ a or ≥ b m", "0.33× its modelled effect"
/// (None: no allowed strength is vouched for).
pub fn detection_bounds(
    of: &str,
    unit: &str,
    d: Detectable,
    fmt: fn(f64) -> String,
) -> Option<String> {
    let unit = match unit {
        "1" => String::new(),
        u => format!(" {u}"),
    };
    Some(match (d.above, d.below) {
        (Some(s), _) if of == SWITCH_STRENGTH => format!("{}× its modelled effect", fmt(s)),
        (Some(a), Some(b)) => format!("{of} ≤ {} or ≥ {}{unit}", fmt(b), fmt(a)),
        (Some(a), None) => format!("{of} ≥ {}{unit}", fmt(a)),
        (None, Some(b)) => format!("{of} ≤ {}{unit}", fmt(b)),
        (None, None) => return None,
    })
}

/// Along `pts` (strength, λ), in order away from the weakest effect: the strength from
/// which on every point reaches `target`: interpolated linearly in √λ (in ln strength
/// where `log`) between the last point below it and the next; the first point's strength
/// where none is below; None where the last is.
fn detected_above(pts: &[(f64, f64)], target: f64, log: bool) -> Option<f64> {
    // A λ that is not a number is not a detection.
    let Some(k) = pts.iter().rposition(|p| p.1 < target || p.1.is_nan()) else {
        return pts.first().map(|p| p.0);
    };
    let (a, b) = (pts[k], *pts.get(k + 1)?);
    let (ra, rb, rt) = (a.1.sqrt(), b.1.sqrt(), target.sqrt());
    if !ra.is_finite() {
        return Some(b.0);
    }
    // ra < rt ≤ rb: a is below the target, b the first point from which on all reach it.
    let f = (rt - ra) / (rb - ra);
    Some(if log {
        (a.0.ln() + f * (b.0.ln() - a.0.ln())).exp()
    } else {
        a.0 + f * (b.0 - a.0)
    })
}

/// A number for the evidence text: four decimals inside [10⁻³, 10⁴) (speeds, tensions,
/// n), else 4 significant digits in e-notation ("9.586e4", where the range up to 10⁵
/// printed "95858.6622").
pub fn fmt_v(v: f64) -> String {
    if v != 0.0 && !(1e-3..1e4).contains(&v.abs()) {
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

/// A p-value simulated with `draws` draws with its relation: "= 0.012", or "≤ 1.2e-4" at
/// the least value its simulation can give ([`evidence::simulated_p_relation`]).
fn fmt_sim_p(p: f64, draws: usize) -> String {
    format!("{} {}", evidence::simulated_p_relation(p, draws), fmt_p(p))
}

fn fmt_param(p: &ParamValue) -> String {
    let ci = |x: Option<f64>, open: &str| x.map_or(open.to_string(), fmt_v);
    let note = match p.on_bound {
        Some((b, setting)) => format!(
            "; not determined: on the bound {} of its allowed range{}",
            fmt_v(b),
            if setting.is_empty() {
                String::new()
            } else {
                format!(", which `{setting}` sets: the data may lie beyond it")
            }
        ),
        None if !p.determined() => "; not determined: its interval open".to_string(),
        None => String::new(),
    };
    format!(
        "{} = {} [{}, {}] (95 % {} interval{note})",
        p.name,
        fmt_v(p.value),
        ci(p.ci95_low, "open"),
        ci(p.ci95_high, "open"),
        p.interval.as_str()
    )
}

/// One scope's decision.
struct Decision {
    winner: Option<usize>,
    confounded: Vec<usize>,
    separations: Vec<Option<evidence::Separation>>,
    inherited: bool,
}

/// Steps 3–4 of the rule at one scope: the named candidates, the winner, and the rivals
/// it cannot be told from.
fn decide_scope(
    fits: &Fits,
    ev: &ScopeEvidence,
    gains: &[Option<Gain>],
    fit_p: &[Option<f64>],
    webs: &[usize],
    level: f64,
    seed: u64,
) -> Decision {
    let named: Vec<usize> = (0..fits.candidates.len())
        .filter(|&c| {
            is_named(
                &ev.candidates[c],
                gains[c],
                fit_p[c],
                level,
                fit_level(fits, level),
            )
        })
        .collect();
    let penalised = |c: usize| {
        evidence::penalised(
            ev.candidates[c].statistic,
            fits.candidates[c].family.extra_parameters(webs),
        )
    };
    let winner = named
        .iter()
        .copied()
        .max_by(|&a, &b| penalised(a).total_cmp(&penalised(b)));
    let mut separations = vec![None; fits.candidates.len()];
    let mut confounded = Vec::new();
    if let Some(w) = winner {
        let r_obs = evidence::residuals(&fits.frames);
        for (k, c) in fits.candidates.iter().enumerate() {
            let testable = ev.candidates[k].testable;
            if !evidence::is_rival(k, w, testable, c.hypothesis.always_rival(), &c.family, webs) {
                continue;
            }
            let s = evidence::separation(
                &r_obs,
                &fits.candidates[w].family,
                &c.family,
                webs,
                ev.scale,
                seed + k as u64,
            );
            if s.p_value >= level || predicts_better(fits, ev, gains, k, w) {
                confounded.push(k);
            }
            separations[k] = Some(s);
        }
        confounded.sort_by(|&a, &b| penalised(b).total_cmp(&penalised(a)));
    }
    Decision {
        winner,
        confounded,
        separations,
        inherited: false,
    }
}

/// Why a confounded rival has no held-out evidence at the scope of `webs` (its clause in
/// an `ambiguous` row): a candidate with at least as many parameters per web as a web of
/// the scope has points fits them exactly and leaves nothing to hold out; the rival
/// free-mu0 is judged on its fit alone; else its held-out refits failed.
fn unchecked(fits: &Fits, k: usize, webs: &[usize]) -> String {
    let Some(f) = fits.candidates[k].fit.as_ref() else {
        return "; no held-out check: judged on its first-order fit alone".into();
    };
    let np = f.web_params.len();
    let exact: Vec<String> = webs
        .iter()
        .map(|&w| &fits.data[w])
        .filter(|d| d.points.len() <= np)
        .map(|d| format!("{} ({} points)", d.web_id, d.points.len()))
        .collect();
    if exact.is_empty() {
        "; no held-out check: its held-out refits failed".into()
    } else {
        format!(
            "; no held-out check: its {np} parameters per web fit {} exactly",
            exact.join(", ")
        )
    }
}

/// Whether catalogue candidate `k`, testable at the scope, predicts the held-out points
/// better than the winner `w`: then the held-out errors, which the rule keeps as its
/// guard and its effect size, do not favour the winner, whatever the first-order
/// statistics say (the power study's contact-gt 3 × 10, seed 7001: permeability named on
/// the first-order statistics, separation p = 0.018, while contact-gt, the truth, cut the
/// held-out RMSE by 10.7 % against 8.9 %), and the two are not told apart.
fn predicts_better(
    fits: &Fits,
    ev: &ScopeEvidence,
    gains: &[Option<Gain>],
    k: usize,
    w: usize,
) -> bool {
    fits.candidates[k].hypothesis.is_cause()
        && ev.candidates[k].testable
        && gains[k]
            .zip(gains[w])
            .is_some_and(|(r, win)| r.candidate < win.candidate)
}

/// A design point where the fitted effects of two candidates differ.
struct SeparatingPoint {
    web_id: String,
    /// m/s.
    speed: f64,
    /// |difference| in units of the point's standard error.
    gap: f64,
}

/// The design point where the fitted effects of candidates `a` and `b` at the scope differ
/// most.
fn separating_point(fits: &Fits, webs: &[usize], a: usize, b: usize) -> Option<SeparatingPoint> {
    let r: Vec<_> = fits.frames.iter().map(|f| f.r.clone()).collect();
    let fa = evidence::fitted_effect(&fits.candidates[a].family, webs, &r);
    let fb = evidence::fitted_effect(&fits.candidates[b].family, webs, &r);
    let mut best: Option<SeparatingPoint> = None;
    for &w in webs {
        for (i, p) in fits.data[w].points.iter().enumerate() {
            let gap = (fa[w].get(i)? - fb[w].get(i)?).abs();
            if best.as_ref().is_none_or(|x| gap > x.gap) {
                best = Some(SeparatingPoint {
                    web_id: fits.data[w].web_id.clone(),
                    speed: p.speed,
                    gap,
                });
            }
        }
    }
    best.filter(|x| x.gap > 0.0)
}

/// Rule 3: significant after the family-wise correction, lower held-out RMSE, and the
/// extended model fits the scope within the stated noise (a cause that removes part of a
/// misfit and leaves the rest is not the cause): its χ² not beyond [`fit_level`].
fn is_named(e: &Evidence, g: Option<Gain>, fit_p: Option<f64>, level: f64, fit_level: f64) -> bool {
    e.testable
        && e.p_adjusted.is_some_and(|p| p < level)
        && g.is_some_and(|g| g.pct > 0.0)
        && fit_p.is_some_and(|p| p >= fit_level)
}

/// The level of rule 3's goodness-of-fit test: `level`/m over the m catalogue candidates
/// tried (Bonferroni, the m of rule 1). A rejection turns a significant cause into
/// `unexplained`, a claim that something outside the catalogue is there, so it is held
/// family-wise to `level` over the candidates it is applied to. Tested at `level` itself,
/// the test would refuse the true cause in a fraction `level` of datasets however strong
/// its effect (the rate could not exceed 1 − `level`); at `level`/m it refuses it in
/// `level`/m.
pub(crate) fn fit_level(fits: &Fits, level: f64) -> f64 {
    let m = fits
        .candidates
        .iter()
        .filter(|c| c.hypothesis.is_cause())
        .count()
        .max(1);
    level / m as f64
}

/// Each candidate's goodness of fit at a scope.
fn fit_tests(fits: &Fits, webs: &[usize]) -> Vec<Option<FitTest>> {
    fits.candidates
        .iter()
        .map(|c| {
            let f = c.fit.as_ref()?;
            let (chi2, _) = super::fit_chi2(f, &c.family, webs)?;
            let n: usize = webs.iter().map(|&w| fits.data[w].points.len()).sum();
            let k = webs.len() * f.web_params.len() + f.shared_params.len();
            let dof = n.checked_sub(k).filter(|d| *d >= 1)?;
            let z = [chi2.sqrt()];
            chi_square_test(&z, dof as f64).map(|t| FitTest {
                chi2,
                dof,
                p: t.p_value,
            })
        })
        .collect()
}

/// Profile intervals of a candidate's parameters at a scope: (candidate, the scope's
/// webs, its noise scale s, the parameters with Wald intervals) → the parameters with
/// the intervals replaced where they can be profiled ([`super::profile::Profiler`]).
pub type ProfileFn<'a> = dyn FnMut(usize, &[usize], f64, &[ParamValue]) -> Vec<ParamValue> + 'a;

/// Every scope's decision and rows; the parameters of the causes a scope names or cannot
/// tell apart get `profile`'s intervals, every other candidate's keep Wald's.
pub fn decide(
    fits: &Fits,
    evidence: &[ScopeEvidence],
    structure: &Structure,
    level: f64,
    profile: &mut ProfileFn,
) -> (Vec<DiagnosisRow>, Vec<CandidateRow>) {
    let mut diag = Vec::new();
    let mut cands = Vec::new();
    let mut dataset_cause: Option<usize> = None;
    for (k, ((scope, webs), ev)) in scopes(&fits.data).into_iter().zip(evidence).enumerate() {
        let gains: Vec<Option<Gain>> = fits
            .candidates
            .iter()
            .map(|c| {
                c.fit
                    .as_ref()
                    .and_then(|f| gain(&fits.base, f, fits, &webs))
            })
            .collect();
        let tests = fit_tests(fits, &webs);
        let fit_p: Vec<Option<f64>> = tests.iter().map(|t| t.map(|t| t.p)).collect();
        let mut d = decide_scope(
            fits,
            ev,
            &gains,
            &fit_p,
            &webs,
            level,
            0xa1b2_0000 + 64 * k as u64,
        );
        if k == 0 {
            dataset_cause = d.winner.filter(|_| d.confounded.is_empty());
        } else if let Some(c) = dataset_cause {
            // A web inherits the dataset's cause where it gains there too and the web's
            // own evidence names nothing else: nothing named, or the dataset's cause among
            // the explanations this web alone cannot tell apart (the dataset did).
            let among = d.winner == Some(c) || d.confounded.contains(&c);
            let open = d.winner.is_none() || (!d.confounded.is_empty() && among);
            if open && gains[c].is_some_and(|g| g.pct > 0.0) && ev.candidates[c].statistic > 0.0 {
                if d.winner != Some(c) {
                    d.separations = vec![None; d.separations.len()];
                }
                d.winner = Some(c);
                d.confounded.clear();
                d.inherited = true;
            }
        }
        let mut params: Vec<Vec<ParamValue>> = fits
            .candidates
            .iter()
            .map(|c| own_parameters(c, &webs, ev))
            .collect();
        for &c in d.winner.iter().chain(&d.confounded) {
            if !params[c].is_empty() {
                params[c] = profile(c, &webs, ev.scale, &params[c]);
            }
        }
        let detect: Vec<Detectable> = fits
            .candidates
            .iter()
            .map(|c| detectable(c, &webs, ev))
            .collect();
        let at = AtScope {
            scope: &scope,
            webs: &webs,
            ev,
            d: &d,
            gains: &gains,
            fit_p: &fit_p,
            params: &params,
            detect: &detect,
        };
        diag.push(diagnosis_row(fits, &at, structure, level));
        for (c, f) in fits.candidates.iter().enumerate() {
            let e = &ev.candidates[c];
            cands.push(CandidateRow {
                scope: scope.clone(),
                candidate: f.hypothesis.id(),
                role: if f.hypothesis == Hypothesis::FreeMu0 {
                    "rival"
                } else {
                    "cause"
                },
                testable: e.testable,
                lambda_max: e.lambda_max.is_finite().then_some(e.lambda_max),
                statistic: e.statistic,
                statistic_max: e.statistic_max,
                p_value: e.p_value,
                p_adjusted: e.p_adjusted,
                held_out_points: gains[c].map_or(0, |g| g.points),
                baseline_cv_rmse: gains[c].map(|g| g.baseline),
                cv_rmse: gains[c].map(|g| g.candidate),
                gain_pct: gains[c].map(|g| g.pct),
                delta_aicc: gains[c].and_then(|g| g.delta_aicc),
                fit: tests[c],
                named: is_named(e, gains[c], fit_p[c], level, fit_level(fits, level)),
                separation_p: d.separations[c].map(|s| s.p_value),
                confounded_with: if d.winner == Some(c) {
                    d.confounded
                        .iter()
                        .map(|&r| fits.candidates[r].hypothesis.id().to_string())
                        .collect()
                } else {
                    Vec::new()
                },
                parameters: params[c].clone(),
                detectable_strength: detect[c].above,
                detectable_strength_below: detect[c].below,
                detectable_strength_of: f.probe.strength,
                detectable_unit: f.probe.strength_unit,
            });
        }
    }
    (diag, cands)
}

/// The testable candidates' detectability and the untestable ones, in words.
fn detectability_text(fits: &Fits, ev: &ScopeEvidence, detect: &[Detectable]) -> String {
    let mut found = Vec::new();
    let mut blind = Vec::new();
    for (c, f) in fits.candidates.iter().enumerate() {
        if f.hypothesis == Hypothesis::FreeMu0 {
            continue;
        }
        let e = &ev.candidates[c];
        if !e.testable {
            blind.push(format!("{} (λ ≤ {:.2})", f.hypothesis.id(), e.lambda_max));
            continue;
        }
        found.push(detection_words(
            f.hypothesis.id(),
            f.probe.strength,
            f.probe.strength_unit,
            detect[c],
            fmt_v,
        ));
    }
    let mut t = String::new();
    if !found.is_empty() {
        t.push_str(&format!(
            "this design detects (90 % power) {}",
            found.join(", ")
        ));
    }
    if !blind.is_empty() {
        if !t.is_empty() {
            t.push_str("; ");
        }
        t.push_str(&format!(
            "it cannot see {} (power < ½ at the strongest allowed value)",
            blind.join(", ")
        ));
    }
    t
}

/// The named cause's test, gain and parameters in words.
fn cause_text(
    fits: &Fits,
    c: usize,
    ev: &ScopeEvidence,
    g: Option<Gain>,
    params: &[ParamValue],
) -> String {
    let e = &ev.candidates[c];
    let m = ev.candidates.iter().filter(|x| x.testable).count();
    // A switch's statistic is the likelihood ratio at its modelled effect, which is
    // negative where the baseline fits better than the full effect; its p then says how
    // far the residuals lean toward the effect against the noise, not that it fits.
    let sign = if e.statistic < 0.0 {
        " (below 0: the baseline fits these points better than the candidate's modelled effect; p measures how far the residuals lean toward it)"
    } else {
        ""
    };
    let mut t = format!(
        "{}: Δχ²/s² = {:.1}{sign} (s = {:.2}), Westfall–Young p {} over {m} testable candidates",
        fits.candidates[c].hypothesis.id(),
        e.statistic,
        ev.scale,
        e.p_adjusted
            .map_or("= n/a".into(), |p| fmt_sim_p(p, evidence::DRAWS)),
    );
    if let Some(g) = g {
        t.push_str(&format!(
            "; held-out RMSE {:.4} -> {:.4} ({:+.0} %) over {} points",
            g.baseline, g.candidate, -g.pct, g.points
        ));
    }
    for p in params {
        t.push_str(&format!("; {}", fmt_param(p)));
    }
    t
}

/// What the rows of one scope are made from: its webs, the evidence and decision there,
/// and per candidate its held-out gain and own fitted parameters.
struct AtScope<'a> {
    scope: &'a str,
    webs: &'a [usize],
    ev: &'a ScopeEvidence,
    d: &'a Decision,
    gains: &'a [Option<Gain>],
    /// The p of every candidate's [`CandidateRow::fit`].
    fit_p: &'a [Option<f64>],
    params: &'a [Vec<ParamValue>],
    /// Every candidate's [`Detectable`] at the scope.
    detect: &'a [Detectable],
}

/// The diagnosis row of a scope: the cause named (or the explanations it cannot tell
/// apart), else what is left unexplained.
fn diagnosis_row(fits: &Fits, at: &AtScope, structure: &Structure, level: f64) -> DiagnosisRow {
    match at.d.winner {
        Some(w) => named_row(fits, at, w, level),
        None => unnamed_row(fits, at, structure, level),
    }
}

/// The row of a scope where candidate `w` wins (alone, or among rivals it cannot be told
/// apart from).
fn named_row(fits: &Fits, at: &AtScope, w: usize, level: f64) -> DiagnosisRow {
    let AtScope {
        scope,
        webs,
        ev,
        d,
        gains,
        params,
        ..
    } = *at;
    let id = |c: usize| fits.candidates[c].hypothesis.id().to_string();
    let g = gains[w];
    let mut evidence = cause_text(fits, w, ev, g, &params[w]);
    let separated: Vec<String> = d
        .separations
        .iter()
        .enumerate()
        .filter(|(k, _)| !d.confounded.contains(k))
        .filter_map(|(k, s)| s.filter(|s| s.p_value < level).map(|s| (k, s)))
        .map(|(k, s)| {
            let p = fmt_sim_p(s.p_value, evidence::SEPARATION_DRAWS);
            format!("{} (p {p})", id(k))
        })
        .collect();
    if !separated.is_empty() {
        evidence.push_str(&format!("; told apart from {}", separated.join(", ")));
    }
    if d.inherited {
        evidence =
            format!("named at dataset scope (at this web alone not significant, or not told apart from its rivals); {evidence}");
    }
    let (cause, confounded_with, parameters) = if d.confounded.is_empty() {
        (id(w), Vec::new(), params[w].clone())
    } else {
        let rivals: Vec<String> = d
            .confounded
            .iter()
            .map(|&k| {
                let s = d.separations[k].expect("a confounded rival was tested");
                let held_out = match (gains[k], gains[w]) {
                    (Some(r), Some(c)) if s.p_value < level => format!(
                        "; it predicts the held-out points better: RMSE {} against {}",
                        fmt_v(r.candidate),
                        fmt_v(c.candidate)
                    ),
                    (None, _) => unchecked(fits, k, webs),
                    _ => String::new(),
                };
                format!(
                    "{} (separation p {}, cosine of the effects {:.2}{held_out})",
                    id(k),
                    fmt_sim_p(s.p_value, evidence::SEPARATION_DRAWS),
                    s.cosine
                )
            })
            .collect();
        let next = d
            .confounded
            .first()
            .and_then(|&k| separating_point(fits, webs, w, k))
            .map_or(
                String::new(),
                |SeparatingPoint {
                     web_id: web,
                     speed,
                     gap,
                 }| {
                    format!(
                    "; of this design's points they differ most at {web}, {} m/s ({} σ apart): \
                     repeats there, or points beyond it in speed and tension, separate them",
                    fmt_v(speed),
                    fmt_v(gap)
                )
                },
            );
        evidence = format!(
            "ambiguous: {} and {} explain the data equally well on this design; {evidence}{next}",
            id(w),
            rivals.join(", ")
        );
        let mut all = vec![id(w)];
        all.extend(d.confounded.iter().map(|&k| id(k)));
        ("ambiguous".to_string(), all, Vec::new())
    };
    DiagnosisRow {
        scope: scope.to_string(),
        cause,
        confounded_with,
        parameters,
        statistic_of: Some(id(w)),
        statistic: Some(ev.candidates[w].statistic),
        p_adjusted: ev.candidates[w].p_adjusted,
        baseline_cv_rmse: g.map(|g| g.baseline),
        extended_cv_rmse: g.map(|g| g.candidate),
        gain_pct: g.map(|g| g.pct),
        covariate: None,
        evidence,
    }
}

/// The row of a scope where no candidate is named: the residual structure beyond the
/// noise, the best candidate, and what the design could have seen.
fn unnamed_row(fits: &Fits, at: &AtScope, structure: &Structure, level: f64) -> DiagnosisRow {
    let AtScope {
        scope,
        webs,
        ev,
        gains,
        fit_p,
        ..
    } = *at;
    // Nothing named: residual structure beyond the noise, and what could have been seen.
    // The best candidate has the least adjusted p; of those tied (at the simulation's
    // floor, say), the largest statistic, as the design's leading hypotheses are chosen.
    let best = (0..fits.candidates.len())
        .filter(|&c| ev.candidates[c].testable)
        .min_by(|&a, &b| {
            let (x, y) = (&ev.candidates[a], &ev.candidates[b]);
            x.p_adjusted
                .unwrap_or(1.0)
                .total_cmp(&y.p_adjusted.unwrap_or(1.0))
                .then(y.statistic.total_cmp(&x.statistic))
        });
    let (real, covariate, struct_txt) = structure_at(structure, scope, webs, level);
    let best_txt = best.map_or_else(
        || "no candidate is testable on this design".to_string(),
        |b| {
            let left =
                fit_p[b]
                    .filter(|p| *p < fit_level(fits, level))
                    .map_or(String::new(), |p| {
                        format!(
                            "; it leaves a misfit beyond the stated noise (fit p = {})",
                            fmt_p(p)
                        )
                    });
            format!(
                "best candidate {}{left}",
                cause_text(fits, b, ev, gains[b], &[])
            )
        },
    );
    let detect = detectability_text(fits, ev, at.detect);
    let evidence = if real {
        format!("{struct_txt}; no catalogue entry explains it ({best_txt}); {detect}")
    } else {
        format!("residuals consistent with the tester's noise ({struct_txt}); no candidate beats the baseline ({best_txt}); nothing is there beyond what {detect}")
    };
    DiagnosisRow {
        scope: scope.to_string(),
        cause: if real { "unexplained" } else { "none" }.to_string(),
        confounded_with: Vec::new(),
        parameters: Vec::new(),
        statistic_of: best.map(|b| fits.candidates[b].hypothesis.id().to_string()),
        statistic: best.map(|b| ev.candidates[b].statistic),
        p_adjusted: best.and_then(|b| ev.candidates[b].p_adjusted),
        baseline_cv_rmse: baseline_cv(fits, webs),
        extended_cv_rmse: best.and_then(|b| gains[b].map(|g| g.candidate)),
        gain_pct: best.and_then(|b| gains[b].map(|g| g.pct)),
        covariate: if real { covariate } else { None },
        evidence,
    }
}

/// Whether the baseline's residual structure at a scope is real, the covariate it
/// follows, and the tests in words.
fn structure_at(
    structure: &Structure,
    scope: &str,
    webs: &[usize],
    level: f64,
) -> (bool, Option<String>, String) {
    let web = (webs.len() == 1)
        .then(|| structure.per_web.iter().find(|w| w.web_id == scope))
        .flatten();
    match web {
        None => {
            let chi = structure.chi2.map_or_else(String::new, |c| {
                format!(
                    "chi2 = {:.1} on {:.0} dof (p_holm = {})",
                    c.statistic,
                    structure.chi2_dof,
                    fmt_p(structure.chi2_p_holm.unwrap_or(1.0))
                )
            });
            let cov = structure.covariate.map(str::to_string);
            let txt = match &cov {
                Some(c) => structure
                    .covariates
                    .iter()
                    .find(|t| t.covariate == c)
                    .map(|t| {
                        format!(
                            "residuals follow {c} (r = {:+.2}, p_holm = {}); {chi}",
                            t.r,
                            fmt_p(t.p_holm)
                        )
                    })
                    .unwrap_or_else(|| {
                        format!(
                            "residual signs cluster along {c} (runs p_holm = {}); {chi}",
                            fmt_p(structure.runs_p_holm.unwrap_or(1.0))
                        )
                    }),
                None if structure.real => {
                    format!("scatter beyond the tester's noise along no logged covariate; {chi}")
                }
                None => chi,
            };
            (structure.real, cov, txt)
        }
        Some(w) => {
            // A web's own structure: χ² and runs of its residuals (Holm over two).
            let chi = chi_square_test(&[w.chi2.sqrt()], w.points as f64 - 2.0);
            let fam = holm(&[chi.map(|c| c.p_value), w.runs.map(|r| r.p_value)]);
            let real = fam.iter().flatten().any(|p| *p < level);
            let cov = real
                .then(|| {
                    structure
                        .covariate
                        .map(str::to_string)
                        .or_else(|| fam[1].filter(|p| *p < level).map(|_| "speed".to_string()))
                })
                .flatten();
            let txt = match &cov {
                Some(c) => format!(
                    "residuals follow {c}; chi2 = {:.1} over {} points",
                    w.chi2, w.points
                ),
                None => format!("chi2 = {:.1} over {} points", w.chi2, w.points),
            };
            (real, cov, txt)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// Every ladder value on the detected side of a bound reaches the target, and the
    /// ladder value next to the bound on the other side does not (the bound is not loose
    /// by a whole step), on random ladders: one-sided ones that dip on the way up, and
    /// two-sided ones with a minimum inside.
    #[test]
    fn a_detection_bound_holds_at_every_ladder_value_beyond_it() {
        let mut rng = Rng::new(17);
        let target = 13.9;
        let (mut dips, mut bands) = (0, 0);
        for trial in 0..2000 {
            let n = 4 + trial % 9;
            let s: Vec<f64> = (0..n).map(|j| 10f64.powf(j as f64 / 2.0 - 20.0)).collect();
            let two = trial % 2 == 1;
            let m = if two { (trial / 2) % n } else { 0 };
            // λ grows away from m with noise on the log scale (a dip now and then).
            let lam: Vec<f64> = (0..n)
                .map(|j| {
                    let d = (j as f64 - m as f64).abs();
                    (1.2 * d + 1.0 * rng.normal()).exp() * 1.5
                })
                .collect();
            let pts: Vec<(f64, f64)> = s.iter().copied().zip(lam.iter().copied()).collect();
            let d = if two {
                two_sided(&pts, target)
            } else {
                Detectable {
                    above: detected_above(&pts, target, true),
                    below: None,
                }
            };
            if let Some(a) = d.above {
                for &(x, l) in &pts {
                    if x >= a * (1.0 + 1e-12) {
                        assert!(l >= target, "trial {trial}: λ {l} at {x} above {a}");
                    }
                }
                // The last ladder value below the target lies below the bound.
                let lowest_ok = pts.iter().rposition(|p| p.1 < target);
                if let Some(k) = lowest_ok {
                    assert!(pts[k].0 < a, "trial {trial}");
                    if pts[..k].iter().any(|p| p.1 >= target) && !two {
                        dips += 1;
                    }
                }
            } else {
                assert!(
                    pts.last().unwrap().1 < target,
                    "trial {trial}: top detected, no bound"
                );
            }
            if let Some(b) = d.below {
                bands += 1;
                // The first ladder value below the target lies above the bound.
                let k = pts.iter().position(|p| p.1 < target).expect("a band");
                assert!(pts[k].0 > b, "trial {trial}");
                for &(x, l) in &pts {
                    if x <= b * (1.0 - 1e-12) {
                        assert!(l >= target, "trial {trial}: λ {l} at {x} below {b}");
                    }
                }
                assert!(
                    d.above.is_none_or(|a| a > b),
                    "trial {trial}: an empty band"
                );
            }
        }
        // The cases that matter occurred: ladders that cross the target and fall back
        // below it (the first crossing would be wrong there), and bands on both sides.
        assert!(dips > 50, "{dips} dips");
        assert!(bands > 200, "{bands} bands");
    }

    #[test]
    fn friction_loads_band_about_n_1_is_the_closed_forms_on_each_side() {
        // λ = c_side (n − 1)²: √λ is linear in n, so the interpolated bound is exact,
        // n = 1 ± √(target / c_side), each side with its own curvature; a side without
        // ladder values has no bound, and one whose farthest value is short neither.
        let target = 13.9;
        let ladder = [0.5, 0.7, 0.8, 0.9, 0.95, 1.05, 1.1, 1.2, 1.4, 1.7, 2.0];
        let lam = |n: f64| if n < 1.0 { 900.0 } else { 400.0 } * (n - 1.0).powi(2);
        let pts: Vec<(f64, f64)> = ladder.iter().map(|&n| (n, lam(n))).collect();
        let d = about_one(&pts, target);
        let (lo, hi) = (1.0 - (target / 900.0).sqrt(), 1.0 + (target / 400.0).sqrt());
        assert!(
            (d.below.unwrap() - lo).abs() < 1e-12,
            "{:?} against {lo}",
            d.below
        );
        assert!(
            (d.above.unwrap() - hi).abs() < 1e-12,
            "{:?} against {hi}",
            d.above
        );
        let upper: Vec<_> = pts.iter().copied().filter(|p| p.0 > 1.0).collect();
        assert_eq!(about_one(&upper, target).below, None);
        let short: Vec<_> = pts.iter().copied().filter(|p| p.0 > 0.9).collect();
        assert_eq!(
            about_one(&short, target).below,
            None,
            "0.95 is not detected"
        );
        assert!(about_one(&short, target).above.is_some());
    }

    #[test]
    fn a_greenwood_tripp_ladder_is_detected_on_both_sides_of_the_parabolic_law() {
        // λ along contact-gt's σ ladder on a 3 × 10 design (seed 7015 of the power study,
        // noise-free, 2026-12-25): the law nearest the parabolic one, at 2.5 µm, is not
        // detected; σ ≤ 1.5 µm and σ ≥ 3 µm are.
        let pts: Vec<(f64, f64)> = [
            (0.25, 2456.1),
            (0.5, 609.7),
            (0.75, 187.5),
            (1.0, 100.2),
            (1.5, 19.70),
            (2.0, 9.436),
            (2.5, 7.747),
            (3.0, 21.58),
            (4.0, 151.7),
            (5.0, 415.5),
        ]
        .iter()
        .map(|&(s, l)| (s * 1e-6, l))
        .collect();
        let d = two_sided(&pts, 13.92);
        let (a, b) = (d.above.unwrap() * 1e6, d.below.unwrap() * 1e6);
        assert!(
            (1.5..2.0).contains(&b) && (2.5..3.0).contains(&a),
            "{b} {a}"
        );
        // Interpolated in √λ against ln σ: √13.92 between √19.70 and √9.436.
        let f = (13.92f64.sqrt() - 19.70f64.sqrt()) / (9.436f64.sqrt() - 19.70f64.sqrt());
        assert!((b - (1.5f64.ln() + f * (2.0f64 / 1.5).ln()).exp()).abs() < 1e-9);
    }
}
