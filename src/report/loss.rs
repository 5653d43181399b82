//! Fig. 10: the predicted against the measured 50 % traction-loss speeds.

use super::svg::{Axis, LegendPos, Marker, Plot, Style};
use super::{f64s, html_table, num, strs, RunResults, Section, PALETTE};

/// Fig. 10: predicted against measured 50 % traction-loss speeds.
pub(super) fn loss_section(r: &RunResults) -> Section {
    let t = r.need("traction_loss_speeds")?;
    let (w, meas) = (strs(t, "web_id")?, f64s(t, "measured_speed_m_per_s")?);
    let (fit, sel) = (
        f64s(t, "fitted_speed_m_per_s")?,
        f64s(t, "selected_speed_m_per_s")?,
    );
    let rule = strs(t, "selected_rule")?;
    // A web's rows on rollers it was not fitted on are labelled with the roller.
    let (roller, fitted) = (strs(t, "roller_id")?, t.bools("fitted_roller")?);
    let w: Vec<String> = (0..w.len())
        .map(|k| match fitted[k] {
            Some(false) => format!("{} on {}", w[k], roller[k]),
            _ => w[k].clone(),
        })
        .collect();
    let all: Vec<f64> = meas
        .iter()
        .chain(&fit)
        .chain(&sel)
        .flatten()
        .cloned()
        .collect();
    if all.is_empty() {
        return Ok(
            "<p>No web has both a measured and a predicted 50 % traction-loss speed.</p>".into(),
        );
    }
    let lo = all.iter().cloned().fold(f64::INFINITY, f64::min) / 1.5;
    let hi = all.iter().cloned().fold(f64::NEG_INFINITY, f64::max) * 1.5;
    let mut p = Plot::new(
        "fig10",
        "Speed at 50 % traction loss",
        560.0,
        460.0,
        Axis::log("measured (m/s)", lo, hi),
        Axis::log("predicted (m/s)", lo, hi),
    );
    p.line(vec![(lo, lo), (hi, hi)], Style::solid("#555", 1.0))
        .line(
            vec![(lo, 1.25 * lo), (hi / 1.25, hi)],
            Style::dashed("#999", 1.0, "4 3"),
        )
        .line(
            vec![(lo, 0.75 * lo), (hi, 0.75 * hi)],
            Style::dashed("#999", 1.0, "4 3"),
        );
    let pair = |v: &[Option<f64>]| -> Vec<(f64, f64)> {
        (0..w.len()).filter_map(|k| meas[k].zip(v[k])).collect()
    };
    p.points(pair(&fit), Marker::Circle, PALETTE[0], 5.0)
        .points(pair(&sel), Marker::Square, PALETTE[1], 5.0);
    for k in 0..w.len() {
        if let Some((m, v)) = meas[k].zip(sel[k].or(fit[k])) {
            p.text(m, v, w[k].strip_prefix("web").unwrap_or(&w[k]), "#333");
        }
    }
    p.legend_line("1:1", Style::solid("#555", 1.0))
        .legend_line("±25 %", Style::dashed("#999", 1.0, "4 3"))
        .legend_marker("fitted α_m, β_m", Marker::Circle, PALETTE[0])
        .legend_marker("α_c by the selected rule", Marker::Square, PALETTE[1]);
    p.legend_pos = LegendPos::BottomRight;
    let rows: Vec<Vec<String>> = (0..w.len())
        .map(|k| {
            vec![
                w[k].clone(),
                num(meas[k], 3),
                num(fit[k], 3),
                if rule[k].is_empty() {
                    "—".into()
                } else {
                    rule[k].clone()
                },
                num(sel[k], 3),
                meas[k].zip(sel[k]).map_or("—".into(), |(m, v)| {
                    format!("{:+.0} %", 100.0 * (v / m - 1.0))
                }),
            ]
        })
        .collect();
    Ok(format!(
        "<p>Measured: where μ<sub>d</sub> crosses μ0/2 between test points (log V). Predicted: \
         the model's μ(V) with the exit tension held, bisected with the solver \
         (<code>traction_loss_speeds</code>). Points are labelled with the web number.</p><div class=\"row\">{}{}</div>",
        p.render(),
        html_table(
            &["web", "measured m/s", "fitted m/s", "rule", "rule m/s", "rule error"],
            &rows
        )
    ))
}
