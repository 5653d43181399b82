//! Fixture synthesis: raw lab files written from target summary values, deterministic
//! from a seed. `build_paper_dataset` writes the paper's eight webs and roller
//! (`data/paper-1999`), whose files reduce back to Tables 2 and 3 and to the
//! stack-compression β of webs 1, 5 and 8.
//!
//! Noise added (stated here and in `data/README.md`):
//! - height maps: a jittered lattice of Gaussian hills and pits (8 × 8 sites, 16 px
//!   pitch, 2.5 px radius) over white background roughness of 0.3 % of the expected Sz
//!   (below the 5 % Wolf threshold); five interior hills and five interior pits carry the
//!   sample's target heights (±8 % about the target mean), the others are lower filler
//!   features that tile the map so that interior motifs are closed; 0.1 % of points are
//!   dropouts (never within 3 px of a target apex); heights quantised to int16;
//! - location means of Rpm and Rz are spread exactly to Table 3's standard deviation;
//!   the five samples of a location scatter by ±3 % about it (zero mean);
//! - compression: load-cell noise 0.3 % of full scale, displacement noise 0.02 µm per
//!   ply, machine compliance 0.02 µm/N (recorded in the header);
//! - friction: μ noise 0.003 on the steady part, breakaway peak 0.015 above kinetic,
//!   strips at μ0 − 0.004, μ0, μ0 + 0.004;
//! - traction: three ramps per point with μd scattered by 0.002 (zero mean), load-cell
//!   noise 0.03 N, speed noise 2·10⁻⁶ in slip, torque sensor noise 0.5 %.

pub mod design;
pub mod writers;

use std::path::Path;

use crate::ingest::RollerEntry;
use crate::paper;
use crate::rng::Rng;
use crate::stats::contact::engagement_height;
use crate::stats::roughness::level;
use writers::{ascii_heightmap, write_file, x3p_bytes};

/// Map size of the synthetic samples: 128 × 128 px over the paper's 460 × 600 µm.
pub const MAP_N: usize = 128;
pub const MAP_SIZE_X_M: f64 = 460e-6;
pub const MAP_SIZE_Y_M: f64 = 600e-6;
const LATTICE: usize = 8;
const PITCH: f64 = 16.0;
const RADIUS_PX: f64 = 2.5;

/// A synthetic height map with its design targets.
pub struct SynthMap {
    pub nx: usize,
    pub ny: usize,
    pub dx: f64,
    pub dy: f64,
    pub z: Vec<f64>,
}

/// A height map whose levelled S5p and S5v equal `s5p` and `s5v` (m).
pub fn heightmap(rng: &mut Rng, s5p: f64, s5v: f64) -> SynthMap {
    let (nx, ny) = (MAP_N, MAP_N);
    let (dx, dy) = (MAP_SIZE_X_M / nx as f64, MAP_SIZE_Y_M / ny as f64);
    let sz_est = 1.1 * (s5p + s5v);
    // Sites: checkerboard of hills (even) and pits (odd), jittered by ±2 px.
    let mut sites = Vec::new();
    for j in 0..LATTICE {
        for i in 0..LATTICE {
            let jitter = |r: &mut Rng| (r.uniform() * 5.0).floor() - 2.0;
            let cx = (8.0 + PITCH * i as f64 + jitter(rng)) as usize;
            let cy = (8.0 + PITCH * j as f64 + jitter(rng)) as usize;
            let interior = (2..LATTICE - 2).contains(&i) && (2..LATTICE - 2).contains(&j);
            sites.push((cx, cy, (i + j) % 2 == 0, interior));
        }
    }
    // Five targets among the interior hills and pits, heights ±8 % with exact mean.
    let spread = [-0.08, -0.04, 0.0, 0.04, 0.08];
    let mut order: Vec<usize> = (0..spread.len()).collect();
    for k in (1..order.len()).rev() {
        let m = (rng.uniform() * (k + 1) as f64) as usize;
        order.swap(k, m.min(k));
    }
    let mut target = vec![None; sites.len()];
    let (mut nh, mut np) = (0, 0);
    for (k, s) in sites.iter().enumerate() {
        if !s.3 {
            continue;
        }
        if s.2 && nh < 5 {
            target[k] = Some(s5p * (1.0 + spread[order[nh]]));
            nh += 1;
        } else if !s.2 && np < 5 {
            target[k] = Some(-s5v * (1.0 + spread[order[np]]));
            np += 1;
        }
    }
    // Filler features: significant (> 9 % of Sz) yet below every target.
    let filler = |r: &mut Rng, t: f64| {
        let lo = (0.45 * t).max(0.09 * sz_est).min(0.8 * t);
        lo + (0.88 * t - lo) * r.uniform()
    };
    let mut heights: Vec<f64> = sites
        .iter()
        .zip(&target)
        .map(|(s, t)| match t {
            Some(v) => *v,
            None if s.2 => filler(rng, s5p * 0.92),
            None => -filler(rng, s5v * 0.92),
        })
        .collect();
    let background: Vec<f64> = (0..nx * ny)
        .map(|_| 0.003 * sz_est * rng.normal())
        .collect();
    let build = |h: &[f64]| -> Vec<f64> {
        let mut z = background.clone();
        let r2 = RADIUS_PX * RADIUS_PX;
        for (s, &hk) in sites.iter().zip(h) {
            let (x0, x1) = (s.0.saturating_sub(12), (s.0 + 13).min(nx));
            let (y0, y1) = (s.1.saturating_sub(12), (s.1 + 13).min(ny));
            for y in y0..y1 {
                for x in x0..x1 {
                    let d2 = (x as f64 - s.0 as f64).powi(2) + (y as f64 - s.1 as f64).powi(2);
                    z[y * nx + x] += hk * (-d2 / r2).exp();
                }
            }
        }
        z
    };
    // The mean plane depends (weakly) on the features: correct the targets' heights so
    // that their apexes sit exactly at the target above the levelled plane.
    let mut z = build(&heights);
    for _ in 0..4 {
        let lz = level(nx, ny, dx, dy, &z).expect("full map");
        for (k, s) in sites.iter().enumerate() {
            if let Some(t) = target[k] {
                heights[k] += t - lz[s.1 * nx + s.0];
            }
        }
        z = build(&heights);
    }
    // Dropouts away from the target apexes.
    let apexes: Vec<(usize, usize)> = sites
        .iter()
        .zip(&target)
        .filter(|(_, t)| t.is_some())
        .map(|(s, _)| (s.0, s.1))
        .collect();
    for k in 0..nx * ny {
        if rng.uniform() < 0.001 {
            let (x, y) = (k % nx, k / nx);
            if apexes
                .iter()
                .all(|&(ax, ay)| x.abs_diff(ax) > 3 || y.abs_diff(ay) > 3)
            {
                z[k] = f64::NAN;
            }
        }
    }
    SynthMap { nx, ny, dx, dy, z }
}

/// Location means with an exact sample standard deviation (n − 1) and mean.
fn spread_exact(mean: f64, std: f64, n: usize, rng: &mut Rng) -> Vec<f64> {
    let base: Vec<f64> = (0..n).map(|k| k as f64 - (n - 1) as f64 / 2.0).collect();
    let s = (base.iter().map(|v| v * v).sum::<f64>() / (n - 1) as f64).sqrt();
    let mut v: Vec<f64> = base.iter().map(|b| mean + std * b / s).collect();
    for k in (1..n).rev() {
        let m = ((rng.uniform() * (k + 1) as f64) as usize).min(k);
        v.swap(k, m);
    }
    v
}

/// Composite engagement height α_c by the rms rule (eq. 13) from Table 3 means.
pub fn paper_alpha_rms(web: usize) -> f64 {
    let (wp, _, wz, _) = paper::ROUGHNESS[web];
    let (rp, _, rz, _) = paper::ROUGHNESS[8];
    let (aw, ar) = (engagement_height(wp, wz), engagement_height(rp, rz));
    (aw * aw + ar * ar).sqrt() * 1e-6
}

/// A stack-compression log from α, β.
pub fn compression_log(
    rng: &mut Rng,
    web_id: &str,
    stack_id: &str,
    plies: u32,
    alpha: f64,
    beta: f64,
) -> String {
    let (len_mm, wid_mm) = (50.8, 12.7);
    let area = len_mm * wid_mm * 1e-6;
    let compliance_um_per_n = 0.02;
    let dmax = 1.4 * alpha;
    let pmax = beta * (dmax / alpha).powi(2);
    let mut s = format!(
        "# format = compression-log/1\n# web_id = {web_id}\n# stack_id = {stack_id}\n# date = 1999-02-15\n# plies = {plies}\n# specimen_length_mm = {len_mm}\n# specimen_width_mm = {wid_mm}\n# stack_height_mm = 5.1\n# machine_compliance_um_per_N = {compliance_um_per_n}\n# operator = synth\ndisplacement_um,load_N\n"
    );
    let n = 60;
    for k in 0..=n {
        let d = dmax * k as f64 / n as f64;
        let p = beta * (d / alpha).powi(2);
        let load = (p * area + 0.003 * pmax * area * rng.normal()).max(0.0);
        let disp_um = d * plies as f64 * 1e6
            + compliance_um_per_n * load
            + 0.02 * plies as f64 * rng.normal() * 0.1
            + 1e-6 * k as f64;
        s.push_str(&format!("{disp_um:.5},{load:.6}\n"));
    }
    s
}

/// A low-speed friction log for kinetic μk (static peak 0.015 above).
pub fn friction_log(rng: &mut Rng, web_id: &str, strip_id: &str, mu_k: f64) -> String {
    let theta = paper::WRAP_ANGLE_DEG.to_radians();
    let low = paper::STRIP_LOW_SIDE_N_PER_M * paper::STRIP_WIDTH_M;
    let mu_s = mu_k + 0.015;
    let mut s = format!(
        "# format = friction-log/1\n# web_id = {web_id}\n# roller_id = {}\n# strip_id = {strip_id}\n# date = 1999-02-10\n# wrap_angle_deg = {}\n# strip_width_m = {}\n# low_side_tension_N = {low}\n# slip_speed_m_per_s = {}\n# ambient_temperature_C = 21.1\n# relative_humidity_pct = 40\ntime_s,high_side_tension_N\n",
        paper::ROLLER_ID,
        paper::WRAP_ANGLE_DEG,
        paper::STRIP_WIDTH_M,
        paper::STRIP_SLIP_SPEED_M_PER_S
    );
    // Zero-mean noise on the steady part so the strip's mean is μk.
    let n = 600;
    let noise: Vec<f64> = (0..n).map(|_| 0.003 * rng.normal()).collect();
    let steady_from = 45;
    let m = noise[steady_from..].iter().sum::<f64>() / (n - steady_from) as f64;
    for k in 0..n {
        let t = k as f64 * 0.1;
        let mu = if t < 3.0 {
            mu_s * t / 3.0
        } else if t < 4.0 {
            mu_s + (mu_k - mu_s) * (t - 3.0)
        } else {
            mu_k
        };
        let mu = if k >= steady_from {
            mu + noise[k] - m
        } else {
            mu
        };
        let high = low * (mu * theta).exp();
        s.push_str(&format!("{t:.1},{high:.6}\n"));
    }
    s
}

/// Header values of a traction-tester log.
#[derive(Debug, Clone, PartialEq)]
pub struct TractionHeader {
    pub web_id: String,
    pub roller_id: String,
    pub test_id: String,
    pub date: String,
    pub speed: f64,
    /// Exit-tension set point (N/m).
    pub exit_tension: f64,
    pub web_width_m: f64,
    pub temperature_c: f64,
    pub rh_pct: f64,
    pub pressure_pa: f64,
    pub operator: String,
}

impl TractionHeader {
    /// The paper's tester: 175 N/m on a 0.75 m web at 21.1 °C, 50 % RH, 101 325 Pa.
    pub fn paper(web_id: &str, test_id: &str, speed: f64) -> Self {
        Self {
            web_id: web_id.into(),
            roller_id: paper::ROLLER_ID.into(),
            test_id: test_id.into(),
            date: "1999-03-01T10:00:00".into(),
            speed,
            exit_tension: paper::EXIT_TENSION_N_PER_M,
            web_width_m: paper::WEB_WIDTH_M,
            temperature_c: 21.1,
            rh_pct: 50.0,
            pressure_pa: 101_325.0,
            operator: "synth".into(),
        }
    }
}

/// A dynamic traction-tester log: `mus` holds the traction limit of each ramp; a ramp
/// with `None` is stopped before the web slips.
pub fn traction_log(
    rng: &mut Rng,
    web_id: &str,
    test_id: &str,
    speed: f64,
    mus: &[Option<f64>],
) -> String {
    traction_log_with(rng, &TractionHeader::paper(web_id, test_id, speed), mus)
}

/// A dynamic traction-tester log with the given header values.
pub fn traction_log_with(rng: &mut Rng, h: &TractionHeader, mus: &[Option<f64>]) -> String {
    let theta = paper::WRAP_ANGLE_DEG.to_radians();
    let w = h.web_width_m;
    let te = h.exit_tension * w;
    let r = paper::ROLLER_RADIUS_M;
    let thr = 3e-4;
    let speed = h.speed;
    let mut s = format!(
        "# format = traction-log/1\n# web_id = {}\n# roller_id = {}\n# test_id = {}\n# date = {}\n# wrap_angle_deg = {}\n# web_width_m = {w}\n# speed_setpoint_m_per_s = {speed}\n# exit_tension_setpoint_N_per_m = {}\n# ambient_temperature_C = {}\n# relative_humidity_pct = {}\n# barometric_pressure_Pa = {}\n# slip_threshold = {thr}\n# operator = {}\ntime_s,ramp,web_speed_m_per_s,roller_speed_m_per_s,roller_torque_N_m,entry_tension_N,exit_tension_N\n",
        h.web_id,
        h.roller_id,
        h.test_id,
        h.date,
        paper::WRAP_ANGLE_DEG,
        h.exit_tension,
        h.temperature_c,
        h.rh_pct,
        h.pressure_pa,
        h.operator
    );
    let mut t = 0.0;
    for (k, mu) in mus.iter().enumerate() {
        let dt_lim = mu.map(|m| te * (1.0 - (-m * theta).exp()));
        // Torque ramps to 15 % past the limit (or to 60 % of a 0.3 limit if it never slips).
        let dt_end = dt_lim.map_or(te * (1.0 - (-0.3 * theta).exp()) * 0.6, |d| 1.15 * d + 0.5);
        // Slip rises exponentially through the threshold at the limit.
        let width = dt_lim.map_or(1.0, |d| 0.02 * d + 0.2);
        let n = 200;
        for j in 0..n {
            let dtension = dt_end * j as f64 / (n - 1) as f64;
            let slip = match dt_lim {
                Some(d) => thr * ((dtension - d) / width).exp(),
                None => 1e-5,
            } + 2e-6 * rng.normal();
            let v = speed * (1.0 + 1e-4 * rng.normal());
            let exit = te + 0.03 * rng.normal();
            let entry = te - dtension + 0.03 * rng.normal();
            let torque = (exit - entry) * r * (1.0 + 0.005 * rng.normal());
            s.push_str(&format!(
                "{t:.3},{k},{v:.7},{:.7},{torque:.5},{entry:.4},{exit:.4}\n",
                v * (1.0 - slip.min(0.5))
            ));
            t += 0.1;
        }
        t += 5.0;
    }
    s
}

/// What `build_paper_dataset` wrote.
#[derive(Debug, Default, Clone, Copy)]
pub struct DatasetSummary {
    pub files: usize,
    pub bytes: u64,
}

/// Write the paper's dataset under `dir` (deterministic for a seed).
pub fn build_paper_dataset(dir: &Path, seed: u64) -> std::io::Result<DatasetSummary> {
    let root = Rng::new(seed);
    let mut out = DatasetSummary::default();
    let mut put = |rel: String, bytes: &[u8]| -> std::io::Result<()> {
        write_file(&dir.join(rel), bytes)?;
        out.files += 1;
        out.bytes += bytes.len() as u64;
        Ok(())
    };
    // Catalogs.
    let mut webs = String::from(
        "web_id,description,thickness_um,width_m,density_kg_per_m3,youngs_modulus_Pa,poisson_ratio,permeability_m2\n",
    );
    for (k, (d, c, rho, e)) in paper::WEBS.iter().enumerate() {
        webs.push_str(&format!(
            "{},{d},{c},{},{rho},{e:e},0.3,\n",
            paper::web_id(k),
            paper::WEB_WIDTH_M
        ));
    }
    put("catalog/webs.csv".into(), webs.as_bytes())?;
    put("catalog/rollers.csv".into(), paper_rollers_csv().as_bytes())?;
    paper_roughness(&root, &mut put)?;
    // Stack compression: webs 1, 5, 8; three stacks of 5.1 mm; α from the roughness by
    // the rms rule, as the paper did.
    for &(web, beta) in &paper::STACK_BETA {
        let k = web - 1;
        let plies = (5.1e-3 / (paper::WEBS[k].1 * 1e-6)).round() as u32;
        let alpha = paper_alpha_rms(k);
        for st in 1..=3 {
            let mut rng = root.fork(2000 + 10 * k as u64 + st);
            let text = compression_log(
                &mut rng,
                &paper::web_id(k),
                &format!("stack{st}"),
                plies,
                alpha,
                beta,
            );
            put(
                format!("compression/{}/stack{st}.csv", paper::web_id(k)),
                text.as_bytes(),
            )?;
        }
    }
    // Low-speed friction: three strips per web.
    for k in 0..8 {
        for (st, off) in [-0.004, 0.0, 0.004].iter().enumerate() {
            let mut rng = root.fork(3000 + 10 * k as u64 + st as u64);
            let text = friction_log(
                &mut rng,
                &paper::web_id(k),
                &format!("strip{}", st + 1),
                paper::MU_LOW_SPEED[k] + off,
            );
            put(
                format!("friction/{}/strip{}.csv", paper::web_id(k), st + 1),
                text.as_bytes(),
            )?;
        }
    }
    // Dynamic traction: one file per (web, speed) of Table 2; three ramps.
    for (row, &(speed, mus)) in paper::TRACTION.iter().enumerate() {
        for (k, mu) in mus.iter().enumerate() {
            let Some(mu) = *mu else { continue };
            let mut rng = root.fork(4000 + 100 * k as u64 + row as u64);
            let d: [f64; 3] = if mu > 0.0 {
                [-0.002, 0.0, 0.002]
            } else {
                [0.0; 3]
            };
            let mut ramps: Vec<Option<f64>> = d.iter().map(|x| Some(mu + x)).collect();
            // Web 2 at 0.51 m/s: a fourth ramp stopped before slip (reported, not used).
            if k == 1 && (speed - 0.51).abs() < 1e-9 {
                ramps.push(None);
            }
            let test_id = format!("{}-v{speed:.2}", paper::web_id(k));
            let text = traction_log(&mut rng, &paper::web_id(k), &test_id, speed, &ramps);
            put(
                format!("traction/{}/{test_id}.csv", paper::web_id(k)),
                text.as_bytes(),
            )?;
        }
    }
    Ok(out)
}

/// The paper dataset's roughness maps: four locations × five samples per web (X3P), two
/// × five on the roller (ASCII export), each location's Rpm and Rz drawn about Table 3's
/// mean and spread.
fn paper_roughness(
    root: &Rng,
    put: &mut dyn FnMut(String, &[u8]) -> std::io::Result<()>,
) -> std::io::Result<()> {
    for (k, &(rpm, rpm_sd, rz, rz_sd)) in paper::ROUGHNESS.iter().enumerate() {
        let is_roller = k == 8;
        let id = if is_roller {
            paper::ROLLER_ID.to_string()
        } else {
            paper::web_id(k)
        };
        let nloc = if is_roller { 2 } else { 4 };
        let mut rng = root.fork(1000 + k as u64);
        let rpm_loc = spread_exact(rpm, rpm_sd, nloc, &mut rng);
        // Same ordering for Rz: a location high in Rpm is high in Rz.
        let mut rz_loc = spread_exact(rz, rz_sd, nloc, &mut Rng::new(0));
        let mut idx: Vec<usize> = (0..nloc).collect();
        idx.sort_by(|&a, &b| rpm_loc[a].total_cmp(&rpm_loc[b]));
        rz_loc.sort_by(|a, b| a.total_cmp(b));
        let mut rz_by_loc = vec![0.0; nloc];
        for (rank, &l) in idx.iter().enumerate() {
            rz_by_loc[l] = rz_loc[rank];
        }
        for l in 0..nloc {
            let jitter = [-0.03, -0.015, 0.0, 0.015, 0.03];
            for (smp, jit) in jitter.iter().enumerate() {
                let p = rpm_loc[l] * (1.0 + jit) * 1e-6;
                let z10 = rz_by_loc[l] * (1.0 + jit) * 1e-6;
                let m = heightmap(&mut rng, p, z10 - p);
                let loc = format!("loc{}", l + 1);
                let name = format!("s{}", smp + 1);
                if is_roller {
                    let text = ascii_heightmap(&id, &loc, &name, m.nx, m.dx, m.dy, &m.z);
                    put(format!("roughness/{id}/{loc}/{name}.asc"), text.as_bytes())?;
                } else {
                    let bytes = x3p_bytes(m.nx, m.ny, m.dx, m.dy, &m.z, "1999-01-20T09:00:00");
                    put(format!("roughness/{id}/{loc}/{name}.x3p"), &bytes)?;
                }
            }
        }
    }
    Ok(())
}

/// `catalog/rollers.csv` with the paper's roller (the paper dataset and the designed
/// datasets share it).
pub(crate) fn paper_rollers_csv() -> String {
    rollers_csv(&[paper_roller_entry()])
}

/// The paper's roller as a catalog row (nonvented).
pub fn paper_roller_entry() -> RollerEntry {
    RollerEntry {
        roller_id: paper::ROLLER_ID.to_string(),
        description: "nonvented anodized aluminum roller".into(),
        radius_m: paper::ROLLER_RADIUS_M,
        length_m: paper::ROLLER_LENGTH_M,
        grooves: None,
    }
}

/// `catalog/rollers.csv` of `rollers`: the groove columns are written when one of them
/// is grooved (left empty on the nonvented rows), and left out otherwise.
pub fn rollers_csv(rollers: &[RollerEntry]) -> String {
    let grooved = rollers.iter().any(|r| r.grooves.is_some());
    let mut out = String::from("roller_id,description,radius_m,length_m");
    if grooved {
        out.push_str(",groove_pitch_m,groove_width_m,groove_depth_m");
    }
    out.push('\n');
    for r in rollers {
        out.push_str(&format!(
            "{},{},{},{}",
            r.roller_id, r.description, r.radius_m, r.length_m
        ));
        match (grooved, r.grooves) {
            (true, Some(g)) => out.push_str(&format!(",{},{},{}", g.pitch, g.width, g.depth)),
            (true, None) => out.push_str(",,,"),
            (false, _) => {}
        }
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ingest::logs::parse_rollers;
    use crate::physics::Grooves;

    #[test]
    fn the_rollers_catalog_reads_back_with_its_grooves() {
        let path = Path::new("catalog/rollers.csv");
        let smooth = paper_roller_entry();
        let plain = parse_rollers(path, &rollers_csv(std::slice::from_ref(&smooth))).unwrap();
        assert_eq!(plain.entries, vec![smooth.clone()]);
        assert!(!paper_rollers_csv().contains("groove"));
        let mut grooved = smooth.clone();
        grooved.roller_id = "roller2".into();
        grooved.grooves = Some(Grooves::try_new(4e-3, 1e-3, 0.3e-3).unwrap());
        let both = [smooth, grooved];
        let back = parse_rollers(path, &rollers_csv(&both)).unwrap();
        assert_eq!(back.entries, both.to_vec());
    }
}
