//! The README and ARCHITECTURE.md against the repository: the architecture note's file
//! list names every source file, the README's set-up block has exactly the two commands a
//! new user runs, and CI calls the same test command the README gives.

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn readme() -> String {
    std::fs::read_to_string(root().join("README.md")).unwrap()
}

/// The first fenced block after the heading `heading`.
fn block_after(text: &str, heading: &str) -> Vec<String> {
    let at = text
        .find(heading)
        .unwrap_or_else(|| panic!("README has no {heading:?}"));
    let rest = &text[at..];
    let open = rest.find("```").unwrap();
    let body = &rest[open..];
    let body = &body[body.find('\n').unwrap() + 1..];
    let close = body.find("```").unwrap();
    body[..close].lines().map(str::to_string).collect()
}

fn files_under(dir: &Path, ext: &str, out: &mut Vec<String>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries {
        let p = e.unwrap().path();
        if p.is_dir() {
            files_under(&p, ext, out);
        } else if p.extension().and_then(|x| x.to_str()) == Some(ext) {
            let rel = p.strip_prefix(root()).unwrap();
            out.push(rel.to_string_lossy().replace('\\', "/"));
        }
    }
}

#[test]
fn layout_lists_every_source_file() {
    let architecture = std::fs::read_to_string(root().join("ARCHITECTURE.md")).unwrap();
    let layout = block_after(&architecture, "## Files");
    let listed: Vec<&str> = layout
        .iter()
        .filter_map(|l| l.split_whitespace().next())
        .collect();
    let mut files = Vec::new();
    for dir in [
        "src",
        "benches",
        "examples",
        "tests/it",
        "fuzz/fuzz_targets",
    ] {
        files_under(&root().join(dir), "rs", &mut files);
    }
    assert!(files.len() > 50, "found only {} source files", files.len());
    let missing: Vec<&String> = files
        .iter()
        .filter(|f| !listed.contains(&f.as_str()))
        .collect();
    assert!(missing.is_empty(), "ARCHITECTURE.md misses {missing:?}");
    // And nothing listed that does not exist.
    let stale: Vec<&&str> = listed
        .iter()
        .filter(|f| !root().join(f.trim_end_matches('/')).exists())
        .collect();
    assert!(
        stale.is_empty(),
        "ARCHITECTURE.md lists missing paths {stale:?}"
    );
}

#[test]
fn set_up_has_two_commands_and_ci_runs_the_test_command() {
    let setup = block_after(&readme(), "## Set up");
    let commands: Vec<String> = setup
        .iter()
        .map(|l| l.split('#').next().unwrap().trim().to_string())
        .filter(|c| !c.is_empty())
        .collect();
    assert_eq!(commands.len(), 2, "set-up commands: {commands:?}");
    assert_eq!(commands[0], "cargo run --release -- run");
    let test_cmd = &commands[1];
    let ci = std::fs::read_to_string(root().join(".ci/run")).unwrap();
    assert!(
        ci.lines().any(|l| l.trim() == test_cmd.as_str()),
        ".ci/run does not call the README's test command {test_cmd:?}"
    );
}
