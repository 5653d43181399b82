//! The run report: `report.html`, one self-contained page (inline SVG and CSS, no
//! scripts, no network), and `docs/validation.md` (module [`validation`]).
//!
//! Both are pure functions of a run's tables ([`RunResults`]): the report shows what
//! the published tables hold, so a run that reuses rows of an earlier generation
//! renders the same way as a full one. Sections whose tables are absent (an ingest-only
//! run, no diagnosis stage) say so instead of failing. The diagnosis section renders the
//! `diagnosis` and `residuals` tables when the run has them.

pub mod contour;
mod misfit;
mod next;
pub mod svg;
pub mod validation;

use std::collections::BTreeMap;
use std::fmt::Write;

use crate::output::parquet::{OutputError, Table};
use crate::output::schema::natural_cmp;
use crate::stats::summary::mean_ci95;
use svg::{fmt_num, Axis, LegendPos, Marker, Plot, Scale, Style};

/// What the report is made from: the run's tables and a few lines about the run.
#[derive(Debug, Clone, Default)]
pub struct RunResults {
    /// Heading of the page (e.g. the pipeline name).
    pub title: String,
    /// Every table of the run, by name (`docs/tables.md`).
    pub tables: Vec<Table>,
    /// Extra facts shown under the heading (wall time, dataset path, ...), in order.
    pub facts: Vec<(String, String)>,
}

impl RunResults {
    pub fn new(title: &str, tables: Vec<Table>) -> Self {
        Self {
            title: title.into(),
            tables,
            facts: Vec::new(),
        }
    }

    pub fn table(&self, name: &str) -> Option<&Table> {
        self.tables.iter().find(|t| t.name == name)
    }

    fn need(&self, name: &str) -> Result<&Table, Missing> {
        self.table(name).ok_or(Missing(name.to_string()))
    }
}

/// A section's table is not part of the run.
#[derive(Debug)]
struct Missing(String);

#[derive(Debug)]
enum SectionError {
    Missing(Missing),
    Column(OutputError),
}

impl From<Missing> for SectionError {
    fn from(m: Missing) -> Self {
        SectionError::Missing(m)
    }
}
impl From<OutputError> for SectionError {
    fn from(e: OutputError) -> Self {
        SectionError::Column(e)
    }
}

type Section = Result<String, SectionError>;
type SectionFn = fn(&RunResults) -> Section;
/// Residuals (web, speed, μd − μm) and where they come from.
type Residuals = (Vec<(String, f64, f64)>, &'static str);

const PALETTE: [&str; 10] = [
    "#4e79a7", "#f28e2b", "#e15759", "#76b7b2", "#59a14f", "#edc948", "#b07aa1", "#ff9da7",
    "#9c755f", "#bab0ac",
];
/// Contour levels, dark (low error) to light.
const LEVELS: [&str; 8] = [
    "#440154", "#46327e", "#365c8d", "#277f8e", "#1fa187", "#4ac16d", "#a0da39", "#e2c91f",
];

pub(crate) fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Text column with nulls as empty strings.
fn strs(t: &Table, c: &str) -> Result<Vec<String>, OutputError> {
    Ok(t.strs(c)?
        .iter()
        .map(|s| s.clone().unwrap_or_default())
        .collect())
}

fn f64s(t: &Table, c: &str) -> Result<Vec<Option<f64>>, OutputError> {
    Ok(t.f64s(c)?.to_vec())
}

/// Web ids of a table's `web_id` column, unique, in natural order.
fn webs(t: &Table) -> Result<Vec<String>, OutputError> {
    let mut w = strs(t, "web_id")?;
    w.sort_by(|a, b| natural_cmp(a, b));
    w.dedup();
    Ok(w)
}

fn um(v: Option<f64>) -> String {
    v.map_or("—".into(), |x| format!("{:.2}", x * 1e6))
}
fn kpa(v: Option<f64>) -> String {
    v.map_or("—".into(), |x| format!("{:.1}", x / 1e3))
}
fn num(v: Option<f64>, dec: usize) -> String {
    v.map_or("—".into(), |x| format!("{x:.dec$}"))
}
fn range(lo: Option<f64>, hi: Option<f64>, f: fn(Option<f64>) -> String) -> String {
    match (lo, hi) {
        (None, None) => "open".into(),
        _ => format!(
            "{}–{}",
            lo.map_or("open".into(), |x| f(Some(x))),
            hi.map_or("open".into(), |x| f(Some(x)))
        ),
    }
}

/// An HTML table from a header and rows of cells (cells are escaped).
fn html_table(head: &[&str], rows: &[Vec<String>]) -> String {
    let mut s = String::from("<table><thead><tr>");
    for h in head {
        let _ = write!(s, "<th>{}</th>", esc(h));
    }
    s.push_str("</tr></thead><tbody>");
    for r in rows {
        s.push_str("<tr>");
        for c in r {
            let numeric = c
                .chars()
                .next()
                .is_some_and(|ch| ch.is_ascii_digit() || "+-—".contains(ch));
            if numeric {
                let _ = write!(s, "<td class=\"n\">{}</td>", esc(c));
            } else {
                let _ = write!(s, "<td>{}</td>", esc(c));
            }
        }
        s.push_str("</tr>");
    }
    s.push_str("</tbody></table>");
    s
}

fn legend_html(items: &[(String, Style, Option<Marker>)]) -> String {
    let mut s = String::from(r#"<p class="legend">"#);
    for (text, st, m) in items {
        let sw = match m {
            Some(m) => svg::marker(*m, 14.0, 7.0, 4.0, &st.color),
            None => format!(
                r#"<path d="M2 7L26 7" stroke="{}" stroke-width="{}"{} fill="none"/>"#,
                st.color,
                st.width,
                st.dash
                    .as_ref()
                    .map_or(String::new(), |d| format!(r#" stroke-dasharray="{d}""#))
            ),
        };
        let _ = write!(
            s,
            r#"<span><svg xmlns="http://www.w3.org/2000/svg" width="28" height="14">{sw}</svg> {}</span>"#,
            esc(text)
        );
    }
    s.push_str("</p>");
    s
}

// ---------------------------------------------------------------------------------------
// Sections

/// Fig. 2: clearance and pressure per web at its fitted parameters.
fn profiles_section(r: &RunResults) -> Section {
    let t = r.need("web_profiles")?;
    let (web, speed, x) = (
        strs(t, "web_id")?,
        f64s(t, "speed_m_per_s")?,
        f64s(t, "x_m")?,
    );
    let (h, p, pc) = (
        f64s(t, "clearance_m")?,
        f64s(t, "air_pressure_Pa")?,
        f64s(t, "contact_pressure_Pa")?,
    );
    let wrap = t.bools("on_wrap")?;
    let mu = f64s(t, "mu")?;
    let mut s = String::from(
        "<p>Each web solved at its fitted (α<sub>m</sub>, β<sub>m</sub>) and μ0 with the exit \
         tension held, at half, once and twice its predicted 50 % traction-loss speed \
         (<code>web_profiles</code>). x is measured from the entry tangency; the wrap is \
         shaded. Top: clearance h. Bottom: air pressure above ambient (solid) and contact \
         pressure P<sub>c</sub> (dashed).</p><div class=\"grid\">",
    );
    for w in webs(t)? {
        let idx: Vec<usize> = (0..web.len()).filter(|&k| web[k] == w).collect();
        let mut speeds: Vec<f64> = idx.iter().filter_map(|&k| speed[k]).collect();
        speeds.sort_by(f64::total_cmp);
        speeds.dedup();
        let on: Vec<f64> = idx
            .iter()
            .filter(|&&k| wrap[k] == Some(true))
            .filter_map(|&k| x[k])
            .collect();
        let (Some(x0), Some(x1)) = (
            on.iter().cloned().reduce(f64::min),
            on.iter().cloned().reduce(f64::max),
        ) else {
            continue;
        };
        let len = x1 - x0;
        let (lo, hi) = (-0.3 * len, 1.3 * len);
        let shown = |k: &usize| x[*k].is_some_and(|v| v - x0 >= lo && v - x0 <= hi);
        let hmax_wrap = idx
            .iter()
            .filter(|&&k| wrap[k] == Some(true))
            .filter_map(|&k| h[k])
            .fold(0.0, f64::max);
        let ymax = 2.5 * hmax_wrap * 1e6;
        let xa = Axis::linear("x from entry tangency (mm)", lo * 1e3, hi * 1e3);
        let mut ph = Plot::new(
            &format!("prof-h-{w}"),
            &format!("{w}: clearance"),
            330.0,
            210.0,
            xa.clone(),
            Axis::linear("h (µm)", 0.0, ymax),
        );
        let ambient = idx.first().and_then(|&k| p[k]).unwrap_or(101_325.0);
        let gauge: Vec<f64> = idx
            .iter()
            .filter(|k| shown(k))
            .flat_map(|&k| [p[k].map(|v| v - ambient), pc[k]])
            .flatten()
            .collect();
        let ya = Axis::fit(
            "pressure (Pa)",
            Scale::Linear,
            gauge.into_iter().chain([0.0]),
            0.08,
        );
        let mut pp = Plot::new(
            &format!("prof-p-{w}"),
            &format!("{w}: pressures"),
            330.0,
            210.0,
            xa,
            ya,
        );
        for (n, v) in speeds.iter().enumerate() {
            let c = PALETTE[n % PALETTE.len()];
            let ks: Vec<usize> = idx
                .iter()
                .cloned()
                .filter(|&k| speed[k] == Some(*v))
                .collect();
            let xy = |vals: &[Option<f64>], scale: f64, off: f64| -> Vec<(f64, f64)> {
                ks.iter()
                    .filter(|k| shown(k))
                    .map(|&k| {
                        (
                            (x[k].unwrap_or(f64::NAN) - x0) * 1e3,
                            vals[k].map_or(f64::NAN, |y| (y - off) * scale),
                        )
                    })
                    .collect()
            };
            ph.line(xy(&h, 1e6, 0.0), Style::solid(c, 1.4));
            pp.line(xy(&p, 1.0, ambient), Style::solid(c, 1.4));
            pp.line(xy(&pc, 1.0, 0.0), Style::dashed(c, 1.2, "4 2"));
            let m = ks.first().and_then(|&k| mu[k]);
            ph.legend_line(
                &format!("{} m/s, μ {}", fmt_num(*v), num(m, 3)),
                Style::solid(c, 1.4),
            );
        }
        for plot in [&mut ph, &mut pp] {
            plot.band(0.0, len * 1e3, "#f1f1f1");
        }
        let _ = write!(
            s,
            "<div class=\"pair\">{}{}</div>",
            ph.render(),
            pp.render()
        );
    }
    s.push_str("</div>");
    Ok(s)
}

/// One panel of error contours (Fig. 4).
fn contour_panel(
    id: &str,
    title: &str,
    surf: &Table,
    web: &str,
    mu0: f64,
    marks: &[(f64, f64, Marker, &str)],
) -> Result<Option<String>, OutputError> {
    let (w, m, sweep) = (
        strs(surf, "web_id")?,
        f64s(surf, "mu0")?,
        surf.i64s("sweep")?,
    );
    let (a, b, e) = (
        f64s(surf, "alpha_grid_m")?,
        f64s(surf, "beta_grid_Pa")?,
        f64s(surf, "error2")?,
    );
    let mine = |k: usize| w[k] == web && m[k] == Some(mu0);
    let grid: Vec<usize> = (0..w.len())
        .filter(|&k| mine(k) && sweep[k] == Some(1))
        .collect();
    if grid.len() < 4 {
        return Ok(None);
    }
    let axis = |v: &[Option<f64>]| {
        let mut u: Vec<f64> = grid.iter().filter_map(|&k| v[k]).collect();
        u.sort_by(f64::total_cmp);
        u.dedup();
        u
    };
    let (xs, ys) = (axis(&a), axis(&b));
    let mut z = vec![vec![None; ys.len()]; xs.len()];
    let mut failed = Vec::new();
    for &k in &grid {
        let (Some(ak), Some(bk)) = (a[k], b[k]) else {
            continue;
        };
        let i = xs.iter().position(|v| *v == ak);
        let j = ys.iter().position(|v| *v == bk);
        if let (Some(i), Some(j)) = (i, j) {
            z[i][j] = e[k].filter(|v| *v > 0.0).map(f64::ln);
            if e[k].is_none() {
                failed.push((ak * 1e6, bk / 1e3));
            }
        }
    }
    let vals: Vec<f64> = z.iter().flatten().flatten().cloned().collect();
    let (lmin, lmax) = (
        vals.iter().cloned().fold(f64::INFINITY, f64::min),
        vals.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
    );
    let xs_um: Vec<f64> = xs.iter().map(|v| v * 1e6).collect();
    let ys_k: Vec<f64> = ys.iter().map(|v| v / 1e3).collect();
    let mut p = Plot::new(
        id,
        title,
        330.0,
        260.0,
        Axis::fit(
            "α (µm)",
            Scale::Linear,
            [xs_um[0], xs_um[xs_um.len() - 1]],
            0.03,
        ),
        Axis::fit(
            "β (kPa)",
            Scale::Linear,
            [ys_k[0], ys_k[ys_k.len() - 1]],
            0.03,
        ),
    );
    if lmax > lmin {
        for (n, c) in LEVELS.iter().enumerate() {
            let level = lmin + (lmax - lmin) * (n as f64 + 0.5) / LEVELS.len() as f64;
            p.segments(
                contour::contour(&xs_um, &ys_k, &z, level),
                Style::solid(c, 1.3),
            );
        }
    }
    // The refined grid of sweep 2.
    let s2: Vec<usize> = (0..w.len())
        .filter(|&k| mine(k) && sweep[k] == Some(2))
        .collect();
    let ext = |v: &[Option<f64>], f: f64| {
        let u: Vec<f64> = s2.iter().filter_map(|&k| v[k]).map(|x| x * f).collect();
        (
            u.iter().cloned().fold(f64::INFINITY, f64::min),
            u.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        )
    };
    if !s2.is_empty() {
        let ((a0, a1), (b0, b1)) = (ext(&a, 1e6), ext(&b, 1e-3));
        p.rect([a0, b0, a1, b1], Style::dashed("#333", 1.0, "3 2"));
    }
    if !failed.is_empty() {
        p.points(failed, Marker::Cross, "#d00", 3.5);
    }
    for (x, y, mk, c) in marks {
        p.points(vec![(x * 1e6, y / 1e3)], *mk, c, 4.5);
    }
    Ok(Some(p.render()))
}

fn level_legend() -> String {
    let mut s = String::from(
        r#"<p class="legend">contour levels, ε² from the lowest to the highest on the grid, evenly spaced in log ε²: "#,
    );
    for c in LEVELS {
        let _ = write!(
            s,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="22" height="10"><path d="M1 5L21 5" stroke="{c}" stroke-width="3"/></svg>"#
        );
    }
    s.push_str(" (low → high)</p>");
    s
}

/// Fig. 4: ε² contours over (α, β).
fn contours_section(r: &RunResults) -> Section {
    let surf = r.need("fit_error_surface")?;
    let fits = r.need("contact_fits")?;
    let (fw, fmu) = (strs(fits, "web_id")?, f64s(fits, "mu0")?);
    let (a1, b1) = (f64s(fits, "alpha_sweep1_m")?, f64s(fits, "beta_sweep1_Pa")?);
    let (am, bm) = (f64s(fits, "alpha_fit_m")?, f64s(fits, "beta_fit_Pa")?);
    let (ar, br) = (
        f64s(fits, "alpha_refined_m")?,
        f64s(fits, "beta_refined_Pa")?,
    );
    let mut s = String::from(
        "<p>Contours of ε² = Σ(μ<sub>d</sub> − μ<sub>m</sub>)² over the first 10 × 10 grid \
         (<code>fit_error_surface</code>, sweep 1), each web at its own μ0. Dashed box: the \
         refined grid of sweep 2. Markers: ",
    );
    s.push_str(&legend_html(&[
        (
            "first-sweep optimum".into(),
            Style::solid("#888", 1.0),
            Some(Marker::Circle),
        ),
        (
            "α_m, β_m (second sweep)".into(),
            Style::solid("#e15759", 1.0),
            Some(Marker::Square),
        ),
        (
            "Nelder–Mead refinement".into(),
            Style::solid("#f28e2b", 1.0),
            Some(Marker::Diamond),
        ),
        (
            "grid point with a failed solve".into(),
            Style::solid("#d00", 1.0),
            Some(Marker::Cross),
        ),
    ]));
    s.push_str("</p>");
    s.push_str(&level_legend());
    s.push_str("<div class=\"grid\">");
    for k in 0..fw.len() {
        let Some(mu0) = fmu[k] else { continue };
        let mut marks = Vec::new();
        if let (Some(a), Some(b)) = (a1[k], b1[k]) {
            marks.push((a, b, Marker::Circle, "#888"));
        }
        if let (Some(a), Some(b)) = (am[k], bm[k]) {
            marks.push((a, b, Marker::Square, "#e15759"));
        }
        if let (Some(a), Some(b)) = (ar[k], br[k]) {
            marks.push((a, b, Marker::Diamond, "#f28e2b"));
        }
        let title = format!("{} at μ0 = {mu0:.3}", fw[k]);
        if let Some(svg) =
            contour_panel(&format!("ctr-{}", fw[k]), &title, surf, &fw[k], mu0, &marks)?
        {
            s.push_str(&svg);
        }
    }
    s.push_str("</div>");
    // The μ0 study of one web, as the paper's Fig. 4 (web 5 when present).
    if let Some(sens) = r.table("mu0_sensitivity") {
        let sw = strs(sens, "web_id")?;
        let web = if sw.iter().any(|w| w == "web5") {
            "web5".to_string()
        } else {
            sw.first().cloned().unwrap_or_default()
        };
        let (smu, sa, sb) = (
            f64s(sens, "mu0")?,
            f64s(sens, "alpha_fit_m")?,
            f64s(sens, "beta_fit_Pa")?,
        );
        let rows: Vec<usize> = (0..sw.len()).filter(|&k| sw[k] == web).collect();
        if !rows.is_empty() {
            let _ = write!(
                s,
                "<h3>{} over the μ0 study</h3><p>The same contours at each μ0 of the sensitivity study (<code>mu0_sensitivity</code>): α stays where β moves.</p><div class=\"grid\">",
                esc(&web)
            );
            for &k in &rows {
                let Some(mu0) = smu[k] else { continue };
                let marks: Vec<_> = sa[k]
                    .zip(sb[k])
                    .map(|(a, b)| (a, b, Marker::Square, "#e15759"))
                    .into_iter()
                    .collect();
                let title = format!(
                    "{web} at μ0 = {mu0:.2}: α {} µm, β {} kPa",
                    um(sa[k]),
                    kpa(sb[k])
                );
                if let Some(svg) =
                    contour_panel(&format!("ctr-{web}-{k}"), &title, surf, &web, mu0, &marks)?
                {
                    s.push_str(&svg);
                }
            }
            s.push_str("</div>");
        }
    }
    Ok(s)
}

/// Fig. 10: predicted against measured 50 % traction-loss speeds.
fn loss_section(r: &RunResults) -> Section {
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

/// The tester's stated 95 % on μd from the run's configuration (0.01 when absent).
fn measurement_ci95(r: &RunResults) -> f64 {
    r.tables
        .iter()
        .find_map(|t| t.get_meta("pipeline.config"))
        .and_then(|c| serde_json::from_str::<serde_json::Value>(c).ok())
        .and_then(|v| v["fit"]["measurement_ci95"].as_f64())
        .unwrap_or(0.01)
}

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
fn mu_section(r: &RunResults) -> Section {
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

/// Tables 3, 4 and 5.
fn tables_section(r: &RunResults) -> Section {
    let mut s = String::new();
    if let Some(t) = r.table("roughness_summary") {
        s.push_str(&table3_html(t)?);
    }
    if let Some(t) = r.table("contact_fits") {
        s.push_str(&table4_html(t)?);
    }
    if let Some(t) = r.table("engagement_heights") {
        s.push_str(&table5_html(t)?);
    }
    if s.is_empty() {
        return Err(Missing("roughness_summary, contact_fits, engagement_heights".into()).into());
    }
    Ok(s)
}

/// Table 3: roughness per surface, mean ± standard deviation over locations.
fn table3_html(t: &Table) -> Section {
    let mut s = String::new();
    let id = strs(t, "surface_id")?;
    let roller = t.bools("is_roller")?;
    let (p, ps, z, zs) = (
        f64s(t, "S5p_mean_m")?,
        f64s(t, "S5p_std_m")?,
        f64s(t, "S10z_mean_m")?,
        f64s(t, "S10z_std_m")?,
    );
    let (ratio, a) = (f64s(t, "S10z_over_S5p")?, f64s(t, "alpha_eq12_m")?);
    let n = t.i64s("n_locations")?;
    let rows: Vec<Vec<String>> = (0..id.len())
        .map(|k| {
            vec![
                format!(
                    "{}{}",
                    id[k],
                    if roller[k] == Some(true) {
                        " (roller)"
                    } else {
                        ""
                    }
                ),
                n[k].map_or("—".into(), |x| x.to_string()),
                format!("{} ± {}", um(p[k]), um(ps[k])),
                format!("{} ± {}", um(z[k]), um(zs[k])),
                num(ratio[k], 2),
                um(a[k]),
            ]
        })
        .collect();
    s.push_str("<h3>Table 3: roughness (µm, mean ± standard deviation over locations)</h3>");
    s.push_str(&html_table(
        &[
            "surface",
            "locations",
            "Rpm (S5p)",
            "Rz (S10z)",
            "Rz/Rpm",
            "α eq. 12",
        ],
        &rows,
    ));
    Ok(s)
}

/// Table 4: the fitted contact parameters per web.
fn table4_html(t: &Table) -> Section {
    let mut s = String::new();
    let w = strs(t, "web_id")?;
    let src = strs(t, "mu0_source")?;
    let g = |c: &str| f64s(t, c);
    let (mu0, am, bm) = (g("mu0")?, g("alpha_fit_m")?, g("beta_fit_Pa")?);
    let (arl, arh, brl, brh) = (
        g("alpha_range_low_m")?,
        g("alpha_range_high_m")?,
        g("beta_range_low_Pa")?,
        g("beta_range_high_Pa")?,
    );
    let (ml, mh) = (g("mu0_range_low")?, g("mu0_range_high")?);
    let (asl, ash, bsl, bsh) = (
        g("alpha_ci95_scaled_low_m")?,
        g("alpha_ci95_scaled_high_m")?,
        g("beta_ci95_scaled_low_Pa")?,
        g("beta_ci95_scaled_high_Pa")?,
    );
    let (birge, ar) = (g("birge_ratio")?, g("alpha_refined_m")?);
    let failed = t.i64s("failed_solves")?;
    let rows: Vec<Vec<String>> = (0..w.len())
        .map(|k| {
            vec![
                w[k].clone(),
                format!("{} ({})", num(mu0[k], 2), src[k]),
                um(am[k]),
                kpa(bm[k]),
                range(arl[k], arh[k], um),
                range(brl[k], brh[k], kpa),
                range(ml[k], mh[k], |v| num(v, 2)),
                um(ar[k]),
                range(asl[k], ash[k], um),
                range(bsl[k], bsh[k], kpa),
                num(birge[k], 1),
                failed[k].map_or("—".into(), |x| x.to_string()),
            ]
        })
        .collect();
    s.push_str("<h3>Table 4: fitted contact parameters</h3>");
    s.push_str(&html_table(
        &[
            "web",
            "μ0 (source)",
            "α_m µm",
            "β_m kPa",
            "α range µm",
            "β range kPa",
            "μ0 range",
            "α refined µm",
            "α 95 % scaled µm",
            "β 95 % scaled kPa",
            "Birge ratio",
            "failed solves",
        ],
        &rows,
    ));
    s.push_str("<p class=\"note\">Ranges: the second-sweep optima over the μ0 study and the web's own μ0. Intervals: profile likelihood with Δχ² = 3.84 × Birge ratio; “open” where the interval does not close inside the searched range.</p>");
    Ok(s)
}

/// Table 5: engagement heights per web by each rule.
fn table5_html(t: &Table) -> Section {
    let mut s = String::new();
    let w = strs(t, "web_id")?;
    let g = |c: &str| f64s(t, c);
    let (aw, ar, sum, rms, max) = (
        g("alpha_web_m")?,
        g("alpha_roller_m")?,
        g("alpha_c_sum_m")?,
        g("alpha_c_rms_m")?,
        g("alpha_c_max_m")?,
    );
    let (sci, rci, ratio) = (
        g("alpha_c_sum_ci95_m")?,
        g("alpha_c_rms_ci95_m")?,
        g("Rz_over_Rpm_web")?,
    );
    let rule = strs(t, "selected_rule")?;
    let rows: Vec<Vec<String>> = (0..w.len())
        .map(|k| {
            vec![
                w[k].clone(),
                um(aw[k]),
                um(ar[k]),
                format!("{} ± {}", um(sum[k]), um(sci[k])),
                format!("{} ± {}", um(rms[k]), um(rci[k])),
                um(max[k]),
                num(ratio[k], 2),
                if rule[k].is_empty() {
                    "none (outside the rule)".into()
                } else {
                    rule[k].clone()
                },
            ]
        })
        .collect();
    s.push_str("<h3>Table 5: engagement heights (µm; ± 95 % from the location spread)</h3>");
    s.push_str(&html_table(
        &[
            "web",
            "α_w",
            "α_r",
            "α_c sum",
            "α_c rms",
            "α_c max",
            "Rz/Rpm",
            "selected rule",
        ],
        &rows,
    ));
    Ok(s)
}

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
    const SHOWN: [&str; 9] = [
        "scope",
        "cause",
        "confounded_with",
        "parameter",
        "estimate",
        "ci95_low",
        "ci95_high",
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
        "<p>The decision at each scope (<code>diagnosis</code>); the dataset row first.</p>",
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
fn diagnosis_section(r: &RunResults) -> Section {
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
    let sigma = measurement_ci95(r) / 1.959_963_984_540_054;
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
            Axis::linear("μd − μm", -emax, emax),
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

fn rejects_section(r: &RunResults) -> Section {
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

fn failures_section(r: &RunResults) -> Section {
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
        s.push_str("<p class=\"ok\">No solve failed.</p>");
    }
    Ok(s)
}

const CSS: &str = "body{font-family:sans-serif;color:#222;margin:0 auto;max-width:1360px;padding:0 20px 40px;line-height:1.4}\
h1{margin:18px 0 4px}h2{border-bottom:2px solid #ddd;padding-bottom:3px;margin-top:34px}h3{margin:18px 0 6px}\
nav a{margin-right:14px}table{border-collapse:collapse;margin:8px 0;font-size:13px}\
th,td{border:1px solid #ccc;padding:3px 7px;text-align:left}th{background:#f3f3f3}\
td.n{text-align:right;font-variant-numeric:tabular-nums}.grid{display:flex;flex-wrap:wrap;gap:10px}\
.pair{display:flex;flex-direction:column;gap:2px}.row{display:flex;flex-wrap:wrap;gap:24px;align-items:flex-start}\
.legend span{margin-right:16px;white-space:nowrap}.legend svg{vertical-align:middle}\
.note{color:#555}.verdict{max-width:1000px;background:#f6f8fb;border-left:4px solid #4e79a7;padding:2px 14px;margin:10px 0}.ok{color:#2a7d2a;font-weight:bold}.missing{color:#8a6d00;background:#fff8e0;padding:6px 10px}\
.facts td{text-align:left}.status{display:flex;gap:12px;margin:10px 0}\
.status div{border:1px solid #ccc;border-radius:4px;padding:6px 12px}.bad{background:#fdecea;border-color:#e15759!important}";

/// The report page.
pub fn render(r: &RunResults) -> String {
    let mut body = String::new();
    let sections: [(&str, &str, SectionFn); 8] = [
        (
            "profiles",
            "Clearance and pressure (Fig. 2)",
            profiles_section,
        ),
        ("contours", "Fit error contours (Fig. 4)", contours_section),
        (
            "loss",
            "Speed at 50 % traction loss (Fig. 10)",
            loss_section,
        ),
        ("mu", "Traction against speed (Fig. 11)", mu_section),
        ("tables", "Tables 3–5", tables_section),
        ("diagnosis", "Diagnosis", diagnosis_section),
        ("rejects", "Rejected inputs", rejects_section),
        ("failures", "Failed solves", failures_section),
    ];
    let mut nav = String::from("<nav>");
    for (id, title, f) in sections {
        let _ = write!(nav, "<a href=\"#{id}\">{}</a>", esc(title));
        let _ = write!(body, "<section id=\"{id}\"><h2>{}</h2>", esc(title));
        match f(r) {
            Ok(html) => body.push_str(&html),
            Err(SectionError::Missing(Missing(t))) => {
                let _ = write!(
                    body,
                    "<p class=\"missing\">Not part of this run (no <code>{}</code> table).</p>",
                    esc(&t)
                );
            }
            Err(SectionError::Column(e)) => {
                let _ = write!(
                    body,
                    "<p class=\"missing\">Cannot draw this section: {}.</p>",
                    esc(&e.to_string())
                );
            }
        }
        body.push_str("</section>");
    }
    nav.push_str("</nav>");
    let mut head = format!("<h1>webtraction report: {}</h1>", esc(&r.title));
    head.push_str(&status(r));
    let mut facts: Vec<(String, String)> = Vec::new();
    if let Some(t) = r.tables.first() {
        for (k, label) in [
            ("webtraction.version", "program version"),
            ("pipeline.file", "pipeline file"),
            ("pipeline.sha256", "pipeline SHA-256"),
        ] {
            if let Some(v) = t.get_meta(k) {
                facts.push((label.into(), v.into()));
            }
        }
        let inputs = r
            .tables
            .iter()
            .filter_map(|t| t.get_meta("inputs.sha256"))
            .filter_map(|j| serde_json::from_str::<BTreeMap<String, String>>(j).ok())
            .map(|m| m.len())
            .max()
            .unwrap_or(0);
        facts.push(("input files".into(), inputs.to_string()));
    }
    facts.extend(r.facts.iter().cloned());
    let rows: Vec<Vec<String>> = facts.into_iter().map(|(k, v)| vec![k, v]).collect();
    head.push_str(
        &html_table(&[], &rows)
            .replace("<table><thead><tr></tr></thead>", "<table class=\"facts\">"),
    );
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>webtraction report: {}</title><style>{CSS}</style></head><body>{head}{nav}{body}</body></html>\n",
        esc(&r.title)
    )
}

/// The status line under the heading: webs fitted, rejected files, failed solves.
fn status(r: &RunResults) -> String {
    let mut s = String::from("<div class=\"status\">");
    if let Some(t) = r.table("contact_fits") {
        let _ = write!(s, "<div>{} web(s) fitted</div>", t.rows());
        let failed: i64 = t
            .i64s("failed_solves")
            .map_or(0, |v| v.iter().flatten().sum());
        let cls = if failed > 0 { " class=\"bad\"" } else { "" };
        let _ = write!(s, "<div{cls}>{failed} failed solve(s) in the fits</div>");
    }
    if let Some(t) = r.table("rejects") {
        let sev = t.strs("severity").map(|v| v.to_vec()).unwrap_or_default();
        let errors = sev.iter().filter(|x| x.as_deref() == Some("error")).count();
        let cls = if errors > 0 { " class=\"bad\"" } else { "" };
        let _ = write!(
            s,
            "<div{cls}>{errors} rejected file(s), {} warning(s)</div>",
            sev.len() - errors
        );
    }
    s.push_str("</div>");
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::measure::Measurements;
    use crate::output::provenance::Provenance;

    #[test]
    fn an_ingest_only_run_renders_with_the_missing_sections_named() {
        let tables = crate::tables::measurement_tables(
            &Measurements::default(),
            &Provenance::without_pipeline(),
        )
        .unwrap();
        let html = render(&RunResults::new("ingest", tables));
        assert!(html.contains("Not part of this run (no <code>fit_error_surface</code> table)"));
        assert!(html.contains("Not part of this run (no <code>web_profiles</code> table)"));
        // The rejects section is drawn from its (empty) table.
        assert!(html.contains("<b>0</b> file(s) rejected"));
        assert!(!html.contains("Cannot draw"));
    }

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
