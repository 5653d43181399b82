//! The solution procedure of the paper: quiescent sweep, then the coupled air-film / web /
//! contact problem with continuation in speed, the tension rule of eq. 10, and the
//! equivalent friction of eqs. 8–9; with the extensions of the diagnosis stage.
//!
//! [`Model`] is one case on one grid and is immutable (`Send + Sync`); [`Simulator`] owns
//! the mutable continuation state (last converged solution, cached quiescent state,
//! Newton work arrays) so a sweep starts each speed from the previous solution.
//! Every solve returns a typed result: a [`SpeedPoint`] whose numbers are all finite, or a
//! [`SolveError`] naming the stage, speed, tension, iterations and residual.
//!
//! A grooved roller (`groove.rs`) is a value of the case too: with ideal venting its
//! land sink and land fraction are coefficients of `system.rs`; with the groove pressure
//! solved the state carries p_g at every node ([`Model::layout`]) and the coupled solve
//! uses `groove::GroovedSystem`.
//!
//! Extensions that change the equations are coefficient values of `system.rs`; the two
//! that change what is solved live here: `entry-tension` (the tension field around the
//! wrap is iterated to a fixed point with the contact pressure, [`Simulator::solve_test_point`])
//! and the tester relations of `friction-load` and `inertia` (how the model's friction
//! becomes what the tester reports, [`Simulator::tester_reading`]).

use thiserror::Error;

use super::banded::FactorCounts;
use super::grid::Grid;
use super::groove::{GrooveCoefficients, GrooveModel, GroovePressure, GrooveSag, GroovedSystem};
use super::newton::{self, NewtonOptions, NewtonReport, NewtonStatus, NewtonWorkspace};
pub use super::params::Case;
use super::params::ContactLaw;
use super::system::{face_flux, Coefficients, Layout, QuiescentSystem, Stage, System, W_SCALE};

/// Most pending step halvings allowed when continuation in speed fails. Every converged
/// continuation of the paper's run (study and diagnosis, 67 000 test points) needed at most
/// 2; a solve that fails is ill-conditioned at its point (Newton's correction 10⁻³ with a
/// residual of 10⁻¹⁰, the contact-gt fits at the edge of σ's range) and was spending ~1000
/// Newton iterations halving to depth 24 before saying so. At 10 a step is at least
/// (V/V₀)^(1/512) of the way, and a failure costs a quarter of what it did.
pub const MAX_CONTINUATION_DEPTH: usize = 10;
/// Air-gap floor (m) the floor homotopy starts from.
pub const HOMOTOPY_FLOOR: f64 = 0.8e-6;
/// Fixed-point iterations allowed for the tension rule.
pub const MAX_TENSION_ITERATIONS: usize = 40;
/// Earlier states kept (besides the last) for the speed predictor: 2 → quadratic.
pub const PREDICTOR_HISTORY: usize = 2;
/// The tension fixed point stops when μ changes by less than this.
pub const TENSION_MU_TOLERANCE: f64 = 1e-7;
/// Fixed-point iterations allowed for the tension field of `entry-tension`.
pub const MAX_FIELD_ITERATIONS: usize = 60;
/// The tension field is converged when no value moves by more than this fraction of Te.
pub const FIELD_TOLERANCE: f64 = 1e-8;

/// How the tension T of eqs. 6 and 8 is set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TensionRule {
    /// A fixed tension (N/m).
    Fixed(f64),
    /// The tester's rule: exit tension Te held (N/m), Ta = (Te + Ti)/2, Ti = Te e^{−μm θ},
    /// iterated to a fixed point with the predicted μm.
    ExitHeld(f64),
}

impl TensionRule {
    /// Midwrap tension (eq. 10) for a friction coefficient μ.
    pub fn mid_wrap_tension(&self, mu: f64, wrap_angle: f64) -> f64 {
        match *self {
            TensionRule::Fixed(t) => t,
            TensionRule::ExitHeld(te) => 0.5 * te * (1.0 + (-mu * wrap_angle).exp()),
        }
    }
}

/// A test point of the traction tester: what the model must predict the tester reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TestPoint {
    /// Transport speed (m/s).
    pub speed: f64,
    /// Exit tension Te held by the float roller (N/m).
    pub exit_tension: f64,
    /// The measured μd, when fitting: Ta then comes from it (the paper's protocol).
    /// None: predict, iterating Ta with the model's own friction (exit tension held).
    pub measured_mu: Option<f64>,
}

/// A solve that did not produce a trustworthy answer.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SolveError {
    #[error(
        "{stage:?} solve did not converge at V = {speed} m/s, T = {tension} N/m: \
         {status:?} after {iterations} Newton iterations, residual {residual_norm:.3e}, \
         step {step_norm:.3e}"
    )]
    NotConverged {
        stage: Stage,
        speed: f64,
        tension: f64,
        status: NewtonStatus,
        iterations: usize,
        residual_norm: f64,
        step_norm: f64,
    },
    #[error("tension rule did not reach a fixed point at V = {speed} m/s after {iterations} iterations (last change in mu {change:.3e})")]
    TensionFixedPoint {
        speed: f64,
        iterations: usize,
        change: f64,
    },
    #[error("non-finite {quantity} at V = {speed} m/s")]
    NonFinite { speed: f64, quantity: &'static str },
    #[error("invalid operating point: {0}")]
    InvalidInput(String),
    /// A grooved roller outside the flat-web model: the web sags into the grooves.
    #[error(transparent)]
    GrooveSag(#[from] GrooveSag),
}

/// Tension along the domain (N/m): on the n − 1 faces (membrane term) and at the n
/// nodes (belt-wrap load). Uniform in the baseline.
#[derive(Debug, Clone, PartialEq)]
pub struct TensionField {
    pub face: Vec<f64>,
    pub node: Vec<f64>,
}

impl TensionField {
    pub fn uniform(t: f64, n: usize) -> Self {
        Self {
            face: vec![t; n - 1],
            node: vec![t; n],
        }
    }
}

/// Quiescent (V = 0, no air) state at one tension (field).
#[derive(Debug, Clone)]
pub struct Quiescent {
    /// The uniform tension, or the exit tension of a tension field (N/m).
    pub tension: f64,
    pub field: TensionField,
    /// ρV² (N/m) of the belt-wrap balance with `inertia`, else 0.
    pub centrifugal: f64,
    /// Displacement w_q (m) from the reference path.
    pub displacement: Vec<f64>,
    /// Contact pressure Pc(w_q + δ) (Pa).
    pub contact_pressure: Vec<f64>,
    pub report: NewtonReport,
}

/// Profiles along the domain, SI units.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Profiles {
    /// Position along the web (m).
    pub x: Vec<f64>,
    /// Clearance h = w + δ (m).
    pub clearance: Vec<f64>,
    /// Absolute air pressure p (Pa).
    pub air_pressure: Vec<f64>,
    /// Contact pressure Pc (Pa).
    pub contact_pressure: Vec<f64>,
    /// Web displacement w from the reference path (m), positive away from the roller.
    pub displacement: Vec<f64>,
    /// Tension at each node (N/m).
    pub tension: Vec<f64>,
}

/// Converged solution at one speed.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedPoint {
    /// Transport speed V = Vw = Vr (m/s).
    pub speed: f64,
    /// Tension used in eqs. 6 and 8 (N/m): Ta, or the exit tension of a tension field.
    pub tension: f64,
    /// μm/μ(T) = Fc/Fb.
    pub mu_ratio: f64,
    /// μm, the model's equivalent friction.
    pub mu: f64,
    /// What the traction tester would report (eq. 2) at this point: μm in the paper's
    /// model; with `inertia` or `entry-tension`, ln(Te/Ti)/θ from the model's Ti.
    /// Equal to `mu` when the exit tension is not known (fixed-tension solves).
    pub mu_tester: f64,
    /// Minimum clearance over the domain (m).
    pub min_clearance: f64,
    /// Clearance at mid-wrap (m).
    pub mid_wrap_clearance: f64,
    /// Minimum clearance from mid-wrap to the exit end (m).
    pub exit_min_clearance: f64,
    /// Fraction of the wrap length with h below the engagement height.
    pub contact_fraction: f64,
    /// Fc = ∫ Pc dx (N/m).
    pub contact_force: f64,
    /// Fb = ∫ T/R dx over the wrap (N/m): T θ, (T − ρV²) θ with inertia.
    pub belt_wrap_force: f64,
    /// Newton iterations spent on this point (continuation and tension rule included).
    pub newton_iterations: usize,
    /// Coupled solves tried (> 1 when continuation halved the step or T was iterated).
    pub coupled_solves: usize,
    /// Max-norm of the scaled residual at the last Newton evaluation.
    pub residual_norm: f64,
    /// Empty (no nodes) when the simulator keeps no profiles
    /// ([`Simulator::keep_profiles`]: the fits).
    pub profiles: Profiles,
}

/// One case discretised on its grid. Immutable; share it between threads.
pub struct Model {
    pub case: Case,
    pub grid: Grid,
    coef: Coefficients,
    /// The grooved-roller model (None: nonvented), and its coefficients when the groove
    /// pressure is solved.
    groove: Option<GrooveModel>,
    groove_coef: Option<GrooveCoefficients>,
    /// Where each node's unknowns sit: (w, p), or (w, p, p_g) with solved grooves.
    layout: Layout,
    pub newton: NewtonOptions,
}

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
    fn with_case(&self, case: Case) -> Result<Self, SolveError> {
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
    fn coupled_shape(&self) -> (usize, usize, usize) {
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
    fn land_fraction(&self) -> f64 {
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

    /// Discrete face fluxes G = Λ p h − (p h³ + 6 λa Patm h²) dp/dx at a coupled state,
    /// divided by 12 μa: the quantity the finite-volume rows conserve, per face (n − 1
    /// values), in Pa·m²/s.
    pub fn face_fluxes(&self, speed: f64, x: &[f64]) -> Vec<f64> {
        let g = &self.grid;
        let air = &self.case.air;
        let kn = self.coef.kn();
        let sig = self.coef.sigma_per_spacing(speed);
        let floor = self.case.numerics.air_gap_floor / W_SCALE;
        let lay = self.layout;
        let gap = |i: usize| super::system::air_gap(x[lay.w(i)] + g.delta[i] / W_SCALE, floor).0;
        (0..g.n - 1)
            .map(|f| {
                let scale = air.ambient_pressure.powi(2) * W_SCALE.powi(3)
                    / g.face[f]
                    / (12.0 * air.viscosity);
                face_flux(
                    x[lay.p(f)],
                    x[lay.p(f + 1)],
                    gap(f),
                    gap(f + 1),
                    kn,
                    sig * g.face[f],
                )[0] * scale
            })
            .collect()
    }

    /// Air leaving the film through the sinks (side leakage, Darcy through-flow, and on a
    /// grooved roller the lands' lateral flow to the grooves), per node, divided by 12 μa
    /// like [`Model::face_fluxes`] (Pa·m²/s): entry flux − exit flux = the sum of these.
    pub fn sink_fluxes(&self, x: &[f64]) -> Vec<f64> {
        let lay = self.layout;
        let g = &self.grid;
        let air = &self.case.air;
        let kn = self.coef.kn();
        let floor = self.case.numerics.air_gap_floor / W_SCALE;
        let scale = air.ambient_pressure.powi(2) * W_SCALE.powi(3)
            / self.coef.dx_ref
            / (12.0 * air.viscosity);
        (0..g.n)
            .map(|i| {
                if i == 0 || i + 1 == g.n {
                    return 0.0;
                }
                let h = super::system::air_gap(x[lay.w(i)] + g.delta[i] / W_SCALE, floor).0;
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

/// Traction and clearance summary of one state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Traction {
    pub mu_ratio: f64,
    pub contact_force: f64,
    pub belt_wrap_force: f64,
    pub min_clearance: f64,
    pub mid_wrap_clearance: f64,
    pub exit_min_clearance: f64,
    pub contact_fraction: f64,
}

/// Mutable driver: continuation state, quiescent cache, tension rule.
pub struct Simulator {
    pub model: Model,
    pub rule: TensionRule,
    ws: NewtonWorkspace,
    /// Work arrays of the (smaller) quiescent system.
    ws_quiescent: NewtonWorkspace,
    /// Lowest tension the grid was sized for (N/m).
    t_min: f64,
    quiescent: Option<Quiescent>,
    /// Quiescent states at other tensions (and for earlier contact laws): warm starts.
    quiescent_cache: Vec<Quiescent>,
    /// Bumped when the quiescent state changes (contact law); an older one is a guess.
    contact_version: u64,
    quiescent_version: u64,
    /// Newton iterations of quiescent solves not yet charged to a speed point.
    quiescent_iterations: usize,
    /// Last converged coupled state: (speed, tension, scaled unknowns, μm).
    last: Option<Continuation>,
    /// The two before it (most recent first), for the polynomial predictor.
    history: Vec<Continuation>,
    /// Whether speed points carry their profiles (true unless told otherwise).
    keep_profiles: bool,
}

/// A converged coupled state, usable as a warm start (`Simulator::seed`).
#[derive(Debug, Clone)]
pub struct Continuation {
    pub speed: f64,
    pub tension: f64,
    /// Scaled unknowns (w/1 µm, p/Patm interleaved, and p_g/Patm with solved grooves:
    /// [`Model::layout`]).
    pub x: Vec<f64>,
    pub mu: f64,
    /// The quiescent displacement (m) the state was solved about. A warm start under a
    /// new quiescent state (another contact law) is shifted by the change in w_q, so
    /// Newton only corrects the coupled part u = w − w_q.
    pub quiescent: Option<Vec<f64>>,
    /// The tension field of an `entry-tension` solve (its warm start).
    pub field: Option<TensionField>,
}

/// Quiescent states kept as warm starts.
const QUIESCENT_CACHE: usize = 32;

impl Simulator {
    /// A simulator whose grid serves every tension the rule can produce.
    pub fn new(case: Case, rule: TensionRule) -> Result<Self, SolveError> {
        let t_min = match rule {
            TensionRule::Fixed(t) => t,
            TensionRule::ExitHeld(te) => rule
                .mid_wrap_tension(case.mu0, case.roller.wrap_angle)
                .min(te),
        };
        Self::with_min_tension(case, rule, t_min)
    }

    /// As `new`, with free spans sized for an explicit lowest tension (N/m).
    pub fn with_min_tension(case: Case, rule: TensionRule, t_min: f64) -> Result<Self, SolveError> {
        match rule {
            TensionRule::Fixed(t) | TensionRule::ExitHeld(t) if !(t.is_finite() && t > 0.0) => {
                return Err(SolveError::InvalidInput(format!(
                    "tension must be > 0 N/m, got {t}"
                )))
            }
            _ => {}
        }
        let model = Model::new(case, t_min)?;
        let (TensionRule::Fixed(t) | TensionRule::ExitHeld(t)) = rule;
        model.check_groove_sag(t.max(t_min))?;
        let n = model.grid.n;
        let (m, kl, ku) = model.coupled_shape();
        Ok(Self {
            model,
            rule,
            ws: NewtonWorkspace::new(m, kl, ku),
            ws_quiescent: NewtonWorkspace::new_symmetric(n, 2),
            t_min,
            quiescent: None,
            quiescent_cache: Vec::new(),
            contact_version: 0,
            quiescent_version: 0,
            quiescent_iterations: 0,
            last: None,
            history: Vec::new(),
            keep_profiles: true,
        })
    }

    /// Whether speed points carry their profiles (a fit needs only the traction).
    pub fn keep_profiles(&mut self, keep: bool) {
        self.keep_profiles = keep;
    }

    /// Forget the continuation state: the next solve starts from the quiescent state.
    pub fn reset(&mut self) {
        self.last = None;
        self.history.clear();
    }

    /// Factorisations of the coupled and quiescent systems so far, by kind (how often
    /// the structure-aware factorisation fell back to partial pivoting).
    pub fn factor_counts(&self) -> (FactorCounts, FactorCounts) {
        (self.ws.factor_counts(), self.ws_quiescent.factor_counts())
    }

    /// Use only the partially pivoted LU (benchmarks and tests of the fallback).
    pub fn force_pivoting(&mut self, on: bool) {
        self.ws.force_pivoting(on);
        self.ws_quiescent.force_pivoting(on);
    }

    /// Replace the contact law, keeping every converged state as a warm start (the grid
    /// does not depend on the contact law). Used by parameter searches.
    pub fn set_contact(&mut self, contact: impl Into<ContactLaw>) -> Result<(), SolveError> {
        let mut case = self.model.case.clone();
        case.contact = contact.into();
        self.set_case(case)
    }

    /// Replace the case (contact law, extensions, air, μ0, web width) keeping warm starts.
    /// When the grid would change (another roller, web bending or numerics) the
    /// simulator starts afresh on the new grid.
    pub fn set_case(&mut self, case: Case) -> Result<(), SolveError> {
        if !self.model.case.same_grid(&case) {
            let (rule, keep) = (self.rule, self.keep_profiles);
            *self = Self::with_min_tension(case, rule, self.t_min)?;
            self.keep_profiles = keep;
            return Ok(());
        }
        let same_q = self.model.case.same_quiescent(&case);
        self.model = self.model.with_case(case)?;
        if !same_q {
            self.contact_version += 1;
        }
        Ok(())
    }

    /// The last converged coupled state.
    pub fn state(&self) -> Option<&Continuation> {
        self.last.as_ref()
    }

    /// Start the next solve from `state` (e.g. the same operating point under a
    /// neighbouring contact law).
    pub fn seed(&mut self, state: Continuation) {
        self.history.clear();
        self.last = Some(state);
    }

    /// Quiescent state at tension T (at rest), cached; earlier states at the same (or the
    /// nearest) tension are the starting guess.
    pub fn quiescent(&mut self, tension: f64) -> Result<&Quiescent, SolveError> {
        self.quiescent_with_guess(tension, None)
    }

    /// As [`Simulator::quiescent`], with an explicit starting displacement (m) used when
    /// the state must be recomputed (e.g. a secant prediction across contact laws).
    pub fn quiescent_with_guess(
        &mut self,
        tension: f64,
        guess: Option<&[f64]>,
    ) -> Result<&Quiescent, SolveError> {
        self.quiescent_for(tension, 0.0, guess)
    }

    /// The reference state for tension T and belt-wrap reduction C = ρV² (`inertia`).
    fn quiescent_for(
        &mut self,
        tension: f64,
        centrifugal: f64,
        guess: Option<&[f64]>,
    ) -> Result<&Quiescent, SolveError> {
        let matches = |q: &Quiescent| {
            q.tension == tension && q.centrifugal == centrifugal && is_uniform(&q.field, tension)
        };
        let reuse = self.quiescent_version == self.contact_version
            && self.quiescent.as_ref().is_some_and(matches);
        if !reuse {
            if let Some(old) = self.quiescent.take() {
                if is_uniform(&old.field, old.tension) {
                    self.quiescent_cache.retain(|q| {
                        !(q.tension == old.tension && q.centrifugal == old.centrifugal)
                    });
                    self.quiescent_cache.push(old);
                    if self.quiescent_cache.len() > QUIESCENT_CACHE {
                        self.quiescent_cache.remove(0);
                    }
                }
            }
            // Without an explicit guess, the cached state nearest in tension.
            let guess = guess.or_else(|| {
                self.quiescent_cache
                    .iter()
                    .min_by(|a, b| {
                        let d = |q: &Quiescent| {
                            (q.tension - tension).abs() + (q.centrifugal - centrifugal).abs()
                        };
                        d(a).total_cmp(&d(b))
                    })
                    .map(|q| q.displacement.as_slice())
            });
            let q = match self.model.solve_quiescent_at(
                tension,
                centrifugal,
                guess,
                &mut self.ws_quiescent,
            ) {
                Ok(q) => q,
                Err(_) if guess.is_some() => self.model.solve_quiescent_at(
                    tension,
                    centrifugal,
                    None,
                    &mut self.ws_quiescent,
                )?,
                Err(e) => return Err(e),
            };
            self.quiescent_iterations += q.report.iterations;
            self.quiescent = Some(q);
            self.quiescent_version = self.contact_version;
        }
        Ok(self.quiescent.as_ref().expect("set above"))
    }

    /// Solve at `speed` with a prescribed midwrap tension (the fitting mode: Ta from the
    /// measured μd). Continues from the previous solution when there is one.
    pub fn solve_at_tension(&mut self, speed: f64, tension: f64) -> Result<SpeedPoint, SolveError> {
        check_speed(speed)?;
        if !(tension.is_finite() && tension > 0.0) {
            return Err(SolveError::InvalidInput(format!(
                "tension must be > 0 N/m, got {tension}"
            )));
        }
        let c = self.centrifugal(speed);
        self.quiescent_for(tension, c, None)?;
        let q = self.quiescent.take().expect("quiescent solved");
        let result = self.solve_with(&q, speed, None);
        self.quiescent = Some(q);
        result
    }

    /// Polynomial (Lagrange) prediction in log V through the last two or three states
    /// at the same tension; only interpolation or short extrapolation is trusted.
    fn predict(&self, speed: f64, tension: f64) -> Option<Vec<f64>> {
        let last = self.last.as_ref()?;
        let pts: Vec<&Continuation> = std::iter::once(last)
            .chain(self.history.iter())
            .take_while(|c| c.tension == tension && c.speed > 0.0)
            .collect();
        if pts.len() < 2 || speed <= 0.0 {
            return None;
        }
        let s: Vec<f64> = pts.iter().map(|c| c.speed.ln()).collect();
        let t = speed.ln();
        let step = (s[0] - s[1]).abs();
        if step < 1e-12 || (t - s[0]).abs() > 2.0 * step {
            return None;
        }
        let weights: Vec<f64> = (0..pts.len())
            .map(|k| {
                (0..pts.len())
                    .filter(|&m| m != k)
                    .map(|m| (t - s[m]) / (s[k] - s[m]))
                    .product()
            })
            .collect();
        let n = last.x.len();
        let mut x = vec![0.0; n];
        for (c, w) in pts.iter().zip(&weights) {
            for (xi, ci) in x.iter_mut().zip(&c.x) {
                *xi += w * ci;
            }
        }
        self.model.layout.admissible(&x).then_some(x)
    }

    /// Last resort for crushed contact: where asperities are pressed past their mean
    /// plane the air sees the smooth gap floor, and with the default 0.05 µm floor Newton
    /// can stall during continuation. Solve with a floor of `HOMOTOPY_FLOOR` first
    /// (continuation in speed from the quiescent state), then lower the floor to the
    /// model's value in steps at the target speed (halving a step that fails). The
    /// answer is that of the model's own floor; only the path differs.
    fn floor_homotopy(
        &mut self,
        q: &Quiescent,
        speed: f64,
    ) -> Result<(Vec<f64>, usize, usize, NewtonReport), SolveError> {
        let target = self.model.case.numerics.air_gap_floor;
        let start = HOMOTOPY_FLOOR.max(target);
        let with_floor = |m: &Model, f: f64| -> Result<Model, SolveError> {
            let mut case = m.case.clone();
            case.numerics.air_gap_floor = f;
            m.with_case(case)
        };
        let mut model = with_floor(&self.model, start)?;
        let mut x = model.quiescent_state(q);
        let (mut iterations, mut solves, mut rep) =
            model.continue_coupled(q, 0.0, &mut x, speed, &mut self.ws)?;
        let mut floor = start;
        let mut ratio: f64 = 0.5;
        while floor > target {
            let next = (floor * ratio).max(target);
            let trial_model = with_floor(&self.model, next)?;
            let mut trial = x.clone();
            let r = trial_model.solve_coupled(q, speed, &mut trial, &mut self.ws);
            iterations += r.iterations;
            solves += 1;
            if r.converged() {
                x = trial;
                floor = next;
                rep = r;
                model = trial_model;
                ratio = (ratio * ratio.sqrt()).max(0.25);
            } else {
                ratio = ratio.sqrt();
                if ratio > 0.99 {
                    return Err(SolveError::NotConverged {
                        stage: Stage::Coupled,
                        speed,
                        tension: q.tension,
                        status: r.status,
                        iterations,
                        residual_norm: r.residual_norm,
                        step_norm: r.step_norm,
                    });
                }
            }
        }
        drop(model);
        Ok((x, iterations, solves, rep))
    }

    /// The converged state at `speed` about `q` by the first strategy that converges (see
    /// [`Self::solve_with`]), adding the Newton iterations and coupled solves it took.
    fn converge(
        &mut self,
        q: &Quiescent,
        speed: f64,
        iterations: &mut usize,
        solves: &mut usize,
    ) -> Result<(Vec<f64>, NewtonReport), SolveError> {
        let mut outcome = None;
        // 1. Secant predictor along the current sweep.
        if let Some(mut x) = self.predict(speed, q.tension) {
            let rep = self.model.solve_coupled(q, speed, &mut x, &mut self.ws);
            *iterations += rep.iterations;
            *solves += 1;
            if rep.converged() {
                outcome = Some((x, rep));
            }
        }
        // 2. Continuation from the last converged state.
        if outcome.is_none() {
            if let Some(last) = self.last.as_ref() {
                let (v_from, mut x) = (last.speed, last.x.clone());
                if let Some(wq_old) = &last.quiescent {
                    for (i, (new, old)) in q.displacement.iter().zip(wq_old).enumerate() {
                        x[self.model.layout.w(i)] += (new - old) / W_SCALE;
                    }
                }
                match self
                    .model
                    .continue_coupled(q, v_from, &mut x, speed, &mut self.ws)
                {
                    Ok((it, s, rep)) => {
                        *iterations += it;
                        *solves += s;
                        outcome = Some((x, rep));
                    }
                    Err(SolveError::NotConverged { iterations: it, .. }) => *iterations += it,
                    Err(e) => return Err(e),
                }
            }
        }
        // 3. Continuation from the quiescent state (V = 0); 4. if that fails too, a
        // homotopy in the air-gap floor (see `floor_homotopy`).
        let found = match outcome {
            Some(o) => o,
            None => {
                let mut x = self.model.quiescent_state(q);
                match self
                    .model
                    .continue_coupled(q, 0.0, &mut x, speed, &mut self.ws)
                {
                    Ok((it, s, rep)) => {
                        *iterations += it;
                        *solves += s;
                        (x, rep)
                    }
                    Err(SolveError::NotConverged {
                        stage,
                        speed,
                        tension,
                        status,
                        iterations: it,
                        residual_norm,
                        step_norm,
                    }) => {
                        *iterations += it;
                        match self.floor_homotopy(q, speed) {
                            Ok((x, it, s, rep)) => {
                                *iterations += it;
                                *solves += s;
                                (x, rep)
                            }
                            Err(_) => {
                                return Err(SolveError::NotConverged {
                                    stage,
                                    speed,
                                    tension,
                                    status,
                                    iterations: *iterations,
                                    residual_norm,
                                    step_norm,
                                })
                            }
                        }
                    }
                    Err(e) => return Err(e),
                }
            }
        };
        Ok(found)
    }

    /// The coupled solve at `speed` about `q`: secant predictor, continuation from the
    /// last state, from the quiescent state, then the floor homotopy. `field` is kept in
    /// the continuation state (entry-tension warm starts).
    fn solve_with(
        &mut self,
        q: &Quiescent,
        speed: f64,
        field: Option<TensionField>,
    ) -> Result<SpeedPoint, SolveError> {
        let mut iterations = std::mem::take(&mut self.quiescent_iterations);
        let mut solves = 0;
        let (x, rep) = self.converge(q, speed, &mut iterations, &mut solves)?;
        let (profiles, tr) = if self.keep_profiles {
            self.model.evaluate(q, speed, &x)?
        } else {
            (Profiles::default(), self.model.traction(q, speed, &x)?)
        };
        let mu = self.model.case.friction_at(q.tension) * tr.mu_ratio;
        let state = Continuation {
            speed,
            tension: q.tension,
            x,
            mu,
            quiescent: Some(q.displacement.clone()),
            field,
        };
        // Keep two distinct speeds for the predictor.
        if let Some(prev) = self.last.take() {
            if prev.speed != speed {
                self.history.insert(0, prev);
                self.history.truncate(PREDICTOR_HISTORY);
            }
        }
        self.last = Some(state);
        Ok(SpeedPoint {
            speed,
            tension: q.tension,
            mu_ratio: tr.mu_ratio,
            mu,
            mu_tester: mu,
            min_clearance: tr.min_clearance,
            mid_wrap_clearance: tr.mid_wrap_clearance,
            exit_min_clearance: tr.exit_min_clearance,
            contact_fraction: tr.contact_fraction,
            contact_force: tr.contact_force,
            belt_wrap_force: tr.belt_wrap_force,
            newton_iterations: iterations,
            coupled_solves: solves,
            residual_norm: rep.residual_norm,
            profiles,
        })
    }

    /// Entry tension Ti (N/m) that the tester relation gives for exit tension Te and the
    /// friction μ at speed V: Te e^{−μθ}, or ρV² + (Te − ρV²) e^{−μθ} with `inertia`.
    pub fn entry_tension(&self, exit_tension: f64, mu: f64, speed: f64) -> f64 {
        let theta = self.model.case.roller.wrap_angle;
        let c = self.centrifugal(speed);
        c + (exit_tension - c) * (-mu * theta).exp()
    }

    /// ρV² (N/m) with the `inertia` extension, else 0.
    fn centrifugal(&self, speed: f64) -> f64 {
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

    /// `entry-tension`: the tension field T(x) = Te − ∫ₓ^L μ(T) Pc dx' (the local capstan
    /// law with air support, dT/dx = μ Pc), iterated with the coupled solution to a fixed
    /// point; the quiescent reference is solved under the same field. Starts from the
    /// last field at this exit tension, or from the classical capstan field
    /// T = Te e^{−μ0 (x_D − x)/R} of full contact.
    ///
    /// The fixed point T = G(T) (G: solve under T, integrate the friction of the contact
    /// pressure) contracts by about 0.5 per plain step, so it is accelerated by Anderson
    /// mixing of depth 2 (Walker & Ni 2011): the next field is G(Tₖ) − ΔG γ with γ the
    /// least-squares fit of the last two changes of the residual fₖ = G(Tₖ) − Tₖ. The
    /// convergence test is the plain one (max |fₖ| below `FIELD_TOLERANCE` · Te), so the
    /// answer is the same fixed point; a mixed field whose solve fails is replaced by the
    /// plain step G(Tₖ) and the history cleared.
    fn solve_tension_field(&mut self, speed: f64, te: f64) -> Result<SpeedPoint, SolveError> {
        let mut field = match self.last.as_ref() {
            Some(l) if l.tension == te => l.field.clone(),
            _ => None,
        }
        .unwrap_or_else(|| self.capstan_field(te));
        let mut iterations = 0;
        let mut solves = 0;
        let mut change = f64::INFINITY;
        let mut guess: Option<Vec<f64>> = self.quiescent.as_ref().map(|q| q.displacement.clone());
        let mut mix = Anderson::default();
        // The plain step from the last field that solved (the fallback of a failed mix).
        let mut plain: Option<TensionField> = None;
        for _ in 0..MAX_FIELD_ITERATIONS {
            let solved = self
                .model
                .solve_quiescent_field(
                    te,
                    field.clone(),
                    self.centrifugal(speed),
                    guess.as_deref(),
                    &mut self.ws_quiescent,
                )
                .and_then(|q| {
                    let pt = self.solve_with(&q, speed, Some(field.clone()))?;
                    Ok((q, pt))
                });
            let (q, mut pt) = match (solved, plain.take()) {
                (Ok(r), _) => r,
                (Err(_), Some(p)) => {
                    mix = Anderson::default();
                    field = p;
                    continue;
                }
                (Err(e), None) => return Err(e),
            };
            iterations += q.report.iterations;
            iterations += pt.newton_iterations;
            solves += pt.coupled_solves;
            guess = Some(q.displacement.clone());
            // The contact pressure of the state just solved (whether or not the speed
            // point carries its profiles).
            let pc = match self.last.as_ref() {
                Some(st) => self.model.contact_pressure(&st.x),
                None => unreachable!("a converged solve sets the continuation state"),
            };
            let next = self.field_from_contact(te, &pc);
            change = next
                .node
                .iter()
                .zip(&field.node)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
                / te;
            if change < FIELD_TOLERANCE {
                let theta = self.model.case.roller.wrap_angle;
                let ti = field.node[0];
                pt.mu_tester = (te / ti).ln() / theta;
                pt.mu = pt.mu_tester;
                pt.newton_iterations = iterations;
                pt.coupled_solves = solves;
                if let Some(l) = self.last.as_mut() {
                    l.mu = pt.mu;
                }
                return Ok(pt);
            }
            let mixed = mix.next(&field, &next);
            plain = Some(next);
            field = mixed;
        }
        Err(SolveError::TensionFixedPoint {
            speed,
            iterations: MAX_FIELD_ITERATIONS,
            change,
        })
    }

    /// The capstan field of full contact: T = Te e^{−μ0 (x_D − x)/R} on the wrap.
    fn capstan_field(&self, te: f64) -> TensionField {
        let g = &self.model.grid;
        let r = self.model.case.roller.radius;
        let mu = self.model.case.mu0;
        let at = |x: f64| te * (-mu * (g.x_exit - x.clamp(g.x_entry, g.x_exit)) / r).exp();
        TensionField {
            node: g.x.iter().map(|&x| at(x)).collect(),
            face: (0..g.n - 1)
                .map(|f| at(0.5 * (g.x[f] + g.x[f + 1])))
                .collect(),
        }
    }

    /// T from the exit end: the face tension is Te minus the friction μ(T)·Pc·vol of the
    /// nodes downstream of the face (φ·Pc on a grooved roller); a node's tension is the
    /// mean of its faces.
    fn field_from_contact(&self, te: f64, pc: &[f64]) -> TensionField {
        let g = &self.model.grid;
        let case = &self.model.case;
        let phi = self.model.land_fraction();
        let n = g.n;
        let mut face = vec![te; n - 1];
        let mut t = te;
        for f in (0..n - 1).rev() {
            let i = f + 1;
            t -= case.friction_at(t) * pc[i] * phi * g.volume[i];
            face[f] = t;
        }
        let mut node = vec![te; n];
        node[0] = face[0] - case.friction_at(face[0]) * pc[0] * phi * g.volume[0];
        for i in 1..n - 1 {
            node[i] = 0.5 * (face[i - 1] + face[i]);
        }
        node[n - 1] = te;
        TensionField { face, node }
    }

    /// Solve at `speed` under the simulator's tension rule (the predicting mode).
    pub fn solve(&mut self, speed: f64) -> Result<SpeedPoint, SolveError> {
        match self.rule {
            TensionRule::Fixed(t) if !self.model.case.extensions.entry_tension => {
                self.solve_at_tension(speed, t)
            }
            TensionRule::Fixed(te) | TensionRule::ExitHeld(te) => {
                self.solve_test_point(&TestPoint {
                    speed,
                    exit_tension: te,
                    measured_mu: None,
                })
            }
        }
    }

    /// Solve every speed in the given order, continuing from one to the next.
    /// A failed speed is recorded and the sweep goes on from the last good state.
    pub fn sweep(&mut self, speeds: &[f64]) -> Vec<Result<SpeedPoint, SolveError>> {
        speeds.iter().map(|&v| self.solve(v)).collect()
    }
}

/// Anderson mixing of depth 2 for the tension-field fixed point T = G(T), on the node and
/// face values together.
#[derive(Default)]
struct Anderson {
    /// (x, g) of earlier iterates, oldest first (at most 2).
    history: Vec<(Vec<f64>, Vec<f64>)>,
}

impl Anderson {
    fn flat(f: &TensionField) -> Vec<f64> {
        f.node.iter().chain(&f.face).copied().collect()
    }

    /// The next iterate from x = `field` and g = G(x) = `mapped`.
    fn next(&mut self, field: &TensionField, mapped: &TensionField) -> TensionField {
        let (x, g) = (Self::flat(field), Self::flat(mapped));
        let f: Vec<f64> = g.iter().zip(&x).map(|(g, x)| g - x).collect();
        // Differences of f and g to the earlier iterates (newest last).
        let mut df: Vec<Vec<f64>> = Vec::new();
        let mut dg: Vec<Vec<f64>> = Vec::new();
        for (xo, go) in &self.history {
            df.push(
                f.iter()
                    .zip(go.iter().zip(xo))
                    .map(|(f, (go, xo))| f - (go - xo))
                    .collect(),
            );
            dg.push(g.iter().zip(go).map(|(g, go)| g - go).collect());
        }
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(a, b)| a * b).sum::<f64>();
        // γ minimising |f − Σ γⱼ Δfⱼ|: the normal equations (1 × 1 or 2 × 2).
        let gamma: Vec<f64> = match df.len() {
            1 => {
                let a = dot(&df[0], &df[0]);
                if a > 0.0 {
                    vec![dot(&df[0], &f) / a]
                } else {
                    Vec::new()
                }
            }
            2 => {
                let (a, b, c) = (
                    dot(&df[0], &df[0]),
                    dot(&df[0], &df[1]),
                    dot(&df[1], &df[1]),
                );
                let det = a * c - b * b;
                if det > 1e-12 * a * c && det > 0.0 {
                    let (r0, r1) = (dot(&df[0], &f), dot(&df[1], &f));
                    vec![(c * r0 - b * r1) / det, (a * r1 - b * r0) / det]
                } else if c > 0.0 {
                    // Nearly parallel differences: the newest alone.
                    df.remove(0);
                    dg.remove(0);
                    vec![dot(&df[0], &f) / c]
                } else {
                    Vec::new()
                }
            }
            _ => Vec::new(),
        };
        let mut out = g.clone();
        for (gj, d) in gamma.iter().zip(&dg) {
            for (o, d) in out.iter_mut().zip(d) {
                *o -= gj * d;
            }
        }
        self.history.push((x, g));
        if self.history.len() > 2 {
            self.history.remove(0);
        }
        let n = field.node.len();
        TensionField {
            node: out[..n].to_vec(),
            face: out[n..].to_vec(),
        }
    }
}

fn is_uniform(f: &TensionField, t: f64) -> bool {
    f.face.iter().all(|&v| v == t)
}

fn check_speed(speed: f64) -> Result<(), SolveError> {
    if speed.is_finite() && speed >= 0.0 {
        Ok(())
    } else {
        Err(SolveError::InvalidInput(format!(
            "speed must be finite and >= 0 m/s, got {speed}"
        )))
    }
}

/// Speed (m/s) at which the mid-wrap clearance reaches α, by bisection in log V between
/// `lo` (in contact) and `hi` (lifted off), to relative width `rel_tol`.
pub fn lift_off_speed(
    sim: &mut Simulator,
    lo: f64,
    hi: f64,
    rel_tol: f64,
) -> Result<f64, SolveError> {
    let alpha = sim.model.case.contact.engagement_height();
    let (mut a, mut b) = (lo, hi);
    let fa = sim.solve(a)?.mid_wrap_clearance - alpha;
    let fb = sim.solve(b)?.mid_wrap_clearance - alpha;
    if fa > 0.0 || fb < 0.0 {
        return Err(SolveError::InvalidInput(format!(
            "lift-off not bracketed by [{lo}, {hi}] m/s"
        )));
    }
    while (b - a) > rel_tol * a {
        let m = (a * b).sqrt();
        if sim.solve(m)?.mid_wrap_clearance - alpha < 0.0 {
            a = m;
        } else {
            b = m;
        }
    }
    Ok((a * b).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::params::{
        Air, Extensions, Numerics, Parabolic, PhysicsOptions, Roller, Web,
    };

    #[test]
    fn floor_homotopy_lands_on_the_same_solution_as_continuation() {
        let case = Case {
            roller: Roller::try_new(0.0508, std::f64::consts::FRAC_PI_2).unwrap(),
            web: Web::try_new(10e-6, 4.83e9, 0.3, 0.0, 0.75).unwrap(),
            contact: Parabolic::try_new(3e-6, 10e6).unwrap().into(),
            mu0: 0.2,
            air: Air::STANDARD,
            numerics: Numerics::default(),
            options: PhysicsOptions::default(),
            extensions: Extensions::default(),
        };
        let mut sim = Simulator::new(case, TensionRule::Fixed(175.0)).unwrap();
        sim.model.newton.step_tolerance = 1e-10;
        let direct = sim.solve(0.75).unwrap();
        let q = sim.quiescent(175.0).unwrap().clone();
        let (x, ..) = sim.floor_homotopy(&q, 0.75).unwrap();
        let (_, tr) = sim.model.evaluate(&q, 0.75, &x).unwrap();
        assert!((tr.mid_wrap_clearance - direct.mid_wrap_clearance).abs() < 1e-12);
        assert!((tr.mu_ratio - direct.mu_ratio).abs() < 1e-9);
    }
}
