//! Ingest errors: every one names the file, and where it applies the line (or archive
//! entry) and the field. Quoted input is bounded: at most [`QUOTE_CHARS`] characters of a
//! bad cell or key are repeated in a message, with the full length named.

use std::fmt;
use std::path::{Path, PathBuf};

/// A height map (or its file) whose working set exceeds the memory budget.
#[derive(Debug, Clone, PartialEq)]
pub struct BudgetExceeded {
    /// What was asked for, e.g. "height map 16384 x 16384".
    pub what: String,
    pub needed: u64,
    pub budget: u64,
}

/// A declared MD5 and the one the data hash to.
#[derive(Debug, Clone, PartialEq)]
pub struct ChecksumMismatch {
    pub expected: String,
    pub found: String,
}

/// What is wrong with an input file.
#[derive(Debug, Clone, PartialEq)]
pub enum ErrorKind {
    Io(String),
    /// Bytes that are not UTF-8; the line is the error's, `column` counts characters.
    Encoding {
        column: usize,
    },
    /// A text line longer than the reader accepts (bytes).
    LineTooLong {
        bytes: usize,
        limit: usize,
    },
    /// A file larger than its reader accepts (bytes).
    FileTooLarge {
        bytes: u64,
        limit: u64,
    },
    /// A height map whose working set does not fit in the memory budget.
    OverBudget(Box<BudgetExceeded>),
    /// The same column twice on the column line (0-based positions).
    DuplicateColumn {
        first: usize,
        second: usize,
    },
    /// The same header key twice.
    DuplicateKey {
        first_line: usize,
    },
    /// A checksum in the file does not match the data it covers.
    Checksum(Box<ChecksumMismatch>),
    /// An archive entry holding more bytes than the header declares.
    ExtraData {
        expected: u64,
        found: u64,
    },
    /// A value that parses and lies in its physical range but cannot be what was
    /// measured (logged speed far from its set point, tension outside the tester's range).
    Implausible(String),
    /// A web or roller id that the catalog does not list (or cannot, being rejected).
    NotInCatalog(String),
    /// An id that must be unique and is not (catalog ids, test ids).
    DuplicateId(String),
    /// A tree entry that is not a regular file or a folder (symlink, FIFO, socket,
    /// device): reported, never followed or opened.
    NotRegular(String),
    /// A required header key is absent.
    MissingKey,
    /// A required column is absent from the column line.
    MissingColumn,
    /// A number could not be parsed.
    BadNumber(String),
    /// A value outside its physical range (negative tension, wrap angle ∉ (0, 360], …).
    OutOfRange(String),
    /// `format =` names a format or version this program does not read.
    UnknownFormat(String),
    /// A data row with the wrong number of cells.
    Ragged {
        expected: usize,
        found: usize,
    },
    /// Time (or another ordered column) does not increase.
    NonMonotonic,
    /// No data rows.
    EmptyData,
    /// Not a valid zip archive, or an entry is missing or truncated.
    Archive(String),
    /// XML that cannot be parsed or lacks a required element.
    Xml(String),
    /// A legal variant of the format this program does not support.
    Unsupported(String),
    /// The archive holds fewer bytes than the header claims.
    Truncated {
        expected: u64,
        found: u64,
    },
    /// Anything else wrong with a value (e.g. an ID that does not match the folder).
    Invalid(String),
}

impl ErrorKind {
    pub fn over_budget(what: String, needed: u64, budget: u64) -> Self {
        ErrorKind::OverBudget(Box::new(BudgetExceeded {
            what,
            needed,
            budget,
        }))
    }

    pub fn checksum(expected: String, found: String) -> Self {
        ErrorKind::Checksum(Box::new(ChecksumMismatch { expected, found }))
    }
}

impl fmt::Display for ErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ErrorKind::Io(m) => write!(f, "cannot read: {m}"),
            ErrorKind::Encoding { column } => {
                write!(f, "not UTF-8 text: invalid byte at column {column}")
            }
            ErrorKind::LineTooLong { bytes, limit } => {
                write!(f, "line of {bytes} bytes (at most {limit} accepted)")
            }
            ErrorKind::FileTooLarge { bytes, limit } => {
                write!(f, "file of {bytes} bytes (at most {limit} accepted)")
            }
            ErrorKind::OverBudget(b) => write!(
                f,
                "{} needs {} of working memory; the memory budget is {} (--memory-budget)",
                b.what,
                human_bytes(b.needed),
                human_bytes(b.budget)
            ),
            ErrorKind::DuplicateColumn { first, second } => write!(
                f,
                "column appears twice (columns {} and {})",
                first + 1,
                second + 1
            ),
            ErrorKind::DuplicateKey { first_line } => {
                write!(f, "header key appears twice (first on line {first_line})")
            }
            ErrorKind::Checksum(c) => write!(
                f,
                "MD5 checksum mismatch: the file declares {}, the data hash to {}",
                quote(&c.expected),
                quote(&c.found)
            ),
            ErrorKind::ExtraData { expected, found } => write!(
                f,
                "holds {found} bytes, {} more than the {expected} the header declares",
                found - expected.min(found)
            ),
            ErrorKind::Implausible(m) => write!(f, "implausible: {m}"),
            ErrorKind::NotInCatalog(m) => write!(f, "{m}"),
            ErrorKind::DuplicateId(m) => write!(f, "{m}"),
            ErrorKind::NotRegular(m) => write!(f, "{m}: skipped, never opened or followed"),
            ErrorKind::MissingKey => write!(f, "missing required header key"),
            ErrorKind::MissingColumn => write!(f, "missing required column"),
            ErrorKind::BadNumber(s) => write!(f, "not a number: {}", quote(s)),
            ErrorKind::OutOfRange(m) => write!(f, "out of range: {m}"),
            ErrorKind::UnknownFormat(s) => write!(f, "unknown format {}", quote(s)),
            ErrorKind::Ragged { expected, found } => {
                write!(f, "row has {found} cells, expected {expected}")
            }
            ErrorKind::NonMonotonic => write!(f, "values do not increase"),
            ErrorKind::EmptyData => write!(f, "no data rows"),
            ErrorKind::Archive(m) => write!(f, "bad archive: {m}"),
            ErrorKind::Xml(m) => write!(f, "bad XML: {m}"),
            ErrorKind::Unsupported(m) => write!(f, "unsupported: {m}"),
            ErrorKind::Truncated { expected, found } => {
                write!(
                    f,
                    "truncated: header claims {expected} bytes, archive holds {found}"
                )
            }
            ErrorKind::Invalid(m) => write!(f, "{m}"),
        }
    }
}

/// Characters of a bad cell, key or id that a message repeats.
pub const QUOTE_CHARS: usize = 40;

/// `s` in double quotes, cut to [`QUOTE_CHARS`] characters (with its full length named)
/// so that a 10 MB cell never becomes a 10 MB message.
pub fn quote(s: &str) -> String {
    let n = s.chars().count();
    if n <= QUOTE_CHARS {
        format!("{s:?}")
    } else {
        let head: String = s.chars().take(QUOTE_CHARS).collect();
        format!("{:?}... ({n} characters)", head)
    }
}

/// Bytes as a person reads them (decimal units: 1 GB = 10^9 bytes), with the exact count.
pub fn human_bytes(b: u64) -> String {
    let (v, u) = match b {
        0..=9_999 => return format!("{b} bytes"),
        10_000..=9_999_999 => (b as f64 / 1e3, "kB"),
        10_000_000..=9_999_999_999 => (b as f64 / 1e6, "MB"),
        _ => (b as f64 / 1e9, "GB"),
    };
    format!("{v:.1} {u} ({b} bytes)")
}

/// One rejected input, located as precisely as the defect allows.
#[derive(Debug, Clone, PartialEq)]
pub struct IngestError {
    pub path: PathBuf,
    /// 1-based line of a text file (or of main.xml inside an X3P archive).
    pub line: Option<usize>,
    /// Archive entry, for X3P.
    pub entry: Option<String>,
    /// Header key or column name.
    pub field: Option<String>,
    pub kind: ErrorKind,
}

impl IngestError {
    pub fn new(path: &Path, kind: ErrorKind) -> Self {
        Self {
            path: path.to_path_buf(),
            line: None,
            entry: None,
            field: None,
            kind,
        }
    }
    pub fn at_line(mut self, line: usize) -> Self {
        self.line = Some(line);
        self
    }
    pub fn field(mut self, f: &str) -> Self {
        // Field names come from the file's own column line: bounded like a quote.
        self.field = Some(if f.chars().count() > QUOTE_CHARS {
            quote(f)
        } else {
            f.to_string()
        });
        self
    }
    pub fn entry(mut self, e: &str) -> Self {
        self.entry = Some(e.to_string());
        self
    }
}

impl fmt::Display for IngestError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.path.display())?;
        if let Some(e) = &self.entry {
            write!(f, "[{e}]")?;
        }
        if let Some(l) = self.line {
            write!(f, ":{l}")?;
        }
        if let Some(k) = &self.field {
            write!(f, ": {k}")?;
        }
        write!(f, ": {}", self.kind)
    }
}

impl std::error::Error for IngestError {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quotes_are_bounded_and_name_the_length() {
        let long = "7".repeat(10_000_000);
        let q = quote(&long);
        assert!(q.len() < 80, "{q}");
        assert!(q.ends_with("(10000000 characters)"), "{q}");
        assert_eq!(quote("12x"), "\"12x\"");
        let e = IngestError::new(Path::new("f.csv"), ErrorKind::BadNumber(long)).at_line(3);
        assert!(e.to_string().len() < 120, "{e}");
    }

    #[test]
    fn bytes_read_as_a_person_reads_them() {
        assert_eq!(human_bytes(512), "512 bytes");
        assert_eq!(human_bytes(12_000_000_000), "12.0 GB (12000000000 bytes)");
    }
}
