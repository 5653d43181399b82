//! webtraction: how much traction a web keeps over a roller, and why a model gets it wrong.
//!
//! The crate is a library with a thin binary (`src/main.rs`). Data flow:
//!
//! ```text
//! case file (TOML) ──► config::CaseFile ──► physics::Case ──► physics::Simulator
//!                                                                  │
//!                     physics::SpeedPoint (traction, clearances, profiles) ◄─┘
//!                                  │
//!                     output::parquet (profiles table) / JSON lines (app)
//! ```
//!
//! - [`physics`] is the pure core: validated parameters, the grid, the discretised
//!   air-film / web / contact equations with their analytic Jacobian, a banded LU,
//!   damped Newton, continuation in speed and the tension rule. No I/O, no threads.
//! - [`config`] turns a case file into validated physics inputs (SI units).
//! - [`output`] declares tables (one line per column), writes them as Parquet with units
//!   and provenance, atomically; [`pipeline::tables`] holds every declaration.
//! - [`report`] renders `report.html` and `docs/validation.md` from a run's tables.
//! - [`app`] and [`cli`] are the command line; [`error`] documents the exit codes.

// Finite-difference code reads best with explicit indices into several parallel arrays.
#![allow(clippy::needless_range_loop)]

pub mod app;
pub mod cli;
pub mod config;
pub mod diagnose;
pub mod error;
pub mod fit;
pub mod ingest;
pub mod output;
pub mod paper;
pub mod physics;
pub mod pipeline;
pub mod report;
pub mod rng;
pub mod stats;
pub mod synth;
pub mod units;
