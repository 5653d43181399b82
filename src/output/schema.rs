//! Table declarations: one [`TableDef`] per table, one line per column.
//!
//! A column is declared once with its name, type, unit, description, the reason it may
//! be null (if it may) and how to get its value from a row. The same declaration builds
//! the table (`TableDef::build`, rows sorted by the table's key), documents it
//! (`TableDef::doc`, rendered into `docs/tables.md` by [`markdown`]) and names the JSON
//! keys of `--json` outputs. A non-finite value in a column declared non-null is an
//! error, not a silent null.
//!
//! A column may also hold a list per row: strings ([`str_list`]) or records of declared
//! fields ([`record_list`], each field a [`FieldDef`] with its own type, unit,
//! description and null reason). List columns cannot be part of a table's key.

use std::cmp::Ordering;

use super::parquet::{
    Column, ColumnData, OutputError, RecordField, Records, Scalar, ScalarType, Table,
    LIST_OF_RECORDS, LIST_OF_STRINGS,
};
use super::provenance::Provenance;

/// A record of a list-of-records column: one value per declared field, in the fields'
/// order (`Scalar::Null` only in a field declared with a null reason; a non-finite
/// number there is a null too).
pub type Record = Vec<Scalar>;

/// One field of the records of a list-of-records column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FieldDef {
    pub name: &'static str,
    pub ty: ScalarType,
    /// Unit symbol, as for a column ("" for labels and flags).
    pub unit: &'static str,
    pub description: &'static str,
    /// When the field is null; None: never.
    pub null_when: Option<&'static str>,
}

impl FieldDef {
    const fn new(
        name: &'static str,
        ty: ScalarType,
        unit: &'static str,
        description: &'static str,
        null_when: Option<&'static str>,
    ) -> Self {
        Self {
            name,
            ty,
            unit,
            description,
            null_when,
        }
    }
    /// A non-null float field.
    pub const fn f64(name: &'static str, unit: &'static str, d: &'static str) -> Self {
        Self::new(name, ScalarType::F64, unit, d, None)
    }
    /// A float field that is null when `null_when` says.
    pub const fn opt_f64(
        name: &'static str,
        unit: &'static str,
        d: &'static str,
        null_when: &'static str,
    ) -> Self {
        Self::new(name, ScalarType::F64, unit, d, Some(null_when))
    }
    pub const fn i64(name: &'static str, unit: &'static str, d: &'static str) -> Self {
        Self::new(name, ScalarType::I64, unit, d, None)
    }
    pub const fn opt_i64(
        name: &'static str,
        unit: &'static str,
        d: &'static str,
        null_when: &'static str,
    ) -> Self {
        Self::new(name, ScalarType::I64, unit, d, Some(null_when))
    }
    pub const fn bool(name: &'static str, d: &'static str) -> Self {
        Self::new(name, ScalarType::Bool, "", d, None)
    }
    pub const fn str(name: &'static str, d: &'static str) -> Self {
        Self::new(name, ScalarType::Str, "", d, None)
    }
    pub const fn opt_str(name: &'static str, d: &'static str, null_when: &'static str) -> Self {
        Self::new(name, ScalarType::Str, "", d, Some(null_when))
    }

    fn field(&self) -> RecordField {
        RecordField {
            name: self.name.into(),
            ty: self.ty,
            unit: self.unit.into(),
            description: self.description.into(),
            null_when: self.null_when.map(str::to_string),
        }
    }
}

/// How to read a column's value from a row of type `R`.
pub enum Get<R> {
    F64(fn(&R) -> f64),
    OptF64(fn(&R) -> Option<f64>),
    I64(fn(&R) -> i64),
    OptI64(fn(&R) -> Option<i64>),
    Bool(fn(&R) -> bool),
    Str(fn(&R) -> String),
    OptStr(fn(&R) -> Option<String>),
    StrList(fn(&R) -> Vec<String>),
    OptStrList(fn(&R) -> Option<Vec<String>>),
    /// The records of the row, one value per field of the column's `fields`.
    Records(fn(&R) -> Vec<Record>),
    OptRecords(fn(&R) -> Option<Vec<Record>>),
}

impl<R> Get<R> {
    fn type_name(&self) -> &'static str {
        match self {
            Get::F64(_) | Get::OptF64(_) => "float64",
            Get::I64(_) | Get::OptI64(_) => "int64",
            Get::Bool(_) => "bool",
            Get::Str(_) | Get::OptStr(_) => "string",
            Get::StrList(_) | Get::OptStrList(_) => LIST_OF_STRINGS,
            Get::Records(_) | Get::OptRecords(_) => LIST_OF_RECORDS,
        }
    }
    fn optional(&self) -> bool {
        matches!(
            self,
            Get::OptF64(_)
                | Get::OptI64(_)
                | Get::OptStr(_)
                | Get::OptStrList(_)
                | Get::OptRecords(_)
        )
    }
    fn is_list(&self) -> bool {
        matches!(
            self,
            Get::StrList(_) | Get::OptStrList(_) | Get::Records(_) | Get::OptRecords(_)
        )
    }
}

/// One column of a table declaration.
pub struct Col<R> {
    pub name: &'static str,
    /// Unit symbol ("m", "Pa", "m/s", "1" dimensionless, "" for labels and flags).
    pub unit: &'static str,
    pub description: &'static str,
    /// When the column is null, for an optional getter; None for a non-null column.
    pub null_when: Option<&'static str>,
    pub get: Get<R>,
    /// The fields of a list-of-records column; empty for every other kind.
    pub fields: &'static [FieldDef],
}

/// A non-null float column.
pub fn f64<R>(name: &'static str, unit: &'static str, d: &'static str, g: fn(&R) -> f64) -> Col<R> {
    col(name, unit, d, None, Get::F64(g))
}
/// A float column that is null when `null_when` says.
pub fn opt_f64<R>(
    name: &'static str,
    unit: &'static str,
    d: &'static str,
    null_when: &'static str,
    g: fn(&R) -> Option<f64>,
) -> Col<R> {
    col(name, unit, d, Some(null_when), Get::OptF64(g))
}
/// A non-null integer column (counts have unit "1").
pub fn i64<R>(name: &'static str, unit: &'static str, d: &'static str, g: fn(&R) -> i64) -> Col<R> {
    col(name, unit, d, None, Get::I64(g))
}
pub fn opt_i64<R>(
    name: &'static str,
    unit: &'static str,
    d: &'static str,
    null_when: &'static str,
    g: fn(&R) -> Option<i64>,
) -> Col<R> {
    col(name, unit, d, Some(null_when), Get::OptI64(g))
}
pub fn bool<R>(name: &'static str, d: &'static str, g: fn(&R) -> bool) -> Col<R> {
    col(name, "", d, None, Get::Bool(g))
}
/// A non-null text column.
pub fn str<R>(name: &'static str, d: &'static str, g: fn(&R) -> String) -> Col<R> {
    col(name, "", d, None, Get::Str(g))
}
pub fn opt_str<R>(
    name: &'static str,
    d: &'static str,
    null_when: &'static str,
    g: fn(&R) -> Option<String>,
) -> Col<R> {
    col(name, "", d, Some(null_when), Get::OptStr(g))
}
/// A non-null list of strings per row (an empty list is not a null).
pub fn str_list<R>(name: &'static str, d: &'static str, g: fn(&R) -> Vec<String>) -> Col<R> {
    col(name, "", d, None, Get::StrList(g))
}
/// A list of strings per row, null (no list) when `null_when` says.
pub fn opt_str_list<R>(
    name: &'static str,
    d: &'static str,
    null_when: &'static str,
    g: fn(&R) -> Option<Vec<String>>,
) -> Col<R> {
    col(name, "", d, Some(null_when), Get::OptStrList(g))
}
/// A non-null list of records per row, each record one value per field of `fields`
/// (the units are the fields').
pub fn record_list<R>(
    name: &'static str,
    d: &'static str,
    fields: &'static [FieldDef],
    g: fn(&R) -> Vec<Record>,
) -> Col<R> {
    Col {
        fields,
        ..col(name, "", d, None, Get::Records(g))
    }
}
/// A list of records per row, null (no list) when `null_when` says.
pub fn opt_record_list<R>(
    name: &'static str,
    d: &'static str,
    null_when: &'static str,
    fields: &'static [FieldDef],
    g: fn(&R) -> Option<Vec<Record>>,
) -> Col<R> {
    Col {
        fields,
        ..col(name, "", d, Some(null_when), Get::OptRecords(g))
    }
}

fn col<R>(
    name: &'static str,
    unit: &'static str,
    description: &'static str,
    null_when: Option<&'static str>,
    get: Get<R>,
) -> Col<R> {
    Col {
        name,
        unit,
        description,
        null_when,
        get,
        fields: &[],
    }
}

/// The records of one row, with a non-finite number in a field that may be null made a
/// null (as for an optional float column).
fn clean_records(fields: &[FieldDef], mut recs: Vec<Record>) -> Vec<Record> {
    for rec in &mut recs {
        for (f, v) in fields.iter().zip(rec.iter_mut()) {
            if f.null_when.is_some() && matches!(v, Scalar::F64(x) if !x.is_finite()) {
                *v = Scalar::Null;
            }
        }
    }
    recs
}

/// Which provenance entries a table carries besides the common ones.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Inputs {
    /// Hashes of the inputs under these dataset-relative prefixes ("" = all).
    Prefixes(&'static [&'static str]),
}

/// The declaration of one table.
pub struct TableDef<R> {
    pub name: &'static str,
    /// What one row is.
    pub about: &'static str,
    /// Sort key (column names); rows are written in this order and the key is unique.
    pub key: &'static [&'static str],
    /// Which input files the table is computed from (their SHA-256 go into the metadata).
    pub inputs: Inputs,
    pub cols: Vec<Col<R>>,
}

impl<R> TableDef<R> {
    /// The table of `rows`, sorted by key, with the provenance in its metadata.
    pub fn build(&self, rows: &[R], prov: &Provenance) -> Result<Table, OutputError> {
        let mut columns = Vec::with_capacity(self.cols.len());
        for c in &self.cols {
            let data = match c.get {
                Get::F64(g) => {
                    let mut v = Vec::with_capacity(rows.len());
                    for (k, r) in rows.iter().enumerate() {
                        let x = g(r);
                        if !x.is_finite() {
                            return Err(OutputError::NotFinite {
                                table: self.name.into(),
                                column: c.name.into(),
                                row: k,
                                value: x,
                            });
                        }
                        v.push(Some(x));
                    }
                    ColumnData::F64(v)
                }
                // A non-finite optional value is a null (its reason says when).
                Get::OptF64(g) => ColumnData::F64(
                    rows.iter()
                        .map(|r| g(r).filter(|x| x.is_finite()))
                        .collect(),
                ),
                Get::I64(g) => ColumnData::I64(rows.iter().map(|r| Some(g(r))).collect()),
                Get::OptI64(g) => ColumnData::I64(rows.iter().map(g).collect()),
                Get::Bool(g) => ColumnData::Bool(rows.iter().map(|r| Some(g(r))).collect()),
                Get::Str(g) => ColumnData::Str(rows.iter().map(|r| Some(g(r))).collect()),
                Get::OptStr(g) => ColumnData::Str(rows.iter().map(g).collect()),
                Get::StrList(g) => ColumnData::StrList(rows.iter().map(|r| Some(g(r))).collect()),
                Get::OptStrList(g) => ColumnData::StrList(rows.iter().map(g).collect()),
                Get::Records(_) | Get::OptRecords(_) => {
                    let of = |r: &R| match c.get {
                        Get::Records(g) => Some(g(r)),
                        Get::OptRecords(g) => g(r),
                        _ => unreachable!("a records getter"),
                    };
                    let records = Records {
                        fields: c.fields.iter().map(FieldDef::field).collect(),
                        rows: rows
                            .iter()
                            .map(|r| of(r).map(|l| clean_records(c.fields, l)))
                            .collect(),
                    };
                    records
                        .check()
                        .map_err(|(row, message)| OutputError::Record {
                            table: self.name.into(),
                            column: c.name.into(),
                            row,
                            message,
                        })?;
                    ColumnData::Records(records)
                }
            };
            columns.push(Column {
                name: c.name.into(),
                unit: c.unit.into(),
                description: c.description.into(),
                null_when: c.null_when.map(str::to_string),
                data,
            });
        }
        let order = sort_order(&columns, self.key, rows.len());
        for c in &mut columns {
            c.data = c.data.permuted(&order);
        }
        let mut t = Table::new(self.name);
        t.columns = columns;
        t.meta("webtraction.table", self.name);
        t.meta(
            "webtraction.key",
            &serde_json::to_string(self.key).unwrap_or_default(),
        );
        let Inputs::Prefixes(p) = self.inputs;
        prov.apply(&mut t, p);
        Ok(t)
    }

    /// The declaration without rows, for the documentation.
    pub fn doc(&self) -> TableDoc {
        TableDoc {
            name: self.name,
            about: self.about,
            key: self.key,
            inputs: self.inputs,
            columns: self
                .cols
                .iter()
                .map(|c| ColumnDoc {
                    name: c.name,
                    type_name: c.get.type_name(),
                    unit: c.unit,
                    description: c.description,
                    null_when: c.null_when,
                    fields: c
                        .fields
                        .iter()
                        .map(|f| ColumnDoc {
                            name: f.name,
                            type_name: f.ty.name(),
                            unit: f.unit,
                            description: f.description,
                            null_when: f.null_when,
                            fields: vec![],
                        })
                        .collect(),
                })
                .collect(),
        }
    }

    /// Declarations must be consistent: unique names, key columns exist and are not
    /// lists, an optional getter has a reason and a plain one has none; a list of records
    /// has fields (unique names without a `.`, each described) and only it has fields.
    /// Checked by the tests for every table.
    pub fn check(&self) -> Result<(), String> {
        let mut names: Vec<&str> = self.cols.iter().map(|c| c.name).collect();
        for k in self.key {
            match self.cols.iter().find(|c| c.name == *k) {
                None => return Err(format!("{}: key column `{k}` is not declared", self.name)),
                Some(c) if c.get.is_list() => {
                    return Err(format!("{}: key column `{k}` is a list", self.name))
                }
                Some(_) => {}
            }
        }
        for c in &self.cols {
            if c.get.optional() != c.null_when.is_some() {
                return Err(format!(
                    "{}.{}: null reason and getter disagree",
                    self.name, c.name
                ));
            }
            if c.description.is_empty() {
                return Err(format!("{}.{}: no description", self.name, c.name));
            }
            let records = matches!(c.get, Get::Records(_) | Get::OptRecords(_));
            if records == c.fields.is_empty() {
                return Err(format!(
                    "{}.{}: {}",
                    self.name,
                    c.name,
                    if records {
                        "a list of records without fields"
                    } else {
                        "fields on a column that is not a list of records"
                    }
                ));
            }
            let mut fields: Vec<&str> = c.fields.iter().map(|f| f.name).collect();
            for f in c.fields {
                if f.name.is_empty() || f.name.contains('.') {
                    return Err(format!(
                        "{}.{}: field name `{}` is empty or has a `.`",
                        self.name, c.name, f.name
                    ));
                }
                if f.description.is_empty() {
                    return Err(format!(
                        "{}.{}.{}: no description",
                        self.name, c.name, f.name
                    ));
                }
            }
            fields.sort_unstable();
            if let Some(w) = fields.windows(2).find(|w| w[0] == w[1]) {
                return Err(format!(
                    "{}.{}: field `{}` declared twice",
                    self.name, c.name, w[0]
                ));
            }
        }
        names.sort_unstable();
        if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
            return Err(format!("{}: column `{}` declared twice", self.name, w[0]));
        }
        Ok(())
    }
}

/// Row order by the key columns: text in natural order (web2 before web10), numbers
/// ascending, nulls first; ties keep the input order.
fn sort_order(columns: &[Column], key: &[&str], rows: usize) -> Vec<usize> {
    let keys: Vec<&ColumnData> = key
        .iter()
        .filter_map(|k| columns.iter().find(|c| c.name == *k).map(|c| &c.data))
        .collect();
    let mut order: Vec<usize> = (0..rows).collect();
    order.sort_by(|&a, &b| {
        for d in &keys {
            let o = match d {
                ColumnData::F64(v) => cmp_opt(&v[a], &v[b], |x, y| x.total_cmp(y)),
                ColumnData::I64(v) => cmp_opt(&v[a], &v[b], Ord::cmp),
                ColumnData::Bool(v) => cmp_opt(&v[a], &v[b], Ord::cmp),
                ColumnData::Str(v) => cmp_opt(&v[a], &v[b], |x, y| natural_cmp(x, y)),
                // Never a key (TableDef::check).
                ColumnData::StrList(_) | ColumnData::Records(_) => Ordering::Equal,
            };
            if o != Ordering::Equal {
                return o;
            }
        }
        Ordering::Equal
    });
    order
}

fn cmp_opt<T>(a: &Option<T>, b: &Option<T>, f: impl Fn(&T, &T) -> Ordering) -> Ordering {
    match (a, b) {
        (None, None) => Ordering::Equal,
        (None, Some(_)) => Ordering::Less,
        (Some(_), None) => Ordering::Greater,
        (Some(x), Some(y)) => f(x, y),
    }
}

pub use crate::measure::natural_cmp;

/// A column's documentation (or a record field's).
#[derive(Debug, Clone, PartialEq)]
pub struct ColumnDoc {
    pub name: &'static str,
    pub type_name: &'static str,
    pub unit: &'static str,
    pub description: &'static str,
    pub null_when: Option<&'static str>,
    /// The fields of a list of records; empty for every other column.
    pub fields: Vec<ColumnDoc>,
}

/// A table's documentation (its declaration without the getters).
#[derive(Debug, Clone, PartialEq)]
pub struct TableDoc {
    pub name: &'static str,
    pub about: &'static str,
    pub key: &'static [&'static str],
    pub inputs: Inputs,
    pub columns: Vec<ColumnDoc>,
}

fn cell(s: &str) -> String {
    s.replace('|', "\\|")
}

/// `docs/tables.md` from the declarations: every table, every column with type, unit,
/// when it is null and what it means (a list of records followed by one line per field,
/// `column.field`), and the metadata every file carries.
pub fn markdown(tables: &[TableDoc], intro: &str, metadata: &[(&str, &str)]) -> String {
    let mut s = String::new();
    s.push_str("# Tables\n\n");
    s.push_str(intro.trim_end());
    s.push_str("\n\n");
    s.push_str("| table | one row is | sorted by |\n|---|---|---|\n");
    for t in tables {
        s.push_str(&format!(
            "| [`{}`](#{}) | {} | {} |\n",
            t.name,
            t.name,
            cell(t.about),
            if t.key.is_empty() {
                "— (the order stated)".to_string()
            } else {
                t.key.join(", ")
            }
        ));
    }
    s.push_str("\n## File metadata (every table)\n\n| key | value |\n|---|---|\n");
    for (k, v) in metadata {
        s.push_str(&format!("| `{k}` | {} |\n", cell(v)));
    }
    for t in tables {
        s.push_str(&format!("\n## {}\n\n{}", t.name, t.about));
        if t.key.is_empty() {
            s.push_str(
                " No sort key (`webtraction.key` is `[]`): the rows keep the order stated. ",
            );
        } else {
            s.push_str(&format!(
                " Sorted by {}. ",
                t.key
                    .iter()
                    .map(|k| format!("`{k}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        }
        let Inputs::Prefixes(p) = t.inputs;
        let inputs = if p == [""] {
            "every input file".to_string()
        } else {
            p.iter()
                .map(|x| format!("`{x}`"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        s.push_str(&format!("`inputs.sha256` covers: {inputs}.\n\n"));
        s.push_str("| column | type | unit | null when | description |\n|---|---|---|---|---|\n");
        let line = |name: &str, c: &ColumnDoc| {
            let unit = match c.unit {
                "" => "—".to_string(),
                u => format!("`{u}`"),
            };
            format!(
                "| `{}` | {} | {} | {} | {} |\n",
                name,
                c.type_name,
                unit,
                cell(c.null_when.unwrap_or("never")),
                cell(c.description)
            )
        };
        for c in &t.columns {
            s.push_str(&line(c.name, c));
            for f in &c.fields {
                s.push_str(&line(&format!("{}.{}", c.name, f.name), f));
            }
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Row {
        id: String,
        v: f64,
        o: Option<f64>,
    }

    fn def() -> TableDef<Row> {
        TableDef {
            name: "demo",
            about: "one demo row",
            key: &["id"],
            inputs: Inputs::Prefixes(&[""]),
            cols: vec![
                str("id", "row id", |r: &Row| r.id.clone()),
                f64("v_m", "m", "a length", |r: &Row| r.v),
                opt_f64("o_Pa", "Pa", "a pressure", "not measured", |r: &Row| r.o),
            ],
        }
    }

    fn row(id: &str, v: f64, o: Option<f64>) -> Row {
        Row {
            id: id.into(),
            v,
            o,
        }
    }

    #[test]
    fn build_sorts_naturally_and_keeps_declared_nullability() {
        let rows = [
            row("web10", 1.0, None),
            row("web2", 2.0, Some(f64::NAN)),
            row("web1", 3.0, Some(5.0)),
        ];
        let t = def().build(&rows, &Provenance::default()).unwrap();
        assert_eq!(
            t.strs("id").unwrap(),
            &[
                Some("web1".into()),
                Some("web2".into()),
                Some("web10".into())
            ]
        );
        assert_eq!(t.f64s("v_m").unwrap(), &[Some(3.0), Some(2.0), Some(1.0)]);
        // NaN in an optional column is a null.
        assert_eq!(t.f64s("o_Pa").unwrap(), &[Some(5.0), None, None]);
        assert_eq!(t.column("v_m").unwrap().null_when, None);
        assert_eq!(
            t.column("o_Pa").unwrap().null_when.as_deref(),
            Some("not measured")
        );
        assert_eq!(t.get_meta("webtraction.table"), Some("demo"));
        def().check().unwrap();
    }

    #[test]
    fn non_finite_value_in_a_non_null_column_is_an_error() {
        let e = def()
            .build(&[row("a", f64::INFINITY, None)], &Provenance::default())
            .unwrap_err();
        assert!(
            e.to_string()
                .contains("`v_m` is declared non-null but row 0 is inf"),
            "{e}"
        );
    }

    #[test]
    fn check_finds_inconsistent_declarations() {
        let mut d = def();
        d.cols.push(f64("v_m", "m", "again", |r: &Row| r.v));
        assert!(d.check().unwrap_err().contains("declared twice"));
        let mut d = def();
        d.key = &["nope"];
        assert!(d.check().unwrap_err().contains("`nope`"));
    }

    struct Cause {
        id: String,
        params: Vec<(String, f64, Option<f64>)>,
        others: Option<Vec<String>>,
    }

    const PARAMS: &[FieldDef] = &[
        FieldDef::str("name", "parameter name"),
        FieldDef::f64("value_Pa", "Pa", "fitted value"),
        FieldDef::opt_f64(
            "ci95_low_Pa",
            "Pa",
            "interval, low end",
            "singular covariance",
        ),
    ];

    fn causes() -> TableDef<Cause> {
        TableDef {
            name: "causes",
            about: "one cause",
            key: &["id"],
            inputs: Inputs::Prefixes(&[""]),
            cols: vec![
                str("id", "cause id", |r: &Cause| r.id.clone()),
                record_list("parameters", "fitted parameters", PARAMS, |r: &Cause| {
                    r.params
                        .iter()
                        .map(|p| vec![p.0.clone().into(), p.1.into(), p.2.into()])
                        .collect()
                }),
                opt_str_list(
                    "others",
                    "causes not separable",
                    "not compared",
                    |r: &Cause| r.others.clone(),
                ),
            ],
        }
    }

    fn cause(id: &str, params: &[(&str, f64, Option<f64>)], others: Option<&[&str]>) -> Cause {
        Cause {
            id: id.into(),
            params: params.iter().map(|p| (p.0.into(), p.1, p.2)).collect(),
            others: others.map(|o| o.iter().map(|s| s.to_string()).collect()),
        }
    }

    #[test]
    fn list_columns_follow_the_key_order_and_nan_in_an_optional_field_is_a_null() {
        let rows = [
            cause("c2", &[("k", 2.0, Some(f64::NAN))], None),
            cause("c1", &[], Some(&["c2", "c10"])),
        ];
        causes().check().unwrap();
        let t = causes().build(&rows, &Provenance::default()).unwrap();
        assert_eq!(
            t.str_lists("others").unwrap(),
            &[Some(vec!["c2".to_string(), "c10".to_string()]), None]
        );
        let r = t.records("parameters").unwrap();
        assert_eq!(r.rows[0], Some(vec![]));
        assert_eq!(
            r.rows[1],
            Some(vec![vec![
                Scalar::Str("k".into()),
                Scalar::F64(2.0),
                Scalar::Null
            ]])
        );
        assert_eq!(
            (r.fields[1].unit.as_str(), r.fields[2].null_when.is_some()),
            ("Pa", true)
        );
        assert_eq!(t.units()["parameters.value_Pa"], "Pa");
    }

    #[test]
    fn non_finite_value_in_a_non_null_field_is_an_error() {
        let e = causes()
            .build(
                &[cause("c", &[("k", f64::NAN, None)], None)],
                &Provenance::default(),
            )
            .unwrap_err();
        assert!(
            e.to_string()
                .contains("column `parameters` row 0: record 0 field `value_Pa`: NaN"),
            "{e}"
        );
    }

    #[test]
    fn check_covers_list_columns() {
        let mut d = causes();
        d.key = &["others"];
        assert!(d
            .check()
            .unwrap_err()
            .contains("key column `others` is a list"));
        const TWICE: &[FieldDef] = &[FieldDef::bool("x", "a"), FieldDef::i64("x", "1", "b")];
        const DOTTED: &[FieldDef] = &[FieldDef::bool("x.y", "a")];
        const MUTE: &[FieldDef] = &[FieldDef::bool("x", "")];
        let with = |fields: &'static [FieldDef]| {
            let mut d = causes();
            d.cols[1].fields = fields;
            d.check().unwrap_err()
        };
        assert!(with(TWICE).contains("field `x` declared twice"));
        assert!(with(DOTTED).contains("`x.y` is empty or has a `.`"));
        assert!(with(MUTE).contains("causes.parameters.x: no description"));
        assert!(with(&[]).contains("a list of records without fields"));
        let mut d = causes();
        d.cols[2].fields = PARAMS;
        assert!(d
            .check()
            .unwrap_err()
            .contains("fields on a column that is not"));
    }

    #[test]
    fn markdown_lists_the_fields_of_a_list_of_records_with_their_units() {
        let md = markdown(&[causes().doc()], "Intro.", &[]);
        assert!(md.contains("| `parameters` | list<struct> | — | never | fitted parameters |"));
        assert!(md.contains(
            "| `parameters.ci95_low_Pa` | float64 | `Pa` | singular covariance | interval, low end |"
        ));
        assert!(md.contains("| `others` | list<string> | — | not compared |"));
    }

    #[test]
    fn natural_order() {
        let mut v = vec!["b2", "a10", "a9", "a09x", "a", "web10", "web1"];
        v.sort_by(|a, b| natural_cmp(a, b));
        assert_eq!(v, ["a", "a9", "a09x", "a10", "b2", "web1", "web10"]);
        let mut ids = vec!["web10", "web2", "roller1", "web1", "", "web02b"];
        ids.sort_by(|a, b| natural_cmp(a, b));
        assert_eq!(ids, ["", "roller1", "web1", "web2", "web02b", "web10"]);
    }

    #[test]
    fn markdown_lists_every_column() {
        let md = markdown(&[def().doc()], "Intro.", &[("units", "JSON")]);
        assert!(md.contains("| `o_Pa` | float64 | `Pa` | not measured | a pressure |"));
        assert!(md.contains("| `v_m` | float64 | `m` | never | a length |"));
        assert!(md.contains("## demo"));
    }
}
