//! The design fields `then_minimize` and `then_gamma` (the second stage,
//! docs/conventions.md §13) read from a TOML value: the file's and
//! `--set`'s one reader.

use toml::Value;

use super::reader::{expected, value_f64};
use crate::core::bounds::Pair;
use crate::core::plant::ChannelNames;
use crate::core::second_stage::{GammaCap, StageScope};

/// What `then_minimize` asks for.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum ThenMinimize {
    /// `"none"`: the design LP alone.
    None,
    /// Not written: on a plant with one actuator and one measurement, the
    /// sensitivity peak as [`Self::SensitivityPeak`] on the designs that
    /// meet their bounds (docs/conventions.md §13), so that a deployable
    /// design reports its most robust controller; none with several loops
    /// (every entry of S_o as t rows made the shipped quadruple tank's run
    /// 28 times slower: "peak" asks for it).
    #[default]
    DefaultPeak,
    /// `"peak"`: the largest entry of the output sensitivity S_o, every
    /// pair n_j -> (k-th measured output) (one measurement: n -> y, |S|).
    SensitivityPeak,
    /// `"PAIR.peak"` or a list of them.
    Pairs(Vec<Pair>),
}

impl ThenMinimize {
    /// The pairs minimized: for `"peak"`, every entry of S_o, n_j -> (the
    /// k-th measured output) for every noise j and measurement k, the
    /// diagonal ones first (`measured`: indices into the plant outputs; nu
    /// actuators). With several measurements the largest entry bounds
    /// σ_max(S_o) within a factor ny (max_jk |S_kj| <= σ_max(S_o) <= ny
    /// max_jk |S_kj|); the diagonal alone does not (on the shipped
    /// quadruple tank's base design it lowered max |S_kk| from 2.49 to 1.16
    /// while σ_max(S_o) rose from 2.50 to 3.68).
    pub fn pairs(&self, nu: usize, measured: &[usize]) -> Vec<Pair> {
        match self {
            Self::None => Vec::new(),
            Self::DefaultPeak if nu != 1 || measured.len() != 1 => Vec::new(),
            Self::SensitivityPeak | Self::DefaultPeak => {
                let entry = |k: usize, j: usize| Pair {
                    input: nu + j,
                    output: nu + measured[k],
                };
                let n = measured.len();
                (0..n)
                    .map(|k| entry(k, k))
                    .chain(
                        (0..n)
                            .flat_map(|k| (0..n).filter(move |j| *j != k).map(move |j| (k, j)))
                            .map(|(k, j)| entry(k, j)),
                    )
                    .collect()
            }
            Self::Pairs(p) => p.clone(),
        }
    }

    /// The designs the second stage runs on: those that meet their bounds
    /// by default, every solved one when the sweep names an objective.
    pub fn scope(&self) -> StageScope {
        match self {
            Self::DefaultPeak => StageScope::WhereMet,
            _ => StageScope::Every,
        }
    }

    /// As written: `none`, `peak`, or the pair labels with `.peak`.
    pub fn name(&self, names: &ChannelNames) -> String {
        match self {
            Self::None => "none".into(),
            Self::SensitivityPeak | Self::DefaultPeak => "peak".into(),
            Self::Pairs(p) => p
                .iter()
                .map(|p| format!("{}.peak", p.label(names)))
                .collect::<Vec<_>>()
                .join(", "),
        }
    }
}

const OBJECTIVES: &str =
    "\"none\", \"peak\", \"PAIR.peak\" (e.g. \"n->u.peak\") or a list of \"PAIR.peak\"";

/// Reads `then_minimize`.
pub fn read_minimize(v: &Value, names: &ChannelNames) -> Result<ThenMinimize, String> {
    let one = |s: &str| -> Result<Pair, String> {
        let Some(label) = s.strip_suffix(".peak") else {
            return Err(format!("expected {OBJECTIVES}, got \"{s}\""));
        };
        Pair::parse(label, names)
    };
    match v {
        Value::String(s) if s == "none" => Ok(ThenMinimize::None),
        Value::String(s) if s == "peak" => Ok(ThenMinimize::SensitivityPeak),
        Value::String(s) => Ok(ThenMinimize::Pairs(vec![one(s)?])),
        Value::Array(items) if !items.is_empty() => {
            let mut pairs = Vec::new();
            for item in items {
                let s = item
                    .as_str()
                    .ok_or_else(|| expected("a list of \"PAIR.peak\" strings", item))?;
                let p = one(s)?;
                if pairs.contains(&p) {
                    return Err(format!("the pair of \"{s}\" is named twice"));
                }
                pairs.push(p);
            }
            Ok(ThenMinimize::Pairs(pairs))
        }
        other => Err(expected(OBJECTIVES, other)),
    }
}

/// Reads `then_gamma`: `"bounds"`, `"optimal"` or a finite ratio r >= 1.
pub fn read_gamma(v: &Value) -> Result<GammaCap, String> {
    const WHAT: &str = "\"bounds\", \"optimal\" or a ratio r >= 1 (the cap r gamma*)";
    match v {
        Value::String(s) if s == "bounds" => Ok(GammaCap::Bounds),
        Value::String(s) if s == "optimal" => Ok(GammaCap::Optimal),
        Value::Integer(_) | Value::Float(_) => {
            let r = value_f64(v).unwrap_or(f64::NAN);
            check_ratio(r).map(GammaCap::Ratio)
        }
        Value::String(s) => Err(format!("expected {WHAT}, got \"{s}\"")),
        other => Err(expected(WHAT, other)),
    }
}

/// A `then_gamma` ratio: finite and at least 1.
pub fn check_ratio(r: f64) -> Result<f64, String> {
    if r.is_finite() && r >= 1.0 {
        Ok(r)
    } else {
        Err(format!(
            "expected a ratio r >= 1 (the cap r gamma*), got {r}"
        ))
    }
}
