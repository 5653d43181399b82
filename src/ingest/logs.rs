//! Instrument logs and catalogs: `traction-log/1`, `friction-log/1`,
//! `compression-log/1`, `catalog/webs.csv`, `catalog/rollers.csv`. SI on output
//! (tensions stay total forces in N as logged; per-width values are derived later).
//!
//! Plausibility (a value that parses and is physical, yet cannot be what was measured):
//! - the median logged web and roller speeds of a traction log lie within
//!   [`SPEED_TOLERANCE`] of `speed_setpoint_m_per_s`; the blame goes to the logged column
//!   when its median is outside the tester's speed range (mm/s under a m/s header), to
//!   the set point otherwise;
//! - speeds (set points and logged) lie within the tester's range, at most
//!   [`TESTER_MAX_SPEED_M_PER_S`];
//! - every logged tension and the set points, per unit of web (or strip) width, lie in
//!   the tester's load-cell range [`TESTER_TENSION_N_PER_M`]; the median logged exit
//!   tension lies within [`EXIT_TENSION_TOLERANCE`] of its set point (the float roller
//!   holds it).
//!
//! Header plausibility (each an error naming the file, the header line and the key; the
//! ranges are the constants below): `date` is an ISO 8601 calendar date, optionally with
//! a time and a zone ([`check_iso_date`], years [`DATE_YEARS`]); `wrap_angle_deg` lies in
//! [`WRAP_ANGLE_DEG`] (a value below it that is at most 2π is named as radians);
//! `barometric_pressure_Pa` lies in [`BAROMETRIC_PA`] (kPa and hPa are named as such);
//! `ambient_temperature_C` in [`AMBIENT_TEMPERATURE_C`], `relative_humidity_pct` in
//! [0, 100]; `web_width_m` and `strip_width_m` in (0, [`MAX_WEB_WIDTH_M`]] and (0,
//! [`MAX_STRIP_WIDTH_M`]]; `slip_threshold` in (0, [`MAX_SLIP_THRESHOLD`]] (a fraction, not
//! a percentage); a stack's `plies` at most [`MAX_PLIES`], its specimen sizes and height at
//! most [`MAX_SPECIMEN_MM`] mm, `machine_compliance_um_per_N` in [0,
//! [`MAX_MACHINE_COMPLIANCE_UM_PER_N`]].
//!
//! Catalog ids are unique: [`read_webs`] and [`read_rollers`] reject a catalog with a
//! duplicated id; [`read_webs_catalog`] and [`read_rollers_catalog`] keep the other rows
//! and drop both rows of a duplicated id (neither is trusted), reporting each.

use std::path::Path;

use super::error::{quote, ErrorKind, IngestError};
use super::text::{decode_utf8, parse_f64, read_text, TextFile};
use crate::physics::Grooves;

/// Largest relative difference between a median logged speed and its set point.
pub const SPEED_TOLERANCE: f64 = 0.10;

/// Fastest web speed the traction and friction testers run (m/s).
pub const TESTER_MAX_SPEED_M_PER_S: f64 = 20.0;

/// Range of the testers' load cells per unit of web width (N/m).
pub const TESTER_TENSION_N_PER_M: (f64, f64) = (1.0, 2000.0);

/// Largest relative difference between the median logged exit tension and its set point.
pub const EXIT_TENSION_TOLERANCE: f64 = 0.10;

/// Wrap angles a tester sets (degrees): below 10° a traction test measures next to no
/// tension ratio, and such a value is most often radians or a dropped digit.
pub const WRAP_ANGLE_DEG: (f64, f64) = (10.0, 360.0);

/// Barometric pressure of a lab (Pa): from about 5000 m of altitude to the highest
/// sea-level pressures on record, with a margin.
pub const BAROMETRIC_PA: (f64, f64) = (50_000.0, 110_000.0);

/// Ambient temperature of a test (°C).
pub const AMBIENT_TEMPERATURE_C: (f64, f64) = (-50.0, 100.0);

/// Widest web a tester takes (m).
pub const MAX_WEB_WIDTH_M: f64 = 5.0;

/// Widest strip of a low-speed friction test (m).
pub const MAX_STRIP_WIDTH_M: f64 = 1.0;

/// Largest slip threshold (a fraction: 0.1 is 10 % slip).
pub const MAX_SLIP_THRESHOLD: f64 = 0.1;

/// Most plies in a compression stack.
pub const MAX_PLIES: f64 = 1000.0;

/// Largest specimen length, width and stack height of a compression test (mm).
pub const MAX_SPECIMEN_MM: f64 = 1000.0;

/// Largest machine compliance of a compression tester (µm/N).
pub const MAX_MACHINE_COMPLIANCE_UM_PER_N: f64 = 100.0;

/// Years a measurement date may carry.
pub const DATE_YEARS: (u32, u32) = (1900, 2100);

/// Check that `s` is an ISO 8601 date: `YYYY-MM-DD`, optionally followed by `T` and
/// `hh:mm`, `hh:mm:ss` or `hh:mm:ss.fff`, optionally followed by `Z` or a zone offset
/// `±hh:mm` (or `±hhmm`, `±hh`). The calendar is checked (no 31 April, 29 February only in
/// leap years). The error says what is wrong.
pub fn check_iso_date(s: &str) -> Result<(), String> {
    let bad = |why: &str| {
        Err(format!(
            "{} is not an ISO 8601 date (YYYY-MM-DD, optionally THH:MM[:SS[.fff]] and Z or +HH:MM): {why}",
            quote(s)
        ))
    };
    let b = s.as_bytes();
    let digits = |r: std::ops::Range<usize>| -> Option<u32> {
        let part = b.get(r)?;
        if part.iter().all(u8::is_ascii_digit) {
            std::str::from_utf8(part).ok()?.parse().ok()
        } else {
            None
        }
    };
    let (Some(year), Some(month), Some(day)) = (digits(0..4), digits(5..7), digits(8..10)) else {
        return bad("the date part must be YYYY-MM-DD");
    };
    if b[4] != b'-' || b[7] != b'-' {
        return bad("the date part must be YYYY-MM-DD");
    }
    if !(DATE_YEARS.0..=DATE_YEARS.1).contains(&year) {
        return bad(&format!(
            "year {year} outside {}-{}",
            DATE_YEARS.0, DATE_YEARS.1
        ));
    }
    let leap = (year % 4 == 0 && year % 100 != 0) || year % 400 == 0;
    let days = match month {
        1 | 3 | 5 | 7 | 8 | 10 | 12 => 31,
        4 | 6 | 9 | 11 => 30,
        2 if leap => 29,
        2 => 28,
        _ => return bad(&format!("month {month} does not exist")),
    };
    if day == 0 || day > days {
        return bad(&format!("day {day} does not exist in {year}-{month:02}"));
    }
    let rest = &s[10..];
    if rest.is_empty() {
        return Ok(());
    }
    let Some(time) = rest.strip_prefix('T') else {
        return bad("a time must follow the date after a `T`");
    };
    let t = time.as_bytes();
    let two = |k: usize| -> Option<u32> {
        let part = t.get(k..k + 2)?;
        part.iter()
            .all(u8::is_ascii_digit)
            .then(|| u32::from(part[0] - b'0') * 10 + u32::from(part[1] - b'0'))
    };
    let (Some(hh), Some(mm)) = (two(0), two(3)) else {
        return bad("the time must be hh:mm, hh:mm:ss or hh:mm:ss.fff");
    };
    if t.get(2) != Some(&b':') || hh > 23 || mm > 59 {
        return bad("the time must be hh:mm, hh:mm:ss or hh:mm:ss.fff within a day");
    }
    let mut k = 5;
    if t.get(k) == Some(&b':') {
        match two(k + 1) {
            Some(ss) if ss <= 60 => k += 3,
            _ => return bad("seconds must be two digits from 00 to 60"),
        }
        if t.get(k) == Some(&b'.') || t.get(k) == Some(&b',') {
            let n = t[k + 1..].iter().take_while(|c| c.is_ascii_digit()).count();
            if n == 0 {
                return bad("a decimal point must be followed by digits");
            }
            k += 1 + n;
        }
    }
    let zone = &time[k..];
    let ok_zone = match zone.as_bytes() {
        [] | [b'Z'] => true,
        [b'+' | b'-', ..] => {
            let z = &zone[1..];
            let hm: Vec<&str> = if z.len() == 5 && z.as_bytes()[2] == b':' {
                vec![&z[..2], &z[3..]]
            } else if z.len() == 4 {
                vec![&z[..2], &z[2..]]
            } else if z.len() == 2 {
                vec![z]
            } else {
                Vec::new()
            };
            !hm.is_empty()
                && hm.iter().all(|p| p.bytes().all(|c| c.is_ascii_digit()))
                && hm[0].parse::<u32>().is_ok_and(|h| h <= 14)
                && hm
                    .get(1)
                    .is_none_or(|m| m.parse::<u32>().is_ok_and(|m| m <= 59))
        }
        _ => false,
    };
    if ok_zone {
        Ok(())
    } else {
        bad(&format!("{} is not Z or a zone offset +hh:mm", quote(zone)))
    }
}

/// Common identification of a test file.
#[derive(Debug, Clone, PartialEq)]
pub struct Provenance {
    pub date: String,
    pub ambient_temperature_c: Option<f64>,
    pub relative_humidity_pct: Option<f64>,
    /// Optional `operator` header.
    pub operator: Option<String>,
    pub metadata: Vec<(String, String)>,
    /// 1-based line of every header key.
    pub key_lines: Vec<(String, usize)>,
}

impl Provenance {
    /// Line of header key `key`, if the file has it.
    pub fn line_of(&self, key: &str) -> Option<usize> {
        self.key_lines
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, l)| *l)
    }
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
    /// Circumferential grooves (`groove_pitch_m`, `groove_width_m`, `groove_depth_m`,
    /// checked by the physics' own [`Grooves::try_new`]), or None: a nonvented roller.
    pub grooves: Option<Grooves>,
}

/// The optional groove columns of `catalog/rollers.csv`, in the order
/// [`Grooves::try_new`] takes them.
pub const GROOVE_COLUMNS: [&str; 3] = ["groove_pitch_m", "groove_width_m", "groove_depth_m"];

fn provenance(f: &TextFile, with_ambient: bool) -> Result<Provenance, IngestError> {
    let (date, line) = f.require("date")?;
    check_iso_date(date).map_err(|why| {
        f.err(ErrorKind::Implausible(why))
            .at_line(line)
            .field("date")
    })?;
    let date = date.to_string();
    let (t, rh) = if with_ambient {
        let (lo, hi) = AMBIENT_TEMPERATURE_C;
        let t = f.require_in(
            "ambient_temperature_C",
            |v| (lo..=hi).contains(&v),
            &format!("°C in [{lo}, {hi}]"),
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
        operator: f.get("operator").map(|(v, _)| v.to_string()),
        metadata: f.metadata(),
        key_lines: f.header.iter().map(|(k, _, l)| (k.clone(), *l)).collect(),
    })
}

fn wrap_angle(f: &TextFile) -> Result<f64, IngestError> {
    let (lo, hi) = WRAP_ANGLE_DEG;
    let (v, line) = f.require_f64("wrap_angle_deg")?;
    if (lo..=hi).contains(&v) {
        return Ok(v.to_radians());
    }
    let hint = if v > 0.0 && v <= std::f64::consts::TAU {
        format!(" (in radians? {v} rad is {:.1} degrees)", v.to_degrees())
    } else {
        String::new()
    };
    Err(f
        .err(ErrorKind::OutOfRange(format!(
            "{v} (must lie in [{lo}, {hi}] degrees{hint})"
        )))
        .at_line(line)
        .field("wrap_angle_deg"))
}

/// The barometric pressure (Pa) of a traction log, default 101 325 Pa, in its range.
fn barometric_pressure(f: &TextFile) -> Result<f64, IngestError> {
    let v = f.f64_or("barometric_pressure_Pa", 101_325.0)?;
    let (lo, hi) = BAROMETRIC_PA;
    if (lo..=hi).contains(&v) {
        return Ok(v);
    }
    let hint = if (lo / 1e3..=hi / 1e3).contains(&v) {
        ": kPa under a Pa header?"
    } else if (lo / 1e2..=hi / 1e2).contains(&v) {
        ": hPa (mbar) under a Pa header?"
    } else {
        ""
    };
    Err(f
        .err(ErrorKind::Implausible(format!(
            "barometric pressure {v} Pa outside [{lo}, {hi}] Pa{hint}"
        )))
        .at_line(header_line(f, "barometric_pressure_Pa"))
        .field("barometric_pressure_Pa"))
}

fn parse_csv(path: &Path, text: &str) -> Result<TextFile, IngestError> {
    TextFile::parse(path, text, Some(','))
}

/// The file's text, for the `parse_*` readers (limits and encoding as `text::read_text`).
pub fn read_log_text(path: &Path) -> Result<String, IngestError> {
    read_text(path)
}

/// Text of raw bytes (UTF-8, optional byte-order mark), for the `parse_*` readers.
pub fn log_text(path: &Path, bytes: &[u8]) -> Result<String, IngestError> {
    if bytes.len() as u64 > super::text::MAX_TEXT_BYTES {
        return Err(IngestError::new(
            path,
            ErrorKind::FileTooLarge {
                bytes: bytes.len() as u64,
                limit: super::text::MAX_TEXT_BYTES,
            },
        ));
    }
    decode_utf8(path, bytes.to_vec())
}

/// Median of a non-empty slice of finite values.
fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

fn header_line(f: &TextFile, key: &str) -> usize {
    f.get(key).map_or(1, |(_, l)| l)
}

/// A tension per unit width inside the load cells' range, or the implausibility named.
fn tension_in_range(
    f: &TextFile,
    v_n: f64,
    width_m: f64,
    line: usize,
    field: &str,
) -> Result<(), IngestError> {
    let per_width = v_n / width_m;
    let (lo, hi) = TESTER_TENSION_N_PER_M;
    if (lo..=hi).contains(&per_width) {
        Ok(())
    } else {
        Err(f
            .err(ErrorKind::Implausible(format!(
                "{v_n} N over {width_m} m of width is {per_width:.4} N/m, outside the tester's range [{lo}, {hi}] N/m"
            )))
            .at_line(line)
            .field(field))
    }
}

/// Every row of a tension column inside the load cells' range.
fn tensions_in_range(
    f: &TextFile,
    v: &[f64],
    width_m: f64,
    column: &str,
) -> Result<(), IngestError> {
    for (k, &x) in v.iter().enumerate() {
        tension_in_range(f, x, width_m, f.row_line(k), column)?;
    }
    Ok(())
}

/// Speeds of a traction log against the set point and the tester's range.
fn check_speeds(
    f: &TextFile,
    setpoint: f64,
    columns: [(&str, &[f64]); 2],
) -> Result<(), IngestError> {
    let max = TESTER_MAX_SPEED_M_PER_S;
    let set_line = header_line(f, "speed_setpoint_m_per_s");
    for (name, v) in columns {
        let m = median(v);
        if (m - setpoint).abs() <= SPEED_TOLERANCE * setpoint {
            continue;
        }
        let ratio = m / setpoint;
        let both = format!(
            "median logged {name} = {m} m/s is {ratio:.3} times speed_setpoint_m_per_s = {setpoint} m/s (tolerance {} %)",
            SPEED_TOLERANCE * 100.0
        );
        return Err(if m > max {
            f.err(ErrorKind::Implausible(format!(
                "{both}; above the tester's {max} m/s: mm/s under a m/s header?"
            )))
            .at_line(f.row_line(0))
            .field(name)
        } else {
            f.err(ErrorKind::Implausible(format!(
                "{both}: the set point does not match the logged speed"
            )))
            .at_line(set_line)
            .field("speed_setpoint_m_per_s")
        });
    }
    if setpoint > max {
        return Err(f
            .err(ErrorKind::Implausible(format!(
                "{setpoint} m/s is above the tester's {max} m/s"
            )))
            .at_line(set_line)
            .field("speed_setpoint_m_per_s"));
    }
    Ok(())
}

pub fn read_traction(path: &Path) -> Result<TractionLog, IngestError> {
    parse_traction(path, &read_text(path)?)
}

/// A traction log from its text (`path` names it in errors).
pub fn parse_traction(path: &Path, text: &str) -> Result<TractionLog, IngestError> {
    let f = parse_csv(path, text)?;
    f.require_format("traction-log/1")?;
    let web_id = f.require("web_id")?.0.to_string();
    let roller_id = f.require("roller_id")?.0.to_string();
    let test_id = f.require("test_id")?.0.to_string();
    let prov = provenance(&f, true)?;
    let wrap = wrap_angle(&f)?;
    let width = f.require_in(
        "web_width_m",
        |v| v > 0.0 && v <= MAX_WEB_WIDTH_M,
        &format!("must lie in (0, {MAX_WEB_WIDTH_M}] m"),
    )?;
    let speed = f.require_in("speed_setpoint_m_per_s", |v| v > 0.0, "must be > 0")?;
    let te = f.require_in(
        "exit_tension_setpoint_N_per_m",
        |v| v > 0.0,
        "tension must be > 0",
    )?;
    let baro = barometric_pressure(&f)?;
    let thr = f.f64_or("slip_threshold", 3e-4)?;
    if !(thr > 0.0 && thr <= MAX_SLIP_THRESHOLD) {
        let line = f.get("slip_threshold").map_or(1, |(_, l)| l);
        return Err(f
            .err(ErrorKind::OutOfRange(format!(
                "{thr} (must lie in (0, {MAX_SLIP_THRESHOLD}]: a fraction, 0.0003 is 0.03 % slip)"
            )))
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
    // Plausibility against the set points and the tester's range.
    check_speeds(
        &f,
        speed,
        [
            ("web_speed_m_per_s", &cols[2]),
            ("roller_speed_m_per_s", &cols[3]),
        ],
    )?;
    tension_in_range(
        &f,
        te * width,
        width,
        header_line(&f, "exit_tension_setpoint_N_per_m"),
        "exit_tension_setpoint_N_per_m",
    )?;
    tensions_in_range(&f, &cols[5], width, "entry_tension_N")?;
    tensions_in_range(&f, &cols[6], width, "exit_tension_N")?;
    let exit_median = median(&cols[6]) / width;
    if (exit_median - te).abs() > EXIT_TENSION_TOLERANCE * te {
        return Err(f
            .err(ErrorKind::Implausible(format!(
                "median logged exit_tension_N / web_width_m = {exit_median:.4} N/m is {:.3} times exit_tension_setpoint_N_per_m = {te} N/m (tolerance {} %)",
                exit_median / te,
                EXIT_TENSION_TOLERANCE * 100.0
            )))
            .at_line(header_line(&f, "exit_tension_setpoint_N_per_m"))
            .field("exit_tension_setpoint_N_per_m"));
    }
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
    parse_friction(path, &read_text(path)?)
}

/// A friction log from its text.
pub fn parse_friction(path: &Path, text: &str) -> Result<FrictionLog, IngestError> {
    let f = parse_csv(path, text)?;
    f.require_format("friction-log/1")?;
    let web_id = f.require("web_id")?.0.to_string();
    let roller_id = f.require("roller_id")?.0.to_string();
    let strip_id = f.require("strip_id")?.0.to_string();
    let prov = provenance(&f, true)?;
    let wrap = wrap_angle(&f)?;
    let width = f.require_in(
        "strip_width_m",
        |v| v > 0.0 && v <= MAX_STRIP_WIDTH_M,
        &format!("must lie in (0, {MAX_STRIP_WIDTH_M}] m"),
    )?;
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
    tension_in_range(
        &f,
        low,
        width,
        header_line(&f, "low_side_tension_N"),
        "low_side_tension_N",
    )?;
    tensions_in_range(&f, &cols[1], width, "high_side_tension_N")?;
    if speed > TESTER_MAX_SPEED_M_PER_S {
        return Err(f
            .err(ErrorKind::Implausible(format!(
                "{speed} m/s is above the tester's {TESTER_MAX_SPEED_M_PER_S} m/s"
            )))
            .at_line(header_line(&f, "slip_speed_m_per_s"))
            .field("slip_speed_m_per_s"));
    }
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
    parse_compression(path, &read_text(path)?)
}

/// A stack-compression log from its text.
pub fn parse_compression(path: &Path, text: &str) -> Result<CompressionLog, IngestError> {
    let f = parse_csv(path, text)?;
    f.require_format("compression-log/1")?;
    let web_id = f.require("web_id")?.0.to_string();
    let stack_id = f.require("stack_id")?.0.to_string();
    let prov = provenance(&f, false)?;
    let plies = f.require_in(
        "plies",
        |v| v >= 1.0 && v.fract() == 0.0,
        "a whole number >= 1",
    )?;
    if plies > MAX_PLIES {
        return Err(f
            .err(ErrorKind::OutOfRange(format!(
                "{plies} (at most {MAX_PLIES} plies)"
            )))
            .at_line(header_line(&f, "plies"))
            .field("plies"));
    }
    let size = |key: &str| {
        f.require_in(
            key,
            |v| v > 0.0 && v <= MAX_SPECIMEN_MM,
            &format!("must lie in (0, {MAX_SPECIMEN_MM}] mm"),
        )
    };
    let len = size("specimen_length_mm")?;
    let wid = size("specimen_width_mm")?;
    let height = size("stack_height_mm")?;
    let compliance = f.f64_or("machine_compliance_um_per_N", 0.0)?;
    if !(0.0..=MAX_MACHINE_COMPLIANCE_UM_PER_N).contains(&compliance) {
        return Err(f
            .err(ErrorKind::OutOfRange(format!(
                "{compliance} (must lie in [0, {MAX_MACHINE_COMPLIANCE_UM_PER_N}] um/N)"
            )))
            .at_line(header_line(&f, "machine_compliance_um_per_N"))
            .field("machine_compliance_um_per_N"));
    }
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
                        found: f.cells_found(*line, cells),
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

/// A catalog read with its duplicated ids set aside.
#[derive(Debug, Clone, PartialEq)]
pub struct Catalog<T> {
    /// Rows whose id is unique, in file order.
    pub entries: Vec<T>,
    /// (id, error) per duplicated id, the error at its second row naming the first;
    /// both rows of such an id are left out of `entries`.
    pub duplicates: Vec<(String, IngestError)>,
}

impl<T> Catalog<T> {
    /// The whole catalog, or the first duplicate as an error.
    fn strict(self) -> Result<Vec<T>, IngestError> {
        match self.duplicates.into_iter().next() {
            Some((_, e)) => Err(e),
            None => Ok(self.entries),
        }
    }

    /// The error that dropped `id` as a duplicate, if it was.
    pub fn duplicate(&self, id: &str) -> Option<&IngestError> {
        self.duplicates
            .iter()
            .find(|(i, _)| i == id)
            .map(|(_, e)| e)
    }
}

/// Split rows (line, id, entry) into unique ones and one error per repeated id.
fn dedup<T>(f: &TextFile, field: &str, rows: Vec<(usize, String, T)>) -> Catalog<T> {
    let mut duplicates: Vec<(String, IngestError)> = Vec::new();
    for (k, (line, id, _)) in rows.iter().enumerate() {
        if duplicates.iter().any(|(i, _)| i == id) {
            continue;
        }
        if let Some((first, _, _)) = rows[..k].iter().find(|(_, i, _)| i == id) {
            let e = f
                .err(ErrorKind::DuplicateId(format!(
                    "{field} {} appears twice (lines {first} and {line}): neither row is used",
                    quote(id)
                )))
                .at_line(*line)
                .field(field);
            duplicates.push((id.clone(), e));
        }
    }
    let entries = rows
        .into_iter()
        .filter(|(_, id, _)| !duplicates.iter().any(|(i, _)| i == id))
        .map(|(_, _, t)| t)
        .collect();
    Catalog {
        entries,
        duplicates,
    }
}

pub fn read_webs(path: &Path) -> Result<Vec<WebEntry>, IngestError> {
    read_webs_catalog(path)?.strict()
}

pub fn read_webs_catalog(path: &Path) -> Result<Catalog<WebEntry>, IngestError> {
    parse_webs(path, &read_text(path)?)
}

/// `catalog/webs.csv` from its text.
pub fn parse_webs(path: &Path, text: &str) -> Result<Catalog<WebEntry>, IngestError> {
    let f = parse_csv(path, text)?;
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
    let rows = rows
        .into_iter()
        .map(|(line, c)| {
            let pos = |v: f64| v > 0.0;
            let permeability = match perm.map(|i| {
                f.rows
                    .iter()
                    .find(|r| r.0 == line)
                    .and_then(|r| r.1.get(i))
                    .map_or("", String::as_str)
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
            let w = WebEntry {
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
            };
            Ok((line, w.web_id.clone(), w))
        })
        .collect::<Result<Vec<_>, IngestError>>()?;
    Ok(dedup(&f, "web_id", rows))
}

pub fn read_rollers(path: &Path) -> Result<Vec<RollerEntry>, IngestError> {
    read_rollers_catalog(path)?.strict()
}

pub fn read_rollers_catalog(path: &Path) -> Result<Catalog<RollerEntry>, IngestError> {
    parse_rollers(path, &read_text(path)?)
}

/// `catalog/rollers.csv` from its text. The groove columns are optional (a catalog
/// without them lists nonvented rollers); on a row they are all given or all empty.
pub fn parse_rollers(path: &Path, text: &str) -> Result<Catalog<RollerEntry>, IngestError> {
    let f = parse_csv(path, text)?;
    let names = ["roller_id", "description", "radius_m", "length_m"];
    let groove_idx = GROOVE_COLUMNS.map(|c| f.columns.iter().position(|x| x == c));
    let rows = catalog_rows(&f, &names)?;
    let rows = rows
        .into_iter()
        .map(|(line, c)| {
            let r = RollerEntry {
                roller_id: c[0].to_string(),
                description: c[1].to_string(),
                radius_m: num(&f, line, names[2], c[2], |v| v > 0.0, "must be > 0")?,
                length_m: num(&f, line, names[3], c[3], |v| v > 0.0, "must be > 0")?,
                grooves: roller_grooves(&f, line, &groove_idx)?,
            };
            Ok((line, r.roller_id.clone(), r))
        })
        .collect::<Result<Vec<_>, IngestError>>()?;
    Ok(dedup(&f, "roller_id", rows))
}

/// The grooves of the roller on `line`: None when every groove cell is empty (or its
/// column absent), an error naming the first empty one when only some are given, and
/// the physics' verdict on the three values otherwise.
fn roller_grooves(
    f: &TextFile,
    line: usize,
    idx: &[Option<usize>; 3],
) -> Result<Option<Grooves>, IngestError> {
    let cells = f.rows.iter().find(|r| r.0 == line).map(|r| &r.1);
    let cell = |i: Option<usize>| {
        i.and_then(|i| cells.and_then(|c| c.get(i)))
            .map_or("", |s| s.trim())
    };
    let given: Vec<&str> = idx.iter().map(|&i| cell(i)).collect();
    if given.iter().all(|s| s.is_empty()) {
        return Ok(None);
    }
    if let Some(k) = given.iter().position(|s| s.is_empty()) {
        let present: Vec<&str> = (0..3)
            .filter(|&j| !given[j].is_empty())
            .map(|j| GROOVE_COLUMNS[j])
            .collect();
        return Err(f
            .err(ErrorKind::Invalid(format!(
                "empty while {} is given: a grooved roller needs all of {} (a nonvented one none)",
                present.join(" and "),
                GROOVE_COLUMNS.join(", ")
            )))
            .at_line(line)
            .field(GROOVE_COLUMNS[k]));
    }
    let mut v = [0.0; 3];
    for k in 0..3 {
        v[k] = num(f, line, GROOVE_COLUMNS[k], given[k], |_| true, "")?;
    }
    Grooves::try_new(v[0], v[1], v[2]).map(Some).map_err(|e| {
        f.err(ErrorKind::OutOfRange(format!("{} ({})", e.value, e.reason)))
            .at_line(line)
            .field(e.name)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEAD: &str = "roller_id,description,radius_m,length_m";

    fn parse(text: &str) -> Result<Catalog<RollerEntry>, IngestError> {
        parse_rollers(Path::new("catalog/rollers.csv"), text)
    }

    fn reject(text: &str) -> IngestError {
        parse(text).expect_err("a reject")
    }

    #[test]
    fn a_catalog_without_groove_columns_lists_nonvented_rollers() {
        let c = parse(&format!("{HEAD}\nr1,smooth,0.05,1.5\n")).unwrap();
        assert_eq!(c.entries[0].grooves, None);
    }

    #[test]
    fn groove_columns_give_the_grooves_and_empty_cells_a_smooth_roller() {
        let text = format!(
            "{HEAD},groove_pitch_m,groove_width_m,groove_depth_m\nr1,smooth,0.05,1.5,,,\nr2,grooved,0.05,1.5,0.004,0.001,0.0003\n"
        );
        let c = parse(&text).unwrap();
        assert_eq!(c.entries[0].grooves, None);
        let g = c.entries[1].grooves.expect("grooved");
        assert_eq!((g.pitch, g.width, g.depth), (0.004, 0.001, 0.0003));
        assert!((g.land_width() - 0.003).abs() < 1e-15);
    }

    #[test]
    fn a_row_with_some_groove_values_names_the_first_missing_one() {
        let text = format!(
            "{HEAD},groove_pitch_m,groove_width_m,groove_depth_m\nr1,a,0.05,1.5,0.004,,0.0003\n"
        );
        let e = reject(&text);
        assert_eq!(e.line, Some(2));
        assert_eq!(e.field.as_deref(), Some("groove_width_m"));
        assert!(
            e.to_string().contains("groove_pitch_m and groove_depth_m"),
            "{e}"
        );
        // A catalog with only one of the columns: the others count as empty.
        let e = reject(&format!("{HEAD},groove_depth_m\nr1,a,0.05,1.5,0.0003\n"));
        assert_eq!(e.field.as_deref(), Some("groove_pitch_m"));
    }

    #[test]
    fn bad_groove_geometry_is_a_reject_at_its_line_and_column() {
        let cols = format!("{HEAD},groove_pitch_m,groove_width_m,groove_depth_m");
        for (row, field, says) in [
            (
                "0.004,0.004,0.0003",
                "groove_width_m",
                "less than groove_pitch_m",
            ),
            (
                "0.004,0.005,0.0003",
                "groove_width_m",
                "less than groove_pitch_m",
            ),
            ("0.004,0.001,0", "groove_depth_m", "> 0"),
            ("0.004,0.001,-1e-4", "groove_depth_m", "> 0"),
            ("-0.004,0.001,1e-4", "groove_pitch_m", "> 0"),
        ] {
            let e = reject(&format!("{cols}\nr0,ok,0.05,1.5,,,\nr1,a,0.05,1.5,{row}\n"));
            assert_eq!(e.line, Some(3), "{row}");
            assert_eq!(e.field.as_deref(), Some(field), "{row}: {e}");
            assert!(e.to_string().contains(says), "{row}: {e}");
        }
        for bad in ["x", "inf"] {
            let e = reject(&format!("{cols}\nr1,a,0.05,1.5,0.004,{bad},1e-4\n"));
            assert_eq!(e.field.as_deref(), Some("groove_width_m"));
            assert!(matches!(e.kind, ErrorKind::BadNumber(_)), "{e}");
        }
    }
}
