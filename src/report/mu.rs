//! Fig. 11: traction μ against speed per web and roller, measured and predicted.

use std::collections::BTreeMap;

use crate::output::parquet::{OutputError, Table};
use crate::output::schema::natural_cmp;
use crate::stats::summary::mean_ci95;

use super::svg::{fmt_num, Axis, Marker, Plot, Scale, Style};
use super::{f64s, legend_html, measurement_ci95, strs, RunResults, Section, PALETTE};

/// The columns Fig. 11 reads: measured points and predicted lines.
struct MuColumns<'t> {
    /// `traction_points`: web, roller, speed, μd mean and spread, ramps.
    tw: Vec<String>,
    tr: Vec<String>,
    tv: Vec<Option<f64>>,
    tm: Vec<Option<f64>>,
    ts: Vec<Option<f64>>,
    tn: &'t [Option<i64>],
    /// `traction_predictions`: web, roller, model, speed, μ, μ0.
    pw: Vec<String>,
    pr: Vec<String>,
    pm: Vec<String>,
    pv: Vec<Option<f64>>,
    pmu: Vec<Option<f64>>,
    pmu0: Vec<Option<f64>>,
}

impl<'t> MuColumns<'t> {
    fn read(tp: &'t Table, pr: &Table) -> Result<Self, OutputError> {
        Ok(Self {
            tw: strs(tp, "web_id")?,
            tr: strs(tp, "roller_id")?,
            tv: f64s(tp, "speed_m_per_s")?,
            tm: f64s(tp, "mu_d_mean")?,
            ts: f64s(tp, "mu_d_std")?,
            tn: tp.i64s("n_ramps")?,
            pw: strs(pr, "web_id")?,
            pr: strs(pr, "roller_id")?,
            pm: strs(pr, "model")?,
            pv: f64s(pr, "speed_m_per_s")?,
            pmu: f64s(pr, "mu")?,
            pmu0: f64s(pr, "mu0")?,
        })
    }

    /// Every (web, roller) with a point or a prediction, in natural order.
    fn panels(&self) -> Vec<(String, String)> {
        let mut panels: Vec<(String, String)> = self
            .tw
            .iter()
            .cloned()
            .zip(self.tr.iter().cloned())
            .chain(self.pw.iter().cloned().zip(self.pr.iter().cloned()))
            .collect();
        panels.sort_by(|a, b| natural_cmp(&a.0, &b.0).then_with(|| natural_cmp(&a.1, &b.1)));
        panels.dedup();
        panels
    }
}

/// The roller each web was fitted on (`traction_loss_speeds.fitted_roller`).
fn fitted_rollers(r: &RunResults) -> Result<BTreeMap<String, String>, OutputError> {
    let mut fitted_on = BTreeMap::new();
    if let Some(l) = r.table("traction_loss_speeds") {
        let (lw, lr, lf) = (
            strs(l, "web_id")?,
            strs(l, "roller_id")?,
            l.bools("fitted_roller")?,
        );
        for k in 0..lw.len() {
            if lf[k] == Some(true) {
                fitted_on.insert(lw[k].clone(), lr[k].clone());
            }
        }
    }
    Ok(fitted_on)
}

/// The predicted lines of Fig. 11 and their styles.
fn mu_models() -> [(&'static str, Style); 4] {
    [
        ("fitted", Style::solid(PALETTE[0], 1.8)),
        ("sum", Style::dashed(PALETTE[1], 1.2, "5 3")),
        ("rms", Style::dashed(PALETTE[2], 1.2, "2 2")),
        ("max", Style::dashed(PALETTE[4], 1.2, "8 3 2 3")),
    ]
}

/// Fig. 11: μ against speed per web, measured with error bars and predicted.
pub(super) fn mu_section(r: &RunResults) -> Section {
    let c = MuColumns::read(r.need("traction_points")?, r.need("traction_predictions")?)?;
    let fitted_on = fitted_rollers(r)?;
    let ci = measurement_ci95(r);
    let mut s = format!(
        "<p>Measured μ<sub>d</sub> (<code>traction_points</code>) with 95 % error bars: the \
         ramp spread (Student t over ramps) and the tester's stated ±{} combined in \
         quadrature. Lines: predicted μ<sub>m</sub> (<code>traction_predictions</code>) with \
         the fitted parameters and with α<sub>c</sub> by each rule. Dotted: μ0 and μ0/2. One \
         panel per web and roller: a web tested on several rollers is fitted on one nonvented \
         roller, and its panels on the others show that fit's prediction out of sample \
         (<code>roller_transfer</code>).</p>",
        fmt_num(ci)
    );
    let mut leg: Vec<(String, Style, Option<Marker>)> = mu_models()
        .iter()
        .map(|(m, st)| (format!("predicted, {m}"), st.clone(), None))
        .collect();
    leg.push((
        "measured".into(),
        Style::solid("#000", 1.0),
        Some(Marker::Circle),
    ));
    s.push_str(&legend_html(&leg));
    s.push_str("<div class=\"grid\">");
    let panels = c.panels();
    for (w, roller) in &panels {
        let several = panels.iter().filter(|p| &p.0 == w).count() > 1;
        let (id, title) = if several {
            let how = match fitted_on.get(w) {
                Some(f) if f == roller => "fitted here".to_string(),
                Some(f) => format!("predicted from {f}"),
                None => "not fitted".to_string(),
            };
            (
                format!("mu-{w}-{roller}"),
                format!("{w} on {roller} ({how})"),
            )
        } else {
            (format!("mu-{w}"), w.clone())
        };
        s.push_str(&mu_panel(&c, w, roller, &id, &title, ci));
    }
    s.push_str("</div>");
    Ok(s)
}

/// One panel of Fig. 11: web `w` on `roller`.
fn mu_panel(c: &MuColumns, w: &str, roller: &str, id: &str, title: &str, ci: f64) -> String {
    let pts: Vec<usize> = (0..c.tw.len())
        .filter(|&k| c.tw[k] == w && c.tr[k] == roller)
        .collect();
    let pred: Vec<usize> = (0..c.pw.len())
        .filter(|&k| c.pw[k] == w && c.pr[k] == roller)
        .collect();
    let speeds = pts
        .iter()
        .filter_map(|&k| c.tv[k])
        .chain(pred.iter().filter_map(|&k| c.pv[k]));
    let xa = Axis::fit("speed (m/s)", Scale::Log, speeds, 0.05);
    let mu0 = pred.first().and_then(|&k| c.pmu0[k]);
    let ytop = pts
        .iter()
        .filter_map(|&k| c.tm[k])
        .chain(mu0)
        .fold(0.0, f64::max)
        * 1.15
        + ci;
    let mut p = Plot::new(
        id,
        title,
        330.0,
        240.0,
        xa,
        Axis::linear("μ", 0.0, ytop.max(0.05)),
    );
    if let Some(m0) = mu0 {
        let xr = p.x.max / 1.9;
        p.hline(m0, Style::dashed("#777", 1.0, "1 3"))
            .hline(0.5 * m0, Style::dashed("#777", 1.0, "1 3"))
            .text(xr, m0, "μ0", "#555")
            .text(xr, 0.5 * m0, "μ0/2", "#555");
    }
    for (model, st) in &mu_models() {
        let mut line: Vec<(f64, f64)> = pred
            .iter()
            .filter(|&&k| c.pm[k] == *model)
            .filter_map(|&k| c.pv[k].map(|v| (v, c.pmu[k].unwrap_or(f64::NAN))))
            .collect();
        line.sort_by(|a, b| a.0.total_cmp(&b.0));
        p.line(line, st.clone());
    }
    let mut bars = Vec::new();
    let mut dots = Vec::new();
    for &k in &pts {
        let (Some(v), Some(m)) = (c.tv[k], c.tm[k]) else {
            continue;
        };
        let n = c.tn[k].unwrap_or(1).max(1) as usize;
        let ramp = match c.ts[k] {
            Some(sd) if n > 1 => mean_ci95(sd, n),
            _ => 0.0,
        };
        let half = (ramp * ramp + ci * ci).sqrt();
        bars.push((v, m, m - half, m + half));
        dots.push((v, m));
    }
    p.error_bars(bars, Style::solid("#000", 1.0))
        .points(dots, Marker::Circle, "#000", 3.2);
    p.render()
}
