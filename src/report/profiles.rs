//! Fig. 2: the clearance and pressure profiles of each web at its fitted parameters.

use std::fmt::Write;

use super::svg::{fmt_num, Axis, Plot, Scale, Style};
use super::{f64s, num, strs, webs, RunResults, Section, PALETTE};

/// Fig. 2: clearance and pressure per web at its fitted parameters.
pub(super) fn profiles_section(r: &RunResults) -> Section {
    let t = r.need("web_profiles")?;
    let (web, speed, x) = (
        strs(t, "web_id")?,
        f64s(t, "speed_m_per_s")?,
        f64s(t, "x_m")?,
    );
    let (h, p, pc) = (
        f64s(t, "clearance_m")?,
        f64s(t, "air_pressure_Pa")?,
        f64s(t, "contact_pressure_Pa")?,
    );
    let wrap = t.bools("on_wrap")?;
    let mu = f64s(t, "mu")?;
    let mut s = String::from(
        "<p>Each web solved at its fitted (α<sub>m</sub>, β<sub>m</sub>) and μ0 with the exit \
         tension held, at half, once and twice its predicted 50 % traction-loss speed \
         (<code>web_profiles</code>). x is measured from the entry tangency; the wrap is \
         shaded. Top: clearance h. Bottom: air pressure above ambient (solid) and contact \
         pressure P<sub>c</sub> (dashed).</p><div class=\"grid\">",
    );
    for w in webs(t)? {
        let idx: Vec<usize> = (0..web.len()).filter(|&k| web[k] == w).collect();
        let mut speeds: Vec<f64> = idx.iter().filter_map(|&k| speed[k]).collect();
        speeds.sort_by(f64::total_cmp);
        speeds.dedup();
        let on: Vec<f64> = idx
            .iter()
            .filter(|&&k| wrap[k] == Some(true))
            .filter_map(|&k| x[k])
            .collect();
        let (Some(x0), Some(x1)) = (
            on.iter().cloned().reduce(f64::min),
            on.iter().cloned().reduce(f64::max),
        ) else {
            continue;
        };
        let len = x1 - x0;
        let (lo, hi) = (-0.3 * len, 1.3 * len);
        let shown = |k: &usize| x[*k].is_some_and(|v| v - x0 >= lo && v - x0 <= hi);
        let hmax_wrap = idx
            .iter()
            .filter(|&&k| wrap[k] == Some(true))
            .filter_map(|&k| h[k])
            .fold(0.0, f64::max);
        let ymax = 2.5 * hmax_wrap * 1e6;
        let xa = Axis::linear("x from entry tangency (mm)", lo * 1e3, hi * 1e3);
        let mut ph = Plot::new(
            &format!("prof-h-{w}"),
            &format!("{w}: clearance"),
            330.0,
            210.0,
            xa.clone(),
            Axis::linear("h (µm)", 0.0, ymax),
        );
        let ambient = idx.first().and_then(|&k| p[k]).unwrap_or(101_325.0);
        let gauge: Vec<f64> = idx
            .iter()
            .filter(|k| shown(k))
            .flat_map(|&k| [p[k].map(|v| v - ambient), pc[k]])
            .flatten()
            .collect();
        let ya = Axis::fit(
            "pressure (Pa)",
            Scale::Linear,
            gauge.into_iter().chain([0.0]),
            0.08,
        );
        let mut pp = Plot::new(
            &format!("prof-p-{w}"),
            &format!("{w}: pressures"),
            330.0,
            210.0,
            xa,
            ya,
        );
        for (n, v) in speeds.iter().enumerate() {
            let c = PALETTE[n % PALETTE.len()];
            let ks: Vec<usize> = idx
                .iter()
                .cloned()
                .filter(|&k| speed[k] == Some(*v))
                .collect();
            let xy = |vals: &[Option<f64>], scale: f64, off: f64| -> Vec<(f64, f64)> {
                ks.iter()
                    .filter(|k| shown(k))
                    .map(|&k| {
                        (
                            (x[k].unwrap_or(f64::NAN) - x0) * 1e3,
                            vals[k].map_or(f64::NAN, |y| (y - off) * scale),
                        )
                    })
                    .collect()
            };
            ph.line(xy(&h, 1e6, 0.0), Style::solid(c, 1.4));
            pp.line(xy(&p, 1.0, ambient), Style::solid(c, 1.4));
            pp.line(xy(&pc, 1.0, 0.0), Style::dashed(c, 1.2, "4 2"));
            let m = ks.first().and_then(|&k| mu[k]);
            ph.legend_line(
                &format!("{} m/s, μ {}", fmt_num(*v), num(m, 3)),
                Style::solid(c, 1.4),
            );
        }
        for plot in [&mut ph, &mut pp] {
            plot.band(0.0, len * 1e3, "#f1f1f1");
        }
        let _ = write!(
            s,
            "<div class=\"pair\">{}{}</div>",
            ph.render(),
            pp.render()
        );
    }
    s.push_str("</div>");
    Ok(s)
}
