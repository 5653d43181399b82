//! Merging a run's new rows into the previous generation's tables (polars).
//!
//! Every table row belongs to one *unit* of recomputation: a web or a surface (its
//! `web_id` or `surface_id` column), or, for tables keyed by file (`rejects`), the unit
//! the file's folder names. An incremental run recomputes some units; for each table it
//! reads the previous generation's Parquet file, drops the rows of the recomputed
//! units, appends the new rows and orders the rows by unit (natural order: web2 before
//! web10), keeping the order within a unit. A full run goes through the same ordering,
//! so reused rows end up exactly where a full recomputation puts them.

use std::cmp::Ordering;
use std::collections::BTreeSet;
use std::path::Path;

use polars::prelude::{
    BooleanChunked, Column as PlColumn, DataFrame, DataType, NewChunkedArray, ParquetReader,
    SerReader, SortMultipleOptions,
};
use thiserror::Error;

use super::parquet::{ColumnData, Table};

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

/// Natural order of ids: digit runs compare as numbers ("web2" < "web10").
pub fn natural_cmp(a: &str, b: &str) -> Ordering {
    fn runs(s: &str) -> Vec<(bool, &str)> {
        let mut out = Vec::new();
        let mut start = 0;
        let b = s.as_bytes();
        for i in 1..=b.len() {
            if i == b.len() || b[i].is_ascii_digit() != b[start].is_ascii_digit() {
                out.push((b[start].is_ascii_digit(), &s[start..i]));
                start = i;
            }
        }
        out
    }
    let (ra, rb) = (runs(a), runs(b));
    for (x, y) in ra.iter().zip(&rb) {
        let o = match (x.0, y.0) {
            (true, true) => {
                let (tx, ty) = (x.1.trim_start_matches('0'), y.1.trim_start_matches('0'));
                tx.len().cmp(&ty.len()).then(tx.cmp(ty))
            }
            _ => x.1.cmp(y.1),
        };
        if o != Ordering::Equal {
            return o;
        }
    }
    ra.len().cmp(&rb.len()).then(a.cmp(b))
}

fn to_frame(t: &Table) -> Result<DataFrame, MergeError> {
    let rows = t.columns.first().map_or(0, |c| col_len(&c.data));
    let cols: Vec<PlColumn> = t
        .columns
        .iter()
        .map(|c| {
            let name = c.name.as_str().into();
            match &c.data {
                ColumnData::F64(v) => PlColumn::new(name, v.as_slice()),
                ColumnData::I64(v) => PlColumn::new(name, v.as_slice()),
                ColumnData::Bool(v) => PlColumn::new(name, v.as_slice()),
                ColumnData::Str(v) => PlColumn::new(name, v.as_slice()),
            }
        })
        .collect();
    DataFrame::new(rows, cols).map_err(|e| MergeError::Polars {
        path: t.name.clone(),
        message: e.to_string(),
    })
}

fn col_len(d: &ColumnData) -> usize {
    match d {
        ColumnData::F64(v) => v.len(),
        ColumnData::I64(v) => v.len(),
        ColumnData::Bool(v) => v.len(),
        ColumnData::Str(v) => v.len(),
    }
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
        c.data = match &c.data {
            ColumnData::F64(_) => ColumnData::F64(s.f64().map_err(perr)?.iter().collect()),
            ColumnData::I64(_) => ColumnData::I64(s.i64().map_err(perr)?.iter().collect()),
            ColumnData::Bool(_) => ColumnData::Bool(s.bool().map_err(perr)?.iter().collect()),
            ColumnData::Str(_) => ColumnData::Str(strings(&df, &c.name).map_err(perr)?),
        };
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
        let values: Vec<serde_json::Value> = match c.dtype() {
            DataType::Float64 => c
                .f64()
                .map_err(|e| perr(e.to_string()))?
                .iter()
                .map(|v| v.map_or(serde_json::Value::Null, |x| x.into()))
                .collect(),
            DataType::Int64 => c
                .i64()
                .map_err(|e| perr(e.to_string()))?
                .iter()
                .map(|v| v.map_or(serde_json::Value::Null, |x| x.into()))
                .collect(),
            DataType::Boolean => c
                .bool()
                .map_err(|e| perr(e.to_string()))?
                .iter()
                .map(|v| v.map_or(serde_json::Value::Null, |x| x.into()))
                .collect(),
            DataType::String => c
                .str()
                .map_err(|e| perr(e.to_string()))?
                .iter()
                .map(|v| v.map_or(serde_json::Value::Null, |x| x.into()))
                .collect(),
            other => return Err(perr(format!("column `{name}`: unexpected type {other}"))),
        };
        for (r, v) in rows.iter_mut().zip(values) {
            r.insert(name.clone(), v);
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
}
