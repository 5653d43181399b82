//! The measured data of a dataset, reduced: every type that the fits and the diagnosis
//! read, and the pure reductions that build them from the parsed logs.
//!
//! Layer: below `fit` and `diagnose`, above `ingest` (the
//! parsers: bytes to typed logs) and [`crate::stats`] (numbers only). Nothing here opens a
//! file or starts a thread; `pipeline::ingest` walks the dataset folder, reads each file
//! within the memory budget and hands the parsed logs to the functions here.
//!
//! - [`Measurements`]: everything the measurement stage produced (catalogs, roughness
//!   samples and summaries, compliance fits, friction strips, traction points, rejects);
//! - [`reduce`]: traction limits per ramp (μd), low-speed friction, stack-compression curves;
//! - [`bytes`]: every reader on bytes in memory followed by its reduction (the fuzz
//!   targets' surface);
//! - the engagement-height rule ([`composite_alpha`]: eq. 12 per surface, eq. 13's
//!   composite by the paper's selection rule).

pub mod bytes;
pub mod reduce;

use std::collections::BTreeMap;

use crate::ingest::{CompressionLog, FrictionLog, IngestError, RollerEntry, TractionLog, WebEntry};
use crate::stats::contact::{
    engagement_height, fit_beta, fit_curvature, select_rule, BetaFit, CompositeRule, CurvatureFit,
};
use crate::stats::roughness::Roughness;
use crate::stats::summary::{summarize, Summary};
use reduce::{compression_curve, reduce_friction, reduce_traction, FrictionResult, TractionPoint};

/// How bad a problem is: a file (or catalog row) rejected as a whole, or a rejected part
/// of a file or a data-quality note. Written as `error` / `warning` in the `rejects` table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Severity {
    Error,
    Warning,
}

impl Severity {
    /// The `rejects.severity` value.
    pub fn as_str(self) -> &'static str {
        match self {
            Severity::Error => "error",
            Severity::Warning => "warning",
        }
    }
}

impl std::fmt::Display for Severity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One problem: a rejected file ([`Severity::Error`]) or a rejected part of a file or a
/// data-quality note ([`Severity::Warning`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Reject {
    pub file: String,
    pub line: Option<usize>,
    pub entry: Option<String>,
    pub field: Option<String>,
    pub reason: String,
    pub severity: Severity,
}

/// Longest reject reason kept (characters); readers already bound what they quote.
pub const MAX_REASON_CHARS: usize = 400;

/// Natural order of ids: runs of ASCII digits compare as numbers ("web2" < "web10").
pub fn natural_cmp(a: &str, b: &str) -> std::cmp::Ordering {
    let (mut x, mut y) = (a.as_bytes(), b.as_bytes());
    loop {
        match (x.first(), y.first()) {
            (None, None) => return a.cmp(b),
            (None, _) => return std::cmp::Ordering::Less,
            (_, None) => return std::cmp::Ordering::Greater,
            (Some(p), Some(q)) if p.is_ascii_digit() && q.is_ascii_digit() => {
                let dx = x.iter().take_while(|c| c.is_ascii_digit()).count();
                let dy = y.iter().take_while(|c| c.is_ascii_digit()).count();
                let (nx, ny) = (trim_zeros(&x[..dx]), trim_zeros(&y[..dy]));
                let o = nx.len().cmp(&ny.len()).then_with(|| nx.cmp(ny));
                if o != std::cmp::Ordering::Equal {
                    return o;
                }
                x = &x[dx..];
                y = &y[dy..];
            }
            (Some(p), Some(q)) => {
                if p != q {
                    return p.cmp(q);
                }
                x = &x[1..];
                y = &y[1..];
            }
        }
    }
}

fn trim_zeros(d: &[u8]) -> &[u8] {
    let k = d.iter().take_while(|&&c| c == b'0').count();
    &d[k.min(d.len().saturating_sub(1))..]
}

pub fn bounded(reason: String) -> String {
    if reason.chars().count() <= MAX_REASON_CHARS {
        reason
    } else {
        let mut r: String = reason.chars().take(MAX_REASON_CHARS).collect();
        r.push_str("...");
        r
    }
}

impl Reject {
    /// A rejected file or part of one; `file` is its path relative to the dataset root.
    pub fn from_error(file: String, e: &IngestError) -> Self {
        Self {
            file,
            line: e.line,
            entry: e.entry.clone(),
            field: e.field.clone(),
            reason: bounded(e.kind.to_string()),
            severity: Severity::Error,
        }
    }
    /// An error about a whole file or folder (no line, no archive entry), at `field` when
    /// one is at fault; the reason is bounded.
    pub fn error(file: String, field: Option<&str>, reason: String) -> Self {
        Self {
            file,
            line: None,
            entry: None,
            field: field.map(str::to_string),
            reason: bounded(reason),
            severity: Severity::Error,
        }
    }
    /// A rejected part of a file or a data-quality note.
    pub fn warning(file: &str, line: Option<usize>, reason: String) -> Self {
        Self {
            file: file.to_string(),
            line,
            entry: None,
            field: None,
            reason,
            severity: Severity::Warning,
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

/// The logged or design conditions of one test point: the quantities a diagnosis may
/// offer as a cause (none is derived from a measured μd).
#[derive(Debug, Clone, PartialEq)]
pub struct Conditions {
    /// Exit-tension set point (N/m).
    pub exit_tension: f64,
    /// Ambient temperature (°C).
    pub temperature_c: Option<f64>,
    /// Relative humidity (%).
    pub rh_pct: Option<f64>,
    /// Barometric pressure (Pa).
    pub pressure_pa: Option<f64>,
    /// Test date (ISO 8601).
    pub date: String,
    pub operator: Option<String>,
    /// Web width the air sees (m).
    pub web_width_m: f64,
}

impl TractionRow {
    /// The point's conditions, as its log header states them.
    pub fn conditions(&self) -> Conditions {
        Conditions {
            exit_tension: self.exit_tension_setpoint,
            temperature_c: self.temperature_c,
            rh_pct: self.rh_pct,
            pressure_pa: Some(self.barometric_pressure_pa),
            date: self.date.clone(),
            operator: self.operator.clone(),
            web_width_m: self.web_width_m,
        }
    }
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
            .filter(|r| r.severity == Severity::Error)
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

/// A friction log reduced to its strip row (None: no steady sliding part).
pub fn friction_strip(log: &FrictionLog, file: String) -> Option<FrictionStrip> {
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
    log: &TractionLog,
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

/// Location means and per-surface summaries (Table 3) from the roughness samples.
pub fn summarize_roughness(m: &mut Measurements) {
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

/// β per compression stack and pooled per web, with α from the roughness rule.
pub fn fit_compliance(m: &mut Measurements, logs: Vec<(String, CompressionLog)>) {
    let mut by_web: BTreeMap<String, Vec<(String, CompressionLog)>> = BTreeMap::new();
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
