//! The `[frontier]` table as a typed request: which loosening axis to push
//! and, for a continuous one, the bisection's tolerance. Resolved against
//! the grid by `batch::frontier::FrontierSpec`.

use toml::Value;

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
        let err = |k: &str, m: String| SpecError::new(&self.file, format!("frontier.{k}"), m);
        for k in t.keys() {
            if !["minimize", "tolerance", "peak"].contains(&k.as_str()) {
                let hint = super::reader::nearest(k, ["minimize", "tolerance", "peak"])
                    .map(|n| format!("did you mean `{n}`? "))
                    .unwrap_or_default();
                return Err(err(
                    k,
                    format!("unknown key ({hint}expected minimize, tolerance, peak)"),
                ));
            }
        }
        let peak = match t.get("peak") {
            None => None,
            Some(v) => {
                let x = v.as_float().or(v.as_integer().map(|i| i as f64));
                match x {
                    Some(x) if x > 1.0 && x.is_finite() => Some(x),
                    _ => {
                        return Err(err(
                            "peak",
                            "expected a number M > 1 (|S| <= M; max |S| >= 1 for every loop)"
                                .into(),
                        ));
                    }
                }
            }
        };
        let minimize = match t.get("minimize") {
            None => "settle_time",
            Some(Value::String(s)) => s.as_str(),
            Some(_) => return Err(err("minimize", "expected an axis name (a string)".into())),
        };
        if !LOOSENING_AXES.contains(&minimize) {
            return Err(err(
                "minimize",
                format!(
                    "expected one of {}, got \"{minimize}\"",
                    LOOSENING_AXES.join(", ")
                ),
            ));
        }
        let tolerance = match t.get("tolerance") {
            None => None,
            Some(v) => {
                let x = v.as_float().or(v.as_integer().map(|i| i as f64));
                match x {
                    Some(x) if x > 0.0 && x.is_finite() => Some(x),
                    _ => return Err(err("tolerance", "expected a positive number".into())),
                }
            }
        };
        Ok(Some(FrontierRequest {
            minimize: minimize.to_string(),
            tolerance,
            peak,
        }))
    }
}
