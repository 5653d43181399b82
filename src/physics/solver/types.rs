//! The solver's inputs and results.

use super::*;

/// How the tension T of eqs. 6 and 8 is set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TensionRule {
    /// A fixed tension (N/m).
    Fixed(f64),
    /// The tester's rule: exit tension Te held (N/m), Ta = (Te + Ti)/2, Ti = Te e^{−μm θ},
    /// iterated to a fixed point with the predicted μm.
    ExitHeld(f64),
}

impl TensionRule {
    /// Midwrap tension (eq. 10) for a friction coefficient μ.
    pub fn mid_wrap_tension(&self, mu: f64, wrap_angle: f64) -> f64 {
        match *self {
            TensionRule::Fixed(t) => t,
            TensionRule::ExitHeld(te) => 0.5 * te * (1.0 + (-mu * wrap_angle).exp()),
        }
    }
}

/// A test point of the traction tester: what the model must predict the tester reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TestPoint {
    /// Transport speed (m/s).
    pub speed: f64,
    /// Exit tension Te held by the float roller (N/m).
    pub exit_tension: f64,
    /// The measured μd, when fitting: Ta then comes from it (the paper's protocol).
    /// None: predict, iterating Ta with the model's own friction (exit tension held).
    pub measured_mu: Option<f64>,
}

/// A solve that did not produce a trustworthy answer.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SolveError {
    #[error(
        "{stage:?} solve did not converge at V = {speed} m/s, T = {tension} N/m: \
         {status:?} after {iterations} Newton iterations, residual {residual_norm:.3e}, \
         step {step_norm:.3e}"
    )]
    NotConverged {
        stage: Stage,
        speed: f64,
        tension: f64,
        status: NewtonStatus,
        iterations: usize,
        residual_norm: f64,
        step_norm: f64,
    },
    #[error("tension rule did not reach a fixed point at V = {speed} m/s after {iterations} iterations (last change in mu {change:.3e})")]
    TensionFixedPoint {
        speed: f64,
        iterations: usize,
        change: f64,
    },
    #[error("non-finite {quantity} at V = {speed} m/s")]
    NonFinite { speed: f64, quantity: &'static str },
    #[error("invalid operating point: {0}")]
    InvalidInput(String),
    /// A grooved roller outside the flat-web model: the web sags into the grooves.
    #[error(transparent)]
    GrooveSag(#[from] GrooveSag),
}

/// Tension along the domain (N/m): on the n − 1 faces (membrane term) and at the n
/// nodes (belt-wrap load). Uniform in the baseline.
#[derive(Debug, Clone, PartialEq)]
pub struct TensionField {
    pub face: Vec<f64>,
    pub node: Vec<f64>,
}

impl TensionField {
    pub fn uniform(t: f64, n: usize) -> Self {
        Self {
            face: vec![t; n - 1],
            node: vec![t; n],
        }
    }
}

/// Quiescent (V = 0, no air) state at one tension (field).
#[derive(Debug, Clone)]
pub struct Quiescent {
    /// The uniform tension, or the exit tension of a tension field (N/m).
    pub tension: f64,
    pub field: TensionField,
    /// ρV² (N/m) of the belt-wrap balance with `inertia`, else 0.
    pub centrifugal: f64,
    /// Displacement w_q (m) from the reference path.
    pub displacement: Vec<f64>,
    /// Contact pressure Pc(w_q + δ) (Pa).
    pub contact_pressure: Vec<f64>,
    pub report: NewtonReport,
}

/// Profiles along the domain, SI units.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Profiles {
    /// Position along the web (m).
    pub x: Vec<f64>,
    /// Clearance h = w + δ (m).
    pub clearance: Vec<f64>,
    /// Absolute air pressure p (Pa).
    pub air_pressure: Vec<f64>,
    /// Contact pressure Pc (Pa).
    pub contact_pressure: Vec<f64>,
    /// Web displacement w from the reference path (m), positive away from the roller.
    pub displacement: Vec<f64>,
    /// Tension at each node (N/m).
    pub tension: Vec<f64>,
}

/// Converged solution at one speed.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedPoint {
    /// Transport speed V = Vw = Vr (m/s).
    pub speed: f64,
    /// Tension used in eqs. 6 and 8 (N/m): Ta, or the exit tension of a tension field.
    pub tension: f64,
    /// μm/μ(T) = Fc/Fb.
    pub mu_ratio: f64,
    /// μm, the model's equivalent friction.
    pub mu: f64,
    /// What the traction tester would report (eq. 2) at this point: μm in the paper's
    /// model; with `inertia` or `entry-tension`, ln(Te/Ti)/θ from the model's Ti.
    /// Equal to `mu` when the exit tension is not known (fixed-tension solves).
    pub mu_tester: f64,
    /// Minimum clearance over the domain (m).
    pub min_clearance: f64,
    /// Clearance at mid-wrap (m).
    pub mid_wrap_clearance: f64,
    /// Minimum clearance from mid-wrap to the exit end (m).
    pub exit_min_clearance: f64,
    /// Fraction of the wrap length with h below the engagement height.
    pub contact_fraction: f64,
    /// Fc = ∫ Pc dx (N/m).
    pub contact_force: f64,
    /// Fb = ∫ T/R dx over the wrap (N/m): T θ, (T − ρV²) θ with inertia.
    pub belt_wrap_force: f64,
    /// Newton iterations spent on this point (continuation and tension rule included).
    pub newton_iterations: usize,
    /// Coupled solves tried (> 1 when continuation halved the step or T was iterated).
    pub coupled_solves: usize,
    /// Max-norm of the scaled residual at the last Newton evaluation.
    pub residual_norm: f64,
    /// Empty (no nodes) when the simulator keeps no profiles
    /// ([`Simulator::keep_profiles`]: the fits).
    pub profiles: Profiles,
}

/// Traction and clearance summary of one state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Traction {
    pub mu_ratio: f64,
    pub contact_force: f64,
    pub belt_wrap_force: f64,
    pub min_clearance: f64,
    pub mid_wrap_clearance: f64,
    pub exit_min_clearance: f64,
    pub contact_fraction: f64,
}

/// A converged coupled state, usable as a warm start (`Simulator::seed`).
#[derive(Debug, Clone)]
pub struct Continuation {
    pub speed: f64,
    pub tension: f64,
    /// Scaled unknowns (w/1 µm, p/Patm interleaved, and p_g/Patm with solved grooves:
    /// [`Model::layout`]).
    pub x: Vec<f64>,
    pub mu: f64,
    /// The quiescent displacement (m) the state was solved about. A warm start under a
    /// new quiescent state (another contact law) is shifted by the change in w_q, so
    /// Newton only corrects the coupled part u = w − w_q.
    pub quiescent: Option<Vec<f64>>,
    /// The tension field of an `entry-tension` solve (its warm start).
    pub field: Option<TensionField>,
}
