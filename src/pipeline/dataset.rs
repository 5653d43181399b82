//! The dataset layout (`docs/formats.md`): which file is what.

use std::path::{Path, PathBuf};

/// What a file in the dataset tree is, from where it sits.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub enum FileRole {
    WebCatalog,
    RollerCatalog,
    HeightMap {
        surface_id: String,
        location: String,
        sample: String,
    },
    Compression {
        web_id: String,
    },
    Friction {
        web_id: String,
    },
    Traction {
        web_id: String,
    },
    /// Anything else: reported and skipped.
    Unexpected,
}

/// Every regular file under `root`, sorted, with its role.
pub fn scan(root: &Path) -> std::io::Result<Vec<(PathBuf, FileRole)>> {
    let mut files = Vec::new();
    walk(root, &mut files)?;
    files.sort();
    Ok(files
        .into_iter()
        .map(|p| {
            let role = role_of(root, &p);
            (p, role)
        })
        .collect())
}

fn walk(dir: &Path, out: &mut Vec<PathBuf>) -> std::io::Result<()> {
    for e in std::fs::read_dir(dir)? {
        let e = e?;
        let t = e.file_type()?;
        if t.is_dir() {
            walk(&e.path(), out)?;
        } else if t.is_file() {
            out.push(e.path());
        }
    }
    Ok(())
}

/// Role of `path` inside the dataset rooted at `root`.
pub fn role_of(root: &Path, path: &Path) -> FileRole {
    let rel = match path.strip_prefix(root) {
        Ok(r) => r,
        Err(_) => return FileRole::Unexpected,
    };
    let parts: Vec<String> = rel
        .iter()
        .map(|s| s.to_string_lossy().into_owned())
        .collect();
    let p: Vec<&str> = parts.iter().map(String::as_str).collect();
    let stem = |f: &str| {
        f.rsplit_once('.')
            .map(|(a, _)| a.to_string())
            .unwrap_or_default()
    };
    match p.as_slice() {
        ["catalog", "webs.csv"] => FileRole::WebCatalog,
        ["catalog", "rollers.csv"] => FileRole::RollerCatalog,
        ["roughness", s, l, f] if f.ends_with(".x3p") || f.ends_with(".asc") => {
            FileRole::HeightMap {
                surface_id: s.to_string(),
                location: l.to_string(),
                sample: stem(f),
            }
        }
        ["compression", w, f] if f.ends_with(".csv") => FileRole::Compression {
            web_id: w.to_string(),
        },
        ["friction", w, f] if f.ends_with(".csv") => FileRole::Friction {
            web_id: w.to_string(),
        },
        ["traction", w, f] if f.ends_with(".csv") => FileRole::Traction {
            web_id: w.to_string(),
        },
        _ => FileRole::Unexpected,
    }
}

/// Path relative to the dataset root, with forward slashes (for tables and metadata).
pub fn relative(root: &Path, path: &Path) -> String {
    path.strip_prefix(root)
        .unwrap_or(path)
        .iter()
        .map(|s| s.to_string_lossy().into_owned())
        .collect::<Vec<_>>()
        .join("/")
}
