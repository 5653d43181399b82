//! `webtraction fit`: the measurement stage, then the contact-parameter study, and the
//! study's tables.

use serde_json::json;

use crate::fit::study::{Study, StudyConfig};
use crate::output::parquet::{Column, Table};
use crate::pipeline::ingest::Measurements;

fn um(v: f64) -> f64 {
    v * 1e6
}

/// The study's tables.
pub fn tables(m: &Measurements, s: &Study, cfg: &StudyConfig) -> Vec<Table> {
    let inputs = serde_json::to_string(&m.inputs).unwrap_or_default();
    let config = serde_json::to_string(&json!({
        "alpha_um": cfg.fit.alpha_um, "beta_Pa": cfg.fit.beta_pa, "grid_points": cfg.fit.grid_points,
        "mu0_sensitivity": cfg.fit.mu0_sensitivity,
        "mu0_sensitivity_override": cfg.fit.mu0_sensitivity_override, "mu0_override": cfg.fit.mu0_override,
        "measurement_ci95": cfg.fit.measurement_ci95, "refine": cfg.fit.refine,
        "grid_spacing_um": cfg.fit.grid_spacing_um,
    }))
    .unwrap_or_default();
    let mut out = Vec::new();
    let e = &s.engagement;
    let mut t = Table::new("engagement_heights");
    t.push(Column::str("web_id", "", e.iter().map(|x| Some(x.web_id.clone())).collect()))
        .push(Column::f64("alpha_web_m", "m", "eq. 12 from the web's mean S5p and S10z", e.iter().map(|x| x.alpha_web).collect()))
        .push(Column::f64("alpha_roller_m", "m", "eq. 12 for the roller", e.iter().map(|x| x.alpha_roller).collect()))
        .push(Column::f64("alpha_c_sum_m", "m", "eq. 13 sum", e.iter().map(|x| x.sum).collect()))
        .push(Column::f64("alpha_c_rms_m", "m", "eq. 13 rms", e.iter().map(|x| x.rms).collect()))
        .push(Column::f64("alpha_c_max_m", "m", "eq. 13 max", e.iter().map(|x| x.max).collect()))
        .push(Column::f64_opt("alpha_c_sum_ci95_m", "m", "location spread of web and roller propagated, Student t", e.iter().map(|x| x.sum_ci95).collect()))
        .push(Column::f64_opt("alpha_c_rms_ci95_m", "m", "", e.iter().map(|x| x.rms_ci95).collect()))
        .push(Column::f64("Rz_over_Rpm_web", "1", "S10z/S5p of the web", e.iter().map(|x| x.ratio_web).collect()))
        .push(Column::f64("Rz_over_Rpm_roller", "1", "", e.iter().map(|x| x.ratio_roller).collect()))
        .push(Column::str("selected_rule", "paper's rule: sum for web Rz/Rpm in [1.1, 1.4), rms in [1.4, 1.8]; null where it does not apply", e.iter().map(|x| x.rule.map(|r| r.name().to_string())).collect()))
        .push(Column::f64_opt("alpha_c_selected_m", "m", "", e.iter().map(|x| x.selected()).collect()))
        .push(Column::f64("Rz_sum_m", "m", "", e.iter().map(|x| x.rz_sum).collect()))
        .push(Column::f64("Rz_rms_m", "m", "", e.iter().map(|x| x.rz_rms).collect()))
        .meta("inputs.sha256", &inputs);
    out.push(t);
    let fit_table = |name: &str, f: &[crate::fit::study::WebFit]| -> Table {
        let mut t = Table::new(name);
        let o =
            |g: fn(&crate::fit::study::WebFit) -> Option<f64>| f.iter().map(g).collect::<Vec<_>>();
        t.push(Column::str("web_id", "", f.iter().map(|x| Some(x.web_id.clone())).collect()))
            .push(Column::f64("mu0", "1", "low-speed friction used", f.iter().map(|x| x.mu0).collect()))
            .push(Column::str("mu0_source", "", f.iter().map(|x| Some(x.mu0_source.to_string())).collect()))
            .push(Column::i64("points", "1", "dynamic test points fitted", f.iter().map(|x| x.points as i64).collect()))
            .push(Column::f64_opt("alpha_first_m", "m", "first 10 x 10 sweep optimum", o(|x| x.first.map(|v| v.alpha))))
            .push(Column::f64_opt("beta_first_Pa", "Pa", "", o(|x| x.first.map(|v| v.beta))))
            .push(Column::f64_opt("alpha_m", "m", "second-sweep optimum (the paper's alpha_m)", o(|x| x.second.map(|v| v.alpha))))
            .push(Column::f64_opt("beta_m_Pa", "Pa", "second-sweep optimum (the paper's beta_m)", o(|x| x.second.map(|v| v.beta))))
            .push(Column::f64_opt("error2", "1", "eps^2 = sum (mu_d - mu_m)^2 at the second-sweep optimum", o(|x| x.second.map(|v| v.error2))))
            .push(Column::f64_opt("alpha_refined_m", "m", "Nelder-Mead from the grid optimum", o(|x| x.refined.map(|v| v.alpha))))
            .push(Column::f64_opt("beta_refined_Pa", "Pa", "", o(|x| x.refined.map(|v| v.beta))))
            .push(Column::f64_opt("error2_refined", "1", "", o(|x| x.refined.map(|v| v.error2))))
            .push(Column::f64_opt("chi2_min", "1", "eps^2/sigma^2 at the best point found, sigma = measurement_ci95/1.96", o(|x| x.chi2_min)))
            .push(Column::f64_opt("alpha_ci95_low_m", "m", "profile likelihood about the best point (each value minimised over the other parameter, whole allowed range); null: the profile does not rise by 3.84 before the range bound", o(|x| x.alpha_ci.0)))
            .push(Column::f64_opt("alpha_ci95_high_m", "m", "", o(|x| x.alpha_ci.1)))
            .push(Column::f64_opt("beta_ci95_low_Pa", "Pa", "", o(|x| x.beta_ci.0)))
            .push(Column::f64_opt("beta_ci95_high_Pa", "Pa", "", o(|x| x.beta_ci.1)))
            .push(Column::f64("birge_ratio", "1", "max(1, chi2_min/dof): misfit beyond the stated measurement error", f.iter().map(|x| x.birge_ratio).collect()))
            .push(Column::f64_opt("alpha_ci95_scaled_low_m", "m", "profile interval with delta chi^2 = 3.84 x Birge ratio", o(|x| x.alpha_ci_scaled.0)))
            .push(Column::f64_opt("alpha_ci95_scaled_high_m", "m", "", o(|x| x.alpha_ci_scaled.1)))
            .push(Column::f64_opt("beta_ci95_scaled_low_Pa", "Pa", "", o(|x| x.beta_ci_scaled.0)))
            .push(Column::f64_opt("beta_ci95_scaled_high_Pa", "Pa", "", o(|x| x.beta_ci_scaled.1)))
            .push(Column::bool("beta_determined_scaled", "both ends of the scaled beta interval inside the searched range", f.iter().map(|x| x.beta_ci_scaled.0.is_some() && x.beta_ci_scaled.1.is_some()).collect()))
            .push(Column::bool("alpha_determined", "both ends of the alpha interval inside the searched range", f.iter().map(|x| x.alpha_ci.0.is_some() && x.alpha_ci.1.is_some()).collect()))
            .push(Column::bool("beta_determined", "both ends of the beta interval inside the searched range", f.iter().map(|x| x.beta_ci.0.is_some() && x.beta_ci.1.is_some()).collect()))
            .push(Column::f64("beta_profile_rise", "1", "rise of the beta profile chi^2 across the searched beta range (< 3.84: not determined at all)", f.iter().map(|x| x.beta_profile_rise).collect()))
            .push(Column::f64("alpha_profile_rise", "1", "", f.iter().map(|x| x.alpha_profile_rise).collect()))
            .push(Column::i64("evaluations", "1", "(alpha, beta) evaluated for this web", f.iter().map(|x| x.evaluations as i64).collect()))
            .push(Column::i64("failed_evaluations", "1", "evaluations with a failed solve (no eps^2)", f.iter().map(|x| x.failed_evaluations as i64).collect()))
            .push(Column::i64("failed_solves", "1", "", f.iter().map(|x| x.failed_solves as i64).collect()))
            .meta("inputs.sha256", &inputs)
            .meta("webtraction.fit_config", &config);
        t
    };
    let mut fits = fit_table("contact_fits", &s.fits);
    // Table 4's range columns: optima over the μ0 study (and the web's own μ0).
    let range = |web: &str,
                 g: fn(&crate::fit::study::WebFit) -> Option<f64>|
     -> (Option<f64>, Option<f64>) {
        let v: Vec<f64> = s
            .sensitivity
            .iter()
            .chain(s.fits.iter())
            .filter(|f| f.web_id == web)
            .filter_map(g)
            .collect();
        if v.is_empty() {
            (None, None)
        } else {
            (
                Some(v.iter().cloned().fold(f64::INFINITY, f64::min)),
                Some(v.iter().cloned().fold(f64::NEG_INFINITY, f64::max)),
            )
        }
    };
    type Getter = fn(&crate::fit::study::WebFit) -> Option<f64>;
    let cols: [(&str, &str, &str, Getter); 3] = [
        ("alpha_range", "_m", "m", |f| f.second.map(|o| o.alpha)),
        ("beta_range", "_Pa", "Pa", |f| f.second.map(|o| o.beta)),
        ("mu0_range", "", "1", |f| Some(f.mu0)),
    ];
    for (name, suffix, unit, g) in cols {
        let r: Vec<(Option<f64>, Option<f64>)> =
            s.fits.iter().map(|f| range(&f.web_id, g)).collect();
        fits.push(Column::f64_opt(
            &format!("{name}_low{suffix}"),
            unit,
            "lowest second-sweep optimum over the mu0 study (Table 4 range)",
            r.iter().map(|x| x.0).collect(),
        ))
        .push(Column::f64_opt(
            &format!("{name}_high{suffix}"),
            unit,
            "highest second-sweep optimum over the mu0 study",
            r.iter().map(|x| x.1).collect(),
        ));
    }
    out.push(fits);
    out.push(fit_table("mu0_sensitivity", &s.sensitivity));
    let v = &s.surface;
    let mut t = Table::new("fit_error_surface");
    t.push(Column::str(
        "web_id",
        "",
        v.iter().map(|x| Some(x.web_id.clone())).collect(),
    ))
    .push(Column::f64(
        "mu0",
        "1",
        "",
        v.iter().map(|x| x.mu0).collect(),
    ))
    .push(Column::i64(
        "sweep",
        "1",
        "1: first 10 x 10 grid, 2: refined grid",
        v.iter().map(|x| x.sweep as i64).collect(),
    ))
    .push(Column::f64(
        "alpha_m",
        "m",
        "",
        v.iter().map(|x| x.alpha).collect(),
    ))
    .push(Column::f64(
        "beta_Pa",
        "Pa",
        "",
        v.iter().map(|x| x.beta).collect(),
    ))
    .push(Column::f64_opt(
        "error2",
        "1",
        "eps^2; null where a solve failed",
        v.iter().map(|x| x.error2).collect(),
    ))
    .push(Column::i64(
        "failed_solves",
        "1",
        "",
        v.iter().map(|x| x.failures as i64).collect(),
    ))
    .meta("inputs.sha256", &inputs)
    .meta("webtraction.fit_config", &config);
    out.push(t);
    let p = &s.predictions;
    let mut t = Table::new("traction_predictions");
    t.push(Column::str(
        "web_id",
        "",
        p.iter().map(|x| Some(x.web_id.clone())).collect(),
    ))
    .push(Column::str(
        "model",
        "fitted, or alpha_c by the sum / rms / max rule",
        p.iter().map(|x| Some(x.model.to_string())).collect(),
    ))
    .push(Column::f64(
        "alpha_m",
        "m",
        "",
        p.iter().map(|x| x.alpha).collect(),
    ))
    .push(Column::f64(
        "beta_Pa",
        "Pa",
        "",
        p.iter().map(|x| x.beta).collect(),
    ))
    .push(Column::str(
        "beta_source",
        "",
        p.iter().map(|x| Some(x.beta_source.to_string())).collect(),
    ))
    .push(Column::f64(
        "mu0",
        "1",
        "",
        p.iter().map(|x| x.mu0).collect(),
    ))
    .push(Column::f64(
        "speed_m_per_s",
        "m/s",
        "",
        p.iter().map(|x| x.speed).collect(),
    ))
    .push(Column::f64_opt(
        "mu",
        "1",
        "predicted mu_m, exit tension held (eq. 10 iterated)",
        p.iter().map(|x| x.mu).collect(),
    ))
    .push(Column::f64_opt(
        "tension_N_per_m",
        "N/m",
        "midwrap tension at the fixed point",
        p.iter().map(|x| x.tension).collect(),
    ))
    .push(Column::bool(
        "converged",
        "",
        p.iter().map(|x| x.converged).collect(),
    ))
    .meta("inputs.sha256", &inputs);
    out.push(t);
    let l = &s.loss_speeds;
    let pred = |model: &str| {
        l.iter()
            .map(|x| x.predicted.iter().find(|p| p.0 == model).and_then(|p| p.1))
            .collect::<Vec<_>>()
    };
    let selected: Vec<Option<f64>> = l
        .iter()
        .map(|x| {
            x.selected_rule
                .and_then(|r| x.predicted.iter().find(|p| p.0 == r).and_then(|p| p.1))
        })
        .collect();
    let mut t = Table::new("traction_loss_speeds");
    t.push(Column::str(
        "web_id",
        "",
        l.iter().map(|x| Some(x.web_id.clone())).collect(),
    ))
    .push(Column::f64(
        "mu0",
        "1",
        "",
        l.iter().map(|x| x.mu0).collect(),
    ))
    .push(Column::f64_opt(
        "measured_speed_m_per_s",
        "m/s",
        "mu_d = mu0/2, interpolated in log V between test points",
        l.iter().map(|x| x.measured).collect(),
    ))
    .push(Column::f64_opt(
        "fitted_speed_m_per_s",
        "m/s",
        "",
        pred("fitted"),
    ))
    .push(Column::f64_opt("sum_speed_m_per_s", "m/s", "", pred("sum")))
    .push(Column::f64_opt("rms_speed_m_per_s", "m/s", "", pred("rms")))
    .push(Column::f64_opt("max_speed_m_per_s", "m/s", "", pred("max")))
    .push(Column::str(
        "selected_rule",
        "",
        l.iter()
            .map(|x| x.selected_rule.map(str::to_string))
            .collect(),
    ))
    .push(Column::f64_opt(
        "selected_speed_m_per_s",
        "m/s",
        "",
        selected.clone(),
    ))
    .push(Column::f64_opt(
        "selected_relative_error",
        "1",
        "predicted/measured - 1",
        l.iter()
            .zip(&selected)
            .map(|(x, s)| x.measured.zip(*s).map(|(m, p)| p / m - 1.0))
            .collect(),
    ))
    .meta("inputs.sha256", &inputs);
    out.push(t);
    out
}

/// The `--json` rows of `contact_fits`, in µm and Pa.
pub fn fits_json(s: &Study) -> Vec<serde_json::Value> {
    s.fits
        .iter()
        .map(|f| {
            json!({
                "web_id": f.web_id,
                "mu0": f.mu0,
                "mu0_source": f.mu0_source,
                "points": f.points,
                "alpha_m_um": f.second.map(|v| um(v.alpha)),
                "beta_m_Pa": f.second.map(|v| v.beta),
                "error2": f.second.map(|v| v.error2),
                "alpha_refined_um": f.refined.map(|v| um(v.alpha)),
                "beta_refined_Pa": f.refined.map(|v| v.beta),
                "alpha_ci95_um": [f.alpha_ci.0.map(um), f.alpha_ci.1.map(um)],
                "beta_ci95_Pa": [f.beta_ci.0, f.beta_ci.1],
                "beta_determined": f.beta_ci.0.is_some() && f.beta_ci.1.is_some(),
                "birge_ratio": f.birge_ratio,
                "alpha_ci95_scaled_um": [f.alpha_ci_scaled.0.map(um), f.alpha_ci_scaled.1.map(um)],
                "beta_ci95_scaled_Pa": [f.beta_ci_scaled.0, f.beta_ci_scaled.1],
                "failed_solves": f.failed_solves,
            })
        })
        .collect()
}
