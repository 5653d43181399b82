//! Reductions of the instrument logs to the quantities the model needs: traction limits
//! per ramp (μd), low-speed static and kinetic friction, and the stack-compression curve
//! (pressure against compression per ply) that the β regression of
//! [`crate::stats::contact`] fits.

use crate::ingest::{CompressionLog, FrictionLog, TractionLog};
use crate::stats::summary::{summarize, Summary};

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
