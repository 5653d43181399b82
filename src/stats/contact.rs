//! The contact parameters from measurements, as numbers: the engagement height of a
//! surface from its peak and ten-point heights (eq. 12), how two combine (eq. 13) and the
//! paper's rule choosing between them, and the stack-compression regressions for β.

use super::summary::t975;

/// β of the parabolic law with α given: P = β (1 − h/α)², h = α − d (d = compression
/// per ply from zero load), i.e. P = β (d/α)², linear least squares in β.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BetaFit {
    pub beta_pa: f64,
    pub beta_ci95_pa: f64,
    /// Root-mean-square residual (Pa).
    pub rms_residual_pa: f64,
    pub points: usize,
}

pub fn fit_beta(pressure: &[f64], compression: &[f64], alpha_m: f64) -> Option<BetaFit> {
    let q: Vec<f64> = compression
        .iter()
        .map(|d| (d.max(0.0) / alpha_m).powi(2))
        .collect();
    let n = q.len();
    let sqq: f64 = q.iter().map(|v| v * v).sum();
    if n < 2 || sqq <= 0.0 {
        return None;
    }
    let beta = q.iter().zip(pressure).map(|(a, p)| a * p).sum::<f64>() / sqq;
    let ssr: f64 = q
        .iter()
        .zip(pressure)
        .map(|(a, p)| (p - beta * a).powi(2))
        .sum();
    let s2 = ssr / (n - 1) as f64;
    Some(BetaFit {
        beta_pa: beta,
        beta_ci95_pa: t975(n - 1) * (s2 / sqq).sqrt(),
        rms_residual_pa: (ssr / n as f64).sqrt(),
        points: n,
    })
}

/// The two-parameter fit of eq. 3 to a curve measured from zero load. With h = α − d
/// the law is P = (β/α²) d²: only the curvature β/α² is determined, α and β are not
/// separately identifiable from the curve. The fit reports that curvature with its
/// interval and the exponent m of a free power law P = K d^m (fitted in log–log above
/// 10 % of the peak pressure) as a check of the parabolic shape (m = 2 for eq. 3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurvatureFit {
    pub beta_over_alpha2_pa_per_m2: f64,
    pub ci95: f64,
    pub power_law_exponent: f64,
}

pub fn fit_curvature(pressure: &[f64], compression: &[f64]) -> Option<CurvatureFit> {
    let one = fit_beta(pressure, compression, 1.0)?;
    // log P = log K + m log d over the points above 10 % of the peak pressure, where
    // load-cell noise is small against the load (near zero load it biases m low).
    let pmax = pressure.iter().cloned().fold(0.0, f64::max);
    let pts: Vec<(f64, f64)> = compression
        .iter()
        .zip(pressure)
        .filter(|(d, p)| **d > 0.0 && **p > 0.1 * pmax)
        .map(|(d, p)| (d.ln(), p.ln()))
        .collect();
    let n = pts.len() as f64;
    if n < 3.0 {
        return None;
    }
    let (mx, my) = (
        pts.iter().map(|p| p.0).sum::<f64>() / n,
        pts.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    Some(CurvatureFit {
        beta_over_alpha2_pa_per_m2: one.beta_pa,
        ci95: one.beta_ci95_pa,
        power_law_exponent: sxy / sxx,
    })
}

/// How two engagement heights combine (eq. 13).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CompositeRule {
    Sum,
    Rms,
    Max,
}

impl CompositeRule {
    pub fn name(self) -> &'static str {
        match self {
            CompositeRule::Sum => "sum",
            CompositeRule::Rms => "rms",
            CompositeRule::Max => "max",
        }
    }

    pub fn combine(self, a_roller: f64, a_web: f64) -> f64 {
        match self {
            CompositeRule::Sum => a_roller + a_web,
            CompositeRule::Rms => (a_roller * a_roller + a_web * a_web).sqrt(),
            CompositeRule::Max => a_roller.max(a_web),
        }
    }
}

/// The paper's selection rule for a roller with high Rz/Rpm: sum when the web's Rz/Rpm
/// lies in [1.1, 1.4), rms in [1.4, 1.8] (the paper's boundaries overlap at 1.4, where
/// it chose rms for web 5). None where the rule does not apply. Ratios are rounded to
/// the paper's one decimal first, as its Table 5 prints them.
pub fn select_rule(web_ratio: f64) -> Option<CompositeRule> {
    let r = (web_ratio * 10.0).round() / 10.0;
    if (1.1..1.4).contains(&r) {
        Some(CompositeRule::Sum)
    } else if (1.4..=1.8).contains(&r) {
        Some(CompositeRule::Rms)
    } else {
        None
    }
}

/// Engagement height of one surface from its peak and ten-point heights (eq. 12):
/// α = Rpm + (Rz − Rpm)/(Rz/Rpm).
pub fn engagement_height(rpm: f64, rz: f64) -> f64 {
    rpm + (rz - rpm) / (rz / rpm)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq12_limits_and_table5_roller() {
        // Roller of Table 3: Rpm 1.44, Rz 7.67 -> α_r = 2.61 (Table 5).
        assert!((engagement_height(1.44, 7.67) - 2.61).abs() < 0.005);
        // α → Rpm for Rz/Rpm → 1, 1.5 (Rz + Rpm)/... = 0.5(Rz + Rpm) for Rz = 2 Rpm.
        assert!((engagement_height(1.0, 1.0) - 1.0).abs() < 1e-12);
        assert!((engagement_height(1.0, 2.0) - 1.5).abs() < 1e-12);
        assert!((engagement_height(1.0, 1e6) - 2.0).abs() < 1e-5);
    }

    #[test]
    fn beta_regression_recovers_a_parabola() {
        let alpha = 3.8e-6;
        let d: Vec<f64> = (1..40).map(|k| k as f64 * 0.1e-6).collect();
        let p: Vec<f64> = d.iter().map(|x| 12_500.0 * (x / alpha).powi(2)).collect();
        let f = fit_beta(&p, &d, alpha).unwrap();
        assert!((f.beta_pa - 12_500.0).abs() < 1e-6);
        let c = fit_curvature(&p, &d).unwrap();
        assert!((c.power_law_exponent - 2.0).abs() < 1e-9);
        assert!((c.beta_over_alpha2_pa_per_m2 * alpha * alpha - 12_500.0).abs() < 1e-6);
    }
}
