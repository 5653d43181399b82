//! The tables of the paper run (issue 10, item 3): declarations against what is written,
//! docs/tables.md generated from them, sorted unique keys, nulls only where declared,
//! units and provenance in every file, and a real client (pyarrow, DuckDB, polars)
//! reading them.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use webtraction::fit::web_profiles::{web_profiles, WebProfiles};
use webtraction::output::parquet::{read_table, ColumnData, Table};
use webtraction::output::provenance::Provenance;
use webtraction::output::schema::{
    opt_str_list, record_list, str, str_list, FieldDef, Inputs, TableDef,
};
use webtraction::tables;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn provenance() -> Provenance {
    let p = root().join("pipelines/paper-1999.toml");
    Provenance::with_pipeline(
        Path::new("pipelines/paper-1999.toml"),
        &std::fs::read(p).unwrap(),
    )
    .inputs(&crate::dataset::measurements().inputs)
    .config(tables::config_json(&crate::fit::config()))
}

pub fn profiles() -> &'static WebProfiles {
    static P: OnceLock<WebProfiles> = OnceLock::new();
    P.get_or_init(|| {
        web_profiles(
            crate::dataset::measurements(),
            crate::fit::study(),
            &crate::fit::config(),
        )
    })
}

/// Every table of the paper run (measurements, study, profiles).
pub fn paper_tables() -> &'static [Table] {
    static T: OnceLock<Vec<Table>> = OnceLock::new();
    T.get_or_init(|| {
        let m = crate::dataset::measurements();
        let prov = provenance();
        let mut t = webtraction::pipeline::ingest::tables(m, &prov).unwrap();
        t.extend(
            webtraction::pipeline::fit::tables(
                m,
                crate::fit::study(),
                &crate::fit::config(),
                &prov,
            )
            .unwrap(),
        );
        t.extend(tables::profile_tables(profiles(), &prov).unwrap());
        t
    })
}

#[test]
fn declarations_are_consistent() {
    tables::check_all().unwrap();
}

#[test]
fn docs_tables_md_is_current() {
    let path = root().join("docs/tables.md");
    let want = tables::tables_markdown();
    if std::env::var_os("UPDATE_DOCS").is_some() {
        std::fs::write(&path, &want).unwrap();
    }
    let have = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        have == want,
        "docs/tables.md is stale: regenerate it with \
         `UPDATE_DOCS=1 cargo test --release --test it docs_tables_md_is_current`"
    );
}

#[test]
fn every_table_is_documented_column_by_column() {
    let docs = tables::catalog();
    // The run's tables: measurements, study and profiles, and the diagnosis stage's.
    let mut written = paper_tables().to_vec();
    written
        .extend(tables::diagnosis_tables(crate::report::paper_diagnosis(), &provenance()).unwrap());
    let written = &written;
    for t in written {
        let d = docs
            .iter()
            .find(|d| d.name == t.name)
            .unwrap_or_else(|| panic!("table {} is not in docs/tables.md", t.name));
        let names: Vec<&str> = t.columns.iter().map(|c| c.name.as_str()).collect();
        let documented: Vec<&str> = d.columns.iter().map(|c| c.name).collect();
        assert_eq!(names, documented, "{}", t.name);
        for (c, dc) in t.columns.iter().zip(&d.columns) {
            assert_eq!(c.unit, dc.unit, "{}.{}", t.name, c.name);
            assert_eq!(c.data.type_name(), dc.type_name, "{}.{}", t.name, c.name);
        }
    }
    // Every documented table but `profiles` (simulate --out) is written by the run.
    for d in &docs {
        assert!(
            d.name == "profiles" || written.iter().any(|t| t.name == d.name),
            "{} documented but not written",
            d.name
        );
    }
}

fn cell(c: &ColumnData, k: usize) -> String {
    c.json(k).to_string()
}

#[test]
fn a_column_name_shared_by_tables_has_one_unit_and_type() {
    let mut seen: std::collections::BTreeMap<&str, (&str, &str, &str)> = Default::default();
    for t in tables::catalog() {
        for c in &t.columns {
            let (unit, ty, first) = *seen.entry(c.name).or_insert((c.unit, c.type_name, t.name));
            assert_eq!(
                (unit, ty),
                (c.unit, c.type_name),
                "{}.{} against {first}.{}",
                t.name,
                c.name,
                c.name
            );
        }
    }
    // The names issue 10 found ambiguous are gone.
    assert!(!seen.contains_key("alpha_m") && !seen.contains_key("points"));
}

#[test]
fn rows_are_sorted_by_a_unique_key_and_nulls_are_declared() {
    for t in paper_tables() {
        // roller_transfer holds the points on rollers a web was not fitted on: none on the
        // paper's one-roller dataset (lab::a_web_with_logs_on_two_rollers… requires rows).
        assert!(
            t.rows() > 0 || t.name == "roller_transfer",
            "{} is empty on the paper dataset",
            t.name
        );
        let key: Vec<String> =
            serde_json::from_str(t.get_meta("webtraction.key").unwrap()).unwrap();
        let keys: Vec<&ColumnData> = key.iter().map(|k| &t.column(k).unwrap().data).collect();
        let tuple = |k: usize| keys.iter().map(|c| cell(c, k)).collect::<Vec<_>>();
        let mut seen = std::collections::BTreeSet::new();
        for k in 0..t.rows() {
            assert!(
                seen.insert(tuple(k)),
                "{}: key {:?} repeated",
                t.name,
                tuple(k)
            );
        }
        // Sorted: web ids in natural order, then numbers ascending.
        if let Some(ColumnData::Str(ids)) = keys.first() {
            let ids: Vec<&str> = ids.iter().map(|s| s.as_deref().unwrap_or("")).collect();
            assert!(
                ids.windows(2)
                    .all(|w| webtraction::output::schema::natural_cmp(w[0], w[1]).is_le()),
                "{} not sorted by {}",
                t.name,
                key[0]
            );
        }
        for c in &t.columns {
            if c.null_when.is_none() {
                assert_eq!(c.data.null_count(), 0, "{}.{}", t.name, c.name);
            }
        }
    }
}

#[test]
fn no_column_is_null_in_every_row_of_the_paper_run() {
    // The defect of issue 10 (mu0_sensitivity's *_refined columns, null in every row)
    // must not come back. The three listed are null for their declared reason: the clean
    // paper dataset has only ramp warnings (no archive entry, no field at fault), and
    // every profile solve converged (no error). The two β high ends are null because on
    // the paper's data the error is still within Δχ² = 3.84 of its minimum at the top of
    // the β range for every web (β is not determined by traction alone: issue 8.2), which
    // is what OPEN_END documents. The paper's eight webs are films: no permeability in
    // catalog/webs.csv; its roller is nonvented: no groove geometry in catalog/rollers.csv.
    let mut empty = Vec::new();
    for t in paper_tables() {
        for c in &t.columns {
            if t.rows() > 0 && c.data.null_count() == t.rows() {
                empty.push(format!("{}.{}", t.name, c.name));
            }
        }
    }
    assert_eq!(
        empty,
        [
            "traction_points.web_permeability_m2",
            "traction_points.roller_groove_pitch_m",
            "traction_points.roller_groove_width_m",
            "traction_points.roller_groove_depth_m",
            "rejects.entry",
            "rejects.field",
            "contact_fits.beta_ci95_high_Pa",
            "contact_fits.beta_ci95_scaled_high_Pa",
            "web_profile_speeds.error"
        ],
        "columns null in every row"
    );
}

#[test]
fn provenance_and_units_are_in_every_table() {
    let prov = provenance();
    for t in paper_tables() {
        for k in [
            "webtraction.version",
            "pipeline.file",
            "pipeline.sha256",
            "pipeline.config",
            "inputs.sha256",
            "rule.Rpm",
            "rule.Rz",
        ] {
            let v = t
                .get_meta(k)
                .unwrap_or_else(|| panic!("{} lacks {k}", t.name));
            assert!(!v.is_empty(), "{}: {k} empty", t.name);
        }
        assert_eq!(
            t.get_meta("pipeline.sha256"),
            Some(prov.pipeline_sha256.as_str())
        );
        let inputs: std::collections::BTreeMap<String, String> =
            serde_json::from_str(t.get_meta("inputs.sha256").unwrap()).unwrap();
        assert!(!inputs.is_empty(), "{}: no inputs", t.name);
        for (f, h) in &inputs {
            assert_eq!(prov.inputs.get(f), Some(h), "{}: {f}", t.name);
        }
    }
    // The hash is the file's: recompute it independently of the writer.
    let bytes = std::fs::read(root().join("pipelines/paper-1999.toml")).unwrap();
    use sha2::Digest;
    let h: String = sha2::Sha256::digest(&bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    assert_eq!(prov.pipeline_sha256, h);
}

#[test]
fn written_files_round_trip_with_units_in_field_and_file_metadata() {
    let dir = crate::common::TempDir::new();
    webtraction::pipeline::ingest::write_tables(paper_tables(), dir.path()).unwrap();
    for t in paper_tables() {
        let path = dir.path().join(format!("{}.parquet", t.name));
        let back = read_table(&path).unwrap();
        assert_eq!(&back, t, "{} does not round-trip", t.name);
        let r = crate::common::parquet_reader(&path);
        let kv = r.metadata().file_metadata().key_value_metadata().unwrap();
        let units: std::collections::BTreeMap<String, String> = serde_json::from_str(
            kv.iter()
                .find(|k| k.key == "units")
                .and_then(|k| k.value.as_deref())
                .unwrap(),
        )
        .unwrap();
        for f in r.schema().fields() {
            assert_eq!(
                units.get(f.name()),
                f.metadata().get("unit"),
                "{}.{}",
                t.name,
                f.name()
            );
        }
        assert!(r.schema().metadata().contains_key("rule.Rpm"));
    }
}

/// The venv's python (pyarrow, duckdb, polars), from the environment.
fn python() -> PathBuf {
    match std::env::var_os("WEBTRACTION_PYTHON") {
        Some(p) => PathBuf::from(p),
        None => panic!(
            "WEBTRACTION_PYTHON is not set: this test runs tests/python/check_tables.py with a \
             Python that has pyarrow, duckdb and polars (versions in \
             tests/python/requirements.txt). Run the tests with `tests/run`, which creates \
             that environment and sets the variable, or set it to such an interpreter yourself."
        ),
    }
}

/// What the Python side must find, from the Rust side: every table's columns (name, unit,
/// type, nullability; for a list column every value in row order, and for a list of
/// records its fields), row count, key and first and last rows.
fn expected_json(tables: &[Table]) -> serde_json::Value {
    let mut expected = serde_json::Map::new();
    for t in tables {
        let rows = t.json_rows();
        let columns: Vec<serde_json::Value> = t
            .columns
            .iter()
            .map(|c| {
                let mut e = serde_json::json!({
                    "name": c.name, "unit": c.unit, "type": c.data.type_name(),
                    "nullable": c.null_when.is_some(),
                });
                let lists = || (0..t.rows()).filter_map(|k| c.data.json(k).as_array().cloned());
                match &c.data {
                    ColumnData::StrList(_) => {
                        e["values"] = lists().flatten().collect();
                    }
                    ColumnData::Records(r) => {
                        e["fields"] = r
                            .fields
                            .iter()
                            .map(|f| {
                                serde_json::json!({
                                    "name": f.name, "unit": f.unit, "type": f.ty.name(),
                                    "nullable": f.null_when.is_some(),
                                })
                            })
                            .collect();
                        let records: Vec<serde_json::Value> = lists().flatten().collect();
                        e["values"] = r
                            .fields
                            .iter()
                            .map(|f| {
                                let v: Vec<serde_json::Value> =
                                    records.iter().map(|x| x[&f.name].clone()).collect();
                                (f.name.clone(), serde_json::Value::Array(v))
                            })
                            .collect::<serde_json::Map<_, _>>()
                            .into();
                    }
                    _ => {}
                }
                e
            })
            .collect();
        expected.insert(
            t.name.clone(),
            serde_json::json!({
                "rows": t.rows(),
                "columns": columns,
                "key": serde_json::from_str::<serde_json::Value>(t.get_meta("webtraction.key").unwrap()).unwrap(),
                "first": rows.first(),
                "last": rows.last(),
                "pipeline_sha256": t.get_meta("pipeline.sha256"),
            }),
        );
    }
    serde_json::Value::Object(expected)
}

/// Write `tables` and run tests/python/check_tables.py on them (with `args` after the
/// folder and the expectations); its standard output.
fn python_check(tables: &[Table], args: &[&str]) -> String {
    let py = python();
    let dir = crate::common::TempDir::new();
    let tables_dir = dir.path().join("tables");
    webtraction::pipeline::ingest::write_tables(tables, &tables_dir).unwrap();
    let exp = dir.path().join("expected.json");
    std::fs::write(&exp, expected_json(tables).to_string()).unwrap();
    let script = root().join("tests/python/check_tables.py");
    let out = std::process::Command::new(&py)
        .arg(&script)
        .arg(&tables_dir)
        .arg(&exp)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("{}: {e} (WEBTRACTION_PYTHON)", py.display()));
    let (so, se) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    eprintln!("{so}{se}");
    assert!(out.status.success(), "check_tables.py failed:\n{so}\n{se}");
    so.into_owned()
}

#[test]
fn pyarrow_duckdb_and_polars_read_every_table() {
    // The paper's published numbers the run reproduces are checked there too, against
    // tolerances.
    let so = python_check(paper_tables(), &[]);
    // The script reports what it checked; it must have opened every table with all three.
    let n = paper_tables().len();
    assert!(
        so.contains(&format!("{n} tables checked with pyarrow, duckdb, polars")),
        "{so}"
    );
    assert!(
        so.contains("4 groups of the paper's published numbers checked"),
        "{so}"
    );
}

/// A fitted parameter: name, value, unit, 95 % interval, determined.
type Parameter = (&'static str, f64, &'static str, Option<(f64, f64)>, bool);

/// A row of the list-column test table: a candidate cause with its fitted parameters
/// and the causes it cannot be told apart from.
struct Candidate {
    scope: &'static str,
    candidate: &'static str,
    parameters: Vec<Parameter>,
    confounded_with: Vec<&'static str>,
    notes: Option<Vec<&'static str>>,
}

const NO_COVARIANCE: &str = "the covariance is singular";

const PARAMETER_FIELDS: &[FieldDef] = &[
    FieldDef::str("name", "parameter name"),
    FieldDef::f64("value", "unit", "fitted value, in the record's unit"),
    FieldDef::str("unit", "unit of value, ci95_low and ci95_high"),
    FieldDef::opt_f64("ci95_low", "unit", "95 % interval, low end", NO_COVARIANCE),
    FieldDef::opt_f64(
        "ci95_high",
        "unit",
        "95 % interval, high end",
        NO_COVARIANCE,
    ),
    FieldDef::bool("determined", "the data determine the parameter"),
    FieldDef::i64("index", "1", "position of the parameter in the fit"),
];

#[rustfmt::skip]
fn candidates_def() -> TableDef<Candidate> {
    TableDef { name: "list_columns", about: "One candidate at one scope, with list columns.", key: &["scope", "candidate"], inputs: Inputs::Prefixes(&[""]), cols: vec![
        str("scope", "`dataset` or a web id", |r| r.scope.to_string()),
        str("candidate", "catalogue identifier", |r| r.candidate.to_string()),
        record_list("parameters", "fitted parameters beyond the contact law", PARAMETER_FIELDS, |r| r.parameters.iter().enumerate().map(|(k, p)| vec![p.0.into(), p.1.into(), p.2.into(), p.3.map(|c| c.0).into(), p.3.map(|c| c.1).into(), p.4.into(), (k as i64).into()]).collect()),
        str_list("confounded_with", "candidates the design cannot separate from this one", |r| r.confounded_with.iter().map(|s| s.to_string()).collect()),
        opt_str_list("notes", "design notes", "the candidate was not fitted", |r| r.notes.as_ref().map(|v| v.iter().map(|s| s.to_string()).collect())),
    ]}
}

/// Records with nulls, empty lists, a row without a list and non-ASCII text; the first
/// and last rows (which the clients compare whole) both hold lists.
fn candidates() -> Vec<Candidate> {
    vec![
        Candidate {
            scope: "web10",
            candidate: "contact-gt",
            parameters: vec![("σ", 1.2e-6, "m", Some((0.8e-6, 1.6e-6)), true)],
            confounded_with: vec!["permeability"],
            notes: Some(vec!["β ≈ const", "naïve “quotes”"]),
        },
        Candidate {
            scope: "dataset",
            candidate: "friction-load",
            parameters: vec![
                ("n", 0.85, "1", None, false),
                ("μ₀", 0.31, "1", Some((0.29, 0.33)), true),
            ],
            confounded_with: vec![],
            notes: Some(vec![]),
        },
        Candidate {
            scope: "web2",
            candidate: "permeability",
            parameters: vec![],
            confounded_with: vec!["contact-gt", "Müftü-γ"],
            notes: None,
        },
        Candidate {
            scope: "web2",
            candidate: "contact-gt",
            parameters: vec![
                ("σ", 3.0e-7, "m", Some((1.0e-7, 5.0e-7)), true),
                ("k", 2.0e-13, "m^2", None, false),
            ],
            confounded_with: vec!["permeability"],
            notes: Some(vec!["web 2: ✓"]),
        },
    ]
}

#[test]
fn list_columns_round_trip_and_pyarrow_duckdb_and_polars_unnest_them() {
    let def = candidates_def();
    def.check().unwrap();
    let t = def.build(&candidates(), &provenance()).unwrap();
    // Sorted by the key: the dataset first, then the webs in natural order.
    assert_eq!(
        t.strs("scope").unwrap(),
        ["dataset", "web2", "web2", "web10"].map(|s| Some(s.to_string()))
    );
    let dir = crate::common::TempDir::new();
    let path = dir.path().join("list_columns.parquet");
    webtraction::output::write_atomic(&t, &path).unwrap();
    assert_eq!(
        read_table(&path).unwrap(),
        t,
        "list_columns does not round-trip"
    );
    let so = python_check(std::slice::from_ref(&t), &["--without-paper-numbers"]);
    assert!(
        so.contains("1 tables checked with pyarrow, duckdb, polars"),
        "{so}"
    );
    // parameters, confounded_with and notes; parameters' seven fields each read by name.
    assert!(
        so.contains("3 list columns unnested (duckdb), exploded (polars), flattened (pyarrow); 7 record fields read by name"),
        "{so}"
    );
}
