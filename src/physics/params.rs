//! Validated physical inputs of the model, grouped by what they describe. SI units.
//!
//! Construct with `try_new`; code downstream of a successful construction never re-checks.

use thiserror::Error;

pub use super::groove::Grooves;

/// An input outside its physical domain.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("invalid parameter `{name}` = {value}: {reason}")]
pub struct ParamError {
    pub name: &'static str,
    pub value: f64,
    pub reason: &'static str,
}

pub(super) fn positive(name: &'static str, v: f64) -> Result<f64, ParamError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(ParamError {
            name,
            value: v,
            reason: "must be finite and > 0",
        })
    }
}

fn non_negative(name: &'static str, v: f64) -> Result<f64, ParamError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(ParamError {
            name,
            value: v,
            reason: "must be finite and >= 0",
        })
    }
}

/// Roller geometry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Roller {
    /// Radius R (m).
    pub radius: f64,
    /// Wrap angle θ (rad), in (0, 2π].
    pub wrap_angle: f64,
    /// Circumferential grooves (a vented roller), or None: nonvented.
    pub grooves: Option<Grooves>,
}

impl Roller {
    pub fn try_new(radius_m: f64, wrap_angle_rad: f64) -> Result<Self, ParamError> {
        positive("radius_m", radius_m)?;
        if !(wrap_angle_rad > 0.0 && wrap_angle_rad <= 2.0 * std::f64::consts::PI) {
            return Err(ParamError {
                name: "wrap_angle",
                value: wrap_angle_rad,
                reason: "must lie in (0, 360] degrees",
            });
        }
        Ok(Self {
            radius: radius_m,
            wrap_angle: wrap_angle_rad,
            grooves: None,
        })
    }

    /// The same roller with circumferential grooves.
    pub fn with_grooves(mut self, grooves: Grooves) -> Self {
        self.grooves = Some(grooves);
        self
    }

    /// Wrap length Rθ (m).
    pub fn wrap_length(&self) -> f64 {
        self.radius * self.wrap_angle
    }
}

/// Web material and section.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Web {
    /// Thickness c (m).
    pub thickness: f64,
    /// Young's modulus E (Pa).
    pub youngs_modulus: f64,
    /// Poisson ratio ν.
    pub poisson_ratio: f64,
    /// Volumetric density (kg/m³); ρ of eq. 6 is this times the thickness.
    pub density: f64,
    /// Web width (m); enters only the side-leakage extension, not the baseline.
    pub width: f64,
}

impl Web {
    pub fn try_new(
        thickness_m: f64,
        youngs_modulus_pa: f64,
        poisson_ratio: f64,
        density_kg_per_m3: f64,
        width_m: f64,
    ) -> Result<Self, ParamError> {
        positive("thickness", thickness_m)?;
        positive("youngs_modulus_Pa", youngs_modulus_pa)?;
        if !(poisson_ratio.is_finite() && (0.0..0.5).contains(&poisson_ratio)) {
            return Err(ParamError {
                name: "poisson_ratio",
                value: poisson_ratio,
                reason: "must lie in [0, 0.5)",
            });
        }
        non_negative("density_kg_per_m3", density_kg_per_m3)?;
        positive("width_m", width_m)?;
        Ok(Self {
            thickness: thickness_m,
            youngs_modulus: youngs_modulus_pa,
            poisson_ratio,
            density: density_kg_per_m3,
            width: width_m,
        })
    }

    /// Bending stiffness D = E c³ / (12 (1 − ν²)) (N·m).
    pub fn bending_stiffness(&self) -> f64 {
        self.youngs_modulus * self.thickness.powi(3)
            / (12.0 * (1.0 - self.poisson_ratio * self.poisson_ratio))
    }

    /// Shell stiffness k = E c / (R² (1 − ν²)) on a wrap of radius R (Pa/m).
    pub fn shell_stiffness(&self, radius: f64) -> f64 {
        self.youngs_modulus * self.thickness
            / (radius * radius * (1.0 - self.poisson_ratio * self.poisson_ratio))
    }

    /// Mass per unit area ρ·c (kg/m²).
    pub fn areal_mass(&self) -> f64 {
        self.density * self.thickness
    }

    /// Bending length b = sqrt(D/T) (m) at tension T (N/m).
    pub fn bending_length(&self, tension: f64) -> f64 {
        (self.bending_stiffness() / tension).sqrt()
    }
}

/// Parabolic asperity-contact law, eq. 3: Pc = β (1 − h/α)² for h < α, else 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Parabolic {
    /// Engagement height α (m).
    pub alpha: f64,
    /// Compliance β (Pa).
    pub beta: f64,
}

impl Parabolic {
    pub fn try_new(alpha_m: f64, beta_pa: f64) -> Result<Self, ParamError> {
        positive("alpha", alpha_m)?;
        positive("beta_Pa", beta_pa)?;
        Ok(Self {
            alpha: alpha_m,
            beta: beta_pa,
        })
    }

    /// (Pc, dPc/dh) at mechanical clearance h (m). Continuous with its slope at h = α.
    #[inline]
    pub fn pressure(&self, h: f64) -> (f64, f64) {
        if h >= self.alpha {
            (0.0, 0.0)
        } else {
            let s = 1.0 - h / self.alpha;
            (self.beta * s * s, -2.0 * self.beta * s / self.alpha)
        }
    }

    /// Clearance at which the law carries `load` (Pa): α (1 − sqrt(load/β)).
    pub fn clearance_at(&self, load: f64) -> f64 {
        if load <= 0.0 {
            self.alpha
        } else {
            self.alpha * (1.0 - (load / self.beta).sqrt())
        }
    }
}

/// Greenwood–Tripp contact of two rough surfaces with Gaussian summit heights
/// (Greenwood & Tripp 1971; the `contact-gt` extension): Pc = K·F₅/₂(h/σ), σ the
/// composite rms roughness sqrt(σ₁² + σ₂²), with the standard fit
/// F₅/₂(H) ≈ 4.4086·10⁻⁵ (4 − H)^6.804 for H < 4, 0 beyond. Unlike the parabolic law's
/// sharp cut-off at α, its tail spreads the loss of traction over about 8× in speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GreenwoodTripp {
    /// Scale K (Pa).
    pub scale: f64,
    /// Composite rms roughness σ (m).
    pub sigma: f64,
}

/// Coefficient and exponent of the F₅/₂ fit (Greenwood & Tripp 1971, as used in mixed
/// lubrication since Patir & Cheng): F₅/₂(H) = A (4 − H)^B for H < 4.
pub const GT_F52_COEFFICIENT: f64 = 4.4086e-5;
pub const GT_F52_EXPONENT: f64 = 6.804;
/// Separation (in σ) beyond which the Greenwood–Tripp pressure vanishes.
pub const GT_CUTOFF: f64 = 4.0;

impl GreenwoodTripp {
    pub fn try_new(scale_pa: f64, sigma_m: f64) -> Result<Self, ParamError> {
        positive("gt_scale_Pa", scale_pa)?;
        positive("gt_sigma", sigma_m)?;
        Ok(Self {
            scale: scale_pa,
            sigma: sigma_m,
        })
    }

    /// (Pc, dPc/dh) at clearance h (m).
    #[inline]
    pub fn pressure(&self, h: f64) -> (f64, f64) {
        let t = GT_CUTOFF - h / self.sigma;
        if t <= 0.0 {
            (0.0, 0.0)
        } else {
            let f = GT_F52_COEFFICIENT * t.powf(GT_F52_EXPONENT);
            let p = self.scale * f;
            (p, -GT_F52_EXPONENT * p / (t * self.sigma))
        }
    }

    /// Clearance at which the law carries `load` (Pa).
    pub fn clearance_at(&self, load: f64) -> f64 {
        if load <= 0.0 {
            return GT_CUTOFF * self.sigma;
        }
        let t = (load / (self.scale * GT_F52_COEFFICIENT)).powf(1.0 / GT_F52_EXPONENT);
        (GT_CUTOFF - t) * self.sigma
    }
}

/// The asperity-contact law of the model: the paper's parabolic law (eq. 3) or the
/// Greenwood–Tripp law of the `contact-gt` extension.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ContactLaw {
    Parabolic(Parabolic),
    GreenwoodTripp(GreenwoodTripp),
}

impl ContactLaw {
    /// (Pc, dPc/dh) at mechanical clearance h (m).
    #[inline]
    pub fn pressure(&self, h: f64) -> (f64, f64) {
        match self {
            ContactLaw::Parabolic(c) => c.pressure(h),
            ContactLaw::GreenwoodTripp(c) => c.pressure(h),
        }
    }

    /// Clearance at which the law carries `load` (Pa).
    pub fn clearance_at(&self, load: f64) -> f64 {
        match self {
            ContactLaw::Parabolic(c) => c.clearance_at(load),
            ContactLaw::GreenwoodTripp(c) => c.clearance_at(load),
        }
    }

    /// Exact integral of Pc over a cell of width `dx` (m) across which the clearance
    /// varies linearly from `ha` to `hb` (N/m). Both laws are a power of a linear
    /// function of h cut off at zero, (c₀ − h/c₁)₊^q, so the integral is
    /// Δ·(u_a^{q+1} − u_b^{q+1})/((q + 1)(u_a − u_b)) with u the cut-off argument. A
    /// contact edge inside a coarse cell is integrated exactly (the trapezoid rule's
    /// error there is ≈ Pc''·Δ³/12).
    pub fn cell_integral(&self, ha: f64, hb: f64, dx: f64) -> f64 {
        self.cell_integral_of_arguments(self.cutoff_argument(ha), self.cutoff_argument(hb), dx)
    }

    /// The cut-off argument u at clearance h (m): 1 − h/α, or 4 − h/σ.
    #[inline]
    pub fn cutoff_argument(&self, h: f64) -> f64 {
        match self {
            ContactLaw::Parabolic(c) => 1.0 - h / c.alpha,
            ContactLaw::GreenwoodTripp(c) => GT_CUTOFF - h / c.sigma,
        }
    }

    /// [`ContactLaw::cell_integral`] from the cut-off arguments at the cell's ends (so
    /// that a sum over cells computes each node's argument once).
    #[inline]
    pub fn cell_integral_of_arguments(&self, ua: f64, ub: f64, dx: f64) -> f64 {
        let (scale, q) = match self {
            ContactLaw::Parabolic(c) => (c.beta, 2.0),
            ContactLaw::GreenwoodTripp(c) => (c.scale * GT_F52_COEFFICIENT, GT_F52_EXPONENT),
        };
        if ua <= 0.0 && ub <= 0.0 {
            return 0.0;
        }
        let du = ua - ub;
        let big = ua.abs().max(ub.abs());
        if du.abs() <= 1e-9 * big {
            let um = 0.5 * (ua + ub);
            return scale * dx * um.max(0.0).powf(q);
        }
        let pw = |u: f64| {
            let u = u.max(0.0);
            if q == 2.0 {
                u * u * u
            } else {
                u.powf(q + 1.0)
            }
        };
        scale * dx * (pw(ua) - pw(ub)) / ((q + 1.0) * du)
    }

    /// Clearance above which the law carries no load (m): α, or 4σ.
    pub fn engagement_height(&self) -> f64 {
        match self {
            ContactLaw::Parabolic(c) => c.alpha,
            ContactLaw::GreenwoodTripp(c) => GT_CUTOFF * c.sigma,
        }
    }
}

impl From<Parabolic> for ContactLaw {
    fn from(c: Parabolic) -> Self {
        ContactLaw::Parabolic(c)
    }
}

impl From<GreenwoodTripp> for ContactLaw {
    fn from(c: GreenwoodTripp) -> Self {
        ContactLaw::GreenwoodTripp(c)
    }
}

/// Air properties: viscosity, mean free path at the reference pressure, ambient pressure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Air {
    /// Dynamic viscosity μa (Pa·s).
    pub viscosity: f64,
    /// Molecular mean free path λa (m) at `ambient_pressure`.
    pub mean_free_path: f64,
    /// Ambient pressure Patm (Pa).
    pub ambient_pressure: f64,
}

impl Air {
    /// Air near 20 °C (model notes): μa = 1.81·10⁻⁵ Pa·s, λa = 0.0635 µm at 101 325 Pa.
    pub const STANDARD: Air = Air {
        viscosity: 1.81e-5,
        mean_free_path: 0.0635e-6,
        ambient_pressure: 101_325.0,
    };

    pub fn try_new(viscosity: f64, mean_free_path: f64, ambient: f64) -> Result<Self, ParamError> {
        positive("air_viscosity_Pa_s", viscosity)?;
        non_negative("mean_free_path_m", mean_free_path)?;
        positive("ambient_pressure_Pa", ambient)?;
        Ok(Self {
            viscosity,
            mean_free_path,
            ambient_pressure: ambient,
        })
    }
}

/// Sutherland's law for air (White, *Viscous Fluid Flow*, Table 1-2): reference viscosity
/// (Pa·s) at the reference temperature (K) and Sutherland's constant (K).
pub const SUTHERLAND_MU_REF: f64 = 1.716e-5;
pub const SUTHERLAND_T_REF: f64 = 273.15;
pub const SUTHERLAND_S: f64 = 110.4;
/// Specific gas constant of dry air (J/(kg·K)).
pub const R_AIR: f64 = 287.05;

impl Air {
    /// Air at a logged temperature (°C) and barometric pressure (Pa), the `air-temperature`
    /// extension: viscosity by Sutherland's law, mean free path from kinetic theory,
    /// λ = (μa/p)·sqrt(π R_air T/2) (63.7 nm at 15 °C, 69.3 nm at 35 °C, 101 325 Pa).
    pub fn from_conditions(temperature_c: f64, pressure_pa: f64) -> Result<Air, ParamError> {
        let t = temperature_c + 273.15;
        if !(temperature_c.is_finite() && t > 150.0 && t < 600.0) {
            return Err(ParamError {
                name: "ambient_temperature_C",
                value: temperature_c,
                reason: "must lie in (-123, 327) °C for Sutherland's law",
            });
        }
        positive("barometric_pressure_Pa", pressure_pa)?;
        let mu = SUTHERLAND_MU_REF
            * (t / SUTHERLAND_T_REF).powf(1.5)
            * (SUTHERLAND_T_REF + SUTHERLAND_S)
            / (t + SUTHERLAND_S);
        let lambda = mu / pressure_pa * (std::f64::consts::PI * R_AIR * t / 2.0).sqrt();
        Air::try_new(mu, lambda, pressure_pa)
    }
}

impl Default for Air {
    fn default() -> Self {
        Self::STANDARD
    }
}

/// Terms of the baseline that can be switched off to study their effect (foil-bearing
/// comparison, docs/model.md).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhysicsOptions {
    /// First-order slip flow in the Reynolds equation (the 6λ/h term).
    pub slip: bool,
    /// Shell stiffness k on the wrap in the coupled sweep.
    pub shell_stiffness: bool,
}

impl Default for PhysicsOptions {
    fn default() -> Self {
        Self {
            slip: true,
            shell_stiffness: true,
        }
    }
}

/// Load-dependent friction, the `friction-load` extension: μ = μ0·(T/Tref)^(n − 1), with
/// Tref the tension at which μ0 was measured (n < 1 is typical of polymers; n = 1 is the
/// baseline's constant μ0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrictionLoad {
    /// Exponent n.
    pub exponent: f64,
    /// Tension Tref (N/m) of the low-speed test that measured μ0.
    pub reference_tension: f64,
}

impl FrictionLoad {
    pub fn try_new(exponent: f64, reference_tension: f64) -> Result<Self, ParamError> {
        if !(exponent.is_finite() && exponent > 0.0 && exponent <= 3.0) {
            return Err(ParamError {
                name: "friction_load_exponent",
                value: exponent,
                reason: "must lie in (0, 3]",
            });
        }
        positive("reference_tension_N_per_m", reference_tension)?;
        Ok(Self {
            exponent,
            reference_tension,
        })
    }

    /// The friction coefficient at tension T (N/m) for μ0 measured at Tref.
    pub fn mu_at(&self, mu0: f64, tension: f64) -> f64 {
        mu0 * (tension / self.reference_tension).powf(self.exponent - 1.0)
    }
}

/// Physical extensions of the baseline model, for the diagnosis stage. Each is a value
/// of the model's parameters; all off (the default) is the paper's model. The other two
/// catalogue entries are values elsewhere: `air-temperature` is [`Air::from_conditions`],
/// `contact-gt` is [`ContactLaw::GreenwoodTripp`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Extensions {
    /// `entry-tension`: the tension varies around the wrap by the local capstan law
    /// dT/dx = μ·Pc, from the entry tension to the exit tension, with T(x)/R as the
    /// belt-wrap load and (T w')' as the membrane term.
    pub entry_tension: bool,
    /// `friction-load`: μ depends on the normal load.
    pub friction_load: Option<FrictionLoad>,
    /// `side-leakage`: air escapes across the finite width W = [`Web::width`]: a sink
    /// 12·(p h³ + 6 λa Patm h²)(p − Patm)/W² in the Reynolds equation (parabolic
    /// cross-width pressure profile, docs/model.md).
    pub side_leakage: bool,
    /// `permeability`: Darcy through-flow of a porous web of permeability k (m²): a sink
    /// 6 (k/c)(p² − Patm²) in the Reynolds equation.
    pub permeability: Option<f64>,
    /// `inertia`: web inertia in the wrap balance: belt-wrap load (T − ρV²)/R and the
    /// capstan relation (Te − ρV²)/(Ti − ρV²) = e^{μθ}.
    pub inertia: bool,
}

impl Extensions {
    /// Validate the values (permeability finite and ≥ 0).
    pub fn validated(self) -> Result<Self, ParamError> {
        if let Some(k) = self.permeability {
            non_negative("permeability_m2", k)?;
        }
        Ok(self)
    }
}

/// How node spacing varies along the domain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Grading {
    /// Every cell has the finest spacing (the paper's grid).
    Uniform,
    /// Finest spacing at the tangency points, growing by the factor ≈ 1 + `growth` per
    /// cell up to `max_spacing` (m); the distance to the tangency points is smoothed over
    /// `smoothing` (m).
    Graded {
        growth: f64,
        max_spacing: f64,
        smoothing: f64,
    },
}

/// Growth of the graded grid per unit accuracy target: γ = `GROWTH_PER_TOLERANCE` · tol.
/// Measured (examples... `graded_grid_meets_its_accuracy_target`, tests/it/physics.rs):
/// over Fig. 2 and the paper's eight webs at their 38 test points, the largest change of
/// μm/μ0 from grading the 25 µm grid is 4.6·10⁻⁵, 7.7·10⁻⁵, 1.5·10⁻⁴, 3.2·10⁻⁴ and
/// 4.7·10⁻⁴ at γ = 0.01, 0.02, 0.04, 0.08, 0.12: about 3.7·10⁻³ γ, so γ = 200 tol keeps it
/// below tol.
pub const GROWTH_PER_TOLERANCE: f64 = 200.0;
pub const MIN_GROWTH: f64 = 0.002;
pub const MAX_GROWTH: f64 = 0.15;
/// Largest spacing of a graded grid (m): the wrap interior and the far spans.
pub const MAX_SPACING: f64 = 1e-3;
/// Smoothing length ℓ of the distance to the tangency points (m): the fine zone around
/// each tangency point is about this wide. It covers the air inlet (≈ 0.5 mm), the exit
/// constriction (1–2 mm) and the bending length of the paper's thick webs (2–7 mm) where
/// the spacing has grown only by a few per cent.
pub const SMOOTHING_LENGTH: f64 = 4e-3;

impl Grading {
    /// The grading that keeps the extra discretisation error of μm/μ0 (relative to the
    /// uniform grid at the finest spacing) below `tol`; `tol` = 0 gives a uniform grid.
    pub fn from_tolerance(tol: f64, finest: f64) -> Self {
        if tol.is_nan() || tol <= 0.0 || finest >= MAX_SPACING {
            return Grading::Uniform;
        }
        Grading::Graded {
            growth: (GROWTH_PER_TOLERANCE * tol).clamp(MIN_GROWTH, MAX_GROWTH),
            max_spacing: MAX_SPACING,
            smoothing: SMOOTHING_LENGTH.max(20.0 * finest),
        }
    }
}

/// Default accuracy target of the graded grid: the extra discretisation error of μm/μ0
/// against the uniform grid at the finest spacing (docs/model.md, "Grid").
pub const DEFAULT_GRID_TOLERANCE: f64 = 2e-4;
/// Default finest grid spacing (m), at the tangency points. With the default grading the
/// solution is within 10⁻⁴ in μm/μ0 and 1.3 nm in clearance of the uniform 12.5 µm grid
/// over the paper's cases (the paper's uniform 50 µm grid: 4.8·10⁻⁴ and 4.4 nm).
pub const DEFAULT_GRID_SPACING: f64 = 25e-6;

/// Discretisation choices.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Numerics {
    /// Finest grid spacing (m), at the tangency points; the paper used 50 µm everywhere.
    pub grid_spacing: f64,
    /// Free-span length = `span_factor` · max(25 mm, 6 b).
    pub span_factor: f64,
    /// Smooth floor of the gap the air sees (m), used only where asperities are crushed.
    pub air_gap_floor: f64,
    /// How the spacing grows away from the tangency points.
    pub grading: Grading,
}

impl Default for Numerics {
    fn default() -> Self {
        Self {
            grid_spacing: DEFAULT_GRID_SPACING,
            span_factor: 1.0,
            air_gap_floor: 0.05e-6,
            grading: Grading::from_tolerance(DEFAULT_GRID_TOLERANCE, DEFAULT_GRID_SPACING),
        }
    }
}

impl Numerics {
    /// A graded grid with the default accuracy target.
    pub fn try_new(
        grid_spacing_m: f64,
        span_factor: f64,
        floor_m: f64,
    ) -> Result<Self, ParamError> {
        Self::with_tolerance(grid_spacing_m, span_factor, floor_m, DEFAULT_GRID_TOLERANCE)
    }

    /// `grid_tolerance` is the accuracy target of the grading (0: uniform grid).
    pub fn with_tolerance(
        grid_spacing_m: f64,
        span_factor: f64,
        floor_m: f64,
        grid_tolerance: f64,
    ) -> Result<Self, ParamError> {
        positive("grid_spacing", grid_spacing_m)?;
        if grid_spacing_m > 1e-3 {
            return Err(ParamError {
                name: "grid_spacing",
                value: grid_spacing_m,
                reason: "must not exceed 1 mm",
            });
        }
        positive("span_factor", span_factor)?;
        positive("air_gap_floor", floor_m)?;
        non_negative("grid_tolerance", grid_tolerance)?;
        Ok(Self {
            grid_spacing: grid_spacing_m,
            span_factor,
            air_gap_floor: floor_m,
            grading: Grading::from_tolerance(grid_tolerance, grid_spacing_m),
        })
    }

    /// The same numerics on a uniform grid.
    pub fn uniform(mut self) -> Self {
        self.grading = Grading::Uniform;
        self
    }
}

/// One web/roller/contact configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    pub roller: Roller,
    pub web: Web,
    pub contact: ContactLaw,
    /// Low-speed kinetic friction coefficient μ0.
    pub mu0: f64,
    pub air: Air,
    pub numerics: Numerics,
    pub options: PhysicsOptions,
    /// Physical extensions (all off: the paper's model).
    pub extensions: Extensions,
}

impl Case {
    /// The friction coefficient of the contact at tension T (N/m): μ0, or the
    /// `friction-load` law.
    pub fn friction_at(&self, tension: f64) -> f64 {
        match &self.extensions.friction_load {
            Some(f) => f.mu_at(self.mu0, tension),
            None => self.mu0,
        }
    }

    /// True when `other` discretises to the same grid (it only changes coefficients).
    pub(crate) fn same_grid(&self, other: &Case) -> bool {
        self.roller == other.roller
            && self.numerics == other.numerics
            && self.web.bending_stiffness() == other.web.bending_stiffness()
    }

    /// True when `other` has the same quiescent state at a given tension.
    pub(crate) fn same_quiescent(&self, other: &Case) -> bool {
        self.same_grid(other) && self.contact == other.contact
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parabolic_law_inverse_and_slope() {
        let c = Parabolic::try_new(3e-6, 1e7).unwrap();
        let h = c.clearance_at(3445.0);
        let (p, dp) = c.pressure(h);
        assert!((p - 3445.0).abs() < 1e-9 * 3445.0);
        let e = 1e-12;
        let fd = (c.pressure(h + e).0 - c.pressure(h - e).0) / (2.0 * e);
        assert!((fd - dp).abs() < 1e-5 * dp.abs());
        assert_eq!(c.pressure(3e-6), (0.0, 0.0));
    }

    #[test]
    fn cell_integral_is_exact_across_a_contact_edge() {
        // Fine trapezoid sums of the law along a linear clearance against the closed form,
        // for a cell in contact, one crossing the edge, and one out of contact.
        let laws: [ContactLaw; 2] = [
            Parabolic::try_new(3e-6, 1e7).unwrap().into(),
            GreenwoodTripp::try_new(2e6, 0.8e-6).unwrap().into(),
        ];
        for law in laws {
            let e = law.engagement_height();
            for (ha, hb) in [
                (0.5 * e, 0.8 * e),
                (0.9 * e, 1.2 * e),
                (1.1 * e, 1.3 * e),
                (0.7 * e, 0.7 * e),
            ] {
                let dx = 400e-6;
                let m = 200_000;
                let mut sum = 0.0;
                for k in 0..m {
                    let t = (k as f64 + 0.5) / m as f64;
                    sum += law.pressure(ha + t * (hb - ha)).0 * dx / m as f64;
                }
                let exact = law.cell_integral(ha, hb, dx);
                assert!(
                    (exact - sum).abs() <= 1e-8 * sum.abs().max(1e-6),
                    "{law:?} {ha:e}..{hb:e}: {exact} vs {sum}"
                );
            }
        }
    }

    #[test]
    fn rejects_bad_values() {
        assert!(Roller::try_new(0.05, 0.0).is_err());
        assert!(Roller::try_new(-1.0, 1.0).is_err());
        assert!(Web::try_new(1e-4, 4e9, 0.6, 1000.0, 1.0).is_err());
        let e = Parabolic::try_new(f64::NAN, 1.0).unwrap_err();
        assert_eq!(e.name, "alpha");
    }
}
