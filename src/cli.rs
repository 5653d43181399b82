//! Command-line surface (clap derive only). Values are converted into the engine's own
//! types in `app.rs`; clap types never reach the library.

use std::path::PathBuf;

use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(
    name = "webtraction",
    version,
    about = "Web traction over rollers: simulate, measure, fit"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Solve the coupled air-film / web / contact model for one case at given speeds.
    Simulate(SimulateArgs),
}

#[derive(Debug, clap::Args)]
pub struct SimulateArgs {
    /// Case file (TOML): [roller], [web], [operation], [contact], optional [numerics].
    #[arg(long)]
    pub case: PathBuf,
    /// Comma-separated speeds in m/s, solved in this order with continuation
    /// (default: `speeds_m_per_s` of the case file).
    #[arg(long, value_delimiter = ',')]
    pub speeds: Option<Vec<f64>>,
    /// Write the profiles (x, h, p, Pc, w per speed) to this Parquet file.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print one JSON object per speed instead of a table.
    #[arg(long)]
    pub json: bool,
}
