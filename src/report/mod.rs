//! The run report: `report.html`, one self-contained page (inline SVG and CSS, no
//! scripts, no network), and `docs/validation.md` (module [`validation`]).
//!
//! Both are pure functions of a run's tables ([`RunResults`]): the report shows what
//! the published tables hold, so a run that reuses rows of an earlier generation
//! renders the same way as a full one. Sections whose tables are absent (an ingest-only
//! run, no diagnosis stage) say so instead of failing. The diagnosis section renders the
//! `diagnosis` and `residuals` tables when the run has them.
//!
//! This file holds the page ([`render`]: the heading, the status line, the section frame
//! and the CSS) and the helpers the sections share; each section is a module of its own:
//! `profiles` (Fig. 2), `fit_contours` (Fig. 4), `loss` (Fig. 10), `mu` (Fig. 11),
//! `paper_tables` (Tables 3–5), `diagnosis` (with `misfit` and `next`) and `problems`
//! (rejected inputs, failed solves).

pub mod contour;
mod diagnosis;
mod fit_contours;
mod loss;
mod misfit;
mod mu;
mod next;
mod paper_tables;
mod problems;
mod profiles;
pub mod svg;
pub mod validation;

use std::collections::BTreeMap;
use std::fmt::Write;

use crate::output::parquet::{OutputError, Table};
use crate::output::schema::natural_cmp;
use svg::{Marker, Style};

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

/// The tester's stated 95 % on μd from the run's configuration (0.01 when absent).
fn measurement_ci95(r: &RunResults) -> f64 {
    r.tables
        .iter()
        .find_map(|t| t.get_meta("pipeline.config"))
        .and_then(|c| serde_json::from_str::<serde_json::Value>(c).ok())
        .and_then(|v| v["fit"]["measurement_ci95"].as_f64())
        .unwrap_or(0.01)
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
            profiles::profiles_section,
        ),
        (
            "contours",
            "Fit error contours (Fig. 4)",
            fit_contours::contours_section,
        ),
        (
            "loss",
            "Speed at 50 % traction loss (Fig. 10)",
            loss::loss_section,
        ),
        ("mu", "Traction against speed (Fig. 11)", mu::mu_section),
        ("tables", "Tables 3–5", paper_tables::tables_section),
        ("diagnosis", "Diagnosis", diagnosis::diagnosis_section),
        ("rejects", "Rejected inputs", problems::rejects_section),
        ("failures", "Failed solves", problems::failures_section),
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
}
