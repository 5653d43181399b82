//! Command-line surface (clap derive only). Values are converted into the engine's own
//! types in `app.rs`; clap types never reach the library. Every subcommand and option
//! has a help text; every subcommand's `-h` and `--help` end with examples (and the
//! stage commands' with the exit codes).
//!
//! The doc comments here are clap's help text, read in a terminal: their `[fit]` and
//! `[roller]` are TOML tables and `out/<name>` a path, not intra-doc links or HTML, so
//! rustdoc's checks of those are off here.
#![allow(rustdoc::broken_intra_doc_links, rustdoc::invalid_html_tags)]

use std::path::PathBuf;

use clap::{Parser, Subcommand};

/// The exit codes, after a command's examples (a macro so that `concat!` can join them).
macro_rules! exit_codes {
    () => {
        "

Exit codes:
  0  everything was computed and written
  1  finished, but some inputs were rejected or some published solves failed (each reported)
  2  usage or configuration error: bad arguments, bad pipeline or case file, a setting
     outside its range, dataset path wrong, empty dataset, an output folder inside the
     dataset or holding a wider command's tables
  3  output not writable (not a folder, no permission, disk full, locked by another run)"
    };
}

#[derive(Debug, Parser)]
#[command(
    name = "webtraction",
    version,
    about = "Web traction over rollers: measure a lab's files, fit the air-film / contact model, predict",
    long_about = "Web traction over rollers: reads a lab's measurement files (roughness maps, \
stack compression, low-speed friction, traction-tester logs), fits the contact parameters \
of the Rice, Cole & Müftü (1999) model per web and predicts traction against speed.",
    after_help = concat!("Examples:
  webtraction run                                  # pipelines/paper-1999.toml, the nightly job
  webtraction run pipelines/lab.toml --jobs 2
  webtraction validate --dataset data/paper-1999   # what would be rejected, no fits
  webtraction simulate --case pipelines/cases/fig2.toml --speeds 0.7,0.8

Run `webtraction <command> --help` for each command's options.", exit_codes!())
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run every stage of a pipeline (measure, fit, predict), recomputing only what changed.
    Run(RunArgs),
    /// Check a dataset's files and print what would be rejected, without fitting.
    Validate(ValidateArgs),
    /// Solve the coupled air-film / web / contact model for one case at given speeds.
    Simulate(SimulateArgs),
    /// Measure a dataset and write only the measurement tables.
    Ingest(IngestArgs),
    /// Measure a dataset, then fit the contact parameters (α, β) per web and predict.
    Fit(FitArgs),
    /// Measure a dataset, fit the baseline, and diagnose what it gets wrong: residuals,
    /// the catalogue of extensions compared out of sample, the cause named.
    Diagnose(DiagnoseArgs),
    /// Size the grooves a line needs: fit one web, then list the groove designs (pitch,
    /// width, depth) that keep its traction up to a speed, beside the rule of thumb.
    Roller(RollerArgs),
    /// Propose the next test points: those that best separate what the diagnosis could
    /// not tell apart (T-optimal, within the tester's range), as a CSV for the tester.
    Design(DesignArgs),
    /// Show what files are and what they reduce to.
    Inspect(InspectArgs),
    /// Write synthetic lab files from target summary values (deterministic from a seed).
    #[command(subcommand)]
    Synth(SynthCommand),
}

/// Options shared by every command that runs stages and publishes tables.
#[derive(Debug, Clone, clap::Args)]
pub struct StageOpts {
    /// Worker threads (default: all cores; more than the cores are capped, with a note).
    /// Results are identical for any number.
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
    /// Recompute everything, even what the previous run's results still cover.
    #[arg(long)]
    pub full: bool,
    /// No progress bars and no closing summary (warnings and errors are still printed).
    #[arg(long, short)]
    pub quiet: bool,
    /// Bytes that the height maps being read at once may use, shared by the workers; a
    /// map whose working set does not fit is rejected before it is read (default: half
    /// of the machine's memory).
    #[arg(long, value_name = "BYTES")]
    pub memory_budget: Option<u64>,
}

#[derive(Debug, clap::Args)]
#[command(
    after_help = concat!("Paths are relative to the current directory. With --dataset and no PIPELINE the
defaults apply (pipelines/defaults.toml, embedded) and the output is
out/<dataset folder name>. With neither, the run is the paper's: pipelines/paper-1999.toml
of the source tree the program was built from (dataset data/paper-1999 of that tree), or
its embedded copy when that tree is gone (dataset relative to the current directory); its
output is out/paper-1999 in the current directory either way. An output folder inside the dataset is refused, and
so is one holding the tables of a wider command (`ingest` into a `run` folder).

The tables are published together as one set: out/<pipeline>/current/<table>.parquet
(and a link out/<pipeline>/<table>.parquet to each); a run killed or stopped by a full
disk leaves the previous set in place. A rerun with no new or changed file does no work;
a new traction log refits only its web, and the diagnosis solves again only what that web
changes (the same tables as a full run).

Examples:
  webtraction run
  webtraction run pipelines/paper-1999.toml --jobs 2 --full
  webtraction run pipelines/lab.toml --dataset /srv/lab/data --out /srv/lab/results --quiet", exit_codes!())
)]
pub struct RunArgs {
    /// Pipeline file (TOML): [pipeline] dataset and out, [fit], [predict], [diagnose]; it
    /// sets only what differs from the defaults (pipelines/defaults.toml). Default: the
    /// defaults alone with --dataset, the paper's pipeline without.
    #[arg(value_name = "PIPELINE.toml")]
    pub pipeline: Option<PathBuf>,
    /// Dataset folder (catalog/, roughness/, compression/, friction/, traction/);
    /// overrides the pipeline file's [pipeline] dataset.
    #[arg(long, value_name = "DIR")]
    pub dataset: Option<PathBuf>,
    /// Output folder, outside the dataset; overrides the pipeline file's [pipeline] out
    /// (default out/<pipeline file name>, or out/<dataset folder name> without a pipeline
    /// file). Created if missing.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub opts: StageOpts,
}

#[derive(Debug, clap::Args)]
#[command(
    after_help = concat!("Reads and reduces every file as a run would (roughness, compression, friction,
traction logs) and prints each rejected file and warning with file, line and field, and
each web that could not be fitted; checks every setting against its range; fits nothing
and writes nothing. Exit code 1 when a file would be rejected. PIPELINE defaults as for
`webtraction run`: the defaults with --dataset, the paper's pipeline without.

Examples:
  webtraction validate --dataset data/paper-1999
  webtraction validate pipelines/lab.toml
  webtraction validate", exit_codes!())
)]
pub struct ValidateArgs {
    /// Pipeline file naming the dataset ([pipeline] dataset) and the settings to check
    /// (default: the defaults with --dataset, the paper's pipeline without).
    #[arg(value_name = "PIPELINE.toml")]
    pub pipeline: Option<PathBuf>,
    /// Dataset folder; overrides the pipeline file's.
    #[arg(long, value_name = "DIR")]
    pub dataset: Option<PathBuf>,
    /// Worker threads (default: all cores; more than the cores are capped, with a note).
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
    /// Bytes that the height maps being read at once may use (default: half of the
    /// machine's memory).
    #[arg(long, value_name = "BYTES")]
    pub memory_budget: Option<u64>,
}

#[derive(Debug, clap::Args)]
#[command(
    after_help = concat!("Writes roughness_samples, roughness_locations, roughness_summary, compliance,
friction_low_speed, friction_webs, traction_points and rejects as one set in
DIR/current/ (see `webtraction run --help`), with report.html and manifest.json. DIR
must lie outside the dataset, and must not hold the set of a wider command (`fit`,
`diagnose`, `run`): ingest refuses it (exit 2) rather than remove those tables.

Examples:
  webtraction ingest --dataset data/paper-1999 --out out/measured
  webtraction ingest --dataset /srv/lab/dataset --out /srv/lab/measured --jobs 2 --quiet", exit_codes!())
)]
pub struct IngestArgs {
    /// Dataset folder (catalog/, roughness/, compression/, friction/, traction/).
    #[arg(long, value_name = "DIR")]
    pub dataset: PathBuf,
    /// Output folder for the Parquet tables (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    #[command(flatten)]
    pub opts: StageOpts,
}

#[derive(Debug, clap::Args)]
#[command(
    after_help = concat!("The measurement tables plus engagement_heights, contact_fits, mu0_sensitivity,
fit_error_surface, traction_predictions and traction_loss_speeds, published as one set in
DIR/current/. `webtraction run` does the same from a pipeline file.

Examples:
  webtraction fit --dataset data/paper-1999 --config pipelines/paper-1999.toml --out out/fit
  webtraction fit --dataset data/paper-1999 --out out/fit --json | head -1", exit_codes!())
)]
pub struct FitArgs {
    /// Dataset folder (catalog/, roughness/, compression/, friction/, traction/).
    #[arg(long, value_name = "DIR")]
    pub dataset: PathBuf,
    /// Output folder for the Parquet tables (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Pipeline file with [fit] and [predict] tables (default: pipelines/defaults.toml,
    /// the paper's protocol without its web-1 overrides).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Also print the contact_fits rows as JSON lines (keys and units as the columns).
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub opts: StageOpts,
}

#[derive(Debug, clap::Args)]
#[command(
    after_help = concat!("Runs the measurement stage, the baseline fit and the diagnosis: the tables of
`webtraction fit` plus diagnosis (the named cause per web and for the dataset: an
extension, `ambiguous` with what it is confounded with, `none` or `unexplained`, with its
parameter, held-out RMSE of the baseline and of the extended model, gain and one line of
evidence), diagnosis_candidates (every catalogue entry at every scope: lambda, testable,
the likelihood-ratio statistic, adjusted p, held-out error, fit p, separation, parameters,
detectable strength; the testable ones fitted in full), residuals (each test point with
the baseline prediction and every covariate) and next_tests (the points that would best
separate what is left standing), published as one set in DIR/current/. Without --json the
diagnosis is printed as a readable table.

Examples:
  webtraction diagnose --dataset data/paper-1999 --config pipelines/paper-1999.toml --out out/diag
  webtraction diagnose --dataset data/paper-1999 --out out/diag --json", exit_codes!())
)]
pub struct DiagnoseArgs {
    /// Dataset folder (catalog/, roughness/, compression/, friction/, traction/).
    #[arg(long, value_name = "DIR")]
    pub dataset: PathBuf,
    /// Output folder for the Parquet tables (created if missing; default
    /// out/<dataset folder name>).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Pipeline file with [fit] and [diagnose] tables (default: the embedded defaults, those
    /// of pipelines/defaults.toml; a run's results need the run's pipeline file).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Print one JSON object per diagnosis row, keys named as the table's columns.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub opts: StageOpts,
}

#[derive(Debug, clap::Args)]
#[command(
    after_help = concat!("Fits the web as `fit` does (alpha, beta on its nonvented roller, mu0 from its
low-speed strips or [fit.mu0_override]), then solves the fitted web at tension T on every
groove design of the search range: pitch 1, 2, 3, 5, 8, 12, 20 mm; width 0.3, 0.5, 1, 2,
3, 5 mm; depth 0.1, 0.25, 0.5, 1 mm; land (pitch - width) >= width: 116 designs. A design
is listed when mu >= F mu0 at every speed of a log scan from 0.05 m/s to V; fewest grooves
(largest pitch) first, then shallowest. Its margin is the speed where mu falls to F mu0
(looked for up to 4 V), and mu/mu0 at V. Beside each design, the rule of thumb
\"traction kept while the film is at most 3 x the composite roughness\": the model's
film over the lands at V against 3 sqrt(Sq_web^2 + Sq_roller^2) from the measured maps.
Designs on which the web would sag into the grooves are refused, with the reason (--json).
Argument ranges: --speed 0.05-30 m/s, --keep 0.05-0.99, --tension 10-5000 N/m (default:
the exit tension of the web's traction logs). Writes nothing.

Examples:
  webtraction roller --web web5 --speed 3 --keep 0.8
  webtraction roller --web web1 --dataset /srv/lab/data --speed 6 --keep 0.9 --tension 200 --json", exit_codes!())
)]
pub struct RollerArgs {
    /// The web to size grooves for (its id in catalog/webs.csv).
    #[arg(long, value_name = "ID")]
    pub web: String,
    /// Dataset folder (default: the paper's pipeline and dataset; with --dataset the
    /// defaults apply and no pipeline file is needed).
    #[arg(long, value_name = "DIR")]
    pub dataset: Option<std::path::PathBuf>,
    /// Line speed V to keep traction up to (m/s), 0.05-30.
    #[arg(long, value_name = "V", allow_hyphen_values = true)]
    pub speed: f64,
    /// Fraction F of mu0 to keep, 0.05-0.99.
    #[arg(long, value_name = "F", allow_hyphen_values = true)]
    pub keep: f64,
    /// Web tension at the roller (N/m), 10-5000 (default: the exit tension of the web's
    /// traction logs).
    #[arg(long, value_name = "T", allow_hyphen_values = true)]
    pub tension: Option<f64>,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
    /// Print the answer as one JSON object (SI units in the keys) instead of a table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, clap::Args)]
#[command(
    after_help = concat!("Diagnoses the dataset (as `diagnose` does, without writing tables), takes the
hypotheses it leaves standing (the named cause and what it is confounded with, or with no
cause named the two candidates the data lean to most, always with the baseline), and
chooses test points over a grid of exit-tension set points, speeds and the logged slit
widths that maximise the smallest noncentrality lambda between any two of them (each
pair's most powerful test; its power is printed beside it). Writes the points as a CSV
(order, web_id, speed_setpoint_m_per_s, exit_tension_setpoint_N_per_m, web_width_m,
separates, min_lambda_after, replicate, tested_points, separates_at, beyond_tested; the
set points named as in a traction log's header; between the range's ends, each rounded to
three significant figures)
that `synth dataset --add-points` and a tester can read. A condition may be proposed more than once (repeats separate best there):
replicate counts it so far (1 at its first, 2 at its second); tested_points counts the dataset's
points already at it (same web and slit width, tension and speed within 0.5 %);
beyond_tested marks a point outside the tensions or speeds the diagnosis fitted (the default
tension range, half the lowest to twice the highest set point, assumes the tester holds it).

Examples:
  webtraction design --dataset data/paper-1999 --config pipelines/paper-1999.toml
  webtraction design --dataset /srv/lab/ds --points 8 --tension 50,600 --speed 0.5,12 --csv next.csv --json", exit_codes!())
)]
pub struct DesignArgs {
    /// Dataset folder (catalog/, roughness/, compression/, friction/, traction/).
    #[arg(long, value_name = "DIR")]
    pub dataset: PathBuf,
    /// Pipeline file with [fit] and [diagnose] tables (default: the embedded defaults, those
    /// of pipelines/defaults.toml; a run's proposal needs the run's pipeline file).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Test points to propose (1..=50).
    #[arg(long, default_value_t = 6)]
    pub points: usize,
    /// The tester's exit-tension range LO,HI in N/m (default: half the dataset's lowest
    /// set point to twice its highest).
    #[arg(long, value_name = "LO,HI", value_delimiter = ',')]
    pub tension: Option<Vec<f64>>,
    /// The tester's speed range LO,HI in m/s (default: the speeds the dataset ran).
    #[arg(long, value_name = "LO,HI", value_delimiter = ',')]
    pub speed: Option<Vec<f64>>,
    /// Where to write the proposal's CSV (default: out/<dataset folder name>/design.csv).
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    /// Print the proposal as one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
}

#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:
  webtraction inspect data/paper-1999/roughness/web1/loc1/s1.x3p
  webtraction inspect --json data/paper-1999/traction/web5/*.csv")]
pub struct InspectArgs {
    /// Files to inspect (height maps .x3p/.asc, traction, friction, compression logs).
    #[arg(required = true, value_name = "FILE")]
    pub files: Vec<PathBuf>,
    /// One JSON object per file on stdout.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Subcommand)]
#[command(after_help = "Examples:
  webtraction synth paper-1999 --out /tmp/paper-1999
  webtraction synth traction --mu-d 0.12 --speed-m-per-s 0.3 --web-id web5 --out t.csv")]
pub enum SynthCommand {
    /// The paper's eight webs and roller: reduces to its Tables 2 and 3 and stack β.
    #[command(
        name = "paper-1999",
        after_help = "Example:\n  webtraction synth paper-1999 --out /tmp/paper-1999 --seed 1999"
    )]
    Paper1999 {
        /// Output dataset folder.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Random seed (the same seed writes byte-identical files).
        #[arg(long, default_value_t = 1999)]
        seed: u64,
    },
    /// One stack-compression log from α and β (per ply, parabolic law).
    #[command(
        after_help = "Example:\n  webtraction synth compression --alpha-um 3.8 --beta-pa 12500 --out c.csv"
    )]
    Compression {
        /// Engagement height α (µm).
        #[arg(long)]
        alpha_um: f64,
        /// Compliance β (Pa).
        #[arg(long = "beta-pa")]
        beta_pa: f64,
        /// Plies in the stack.
        #[arg(long, default_value_t = 28)]
        plies: u32,
        /// Web id written in the header.
        #[arg(long, default_value = "web")]
        web_id: String,
        /// Output file (.csv).
        #[arg(long, value_name = "FILE")]
        out: PathBuf,
        /// Random seed for the measurement noise.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// A whole designed dataset (catalogs, friction strips, traction logs) with a hidden
    /// effect at a known strength, from a seed; prints a JSON summary.
    #[command(
        after_help = "Example:\n  webtraction synth dataset --effect friction-load --strength 0.7 --out /tmp/hidden"
    )]
    Dataset(SynthDatasetArgs),
    /// One low-speed friction log with kinetic coefficient μk (breakaway 0.015 above).
    #[command(after_help = "Example:\n  webtraction synth friction --mu-kinetic 0.21 --out f.csv")]
    Friction {
        /// Kinetic friction coefficient μk.
        #[arg(long)]
        mu_kinetic: f64,
        /// Web id written in the header.
        #[arg(long, default_value = "web")]
        web_id: String,
        /// Output file (.csv).
        #[arg(long, value_name = "FILE")]
        out: PathBuf,
        /// Random seed for the measurement noise.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// One traction-tester log: three ramps slipping at a target μd.
    #[command(
        after_help = "Example:\n  webtraction synth traction --mu-d 0.12 --speed-m-per-s 0.3 --out t.csv"
    )]
    Traction {
        /// Traction coefficient at slip μd.
        #[arg(long)]
        mu_d: f64,
        /// Speed set point (m/s).
        #[arg(long)]
        speed_m_per_s: f64,
        /// Web id written in the header (and the test id `<web>-v<speed>`).
        #[arg(long, default_value = "web")]
        web_id: String,
        /// Output file (.csv).
        #[arg(long, value_name = "FILE")]
        out: PathBuf,
        /// Random seed for the measurement noise.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// One X3P height map with prescribed five-point peak height and pit depth.
    #[command(
        after_help = "Example:\n  webtraction synth heightmap --s5p-um 2.0 --s5v-um 1.5 --out m.x3p"
    )]
    Heightmap {
        /// Five-point peak height S5p (µm).
        #[arg(long)]
        s5p_um: f64,
        /// Five-point pit depth S5v (µm).
        #[arg(long)]
        s5v_um: f64,
        /// Output file (.x3p).
        #[arg(long, value_name = "FILE")]
        out: PathBuf,
        /// Random seed for the surface.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
}

#[derive(Debug, clap::Args)]
#[command(
    after_help = concat!("Examples:
  webtraction simulate --case pipelines/cases/fig2.toml
  webtraction simulate --case pipelines/cases/fig2.toml --speeds 0.7,0.75,0.8 --json
  webtraction simulate --case pipelines/cases/fig2.toml --out fig2.parquet", exit_codes!())
)]
pub struct SimulateArgs {
    /// Case file (TOML): [roller], [web], [operation], [contact], optional [numerics].
    #[arg(long, value_name = "FILE")]
    pub case: PathBuf,
    /// Comma-separated speeds in m/s, solved in this order with continuation
    /// (default: `speeds_m_per_s` of the case file).
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        value_name = "V1,V2,..."
    )]
    pub speeds: Option<Vec<f64>>,
    /// Write the profiles (x, h, p, Pc, w per speed) to this Parquet file.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Print one JSON object per speed instead of a table.
    #[arg(long)]
    pub json: bool,
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn every_subcommand_and_option_has_help_and_examples() {
        fn walk(c: &clap::Command, path: &str) {
            for a in c.get_arguments() {
                let id = a.get_id().as_str();
                if id == "help" || id == "version" {
                    continue;
                }
                assert!(a.get_help().is_some(), "{path} {id} has no help text");
            }
            let subs: Vec<&clap::Command> = c.get_subcommands().collect();
            if subs.is_empty() {
                // What `-h` and `--help` print, each.
                let short = c.clone().render_help().to_string();
                let long = c.clone().render_long_help().to_string();
                assert!(short.contains("Example"), "{path} -h has no example");
                assert!(long.contains("Example"), "{path} --help has no example");
            }
            for s in subs {
                assert!(
                    s.get_about().is_some(),
                    "{path} {} has no about",
                    s.get_name()
                );
                walk(s, &format!("{path} {}", s.get_name()));
            }
        }
        Cli::command().debug_assert();
        walk(&Cli::command(), "webtraction");
    }

    /// Every example line a help text prints (`  webtraction …`, a trailing `# comment`
    /// or `| pipe` cut off) is a command line clap accepts, so no example teaches a form
    /// the parser refuses (`design --tension 50,600` once did: two values were required
    /// before the comma split them).
    #[test]
    fn every_example_in_the_help_parses() {
        fn examples(c: &clap::Command, out: &mut Vec<String>) {
            for text in [c.get_after_help(), c.get_after_long_help()]
                .into_iter()
                .flatten()
            {
                for line in text.to_string().lines() {
                    let line = line.trim_start();
                    if line.starts_with("webtraction ") {
                        let line = line.split(['#', '|']).next().unwrap_or("");
                        out.push(line.trim().to_string());
                    }
                }
            }
            for s in c.get_subcommands() {
                examples(s, out);
            }
        }
        let mut lines = Vec::new();
        examples(&Cli::command(), &mut lines);
        assert!(lines.len() >= 20, "found {} examples", lines.len());
        for line in &lines {
            let words: Vec<&str> = line.split_whitespace().collect();
            if let Err(e) = Cli::try_parse_from(&words) {
                panic!("the help's example `{line}` does not parse:\n{e}");
            }
        }
        // The ranges split on their comma.
        let cli = Cli::try_parse_from([
            "webtraction",
            "design",
            "--dataset",
            "d",
            "--tension",
            "50,600",
            "--speed",
            "0.5,12",
        ])
        .unwrap();
        let Command::Design(a) = cli.command else {
            panic!("not design")
        };
        assert_eq!(a.tension, Some(vec![50.0, 600.0]));
        assert_eq!(a.speed, Some(vec![0.5, 12.0]));
    }

    #[test]
    fn negative_speeds_parse_without_equals() {
        let c = Cli::try_parse_from([
            "webtraction",
            "simulate",
            "--case",
            "c.toml",
            "--speeds",
            "-1,0.5",
        ])
        .unwrap();
        match c.command {
            Command::Simulate(a) => assert_eq!(a.speeds, Some(vec![-1.0, 0.5])),
            _ => unreachable!(),
        }
    }
}

/// `synth dataset`.
#[derive(Debug, clap::Args)]
pub struct SynthDatasetArgs {
    /// Output dataset folder.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Random seed (the same seed writes byte-identical files).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The hidden effect: none, a catalogue extension or the humidity drift. Strengths:
    /// friction-load n, air-temperature the span in C, humidity the relative change of
    /// mu0 per 10 % RH, entry-tension mu0, side-leakage the narrowest slit width in m,
    /// permeability k in m^2, contact-gt sigma in um, inertia the areal mass in kg/m^2.
    #[arg(long, default_value = "none",
          value_parser = clap::builder::PossibleValuesParser::new(crate::synth::design::Effect::names()))]
    pub effect: String,
    /// Strength of the hidden effect, in the unit named under --effect.
    #[arg(long, default_value_t = 0.0)]
    pub strength: f64,
    /// Number of webs.
    #[arg(long, default_value_t = 3)]
    pub webs: usize,
    /// Test points per web.
    #[arg(long, default_value_t = 8)]
    pub points: usize,
    /// Exit-tension set points (N/m) cycled over each web's points, comma-separated
    /// (default: the effect's own design).
    #[arg(long, value_name = "N_PER_M,...", value_delimiter = ',')]
    pub exit_tensions: Option<Vec<f64>>,
    /// Further test points to write with the same hidden truth: a CSV with columns
    /// web_id, speed_setpoint_m_per_s, exit_tension_setpoint_N_per_m, web_width_m (the
    /// proposal `webtraction design` writes).
    #[arg(long, value_name = "FILE")]
    pub add_points: Option<PathBuf>,
    /// Only the first N webs carry the effect, the others are baseline webs (side-leakage:
    /// the others run on the paper's 0.75 m slit). Default: every web.
    #[arg(long, value_name = "N")]
    pub affected_webs: Option<usize>,
}
