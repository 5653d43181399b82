//! Writing results: table declarations (`schema`), Parquet tables with units in the
//! Arrow field metadata and a file-level `units` map, written atomically (`parquet`),
//! and the provenance every table carries (`provenance`).

pub mod parquet;
pub mod provenance;
pub mod schema;

pub use self::parquet::{read_table, write_atomic, write_text_atomic, Column, Table};
