//! What the diagnosis works on: per web, its dynamic test points with their standard
//! errors and every covariate, the baseline case (web, roller, air, numerics, μ0) and the
//! measured composite roughness that starts the `contact-gt` fit.
//!
//! Covariates are read from `TractionRow` and the web catalog in one place
//! (`point_from_row`): the logged or design quantities of each test point (speed and exit
//! tension set points, web width, temperature, humidity, barometric pressure, date,
//! operator). Nothing derived from a point's measured μd is a covariate or an input of
//! its prediction (the midwrap tension of eq. 10 is the model's own, from the exit
//! tension held).

use crate::fit::study::{fit_roller, roller_surface, web_problem, FitConfig};
use crate::ingest::logs::WebEntry;
use crate::measure::{Conditions, Measurements, TractionRow};
use crate::physics::Case;

/// One dynamic test point and its covariates.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    pub web_id: String,
    pub test_id: String,
    pub file: String,
    /// Speed set point (m/s).
    pub speed: f64,
    /// Measured μd (mean over ramps).
    pub mu_d: f64,
    /// Standard error of μd: √(σ_tester² + s_ramps²/n_ramps).
    pub se: f64,
    /// The point's logged conditions (its covariates).
    pub at: Conditions,
}

/// One web: catalog entry, μ0, its points (sorted by speed) and the baseline case.
#[derive(Debug, Clone)]
pub struct WebData {
    pub web_id: String,
    pub catalog: WebEntry,
    pub mu0: f64,
    /// Tension of the low-speed friction test that measured μ0 (N/m); the reference of
    /// the friction-load law.
    pub mu0_reference_tension: Option<f64>,
    pub points: Vec<Point>,
    /// The baseline case (standard air, the web's μ0; the contact law is set per
    /// evaluation).
    pub case: Case,
    /// Composite rms roughness sqrt(Sq_web² + Sq_roller²) (m) where both surfaces were
    /// measured.
    pub composite_sq: Option<f64>,
}

/// The tester's stated 95 % confidence as a standard deviation.
pub fn tester_sigma(ci95: f64) -> f64 {
    ci95 / crate::stats::Z95
}

fn point_from_row(t: &TractionRow, sigma: f64) -> Option<Point> {
    let s = t.point.mu_d?;
    let ramp_se2 = s.std.map_or(0.0, |sd| sd * sd / s.n.max(1) as f64);
    Some(Point {
        web_id: t.web_id.clone(),
        test_id: t.test_id.clone(),
        file: t.file.clone(),
        speed: t.speed_setpoint,
        mu_d: s.mean,
        se: (sigma * sigma + ramp_se2).sqrt(),
        at: t.conditions(),
    })
}

/// Every web with a catalog entry, μ0 and at least one dynamic point, in web-id order.
/// `mu0s` gives μ0 per web (the fit's, with its overrides).
pub fn web_data(m: &Measurements, mu0s: &[(String, f64)], cfg: &FitConfig) -> Vec<WebData> {
    let sigma = tester_sigma(cfg.measurement_ci95);
    let mut out = Vec::new();
    for (web_id, mu0) in mu0s {
        let Some(w) = m.webs.iter().find(|w| &w.web_id == web_id) else {
            continue;
        };
        let Some(problem) = web_problem(m, web_id, cfg) else {
            continue;
        };
        // The points the fit uses: those on the web's fit roller.
        let roller = fit_roller(m, web_id);
        let mut points: Vec<Point> = m
            .traction
            .iter()
            .filter(|t| &t.web_id == web_id && Some(t.roller_id.as_str()) == roller)
            .filter_map(|t| point_from_row(t, sigma))
            .collect();
        points.sort_by(|a, b| a.speed.total_cmp(&b.speed));
        if points.is_empty() || !mu0.is_finite() {
            continue;
        }
        let strips: Vec<f64> = m
            .friction
            .iter()
            .filter(|f| &f.web_id == web_id)
            .map(|f| f.mean_tension_n_per_m)
            .collect();
        let mu0_reference_tension =
            (!strips.is_empty()).then(|| strips.iter().sum::<f64>() / strips.len() as f64);
        let mut case = problem.case;
        case.mu0 = *mu0;
        let composite_sq = m.surface(web_id).and_then(|ws| {
            let r = roller_surface(m, web_id)?;
            Some((ws.sq.mean.powi(2) + r.sq.mean.powi(2)).sqrt())
        });
        out.push(WebData {
            web_id: web_id.clone(),
            catalog: w.clone(),
            mu0: *mu0,
            mu0_reference_tension,
            points,
            case,
            composite_sq,
        });
    }
    out
}
