//! Batch stages over a dataset folder: which file is what, reading them in parallel
//! (rayon over files, within the memory budget), the units a run recomputes, and the
//! publication of a generation. The fits and the diagnosis run their own work units on the
//! same pool (`units::longest_first`); every result is sorted by path or key before it is
//! written, so outputs do not depend on the number of threads or their timing.

pub mod dataset;
pub mod design;
pub mod diagnose;
pub mod fit;
pub mod ingest;
pub mod inspect;
pub mod manifest;
pub mod progress;
pub mod run;
