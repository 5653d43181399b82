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
use crate::output::parquet::{write_atomic, Column, OutputError, Table};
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
            let result = reduce_friction(&log)
                .ok_or_else(|| IngestError::new(path, ErrorKind::EmptyData))?;
            let mean_high =
                log.high_side_tension_n.iter().sum::<f64>() / log.high_side_tension_n.len() as f64;
            Ok(Parsed::Friction(FrictionStrip {
                file: String::new(),
                web_id: log.web_id.clone(),
                strip_id: log.strip_id.clone(),
                result,
                mean_tension_n_per_m: 0.5 * (log.low_side_tension_n + mean_high)
                    / log.strip_width_m,
                temperature_c: log.provenance.ambient_temperature_c,
                rh_pct: log.provenance.relative_humidity_pct,
            }))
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
            let point = reduce_traction(&log, roller.radius_m);
            Ok(Parsed::Traction(TractionRow {
                file: String::new(),
                web_id: log.web_id.clone(),
                roller_id: log.roller_id.clone(),
                test_id: log.test_id.clone(),
                date: log.provenance.date.clone(),
                speed_setpoint: log.speed_setpoint_m_per_s,
                exit_tension_setpoint: log.exit_tension_setpoint_n_per_m,
                wrap_angle: log.wrap_angle,
                temperature_c: log.provenance.ambient_temperature_c,
                rh_pct: log.provenance.relative_humidity_pct,
                point,
            }))
        }
        FileRole::WebCatalog | FileRole::RollerCatalog | FileRole::Unexpected => Err(
            IngestError::new(path, ErrorKind::Invalid("not a measurement file".into())),
        ),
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
// Tables

const RPM_RULE: &str = "Rpm = S5p: mean height of the five highest significant peaks above the least-squares mean plane (ISO 25178-2 watershed segmentation, 8-connected, Wolf pruning at 5 % of Sz, motifs touching the border excluded)";
const RZ_RULE: &str = "Rz = S10z = S5p + S5v (S5v: mean depth of the five deepest significant pits, same segmentation)";

fn opt(v: Option<f64>) -> Option<f64> {
    v
}

fn inputs_json(m: &Measurements, prefix: &[&str]) -> String {
    let sel: BTreeMap<&String, &String> = m
        .inputs
        .iter()
        .filter(|(k, _)| prefix.iter().any(|p| k.starts_with(p)))
        .collect();
    serde_json::to_string(&sel).unwrap_or_default()
}

pub fn tables(m: &Measurements) -> Vec<Table> {
    let mut out = Vec::new();
    // roughness_samples
    let s = &m.samples;
    let mut t = Table::new("roughness_samples");
    let um = |f: &dyn Fn(&RoughnessSample) -> f64| -> Vec<f64> { s.iter().map(f).collect() };
    t.push(Column::str(
        "surface_id",
        "web or roller id",
        s.iter().map(|x| Some(x.surface_id.clone())).collect(),
    ))
    .push(Column::str(
        "location",
        "",
        s.iter().map(|x| Some(x.location.clone())).collect(),
    ))
    .push(Column::str(
        "sample",
        "",
        s.iter().map(|x| Some(x.sample.clone())).collect(),
    ))
    .push(Column::str(
        "file",
        "path relative to the dataset",
        s.iter().map(|x| Some(x.file.clone())).collect(),
    ))
    .push(Column::i64(
        "nx",
        "1",
        "points along x",
        s.iter().map(|x| x.nx as i64).collect(),
    ))
    .push(Column::i64(
        "ny",
        "1",
        "points along y",
        s.iter().map(|x| x.ny as i64).collect(),
    ))
    .push(Column::f64("pixel_size_x_m", "m", "", um(&|x| x.dx)))
    .push(Column::f64("pixel_size_y_m", "m", "", um(&|x| x.dy)))
    .push(Column::i64(
        "invalid_points",
        "1",
        "excluded points (dropouts)",
        s.iter().map(|x| x.r.invalid_points as i64).collect(),
    ))
    .push(Column::f64(
        "valid_fraction",
        "1",
        "",
        um(&|x| x.r.valid_points as f64 / (x.nx * x.ny) as f64),
    ))
    .push(Column::f64(
        "Sa_m",
        "m",
        "arithmetic mean height",
        um(&|x| x.r.sa),
    ))
    .push(Column::f64(
        "Sq_m",
        "m",
        "root mean square height",
        um(&|x| x.r.sq),
    ))
    .push(Column::f64("Ssk", "1", "skewness", um(&|x| x.r.ssk)))
    .push(Column::f64("Sku", "1", "kurtosis", um(&|x| x.r.sku)))
    .push(Column::f64(
        "Sp_m",
        "m",
        "maximum peak height",
        um(&|x| x.r.sp),
    ))
    .push(Column::f64(
        "Sv_m",
        "m",
        "maximum pit depth",
        um(&|x| x.r.sv),
    ))
    .push(Column::f64("Sz_m", "m", "maximum height", um(&|x| x.r.sz)))
    .push(Column::f64_opt(
        "S5p_m",
        "m",
        RPM_RULE,
        s.iter().map(|x| opt(x.r.s5p)).collect(),
    ))
    .push(Column::f64_opt(
        "S5v_m",
        "m",
        "five-point pit depth",
        s.iter().map(|x| opt(x.r.s5v)).collect(),
    ))
    .push(Column::f64_opt(
        "S10z_m",
        "m",
        RZ_RULE,
        s.iter().map(|x| opt(x.r.s10z)).collect(),
    ))
    .push(Column::i64(
        "peaks_found",
        "1",
        "significant interior peaks (S5p uses up to 5)",
        s.iter().map(|x| x.r.peaks_found as i64).collect(),
    ))
    .push(Column::i64(
        "pits_found",
        "1",
        "significant interior pits",
        s.iter().map(|x| x.r.pits_found as i64).collect(),
    ))
    .meta("rule.Rpm", RPM_RULE)
    .meta("rule.Rz", RZ_RULE)
    .meta("inputs.sha256", &inputs_json(m, &["roughness/"]));
    out.push(t);
    // roughness_summary (Table 3) with the per-location means in roughness_locations.
    let l = &m.locations;
    let mut t = Table::new("roughness_locations");
    t.push(Column::str(
        "surface_id",
        "",
        l.iter().map(|x| Some(x.surface_id.clone())).collect(),
    ))
    .push(Column::str(
        "location",
        "",
        l.iter().map(|x| Some(x.location.clone())).collect(),
    ))
    .push(Column::i64(
        "n_samples",
        "1",
        "",
        l.iter().map(|x| x.n_samples as i64).collect(),
    ))
    .push(Column::f64(
        "S5p_mean_m",
        "m",
        "mean over the location's samples",
        l.iter().map(|x| x.s5p).collect(),
    ))
    .push(Column::f64(
        "S10z_mean_m",
        "m",
        "",
        l.iter().map(|x| x.s10z).collect(),
    ))
    .push(Column::f64(
        "Sa_mean_m",
        "m",
        "",
        l.iter().map(|x| x.sa).collect(),
    ))
    .push(Column::f64(
        "Sq_mean_m",
        "m",
        "",
        l.iter().map(|x| x.sq).collect(),
    ))
    .meta("rule.Rpm", RPM_RULE)
    .meta("rule.Rz", RZ_RULE)
    .meta("inputs.sha256", &inputs_json(m, &["roughness/"]));
    out.push(t);
    let v = &m.surfaces;
    let mut t = Table::new("roughness_summary");
    let col = |name: &str, f: fn(&SurfaceSummary) -> Summary, desc: &str| -> [Column; 3] {
        [
            Column::f64(
                &format!("{name}_mean_m"),
                "m",
                desc,
                v.iter().map(|x| f(x).mean).collect(),
            ),
            Column::f64_opt(
                &format!("{name}_std_m"),
                "m",
                "standard deviation over locations",
                v.iter().map(|x| f(x).std).collect(),
            ),
            Column::f64_opt(
                &format!("{name}_ci95_m"),
                "m",
                "half-width of the 95 % interval (Student t over locations)",
                v.iter().map(|x| f(x).ci95).collect(),
            ),
        ]
    };
    t.push(Column::str(
        "surface_id",
        "",
        v.iter().map(|x| Some(x.surface_id.clone())).collect(),
    ))
    .push(Column::bool(
        "is_roller",
        "",
        v.iter().map(|x| x.is_roller).collect(),
    ))
    .push(Column::i64(
        "n_locations",
        "1",
        "",
        v.iter().map(|x| x.s5p.n as i64).collect(),
    ))
    .push(Column::i64(
        "n_samples",
        "1",
        "",
        v.iter().map(|x| x.n_samples as i64).collect(),
    ));
    for c in col("S5p", |x| x.s5p, RPM_RULE) {
        t.push(c);
    }
    for c in col("S10z", |x| x.s10z, RZ_RULE) {
        t.push(c);
    }
    for c in col("Sa", |x| x.sa, "") {
        t.push(c);
    }
    for c in col("Sq", |x| x.sq, "") {
        t.push(c);
    }
    t.push(Column::f64(
        "S10z_over_S5p",
        "1",
        "Rz/Rpm",
        v.iter().map(|x| x.s10z.mean / x.s5p.mean).collect(),
    ))
    .push(Column::f64(
        "alpha_eq12_m",
        "m",
        "engagement height (eq. 12) from the means",
        v.iter().map(|x| x.alpha).collect(),
    ))
    .push(Column::f64_opt(
        "alpha_eq12_std_m",
        "m",
        "eq. 12 per location, standard deviation",
        v.iter().map(|x| x.alpha_locations.std).collect(),
    ))
    .meta("rule.Rpm", RPM_RULE)
    .meta("rule.Rz", RZ_RULE)
    .meta("inputs.sha256", &inputs_json(m, &["roughness/"]));
    out.push(t);
    // compliance
    let c = &m.compliance;
    let mut t = Table::new("compliance");
    t.push(Column::str(
        "web_id",
        "",
        c.iter().map(|x| Some(x.web_id.clone())).collect(),
    ))
    .push(Column::str(
        "stack_id",
        "a stack, or 'pooled' for all stacks of the web",
        c.iter().map(|x| Some(x.stack_id.clone())).collect(),
    ))
    .push(Column::str(
        "file",
        "",
        c.iter().map(|x| x.file.clone()).collect(),
    ))
    .push(Column::i64(
        "plies",
        "1",
        "",
        c.iter().map(|x| x.plies.map_or(0, |p| p as i64)).collect(),
    ))
    .push(Column::f64(
        "alpha_m",
        "m",
        "engagement height used (composite, from roughness)",
        c.iter().map(|x| x.alpha_m).collect(),
    ))
    .push(Column::str(
        "alpha_rule",
        "composite rule of eq. 13 used for alpha",
        c.iter().map(|x| Some(x.alpha_rule.to_string())).collect(),
    ))
    .push(Column::bool(
        "alpha_rule_applies",
        "false: the paper's selection rule does not cover this web; rms used",
        c.iter().map(|x| x.rule_applies).collect(),
    ))
    .push(Column::f64(
        "beta_Pa",
        "Pa",
        "compliance of eq. 3 with alpha given",
        c.iter().map(|x| x.fit.beta_pa).collect(),
    ))
    .push(Column::f64(
        "beta_ci95_Pa",
        "Pa",
        "half-width of the 95 % interval",
        c.iter().map(|x| x.fit.beta_ci95_pa).collect(),
    ))
    .push(Column::f64(
        "rms_residual_Pa",
        "Pa",
        "",
        c.iter().map(|x| x.fit.rms_residual_pa).collect(),
    ))
    .push(Column::i64(
        "points",
        "1",
        "",
        c.iter().map(|x| x.fit.points as i64).collect(),
    ))
    .push(Column::f64_opt(
        "beta_over_alpha2_Pa_per_m2",
        "Pa/m^2",
        "two-parameter fit: only beta/alpha^2 is identifiable from a curve measured from zero load",
        c.iter()
            .map(|x| x.curvature.map(|k| k.beta_over_alpha2_pa_per_m2))
            .collect(),
    ))
    .push(Column::f64_opt(
        "power_law_exponent",
        "1",
        "free power-law exponent of P(d); 2 for eq. 3",
        c.iter()
            .map(|x| x.curvature.map(|k| k.power_law_exponent))
            .collect(),
    ))
    .meta(
        "inputs.sha256",
        &inputs_json(m, &["compression/", "roughness/"]),
    );
    out.push(t);
    // friction_low_speed (per strip) and friction_webs
    let f = &m.friction;
    let mut t = Table::new("friction_low_speed");
    t.push(Column::str(
        "web_id",
        "",
        f.iter().map(|x| Some(x.web_id.clone())).collect(),
    ))
    .push(Column::str(
        "strip_id",
        "",
        f.iter().map(|x| Some(x.strip_id.clone())).collect(),
    ))
    .push(Column::str(
        "file",
        "",
        f.iter().map(|x| Some(x.file.clone())).collect(),
    ))
    .push(Column::f64(
        "mu_static",
        "1",
        "from the breakaway peak",
        f.iter().map(|x| x.result.mu_static).collect(),
    ))
    .push(Column::f64(
        "mu_kinetic",
        "1",
        "mean over the steady sliding part",
        f.iter().map(|x| x.result.mu_kinetic).collect(),
    ))
    .push(Column::f64(
        "mu_kinetic_std",
        "1",
        "",
        f.iter().map(|x| x.result.mu_kinetic_std).collect(),
    ))
    .push(Column::i64(
        "steady_samples",
        "1",
        "",
        f.iter().map(|x| x.result.steady_samples as i64).collect(),
    ))
    .push(Column::f64(
        "mean_tension_N_per_m",
        "N/m",
        "average of low and high side",
        f.iter().map(|x| x.mean_tension_n_per_m).collect(),
    ))
    .push(Column::f64_opt(
        "temperature_C",
        "degC",
        "",
        f.iter().map(|x| x.temperature_c).collect(),
    ))
    .push(Column::f64_opt(
        "relative_humidity_pct",
        "%",
        "",
        f.iter().map(|x| x.rh_pct).collect(),
    ))
    .meta("inputs.sha256", &inputs_json(m, &["friction/"]));
    out.push(t);
    let mut webs: Vec<String> = f.iter().map(|x| x.web_id.clone()).collect();
    webs.sort();
    webs.dedup();
    let stat = |w: &str, g: fn(&FrictionStrip) -> f64| {
        summarize(
            &f.iter()
                .filter(|x| x.web_id == w)
                .map(g)
                .collect::<Vec<_>>(),
        )
        .expect("non-empty")
    };
    let ks: Vec<Summary> = webs
        .iter()
        .map(|w| stat(w, |x| x.result.mu_kinetic))
        .collect();
    let ss: Vec<Summary> = webs
        .iter()
        .map(|w| stat(w, |x| x.result.mu_static))
        .collect();
    let mut t = Table::new("friction_webs");
    t.push(Column::str(
        "web_id",
        "",
        webs.iter().map(|w| Some(w.clone())).collect(),
    ))
    .push(Column::i64(
        "n_strips",
        "1",
        "",
        ks.iter().map(|s| s.n as i64).collect(),
    ))
    .push(Column::f64(
        "mu_kinetic_mean",
        "1",
        "mu0 of the model",
        ks.iter().map(|s| s.mean).collect(),
    ))
    .push(Column::f64_opt(
        "mu_kinetic_std",
        "1",
        "over strips",
        ks.iter().map(|s| s.std).collect(),
    ))
    .push(Column::f64_opt(
        "mu_kinetic_ci95",
        "1",
        "",
        ks.iter().map(|s| s.ci95).collect(),
    ))
    .push(Column::f64(
        "mu_static_mean",
        "1",
        "",
        ss.iter().map(|s| s.mean).collect(),
    ))
    .push(Column::f64_opt(
        "mu_static_std",
        "1",
        "",
        ss.iter().map(|s| s.std).collect(),
    ))
    .meta("inputs.sha256", &inputs_json(m, &["friction/"]));
    out.push(t);
    // traction_points
    let tr = &m.traction;
    let mut t = Table::new("traction_points");
    t.push(Column::str(
        "web_id",
        "",
        tr.iter().map(|x| Some(x.web_id.clone())).collect(),
    ))
    .push(Column::str(
        "test_id",
        "",
        tr.iter().map(|x| Some(x.test_id.clone())).collect(),
    ))
    .push(Column::str(
        "roller_id",
        "",
        tr.iter().map(|x| Some(x.roller_id.clone())).collect(),
    ))
    .push(Column::str(
        "file",
        "",
        tr.iter().map(|x| Some(x.file.clone())).collect(),
    ))
    .push(Column::str(
        "date",
        "ISO 8601",
        tr.iter().map(|x| Some(x.date.clone())).collect(),
    ))
    .push(Column::f64(
        "speed_m_per_s",
        "m/s",
        "speed set point",
        tr.iter().map(|x| x.speed_setpoint).collect(),
    ))
    .push(Column::f64_opt(
        "measured_speed_m_per_s",
        "m/s",
        "mean web speed at the slip onsets",
        tr.iter().map(|x| x.point.measured_speed_m_per_s).collect(),
    ))
    .push(Column::f64_opt(
        "mu_d_mean",
        "1",
        "mean over ramps of ln(Te/Ti)/theta at the slip threshold",
        tr.iter().map(|x| x.point.mu_d.map(|s| s.mean)).collect(),
    ))
    .push(Column::f64_opt(
        "mu_d_std",
        "1",
        "",
        tr.iter()
            .map(|x| x.point.mu_d.and_then(|s| s.std))
            .collect(),
    ))
    .push(Column::i64(
        "n_ramps",
        "1",
        "ramps that gave a traction limit",
        tr.iter().map(|x| x.point.limits.len() as i64).collect(),
    ))
    .push(Column::i64(
        "n_ramps_rejected",
        "1",
        "ramps that never slipped or failed the torque check",
        tr.iter().map(|x| x.point.problems.len() as i64).collect(),
    ))
    .push(Column::f64_opt(
        "mid_wrap_tension_N_per_m",
        "N/m",
        "Ta = (Te + Ti)/2 at the onsets",
        tr.iter()
            .map(|x| x.point.mid_wrap_tension_n_per_m)
            .collect(),
    ))
    .push(Column::f64(
        "exit_tension_setpoint_N_per_m",
        "N/m",
        "",
        tr.iter().map(|x| x.exit_tension_setpoint).collect(),
    ))
    .push(Column::f64(
        "wrap_angle_rad",
        "rad",
        "",
        tr.iter().map(|x| x.wrap_angle).collect(),
    ))
    .push(Column::f64_opt(
        "temperature_C",
        "degC",
        "",
        tr.iter().map(|x| x.temperature_c).collect(),
    ))
    .push(Column::f64_opt(
        "relative_humidity_pct",
        "%",
        "",
        tr.iter().map(|x| x.rh_pct).collect(),
    ))
    .meta(
        "inputs.sha256",
        &inputs_json(m, &["traction/", "catalog/rollers.csv"]),
    );
    out.push(t);
    // rejects
    let r = &m.rejects;
    let mut t = Table::new("rejects");
    t.push(Column::str(
        "file",
        "path relative to the dataset",
        r.iter().map(|x| Some(x.file.clone())).collect(),
    ))
    .push(Column::i64(
        "line",
        "1",
        "1-based line (0: whole file or archive)",
        r.iter().map(|x| x.line.unwrap_or(0) as i64).collect(),
    ))
    .push(Column::str(
        "entry",
        "archive entry",
        r.iter().map(|x| x.entry.clone()).collect(),
    ))
    .push(Column::str(
        "field",
        "header key or column",
        r.iter().map(|x| x.field.clone()).collect(),
    ))
    .push(Column::str(
        "reason",
        "",
        r.iter().map(|x| Some(x.reason.clone())).collect(),
    ))
    .push(Column::str(
        "severity",
        "error: file skipped; warning: part of a file skipped or a quality note",
        r.iter().map(|x| Some(x.severity.to_string())).collect(),
    ))
    .meta("inputs.sha256", &inputs_json(m, &[""]));
    out.push(t);
    out
}

/// Write every table as `<dir>/<name>.parquet`.
pub fn write_tables(tables: &[Table], dir: &Path) -> Result<(), OutputError> {
    for t in tables {
        write_atomic(t, &dir.join(format!("{}.parquet", t.name)))?;
    }
    Ok(())
}
