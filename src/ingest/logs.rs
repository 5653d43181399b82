//! Instrument logs and catalogs: `traction-log/1`, `friction-log/1`,
//! `compression-log/1`, `catalog/webs.csv`, `catalog/rollers.csv`. SI on output
//! (tensions stay total forces in N as logged; per-width values are derived later).

use std::path::Path;

use super::error::{ErrorKind, IngestError};
use super::text::{parse_f64, read_text, TextFile};

/// Common identification of a test file.
#[derive(Debug, Clone, PartialEq)]
pub struct Provenance {
    pub date: String,
    pub ambient_temperature_c: Option<f64>,
    pub relative_humidity_pct: Option<f64>,
    pub metadata: Vec<(String, String)>,
}

/// One dynamic traction test point (several torque ramps).
#[derive(Debug, Clone, PartialEq)]
pub struct TractionLog {
    pub web_id: String,
    pub roller_id: String,
    pub test_id: String,
    /// Wrap angle (rad).
    pub wrap_angle: f64,
    pub web_width_m: f64,
    pub speed_setpoint_m_per_s: f64,
    pub exit_tension_setpoint_n_per_m: f64,
    pub barometric_pressure_pa: f64,
    pub slip_threshold: f64,
    pub provenance: Provenance,
    pub time_s: Vec<f64>,
    pub ramp: Vec<i64>,
    pub web_speed: Vec<f64>,
    pub roller_speed: Vec<f64>,
    pub torque_n_m: Vec<f64>,
    pub entry_tension_n: Vec<f64>,
    pub exit_tension_n: Vec<f64>,
    /// Line of each data row (for reports).
    pub lines: Vec<usize>,
}

/// One low-speed friction strip.
#[derive(Debug, Clone, PartialEq)]
pub struct FrictionLog {
    pub web_id: String,
    pub roller_id: String,
    pub strip_id: String,
    pub wrap_angle: f64,
    pub strip_width_m: f64,
    pub low_side_tension_n: f64,
    pub slip_speed_m_per_s: f64,
    pub provenance: Provenance,
    pub time_s: Vec<f64>,
    pub high_side_tension_n: Vec<f64>,
}

/// One stack-compression test.
#[derive(Debug, Clone, PartialEq)]
pub struct CompressionLog {
    pub web_id: String,
    pub stack_id: String,
    pub plies: u32,
    pub specimen_length_m: f64,
    pub specimen_width_m: f64,
    pub stack_height_m: f64,
    /// Machine compliance (m/N).
    pub machine_compliance_m_per_n: f64,
    pub provenance: Provenance,
    /// Displacement from first contact (m).
    pub displacement_m: Vec<f64>,
    pub load_n: Vec<f64>,
}

/// A row of `catalog/webs.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct WebEntry {
    pub web_id: String,
    pub description: String,
    pub thickness_m: f64,
    pub width_m: f64,
    pub density_kg_per_m3: f64,
    pub youngs_modulus_pa: f64,
    pub poisson_ratio: f64,
    pub permeability_m2: Option<f64>,
}

/// A row of `catalog/rollers.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct RollerEntry {
    pub roller_id: String,
    pub description: String,
    pub radius_m: f64,
    pub length_m: f64,
}

fn provenance(f: &TextFile, with_ambient: bool) -> Result<Provenance, IngestError> {
    let date = f.require("date")?.0.to_string();
    let (t, rh) = if with_ambient {
        let t = f.require_in(
            "ambient_temperature_C",
            |v| (-50.0..=100.0).contains(&v),
            "°C in [-50, 100]",
        )?;
        let rh = f.require_in(
            "relative_humidity_pct",
            |v| (0.0..=100.0).contains(&v),
            "% in [0, 100]",
        )?;
        (Some(t), Some(rh))
    } else {
        (None, None)
    };
    Ok(Provenance {
        date,
        ambient_temperature_c: t,
        relative_humidity_pct: rh,
        metadata: f.metadata(),
    })
}

fn wrap_angle(f: &TextFile) -> Result<f64, IngestError> {
    Ok(f.require_in(
        "wrap_angle_deg",
        |v| v > 0.0 && v <= 360.0,
        "must lie in (0, 360]",
    )?
    .to_radians())
}

fn parse_file(path: &Path) -> Result<TextFile, IngestError> {
    let text = read_text(path)?;
    TextFile::parse(path, &text, Some(','))
}

pub fn read_traction(path: &Path) -> Result<TractionLog, IngestError> {
    let f = parse_file(path)?;
    f.require_format("traction-log/1")?;
    let web_id = f.require("web_id")?.0.to_string();
    let roller_id = f.require("roller_id")?.0.to_string();
    let test_id = f.require("test_id")?.0.to_string();
    let prov = provenance(&f, true)?;
    let wrap = wrap_angle(&f)?;
    let width = f.require_in("web_width_m", |v| v > 0.0, "must be > 0")?;
    let speed = f.require_in("speed_setpoint_m_per_s", |v| v > 0.0, "must be > 0")?;
    let te = f.require_in(
        "exit_tension_setpoint_N_per_m",
        |v| v > 0.0,
        "tension must be > 0",
    )?;
    let baro = f.f64_or("barometric_pressure_Pa", 101_325.0)?;
    let thr = f.f64_or("slip_threshold", 3e-4)?;
    if !(thr > 0.0 && thr < 1.0) {
        let line = f.get("slip_threshold").map_or(1, |(_, l)| l);
        return Err(f
            .err(ErrorKind::OutOfRange(format!("{thr} (must lie in (0, 1))")))
            .at_line(line)
            .field("slip_threshold"));
    }
    let names = [
        "time_s",
        "ramp",
        "web_speed_m_per_s",
        "roller_speed_m_per_s",
        "roller_torque_N_m",
        "entry_tension_N",
        "exit_tension_N",
    ];
    let cols = f.numeric_columns(&names)?;
    f.require_increasing(&cols[0], "time_s")?;
    f.require_rows(
        &cols[1],
        "ramp",
        |v| v.fract() == 0.0 && v >= 0.0,
        "ramp number must be a whole number >= 0",
    )?;
    f.require_rows(&cols[2], "web_speed_m_per_s", |v| v > 0.0, "must be > 0")?;
    f.require_rows(
        &cols[3],
        "roller_speed_m_per_s",
        |v| v >= 0.0,
        "must be >= 0",
    )?;
    f.require_rows(
        &cols[5],
        "entry_tension_N",
        |v| v > 0.0,
        "tension must be > 0",
    )?;
    f.require_rows(
        &cols[6],
        "exit_tension_N",
        |v| v > 0.0,
        "tension must be > 0",
    )?;
    let lines = f.rows.iter().map(|(l, _)| *l).collect();
    let mut it = cols.into_iter();
    let mut next = || it.next().unwrap_or_default();
    let time_s = next();
    let ramp = next().into_iter().map(|v| v as i64).collect();
    Ok(TractionLog {
        web_id,
        roller_id,
        test_id,
        wrap_angle: wrap,
        web_width_m: width,
        speed_setpoint_m_per_s: speed,
        exit_tension_setpoint_n_per_m: te,
        barometric_pressure_pa: baro,
        slip_threshold: thr,
        provenance: prov,
        time_s,
        ramp,
        web_speed: next(),
        roller_speed: next(),
        torque_n_m: next(),
        entry_tension_n: next(),
        exit_tension_n: next(),
        lines,
    })
}

pub fn read_friction(path: &Path) -> Result<FrictionLog, IngestError> {
    let f = parse_file(path)?;
    f.require_format("friction-log/1")?;
    let web_id = f.require("web_id")?.0.to_string();
    let roller_id = f.require("roller_id")?.0.to_string();
    let strip_id = f.require("strip_id")?.0.to_string();
    let prov = provenance(&f, true)?;
    let wrap = wrap_angle(&f)?;
    let width = f.require_in("strip_width_m", |v| v > 0.0, "must be > 0")?;
    let low = f.require_in("low_side_tension_N", |v| v > 0.0, "tension must be > 0")?;
    let speed = f.require_in("slip_speed_m_per_s", |v| v > 0.0, "must be > 0")?;
    let cols = f.numeric_columns(&["time_s", "high_side_tension_N"])?;
    f.require_increasing(&cols[0], "time_s")?;
    f.require_rows(
        &cols[1],
        "high_side_tension_N",
        |v| v > 0.0,
        "tension must be > 0",
    )?;
    let mut it = cols.into_iter();
    Ok(FrictionLog {
        web_id,
        roller_id,
        strip_id,
        wrap_angle: wrap,
        strip_width_m: width,
        low_side_tension_n: low,
        slip_speed_m_per_s: speed,
        provenance: prov,
        time_s: it.next().unwrap_or_default(),
        high_side_tension_n: it.next().unwrap_or_default(),
    })
}

pub fn read_compression(path: &Path) -> Result<CompressionLog, IngestError> {
    let f = parse_file(path)?;
    f.require_format("compression-log/1")?;
    let web_id = f.require("web_id")?.0.to_string();
    let stack_id = f.require("stack_id")?.0.to_string();
    let prov = provenance(&f, false)?;
    let plies = f.require_in(
        "plies",
        |v| v >= 1.0 && v.fract() == 0.0,
        "a whole number >= 1",
    )?;
    let len = f.require_in("specimen_length_mm", |v| v > 0.0, "must be > 0")?;
    let wid = f.require_in("specimen_width_mm", |v| v > 0.0, "must be > 0")?;
    let height = f.require_in("stack_height_mm", |v| v > 0.0, "must be > 0")?;
    let compliance = f.f64_or("machine_compliance_um_per_N", 0.0)?;
    let cols = f.numeric_columns(&["displacement_um", "load_N"])?;
    f.require_increasing(&cols[0], "displacement_um")?;
    f.require_rows(&cols[1], "load_N", |v| v >= 0.0, "load must be >= 0")?;
    let mut it = cols.into_iter();
    Ok(CompressionLog {
        web_id,
        stack_id,
        plies: plies as u32,
        specimen_length_m: len * 1e-3,
        specimen_width_m: wid * 1e-3,
        stack_height_m: height * 1e-3,
        machine_compliance_m_per_n: compliance * 1e-6,
        provenance: prov,
        displacement_m: it
            .next()
            .unwrap_or_default()
            .into_iter()
            .map(|d| d * 1e-6)
            .collect(),
        load_n: it.next().unwrap_or_default(),
    })
}

fn catalog_rows<'a>(
    f: &'a TextFile,
    names: &[&str],
) -> Result<Vec<(usize, Vec<&'a str>)>, IngestError> {
    let idx = f.column_indices(names)?;
    if f.rows.is_empty() {
        return Err(f.err(ErrorKind::EmptyData).at_line(f.columns_line.max(1)));
    }
    f.rows
        .iter()
        .map(|(line, cells)| {
            if cells.len() != f.columns.len() {
                return Err(f
                    .err(ErrorKind::Ragged {
                        expected: f.columns.len(),
                        found: cells.len(),
                    })
                    .at_line(*line));
            }
            Ok((*line, idx.iter().map(|&i| cells[i].as_str()).collect()))
        })
        .collect()
}

fn num(
    f: &TextFile,
    line: usize,
    col: &str,
    s: &str,
    ok: impl Fn(f64) -> bool,
    what: &str,
) -> Result<f64, IngestError> {
    let v = parse_f64(s).ok_or_else(|| {
        f.err(ErrorKind::BadNumber(s.into()))
            .at_line(line)
            .field(col)
    })?;
    if ok(v) {
        Ok(v)
    } else {
        Err(f
            .err(ErrorKind::OutOfRange(format!("{v} ({what})")))
            .at_line(line)
            .field(col))
    }
}

pub fn read_webs(path: &Path) -> Result<Vec<WebEntry>, IngestError> {
    let f = parse_file(path)?;
    let names = [
        "web_id",
        "description",
        "thickness_um",
        "width_m",
        "density_kg_per_m3",
        "youngs_modulus_Pa",
        "poisson_ratio",
    ];
    let perm = f.columns.iter().position(|c| c == "permeability_m2");
    let rows = catalog_rows(&f, &names)?;
    rows.into_iter()
        .map(|(line, c)| {
            let pos = |v: f64| v > 0.0;
            let permeability = match perm.map(|i| {
                f.rows
                    .iter()
                    .find(|r| r.0 == line)
                    .map(|r| r.1[i].as_str())
                    .unwrap_or("")
            }) {
                None | Some("") => None,
                Some(s) => Some(num(
                    &f,
                    line,
                    "permeability_m2",
                    s,
                    |v| v >= 0.0,
                    "must be >= 0",
                )?),
            };
            Ok(WebEntry {
                web_id: c[0].to_string(),
                description: c[1].to_string(),
                thickness_m: num(&f, line, names[2], c[2], pos, "must be > 0")? * 1e-6,
                width_m: num(&f, line, names[3], c[3], pos, "must be > 0")?,
                density_kg_per_m3: num(&f, line, names[4], c[4], |v| v >= 0.0, "must be >= 0")?,
                youngs_modulus_pa: num(&f, line, names[5], c[5], pos, "must be > 0")?,
                poisson_ratio: num(
                    &f,
                    line,
                    names[6],
                    c[6],
                    |v| (0.0..0.5).contains(&v),
                    "must lie in [0, 0.5)",
                )?,
                permeability_m2: permeability,
            })
        })
        .collect()
}

pub fn read_rollers(path: &Path) -> Result<Vec<RollerEntry>, IngestError> {
    let f = parse_file(path)?;
    let names = ["roller_id", "description", "radius_m", "length_m"];
    let rows = catalog_rows(&f, &names)?;
    rows.into_iter()
        .map(|(line, c)| {
            Ok(RollerEntry {
                roller_id: c[0].to_string(),
                description: c[1].to_string(),
                radius_m: num(&f, line, names[2], c[2], |v| v > 0.0, "must be > 0")?,
                length_m: num(&f, line, names[3], c[3], |v| v > 0.0, "must be > 0")?,
            })
        })
        .collect()
}
