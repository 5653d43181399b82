//! Clearance and pressure profiles (the paper's Fig. 2): the `simulate --out` nodes, and
//! per web the solution at its fitted parameters at three speeds about its predicted
//! 50 % traction-loss speed. Webs run in parallel; each web's speeds run in ascending
//! order with continuation, so results do not depend on the number of threads.

use crate::fit::study::{fit_roller, web_problem, Study, StudyConfig};
use crate::measure::Measurements;
use crate::physics::{ContactLaw, Parabolic, Simulator, SolveError, SpeedPoint, TensionRule};
use crate::units::longest_first;

/// One grid node of one solution.
#[derive(Debug, Clone, PartialEq)]
pub struct ProfileNode {
    /// Web id (empty for `simulate`).
    pub web_id: String,
    pub alpha: f64,
    pub beta: f64,
    pub mu0: f64,
    pub mu: f64,
    pub speed: f64,
    pub tension: f64,
    pub x: f64,
    pub on_wrap: bool,
    pub clearance: f64,
    pub air_pressure: f64,
    pub contact_pressure: f64,
    pub displacement: f64,
}

/// The nodes of a solution. A node is on the wrap where the roller lies on the string
/// path (δ = h − w = 0, exactly: the solver sets δ = 0 there).
pub fn nodes(p: &SpeedPoint, web_id: &str, contact: ContactLaw, mu0: f64) -> Vec<ProfileNode> {
    let pr = &p.profiles;
    // The parabolic law's α and β; for Greenwood–Tripp its cut-off 4σ and scale K.
    let (alpha, beta) = match contact {
        ContactLaw::Parabolic(c) => (c.alpha, c.beta),
        ContactLaw::GreenwoodTripp(c) => (contact.engagement_height(), c.scale),
    };
    (0..pr.x.len())
        .map(|i| ProfileNode {
            web_id: web_id.to_string(),
            alpha,
            beta,
            mu0,
            mu: p.mu,
            speed: p.speed,
            tension: p.tension,
            x: pr.x[i],
            on_wrap: pr.clearance[i] - pr.displacement[i] == 0.0,
            clearance: pr.clearance[i],
            air_pressure: pr.air_pressure[i],
            contact_pressure: pr.contact_pressure[i],
            displacement: pr.displacement[i],
        })
        .collect()
}

/// One solve of a web's profile speeds: its summary, or why it failed.
#[derive(Debug, Clone, PartialEq)]
pub struct ProfileSpeed {
    pub web_id: String,
    pub speed: f64,
    pub converged: bool,
    pub mu: Option<f64>,
    pub min_clearance: Option<f64>,
    pub newton_iterations: Option<usize>,
    pub residual_norm: Option<f64>,
    pub error: Option<String>,
}

/// The profiles stage's results.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct WebProfiles {
    pub nodes: Vec<ProfileNode>,
    pub speeds: Vec<ProfileSpeed>,
}

/// Speeds of a web's profiles: half, once and twice its predicted (fitted-model) 50 %
/// loss speed; without one, its lowest, middle and highest test speed.
fn profile_speeds(study: &Study, web_id: &str, tested: &[f64]) -> Vec<f64> {
    let v50 = study
        .loss_speeds
        .iter()
        .find(|l| l.web_id == web_id && l.fitted_roller)
        .and_then(|l| {
            l.predicted
                .iter()
                .find(|p| p.0 == "fitted")
                .and_then(|p| p.1)
        });
    match v50 {
        Some(v) => vec![0.5 * v, v, 2.0 * v],
        None if !tested.is_empty() => {
            let mut v = vec![
                tested[0],
                tested[tested.len() / 2],
                tested[tested.len() - 1],
            ];
            v.dedup();
            v
        }
        None => vec![],
    }
}

/// Each fitted web solved at its (α_m, β_m) and μ0 with the exit tension held.
pub fn web_profiles(m: &Measurements, study: &Study, cfg: &StudyConfig) -> WebProfiles {
    let jobs: Vec<_> = study
        .fits
        .iter()
        .filter_map(|f| {
            let best = f.second?;
            let p = web_problem(m, &f.web_id, &cfg.fit)?;
            let tested: Vec<f64> = p.points.iter().map(|d| d.speed).collect();
            let roller = fit_roller(m, &f.web_id);
            let te = m
                .traction
                .iter()
                .find(|t| t.web_id == f.web_id && Some(t.roller_id.as_str()) == roller)
                .map(|t| t.exit_tension_setpoint)?;
            let speeds = profile_speeds(study, &f.web_id, &tested);
            Some((f.web_id.clone(), p.case, best, f.mu0, te, speeds))
        })
        .collect();
    let per_web: Vec<WebProfiles> = longest_first(
        &jobs,
        |job| job.5.len() as f64,
        |(web_id, case, best, mu0, te, speeds)| {
            let (mu0, te) = (*mu0, *te);
            let contact = Parabolic {
                alpha: best.alpha,
                beta: best.beta,
            };
            let mut case = case.clone();
            case.contact = contact.into();
            case.mu0 = mu0;
            let mut out = WebProfiles::default();
            let mut sim = Simulator::new(case, TensionRule::ExitHeld(te));
            for &v in speeds {
                let r = match sim.as_mut() {
                    Ok(s) => s.solve(v),
                    Err(e) => Err(e.clone()),
                };
                out.speeds.push(summary(web_id, v, &r));
                if let Ok(p) = &r {
                    out.nodes.extend(nodes(p, web_id, contact.into(), mu0));
                }
            }
            out
        },
    );
    let mut all = WebProfiles::default();
    for w in per_web {
        all.nodes.extend(w.nodes);
        all.speeds.extend(w.speeds);
    }
    all
}

fn summary(web_id: &str, speed: f64, r: &Result<SpeedPoint, SolveError>) -> ProfileSpeed {
    match r {
        Ok(p) => ProfileSpeed {
            web_id: web_id.into(),
            speed,
            converged: true,
            mu: Some(p.mu),
            min_clearance: Some(p.min_clearance),
            newton_iterations: Some(p.newton_iterations),
            residual_norm: Some(p.residual_norm),
            error: None,
        },
        Err(e) => {
            let (it, res) = match e {
                SolveError::NotConverged {
                    iterations,
                    residual_norm,
                    ..
                } => (Some(*iterations), Some(*residual_norm)),
                SolveError::TensionFixedPoint { iterations, .. } => (Some(*iterations), None),
                _ => (None, None),
            };
            ProfileSpeed {
                web_id: web_id.into(),
                speed,
                converged: false,
                mu: None,
                min_clearance: None,
                newton_iterations: it,
                residual_norm: res,
                error: Some(e.to_string()),
            }
        }
    }
}
