//! The paper's Tables 3 (roughness), 4 (fitted contact parameters) and 5 (engagement
//! heights).

use crate::output::parquet::Table;

use super::{f64s, html_table, kpa, num, range, strs, um, Missing, RunResults, Section};

/// Tables 3, 4 and 5.
pub(super) fn tables_section(r: &RunResults) -> Section {
    let mut s = String::new();
    if let Some(t) = r.table("roughness_summary") {
        s.push_str(&table3_html(t)?);
    }
    if let Some(t) = r.table("contact_fits") {
        s.push_str(&table4_html(t)?);
    }
    if let Some(t) = r.table("engagement_heights") {
        s.push_str(&table5_html(t)?);
    }
    if s.is_empty() {
        return Err(Missing("roughness_summary, contact_fits, engagement_heights".into()).into());
    }
    Ok(s)
}

/// Table 3: roughness per surface, mean ± standard deviation over locations.
fn table3_html(t: &Table) -> Section {
    let mut s = String::new();
    let id = strs(t, "surface_id")?;
    let roller = t.bools("is_roller")?;
    let (p, ps, z, zs) = (
        f64s(t, "S5p_mean_m")?,
        f64s(t, "S5p_std_m")?,
        f64s(t, "S10z_mean_m")?,
        f64s(t, "S10z_std_m")?,
    );
    let (ratio, a) = (f64s(t, "S10z_over_S5p")?, f64s(t, "alpha_eq12_m")?);
    let n = t.i64s("n_locations")?;
    let rows: Vec<Vec<String>> = (0..id.len())
        .map(|k| {
            vec![
                format!(
                    "{}{}",
                    id[k],
                    if roller[k] == Some(true) {
                        " (roller)"
                    } else {
                        ""
                    }
                ),
                n[k].map_or("—".into(), |x| x.to_string()),
                format!("{} ± {}", um(p[k]), um(ps[k])),
                format!("{} ± {}", um(z[k]), um(zs[k])),
                num(ratio[k], 2),
                um(a[k]),
            ]
        })
        .collect();
    s.push_str("<h3>Table 3: roughness (µm, mean ± standard deviation over locations)</h3>");
    s.push_str(&html_table(
        &[
            "surface",
            "locations",
            "Rpm (S5p)",
            "Rz (S10z)",
            "Rz/Rpm",
            "α eq. 12",
        ],
        &rows,
    ));
    Ok(s)
}

/// Table 4: the fitted contact parameters per web.
fn table4_html(t: &Table) -> Section {
    let mut s = String::new();
    let w = strs(t, "web_id")?;
    let src = strs(t, "mu0_source")?;
    let g = |c: &str| f64s(t, c);
    let (mu0, am, bm) = (g("mu0")?, g("alpha_fit_m")?, g("beta_fit_Pa")?);
    let (arl, arh, brl, brh) = (
        g("alpha_range_low_m")?,
        g("alpha_range_high_m")?,
        g("beta_range_low_Pa")?,
        g("beta_range_high_Pa")?,
    );
    let (ml, mh) = (g("mu0_range_low")?, g("mu0_range_high")?);
    let (asl, ash, bsl, bsh) = (
        g("alpha_ci95_scaled_low_m")?,
        g("alpha_ci95_scaled_high_m")?,
        g("beta_ci95_scaled_low_Pa")?,
        g("beta_ci95_scaled_high_Pa")?,
    );
    let (birge, ar) = (g("birge_ratio")?, g("alpha_refined_m")?);
    let failed = t.i64s("failed_solves")?;
    let rows: Vec<Vec<String>> = (0..w.len())
        .map(|k| {
            vec![
                w[k].clone(),
                format!("{} ({})", num(mu0[k], 2), src[k]),
                um(am[k]),
                kpa(bm[k]),
                range(arl[k], arh[k], um),
                range(brl[k], brh[k], kpa),
                range(ml[k], mh[k], |v| num(v, 2)),
                um(ar[k]),
                range(asl[k], ash[k], um),
                range(bsl[k], bsh[k], kpa),
                num(birge[k], 1),
                failed[k].map_or("—".into(), |x| x.to_string()),
            ]
        })
        .collect();
    s.push_str("<h3>Table 4: fitted contact parameters</h3>");
    s.push_str(&html_table(
        &[
            "web",
            "μ0 (source)",
            "α_m µm",
            "β_m kPa",
            "α range µm",
            "β range kPa",
            "μ0 range",
            "α refined µm",
            "α 95 % scaled µm",
            "β 95 % scaled kPa",
            "Birge ratio",
            "failed solves",
        ],
        &rows,
    ));
    s.push_str("<p class=\"note\">Ranges: the second-sweep optima over the μ0 study and the web's own μ0. Intervals: profile likelihood with Δχ² = 3.84 × Birge ratio; “open” where the interval does not close inside the searched range.</p>");
    Ok(s)
}

/// Table 5: engagement heights per web by each rule.
fn table5_html(t: &Table) -> Section {
    let mut s = String::new();
    let w = strs(t, "web_id")?;
    let g = |c: &str| f64s(t, c);
    let (aw, ar, sum, rms, max) = (
        g("alpha_web_m")?,
        g("alpha_roller_m")?,
        g("alpha_c_sum_m")?,
        g("alpha_c_rms_m")?,
        g("alpha_c_max_m")?,
    );
    let (sci, rci, ratio) = (
        g("alpha_c_sum_ci95_m")?,
        g("alpha_c_rms_ci95_m")?,
        g("Rz_over_Rpm_web")?,
    );
    let rule = strs(t, "selected_rule")?;
    let rows: Vec<Vec<String>> = (0..w.len())
        .map(|k| {
            vec![
                w[k].clone(),
                um(aw[k]),
                um(ar[k]),
                format!("{} ± {}", um(sum[k]), um(sci[k])),
                format!("{} ± {}", um(rms[k]), um(rci[k])),
                um(max[k]),
                num(ratio[k], 2),
                if rule[k].is_empty() {
                    "none (outside the rule)".into()
                } else {
                    rule[k].clone()
                },
            ]
        })
        .collect();
    s.push_str("<h3>Table 5: engagement heights (µm; ± 95 % from the location spread)</h3>");
    s.push_str(&html_table(
        &[
            "web",
            "α_w",
            "α_r",
            "α_c sum",
            "α_c rms",
            "α_c max",
            "Rz/Rpm",
            "selected rule",
        ],
        &rows,
    ));
    Ok(s)
}
