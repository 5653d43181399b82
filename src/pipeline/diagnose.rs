//! `webtraction diagnose`: its JSON rows (the tables are declared in
//! `crate::tables`: `diagnosis`, `diagnosis_candidates`, `residuals`).

use serde_json::json;

use crate::diagnose::Diagnosis;

/// One JSON object per diagnosis row, keys named as the columns.
pub fn rows_json(d: &Diagnosis) -> Vec<serde_json::Value> {
    d.rows
        .iter()
        .map(|r| {
            let p = r.parameters.first();
            json!({
                "scope": r.scope, "cause": r.cause, "confounded_with": r.confounded_with,
                "parameter": p.map(|p| &p.name), "parameter_unit": p.map(|p| &p.unit),
                "estimate": p.map(|p| p.value), "ci95_low": p.and_then(|p| p.ci95_low),
                "ci95_high": p.and_then(|p| p.ci95_high),
                "determined": p.is_some_and(|p| p.determined()),
                "parameters": r.parameters.iter().map(|p| json!({
                    "name": p.name, "unit": p.unit, "value": p.value,
                    "ci95_low": p.ci95_low, "ci95_high": p.ci95_high, "determined": p.determined(),
                    "interval": p.interval.as_str(),
                })).collect::<Vec<_>>(),
                "statistic": r.statistic, "p_adjusted": r.p_adjusted,
                "baseline_cv_rmse": r.baseline_cv_rmse, "extended_cv_rmse": r.extended_cv_rmse,
                "gain_pct": r.gain_pct, "covariate": r.covariate, "evidence": r.evidence,
            })
        })
        .collect()
}
