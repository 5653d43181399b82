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
    /// Read a dataset, reduce it to measurements and write the measurement tables.
    Ingest(IngestArgs),
    /// Measure a dataset, then fit the contact parameters (α, β) per web and predict.
    Fit(FitArgs),
    /// Show what files are and what they reduce to.
    Inspect(InspectArgs),
    /// Write synthetic lab files from target summary values (deterministic from a seed).
    #[command(subcommand)]
    Synth(SynthCommand),
}

#[derive(Debug, clap::Args)]
pub struct IngestArgs {
    /// Dataset folder (catalog/, roughness/, compression/, friction/, traction/).
    #[arg(long)]
    pub dataset: PathBuf,
    /// Output folder for the Parquet tables.
    #[arg(long)]
    pub out: PathBuf,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Bytes that height maps being read at once may use (default: half the memory).
    #[arg(long, value_name = "BYTES")]
    pub memory_budget: Option<u64>,
}

#[derive(Debug, clap::Args)]
pub struct FitArgs {
    #[arg(long)]
    pub dataset: PathBuf,
    #[arg(long)]
    pub out: PathBuf,
    /// Pipeline file with [fit] and [predict] tables (default: the paper's protocol).
    #[arg(long)]
    pub config: Option<PathBuf>,
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Bytes that height maps being read at once may use (default: half the memory).
    #[arg(long, value_name = "BYTES")]
    pub memory_budget: Option<u64>,
    /// Also print the contact_fits rows as JSON lines.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, clap::Args)]
pub struct InspectArgs {
    /// Files to inspect.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// One JSON object per file on stdout.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Subcommand)]
pub enum SynthCommand {
    /// The paper's eight webs and roller: reduces to its Tables 2 and 3 and stack β.
    #[command(name = "paper-1999")]
    Paper1999 {
        /// Output dataset folder.
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value_t = 1999)]
        seed: u64,
    },
    /// One stack-compression log from α and β (per ply, parabolic law).
    Compression {
        #[arg(long)]
        alpha_um: f64,
        #[arg(long = "beta-pa")]
        beta_pa: f64,
        #[arg(long, default_value_t = 28)]
        plies: u32,
        #[arg(long, default_value = "web")]
        web_id: String,
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// One low-speed friction log with kinetic coefficient μk (breakaway 0.015 above).
    Friction {
        #[arg(long)]
        mu_kinetic: f64,
        #[arg(long, default_value = "web")]
        web_id: String,
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// One traction-tester log: three ramps slipping at a target μd.
    Traction {
        #[arg(long)]
        mu_d: f64,
        #[arg(long)]
        speed_m_per_s: f64,
        #[arg(long, default_value = "web")]
        web_id: String,
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// One X3P height map with prescribed five-point peak height and pit depth.
    Heightmap {
        #[arg(long)]
        s5p_um: f64,
        #[arg(long)]
        s5v_um: f64,
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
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
