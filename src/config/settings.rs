//! The allowed range of every pipeline setting. `pipelines/defaults.toml` states each one
//! in its comments (`allowed: ...`, the text of [`RULES`]; a test holds the two together);
//! [`check`] tests the merged settings against them before any work, and
//! [`check_web_ids`] the ids of the per-web tables (`[fit.mu0_override]`,
//! `[fit.mu0_sensitivity_override]`) against the web catalog once the dataset is known.

use std::collections::BTreeMap;
use std::ops::RangeInclusive;

use crate::diagnose::DiagnoseConfig;
use crate::fit::study::{FitConfig, PredictConfig};
use crate::physics::Extension;

/// One setting: its table, its key and its allowed range as the defaults file states it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rule {
    pub table: &'static str,
    pub key: &'static str,
    pub allowed: &'static str,
}

const fn rule(table: &'static str, key: &'static str, allowed: &'static str) -> Rule {
    Rule {
        table,
        key,
        allowed,
    }
}

/// Largest μ0 a setting may give (a friction coefficient of a web on a roller).
pub const MU0_MAX: f64 = 2.0;
/// Most μ0 values of a sensitivity list.
pub const MU0_LIST_MAX: usize = 20;

/// Every key of `pipelines/defaults.toml` with its allowed range.
pub const RULES: &[Rule] = &[
    rule(
        "pipeline",
        "dataset",
        "a folder path, or empty when the command line names the dataset",
    ),
    rule(
        "pipeline",
        "out",
        "a folder path outside the dataset, or empty for out/<pipeline file name>",
    ),
    rule(
        "fit",
        "alpha_um",
        "[low, high] with 0 < low < high <= 100 (um)",
    ),
    rule(
        "fit",
        "beta_Pa",
        "[low, high] with 0 < low < high <= 1e9 (Pa)",
    ),
    rule("fit", "grid_points", "a whole number from 2 to 50"),
    rule(
        "fit",
        "mu0_sensitivity",
        "a list of at most 20 values, each in (0, 2)",
    ),
    rule("fit", "measurement_ci95", "(0, 0.5]"),
    rule("fit", "refine", "true or false"),
    rule("fit", "grid_spacing_um", "[1, 1000] (um)"),
    rule("fit", "grid_tolerance", "[0, 0.1] (0: a uniform grid)"),
    rule(
        "fit",
        "mu0_override",
        "web ids of catalog/webs.csv, each mu0 in (0, 2)",
    ),
    rule(
        "fit",
        "mu0_sensitivity_override",
        "web ids of catalog/webs.csv, each a list of at most 20 values in (0, 2)",
    ),
    rule(
        "predict",
        "speeds_m_per_s",
        "[low, high] with 0 < low < high <= 100 (m/s)",
    ),
    rule(
        "predict",
        "points",
        "a whole number from 0 to 1000 (fewer than 2: no predictions)",
    ),
    rule("diagnose", "level", "(0, 0.5]"),
    rule(
        "diagnose",
        "exponent",
        "[low, high] with 0 < low < 1 < high <= 3 (n = 1 is the paper's model)",
    ),
    rule(
        "diagnose",
        "permeability_m2",
        "[low, high] with 0 < low < high <= 1e-10 (m^2)",
    ),
    rule(
        "diagnose",
        "gt_sigma_um",
        "[low, high] with 0 < low < high <= 50 (um)",
    ),
    rule(
        "diagnose",
        "gt_scale_pa",
        "[low, high] with 0 < low < high <= 1e15 (Pa)",
    ),
    rule(
        "diagnose",
        "candidates",
        "ids of the catalogue, each at most once: entry-tension, friction-load, side-leakage, permeability, air-temperature, contact-gt, inertia",
    ),
    rule("diagnose", "full_iterations", "a whole number from 1 to 1000"),
    rule("diagnose", "cv_iterations", "a whole number from 1 to 1000"),
    // Checked by the parser: any other value is a type error with its line.
    rule("diagnose", "cv", "\"one-step\" or \"refit\""),
    rule("diagnose", "grid_points", "a whole number from 2 to 50"),
    rule(
        "diagnose",
        "next_tests",
        "a whole number from 0 to 50 (0: no proposal)",
    ),
    rule(
        "diagnose",
        "tester_exit_tension_n_per_m",
        "[] (from the dataset) or [low, high] with 0 < low <= high <= 1e5 (N/m)",
    ),
    rule(
        "diagnose",
        "tester_speed_m_per_s",
        "[] (the dataset's speeds) or [low, high] with 0 < low <= high <= 100 (m/s)",
    ),
];

/// The rule of `table`.`key`.
pub fn rule_of(table: &str, key: &str) -> Option<&'static Rule> {
    RULES.iter().find(|r| r.table == table && r.key == key)
}

/// A setting outside its range: where it sits (`table`, `key`; for a per-web table the
/// key is the web id) and the value as read.
#[derive(Debug, Clone, PartialEq)]
pub struct Violation {
    pub table: String,
    pub key: String,
    pub value: String,
    pub allowed: &'static str,
}

fn violation(table: &str, key: &str, value: String, rule_key: &str) -> Violation {
    let r = rule_of(table.split('.').next().unwrap_or(table), rule_key)
        .expect("every checked key has a rule");
    Violation {
        table: table.to_string(),
        key: key.to_string(),
        value,
        allowed: r.allowed,
    }
}

/// `lo < v[0] < v[1] <= hi`, all finite.
fn pair_in(v: [f64; 2], lo: f64, hi: f64) -> bool {
    v.iter().all(|x| x.is_finite()) && lo < v[0] && v[0] < v[1] && v[1] <= hi
}

fn mu0_ok(v: f64) -> bool {
    v > 0.0 && v < MU0_MAX
}

fn mu0_list_ok(v: &[f64]) -> bool {
    v.len() <= MU0_LIST_MAX && v.iter().all(|&x| mu0_ok(x))
}

/// The checks of one table's settings: each fails with the violation of its key, whose
/// rule has the same name, and the value as the message shows it.
struct Checks(&'static str);

impl Checks {
    fn ok(&self, key: &str, ok: bool, value: String) -> Result<(), Violation> {
        if ok {
            Ok(())
        } else {
            Err(violation(self.0, key, value, key))
        }
    }

    /// A `[low, high]` setting: [`pair_in`]`(v, lo, hi)`.
    fn pair(&self, key: &str, v: [f64; 2], lo: f64, hi: f64) -> Result<(), Violation> {
        self.ok(key, pair_in(v, lo, hi), format!("{v:?}"))
    }

    /// A number in a closed range.
    fn within<T: PartialOrd + ToString>(
        &self,
        key: &str,
        v: T,
        range: RangeInclusive<T>,
    ) -> Result<(), Violation> {
        self.ok(key, range.contains(&v), v.to_string())
    }

    /// `[]`, or `[low, high]` with `0 < low <= high <= hi`, both finite.
    fn empty_or_range(&self, key: &str, r: &[f64], hi: f64) -> Result<(), Violation> {
        let ok = match r {
            [] => true,
            [a, b] => a.is_finite() && b.is_finite() && *a > 0.0 && a <= b && *b <= hi,
            _ => false,
        };
        self.ok(key, ok, format!("{r:?}"))
    }

    /// A per-web table `[<table>.<key>]`: every web's value `ok`.
    fn per_web<V>(
        &self,
        key: &str,
        table: &BTreeMap<String, V>,
        ok: impl Fn(&V) -> bool,
        show: impl Fn(&V) -> String,
    ) -> Result<(), Violation> {
        match table.iter().find(|(_, v)| !ok(v)) {
            Some((web, v)) => Err(violation(&format!("{}.{key}", self.0), web, show(v), key)),
            None => Ok(()),
        }
    }
}

fn check_fit(f: &FitConfig) -> Result<(), Violation> {
    let c = Checks("fit");
    c.pair("alpha_um", f.alpha_um, 0.0, 100.0)?;
    c.pair("beta_Pa", f.beta_pa, 0.0, 1e9)?;
    c.within("grid_points", f.grid_points, 2..=50)?;
    c.ok(
        "mu0_sensitivity",
        mu0_list_ok(&f.mu0_sensitivity),
        format!("{:?}", f.mu0_sensitivity),
    )?;
    c.ok(
        "measurement_ci95",
        f.measurement_ci95 > 0.0 && f.measurement_ci95 <= 0.5,
        f.measurement_ci95.to_string(),
    )?;
    c.within("grid_spacing_um", f.grid_spacing_um, 1.0..=1000.0)?;
    c.within("grid_tolerance", f.grid_tolerance, 0.0..=0.1)?;
    c.per_web(
        "mu0_override",
        &f.mu0_override,
        |&v| mu0_ok(v),
        |v| v.to_string(),
    )?;
    c.per_web(
        "mu0_sensitivity_override",
        &f.mu0_sensitivity_override,
        |v| mu0_list_ok(v),
        |v| format!("{v:?}"),
    )
}

fn check_predict(p: &PredictConfig) -> Result<(), Violation> {
    let c = Checks("predict");
    c.pair("speeds_m_per_s", p.speeds_m_per_s, 0.0, 100.0)?;
    c.within("points", p.points, 0..=1000)
}

fn check_diagnose(d: &DiagnoseConfig) -> Result<(), Violation> {
    let c = Checks("diagnose");
    c.ok(
        "level",
        d.level > 0.0 && d.level <= 0.5,
        d.level.to_string(),
    )?;
    c.ok(
        "exponent",
        pair_in(d.exponent, 0.0, 3.0) && d.exponent[0] < 1.0 && d.exponent[1] > 1.0,
        format!("{:?}", d.exponent),
    )?;
    c.pair("permeability_m2", d.permeability_m2, 0.0, 1e-10)?;
    c.pair("gt_sigma_um", d.gt_sigma_um, 0.0, 50.0)?;
    c.pair("gt_scale_pa", d.gt_scale_pa, 0.0, 1e15)?;
    let ids: Vec<&str> = d.candidates.iter().map(|e| e.id()).collect();
    let twice = ids.iter().enumerate().any(|(k, id)| ids[..k].contains(id));
    c.ok("candidates", !twice, format!("{ids:?}"))?;
    c.within("full_iterations", d.full_iterations, 1..=1000)?;
    c.within("cv_iterations", d.cv_iterations, 1..=1000)?;
    c.within("grid_points", d.grid_points, 2..=50)?;
    c.within("next_tests", d.next_tests, 0..=50)?;
    c.empty_or_range(
        "tester_exit_tension_n_per_m",
        &d.tester_exit_tension_n_per_m,
        1e5,
    )?;
    c.empty_or_range("tester_speed_m_per_s", &d.tester_speed_m_per_s, 100.0)
}

/// The first setting outside its range, if any.
pub fn check(
    fit: &FitConfig,
    predict: &PredictConfig,
    diagnose: &DiagnoseConfig,
) -> Result<(), Violation> {
    check_fit(fit)?;
    check_predict(predict)?;
    check_diagnose(diagnose)
}

/// A per-web key that names no web of the catalog: (table, id).
pub fn check_web_ids(fit: &FitConfig, webs: &[String]) -> Result<(), (&'static str, String)> {
    for id in fit.mu0_override.keys() {
        if !webs.contains(id) {
            return Err(("fit.mu0_override", id.clone()));
        }
    }
    for id in fit.mu0_sensitivity_override.keys() {
        if !webs.contains(id) {
            return Err(("fit.mu0_sensitivity_override", id.clone()));
        }
    }
    Ok(())
}

/// The catalogue ids the `candidates` rule lists, in its order.
pub fn candidate_ids() -> Vec<&'static str> {
    Extension::ALL.iter().map(|e| e.id()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_candidates_rule_lists_the_catalogue() {
        let r = rule_of("diagnose", "candidates").unwrap();
        let listed = r.allowed.split(": ").nth(1).unwrap();
        assert_eq!(listed, candidate_ids().join(", "));
    }

    #[test]
    fn the_defaults_are_inside_every_range() {
        check(
            &FitConfig::default(),
            &PredictConfig::default(),
            &DiagnoseConfig::default(),
        )
        .unwrap();
    }

    #[test]
    fn each_range_refuses_its_edge() {
        let f = FitConfig {
            alpha_um: [0.0, 10.0],
            ..Default::default()
        };
        assert_eq!(check_fit(&f).unwrap_err().key, "alpha_um");
        let mut f = FitConfig::default();
        f.mu0_override.insert("web1".into(), f64::NAN);
        let v = check_fit(&f).unwrap_err();
        assert_eq!(
            (v.table.as_str(), v.key.as_str()),
            ("fit.mu0_override", "web1")
        );
        let d = DiagnoseConfig {
            exponent: [1.0, 2.0],
            ..Default::default()
        };
        assert_eq!(check_diagnose(&d).unwrap_err().key, "exponent");
        let mut d = DiagnoseConfig::default();
        d.candidates.push(d.candidates[0]);
        assert_eq!(check_diagnose(&d).unwrap_err().key, "candidates");
        let p = PredictConfig {
            points: 1001,
            ..Default::default()
        };
        assert_eq!(check_predict(&p).unwrap_err().key, "points");
    }
}
