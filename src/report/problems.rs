//! What went wrong in the run: the rejected inputs and the failed solves.

use std::fmt::Write;

use super::{f64s, html_table, num, strs, Missing, RunResults, Section};

pub(super) fn rejects_section(r: &RunResults) -> Section {
    let t = r.need("rejects")?;
    let (f, sev, reason) = (strs(t, "file")?, strs(t, "severity")?, strs(t, "reason")?);
    let field = strs(t, "field")?;
    let entry = strs(t, "entry")?;
    let line = t.i64s("line")?;
    let errors = sev.iter().filter(|s| *s == "error").count();
    let mut order: Vec<usize> = (0..f.len()).collect();
    order.sort_by_key(|&k| sev[k] != "error");
    let rows: Vec<Vec<String>> = order
        .iter()
        .map(|&k| {
            vec![
                sev[k].clone(),
                f[k].clone(),
                line[k].map_or(String::new(), |l| l.to_string()),
                entry[k].clone(),
                field[k].clone(),
                reason[k].clone(),
            ]
        })
        .collect();
    let mut s = format!(
        "<p><b>{errors}</b> file(s) rejected (skipped) and <b>{}</b> warning(s) (part of a file skipped, or a quality note) — <code>rejects</code>.</p>",
        f.len() - errors
    );
    if !rows.is_empty() {
        s.push_str(&html_table(
            &["severity", "file", "line", "entry", "field", "reason"],
            &rows,
        ));
    }
    Ok(s)
}

pub(super) fn failures_section(r: &RunResults) -> Section {
    let mut s = String::new();
    let mut any = false;
    if let Some(t) = r.table("contact_fits") {
        let w = strs(t, "web_id")?;
        let (ev, fe, fs) = (
            t.i64s("evaluations")?,
            t.i64s("failed_evaluations")?,
            t.i64s("failed_solves")?,
        );
        let total: i64 = fs.iter().flatten().sum();
        let _ = write!(s, "<p>Fit search: <b>{total}</b> failed solve(s) over {} (α, β) evaluations (<code>contact_fits.failed_solves</code>); a failed evaluation has no ε² and is never taken as a bad fit.</p>", ev.iter().flatten().sum::<i64>());
        if total > 0 {
            any = true;
            let rows: Vec<Vec<String>> = (0..w.len())
                .filter(|&k| fs[k].unwrap_or(0) > 0)
                .map(|k| {
                    vec![
                        w[k].clone(),
                        ev[k].unwrap_or(0).to_string(),
                        fe[k].unwrap_or(0).to_string(),
                        fs[k].unwrap_or(0).to_string(),
                    ]
                })
                .collect();
            s.push_str(&html_table(
                &["web", "evaluations", "failed evaluations", "failed solves"],
                &rows,
            ));
        }
    }
    if let Some(t) = r.table("traction_predictions") {
        let (w, m, v) = (
            strs(t, "web_id")?,
            strs(t, "model")?,
            f64s(t, "speed_m_per_s")?,
        );
        let ok = t.bools("converged")?;
        let bad: Vec<Vec<String>> = (0..w.len())
            .filter(|&k| ok[k] == Some(false))
            .map(|k| vec![w[k].clone(), m[k].clone(), num(v[k], 4)])
            .collect();
        let _ = write!(s, "<p>Predictions: <b>{}</b> of {} speeds did not converge (<code>traction_predictions.converged</code>).</p>", bad.len(), w.len());
        if !bad.is_empty() {
            any = true;
            s.push_str(&html_table(&["web", "model", "speed m/s"], &bad));
        }
    }
    if let Some(t) = r.table("web_profile_speeds") {
        let (w, v, e) = (
            strs(t, "web_id")?,
            f64s(t, "speed_m_per_s")?,
            strs(t, "error")?,
        );
        let (it, res) = (t.i64s("newton_iterations")?, f64s(t, "residual_norm")?);
        let ok = t.bools("converged")?;
        let bad: Vec<Vec<String>> = (0..w.len())
            .filter(|&k| ok[k] == Some(false))
            .map(|k| {
                vec![
                    w[k].clone(),
                    num(v[k], 4),
                    it[k].map_or("—".into(), |x| x.to_string()),
                    res[k].map_or("—".into(), |x| format!("{x:.2e}")),
                    e[k].clone(),
                ]
            })
            .collect();
        let _ = write!(
            s,
            "<p>Profiles: <b>{}</b> of {} solves failed (<code>web_profile_speeds</code>).</p>",
            bad.len(),
            w.len()
        );
        if !bad.is_empty() {
            any = true;
            s.push_str(&html_table(
                &["web", "speed m/s", "Newton iterations", "residual", "error"],
                &bad,
            ));
        }
    }
    if s.is_empty() {
        return Err(
            Missing("contact_fits, traction_predictions, web_profile_speeds".into()).into(),
        );
    }
    if !any {
        s.push_str(
            "<p class=\"ok\">No published result rests on a failed solve. (The diagnosis's \
             fits step back from solves that fail inside their searches, a candidate pushed to \
             the edge of its range; the run's summary counts those.)</p>",
        );
    }
    Ok(s)
}
