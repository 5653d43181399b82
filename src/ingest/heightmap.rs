//! Height maps: the ISO 5436-2 (X3P) reader and the lab's ASCII export reader.
//!
//! X3P (ISO 5436-2:2012): a zip with `main.xml` (at the root or inside one top folder)
//! describing the axes, data types, matrix size and checksums, and the points either in
//! `bindata/data.bin` (little-endian, x fastest) or as `<Datum>` elements in the XML.
//! Supported: FeatureType SUR (and PRF as a one-row map); incremental x axis; y
//! incremental, or absolute in an XML data list when its values form a uniform grid;
//! z of type I (int16), L (int32) — both signed, as the standard defines them —,
//! F (float32) or D (float64), with z = offset + increment·raw; invalid points from
//! `valid.bin` (one bit per point, least significant bit first, 0 = invalid), from empty
//! `<Datum/>` and from non-finite values. Every MD5 the archive carries (main.xml in
//! md5checksum.hex, the point data, the valid-point mask) is verified; a mismatch
//! rejects the file. The point data is hashed and decoded chunk by chunk as it is
//! inflated (on a second thread for a large entry), never held whole. Rejected with the reason: point clouds (FeatureType PCL),
//! multi-layer matrices (SizeZ > 1), absolute axes in binary data, a zero, negative or
//! non-finite x or y increment, point data shorter or longer than the matrix needs, and
//! a map whose working set does not fit in the memory budget (checked before anything
//! that size is allocated; see `budget`).
//!
//! ASCII maps: the header as in the other text files, then one whitespace-separated row
//! per line (at most [`MAX_MAP_LINE_BYTES`] a line). The file's bytes are reserved from
//! the budget before it is read, the map's working set once its size is counted.

use std::fs::File;
use std::io::{Read, Seek};
use std::path::Path;

use md5::{Digest, Md5};
use rayon::prelude::*;

use super::budget::{map_working_set, MemoryBudget, Reservation};
use super::error::{ErrorKind, IngestError};
use super::text::{decode_utf8, line_column, parse_f64, TextFile};

/// Longest row line of an ASCII map (bytes): 65 536 heights of 16 characters.
pub const MAX_MAP_LINE_BYTES: usize = 1 << 20;

/// Largest main.xml read (bytes). Its parsed tree costs about
/// [`XML_BYTES_FACTOR`] times its size, reserved from the budget before parsing.
pub const MAX_XML_BYTES: u64 = 64 << 20;

/// Memory of a parsed main.xml per byte of it (roxmltree nodes of a `<DataList>`).
pub const XML_BYTES_FACTOR: u64 = 8;

/// A measured height map. Heights in metres relative to the instrument's datum; NaN
/// marks an invalid point. Row-major with x fastest: z[iy * nx + ix].
#[derive(Debug, Clone, PartialEq)]
pub struct HeightMap {
    pub nx: usize,
    pub ny: usize,
    /// Pixel size along x and y (m).
    pub dx: f64,
    pub dy: f64,
    pub z: Vec<f64>,
    /// Identification from the file itself (ASCII header, X3P Record2), if any.
    pub surface_id: Option<String>,
    pub location: Option<String>,
    pub sample: Option<String>,
    pub metadata: Vec<(String, String)>,
    /// Problems that do not invalidate the data (e.g. an MD5 mismatch).
    pub warnings: Vec<String>,
}

impl HeightMap {
    pub fn valid_count(&self) -> usize {
        self.z.iter().filter(|v| v.is_finite()).count()
    }
}

/// Largest matrix accepted (points); larger headers are rejected before allocation.
pub const MAX_POINTS: u64 = 1 << 28;

fn xerr(path: &Path, entry: &str, kind: ErrorKind) -> IngestError {
    IngestError::new(path, kind).entry(entry)
}

/// Child element by local name.
fn child<'a>(n: roxmltree::Node<'a, 'a>, name: &str) -> Option<roxmltree::Node<'a, 'a>> {
    n.children()
        .find(|c| c.is_element() && c.tag_name().name() == name)
}

fn text_of<'a>(n: Option<roxmltree::Node<'a, 'a>>) -> Option<&'a str> {
    n.and_then(|n| n.text())
        .map(str::trim)
        .filter(|s| !s.is_empty())
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum DataType {
    I16,
    I32,
    F32,
    F64,
}

impl DataType {
    fn size(self) -> usize {
        match self {
            DataType::I16 => 2,
            DataType::I32 | DataType::F32 => 4,
            DataType::F64 => 8,
        }
    }
}

#[derive(Debug, Clone)]
struct Axis {
    absolute: bool,
    data_type: Option<DataType>,
    increment: f64,
    offset: f64,
}

/// Read an X3P archive within the machine's default memory budget.
pub fn read_x3p(path: &Path) -> Result<HeightMap, IngestError> {
    let budget = MemoryBudget::machine_default();
    read_x3p_with(path, &budget).map(|(m, _)| m)
}

/// Read an X3P archive; the reservation holds the map's working set (for the roughness
/// reduction that follows) until it is dropped.
pub fn read_x3p_with<'b>(
    path: &Path,
    budget: &'b MemoryBudget,
) -> Result<(HeightMap, Reservation<'b>), IngestError> {
    let file =
        File::open(path).map_err(|e| IngestError::new(path, ErrorKind::Io(e.to_string())))?;
    read_x3p_from(path, file, budget)
}

/// The error of a refused reservation.
pub(crate) fn over_budget(path: &Path, what: String, o: super::budget::OverBudget) -> IngestError {
    IngestError::new(path, ErrorKind::over_budget(what, o.needed, o.budget))
}

/// Read an X3P archive from any seekable source (`path` names it in errors).
pub fn read_x3p_from<'b, R: Read + Seek>(
    path: &Path,
    source: R,
    budget: &'b MemoryBudget,
) -> Result<(HeightMap, Reservation<'b>), IngestError> {
    let mut zip = zip::ZipArchive::new(source)
        .map_err(|e| IngestError::new(path, ErrorKind::Archive(e.to_string())))?;
    let main = main_entry(&zip, path)?;
    let root = main.trim_end_matches("main.xml").to_string();
    let (xml, mut reservation) = read_main_xml(&mut zip, path, &main, &root, budget)?;
    let xml = xml.strip_prefix('\u{feff}').unwrap_or(&xml);
    let doc = roxmltree::Document::parse(xml).map_err(|e| {
        let pos = e.pos();
        xerr(path, &main, ErrorKind::Xml(e.to_string())).at_line(pos.row as usize)
    })?;
    let m = Main {
        path,
        entry: &main,
        doc: &doc,
    };
    let top = doc.root_element();
    let record1 = child(top, "Record1").ok_or_else(|| m.missing("Record1", top))?;
    let feature = feature_type(&m, record1)?;
    let axes = child(record1, "Axes").ok_or_else(|| m.missing("Axes", record1))?;
    let (cx, cy, cz) = (
        axis(&m, axes, "CX")?,
        axis(&m, axes, "CY")?,
        axis(&m, axes, "CZ")?,
    );
    if cx.absolute {
        return Err(m
            .err(ErrorKind::Unsupported(
                "absolute x axis (irregular sampling)".into(),
            ))
            .field("CX/AxisType"));
    }
    let mut warnings = Vec::new();
    if child(axes, "Rotation").is_some_and(|rot| !is_identity(rot)) {
        warnings.push("non-identity Rotation ignored".into());
    }
    let record3 = child(top, "Record3").ok_or_else(|| m.missing("Record3", top))?;
    let (sx, sy) = matrix_dimension(&m, record3)?;
    let raw_size = match child(record3, "DataLink") {
        Some(_) => cz.data_type.unwrap_or(DataType::F64).size() as u64,
        None => 0,
    };
    reservation
        .grow(map_working_set(sx, sy, raw_size))
        .map_err(|o| {
            over_budget(path, format!("height map {sx} x {sy}"), o)
                .entry(&main)
                .field("MatrixDimension")
        })?;
    let (z, dy) = if let Some(link) = child(record3, "DataLink") {
        let z = linked_points(&m, &mut zip, &root, link, &cy, &cz, sx * sy)?;
        (z, cy.increment)
    } else if let Some(list) = child(record3, "DataList") {
        listed_points(&m, list, &cy, &cz, sx, sy)?
    } else {
        return Err(m.missing("DataLink or DataList", record3));
    };
    Ok((
        HeightMap {
            nx: sx as usize,
            ny: sy as usize,
            dx: cx.increment,
            dy,
            z,
            surface_id: None,
            location: None,
            sample: None,
            metadata: x3p_metadata(top, feature),
            warnings,
        },
        reservation,
    ))
}

/// main.xml of the archive being read: where its errors point, and its document.
struct Main<'a> {
    path: &'a Path,
    /// The archive entry (main.xml at the root or in one top folder).
    entry: &'a str,
    doc: &'a roxmltree::Document<'a>,
}

impl Main<'_> {
    fn err(&self, kind: ErrorKind) -> IngestError {
        xerr(self.path, self.entry, kind)
    }

    fn line_of(&self, n: roxmltree::Node) -> usize {
        self.doc.text_pos_at(n.range().start).row as usize
    }

    fn missing(&self, what: &str, near: roxmltree::Node) -> IngestError {
        self.err(ErrorKind::Xml(format!("missing <{what}>")))
            .at_line(self.line_of(near))
            .field(what)
    }
}

/// The name of main.xml: at the root or in one top folder; macOS resource forks are
/// ignored.
fn main_entry<R: Read + Seek>(
    zip: &zip::ZipArchive<R>,
    path: &Path,
) -> Result<String, IngestError> {
    let names: Vec<String> = zip
        .file_names()
        .filter_map(|r| r.ok().map(|c| c.into_owned()))
        .collect();
    names
        .iter()
        .filter(|n| !n.starts_with("__MACOSX/"))
        .filter(|n| *n == "main.xml" || (n.ends_with("/main.xml") && n.matches('/').count() == 1))
        .min_by_key(|n| n.len())
        .cloned()
        .ok_or_else(|| {
            IngestError::new(
                path,
                ErrorKind::Archive("no main.xml in the archive".into()),
            )
        })
}

/// main.xml as text, checked against md5checksum.hex when the archive has one, with the
/// reservation of its parse.
fn read_main_xml<'b, R: Read + Seek>(
    zip: &mut zip::ZipArchive<R>,
    path: &Path,
    main: &str,
    root: &str,
    budget: &'b MemoryBudget,
) -> Result<(String, Reservation<'b>), IngestError> {
    let main_size = zip.by_name(main).map_or(0, |f| f.size());
    if main_size > MAX_XML_BYTES {
        return Err(xerr(
            path,
            main,
            ErrorKind::FileTooLarge {
                bytes: main_size,
                limit: MAX_XML_BYTES,
            },
        ));
    }
    let reservation = budget
        .reserve(main_size.saturating_mul(XML_BYTES_FACTOR + 1))
        .map_err(|o| over_budget(path, format!("main.xml of {main_size} bytes"), o))?;
    let xml_bytes = read_entry(zip, path, main, MAX_XML_BYTES)?;
    // md5checksum.hex covers main.xml.
    let sum_name = format!("{root}md5checksum.hex");
    if let Ok(sum) = read_entry(zip, path, &sum_name, 4096) {
        let expected = String::from_utf8_lossy(&sum)
            .split_whitespace()
            .next()
            .unwrap_or("")
            .to_ascii_lowercase();
        let got = hex(&Md5::digest(&xml_bytes));
        if !expected.is_empty() && expected != got {
            return Err(xerr(path, &sum_name, ErrorKind::checksum(expected, got)).field("main.xml"));
        }
    }
    let xml = String::from_utf8(xml_bytes).map_err(|e| {
        let (line, column) = line_column(&e.as_bytes()[..e.utf8_error().valid_up_to()]);
        xerr(path, main, ErrorKind::Encoding { column }).at_line(line)
    })?;
    Ok((xml, reservation))
}

/// Record1's FeatureType: a surface or a profile (SUR when absent).
fn feature_type<'a>(m: &Main, record1: roxmltree::Node<'a, 'a>) -> Result<&'a str, IngestError> {
    let feature = text_of(child(record1, "FeatureType")).unwrap_or("SUR");
    match feature {
        "SUR" | "PRF" => Ok(feature),
        "PCL" => Err(m
            .err(ErrorKind::Unsupported(
                "point cloud (FeatureType PCL)".into(),
            ))
            .field("FeatureType")),
        other => Err(m
            .err(ErrorKind::Unsupported(format!("FeatureType {other}")))
            .field("FeatureType")),
    }
}

/// Axis `name` (CX, CY or CZ) of Record1's Axes.
fn axis(m: &Main, axes: roxmltree::Node, name: &str) -> Result<Axis, IngestError> {
    let a = child(axes, name).ok_or_else(|| m.missing(name, axes))?;
    let num = |tag: &str, default: f64| -> Result<f64, IngestError> {
        match text_of(child(a, tag)) {
            None => Ok(default),
            Some(s) => parse_f64(s).ok_or_else(|| {
                m.err(ErrorKind::BadNumber(s.into()))
                    .at_line(m.line_of(a))
                    .field(&format!("{name}/{tag}"))
            }),
        }
    };
    let data_type = match text_of(child(a, "DataType")) {
        None => None,
        Some("I") => Some(DataType::I16),
        Some("L") => Some(DataType::I32),
        Some("F") => Some(DataType::F32),
        Some("D") => Some(DataType::F64),
        Some(other) => {
            return Err(m
                .err(ErrorKind::Unsupported(format!("data type {other:?}")))
                .at_line(m.line_of(a))
                .field(&format!("{name}/DataType")))
        }
    };
    let increment = num("Increment", 1.0)?;
    // A pixel size must be positive; z may have any non-zero scale.
    let bad_increment = if name == "CZ" {
        increment == 0.0
    } else {
        increment <= 0.0
    };
    if bad_increment {
        let what = if name == "CZ" {
            "must not be 0"
        } else {
            "pixel increment must be > 0"
        };
        return Err(m
            .err(ErrorKind::OutOfRange(format!("{increment} ({what})")))
            .at_line(m.line_of(child(a, "Increment").unwrap_or(a)))
            .field(&format!("{name}/Increment")));
    }
    Ok(Axis {
        absolute: text_of(child(a, "AxisType")) == Some("A"),
        data_type,
        increment,
        offset: num("Offset", 0.0)?,
    })
}

/// Whether a Rotation is the identity (a missing entry counts as the identity's).
fn is_identity(rot: roxmltree::Node) -> bool {
    let v = |t: &str| text_of(child(rot, t)).and_then(parse_f64);
    [
        ("r11", 1.0),
        ("r22", 1.0),
        ("r33", 1.0),
        ("r12", 0.0),
        ("r21", 0.0),
    ]
    .iter()
    .all(|(t, e)| v(t).is_none_or(|x| (x - e).abs() < 1e-9))
}

/// Record3's MatrixDimension (SizeX, SizeY): one layer of at most [`MAX_POINTS`].
fn matrix_dimension(m: &Main, record3: roxmltree::Node) -> Result<(u64, u64), IngestError> {
    let dim =
        child(record3, "MatrixDimension").ok_or_else(|| m.missing("MatrixDimension", record3))?;
    let size = |t: &str| -> Result<u64, IngestError> {
        let s = text_of(child(dim, t)).ok_or_else(|| m.missing(t, dim))?;
        s.parse::<u64>().map_err(|_| {
            m.err(ErrorKind::BadNumber(s.into()))
                .at_line(m.line_of(dim))
                .field(t)
        })
    };
    let (sx, sy, sz) = (size("SizeX")?, size("SizeY")?, size("SizeZ")?);
    if sz != 1 {
        return Err(m
            .err(ErrorKind::Unsupported(format!(
                "multi-layer matrix (SizeZ = {sz})"
            )))
            .field("SizeZ"));
    }
    sx.checked_mul(sy)
        .filter(|&p| p > 0 && p <= MAX_POINTS)
        .ok_or_else(|| {
            m.err(ErrorKind::OutOfRange(format!(
                "matrix {sx} x {sy} (at most {MAX_POINTS} points)"
            )))
            .field("MatrixDimension")
        })?;
    Ok((sx, sy))
}

/// The heights of binary point data (DataLink), NaN where valid.bin marks a point
/// invalid; every entry checked against its MD5 when main.xml gives one.
fn linked_points<R: Read + Seek>(
    m: &Main,
    zip: &mut zip::ZipArchive<R>,
    root: &str,
    link: roxmltree::Node,
    cy: &Axis,
    cz: &Axis,
    points: u64,
) -> Result<Vec<f64>, IngestError> {
    if cy.absolute {
        return Err(m
            .err(ErrorKind::Unsupported(
                "absolute y axis with binary point data".into(),
            ))
            .field("CY/AxisType"));
    }
    let data_name =
        text_of(child(link, "PointDataLink")).ok_or_else(|| m.missing("PointDataLink", link))?;
    let entry = format!("{root}{data_name}");
    let dt = cz.data_type.unwrap_or(DataType::F64);
    let expected = points * dt.size() as u64;
    let check = |got: &[u8], tag: &str, entry: &str| -> Result<(), IngestError> {
        if let Some(sum) = child(link, tag) {
            let declared = text_of(Some(sum)).unwrap_or("").to_ascii_lowercase();
            let got = hex(got);
            if got != declared {
                return Err(xerr(m.path, entry, ErrorKind::checksum(declared, got))
                    .at_line(m.line_of(sum))
                    .field(tag));
            }
        }
        Ok(())
    };
    // The points are hashed and decoded chunk by chunk as they are inflated.
    let mut md5 = Md5::new();
    let mut z: Vec<f64> = Vec::new();
    let scale = |raw: f64| cz.offset + cz.increment * raw;
    read_entry_streamed(zip, m.path, &entry, expected, |chunk| {
        md5.update(chunk);
        decode_into(chunk, dt, &mut z, scale);
    })?;
    check(&md5.finalize(), "MD5ChecksumPointData", &entry)?;
    if let Some(valid_name) = text_of(child(link, "ValidPointsLink")) {
        let ventry = format!("{root}{valid_name}");
        let vbytes = read_entry_exact(zip, m.path, &ventry, points.div_ceil(8))?;
        check(&Md5::digest(&vbytes), "MD5ChecksumValidPoints", &ventry)?;
        z.par_chunks_mut(8)
            .zip(vbytes.par_iter())
            .for_each(|(eight, &bits)| {
                for (k, zi) in eight.iter_mut().enumerate() {
                    if bits >> k & 1 == 0 {
                        *zi = f64::NAN;
                    }
                }
            });
    }
    Ok(z)
}

/// The heights of a DataList (an empty Datum is an invalid point) and the row spacing:
/// CY's increment, or that of its absolute values when they form a uniform grid.
fn listed_points(
    m: &Main,
    list: roxmltree::Node,
    cy: &Axis,
    cz: &Axis,
    sx: u64,
    sy: u64,
) -> Result<(Vec<f64>, f64), IngestError> {
    let n = (sx * sy) as usize;
    let mut z = Vec::new();
    let mut ys: Vec<Option<f64>> = Vec::new();
    for d in list
        .children()
        .filter(|c| c.is_element() && c.tag_name().name() == "Datum")
    {
        let t = d.text().map(str::trim).unwrap_or("");
        if t.is_empty() {
            z.push(f64::NAN);
            ys.push(None);
            continue;
        }
        let parts: Vec<&str> = t.split(';').map(str::trim).collect();
        let bad = |s: &str| {
            m.err(ErrorKind::BadNumber(s.into()))
                .at_line(m.line_of(d))
                .field("Datum")
        };
        let zraw = parse_f64(parts[parts.len() - 1]).ok_or_else(|| bad(t))?;
        let v = cz.offset + cz.increment * zraw;
        z.push(if v.is_finite() { v } else { f64::NAN });
        if cy.absolute {
            if parts.len() != 2 {
                return Err(bad(t));
            }
            let yraw = parse_f64(parts[0]).ok_or_else(|| bad(t))?;
            ys.push(Some(cy.offset + cy.increment * yraw));
        } else if parts.len() != 1 {
            return Err(bad(t));
        }
    }
    if z.len() != n {
        return Err(m
            .err(ErrorKind::Invalid(format!(
                "DataList holds {} points, MatrixDimension {n}",
                z.len()
            )))
            .at_line(m.line_of(list))
            .field("DataList"));
    }
    let dy = if cy.absolute {
        uniform_row_spacing(&ys, sx as usize, sy as usize).ok_or_else(|| {
            m.err(ErrorKind::Unsupported(
                "absolute y axis whose values are not a uniform grid".into(),
            ))
            .field("CY")
        })?
    } else {
        cy.increment
    };
    Ok((z, dy))
}

/// The map's metadata: the format, the feature type, Record2's date and instrument.
fn x3p_metadata(top: roxmltree::Node, feature: &str) -> Vec<(String, String)> {
    let mut metadata = vec![
        ("format".to_string(), "x3p".to_string()),
        ("feature_type".to_string(), feature.to_string()),
    ];
    if let Some(r2) = child(top, "Record2") {
        if let Some(d) = text_of(child(r2, "Date")) {
            metadata.push(("date".into(), d.into()));
        }
        if let Some(inst) = child(r2, "Instrument") {
            for t in ["Manufacturer", "Model", "Serial"] {
                if let Some(v) = text_of(child(inst, t)) {
                    metadata.push((format!("instrument_{}", t.to_ascii_lowercase()), v.into()));
                }
            }
        }
    }
    metadata
}

/// Spacing of absolute y values that are constant along rows and uniform across rows.
fn uniform_row_spacing(ys: &[Option<f64>], nx: usize, ny: usize) -> Option<f64> {
    let row_y: Vec<f64> = (0..ny)
        .map(|r| ys[r * nx..(r + 1) * nx].iter().flatten().copied().next())
        .collect::<Option<Vec<f64>>>()?;
    for r in 0..ny {
        if ys[r * nx..(r + 1) * nx]
            .iter()
            .flatten()
            .any(|y| (y - row_y[r]).abs() > 1e-12 * y.abs().max(1.0))
        {
            return None;
        }
    }
    if ny < 2 {
        return Some(1.0);
    }
    let d = row_y[1] - row_y[0];
    let uniform = row_y
        .windows(2)
        .all(|w| ((w[1] - w[0]) - d).abs() <= 1e-9 * d.abs());
    (uniform && d > 0.0).then_some(d)
}

/// Decode whole points of `bytes` onto `z`: z = scale(raw), NaN where not finite.
fn decode_into(bytes: &[u8], dt: DataType, z: &mut Vec<f64>, scale: impl Fn(f64) -> f64) {
    let finite = |v: f64| if v.is_finite() { v } else { f64::NAN };
    match dt {
        DataType::I16 => z.extend(
            bytes
                .as_chunks::<2>()
                .0
                .iter()
                .map(|b| finite(scale(i16::from_le_bytes(*b) as f64))),
        ),
        DataType::I32 => z.extend(
            bytes
                .as_chunks::<4>()
                .0
                .iter()
                .map(|b| finite(scale(i32::from_le_bytes(*b) as f64))),
        ),
        DataType::F32 => z.extend(
            bytes
                .as_chunks::<4>()
                .0
                .iter()
                .map(|b| finite(scale(f32::from_le_bytes(*b) as f64))),
        ),
        DataType::F64 => z.extend(
            bytes
                .as_chunks::<8>()
                .0
                .iter()
                .map(|b| finite(scale(f64::from_le_bytes(*b)))),
        ),
    }
}

fn hex(d: &[u8]) -> String {
    d.iter().map(|b| format!("{b:02x}")).collect()
}

/// Read a whole (small) entry, at most `limit` bytes.
fn read_entry<R: Read + Seek>(
    zip: &mut zip::ZipArchive<R>,
    path: &Path,
    name: &str,
    limit: u64,
) -> Result<Vec<u8>, IngestError> {
    let f = zip
        .by_name(name)
        .map_err(|e| xerr(path, name, ErrorKind::Archive(e.to_string())))?;
    let mut buf = Vec::new();
    f.take(limit)
        .read_to_end(&mut buf)
        .map_err(|e| xerr(path, name, ErrorKind::Archive(e.to_string())))?;
    Ok(buf)
}

/// Read exactly `expected` bytes of an entry: fewer is truncation, more is extra data
/// (named with its length). The buffer grows only with what the archive really
/// delivers, so a header claiming a huge matrix allocates nothing big.
fn read_entry_exact<R: Read + Seek>(
    zip: &mut zip::ZipArchive<R>,
    path: &Path,
    name: &str,
    expected: u64,
) -> Result<Vec<u8>, IngestError> {
    let mut buf = Vec::with_capacity(expected.min(1 << 24) as usize);
    read_entry_streamed(zip, path, name, expected, |chunk| {
        buf.extend_from_slice(chunk)
    })?;
    Ok(buf)
}

/// Bytes of an entry inflated at a time by [`read_entry_streamed`].
const STREAM_CHUNK: usize = 1 << 20;

/// [`read_entry_exact`] with the bytes handed to `consume` chunk by chunk as they are
/// inflated instead of kept (on a second thread while the next chunk is inflated, for
/// an entry of more than two chunks).
fn read_entry_streamed<R: Read + Seek>(
    zip: &mut zip::ZipArchive<R>,
    path: &Path,
    name: &str,
    expected: u64,
    consume: impl FnMut(&[u8]) + Send,
) -> Result<(), IngestError> {
    let mut f = zip
        .by_name(name)
        .map_err(|e| xerr(path, name, ErrorKind::Archive(e.to_string())))?;
    let declared = f.size();
    if declared < expected {
        return Err(xerr(
            path,
            name,
            ErrorKind::Truncated {
                expected,
                found: declared,
            },
        ));
    }
    if declared > expected {
        return Err(xerr(
            path,
            name,
            ErrorKind::ExtraData {
                expected,
                found: declared,
            },
        ));
    }
    let found = stream(&mut f, expected, consume)
        .map_err(|e| xerr(path, name, ErrorKind::Archive(e.to_string())))?;
    if found < expected {
        return Err(xerr(path, name, ErrorKind::Truncated { expected, found }));
    }
    // The size in the zip directory may lie: look for one byte more.
    let mut one = [0u8; 1];
    if f.read(&mut one).map_or(0, |k| k) > 0 {
        return Err(xerr(
            path,
            name,
            ErrorKind::ExtraData {
                expected,
                found: expected + 1,
            },
        ));
    }
    Ok(())
}

/// Read at most `expected` bytes of `f` in chunks of [`STREAM_CHUNK`] handed to
/// `consume` in order; returns how many bytes there were. With more than two chunks
/// the chunks are consumed on a second thread while the next one is read.
fn stream(
    f: &mut impl Read,
    expected: u64,
    mut consume: impl FnMut(&[u8]) + Send,
) -> std::io::Result<u64> {
    let next = |f: &mut dyn Read, buf: &mut Vec<u8>, done: u64| {
        buf.clear();
        f.take((expected - done).min(STREAM_CHUNK as u64))
            .read_to_end(buf)
    };
    let mut done = 0u64;
    if expected <= 2 * STREAM_CHUNK as u64 {
        let mut buf = Vec::new();
        while done < expected {
            let k = next(f, &mut buf, done)?;
            if k == 0 {
                break;
            }
            consume(&buf);
            done += k as u64;
        }
        return Ok(done);
    }
    std::thread::scope(|scope| {
        let (full, filled) = std::sync::mpsc::sync_channel::<Vec<u8>>(2);
        let (give_back, empty) = std::sync::mpsc::channel::<Vec<u8>>();
        scope.spawn(move || {
            for buf in filled {
                consume(&buf);
                // The reader may have stopped already; the buffer is then dropped.
                let _ = give_back.send(buf);
            }
        });
        while done < expected {
            let mut buf = empty.try_recv().unwrap_or_default();
            let k = next(f, &mut buf, done)?;
            if k == 0 || full.send(buf).is_err() {
                break;
            }
            done += k as u64;
        }
        Ok(done)
    })
}

/// Read the lab's ASCII height-map export (`format = heightmap-ascii/1`) within the
/// machine's default memory budget.
pub fn read_ascii(path: &Path) -> Result<HeightMap, IngestError> {
    let budget = MemoryBudget::machine_default();
    read_ascii_with(path, &budget).map(|(m, _)| m)
}

/// Read an ASCII map; the reservation holds its working set until dropped.
pub fn read_ascii_with<'b>(
    path: &Path,
    budget: &'b MemoryBudget,
) -> Result<(HeightMap, Reservation<'b>), IngestError> {
    let io = |e: std::io::Error| IngestError::new(path, ErrorKind::Io(e.to_string()));
    let mut file = File::open(path).map_err(io)?;
    let len = file.metadata().map_err(io)?.len();
    let mut reservation = budget
        .reserve(len)
        .map_err(|o| over_budget(path, format!("ASCII map file of {len} bytes"), o))?;
    let mut bytes = Vec::with_capacity(len as usize);
    (&mut file).take(len).read_to_end(&mut bytes).map_err(io)?;
    let text = decode_utf8(path, bytes)?;
    let m = parse_ascii(path, &text, |nx, ny| {
        reservation
            .grow(map_working_set(nx as u64, ny as u64, 0))
            .map_err(|o| over_budget(path, format!("height map {nx} x {ny}"), o))
    })?;
    Ok((m, reservation))
}

/// Parse an ASCII map from its text; `admit(nx, ny)` is asked once the size is counted
/// and before the heights are allocated.
pub fn parse_ascii(
    path: &Path,
    text: &str,
    mut admit: impl FnMut(usize, usize) -> Result<(), IngestError>,
) -> Result<HeightMap, IngestError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    // The header: every line before the first data line.
    let mut data_start = text.len();
    let mut offset = 0;
    let mut first_data_line = 1;
    for (k, raw) in text.split_inclusive('\n').enumerate() {
        let t = raw.trim();
        if !t.is_empty() && !t.starts_with('#') {
            data_start = offset;
            first_data_line = k + 1;
            break;
        }
        offset += raw.len();
    }
    let f = TextFile::parse(path, &text[..data_start], None)?;
    f.require_format("heightmap-ascii/1")?;
    let surface = f.require("surface_id")?.0.to_string();
    let location = f.require("location")?.0.to_string();
    let sample = f.require("sample")?.0.to_string();
    let px = f.require_in("pixel_size_x_um", |v| v > 0.0, "must be > 0")?;
    let py = f.require_in("pixel_size_y_um", |v| v > 0.0, "must be > 0")?;
    let (unit, uline) = f.require("z_unit")?;
    let scale = match unit {
        "nm" => 1e-9,
        "um" | "µm" => 1e-6,
        "m" => 1.0,
        other => {
            return Err(f
                .err(ErrorKind::OutOfRange(format!(
                    "{} (nm, um or m)",
                    super::error::quote(other)
                )))
                .at_line(uline)
                .field("z_unit"))
        }
    };
    // Pass 1: the size, without allocating per cell.
    let rows = || {
        text[data_start..]
            .split('\n')
            .enumerate()
            .map(move |(k, raw)| (first_data_line + k, raw))
            .filter(|(_, raw)| {
                let t = raw.trim();
                !t.is_empty() && !t.starts_with('#')
            })
    };
    let (mut nx, mut ny) = (0usize, 0usize);
    for (line, raw) in rows() {
        if raw.len() > MAX_MAP_LINE_BYTES {
            return Err(f
                .err(ErrorKind::LineTooLong {
                    bytes: raw.len(),
                    limit: MAX_MAP_LINE_BYTES,
                })
                .at_line(line));
        }
        let cells = raw.split_whitespace().count();
        if ny == 0 {
            nx = cells;
        } else if cells != nx {
            return Err(f
                .err(ErrorKind::Ragged {
                    expected: nx,
                    found: cells,
                })
                .at_line(line));
        }
        ny += 1;
    }
    if ny == 0 {
        return Err(f.err(ErrorKind::EmptyData));
    }
    if (nx as u64).saturating_mul(ny as u64) > MAX_POINTS {
        return Err(f
            .err(ErrorKind::OutOfRange(format!(
                "map {nx} x {ny} (at most {MAX_POINTS} points)"
            )))
            .at_line(first_data_line));
    }
    admit(nx, ny)?;
    // Pass 2: the heights.
    let mut z = Vec::with_capacity(nx * ny);
    for (line, raw) in rows() {
        for c in raw.split_whitespace() {
            if c.eq_ignore_ascii_case("nan") {
                z.push(f64::NAN);
            } else {
                let v = parse_f64(c)
                    .ok_or_else(|| f.err(ErrorKind::BadNumber(c.to_string())).at_line(line))?;
                z.push(v * scale);
            }
        }
    }
    Ok(HeightMap {
        nx,
        ny,
        dx: px * 1e-6,
        dy: py * 1e-6,
        z,
        surface_id: Some(surface),
        location: Some(location),
        sample: Some(sample),
        metadata: f.metadata(),
        warnings: Vec::new(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streamed_chunks_arrive_whole_and_in_order_on_either_path() {
        let bytes: Vec<u8> = (0..(5 * STREAM_CHUNK + 12_345) as u64)
            .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
            .collect();
        for expected in [
            1000,
            2 * STREAM_CHUNK as u64,
            2 * STREAM_CHUNK as u64 + 1,
            bytes.len() as u64,
        ] {
            let mut got = Vec::new();
            let mut chunks = 0;
            let n = stream(&mut &bytes[..], expected, |c| {
                got.extend_from_slice(c);
                chunks += 1;
            })
            .unwrap();
            assert_eq!(n, expected);
            assert_eq!(got, bytes[..expected as usize]);
            assert_eq!(chunks, expected.div_ceil(STREAM_CHUNK as u64));
        }
        // A source shorter than expected: what there was, and its count.
        let mut got = Vec::new();
        let n = stream(&mut &bytes[..], bytes.len() as u64 + 99, |c| {
            got.extend_from_slice(c)
        })
        .unwrap();
        assert_eq!((n, &got[..]), (bytes.len() as u64, &bytes[..]));
    }
}
