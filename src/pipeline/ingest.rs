//! `webtraction ingest`: read every file of a dataset, reduce it to measurements, and
//! write the measurement tables. One bad file is recorded in `rejects` and skipped;
//! inputs are only read.
//!
//! Cross-file rules: every log's `web_id` (and `roller_id`) must be in the catalog —
//! the reject says whether the id is absent, listed twice, or the catalog itself is
//! missing or rejected; a `test_id` used by two traction logs rejects both (neither is
//! kept: nothing tells which is right). Height maps are admitted against a shared
//! [`MemoryBudget`] held from reading to the end of their reduction.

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
use crate::output::parquet::{write_atomic, OutputError, Table};
use crate::output::provenance::Provenance;
use crate::stats::logs::{
    compression_curve, engagement_height, fit_beta, fit_curvature, reduce_friction,
    reduce_traction, select_rule, BetaFit, CompositeRule, CurvatureFit, FrictionResult,
    TractionPoint,
};
use crate::stats::roughness::{roughness_owned, FeatureOptions, Roughness};
use crate::stats::summary::{summarize, Summary};

/// One problem: a rejected file (severity "error") or a rejected part of a file or a
/// data-quality note ("warning").
#[derive(Debug, Clone, PartialEq)]
pub struct Reject {
    pub file: String,
    pub line: Option<usize>,
    pub entry: Option<String>,
    pub field: Option<String>,
    pub reason: String,
    pub severity: &'static str,
}

/// Longest reject reason kept (characters); readers already bound what they quote.
pub const MAX_REASON_CHARS: usize = 400;

fn bounded(reason: String) -> String {
    if reason.chars().count() <= MAX_REASON_CHARS {
        reason
    } else {
        let mut r: String = reason.chars().take(MAX_REASON_CHARS).collect();
        r.push_str("...");
        r
    }
}

impl Reject {
    fn from_error(root: &Path, e: &IngestError) -> Self {
        Self {
            file: relative(root, &e.path),
            line: e.line,
            entry: e.entry.clone(),
            field: e.field.clone(),
            reason: bounded(e.kind.to_string()),
            severity: "error",
        }
    }
    fn warning(file: &str, line: Option<usize>, reason: String) -> Self {
        Self {
            file: file.to_string(),
            line,
            entry: None,
            field: None,
            reason,
            severity: "warning",
        }
    }
}

#[derive(Debug, Clone)]
pub struct RoughnessSample {
    pub file: String,
    pub surface_id: String,
    pub location: String,
    pub sample: String,
    pub nx: usize,
    pub ny: usize,
    pub dx: f64,
    pub dy: f64,
    pub r: Roughness,
}

#[derive(Debug, Clone)]
pub struct SurfaceSummary {
    pub surface_id: String,
    pub is_roller: bool,
    pub n_samples: usize,
    pub s5p: Summary,
    pub s10z: Summary,
    pub sa: Summary,
    pub sq: Summary,
    /// Eq. 12 from the means (m).
    pub alpha: f64,
    /// Eq. 12 per location, summarised (m).
    pub alpha_locations: Summary,
}

#[derive(Debug, Clone)]
pub struct LocationMean {
    pub surface_id: String,
    pub location: String,
    pub n_samples: usize,
    pub s5p: f64,
    pub s10z: f64,
    pub sa: f64,
    pub sq: f64,
}

#[derive(Debug, Clone)]
pub struct ComplianceRow {
    pub web_id: String,
    /// A stack id, or "pooled" for all stacks of the web.
    pub stack_id: String,
    pub file: Option<String>,
    pub plies: Option<u32>,
    pub alpha_m: f64,
    pub alpha_rule: &'static str,
    pub rule_applies: bool,
    pub fit: BetaFit,
    pub curvature: Option<CurvatureFit>,
}

#[derive(Debug, Clone)]
pub struct FrictionStrip {
    pub file: String,
    pub web_id: String,
    pub strip_id: String,
    pub result: FrictionResult,
    pub mean_tension_n_per_m: f64,
    pub temperature_c: Option<f64>,
    pub rh_pct: Option<f64>,
}

/// One traction test point with every header value of its log and the catalog entries
/// of its web and roller (the covariates of a diagnosis).
#[derive(Debug, Clone)]
pub struct TractionRow {
    pub file: String,
    pub web_id: String,
    pub roller_id: String,
    pub test_id: String,
    /// Line of `test_id` in the log header.
    pub test_id_line: usize,
    pub date: String,
    /// Optional `operator` header.
    pub operator: Option<String>,
    /// Speed set point (m/s).
    pub speed_setpoint: f64,
    /// Exit tension set point (N/m).
    pub exit_tension_setpoint: f64,
    /// Wrap angle (rad).
    pub wrap_angle: f64,
    /// `web_width_m` of the log header (m).
    pub web_width_m: f64,
    /// `barometric_pressure_Pa` of the log header (Pa; 101 325 when not logged).
    pub barometric_pressure_pa: f64,
    /// Ambient temperature (°C) and relative humidity (%) of the log header.
    pub temperature_c: Option<f64>,
    pub rh_pct: Option<f64>,
    /// The web's catalog entry (thickness, density, modulus, Poisson ratio, width,
    /// permeability).
    pub web: WebEntry,
    /// The roller's catalog entry (radius).
    pub roller: RollerEntry,
    pub point: TractionPoint,
}

/// Everything the measurement stage produced.
#[derive(Debug, Clone, Default)]
pub struct Measurements {
    pub webs: Vec<WebEntry>,
    pub rollers: Vec<RollerEntry>,
    pub samples: Vec<RoughnessSample>,
    pub locations: Vec<LocationMean>,
    pub surfaces: Vec<SurfaceSummary>,
    pub compliance: Vec<ComplianceRow>,
    pub friction: Vec<FrictionStrip>,
    pub traction: Vec<TractionRow>,
    pub rejects: Vec<Reject>,
    /// SHA-256 of every input file, by path relative to the dataset root.
    pub inputs: BTreeMap<String, String>,
}

impl Measurements {
    /// Files rejected as a whole.
    pub fn rejected_files(&self) -> usize {
        self.rejects
            .iter()
            .filter(|r| r.severity == "error")
            .count()
    }

    pub fn surface(&self, id: &str) -> Option<&SurfaceSummary> {
        self.surfaces.iter().find(|s| s.surface_id == id)
    }

    /// Mean low-speed kinetic friction of a web.
    pub fn mu_low_speed(&self, web_id: &str) -> Option<Summary> {
        let v: Vec<f64> = self
            .friction
            .iter()
            .filter(|f| f.web_id == web_id)
            .map(|f| f.result.mu_kinetic)
            .collect();
        summarize(&v)
    }
}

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
                crate::stats::logs::TORQUE_TOLERANCE * 100.0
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
            // The reservation is held until the reduction is done.
            let (map, _reservation): (HeightMap, _) =
                if path.extension().is_some_and(|e| e == "x3p") {
                    read_x3p_with(path, budget)?
                } else {
                    read_ascii_with(path, budget)?
                };
            if let Some(s) = &map.surface_id {
                if s != surface_id {
                    return Err(mismatch(path, "surface_id", s, surface_id));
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
                rejects.push(Reject::from_error(root, e));
            }
            CatalogState::Read(c)
        }
        Err(e) => {
            rejects.push(Reject::from_error(root, &e));
            CatalogState::Rejected(bounded(located(&e)))
        }
    }
}

/// A friction log reduced to its strip row (None: no steady sliding part).
pub fn friction_strip(log: &crate::ingest::FrictionLog, file: String) -> Option<FrictionStrip> {
    let result = reduce_friction(log)?;
    let mean_high =
        log.high_side_tension_n.iter().sum::<f64>() / log.high_side_tension_n.len() as f64;
    Some(FrictionStrip {
        file,
        web_id: log.web_id.clone(),
        strip_id: log.strip_id.clone(),
        result,
        mean_tension_n_per_m: 0.5 * (log.low_side_tension_n + mean_high) / log.strip_width_m,
        temperature_c: log.provenance.ambient_temperature_c,
        rh_pct: log.provenance.relative_humidity_pct,
    })
}

/// A traction log reduced to its test-point row, with the catalog entries of its web and
/// roller (a roller radius of NaN skips the torque check).
pub fn traction_row(
    log: &crate::ingest::TractionLog,
    web: &WebEntry,
    roller: &RollerEntry,
    file: String,
) -> TractionRow {
    let lines = &log.provenance;
    TractionRow {
        file,
        web_id: log.web_id.clone(),
        roller_id: log.roller_id.clone(),
        test_id: log.test_id.clone(),
        test_id_line: lines.line_of("test_id").unwrap_or(1),
        date: lines.date.clone(),
        operator: lines.operator.clone(),
        speed_setpoint: log.speed_setpoint_m_per_s,
        exit_tension_setpoint: log.exit_tension_setpoint_n_per_m,
        wrap_angle: log.wrap_angle,
        web_width_m: log.web_width_m,
        barometric_pressure_pa: log.barometric_pressure_pa,
        temperature_c: lines.ambient_temperature_c,
        rh_pct: lines.relative_humidity_pct,
        web: web.clone(),
        roller: roller.clone(),
        point: reduce_traction(log, roller.radius_m),
    }
}

/// Read and reduce a dataset within the machine's default memory budget.
pub fn measure(root: &Path, opts: &FeatureOptions) -> std::io::Result<Measurements> {
    measure_files(root, scan(root)?, opts, &MemoryBudget::machine_default())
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
    let mut catalogs = Catalogs {
        webs: CatalogState::Missing,
        rollers: CatalogState::Missing,
    };
    let whole = |p: &Path, reason: String| Reject {
        file: relative(root, p),
        line: None,
        entry: None,
        field: None,
        reason,
        severity: "error",
    };
    for (p, role) in &files {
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
            FileRole::NotRegular(kind) => m.rejects.push(Reject::from_error(
                root,
                &IngestError::new(p, ErrorKind::NotRegular(kind.clone())),
            )),
            FileRole::Unreadable(why) => m.rejects.push(whole(p, bounded(why.clone()))),
            _ => {}
        }
    }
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
            Err(e) => m.rejects.push(Reject::from_error(root, &e)),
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
    // A test_id in two files: both rejected, neither kept.
    let mut by_test: BTreeMap<&str, Vec<&str>> = BTreeMap::new();
    for t in &traction {
        by_test.entry(&t.test_id).or_default().push(&t.file);
    }
    for t in &traction {
        let others: Vec<&str> = by_test[t.test_id.as_str()]
            .iter()
            .copied()
            .filter(|f| *f != t.file)
            .collect();
        if !others.is_empty() {
            m.rejects.push(Reject {
                file: t.file.clone(),
                line: Some(t.test_id_line),
                entry: None,
                field: Some("test_id".into()),
                reason: bounded(format!(
                    "test_id {} is also used by {}: neither file is used",
                    quote(&t.test_id),
                    others.join(", ")
                )),
                severity: "error",
            });
        }
    }
    let unique: Vec<bool> = traction
        .iter()
        .map(|t| by_test[t.test_id.as_str()].len() == 1)
        .collect();
    drop(by_test);
    m.traction = traction
        .into_iter()
        .zip(unique)
        .filter_map(|(t, u)| u.then_some(t))
        .collect();
    summarize_roughness(&mut m);
    fit_compliance(&mut m, compression);
    Ok(m)
}

fn summarize_roughness(m: &mut Measurements) {
    let mut by_loc: BTreeMap<(String, String), Vec<&RoughnessSample>> = BTreeMap::new();
    for s in &m.samples {
        by_loc
            .entry((s.surface_id.clone(), s.location.clone()))
            .or_default()
            .push(s);
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    for ((sid, loc), v) in &by_loc {
        let pick = |f: &dyn Fn(&Roughness) -> Option<f64>| -> Vec<f64> {
            v.iter().filter_map(|s| f(&s.r)).collect()
        };
        let (p, z) = (pick(&|r| r.s5p), pick(&|r| r.s10z));
        if p.is_empty() || z.is_empty() {
            continue;
        }
        m.locations.push(LocationMean {
            surface_id: sid.clone(),
            location: loc.clone(),
            n_samples: v.len(),
            s5p: mean(&p),
            s10z: mean(&z),
            sa: mean(&pick(&|r| Some(r.sa))),
            sq: mean(&pick(&|r| Some(r.sq))),
        });
    }
    let roller_ids: Vec<String> = m.rollers.iter().map(|r| r.roller_id.clone()).collect();
    let mut surfaces: Vec<String> = m.locations.iter().map(|l| l.surface_id.clone()).collect();
    surfaces.dedup();
    for sid in surfaces {
        let locs: Vec<&LocationMean> = m.locations.iter().filter(|l| l.surface_id == sid).collect();
        let col = |f: fn(&LocationMean) -> f64| -> Vec<f64> { locs.iter().map(|l| f(l)).collect() };
        let (Some(s5p), Some(s10z), Some(sa), Some(sq)) = (
            summarize(&col(|l| l.s5p)),
            summarize(&col(|l| l.s10z)),
            summarize(&col(|l| l.sa)),
            summarize(&col(|l| l.sq)),
        ) else {
            continue;
        };
        let alpha_loc: Vec<f64> = locs
            .iter()
            .map(|l| engagement_height(l.s5p, l.s10z))
            .collect();
        m.surfaces.push(SurfaceSummary {
            is_roller: roller_ids.contains(&sid),
            n_samples: locs.iter().map(|l| l.n_samples).sum(),
            alpha: engagement_height(s5p.mean, s10z.mean),
            alpha_locations: summarize(&alpha_loc).expect("non-empty"),
            surface_id: sid,
            s5p,
            s10z,
            sa,
            sq,
        });
    }
}

/// Composite α for a web against the first roller with roughness data, by the paper's
/// rule (rms where the rule does not apply, flagged).
pub fn composite_alpha(m: &Measurements, web_id: &str) -> Option<(f64, CompositeRule, bool)> {
    let web = m.surface(web_id)?;
    let roller = m.surfaces.iter().find(|s| s.is_roller)?;
    let ratio = web.s10z.mean / web.s5p.mean;
    let (rule, applies) = match select_rule(ratio) {
        Some(r) => (r, true),
        None => (CompositeRule::Rms, false),
    };
    Some((rule.combine(roller.alpha, web.alpha), rule, applies))
}

fn fit_compliance(m: &mut Measurements, logs: Vec<(String, crate::ingest::CompressionLog)>) {
    let mut by_web: BTreeMap<String, Vec<(String, crate::ingest::CompressionLog)>> =
        BTreeMap::new();
    for (rel, log) in logs {
        by_web
            .entry(log.web_id.clone())
            .or_default()
            .push((rel, log));
    }
    for (web, stacks) in by_web {
        let Some((alpha, rule, applies)) = composite_alpha(m, &web) else {
            for (rel, _) in &stacks {
                m.rejects.push(Reject::warning(
                    rel,
                    None,
                    format!("no roughness for {web} and a roller: alpha unknown, beta not fitted"),
                ));
            }
            continue;
        };
        let (mut pp, mut dd) = (Vec::new(), Vec::new());
        for (rel, log) in &stacks {
            let (p, d) = compression_curve(log);
            if let Some(fit) = fit_beta(&p, &d, alpha) {
                m.compliance.push(ComplianceRow {
                    web_id: web.clone(),
                    stack_id: log.stack_id.clone(),
                    file: Some(rel.clone()),
                    plies: Some(log.plies),
                    alpha_m: alpha,
                    alpha_rule: rule.name(),
                    rule_applies: applies,
                    fit,
                    curvature: fit_curvature(&p, &d),
                });
            }
            pp.extend(p);
            dd.extend(d);
        }
        if let Some(fit) = fit_beta(&pp, &dd, alpha) {
            m.compliance.push(ComplianceRow {
                web_id: web.clone(),
                stack_id: "pooled".into(),
                file: None,
                plies: None,
                alpha_m: alpha,
                alpha_rule: rule.name(),
                rule_applies: applies,
                fit,
                curvature: fit_curvature(&pp, &dd),
            });
        }
    }
}

// ---------------------------------------------------------------------------------------
// Tables (declared in `pipeline::tables`)

/// The measurement tables (declarations: `pipeline::tables`).
pub fn tables(m: &Measurements, prov: &Provenance) -> Result<Vec<Table>, OutputError> {
    crate::pipeline::tables::measurement_tables(m, prov)
}

/// Write every table as `<dir>/<name>.parquet`.
pub fn write_tables(tables: &[Table], dir: &Path) -> Result<(), OutputError> {
    for t in tables {
        write_atomic(t, &dir.join(format!("{}.parquet", t.name)))?;
    }
    Ok(())
}
