//! Writing results: table declarations (`schema`), Parquet tables with units in the
//! Arrow field metadata and a file-level `units` map, written atomically (`parquet`), the
//! provenance every table carries (`provenance`), and a run's tables as one published
//! generation (`generation`), merged with the previous one's (`merge`).

pub mod generation;
pub mod merge;
pub mod parquet;
pub mod provenance;
pub mod schema;

pub use self::parquet::{read_table, write_atomic, Column, Table};
