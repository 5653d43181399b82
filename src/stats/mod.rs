//! Measurements from raw data: roughness parameters and their statistics, stack
//! compression regressions, friction coefficients. Pure functions over typed inputs.

pub mod hypothesis;
pub mod logs;
pub mod roughness;
pub mod summary;
