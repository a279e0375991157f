//! The batch layer: sweep grids, the parallel runner, shards and merging.
//! Knows files and threads; the numerics below it do not.

pub mod compare;
pub mod evaluate;
pub mod frontier;
pub mod grid;
pub mod grid_rows;
pub mod limits;
pub mod merge;
pub mod plants;
pub mod progress;
pub mod runner;

use std::path::Path;

use thiserror::Error;

use crate::records::RecordError;
use crate::spec::SpecError;

/// Errors of a run, merge or compare. All but `Io` are
/// input errors (exit code 2); `Io` is any other failure (exit code 1).
#[derive(Debug, Error)]
pub enum RunError {
    #[error(transparent)]
    Spec(#[from] SpecError),
    #[error("{0}")]
    Exists(String),
    /// The run directory is held by another process.
    #[error("{0}")]
    Busy(String),
    /// A command-line option out of its range.
    #[error("{0}")]
    Usage(String),
    #[error("cannot resume: {0}")]
    Resume(String),
    #[error("cannot merge: {0}")]
    Merge(String),
    #[error("cannot compare: {0}")]
    Compare(String),
    /// Said with its source (`path: os error`), once.
    #[error("{path}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
}

pub use crate::records::manifest::content_hash;

impl From<RecordError> for RunError {
    /// Keeps the kind: a held directory is `Busy`, failing I/O is `Io`; a
    /// record that is not what it should be is a refusal to resume from it.
    fn from(e: RecordError) -> Self {
        match e {
            RecordError::Io { path, source } => Self::Io { path, source },
            RecordError::Busy(m) => Self::Busy(m),
            e @ RecordError::Input { .. } => Self::Resume(e.to_string()),
        }
    }
}

/// Writes `bytes` to `path` through a temporary file in the same
/// directory and a rename, so readers see the old or the new file, never
/// a partial one.
pub fn atomic_write(path: &Path, bytes: &[u8]) -> Result<(), RunError> {
    crate::records::files::atomic_write(path, bytes).map_err(|(p, source)| RunError::Io {
        path: p.display().to_string(),
        source,
    })
}
