//! Validated physical inputs of the model, grouped by what they describe. SI units.
//!
//! Construct with `try_new`; code downstream of a successful construction never re-checks.

use thiserror::Error;

/// An input outside its physical domain.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("invalid parameter `{name}` = {value}: {reason}")]
pub struct ParamError {
    pub name: &'static str,
    pub value: f64,
    pub reason: &'static str,
}

fn positive(name: &'static str, v: f64) -> Result<f64, ParamError> {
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
        })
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

impl Default for Air {
    fn default() -> Self {
        Self::STANDARD
    }
}

/// Terms of the baseline that can be switched off to study their effect (foil-bearing
/// comparison, docs/model.md). Physical extensions join here as further options.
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

/// Discretisation choices.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Numerics {
    /// Uniform grid spacing (m); the paper uses 50 µm.
    pub grid_spacing: f64,
    /// Free-span length = `span_factor` · max(25 mm, 6 b).
    pub span_factor: f64,
    /// Smooth floor of the gap the air sees (m), used only where asperities are crushed.
    pub air_gap_floor: f64,
}

impl Default for Numerics {
    fn default() -> Self {
        Self {
            grid_spacing: 50e-6,
            span_factor: 1.0,
            air_gap_floor: 0.05e-6,
        }
    }
}

impl Numerics {
    pub fn try_new(
        grid_spacing_m: f64,
        span_factor: f64,
        floor_m: f64,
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
        Ok(Self {
            grid_spacing: grid_spacing_m,
            span_factor,
            air_gap_floor: floor_m,
        })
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
    fn rejects_bad_values() {
        assert!(Roller::try_new(0.05, 0.0).is_err());
        assert!(Roller::try_new(-1.0, 1.0).is_err());
        assert!(Web::try_new(1e-4, 4e9, 0.6, 1000.0, 1.0).is_err());
        let e = Parabolic::try_new(f64::NAN, 1.0).unwrap_err();
        assert_eq!(e.name, "alpha");
    }
}
