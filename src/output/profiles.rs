//! The `simulate --out` table: one row per grid node and speed.

use crate::physics::SpeedPoint;

use super::parquet::{Column, Table};

/// Profiles of every converged speed, stacked, with the speed as the first column.
pub fn profiles_table(points: &[&SpeedPoint], case_label: &str) -> Table {
    let mut t = Table::new("profiles");
    let mut speed = Vec::new();
    let mut tension = Vec::new();
    let (mut x, mut h, mut p, mut pc, mut w) = (vec![], vec![], vec![], vec![], vec![]);
    for pt in points {
        let pr = &pt.profiles;
        speed.extend(std::iter::repeat_n(pt.speed, pr.x.len()));
        tension.extend(std::iter::repeat_n(pt.tension, pr.x.len()));
        x.extend_from_slice(&pr.x);
        h.extend_from_slice(&pr.clearance);
        p.extend_from_slice(&pr.air_pressure);
        pc.extend_from_slice(&pr.contact_pressure);
        w.extend_from_slice(&pr.displacement);
    }
    t.push(Column::f64(
        "speed_m_per_s",
        "m/s",
        "transport speed V = Vw = Vr",
        speed,
    ))
    .push(Column::f64(
        "tension_N_per_m",
        "N/m",
        "tension used in eqs. 6 and 8",
        tension,
    ))
    .push(Column::f64(
        "x_m",
        "m",
        "position along the web from the entry end",
        x,
    ))
    .push(Column::f64(
        "clearance_m",
        "m",
        "web-roller clearance h = w + delta",
        h,
    ))
    .push(Column::f64(
        "air_pressure_Pa",
        "Pa",
        "absolute air pressure p",
        p,
    ))
    .push(Column::f64(
        "contact_pressure_Pa",
        "Pa",
        "asperity contact pressure Pc",
        pc,
    ))
    .push(Column::f64(
        "displacement_m",
        "m",
        "web displacement w from the string path, positive away from the roller",
        w,
    ))
    .meta("webtraction.case", case_label);
    t
}
