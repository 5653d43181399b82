//! Residual and analytic Jacobian of the discretised model (eqs. 3, 4, 6, 7).
//!
//! Unknowns are interleaved and scaled: x[2i] = p_i / Patm, x[2i+1] = w_i / h₀ with
//! h₀ = 1 µm. With that ordering the Jacobian has 4 sub- and 4 super-diagonals.
//!
//! **Air film** (eq. 4, compressible, first-order slip): written as a constant flux
//! G = Λ p h − (p h³ + 6 λa Patm h²) dp/dx, Λ = 6 μa (Vw + Vr), and discretised by finite
//! volumes with the exponentially fitted (Scharfetter–Gummel / Il'in) face flux
//!   G_{i+½} = (A/Δx) [B(−z) p_i − B(z) p_{i+1}],  z = Λ h Δx / A,  B(z) = z/(eᶻ − 1),
//! with A and h at the face. It is exact for locally constant coefficients, reduces to
//! central differences for small z and to upwinding for large z, so pressures stay
//! monotone at any bearing number. The row of node i is G_{i+½} − G_{i−½} = 0: the
//! discrete mass flux is the same through every face. p = Patm at both ends.
//!
//! **Web** (eq. 6 as fixed in the model notes): with u = w − w_q,
//!   D u'''' + k u + (ρV² − T) u'' = (p − Patm) + Pc(w + δ) − Pc(w_q + δ)   (System)
//!   D w'''' − T w'' = Pc(w + δ) − (T/R)·[wrap]                             (QuiescentSystem)
//! Central differences; simple supports w = w'' = 0 at both ends via odd ghost nodes.
//! The shell stiffness k and the belt-wrap load act on the wrap only (node weights from
//! `Grid::wrap_fraction`).
//!
//! **Contact** (eq. 3) on the mechanical clearance h = w + δ (eq. 7). The air sees
//! max-like smooth floor h_air = f + ½((h − f) + sqrt((h − f)² + f²)), f = `air_gap_floor`,
//! so crushed asperities (h ≤ 0, extreme loads only) never close the film.
//!
//! Extensions enter through [`ExtraTerm`]: a local source added to a node's Reynolds
//! and/or web row with its derivatives, without touching the rest of the assembly.

use super::banded::BandMatrix;
use super::grid::Grid;
use super::newton::BandedSystem;
use super::params::{Air, Parabolic, PhysicsOptions};

/// Displacement scale h₀ (m) of the scaled unknowns.
pub const W_SCALE: f64 = 1e-6;

/// Which sweep is being solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// No air (p ≡ Patm), V = 0, belt-wrap load on the wrap, no shell stiffness.
    Quiescent,
    /// Air film and web coupled, about the quiescent state.
    Coupled,
}

/// A local term added to the equations of one node. Values are in the units of the
/// row: Reynolds rows in the scaled flux units of [`face_flux`], web rows in Pa (the
/// assembly divides by Patm). Derivatives are with respect to the *scaled* unknowns
/// P = p/Patm and W = w/h₀.
pub trait ExtraTerm: Send + Sync {
    /// Reynolds-row source at node i: (value, ∂/∂P_i, ∂/∂W_i).
    fn reynolds(&self, _i: usize, _p: f64, _w: f64) -> (f64, f64, f64) {
        (0.0, 0.0, 0.0)
    }
    /// Web-row load at node i (Pa, positive lifts the web): (value, ∂/∂P_i, ∂/∂W_i).
    fn web(&self, _i: usize, _p: f64, _w: f64) -> (f64, f64, f64) {
        (0.0, 0.0, 0.0)
    }
}

/// B(z) = z/(eᶻ − 1) and its derivative, stable for every z; one exponential.
#[inline]
pub fn bernoulli(z: f64) -> (f64, f64) {
    if z.abs() < 0.25 {
        // Bernoulli-number series B(z) = Σ Bₙ zⁿ/n!; the first omitted term, B₁₀ z¹⁰/10!,
        // is below 2·10⁻¹⁴ here. Most faces of a thin film sit in this range.
        let z2 = z * z;
        let b = 1.0 - 0.5 * z
            + z2 * (1.0 / 12.0 + z2 * (-1.0 / 720.0 + z2 * (1.0 / 30240.0 - z2 / 1_209_600.0)));
        let db =
            -0.5 + z * (1.0 / 6.0 + z2 * (-1.0 / 180.0 + z2 * (1.0 / 5040.0 - z2 / 151_200.0)));
        (b, db)
    } else if z > 1.0 {
        // In terms of e^{−z} < 0.37: no cancellation, no overflow.
        let e = (-z).exp();
        let em = e - 1.0;
        (z * e / (-em), e * (-em - z) / (em * em))
    } else {
        let em = z.exp_m1(); // eᶻ − 1, accurate for small |z|
        let ez = 1.0 + em;
        (z / em, (em - z * ez) / (em * em))
    }
}

/// Scaled face flux G̃ = A [B(−z) P_a − B(z) P_b], A = P_f H_f³ + 6 Kn H_f², z = σ H_f / A,
/// and its derivatives (∂P_a, ∂P_b, ∂H_a, ∂H_b). H are air gaps in units of h₀,
/// Kn = λa/h₀ (0 without slip), σ = Λ Δx / (Patm h₀²). The physical flux is
/// G = G̃ · Patm² h₀³ / Δx.
#[inline]
pub fn face_flux(pa: f64, pb: f64, ha: f64, hb: f64, kn: f64, sigma: f64) -> [f64; 5] {
    let hf = 0.5 * (ha + hb);
    let pf = 0.5 * (pa + pb);
    let a = pf * hf * hf * hf + 6.0 * kn * hf * hf;
    let da_dh = 3.0 * pf * hf * hf + 12.0 * kn * hf;
    let da_dp = hf * hf * hf;
    let z = sigma * hf / a;
    let (bp, dbp) = bernoulli(z);
    // B(−z) = B(z) + z, so B'(−z) = −B'(z) − 1.
    let (bm, dbm) = (bp + z, -dbp - 1.0);
    let g = a * (bm * pa - bp * pb);
    // ∂G/∂z at fixed A, and ∂G/∂A at fixed z.
    let dg_dz = -a * (dbm * pa + dbp * pb);
    let dg_da = bm * pa - bp * pb;
    let dz_dh = sigma / a - z / a * da_dh;
    let dz_dp = -z / a * da_dp;
    let dg_dpf = dg_da * da_dp + dg_dz * dz_dp;
    let dg_dhf = dg_da * da_dh + dg_dz * dz_dh;
    [
        g,
        a * bm + 0.5 * dg_dpf,
        -a * bp + 0.5 * dg_dpf,
        0.5 * dg_dhf,
        0.5 * dg_dhf,
    ]
}

/// Smooth floor of the air gap and its slope (both arguments in the same unit).
#[inline]
pub fn air_gap(h: f64, floor: f64) -> (f64, f64) {
    let d = h - floor;
    let s = (d * d + floor * floor).sqrt();
    (floor + 0.5 * (d + s), 0.5 * (1.0 + d / s))
}

/// Coefficients of the model that do not depend on the unknowns.
#[derive(Debug, Clone)]
pub struct Coefficients {
    /// Bending stiffness D (N·m).
    pub bending: f64,
    /// Shell stiffness per node, k·wrap_fraction (Pa/m).
    pub shell: Vec<f64>,
    /// Mass per unit area (kg/m²).
    pub areal_mass: f64,
    pub contact: Parabolic,
    pub air: Air,
    pub options: PhysicsOptions,
    /// Air-gap floor (m).
    pub air_gap_floor: f64,
    /// Roller radius (m), for the belt-wrap load T/R.
    pub radius: f64,
    /// Constant factor applied to each Reynolds row so that its residual is a relative
    /// flux imbalance: 1/(1 + ((δ + α)/h₀)³). Constant row scaling leaves the Newton
    /// steps unchanged; it makes the reported residual meaningful in the spans, where
    /// h³ reaches 10¹¹ µm³.
    pub reynolds_scale: Vec<f64>,
}

impl Coefficients {
    /// The row scale of [`Coefficients::reynolds_scale`] for a grid and engagement height.
    pub fn reynolds_row_scale(grid: &Grid, alpha: f64) -> Vec<f64> {
        grid.delta
            .iter()
            .map(|d| 1.0 / (1.0 + ((d + alpha) / W_SCALE).powi(3)))
            .collect()
    }
}

/// The coupled problem at a speed and tension, about the quiescent state.
pub struct System<'a> {
    pub grid: &'a Grid,
    pub coef: &'a Coefficients,
    /// Transport speed V (m/s); Vw = Vr = V.
    pub speed: f64,
    /// Tension at each node (N/m).
    pub tension: &'a [f64],
    /// Quiescent displacement w_q (m).
    pub w_ref: &'a [f64],
    /// Quiescent contact pressure Pc(w_q + δ) (Pa).
    pub pc_ref: &'a [f64],
    pub extras: &'a [Box<dyn ExtraTerm>],
}

impl System<'_> {
    fn kn(&self) -> f64 {
        if self.coef.options.slip {
            self.coef.air.mean_free_path / W_SCALE
        } else {
            0.0
        }
    }

    /// Cell bearing number σ = 6 μa (Vw + Vr) Δx / (Patm h₀²).
    pub fn sigma(&self) -> f64 {
        6.0 * self.coef.air.viscosity * 2.0 * self.speed * self.grid.dx
            / (self.coef.air.ambient_pressure * W_SCALE * W_SCALE)
    }

    /// Mechanical clearance (µm) of node i from the scaled unknowns.
    #[inline]
    fn clearance(&self, x: &[f64], i: usize) -> f64 {
        x[2 * i + 1] + self.grid.delta[i] / W_SCALE
    }

    /// Air gap (units of h₀) and its slope with respect to W at node i.
    #[inline]
    fn gap(&self, x: &[f64], i: usize) -> (f64, f64) {
        air_gap(self.clearance(x, i), self.coef.air_gap_floor / W_SCALE)
    }
}

/// Coefficients of the 4th-difference stencil at node i with odd reflection at the ends.
#[inline]
fn fourth_difference(i: usize, n: usize) -> ([usize; 5], [f64; 5]) {
    let mut idx = [i - 1, i - 1, i, i + 1, i + 1];
    let mut c = [1.0, -4.0, 6.0, -4.0, 1.0];
    if i >= 2 {
        idx[0] = i - 2;
    } else {
        // ghost w_{-1} = −w_1: fold into node 1 (= i)
        idx[0] = i;
        c[0] = -1.0;
    }
    if i + 2 < n {
        idx[4] = i + 2;
    } else {
        idx[4] = i;
        c[4] = -1.0;
    }
    (idx, c)
}

impl BandedSystem for System<'_> {
    fn dim(&self) -> usize {
        2 * self.grid.n
    }

    fn bandwidths(&self) -> (usize, usize) {
        (4, 4)
    }

    fn admissible(&self, x: &[f64]) -> bool {
        x.iter().step_by(2).all(|&p| p > 0.0)
    }

    fn assemble(&self, x: &[f64], r: &mut [f64], mut jac: Option<&mut BandMatrix>) {
        let g = self.grid;
        let n = g.n;
        let c = self.coef;
        let patm = c.air.ambient_pressure;
        let kn = self.kn();
        let sigma = self.sigma();

        // --- Reynolds rows: face fluxes computed once per face, scattered to both nodes.
        let (mut h_prev, mut dh_prev) = self.gap(x, 0);
        r[0] = x[0] - 1.0;
        r[2 * (n - 1)] = x[2 * (n - 1)] - 1.0;
        for i in 1..n - 1 {
            r[2 * i] = 0.0;
        }
        if let Some(j) = jac.as_deref_mut() {
            j.add(0, 0, 1.0);
            j.add(2 * (n - 1), 2 * (n - 1), 1.0);
        }
        for f in 0..n - 1 {
            let (a, b) = (f, f + 1);
            let (hb, dhb) = self.gap(x, b);
            let ff = face_flux(x[2 * a], x[2 * b], h_prev, hb, kn, sigma);
            // + into row a (outflow face), − into row b (inflow face)
            for (row, sign) in [(a, 1.0), (b, -1.0)] {
                if row == 0 || row == n - 1 {
                    continue;
                }
                let sign = sign * c.reynolds_scale[row];
                r[2 * row] += sign * ff[0];
                if let Some(j) = jac.as_deref_mut() {
                    j.add(2 * row, 2 * a, sign * ff[1]);
                    j.add(2 * row, 2 * b, sign * ff[2]);
                    j.add(2 * row, 2 * a + 1, sign * ff[3] * dh_prev);
                    j.add(2 * row, 2 * b + 1, sign * ff[4] * dhb);
                }
            }
            h_prev = hb;
            dh_prev = dhb;
        }
        for e in self.extras {
            for i in 1..n - 1 {
                let (v, dp, dw) = e.reynolds(i, x[2 * i], x[2 * i + 1]);
                let s = c.reynolds_scale[i];
                r[2 * i] += s * v;
                if let Some(j) = jac.as_deref_mut() {
                    j.add(2 * i, 2 * i, s * dp);
                    j.add(2 * i, 2 * i + 1, s * dw);
                }
            }
        }

        // --- Web rows, about the quiescent state: u = w − w_q.
        let dx2 = g.dx * g.dx;
        let bend = c.bending * W_SCALE / (dx2 * dx2) / patm;
        let u: Vec<f64> = (0..n)
            .map(|k| x[2 * k + 1] - self.w_ref[k] / W_SCALE)
            .collect();
        r[1] = x[1];
        r[2 * n - 1] = x[2 * n - 1];
        if let Some(j) = jac.as_deref_mut() {
            j.add(1, 1, 1.0);
            j.add(2 * n - 1, 2 * n - 1, 1.0);
        }
        for i in 1..n - 1 {
            let row = 2 * i + 1;
            let t = self.tension[i];
            let membrane = (c.areal_mass * self.speed * self.speed - t) * W_SCALE / dx2 / patm;
            let (idx4, c4) = fourth_difference(i, n);
            let mut res = 0.0;
            for k in 0..5 {
                res += bend * c4[k] * u[idx4[k]];
            }
            res += membrane * (u[i - 1] - 2.0 * u[i] + u[i + 1]);
            let shell = if c.options.shell_stiffness {
                c.shell[i] * W_SCALE / patm
            } else {
                0.0
            };
            res += shell * u[i];
            let h = self.clearance(x, i) * W_SCALE;
            let (pc, dpc) = c.contact.pressure(h);
            res += (self.pc_ref[i] - pc) / patm - (x[2 * i] - 1.0);
            let mut dres_dp = -1.0;
            let mut dres_dw = shell - dpc * W_SCALE / patm;
            for e in self.extras {
                let (v, dp, dw) = e.web(i, x[2 * i], x[2 * i + 1]);
                res -= v / patm;
                dres_dp -= dp / patm;
                dres_dw -= dw / patm;
            }
            r[row] = res;
            if let Some(j) = jac.as_deref_mut() {
                for k in 0..5 {
                    j.add(row, 2 * idx4[k] + 1, bend * c4[k]);
                }
                j.add(row, 2 * (i - 1) + 1, membrane);
                j.add(row, 2 * i + 1, -2.0 * membrane + dres_dw);
                j.add(row, 2 * (i + 1) + 1, membrane);
                j.add(row, 2 * i, dres_dp);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bernoulli_matches_definition_and_derivative() {
        for &z in &[-40.0, -3.0, -0.2, -1e-6, 0.0, 1e-6, 0.2, 3.0, 40.0, 800.0] {
            let (b, db) = bernoulli(z);
            let exact = if z == 0.0 { 1.0 } else { z / z.exp_m1() };
            assert!(
                (b - exact).abs() <= 1e-12 * exact.abs().max(1e-300),
                "B({z})"
            );
            let e = 1e-6 * (1.0 + z.abs());
            let fd = (bernoulli(z + e).0 - bernoulli(z - e).0) / (2.0 * e);
            assert!(
                (db - fd).abs() < 1e-6 * (1.0 + fd.abs()),
                "B'({z}): {db} vs {fd}"
            );
        }
        // B(−z) − B(z) = z (identity used by the flux).
        let (bp, _) = bernoulli(2.5);
        let (bm, _) = bernoulli(-2.5);
        assert!((bm - bp - 2.5).abs() < 1e-12);
    }

    #[test]
    fn face_flux_is_exact_for_constant_coefficients() {
        // Exact solution of G = c p − A p' with constant c, A: p = G/c + C e^{c x/A}.
        // In cell units (Δx = 1): G = c p − A dp/dξ, so p(ξ) = G/c + C e^{c ξ/A}.
        let (ha, kn, sigma): (f64, f64, f64) = (2.0, 0.0635, 0.3);
        let pa: f64 = 1.3;
        let a_coef = ha.powi(3) + 6.0 * kn * ha * ha;
        let c = sigma * ha;
        let z = c / a_coef;
        let g_exact = 0.7;
        let cc = pa - g_exact / c;
        let pb = g_exact / c + cc * z.exp();
        let (bp, _) = bernoulli(z);
        let (bm, _) = bernoulli(-z);
        let g = a_coef * (bm * pa - bp * pb);
        assert!((g - g_exact).abs() < 1e-12, "{g}");
    }

    #[test]
    fn face_flux_derivatives_match_finite_differences() {
        let base = [1.2, 0.9, 1.7, 3.1];
        let (kn, sigma) = (0.0635, 2.4);
        let f0 = face_flux(base[0], base[1], base[2], base[3], kn, sigma);
        for k in 0..4 {
            let mut plus = base;
            let mut minus = base;
            let e = 1e-6;
            plus[k] += e;
            minus[k] -= e;
            let fp = face_flux(plus[0], plus[1], plus[2], plus[3], kn, sigma)[0];
            let fm = face_flux(minus[0], minus[1], minus[2], minus[3], kn, sigma)[0];
            let fd = (fp - fm) / (2.0 * e);
            assert!((f0[k + 1] - fd).abs() < 1e-6 * (1.0 + fd.abs()), "k={k}");
        }
    }

    #[test]
    fn air_gap_floor_is_transparent_above_a_micron() {
        let (h, s) = air_gap(3.0, 0.05);
        assert!((h - 3.0).abs() / 3.0 < 1e-4 && (s - 1.0).abs() < 1e-3);
        let (h, _) = air_gap(-5.0, 0.05);
        assert!(h > 0.05 && h < 0.06);
    }
}

#[cfg(test)]
mod jacobian_tests {
    use super::*;
    use crate::physics::params::{Numerics, Roller, Web};

    /// Analytic Jacobian against central finite differences on a small, strongly
    /// nonlinear coupled state (partial contact, large pressures, slip on).
    #[test]
    fn analytic_jacobian_matches_finite_differences() {
        let roller = Roller::try_new(0.01, 0.6).unwrap();
        let web = Web::try_new(20e-6, 4.83e9, 0.3, 1358.0, 0.75).unwrap();
        let num = Numerics::try_new(200e-6, 0.2, 0.05e-6).unwrap();
        let grid = Grid::build(&roller, &web, 100.0, &num);
        let n = grid.n;
        assert!(n > 20 && n < 200, "n = {n}");
        let k = web.shell_stiffness(roller.radius);
        let coef = Coefficients {
            bending: web.bending_stiffness(),
            shell: grid.wrap_fraction.iter().map(|f| k * f).collect(),
            areal_mass: web.areal_mass(),
            contact: Parabolic::try_new(3e-6, 1e6).unwrap(),
            air: Air::STANDARD,
            options: PhysicsOptions::default(),
            air_gap_floor: 0.05e-6,
            radius: roller.radius,
            reynolds_scale: Coefficients::reynolds_row_scale(&grid, 3e-6),
        };
        let tension = vec![100.0; n];
        let w_ref: Vec<f64> = (0..n)
            .map(|i| 2.5e-6 * (i as f64 * 0.1).sin().abs())
            .collect();
        let pc_ref: Vec<f64> = (0..n)
            .map(|i| coef.contact.pressure(w_ref[i] + grid.delta[i]).0)
            .collect();
        let extras: Vec<Box<dyn ExtraTerm>> = Vec::new();
        let sys = System {
            grid: &grid,
            coef: &coef,
            speed: 3.0,
            tension: &tension,
            w_ref: &w_ref,
            pc_ref: &pc_ref,
            extras: &extras,
        };
        let x: Vec<f64> = (0..2 * n)
            .map(|k| {
                let i = (k / 2) as f64;
                if k % 2 == 0 {
                    1.0 + 0.3 * (i * 0.21).cos()
                } else {
                    1.5 + 2.0 * (i * 0.13).sin()
                }
            })
            .collect();
        check_jacobian(&sys, &x, "coupled");
        let q = QuiescentSystem {
            grid: &grid,
            coef: &coef,
            tension: &tension,
        };
        let w: Vec<f64> = (0..n)
            .map(|i| 1.5 + 2.0 * (i as f64 * 0.13).sin())
            .collect();
        check_jacobian(&q, &w, "quiescent");
    }

    /// Every entry of the analytic Jacobian against central differences, relative to
    /// its row's largest entry (FD roundoff scales with it); nothing outside the band.
    fn check_jacobian<S: BandedSystem>(sys: &S, x: &[f64], label: &str) {
        let m = sys.dim();
        let (kl, ku) = sys.bandwidths();
        let mut r = vec![0.0; m];
        let mut jac = BandMatrix::zeros(m, kl, ku);
        sys.assemble(x, &mut r, Some(&mut jac));
        let row_scale: Vec<f64> = (0..m)
            .map(|i| (0..m).map(|j| jac.get(i, j).abs()).fold(0.0, f64::max))
            .collect();
        let mut worst = 0.0f64;
        let (mut rp, mut rm) = (vec![0.0; m], vec![0.0; m]);
        for col in 0..m {
            let e = 1e-6 * (1.0 + x[col].abs());
            let mut xp = x.to_vec();
            xp[col] += e;
            let mut xm = x.to_vec();
            xm[col] -= e;
            sys.assemble(&xp, &mut rp, None);
            sys.assemble(&xm, &mut rm, None);
            for row in 0..m {
                let fd = (rp[row] - rm[row]) / (2.0 * e);
                if !jac.in_band(row, col) {
                    assert!(
                        fd.abs() < 1e-9,
                        "{label}: ({row},{col}) outside the band: {fd}"
                    );
                    continue;
                }
                let err = (fd - jac.get(row, col)).abs() / (1.0 + row_scale[row]);
                worst = worst.max(err);
            }
        }
        assert!(
            worst < 1e-5,
            "{label}: worst relative Jacobian error {worst:.3e}"
        );
    }
}

/// The quiescent sweep on its own unknowns: w only (scaled by h₀), pentadiagonal.
/// Same stencils and load weights as [`System`], on the displacement alone: D w'''' − T w'' = Pc(w + δ) − (T/R)·[wrap].
pub struct QuiescentSystem<'a> {
    pub grid: &'a Grid,
    pub coef: &'a Coefficients,
    /// Tension at each node (N/m).
    pub tension: &'a [f64],
}

impl BandedSystem for QuiescentSystem<'_> {
    fn dim(&self) -> usize {
        self.grid.n
    }

    fn bandwidths(&self) -> (usize, usize) {
        (2, 2)
    }

    fn assemble(&self, x: &[f64], r: &mut [f64], mut jac: Option<&mut BandMatrix>) {
        let g = self.grid;
        let n = g.n;
        let c = self.coef;
        let patm = c.air.ambient_pressure;
        let dx2 = g.dx * g.dx;
        let bend = c.bending * W_SCALE / (dx2 * dx2) / patm;
        r[0] = x[0];
        r[n - 1] = x[n - 1];
        if let Some(j) = jac.as_deref_mut() {
            j.add(0, 0, 1.0);
            j.add(n - 1, n - 1, 1.0);
        }
        for i in 1..n - 1 {
            let t = self.tension[i];
            let membrane = -t * W_SCALE / dx2 / patm;
            let (idx4, c4) = fourth_difference(i, n);
            let mut res = 0.0;
            for k in 0..5 {
                res += bend * c4[k] * x[idx4[k]];
            }
            res += membrane * (x[i - 1] - 2.0 * x[i] + x[i + 1]);
            let h = (x[i] + g.delta[i] / W_SCALE) * W_SCALE;
            let (pc, dpc) = c.contact.pressure(h);
            res += (t / c.radius * g.wrap_fraction[i] - pc) / patm;
            r[i] = res;
            if let Some(j) = jac.as_deref_mut() {
                for k in 0..5 {
                    j.add(i, idx4[k], bend * c4[k]);
                }
                j.add(i, i - 1, membrane);
                j.add(i, i, -2.0 * membrane - dpc * W_SCALE / patm);
                j.add(i, i + 1, membrane);
            }
        }
    }
}
