//! An output folder whose tables are published as one set (a generation).
//!
//! Layout of `out/<pipeline>/`:
//!
//! ```text
//! current -> .gen-7-4242/      the published generation (a symlink, switched by rename)
//! .gen-7-4242/                 every table, the report, manifest.json (written last)
//! .gen-6-4100/                 the previous generation, kept until the next run
//! contact_fits.parquet -> current/contact_fits.parquet   one stable link per file
//! .lock                        held by the run writing here
//! ```
//!
//! A run writes a new hidden `.gen-<n>-<pid>/` folder, fsyncs every file and the folder,
//! then points `current` at it by renaming a fresh symlink over `current` (atomic on
//! POSIX). A reader that opens `current/...` or one of the top-level links sees one
//! complete set; to read several tables while a run may publish, resolve `current` once
//! (`readlink`) and read from that folder. A run killed at any moment, or stopped by a
//! full disk, leaves `current` on the previous complete set; what it left behind
//! (`.gen-*` folders that `current` does not name, `.current.tmp-*` links, the
//! `.<table>.parquet.tmp-<pid>` files of older versions) is removed by the next run.
//!
//! For tests only: `WEBTRACTION_TEST_HOLD_AT=<point>` makes the run stop at a named
//! point (`hashed`, `computed`, `table-<k>`, `manifest`, `switched`), print
//! `webtraction: test hold at <point>` on stderr and wait, so that a test can SIGKILL
//! it exactly there.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

use thiserror::Error;

use super::parquet::Table;

/// Name of the pointer to the published generation.
pub const CURRENT: &str = "current";
/// Written last into a generation: its presence marks the set complete.
pub const MANIFEST: &str = "manifest.json";

#[derive(Debug, Error)]
pub enum PublishError {
    #[error(
        "{path}: exists and is not a folder; --out takes an output folder (created if missing)"
    )]
    NotAFolder { path: PathBuf },
    #[error("{path}: output folder not writable: {source}")]
    NotWritable {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: another webtraction run is writing to this folder")]
    Locked { path: PathBuf },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(transparent)]
    Table(#[from] super::parquet::OutputError),
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> PublishError + '_ {
    move |source| PublishError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Stop here when a test asked for it (see the module doc).
pub fn test_hold(point: &str) {
    if std::env::var("WEBTRACTION_TEST_HOLD_AT").is_ok_and(|p| p == point) {
        eprintln!("webtraction: test hold at {point}");
        loop {
            std::thread::sleep(std::time::Duration::from_secs(3600));
        }
    }
}

/// An output folder, locked for this process.
#[derive(Debug)]
pub struct OutDir {
    root: PathBuf,
    _lock: File,
}

/// Generation number and pid from a `.gen-<n>-<pid>` name.
fn parse_gen(name: &str) -> Option<(u64, u32)> {
    let rest = name.strip_prefix(".gen-")?;
    let (n, pid) = rest.split_once('-')?;
    Some((n.parse().ok()?, pid.parse().ok()?))
}

fn sync_dir(dir: &Path) -> Result<(), PublishError> {
    File::open(dir).and_then(|f| f.sync_all()).map_err(io(dir))
}

impl OutDir {
    /// Check the output folder before any work: create it if missing, refuse a file,
    /// take the lock (which also proves it is writable).
    pub fn open(root: &Path) -> Result<Self, PublishError> {
        if root.exists() && !root.is_dir() {
            return Err(PublishError::NotAFolder {
                path: root.to_path_buf(),
            });
        }
        let not_writable = |source| PublishError::NotWritable {
            path: root.to_path_buf(),
            source,
        };
        std::fs::create_dir_all(root).map_err(not_writable)?;
        let lock = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(root.join(".lock"))
            .map_err(not_writable)?;
        match lock.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                return Err(PublishError::Locked {
                    path: root.to_path_buf(),
                })
            }
            Err(std::fs::TryLockError::Error(e)) => return Err(not_writable(e)),
        }
        Ok(Self {
            root: root.to_path_buf(),
            _lock: lock,
        })
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The folder `current` points to, if it names a complete generation.
    pub fn current(&self) -> Option<PathBuf> {
        let target = std::fs::read_link(self.root.join(CURRENT)).ok()?;
        let dir = self.root.join(target);
        dir.join(MANIFEST).is_file().then_some(dir)
    }

    fn current_name(&self) -> Option<String> {
        self.current()
            .and_then(|d| d.file_name().map(|s| s.to_string_lossy().into_owned()))
    }

    /// Remove generations `current` does not name (except `keep`), temporary links and
    /// stray temporary files. Returns what interrupted runs had left (never-published
    /// generations and temporary files; older published sets are removed silently).
    pub fn clean_stale(&self, keep: Option<&str>) -> Result<Vec<String>, PublishError> {
        let current = self.current_name();
        let current_number = current.as_deref().and_then(parse_gen).map_or(0, |g| g.0);
        let mut removed = Vec::new();
        for e in std::fs::read_dir(&self.root).map_err(io(&self.root))? {
            let e = e.map_err(io(&self.root))?;
            let name = e.file_name().to_string_lossy().into_owned();
            let path = e.path();
            let is_gen = parse_gen(&name).is_some();
            let stale = if is_gen {
                Some(name.as_str()) != current.as_deref() && Some(name.as_str()) != keep
            } else {
                name.starts_with(".current.tmp-")
                    || (name.starts_with('.') && name.contains(".tmp-"))
            };
            if !stale {
                continue;
            }
            let ft = e.file_type().map_err(io(&path))?;
            let leftover = match parse_gen(&name) {
                Some((n, _)) => n > current_number || !path.join(MANIFEST).is_file(),
                None => true,
            };
            let r = if ft.is_dir() {
                std::fs::remove_dir_all(&path)
            } else {
                std::fs::remove_file(&path)
            };
            r.map_err(io(&path))?;
            if leftover {
                removed.push(name);
            }
        }
        removed.sort();
        Ok(removed)
    }

    /// Start a new generation folder (numbered after every one present).
    pub fn begin(&self) -> Result<Generation, PublishError> {
        let mut n = 0;
        for e in std::fs::read_dir(&self.root).map_err(io(&self.root))? {
            let e = e.map_err(io(&self.root))?;
            if let Some((k, _)) = parse_gen(&e.file_name().to_string_lossy()) {
                n = n.max(k);
            }
        }
        let name = format!(".gen-{}-{}", n + 1, std::process::id());
        let dir = self.root.join(&name);
        std::fs::create_dir(&dir).map_err(|source| PublishError::NotWritable {
            path: self.root.clone(),
            source,
        })?;
        Ok(Generation {
            number: n + 1,
            name,
            dir,
            files: Vec::new(),
            published: false,
        })
    }

    /// Make `gen` the current set: fsync it, switch `current` by rename, refresh the
    /// top-level links, then drop older generations (the one replaced is kept for
    /// readers that resolved it a moment ago, until the next run).
    pub fn publish(&self, mut gen: Generation) -> Result<PathBuf, PublishError> {
        sync_dir(&gen.dir)?;
        let previous = self.current_name();
        let tmp = self
            .root
            .join(format!(".current.tmp-{}", std::process::id()));
        let _ = std::fs::remove_file(&tmp);
        std::os::unix::fs::symlink(&gen.name, &tmp).map_err(io(&tmp))?;
        std::fs::rename(&tmp, self.root.join(CURRENT)).map_err(io(&self.root))?;
        sync_dir(&self.root)?;
        gen.published = true;
        test_hold("switched");
        self.refresh_links(&gen.files)?;
        self.clean_stale(previous.as_deref())?;
        Ok(gen.dir.clone())
    }

    /// One link `<name> -> current/<name>` per file of the current set; links into
    /// `current/` whose file is gone are removed. Regular files are replaced only when
    /// they carry the name of a file of the set (the flat layout of older versions).
    fn refresh_links(&self, files: &[String]) -> Result<(), PublishError> {
        for f in files {
            let link = self.root.join(f);
            let target = Path::new(CURRENT).join(f);
            if std::fs::read_link(&link).is_ok_and(|t| t == target) {
                continue;
            }
            if link.symlink_metadata().is_ok() {
                if link.is_dir() && !link.is_symlink() {
                    continue;
                }
                std::fs::remove_file(&link).map_err(io(&link))?;
            }
            std::os::unix::fs::symlink(&target, &link).map_err(io(&link))?;
        }
        for e in std::fs::read_dir(&self.root).map_err(io(&self.root))? {
            let e = e.map_err(io(&self.root))?;
            let p = e.path();
            if let Ok(t) = std::fs::read_link(&p) {
                if t.starts_with(CURRENT) && t != Path::new(CURRENT) && !p.exists() {
                    std::fs::remove_file(&p).map_err(io(&p))?;
                }
            }
        }
        Ok(())
    }
}

/// A generation being written. Dropped unpublished (an error, a no-op run), it removes
/// its folder.
#[derive(Debug)]
pub struct Generation {
    pub number: u64,
    name: String,
    dir: PathBuf,
    files: Vec<String>,
    published: bool,
}

impl Generation {
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Write one file into the generation and fsync it.
    pub fn write_file(&mut self, name: &str, bytes: &[u8]) -> Result<(), PublishError> {
        let path = self.dir.join(name);
        let mut f = File::create(&path).map_err(io(&path))?;
        f.write_all(bytes)
            .and_then(|_| f.sync_all())
            .map_err(io(&path))?;
        self.files.push(name.to_string());
        Ok(())
    }

    /// Write a table as `<name>.parquet` and fsync it.
    pub fn write_table(&mut self, t: &Table) -> Result<(), PublishError> {
        let name = format!("{}.parquet", t.name);
        let path = self.dir.join(&name);
        let f = File::create(&path).map_err(io(&path))?;
        t.write_to(&f, &path.display().to_string())?;
        f.sync_all().map_err(io(&path))?;
        self.files.push(name);
        Ok(())
    }
}

impl Drop for Generation {
    fn drop(&mut self) {
        if !self.published {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::parquet::Column;

    fn tmp() -> PathBuf {
        let p = std::env::temp_dir().join(format!(
            "webtraction-gen-{}-{:?}",
            std::process::id(),
            std::thread::current().id()
        ));
        let _ = std::fs::remove_dir_all(&p);
        p
    }

    fn table(name: &str, v: f64) -> Table {
        let mut t = Table::new(name);
        t.push(Column::f64("x_m", "m", "", vec![v]));
        t
    }

    #[test]
    fn publish_switches_the_whole_set_and_cleans_up() {
        let root = tmp();
        let out = OutDir::open(&root).unwrap();
        assert!(out.current().is_none());
        // A generation left by a killed run, and an old-style temporary file.
        std::fs::create_dir(root.join(".gen-9-1")).unwrap();
        std::fs::write(root.join(".a.parquet.tmp-77"), b"").unwrap();
        let mut g = out.begin().unwrap();
        assert_eq!(g.number, 10);
        g.write_table(&table("a", 1.0)).unwrap();
        g.write_file(MANIFEST, b"{}").unwrap();
        let d1 = out.publish(g).unwrap();
        assert_eq!(out.current().unwrap(), d1);
        assert!(!root.join(".gen-9-1").exists() && !root.join(".a.parquet.tmp-77").exists());
        assert!(
            root.join("a.parquet").is_file(),
            "link resolves through current"
        );
        // A second set without `a` and with `b`: the link to `a` goes, the first
        // generation is kept (previous), a third publish drops it.
        let mut g = out.begin().unwrap();
        g.write_table(&table("b", 2.0)).unwrap();
        g.write_file(MANIFEST, b"{}").unwrap();
        let d2 = out.publish(g).unwrap();
        assert!(d1.exists() && !root.join("a.parquet").exists());
        assert!(root.join("b.parquet").is_file());
        let mut g = out.begin().unwrap();
        g.write_file(MANIFEST, b"{}").unwrap();
        out.publish(g).unwrap();
        assert!(!d1.exists() && d2.exists());
        let _ = std::fs::remove_dir_all(&root);
    }

    #[test]
    fn unpublished_generation_leaves_nothing_and_a_file_is_not_a_folder() {
        let root = tmp();
        let out = OutDir::open(&root).unwrap();
        let mut g = out.begin().unwrap();
        g.write_file("x", b"1").unwrap();
        let d = g.dir().to_path_buf();
        drop(g);
        assert!(!d.exists());
        // A second process cannot take the same folder.
        assert!(matches!(
            OutDir::open(&root),
            Err(PublishError::Locked { .. })
        ));
        drop(out);
        let f = root.join("README.md");
        std::fs::write(&f, b"x").unwrap();
        let e = OutDir::open(&f).unwrap_err().to_string();
        assert!(e.contains("is not a folder"), "{e}");
        let _ = std::fs::remove_dir_all(&root);
    }
}
