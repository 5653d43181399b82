//! Groove sizing (`webtraction roller`): which circumferential grooves keep a fitted web's
//! traction up to a line speed, searched over a stated manufacturable range, beside the
//! rule of thumb "traction is kept while the film is at most 3 × the composite
//! roughness".
//!
//! The search range ([`PITCHES_M`], [`WIDTHS_M`], [`DEPTHS_M`]): pitch 1, 2, 3, 5, 8, 12
//! and 20 mm; groove width 0.3, 0.5, 1, 2, 3 and 5 mm; depth 0.1, 0.25, 0.5 and 1 mm; every
//! combination whose land P − g is at least the groove width (116 designs).
//!
//! A design keeps traction when, at the line's tension T (fixed) and with the web's
//! fitted α, β and μ0, μm ≥ F·μ0 at every speed of a log scan from [`SCAN_START_M_PER_S`]
//! up to V ([`SCAN_POINTS`] speeds, continuation from one to the next). Its margin is the
//! speed where μm falls to F·μ0: the scan goes on to [`SCAN_TOP_FACTOR`] × V and the
//! crossing is bisected in log V with the solver to 0.5 %; beyond that top the margin is
//! reported as "above". A design the model refuses (the web would sag into its grooves,
//! [`crate::physics::GrooveSag`]) or whose solve fails is reported with the error, never
//! listed as keeping traction.
//!
//! The rule of thumb compares the film over the lands (the model's mid-wrap clearance at
//! V, the same solve) with 3·Rq, Rq = sqrt(Sq_web² + Sq_roller²) from the measured maps
//! (the lands have the smooth roller's finish); it is unknown without roughness maps.

use crate::physics::{Case, GroovePressure, Grooves, Simulator, TensionRule};
use crate::units::longest_first;

/// Groove pitches searched (m).
pub const PITCHES_M: [f64; 7] = [1e-3, 2e-3, 3e-3, 5e-3, 8e-3, 12e-3, 20e-3];
/// Groove widths searched (m).
pub const WIDTHS_M: [f64; 6] = [0.3e-3, 0.5e-3, 1e-3, 2e-3, 3e-3, 5e-3];
/// Groove depths searched (m).
pub const DEPTHS_M: [f64; 4] = [0.1e-3, 0.25e-3, 0.5e-3, 1e-3];
/// First speed of each design's scan (m/s).
pub const SCAN_START_M_PER_S: f64 = 0.05;
/// Speeds of the scan from [`SCAN_START_M_PER_S`] to V.
pub const SCAN_POINTS: usize = 16;
/// The margin is looked for up to this multiple of V.
pub const SCAN_TOP_FACTOR: f64 = 4.0;
/// The rule of thumb: traction kept while the film is at most this many composite Rq.
pub const RULE_ROUGHNESS_MULTIPLE: f64 = 3.0;

/// Every design of the search range, in listing order: fewest grooves (largest pitch)
/// first, then shallowest, then narrowest.
pub fn search_range() -> Vec<Grooves> {
    let mut out = Vec::new();
    for &p in PITCHES_M.iter().rev() {
        for &d in &DEPTHS_M {
            for &g in &WIDTHS_M {
                if p - g >= g - 1e-12 {
                    out.push(Grooves::try_new(p, g, d).expect("the range is valid"));
                }
            }
        }
    }
    out
}

/// What one roller (a design, or the smooth roller) does for the web.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignResult {
    /// None: the smooth (nonvented) roller of the fit.
    pub grooves: Option<Grooves>,
    /// The groove-pressure branch the model took (None: smooth roller).
    pub branch: Option<GroovePressure>,
    /// μm/μ0 at V (None when a solve failed).
    pub mu_ratio_at_speed: Option<f64>,
    /// Lowest μm/μ0 over the scan up to V.
    pub min_mu_ratio: Option<f64>,
    /// μm ≥ F·μ0 at every speed up to V.
    pub keeps: bool,
    /// Speed (m/s) where μm falls to F·μ0, when at most `SCAN_TOP_FACTOR` × V.
    pub loss_speed: Option<f64>,
    /// The scan reached `SCAN_TOP_FACTOR` × V with μm ≥ F·μ0.
    pub loss_speed_above_top: bool,
    /// Mid-wrap clearance over the lands at V (m).
    pub land_film: Option<f64>,
    /// The rule of thumb's verdict (None without a composite roughness).
    pub rule_keeps: Option<bool>,
    /// Newton iterations of all solves of this design.
    pub newton_iterations: usize,
    /// Why the model refused the design or a solve failed.
    pub error: Option<String>,
}

/// The question: a web case (its fitted contact, μ0, on the fit roller), the line.
#[derive(Debug, Clone)]
pub struct SizingRequest {
    /// The web on its smooth fit roller with the fitted (α, β) and μ0.
    pub case: Case,
    /// Line speed V (m/s).
    pub speed: f64,
    /// Fraction F of μ0 to keep.
    pub keep: f64,
    /// Web tension at the roller (N/m).
    pub tension: f64,
    /// Composite Rq (m) of web and roller, when measured.
    pub composite_rq: Option<f64>,
}

/// The answer: the smooth roller, then every design of the range in listing order.
#[derive(Debug, Clone)]
pub struct Sizing {
    pub smooth: DesignResult,
    pub designs: Vec<DesignResult>,
}

impl Sizing {
    /// The designs that keep traction to V, in listing order.
    pub fn keeping(&self) -> impl Iterator<Item = &DesignResult> {
        self.designs.iter().filter(|d| d.keeps)
    }
}

/// The speeds of the scan: log-spaced from the start to V (the last exactly V), then on
/// to `SCAN_TOP_FACTOR` × V at the same ratio.
fn scan_speeds(speed: f64) -> (Vec<f64>, Vec<f64>) {
    let start = SCAN_START_M_PER_S.min(0.5 * speed);
    let n = SCAN_POINTS;
    let ratio = (speed / start).powf(1.0 / (n - 1) as f64);
    let up: Vec<f64> = (0..n)
        .map(|k| {
            if k + 1 == n {
                speed
            } else {
                start * ratio.powi(k as i32)
            }
        })
        .collect();
    let top = SCAN_TOP_FACTOR * speed;
    let steps = ((top / speed).ln() / ratio.ln()).ceil().max(1.0) as usize;
    let beyond = (1..=steps)
        .map(|k| (speed * ratio.powi(k as i32)).min(top))
        .collect();
    (up, beyond)
}

/// One roller for the request's web: `grooves` None is the smooth roller.
pub fn evaluate(req: &SizingRequest, grooves: Option<Grooves>) -> DesignResult {
    let mut case = req.case.clone();
    case.roller.grooves = grooves;
    let branch = crate::physics::groove::GrooveModel::of(&case).map(|m| m.branch);
    let mut out = DesignResult {
        grooves,
        branch,
        mu_ratio_at_speed: None,
        min_mu_ratio: None,
        keeps: false,
        loss_speed: None,
        loss_speed_above_top: false,
        land_film: None,
        rule_keeps: None,
        newton_iterations: 0,
        error: None,
    };
    let mu0 = case.mu0;
    let level = req.keep;
    let mut sim = match Simulator::new(case, TensionRule::Fixed(req.tension)) {
        Ok(s) => s,
        Err(e) => {
            out.error = Some(e.to_string());
            return out;
        }
    };
    let (up, beyond) = scan_speeds(req.speed);
    let mut min_ratio = f64::INFINITY;
    let mut last_ok = (SCAN_START_M_PER_S, f64::INFINITY);
    let mut crossing: Option<(f64, f64)> = None;
    for &v in &up {
        match sim.solve(v) {
            Ok(p) => {
                out.newton_iterations += p.newton_iterations;
                let r = p.mu / mu0;
                min_ratio = min_ratio.min(r);
                if r < level && crossing.is_none() {
                    crossing = Some((last_ok.0, v));
                }
                last_ok = (v, r);
                if v == req.speed {
                    out.mu_ratio_at_speed = Some(r);
                    out.land_film = Some(p.mid_wrap_clearance);
                }
            }
            Err(e) => {
                out.error = Some(e.to_string());
                return out;
            }
        }
    }
    out.min_mu_ratio = Some(min_ratio);
    out.keeps = crossing.is_none();
    if let (Some(h), Some(rq)) = (out.land_film, req.composite_rq) {
        out.rule_keeps = Some(h <= RULE_ROUGHNESS_MULTIPLE * rq);
    }
    if crossing.is_none() {
        for &v in &beyond {
            match sim.solve(v) {
                Ok(p) => {
                    out.newton_iterations += p.newton_iterations;
                    if p.mu / mu0 < level {
                        crossing = Some((last_ok.0, v));
                        break;
                    }
                    last_ok = (v, p.mu / mu0);
                }
                Err(e) => {
                    out.error = Some(format!("beyond V, looking for the margin: {e}"));
                    return out;
                }
            }
        }
        out.loss_speed_above_top = crossing.is_none();
    }
    if let Some((mut lo, mut hi)) = crossing {
        // Bisection in log V from a fresh continuation at the bracket's low end.
        while hi / lo > 1.005 {
            let mid = (lo * hi).sqrt();
            match sim.solve(mid) {
                Ok(p) => {
                    out.newton_iterations += p.newton_iterations;
                    if p.mu / mu0 >= level {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                Err(e) => {
                    out.error = Some(format!("bisecting the margin: {e}"));
                    return out;
                }
            }
        }
        out.loss_speed = Some((lo * hi).sqrt());
    }
    out
}

/// The smooth roller and every design of [`search_range`] (in parallel, results in
/// listing order whatever the thread count).
pub fn search(req: &SizingRequest) -> Sizing {
    let designs = search_range();
    let smooth = evaluate(req, None);
    let designs = longest_first(&designs, |_| 1.0, |g| evaluate(req, Some(*g)));
    Sizing { smooth, designs }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_range_is_the_stated_one() {
        let r = search_range();
        assert_eq!(r.len(), 116);
        assert!(r.iter().all(|g| g.land_width() >= g.width - 1e-12));
        // Fewest grooves first.
        assert!(r.windows(2).all(|w| w[0].pitch >= w[1].pitch));
    }

    #[test]
    fn the_scan_ends_at_v_and_reaches_the_top() {
        let (up, beyond) = scan_speeds(3.0);
        assert_eq!(up.len(), SCAN_POINTS);
        assert_eq!(*up.last().unwrap(), 3.0);
        assert!(up.windows(2).all(|w| w[0] < w[1]));
        assert!((beyond.last().unwrap() - 12.0).abs() < 1e-12);
    }
}
