//! Reductions of the instrument logs to the quantities the model needs:
//! traction limits per ramp (μd), low-speed static and kinetic friction, and the
//! stack-compression regression for the contact compliance β.

use super::summary::{summarize, t975, Summary};
use crate::ingest::{CompressionLog, FrictionLog, TractionLog};

/// Relative disagreement between logged torque and (Te − Ti)·R that is reported.
pub const TORQUE_TOLERANCE: f64 = 0.05;

/// One torque ramp at its traction limit.
#[derive(Debug, Clone, PartialEq)]
pub struct RampLimit {
    pub ramp: i64,
    /// Interpolated time of slip onset (s).
    pub time_s: f64,
    /// μd = ln(Te/Ti)/θ at the onset.
    pub mu_d: f64,
    pub exit_tension_n: f64,
    pub entry_tension_n: f64,
    /// Logged torque at the onset (N·m) and (Te − Ti)·R from the load cells.
    pub torque_n_m: f64,
    pub torque_from_tensions_n_m: f64,
    /// Line of the first sample at or past the threshold.
    pub line: usize,
}

/// A ramp that did not give a usable traction limit.
#[derive(Debug, Clone, PartialEq)]
pub struct RampProblem {
    pub ramp: i64,
    pub line: usize,
    pub reason: String,
    /// Logged torque over (Te − Ti)·R at the onset, for a ramp that failed the torque
    /// check (None: the ramp never slipped).
    pub torque_ratio: Option<f64>,
}

/// A traction test point reduced.
#[derive(Debug, Clone, PartialEq)]
pub struct TractionPoint {
    pub limits: Vec<RampLimit>,
    pub problems: Vec<RampProblem>,
    pub mu_d: Option<Summary>,
    /// Mean over ramps of (Te + Ti)/2 per unit width at the onset (N/m).
    pub mid_wrap_tension_n_per_m: Option<f64>,
    /// Mean web speed at the onsets (m/s).
    pub measured_speed_m_per_s: Option<f64>,
}

/// Slip onset of each ramp, μd there, the torque check, and the mean over ramps.
/// With `roller_radius_m` NaN (roller unknown) the torque check is skipped.
pub fn reduce_traction(log: &TractionLog, roller_radius_m: f64) -> TractionPoint {
    let mut limits = Vec::new();
    let mut problems = Vec::new();
    let mut speeds = Vec::new();
    let n = log.time_s.len();
    let mut start = 0;
    while start < n {
        let ramp = log.ramp[start];
        let mut end = start;
        while end < n && log.ramp[end] == ramp {
            end += 1;
        }
        let slip = |k: usize| (log.web_speed[k] - log.roller_speed[k]) / log.web_speed[k];
        match (start..end).find(|&k| slip(k) >= log.slip_threshold) {
            None => problems.push(RampProblem {
                ramp,
                line: log.lines[end - 1],
                reason: format!(
                    "ramp {ramp} never reaches the slip threshold {} (max slip {:.2e})",
                    log.slip_threshold,
                    (start..end).map(slip).fold(f64::NEG_INFINITY, f64::max)
                ),
                torque_ratio: None,
            }),
            Some(k) => {
                // Interpolate linearly between the last sample below and the first at or
                // above the threshold.
                let f = if k > start {
                    let (s0, s1) = (slip(k - 1), slip(k));
                    ((log.slip_threshold - s0) / (s1 - s0)).clamp(0.0, 1.0)
                } else {
                    1.0
                };
                let j = if k > start { k - 1 } else { k };
                let lerp = |v: &[f64]| v[j] + f * (v[k] - v[j]);
                let te = lerp(&log.exit_tension_n);
                let ti = lerp(&log.entry_tension_n);
                let torque = lerp(&log.torque_n_m);
                let from_tensions = (te - ti) * roller_radius_m;
                let limit = RampLimit {
                    ramp,
                    time_s: lerp(&log.time_s),
                    mu_d: (te / ti).ln() / log.wrap_angle,
                    exit_tension_n: te,
                    entry_tension_n: ti,
                    torque_n_m: torque,
                    torque_from_tensions_n_m: from_tensions,
                    line: log.lines[k],
                };
                // Torque consistency: relative to the larger of the two, with a floor of
                // 1 % of Te·R so that a near-zero traction limit is not judged on noise.
                let scale = torque
                    .abs()
                    .max(from_tensions.abs())
                    .max(0.01 * te * roller_radius_m);
                if roller_radius_m.is_finite()
                    && (torque - from_tensions).abs() > TORQUE_TOLERANCE * scale
                {
                    problems.push(RampProblem {
                        ramp,
                        line: log.lines[k],
                        reason: format!(
                            "ramp {ramp}: torque {torque:.4} N m disagrees with (Te - Ti) R = {from_tensions:.4} N m by more than 5 %"
                        ),
                        torque_ratio: Some(torque / from_tensions),
                    });
                } else {
                    speeds.push(lerp(&log.web_speed));
                    limits.push(limit);
                }
            }
        }
        start = end;
    }
    let mus: Vec<f64> = limits.iter().map(|l| l.mu_d).collect();
    let w = log.web_width_m;
    let ta: Vec<f64> = limits
        .iter()
        .map(|l| 0.5 * (l.exit_tension_n + l.entry_tension_n) / w)
        .collect();
    TractionPoint {
        mu_d: summarize(&mus),
        mid_wrap_tension_n_per_m: summarize(&ta).map(|s| s.mean),
        measured_speed_m_per_s: summarize(&speeds).map(|s| s.mean),
        limits,
        problems,
    }
}

/// Low-speed friction of one strip.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrictionResult {
    /// From the breakaway peak: ln(max high / low)/θ.
    pub mu_static: f64,
    /// Mean and std of ln(high/low)/θ over the steady part.
    pub mu_kinetic: f64,
    pub mu_kinetic_std: f64,
    pub steady_samples: usize,
    pub peak_time_s: f64,
}

/// Static coefficient from the breakaway peak (the maximum of the first half of the
/// record); kinetic from the steady part: the samples after the peak once the tension
/// has settled (from the first sample after the peak that is within the band of the
/// final 50 %), mean and standard deviation.
pub fn reduce_friction(log: &FrictionLog) -> Option<FrictionResult> {
    let n = log.time_s.len();
    if n < 4 {
        return None;
    }
    let mu = |t: f64| (t / log.low_side_tension_n).ln() / log.wrap_angle;
    let half = n / 2;
    let (kpeak, peak) = log.high_side_tension_n[..half.max(1)]
        .iter()
        .enumerate()
        .fold(
            (0, f64::NEG_INFINITY),
            |a, (k, &v)| if v > a.1 { (k, v) } else { a },
        );
    let tail = &log.high_side_tension_n[n - n / 2..];
    let tail_max = tail.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let settle = (kpeak + 1..n)
        .find(|&k| log.high_side_tension_n[k] <= tail_max)
        .unwrap_or(n - n / 2);
    let steady: Vec<f64> = log.high_side_tension_n[settle..]
        .iter()
        .map(|&t| mu(t))
        .collect();
    let s = summarize(&steady)?;
    Some(FrictionResult {
        mu_static: mu(peak),
        mu_kinetic: s.mean,
        mu_kinetic_std: s.std.unwrap_or(0.0),
        steady_samples: steady.len(),
        peak_time_s: log.time_s[kpeak],
    })
}

/// Pressure (Pa) and compression per ply (m) of a stack test.
pub fn compression_curve(log: &CompressionLog) -> (Vec<f64>, Vec<f64>) {
    let area = log.specimen_length_m * log.specimen_width_m;
    let p = log.load_n.iter().map(|l| l / area).collect();
    let d = log
        .displacement_m
        .iter()
        .zip(&log.load_n)
        .map(|(d, l)| (d - log.machine_compliance_m_per_n * l) / log.plies as f64)
        .collect();
    (p, d)
}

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
