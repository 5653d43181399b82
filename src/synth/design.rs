//! Designed datasets for the diagnosis: a whole dataset folder (catalogs, low-speed
//! friction strips, one traction log per test point) written from a seed, an effect and
//! its strength, in the real file formats.
//!
//! Each web gets α ∈ [2.5, 5] µm, β ∈ [15, 35] kPa and μ0 ∈ [0.18, 0.28] from the seed;
//! its speeds are log-spaced over [0.12, 0.8] of the foil-bearing speed at which the
//! clearance equals α (where traction falls from near μ0 to a few hundredths). The true
//! μd of a point is the model's prediction under the tester's rule (exit tension held, Ta
//! and μ iterated to a fixed point), with the effect switched on; the lab's noise is added
//! to it: ±0.01 at 95 % (σ = 0.0051) per point, ramps at ±0.002 about the noisy value.
//!
//! Effects and their strength (the design that makes each visible in brackets):
//! - `none`: baseline physics;
//! - `friction-load`: strength = n, μ = μ0 (Ta/Tref)^(n−1), Tref the friction strips'
//!   mean tension [exit-tension set points 100, 175, 300 N/m];
//! - `air-temperature`: strength = span of ambient temperature (°C) about 25 °C, Sutherland
//!   air per point [temperatures spread over the span];
//! - `humidity` (outside the catalogue): strength = relative change of μ0 per 10 % RH
//!   about the strips' 40 % [RH spread over 20–80 %];
//! - `entry-tension`: strength = μ0 of every web (± 0.02) [high μ0, speeds 0.08–0.6 of
//!   the foil-bearing speed];
//! - `side-leakage`: strength = the narrowest slit width (m) logged [the points of a
//!   web cycle through slits of 1, 2 and 4 times it; the catalog gives the widest];
//! - `permeability`: strength = k (m²) of a 272 µm paper web [exit-tension set points
//!   200, 300, 600 N/m, speeds 0.08–0.6 of the foil-bearing speed at 300 N/m; above about
//!   10⁻¹⁶ m² the film is fully vented over these speeds and k is no longer determined];
//! - `contact-gt`: strength = σ (µm) of a Greenwood–Tripp law whose K carries the wrap
//!   load at the parabolic law's clearance [speeds 0.05–1.5 of the foil-bearing speed,
//!   exit-tension set points 100, 175, 300 N/m: the contact law's shape over load];
//! - `inertia`: strength = areal mass (kg/m²) of a 500 µm board with α ∈ [7, 9.5] µm
//!   [exit-tension set points 200, 300, 600 N/m (ρV²/T varies at one speed), speeds
//!   0.3–1.2 of the foil-bearing speed at 300 N/m, up to about 9 m/s].
//!
//! [`Design::affected_webs`] puts the effect in the first webs only (the others are
//! baseline webs; for side leakage, webs on the paper's 0.75 m slit): an effect in one web
//! of four is diluted by the unaffected webs' points in any pooled statistic.
//!
//! The extensions' truth is the tester's reading under the extended case
//! (`Simulator::solve_test_point`, exit tension held). The truth is solved with finer
//! numerics than any fit uses (`generating_numerics`: half the grid spacing, a quarter
//! of the grading tolerance, longer spans, a 100× tighter Newton tolerance).
//!
//! The summary gives the effect's size in units of the point noise: the RMS over the
//! design points of the change in μd that the effect causes, divided by σ.
//!
//! [`build_grooved_dataset`] is a design of another kind: one web on a smooth and on a
//! grooved roller, its truth solved with numerics other than the fit's, for the
//! prediction across rollers (fit on the smooth roller, predict the grooved one).

use std::path::Path;

use super::writers::write_file;
use super::{friction_log, traction_log_with, TractionHeader};
use crate::ingest::logs::RollerEntry;
use crate::paper;
use crate::physics::params::{DEFAULT_GRID_SPACING, DEFAULT_GRID_TOLERANCE};
use crate::physics::{
    reference::foil_bearing_speed, Air, Case, Extension, GreenwoodTripp, Grooves, Numerics,
    Parabolic, PhysicsOptions, Roller, Simulator, SolveError, TensionRule, TestPoint, Web,
};
use crate::rng::Rng;

/// The tester's noise on μd: ±0.01 at 95 %.
pub const MU_SIGMA: f64 = 0.01 / crate::stats::Z95;

/// A hidden effect.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Effect {
    None,
    FrictionLoad { n: f64 },
    AirTemperature { span_c: f64 },
    Humidity { per_10_pct: f64 },
    EntryTension { mu0: f64 },
    SideLeakage { width_m: f64 },
    Permeability { k_m2: f64 },
    ContactGt { sigma_um: f64 },
    Inertia { areal_mass: f64 },
}

impl Effect {
    /// From a name and a strength (see the module doc).
    pub fn parse(name: &str, strength: f64) -> Option<Effect> {
        Some(match name {
            "none" => Effect::None,
            "humidity" => Effect::Humidity {
                per_10_pct: strength,
            },
            other => Effect::of(other.parse().ok()?, strength),
        })
    }

    /// Every effect's name: the null, each catalogue extension, and the humidity drift.
    pub fn names() -> Vec<&'static str> {
        let mut v = vec!["none"];
        v.extend(Extension::ALL.map(Extension::id));
        v.push("humidity");
        v
    }

    /// A catalogue extension hidden at `strength` (in the unit of the module doc).
    pub fn of(e: Extension, strength: f64) -> Effect {
        match e {
            Extension::FrictionLoad => Effect::FrictionLoad { n: strength },
            Extension::AirTemperature => Effect::AirTemperature { span_c: strength },
            Extension::EntryTension => Effect::EntryTension { mu0: strength },
            Extension::SideLeakage => Effect::SideLeakage { width_m: strength },
            Extension::Permeability => Effect::Permeability { k_m2: strength },
            Extension::ContactGt => Effect::ContactGt { sigma_um: strength },
            Extension::Inertia => Effect::Inertia {
                areal_mass: strength,
            },
        }
    }

    /// The effect at `factor` times its strength, for the effects whose strength the web's
    /// generator reads (see [`Design::strength_factors`]); the others unchanged.
    pub fn scaled(self, factor: f64) -> Effect {
        match self {
            Effect::FrictionLoad { n } => Effect::FrictionLoad { n: n * factor },
            Effect::AirTemperature { span_c } => Effect::AirTemperature {
                span_c: span_c * factor,
            },
            Effect::Humidity { per_10_pct } => Effect::Humidity {
                per_10_pct: per_10_pct * factor,
            },
            Effect::Permeability { k_m2 } => Effect::Permeability {
                k_m2: k_m2 * factor,
            },
            Effect::ContactGt { sigma_um } => Effect::ContactGt {
                sigma_um: sigma_um * factor,
            },
            // The null; entry tension's μ0 is drawn per web, inertia's areal mass is the
            // material's and side leakage's strength is the slit widths.
            e @ (Effect::None
            | Effect::EntryTension { .. }
            | Effect::Inertia { .. }
            | Effect::SideLeakage { .. }) => e,
        }
    }

    /// The catalogue extension this effect switches on (None: the null and the humidity
    /// drift, which is outside the catalogue).
    pub fn extension(&self) -> Option<Extension> {
        Some(match self {
            Effect::None | Effect::Humidity { .. } => return None,
            Effect::FrictionLoad { .. } => Extension::FrictionLoad,
            Effect::AirTemperature { .. } => Extension::AirTemperature,
            Effect::EntryTension { .. } => Extension::EntryTension,
            Effect::SideLeakage { .. } => Extension::SideLeakage,
            Effect::Permeability { .. } => Extension::Permeability,
            Effect::ContactGt { .. } => Extension::ContactGt,
            Effect::Inertia { .. } => Extension::Inertia,
        })
    }
}

/// Shape of a designed dataset.
#[derive(Debug, Clone, PartialEq)]
pub struct Design {
    pub webs: usize,
    /// Test points of each web (cycled when shorter than `webs`).
    pub points: Vec<usize>,
    pub seed: u64,
    pub effect: Effect,
    /// Standard deviation of the noise added to each point's true μd (the tester's
    /// [`MU_SIGMA`]; 0 writes the noise-free truth, whose baseline misfit is the
    /// noncentrality of the most powerful test).
    pub noise: f64,
    /// Exit-tension set points cycled over each web's points (N/m; None: the effect's
    /// own design, see the module doc).
    pub exit_tensions: Option<Vec<f64>>,
    /// Further test points (a proposal of `webtraction design`), after the design's own.
    pub extra: Vec<PlannedPoint>,
    /// The first this many webs carry the effect, the others are baseline webs (None:
    /// every web). For `side-leakage` the others run on the paper's 0.75 m slit, where
    /// the side flow is negligible (still solved with it: the physics does not switch
    /// off); for the other effects their truth is the baseline.
    pub affected_webs: Option<usize>,
    /// Factors on the effect's strength, cycled over the webs that carry it (empty: the
    /// same strength at every web), so that a per-web parameter differs from web to web.
    /// Honoured where the web's generator reads the strength: permeability (k),
    /// contact-gt (σ), friction-load (n itself, not n − 1; the model's n is shared, so a
    /// spread is a misspecification), air temperature (span) and humidity; ignored by
    /// entry tension (its μ0 is drawn per web), inertia (the material's areal mass) and
    /// side leakage (the slit widths).
    pub strength_factors: Vec<f64>,
}

impl Design {
    /// A design with the tester's noise.
    pub fn new(webs: usize, points: Vec<usize>, seed: u64, effect: Effect) -> Self {
        Self {
            webs,
            points,
            seed,
            effect,
            noise: MU_SIGMA,
            exit_tensions: None,
            extra: Vec::new(),
            affected_webs: None,
            strength_factors: Vec::new(),
        }
    }

    /// Whether web `k` (0-based) carries the effect.
    pub fn carries(&self, k: usize) -> bool {
        self.affected_webs.is_none_or(|n| k < n)
    }

    /// The effect in web `k`'s truth: the design's, or none for a web that does not carry
    /// it (side leakage stays on, see [`Design::affected_webs`]).
    fn effect_of(&self, k: usize) -> Effect {
        let factor = match self.strength_factors.as_slice() {
            [] => 1.0,
            f => f[k % f.len()],
        };
        match self.effect {
            e @ Effect::SideLeakage { .. } => e,
            e if self.carries(k) => e.scaled(factor),
            _ => Effect::None,
        }
    }
}

/// One web's true parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct WebTruth {
    pub web_id: String,
    pub alpha: f64,
    pub beta: f64,
    pub mu0: f64,
    pub thickness: f64,
}

/// What was written.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignSummary {
    pub files: usize,
    pub webs: Vec<WebTruth>,
    /// RMS over the design points of the effect's change in μd, over σ.
    pub effect_rms_over_sigma: f64,
    /// Solves that failed while computing the truth (their points are not written).
    pub failed_points: usize,
}

const EXIT_TENSIONS: [f64; 3] = [100.0, 175.0, 300.0];
/// Exit-tension set points of the `inertia` and `permeability` designs (N/m).
const HIGH_TENSIONS: [f64; 3] = [200.0, 300.0, 600.0];
/// Tension whose foil-bearing speed scales the `inertia` and `permeability` speeds (N/m).
const HIGH_TENSION: f64 = 300.0;
/// Slit widths of the `side-leakage` design, in units of the narrowest.
const SLITS: [f64; 3] = [1.0, 2.0, 4.0];

/// The exit-tension set points a design cycles through (N/m; one when it holds one).
fn design_tensions(e: &Effect) -> &'static [f64] {
    match e {
        Effect::FrictionLoad { .. } | Effect::ContactGt { .. } => &EXIT_TENSIONS,
        Effect::Inertia { .. } | Effect::Permeability { .. } => &HIGH_TENSIONS,
        _ => &[paper::EXIT_TENSION_N_PER_M],
    }
}
const STRIP_LOW_SIDE: f64 = paper::STRIP_LOW_SIDE_N_PER_M;
const REFERENCE_RH: f64 = 40.0;

/// The numerics the designed data are generated with: finer than the fits' (half the
/// finest spacing, a quarter of the grading's accuracy target, spans half as long again,
/// Newton's step tolerance 100× tighter), so that a recovered effect is the physics
/// read back, not the fit's discretisation inverting itself.
fn generating_numerics() -> std::io::Result<Numerics> {
    Numerics::with_tolerance(
        0.5 * DEFAULT_GRID_SPACING,
        1.5,
        Numerics::default().air_gap_floor,
        0.25 * DEFAULT_GRID_TOLERANCE,
    )
    .map_err(|e| std::io::Error::other(e.to_string()))
}

/// A simulator of the generating numerics (see [`generating_numerics`]).
fn generator(case: Case, rule: TensionRule, min_tension: f64) -> Result<Simulator, SolveError> {
    let mut sim = Simulator::with_min_tension(case, rule, min_tension)?;
    sim.model.newton.step_tolerance *= 0.01;
    Ok(sim)
}

/// μ under the tester's rule at one point: Ta = Te (1 + e^{−μθ})/2 and
/// μ = μ0(Ta) Fc/Fb(Ta) iterated to a fixed point.
fn tester_mu(sim: &mut Simulator, speed: f64, te: f64, mu0: &dyn Fn(f64) -> f64) -> Option<f64> {
    tester_mu_or_error(sim, speed, te, mu0).ok()
}

/// [`tester_mu`] with the reason when there is none: the solver's error, or the tension
/// fixed point not reached in 60 iterations.
fn tester_mu_or_error(
    sim: &mut Simulator,
    speed: f64,
    te: f64,
    mu0: &dyn Fn(f64) -> f64,
) -> Result<f64, String> {
    let theta = sim.model.case.roller.wrap_angle;
    let mut mu = mu0(te);
    for _ in 0..60 {
        let ta = 0.5 * te * (1.0 + (-mu * theta).exp());
        let r = sim
            .solve_at_tension(speed, ta)
            .map_err(|e| e.to_string())?
            .mu_ratio;
        let next = mu0(ta) * r;
        if (next - mu).abs() < 1e-8 {
            return Ok(next);
        }
        mu = next;
    }
    Err(format!(
        "the tester's tension rule reached no fixed point at V = {speed} m/s in 60 iterations (last mu {mu})"
    ))
}

/// A test point to add to a designed dataset (a proposal of `webtraction design`), its
/// μd the hidden truth's like every other point's.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedPoint {
    pub web_id: String,
    pub speed: f64,
    pub exit_tension: f64,
    pub web_width_m: f64,
}

/// The webs' material: thicknesses cycled over the webs, density, Young's modulus and
/// the catalog's description.
struct Material {
    thicknesses: &'static [f64],
    density: f64,
    modulus: f64,
    description: &'static str,
}

fn material(e: &Effect) -> Material {
    match *e {
        Effect::Permeability { .. } => Material {
            thicknesses: &[272e-6],
            density: 700.0,
            modulus: 4e9,
            description: "designed paper web",
        },
        Effect::Inertia { areal_mass } => Material {
            thicknesses: &[500e-6],
            density: areal_mass / 500e-6,
            modulus: 4e9,
            description: "designed board",
        },
        _ => Material {
            thicknesses: &[98e-6, 150e-6, 182e-6, 122e-6, 250e-6],
            density: 1358.0,
            modulus: 4.83e9,
            description: "designed PET web",
        },
    }
}

/// Each web's truth from the seed, and the web catalog.
fn web_truths(d: &Design, root: &Rng, mat: &Material, width: f64) -> (Vec<WebTruth>, String) {
    let mut webs_csv = String::from(
        "web_id,description,thickness_um,width_m,density_kg_per_m3,youngs_modulus_Pa,poisson_ratio,permeability_m2\n",
    );
    let mut truths = Vec::new();
    let mut rng = root.fork(1);
    for k in 0..d.webs {
        let (ua, ub, um) = (rng.uniform(), rng.uniform(), rng.uniform());
        let t = WebTruth {
            web_id: format!("web{}", k + 1),
            alpha: match d.effect {
                Effect::Inertia { .. } => 7.0 + 2.5 * ua,
                _ => 2.5 + 2.5 * ua,
            } * 1e-6,
            beta: 15e3 + 20e3 * ub,
            mu0: match d.effect {
                Effect::EntryTension { mu0 } => mu0 - 0.02 + 0.04 * um,
                _ => 0.18 + 0.10 * um,
            },
            thickness: mat.thicknesses[k % mat.thicknesses.len()],
        };
        webs_csv.push_str(&format!(
            "{},{},{},{width},{},{},0.3,\n",
            t.web_id,
            mat.description,
            t.thickness * 1e6,
            mat.density,
            mat.modulus
        ));
        truths.push(t);
    }
    (truths, webs_csv)
}

fn io_err(e: impl std::fmt::Display) -> std::io::Error {
    std::io::Error::other(e.to_string())
}

/// One web's truth at any test point: the baseline case and, for the extensions that
/// change the case, the extended one (one simulator per slit width, made when first
/// needed).
struct WebGenerator {
    effect: Effect,
    base_case: Case,
    extended: Option<Case>,
    base_sim: Simulator,
    extended_sims: Vec<(f64, Simulator)>,
    te_min: f64,
    mu0: f64,
    /// Tension of the strips that measured μ0 (as the ingest reduces it).
    tref: f64,
}

impl WebGenerator {
    fn new(
        effect: Effect,
        t: &WebTruth,
        mat: &Material,
        width: f64,
        te_min: f64,
    ) -> std::io::Result<Self> {
        let theta = paper::WRAP_ANGLE_DEG.to_radians();
        let web =
            Web::try_new(t.thickness, mat.modulus, 0.3, mat.density, width).map_err(io_err)?;
        let roller = Roller::try_new(paper::ROLLER_RADIUS_M, theta).map_err(io_err)?;
        let base_case = Case {
            roller,
            web,
            contact: Parabolic {
                alpha: t.alpha,
                beta: t.beta,
            }
            .into(),
            mu0: t.mu0,
            air: Air::STANDARD,
            numerics: generating_numerics()?,
            options: PhysicsOptions::default(),
            extensions: Default::default(),
        };
        let extended = extended_case(&effect, &base_case, t)?;
        let base_sim = generator(
            base_case.clone(),
            TensionRule::ExitHeld(te_min),
            0.5 * te_min,
        )
        .map_err(io_err)?;
        Ok(Self {
            effect,
            base_case,
            extended,
            base_sim,
            extended_sims: Vec::new(),
            te_min,
            mu0: t.mu0,
            tref: 0.5 * STRIP_LOW_SIDE * (1.0 + (t.mu0 * theta).exp()),
        })
    }

    /// The simulator of the extended case on a slit of `width` (m).
    fn extended_sim(&mut self, width: f64) -> std::io::Result<Option<&mut Simulator>> {
        let Some(c) = &self.extended else {
            return Ok(None);
        };
        let k = match self.extended_sims.iter().position(|(w, _)| *w == width) {
            Some(k) => k,
            None => {
                let mut c = c.clone();
                c.web.width = width;
                let sim = generator(c, TensionRule::ExitHeld(self.te_min), 0.5 * self.te_min)
                    .map_err(io_err)?;
                self.extended_sims.push((width, sim));
                self.extended_sims.len() - 1
            }
        };
        Ok(Some(&mut self.extended_sims[k].1))
    }

    /// (baseline, truth) μd under the tester's rule at the header's point; the point's
    /// position `frac` ∈ [0, 1] in the design sets the covariates the effect varies
    /// (temperature, RH), written into the header. None where a solve failed.
    fn point(
        &mut self,
        header: &mut TractionHeader,
        frac: f64,
    ) -> std::io::Result<Option<(f64, f64)>> {
        let (speed, te, mu0) = (header.speed, header.exit_tension, self.mu0);
        let tref = self.tref;
        let mut effect_sim: Option<Simulator> = None;
        let mut mu0_fn: Box<dyn Fn(f64) -> f64> = Box::new(move |_| mu0);
        match self.effect {
            Effect::FrictionLoad { n: e } => {
                mu0_fn = Box::new(move |ta| mu0 * (ta / tref).powf(e - 1.0));
            }
            Effect::AirTemperature { span_c } => {
                header.temperature_c = 25.0 + span_c * (frac - 0.5);
                let air = Air::from_conditions(header.temperature_c, header.pressure_pa)
                    .map_err(io_err)?;
                let mut c = self.base_case.clone();
                c.air = air;
                effect_sim = Some(
                    generator(c, TensionRule::ExitHeld(self.te_min), 0.5 * self.te_min)
                        .map_err(io_err)?,
                );
            }
            Effect::Humidity { per_10_pct } => {
                header.rh_pct = 20.0 + 60.0 * frac;
                let f = 1.0 + per_10_pct * (header.rh_pct - REFERENCE_RH) / 10.0;
                mu0_fn = Box::new(move |_| mu0 * f);
            }
            _ => {}
        }
        let plain = tester_mu(&mut self.base_sim, speed, te, &|_| mu0);
        let truth = if let Some(s) = effect_sim.as_mut() {
            tester_mu(s, speed, te, &*mu0_fn)
        } else if let Some(s) = self.extended_sim(header.web_width_m)? {
            s.solve_test_point(&TestPoint {
                speed,
                exit_tension: te,
                measured_mu: None,
            })
            .ok()
            .map(|p| p.mu_tester)
        } else {
            tester_mu(&mut self.base_sim, speed, te, &*mu0_fn)
        };
        Ok(plain.zip(truth))
    }
}

/// The extended case whose tester reading is the truth (None: the effect changes μ0 or
/// the air per point, not the case).
fn extended_case(e: &Effect, base: &Case, t: &WebTruth) -> std::io::Result<Option<Case>> {
    use crate::physics::Extensions;
    let switched = |ext: Extensions| {
        let mut c = base.clone();
        c.extensions = ext;
        Some(c)
    };
    Ok(match *e {
        Effect::EntryTension { .. } => switched(Extensions {
            entry_tension: true,
            ..Default::default()
        }),
        Effect::SideLeakage { .. } => switched(Extensions {
            side_leakage: true,
            ..Default::default()
        }),
        Effect::Permeability { k_m2 } => switched(Extensions {
            permeability: Some(k_m2),
            ..Default::default()
        }),
        Effect::Inertia { .. } => switched(Extensions {
            inertia: true,
            ..Default::default()
        }),
        Effect::ContactGt { sigma_um } => {
            use crate::physics::params::{GT_CUTOFF, GT_F52_COEFFICIENT, GT_F52_EXPONENT};
            let law = Parabolic {
                alpha: t.alpha,
                beta: t.beta,
            };
            let load = paper::EXIT_TENSION_N_PER_M / paper::ROLLER_RADIUS_M;
            let h = law.clearance_at(load);
            let sigma = sigma_um * 1e-6;
            let x = (GT_CUTOFF - h / sigma).max(0.25);
            let k_scale = load / (GT_F52_COEFFICIENT * x.powf(GT_F52_EXPONENT));
            let mut c = base.clone();
            c.contact = GreenwoodTripp::try_new(k_scale, sigma)
                .map_err(io_err)?
                .into();
            Some(c)
        }
        _ => None,
    })
}

/// The speed range of a web's design points: fractions of the foil-bearing speed at
/// clearance α (m/s).
fn speed_range(e: &Effect, t: &WebTruth, te_min: f64) -> (f64, f64) {
    // Tension whose foil-bearing speed scales the design's speeds.
    let te_ref = match e {
        Effect::Inertia { .. } | Effect::Permeability { .. } => HIGH_TENSION,
        _ => te_min.max(paper::EXIT_TENSION_N_PER_M),
    };
    let (f_lo, f_hi) = match e {
        Effect::EntryTension { .. } | Effect::Permeability { .. } => (0.08, 0.6),
        Effect::ContactGt { .. } => (0.05, 1.5),
        Effect::Inertia { .. } => (0.3, 1.2),
        _ => (0.12, 0.8),
    };
    let v_fb = foil_bearing_speed(
        paper::ROLLER_RADIUS_M,
        Air::STANDARD.viscosity,
        t.alpha,
        150.0 * te_ref / paper::EXIT_TENSION_N_PER_M,
    );
    (v_fb * f_lo, v_fb * f_hi)
}

/// What the points written so far add up to.
#[derive(Default)]
struct Tally {
    sum_sq: f64,
    count: usize,
    failed: usize,
}

/// Write one point's traction log with the lab's noise (drawn whatever the noise, so a
/// noise-free design has the same ramps and covariates as the noisy one of its seed).
fn write_point(
    put: &mut dyn FnMut(String, &[u8]) -> std::io::Result<()>,
    rng: &mut Rng,
    header: &TractionHeader,
    solved: Option<(f64, f64)>,
    noise: f64,
    tally: &mut Tally,
) -> std::io::Result<()> {
    let Some((plain, truth)) = solved else {
        tally.failed += 1;
        return Ok(());
    };
    tally.sum_sq += (truth - plain).powi(2);
    tally.count += 1;
    let mu = (truth + noise * rng.normal()).max(0.0);
    let ramps: Vec<Option<f64>> = [-0.002, 0.0, 0.002]
        .iter()
        .map(|x| Some((mu + x).max(0.0)))
        .collect();
    let text = traction_log_with(rng, header, &ramps);
    put(
        format!("traction/{}/{}.csv", header.web_id, header.test_id),
        text.as_bytes(),
    )
}

/// Write a designed dataset under `dir`.
pub fn build_designed_dataset(dir: &Path, d: &Design) -> std::io::Result<DesignSummary> {
    let root = Rng::new(d.seed);
    let mut files = 0;
    let mut put = |rel: String, bytes: &[u8]| -> std::io::Result<()> {
        write_file(&dir.join(rel), bytes)?;
        files += 1;
        Ok(())
    };
    // Width of each point's slit, cycled over the points (the catalog gives the widest);
    // a web that does not carry the effect runs on the paper's slit.
    let slits: Vec<f64> = match d.effect {
        Effect::SideLeakage { width_m } => SLITS.iter().map(|k| k * width_m).collect(),
        _ => vec![paper::WEB_WIDTH_M],
    };
    let plain_slit = [paper::WEB_WIDTH_M];
    let slits_of = |k: usize| -> &[f64] {
        if d.carries(k) {
            &slits
        } else {
            &plain_slit
        }
    };
    let width = (0..d.webs)
        .flat_map(|k| slits_of(k).iter().copied())
        .fold(0.0, f64::max);
    let tensions: &[f64] = d
        .exit_tensions
        .as_deref()
        .unwrap_or_else(|| design_tensions(&d.effect));
    let mat = material(&d.effect);
    let (truths, webs_csv) = web_truths(d, &root, &mat, width);
    put("catalog/webs.csv".into(), webs_csv.as_bytes())?;
    put(
        "catalog/rollers.csv".into(),
        super::paper_rollers_csv().as_bytes(),
    )?;
    let mut tally = Tally::default();
    for (k, t) in truths.iter().enumerate() {
        // Low-speed friction: three strips about μ0 (at 40 % RH, 21.1 °C).
        for (st, off) in [-0.004, 0.0, 0.004].iter().enumerate() {
            let mut r = root.fork(3000 + 10 * k as u64 + st as u64);
            let text = friction_log(&mut r, &t.web_id, &format!("strip{}", st + 1), t.mu0 + off);
            put(
                format!("friction/{}/strip{}.csv", t.web_id, st + 1),
                text.as_bytes(),
            )?;
        }
        let te_min = tensions.iter().cloned().fold(f64::INFINITY, f64::min);
        // The simulators' free spans are sized for the lowest exit tension of any point
        // of the web, the planned ones included.
        let te_lowest = d
            .extra
            .iter()
            .filter(|p| p.web_id == t.web_id)
            .map(|p| p.exit_tension)
            .fold(te_min, f64::min);
        let mut gen = WebGenerator::new(d.effect_of(k), t, &mat, width, te_lowest)?;
        let (v_lo, v_hi) = speed_range(&d.effect, t, te_min);
        let mut prng = root.fork(4000 + k as u64);
        let n = d
            .points
            .get(k % d.points.len().max(1))
            .copied()
            .unwrap_or(8)
            .max(2);
        // Covariates of each point (exit tension, temperature, RH) from the design.
        let mut order: Vec<usize> = (0..n).collect();
        for j in (1..n).rev() {
            let m = ((prng.uniform() * (j + 1) as f64) as usize).min(j);
            order.swap(j, m);
        }
        for j in 0..n {
            let speed = v_lo * (v_hi / v_lo).powf(j as f64 / (n - 1) as f64);
            let frac = order[j] as f64 / (n - 1).max(1) as f64;
            let mut header = TractionHeader::paper(&t.web_id, "", speed);
            header.web_width_m = slits_of(k)[j % slits_of(k).len()];
            header.exit_tension = tensions[j % tensions.len()];
            header.date = format!("2026-02-{:02}T10:00:00", 1 + (j % 27));
            header.test_id = format!("{}-{:02}-v{speed:.3}", t.web_id, j + 1);
            let solved = gen.point(&mut header, frac)?;
            write_point(&mut put, &mut prng, &header, solved, d.noise, &mut tally)?;
        }
        // The planned points of this web, at the middle of the design's covariates.
        let mut xrng = root.fork(6000 + k as u64);
        for (j, p) in d.extra.iter().filter(|p| p.web_id == t.web_id).enumerate() {
            let mut header = TractionHeader::paper(&t.web_id, "", p.speed);
            header.web_width_m = p.web_width_m;
            header.exit_tension = p.exit_tension;
            header.date = format!("2026-03-{:02}T10:00:00", 1 + (j % 27));
            header.test_id = format!("{}-planned-{:02}-v{:.3}", t.web_id, j + 1, p.speed);
            let solved = gen.point(&mut header, 0.5)?;
            write_point(&mut put, &mut xrng, &header, solved, d.noise, &mut tally)?;
        }
    }
    Ok(DesignSummary {
        files,
        webs: truths,
        effect_rms_over_sigma: (tally.sum_sq / tally.count.max(1) as f64).sqrt() / MU_SIGMA,
        failed_points: tally.failed,
    })
}

/// Roller id of the grooved roller of [`build_grooved_dataset`] (the smooth one is the
/// paper's).
pub const GROOVED_ROLLER_ID: &str = "roller2";

/// Grooves of the grooved-roller design: pitch 8 mm, grooves 1 mm wide (lands of 7 mm)
/// and 0.3 mm deep. Narrower lands vent too well: with 2 mm pitch and 0.5 mm grooves the
/// truth keeps μ above μ0/2 beyond the tester's 20 m/s, with 5 mm / 1 mm it loses half
/// only near 9 m/s, slowly; with 8 mm / 1 mm an α = 4 µm, β = 25 kPa web loses half its
/// traction near 2.9 m/s against 0.45 m/s on the smooth roller (fit numerics, exit
/// tension 175 N/m): the grooves matter and the loss is still inside the scan.
pub fn design_grooves() -> Grooves {
    Grooves::try_new(8.0e-3, 1.0e-3, 0.3e-3).expect("valid grooves")
}

/// Numerics of the truth of [`build_grooved_dataset`]: a uniform 12.5 µm grid (the fit's
/// is graded from 25 µm) and a Newton step tolerance of 10⁻⁹ (the fit's is
/// `fit::FIT_STEP_TOLERANCE`, 5·10⁻⁵).
pub const TRUTH_GRID_SPACING_M: f64 = 12.5e-6;
pub const TRUTH_STEP_TOLERANCE: f64 = 1e-9;

/// What [`build_grooved_dataset`] wrote and the truth it hid.
#[derive(Debug, Clone, PartialEq)]
pub struct GroovedSummary {
    pub files: usize,
    pub web: WebTruth,
    /// True speeds at 50 % traction loss (μ = μ0/2, exit tension held) on the smooth and
    /// the grooved roller (m/s).
    pub smooth_loss_speed: f64,
    pub grooved_loss_speed: f64,
    /// Solves that failed while computing the truth (their points are not written).
    pub failed_points: usize,
}

/// Speed (m/s) where μ under the tester's rule falls to μ0/2: a log scan over
/// [0.02, 20] m/s (the tester's range), then bisection in log V to 0.1 %. Ok(None): μ
/// stays above μ0/2 up to 20 m/s; Err: a truth solve failed (the message says where).
fn truth_loss_speed(sim: &mut Simulator, te: f64, mu0: f64) -> Result<Option<f64>, String> {
    let half = 0.5 * mu0;
    let mut below = |v: f64| tester_mu_or_error(sim, v, te, &|_| mu0).map(|m| m < half);
    let grid: Vec<f64> = (0..41)
        .map(|k| 0.02 * 1000f64.powf(k as f64 / 40.0))
        .collect();
    let mut lo = grid[0];
    let mut hi = None;
    for &v in &grid {
        if below(v)? {
            hi = Some(v);
            break;
        }
        lo = v;
    }
    let Some(mut hi) = hi else {
        return Ok(None);
    };
    while hi / lo > 1.001 {
        let mid = (lo * hi).sqrt();
        if below(mid)? {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Ok(Some((lo * hi).sqrt()))
}

/// A dataset of one PET web tested on the paper's smooth roller and on a grooved roller
/// of the same radius ([`design_grooves`]): α ∈ [3, 5] µm, β ∈ [15, 35] kPa and μ0 ∈
/// [0.2, 0.3] from the seed, low-speed friction strips for μ0, and `points` traction
/// tests per roller log-spaced over [0.35, 2.5] × that roller's true loss speed. The
/// true μd is the grooved-roller model under the tester's rule (exit tension 175 N/m
/// held), solved with numerics other than the fit's ([`TRUTH_GRID_SPACING_M`],
/// [`TRUTH_STEP_TOLERANCE`]), plus the tester's noise [`MU_SIGMA`] per point and ramps
/// at ±0.002 about it. No roughness or compression files: the fit alone is tested.
pub fn build_grooved_dataset(
    dir: &Path,
    seed: u64,
    points: usize,
) -> std::io::Result<GroovedSummary> {
    let io = |e: String| std::io::Error::other(e);
    let root = Rng::new(seed);
    let mut files = 0;
    let mut put = |rel: String, bytes: &[u8]| -> std::io::Result<()> {
        write_file(&dir.join(rel), bytes)?;
        files += 1;
        Ok(())
    };
    let mut rng = root.fork(1);
    let (ua, ub, um) = (rng.uniform(), rng.uniform(), rng.uniform());
    let truth = WebTruth {
        web_id: "web1".into(),
        alpha: (3.0 + 2.0 * ua) * 1e-6,
        beta: 15e3 + 20e3 * ub,
        mu0: 0.20 + 0.10 * um,
        thickness: 98e-6,
    };
    let (modulus, density, width) = (4.83e9, 1358.0, paper::WEB_WIDTH_M);
    put(
        "catalog/webs.csv".into(),
        format!(
            "web_id,description,thickness_um,width_m,density_kg_per_m3,youngs_modulus_Pa,poisson_ratio\n{},designed PET web,{},{width},{density},{modulus},0.3\n",
            truth.web_id,
            truth.thickness * 1e6
        )
        .as_bytes(),
    )?;
    let smooth = super::paper_roller_entry();
    let mut grooved = smooth.clone();
    grooved.roller_id = GROOVED_ROLLER_ID.into();
    grooved.description = "grooved anodized aluminum roller".into();
    grooved.grooves = Some(design_grooves());
    put(
        "catalog/rollers.csv".into(),
        super::rollers_csv(&[smooth.clone(), grooved.clone()]).as_bytes(),
    )?;
    for (st, off) in [-0.004, 0.0, 0.004].iter().enumerate() {
        let mut r = root.fork(3000 + st as u64);
        let text = friction_log(
            &mut r,
            &truth.web_id,
            &format!("strip{}", st + 1),
            truth.mu0 + off,
        );
        put(
            format!("friction/{}/strip{}.csv", truth.web_id, st + 1),
            text.as_bytes(),
        )?;
    }
    let te = paper::EXIT_TENSION_N_PER_M;
    let web = Web::try_new(truth.thickness, modulus, 0.3, density, width)
        .map_err(|e| io(e.to_string()))?;
    let numerics = Numerics::with_tolerance(TRUTH_GRID_SPACING_M, 1.0, 0.05e-6, 0.0)
        .map_err(|e| io(e.to_string()))?
        .uniform();
    let mut loss = [0.0; 2];
    let mut failed = 0;
    let mut prng = root.fork(4000);
    for (k, entry) in [&smooth, &grooved].into_iter().enumerate() {
        let mut sim = grooved_truth(entry, &truth, web, numerics)?;
        let v50 = truth_loss_speed(&mut sim, te, truth.mu0)
            .map_err(|e| {
                io(format!(
                    "a truth solve failed on {} while looking for the 50 % loss speed: {e}",
                    entry.roller_id
                ))
            })?
            .ok_or_else(|| {
                io(format!(
                    "the truth keeps mu above mu0/2 up to 20 m/s on {}: no 50 % loss speed in the tester's range",
                    entry.roller_id
                ))
            })?;
        loss[k] = v50;
        let n = points.max(2);
        for j in 0..n {
            let speed = (v50 * 0.35 * (2.5f64 / 0.35).powf(j as f64 / (n - 1) as f64)).min(19.0);
            let Some(mu) = tester_mu(&mut sim, speed, te, &|_| truth.mu0) else {
                failed += 1;
                continue;
            };
            let mut header = TractionHeader::paper(&truth.web_id, "", speed);
            header.roller_id = entry.roller_id.clone();
            header.date = format!("2026-03-{:02}T10:00:00", 1 + j % 27);
            header.test_id = format!(
                "{}-{}-{:02}-v{speed:.3}",
                truth.web_id,
                entry.roller_id,
                j + 1
            );
            let mu = (mu + MU_SIGMA * prng.normal()).max(0.0);
            let ramps: Vec<Option<f64>> = [-0.002, 0.0, 0.002]
                .iter()
                .map(|x| Some((mu + x).max(0.0)))
                .collect();
            let text = traction_log_with(&mut prng, &header, &ramps);
            put(
                format!("traction/{}/{}.csv", truth.web_id, header.test_id),
                text.as_bytes(),
            )?;
        }
    }
    Ok(GroovedSummary {
        files,
        web: truth,
        smooth_loss_speed: loss[0],
        grooved_loss_speed: loss[1],
        failed_points: failed,
    })
}

/// The grooved-roller design's truth on one roller: the tester's rule (exit tension
/// held) with the truth's own numerics and Newton tolerance.
fn grooved_truth(
    entry: &RollerEntry,
    truth: &WebTruth,
    web: Web,
    numerics: Numerics,
) -> std::io::Result<Simulator> {
    let io = |e: String| std::io::Error::other(e);
    let te = paper::EXIT_TENSION_N_PER_M;
    let mut roller = Roller::try_new(entry.radius_m, paper::WRAP_ANGLE_DEG.to_radians())
        .map_err(|e| io(e.to_string()))?;
    if let Some(g) = entry.grooves {
        roller = roller.with_grooves(g);
    }
    let case = Case {
        roller,
        web,
        contact: Parabolic {
            alpha: truth.alpha,
            beta: truth.beta,
        }
        .into(),
        mu0: truth.mu0,
        air: Air::STANDARD,
        numerics,
        options: PhysicsOptions::default(),
        extensions: Default::default(),
    };
    let mut sim = Simulator::with_min_tension(case, TensionRule::ExitHeld(te), 0.5 * te)
        .map_err(|e| io(e.to_string()))?;
    sim.model.newton.step_tolerance = TRUTH_STEP_TOLERANCE;
    Ok(sim)
}

/// The planned points of a CSV with the columns `web_id`, `speed_setpoint_m_per_s`,
/// `exit_tension_setpoint_N_per_m` and `web_width_m` (others ignored): the file
/// `webtraction design` writes; the names it wrote before, `speed_m_per_s` and
/// `exit_tension_n_per_m`, are read too. An error names the file, line and field.
pub fn read_planned_points(path: &Path) -> Result<Vec<PlannedPoint>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .ok_or_else(|| format!("{}: empty file", path.display()))?
        .split(',')
        .map(str::trim)
        .collect();
    let col = |names: &[&str]| {
        names
            .iter()
            .find_map(|name| header.iter().position(|h| h == name))
            .ok_or_else(|| format!("{}:1: no column {}", path.display(), names[0]))
    };
    const SPEED: &str = "speed_setpoint_m_per_s";
    const TENSION: &str = "exit_tension_setpoint_N_per_m";
    let (iw, is, it, iwd) = (
        col(&["web_id"])?,
        col(&[SPEED, "speed_m_per_s"])?,
        col(&[TENSION, "exit_tension_n_per_m"])?,
        col(&["web_width_m"])?,
    );
    let mut out = Vec::new();
    for (k, line) in lines.enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        let num = |i: usize, name: &str| -> Result<f64, String> {
            cells
                .get(i)
                .and_then(|c| c.parse::<f64>().ok())
                .filter(|v| v.is_finite() && *v > 0.0)
                .ok_or_else(|| {
                    format!(
                        "{}:{}: field {name}: expected a positive number",
                        path.display(),
                        k + 2
                    )
                })
        };
        out.push(PlannedPoint {
            web_id: cells
                .get(iw)
                .filter(|c| !c.is_empty())
                .ok_or_else(|| format!("{}:{}: field web_id: empty", path.display(), k + 2))?
                .to_string(),
            speed: num(is, header[is])?,
            exit_tension: num(it, header[it])?,
            web_width_m: num(iwd, "web_width_m")?,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(name: &str, text: &str) -> Result<Vec<PlannedPoint>, String> {
        let path =
            std::env::temp_dir().join(format!("webtraction-{}-{name}.csv", std::process::id()));
        std::fs::write(&path, text).unwrap();
        let out = read_planned_points(&path);
        std::fs::remove_file(&path).unwrap();
        out
    }

    /// The proposal's CSV is read under the set-point names `design` writes and under the
    /// names it wrote before; a bad cell names its line and field.
    #[test]
    fn planned_points_are_read_under_either_name() {
        let new = "order,web_id,speed_setpoint_m_per_s,exit_tension_setpoint_N_per_m,web_width_m\n1,w1,0.13,87.5,0.75\n";
        let old = "web_id,exit_tension_n_per_m,speed_m_per_s,web_width_m\nw1,87.5,0.13,0.75\n";
        for text in [new, old] {
            let p = read("either", text).unwrap();
            assert_eq!(p.len(), 1);
            assert_eq!(
                (
                    p[0].web_id.as_str(),
                    p[0].speed,
                    p[0].exit_tension,
                    p[0].web_width_m
                ),
                ("w1", 0.13, 87.5, 0.75)
            );
        }
        let bad = "web_id,speed_setpoint_m_per_s,exit_tension_setpoint_N_per_m,web_width_m\nw1,0.13,-3,0.75\n";
        let e = read("bad", bad).unwrap_err();
        assert!(
            e.ends_with(":2: field exit_tension_setpoint_N_per_m: expected a positive number"),
            "{e}"
        );
        let e = read("none", "web_id,speed_m_per_s,web_width_m\n").unwrap_err();
        assert!(
            e.ends_with(":1: no column exit_tension_setpoint_N_per_m"),
            "{e}"
        );
    }
}
