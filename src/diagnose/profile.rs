//! Profile-likelihood intervals of the parameters of the causes a scope names (or cannot
//! tell apart).
//!
//! The profile of a parameter θ_j is P(v) = min χ² over every other parameter of the
//! candidate's full fit with θ_j held at v (χ² over the webs the parameter enters:
//! every web for a shared parameter, its own web for a per-web one). Its 95 % interval
//! at a scope is where P − min P stays below 1.96² s², s the scope's noise scale (the
//! scale every statistic of the rule is divided by): the likelihood-ratio interval,
//! which follows a curved or one-sided likelihood where the Wald interval (estimate ±
//! 1.96 s √var of the covariance) cannot. An end is open (None) where the profile does
//! not rise that far before the bound of the allowed range, or where a refit on the way
//! failed; a parameter is determined only off its bounds with both ends closed.
//!
//! **Search**, per side, outward from the estimate: the first trial is the Wald
//! half-width (5 % of the range without a covariance); each next one is the secant
//! through the last two points in the signed root ρ(v) = √(P(v) − min P), which is linear
//! in v for a quadratic profile, aimed 5 % beyond the target ρ = 1.96 s′ so that it
//! brackets it, between 1.1× and 4× as far out as the last. The search's scale s′ is the
//! least power of 1.02 at or above s (`search_scale`): a scope's s moves in its 7th
//! digit when another web's data change, and the trials of an unchanged web's profile
//! then stay the same (unless s crosses a power), so the memo replays them; the end at s
//! itself is interpolated between the trials that bracket it, refined only where they
//! bracket it too widely. (A profile not prepared, asked for the first time at its
//! scope, searches at s itself.) A bracket wider than half
//! the target in ρ is narrowed by false position, safeguarded to the bracket's middle
//! half. The end is interpolated linearly in ρ
//! between the two points that bracket it (exact for a quadratic profile). A profile
//! reused at a scope with another s takes its end from the points already evaluated
//! where they bracket it, and extends the search where they do not. At most
//! [`MAX_TRIALS`] refits per side.
//!
//! The reference is the least P evaluated, the centre's refit or any trial: a trial below
//! the full fit's χ² (on the paper's data, contact-gt's σ at web5: χ² 2.81 at 1.37 µm
//! against the full fit's 3.50 at 0.89 µm) means the full fit stopped short of the
//! optimum, and every end is then taken from the lower value.
//!
//! **Order.** The rule is decided first on the fits alone; a first pass through the rows
//! lists the parameters it acts on and the noise scales asked, and
//! [`Profiler::prepare`] computes them in parallel: one unit per candidate's shared
//! parameter, one per candidate and web for per-web parameters, each unit's targets in the
//! order asked (twice over, as a lower trial moves the ends), so the result does not
//! depend on the threads.
//!
//! **Refits.** With a shared parameter held, the webs' own parameters decouple: each web
//! is refitted alone (webs in parallel), warm-started from the nearest evaluated point on
//! the same side. A per-web parameter of a candidate without shared parameters is
//! profiled on its web alone. A parameter whose profile would need a joint refit of
//! further shared parameters (no catalogue candidate has one) keeps its Wald interval,
//! marked as such in the record. The refits run on engines of their own (memo role
//! `profile/<candidate>`), so the candidates' fits and their memoised readings are those
//! of a run without profiles.

use std::collections::HashMap;

use super::data::WebData;
use super::memo::Memo;
use super::models::{Candidate, ParamSpec, WebEngine};
use super::rows::{Interval, ParamValue};
use super::select::{self, FitLimits};
use super::Fits;
use crate::fit::lm::{LmResult, Termination};
use crate::stats::Z95;
use crate::units::longest_first_mut;

/// Refits per side of a profile at most.
pub const MAX_TRIALS: usize = 10;
/// A bracket is accepted when it spans at most this fraction of the target root in ρ;
/// a wider one is narrowed by safeguarded false position.
const REFINE: f64 = 0.5;
/// A trial outward goes at least this fraction further than the last.
const MIN_GROWTH: f64 = 0.1;
/// Aim of each secant trial beyond the target root (so that it brackets it).
const OVERSHOOT: f64 = 1.05;
/// A trial goes at most this many times further out than the last.
const MAX_GROWTH: f64 = 4.0;
/// Ratio of successive noise scales a profile's search aims at ([`search_scale`]).
const SCALE_STEP: f64 = 1.02;
/// First trial without a covariance: this fraction of the allowed range.
const NO_COVARIANCE_STEP: f64 = 0.05;

/// Which parameter a profile holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum Held {
    /// The j-th shared parameter.
    Shared(usize),
    /// Web w's j-th own parameter.
    Web(usize, usize),
}

/// One evaluated value of the profile.
#[derive(Debug, Clone)]
struct Trial {
    /// The held value (fit coordinates).
    v: f64,
    /// P(v) (None: a refit failed).
    chi2: Option<f64>,
    /// Each refitted web's parameters at v (warm start of the next trial outward).
    thetas: Vec<Option<Vec<f64>>>,
}

/// The profile of one parameter: the estimate, the refit there, and each side's trials
/// in outward order with whether its search has stopped short of every target (the
/// range's bound reached below it, a refit failed, or [`MAX_TRIALS`] refits).
#[derive(Debug, Clone)]
struct Curve {
    spec: ParamSpec,
    estimate: f64,
    /// √var of the estimate (fit coordinates, residuals in units of se).
    sd: Option<f64>,
    centre: Trial,
    sides: [(Vec<Trial>, bool); 2],
}

impl Curve {
    /// The least P evaluated (the reference of Δχ²).
    fn minimum(&self) -> Option<f64> {
        std::iter::once(&self.centre)
            .chain(self.sides.iter().flat_map(|s| s.0.iter()))
            .filter_map(|t| t.chi2)
            .min_by(f64::total_cmp)
    }

    /// Side `k`'s evaluated points outward from the centre as (v, ρ), ρ the signed root's
    /// size √(P − min P); failed trials left out.
    fn roots(&self, k: usize) -> Vec<(f64, f64)> {
        let Some(min) = self.minimum() else {
            return Vec::new();
        };
        std::iter::once(&self.centre)
            .chain(&self.sides[k].0)
            .filter_map(|t| Some((t.v, (t.chi2? - min).max(0.0).sqrt())))
            .collect()
    }

    /// Where side `k`'s search stands toward root `target`.
    fn locate(&self, k: usize, target: f64) -> Search {
        let pts = self.roots(k);
        let Some(b) = (1..pts.len()).find(|&j| pts[j].1 >= target) else {
            return Search::Outward;
        };
        let ((va, ra), (vb, rb)) = (pts[b - 1], pts[b]);
        let f = if rb > ra {
            ((target - ra) / (rb - ra)).clamp(0.0, 1.0)
        } else {
            1.0
        };
        let end = va + f * (vb - va);
        if rb - ra <= REFINE * target {
            Search::Found(end)
        } else {
            // Safeguarded false position: inside the middle half of the bracket.
            let g = f.clamp(0.25, 0.75);
            Search::Refine {
                end,
                next: va + g * (vb - va),
            }
        }
    }

    /// The end on side `k` at root `target`, extending the search with `eval` (P at a
    /// value, warm-started from the given parameters) until it is bracketed or the side
    /// stops (None: open).
    fn end(&mut self, k: usize, target: f64, eval: &mut Evaluate) -> Option<f64> {
        let dir = if k == 0 { -1.0 } else { 1.0 };
        loop {
            let trials = self.sides[k].0.len();
            let next = match self.locate(k, target) {
                Search::Found(x) => return Some(x),
                Search::Refine { end, next } => {
                    if trials >= MAX_TRIALS {
                        return Some(end);
                    }
                    next
                }
                Search::Outward => {
                    if self.sides[k].1 {
                        return None;
                    }
                    let Some(v) = next_trial(self, k, target) else {
                        self.sides[k].1 = true;
                        return None;
                    };
                    if trials >= MAX_TRIALS {
                        self.sides[k].1 = true;
                        return None;
                    }
                    v
                }
            };
            let outward = matches!(self.locate(k, target), Search::Outward);
            // Warm start: the nearest evaluated point inward of `next`.
            let warm = self.sides[k]
                .0
                .iter()
                .rfind(|t| t.chi2.is_some() && (t.v - next) * dir < 0.0)
                .unwrap_or(&self.centre)
                .thetas
                .clone();
            let t = eval(next, &warm);
            let failed = t.chi2.is_none();
            let side = &mut self.sides[k].0;
            side.push(t);
            side.sort_by(|a, b| ((a.v - b.v) * dir).total_cmp(&0.0));
            if failed && outward {
                self.sides[k].1 = true;
            } else if failed {
                // A failed refinement: the bracket as it stood.
                if let Search::Refine { end, .. } = self.locate(k, target) {
                    return Some(end);
                }
            } else {
                let bound = if k == 0 { self.spec.lo } else { self.spec.hi };
                if (bound - next) * dir <= self.spec.x_tol
                    && matches!(self.locate(k, target), Search::Outward)
                {
                    self.sides[k].1 = true;
                }
            }
        }
    }
}

/// The noise scale a profile's search aims at for a scope of noise scale `s` (s ≥ 1):
/// the least power of [`SCALE_STEP`] at or above it (to 1e-9 in its logarithm, so that a
/// power reads as itself). The trials then do not move with the small changes of s that
/// another web's new data bring about, unless s crosses a power (a scope's s takes the
/// least χ²/dof over the families, whose fitted effects see every web through a shared
/// parameter), so an unchanged web's profile replays from the memo; the end at s itself
/// is interpolated between the trials that bracket it.
fn search_scale(s: f64) -> f64 {
    if s.is_nan() || s <= 1.0 {
        return 1.0;
    }
    SCALE_STEP.powf((s.ln() / SCALE_STEP.ln() - 1e-9).ceil())
}

/// P at a value of the held parameter, each web warm-started from the given parameters.
type Evaluate<'e> = dyn FnMut(f64, &[Option<Vec<f64>>]) -> Trial + 'e;

/// The state of one side's search for one target root.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Search {
    /// The end, interpolated in a bracket narrow enough (within [`REFINE`] × the target
    /// in ρ).
    Found(f64),
    /// Bracketed too widely: the interpolated end so far, and the next value to try.
    Refine { end: f64, next: f64 },
    /// Not bracketed yet.
    Outward,
}

/// What every profile reads: the fits, the candidates and the refits' limits.
#[derive(Clone, Copy)]
struct Ctx<'a> {
    fits: &'a Fits,
    /// The candidates, in the order of `fits.candidates`.
    candidates: &'a [&'a dyn Candidate],
    limits: FitLimits,
}

/// The engines of one candidate's profiles at some webs: (web index, engine).
type Engines<'a> = Vec<(usize, WebEngine<'a>)>;

/// A unit of [`Profiler::prepare`]'s work: its parameters, each with the target roots
/// asked of it, in the order asked.
type Items = Vec<(Held, Vec<f64>)>;

/// A profile made, under its key.
type Made = Vec<((usize, Held), Curve)>;

/// Residual evaluations of the profiles' refits.
#[derive(Debug, Clone, Copy, Default)]
struct Work {
    evaluations: usize,
}

/// Profiles of the parameters of the causes the rule names: [`Profiler::prepare`]
/// computes those a first pass of the rule asked for, in parallel; [`Profiler::parameters`]
/// answers from them (computing on demand what was not prepared), and a profile is kept
/// for every scope that reports the same parameter.
pub struct Profiler<'a> {
    ctx: Ctx<'a>,
    memo: &'a Memo,
    /// One engine per candidate and web (role `profile/<candidate>`), created on first use.
    engines: HashMap<(usize, usize), WebEngine<'a>>,
    curves: HashMap<(usize, Held), Curve>,
    work: Work,
}

impl<'a> Profiler<'a> {
    pub fn new(
        fits: &'a Fits,
        candidates: &'a [&'a dyn Candidate],
        memo: &'a Memo,
        limits: FitLimits,
    ) -> Self {
        Self {
            ctx: Ctx {
                fits,
                candidates,
                limits,
            },
            memo,
            engines: HashMap::new(),
            curves: HashMap::new(),
            work: Work::default(),
        }
    }

    /// The solves the profiles made and those that failed.
    pub fn solves(&self) -> (usize, usize) {
        self.engines
            .values()
            .fold((0, 0), |(s, f), e| (s + e.solves, f + e.failed_solves))
    }

    /// The residual evaluations of the profiles' refits.
    pub fn evaluations(&self) -> usize {
        self.work.evaluations
    }

    /// Which parameter each of `wald`'s entries is, for candidate `c` at the scope of
    /// `webs` (None: not profiled, it keeps its Wald interval).
    fn held(&self, c: usize, webs: &[usize], wald: &[ParamValue]) -> Vec<Option<Held>> {
        let Some(fit) = self.ctx.fits.candidates[c].fit.as_ref() else {
            return vec![None; wald.len()];
        };
        let ns = fit.shared_params.len();
        (0..wald.len())
            .map(|i| {
                if i < ns {
                    (ns == 1).then_some(Held::Shared(i))
                } else {
                    match webs {
                        [w] if ns == 0 => Some(Held::Web(*w, fit.reported_from + i - ns)),
                        _ => None,
                    }
                }
            })
            .collect()
    }

    /// The webs a profile refits.
    fn webs_of(&self, held: Held) -> Vec<usize> {
        match held {
            Held::Shared(_) => (0..self.ctx.fits.data.len()).collect(),
            Held::Web(w, _) => vec![w],
        }
    }

    /// Candidate `c`'s engines at `webs`, taken out of the profiler (created on first use).
    fn take_engines(&mut self, c: usize, webs: &[usize]) -> Engines<'a> {
        let (fits, memo) = (self.ctx.fits, self.memo);
        let role = format!("profile/{}", self.ctx.candidates[c].id());
        webs.iter()
            .map(|&w| {
                let e = self.engines.remove(&(c, w)).unwrap_or_else(|| {
                    let d: &'a WebData = &fits.data[w];
                    WebEngine::memoised(d, memo, &role)
                });
                (w, e)
            })
            .collect()
    }

    fn put_engines(&mut self, c: usize, engines: Engines<'a>) {
        for (w, e) in engines {
            self.engines.insert((c, w), e);
        }
    }

    /// Compute, in parallel, the profiles and ends that `requests` ask for: (candidate,
    /// the scope's webs, its noise scale s, its parameters with Wald intervals), as
    /// [`Profiler::parameters`] will be asked them. One unit of work per candidate's
    /// shared parameter (its refits over every web in parallel inside) and per candidate
    /// and web for per-web parameters; each unit's targets in the order asked, so the
    /// result does not depend on the threads.
    pub fn prepare(&mut self, requests: &[(usize, Vec<usize>, f64, Vec<ParamValue>)]) {
        // (candidate, web of a per-web unit) → its parameters, each with its targets.
        let mut units: Vec<((usize, Option<usize>), Items)> = Vec::new();
        for (c, webs, scale, wald) in requests {
            for held in self.held(*c, webs, wald).into_iter().flatten() {
                let key = match held {
                    Held::Shared(_) => (*c, None),
                    Held::Web(w, _) => (*c, Some(w)),
                };
                let k = match units.iter().position(|u| u.0 == key) {
                    Some(k) => k,
                    None => {
                        units.push((key, Vec::new()));
                        units.len() - 1
                    }
                };
                let items = &mut units[k].1;
                let target = Z95 * search_scale(*scale);
                match items.iter_mut().find(|i| i.0 == held) {
                    Some(i) if !i.1.contains(&target) => i.1.push(target),
                    Some(_) => {}
                    None => items.push((held, vec![target])),
                }
            }
        }
        let mut jobs: Vec<(usize, Items, Engines<'a>)> = units
            .into_iter()
            .map(|((c, _), items)| {
                let webs = self.webs_of(items[0].0);
                let engines = self.take_engines(c, &webs);
                (c, items, engines)
            })
            .collect();
        let ctx = self.ctx;
        let done: Vec<(Made, Work)> = longest_first_mut(
            &mut jobs,
            |j| (j.2.len() * j.1.len()) as f64,
            |_, (c, items, engines)| {
                let mut work = Work::default();
                let mut out = Vec::new();
                for (held, targets) in items.iter() {
                    let Some(mut curve) = start(&ctx, *c, *held, engines, &mut work) else {
                        continue;
                    };
                    // Twice: a trial below the least P so far moves every end, and the
                    // second pass narrows the brackets that moved.
                    for _ in 0..2 {
                        for &t in targets.iter() {
                            for k in 0..2 {
                                curve.end(k, t, &mut |v, warm| {
                                    trial(&ctx, *c, *held, v, warm, engines, &mut work)
                                });
                            }
                        }
                    }
                    out.push(((*c, *held), curve));
                }
                (out, work)
            },
        );
        for (c, _, engines) in jobs {
            self.put_engines(c, engines);
        }
        for (curves, work) in done {
            self.work.evaluations += work.evaluations;
            self.curves.extend(curves);
        }
    }

    /// Candidate `c`'s parameters at the scope of `webs` with noise scale `scale`: `wald`
    /// (its parameters as [`super::rows`] lists them, shared first, then at a one-web
    /// scope the web's reported own ones) with each interval replaced by the profile's
    /// where it can be profiled.
    pub fn parameters(
        &mut self,
        c: usize,
        webs: &[usize],
        scale: f64,
        wald: &[ParamValue],
    ) -> Vec<ParamValue> {
        let held = self.held(c, webs, wald);
        wald.iter()
            .zip(held)
            .map(|(p, h)| match h {
                Some(h) => self.interval(c, h, scale).unwrap_or_else(|| p.clone()),
                None => p.clone(),
            })
            .collect()
    }

    /// The profile interval of one parameter at noise scale `scale` (None: the full fit
    /// has no estimate there).
    fn interval(&mut self, c: usize, held: Held, scale: f64) -> Option<ParamValue> {
        let key = (c, held);
        let webs = self.webs_of(held);
        let mut engines = self.take_engines(c, &webs);
        let ctx = self.ctx;
        let mut work = Work::default();
        let curve = match self.curves.remove(&key) {
            Some(curve) => Some(curve),
            None => start(&ctx, c, held, &mut engines, &mut work),
        };
        let target = Z95 * scale;
        let out = curve.map(|mut curve| {
            let ends: Vec<Option<f64>> = (0..2)
                .map(|k| {
                    curve.end(k, target, &mut |v, warm| {
                        trial(&ctx, c, held, v, warm, &mut engines, &mut work)
                    })
                })
                .collect();
            (curve, ends)
        });
        self.put_engines(c, engines);
        self.work.evaluations += work.evaluations;
        let (curve, ends) = out?;
        let curve = self.curves.entry(key).or_insert(curve);
        let spec = &curve.spec;
        Some(ParamValue {
            name: spec.name.to_string(),
            unit: spec.unit.to_string(),
            value: (spec.to_physical)(curve.estimate),
            ci95_low: ends[0].map(spec.to_physical),
            ci95_high: ends[1].map(spec.to_physical),
            interval: Interval::Profile,
            on_bound: spec.bound_at(curve.estimate).map(|b| (b, spec.setting)),
        })
    }
}

/// A profile with its centre refitted (the reference every Δχ² is taken from is the least
/// P evaluated, so the centre is refitted by the same procedure as the trials).
fn start(ctx: &Ctx, c: usize, held: Held, engines: &mut Engines, work: &mut Work) -> Option<Curve> {
    let fit = ctx.fits.candidates[c].fit.as_ref()?;
    let (spec, estimate, sd) = match held {
        Held::Shared(j) => (
            fit.shared_params[j].clone(),
            fit.shared[j],
            fit.shared_cov.as_ref().map(|m| m[(j, j)]),
        ),
        Held::Web(w, j) => (
            fit.web_params[j].clone(),
            fit.theta[w].as_ref()?[j],
            fit.web_cov[w].as_ref().map(|m| m[(j, j)]),
        ),
    };
    let sd = sd.filter(|v| v.is_finite() && *v > 0.0).map(f64::sqrt);
    let centre = trial(ctx, c, held, estimate, &fit.theta, engines, work);
    centre.chi2?;
    Some(Curve {
        spec,
        estimate,
        sd,
        centre,
        sides: [(Vec::new(), false), (Vec::new(), false)],
    })
}

/// P(v): the candidate refitted with the held parameter at `v` on `engines`' webs (in
/// parallel), each from `warm` (by web index).
fn trial(
    ctx: &Ctx,
    c: usize,
    held: Held,
    v: f64,
    warm: &[Option<Vec<f64>>],
    engines: &mut Engines,
    work: &mut Work,
) -> Trial {
    let cand = ctx.candidates[c];
    let fit = ctx.fits.candidates[c]
        .fit
        .as_ref()
        .expect("a fitted candidate");
    let limits = ctx.limits;
    let mut shared = fit.shared.clone();
    let held_web = match held {
        Held::Shared(j) => {
            shared[j] = v;
            None
        }
        Held::Web(_, j) => Some((j, v)),
    };
    let results: Vec<(usize, Option<LmResult>)> = longest_first_mut(
        engines,
        |(_, e)| select::points(e),
        |_, (w, eng)| {
            let start = warm[*w].as_ref().or(fit.theta[*w].as_ref());
            let all: Vec<usize> = (0..eng.web.points.len()).collect();
            let r = start.map(|st| {
                let (it, tol) = (limits.full_iterations, limits.f_tol);
                select::fit_web_holding(cand, eng, st, &shared, &all, held_web, it, tol)
            });
            (*w, r)
        },
    );
    let mut chi2 = Some(0.0);
    let mut thetas = vec![None; ctx.fits.data.len()];
    for (w, r) in results {
        let Some(r) = r else {
            chi2 = None;
            continue;
        };
        work.evaluations += r.evaluations;
        if r.termination == Termination::FailedStart {
            chi2 = None;
            continue;
        }
        chi2 = chi2.map(|c| c + r.cost);
        thetas[w] = Some(r.theta);
    }
    Trial { v, chi2, thetas }
}

/// The next value to try outward on side `k` (0 below, 1 above) toward root `target`
/// (module doc); None when the estimate already sits on that side's bound.
fn next_trial(curve: &Curve, k: usize, target: f64) -> Option<f64> {
    let spec = &curve.spec;
    let dir = if k == 0 { -1.0 } else { 1.0 };
    let bound = if k == 0 { spec.lo } else { spec.hi };
    let room = (bound - curve.estimate) * dir;
    if room <= spec.x_tol {
        return None;
    }
    let pts = curve.roots(k);
    let dist = |v: f64| (v - curve.estimate).abs();
    let d = match pts.as_slice() {
        [] => return None,
        [_] => curve
            .sd
            .map_or(NO_COVARIANCE_STEP * (spec.hi - spec.lo), |sd| target * sd),
        [.., a, b] => {
            let (da, db) = (dist(a.0), dist(b.0));
            // The secant through the last two points in ρ, aimed beyond the target.
            let aim = if b.1 > a.1 {
                db + (OVERSHOOT * target - b.1) * (db - da) / (b.1 - a.1)
            } else {
                f64::INFINITY
            };
            aim.clamp(db * (1.0 + MIN_GROWTH), MAX_GROWTH * db)
        }
    };
    Some(curve.estimate + dir * d.min(room).max(spec.x_tol))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The search's scale is the least power of the step at or above s: it does not move
    /// with a change of s in its 7th digit (web4's scope on the paper's data read
    /// 1.0012793122 and 1.0012793502 before and after a new web1 log), never lies below
    /// s (to 1e-9 in its logarithm), and stays within one step of it.
    #[test]
    fn a_search_aims_at_the_next_power_of_its_step() {
        assert_eq!(search_scale(1.0), 1.0);
        assert_eq!(search_scale(0.5), 1.0);
        assert_eq!(search_scale(f64::NAN), 1.0);
        assert_eq!(search_scale(1.001_279_312_2), search_scale(1.001_279_350_2));
        assert!((search_scale(1.001_279_312_2) - SCALE_STEP).abs() < 1e-12);
        let p5 = SCALE_STEP.powi(5);
        assert!((search_scale(1.097) - p5).abs() < 1e-12);
        assert!((search_scale(p5) - p5).abs() < 1e-12, "a power is its own");
        let mut s: f64 = 1.0;
        while s < 30.0 {
            let q = search_scale(s);
            assert!(
                q >= s * (1.0 - 1e-8) && q < s * SCALE_STEP * (1.0 + 1e-8),
                "{s} -> {q}"
            );
            s *= 1.003_7;
        }
    }

    /// The interval of the profile `p` searched by [`Curve::end`] (no solver), with the
    /// trials each side took.
    /// A profile of `p` about `est`, its centre evaluated, no trial yet (no solver).
    fn curve(p: &dyn Fn(f64) -> f64, est: f64, sd: Option<f64>, range: (f64, f64)) -> Curve {
        Curve {
            spec: ParamSpec::plain(range.0, range.1),
            estimate: est,
            sd,
            centre: Trial {
                v: est,
                chi2: Some(p(est)),
                thetas: Vec::new(),
            },
            sides: [(Vec::new(), false), (Vec::new(), false)],
        }
    }

    /// `p` as the trials' evaluation.
    fn evaluate(p: &dyn Fn(f64) -> f64) -> impl FnMut(f64, &[Option<Vec<f64>>]) -> Trial + '_ {
        move |v, _| Trial {
            v,
            chi2: Some(p(v)),
            thetas: Vec::new(),
        }
    }

    /// The interval of the profile `p` searched by [`Curve::end`] (no solver), with the
    /// trials each side took.
    fn search(
        p: &dyn Fn(f64) -> f64,
        est: f64,
        sd: Option<f64>,
        range: (f64, f64),
        target: f64,
    ) -> ([Option<f64>; 2], [usize; 2]) {
        let mut curve = curve(p, est, sd, range);
        let mut eval = evaluate(p);
        let ends = [0, 1].map(|k| curve.end(k, target, &mut eval));
        (ends, [0, 1].map(|k| curve.sides[k].0.len()))
    }

    #[test]
    fn a_quadratic_profile_gives_the_closed_form_interval() {
        // P = (v − 2)²/0.25: the ends at Δχ² = z² lie at 2 ± z · 0.5, whatever the first
        // trial (a Wald guess 3× too small, or none).
        let p = |v: f64| (v - 2.0f64).powi(2) / 0.25 + 7.0;
        for sd in [Some(0.5), Some(0.17), None] {
            let ([lo, hi], n) = search(&p, 2.0, sd, (-10.0, 10.0), Z95);
            let (lo, hi) = (lo.unwrap(), hi.unwrap());
            let half = Z95 * 0.5;
            assert!((lo - (2.0 - half)).abs() < 1e-2, "{sd:?} {lo}");
            assert!((hi - (2.0 + half)).abs() < 1e-2, "{sd:?} {hi}");
            assert!(n.iter().all(|n| *n <= MAX_TRIALS), "{n:?}");
            // From the Wald guess of a quadratic the first trial lands on the end (a
            // second one brackets it when rounding leaves the first just short).
            if sd == Some(0.5) {
                assert!((lo - (2.0 - half)).abs() < 1e-9, "{lo}");
                assert!((hi - (2.0 + half)).abs() < 1e-9, "{hi}");
                assert!(n.iter().all(|n| *n <= 2), "{n:?}");
            }
        }
    }

    #[test]
    fn a_skewed_profile_gives_the_likelihood_ratio_ends_not_the_wald_ones() {
        // P = 40 (ln v)²: the profile of a parameter fitted in the log, seen in v. The
        // ends are v = exp(∓1.96/√40), asymmetric about the estimate 1; Wald's from the
        // curvature at 1 (sd = 1/√80 in v) would be symmetric.
        let p = |v: f64| 40.0 * v.ln().powi(2);
        let ([lo, hi], _) = search(&p, 1.0, Some(1.0 / 80f64.sqrt()), (0.01, 100.0), Z95);
        let (el, eh) = ((-Z95 / 40f64.sqrt()).exp(), (Z95 / 40f64.sqrt()).exp());
        assert!((lo.unwrap() - el).abs() < 2e-3 * el, "{lo:?} against {el}");
        assert!((hi.unwrap() - eh).abs() < 2e-3 * eh, "{hi:?} against {eh}");
        assert!(eh - 1.0 > 1.0 - el + 0.05, "the closed form is asymmetric");
    }

    #[test]
    fn an_end_below_the_scale_searched_comes_from_its_trials() {
        // The skewed profile searched at the scale's step above s = 1.0013 (as prepared),
        // then asked at s itself: the trials already bracket it (no refit more) and the
        // ends are the closed form's at s.
        let p = |v: f64| 40.0 * v.ln().powi(2);
        let s = 1.001_279_3;
        let mut curve = curve(&p, 1.0, Some(1.0 / 80f64.sqrt()), (0.01, 100.0));
        let mut eval = evaluate(&p);
        for k in 0..2 {
            curve.end(k, Z95 * search_scale(s), &mut eval);
        }
        let trials = [0, 1].map(|k| curve.sides[k].0.len());
        let ends = [0, 1].map(|k| curve.end(k, Z95 * s, &mut eval).unwrap());
        assert_eq!(
            trials,
            [0, 1].map(|k| curve.sides[k].0.len()),
            "no refit more"
        );
        let h = Z95 * s / 40f64.sqrt();
        let (el, eh) = ((-h).exp(), h.exp());
        assert!((ends[0] - el).abs() < 2e-3 * el, "{} against {el}", ends[0]);
        assert!((ends[1] - eh).abs() < 2e-3 * eh, "{} against {eh}", ends[1]);
    }

    #[test]
    fn a_trial_below_the_centre_moves_every_end() {
        // The full fit stopped 1.2 sd short of the optimum of P = (v − 2)²/0.25 (P 1.44 at
        // the centre; contact-gt's σ at web5 on the paper's data stopped 0.69 short): the
        // trials find a lower P, and the second pass (as `prepare` runs it) takes both ends
        // from the least P found, P_min, at 2 ± 0.5 √(1.96² + P_min). They are not the
        // closed form's 2 ± 0.98 (no trial lands on the optimum), but nearer it than the
        // centre's reference would put them (2 ± 0.5 √(1.96² + 1.44)).
        let p = |v: f64| (v - 2.0f64).powi(2) / 0.25;
        let mut curve = curve(&p, 2.6, Some(0.5), (-10.0, 10.0));
        let mut eval = evaluate(&p);
        let mut ends = [None; 2];
        for _ in 0..2 {
            for (k, e) in ends.iter_mut().enumerate() {
                *e = curve.end(k, Z95, &mut eval);
            }
        }
        let min = curve.minimum().unwrap();
        assert!(
            min < 0.5 * p(2.6),
            "a lower P found: {min} against {}",
            p(2.6)
        );
        let half = |m: f64| 0.5 * (Z95 * Z95 + m).sqrt();
        let (lo, hi) = (ends[0].unwrap(), ends[1].unwrap());
        assert!(
            (lo - (2.0 - half(min))).abs() < 0.01,
            "{lo} against {}",
            2.0 - half(min)
        );
        assert!(
            (hi - (2.0 + half(min))).abs() < 0.01,
            "{hi} against {}",
            2.0 + half(min)
        );
        let exact = 0.5 * Z95;
        assert!(half(min) - exact < half(p(2.6)) - exact);
    }

    #[test]
    fn an_end_beyond_the_bound_is_open_and_one_inside_closes() {
        // The estimate 1.995 near the bound 2 of a flat-topped profile: the upper end is
        // open, the lower one closes at 1.995 − 1.96 · 0.2.
        let p = |v: f64| ((v - 1.995f64) / 0.2).powi(2);
        let ([lo, hi], _) = search(&p, 1.995, Some(0.2), (0.5, 2.0), Z95);
        assert!(hi.is_none());
        assert!((lo.unwrap() - (1.995 - Z95 * 0.2)).abs() < 1e-9);
        // An estimate on the bound itself: nothing to search on that side.
        let p = |v: f64| ((v - 2.0f64) / 0.2).powi(2);
        let ([lo, hi], n) = search(&p, 2.0, Some(0.2), (0.5, 2.0), Z95);
        assert!(hi.is_none() && lo.is_some() && n[1] == 0);
    }

    #[test]
    fn a_profile_that_never_rises_enough_stays_open() {
        // Δχ² ≤ 1 over the whole range: both ends open, within MAX_TRIALS per side.
        let p = |v: f64| 1.0 - (-(v * v)).exp();
        let ([lo, hi], n) = search(&p, 0.0, Some(0.3), (-5.0, 5.0), Z95);
        assert!(lo.is_none() && hi.is_none() && n.iter().all(|n| *n <= MAX_TRIALS));
    }

    #[test]
    fn a_cliff_far_inside_the_first_trial_is_narrowed_to_its_end() {
        // Flat to v = 1, then Δχ² = 1000 (v − 1)²: the end is 1 + 1.96/√1000. A Wald
        // guess 40× too wide puts the first trial at ρ ≈ 90; the safeguarded false
        // position narrows the bracket to the end within MAX_TRIALS.
        let p = |v: f64| {
            if v < 1.0 {
                0.0
            } else {
                1000.0 * (v - 1.0f64).powi(2)
            }
        };
        let ([_, hi], n) = search(&p, 0.0, Some(2.0), (-5.0, 5.0), Z95);
        let want = 1.0 + Z95 / 1000f64.sqrt();
        assert!(
            (hi.unwrap() - want).abs() < 0.01 * want,
            "{hi:?} against {want}, {n:?}"
        );
        assert!(n[1] <= MAX_TRIALS);
    }
}
