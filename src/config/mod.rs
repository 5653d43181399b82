//! Configuration files: raw serde mirrors of the TOML, then validated physics inputs.

pub mod case;
pub mod pipeline;

pub use case::{CaseFile, CaseSpec};
