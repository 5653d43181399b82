//! The dataset layout (`docs/formats.md`): which file is what. The tree is walked without
//! following symbolic links, so a link (to a file or a folder, a loop included), a FIFO,
//! a socket or a device is reported as what it is and never opened; a folder that
//! cannot be listed is reported and the walk goes on.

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
    /// Not a regular file or a folder (what it is: "symbolic link to a folder", "FIFO",
    /// ...): reported, never opened.
    NotRegular(String),
    /// A folder (or entry) that could not be read, with the reason.
    Unreadable(String),
}

/// Every entry under `root` that is not a folder, sorted, with its role. Only the root
/// itself must be readable; problems below it become entries with their role.
pub fn scan(root: &Path) -> std::io::Result<Vec<(PathBuf, FileRole)>> {
    let mut files = Vec::new();
    std::fs::read_dir(root)?;
    walk(root, &mut files);
    files.sort();
    Ok(files
        .into_iter()
        .map(|(p, special)| {
            let role = special.unwrap_or_else(|| role_of(root, &p));
            (p, role)
        })
        .collect())
}

fn kind_of(t: std::fs::FileType, path: &Path) -> String {
    use std::os::unix::fs::FileTypeExt;
    if t.is_symlink() {
        // Say where it points without following it further than one metadata call.
        match std::fs::metadata(path) {
            Ok(m) if m.is_dir() => "symbolic link to a folder".into(),
            Ok(_) => "symbolic link to a file".into(),
            Err(e) => format!("symbolic link that cannot be resolved ({e})"),
        }
    } else if t.is_fifo() {
        "FIFO (named pipe)".into()
    } else if t.is_socket() {
        "socket".into()
    } else if t.is_block_device() || t.is_char_device() {
        "device file".into()
    } else {
        "not a regular file".into()
    }
}

fn walk(dir: &Path, out: &mut Vec<(PathBuf, Option<FileRole>)>) {
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) => {
            out.push((
                dir.to_path_buf(),
                Some(FileRole::Unreadable(format!("folder cannot be read: {e}"))),
            ));
            return;
        }
    };
    for e in entries {
        let e = match e {
            Ok(e) => e,
            Err(err) => {
                out.push((
                    dir.to_path_buf(),
                    Some(FileRole::Unreadable(format!(
                        "folder listing failed: {err}"
                    ))),
                ));
                continue;
            }
        };
        let path = e.path();
        match e.file_type() {
            Ok(t) if t.is_dir() => walk(&path, out),
            Ok(t) if t.is_file() => out.push((path, None)),
            Ok(t) => {
                let kind = kind_of(t, &path);
                out.push((path, Some(FileRole::NotRegular(kind))));
            }
            Err(err) => out.push((
                path,
                Some(FileRole::Unreadable(format!(
                    "cannot tell what it is: {err}"
                ))),
            )),
        }
    }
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
