//! `webtraction ingest`: read every file of a dataset, reduce it to measurements, and
//! write the measurement tables. One bad file is recorded in `rejects` and skipped;
//! inputs are only read.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use sha2::{Digest, Sha256};

use super::dataset::{relative, scan, FileRole};
use crate::ingest::{
    read_ascii, read_compression, read_friction, read_rollers, read_traction, read_webs, read_x3p,
    ErrorKind, HeightMap, IngestError, RollerEntry, WebEntry,
};
use crate::output::parquet::{write_atomic, OutputError, Table};
use crate::output::provenance::Provenance;
use crate::stats::logs::{
    compression_curve, engagement_height, fit_beta, fit_curvature, reduce_friction,
    reduce_traction, select_rule, BetaFit, CompositeRule, CurvatureFit, FrictionResult,
    TractionPoint,
};
use crate::stats::roughness::{roughness, FeatureOptions, Roughness};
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

impl Reject {
    fn from_error(root: &Path, e: &IngestError) -> Self {
        Self {
            file: relative(root, &e.path),
            line: e.line,
            entry: e.entry.clone(),
            field: e.field.clone(),
            reason: e.kind.to_string(),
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

#[derive(Debug, Clone)]
pub struct TractionRow {
    pub file: String,
    pub web_id: String,
    pub roller_id: String,
    pub test_id: String,
    pub date: String,
    pub speed_setpoint: f64,
    pub exit_tension_setpoint: f64,
    pub wrap_angle: f64,
    pub temperature_c: Option<f64>,
    pub rh_pct: Option<f64>,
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

fn sha256_file(path: &Path) -> Option<String> {
    let bytes = std::fs::read(path).ok()?;
    Some(
        Sha256::digest(&bytes)
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect(),
    )
}

enum Parsed {
    Map(Box<RoughnessSample>, Vec<String>),
    Compression(crate::ingest::CompressionLog),
    Friction(FrictionStrip),
    Traction(TractionRow),
}

fn mismatch(path: &Path, field: &str, found: &str, folder: &str) -> IngestError {
    IngestError::new(
        path,
        ErrorKind::Invalid(format!("{found:?} does not match its folder {folder:?}")),
    )
    .field(field)
}

fn parse_one(
    path: &Path,
    role: &FileRole,
    rollers: &[RollerEntry],
    opts: &FeatureOptions,
) -> Result<Parsed, IngestError> {
    match role {
        FileRole::HeightMap {
            surface_id,
            location,
            sample,
        } => {
            let map: HeightMap = if path.extension().is_some_and(|e| e == "x3p") {
                read_x3p(path)?
            } else {
                read_ascii(path)?
            };
            if let Some(s) = &map.surface_id {
                if s != surface_id {
                    return Err(mismatch(path, "surface_id", s, surface_id));
                }
            }
            let r = roughness(map.nx, map.ny, map.dx, map.dy, &map.z, opts).ok_or_else(|| {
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
                    nx: map.nx,
                    ny: map.ny,
                    dx: map.dx,
                    dy: map.dy,
                    r,
                }),
                map.warnings,
            ))
        }
        FileRole::Compression { web_id } => {
            let log = read_compression(path)?;
            if &log.web_id != web_id {
                return Err(mismatch(path, "web_id", &log.web_id, web_id));
            }
            Ok(Parsed::Compression(log))
        }
        FileRole::Friction { web_id } => {
            let log = read_friction(path)?;
            if &log.web_id != web_id {
                return Err(mismatch(path, "web_id", &log.web_id, web_id));
            }
            let strip = friction_strip(&log, String::new())
                .ok_or_else(|| IngestError::new(path, ErrorKind::EmptyData))?;
            Ok(Parsed::Friction(strip))
        }
        FileRole::Traction { web_id } => {
            let log = read_traction(path)?;
            if &log.web_id != web_id {
                return Err(mismatch(path, "web_id", &log.web_id, web_id));
            }
            let roller = rollers
                .iter()
                .find(|r| r.roller_id == log.roller_id)
                .ok_or_else(|| {
                    IngestError::new(
                        path,
                        ErrorKind::Invalid(format!(
                            "roller {:?} is not in catalog/rollers.csv",
                            log.roller_id
                        )),
                    )
                    .field("roller_id")
                })?;
            Ok(Parsed::Traction(traction_row(
                &log,
                roller.radius_m,
                String::new(),
            )))
        }
        FileRole::WebCatalog | FileRole::RollerCatalog | FileRole::Unexpected => Err(
            IngestError::new(path, ErrorKind::Invalid("not a measurement file".into())),
        ),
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

/// A traction log reduced to its test-point row (`roller_radius_m` NaN: torque check
/// skipped).
pub fn traction_row(
    log: &crate::ingest::TractionLog,
    roller_radius_m: f64,
    file: String,
) -> TractionRow {
    TractionRow {
        file,
        web_id: log.web_id.clone(),
        roller_id: log.roller_id.clone(),
        test_id: log.test_id.clone(),
        date: log.provenance.date.clone(),
        speed_setpoint: log.speed_setpoint_m_per_s,
        exit_tension_setpoint: log.exit_tension_setpoint_n_per_m,
        wrap_angle: log.wrap_angle,
        temperature_c: log.provenance.ambient_temperature_c,
        rh_pct: log.provenance.relative_humidity_pct,
        point: reduce_traction(log, roller_radius_m),
    }
}

/// Read and reduce a dataset.
pub fn measure(root: &Path, opts: &FeatureOptions) -> std::io::Result<Measurements> {
    measure_files(root, scan(root)?, opts)
}

/// Read and reduce the given files of the dataset at `root` (from [`scan`], possibly a
/// subset: an incremental run reads only what changed, the catalogs and the rollers).
pub fn measure_files(
    root: &Path,
    files: Vec<(PathBuf, FileRole)>,
    opts: &FeatureOptions,
) -> std::io::Result<Measurements> {
    let mut m = Measurements::default();
    let hashes: Vec<(String, Option<String>)> = files
        .par_iter()
        .map(|(p, _)| (relative(root, p), sha256_file(p)))
        .collect();
    for (k, h) in hashes {
        if let Some(h) = h {
            m.inputs.insert(k, h);
        }
    }
    for (p, role) in &files {
        match role {
            FileRole::WebCatalog => match read_webs(p) {
                Ok(w) => m.webs = w,
                Err(e) => m.rejects.push(Reject::from_error(root, &e)),
            },
            FileRole::RollerCatalog => match read_rollers(p) {
                Ok(r) => m.rollers = r,
                Err(e) => m.rejects.push(Reject::from_error(root, &e)),
            },
            FileRole::Unexpected => m.rejects.push(Reject {
                file: relative(root, p),
                line: None,
                entry: None,
                field: None,
                reason: "not part of the dataset layout (skipped)".into(),
                severity: "error",
            }),
            _ => {}
        }
    }
    let work: Vec<&(PathBuf, FileRole)> = files
        .iter()
        .filter(|(_, r)| {
            !matches!(
                r,
                FileRole::WebCatalog | FileRole::RollerCatalog | FileRole::Unexpected
            )
        })
        .collect();
    let rollers = m.rollers.clone();
    let parsed: Vec<(String, Result<Parsed, IngestError>)> = work
        .par_iter()
        .map(|(p, role)| (relative(root, p), parse_one(p, role, &rollers, opts)))
        .collect();
    let mut compression = Vec::new();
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
                if t.point.mu_d.is_none() {
                    m.rejects.push(Reject::warning(
                        &rel,
                        None,
                        "no ramp gave a traction limit".into(),
                    ));
                }
                t.file = rel;
                m.traction.push(t);
            }
        }
    }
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
