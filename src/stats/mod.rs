//! Statistics on numbers, with no knowledge of files or log formats: roughness parameters
//! of a height array, the contact parameters from roughness and stack compression
//! (eq. 12, 13, the β regression), summaries with Student intervals, and the hypothesis
//! tests of the diagnosis.

pub mod contact;
pub mod hypothesis;
pub mod roughness;
pub mod summary;
