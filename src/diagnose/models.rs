//! The candidate models of the diagnosis: the baseline and the catalogue of physical
//! extensions, each a [`Candidate`] that predicts μd at a web's test points from its
//! parameters.
//!
//! A candidate states its per-web parameters (fit coordinates, bounds, finite-difference
//! steps), the parameters it shares across webs, which solver problems it needs
//! ([`Physics`]) and how its prediction follows from the solves. Solves are cached in a
//! [`WebEngine`] (per (α, β) for the baseline problem, per parameter vector otherwise),
//! so candidates that only post-process the solver's ratio (friction-load) cost no
//! further solves, and finite-difference columns of other webs' parameters in a joint fit
//! are free.
//!
//! The catalogue (model notes, "Extensions"): `friction-load` (μ = μ0 (Ta/Tref)^(n−1)
//! with Tref the tension of the low-speed test that measured μ0; in the fitting mode
//! Fc/Fb does not depend on μ0, so the law is exact on top of the baseline's cached
//! solves) and the entries that change the solved problem, each a value of the
//! solver's [`Case`] solved per test point through `Simulator::set_case` +
//! `solve_test_point` (what the tester reports, each point warm-started from its own
//! previous state): `entry-tension`, `side-leakage` (the width of each point),
//! `permeability` (k per web, fitted as ln k), `air-temperature` (Sutherland air from
//! each point's logged temperature and pressure), `contact-gt` (Greenwood–Tripp K and σ
//! per web in place of α, β) and `inertia`.

use std::collections::HashMap;

use super::data::{Point, WebData};
use crate::fit::Evaluator;
use crate::physics::{
    Air, Case, Continuation, Extension, GreenwoodTripp, Parabolic, Simulator, TensionRule,
    TestPoint,
};

/// Which solver problems a candidate evaluates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Physics {
    /// The baseline problem (standard air), Fc/Fb cached per (α, β).
    Standard,
    /// A case per test point, solved as the tester reports it ([`WebEngine::tester`]).
    Tester,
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
        },
        ParamSpec {
            name: "beta",
            unit: "Pa",
            lo: beta_pa[0].ln(),
            hi: beta_pa[1].ln(),
            fd_step: 1e-3,
            x_tol: 1e-4,
            to_physical: f64::exp,
        },
    ]
}

/// Solves of one web: Fc/Fb of the baseline problem cached per (α, β), or the tester's
/// reading under a candidate's cases cached per parameter vector.
pub struct WebEngine<'a> {
    pub web: &'a WebData,
    evaluator: Option<Evaluator<'a>>,
    cache: HashMap<(u64, u64), Option<Vec<f64>>>,
    tester: TesterState,
    pub solves: usize,
    pub failed_solves: usize,
}

/// The simulator of the `Tester` physics: one per web, its case replaced per point
/// (`set_case` keeps warm starts on the same grid), each point seeded from its own last
/// converged state.
#[derive(Default)]
struct TesterState {
    sim: Option<Simulator>,
    warm: Vec<Option<Continuation>>,
    cache: HashMap<Vec<u64>, Option<Vec<f64>>>,
}

impl<'a> WebEngine<'a> {
    pub fn new(web: &'a WebData, physics: Physics) -> Self {
        Self {
            web,
            evaluator: (physics == Physics::Standard).then(|| Evaluator::new(&web.problem)),
            cache: HashMap::new(),
            tester: TesterState {
                warm: vec![None; web.points.len()],
                ..Default::default()
            },
            solves: 0,
            failed_solves: 0,
        }
    }

    /// Fc/Fb at every point of the web for (α, β) in SI units.
    pub fn ratios(&mut self, alpha: f64, beta: f64) -> Option<Vec<f64>> {
        let key = (alpha.to_bits(), beta.to_bits());
        if let Some(r) = self.cache.get(&key) {
            return r.clone();
        }
        let web = self.web;
        let ev = self
            .evaluator
            .get_or_insert_with(|| Evaluator::new(&web.problem));
        let e = ev.eval(alpha, beta);
        self.solves += e.ratios.len();
        self.failed_solves += e.failures;
        let r: Option<Vec<f64>> = e.ratios.into_iter().collect();
        self.cache.insert(key, r.clone());
        r
    }

    /// What the tester reports at every point, each point solved under `case_at(point)`
    /// with the measured μd setting Ta (the paper's fitting protocol; `entry-tension`
    /// solves its tension field from the exit tension instead). `key` identifies the
    /// parameters (the cache). None when a case is invalid or a point failed.
    pub fn tester(
        &mut self,
        key: &[f64],
        case_at: &dyn Fn(&Point) -> Option<Case>,
    ) -> Option<Vec<f64>> {
        let key: Vec<u64> = key.iter().map(|v| v.to_bits()).collect();
        if let Some(r) = self.tester.cache.get(&key) {
            return r.clone();
        }
        let r = self.tester_solve(case_at);
        self.tester.cache.insert(key, r.clone());
        r
    }

    fn tester_solve(&mut self, case_at: &dyn Fn(&Point) -> Option<Case>) -> Option<Vec<f64>> {
        let web = self.web;
        let theta = web.problem.case.roller.wrap_angle;
        let mut out = Vec::with_capacity(web.points.len());
        for (i, p) in web.points.iter().enumerate() {
            let case = case_at(p)?;
            let st = &mut self.tester;
            if st.sim.is_none() {
                // Free spans sized for the lowest tension on the wrap (the entry tension
                // of the most frictional point).
                let mu = web
                    .mu0
                    .max(web.points.iter().map(|q| q.mu_d).fold(0.0, f64::max));
                let t_min = web
                    .points
                    .iter()
                    .map(|q| q.exit_tension * (-mu * theta).exp())
                    .fold(f64::INFINITY, f64::min);
                st.sim =
                    Simulator::with_min_tension(case.clone(), TensionRule::ExitHeld(t_min), t_min)
                        .ok();
                // Only the tester's reading is used.
                if let Some(s) = st.sim.as_mut() {
                    s.keep_profiles(false);
                }
            }
            let sim = st.sim.as_mut()?;
            if sim.model.case != case && sim.set_case(case).is_err() {
                return None;
            }
            if let Some(w) = &st.warm[i] {
                sim.seed(w.clone());
            }
            self.solves += 1;
            match sim.solve_test_point(&TestPoint {
                speed: p.speed,
                exit_tension: p.exit_tension,
                measured_mu: Some(p.mu_d),
            }) {
                Ok(pt) if pt.mu_tester.is_finite() => {
                    st.warm[i] = sim.state().cloned();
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
    /// Identifier: `baseline` or a catalogue entry.
    fn id(&self) -> &'static str;
    fn physics(&self) -> Physics;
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
    /// Why this dataset's design cannot tell the candidate from the baseline or from
    /// another cause (None when it can).
    fn design_note(&self, data: &[WebData]) -> Option<String>;
}

fn contact(web: &[f64]) -> (f64, f64) {
    (web[0] * 1e-6, web[1].exp())
}

/// The paper's model.
pub struct Baseline {
    pub alpha_um: [f64; 2],
    pub beta_pa: [f64; 2],
}

impl Candidate for Baseline {
    fn id(&self) -> &'static str {
        "baseline"
    }
    fn physics(&self) -> Physics {
        Physics::Standard
    }
    fn web_params(&self) -> Vec<ParamSpec> {
        contact_params(self.alpha_um, self.beta_pa)
    }
    fn predict(&self, eng: &mut WebEngine, web: &[f64], _: &[f64]) -> Option<Vec<f64>> {
        let (a, b) = contact(web);
        let mu0 = eng.web.mu0;
        Some(eng.ratios(a, b)?.iter().map(|r| mu0 * r).collect())
    }
    fn design_note(&self, _: &[WebData]) -> Option<String> {
        None
    }
}

/// `friction-load`: μ0 depends on the normal load, μ = μ0 (Ta/Tref)^(n−1), n shared.
pub struct FrictionLoad {
    pub alpha_um: [f64; 2],
    pub beta_pa: [f64; 2],
    /// Allowed range of n.
    pub exponent: [f64; 2],
}

impl Candidate for FrictionLoad {
    fn id(&self) -> &'static str {
        "friction-load"
    }
    fn physics(&self) -> Physics {
        Physics::Standard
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
        }]
    }
    fn shared_start(&self) -> Vec<f64> {
        vec![1.0]
    }
    fn predict(&self, eng: &mut WebEngine, web: &[f64], shared: &[f64]) -> Option<Vec<f64>> {
        let (a, b) = contact(web);
        let w = eng.web;
        let tref = w.mu0_reference_tension?;
        let n = shared[0];
        let r = eng.ratios(a, b)?;
        Some(
            r.iter()
                .zip(&w.points)
                .map(|(r, p)| w.mu0 * (p.mid_wrap_tension / tref).powf(n - 1.0) * r)
                .collect(),
        )
    }
    fn design_note(&self, data: &[WebData]) -> Option<String> {
        let mut set_points: Vec<f64> = data
            .iter()
            .flat_map(|w| w.points.iter().map(|p| p.exit_tension))
            .collect();
        set_points.sort_by(|a, b| a.total_cmp(b));
        set_points.dedup_by(|a, b| (*a - *b).abs() < 1e-9 * b.abs().max(1.0));
        (set_points.len() < 2).then(|| {
            "one exit-tension set point: friction-load cannot be told from a free mu0 \
             (Ta varies only through mu_d)"
                .to_string()
        })
    }
}

/// The web's case under parabolic contact (α, β) from fit coordinates.
fn parabolic_case(w: &WebData, web: &[f64]) -> Option<Case> {
    let (alpha, beta) = contact(web);
    let mut c = w.problem.case.clone();
    c.contact = Parabolic::try_new(alpha, beta).ok()?.into();
    Some(c)
}

/// Span (max − min) of a per-point covariate over the dataset; None when no point has it.
fn span(data: &[WebData], f: impl Fn(&Point) -> Option<f64>) -> Option<f64> {
    let v: Vec<f64> = data
        .iter()
        .flat_map(|w| w.points.iter().filter_map(&f))
        .collect();
    (!v.is_empty()).then(|| {
        v.iter().cloned().fold(f64::MIN, f64::max) - v.iter().cloned().fold(f64::MAX, f64::min)
    })
}

/// `air-temperature`: Sutherland viscosity and mean free path per point from the logged
/// temperature and pressure ([`Air::from_conditions`]; standard air where not logged).
pub struct AirTemperature {
    pub alpha_um: [f64; 2],
    pub beta_pa: [f64; 2],
}

impl Candidate for AirTemperature {
    fn id(&self) -> &'static str {
        "air-temperature"
    }
    fn physics(&self) -> Physics {
        Physics::Tester
    }
    fn web_params(&self) -> Vec<ParamSpec> {
        contact_params(self.alpha_um, self.beta_pa)
    }
    fn predict(&self, eng: &mut WebEngine, web: &[f64], _: &[f64]) -> Option<Vec<f64>> {
        let w = eng.web;
        let base = parabolic_case(w, web)?;
        eng.tester(web, &|p| {
            let mut c = base.clone();
            if let Some(t) = p.temperature_c {
                c.air = Air::from_conditions(t, p.pressure_pa.unwrap_or(101_325.0)).ok()?;
            }
            Some(c)
        })
    }
    fn design_note(&self, data: &[WebData]) -> Option<String> {
        let s = span(data, |p| p.temperature_c).unwrap_or(0.0);
        (s < 5.0).then(|| {
            format!("ambient temperature spans {s:.1} C: air-temperature only shifts alpha")
        })
    }
}

/// A catalogue entry without a parameter of its own: the parabolic case with one
/// extension switched on (`entry-tension`, `side-leakage`, `inertia`).
pub struct Switched {
    pub id: Extension,
    pub alpha_um: [f64; 2],
    pub beta_pa: [f64; 2],
}

impl Candidate for Switched {
    fn id(&self) -> &'static str {
        self.id.id()
    }
    fn physics(&self) -> Physics {
        Physics::Tester
    }
    fn web_params(&self) -> Vec<ParamSpec> {
        contact_params(self.alpha_um, self.beta_pa)
    }
    fn predict(&self, eng: &mut WebEngine, web: &[f64], _: &[f64]) -> Option<Vec<f64>> {
        let w = eng.web;
        let mut base = parabolic_case(w, web)?;
        match self.id {
            Extension::EntryTension => base.extensions.entry_tension = true,
            Extension::SideLeakage => base.extensions.side_leakage = true,
            Extension::Inertia => base.extensions.inertia = true,
            other => unreachable!("not a switched extension: {other}"),
        }
        let leak = self.id == Extension::SideLeakage;
        eng.tester(web, &|p| {
            let mut c = base.clone();
            if leak {
                c.web.width = p.web_width_m;
            }
            Some(c)
        })
    }
    fn design_note(&self, data: &[WebData]) -> Option<String> {
        match self.id {
            Extension::SideLeakage => {
                // Squeeze-film estimate (model notes): S = 2 T θ h0² / (μa V W²); below
                // 2 % the width does not change the film measurably.
                let worst = data
                    .iter()
                    .flat_map(|w| {
                        let theta = w.problem.case.roller.wrap_angle;
                        let h0 = w.problem.case.contact.engagement_height();
                        w.points.iter().map(move |p| {
                            2.0 * p.mid_wrap_tension * theta * h0 * h0
                                / (Air::STANDARD.viscosity
                                    * p.speed.max(1e-3)
                                    * p.web_width_m.powi(2))
                        })
                    })
                    .fold(0.0, f64::max);
                (worst < 0.02).then(|| {
                    format!(
                        "webs wide enough that side leakage is negligible (squeeze number <= {worst:.3}): \
                         side-leakage cannot be told from the baseline"
                    )
                })
            }
            Extension::Inertia => {
                let worst = data
                    .iter()
                    .flat_map(|w| {
                        let m = w.problem.case.web.areal_mass();
                        w.points
                            .iter()
                            .map(move |p| m * p.speed * p.speed / p.exit_tension)
                    })
                    .fold(0.0, f64::max);
                (worst < 0.01).then(|| {
                    format!(
                        "rho V^2 reaches {:.2} % of the exit tension: inertia cannot be told from the baseline",
                        100.0 * worst
                    )
                })
            }
            _ => None,
        }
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
    fn id(&self) -> &'static str {
        "permeability"
    }
    fn physics(&self) -> Physics {
        Physics::Tester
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
        let w = eng.web;
        let mut c = parabolic_case(w, web)?;
        c.extensions.permeability = Some(web[2].exp());
        eng.tester(web, &|_| Some(c.clone()))
    }
    fn design_note(&self, _: &[WebData]) -> Option<String> {
        None
    }
}

/// `contact-gt`: the Greenwood–Tripp law P = K F5/2(h/σ) in place of the parabolic one,
/// σ and K per web (fit coordinates σ in µm and ln K). The fit starts from the measured
/// composite Sq where both surfaces were measured, else from the Greenwood–Tripp law
/// that carries the same loads at the same clearances as the baseline's parabolic law at
/// the wrap load T/R and at 5 % of it.
pub struct ContactGt {
    /// Allowed range of σ (µm).
    pub sigma_um: [f64; 2],
    /// Allowed range of K (Pa).
    pub scale_pa: [f64; 2],
}

/// Greenwood–Tripp (K, σ) carrying loads `p1`, `p2` (Pa) at clearances `h1`, `h2` (m).
fn gt_through(p1: f64, h1: f64, p2: f64, h2: f64) -> Option<(f64, f64)> {
    use crate::physics::params::{GT_CUTOFF, GT_F52_COEFFICIENT, GT_F52_EXPONENT};
    let u = |p: f64| (p / GT_F52_COEFFICIENT).powf(1.0 / GT_F52_EXPONENT);
    let (u1, u2) = (u(p1), u(p2));
    // h = σ (4 − c u) with c = K^(−1/B).
    let c = GT_CUTOFF * (h1 - h2) / (h1 * u2 - h2 * u1);
    let sigma = h1 / (GT_CUTOFF - c * u1);
    (c > 0.0 && sigma > 0.0).then(|| (c.powf(-GT_F52_EXPONENT), sigma))
}

impl Candidate for ContactGt {
    fn id(&self) -> &'static str {
        "contact-gt"
    }
    fn physics(&self) -> Physics {
        Physics::Tester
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
            },
            ParamSpec {
                name: "K",
                unit: "Pa",
                lo: self.scale_pa[0].ln(),
                hi: self.scale_pa[1].ln(),
                fd_step: 1e-3,
                x_tol: 1e-4,
                to_physical: f64::exp,
            },
        ]
    }
    fn reported_web_params(&self) -> usize {
        0
    }
    fn web_start(&self, w: &WebData, baseline: &[f64]) -> Vec<f64> {
        let (alpha, beta) = contact(baseline);
        let law = Parabolic { alpha, beta };
        let load = w
            .points
            .iter()
            .map(|p| p.mid_wrap_tension)
            .fold(0.0, f64::max)
            / w.problem.case.roller.radius;
        let (p1, p2) = (load, 0.05 * load);
        let through = gt_through(p1, law.clearance_at(p1), p2, law.clearance_at(p2));
        let (k, sigma) = match (w.composite_sq, through) {
            (Some(sq), _) => {
                use crate::physics::params::{GT_CUTOFF, GT_F52_COEFFICIENT, GT_F52_EXPONENT};
                // K such that the law carries the wrap load at the parabolic clearance.
                let h = law.clearance_at(p1);
                let t = (GT_CUTOFF - h / sq).max(0.5);
                (p1 / (GT_F52_COEFFICIENT * t.powf(GT_F52_EXPONENT)), sq)
            }
            (None, Some(ks)) => ks,
            (None, None) => (1e5, alpha / GT_CUTOFF_START),
        };
        let sigma_um = (sigma * 1e6).clamp(self.sigma_um[0], self.sigma_um[1]);
        let ln_k = k.ln().clamp(self.scale_pa[0].ln(), self.scale_pa[1].ln());
        vec![sigma_um, ln_k]
    }
    fn predict(&self, eng: &mut WebEngine, web: &[f64], _: &[f64]) -> Option<Vec<f64>> {
        let w = eng.web;
        let mut c = w.problem.case.clone();
        c.contact = GreenwoodTripp::try_new(web[1].exp(), web[0] * 1e-6)
            .ok()?
            .into();
        eng.tester(web, &|_| Some(c.clone()))
    }
    fn design_note(&self, data: &[WebData]) -> Option<String> {
        // The tail of the Greenwood–Tripp law shows over a wide speed range.
        let narrow = data.iter().all(|w| {
            let v: Vec<f64> = w
                .points
                .iter()
                .map(|p| p.speed)
                .filter(|v| *v > 0.0)
                .collect();
            v.len() < 2
                || v.iter().cloned().fold(f64::MIN, f64::max)
                    < 4.0 * v.iter().cloned().fold(f64::MAX, f64::min)
        });
        narrow.then(|| {
            "every web's speeds span less than 4x: the shape of mu_d(V) cannot separate \
             contact-gt from the parabolic law"
                .to_string()
        })
    }
}

/// Without a measured roughness or a usable two-load match, σ starts at α/4 (the
/// Greenwood–Tripp pressure vanishes at 4σ, the parabolic one at α).
const GT_CUTOFF_START: f64 = 4.0;
