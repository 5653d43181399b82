//! Readers against real X3P files and hand checks, the invalid-file corpus with its
//! error messages snapshotted, and a batch with bad files (issue 3).

use crate::common::copy_dir;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};
use webtraction::ingest::{
    read_ascii, read_compression, read_friction, read_traction, read_webs, read_x3p,
};

/// Real instrument files (origin and licence: tests/fixtures/x3p/README.md).
fn real_x3p(name: &str) -> PathBuf {
    fixtures().join("x3p").join(name)
}

fn fixtures() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}

#[test]
fn real_x3p_files_read_as_main_xml_says() {
    // Points listed in main.xml, and the same surface in data.bin with valid.bin.
    for f in ["ISO5436-sample1.x3p", "ISO5436-sample1_bin.x3p"] {
        let m = read_x3p(&real_x3p(f)).unwrap();
        assert_eq!((m.nx, m.ny), (4, 4), "{f}");
        assert_eq!(m.dx, 1.6016e-2);
        assert_eq!(m.z[0], 4.86219120804151e-1);
        assert_eq!(m.z[1], 3.46341436648013e-3);
        assert!(m.z[7].is_nan(), "{f}: the 8th point is missing");
        assert_eq!(m.valid_count(), 15);
        assert!(m.warnings.is_empty(), "{f}: {:?}", m.warnings);
    }
    // Integer heights with increment 0.001 and offset -0.5: 986 -> 0.486, 503 -> 0.003.
    for f in ["ISO5436-sample4.x3p", "ISO5436-sample4_bin.x3p"] {
        let m = read_x3p(&real_x3p(f)).unwrap();
        assert!(
            (m.z[0] - 0.486).abs() < 1e-12 && (m.z[1] - 0.003).abs() < 1e-12,
            "{f}"
        );
        assert_eq!(m.valid_count(), 15);
    }
    // Absolute y axis (integer, increment 2, offset 1) and a z offset of 2.
    let m = read_x3p(&real_x3p("ISO5436-sample3.x3p")).unwrap();
    assert_eq!(m.dy, 2.0);
    assert!((m.z[0] - 2.486219120804151).abs() < 1e-12);
    // Point cloud: rejected with that reason.
    let e = read_x3p(&real_x3p("ISO5436-sample2.x3p"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("point cloud (FeatureType PCL)"), "{e}");
    // Alicona scan: 860 x 634 float32; hand checks from the raw data.bin: 539 944
    // finite points (5 296 are ±inf, the rest NaN).
    let m = read_x3p(&real_x3p("KautschukInfiniteFocus.x3p")).unwrap();
    assert_eq!((m.nx, m.ny), (860, 634));
    assert_eq!((m.dx, m.dy), (2.279984215e-6, 2.279794519e-6));
    assert_eq!(m.valid_count(), 539_944);
    assert_eq!(m.z[317 * 860 + 430], -5.958_625_933_999_428_5e-6);
    assert_eq!(m.z[200 * 860 + 100], -1.503_896_669_419_191_3e-6);
    assert!(
        m.z[633 * 860 + 859].is_nan(),
        "an infinite height is invalid"
    );
    // Sensofar scan: main.xml inside a top folder, extra entries, float64.
    let m = read_x3p(&real_x3p("sample-land.x3p")).unwrap();
    assert_eq!((m.nx, m.ny, m.dx), (918, 256, 2.58e-6));
    assert_eq!(m.valid_count(), 209_716);
    assert_eq!(m.z[0], -5.421108289738186e-5);
    assert_eq!(m.z[128 * 918 + 459], 4.1360955947311595e-5);
}

/// Read a fixture with the reader its name asks for.
fn read_fixture(path: &Path) -> Result<Vec<String>, String> {
    let name = path.file_name().unwrap().to_string_lossy().into_owned();
    let r = if name.starts_with("traction") {
        read_traction(path).map(|_| vec![])
    } else if name.starts_with("friction") {
        read_friction(path).map(|_| vec![])
    } else if name.starts_with("compression") {
        read_compression(path).map(|_| vec![])
    } else if name.starts_with("catalog_webs") {
        read_webs(path).map(|_| vec![])
    } else if name.ends_with(".asc") {
        read_ascii(path).map(|m| m.warnings)
    } else {
        read_x3p(path).map(|m| m.warnings)
    };
    r.map_err(|e| e.to_string())
}

#[test]
fn every_invalid_fixture_is_rejected_with_a_precise_message() {
    let dir = fixtures().join("invalid");
    let mut names: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    names.sort();
    let mut snapshot = String::new();
    for p in &names {
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        let line = match read_fixture(p) {
            Err(msg) => {
                let msg = msg.replace(&format!("{}/", dir.display()), "");
                assert!(
                    msg.starts_with(&name),
                    "{msg} must start with the file name"
                );
                format!("rejected: {msg}")
            }
            Ok(_) => panic!("{name} was accepted"),
        };
        snapshot.push_str(&line);
        snapshot.push('\n');
    }
    let snap_path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/snapshots/invalid_fixtures.txt");
    if std::env::var_os("UPDATE_SNAPSHOTS").is_some() {
        std::fs::create_dir_all(snap_path.parent().unwrap()).unwrap();
        std::fs::write(&snap_path, &snapshot).unwrap();
    }
    let expected =
        std::fs::read_to_string(&snap_path).expect("snapshot (UPDATE_SNAPSHOTS=1 writes it)");
    assert_eq!(
        snapshot, expected,
        "error messages changed; review and UPDATE_SNAPSHOTS=1"
    );
}

#[test]
fn valid_fixtures_with_crlf_and_bom_read() {
    let t = read_traction(&fixtures().join("valid/traction_crlf_bom.csv")).unwrap();
    assert_eq!(t.web_id, "web5");
    assert_eq!(t.time_s.len(), 400);
    let m = read_ascii(&fixtures().join("valid/heightmap_small.asc")).unwrap();
    assert_eq!((m.nx, m.ny), (12, 10));
}

fn hashes(root: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.insert(
                    p.clone(),
                    Sha256::digest(std::fs::read(&p).unwrap()).to_vec(),
                );
            }
        }
    }
    out
}

#[test]
fn a_batch_with_bad_files_processes_the_rest_and_lists_every_bad_one() {
    let tmp = crate::common::TempDir::new();
    let ds = tmp.path().join("ds");
    copy_dir(&crate::dataset::dataset_dir(), &ds);
    let inv = fixtures().join("invalid");
    let bad = [
        ("traction_negative_tension.csv", "traction/web5/bad1.csv"),
        ("traction_unknown_format.csv", "traction/web3/bad2.csv"),
        ("x3p_truncated.x3p", "roughness/web1/loc1/bad3.x3p"),
        ("random_bytes.x3p", "roughness/web2/loc2/bad4.x3p"),
        (
            "heightmap_ragged_row.asc",
            "roughness/roller1/loc1/bad5.asc",
        ),
        ("friction_negative_low_side.csv", "friction/web1/bad6.csv"),
    ];
    for (src, dst) in bad {
        std::fs::copy(inv.join(src), ds.join(dst)).unwrap();
    }
    std::fs::write(ds.join("traction/notes.txt"), "not a measurement").unwrap();
    let before = hashes(&ds);
    let out = tmp.path().join("tables");
    let st = crate::common::bin()
        .args(["ingest", "--dataset"])
        .arg(&ds)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(
        st.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    assert_eq!(before, hashes(&ds), "inputs must not be modified");
    // Every good file is still processed ...
    let m = webtraction::pipeline::ingest::measure(&ds, &Default::default()).unwrap();
    assert_eq!(m.traction.len(), 35);
    assert_eq!(m.samples.len(), 170);
    assert_eq!(m.friction.len(), 24);
    // ... and every bad one is listed, with the defect.
    let rejects = read_rejects(&out.join("rejects.parquet"));
    for (_, dst) in bad {
        assert!(
            rejects.iter().any(|(f, sev, _)| f == dst && sev == "error"),
            "{dst} not in rejects: {rejects:?}"
        );
    }
    assert!(rejects
        .iter()
        .any(|(f, _, r)| f == "traction/notes.txt" && r.contains("not part of the dataset")));
    let neg = rejects
        .iter()
        .find(|(f, _, _)| f == "traction/web5/bad1.csv")
        .unwrap();
    assert!(neg.2.contains("tension must be > 0"), "{neg:?}");
}

/// (file, severity, reason) of every reject.
fn read_rejects(path: &Path) -> Vec<(String, String, String)> {
    crate::common::read_rejects(path)
        .into_iter()
        .map(|r| (r.file, r.severity, r.reason))
        .collect()
}

#[test]
fn inspect_json_is_the_files_row_of_its_table() {
    let ds = crate::dataset::dataset_dir();
    let v = crate::common::json_lines(
        crate::common::bin()
            .args(["inspect", "--json"])
            .arg(ds.join("roughness/web5/loc1/s1.x3p"))
            .arg(ds.join("traction/web5/web5-v0.28.csv"))
            .arg(ds.join("friction/web5/strip1.csv")),
    );
    assert_eq!(v.len(), 3);
    // The same file's row in the tables of a whole-dataset ingest: every column is an
    // inspect key with the same value (the path aside, absolute in inspect).
    let m = crate::dataset::measurements();
    let prov = webtraction::output::provenance::Provenance::default();
    let tables = webtraction::pipeline::ingest::tables(m, &prov).unwrap();
    for (k, table, file) in [
        (0, "roughness_samples", "roughness/web5/loc1/s1.x3p"),
        (1, "traction_points", "traction/web5/web5-v0.28.csv"),
        (2, "friction_low_speed", "friction/web5/strip1.csv"),
    ] {
        let t = tables.iter().find(|t| t.name == table).unwrap();
        let rows = t.json_rows();
        let row = rows
            .iter()
            .find(|r| r["file"] == file)
            .unwrap_or_else(|| panic!("{file} not in {table}"));
        for (col, value) in row.as_object().unwrap() {
            if col == "file" {
                assert!(v[k]["file"].as_str().unwrap().ends_with(file));
                continue;
            }
            assert_eq!(&v[k][col], value, "{table}.{col} of {file}");
        }
    }
    // Lengths in metres, as the columns: S5p of web 5 is about 2 µm (Table 3: 2.07).
    let s5p = v[0]["S5p_m"].as_f64().unwrap();
    assert!(s5p > 1.5e-6 && s5p < 2.5e-6, "{s5p}");
    assert!(v[0].get("S5p_um").is_none());
    assert!((v[1]["mu_d_mean"].as_f64().unwrap() - 0.13).abs() < 0.005);
    assert_eq!(v[1]["torque_check"], "done");
}

#[test]
fn inspect_without_json_prints_aligned_text() {
    let ds = crate::dataset::dataset_dir();
    let out = crate::common::bin()
        .arg("inspect")
        .arg(ds.join("roughness/web5/loc1/s1.x3p"))
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        !text.trim_start().starts_with('{'),
        "JSON, not text: {text}"
    );
    let line = text.lines().find(|l| l.starts_with("S5p_m ")).unwrap();
    assert!(line.contains(" µm)"), "{line}");
    // Values start in one column.
    let col = |l: &str| {
        l.find("  ")
            .map(|i| i + l[i..].chars().take_while(|c| *c == ' ').count())
    };
    let starts: Vec<_> = text
        .lines()
        .filter(|l| !l.starts_with(' '))
        .map(col)
        .collect();
    assert!(starts.windows(2).all(|w| w[0] == w[1]), "{text}");
}

#[test]
fn the_budget_is_checked_before_the_points_are_read() {
    // The fixture claims 100 000 000 int16 points in a 32 KB data.bin: within a 1 GB
    // budget the reader gets as far as the data and finds it truncated; within 100 MB it
    // stops at the header, naming the working set and the budget.
    use webtraction::ingest::{read_x3p_with, ErrorKind, MemoryBudget};
    let p = fixtures().join("invalid/x3p_claims_more_points.x3p");
    let e = read_x3p_with(&p, &MemoryBudget::new(10_000_000_000)).unwrap_err();
    assert!(matches!(e.kind, ErrorKind::Truncated { .. }), "{e}");
    let small = MemoryBudget::new(100_000_000);
    let e = read_x3p_with(&p, &small).unwrap_err();
    assert!(matches!(e.kind, ErrorKind::OverBudget(_)), "{e}");
    assert!(
        e.to_string().contains("the memory budget is 100.0 MB"),
        "{e}"
    );
    assert_eq!(small.in_use(), 0, "a refused map holds nothing");
}

#[test]
fn a_map_of_many_stream_chunks_reads_back_point_for_point() {
    // 1201 x 1000 int16 points: the point data (2.4 MB) is inflated in several chunks,
    // hashed and decoded on a second thread; the dropouts come from valid.bin.
    let (nx, ny) = (1201, 1000);
    let mut rng = webtraction::rng::Rng::new(3);
    let z: Vec<f64> = (0..nx * ny)
        .map(|i| {
            if rng.uniform() < 0.01 {
                f64::NAN
            } else {
                1e-6 * ((i % nx) as f64 * 0.01).sin() + 1e-7 * rng.normal()
            }
        })
        .collect();
    let bytes = webtraction::synth::writers::x3p_bytes(nx, ny, 1e-6, 2e-6, &z, "2026-01-01");
    let budget = webtraction::ingest::MemoryBudget::unlimited();
    let (m, _) = webtraction::ingest::read_x3p_from(
        std::path::Path::new("big.x3p"),
        std::io::Cursor::new(bytes),
        &budget,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((m.nx, m.ny, m.z.len()), (nx, ny, nx * ny));
    let zmax = z
        .iter()
        .filter(|v| v.is_finite())
        .fold(0.0f64, |a, v| a.max(v.abs()));
    let quantum = zmax / 30_000.0;
    for (i, (a, b)) in z.iter().zip(&m.z).enumerate() {
        assert_eq!(a.is_finite(), b.is_finite(), "point {i}");
        if a.is_finite() {
            assert!(
                (a - b).abs() <= 0.5 * quantum * (1.0 + 1e-9),
                "point {i}: {a} vs {b}"
            );
        }
    }
}
