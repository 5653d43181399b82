//! The dataset layout (`docs/formats.md`): which file is what. The tree is walked without
//! following symbolic links, so a link (to a file or a folder, a loop included), a FIFO,
//! a socket or a device is reported as what it is and never opened; a folder that
//! cannot be listed is reported and the walk goes on.
//!
//! Names are kept losslessly ([`name_of`]): a file or folder name that is valid UTF-8
//! without control characters or backslashes is used as it is; in any other name each
//! byte that is not UTF-8 is written `\xNN`, a control character `\u{NN}` and a backslash
//! `\\`, so that two different names never become one entry of the manifest or of a
//! table, and a name holding a newline cannot start a console line of its own.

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

/// A file or folder name as text, losslessly (see the module doc).
pub fn name_of(s: &std::ffi::OsStr) -> String {
    use std::os::unix::ffi::OsStrExt;
    let mut out = String::new();
    for chunk in s.as_bytes().utf8_chunks() {
        for c in chunk.valid().chars() {
            match c {
                '\\' => out.push_str("\\\\"),
                c if c.is_control() => out.push_str(&format!("\\u{{{:x}}}", c as u32)),
                c => out.push(c),
            }
        }
        for b in chunk.invalid() {
            out.push_str(&format!("\\x{b:02x}"));
        }
    }
    out
}

/// Role of `path` inside the dataset rooted at `root`.
pub fn role_of(root: &Path, path: &Path) -> FileRole {
    let rel = match path.strip_prefix(root) {
        Ok(r) => r,
        Err(_) => return FileRole::Unexpected,
    };
    let parts: Vec<String> = rel.iter().map(name_of).collect();
    let p: Vec<&str> = parts.iter().map(String::as_str).collect();
    role_of_names(&p)
}

/// Role of a file from its names below the dataset root (as [`name_of`] writes them).
pub fn role_of_names(p: &[&str]) -> FileRole {
    let stem = |f: &str| {
        f.rsplit_once('.')
            .map(|(a, _)| a.to_string())
            .unwrap_or_default()
    };
    match p {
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

/// The folder of one web (or surface) in the layout, as a dataset-relative name with a
/// trailing slash (`friction/web3/`): what a problem with the web as a whole names in
/// the `file` column of `rejects`.
pub fn web_folder(kind: &str, id: &str) -> String {
    format!("{kind}/{id}/")
}

/// The id a [`web_folder`] name stands for.
pub fn id_of_web_folder(rel: &str) -> Option<&str> {
    let (kind, id) = rel.strip_suffix('/')?.split_once('/')?;
    (matches!(kind, "roughness" | "compression" | "friction" | "traction")
        && !id.is_empty()
        && !id.contains('/'))
    .then_some(id)
}

/// Path relative to the dataset root, with forward slashes, each name as [`name_of`]
/// writes it (for tables, metadata and the manifest).
pub fn relative(root: &Path, path: &Path) -> String {
    path.strip_prefix(root)
        .unwrap_or(path)
        .iter()
        .map(name_of)
        .collect::<Vec<_>>()
        .join("/")
}
