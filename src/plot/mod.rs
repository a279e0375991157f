//! Pictures: step responses against their bounds (responses.svg),
//! frontiers (frontier.svg) and gamma over two axes (gamma.svg), drawn
//! from the CSV tables the tool writes, so `qsweep plot` can redraw them
//! for other axis choices without solving.

pub mod frontier;
pub mod heatmap;
pub mod responses;
pub mod svg;
pub mod table;

use crate::run_dir::{DESIGNS_CSV, FRONTIER_CSV, FRONTIER_SVG, GAMMA_SVG, THEN_PEAK_SVG};
use std::path::{Path, PathBuf};

use thiserror::Error;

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

/// Draws frontier.svg (from frontier.csv) and gamma.svg (from designs.csv) of a
/// results directory into `out` (default: the directory itself). Each file
/// is written to a temporary name and renamed. Returns the files written;
/// an error when the directory has neither table.
pub fn plot_dir(dir: &Path, out: &Path, opts: &PlotOptions) -> Result<Vec<PathBuf>, PlotError> {
    let designs = dir.join(DESIGNS_CSV);
    let frontier = dir.join(FRONTIER_CSV);
    let has_d = designs.is_file() && !opts.skip_heatmap;
    let has_f = frontier.is_file() && !opts.skip_frontier;
    if !has_d && !has_f {
        return Err(PlotError::Input {
            file: dir.display().to_string(),
            message: "no designs.csv or frontier.csv to plot (run `qsweep run` first)".into(),
        });
    }
    let mut pictures = Vec::new();
    let mut minimized = None;
    let keep = |r: Result<String, PlotError>| -> Result<Option<String>, PlotError> {
        match r {
            Ok(svg) => Ok(Some(svg)),
            Err(e @ PlotError::Io { .. }) => Err(e),
            Err(e) if !opts.lenient => Err(e),
            Err(_) => Ok(None),
        }
    };
    if has_f {
        let ft = table::Table::read(&frontier)?;
        let fig = frontier::FrontierFigure::new(&ft, &opts.frontier);
        if let Ok(f) = &fig {
            minimized = Some(f.value_axis.clone());
        }
        if let Some(svg) = keep(fig.map(|f| f.render()))? {
            pictures.push((FRONTIER_SVG, svg));
        }
    }
    if has_d
        && let Some(svg) = keep(heatmap::gamma_svg(
            &designs,
            minimized.as_deref(),
            &opts.heat,
        ))?
    {
        pictures.push((GAMMA_SVG, svg));
    }
    // a second stage's t* (docs/conventions.md §13)
    if has_d
        && heatmap::has_then_peak(&designs)
        && let Some(svg) = keep(heatmap::heat_svg(
            &designs,
            minimized.as_deref(),
            &opts.heat,
            heatmap::HeatValue::ThenPeak,
        ))?
    {
        pictures.push((THEN_PEAK_SVG, svg));
    }
    let io = |p: &Path| {
        let path = p.display().to_string();
        move |source| PlotError::Io { path, source }
    };
    std::fs::create_dir_all(out).map_err(io(out))?;
    let mut written = Vec::new();
    for (name, svg) in pictures {
        let dest = out.join(name);
        crate::files::atomic_write(&dest, svg.as_bytes()).map_err(|(p, e)| io(&p)(e))?;
        written.push(dest);
    }
    Ok(written)
}
