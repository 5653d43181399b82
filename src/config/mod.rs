//! Configuration files: raw serde mirrors of the TOML, then validated physics inputs.

pub mod case;

pub use case::{CaseFile, CaseSpec};
