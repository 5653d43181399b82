//! `webtraction run`: every stage over a dataset, recomputing only what changed, and
//! publishing the tables as one generation (`output::generation`).
//!
//! Stages, in order: ingest and measure (read every file, reduce it: one function,
//! [`super::ingest::measure_files`]), fit and predict ([`crate::fit::study::run`], per
//! web). A stage is either per web (its rows for one web depend only on that web's files,
//! the roller's maps and the catalogs) or dataset-wide (it needs every web's results,
//! like a leave-one-web-out diagnosis): see [`StageId::scope`]. A dataset-wide stage
//! plugs in as one more [`StageId`] with its tables; with one in the run, any change
//! recomputes every web.
//!
//! Incremental rule. Every input file belongs to a *unit*: the web or surface its
//! folder names (`traction/web5/...` → `web5`), or `""` for the catalogs and files
//! outside the layout. What every unit depends on — the program (its executable's
//! SHA-256), the merged pipeline settings, the stage list, the catalogs and the roller's
//! maps — forms the shared fingerprint: when it changes, or with `--full`, everything is
//! recomputed. Otherwise a unit whose own files changed (added, edited, removed) is
//! recomputed with the roller's maps and the catalogs; every other unit's rows are taken
//! from the previous generation's tables (`output::merge`). Nothing changed: no work.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;
use sha2::{Digest, Sha256};
use thiserror::Error;

use super::dataset::{id_of_web_folder, relative, role_of_names, scan, web_folder, FileRole};
use super::ingest::measure_files;
use super::manifest::{self, Manifest};
use super::progress::{Progress, Stage};
use crate::config::pipeline::{hex, Pipeline};
use crate::diagnose::memo::Memo;
use crate::fit::study::{Study, StudyConfig};
use crate::ingest::error::quote;
use crate::measure::{Measurements, Reject, Severity};
use crate::output::generation::{
    test_hold, Generation, OutDir, PublishError, MANIFEST, MEMO, REPORT, VALIDATION,
};
use crate::output::merge::{merge, unit_column, MergeError};
use crate::output::parquet::{ColumnData, OutputError, Table};
use crate::output::provenance::Provenance;
use crate::output::schema::natural_cmp;
use crate::units::longest_first;

/// The stages a run can include.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StageId {
    /// Read every file and reduce it: roughness, compliance, friction, traction points.
    Measure,
    /// Fit α, β per web, the μ0 study, predictions and loss speeds.
    Fit,
    /// What the baseline gets wrong on the whole dataset: residuals, the catalogue of
    /// extensions fitted and compared out of sample, the named cause.
    Diagnose,
}

/// Whether a stage's rows for one web depend only on that web.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scope {
    PerWeb,
    Dataset,
}

impl StageId {
    pub fn name(self) -> &'static str {
        match self {
            StageId::Measure => "measure",
            StageId::Fit => "fit",
            StageId::Diagnose => "diagnose",
        }
    }
    pub fn scope(self) -> Scope {
        match self {
            StageId::Measure | StageId::Fit => Scope::PerWeb,
            StageId::Diagnose => Scope::Dataset,
        }
    }
}

/// Every stage, in order (what `run` does).
pub const ALL_STAGES: &[StageId] = &[StageId::Measure, StageId::Fit, StageId::Diagnose];

/// Tables of dataset-wide stages: recomputed whole by every run that computes (their
/// rows depend on every web), never merged with the previous generation's.
pub const DATASET_TABLES: &[&str] = &[
    "diagnosis",
    "diagnosis_candidates",
    "residuals",
    "next_tests",
];

#[derive(Debug, Error)]
pub enum RunError {
    /// Dataset path wrong, not a dataset, or empty (exit 2).
    #[error("{0}")]
    Dataset(String),
    /// The output could not be written (exit 3).
    #[error(transparent)]
    Publish(#[from] PublishError),
    #[error(transparent)]
    Merge(#[from] MergeError),
    /// A table could not be built (a declaration and its rows disagree: a bug).
    #[error(transparent)]
    Table(#[from] OutputError),
    /// A setting that the dataset contradicts (an override for a web it lacks; exit 2).
    #[error(transparent)]
    Settings(#[from] crate::config::pipeline::PipelineError),
    /// The output folder is the wrong one for this run (inside the dataset, or holding a
    /// wider command's tables); nothing was done (exit 2).
    #[error("{0}")]
    Refused(String),
}

pub struct RunRequest<'a> {
    pub dataset: PathBuf,
    pub out: PathBuf,
    pub pipeline: &'a Pipeline,
    pub stages: Vec<StageId>,
    pub full: bool,
    /// Worker threads in use (recorded in the manifest).
    pub jobs: usize,
    /// Bytes the height maps being read at once may use (None: the machine default).
    pub memory_budget: Option<u64>,
}

/// What a run did.
pub struct RunOutcome {
    /// Nothing changed since the current generation: nothing was computed or written.
    pub nothing_to_do: bool,
    pub generation: u64,
    /// The published generation folder.
    pub dir: PathBuf,
    /// The tables as published (all units).
    pub tables: Vec<Table>,
    pub inputs: usize,
    pub full: bool,
    pub reason: String,
    pub recomputed: Vec<String>,
    pub reused: Vec<String>,
    /// Solves this run did and how many of them failed.
    pub solves: usize,
    pub failed_solves: usize,
    /// Results of the diagnosis answered by the previous run's memo (`diagnose::memo`):
    /// the tester's readings under a candidate and the webs' baseline starts.
    pub memo_readings: usize,
    /// Stale files and folders of earlier runs that were removed.
    pub cleaned: Vec<String>,
    pub wall_s: f64,
    /// What is wrong in the published set.
    pub problems: manifest::Problems,
    /// The tables of the published set, in the order they were written.
    pub table_names: Vec<String>,
}

/// Count what is wrong in a set of tables.
pub fn problems(tables: &[Table]) -> manifest::Problems {
    let mut p = manifest::Problems::default();
    if let (Some(ColumnData::Str(sev)), Some(ColumnData::Str(file))) = (
        column(tables, "rejects", "severity"),
        column(tables, "rejects", "file"),
    ) {
        let (mut files, mut webs) = (BTreeSet::new(), BTreeSet::new());
        for (s, f) in sev.iter().zip(file) {
            match s.as_deref() {
                Some("error") => match f.as_deref().and_then(id_of_web_folder) {
                    Some(web) => {
                        webs.insert(web.to_string());
                    }
                    None => {
                        files.insert(f.clone());
                    }
                },
                Some("warning") => p.warnings += 1,
                _ => {}
            }
        }
        p.rejected_files = files.len();
        p.unfitted_webs = webs.len();
    }
    if let Some(ColumnData::I64(v)) = column(tables, "contact_fits", "failed_solves") {
        p.failed_solves += v.iter().flatten().sum::<i64>().max(0) as usize;
    }
    if let Some(ColumnData::Bool(v)) = column(tables, "traction_predictions", "converged") {
        p.failed_solves += v.iter().filter(|c| **c == Some(false)).count();
    }
    p
}

const LAYOUT: [&str; 5] = [
    "catalog",
    "roughness",
    "compression",
    "friction",
    "traction",
];

fn looks_like_dataset(p: &Path) -> bool {
    LAYOUT.iter().any(|d| p.join(d).is_dir())
}

/// Check that `root` is a dataset folder; when it is one level off (a folder holding
/// datasets, or a folder inside one), say which path was meant.
pub fn check_dataset(root: &Path) -> Result<(), RunError> {
    let d = root.display();
    if !root.exists() {
        return Err(RunError::Dataset(format!("{d}: no such dataset folder")));
    }
    if !root.is_dir() {
        return Err(RunError::Dataset(format!(
            "{d}: is a file; --dataset takes a dataset folder"
        )));
    }
    if looks_like_dataset(root) {
        return Ok(());
    }
    let expected = "catalog/, roughness/, compression/, friction/, traction/ (docs/formats.md)";
    let mut below: Vec<PathBuf> = std::fs::read_dir(root)
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .map(|e| e.path())
                .filter(|p| p.is_dir() && looks_like_dataset(p))
                .collect()
        })
        .unwrap_or_default();
    below.sort();
    if !below.is_empty() {
        let names: Vec<String> = below.iter().map(|p| p.display().to_string()).collect();
        return Err(RunError::Dataset(format!(
            "{d}: not a dataset folder but it holds {}: did you mean --dataset {}?",
            if names.len() == 1 {
                "one".to_string()
            } else {
                format!("{} datasets ({})", names.len(), names.join(", "))
            },
            names[0]
        )));
    }
    let abs = std::path::absolute(root).unwrap_or_else(|_| root.to_path_buf());
    if let Some(up) = abs
        .ancestors()
        .skip(1)
        .take(3)
        .find(|a| looks_like_dataset(a))
    {
        return Err(RunError::Dataset(format!(
            "{d}: is inside the dataset {}: did you mean --dataset {}?",
            up.display(),
            up.display()
        )));
    }
    Err(RunError::Dataset(format!(
        "{d}: not a dataset folder: expected {expected}"
    )))
}

/// The per-web settings against the dataset's web catalog, when it can be read (a
/// missing or rejected catalog is reported by the measure stage, and nothing is fitted).
pub fn check_settings(pipeline: &Pipeline, dataset: &Path) -> Result<(), RunError> {
    let path = dataset.join("catalog").join("webs.csv");
    if !path.symlink_metadata().is_ok_and(|m| m.is_file()) {
        return Ok(());
    }
    let Ok(c) = crate::ingest::logs::read_webs_catalog(&path) else {
        return Ok(());
    };
    let mut ids: Vec<String> = c
        .entries
        .iter()
        .map(|w| w.web_id.clone())
        .chain(c.duplicates.iter().map(|(id, _)| id.clone()))
        .collect();
    ids.sort_by(|a, b| natural_cmp(a, b));
    ids.dedup();
    pipeline.check_web_ids(&ids, &path.display().to_string())?;
    Ok(())
}

/// `p` made absolute with its existing part resolved (links, `..`), the rest appended.
fn resolved(p: &Path) -> PathBuf {
    let abs = std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    let mut existing = abs.as_path();
    let mut rest = Vec::new();
    loop {
        if let Ok(c) = existing.canonicalize() {
            return rest.iter().rev().fold(c, |acc: PathBuf, n| acc.join(n));
        }
        match (existing.parent(), existing.file_name()) {
            (Some(up), Some(name)) => {
                rest.push(name.to_os_string());
                existing = up;
            }
            _ => return abs,
        }
    }
}

/// Refuse an output folder inside the dataset (or the dataset itself): its generations,
/// lock and links would be read as inputs by the next run.
pub fn check_out_outside(dataset: &Path, out: &Path) -> Result<(), RunError> {
    let (ds, o) = (resolved(dataset), resolved(out));
    if o.starts_with(&ds) {
        return Err(RunError::Refused(format!(
            "{}: the output folder is inside the dataset {}: its tables, generations and lock would be read as inputs by the next run; choose an output folder outside the dataset",
            out.display(),
            dataset.display()
        )));
    }
    Ok(())
}

/// Refuse to publish into a folder whose current set holds the tables of stages this
/// run does not compute (`ingest` into a `run` folder): publishing would drop them.
fn check_not_narrower(out: &OutDir, stages: &[String]) -> Result<(), RunError> {
    let Some(dir) = out.current() else {
        return Ok(());
    };
    let Some(m) = Manifest::read(&dir.join(MANIFEST)) else {
        return Ok(());
    };
    let missing: Vec<&str> = m
        .stages
        .iter()
        .filter(|s| !stages.contains(s))
        .map(String::as_str)
        .collect();
    if missing.is_empty() {
        return Ok(());
    }
    Err(RunError::Refused(format!(
        "{}: holds generation {} of a run with the stages {} ({} tables); this command computes {} only, and publishing here would remove the tables of {}: nothing was done. Give another --out, or run a command with those stages (`webtraction run` has them all)",
        out.root().display(),
        m.generation,
        m.stages.join(", "),
        m.tables.len(),
        stages.join(", "),
        missing.join(", ")
    )))
}

/// Every file of the dataset, checked not to be empty.
pub fn scan_dataset(root: &Path) -> Result<Vec<(PathBuf, FileRole)>, RunError> {
    check_dataset(root)?;
    let files = scan(root)
        .map_err(|e| RunError::Dataset(format!("{}: cannot read: {e}", root.display())))?;
    let measured = files.iter().any(|(_, r)| {
        matches!(
            r,
            FileRole::HeightMap { .. }
                | FileRole::Compression { .. }
                | FileRole::Friction { .. }
                | FileRole::Traction { .. }
        )
    });
    if !measured {
        return Err(RunError::Dataset(format!(
            "{}: empty dataset: no measurement files under roughness/, compression/, friction/ or traction/ ({} other files)",
            root.display(),
            files.len()
        )));
    }
    Ok(files)
}

/// The unit a file belongs to (see the module doc).
pub fn unit_of_role(role: &FileRole) -> String {
    match role {
        FileRole::HeightMap { surface_id, .. } => surface_id.clone(),
        FileRole::Compression { web_id }
        | FileRole::Friction { web_id }
        | FileRole::Traction { web_id } => web_id.clone(),
        FileRole::WebCatalog
        | FileRole::RollerCatalog
        | FileRole::Unexpected
        | FileRole::NotRegular(_)
        | FileRole::Unreadable(_) => String::new(),
    }
}

/// The unit of a dataset-relative path (as in the `file` column of `rejects`): a file's,
/// or the web a web folder (`friction/web3/`) names.
pub fn unit_of_path(rel: &str) -> String {
    if let Some(id) = id_of_web_folder(rel) {
        return id.to_string();
    }
    let names: Vec<&str> = rel.split('/').collect();
    unit_of_role(&role_of_names(&names))
}

use super::ingest::sha256_file;

fn fingerprint<'a>(lines: impl Iterator<Item = (&'a String, &'a String)>) -> String {
    let mut h = Sha256::new();
    for (k, v) in lines {
        h.update(k.as_bytes());
        h.update(b"\t");
        h.update(v.as_bytes());
        h.update(b"\n");
    }
    hex(&h.finalize())
}

/// A web's share of the measurements: its own rows, the rollers' and the catalogs.
fn web_view(m: &Measurements, web: &str, rollers: &BTreeSet<String>) -> Measurements {
    let keep = |id: &str| id == web || rollers.contains(id);
    let mut v = m.clone();
    v.samples.retain(|s| keep(&s.surface_id));
    v.locations.retain(|s| keep(&s.surface_id));
    v.surfaces.retain(|s| keep(&s.surface_id));
    v.compliance.retain(|c| c.web_id == web);
    v.friction.retain(|f| f.web_id == web);
    v.traction.retain(|t| t.web_id == web);
    v.rejects.clear();
    v
}

/// Per-web studies, concatenated in the order given.
fn concat_studies(parts: Vec<Study>) -> Study {
    let mut s = Study::default();
    for p in parts {
        s.engagement.extend(p.engagement);
        s.fits.extend(p.fits);
        s.sensitivity.extend(p.sensitivity);
        s.surface.extend(p.surface);
        s.predictions.extend(p.predictions);
        s.loss_speeds.extend(p.loss_speeds);
        s.transfer.extend(p.transfer);
        s.solves += p.solves;
        s.failed_solves += p.failed_solves;
    }
    s
}

/// What one computation produced.
struct Computed {
    tables: Vec<Table>,
    solves: usize,
    failed_solves: usize,
}

/// What one computation reads and which units it recomputes.
struct Plan<'a> {
    req: &'a RunRequest<'a>,
    /// Every file of the dataset with its role.
    files: &'a [(PathBuf, FileRole)],
    /// Every input's SHA-256 by its path relative to the dataset.
    hashes: &'a BTreeMap<String, String>,
    /// The rollers of the roller catalog.
    rollers: &'a BTreeSet<String>,
    recompute: BTreeSet<String>,
    /// The previous generation's folder to merge with; None: a full run.
    prev: Option<&'a Path>,
    /// The diagnosis's predictions, from the previous generation when it was computed
    /// by the same program and settings.
    memo: &'a Memo,
}

/// Run the stages for the units the plan recomputes and merge with its previous
/// generation.
fn compute(plan: &Plan, progress: &Progress) -> Result<Computed, RunError> {
    let req = plan.req;
    let (mut m, partial) = measure_stage(plan, progress)?;
    let cfg = req.pipeline.study();
    let prov = match (&req.pipeline.path, &req.pipeline.file_sha256) {
        (Some(_), Some(sha)) => Provenance::with_pipeline_hash(&req.pipeline.label(), sha),
        _ => Provenance::without_pipeline(),
    }
    .inputs(&m.inputs)
    .config(crate::tables::config_json(&cfg));
    // The diagnosis depends on every web: measure the whole dataset when only some units
    // were recomputed (measuring is cheap; the fits of unchanged webs are not redone, the
    // diagnosis makes its own). It runs beside the fits: neither reads the other's work.
    let (fitted, diagnosed) = rayon::join(
        || {
            req.stages
                .contains(&StageId::Fit)
                .then(|| fit_stage(plan, &m, &cfg, &prov, progress))
                .transpose()
        },
        || -> Result<Option<Diagnosed>, RunError> {
            if !req.stages.contains(&StageId::Diagnose) {
                return Ok(None);
            }
            let whole;
            let all = if partial {
                let mut read = measure(plan, plan.files.to_vec())?;
                read.inputs = plan.hashes.clone();
                whole = read;
                &whole
            } else {
                &m
            };
            diagnose_stage(plan, all, &cfg, &prov, progress).map(Some)
        },
    );
    let (mut solves, mut failed_solves) = (0, 0);
    let mut fit_tables = Vec::new();
    if let Some((fitted, left_out)) = fitted? {
        m.rejects.extend(left_out);
        solves = fitted.solves;
        failed_solves = fitted.failed_solves;
        fit_tables = fitted.tables;
    }
    let mut dataset_tables = Vec::new();
    if let Some(diagnosed) = diagnosed? {
        solves += diagnosed.computed.solves;
        failed_solves += diagnosed.computed.failed_solves;
        dataset_tables = diagnosed.computed.tables;
        m.rejects
            .extend(diagnosis_skips(&m, &diagnosed.skipped_webs));
    }
    let mut tables = crate::pipeline::ingest::tables(&m, &prov)?;
    tables.extend(fit_tables);
    test_hold("computed");
    let mut merged = dataset_tables;
    merged.extend(merge_tables(plan, &tables)?);
    Ok(Computed {
        tables: merged,
        solves,
        failed_solves,
    })
}

/// Read and reduce `files` of the plan's dataset.
fn measure(plan: &Plan, files: Vec<(PathBuf, FileRole)>) -> Result<Measurements, RunError> {
    let root = &plan.req.dataset;
    let opts = crate::stats::roughness::FeatureOptions::default();
    let budget = crate::ingest::MemoryBudget::from_option(plan.req.memory_budget);
    measure_files(root, files, &opts, &budget)
        .map_err(|e| RunError::Dataset(format!("{}: {e}", root.display())))
}

/// The measurements of the recomputed units' files (with every input of the dataset in
/// their provenance), and whether those are only some of the dataset's files.
fn measure_stage(plan: &Plan, progress: &Progress) -> Result<(Measurements, bool), RunError> {
    let subset: Vec<(PathBuf, FileRole)> = plan
        .files
        .iter()
        .filter(|(_, r)| plan.recompute.contains(&unit_of_role(r)))
        .cloned()
        .collect();
    let bar = progress.stage("measure", None, "");
    bar.message(format!("{} files", subset.len()));
    let n = subset.len();
    let mut m = measure(plan, subset)?;
    // Provenance names every input of the dataset, not only those read this time.
    let read = std::mem::take(&mut m.inputs);
    m.inputs = plan.hashes.clone();
    m.inputs.extend(read);
    bar.finish(&format!(
        "{} files read, {} height maps, {} traction points",
        n,
        m.samples.len(),
        m.traction.len()
    ));
    Ok((m, n != plan.files.len()))
}

/// The fits of the recomputed webs, their predictions and profiles; what the fits leave
/// out is returned beside them (the rows of `rejects`).
fn fit_stage(
    plan: &Plan,
    m: &Measurements,
    cfg: &StudyConfig,
    prov: &Provenance,
    progress: &Progress,
) -> Result<(Computed, Vec<Reject>), RunError> {
    // What the fits may use; what they leave out is in `rejects`.
    let (view, mut left_out) = crate::pipeline::fit::fit_view(m, &cfg.fit);
    let mut webs: Vec<String> = view
        .webs
        .iter()
        .map(|w| w.web_id.clone())
        .filter(|w| plan.recompute.contains(w))
        .collect();
    webs.sort_by(|a, b| natural_cmp(a, b));
    webs.dedup();
    let bar = progress.stage("fit", Some(webs.len() as u64), "webs");
    // Longest first: a web's fit costs about its traction points.
    let parts: Vec<Study> = longest_first(
        &webs,
        |w| view.traction.iter().filter(|t| &t.web_id == w).count() as f64,
        |w| {
            let s = crate::fit::study::run(&web_view(&view, w, plan.rollers), cfg);
            bar.inc();
            s
        },
    );
    let mut study = concat_studies(parts);
    left_out.extend(crate::pipeline::fit::drop_unfitted(&view, &mut study));
    bar.finish(&format!(
        "{} webs fitted, {} solves ({} failed)",
        study.fits.len(),
        study.solves,
        study.failed_solves
    ));
    let mut tables = crate::pipeline::fit::tables(&view, &study, cfg, prov)?;
    // Clearance and pressure profiles of each web at its fitted parameters (the
    // report's Fig. 2 panel).
    let bar = progress.stage("profiles", None, "");
    let profiles = crate::fit::web_profiles::web_profiles(&view, &study, cfg);
    tables.extend(crate::tables::profile_tables(&profiles, prov)?);
    bar.finish("profiles solved");
    Ok((
        Computed {
            tables,
            solves: study.solves,
            failed_solves: study.failed_solves,
        },
        left_out,
    ))
}

/// The diagnosis of the whole dataset `all` (the same webs and points as the fits).
fn diagnose_stage(
    plan: &Plan,
    all: &Measurements,
    cfg: &StudyConfig,
    prov: &Provenance,
    progress: &Progress,
) -> Result<Diagnosed, RunError> {
    let root = &plan.req.dataset;
    let (m_all, _) = crate::pipeline::fit::fit_view(all, &cfg.fit);
    let bar = progress.stage("diagnose", None, "");
    let d =
        crate::diagnose::run_memoised(&m_all, cfg, &plan.req.pipeline.config.diagnose, plan.memo)
            .map_err(|e| RunError::Dataset(format!("{}: diagnosis: {e}", root.display())))?;
    bar.finish(&format!(
        "{} webs, {} points, {} solves ({} failed)",
        d.webs, d.points, d.solves, d.failed_solves
    ));
    Ok(Diagnosed {
        computed: Computed {
            tables: crate::tables::diagnosis_tables(&d, prov)?,
            solves: d.solves,
            failed_solves: d.failed_solves,
        },
        skipped_webs: d.skipped_webs,
    })
}

/// What the diagnosis stage computed, and the webs it left out.
struct Diagnosed {
    computed: Computed,
    skipped_webs: Vec<String>,
}

/// A warning for each web the diagnosis left out that no earlier stage already rejected
/// (a web the fits could not fit has its error row).
fn diagnosis_skips(m: &Measurements, skipped: &[String]) -> Vec<Reject> {
    skipped
        .iter()
        .filter(|w| {
            let folder = web_folder("traction", w);
            !m.rejects
                .iter()
                .any(|r| r.file == folder && r.severity == Severity::Error)
        })
        .map(|w| {
            Reject::warning(
                &web_folder("traction", w),
                None,
                format!(
                    "web {} is in the fit tables but not in the diagnosis tables: the diagnosis's baseline sweep (its coarser α, β grid, `[diagnose] grid_points`) solved no grid point at every test point of this web, so no start for its fits exists; a finer `[diagnose] grid_points` or a wider α, β range may find one",
                    quote(w)
                ),
            )
        })
        .collect()
}

/// The per-unit tables merged with the previous generation's, unit by unit.
fn merge_tables(plan: &Plan, tables: &[Table]) -> Result<Vec<Table>, RunError> {
    let unit_of = |key: &'static str| -> Box<dyn Fn(&str) -> String> {
        if key == "file" {
            Box::new(unit_of_path)
        } else {
            Box::new(|s: &str| s.to_string())
        }
    };
    let mut merged = Vec::new();
    for t in tables {
        let key = unit_column(t).ok_or_else(|| MergeError::NoUnit {
            table: t.name.clone(),
        })?;
        let p = plan.prev.map(|d| d.join(format!("{}.parquet", t.name)));
        merged.push(merge(t, p.as_deref(), &plan.recompute, &*unit_of(key))?);
    }
    Ok(merged)
}

fn executable_sha256() -> String {
    program_identity(std::env::current_exe().ok().and_then(|p| sha256_file(&p)))
}

/// What an executable that could not be read is called in place of its SHA-256.
const UNHASHED: &str = "unhashed";

/// The program's identity in the fingerprints: its executable's SHA-256, or, when that
/// could not be read, a name of this run alone, so that no earlier table or memo is taken
/// as the work of the same program.
fn program_identity(sha256: Option<String>) -> String {
    static RUNS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    sha256.unwrap_or_else(|| {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos());
        let run = RUNS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        format!("{UNHASHED}-{}-{nanos}-{run}", std::process::id())
    })
}

/// Rows per unit of each table.
fn rows_per_unit(tables: &[Table]) -> BTreeMap<String, BTreeMap<String, usize>> {
    let mut out: BTreeMap<String, BTreeMap<String, usize>> = BTreeMap::new();
    for t in tables {
        let Some(key) = unit_column(t) else { continue };
        if let Some(ColumnData::Str(v)) = t.columns.iter().find(|c| c.name == key).map(|c| &c.data)
        {
            for s in v {
                let s = s.as_deref().unwrap_or("");
                let u = if key == "file" {
                    unit_of_path(s)
                } else {
                    s.to_string()
                };
                *out.entry(u).or_default().entry(t.name.clone()).or_default() += 1;
            }
        }
    }
    out
}

/// Every input's SHA-256 by its path relative to the dataset, and the executable's.
fn hash_inputs(
    root: &Path,
    files: &[(PathBuf, FileRole)],
    progress: &Progress,
) -> (BTreeMap<String, String>, String) {
    let bar = progress.stage("hash", Some(files.len() as u64), "files");
    let (hashed, exe) = rayon::join(
        || {
            files
                .par_iter()
                .map(|(p, role)| {
                    // A FIFO, device or symlink is never opened (it could block or lead
                    // outside the dataset); it is reported by the measure stage.
                    let h = match role {
                        FileRole::NotRegular(_) => "not-a-regular-file".into(),
                        _ => sha256_file(p).unwrap_or_else(|| "unreadable".into()),
                    };
                    bar.inc();
                    (relative(root, p), h)
                })
                .collect::<Vec<_>>()
        },
        executable_sha256,
    );
    bar.finish(&format!("{} inputs", files.len()));
    (hashed.into_iter().collect(), exe)
}

/// The dataset's files by unit of recomputation.
struct Units {
    /// The rollers of the roller catalog (their maps feed every unit).
    rollers: BTreeSet<String>,
    /// Per unit ("" for the dataset's own files), its files and their hashes.
    files: BTreeMap<String, BTreeMap<String, String>>,
    /// The files every unit depends on (catalogs, the rollers' maps) and their hashes.
    shared: BTreeMap<String, String>,
    /// Each file's unit.
    of_file: BTreeMap<String, String>,
}

impl Units {
    fn new(root: &Path, files: &[(PathBuf, FileRole)], hashes: &BTreeMap<String, String>) -> Self {
        let rollers: BTreeSet<String> = files
            .iter()
            .find(|(_, r)| *r == FileRole::RollerCatalog)
            .and_then(|(p, _)| crate::ingest::read_rollers(p).ok())
            .map(|v| v.into_iter().map(|r| r.roller_id).collect())
            .unwrap_or_default();
        let mut unit_files: BTreeMap<String, BTreeMap<String, String>> = BTreeMap::new();
        let mut shared: BTreeMap<String, String> = BTreeMap::new();
        let mut units_of_file: BTreeMap<String, String> = BTreeMap::new();
        for (p, role) in files {
            let rel = relative(root, p);
            let h = hashes.get(&rel).cloned().unwrap_or_default();
            let u = unit_of_role(role);
            if matches!(role, FileRole::WebCatalog | FileRole::RollerCatalog)
                || rollers.contains(&u)
            {
                shared.insert(rel.clone(), h.clone());
            }
            unit_files
                .entry(u.clone())
                .or_default()
                .insert(rel.clone(), h);
            units_of_file.insert(rel, u);
        }
        unit_files.entry(String::new()).or_default();
        Units {
            rollers,
            files: unit_files,
            shared,
            of_file: units_of_file,
        }
    }
}

/// What a unit's earlier rows depend on: the shared fingerprint (program, settings,
/// stages, shared files) and each unit's own.
struct Fingerprints {
    exe: String,
    settings: String,
    stages: Vec<String>,
    shared: String,
    units: BTreeMap<String, String>,
}

impl Fingerprints {
    fn new(req: &RunRequest, exe: String, stages: Vec<String>, units: &Units) -> Self {
        let settings = req.pipeline.effective_sha256();
        let mut head: BTreeMap<String, String> = BTreeMap::new();
        head.insert("program.version".into(), env!("CARGO_PKG_VERSION").into());
        head.insert("program.executable_sha256".into(), exe.clone());
        head.insert("pipeline.settings_sha256".into(), settings.clone());
        head.insert("stages".into(), stages.join(","));
        let shared = fingerprint(head.iter().chain(units.shared.iter()));
        let per_unit = units
            .files
            .iter()
            .map(|(u, f)| (u.clone(), fingerprint(f.iter())))
            .collect();
        Fingerprints {
            exe,
            settings,
            stages,
            shared,
            units: per_unit,
        }
    }
}

/// Why everything is recomputed (None: only the changed units) and the units whose own
/// files changed; None when nothing changed since `prev`.
fn what_changed(
    req: &RunRequest,
    prev: Option<&(PathBuf, Manifest)>,
    prev_complete: Option<&(PathBuf, Manifest)>,
    fp: &Fingerprints,
    all_units: &BTreeSet<String>,
) -> Option<(Option<String>, BTreeSet<String>)> {
    match prev_complete {
        _ if req.full => Some((Some("--full".into()), BTreeSet::new())),
        None => Some((
            Some(if prev.is_some() {
                "the current tables are incomplete".into()
            } else {
                "no earlier results in this folder".into()
            }),
            BTreeSet::new(),
        )),
        Some((_, m)) => {
            let why = if fp.exe.starts_with(UNHASHED) {
                Some("the program's executable could not be read to fingerprint it".to_string())
            } else if m.program.executable_sha256 != fp.exe
                || m.program.version != env!("CARGO_PKG_VERSION")
            {
                Some("the program changed".to_string())
            } else if m.pipeline.settings_sha256 != fp.settings {
                Some("the pipeline settings changed".into())
            } else if m.stages != fp.stages {
                Some("the stages changed".into())
            } else if m.shared_fingerprint != fp.shared {
                Some("a catalog or the roller's maps changed".into())
            } else {
                None
            };
            let changed: BTreeSet<String> = all_units
                .iter()
                .filter(|u| m.units.get(*u).map(|x| &x.fingerprint) != fp.units.get(*u))
                .cloned()
                .collect();
            match why {
                None if changed.is_empty() => None,
                why => Some((why, changed)),
            }
        }
    }
}

/// The manifest's units (each with the generation that computed its rows) and the units
/// recomputed and reused, in natural order.
fn manifest_units(
    fp: &Fingerprints,
    units: &Units,
    recompute: &BTreeSet<String>,
    generation: u64,
    prev: Option<&(PathBuf, Manifest)>,
    tables: &[Table],
) -> (BTreeMap<String, manifest::Unit>, Vec<String>, Vec<String>) {
    let rows = rows_per_unit(tables);
    let prev_units = prev.map(|(_, m)| m.units.clone()).unwrap_or_default();
    let mut out = BTreeMap::new();
    let mut reused = Vec::new();
    let mut recomputed = Vec::new();
    for (u, print) in &fp.units {
        let again = recompute.contains(u);
        let computed_in = if again {
            generation
        } else {
            prev_units.get(u).map_or(generation, |x| x.computed_in)
        };
        if !u.is_empty() {
            if again {
                recomputed.push(u.clone());
            } else {
                reused.push(u.clone());
            }
        }
        out.insert(
            u.clone(),
            manifest::Unit {
                fingerprint: print.clone(),
                files: units.files.get(u).map_or(0, |f| f.len()),
                computed_in,
                rows: rows.get(u).cloned().unwrap_or_default(),
            },
        );
    }
    recomputed.sort_by(|a, b| natural_cmp(a, b));
    reused.sort_by(|a, b| natural_cmp(a, b));
    (out, recomputed, reused)
}

/// The manifest's inputs: each file's hash, its unit and the units it feeds.
fn manifest_inputs(
    hashes: &BTreeMap<String, String>,
    fp: &Fingerprints,
    units: &Units,
) -> BTreeMap<String, manifest::Input> {
    let every: Vec<String> = {
        let mut v: Vec<String> = fp.units.keys().filter(|u| !u.is_empty()).cloned().collect();
        v.sort_by(|a, b| natural_cmp(a, b));
        v
    };
    hashes
        .iter()
        .map(|(rel, h)| {
            let u = units.of_file.get(rel).cloned().unwrap_or_default();
            let feeds = if units.shared.contains_key(rel) {
                every.clone()
            } else if u.is_empty() {
                Vec::new()
            } else {
                vec![u.clone()]
            };
            (
                rel.clone(),
                manifest::Input {
                    sha256: h.clone(),
                    unit: u,
                    feeds,
                },
            )
        })
        .collect()
}

/// The manifest's tables: file, rows and unit column of each.
fn manifest_tables(tables: &[Table]) -> BTreeMap<String, manifest::TableInfo> {
    tables
        .iter()
        .map(|t| {
            (
                t.name.clone(),
                manifest::TableInfo {
                    file: format!("{}.parquet", t.name),
                    rows: t.columns.first().map_or(0, |c| c.data.len()),
                    unit_column: unit_column(t).unwrap_or("").to_string(),
                },
            )
        })
        .collect()
}

/// Write the tables, the report and the validation text into the generation. The
/// report and the text come from the published (merged) tables, so an incremental run
/// renders the same page as a full one.
fn write_results(
    gen: &mut Generation,
    req: &RunRequest,
    tables: &[Table],
    bar: &Stage,
) -> Result<(), RunError> {
    for (k, t) in tables.iter().enumerate() {
        gen.write_table(t)?;
        bar.inc();
        test_hold(&format!("table-{}", k + 1));
    }
    let mut results = crate::report::RunResults::new(&req.pipeline.name(), tables.to_vec());
    results
        .facts
        .push(("dataset".into(), req.dataset.display().to_string()));
    gen.write_file(REPORT, crate::report::render(&results).as_bytes())?;
    if let Ok(md) = crate::report::validation::markdown(&results) {
        gen.write_file(VALIDATION, md.as_bytes())?;
    }
    bar.inc();
    Ok(())
}

/// The outcome of a run that found nothing new since generation `m` (in `dir`).
fn nothing_new(
    dir: PathBuf,
    m: Manifest,
    inputs: usize,
    cleaned: Vec<String>,
    t0: Instant,
) -> RunOutcome {
    RunOutcome {
        nothing_to_do: true,
        generation: m.generation,
        dir,
        tables: Vec::new(),
        inputs,
        full: false,
        reason: "nothing new".into(),
        recomputed: Vec::new(),
        memo_readings: 0,
        reused: m.units.keys().filter(|u| !u.is_empty()).cloned().collect(),
        solves: 0,
        failed_solves: 0,
        cleaned,
        wall_s: t0.elapsed().as_secs_f64(),
        problems: m.run.problems,
        table_names: m.tables.keys().cloned().collect(),
    }
}

/// The manifest of generation `generation`: the program, the pipeline, the stages and
/// the shared fingerprint beside the inputs, units, tables and the run.
fn run_manifest(
    req: &RunRequest,
    fp: &Fingerprints,
    generation: u64,
    inputs: BTreeMap<String, manifest::Input>,
    units: BTreeMap<String, manifest::Unit>,
    tables: BTreeMap<String, manifest::TableInfo>,
    run: manifest::RunInfo,
) -> Manifest {
    Manifest {
        format: manifest::FORMAT,
        generation,
        program: manifest::Program {
            version: env!("CARGO_PKG_VERSION").into(),
            executable_sha256: fp.exe.clone(),
        },
        pipeline: manifest::PipelineInfo {
            file: req.pipeline.path.as_ref().map(|_| req.pipeline.label()),
            file_sha256: req.pipeline.file_sha256.clone(),
            settings_sha256: fp.settings.clone(),
        },
        stages: fp.stages.clone(),
        dataset: req.dataset.display().to_string(),
        shared_fingerprint: fp.shared.clone(),
        inputs,
        units,
        tables,
        run,
    }
}

/// Every unit of the dataset now or of the previous generation.
fn every_unit(fp: &Fingerprints, prev: Option<&(PathBuf, Manifest)>) -> BTreeSet<String> {
    fp.units
        .keys()
        .cloned()
        .chain(prev.iter().flat_map(|(_, m)| m.units.keys().cloned()))
        .collect()
}

/// Why only some units are recomputed: the units whose files changed.
fn changed_reason(changed: &BTreeSet<String>) -> String {
    format!(
        "files changed in {}",
        changed
            .iter()
            .map(|u| if u.is_empty() { "(dataset)" } else { u })
            .collect::<Vec<_>>()
            .join(", ")
    )
}

/// The changed units with the rollers' and the dataset's own, which every web reads.
fn with_shared_units(changed: &BTreeSet<String>, rollers: &BTreeSet<String>) -> BTreeSet<String> {
    let mut r = changed.clone();
    r.extend(rollers.iter().cloned());
    r.insert(String::new());
    r
}

/// What a run computed, the units it recomputed, whether that was all of them and why.
struct Outcome {
    computed: Computed,
    recompute: BTreeSet<String>,
    full: bool,
    reason: String,
}

/// Compute the plan; when the previous tables cannot be merged with, compute every unit
/// of `all_units` instead.
fn compute_or_all(
    mut plan: Plan,
    all_units: &BTreeSet<String>,
    full: bool,
    reason: String,
    progress: &Progress,
) -> Result<Outcome, RunError> {
    match compute(&plan, progress) {
        Ok(computed) => Ok(Outcome {
            computed,
            recompute: plan.recompute,
            full,
            reason,
        }),
        Err(RunError::Merge(e)) if !full => {
            plan.recompute = all_units.clone();
            plan.prev = None;
            Ok(Outcome {
                computed: compute(&plan, progress)?,
                recompute: plan.recompute,
                full: true,
                reason: format!("earlier tables not reusable ({e})"),
            })
        }
        Err(e) => Err(e),
    }
}

/// The memo at `path` when it was written under `fingerprint`; an empty one otherwise
/// (missing, of other settings or damaged: a cache, it only costs time).
fn read_memo(path: &Path, fingerprint: &str) -> Memo {
    std::fs::read(path)
        .ok()
        .and_then(|b| Memo::from_bytes(&b, fingerprint).ok())
        .unwrap_or_default()
}

/// Run the stages and publish. See the module doc for what is recomputed.
pub fn run(req: &RunRequest, progress: &Progress) -> Result<RunOutcome, RunError> {
    let t0 = Instant::now();
    let started_unix_s = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    check_dataset(&req.dataset)?;
    check_settings(req.pipeline, &req.dataset)?;
    check_out_outside(&req.dataset, &req.out)?;
    let stage_names: Vec<String> = req.stages.iter().map(|s| s.name().to_string()).collect();
    // The output folder before any work: a file there, no write permission or another
    // run holding it ends the run here, and so does a wider command's set.
    let out = OutDir::open(&req.out)?;
    check_not_narrower(&out, &stage_names)?;
    let cleaned = out.clean_stale(None)?;
    let mut gen = out.begin()?;
    let files = scan_dataset(&req.dataset)?;
    let (hashes, exe) = hash_inputs(&req.dataset, &files, progress);
    test_hold("hashed");
    let units = Units::new(&req.dataset, &files, &hashes);
    let fp = Fingerprints::new(req, exe, stage_names, &units);
    // What to recompute.
    let prev = out
        .current()
        .and_then(|d| Manifest::read(&d.join(MANIFEST)).map(|m| (d, m)));
    let prev_complete = prev
        .as_ref()
        .filter(|(d, m)| m.tables.values().all(|t| d.join(&t.file).is_file()));
    let all_units = every_unit(&fp, prev.as_ref());
    let Some((full_reason, changed)) =
        what_changed(req, prev.as_ref(), prev_complete, &fp, &all_units)
    else {
        drop(gen);
        let (dir, m) = prev.expect("nothing changed since a previous generation");
        return Ok(nothing_new(dir, m, files.len(), cleaned, t0));
    };
    let (full, reason) = match full_reason {
        Some(r) => (true, r),
        None => (false, changed_reason(&changed)),
    };
    let memo = match prev_complete {
        Some((d, _)) if !req.full => read_memo(&d.join(MEMO), &fp.shared),
        _ => Memo::new(),
    };
    let plan = Plan {
        req,
        files: &files,
        hashes: &hashes,
        rollers: &units.rollers,
        recompute: if full {
            all_units.clone()
        } else {
            with_shared_units(&changed, &units.rollers)
        },
        prev: if full {
            None
        } else {
            prev_complete.map(|(d, _)| d.as_path())
        },
        memo: &memo,
    };
    let Outcome {
        computed,
        recompute,
        full,
        reason,
    } = compute_or_all(plan, &all_units, full, reason, progress)?;
    // Write the generation.
    let bar = progress.stage("write", Some(computed.tables.len() as u64 + 1), "files");
    write_results(&mut gen, req, &computed.tables, &bar)?;
    // The memo is a cache: a run that cannot write it publishes without it (the next run
    // solves more).
    if req.stages.contains(&StageId::Diagnose)
        && gen
            .write_unlinked(MEMO, &memo.to_bytes(&fp.shared))
            .is_err()
    {
        let _ = std::fs::remove_file(gen.dir().join(MEMO));
    }
    let (manifest_units, recomputed, reused) = manifest_units(
        &fp,
        &units,
        &recompute,
        gen.number,
        prev.as_ref(),
        &computed.tables,
    );
    let run_info = manifest::RunInfo {
        started_unix_s,
        wall_s: t0.elapsed().as_secs_f64(),
        jobs: req.jobs,
        full,
        reason: reason.clone(),
        recomputed: recomputed.clone(),
        reused: reused.clone(),
        problems: problems(&computed.tables),
    };
    let manifest = run_manifest(
        req,
        &fp,
        gen.number,
        manifest_inputs(&hashes, &fp, &units),
        manifest_units,
        manifest_tables(&computed.tables),
        run_info,
    );
    let text = serde_json::to_string_pretty(&manifest).unwrap_or_default();
    gen.write_file(MANIFEST, text.as_bytes())?;
    bar.inc();
    test_hold("manifest");
    let number = gen.number;
    let dir = out.publish(gen)?;
    let current = out.root().join(crate::output::generation::CURRENT);
    bar.finish(&format!(
        "{} tables and the manifest in {}",
        computed.tables.len(),
        current.display()
    ));
    let table_names = computed.tables.iter().map(|t| t.name.clone()).collect();
    Ok(RunOutcome {
        nothing_to_do: false,
        generation: number,
        dir,
        tables: computed.tables,
        inputs: files.len(),
        full,
        reason,
        recomputed,
        reused,
        solves: computed.solves,
        failed_solves: computed.failed_solves,
        memo_readings: memo.counts().0,
        cleaned,
        wall_s: t0.elapsed().as_secs_f64(),
        problems: manifest.run.problems,
        table_names,
    })
}

/// A column of a table by name.
pub fn column<'a>(tables: &'a [Table], table: &str, col: &str) -> Option<&'a ColumnData> {
    tables
        .iter()
        .find(|t| t.name == table)?
        .columns
        .iter()
        .find(|c| c.name == col)
        .map(|c| &c.data)
}

/// Rows of a table as JSON objects keyed by column name (the table's names and units).
pub fn rows_json(t: &Table) -> Vec<serde_json::Value> {
    let n = t.columns.first().map_or(0, |c| c.data.len());
    (0..n)
        .map(|i| {
            let mut o = serde_json::Map::new();
            for c in &t.columns {
                o.insert(c.name.clone(), c.data.json(i));
            }
            serde_json::Value::Object(o)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_program_that_cannot_be_hashed_never_matches_an_earlier_run() {
        let sha = "ab".repeat(32);
        assert_eq!(program_identity(Some(sha.clone())), sha);
        // Two runs of an unreadable executable (the same process, the same instant at
        // the clock's resolution included) never share a fingerprint, so neither reads
        // the other's tables or memo as its own.
        let (a, b) = (program_identity(None), program_identity(None));
        assert!(a.starts_with(UNHASHED) && b.starts_with(UNHASHED));
        assert_ne!(a, b);
    }
}
