//! The lab's text files: `# key = value` header lines, a column line, comma-separated
//! data rows. UTF-8 with or without a byte-order mark; LF or CRLF line endings.
//! Header lines that are not `key = value` (plain `#` comments) are ignored; unknown
//! keys are kept as metadata.

use std::path::Path;

use super::error::{ErrorKind, IngestError};

/// A parsed text file: header keys with their line numbers, the column line, data rows.
#[derive(Debug, Clone)]
pub struct TextFile {
    pub path: std::path::PathBuf,
    /// (key, value, 1-based line).
    pub header: Vec<(String, String, usize)>,
    pub columns: Vec<String>,
    pub columns_line: usize,
    /// Each data row with its 1-based line number.
    pub rows: Vec<(usize, Vec<String>)>,
}

/// Read a file as UTF-8 text, stripping a byte-order mark.
pub fn read_text(path: &Path) -> Result<String, IngestError> {
    let bytes =
        std::fs::read(path).map_err(|e| IngestError::new(path, ErrorKind::Io(e.to_string())))?;
    let text = String::from_utf8(bytes)
        .map_err(|e| IngestError::new(path, ErrorKind::Invalid(format!("not UTF-8 text ({e})"))))?;
    Ok(match text.strip_prefix('\u{feff}') {
        Some(t) => t.to_string(),
        None => text,
    })
}

impl TextFile {
    /// Parse `text`; `delimiter` None splits data rows on whitespace (height maps).
    pub fn parse(path: &Path, text: &str, delimiter: Option<char>) -> Result<Self, IngestError> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let mut header = Vec::new();
        let mut columns = Vec::new();
        let mut columns_line = 0;
        let mut rows = Vec::new();
        for (k, raw) in text.split('\n').enumerate() {
            let line = k + 1;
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
                    header.push((key.trim().to_string(), value.trim().to_string(), line));
                }
                continue;
            }
            let cells: Vec<String> = match delimiter {
                Some(d) => split_delimited(t, d),
                None => t.split_whitespace().map(str::to_string).collect(),
            };
            if delimiter.is_some() && columns_line == 0 {
                columns = cells;
                columns_line = line;
            } else {
                rows.push((line, cells));
            }
        }
        Ok(Self {
            path: path.to_path_buf(),
            header,
            columns,
            columns_line,
            rows,
        })
    }

    pub fn err(&self, kind: ErrorKind) -> IngestError {
        IngestError::new(&self.path, kind)
    }

    /// Header value of `key` with its line, if present (the last one wins).
    pub fn get(&self, key: &str) -> Option<(&str, usize)> {
        self.header
            .iter()
            .rev()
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
                        found: cells.len(),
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

/// Split one delimited line; double quotes protect delimiters ("" is a literal quote).
fn split_delimited(line: &str, d: char) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '"' if quoted && chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            '"' => quoted = !quoted,
            c if c == d && !quoted => out.push(std::mem::take(&mut cur).trim().to_string()),
            c => cur.push(c),
        }
    }
    out.push(cur.trim().to_string());
    out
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
}
