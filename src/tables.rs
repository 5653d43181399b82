//! Every table the pipeline writes, declared once: name, what a row is, sort key, the
//! inputs it depends on, and one line per column (name, unit, description, when null,
//! how to get the value). `docs/tables.md` is generated from these declarations
//! ([`catalog`]); the builders below turn stage results into [`Table`]s.
//!
//! Adding a column is one line in its table's declaration.

use crate::diagnose::design::ProposedPoint;
use crate::diagnose::residuals::ResidualRow;
use crate::diagnose::{CandidateRow, Diagnosis, DiagnosisRow, ParamValue};
use crate::fit::study::{
    EngagementRow, LossSpeed, Prediction, Study, StudyConfig, SurfacePoint, TransferRow, WebFit,
};
use crate::fit::web_profiles::{ProfileNode, ProfileSpeed, WebProfiles};
use crate::measure::{
    ComplianceRow, FrictionStrip, LocationMean, Measurements, Reject, RoughnessSample,
    SurfaceSummary, TractionRow,
};
use crate::output::parquet::{OutputError, Table};
use crate::output::provenance::Provenance;
use crate::output::schema::{
    bool, f64, i64, markdown, opt_f64, opt_i64, opt_str, record_list, str, str_list, FieldDef,
    Inputs, Record, TableDef, TableDoc,
};
use crate::stats::summary::{summarize, Summary};

const ROUGHNESS: Inputs = Inputs::Prefixes(&["roughness/"]);
const ALL: Inputs = Inputs::Prefixes(&[""]);

// ---------------------------------------------------------------------------------------
// Measurement tables

#[rustfmt::skip]
pub fn roughness_samples() -> TableDef<RoughnessSample> {
    TableDef { name: "roughness_samples", about: "One height map (one sample of one location of one surface), levelled and reduced to ISO 25178-2 parameters.", key: &["surface_id", "location", "sample", "file"], inputs: ROUGHNESS, cols: vec![
        str("surface_id", "web or roller id (folder under roughness/)", |r| r.surface_id.clone()),
        str("location", "measurement location on the surface (folder)", |r| r.location.clone()),
        str("sample", "sample name (file stem)", |r| r.sample.clone()),
        str("file", "path relative to the dataset root", |r| r.file.clone()),
        i64("nx", "1", "points along x", |r| r.nx as i64),
        i64("ny", "1", "points along y", |r| r.ny as i64),
        f64("pixel_size_x_m", "m", "point spacing along x", |r| r.dx),
        f64("pixel_size_y_m", "m", "point spacing along y", |r| r.dy),
        i64("invalid_points", "1", "points excluded as dropouts (non-finite heights)", |r| r.r.invalid_points as i64),
        f64("valid_fraction", "1", "valid points / (nx ny)", |r| r.r.valid_points as f64 / (r.nx * r.ny) as f64),
        f64("Sa_m", "m", "arithmetic mean height about the least-squares plane", |r| r.r.sa),
        f64("Sq_m", "m", "root mean square height", |r| r.r.sq),
        f64("Ssk", "1", "skewness (0 on a flat map)", |r| r.r.ssk),
        f64("Sku", "1", "kurtosis (0 on a flat map)", |r| r.r.sku),
        f64("Sp_m", "m", "maximum peak height", |r| r.r.sp),
        f64("Sv_m", "m", "maximum pit depth", |r| r.r.sv),
        f64("Sz_m", "m", "maximum height Sp + Sv", |r| r.r.sz),
        opt_f64("S5p_m", "m", "five-point peak height: the paper's Rpm (rule.Rpm)", "no significant peak survived the pruning", |r| r.r.s5p),
        opt_f64("S5v_m", "m", "five-point pit depth", "no significant pit survived the pruning", |r| r.r.s5v),
        opt_f64("S10z_m", "m", "ten-point height S5p + S5v: the paper's Rz (rule.Rz)", "S5p or S5v is null", |r| r.r.s10z),
        i64("peaks_found", "1", "significant interior peaks (S5p averages up to five)", |r| r.r.peaks_found as i64),
        i64("pits_found", "1", "significant interior pits (S5v averages up to five)", |r| r.r.pits_found as i64),
    ]}
}

#[rustfmt::skip]
pub fn roughness_locations() -> TableDef<LocationMean> {
    TableDef { name: "roughness_locations", about: "One location of a surface: means over its samples (locations without S5p and S10z are left out).", key: &["surface_id", "location"], inputs: ROUGHNESS, cols: vec![
        str("surface_id", "web or roller id", |r| r.surface_id.clone()),
        str("location", "measurement location", |r| r.location.clone()),
        i64("n_samples", "1", "height maps at this location", |r| r.n_samples as i64),
        f64("S5p_mean_m", "m", "mean S5p (Rpm) over the location's samples", |r| r.s5p),
        f64("S10z_mean_m", "m", "mean S10z (Rz) over the location's samples", |r| r.s10z),
        f64("Sa_mean_m", "m", "mean Sa over the location's samples", |r| r.sa),
        f64("Sq_mean_m", "m", "mean Sq over the location's samples", |r| r.sq),
    ]}
}

const ONE_LOCATION: &str = "the surface has a single location";

#[rustfmt::skip]
pub fn roughness_summary() -> TableDef<SurfaceSummary> {
    TableDef { name: "roughness_summary", about: "One surface (web or roller): the paper's Table 3, statistics over location means.", key: &["surface_id"], inputs: ROUGHNESS, cols: vec![
        str("surface_id", "web or roller id", |r| r.surface_id.clone()),
        bool("is_roller", "true for a roller of catalog/rollers.csv", |r| r.is_roller),
        i64("n_locations", "1", "locations averaged", |r| r.s5p.n as i64),
        i64("n_samples", "1", "height maps over all locations", |r| r.n_samples as i64),
        f64("S5p_mean_m", "m", "Rpm: mean over locations of the location means of S5p", |r| r.s5p.mean),
        opt_f64("S5p_std_m", "m", "standard deviation over locations", ONE_LOCATION, |r| r.s5p.std),
        opt_f64("S5p_ci95_m", "m", "half-width of the 95 % interval of the mean (Student t over locations)", ONE_LOCATION, |r| r.s5p.ci95),
        f64("S10z_mean_m", "m", "Rz: mean over locations of the location means of S10z", |r| r.s10z.mean),
        opt_f64("S10z_std_m", "m", "standard deviation over locations", ONE_LOCATION, |r| r.s10z.std),
        opt_f64("S10z_ci95_m", "m", "half-width of the 95 % interval of the mean", ONE_LOCATION, |r| r.s10z.ci95),
        f64("Sa_mean_m", "m", "mean Sa over locations", |r| r.sa.mean),
        opt_f64("Sa_std_m", "m", "standard deviation over locations", ONE_LOCATION, |r| r.sa.std),
        opt_f64("Sa_ci95_m", "m", "half-width of the 95 % interval of the mean", ONE_LOCATION, |r| r.sa.ci95),
        f64("Sq_mean_m", "m", "mean Sq over locations", |r| r.sq.mean),
        opt_f64("Sq_std_m", "m", "standard deviation over locations", ONE_LOCATION, |r| r.sq.std),
        opt_f64("Sq_ci95_m", "m", "half-width of the 95 % interval of the mean", ONE_LOCATION, |r| r.sq.ci95),
        f64("S10z_over_S5p", "1", "Rz/Rpm of the means (selects the composite rule of eq. 13)", |r| r.s10z.mean / r.s5p.mean),
        f64("alpha_eq12_m", "m", "engagement height of this surface alone (eq. 12) from the means", |r| r.alpha),
        opt_f64("alpha_eq12_std_m", "m", "eq. 12 evaluated per location: standard deviation over locations", ONE_LOCATION, |r| r.alpha_locations.std),
    ]}
}

#[rustfmt::skip]
pub fn compliance() -> TableDef<ComplianceRow> {
    TableDef { name: "compliance", about: "One compression stack of a web, plus a `pooled` row over all its stacks: β of eq. 3 with α given.", key: &["web_id", "stack_id"], inputs: Inputs::Prefixes(&["compression/", "roughness/"]), cols: vec![
        str("web_id", "web id", |r| r.web_id.clone()),
        str("stack_id", "stack id from the log, or `pooled` for all stacks of the web", |r| r.stack_id.clone()),
        opt_str("file", "compression log, path relative to the dataset root", "the pooled row", |r| r.file.clone()),
        opt_i64("plies", "1", "plies in the stack", "the pooled row", |r| r.plies.map(i64::from)),
        f64("alpha_c_m", "m", "composite engagement height held fixed in the fit (eq. 13 with the web and the first roller)", |r| r.alpha_m),
        str("alpha_rule", "composite rule of eq. 13 giving alpha_c_m: sum or rms", |r| r.alpha_rule.to_string()),
        bool("alpha_rule_applies", "false: the web's Rz/Rpm (rounded to 0.1) is outside the paper's rule [1.1, 1.8], rms used", |r| r.rule_applies),
        f64("beta_stack_Pa", "Pa", "contact compliance β of eq. 3 per ply, least squares through the origin", |r| r.fit.beta_pa),
        f64("beta_stack_ci95_Pa", "Pa", "half-width of the 95 % interval of beta_stack_Pa", |r| r.fit.beta_ci95_pa),
        f64("rms_residual_Pa", "Pa", "root-mean-square pressure residual of the fit", |r| r.fit.rms_residual_pa),
        i64("load_points", "1", "load points of the compression curve fitted", |r| r.fit.points as i64),
        opt_f64("beta_over_alpha2_Pa_per_m2", "Pa/m^2", "two-parameter fit P = (β/α²) d²: only β/α² is identifiable from a curve measured from zero load", "fewer than three points above 10 % of the peak pressure", |r| r.curvature.map(|k| k.beta_over_alpha2_pa_per_m2)),
        opt_f64("power_law_exponent", "1", "free exponent m of P ∝ d^m above 10 % of the peak pressure; 2 for eq. 3", "fewer than three points above 10 % of the peak pressure", |r| r.curvature.map(|k| k.power_law_exponent)),
    ]}
}

const NO_HEADER: &str = "not given in the log header";

#[rustfmt::skip]
pub fn friction_low_speed() -> TableDef<FrictionStrip> {
    TableDef { name: "friction_low_speed", about: "One low-speed (ASTM G143) friction strip test.", key: &["web_id", "strip_id", "file"], inputs: Inputs::Prefixes(&["friction/"]), cols: vec![
        str("web_id", "web id", |r| r.web_id.clone()),
        str("strip_id", "strip id from the log", |r| r.strip_id.clone()),
        str("file", "path relative to the dataset root", |r| r.file.clone()),
        f64("mu_static", "1", "static coefficient from the breakaway peak, ln(max high/low)/θ", |r| r.result.mu_static),
        f64("mu_kinetic", "1", "kinetic coefficient: mean of ln(high/low)/θ over the steady sliding part", |r| r.result.mu_kinetic),
        f64("mu_kinetic_sample_std", "1", "standard deviation of ln(high/low)/θ over the samples of the steady part", |r| r.result.mu_kinetic_std),
        i64("steady_samples", "1", "samples in the steady part", |r| r.result.steady_samples as i64),
        f64("mean_tension_N_per_m", "N/m", "average of low- and high-side tension per unit strip width", |r| r.mean_tension_n_per_m),
        opt_f64("ambient_temperature_C", "degC", "ambient temperature of the log header", NO_HEADER, |r| r.temperature_c),
        opt_f64("relative_humidity_pct", "%", "relative humidity", NO_HEADER, |r| r.rh_pct),
    ]}
}

/// One web's strips summarised (a row of `friction_webs`).
#[derive(Debug, Clone)]
pub struct FrictionWeb {
    pub web_id: String,
    pub kinetic: Summary,
    pub static_: Summary,
}

const ONE_STRIP: &str = "the web has a single strip";

#[rustfmt::skip]
pub fn friction_webs() -> TableDef<FrictionWeb> {
    TableDef { name: "friction_webs", about: "One web: its low-speed friction over strips (Table 2, first row; μ0 of the model).", key: &["web_id"], inputs: Inputs::Prefixes(&["friction/"]), cols: vec![
        str("web_id", "web id", |r| r.web_id.clone()),
        i64("n_strips", "1", "strips tested", |r| r.kinetic.n as i64),
        f64("mu_kinetic_mean", "1", "mean kinetic coefficient over strips: the model's μ0 unless the pipeline overrides it", |r| r.kinetic.mean),
        opt_f64("mu_kinetic_strip_std", "1", "standard deviation of the strips' mu_kinetic", ONE_STRIP, |r| r.kinetic.std),
        opt_f64("mu_kinetic_mean_ci95", "1", "half-width of the 95 % interval of mu_kinetic_mean (Student t over strips)", ONE_STRIP, |r| r.kinetic.ci95),
        f64("mu_static_mean", "1", "mean static coefficient over strips", |r| r.static_.mean),
        opt_f64("mu_static_strip_std", "1", "standard deviation of the strips' mu_static", ONE_STRIP, |r| r.static_.std),
    ]}
}

const NONVENTED: &str = "a nonvented roller (no groove columns in catalog/rollers.csv)";
const NO_LIMIT: &str = "no ramp gave a traction limit (see rejects)";

#[rustfmt::skip]
pub fn traction_points() -> TableDef<TractionRow> {
    TableDef { name: "traction_points", about: "One dynamic traction test (one log: a web at one speed set point), reduced over its ramps (Table 2 in long form).", key: &["web_id", "speed_m_per_s", "test_id", "file"], inputs: Inputs::Prefixes(&["traction/", "catalog/"]), cols: vec![
        str("web_id", "web id", |r| r.web_id.clone()),
        str("test_id", "test id from the log", |r| r.test_id.clone()),
        str("roller_id", "roller of the test (catalog/rollers.csv)", |r| r.roller_id.clone()),
        str("file", "path relative to the dataset root", |r| r.file.clone()),
        str("date", "test date from the log header (ISO 8601)", |r| r.date.clone()),
        f64("speed_m_per_s", "m/s", "transport speed set point", |r| r.speed_setpoint),
        opt_f64("measured_speed_m_per_s", "m/s", "mean logged web speed at the slip onsets", NO_LIMIT, |r| r.point.measured_speed_m_per_s),
        opt_f64("mu_d_mean", "1", "dynamic traction coefficient: mean over ramps of ln(Te/Ti)/θ at the slip threshold", NO_LIMIT, |r| r.point.mu_d.map(|s| s.mean)),
        opt_f64("mu_d_std", "1", "standard deviation of μd over ramps", "fewer than two ramps gave a traction limit", |r| r.point.mu_d.and_then(|s| s.std)),
        i64("n_ramps", "1", "ramps that gave a traction limit", |r| r.point.limits.len() as i64),
        i64("n_ramps_rejected", "1", "ramps that never slipped or failed the torque check (see rejects)", |r| r.point.problems.len() as i64),
        opt_f64("mid_wrap_tension_N_per_m", "N/m", "Ta = (Te + Ti)/2 per unit width at the onsets, mean over ramps", NO_LIMIT, |r| r.point.mid_wrap_tension_n_per_m),
        f64("exit_tension_setpoint_N_per_m", "N/m", "exit tension Te held by the tester", |r| r.exit_tension_setpoint),
        f64("wrap_angle_rad", "rad", "wrap angle θ", |r| r.wrap_angle),
        opt_f64("ambient_temperature_C", "degC", "ambient temperature of the log header", NO_HEADER, |r| r.temperature_c),
        opt_f64("relative_humidity_pct", "%", "relative humidity", NO_HEADER, |r| r.rh_pct),
        // The covariates of a diagnosis: every other header value and the catalog entries.
        f64("web_width_m", "m", "web width of the log header", |r| r.web_width_m),
        f64("barometric_pressure_Pa", "Pa", "barometric pressure of the log header (101 325 Pa when not logged)", |r| r.barometric_pressure_pa),
        opt_str("operator", "operator of the log header", NO_HEADER, |r| r.operator.clone()),
        f64("web_thickness_m", "m", "web thickness (catalog/webs.csv)", |r| r.web.thickness_m),
        f64("web_density_kg_per_m3", "kg/m^3", "web density (catalog/webs.csv)", |r| r.web.density_kg_per_m3),
        f64("web_youngs_modulus_Pa", "Pa", "web Young's modulus (catalog/webs.csv)", |r| r.web.youngs_modulus_pa),
        f64("web_poisson_ratio", "1", "web Poisson ratio (catalog/webs.csv)", |r| r.web.poisson_ratio),
        f64("web_catalog_width_m", "m", "web width in catalog/webs.csv", |r| r.web.width_m),
        opt_f64("web_permeability_m2", "m^2", "Darcy permeability of the web (catalog/webs.csv)", "not given in catalog/webs.csv (an impermeable film)", |r| r.web.permeability_m2),
        f64("roller_radius_m", "m", "roller radius (catalog/rollers.csv)", |r| r.roller.radius_m),
        opt_f64("roller_groove_pitch_m", "m", "groove pitch P, groove plus land (catalog/rollers.csv)", NONVENTED, |r| r.roller.grooves.map(|g| g.pitch)),
        opt_f64("roller_groove_width_m", "m", "groove width g (catalog/rollers.csv)", NONVENTED, |r| r.roller.grooves.map(|g| g.width)),
        opt_f64("roller_groove_depth_m", "m", "groove depth d (catalog/rollers.csv)", NONVENTED, |r| r.roller.grooves.map(|g| g.depth)),
    ]}
}

#[rustfmt::skip]
pub fn rejects() -> TableDef<Reject> {
    TableDef { name: "rejects", about: "One problem with an input: a file skipped (`error`) or a part of a file skipped or a data-quality note (`warning`).", key: &["file", "line", "entry", "field", "reason"], inputs: ALL, cols: vec![
        str("file", "path relative to the dataset root", |r| r.file.clone()),
        opt_i64("line", "1", "1-based line of the problem", "the problem concerns the whole file or an archive entry", |r| r.line.map(|l| l as i64)),
        opt_str("entry", "entry inside an archive (X3P)", "the file is not an archive", |r| r.entry.clone()),
        opt_str("field", "header key or column at fault", "the problem is not tied to one field", |r| r.field.clone()),
        str("reason", "what is wrong, in words", |r| r.reason.clone()),
        str("severity", "error: file skipped; warning: part of a file skipped, or a quality note", |r| r.severity.to_string()),
    ]}
}

// ---------------------------------------------------------------------------------------
// Study tables

const NO_RULE: &str = "the web's Rz/Rpm, rounded to 0.1, is below 1.1 or above 1.8: the paper's selection rule does not apply";
const ONE_LOC_EITHER: &str = "web or roller has a single roughness location";

#[rustfmt::skip]
pub fn engagement_heights() -> TableDef<EngagementRow> {
    TableDef { name: "engagement_heights", about: "One web against the roller: engagement heights from the measured roughness (the paper's Table 5).", key: &["web_id"], inputs: ROUGHNESS, cols: vec![
        str("web_id", "web id", |r| r.web_id.clone()),
        f64("alpha_web_m", "m", "α_w: eq. 12 from the web's mean Rpm (S5p) and Rz (S10z)", |r| r.alpha_web),
        f64("alpha_roller_m", "m", "α_r: eq. 12 for the roller", |r| r.alpha_roller),
        f64("alpha_c_sum_m", "m", "composite α_c = α_w + α_r (eq. 13, sum)", |r| r.sum),
        f64("alpha_c_rms_m", "m", "composite α_c = sqrt(α_w² + α_r²) (eq. 13, rms)", |r| r.rms),
        f64("alpha_c_max_m", "m", "composite α_c = max(α_w, α_r)", |r| r.max),
        opt_f64("alpha_c_sum_ci95_m", "m", "95 % half-width of alpha_c_sum_m: location spread of web and roller propagated (Student t)", ONE_LOC_EITHER, |r| r.sum_ci95),
        opt_f64("alpha_c_rms_ci95_m", "m", "95 % half-width of alpha_c_rms_m, propagated likewise", ONE_LOC_EITHER, |r| r.rms_ci95),
        f64("Rz_over_Rpm_web", "1", "S10z/S5p of the web's means: selects the rule", |r| r.ratio_web),
        f64("Rz_over_Rpm_roller", "1", "S10z/S5p of the roller's means", |r| r.ratio_roller),
        opt_str("selected_rule", "the paper's rule: sum for the web's Rz/Rpm (rounded to 0.1) in [1.1, 1.4), rms in [1.4, 1.8]", NO_RULE, |r| r.rule.map(|x| x.name().to_string())),
        opt_f64("alpha_c_selected_m", "m", "α_c by the selected rule", NO_RULE, |r| r.selected()),
        f64("Rz_sum_m", "m", "Rz of web plus Rz of roller (Table 5's last columns)", |r| r.rz_sum),
        f64("Rz_rms_m", "m", "sqrt(Rz_web² + Rz_roller²)", |r| r.rz_rms),
    ]}
}

/// A fit with the Table-4 range columns computed over the μ0 study.
pub struct FitRow<'a> {
    pub fit: &'a WebFit,
    pub alpha_range: (Option<f64>, Option<f64>),
    pub beta_range: (Option<f64>, Option<f64>),
    pub mu0_range: (Option<f64>, Option<f64>),
}

const NO_GRID: &str = "every grid point of the sweep had a failed solve";
const OPEN_END: &str = "the profile does not rise by Δχ² before the bound of the allowed range on this side (the parameter is not determined there)";

/// The columns `contact_fits` and `mu0_sensitivity` share.
#[rustfmt::skip]
fn fit_columns<'a>() -> Vec<crate::output::schema::Col<FitRow<'a>>> {
    vec![
        str("web_id", "web id", |r| r.fit.web_id.clone()),
        f64("mu0", "1", "low-speed friction μ0 the fit used", |r| r.fit.mu0),
        str("mu0_source", "low-speed test, config (pipeline [fit.mu0_override]) or sensitivity (the μ0 study)", |r| r.fit.mu0_source.to_string()),
        i64("test_points", "1", "dynamic test points (traction_points rows with a μd) fitted", |r| r.fit.points as i64),
        opt_f64("alpha_sweep1_m", "m", "α at the optimum of the first (coarse) grid sweep", NO_GRID, |r| r.fit.first.map(|v| v.alpha)),
        opt_f64("beta_sweep1_Pa", "Pa", "β at the optimum of the first grid sweep", NO_GRID, |r| r.fit.first.map(|v| v.beta)),
        opt_f64("alpha_fit_m", "m", "α at the second-sweep optimum: the paper's α_m", NO_GRID, |r| r.fit.second.map(|v| v.alpha)),
        opt_f64("beta_fit_Pa", "Pa", "β at the second-sweep optimum: the paper's β_m", NO_GRID, |r| r.fit.second.map(|v| v.beta)),
        opt_f64("error2_fit", "1", "ε² = Σ (μd − μm)² over the test points at (alpha_fit_m, beta_fit_Pa)", NO_GRID, |r| r.fit.second.map(|v| v.error2)),
        opt_f64("chi2_min", "1", "ε²/σ² at the best point found (contact_fits: grids, refinement and profiles; mu0_sensitivity: the grids), σ = measurement_ci95/1.96", NO_GRID, |r| r.fit.chi2_min),
        opt_f64("alpha_ci95_low_m", "m", "profile-likelihood 95 % interval of α (Δχ² = 3.84) about the best point found, low end; contact_fits: each α of the profile minimised over β across the whole allowed range; mu0_sensitivity: over the sweeps' grid points", OPEN_END, |r| r.fit.alpha_ci.0),
        opt_f64("alpha_ci95_high_m", "m", "profile-likelihood 95 % interval of α, high end", OPEN_END, |r| r.fit.alpha_ci.1),
        opt_f64("beta_ci95_low_Pa", "Pa", "profile-likelihood 95 % interval of β, low end", OPEN_END, |r| r.fit.beta_ci.0),
        opt_f64("beta_ci95_high_Pa", "Pa", "profile-likelihood 95 % interval of β, high end", OPEN_END, |r| r.fit.beta_ci.1),
        bool("alpha_determined", "both ends of the α interval lie inside the searched range", |r| r.fit.alpha_ci.0.is_some() && r.fit.alpha_ci.1.is_some()),
        bool("beta_determined", "both ends of the β interval lie inside the searched range", |r| r.fit.beta_ci.0.is_some() && r.fit.beta_ci.1.is_some()),
        f64("birge_ratio", "1", "max(1, chi2_min/dof), dof = points − 2: misfit beyond the stated measurement error", |r| r.fit.birge_ratio),
        opt_f64("alpha_ci95_scaled_low_m", "m", "α interval with Δχ² = 3.84 × birge_ratio, low end", OPEN_END, |r| r.fit.alpha_ci_scaled.0),
        opt_f64("alpha_ci95_scaled_high_m", "m", "α interval with Δχ² = 3.84 × birge_ratio, high end", OPEN_END, |r| r.fit.alpha_ci_scaled.1),
        opt_f64("beta_ci95_scaled_low_Pa", "Pa", "β interval with Δχ² = 3.84 × birge_ratio, low end", OPEN_END, |r| r.fit.beta_ci_scaled.0),
        opt_f64("beta_ci95_scaled_high_Pa", "Pa", "β interval with Δχ² = 3.84 × birge_ratio, high end", OPEN_END, |r| r.fit.beta_ci_scaled.1),
        bool("beta_determined_scaled", "both ends of the scaled β interval lie inside the searched range", |r| r.fit.beta_ci_scaled.0.is_some() && r.fit.beta_ci_scaled.1.is_some()),
        f64("alpha_profile_rise", "1", "rise of the α profile's χ² across the searched α range (< 3.84: α not determined at all)", |r| r.fit.alpha_profile_rise),
        f64("beta_profile_rise", "1", "rise of the β profile's χ² across the searched β range (< 3.84: β not determined at all)", |r| r.fit.beta_profile_rise),
        i64("evaluations", "1", "(α, β) pairs evaluated for this web (all sweeps, every μ0)", |r| r.fit.evaluations as i64),
        i64("failed_evaluations", "1", "evaluations with at least one failed solve (no ε² there)", |r| r.fit.failed_evaluations as i64),
        i64("failed_solves", "1", "solver failures among this web's evaluations and this fit's refinement", |r| r.fit.failed_solves as i64),
    ]
}

#[rustfmt::skip]
pub fn contact_fits<'a>() -> TableDef<FitRow<'a>> {
    let mut cols: Vec<crate::output::schema::Col<FitRow<'a>>> = fit_columns();
    cols.extend([
        opt_f64("alpha_refined_m", "m", "α after Nelder–Mead from the grid optimum (kept only when it lowers ε²)", "refinement is off in the pipeline ([fit] refine = false) or the grid had no optimum", |r: &FitRow<'a>| r.fit.refined.map(|v| v.alpha)),
        opt_f64("beta_refined_Pa", "Pa", "β after Nelder–Mead", "refinement is off or the grid had no optimum", |r| r.fit.refined.map(|v| v.beta)),
        opt_f64("error2_refined", "1", "ε² at the refined point", "refinement is off or the grid had no optimum", |r| r.fit.refined.map(|v| v.error2)),
        opt_f64("alpha_range_low_m", "m", "lowest α_m over the μ0 study and this fit (Table 4's α range)", NO_GRID, |r| r.alpha_range.0),
        opt_f64("alpha_range_high_m", "m", "highest α_m over the μ0 study and this fit", NO_GRID, |r| r.alpha_range.1),
        opt_f64("beta_range_low_Pa", "Pa", "lowest β_m over the μ0 study and this fit (Table 4's β range)", NO_GRID, |r| r.beta_range.0),
        opt_f64("beta_range_high_Pa", "Pa", "highest β_m over the μ0 study and this fit", NO_GRID, |r| r.beta_range.1),
        f64("mu0_range_low", "1", "lowest μ0 of the study and this fit (Table 4's μ0 range)", |r| r.mu0_range.0.unwrap_or(r.fit.mu0)),
        f64("mu0_range_high", "1", "highest μ0 of the study and this fit", |r| r.mu0_range.1.unwrap_or(r.fit.mu0)),
    ]);
    TableDef { name: "contact_fits", about: "One web: the contact parameters fitted to its traction points at its μ0 (the paper's Table 4), with intervals and solver accounting.", key: &["web_id"], inputs: ALL, cols }
}

#[rustfmt::skip]
pub fn mu0_sensitivity<'a>() -> TableDef<FitRow<'a>> {
    // No refinement runs at the study's μ0 values, so the refined columns are not here.
    TableDef { name: "mu0_sensitivity", about: "One web at one μ0 of the sensitivity study: the grid fits behind Table 4's range columns and Fig. 4.", key: &["web_id", "mu0"], inputs: ALL, cols: fit_columns() }
}

#[rustfmt::skip]
pub fn fit_error_surface() -> TableDef<SurfacePoint> {
    TableDef { name: "fit_error_surface", about: "One (α, β) grid point of one web's fit at one μ0 (the data of Fig. 4's contours).", key: &["web_id", "mu0", "sweep", "alpha_grid_m", "beta_grid_Pa"], inputs: ALL, cols: vec![
        str("web_id", "web id", |r| r.web_id.clone()),
        f64("mu0", "1", "μ0 of the fit", |r| r.mu0),
        i64("sweep", "1", "1: the first grid over the whole range; 2: the refined grid about the first optimum", |r| r.sweep as i64),
        f64("alpha_grid_m", "m", "α of this grid point", |r| r.alpha),
        f64("beta_grid_Pa", "Pa", "β of this grid point", |r| r.beta),
        opt_f64("error2", "1", "ε² = Σ (μd − μm)² over the web's test points", "a solve failed at one of the test points (counted in failed_solves)", |r| r.error2),
        i64("failed_solves", "1", "test points whose solve failed at this grid point", |r| r.failures as i64),
    ]}
}

const NOT_CONVERGED: &str = "the solve did not converge (converged = false)";

#[rustfmt::skip]
pub fn traction_predictions() -> TableDef<Prediction> {
    TableDef { name: "traction_predictions", about: "One speed of one predicted μ(V) curve of a web on one of its rollers (Fig. 11), the exit tension held: α, β fitted on the web's fit roller, the curve solved on this roller (its radius, its grooves).", key: &["web_id", "roller_id", "model", "speed_m_per_s"], inputs: ALL, cols: vec![
        str("web_id", "web id", |r| r.web_id.clone()),
        str("roller_id", "roller of the curve: the web's fit roller (see traction_loss_speeds.fitted_roller) or another roller its logs name", |r| r.roller_id.clone()),
        str("model", "fitted: (alpha_fit_m, beta_fit_Pa); sum / rms / max: α_c by that rule of eq. 13", |r| r.model.to_string()),
        f64("alpha_model_m", "m", "α of this curve", |r| r.alpha),
        f64("beta_model_Pa", "Pa", "β of this curve", |r| r.beta),
        str("beta_source", "fitted (beta_fit_Pa) or stack compression (compliance.beta_stack_Pa, pooled)", |r| r.beta_source.to_string()),
        f64("mu0", "1", "μ0 of the curve", |r| r.mu0),
        f64("speed_m_per_s", "m/s", "transport speed", |r| r.speed),
        opt_f64("mu", "1", "predicted traction coefficient μm with the exit tension held (eq. 10 iterated)", NOT_CONVERGED, |r| r.mu),
        opt_f64("tension_N_per_m", "N/m", "mid-wrap tension at the fixed point", NOT_CONVERGED, |r| r.tension),
        bool("converged", "the solve converged; false rows are solver failures, listed in the report", |r| r.converged),
    ]}
}

fn predicted(l: &LossSpeed, model: &str) -> Option<f64> {
    l.predicted.iter().find(|p| p.0 == model).and_then(|p| p.1)
}

fn selected_speed(l: &LossSpeed) -> Option<f64> {
    l.selected_rule.and_then(|r| predicted(l, r))
}

const NO_CROSSING: &str =
    "μm stays above μ0/2 over the predicted speeds, or a solve failed while bisecting";

#[rustfmt::skip]
pub fn traction_loss_speeds() -> TableDef<LossSpeed> {
    TableDef { name: "traction_loss_speeds", about: "One web on one of its rollers: the speed at 50 % traction loss (μ = μ0/2), measured on that roller and predicted there from the fit on the web's fit roller (Fig. 10).", key: &["web_id", "roller_id"], inputs: ALL, cols: vec![
        str("web_id", "web id", |r| r.web_id.clone()),
        str("roller_id", "roller of the row (catalog/rollers.csv)", |r| r.roller_id.clone()),
        bool("fitted_roller", "true: α, β were fitted on this roller's logs; false: its logs are predicted out of sample (a grooved roller, or another nonvented one)", |r| r.fitted_roller),
        f64("mu0", "1", "μ0 of the web's fit", |r| r.mu0),
        opt_f64("measured_speed_m_per_s", "m/s", "where measured μd on this roller crosses μ0/2, interpolated in log V between test points", "the measured μd never falls below μ0/2 between two test points", |r| r.measured),
        opt_f64("fitted_speed_m_per_s", "m/s", "predicted with (alpha_fit_m, beta_fit_Pa), bisected in log V with the solver to 0.1 %", NO_CROSSING, |r| predicted(r, "fitted")),
        opt_f64("sum_speed_m_per_s", "m/s", "predicted with α_c by the sum rule", NO_CROSSING, |r| predicted(r, "sum")),
        opt_f64("rms_speed_m_per_s", "m/s", "predicted with α_c by the rms rule", NO_CROSSING, |r| predicted(r, "rms")),
        opt_f64("max_speed_m_per_s", "m/s", "predicted with α_c by the max rule", NO_CROSSING, |r| predicted(r, "max")),
        opt_str("selected_rule", "the paper's rule for this web (see engagement_heights.selected_rule)", NO_RULE, |r| r.selected_rule.map(str::to_string)),
        opt_f64("selected_speed_m_per_s", "m/s", "predicted with α_c by the selected rule", "no rule applies, or no crossing (see the rule's column)", selected_speed),
        opt_f64("selected_relative_error", "1", "selected_speed / measured_speed − 1", "either speed is null", |r| r.measured.zip(selected_speed(r)).map(|(m, p)| p / m - 1.0)),
    ]}
}

const NO_TRANSFER_SOLVE: &str = "the solve at this point failed";

#[rustfmt::skip]
pub fn roller_transfer() -> TableDef<TransferRow> {
    TableDef { name: "roller_transfer", about: "One measured traction point of a web on a roller it was not fitted on (a grooved roller, or a second nonvented one) beside μm predicted there from the fit on its fit roller: an out-of-sample test of the roller model.", key: &["web_id", "roller_id", "speed_m_per_s", "test_id"], inputs: ALL, cols: vec![
        str("web_id", "web id", |r| r.web_id.clone()),
        str("roller_id", "roller of the point (catalog/rollers.csv)", |r| r.roller_id.clone()),
        str("fitted_roller_id", "the nonvented roller α, β were fitted on", |r| r.fitted_roller_id.clone()),
        bool("grooved", "the point's roller has grooves (catalog/rollers.csv)", |r| r.grooved),
        str("test_id", "test id from the log", |r| r.test_id.clone()),
        f64("speed_m_per_s", "m/s", "transport speed set point", |r| r.speed),
        f64("mid_wrap_tension_N_per_m", "N/m", "Ta = Te (1 + e^(−μd θ))/2 of the point, the tension the prediction is solved at (as in the fit)", |r| r.tension),
        f64("mu_d_mean", "1", "measured μd, mean over ramps", |r| r.mu_d),
        opt_f64("mu_d_std", "1", "standard deviation of μd over ramps", "fewer than two ramps gave a traction limit", |r| r.mu_d_std),
        f64("mu0", "1", "μ0 of the web's fit", |r| r.mu0),
        f64("alpha_fit_m", "m", "α_m of the fit on the fit roller (contact_fits.alpha_fit_m), as the fitted curve of traction_predictions", |r| r.alpha),
        f64("beta_fit_Pa", "Pa", "β_m of the fit on the fit roller (contact_fits.beta_fit_Pa)", |r| r.beta),
        opt_f64("mu_predicted", "1", "μm = μ0 Fc/Fb on this roller at the point's speed and tension", NO_TRANSFER_SOLVE, |r| r.predicted),
        opt_f64("residual", "1", "mu_d_mean − mu_predicted", NO_TRANSFER_SOLVE, TransferRow::residual),
        f64("sigma", "1", "the tester's standard deviation of μd, fit.measurement_ci95 / 1.96", |r| r.sigma),
        opt_f64("residual_over_sigma", "1", "residual / sigma: out of sample, within ±1.96 for 95 % of points where the model transfers", NO_TRANSFER_SOLVE, |r| r.residual().map(|e| e / r.sigma)),
    ]}
}

// ---------------------------------------------------------------------------------------
// Profiles

const PROFILE_COLUMNS_ABOUT: &str = "position along the web from the entry end of the domain";

#[rustfmt::skip]
pub fn profiles() -> TableDef<ProfileNode> {
    TableDef { name: "profiles", about: "One grid node of the solution at one speed (`simulate --out`, Fig. 2).", key: &["speed_m_per_s", "x_m"], inputs: ALL, cols: profile_columns() }
}

#[rustfmt::skip]
fn profile_columns() -> Vec<crate::output::schema::Col<ProfileNode>> {
    vec![
        f64("speed_m_per_s", "m/s", "transport speed V = Vw = Vr", |r| r.speed),
        f64("tension_N_per_m", "N/m", "tension used in eqs. 6 and 8", |r| r.tension),
        f64("x_m", "m", PROFILE_COLUMNS_ABOUT, |r| r.x),
        bool("on_wrap", "the node lies on the wrapped arc (between the tangency points)", |r| r.on_wrap),
        f64("clearance_m", "m", "web-roller clearance h = w + δ", |r| r.clearance),
        f64("air_pressure_Pa", "Pa", "absolute air pressure p in the gap", |r| r.air_pressure),
        f64("contact_pressure_Pa", "Pa", "asperity contact pressure Pc (eq. 3)", |r| r.contact_pressure),
        f64("displacement_m", "m", "web displacement w from the string path, positive away from the roller", |r| r.displacement),
    ]
}

#[rustfmt::skip]
pub fn web_profiles() -> TableDef<ProfileNode> {
    let mut cols = vec![
        str("web_id", "web id", |r: &ProfileNode| r.web_id.clone()),
        f64("alpha_model_m", "m", "α of the solution: the web's alpha_fit_m", |r| r.alpha),
        f64("beta_model_Pa", "Pa", "β of the solution: the web's beta_fit_Pa", |r| r.beta),
        f64("mu0", "1", "μ0 of the web's fit", |r| r.mu0),
        f64("mu", "1", "traction coefficient μm of the solution", |r| r.mu),
    ];
    cols.extend(profile_columns());
    TableDef { name: "web_profiles", about: "One grid node of a web's solution at its fitted parameters, exit tension held, at half, once and twice its predicted 50 % traction-loss speed (Fig. 2 per web).", key: &["web_id", "speed_m_per_s", "x_m"], inputs: ALL, cols }
}

#[rustfmt::skip]
pub fn web_profile_speeds() -> TableDef<ProfileSpeed> {
    TableDef { name: "web_profile_speeds", about: "One solve behind `web_profiles`: a web at one speed, converged or not (a failure is a row, with its residual and iterations).", key: &["web_id", "speed_m_per_s"], inputs: ALL, cols: vec![
        str("web_id", "web id", |r| r.web_id.clone()),
        f64("speed_m_per_s", "m/s", "transport speed", |r| r.speed),
        bool("converged", "the solve converged (its nodes are in web_profiles)", |r| r.converged),
        opt_f64("mu", "1", "traction coefficient μm", NOT_CONVERGED, |r| r.mu),
        opt_f64("min_clearance_m", "m", "smallest clearance over the domain", NOT_CONVERGED, |r| r.min_clearance),
        opt_i64("newton_iterations", "1", "Newton iterations spent (continuation and tension rule included; for a failure, in the failed solve)", "the failure happened before a Newton solve (invalid input or non-finite values)", |r| r.newton_iterations.map(|n| n as i64)),
        opt_f64("residual_norm", "1", "max-norm of the scaled residual at the last Newton evaluation", "the failure has no Newton residual (tension fixed point, invalid input or non-finite values)", |r| r.residual_norm),
        opt_str("error", "why the solve failed", "the solve converged", |r| r.error.clone()),
    ]}
}

// ---------------------------------------------------------------------------------------
// Diagnosis tables (dataset-wide)

const DIAGNOSIS_INPUTS: Inputs = Inputs::Prefixes(&["traction/", "catalog/", "friction/"]);
const NO_PARAMETER: &str = "the cause has no parameter of its own at this scope (none, unexplained, ambiguous, a parameter-free entry, or per-web parameters at the dataset scope)";
const NO_HELD_OUT: &str = "no point of the scope has a held-out prediction (every refit failed)";
const NO_CANDIDATE: &str = "no candidate was fitted at this scope";
const NO_AICC: &str = "too few points for AICc (N ≤ k + 1) or a zero residual sum";
const NO_FIT: &str = "the baseline fit failed at this point";
const NOT_LOGGED: &str = "not in the traction log header";
const NO_EXTENSION: &str =
    "neither this web's diagnosis row nor the dataset row names a cause (`none` or `unexplained`)";
const NOT_TESTED: &str =
    "not testable on this design (lambda_max below the first-step threshold), or a rival";
const NO_SEPARATION: &str =
    "no cause named at this scope, this is the named cause, or the candidate is not testable";
const NOT_DETECTABLE: &str = "a rival, or a family with a parameter whose strongest allowed value does not reach 90 % power (a switch always has a value: above 1, the modelled effect itself is not detected)";

/// The decision rule, as stated in the `diagnosis` table's metadata.
const OPEN_INTERVAL: &str = "the interval does not close inside the allowed range on this side (profile: the profile does not rise 1.96^2 s^2 before the bound, or a refit on the way failed; wald: estimate ± 1.96 s sqrt(var) reaches beyond the bound): open";

/// A fitted parameter of `diagnosis_candidates.parameters`.
const PARAMETER_FIELDS: &[FieldDef] = &[
    FieldDef::str("name", "parameter name"),
    FieldDef::f64(
        "value",
        "[unit]",
        "fitted value, in the record's unit field",
    ),
    FieldDef::str("unit", "unit of value, ci95_low and ci95_high"),
    FieldDef::opt_f64(
        "ci95_low",
        "[unit]",
        "95 % interval, low end, of the kind in the interval field",
        OPEN_INTERVAL,
    ),
    FieldDef::opt_f64(
        "ci95_high",
        "[unit]",
        "the same interval, high end",
        OPEN_INTERVAL,
    ),
    FieldDef::bool(
        "determined",
        "the data determine the parameter: inside its allowed range with a closed interval",
    ),
    FieldDef::str(
        "interval",
        "how ci95 was computed: `profile` for the causes a scope names or cannot tell apart (the candidate refitted with the parameter held, every other parameter free; the ends where chi2 rises 1.96^2 s^2 above its least value), `wald` for every other candidate (estimate ± 1.96 s sqrt(var) from the full fit's covariance, in the fit's coordinates: ln K and ln k symmetric in the log)",
    ),
];

fn records(ps: &[ParamValue]) -> Vec<Record> {
    ps.iter()
        .map(|p| {
            vec![
                p.name.clone().into(),
                p.value.into(),
                p.unit.clone().into(),
                p.ci95_low.into(),
                p.ci95_high.into(),
                p.determined().into(),
                p.interval.as_str().to_string().into(),
            ]
        })
        .collect()
}

fn param_records(r: &DiagnosisRow) -> Vec<Record> {
    records(&r.parameters)
}

pub const DECISION_RULE: &str = "per scope: a candidate is testable when lambda_max >= z(1 - level/m)^2 (m candidates tried); its statistic is the likelihood-ratio delta chi2 against the baseline with alpha, beta refitted to first order, at the baseline's fit and at the candidate's own full fit (switches: projection on (I - P_J) delta; a parameter: the best value of its ladder and of its fit; a per-web parameter: sum and maximum over webs), over the noise scale s^2 = max(1, min chi2/dof over the baseline and the candidates); p-values from a joint null simulation, adjusted by Westfall-Young min-P step-down over the testable candidates; named when p_adjusted < level, the held-out RMSE falls and the extended model fits within the stated noise (fit_p >= level/m, Bonferroni over the m candidates tried); the named candidate with the largest delta chi2/s^2 - 2 k wins; it is ambiguous, with confounded_with, when a testable candidate or the rival free-mu0 is not told apart from it (separation p >= level: the observed advantage is within what the rival produces by chance), or when a testable catalogue candidate predicts the held-out points better (lower held-out RMSE); with none named: unexplained when the baseline residual structure is real (Holm family: chi2, runs along speed, logged covariates), else none";

fn first_param(r: &DiagnosisRow) -> Option<&crate::diagnose::ParamValue> {
    r.parameters.first()
}

#[rustfmt::skip]
pub fn diagnosis() -> TableDef<DiagnosisRow> {
    TableDef { name: "diagnosis", about: "One scope of the diagnosis: the dataset (first row), then each web in web-id order; the named cause, what it cannot be told from, its parameter and the gain out of sample (rows in that order, not sorted).", key: &[], inputs: DIAGNOSIS_INPUTS, cols: vec![
        str("scope", "`dataset` (first row) or a web id", |r| r.scope.clone()),
        str("cause", "catalogue identifier named by the decision rule (table metadata `diagnosis.decision_rule`), `ambiguous`, `none` or `unexplained`", |r| r.cause.clone()),
        str_list("confounded_with", "ambiguous: the explanations this design cannot tell apart, the best first (empty otherwise)", |r| r.confounded_with.clone()),
        opt_str("parameter", "the named cause's parameter: n (friction-load), k (permeability, per web), sigma (contact-gt, per web)", NO_PARAMETER, |r| first_param(r).map(|p| p.name.clone())),
        opt_str("parameter_unit", "unit of estimate, ci95_low and ci95_high", NO_PARAMETER, |r| first_param(r).map(|p| p.unit.clone())),
        opt_f64("estimate", "parameter_unit", "fitted value of the parameter", NO_PARAMETER, |r| first_param(r).map(|p| p.value)),
        opt_f64("ci95_low", "parameter_unit", "95 % profile-likelihood interval inside the allowed range (chi2 within 1.96^2 s^2 of its least value with every other parameter refitted; see parameters), low end", OPEN_INTERVAL, |r| first_param(r).and_then(|p| p.ci95_low)),
        opt_f64("ci95_high", "parameter_unit", "the same interval, high end", OPEN_INTERVAL, |r| first_param(r).and_then(|p| p.ci95_high)),
        bool("determined", "there is a parameter, its estimate is off the bounds of its allowed range and its interval closes on both sides", |r| first_param(r).is_some_and(|p| p.determined())),
        record_list("parameters", "every fitted parameter of the named cause at this scope beyond the contact law (the first is the one in parameter, estimate, ...; contact-gt at a web: sigma and K)", PARAMETER_FIELDS, param_records),
        opt_str("statistic_of", "the candidate statistic, p_adjusted, extended_cv_rmse and gain_pct are of: the named cause (ambiguous: the first of confounded_with); for none and unexplained the best testable candidate (least p_adjusted, ties to the larger statistic), which the rule did not name", "no candidate is testable at this scope", |r| r.statistic_of.clone()),
        opt_f64("statistic", "1", "delta chi2 / s^2 of statistic_of", "statistic_of is null, or it is not testable on this design", |r| r.statistic),
        opt_f64("p_adjusted", "1", "its Westfall-Young adjusted p-value", NOT_TESTED, |r| r.p_adjusted),
        opt_f64("baseline_cv_rmse", "1", "RMSE of μd over the scope's held-out points, baseline (leave one point out)", NO_HELD_OUT, |r| r.baseline_cv_rmse),
        opt_f64("extended_cv_rmse", "1", "the same for statistic_of", NO_CANDIDATE, |r| r.extended_cv_rmse),
        opt_f64("gain_pct", "%", "100 (1 − extended_cv_rmse/baseline_cv_rmse)", NO_CANDIDATE, |r| r.gain_pct),
        opt_str("covariate", "logged covariate the baseline residuals follow (unexplained only)", "the cause is not `unexplained`, or the structure follows no covariate", |r| r.covariate.clone()),
        str("evidence", "one readable line: the test behind the cause, its gain, what it is told apart from or confounded with, what the design could have detected", |r| r.evidence.clone()),
    ]}
}

#[rustfmt::skip]
pub fn diagnosis_candidates() -> TableDef<CandidateRow> {
    TableDef { name: "diagnosis_candidates", about: "One candidate at one scope (the dataset, then each web): testability, the test statistic and adjusted p-value of the decision rule, the held-out error, the separation from the named cause, the parameters and the strengths this design detects (rows in the diagnosis's order, not sorted).", key: &[], inputs: DIAGNOSIS_INPUTS, cols: vec![
        str("scope", "`dataset` or a web id", |r| r.scope.clone()),
        str("candidate", "catalogue identifier, or free-mu0 (the rival: μ0 free per web)", |r| r.candidate.to_string()),
        str("role", "`cause` (the rule may name it) or `rival` (only its confusion with a cause is reported)", |r| r.role.to_string()),
        bool("testable", "the design detects it at the strongest allowed value with power ≥ 1/2 at the family-wise first step", |r| r.testable),
        opt_f64("lambda_max", "1", "largest noncentrality Σ‖(I − P_J)δ‖²/σ² over the allowed range at this scope", "a rival (its free coefficient has no bound)", |r| r.lambda_max),
        f64("statistic", "1", "delta chi2 / s^2 against the baseline (per-web parameters: the sum over the scope's webs)", |r| r.statistic),
        opt_f64("statistic_max", "1", "per-web parameters at the dataset scope: the largest web's delta chi2 / s^2", "not a per-web parameter, or a one-web scope", |r| r.statistic_max),
        opt_f64("p_value", "1", "calibrated marginal p-value from the joint null simulation", NOT_TESTED, |r| r.p_value),
        opt_f64("p_adjusted", "1", "Westfall-Young min-P step-down over the scope's testable candidates", NOT_TESTED, |r| r.p_adjusted),
        i64("held_out_points", "1", "held-out points compared (both models predicted them)", |r| r.held_out_points as i64),
        opt_f64("baseline_cv_rmse", "1", "held-out RMSE of μd, baseline, over these points", NO_HELD_OUT, |r| r.baseline_cv_rmse),
        opt_f64("cv_rmse", "1", "held-out RMSE of μd, this candidate", NO_HELD_OUT, |r| r.cv_rmse),
        opt_f64("gain_pct", "%", "100 (1 − cv_rmse/baseline_cv_rmse)", NO_HELD_OUT, |r| r.gain_pct),
        opt_f64("delta_aicc", "1", "AICc candidate − AICc baseline (in-sample, for reference; not part of the rule)", NO_AICC, |r| r.delta_aicc),
        opt_f64("fit_p", "1", "goodness of fit of the extended model at the scope: P(chi2 >= observed) on its residual degrees of freedom, residuals in units of each point's standard error", "the candidate was not fitted (not testable at any scope), a web of the scope failed its fit, or no residual degree of freedom is left at the scope (its points do not outnumber the parameters)", |r| r.fit.map(|f| f.p)),
        bool("named", "testable, p_adjusted < level, the held-out RMSE falls and fit_p >= level/m (m candidates tried)", |r| r.named),
        opt_f64("separation_p", "1", "p of the named cause's advantage over this candidate under this candidate (≥ level: confounded)", NO_SEPARATION, |r| r.separation_p),
        str_list("confounded_with", "the named cause's row: the rivals it cannot be told from, the best first", |r| r.confounded_with.clone()),
        record_list("parameters", "fitted parameters at this scope beyond the contact law (empty: none, or not fitted)", PARAMETER_FIELDS, |r| records(&r.parameters)),
        opt_f64("detectable_strength", "detectable_unit", "every strength at or above it (of detectable_strength_of) is detected with 90 % power at this scope: where the noncentrality crosses 90 % power for the last time along the candidate's probe; a switch: the multiple of its modelled effect that reaches 90 % power (above 1 the modelled effect itself is not detected)", NOT_DETECTABLE, |r| r.detectable_strength),
        opt_f64("detectable_strength_below", "detectable_unit", "a candidate whose effect grows on both sides of a value that is or mimics the baseline (friction-load's n about 1, contact-gt's sigma): every strength at or below it is detected too; between it and detectable_strength lies the band this design cannot vouch for", "one-sided (no value is or mimics the baseline), every value detected, or the smallest allowed value not detected", |r| r.detectable_strength_below),
        str("detectable_strength_of", "what detectable_strength and detectable_strength_below measure: the fraction of the modelled effect (switches), n, k, sigma", |r| r.detectable_strength_of.to_string()),
        str("detectable_unit", "unit of detectable_strength", |r| r.detectable_unit.to_string()),
    ]}
}

#[rustfmt::skip]
pub fn residuals() -> TableDef<ResidualRow> {
    TableDef { name: "residuals", about: "One dynamic test point: measured μd, the baseline at the fitted α, β, the residual, its standard error, the named extension's predictions and every covariate.", key: &["web_id", "speed_m_per_s", "test_id"], inputs: DIAGNOSIS_INPUTS, cols: vec![
        str("web_id", "web id", |r| r.web_id.clone()),
        str("test_id", "test id from the log", |r| r.test_id.clone()),
        f64("speed_m_per_s", "m/s", "speed set point", |r| r.speed),
        f64("mu_d", "1", "measured μd (mean over ramps)", |r| r.mu_d),
        opt_f64("mu_baseline", "1", "baseline model at the fitted α, β (what the tester reports)", NO_FIT, |r| r.mu_baseline),
        opt_f64("residual", "1", "mu_d − mu_baseline", NO_FIT, |r| r.residual),
        f64("se", "1", "standard error of mu_d: sqrt(σ_tester² + s_ramps²/n_ramps), σ_tester = measurement_ci95/1.96", |r| r.se),
        opt_f64("z", "1", "residual/se", NO_FIT, |r| r.residual.map(|x| x / r.se)),
        opt_f64("mu_held_out", "1", "baseline with this point left out of the fit", "the refit without this point failed", |r| r.mu_held_out),
        opt_str("extension", "the catalogue entry whose predictions follow: the cause of this web's own diagnosis row, or when it is ambiguous the first of its confounded_with; where the web's row names nothing, the dataset row's", NO_EXTENSION, |r| r.extension.clone()),
        opt_f64("mu_extension", "1", "that entry's model at its full fit", "no entry named, or its fit failed at this point's web", |r| r.mu_extension),
        opt_f64("mu_extension_held_out", "1", "that entry with this point left out of its fit", "no entry named, or the refit without this point failed", |r| r.mu_extension_held_out),
        opt_f64("model_mid_wrap_tension_N_per_m", "N/m", "Ta of eq. 10 of the baseline at its fit (its own μ, the exit tension held)", NO_FIT, |r| r.model_mid_wrap_tension),
        f64("exit_tension_setpoint_N_per_m", "N/m", "exit tension Te held by the tester", |r| r.at.exit_tension),
        opt_f64("ambient_temperature_C", "degC", "ambient temperature of the test", NOT_LOGGED, |r| r.at.temperature_c),
        opt_f64("relative_humidity_pct", "%", "relative humidity of the test", NOT_LOGGED, |r| r.at.rh_pct),
        opt_f64("barometric_pressure_Pa", "Pa", "barometric pressure of the test", NOT_LOGGED, |r| r.at.pressure_pa),
        str("date", "test date from the log header (ISO 8601)", |r| r.at.date.clone()),
        opt_str("operator", "operator from the log header", NOT_LOGGED, |r| r.at.operator.clone()),
        f64("web_width_m", "m", "web width the air sees (side-leakage)", |r| r.at.web_width_m),
        f64("thickness_m", "m", "web thickness (catalog)", |r| r.thickness_m),
        f64("density_kg_per_m3", "kg/m^3", "web density (catalog)", |r| r.density),
        f64("youngs_modulus_Pa", "Pa", "web Young's modulus (catalog)", |r| r.youngs_modulus),
        opt_f64("permeability_m2", "m^2", "web permeability (catalog)", "not given in catalog/webs.csv", |r| r.permeability),
    ]}
}

#[rustfmt::skip]
pub fn next_tests() -> TableDef<ProposedPoint> {
    TableDef { name: "next_tests", about: "The test points the diagnosis proposes to run next, in the order chosen: within the tester's range, those that most raise the smallest noncentrality λ between the hypotheses it leaves standing (T-optimal, greedy; a point may repeat). Each pair's λ now and with the proposal is in the metadata `next_tests.pairs` (JSON), the hypotheses and why in `next_tests.basis`, the feasible range in `next_tests.feasible`.", key: &["order"], inputs: DIAGNOSIS_INPUTS, cols: vec![
        i64("order", "1", "1 for the point chosen first (the one that separates most)", |r| r.order as i64),
        str("web_id", "web to test", |r| r.web_id.clone()),
        f64("speed_m_per_s", "m/s", "speed set point", |r| r.speed_m_per_s),
        f64("exit_tension_N_per_m", "N/m", "exit-tension set point", |r| r.exit_tension_n_per_m),
        f64("web_width_m", "m", "slit width (one the dataset logged)", |r| r.web_width_m),
        str("separates_truth", "of the pair hardest to separate before this point: the hypothesis taken as true", |r| r.target_truth.id().to_string()),
        str("separates_rival", "of that pair: the rival refitted to it", |r| r.target_rival.id().to_string()),
        str("separates_at", "where that pair's λ is taken: dataset (every web), or the web whose own diagnosis row could not tell the two apart (that web alone)", |r| r.target_scope.clone()),
        f64("min_lambda_after", "1", "smallest noncentrality λ over the ordered pairs with this point and the earlier ones added (power of the most powerful test at the diagnosis level: Φ(√λ − z))", |r| r.min_lambda_after),
        i64("replicate", "1", "its count so far in the proposal: 1 at the first proposal of this condition (web, slit width, exit tension, speed), 2 at its second, … (a T-optimal design may repeat a point)", |r| r.replicate as i64),
        i64("tested_points", "1", "test points the dataset already has at this condition (same web and slit width, exit tension and speed within 0.5 %)", |r| r.tested_points as i64),
        bool("beyond_tested", "its exit tension or speed lies outside those of the points the diagnosis fitted (by more than 0.5 %): check that the tester holds it; the fits have not been tried there", |r| r.beyond_tested),
    ]}
}

/// The diagnosis's tables, with the decision rule and the catalogue entries this build
/// cannot fit in the `diagnosis` table's metadata.
pub fn diagnosis_tables(d: &Diagnosis, prov: &Provenance) -> Result<Vec<Table>, OutputError> {
    let mut t = diagnosis().build(&d.rows, prov)?;
    t.meta("diagnosis.decision_rule", DECISION_RULE);
    let no_design = Vec::new();
    let points = d.design.as_ref().map_or(&no_design, |p| &p.points);
    let mut next = next_tests().build(points, prov)?;
    if let Some(p) = &d.design {
        let pairs: Vec<serde_json::Value> = p
            .pairs
            .iter()
            .map(|s| {
                serde_json::json!({
                    "truth": s.truth.id(), "rival": s.rival.id(), "scope": s.scope,
                    "lambda_now": s.lambda_now, "lambda_after": s.lambda_after,
                    "power_now": p.power(s.lambda_now), "power_after": p.power(s.lambda_after),
                })
            })
            .collect();
        let f = &p.feasible;
        next.meta(
            "next_tests.pairs",
            &serde_json::Value::from(pairs).to_string(),
        );
        next.meta(
            "next_tests.basis",
            &format!(
                "{}: {}",
                p.hypotheses
                    .iter()
                    .map(|h| h.id())
                    .collect::<Vec<_>>()
                    .join(", "),
                p.basis
            ),
        );
        next.meta(
            "next_tests.feasible",
            &serde_json::json!({
                "exit_tension_N_per_m": f.exit_tension_n_per_m, "exit_tension_source": f.tension_source,
                "speed_m_per_s": f.speed_m_per_s, "speed_source": f.speed_source,
                "web_width_m": f.web_widths_m, "grid_points": p.grid_points,
                "tested_exit_tension_N_per_m": f.tested_exit_tension_n_per_m,
                "tested_speed_m_per_s": f.tested_speed_m_per_s,
                "dropped_grid_points": p.dropped_grid_points, "level": p.level,
            })
            .to_string(),
        );
    }
    Ok(vec![
        t,
        diagnosis_candidates().build(&d.candidates, prov)?,
        residuals().build(&d.residuals, prov)?,
        next,
    ])
}

// ---------------------------------------------------------------------------------------
// Builders

/// The measurement tables of `m`.
pub fn measurement_tables(m: &Measurements, prov: &Provenance) -> Result<Vec<Table>, OutputError> {
    let mut webs: Vec<String> = m.friction.iter().map(|x| x.web_id.clone()).collect();
    webs.sort();
    webs.dedup();
    let friction_webs_rows: Vec<FrictionWeb> = webs
        .into_iter()
        .filter_map(|w| {
            let of = |g: fn(&FrictionStrip) -> f64| {
                summarize(
                    &m.friction
                        .iter()
                        .filter(|x| x.web_id == w)
                        .map(g)
                        .collect::<Vec<_>>(),
                )
            };
            Some(FrictionWeb {
                kinetic: of(|x| x.result.mu_kinetic)?,
                static_: of(|x| x.result.mu_static)?,
                web_id: w,
            })
        })
        .collect();
    Ok(vec![
        roughness_samples().build(&m.samples, prov)?,
        roughness_locations().build(&m.locations, prov)?,
        roughness_summary().build(&m.surfaces, prov)?,
        compliance().build(&m.compliance, prov)?,
        friction_low_speed().build(&m.friction, prov)?,
        friction_webs().build(&friction_webs_rows, prov)?,
        traction_points().build(&m.traction, prov)?,
        rejects().build(&m.rejects, prov)?,
    ])
}

fn span(v: impl Iterator<Item = f64>) -> (Option<f64>, Option<f64>) {
    v.fold((None, None), |(lo, hi): (Option<f64>, Option<f64>), x| {
        (
            Some(lo.map_or(x, |l| l.min(x))),
            Some(hi.map_or(x, |h| h.max(x))),
        )
    })
}

/// The study's tables.
pub fn study_tables(s: &Study, prov: &Provenance) -> Result<Vec<Table>, OutputError> {
    let row = |f: &'_ WebFit, ranges: bool| {
        let same: Vec<&WebFit> = if ranges {
            s.sensitivity
                .iter()
                .chain(s.fits.iter())
                .filter(|g| g.web_id == f.web_id)
                .collect()
        } else {
            vec![]
        };
        (
            span(same.iter().filter_map(|g| g.second.map(|o| o.alpha))),
            span(same.iter().filter_map(|g| g.second.map(|o| o.beta))),
            span(same.iter().map(|g| g.mu0)),
        )
    };
    let fits: Vec<FitRow> = s
        .fits
        .iter()
        .map(|f| {
            let (a, b, m) = row(f, true);
            FitRow {
                fit: f,
                alpha_range: a,
                beta_range: b,
                mu0_range: m,
            }
        })
        .collect();
    let sens: Vec<FitRow> = s
        .sensitivity
        .iter()
        .map(|f| FitRow {
            fit: f,
            alpha_range: (None, None),
            beta_range: (None, None),
            mu0_range: (None, None),
        })
        .collect();
    Ok(vec![
        engagement_heights().build(&s.engagement, prov)?,
        contact_fits().build(&fits, prov)?,
        mu0_sensitivity().build(&sens, prov)?,
        fit_error_surface().build(&s.surface, prov)?,
        traction_predictions().build(&s.predictions, prov)?,
        traction_loss_speeds().build(&s.loss_speeds, prov)?,
        roller_transfer().build(&s.transfer, prov)?,
    ])
}

/// The profiles stage's tables.
pub fn profile_tables(w: &WebProfiles, prov: &Provenance) -> Result<Vec<Table>, OutputError> {
    Ok(vec![
        web_profiles().build(&w.nodes, prov)?,
        web_profile_speeds().build(&w.speeds, prov)?,
    ])
}

/// The effective `[fit]` and `[predict]` configuration as JSON (for `pipeline.config`).
pub fn config_json(cfg: &StudyConfig) -> String {
    let (f, p) = (&cfg.fit, &cfg.predict);
    serde_json::json!({
        "fit": {
            "alpha_um": f.alpha_um, "beta_Pa": f.beta_pa, "grid_points": f.grid_points,
            "mu0_sensitivity": f.mu0_sensitivity,
            "mu0_sensitivity_override": f.mu0_sensitivity_override,
            "mu0_override": f.mu0_override, "measurement_ci95": f.measurement_ci95,
            "refine": f.refine, "grid_spacing_um": f.grid_spacing_um, "grid_tolerance": f.grid_tolerance,
        },
        "predict": {"speeds_m_per_s": p.speeds_m_per_s, "points": p.points},
    })
    .to_string()
}

/// Every table's documentation, in the order of `docs/tables.md`.
pub fn catalog() -> Vec<TableDoc> {
    vec![
        roughness_samples().doc(),
        roughness_locations().doc(),
        roughness_summary().doc(),
        compliance().doc(),
        friction_low_speed().doc(),
        friction_webs().doc(),
        traction_points().doc(),
        rejects().doc(),
        engagement_heights().doc(),
        contact_fits().doc(),
        mu0_sensitivity().doc(),
        fit_error_surface().doc(),
        traction_predictions().doc(),
        traction_loss_speeds().doc(),
        roller_transfer().doc(),
        web_profiles().doc(),
        web_profile_speeds().doc(),
        diagnosis().doc(),
        diagnosis_candidates().doc(),
        residuals().doc(),
        next_tests().doc(),
        profiles().doc(),
    ]
}

/// Every declaration checked for consistency (`TableDef::check`).
pub fn check_all() -> Result<(), String> {
    roughness_samples().check()?;
    roughness_locations().check()?;
    roughness_summary().check()?;
    compliance().check()?;
    friction_low_speed().check()?;
    friction_webs().check()?;
    traction_points().check()?;
    rejects().check()?;
    engagement_heights().check()?;
    contact_fits().check()?;
    mu0_sensitivity().check()?;
    fit_error_surface().check()?;
    traction_predictions().check()?;
    traction_loss_speeds().check()?;
    roller_transfer().check()?;
    web_profiles().check()?;
    web_profile_speeds().check()?;
    diagnosis().check()?;
    diagnosis_candidates().check()?;
    residuals().check()?;
    next_tests().check()?;
    profiles().check()
}

const INTRO: &str = "Generated from the table declarations in `src/tables.rs` (the same ones the
writer uses); do not edit by hand. Regenerate with
`UPDATE_DOCS=1 cargo test --release --test it docs_tables_md_is_current`.

Every table is one Parquet file (zstd) named `<table>.parquet`. Units are SI, in the column
name and in each field's Arrow metadata (`unit`, with `description` and, for a column that
may be null, `null_when`); the file-level `units` entry maps every column to its unit. A
column is null only for the reason in its *null when* cell; numbers are never NaN. Rows are
sorted by the table's key (natural order: `web2` before `web10`) and are identical for any
`--jobs`.";

/// `docs/tables.md`.
pub fn tables_markdown() -> String {
    markdown(&catalog(), INTRO, crate::output::provenance::METADATA_DOC)
}
