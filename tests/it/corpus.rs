//! Issue 11: one defective copy of `data/paper-1999` per defect, made by the test
//! (copy the dataset to a temporary folder, apply one defect), run through
//! `webtraction ingest`. Each case asserts the exit code, the rejects row (file, line,
//! field and a fragment of the reason), the console line carrying the same fields, and
//! that every good file was still processed (rows of traction_points,
//! roughness_samples, friction_low_speed and compliance).

use std::path::{Path, PathBuf};

use arrow_array::{Array, StringArray};

use crate::common::{bin, copy_dir, parquet_reader, read_rejects, RejectRow as Row, TempDir};

/// Rows of each table on the intact dataset.
const TRACTION: usize = 35;
const MAPS: usize = 170;
const FRICTION: usize = 24;
const COMPLIANCE: usize = 12;

/// The dataset's traction logs: header keys on lines 1-14, columns on 15, data from 16.
const T: &str = "traction/web1/web1-v0.25.csv";

struct Run {
    code: Option<i32>,
    stderr: String,
    rejects: Vec<Row>,
    traction: usize,
    maps: usize,
    friction: usize,
    compliance: usize,
}

/// A fresh copy of the dataset with `defect` applied to it.
fn defective(defect: impl FnOnce(&Path)) -> (TempDir, PathBuf) {
    let tmp = TempDir::new();
    let ds = tmp.path().join("ds");
    copy_dir(&crate::dataset::dataset_dir(), &ds);
    defect(&ds);
    (tmp, ds)
}

fn rows(path: &Path) -> usize {
    parquet_reader(path)
        .build()
        .unwrap()
        .map(|b| b.unwrap().num_rows())
        .sum()
}

fn ingest(tmp: &TempDir, ds: &Path, extra: &[&str]) -> Run {
    let out = tmp.path().join("tables");
    let st = bin()
        .args(["ingest", "--jobs", "2", "--dataset"])
        .arg(ds)
        .arg("--out")
        .arg(&out)
        .args(extra)
        .output()
        .unwrap();
    Run {
        code: st.status.code(),
        stderr: String::from_utf8_lossy(&st.stderr).into_owned(),
        rejects: read_rejects(&out.join("rejects.parquet")),
        traction: rows(&out.join("traction_points.parquet")),
        maps: rows(&out.join("roughness_samples.parquet")),
        friction: rows(&out.join("friction_low_speed.parquet")),
        compliance: rows(&out.join("compliance.parquet")),
    }
}

impl Run {
    /// The error row of `file` (exactly one), its line (-1: any data line) and field,
    /// the reason fragment, and the console line that carries the same fields.
    fn expect(&self, file: &str, line: i64, field: Option<&str>, fragment: &str) -> &Row {
        let found: Vec<&Row> = self
            .rejects
            .iter()
            .filter(|r| r.file == file && r.severity == "error")
            .collect();
        assert_eq!(
            found.len(),
            1,
            "{file}: {:?}\n{}",
            self.rejects,
            self.stderr
        );
        let r = found[0];
        if line < 0 {
            assert!(r.line >= 16, "a data line: {r:?}");
        } else {
            assert_eq!(r.line, line, "{r:?}");
        }
        assert_eq!(r.field.as_deref(), field, "{r:?}");
        assert!(r.reason.contains(fragment), "{fragment:?} not in {r:?}");
        assert!(r.reason.chars().count() <= 400, "unbounded reason: {r:?}");
        let mut console = format!("webtraction: error: {}", r.file);
        if let Some(e) = &r.entry {
            console.push_str(&format!("[{e}]"));
        }
        if r.line > 0 {
            console.push_str(&format!(":{}", r.line));
        }
        if let Some(f) = &r.field {
            console.push_str(&format!(": {f}"));
        }
        console.push_str(&format!(": {}", r.reason));
        assert!(
            self.stderr.lines().any(|l| l == console),
            "console line {console:?} not in\n{}",
            self.stderr
        );
        r
    }

    fn counts(&self, traction: usize, maps: usize, friction: usize, compliance: usize) {
        assert_eq!(
            (self.traction, self.maps, self.friction, self.compliance),
            (traction, maps, friction, compliance),
            "(traction points, maps, friction strips, compliance rows)\n{}",
            self.stderr
        );
    }

    fn errors(&self) -> usize {
        self.rejects
            .iter()
            .filter(|r| r.severity == "error")
            .count()
    }
}

/// Rewrite a text file line by line (1-based line numbers).
fn edit_lines(path: &Path, f: impl Fn(usize, &str) -> Option<String>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut out = String::new();
    for (k, l) in text.lines().enumerate() {
        if let Some(new) = f(k + 1, l) {
            out.push_str(&new);
            out.push('\n');
        }
    }
    std::fs::write(path, out).unwrap();
}

/// Apply `f` to columns `cols` (0-based) of every data row of a traction log.
fn scale_columns(path: &Path, cols: &[usize], f: impl Fn(f64) -> f64) {
    edit_lines(path, |n, l| {
        if n < 16 {
            return Some(l.to_string());
        }
        let mut cells: Vec<String> = l.split(',').map(str::to_string).collect();
        for &c in cols {
            cells[c] = format!("{}", f(cells[c].parse::<f64>().unwrap()));
        }
        Some(cells.join(","))
    });
}

/// Rewrite the entries of an X3P archive.
fn rewrite_x3p(path: &Path, f: impl Fn(&str, Vec<u8>) -> Vec<u8>) {
    use std::io::{Read, Write};
    let mut zin = zip::ZipArchive::new(std::fs::File::open(path).unwrap()).unwrap();
    let mut out = std::io::Cursor::new(Vec::new());
    {
        let mut zw = zip::ZipWriter::new(&mut out);
        let opts = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated);
        for i in 0..zin.len() {
            let mut e = zin.by_index(i).unwrap();
            let name = e.name().unwrap().to_string();
            let mut b = Vec::new();
            e.read_to_end(&mut b).unwrap();
            zw.start_file(name.as_str(), opts).unwrap();
            zw.write_all(&f(&name, b)).unwrap();
        }
        zw.finish().unwrap();
    }
    std::fs::write(path, out.into_inner()).unwrap();
}

#[test]
fn intact_dataset_is_accepted_whole_with_every_covariate() {
    let (tmp, ds) = defective(|_| {});
    let r = ingest(&tmp, &ds, &[]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert_eq!(r.errors(), 0, "{:?}", r.rejects);
    r.counts(TRACTION, MAPS, FRICTION, COMPLIANCE);
    // Issue 8: traction_points carries every header value and the catalog entries, with
    // units; web1's row against its log header and catalog/webs.csv.
    let reader = parquet_reader(&tmp.path().join("tables/traction_points.parquet"));
    let schema = reader.schema().clone();
    let b = reader.build().unwrap().next().unwrap().unwrap();
    let row = (0..b.num_rows())
        .find(|&i| {
            b.column_by_name("test_id")
                .unwrap()
                .as_any()
                .downcast_ref::<StringArray>()
                .unwrap()
                .value(i)
                == "web1-v0.25"
        })
        .unwrap();
    let num = |name: &str| {
        b.column_by_name(name)
            .unwrap_or_else(|| panic!("no column {name}"))
            .as_any()
            .downcast_ref::<arrow_array::Float64Array>()
            .unwrap()
            .value(row)
    };
    for (name, unit, value) in [
        ("web_width_m", "m", 0.75),
        ("barometric_pressure_Pa", "Pa", 101_325.0),
        ("ambient_temperature_C", "degC", 21.1),
        ("relative_humidity_pct", "%", 50.0),
        ("exit_tension_setpoint_N_per_m", "N/m", 175.0),
        ("web_thickness_m", "m", 272e-6),
        ("web_density_kg_per_m3", "kg/m^3", 1108.0),
        ("web_youngs_modulus_Pa", "Pa", 4.14e9),
        ("web_poisson_ratio", "1", 0.3),
        ("web_catalog_width_m", "m", 0.75),
        ("roller_radius_m", "m", 0.0508),
    ] {
        let f = schema.field_with_name(name).unwrap();
        assert_eq!(
            f.metadata().get("unit").map(String::as_str),
            Some(unit),
            "{name}"
        );
        assert!(
            (num(name) / value - 1.0).abs() < 1e-12,
            "{name}: {}",
            num(name)
        );
    }
    let s = |name: &str| {
        let a = b.column_by_name(name).unwrap();
        let a = a.as_any().downcast_ref::<StringArray>().unwrap();
        (!a.is_null(row)).then(|| a.value(row).to_string())
    };
    assert_eq!(s("date").as_deref(), Some("1999-03-01T10:00:00"));
    assert_eq!(s("operator").as_deref(), Some("synth"));
    let perm = b.column_by_name("web_permeability_m2").unwrap();
    assert!(perm.is_null(row), "film: blank permeability");
    assert!(schema
        .field_with_name("web_permeability_m2")
        .unwrap()
        .is_nullable());
    assert!(schema.field_with_name("operator").unwrap().is_nullable());
}

#[test]
fn duplicated_column() {
    let (tmp, ds) = defective(|ds| {
        edit_lines(&ds.join(T), |n, l| {
            Some(if n == 15 {
                l.replace("roller_speed_m_per_s", "web_speed_m_per_s")
            } else {
                l.to_string()
            })
        })
    });
    let r = ingest(&tmp, &ds, &[]);
    assert_eq!(r.code, Some(1));
    r.expect(
        T,
        15,
        Some("web_speed_m_per_s"),
        "column appears twice (columns 3 and 4)",
    );
    r.counts(TRACTION - 1, MAPS, FRICTION, COMPLIANCE);
}

#[test]
fn speeds_in_mm_per_s_under_a_m_per_s_header() {
    let (tmp, ds) = defective(|ds| scale_columns(&ds.join(T), &[2, 3], |v| v * 1000.0));
    let r = ingest(&tmp, &ds, &[]);
    assert_eq!(r.code, Some(1));
    r.expect(T, 16, Some("web_speed_m_per_s"), "mm/s under a m/s header");
    r.counts(TRACTION - 1, MAPS, FRICTION, COMPLIANCE);
}

#[test]
fn speed_set_point_far_from_the_logged_speed() {
    let (tmp, ds) = defective(|ds| {
        edit_lines(&ds.join(T), |n, l| {
            Some(if n == 8 {
                "# speed_setpoint_m_per_s = 25".into()
            } else {
                l.to_string()
            })
        })
    });
    let r = ingest(&tmp, &ds, &[]);
    assert_eq!(r.code, Some(1));
    let row = r.expect(
        T,
        8,
        Some("speed_setpoint_m_per_s"),
        "the set point does not match the logged speed",
    );
    assert!(
        row.reason.contains("speed_setpoint_m_per_s = 25 m/s"),
        "{row:?}"
    );
    r.counts(TRACTION - 1, MAPS, FRICTION, COMPLIANCE);
}

#[test]
fn traction_log_for_a_web_not_in_the_catalog() {
    let (tmp, ds) = defective(|ds| {
        let dst = ds.join("traction/web9/web9-v0.25.csv");
        std::fs::create_dir_all(dst.parent().unwrap()).unwrap();
        std::fs::copy(ds.join(T), &dst).unwrap();
        edit_lines(&dst, |_, l| Some(l.replace("web1", "web9")));
    });
    let r = ingest(&tmp, &ds, &[]);
    assert_eq!(r.code, Some(1));
    r.expect(
        "traction/web9/web9-v0.25.csv",
        2,
        Some("web_id"),
        "web_id \"web9\": not in catalog/webs.csv",
    );
    r.counts(TRACTION, MAPS, FRICTION, COMPLIANCE);
}

#[test]
fn roller_catalog_without_radius_says_so() {
    let (tmp, ds) = defective(|ds| {
        std::fs::write(
            ds.join("catalog/rollers.csv"),
            "roller_id,description,length_m\nroller1,aluminium roller,1.5\n",
        )
        .unwrap()
    });
    let r = ingest(&tmp, &ds, &[]);
    assert_eq!(r.code, Some(1));
    r.expect(
        "catalog/rollers.csv",
        1,
        Some("radius_m"),
        "missing required column",
    );
    // Every log that needs the roller says the catalog was rejected, and why; none says
    // that roller1 is not in the catalog.
    let row = r.expect(
        T,
        3,
        Some("roller_id"),
        "catalog/rollers.csv was rejected (line 1: radius_m: missing required column)",
    );
    assert!(!row.reason.contains("not in"), "{row:?}");
    // Maps are measured; nothing that needs the roller is.
    r.counts(0, MAPS, 0, 0);
}

#[test]
fn duplicated_web_in_the_catalog() {
    let (tmp, ds) = defective(|ds| {
        let p = ds.join("catalog/webs.csv");
        let mut t = std::fs::read_to_string(&p).unwrap();
        t.push_str("web1,Polyethylene coated paper,272,0.75,1108,4.14e9,0.3,\n");
        std::fs::write(p, t).unwrap();
    });
    let r = ingest(&tmp, &ds, &[]);
    assert_eq!(r.code, Some(1));
    r.expect(
        "catalog/webs.csv",
        10,
        Some("web_id"),
        "web_id \"web1\" appears twice (lines 2 and 10): neither row is used",
    );
    r.expect(T, 2, Some("web_id"), "appears twice (lines 2 and 10)");
    // Web 1's five test points, three strips and three stacks are rejected; the rest stand.
    r.counts(TRACTION - 5, MAPS, FRICTION - 3, COMPLIANCE - 4);
}

#[test]
fn duplicated_roller_in_the_catalog() {
    let (tmp, ds) = defective(|ds| {
        let p = ds.join("catalog/rollers.csv");
        let mut t = std::fs::read_to_string(&p).unwrap();
        t.push_str("roller1,another roller,0.1,1.5\n");
        std::fs::write(p, t).unwrap();
    });
    let r = ingest(&tmp, &ds, &[]);
    assert_eq!(r.code, Some(1));
    r.expect(
        "catalog/rollers.csv",
        3,
        Some("roller_id"),
        "roller_id \"roller1\" appears twice (lines 2 and 3)",
    );
    r.expect(T, 3, Some("roller_id"), "appears twice");
    r.counts(0, MAPS, 0, 0);
}

/// Replace the value of header key `key` of a log.
fn set_header(path: &Path, key: &str, value: &str) {
    let prefix = format!("# {key} = ");
    edit_lines(path, |_, l| {
        Some(if l.starts_with(&prefix) {
            format!("{prefix}{value}")
        } else {
            l.to_string()
        })
    });
}

#[test]
fn implausible_header_values_are_named_by_file_line_and_field() {
    // Traction logs: date on line 5, wrap angle 6, web width 7, pressure 12, slip
    // threshold 13; one defect per log. Two strips of web 1 and two stacks of web 5.
    let logs = [
        "traction/web1/web1-v0.25.csv",
        "traction/web1/web1-v0.51.csv",
        "traction/web1/web1-v2.54.csv",
        "traction/web2/web2-v0.25.csv",
        "traction/web2/web2-v1.02.csv",
        "traction/web3/web3-v0.23.csv",
        "traction/web3/web3-v0.51.csv",
    ];
    let (tmp, ds) = defective(|ds| {
        for l in logs {
            assert!(ds.join(l).is_file(), "{l}");
        }
        set_header(&ds.join(logs[0]), "wrap_angle_deg", "0.9");
        set_header(&ds.join(logs[1]), "barometric_pressure_Pa", "0");
        set_header(&ds.join(logs[2]), "barometric_pressure_Pa", "101.3");
        set_header(&ds.join(logs[3]), "date", "03/01/1999");
        set_header(&ds.join(logs[4]), "date", "1999-02-29T10:00:00");
        set_header(&ds.join(logs[5]), "slip_threshold", "3");
        set_header(&ds.join(logs[6]), "web_width_m", "750");
        set_header(
            &ds.join("friction/web1/strip1.csv"),
            "wrap_angle_deg",
            "1.5708",
        );
        set_header(&ds.join("friction/web1/strip2.csv"), "date", "10 Feb 1999");
        set_header(
            &ds.join("compression/web5/stack1.csv"),
            "machine_compliance_um_per_N",
            "-0.02",
        );
        set_header(
            &ds.join("compression/web5/stack2.csv"),
            "date",
            "1999-13-01",
        );
    });
    let r = ingest(&tmp, &ds, &[]);
    assert_eq!(r.code, Some(1), "{}", r.stderr);
    r.expect(
        logs[0],
        6,
        Some("wrap_angle_deg"),
        "in radians? 0.9 rad is 51.6 degrees",
    );
    r.expect(
        logs[1],
        12,
        Some("barometric_pressure_Pa"),
        "barometric pressure 0 Pa outside [50000, 110000] Pa",
    );
    r.expect(
        logs[2],
        12,
        Some("barometric_pressure_Pa"),
        "kPa under a Pa header?",
    );
    r.expect(logs[3], 5, Some("date"), "is not an ISO 8601 date");
    r.expect(logs[4], 5, Some("date"), "day 29 does not exist in 1999-02");
    r.expect(logs[5], 13, Some("slip_threshold"), "a fraction");
    r.expect(logs[6], 7, Some("web_width_m"), "(0, 5] m");
    r.expect(
        "friction/web1/strip1.csv",
        6,
        Some("wrap_angle_deg"),
        "in radians? 1.5708 rad is 90.0 degrees",
    );
    r.expect(
        "friction/web1/strip2.csv",
        5,
        Some("date"),
        "not an ISO 8601 date",
    );
    r.expect(
        "compression/web5/stack1.csv",
        9,
        Some("machine_compliance_um_per_N"),
        "[0, 100] um/N",
    );
    r.expect(
        "compression/web5/stack2.csv",
        4,
        Some("date"),
        "month 13 does not exist",
    );
    assert_eq!(r.errors(), 11, "{:?}", r.rejects);
    r.counts(TRACTION - logs.len(), MAPS, FRICTION - 2, COMPLIANCE - 2);
}

#[test]
fn iso_dates_with_times_and_zones_are_accepted() {
    let (tmp, ds) = defective(|ds| {
        for (log, date) in [
            ("traction/web1/web1-v0.25.csv", "2026-12-17"),
            ("traction/web1/web1-v0.51.csv", "2026-12-17T08:30"),
            ("traction/web1/web1-v2.54.csv", "2024-02-29T08:30:15.25Z"),
            ("traction/web2/web2-v0.25.csv", "2026-12-17T23:59:59+01:00"),
            ("traction/web2/web2-v1.02.csv", "2026-06-30T12:00:00-0530"),
        ] {
            set_header(&ds.join(log), "date", date);
        }
    });
    let r = ingest(&tmp, &ds, &[]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    r.counts(TRACTION, MAPS, FRICTION, COMPLIANCE);
}

#[test]
fn a_roughness_folder_for_a_surface_not_in_the_catalogs_is_rejected() {
    // web9 is in neither catalog: its maps would measure a surface no web or roller
    // has (meant for web5, say, which keeps its own maps).
    let (tmp, ds) = defective(|ds| {
        copy_dir(
            &ds.join("roughness/web5/loc1"),
            &ds.join("roughness/web9/loc1"),
        );
    });
    let maps: Vec<String> = std::fs::read_dir(ds.join("roughness/web9/loc1"))
        .unwrap()
        .map(|e| {
            format!(
                "roughness/web9/loc1/{}",
                e.unwrap().file_name().to_string_lossy()
            )
        })
        .collect();
    assert!(!maps.is_empty());
    let r = ingest(&tmp, &ds, &[]);
    assert_eq!(r.code, Some(1));
    for m in &maps {
        r.expect(
            m,
            0,
            Some("surface_id"),
            "surface_id \"web9\" (its folder roughness/web9/) is neither a web_id of catalog/webs.csv nor a roller_id of catalog/rollers.csv",
        );
    }
    r.counts(TRACTION, MAPS, FRICTION, COMPLIANCE);
}

#[test]
fn a_map_header_that_disagrees_with_its_folder_or_file_name_is_rejected() {
    let (moved, located) = (
        "roughness/roller1/loc1/s9.asc",
        "roughness/roller1/loc2/s1.asc",
    );
    let (tmp, ds) = defective(|ds| {
        // A sample renamed without its header, and a header naming another location.
        std::fs::rename(ds.join("roughness/roller1/loc1/s2.asc"), ds.join(moved)).unwrap();
        set_header(&ds.join(located), "location", "loc1");
    });
    let r = ingest(&tmp, &ds, &[]);
    assert_eq!(r.code, Some(1));
    r.expect(
        moved,
        0,
        Some("sample"),
        "\"s2\" does not match its file name \"s9\"",
    );
    r.expect(
        located,
        0,
        Some("location"),
        "\"loc1\" does not match its folder \"loc2\"",
    );
    assert_eq!(r.errors(), 2, "{:?}", r.rejects);
    r.counts(TRACTION, MAPS - 2, FRICTION, COMPLIANCE);
}

#[test]
fn the_same_test_id_in_two_files_rejects_both() {
    let copy = "traction/web1/web1-v0.25-again.csv";
    let (tmp, ds) = defective(|ds| {
        std::fs::copy(ds.join(T), ds.join(copy)).unwrap();
    });
    let r = ingest(&tmp, &ds, &[]);
    assert_eq!(r.code, Some(1));
    r.expect(T, 4, Some("test_id"), copy);
    r.expect(copy, 4, Some("test_id"), "neither file is used");
    r.counts(TRACTION - 1, MAPS, FRICTION, COMPLIANCE);
}

#[test]
fn test_ids_are_per_web() {
    // A lab numbering its tests per web: t0, t1, ... in every web folder. Two logs of
    // web 1 share t0 (both rejected); web 2's t0 and t1 are other tests.
    let w2 = [
        "traction/web2/web2-v0.25.csv",
        "traction/web2/web2-v0.51.csv",
    ];
    let w1 = [
        "traction/web1/web1-v0.51.csv",
        "traction/web1/web1-v2.54.csv",
    ];
    let (tmp, ds) = defective(|ds| {
        for (k, l) in w2.iter().enumerate() {
            set_header(&ds.join(l), "test_id", &format!("t{k}"));
        }
        set_header(&ds.join(T), "test_id", "t1");
        for l in w1 {
            set_header(&ds.join(l), "test_id", "t0");
        }
    });
    let r = ingest(&tmp, &ds, &[]);
    assert_eq!(r.code, Some(1), "{}", r.stderr);
    r.expect(
        w1[0],
        4,
        Some("test_id"),
        &format!("also used by {} (the same web \"web1\")", w1[1]),
    );
    r.expect(w1[1], 4, Some("test_id"), w1[0]);
    assert_eq!(r.errors(), 2, "{:?}", r.rejects);
    r.counts(TRACTION - 2, MAPS, FRICTION, COMPLIANCE);
    // inspect names the other log of its web with its test id, and none of another web.
    let v = crate::common::json_lines(
        bin()
            .args(["inspect", "--json"])
            .arg(ds.join(w1[0]))
            .arg(ds.join(w2[0])),
    );
    assert_eq!(
        v[0]["same_test_in_web"],
        serde_json::json!(["web1-v2.54.csv"])
    );
    assert_eq!(v[1]["same_test_in_web"], serde_json::json!([]));
}

const MAP: &str = "roughness/web1/loc1/s1.x3p";

#[test]
fn x3p_with_zero_or_negative_pixel_increment() {
    let map2 = "roughness/web2/loc1/s1.x3p";
    let (tmp, ds) = defective(|ds| {
        for (m, axis) in [(MAP, "CX"), (map2, "CY")] {
            rewrite_x3p(&ds.join(m), |name, b| {
                if name != "main.xml" {
                    return b;
                }
                let xml = String::from_utf8(b).unwrap();
                let at = xml.find(&format!("<{axis}>")).unwrap();
                let (head, tail) = xml.split_at(at);
                let inc = tail.find("<Increment>").unwrap() + "<Increment>".len();
                let end = tail.find("</Increment>").unwrap();
                let v = if axis == "CX" { "0" } else { "-3.59e-6" };
                format!("{head}{}{v}{}", &tail[..inc], &tail[end..]).into_bytes()
            });
            // main.xml changed: drop its checksum file so that the increment is the defect.
            rewrite_x3p(&ds.join(m), |name, b| {
                if name == "md5checksum.hex" {
                    Vec::new()
                } else {
                    b
                }
            });
        }
    });
    let r = ingest(&tmp, &ds, &[]);
    assert_eq!(r.code, Some(1));
    let row = r.expect(
        MAP,
        7,
        Some("CX/Increment"),
        "0 (pixel increment must be > 0)",
    );
    assert_eq!(row.entry.as_deref(), Some("main.xml"));
    r.expect(map2, 8, Some("CY/Increment"), "pixel increment must be > 0");
    r.counts(TRACTION, MAPS - 2, FRICTION, COMPLIANCE);
}

#[test]
fn symlinks_fifos_and_directory_loops_are_reported_and_skipped() {
    let (tmp, ds) = defective(|ds| {
        std::os::unix::fs::symlink("s1.x3p", ds.join("roughness/web1/loc1/s9.x3p")).unwrap();
        std::os::unix::fs::symlink("..", ds.join("roughness/web1/loc1/loop")).unwrap();
        let st = std::process::Command::new("mkfifo")
            .arg(ds.join("traction/web1/pipe.csv"))
            .status()
            .unwrap();
        assert!(st.success());
    });
    let r = ingest(&tmp, &ds, &[]);
    assert_eq!(r.code, Some(1));
    r.expect(
        "roughness/web1/loc1/s9.x3p",
        0,
        None,
        "symbolic link to a file: skipped, never opened or followed",
    );
    r.expect(
        "roughness/web1/loc1/loop",
        0,
        None,
        "symbolic link to a folder: skipped, never opened or followed",
    );
    r.expect(
        "traction/web1/pipe.csv",
        0,
        None,
        "FIFO (named pipe): skipped, never opened or followed",
    );
    r.counts(TRACTION, MAPS, FRICTION, COMPLIANCE);
}

#[test]
fn x3p_point_data_md5_mismatch_is_an_error() {
    let (tmp, ds) = defective(|ds| {
        rewrite_x3p(&ds.join(MAP), |name, mut b| {
            if name == "bindata/data.bin" {
                b[100] ^= 0x40;
            }
            b
        })
    });
    let r = ingest(&tmp, &ds, &[]);
    assert_eq!(r.code, Some(1));
    let row = r.expect(
        MAP,
        23,
        Some("MD5ChecksumPointData"),
        "MD5 checksum mismatch",
    );
    assert_eq!(row.entry.as_deref(), Some("bindata/data.bin"));
    r.counts(TRACTION, MAPS - 1, FRICTION, COMPLIANCE);
}

#[test]
fn x3p_data_longer_than_declared_names_the_extra_length() {
    let (tmp, ds) = defective(|ds| {
        rewrite_x3p(&ds.join(MAP), |name, mut b| {
            if name == "bindata/data.bin" {
                b.extend(std::iter::repeat_n(0u8, 1000));
            }
            b
        })
    });
    let r = ingest(&tmp, &ds, &[]);
    assert_eq!(r.code, Some(1));
    let row = r.expect(MAP, 0, None, "holds 33768 bytes, 1000 more than the 32768");
    assert_eq!(row.entry.as_deref(), Some("bindata/data.bin"));
    r.counts(TRACTION, MAPS - 1, FRICTION, COMPLIANCE);
}

#[test]
fn doubled_torque_says_so() {
    let (tmp, ds) = defective(|ds| scale_columns(&ds.join(T), &[4], |v| 2.0 * v));
    let r = ingest(&tmp, &ds, &[]);
    assert_eq!(r.code, Some(1));
    let row = r.expect(T, -1, Some("roller_torque_N_m"), "the torque looks doubled");
    assert!(
        row.reason.contains("all 3 ramps fail the torque check"),
        "{row:?}"
    );
    r.counts(TRACTION - 1, MAPS, FRICTION, COMPLIANCE);
}

#[test]
fn missing_header_key_is_named_on_the_console() {
    let (tmp, ds) = defective(|ds| edit_lines(&ds.join(T), |n, l| (n != 7).then(|| l.into())));
    let r = ingest(&tmp, &ds, &[]);
    assert_eq!(r.code, Some(1));
    r.expect(T, 0, Some("web_width_m"), "missing required header key");
    assert!(r
        .stderr
        .contains(&format!("{T}: web_width_m: missing required header key")));
    r.counts(TRACTION - 1, MAPS, FRICTION, COMPLIANCE);
}

#[test]
fn non_utf8_text_is_located_by_line_and_column() {
    let (tmp, ds) = defective(|ds| {
        let p = ds.join(T);
        let mut b = std::fs::read(&p).unwrap();
        // Line 20 starts "0.400,0,..." (time_s): its third byte becomes invalid.
        let start = b
            .iter()
            .enumerate()
            .filter(|(_, &c)| c == b'\n')
            .nth(18)
            .unwrap()
            .0
            + 1;
        b[start + 2] = 0xff;
        std::fs::write(&p, b).unwrap();
    });
    let r = ingest(&tmp, &ds, &[]);
    assert_eq!(r.code, Some(1));
    r.expect(T, 20, None, "not UTF-8 text: invalid byte at column 3");
    r.counts(TRACTION - 1, MAPS, FRICTION, COMPLIANCE);
}

#[test]
fn tension_outside_the_tester_range_names_the_value() {
    let (tmp, ds) = defective(|ds| {
        edit_lines(&ds.join(T), |n, l| {
            Some(if n == 30 {
                let mut c: Vec<String> = l.split(',').map(str::to_string).collect();
                c[5] = "13127.5".into();
                c.join(",")
            } else {
                l.to_string()
            })
        })
    });
    let r = ingest(&tmp, &ds, &[]);
    assert_eq!(r.code, Some(1));
    r.expect(
        T,
        30,
        Some("entry_tension_N"),
        "13127.5 N over 0.75 m of width is 17503.3333 N/m, outside the tester's range [1, 2000] N/m",
    );
    r.counts(TRACTION - 1, MAPS, FRICTION, COMPLIANCE);
}

#[test]
fn a_map_beyond_the_memory_budget_is_rejected_naming_size_and_budget() {
    let big = "roughness/web1/loc1/s6.x3p";
    let (tmp, ds) = defective(|ds| {
        let n = 2048;
        let z = vec![0.0; n * n];
        let b = webtraction::synth::writers::x3p_bytes(n, n, 1e-6, 1e-6, &z, "2026-01-01");
        std::fs::write(ds.join(big), b).unwrap();
    });
    let r = ingest(&tmp, &ds, &["--memory-budget", "50000000"]);
    assert_eq!(r.code, Some(1));
    // Its working set: 2048 x 2048 x (20 + 2) bytes and the parsed main.xml.
    let row = r.expect(
        big,
        0,
        Some("MatrixDimension"),
        "height map 2048 x 2048 needs 92.3 MB",
    );
    assert!(
        row.reason.ends_with(
            "of working memory; the memory budget is 50.0 MB (50000000 bytes) (--memory-budget)"
        ),
        "{row:?}"
    );
    assert_eq!(row.entry.as_deref(), Some("main.xml"));
    // The dataset's own 128 x 128 maps fit and are measured.
    r.counts(TRACTION, MAPS, FRICTION, COMPLIANCE);
}

#[test]
fn a_10_mb_line_is_rejected_with_a_short_message() {
    let (tmp, ds) = defective(|ds| {
        edit_lines(&ds.join(T), |n, l| {
            Some(if n == 40 {
                "9".repeat(10_000_000)
            } else {
                l.into()
            })
        })
    });
    let r = ingest(&tmp, &ds, &[]);
    assert_eq!(r.code, Some(1));
    let row = r.expect(
        T,
        40,
        None,
        "line of 10000000 bytes (at most 65536 accepted)",
    );
    assert!(row.reason.len() < 100, "{row:?}");
    r.counts(TRACTION - 1, MAPS, FRICTION, COMPLIANCE);
}

#[test]
fn a_long_bad_cell_is_quoted_in_a_few_dozen_characters() {
    let (tmp, ds) = defective(|ds| {
        edit_lines(&ds.join(T), |n, l| {
            Some(if n == 40 {
                let mut c: Vec<String> = l.split(',').map(str::to_string).collect();
                c[4] = "x".repeat(50_000);
                c.join(",")
            } else {
                l.into()
            })
        })
    });
    let r = ingest(&tmp, &ds, &[]);
    assert_eq!(r.code, Some(1));
    let row = r.expect(T, 40, Some("roller_torque_N_m"), "(50000 characters)");
    assert!(row.reason.len() < 100, "{row:?}");
    r.counts(TRACTION - 1, MAPS, FRICTION, COMPLIANCE);
}
