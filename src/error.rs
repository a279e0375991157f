//! The error of a command, and the one mapping of errors to exit codes.
//!
//! Each layer keeps its own error (the spec's, a run's, a design's, the
//! pictures'), each naming the file, key or path it concerns; a command
//! returns any of them as [`Error`], and [`Error::exit_code`] alone says
//! what the process exits with.

use thiserror::Error;

use crate::app::design::DesignError;
use crate::batch::RunError;
use crate::plot::PlotError;
use crate::spec::SpecError;

/// What a command can fail with.
#[derive(Debug, Error)]
pub enum Error {
    #[error(transparent)]
    Spec(#[from] SpecError),
    #[error(transparent)]
    Run(#[from] RunError),
    #[error(transparent)]
    Design(#[from] DesignError),
    #[error(transparent)]
    Plot(#[from] PlotError),
    /// A record read by a command that reads only records (`summary`).
    #[error(transparent)]
    Record(#[from] crate::records::RecordError),
    /// A failure outside the library's layers (the binary's signal handler).
    #[error("{0}")]
    Other(String),
}

impl Error {
    /// The process exit code: 1 for a failing file system (an `Io`
    /// variant) or any other failure, 2 for bad input (every other error:
    /// a file, key, option or directory that is not what the command
    /// needs).
    pub fn exit_code(&self) -> u8 {
        match self {
            Self::Run(RunError::Io { .. })
            | Self::Design(DesignError::Io { .. })
            | Self::Plot(PlotError::Io { .. })
            | Self::Record(crate::records::RecordError::Io { .. })
            | Self::Other(_) => 1,
            _ => 2,
        }
    }
}
