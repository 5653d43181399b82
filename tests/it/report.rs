//! The report of the paper run: report.html self-contained and rendered by headless
//! Chromium into a screenshot that is checked, and docs/validation.md equal to what the
//! run generates (its diagnosis section from the diagnosis stage on the paper's data);
//! the report of a designed dataset with a named cause, its diagnosis pictured per web.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use webtraction::diagnose::Diagnosis;

use webtraction::report::{render, validation, RunResults};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The diagnosis stage on the paper's data (computed once; the validation text and the
/// report render its tables).
pub fn paper_diagnosis() -> &'static Diagnosis {
    static D: OnceLock<Diagnosis> = OnceLock::new();
    D.get_or_init(|| {
        let pipeline = crate::fit::pipeline();
        webtraction::diagnose::run(
            crate::dataset::measurements(),
            &pipeline.study(),
            &pipeline.config.diagnose,
        )
        .unwrap()
    })
}

pub fn results() -> RunResults {
    let mut tables = crate::tables::paper_tables().to_vec();
    tables.extend(
        webtraction::tables::diagnosis_tables(paper_diagnosis(), &crate::tables::provenance())
            .unwrap(),
    );
    let mut r = RunResults::new("paper-1999", tables);
    r.facts.push(("dataset".into(), "data/paper-1999".into()));
    r
}

#[test]
fn docs_validation_md_is_current() {
    let path = root().join("docs/validation.md");
    let want = validation::markdown(&results()).unwrap();
    if std::env::var_os("UPDATE_DOCS").is_some() {
        std::fs::write(&path, &want).unwrap();
    }
    let have = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        have == want,
        "docs/validation.md differs from what the run generates: regenerate it with \
         `UPDATE_DOCS=1 cargo test --release --test it docs_validation_md_is_current`"
    );
}

#[test]
fn validation_prose_carries_the_run_numbers() {
    let md = validation::markdown(&results()).unwrap();
    // The counts in the prose come from the tables: recount them here from the study.
    let s = crate::fit::study();
    let within = s
        .loss_speeds
        .iter()
        .filter(|l| {
            let p = l
                .predicted
                .iter()
                .find(|p| Some(p.0) == l.selected_rule)
                .and_then(|p| p.1);
            matches!((l.measured, p), (Some(m), Some(p)) if (p / m - 1.0).abs() <= 0.25)
        })
        .count();
    assert!(
        md.contains(&format!("{within} of 8 webs are within ±25 %")),
        "{md}"
    );
    assert!(
        md.contains("| 5 | 4 | 4.00 | 22500 |"),
        "web 5's Table 4 row"
    );
}

#[test]
fn report_is_one_self_contained_page_with_every_section() {
    let html = render(&results());
    assert!(html.starts_with("<!DOCTYPE html>"));
    for banned in ["<script", "src=", "<link", "@import", "url(http"] {
        assert!(!html.contains(banned), "report contains {banned}");
    }
    // The only URLs are the SVG namespace.
    let urls = html.matches("http").count();
    assert_eq!(urls, html.matches("http://www.w3.org/2000/svg").count());
    for id in [
        "profiles",
        "contours",
        "loss",
        "mu",
        "tables",
        "diagnosis",
        "rejects",
        "failures",
    ] {
        assert!(html.contains(&format!("<section id=\"{id}\">")), "{id}");
    }
    assert!(
        !html.contains("class=\"missing\""),
        "a section could not be drawn"
    );
    // Fig. 2: two panels per web; Fig. 4: one per web plus web 5's four μ0; Fig. 11, the
    // diagnosis's measured-and-fitted picture and its residuals: one per web each.
    for w in 1..=8 {
        for p in ["prof-h", "prof-p", "ctr", "mu"] {
            assert!(
                html.contains(&format!("clipPath id=\"{p}-web{w}\"")),
                "{p}-web{w}"
            );
        }
    }
    assert_eq!(
        html.matches("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"330\"")
            .count(),
        8 * 6 + 4
    );
    // The error contours have segments: every contour panel draws paths of the level colours.
    assert!(html.matches("stroke=\"#440154\"").count() >= 8);
    // Tables 3–5 carry the paper's numbers the run reproduces (web 5: Rpm 2.07 µm).
    assert!(
        html.contains(r#"<td>web5</td><td class="n">4</td><td class="n">2.0"#),
        "Table 3 row of web 5"
    );
}

/// Sum of |channel − 255| over the pixels of rows `rows`, as the fraction of non-white pixels.
/// Decode an 8-bit, non-interlaced RGB or RGBA PNG (what headless Chromium writes):
/// (width, height, channels, pixels). Inflating is flate2's, which the release build
/// already compiles with these features; a PNG crate as a dev-dependency would change
/// the features of shared dependencies and make `cargo test --release` rebuild polars
/// after `cargo build --release`.
fn read_png(bytes: &[u8]) -> (usize, usize, usize, Vec<u8>) {
    use std::io::Read;
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG");
    let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]) as usize;
    let (mut pos, mut idat) = (8, Vec::new());
    let (mut w, mut h, mut channels) = (0, 0, 0);
    while pos + 8 <= bytes.len() {
        let len = be(&bytes[pos..]);
        let kind = &bytes[pos + 4..pos + 8];
        let data = &bytes[pos + 8..pos + 8 + len];
        match kind {
            b"IHDR" => {
                (w, h) = (be(data), be(&data[4..]));
                assert_eq!(data[8], 8, "bit depth");
                assert_eq!(data[12], 0, "interlaced");
                channels = match data[9] {
                    2 => 3,
                    6 => 4,
                    c => panic!("PNG colour type {c}"),
                };
            }
            b"IDAT" => idat.extend_from_slice(data),
            b"IEND" => break,
            _ => {}
        }
        pos += 12 + len;
    }
    let mut raw = Vec::new();
    flate2::read::ZlibDecoder::new(&idat[..])
        .read_to_end(&mut raw)
        .unwrap();
    let stride = w * channels;
    assert_eq!(raw.len(), h * (stride + 1), "PNG data size");
    let mut img = vec![0u8; h * stride];
    for y in 0..h {
        let filter = raw[y * (stride + 1)];
        let src = &raw[y * (stride + 1) + 1..(y + 1) * (stride + 1)];
        let (done, row) = img.split_at_mut(y * stride);
        let prev = if y > 0 {
            &done[(y - 1) * stride..]
        } else {
            &[][..]
        };
        let row = &mut row[..stride];
        for x in 0..stride {
            let a = if x >= channels {
                row[x - channels] as i32
            } else {
                0
            };
            let b = prev.get(x).map_or(0, |&v| v as i32);
            let c = if x >= channels {
                prev.get(x - channels).map_or(0, |&v| v as i32)
            } else {
                0
            };
            let pred = match filter {
                0 => 0,
                1 => a,
                2 => b,
                3 => (a + b) / 2,
                4 => {
                    let p = a + b - c;
                    let (pa, pb, pc) = ((p - a).abs(), (p - b).abs(), (p - c).abs());
                    if pa <= pb && pa <= pc {
                        a
                    } else if pb <= pc {
                        b
                    } else {
                        c
                    }
                }
                f => panic!("PNG filter {f}"),
            };
            row[x] = (src[x] as i32 + pred) as u8;
        }
    }
    (w, h, channels, img)
}

fn ink(img: &[u8], width: usize, channels: usize, rows: std::ops::Range<usize>) -> f64 {
    let mut n = 0usize;
    for y in rows.clone() {
        for x in 0..width {
            let p = &img[(y * width + x) * channels..][..3];
            if p.iter().any(|&c| c < 235) {
                n += 1;
            }
        }
    }
    n as f64 / (width * rows.len()) as f64
}

fn count_colour(img: &[u8], channels: usize, rgb: [u8; 3], tol: i32) -> usize {
    img.chunks(channels)
        .filter(|p| (0..3).all(|c| (p[c] as i32 - rgb[c] as i32).abs() <= tol))
        .count()
}

fn chromium() -> PathBuf {
    let p = PathBuf::from(
        std::env::var_os("WEBTRACTION_CHROMIUM").unwrap_or("/usr/bin/chromium".into()),
    );
    assert!(
        p.is_file(),
        "{} not found: this test renders report.html with headless Chromium. Install it with \
         `apt-get install -y chromium` (Debian; `tests/run` does this when run as root) or set \
         WEBTRACTION_CHROMIUM to a Chromium binary.",
        p.display()
    );
    p
}

/// Screenshot `html` at 1400 × `height` pixels.
fn screenshot(html: &Path, png: &Path, height: usize) {
    let profile = html.parent().unwrap().join("chromium-profile");
    std::fs::create_dir_all(&profile).unwrap();
    let out = Command::new(chromium())
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--hide-scrollbars",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg(format!("--screenshot={}", png.display()))
        .arg(format!("--window-size=1400,{height}"))
        .arg(format!("file://{}", html.display()))
        .output()
        .unwrap();
    assert!(
        png.is_file(),
        "chromium wrote no screenshot: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn chromium_renders_the_report() {
    let dir = crate::common::TempDir::new();
    let html = dir.path().join("report.html");
    std::fs::write(&html, render(&results())).unwrap();
    let png_path = dir.path().join("report.png");
    // Taller than the page: the screenshot holds all of it, white below.
    let height = 9000;
    screenshot(&html, &png_path, height);
    let (w, h, channels, buf) = read_png(&std::fs::read(&png_path).unwrap());
    assert_eq!((w, h), (1400, height), "screenshot size");
    if let Some(keep) = std::env::var_os("KEEP_SCREENSHOTS") {
        std::fs::copy(&png_path, Path::new(&keep).join("report.png")).unwrap();
        std::fs::copy(&html, Path::new(&keep).join("report.html")).unwrap();
    }
    let img = &buf[..];
    // Where the page ends: the last row with ink. The whole report fits, and it is long
    // (eight sections of figures and tables).
    let last = (0..h)
        .rev()
        .find(|&y| ink(img, w, channels, y..y + 1) > 0.0)
        .unwrap_or(0);
    assert!(last + 100 < h, "the page is taller than {h} px");
    assert!(last > 3000, "the page ends at {last} px");
    // Not blank, and drawn all the way down: every tenth of the page has ink.
    for k in 0..10 {
        let band = k * last / 10..(k + 1) * last / 10;
        let f = ink(img, w, channels, band.clone());
        assert!(f > 0.01, "rows {band:?} are blank ({:.1} % ink)", 100.0 * f);
    }
    // The charts were painted: the first series colour (#4e79a7, fitted curves and the
    // lowest-speed profiles) and the darkest contour level (#440154) cover many pixels.
    assert!(count_colour(img, channels, [0x4e, 0x79, 0xa7], 12) > 2000);
    assert!(count_colour(img, channels, [0x44, 0x01, 0x54], 20) > 300);
}

/// The `<svg>` element of the panel whose clip path is `id`.
fn panel_svg<'a>(html: &'a str, id: &str) -> &'a str {
    let at = html
        .find(&format!("clipPath id=\"{id}\""))
        .unwrap_or_else(|| panic!("no panel {id}"));
    let start = html[..at].rfind("<svg").unwrap();
    let end = at + html[at..].find("</svg>").unwrap();
    &html[start..end]
}

/// The number in `html` right before `suffix` (e.g. the "12.3" of "12.3 % lower").
fn number_before(html: &str, suffix: &str) -> f64 {
    let at = html.find(suffix).unwrap_or_else(|| panic!("no {suffix:?}"));
    let head = &html[..at];
    let from = head
        .rfind(|c: char| !(c.is_ascii_digit() || c == '.'))
        .map_or(0, |k| k + 1);
    head[from..].parse().unwrap()
}

/// A designed dataset whose cause is named (side-leakage on narrow slits, the diagnosis
/// tests' design and first seed: 3 webs × 8 points), diagnosed end to end: its report
/// draws one panel per web with every test point of `residuals` measured, the named
/// cause's predictions at every point where its fit has one, and says the cause and the
/// held-out gain the `diagnosis` table gives.
#[test]
fn the_report_pictures_what_the_model_gets_wrong_per_web() {
    let dir = crate::common::TempDir::new();
    let (data, out) = (dir.path().join("data"), dir.path().join("out"));
    let synth = crate::common::bin()
        .args([
            "synth",
            "dataset",
            "--seed",
            "61",
            "--effect",
            "side-leakage",
        ])
        .args([
            "--strength",
            "0.025",
            "--webs",
            "3",
            "--points",
            "8",
            "--out",
        ])
        .arg(&data)
        .output()
        .unwrap();
    assert!(
        synth.status.success(),
        "{}",
        String::from_utf8_lossy(&synth.stderr)
    );
    let run = crate::common::bin()
        .args(["diagnose", "--quiet", "--dataset"])
        .arg(&data)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let cur = out.join("current");
    assert!(
        cur.join("report.html").is_file(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let html = std::fs::read_to_string(cur.join("report.html")).unwrap();
    let table = |n: &str| {
        webtraction::output::parquet::read_table(&cur.join(format!("{n}.parquet"))).unwrap()
    };
    let (diag, res) = (table("diagnosis"), table("residuals"));
    let cause = diag.strs("cause").unwrap()[0].clone().unwrap();
    assert_eq!(
        cause, "side-leakage",
        "the design's premise: the dataset row names the cause"
    );
    // The prose names the cause and its held-out gain as the table gives it.
    assert!(html.contains("<b>Dataset: side-leakage.</b>"), "verdict");
    let gain = diag.f64s("gain_pct").unwrap()[0].unwrap();
    assert!(gain > 0.0);
    let shown = number_before(&html, " % lower</b>");
    // Printed to 4 significant digits.
    assert!(
        (shown - gain).abs() <= 1e-3 * gain.abs(),
        "{shown} vs {gain}"
    );
    // Per web: measured markers for every residual row, the cause's markers wherever its
    // fit predicts the point, and its curve (a path in its colour).
    let webs = res.strs("web_id").unwrap();
    let ext = res.f64s("mu_extension").unwrap();
    let ids = res.strs("extension").unwrap();
    assert!(ids.iter().all(|i| i.as_deref() == Some("side-leakage")));
    let mut names: Vec<String> = webs.iter().flatten().cloned().collect();
    names.dedup();
    assert_eq!(names.len(), 3);
    for w in &names {
        let svg = panel_svg(&html, &format!("misfit-{w}"));
        let rows: Vec<usize> = (0..webs.len())
            .filter(|&k| webs[k].as_ref() == Some(w))
            .collect();
        let measured = svg.matches("<circle").count();
        assert_eq!(measured, rows.len(), "{w}: measured markers");
        let predicted = rows.iter().filter(|&&k| ext[k].is_some()).count();
        assert!(predicted > 0, "{w}: the cause predicts no point");
        let diamonds = svg.matches("fill=\"#e15759\" stroke=\"#fff\"").count();
        assert_eq!(diamonds, predicted, "{w}: the cause's markers");
        assert!(
            svg.contains("stroke=\"#e15759\" stroke-width=\"1.6\""),
            "{w}: the cause's curve"
        );
    }
    // The candidate table follows the panels.
    let panels = html.find("clipPath id=\"misfit-").unwrap();
    let cands = html.find("Candidates at the dataset scope").unwrap();
    assert!(cands > panels);
    if let Some(keep) = std::env::var_os("KEEP_SCREENSHOTS") {
        let png = Path::new(&keep).join("designed.png");
        std::fs::copy(
            cur.join("report.html"),
            Path::new(&keep).join("designed.html"),
        )
        .unwrap();
        screenshot(&Path::new(&keep).join("designed.html"), &png, 3000);
    }
}
