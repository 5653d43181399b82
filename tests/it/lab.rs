//! Lab-style use, end to end: tests numbered per web, every command run from a folder
//! outside the checkout, settings checked against their ranges before any work, a web that
//! cannot be fitted named (and in no fit table), logs on two rollers, output folders that
//! would mix with inputs or drop a wider command's tables, file names that are not UTF-8
//! or hold a newline, `--jobs` above the cores, the closing line, and the README's cron
//! line run twice.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Output;

use crate::common::{bin, copy_dir, ok, parquet_reader, read_rejects, TempDir};
use crate::run::{assert_same_sets, manifest, quick_pipeline, read_set, repo, small_dataset};

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Every non-null value of a string column.
fn strings(path: &Path, col: &str) -> Vec<String> {
    use arrow_array::{Array, StringArray};
    let mut v = Vec::new();
    for b in parquet_reader(path).build().unwrap() {
        let b = b.unwrap();
        let a = b
            .column_by_name(col)
            .unwrap_or_else(|| panic!("{}: no column {col}", path.display()));
        let a = a.as_any().downcast_ref::<StringArray>().unwrap();
        v.extend(
            (0..a.len())
                .filter(|&i| !a.is_null(i))
                .map(|i| a.value(i).to_string()),
        );
    }
    v
}

fn set(v: Vec<String>) -> BTreeSet<String> {
    v.into_iter().collect()
}

/// Replace the value of header key `key` of a log.
fn set_header(path: &Path, key: &str, value: &str) {
    let text = std::fs::read_to_string(path).unwrap();
    let prefix = format!("# {key} = ");
    assert!(text.contains(&prefix), "{}: no {key}", path.display());
    let out: String = text
        .lines()
        .map(|l| {
            if l.starts_with(&prefix) {
                format!("{prefix}{value}\n")
            } else {
                format!("{l}\n")
            }
        })
        .collect();
    std::fs::write(path, out).unwrap();
}

fn ingest(ds: &Path, out: &Path, extra: &[&str]) -> Output {
    bin()
        .args(["ingest", "--jobs", "2", "--dataset"])
        .arg(ds)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

/// `fit` of dataset `ds` with pipeline file `p` into `out`, on two threads.
fn fit(ds: &Path, p: &Path, out: &Path) -> std::process::Command {
    let mut c = bin();
    c.args(["fit", "--jobs", "2", "--dataset"])
        .arg(ds)
        .arg("--config")
        .arg(p)
        .arg("--out")
        .arg(out);
    c
}

/// (file, severity, field) of every reject of a published set.
fn rejects(out: &Path) -> BTreeSet<(String, String, Option<String>)> {
    read_rejects(&out.join("current/rejects.parquet"))
        .into_iter()
        .map(|r| (r.file, r.severity, r.field))
        .collect()
}

#[test]
fn an_incremental_run_checks_a_new_test_id_against_the_unchanged_logs_of_its_web() {
    let dir = TempDir::new();
    let ds = small_dataset(dir.path());
    let out = dir.path().join("out");
    ok(&ingest(&ds, &out, &[]));
    // A new web-8 log with a test id of web 5: another test, kept. A new web-5 log with
    // the test id of an unchanged web-5 log: both rejected.
    let old = "traction/web5/web5-v0.28.csv";
    let (same, other) = (
        "traction/web5/web5-v0.28-repeat.csv",
        "traction/web8/web8-as-web5.csv",
    );
    std::fs::copy(ds.join(old), ds.join(same)).unwrap();
    let text = std::fs::read_to_string(ds.join("traction/web8/web8-v0.28.csv")).unwrap();
    std::fs::write(
        ds.join(other),
        text.replace("# test_id = web8-v0.28", "# test_id = web5-v0.28"),
    )
    .unwrap();
    let o = ingest(&ds, &out, &[]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("recomputed roller1, web5, web8"), "{err}");
    let r = rejects(&out);
    for f in [old, same] {
        assert!(
            r.contains(&(f.into(), "error".into(), Some("test_id".into()))),
            "{f}: {r:?}"
        );
    }
    assert!(!r.iter().any(|x| x.0 == other), "{r:?}");
    let files = set(strings(
        &out.join("current/traction_points.parquet"),
        "file",
    ));
    assert!(files.contains(other) && !files.contains(old) && !files.contains(same));
    // The same as a full run, and the manifest has each file feeding its own web.
    let full = dir.path().join("full");
    ingest(&ds, &full, &[]);
    assert_same_sets(
        &read_set(&out.join("current")),
        &read_set(&full.join("current")),
        "incremental vs full",
    );
    let m = manifest(&out);
    assert_eq!(m["inputs"][other]["feeds"], serde_json::json!(["web8"]));
    assert_eq!(m["inputs"][old]["feeds"], serde_json::json!(["web5"]));
}

#[test]
fn commands_work_from_a_folder_outside_the_checkout() {
    let dir = TempDir::new();
    assert!(
        !dir.path().starts_with(repo()),
        "the temp dir is outside the checkout"
    );
    let ds = small_dataset(dir.path());
    let cwd = dir.path().join("elsewhere");
    std::fs::create_dir_all(&cwd).unwrap();
    let go = |args: &[&str]| bin().current_dir(&cwd).args(args).output().unwrap();
    let d = ds.display().to_string();
    // With --dataset and no pipeline file, the embedded defaults apply.
    let err = ok(&go(&["validate", "--dataset", &d]));
    assert!(err.contains("7 traction points over 2 webs"), "{err}");
    let f = dir.path().join("fit").display().to_string();
    let fit_out = ok(&go(&["fit", "--dataset", &d, "--out", &f, "--jobs", "2"]));
    assert!(fit_out.contains("fits        2 webs"), "{fit_out}");
    ok(&go(&["run", "--dataset", &d, "--jobs", "2"]));
    // The default output is out/<dataset folder name>, in the current folder.
    let out = cwd.join("out/ds");
    assert_eq!(manifest(&out)["pipeline"]["file"], serde_json::Value::Null);
    assert_eq!(
        set(strings(&out.join("contact_fits.parquet"), "web_id")),
        set(vec!["web5".into(), "web8".into()])
    );
    // `diagnose` has the same stages and defaults: nothing new in the same folder.
    let err = ok(&go(&["diagnose", "--dataset", &d, "--jobs", "2"]));
    assert!(err.contains("nothing new"), "{err}");
    // Without a pipeline file or a dataset: the paper's pipeline of the source tree.
    let err = ok(&go(&["validate"]));
    assert!(
        err.contains(&format!(
            "{}: 240 files",
            repo().join("data/paper-1999").display()
        )),
        "{err}"
    );
    assert!(!repo().join("out/ds").exists(), "wrote into the checkout");
}

#[test]
fn settings_outside_their_range_stop_every_command_before_any_work() {
    let dir = TempDir::new();
    let ds = small_dataset(dir.path());
    let out = dir.path().join("out");
    let d = ds.display().to_string();
    let o = out.display().to_string();
    let write = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, format!("[pipeline]\ndataset = {d:?}\n{text}")).unwrap();
        p.display().to_string()
    };
    let cases: Vec<(Vec<String>, String)> = vec![
        (
            vec!["run".into(), write("a.toml", "[fit]\ngrid_points = 0\n"), "--out".into(), o.clone()],
            "a.toml:4: `grid_points` in [fit] = 0 is outside its allowed range: a whole number from 2 to 50".into(),
        ),
        (
            vec!["validate".into(), write("b.toml", "[diagnose]\nlevel = 2\n")],
            "b.toml:4: `level` in [diagnose] = 2 is outside its allowed range: (0, 0.5]".into(),
        ),
        (
            vec!["fit".into(), "--dataset".into(), d.clone(), "--out".into(), o.clone(), "--config".into(), write("c.toml", "[fit]\nmeasurement_ci95 = 0\n")],
            "c.toml:4: `measurement_ci95` in [fit] = 0 is outside its allowed range: (0, 0.5]".into(),
        ),
        (
            vec!["diagnose".into(), "--dataset".into(), d.clone(), "--out".into(), o.clone(), "--config".into(), write("d.toml", "[predict]\nspeeds_m_per_s = [0.0, 10.0]\n")],
            "d.toml:4: `speeds_m_per_s` in [predict] = [0.0, 10.0] is outside its allowed range: [low, high] with 0 < low < high <= 100 (m/s)".into(),
        ),
        (
            vec!["run".into(), write("e.toml", "[fit.mu0_override]\nweb5 = -0.2\n"), "--out".into(), o.clone()],
            "e.toml:4: `web5` in [fit.mu0_override] = -0.2 is outside its allowed range: web ids of catalog/webs.csv, each mu0 in (0, 2)".into(),
        ),
        (
            vec!["run".into(), write("f.toml", "[fit.mu0_override]\nwbe5 = 0.2\n"), "--out".into(), o.clone()],
            format!("f.toml:4: `wbe5` in [fit.mu0_override] is not a web of {d}/catalog/webs.csv (its webs: web1, web2, web3, web4, web5, web6, web7, web8)"),
        ),
        (
            vec!["validate".into(), write("g.toml", "[fit.mu0_sensitivity_override]\nweb9 = [0.2]\n")],
            "g.toml:4: `web9` in [fit.mu0_sensitivity_override] is not a web of".into(),
        ),
        (
            vec!["run".into(), write("h.toml", "[diagnose]\ncandidates = [\"magnetism\"]\n"), "--out".into(), o.clone()],
            "unknown extension".into(),
        ),
    ];
    for (args, message) in cases {
        let st = bin().args(&args).output().unwrap();
        let err = stderr(&st);
        assert_eq!(st.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(&message), "{args:?}: {message:?} not in {err}");
        assert!(!out.exists(), "{args:?}: wrote {}", out.display());
    }
}

/// The small dataset's quick pipeline with a quick diagnosis.
fn quick_with_diagnosis(dir: &Path, ds: &Path, extra: &str) -> PathBuf {
    let p = quick_pipeline(dir, ds);
    let text = std::fs::read_to_string(&p).unwrap()
        + "[diagnose]\ngrid_points = 3\ncandidates = [\"friction-load\"]\n"
        + extra;
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn a_web_without_mu0_is_named_with_its_fix_and_in_no_fit_table() {
    let dir = TempDir::new();
    let ds = small_dataset(dir.path());
    std::fs::remove_dir_all(ds.join("friction/web8")).unwrap();
    let p = quick_with_diagnosis(dir.path(), &ds, "");
    let out = dir.path().join("out");
    let run = |p: &Path| {
        bin()
            .arg("run")
            .arg(p)
            .arg("--out")
            .arg(&out)
            .args(["--jobs", "2"])
            .output()
            .unwrap()
    };
    let o = run(&p);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    let line = err
        .lines()
        .find(|l| {
            l.starts_with("webtraction: error: friction/web8/: mu0: web \"web8\" cannot be fitted")
        })
        .unwrap_or_else(|| panic!("no error naming web8: {err}"));
    assert!(
        line.contains("friction/web8/ holds no friction strip")
            && line.contains("its 4 traction points are in traction_points")
            && line.contains("set `web8 = <mu0>` in [fit.mu0_override]"),
        "{line}"
    );
    assert!(
        err.contains("0 rejected, 0 warnings; 1 web(s) not fitted")
            && err.contains("finished with 0 rejected files, 1 web not fitted"),
        "{err}"
    );
    // validate says the same before any fit.
    let v = bin().arg("validate").arg(&p).output().unwrap();
    let verr = stderr(&v);
    assert_eq!(v.status.code(), Some(1), "{verr}");
    assert!(
        verr.contains("webtraction: error: friction/web8/: mu0: web \"web8\" cannot be fitted")
            && verr.contains("1 web(s) that could not be fitted"),
        "{verr}"
    );
    let cur = out.join("current");
    let web5 = set(vec!["web5".into()]);
    for (table, col) in [
        ("contact_fits", "web_id"),
        ("mu0_sensitivity", "web_id"),
        ("fit_error_surface", "web_id"),
        ("traction_predictions", "web_id"),
        ("traction_loss_speeds", "web_id"),
        ("web_profiles", "web_id"),
        ("web_profile_speeds", "web_id"),
        ("residuals", "web_id"),
    ] {
        let got = set(strings(&cur.join(format!("{table}.parquet")), col));
        assert_eq!(got, web5, "{table}");
    }
    let scopes = set(strings(&cur.join("diagnosis.parquet"), "scope"));
    assert!(!scopes.contains("web8"), "{scopes:?}");
    assert!(scopes.contains("web5"), "{scopes:?}");
    // The measurements stay: web 8's four test points.
    let tp = strings(&cur.join("traction_points.parquet"), "web_id");
    assert_eq!(tp.iter().filter(|w| *w == "web8").count(), 4);
    // The fix the message names: an override fits web 8 everywhere.
    let p = quick_with_diagnosis(dir.path(), &ds, "[fit.mu0_override]\nweb8 = 0.2\n");
    ok(&run(&p));
    let both = set(vec!["web5".into(), "web8".into()]);
    for table in [
        "contact_fits",
        "mu0_sensitivity",
        "traction_predictions",
        "residuals",
    ] {
        let got = set(strings(&cur.join(format!("{table}.parquet")), "web_id"));
        assert_eq!(got, both, "{table}");
    }
}

#[test]
fn a_web_with_logs_on_two_rollers_is_fitted_on_the_one_with_most_logs_and_predicted_on_the_other() {
    let dir = TempDir::new();
    let ds = small_dataset(dir.path());
    let rollers = ds.join("catalog/rollers.csv");
    let text = std::fs::read_to_string(&rollers).unwrap() + "roller2,grooved roller,0.0508,1.5\n";
    std::fs::write(&rollers, text).unwrap();
    let moved = "traction/web5/web5-v0.28-roller2.csv";
    std::fs::copy(ds.join("traction/web5/web5-v0.28.csv"), ds.join(moved)).unwrap();
    set_header(&ds.join(moved), "roller_id", "roller2");
    set_header(&ds.join(moved), "test_id", "web5-v0.28-roller2");
    let p = quick_pipeline(dir.path(), &ds);
    let out = dir.path().join("out");
    let o = fit(&ds, &p, &out).arg("--json").output().unwrap();
    let err = ok(&o);
    assert!(
        err.contains(&format!("webtraction: warning: {moved}: roller_id: web \"web5\" has traction logs on 2 nonvented rollers (roller1: 3, roller2: 1); alpha, beta are fitted on one, \"roller1\"")),
        "{err}"
    );
    let rows = crate::common::parse_json_lines(&o.stdout);
    let web5 = rows.iter().find(|r| r["web_id"] == "web5").unwrap();
    assert_eq!(web5["test_points"], 3, "roller1's logs only");
    // The log is measured all the same.
    let files = set(strings(
        &out.join("current/traction_points.parquet"),
        "file",
    ));
    assert!(files.contains(moved));
    // The log on roller2 is predicted from roller1's fit, out of sample.
    let transfer = strings(&out.join("current/roller_transfer.parquet"), "roller_id");
    assert_eq!(transfer, ["roller2"]);
    let curves = set(strings(
        &out.join("current/traction_predictions.parquet"),
        "roller_id",
    ));
    assert_eq!(curves, set(vec!["roller1".into(), "roller2".into()]));
}

/// Two measured rollers: each web's engagement height is made with the roughness of the
/// roller it is fitted on. web5's logs all name roller2, whose maps are roller1's with every
/// height doubled; web8 stays on roller1. Eq. 12 is linear in the heights, so web5's α_r is
/// twice web8's.
#[test]
fn each_web_engages_the_roughness_of_the_roller_it_is_fitted_on() {
    let dir = TempDir::new();
    let ds = small_dataset(dir.path());
    let rollers = ds.join("catalog/rollers.csv");
    let text = std::fs::read_to_string(&rollers).unwrap() + "roller2,second roller,0.0508,1.5\n";
    std::fs::write(&rollers, text).unwrap();
    for loc in ["loc1", "loc2"] {
        let from = ds.join("roughness/roller1").join(loc);
        let to = ds.join("roughness/roller2").join(loc);
        std::fs::create_dir_all(&to).unwrap();
        for e in std::fs::read_dir(&from).unwrap() {
            let e = e.unwrap();
            let text = std::fs::read_to_string(e.path()).unwrap();
            let doubled: String = text
                .lines()
                .map(|l| {
                    if l.starts_with("# surface_id") {
                        "# surface_id = roller2\n".to_string()
                    } else if l.starts_with('#') {
                        format!("{l}\n")
                    } else {
                        let z: Vec<String> = l
                            .split_whitespace()
                            .map(|v| format!("{}", 2.0 * v.parse::<f64>().unwrap()))
                            .collect();
                        format!("{}\n", z.join(" "))
                    }
                })
                .collect();
            std::fs::write(to.join(e.file_name()), doubled).unwrap();
        }
    }
    for e in std::fs::read_dir(ds.join("traction/web5")).unwrap() {
        set_header(&e.unwrap().path(), "roller_id", "roller2");
    }
    let p = quick_pipeline(dir.path(), &ds);
    let out = dir.path().join("out");
    ok(&fit(&ds, &p, &out).output().unwrap());
    let table = out.join("current/engagement_heights.parquet");
    let webs = strings(&table, "web_id");
    let alpha_r = crate::fit::column(&table, "alpha_roller_m");
    let of = |w: &str| alpha_r[webs.iter().position(|x| x == w).unwrap()].unwrap();
    let ratio = of("web5") / of("web8");
    assert!((ratio - 2.0).abs() < 1e-6, "α_r web5 / web8 = {ratio}");
}

#[test]
fn output_folders_that_mix_with_inputs_or_drop_tables_are_refused() {
    let dir = TempDir::new();
    let ds = small_dataset(dir.path());
    let p = quick_pipeline(dir.path(), &ds);
    // Inside the dataset (through a path that leaves and re-enters it, too).
    for inside in [ds.join("out"), ds.join("traction/../results")] {
        let o = bin()
            .arg("run")
            .arg(&p)
            .arg("--out")
            .arg(&inside)
            .output()
            .unwrap();
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(
            err.contains("the output folder is inside the dataset"),
            "{err}"
        );
    }
    assert!(!ds.join("out").exists() && !ds.join("results").exists());
    // `ingest` into a `fit` folder: refused, the fit's set stays published.
    let out = dir.path().join("out");
    ok(&fit(&ds, &p, &out).output().unwrap());
    let before = read_set(&out.join("current"));
    let o = ingest(&ds, &out, &[]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("holds generation 1 of a run with the stages measure, fit")
            && err.contains("this command computes measure only")
            && err.contains("would remove the tables of fit"),
        "{err}"
    );
    assert_eq!(manifest(&out)["generation"], 1);
    assert_same_sets(
        &before,
        &read_set(&out.join("current")),
        "after the refusal",
    );
}

#[test]
fn file_names_are_kept_losslessly_and_cannot_forge_console_lines() {
    use std::ffi::OsStr;
    use std::os::unix::ffi::OsStrExt;
    let dir = TempDir::new();
    let ds = small_dataset(dir.path());
    let web5 = ds.join("traction/web5");
    // Two Latin-1 names that a lossy conversion maps to one.
    for (k, b) in [0xe9u8, 0xe8].into_iter().enumerate() {
        let mut name = b"web5-v0.28-".to_vec();
        name.push(b);
        name.extend_from_slice(b".csv");
        let p = web5.join(OsStr::from_bytes(&name));
        std::fs::copy(web5.join("web5-v0.28.csv"), &p).unwrap();
        set_header(&p, "test_id", &format!("latin-{k}"));
    }
    std::fs::write(
        web5.join("bad\nwebtraction: error: forged.csv"),
        "# format = traction-log/1\n",
    )
    .unwrap();
    let out = dir.path().join("out");
    let o = ingest(&ds, &out, &[]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        !err.lines()
            .any(|l| l.starts_with("webtraction: error: forged")),
        "{err}"
    );
    assert!(
        err.contains("webtraction: error: traction/web5/bad\\u{a}webtraction: error: forged.csv"),
        "{err}"
    );
    let (e9, e8) = (
        "traction/web5/web5-v0.28-\\xe9.csv",
        "traction/web5/web5-v0.28-\\xe8.csv",
    );
    let m = manifest(&out);
    assert!(
        m["inputs"][e9].is_object() && m["inputs"][e8].is_object(),
        "{:#}",
        m["inputs"]
    );
    let files = strings(&out.join("current/traction_points.parquet"), "file");
    assert!(files.contains(&e9.to_string()) && files.contains(&e8.to_string()));
    // An edit of one of them is seen.
    let mut name = b"web5-v0.28-".to_vec();
    name.extend_from_slice(b"\xe9.csv");
    set_header(&web5.join(OsStr::from_bytes(&name)), "operator", "edited");
    let err = stderr(&ingest(&ds, &out, &[]));
    assert!(err.contains("recomputed roller1, web5"), "{err}");
}

#[test]
fn jobs_above_the_cores_are_capped_and_the_closing_line_names_the_tables_written() {
    let dir = TempDir::new();
    let ds = small_dataset(dir.path());
    let out = dir.path().join("out");
    let err = ok(&bin()
        .args(["ingest", "--jobs", "1000", "--dataset"])
        .arg(&ds)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap());
    let cores = std::thread::available_parallelism().unwrap().get();
    assert!(
        err.contains(&format!(
            "--jobs 1000 is more than the {cores} cores of this machine: using {cores}"
        )),
        "{err}"
    );
    assert_eq!(manifest(&out)["run"]["jobs"], cores);
    let mut written: Vec<String> = std::fs::read_dir(out.join("current"))
        .unwrap()
        .filter_map(|e| {
            let n = e.unwrap().file_name().to_string_lossy().into_owned();
            n.strip_suffix(".parquet").map(str::to_string)
        })
        .collect();
    written.sort();
    assert_eq!(written.len(), 8, "{written:?}");
    let line = err.lines().find(|l| l.starts_with("  tables")).unwrap();
    let names = line
        .split_once("/: ")
        .and_then(|(_, r)| r.split_once(" (each"))
        .map(|(n, _)| n)
        .unwrap_or_else(|| panic!("{line}"));
    assert_eq!(names, written.join(", "), "{line}");
    assert!(line.ends_with("report.html, manifest.json"), "{line}");
}

/// The lines of the README's fenced block of `lang` after `after`, trimmed.
fn readme_block(after: &str, lang: &str) -> Vec<String> {
    let text = std::fs::read_to_string(repo().join("README.md")).unwrap();
    let start = text
        .find(after)
        .unwrap_or_else(|| panic!("README: no {after:?}"));
    let fence = format!("```{lang}\n");
    let body = &text[start..];
    let b = body.find(&fence).unwrap() + fence.len();
    let e = body[b..].find("```").unwrap();
    body[b..b + e]
        .lines()
        .map(|l| l.trim().to_string())
        .filter(|l| !l.is_empty())
        .collect()
}

#[test]
fn the_readme_cron_line_runs_twice_from_outside_the_checkout() {
    let dir = TempDir::new();
    let lab = dir.path().join("srv/lab");
    let checkout = lab.join("webtraction");
    std::fs::create_dir_all(checkout.join("target/release")).unwrap();
    std::fs::create_dir_all(checkout.join("pipelines")).unwrap();
    std::os::unix::fs::symlink(
        env!("CARGO_BIN_EXE_webtraction"),
        checkout.join("target/release/webtraction"),
    )
    .unwrap();
    copy_dir(&repo().join("data/paper-1999"), &lab.join("dataset"));
    let here = lab.display().to_string();
    let toml = readme_block("Write a pipeline file", "toml").join("\n") + "\n";
    assert!(toml.contains("/srv/lab/dataset"), "{toml}");
    std::fs::write(
        checkout.join("pipelines/lab.toml"),
        toml.replace("/srv/lab", &here),
    )
    .unwrap();
    let cron = readme_block("with cron", "cron");
    assert_eq!(cron.len(), 1, "{cron:?}");
    // Minute, hour, day, month, weekday, then the command.
    let command: String = cron[0]
        .split_whitespace()
        .skip(5)
        .collect::<Vec<_>>()
        .join(" ");
    let command = command.replace("/srv/lab", &here);
    let elsewhere = dir.path().join("home");
    std::fs::create_dir_all(&elsewhere).unwrap();
    let go = || {
        std::process::Command::new("sh")
            .arg("-c")
            .arg(&command)
            .current_dir(&elsewhere)
            .status()
            .unwrap()
    };
    assert!(go().success(), "{command}");
    let results = lab.join("results");
    assert_eq!(manifest(&results)["generation"], 1);
    assert_eq!(
        strings(&results.join("contact_fits.parquet"), "web_id").len(),
        8
    );
    let log = std::fs::read_to_string(lab.join("results.log")).unwrap();
    // The second night: nothing new, nothing written, nothing said (--quiet).
    assert!(go().success(), "{command}");
    assert_eq!(manifest(&results)["generation"], 1);
    assert_eq!(
        std::fs::read_to_string(lab.join("results.log")).unwrap(),
        log
    );
}
