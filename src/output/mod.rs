//! Writing results: Parquet tables with units in the Arrow field metadata, written
//! atomically (temporary file in the target folder, then rename); a run's tables as one
//! published generation (`generation`), merged with the previous one's (`merge`).

pub mod generation;
pub mod merge;
pub mod parquet;
pub mod profiles;

pub use self::parquet::{write_atomic, Column, Table};
