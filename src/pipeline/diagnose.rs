//! `webtraction diagnose`: its JSON rows (the tables are declared in
//! `crate::tables`: `diagnosis`, `diagnosis_candidates`, `residuals`).

use serde_json::json;

use crate::diagnose::Diagnosis;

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
