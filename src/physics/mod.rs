//! The pure physics core: no I/O, no tables, no threads.
//!
//! `params` (validated inputs) → `grid` (domain) → `system` (residual + Jacobian of the
//! discretised equations) → `newton` (damped Newton on `banded`) → `solver` (quiescent
//! sweep, continuation in speed, tension rule, traction) → `reference` (closed forms).
//! `groove` is the grooved (vented) roller: its parameters, venting and sag criteria, and
//! the system with the groove pressure solved.

pub mod banded;
pub mod extension;
pub mod grid;
pub mod groove;
pub mod newton;
pub mod params;
pub mod reference;
pub mod solver;
pub mod system;

pub use extension::Extension;
pub use groove::{GroovePressure, GrooveSag, Grooves, Venting};
pub use params::Grading;
pub use params::{
    Air, Case, ContactLaw, Extensions, FrictionLoad, GreenwoodTripp, Numerics, Parabolic,
    PhysicsOptions, Roller, Web,
};
pub use solver::{
    Continuation, Model, Simulator, SolveError, SpeedPoint, TensionField, TensionRule, TestPoint,
};
