//! Output benchmark (issue 10): for the paper run (`pipelines/paper-1999.toml` on
//! `data/paper-1999`), the time to build every table from the stage results, to write
//! them all as Parquet (zstd), to render report.html and docs/validation.md, and the size
//! of each file. The study itself is computed once first and not timed here (see
//! `benches/fit.rs`).
//!
//! Run: `cargo bench --bench tables`.

use std::path::Path;
use std::time::Instant;

use webtraction::fit::web_profiles as profiles;
use webtraction::output::provenance::Provenance;
use webtraction::pipeline::ingest;
use webtraction::report::{render, validation, RunResults};
use webtraction::tables;

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let pipeline = root.join("pipelines/paper-1999.toml");
    let cfg = webtraction::app::load_study_config(&pipeline).expect("pipeline");
    let m = ingest::measure(&root.join("data/paper-1999"), &Default::default()).expect("dataset");
    let t = Instant::now();
    let study = webtraction::fit::study::run(&m, &cfg);
    let t_study = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let prof = profiles::web_profiles(&m, &study, &cfg);
    let t_prof = t.elapsed().as_secs_f64();
    let prov = Provenance::with_pipeline(&pipeline, &std::fs::read(&pipeline).expect("read"))
        .inputs(&m.inputs)
        .config(tables::config_json(&cfg));
    let out = std::env::temp_dir().join(format!("webtraction-bench-tables-{}", std::process::id()));
    println!("webtraction output benchmark: data/paper-1999 (study {t_study:.1} s, profiles {t_prof:.1} s, not repeated)");
    let reps = 5;
    let (mut build, mut write, mut report, mut md) = (0.0, 0.0, 0.0, 0.0);
    let mut all = Vec::new();
    for _ in 0..reps {
        let t = Instant::now();
        let mut ts = ingest::tables(&m, &prov).expect("tables");
        ts.extend(webtraction::pipeline::fit::tables(&m, &study, &cfg, &prov).expect("tables"));
        ts.extend(tables::profile_tables(&prof, &prov).expect("tables"));
        build += t.elapsed().as_secs_f64();
        let t = Instant::now();
        ingest::write_tables(&ts, &out).expect("write");
        write += t.elapsed().as_secs_f64();
        let r = RunResults::new("paper-1999", ts.clone());
        let t = Instant::now();
        let html = render(&r);
        report += t.elapsed().as_secs_f64();
        let t = Instant::now();
        let text = validation::markdown(&r).expect("validation");
        md += t.elapsed().as_secs_f64();
        std::fs::write(out.join("report.html"), html).expect("write");
        std::fs::write(out.join("validation.md"), text).expect("write");
        all = ts;
    }
    let n = reps as f64;
    println!(
        "  build all {} tables: {:7.1} ms   write (zstd, fsync, rename): {:7.1} ms   report.html: {:6.1} ms   validation.md: {:5.1} ms   (mean of {reps})",
        all.len(),
        1e3 * build / n,
        1e3 * write / n,
        1e3 * report / n,
        1e3 * md / n
    );
    let mut total = 0;
    println!(
        "  {:22} {:>8} {:>8} {:>10}",
        "file", "rows", "columns", "bytes"
    );
    for t in &all {
        let b = std::fs::metadata(out.join(format!("{}.parquet", t.name))).map_or(0, |m| m.len());
        total += b;
        println!(
            "  {:22} {:>8} {:>8} {:>10}",
            t.name,
            t.rows(),
            t.columns.len(),
            b
        );
    }
    for f in ["report.html", "validation.md"] {
        let b = std::fs::metadata(out.join(f)).map_or(0, |m| m.len());
        total += b;
        println!("  {f:22} {:>8} {:>8} {b:>10}", "", "");
    }
    println!("  {:22} {:>8} {:>8} {total:>10}", "total", "", "");
    let _ = std::fs::remove_dir_all(&out);
}
