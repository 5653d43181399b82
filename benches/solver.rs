//! Solver benchmark (issue 2): prints numbers, asserts nothing about time.
//!
//! Web 5 of the paper's Table 1 (183 µm PET, α 4 µm, β 22.5 kPa, T 147 N/m fixed,
//! R 50.8 mm, θ 90°), 50 µm grid:
//! 1. a 40-point sweep 0.05–10 m/s with continuation: median time and Newton iterations
//!    per converged point;
//! 2. the same 40 speeds cold (each from the quiescent state);
//! 3. time per continuation point against the number of grid points N.
//!
//! Run: `cargo bench --bench solver` (one thread; the solver itself is serial).

use std::time::Instant;

use webtraction::physics::{
    Air, Case, Numerics, Parabolic, PhysicsOptions, Roller, Simulator, TensionRule, Web,
};

fn web5(grid_spacing: f64) -> Case {
    Case {
        roller: Roller::try_new(0.0508, 90f64.to_radians()).expect("valid roller"),
        web: Web::try_new(183e-6, 4.83e9, 0.3, 1358.0, 0.75).expect("valid web"),
        contact: Parabolic::try_new(4e-6, 22.5e3)
            .expect("valid contact")
            .into(),
        mu0: 0.18,
        air: Air::STANDARD,
        numerics: Numerics::try_new(grid_spacing, 1.0, 0.05e-6).expect("valid numerics"),
        options: PhysicsOptions::default(),
        extensions: Default::default(),
    }
}

fn speeds() -> Vec<f64> {
    let (lo, hi, n) = (0.05f64, 10.0f64, 40);
    (0..n)
        .map(|i| lo * (hi / lo).powf(i as f64 / (n - 1) as f64))
        .collect()
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        0.5 * (v[m - 1] + v[m])
    }
}

struct SweepStats {
    n: usize,
    median_ms: f64,
    mean_iterations: f64,
    failures: usize,
    quiescent_ms: f64,
}

/// Time a sweep; `cold` resets continuation before every speed.
fn run(grid_spacing: f64, cold: bool, repeats: usize) -> SweepStats {
    let mut times = Vec::new();
    let mut iters = Vec::new();
    let mut failures = 0;
    let mut n = 0;
    let mut quiescent_ms = 0.0;
    for _ in 0..repeats {
        let mut sim =
            Simulator::new(web5(grid_spacing), TensionRule::Fixed(147.0)).expect("valid case");
        n = sim.model.grid.n;
        let t = Instant::now();
        sim.quiescent(147.0).expect("quiescent converges");
        quiescent_ms = t.elapsed().as_secs_f64() * 1e3;
        for v in speeds() {
            if cold {
                sim.reset();
            }
            let t = Instant::now();
            let r = sim.solve(v);
            let dt = t.elapsed().as_secs_f64() * 1e3;
            match r {
                Ok(p) => {
                    times.push(dt);
                    iters.push(p.newton_iterations as f64);
                }
                Err(_) => failures += 1,
            }
        }
    }
    let mean_iterations = iters.iter().sum::<f64>() / iters.len().max(1) as f64;
    SweepStats {
        n,
        median_ms: median(&mut times),
        mean_iterations,
        failures,
        quiescent_ms,
    }
}

fn main() {
    println!("webtraction solver benchmark: web 5, T = 147 N/m, 40 speeds 0.05-10 m/s");
    let warm = run(50e-6, false, 5);
    println!(
        "continuation: N = {:5}  median {:.3} ms/point  mean Newton iterations {:.2}/point  failures {}  (quiescent solve {:.2} ms, once)",
        warm.n, warm.median_ms, warm.mean_iterations, warm.failures, warm.quiescent_ms
    );
    let cold = run(50e-6, true, 3);
    println!(
        "cold:         N = {:5}  median {:.3} ms/point  mean Newton iterations {:.2}/point  failures {}",
        cold.n, cold.median_ms, cold.mean_iterations, cold.failures
    );
    println!("scaling with grid points (continuation sweep):");
    println!(
        "  {:>6} {:>12} {:>12} {:>14}",
        "N", "ms/point", "iter/point", "us/(point*N/1000)"
    );
    let length = 0.0508 * 90f64.to_radians() + 2.0 * 0.0262;
    for target_n in [1000usize, 2000, 5000, 10000, 20000] {
        let dx = length / target_n as f64;
        let s = run(dx, false, 1);
        println!(
            "  {:>6} {:>12.3} {:>12.2} {:>14.1}",
            s.n,
            s.median_ms,
            s.mean_iterations,
            s.median_ms * 1e3 / (s.n as f64 / 1000.0)
        );
    }
}
