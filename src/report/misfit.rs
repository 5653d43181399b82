//! What the model gets wrong, in pictures and words: per web, the measured μd with the
//! baseline's fit and the named extension's (the `residuals` table's predictions at the
//! test points, a line through them: the report solves nothing), the dataset row of
//! `diagnosis` as prose (which cause, its held-out gain, what it could not be told from,
//! what to measure next) and the candidates at the dataset scope (`diagnosis_candidates`).

use std::fmt::Write;

use super::svg::{fmt_num, Axis, Marker, Plot, Scale, Style};
use super::{esc, html_table, legend_html, strs, PALETTE};
use crate::diagnose::rows::{detection_bounds, detection_words, Detectable};
use crate::output::parquet::{OutputError, Table};
use crate::output::schema::natural_cmp;
use crate::stats::Z95;

/// One model's μ at a point (None: not predicted there).
type Reading = fn(&Point) -> Option<f64>;

const BASE: &str = PALETTE[0];
const EXT: &str = PALETTE[2];

/// One test point of the `residuals` table.
struct Point {
    web: String,
    speed: f64,
    /// Exit-tension set point (N/m): the curves join points of one set point.
    tension: f64,
    mu_d: f64,
    se: f64,
    base: Option<f64>,
    ext: Option<f64>,
    /// The extension `ext` is (None: neither the web's row nor the dataset's names one).
    ext_id: Option<String>,
}

/// The test points, and the extensions whose predictions they carry, sorted (each web's
/// own row's, else the dataset row's; empty when no row names a cause, or the table
/// predates the extension columns).
fn points(t: &Table) -> Result<(Vec<Point>, Vec<String>), OutputError> {
    let (w, v) = (strs(t, "web_id")?, t.f64s("speed_m_per_s")?);
    let (m, se, b) = (t.f64s("mu_d")?, t.f64s("se")?, t.f64s("mu_baseline")?);
    let te = t.f64s("exit_tension_setpoint_N_per_m").ok();
    let ext = t.f64s("mu_extension").ok();
    let ids = t.strs("extension").ok();
    let pts: Vec<Point> = (0..w.len())
        .filter_map(|k| {
            Some(Point {
                web: w[k].clone(),
                speed: v[k]?,
                tension: te.and_then(|t| t[k]).unwrap_or(0.0),
                mu_d: m[k]?,
                se: se[k]?,
                base: b[k],
                ext: ext.and_then(|e| e[k]),
                ext_id: ids.and_then(|i| i[k].clone()),
            })
        })
        .collect();
    let mut named: Vec<String> = pts.iter().filter_map(|p| p.ext_id.clone()).collect();
    named.sort();
    named.dedup();
    Ok((pts, named))
}

/// A model's values at the test points as lines in speed order, one per set point.
fn lines(pts: &[&Point], f: fn(&Point) -> Option<f64>) -> Vec<Vec<(f64, f64)>> {
    let mut sets: Vec<f64> = pts.iter().map(|p| p.tension).collect();
    sets.sort_by(f64::total_cmp);
    sets.dedup();
    sets.iter()
        .map(|te| {
            let mut l: Vec<(f64, f64)> = pts
                .iter()
                .filter(|p| p.tension == *te)
                .filter_map(|p| Some((p.speed, f(p)?)))
                .collect();
            l.sort_by(|a, b| a.0.total_cmp(&b.0));
            l
        })
        .collect()
}

/// One web's panel: measured μd ± 1.96 se, the baseline and (when named) the extension.
fn panel(web: &str, title: &str, pts: &[&Point]) -> String {
    let xa = Axis::fit("speed (m/s)", Scale::Log, pts.iter().map(|p| p.speed), 0.08);
    let ys = pts.iter().flat_map(|p| {
        [
            Some(p.mu_d - Z95 * p.se),
            Some(p.mu_d + Z95 * p.se),
            p.base,
            p.ext,
        ]
    });
    let ya = Axis::fit("μ", Scale::Linear, ys.flatten(), 0.08);
    let mut p = Plot::new(&format!("misfit-{web}"), title, 330.0, 240.0, xa, ya);
    let models: [(Reading, &str, Marker); 2] = [
        (|p| p.base, BASE, Marker::Square),
        (|p| p.ext, EXT, Marker::Diamond),
    ];
    for (f, color, m) in models {
        for l in lines(pts, f) {
            p.line(l.clone(), Style::solid(color, 1.6))
                .points(l, m, color, 3.0);
        }
    }
    let bars = pts
        .iter()
        .map(|q| (q.speed, q.mu_d, q.mu_d - Z95 * q.se, q.mu_d + Z95 * q.se))
        .collect();
    let dots = pts.iter().map(|q| (q.speed, q.mu_d)).collect();
    p.error_bars(bars, Style::solid("#000", 1.0))
        .points(dots, Marker::Circle, "#000", 3.2);
    p.render()
}

/// Per web: the panel of the measured points and the models' predictions, titled with
/// the web's own diagnosis (`diagnosis` rows by scope).
pub(super) fn panels(res: &Table, diag: &Table) -> Result<String, OutputError> {
    let (pts, ext) = points(res)?;
    let (scope, cause) = (strs(diag, "scope")?, strs(diag, "cause")?);
    let mut webs: Vec<&str> = pts.iter().map(|p| p.web.as_str()).collect();
    webs.sort_by(|a, b| natural_cmp(a, b));
    webs.dedup();
    let mut leg = vec![
        (
            "measured μd ± 95 % (1.96 se)".to_string(),
            Style::solid("#000", 1.0),
            Some(Marker::Circle),
        ),
        (
            "baseline at its fit".to_string(),
            Style::solid(BASE, 1.6),
            Some(Marker::Square),
        ),
    ];
    match ext.as_slice() {
        [] => {}
        [e] => leg.push((
            format!("{e} at its fit"),
            Style::solid(EXT, 1.6),
            Some(Marker::Diamond),
        )),
        _ => leg.push((
            "the extension named in the panel's title at its fit".to_string(),
            Style::solid(EXT, 1.6),
            Some(Marker::Diamond),
        )),
    }
    let mut s = String::from("<p>Per web, the measured μ<sub>d</sub> (<code>residuals.mu_d</code>) with 95 % bars from each point's standard error (<code>se</code>), and the models at their fits evaluated at the test points (<code>mu_baseline</code>, <code>mu_extension</code>), joined per exit-tension set point. Each panel's title gives the web's own diagnosis and the extension drawn: the web's own cause (when ambiguous, the first it cannot be told from), else the dataset's.</p>");
    s.push_str(&legend_html(&leg));
    s.push_str("<div class=\"grid\">");
    for w in webs {
        let mine: Vec<&Point> = pts.iter().filter(|p| p.web == w).collect();
        let own = (0..scope.len()).find(|&k| scope[k] == w);
        let drawn = mine.iter().find_map(|p| p.ext_id.as_deref());
        let title = own.map_or(w.to_string(), |k| {
            let shown = match drawn {
                Some(e) if e != cause[k] => format!("; drawn: {e}"),
                _ => String::new(),
            };
            format!("{w}: {}{}{shown}", cause[k], short_parameters(diag, k))
        });
        s.push_str(&panel(w, &title, &mine));
    }
    s.push_str("</div>");
    Ok(s)
}

/// A cell: a number with 4 significant digits, or — for a null.
fn cell(v: Option<f64>) -> String {
    v.map_or("—".into(), fmt_num)
}

/// The dataset-scope rows of `diagnosis_candidates`, by column.
struct Candidates<'a> {
    t: &'a Table,
    rows: Vec<usize>,
}

impl<'a> Candidates<'a> {
    fn new(t: &'a Table) -> Result<Self, OutputError> {
        let scope = strs(t, "scope")?;
        let rows = (0..scope.len())
            .filter(|&k| scope[k] == "dataset")
            .collect();
        Ok(Self { t, rows })
    }

    /// What each candidate the design tested but the rule did not name would have needed
    /// to be detected (90 % power), and what the design cannot see.
    fn detectable(&self, named: &[String]) -> Result<String, OutputError> {
        let t = self.t;
        let (id, role) = (strs(t, "candidate")?, strs(t, "role")?);
        let (test, lam) = (t.bools("testable")?, t.f64s("lambda_max")?);
        let (above, below, of, unit) = (
            t.f64s("detectable_strength")?,
            t.f64s("detectable_strength_below")?,
            strs(t, "detectable_strength_of")?,
            strs(t, "detectable_unit")?,
        );
        let (mut seen, mut blind) = (Vec::new(), Vec::new());
        for &k in &self.rows {
            if role[k] != "cause" || named.contains(&id[k]) {
                continue;
            }
            if test[k] == Some(true) {
                let d = Detectable {
                    above: above[k],
                    below: below[k],
                };
                seen.push(detection_words(&id[k], &of[k], &unit[k], d, fmt_num));
            } else {
                blind.push(format!("{} (λ ≤ {})", id[k], cell(lam[k])));
            }
        }
        let mut s = Vec::new();
        if !seen.is_empty() {
            s.push(format!(
                "This design detects, with 90 % power, {}",
                seen.join("; ")
            ));
        }
        if !blind.is_empty() {
            s.push(format!(
                "It cannot see {} (power below ½ even at the strongest allowed value)",
                blind.join(", ")
            ));
        }
        Ok(s.join(". "))
    }

    /// The separation p of each rival from the named cause (where it was tested).
    fn separations(&self) -> Result<Vec<(String, f64)>, OutputError> {
        let (id, p) = (strs(self.t, "candidate")?, self.t.f64s("separation_p")?);
        Ok(self
            .rows
            .iter()
            .filter_map(|&k| Some((id[k].clone(), p[k]?)))
            .collect())
    }

    /// The table of the dataset-scope candidates.
    fn html(&self) -> Result<String, OutputError> {
        let t = self.t;
        let (id, role) = (strs(t, "candidate")?, strs(t, "role")?);
        let (test, named) = (t.bools("testable")?, t.bools("named")?);
        let f = |c: &str| t.f64s(c);
        let (lam, stat, p, cv, gain, fit_p, sep, det) = (
            f("lambda_max")?,
            f("statistic")?,
            f("p_adjusted")?,
            f("cv_rmse")?,
            f("gain_pct")?,
            f("fit_p")?,
            f("separation_p")?,
            f("detectable_strength")?,
        );
        let below = f("detectable_strength_below")?;
        let (of, unit) = (
            strs(t, "detectable_strength_of")?,
            strs(t, "detectable_unit")?,
        );
        let yes = |b: Option<bool>| if b == Some(true) { "yes" } else { "no" }.to_string();
        let rows: Vec<Vec<String>> = self
            .rows
            .iter()
            .map(|&k| {
                vec![
                    id[k].clone(),
                    role[k].clone(),
                    yes(test[k]),
                    cell(lam[k]),
                    fmt_num(stat[k].unwrap_or(0.0)),
                    cell(p[k]),
                    cell(cv[k]),
                    gain[k].map_or("—".into(), |g| format!("{g:+.1}")),
                    cell(fit_p[k]),
                    yes(named[k]),
                    cell(sep[k]),
                    detection_bounds(
                        &of[k],
                        &unit[k],
                        Detectable {
                            above: det[k],
                            below: below[k],
                        },
                        fmt_num,
                    )
                    .unwrap_or_else(|| "—".into()),
                ]
            })
            .collect();
        Ok(html_table(
            &[
                "candidate",
                "role",
                "testable",
                "λ_max",
                "Δχ²/s²",
                "p adjusted",
                "held-out RMSE",
                "gain %",
                "fit p",
                "named",
                "separation p",
                "detectable (90 % power)",
            ],
            &rows,
        ))
    }
}

/// The first row's value of a float column of `t` (None: null or no such column).
fn first(t: &Table, c: &str) -> Option<f64> {
    t.f64s(c).ok().and_then(|v| v.first().copied().flatten())
}

/// The fitted parameters of the `parameters` records of row 0, in words.
fn parameters(diag: &Table) -> String {
    let Some(serde_json::Value::Array(ps)) = diag.column("parameters").map(|c| c.data.json(0))
    else {
        return String::new();
    };
    let end = |v: &serde_json::Value| v.as_f64().map_or("open".into(), fmt_num);
    ps.iter()
        .map(|p| {
            let unit = p["unit"]
                .as_str()
                .filter(|u| !u.is_empty() && *u != "1")
                .map_or(String::new(), |u| format!(" {u}"));
            let note = if p["determined"] == serde_json::Value::Bool(true) {
                ""
            } else {
                ", not determined by these data (on a bound of its range or its interval open)"
            };
            let kind = p["interval"]
                .as_str()
                .map_or(String::new(), |k| format!("{k} "));
            format!(
                "{} = {}{unit} (95 % {kind}interval {} to {}{note})",
                p["name"].as_str().unwrap_or("?"),
                p["value"].as_f64().map_or("—".into(), fmt_num),
                end(&p["ci95_low"]),
                end(&p["ci95_high"]),
            )
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// The fitted parameters of row `k` in a few words for a panel title: " (n = 2, not
/// determined)" when its estimate sits on a bound or its interval is open; empty when the
/// row has none.
fn short_parameters(diag: &Table, k: usize) -> String {
    let Some(serde_json::Value::Array(ps)) = diag.column("parameters").map(|c| c.data.json(k))
    else {
        return String::new();
    };
    let words: Vec<String> = ps
        .iter()
        .filter_map(|p| {
            let v = p["value"].as_f64()?;
            let undetermined = p["determined"] != serde_json::Value::Bool(true);
            Some(format!(
                "{} = {}{}",
                p["name"].as_str().unwrap_or("?"),
                fmt_num(v),
                if undetermined { ", not determined" } else { "" }
            ))
        })
        .collect();
    if words.is_empty() {
        String::new()
    } else {
        format!(" ({})", words.join("; "))
    }
}

/// How much the named entry gains out of sample, in words.
fn held_out(diag: &Table, who: &str) -> String {
    match (first(diag, "baseline_cv_rmse"), first(diag, "extended_cv_rmse"), first(diag, "gain_pct")) {
        (Some(b), Some(e), Some(g)) => format!(
            "Out of sample (each point predicted by fits made without it) the RMSE of μ<sub>d</sub> goes from {} with the baseline to {} with {who}: <b>{} % {}</b>.",
            fmt_num(b),
            fmt_num(e),
            fmt_num(g.abs()),
            if g >= 0.0 { "lower" } else { "higher" }
        ),
        _ => "No held-out prediction of both models is available.".into(),
    }
}

/// The dataset row of `diagnosis` (its first row) in words, with the dataset-scope rows
/// of `diagnosis_candidates` for what was told apart and what could have been detected.
pub(super) fn prose(diag: &Table, cands: Option<&Table>) -> Result<String, OutputError> {
    let cause = strs(diag, "cause")?.first().cloned().unwrap_or_default();
    let conf: Vec<String> = diag
        .str_lists("confounded_with")
        .ok()
        .and_then(|v| v.first().cloned().flatten())
        .unwrap_or_default();
    let evidence = strs(diag, "evidence")
        .ok()
        .and_then(|v| v.first().cloned())
        .unwrap_or_default();
    let cands = cands.map(Candidates::new).transpose()?;
    let test = match (first(diag, "statistic"), first(diag, "p_adjusted")) {
        (Some(s), Some(p)) => format!(
            " {}: Δχ²/s² = {}, family-wise adjusted p = {}.",
            if matches!(cause.as_str(), "none" | "unexplained") {
                "The strongest candidate's test"
            } else {
                "The test"
            },
            fmt_num(s),
            fmt_num(p)
        ),
        _ => String::new(),
    };
    let named: Vec<String> = match cause.as_str() {
        "ambiguous" => conf.clone(),
        "none" | "unexplained" => Vec::new(),
        c => vec![c.to_string()],
    };
    let detect = match &cands {
        Some(c) => c.detectable(&named)?,
        None => String::new(),
    };
    let mut s = format!(
        "<div class=\"verdict\"><p><b>Dataset: {}.</b> ",
        esc(&cause)
    );
    match cause.as_str() {
        "none" => {
            let _ = write!(s, "The baseline (the 1999 model, α and β fitted per web) fits within the tester's stated noise and no catalogue entry beats it; the panels show the baseline, and beside it a web's own named cause where its row names one.{test}</p><p><b>What the design could have detected.</b> {}. So <code>none</code> means nothing above these strengths.</p>", esc(&detect));
        }
        "unexplained" => {
            let cov = strs(diag, "covariate")
                .ok()
                .and_then(|v| v.first().cloned())
                .filter(|c| !c.is_empty());
            let follows = cov
                .as_ref()
                .map_or(String::new(), |c| format!(", following <b>{}</b>", esc(c)));
            let _ = write!(s, "The baseline's residuals have structure beyond the tester's noise{follows}, and no catalogue entry explains it at the dataset scope; the panels show the baseline, and beside it a web's own named cause where its row names one.{test}</p><p><b>What to measure next.</b> {}: the cause lies outside the catalogue or short of these strengths.", esc(&detect));
            if let Some(c) = cov {
                let _ = write!(s, " Tests that vary {} on purpose, with everything else held, would show what it does.", esc(&c.replace('_', " ")));
            }
            s.push_str("</p>");
        }
        _ => {
            let shown = named.first().cloned().unwrap_or_default();
            if cause == "ambiguous" {
                let _ = write!(s, "<b>{}</b> explain the misfit equally well: this design could not separate them (<code>confounded_with</code>). The panels show {}, the best of them. ", esc(&conf.join(", ")), esc(&shown));
            } else {
                let _ = write!(s, "The baseline (the 1999 model, α and β fitted per web) misses what <b>{}</b> explains. ", esc(&shown));
            }
            s.push_str(&held_out(diag, &esc(&shown)));
            let ps = parameters(diag);
            if !ps.is_empty() {
                let _ = write!(
                    s,
                    " Its parameter{}: {}.",
                    if ps.contains("; ") { "s" } else { "" },
                    esc(&ps)
                );
            }
            s.push_str(&test);
            let apart: Vec<String> = match &cands {
                Some(c) => c
                    .separations()?
                    .into_iter()
                    .filter(|(id, _)| !conf.contains(id))
                    .map(|(id, p)| {
                        use crate::diagnose::evidence::{simulated_p_relation, SEPARATION_DRAWS};
                        let rel = simulated_p_relation(p, SEPARATION_DRAWS);
                        format!("{id} (separation p {rel} {})", fmt_num(p))
                    })
                    .collect(),
                None => Vec::new(),
            };
            if !apart.is_empty() {
                let _ = write!(s, " Told apart from {}.", esc(&apart.join(", ")));
            }
            s.push_str("</p><p><b>What to measure next.</b> ");
            if cause == "ambiguous" {
                let at = evidence.find("they differ most at").map(|i| &evidence[i..]);
                let _ = write!(
                    s,
                    "Test points that separate {}: {}. ",
                    esc(&conf.join(" from ")),
                    esc(at.unwrap_or("points beyond this design's speeds and tensions"))
                );
            }
            if detect.is_empty() {
                s.push_str("</p>");
            } else {
                let _ = write!(s, "Of the entries not named: {}.</p>", esc(&detect));
            }
        }
    }
    s.push_str("</div>");
    Ok(s)
}

/// The candidates at the dataset scope (`diagnosis_candidates`).
pub(super) fn candidates(cands: &Table) -> Result<String, OutputError> {
    let mut s = String::from("<p>Candidates at the dataset scope (<code>diagnosis_candidates</code>, which also holds every web's rows): λ_max is the largest noncentrality the design reaches over the entry's allowed range, the gain is out of sample, and the last column the strengths this design detects with 90 % power (every one beyond the bounds shown).</p>");
    s.push_str(&Candidates::new(cands)?.html()?);
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::parquet::Column;

    fn strings(v: &[&str]) -> Vec<Option<String>> {
        v.iter().map(|s| Some(s.to_string())).collect()
    }

    /// A dataset row of `none`: the panel draws the measured points and the baseline only,
    /// and the prose gives the strengths the design would have detected.
    #[test]
    fn nothing_named_shows_the_baseline_and_what_could_have_been_detected() {
        let mut diag = Table::new("diagnosis");
        diag.push(Column::str("scope", "", strings(&["dataset", "web1"])))
            .push(Column::str("cause", "", strings(&["none", "none"])));
        let mut res = Table::new("residuals");
        res.push(Column::str("web_id", "", strings(&["web1"; 3])))
            .push(Column::f64("speed_m_per_s", "m/s", "", vec![0.2, 0.5, 1.0]))
            .push(Column::f64("mu_d", "1", "", vec![0.2, 0.12, 0.05]))
            .push(Column::f64("se", "1", "", vec![0.005; 3]))
            .push(Column::f64(
                "mu_baseline",
                "1",
                "",
                vec![0.198, 0.123, 0.049],
            ))
            .push(Column::str("extension", "", vec![None; 3]))
            .push(Column::f64("mu_extension", "1", "", vec![f64::NAN; 3]));
        let mut c = Table::new("diagnosis_candidates");
        c.push(Column::str(
            "scope",
            "",
            strings(&["dataset", "dataset", "web1", "dataset"]),
        ))
        .push(Column::str(
            "candidate",
            "",
            strings(&["side-leakage", "permeability", "side-leakage", "contact-gt"]),
        ))
        .push(Column::str("role", "", strings(&["cause"; 4])))
        .push(Column::bool("testable", "", vec![true, false, true, true]))
        .push(Column::f64(
            "lambda_max",
            "1",
            "",
            vec![40.0, 0.3, 12.0, 25.0],
        ))
        .push(Column::f64(
            "detectable_strength",
            "1",
            "",
            vec![0.5, f64::NAN, 0.9, 3.67e-6],
        ))
        // Contact-gt's band: detected at σ ≤ 0.97 µm or ≥ 3.67 µm, not between.
        .push(Column::f64(
            "detectable_strength_below",
            "1",
            "",
            vec![f64::NAN, f64::NAN, f64::NAN, 0.97e-6],
        ))
        .push(Column::str(
            "detectable_strength_of",
            "",
            strings(&[
                "fraction of the modelled effect",
                "k",
                "fraction of the modelled effect",
                "sigma",
            ]),
        ))
        .push(Column::str(
            "detectable_unit",
            "",
            strings(&["1", "m^2", "1", "m"]),
        ));
        let html = panels(&res, &diag).unwrap();
        // The panel, after the legend's swatches.
        let svg = &html[html
            .find("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"330\"")
            .unwrap()..];
        assert_eq!(svg.matches("<circle").count(), 3, "measured");
        assert_eq!(
            svg.matches(&format!("fill=\"{BASE}\" stroke=\"#fff\""))
                .count(),
            3,
            "baseline"
        );
        assert!(!svg.contains(EXT), "no extension drawn");
        assert!(svg.contains("web1: none"));
        let p = prose(&diag, Some(&c)).unwrap();
        assert!(
            p.contains("side-leakage at 0.5× its modelled effect"),
            "{p}"
        );
        assert!(p.contains("cannot see permeability (λ ≤ 0.3)"), "{p}");
        // A band reads as both its sides, the lower first.
        assert!(
            p.contains("contact-gt at sigma ≤ 9.7e-7 or ≥ 3.7e-6 m"),
            "{p}"
        );
        assert!(
            p.contains("<code>none</code> means nothing above these strengths"),
            "{p}"
        );
    }
}
