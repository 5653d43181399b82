//! Statistics on numbers, with no knowledge of files or log formats: roughness parameters
//! of a height array, the contact parameters from roughness and stack compression
//! (eq. 12, 13, the β regression), summaries with Student intervals, and the hypothesis
//! tests of the diagnosis.

/// z₀.₉₇₅, the standard normal's 97.5 % quantile: a 95 % interval is ± Z95 standard
/// deviations, and a stated 95 % half-width is Z95 of them.
pub const Z95: f64 = 1.959_963_984_540_054;

pub mod contact;
pub mod hypothesis;
pub mod roughness;
pub mod summary;
