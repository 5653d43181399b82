//! The whole contact-parameter study over a measured dataset: engagement heights from
//! roughness (Table 5), grid fits per web at the paper's μ0 and the μ0 sensitivity study
//! (Table 4, Fig. 4), refinement and profile intervals, predictions (Fig. 11) and the
//! speeds at 50 % traction loss (Fig. 10). Work units run on rayon; results are
//! collected in a fixed order, so they do not depend on the number of threads.

use std::collections::BTreeMap;

use serde::Deserialize;

use super::profile::{interval, profile, ProfilePoint};
use super::{
    argmin, linspace, nelder_mead, profile_interval, refined_axis, Evaluation, Evaluator,
    TractionDatum, WebProblem, FIT_STEP_TOLERANCE,
};
use crate::measure::Measurements;
use crate::physics::{
    Air, Case, Numerics, Parabolic, PhysicsOptions, Roller, Simulator, TensionRule, Web,
};
use crate::stats::contact::{engagement_height, select_rule, CompositeRule};
use crate::stats::summary::t975;
use crate::units::longest_first;

/// Values on each profile axis (α linear, β logarithmic, over the whole allowed range).
pub const PROFILE_POINTS: usize = 17;

/// `[fit]` and `[predict]` of a pipeline file (defaults: the paper's protocol).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FitConfig {
    pub alpha_um: [f64; 2],
    #[serde(rename = "beta_Pa")]
    pub beta_pa: [f64; 2],
    pub grid_points: usize,
    pub mu0_sensitivity: Vec<f64>,
    /// Per-web μ0 lists replacing `mu0_sensitivity` (the paper used 0.30–0.45 for web 1).
    pub mu0_sensitivity_override: BTreeMap<String, Vec<f64>>,
    /// μ0 per web overriding the low-speed test (the paper used 0.33 for web 1).
    pub mu0_override: BTreeMap<String, f64>,
    /// Tester's stated 95 % confidence on μd (±), the measurement error.
    pub measurement_ci95: f64,
    /// Refine the grid optimum with Nelder–Mead.
    pub refine: bool,
    /// Finest grid spacing (µm), at the tangency points.
    pub grid_spacing_um: f64,
    /// Accuracy target of the graded grid (0: the paper's uniform grid).
    pub grid_tolerance: f64,
    /// Profile intervals about the best point (off: no intervals, e.g. inside `diagnose`).
    pub profiles: bool,
}

impl Default for FitConfig {
    fn default() -> Self {
        Self {
            alpha_um: [1.0, 10.0],
            beta_pa: [5e3, 45e3],
            grid_points: 10,
            mu0_sensitivity: vec![0.15, 0.20, 0.25, 0.30],
            mu0_sensitivity_override: BTreeMap::new(),
            mu0_override: BTreeMap::new(),
            measurement_ci95: 0.01,
            refine: true,
            grid_spacing_um: crate::physics::params::DEFAULT_GRID_SPACING * 1e6,
            grid_tolerance: crate::physics::params::DEFAULT_GRID_TOLERANCE,
            profiles: true,
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PredictConfig {
    pub speeds_m_per_s: [f64; 2],
    /// Speeds of each predicted curve (fewer than 2: no predictions).
    pub points: usize,
}

impl Default for PredictConfig {
    fn default() -> Self {
        Self {
            speeds_m_per_s: [0.05, 10.0],
            points: 30,
        }
    }
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StudyConfig {
    pub fit: FitConfig,
    pub predict: PredictConfig,
}

/// Table 5 row.
#[derive(Debug, Clone, PartialEq)]
pub struct EngagementRow {
    pub web_id: String,
    pub alpha_web: f64,
    pub alpha_roller: f64,
    pub sum: f64,
    pub rms: f64,
    pub max: f64,
    /// Half-width of the 95 % interval of the rule's α_c (location spread propagated).
    pub sum_ci95: Option<f64>,
    pub rms_ci95: Option<f64>,
    pub ratio_web: f64,
    pub ratio_roller: f64,
    pub rule: Option<CompositeRule>,
    pub rz_sum: f64,
    pub rz_rms: f64,
}

/// Table 5 from roughness means (any unit): (Rpm, Rz) of web and roller.
pub fn engagement_row(web_id: &str, web: (f64, f64), roller: (f64, f64)) -> EngagementRow {
    let (aw, ar) = (
        engagement_height(web.0, web.1),
        engagement_height(roller.0, roller.1),
    );
    EngagementRow {
        web_id: web_id.to_string(),
        alpha_web: aw,
        alpha_roller: ar,
        sum: CompositeRule::Sum.combine(ar, aw),
        rms: CompositeRule::Rms.combine(ar, aw),
        max: CompositeRule::Max.combine(ar, aw),
        sum_ci95: None,
        rms_ci95: None,
        ratio_web: web.1 / web.0,
        ratio_roller: roller.1 / roller.0,
        rule: select_rule(web.1 / web.0),
        rz_sum: web.1 + roller.1,
        rz_rms: (web.1 * web.1 + roller.1 * roller.1).sqrt(),
    }
}

impl EngagementRow {
    /// α_c by the selected rule, or None where the paper's rule does not apply.
    pub fn selected(&self) -> Option<f64> {
        self.rule.map(|r| match r {
            CompositeRule::Sum => self.sum,
            CompositeRule::Rms => self.rms,
            CompositeRule::Max => self.max,
        })
    }
}

/// One grid optimum.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Optimum {
    pub alpha: f64,
    pub beta: f64,
    pub error2: f64,
}

/// The fit of one web at one μ0.
#[derive(Debug, Clone)]
pub struct WebFit {
    pub web_id: String,
    pub mu0: f64,
    pub mu0_source: &'static str,
    pub first: Option<Optimum>,
    pub second: Option<Optimum>,
    pub refined: Option<Optimum>,
    pub refine_evaluations: usize,
    /// The lowest error found anywhere (refinement or profiles): the point the intervals
    /// are about.
    pub best: Option<Optimum>,
    /// Profiles over the whole allowed range about `best` (paper's μ0 only; empty for the
    /// sensitivity fits, whose intervals come from their grid points).
    pub profile_alpha: Vec<ProfilePoint>,
    pub profile_beta: Vec<ProfilePoint>,
    pub alpha_ci: (Option<f64>, Option<f64>),
    pub beta_ci: (Option<f64>, Option<f64>),
    /// The same intervals with Δχ² scaled by the Birge ratio max(1, χ²_min/dof): where
    /// the model misfits beyond the stated measurement error, the misfit sets the scale.
    pub alpha_ci_scaled: (Option<f64>, Option<f64>),
    pub beta_ci_scaled: (Option<f64>, Option<f64>),
    pub birge_ratio: f64,
    /// Rise of the β profile's χ² across the searched β range (< 3.84: β not determined).
    pub beta_profile_rise: f64,
    pub alpha_profile_rise: f64,
    pub chi2_min: Option<f64>,
    pub points: usize,
    pub evaluations: usize,
    pub failed_evaluations: usize,
    pub failed_solves: usize,
}

#[derive(Debug, Clone)]
pub struct SurfacePoint {
    pub web_id: String,
    pub mu0: f64,
    pub sweep: u8,
    pub alpha: f64,
    pub beta: f64,
    pub error2: Option<f64>,
    pub failures: usize,
}

#[derive(Debug, Clone)]
pub struct Prediction {
    pub web_id: String,
    /// "fitted", "sum", "rms" or "max".
    pub model: &'static str,
    pub alpha: f64,
    pub beta: f64,
    pub beta_source: &'static str,
    pub mu0: f64,
    pub speed: f64,
    pub mu: Option<f64>,
    pub tension: Option<f64>,
    pub converged: bool,
}

#[derive(Debug, Clone)]
pub struct LossSpeed {
    pub web_id: String,
    pub mu0: f64,
    pub measured: Option<f64>,
    /// (model, predicted speed).
    pub predicted: Vec<(&'static str, Option<f64>)>,
    pub selected_rule: Option<&'static str>,
}

/// Everything the study produced.
#[derive(Debug, Clone, Default)]
pub struct Study {
    pub engagement: Vec<EngagementRow>,
    pub fits: Vec<WebFit>,
    /// Grid optima for the μ0 sensitivity values (Table 4 range columns).
    pub sensitivity: Vec<WebFit>,
    pub surface: Vec<SurfacePoint>,
    pub predictions: Vec<Prediction>,
    pub loss_speeds: Vec<LossSpeed>,
    pub solves: usize,
    pub failed_solves: usize,
}

/// A web's problem from the measurements; None without catalog entries or test points.
pub fn web_problem(m: &Measurements, web_id: &str, cfg: &FitConfig) -> Option<WebProblem> {
    let w = m.webs.iter().find(|w| w.web_id == web_id)?;
    let tests: Vec<_> = m.traction.iter().filter(|t| t.web_id == web_id).collect();
    let first = tests.first()?;
    let roller = m.rollers.iter().find(|r| r.roller_id == first.roller_id)?;
    let mut points: Vec<TractionDatum> = tests
        .iter()
        .filter_map(|t| {
            let mu = t.point.mu_d?.mean;
            Some(TractionDatum {
                speed: t.speed_setpoint,
                mu_d: mu,
                tension: 0.5 * t.exit_tension_setpoint * (1.0 + (-mu * t.wrap_angle).exp()),
            })
        })
        .collect();
    points.sort_by(|a, b| a.speed.total_cmp(&b.speed));
    let case = Case {
        roller: Roller::try_new(roller.radius_m, first.wrap_angle).ok()?,
        web: Web::try_new(
            w.thickness_m,
            w.youngs_modulus_pa,
            w.poisson_ratio,
            w.density_kg_per_m3,
            w.width_m,
        )
        .ok()?,
        contact: Parabolic {
            alpha: 4e-6,
            beta: 2e4,
        }
        .into(),
        mu0: 0.0,
        air: Air::STANDARD,
        numerics: Numerics::with_tolerance(
            cfg.grid_spacing_um * 1e-6,
            1.0,
            0.05e-6,
            cfg.grid_tolerance,
        )
        .ok()?,
        options: PhysicsOptions::default(),
        extensions: Default::default(),
    };
    (!points.is_empty()).then(|| WebProblem {
        web_id: web_id.to_string(),
        case,
        points,
    })
}

type Key = (usize, u64, u64);

fn key(w: usize, a: f64, b: f64) -> Key {
    (w, a.to_bits(), b.to_bits())
}

/// Work units of a sweep per web. Each walks its share of the web's columns in
/// serpentine order (β up one column, down the next), so every evaluation but the first
/// starts from the solutions at a neighbouring grid point.
pub const SWEEP_PATHS_PER_WEB: usize = 2;

/// Run every web's (α, β list) columns as serpentine paths in parallel and store the
/// evaluations. The paths depend only on the columns, never on the number of threads.
fn run_columns(
    problems: &[WebProblem],
    columns: Vec<(usize, f64, Vec<f64>)>,
    cache: &mut BTreeMap<Key, Evaluation>,
) {
    let mut by_web: BTreeMap<usize, Vec<(f64, Vec<f64>)>> = BTreeMap::new();
    for (w, a, bs) in columns {
        by_web.entry(w).or_default().push((a, bs));
    }
    let mut paths: Vec<(usize, Vec<(f64, f64)>)> = Vec::new();
    for (w, mut cols) in by_web {
        cols.sort_by(|x, y| x.0.total_cmp(&y.0));
        let total: usize = cols.iter().map(|c| c.1.len()).sum();
        let per_path = total.div_ceil(SWEEP_PATHS_PER_WEB).max(1);
        let mut path = Vec::new();
        for (k, (a, bs)) in cols.into_iter().enumerate() {
            let column = bs.into_iter().map(|b| (a, b));
            if k % 2 == 0 {
                path.extend(column);
            } else {
                path.extend(column.rev());
            }
            if path.len() >= per_path {
                paths.push((w, std::mem::take(&mut path)));
            }
        }
        if !path.is_empty() {
            paths.push((w, path));
        }
    }
    let results: Vec<(usize, Vec<Evaluation>)> = longest_first(
        &paths,
        |(w, path)| (path.len() * problems[*w].points.len()) as f64,
        |(w, path)| (*w, super::evaluate_path(&problems[*w], path)),
    );
    for (w, evs) in results {
        for e in evs {
            cache.insert(key(w, e.alpha, e.beta), e);
        }
    }
}

fn grid_optimum(
    cache: &BTreeMap<Key, Evaluation>,
    p: &WebProblem,
    w: usize,
    alphas: &[f64],
    betas: &[f64],
    mu0: f64,
) -> Option<Optimum> {
    let mut cells = Vec::new();
    for &a in alphas {
        for &b in betas {
            cells.push((
                a,
                b,
                cache
                    .get(&key(w, a, b))
                    .and_then(|e| e.error2(&p.points, mu0)),
            ));
        }
    }
    let errs: Vec<Option<f64>> = cells.iter().map(|c| c.2).collect();
    argmin(&errs).map(|k| Optimum {
        alpha: cells[k].0,
        beta: cells[k].1,
        error2: cells[k].2.unwrap_or(f64::NAN),
    })
}

/// Run the study.
pub fn run(m: &Measurements, cfg: &StudyConfig) -> Study {
    let fc = &cfg.fit;
    let mut study = Study::default();
    // Engagement heights (Table 5) from the measured roughness.
    let roller = m.surfaces.iter().find(|s| s.is_roller);
    let mut web_ids: Vec<String> = m.webs.iter().map(|w| w.web_id.clone()).collect();
    web_ids.sort_by_key(|id| (id.len(), id.clone()));
    if let Some(r) = roller {
        for id in &web_ids {
            if let Some(s) = m.surface(id) {
                let mut row =
                    engagement_row(id, (s.s5p.mean, s.s10z.mean), (r.s5p.mean, r.s10z.mean));
                let ci = |sm: &crate::stats::summary::Summary| {
                    sm.std.map(|sd| t975(sm.n - 1) * sd / (sm.n as f64).sqrt())
                };
                if let (Some(cw), Some(cr)) = (ci(&s.alpha_locations), ci(&r.alpha_locations)) {
                    row.sum_ci95 = Some((cw * cw + cr * cr).sqrt());
                    row.rms_ci95 = Some(
                        ((row.alpha_web * cw).powi(2) + (row.alpha_roller * cr).powi(2)).sqrt()
                            / row.rms,
                    );
                }
                study.engagement.push(row);
            }
        }
    }
    // Problems and μ0 per web.
    let problems: Vec<WebProblem> = web_ids
        .iter()
        .filter_map(|id| web_problem(m, id, fc))
        .collect();
    let mu0s: Vec<(f64, &'static str)> = problems
        .iter()
        .map(|p| match fc.mu0_override.get(&p.web_id) {
            Some(v) => (*v, "config"),
            None => (
                m.mu_low_speed(&p.web_id).map_or(f64::NAN, |s| s.mean),
                "low-speed test",
            ),
        })
        .collect();
    let (alo, ahi) = (fc.alpha_um[0] * 1e-6, fc.alpha_um[1] * 1e-6);
    let (blo, bhi) = (fc.beta_pa[0], fc.beta_pa[1]);
    let n = fc.grid_points.max(2);
    let a1 = linspace(alo, ahi, n);
    let b1 = linspace(blo, bhi, n);
    let (da, db) = (a1[1] - a1[0], b1[1] - b1[0]);
    let mut cache: BTreeMap<Key, Evaluation> = BTreeMap::new();
    // Sweep 1: one column per (web, α).
    let cols: Vec<(usize, f64, Vec<f64>)> = (0..problems.len())
        .flat_map(|w| a1.iter().map(move |&a| (w, a)))
        .map(|(w, a)| (w, a, b1.clone()))
        .collect();
    run_columns(&problems, cols, &mut cache);
    // Sweep 2 for the paper's μ0 and every sensitivity μ0.
    let mut targets: Vec<(usize, f64, &'static str, bool)> = Vec::new();
    for (w, &(mu0, src)) in mu0s.iter().enumerate() {
        if mu0.is_finite() {
            targets.push((w, mu0, src, true));
        }
        let list = fc
            .mu0_sensitivity_override
            .get(&problems[w].web_id)
            .unwrap_or(&fc.mu0_sensitivity);
        for &s in list {
            targets.push((w, s, "sensitivity", false));
        }
    }
    let mut second_axes = Vec::new();
    let mut needed: BTreeMap<(usize, u64), (f64, Vec<f64>)> = BTreeMap::new();
    for &(w, mu0, _, _) in &targets {
        let first = grid_optimum(&cache, &problems[w], w, &a1, &b1, mu0);
        let axes = first.map(|f| {
            (
                refined_axis(f.alpha, da, n, alo, ahi),
                refined_axis(f.beta, db, n, blo, bhi),
            )
        });
        if let Some((aa, bb)) = &axes {
            for &a in aa {
                let e = needed
                    .entry((w, a.to_bits()))
                    .or_insert_with(|| (a, Vec::new()));
                for &b in bb {
                    if !cache.contains_key(&key(w, a, b))
                        && !e.1.iter().any(|x: &f64| x.to_bits() == b.to_bits())
                    {
                        e.1.push(b);
                    }
                }
            }
        }
        second_axes.push((first, axes));
    }
    let cols: Vec<(usize, f64, Vec<f64>)> = needed
        .into_iter()
        .filter(|(_, (_, bs))| !bs.is_empty())
        .map(|((w, _), (a, mut bs))| {
            bs.sort_by(|x, y| x.total_cmp(y));
            (w, a, bs)
        })
        .collect();
    run_columns(&problems, cols, &mut cache);
    // Optima, refinement and profiles.
    let sigma = fc.measurement_ci95 / 1.959_963_984_540_054;
    let mut fits: Vec<WebFit> = targets
        .iter()
        .zip(&second_axes)
        .map(|(&(w, mu0, src, _), (first, axes))| {
            let p = &problems[w];
            let second = axes
                .as_ref()
                .and_then(|(aa, bb)| grid_optimum(&cache, p, w, aa, bb, mu0));
            WebFit {
                web_id: p.web_id.clone(),
                mu0,
                mu0_source: src,
                first: *first,
                second,
                refined: None,
                refine_evaluations: 0,
                best: None,
                profile_alpha: Vec::new(),
                profile_beta: Vec::new(),
                alpha_ci: (None, None),
                beta_ci: (None, None),
                alpha_ci_scaled: (None, None),
                beta_ci_scaled: (None, None),
                birge_ratio: 1.0,
                beta_profile_rise: 0.0,
                alpha_profile_rise: 0.0,
                chi2_min: None,
                points: p.points.len(),
                evaluations: 0,
                failed_evaluations: 0,
                failed_solves: 0,
            }
        })
        .collect();
    // Nelder–Mead from the second-sweep optimum for the paper's μ0 (one unit per web).
    let refine_jobs: Vec<(usize, usize, Optimum)> = targets
        .iter()
        .enumerate()
        .filter(|(k, t)| t.3 && fc.refine && fits[*k].second.is_some())
        .map(|(k, t)| (k, t.0, fits[k].second.expect("filtered")))
        .collect();
    let refined: Vec<(usize, Option<Optimum>, usize, Vec<Evaluation>)> = longest_first(
        &refine_jobs,
        |&(_, w, _)| problems[w].points.len() as f64,
        |&(k, w, start)| {
            let p = &problems[w];
            let mu0 = fits[k].mu0;
            let mut ev = Evaluator::new(p).with_step_tolerance(FIT_STEP_TOLERANCE);
            let mut seen = Vec::new();
            let mut f = |x: [f64; 2]| {
                let (a, b) = (x[0] * 1e-6, x[1].exp());
                if a < alo || a > ahi || b < blo || b > bhi {
                    return None;
                }
                let e = ev.eval(a, b);
                let r = e.error2(&p.points, mu0);
                seen.push(e);
                r
            };
            let (x, v, evals) = nelder_mead(
                &mut f,
                [start.alpha * 1e6, start.beta.ln()],
                [0.3 * da * 1e6, 0.5 * (db / start.beta).min(1.0)],
                80,
                [0.005, 0.005],
            );
            let opt = (v < start.error2).then(|| Optimum {
                alpha: x[0] * 1e-6,
                beta: x[1].exp(),
                error2: v,
            });
            (k, opt.or(Some(start)), evals, seen)
        },
    );
    // Refinement evaluations count as solves but stay out of the profiles: a profile
    // needs each parameter value tried against several values of the other.
    let mut extra_solves = (0usize, 0usize);
    for (k, opt, evals, seen) in refined {
        fits[k].refined = opt;
        fits[k].refine_evaluations = evals;
        for e in seen {
            extra_solves.0 += e.ratios.len();
            extra_solves.1 += e.failures;
            fits[k].failed_solves += e.failures;
        }
    }
    // Honest intervals for the paper's μ0: profiles about the best point found, each over
    // the whole allowed range (one work unit per web and parameter).
    let profile_jobs: Vec<(usize, usize, u8)> = targets
        .iter()
        .enumerate()
        .filter(|(_, t)| t.3 && fc.profiles)
        .flat_map(|(k, t)| [(k, t.0, 0u8), (k, t.0, 1u8)])
        .collect();
    let alpha_axis = linspace(alo, ahi, PROFILE_POINTS);
    let beta_axis: Vec<f64> = linspace(blo.ln(), bhi.ln(), PROFILE_POINTS)
        .into_iter()
        .map(f64::exp)
        .collect();
    let profiles: Vec<(usize, u8, Vec<ProfilePoint>, usize, usize)> = longest_first(
        &profile_jobs,
        |&(_, w, _)| problems[w].points.len() as f64,
        |&(k, w, which)| {
            let best = fits[k].refined.or(fits[k].second)?;
            let p = &problems[w];
            let mu0 = fits[k].mu0;
            let mut ev = Evaluator::new(p).with_step_tolerance(FIT_STEP_TOLERANCE);
            let (mut solves, mut failed) = (0usize, 0usize);
            let mut chi2 = |a: f64, b: f64| {
                let e = ev.eval(a, b);
                solves += e.ratios.len();
                failed += e.failures;
                e.error2(&p.points, mu0).map(|v| v / (sigma * sigma))
            };
            let c_best = best.error2 / (sigma * sigma);
            let pts = if which == 0 {
                profile(
                    &mut chi2,
                    (best.alpha, best.beta, c_best),
                    &alpha_axis,
                    (blo, bhi),
                    true,
                )
            } else {
                let mut swapped = |b: f64, a: f64| chi2(a, b);
                profile(
                    &mut swapped,
                    (best.beta, best.alpha, c_best),
                    &beta_axis,
                    (alo, ahi),
                    false,
                )
            };
            Some((k, which, pts, solves, failed))
        },
    )
    .into_iter()
    .flatten()
    .collect();
    for (k, which, pts, solves, failed) in profiles {
        extra_solves.0 += solves;
        extra_solves.1 += failed;
        fits[k].failed_solves += failed;
        if which == 0 {
            fits[k].profile_alpha = pts;
        } else {
            fits[k].profile_beta = pts;
        }
    }
    for (k, fit) in fits.iter_mut().enumerate() {
        let (w, mu0) = (targets[k].0, targets[k].1);
        let p = &problems[w];
        let evs: Vec<&Evaluation> = cache
            .range((w, 0, 0)..=(w, u64::MAX, u64::MAX))
            .map(|(_, e)| e)
            .collect();
        fit.evaluations = evs.len();
        fit.failed_evaluations = evs.iter().filter(|e| e.failures > 0).count();
        fit.failed_solves += evs.iter().map(|e| e.failures).sum::<usize>();
        // The profile uses this fit's own grids (sweep 1 and its sweep 2), where every
        // parameter value was tried against the other's full axis.
        let mut grid: Vec<(f64, f64)> = a1
            .iter()
            .flat_map(|&a| b1.iter().map(move |&b| (a, b)))
            .collect();
        if let Some((aa, bb)) = &second_axes[k].1 {
            grid.extend(aa.iter().flat_map(|&a| bb.iter().map(move |&b| (a, b))));
        }
        let chi: Vec<(f64, f64, f64)> = grid
            .iter()
            .filter_map(|&(a, b)| {
                cache
                    .get(&key(w, a, b))
                    .and_then(|e| e.error2(&p.points, mu0))
                    .map(|v| (a, b, v / (sigma * sigma)))
            })
            .collect();
        fit.chi2_min = chi.iter().map(|c| c.2).reduce(f64::min);
        let (alo_ci, ahi_ci, arise) =
            profile_interval(&chi.iter().map(|c| (c.0, c.2)).collect::<Vec<_>>(), 3.84);
        let (blo_ci, bhi_ci, brise) =
            profile_interval(&chi.iter().map(|c| (c.1, c.2)).collect::<Vec<_>>(), 3.84);
        let dof = (p.points.len() as f64 - 2.0).max(1.0);
        fit.birge_ratio = fit.chi2_min.map_or(1.0, |c| (c / dof).max(1.0));
        let scaled = 3.84 * fit.birge_ratio;
        let (a0, a1s, _) =
            profile_interval(&chi.iter().map(|c| (c.0, c.2)).collect::<Vec<_>>(), scaled);
        let (b0, b1s, _) =
            profile_interval(&chi.iter().map(|c| (c.1, c.2)).collect::<Vec<_>>(), scaled);
        fit.alpha_ci_scaled = (a0, a1s);
        fit.beta_ci_scaled = (b0, b1s);
        fit.alpha_ci = (alo_ci, ahi_ci);
        fit.beta_ci = (blo_ci, bhi_ci);
        fit.alpha_profile_rise = arise;
        fit.beta_profile_rise = brise;
        if !fit.profile_alpha.is_empty() && !fit.profile_beta.is_empty() {
            // The profiles about the best point replace the grid-point intervals.
            let all = fit.profile_alpha.iter().chain(&fit.profile_beta);
            let (mut best_c, mut best_ab) = (f64::INFINITY, (f64::NAN, f64::NAN));
            for q in all {
                if let Some(c) = q.chi2.filter(|c| *c < best_c) {
                    best_c = c;
                    best_ab = if fit.profile_alpha.contains(q) {
                        (q.value, q.other)
                    } else {
                        (q.other, q.value)
                    };
                }
            }
            fit.chi2_min = Some(best_c);
            fit.best = Some(Optimum {
                alpha: best_ab.0,
                beta: best_ab.1,
                error2: best_c * sigma * sigma,
            });
            fit.birge_ratio = (best_c / dof).max(1.0);
            // The best point found on either profile belongs to both, so each interval is
            // about the global minimum and contains it.
            for (list, value, other) in [
                (&mut fit.profile_alpha, best_ab.0, best_ab.1),
                (&mut fit.profile_beta, best_ab.1, best_ab.0),
            ] {
                if !list
                    .iter()
                    .any(|q| q.value == value && q.chi2 == Some(best_c))
                {
                    list.push(ProfilePoint {
                        value,
                        chi2: Some(best_c),
                        other,
                    });
                    list.sort_by(|a, b| a.value.total_cmp(&b.value));
                }
            }
            let (a0, a1, ar) = interval(&fit.profile_alpha, 3.84);
            let (b0, b1, br) = interval(&fit.profile_beta, 3.84);
            fit.alpha_ci = (a0, a1);
            fit.beta_ci = (b0, b1);
            fit.alpha_profile_rise = ar;
            fit.beta_profile_rise = br;
            let scaled = 3.84 * fit.birge_ratio;
            let (a0, a1, _) = interval(&fit.profile_alpha, scaled);
            let (b0, b1, _) = interval(&fit.profile_beta, scaled);
            fit.alpha_ci_scaled = (a0, a1);
            fit.beta_ci_scaled = (b0, b1);
        } else {
            fit.best = fit.refined.or(fit.second);
        }
        // Error surfaces (Fig. 4): both sweeps at this μ0.
        let mut add = |sweep: u8, aa: &[f64], bb: &[f64]| {
            for &a in aa {
                for &b in bb {
                    if let Some(e) = cache.get(&key(w, a, b)) {
                        study.surface.push(SurfacePoint {
                            web_id: p.web_id.clone(),
                            mu0,
                            sweep,
                            alpha: a,
                            beta: b,
                            error2: e.error2(&p.points, mu0),
                            failures: e.failures,
                        });
                    }
                }
            }
        };
        add(1, &a1, &b1);
        if let Some((aa, bb)) = &second_axes[k].1 {
            add(2, aa, bb);
        }
    }
    study.solves = cache.values().map(|e| e.ratios.len()).sum::<usize>() + extra_solves.0;
    study.failed_solves = cache.values().map(|e| e.failures).sum::<usize>() + extra_solves.1;
    for (k, f) in fits.into_iter().enumerate() {
        if targets[k].3 {
            study.fits.push(f);
        } else {
            study.sensitivity.push(f);
        }
    }
    if cfg.predict.points >= 2 {
        predict(m, cfg, &problems, &mut study);
    }
    study
}

fn log_interp_crossing(speeds: &[f64], mus: &[f64], level: f64) -> Option<f64> {
    (1..speeds.len())
        .find(|&k| mus[k - 1] >= level && mus[k] < level)
        .map(|k| {
            let (l0, l1) = (speeds[k - 1].ln(), speeds[k].ln());
            let t = (mus[k - 1] - level) / (mus[k - 1] - mus[k]);
            (l0 + t * (l1 - l0)).exp()
        })
}

fn predict(m: &Measurements, cfg: &StudyConfig, problems: &[WebProblem], study: &mut Study) {
    let pc = &cfg.predict;
    let speeds: Vec<f64> = (0..pc.points)
        .map(|k| {
            pc.speeds_m_per_s[0]
                * (pc.speeds_m_per_s[1] / pc.speeds_m_per_s[0])
                    .powf(k as f64 / (pc.points - 1) as f64)
        })
        .collect();
    let mut jobs: Vec<(usize, &'static str, f64, f64, &'static str, f64)> = Vec::new();
    for (w, p) in problems.iter().enumerate() {
        let Some(fit) = study.fits.iter().find(|f| f.web_id == p.web_id) else {
            continue;
        };
        // The paper predicts with the grid optimum (α_m, β_m); the refinement is reported.
        let Some(best) = fit.second else {
            continue;
        };
        jobs.push((w, "fitted", best.alpha, best.beta, "fitted", fit.mu0));
        let stack = m
            .compliance
            .iter()
            .find(|c| c.web_id == p.web_id && c.stack_id == "pooled");
        let (beta, src) = stack.map_or((best.beta, "fitted"), |c| {
            (c.fit.beta_pa, "stack compression")
        });
        if let Some(e) = study.engagement.iter().find(|e| e.web_id == p.web_id) {
            for (name, a) in [("sum", e.sum), ("rms", e.rms), ("max", e.max)] {
                jobs.push((w, name, a, beta, src, fit.mu0));
            }
        }
    }
    let te = |w: usize| {
        m.traction
            .iter()
            .find(|t| t.web_id == problems[w].web_id)
            .map_or(175.0, |t| t.exit_tension_setpoint)
    };
    let rows: Vec<(Vec<Prediction>, Option<f64>)> = longest_first(
        &jobs,
        |_| 1.0, // every job solves the same speeds
        |&(w, model, alpha, beta, src, mu0)| {
            let mut case = problems[w].case.clone();
            case.contact = Parabolic { alpha, beta }.into();
            case.mu0 = mu0;
            let mut out = Vec::new();
            let mut sim = Simulator::new(case, TensionRule::ExitHeld(te(w))).ok();
            for &v in &speeds {
                let r = sim.as_mut().map(|s| s.solve(v));
                let (mu, t, ok) = match r {
                    Some(Ok(p)) => (Some(p.mu), Some(p.tension), true),
                    _ => (None, None, false),
                };
                out.push(Prediction {
                    web_id: problems[w].web_id.clone(),
                    model,
                    alpha,
                    beta,
                    beta_source: src,
                    mu0,
                    speed: v,
                    mu,
                    tension: t,
                    converged: ok,
                });
            }
            // The speed where μm = μ0/2: bracket on the curve, then bisect in log V with
            // the solver itself (to 0.1 %), rather than interpolating a coarse curve.
            let half = 0.5 * mu0;
            let bracket = (1..out.len()).find(|&k| {
                matches!((out[k - 1].mu, out[k].mu), (Some(a), Some(b)) if a >= half && b < half)
            });
            let crossing = match (bracket, sim.as_mut()) {
                (Some(k), Some(sim)) => {
                    let (mut lo, mut hi) = (out[k - 1].speed, out[k].speed);
                    let mut ok = true;
                    while ok && hi / lo > 1.001 {
                        let mid = (lo * hi).sqrt();
                        match sim.solve(mid) {
                            Ok(p) if p.mu >= half => lo = mid,
                            Ok(_) => hi = mid,
                            Err(_) => ok = false,
                        }
                    }
                    ok.then(|| (lo * hi).sqrt())
                }
                _ => None,
            };
            (out, crossing)
        },
    );
    let crossings: Vec<((String, &'static str), Option<f64>)> = rows
        .iter()
        .zip(&jobs)
        .map(|((_, c), j)| ((problems[j.0].web_id.clone(), j.1), *c))
        .collect();
    let rows: Vec<Vec<Prediction>> = rows.into_iter().map(|r| r.0).collect();
    study.predictions = rows.into_iter().flatten().collect();
    for p in problems {
        let Some(fit) = study.fits.iter().find(|f| f.web_id == p.web_id) else {
            continue;
        };
        let half = 0.5 * fit.mu0;
        let (vs, ms): (Vec<f64>, Vec<f64>) = p.points.iter().map(|d| (d.speed, d.mu_d)).unzip();
        let measured = log_interp_crossing(&vs, &ms, half);
        let mut predicted = Vec::new();
        for model in ["fitted", "sum", "rms", "max"] {
            let c = crossings
                .iter()
                .find(|((w, m), _)| *w == p.web_id && *m == model)
                .and_then(|c| c.1);
            predicted.push((model, c));
        }
        let selected = study
            .engagement
            .iter()
            .find(|e| e.web_id == p.web_id)
            .and_then(|e| e.rule)
            .map(|r| r.name());
        study.loss_speeds.push(LossSpeed {
            web_id: p.web_id.clone(),
            mu0: fit.mu0,
            measured,
            predicted,
            selected_rule: selected,
        });
    }
}
