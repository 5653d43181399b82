//! Batch stages over a dataset folder. Only this layer runs things in parallel (rayon
//! over files and work units); results are sorted by path or key before they are
//! written, so outputs do not depend on thread timing.

pub mod dataset;
pub mod diagnose;
pub mod fit;
pub mod ingest;
pub mod inspect;
pub mod manifest;
pub mod profiles;
pub mod progress;
pub mod run;
pub mod tables;
