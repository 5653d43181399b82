//! Tables in memory and as Parquet files (arrow + parquet, zstd).
//!
//! A [`Table`] is a list of typed columns with a unit, a description and, for a column
//! that may hold nulls, the reason it may. Written to Parquet, every column carries
//! `unit`, `description` and `null_when` in its Arrow field metadata; the file carries
//! the table's metadata (provenance, rules) plus a `units` map (JSON, column → unit) in
//! its key-value metadata AND in the Arrow schema metadata, so pyarrow's
//! `schema.metadata`, DuckDB's `parquet_kv_metadata()` and polars'
//! `read_parquet_metadata()` all show them. Files are written to `.<name>.tmp-<pid>` in
//! the target folder and renamed, so a reader never sees a half-written table.
//!
//! Tables are declared in `output::schema`; the loose [`Column`] constructors remain for
//! code that builds a table by hand.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::Write;
use std::path::Path;
use std::sync::Arc;

use arrow_array::{
    Array, ArrayRef, BooleanArray, Float64Array, Int64Array, RecordBatch, StringArray,
};
use arrow_schema::{DataType, Field, Schema};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::arrow::ArrowWriter;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum OutputError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: parquet: {message}")]
    Parquet { path: String, message: String },
    #[error("table `{table}`: column `{column}` has {found} rows, expected {expected}")]
    Ragged {
        table: String,
        column: String,
        expected: usize,
        found: usize,
    },
    /// A column declared without nulls got a non-finite value: a bug in the stage that
    /// produced the row, reported rather than written as null.
    #[error("table `{table}`: column `{column}` is declared non-null but row {row} is {value}")]
    NotFinite {
        table: String,
        column: String,
        row: usize,
        value: f64,
    },
    #[error("table `{table}`: no column `{column}` of type {expected}")]
    MissingColumn {
        table: String,
        column: String,
        expected: &'static str,
    },
}

/// Column data. `None` values are nulls (never NaN).
#[derive(Debug, Clone, PartialEq)]
pub enum ColumnData {
    F64(Vec<Option<f64>>),
    I64(Vec<Option<i64>>),
    Bool(Vec<Option<bool>>),
    Str(Vec<Option<String>>),
}

impl ColumnData {
    pub fn len(&self) -> usize {
        match self {
            ColumnData::F64(v) => v.len(),
            ColumnData::I64(v) => v.len(),
            ColumnData::Bool(v) => v.len(),
            ColumnData::Str(v) => v.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn type_name(&self) -> &'static str {
        match self {
            ColumnData::F64(_) => "float64",
            ColumnData::I64(_) => "int64",
            ColumnData::Bool(_) => "bool",
            ColumnData::Str(_) => "string",
        }
    }

    pub fn null_count(&self) -> usize {
        match self {
            ColumnData::F64(v) => v.iter().filter(|x| x.is_none()).count(),
            ColumnData::I64(v) => v.iter().filter(|x| x.is_none()).count(),
            ColumnData::Bool(v) => v.iter().filter(|x| x.is_none()).count(),
            ColumnData::Str(v) => v.iter().filter(|x| x.is_none()).count(),
        }
    }

    /// The rows in `order`.
    pub fn permuted(&self, order: &[usize]) -> Self {
        fn p<T: Clone>(v: &[T], o: &[usize]) -> Vec<T> {
            o.iter().map(|&k| v[k].clone()).collect()
        }
        match self {
            ColumnData::F64(v) => ColumnData::F64(p(v, order)),
            ColumnData::I64(v) => ColumnData::I64(p(v, order)),
            ColumnData::Bool(v) => ColumnData::Bool(p(v, order)),
            ColumnData::Str(v) => ColumnData::Str(p(v, order)),
        }
    }

    /// Row `k` as JSON (null for a null).
    pub fn json(&self, k: usize) -> serde_json::Value {
        use serde_json::Value;
        match self {
            ColumnData::F64(v) => v[k].map_or(Value::Null, |x| serde_json::json!(x)),
            ColumnData::I64(v) => v[k].map_or(Value::Null, |x| serde_json::json!(x)),
            ColumnData::Bool(v) => v[k].map_or(Value::Null, Value::Bool),
            ColumnData::Str(v) => v[k].clone().map_or(Value::Null, Value::String),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    pub name: String,
    /// Unit symbol ("m", "Pa", "m/s", "1" for dimensionless, "" for labels).
    pub unit: String,
    pub description: String,
    /// Why the column may hold nulls; None: it never does.
    pub null_when: Option<String>,
    pub data: ColumnData,
}

/// The reason given for columns built by hand with the loose constructors below.
pub const UNDECLARED_NULLS: &str = "not declared (column built by hand)";

impl Column {
    pub fn f64(name: &str, unit: &str, description: &str, v: Vec<f64>) -> Self {
        // Non-finite values become nulls: a NaN never reaches a table.
        let data = v.into_iter().map(|x| x.is_finite().then_some(x)).collect();
        Self::new(name, unit, description, ColumnData::F64(data))
    }
    pub fn f64_opt(name: &str, unit: &str, description: &str, v: Vec<Option<f64>>) -> Self {
        let data = v.into_iter().map(|x| x.filter(|a| a.is_finite())).collect();
        Self::new(name, unit, description, ColumnData::F64(data))
    }
    pub fn i64(name: &str, unit: &str, description: &str, v: Vec<i64>) -> Self {
        Self::new(
            name,
            unit,
            description,
            ColumnData::I64(v.into_iter().map(Some).collect()),
        )
    }
    pub fn bool(name: &str, description: &str, v: Vec<bool>) -> Self {
        Self::new(
            name,
            "",
            description,
            ColumnData::Bool(v.into_iter().map(Some).collect()),
        )
    }
    pub fn str(name: &str, description: &str, v: Vec<Option<String>>) -> Self {
        Self::new(name, "", description, ColumnData::Str(v))
    }
    fn new(name: &str, unit: &str, description: &str, data: ColumnData) -> Self {
        Self {
            name: name.into(),
            unit: unit.into(),
            description: description.into(),
            null_when: Some(UNDECLARED_NULLS.into()),
            data,
        }
    }
}

/// A named table with file-level metadata.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Table {
    pub name: String,
    pub columns: Vec<Column>,
    pub metadata: Vec<(String, String)>,
}

impl Table {
    pub fn new(name: &str) -> Self {
        Self {
            name: name.into(),
            columns: Vec::new(),
            metadata: vec![(
                "webtraction.version".into(),
                env!("CARGO_PKG_VERSION").into(),
            )],
        }
    }

    pub fn push(&mut self, c: Column) -> &mut Self {
        self.columns.push(c);
        self
    }

    /// Set a metadata key (replacing an earlier value of the same key).
    pub fn meta(&mut self, k: &str, v: &str) -> &mut Self {
        match self.metadata.iter_mut().find(|(key, _)| key == k) {
            Some(e) => e.1 = v.into(),
            None => self.metadata.push((k.into(), v.into())),
        }
        self
    }

    pub fn get_meta(&self, k: &str) -> Option<&str> {
        self.metadata
            .iter()
            .find(|(key, _)| key == k)
            .map(|(_, v)| v.as_str())
    }

    pub fn rows(&self) -> usize {
        self.columns.first().map_or(0, |c| c.data.len())
    }

    pub fn column(&self, name: &str) -> Option<&Column> {
        self.columns.iter().find(|c| c.name == name)
    }

    fn missing(&self, column: &str, expected: &'static str) -> OutputError {
        OutputError::MissingColumn {
            table: self.name.clone(),
            column: column.into(),
            expected,
        }
    }

    /// A float column by name.
    pub fn f64s(&self, name: &str) -> Result<&[Option<f64>], OutputError> {
        match self.column(name).map(|c| &c.data) {
            Some(ColumnData::F64(v)) => Ok(v),
            _ => Err(self.missing(name, "float64")),
        }
    }
    pub fn i64s(&self, name: &str) -> Result<&[Option<i64>], OutputError> {
        match self.column(name).map(|c| &c.data) {
            Some(ColumnData::I64(v)) => Ok(v),
            _ => Err(self.missing(name, "int64")),
        }
    }
    pub fn bools(&self, name: &str) -> Result<&[Option<bool>], OutputError> {
        match self.column(name).map(|c| &c.data) {
            Some(ColumnData::Bool(v)) => Ok(v),
            _ => Err(self.missing(name, "bool")),
        }
    }
    pub fn strs(&self, name: &str) -> Result<&[Option<String>], OutputError> {
        match self.column(name).map(|c| &c.data) {
            Some(ColumnData::Str(v)) => Ok(v),
            _ => Err(self.missing(name, "string")),
        }
    }

    /// Column name → unit, as stored in the `units` metadata entry.
    pub fn units(&self) -> BTreeMap<String, String> {
        self.columns
            .iter()
            .map(|c| (c.name.clone(), c.unit.clone()))
            .collect()
    }

    /// The file metadata as written: the table's entries plus the `units` map.
    pub fn file_metadata(&self) -> Vec<(String, String)> {
        let mut kv = self.metadata.clone();
        kv.retain(|(k, _)| k != "units");
        kv.push((
            "units".into(),
            serde_json::to_string(&self.units()).unwrap_or_default(),
        ));
        kv
    }

    /// One JSON object per row, keys the column names in column order, values in the
    /// column units (what `--json` prints for this table).
    pub fn json_rows(&self) -> Vec<serde_json::Value> {
        (0..self.rows())
            .map(|k| {
                serde_json::Value::Object(
                    self.columns
                        .iter()
                        .map(|c| (c.name.clone(), c.data.json(k)))
                        .collect(),
                )
            })
            .collect()
    }

    fn record_batch(&self) -> Result<RecordBatch, OutputError> {
        let rows = self.rows();
        let mut fields = Vec::new();
        let mut arrays: Vec<ArrayRef> = Vec::new();
        for c in &self.columns {
            if c.data.len() != rows {
                return Err(OutputError::Ragged {
                    table: self.name.clone(),
                    column: c.name.clone(),
                    expected: rows,
                    found: c.data.len(),
                });
            }
            let (dt, arr): (DataType, ArrayRef) = match &c.data {
                ColumnData::F64(v) => (DataType::Float64, Arc::new(Float64Array::from(v.clone()))),
                ColumnData::I64(v) => (DataType::Int64, Arc::new(Int64Array::from(v.clone()))),
                ColumnData::Bool(v) => (DataType::Boolean, Arc::new(BooleanArray::from(v.clone()))),
                ColumnData::Str(v) => (
                    DataType::Utf8,
                    Arc::new(StringArray::from(
                        v.iter().map(|s| s.as_deref()).collect::<Vec<_>>(),
                    )),
                ),
            };
            let mut md = HashMap::new();
            md.insert("unit".to_string(), c.unit.clone());
            md.insert("description".to_string(), c.description.clone());
            if let Some(r) = &c.null_when {
                md.insert("null_when".to_string(), r.clone());
            }
            // A column without a null reason is declared non-nullable in the schema.
            let nullable = c.null_when.is_some();
            if !nullable && c.data.null_count() > 0 {
                return Err(OutputError::Parquet {
                    path: self.name.clone(),
                    message: format!("column `{}` is declared non-null but has nulls", c.name),
                });
            }
            fields.push(Field::new(&c.name, dt, nullable).with_metadata(md));
            arrays.push(arr);
        }
        let schema_md: HashMap<String, String> = self.file_metadata().into_iter().collect();
        let schema = Arc::new(Schema::new(fields).with_metadata(schema_md));
        RecordBatch::try_new(schema, arrays).map_err(|e| OutputError::Parquet {
            path: self.name.clone(),
            message: e.to_string(),
        })
    }

    /// Encode as Parquet into any writer (used for in-memory round trips).
    pub fn write_to<W: Write + Send>(&self, w: W, label: &str) -> Result<(), OutputError> {
        let batch = self.record_batch()?;
        let kv: Vec<KeyValue> = self
            .file_metadata()
            .into_iter()
            .map(|(k, v)| KeyValue::new(k, v))
            .collect();
        let perr = |e: parquet::errors::ParquetError| OutputError::Parquet {
            path: label.to_string(),
            message: e.to_string(),
        };
        let props = WriterProperties::builder()
            .set_compression(Compression::ZSTD(ZstdLevel::try_new(3).map_err(perr)?))
            .set_key_value_metadata(Some(kv))
            .set_created_by(format!("webtraction {}", env!("CARGO_PKG_VERSION")))
            .build();
        let mut writer = ArrowWriter::try_new(w, batch.schema(), Some(props)).map_err(perr)?;
        writer.write(&batch).map_err(perr)?;
        writer.close().map_err(perr)?;
        Ok(())
    }
}

/// Read a table written by [`Table::write_to`] back: columns with units, descriptions
/// and null reasons, and the file metadata (without the derived `units` entry).
pub fn read_table(path: &Path) -> Result<Table, OutputError> {
    let label = path.display().to_string();
    let f = File::open(path).map_err(|source| OutputError::Io {
        path: label.clone(),
        source,
    })?;
    read_from(f, &label)
}

/// [`read_table`] from any Parquet source (in-memory bytes or a file).
pub fn read_from<R: parquet::file::reader::ChunkReader + 'static>(
    source: R,
    label: &str,
) -> Result<Table, OutputError> {
    let perr = |m: String| OutputError::Parquet {
        path: label.to_string(),
        message: m,
    };
    let builder =
        ParquetRecordBatchReaderBuilder::try_new(source).map_err(|e| perr(e.to_string()))?;
    let metadata: Vec<(String, String)> = builder
        .metadata()
        .file_metadata()
        .key_value_metadata()
        .map(|kv| {
            kv.iter()
                .filter(|k| k.key != "ARROW:schema" && k.key != "units")
                .map(|k| (k.key.clone(), k.value.clone().unwrap_or_default()))
                .collect()
        })
        .unwrap_or_default();
    let schema = builder.schema().clone();
    let name = metadata
        .iter()
        .find(|(k, _)| k == "webtraction.table")
        .map(|(_, v)| v.clone())
        .or_else(|| path_stem(label))
        .unwrap_or_default();
    let mut columns: Vec<Column> = schema
        .fields()
        .iter()
        .map(|f| {
            let md = f.metadata();
            let data = match f.data_type() {
                DataType::Float64 => Ok(ColumnData::F64(vec![])),
                DataType::Int64 => Ok(ColumnData::I64(vec![])),
                DataType::Boolean => Ok(ColumnData::Bool(vec![])),
                DataType::Utf8 => Ok(ColumnData::Str(vec![])),
                other => Err(perr(format!("column `{}`: type {other}", f.name()))),
            }?;
            Ok(Column {
                name: f.name().clone(),
                unit: md.get("unit").cloned().unwrap_or_default(),
                description: md.get("description").cloned().unwrap_or_default(),
                null_when: md.get("null_when").cloned(),
                data,
            })
        })
        .collect::<Result<_, OutputError>>()?;
    let reader = builder.build().map_err(|e| perr(e.to_string()))?;
    for batch in reader {
        let batch = batch.map_err(|e| perr(e.to_string()))?;
        for (c, a) in columns.iter_mut().zip(batch.columns()) {
            let any = a.as_any();
            match &mut c.data {
                ColumnData::F64(v) => {
                    let a = any.downcast_ref::<Float64Array>().expect("schema type");
                    v.extend((0..a.len()).map(|k| a.is_valid(k).then(|| a.value(k))));
                }
                ColumnData::I64(v) => {
                    let a = any.downcast_ref::<Int64Array>().expect("schema type");
                    v.extend((0..a.len()).map(|k| a.is_valid(k).then(|| a.value(k))));
                }
                ColumnData::Bool(v) => {
                    let a = any.downcast_ref::<BooleanArray>().expect("schema type");
                    v.extend((0..a.len()).map(|k| a.is_valid(k).then(|| a.value(k))));
                }
                ColumnData::Str(v) => {
                    let a = any.downcast_ref::<StringArray>().expect("schema type");
                    v.extend((0..a.len()).map(|k| a.is_valid(k).then(|| a.value(k).to_string())));
                }
            }
        }
    }
    Ok(Table {
        name,
        columns,
        metadata,
    })
}

fn path_stem(label: &str) -> Option<String> {
    Path::new(label)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
}

/// Write `table` to `path` atomically.
pub fn write_atomic(table: &Table, path: &Path) -> Result<(), OutputError> {
    let label = path.display().to_string();
    let io = |source| OutputError::Io {
        path: label.clone(),
        source,
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(io)?;
    }
    let file_name = path
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "table.parquet".into());
    let tmp = path.with_file_name(format!(".{file_name}.tmp-{}", std::process::id()));
    let result = (|| {
        let f = File::create(&tmp).map_err(io)?;
        table.write_to(&f, &label)?;
        f.sync_all().map_err(io)?;
        std::fs::rename(&tmp, path).map_err(io)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Write a text file (a report) atomically, as [`write_atomic`] does for tables.
pub fn write_text_atomic(text: &str, path: &Path) -> Result<(), OutputError> {
    let label = path.display().to_string();
    let io = |source| OutputError::Io {
        path: label.clone(),
        source,
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(io)?;
    }
    let file_name = path
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "report".into());
    let tmp = path.with_file_name(format!(".{file_name}.tmp-{}", std::process::id()));
    let result = (|| {
        let mut f = File::create(&tmp).map_err(io)?;
        f.write_all(text.as_bytes()).map_err(io)?;
        f.sync_all().map_err(io)?;
        std::fs::rename(&tmp, path).map_err(io)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    fn demo() -> Table {
        let mut t = Table::new("demo");
        t.push(Column::f64("h_m", "m", "clearance", vec![1e-6, f64::NAN]))
            .push(Column::i64("n", "1", "", vec![3, 4]))
            .push(Column::str("tag", "", vec![Some("a".into()), None]))
            .meta("inputs", "none");
        t
    }

    #[test]
    fn round_trip_in_memory_keeps_units_nulls_and_metadata() {
        let t = demo();
        let mut buf = Vec::new();
        t.write_to(&mut buf, "mem").unwrap();
        let bytes = ::bytes::Bytes::from(buf);
        let reader = ParquetRecordBatchReaderBuilder::try_new(bytes.clone()).unwrap();
        let kv = reader
            .metadata()
            .file_metadata()
            .key_value_metadata()
            .unwrap()
            .clone();
        assert!(kv.iter().any(|k| k.key == "inputs"));
        let units = kv.iter().find(|k| k.key == "units").unwrap();
        assert_eq!(
            units.value.as_deref(),
            Some(r#"{"h_m":"m","n":"1","tag":""}"#)
        );
        let schema = reader.schema().clone();
        assert_eq!(schema.field(0).metadata()["unit"], "m");
        // The file metadata is in the Arrow schema too (pyarrow's schema.metadata).
        assert_eq!(schema.metadata()["inputs"], "none");
        assert!(schema.metadata().contains_key("units"));
        let back = read_from(bytes, "mem").unwrap();
        assert_eq!(back.f64s("h_m").unwrap(), &[Some(1e-6), None][..]);
        assert_eq!(back.strs("tag").unwrap()[1], None);
        assert_eq!(back.column("n").unwrap().unit, "1");
        assert_eq!(back.get_meta("inputs"), Some("none"));
    }

    #[test]
    fn compression_is_zstd() {
        let mut buf = Vec::new();
        demo().write_to(&mut buf, "mem").unwrap();
        let reader = ParquetRecordBatchReaderBuilder::try_new(::bytes::Bytes::from(buf)).unwrap();
        let col = reader.metadata().row_group(0).column(0);
        assert!(matches!(col.compression(), Compression::ZSTD(_)));
    }

    #[test]
    fn json_rows_use_column_names_and_nulls() {
        let rows = demo().json_rows();
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[0]["h_m"], 1e-6);
        assert!(rows[1]["h_m"].is_null() && rows[1]["tag"].is_null());
        let keys: Vec<&String> = rows[0].as_object().unwrap().keys().collect();
        assert_eq!(keys, ["h_m", "n", "tag"], "column order");
    }

    #[test]
    fn ragged_table_is_rejected() {
        let mut t = Table::new("bad");
        t.push(Column::f64("a", "1", "", vec![1.0]))
            .push(Column::f64("b", "1", "", vec![1.0, 2.0]));
        let e = t.write_to(Vec::new(), "mem").unwrap_err();
        assert!(e.to_string().contains("column `b` has 2 rows, expected 1"));
    }
}
