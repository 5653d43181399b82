//! The lab's text files: `# key = value` header lines, a column line, comma-separated
//! data rows. UTF-8 with or without a byte-order mark; LF or CRLF line endings.
//! Header lines that are not `key = value` (plain `#` comments) are ignored; unknown
//! keys are kept as metadata. A key given twice, a column named twice, a line longer
//! than [`MAX_LINE_BYTES`] and a file larger than [`MAX_TEXT_BYTES`] are errors; a data
//! row is split into at most one cell more than the column line has, so a pathological
//! line costs no more memory than its own bytes.

use std::io::Read;
use std::path::Path;

use super::error::{ErrorKind, IngestError};

/// Largest log or catalog file accepted (bytes): 64 MiB, about a million tester samples.
pub const MAX_TEXT_BYTES: u64 = 64 << 20;

/// Longest line of a log or catalog (bytes).
pub const MAX_LINE_BYTES: usize = 64 << 10;

/// A parsed text file: header keys with their line numbers, the column line, data rows.
#[derive(Debug, Clone)]
pub struct TextFile {
    pub path: std::path::PathBuf,
    /// (key, value, 1-based line).
    pub header: Vec<(String, String, usize)>,
    pub columns: Vec<String>,
    pub columns_line: usize,
    /// Each data row with its 1-based line number. A row with more cells than the
    /// column line is cut after one extra cell; its true count is in `ragged`.
    pub rows: Vec<(usize, Vec<String>)>,
    /// (line, cells found) of rows cut short because they had too many cells.
    pub ragged: Vec<(usize, usize)>,
}

/// Read at most `limit` bytes of a file; a larger file is an error before it is read.
pub fn read_limited(path: &Path, limit: u64) -> Result<Vec<u8>, IngestError> {
    let io = |e: std::io::Error| IngestError::new(path, ErrorKind::Io(e.to_string()));
    let f = std::fs::File::open(path).map_err(io)?;
    let len = f.metadata().map_err(io)?.len();
    if len > limit {
        return Err(IngestError::new(
            path,
            ErrorKind::FileTooLarge { bytes: len, limit },
        ));
    }
    let mut buf = Vec::with_capacity(len as usize);
    f.take(limit + 1).read_to_end(&mut buf).map_err(io)?;
    if buf.len() as u64 > limit {
        return Err(IngestError::new(
            path,
            ErrorKind::FileTooLarge {
                bytes: buf.len() as u64,
                limit,
            },
        ));
    }
    Ok(buf)
}

/// Bytes as UTF-8 text without a byte-order mark; an invalid byte is reported by line
/// and column (in characters), not by byte offset.
pub fn decode_utf8(path: &Path, bytes: Vec<u8>) -> Result<String, IngestError> {
    let text = String::from_utf8(bytes).map_err(|e| {
        let b = e.as_bytes();
        let upto = e.utf8_error().valid_up_to();
        let (line, column) = line_column(&b[..upto]);
        IngestError::new(path, ErrorKind::Encoding { column }).at_line(line)
    })?;
    Ok(match text.strip_prefix('\u{feff}') {
        Some(t) => t.to_string(),
        None => text,
    })
}

/// 1-based line and column (characters) just after `valid`, a valid UTF-8 prefix.
pub fn line_column(valid: &[u8]) -> (usize, usize) {
    let line = valid.iter().filter(|&&b| b == b'\n').count() + 1;
    let start = valid.iter().rposition(|&b| b == b'\n').map_or(0, |k| k + 1);
    let column = std::str::from_utf8(&valid[start..]).map_or(1, |s| s.chars().count() + 1);
    (line, column)
}

/// Read a log or catalog as UTF-8 text (at most [`MAX_TEXT_BYTES`]), stripping a
/// byte-order mark.
pub fn read_text(path: &Path) -> Result<String, IngestError> {
    decode_utf8(path, read_limited(path, MAX_TEXT_BYTES)?)
}

impl TextFile {
    /// Parse `text`; `delimiter` None splits data rows on whitespace.
    pub fn parse(path: &Path, text: &str, delimiter: Option<char>) -> Result<Self, IngestError> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let mut header: Vec<(String, String, usize)> = Vec::new();
        let mut columns: Vec<String> = Vec::new();
        let mut columns_line = 0;
        let mut rows = Vec::new();
        let mut ragged = Vec::new();
        let err = |kind| IngestError::new(path, kind);
        for (k, raw) in text.split('\n').enumerate() {
            let line = k + 1;
            if raw.len() > MAX_LINE_BYTES {
                return Err(err(ErrorKind::LineTooLong {
                    bytes: raw.len(),
                    limit: MAX_LINE_BYTES,
                })
                .at_line(line));
            }
            let l = raw.strip_suffix('\r').unwrap_or(raw);
            let t = l.trim();
            if t.is_empty() {
                continue;
            }
            if let Some(h) = t.strip_prefix('#') {
                if columns_line != 0 || !rows.is_empty() {
                    continue; // comments after the data start carry nothing
                }
                if let Some((key, value)) = h.split_once('=') {
                    let key = key.trim();
                    if let Some((_, _, first)) = header.iter().find(|(k, _, _)| k == key) {
                        return Err(err(ErrorKind::DuplicateKey { first_line: *first })
                            .at_line(line)
                            .field(key));
                    }
                    header.push((key.to_string(), value.trim().to_string(), line));
                }
                continue;
            }
            let max_cells = if columns_line == 0 {
                usize::MAX
            } else {
                columns.len() + 1
            };
            let (cells, found) = match delimiter {
                Some(d) => split_delimited(t, d, max_cells),
                None => {
                    let cells: Vec<String> = t
                        .split_whitespace()
                        .take(max_cells)
                        .map(str::to_string)
                        .collect();
                    let found = if cells.len() == max_cells {
                        t.split_whitespace().count()
                    } else {
                        cells.len()
                    };
                    (cells, found)
                }
            };
            if delimiter.is_some() && columns_line == 0 {
                for (j, c) in cells.iter().enumerate() {
                    if let Some(i) = cells[..j].iter().position(|x| x == c) {
                        return Err(err(ErrorKind::DuplicateColumn {
                            first: i,
                            second: j,
                        })
                        .at_line(line)
                        .field(c));
                    }
                }
                columns = cells;
                columns_line = line;
            } else {
                if found != cells.len() {
                    ragged.push((line, found));
                }
                rows.push((line, cells));
            }
        }
        Ok(Self {
            path: path.to_path_buf(),
            header,
            columns,
            columns_line,
            rows,
            ragged,
        })
    }

    /// Cells found on the row at `line` (its true count when it was cut short).
    pub fn cells_found(&self, line: usize, cells: &[String]) -> usize {
        self.ragged
            .iter()
            .find(|(l, _)| *l == line)
            .map_or(cells.len(), |(_, n)| *n)
    }

    pub fn err(&self, kind: ErrorKind) -> IngestError {
        IngestError::new(&self.path, kind)
    }

    /// Header value of `key` with its line, if present (keys are unique).
    pub fn get(&self, key: &str) -> Option<(&str, usize)> {
        self.header
            .iter()
            .find(|(k, _, _)| k == key)
            .map(|(_, v, l)| (v.as_str(), *l))
    }

    /// A required header value.
    pub fn require(&self, key: &str) -> Result<(&str, usize), IngestError> {
        self.get(key).ok_or_else(|| {
            let e = self.err(ErrorKind::MissingKey).field(key);
            match self.header.first() {
                Some(_) => e,
                None => e.at_line(1),
            }
        })
    }

    /// A required numeric header value.
    pub fn require_f64(&self, key: &str) -> Result<(f64, usize), IngestError> {
        let (v, line) = self.require(key)?;
        parse_f64(v).map(|x| (x, line)).ok_or_else(|| {
            self.err(ErrorKind::BadNumber(v.to_string()))
                .at_line(line)
                .field(key)
        })
    }

    /// An optional numeric header value with a default.
    pub fn f64_or(&self, key: &str, default: f64) -> Result<f64, IngestError> {
        match self.get(key) {
            None => Ok(default),
            Some(_) => self.require_f64(key).map(|(v, _)| v),
        }
    }

    /// A required header number that must satisfy `ok`.
    pub fn require_in(
        &self,
        key: &str,
        ok: impl Fn(f64) -> bool,
        what: &str,
    ) -> Result<f64, IngestError> {
        let (v, line) = self.require_f64(key)?;
        if ok(v) {
            Ok(v)
        } else {
            Err(self
                .err(ErrorKind::OutOfRange(format!("{v} ({what})")))
                .at_line(line)
                .field(key))
        }
    }

    /// Check `format = expected`.
    pub fn require_format(&self, expected: &str) -> Result<(), IngestError> {
        let (v, line) = self.require("format")?;
        if v == expected {
            Ok(())
        } else {
            Err(self
                .err(ErrorKind::UnknownFormat(v.to_string()))
                .at_line(line)
                .field("format"))
        }
    }

    /// Index of each required column, in order.
    pub fn column_indices(&self, names: &[&str]) -> Result<Vec<usize>, IngestError> {
        names
            .iter()
            .map(|n| {
                self.columns.iter().position(|c| c == n).ok_or_else(|| {
                    self.err(ErrorKind::MissingColumn)
                        .at_line(self.columns_line.max(1))
                        .field(n)
                })
            })
            .collect()
    }

    /// Numeric columns `names` of every data row (all rows as long as the column line).
    pub fn numeric_columns(&self, names: &[&str]) -> Result<Vec<Vec<f64>>, IngestError> {
        let idx = self.column_indices(names)?;
        if self.rows.is_empty() {
            return Err(self
                .err(ErrorKind::EmptyData)
                .at_line(self.columns_line.max(1)));
        }
        let mut out = vec![Vec::with_capacity(self.rows.len()); names.len()];
        for (line, cells) in &self.rows {
            if cells.len() != self.columns.len() {
                return Err(self
                    .err(ErrorKind::Ragged {
                        expected: self.columns.len(),
                        found: self.cells_found(*line, cells),
                    })
                    .at_line(*line));
            }
            for (k, &i) in idx.iter().enumerate() {
                let v = parse_f64(&cells[i]).ok_or_else(|| {
                    self.err(ErrorKind::BadNumber(cells[i].clone()))
                        .at_line(*line)
                        .field(names[k])
                })?;
                out[k].push(v);
            }
        }
        Ok(out)
    }

    /// Line number of data row `k`.
    pub fn row_line(&self, k: usize) -> usize {
        self.rows[k].0
    }

    /// Error unless `v` strictly increases; names the first offending row.
    pub fn require_increasing(&self, v: &[f64], column: &str) -> Result<(), IngestError> {
        match v.windows(2).position(|w| w[1] <= w[0]) {
            None => Ok(()),
            Some(k) => Err(self
                .err(ErrorKind::NonMonotonic)
                .at_line(self.row_line(k + 1))
                .field(column)),
        }
    }

    /// Error at the first row where `ok` fails.
    pub fn require_rows(
        &self,
        v: &[f64],
        column: &str,
        ok: impl Fn(f64) -> bool,
        what: &str,
    ) -> Result<(), IngestError> {
        match v.iter().position(|&x| !ok(x)) {
            None => Ok(()),
            Some(k) => Err(self
                .err(ErrorKind::OutOfRange(format!("{} ({what})", v[k])))
                .at_line(self.row_line(k))
                .field(column)),
        }
    }

    /// All header entries as metadata pairs.
    pub fn metadata(&self) -> Vec<(String, String)> {
        self.header
            .iter()
            .map(|(k, v, _)| (k.clone(), v.clone()))
            .collect()
    }
}

/// Split one delimited line into at most `max_cells` cells; double quotes protect
/// delimiters ("" is a literal quote). Returns the cells and the number the line holds.
fn split_delimited(line: &str, d: char, max_cells: usize) -> (Vec<String>, usize) {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut found = 1;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '"' if quoted && chars.peek() == Some(&'"') => {
                if out.len() < max_cells {
                    cur.push('"');
                }
                chars.next();
            }
            '"' => quoted = !quoted,
            c if c == d && !quoted => {
                found += 1;
                if out.len() < max_cells {
                    out.push(std::mem::take(&mut cur).trim().to_string());
                }
            }
            c => {
                if out.len() < max_cells {
                    cur.push(c);
                }
            }
        }
    }
    if out.len() < max_cells {
        out.push(cur.trim().to_string());
    }
    (out, found)
}

/// Parse a finite decimal number (no NaN, no infinity).
pub fn parse_f64(s: &str) -> Option<f64> {
    s.trim().parse::<f64>().ok().filter(|v| v.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crlf_bom_header_and_rows() {
        let t =
            "\u{feff}# format = x/1\r\n# note = a = b\r\n# plain comment\r\na,b\r\n1,2\r\n3,4\r\n";
        let f = TextFile::parse(Path::new("f.csv"), t, Some(',')).unwrap();
        assert_eq!(f.get("format"), Some(("x/1", 1)));
        assert_eq!(f.get("note").unwrap().0, "a = b");
        assert_eq!(f.columns, vec!["a", "b"]);
        let c = f.numeric_columns(&["b"]).unwrap();
        assert_eq!(c[0], vec![2.0, 4.0]);
        assert_eq!(f.row_line(1), 6);
    }

    #[test]
    fn errors_name_line_and_field() {
        let t = "# format = x/1\na,b\n1,2\n3,x\n";
        let f = TextFile::parse(Path::new("f.csv"), t, Some(',')).unwrap();
        let e = f.numeric_columns(&["a", "b"]).unwrap_err();
        assert_eq!(e.to_string(), "f.csv:4: b: not a number: \"x\"");
        let e = f.require("speed").unwrap_err();
        assert_eq!(e.to_string(), "f.csv: speed: missing required header key");
    }

    #[test]
    fn duplicated_columns_and_keys_are_errors() {
        let t = "# format = x/1\na,b,a\n1,2,3\n";
        let e = TextFile::parse(Path::new("f.csv"), t, Some(',')).unwrap_err();
        assert_eq!(
            e.to_string(),
            "f.csv:2: a: column appears twice (columns 1 and 3)"
        );
        let t = "# format = x/1\n# format = x/2\na\n1\n";
        let e = TextFile::parse(Path::new("f.csv"), t, Some(',')).unwrap_err();
        assert_eq!(
            e.to_string(),
            "f.csv:2: format: header key appears twice (first on line 1)"
        );
    }

    #[test]
    fn long_lines_and_wide_rows_cost_bounded_memory() {
        let t = format!("a,b\n{}\n", "1,".repeat(MAX_LINE_BYTES));
        let e = TextFile::parse(Path::new("f.csv"), &t, Some(',')).unwrap_err();
        assert_eq!(e.line, Some(2));
        assert!(matches!(e.kind, ErrorKind::LineTooLong { .. }), "{e}");
        let t = format!("a,b\n{}1\n", "1,".repeat(1000));
        let f = TextFile::parse(Path::new("f.csv"), &t, Some(',')).unwrap();
        assert_eq!(f.rows[0].1.len(), 3, "cut one cell past the column line");
        let e = f.numeric_columns(&["a"]).unwrap_err();
        assert_eq!(e.to_string(), "f.csv:2: row has 1001 cells, expected 2");
    }

    #[test]
    fn invalid_utf8_is_located_by_line_and_column() {
        let mut b = "# format = x\nab\u{e9}c,d\n".as_bytes().to_vec();
        b.extend_from_slice(&[b'x', 0xff, b'\n']);
        let e = decode_utf8(Path::new("f.csv"), b).unwrap_err();
        assert_eq!(
            e.to_string(),
            "f.csv:3: not UTF-8 text: invalid byte at column 2"
        );
    }
}
