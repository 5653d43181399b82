//! The simulator: continuation in speed, warm starts and the quiescent cache.

use super::field::is_uniform;
use super::*;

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
    pub(super) fn solve_with(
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
