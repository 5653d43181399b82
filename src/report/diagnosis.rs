//! The diagnosis section: what the model gets wrong (the `diagnosis` tables) and the
//! residual plots.

use std::collections::BTreeMap;
use std::fmt::Write;

use crate::output::parquet::{OutputError, Table};
use crate::output::schema::natural_cmp;

use super::svg::{fmt_num, Axis, Marker, Plot, Scale, Style};
use super::{
    esc, f64s, html_table, measurement_ci95, misfit, next, strs, RunResults, Section, PALETTE,
};

/// Residuals (web, speed, μd − μm) and where they come from.
type Residuals = (Vec<(String, f64, f64)>, &'static str);

/// Residuals of the fitted model at the test points: the diagnosis stage's `residuals`
/// table when present, else the predicted curve interpolated in log V.
fn residual_points(r: &RunResults) -> Result<Option<Residuals>, OutputError> {
    if let Some(t) = r.table("residuals") {
        let (w, v, e) = (
            strs(t, "web_id")?,
            f64s(t, "speed_m_per_s")?,
            f64s(t, "residual")?,
        );
        let pts = (0..w.len())
            .filter_map(|k| Some((w[k].clone(), v[k]?, e[k]?)))
            .collect();
        return Ok(Some((
            pts,
            "the diagnosis stage's <code>residuals</code> table",
        )));
    }
    let (Some(tp), Some(pr)) = (r.table("traction_points"), r.table("traction_predictions")) else {
        return Ok(None);
    };
    let (tw, tv, tm) = (
        strs(tp, "web_id")?,
        f64s(tp, "speed_m_per_s")?,
        f64s(tp, "mu_d_mean")?,
    );
    let (pw, pm, pv, pmu) = (
        strs(pr, "web_id")?,
        strs(pr, "model")?,
        f64s(pr, "speed_m_per_s")?,
        f64s(pr, "mu")?,
    );
    let (tr, pr_roller) = (strs(tp, "roller_id")?, strs(pr, "roller_id")?);
    let mut curves: BTreeMap<(String, String), Vec<(f64, f64)>> = BTreeMap::new();
    for k in 0..pw.len() {
        if pm[k] == "fitted" {
            if let (Some(v), Some(m)) = (pv[k], pmu[k]) {
                let unit = (pw[k].clone(), pr_roller[k].clone());
                curves.entry(unit).or_default().push((v, m));
            }
        }
    }
    let mut pts = Vec::new();
    for k in 0..tw.len() {
        let unit = (tw[k].clone(), tr[k].clone());
        let (Some(v), Some(m), Some(c)) = (tv[k], tm[k], curves.get_mut(&unit)) else {
            continue;
        };
        c.sort_by(|a, b| a.0.total_cmp(&b.0));
        let j = c.iter().position(|p| p.0 >= v);
        let pred = match j {
            Some(0) if c[0].0 == v => Some(c[0].1),
            Some(j) if j > 0 => {
                let (a, b) = (c[j - 1], c[j]);
                let t = (v.ln() - a.0.ln()) / (b.0.ln() - a.0.ln());
                Some(a.1 + t * (b.1 - a.1))
            }
            _ => None,
        };
        if let Some(p) = pred {
            pts.push((tw[k].clone(), v, m - p));
        }
    }
    Ok(Some((pts, "the predicted μ(V) of the fitted model interpolated in log V at each test speed (exact residuals come from the diagnosis stage)")))
}

/// The per-scope rows of `diagnosis` as a table, and the dataset row's evidence line.
fn scope_table(t: &Table) -> String {
    // The decision per scope; every parameter and the candidates are in the tables.
    const SHOWN: [&str; 10] = [
        "scope",
        "cause",
        "confounded_with",
        "parameter",
        "estimate",
        "ci95_low",
        "ci95_high",
        "statistic_of",
        "p_adjusted",
        "gain_pct",
    ];
    let cols: Vec<&crate::output::parquet::Column> = SHOWN
        .iter()
        .filter_map(|n| t.columns.iter().find(|c| c.name == *n))
        .collect();
    let head: Vec<&str> = cols.iter().map(|c| c.name.as_str()).collect();
    let rows: Vec<Vec<String>> = (0..t.rows())
        .map(|k| {
            cols.iter()
                .map(|c| match c.data.json(k) {
                    serde_json::Value::Null => "—".into(),
                    serde_json::Value::String(x) => x,
                    serde_json::Value::Number(n) => n.as_f64().map_or(n.to_string(), |x| {
                        if x.fract() == 0.0 && x.abs() < 1e9 {
                            format!("{x}")
                        } else {
                            format!("{x:.4}")
                        }
                    }),
                    serde_json::Value::Array(v) => v
                        .iter()
                        .map(|e| e.as_str().map_or(e.to_string(), str::to_string))
                        .collect::<Vec<_>>()
                        .join(", "),
                    v => v.to_string(),
                })
                .collect()
        })
        .collect();
    let mut s = String::from(
        "<p>The decision at each scope (<code>diagnosis</code>); the dataset row first. \
         <code>p_adjusted</code> and <code>gain_pct</code> are those of <code>statistic_of</code>: \
         the named cause (on an <code>ambiguous</code> row the first it cannot be told from), or \
         on a <code>none</code> or <code>unexplained</code> row the best candidate, which the \
         rule did not name.</p>",
    );
    s.push_str(&html_table(&head, &rows));
    if let Some(e) = t.columns.iter().find(|c| c.name == "evidence") {
        if let serde_json::Value::String(x) = e.data.json(0) {
            let _ = write!(
                s,
                "<p class=\"note\">The dataset row's evidence, as the table words it: {}</p>",
                esc(&x)
            );
        }
    }
    s
}

/// What the model gets wrong: the dataset's verdict in words, the per-web picture and
/// the candidate table ([`misfit`]); a part whose columns cannot be read leaves a note
/// instead of failing the section.
fn misfit_html(r: &RunResults, diag: &Table) -> String {
    let mut s = String::new();
    let cands = r.table("diagnosis_candidates");
    let mut part = |name: &str, x: Result<String, OutputError>| match x {
        Ok(h) => s.push_str(&h),
        Err(e) => {
            let _ = write!(
                s,
                "<p class=\"note\">No {name}: {}.</p>",
                esc(&e.to_string())
            );
        }
    };
    part("verdict", misfit::prose(diag, cands));
    if let Some(res) = r.table("residuals") {
        part("per-web picture", misfit::panels(res, diag));
    }
    if let Some(c) = cands {
        part("candidate table", misfit::candidates(c));
    }
    if let Some(t) = r.table("next_tests") {
        s.push_str(&next::NextTests::read(t).html());
    }
    s
}

/// The diagnosis: the `diagnosis` tables when present, and residual plots.
pub(super) fn diagnosis_section(r: &RunResults) -> Section {
    let mut s = String::new();
    match r.table("diagnosis") {
        Some(t) => {
            s.push_str(&misfit_html(r, t));
            s.push_str(&scope_table(t));
        }
        None => s.push_str("<p class=\"note\">This run has no diagnosis stage (no <code>diagnosis</code> table): which physical effect explains the misfit is not assessed here.</p>"),
    }
    let Some((pts, source)) = residual_points(r)? else {
        return Ok(s);
    };
    let sigma = measurement_ci95(r) / crate::stats::Z95;
    let _ = write!(
        s,
        "<p>Residuals μ<sub>d</sub> − μ<sub>m</sub> at the fitted parameters, from {source}. Band: ±2σ of the tester's stated error (σ = {}).</p><div class=\"grid\">",
        fmt_num(sigma)
    );
    let mut ws: Vec<String> = pts.iter().map(|p| p.0.clone()).collect();
    ws.sort_by(|a, b| natural_cmp(a, b));
    ws.dedup();
    let emax = pts.iter().map(|p| p.2.abs()).fold(2.5 * sigma, f64::max) * 1.15;
    for w in ws {
        let mine: Vec<(f64, f64)> = pts
            .iter()
            .filter(|p| p.0 == w)
            .map(|p| (p.1, p.2))
            .collect();
        let xa = Axis::fit("speed (m/s)", Scale::Log, mine.iter().map(|p| p.0), 0.15);
        let mut p = Plot::new(
            &format!("res-{w}"),
            &w,
            330.0,
            200.0,
            xa,
            Axis::linear("μd measured − model", -emax, emax),
        );
        p.hline(0.0, Style::solid("#555", 1.0))
            .hline(2.0 * sigma, Style::dashed("#999", 1.0, "4 3"))
            .hline(-2.0 * sigma, Style::dashed("#999", 1.0, "4 3"));
        let mut line = mine.clone();
        line.sort_by(|a, b| a.0.total_cmp(&b.0));
        p.line(line, Style::solid("#bbb", 0.8))
            .points(mine, Marker::Circle, PALETTE[2], 3.5);
        s.push_str(&p.render());
    }
    s.push_str("</div>");
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::render;

    #[test]
    fn the_diagnosis_tables_plug_in_when_present() {
        use crate::output::parquet::Column;
        let mut d = Table::new("diagnosis");
        d.push(Column::str("scope", "", vec![Some("dataset".into())]))
            .push(Column::str("cause", "", vec![Some("side-leakage".into())]))
            .push(Column::f64("gain_pct", "%", "", vec![12.5]));
        let mut res = Table::new("residuals");
        res.push(Column::str("web_id", "", vec![Some("web1".into()); 3]))
            .push(Column::f64("speed_m_per_s", "m/s", "", vec![0.1, 0.5, 1.0]))
            .push(Column::f64("residual", "1", "", vec![0.01, -0.02, 0.005]));
        let html = render(&RunResults::new("d", vec![d, res]));
        assert!(html.contains("<td>side-leakage</td>"));
        assert!(html.contains("the diagnosis stage's <code>residuals</code> table"));
        assert!(html.contains("clipPath id=\"res-web1\""));
    }
}
