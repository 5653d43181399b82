//! webtraction: how much traction a web keeps over a roller, and why a model gets it wrong.
//!
//! The crate is a library with a thin binary (`src/main.rs`). A nightly run:
//!
//! ```text
//! dataset folder ─► pipeline::ingest ─► ingest (bytes → typed logs) ─► measure::Measurements
//!                                                                            │
//!        fit::study (α, β per web, μ0 study, predictions) ◄──────────────────┤
//!        diagnose (residuals, candidate models, the cause named) ◄───────────┘
//!                   │
//!                   ▼
//! tables (declarations) ─► output (Parquet, atomically) + report (HTML) ─► a generation
//! ```
//!
//! and `simulate` on its own: case file ─► `config::case` ─► `physics::Simulator` ─►
//! `physics::SpeedPoint` (traction, clearances, profiles).
//!
//! - [`physics`] is the pure core: validated parameters, the grid, the discretised
//!   air-film / web / contact equations with their analytic Jacobian, a banded LU,
//!   damped Newton, continuation in speed and the tension rule. No I/O, no threads.
//! - [`ingest`] reads the lab's files; [`measure`] reduces them to the measured data
//!   that [`fit`] and [`diagnose`] work on; [`stats`] computes on numbers.
//! - [`config`] turns case and pipeline files into validated inputs (SI units).
//! - [`tables`] declares every table; [`output`] writes them as Parquet with units and
//!   provenance, atomically, and publishes a run's generation.
//! - [`report`] renders `report.html` and `docs/validation.md` from a run's tables.
//! - [`pipeline`] runs the stages over a dataset folder; [`app`] and [`cli`] are the
//!   command line; [`error`] documents the exit codes.
//!
//! ARCHITECTURE.md gives the layers and the rules `tests/it/layers.rs` enforces.

// Finite-difference code reads best with explicit indices into several parallel arrays.
#![allow(clippy::needless_range_loop)]

pub mod app;
pub mod cli;
pub mod config;
pub mod diagnose;
pub mod error;
pub mod fit;
pub mod ingest;
pub mod measure;
pub mod output;
pub mod paper;
pub mod physics;
pub mod pipeline;
pub mod report;
pub mod rng;
pub mod stats;
pub mod synth;
pub mod tables;
pub mod units;
