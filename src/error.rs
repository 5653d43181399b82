//! Top-level error of the binary and the documented exit codes.
//!
//! | code | meaning |
//! |------|---------|
//! | 0 | everything requested was computed and written |
//! | 1 | partial: some inputs were rejected or some solves did not converge; the rest was processed and written, and each failure was reported |
//! | 2 | unusable invocation or input: bad arguments, unreadable or invalid case file |
//! | 3 | output could not be written |

use thiserror::Error;

use crate::config::case::CaseError;
use crate::output::parquet::OutputError;

#[derive(Debug, Error)]
pub enum Error {
    #[error(transparent)]
    Case(#[from] CaseError),
    #[error(transparent)]
    Output(#[from] OutputError),
    #[error("{0}")]
    Usage(String),
    /// Work was done but some of it failed; details were already reported.
    #[error("{failed} of {total} {what} failed")]
    Partial {
        failed: usize,
        total: usize,
        what: &'static str,
    },
}

impl Error {
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Partial { .. } => 1,
            Error::Case(_) | Error::Usage(_) => 2,
            Error::Output(_) => 3,
        }
    }
}
