//! The next test to run (`webtraction design`): the test points, within the tester's
//! feasible range, that best separate the hypotheses a diagnosis leaves standing.
//!
//! **Hypotheses.** From the dataset row of the diagnosis: the baseline, the named cause
//! and what it is confounded with; for `ambiguous`, the baseline and every confounded
//! explanation; with no cause named (`none`, `unexplained`), the baseline and the two
//! testable candidates with the largest statistic (those the data lean to most). And for
//! each web whose own row is `ambiguous`, the explanations it could not tell apart, their
//! pairs taken at that web alone (λ over its rows; on the paper's data the dataset row is
//! `unexplained` while web4 cannot tell friction-load from permeability and web5–7
//! contact-gt from free-mu0 and a third: the points go there). Each hypothesis is taken
//! at its fit to the dataset as it stands (the diagnosis's full fits; the rival
//! `free-mu0`, which the diagnosis only probes, is fitted here).
//!
//! **Criterion (T-optimality, Atkinson & Fedorov 1975).** For an ordered pair (truth a,
//! rival b) and a set S of test points, λ_ab(S) = ‖(I − P_J) r‖², r = (μ_a − μ_b)/se at
//! the dataset's points and S, J = ∂μ_b/∂θ_b/se the rival's Jacobian in its free
//! parameters (those on a bound held), all at the current fits: the part of a's prediction
//! that a refit of b cannot absorb, the noncentrality of the most powerful test of b
//! against a (its power Φ(√λ − z₁₋ₐ)); for a pair taken at one web, r and J are that
//! web's rows (the rival's shared parameters free there too). The proposal maximises the
//! smallest λ over the ordered pairs, greedily, one point at a time (a point may be proposed more than once:
//! a replicate); each point's row says which pair was the hardest before it.
//!
//! **Feasible points.** Per web: exit-tension set points geometric over the tester's
//! range (default: the dataset's set points widened to ½ × the lowest and 2 × the
//! highest), speeds geometric over the range the dataset already ran (default), and each
//! slit width the dataset logged; the levels between a range's ends rounded to three
//! significant figures inside it (a value the lab can dial; the criterion is evaluated at
//! it). A proposed point outside the tensions or speeds of the points the diagnosis
//! fitted is flagged (`beyond_tested`, within 0.5 % as in [`same_condition`]): the default
//! tension range is an assumption about the tester, and the fits have not been tried
//! there. A new point's standard error is the median of its web's;
//! its temperature, humidity and pressure the median of its web's logs (they are ambient,
//! not set). A grid point where any hypothesis's solve fails is dropped and counted.
//!
//! The criterion is a linearisation at the current fits (exact for a rival linear in its
//! parameters); a proposal is to be tested by running it, which `synth dataset
//! --add-points` does on designed data.

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use super::data::{Point, WebData};
use super::evidence::{orthonormal_columns, phi, z_quantile};
use super::memo::Memo;
use super::models::{Baseline, Candidate, FreeMu0, Hypothesis, ParamSpec, WebEngine};
use super::select::{self, CandidateFit, FitLimits};
use super::{make_candidates, DiagnoseConfig, Diagnosis, Fits};
use crate::fit::study::StudyConfig;
use crate::measure::Conditions;
use crate::physics::Extension;
use crate::units::longest_first_mut;

/// What the lab asks for and the tester allows.
#[derive(Debug, Clone)]
pub struct DesignRequest {
    /// Test points to propose.
    pub points: usize,
    /// Exit-tension range of the tester (N/m; None: from the dataset, module doc).
    pub exit_tension_n_per_m: Option<[f64; 2]>,
    /// Speed range of the tester (m/s; None: the dataset's).
    pub speed_m_per_s: Option<[f64; 2]>,
    /// Grid levels over each range.
    pub tension_levels: usize,
    pub speed_levels: usize,
}

impl Default for DesignRequest {
    fn default() -> Self {
        Self {
            points: 6,
            exit_tension_n_per_m: None,
            speed_m_per_s: None,
            tension_levels: 5,
            speed_levels: 8,
        }
    }
}

/// The feasible range the proposal was chosen from.
#[derive(Debug, Clone, PartialEq)]
pub struct Feasible {
    pub exit_tension_n_per_m: [f64; 2],
    pub speed_m_per_s: [f64; 2],
    pub web_widths_m: Vec<f64>,
    /// Where each range came from.
    pub tension_source: &'static str,
    pub speed_source: &'static str,
    /// The exit-tension set points and speeds of the points the diagnosis fitted (lowest,
    /// highest).
    pub tested_exit_tension_n_per_m: [f64; 2],
    pub tested_speed_m_per_s: [f64; 2],
}

/// One proposed test point.
#[derive(Debug, Clone, PartialEq)]
pub struct ProposedPoint {
    /// 1, 2, …: the order of the greedy choice (the first separates most).
    pub order: usize,
    pub web_id: String,
    pub speed_m_per_s: f64,
    pub exit_tension_n_per_m: f64,
    pub web_width_m: f64,
    /// The pair hardest to separate before this point was added, and where: `dataset`
    /// or the web whose row could not tell them apart.
    pub target_truth: Hypothesis,
    pub target_rival: Hypothesis,
    pub target_scope: String,
    /// Smallest λ over the pairs with this point and the earlier ones added.
    pub min_lambda_after: f64,
    /// Its count so far in the proposal: 1 at the first proposal of this condition (web,
    /// slit width, exit tension, speed), 2 at its second, …
    pub replicate: usize,
    /// The dataset's test points at this condition already ([`same_condition`]).
    pub tested_points: usize,
    /// Its exit tension or speed lies outside those of the points the diagnosis fitted (by
    /// more than 0.5 %): the tester must be checked to hold it, and the fits have not been
    /// tried there.
    pub beyond_tested: bool,
}

impl ProposedPoint {
    /// Its exit tension lies outside the tested ones (module doc).
    pub fn beyond_tension(&self, f: &Feasible) -> bool {
        outside(self.exit_tension_n_per_m, f.tested_exit_tension_n_per_m)
    }

    /// Its speed lies outside the tested ones.
    pub fn beyond_speed(&self, f: &Feasible) -> bool {
        outside(self.speed_m_per_s, f.tested_speed_m_per_s)
    }

    /// What lies beyond the tested range, in words (empty: nothing).
    pub fn beyond(&self, f: &Feasible) -> String {
        let tested = |what: &str, r: [f64; 2], d: usize, unit: &str| {
            if r[0] == r[1] {
                format!("{what} beyond the one tested, {:.d$} {unit}", r[0])
            } else {
                format!("{what} beyond the {:.d$}–{:.d$} {unit} tested", r[0], r[1])
            }
        };
        let mut parts = Vec::new();
        if self.beyond_tension(f) {
            parts.push(tested(
                "exit tension",
                f.tested_exit_tension_n_per_m,
                1,
                "N/m",
            ));
        }
        if self.beyond_speed(f) {
            parts.push(tested("speed", f.tested_speed_m_per_s, 3, "m/s"));
        }
        parts.join(", ")
    }
}

/// Two set points within 0.5 % of each other (a tester's set points are not bit-exact).
fn near(x: f64, y: f64) -> bool {
    (x - y).abs() <= 0.005 * x.abs().max(y.abs())
}

/// `x` below `r[0]` or above `r[1]`, and not [`near`] it.
fn outside(x: f64, r: [f64; 2]) -> bool {
    (x < r[0] && !near(x, r[0])) || (x > r[1] && !near(x, r[1]))
}

/// Two test conditions are the same where the web and slit width are, and exit tension
/// and speed lie within 0.5 % of each other (a tester's set points are not bit-exact).
pub fn same_condition(a: (&str, f64, f64, f64), b: (&str, f64, f64, f64)) -> bool {
    a.0 == b.0 && (a.1 - b.1).abs() <= 1e-6 && near(a.2, b.2) && near(a.3, b.3)
}

/// How well an ordered pair is separated, now and with the proposal.
#[derive(Debug, Clone, PartialEq)]
pub struct PairSeparation {
    pub truth: Hypothesis,
    pub rival: Hypothesis,
    /// `dataset` (λ over every web) or the web it is taken at.
    pub scope: String,
    pub lambda_now: f64,
    pub lambda_after: f64,
}

/// Two hypotheses that no feasible test separates at their fits (in one direction or
/// both: each ordered pair is tested).
#[derive(Debug, Clone, PartialEq)]
pub struct SameModel {
    pub first: Hypothesis,
    pub second: Hypothesis,
    /// `dataset` (over every web) or the web whose row could not tell them apart.
    pub scope: String,
}

/// The proposal.
#[derive(Debug, Clone)]
pub struct Proposal {
    /// The dataset row's cause.
    pub dataset_cause: String,
    pub hypotheses: Vec<Hypothesis>,
    /// Why these hypotheses, in words.
    pub basis: String,
    pub feasible: Feasible,
    pub points: Vec<ProposedPoint>,
    pub pairs: Vec<PairSeparation>,
    /// Pairs that no feasible test separates at their fits (left out of the criterion:
    /// one model over the tester's range).
    pub same: Vec<SameModel>,
    /// Level of the one-sided test the powers are stated at.
    pub level: f64,
    /// Feasible grid points considered, and those dropped for a failed solve.
    pub grid_points: usize,
    pub dropped_grid_points: usize,
    /// Solves of the design phase (the diagnosis's are in `diagnosis`).
    pub solves: usize,
    pub failed_solves: usize,
}

impl Proposal {
    /// Power of the most powerful one-sided test at λ.
    pub fn power(&self, lambda: f64) -> f64 {
        phi(lambda.max(0.0).sqrt() - z_quantile(1.0 - self.level))
    }
}

/// λ with every feasible point added once below which a pair counts as one model over
/// the tester's range (the most powerful test's power at 5 % is then at most 0.061).
const SEPARABLE_LAMBDA: f64 = 0.01;

/// A hypothesis from its identifier in a diagnosis row.
fn hypothesis(id: &str) -> Option<Hypothesis> {
    match id {
        "baseline" => Some(Hypothesis::Baseline),
        "free-mu0" => Some(Hypothesis::FreeMu0),
        other => other.parse::<Extension>().ok().map(Hypothesis::Cause),
    }
}

/// An ambiguous web row's confounded set, with its web's index (its pairs are taken at
/// that web alone).
type Scoped = Vec<(usize, Vec<Hypothesis>)>;

/// The hypotheses to separate and why (module doc), and each ambiguous web row's set.
fn leading(d: &Diagnosis) -> (Vec<Hypothesis>, String, Scoped) {
    let mut h = vec![Hypothesis::Baseline];
    let row = d.rows.iter().find(|r| r.scope == "dataset");
    let cause = row.map_or("none", |r| r.cause.as_str()).to_string();
    let named = hypothesis(&cause).filter(|c| c.is_cause());
    let basis = if let (Some(r), Some(c)) = (row, named) {
        h.push(c);
        h.extend(r.confounded_with.iter().filter_map(|s| hypothesis(s)));
        format!("the diagnosis named {cause}: points that best confirm it against the baseline")
    } else if let Some(r) = row.filter(|r| r.cause == "ambiguous") {
        h.extend(r.confounded_with.iter().filter_map(|s| hypothesis(s)));
        format!(
            "the diagnosis could not tell {} apart: points that best separate them",
            r.confounded_with.join(", ")
        )
    } else {
        let mut c: Vec<_> = d
            .candidates
            .iter()
            .filter(|c| c.scope == "dataset" && c.role == "cause" && c.testable)
            .collect();
        c.sort_by(|a, b| b.statistic.total_cmp(&a.statistic));
        let top: Vec<Hypothesis> = c
            .iter()
            .take(2)
            .filter_map(|c| hypothesis(c.candidate))
            .collect();
        let ids: Vec<&str> = top.iter().map(|t| t.id()).collect();
        h.extend(top);
        format!(
            "the diagnosis named no cause ({cause}): points that best separate the baseline from the candidates the data lean to most ({})",
            ids.join(", ")
        )
    };
    // The webs whose own rows could not tell causes apart: their pairs at that web.
    let mut scoped = Vec::new();
    let mut named = Vec::new();
    for (w, r) in d.rows.iter().skip(1).enumerate() {
        if r.cause != "ambiguous" {
            continue;
        }
        let set: Vec<Hypothesis> = r
            .confounded_with
            .iter()
            .filter_map(|s| hypothesis(s))
            .collect();
        if set.len() >= 2 {
            named.push(format!("{}: {}", r.scope, r.confounded_with.join(", ")));
            scoped.push((w, set));
        }
    }
    let mut basis = basis;
    if !named.is_empty() {
        basis.push_str(&format!(
            "; and at each web whose own row could not tell causes apart ({}), points that \
             separate them there (their λ taken at that web alone)",
            named.join("; ")
        ));
    }
    let mut seen = Vec::new();
    h.retain(|x| {
        let new = !seen.contains(x);
        seen.push(*x);
        new
    });
    (h, basis, scoped)
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some(v[v.len() / 2])
}

/// `n` set points geometric over [lo, hi]: the ends as they are (the range's own limits;
/// by default set points the dataset ran, or derived from them), the levels between them
/// rounded to three significant figures inside the range (module doc); a value two
/// levels round to is kept once.
fn set_points(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if n <= 1 || hi <= lo {
        return vec![lo];
    }
    let mut out: Vec<f64> = (0..n)
        .map(|k| match k {
            0 => lo,
            k if k == n - 1 => hi,
            k => dial(lo * (hi / lo).powf(k as f64 / (n - 1) as f64), lo, hi),
        })
        .collect();
    out.dedup();
    out
}

/// `x` (in [lo, hi]) to three significant figures, moved by one unit of the third figure
/// into [lo, hi] where rounding took it out; `x` itself if the range is narrower than that.
fn dial(x: f64, lo: f64, hi: f64) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return x;
    }
    let unit = 10f64.powf(x.log10().floor() - 2.0);
    let r = (x / unit).round();
    // Whole units of the third figure, so that the value prints exactly at three figures.
    let at = |k: f64| {
        if unit >= 1.0 {
            k * unit
        } else {
            k / (1.0 / unit).round()
        }
    };
    [r, r + 1.0, r - 1.0]
        .into_iter()
        .map(at)
        .find(|v| *v >= lo && *v <= hi)
        .unwrap_or(x)
}

/// The feasible range (module doc).
fn feasible(data: &[WebData], req: &DesignRequest) -> Feasible {
    let all = || data.iter().flat_map(|w| &w.points);
    let (mut t_lo, mut t_hi, mut v_lo, mut v_hi) = (f64::INFINITY, 0.0_f64, f64::INFINITY, 0.0_f64);
    for p in all() {
        t_lo = t_lo.min(p.at.exit_tension);
        t_hi = t_hi.max(p.at.exit_tension);
        v_lo = v_lo.min(p.speed);
        v_hi = v_hi.max(p.speed);
    }
    let mut widths: Vec<f64> = all()
        .map(|p| (p.at.web_width_m * 1e6).round() / 1e6)
        .collect();
    widths.sort_by(f64::total_cmp);
    widths.dedup();
    let (tension, tension_source) = match req.exit_tension_n_per_m {
        Some(r) => (r, "given"),
        None => (
            [0.5 * t_lo, 2.0 * t_hi],
            "the dataset's exit-tension set points, from half the lowest to twice the highest",
        ),
    };
    let (speed, speed_source) = match req.speed_m_per_s {
        Some(r) => (r, "given"),
        None => ([v_lo, v_hi], "the speeds the dataset ran"),
    };
    Feasible {
        exit_tension_n_per_m: tension,
        speed_m_per_s: speed,
        web_widths_m: widths,
        tension_source,
        speed_source,
        tested_exit_tension_n_per_m: [t_lo, t_hi],
        tested_speed_m_per_s: [v_lo, v_hi],
    }
}

/// Each web's grid of feasible points (as test points without a measurement).
fn grid(w: &WebData, f: &Feasible, req: &DesignRequest) -> Vec<Point> {
    let se = median(w.points.iter().map(|p| p.se).collect()).unwrap_or(f64::NAN);
    let temperature = median(w.points.iter().filter_map(|p| p.at.temperature_c).collect());
    let rh = median(w.points.iter().filter_map(|p| p.at.rh_pct).collect());
    let pressure = median(w.points.iter().filter_map(|p| p.at.pressure_pa).collect());
    let mut out = Vec::new();
    for &width in &f.web_widths_m {
        for te in set_points(
            f.exit_tension_n_per_m[0],
            f.exit_tension_n_per_m[1],
            req.tension_levels,
        ) {
            for v in set_points(f.speed_m_per_s[0], f.speed_m_per_s[1], req.speed_levels) {
                out.push(Point {
                    web_id: w.web_id.clone(),
                    test_id: format!("design-{}", out.len() + 1),
                    file: String::new(),
                    speed: v,
                    mu_d: f64::NAN,
                    se,
                    at: Conditions {
                        exit_tension: te,
                        temperature_c: temperature,
                        rh_pct: rh,
                        pressure_pa: pressure,
                        date: String::new(),
                        operator: None,
                        web_width_m: width,
                    },
                });
            }
        }
    }
    out
}

/// One point under one hypothesis: μ and its derivatives in the web's and the shared
/// parameters.
#[derive(Debug, Clone)]
struct PointEval {
    mu: f64,
    d_web: Vec<f64>,
    d_shared: Vec<f64>,
}

/// Forward (backward at the upper bound) step of a parameter.
fn step(spec: &ParamSpec, v: f64) -> f64 {
    if v + spec.fd_step > spec.hi {
        -spec.fd_step
    } else {
        spec.fd_step
    }
}

/// μ and its derivatives at every point of `web` (None where a solve failed).
fn eval_points(
    c: &dyn Candidate,
    web: &WebData,
    theta: &[f64],
    shared: &[f64],
    memo: &Memo,
) -> (Vec<Option<PointEval>>, usize, usize) {
    // One job: its role names its inputs, so only the same job reads its readings.
    let bits = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{:016x}", x.to_bits()))
            .collect::<String>()
    };
    let role = format!("design-eval/{}/{}/{}", c.id(), bits(theta), bits(shared));
    let mut eng = WebEngine::memoised(web, memo, &role);
    let (ws, ss) = (c.web_params(), c.shared_params());
    let whole = (|| {
        let mu = c.predict(&mut eng, theta, shared)?;
        let mut d_web = Vec::new();
        for (k, s) in ws.iter().enumerate() {
            let h = step(s, theta[k]);
            let mut th = theta.to_vec();
            th[k] += h;
            let m = c.predict(&mut eng, &th, shared)?;
            d_web.push(
                m.iter()
                    .zip(&mu)
                    .map(|(a, b)| (a - b) / h)
                    .collect::<Vec<_>>(),
            );
        }
        let mut d_shared = Vec::new();
        for (k, s) in ss.iter().enumerate() {
            let h = step(s, shared[k]);
            let mut sh = shared.to_vec();
            sh[k] += h;
            let m = c.predict(&mut eng, theta, &sh)?;
            d_shared.push(
                m.iter()
                    .zip(&mu)
                    .map(|(a, b)| (a - b) / h)
                    .collect::<Vec<_>>(),
            );
        }
        Some(
            (0..mu.len())
                .map(|i| {
                    Some(PointEval {
                        mu: mu[i],
                        d_web: d_web.iter().map(|d| d[i]).collect(),
                        d_shared: d_shared.iter().map(|d| d[i]).collect(),
                    })
                })
                .collect::<Vec<_>>(),
        )
    })();
    let (mut solves, mut failed) = (eng.solves, eng.failed_solves);
    let out = match whole {
        Some(v) => v,
        // A failed point fails its web's sweep: then each point on its own.
        None if web.points.len() > 1 => web
            .points
            .iter()
            .map(|p| {
                let one = WebData {
                    points: vec![p.clone()],
                    ..web.clone()
                };
                let (mut v, s, f) = eval_points(c, &one, theta, shared, memo);
                solves += s;
                failed += f;
                v.pop().flatten()
            })
            .collect(),
        None => vec![None],
    };
    (out, solves, failed)
}

/// A hypothesis at its fit, evaluated at every web's points then its grid.
struct Evaluated {
    hypothesis: Hypothesis,
    /// Per web and point (existing, then grid).
    points: Vec<Vec<Option<PointEval>>>,
    /// Per web: which web parameters are free (off their bounds); None: the web's fit
    /// failed.
    free_web: Vec<Option<Vec<bool>>>,
    free_shared: Vec<bool>,
}

fn free(specs: &[ParamSpec], v: &[f64]) -> Vec<bool> {
    specs.iter().zip(v).map(|(s, x)| !s.at_bound(*x)).collect()
}

/// One web under one hypothesis.
struct WebEval {
    points: Vec<Option<PointEval>>,
    solves: usize,
    failed: usize,
    free: Option<Vec<bool>>,
}

fn evaluate(
    c: &dyn Candidate,
    fit: &CandidateFit,
    webs: &mut [WebData],
    memo: &Memo,
) -> (Evaluated, usize, usize) {
    let ws = c.web_params();
    let results: Vec<WebEval> = longest_first_mut(
        webs,
        |w| w.points.len() as f64,
        |k, w| match &fit.theta[k] {
            Some(th) => {
                let (points, solves, failed) = eval_points(c, w, th, &fit.shared, memo);
                WebEval {
                    points,
                    solves,
                    failed,
                    free: Some(free(&ws, th)),
                }
            }
            None => WebEval {
                points: vec![None; w.points.len()],
                solves: 0,
                failed: 0,
                free: None,
            },
        },
    );
    let (mut solves, mut failed) = (0, 0);
    let mut points = Vec::new();
    let mut free_web = Vec::new();
    for r in results {
        solves += r.solves;
        failed += r.failed;
        points.push(r.points);
        free_web.push(r.free);
    }
    let e = Evaluated {
        hypothesis: c.hypothesis(),
        points,
        free_web,
        free_shared: free(&c.shared_params(), &fit.shared),
    };
    (e, solves, failed)
}

/// An ordered pair's rows: r = (μ_a − μ_b)/se and the rival's Jacobian row, per point
/// of the usable set, existing points first (weight 1), then the grid candidates.
struct PairRows {
    truth: Hypothesis,
    rival: Hypothesis,
    r: Vec<f64>,
    j: Vec<Vec<f64>>,
    /// Rows of the dataset's points.
    existing: Vec<usize>,
    /// Row of each grid candidate from `slot_base` on (candidate index − slot_base →
    /// row); the candidates outside the run add nothing to this pair.
    candidate_row: Vec<usize>,
    slot_base: usize,
    /// The web of each row.
    row_web: Vec<usize>,
    /// Columns: the first `shared` are the free shared parameters; web w's free ones are
    /// `blocks[w]` = (first column, count), and they enter only that web's rows.
    shared: usize,
    blocks: Vec<(usize, usize)>,
    /// None: λ over every web; Some(w): over web w's rows alone (its shared parameters
    /// free for that web, as a refit of the rival to that web's points leaves them).
    web: Option<usize>,
}

/// A usable grid candidate: web and point index (in the web's augmented list).
#[derive(Debug, Clone, Copy)]
struct Slot {
    web: usize,
    point: usize,
}

/// An ordered pair's rows over every web (`web` None), or over web `web`'s rows alone,
/// its Jacobian then only the shared columns and that web's own (the slots of the other
/// webs, which cannot move its λ, left out).
fn pair_rows(
    a: &Evaluated,
    b: &Evaluated,
    webs: &[WebData],
    existing_n: &[usize],
    slots: &[Slot],
    web: Option<usize>,
) -> PairRows {
    let ns: Vec<usize> = (0..b.free_shared.len())
        .filter(|&k| b.free_shared[k])
        .collect();
    let inside = |w: usize| web.is_none_or(|s| s == w);
    // Column offsets: the free shared parameters, then each web's free ones (the webs
    // inside the pair's scope).
    let mut offset = vec![0; webs.len()];
    let mut width = vec![0; webs.len()];
    let mut cols = ns.len();
    for w in (0..webs.len()).filter(|&w| inside(w)) {
        offset[w] = cols;
        width[w] = b.free_web[w]
            .as_ref()
            .map_or(0, |f| f.iter().filter(|x| **x).count());
        cols += width[w];
    }
    let row = |w: usize, i: usize| -> Option<(f64, Vec<f64>)> {
        let (pa, pb) = (a.points[w][i].as_ref()?, b.points[w][i].as_ref()?);
        let fw = b.free_web[w].as_ref()?;
        a.free_web[w].as_ref()?;
        let se = webs[w].points[i].se;
        let mut jr = vec![0.0; cols];
        for (c, &k) in ns.iter().enumerate() {
            jr[c] = pb.d_shared[k] / se;
        }
        let mut c = offset[w];
        for (k, f) in fw.iter().enumerate() {
            if *f {
                jr[c] = pb.d_web[k] / se;
                c += 1;
            }
        }
        Some(((pa.mu - pb.mu) / se, jr))
    };
    let (mut r, mut j, mut existing, mut row_web) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (w, &n) in existing_n.iter().enumerate().filter(|(w, _)| inside(*w)) {
        for i in 0..n {
            if let Some((ri, jr)) = row(w, i) {
                existing.push(r.len());
                r.push(ri);
                j.push(jr);
                row_web.push(w);
            }
        }
    }
    // The slots are grouped by web: a scoped pair keeps its web's run of them.
    let slot_base = slots.iter().position(|s| inside(s.web)).unwrap_or(0);
    let candidate_row = slots
        .iter()
        .skip(slot_base)
        .take_while(|s| inside(s.web))
        .map(|s| {
            let (ri, jr) = row(s.web, s.point).expect("usable slot");
            r.push(ri);
            j.push(jr);
            row_web.push(s.web);
            r.len() - 1
        })
        .collect();
    let blocks = (0..webs.len()).map(|w| (offset[w], width[w])).collect();
    PairRows {
        truth: a.hypothesis,
        rival: b.hypothesis,
        r,
        j,
        existing,
        candidate_row,
        slot_base,
        row_web,
        shared: ns.len(),
        blocks,
        web,
    }
}

impl PairRows {
    /// λ over the existing rows and the candidates with their counts (module doc): the
    /// weighted residual r after its least-squares fit by the rival's free parameters.
    /// A web's own parameters enter only its rows, so the projection is taken web by web
    /// (the rows of web w onto its columns, then what is left onto the shared columns
    /// left after each web's projection): the same λ as one projection onto all the
    /// columns, at a cost linear in the number of webs.
    fn lambda(&self, counts: &[(usize, usize)]) -> f64 {
        let mut by_web: Vec<Vec<(usize, f64)>> = vec![Vec::new(); self.blocks.len()];
        let weighted = self
            .existing
            .iter()
            .map(|&i| (i, 1.0))
            .chain(counts.iter().filter_map(|&(g, n)| {
                let row = self.candidate_row.get(g.checked_sub(self.slot_base)?)?;
                Some((*row, n as f64))
            }));
        for (i, w) in weighted {
            by_web[self.row_web[i]].push((i, w.sqrt()));
        }
        let ns = self.shared;
        let mut left = 0.0;
        // The shared columns and r after each web's projection, stacked.
        let (mut s_rows, mut r_rows): (Vec<f64>, Vec<f64>) = (Vec::new(), Vec::new());
        for (rows, &(first, width)) in by_web.iter().zip(&self.blocks) {
            if rows.is_empty() {
                continue;
            }
            let r = DVector::from_iterator(rows.len(), rows.iter().map(|&(i, w)| w * self.r[i]));
            let sm = DMatrix::from_fn(rows.len(), ns, |k, c| rows[k].1 * self.j[rows[k].0][c]);
            let (r, sm) = if width == 0 {
                (r, sm)
            } else {
                let b = DMatrix::from_fn(rows.len(), width, |k, c| {
                    rows[k].1 * self.j[rows[k].0][first + c]
                });
                let q = orthonormal_columns(&b);
                let r_perp = &r - &q * (q.transpose() * &r);
                let s_perp = &sm - &q * (q.transpose() * &sm);
                (r_perp, s_perp)
            };
            left += r.norm_squared();
            if ns > 0 {
                for k in 0..rows.len() {
                    r_rows.push(r[k]);
                    s_rows.extend(sm.row(k).iter());
                }
            }
        }
        if ns > 0 && !r_rows.is_empty() {
            let m = r_rows.len();
            let sm = DMatrix::from_row_slice(m, ns, &s_rows);
            let q = orthonormal_columns(&sm);
            let r = DVector::from_vec(r_rows);
            left -= (q.transpose() * &r).norm_squared();
        }
        left.max(0.0)
    }
}

/// Add `g` to the counts.
fn with(counts: &[(usize, usize)], g: usize) -> Vec<(usize, usize)> {
    let mut c = counts.to_vec();
    match c.iter_mut().find(|(k, _)| *k == g) {
        Some(e) => e.1 += 1,
        None => c.push((g, 1)),
    }
    c
}

/// The smallest λ over the pairs, and which pair.
fn min_pair(pairs: &[PairRows], counts: &[(usize, usize)]) -> (f64, usize) {
    pairs
        .iter()
        .enumerate()
        .map(|(k, p)| (p.lambda(counts), k))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .unwrap_or((f64::INFINITY, 0))
}

/// The fit of each hypothesis at the dataset as it stands.
fn hypothesis_fits(
    hyps: &[Hypothesis],
    fits: &Fits,
    cands: &[Box<dyn Candidate>],
    rival: &FreeMu0,
    baseline: &Baseline,
    limits: FitLimits,
    memo: &Memo,
) -> Vec<(usize, CandidateFit)> {
    let all: Vec<&dyn Candidate> = cands
        .iter()
        .map(|c| c.as_ref())
        .chain([rival as &dyn Candidate, baseline as &dyn Candidate])
        .collect();
    hyps.iter()
        .filter_map(|h| {
            let k = all.iter().position(|c| c.hypothesis() == *h)?;
            let known = match h {
                Hypothesis::Baseline => Some(fits.base.clone()),
                _ => fits
                    .candidates
                    .iter()
                    .find(|f| f.hypothesis == *h)
                    .and_then(|f| f.fit.clone()),
            };
            let fit = known.unwrap_or_else(|| {
                let mut engines: Vec<WebEngine> = fits
                    .data
                    .iter()
                    .map(|d| WebEngine::memoised(d, memo, &format!("design-fit/{}", all[k].id())))
                    .collect();
                let starts: Vec<Vec<f64>> = fits
                    .data
                    .iter()
                    .enumerate()
                    .map(|(w, d)| {
                        // A web whose baseline fit failed starts mid-range.
                        let base = fits.base.theta[w].clone().unwrap_or_else(|| {
                            baseline
                                .web_params()
                                .iter()
                                .map(|s| 0.5 * (s.lo + s.hi))
                                .collect()
                        });
                        all[k].web_start(d, &base)
                    })
                    .collect();
                select::fit_only(all[k], &mut engines, &starts, limits)
            });
            Some((k, fit))
        })
        .collect()
}

/// Propose `req.points` test points from a diagnosis and the fits it was decided from
/// (module doc).
pub(super) fn propose(
    fits: &Fits,
    diagnosis: &Diagnosis,
    study_cfg: &StudyConfig,
    cfg: &DiagnoseConfig,
    req: &DesignRequest,
    memo: &Memo,
) -> Proposal {
    let (dataset_hyps, basis, scoped) = leading(diagnosis);
    let mut hyps = dataset_hyps.clone();
    for h in scoped.iter().flat_map(|s| &s.1) {
        if !hyps.contains(h) {
            hyps.push(*h);
        }
    }
    let cands = make_candidates(&study_cfg.fit, cfg);
    let (a, b) = (study_cfg.fit.alpha_um, study_cfg.fit.beta_pa);
    let rival = FreeMu0 {
        alpha_um: a,
        beta_pa: b,
    };
    let baseline = Baseline {
        alpha_um: a,
        beta_pa: b,
    };
    let limits = FitLimits {
        full_iterations: cfg.full_iterations,
        ..FitLimits::default()
    };
    let hfits = hypothesis_fits(&hyps, fits, &cands, &rival, &baseline, limits, memo);
    let all: Vec<&dyn Candidate> = cands
        .iter()
        .map(|c| c.as_ref())
        .chain([&rival as &dyn Candidate, &baseline as &dyn Candidate])
        .collect();
    let feasible = feasible(&fits.data, req);
    let existing_n: Vec<usize> = fits.data.iter().map(|w| w.points.len()).collect();
    let mut augmented: Vec<WebData> = fits
        .data
        .iter()
        .map(|w| {
            let mut a = w.clone();
            a.points.extend(grid(w, &feasible, req));
            a
        })
        .collect();
    let (mut solves, mut failed) = (0, 0);
    let evaluated: Vec<Evaluated> = hfits
        .iter()
        .map(|(k, fit)| {
            let (e, s, f) = evaluate(all[*k], fit, &mut augmented, memo);
            solves += s;
            failed += f;
            e
        })
        .collect();
    let (slots, grid_points) = usable_slots(&evaluated, &augmented, &existing_n);
    let (pairs, same) = ordered_pairs(
        &evaluated,
        &dataset_hyps,
        &scoped,
        &augmented,
        &existing_n,
        &slots,
    );
    let (mut points, counts) = greedy(&pairs, &slots, &augmented, req.points);
    for q in &mut points {
        let at = (
            q.web_id.as_str(),
            q.web_width_m,
            q.exit_tension_n_per_m,
            q.speed_m_per_s,
        );
        q.tested_points = fits
            .data
            .iter()
            .flat_map(|w| &w.points)
            .filter(|p| {
                same_condition(
                    at,
                    (&p.web_id, p.at.web_width_m, p.at.exit_tension, p.speed),
                )
            })
            .count();
        q.beyond_tested = q.beyond_tension(&feasible) || q.beyond_speed(&feasible);
    }
    let pair_sep: Vec<PairSeparation> = pairs
        .iter()
        .map(|p| PairSeparation {
            truth: p.truth,
            rival: p.rival,
            scope: scope_name(p.web, &fits.data),
            lambda_now: p.lambda(&[]),
            lambda_after: p.lambda(&counts),
        })
        .collect();
    let z = z_quantile(1.0 - cfg.level);
    let lambda_99 = (z + z_quantile(0.99)).powi(2);
    let mut basis = basis;
    if !pair_sep.is_empty() && pair_sep.iter().all(|p| p.lambda_now >= lambda_99) {
        let smallest = pair_sep
            .iter()
            .map(|p| p.lambda_now)
            .fold(f64::INFINITY, f64::min);
        basis.push_str(&format!(
            "; every pair is already told apart (the smallest λ now, {smallest:.1}, is above \
             {lambda_99:.1}, the λ of power 0.99), so these points only add margin: what the \
             diagnosis leaves unexplained lies outside these hypotheses"
        ));
    }
    Proposal {
        dataset_cause: diagnosis
            .rows
            .first()
            .map_or_else(|| "none".into(), |r| r.cause.clone()),
        hypotheses: evaluated.iter().map(|e| e.hypothesis).collect(),
        basis,
        feasible,
        points,
        pairs: pair_sep,
        level: cfg.level,
        grid_points,
        dropped_grid_points: grid_points - slots.len(),
        same,
        solves,
        failed_solves: failed,
    }
}

/// The grid points every hypothesis solved, and how many grid points there were.
fn usable_slots(
    evaluated: &[Evaluated],
    augmented: &[WebData],
    existing_n: &[usize],
) -> (Vec<Slot>, usize) {
    let mut slots = Vec::new();
    let mut grid_points = 0;
    for (w, web) in augmented.iter().enumerate() {
        for i in existing_n[w]..web.points.len() {
            grid_points += 1;
            if evaluated
                .iter()
                .all(|e| e.points[w][i].is_some() && e.free_web[w].is_some())
            {
                slots.push(Slot { web: w, point: i });
            }
        }
    }
    (slots, grid_points)
}

/// " at web4" for a pair taken at one web, nothing for the dataset's (`dataset`, or
/// empty in a table without the column).
pub fn at_scope(scope: &str) -> String {
    match scope {
        "" | "dataset" => String::new(),
        web => format!(" at {web}"),
    }
}

/// `dataset`, or the web's identifier.
fn scope_name(web: Option<usize>, webs: &[WebData]) -> String {
    web.map_or_else(|| "dataset".to_string(), |w| webs[w].web_id.clone())
}

/// Every ordered pair's rows, and the pairs that are one model over the tester's range:
/// the pairs of the dataset's hypotheses over every web, and those of each ambiguous web
/// row's set at that web alone.
fn ordered_pairs(
    evaluated: &[Evaluated],
    dataset: &[Hypothesis],
    scoped: &[(usize, Vec<Hypothesis>)],
    augmented: &[WebData],
    existing_n: &[usize],
    slots: &[Slot],
) -> (Vec<PairRows>, Vec<SameModel>) {
    let mut pairs = Vec::new();
    let mut same = Vec::new();
    let scopes =
        std::iter::once((None, dataset)).chain(scoped.iter().map(|(w, s)| (Some(*w), &s[..])));
    for (web, set) in scopes {
        let members: Vec<&Evaluated> = evaluated
            .iter()
            .filter(|e| set.contains(&e.hypothesis))
            .collect();
        for ea in &members {
            for eb in &members {
                if ea.hypothesis == eb.hypothesis {
                    continue;
                }
                let p = pair_rows(ea, eb, augmented, existing_n, slots, web);
                // A pair that every feasible point together (each once) cannot separate
                // (a nested candidate whose fit sits on its baseline bound is the baseline
                // there) is one model over the tester's range: no test separates it, and
                // the smallest λ would be stuck at zero.
                let every: Vec<(usize, usize)> = (0..slots.len()).map(|g| (g, 1)).collect();
                if p.lambda(&every) < SEPARABLE_LAMBDA {
                    let m = SameModel {
                        first: ea.hypothesis.min(eb.hypothesis),
                        second: ea.hypothesis.max(eb.hypothesis),
                        scope: scope_name(web, augmented),
                    };
                    if !same.contains(&m) {
                        same.push(m);
                    }
                } else {
                    pairs.push(p);
                }
            }
        }
    }
    (pairs, same)
}

/// The greedy maximin choice of `n` points (module doc), and the final counts.
fn greedy(
    pairs: &[PairRows],
    slots: &[Slot],
    webs: &[WebData],
    n: usize,
) -> (Vec<ProposedPoint>, Vec<(usize, usize)>) {
    let mut counts: Vec<(usize, usize)> = Vec::new();
    let mut out = Vec::new();
    let mut chosen: Vec<usize> = Vec::new();
    if pairs.is_empty() || slots.is_empty() {
        return (out, counts);
    }
    for order in 1..=n {
        let (_, hardest) = min_pair(pairs, &counts);
        let best = (0..slots.len())
            .into_par_iter()
            .map(|g| (min_pair(pairs, &with(&counts, g)).0, g))
            .reduce(
                || (f64::NEG_INFINITY, usize::MAX),
                |x, y| {
                    if y.0 > x.0 || (y.0 == x.0 && y.1 < x.1) {
                        y
                    } else {
                        x
                    }
                },
            );
        let g = best.1;
        counts = with(&counts, g);
        chosen.push(g);
        let p = &webs[slots[g].web].points[slots[g].point];
        out.push(ProposedPoint {
            order,
            web_id: p.web_id.clone(),
            speed_m_per_s: p.speed,
            exit_tension_n_per_m: p.at.exit_tension,
            web_width_m: p.at.web_width_m,
            target_truth: pairs[hardest].truth,
            target_rival: pairs[hardest].rival,
            target_scope: scope_name(pairs[hardest].web, webs),
            min_lambda_after: best.0,
            replicate: chosen.iter().filter(|&&c| c == g).count(),
            tested_points: 0,
            beyond_tested: false,
        });
    }
    (out, counts)
}

/// The proposal as the CSV the tester loads: one row per test point, in order.
pub fn csv(p: &Proposal) -> String {
    let mut s = String::from(
        "order,web_id,speed_setpoint_m_per_s,exit_tension_setpoint_N_per_m,web_width_m,separates,min_lambda_after,replicate,tested_points,separates_at,beyond_tested\n",
    );
    for q in &p.points {
        s.push_str(&format!(
            "{},{},{},{},{},{} vs {},{:.3},{},{},{},{}\n",
            q.order,
            q.web_id,
            q.speed_m_per_s,
            q.exit_tension_n_per_m,
            q.web_width_m,
            q.target_truth.id(),
            q.target_rival.id(),
            q.min_lambda_after,
            q.replicate,
            q.tested_points,
            q.target_scope,
            q.beyond_tested
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Deterministic uniform numbers on [−½, ½) (a linear congruential generator).
    fn uniform(mut seed: u64) -> impl FnMut() -> f64 {
        move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64) / ((1u64 << 53) as f64) - 0.5
        }
    }

    /// Set points are dialable: the range's ends as given, the levels between them of
    /// three significant figures (their shortest decimal has at most three), inside the
    /// range, increasing, and within 1.5 units of the third figure of the geometric level
    /// (half a unit, and one more where the range's end forced it inward).
    #[test]
    fn set_points_have_three_figures_inside_the_range() {
        for (lo, hi, n) in [
            (87.5, 350.0, 5),
            (0.052_345, 0.813_77, 8),
            (0.123_456, 12.345_6, 9),
        ] {
            let v = set_points(lo, hi, n);
            assert!(v.windows(2).all(|w| w[0] < w[1]), "{v:?}");
            assert_eq!((v[0], v[v.len() - 1]), (lo, hi));
            for (k, x) in v.iter().enumerate().skip(1).take(v.len() - 2) {
                assert!(*x >= lo && *x <= hi, "{x} outside [{lo}, {hi}]");
                let digits: String = format!("{x}")
                    .chars()
                    .filter(char::is_ascii_digit)
                    .collect();
                let figures = digits.trim_start_matches('0').trim_end_matches('0').len();
                assert!(figures <= 3, "{x} has {figures} figures");
                if v.len() == n {
                    let level = lo * (hi / lo).powf(k as f64 / (n - 1) as f64);
                    let unit = 10f64.powf(level.log10().floor() - 2.0);
                    assert!((x - level).abs() <= 1.5 * unit, "{x} against {level}");
                }
            }
        }
        assert_eq!(
            set_points(87.5, 350.0, 5),
            vec![87.5, 124.0, 175.0, 247.0, 350.0]
        );
        // Rounding 0.0523 down would leave [0.05234, 1], so it goes up a unit.
        assert_eq!(dial(0.052_3, 0.052_34, 1.0), 0.0524);
        assert_eq!(dial(0.813_9, 0.0, 0.813_77), 0.813);
        // A range narrower than a unit of the third figure keeps the level itself.
        assert_eq!(dial(1006.3, 1004.9, 1009.1), 1006.3);
    }

    /// A point is beyond the tested range where its tension or speed is more than 0.5 %
    /// outside it, and its words name the one tested value where there is one.
    #[test]
    fn a_point_beyond_the_tested_range_says_which_and_how_far() {
        let f = Feasible {
            exit_tension_n_per_m: [87.5, 350.0],
            speed_m_per_s: [0.1, 2.0],
            web_widths_m: vec![0.75],
            tension_source: "",
            speed_source: "",
            tested_exit_tension_n_per_m: [175.0, 175.0],
            tested_speed_m_per_s: [0.2, 1.0],
        };
        let at = |tension: f64, speed: f64| ProposedPoint {
            order: 1,
            web_id: "w".into(),
            speed_m_per_s: speed,
            exit_tension_n_per_m: tension,
            web_width_m: 0.75,
            target_truth: Hypothesis::Baseline,
            target_rival: Hypothesis::FreeMu0,
            target_scope: "dataset".into(),
            min_lambda_after: 0.0,
            replicate: 1,
            tested_points: 0,
            beyond_tested: false,
        };
        // Inside, and within 0.5 % of the ends (as `same_condition` counts a repeat).
        for (t, v) in [(175.0, 0.5), (175.8, 0.2), (174.2, 1.004)] {
            assert!(
                !at(t, v).beyond_tension(&f) && !at(t, v).beyond_speed(&f),
                "{t} {v}"
            );
            assert_eq!(at(t, v).beyond(&f), "");
        }
        assert!(at(176.0, 0.5).beyond_tension(&f) && !at(176.0, 0.5).beyond_speed(&f));
        assert_eq!(
            at(87.5, 0.5).beyond(&f),
            "exit tension beyond the one tested, 175.0 N/m"
        );
        assert!(at(175.0, 0.198).beyond_speed(&f) && !at(175.0, 0.198).beyond_tension(&f));
        assert_eq!(
            at(175.0, 1.5).beyond(&f),
            "speed beyond the 0.200–1.000 m/s tested"
        );
        assert_eq!(
            at(350.0, 0.1).beyond(&f),
            "exit tension beyond the one tested, 175.0 N/m, speed beyond the 0.200–1.000 m/s tested"
        );
    }

    #[test]
    fn a_condition_is_the_same_within_half_a_percent_of_tension_and_speed() {
        let a = ("web3", 0.75, 175.0, 0.744);
        assert!(same_condition(a, a));
        assert!(same_condition(a, ("web3", 0.75, 175.8, 0.7405)));
        assert!(
            !same_condition(a, ("web3", 0.75, 176.0, 0.744)),
            "0.57 % in tension"
        );
        assert!(
            !same_condition(a, ("web3", 0.75, 175.0, 0.748)),
            "0.54 % in speed"
        );
        assert!(
            !same_condition(a, ("web4", 0.75, 175.0, 0.744)),
            "another web"
        );
        assert!(
            !same_condition(a, ("web3", 0.5, 175.0, 0.744)),
            "another slit width"
        );
    }

    /// A pair taken at one web: its λ is the projection of that web's rows (existing
    /// ones and the slots of its run, weighted by their counts) onto the shared columns
    /// and its own, and a slot of another web (outside the run) changes nothing.
    #[test]
    fn a_pair_at_one_web_projects_its_rows_alone() {
        let mut rnd = uniform(5);
        // One shared column, two of the web's own; 5 existing rows, then 3 slots.
        let cols = 3;
        let (mut r, mut j) = (Vec::new(), Vec::new());
        for _ in 0..8 {
            r.push(rnd());
            j.push((0..cols).map(|_| rnd()).collect::<Vec<f64>>());
        }
        let pair = PairRows {
            truth: Hypothesis::Baseline,
            rival: Hypothesis::FreeMu0,
            r: r.clone(),
            j: j.clone(),
            existing: (0..5).collect(),
            candidate_row: (5..8).collect(),
            slot_base: 10,
            row_web: vec![1; 8],
            shared: 1,
            blocks: vec![(3, 0), (1, 2), (3, 0)],
            web: Some(1),
        };
        // Slots 10 and 12 of the run twice and once; slot 2 belongs to another web.
        let counts = [(10usize, 2usize), (12, 1), (2, 3)];
        let rows: Vec<(usize, f64)> = (0..5)
            .map(|i| (i, 1.0))
            .chain([(5, 2.0), (7, 1.0)])
            .collect();
        let wj = DMatrix::from_fn(rows.len(), cols, |i, k| rows[i].1.sqrt() * j[rows[i].0][k]);
        let rv = DVector::from_iterator(rows.len(), rows.iter().map(|&(i, w)| w.sqrt() * r[i]));
        let q = orthonormal_columns(&wj);
        let direct = rv.norm_squared() - (q.transpose() * &rv).norm_squared();
        let got = pair.lambda(&counts);
        assert!(direct > 0.01, "{direct}");
        assert!((got - direct).abs() < 1e-12, "{got} vs {direct}");
        assert_eq!(got.to_bits(), pair.lambda(&counts[..2]).to_bits());
    }

    /// λ taken web by web against one projection onto all the columns (the thin SVD of
    /// the whole weighted Jacobian), on random rows with one shared column and two, one
    /// and no columns of their own for three webs, with candidates counted twice.
    #[test]
    fn lambda_web_by_web_is_the_projection_onto_all_columns() {
        let mut rnd = uniform(11);
        let widths = [2usize, 1, 0];
        let (shared, mut first) = (1usize, 1usize);
        let mut blocks = Vec::new();
        for w in widths {
            blocks.push((first, w));
            first += w;
        }
        let cols = first;
        let (mut r, mut j, mut row_web) = (Vec::new(), Vec::new(), Vec::new());
        for (w, &(f, width)) in blocks.iter().enumerate() {
            for _ in 0..6 {
                let mut row = vec![0.0; cols];
                row[0] = rnd();
                for c in f..f + width {
                    row[c] = rnd();
                }
                r.push(rnd());
                j.push(row);
                row_web.push(w);
            }
        }
        let n = r.len();
        let pair = PairRows {
            truth: Hypothesis::Baseline,
            rival: Hypothesis::FreeMu0,
            r,
            j,
            existing: (0..n - 4).collect(),
            candidate_row: (n - 4..n).collect(),
            slot_base: 0,
            row_web,
            shared,
            blocks,
            web: None,
        };
        let counts = [(0usize, 2usize), (3, 1)];
        let rows: Vec<(usize, f64)> = pair
            .existing
            .iter()
            .map(|&i| (i, 1.0))
            .chain(
                counts
                    .iter()
                    .map(|&(g, c)| (pair.candidate_row[g], c as f64)),
            )
            .collect();
        let wj = DMatrix::from_fn(rows.len(), cols, |i, k| {
            rows[i].1.sqrt() * pair.j[rows[i].0][k]
        });
        let rv =
            DVector::from_iterator(rows.len(), rows.iter().map(|&(i, w)| w.sqrt() * pair.r[i]));
        let q = orthonormal_columns(&wj);
        let whole = rv.norm_squared() - (q.transpose() * &rv).norm_squared();
        let by_web = pair.lambda(&counts);
        assert!(whole > 0.1, "a residual is left: {whole}");
        assert!(
            (by_web - whole).abs() < 1e-12 * whole.max(1.0),
            "{by_web} vs {whole}"
        );
    }
}
