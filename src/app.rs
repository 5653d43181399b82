//! Subcommand dispatch and the top-level loops. Prints progress, warnings and the closing
//! summary (in that order, on stderr) and results (stdout); errors go back to `main`
//! with an exit code.

use std::io::Write;

use serde_json::json;

use std::path::{Path, PathBuf};

use crate::cli::{
    Cli, Command, DesignArgs, DiagnoseArgs, FitArgs, IngestArgs, InspectArgs, RollerArgs, RunArgs,
    SimulateArgs, StageOpts, SynthCommand, ValidateArgs,
};
use crate::config::case::{check_speeds, load_case};
use crate::config::pipeline::{self, Pipeline};
use crate::error::Error;
use crate::output::parquet::write_atomic;
use crate::output::parquet::ColumnData;
use crate::output::provenance::Provenance;
use crate::physics::{Simulator, SolveError, SpeedPoint};
use crate::pipeline::progress::Progress;
use crate::pipeline::run::{self, RunError, RunRequest, StageId, ALL_STAGES};

pub fn run(cli: Cli) -> Result<(), Error> {
    match cli.command {
        Command::Run(args) => run_cmd(&args),
        Command::Validate(args) => validate(&args),
        Command::Simulate(args) => simulate(&args),
        Command::Ingest(args) => ingest(&args),
        Command::Fit(args) => fit(&args),
        Command::Diagnose(args) => diagnose(&args),
        Command::Roller(args) => roller(&args),
        Command::Design(args) => design(&args),
        Command::Inspect(args) => inspect(&args),
        Command::Synth(cmd) => synth(&cmd),
    }
}

/// Run `f` on a rayon pool of `jobs` threads (all cores when None; more than the cores
/// are capped at the cores, with a note: extra threads only contend for them).
pub fn with_jobs<T: Send>(jobs: Option<usize>, f: impl FnOnce() -> T + Send) -> Result<T, Error> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(j) = jobs {
        if j == 0 {
            return Err(Error::Usage("--jobs must be >= 1".into()));
        }
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let j = if j > cores {
            eprintln!(
                "webtraction: --jobs {j} is more than the {cores} cores of this machine: using {cores}"
            );
            cores
        } else {
            j
        };
        b = b.num_threads(j);
    }
    let pool = b
        .build()
        .map_err(|e| Error::Usage(format!("thread pool: {e}")))?;
    Ok(pool.install(f))
}

/// Read a pipeline file's `[fit]` and `[predict]` (merged with the defaults).
pub fn load_study_config(path: &Path) -> Result<crate::fit::study::StudyConfig, Error> {
    Ok(pipeline::load(path)?.study())
}

/// The pipeline of `run` and `validate`: the file named, else the defaults when a
/// dataset is named, else the paper's pipeline (`config::pipeline::paper`).
fn resolve_pipeline(file: &Option<PathBuf>, dataset: &Option<PathBuf>) -> Result<Pipeline, Error> {
    Ok(match (file, dataset) {
        (Some(p), _) => pipeline::load(p)?,
        (None, Some(_)) => pipeline::defaults(),
        (None, None) => pipeline::paper()?,
    })
}

/// The pipeline of `fit` and `diagnose`: `--config`, else the defaults.
fn config_or_defaults(config: &Option<PathBuf>) -> Result<Pipeline, Error> {
    Ok(match config {
        Some(p) => pipeline::load(p)?,
        None => pipeline::defaults(),
    })
}

/// A text field of a console line with its control characters escaped, so that no value
/// read from a file (a name, an archive entry) can end the line or start another.
fn console_safe(s: &str) -> String {
    if !s.chars().any(char::is_control) {
        return s.to_string();
    }
    s.chars()
        .map(|c| {
            if c.is_control() {
                format!("\\u{{{:x}}}", c as u32)
            } else {
                c.to_string()
            }
        })
        .collect()
}

/// One line per reject, with the fields of the `rejects` table.
fn print_rejects(tables: &[crate::output::Table]) {
    let str_col = |c: &str| match run::column(tables, "rejects", c) {
        Some(ColumnData::Str(v)) => v.clone(),
        _ => Vec::new(),
    };
    let (file, entry, field, reason, sev) = (
        str_col("file"),
        str_col("entry"),
        str_col("field"),
        str_col("reason"),
        str_col("severity"),
    );
    let line = match run::column(tables, "rejects", "line") {
        Some(ColumnData::I64(v)) => v.clone(),
        _ => Vec::new(),
    };
    let get = |v: &[Option<String>], i: usize| v.get(i).cloned().flatten();
    // file[archive entry]:line: field: reason — the line is inside the entry when both
    // are given.
    for i in 0..file.len() {
        let mut loc = get(&file, i).unwrap_or_default();
        if let Some(e) = get(&entry, i) {
            loc.push_str(&format!("[{e}]"));
        }
        if let Some(l) = line.get(i).copied().flatten().filter(|l| *l > 0) {
            loc.push_str(&format!(":{l}"));
        }
        if let Some(f) = get(&field, i) {
            loc.push_str(&format!(": {f}"));
        }
        eprintln!(
            "webtraction: {}: {}: {}",
            get(&sev, i).unwrap_or_default(),
            console_safe(&loc),
            console_safe(&get(&reason, i).unwrap_or_default())
        );
    }
}

/// One line per web whose fit had failed solves and per prediction that did not converge
/// (the `contact_fits.failed_solves` and `traction_predictions.converged` columns).
fn print_failed_solves(tables: &[crate::output::Table]) {
    let strs = |t: &str, c: &str| match run::column(tables, t, c) {
        Some(ColumnData::Str(v)) => v.clone(),
        _ => Vec::new(),
    };
    let ids = strs("contact_fits", "web_id");
    if let Some(ColumnData::I64(n)) = run::column(tables, "contact_fits", "failed_solves") {
        for (id, n) in ids.iter().zip(n) {
            if let (Some(id), Some(n)) = (id, n) {
                if *n > 0 {
                    eprintln!("webtraction: failed solves: {id}: {n} in the contact-parameter fit (contact_fits.failed_solves; each a point of the start grid or of the refinement, skipped)");
                }
            }
        }
    }
    let (ids, models) = (
        strs("traction_predictions", "web_id"),
        strs("traction_predictions", "model"),
    );
    if let (Some(ColumnData::Bool(ok)), Some(ColumnData::F64(v))) = (
        run::column(tables, "traction_predictions", "converged"),
        run::column(tables, "traction_predictions", "speed_m_per_s"),
    ) {
        for i in (0..ok.len()).filter(|&i| ok[i] == Some(false)) {
            eprintln!(
                "webtraction: failed solves: {}: prediction ({}) at {} m/s did not converge (traction_predictions, with its residual and iterations)",
                ids.get(i).cloned().flatten().unwrap_or_default(),
                models.get(i).cloned().flatten().unwrap_or_default(),
                v[i].map_or("?".into(), |x| format!("{x:.4}"))
            );
        }
    }
}

/// Exit status 1 when the published set has rejected files, webs that could not be
/// fitted or failed solves.
fn status(p: &crate::pipeline::manifest::Problems) -> Result<(), Error> {
    if p.rejected_files == 0 && p.unfitted_webs == 0 && p.failed_solves == 0 {
        return Ok(());
    }
    let plural = |n: usize| if n == 1 { "" } else { "s" };
    let webs = if p.unfitted_webs > 0 {
        format!(
            ", {} web{} not fitted",
            p.unfitted_webs,
            plural(p.unfitted_webs)
        )
    } else {
        String::new()
    };
    Err(Error::Finished(format!(
        "finished with {} rejected file{}{webs} and {} failed solve{} (each reported above; see the rejects, contact_fits and traction_predictions tables)",
        p.rejected_files,
        plural(p.rejected_files),
        p.failed_solves,
        plural(p.failed_solves)
    )))
}

/// What `run`, `fit` and `ingest` share: run the stages, print warnings, then the summary.
fn run_stages(
    pipeline: &Pipeline,
    dataset: PathBuf,
    out: PathBuf,
    stages: Vec<StageId>,
    opts: &StageOpts,
    json_table: Option<&str>,
) -> Result<(), Error> {
    let progress = Progress::new(!opts.quiet);
    let outcome = with_jobs(opts.jobs, || {
        let req = RunRequest {
            dataset: dataset.clone(),
            out: out.clone(),
            pipeline,
            stages,
            full: opts.full,
            jobs: rayon::current_num_threads(),
            memory_budget: opts.memory_budget,
        };
        run::run(&req, &progress)
    })??;
    let current = out.join(crate::output::generation::CURRENT);
    if let Some(name) = json_table {
        let rows = if outcome.nothing_to_do {
            crate::output::merge::read_rows_json(&current.join(format!("{name}.parquet")))
                .map_err(RunError::from)?
        } else {
            outcome
                .tables
                .iter()
                .find(|t| t.name == name)
                .map(run::rows_json)
                .unwrap_or_default()
        };
        for r in rows {
            println!("{r}");
        }
    }
    if !outcome.nothing_to_do {
        print_rejects(&outcome.tables);
        print_failed_solves(&outcome.tables);
    }
    if !opts.quiet {
        for c in &outcome.cleaned {
            eprintln!(
                "webtraction: removed {} (left by an interrupted run)",
                out.join(c).display()
            );
        }
        let p = &outcome.problems;
        if outcome.nothing_to_do {
            eprintln!(
                "webtraction: nothing new: {} inputs unchanged since generation {}; no work done ({:.2} s)",
                outcome.inputs, outcome.generation, outcome.wall_s
            );
        } else {
            let what = if outcome.full {
                format!(
                    "all {} units recomputed ({})",
                    outcome.recomputed.len(),
                    outcome.reason
                )
            } else {
                format!(
                    "recomputed {} ({}), reused {} from the previous run",
                    outcome.recomputed.join(", "),
                    outcome.reason,
                    outcome.reused.len()
                )
            };
            eprintln!("webtraction: summary");
            eprintln!("  generation  {} — {what}", outcome.generation);
            eprintln!(
                "  inputs      {} files read, {} rejected, {} warning{}{}",
                outcome.inputs,
                p.rejected_files,
                p.warnings,
                if p.warnings == 1 { "" } else { "s" },
                if p.unfitted_webs > 0 {
                    format!(
                        "; {} web(s) not fitted (see the errors above)",
                        p.unfitted_webs
                    )
                } else {
                    String::new()
                }
            );
            if let Some(ColumnData::Str(v)) = run::column(&outcome.tables, "contact_fits", "web_id")
            {
                eprintln!(
                    "  fits        {} webs; {} solves this run ({} failed){}; {} failed solves in the published results",
                    v.len(),
                    outcome.solves,
                    outcome.failed_solves,
                    match outcome.memo_readings {
                        0 => String::new(),
                        n => format!(", {n} diagnosis results from the previous run"),
                    },
                    p.failed_solves
                );
            }
            eprintln!("  wall time   {:.1} s", outcome.wall_s);
        }
        let mut names = outcome.table_names.clone();
        names.sort();
        let files: Vec<&str> = [
            crate::output::generation::REPORT,
            crate::output::generation::VALIDATION,
            crate::output::generation::MANIFEST,
        ]
        .into_iter()
        .filter(|f| current.join(f).is_file())
        .collect();
        eprintln!(
            "  tables      {} in {}/: {} (each also linked as {}/<table>.parquet); {}",
            names.len(),
            current.display(),
            names.join(", "),
            out.display(),
            files.join(", ")
        );
    }
    status(&outcome.problems)
}

/// The default output folder of a command without a pipeline file: out/<dataset
/// folder name>.
fn out_for_dataset(dataset: &Path) -> PathBuf {
    let name = dataset
        .canonicalize()
        .ok()
        .and_then(|d| d.file_name().map(|n| n.to_string_lossy().into_owned()))
        .unwrap_or_else(|| "dataset".to_string());
    Path::new("out").join(name)
}

fn dataset_and_out(
    pipeline: &Pipeline,
    dataset: &Option<PathBuf>,
    out: &Option<PathBuf>,
) -> Result<(PathBuf, PathBuf), Error> {
    let section = &pipeline.config.pipeline;
    let dataset = match dataset {
        Some(d) => d.clone(),
        None if !section.dataset.is_empty() => pipeline.resolve(&section.dataset),
        None => {
            return Err(Error::Usage(format!(
                "no dataset: set [pipeline] dataset in {} or give --dataset DIR",
                pipeline.label()
            )))
        }
    };
    let out = match out {
        Some(o) => o.clone(),
        // The output is relative to the current directory even where the dataset is read
        // from the source tree ([`Pipeline::base`]): a run never writes into the tree of
        // the build it came from (another checkout, with a shared build folder).
        None if !section.out.is_empty() => PathBuf::from(&section.out),
        None if pipeline.path.is_none() => out_for_dataset(&dataset),
        None => Path::new("out").join(pipeline.name()),
    };
    Ok((dataset, out))
}

fn run_cmd(args: &RunArgs) -> Result<(), Error> {
    let pipeline = resolve_pipeline(&args.pipeline, &args.dataset)?;
    let (dataset, out) = dataset_and_out(&pipeline, &args.dataset, &args.out)?;
    run_stages(
        &pipeline,
        dataset,
        out,
        ALL_STAGES.to_vec(),
        &args.opts,
        None,
    )
}

fn fit(args: &FitArgs) -> Result<(), Error> {
    let pipeline = config_or_defaults(&args.config)?;
    let json = args.json.then_some("contact_fits");
    run_stages(
        &pipeline,
        args.dataset.clone(),
        args.out.clone(),
        vec![StageId::Measure, StageId::Fit],
        &args.opts,
        json,
    )
}

fn diagnose(args: &DiagnoseArgs) -> Result<(), Error> {
    let pipeline = config_or_defaults(&args.config)?;
    let json = args.json.then_some("diagnosis");
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| out_for_dataset(&args.dataset));
    run_stages(
        &pipeline,
        args.dataset.clone(),
        out,
        vec![StageId::Measure, StageId::Fit, StageId::Diagnose],
        &args.opts,
        json,
    )
}

/// A `LO,HI` range flag: two finite positive numbers in order.
fn range_flag(v: &Option<Vec<f64>>, flag: &str, unit: &str) -> Result<Option<[f64; 2]>, Error> {
    match v.as_deref() {
        None => Ok(None),
        Some([lo, hi]) if lo.is_finite() && hi.is_finite() && *lo > 0.0 && lo <= hi => {
            Ok(Some([*lo, *hi]))
        }
        Some(_) => Err(Error::Usage(format!(
            "--{flag}: expected LO,HI in {unit} with 0 < LO <= HI"
        ))),
    }
}

/// `design`: measure, diagnose and propose the next test points.
fn design(args: &DesignArgs) -> Result<(), Error> {
    use crate::diagnose::design;
    if !(1..=50).contains(&args.points) {
        return Err(Error::Usage("--points must lie in 1..=50".into()));
    }
    let pipeline = config_or_defaults(&args.config)?;
    let mut dcfg = pipeline.config.diagnose.clone();
    dcfg.next_tests = args.points;
    if let Some(r) = range_flag(&args.tension, "tension", "N/m")? {
        dcfg.tester_exit_tension_n_per_m = r.to_vec();
    }
    if let Some(r) = range_flag(&args.speed, "speed", "m/s")? {
        dcfg.tester_speed_m_per_s = r.to_vec();
    }
    let dataset = args.dataset.clone();
    let csv_path = args
        .csv
        .clone()
        .unwrap_or_else(|| out_for_dataset(&dataset).join("design.csv"));
    let started = std::time::Instant::now();
    let diagnosis = with_jobs(args.jobs, || -> Result<_, RunError> {
        let (_, m) = measure_dataset(&pipeline, &dataset, None)?;
        let cfg = pipeline.study();
        let (view, _) = crate::pipeline::fit::fit_view(&m, &cfg.fit);
        crate::diagnose::run(&view, &cfg, &dcfg)
            .map_err(|e| RunError::Dataset(format!("{}: design: {e}", dataset.display())))
    })??;
    let Some(proposal) = diagnosis.design.as_ref() else {
        return Err(Error::Usage(format!(
            "{}: the diagnosis made no proposal (--points must be at least 1)",
            dataset.display()
        )));
    };
    crate::synth::writers::write_file(&csv_path, design::csv(proposal).as_bytes())
        .map_err(|e| write_error(&csv_path, e))?;
    if args.json {
        println!("{}", crate::pipeline::design::json(proposal, &csv_path));
    } else {
        print!(
            "{}",
            crate::pipeline::design::readable(proposal, &dataset, &csv_path)
        );
    }
    eprintln!(
        "webtraction: design: {} point{} proposed in {:.1} s ({} diagnosis solves, {} design solves, {} failed)",
        proposal.points.len(),
        if proposal.points.len() == 1 { "" } else { "s" },
        started.elapsed().as_secs_f64(),
        diagnosis.solves,
        proposal.solves,
        proposal.failed_solves
    );
    if proposal.points.is_empty() {
        return Err(Error::Usage(format!(
            "{}: no feasible test point could be solved under every hypothesis",
            dataset.display()
        )));
    }
    Ok(())
}

fn ingest(args: &IngestArgs) -> Result<(), Error> {
    run_stages(
        &pipeline::defaults(),
        args.dataset.clone(),
        args.out.clone(),
        vec![StageId::Measure],
        &args.opts,
        None,
    )
}

/// Scan a dataset, check the pipeline's settings against it, and measure every file:
/// the files read and the measurements (what `validate` and `design` start from).
fn measure_dataset(
    pipeline: &Pipeline,
    dataset: &Path,
    memory_budget: Option<u64>,
) -> Result<(usize, crate::measure::Measurements), RunError> {
    let files = run::scan_dataset(dataset)?;
    run::check_settings(pipeline, dataset)?;
    let n = files.len();
    let opts = crate::stats::roughness::FeatureOptions::default();
    let budget = crate::ingest::MemoryBudget::from_option(memory_budget);
    let m = crate::pipeline::ingest::measure_files(dataset, files, &opts, &budget)
        .map_err(|e| RunError::Dataset(format!("{}: {e}", dataset.display())))?;
    Ok((n, m))
}

fn validate(args: &ValidateArgs) -> Result<(), Error> {
    let pipeline = resolve_pipeline(&args.pipeline, &args.dataset)?;
    let (dataset, _) = dataset_and_out(&pipeline, &args.dataset, &None)?;
    let progress = Progress::new(true);
    let (files, mut m) = with_jobs(args.jobs, || -> Result<_, RunError> {
        let bar = progress.stage("measure", None, "");
        let (n, m) = measure_dataset(&pipeline, &dataset, args.memory_budget)?;
        bar.finish(&format!("{n} files read"));
        Ok((n, m))
    })??;
    // What the fits would leave out (webs without mu0, logs on a second roller).
    let (_, left_out) = crate::pipeline::fit::fit_view(&m, &pipeline.config.fit);
    m.rejects.extend(left_out);
    let prov = Provenance::without_pipeline().inputs(&m.inputs);
    let tables = crate::pipeline::ingest::tables(&m, &prov)?;
    print_rejects(&tables);
    let p = run::problems(&tables);
    let mut webs: Vec<&str> = m.traction.iter().map(|t| t.web_id.as_str()).collect();
    webs.sort_unstable();
    webs.dedup();
    eprintln!(
        "webtraction: {}: {files} files: {} height maps, {} compression stacks, {} friction strips, {} traction points over {} webs; {} rejected, {} warnings, {} web(s) that could not be fitted. Nothing was fitted or written.",
        dataset.display(),
        m.samples.len(),
        m.compliance.iter().filter(|c| c.stack_id != "pooled").count(),
        m.friction.len(),
        m.traction.len(),
        webs.len(),
        p.rejected_files,
        p.warnings,
        p.unfitted_webs
    );
    status(&p)
}

/// `roller`: the arguments checked against their ranges (exit 2 naming the flag), the
/// web fitted and the grooves searched (`pipeline::roller`).
fn roller(args: &RollerArgs) -> Result<(), Error> {
    use crate::pipeline::roller::{self, check_range, KEEP_RANGE, SPEED_RANGE, TENSION_RANGE};
    check_range("--speed", args.speed, SPEED_RANGE, " m/s").map_err(Error::Usage)?;
    check_range("--keep", args.keep, KEEP_RANGE, "").map_err(Error::Usage)?;
    if let Some(t) = args.tension {
        check_range("--tension", t, TENSION_RANGE, " N/m").map_err(Error::Usage)?;
    }
    let pipeline = resolve_pipeline(&None, &args.dataset)?;
    let (dataset, _) = dataset_and_out(&pipeline, &args.dataset, &None)?;
    let req = roller::RollerRequest {
        web_id: args.web.clone(),
        speed: args.speed,
        keep: args.keep,
        tension: args.tension,
    };
    let cfg = pipeline.study();
    let answer = with_jobs(args.jobs, || roller::roller(&dataset, &cfg, &req))??;
    if args.json {
        println!("{}", roller::answer_json(&answer));
    } else {
        print!("{}", roller::readable(&answer));
    }
    Ok(())
}

fn inspect(args: &InspectArgs) -> Result<(), Error> {
    let mut failed = 0;
    for f in &args.files {
        match crate::pipeline::inspect::inspect(f) {
            Ok(v) => {
                if args.json {
                    println!("{v}");
                } else {
                    print!("{}", crate::pipeline::inspect::readable(&v));
                }
            }
            Err(e) => {
                failed += 1;
                if args.json {
                    println!(
                        "{}",
                        json!({"file": f.display().to_string(), "error": e.to_string()})
                    );
                }
                eprintln!("webtraction: {e}");
            }
        }
    }
    if failed > 0 {
        return Err(Error::Partial {
            failed,
            total: args.files.len(),
            what: "files",
        });
    }
    Ok(())
}

/// The error of a file `synth` could not write.
fn write_error(p: &std::path::Path, e: std::io::Error) -> Error {
    Error::Output(crate::output::parquet::OutputError::Io {
        path: p.display().to_string(),
        source: e,
    })
}

fn synth(cmd: &SynthCommand) -> Result<(), Error> {
    match cmd {
        SynthCommand::Paper1999 { out, seed } => {
            let s =
                crate::synth::build_paper_dataset(out, *seed).map_err(|e| write_error(out, e))?;
            eprintln!(
                "webtraction: wrote {} files ({} bytes) to {}",
                s.files,
                s.bytes,
                out.display()
            );
        }
        SynthCommand::Dataset(args) => synth_dataset(args)?,
        SynthCommand::Compression {
            alpha_um,
            beta_pa,
            plies,
            web_id,
            out,
            seed,
        } => {
            if !(*alpha_um > 0.0 && *beta_pa > 0.0 && *plies >= 1) {
                return Err(Error::Usage(
                    "--alpha-um, --beta-pa and --plies must be > 0".into(),
                ));
            }
            let mut rng = crate::rng::Rng::new(*seed);
            let text = crate::synth::compression_log(
                &mut rng,
                web_id,
                "stack1",
                *plies,
                alpha_um * 1e-6,
                *beta_pa,
            );
            crate::synth::writers::write_file(out, text.as_bytes())
                .map_err(|e| write_error(out, e))?;
        }
        SynthCommand::Friction {
            mu_kinetic,
            web_id,
            out,
            seed,
        } => {
            if !(*mu_kinetic > 0.0 && *mu_kinetic < 2.0) {
                return Err(Error::Usage("--mu-kinetic must lie in (0, 2)".into()));
            }
            let mut rng = crate::rng::Rng::new(*seed);
            let text = crate::synth::friction_log(&mut rng, web_id, "strip1", *mu_kinetic);
            crate::synth::writers::write_file(out, text.as_bytes())
                .map_err(|e| write_error(out, e))?;
        }
        SynthCommand::Traction {
            mu_d,
            speed_m_per_s,
            web_id,
            out,
            seed,
        } => {
            if !(*mu_d >= 0.0 && *mu_d < 2.0 && *speed_m_per_s > 0.0) {
                return Err(Error::Usage(
                    "--mu-d must lie in [0, 2) and --speed-m-per-s be > 0".into(),
                ));
            }
            let mut rng = crate::rng::Rng::new(*seed);
            let test_id = format!("{web_id}-v{speed_m_per_s:.2}");
            let ramps = [Some(*mu_d); 3];
            let text =
                crate::synth::traction_log(&mut rng, web_id, &test_id, *speed_m_per_s, &ramps);
            crate::synth::writers::write_file(out, text.as_bytes())
                .map_err(|e| write_error(out, e))?;
        }
        SynthCommand::Heightmap {
            s5p_um,
            s5v_um,
            out,
            seed,
        } => {
            if !(*s5p_um > 0.0 && *s5v_um > 0.0) {
                return Err(Error::Usage("--s5p-um and --s5v-um must be > 0".into()));
            }
            let mut rng = crate::rng::Rng::new(*seed);
            let m = crate::synth::heightmap(&mut rng, s5p_um * 1e-6, s5v_um * 1e-6);
            let bytes = crate::synth::writers::x3p_bytes(
                m.nx,
                m.ny,
                m.dx,
                m.dy,
                &m.z,
                "2026-01-01T00:00:00",
            );
            crate::synth::writers::write_file(out, &bytes).map_err(|e| write_error(out, e))?;
        }
    }
    Ok(())
}

/// `synth dataset`: a designed dataset with a hidden effect; its summary as JSON.
fn synth_dataset(args: &crate::cli::SynthDatasetArgs) -> Result<(), Error> {
    let (out, effect, strength) = (&args.out, &args.effect, args.strength);
    let (webs, points) = (args.webs, args.points);
    let Some(e) = crate::synth::design::Effect::parse(effect, strength) else {
        return Err(Error::Usage(format!(
            "--effect {effect:?}: expected one of {}",
            crate::synth::design::Effect::names().join(", ")
        )));
    };
    if !(1..=5).contains(&webs) || !(3..=30).contains(&points) {
        return Err(Error::Usage(
            "--webs must lie in 1..=5 and --points in 3..=30".into(),
        ));
    }
    let mut design = crate::synth::design::Design::new(webs, vec![points], args.seed, e);
    if let Some(t) = &args.exit_tensions {
        if t.is_empty()
            || t.iter()
                .any(|v| !(v.is_finite() && (10.0..=5000.0).contains(v)))
        {
            return Err(Error::Usage(
                "--exit-tensions: each set point must lie in 10..=5000 N/m".into(),
            ));
        }
        design.exit_tensions = Some(t.clone());
    }
    if let Some(n) = args.affected_webs {
        if !(1..=webs).contains(&n) {
            return Err(Error::Usage(format!(
                "--affected-webs {n}: must lie in 1..={webs} (the number of webs)"
            )));
        }
        design.affected_webs = Some(n);
    }
    if let Some(f) = &args.add_points {
        design.extra = crate::synth::design::read_planned_points(f).map_err(Error::Usage)?;
    }
    let s = crate::synth::design::build_designed_dataset(out, &design)
        .map_err(|e| write_error(out, e))?;
    println!(
        "{}",
        json!({
            "files": s.files,
            "effect": effect,
            "strength": strength,
            "effect_rms_over_sigma": s.effect_rms_over_sigma,
            "failed_points": s.failed_points,
            "affected_webs": design.affected_webs.unwrap_or(webs),
            "webs": s.webs.iter().map(|w| json!({
                "web_id": w.web_id, "alpha_m": w.alpha, "beta_Pa": w.beta,
                "mu0": w.mu0, "thickness_m": w.thickness,
            })).collect::<Vec<_>>(),
        })
    );
    Ok(())
}

/// JSON object of one speed (the keys the CLI documents).
pub fn speed_json(speed: f64, r: &Result<SpeedPoint, SolveError>) -> serde_json::Value {
    match r {
        Ok(p) => json!({
            "speed_m_per_s": p.speed,
            "min_clearance_um": p.min_clearance * 1e6,
            "mid_wrap_clearance_um": p.mid_wrap_clearance * 1e6,
            "exit_min_clearance_um": p.exit_min_clearance * 1e6,
            "contact_fraction": p.contact_fraction,
            "mu_ratio": p.mu_ratio,
            "mu": p.mu,
            "tension_N_per_m": p.tension,
            "newton_iterations": p.newton_iterations,
            "residual_norm": p.residual_norm,
            "converged": true,
        }),
        Err(e) => {
            let (iterations, residual) = match e {
                SolveError::NotConverged {
                    iterations,
                    residual_norm,
                    ..
                } => (
                    Some(*iterations),
                    Some(*residual_norm).filter(|r| r.is_finite()),
                ),
                _ => (None, None),
            };
            json!({
                "speed_m_per_s": speed,
                "min_clearance_um": null,
                "mid_wrap_clearance_um": null,
                "exit_min_clearance_um": null,
                "contact_fraction": null,
                "mu_ratio": null,
                "mu": null,
                "tension_N_per_m": null,
                "newton_iterations": iterations,
                "residual_norm": residual,
                "converged": false,
                "error": e.to_string(),
            })
        }
    }
}

fn simulate(args: &SimulateArgs) -> Result<(), Error> {
    let spec = load_case(&args.case)?;
    let speeds = match &args.speeds {
        Some(v) => {
            check_speeds(v).map_err(|m| Error::Usage(format!("--speeds: {m}")))?;
            v.clone()
        }
        None => spec.speeds.clone(),
    };
    if speeds.is_empty() {
        return Err(Error::Usage(format!(
            "{}: no speeds: give --speeds or [operation] speeds_m_per_s",
            args.case.display()
        )));
    }
    let mut sim = Simulator::new(spec.case.clone(), spec.rule)
        .map_err(|e| Error::Usage(format!("{}: {e}", args.case.display())))?;
    let results = sim.sweep(&speeds);
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    if args.json {
        for (v, r) in speeds.iter().zip(&results) {
            let _ = writeln!(out, "{}", speed_json(*v, r));
        }
    } else {
        let _ = writeln!(
            out,
            "{:>8} {:>10} {:>10} {:>10} {:>8} {:>8} {:>7} {:>8} {:>5}",
            "V m/s", "hmin um", "hmid um", "hexit um", "contact", "mu/mu0", "mu", "T N/m", "iter"
        );
        for (v, r) in speeds.iter().zip(&results) {
            match r {
                Ok(p) => {
                    let _ = writeln!(
                        out,
                        "{:>8.4} {:>10.4} {:>10.4} {:>10.4} {:>8.3} {:>8.4} {:>7.4} {:>8.2} {:>5}",
                        p.speed,
                        p.min_clearance * 1e6,
                        p.mid_wrap_clearance * 1e6,
                        p.exit_min_clearance * 1e6,
                        p.contact_fraction,
                        p.mu_ratio,
                        p.mu,
                        p.tension,
                        p.newton_iterations
                    );
                }
                Err(e) => {
                    let _ = writeln!(out, "{v:>8.4} not converged: {e}");
                }
            }
        }
    }
    let failed = results.iter().filter(|r| r.is_err()).count();
    for (v, r) in speeds.iter().zip(&results) {
        if let Err(e) = r {
            eprintln!("webtraction: {}: V = {v} m/s: {e}", args.case.display());
        }
    }
    if let Some(path) = &args.out {
        let (contact, mu0) = (spec.case.contact, spec.case.mu0);
        let nodes: Vec<_> = results
            .iter()
            .filter_map(|r| r.as_ref().ok())
            .flat_map(|p| crate::fit::web_profiles::nodes(p, "", contact, mu0))
            .collect();
        let case_file = std::fs::read(&args.case).unwrap_or_default();
        let prov = Provenance::with_pipeline(&args.case, &case_file);
        let mut table = crate::tables::profiles().build(&nodes, &prov)?;
        table.meta("webtraction.case", &args.case.display().to_string());
        write_atomic(&table, path)?;
    }
    if failed > 0 {
        return Err(Error::Partial {
            failed,
            total: speeds.len(),
            what: "speeds",
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's pipeline run from outside the source tree reads its dataset from the
    /// tree and writes under the current directory.
    #[test]
    fn the_papers_job_reads_the_tree_and_writes_here() {
        let tree = Path::new(pipeline::SOURCE_DIR);
        let mut p = pipeline::load(&tree.join(pipeline::PAPER_PIPELINE)).unwrap();
        p.base = Some(tree.to_path_buf());
        let (dataset, out) = dataset_and_out(&p, &None, &None).unwrap();
        assert_eq!(dataset, tree.join("data/paper-1999"));
        assert_eq!(out, Path::new("out/paper-1999"));
    }
}
