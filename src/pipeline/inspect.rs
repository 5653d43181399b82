//! `webtraction inspect FILE...`: what one file is and what it reduces to, for a person
//! checking a file. The reduction is the file's row of its table (`roughness_samples`,
//! `traction_points`, `friction_low_speed`), built by the same declaration, so keys and
//! units are the table's columns; [`readable`] prints it as aligned text. A traction log
//! inside a dataset also lists the other logs of its web folder with its `test_id`
//! (`same_test_in_web`: the key of a test is (`web_id`, `test_id`), and a run rejects
//! every log of such a pair); the same id in another web is another test.

use std::path::{Path, PathBuf};

use serde_json::{json, Map, Value};

use crate::ingest::text::{read_text, TextFile};
use crate::ingest::{
    read_ascii, read_compression, read_friction, read_rollers, read_traction, read_webs, read_x3p,
    ErrorKind, HeightMap, IngestError, RollerEntry, WebEntry,
};
use crate::measure::reduce::compression_curve;
use crate::measure::{friction_strip, traction_row, RoughnessSample};
use crate::output::provenance::Provenance;
use crate::output::schema::TableDef;
use crate::pipeline::dataset::{name_of, role_of, FileRole};
use crate::stats::contact::fit_curvature;
use crate::stats::roughness::{roughness, FeatureOptions};
use crate::tables;

fn meta(kv: Vec<(String, String)>) -> Value {
    Value::Object(kv.into_iter().map(|(k, v)| (k, Value::String(v))).collect())
}

/// The one row of `def` built from `row`, as JSON object entries; a row the table
/// refuses (a value the declaration does not allow, say a NaN where no null is declared)
/// is an error naming the file and the table.
fn row_of<R>(def: TableDef<R>, row: R, path: &Path) -> Result<Map<String, Value>, IngestError> {
    let name = def.name;
    let refused = |why: String| {
        IngestError::new(
            path,
            ErrorKind::Implausible(format!("its `{name}` row cannot be written: {why}")),
        )
    };
    let t = def
        .build(&[row], &Provenance::default())
        .map_err(|e| refused(e.to_string()))?;
    match t.json_rows().into_iter().next() {
        Some(Value::Object(o)) => Ok(o),
        other => Err(refused(format!("not one JSON object: {other:?}"))),
    }
}

/// The dataset role of `path` when it lies under a dataset root (a folder with
/// `catalog/`), else None.
fn dataset_role(path: &Path) -> Option<FileRole> {
    let abs = std::fs::canonicalize(path).ok()?;
    let mut dir = abs.parent();
    while let Some(d) = dir {
        if d.join("catalog").is_dir() {
            return Some(role_of(d, &abs));
        }
        dir = d.parent();
    }
    None
}

/// The other `.csv` files of the folder of `path` whose `test_id` header is `test_id`.
fn same_test_id(path: &Path, test_id: &str) -> Vec<String> {
    let Some(dir) = path.parent() else {
        return Vec::new();
    };
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let me = path.file_name();
    let mut v: Vec<String> = entries
        .filter_map(|e| e.ok())
        .filter(|e| e.file_type().is_ok_and(|t| t.is_file()))
        .map(|e| e.path())
        .filter(|p| p.file_name() != me && p.extension().is_some_and(|x| x == "csv"))
        .filter(|p| {
            read_text(p)
                .ok()
                .and_then(|t| {
                    TextFile::parse(p, &t, Some(','))
                        .ok()
                        .map(|f| f.get("test_id").map(|(v, _)| v.to_string()))
                })
                .flatten()
                .is_some_and(|id| id == test_id)
        })
        .filter_map(|p| p.file_name().map(name_of))
        .collect();
    v.sort();
    v
}

/// The `catalog/` folder nearest above the file, if there is one.
fn catalog_dir(path: &Path) -> Option<PathBuf> {
    let mut dir = path.parent();
    while let Some(d) = dir {
        let c = d.join("catalog");
        if c.is_dir() {
            return Some(c);
        }
        dir = d.parent();
    }
    None
}

/// The web and roller entries of a traction log from the catalog above it; entries not
/// found are NaN placeholders (NaN radius: the torque check is skipped).
fn catalog_entries(path: &Path, web_id: &str, roller_id: &str) -> (WebEntry, Option<RollerEntry>) {
    let dir = catalog_dir(path);
    let web = dir
        .as_ref()
        .and_then(|d| read_webs(&d.join("webs.csv")).ok())
        .and_then(|v| v.into_iter().find(|w| w.web_id == web_id))
        .unwrap_or_else(|| WebEntry {
            web_id: web_id.to_string(),
            description: String::new(),
            thickness_m: f64::NAN,
            width_m: f64::NAN,
            density_kg_per_m3: f64::NAN,
            youngs_modulus_pa: f64::NAN,
            poisson_ratio: f64::NAN,
            permeability_m2: None,
        });
    let roller = dir
        .and_then(|d| read_rollers(&d.join("rollers.csv")).ok())
        .and_then(|v| v.into_iter().find(|r| r.roller_id == roller_id));
    (web, roller)
}

/// Inspect one file: a JSON object with `file`, `kind`, metadata and reductions.
pub fn inspect(path: &Path) -> Result<Value, IngestError> {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
    let mut o = Map::new();
    o.insert("file".into(), json!(path.display().to_string()));
    let map = match ext {
        "x3p" => Some(read_x3p(path)?),
        "asc" => Some(read_ascii(path)?),
        _ => None,
    };
    if let Some(m) = map {
        heightmap_entries(path, m, &mut o)?;
        return Ok(Value::Object(o));
    }
    if ext != "csv" {
        return Err(IngestError::new(
            path,
            ErrorKind::Unsupported(format!("file type {ext:?}")),
        ));
    }
    let text = read_text(path)?;
    let f = TextFile::parse(path, &text, Some(','))?;
    let format = f.get("format").map(|(v, _)| v.to_string());
    match format.as_deref() {
        Some("traction-log/1") => traction_entries(path, &mut o)?,
        Some("friction-log/1") => {
            let log = read_friction(path)?;
            o.insert("kind".into(), json!("friction-log/1"));
            match friction_strip(&log, path.display().to_string()) {
                Some(strip) => o.extend(row_of(tables::friction_low_speed(), strip, path)?),
                None => {
                    o.insert("web_id".into(), json!(log.web_id));
                    o.insert("strip_id".into(), json!(log.strip_id));
                }
            }
        }
        Some("compression-log/1") => compression_entries(path, &mut o)?,
        Some(other) => {
            let line = f.get("format").map_or(1, |(_, l)| l);
            return Err(
                IngestError::new(path, ErrorKind::UnknownFormat(other.to_string()))
                    .at_line(line)
                    .field("format"),
            );
        }
        None if f.columns.first().map(String::as_str) == Some("web_id") => {
            let w = read_webs(path)?;
            o.insert("kind".into(), json!("catalog/webs"));
            o.insert(
                "webs".into(),
                json!(w.iter().map(|x| x.web_id.clone()).collect::<Vec<_>>()),
            );
        }
        None if f.columns.first().map(String::as_str) == Some("roller_id") => {
            let r = read_rollers(path)?;
            o.insert("kind".into(), json!("catalog/rollers"));
            o.insert(
                "rollers".into(),
                json!(r
                    .iter()
                    .map(|x| json!({
                        "roller_id": x.roller_id,
                        "radius_m": x.radius_m,
                        "groove_pitch_m": x.grooves.map(|g| g.pitch),
                        "groove_width_m": x.grooves.map(|g| g.width),
                        "groove_depth_m": x.grooves.map(|g| g.depth),
                    }))
                    .collect::<Vec<_>>()),
            );
        }
        None => {
            return Err(f
                .require("format")
                .err()
                .unwrap_or_else(|| IngestError::new(path, ErrorKind::MissingKey)))
        }
    }
    o.insert("metadata".into(), meta(f.metadata()));
    Ok(Value::Object(o))
}

/// What a height map is and reduces to: its roughness row, metadata and warnings.
fn heightmap_entries(
    path: &Path,
    m: HeightMap,
    o: &mut Map<String, Value>,
) -> Result<(), IngestError> {
    o.insert("kind".into(), json!("heightmap"));
    let r = roughness(m.nx, m.ny, m.dx, m.dy, &m.z, &FeatureOptions::default());
    let stem = path
        .file_stem()
        .map_or(String::new(), |s| s.to_string_lossy().into_owned());
    let (surface_id, location, sample) = match dataset_role(path) {
        Some(FileRole::HeightMap {
            surface_id,
            location,
            sample,
        }) => (surface_id, location, sample),
        _ => (
            m.surface_id.clone().unwrap_or_default(),
            m.location.clone().unwrap_or_default(),
            m.sample.clone().unwrap_or(stem),
        ),
    };
    match r {
        Some(r) => {
            let row = RoughnessSample {
                file: path.display().to_string(),
                surface_id,
                location,
                sample,
                nx: m.nx,
                ny: m.ny,
                dx: m.dx,
                dy: m.dy,
                r,
            };
            o.extend(row_of(tables::roughness_samples(), row, path)?);
        }
        None => {
            o.insert("nx".into(), json!(m.nx));
            o.insert("ny".into(), json!(m.ny));
            o.insert("valid_points".into(), json!(m.valid_count()));
        }
    }
    o.insert("metadata".into(), meta(m.metadata));
    o.insert("warnings".into(), json!(m.warnings));
    Ok(())
}

/// What a traction log reduces to: its test point, the torque check, ramps and problems.
fn traction_entries(path: &Path, o: &mut Map<String, Value>) -> Result<(), IngestError> {
    let log = read_traction(path)?;
    let (web, roller) = catalog_entries(path, &log.web_id, &log.roller_id);
    let radius = roller.as_ref().map_or(f64::NAN, |r| r.radius_m);
    let roller = roller.unwrap_or_else(|| RollerEntry {
        roller_id: log.roller_id.clone(),
        description: String::new(),
        radius_m: f64::NAN,
        length_m: f64::NAN,
        grooves: None,
    });
    let row = traction_row(&log, &web, &roller, path.display().to_string());
    let p = row.point.clone();
    o.insert("kind".into(), json!("traction-log/1"));
    // Without a catalog above the file its columns are left out, not invented.
    let mut def = tables::traction_points();
    let catalog = |name: &str| {
        matches!(
            name,
            "web_thickness_m"
                | "web_density_kg_per_m3"
                | "web_youngs_modulus_Pa"
                | "web_poisson_ratio"
                | "web_catalog_width_m"
                | "web_permeability_m2"
        )
    };
    if web.thickness_m.is_nan() {
        def.cols.retain(|c| !catalog(c.name));
    }
    if radius.is_nan() {
        def.cols.retain(|c| !c.name.starts_with("roller_"));
    }
    o.extend(row_of(def, row, path)?);
    if matches!(dataset_role(path), Some(FileRole::Traction { .. })) {
        o.insert(
            "same_test_in_web".into(),
            json!(same_test_id(path, &log.test_id)),
        );
    }
    o.insert(
        "torque_check".into(),
        json!(if radius.is_finite() {
            "done"
        } else {
            "skipped: roller not in a catalog above the file"
        }),
    );
    o.insert(
        "ramps".into(),
        json!(p
            .limits
            .iter()
            .map(|l| json!({"ramp": l.ramp, "mu_d": l.mu_d, "time_s": l.time_s, "line": l.line}))
            .collect::<Vec<_>>()),
    );
    o.insert(
        "problems".into(),
        json!(p
            .problems
            .iter()
            .map(|q| json!({"ramp": q.ramp, "line": q.line, "reason": q.reason}))
            .collect::<Vec<_>>()),
    );
    Ok(())
}

/// What a compression log reduces to: its extremes and the fitted curvature.
fn compression_entries(path: &Path, o: &mut Map<String, Value>) -> Result<(), IngestError> {
    let log = read_compression(path)?;
    let (p, d) = compression_curve(&log);
    o.insert("kind".into(), json!("compression-log/1"));
    o.insert("web_id".into(), json!(log.web_id));
    o.insert("stack_id".into(), json!(log.stack_id));
    o.insert("plies".into(), json!(log.plies));
    o.insert(
        "max_pressure_Pa".into(),
        json!(p.iter().cloned().fold(0.0, f64::max)),
    );
    o.insert(
        "max_compression_per_ply_m".into(),
        json!(d.iter().cloned().fold(0.0, f64::max)),
    );
    if let Some(c) = fit_curvature(&p, &d) {
        o.insert(
            "beta_over_alpha2_Pa_per_m2".into(),
            json!(c.beta_over_alpha2_pa_per_m2),
        );
        o.insert("power_law_exponent".into(), json!(c.power_law_exponent));
    }
    Ok(())
}

/// A person's view of an `inspect` object: one `key  value` line per entry, aligned,
/// lengths also in µm, nested lists as indented rows.
pub fn readable(v: &Value) -> String {
    let Value::Object(o) = v else {
        return format!("{v}\n");
    };
    let width = o.keys().map(|k| k.chars().count()).max().unwrap_or(0);
    let mut s = String::new();
    for (k, val) in o {
        let text = match val {
            Value::String(x) => x.clone(),
            Value::Null => "null".into(),
            Value::Number(n) => {
                let x = n.as_f64().unwrap_or(f64::NAN);
                if k.ends_with("_m") && x.abs() < 1e-2 && x != 0.0 {
                    format!("{x:.6e}  ({:.4} µm)", x * 1e6)
                } else {
                    short(n)
                }
            }
            Value::Array(a) if a.is_empty() => "none".into(),
            Value::Array(a) => a
                .iter()
                .map(|e| format!("\n{:w$}  - {}", "", compact(e), w = width))
                .collect(),
            Value::Object(m) if m.is_empty() => "none".into(),
            Value::Object(m) => m
                .iter()
                .map(|(a, b)| format!("\n{:w$}  {a} = {}", "", compact(b), w = width))
                .collect(),
            other => other.to_string(),
        };
        s.push_str(&format!("{k:width$}  {text}\n"));
    }
    s
}

/// A number to six significant digits (integers as they are).
fn short(n: &serde_json::Number) -> String {
    match n.as_f64() {
        Some(x) if !n.is_i64() && !n.is_u64() && x != 0.0 && x.is_finite() => {
            let dec = (5 - x.abs().log10().floor() as i32).clamp(0, 12) as usize;
            let s = format!("{x:.dec$}");
            if s.contains('.') {
                s.trim_end_matches('0').trim_end_matches('.').to_string()
            } else {
                s
            }
        }
        _ => n.to_string(),
    }
}

fn compact(v: &Value) -> String {
    match v {
        Value::Number(n) => short(n),
        Value::String(x) => x.clone(),
        Value::Object(m) => m
            .iter()
            .map(|(k, x)| format!("{k} {}", compact(x)))
            .collect::<Vec<_>>()
            .join(", "),
        other => other.to_string(),
    }
}
