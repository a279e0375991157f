//! The `[plot]` table: the axes of a run's pictures, as `qsweep plot`'s
//! options name them (`x`, `series` of frontier.svg; `heat_x`, `heat_y`
//! of gamma.svg). Recorded in run.json, so that `qsweep plot` of the run
//! draws the same figures; an option on the command line overrides it.

use serde::{Deserialize, Serialize};
use toml::Table;

use super::SpecError;
use super::reader::Reader;

/// A `[plot]` table (every key optional; none: the pictures' defaults).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct PlotRequest {
    /// frontier.svg's horizontal axis.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x: Option<String>,
    /// frontier.svg's one line per value of this axis, or "none".
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub series: Option<String>,
    /// gamma.svg's horizontal axis.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub heat_x: Option<String>,
    /// gamma.svg's vertical axis.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub heat_y: Option<String>,
}

impl PlotRequest {
    /// Whether the table set nothing.
    pub fn is_empty(&self) -> bool {
        *self == Self::default()
    }
}

/// Reads `[plot]` (None: no table); each key must name a `[sweep]` axis
/// (`series` may be "none").
pub(crate) fn read_plot(
    file: &str,
    table: Option<&Table>,
    sweep: Option<&Table>,
) -> Result<PlotRequest, SpecError> {
    let Some(t) = table else {
        return Ok(PlotRequest::default());
    };
    let mut r = Reader::new(file, "plot", t);
    let req = PlotRequest {
        x: r.opt("x")?,
        series: r.opt("series")?,
        heat_x: r.opt("heat_x")?,
        heat_y: r.opt("heat_y")?,
    };
    r.finish()?;
    let axes: Vec<&str> = sweep
        .map(|s| s.keys().map(String::as_str).collect())
        .unwrap_or_default();
    for (key, v) in [
        ("x", &req.x),
        ("series", &req.series),
        ("heat_x", &req.heat_x),
        ("heat_y", &req.heat_y),
    ] {
        if let Some(name) = v
            && !axes.contains(&name.as_str())
            && !(key == "series" && name == "none")
        {
            return Err(r.err(
                key,
                format!(
                    "expected the name of a [sweep] axis ({}), got \"{name}\"",
                    axes.join(", ")
                ),
            ));
        }
    }
    Ok(req)
}
