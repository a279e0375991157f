//! The file formats of a run and the run directory: designs.csv's and
//! frontier.csv's schemas and rows, run.json's manifest, number
//! formatting, every file name of a run directory, its lock, atomic
//! writes, and the one CSV table reader. Below the batch layer and the
//! pictures (which write and read these records), above the sweep spec.

pub mod controller;
pub mod designs;
pub mod files;
pub mod format;
pub mod frontier;
pub mod lock;
pub mod manifest;
pub mod run_dir;
pub mod summary;
pub mod table;

use thiserror::Error;

/// Errors of reading or writing a record: a file that is not what it
/// should be (bad input), a run directory held by another process, or
/// failing I/O. The layers above convert it into their own error, keeping
/// its variant (an `Io` stays an I/O error, exit code 1).
#[derive(Debug, Error)]
pub enum RecordError {
    /// A file read is not what it should be.
    #[error("{file}: {message}")]
    Input { file: String, message: String },
    /// The run directory is held by another process.
    #[error("{0}")]
    Busy(String),
    /// Said with its source (`path: os error`), once.
    #[error("{path}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
}
