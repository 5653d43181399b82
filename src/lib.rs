//! webtraction: how much traction a web keeps over a roller, and why a model gets it wrong.
//!
//! The crate is a library with a thin binary (`src/main.rs`). Data flow:
//!
//! ```text
//! case file (TOML) ──► config::CaseFile ──► physics::Case ──► physics::Simulator
//!                                                        │
//!                      SpeedPoint (traction, clearances, profiles) ◄─┘
//!                               │
//!                      output::parquet (profiles table) / JSON lines
//! ```
//!
//! - [`physics`] is the pure core: validated parameters, the grid, the discretised
//!   air-film / web / contact equations with their analytic Jacobian, a banded LU,
//!   damped Newton, continuation in speed and the tension rule. No I/O, no threads.

// Finite-difference code reads best with explicit indices into several parallel arrays.
#![allow(clippy::needless_range_loop)]

pub mod physics;
