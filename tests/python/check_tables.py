"""Open every webtraction table with pyarrow, DuckDB and polars, as an analyst would.

Usage: check_tables.py TABLES_DIR EXPECTED_JSON [--without-paper-numbers]

EXPECTED_JSON is written by the Rust test (tests/it/tables.rs): per table its row
count, columns (name, unit, type, nullable; for a list column every value in row
order, and for a list of records its fields with name, unit, type, nullable), sort key
and first and last rows. This script checks, with each client independently:
  - pyarrow: column names, types, nullability, the `unit` field metadata (for a list of
    records, every field's `unit` in the metadata of the struct's child field), the file
    metadata in `schema.metadata` (units map, provenance, rules), row count, first and
    last rows, zstd compression, and every list column flattened;
  - DuckDB: `parquet_kv_metadata()` shows the `units` map and provenance,
    `parquet_metadata()` says ZSTD, row count, first and last rows in file order, and
    every list column `UNNEST`ed (a record's fields read by name);
  - polars: `read_parquet_metadata()` shows the `units` map, shape, columns, first and
    last rows, and every list column `explode`d (a record's fields read by name);
and, unless --without-paper-numbers, the paper's published numbers that the run
reproduces, queried with SQL and polars. Exits non-zero with a message naming table,
column and client on the first mismatch.
"""

import json
import math
import sys
from pathlib import Path

import duckdb
import polars as pl
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

ARROW_TYPES = {"float64": pa.float64(), "int64": pa.int64(), "bool": pa.bool_(), "string": pa.string()}
LIST_OF_STRINGS = "list<string>"
LIST_OF_RECORDS = "list<struct>"
PROVENANCE = ["webtraction.version", "pipeline.file", "pipeline.sha256", "inputs.sha256", "rule.Rpm", "rule.Rz"]


def fail(msg):
    print(f"check_tables.py: FAILED: {msg}", file=sys.stderr)
    sys.exit(1)


def same(a, b):
    if isinstance(a, list) or isinstance(b, list):
        return isinstance(a, list) and isinstance(b, list) and len(a) == len(b) and all(map(same, a, b))
    if isinstance(a, dict) or isinstance(b, dict):
        return isinstance(a, dict) and isinstance(b, dict) and a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, float) or isinstance(b, float):
        if a is None or b is None:
            return a is None and b is None
        return math.isclose(a, b, rel_tol=1e-12, abs_tol=0.0) or a == b
    return a == b


def check_row(client, table, which, got, want):
    for col, w in want.items():
        g = got.get(col, "<missing>")
        if not same(g, w):
            fail(f"{client}: {table}.{col} {which} row: got {g!r}, expected {w!r}")


def expected_units(exp):
    """The file's `units` map: every column, and `column.field` for a record's fields."""
    units = {}
    for c in exp["columns"]:
        units[c["name"]] = c["unit"]
        for f in c.get("fields", []):
            units[f"{c['name']}.{f['name']}"] = f["unit"]
    return units


def field_metadata(f):
    return {k.decode(): v.decode() for k, v in (f.metadata or {}).items()}


def check_arrow_type(name, c, f):
    """A column's Arrow type against its expected kind; for records, each child field's
    name, type, nullability and `unit` metadata (what pyarrow users read units from)."""
    where = f"pyarrow: {name}.{c['name']}"
    if c["type"] in ARROW_TYPES:
        if f.type != ARROW_TYPES[c["type"]]:
            fail(f"{where}: type {f.type}, expected {c['type']}")
        return
    if not pa.types.is_list(f.type):
        fail(f"{where}: type {f.type}, expected {c['type']}")
    item = f.type.value_field
    if c["type"] == LIST_OF_STRINGS:
        if item.type != pa.string():
            fail(f"{where}: list of {item.type}, expected strings")
        return
    if c["type"] != LIST_OF_RECORDS or not pa.types.is_struct(item.type):
        fail(f"{where}: type {f.type}, expected {c['type']}")
    st = item.type
    names = [st.field(i).name for i in range(st.num_fields)]
    if names != [x["name"] for x in c["fields"]]:
        fail(f"{where}: record fields {names}, expected {[x['name'] for x in c['fields']]}")
    for x in c["fields"]:
        child = st.field(x["name"])
        if child.type != ARROW_TYPES[x["type"]]:
            fail(f"{where}.{x['name']}: type {child.type}, expected {x['type']}")
        if child.nullable != x["nullable"]:
            fail(f"{where}.{x['name']}: nullable {child.nullable}, expected {x['nullable']}")
        md = field_metadata(child)
        if md.get("unit") != x["unit"]:
            fail(f"{where}.{x['name']}: child field unit {md.get('unit')!r}, expected {x['unit']!r}")
        if not md.get("description"):
            fail(f"{where}.{x['name']}: no description in the child field metadata")
        if x["nullable"] and not md.get("null_when"):
            fail(f"{where}.{x['name']}: nullable without a null_when reason")


def list_columns(exp):
    return [c for c in exp["columns"] if c["type"] in (LIST_OF_STRINGS, LIST_OF_RECORDS)]


def check_values(client, name, c, field, got):
    want = c["values"] if field is None else c["values"][field]
    col = c["name"] if field is None else f"{c['name']}.{field}"
    if not same(got, want):
        fail(f"{client}: {name}.{col}: list values {got!r}, expected {want!r}")


def check_lists_pyarrow(t, name, exp):
    """Every list column flattened in row order."""
    for c in list_columns(exp):
        flat = pc.list_flatten(t.column(c["name"]))
        if c["type"] == LIST_OF_STRINGS:
            check_values("pyarrow", name, c, None, flat.to_pylist())
        else:
            for x in c["fields"]:
                check_values("pyarrow", name, c, x["name"], pc.struct_field(flat, x["name"]).to_pylist())


def check_lists_duckdb(con, p, name, exp):
    """Every list column UNNESTed, in file row order then list order; records' fields by name."""
    fields = 0
    for c in list_columns(exp):
        col = '"' + c["name"].replace('"', '""') + '"'
        unnested = (
            f"SELECT file_row_number AS r, generate_subscripts({col}, 1) AS i, UNNEST({col}) AS x "
            "FROM read_parquet(?, file_row_number = true)"
        )
        if c["type"] == LIST_OF_STRINGS:
            got = [r[0] for r in con.execute(f"SELECT x FROM ({unnested}) ORDER BY r, i", [p]).fetchall()]
            check_values("duckdb", name, c, None, got)
        else:
            for x in c["fields"]:
                f = '"' + x["name"].replace('"', '""') + '"'
                got = [r[0] for r in con.execute(f"SELECT x.{f} FROM ({unnested}) ORDER BY r, i", [p]).fetchall()]
                check_values("duckdb", name, c, x["name"], got)
                fields += 1
    return fields


def check_lists_polars(df, name, exp):
    """Every list column exploded (rows without a list or with an empty one dropped
    first: explode makes a null of each); records' fields by name."""
    for c in list_columns(exp):
        n = c["name"]
        e = df.select(n).filter(pl.col(n).list.len() > 0).explode(n)
        if c["type"] == LIST_OF_STRINGS:
            check_values("polars", name, c, None, e[n].to_list())
        else:
            for x in c["fields"]:
                got = e.select(pl.col(n).struct.field(x["name"])).to_series().to_list()
                check_values("polars", name, c, x["name"], got)


def check_pyarrow(path, name, exp):
    t = pq.read_table(path)
    if t.num_rows != exp["rows"]:
        fail(f"pyarrow: {name}: {t.num_rows} rows, expected {exp['rows']}")
    names = [c["name"] for c in exp["columns"]]
    if t.schema.names != names:
        fail(f"pyarrow: {name}: columns {t.schema.names}, expected {names}")
    md = t.schema.metadata
    if md is None:
        fail(f"pyarrow: {name}: schema.metadata is None")
    md = {k.decode(): v.decode() for k, v in md.items()}
    units = json.loads(md.get("units", "null") or "null")
    for c in exp["columns"]:
        f = t.schema.field(c["name"])
        check_arrow_type(name, c, f)
        if f.nullable != c["nullable"]:
            fail(f"pyarrow: {name}.{c['name']}: nullable {f.nullable}, expected {c['nullable']}")
        fmd = field_metadata(f)
        if fmd.get("unit") != c["unit"]:
            fail(f"pyarrow: {name}.{c['name']}: field unit {fmd.get('unit')!r}, expected {c['unit']!r}")
        if not fmd.get("description"):
            fail(f"pyarrow: {name}.{c['name']}: no description in the field metadata")
        if c["nullable"] and not fmd.get("null_when"):
            fail(f"pyarrow: {name}.{c['name']}: nullable without a null_when reason")
        if units is None or units.get(c["name"]) != c["unit"]:
            fail(f"pyarrow: {name}.{c['name']}: schema.metadata units map says {None if units is None else units.get(c['name'])!r}")
        if not c["nullable"] and t.column(c["name"]).null_count:
            fail(f"pyarrow: {name}.{c['name']}: declared non-null but has nulls")
    if units != expected_units(exp):
        fail(f"pyarrow: {name}: schema.metadata units map {units}, expected {expected_units(exp)}")
    for k in PROVENANCE:
        if not md.get(k):
            fail(f"pyarrow: {name}: schema.metadata lacks {k}")
    if md["pipeline.sha256"] != exp["pipeline_sha256"]:
        fail(f"pyarrow: {name}: pipeline.sha256 {md['pipeline.sha256']}")
    rows = t.to_pylist()
    if len(rows) != exp["rows"]:
        fail(f"pyarrow: {name}: {len(rows)} rows, expected {exp['rows']}")
    if rows:  # an empty table (roller_transfer on a one-roller dataset) has no first row
        check_row("pyarrow", name, "first", rows[0], exp["first"])
        check_row("pyarrow", name, "last", rows[-1], exp["last"])
    check_lists_pyarrow(t, name, exp)
    meta = pq.read_metadata(path)
    for rg in range(meta.num_row_groups):
        for ci in range(meta.num_columns):
            comp = meta.row_group(rg).column(ci).compression
            if comp != "ZSTD":
                fail(f"pyarrow: {name}: column {ci} compressed with {comp}, expected ZSTD")


def check_duckdb(con, path, name, exp):
    p = str(path)
    kv = {
        (k.decode() if isinstance(k, bytes) else k): (v.decode() if isinstance(v, bytes) else v)
        for k, v in con.execute("SELECT key, value FROM parquet_kv_metadata(?)", [p]).fetchall()
    }
    units = json.loads(kv.get("units", "null") or "null")
    want_units = expected_units(exp)
    if units != want_units:
        fail(f"duckdb: {name}: parquet_kv_metadata units {units}, expected {want_units}")
    for k in PROVENANCE:
        if not kv.get(k):
            fail(f"duckdb: {name}: parquet_kv_metadata lacks {k}")
    comps = {r[0] for r in con.execute("SELECT DISTINCT compression FROM parquet_metadata(?)", [p]).fetchall()}
    # An empty table has no row group, so no column chunk to be compressed.
    if comps != ({"ZSTD"} if exp["rows"] else set()):
        fail(f"duckdb: {name}: compression {comps}")
    rel = con.execute("SELECT * FROM read_parquet(?)", [p])
    cols = [d[0] for d in rel.description]
    data = rel.fetchall()
    names = [c["name"] for c in exp["columns"]]
    if cols != names:
        fail(f"duckdb: {name}: columns {cols}")
    if len(data) != exp["rows"]:
        fail(f"duckdb: {name}: {len(data)} rows, expected {exp['rows']}")
    if len(data) != exp["rows"]:
        fail(f"duckdb: {name}: {len(data)} rows, expected {exp['rows']}")
    if data:
        check_row("duckdb", name, "first", dict(zip(cols, data[0])), exp["first"])
        check_row("duckdb", name, "last", dict(zip(cols, data[-1])), exp["last"])
    return check_lists_duckdb(con, p, name, exp)


def check_polars(path, name, exp):
    md = pl.read_parquet_metadata(path)
    units = json.loads(md.get("units", "null") or "null")
    if units != expected_units(exp):
        fail(f"polars: {name}: read_parquet_metadata units {units}")
    for k in PROVENANCE:
        if not md.get(k):
            fail(f"polars: {name}: read_parquet_metadata lacks {k}")
    df = pl.read_parquet(path)
    if df.height != exp["rows"] or df.columns != [c["name"] for c in exp["columns"]]:
        fail(f"polars: {name}: shape {df.shape}, columns {df.columns}")
    if df.height != exp["rows"]:
        fail(f"polars: {name}: {df.height} rows, expected {exp['rows']}")
    if df.height:
        check_row("polars", name, "first", df.row(0, named=True), exp["first"])
        check_row("polars", name, "last", df.row(-1, named=True), exp["last"])
    check_lists_polars(df, name, exp)


def check_paper_numbers(con, d):
    """The paper's published numbers (Rice, Cole & Müftü 1999), as an analyst queries them."""
    eh = str(d / "engagement_heights.parquet")
    table5 = {"web1": (11.4, 9.1), "web2": (8.3, 6.2), "web3": (3.8, 2.9), "web4": (3.3, 2.7),
              "web5": (5.3, 3.8), "web6": (3.6, 2.8), "web7": (3.8, 2.9), "web8": (3.6, 2.8)}
    rows = con.execute(
        "SELECT web_id, alpha_c_sum_m * 1e6, alpha_c_rms_m * 1e6, selected_rule FROM read_parquet(?)", [eh]
    ).fetchall()
    if len(rows) != 8:
        fail(f"duckdb: engagement_heights has {len(rows)} webs, expected 8")
    for web, s, r, rule in rows:
        ps, pr = table5[web]
        if abs(s - ps) > 0.051 or abs(r - pr) > 0.051:
            fail(f"duckdb: {web}: alpha_c sum/rms {s:.2f}/{r:.2f} um vs Table 5 {ps}/{pr}")
        want = "rms" if web in ("web1", "web5", "web8") else "sum"
        if rule != want:
            fail(f"duckdb: {web}: selected_rule {rule}, the paper underlines {want}")
    # Table 2: 35 dynamic test points; polars group-by over traction_points.
    tp = pl.read_parquet(d / "traction_points.parquet")
    counts = dict(tp.group_by("web_id").len().iter_rows())
    if sum(counts.values()) != 35 or counts.get("web1") != 5:
        fail(f"polars: traction_points per web {counts}, expected 35 in all and 5 for web1")
    w5 = tp.filter((pl.col("web_id") == "web5") & (pl.col("speed_m_per_s") == 0.28))
    if w5.height != 1 or abs(w5["mu_d_mean"][0] - 0.13) > 0.005:
        fail(f"polars: web5 at 0.28 m/s mu_d {w5['mu_d_mean'].to_list()}, Table 2 says 0.13")
    # Table 4: web 5's alpha_m is 4 um (ours on a 0.22 um grid).
    cf = pl.read_parquet(d / "contact_fits.parquet").filter(pl.col("web_id") == "web5")
    a = cf["alpha_fit_m"][0] * 1e6
    if abs(a - 4.0) > 0.23:
        fail(f"polars: web5 alpha_fit_m {a:.2f} um, Table 4 says 4")
    # Table 3: roughness of web 1 (Rpm 6.08, Rz 10.88 um) within 3 %.
    rs = con.execute(
        "SELECT S5p_mean_m * 1e6, S10z_mean_m * 1e6 FROM read_parquet(?) WHERE surface_id = 'web1'",
        [str(d / "roughness_summary.parquet")],
    ).fetchone()
    if abs(rs[0] / 6.08 - 1) > 0.03 or abs(rs[1] / 10.88 - 1) > 0.03:
        fail(f"duckdb: web1 Rpm/Rz {rs}, Table 3 says 6.08/10.88 um")
    return 4


def main():
    args = sys.argv[1:]
    paper = "--without-paper-numbers" not in args
    args = [a for a in args if a != "--without-paper-numbers"]
    if len(args) != 2:
        fail("usage: check_tables.py TABLES_DIR EXPECTED_JSON [--without-paper-numbers]")
    d = Path(args[0])
    expected = json.loads(Path(args[1]).read_text())
    files = sorted(p.stem for p in d.glob("*.parquet"))
    if files != sorted(expected):
        fail(f"tables in {d}: {files}, expected {sorted(expected)}")
    con = duckdb.connect()
    lists = fields = 0
    for name, exp in expected.items():
        path = d / f"{name}.parquet"
        check_pyarrow(path, name, exp)
        fields += check_duckdb(con, path, name, exp)
        check_polars(path, name, exp)
        lists += len(list_columns(exp))
    n = check_paper_numbers(con, d) if paper else 0
    print(
        f"{len(expected)} tables checked with pyarrow, duckdb, polars "
        f"(pyarrow {pa.__version__}, duckdb {duckdb.__version__}, polars {pl.__version__}); "
        f"{lists} list columns unnested (duckdb), exploded (polars), flattened (pyarrow); "
        f"{fields} record fields read by name; "
        f"{n} groups of the paper's published numbers checked"
    )


if __name__ == "__main__":
    main()
