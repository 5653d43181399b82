//! The `next_tests` table read once, for the report page and for `docs/validation.md`:
//! the proposed points, the hypotheses they separate and each pair's noncentrality λ now
//! and with the points.

use std::fmt::Write;

use super::svg::fmt_num;
use super::{esc, html_table};
use crate::diagnose::design::at_scope;
use crate::output::parquet::Table;

/// One proposed point, in the order chosen.
pub(super) struct NextPoint {
    order: String,
    web: String,
    speed: Option<f64>,
    tension: Option<f64>,
    width: Option<f64>,
    truth: String,
    rival: String,
    at: String,
    min_lambda_after: Option<f64>,
    replicate: Option<i64>,
    tested_points: Option<i64>,
    beyond_tested: Option<bool>,
}

/// One ordered pair (truth, rival refitted) of the hypotheses.
pub(super) struct NextPair {
    truth: String,
    rival: String,
    scope: String,
    lambda_now: Option<f64>,
    power_now: Option<f64>,
    lambda_after: Option<f64>,
    power_after: Option<f64>,
}

/// The proposal: `basis` is None when none was made (`[diagnose] next_tests = 0`).
pub(super) struct NextTests {
    basis: Option<String>,
    /// Feasible exit tensions and speeds, each "lo–hi", with where the range came from.
    tensions: (String, String),
    speeds: (String, String),
    points: Vec<NextPoint>,
    pairs: Vec<NextPair>,
}

/// `x` with `d` decimals, "–" when absent.
fn fixed(x: Option<f64>, d: usize) -> String {
    x.map_or("–".into(), |x| format!("{x:.d$}"))
}

impl NextTests {
    pub(super) fn read(t: &Table) -> Self {
        let meta = |k: &str| t.get_meta(k).map(str::to_string);
        let json = |k: &str| -> serde_json::Value {
            meta(k)
                .and_then(|v| serde_json::from_str(&v).ok())
                .unwrap_or_default()
        };
        let feasible = json("next_tests.feasible");
        let range = |k: &str| {
            feasible[k]
                .as_array()
                .map(|a| {
                    a.iter()
                        .filter_map(|x| x.as_f64())
                        .map(|x| format!("{x:.3}"))
                        .collect::<Vec<_>>()
                        .join("–")
                })
                .unwrap_or_default()
        };
        let source = |k: &str| feasible[k].as_str().unwrap_or("").to_string();
        let col = |name: &str, k: usize| {
            t.columns
                .iter()
                .find(|c| c.name == name)
                .map(|c| c.data.json(k))
                .unwrap_or_default()
        };
        let text = |name: &str, k: usize| col(name, k).as_str().unwrap_or("").to_string();
        let points = (0..t.rows())
            .map(|k| NextPoint {
                order: col("order", k).to_string(),
                web: text("web_id", k),
                speed: col("speed_m_per_s", k).as_f64(),
                tension: col("exit_tension_N_per_m", k).as_f64(),
                width: col("web_width_m", k).as_f64(),
                truth: text("separates_truth", k),
                rival: text("separates_rival", k),
                at: text("separates_at", k),
                min_lambda_after: col("min_lambda_after", k).as_f64(),
                replicate: col("replicate", k).as_i64(),
                tested_points: col("tested_points", k).as_i64(),
                beyond_tested: col("beyond_tested", k).as_bool(),
            })
            .collect();
        let pairs = match json("next_tests.pairs") {
            serde_json::Value::Array(ps) => ps
                .iter()
                .map(|p| NextPair {
                    truth: p["truth"].as_str().unwrap_or("").to_string(),
                    rival: p["rival"].as_str().unwrap_or("").to_string(),
                    scope: p["scope"].as_str().unwrap_or("dataset").to_string(),
                    lambda_now: p["lambda_now"].as_f64(),
                    power_now: p["power_now"].as_f64(),
                    lambda_after: p["lambda_after"].as_f64(),
                    power_after: p["power_after"].as_f64(),
                })
                .collect(),
            _ => Vec::new(),
        };
        Self {
            basis: meta("next_tests.basis"),
            tensions: (range("exit_tension_N_per_m"), source("exit_tension_source")),
            speeds: (range("speed_m_per_s"), source("speed_source")),
            points,
            pairs,
        }
    }

    /// The sentence that says what is proposed and how it was chosen.
    fn lead(&self, basis: &str) -> String {
        format!(
            "What to measure next to tell apart what the diagnosis leaves standing (the `next_tests` \
             table; `webtraction design` on the same dataset, with this run's pipeline file as its \
             `--config`, prints the same and writes it as a CSV for the tester). \
             Hypotheses {basis}. The points are chosen from exit tensions {} N/m ({}) and speeds \
             {} m/s ({}), one at a time, each raising most the smallest noncentrality λ between \
             two hypotheses (the part of one's prediction a refit of the other cannot absorb; \
             T-optimality).",
            self.tensions.0, self.tensions.1, self.speeds.0, self.speeds.1,
        )
    }

    fn point_cells(p: &NextPoint) -> Vec<String> {
        vec![
            p.order.clone(),
            p.web.clone(),
            p.speed.map_or("–".into(), fmt_num),
            p.tension.map_or("–".into(), fmt_num),
            fixed(p.width, 3),
            format!("{} vs {}{}", p.truth, p.rival, at_scope(&p.at)),
            fixed(p.min_lambda_after, 1),
            p.replicate.map_or("–".into(), |r| r.to_string()),
            p.tested_points.map_or("–".into(), |r| r.to_string()),
            match p.beyond_tested {
                Some(true) => "yes: check the tester holds it".into(),
                Some(false) => "no".into(),
                None => "–".into(),
            },
        ]
    }

    fn pair_cells(p: &NextPair) -> Vec<String> {
        vec![
            p.truth.clone(),
            p.rival.clone(),
            p.scope.clone(),
            fixed(p.lambda_now, 2),
            fixed(p.power_now, 2),
            fixed(p.lambda_after, 2),
            fixed(p.power_after, 2),
        ]
    }

    const POINT_HEAD: [&'static str; 10] = [
        "order",
        "web",
        "speed (m/s)",
        "exit tension (N/m)",
        "width (m)",
        "separates (truth vs rival)",
        "smallest λ after",
        "repeat",
        "tested already",
        "beyond the tested range",
    ];
    const PAIR_HEAD: [&'static str; 7] = [
        "truth",
        "rival refitted",
        "at",
        "λ now",
        "power now",
        "λ after",
        "power after",
    ];
    const PAIRS_LEAD: &'static str = "Each ordered pair now and with these points (λ; the power of the most powerful test at the diagnosis level):";

    /// The section of `docs/validation.md` (after its heading).
    pub(super) fn markdown(&self) -> String {
        let Some(basis) = &self.basis else {
            return "No test points were proposed (`[diagnose] next_tests = 0`).\n".into();
        };
        let row = |cells: Vec<String>| format!("| {} |\n", cells.join(" | "));
        let rule = |n: usize| format!("|{}\n", "---|".repeat(n));
        let mut s = format!("{}\n\n", self.lead(basis));
        s.push_str(&row(Self::POINT_HEAD.map(String::from).to_vec()));
        s.push_str(&rule(Self::POINT_HEAD.len()));
        for p in &self.points {
            s.push_str(&row(Self::point_cells(p)));
        }
        let _ = write!(s, "\n{}\n\n", Self::PAIRS_LEAD);
        s.push_str(&row(Self::PAIR_HEAD.map(String::from).to_vec()));
        s.push_str(&rule(Self::PAIR_HEAD.len()));
        for p in &self.pairs {
            s.push_str(&row(Self::pair_cells(p)));
        }
        s
    }

    /// The block of the report's diagnosis section.
    pub(super) fn html(&self) -> String {
        let Some(basis) = &self.basis else {
            return "<p class=\"note\">No test points were proposed (<code>[diagnose] next_tests = 0</code>).</p>".into();
        };
        let lead = esc(&self.lead(basis));
        // The markdown's code spans, as HTML.
        let lead = lead
            .replace("`next_tests`", "<code>next_tests</code>")
            .replace("`webtraction design`", "<code>webtraction design</code>");
        let mut s = format!("<h3>The next tests</h3><p>{lead}</p>");
        let points: Vec<Vec<String>> = self.points.iter().map(Self::point_cells).collect();
        s.push_str(&html_table(&Self::POINT_HEAD, &points));
        let _ = write!(s, "<p>{}</p>", esc(Self::PAIRS_LEAD));
        let pairs: Vec<Vec<String>> = self.pairs.iter().map(Self::pair_cells).collect();
        s.push_str(&html_table(&Self::PAIR_HEAD, &pairs));
        s
    }
}
