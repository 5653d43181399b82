//! The immutable model of one case on its grid.

use super::*;

impl Model {
    /// Discretise `case` with free spans sized for the lowest tension `t_min` (N/m).
    pub fn new(case: Case, t_min: f64) -> Result<Self, SolveError> {
        if !(t_min.is_finite() && t_min > 0.0) {
            return Err(SolveError::InvalidInput(format!(
                "lowest tension must be > 0 N/m, got {t_min}"
            )));
        }
        let grid = Grid::build(&case.roller, &case.web, t_min, &case.numerics);
        Self::on_grid(case, grid)
    }

    fn on_grid(case: Case, grid: Grid) -> Result<Self, SolveError> {
        if !(case.mu0.is_finite() && case.mu0 >= 0.0) {
            return Err(SolveError::InvalidInput(format!(
                "mu0 must be >= 0, got {}",
                case.mu0
            )));
        }
        let extensions = case
            .extensions
            .validated()
            .map_err(|e| SolveError::InvalidInput(e.to_string()))?;
        let mut validated = case.clone();
        validated.extensions = extensions;
        let coef = Coefficients::new(&grid, &validated);
        let groove = GrooveModel::of(&validated);
        let groove_coef = groove
            .filter(|g| g.branch == GroovePressure::Solved)
            .map(|g| GrooveCoefficients::new(&grid, &validated, &g));
        Ok(Self {
            case,
            grid,
            coef,
            layout: groove.map_or(Layout::PLAIN, |g| g.layout()),
            groove,
            groove_coef,
            newton: NewtonOptions::default(),
        })
    }

    /// The same grid with another case (same roller, web bending and numerics).
    pub(super) fn with_case(&self, case: Case) -> Result<Self, SolveError> {
        let mut m = Self::on_grid(case, self.grid.clone())?;
        m.newton = self.newton;
        Ok(m)
    }

    /// The discretised coefficients (benchmarks and tests assemble systems from them).
    pub fn coefficients(&self) -> &Coefficients {
        &self.coef
    }

    /// The grooved-roller model of the case (None: nonvented).
    pub fn groove(&self) -> Option<&GrooveModel> {
        self.groove.as_ref()
    }

    /// The coefficients of the solved groove pressure (None: nonvented or ideal venting).
    pub fn groove_coefficients(&self) -> Option<&GrooveCoefficients> {
        self.groove_coef.as_ref()
    }

    /// Where each node's unknowns sit in a state vector.
    pub fn layout(&self) -> Layout {
        self.layout
    }

    /// Number of unknowns and (sub, super) bandwidths of the coupled system.
    pub(super) fn coupled_shape(&self) -> (usize, usize, usize) {
        let (kl, ku) = match self.groove_coef {
            Some(_) => GroovedSystem::BANDWIDTHS,
            None => System::BANDWIDTHS,
        };
        (self.layout.len(self.grid.n), kl, ku)
    }

    /// Reject a tension (N/m) at which the web would sag into the grooves.
    pub fn check_groove_sag(&self, tension: f64) -> Result<(), SolveError> {
        match &self.groove {
            Some(g) => Ok(g.check_sag(&self.case, tension)?),
            None => Ok(()),
        }
    }

    /// Land fraction φ (1: nonvented): the share of the load the lands' contact carries.
    pub(super) fn land_fraction(&self) -> f64 {
        self.coef.land_fraction
    }

    fn system<'a>(&'a self, speed: f64, q: &'a Quiescent) -> System<'a> {
        System {
            grid: &self.grid,
            coef: &self.coef,
            speed,
            tension: &q.field.face,
            w_ref: &q.displacement,
            pc_ref: &q.contact_pressure,
        }
    }

    /// Scaled unknown vector of the quiescent state (p = p_g = Patm, w = w_q).
    pub fn quiescent_state(&self, q: &Quiescent) -> Vec<f64> {
        let mut x = vec![1.0; self.layout.len(self.grid.n)];
        for (i, w) in q.displacement.iter().enumerate() {
            x[self.layout.w(i)] = w / W_SCALE;
        }
        x
    }

    /// The quiescent sweep at a uniform tension T (N/m), optionally from a previous
    /// displacement.
    pub fn solve_quiescent(
        &self,
        tension: f64,
        guess: Option<&[f64]>,
        ws: &mut NewtonWorkspace,
    ) -> Result<Quiescent, SolveError> {
        self.solve_quiescent_at(tension, 0.0, guess, ws)
    }

    /// The quiescent sweep at a uniform tension with the belt-wrap load (T − C)/R.
    pub fn solve_quiescent_at(
        &self,
        tension: f64,
        centrifugal: f64,
        guess: Option<&[f64]>,
        ws: &mut NewtonWorkspace,
    ) -> Result<Quiescent, SolveError> {
        let field = TensionField::uniform(tension, self.grid.n);
        self.solve_quiescent_field(tension, field, centrifugal, guess, ws)
    }

    /// The quiescent sweep under a tension field. Solved on the displacement alone
    /// (`QuiescentSystem`, pentadiagonal, LDLᵀ).
    pub fn solve_quiescent_field(
        &self,
        tension: f64,
        field: TensionField,
        centrifugal: f64,
        guess: Option<&[f64]>,
        ws: &mut NewtonWorkspace,
    ) -> Result<Quiescent, SolveError> {
        let g = &self.grid;
        let n = g.n;
        if self.groove.is_some() {
            self.check_groove_sag(field.node.iter().copied().fold(tension, f64::max))?;
        }
        let phi = self.land_fraction();
        let mut x = vec![0.0; n];
        match guess {
            Some(w) => {
                for i in 1..n - 1 {
                    x[i] = w[i] / W_SCALE;
                }
            }
            None => {
                // Sitting on the asperities where they carry T/R (on the lands, T/(R φ)),
                // ramping to 0 at the ends.
                let l = g.length();
                for i in 1..n - 1 {
                    let h_eq = self.case.contact.clearance_at(
                        (field.node[i] - centrifugal) / self.case.roller.radius / phi,
                    );
                    let xi = g.x(i);
                    let shape = if xi < g.x_entry {
                        xi / g.x_entry
                    } else if xi > g.x_exit {
                        (l - xi) / (l - g.x_exit)
                    } else {
                        1.0
                    };
                    x[i] = h_eq / W_SCALE * shape;
                }
            }
        }
        let sys = QuiescentSystem {
            grid: &self.grid,
            coef: &self.coef,
            tension: &field.face,
            tension_node: &field.node,
            centrifugal,
        };
        let report = newton::solve(&sys, &mut x, &self.newton, ws);
        if !report.converged() {
            return Err(SolveError::NotConverged {
                stage: Stage::Quiescent,
                speed: 0.0,
                tension,
                status: report.status,
                iterations: report.iterations,
                residual_norm: report.residual_norm,
                step_norm: report.step_norm,
            });
        }
        let displacement: Vec<f64> = x.iter().map(|w| w * W_SCALE).collect();
        let contact_pressure = (0..n)
            .map(|i| self.case.contact.pressure(displacement[i] + g.delta[i]).0)
            .collect();
        Ok(Quiescent {
            tension,
            field,
            centrifugal,
            displacement,
            contact_pressure,
            report,
        })
    }

    /// One damped Newton solve of the coupled problem at `speed`, starting from `x`.
    pub fn solve_coupled(
        &self,
        q: &Quiescent,
        speed: f64,
        x: &mut [f64],
        ws: &mut NewtonWorkspace,
    ) -> NewtonReport {
        let sys = self.system(speed, q);
        match &self.groove_coef {
            Some(groove) => {
                let sys = GroovedSystem { base: sys, groove };
                newton::solve(&sys, x, &self.newton, ws)
            }
            None => newton::solve(&sys, x, &self.newton, ws),
        }
    }

    /// Continuation in speed from a converged state (`from_speed`, `x`) to `to_speed`,
    /// halving the step (geometrically once away from 0) whenever Newton fails.
    /// Returns total Newton iterations and coupled solves tried.
    pub fn continue_coupled(
        &self,
        q: &Quiescent,
        from_speed: f64,
        x: &mut Vec<f64>,
        to_speed: f64,
        ws: &mut NewtonWorkspace,
    ) -> Result<(usize, usize, NewtonReport), SolveError> {
        let mut current = from_speed;
        let mut targets = vec![to_speed];
        let mut trial = Vec::with_capacity(x.len());
        let (mut iterations, mut solves) = (0usize, 0usize);
        let mut last_report;
        loop {
            let Some(&target) = targets.last() else {
                unreachable!("loop exits when the final target is reached")
            };
            trial.clear();
            trial.extend_from_slice(x);
            let rep = self.solve_coupled(q, target, &mut trial, ws);
            iterations += rep.iterations;
            solves += 1;
            last_report = rep;
            if rep.converged() {
                std::mem::swap(x, &mut trial);
                current = target;
                targets.pop();
                if targets.is_empty() {
                    return Ok((iterations, solves, last_report));
                }
            } else {
                if targets.len() > MAX_CONTINUATION_DEPTH {
                    return Err(SolveError::NotConverged {
                        stage: Stage::Coupled,
                        speed: target,
                        tension: q.tension,
                        status: rep.status,
                        iterations,
                        residual_norm: rep.residual_norm,
                        step_norm: rep.step_norm,
                    });
                }
                let mid = if current <= 0.0 || target <= 0.0 {
                    0.5 * (current + target)
                } else {
                    (current * target).sqrt()
                };
                targets.push(mid);
            }
        }
    }

    /// Physical profiles and traction at a converged coupled state.
    pub fn evaluate(
        &self,
        q: &Quiescent,
        speed: f64,
        x: &[f64],
    ) -> Result<(Profiles, Traction), SolveError> {
        let clearance = self.clearance(x);
        let tr = self.traction_at(q, speed, x, &clearance)?;
        let g = &self.grid;
        let patm = self.case.air.ambient_pressure;
        let prof = Profiles {
            x: g.x.clone(),
            contact_pressure: self.contact_pressure_at(&clearance),
            clearance,
            air_pressure: (0..g.n).map(|i| x[self.layout.p(i)] * patm).collect(),
            displacement: (0..g.n).map(|i| x[self.layout.w(i)] * W_SCALE).collect(),
            tension: q.field.node.clone(),
        };
        Ok((prof, tr))
    }

    /// Clearance h = w + δ (m) at every node of a coupled state.
    fn clearance(&self, x: &[f64]) -> Vec<f64> {
        let g = &self.grid;
        (0..g.n)
            .map(|i| x[self.layout.w(i)] * W_SCALE + g.delta[i])
            .collect()
    }

    fn contact_pressure_at(&self, clearance: &[f64]) -> Vec<f64> {
        clearance
            .iter()
            .map(|&h| self.case.contact.pressure(h).0)
            .collect()
    }

    /// Contact pressure Pc (Pa) at every node of a coupled state (on the lands of a grooved
    /// roller: the pitch average is φ Pc).
    pub fn contact_pressure(&self, x: &[f64]) -> Vec<f64> {
        self.contact_pressure_at(&self.clearance(x))
    }

    /// Traction at a converged coupled state, without the profiles (what the fits need).
    pub fn traction(&self, q: &Quiescent, speed: f64, x: &[f64]) -> Result<Traction, SolveError> {
        self.traction_at(q, speed, x, &self.clearance(x))
    }

    fn traction_at(
        &self,
        q: &Quiescent,
        speed: f64,
        x: &[f64],
        clearance: &[f64],
    ) -> Result<Traction, SolveError> {
        let g = &self.grid;
        let n = g.n;
        let patm = self.case.air.ambient_pressure;
        let law = &self.case.contact;
        // Each node's cut-off argument once, shared by its two cells.
        let u: Vec<f64> = clearance.iter().map(|&h| law.cutoff_argument(h)).collect();
        // Fc = ∫ Pc dx with the clearance linear across each cell, integrated exactly
        // (a contact edge inside a coarse cell of the graded grid costs nothing).
        // The cells first, then their sum: a sum over a loop that may call `powf` keeps
        // its running total in memory (one store-to-load chain per cell).
        let cells: Vec<f64> = (0..n - 1)
            .map(|f| law.cell_integral_of_arguments(u[f], u[f + 1], g.face[f]))
            .collect();
        // On a grooved roller only the lands touch: the pitch average is φ ∫ Pc dx.
        let contact_force: f64 = cells.iter().sum::<f64>() * self.land_fraction();
        // Pc is a finite function of a finite clearance unless it overflows, and then
        // so does Fc.
        let finite = clearance.iter().all(|h| h.is_finite())
            && (0..n).all(|i| (x[self.layout.p(i)] * patm).is_finite())
            && contact_force.is_finite();
        if !finite {
            return Err(SolveError::NonFinite {
                speed,
                quantity: "profile",
            });
        }
        let rho_v2 = q.centrifugal;
        // Fb = ∫ (T − ρV²)/R over the wrap, with the nodal tension field.
        let r = self.case.roller.radius;
        let belt_wrap_force: f64 = q.field.node[..n]
            .iter()
            .zip(&g.wrap_fraction[..n])
            .zip(&g.volume[..n])
            .map(|((t, frac), vol)| (t - rho_v2) / r * frac * vol)
            .sum();
        let i_mid = g.node_at_or_before(g.x_mid());
        let h_eng = law.engagement_height();
        let wrap_in_contact = g.wrap_length_where(|i| clearance[i] < h_eng);
        Ok(Traction {
            mu_ratio: contact_force / belt_wrap_force,
            contact_force,
            belt_wrap_force,
            min_clearance: clearance.iter().cloned().fold(f64::INFINITY, f64::min),
            mid_wrap_clearance: g.interpolate(clearance, g.x_mid()),
            exit_min_clearance: clearance[i_mid..]
                .iter()
                .cloned()
                .fold(f64::INFINITY, f64::min),
            contact_fraction: wrap_in_contact / self.case.roller.wrap_length(),
        })
    }

    /// Air gap (units of h₀) at node i of the coupled state `x`.
    pub(crate) fn gap_at(&self, x: &[f64], i: usize) -> f64 {
        let floor = self.case.numerics.air_gap_floor / W_SCALE;
        crate::physics::system::air_gap(x[self.layout.w(i)] + self.grid.delta[i] / W_SCALE, floor).0
    }

    /// Patm² h₀³ / (Δ · 12 μa): the physical flux over 12 μa (Pa·m²/s) per scaled flux
    /// of a control volume or face of spacing Δ (m).
    pub(crate) fn flux_scale(&self, spacing: f64) -> f64 {
        let air = &self.case.air;
        air.ambient_pressure.powi(2) * W_SCALE.powi(3) / spacing / (12.0 * air.viscosity)
    }

    /// Discrete face fluxes G = Λ p h − (p h³ + 6 λa Patm h²) dp/dx at a coupled state,
    /// divided by 12 μa: the quantity the finite-volume rows conserve, per face (n − 1
    /// values), in Pa·m²/s.
    pub fn face_fluxes(&self, speed: f64, x: &[f64]) -> Vec<f64> {
        let g = &self.grid;
        let kn = self.coef.kn();
        let sig = self.coef.sigma_per_spacing(speed);
        let lay = self.layout;
        (0..g.n - 1)
            .map(|f| {
                face_flux(
                    x[lay.p(f)],
                    x[lay.p(f + 1)],
                    self.gap_at(x, f),
                    self.gap_at(x, f + 1),
                    kn,
                    sig * g.face[f],
                )[0] * self.flux_scale(g.face[f])
            })
            .collect()
    }

    /// Air leaving the film through the sinks (side leakage, Darcy through-flow, and on a
    /// grooved roller the lands' lateral flow to the grooves), per node, divided by 12 μa
    /// like [`Model::face_fluxes`] (Pa·m²/s): entry flux − exit flux = the sum of these.
    pub fn sink_fluxes(&self, x: &[f64]) -> Vec<f64> {
        let lay = self.layout;
        let g = &self.grid;
        let kn = self.coef.kn();
        let scale = self.flux_scale(self.coef.dx_ref);
        (0..g.n)
            .map(|i| {
                if i == 0 || i + 1 == g.n {
                    return 0.0;
                }
                let h = self.gap_at(x, i);
                let p = x[lay.p(i)];
                let a = p * h * h * h + 6.0 * kn * h * h;
                let ambient = self.coef.leak[i] * a * (p - 1.0) + self.coef.perm[i] * (p * p - 1.0);
                match &self.groove_coef {
                    Some(gc) => (ambient + gc.vent[i] * a * (p - x[lay.g(i)])) * scale,
                    None => ambient * scale,
                }
            })
            .collect()
    }
}
