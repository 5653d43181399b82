//! Profile likelihood of a two-parameter fit about the best point found, over the whole
//! allowed range.
//!
//! For each value of one parameter on a fine axis spanning its range, the other parameter
//! is minimised over its whole range (a coarse scan, the previous axis value's optimum as
//! a further candidate, then Brent's method in the bracket around the best candidate).
//! The axis is walked outward from the best point so that consecutive minimisations
//! (and the solver's warm starts) stay close. The interval is where the
//! profile stays within Δχ² of its minimum; an end is open (None) when the profile does
//! not rise that far before the range bound, and a parameter is determined only when both
//! ends close inside the range.

/// Points of the coarse scan over the free parameter's range.
pub const COARSE_POINTS: usize = 5;
/// Brent's method stops when the bracket about the minimum is about 4× this fraction of
/// the bracket the coarse scan gave (the resolution nine golden-section steps reached).
pub const BRENT_TOLERANCE: f64 = 0.003;
/// Distance inside a bound, in Brent tolerances, of the probe that decides whether a
/// minimum found on the bound is one (Brent's own final resolution is about 2 of them).
pub const BOUND_PROBE: f64 = 2.0;
/// Most evaluations after the coarse scan (as many as nine golden-section steps took).
pub const BRENT_EVALUATIONS: usize = 11;

/// One profile point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProfilePoint {
    /// Value of the profiled parameter.
    pub value: f64,
    /// min over the other parameter of χ² (None when every trial failed).
    pub chi2: Option<f64>,
    /// The other parameter at that minimum.
    pub other: f64,
}

/// 1-D minimisation of `g` over [lo, hi] (in `log` coordinates when asked), with an extra
/// candidate `hint`: coarse scan, then Brent's method in the bracket about the best
/// candidate, started from the three scan values that bracket it.
pub fn minimise_1d(
    g: &mut dyn FnMut(f64) -> Option<f64>,
    lo: f64,
    hi: f64,
    log: bool,
    hint: Option<f64>,
) -> Option<(f64, f64)> {
    type Map = fn(f64) -> f64;
    let (to, from): (Map, Map) = if log {
        (f64::ln, f64::exp)
    } else {
        (|x| x, |x| x)
    };
    let (u0, u1) = (to(lo), to(hi));
    let mut cand: Vec<(f64, Option<f64>)> = (0..COARSE_POINTS)
        .map(|k| u0 + (u1 - u0) * k as f64 / (COARSE_POINTS - 1) as f64)
        .map(|u| (u, None))
        .collect();
    let tiny = 1e-12 * (u1 - u0).abs().max(1e-300);
    let hint = hint.filter(|h| *h >= lo && *h <= hi).map(to);
    if let Some(h) = hint {
        cand.push((h, None));
    }
    cand.sort_by(|a, b| a.0.total_cmp(&b.0));
    cand.dedup_by(|a, b| (a.0 - b.0).abs() <= tiny);
    // The hint (the neighbouring profile point's optimum) first, then the scan outward
    // from it: each solve starts from a neighbour's solution.
    let start = hint.map_or(0, |h| {
        (0..cand.len())
            .min_by(|&a, &b| (cand[a].0 - h).abs().total_cmp(&(cand[b].0 - h).abs()))
            .unwrap_or(0)
    });
    let order: Vec<usize> = std::iter::once(start)
        .chain((start + 1..cand.len()).chain((0..start).rev()))
        .collect();
    for k in order {
        cand[k].1 = g(from(cand[k].0).clamp(lo, hi));
    }
    let k = (0..cand.len())
        .filter(|&k| cand[k].1.is_some())
        .min_by(|&a, &b| {
            cand[a]
                .1
                .unwrap_or(f64::MAX)
                .total_cmp(&cand[b].1.unwrap_or(f64::MAX))
        })?;
    let value = |c: &(f64, Option<f64>)| (c.0, c.1.unwrap_or(f64::MAX));
    let mut below = value(&cand[k.saturating_sub(1)]);
    let mut above = value(&cand[(k + 1).min(cand.len() - 1)]);
    let mut best = value(&cand[k]);
    let tol = BRENT_TOLERANCE * (above.0 - below.0).abs();
    let mut h = |u: f64| g(from(u).clamp(lo, hi)).unwrap_or(f64::MAX);
    // Best candidate on a bound: a probe just inside tells whether g rises from there
    // (the bound is the minimum; Brent would spend all its evaluations closing in on
    // it) or falls (the minimum is inside: Brent from the probe).
    let last = cand.len() - 1;
    if (k == 0 || k == last) && last > 0 {
        let inward = if k == 0 { 1.0 } else { -1.0 };
        let u = best.0 + inward * BOUND_PROBE * tol;
        let probe = (u, h(u));
        if probe.1 >= best.1 {
            return Some((from(best.0).clamp(lo, hi), best.1));
        }
        if k == 0 {
            below = best;
        } else {
            above = best;
        }
        best = probe;
    }
    let (u, v) = brent(&mut h, below, above, best, tol, BRENT_EVALUATIONS);
    Some((from(u).clamp(lo, hi), v))
}

/// Brent's minimisation (Brent 1973, ch. 5: parabolic interpolation through the three
/// best points, golden section when the parabola is not trusted) of `h` on the bracket
/// [a.0, b.0] about `x` (all three with known values), to the absolute tolerance `tol`,
/// at most `max_evals` evaluations. Returns the best point found.
fn brent(
    h: &mut dyn FnMut(f64) -> f64,
    a: (f64, f64),
    b: (f64, f64),
    x: (f64, f64),
    tol: f64,
    max_evals: usize,
) -> (f64, f64) {
    const CGOLD: f64 = 0.381_966_011_250_105_1;
    let (mut lo, mut hi) = (a.0, b.0);
    let (mut x, mut fx) = x;
    // w: second best, v: the previous w; start them at the bracket ends.
    let ((mut w, mut fw), (mut v, mut fv)) = if a.1 <= b.1 { (a, b) } else { (b, a) };
    if hi - lo <= tol {
        return (x, fx);
    }
    // Allow a parabolic first step: the step before last is taken as the whole bracket.
    let (mut d, mut e) = (hi - lo, hi - lo);
    for _ in 0..max_evals {
        let xm = 0.5 * (lo + hi);
        let tol2 = 2.0 * tol;
        if (x - xm).abs() <= tol2 - 0.5 * (hi - lo) {
            break;
        }
        let mut parabolic = false;
        if e.abs() > tol {
            let r = (x - w) * (fx - fv);
            let q = (x - v) * (fx - fw);
            let mut p = (x - v) * q - (x - w) * r;
            let mut q = 2.0 * (q - r);
            if q > 0.0 {
                p = -p;
            } else {
                q = -q;
            }
            let e_before = e;
            // Trusted when it lands inside the bracket and moves less than half the step
            // before last (NaN from failed evaluations fails every test).
            if p.abs() < (0.5 * q * e_before).abs() && p > q * (lo - x) && p < q * (hi - x) {
                e = d;
                d = p / q;
                let u = x + d;
                if u - lo < tol2 || hi - u < tol2 {
                    d = tol.copysign(xm - x);
                }
                parabolic = true;
            }
        }
        if !parabolic {
            e = if x >= xm { lo - x } else { hi - x };
            d = CGOLD * e;
        }
        let u = if d.abs() >= tol {
            x + d
        } else {
            x + tol.copysign(d)
        };
        let fu = h(u);
        if fu <= fx {
            if u >= x {
                lo = x;
            } else {
                hi = x;
            }
            (v, fv) = (w, fw);
            (w, fw) = (x, fx);
            (x, fx) = (u, fu);
        } else {
            if u < x {
                lo = u;
            } else {
                hi = u;
            }
            if fu <= fw || w == x {
                (v, fv) = (w, fw);
                (w, fw) = (u, fu);
            } else if fu <= fv || v == x || v == w {
                (v, fv) = (u, fu);
            }
        }
    }
    (x, fx)
}

/// The profile of χ²(x, y) along x over `axis`, about the best point (x*, y*, χ²*):
/// `chi2(x, y)`; y is minimised over [y_lo, y_hi] (log coordinates when `log_y`).
/// Returns the profile points sorted by x, the best point included.
pub fn profile(
    chi2: &mut dyn FnMut(f64, f64) -> Option<f64>,
    best: (f64, f64, f64),
    axis: &[f64],
    y_range: (f64, f64),
    log_y: bool,
) -> Vec<ProfilePoint> {
    let mut out = vec![ProfilePoint {
        value: best.0,
        chi2: Some(best.2),
        other: best.1,
    }];
    let above: Vec<f64> = axis.iter().copied().filter(|v| *v > best.0).collect();
    let mut below: Vec<f64> = axis.iter().copied().filter(|v| *v < best.0).collect();
    below.reverse();
    for side in [above, below] {
        let mut hint = best.1;
        for x in side {
            let r = minimise_1d(&mut |y| chi2(x, y), y_range.0, y_range.1, log_y, Some(hint));
            if let Some((y, _)) = r {
                hint = y;
            }
            out.push(ProfilePoint {
                value: x,
                chi2: r.map(|r| r.1),
                other: r.map_or(f64::NAN, |r| r.0),
            });
        }
    }
    out.sort_by(|a, b| a.value.total_cmp(&b.value));
    out
}

/// The Δχ² interval of a profile: (low, high, rise), an end None where the profile does
/// not rise by `delta` before the range bound; `rise` is the profile's total rise.
pub fn interval(points: &[ProfilePoint], delta: f64) -> (Option<f64>, Option<f64>, f64) {
    let pts: Vec<(f64, f64)> = points
        .iter()
        .filter_map(|p| p.chi2.map(|c| (p.value, c)))
        .collect();
    super::profile_interval(&pts, delta)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn profile_of_a_correlated_quadratic_matches_the_closed_form() {
        // χ² = (x, y) C⁻¹ (x, y)ᵀ with unit variances and correlation 0.8: the profile in
        // x is x²/1 (the marginal variance), so Δχ² = 3.84 at x = ±1.96, although the
        // conditional width at y = 0 is only ±1.96·0.6.
        let rho: f64 = 0.8;
        let mut f = |x: f64, y: f64| Some((x * x - 2.0 * rho * x * y + y * y) / (1.0 - rho * rho));
        let axis: Vec<f64> = (0..41).map(|k| -4.0 + 0.2 * k as f64).collect();
        let p = profile(&mut f, (0.0, 0.0, 0.0), &axis, (-10.0, 10.0), false);
        for q in &p {
            assert!((q.chi2.unwrap() - q.value * q.value).abs() < 1e-3, "{q:?}");
        }
        let (lo, hi, _) = interval(&p, 3.84);
        assert!((lo.unwrap() + 1.96).abs() < 0.02 && (hi.unwrap() - 1.96).abs() < 0.02);
    }

    #[test]
    fn an_end_at_the_range_bound_is_open() {
        // Best point at the upper bound of x: the upper end cannot close.
        let mut f = |x: f64, y: f64| Some((x - 5.0).powi(2) + (y.ln() - 1.0).powi(2));
        let axis: Vec<f64> = (0..11).map(|k| k as f64 * 0.5).collect();
        let p = profile(&mut f, (5.0, 1f64.exp(), 0.0), &axis, (0.1, 100.0), true);
        let (lo, hi, _) = interval(&p, 3.84);
        assert!(hi.is_none());
        assert!(
            (lo.unwrap() - (5.0 - 3.84f64.sqrt())).abs() < 0.05,
            "{lo:?}"
        );
    }
}
