//! What the baseline gets wrong, as table work (polars): the residual of every test point
//! beside every covariate, per-web summaries (group-by), the catalog properties joined in
//! by web, and the statistics that decide whether the structure is real beyond the
//! tester's noise.
//!
//! The tests, one family corrected by Holm's step-down method (family-wise 5 %):
//! - χ² of the standardised residuals zᵢ = (μd − μm)/seᵢ against χ²(N − p), p the number
//!   of fitted parameters: scatter beyond the stated noise;
//! - the Wald–Wolfowitz runs test on the signs of the residuals ordered by speed, per web,
//!   pooled by summing runs and their moments: structure along speed;
//! - Pearson correlation of z with each covariate that varies in the dataset (ln V for
//!   speed), t test with N − 2 dof: structure along a covariate.

use polars::prelude::*;

use super::data::WebData;
use crate::measure::Conditions;
use crate::stats::hypothesis::{chi_square_test, correlation_p, holm, runs_test, TestResult};

/// One row of the `residuals` table.
#[derive(Debug, Clone, PartialEq)]
pub struct ResidualRow {
    pub web_id: String,
    pub test_id: String,
    pub speed: f64,
    pub mu_d: f64,
    pub se: f64,
    /// Baseline μm at the fitted α, β.
    pub mu_baseline: Option<f64>,
    /// μd − μm.
    pub residual: Option<f64>,
    /// Baseline μm with this point held out (leave-one-point-out).
    pub mu_held_out: Option<f64>,
    /// The catalogue entry whose predictions follow: the cause of the web's own diagnosis
    /// row (or the best of the explanations it cannot tell apart), else the dataset row's;
    /// None when neither names one.
    pub extension: Option<String>,
    /// That entry's μm at its full fit.
    pub mu_extension: Option<f64>,
    /// That entry's μm with this point held out.
    pub mu_extension_held_out: Option<f64>,
    /// The baseline's own midwrap tension at the fit (eq. 10 with its μ and the exit
    /// tension held), N/m.
    pub model_mid_wrap_tension: Option<f64>,
    /// The point's logged conditions.
    pub at: Conditions,
    pub thickness_m: f64,
    pub density: f64,
    pub youngs_modulus: f64,
    pub permeability: Option<f64>,
}

/// Per-web residual summary (a group-by of the residual frame).
#[derive(Debug, Clone, PartialEq)]
pub struct WebResiduals {
    pub web_id: String,
    pub points: usize,
    pub chi2: f64,
    pub rms: f64,
    pub runs: Option<TestResult>,
}

/// Correlation of z with one covariate.
#[derive(Debug, Clone, PartialEq)]
pub struct CovariateTest {
    pub covariate: &'static str,
    pub points: usize,
    pub r: f64,
    pub p: f64,
    pub p_holm: f64,
}

/// Whether the baseline's residual structure is real, and along what.
#[derive(Debug, Clone, PartialEq)]
pub struct Structure {
    pub per_web: Vec<WebResiduals>,
    pub chi2: Option<TestResult>,
    pub chi2_dof: f64,
    pub chi2_p_holm: Option<f64>,
    pub runs: Option<TestResult>,
    pub runs_p_holm: Option<f64>,
    pub covariates: Vec<CovariateTest>,
    /// Some test of the family rejects at 5 % after Holm.
    pub real: bool,
    /// The covariate the residuals follow most significantly (Holm-adjusted p < 5 %).
    pub covariate: Option<&'static str>,
}

/// Significance level of the structure family.
pub const STRUCTURE_LEVEL: f64 = 0.05;

/// Covariates tried, with the residual-table column they come from: logged or design
/// quantities only (not the midwrap tension, which is the response's own function).
pub const COVARIATES: [(&str, &str); 9] = [
    ("speed", "ln_speed"),
    ("exit_tension", "exit_tension"),
    ("temperature", "temperature_c"),
    ("relative_humidity", "rh_pct"),
    ("pressure", "pressure_pa"),
    ("web_width", "web_width_m"),
    ("thickness", "thickness_m"),
    ("density", "density"),
    ("youngs_modulus", "youngs_modulus"),
];

/// Residual rows of every point from baseline fitted and held-out μ.
pub fn rows(
    data: &[WebData],
    fitted: &[Vec<Option<f64>>],
    held_out: &[Vec<Option<f64>>],
) -> Vec<ResidualRow> {
    let mut out = Vec::new();
    for (w, web) in data.iter().enumerate() {
        for (i, p) in web.points.iter().enumerate() {
            let mu_b = fitted[w][i];
            out.push(ResidualRow {
                web_id: web.web_id.clone(),
                test_id: p.test_id.clone(),
                speed: p.speed,
                mu_d: p.mu_d,
                se: p.se,
                mu_baseline: mu_b,
                residual: mu_b.map(|m| p.mu_d - m),
                mu_held_out: held_out[w][i],
                extension: None,
                mu_extension: None,
                mu_extension_held_out: None,
                model_mid_wrap_tension: mu_b.map(|m| {
                    0.5 * p.at.exit_tension * (1.0 + (-m * web.case.roller.wrap_angle).exp())
                }),
                at: p.at.clone(),
                thickness_m: web.catalog.thickness_m,
                density: web.catalog.density_kg_per_m3,
                youngs_modulus: web.catalog.youngs_modulus_pa,
                permeability: web.catalog.permeability_m2,
            });
        }
    }
    out
}

/// Set the predictions of catalogue entry `id` at web `web_id` (its full fit and held-out
/// μ at each of the web's points, in the order of [`rows`]) beside the baseline's.
pub fn add_extension(
    rows: &mut [ResidualRow],
    web_id: &str,
    id: &str,
    fitted: &[Option<f64>],
    held_out: &[Option<f64>],
) {
    let mine = rows.iter_mut().filter(|r| r.web_id == web_id);
    for (r, (f, h)) in mine.zip(fitted.iter().zip(held_out)) {
        r.extension = Some(id.to_string());
        r.mu_extension = *f;
        r.mu_extension_held_out = *h;
    }
}

/// The residual frame: point columns joined with the catalog columns by web.
pub fn frame(rows: &[ResidualRow]) -> PolarsResult<LazyFrame> {
    let points = df!(
        "web_id" => rows.iter().map(|r| r.web_id.clone()).collect::<Vec<_>>(),
        "test_id" => rows.iter().map(|r| r.test_id.clone()).collect::<Vec<_>>(),
        "speed" => rows.iter().map(|r| r.speed).collect::<Vec<_>>(),
        "ln_speed" => rows.iter().map(|r| r.speed.ln()).collect::<Vec<_>>(),
        "mu_d" => rows.iter().map(|r| r.mu_d).collect::<Vec<_>>(),
        "se" => rows.iter().map(|r| r.se).collect::<Vec<_>>(),
        "residual" => rows.iter().map(|r| r.residual).collect::<Vec<_>>(),
        "exit_tension" => rows.iter().map(|r| r.at.exit_tension).collect::<Vec<_>>(),
        "temperature_c" => rows.iter().map(|r| r.at.temperature_c).collect::<Vec<_>>(),
        "rh_pct" => rows.iter().map(|r| r.at.rh_pct).collect::<Vec<_>>(),
        "pressure_pa" => rows.iter().map(|r| r.at.pressure_pa).collect::<Vec<_>>(),
        "web_width_m" => rows.iter().map(|r| r.at.web_width_m).collect::<Vec<_>>(),
    )?;
    let mut seen: Vec<&ResidualRow> = Vec::new();
    for r in rows {
        if !seen.iter().any(|s| s.web_id == r.web_id) {
            seen.push(r);
        }
    }
    let catalog = df!(
        "web_id" => seen.iter().map(|r| r.web_id.clone()).collect::<Vec<_>>(),
        "thickness_m" => seen.iter().map(|r| r.thickness_m).collect::<Vec<_>>(),
        "density" => seen.iter().map(|r| r.density).collect::<Vec<_>>(),
        "youngs_modulus" => seen.iter().map(|r| r.youngs_modulus).collect::<Vec<_>>(),
        "permeability" => seen.iter().map(|r| r.permeability).collect::<Vec<_>>(),
    )?;
    Ok(points
        .lazy()
        .with_columns([(col("residual") / col("se")).alias("z")])
        .left_join(catalog.lazy(), col("web_id"), col("web_id")))
}

fn f64_col(df: &DataFrame, name: &str) -> PolarsResult<Vec<Option<f64>>> {
    let ca = df.column(name)?.f64()?;
    Ok((0..ca.len()).map(|i| ca.get(i)).collect())
}

fn str_col(df: &DataFrame, name: &str) -> PolarsResult<Vec<String>> {
    let ca = df.column(name)?.str()?;
    Ok((0..ca.len())
        .map(|i| ca.get(i).unwrap_or_default().to_string())
        .collect())
}

/// The correlation of z with each covariate that varies (sums by polars expressions),
/// its Holm-adjusted p left at 1 until the family is complete.
fn covariate_tests(lf: &LazyFrame) -> PolarsResult<Vec<CovariateTest>> {
    let mut covs: Vec<CovariateTest> = Vec::new();
    for (name, column) in COVARIATES {
        let c = lf
            .clone()
            .filter(col(column).is_not_null())
            .select([
                len().alias("n"),
                ((col(column) - col(column).mean()) * (col("z") - col("z").mean()))
                    .sum()
                    .alias("sxy"),
                ((col(column) - col(column).mean()) * (col(column) - col(column).mean()))
                    .sum()
                    .alias("sxx"),
                ((col("z") - col("z").mean()) * (col("z") - col("z").mean()))
                    .sum()
                    .alias("syy"),
                col(column).max().alias("hi"),
                col(column).min().alias("lo"),
            ])
            .collect()?;
        let get = |k: &str| {
            f64_col(&c, k)
                .ok()
                .and_then(|v| v.first().copied().flatten())
        };
        let m = c.column("n")?.u32()?.get(0).unwrap_or(0) as usize;
        let (Some(sxy), Some(sxx), Some(syy), Some(hi), Some(lo)) =
            (get("sxy"), get("sxx"), get("syy"), get("hi"), get("lo"))
        else {
            continue;
        };
        let scale = hi.abs().max(lo.abs());
        // A covariate that does not vary (relative spread below 10⁻⁶) is not tried.
        if m < 3 || sxx <= (1e-6 * scale).powi(2) * m as f64 || syy <= 0.0 {
            continue;
        }
        let r = (sxy / (sxx * syy).sqrt()).clamp(-1.0, 1.0);
        covs.push(CovariateTest {
            covariate: name,
            points: m,
            r,
            p: correlation_p(r, m),
            p_holm: 1.0,
        });
    }
    Ok(covs)
}

/// Decide whether the residual structure is real, from the residual rows and the number
/// of fitted parameters.
pub fn structure(rows: &[ResidualRow], fitted_params: usize) -> PolarsResult<Structure> {
    let lf = frame(rows)?.filter(col("z").is_not_null());
    // Per web: points, χ², rms; runs of signs along speed.
    let per = lf
        .clone()
        .group_by_stable([col("web_id")])
        .agg([
            len().alias("points"),
            (col("z") * col("z")).sum().alias("chi2"),
            (col("residual") * col("residual")).mean().alias("ms"),
        ])
        .sort(["web_id"], SortMultipleOptions::default())
        .collect()?;
    let sorted = lf
        .clone()
        .sort(["web_id", "speed"], SortMultipleOptions::default())
        .select([col("web_id"), col("z")])
        .collect()?;
    let ids = str_col(&sorted, "web_id")?;
    let zs = f64_col(&sorted, "z")?;
    let mut sequences: Vec<(String, Vec<f64>)> = Vec::new();
    for (id, z) in ids.iter().zip(&zs) {
        match sequences.last_mut() {
            Some((last, v)) if last == id => v.push(z.unwrap_or(0.0)),
            _ => sequences.push((id.clone(), vec![z.unwrap_or(0.0)])),
        }
    }
    let per_ids = str_col(&per, "web_id")?;
    let n_ca = per.column("points")?.u32()?;
    let n_per: Vec<Option<u32>> = (0..n_ca.len()).map(|i| n_ca.get(i)).collect();
    let chi_per = f64_col(&per, "chi2")?;
    let ms_per = f64_col(&per, "ms")?;
    let per_web: Vec<WebResiduals> = per_ids
        .iter()
        .enumerate()
        .map(|(k, id)| WebResiduals {
            web_id: id.clone(),
            points: n_per[k].unwrap_or(0) as usize,
            chi2: chi_per[k].unwrap_or(f64::NAN),
            rms: ms_per[k].unwrap_or(f64::NAN).sqrt(),
            runs: sequences
                .iter()
                .find(|s| &s.0 == id)
                .and_then(|s| runs_test(std::slice::from_ref(&s.1))),
        })
        .collect();
    let n: usize = per_web.iter().map(|w| w.points).sum();
    let all_z: Vec<f64> = zs.iter().flatten().copied().collect();
    let chi2_dof = n as f64 - fitted_params as f64;
    let chi2 = chi_square_test(&all_z, chi2_dof);
    let seqs: Vec<Vec<f64>> = sequences.into_iter().map(|s| s.1).collect();
    let runs = runs_test(&seqs);
    let covs = covariate_tests(&lf)?;
    // One family: χ², runs, every covariate tried.
    let mut family: Vec<Option<f64>> = vec![chi2.map(|t| t.p_value), runs.map(|t| t.p_value)];
    family.extend(covs.iter().map(|c| Some(c.p)));
    let adj = holm(&family);
    let mut covariates = covs;
    for (c, a) in covariates.iter_mut().zip(&adj[2..]) {
        c.p_holm = a.unwrap_or(1.0);
    }
    let real = adj.iter().flatten().any(|p| *p < STRUCTURE_LEVEL);
    let covariate = covariates
        .iter()
        .filter(|c| c.p_holm < STRUCTURE_LEVEL)
        .min_by(|a, b| a.p.total_cmp(&b.p))
        .map(|c| c.covariate)
        .or_else(|| (adj[1].is_some_and(|p| p < STRUCTURE_LEVEL)).then_some("speed"));
    Ok(Structure {
        per_web,
        chi2,
        chi2_dof,
        chi2_p_holm: adj[0],
        runs,
        runs_p_holm: adj[1],
        covariates,
        real,
        covariate,
    })
}
