//! Power study of the diagnosis: the rate at which the rule names a cause on null data
//! (its level) and the rate at which it names each hidden effect, beside the power of the
//! most powerful test of that very effect against the baseline (Neyman–Pearson: the truth
//! known, one-sided at the same level). That limit is computed per seed from the
//! noise-free dataset: its baseline χ² (α, β refitted, in units of each point's standard
//! error) is the noncentrality λ, and the limit's power is Φ(√λ − z₀.₉₅). The rule pays
//! for not knowing the alternative (seven candidates, Westfall–Young) and for telling it
//! from its rivals, so its rate is below that limit; the ratio says how far.
//!
//! Run: `cargo run --release --example power -- [--seeds 6] [--null-seeds 40]
//! [--effects none,friction-load,...] [--design 4x12/1]`. Prints a markdown table
//! (docs/power.md); stderr names, per design, the seeds whose verdict was not the
//! required one.
//!
//! One dataset: `--seed 7002 --design 4x12 --effects side-leakage --detail` runs that seed
//! of that design only and prints, to stderr, the dataset row's evidence and every
//! candidate's statistics at the dataset scope (the parts of the decision rule);
//! `--noise-free` diagnoses the noise-free truth of the seed in place of the noisy dataset.
//! `--rival` also diagnoses the noise-free truth with every candidate and prints, per seed,
//! λ between the truth and its nearest rival (the part of the effect that the rival cannot
//! take up) and the power of the most powerful test between the two: naming the cause
//! needs that test too, so the smaller of the two powers bounds the rate. With `--rival`
//! the table's "rival limit" is the mean over the seeds of that smaller power. For the
//! candidates with a parameter per web the "per-web limit" is the power of the test that
//! knows each web's direction but not its strength (see [`per_web_limit`]).
//!
//! `--first-step W,...` also simulates, per seed, the decision's first step on the
//! noise-free truth (`diagnose::detection_power`: the truth's baseline residuals plus
//! noise, in the linear model the statistics are built on, 2000 draws; the adjusted p of
//! the truth's candidate below 0.05) for each sum weight W of the per-web families'
//! combination (the rule's is 0.5), and places the seed's noisy marginal p among the
//! simulated ones (its mid-rank), beside the p the seed's own noise gives in the truth's
//! frames: where the two agree, the rule on that dataset is the linear model, and the
//! mid-ranks' mean is ½ where the noise is as the model says. `--first-seed S` runs the
//! seeds S, S + 1, … in place of 7001, ….
//!
//! `--naming D` (with or without `--first-step`) simulates the naming stage too, D draws
//! per seed (`diagnose::evidence::naming_power`): in the same linear model, the first
//! step, rule 3's fit check to first order, rule 4's choice and the separation test from
//! every rival, as the rule runs it. Per seed it prints the fraction of draws that name
//! the cause and, of the draws where the cause is chosen, the fraction separated from
//! each rival (with `--rival`, beside the most powerful test's power against the nearest
//! one); the mean over seeds is the rate the rule would have were the data the linear
//! model, held-out guards aside. Beside it, on the same draws, the oracle that knows the
//! truth (every most powerful test, against the baseline and each rival's nearest point,
//! rejecting at 0.05) and the smallest of those tests' powers, which bounds any rule that
//! must reject each rival; and, of the draws where rule 4 chose another candidate, those
//! where the cause would still have separated from every rival.

use rayon::prelude::*;
use statrs::distribution::{ChiSquared, ContinuousCDF};
use webtraction::diagnose::evidence::{phi, z_quantile, FirstStep, NamingStep};
use webtraction::diagnose::{self, DiagnoseConfig};
use webtraction::fit::study::StudyConfig;
use webtraction::measure::Measurements;
use webtraction::pipeline::ingest::measure;
use webtraction::synth::design::{build_designed_dataset, Design, DesignSummary, Effect};

/// (effect, strength, webs, points per web, webs that carry the effect: 0 = all, factors
/// on the strength cycled over the webs: empty = the same at every web). The seeds differ
/// from the integration tests' (these use 7001…, the tests 11…91); the `4x12/1` designs
/// put the effect in one web of four, the `~` designs give each web its own strength
/// (contact-gt σ 1.5, 2.5 and 3.5 µm; permeability k 0.5, 1 and 2 × 10⁻¹⁷ m²).
type Row = (&'static str, f64, usize, usize, usize, &'static [f64]);
const SPREAD_GT: &[f64] = &[0.6, 1.0, 1.4];
const SPREAD_K: &[f64] = &[0.5, 1.0, 2.0];
const EFFECTS: [Row; 15] = [
    ("none", 0.0, 3, 8, 0, &[]),
    ("none", 0.0, 4, 12, 0, &[]),
    ("friction-load", 0.85, 3, 9, 0, &[]),
    ("humidity", 0.04, 3, 8, 0, &[]),
    ("air-temperature", 60.0, 4, 12, 0, &[]),
    ("entry-tension", 0.45, 3, 8, 0, &[]),
    ("side-leakage", 0.025, 3, 8, 0, &[]),
    ("side-leakage", 0.02, 4, 12, 0, &[]),
    ("side-leakage", 0.02, 4, 12, 1, &[]),
    ("permeability", 1e-17, 3, 9, 0, &[]),
    ("permeability", 1e-17, 3, 9, 0, SPREAD_K),
    ("permeability", 1e-17, 4, 12, 1, &[]),
    ("contact-gt", 2.5, 3, 10, 0, &[]),
    ("contact-gt", 2.5, 3, 10, 0, SPREAD_GT),
    ("inertia", 4.0, 4, 12, 0, &[]),
];

/// A strength as the tables print it (1e-17, not seventeen decimals).
fn strength_text(s: f64) -> String {
    if s != 0.0 && s.abs() < 1e-3 {
        format!("{s:e}")
    } else {
        format!("{s}")
    }
}

/// A design's label: `WxP`, or `WxP/A` when only A webs carry the effect; `~` after it
/// when the strength differs by web.
fn label(webs: usize, points: usize, affected: usize, spread: &[f64]) -> String {
    let tilde = if spread.is_empty() { "" } else { "~" };
    if affected == 0 {
        format!("{webs}x{points}{tilde}")
    } else {
        format!("{webs}x{points}/{affected}{tilde}")
    }
}

/// Found: the cause (and parameter) the test of that effect requires.
fn found(effect: &str, strength: f64, d: &diagnose::Diagnosis) -> bool {
    let r = &d.rows[0];
    let estimate = r.parameters.first().map(|p| p.value);
    match effect {
        "none" => r.cause == "none",
        "friction-load" => {
            r.cause == "friction-load" && estimate.is_some_and(|n| (n - strength).abs() <= 0.1)
        }
        "humidity" => {
            r.cause == "unexplained" && r.covariate.as_deref() == Some("relative_humidity")
        }
        other => r.cause == other,
    }
}

/// The noncentrality between the truth and its nearest rival, on the noise-free dataset
/// `d` (diagnosed with every candidate): for each candidate other than the effect's own
/// (free-mu0 included), the part of the baseline's misfit λ that it cannot take up: the
/// smaller of its full fit's χ² (where fitted) and λ − its first-order Δχ² (the noise
/// scale is 1 on noise-free data), so the rival's limit errs low, not high. The smallest
/// over the rivals, and that rival. The most powerful test of the truth against that
/// rival has power Φ(√λ_rival − z).
fn nearest_rival(effect: &str, d: &diagnose::Diagnosis) -> Option<(f64, String)> {
    let lambda = d.baseline_chi2();
    d.candidates
        .iter()
        .filter(|c| c.scope == "dataset" && c.candidate != effect)
        .map(|c| {
            let first_order = (lambda - c.statistic.max(c.statistic_max.unwrap_or(0.0))).max(0.0);
            let full = c.fit.map_or(f64::INFINITY, |f| f.chi2);
            (first_order.min(full), c.candidate.to_string())
        })
        .min_by(|a, b| a.0.total_cmp(&b.0))
}

/// The dataset row and the dataset scope's candidate rows, one line each.
fn print_detail(label: &str, d: &diagnose::Diagnosis) {
    let r = &d.rows[0];
    eprintln!(
        "[{label}] cause {} {:?} | baseline χ² {:.1} over {} points\n  {}",
        r.cause,
        r.confounded_with,
        d.baseline_chi2(),
        d.points,
        r.evidence
    );
    let o = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.4}"));
    for c in d.candidates.iter().filter(|c| c.scope == r.scope) {
        let (chi2, dof) = (c.fit.map(|f| f.chi2), c.fit.map(|f| f.dof));
        let params: Vec<String> = c
            .parameters
            .iter()
            .map(|p| {
                format!(
                    "{}={:.4e}{}",
                    p.name,
                    p.value,
                    if p.determined() { "" } else { "?" }
                )
            })
            .collect();
        eprintln!(
            "  {:<16} testable {} λmax {} S {:.2} Smax {} p {} p_adj {} gain% {} ΔAICc {} fit_p {} (χ² {} on {}) named {} sep_p {} {}",
            c.candidate,
            c.testable,
            o(c.lambda_max),
            c.statistic,
            o(c.statistic_max),
            o(c.p_value),
            o(c.p_adjusted),
            o(c.gain_pct),
            o(c.delta_aicc),
            o(c.fit.map(|f| f.p)),
            o(chi2),
            dof.map_or("-".to_string(), |v| v.to_string()),
            c.named,
            o(c.separation_p),
            params.join(" ")
        );
    }
    if std::env::args().any(|a| a == "--residuals") {
        for p in &d.residuals {
            let z = p.mu_extension.map(|m| (p.mu_d - m) / p.se);
            eprintln!(
                "    {} {} v {:.3} Te {:.0} T {:?} width {:.4} μd {:.5} ext {:?} (μd − ext)/se {}",
                p.web_id,
                p.test_id,
                p.speed,
                p.at.exit_tension,
                p.at.temperature_c,
                p.at.web_width_m,
                p.mu_d,
                p.mu_extension,
                o(z)
            );
        }
    }
    for w in d.rows.iter().skip(1) {
        eprintln!("  web {}: {} {:?}", w.scope, w.cause, w.confounded_with);
    }
}

/// `--first-step` on one seed: the simulation with the families as built and with their
/// ladders alone, and the mid-ranks of the noisy p and of the seed's noise in the truth's
/// frames.
type FirstStepOfSeed = (FirstStep, FirstStep, (f64, Option<f64>));

struct Trial {
    found: bool,
    /// Any catalogue cause named at the dataset scope (the level's event).
    named: bool,
    cause: String,
    /// Why the verdict is what it is, for a miss: [`why`].
    why: String,
    summary: DesignSummary,
    lambda: f64,
    /// `--rival`: λ between the truth and its nearest rival, and that rival.
    rival: Option<(f64, String)>,
    /// Candidates the rule tested at the dataset scope (the family of its correction).
    tested: usize,
    /// The noise-free truth's baseline χ² of each web (λ_w; they sum to `lambda`).
    lambda_webs: Vec<f64>,
    /// `--first-step`: the first step simulated on this truth (the families as built, and
    /// their ladders alone), and where this seed's noisy marginal p lies among the built
    /// families' draws.
    first_step: Option<FirstStepOfSeed>,
    /// `--naming`: the naming stage simulated on this truth, with each family's id.
    naming: Option<(NamingStep, Vec<String>)>,
    /// The truth's own parameter at every scope whose candidate row reports it: (its
    /// interval's kind, whether the interval covers the true value).
    coverage: Vec<(&'static str, bool)>,
}

/// Per scope of `d` whose row of the truth's candidate reports the candidate's own
/// parameter (friction-load's shared n at the dataset scope, one interval per dataset;
/// permeability's k and contact-gt's σ at each web that carries the effect): the
/// interval's kind and whether it covers the true value (an open end reaches the allowed
/// range's bound).
fn coverage(s: Spec, d: &diagnose::Diagnosis) -> Vec<(&'static str, bool)> {
    let (name, unit) = match s.effect {
        "friction-load" => ("n", 1.0),
        "permeability" => ("k", 1.0),
        "contact-gt" => ("sigma", 1e-6),
        _ => return Vec::new(),
    };
    let truth = design(s, 0);
    d.candidates
        .iter()
        .filter(|c| c.candidate == s.effect)
        .filter(|c| s.effect != "friction-load" || c.scope == "dataset")
        .filter_map(|c| {
            let p = c.parameters.iter().find(|p| p.name == name)?;
            let factor = if s.effect == "friction-load" {
                1.0
            } else {
                let k: usize = c.scope.strip_prefix("web")?.parse::<usize>().ok()? - 1;
                if !truth.carries(k) {
                    return None;
                }
                match s.spread {
                    [] => 1.0,
                    f => f[k % f.len()],
                }
            };
            let v = s.strength * unit * factor;
            let covered = p.ci95_low.is_none_or(|l| l <= v) && p.ci95_high.is_none_or(|h| v <= h);
            Some((p.interval.as_str(), covered))
        })
        .collect()
}

/// One study design: the effect, its strength and the layout.
#[derive(Clone, Copy)]
struct Spec<'a> {
    effect: &'a str,
    strength: f64,
    webs: usize,
    points: usize,
    affected: usize,
    spread: &'a [f64],
}

fn design(s: Spec, seed: u64) -> Design {
    let e = Effect::parse(s.effect, s.strength).expect("known effect");
    let mut d = Design::new(s.webs, vec![s.points], seed, e);
    d.affected_webs = (s.affected > 0).then_some(s.affected);
    d.strength_factors = s.spread.to_vec();
    d
}

/// The designed dataset, written to a temporary folder, measured, and the folder removed.
fn measure_design(d: &Design, tag: &str) -> (Measurements, DesignSummary) {
    let dir = std::env::temp_dir().join(format!("webtraction-power-{}-{tag}", std::process::id()));
    let s = build_designed_dataset(&dir, d).expect("dataset");
    let m = measure(&dir, &Default::default()).expect("measure");
    let _ = std::fs::remove_dir_all(&dir);
    (m, s)
}

fn run_diagnosis(m: &Measurements, cfg: &DiagnoseConfig) -> diagnose::Diagnosis {
    diagnose::run(m, &StudyConfig::default(), cfg).expect("diagnosis")
}

/// Draws of `--first-step`'s simulation per seed.
const FIRST_STEP_DRAWS: usize = 2000;

/// What `--detail` and `--noise-free` ask to print.
#[derive(Clone, Copy)]
struct Show {
    detail: bool,
    noise_free: bool,
    rival: bool,
    /// `--first-step W,...`: the sum weights of the per-web combination to simulate.
    first_step: Option<&'static [f64]>,
    /// `--naming D`: draws of the naming stage's simulation per seed (0: none).
    naming: usize,
}

fn trial(s: Spec, seed: u64, show: Show) -> Trial {
    let (effect, strength) = (s.effect, s.strength);
    let tag = format!(
        "{effect}-{}-{}-{seed}",
        strength_text(strength),
        label(s.webs, s.points, s.affected, s.spread)
            .replace('/', "of")
            .replace('~', "-spread")
    );
    let mut truth = design(s, seed);
    truth.noise = 0.0;
    // The limit needs only the baseline's misfit of the truth: no candidates.
    let baseline_only = DiagnoseConfig {
        candidates: Vec::new(),
        ..DiagnoseConfig::default()
    };
    // `--rival`: the truth diagnosed with every candidate, for the nearest rival too.
    let truth_cfg = if show.rival || show.first_step.is_some() || show.naming > 0 {
        DiagnoseConfig::default()
    } else {
        baseline_only
    };
    // The seed's dataset (`--noise-free`: the truth itself in place of the noisy one),
    // written and measured once: the diagnosis reads it, and `--first-step` its noise.
    let run = if show.noise_free {
        truth.clone()
    } else {
        design(s, seed)
    };
    let (m_run, summary) = measure_design(&run, &tag);
    let mut first_step = None;
    let mut naming = None;
    let (lambda, rival, lambda_webs) = if effect == "none" {
        (0.0, None, Vec::new())
    } else {
        let m_truth = measure_design(&truth, &format!("{tag}-truth")).0;
        let (t, fs) = if show.first_step.is_some() || show.naming > 0 {
            diagnose::detection_power(
                &m_truth,
                &StudyConfig::default(),
                &DiagnoseConfig::default(),
                effect,
                show.first_step.unwrap_or(&[]),
                FIRST_STEP_DRAWS,
                show.naming,
                seed,
                show.first_step.and(Some(&m_run)),
            )
            .expect("diagnosis")
        } else {
            (run_diagnosis(&m_truth, &truth_cfg), None)
        };
        if let Some(p) = fs {
            naming = p.naming.map(|n| (n, p.ids));
            first_step = p.built.zip(p.ladders);
        }
        let rival = show.rival.then(|| nearest_rival(effect, &t)).flatten();
        let webs = t.baseline_chi2_by_web.iter().map(|(_, c)| *c).collect();
        (t.baseline_chi2(), rival, webs)
    };
    let d = run_diagnosis(&m_run, &DiagnoseConfig::default());
    // The noisy dataset's marginal p of the truth's candidate, placed among the draws.
    let first_step = first_step.map(|(built, ladder): (FirstStep, FirstStep)| {
        let p = d
            .candidates
            .iter()
            .find(|c| c.scope == "dataset" && c.candidate == effect)
            .and_then(|c| c.p_value)
            .unwrap_or(1.0);
        let rank = (built.rank_of(p), built.observed_p.map(|x| built.rank_of(x)));
        eprintln!(
            "  {tag}: noisy p {p:.4} (rank {:.3}); the same noise in the truth's frames: p {} (rank {})",
            rank.0,
            built.observed_p.map_or("-".into(), |x| format!("{x:.4}")),
            rank.1.map_or("-".into(), |x| format!("{x:.3}"))
        );
        (built, ladder, rank)
    });
    if show.detail {
        print_detail(&format!("{tag} λ {lambda:.1}"), &d);
    }
    let r = &d.rows[0];
    let tested = d
        .candidates
        .iter()
        .filter(|c| c.scope == "dataset" && c.testable)
        .count();
    Trial {
        tested,
        lambda_webs,
        first_step,
        naming,
        found: found(effect, strength, &d),
        named: !matches!(r.cause.as_str(), "none" | "unexplained"),
        cause: r.cause.clone(),
        why: why(effect, &d),
        coverage: coverage(s, &d),
        summary,
        lambda,
        rival,
    }
}

/// The parts of the rule that decided the dataset row, for a miss: the truth's candidate
/// at the dataset scope (adjusted p, held-out gain, fit check, named), the candidate the
/// row names where another, and every rival it was confounded with and by which test (the
/// separation's p at or above the level, or `held-out`: the rival predicts the held-out
/// points better).
fn why(effect: &str, d: &diagnose::Diagnosis) -> String {
    let at = |id: &str| {
        d.candidates
            .iter()
            .find(|c| c.scope == "dataset" && c.candidate == id)
    };
    let f = |x: Option<f64>, p: usize| x.map_or("-".into(), |v| format!("{v:.p$}"));
    let mut out = Vec::new();
    if let Some(c) = at(effect) {
        out.push(format!(
            "{effect}: p_adj {}, gain {} %, fit p {}{}",
            f(c.p_adjusted, 4),
            f(c.gain_pct, 1),
            f(c.fit.map(|t| t.p), 3),
            if c.named { ", named" } else { "" }
        ));
    }
    let r = &d.rows[0];
    let chosen = if r.cause == "ambiguous" {
        r.confounded_with.first().map(String::as_str)
    } else {
        Some(r.cause.as_str())
    };
    if let Some(w) = chosen.filter(|w| *w != effect) {
        if let Some(c) = at(w) {
            out.push(format!("chosen {w} (gain {} %)", f(c.gain_pct, 1)));
        }
    }
    // The study diagnoses with the default configuration, so its level is the rule's.
    let level = DiagnoseConfig::default().level;
    for k in r.confounded_with.iter().skip(1) {
        if let Some(c) = at(k) {
            let sep = c.separation_p.filter(|p| *p >= level);
            out.push(match sep {
                Some(p) => format!("{k}: separation p {p:.3}"),
                None => format!("{k}: held-out (gain {} %)", f(c.gain_pct, 1)),
            });
        }
    }
    out.join("; ")
}

/// `--naming`: per seed, the naming stage simulated on the truth (the fractions of draws
/// that pass the first step, choose the cause, and name it; of the chosen, the fraction
/// separated from each rival), beside the nearest rival's most powerful test with
/// `--rival`; then the means over the seeds beside the rate.
fn print_naming(effect: &str, name: &str, seeds: &[u64], trials: &[Trial], z: f64) {
    let mut sums = [0.0; 6];
    let mut k = 0usize;
    // The separation from the nearest rival (of the chosen draws) and its NP power.
    let (mut sep_sum, mut np_sum, mut kr) = (0.0, 0.0, 0usize);
    for (seed, t) in seeds.iter().zip(trials) {
        let Some((n, ids)) = &t.naming else { continue };
        let frac = [
            n.rate(n.first),
            n.rate(n.chosen),
            n.rate(n.named),
            n.rate(n.oracle),
            n.bound,
            n.rate(n.passed_over),
        ];
        for (s, f) in sums.iter_mut().zip(frac) {
            *s += f;
        }
        k += 1;
        let seps: Vec<String> = n
            .separated
            .iter()
            .zip(ids)
            .filter_map(|(h, id)| {
                h.map(|h| format!("{id} {:.3}", h as f64 / n.chosen.max(1) as f64))
            })
            .collect();
        let beaten: Vec<String> = n
            .beaten
            .iter()
            .zip(ids)
            .filter(|(b, _)| **b > 0)
            .map(|(b, id)| format!("{id} {:.3}", n.rate(*b)))
            .collect();
        if let Some((l, who)) = &t.rival {
            let sep = ids
                .iter()
                .position(|id| id == who)
                .and_then(|i| n.separated[i]);
            if let (Some(h), true) = (sep, n.chosen > 0) {
                sep_sum += h as f64 / n.chosen as f64;
                np_sum += phi(l.sqrt() - z);
                kr += 1;
            }
        }
        let rival = t.rival.as_ref().map_or(String::new(), |(l, who)| {
            format!("; nearest rival {who}: NP {:.3}", phi(l.sqrt() - z))
        });
        eprintln!(
            "  {effect} {name} seed {seed}: naming (linear model, {} draws): first step {:.3}, chosen {:.3} (another chosen: {}, of which the cause separates from all: {:.3}; none fits: {:.3}), named {:.3}; oracle {:.3} (bound {:.3}); separated (of chosen) from {}{rival}{}",
            n.draws,
            frac[0],
            frac[1],
            if beaten.is_empty() { "-".to_string() } else { beaten.join(", ") },
            n.rate(n.passed_over),
            n.rate(n.unfit),
            frac[2],
            frac[3],
            frac[4],
            seps.join(", "),
            if t.found { "" } else { "; not found" }
        );
    }
    if k > 0 {
        let hits = trials.iter().filter(|t| t.found).count();
        let m = |i: usize| sums[i] / k as f64;
        eprintln!(
            "  {effect} {name}: naming's mean over {k} seeds: first step {:.3}, chosen {:.3}, named {:.3}; oracle {:.3} (bound {:.3}); passed over by rule 4 yet separated from all {:.3}; rate {hits}/{}",
            m(0),
            m(1),
            m(2),
            m(3),
            m(4),
            m(5),
            trials.len()
        );
        if kr > 0 {
            eprintln!(
                "  {effect} {name}: separated from the nearest rival (of chosen; {kr} seeds) {:.3}, its most powerful test {:.3}",
                sep_sum / kr as f64,
                np_sum / kr as f64
            );
        }
    }
}

/// The catalogue's candidates with a parameter per web (`Shape::PerWeb`): the rule must
/// estimate each web's strength, so the per-web limit applies to their designs.
const PER_WEB: [&str; 2] = ["permeability", "contact-gt"];

/// Draws of the per-web limit's Monte Carlo.
const PER_WEB_DRAWS: usize = 200_000;

/// The power of the likelihood-ratio test that knows the effect's direction at every web
/// but not its strength there (a non-negative amplitude per web): T = Σ_w max(0, z_w)²
/// with z_w ~ N(√λ_w, 1), against its null law, the chi-bar-squared mixture P(T > c) =
/// Σ_k C(W, k) 2^(−W) P(χ²_k > c), at level `level`. It is what estimating W strengths
/// costs on its own: no test is most powerful at every set of per-web strengths, and this
/// one still knows what the rule searches a ladder for (each web's direction), so it is
/// the reference of a rule with a parameter per web, not a bound on every test. (It lets
/// every web drop to the baseline, max(0, ·); contact-gt's family does not contain the
/// baseline, so there the reference is the more favourable.)
fn per_web_limit(lambda_webs: &[f64], level: f64, seed: u64) -> f64 {
    let w = lambda_webs.len();
    if w == 0 {
        return f64::NAN;
    }
    let binom = |k: usize| -> f64 { (0..k).fold(1.0, |a, i| a * (w - i) as f64 / (i + 1) as f64) };
    let tail = |c: f64| -> f64 {
        (1..=w)
            .map(|k| {
                let chi = ChiSquared::new(k as f64).expect("dof > 0");
                binom(k) * 0.5f64.powi(w as i32) * (1.0 - chi.cdf(c))
            })
            .sum()
    };
    let (mut lo, mut hi) = (0.0, 400.0);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if tail(mid) > level {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let c = 0.5 * (lo + hi);
    let mut rng = webtraction::rng::Rng::new(seed);
    let roots: Vec<f64> = lambda_webs.iter().map(|l| l.max(0.0).sqrt()).collect();
    let hits = (0..PER_WEB_DRAWS)
        .filter(|_| {
            let t: f64 = roots
                .iter()
                .map(|m| (m + rng.normal()).max(0.0).powi(2))
                .sum();
            t > c
        })
        .count();
    hits as f64 / PER_WEB_DRAWS as f64
}

/// The one-sided critical value at level 0.05/m (Bonferroni over m tests).
fn z_bonferroni(m: usize) -> f64 {
    z_quantile(1.0 - 0.05 / m.max(1) as f64)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |k: &str| {
        args.iter()
            .position(|a| a == k)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let seeds: u64 = arg("--seeds").and_then(|v| v.parse().ok()).unwrap_or(6);
    let null_seeds: u64 = arg("--null-seeds")
        .and_then(|v| v.parse().ok())
        .unwrap_or(40);
    let wanted: Vec<String> = arg("--effects")
        .map(|v| v.split(',').map(str::to_string).collect())
        .unwrap_or_else(|| EFFECTS.iter().map(|e| e.0.to_string()).collect());
    let only_seed: Option<u64> = arg("--seed").and_then(|v| v.parse().ok());
    // `--first-seed S`: the seeds S, S + 1, … (default 7001), for fresh seeds of a design.
    let first_seed: u64 = arg("--first-seed")
        .and_then(|v| v.parse().ok())
        .unwrap_or(7001);
    let only_design: Option<String> = arg("--design");
    let show = Show {
        detail: args.iter().any(|a| a == "--detail"),
        noise_free: args.iter().any(|a| a == "--noise-free"),
        rival: args.iter().any(|a| a == "--rival"),
        first_step: arg("--first-step").map(|v| {
            let w: Vec<f64> = v
                .split(',')
                .map(|x| x.parse().expect("--first-step: sum weights in (0, 1)"))
                .collect();
            &*Vec::leak(w)
        }),
        naming: arg("--naming").map_or(0, |v| v.parse().expect("--naming: draws per seed")),
    };
    let z = z_quantile(0.95);
    let t0 = std::time::Instant::now();
    println!("| effect | strength | webs × points | effect RMS / σ (mean) | λ (mean) | seeds | found | rate | NP limit (mean power) | rate / limit | family-wise NP limit (rate / it) | per-web limit (rate / it) | rival limit (mean power) | rate / rival limit | causes named (dataset row) |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for (effect, strength, webs, points, affected, spread) in EFFECTS {
        let spec = Spec {
            effect,
            strength,
            webs,
            points,
            affected,
            spread,
        };
        let name = label(webs, points, affected, spread);
        if !wanted.iter().any(|w| w == effect) {
            continue;
        }
        if only_design.as_deref().is_some_and(|d| d != name) {
            continue;
        }
        let seed_list: Vec<u64> = match only_seed {
            Some(s) => vec![s],
            None => (1..=if effect == "none" { null_seeds } else { seeds })
                .map(|k| first_seed - 1 + k)
                .collect(),
        };
        let n = seed_list.len() as u64;
        let te = std::time::Instant::now();
        let trials: Vec<Trial> = seed_list
            .par_iter()
            .map(|&seed| trial(spec, seed, show))
            .collect();
        // The seeds whose verdict is not the required one, for `--seed S --detail`.
        let misses: Vec<String> = seed_list
            .iter()
            .zip(&trials)
            .filter(|(_, t)| !t.found)
            .map(|(s, t)| format!("{s} {} [{}]", t.cause, t.why))
            .collect();
        let hits = trials.iter().filter(|t| t.found).count();
        let mean = |f: &dyn Fn(&Trial) -> f64| trials.iter().map(f).sum::<f64>() / n as f64;
        let rms = mean(&|t| t.summary.effect_rms_over_sigma);
        let lambda = mean(&|t| t.lambda);
        let limit = mean(&|t| phi(t.lambda.sqrt() - z));
        // The same test at the family-wise level of the m candidates the rule tested: what
        // knowing the effect's form is worth once the cause itself is not known.
        let fw_limit = mean(&|t| phi(t.lambda.sqrt() - z_bonferroni(t.tested)));
        // A candidate with a parameter per web: the same family-wise level, each web's
        // strength not known (the chi-bar-squared test along the true directions).
        let per_web = PER_WEB.contains(&effect).then(|| {
            let p: Vec<f64> = seed_list
                .iter()
                .zip(&trials)
                .map(|(s, t)| per_web_limit(&t.lambda_webs, 0.05 / t.tested.max(1) as f64, *s))
                .collect();
            p.iter().sum::<f64>() / p.len() as f64
        });
        let mut causes: std::collections::BTreeMap<&str, usize> = Default::default();
        for t in &trials {
            *causes.entry(t.cause.as_str()).or_default() += 1;
        }
        let named: Vec<String> = causes.iter().map(|(c, k)| format!("{c} {k}")).collect();
        let rate = hits as f64 / n as f64;
        // `--rival`: per seed the smaller of the two powers (against the baseline, and
        // between the truth and its nearest rival), both needed to name the cause.
        let rival_limit = trials
            .iter()
            .map(|t| {
                let (l, _) = t.rival.as_ref()?;
                Some(phi(t.lambda.sqrt() - z).min(phi(l.sqrt() - z)))
            })
            .collect::<Option<Vec<f64>>>()
            .filter(|p| !p.is_empty())
            .map(|p| p.iter().sum::<f64>() / p.len() as f64);
        let (limit_s, ratio_s, fw_s) = if effect == "none" {
            let fp = trials.iter().filter(|t| t.named).count();
            (
                format!("level 0.05; named a cause {fp}/{n}"),
                "–".to_string(),
                "–".to_string(),
            )
        } else {
            (
                format!("{limit:.2}"),
                format!("{:.2}", rate / limit.max(1e-9)),
                format!("{fw_limit:.2} ({:.2})", rate / fw_limit.max(1e-9)),
            )
        };
        let per_web_s = match per_web {
            Some(l) => format!("{l:.2} ({:.2})", rate / l.max(1e-9)),
            None => "–".to_string(),
        };
        let (rival_s, rival_ratio_s) = match rival_limit {
            Some(r) if effect != "none" => {
                (format!("{r:.2}"), format!("{:.2}", rate / r.max(1e-9)))
            }
            _ => ("–".to_string(), "–".to_string()),
        };
        for (seed, t) in seed_list.iter().zip(&trials) {
            if let Some((l, who)) = &t.rival {
                let webs: Vec<String> = t.lambda_webs.iter().map(|l| format!("{l:.1}")).collect();
                eprintln!(
                    "  {effect} {name} seed {seed}: λ {:.1} (webs {}; NP {:.2}), nearest rival {who} λ {l:.1} (NP {:.2}){}",
                    t.lambda,
                    webs.join(" "),
                    phi(t.lambda.sqrt() - z),
                    phi(l.sqrt() - z),
                    if t.found { "" } else { "; not found" }
                );
            }
        }
        if let Some(weights) = show.first_step {
            for (seed, t) in seed_list.iter().zip(&trials) {
                if let Some((built, ladder, rank)) = &t.first_step {
                    let cells: Vec<String> = weights
                        .iter()
                        .zip(built.power.iter().zip(&ladder.power))
                        .map(|(w, (b, l))| format!("w {w}: {b:.2} / {l:.2}"))
                        .collect();
                    eprintln!(
                        "  {effect} {name} seed {seed}: first step (built / ladder) {}; rank of the noisy p {:.3}{}",
                        cells.join(", "),
                        rank.0,
                        if t.found { "" } else { "; not found" }
                    );
                }
            }
            let with: Vec<&FirstStepOfSeed> = trials
                .iter()
                .filter_map(|t| t.first_step.as_ref())
                .collect();
            if !with.is_empty() {
                let k = with.len() as f64;
                let cells: Vec<String> = weights
                    .iter()
                    .enumerate()
                    .map(|(i, w)| {
                        let b = with.iter().map(|p| p.0.power[i]).sum::<f64>() / k;
                        let l = with.iter().map(|p| p.1.power[i]).sum::<f64>() / k;
                        format!("w {w}: {b:.3} / {l:.3}")
                    })
                    .collect();
                // Uniform ranks have mean ½ (sd 0.29/√k); above ½, the noisy data carry
                // less of the effect than the linear model says.
                let ranks: Vec<f64> = with.iter().map(|p| p.2 .0).collect();
                let mean_rank = ranks.iter().sum::<f64>() / k;
                let above = ranks.iter().filter(|r| **r > 0.5).count();
                let linear: Vec<f64> = with.iter().filter_map(|p| p.2 .1).collect();
                let mean_linear = linear.iter().sum::<f64>() / linear.len().max(1) as f64;
                eprintln!(
                    "  {effect} {name}: first step's mean power (built / ladder) {}; rate {hits}/{n}; noisy p's mid-rank mean {mean_rank:.3} (uniform: 0.5 ± {:.3}), {above} of {} above ½; the same noise in the truth's frames: {mean_linear:.3}",
                    cells.join(", "),
                    0.2887 / k.sqrt(),
                    with.len()
                );
            }
        }
        if show.naming > 0 {
            print_naming(effect, &name, &seed_list, &trials, z);
        }
        for kind in ["profile", "wald"] {
            let c: Vec<bool> = trials
                .iter()
                .flat_map(|t| t.coverage.iter().filter(|c| c.0 == kind).map(|c| c.1))
                .collect();
            if !c.is_empty() {
                let k = c.iter().filter(|x| **x).count();
                eprintln!(
                    "  {effect} {name}: {kind} 95 % intervals of the true parameter cover it {k}/{} ({:.3})",
                    c.len(),
                    k as f64 / c.len() as f64
                );
            }
        }
        eprintln!(
            "  {effect} {} {name}: {hits}/{n} ({:.0} s){}",
            strength_text(strength),
            te.elapsed().as_secs_f64(),
            if misses.is_empty() {
                String::new()
            } else {
                format!("; not found: {}", misses.join(", "))
            }
        );
        println!(
            "| {effect} | {} | {} | {rms:.2} | {lambda:.1} | {n} | {hits} | {:.0} % | {limit_s} | {ratio_s} | {fw_s} | {per_web_s} | {rival_s} | {rival_ratio_s} | {} |",
            strength_text(strength),
            name.replace('x', " × ")
                .replace('/', ", affected ")
                .replace('~', ", strength by web"),
            100.0 * rate,
            named.join(", ")
        );
    }
    eprintln!("power study: {:.0} s", t0.elapsed().as_secs_f64());
}
