//! Provenance written into every table: program version, the pipeline file and its
//! SHA-256, the effective configuration, the SHA-256 of the input files the table was
//! computed from, and the rules behind the roughness numbers.

use std::collections::BTreeMap;
use std::path::Path;

use sha2::{Digest, Sha256};

use super::parquet::Table;

/// Rpm as computed (Table 3's peak height).
pub const RULE_RPM: &str = "Rpm = S5p: mean height of the five highest significant peaks above the least-squares mean plane (ISO 25178-2 watershed segmentation, 8-connected, Wolf pruning at 5 % of Sz, motifs touching the border excluded)";
/// Rz as computed (Table 3's ten-point height).
pub const RULE_RZ: &str = "Rz = S10z = S5p + S5v (S5v: mean depth of the five deepest significant pits, same segmentation)";

/// Where a run's tables came from.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Provenance {
    /// The pipeline file as named by the user, or `none` when the command used none.
    pub pipeline_file: String,
    /// SHA-256 of the pipeline file's bytes (`none` without a file).
    pub pipeline_sha256: String,
    /// The effective configuration (defaults merged with the file), JSON.
    pub config_json: String,
    /// SHA-256 of every input file, by path relative to the dataset root.
    pub inputs: BTreeMap<String, String>,
}

/// Lower-case hex SHA-256.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

impl Provenance {
    /// Provenance of a run configured by the pipeline file at `path` with contents `bytes`.
    pub fn with_pipeline(path: &Path, bytes: &[u8]) -> Self {
        Self {
            pipeline_file: path.display().to_string(),
            pipeline_sha256: sha256_hex(bytes),
            ..Self::default()
        }
    }

    /// Provenance of a run configured by the pipeline file named `label` whose bytes hash
    /// to `sha256` (as [`Provenance::with_pipeline`] computes it).
    pub fn with_pipeline_hash(label: &str, sha256: &str) -> Self {
        Self {
            pipeline_file: label.to_string(),
            pipeline_sha256: sha256.to_string(),
            ..Self::default()
        }
    }

    /// Provenance of a command that reads no pipeline file.
    pub fn without_pipeline() -> Self {
        Self {
            pipeline_file: "none".into(),
            pipeline_sha256: "none".into(),
            ..Self::default()
        }
    }

    pub fn inputs(mut self, inputs: &BTreeMap<String, String>) -> Self {
        self.inputs = inputs.clone();
        self
    }

    pub fn config(mut self, json: String) -> Self {
        self.config_json = json;
        self
    }

    /// Hashes of the inputs under any of `prefixes` ("" selects all), as JSON.
    pub fn inputs_json(&self, prefixes: &[&str]) -> String {
        let sel: BTreeMap<&String, &String> = self
            .inputs
            .iter()
            .filter(|(k, _)| prefixes.iter().any(|p| k.starts_with(p)))
            .collect();
        serde_json::to_string(&sel).unwrap_or_default()
    }

    /// Write the provenance entries into `t`'s metadata.
    pub fn apply(&self, t: &mut Table, prefixes: &[&str]) {
        t.meta("pipeline.file", &self.pipeline_file)
            .meta("pipeline.sha256", &self.pipeline_sha256)
            .meta("pipeline.config", &self.config_json)
            .meta("inputs.sha256", &self.inputs_json(prefixes))
            .meta("rule.Rpm", RULE_RPM)
            .meta("rule.Rz", RULE_RZ);
    }
}

/// What the metadata keys mean (for `docs/tables.md`).
pub const METADATA_DOC: &[(&str, &str)] = &[
    ("webtraction.version", "program version that wrote the file"),
    ("webtraction.table", "table name"),
    ("webtraction.key", "sort key: JSON list of column names; rows are unique and sorted by it (`[]`: no sort key, the rows keep the order the table's description states)"),
    ("pipeline.file", "pipeline file as named on the command line, or the paper's pipeline a command without one chose (its path in the source tree, or `pipelines/paper-1999.toml (embedded)`: the copy inside the program); `none`: the command read none (the defaults alone)"),
    ("pipeline.sha256", "SHA-256 of the pipeline file's bytes"),
    ("pipeline.config", "effective configuration (defaults merged with the pipeline file), JSON; empty for measurement-only commands"),
    ("inputs.sha256", "JSON map: dataset-relative path → SHA-256 of every input file the table was computed from"),
    ("rule.Rpm", RULE_RPM),
    ("rule.Rz", RULE_RZ),
    ("units", "JSON map: column → unit (also each field's `unit` metadata); `1` dimensionless, empty for labels and flags"),
];
