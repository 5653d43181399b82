//! A small column-table builder over arrow + parquet.
//!
//! Every column carries a `unit` entry in its Arrow field metadata ("1" for
//! dimensionless); the file key-value metadata carries whatever the caller adds
//! (program version, inputs). Files are written to `<name>.tmp-<pid>` and renamed, so a
//! reader never sees a half-written table.

use std::collections::HashMap;
use std::fs::File;
use std::io::Write;
use std::path::Path;
use std::sync::Arc;

use arrow_array::{ArrayRef, BooleanArray, Float64Array, Int64Array, RecordBatch, StringArray};
use arrow_schema::{DataType, Field, Schema};
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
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
}

/// Column data. `Option` values become nulls (never NaN).
#[derive(Debug, Clone)]
pub enum ColumnData {
    F64(Vec<Option<f64>>),
    I64(Vec<Option<i64>>),
    Bool(Vec<Option<bool>>),
    Str(Vec<Option<String>>),
}

impl ColumnData {
    fn len(&self) -> usize {
        match self {
            ColumnData::F64(v) => v.len(),
            ColumnData::I64(v) => v.len(),
            ColumnData::Bool(v) => v.len(),
            ColumnData::Str(v) => v.len(),
        }
    }
}

#[derive(Debug, Clone)]
pub struct Column {
    pub name: String,
    /// Unit symbol ("m", "Pa", "m/s", "1" for dimensionless, "" for labels).
    pub unit: String,
    pub description: String,
    pub data: ColumnData,
}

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
            data,
        }
    }
}

/// A named table with file-level metadata.
#[derive(Debug, Clone, Default)]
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

    pub fn meta(&mut self, k: &str, v: &str) -> &mut Self {
        self.metadata.push((k.into(), v.into()));
        self
    }

    fn record_batch(&self) -> Result<RecordBatch, OutputError> {
        let rows = self.columns.first().map_or(0, |c| c.data.len());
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
            if !c.description.is_empty() {
                md.insert("description".to_string(), c.description.clone());
            }
            fields.push(Field::new(&c.name, dt, true).with_metadata(md));
            arrays.push(arr);
        }
        let schema = Arc::new(Schema::new(fields));
        RecordBatch::try_new(schema, arrays).map_err(|e| OutputError::Parquet {
            path: self.name.clone(),
            message: e.to_string(),
        })
    }

    /// Encode as Parquet into any writer (used for in-memory round trips).
    pub fn write_to<W: Write + Send>(&self, w: W, label: &str) -> Result<(), OutputError> {
        let batch = self.record_batch()?;
        let kv: Vec<KeyValue> = self
            .metadata
            .iter()
            .map(|(k, v)| KeyValue::new(k.clone(), v.clone()))
            .collect();
        let props = WriterProperties::builder()
            .set_compression(Compression::SNAPPY)
            .set_key_value_metadata(Some(kv))
            .build();
        let perr = |e: parquet::errors::ParquetError| OutputError::Parquet {
            path: label.to_string(),
            message: e.to_string(),
        };
        let mut writer = ArrowWriter::try_new(w, batch.schema(), Some(props)).map_err(perr)?;
        writer.write(&batch).map_err(perr)?;
        writer.close().map_err(perr)?;
        Ok(())
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use arrow_array::Array;
    use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

    #[test]
    fn round_trip_in_memory_keeps_units_nulls_and_metadata() {
        let mut t = Table::new("demo");
        t.push(Column::f64("h_m", "m", "clearance", vec![1e-6, f64::NAN]))
            .push(Column::i64("n", "1", "", vec![3, 4]))
            .push(Column::str("tag", "", vec![Some("a".into()), None]))
            .meta("inputs", "none");
        let mut buf = Vec::new();
        t.write_to(&mut buf, "mem").unwrap();
        let reader = ParquetRecordBatchReaderBuilder::try_new(bytes_of(buf)).unwrap();
        let kv = reader
            .metadata()
            .file_metadata()
            .key_value_metadata()
            .unwrap()
            .clone();
        assert!(kv.iter().any(|k| k.key == "inputs"));
        let schema = reader.schema().clone();
        assert_eq!(schema.field(0).metadata()["unit"], "m");
        let batch = reader.build().unwrap().next().unwrap().unwrap();
        let h = batch
            .column(0)
            .as_any()
            .downcast_ref::<Float64Array>()
            .unwrap();
        assert_eq!(h.value(0), 1e-6);
        assert!(h.is_null(1), "NaN must be written as null");
    }

    fn bytes_of(v: Vec<u8>) -> ::bytes::Bytes {
        ::bytes::Bytes::from(v)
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
