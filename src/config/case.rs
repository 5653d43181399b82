//! The `simulate` case file: tables `[roller]`, `[web]`, `[operation]`, `[contact]` and
//! optional `[numerics]`, keys with their units in the name. Unknown keys are errors.
//!
//! Two stages: [`CaseFile`] mirrors the TOML exactly (serde, `deny_unknown_fields`);
//! [`CaseFile::validate`] converts to SI and checks ranges, producing a [`CaseSpec`]
//! that code downstream never re-checks.

use std::path::{Path, PathBuf};

use serde::Deserialize;
use thiserror::Error;

use crate::physics::{Air, Case, Numerics, Parabolic, PhysicsOptions, Roller, TensionRule, Web};

/// A case file that could not be read or is invalid.
#[derive(Debug, Error)]
pub enum CaseError {
    #[error("{path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// TOML syntax, a missing or unknown key, a wrong type (the message has the line).
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    /// A value outside its physical range.
    #[error("{path}: [{table}] {key}: {message}")]
    Invalid {
        path: PathBuf,
        table: &'static str,
        key: &'static str,
        message: String,
    },
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RollerTable {
    pub radius_m: f64,
    pub wrap_angle_deg: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WebTable {
    pub thickness_um: f64,
    #[serde(rename = "youngs_modulus_Pa")]
    pub youngs_modulus_pa: f64,
    #[serde(default = "default_poisson")]
    pub poisson_ratio: f64,
    pub density_kg_per_m3: f64,
    pub width_m: f64,
}

fn default_poisson() -> f64 {
    0.3
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OperationTable {
    #[serde(rename = "tension_N_per_m")]
    pub tension_n_per_m: Option<f64>,
    #[serde(rename = "exit_tension_N_per_m")]
    pub exit_tension_n_per_m: Option<f64>,
    /// Speeds to solve when `--speeds` is not given (m/s).
    pub speeds_m_per_s: Option<Vec<f64>>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactTable {
    pub alpha_um: f64,
    #[serde(rename = "beta_Pa")]
    pub beta_pa: f64,
    pub mu0: f64,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NumericsTable {
    pub grid_spacing_um: Option<f64>,
    /// Multiplier on the free-span length max(25 mm, 6 b).
    pub span_factor: Option<f64>,
    /// Smooth floor of the gap the air sees (µm).
    pub air_gap_floor_um: Option<f64>,
    /// Accuracy target of the graded grid (extra error of mu_m/mu0 against the uniform
    /// grid at the finest spacing); 0 gives the paper's uniform grid.
    pub grid_tolerance: Option<f64>,
}

/// The case file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseFile {
    pub roller: RollerTable,
    pub web: WebTable,
    pub operation: OperationTable,
    pub contact: ContactTable,
    #[serde(default)]
    pub numerics: NumericsTable,
}

/// A validated case: physics inputs in SI plus the tension rule and default speeds.
#[derive(Debug, Clone)]
pub struct CaseSpec {
    pub case: Case,
    pub rule: TensionRule,
    pub speeds: Vec<f64>,
}

impl CaseFile {
    /// Read and parse a case file.
    pub fn read(path: &Path) -> Result<Self, CaseError> {
        let text = std::fs::read_to_string(path).map_err(|source| CaseError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Parse case-file text; `path` only labels errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self, CaseError> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        toml::from_str(text).map_err(|e| CaseError::Parse {
            path: path.to_path_buf(),
            message: e.to_string().trim_end().replace('\n', " | "),
        })
    }

    /// Convert to SI and check every range.
    pub fn validate(&self, path: &Path) -> Result<CaseSpec, CaseError> {
        let inv = |table: &'static str, key: &'static str, message: String| CaseError::Invalid {
            path: path.to_path_buf(),
            table,
            key,
            message,
        };
        let p = |e: crate::physics::params::ParamError, table: &'static str, key: &'static str| {
            inv(table, key, format!("{} (got {})", e.reason, e.value))
        };
        let r = &self.roller;
        if !(r.wrap_angle_deg > 0.0 && r.wrap_angle_deg <= 360.0) {
            return Err(inv(
                "roller",
                "wrap_angle_deg",
                format!("must lie in (0, 360], got {}", r.wrap_angle_deg),
            ));
        }
        let roller = Roller::try_new(r.radius_m, r.wrap_angle_deg.to_radians())
            .map_err(|e| p(e, "roller", "radius_m"))?;
        let w = &self.web;
        let web = Web::try_new(
            w.thickness_um * 1e-6,
            w.youngs_modulus_pa,
            w.poisson_ratio,
            w.density_kg_per_m3,
            w.width_m,
        )
        .map_err(|e| {
            let key = match e.name {
                "thickness" => "thickness_um",
                "youngs_modulus_Pa" => "youngs_modulus_Pa",
                "poisson_ratio" => "poisson_ratio",
                "density_kg_per_m3" => "density_kg_per_m3",
                _ => "width_m",
            };
            p(e, "web", key)
        })?;
        let c = &self.contact;
        let contact = Parabolic::try_new(c.alpha_um * 1e-6, c.beta_pa).map_err(|e| {
            let key = if e.name == "alpha" {
                "alpha_um"
            } else {
                "beta_Pa"
            };
            p(e, "contact", key)
        })?;
        if !(c.mu0.is_finite() && c.mu0 >= 0.0 && c.mu0 < 2.0) {
            return Err(inv(
                "contact",
                "mu0",
                format!("must lie in [0, 2), got {}", c.mu0),
            ));
        }
        let o = &self.operation;
        let rule = match (o.tension_n_per_m, o.exit_tension_n_per_m) {
            (Some(t), None) => TensionRule::Fixed(t),
            (None, Some(t)) => TensionRule::ExitHeld(t),
            _ => {
                return Err(inv(
                    "operation",
                    "tension_N_per_m",
                    "give exactly one of tension_N_per_m (fixed) and exit_tension_N_per_m (tester rule)"
                        .into(),
                ))
            }
        };
        let (TensionRule::Fixed(t) | TensionRule::ExitHeld(t)) = rule;
        if !(t.is_finite() && t > 0.0) {
            let key = if matches!(rule, TensionRule::Fixed(_)) {
                "tension_N_per_m"
            } else {
                "exit_tension_N_per_m"
            };
            return Err(inv("operation", key, format!("must be > 0, got {t}")));
        }
        let speeds = o.speeds_m_per_s.clone().unwrap_or_default();
        check_speeds(&speeds).map_err(|m| inv("operation", "speeds_m_per_s", m))?;
        let nt = &self.numerics;
        let defaults = Numerics::default();
        let numerics = Numerics::with_tolerance(
            nt.grid_spacing_um
                .map_or(defaults.grid_spacing, |v| v * 1e-6),
            nt.span_factor.unwrap_or(defaults.span_factor),
            nt.air_gap_floor_um
                .map_or(defaults.air_gap_floor, |v| v * 1e-6),
            nt.grid_tolerance
                .unwrap_or(crate::physics::params::DEFAULT_GRID_TOLERANCE),
        )
        .map_err(|e| {
            let key = match e.name {
                "grid_spacing" => "grid_spacing_um",
                "span_factor" => "span_factor",
                "grid_tolerance" => "grid_tolerance",
                _ => "air_gap_floor_um",
            };
            p(e, "numerics", key)
        })?;
        Ok(CaseSpec {
            case: Case {
                roller,
                web,
                contact: contact.into(),
                mu0: c.mu0,
                air: Air::STANDARD,
                numerics,
                options: PhysicsOptions::default(),
                extensions: Default::default(),
            },
            rule,
            speeds,
        })
    }
}

/// Speeds must be finite, ≥ 0 and at most 100 m/s.
pub fn check_speeds(speeds: &[f64]) -> Result<(), String> {
    match speeds
        .iter()
        .find(|v| !(v.is_finite() && **v >= 0.0 && **v <= 100.0))
    {
        Some(v) => Err(format!("speed {v} m/s outside [0, 100]")),
        None => Ok(()),
    }
}

/// Read and validate in one step.
pub fn load_case(path: &Path) -> Result<CaseSpec, CaseError> {
    CaseFile::read(path)?.validate(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    const FIG2: &str = include_str!("../../pipelines/cases/fig2.toml");

    #[test]
    fn fig2_case_parses_to_si() {
        let spec = CaseFile::parse(FIG2, Path::new("fig2.toml"))
            .unwrap()
            .validate(Path::new("fig2.toml"))
            .unwrap();
        assert!((spec.case.web.thickness - 10e-6).abs() < 1e-18);
        assert!((spec.case.contact.engagement_height() - 3e-6).abs() < 1e-18);
        assert_eq!(spec.rule, TensionRule::Fixed(175.0));
        assert!((spec.case.roller.wrap_angle - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    }

    #[test]
    fn unknown_key_is_an_error_naming_it() {
        let text = FIG2.replace("alpha_um", "alpha_µm");
        let e = CaseFile::parse(&text, Path::new("x.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("x.toml") && e.contains("alpha_µm"), "{e}");
    }

    #[test]
    fn negative_tension_names_table_and_key() {
        let text = FIG2.replace("tension_N_per_m = 175.0", "tension_N_per_m = -5.0");
        let e = CaseFile::parse(&text, Path::new("x.toml"))
            .unwrap()
            .validate(Path::new("x.toml"))
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "x.toml: [operation] tension_N_per_m: must be > 0, got -5"
        );
    }
}
