//! `webtraction ingest`: read every file of a dataset, reduce it to measurements, and
//! write the measurement tables. One bad file is recorded in `rejects` and skipped;
//! inputs are only read.
//!
//! Cross-file rules: every log's `web_id` (and `roller_id`) must be in the catalog —
//! the reject says whether the id is absent, listed twice, or the catalog itself is
//! missing or rejected; the key of a traction test is (`web_id`, `test_id`): a `test_id`
//! used by two traction logs of one web rejects both (neither is kept: nothing tells which
//! is right), the same `test_id` in two webs is two tests. A height map's surface (its
//! folder under `roughness/`) must be a web or a roller of the catalogs, and the
//! `surface_id`, `location` and `sample` its header names must be its folders' and file
//! name's. Height maps are admitted against a shared [`MemoryBudget`] held from reading to
//! the end of their reduction.

use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use sha2::{Digest, Sha256};

use super::dataset::{relative, scan, FileRole};
use crate::ingest::error::quote;
use crate::ingest::logs::{read_rollers_catalog, read_webs_catalog, Catalog};
use crate::ingest::{
    read_ascii_with, read_compression, read_friction, read_traction, read_x3p_with, ErrorKind,
    HeightMap, IngestError, MemoryBudget, RollerEntry, WebEntry,
};
use crate::measure::reduce::TractionPoint;
use crate::measure::{
    bounded, fit_compliance, friction_strip, summarize_roughness, traction_row, FrictionStrip,
    Measurements, Reject, RoughnessSample, Severity, TractionRow,
};
use crate::output::parquet::{write_atomic, OutputError, Table};
use crate::output::provenance::Provenance;
use crate::stats::roughness::{roughness_owned, FeatureOptions};

/// SHA-256 of a file, streamed (a large map is never held in memory for it).
pub(crate) fn sha256_file(path: &Path) -> Option<String> {
    let mut f = std::fs::File::open(path).ok()?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    loop {
        let k = f.read(&mut buf).ok()?;
        if k == 0 {
            break;
        }
        h.update(&buf[..k]);
    }
    Some(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

/// A catalog as the logs see it.
#[derive(Debug, Clone)]
enum CatalogState<T> {
    Missing,
    /// Rejected as a whole: where and why, for the messages of the logs that need it.
    Rejected(String),
    Read(Catalog<T>),
}

/// Both catalogs, for looking up the ids of the logs.
#[derive(Debug, Clone)]
struct Catalogs {
    webs: CatalogState<WebEntry>,
    rollers: CatalogState<RollerEntry>,
}

fn located(e: &IngestError) -> String {
    let mut s = String::new();
    if let Some(l) = e.line {
        s.push_str(&format!("line {l}: "));
    }
    if let Some(f) = &e.field {
        s.push_str(&format!("{f}: "));
    }
    s.push_str(&e.kind.to_string());
    s
}

/// Look `id` up in a catalog; the error names the log's header line and field and says
/// why the id is unknown.
fn lookup<'a, T>(
    state: &'a CatalogState<T>,
    file: &str,
    id_of: impl Fn(&T) -> &str,
    path: &Path,
    field: &str,
    id: &str,
    line: Option<usize>,
) -> Result<&'a T, IngestError> {
    let why = match state {
        CatalogState::Missing => format!("{file} is missing, so no {field} can be looked up"),
        CatalogState::Rejected(r) => {
            format!("{file} was rejected ({r}), so its ids cannot be looked up")
        }
        CatalogState::Read(c) => {
            if let Some(t) = c.entries.iter().find(|t| id_of(t) == id) {
                return Ok(t);
            }
            match c.duplicate(id) {
                Some(e) => format!("{file}: {}", e.kind),
                None => format!("not in {file}"),
            }
        }
    };
    let e = IngestError::new(
        path,
        ErrorKind::NotInCatalog(format!("{field} {}: {why}", quote(id))),
    )
    .field(field);
    Err(match line {
        Some(l) => e.at_line(l),
        None => e,
    })
}

impl Catalogs {
    /// Whether `id` is a web or a roller of the catalogs (None: a catalog is missing or
    /// rejected, which is reported on its own). An id listed twice counts as listed.
    fn surface_listed(&self, id: &str) -> Option<bool> {
        let (CatalogState::Read(w), CatalogState::Read(r)) = (&self.webs, &self.rollers) else {
            return None;
        };
        Some(
            w.entries.iter().any(|e| e.web_id == id)
                || r.entries.iter().any(|e| e.roller_id == id)
                || w.duplicate(id).is_some()
                || r.duplicate(id).is_some(),
        )
    }

    fn web(&self, path: &Path, id: &str, line: Option<usize>) -> Result<&WebEntry, IngestError> {
        lookup(
            &self.webs,
            "catalog/webs.csv",
            |w: &WebEntry| w.web_id.as_str(),
            path,
            "web_id",
            id,
            line,
        )
    }

    fn roller(
        &self,
        path: &Path,
        id: &str,
        line: Option<usize>,
    ) -> Result<&RollerEntry, IngestError> {
        lookup(
            &self.rollers,
            "catalog/rollers.csv",
            |r: &RollerEntry| r.roller_id.as_str(),
            path,
            "roller_id",
            id,
            line,
        )
    }
}

enum Parsed {
    Map(Box<RoughnessSample>, Vec<String>),
    Compression(crate::ingest::CompressionLog),
    Friction(FrictionStrip),
    Traction(Box<TractionRow>),
}

fn mismatch(path: &Path, field: &str, found: &str, folder: &str) -> IngestError {
    IngestError::new(
        path,
        ErrorKind::Invalid(format!("{found:?} does not match its folder {folder:?}")),
    )
    .field(field)
}

/// Why a traction log gave no traction limit at all, from its ramps' problems.
fn no_limit_reason(point: &TractionPoint) -> (String, Option<usize>, Option<&'static str>) {
    let n = point.problems.len();
    let torque: Vec<f64> = point
        .problems
        .iter()
        .filter_map(|p| p.torque_ratio)
        .collect();
    let line = point.problems.first().map(|p| p.line);
    if n > 0 && torque.len() == n {
        let mut r = torque.clone();
        r.sort_by(f64::total_cmp);
        let med = r[r.len() / 2];
        let hint = if (med - 2.0).abs() < 0.1 {
            ": the torque looks doubled"
        } else if (med - 0.5).abs() < 0.05 {
            ": the torque looks halved"
        } else {
            ""
        };
        (
            format!(
                "no ramp gave a traction limit: all {n} ramps fail the torque check, logged torque = {med:.3} x (Te - Ti) R at the slip onsets (tolerance {} %){hint}",
                crate::measure::reduce::TORQUE_TOLERANCE * 100.0
            ),
            line,
            Some("roller_torque_N_m"),
        )
    } else if torque.is_empty() {
        (
            format!("no ramp gave a traction limit: none of {n} ramps reaches the slip threshold"),
            line,
            Some("roller_speed_m_per_s"),
        )
    } else {
        (
            format!(
                "no ramp gave a traction limit: {} of {n} ramps fail the torque check, {} never reach the slip threshold",
                torque.len(),
                n - torque.len()
            ),
            line,
            None,
        )
    }
}

fn parse_one(
    path: &Path,
    role: &FileRole,
    catalogs: &Catalogs,
    opts: &FeatureOptions,
    budget: &MemoryBudget,
) -> Result<Parsed, IngestError> {
    match role {
        FileRole::HeightMap {
            surface_id,
            location,
            sample,
        } => {
            if catalogs.surface_listed(surface_id) == Some(false) {
                return Err(IngestError::new(
                    path,
                    ErrorKind::NotInCatalog(format!(
                        "surface_id {} (its folder roughness/{surface_id}/) is neither a web_id of catalog/webs.csv nor a roller_id of catalog/rollers.csv: the map is not used",
                        quote(surface_id)
                    )),
                )
                .field("surface_id"));
            }
            // The reservation is held until the reduction is done.
            let (map, _reservation): (HeightMap, _) =
                if path.extension().is_some_and(|e| e == "x3p") {
                    read_x3p_with(path, budget)?
                } else {
                    read_ascii_with(path, budget)?
                };
            for (field, found, expected, what) in [
                ("surface_id", &map.surface_id, surface_id, "its folder"),
                ("location", &map.location, location, "its folder"),
                ("sample", &map.sample, sample, "its file name"),
            ] {
                if let Some(s) = found {
                    if s != expected {
                        return Err(IngestError::new(
                            path,
                            ErrorKind::Invalid(format!(
                                "{} does not match {what} {expected:?}: the map is not used",
                                quote(s)
                            )),
                        )
                        .field(field));
                    }
                }
            }
            let (nx, ny, dx, dy) = (map.nx, map.ny, map.dx, map.dy);
            let warnings = map.warnings;
            let r = roughness_owned(nx, ny, dx, dy, map.z, opts).ok_or_else(|| {
                IngestError::new(
                    path,
                    ErrorKind::Invalid("fewer than three valid points".into()),
                )
            })?;
            Ok(Parsed::Map(
                Box::new(RoughnessSample {
                    file: String::new(),
                    surface_id: surface_id.clone(),
                    location: location.clone(),
                    sample: sample.clone(),
                    nx,
                    ny,
                    dx,
                    dy,
                    r,
                }),
                warnings,
            ))
        }
        FileRole::Compression { web_id } => {
            let log = read_compression(path)?;
            if &log.web_id != web_id {
                return Err(mismatch(path, "web_id", &log.web_id, web_id));
            }
            catalogs.web(path, &log.web_id, log.provenance.line_of("web_id"))?;
            Ok(Parsed::Compression(log))
        }
        FileRole::Friction { web_id } => {
            let log = read_friction(path)?;
            if &log.web_id != web_id {
                return Err(mismatch(path, "web_id", &log.web_id, web_id));
            }
            let lines = &log.provenance;
            catalogs.web(path, &log.web_id, lines.line_of("web_id"))?;
            catalogs.roller(path, &log.roller_id, lines.line_of("roller_id"))?;
            let strip = friction_strip(&log, String::new())
                .ok_or_else(|| IngestError::new(path, ErrorKind::EmptyData))?;
            Ok(Parsed::Friction(strip))
        }
        FileRole::Traction { web_id } => {
            let log = read_traction(path)?;
            if &log.web_id != web_id {
                return Err(mismatch(path, "web_id", &log.web_id, web_id));
            }
            let lines = &log.provenance;
            let web = catalogs.web(path, &log.web_id, lines.line_of("web_id"))?;
            let roller = catalogs.roller(path, &log.roller_id, lines.line_of("roller_id"))?;
            let row = traction_row(&log, web, roller, String::new());
            if row.point.mu_d.is_none() {
                let (reason, line, field) = no_limit_reason(&row.point);
                let mut e = IngestError::new(path, ErrorKind::Invalid(reason));
                e.line = line;
                e.field = field.map(str::to_string);
                return Err(e);
            }
            Ok(Parsed::Traction(Box::new(row)))
        }
        FileRole::WebCatalog
        | FileRole::RollerCatalog
        | FileRole::Unexpected
        | FileRole::NotRegular(_)
        | FileRole::Unreadable(_) => Err(IngestError::new(
            path,
            ErrorKind::Invalid("not a measurement file".into()),
        )),
    }
}

/// Read a catalog into its state, recording its rejects.
fn read_catalog<T>(
    root: &Path,
    p: &Path,
    read: impl Fn(&Path) -> Result<Catalog<T>, IngestError>,
    rejects: &mut Vec<Reject>,
) -> CatalogState<T> {
    match read(p) {
        Ok(c) => {
            for (_, e) in &c.duplicates {
                rejects.push(reject(root, e));
            }
            CatalogState::Read(c)
        }
        Err(e) => {
            rejects.push(reject(root, &e));
            CatalogState::Rejected(bounded(located(&e)))
        }
    }
}

/// Read and reduce a dataset within the machine's default memory budget.
pub fn measure(root: &Path, opts: &FeatureOptions) -> std::io::Result<Measurements> {
    measure_files(root, scan(root)?, opts, &MemoryBudget::machine_default())
}

/// The rows of traction points whose (web_id, test_id) no other file uses; a pair in
/// two files rejects both, neither is kept.
fn unique_test_ids(traction: Vec<TractionRow>, rejects: &mut Vec<Reject>) -> Vec<TractionRow> {
    let key = |t: &TractionRow| (t.web_id.clone(), t.test_id.clone());
    let mut by_test: BTreeMap<(String, String), Vec<String>> = BTreeMap::new();
    for t in &traction {
        by_test.entry(key(t)).or_default().push(t.file.clone());
    }
    for t in &traction {
        let others: Vec<&str> = by_test[&key(t)]
            .iter()
            .map(String::as_str)
            .filter(|f| *f != t.file)
            .collect();
        if !others.is_empty() {
            rejects.push(Reject {
                file: t.file.clone(),
                line: Some(t.test_id_line),
                entry: None,
                field: Some("test_id".into()),
                reason: bounded(format!(
                    "test_id {} is also used by {} (the same web {}): neither file is used",
                    quote(&t.test_id),
                    others.join(", "),
                    quote(&t.web_id)
                )),
                severity: Severity::Error,
            });
        }
    }
    traction
        .into_iter()
        .filter(|t| by_test[&key(t)].len() == 1)
        .collect()
}

/// The catalogs among `files` (their entries and rejects into `m`), and the rejects of
/// the files no reader opens: outside the layout, not regular, unreadable.
fn read_catalogs(root: &Path, files: &[(PathBuf, FileRole)], m: &mut Measurements) -> Catalogs {
    let mut catalogs = Catalogs {
        webs: CatalogState::Missing,
        rollers: CatalogState::Missing,
    };
    let whole = |p: &Path, reason: String| Reject::error(relative(root, p), None, reason);
    for (p, role) in files {
        match role {
            FileRole::WebCatalog => {
                catalogs.webs = read_catalog(root, p, read_webs_catalog, &mut m.rejects);
                if let CatalogState::Read(c) = &catalogs.webs {
                    m.webs = c.entries.clone();
                }
            }
            FileRole::RollerCatalog => {
                catalogs.rollers = read_catalog(root, p, read_rollers_catalog, &mut m.rejects);
                if let CatalogState::Read(c) = &catalogs.rollers {
                    m.rollers = c.entries.clone();
                }
            }
            FileRole::Unexpected => m
                .rejects
                .push(whole(p, "not part of the dataset layout (skipped)".into())),
            FileRole::NotRegular(kind) => m.rejects.push(reject(
                root,
                &IngestError::new(p, ErrorKind::NotRegular(kind.clone())),
            )),
            FileRole::Unreadable(why) => m.rejects.push(whole(p, bounded(why.clone()))),
            _ => {}
        }
    }
    catalogs
}

/// Read and reduce the given files of the dataset at `root` (from [`scan`], possibly a
/// subset: an incremental run reads only what changed, the catalogs and the rollers);
/// height maps share `budget` across the workers.
pub fn measure_files(
    root: &Path,
    files: Vec<(PathBuf, FileRole)>,
    opts: &FeatureOptions,
    budget: &MemoryBudget,
) -> std::io::Result<Measurements> {
    let mut m = Measurements::default();
    let hashes: Vec<(String, Option<String>)> = files
        .par_iter()
        .filter(|(_, role)| !matches!(role, FileRole::NotRegular(_) | FileRole::Unreadable(_)))
        .map(|(p, _)| (relative(root, p), sha256_file(p)))
        .collect();
    for (k, h) in hashes {
        if let Some(h) = h {
            m.inputs.insert(k, h);
        }
    }
    let catalogs = read_catalogs(root, &files, &mut m);
    let work: Vec<&(PathBuf, FileRole)> = files
        .iter()
        .filter(|(_, r)| {
            !matches!(
                r,
                FileRole::WebCatalog
                    | FileRole::RollerCatalog
                    | FileRole::Unexpected
                    | FileRole::NotRegular(_)
                    | FileRole::Unreadable(_)
            )
        })
        .collect();
    let parsed: Vec<(String, Result<Parsed, IngestError>)> = work
        .par_iter()
        .map(|(p, role)| {
            (
                relative(root, p),
                parse_one(p, role, &catalogs, opts, budget),
            )
        })
        .collect();
    let mut compression = Vec::new();
    let mut traction = Vec::new();
    for (rel, r) in parsed {
        match r {
            Err(e) => m.rejects.push(reject(root, &e)),
            Ok(Parsed::Map(mut s, warnings)) => {
                for w in warnings {
                    m.rejects.push(Reject::warning(&rel, None, w));
                }
                s.file = rel;
                m.samples.push(*s);
            }
            Ok(Parsed::Compression(log)) => compression.push((rel, log)),
            Ok(Parsed::Friction(mut f)) => {
                f.file = rel;
                m.friction.push(f);
            }
            Ok(Parsed::Traction(mut t)) => {
                for p in &t.point.problems {
                    m.rejects
                        .push(Reject::warning(&rel, Some(p.line), p.reason.clone()));
                }
                t.file = rel;
                traction.push(*t);
            }
        }
    }
    m.traction = unique_test_ids(traction, &mut m.rejects);
    summarize_roughness(&mut m);
    fit_compliance(&mut m, compression);
    Ok(m)
}

// ---------------------------------------------------------------------------------------
// Tables (declared in `crate::tables`)

/// The measurement tables (declarations: `crate::tables`).
pub fn tables(m: &Measurements, prov: &Provenance) -> Result<Vec<Table>, OutputError> {
    crate::tables::measurement_tables(m, prov)
}

/// Write every table as `<dir>/<name>.parquet`.
pub fn write_tables(tables: &[Table], dir: &Path) -> Result<(), OutputError> {
    for t in tables {
        write_atomic(t, &dir.join(format!("{}.parquet", t.name)))?;
    }
    Ok(())
}

/// A rejected file or part of one, named relative to the dataset root.
fn reject(root: &Path, e: &IngestError) -> Reject {
    Reject::from_error(relative(root, &e.path), e)
}
