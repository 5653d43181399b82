//! The whole contact-parameter study over a measured dataset: engagement heights from
//! roughness (Table 5), grid fits per web at the paper's μ0 and the μ0 sensitivity study
//! (Table 4, Fig. 4), refinement and profile intervals, predictions (Fig. 11) and the
//! speeds at 50 % traction loss (Fig. 10). Work units run on rayon; results are
//! collected in a fixed order, so they do not depend on the number of threads.
//!
//! [`run`] goes through its phases in order, each a function over the study's fixed
//! inputs (`Setup`: problems, targets, axes): sweep (the paper's two grids), refine
//! (Nelder–Mead), profile (intervals and error surfaces) and predict. A web is fitted on
//! one nonvented roller ([`fit_roller`]); the predict phase solves its curves on every
//! roller its logs name (radius and grooves of each) and sets each point on another
//! roller beside the prediction, out of sample ([`TransferRow`]).

use std::collections::BTreeMap;

use serde::Deserialize;

use super::profile::{interval, profile, ProfilePoint};
use super::{
    argmin, linspace, nelder_mead, profile_interval, refined_axis, Evaluation, Evaluator,
    TractionDatum, WebProblem, FIT_STEP_TOLERANCE,
};
use crate::measure::{natural_cmp, Measurements, SurfaceSummary, TractionRow};
use crate::physics::{
    Air, Case, Numerics, Parabolic, PhysicsOptions, Roller, Simulator, TensionRule, Web,
};
use crate::stats::contact::{engagement_height, select_rule, CompositeRule};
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
    /// The roller of the curve (the web's fit roller, or another one it was tested on).
    pub roller_id: String,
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
    pub roller_id: String,
    /// The roller α, β were fitted on (false: predicted out of sample).
    pub fitted_roller: bool,
    pub mu0: f64,
    pub measured: Option<f64>,
    /// (model, predicted speed).
    pub predicted: Vec<(&'static str, Option<f64>)>,
    pub selected_rule: Option<&'static str>,
}

/// A measured point of a web on a roller it was not fitted on (a grooved roller, or
/// another nonvented one), beside μm predicted from the fit on its fit roller.
#[derive(Debug, Clone)]
pub struct TransferRow {
    pub web_id: String,
    pub roller_id: String,
    pub fitted_roller_id: String,
    pub grooved: bool,
    pub test_id: String,
    pub speed: f64,
    /// Mid-wrap tension of the point (N/m), from its exit tension and μd.
    pub tension: f64,
    pub mu_d: f64,
    pub mu_d_std: Option<f64>,
    pub mu0: f64,
    /// The fit's (α_m, β_m): the grid optimum, as the predicted curves.
    pub alpha: f64,
    pub beta: f64,
    /// μm = μ0 Fc/Fb, None where the solve failed.
    pub predicted: Option<f64>,
    /// The tester's standard deviation of μd (measurement_ci95 / 1.96).
    pub sigma: f64,
}

impl TransferRow {
    /// μd − μm.
    pub fn residual(&self) -> Option<f64> {
        self.predicted.map(|p| self.mu_d - p)
    }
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
    /// Measured points on rollers a web was not fitted on, against the prediction.
    pub transfer: Vec<TransferRow>,
    pub solves: usize,
    pub failed_solves: usize,
}

/// The roller a web is fitted on: of the nonvented rollers its traction logs name, the
/// one with the most logs (ties: the first in natural order). None when the web has no
/// log on a nonvented roller: α, β are fitted where the baseline model holds, and a
/// grooved roller's logs are predicted from that fit, never fitted.
pub fn fit_roller<'a>(m: &'a Measurements, web_id: &str) -> Option<&'a str> {
    let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
    for t in m
        .traction
        .iter()
        .filter(|t| t.web_id == web_id && t.roller.grooves.is_none())
    {
        *counts.entry(t.roller_id.as_str()).or_default() += 1;
    }
    counts
        .into_iter()
        .max_by(|a, b| a.1.cmp(&b.1).then_with(|| natural_cmp(b.0, a.0)))
        .map(|c| c.0)
}

/// The rollers a web's traction logs name: its fit roller first, then the others in
/// natural order (empty without a fit roller).
pub fn web_rollers<'a>(m: &'a Measurements, web_id: &str) -> Vec<&'a str> {
    let Some(fitted) = fit_roller(m, web_id) else {
        return Vec::new();
    };
    let mut others: Vec<&str> = m
        .traction
        .iter()
        .filter(|t| t.web_id == web_id && t.roller_id != fitted)
        .map(|t| t.roller_id.as_str())
        .collect();
    others.sort_by(|a, b| natural_cmp(a, b));
    others.dedup();
    std::iter::once(fitted).chain(others).collect()
}

/// A web's traction points on one roller, by speed, each with the row it comes from.
fn roller_points<'a>(
    m: &'a Measurements,
    web_id: &str,
    roller_id: &str,
) -> Vec<(&'a TractionRow, TractionDatum)> {
    let mut points: Vec<(&TractionRow, TractionDatum)> = m
        .traction
        .iter()
        .filter(|t| t.web_id == web_id && t.roller_id == roller_id)
        .filter_map(|t| {
            let mu = t.point.mu_d?.mean;
            let d = TractionDatum {
                speed: t.speed_setpoint,
                mu_d: mu,
                tension: 0.5 * t.exit_tension_setpoint * (1.0 + (-mu * t.wrap_angle).exp()),
            };
            Some((t, d))
        })
        .collect();
    points.sort_by(|a, b| a.1.speed.total_cmp(&b.1.speed));
    points
}

/// A web's problem on one roller (its radius and grooves, the wrap angle of its first
/// log); None without catalog entries or test points, or when the model refuses them.
pub fn roller_problem(
    m: &Measurements,
    web_id: &str,
    roller_id: &str,
    cfg: &FitConfig,
) -> Option<WebProblem> {
    let w = m.webs.iter().find(|w| w.web_id == web_id)?;
    let first = m
        .traction
        .iter()
        .find(|t| t.web_id == web_id && t.roller_id == roller_id)?;
    let points: Vec<TractionDatum> = roller_points(m, web_id, roller_id)
        .into_iter()
        .map(|p| p.1)
        .collect();
    let mut roller = Roller::try_new(first.roller.radius_m, first.wrap_angle).ok()?;
    if let Some(g) = first.roller.grooves {
        roller = roller.with_grooves(g);
    }
    let case = Case {
        roller,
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

/// A web's fitting problem: its points on its fit roller ([`fit_roller`]).
pub fn web_problem(m: &Measurements, web_id: &str, cfg: &FitConfig) -> Option<WebProblem> {
    roller_problem(m, web_id, fit_roller(m, web_id)?, cfg)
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

/// The (α, β) search of a study: the allowed ranges, the first grid over them and the
/// measurement's standard deviation.
struct Axes {
    alpha: (f64, f64),
    beta: (f64, f64),
    n: usize,
    a1: Vec<f64>,
    b1: Vec<f64>,
    da: f64,
    db: f64,
    sigma: f64,
}

impl Axes {
    fn new(fc: &FitConfig) -> Self {
        let alpha = (fc.alpha_um[0] * 1e-6, fc.alpha_um[1] * 1e-6);
        let beta = (fc.beta_pa[0], fc.beta_pa[1]);
        let n = fc.grid_points.max(2);
        let a1 = linspace(alpha.0, alpha.1, n);
        let b1 = linspace(beta.0, beta.1, n);
        let (da, db) = (a1[1] - a1[0], b1[1] - b1[0]);
        Self {
            alpha,
            beta,
            n,
            a1,
            b1,
            da,
            db,
            sigma: fc.measurement_ci95 / crate::stats::Z95,
        }
    }

    fn inside(&self, a: f64, b: f64) -> bool {
        (self.alpha.0..=self.alpha.1).contains(&a) && (self.beta.0..=self.beta.1).contains(&b)
    }
}

/// One fit to make: a web (index into the problems) at one μ0.
struct Target {
    web: usize,
    mu0: f64,
    source: &'static str,
    /// The web's own μ0 (refined, profiled, predicted), not a sensitivity value.
    main: bool,
}

/// The study's fixed inputs, shared by its phases.
struct Setup<'a> {
    problems: &'a [WebProblem],
    targets: &'a [Target],
    axes: &'a Axes,
    fc: &'a FitConfig,
}

/// A target's first-sweep optimum and the second sweep's (α, β) axes about it.
type SecondSweep = (Option<Optimum>, Option<(Vec<f64>, Vec<f64>)>);

/// What the sweeps evaluated: every (web, α, β) solved, and per target its
/// [`SecondSweep`].
struct Sweeps {
    cache: BTreeMap<Key, Evaluation>,
    second: Vec<SecondSweep>,
}

/// Solves counted outside the sweeps' cache (refinement and profiles).
#[derive(Default)]
struct ExtraSolves {
    total: usize,
    failed: usize,
}

/// Run the study: engagement heights, then the phases sweep, refine, profile (with the
/// intervals and error surfaces) and predict.
pub fn run(m: &Measurements, cfg: &StudyConfig) -> Study {
    let fc = &cfg.fit;
    let mut web_ids: Vec<String> = m.webs.iter().map(|w| w.web_id.clone()).collect();
    web_ids.sort_by_key(|id| (id.len(), id.clone()));
    let mut study = Study {
        engagement: engagement_rows(m, &web_ids),
        ..Study::default()
    };
    let problems: Vec<WebProblem> = web_ids
        .iter()
        .filter_map(|id| web_problem(m, id, fc))
        .collect();
    let targets = targets(m, fc, &problems);
    let axes = Axes::new(fc);
    let (setup, sweeps) = swept(&problems, &targets, &axes, fc);
    let mut fits = grid_fits(&setup, &sweeps);
    let mut extra = refine(&setup, &mut fits);
    profile_fits(&setup, &mut fits, &mut extra);
    for (k, fit) in fits.iter_mut().enumerate() {
        intervals(&setup, &sweeps, k, fit);
        study.surface.extend(surface_rows(&setup, &sweeps, k));
    }
    study.solves = sweeps.cache.values().map(|e| e.ratios.len()).sum::<usize>() + extra.total;
    study.failed_solves = sweeps.cache.values().map(|e| e.failures).sum::<usize>() + extra.failed;
    for (k, f) in fits.into_iter().enumerate() {
        if targets[k].main {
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

/// Each web's problem on its fit roller with its own μ0 (the targets [`run`] refines and
/// reports, in its order); a web without a μ0 is left out.
pub fn web_targets(m: &Measurements, fc: &FitConfig) -> Vec<(WebProblem, f64)> {
    let mut web_ids: Vec<String> = m.webs.iter().map(|w| w.web_id.clone()).collect();
    web_ids.sort_by_key(|id| (id.len(), id.clone()));
    let problems: Vec<WebProblem> = web_ids
        .iter()
        .filter_map(|id| web_problem(m, id, fc))
        .collect();
    let mut fc = fc.clone();
    fc.mu0_sensitivity.clear();
    fc.mu0_sensitivity_override.clear();
    targets(m, &fc, &problems)
        .into_iter()
        .map(|t| (problems[t.web].clone(), t.mu0))
        .collect()
}

/// Each (problem, μ0)'s grid optimum from [`grid_optima`], with the solves it took.
#[derive(Debug, Clone, Default)]
pub struct GridOptima {
    /// The second sweep's best grid point (α in m, β in Pa, its ε²); None where no grid
    /// point could be evaluated.
    pub optima: Vec<Option<Optimum>>,
    pub solves: usize,
    pub failed_solves: usize,
}

/// The second sweep's grid optimum of each (problem, μ0): the two sweeps of [`run`]
/// without its refinement, the start of a fit of the contact law. Each optimum depends on
/// its own problem, μ0 and `fc`'s ranges and grid alone (every sweep path stays on one
/// web), never on the others in the list.
pub fn grid_optima(list: &[(WebProblem, f64)], fc: &FitConfig) -> GridOptima {
    let problems: Vec<WebProblem> = list.iter().map(|t| t.0.clone()).collect();
    let targets: Vec<Target> = list
        .iter()
        .enumerate()
        .map(|(web, t)| Target {
            web,
            mu0: t.1,
            source: "given",
            main: true,
        })
        .collect();
    let axes = Axes::new(fc);
    let (setup, sweeps) = swept(&problems, &targets, &axes, fc);
    GridOptima {
        optima: grid_fits(&setup, &sweeps)
            .into_iter()
            .map(|f| f.second)
            .collect(),
        solves: sweeps.cache.values().map(|e| e.ratios.len()).sum(),
        failed_solves: sweeps.cache.values().map(|e| e.failures).sum(),
    }
}

/// The measured roller surface a web's engagement height is made with: that of its fit
/// roller ([`fit_roller`]) when its logs name one (None when that roller has no roughness
/// maps), else the first roller surface measured.
pub fn roller_surface<'a>(m: &'a Measurements, web_id: &str) -> Option<&'a SurfaceSummary> {
    match fit_roller(m, web_id) {
        Some(r) => m.surface(r).filter(|s| s.is_roller),
        None => m.surfaces.iter().find(|s| s.is_roller),
    }
}

/// Table 5 from the measured roughness, per web with a roughness summary and a measured
/// roller surface ([`roller_surface`]).
fn engagement_rows(m: &Measurements, web_ids: &[String]) -> Vec<EngagementRow> {
    let mut rows = Vec::new();
    for id in web_ids {
        let (Some(s), Some(r)) = (m.surface(id), roller_surface(m, id)) else {
            continue;
        };
        let mut row = engagement_row(id, (s.s5p.mean, s.s10z.mean), (r.s5p.mean, r.s10z.mean));
        if let (Some(cw), Some(cr)) = (s.alpha_locations.ci95, r.alpha_locations.ci95) {
            row.sum_ci95 = Some((cw * cw + cr * cr).sqrt());
            row.rms_ci95 = Some(
                ((row.alpha_web * cw).powi(2) + (row.alpha_roller * cr).powi(2)).sqrt() / row.rms,
            );
        }
        rows.push(row);
    }
    rows
}

/// The fits to make: each web at its own μ0 (when known) and at every sensitivity μ0.
fn targets(m: &Measurements, fc: &FitConfig, problems: &[WebProblem]) -> Vec<Target> {
    let mut targets = Vec::new();
    for (w, p) in problems.iter().enumerate() {
        let (mu0, source) = match fc.mu0_override.get(&p.web_id) {
            Some(v) => (*v, "config"),
            None => (
                m.mu_low_speed(&p.web_id).map_or(f64::NAN, |s| s.mean),
                "low-speed test",
            ),
        };
        if mu0.is_finite() {
            targets.push(Target {
                web: w,
                mu0,
                source,
                main: true,
            });
        }
        let list = fc
            .mu0_sensitivity_override
            .get(&p.web_id)
            .unwrap_or(&fc.mu0_sensitivity);
        for &s in list {
            targets.push(Target {
                web: w,
                mu0: s,
                source: "sensitivity",
                main: false,
            });
        }
    }
    targets
}

/// The study's fixed inputs and its two sweeps, where every phase starts.
fn swept<'a>(
    problems: &'a [WebProblem],
    targets: &'a [Target],
    axes: &'a Axes,
    fc: &'a FitConfig,
) -> (Setup<'a>, Sweeps) {
    let setup = Setup {
        problems,
        targets,
        axes,
        fc,
    };
    let sweeps = sweep(&setup);
    (setup, sweeps)
}

/// Sweep 1 (one column per web and α over the whole range), then sweep 2 about each
/// target's first optimum, every grid point solved once per web.
fn sweep(s: &Setup) -> Sweeps {
    let ax = s.axes;
    let mut cache: BTreeMap<Key, Evaluation> = BTreeMap::new();
    let cols: Vec<(usize, f64, Vec<f64>)> = (0..s.problems.len())
        .flat_map(|w| ax.a1.iter().map(move |&a| (w, a)))
        .map(|(w, a)| (w, a, ax.b1.clone()))
        .collect();
    run_columns(s.problems, cols, &mut cache);
    let mut second = Vec::new();
    let mut needed: BTreeMap<(usize, u64), (f64, Vec<f64>)> = BTreeMap::new();
    for t in s.targets {
        let w = t.web;
        let first = grid_optimum(&cache, &s.problems[w], w, &ax.a1, &ax.b1, t.mu0);
        let axes = first.map(|f| {
            (
                refined_axis(f.alpha, ax.da, ax.n, ax.alpha.0, ax.alpha.1),
                refined_axis(f.beta, ax.db, ax.n, ax.beta.0, ax.beta.1),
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
        second.push((first, axes));
    }
    let cols: Vec<(usize, f64, Vec<f64>)> = needed
        .into_iter()
        .filter(|(_, (_, bs))| !bs.is_empty())
        .map(|((w, _), (a, mut bs))| {
            bs.sort_by(|x, y| x.total_cmp(y));
            (w, a, bs)
        })
        .collect();
    run_columns(s.problems, cols, &mut cache);
    Sweeps { cache, second }
}

/// Each target's fit with its grid optima; the rest is filled by the later phases.
fn grid_fits(s: &Setup, sweeps: &Sweeps) -> Vec<WebFit> {
    s.targets
        .iter()
        .zip(&sweeps.second)
        .map(|(t, (first, axes))| {
            let p = &s.problems[t.web];
            let second = axes
                .as_ref()
                .and_then(|(aa, bb)| grid_optimum(&sweeps.cache, p, t.web, aa, bb, t.mu0));
            WebFit {
                web_id: p.web_id.clone(),
                mu0: t.mu0,
                mu0_source: t.source,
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
        .collect()
}

/// Nelder–Mead from the second-sweep optimum for each web's own μ0 (one unit per web).
/// Its evaluations count as solves but stay out of the profiles: a profile needs each
/// parameter value tried against several values of the other.
fn refine(s: &Setup, fits: &mut [WebFit]) -> ExtraSolves {
    let ax = s.axes;
    let jobs: Vec<(usize, usize, Optimum)> = s
        .targets
        .iter()
        .enumerate()
        .filter(|(_, t)| t.main && s.fc.refine)
        .filter_map(|(k, t)| Some((k, t.web, fits[k].second?)))
        .collect();
    let shared: &[WebFit] = fits;
    let refined: Vec<(usize, Option<Optimum>, usize, Vec<Evaluation>)> = longest_first(
        &jobs,
        |&(_, w, _)| s.problems[w].points.len() as f64,
        |&(k, w, start)| {
            let p = &s.problems[w];
            let mu0 = shared[k].mu0;
            let mut ev = Evaluator::new(p).with_step_tolerance(FIT_STEP_TOLERANCE);
            let mut seen = Vec::new();
            let mut f = |x: [f64; 2]| {
                let (a, b) = (x[0] * 1e-6, x[1].exp());
                if !ax.inside(a, b) {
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
                [0.3 * ax.da * 1e6, 0.5 * (ax.db / start.beta).min(1.0)],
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
    let mut extra = ExtraSolves::default();
    for (k, opt, evals, seen) in refined {
        fits[k].refined = opt;
        fits[k].refine_evaluations = evals;
        for e in seen {
            extra.total += e.ratios.len();
            extra.failed += e.failures;
            fits[k].failed_solves += e.failures;
        }
    }
    extra
}

/// A contact parameter of the fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Param {
    /// α, the asperity-contact height scale (m).
    Alpha,
    /// β, the asperity stiffness (Pa).
    Beta,
}

/// One work unit of the profiles: a target's profile in one parameter.
#[derive(Debug, Clone, Copy)]
struct ProfileJob {
    target: usize,
    web: usize,
    param: Param,
}

/// What a profile job found, with the solves it cost.
struct ProfileRun {
    target: usize,
    param: Param,
    points: Vec<ProfilePoint>,
    solves: usize,
    failed: usize,
}

/// Honest intervals for each web's own μ0: profiles about the best point found, each
/// over the whole allowed range (one work unit per web and parameter).
fn profile_fits(s: &Setup, fits: &mut [WebFit], extra: &mut ExtraSolves) {
    let ax = s.axes;
    let sigma = ax.sigma;
    let jobs: Vec<ProfileJob> = s
        .targets
        .iter()
        .enumerate()
        .filter(|(_, t)| t.main && s.fc.profiles)
        .flat_map(|(k, t)| {
            [Param::Alpha, Param::Beta].map(|param| ProfileJob {
                target: k,
                web: t.web,
                param,
            })
        })
        .collect();
    let alpha_axis = linspace(ax.alpha.0, ax.alpha.1, PROFILE_POINTS);
    let beta_axis: Vec<f64> = linspace(ax.beta.0.ln(), ax.beta.1.ln(), PROFILE_POINTS)
        .into_iter()
        .map(f64::exp)
        .collect();
    let shared: &[WebFit] = fits;
    let profiles: Vec<ProfileRun> = longest_first(
        &jobs,
        |j| s.problems[j.web].points.len() as f64,
        |j| {
            let k = j.target;
            let best = shared[k].refined.or(shared[k].second)?;
            let p = &s.problems[j.web];
            let mu0 = shared[k].mu0;
            let mut ev = Evaluator::new(p).with_step_tolerance(FIT_STEP_TOLERANCE);
            let (mut solves, mut failed) = (0usize, 0usize);
            let mut chi2 = |a: f64, b: f64| {
                let e = ev.eval(a, b);
                solves += e.ratios.len();
                failed += e.failures;
                e.error2(&p.points, mu0).map(|v| v / (sigma * sigma))
            };
            let c_best = best.error2 / (sigma * sigma);
            let points = match j.param {
                Param::Alpha => {
                    let start = (best.alpha, best.beta, c_best);
                    profile(&mut chi2, start, &alpha_axis, ax.beta, true)
                }
                Param::Beta => {
                    let mut swapped = |b: f64, a: f64| chi2(a, b);
                    let start = (best.beta, best.alpha, c_best);
                    profile(&mut swapped, start, &beta_axis, ax.alpha, false)
                }
            };
            Some(ProfileRun {
                target: k,
                param: j.param,
                points,
                solves,
                failed,
            })
        },
    )
    .into_iter()
    .flatten()
    .collect();
    for r in profiles {
        extra.total += r.solves;
        extra.failed += r.failed;
        let fit = &mut fits[r.target];
        fit.failed_solves += r.failed;
        match r.param {
            Param::Alpha => fit.profile_alpha = r.points,
            Param::Beta => fit.profile_beta = r.points,
        }
    }
}

/// A target's evaluation counts, its grid-point intervals (the fit's own grids: sweep 1
/// and its sweep 2, where every parameter value was tried against the other's full axis),
/// replaced by the profile intervals where the profiles ran.
fn intervals(s: &Setup, sweeps: &Sweeps, k: usize, fit: &mut WebFit) {
    let (w, mu0, sigma) = (s.targets[k].web, s.targets[k].mu0, s.axes.sigma);
    let p = &s.problems[w];
    let evs: Vec<&Evaluation> = sweeps
        .cache
        .range((w, 0, 0)..=(w, u64::MAX, u64::MAX))
        .map(|(_, e)| e)
        .collect();
    fit.evaluations = evs.len();
    fit.failed_evaluations = evs.iter().filter(|e| e.failures > 0).count();
    fit.failed_solves += evs.iter().map(|e| e.failures).sum::<usize>();
    let chi: Vec<(f64, f64, f64)> = fit_grid(s, sweeps, k)
        .into_iter()
        .filter_map(|(a, b)| {
            sweeps
                .cache
                .get(&key(w, a, b))
                .and_then(|e| e.error2(&p.points, mu0))
                .map(|v| (a, b, v / (sigma * sigma)))
        })
        .collect();
    let on_alpha: Vec<(f64, f64)> = chi.iter().map(|c| (c.0, c.2)).collect();
    let on_beta: Vec<(f64, f64)> = chi.iter().map(|c| (c.1, c.2)).collect();
    fit.chi2_min = chi.iter().map(|c| c.2).reduce(f64::min);
    let dof = (p.points.len() as f64 - 2.0).max(1.0);
    fit.birge_ratio = fit.chi2_min.map_or(1.0, |c| (c / dof).max(1.0));
    let (a0, a1, arise) = profile_interval(&on_alpha, 3.84);
    let (b0, b1, brise) = profile_interval(&on_beta, 3.84);
    (fit.alpha_ci, fit.beta_ci) = ((a0, a1), (b0, b1));
    (fit.alpha_profile_rise, fit.beta_profile_rise) = (arise, brise);
    let scaled = 3.84 * fit.birge_ratio;
    let (a0, a1, _) = profile_interval(&on_alpha, scaled);
    let (b0, b1, _) = profile_interval(&on_beta, scaled);
    (fit.alpha_ci_scaled, fit.beta_ci_scaled) = ((a0, a1), (b0, b1));
    if !fit.profile_alpha.is_empty() && !fit.profile_beta.is_empty() {
        profile_intervals(fit, sigma, dof);
    } else {
        fit.best = fit.refined.or(fit.second);
    }
}

/// The (α, β) points of a target's own grids: sweep 1 and its sweep 2.
fn fit_grid(s: &Setup, sweeps: &Sweeps, k: usize) -> Vec<(f64, f64)> {
    let ax = s.axes;
    let mut grid: Vec<(f64, f64)> = ax
        .a1
        .iter()
        .flat_map(|&a| ax.b1.iter().map(move |&b| (a, b)))
        .collect();
    if let Some((aa, bb)) = &sweeps.second[k].1 {
        grid.extend(aa.iter().flat_map(|&a| bb.iter().map(move |&b| (a, b))));
    }
    grid
}

/// The profiles about the best point replace the grid-point intervals: the best point
/// found on either profile belongs to both, so each interval is about the global minimum
/// and contains it.
fn profile_intervals(fit: &mut WebFit, sigma: f64, dof: f64) {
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
    (fit.alpha_ci, fit.beta_ci) = ((a0, a1), (b0, b1));
    (fit.alpha_profile_rise, fit.beta_profile_rise) = (ar, br);
    let scaled = 3.84 * fit.birge_ratio;
    let (a0, a1, _) = interval(&fit.profile_alpha, scaled);
    let (b0, b1, _) = interval(&fit.profile_beta, scaled);
    (fit.alpha_ci_scaled, fit.beta_ci_scaled) = ((a0, a1), (b0, b1));
}

/// Error surfaces (Fig. 4) of one target: both sweeps at its μ0.
fn surface_rows(s: &Setup, sweeps: &Sweeps, k: usize) -> Vec<SurfacePoint> {
    let (w, mu0) = (s.targets[k].web, s.targets[k].mu0);
    let p = &s.problems[w];
    let mut rows = Vec::new();
    let mut add = |sweep: u8, aa: &[f64], bb: &[f64]| {
        for &a in aa {
            for &b in bb {
                if let Some(e) = sweeps.cache.get(&key(w, a, b)) {
                    rows.push(SurfacePoint {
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
    add(1, &s.axes.a1, &s.axes.b1);
    if let Some((aa, bb)) = &sweeps.second[k].1 {
        add(2, aa, bb);
    }
    rows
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

/// A fitted web on one of its rollers: the roller it was fitted on, or another one
/// (predicted out of sample), with the measured points there and the exit tension held.
struct RollerCase<'a> {
    fit: &'a WebFit,
    roller_id: String,
    fitted: bool,
    problem: WebProblem,
    /// (test_id, μd standard deviation over ramps) of each point of the problem.
    tests: Vec<(String, Option<f64>)>,
    exit_tension: f64,
}

/// Every fitted web on every roller its logs name, its fit roller first.
fn roller_cases<'a>(
    m: &Measurements,
    cfg: &FitConfig,
    problems: &[WebProblem],
    fits: &'a [WebFit],
) -> Vec<RollerCase<'a>> {
    let mut out = Vec::new();
    for p in problems {
        let Some(fit) = fits.iter().find(|f| f.web_id == p.web_id) else {
            continue;
        };
        for (k, roller) in web_rollers(m, &p.web_id).into_iter().enumerate() {
            let problem = if k == 0 {
                Some(p.clone())
            } else {
                roller_problem(m, &p.web_id, roller, cfg)
            };
            let Some(problem) = problem else {
                continue;
            };
            let rows = roller_points(m, &p.web_id, roller);
            let exit_tension = m
                .traction
                .iter()
                .find(|t| t.web_id == p.web_id && t.roller_id == roller)
                .map_or(175.0, |t| t.exit_tension_setpoint);
            out.push(RollerCase {
                fit,
                roller_id: roller.to_string(),
                fitted: k == 0,
                problem,
                tests: rows
                    .iter()
                    .map(|(t, _)| (t.test_id.clone(), t.point.mu_d.and_then(|s| s.std)))
                    .collect(),
                exit_tension,
            });
        }
    }
    out
}

/// One predicted curve: a web on one roller (index into the roller cases) with one
/// model's (α, β).
struct CurveJob {
    case: usize,
    model: &'static str,
    alpha: f64,
    beta: f64,
    beta_source: &'static str,
}

/// The curves of each web on each roller: the fitted (α_m, β_m) and the three
/// composite rules of eq. 13 (β from the pooled stack compression where measured).
fn curve_jobs(m: &Measurements, study: &Study, cases: &[RollerCase]) -> Vec<CurveJob> {
    let mut jobs = Vec::new();
    for (c, rc) in cases.iter().enumerate() {
        // The paper predicts with the grid optimum (α_m, β_m); the refinement is reported.
        let Some(best) = rc.fit.second else {
            continue;
        };
        let web = &rc.fit.web_id;
        jobs.push(CurveJob {
            case: c,
            model: "fitted",
            alpha: best.alpha,
            beta: best.beta,
            beta_source: "fitted",
        });
        let stack = m
            .compliance
            .iter()
            .find(|s| &s.web_id == web && s.stack_id == "pooled");
        let (beta, src) = stack.map_or((best.beta, "fitted"), |s| {
            (s.fit.beta_pa, "stack compression")
        });
        if let Some(e) = study.engagement.iter().find(|e| &e.web_id == web) {
            for (name, a) in [("sum", e.sum), ("rms", e.rms), ("max", e.max)] {
                jobs.push(CurveJob {
                    case: c,
                    model: name,
                    alpha: a,
                    beta,
                    beta_source: src,
                });
            }
        }
    }
    jobs
}

/// One curve over `speeds` with the exit tension held, and the speed where μm = μ0/2:
/// bracketed on the curve, then bisected in log V with the solver itself (to 0.1 %),
/// rather than interpolated on a coarse curve.
fn solve_curve(rc: &RollerCase, job: &CurveJob, speeds: &[f64]) -> (Vec<Prediction>, Option<f64>) {
    let mu0 = rc.fit.mu0;
    let mut case = rc.problem.case.clone();
    case.contact = Parabolic {
        alpha: job.alpha,
        beta: job.beta,
    }
    .into();
    case.mu0 = mu0;
    let mut sim = Simulator::new(case, TensionRule::ExitHeld(rc.exit_tension)).ok();
    let mut out = Vec::new();
    for &v in speeds {
        let (mu, t, ok) = match sim.as_mut().map(|s| s.solve(v)) {
            Some(Ok(p)) => (Some(p.mu), Some(p.tension), true),
            _ => (None, None, false),
        };
        out.push(Prediction {
            web_id: rc.fit.web_id.clone(),
            roller_id: rc.roller_id.clone(),
            model: job.model,
            alpha: job.alpha,
            beta: job.beta,
            beta_source: job.beta_source,
            mu0,
            speed: v,
            mu,
            tension: t,
            converged: ok,
        });
    }
    let half = 0.5 * mu0;
    let bracket = (1..out.len()).find(
        |&k| matches!((out[k - 1].mu, out[k].mu), (Some(a), Some(b)) if a >= half && b < half),
    );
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
}

/// The predict phase: the curves of every web on every roller (Fig. 11), the 50 % loss
/// speeds (Fig. 10), and each other roller's measured points against the prediction
/// from the fit roller's (α, β), out of sample.
fn predict(m: &Measurements, cfg: &StudyConfig, problems: &[WebProblem], study: &mut Study) {
    let pc = &cfg.predict;
    let speeds: Vec<f64> = (0..pc.points)
        .map(|k| {
            pc.speeds_m_per_s[0]
                * (pc.speeds_m_per_s[1] / pc.speeds_m_per_s[0])
                    .powf(k as f64 / (pc.points - 1) as f64)
        })
        .collect();
    let fits = std::mem::take(&mut study.fits);
    let cases = roller_cases(m, &cfg.fit, problems, &fits);
    let jobs = curve_jobs(m, study, &cases);
    let curves: Vec<(Vec<Prediction>, Option<f64>)> = longest_first(
        &jobs,
        |_| 1.0, // every job solves the same speeds
        |job| solve_curve(&cases[job.case], job, &speeds),
    );
    let mut crossings: Vec<Vec<(&'static str, Option<f64>)>> = vec![Vec::new(); cases.len()];
    for (job, (_, c)) in jobs.iter().zip(&curves) {
        crossings[job.case].push((job.model, *c));
    }
    study.predictions = curves.into_iter().flat_map(|c| c.0).collect();
    for (rc, found) in cases.iter().zip(&crossings) {
        let half = 0.5 * rc.fit.mu0;
        let (vs, ms): (Vec<f64>, Vec<f64>) =
            rc.problem.points.iter().map(|d| (d.speed, d.mu_d)).unzip();
        let predicted = ["fitted", "sum", "rms", "max"]
            .into_iter()
            .map(|model| {
                let c = found.iter().find(|f| f.0 == model).and_then(|f| f.1);
                (model, c)
            })
            .collect();
        let selected = study
            .engagement
            .iter()
            .find(|e| e.web_id == rc.fit.web_id)
            .and_then(|e| e.rule)
            .map(|r| r.name());
        study.loss_speeds.push(LossSpeed {
            web_id: rc.fit.web_id.clone(),
            roller_id: rc.roller_id.clone(),
            fitted_roller: rc.fitted,
            mu0: rc.fit.mu0,
            measured: log_interp_crossing(&vs, &ms, half),
            predicted,
            selected_rule: selected,
        });
    }
    study.transfer = transfer_rows(&cases, cfg.fit.measurement_ci95);
    study.fits = fits;
}

/// Each measured point of a web on a roller it was not fitted on, against μm at the
/// fit's (α_m, β_m) (the grid optimum the curves use) and μ0 solved at the point's speed and mid-wrap tension (the fit's
/// own evaluation, out of sample).
fn transfer_rows(cases: &[RollerCase], ci95: f64) -> Vec<TransferRow> {
    let sigma = ci95 / crate::stats::Z95;
    let fitted_on = |web: &str| {
        cases
            .iter()
            .find(|c| c.fitted && c.fit.web_id == web)
            .map_or(String::new(), |c| c.roller_id.clone())
    };
    // The other rollers' cases of fitted webs, each with its web's best fit.
    let others: Vec<(&RollerCase, Optimum)> = cases
        .iter()
        .filter(|c| !c.fitted)
        .filter_map(|c| Some((c, c.fit.second?)))
        .collect();
    let rows: Vec<Vec<TransferRow>> = longest_first(
        &others,
        |(c, _)| c.problem.points.len() as f64,
        |&(rc, best)| {
            let mu0 = rc.fit.mu0;
            let mut ev = Evaluator::new(&rc.problem).with_step_tolerance(FIT_STEP_TOLERANCE);
            let e = ev.eval(best.alpha, best.beta);
            rc.problem
                .points
                .iter()
                .zip(&rc.tests)
                .zip(&e.ratios)
                .map(|((d, (test_id, std)), r)| TransferRow {
                    web_id: rc.fit.web_id.clone(),
                    roller_id: rc.roller_id.clone(),
                    fitted_roller_id: fitted_on(&rc.fit.web_id),
                    grooved: rc.problem.case.roller.grooves.is_some(),
                    test_id: test_id.clone(),
                    speed: d.speed,
                    tension: d.tension,
                    mu_d: d.mu_d,
                    mu_d_std: *std,
                    mu0,
                    alpha: best.alpha,
                    beta: best.beta,
                    predicted: r.map(|r| mu0 * r),
                    sigma,
                })
                .collect()
        },
    );
    rows.into_iter().flatten().collect()
}
