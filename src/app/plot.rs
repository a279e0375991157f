//! `qsweep plot`: the pictures of a run directory (frontier.svg,
//! gamma.svg, then_peak.svg) drawn from its tables, each written whole.

use std::path::{Path, PathBuf};

use crate::plot::PlotError;
use crate::plot::PlotOptions;
use crate::plot::frontier::FrontierFigure;
use crate::plot::heatmap::{HeatValue, gamma_svg, has_then_peak, heat_svg};
use crate::records::files::{atomic_write, create_dir_clean, remove_created};
use crate::records::manifest::RunManifest;
use crate::records::run_dir::{
    DESIGNS_CSV, FRONTIER_CSV, FRONTIER_SVG, GAMMA_SVG, RUN_JSON, THEN_PEAK_SVG,
};
use crate::records::table::Table;

/// `opts` completed from the run's run.json: the axes' units, and the
/// sweep's `[plot]` axes where `opts` names none.
fn with_run_defaults(dir: &Path, opts: &PlotOptions) -> PlotOptions {
    let mut o = opts.clone();
    if let Some(m) = RunManifest::read(&dir.join(RUN_JSON)) {
        o.frontier.units = m.units.clone();
        o.frontier.limit_is_upper_bound = m.gamma_limit.is_some();
        o.frontier.robust_peak = m.frontier_peak;
        o.heat.units = m.units;
        let p = m.plot;
        o.frontier.x = o.frontier.x.or(p.x);
        o.frontier.series = o.frontier.series.or(p.series);
        o.heat.x = o.heat.x.or(p.heat_x);
        o.heat.y = o.heat.y.or(p.heat_y);
    }
    o
}

/// Draws frontier.svg (from frontier.csv) and gamma.svg (from designs.csv) of a
/// results directory into `out` (default: the directory itself). Each file
/// is written to a temporary name and renamed. Returns the files written;
/// an error when the directory has neither table.
pub fn plot_dir(dir: &Path, out: &Path, opts: &PlotOptions) -> Result<Vec<PathBuf>, PlotError> {
    let opts = &with_run_defaults(dir, opts);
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
        let ft = Table::read(&frontier)?;
        let fig = FrontierFigure::new(&ft, &opts.frontier);
        if let Ok(f) = &fig {
            minimized = Some(f.value_axis.clone());
        }
        if let Some(svg) = keep(fig.map(|f| f.render()))? {
            pictures.push((FRONTIER_SVG, svg));
        }
    }
    if has_d && let Some(svg) = keep(gamma_svg(&designs, minimized.as_deref(), &opts.heat))? {
        pictures.push((GAMMA_SVG, svg));
    }
    // a second stage's t* (docs/conventions.md §13)
    if has_d
        && has_then_peak(&designs)
        && let Some(svg) = keep(heat_svg(
            &designs,
            minimized.as_deref(),
            &opts.heat,
            HeatValue::ThenPeak,
        ))?
    {
        pictures.push((THEN_PEAK_SVG, svg));
    }
    let io = |p: &Path| {
        let path = p.display().to_string();
        move |source| PlotError::Io { path, source }
    };
    let created = create_dir_clean(out).map_err(PlotError::from)?;
    let mut written = Vec::new();
    for (name, svg) in pictures {
        let dest = out.join(name);
        if let Err((p, e)) = atomic_write(&dest, svg.as_bytes()) {
            // the folders this call created go, with what it wrote there
            if !created.is_empty() {
                for w in &written {
                    let _ = std::fs::remove_file(w);
                }
                remove_created(&created);
            }
            return Err(io(&p)(e));
        }
        written.push(dest);
    }
    Ok(written)
}
