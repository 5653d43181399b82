//! Residual and analytic Jacobian of the discretised model (eqs. 3, 4, 6, 7) on a
//! uniform or graded grid, with the extensions as coefficient values.
//!
//! Unknowns are interleaved and scaled: `x[2i] = w_i / h₀` (h₀ = 1 µm), `x[2i+1] = p_i / Patm`
//! (see [`w_index`], [`p_index`]). The web row of node i comes before its Reynolds row, so
//! the pressure load −(p − Patm) of a web row lies *above* the diagonal: elimination
//! without row interchanges never divides a web row by a (possibly tiny) Reynolds
//! coefficient. The Jacobian has 4 sub- and 4 super-diagonals.
//!
//! **Air film** (eq. 4, compressible, first-order slip): written as a constant flux
//! G = Λ p h − (p h³ + 6 λa Patm h²) dp/dx, Λ = 6 μa (Vw + Vr), and discretised by finite
//! volumes on the actual nodes with the exponentially fitted (Scharfetter–Gummel / Il'in)
//! face flux
//!   G_{i+½} = (A/Δ) [B(−z) p_i − B(z) p_{i+1}],  z = Λ h Δ / A,  B(z) = z/(eᶻ − 1),
//! with A and h at the face and Δ = x_{i+1} − x_i. It is exact for locally constant
//! coefficients on any spacing, reduces to central differences for small z and to
//! upwinding for large z, so pressures stay monotone at any bearing number. The row of
//! node i is G_{i+½} − G_{i−½} + S_i = 0, S_i the sinks integrated over the control volume:
//! side leakage 12 A (p − Patm)/W² and Darcy through-flow 6 (k/c)(p² − Patm²) (both zero
//! in the baseline), and on a grooved roller with ideal venting the land sink
//! 12 A (p − Patm)/ℓ² (`groove.rs`). p = Patm at both ends. On a grooved roller the
//! contact and air loads of the web rows are weighted by the land fraction φ (1 on a
//! nonvented roller); the solved groove pressure is `groove::GroovedSystem`.
//!
//! **Web** (eq. 6 as fixed in the model notes), integrated over each control volume, with
//! u = w − w_q:
//!   D u'''' + k u − ((T − ρV²) u')' = (p − Patm) + Pc(w + δ) − Pc(w_q + δ)   (System)
//!   D w'''' − (T w')' = Pc(w + δ) − ((T − C)/R)·\[wrap\]                     (QuiescentSystem)
//! C = ρV² with the `inertia` extension (the belt-wrap balance of a moving web, so the
//! reference state depends on the speed), else 0. With the difference
//! operator (S u)_i = (u_{i+1} − u_i)/Δ_{i+½} − (u_i − u_{i−1})/Δ_{i−½} ≈ vol_i u''_i,
//! the control-volume integral of u'' is S u and that of u'''' is S V⁻¹ S u with
//! V = diag(vol) — the second derivative applied twice, second order on a smooth mapping
//! x(ξ), and symmetric. Simple supports w = w'' = 0 at both ends: the moments
//! M = V⁻¹ S u vanish at the end nodes. On a uniform grid this is the 5-point stencil
//! (1, −4, 6, −4, 1) with the odd ghost nodes of the supports ((5, −4, 1) next to them).
//! The tension T lives on the faces (a field: uniform in the baseline, varying around the
//! wrap with `entry-tension`). The shell stiffness k and the belt-wrap load act on the wrap
//! only (weights from `Grid::wrap_fraction`).
//!
//! **Contact** (eq. 3, or Greenwood–Tripp) on the mechanical clearance h = w + δ (eq. 7).
//! The air sees the max-like smooth floor h_air = f + ½((h − f) + sqrt((h − f)² + f²)),
//! f = `air_gap_floor`, so crushed asperities (h ≤ 0, extreme loads only) never close
//! the film.
//!
//! Rows are scaled: web rows are forces per control volume in units of Patm·Δ_ref
//! (Δ_ref the finest spacing), Reynolds rows fluxes in units of Patm² h₀³/Δ_ref times a
//! constant row factor. Each Jacobian row is written once (no clearing and accumulating).

use super::banded::BandMatrix;
use super::grid::Grid;
use super::groove::GrooveModel;
use super::newton::BandedSystem;
use super::params::{Air, Case, ContactLaw};

/// Displacement scale h₀ (m) of the scaled unknowns.
pub const W_SCALE: f64 = 1e-6;

/// Position of w_i / h₀ in the unknown vector.
#[inline]
pub const fn w_index(i: usize) -> usize {
    2 * i
}

/// Position of p_i / Patm in the unknown vector.
#[inline]
pub const fn p_index(i: usize) -> usize {
    2 * i + 1
}

/// Where the unknowns of node i sit in the unknown vector: `stride` per node, w then p
/// ([`Layout::PLAIN`], the [`w_index`] and [`p_index`] of the baseline), or p, p_g/Patm,
/// w when the groove pressure is solved ([`Layout::GROOVED`], `groove.rs`: in that order
/// the elimination without interchanges fills 48 band entries per node instead of 60
/// with w first, both within the (6, 6) band).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    pub stride: usize,
    /// Offsets of w, p and (GROOVED) p_g within a node's `stride` entries.
    offset_w: usize,
    offset_p: usize,
    offset_g: usize,
}

impl Layout {
    pub const PLAIN: Layout = Layout {
        stride: 2,
        offset_w: 0,
        offset_p: 1,
        offset_g: usize::MAX,
    };
    pub const GROOVED: Layout = Layout {
        stride: 3,
        offset_w: 2,
        offset_p: 0,
        offset_g: 1,
    };

    #[inline]
    pub const fn w(self, i: usize) -> usize {
        self.stride * i + self.offset_w
    }

    #[inline]
    pub const fn p(self, i: usize) -> usize {
        self.stride * i + self.offset_p
    }

    /// Position of p_g,i/Patm ([`Layout::GROOVED`] only).
    #[inline]
    pub const fn g(self, i: usize) -> usize {
        self.stride * i + self.offset_g
    }

    /// Number of unknowns on n nodes.
    #[inline]
    pub const fn len(self, n: usize) -> usize {
        self.stride * n
    }

    /// Every absolute pressure of `x` (p, and p_g when solved) positive.
    pub fn admissible(self, x: &[f64]) -> bool {
        x.chunks_exact(self.stride).all(|c| {
            c.iter()
                .enumerate()
                .all(|(k, &v)| k == self.offset_w || v > 0.0)
        })
    }
}

/// Which sweep is being solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// No air (p ≡ Patm), V = 0, belt-wrap load on the wrap, no shell stiffness.
    Quiescent,
    /// Air film and web coupled, about the quiescent state.
    Coupled,
}

/// B(z) = z/(eᶻ − 1) and its derivative, stable for every z; one exponential.
#[inline(always)]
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
/// Kn = λa/h₀ (0 without slip), σ = Λ Δ / (Patm h₀²) for the face spacing Δ. The
/// physical flux is G = G̃ · Patm² h₀³ / Δ.
#[inline(always)]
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
#[inline(always)]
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
    /// Shell stiffness per node, k·wrap_fraction (Pa/m); zero with shell stiffness off.
    pub shell: Vec<f64>,
    /// Mass per unit area (kg/m²).
    pub areal_mass: f64,
    pub contact: ContactLaw,
    pub air: Air,
    /// First-order slip in the Reynolds equation.
    pub slip: bool,
    /// Air-gap floor (m).
    pub air_gap_floor: f64,
    /// Roller radius (m), for the belt-wrap load T/R.
    pub radius: f64,
    /// Constant factor applied to each Reynolds row so that its residual is a relative
    /// flux imbalance: 1/(1 + ((δ + α)/h₀)³), α the engagement height. Constant row
    /// scaling leaves the Newton steps unchanged; it makes the reported residual
    /// meaningful in the spans, where h³ reaches 10¹¹ µm³.
    pub reynolds_scale: Vec<f64>,
    /// Bending rows: coefficient of W_{i−2..=i+2} in D·(S V⁻¹ S W)_i, scaled to the web
    /// row units (end columns dropped: w = 0 there).
    pub bend_stencil: Vec<[f64; 5]>,
    /// Δ_ref/Δ_f per face: converts face fluxes to the common row unit.
    pub face_weight: Vec<f64>,
    /// vol_i/Δ_ref per node.
    pub vol_weight: Vec<f64>,
    /// h₀/(Patm Δ_ref Δ_f) per face: membrane coefficient per unit tension.
    pub membrane_unit: Vec<f64>,
    /// Sink to ambient per node: side leakage 12 vol Δ_ref/W² (zero when off), plus the
    /// land-to-groove sink 12 vol Δ_ref/ℓ² of a grooved roller with ideal venting.
    pub leak: Vec<f64>,
    /// Land fraction φ of a grooved roller (1: nonvented): the contact and the land's air
    /// pressure carry φ of the load.
    pub land_fraction: f64,
    /// Darcy coefficient per node, 6 k vol Δ_ref/(c h₀³) (zero when off).
    pub perm: Vec<f64>,
    /// Reference spacing Δ_ref (m): the finest spacing.
    pub dx_ref: f64,
}

impl Coefficients {
    /// The coefficients of one case on one grid.
    pub fn new(grid: &Grid, case: &Case) -> Self {
        let (roller, web, contact, air) = (&case.roller, &case.web, case.contact, case.air);
        let (options, ext) = (&case.options, &case.extensions);
        let air_gap_floor = case.numerics.air_gap_floor;
        let n = grid.n;
        let patm = air.ambient_pressure;
        let dref = grid.dx_min;
        let k = if options.shell_stiffness {
            web.shell_stiffness(roller.radius)
        } else {
            0.0
        };
        let d = web.bending_stiffness();
        let vol_weight: Vec<f64> = grid.volume.iter().map(|v| v / dref).collect();
        let face_weight: Vec<f64> = grid.face.iter().map(|f| dref / f).collect();
        let membrane_unit: Vec<f64> = grid
            .face
            .iter()
            .map(|f| W_SCALE / (patm * dref * f))
            .collect();
        let bend_scale = d * W_SCALE / (patm * dref);
        let bend_stencil = (0..n)
            .map(|i| bending_row(grid, i).map(|c| c * bend_scale))
            .collect();
        let alpha = contact.engagement_height();
        let grooves = GrooveModel::of(case);
        let leak = match (
            ext.side_leakage,
            web.width,
            grooves.and_then(|g| g.ideal_sink()),
        ) {
            (true, w, None) => grid
                .volume
                .iter()
                .map(|v| 12.0 * v * dref / (w * w))
                .collect(),
            (_, _, None) => vec![0.0; n],
            (side, w, Some(vent)) => {
                let per_area = vent + if side { 12.0 / (w * w) } else { 0.0 };
                grid.volume.iter().map(|v| per_area * v * dref).collect()
            }
        };
        let perm = match ext.permeability {
            Some(kp) if kp > 0.0 => grid
                .volume
                .iter()
                .map(|v| 6.0 * kp * v * dref / (web.thickness * W_SCALE.powi(3)))
                .collect(),
            _ => vec![0.0; n],
        };
        Self {
            bending: d,
            shell: grid.wrap_fraction.iter().map(|f| k * f).collect(),
            areal_mass: web.areal_mass(),
            contact,
            air,
            slip: options.slip,
            air_gap_floor,
            radius: roller.radius,
            reynolds_scale: grid
                .delta
                .iter()
                .map(|d| 1.0 / (1.0 + ((d + alpha) / W_SCALE).powi(3)))
                .collect(),
            bend_stencil,
            face_weight,
            vol_weight,
            membrane_unit,
            leak,
            land_fraction: grooves.map_or(1.0, |g| g.land_fraction),
            perm,
            dx_ref: dref,
        }
    }

    /// Knudsen-like slip number λa/h₀ (0 without slip).
    pub fn kn(&self) -> f64 {
        if self.slip {
            self.air.mean_free_path / W_SCALE
        } else {
            0.0
        }
    }

    /// Cell bearing number per unit face spacing: σ_f = `sigma_per_spacing` · Δ_f.
    pub fn sigma_per_spacing(&self, speed: f64) -> f64 {
        6.0 * self.air.viscosity * 2.0 * speed / (self.air.ambient_pressure * W_SCALE * W_SCALE)
    }
}

/// Coefficients of u_{i−2..=i+2} in (S V⁻¹ S u)_i, with u = 0 and the moment V⁻¹ S u = 0
/// at the end nodes (simple supports); zero rows at the ends.
fn bending_row(g: &Grid, i: usize) -> [f64; 5] {
    let n = g.n;
    let mut c = [0.0; 5];
    if i == 0 || i + 1 >= n {
        return c;
    }
    // (S v)_j = a_j v_{j−1} − (a_j + b_j) v_j + b_j v_{j+1}, a_j = 1/Δ_{j−½}, b_j = 1/Δ_{j+½}.
    let s_row = |j: usize| -> [f64; 3] {
        let (a, b) = (1.0 / g.face[j - 1], 1.0 / g.face[j]);
        [a, -(a + b), b]
    };
    let outer = s_row(i);
    for (m, &w) in outer.iter().enumerate() {
        let j = i + m - 1; // moment node j ∈ {i−1, i, i+1}
        if j == 0 || j + 1 >= n {
            continue; // M = 0 at the supports
        }
        let inner = s_row(j);
        for (q, &v) in inner.iter().enumerate() {
            let k = j + q - 1; // displacement node
            if k == 0 || k + 1 >= n {
                continue; // w = 0 at the supports
            }
            c[k + 2 - i] += w * v / g.volume[j];
        }
    }
    c
}

/// The coupled problem at a speed and tension field, about the quiescent state.
pub struct System<'a> {
    pub grid: &'a Grid,
    pub coef: &'a Coefficients,
    /// Transport speed V (m/s); Vw = Vr = V.
    pub speed: f64,
    /// Tension on each face (N/m), n − 1 values.
    pub tension: &'a [f64],
    /// Quiescent displacement w_q (m).
    pub w_ref: &'a [f64],
    /// Quiescent contact pressure Pc(w_q + δ) (Pa).
    pub pc_ref: &'a [f64],
}

/// Write one row of a (4, 4)-band matrix and its scale (largest |entry|): `v[k]` is the
/// entry of column row − 4 + k.
#[inline(always)]
fn write_row(jac: &mut BandMatrix, row: usize, v: &[f64; 9]) {
    let n = jac.order();
    if row >= 4 && row + 4 < n {
        jac.set_band_row_scaled::<4, 4>(row, v);
        return;
    }
    write_edge_row(jac, row, v);
}

/// [`write_row`] for the first and last four rows, whose band leaves the matrix.
#[inline(never)]
fn write_edge_row(jac: &mut BandMatrix, row: usize, v: &[f64; 9]) {
    let n = jac.order();
    let lo = row.saturating_sub(4);
    let hi = (row + 4).min(n - 1);
    let mut scale = 0.0f64;
    for c in lo..=hi {
        let a = v[c + 4 - row];
        jac.set(row, c, a);
        if a.abs() > scale {
            scale = a.abs();
        }
    }
    jac.set_row_scale(row, scale);
}

impl BandedSystem for System<'_> {
    fn dim(&self) -> usize {
        2 * self.grid.n
    }

    fn bandwidths(&self) -> (usize, usize) {
        Self::BANDWIDTHS
    }

    fn admissible(&self, x: &[f64]) -> bool {
        Layout::PLAIN.admissible(x)
    }

    fn writes_full_rows(&self) -> bool {
        true
    }

    fn assemble(&self, x: &[f64], r: &mut [f64], jac: Option<&mut BandMatrix>) {
        match jac {
            Some(j) => self.assemble_rows::<true>(x, r, Some(j)),
            None => self.assemble_rows::<false>(x, r, None),
        }
    }
}

/// What an assembly of the coupled problem reads: the scalars of the state and every
/// field sliced to its exact length once, so that indexing is checked against one bound
/// ([`System`] and the grooved system share it).
pub(super) struct Fields<'a> {
    pub n: usize,
    pub inv_patm: f64,
    pub kn: f64,
    /// σ per unit face spacing at this speed.
    pub sig: f64,
    /// Air-gap floor over h₀.
    pub floor: f64,
    /// ρ V² (N/m): the membrane's inertia term.
    pub rho_v2: f64,
    pub phi: f64,
    pub contact: ContactLaw,
    /// Per node: δ, w_q, Pc_q, load weight, shell stiffness, Reynolds scale, side-leakage
    /// and Darcy coefficients, bending stencil.
    pub delta: &'a [f64],
    pub w_ref: &'a [f64],
    pub pc_ref: &'a [f64],
    pub vol: &'a [f64],
    pub shell: &'a [f64],
    pub rs: &'a [f64],
    pub leak: &'a [f64],
    pub perm: &'a [f64],
    pub bend: &'a [[f64; 5]],
    /// Per face: spacing, flux weight, membrane unit, tension.
    pub spacing: &'a [f64],
    pub fw: &'a [f64],
    pub mu: &'a [f64],
    pub tension: &'a [f64],
}

/// The web row of node i apart from its air loads: the bending and membrane terms
/// ([`bending_membrane`]) and the pieces the Jacobian row is made of.
#[derive(Clone, Copy)]
pub(super) struct WebTerms<'a> {
    /// Bending and membrane force (web row units).
    pub force: f64,
    pub v: f64,
    pub bs: &'a [f64; 5],
    pub cl: f64,
    pub cr: f64,
    pub shell: f64,
}

impl WebTerms<'_> {
    /// The web row's derivatives with respect to w at nodes i − 2 ..= i + 2 (scaled
    /// unknowns) for land fraction `phi` and the node's dPc/dh `dpc`.
    #[inline(always)]
    pub fn w_derivatives(&self, phi: f64, dpc: f64, inv_patm: f64) -> [f64; 5] {
        let WebTerms {
            bs,
            cl,
            cr,
            v,
            shell,
            ..
        } = *self;
        [
            bs[0],
            bs[1] + cl,
            bs[2] - cl - cr + v * (shell - phi * dpc * W_SCALE * inv_patm),
            bs[3] + cr,
            bs[4],
        ]
    }
}

impl Fields<'_> {
    /// Gap, contact pressure and u = w − w_q of node i at scaled displacement `w`:
    /// (u, h, dh/dw, Pc, dPc/dh), the slopes only with `JAC` (else their arithmetic is
    /// dead code).
    #[inline(always)]
    pub fn node<const JAC: bool>(&self, i: usize, w: f64) -> (f64, f64, f64, f64, f64) {
        let inv_h0 = 1.0 / W_SCALE;
        let hm = w + self.delta[i] * inv_h0; // mechanical clearance (µm)
        let (h, dh) = air_gap(hm, self.floor);
        let (pc, dpc) = self.contact.pressure(hm * W_SCALE);
        let u = w - self.w_ref[i] * inv_h0;
        if JAC {
            (u, h, dh, pc, dpc)
        } else {
            (u, h, 0.0, pc, 0.0)
        }
    }

    /// The web row's terms at interior node i from u at nodes i − 2 ..= i + 1 (u at
    /// i + 2 is read from `x`, w at position `w_at(i + 2)`; zero past the support).
    #[inline(always)]
    pub fn web_terms(
        &self,
        i: usize,
        u: [f64; 4],
        x: &[f64],
        w_at: impl Fn(usize) -> usize,
    ) -> WebTerms<'_> {
        let inv_h0 = 1.0 / W_SCALE;
        let bs = &self.bend[i];
        let cl = (self.rho_v2 - self.tension[i - 1]) * self.mu[i - 1];
        let cr = (self.rho_v2 - self.tension[i]) * self.mu[i];
        let shell = self.shell[i] * W_SCALE * self.inv_patm;
        let u_p2 = if i + 2 < self.n {
            x[w_at(i + 2)] - self.w_ref[i + 2] * inv_h0
        } else {
            0.0
        };
        WebTerms {
            force: bending_membrane(bs, [u[0], u[1], u[2], u[3], u_p2], cl, cr),
            v: self.vol[i],
            bs,
            cl,
            cr,
            shell,
        }
    }
}

impl<'a> System<'a> {
    /// The fields of this state's assembly.
    #[inline(always)]
    pub(super) fn fields(&self) -> Fields<'a> {
        let g = self.grid;
        let n = g.n;
        let c = self.coef;
        Fields {
            n,
            inv_patm: 1.0 / c.air.ambient_pressure,
            kn: c.kn(),
            sig: c.sigma_per_spacing(self.speed),
            floor: c.air_gap_floor * (1.0 / W_SCALE),
            rho_v2: c.areal_mass * self.speed * self.speed,
            phi: c.land_fraction,
            contact: c.contact,
            delta: &g.delta[..n],
            w_ref: &self.w_ref[..n],
            pc_ref: &self.pc_ref[..n],
            vol: &c.vol_weight[..n],
            shell: &c.shell[..n],
            rs: &c.reynolds_scale[..n],
            leak: &c.leak[..n],
            perm: &c.perm[..n],
            bend: &c.bend_stencil[..n],
            spacing: &g.face[..n - 1],
            fw: &c.face_weight[..n - 1],
            mu: &c.membrane_unit[..n - 1],
            tension: &self.tension[..n - 1],
        }
    }
}

impl System<'_> {
    /// (Sub, super) bandwidths of the Jacobian.
    pub const BANDWIDTHS: (usize, usize) = (4, 4);

    /// The assembly, with the Jacobian when `JAC` (then `jac` is Some). Without it only
    /// the flux of each face and the gap and pressure of each node are kept, so the
    /// inlined derivatives are dead code (12.7 µs against 34.0 on the graded grid); the
    /// residual is the same to the last bit either way (Newton relies on it:
    /// `check_jacobian` asserts it).
    #[inline(always)]
    fn assemble_rows<const JAC: bool>(
        &self,
        x: &[f64],
        r: &mut [f64],
        mut jac: Option<&mut BandMatrix>,
    ) {
        debug_assert_eq!(JAC, jac.is_some());
        let f = self.fields();
        let n = f.n;
        let (kn, phi, inv_patm) = (f.kn, f.phi, f.inv_patm);
        let x = &x[..2 * n];
        let r = &mut r[..2 * n];
        // Three passes: the node quantities, then the face fluxes, each a loop of
        // independent iterations (so that the long dependency chains of a face flux, a
        // division and the Bernoulli polynomial, overlap from one face to the next), then
        // the rows, every Jacobian row written once.
        let node = |i: usize| -> Node {
            let (u, h, dh, pc, dpc) = f.node::<JAC>(i, x[w_index(i)]);
            Node {
                u,
                p: x[p_index(i)],
                h,
                dh,
                pc,
                dpc,
            }
        };
        // Ends: w = 0, p = Patm.
        for i in [0, n - 1] {
            r[w_index(i)] = x[w_index(i)];
            r[p_index(i)] = x[p_index(i)] - 1.0;
            if let Some(j) = jac.as_deref_mut() {
                let mut e = [0.0; 9];
                e[4] = 1.0;
                write_row(j, w_index(i), &e);
                write_row(j, p_index(i), &e);
            }
        }
        let nodes: Vec<Node> = (0..n).map(node).collect();
        let faces = weighted_faces::<JAC, _>(
            &nodes,
            |n| (n.p, n.h, n.dh),
            |k, (pa, ha), (pb, hb)| face_flux(pa, pb, ha, hb, kn, f.sig * f.spacing[k]),
            |k| f.fw[k],
        );
        let mut u_m2 = 0.0; // u at i − 2 (the support node before i = 1... is w = 0)
        for i in 1..n - 1 {
            let (prev, cur, next) = (&nodes[i - 1], &nodes[i], &nodes[i + 1]);
            let (fl, fr) = (&faces[i - 1], &faces[i]);
            // --- Web row (force per control volume).
            let web = f.web_terms(i, [u_m2, prev.u, cur.u, next.u], x, w_index);
            let (v, shell) = (web.v, web.shell);
            let res = web.force
                + v * (shell * cur.u + phi * ((f.pc_ref[i] - cur.pc) * inv_patm)
                    - phi * (cur.p - 1.0));
            r[w_index(i)] = res;
            // --- Reynolds row (flux balance of the control volume).
            let s = f.rs[i];
            let (p, h) = (cur.p, cur.h);
            let h2 = h * h;
            let a_i = p * h2 * h + 6.0 * kn * h2;
            let (lk, pm) = (f.leak[i], f.perm[i]);
            r[p_index(i)] = s * (fr[0] - fl[0] + lk * a_i * (p - 1.0) + pm * (p * p - 1.0));
            if let Some(j) = jac.as_deref_mut() {
                let t = Interior {
                    cur,
                    web,
                    faces: [fl, fr],
                    s,
                    leak: lk,
                    perm: pm,
                    a_i,
                };
                let [web, rey] = t.jacobian_rows(kn, phi, inv_patm);
                write_row(j, w_index(i), &web);
                write_row(j, p_index(i), &rey);
            }
            u_m2 = prev.u;
        }
        if let Some(j) = jac {
            // Every row was written by `write_row`, which set its scale.
            j.mark_row_scales_set();
        }
    }
}

/// The weighted flux of every face between consecutive nodes and, with `JAC`, its
/// derivatives with respect to both nodes' pressures and displacements W (not h: the
/// gap slopes are applied): `[q, ∂q/∂p_a, ∂q/∂p_b, ∂q/∂W_a, ∂q/∂W_b]` times `weight(f)`.
/// Without `JAC` only the flux is kept (inlined, the derivatives are dead code).
/// `pressure_gap(node)` is a node's (p, h, dh/dW); `flux(f, (p_a, h_a), (p_b, h_b))` the
/// face's flux and its derivatives in (p_a, p_b, h_a, h_b) (the coupled and grooved
/// assemblies share this pass, with the land or the groove flux).
#[inline(always)]
pub(super) fn weighted_faces<const JAC: bool, N>(
    nodes: &[N],
    pressure_gap: impl Fn(&N) -> (f64, f64, f64),
    flux: impl Fn(usize, (f64, f64), (f64, f64)) -> [f64; 5],
    weight: impl Fn(usize) -> f64,
) -> Vec<[f64; 5]> {
    nodes
        .windows(2)
        .enumerate()
        .map(|(f, ab)| {
            let ((pa, ha, dha), (pb, hb, dhb)) = (pressure_gap(&ab[0]), pressure_gap(&ab[1]));
            let ff = flux(f, (pa, ha), (pb, hb));
            let w = weight(f);
            if !JAC {
                return [ff[0] * w, 0.0, 0.0, 0.0, 0.0];
            }
            [
                ff[0] * w,
                ff[1] * w,
                ff[2] * w,
                ff[3] * w * dha,
                ff[4] * w * dhb,
            ]
        })
        .collect()
}

/// The bending and membrane terms of a web row: the five-point bending stencil `bs` on
/// u at nodes i − 2 ..= i + 2, and the membrane terms of the faces left (`cl`) and right
/// (`cr`) of node i.
#[inline(always)]
pub(super) fn bending_membrane(bs: &[f64; 5], u: [f64; 5], cl: f64, cr: f64) -> f64 {
    bs[0] * u[0] + bs[1] * u[1] + bs[2] * u[2] + bs[3] * u[3] + bs[4] * u[4] + cr * (u[3] - u[2])
        - cl * (u[2] - u[1])
}

/// The terms of an interior node's two rows that its Jacobian rows are made of.
struct Interior<'a> {
    cur: &'a Node,
    /// The web row's bending, membrane, load-weight and shell terms.
    web: WebTerms<'a>,
    /// Faces left and right.
    faces: [&'a [f64; 5]; 2],
    /// Scale of the Reynolds row.
    s: f64,
    /// Side-leakage and Darcy coefficients.
    leak: f64,
    perm: f64,
    /// The film's flux factor p h³ + 6 Kn h².
    a_i: f64,
}

impl Interior<'_> {
    /// The web row, columns w_index(i) − 4 ..= + 4: W_{i−2}, P_{i−2}, W_{i−1}, P_{i−1},
    /// W_i, P_i, W_{i+1}, P_{i+1}, W_{i+2}; the Reynolds row, columns p_index(i) − 4 ..=
    /// + 4: P_{i−2}, W_{i−1}, P_{i−1}, W_i, P_i, W_{i+1}, P_{i+1}, W_{i+2}, P_{i+2}.
    #[inline(always)]
    fn jacobian_rows(&self, kn: f64, phi: f64, inv_patm: f64) -> [[f64; 9]; 2] {
        let Interior {
            cur,
            web,
            faces: [fl, fr],
            s,
            leak: lk,
            perm: pm,
            a_i,
        } = *self;
        let (p, h) = (cur.p, cur.h);
        let h2 = h * h;
        let dw = web.w_derivatives(phi, cur.dpc, inv_patm);
        let web = [
            dw[0],
            0.0,
            dw[1],
            0.0,
            dw[2],
            -web.v * phi,
            dw[3],
            0.0,
            dw[4],
        ];
        let da_dp = h2 * h;
        let da_dh = 3.0 * p * h2 + 12.0 * kn * h;
        let rey = [
            0.0,
            -s * fl[3],
            -s * fl[1],
            s * (fr[3] - fl[4] + lk * da_dh * (p - 1.0) * cur.dh),
            s * (fr[1] - fl[2] + lk * (a_i + da_dp * (p - 1.0)) + 2.0 * pm * p),
            s * fr[4],
            s * fr[2],
            0.0,
            0.0,
        ];
        [web, rey]
    }
}

/// Node quantities of the coupled assembly.
#[derive(Clone, Copy)]
struct Node {
    /// u = w − w_q (µm).
    u: f64,
    /// p/Patm.
    p: f64,
    /// Air gap (µm) and its slope with respect to w.
    h: f64,
    dh: f64,
    /// Contact pressure (Pa) and dPc/dh (Pa/m).
    pc: f64,
    dpc: f64,
}

/// The quiescent sweep on its own unknowns: w only (scaled by h₀), pentadiagonal and,
/// with the end columns dropped (w = 0 there), symmetric positive definite.
/// Same stencils and load weights as [`System`]:
/// D w'''' − (T w')' = Pc(w + δ) − ((T − C)/R)·\[wrap\].
pub struct QuiescentSystem<'a> {
    pub grid: &'a Grid,
    pub coef: &'a Coefficients,
    /// Tension on each face (N/m), n − 1 values.
    pub tension: &'a [f64],
    /// Tension at each node (N/m), for the belt-wrap load.
    pub tension_node: &'a [f64],
    /// C = ρV² (N/m) with `inertia`, else 0.
    pub centrifugal: f64,
}

impl BandedSystem for QuiescentSystem<'_> {
    fn dim(&self) -> usize {
        self.grid.n
    }

    fn bandwidths(&self) -> (usize, usize) {
        (2, 2)
    }

    fn symmetric(&self) -> bool {
        true
    }

    fn writes_full_rows(&self) -> bool {
        true
    }

    fn assemble(&self, x: &[f64], r: &mut [f64], mut jac: Option<&mut BandMatrix>) {
        let g = self.grid;
        let n = g.n;
        let c = self.coef;
        let patm = c.air.ambient_pressure;
        for i in [0, n - 1] {
            r[i] = x[i];
            if let Some(j) = jac.as_deref_mut() {
                let lo = i.saturating_sub(2);
                let hi = (i + 2).min(n - 1);
                for col in lo..=hi {
                    j.set(i, col, if col == i { 1.0 } else { 0.0 });
                }
            }
        }
        // Fields sliced to their exact lengths once; the load per node precomputed.
        let x = &x[..n];
        let r = &mut r[..n];
        let (bend, mu, tension) = (
            &c.bend_stencil[..n],
            &c.membrane_unit[..n - 1],
            &self.tension[..n - 1],
        );
        let (delta, vol, frac, tn) = (
            &g.delta[..n],
            &c.vol_weight[..n],
            &g.wrap_fraction[..n],
            &self.tension_node[..n],
        );
        let contact = c.contact;
        let phi = c.land_fraction;
        let inv_patm = 1.0 / patm;
        let inv_r = 1.0 / c.radius;
        for i in 1..n - 1 {
            let bs = &bend[i];
            let cl = -tension[i - 1] * mu[i - 1];
            let cr = -tension[i] * mu[i];
            // Neighbours two away; the end columns are dropped for symmetry (x = 0 there).
            let xm2 = if i >= 2 { x[i - 2] } else { 0.0 };
            let xp2 = if i + 2 < n { x[i + 2] } else { 0.0 };
            let xl = if i > 1 { x[i - 1] } else { 0.0 };
            let xr = if i + 2 < n { x[i + 1] } else { 0.0 };
            let xi = x[i];
            let h = xi * W_SCALE + delta[i];
            let (pc, dpc) = contact.pressure(h);
            let v = vol[i];
            r[i] =
                bs[0] * xm2 + bs[1] * xl + bs[2] * xi + bs[3] * xr + bs[4] * xp2 + cr * (xr - xi)
                    - cl * (xi - xl)
                    + v * ((tn[i] - self.centrifugal) * inv_r * frac[i] - phi * pc) * inv_patm;
            if let Some(j) = jac.as_deref_mut() {
                let e = [
                    bs[0],
                    if i == 1 { 0.0 } else { bs[1] + cl },
                    bs[2] - cl - cr - v * (phi * dpc) * W_SCALE * inv_patm,
                    if i + 2 == n { 0.0 } else { bs[3] + cr },
                    bs[4],
                ];
                if i >= 2 && i + 2 < n {
                    j.set_band_row::<2, 2>(i, &e);
                } else {
                    let lo = i.saturating_sub(2);
                    let hi = (i + 2).min(n - 1);
                    for col in lo..=hi {
                        j.set(i, col, e[col + 2 - i]);
                    }
                }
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
pub(crate) mod jacobian_tests {
    use super::*;
    use crate::physics::params::Grading;
    use crate::physics::params::{
        Extensions, FrictionLoad, Numerics, Parabolic, PhysicsOptions, Roller, Web,
    };

    /// A reference state to check Jacobians about: a tension field varying along the
    /// faces (as with entry-tension), a quiescent displacement away from zero inside the
    /// ends and its contact pressure.
    pub(crate) fn reference_state(
        grid: &Grid,
        coef: &Coefficients,
    ) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let n = grid.n;
        let tension: Vec<f64> = (0..n - 1).map(|f| 100.0 + 0.1 * f as f64).collect();
        let w_ref: Vec<f64> = (0..n)
            .map(|i| {
                if i == 0 || i + 1 == n {
                    0.0
                } else {
                    2.5e-6 * (i as f64 * 0.1).sin().abs()
                }
            })
            .collect();
        let pc_ref: Vec<f64> = (0..n)
            .map(|i| coef.contact.pressure(w_ref[i] + grid.delta[i]).0)
            .collect();
        (tension, w_ref, pc_ref)
    }

    fn small_case(grading: Grading, ext: Extensions) -> (Grid, Coefficients) {
        let roller = Roller::try_new(0.01, 0.6).unwrap();
        let web = Web::try_new(20e-6, 4.83e9, 0.3, 1358.0, 0.05).unwrap();
        let mut num = Numerics::try_new(200e-6, 0.2, 0.05e-6).unwrap();
        num.grading = grading;
        let grid = Grid::build(&roller, &web, 100.0, &num);
        let case = Case {
            roller,
            web,
            contact: Parabolic::try_new(3e-6, 1e6).unwrap().into(),
            mu0: 0.2,
            air: Air::STANDARD,
            numerics: num,
            options: PhysicsOptions::default(),
            extensions: ext,
        };
        let coef = Coefficients::new(&grid, &case);
        (grid, coef)
    }

    /// Analytic Jacobian against central finite differences on a small, strongly
    /// nonlinear coupled state (partial contact, large pressures, slip on), on a uniform
    /// and a graded grid, with the Reynolds sinks and inertia switched on.
    #[test]
    fn analytic_jacobian_matches_finite_differences() {
        let all = Extensions {
            entry_tension: false,
            friction_load: Some(FrictionLoad::try_new(0.8, 100.0).unwrap()),
            side_leakage: true,
            permeability: Some(1e-13),
            inertia: true,
        };
        for (grading, ext) in [
            (Grading::Uniform, Extensions::default()),
            (
                Grading::Graded {
                    growth: 0.1,
                    max_spacing: 1e-3,
                    smoothing: 1e-3,
                },
                all,
            ),
        ] {
            let (grid, coef) = small_case(grading, ext);
            let n = grid.n;
            assert!(n > 20 && n < 200, "n = {n}");
            let (tension, w_ref, pc_ref) = reference_state(&grid, &coef);
            let tension_node: Vec<f64> = (0..n).map(|i| 100.0 + 0.1 * i as f64).collect();
            let sys = System {
                grid: &grid,
                coef: &coef,
                speed: 3.0,
                tension: &tension,
                w_ref: &w_ref,
                pc_ref: &pc_ref,
            };
            let x: Vec<f64> = (0..2 * n)
                .map(|k| {
                    let i = (k / 2) as f64;
                    if k % 2 == 1 {
                        1.0 + 0.3 * (i * 0.21).cos()
                    } else {
                        1.5 + 2.0 * (i * 0.13).sin()
                    }
                })
                .collect();
            check_jacobian(&sys, &x, [w_index(0), w_index(n - 1)], "coupled");
            // The row scales the assembly sets are those the factorisation would compute
            // from the stored matrix.
            let mut jac = BandMatrix::zeros(2 * n, 4, 4);
            let mut r = vec![0.0; 2 * n];
            sys.assemble(&x, &mut r, Some(&mut jac));
            let (assembled, computed) = jac.row_scales_assembled_and_computed();
            assert_eq!(assembled, Some(computed));
            let q = QuiescentSystem {
                grid: &grid,
                coef: &coef,
                tension: &tension,
                tension_node: &tension_node,
                centrifugal: 3.0,
            };
            let mut w: Vec<f64> = (0..n)
                .map(|i| 1.5 + 2.0 * (i as f64 * 0.13).sin())
                .collect();
            w[0] = 0.0;
            w[n - 1] = 0.0;
            check_jacobian(&q, &w, [0, n - 1], "quiescent");
            // The quiescent Jacobian is symmetric.
            let mut r = vec![0.0; n];
            let mut jac = BandMatrix::zeros(n, 2, 2);
            q.assemble(&w, &mut r, Some(&mut jac));
            for i in 0..n {
                for k in i..(i + 3).min(n) {
                    assert!(
                        (jac.get(i, k) - jac.get(k, i)).abs() <= 1e-12 * jac.get(i, i).abs(),
                        "asymmetric at ({i},{k})"
                    );
                }
            }
        }
    }

    /// Every entry of the analytic Jacobian against central differences, relative to
    /// its row's largest entry (FD roundoff scales with it); nothing outside the band.
    /// Columns of the fixed end displacements (`fixed`) are skipped (they stay 0 by their
    /// rows).
    pub(crate) fn check_jacobian<S: BandedSystem>(
        sys: &S,
        x: &[f64],
        fixed: [usize; 2],
        label: &str,
    ) {
        let m = sys.dim();
        let (kl, ku) = sys.bandwidths();
        let mut r = vec![0.0; m];
        let mut jac = BandMatrix::zeros(m, kl, ku);
        sys.assemble(x, &mut r, Some(&mut jac));
        // Newton's lazy Jacobian relies on the residual-only assembly giving the same
        // bits.
        let mut r_only = vec![0.0; m];
        sys.assemble(x, &mut r_only, None);
        assert!(
            r.iter()
                .zip(&r_only)
                .all(|(a, b)| a.to_bits() == b.to_bits()),
            "{label}: residual differs without the Jacobian"
        );
        let row_scale: Vec<f64> = (0..m)
            .map(|i| (0..m).map(|j| jac.get(i, j).abs()).fold(0.0, f64::max))
            .collect();
        let mut worst = 0.0f64;
        let (mut rp, mut rm) = (vec![0.0; m], vec![0.0; m]);
        for col in 0..m {
            if fixed.contains(&col) {
                continue;
            }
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

    #[test]
    fn bending_operator_reproduces_the_stencil_and_converges_at_second_order() {
        // With simple supports, the bending rows of a uniform grid reproduce the
        // (1, -4, 6, -4, 1) stencil; on a graded grid (the same mapping refined: h0, the
        // growth and h_max halved together) the control-volume average of the fourth
        // derivative of u = sin(3 pi x/L), which satisfies the supports, converges at
        // second order.
        let roller = Roller::try_new(0.0508, std::f64::consts::FRAC_PI_2).unwrap();
        let web = Web::try_new(10e-6, 4.83e9, 0.3, 0.0, 0.75).unwrap();
        let g = Grid::build(&roller, &web, 175.0, &Numerics::default().uniform());
        let c = bending_row(&g, 10);
        let h3 = g.dx_min.powi(3);
        let expect = [1.0, -4.0, 6.0, -4.0, 1.0];
        for k in 0..5 {
            assert!((c[k] * h3 - expect[k]).abs() < 1e-9, "{c:?}");
        }
        let c1 = bending_row(&g, 1);
        assert!((c1[2] * h3 - 5.0).abs() < 1e-9 && (c1[3] * h3 + 4.0).abs() < 1e-9);
        let err_at = |h0: f64| {
            let num = Numerics {
                grid_spacing: h0,
                grading: Grading::Graded {
                    growth: 0.05 * h0 / 400e-6,
                    max_spacing: 20.0 * h0,
                    smoothing: 5e-3,
                },
                ..Default::default()
            };
            let g = Grid::build(&roller, &web, 175.0, &num);
            let l = g.length();
            let k = std::f64::consts::PI * 3.0 / l;
            let u: Vec<f64> = g.x.iter().map(|x| (k * x).sin()).collect();
            let mut worst: f64 = 0.0;
            let mut at = 0.0;
            for i in 2..g.n - 2 {
                let row = bending_row(&g, i);
                let approx: f64 = (0..5).map(|m| row[m] * u[i + m - 2]).sum::<f64>() / g.volume[i];
                let exact = k.powi(4) * u[i];
                let e = (approx - exact).abs() / k.powi(4);
                if e > worst {
                    worst = e;
                    at = g.x[i];
                }
            }
            eprintln!(
                "h0 {h0}: n {} worst {worst:.3e} at x = {at:.4} (L {:.4}, xC {:.4}, xD {:.4})",
                g.n,
                g.length(),
                g.x_entry,
                g.x_exit
            );
            worst
        };
        let (e1, e2) = (err_at(400e-6), err_at(200e-6));
        assert!(
            e1 / e2 > 3.5 && e1 / e2 < 4.5,
            "order: {e1:.3e} -> {e2:.3e}"
        );
    }
}
