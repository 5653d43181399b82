//! The tester relations (how the model's friction becomes what the tester reports) and
//! the exit-held tension rule.

use super::*;

impl Simulator {
    /// Entry tension Ti (N/m) that the tester relation gives for exit tension Te and the
    /// friction μ at speed V: Te e^{−μθ}, or ρV² + (Te − ρV²) e^{−μθ} with `inertia`.
    pub fn entry_tension(&self, exit_tension: f64, mu: f64, speed: f64) -> f64 {
        let theta = self.model.case.roller.wrap_angle;
        let c = self.centrifugal(speed);
        c + (exit_tension - c) * (-mu * theta).exp()
    }

    /// ρV² (N/m) with the `inertia` extension, else 0.
    pub(super) fn centrifugal(&self, speed: f64) -> f64 {
        if self.model.case.extensions.inertia {
            self.model.case.web.areal_mass() * speed * speed
        } else {
            0.0
        }
    }

    /// What the tester reports (eq. 2) for the model's friction μm at exit tension Te:
    /// μm itself, or ln(Te/Ti)/θ with Ti from the `inertia` capstan relation.
    pub fn tester_reading(&self, mu: f64, exit_tension: f64, speed: f64) -> f64 {
        if !self.model.case.extensions.inertia {
            return mu;
        }
        let theta = self.model.case.roller.wrap_angle;
        (exit_tension / self.entry_tension(exit_tension, mu, speed)).ln() / theta
    }

    /// The model's prediction of what the traction tester reports at `p` (eq. 2). With
    /// a measured μd, Ta = (Te + Te e^{−μd θ})/2 (the tester's own Ti, the paper's
    /// fitting protocol); without, the exit-held fixed point. With `entry-tension` the
    /// tension field is solved to self-consistency from Te.
    pub fn solve_test_point(&mut self, p: &TestPoint) -> Result<SpeedPoint, SolveError> {
        check_speed(p.speed)?;
        if !(p.exit_tension.is_finite() && p.exit_tension > 0.0) {
            return Err(SolveError::InvalidInput(format!(
                "exit tension must be > 0 N/m, got {}",
                p.exit_tension
            )));
        }
        if self.model.case.extensions.entry_tension {
            return self.solve_tension_field(p.speed, p.exit_tension);
        }
        let theta = self.model.case.roller.wrap_angle;
        match p.measured_mu {
            Some(mu_d) => {
                let ta = 0.5 * p.exit_tension * (1.0 + (-mu_d * theta).exp());
                let mut pt = self.solve_at_tension(p.speed, ta)?;
                pt.mu_tester = self.tester_reading(pt.mu, p.exit_tension, p.speed);
                Ok(pt)
            }
            None => self.solve_exit_held(p.speed, p.exit_tension),
        }
    }

    /// The exit-held fixed point μ ↔ Ta (eq. 10, with the tester relation of
    /// [`Simulator::entry_tension`]).
    fn solve_exit_held(&mut self, speed: f64, te: f64) -> Result<SpeedPoint, SolveError> {
        let mu0 = self.model.case.mu0;
        let mut mu = self.last.as_ref().map(|l| l.mu).unwrap_or(mu0);
        let mut iterations = 0;
        let mut solves = 0;
        let mut prev: Option<(f64, f64)> = None; // (mu, g = mu_m(mu) − mu)
        let mut change = f64::INFINITY;
        // Friction at the lowest tension the grid serves bounds the fixed point (μ rises
        // as T falls with friction-load, n < 1).
        let mu_cap = 2.0 * self.model.case.friction_at(self.t_min).max(mu0).max(1e-3);
        for k in 0..MAX_TENSION_ITERATIONS {
            let ta = 0.5 * (te + self.entry_tension(te, mu, speed));
            let mut pt = self.solve_at_tension(speed, ta)?;
            iterations += pt.newton_iterations;
            solves += pt.coupled_solves;
            let gk = pt.mu - mu;
            change = gk.abs();
            if change < TENSION_MU_TOLERANCE {
                pt.newton_iterations = iterations;
                pt.coupled_solves = solves;
                pt.mu_tester = self.tester_reading(pt.mu, te, speed);
                return Ok(pt);
            }
            // Secant on g(μ) = μm(μ) − μ after one plain step, kept in [0, μ_cap].
            let next = match prev {
                Some((mp, gp)) if k >= 1 && (gk - gp).abs() > 1e-14 => {
                    mu - gk * (mu - mp) / (gk - gp)
                }
                _ => pt.mu,
            };
            prev = Some((mu, gk));
            mu = next.clamp(0.0, mu_cap);
        }
        Err(SolveError::TensionFixedPoint {
            speed,
            iterations: MAX_TENSION_ITERATIONS,
            change,
        })
    }
}
