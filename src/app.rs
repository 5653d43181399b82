//! Subcommand dispatch and the top-level loops. Prints results; errors go back to
//! `main` with an exit code.

use std::io::Write;

use serde_json::json;

use crate::cli::{Cli, Command, SimulateArgs};
use crate::config::case::{check_speeds, load_case};
use crate::error::Error;
use crate::output::parquet::write_atomic;
use crate::output::profiles::profiles_table;
use crate::physics::{Simulator, SolveError, SpeedPoint};

pub fn run(cli: Cli) -> Result<(), Error> {
    match cli.command {
        Command::Simulate(args) => simulate(&args),
    }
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
