//! Writing results: Parquet tables with units in the Arrow field metadata, written
//! atomically (temporary file in the target folder, then rename).

pub mod parquet;
pub mod profiles;

pub use self::parquet::{write_atomic, Column, Table};
