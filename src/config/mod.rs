//! Configuration files: raw serde mirrors of the TOML, then validated physics inputs;
//! every pipeline setting checked against its stated range (`settings`).

pub mod case;
pub mod pipeline;
pub mod settings;

pub use case::{CaseFile, CaseSpec};
