//! Closed-form reference results used to check the solver.

/// Foil-bearing clearance of an infinitely wide, perfectly flexible, incompressible
/// bearing (Eshel & Elrod 1965), as quoted by the paper:
/// h = 0.643 R (6 μa (Vw + Vr) / T)^(2/3) (m).
pub fn foil_bearing_clearance(radius: f64, viscosity: f64, speed_sum: f64, tension: f64) -> f64 {
    0.643 * radius * (6.0 * viscosity * speed_sum / tension).powf(2.0 / 3.0)
}

/// Speed V (Vw = Vr = V) at which the foil-bearing clearance equals h (m/s).
pub fn foil_bearing_speed(radius: f64, viscosity: f64, clearance: f64, tension: f64) -> f64 {
    (clearance / (0.643 * radius)).powf(1.5) * tension / (6.0 * viscosity) / 2.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_quotes_three_microns_near_074() {
        // With μa = 1.81e-5 the formula gives 3 µm at 0.71 m/s (model notes); the paper's
        // 0.74 m/s corresponds to μa ≈ 1.73e-5.
        let v = foil_bearing_speed(0.0508, 1.81e-5, 3e-6, 175.0);
        assert!((v - 0.71).abs() < 0.01, "{v}");
        let v = foil_bearing_speed(0.0508, 1.73e-5, 3e-6, 175.0);
        assert!((v - 0.74).abs() < 0.01, "{v}");
        let h = foil_bearing_clearance(0.0508, 1.81e-5, 2.0 * v, 175.0);
        assert!(h > 3e-6);
    }
}
