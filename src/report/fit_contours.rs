//! Fig. 4: the fit error ε² contoured over (α, β), per web and over the μ0 study.

use std::fmt::Write;

use crate::output::parquet::{OutputError, Table};

use super::svg::{Axis, Marker, Plot, Scale, Style};
use super::{contour, esc, f64s, kpa, legend_html, strs, um, RunResults, Section, LEVELS};

/// One panel of error contours (Fig. 4).
fn contour_panel(
    id: &str,
    title: &str,
    surf: &Table,
    web: &str,
    mu0: f64,
    marks: &[(f64, f64, Marker, &str)],
) -> Result<Option<String>, OutputError> {
    let (w, m, sweep) = (
        strs(surf, "web_id")?,
        f64s(surf, "mu0")?,
        surf.i64s("sweep")?,
    );
    let (a, b, e) = (
        f64s(surf, "alpha_grid_m")?,
        f64s(surf, "beta_grid_Pa")?,
        f64s(surf, "error2")?,
    );
    let mine = |k: usize| w[k] == web && m[k] == Some(mu0);
    let grid: Vec<usize> = (0..w.len())
        .filter(|&k| mine(k) && sweep[k] == Some(1))
        .collect();
    if grid.len() < 4 {
        return Ok(None);
    }
    let axis = |v: &[Option<f64>]| {
        let mut u: Vec<f64> = grid.iter().filter_map(|&k| v[k]).collect();
        u.sort_by(f64::total_cmp);
        u.dedup();
        u
    };
    let (xs, ys) = (axis(&a), axis(&b));
    let mut z = vec![vec![None; ys.len()]; xs.len()];
    let mut failed = Vec::new();
    for &k in &grid {
        let (Some(ak), Some(bk)) = (a[k], b[k]) else {
            continue;
        };
        let i = xs.iter().position(|v| *v == ak);
        let j = ys.iter().position(|v| *v == bk);
        if let (Some(i), Some(j)) = (i, j) {
            z[i][j] = e[k].filter(|v| *v > 0.0).map(f64::ln);
            if e[k].is_none() {
                failed.push((ak * 1e6, bk / 1e3));
            }
        }
    }
    let vals: Vec<f64> = z.iter().flatten().flatten().cloned().collect();
    let (lmin, lmax) = (
        vals.iter().cloned().fold(f64::INFINITY, f64::min),
        vals.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
    );
    let xs_um: Vec<f64> = xs.iter().map(|v| v * 1e6).collect();
    let ys_k: Vec<f64> = ys.iter().map(|v| v / 1e3).collect();
    let mut p = Plot::new(
        id,
        title,
        330.0,
        260.0,
        Axis::fit(
            "α (µm)",
            Scale::Linear,
            [xs_um[0], xs_um[xs_um.len() - 1]],
            0.03,
        ),
        Axis::fit(
            "β (kPa)",
            Scale::Linear,
            [ys_k[0], ys_k[ys_k.len() - 1]],
            0.03,
        ),
    );
    if lmax > lmin {
        for (n, c) in LEVELS.iter().enumerate() {
            let level = lmin + (lmax - lmin) * (n as f64 + 0.5) / LEVELS.len() as f64;
            p.segments(
                contour::contour(&xs_um, &ys_k, &z, level),
                Style::solid(c, 1.3),
            );
        }
    }
    // The refined grid of sweep 2.
    let s2: Vec<usize> = (0..w.len())
        .filter(|&k| mine(k) && sweep[k] == Some(2))
        .collect();
    let ext = |v: &[Option<f64>], f: f64| {
        let u: Vec<f64> = s2.iter().filter_map(|&k| v[k]).map(|x| x * f).collect();
        (
            u.iter().cloned().fold(f64::INFINITY, f64::min),
            u.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        )
    };
    if !s2.is_empty() {
        let ((a0, a1), (b0, b1)) = (ext(&a, 1e6), ext(&b, 1e-3));
        p.rect([a0, b0, a1, b1], Style::dashed("#333", 1.0, "3 2"));
    }
    if !failed.is_empty() {
        p.points(failed, Marker::Cross, "#d00", 3.5);
    }
    for (x, y, mk, c) in marks {
        p.points(vec![(x * 1e6, y / 1e3)], *mk, c, 4.5);
    }
    Ok(Some(p.render()))
}

fn level_legend() -> String {
    let mut s = String::from(
        r#"<p class="legend">contour levels, ε² from the lowest to the highest on the grid, evenly spaced in log ε²: "#,
    );
    for c in LEVELS {
        let _ = write!(
            s,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="22" height="10"><path d="M1 5L21 5" stroke="{c}" stroke-width="3"/></svg>"#
        );
    }
    s.push_str(" (low → high)</p>");
    s
}

/// Fig. 4: ε² contours over (α, β).
pub(super) fn contours_section(r: &RunResults) -> Section {
    let surf = r.need("fit_error_surface")?;
    let fits = r.need("contact_fits")?;
    let (fw, fmu) = (strs(fits, "web_id")?, f64s(fits, "mu0")?);
    let (a1, b1) = (f64s(fits, "alpha_sweep1_m")?, f64s(fits, "beta_sweep1_Pa")?);
    let (am, bm) = (f64s(fits, "alpha_fit_m")?, f64s(fits, "beta_fit_Pa")?);
    let (ar, br) = (
        f64s(fits, "alpha_refined_m")?,
        f64s(fits, "beta_refined_Pa")?,
    );
    let mut s = String::from(
        "<p>Contours of ε² = Σ(μ<sub>d</sub> − μ<sub>m</sub>)² over the first 10 × 10 grid \
         (<code>fit_error_surface</code>, sweep 1), each web at its own μ0. Dashed box: the \
         refined grid of sweep 2. Markers: ",
    );
    s.push_str(&legend_html(&[
        (
            "first-sweep optimum".into(),
            Style::solid("#888", 1.0),
            Some(Marker::Circle),
        ),
        (
            "α_m, β_m (second sweep)".into(),
            Style::solid("#e15759", 1.0),
            Some(Marker::Square),
        ),
        (
            "Nelder–Mead refinement".into(),
            Style::solid("#f28e2b", 1.0),
            Some(Marker::Diamond),
        ),
        (
            "grid point with a failed solve".into(),
            Style::solid("#d00", 1.0),
            Some(Marker::Cross),
        ),
    ]));
    s.push_str("</p>");
    s.push_str(&level_legend());
    s.push_str("<div class=\"grid\">");
    for k in 0..fw.len() {
        let Some(mu0) = fmu[k] else { continue };
        let mut marks = Vec::new();
        if let (Some(a), Some(b)) = (a1[k], b1[k]) {
            marks.push((a, b, Marker::Circle, "#888"));
        }
        if let (Some(a), Some(b)) = (am[k], bm[k]) {
            marks.push((a, b, Marker::Square, "#e15759"));
        }
        if let (Some(a), Some(b)) = (ar[k], br[k]) {
            marks.push((a, b, Marker::Diamond, "#f28e2b"));
        }
        let title = format!("{} at μ0 = {mu0:.3}", fw[k]);
        if let Some(svg) =
            contour_panel(&format!("ctr-{}", fw[k]), &title, surf, &fw[k], mu0, &marks)?
        {
            s.push_str(&svg);
        }
    }
    s.push_str("</div>");
    // The μ0 study of one web, as the paper's Fig. 4 (web 5 when present).
    if let Some(sens) = r.table("mu0_sensitivity") {
        let sw = strs(sens, "web_id")?;
        let web = if sw.iter().any(|w| w == "web5") {
            "web5".to_string()
        } else {
            sw.first().cloned().unwrap_or_default()
        };
        let (smu, sa, sb) = (
            f64s(sens, "mu0")?,
            f64s(sens, "alpha_fit_m")?,
            f64s(sens, "beta_fit_Pa")?,
        );
        let rows: Vec<usize> = (0..sw.len()).filter(|&k| sw[k] == web).collect();
        if !rows.is_empty() {
            let _ = write!(
                s,
                "<h3>{} over the μ0 study</h3><p>The same contours at each μ0 of the sensitivity study (<code>mu0_sensitivity</code>): α stays where β moves.</p><div class=\"grid\">",
                esc(&web)
            );
            for &k in &rows {
                let Some(mu0) = smu[k] else { continue };
                let marks: Vec<_> = sa[k]
                    .zip(sb[k])
                    .map(|(a, b)| (a, b, Marker::Square, "#e15759"))
                    .into_iter()
                    .collect();
                let title = format!(
                    "{web} at μ0 = {mu0:.2}: α {} µm, β {} kPa",
                    um(sa[k]),
                    kpa(sb[k])
                );
                if let Some(svg) =
                    contour_panel(&format!("ctr-{web}-{k}"), &title, surf, &web, mu0, &marks)?
                {
                    s.push_str(&svg);
                }
            }
            s.push_str("</div>");
        }
    }
    Ok(s)
}
