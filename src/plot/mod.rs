//! Pictures: step responses against their bounds (responses.svg),
//! frontiers (frontier.svg) and gamma over two axes (gamma.svg), drawn
//! from the CSV tables the tool writes, so `qsweep plot` can redraw them
//! for other axis choices without solving.

pub mod frontier;
pub mod heatmap;
pub mod responses;
pub mod svg;

use thiserror::Error;

use crate::records::RecordError;

pub use frontier::FrontierOptions;
pub use heatmap::HeatOptions;

/// Errors of plotting: a table that is not what the plot needs (an input
/// error), an axis choice that does not exist, or failing I/O.
#[derive(Debug, Error)]
pub enum PlotError {
    #[error("{file}: {message}")]
    Input { file: String, message: String },
    #[error("{option}: {message}")]
    Option { option: String, message: String },
    /// Said with its source (`path: os error`), once.
    #[error("{path}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
}

impl From<RecordError> for PlotError {
    /// Keeps the kind: failing I/O is `Io`, a table that is not what it
    /// should be is `Input`.
    fn from(e: RecordError) -> Self {
        match e {
            RecordError::Io { path, source } => Self::Io { path, source },
            RecordError::Input { file, message } => Self::Input { file, message },
            e @ RecordError::Busy(_) => Self::Input {
                file: String::new(),
                message: e.to_string(),
            },
        }
    }
}

impl PlotOptions {
    /// Reads `--at AXIS=NUMBER` arguments into `heat.at`.
    pub fn hold_at(&mut self, args: &[String]) -> Result<(), PlotError> {
        for a in args {
            let parsed = a.split_once('=').and_then(|(k, v)| {
                let v = v.trim().parse::<f64>().ok()?;
                Some((k.trim().to_string(), v))
            });
            let p = parsed.ok_or_else(|| PlotError::Option {
                option: "--at".into(),
                message: format!("expected AXIS=NUMBER, got \"{a}\""),
            })?;
            self.heat.at.push(p);
        }
        Ok(())
    }
}

/// Axis choices for the figures of a results directory.
#[derive(Debug, Clone, Default)]
pub struct PlotOptions {
    pub frontier: FrontierOptions,
    pub heat: HeatOptions,
    /// Leave frontier.svg out (e.g. `qsweep run` of a sweep without a
    /// frontier, where a frontier.csv in the directory is an older run's).
    pub skip_frontier: bool,
    /// Leave gamma.svg out (e.g. `qsweep run --frontier-only`).
    pub skip_heatmap: bool,
    /// Skip a figure the tables cannot give (a frontier with no other
    /// axis, a grid of one axis, too many panels) instead of failing:
    /// `qsweep run` draws what applies; `qsweep plot` reports it.
    pub lenient: bool,
}
