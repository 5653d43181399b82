//! `webtraction inspect FILE...`: what one file is and what it reduces to, for a person
//! checking a file. Keys are named as the table columns.

use std::path::Path;

use serde_json::{json, Map, Value};

use crate::ingest::text::{read_text, TextFile};
use crate::ingest::{
    read_ascii, read_compression, read_friction, read_rollers, read_traction, read_webs, read_x3p,
    ErrorKind, IngestError,
};
use crate::stats::logs::{compression_curve, fit_curvature, reduce_friction, reduce_traction};
use crate::stats::roughness::{roughness, FeatureOptions};

fn meta(kv: Vec<(String, String)>) -> Value {
    Value::Object(kv.into_iter().map(|(k, v)| (k, Value::String(v))).collect())
}

fn um(v: f64) -> Value {
    json!(v * 1e6)
}

fn opt_um(v: Option<f64>) -> Value {
    v.map_or(Value::Null, um)
}

/// Roller radius from a `catalog/rollers.csv` above the file, if there is one.
fn catalog_radius(path: &Path, roller_id: &str) -> Option<f64> {
    let mut dir = path.parent();
    while let Some(d) = dir {
        let c = d.join("catalog/rollers.csv");
        if c.is_file() {
            return read_rollers(&c)
                .ok()?
                .into_iter()
                .find(|r| r.roller_id == roller_id)
                .map(|r| r.radius_m);
        }
        dir = d.parent();
    }
    None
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
        o.insert("kind".into(), json!("heightmap"));
        o.insert("nx".into(), json!(m.nx));
        o.insert("ny".into(), json!(m.ny));
        o.insert("pixel_size_x_um".into(), um(m.dx));
        o.insert("pixel_size_y_um".into(), um(m.dy));
        o.insert(
            "valid_fraction".into(),
            json!(m.valid_count() as f64 / m.z.len() as f64),
        );
        let r = roughness(m.nx, m.ny, m.dx, m.dy, &m.z, &FeatureOptions::default());
        if let Some(r) = r {
            o.insert("invalid_points".into(), json!(r.invalid_points));
            for (k, v) in [
                ("Sa_um", r.sa),
                ("Sq_um", r.sq),
                ("Sp_um", r.sp),
                ("Sv_um", r.sv),
                ("Sz_um", r.sz),
            ] {
                o.insert(k.into(), um(v));
            }
            o.insert("Ssk".into(), json!(r.ssk));
            o.insert("Sku".into(), json!(r.sku));
            o.insert("S5p_um".into(), opt_um(r.s5p));
            o.insert("S5v_um".into(), opt_um(r.s5v));
            o.insert("S10z_um".into(), opt_um(r.s10z));
            o.insert("peaks_found".into(), json!(r.peaks_found));
            o.insert("pits_found".into(), json!(r.pits_found));
        }
        o.insert("metadata".into(), meta(m.metadata));
        o.insert("warnings".into(), json!(m.warnings));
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
        Some("traction-log/1") => {
            let log = read_traction(path)?;
            let radius = catalog_radius(path, &log.roller_id).unwrap_or(f64::NAN);
            let p = reduce_traction(&log, radius);
            o.insert("kind".into(), json!("traction-log/1"));
            o.insert("web_id".into(), json!(log.web_id));
            o.insert("test_id".into(), json!(log.test_id));
            o.insert("speed_m_per_s".into(), json!(log.speed_setpoint_m_per_s));
            o.insert("mu_d_mean".into(), json!(p.mu_d.map(|s| s.mean)));
            o.insert("mu_d_std".into(), json!(p.mu_d.and_then(|s| s.std)));
            o.insert("n_ramps".into(), json!(p.limits.len()));
            o.insert("n_ramps_rejected".into(), json!(p.problems.len()));
            o.insert(
                "mid_wrap_tension_N_per_m".into(),
                json!(p.mid_wrap_tension_n_per_m),
            );
            o.insert(
                "torque_check".into(),
                json!(if radius.is_finite() {
                    "done"
                } else {
                    "skipped: roller not in a catalog above the file"
                }),
            );
            o.insert("ramps".into(), json!(p.limits.iter().map(|l| json!({"ramp": l.ramp, "mu_d": l.mu_d, "time_s": l.time_s, "line": l.line})).collect::<Vec<_>>()));
            o.insert(
                "problems".into(),
                json!(p
                    .problems
                    .iter()
                    .map(|q| json!({"ramp": q.ramp, "line": q.line, "reason": q.reason}))
                    .collect::<Vec<_>>()),
            );
        }
        Some("friction-log/1") => {
            let log = read_friction(path)?;
            o.insert("kind".into(), json!("friction-log/1"));
            o.insert("web_id".into(), json!(log.web_id));
            o.insert("strip_id".into(), json!(log.strip_id));
            if let Some(r) = reduce_friction(&log) {
                o.insert("mu_static".into(), json!(r.mu_static));
                o.insert("mu_kinetic".into(), json!(r.mu_kinetic));
                o.insert("mu_kinetic_std".into(), json!(r.mu_kinetic_std));
                o.insert("steady_samples".into(), json!(r.steady_samples));
            }
        }
        Some("compression-log/1") => {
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
                "max_compression_per_ply_um".into(),
                um(d.iter().cloned().fold(0.0, f64::max)),
            );
            if let Some(c) = fit_curvature(&p, &d) {
                o.insert(
                    "beta_over_alpha2_Pa_per_m2".into(),
                    json!(c.beta_over_alpha2_pa_per_m2),
                );
                o.insert("power_law_exponent".into(), json!(c.power_law_exponent));
            }
        }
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
                    .map(|x| json!({"roller_id": x.roller_id, "radius_m": x.radius_m}))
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
