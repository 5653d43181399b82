//! Subcommand dispatch and the top-level loops. Prints results; errors go back to
//! `main` with an exit code.

use std::io::Write;

use serde_json::json;

use crate::cli::{Cli, Command, FitArgs, IngestArgs, InspectArgs, SimulateArgs, SynthCommand};
use crate::config::case::{check_speeds, load_case};
use crate::error::Error;
use crate::output::parquet::write_atomic;
use crate::output::profiles::profiles_table;
use crate::physics::{Simulator, SolveError, SpeedPoint};

pub fn run(cli: Cli) -> Result<(), Error> {
    match cli.command {
        Command::Simulate(args) => simulate(&args),
        Command::Ingest(args) => ingest(&args),
        Command::Fit(args) => fit(&args),
        Command::Inspect(args) => inspect(&args),
        Command::Synth(cmd) => synth(&cmd),
    }
}

/// Run `f` on a rayon pool of `jobs` threads (all cores when None).
pub fn with_jobs<T: Send>(jobs: Option<usize>, f: impl FnOnce() -> T + Send) -> Result<T, Error> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(j) = jobs {
        if j == 0 {
            return Err(Error::Usage("--jobs must be >= 1".into()));
        }
        b = b.num_threads(j);
    }
    let pool = b
        .build()
        .map_err(|e| Error::Usage(format!("thread pool: {e}")))?;
    Ok(pool.install(f))
}

/// Print every reject with every field of the rejects table (severity, file, archive
/// entry, line, field, reason) and turn rejected files into the partial exit status.
/// The one place that formats rejects for the console.
fn report_rejects(m: &crate::pipeline::ingest::Measurements) -> Result<(), Error> {
    for r in &m.rejects {
        let entry = r
            .entry
            .as_ref()
            .map(|e| format!("[{e}]"))
            .unwrap_or_default();
        let line = r.line.map(|l| format!(":{l}")).unwrap_or_default();
        let field = r
            .field
            .as_ref()
            .map(|f| format!(": {f}"))
            .unwrap_or_default();
        eprintln!(
            "webtraction: {}: {}{entry}{line}{field}: {}",
            r.severity, r.file, r.reason
        );
    }
    let failed = m.rejected_files();
    if failed > 0 {
        return Err(Error::Partial {
            failed,
            total: m.inputs.len(),
            what: "input files",
        });
    }
    Ok(())
}

/// The ingest memory budget: `--memory-budget` bytes, or the machine's default.
fn memory_budget(bytes: Option<u64>) -> crate::ingest::MemoryBudget {
    bytes.map_or_else(
        crate::ingest::MemoryBudget::machine_default,
        crate::ingest::MemoryBudget::new,
    )
}

/// Read a pipeline file (`[fit]`, `[predict]`); unknown keys are errors.
pub fn load_study_config(path: &std::path::Path) -> Result<crate::fit::study::StudyConfig, Error> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Error::Usage(format!("{}: cannot read: {e}", path.display())))?;
    toml::from_str(text.strip_prefix('\u{feff}').unwrap_or(&text)).map_err(|e| {
        Error::Usage(format!(
            "{}: {}",
            path.display(),
            e.to_string().trim_end().replace('\n', " | ")
        ))
    })
}

fn fit(args: &FitArgs) -> Result<(), Error> {
    if !args.dataset.is_dir() {
        return Err(Error::Usage(format!(
            "{}: not a dataset folder",
            args.dataset.display()
        )));
    }
    let cfg = match &args.config {
        Some(p) => load_study_config(p)?,
        None => crate::fit::study::StudyConfig::default(),
    };
    let opts = crate::stats::roughness::FeatureOptions::default();
    let budget = memory_budget(args.memory_budget);
    let t0 = std::time::Instant::now();
    let (m, study) = with_jobs(args.jobs, || {
        let m = crate::pipeline::ingest::measure_with(&args.dataset, &opts, &budget)?;
        let s = crate::fit::study::run(&m, &cfg);
        Ok::<_, std::io::Error>((m, s))
    })?
    .map_err(|e| Error::Usage(format!("{}: {e}", args.dataset.display())))?;
    let mut tables = crate::pipeline::ingest::tables(&m);
    tables.extend(crate::pipeline::fit::tables(&m, &study, &cfg));
    crate::pipeline::ingest::write_tables(&tables, &args.out)?;
    if args.json {
        for row in crate::pipeline::fit::fits_json(&study) {
            println!("{row}");
        }
    }
    eprintln!(
        "webtraction: {} webs fitted, {} solves ({} failed) in {:.1} s; {} tables written to {}",
        study.fits.len(),
        study.solves,
        study.failed_solves,
        t0.elapsed().as_secs_f64(),
        tables.len(),
        args.out.display()
    );
    report_rejects(&m)
}

fn ingest(args: &IngestArgs) -> Result<(), Error> {
    if !args.dataset.is_dir() {
        return Err(Error::Usage(format!(
            "{}: not a dataset folder",
            args.dataset.display()
        )));
    }
    let opts = crate::stats::roughness::FeatureOptions::default();
    let budget = memory_budget(args.memory_budget);
    let m = with_jobs(args.jobs, || {
        crate::pipeline::ingest::measure_with(&args.dataset, &opts, &budget)
    })?
    .map_err(|e| Error::Usage(format!("{}: {e}", args.dataset.display())))?;
    let tables = crate::pipeline::ingest::tables(&m);
    crate::pipeline::ingest::write_tables(&tables, &args.out)?;
    eprintln!(
        "webtraction: {} inputs; {} height maps, {} compression fits, {} friction strips, {} traction points; {} tables written to {}",
        m.inputs.len(),
        m.samples.len(),
        m.compliance.len(),
        m.friction.len(),
        m.traction.len(),
        tables.len(),
        args.out.display()
    );
    report_rejects(&m)
}

fn inspect(args: &InspectArgs) -> Result<(), Error> {
    let mut failed = 0;
    for f in &args.files {
        match crate::pipeline::inspect::inspect(f) {
            Ok(v) => {
                if args.json {
                    println!("{v}");
                } else {
                    println!("{}", serde_json::to_string_pretty(&v).unwrap_or_default());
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

fn synth(cmd: &SynthCommand) -> Result<(), Error> {
    let io = |p: &std::path::Path, e: std::io::Error| {
        Error::Output(crate::output::parquet::OutputError::Io {
            path: p.display().to_string(),
            source: e,
        })
    };
    match cmd {
        SynthCommand::Paper1999 { out, seed } => {
            let s = crate::synth::build_paper_dataset(out, *seed).map_err(|e| io(out, e))?;
            eprintln!(
                "webtraction: wrote {} files ({} bytes) to {}",
                s.files,
                s.bytes,
                out.display()
            );
        }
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
            crate::synth::writers::write_file(out, text.as_bytes()).map_err(|e| io(out, e))?;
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
            crate::synth::writers::write_file(out, text.as_bytes()).map_err(|e| io(out, e))?;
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
            crate::synth::writers::write_file(out, text.as_bytes()).map_err(|e| io(out, e))?;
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
            crate::synth::writers::write_file(out, &bytes).map_err(|e| io(out, e))?;
        }
    }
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
        let ok: Vec<&SpeedPoint> = results.iter().filter_map(|r| r.as_ref().ok()).collect();
        let table = profiles_table(&ok, &args.case.display().to_string());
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
