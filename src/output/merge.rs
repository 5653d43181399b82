//! Merging a run's new rows into the previous generation's tables (polars).
//!
//! Every table row belongs to one *unit* of recomputation: a web or a surface (its
//! `web_id` or `surface_id` column), or, for tables keyed by file (`rejects`), the unit
//! the file's folder names. An incremental run recomputes some units; for each table it
//! reads the previous generation's Parquet file, drops the rows of the recomputed
//! units, appends the new rows and orders the rows by unit (natural order: web2 before
//! web10), keeping the order within a unit. A full run goes through the same ordering,
//! so reused rows end up exactly where a full recomputation puts them.
//!
//! List columns (lists of strings, lists of records) merge like the flat ones: they
//! become polars `List<String>` and `List<Struct>` columns, typed by the new table's
//! declaration even when every row is null or empty, and come back row for row; a
//! previous table whose records have other fields is refused like one with other columns.
//! (The dataset-wide tables, the diagnosis's, are recomputed whole by every run and never
//! merged.)

use std::collections::BTreeSet;
use std::path::Path;

use polars::chunked_array::builder::get_list_builder;
use polars::prelude::{
    polars_bail, BooleanChunked, Column as PlColumn, DataFrame, DataType, IntoSeries, NamedFrom,
    NewChunkedArray, ParquetReader, PolarsResult, SerReader, Series, SortMultipleOptions,
    StructChunked,
};
use thiserror::Error;

use super::parquet::{ColumnData, RecordField, Records, Scalar, ScalarType, Table};

#[derive(Debug, Error)]
pub enum MergeError {
    #[error("table `{table}` has no unit column (web_id, surface_id or file)")]
    NoUnit { table: String },
    #[error("{path}: previous table does not have this version's columns")]
    Schema { path: String },
    #[error("{path}: {message}")]
    Polars { path: String, message: String },
}

/// The column that says which unit a row belongs to.
pub fn unit_column(t: &Table) -> Option<&'static str> {
    ["web_id", "surface_id", "file"]
        .into_iter()
        .find(|k| t.columns.iter().any(|c| c.name == *k))
}

pub use crate::measure::natural_cmp;

fn to_frame(t: &Table) -> Result<DataFrame, MergeError> {
    let perr = |e: polars::prelude::PolarsError| MergeError::Polars {
        path: t.name.clone(),
        message: e.to_string(),
    };
    let rows = t.columns.first().map_or(0, |c| c.data.len());
    let cols: Vec<PlColumn> = t
        .columns
        .iter()
        .map(|c| {
            let name = c.name.as_str().into();
            Ok(match &c.data {
                ColumnData::F64(v) => PlColumn::new(name, v.as_slice()),
                ColumnData::I64(v) => PlColumn::new(name, v.as_slice()),
                ColumnData::Bool(v) => PlColumn::new(name, v.as_slice()),
                ColumnData::Str(v) => PlColumn::new(name, v.as_slice()),
                ColumnData::StrList(v) => str_list_series(name, v).map_err(perr)?.into(),
                ColumnData::Records(r) => records_series(name, r).map_err(perr)?.into(),
            })
        })
        .collect::<Result<_, MergeError>>()?;
    DataFrame::new(rows, cols).map_err(perr)
}

/// Lists of strings as a polars `List<String>` (typed even when no row has a value).
fn str_list_series(
    name: polars::prelude::PlSmallStr,
    v: &[Option<Vec<String>>],
) -> PolarsResult<Series> {
    let values = v.iter().flatten().map(Vec::len).sum();
    let mut b = get_list_builder(&DataType::String, values, v.len(), name);
    for row in v {
        match row {
            Some(l) => {
                let s = Series::new("".into(), l.iter().map(String::as_str).collect::<Vec<_>>());
                b.append_series(&s)?;
            }
            None => b.append_null(),
        }
    }
    Ok(b.finish().into_series())
}

/// Lists of records as a polars `List<Struct>`, one struct field per record field.
fn records_series(name: polars::prelude::PlSmallStr, r: &Records) -> PolarsResult<Series> {
    let all: Vec<&Vec<Scalar>> = r.rows.iter().flatten().flatten().collect();
    let fields: Vec<Series> = r
        .fields
        .iter()
        .enumerate()
        .map(|(j, f)| {
            let n = f.name.as_str().into();
            match f.ty {
                ScalarType::F64 => Series::new(
                    n,
                    all.iter()
                        .map(|x| match &x[j] {
                            Scalar::F64(v) => Some(*v),
                            _ => None,
                        })
                        .collect::<Vec<_>>(),
                ),
                ScalarType::I64 => Series::new(
                    n,
                    all.iter()
                        .map(|x| match &x[j] {
                            Scalar::I64(v) => Some(*v),
                            _ => None,
                        })
                        .collect::<Vec<_>>(),
                ),
                ScalarType::Bool => Series::new(
                    n,
                    all.iter()
                        .map(|x| match &x[j] {
                            Scalar::Bool(v) => Some(*v),
                            _ => None,
                        })
                        .collect::<Vec<_>>(),
                ),
                ScalarType::Str => Series::new(
                    n,
                    all.iter()
                        .map(|x| match &x[j] {
                            Scalar::Str(v) => Some(v.as_str()),
                            _ => None,
                        })
                        .collect::<Vec<_>>(),
                ),
            }
        })
        .collect();
    let flat = StructChunked::from_series("".into(), all.len(), fields.iter())?.into_series();
    let mut b = get_list_builder(flat.dtype(), all.len(), r.rows.len(), name);
    let mut at = 0;
    for row in &r.rows {
        match row {
            Some(l) => {
                b.append_series(&flat.slice(at as i64, l.len()))?;
                at += l.len();
            }
            None => b.append_null(),
        }
    }
    Ok(b.finish().into_series())
}

/// A polars column as [`ColumnData`] of the kind (and, for records, the fields) of
/// `like`.
fn from_polars(c: &PlColumn, like: &ColumnData) -> PolarsResult<ColumnData> {
    Ok(match like {
        ColumnData::F64(_) => ColumnData::F64(c.f64()?.iter().collect()),
        ColumnData::I64(_) => ColumnData::I64(c.i64()?.iter().collect()),
        ColumnData::Bool(_) => ColumnData::Bool(c.bool()?.iter().collect()),
        ColumnData::Str(_) => {
            ColumnData::Str(c.str()?.iter().map(|s| s.map(str::to_string)).collect())
        }
        ColumnData::StrList(_) => ColumnData::StrList(
            c.list()?
                .series_iter()
                .map(|l| {
                    l.map(|s| -> PolarsResult<Vec<String>> {
                        s.str()?
                            .iter()
                            .map(|x| match x {
                                Some(x) => Ok(x.to_string()),
                                None => polars_bail!(ComputeError: "column `{}`: a null in a list of strings", c.name()),
                            })
                            .collect()
                    })
                    .transpose()
                })
                .collect::<PolarsResult<_>>()?,
        ),
        ColumnData::Records(r) => ColumnData::Records(Records {
            fields: r.fields.clone(),
            rows: c
                .list()?
                .series_iter()
                .map(|l| l.map(|s| records_of(&s, &r.fields)).transpose())
                .collect::<PolarsResult<_>>()?,
        }),
    })
}

/// The records of one list (a polars struct series) with the values of `fields`.
fn records_of(s: &Series, fields: &[RecordField]) -> PolarsResult<Vec<Vec<Scalar>>> {
    let st = s.struct_()?;
    let by_name = st.fields_as_series();
    let mut columns = Vec::with_capacity(fields.len());
    for f in fields {
        let Some(v) = by_name.iter().find(|x| x.name().as_str() == f.name) else {
            polars_bail!(ColumnNotFound: "record field `{}`", f.name)
        };
        let values: Vec<Scalar> = match f.ty {
            ScalarType::F64 => v.f64()?.iter().map(Scalar::from).collect(),
            ScalarType::I64 => v.i64()?.iter().map(Scalar::from).collect(),
            ScalarType::Bool => v.bool()?.iter().map(Scalar::from).collect(),
            ScalarType::Str => v.str()?.iter().map(Scalar::from).collect(),
        };
        columns.push(values);
    }
    Ok((0..st.len())
        .map(|i| columns.iter().map(|c| c[i].clone()).collect())
        .collect())
}

/// The [`ColumnData`] kind of a polars type (records without units or descriptions),
/// None for a type no table has.
fn kind_of(dt: &DataType) -> Option<ColumnData> {
    let scalar = |dt: &DataType| match dt {
        DataType::Float64 => Some(ScalarType::F64),
        DataType::Int64 => Some(ScalarType::I64),
        DataType::Boolean => Some(ScalarType::Bool),
        DataType::String => Some(ScalarType::Str),
        _ => None,
    };
    Some(match dt {
        DataType::Float64 => ColumnData::F64(vec![]),
        DataType::Int64 => ColumnData::I64(vec![]),
        DataType::Boolean => ColumnData::Bool(vec![]),
        DataType::String => ColumnData::Str(vec![]),
        DataType::List(inner) => match inner.as_ref() {
            DataType::String => ColumnData::StrList(vec![]),
            DataType::Struct(fields) => ColumnData::Records(Records {
                fields: fields
                    .iter()
                    .map(|f| {
                        Some(RecordField {
                            name: f.name.to_string(),
                            ty: scalar(&f.dtype)?,
                            unit: String::new(),
                            description: String::new(),
                            null_when: None,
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

fn strings(df: &DataFrame, name: &str) -> polars::prelude::PolarsResult<Vec<Option<String>>> {
    Ok(df
        .column(name)?
        .str()?
        .iter()
        .map(|s| s.map(str::to_string))
        .collect())
}

/// `new` merged with the rows of `prev` (a Parquet file of the same table) whose unit
/// is not in `recomputed`, ordered by unit. `unit_of(value)` maps a value of the unit
/// column to its unit.
pub fn merge(
    new: &Table,
    prev: Option<&Path>,
    recomputed: &BTreeSet<String>,
    unit_of: &dyn Fn(&str) -> String,
) -> Result<Table, MergeError> {
    let key = unit_column(new).ok_or_else(|| MergeError::NoUnit {
        table: new.name.clone(),
    })?;
    let label = prev.map_or_else(|| new.name.clone(), |p| p.display().to_string());
    let perr = |e: polars::prelude::PolarsError| MergeError::Polars {
        path: label.clone(),
        message: e.to_string(),
    };
    let mut df = to_frame(new)?;
    if let Some(p) = prev {
        let f = std::fs::File::open(p).map_err(|e| MergeError::Polars {
            path: label.clone(),
            message: e.to_string(),
        })?;
        let old = ParquetReader::new(f).finish().map_err(perr)?;
        let same = old.schema().len() == df.schema().len()
            && old
                .schema()
                .iter()
                .zip(df.schema().iter())
                .all(|((n1, t1), (n2, t2))| n1 == n2 && (t1 == t2 || *t1 == DataType::Null));
        if !same {
            return Err(MergeError::Schema { path: label });
        }
        let keep: Vec<bool> = strings(&old, key)
            .map_err(perr)?
            .iter()
            .map(|u| !recomputed.contains(&unit_of(u.as_deref().unwrap_or(""))))
            .collect();
        let mask = BooleanChunked::from_slice("keep".into(), &keep);
        let old = old.filter(&mask).map_err(perr)?;
        df = old.vstack(&df).map_err(perr)?;
    }
    let units: Vec<String> = strings(&df, key)
        .map_err(perr)?
        .iter()
        .map(|u| unit_of(u.as_deref().unwrap_or("")))
        .collect();
    let mut order: Vec<&String> = units.iter().collect::<BTreeSet<_>>().into_iter().collect();
    order.sort_by(|a, b| natural_cmp(a, b));
    let rank: Vec<i64> = units
        .iter()
        .map(|u| order.binary_search_by(|x| natural_cmp(x, u)).unwrap_or(0) as i64)
        .collect();
    df.with_column(PlColumn::new("__unit_rank".into(), rank))
        .map_err(perr)?;
    let df = df
        .sort(
            ["__unit_rank"],
            SortMultipleOptions::default().with_maintain_order(true),
        )
        .map_err(perr)?;
    let mut out = new.clone();
    for c in &mut out.columns {
        let s = df.column(&c.name).map_err(perr)?;
        c.data = from_polars(s, &c.data).map_err(perr)?;
    }
    Ok(out)
}

/// Rows of a Parquet table as JSON objects keyed by column name (for `--json` when a
/// run had nothing new to compute).
pub fn read_rows_json(path: &Path) -> Result<Vec<serde_json::Value>, MergeError> {
    let label = path.display().to_string();
    let perr = |message: String| MergeError::Polars {
        path: label.clone(),
        message,
    };
    let f = std::fs::File::open(path).map_err(|e| perr(e.to_string()))?;
    let df = ParquetReader::new(f)
        .finish()
        .map_err(|e| perr(e.to_string()))?;
    let mut rows = vec![serde_json::Map::new(); df.height()];
    for c in df.columns() {
        let name = c.name().to_string();
        let kind = kind_of(c.dtype())
            .ok_or_else(|| perr(format!("column `{name}`: unexpected type {}", c.dtype())))?;
        let data = from_polars(c, &kind).map_err(|e| perr(e.to_string()))?;
        for (k, r) in rows.iter_mut().enumerate() {
            r.insert(name.clone(), data.json(k));
        }
    }
    Ok(rows.into_iter().map(serde_json::Value::Object).collect())
}

/// A table built from columns (for tests).
#[cfg(test)]
fn demo(ids: &[&str], v: &[f64]) -> Table {
    use super::parquet::Column;
    let mut t = Table::new("demo");
    t.push(Column::str(
        "web_id",
        "",
        ids.iter().map(|s| Some(s.to_string())).collect(),
    ))
    .push(Column::f64("x_m", "m", "", v.to_vec()));
    t
}

/// A table with a list of strings and a list of records per web (for tests): row k's
/// lists have `n[k]` entries, or none for a negative `n[k]`.
#[cfg(test)]
fn demo_lists(ids: &[&str], n: &[i64]) -> Table {
    use super::parquet::Column;
    let list = |k: usize, f: &dyn Fn(i64) -> Vec<Scalar>| {
        (n[k] >= 0).then(|| (0..n[k]).map(f).collect::<Vec<_>>())
    };
    let fields = vec![
        RecordField {
            name: "name".into(),
            ty: ScalarType::Str,
            unit: "".into(),
            description: "which".into(),
            null_when: None,
        },
        RecordField {
            name: "value_m".into(),
            ty: ScalarType::F64,
            unit: "m".into(),
            description: "how far".into(),
            null_when: Some("odd entries".into()),
        },
        RecordField {
            name: "n".into(),
            ty: ScalarType::I64,
            unit: "1".into(),
            description: "index".into(),
            null_when: None,
        },
        RecordField {
            name: "ok".into(),
            ty: ScalarType::Bool,
            unit: "".into(),
            description: "even".into(),
            null_when: None,
        },
    ];
    let rows = (0..ids.len())
        .map(|k| {
            list(k, &|j| {
                vec![
                    format!("{}·{j}", ids[k]).into(),
                    (j % 2 == 0).then_some(j as f64 * 0.5).into(),
                    j.into(),
                    (j % 2 == 0).into(),
                ]
            })
        })
        .collect();
    let tags = (0..ids.len())
        .map(|k| (n[k] >= 0).then(|| (0..n[k]).map(|j| format!("ü{}-{j}", ids[k])).collect()))
        .collect();
    let mut t = Table::new("demo_lists");
    t.push(Column::str(
        "web_id",
        "",
        ids.iter().map(|s| Some(s.to_string())).collect(),
    ))
    .push(Column::str_list("tags", "tags", tags))
    .push(Column::records(
        "entries",
        "entries",
        Records { fields, rows },
    ));
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn natural_order_of_ids() {
        let mut v = vec!["web10", "web2", "roller1", "web1", "", "web02b"];
        v.sort_by(|a, b| natural_cmp(a, b));
        assert_eq!(v, ["", "roller1", "web1", "web2", "web02b", "web10"]);
    }

    #[test]
    fn merge_replaces_recomputed_units_and_keeps_the_rest_in_place() {
        let dir = std::env::temp_dir().join(format!("webtraction-merge-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let prev = dir.join("demo.parquet");
        let old = demo(&["web1", "web2", "web2", "web10"], &[1.0, 2.0, 2.5, 10.0]);
        old.write_to(std::fs::File::create(&prev).unwrap(), "demo")
            .unwrap();
        // web2 recomputed (now one row), web3 new; web1 and web10 reused.
        let new = demo(&["web3", "web2"], &[3.0, 2.25]);
        let rec: BTreeSet<String> = ["web2", "web3"].iter().map(|s| s.to_string()).collect();
        let m = merge(&new, Some(&prev), &rec, &|s| s.to_string()).unwrap();
        let ids = match &m.columns[0].data {
            ColumnData::Str(v) => v.iter().map(|s| s.clone().unwrap()).collect::<Vec<_>>(),
            _ => unreachable!(),
        };
        assert_eq!(ids, ["web1", "web2", "web3", "web10"]);
        match &m.columns[1].data {
            ColumnData::F64(v) => {
                assert_eq!(v, &[Some(1.0), Some(2.25), Some(3.0), Some(10.0)])
            }
            _ => unreachable!(),
        }
        // Units, descriptions and metadata come from the new table.
        assert_eq!(m.columns[1].unit, "m");
        // A previous table with other columns is refused (the caller recomputes all).
        let mut other = demo(&["web1"], &[1.0]);
        other.columns[1].name = "y_m".into();
        other
            .write_to(std::fs::File::create(&prev).unwrap(), "demo")
            .unwrap();
        assert!(matches!(
            merge(&new, Some(&prev), &rec, &|s| s.to_string()),
            Err(MergeError::Schema { .. })
        ));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn list_columns_merge_row_for_row_with_nulls_and_empty_lists() {
        let dir = std::env::temp_dir().join(format!("webtraction-merge-l-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let prev = dir.join("demo_lists.parquet");
        // web1: three entries, web2: none (null), web10: an empty list.
        let old = demo_lists(&["web1", "web2", "web10"], &[3, -1, 0]);
        old.write_to(std::fs::File::create(&prev).unwrap(), "demo_lists")
            .unwrap();
        // web2 recomputed with two entries, web3 new with no list; every new row null or
        // empty must still give the declared types.
        let new = demo_lists(&["web3", "web2"], &[-1, 2]);
        let rec: BTreeSet<String> = ["web2", "web3"].iter().map(|s| s.to_string()).collect();
        let m = merge(&new, Some(&prev), &rec, &|s| s.to_string()).unwrap();
        let want = demo_lists(&["web1", "web2", "web3", "web10"], &[3, 2, -1, 0]);
        assert_eq!(m.columns, want.columns);
        // A new table whose lists are all null still merges with a previous one.
        let nothing = demo_lists(&["web3"], &[-1]);
        let m = merge(&nothing, Some(&prev), &rec, &|s| s.to_string()).unwrap();
        assert_eq!(
            m.columns,
            demo_lists(&["web1", "web3", "web10"], &[3, -1, 0]).columns
        );
        // --json of a published table with lists: arrays of strings and of objects.
        let rows = read_rows_json(&prev).unwrap();
        assert_eq!(rows[0]["tags"][2], "üweb1-2");
        assert_eq!(rows[0]["entries"][2]["value_m"], 1.0);
        assert!(rows[0]["entries"][1]["value_m"].is_null());
        assert!(rows[1]["entries"].is_null() && rows[1]["tags"].is_null());
        assert_eq!(rows[2]["entries"], serde_json::json!([]));
        assert_eq!(rows, old.json_rows());
        // Records with another field than the previous table's: refused.
        let mut other = demo_lists(&["web2"], &[1]);
        if let ColumnData::Records(r) = &mut other.columns[2].data {
            r.fields[2].name = "m".into();
        }
        assert!(matches!(
            merge(&other, Some(&prev), &rec, &|s| s.to_string()),
            Err(MergeError::Schema { .. })
        ));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
