//! `webtraction run` end to end on a two-web copy of data/paper-1999 with a small fit
//! grid: incremental reruns give exactly the tables of a full recomputation; a run
//! SIGKILLed at named points and at random moments, or stopped by a full disk, leaves
//! the previous set readable and complete, and the next run completes and cleans up;
//! the terminal messages for wrong paths and outputs.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use crate::common::{bin, copy_dir, ok, parquet_reader, TempDir};

pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Catalogs, the roller's maps and every file of webs 5 and 8.
pub fn small_dataset(dir: &Path) -> PathBuf {
    let src = repo().join("data/paper-1999");
    let ds = dir.join("ds");
    copy_dir(&src.join("catalog"), &ds.join("catalog"));
    copy_dir(
        &src.join("roughness/roller1"),
        &ds.join("roughness/roller1"),
    );
    for web in ["web5", "web8"] {
        for kind in ["roughness", "compression", "friction", "traction"] {
            copy_dir(&src.join(kind).join(web), &ds.join(kind).join(web));
        }
    }
    ds
}

/// A small grid keeps each run to seconds; the protocol itself is tested in fit.rs.
pub fn quick_pipeline(dir: &Path, ds: &Path) -> PathBuf {
    let p = dir.join("quick.toml");
    std::fs::write(
        &p,
        format!(
            "[pipeline]\ndataset = {:?}\n[fit]\ngrid_points = 3\nmu0_sensitivity = [0.2]\nrefine = false\n[predict]\npoints = 4\n",
            ds.display().to_string()
        ),
    )
    .unwrap();
    p
}

fn run(pipeline: &Path, out: &Path, extra: &[&str]) -> Output {
    bin()
        .arg("run")
        .arg(pipeline)
        .arg("--out")
        .arg(out)
        .args(if extra.contains(&"--jobs") {
            &[][..]
        } else {
            &["--jobs", "2"][..]
        })
        .args(extra)
        .output()
        .unwrap()
}

/// A new traction log for web 5 at `speed` (a test point the dataset did not have).
fn add_traction_log(ds: &Path, speed: f64) {
    let out = ds.join(format!("traction/web5/web5-v{speed:.2}.csv"));
    let st = bin()
        .args(["synth", "traction", "--web-id", "web5", "--mu-d", "0.12"])
        .arg("--speed-m-per-s")
        .arg(speed.to_string())
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    ok(&st);
}

/// Every table of a published set: name -> (schema, file metadata, record batches).
pub type Set = Vec<(
    String,
    String,
    Vec<(String, String)>,
    Vec<arrow_array::RecordBatch>,
)>;

pub fn read_set(dir: &Path) -> Set {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".parquet"))
        .collect();
    names.sort();
    names
        .into_iter()
        .map(|n| {
            let r = parquet_reader(&dir.join(&n));
            let schema = format!("{:?}", r.schema());
            let mut kv: Vec<(String, String)> = r
                .metadata()
                .file_metadata()
                .key_value_metadata()
                .map(|v| {
                    v.iter()
                        .map(|k| (k.key.clone(), k.value.clone().unwrap_or_default()))
                        .collect()
                })
                .unwrap_or_default();
            kv.sort();
            let batches = r.build().unwrap().map(|b| b.unwrap()).collect();
            (n, schema, kv, batches)
        })
        .collect()
}

pub fn assert_same_sets(a: &Set, b: &Set, what: &str) {
    let names = |s: &Set| s.iter().map(|t| t.0.clone()).collect::<Vec<_>>();
    assert_eq!(names(a), names(b), "{what}: table names");
    for (x, y) in a.iter().zip(b) {
        assert_eq!(x.1, y.1, "{what}: {} schema", x.0);
        assert_eq!(x.2, y.2, "{what}: {} metadata", x.0);
        let rows = |s: &[arrow_array::RecordBatch]| s.iter().map(|b| b.num_rows()).sum::<usize>();
        assert_eq!(rows(&x.3), rows(&y.3), "{what}: {} rows", x.0);
        let cat = |s: &[arrow_array::RecordBatch]| arrow_select_concat(s);
        assert_eq!(cat(&x.3), cat(&y.3), "{what}: {} values", x.0);
    }
}

/// Row-major rendering of a table's values (exact: floats by their bits; lists and
/// records element by element).
fn arrow_select_concat(batches: &[arrow_array::RecordBatch]) -> Vec<String> {
    let mut out = Vec::new();
    for b in batches {
        for r in 0..b.num_rows() {
            let mut row = String::new();
            for c in b.columns() {
                row.push_str(&cell(c.as_ref(), r));
                row.push('|');
            }
            out.push(row);
        }
    }
    out
}

fn cell(c: &dyn arrow_array::Array, r: usize) -> String {
    use arrow_array::{
        Array, BooleanArray, Float64Array, Int64Array, ListArray, StringArray, StructArray,
    };
    let a = c.as_any();
    if c.is_null(r) {
        "null".to_string()
    } else if let Some(v) = a.downcast_ref::<Float64Array>() {
        format!("{:016x}", v.value(r).to_bits())
    } else if let Some(v) = a.downcast_ref::<Int64Array>() {
        v.value(r).to_string()
    } else if let Some(v) = a.downcast_ref::<BooleanArray>() {
        v.value(r).to_string()
    } else if let Some(v) = a.downcast_ref::<StringArray>() {
        format!("{:?}", v.value(r))
    } else if let Some(v) = a.downcast_ref::<ListArray>() {
        let items = v.value(r);
        let parts: Vec<String> = (0..items.len()).map(|k| cell(items.as_ref(), k)).collect();
        format!("[{}]", parts.join(","))
    } else if let Some(v) = a.downcast_ref::<StructArray>() {
        let parts: Vec<String> = v.columns().iter().map(|f| cell(f.as_ref(), r)).collect();
        format!("{{{}}}", parts.join(","))
    } else {
        panic!("unexpected column type {:?}", c.data_type())
    }
}

pub fn manifest(out: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(out.join("current/manifest.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

/// Leftovers of interrupted runs in an output folder.
fn stale(out: &Path) -> Vec<String> {
    let current = std::fs::read_link(out.join("current")).ok();
    let prev_or_current = |n: &str| current.as_ref().is_some_and(|c| c == Path::new(n));
    let mut gens = Vec::new();
    let mut tmp = Vec::new();
    for e in std::fs::read_dir(out).unwrap() {
        let n = e.unwrap().file_name().to_string_lossy().into_owned();
        if n.starts_with(".gen-") && !prev_or_current(&n) {
            gens.push(n);
        } else if n.contains(".tmp-") {
            tmp.push(n);
        }
    }
    // One earlier generation is kept on purpose (readers that resolved it a moment ago).
    if gens.len() <= 1 {
        gens.clear();
    }
    gens.extend(tmp);
    gens
}

#[test]
fn rerun_reuses_unchanged_webs_and_equals_a_full_run() {
    let dir = TempDir::new();
    let ds = small_dataset(dir.path());
    let p = quick_pipeline(dir.path(), &ds);
    let out = dir.path().join("out");
    let err = ok(&run(&p, &out, &[]));
    assert!(
        err.contains("summary") && err.contains("no earlier results"),
        "{err}"
    );
    let m1 = manifest(&out);
    assert_eq!(m1["generation"], 1);
    assert_eq!(
        m1["inputs"]["traction/web5/web5-v0.28.csv"]["feeds"],
        serde_json::json!(["web5"])
    );
    assert_eq!(
        m1["inputs"]["catalog/webs.csv"]["feeds"],
        serde_json::json!(["roller1", "web5", "web8"])
    );
    // Nothing new: no work, no new generation.
    let err = ok(&run(&p, &out, &[]));
    assert!(err.contains("nothing new"), "{err}");
    assert_eq!(manifest(&out)["generation"], 1);
    // A new traction log refits web 5 only.
    add_traction_log(&ds, 0.7);
    let err = ok(&run(&p, &out, &["--jobs", "1"]));
    assert!(err.contains("recomputed roller1, web5"), "{err}");
    let incremental_solves = solves(&err);
    let m3 = manifest(&out);
    assert_eq!(m3["units"]["web8"]["computed_in"], 1);
    assert_eq!(m3["units"]["web5"]["computed_in"], 2);
    assert_eq!(m3["units"]["web5"]["rows"]["traction_points"], 4);
    assert_eq!(m3["run"]["reused"], serde_json::json!(["web8"]));
    // The reused rows are exactly what a full recomputation gives.
    let full = dir.path().join("full");
    let full_solves = solves(&ok(&run(&p, &full, &["--full"])));
    // The diagnosis replayed web 8 from the memo: web 5's fits (one point new) and
    // the fits coupled through the shared exponent were solved again, web 8's were not,
    // nor its baseline sweep (0.60 of a full run's solves on 2026-12-25, 5597 of 9279
    // with the sweeps counted; without the memo about 0.9: the whole diagnosis and web
    // 5's fits).
    assert!(
        (incremental_solves as f64) < 0.7 * full_solves as f64,
        "{incremental_solves} solves after the new log, {full_solves} in a full run"
    );
    assert_same_sets(
        &read_set(&out.join("current")),
        &read_set(&full.join("current")),
        "incremental vs full",
    );
    // A removed file recomputes its web; a changed setting recomputes everything.
    std::fs::remove_file(ds.join("traction/web5/web5-v0.70.csv")).unwrap();
    let err = ok(&run(&p, &out, &[]));
    assert!(err.contains("recomputed roller1, web5"), "{err}");
    let text = std::fs::read_to_string(&p).unwrap() + "[fit.mu0_override]\nweb8 = 0.2\n";
    std::fs::write(&p, text).unwrap();
    let err = ok(&run(&p, &out, &[]));
    assert!(err.contains("pipeline settings changed"), "{err}");
    assert!(stale(&out).is_empty(), "{:?}", stale(&out));
    // The stable paths resolve to the current set.
    assert!(out.join("contact_fits.parquet").is_file());
    assert!(out.join("manifest.json").is_file());
}

/// The solves a run's summary reports ("… 19331 solves this run …").
fn solves(summary: &str) -> usize {
    summary
        .lines()
        .find_map(|l| {
            let (head, _) = l.split_once(" solves this run")?;
            head.rsplit(' ').next()?.parse().ok()
        })
        .unwrap_or_else(|| panic!("no solve count in {summary}"))
}

/// Start a run that holds at `point`, wait until it is there, SIGKILL it.
fn kill_at(p: &Path, out: &Path, point: &str) {
    let mut child = bin()
        .arg("run")
        .arg(p)
        .arg("--out")
        .arg(out)
        .args(["--jobs", "2"])
        .env("WEBTRACTION_TEST_HOLD_AT", point)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut reader = BufReader::new(child.stderr.take().unwrap());
    let mut seen = String::new();
    loop {
        let mut line = String::new();
        if reader.read_line(&mut line).unwrap() == 0 {
            let st = child.wait().unwrap();
            panic!("run ended ({st}) before {point}: {seen}");
        }
        if line.contains(&format!("test hold at {point}")) {
            break;
        }
        seen.push_str(&line);
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
}

/// The published set is complete: every table its manifest lists is readable.
fn assert_complete(out: &Path) -> Set {
    let m = manifest(out);
    let tables = m["tables"].as_object().unwrap();
    assert!(tables.len() >= 14, "{tables:?}");
    for t in tables.values() {
        let f = out.join("current").join(t["file"].as_str().unwrap());
        let rows: usize = parquet_reader(&f)
            .build()
            .unwrap()
            .map(|b| b.unwrap().num_rows())
            .sum();
        assert_eq!(rows as u64, t["rows"].as_u64().unwrap(), "{}", f.display());
    }
    read_set(&out.join("current"))
}

#[test]
fn sigkill_at_any_point_leaves_the_previous_set_and_the_next_run_completes() {
    let dir = TempDir::new();
    let ds = small_dataset(dir.path());
    let p = quick_pipeline(dir.path(), &ds);
    let out = dir.path().join("out");
    ok(&run(&p, &out, &[]));
    let points = [
        "hashed", "computed", "table-1", "table-9", "manifest", "switched",
    ];
    for (k, point) in points.iter().enumerate() {
        let before = assert_complete(&out);
        let gen_before = manifest(&out)["generation"].as_u64().unwrap();
        add_traction_log(&ds, 0.6 + 0.1 * k as f64);
        kill_at(&p, &out, point);
        let after = assert_complete(&out);
        if *point == "switched" {
            // Killed after the switch: the new set is the published one, complete.
            assert!(manifest(&out)["generation"].as_u64().unwrap() > gen_before);
        } else {
            assert_eq!(
                manifest(&out)["generation"].as_u64().unwrap(),
                gen_before,
                "{point}"
            );
            assert_same_sets(&before, &after, point);
            let unpublished = std::fs::read_dir(&out).unwrap().any(|e| {
                let n = e.unwrap().file_name().to_string_lossy().into_owned();
                n.strip_prefix(".gen-")
                    .and_then(|r| r.split('-').next()?.parse::<u64>().ok())
                    .is_some_and(|g| g > gen_before)
            });
            assert!(
                unpublished,
                "{point}: the killed run's folder is there to clean"
            );
        }
        let err = ok(&run(&p, &out, &[]));
        assert!(stale(&out).is_empty(), "{point}: {:?}", stale(&out));
        if *point != "switched" {
            assert!(err.contains("left by an interrupted run"), "{point}: {err}");
        }
    }
    // Kills at moments nobody chose: the set stays readable and complete throughout.
    for (k, ms) in [40u64, 400, 1500].iter().enumerate() {
        add_traction_log(&ds, 1.3 + 0.1 * k as f64);
        let mut child = bin()
            .arg("run")
            .arg(&p)
            .arg("--out")
            .arg(&out)
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(*ms));
        let _ = child.kill();
        child.wait().unwrap();
        assert_complete(&out);
    }
    ok(&run(&p, &out, &[]));
    assert!(stale(&out).is_empty(), "{:?}", stale(&out));
    let full = dir.path().join("full");
    ok(&run(&p, &full, &[]));
    assert_same_sets(
        &read_set(&out.join("current")),
        &read_set(&full.join("current")),
        "after kills vs uninterrupted",
    );
}

/// Run with the output folder on a disk that is nearly full, via `wrap`.
fn full_disk_case(
    dir: &Path,
    out: &Path,
    shrink: &dyn Fn(),
    grow: &dyn Fn(),
    wrap: &dyn Fn(&mut Command),
) {
    let ds = small_dataset(dir);
    let p = quick_pipeline(dir, &ds);
    ok(&run(&p, out, &[]));
    let before = assert_complete(out);
    add_traction_log(&ds, 0.7);
    shrink();
    let mut c = bin();
    wrap(&mut c);
    let o = c.arg("run").arg(&p).arg("--out").arg(out).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(
        err.contains("No space left") || err.contains("too large"),
        "{err}"
    );
    assert_same_sets(&before, &assert_complete(out), "after a full disk");
    assert_eq!(manifest(out)["generation"], 1);
    grow();
    ok(&run(&p, out, &[]));
    assert!(stale(out).is_empty(), "{:?}", stale(out));
    let full = dir.join("full");
    ok(&run(&p, &full, &[]));
    assert_same_sets(
        &read_set(&out.join("current")),
        &read_set(&full.join("current")),
        "after a full disk vs uninterrupted",
    );
}

fn du(p: &Path) -> u64 {
    let mut n = 0;
    for e in std::fs::read_dir(p).unwrap() {
        let e = e.unwrap();
        let m = e.path().symlink_metadata().unwrap();
        n += if m.is_dir() { du(&e.path()) } else { m.len() };
    }
    n
}

/// A real full filesystem: a small tmpfs mounted for the output folder (needs root,
/// which CI has). Without root the same property is tested below with RLIMIT_FSIZE.
#[test]
fn full_disk_tmpfs_leaves_the_previous_set() {
    let dir = TempDir::new();
    let mnt = dir.path().join("mnt");
    std::fs::create_dir_all(&mnt).unwrap();
    let mount = |opts: &str| {
        Command::new("mount")
            .args(["-t", "tmpfs", "-o", opts, "tmpfs"])
            .arg(&mnt)
            .status()
            .is_ok_and(|s| s.success())
    };
    if !mount("size=16m") {
        // Only a user who may not mount gets past this; as root (CI) it is a failure.
        let root = Command::new("id")
            .arg("-u")
            .output()
            .is_ok_and(|o| o.stdout.trim_ascii() == b"0");
        assert!(!root, "running as root but cannot mount a tmpfs");
        eprintln!("full_disk_tmpfs: not root, cannot mount a tmpfs: covered by the RLIMIT_FSIZE test only");
        return;
    }
    struct Unmount(PathBuf);
    impl Drop for Unmount {
        fn drop(&mut self) {
            let _ = Command::new("umount").arg(&self.0).status();
        }
    }
    let _guard = Unmount(mnt.clone());
    let out = mnt.join("out");
    let remount = |bytes: u64| {
        let st = Command::new("mount")
            .args(["-o", &format!("remount,size={bytes}")])
            .arg(&mnt)
            .status()
            .unwrap();
        assert!(st.success());
    };
    let used = std::cell::Cell::new(0);
    full_disk_case(
        dir.path(),
        &out,
        &|| {
            used.set(du(&out));
            // Room for about a third of a second set beside the first.
            remount(used.get() + used.get() / 3 + 8192);
        },
        &|| remount(16 << 20),
        &|_| {},
    );
}

/// The disk fills while a table is written: every file the run writes is capped at
/// 40 kB (RLIMIT_FSIZE, with SIGXFSZ ignored so the write fails with EFBIG the way
/// ENOSPC fails it) — the larger tables cannot be written.
#[test]
fn file_size_limit_leaves_the_previous_set() {
    let dir = TempDir::new();
    let out = dir.path().join("out");
    full_disk_case(dir.path(), &out, &|| {}, &|| {}, &|c: &mut Command| {
        *c = Command::new("sh");
        c.arg("-c")
            .arg("trap '' XFSZ; ulimit -f 40; exec \"$0\" \"$@\"")
            .arg(env!("CARGO_BIN_EXE_webtraction"));
    });
}

#[test]
fn wrong_paths_get_a_clear_message_and_their_exit_code() {
    let dir = TempDir::new();
    let out = dir.path().join("out");
    let go = |args: &[&str]| {
        let o = bin().current_dir(repo()).args(args).output().unwrap();
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    let o = out.display().to_string();
    let (code, err) = go(&["run", "--dataset", "data", "--out", &o]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("did you mean --dataset data/paper-1999"),
        "{err}"
    );
    let (code, err) = go(&[
        "run",
        "--dataset",
        "data/paper-1999/traction/web5",
        "--out",
        &o,
    ]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("is inside the dataset") && err.contains("data/paper-1999"),
        "{err}"
    );
    let (code, err) = go(&["run", "--dataset", "no/such/place", "--out", &o]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("no/such/place: no such dataset folder"),
        "{err}"
    );
    let empty = dir.path().join("empty");
    std::fs::create_dir_all(empty.join("catalog")).unwrap();
    std::fs::create_dir_all(empty.join("traction")).unwrap();
    let (code, err) = go(&[
        "run",
        "--dataset",
        &empty.display().to_string(),
        "--out",
        &o,
    ]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("empty dataset"), "{err}");
    // The output is checked before any work.
    let (code, err) = go(&["run", "--out", "README.md"]);
    assert_eq!(code, Some(3), "{err}");
    assert!(
        err.contains("README.md: exists and is not a folder"),
        "{err}"
    );
    assert!(!err.contains("measure"), "no work before the check: {err}");
    let (code, err) = go(&["run", "--out", "README.md/sub"]);
    assert_eq!(code, Some(3), "{err}");
    assert!(err.contains("not writable"), "{err}");
    // A bad pipeline file names file, line, table and key.
    let bad = dir.path().join("bad.toml");
    std::fs::write(
        &bad,
        "[pipeline]\ndataset = \"data/paper-1999\"\n[predict]\npoints = 4\nspeed = 2\n",
    )
    .unwrap();
    let (code, err) = go(&["run", &bad.display().to_string(), "--out", &o]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("bad.toml:5: unknown key `speed` in [predict]"),
        "{err}"
    );
}

#[test]
fn warnings_come_before_the_summary_and_rejects_exit_1() {
    let dir = TempDir::new();
    let ds = small_dataset(dir.path());
    std::fs::write(ds.join("traction/notes.txt"), "not a log").unwrap();
    let p = quick_pipeline(dir.path(), &ds);
    let out = dir.path().join("out");
    let o = run(&p, &out, &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    let warn = err
        .find("traction/notes.txt")
        .expect("the reject is printed");
    let summary = err.find("webtraction: summary").expect("a summary");
    assert!(warn < summary, "{err}");
    assert!(err.contains("1 rejected"), "{err}");
    // Not a terminal: no progress bars.
    assert!(!err.contains('\r') && !err.contains("\u{1b}["), "{err:?}");
    // A no-op rerun reports the same status.
    let o = run(&p, &out, &[]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("nothing new"));
}

#[test]
fn validate_lists_what_would_be_rejected_and_writes_nothing() {
    let dir = TempDir::new();
    let ds = small_dataset(dir.path());
    std::fs::write(
        ds.join("traction/web5/broken.csv"),
        "# format = traction-log/1\n",
    )
    .unwrap();
    let p = quick_pipeline(dir.path(), &ds);
    let before: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    let o = bin().arg("validate").arg(&p).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("error: traction/web5/broken.csv"), "{err}");
    assert!(
        err.contains("7 traction points over 2 webs; 1 rejected"),
        "{err}"
    );
    assert!(err.contains("Nothing was fitted or written"), "{err}");
    let after: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(before, after, "validate wrote something");
    // Without the bad file: exit 0.
    std::fs::remove_file(ds.join("traction/web5/broken.csv")).unwrap();
    let o = bin()
        .arg("validate")
        .arg("--dataset")
        .arg(&ds)
        .arg(&p)
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}
