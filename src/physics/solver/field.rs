//! `entry-tension`: the tension field around the wrap iterated to a fixed point with
//! the contact pressure.

use super::*;

impl Simulator {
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
    pub(super) fn solve_tension_field(
        &mut self,
        speed: f64,
        te: f64,
    ) -> Result<SpeedPoint, SolveError> {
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

pub(super) fn is_uniform(f: &TensionField, t: f64) -> bool {
    f.face.iter().all(|&v| v == t)
}
