//! The embedded dataset `data/paper-1999` reduces to the paper's Tables 2 and 3 and to
//! its stack-compression β (issue 3).

use std::path::PathBuf;
use std::sync::OnceLock;

use webtraction::measure::Measurements;
use webtraction::paper;
use webtraction::pipeline::ingest::measure;
use webtraction::stats::roughness::FeatureOptions;

pub fn dataset_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("data/paper-1999")
}

pub fn measurements() -> &'static Measurements {
    static M: OnceLock<Measurements> = OnceLock::new();
    M.get_or_init(|| measure(&dataset_dir(), &FeatureOptions::default()).unwrap())
}

#[test]
fn table3_roughness_means_within_3_percent() {
    let m = measurements();
    eprintln!("surface   Rpm paper  ours   Rz paper  ours   (um)   std Rpm paper ours");
    for (k, &(rpm, rpm_sd, rz, _)) in paper::ROUGHNESS.iter().enumerate() {
        let id = if k == 8 {
            paper::ROLLER_ID.to_string()
        } else {
            paper::web_id(k)
        };
        let s = m
            .surface(&id)
            .unwrap_or_else(|| panic!("no roughness summary for {id}"));
        let (p, z) = (s.s5p.mean * 1e6, s.s10z.mean * 1e6);
        eprintln!(
            "{id:8} {rpm:9.2} {p:6.3} {rz:9.2} {z:6.3}       {rpm_sd:5.2} {:5.3}",
            s.s5p.std.unwrap() * 1e6
        );
        assert!((p / rpm - 1.0).abs() < 0.03, "{id}: Rpm {p} vs {rpm}");
        assert!((z / rz - 1.0).abs() < 0.03, "{id}: Rz {z} vs {rz}");
        assert_eq!(s.s5p.n, if k == 8 { 2 } else { 4 });
        assert_eq!(s.n_samples, if k == 8 { 10 } else { 20 });
    }
}

#[test]
fn table2_traction_within_0005() {
    let m = measurements();
    let mut n = 0;
    for &(speed, mus) in &paper::TRACTION {
        for (k, mu) in mus.iter().enumerate() {
            let Some(mu) = *mu else { continue };
            let p = m
                .traction
                .iter()
                .find(|t| t.web_id == paper::web_id(k) && (t.speed_setpoint - speed).abs() < 1e-9)
                .unwrap_or_else(|| panic!("no test point for web {} at {speed}", k + 1));
            let ours = p.point.mu_d.unwrap().mean;
            assert!(
                (ours - mu).abs() <= 0.005,
                "web {} {speed} m/s: {ours} vs {mu}",
                k + 1
            );
            n += 1;
        }
    }
    assert_eq!(n, 35);
    // Low-speed row of Table 2 from the friction strips.
    for k in 0..8 {
        let mu0 = m.mu_low_speed(&paper::web_id(k)).unwrap();
        assert!(
            (mu0.mean - paper::MU_LOW_SPEED[k]).abs() <= 0.005,
            "web {} mu0 {}",
            k + 1,
            mu0.mean
        );
        assert_eq!(mu0.n, 3);
    }
    // The aborted ramp of web 2 at 0.51 m/s is reported, not averaged.
    assert!(m
        .rejects
        .iter()
        .any(|r| r.file.ends_with("web2-v0.51.csv") && r.reason.contains("never reaches")));
}

#[test]
fn stack_compression_beta_within_5_percent() {
    let m = measurements();
    for &(web, beta) in &paper::STACK_BETA {
        let row = m
            .compliance
            .iter()
            .find(|c| c.web_id == paper::web_id(web - 1) && c.stack_id == "pooled")
            .unwrap();
        eprintln!(
            "web {web}: beta {:.0} Pa (paper {beta}), alpha {:.2} um by {}",
            row.fit.beta_pa,
            row.alpha_m * 1e6,
            row.alpha_rule
        );
        assert!((row.fit.beta_pa / beta - 1.0).abs() < 0.05);
        assert_eq!(
            row.alpha_rule, "rms",
            "the paper's rule picks rms for webs 1, 5, 8"
        );
    }
}

#[test]
fn dataset_is_clean_and_small() {
    let m = measurements();
    assert_eq!(m.rejected_files(), 0, "{:?}", m.rejects);
    let bytes: u64 = walk(&dataset_dir());
    assert!(bytes < 20 * 1024 * 1024, "data/ holds {bytes} bytes");
    fn walk(d: &std::path::Path) -> u64 {
        std::fs::read_dir(d)
            .unwrap()
            .map(|e| {
                let e = e.unwrap();
                if e.file_type().unwrap().is_dir() {
                    walk(&e.path())
                } else {
                    e.metadata().unwrap().len()
                }
            })
            .sum()
    }
}

#[test]
fn synthesis_is_deterministic() {
    let dir = crate::common::TempDir::new();
    webtraction::synth::build_paper_dataset(dir.path(), 1999).unwrap();
    for rel in [
        "traction/web5/web5-v0.28.csv",
        "roughness/web3/loc2/s4.x3p",
        "roughness/roller1/loc1/s1.asc",
    ] {
        let a = std::fs::read(dir.path().join(rel)).unwrap();
        let b = std::fs::read(dataset_dir().join(rel)).unwrap();
        assert!(a == b, "{rel} differs from the committed dataset");
    }
}
