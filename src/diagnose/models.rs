//! The candidate models of the diagnosis: the baseline and the catalogue of physical
//! extensions, each a [`Candidate`] that predicts μd at a web's test points from its
//! parameters.
//!
//! A candidate states its per-web parameters (fit coordinates, bounds, finite-difference
//! steps), the parameters it shares across webs, which solver problems it needs
//! ([`Physics`]) and how its prediction follows from the solver's Fc/Fb. Solves are
//! cached per (α, β) in a [`WebEngine`], so candidates that only post-process the solver's
//! ratio (friction-load) cost no further solves, and finite-difference columns of other
//! webs' parameters in a joint fit are free.
//!
//! Available here: `baseline`, `friction-load` (μ = μ0 (Ta/Tref)^(n−1) with Tref the
//! tension of the low-speed test that measured μ0; in the fitting mode Fc/Fb does not
//! depend on μ0, so the law is exact on top of the baseline solves) and `air-temperature`
//! (Sutherland viscosity and mean free path per point from the logged temperature and
//! pressure). The other catalogue entries need solver terms (`entry-tension`,
//! `side-leakage`, `permeability`, `contact-gt`, `inertia`); [`CATALOGUE`] lists them as
//! not available and the diagnosis says so rather than guessing.

use std::collections::HashMap;

use super::data::WebData;
use crate::fit::Evaluator;

/// The catalogue's identifiers, in report order, with whether this build can fit them.
pub const CATALOGUE: [(&str, bool); 7] = [
    ("entry-tension", false),
    ("friction-load", true),
    ("side-leakage", false),
    ("permeability", false),
    ("air-temperature", true),
    ("contact-gt", false),
    ("inertia", false),
];

/// Which solver problems a candidate evaluates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Physics {
    /// The baseline problem (standard air).
    Standard,
    /// The points grouped by air condition (Sutherland air per group).
    AirFromConditions,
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

/// Solves of one web, cached per (α, β): Fc/Fb at every point (None: a point failed).
pub struct WebEngine<'a> {
    pub web: &'a WebData,
    groups: Vec<(Vec<usize>, Evaluator<'a>)>,
    cache: HashMap<(u64, u64), Option<Vec<f64>>>,
    pub solves: usize,
    pub failed_solves: usize,
}

impl<'a> WebEngine<'a> {
    pub fn new(web: &'a WebData, physics: Physics) -> Self {
        let groups = match physics {
            Physics::Standard => vec![(
                (0..web.points.len()).collect(),
                Evaluator::new(&web.problem),
            )],
            Physics::AirFromConditions => web
                .air_groups
                .iter()
                .map(|(idx, p)| (idx.clone(), Evaluator::new(p)))
                .collect(),
        };
        Self {
            web,
            groups,
            cache: HashMap::new(),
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
        let mut out = vec![f64::NAN; self.web.points.len()];
        let mut ok = true;
        for (idx, ev) in self.groups.iter_mut() {
            let e = ev.eval(alpha, beta);
            self.solves += e.ratios.len();
            self.failed_solves += e.failures;
            for (k, r) in idx.iter().zip(&e.ratios) {
                match r {
                    Some(v) => out[*k] = *v,
                    None => ok = false,
                }
            }
        }
        let r = ok.then_some(out);
        self.cache.insert(key, r.clone());
        r
    }
}

/// A model the diagnosis can fit and compare.
pub trait Candidate: Sync {
    /// Identifier: `baseline` or a catalogue entry.
    fn id(&self) -> &'static str;
    fn physics(&self) -> Physics;
    /// Per-web parameters (the contact law's first).
    fn web_params(&self) -> Vec<ParamSpec>;
    /// Parameters shared by every web of the dataset.
    fn shared_params(&self) -> Vec<ParamSpec>;
    /// Starting values of the shared parameters.
    fn shared_start(&self) -> Vec<f64> {
        Vec::new()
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
    fn shared_params(&self) -> Vec<ParamSpec> {
        Vec::new()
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

/// `air-temperature`: Sutherland air per point from the logged temperature and pressure.
pub struct AirTemperature {
    pub alpha_um: [f64; 2],
    pub beta_pa: [f64; 2],
}

impl Candidate for AirTemperature {
    fn id(&self) -> &'static str {
        "air-temperature"
    }
    fn physics(&self) -> Physics {
        Physics::AirFromConditions
    }
    fn web_params(&self) -> Vec<ParamSpec> {
        contact_params(self.alpha_um, self.beta_pa)
    }
    fn shared_params(&self) -> Vec<ParamSpec> {
        Vec::new()
    }
    fn predict(&self, eng: &mut WebEngine, web: &[f64], _: &[f64]) -> Option<Vec<f64>> {
        let (a, b) = contact(web);
        let mu0 = eng.web.mu0;
        Some(eng.ratios(a, b)?.iter().map(|r| mu0 * r).collect())
    }
    fn design_note(&self, data: &[WebData]) -> Option<String> {
        let t: Vec<f64> = data
            .iter()
            .flat_map(|w| w.points.iter().filter_map(|p| p.temperature_c))
            .collect();
        let span =
            t.iter().cloned().fold(f64::MIN, f64::max) - t.iter().cloned().fold(f64::MAX, f64::min);
        (t.is_empty() || span < 5.0).then(|| {
            format!(
                "ambient temperature spans {:.1} C: air-temperature only shifts alpha",
                span.max(0.0)
            )
        })
    }
}
