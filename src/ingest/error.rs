//! Ingest errors: every one names the file, and where it applies the line (or archive
//! entry) and the field.

use std::fmt;
use std::path::{Path, PathBuf};

/// What is wrong with an input file.
#[derive(Debug, Clone, PartialEq)]
pub enum ErrorKind {
    Io(String),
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

impl fmt::Display for ErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ErrorKind::Io(m) => write!(f, "cannot read: {m}"),
            ErrorKind::MissingKey => write!(f, "missing required header key"),
            ErrorKind::MissingColumn => write!(f, "missing required column"),
            ErrorKind::BadNumber(s) => write!(f, "not a number: {s:?}"),
            ErrorKind::OutOfRange(m) => write!(f, "out of range: {m}"),
            ErrorKind::UnknownFormat(s) => write!(f, "unknown format {s:?}"),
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
        self.field = Some(f.to_string());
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
