//! Grooved (vented) rollers: circumferential grooves of pitch P, width g and depth d cut
//! into the roller, lands of width ℓ = P − g between them (docs/model.md, "Grooved
//! rollers").
//!
//! The model keeps the 1-D structure, averaged over one pitch:
//! - **land film**: the Reynolds equation of the land, with a lateral sink to the grooves
//!   12 A (p − p_g)/ℓ², A = p h³ + 6 λa Patm h²: the y-average of ∂y(A ∂y p) for the
//!   parabolic cross-land profile p − p_g = (3/2)(p̄ − p_g)(1 − 4y²/ℓ²), whose second
//!   y-derivative is −12/ℓ² times its mean (the side-leakage sink with ℓ for W, p_g for
//!   Patm);
//! - **groove pressure** p_g: ideal venting p_g = Patm when the groove's capacity is much
//!   larger than the land inflow and its own wedge pressure much below the land's
//!   ([`GrooveModel::venting_ratio`] below [`VENTING_TOLERANCE`]); otherwise one more
//!   unknown per node, the groove's mass
//!   balance d/dx[g (Λ p_g H − K(H) p_g dp_g/dx)] = 12 A (p − p_g)/ℓ (per groove, both
//!   half-lands feeding it; Λ = 6 μa (Vw + Vr)). The groove is a duct of width g and
//!   height H = d + h (the web flat across it at the land clearance h): K = C(g, H)/g its
//!   Poiseuille coefficient per unit width with the rectangular-duct shape factor
//!   ([`duct_conductance`]), Λ p_g H the Couette flux of its moving walls (Vw = Vr: the
//!   air in the duct translates with them). p_g = Patm at both ends of the domain, where
//!   the web is millimetres off the roller and the groove wide open;
//! - **normal balance**: the web is flat across a groove and touches the lands only, so
//!   the load from below is φ[(p − Patm) + Pc(h)] + (1 − φ)(p_g − Patm), φ = ℓ/P;
//! - **validity**: the web must bridge a groove flat: its sag into a groove
//!   ([`Grooves::sag`]) must stay below [`SAG_FRACTION`] of the smaller of the engagement
//!   height and the groove depth, or the case is rejected ([`GrooveSag`]).
//!
//! The ideal branch needs no new unknown: its land sink is a coefficient of the
//! two-unknown assembly of `system.rs` (next to side leakage) and φ weighs the contact and
//! air loads there. The solved branch is [`GroovedSystem`]: unknowns (w, p, p_g) per node,
//! band 6 + 6.

use std::f64::consts::PI;

use thiserror::Error;

use super::banded::{BandMatrix, Envelope};
use super::newton::BandedSystem;
use super::params::{positive, Case, ParamError, Web};
use super::solver::Model;
use super::system::{bernoulli, face_flux, weighted_faces, Layout, System, WebTerms, W_SCALE};

/// How the groove pressure is modelled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Venting {
    /// Ideal venting where the criterion ([`VENTING_TOLERANCE`]) holds, solved otherwise.
    #[default]
    Auto,
    /// p_g = Patm whatever the criterion says (studies of the criterion).
    Ideal,
    /// p_g solved whatever the criterion says.
    Solved,
}

/// The branch a case takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GroovePressure {
    /// p_g = Patm: no extra unknown.
    Ideal,
    /// p_g solved: one extra unknown per node.
    Solved,
}

/// Circumferential grooves of a roller. Construct with [`Grooves::try_new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grooves {
    /// Pitch P (m): groove plus land.
    pub pitch: f64,
    /// Groove width g (m), 0 < g < P.
    pub width: f64,
    /// Groove depth d (m).
    pub depth: f64,
    /// How the groove pressure is modelled.
    pub venting: Venting,
}

/// The ideal venting branch is taken when the estimated groove pressure is at most this
/// fraction of the land overpressure ([`GrooveModel::venting_ratio`]). Measured over 45
/// designs (webs 1, 5 and 8 of the paper; pitch 2, 4, 6 mm with a quarter of it groove;
/// depth 0.05–1 mm; 1, 3 and 6 m/s), the solved groove pressure was 0.48–1.85 times the
/// estimate wherever the estimate is below 10⁻² (far above it the estimate is
/// pessimistic: the land film stops venting), so at this tolerance p_g − Patm stays below
/// 1 % of the land overpressure and μm within 3.5·10⁻³ μ0 of the solved model
/// (docs/model.md).
pub const VENTING_TOLERANCE: f64 = 5e-3;

/// The web's sag into a groove may be at most this fraction of the smaller of the
/// engagement height and the groove depth ([`Grooves::sag`]).
pub const SAG_FRACTION: f64 = 0.1;

/// Σ over odd n of n⁻⁵ = (1 − 2⁻⁵) ζ(5).
const ODD_INVERSE_FIFTH_POWERS: f64 = 31.0 / 32.0 * 1.036_927_755_143_37;

/// Poiseuille shape factor Φ(a) of a rectangular duct whose short side is `a` times its
/// long side (0 < a ≤ 1), and dΦ/da: the flow rate is Q = −(b s³/(12 μ)) Φ dp/dx for
/// sides s ≤ b, Φ(a) = 1 − (192 a/π⁵) Σ_(n odd) tanh(nπ/(2a))/n⁵ (the exact series
/// solution, e.g. White, *Viscous Fluid Flow*, eq. 3-48). Φ → 1 − 0.630 a for flat ducts,
/// Φ(1) = 0.4217.
#[inline(always)]
pub fn duct_shape_factor(aspect: f64) -> (f64, f64) {
    let a = aspect.clamp(1e-300, 1.0);
    shape_factor_at(a, PI / a)
}

/// [`duct_shape_factor`] at aspect ratio `a` given q = π/a.
#[inline(always)]
fn shape_factor_at(a: f64, q: f64) -> (f64, f64) {
    // Σ tanh(x_n)/n⁵ = Σ 1/n⁵ − R, R = Σ (1 − tanh x_n)/n⁵ with 1 − tanh x_n =
    // 2tⁿ/(1 + tⁿ), t = e^{−π/a} ≤ e^{−π}: one exponential; n ≤ 7 reaches roundoff
    // (t⁹/9⁵ < 10⁻¹⁷), and for n ≥ 3 the factor 1/(1 + tⁿ) differs from 1 by
    // tⁿ ≤ 8·10⁻⁵, so it is dropped there (R changes by < 2t⁶/3⁵ < 10⁻¹⁰).
    // dt/da = t π/a² = t q²/π.
    const C3: f64 = 2.0 / 243.0;
    const C5: f64 = 2.0 / 3125.0;
    const C7: f64 = 2.0 / 16807.0;
    let t = (-q).exp();
    let t2 = t * t;
    let (t3, t4) = (t2 * t, t2 * t2);
    let (t5, t6) = (t4 * t, t4 * t2);
    let inv = 1.0 / (1.0 + t);
    let r = 2.0 * t * inv + C3 * t3 + C5 * t5 + C7 * t6 * t;
    let dr_dt = 2.0 * inv * inv + 3.0 * C3 * t2 + 5.0 * C5 * t4 + 7.0 * C7 * t6;
    let dr = dr_dt * t * q * q * (1.0 / PI);
    let c = 192.0 / PI.powi(5);
    let sum = ODD_INVERSE_FIFTH_POWERS - r;
    (1.0 - c * a * sum, -c * sum + c * a * dr)
}

/// Poiseuille conductance C (m⁴) of a rectangular duct of sides `s1`, `s2`: Q = −C/(12 μ)
/// dp/dx, C = b s³ Φ(s/b) with s the shorter side and b the longer one.
pub fn duct_conductance(s1: f64, s2: f64) -> f64 {
    let (s, b) = if s1 <= s2 { (s1, s2) } else { (s2, s1) };
    b * s * s * s * duct_shape_factor(s / b).0
}

/// Poiseuille coefficient per unit width K = C(g, H)/g of a groove of width g (`width`)
/// whose channel has height H (`height`), and dK/dH (any one length unit): H³ Φ(H/g) for
/// H ≤ g, g² H Φ(g/H) beyond (C is symmetric in its sides, so K is smooth at H = g).
#[inline(always)]
pub fn groove_coefficient(height: f64, width: f64) -> (f64, f64) {
    // One division per call: 1/g is loop-invariant where this is inlined.
    let (inv_h, inv_g) = (1.0 / height, 1.0 / width);
    if height <= width {
        let a = height * inv_g;
        let (phi, dphi) = shape_factor_at(a, PI * width * inv_h);
        let h2 = height * height;
        (h2 * height * phi, 3.0 * h2 * phi + h2 * a * dphi)
    } else {
        let a = width * inv_h;
        let (phi, dphi) = shape_factor_at(a, PI * height * inv_g);
        let g2 = width * width;
        (g2 * height * phi, g2 * (phi - a * dphi))
    }
}

impl Grooves {
    /// Grooves of pitch P, width g and depth d (m): all finite and > 0, g < P.
    pub fn try_new(pitch_m: f64, width_m: f64, depth_m: f64) -> Result<Self, ParamError> {
        positive("groove_pitch_m", pitch_m)?;
        positive("groove_width_m", width_m)?;
        positive("groove_depth_m", depth_m)?;
        if width_m >= pitch_m {
            return Err(ParamError {
                name: "groove_width_m",
                value: width_m,
                reason: "must be less than groove_pitch_m (the lands between grooves need a width)",
            });
        }
        Ok(Self {
            pitch: pitch_m,
            width: width_m,
            depth: depth_m,
            venting: Venting::Auto,
        })
    }

    /// The same grooves with another venting policy.
    pub fn with_venting(mut self, venting: Venting) -> Self {
        self.venting = venting;
        self
    }

    /// Land width ℓ = P − g (m).
    pub fn land_width(&self) -> f64 {
        self.pitch - self.width
    }

    /// Land fraction φ = ℓ/P.
    pub fn land_fraction(&self) -> f64 {
        self.land_width() / self.pitch
    }

    /// Poiseuille conductance C of one groove (m⁴): a duct of width g and depth d (the
    /// web on the lands).
    pub fn conductance(&self) -> f64 {
        duct_conductance(self.width, self.depth)
    }

    /// Sag (m) of the web into a groove under the belt-wrap load T/R, nothing under it
    /// (ideal venting: the largest load): a strip of width g across the groove, clamped
    /// on the lands (the web is continuous over them), bending stiffness D and the shell
    /// stiffness k = E c/(R²(1 − ν²)) of the wrapped web as a foundation,
    /// w = (T/R)/(384 D/g⁴ + k), exact in both limits (the clamped beam T g⁴/(384 D R) and
    /// the shell sinking until its hoop stress carries the load, T R (1 − ν²)/(E c)). The
    /// tension acts along the groove, not across it: it enters only through the load, so
    /// with b = sqrt(D/T) the beam limit is w = g² (g/b)²/(384 R).
    pub fn sag(&self, web: &Web, radius: f64, tension: f64) -> f64 {
        let g = self.width;
        let bend = 384.0 * web.bending_stiffness() / (g * g * g * g);
        (tension / radius) / (bend + web.shell_stiffness(radius))
    }
}

/// The web would sag into the grooves: outside the flat-web grooved model.
#[derive(Debug, Clone, PartialEq, Error)]
#[error(
    "the web sags {:.3} um into the roller's {:.3} mm wide grooves at T = {tension} N/m, more \
     than the grooved model allows ({:.3} um = {SAG_FRACTION} x min(engagement height, groove \
     depth)): the groove is not narrow against what the web can bridge (its bending length \
     sqrt(D/T) is {:.3} mm); the model takes the web flat across a groove",
    .sag * 1e6,
    .groove_width * 1e3,
    .limit * 1e6,
    .bending_length * 1e3
)]
pub struct GrooveSag {
    /// Sag into a groove (m).
    pub sag: f64,
    /// Largest sag the model allows (m).
    pub limit: f64,
    /// Groove width g (m).
    pub groove_width: f64,
    /// Bending length sqrt(D/T) (m).
    pub bending_length: f64,
    /// Tension (N/m).
    pub tension: f64,
}

/// The grooved-roller model of one case: derived geometry and the venting branch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GrooveModel {
    pub grooves: Grooves,
    /// Land width ℓ (m).
    pub land_width: f64,
    /// Land fraction φ = ℓ/P.
    pub land_fraction: f64,
    /// Groove conductance C (m⁴).
    pub conductance: f64,
    /// Estimated groove overpressure over the land overpressure while the lands touch,
    /// ε = ε_W + ε_P = (A_α/K)·[(d/α)^(3/2) + (3/2)(Rθ)²/(ℓ g)], with A_α = α³ + 6 λa α²
    /// the land film's Poiseuille coefficient at the engagement height α (the largest film
    /// at which the lands still touch; above it traction is gone whichever branch is
    /// taken) and K = C/g the groove's per unit width (both over Patm). Speed-independent:
    /// both pressures scale with μa V.
    ///
    /// ε_W, the groove's own wedge: where the web closes onto the roller the groove is a
    /// converging channel H = d + s²/2R whose walls drag air in, like the land film at
    /// height α + s²/2R. A rigid wedge of minimum height H₀ and Poiseuille coefficient K₀
    /// builds p − Patm = Λ ∫ (H − H₀)/K dx = (π/16) Λ sqrt(2 R H₀) H₀/K₀
    /// (∫₀^∞ t²/(1 + t²)³ dt = π/16), so the groove's pressure is the land's times
    /// sqrt(d/α)·(d/α)·A_α/K.
    ///
    /// ε_P, the land inflow against the groove's capacity: a land film at height α and
    /// overpressure Δp sends A_α Patm Δp/(μa ℓ) per unit length into each groove; carried
    /// to the open ends by Poiseuille flow alone (C Patm/(12 μa)) p_g'' = −that, over the
    /// wrap length Rθ, it raises p_g by (3/2)(A_α/K)(Rθ)²/(ℓ g) Δp at mid-wrap (the
    /// groove's Couette flux only adds capacity).
    pub venting_ratio: f64,
    pub branch: GroovePressure,
}

impl GrooveModel {
    /// The grooved model of `case`, or None for a nonvented roller.
    pub fn of(case: &Case) -> Option<Self> {
        let grooves = case.roller.grooves?;
        let land_width = grooves.land_width();
        let conductance = grooves.conductance();
        let alpha = case.contact.engagement_height();
        let lambda = if case.options.slip {
            case.air.mean_free_path
        } else {
            0.0
        };
        let wrap = case.roller.wrap_length();
        let film = alpha * alpha * alpha + 6.0 * lambda * alpha * alpha;
        let (g, d) = (grooves.width, grooves.depth);
        let per_width = conductance / g;
        let wedge = (d / alpha).powf(1.5) * film / per_width;
        let inflow = 1.5 * film * wrap * wrap / (land_width * g * per_width);
        let venting_ratio = wedge + inflow;
        let branch = match grooves.venting {
            Venting::Ideal => GroovePressure::Ideal,
            Venting::Solved => GroovePressure::Solved,
            Venting::Auto if venting_ratio <= VENTING_TOLERANCE => GroovePressure::Ideal,
            Venting::Auto => GroovePressure::Solved,
        };
        Some(Self {
            grooves,
            land_width,
            land_fraction: grooves.land_fraction(),
            conductance,
            venting_ratio,
            branch,
        })
    }

    /// The layout of the unknowns: (w, p), or (w, p, p_g) with the groove pressure solved.
    pub fn layout(&self) -> Layout {
        match self.branch {
            GroovePressure::Ideal => Layout::PLAIN,
            GroovePressure::Solved => Layout::GROOVED,
        }
    }

    /// Reject a tension at which the web sags into the grooves ([`Grooves::sag`]).
    pub fn check_sag(&self, case: &Case, tension: f64) -> Result<(), GrooveSag> {
        let r = case.roller.radius;
        let sag = self.grooves.sag(&case.web, r, tension);
        let limit = SAG_FRACTION * case.contact.engagement_height().min(self.grooves.depth);
        if sag <= limit {
            return Ok(());
        }
        Err(GrooveSag {
            sag,
            limit,
            groove_width: self.grooves.width,
            bending_length: case.web.bending_length(tension),
            tension,
        })
    }

    /// Coefficient of the land sink to ambient per node with ideal venting, 12/ℓ² (1/m²),
    /// or None when the groove pressure is solved.
    pub fn ideal_sink(&self) -> Option<f64> {
        (self.branch == GroovePressure::Ideal).then(|| 12.0 / (self.land_width * self.land_width))
    }
}

/// Coefficients of the solved groove pressure on one grid, in the row units of
/// `system.rs`.
#[derive(Debug, Clone)]
pub struct GrooveCoefficients {
    /// Land-to-groove sink per node, 12 vol Δ_ref/ℓ².
    pub vent: Vec<f64>,
    /// g/ℓ: the groove flux per unit land width.
    pub width_ratio: f64,
    /// Groove width g/h₀ and depth d/h₀.
    pub width: f64,
    pub depth: f64,
    /// Constant factor of each groove row, 1/(1 + (g/ℓ) K(d + δ + α)/h₀³ +
    /// vent·((δ + α)/h₀)³): a relative flux imbalance, like the Reynolds rows.
    pub scale: Vec<f64>,
}

impl GrooveCoefficients {
    pub fn new(grid: &super::grid::Grid, case: &Case, model: &GrooveModel) -> Self {
        let dref = grid.dx_min;
        let l = model.land_width;
        let vent: Vec<f64> = grid
            .volume
            .iter()
            .map(|v| 12.0 * v * dref / (l * l))
            .collect();
        let width_ratio = model.grooves.width / l;
        let (width, depth) = (model.grooves.width / W_SCALE, model.grooves.depth / W_SCALE);
        let alpha = case.contact.engagement_height() / W_SCALE;
        let scale = grid
            .delta
            .iter()
            .zip(&vent)
            .map(|(d, v)| {
                let h = d / W_SCALE + alpha;
                let k = groove_coefficient(depth + h, width).0;
                1.0 / (1.0 + width_ratio * k + v * h * h * h)
            })
            .collect();
        Self {
            vent,
            width_ratio,
            width,
            depth,
            scale,
        }
    }
}

/// Scaled groove flux per unit groove width G̃ = Ã [B(−z) G_a − B(z) G_b], Ã = G_f K(H_f),
/// z = σ H_f/Ã, H_f = d + (h_a + h_b)/2, and its derivatives (∂G_a, ∂G_b, ∂h_a, ∂h_b):
/// the exponentially fitted face flux of `system::face_flux` for a duct of width `width`
/// and height H (no slip: H > d ≫ λa). G are pressures over Patm, lengths over h₀,
/// σ = Λ Δ/(Patm h₀²).
#[inline(always)]
pub fn groove_face_flux(
    ga: f64,
    gb: f64,
    ha: f64,
    hb: f64,
    width: f64,
    depth: f64,
    sigma: f64,
) -> [f64; 5] {
    let gf = 0.5 * (ga + gb);
    let hf = depth + 0.5 * (ha + hb);
    let (k, dk) = groove_coefficient(hf, width);
    let a = gf * k;
    let z = sigma * hf / a;
    let (bp, dbp) = bernoulli(z);
    let (bm, dbm) = (bp + z, -dbp - 1.0);
    let g = a * (bm * ga - bp * gb);
    // ∂G/∂z at fixed Ã and ∂G/∂Ã at fixed z; Ã and z move with G_f and H_f.
    let dg_dz = -a * (dbm * ga + dbp * gb);
    let dg_da = bm * ga - bp * gb;
    let dg_dgf = dg_da * k - dg_dz * z / gf;
    let da_dh = gf * dk;
    let dg_dhf = dg_da * da_dh + dg_dz * (sigma / a - z / a * da_dh);
    [
        g,
        a * bm + 0.5 * dg_dgf,
        -a * bp + 0.5 * dg_dgf,
        0.5 * dg_dhf,
        0.5 * dg_dhf,
    ]
}

/// The coupled problem with the groove pressure solved: unknowns interleaved
/// (p_i/Patm, p_g,i/Patm, w_i/h₀) ([`Layout::GROOVED`]); the land Reynolds row, the
/// groove row and the web row at the positions of p, p_g and w. Band 6 + 6: a web row
/// reaches w two nodes away.
pub struct GroovedSystem<'a> {
    /// The two-unknown system of the lands (grid, coefficients, speed, tension, quiescent
    /// reference).
    pub base: System<'a>,
    pub groove: &'a GrooveCoefficients,
}

/// The rows of the end nodes: w = 0, p = p_g = Patm.
#[inline(always)]
fn end_rows(x: &[f64], r: &mut [f64], mut jac: Option<&mut BandMatrix>) {
    let lay = Layout::GROOVED;
    let n = x.len() / lay.stride;
    for i in [0, n - 1] {
        r[lay.w(i)] = x[lay.w(i)];
        r[lay.p(i)] = x[lay.p(i)] - 1.0;
        r[lay.g(i)] = x[lay.g(i)] - 1.0;
        if let Some(j) = jac.as_deref_mut() {
            let mut e = [0.0; 13];
            e[6] = 1.0;
            write_row(j, lay.w(i), &e);
            write_row(j, lay.p(i), &e);
            write_row(j, lay.g(i), &e);
        }
    }
}

/// The terms of an interior node's three rows that its Jacobian rows are made of.
struct Interior<'a> {
    cur: &'a Node,
    /// The web row's bending, membrane, load-weight and shell terms.
    web: WebTerms<'a>,
    /// Land faces left and right, groove faces left and right.
    faces: [&'a [f64; 5]; 4],
    /// Scales of the land and groove rows.
    sr: f64,
    sg: f64,
    /// Land-to-groove, side-leakage and Darcy coefficients.
    vent: f64,
    leak: f64,
    perm: f64,
    /// The land film's flux factor p h³ + 6 Kn h².
    a_i: f64,
}

/// Entry of a 13-wide band row (`v[k]` is column row − 6 + k) of the row of unknown
/// `row` (a [`Layout::GROOVED`] offset) at node i holding unknown `unknown` at node
/// i + `node`.
const fn col(row: usize, unknown: usize, node: isize) -> usize {
    (6 + 3 * node + unknown as isize - row as isize) as usize
}

/// Offsets of w, p and p_g within a node of [`Layout::GROOVED`].
const W: usize = Layout::GROOVED.w(0);
const P: usize = Layout::GROOVED.p(0);
const G: usize = Layout::GROOVED.g(0);

impl Interior<'_> {
    /// The web, land and groove rows of node i (13 band entries each, [`col`]).
    #[inline(always)]
    fn jacobian_rows(&self, kn: f64, phi: f64, inv_patm: f64) -> [[f64; 13]; 3] {
        let Interior {
            cur,
            web: terms,
            faces: [fl, fr, gl, gr],
            sr,
            sg,
            vent: vt,
            leak: lk,
            perm: pm,
            a_i,
        } = *self;
        let phi_g = 1.0 - phi;
        let (p, pg, h) = (cur.p, cur.pg, cur.h);
        let h2 = h * h;
        let da_dp = h2 * h;
        let da_dh = 3.0 * p * h2 + 12.0 * kn * h;
        let sink_w = (vt * (p - pg) + lk * (p - 1.0)) * da_dh * cur.dh;
        let vent_w = vt * (p - pg) * da_dh * cur.dh;
        let vent_p = vt * (a_i + da_dp * (p - pg));
        let mut web = [0.0; 13];
        let dw = terms.w_derivatives(phi, cur.dpc, inv_patm);
        for (k, d) in dw.into_iter().enumerate() {
            web[col(W, W, k as isize - 2)] = d;
        }
        web[col(W, P, 0)] = -terms.v * phi;
        web[col(W, G, 0)] = -terms.v * phi_g;
        let mut rey = [0.0; 13];
        rey[col(P, W, -1)] = -sr * fl[3];
        rey[col(P, P, -1)] = -sr * fl[1];
        rey[col(P, W, 0)] = sr * (fr[3] - fl[4] + sink_w);
        rey[col(P, P, 0)] =
            sr * (fr[1] - fl[2] + vent_p + lk * (a_i + da_dp * (p - 1.0)) + 2.0 * pm * p);
        rey[col(P, G, 0)] = -sr * vt * a_i;
        rey[col(P, W, 1)] = sr * fr[4];
        rey[col(P, P, 1)] = sr * fr[2];
        let mut grv = [0.0; 13];
        grv[col(G, W, -1)] = -sg * gl[3];
        grv[col(G, G, -1)] = -sg * gl[1];
        grv[col(G, W, 0)] = sg * (gr[3] - gl[4] - vent_w);
        grv[col(G, P, 0)] = -sg * vent_p;
        grv[col(G, G, 0)] = sg * (gr[1] - gl[2] + vt * a_i);
        grv[col(G, W, 1)] = sg * gr[4];
        grv[col(G, G, 1)] = sg * gr[2];
        [web, rey, grv]
    }
}

/// Node quantities of the grooved assembly.
#[derive(Clone, Copy)]
struct Node {
    /// u = w − w_q (µm).
    u: f64,
    /// p/Patm, p_g/Patm.
    p: f64,
    pg: f64,
    /// Air gap (µm) and its slope with respect to w.
    h: f64,
    dh: f64,
    /// Contact pressure (Pa) and dPc/dh (Pa/m).
    pc: f64,
    dpc: f64,
}

/// Write one row of a (6, 6)-band matrix and its scale: `v[k]` is the entry of column
/// row − 6 + k.
#[inline(always)]
fn write_row(jac: &mut BandMatrix, row: usize, v: &[f64; 13]) {
    let n = jac.order();
    if row >= 6 && row + 6 < n {
        jac.set_band_row_scaled::<6, 6>(row, v);
        return;
    }
    let lo = row.saturating_sub(6);
    let hi = (row + 6).min(n - 1);
    let mut scale = 0.0f64;
    for c in lo..=hi {
        let a = v[c + 6 - row];
        jac.set(row, c, a);
        scale = scale.max(a.abs());
    }
    jac.set_row_scale(row, scale);
}

impl BandedSystem for GroovedSystem<'_> {
    fn dim(&self) -> usize {
        Layout::GROOVED.len(self.base.grid.n)
    }

    fn bandwidths(&self) -> (usize, usize) {
        Self::BANDWIDTHS
    }

    fn admissible(&self, x: &[f64]) -> bool {
        Layout::GROOVED.admissible(x)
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

impl GroovedSystem<'_> {
    /// (Sub, super) bandwidths of the Jacobian.
    pub const BANDWIDTHS: (usize, usize) = (6, 6);

    /// Where the Jacobian's nonzeros and the fill of its elimination lie: per node, the
    /// p column reaches 5 rows down (the web row of node i + 1), the p_g column 4 (the
    /// same row) and the w column 6 (the web row of node i + 2); the rows the same
    /// distances right (a unit test checks the assembly against it).
    pub const ENVELOPE: Envelope = Envelope::Stride3 { far: [5, 4, 6] };

    /// The assembly, with the Jacobian when `JAC`: the rows of [`System`] with the groove
    /// terms, and the groove rows. The residual is the same to the last bit either way.
    #[inline(always)]
    fn assemble_rows<const JAC: bool>(
        &self,
        x: &[f64],
        r: &mut [f64],
        mut jac: Option<&mut BandMatrix>,
    ) {
        let f = self.base.fields();
        let n = f.n;
        let gc = self.groove;
        let lay = Layout::GROOVED;
        let (kn, phi, inv_patm) = (f.kn, f.phi, f.inv_patm);
        let phi_g = 1.0 - phi;
        let m = lay.len(n);
        let x = &x[..m];
        let r = &mut r[..m];
        let (vent, gs) = (&gc.vent[..n], &gc.scale[..n]);
        let (gamma, gw, gd) = (gc.width_ratio, gc.width, gc.depth);
        let nodes: Vec<Node> = (0..n)
            .map(|i| {
                let (u, h, dh, pc, dpc) = f.node::<JAC>(i, x[lay.w(i)]);
                Node {
                    u,
                    p: x[lay.p(i)],
                    pg: x[lay.g(i)],
                    h,
                    dh,
                    pc,
                    dpc,
                }
            })
            .collect();
        // Land faces: flux and derivatives (∂P_a, ∂P_b, ∂W_a, ∂W_b); groove faces: the
        // same with (∂G_a, ∂G_b, ∂W_a, ∂W_b), per unit land width.
        let faces = weighted_faces::<JAC, _>(
            &nodes,
            |n| (n.p, n.h, n.dh),
            |k, (pa, ha), (pb, hb)| face_flux(pa, pb, ha, hb, kn, f.sig * f.spacing[k]),
            |k| f.fw[k],
        );
        let gfaces = weighted_faces::<JAC, _>(
            &nodes,
            |n| (n.pg, n.h, n.dh),
            |k, (pa, ha), (pb, hb)| groove_face_flux(pa, pb, ha, hb, gw, gd, f.sig * f.spacing[k]),
            |k| gamma * f.fw[k],
        );
        end_rows(x, r, jac.as_deref_mut());
        let mut u_m2 = 0.0;
        for i in 1..n - 1 {
            let (prev, cur, next) = (&nodes[i - 1], &nodes[i], &nodes[i + 1]);
            let (fl, fr) = (&faces[i - 1], &faces[i]);
            let (gl, gr) = (&gfaces[i - 1], &gfaces[i]);
            // --- Web row: the pitch-averaged load φ[(p − Patm) + Pc − Pc_q] +
            // (1 − φ)(p_g − Patm).
            let web = f.web_terms(i, [u_m2, prev.u, cur.u, next.u], x, |k| lay.w(k));
            let (v, shell) = (web.v, web.shell);
            r[lay.w(i)] = web.force
                + v * (shell * cur.u + phi * ((f.pc_ref[i] - cur.pc) * inv_patm)
                    - phi * (cur.p - 1.0)
                    - phi_g * (cur.pg - 1.0));
            // --- Land Reynolds row: the sink to the grooves, and side leakage and Darcy
            // flow to ambient.
            let sr = f.rs[i];
            let (p, pg, h) = (cur.p, cur.pg, cur.h);
            let h2 = h * h;
            let a_i = p * h2 * h + 6.0 * kn * h2;
            let (vt, lk, pm) = (vent[i], f.leak[i], f.perm[i]);
            let to_groove = vt * a_i * (p - pg);
            r[lay.p(i)] =
                sr * (fr[0] - fl[0] + to_groove + lk * a_i * (p - 1.0) + pm * (p * p - 1.0));
            // --- Groove row: what the groove carries away is what the lands send it.
            let sg = gs[i];
            r[lay.g(i)] = sg * (gr[0] - gl[0] - to_groove);
            if let Some(j) = jac.as_deref_mut() {
                let t = Interior {
                    cur,
                    web,
                    faces: [fl, fr, gl, gr],
                    sr,
                    sg,
                    vent: vt,
                    leak: lk,
                    perm: pm,
                    a_i,
                };
                let [web, rey, grv] = t.jacobian_rows(kn, phi, inv_patm);
                write_row(j, lay.w(i), &web);
                write_row(j, lay.p(i), &rey);
                write_row(j, lay.g(i), &grv);
            }
            u_m2 = prev.u;
        }
        if let Some(j) = jac {
            j.mark_row_scales_set();
            j.declare_envelope(Self::ENVELOPE);
        }
    }
}

impl Model {
    /// Groove pressure p_g (Pa) at every node of a coupled state: Patm with ideal venting,
    /// None on a nonvented roller.
    pub fn groove_pressure(&self, x: &[f64]) -> Option<Vec<f64>> {
        let patm = self.case.air.ambient_pressure;
        let n = self.grid.n;
        let model = self.groove()?;
        Some(match model.branch {
            GroovePressure::Ideal => vec![patm; n],
            GroovePressure::Solved => {
                let lay = self.layout();
                (0..n).map(|i| x[lay.g(i)] * patm).collect()
            }
        })
    }

    /// Discrete flux along one groove through every face, g (Λ p_g H − K p_g dp_g/dx)
    /// divided by 12 μa (Pa·m³/s; n − 1 values), when the groove pressure is solved. Per
    /// pitch, ℓ times [`Model::face_fluxes`] plus this is the air the roller carries;
    /// the groove's exit flux minus its entry flux is ℓ times the land-to-groove part of
    /// [`Model::sink_fluxes`].
    pub fn groove_fluxes(&self, speed: f64, x: &[f64]) -> Option<Vec<f64>> {
        let gc = self.groove_coefficients()?;
        let model = self.groove()?;
        let (g, c) = (&self.grid, self.coefficients());
        let lay = self.layout();
        let sig = c.sigma_per_spacing(speed);
        Some(
            (0..g.n - 1)
                .map(|f| {
                    groove_face_flux(
                        x[lay.g(f)],
                        x[lay.g(f + 1)],
                        self.gap_at(x, f),
                        self.gap_at(x, f + 1),
                        gc.width,
                        gc.depth,
                        sig * g.face[f],
                    )[0] * model.grooves.width
                        * self.flux_scale(g.face[f])
                })
                .collect(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::grid::Grid;
    use crate::physics::params::{Air, Grading, Numerics, Parabolic, PhysicsOptions, Roller};
    use crate::physics::system::jacobian_tests::{check_jacobian, reference_state};
    use crate::physics::system::Coefficients;

    #[test]
    fn shape_factor_has_its_known_limits_and_values() {
        // Against the friction factors of fully developed laminar flow in rectangular
        // ducts (Shah & London 1978): f·Re = 56.91, 62.19, 72.93, 82.34, 96 at aspect
        // ratio 1, 1/2, 1/4, 1/8, 0. With the hydraulic diameter 2s/(1 + a) and
        // Q = −(b s³/12μ) Φ dp/dx, f·Re = 96/((1 + a)² Φ).
        for (a, f_re) in [(1.0, 56.91), (0.5, 62.19), (0.25, 72.93), (0.125, 82.34)] {
            let phi = duct_shape_factor(a).0;
            let tabulated = 96.0 / ((1.0 + a) * (1.0 + a) * f_re);
            assert!(
                (phi / tabulated - 1.0).abs() < 2e-4,
                "a = {a}: {phi} vs {tabulated}"
            );
        }
        // Flat duct: Φ = 1 − (192/π⁵)(31/32)ζ(5) a + exponentially small = 1 − 0.63025 a.
        for a in [1e-3, 1e-2, 0.1] {
            let expected = 1.0 - 0.630_25 * a;
            assert!((duct_shape_factor(a).0 - expected).abs() < 1e-5 * a, "{a}");
        }
        // The conductance is symmetric in the two sides; the coefficient per unit width
        // and its slope are continuous where the channel is as high as the groove is wide.
        assert_eq!(duct_conductance(1e-3, 3e-4), duct_conductance(3e-4, 1e-3));
        let (below, above) = (
            groove_coefficient(1.0 - 1e-9, 1.0),
            groove_coefficient(1.0 + 1e-9, 1.0),
        );
        assert!((below.0 - above.0).abs() < 1e-8 && (below.1 - above.1).abs() < 1e-6);
        // Slopes against central differences.
        for a in [0.05, 0.3, 0.9] {
            let e = 1e-6;
            let fd = (duct_shape_factor(a + e).0 - duct_shape_factor(a - e).0) / (2.0 * e);
            assert!((duct_shape_factor(a).1 - fd).abs() < 1e-7, "{a}");
        }
        for h in [20.0, 300.0, 900.0, 1500.0, 8000.0] {
            let e = 1e-4 * h;
            let fd = (groove_coefficient(h + e, 1000.0).0 - groove_coefficient(h - e, 1000.0).0)
                / (2.0 * e);
            let k = groove_coefficient(h, 1000.0).1;
            assert!((k - fd).abs() < 1e-6 * k.abs(), "{h}: {k} vs {fd}");
        }
    }

    #[test]
    fn grooves_reject_bad_geometry_by_field() {
        assert_eq!(
            Grooves::try_new(0.0, 1e-3, 1e-3).unwrap_err().name,
            "groove_pitch_m"
        );
        assert_eq!(
            Grooves::try_new(2e-3, f64::NAN, 1e-3).unwrap_err().name,
            "groove_width_m"
        );
        assert_eq!(
            Grooves::try_new(2e-3, 1e-3, -1.0).unwrap_err().name,
            "groove_depth_m"
        );
        let wide = Grooves::try_new(2e-3, 2e-3, 1e-3).unwrap_err();
        assert_eq!(wide.name, "groove_width_m");
        assert!(wide.to_string().contains("groove_pitch_m"));
        let g = Grooves::try_new(4e-3, 1e-3, 0.5e-3).unwrap();
        assert!((g.land_fraction() - 0.75).abs() < 1e-15);
    }

    #[test]
    fn groove_face_flux_derivatives_match_finite_differences() {
        // (G_a, G_b, h_a, h_b, width, depth, σ): deep, shallow, and nearly closed grooves.
        for base in [
            [1.2, 0.9, 3.0, 4.5, 1000.0, 200.0, 40.0],
            [1.01, 1.03, 2.0, 2.5, 500.0, 20.0, 3e4],
            [0.8, 1.4, 5.0, 1.0, 1e-3, 1e-2, 1e3],
            [1.1, 1.0, 900.0, 1300.0, 800.0, 300.0, 50.0],
        ] {
            let f = |v: [f64; 7]| groove_face_flux(v[0], v[1], v[2], v[3], v[4], v[5], v[6]);
            let f0 = f(base);
            for k in 0..4 {
                let e = 1e-7 * (1.0 + base[k].abs());
                let (mut up, mut down) = (base, base);
                up[k] += e;
                down[k] -= e;
                let fd = (f(up)[0] - f(down)[0]) / (2.0 * e);
                let scale = 1.0 + f0[1..].iter().map(|d| d.abs()).fold(0.0, f64::max);
                assert!(
                    (f0[k + 1] - fd).abs() < 1e-6 * scale,
                    "{base:?} [{k}]: {} vs {fd}",
                    f0[k + 1]
                );
            }
        }
    }

    #[test]
    fn groove_flux_is_the_couette_flux_of_a_uniform_groove() {
        // Equal pressures: no Poiseuille part, the walls carry Λ p H (per unit width),
        // H = d + h.
        let (p, h, d, sigma) = (1.3, 3.0, 150.0, 7.0);
        let f = groove_face_flux(p, p, h, h, 1000.0, d, sigma)[0];
        assert!((f - sigma * (d + h) * p).abs() < 1e-12 * f, "{f}");
    }

    fn grooved_case(grading: Grading) -> (Grid, Case) {
        let roller = Roller::try_new(0.01, 0.6).unwrap().with_grooves(
            Grooves::try_new(2e-3, 0.6e-3, 30e-6)
                .unwrap()
                .with_venting(Venting::Solved),
        );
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
            extensions: crate::physics::Extensions {
                side_leakage: true,
                permeability: Some(1e-13),
                inertia: true,
                ..Default::default()
            },
        };
        (grid, case)
    }

    /// The grooved Jacobian against central differences on a strongly nonlinear state
    /// (partial contact, land and groove pressures away from ambient), on a uniform and
    /// a graded grid, with side leakage, Darcy flow and inertia on.
    #[test]
    fn grooved_jacobian_matches_finite_differences() {
        for grading in [
            Grading::Uniform,
            Grading::Graded {
                growth: 0.1,
                max_spacing: 1e-3,
                smoothing: 1e-3,
            },
        ] {
            let (grid, case) = grooved_case(grading);
            let model = GrooveModel::of(&case).unwrap();
            assert_eq!(model.branch, GroovePressure::Solved);
            let coef = Coefficients::new(&grid, &case);
            let gc = GrooveCoefficients::new(&grid, &case, &model);
            let n = grid.n;
            let (tension, w_ref, pc_ref) = reference_state(&grid, &coef);
            let sys = GroovedSystem {
                base: System {
                    grid: &grid,
                    coef: &coef,
                    speed: 3.0,
                    tension: &tension,
                    w_ref: &w_ref,
                    pc_ref: &pc_ref,
                },
                groove: &gc,
            };
            let lay = Layout::GROOVED;
            let mut x = vec![0.0; lay.len(n)];
            for i in 0..n {
                let t = i as f64;
                x[lay.w(i)] = 1.5 + 2.0 * (t * 0.13).sin();
                x[lay.p(i)] = 1.0 + 0.3 * (t * 0.21).cos();
                x[lay.g(i)] = 1.0 + 0.2 * (t * 0.17).sin();
            }
            check_jacobian(&sys, &x, [lay.w(0), lay.w(n - 1)], "grooved");
            let mut jac = BandMatrix::zeros(lay.len(n), 6, 6);
            let mut r = vec![0.0; lay.len(n)];
            sys.assemble(&x, &mut r, Some(&mut jac));
            // The structured factorisation relies on this envelope.
            assert!(
                jac.within_envelope(),
                "{grading:?}: an entry outside the envelope"
            );
            let mut full = jac.clone();
            full.declare_envelope(Envelope::Band);
            let (assembled, computed) = jac.row_scales_assembled_and_computed();
            assert_eq!(assembled, Some(computed));
            // Factored with the envelope and as a plain band: the same solution.
            let b: Vec<f64> = (0..lay.len(n)).map(|k| (k as f64 * 0.37).sin()).collect();
            let (mut y1, mut y2) = (b.clone(), b.clone());
            jac.factor().expect("factors");
            full.factor().expect("factors");
            jac.solve_in_place(&mut y1);
            full.solve_in_place(&mut y2);
            assert_eq!(y1, y2, "{grading:?}");
        }
    }
}
