//! The candidate models of the diagnosis: the baseline, the catalogue of physical
//! extensions and the rival `free-mu0`, each a [`Candidate`] that predicts what the tester
//! reports at a web's test points from its parameters.
//!
//! **Exogenous inputs.** Every prediction is the model's own: the tester's rule with the
//! exit tension Te of the point held, Ta = (Te + Ti)/2 and μ iterated to a fixed point
//! (`Simulator::solve_test_point` without a measured μ; `entry-tension` solves its
//! tension field from Te). A point's measured μd never enters its prediction, only the
//! logged or design quantities of the point (speed, exit tension, width, temperature,
//! pressure) and the web's catalog entry and μ0.
//!
//! A candidate states its per-web parameters (fit coordinates, bounds, finite-difference
//! steps), the parameters it shares across webs, and how it is *probed* at the baseline's
//! fit ([`Probe`]): for the decision rule ([`super::evidence`]) each candidate's change
//! of the prediction at the baseline's fitted α, β is evaluated along a ladder of values
//! of its own parameter (none for a switch). Solves are cached in a [`WebEngine`] per
//! parameter vector, so a probe that the fit visits again costs nothing.
//!
//! The catalogue (model notes, "Extensions"): `entry-tension`, `side-leakage` (each
//! point's logged width) and `inertia` are switches; `friction-load` (μ = μ0 (T/Tref)^(n−1),
//! Tref the tension of the low-speed test, n shared by the webs), `permeability` (k per web,
//! fitted as ln k), `air-temperature` (Sutherland air from each point's logged temperature
//! and pressure: a switch), `contact-gt` (Greenwood–Tripp σ and K per web in place of
//! α, β). The rival `free-mu0` (μ0 free per web: the low-speed test does not carry over
//! to the tester) is not a cause the rule names; a cause it explains as well is reported
//! as confounded with it.

use std::collections::HashMap;

use super::data::{Point, WebData};
use super::evidence::Shape;
use super::memo::{Memo, Namespace};
use crate::physics::params::{GT_CUTOFF, GT_F52_COEFFICIENT, GT_F52_EXPONENT};
use crate::physics::{
    Air, Case, Continuation, Extension, FrictionLoad as FrictionLaw, GreenwoodTripp, Parabolic,
    Simulator, TensionRule, TestPoint,
};

/// What a candidate is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Hypothesis {
    Baseline,
    /// A catalogue extension: a cause the rule can name.
    Cause(Extension),
    /// μ0 free per web (a rival explanation, never named).
    FreeMu0,
}

impl Hypothesis {
    pub fn id(self) -> &'static str {
        match self {
            Hypothesis::Baseline => "baseline",
            Hypothesis::Cause(e) => e.id(),
            Hypothesis::FreeMu0 => "free-mu0",
        }
    }

    /// A cause the rule tests and can name.
    pub fn is_cause(self) -> bool {
        matches!(self, Hypothesis::Cause(_))
    }

    /// A rival only (`free-mu0`): a named cause must be told apart from it whether or not
    /// it is testable ([`crate::diagnose::evidence::is_rival`]).
    pub fn always_rival(self) -> bool {
        self == Hypothesis::FreeMu0
    }
}

/// One fitted parameter, in fit coordinates.
#[derive(Debug, Clone)]
pub struct ParamSpec {
    pub name: &'static str,
    /// Unit of the physical value (after `to_physical`).
    pub unit: &'static str,
    pub lo: f64,
    pub hi: f64,
    /// Forward-difference step (fit coordinates).
    pub fd_step: f64,
    /// Step tolerance (fit coordinates).
    pub x_tol: f64,
    /// Fit coordinate → physical value.
    pub to_physical: fn(f64) -> f64,
    /// The pipeline setting that sets the allowed range ("" where it is fixed).
    pub setting: &'static str,
}

impl ParamSpec {
    /// A plain parameter on [lo, hi] in its own units, for the fits' unit tests.
    #[cfg(test)]
    pub(crate) fn plain(lo: f64, hi: f64) -> Self {
        Self {
            name: "x",
            unit: "1",
            lo,
            hi,
            fd_step: 1e-6,
            x_tol: 1e-12,
            to_physical: |v| v,
            setting: "",
        }
    }

    /// Within 0.1 % of the allowed range from either bound.
    pub fn at_bound(&self, v: f64) -> bool {
        self.bound_at(v).is_some()
    }

    /// The bound of the allowed range that `v` sits on (within 0.1 % of the range), as a
    /// physical value.
    pub fn bound_at(&self, v: f64) -> Option<f64> {
        let w = 1e-3 * (self.hi - self.lo);
        [self.lo, self.hi]
            .into_iter()
            .find(|b| (v - b).abs() < w)
            .map(self.to_physical)
    }
}

/// Contact parameters in fit coordinates: α in µm and ln β.
pub fn contact_params(alpha_um: [f64; 2], beta_pa: [f64; 2]) -> Vec<ParamSpec> {
    vec![
        ParamSpec {
            name: "alpha",
            unit: "m",
            lo: alpha_um[0],
            hi: alpha_um[1],
            fd_step: 1e-3,
            x_tol: 1e-4,
            to_physical: |v| v * 1e-6,
            setting: "[fit] alpha_um",
        },
        ParamSpec {
            name: "beta",
            unit: "Pa",
            lo: beta_pa[0].ln(),
            hi: beta_pa[1].ln(),
            fd_step: 1e-3,
            x_tol: 1e-4,
            to_physical: f64::exp,
            setting: "[fit] beta_Pa",
        },
    ]
}

/// How a candidate is probed at the baseline's fit: the shape of its family and the
/// ladder of values of its own parameter (physical units), in order of strength.
#[derive(Debug, Clone)]
pub struct Probe {
    pub shape: Shape,
    /// Physical values of the candidate's parameter (empty: a switch or linear family).
    pub values: Vec<f64>,
    /// Name and unit of the strength that detectability is stated in.
    pub strength: &'static str,
    pub strength_unit: &'static str,
}

/// Solves of one web under a candidate's cases, the tester's reading cached per parameter
/// vector; one simulator per web, its case replaced per point (`set_case` keeps warm
/// starts on the same grid), each point seeded from its own last converged state.
///
/// With a memo ([`WebEngine::memoised`]) a reading the memo holds is not solved. A solve
/// depends on the warm starts the engine's earlier solves left, so the cases of every
/// reading answered by the memo are kept, and before the first solve after them they are
/// solved again in order: the engine then stands where it would have stood without the
/// memo, and every reading it gives is the one a run without the memo gives, bit for bit:
/// a key names the engine's role, its web and every reading before it ([`Namespace`]), so
/// the memo answers only readings solved after the same warm starts.
pub struct WebEngine<'a> {
    pub web: &'a WebData,
    sim: Option<Simulator>,
    warm: Vec<Option<Continuation>>,
    cache: HashMap<Vec<u64>, Option<Vec<f64>>>,
    /// The run's memo and this engine's namespace (None: this engine's own cache only).
    memo: Option<(&'a Memo, Namespace)>,
    /// Cases of the readings the memo answered since the last solve, in order.
    unsolved: Vec<Vec<Option<Case>>>,
    pub solves: usize,
    pub failed_solves: usize,
}

impl<'a> WebEngine<'a> {
    pub fn new(web: &'a WebData) -> Self {
        Self {
            web,
            sim: None,
            warm: vec![None; web.points.len()],
            cache: HashMap::new(),
            memo: None,
            unsolved: Vec::new(),
            solves: 0,
            failed_solves: 0,
        }
    }

    /// An engine on `web` that reads and fills `memo` under `role` (the candidate's id,
    /// and what else makes this engine's sequence of readings its own: [`Namespace`]).
    pub fn memoised(web: &'a WebData, memo: &'a Memo, role: &str) -> Self {
        Self {
            memo: Some((memo, Namespace::new(role, web))),
            ..Self::new(web)
        }
    }

    /// What the tester reports at every point, each point solved under `case_at(point)`
    /// with the exit tension held (`key` identifies the parameters: the cache). None when
    /// a case is invalid or a point failed.
    pub fn tester(
        &mut self,
        key: &[f64],
        case_at: &dyn Fn(&Point) -> Option<Case>,
    ) -> Option<Vec<f64>> {
        let key: Vec<u64> = key.iter().map(|v| v.to_bits()).collect();
        if let Some(r) = self.cache.get(&key) {
            return r.clone();
        }
        let cases: Vec<Option<Case>> = self.web.points.iter().map(case_at).collect();
        // The memo answers only while this engine's history is the previous run's.
        let kept = self.memo.as_mut().map(|(m, ns)| (*m, ns.next(&key)));
        if let Some(r) = kept.and_then(|(m, k)| m.get(&k)) {
            self.unsolved.push(cases);
            self.cache.insert(key, r.clone());
            return r;
        }
        for earlier in std::mem::take(&mut self.unsolved) {
            self.tester_solve(&earlier);
        }
        let r = self.tester_solve(&cases);
        if let Some((m, k)) = kept {
            m.put(k, r.clone());
        }
        self.cache.insert(key, r.clone());
        r
    }

    /// The tester's reading with point i solved under `cases[i]`.
    fn tester_solve(&mut self, cases: &[Option<Case>]) -> Option<Vec<f64>> {
        let web = self.web;
        let mut out = Vec::with_capacity(web.points.len());
        for (i, p) in web.points.iter().enumerate() {
            let case = cases[i].clone()?;
            if self.sim.is_none() {
                // Free spans sized for the lowest tension on the wrap: the entry tension at
                // twice μ0 (the fixed point's own cap), from design quantities only.
                let theta = case.roller.wrap_angle;
                let t_min = web
                    .points
                    .iter()
                    .map(|q| q.at.exit_tension * (-2.0 * web.mu0 * theta).exp())
                    .fold(f64::INFINITY, f64::min);
                self.sim =
                    Simulator::with_min_tension(case.clone(), TensionRule::ExitHeld(t_min), t_min)
                        .ok();
                if let Some(s) = self.sim.as_mut() {
                    s.keep_profiles(false);
                }
            }
            let sim = self.sim.as_mut()?;
            if sim.model.case != case && sim.set_case(case).is_err() {
                return None;
            }
            if let Some(w) = &self.warm[i] {
                sim.seed(w.clone());
            }
            self.solves += 1;
            match sim.solve_test_point(&TestPoint {
                speed: p.speed,
                exit_tension: p.at.exit_tension,
                measured_mu: None,
            }) {
                Ok(pt) if pt.mu_tester.is_finite() => {
                    self.warm[i] = sim.state().cloned();
                    out.push(pt.mu_tester);
                }
                _ => {
                    self.failed_solves += 1;
                    sim.reset();
                    return None;
                }
            }
        }
        Some(out)
    }
}

/// A model the diagnosis can fit and compare.
pub trait Candidate: Sync {
    fn hypothesis(&self) -> Hypothesis;
    /// Identifier: `baseline`, a catalogue entry or `free-mu0`.
    fn id(&self) -> &'static str {
        self.hypothesis().id()
    }
    /// Per-web parameters (the contact law's first).
    fn web_params(&self) -> Vec<ParamSpec>;
    /// Parameters shared by every web of the dataset (none unless a candidate says so).
    fn shared_params(&self) -> Vec<ParamSpec> {
        Vec::new()
    }
    /// Starting values of the shared parameters.
    fn shared_start(&self) -> Vec<f64> {
        Vec::new()
    }
    /// Starting per-web parameters from the baseline's fitted (α, ln β) (default: the
    /// baseline's, with any further parameter at 0).
    fn web_start(&self, _w: &WebData, baseline: &[f64]) -> Vec<f64> {
        let mut v = baseline.to_vec();
        v.resize(self.web_params().len(), 0.0);
        v
    }
    /// Alternative starting points (the best by χ² at the start is used; default: only
    /// `web_start`).
    fn web_starts(&self, w: &WebData, baseline: &[f64]) -> Vec<Vec<f64>> {
        vec![self.web_start(w, baseline)]
    }
    /// Index of the first per-web parameter reported at a web's scope (the contact law's
    /// α, β are reported by `fit`).
    fn reported_web_params(&self) -> usize {
        2
    }
    /// Model μd at every point of the web.
    fn predict(&self, eng: &mut WebEngine, web: &[f64], shared: &[f64]) -> Option<Vec<f64>>;
    /// How the rule probes the candidate.
    fn probe(&self) -> Probe;
    /// (web, shared) parameters of the candidate at the baseline's fitted (α, ln β) with
    /// its own parameter at ladder value `value` (None: a switch, or the unit coefficient
    /// of a linear family).
    fn at_baseline(&self, w: &WebData, base: &[f64], value: Option<f64>) -> (Vec<f64>, Vec<f64>);
}

fn contact(web: &[f64]) -> (f64, f64) {
    (web[0] * 1e-6, web[1].exp())
}

/// The web's case under parabolic contact (α, β) from fit coordinates.
fn parabolic_case(w: &WebData, web: &[f64]) -> Option<Case> {
    let (alpha, beta) = contact(web);
    let mut c = w.case.clone();
    c.contact = Parabolic::try_new(alpha, beta).ok()?.into();
    Some(c)
}

/// What a switch's strength measures (`detectable_strength_of` of a switch): a switch has
/// no parameter, so its detectable strength is a multiple of its modelled effect.
pub const SWITCH_STRENGTH: &str = "fraction of the modelled effect";

const SWITCH: Probe = Probe {
    shape: Shape::Switch,
    values: Vec::new(),
    strength: SWITCH_STRENGTH,
    strength_unit: "1",
};

/// The paper's model.
pub struct Baseline {
    pub alpha_um: [f64; 2],
    pub beta_pa: [f64; 2],
}

impl Candidate for Baseline {
    fn hypothesis(&self) -> Hypothesis {
        Hypothesis::Baseline
    }
    fn web_params(&self) -> Vec<ParamSpec> {
        contact_params(self.alpha_um, self.beta_pa)
    }
    fn predict(&self, eng: &mut WebEngine, web: &[f64], _: &[f64]) -> Option<Vec<f64>> {
        let c = parabolic_case(eng.web, web)?;
        eng.tester(web, &|_| Some(c.clone()))
    }
    fn probe(&self) -> Probe {
        SWITCH
    }
    fn at_baseline(&self, _: &WebData, base: &[f64], _: Option<f64>) -> (Vec<f64>, Vec<f64>) {
        (base.to_vec(), Vec::new())
    }
}

/// `friction-load`: μ0 depends on the normal load, μ = μ0 (T/Tref)^(n−1), n shared.
pub struct FrictionLoad {
    pub alpha_um: [f64; 2],
    pub beta_pa: [f64; 2],
    /// Allowed range of n.
    pub exponent: [f64; 2],
}

/// Ladder of the friction-load exponent: denser near the baseline's n = 1.
const EXPONENT_LADDER: [f64; 12] = [
    0.2, 0.4, 0.6, 0.75, 0.85, 0.93, 1.07, 1.15, 1.3, 1.5, 1.75, 2.0,
];

impl Candidate for FrictionLoad {
    fn hypothesis(&self) -> Hypothesis {
        Hypothesis::Cause(Extension::FrictionLoad)
    }
    fn web_params(&self) -> Vec<ParamSpec> {
        contact_params(self.alpha_um, self.beta_pa)
    }
    fn shared_params(&self) -> Vec<ParamSpec> {
        vec![ParamSpec {
            name: "n",
            unit: "1",
            lo: self.exponent[0],
            hi: self.exponent[1],
            fd_step: 1e-4,
            x_tol: 1e-5,
            to_physical: |v| v,
            setting: "[diagnose] exponent",
        }]
    }
    fn shared_start(&self) -> Vec<f64> {
        vec![1.0]
    }
    fn predict(&self, eng: &mut WebEngine, web: &[f64], shared: &[f64]) -> Option<Vec<f64>> {
        let w = eng.web;
        let tref = w.mu0_reference_tension?;
        let mut c = parabolic_case(w, web)?;
        c.extensions.friction_load = Some(FrictionLaw::try_new(shared[0], tref).ok()?);
        let key = [web[0], web[1], shared[0]];
        eng.tester(&key, &|_| Some(c.clone()))
    }
    fn probe(&self) -> Probe {
        Probe {
            shape: Shape::Shared { through_zero: true },
            values: EXPONENT_LADDER
                .iter()
                .copied()
                .filter(|n| (self.exponent[0]..=self.exponent[1]).contains(n))
                .collect(),
            strength: "n",
            strength_unit: "1",
        }
    }
    fn at_baseline(&self, _: &WebData, base: &[f64], value: Option<f64>) -> (Vec<f64>, Vec<f64>) {
        (base.to_vec(), vec![value.unwrap_or(1.0)])
    }
}

/// `air-temperature`: Sutherland viscosity and mean free path per point from the logged
/// temperature and pressure ([`Air::from_conditions`]; standard air where not logged).
pub struct AirTemperature {
    pub alpha_um: [f64; 2],
    pub beta_pa: [f64; 2],
}

impl Candidate for AirTemperature {
    fn hypothesis(&self) -> Hypothesis {
        Hypothesis::Cause(Extension::AirTemperature)
    }
    fn web_params(&self) -> Vec<ParamSpec> {
        contact_params(self.alpha_um, self.beta_pa)
    }
    fn predict(&self, eng: &mut WebEngine, web: &[f64], _: &[f64]) -> Option<Vec<f64>> {
        let base = parabolic_case(eng.web, web)?;
        eng.tester(web, &|p| {
            let mut c = base.clone();
            if let Some(t) = p.at.temperature_c {
                c.air = Air::from_conditions(t, p.at.pressure_pa.unwrap_or(101_325.0)).ok()?;
            }
            Some(c)
        })
    }
    fn probe(&self) -> Probe {
        SWITCH
    }
    fn at_baseline(&self, _: &WebData, base: &[f64], _: Option<f64>) -> (Vec<f64>, Vec<f64>) {
        (base.to_vec(), Vec::new())
    }
}

/// A catalogue entry without a parameter of its own: the parabolic case with one
/// extension switched on (`entry-tension`, `side-leakage`, `inertia`).
pub struct Switched {
    pub extension: Extension,
    pub alpha_um: [f64; 2],
    pub beta_pa: [f64; 2],
}

impl Candidate for Switched {
    fn hypothesis(&self) -> Hypothesis {
        Hypothesis::Cause(self.extension)
    }
    fn web_params(&self) -> Vec<ParamSpec> {
        contact_params(self.alpha_um, self.beta_pa)
    }
    fn predict(&self, eng: &mut WebEngine, web: &[f64], _: &[f64]) -> Option<Vec<f64>> {
        let mut base = parabolic_case(eng.web, web)?;
        match self.extension {
            Extension::EntryTension => base.extensions.entry_tension = true,
            Extension::SideLeakage => base.extensions.side_leakage = true,
            Extension::Inertia => base.extensions.inertia = true,
            other => unreachable!("not a switched extension: {other}"),
        }
        let leak = self.extension == Extension::SideLeakage;
        eng.tester(web, &|p| {
            let mut c = base.clone();
            if leak {
                c.web.width = p.at.web_width_m;
            }
            Some(c)
        })
    }
    fn probe(&self) -> Probe {
        SWITCH
    }
    fn at_baseline(&self, _: &WebData, base: &[f64], _: Option<f64>) -> (Vec<f64>, Vec<f64>) {
        (base.to_vec(), Vec::new())
    }
}

/// `permeability`: Darcy through-flow of a porous web, k per web (fit coordinate ln k).
pub struct Permeability {
    pub alpha_um: [f64; 2],
    pub beta_pa: [f64; 2],
    /// Allowed range of k (m²).
    pub k_m2: [f64; 2],
    /// Starting k (m²) where the catalog gives none.
    pub k_start: f64,
}

impl Candidate for Permeability {
    fn hypothesis(&self) -> Hypothesis {
        Hypothesis::Cause(Extension::Permeability)
    }
    fn web_params(&self) -> Vec<ParamSpec> {
        let mut v = contact_params(self.alpha_um, self.beta_pa);
        v.push(ParamSpec {
            name: "k",
            unit: "m^2",
            lo: self.k_m2[0].ln(),
            hi: self.k_m2[1].ln(),
            fd_step: 1e-2,
            x_tol: 1e-3,
            to_physical: f64::exp,
            setting: "[diagnose] permeability_m2",
        });
        v
    }
    fn web_start(&self, w: &WebData, baseline: &[f64]) -> Vec<f64> {
        let k = w
            .catalog
            .permeability_m2
            .filter(|k| *k > 0.0)
            .unwrap_or(self.k_start)
            .clamp(self.k_m2[0], self.k_m2[1]);
        vec![baseline[0], baseline[1], k.ln()]
    }
    fn web_starts(&self, w: &WebData, baseline: &[f64]) -> Vec<Vec<f64>> {
        // k changes μd only above a web-dependent threshold: start from the best of a
        // coarse scan over the allowed decades (and the catalog's k).
        let mut v = vec![self.web_start(w, baseline)];
        let (lo, hi) = (self.k_m2[0].ln(), self.k_m2[1].ln());
        for j in 0..4 {
            let t = (j as f64 + 0.5) / 4.0;
            v.push(vec![baseline[0], baseline[1], lo + t * (hi - lo)]);
        }
        v
    }
    fn predict(&self, eng: &mut WebEngine, web: &[f64], _: &[f64]) -> Option<Vec<f64>> {
        let mut c = parabolic_case(eng.web, web)?;
        c.extensions.permeability = Some(web[2].exp());
        eng.tester(web, &|_| Some(c.clone()))
    }
    fn probe(&self) -> Probe {
        // Half decades over the allowed range.
        let (lo, hi) = (self.k_m2[0].log10(), self.k_m2[1].log10());
        let steps = ((hi - lo) * 2.0).round().max(1.0) as usize;
        Probe {
            shape: Shape::PerWeb { through_zero: true },
            values: (0..=steps)
                .map(|j| 10f64.powf(lo + (hi - lo) * j as f64 / steps as f64))
                .collect(),
            strength: "k",
            strength_unit: "m^2",
        }
    }
    fn at_baseline(&self, _: &WebData, base: &[f64], value: Option<f64>) -> (Vec<f64>, Vec<f64>) {
        let k = value.unwrap_or(self.k_m2[0]);
        (vec![base[0], base[1], k.ln()], Vec::new())
    }
}

/// `contact-gt`: the Greenwood–Tripp law P = K F5/2(h/σ) in place of the parabolic one,
/// σ and K per web (fit coordinates σ in µm and ln K). The fit starts from the measured
/// composite Sq where both surfaces were measured, else from the Greenwood–Tripp law
/// that carries the same loads at the same clearances as the baseline's parabolic law at
/// the wrap load T/R and at 5 % of it. The probe follows σ with K matched so that the
/// law carries the wrap load at the parabolic law's clearance.
pub struct ContactGt {
    /// Allowed range of σ (µm).
    pub sigma_um: [f64; 2],
    /// Allowed range of K (Pa).
    pub scale_pa: [f64; 2],
}

/// Greenwood–Tripp (K, σ) carrying loads `p1`, `p2` (Pa) at clearances `h1`, `h2` (m).
fn gt_through(p1: f64, h1: f64, p2: f64, h2: f64) -> Option<(f64, f64)> {
    let u = |p: f64| (p / GT_F52_COEFFICIENT).powf(1.0 / GT_F52_EXPONENT);
    let (u1, u2) = (u(p1), u(p2));
    // h = σ (4 − c u) with c = K^(−1/B).
    let c = GT_CUTOFF * (h1 - h2) / (h1 * u2 - h2 * u1);
    let sigma = h1 / (GT_CUTOFF - c * u1);
    (c > 0.0 && sigma > 0.0).then(|| (c.powf(-GT_F52_EXPONENT), sigma))
}

/// K (Pa) of the Greenwood–Tripp law of roughness σ that carries `load` (Pa) at clearance
/// `h` (m); the clearance is kept at least σ/4 below the law's cut-off 4σ.
pub fn gt_scale_through(load: f64, h: f64, sigma: f64) -> f64 {
    let t = (GT_CUTOFF - h / sigma).max(0.25);
    load / (GT_F52_COEFFICIENT * t.powf(GT_F52_EXPONENT))
}

/// Ladder of σ (µm) of the contact-gt probe.
const SIGMA_LADDER_UM: [f64; 10] = [0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0];

impl ContactGt {
    /// The web's wrap load T/R (Pa) at its highest exit-tension set point.
    fn wrap_load(w: &WebData) -> f64 {
        w.points
            .iter()
            .map(|p| p.at.exit_tension)
            .fold(0.0, f64::max)
            / w.case.roller.radius
    }
}

impl Candidate for ContactGt {
    fn hypothesis(&self) -> Hypothesis {
        Hypothesis::Cause(Extension::ContactGt)
    }
    fn web_params(&self) -> Vec<ParamSpec> {
        vec![
            ParamSpec {
                name: "sigma",
                unit: "m",
                lo: self.sigma_um[0],
                hi: self.sigma_um[1],
                fd_step: 1e-3,
                x_tol: 1e-4,
                to_physical: |v| v * 1e-6,
                setting: "[diagnose] gt_sigma_um",
            },
            ParamSpec {
                name: "K",
                unit: "Pa",
                lo: self.scale_pa[0].ln(),
                hi: self.scale_pa[1].ln(),
                fd_step: 1e-3,
                x_tol: 1e-4,
                to_physical: f64::exp,
                setting: "[diagnose] gt_scale_pa",
            },
        ]
    }
    fn reported_web_params(&self) -> usize {
        0
    }
    fn web_start(&self, w: &WebData, baseline: &[f64]) -> Vec<f64> {
        let (alpha, beta) = contact(baseline);
        let law = Parabolic { alpha, beta };
        let p1 = Self::wrap_load(w);
        let p2 = 0.05 * p1;
        let through = gt_through(p1, law.clearance_at(p1), p2, law.clearance_at(p2));
        let (k, sigma) = match (w.composite_sq, through) {
            (Some(sq), _) => (gt_scale_through(p1, law.clearance_at(p1), sq), sq),
            (None, Some(ks)) => ks,
            (None, None) => (1e5, alpha / GT_CUTOFF),
        };
        let sigma_um = (sigma * 1e6).clamp(self.sigma_um[0], self.sigma_um[1]);
        let ln_k = k.ln().clamp(self.scale_pa[0].ln(), self.scale_pa[1].ln());
        vec![sigma_um, ln_k]
    }
    fn predict(&self, eng: &mut WebEngine, web: &[f64], _: &[f64]) -> Option<Vec<f64>> {
        let mut c = eng.web.case.clone();
        c.contact = GreenwoodTripp::try_new(web[1].exp(), web[0] * 1e-6)
            .ok()?
            .into();
        eng.tester(web, &|_| Some(c.clone()))
    }
    fn probe(&self) -> Probe {
        Probe {
            shape: Shape::PerWeb {
                through_zero: false,
            },
            values: SIGMA_LADDER_UM
                .iter()
                .map(|s| s * 1e-6)
                .filter(|s| (self.sigma_um[0] * 1e-6..=self.sigma_um[1] * 1e-6).contains(s))
                .collect(),
            strength: "sigma",
            strength_unit: "m",
        }
    }
    fn at_baseline(&self, w: &WebData, base: &[f64], value: Option<f64>) -> (Vec<f64>, Vec<f64>) {
        let (alpha, beta) = contact(base);
        let law = Parabolic { alpha, beta };
        let sigma = value.unwrap_or(alpha / GT_CUTOFF);
        let load = Self::wrap_load(w);
        let k = gt_scale_through(load, law.clearance_at(load), sigma)
            .clamp(self.scale_pa[0], self.scale_pa[1]);
        (vec![sigma * 1e6, k.ln()], Vec::new())
    }
}

/// The rival `free-mu0`: μ0 free per web, as a factor s on the low-speed test's μ0.
pub struct FreeMu0 {
    pub alpha_um: [f64; 2],
    pub beta_pa: [f64; 2],
}

/// Step of the μ0 factor along which the free-mu0 direction is taken.
const MU0_STEP: f64 = 0.05;

impl Candidate for FreeMu0 {
    fn hypothesis(&self) -> Hypothesis {
        Hypothesis::FreeMu0
    }
    fn web_params(&self) -> Vec<ParamSpec> {
        let mut v = contact_params(self.alpha_um, self.beta_pa);
        v.push(ParamSpec {
            name: "mu0_factor",
            unit: "1",
            lo: 0.25,
            hi: 4.0,
            fd_step: 1e-4,
            x_tol: 1e-5,
            to_physical: |v| v,
            setting: "",
        });
        v
    }
    fn web_start(&self, _: &WebData, baseline: &[f64]) -> Vec<f64> {
        vec![baseline[0], baseline[1], 1.0]
    }
    fn predict(&self, eng: &mut WebEngine, web: &[f64], _: &[f64]) -> Option<Vec<f64>> {
        let mut c = parabolic_case(eng.web, web)?;
        c.mu0 *= web[2];
        eng.tester(web, &|_| Some(c.clone()))
    }
    fn probe(&self) -> Probe {
        Probe {
            shape: Shape::Linear,
            values: Vec::new(),
            strength: "mu0 factor - 1",
            strength_unit: "1",
        }
    }
    fn at_baseline(&self, _: &WebData, base: &[f64], _: Option<f64>) -> (Vec<f64>, Vec<f64>) {
        (vec![base[0], base[1], 1.0 + MU0_STEP], Vec::new())
    }
}

/// The linear family's direction per unit coefficient: the probe's step.
pub fn linear_step(h: Hypothesis) -> f64 {
    match h {
        Hypothesis::FreeMu0 => MU0_STEP,
        _ => 1.0,
    }
}
