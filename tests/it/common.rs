//! Cases shared by the tests: the paper's Figure 2 case and Table 1 webs.

use webtraction::physics::{
    Air, Case, Numerics, Parabolic, PhysicsOptions, Roller, Simulator, TensionRule, Web,
};

/// Paper roller: radius 50.8 mm, 90° wrap.
pub fn paper_roller() -> Roller {
    Roller::try_new(0.0508, 90f64.to_radians()).unwrap()
}

/// Figure 2: c = 10 µm, ρ = 0, α = 3 µm, β = 10 MPa (T = 175 N/m is the caller's).
pub fn fig2_case(grid_spacing: f64) -> Case {
    Case {
        roller: paper_roller(),
        web: Web::try_new(10e-6, 4.83e9, 0.3, 0.0, 0.75).unwrap(),
        contact: Parabolic::try_new(3e-6, 10e6).unwrap().into(),
        mu0: 0.2,
        air: Air::STANDARD,
        numerics: Numerics::try_new(grid_spacing, 1.0, 0.05e-6).unwrap(),
        options: PhysicsOptions::default(),
        extensions: Default::default(),
    }
}

pub fn fig2_sim(grid_spacing: f64) -> Simulator {
    Simulator::new(fig2_case(grid_spacing), TensionRule::Fixed(175.0)).unwrap()
}

/// Table 1 of the paper: (thickness m, density kg/m³, E Pa, μ0 from Table 2 / text).
pub const TABLE1: [(f64, f64, f64, f64); 8] = [
    (272e-6, 1108.0, 4.14e9, 0.33),
    (182e-6, 1358.0, 4.83e9, 0.16),
    (179e-6, 1358.0, 4.83e9, 0.18),
    (98e-6, 1358.0, 4.83e9, 0.21),
    (183e-6, 1358.0, 4.83e9, 0.18),
    (122e-6, 1358.0, 4.14e9, 0.19),
    (176e-6, 1358.0, 4.83e9, 0.19),
    (118e-6, 1358.0, 4.83e9, 0.20),
];

/// A Table-1 web (index 0..8) on the paper roller with a parabolic contact law.
pub fn table1_case(web: usize, alpha: f64, beta: f64) -> Case {
    let (c, rho, e, mu0) = TABLE1[web];
    Case {
        roller: paper_roller(),
        web: Web::try_new(c, e, 0.3, rho, 0.75).unwrap(),
        contact: Parabolic::try_new(alpha, beta).unwrap().into(),
        mu0,
        air: Air::STANDARD,
        numerics: Numerics::default(),
        options: PhysicsOptions::default(),
        extensions: Default::default(),
    }
}

/// Log-spaced speeds.
pub fn log_speeds(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| lo * (hi / lo).powf(i as f64 / (n - 1) as f64))
        .collect()
}

/// μ at `speeds` (exit tension held at 175 N/m) of the case `case_with` makes for a
/// grid: [the base grid (50 µm, span 1), a grid twice as fine, a domain half again as
/// long]. What a grid- and domain-independence check compares.
pub fn grid_and_span_mu(case_with: impl Fn(Numerics) -> Case, speeds: &[f64]) -> [Vec<f64>; 3] {
    [(50e-6, 1.0), (25e-6, 1.0), (50e-6, 1.5)].map(|(dx, span)| {
        let case = case_with(Numerics::try_new(dx, span, 0.05e-6).unwrap());
        let mut sim = Simulator::new(case, TensionRule::ExitHeld(175.0)).unwrap();
        speeds.iter().map(|&v| sim.solve(v).unwrap().mu).collect()
    })
}

/// The binary under test.
pub fn bin() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_webtraction"))
}

/// Require that a finished command exited with 0; its stderr (the message on failure).
pub fn ok(o: &std::process::Output) -> String {
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(0), "{err}");
    err
}

/// Run `cmd`, require success, and parse its stdout as JSON lines.
/// Run a command that solves: success, or exit 1 with no rejected file (failed solves
/// in the published fits, a solve at a corner of the start grid say: reported as data,
/// the results stand). Panics with its stderr otherwise.
pub fn solved(cmd: &mut std::process::Command) -> std::process::Output {
    let out = cmd.output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success()
            || (out.status.code() == Some(1)
                && stderr.contains("finished with 0 rejected files and")),
        "{stderr}"
    );
    out
}

/// The arguments of `webtraction synth dataset`: a designed dataset in `dir` with
/// `effect` hidden at `strength`, `webs` webs of `points` test points, from `seed`.
pub fn synth_args(
    dir: &std::path::Path,
    seed: u64,
    effect: &str,
    strength: f64,
    webs: usize,
    points: usize,
) -> Vec<String> {
    [
        "synth",
        "dataset",
        "--out",
        dir.to_str().unwrap(),
        "--seed",
        &seed.to_string(),
        "--effect",
        effect,
        "--strength",
        &strength.to_string(),
        "--webs",
        &webs.to_string(),
        "--points",
        &points.to_string(),
    ]
    .map(String::from)
    .to_vec()
}

pub fn json_lines(cmd: &mut std::process::Command) -> Vec<serde_json::Value> {
    let out = cmd.output().unwrap();
    ok(&out);
    parse_json_lines(&out.stdout)
}

/// Each line of a command's standard output as a JSON value.
pub fn parse_json_lines(stdout: &[u8]) -> Vec<serde_json::Value> {
    std::str::from_utf8(stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// Open a Parquet file for reading with arrow.
pub fn parquet_reader(
    path: &std::path::Path,
) -> parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder<std::fs::File> {
    let f = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(f).unwrap()
}

/// A fresh empty folder under the system temp dir, removed when dropped. (A dev-dependency
/// such as `tempfile` would switch on extra features of crates the release build shares,
/// so `cargo test --release` would recompile arrow and parquet.)
pub struct TempDir(std::path::PathBuf);

impl TempDir {
    pub fn new() -> Self {
        use std::sync::atomic::{AtomicUsize, Ordering};
        static NEXT: AtomicUsize = AtomicUsize::new(0);
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.subsec_nanos());
        let p = std::env::temp_dir().join(format!(
            "webtraction-test-{}-{}-{nanos}",
            std::process::id(),
            NEXT.fetch_add(1, Ordering::Relaxed)
        ));
        std::fs::create_dir_all(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        Self(p)
    }

    pub fn path(&self) -> &std::path::Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Copy a folder tree (a dataset) into `to`.
pub fn copy_dir(from: &std::path::Path, to: &std::path::Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), target).unwrap();
        }
    }
}

/// One row of a `rejects` table (line 0: no line, null in the table).
#[derive(Debug)]
pub struct RejectRow {
    pub file: String,
    pub line: i64,
    pub entry: Option<String>,
    pub field: Option<String>,
    pub reason: String,
    pub severity: String,
}

/// Every row of a `rejects.parquet`, read with arrow.
pub fn read_rejects(path: &std::path::Path) -> Vec<RejectRow> {
    use arrow_array::{Array, Int64Array, StringArray};
    let mut out = Vec::new();
    for b in parquet_reader(path).build().unwrap() {
        let b = b.unwrap();
        let s = |n: &str| {
            b.column_by_name(n)
                .unwrap()
                .as_any()
                .downcast_ref::<StringArray>()
                .unwrap()
                .clone()
        };
        let line = b
            .column_by_name("line")
            .unwrap()
            .as_any()
            .downcast_ref::<Int64Array>()
            .unwrap()
            .clone();
        let (f, e, fl, r, sv) = (
            s("file"),
            s("entry"),
            s("field"),
            s("reason"),
            s("severity"),
        );
        let opt = |a: &StringArray, i: usize| (!a.is_null(i)).then(|| a.value(i).to_string());
        for i in 0..f.len() {
            out.push(RejectRow {
                file: f.value(i).to_string(),
                // 0: no line (null in the table).
                line: if line.is_null(i) { 0 } else { line.value(i) },
                entry: opt(&e, i),
                field: opt(&fl, i),
                reason: r.value(i).to_string(),
                severity: sv.value(i).to_string(),
            });
        }
    }
    out
}
