//! The pure physics core: no I/O, no tables, no threads.
//!
//! `params` (validated inputs) → `grid` (domain) → `system` (residual + Jacobian of the
//! discretised equations) → `newton` (damped Newton on `banded`) → `solver` (quiescent
//! sweep, continuation in speed, tension rule, traction) → `reference` (closed forms).

pub mod banded;
pub mod extension;
pub mod grid;
pub mod newton;
pub mod params;
pub mod reference;
pub mod solver;
pub mod system;

pub use extension::Extension;
pub use params::Grading;
pub use params::{
    Air, Case, ContactLaw, Extensions, FrictionLoad, GreenwoodTripp, Numerics, Parabolic,
    PhysicsOptions, Roller, Web,
};
pub use solver::{
    Continuation, Model, Simulator, SolveError, SpeedPoint, TensionField, TensionRule, TestPoint,
};
