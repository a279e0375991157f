//! Pictures: step responses against their bounds (responses.svg),
//! frontiers (frontier.svg) and gamma over two axes (gamma.svg), drawn
//! from the CSV tables the tool writes, so `qsweep plot` can redraw them
//! for other axis choices without solving.

pub mod responses;
pub mod svg;

use thiserror::Error;

/// Errors of plotting: a table that is not what the plot needs.
#[derive(Debug, Error)]
pub enum PlotError {
    #[error("{file}: {message}")]
    Input { file: String, message: String },
}
