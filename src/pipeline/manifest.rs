//! `manifest.json`: written last into every generation. It records the program, the
//! pipeline settings, every input with its SHA-256 and the unit of results it fed, each
//! unit's fingerprint and the generation that computed it, and every table written. The
//! next run compares it with the dataset to decide what to recompute.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

pub const FORMAT: u32 = 1;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Program {
    pub version: String,
    /// SHA-256 of the executable that ran: a rebuilt program recomputes everything.
    pub executable_sha256: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PipelineInfo {
    /// The pipeline file as given (None: the defaults alone).
    pub file: Option<String>,
    pub file_sha256: Option<String>,
    /// SHA-256 of the merged settings that change results.
    pub settings_sha256: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Input {
    pub sha256: String,
    /// The unit of results this file belongs to: a web or surface id, or "" for the
    /// catalogs and files outside the layout.
    pub unit: String,
    /// The units whose results it fed: its own, or every unit for the catalogs and the
    /// roller's maps (a change to those recomputes everything).
    pub feeds: Vec<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Unit {
    /// SHA-256 over the unit's own files (path and hash).
    pub fingerprint: String,
    pub files: usize,
    /// The generation whose run computed this unit's rows (older: reused since).
    pub computed_in: u64,
    /// Rows per table.
    pub rows: BTreeMap<String, usize>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TableInfo {
    pub file: String,
    pub rows: usize,
    pub unit_column: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    pub started_unix_s: u64,
    pub wall_s: f64,
    pub jobs: usize,
    /// Every unit recomputed, or only some.
    pub full: bool,
    pub reason: String,
    pub recomputed: Vec<String>,
    pub reused: Vec<String>,
    /// What is wrong in the published set (also for runs that had nothing to do).
    pub problems: Problems,
}

/// Counts of what went wrong in a published set.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Problems {
    /// Files rejected as a whole (`rejects` rows of severity "error", distinct files; a
    /// web's folder counts in `unfitted_webs` instead).
    pub rejected_files: usize,
    /// `rejects` rows of severity "warning".
    pub warnings: usize,
    /// Webs that could not be fitted (`rejects` errors on a web's folder, `friction/web3/`).
    #[serde(default)]
    pub unfitted_webs: usize,
    /// Failed solves in the fits (`contact_fits.failed_solves`) and unconverged
    /// prediction points (`traction_predictions.converged` false).
    pub failed_solves: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub format: u32,
    pub generation: u64,
    pub program: Program,
    pub pipeline: PipelineInfo,
    pub stages: Vec<String>,
    /// The dataset folder as given.
    pub dataset: String,
    /// Fingerprint of what every unit depends on: program, settings, stages, catalogs,
    /// the roller's maps.
    pub shared_fingerprint: String,
    pub inputs: BTreeMap<String, Input>,
    pub units: BTreeMap<String, Unit>,
    pub tables: BTreeMap<String, TableInfo>,
    pub run: RunInfo,
}

impl Manifest {
    pub fn read(path: &std::path::Path) -> Option<Self> {
        let text = std::fs::read_to_string(path).ok()?;
        let m: Self = serde_json::from_str(&text).ok()?;
        (m.format == FORMAT).then_some(m)
    }
}
