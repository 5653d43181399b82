//! Top-level error of the binary and the documented exit codes.
//!
//! | code | meaning |
//! |------|---------|
//! | 0 | everything requested was computed and written |
//! | 1 | finished, but some inputs were rejected or some solves did not converge; the rest was processed and written, and each failure was reported |
//! | 2 | usage or configuration error: bad arguments, unreadable or invalid pipeline or case file, a setting outside its range or for a web the dataset lacks, dataset path wrong (not a dataset, one level off), empty dataset, an output folder inside the dataset or holding a wider command's tables |
//! | 3 | output not writable: not a folder (`--out README.md`), no permission, disk full, or another run holds the folder |

use thiserror::Error;

use crate::config::case::CaseError;
use crate::config::pipeline::PipelineError;
use crate::output::generation::PublishError;
use crate::output::parquet::OutputError;
use crate::pipeline::run::RunError;

#[derive(Debug, Error)]
pub enum Error {
    #[error(transparent)]
    Case(#[from] CaseError),
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
    #[error(transparent)]
    Output(#[from] OutputError),
    #[error(transparent)]
    Publish(#[from] PublishError),
    #[error(transparent)]
    Run(#[from] RunError),
    #[error("{0}")]
    Usage(String),
    /// A run finished and published, but with rejected inputs or failed solves (the
    /// message says how many; each was reported).
    #[error("{0}")]
    Finished(String),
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
            Error::Partial { .. } | Error::Finished(_) => 1,
            Error::Case(_) | Error::Pipeline(_) | Error::Usage(_) => 2,
            Error::Run(RunError::Dataset(_) | RunError::Settings(_) | RunError::Refused(_)) => 2,
            Error::Output(_) | Error::Publish(_) | Error::Run(_) => 3,
        }
    }
}
