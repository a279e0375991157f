//! The `[frontier]` table as a typed request: which loosening axis to push
//! and, for a continuous one, the bisection's tolerance. Resolved against
//! the grid by `batch::frontier::FrontierSpec`.

use super::reader::Reader;
use super::{DesignSpec, SpecError};

/// The loosening axes: a larger value is looser for all five, so gamma
/// and feasibility are monotone along each (what brackets the frontier's
/// searches and what `compare` checks). A frontier may push any of them.
pub const LOOSENING_AXES: [&str; 5] = [
    "settle_time",
    "steady_error",
    "actuator_limit",
    "q_order",
    "peak",
];

/// A `[frontier]` table.
#[derive(Debug, Clone, PartialEq)]
pub struct FrontierRequest {
    /// The axis pushed to its smallest feasible value (one of
    /// [`LOOSENING_AXES`]; default settle_time).
    pub minimize: String,
    /// A continuous axis' bisection tolerance (positive; default 1/1000 of
    /// the axis' range).
    pub tolerance: Option<f64>,
    /// `peak = M` (M > 1): a second frontier per combination, with
    /// |S| <= M on every measured output's sensitivity too (frontier.csv's
    /// `robust_value`).
    pub peak: Option<f64>,
}

impl DesignSpec {
    /// The `[frontier]` table, checked (None: the file has none).
    pub fn frontier_request(&self) -> Result<Option<FrontierRequest>, SpecError> {
        let Some(t) = &self.frontier else {
            return Ok(None);
        };
        // the one table reader: unknown keys named, with a likely spelling
        let mut r = Reader::new(&self.file, "frontier", t);
        let minimize: String = r.opt("minimize")?.unwrap_or_else(|| "settle_time".into());
        if !LOOSENING_AXES.contains(&minimize.as_str()) {
            return Err(r.err(
                "minimize",
                format!(
                    "expected one of {}, got \"{minimize}\"",
                    LOOSENING_AXES.join(", ")
                ),
            ));
        }
        let tolerance: Option<f64> = r.opt("tolerance")?;
        if tolerance.is_some_and(|x| x <= 0.0) {
            return Err(r.err("tolerance", "expected a positive number"));
        }
        let peak: Option<f64> = r.opt("peak")?;
        if peak.is_some_and(|x| x <= 1.0) {
            return Err(r.err(
                "peak",
                "expected a number M > 1 (|S| <= M; max |S| >= 1 for every loop)",
            ));
        }
        r.finish()?;
        Ok(Some(FrontierRequest {
            minimize,
            tolerance,
            peak,
        }))
    }
}
