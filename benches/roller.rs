//! Groove-sizing benchmark: `webtraction roller` for web 5 of data/paper-1999 (V = 3 m/s,
//! keep 0.8) on 2 threads, wall time taken apart (measure and fit, then the search), and
//! the search's cost per design by venting branch: designs, Newton iterations and time
//! per design solved on one thread, so that a design whose groove pressure is solved can
//! be set beside an ideally vented one and the smooth roller.
//!
//! Run: `cargo bench --bench roller`.

use std::path::Path;
use std::time::Instant;

use webtraction::fit::sizing::{evaluate, search, search_range};
use webtraction::physics::GroovePressure;
use webtraction::pipeline::roller::{roller, RollerRequest};

fn main() {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/paper-1999");
    let pipeline = webtraction::config::pipeline::paper().expect("the paper's pipeline");
    let cfg = pipeline.study();
    let req = RollerRequest {
        web_id: "web5".into(),
        speed: 3.0,
        keep: 0.8,
        tension: None,
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let t0 = Instant::now();
    let answer = pool.install(|| roller(&data, &cfg, &req)).expect("roller");
    let total = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let again = pool.install(|| search(&answer.request));
    let search_s = t1.elapsed().as_secs_f64();
    assert_eq!(again.designs.len(), answer.sizing.designs.len());
    println!(
        "roller web5 V = 3 m/s keep 0.8 on 2 threads: {total:.2} s wall (target <= 30 s): \
         measure + fit about {:.2} s (the total less a second search), search {search_s:.2} s ({} designs, {} keep traction)",
        total - search_s,
        answer.sizing.designs.len(),
        answer.sizing.keeping().count()
    );
    // Per design on one thread, by branch.
    let mut rows: Vec<(&str, usize, usize, f64)> = vec![
        ("smooth roller", 0, 0, 0.0),
        ("ideal venting", 0, 0, 0.0),
        ("groove pressure solved", 0, 0, 0.0),
        ("refused (sag)", 0, 0, 0.0),
    ];
    let t = Instant::now();
    let s = evaluate(&answer.request, None);
    rows[0].1 += 1;
    rows[0].2 += s.newton_iterations;
    rows[0].3 += t.elapsed().as_secs_f64();
    for g in search_range() {
        let t = Instant::now();
        let d = evaluate(&answer.request, Some(g));
        let k = match (d.error.is_some() && d.mu_ratio_at_speed.is_none(), d.branch) {
            (true, _) => 3,
            (false, Some(GroovePressure::Solved)) => 2,
            _ => 1,
        };
        rows[k].1 += 1;
        rows[k].2 += d.newton_iterations;
        rows[k].3 += t.elapsed().as_secs_f64();
    }
    let smooth_per_iter = rows[0].3 / rows[0].2.max(1) as f64;
    for (label, n, iters, secs) in rows {
        if n == 0 {
            continue;
        }
        if iters == 0 {
            println!("  {label:24} {n:4} designs  refused before any solve");
            continue;
        }
        let per_iter = secs / iters as f64;
        println!(
            "  {label:24} {n:4} designs  {:7.1} Newton iterations/design  {:8.2} ms/design  \
             {:6.1} us/iteration ({:4.2} x the smooth roller's)",
            iters as f64 / n as f64,
            secs * 1e3 / n as f64,
            per_iter * 1e6,
            per_iter / smooth_per_iter
        );
    }
}
