//! Pipeline files: `pipelines/defaults.toml` (embedded, every key with its default and a
//! comment) deep-merged with the user's file, which sets only what it changes.
//!
//! Checks, in order, each naming the file and the line: TOML syntax (the parser's
//! multi-line message with the offending line), unknown keys (with the table they sit in
//! and the keys that table knows), wrong types (serde, on the user's file alone, so the
//! line is kept), then every value against its allowed range ([`super::settings`]). A
//! table that is empty in the defaults (`[fit.mu0_override]`) is a map keyed by ids: any
//! key parses there, and [`Pipeline::check_web_ids`] holds the keys to the dataset's web
//! catalog once the dataset is known.
//!
//! Without a pipeline file a command uses the defaults alone ([`defaults`]); `run` and
//! `validate` without a file and without `--dataset` run the paper's pipeline
//! ([`paper`]): `pipelines/paper-1999.toml` of the source tree the binary was built from,
//! or the copy embedded in the binary when that tree is gone.

use std::path::{Path, PathBuf};

use serde::Deserialize;
use sha2::{Digest, Sha256};
use thiserror::Error;
use toml::de::{DeTable, DeValue};

use crate::diagnose::DiagnoseConfig;
use crate::fit::study::{FitConfig, PredictConfig, StudyConfig};

/// The embedded defaults.
pub const DEFAULTS_TOML: &str = include_str!("../../pipelines/defaults.toml");

/// The paper's pipeline, relative to the source tree: what `run` and `validate` use
/// without a pipeline file and without `--dataset`.
pub const PAPER_PIPELINE: &str = "pipelines/paper-1999.toml";

/// The paper's pipeline as embedded, for a binary whose source tree is gone.
pub const PAPER_TOML: &str = include_str!("../../pipelines/paper-1999.toml");

/// The source tree the binary was built from.
pub const SOURCE_DIR: &str = env!("CARGO_MANIFEST_DIR");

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
    /// A value outside its allowed range; `at` is the file and, when the file sets it,
    /// the line (`lab.toml:7`).
    #[error("{at}: `{key}` in [{table}] = {value} is outside its allowed range: {allowed}")]
    Range {
        at: String,
        table: String,
        key: String,
        value: String,
        allowed: &'static str,
    },
    /// A per-web key naming no web of the dataset's catalog.
    #[error("{at}: `{key}` in [{table}] is not a web of {catalog} (its webs: {known}): a setting for a web the dataset does not have is never used")]
    UnknownWeb {
        at: String,
        table: String,
        key: String,
        catalog: String,
        known: String,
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
    /// The user's file as read (empty: the defaults alone), for the lines of messages.
    pub text: String,
    /// The folder a relative `[pipeline] dataset` is relative to (None: the current
    /// directory). The output is always relative to the current directory.
    pub base: Option<PathBuf>,
    /// The file is the copy embedded in the binary, not one on disk.
    pub embedded: bool,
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

    /// How messages and provenance name the file.
    pub fn label(&self) -> String {
        match &self.path {
            Some(p) if self.embedded => format!("{} (embedded)", p.display()),
            Some(p) => p.display().to_string(),
            None => "pipelines/defaults.toml (embedded)".into(),
        }
    }

    /// A `[pipeline]` input path resolved against [`Pipeline::base`].
    pub fn resolve(&self, p: &str) -> PathBuf {
        match &self.base {
            Some(b) if Path::new(p).is_relative() => b.join(p),
            _ => PathBuf::from(p),
        }
    }

    /// Every key of `[fit.mu0_override]` and `[fit.mu0_sensitivity_override]` must be a
    /// web of `webs` (the dataset's catalog, named `catalog` in the message).
    pub fn check_web_ids(&self, webs: &[String], catalog: &str) -> Result<(), PipelineError> {
        super::settings::check_web_ids(&self.config.fit, webs).map_err(|(table, key)| {
            let tpath: Vec<&str> = table.split('.').chain([key.as_str()]).collect();
            PipelineError::UnknownWeb {
                at: self.at(&tpath),
                table: table.to_string(),
                key,
                catalog: catalog.to_string(),
                known: webs.join(", "),
            }
        })
    }

    /// `file:line` of the key at `keys` in the user's file (`file` when it is not set
    /// there).
    fn at(&self, keys: &[&str]) -> String {
        let label = self.label();
        match key_line(&self.text, keys) {
            Some(l) => format!("{label}:{l}"),
            None => label,
        }
    }
}

/// Line of the key at `keys` (table path, then key) in TOML `text`.
fn key_line(text: &str, keys: &[&str]) -> Option<usize> {
    let doc = DeTable::parse(text).ok()?;
    let mut table: &DeTable = doc.get_ref();
    for (k, want) in keys.iter().enumerate() {
        let (key, value) = table
            .iter()
            .find(|(key, _)| key.get_ref().as_ref() == *want)?;
        if k + 1 == keys.len() {
            return Some(line_of(text, key.span().start));
        }
        match value.get_ref() {
            DeValue::Table(t) => table = t,
            _ => return None,
        }
    }
    None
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
        text: String::new(),
        base: None,
        embedded: false,
    }
}

/// The paper's pipeline: `pipelines/paper-1999.toml` of the source tree (its dataset
/// relative to that tree, and named as relative when the current directory is the
/// tree), else the embedded copy (its dataset relative to the current directory). Its
/// output is relative to the current directory either way.
pub fn paper() -> Result<Pipeline, PipelineError> {
    let tree = Path::new(SOURCE_DIR);
    let file = tree.join(PAPER_PIPELINE);
    if file.is_file() {
        let here = std::env::current_dir()
            .ok()
            .and_then(|d| d.canonicalize().ok());
        if here.is_some() && here == tree.canonicalize().ok() {
            return load(Path::new(PAPER_PIPELINE));
        }
        let mut p = load(&file)?;
        p.base = Some(tree.to_path_buf());
        return Ok(p);
    }
    let mut p = parse(Path::new(PAPER_PIPELINE), PAPER_TOML)?;
    p.file_sha256 = Some(hex(&Sha256::digest(PAPER_TOML.as_bytes())));
    p.embedded = true;
    Ok(p)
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
    let p = Pipeline {
        path: Some(path.to_path_buf()),
        config,
        file_sha256: None,
        effective: effective_text(&merged),
        text: text.to_string(),
        base: None,
        embedded: false,
    };
    let c = &p.config;
    super::settings::check(&c.fit, &c.predict, &c.diagnose).map_err(|v| {
        let keys: Vec<&str> = v.table.split('.').chain([v.key.as_str()]).collect();
        PipelineError::Range {
            at: p.at(&keys),
            table: v.table.clone(),
            key: v.key.clone(),
            value: v.value.clone(),
            allowed: v.allowed,
        }
    })?;
    Ok(p)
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

    #[test]
    fn every_default_key_states_the_range_its_check_uses() {
        let lines: Vec<&str> = DEFAULTS_TOML.lines().collect();
        let mut keys = Vec::new();
        for (t, v) in defaults_table() {
            for k in v.as_table().unwrap().keys() {
                keys.push((t.clone(), k.clone()));
            }
        }
        assert_eq!(keys.len(), super::super::settings::RULES.len(), "{keys:?}");
        for (t, k) in &keys {
            let r = super::super::settings::rule_of(t, k)
                .unwrap_or_else(|| panic!("[{t}] {k} has no range"));
            // The key's line in its table (or the header of a per-web table), and the
            // comment lines right above it.
            let mut section = String::new();
            let mut at = None;
            for (i, l) in lines.iter().enumerate() {
                let l = l.trim();
                if let Some(h) = l.strip_prefix('[').and_then(|h| h.strip_suffix(']')) {
                    section = h.to_string();
                    if section == format!("{t}.{k}") {
                        at = Some(i);
                    }
                } else if section == *t
                    && !l.starts_with('#')
                    && l.split('=').next().map(str::trim) == Some(k.as_str())
                {
                    at = Some(i);
                }
            }
            let i = at.unwrap_or_else(|| panic!("[{t}] {k} not found"));
            let mut j = i;
            while j > 0 && lines[j - 1].trim_start().starts_with('#') {
                j -= 1;
            }
            let want = format!("# allowed: {}", r.allowed);
            assert!(
                lines[j..i].iter().any(|l| l.trim() == want),
                "[{t}] {k}: the comment above it should read {want:?}"
            );
        }
    }

    #[test]
    fn a_value_outside_its_range_names_file_line_key_and_range() {
        for (text, line, key, range) in [
            (
                "[fit]\nrefine = true\ngrid_points = 0\n",
                3,
                "`grid_points` in [fit] = 0",
                "from 2 to 50",
            ),
            (
                "[fit]\nalpha_um = [0.0, 10.0]\n",
                2,
                "`alpha_um` in [fit] = [0.0, 10.0]",
                "0 < low",
            ),
            (
                "[fit]\nmeasurement_ci95 = 0.0\n",
                2,
                "`measurement_ci95`",
                "(0, 0.5]",
            ),
            (
                "[fit.mu0_override]\nweb1 = -0.3\n",
                2,
                "`web1` in [fit.mu0_override] = -0.3",
                "(0, 2)",
            ),
            (
                "[fit.mu0_override]\nweb1 = nan\n",
                2,
                "`web1` in [fit.mu0_override] = NaN",
                "(0, 2)",
            ),
            (
                "[predict]\npoints = 1000000\n",
                2,
                "`points` in [predict] = 1000000",
                "0 to 1000",
            ),
            (
                "[predict]\nspeeds_m_per_s = [0.0, 10.0]\n",
                2,
                "`speeds_m_per_s`",
                "0 < low",
            ),
            (
                "[diagnose]\nlevel = 2.0\n",
                2,
                "`level` in [diagnose] = 2",
                "(0, 0.5]",
            ),
            (
                "diagnose.grid_points = 1\n",
                1,
                "`grid_points` in [diagnose] = 1",
                "from 2 to 50",
            ),
        ] {
            let e = parse(Path::new("lab.toml"), text).unwrap_err().to_string();
            assert!(
                e.starts_with(&format!("lab.toml:{line}: ")),
                "{text:?}: {e}"
            );
            assert!(e.contains(key) && e.contains(range), "{text:?}: {e}");
        }
        // An unknown diagnosis candidate is refused by the parser, with its line.
        let e = parse(
            Path::new("lab.toml"),
            "[diagnose]\ncandidates = [\"inertia\", \"magnetism\"]\n",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("line 2") && e.contains("magnetism"), "{e}");
    }

    #[test]
    fn overrides_for_webs_the_catalog_lacks_are_named() {
        let p = parse(
            Path::new("lab.toml"),
            "[fit.mu0_override]\nweb1 = 0.33\n[fit.mu0_sensitivity_override]\nwbe2 = [0.2]\n",
        )
        .unwrap();
        let webs = vec!["web1".to_string(), "web2".to_string()];
        let e = p
            .check_web_ids(&webs, "ds/catalog/webs.csv")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("lab.toml:4: `wbe2` in [fit.mu0_sensitivity_override] is not a web of ds/catalog/webs.csv (its webs: web1, web2)"),
            "{e}"
        );
        assert!(p
            .check_web_ids(&["web1".into(), "wbe2".into()], "c")
            .is_ok());
    }

    #[test]
    fn the_embedded_paper_pipeline_is_the_file() {
        let disk = std::fs::read_to_string(Path::new(SOURCE_DIR).join(PAPER_PIPELINE)).unwrap();
        assert_eq!(disk, PAPER_TOML);
        let p = parse(Path::new(PAPER_PIPELINE), PAPER_TOML).unwrap();
        assert_eq!(p.config.pipeline.dataset, "data/paper-1999");
    }
}
