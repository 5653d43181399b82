//! The solution procedure of the paper: quiescent sweep, then the coupled air-film / web /
//! contact problem with continuation in speed, the tension rule of eq. 10, and the
//! equivalent friction of eqs. 8–9; with the extensions of the diagnosis stage.
//!
//! [`Model`] is one case on one grid and is immutable (`Send + Sync`); [`Simulator`] owns
//! the mutable continuation state (last converged solution, cached quiescent state,
//! Newton work arrays) so a sweep starts each speed from the previous solution.
//! Every solve returns a typed result: a [`SpeedPoint`] whose numbers are all finite, or a
//! [`SolveError`] naming the stage, speed, tension, iterations and residual.
//!
//! A grooved roller (`groove.rs`) is a value of the case too: with ideal venting its
//! land sink and land fraction are coefficients of `system.rs`; with the groove pressure
//! solved the state carries p_g at every node ([`Model::layout`]) and the coupled solve
//! uses `groove::GroovedSystem`.
//!
//! Extensions that change the equations are coefficient values of `system.rs`; the two
//! that change what is solved live here: `entry-tension` (the tension field around the
//! wrap is iterated to a fixed point with the contact pressure, [`Simulator::solve_test_point`])
//! and the tester relations of `friction-load` and `inertia` (how the model's friction
//! becomes what the tester reports, [`Simulator::tester_reading`]).
//!
//! The files: `types.rs` the inputs and results (tension rule, test point, errors,
//! quiescent state, speed point, continuation state); `model.rs` the immutable [`Model`]
//! (grid, coefficients, the systems, traction of a state); `simulator.rs` the
//! [`Simulator`]'s continuation in speed, warm starts and caches; `tester.rs` the tester
//! relations and the exit-held tension rule; `field.rs` the `entry-tension` fixed point.

mod field;
mod model;
mod simulator;
mod tester;
mod types;

pub use simulator::lift_off_speed;
pub use types::*;

use thiserror::Error;

use super::banded::FactorCounts;
use super::grid::Grid;
use super::groove::{GrooveCoefficients, GrooveModel, GroovePressure, GrooveSag, GroovedSystem};
use super::newton::{self, NewtonOptions, NewtonReport, NewtonStatus, NewtonWorkspace};
pub use super::params::Case;
use super::params::ContactLaw;
use super::system::{face_flux, Coefficients, Layout, QuiescentSystem, Stage, System, W_SCALE};

/// Most pending step halvings allowed when continuation in speed fails. Every converged
/// continuation of the paper's run (study and diagnosis, 67 000 test points) needed at most
/// 2; a solve that fails is ill-conditioned at its point (Newton's correction 10⁻³ with a
/// residual of 10⁻¹⁰, the contact-gt fits at the edge of σ's range) and was spending ~1000
/// Newton iterations halving to depth 24 before saying so. At 10 a step is at least
/// (V/V₀)^(1/512) of the way, and a failure costs a quarter of what it did.
pub const MAX_CONTINUATION_DEPTH: usize = 10;
/// Air-gap floor (m) the floor homotopy starts from.
pub const HOMOTOPY_FLOOR: f64 = 0.8e-6;
/// Fixed-point iterations allowed for the tension rule.
pub const MAX_TENSION_ITERATIONS: usize = 40;
/// Earlier states kept (besides the last) for the speed predictor: 2 → quadratic.
pub const PREDICTOR_HISTORY: usize = 2;
/// The tension fixed point stops when μ changes by less than this.
pub const TENSION_MU_TOLERANCE: f64 = 1e-7;
/// Fixed-point iterations allowed for the tension field of `entry-tension`.
pub const MAX_FIELD_ITERATIONS: usize = 60;
/// The tension field is converged when no value moves by more than this fraction of Te.
pub const FIELD_TOLERANCE: f64 = 1e-8;

/// One case discretised on its grid. Immutable; share it between threads.
pub struct Model {
    pub case: Case,
    pub grid: Grid,
    coef: Coefficients,
    /// The grooved-roller model (None: nonvented), and its coefficients when the groove
    /// pressure is solved.
    groove: Option<GrooveModel>,
    groove_coef: Option<GrooveCoefficients>,
    /// Where each node's unknowns sit: (w, p), or (w, p, p_g) with solved grooves.
    layout: Layout,
    pub newton: NewtonOptions,
}

/// Mutable driver: continuation state, quiescent cache, tension rule.
pub struct Simulator {
    pub model: Model,
    pub rule: TensionRule,
    ws: NewtonWorkspace,
    /// Work arrays of the (smaller) quiescent system.
    ws_quiescent: NewtonWorkspace,
    /// Lowest tension the grid was sized for (N/m).
    t_min: f64,
    quiescent: Option<Quiescent>,
    /// Quiescent states at other tensions (and for earlier contact laws): warm starts.
    quiescent_cache: Vec<Quiescent>,
    /// Bumped when the quiescent state changes (contact law); an older one is a guess.
    contact_version: u64,
    quiescent_version: u64,
    /// Newton iterations of quiescent solves not yet charged to a speed point.
    quiescent_iterations: usize,
    /// Last converged coupled state: (speed, tension, scaled unknowns, μm).
    last: Option<Continuation>,
    /// The two before it (most recent first), for the polynomial predictor.
    history: Vec<Continuation>,
    /// Whether speed points carry their profiles (true unless told otherwise).
    keep_profiles: bool,
}

fn check_speed(speed: f64) -> Result<(), SolveError> {
    if speed.is_finite() && speed >= 0.0 {
        Ok(())
    } else {
        Err(SolveError::InvalidInput(format!(
            "speed must be finite and >= 0 m/s, got {speed}"
        )))
    }
}
