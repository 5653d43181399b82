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
//! Besides the flat kinds (float64, int64, bool, string) a column may hold a list per row:
//! a list of strings (Arrow `List<Utf8>`) or a list of records with a fixed set of typed
//! fields ([`Records`], Arrow `List<Struct<...>>`). Each record field carries its own
//! `unit`, `description` and `null_when` in its Arrow field metadata, and the file's
//! `units` map has an entry `column.field` for it (DuckDB and polars see only the file
//! metadata). A row without a list is a null; an empty list is not.
//!
//! Tables are declared in `output::schema`; the loose [`Column`] constructors remain for
//! code that builds a table by hand.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::Write;
use std::path::Path;
use std::sync::Arc;

use arrow_array::builder::{NullBufferBuilder, OffsetBufferBuilder};
use arrow_array::{
    Array, ArrayRef, BooleanArray, Float64Array, Int64Array, ListArray, RecordBatch, StringArray,
    StructArray,
};
use arrow_schema::{DataType, Field, Fields, Schema};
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
    /// A record of a list-of-records column does not match the column's fields (count,
    /// type, a null in a field declared non-null, a non-finite number).
    #[error("table `{table}`: column `{column}` row {row}: {message}")]
    Record {
        table: String,
        column: String,
        row: usize,
        message: String,
    },
}

/// The type of a field of a record.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScalarType {
    F64,
    I64,
    Bool,
    Str,
}

impl ScalarType {
    /// The name the documentation and [`ColumnData::type_name`] use.
    pub fn name(self) -> &'static str {
        match self {
            ScalarType::F64 => "float64",
            ScalarType::I64 => "int64",
            ScalarType::Bool => "bool",
            ScalarType::Str => "string",
        }
    }

    fn arrow(self) -> DataType {
        match self {
            ScalarType::F64 => DataType::Float64,
            ScalarType::I64 => DataType::Int64,
            ScalarType::Bool => DataType::Boolean,
            ScalarType::Str => DataType::Utf8,
        }
    }

    fn of_arrow(dt: &DataType) -> Option<Self> {
        match dt {
            DataType::Float64 => Some(ScalarType::F64),
            DataType::Int64 => Some(ScalarType::I64),
            DataType::Boolean => Some(ScalarType::Bool),
            DataType::Utf8 => Some(ScalarType::Str),
            _ => None,
        }
    }
}

/// One value of a record field. `Null` only in a field that may be null (never NaN).
#[derive(Debug, Clone, PartialEq)]
pub enum Scalar {
    F64(f64),
    I64(i64),
    Bool(bool),
    Str(String),
    Null,
}

impl Scalar {
    /// The value if it is a float64.
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Scalar::F64(v) => Some(*v),
            _ => None,
        }
    }

    /// The value if it is an int64.
    pub fn as_i64(&self) -> Option<i64> {
        match self {
            Scalar::I64(v) => Some(*v),
            _ => None,
        }
    }

    /// The value if it is a bool.
    pub fn as_bool(&self) -> Option<bool> {
        match self {
            Scalar::Bool(v) => Some(*v),
            _ => None,
        }
    }

    /// The value if it is a string.
    pub fn as_str(&self) -> Option<&str> {
        match self {
            Scalar::Str(v) => Some(v.as_str()),
            _ => None,
        }
    }

    /// The value as JSON (null for a null).
    pub fn json(&self) -> serde_json::Value {
        use serde_json::Value;
        match self {
            Scalar::F64(x) => serde_json::json!(x),
            Scalar::I64(x) => serde_json::json!(x),
            Scalar::Bool(x) => Value::Bool(*x),
            Scalar::Str(x) => Value::String(x.clone()),
            Scalar::Null => Value::Null,
        }
    }

    fn type_name(&self) -> &'static str {
        match self {
            Scalar::F64(_) => "float64",
            Scalar::I64(_) => "int64",
            Scalar::Bool(_) => "bool",
            Scalar::Str(_) => "string",
            Scalar::Null => "null",
        }
    }
}

impl From<f64> for Scalar {
    fn from(x: f64) -> Self {
        Scalar::F64(x)
    }
}
impl From<i64> for Scalar {
    fn from(x: i64) -> Self {
        Scalar::I64(x)
    }
}
impl From<bool> for Scalar {
    fn from(x: bool) -> Self {
        Scalar::Bool(x)
    }
}
impl From<String> for Scalar {
    fn from(x: String) -> Self {
        Scalar::Str(x)
    }
}
impl From<&str> for Scalar {
    fn from(x: &str) -> Self {
        Scalar::Str(x.to_string())
    }
}
impl<T: Into<Scalar>> From<Option<T>> for Scalar {
    fn from(x: Option<T>) -> Self {
        x.map_or(Scalar::Null, Into::into)
    }
}

/// A field of the records of a list-of-records column.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordField {
    pub name: String,
    pub ty: ScalarType,
    /// Unit symbol, as for a column ("" for labels and flags).
    pub unit: String,
    pub description: String,
    /// Why the field may be null; None: it never is.
    pub null_when: Option<String>,
}

/// A list-of-records column: the fields every record has, and per row its records (each
/// one value per field, in the fields' order), None for a row without a list.
#[derive(Debug, Clone, PartialEq)]
pub struct Records {
    pub fields: Vec<RecordField>,
    pub rows: Vec<Option<Vec<Vec<Scalar>>>>,
}

impl Records {
    /// Field `j` of every record of every row, in order (what `get` makes of each value).
    pub fn field_values<'a, T>(
        &'a self,
        j: usize,
        get: fn(&'a Scalar) -> Option<T>,
    ) -> Vec<Option<T>> {
        self.rows
            .iter()
            .flatten()
            .flatten()
            .map(|rec| get(&rec[j]))
            .collect()
    }

    /// Every record matches the fields: one value per field, of the field's type, a null
    /// only where the field may be null, numbers finite. Err: (row, what is wrong).
    pub fn check(&self) -> Result<(), (usize, String)> {
        for (k, row) in self.rows.iter().enumerate() {
            for (j, rec) in row.iter().flatten().enumerate() {
                if rec.len() != self.fields.len() {
                    return Err((
                        k,
                        format!(
                            "record {j} has {} values for {} fields",
                            rec.len(),
                            self.fields.len()
                        ),
                    ));
                }
                for (f, v) in self.fields.iter().zip(rec) {
                    let ok = match (f.ty, v) {
                        (_, Scalar::Null) => f.null_when.is_some(),
                        (ScalarType::F64, Scalar::F64(x)) => x.is_finite(),
                        (ScalarType::I64, Scalar::I64(_))
                        | (ScalarType::Bool, Scalar::Bool(_))
                        | (ScalarType::Str, Scalar::Str(_)) => true,
                        _ => false,
                    };
                    if !ok {
                        let what = match v {
                            Scalar::Null => "null in a field declared non-null".to_string(),
                            Scalar::F64(x) if f.ty == ScalarType::F64 => x.to_string(),
                            _ => format!("a {} value, the field is {}", v.type_name(), f.ty.name()),
                        };
                        return Err((k, format!("record {j} field `{}`: {what}", f.name)));
                    }
                }
            }
        }
        Ok(())
    }
}

/// Column data. `None` values are nulls (never NaN).
#[derive(Debug, Clone, PartialEq)]
pub enum ColumnData {
    F64(Vec<Option<f64>>),
    I64(Vec<Option<i64>>),
    Bool(Vec<Option<bool>>),
    Str(Vec<Option<String>>),
    /// A list of strings per row (Arrow `List<Utf8>`).
    StrList(Vec<Option<Vec<String>>>),
    /// A list of records per row (Arrow `List<Struct<...>>`).
    Records(Records),
}

impl ColumnData {
    pub fn len(&self) -> usize {
        match self {
            ColumnData::F64(v) => v.len(),
            ColumnData::I64(v) => v.len(),
            ColumnData::Bool(v) => v.len(),
            ColumnData::Str(v) => v.len(),
            ColumnData::StrList(v) => v.len(),
            ColumnData::Records(r) => r.rows.len(),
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
            ColumnData::StrList(_) => LIST_OF_STRINGS,
            ColumnData::Records(_) => LIST_OF_RECORDS,
        }
    }

    /// Rows that are null (for a list: rows without a list, not empty lists).
    pub fn null_count(&self) -> usize {
        match self {
            ColumnData::F64(v) => v.iter().filter(|x| x.is_none()).count(),
            ColumnData::I64(v) => v.iter().filter(|x| x.is_none()).count(),
            ColumnData::Bool(v) => v.iter().filter(|x| x.is_none()).count(),
            ColumnData::Str(v) => v.iter().filter(|x| x.is_none()).count(),
            ColumnData::StrList(v) => v.iter().filter(|x| x.is_none()).count(),
            ColumnData::Records(r) => r.rows.iter().filter(|x| x.is_none()).count(),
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
            ColumnData::StrList(v) => ColumnData::StrList(p(v, order)),
            ColumnData::Records(r) => ColumnData::Records(Records {
                fields: r.fields.clone(),
                rows: p(&r.rows, order),
            }),
        }
    }

    /// Row `k` as JSON (null for a null; a list as an array, a record as an object keyed
    /// by field name in field order).
    pub fn json(&self, k: usize) -> serde_json::Value {
        use serde_json::Value;
        match self {
            ColumnData::F64(v) => v[k].map_or(Value::Null, |x| serde_json::json!(x)),
            ColumnData::I64(v) => v[k].map_or(Value::Null, |x| serde_json::json!(x)),
            ColumnData::Bool(v) => v[k].map_or(Value::Null, Value::Bool),
            ColumnData::Str(v) => v[k].clone().map_or(Value::Null, Value::String),
            ColumnData::StrList(v) => v[k].as_ref().map_or(Value::Null, |l| {
                Value::Array(l.iter().cloned().map(Value::String).collect())
            }),
            ColumnData::Records(r) => r.rows[k].as_ref().map_or(Value::Null, |l| {
                Value::Array(
                    l.iter()
                        .map(|rec| {
                            Value::Object(
                                r.fields
                                    .iter()
                                    .zip(rec)
                                    .map(|(f, v)| (f.name.clone(), v.json()))
                                    .collect(),
                            )
                        })
                        .collect(),
                )
            }),
        }
    }
}

/// [`ColumnData::type_name`] of a list of strings.
pub const LIST_OF_STRINGS: &str = "list<string>";
/// [`ColumnData::type_name`] of a list of records (the fields are listed apart).
pub const LIST_OF_RECORDS: &str = "list<struct>";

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
    pub fn str_list(name: &str, description: &str, v: Vec<Option<Vec<String>>>) -> Self {
        Self::new(name, "", description, ColumnData::StrList(v))
    }
    /// A list-of-records column (its units are the fields').
    pub fn records(name: &str, description: &str, r: Records) -> Self {
        Self::new(name, "", description, ColumnData::Records(r))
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
    /// A list-of-strings column by name.
    pub fn str_lists(&self, name: &str) -> Result<&[Option<Vec<String>>], OutputError> {
        match self.column(name).map(|c| &c.data) {
            Some(ColumnData::StrList(v)) => Ok(v),
            _ => Err(self.missing(name, LIST_OF_STRINGS)),
        }
    }
    /// A list-of-records column by name.
    pub fn records(&self, name: &str) -> Result<&Records, OutputError> {
        match self.column(name).map(|c| &c.data) {
            Some(ColumnData::Records(r)) => Ok(r),
            _ => Err(self.missing(name, LIST_OF_RECORDS)),
        }
    }

    /// Column name → unit, as stored in the `units` metadata entry; a field of a list of
    /// records is `column.field`.
    pub fn units(&self) -> BTreeMap<String, String> {
        let mut units = BTreeMap::new();
        for c in &self.columns {
            units.insert(c.name.clone(), c.unit.clone());
            if let ColumnData::Records(r) = &c.data {
                for f in &r.fields {
                    units.insert(format!("{}.{}", c.name, f.name), f.unit.clone());
                }
            }
        }
        units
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
                ColumnData::StrList(v) => str_list_array(v),
                ColumnData::Records(r) => {
                    r.check().map_err(|(row, message)| OutputError::Record {
                        table: self.name.clone(),
                        column: c.name.clone(),
                        row,
                        message,
                    })?;
                    records_array(r)
                }
            };
            let md = field_metadata(&c.unit, &c.description, c.null_when.as_deref());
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

/// The Arrow field metadata of a column or a record field.
fn field_metadata(
    unit: &str,
    description: &str,
    null_when: Option<&str>,
) -> HashMap<String, String> {
    let mut md = HashMap::new();
    md.insert("unit".to_string(), unit.to_string());
    md.insert("description".to_string(), description.to_string());
    if let Some(r) = null_when {
        md.insert("null_when".to_string(), r.to_string());
    }
    md
}

/// The list item field: a list's values are never null (a row without a list is).
fn item_field(dt: DataType) -> Arc<Field> {
    Arc::new(Field::new("item", dt, false))
}

/// Offsets and validity of one list per row.
fn list_layout<T>(rows: &[Option<Vec<T>>]) -> (OffsetBufferBuilder<i32>, NullBufferBuilder) {
    let mut offsets = OffsetBufferBuilder::new(rows.len());
    let mut nulls = NullBufferBuilder::new(rows.len());
    for r in rows {
        offsets.push_length(r.as_ref().map_or(0, Vec::len));
        nulls.append(r.is_some());
    }
    (offsets, nulls)
}

fn str_list_array(rows: &[Option<Vec<String>>]) -> (DataType, ArrayRef) {
    let values: StringArray = rows
        .iter()
        .flatten()
        .flatten()
        .map(|s| Some(s.as_str()))
        .collect();
    list_array(rows, DataType::Utf8, Arc::new(values))
}

/// One list per row over `values` (the rows' items, flattened in order) of type `item`.
fn list_array<T>(
    rows: &[Option<Vec<T>>],
    item: DataType,
    values: ArrayRef,
) -> (DataType, ArrayRef) {
    let (offsets, mut nulls) = list_layout(rows);
    let item = item_field(item);
    let list = ListArray::new(item.clone(), offsets.finish(), values, nulls.finish());
    (DataType::List(item), Arc::new(list))
}

/// The Arrow struct fields of the records, each with its unit in its metadata.
fn record_fields(fields: &[RecordField]) -> Fields {
    fields
        .iter()
        .map(|f| {
            Field::new(&f.name, f.ty.arrow(), f.null_when.is_some()).with_metadata(field_metadata(
                &f.unit,
                &f.description,
                f.null_when.as_deref(),
            ))
        })
        .collect()
}

/// A checked list-of-records column as Arrow `List<Struct<...>>`.
fn records_array(r: &Records) -> (DataType, ArrayRef) {
    let children: Vec<ArrayRef> = r
        .fields
        .iter()
        .enumerate()
        .map(|(j, f)| -> ArrayRef {
            match f.ty {
                ScalarType::F64 => Arc::new(Float64Array::from(r.field_values(j, Scalar::as_f64))),
                ScalarType::I64 => Arc::new(Int64Array::from(r.field_values(j, Scalar::as_i64))),
                ScalarType::Bool => {
                    Arc::new(BooleanArray::from(r.field_values(j, Scalar::as_bool)))
                }
                ScalarType::Str => Arc::new(StringArray::from(r.field_values(j, Scalar::as_str))),
            }
        })
        .collect();
    let fields = record_fields(&r.fields);
    let values = StructArray::new(fields.clone(), children, None);
    list_array(&r.rows, DataType::Struct(fields), Arc::new(values))
}

/// An empty [`ColumnData`] for an Arrow column type, None for a type no table has.
fn empty_data(dt: &DataType) -> Option<ColumnData> {
    Some(match dt {
        DataType::Float64 => ColumnData::F64(vec![]),
        DataType::Int64 => ColumnData::I64(vec![]),
        DataType::Boolean => ColumnData::Bool(vec![]),
        DataType::Utf8 => ColumnData::Str(vec![]),
        DataType::List(item) => match item.data_type() {
            DataType::Utf8 => ColumnData::StrList(vec![]),
            DataType::Struct(fields) if !fields.is_empty() => ColumnData::Records(Records {
                fields: fields
                    .iter()
                    .map(|f| {
                        let md = f.metadata();
                        Some(RecordField {
                            name: f.name().clone(),
                            ty: ScalarType::of_arrow(f.data_type())?,
                            unit: md.get("unit").cloned().unwrap_or_default(),
                            description: md.get("description").cloned().unwrap_or_default(),
                            null_when: md.get("null_when").cloned(),
                        })
                    })
                    .collect::<Option<_>>()?,
                rows: vec![],
            }),
            _ => return None,
        },
        _ => return None,
    })
}

/// Append the rows of Arrow array `a` (of the type [`empty_data`] made `data` for) to
/// `data`.
fn extend_data(data: &mut ColumnData, a: &dyn Array) {
    fn downcast<T: 'static>(a: &dyn Array) -> &T {
        a.as_any().downcast_ref::<T>().expect("schema type")
    }
    fn opt<T>(a: &dyn Array, k: usize, v: impl Fn(usize) -> T) -> Option<T> {
        a.is_valid(k).then(|| v(k))
    }
    /// Each row's list (None for a null row), item `i` of the values made by `item`.
    fn lists<'a, T: 'a>(
        a: &'a ListArray,
        item: impl Fn(usize) -> T + 'a,
    ) -> impl Iterator<Item = Option<Vec<T>>> + 'a {
        let o = a.value_offsets();
        (0..a.len()).map(move |k| {
            opt(a, k, |k| {
                (o[k] as usize..o[k + 1] as usize).map(&item).collect()
            })
        })
    }
    match data {
        ColumnData::F64(v) => {
            let a = downcast::<Float64Array>(a);
            v.extend((0..a.len()).map(|k| opt(a, k, |k| a.value(k))));
        }
        ColumnData::I64(v) => {
            let a = downcast::<Int64Array>(a);
            v.extend((0..a.len()).map(|k| opt(a, k, |k| a.value(k))));
        }
        ColumnData::Bool(v) => {
            let a = downcast::<BooleanArray>(a);
            v.extend((0..a.len()).map(|k| opt(a, k, |k| a.value(k))));
        }
        ColumnData::Str(v) => {
            let a = downcast::<StringArray>(a);
            v.extend((0..a.len()).map(|k| opt(a, k, |k| a.value(k).to_string())));
        }
        ColumnData::StrList(v) => {
            let a = downcast::<ListArray>(a);
            let values = downcast::<StringArray>(a.values().as_ref());
            v.extend(lists(a, |i| values.value(i).to_string()));
        }
        ColumnData::Records(r) => {
            let a = downcast::<ListArray>(a);
            let values = downcast::<StructArray>(a.values().as_ref());
            let cell = |j: usize, i: usize| -> Scalar {
                let c = values.column(j).as_ref();
                if !c.is_valid(i) {
                    return Scalar::Null;
                }
                match r.fields[j].ty {
                    ScalarType::F64 => Scalar::F64(downcast::<Float64Array>(c).value(i)),
                    ScalarType::I64 => Scalar::I64(downcast::<Int64Array>(c).value(i)),
                    ScalarType::Bool => Scalar::Bool(downcast::<BooleanArray>(c).value(i)),
                    ScalarType::Str => Scalar::Str(downcast::<StringArray>(c).value(i).to_string()),
                }
            };
            let n = r.fields.len();
            let rows: Vec<_> = lists(a, |i| (0..n).map(|j| cell(j, i)).collect()).collect();
            r.rows.extend(rows);
        }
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
            let data = empty_data(f.data_type())
                .ok_or_else(|| perr(format!("column `{}`: type {}", f.name(), f.data_type())))?;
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
            extend_data(&mut c.data, a.as_ref());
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

    fn field(name: &str, ty: ScalarType, unit: &str, null_when: Option<&str>) -> RecordField {
        RecordField {
            name: name.into(),
            ty,
            unit: unit.into(),
            description: format!("the {name}"),
            null_when: null_when.map(str::to_string),
        }
    }

    /// Rows: two records with non-ASCII text and a null field, an empty list, no list.
    fn nested() -> Table {
        let fields = vec![
            field("name", ScalarType::Str, "", None),
            field("value", ScalarType::F64, "Pa", None),
            field("ci95_low", ScalarType::F64, "Pa", Some("no covariance")),
            field("iterations", ScalarType::I64, "1", None),
            field("determined", ScalarType::Bool, "", None),
        ];
        let rec = |n: &str, v: f64, lo: Option<f64>, it: i64, d: bool| -> Vec<Scalar> {
            vec![n.into(), v.into(), lo.into(), it.into(), d.into()]
        };
        let mut t = Table::new("nested");
        t.push(Column::str(
            "id",
            "row",
            vec![Some("a".into()), Some("b".into()), Some("c".into())],
        ))
        .push(Column::str_list(
            "confounded_with",
            "other causes",
            vec![
                Some(vec!["β-Müftü".into(), "µ₀ “quoted”".into()]),
                Some(vec![]),
                None,
            ],
        ))
        .push(Column::records(
            "parameters",
            "fitted parameters",
            Records {
                fields,
                rows: vec![
                    Some(vec![
                        rec("σ", 2.5e5, None, 7, true),
                        rec("k_m²", 1e-12, Some(-3.0), -1, false),
                    ]),
                    Some(vec![]),
                    None,
                ],
            },
        ));
        t
    }

    fn nested_bytes() -> ::bytes::Bytes {
        let mut buf = Vec::new();
        nested().write_to(&mut buf, "mem").unwrap();
        ::bytes::Bytes::from(buf)
    }

    #[test]
    fn lists_round_trip_in_memory_with_nulls_empty_lists_and_non_ascii_text() {
        let back = read_from(nested_bytes(), "mem").unwrap();
        let t = nested();
        assert_eq!(back.columns, t.columns);
        let l = back.str_lists("confounded_with").unwrap();
        assert_eq!(l[0].as_ref().unwrap()[0], "β-Müftü");
        assert_eq!((l[1].as_deref(), l[2].as_deref()), (Some(&[][..]), None));
        let r = back.records("parameters").unwrap();
        assert_eq!(r.rows[0].as_ref().unwrap()[1][2], Scalar::F64(-3.0));
        assert_eq!(r.rows[0].as_ref().unwrap()[0][2], Scalar::Null);
        assert_eq!(r.fields[1].unit, "Pa");
        assert_eq!(r.fields[2].null_when.as_deref(), Some("no covariance"));
        assert_eq!(back.column("parameters").unwrap().data.null_count(), 1);
    }

    #[test]
    fn record_fields_carry_their_units_in_the_arrow_field_metadata() {
        let reader = ParquetRecordBatchReaderBuilder::try_new(nested_bytes()).unwrap();
        let schema = reader.schema().clone();
        let DataType::List(item) = schema.field_with_name("parameters").unwrap().data_type() else {
            panic!("parameters is not a list")
        };
        let DataType::Struct(fields) = item.data_type() else {
            panic!("parameters' items are not records")
        };
        let units: Vec<(&str, &str)> = fields
            .iter()
            .map(|f| (f.name().as_str(), f.metadata()["unit"].as_str()))
            .collect();
        assert_eq!(
            units,
            [
                ("name", ""),
                ("value", "Pa"),
                ("ci95_low", "Pa"),
                ("iterations", "1"),
                ("determined", "")
            ]
        );
        assert!(fields[2].is_nullable() && !fields[1].is_nullable());
        let DataType::List(item) = schema
            .field_with_name("confounded_with")
            .unwrap()
            .data_type()
        else {
            panic!("confounded_with is not a list")
        };
        assert_eq!(item.data_type(), &DataType::Utf8);
        // The file's units map names the fields too (what DuckDB and polars can see).
        let units = &schema.metadata()["units"];
        assert!(units.contains(r#""parameters.value":"Pa""#), "{units}");
    }

    #[test]
    fn lists_are_json_arrays_of_strings_and_of_objects() {
        let rows = nested().json_rows();
        assert_eq!(rows[0]["confounded_with"][1], "µ₀ “quoted”");
        assert_eq!(rows[0]["parameters"][0]["value"], 2.5e5);
        assert!(rows[0]["parameters"][0]["ci95_low"].is_null());
        assert_eq!(rows[1]["parameters"], serde_json::json!([]));
        assert!(rows[2]["parameters"].is_null() && rows[2]["confounded_with"].is_null());
    }

    #[test]
    fn a_record_that_does_not_match_its_fields_is_refused() {
        let bad = |k: usize, v: Scalar| {
            let mut t = nested();
            let ColumnData::Records(r) = &mut t.columns[2].data else {
                unreachable!()
            };
            r.rows[0].as_mut().unwrap()[1][k] = v;
            t.write_to(Vec::new(), "mem").unwrap_err().to_string()
        };
        assert!(bad(1, Scalar::Null).contains("`value`: null in a field declared non-null"));
        assert!(bad(1, Scalar::F64(f64::NAN)).contains("`value`: NaN"));
        assert!(
            bad(3, Scalar::F64(1.0)).contains("`iterations`: a float64 value, the field is int64")
        );
        let mut t = nested();
        let ColumnData::Records(r) = &mut t.columns[2].data else {
            unreachable!()
        };
        r.rows[0].as_mut().unwrap()[0].pop();
        let e = t.write_to(Vec::new(), "mem").unwrap_err().to_string();
        assert!(
            e.contains("column `parameters` row 0: record 0 has 4 values for 5 fields"),
            "{e}"
        );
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
