//! The command line, run as a subprocess on temporary files.

use std::path::PathBuf;

use crate::common::{bin, json_lines, ok, parquet_reader};

fn fig2() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("pipelines/cases/fig2.toml")
}

#[test]
fn simulate_json_has_the_documented_keys() {
    let lines = json_lines(
        bin()
            .args(["simulate", "--json", "--speeds", "0.7,0.8", "--case"])
            .arg(fig2()),
    );
    assert_eq!(lines.len(), 2);
    for key in [
        "speed_m_per_s",
        "min_clearance_um",
        "mid_wrap_clearance_um",
        "exit_min_clearance_um",
        "contact_fraction",
        "mu_ratio",
        "mu",
        "tension_N_per_m",
        "newton_iterations",
        "converged",
    ] {
        assert!(lines[0].get(key).is_some(), "missing {key}");
    }
    assert_eq!(lines[0]["converged"], true);
    let mid = lines[0]["mid_wrap_clearance_um"].as_f64().unwrap();
    assert!((mid - 2.98).abs() < 0.02);
    assert!(lines[1]["mu_ratio"].as_f64().unwrap() < lines[0]["mu_ratio"].as_f64().unwrap());
}

#[test]
fn simulate_writes_profiles_with_units() {
    let dir = crate::common::TempDir::new();
    let out = dir.path().join("fig2.parquet");
    let st = bin()
        .args(["simulate", "--case"])
        .arg(fig2())
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    ok(&st);
    let reader = parquet_reader(&out);
    let schema = reader.schema().clone();
    for (name, unit) in [
        ("x_m", "m"),
        ("clearance_m", "m"),
        ("air_pressure_Pa", "Pa"),
        ("contact_pressure_Pa", "Pa"),
        ("displacement_m", "m"),
    ] {
        let field = schema.field_with_name(name).unwrap();
        assert_eq!(field.metadata()["unit"], unit);
    }
    let rows: usize = reader.build().unwrap().map(|b| b.unwrap().num_rows()).sum();
    assert!(rows > 3 * 2000, "three speeds of profiles, got {rows} rows");
    // Nothing but the table is left in the folder (atomic write).
    let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(names.len(), 1);
}

#[test]
fn bad_case_file_names_file_and_key_and_exits_2() {
    let dir = crate::common::TempDir::new();
    let bad = dir.path().join("bad.toml");
    let text = std::fs::read_to_string(fig2())
        .unwrap()
        .replace("beta_Pa", "beta_kPa");
    std::fs::write(&bad, text).unwrap();
    let out = bin()
        .args(["simulate", "--case"])
        .arg(&bad)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.toml") && err.contains("beta_kPa"),
        "{err}"
    );
}

#[test]
fn synthesised_single_files_reduce_to_their_targets() {
    let dir = crate::common::TempDir::new();
    let run = |args: &[&str]| {
        let st = bin().args(args).output().unwrap();
        ok(&st);
    };
    let p = |n: &str| dir.path().join(n).display().to_string();
    run(&[
        "synth",
        "heightmap",
        "--s5p-um",
        "2.0",
        "--s5v-um",
        "1.5",
        "--out",
        &p("m.x3p"),
    ]);
    run(&[
        "synth",
        "traction",
        "--mu-d",
        "0.12",
        "--speed-m-per-s",
        "0.3",
        "--out",
        &p("t.csv"),
    ]);
    run(&[
        "synth",
        "friction",
        "--mu-kinetic",
        "0.21",
        "--out",
        &p("f.csv"),
    ]);
    run(&[
        "synth",
        "compression",
        "--alpha-um",
        "3.8",
        "--beta-pa",
        "12500",
        "--out",
        &p("c.csv"),
    ]);
    let v = json_lines(bin().args([
        "inspect",
        "--json",
        &p("m.x3p"),
        &p("t.csv"),
        &p("f.csv"),
        &p("c.csv"),
    ]));
    let f = |k: usize, key: &str| v[k][key].as_f64().unwrap();
    assert!((f(0, "S5p_m") - 2.0e-6).abs() < 0.01e-6 && (f(0, "S5v_m") - 1.5e-6).abs() < 0.01e-6);
    assert!((f(1, "mu_d_mean") - 0.12).abs() < 0.005);
    assert!((f(2, "mu_kinetic") - 0.21).abs() < 0.005);
    // The curve is a parabola in compression: power-law exponent 2, curvature beta/alpha^2.
    assert!((f(3, "power_law_exponent") - 2.0).abs() < 0.05);
    let k = f(3, "beta_over_alpha2_Pa_per_m2") * (3.8e-6f64).powi(2);
    assert!((k / 12_500.0 - 1.0).abs() < 0.03, "beta {k}");
}

#[test]
fn fit_writes_every_table_and_prints_the_fits() {
    let dir = crate::common::TempDir::new();
    let cfg = dir.path().join("quick.toml");
    // A small grid keeps the test short; the full protocol is tested in fit.rs.
    std::fs::write(
        &cfg,
        "[fit]\ngrid_points = 3\nmu0_sensitivity = [0.2]\nrefine = false\n[fit.mu0_override]\nweb1 = 0.33\n[predict]\npoints = 4\n",
    )
    .unwrap();
    let data = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("data/paper-1999");
    let out = dir.path().join("out");
    let rows = json_lines(
        bin()
            .args(["fit", "--json", "--jobs", "2", "--dataset"])
            .arg(&data)
            .arg("--config")
            .arg(&cfg)
            .arg("--out")
            .arg(&out),
    );
    assert_eq!(rows.len(), 8);
    assert_eq!(rows[0]["web_id"], "web1");
    assert_eq!(rows[0]["mu0"], 0.33);
    // `--json` prints exactly the contact_fits rows, keys and units as the columns.
    let fits = webtraction::output::read_table(&out.join("contact_fits.parquet")).unwrap();
    assert_eq!(rows, fits.json_rows());
    assert!(
        rows[0]["alpha_fit_m"].as_f64().unwrap() < 1e-4,
        "metres, not µm"
    );
    // Identical tables, byte for byte, on one thread.
    let out1 = dir.path().join("out1");
    let st = bin()
        .args(["fit", "--jobs", "1", "--dataset"])
        .arg(&data)
        .arg("--config")
        .arg(&cfg)
        .arg("--out")
        .arg(&out1)
        .output()
        .unwrap();
    assert!(st.status.success());
    // The published set: 17 tables (roller_transfer among them), the report, the
    // validation text and the manifest.
    let current = out.join("current");
    let mut names: Vec<_> = std::fs::read_dir(&current)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .filter(|n| n != "manifest.json") // records the thread count
        .collect();
    names.sort();
    assert_eq!(names.len(), 19, "{names:?}");
    assert!(std::fs::read_to_string(out.join("report.html"))
        .unwrap()
        .contains("<section id=\"contours\">"));
    for n in &names {
        let (a, b) = (
            std::fs::read(current.join(n)).unwrap(),
            std::fs::read(out1.join("current").join(n)).unwrap(),
        );
        assert!(a == b, "{n:?} differs between --jobs 2 and --jobs 1");
    }
    for t in [
        "engagement_heights",
        "contact_fits",
        "mu0_sensitivity",
        "fit_error_surface",
        "traction_predictions",
        "traction_loss_speeds",
        "roughness_summary",
        "traction_points",
        "rejects",
    ] {
        let r = parquet_reader(&out.join(format!("{t}.parquet")));
        for field in r.schema().fields() {
            assert!(
                field.metadata().contains_key("unit"),
                "{t}.{} has no unit",
                field.name()
            );
        }
        let kv = r.metadata().file_metadata().key_value_metadata().unwrap();
        assert!(
            kv.iter().any(|k| k.key == "inputs.sha256"),
            "{t} lacks input hashes"
        );
    }
    // A bad pipeline key is an error that names it.
    std::fs::write(&cfg, "[fit]\ngrid_pionts = 3\n").unwrap();
    let st = bin()
        .args(["fit", "--dataset"])
        .arg(&data)
        .arg("--config")
        .arg(&cfg)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(st.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&st.stderr).contains("grid_pionts"));
}

/// `roller` on the paper's web 5: the smooth roller, which loses traction below V, is not
/// a listed design; the first listed design (fewest grooves), solved again on a grid
/// twice as fine, keeps μ ≥ F·μ0 at every speed up to V; bad arguments exit 2 naming
/// the flag and its range.
#[test]
fn roller_lists_grooves_that_keep_traction_and_not_the_smooth_roller() {
    use webtraction::physics::{Grooves, Numerics, Simulator, TensionRule};
    let data = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("data/paper-1999");
    let (speed, keep) = (3.0, 0.8);
    let o = bin()
        .args([
            "roller",
            "--web",
            "web5",
            "--jobs",
            "2",
            "--json",
            "--dataset",
        ])
        .arg(&data)
        .args(["--speed", &speed.to_string(), "--keep", &keep.to_string()])
        .output()
        .unwrap();
    ok(&o);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let f = |x: &serde_json::Value| x.as_f64().unwrap();
    let smooth = &v["smooth"];
    assert_eq!(smooth["keeps"], false, "{smooth}");
    let lost = f(&smooth["keep_lost_at_m_per_s"]);
    assert!(lost < speed, "{smooth}");
    let designs = v["designs"].as_array().unwrap();
    assert!(!designs.is_empty(), "no design keeps traction: {v}");
    assert!(designs
        .iter()
        .all(|d| d["keeps"] == true && d["error"].is_null()));
    assert!(designs.iter().all(|d| !d["groove_pitch_m"].is_null()));
    // Fewest grooves first.
    let pitches: Vec<f64> = designs.iter().map(|d| f(&d["groove_pitch_m"])).collect();
    assert!(pitches.windows(2).all(|w| w[0] >= w[1]), "{pitches:?}");
    // The first design, re-solved on a finer grid: μ ≥ F μ0 up to V (solver tolerance
    // and the grid's change allowed for: 0.5 % of μ0).
    let d = &designs[0];
    let (alpha, beta, mu0, t) = (
        f(&v["alpha_m"]),
        f(&v["beta_Pa"]),
        f(&v["mu0"]),
        f(&v["tension_N_per_m"]),
    );
    let grooves = Grooves::try_new(
        f(&d["groove_pitch_m"]),
        f(&d["groove_width_m"]),
        f(&d["groove_depth_m"]),
    )
    .unwrap();
    let solve_to_v = |grooves: Option<Grooves>| -> Vec<f64> {
        let mut case = crate::common::table1_case(4, alpha, beta);
        case.mu0 = mu0;
        case.roller.grooves = grooves;
        case.numerics = Numerics::try_new(12.5e-6, 1.0, 0.05e-6).unwrap();
        let mut sim = Simulator::new(case, TensionRule::Fixed(t)).unwrap();
        crate::common::log_speeds(0.05, speed, 12)
            .into_iter()
            .map(|s| sim.solve(s).unwrap().mu / mu0)
            .collect()
    };
    let ratios = solve_to_v(Some(grooves));
    assert!(
        ratios.iter().all(|r| *r >= keep - 0.005),
        "{d}: mu/mu0 up to V on a finer grid {ratios:?}"
    );
    // And the smooth roller, on the same finer grid, really is below F at V.
    let smooth_ratios = solve_to_v(None);
    assert!(*smooth_ratios.last().unwrap() < keep, "{smooth_ratios:?}");
    // Bad arguments: exit 2, the flag and its range named.
    for (flag, value, range) in [
        ("--speed", "0", "[0.05, 30] m/s"),
        ("--keep", "1.5", "[0.05, 0.99]"),
        ("--tension", "-3", "[10, 5000] N/m"),
    ] {
        let mut args = vec![("--speed", "3"), ("--keep", "0.8")];
        args.retain(|a| a.0 != flag);
        args.push((flag, value));
        let mut c = bin();
        c.args(["roller", "--web", "web5", "--dataset"]).arg(&data);
        for (k, x) in args {
            c.arg(k).arg(x);
        }
        let o = c.output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{flag} {value}: {err}");
        assert!(err.contains(flag) && err.contains(range), "{err}");
    }
    let o = bin()
        .args([
            "roller",
            "--web",
            "web9",
            "--speed",
            "3",
            "--keep",
            "0.8",
            "--dataset",
        ])
        .arg(&data)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--web web9"));
}
