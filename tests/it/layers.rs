//! The module layering of ARCHITECTURE.md, read from the code's own `crate::` paths: every
//! reference from one top-level module of `src/` to another points to a lower layer (or
//! across one layer), the graph has no cycle, the physics core refers to nothing but
//! itself, and the engine (physics, stats, ingest, measure, fit, diagnose) never reaches
//! the stages that see files, tables, settings or the command line.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Layers, bottom first (ARCHITECTURE.md, "Layers").
const LAYERS: [&[&str]; 12] = [
    &["units", "rng", "paper"],
    &["physics", "stats"],
    &["ingest"],
    &["measure"],
    &["fit", "synth"],
    &["diagnose"],
    &["output"],
    &["tables"],
    &["report"],
    &["config"],
    &["pipeline"],
    &["error", "cli", "app"],
];

/// What the engine may never name.
const ABOVE_THE_ENGINE: [&str; 8] = [
    "pipeline", "app", "report", "cli", "config", "error", "tables", "output",
];
const ENGINE: [&str; 6] = ["physics", "stats", "ingest", "measure", "fit", "diagnose"];

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The text without `//` comments (doc links are not dependencies) or string literals.
fn code_of(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for line in text.lines() {
        let mut in_str = false;
        let mut prev = ' ';
        let mut kept = String::new();
        let chars: Vec<char> = line.chars().collect();
        let mut i = 0;
        while i < chars.len() {
            let c = chars[i];
            if !in_str && c == '/' && chars.get(i + 1) == Some(&'/') {
                break;
            }
            if c == '"' && prev != '\\' && prev != '\'' {
                in_str = !in_str;
            }
            if !in_str {
                kept.push(c);
            }
            prev = c;
            i += 1;
        }
        out.push_str(&kept);
        out.push('\n');
    }
    out
}

/// Top-level modules that `code` (of module `top`) names through `crate::…`, including
/// grouped imports `use crate::{a::x, b}`.
fn references(code: &str, top: &str) -> BTreeSet<String> {
    let mut deps = BTreeSet::new();
    let mut rest = code;
    while let Some(k) = rest.find("crate::") {
        rest = &rest[k + "crate::".len()..];
        let names: Vec<String> = if let Some(group) = rest.strip_prefix('{') {
            let end = group.find('}').unwrap_or(group.len());
            group[..end]
                .split(',')
                .map(|p| p.trim().split("::").next().unwrap_or("").to_string())
                .collect()
        } else {
            vec![rest
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                .collect()]
        };
        for n in names {
            if !n.is_empty() && n != top && n != "self" {
                deps.insert(n);
            }
        }
    }
    deps
}

/// Top-level modules each module names.
fn graph(src: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for f in files {
        let rel = f.strip_prefix(src).unwrap();
        let first = rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy();
        let top = first.trim_end_matches(".rs").to_string();
        if top == "lib" || top == "main" {
            continue;
        }
        let code = code_of(&std::fs::read_to_string(&f).unwrap());
        let refs = references(&code, &top);
        g.entry(top).or_default().extend(refs);
    }
    g
}

fn layer_of(m: &str) -> Option<usize> {
    LAYERS.iter().position(|l| l.contains(&m))
}

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

#[test]
fn every_module_has_a_layer_and_every_reference_points_down() {
    let g = graph(&src());
    let mut wrong = Vec::new();
    for (m, deps) in &g {
        let Some(lm) = layer_of(m) else {
            wrong.push(format!("{m}: no layer in ARCHITECTURE.md"));
            continue;
        };
        for d in deps {
            match layer_of(d) {
                None => wrong.push(format!("{m} -> {d}: {d} has no layer")),
                Some(ld) if ld > lm => wrong.push(format!(
                    "{m} (layer {lm}) -> {d} (layer {ld}): a reference up"
                )),
                _ => {}
            }
        }
    }
    assert!(wrong.is_empty(), "layering broken:\n{}", wrong.join("\n"));
    // The check sees the real graph: the top layer names the engine, the engine names
    // the physics core.
    assert!(g["app"].contains("pipeline") && g["fit"].contains("physics"));
}

#[test]
fn the_physics_core_names_nothing_but_itself() {
    let g = graph(&src());
    assert!(
        g["physics"].is_empty(),
        "physics refers to {:?}",
        g["physics"]
    );
}

#[test]
fn the_engine_never_reaches_files_tables_settings_or_the_command_line() {
    let g = graph(&src());
    for m in ENGINE {
        let bad: Vec<&String> = g[m]
            .iter()
            .filter(|d| ABOVE_THE_ENGINE.contains(&d.as_str()))
            .collect();
        assert!(bad.is_empty(), "{m} refers to {bad:?}");
    }
}

/// A cycle of `g` (its modules in order, the first repeated at the end), if any.
fn find_cycle(g: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    // Depth-first search with colours; a grey node reached again closes a cycle.
    fn visit(
        m: &str,
        g: &BTreeMap<String, BTreeSet<String>>,
        colour: &mut BTreeMap<String, u8>,
        path: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        colour.insert(m.to_string(), 1);
        path.push(m.to_string());
        for d in g.get(m).into_iter().flatten() {
            match colour.get(d.as_str()).copied().unwrap_or(0) {
                1 => {
                    let k = path.iter().position(|p| p == d).unwrap();
                    let mut c = path[k..].to_vec();
                    c.push(d.clone());
                    return Some(c);
                }
                0 => {
                    if let Some(c) = visit(d, g, colour, path) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        path.pop();
        colour.insert(m.to_string(), 2);
        None
    }
    let mut colour = BTreeMap::new();
    for m in g.keys() {
        if colour.get(m).copied().unwrap_or(0) == 0 {
            if let Some(c) = visit(m, g, &mut colour, &mut Vec::new()) {
                return Some(c);
            }
        }
    }
    None
}

#[test]
fn the_module_graph_has_no_cycle() {
    if let Some(c) = find_cycle(&graph(&src())) {
        panic!("cycle: {}", c.join(" -> "));
    }
}

#[test]
fn the_checker_sees_grouped_imports_paths_and_cycles_but_not_comments_or_strings() {
    let code = code_of(
        "use crate::{physics::Case, stats::summary};\n// crate::pipeline in a comment\nlet s = \"crate::report\"; crate::fit::run(); crate::diagnose::x();\n",
    );
    let refs: Vec<String> = references(&code, "diagnose").into_iter().collect();
    assert_eq!(refs, ["fit", "physics", "stats"]);
    let g: BTreeMap<String, BTreeSet<String>> = [
        ("a", vec!["b"]),
        ("b", vec!["c"]),
        ("c", vec!["a"]),
        ("d", vec!["a"]),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v.into_iter().map(String::from).collect()))
    .collect();
    let c = find_cycle(&g).expect("a -> b -> c -> a");
    assert_eq!(c.first(), c.last());
    assert_eq!(c.len(), 4);
}
