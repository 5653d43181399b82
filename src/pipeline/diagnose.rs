//! `webtraction diagnose`: the diagnosis's tables (`diagnosis`, `diagnosis_candidates`,
//! `residuals`), built in one function, and its JSON rows.

use serde_json::json;

use crate::diagnose::Diagnosis;
use crate::output::parquet::{Column, Table};
use crate::pipeline::ingest::Measurements;

/// The diagnosis's tables.
pub fn tables(m: &Measurements, d: &Diagnosis) -> Vec<Table> {
    let inputs = serde_json::to_string(&m.inputs).unwrap_or_default();
    let mut out = Vec::new();
    let r = &d.rows;
    let s = |v: &dyn Fn(&crate::diagnose::DiagnosisRow) -> Option<String>| {
        r.iter().map(v).collect::<Vec<_>>()
    };
    let f = |v: &dyn Fn(&crate::diagnose::DiagnosisRow) -> Option<f64>| {
        r.iter().map(v).collect::<Vec<_>>()
    };
    let mut t = Table::new("diagnosis");
    t.push(Column::str("scope", "`dataset` (first row) or a web id", s(&|x| Some(x.scope.clone()))))
        .push(Column::str("cause", "catalogue identifier named by the decision rule, `none` or `unexplained`", s(&|x| Some(x.cause.clone()))))
        .push(Column::str("parameter", "the named cause's parameter (null: none)", s(&|x| x.parameter.clone())))
        .push(Column::str("parameter_unit", "unit of estimate and ci95_low/high", s(&|x| x.unit.clone())))
        .push(Column::f64_opt("estimate", "parameter_unit", "fitted value of the parameter", f(&|x| x.estimate)))
        .push(Column::f64_opt("ci95_low", "parameter_unit", "1.96 sigma from the LM covariance, scaled by the Birge ratio where > 1", f(&|x| x.ci95_low)))
        .push(Column::f64_opt("ci95_high", "parameter_unit", "", f(&|x| x.ci95_high)))
        .push(Column::f64_opt("baseline_cv_rmse", "1", "RMSE of mu_d over held-out points, baseline (leave one point out)", f(&|x| x.baseline_cv_rmse)))
        .push(Column::f64_opt("extended_cv_rmse", "1", "the same for the named cause (for none/unexplained: the best candidate)", f(&|x| x.extended_cv_rmse)))
        .push(Column::f64_opt("gain_pct", "%", "100 (1 - extended/baseline)", f(&|x| x.gain_pct)))
        .push(Column::f64_opt("delta_aicc", "1", "AICc extended - AICc baseline (estimated variance)", f(&|x| x.delta_aicc)))
        .push(Column::str("covariate", "covariate the residuals follow (unexplained only)", s(&|x| x.covariate.clone())))
        .push(Column::str("evidence", "one readable line", s(&|x| Some(x.evidence.clone()))))
        .meta("inputs.sha256", &inputs)
        .meta("diagnosis.decision_rule", "named when Holm-adjusted one-sided Wilcoxon signed-rank p < level on held-out squared errors, delta AICc < threshold and gain > 0; otherwise unexplained when the baseline residual structure is real (Holm family: chi2, runs along speed, covariate correlations), else none")
        .meta("diagnosis.not_fitted", &d.unavailable.join(","));
    out.push(t);
    let c = &d.candidates;
    let mut t = Table::new("diagnosis_candidates");
    t.push(Column::str(
        "scope",
        "",
        c.iter().map(|x| Some(x.scope.clone())).collect(),
    ))
    .push(Column::str(
        "candidate",
        "",
        c.iter().map(|x| Some(x.candidate.to_string())).collect(),
    ))
    .push(Column::i64(
        "points",
        "1",
        "held-out points compared",
        c.iter().map(|x| x.points as i64).collect(),
    ))
    .push(Column::f64(
        "baseline_cv_rmse",
        "1",
        "",
        c.iter().map(|x| x.baseline_cv_rmse).collect(),
    ))
    .push(Column::f64(
        "cv_rmse",
        "1",
        "",
        c.iter().map(|x| x.cv_rmse).collect(),
    ))
    .push(Column::f64(
        "gain_pct",
        "%",
        "",
        c.iter().map(|x| x.gain_pct).collect(),
    ))
    .push(Column::f64_opt(
        "p_value",
        "1",
        "one-sided Wilcoxon signed-rank on (e_base^2 - e_cand^2)/se^2",
        c.iter().map(|x| x.p_value).collect(),
    ))
    .push(Column::f64_opt(
        "p_holm",
        "1",
        "Holm over the candidates at this scope",
        c.iter().map(|x| x.p_holm).collect(),
    ))
    .push(Column::f64_opt(
        "delta_aicc",
        "1",
        "",
        c.iter().map(|x| x.delta_aicc).collect(),
    ))
    .push(Column::bool(
        "named",
        "passes the decision rule",
        c.iter().map(|x| x.named).collect(),
    ))
    .push(Column::str(
        "parameters",
        "name=value [unit]; ...",
        c.iter()
            .map(|x| {
                Some(
                    x.parameters
                        .iter()
                        .map(|p| format!("{}={} [{}]", p.0, p.2, p.1))
                        .collect::<Vec<_>>()
                        .join("; "),
                )
            })
            .collect(),
    ))
    .meta("inputs.sha256", &inputs);
    out.push(t);
    let e = &d.residuals;
    let mut t = Table::new("residuals");
    t.push(Column::str(
        "web_id",
        "",
        e.iter().map(|x| Some(x.web_id.clone())).collect(),
    ))
    .push(Column::str(
        "test_id",
        "",
        e.iter().map(|x| Some(x.test_id.clone())).collect(),
    ))
    .push(Column::f64(
        "speed_m_per_s",
        "m/s",
        "speed set point",
        e.iter().map(|x| x.speed).collect(),
    ))
    .push(Column::f64(
        "mu_d",
        "1",
        "measured (mean over ramps)",
        e.iter().map(|x| x.mu_d).collect(),
    ))
    .push(Column::f64_opt(
        "mu_baseline",
        "1",
        "baseline model at the fitted alpha, beta",
        e.iter().map(|x| x.mu_baseline).collect(),
    ))
    .push(Column::f64_opt(
        "residual",
        "1",
        "mu_d - mu_baseline",
        e.iter().map(|x| x.residual).collect(),
    ))
    .push(Column::f64(
        "se",
        "1",
        "sqrt(sigma_tester^2 + s_ramps^2/n_ramps), sigma_tester = ci95/1.96",
        e.iter().map(|x| x.se).collect(),
    ))
    .push(Column::f64_opt(
        "z",
        "1",
        "residual/se",
        e.iter().map(|x| x.residual.map(|r| r / x.se)).collect(),
    ))
    .push(Column::f64_opt(
        "mu_held_out",
        "1",
        "baseline with this point left out of the fit",
        e.iter().map(|x| x.mu_held_out).collect(),
    ))
    .push(Column::f64(
        "mid_wrap_tension_N_per_m",
        "N/m",
        "eq. 10 from the measured mu_d",
        e.iter().map(|x| x.mid_wrap_tension).collect(),
    ))
    .push(Column::f64(
        "exit_tension_setpoint_N_per_m",
        "N/m",
        "",
        e.iter().map(|x| x.exit_tension).collect(),
    ))
    .push(Column::f64_opt(
        "ambient_temperature_C",
        "degC",
        "",
        e.iter().map(|x| x.temperature_c).collect(),
    ))
    .push(Column::f64_opt(
        "relative_humidity_pct",
        "%",
        "",
        e.iter().map(|x| x.rh_pct).collect(),
    ))
    .push(Column::f64_opt(
        "barometric_pressure_Pa",
        "Pa",
        "",
        e.iter().map(|x| x.pressure_pa).collect(),
    ))
    .push(Column::str(
        "date",
        "",
        e.iter().map(|x| Some(x.date.clone())).collect(),
    ))
    .push(Column::str(
        "operator",
        "",
        e.iter().map(|x| x.operator.clone()).collect(),
    ))
    .push(Column::f64(
        "web_width_m",
        "m",
        "",
        e.iter().map(|x| x.web_width_m).collect(),
    ))
    .push(Column::f64(
        "thickness_m",
        "m",
        "catalog",
        e.iter().map(|x| x.thickness_m).collect(),
    ))
    .push(Column::f64(
        "density_kg_per_m3",
        "kg/m^3",
        "catalog",
        e.iter().map(|x| x.density).collect(),
    ))
    .push(Column::f64(
        "youngs_modulus_Pa",
        "Pa",
        "catalog",
        e.iter().map(|x| x.youngs_modulus).collect(),
    ))
    .push(Column::f64_opt(
        "permeability_m2",
        "m^2",
        "catalog",
        e.iter().map(|x| x.permeability).collect(),
    ))
    .meta("inputs.sha256", &inputs);
    out.push(t);
    out
}

/// One JSON object per diagnosis row, keys named as the columns.
pub fn rows_json(d: &Diagnosis) -> Vec<serde_json::Value> {
    d.rows
        .iter()
        .map(|r| {
            json!({
                "scope": r.scope, "cause": r.cause, "parameter": r.parameter,
                "estimate": r.estimate, "ci95_low": r.ci95_low, "ci95_high": r.ci95_high,
                "baseline_cv_rmse": r.baseline_cv_rmse, "extended_cv_rmse": r.extended_cv_rmse,
                "gain_pct": r.gain_pct, "delta_aicc": r.delta_aicc, "covariate": r.covariate,
                "evidence": r.evidence,
            })
        })
        .collect()
}
