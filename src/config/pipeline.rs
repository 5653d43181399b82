//! Pipeline files: `pipelines/defaults.toml` (embedded, every key with its default and a
//! comment) deep-merged with the user's file, which sets only what it changes.
//!
//! Checks, in order, each naming the file and the line: TOML syntax (the parser's
//! multi-line message with the offending line), unknown keys (with the table they sit in
//! and the keys that table knows), wrong types (serde, on the user's file alone, so the
//! line is kept). A table that is empty in the defaults (`[fit.mu0_override]`) is a map
//! keyed by ids: any key is allowed there.

use std::path::{Path, PathBuf};

use serde::Deserialize;
use sha2::{Digest, Sha256};
use thiserror::Error;
use toml::de::{DeTable, DeValue};

use crate::diagnose::DiagnoseConfig;
use crate::fit::study::{FitConfig, PredictConfig, StudyConfig};

/// The embedded defaults.
pub const DEFAULTS_TOML: &str = include_str!("../../pipelines/defaults.toml");

/// The pipeline `webtraction run` uses without arguments, relative to the current directory.
pub const DEFAULT_PIPELINE: &str = "pipelines/paper-1999.toml";

#[derive(Debug, Error)]
pub enum PipelineError {
    #[error("{path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// Syntax or type error; `message` is the parser's, with line, column and snippet.
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("{path}:{line}: unknown key `{key}` in {table} (known keys: {known})")]
    UnknownKey {
        path: PathBuf,
        line: usize,
        table: String,
        key: String,
        known: String,
    },
    #[error("{path}:{line}: `{key}` in {table} must be {expected}")]
    Shape {
        path: PathBuf,
        line: usize,
        table: String,
        key: String,
        expected: &'static str,
    },
}

/// `[pipeline]`: where the data is and where the results go.
#[derive(Debug, Clone, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct PipelineSection {
    pub dataset: String,
    pub out: String,
}

/// A whole pipeline file after merging with the defaults.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PipelineFile {
    pub pipeline: PipelineSection,
    pub fit: FitConfig,
    pub predict: PredictConfig,
    pub diagnose: DiagnoseConfig,
}

/// A loaded pipeline: the merged configuration and what identifies it.
#[derive(Debug, Clone)]
pub struct Pipeline {
    /// The file it came from (None: the defaults alone).
    pub path: Option<PathBuf>,
    pub config: PipelineFile,
    /// SHA-256 of the user's file as read (None: the defaults alone).
    pub file_sha256: Option<String>,
    /// The merged settings that change results (everything but `[pipeline]`), as
    /// canonical TOML; its hash decides whether a rerun must recompute everything.
    pub effective: String,
}

impl Pipeline {
    pub fn study(&self) -> StudyConfig {
        StudyConfig {
            fit: self.config.fit.clone(),
            predict: self.config.predict.clone(),
        }
    }

    /// Name used for the default output folder: the file stem, or "default".
    pub fn name(&self) -> String {
        self.path
            .as_ref()
            .and_then(|p| p.file_stem())
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "default".into())
    }

    pub fn effective_sha256(&self) -> String {
        hex(&Sha256::digest(self.effective.as_bytes()))
    }
}

pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn defaults_table() -> toml::Table {
    DEFAULTS_TOML
        .parse::<toml::Table>()
        .expect("the embedded pipelines/defaults.toml is valid TOML (tested)")
}

/// The defaults alone (no pipeline file).
pub fn defaults() -> Pipeline {
    let merged = defaults_table();
    let config: PipelineFile = merged
        .clone()
        .try_into()
        .expect("the embedded defaults deserialize (tested)");
    Pipeline {
        path: None,
        config,
        file_sha256: None,
        effective: effective_text(&merged),
    }
}

/// Read `path`, check it against the defaults and merge.
pub fn load(path: &Path) -> Result<Pipeline, PipelineError> {
    let bytes = std::fs::read(path).map_err(|source| PipelineError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let file_sha256 = hex(&Sha256::digest(&bytes));
    let text = String::from_utf8(bytes).map_err(|e| PipelineError::Parse {
        path: path.to_path_buf(),
        message: format!("not UTF-8 text (byte {})", e.utf8_error().valid_up_to()),
    })?;
    parse(path, text.strip_prefix('\u{feff}').unwrap_or(&text)).map(|mut p| {
        p.file_sha256 = Some(file_sha256);
        p
    })
}

/// Check and merge pipeline text (`path` only labels messages).
pub fn parse(path: &Path, text: &str) -> Result<Pipeline, PipelineError> {
    let perr = |message: String| PipelineError::Parse {
        path: path.to_path_buf(),
        message: message.trim_end().to_string(),
    };
    let doc = DeTable::parse(text).map_err(|e| perr(e.to_string()))?;
    let defaults = defaults_table();
    check_keys(path, text, doc.get_ref(), &defaults, "")?;
    // Types, with lines: the user's file alone (missing keys take serde defaults).
    toml::from_str::<PipelineFile>(text).map_err(|e| perr(e.to_string()))?;
    let user: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| perr(e.to_string()))?;
    let mut merged = defaults;
    merge(&mut merged, user);
    let config: PipelineFile = merged
        .clone()
        .try_into()
        .map_err(|e: toml::de::Error| perr(e.to_string()))?;
    Ok(Pipeline {
        path: Some(path.to_path_buf()),
        config,
        file_sha256: None,
        effective: effective_text(&merged),
    })
}

fn effective_text(merged: &toml::Table) -> String {
    let mut t = merged.clone();
    t.remove("pipeline");
    toml::to_string(&t).unwrap_or_default()
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

fn check_keys(
    path: &Path,
    text: &str,
    user: &DeTable,
    defaults: &toml::Table,
    prefix: &str,
) -> Result<(), PipelineError> {
    let table_name = if prefix.is_empty() {
        "the top level".to_string()
    } else {
        format!("[{prefix}]")
    };
    for (k, v) in user.iter() {
        let key = k.get_ref().as_ref();
        let line = line_of(text, k.span().start);
        let Some(d) = defaults.get(key) else {
            let mut known: Vec<&str> = defaults.keys().map(String::as_str).collect();
            known.sort_unstable();
            return Err(PipelineError::UnknownKey {
                path: path.to_path_buf(),
                line,
                table: table_name,
                key: key.to_string(),
                known: known.join(", "),
            });
        };
        match (d, v.get_ref()) {
            (toml::Value::Table(dt), DeValue::Table(ut)) if !dt.is_empty() => {
                let p = if prefix.is_empty() {
                    key.to_string()
                } else {
                    format!("{prefix}.{key}")
                };
                check_keys(path, text, ut, dt, &p)?;
            }
            // An empty table in the defaults is a map keyed by ids: any key.
            (toml::Value::Table(_), DeValue::Table(_)) => {}
            (toml::Value::Table(_), _) => {
                return Err(PipelineError::Shape {
                    path: path.to_path_buf(),
                    line,
                    table: table_name,
                    key: key.to_string(),
                    expected: "a table",
                })
            }
            (_, DeValue::Table(_)) => {
                return Err(PipelineError::Shape {
                    path: path.to_path_buf(),
                    line,
                    table: table_name,
                    key: key.to_string(),
                    expected: "a value, not a table",
                })
            }
            _ => {}
        }
    }
    Ok(())
}

/// Deep merge: tables merge key by key, any other value of `over` replaces.
fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_defaults_are_the_code_defaults() {
        let d = defaults();
        let s = StudyConfig::default();
        assert_eq!(format!("{:?}", d.config.fit), format!("{:?}", s.fit));
        assert_eq!(
            format!("{:?}", d.config.predict),
            format!("{:?}", s.predict)
        );
        assert_eq!(
            format!("{:?}", d.config.diagnose),
            format!("{:?}", DiagnoseConfig::default())
        );
        assert_eq!(d.config.pipeline, PipelineSection::default());
    }

    #[test]
    fn a_file_overrides_only_what_it_sets() {
        let p = parse(
            Path::new("p.toml"),
            "[fit]\ngrid_points = 3\n[fit.mu0_override]\nweb1 = 0.33\n",
        )
        .unwrap();
        assert_eq!(p.config.fit.grid_points, 3);
        assert_eq!(p.config.fit.mu0_override["web1"], 0.33);
        // Untouched keys keep the defaults, in the same table and in others.
        assert_eq!(p.config.fit.alpha_um, [1.0, 10.0]);
        assert_eq!(p.config.predict.points, 30);
        assert_ne!(p.effective, defaults().effective);
    }

    #[test]
    fn unknown_key_names_file_table_key_and_line() {
        let e = parse(
            Path::new("lab.toml"),
            "[fit]\nrefine = true\ngrid_pionts = 3\n",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.starts_with("lab.toml:3: unknown key `grid_pionts` in [fit]"),
            "{e}"
        );
        assert!(e.contains("grid_points"), "{e}");
        let e = parse(Path::new("lab.toml"), "[fitt]\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("lab.toml:1: unknown key `fitt` in the top level"),
            "{e}"
        );
    }

    #[test]
    fn syntax_and_type_errors_keep_their_multi_line_form() {
        let e = parse(Path::new("lab.toml"), "[fit]\ngrid_points = \n")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("lab.toml: TOML parse error at line 2"), "{e}");
        assert!(e.lines().count() >= 3, "{e}");
        let e = parse(Path::new("lab.toml"), "[fit]\ngrid_points = \"ten\"\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2") && e.lines().count() >= 3, "{e}");
        let e = parse(Path::new("lab.toml"), "fit = 3\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("lab.toml:1: `fit` in the top level must be a table"),
            "{e}"
        );
    }

    #[test]
    fn id_maps_accept_any_key() {
        let p = parse(
            Path::new("p.toml"),
            "[fit.mu0_sensitivity_override]\nroll_b7 = [0.2, 0.3]\n",
        )
        .unwrap();
        assert_eq!(
            p.config.fit.mu0_sensitivity_override["roll_b7"],
            vec![0.2, 0.3]
        );
    }
}
