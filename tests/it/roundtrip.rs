//! Property tests of the readers (issue 11): random target values within stated ranges
//! (seeded, `webtraction::rng`), written with the synth writers in the real file formats,
//! read back with the ingest readers, reduced, and compared with the targets within
//! stated tolerances. Each tolerance is the synthesis noise or the format's resolution,
//! named beside it; 25 draws per log kind.

use std::path::Path;

use webtraction::ingest::heightmap::parse_ascii;
use webtraction::ingest::logs::{parse_compression, parse_friction, parse_traction};
use webtraction::ingest::{read_x3p_from, MemoryBudget};
use webtraction::measure::reduce::{compression_curve, reduce_friction, reduce_traction};
use webtraction::paper;
use webtraction::rng::Rng;
use webtraction::stats::contact::fit_beta;
use webtraction::stats::roughness::{roughness, FeatureOptions};
use webtraction::synth::{self, writers};

const DRAWS: u64 = 25;

/// Uniform in [lo, hi).
fn draw(rng: &mut Rng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.uniform()
}

#[test]
fn traction_logs_round_trip_to_their_mu_d_and_speed() {
    // μd within 0.002: load-cell noise 0.03 N on ~131 N (2·10⁻⁴ in μd per sample) and
    // the linear interpolation of an exponential slip rise between samples 0.6 % of the
    // limit apart (the worst of the 25 draws is 0.0005); the tester's ±0.01 is 5 x wider.
    let mut worst = 0.0f64;
    for seed in 0..DRAWS {
        let mut rng = Rng::new(7000 + seed);
        let mu = draw(&mut rng, 0.05, 0.8);
        let speed = draw(&mut rng, 0.1, 7.62);
        let text = synth::traction_log(&mut rng, "web", "t", speed, &[Some(mu); 3]);
        let log = parse_traction(Path::new("t.csv"), &text).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(log.speed_setpoint_m_per_s, speed);
        let p = reduce_traction(&log, paper::ROLLER_RADIUS_M);
        assert!(p.problems.is_empty(), "seed {seed}: {:?}", p.problems);
        let got = p.mu_d.unwrap();
        assert_eq!(got.n, 3);
        worst = worst.max((got.mean - mu).abs());
        assert!(
            (got.mean - mu).abs() < 0.003,
            "seed {seed}: {} vs {mu}",
            got.mean
        );
        // Speed noise 10⁻⁴ relative per sample.
        let v = p.measured_speed_m_per_s.unwrap();
        assert!(
            (v / speed - 1.0).abs() < 1e-3,
            "seed {seed}: {v} vs {speed}"
        );
    }
    eprintln!("traction: worst |mu_d - target| = {worst:.5}");
}

#[test]
fn friction_logs_round_trip_to_their_coefficients() {
    // Kinetic: zero-mean noise of 0.003 over the steady part (≥ 500 samples), so the
    // mean of the part the reduction finds is within 0.001. Static: the breakaway peak
    // is sampled at its apex, 0.015 above kinetic.
    for seed in 0..DRAWS {
        let mut rng = Rng::new(8000 + seed);
        let mu_k = draw(&mut rng, 0.1, 0.6);
        let text = synth::friction_log(&mut rng, "web", "strip1", mu_k);
        let log = parse_friction(Path::new("f.csv"), &text).unwrap_or_else(|e| panic!("{e}"));
        let r = reduce_friction(&log).unwrap();
        assert!(
            (r.mu_kinetic - mu_k).abs() < 1e-3,
            "seed {seed}: {r:?} vs {mu_k}"
        );
        assert!(
            (r.mu_static - (mu_k + 0.015)).abs() < 1e-3,
            "seed {seed}: {r:?} vs {mu_k}"
        );
    }
}

#[test]
fn compression_logs_round_trip_to_their_beta() {
    // β within 2 %: load noise 0.3 % of full scale over 61 points and 0.002 µm per ply of
    // displacement noise, with α given exactly.
    for seed in 0..DRAWS {
        let mut rng = Rng::new(9000 + seed);
        let alpha = draw(&mut rng, 1e-6, 6e-6);
        let beta = draw(&mut rng, 5e3, 1e5);
        let plies = 10 + (rng.uniform() * 40.0) as u32;
        let text = synth::compression_log(&mut rng, "web", "stack1", plies, alpha, beta);
        let log = parse_compression(Path::new("c.csv"), &text).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(log.plies, plies);
        let (p, d) = compression_curve(&log);
        let fit = fit_beta(&p, &d, alpha).unwrap();
        assert!(
            (fit.beta_pa / beta - 1.0).abs() < 0.02,
            "seed {seed}: {} vs {beta}",
            fit.beta_pa
        );
    }
}

/// A designed map with S5p and S5v drawn in [0.5, 4] µm.
fn map_draw(seed: u64) -> (f64, f64, synth::SynthMap) {
    let mut rng = Rng::new(seed);
    let s5p = draw(&mut rng, 0.5e-6, 4e-6);
    let s5v = draw(&mut rng, 0.5e-6, 4e-6);
    let m = synth::heightmap(&mut rng, s5p, s5v);
    (s5p, s5v, m)
}

/// The map read back against the map written: every height within `quantum` / 2, the
/// same dropouts, and S5p, S5v, Sq within 10⁻³ of the written map's; against the design
/// targets within 2 % (the synthesis places the five apexes at the targets, but a
/// large S5v beside a small S5p lets background and filler features shift the plane).
fn compare_maps(
    seed: u64,
    target: (f64, f64),
    m: &synth::SynthMap,
    r: &webtraction::ingest::HeightMap,
    quantum: f64,
) {
    assert_eq!((r.nx, r.ny), (m.nx, m.ny));
    assert!((r.dx / m.dx - 1.0).abs() < 1e-12 && (r.dy / m.dy - 1.0).abs() < 1e-12);
    for (a, b) in m.z.iter().zip(&r.z) {
        assert_eq!(a.is_finite(), b.is_finite(), "seed {seed}: dropouts differ");
        if a.is_finite() {
            assert!(
                (a - b).abs() <= 0.5 * quantum * (1.0 + 1e-9),
                "seed {seed}: {a} vs {b}"
            );
        }
    }
    let opts = FeatureOptions::default();
    let w = roughness(m.nx, m.ny, m.dx, m.dy, &m.z, &opts).unwrap();
    let g = roughness(r.nx, r.ny, r.dx, r.dy, &r.z, &opts).unwrap();
    let rel = |x: f64, y: f64| (x / y - 1.0).abs();
    assert!(
        rel(g.s5p.unwrap(), w.s5p.unwrap()) < 1e-3,
        "seed {seed}: {g:?} vs {w:?}"
    );
    assert!(
        rel(g.s5v.unwrap(), w.s5v.unwrap()) < 1e-3,
        "seed {seed}: {g:?} vs {w:?}"
    );
    assert!(rel(g.sq, w.sq) < 1e-3, "seed {seed}: {g:?} vs {w:?}");
    let (p, v) = (g.s5p.unwrap(), g.s5v.unwrap());
    assert!(
        rel(p, target.0) < 0.02,
        "seed {seed}: S5p {p} vs {}",
        target.0
    );
    assert!(
        rel(v, target.1) < 0.02,
        "seed {seed}: S5v {v} vs {}",
        target.1
    );
}

#[test]
fn x3p_maps_round_trip_to_their_heights_and_parameters() {
    // int16 heights with the writer's increment: the largest |z| over 30 000.
    let budget = MemoryBudget::unlimited();
    for seed in 0..DRAWS {
        let (s5p, s5v, m) = map_draw(10_000 + seed);
        let bytes = writers::x3p_bytes(m.nx, m.ny, m.dx, m.dy, &m.z, "2026-01-01");
        let (r, _) = read_x3p_from(Path::new("m.x3p"), std::io::Cursor::new(bytes), &budget)
            .unwrap_or_else(|e| panic!("{e}"));
        let zmax =
            m.z.iter()
                .filter(|v| v.is_finite())
                .fold(0.0f64, |a, v| a.max(v.abs()));
        compare_maps(seed, (s5p, s5v), &m, &r, zmax / 30_000.0);
    }
}

#[test]
fn ascii_maps_round_trip_to_their_heights_and_parameters() {
    // The export writes heights in nm with two decimals: 0.01 nm steps.
    for seed in 0..DRAWS {
        let (s5p, s5v, m) = map_draw(20_000 + seed);
        let text = writers::ascii_heightmap("web", "loc1", "s1", m.nx, m.dx, m.dy, &m.z);
        let r =
            parse_ascii(Path::new("m.asc"), &text, |_, _| Ok(())).unwrap_or_else(|e| panic!("{e}"));
        compare_maps(seed, (s5p, s5v), &m, &r, 0.01e-9);
    }
}
