//! frontier.csv: its columns and one row ([`FrontierRecord`]), and the
//! schema a reader finds them by ([`FrontierSchema`]).

use super::designs::{CONTROLLER_COLUMNS, MarginCells, Reduced, THEN_COLUMNS, ThenCells, concat};
use super::format::fmt_num;

/// frontier.csv's columns after the axes, the frontier value and (for
/// settle_time) settle_sample.
pub const FRONTIER_COLUMNS: [&str; 14] = concat(
    [
        "gamma",
        "gamma_tighter",
        "gamma_looser",
        "binding",
        "lps",
        "verdict",
        "gamma_limit",
        "limit_value",
    ],
    CONTROLLER_COLUMNS,
);

/// frontier.csv's header: the other axes, the pushed axis, `settle_sample`
/// for a settle-time frontier, then [`FRONTIER_COLUMNS`] (and
/// [`THEN_COLUMNS`] with a second stage).
pub fn frontier_header(others: &[String], pushed: &str, settle: bool, then: bool) -> Vec<String> {
    let mut h = others.to_vec();
    h.push(pushed.to_string());
    if settle {
        h.push("settle_sample".into());
    }
    h.extend(FRONTIER_COLUMNS.iter().map(|c| c.to_string()));
    if then {
        h.extend(THEN_COLUMNS.iter().map(|c| c.to_string()));
    }
    h
}

/// One frontier.csv row, in [`frontier_header`]'s column order.
#[derive(Debug, Clone, PartialEq)]
pub struct FrontierRecord<'a> {
    /// The other axes' values.
    pub others: &'a [f64],
    /// The frontier value (None: infeasible in range).
    pub value: Option<f64>,
    /// `Some(k)` for a settle-time frontier (the column exists), with its
    /// settle sample k (None when there is no frontier value).
    pub settle_sample: Option<Option<usize>>,
    pub gamma: Option<f64>,
    pub gamma_tighter: Option<f64>,
    pub gamma_looser: Option<f64>,
    pub binding: &'a str,
    pub lps: u64,
    pub verdict: &'a str,
    pub gamma_limit: Option<f64>,
    pub limit_value: Option<f64>,
    /// The frontier design's controller reduced (DESIGN.md §7), with
    /// `design.reduce`.
    pub reduced: Reduced,
    /// The frontier design's margins (DESIGN.md §6).
    pub margins: MarginCells,
    /// The frontier design's second stage, when the sweep has one.
    pub then: Option<ThenCells>,
}

impl FrontierRecord<'_> {
    /// The row's fields.
    pub fn to_record(&self) -> Vec<String> {
        let opt = |x: Option<f64>| x.map(fmt_num).unwrap_or_default();
        let mut rec: Vec<String> = self.others.iter().map(|v| fmt_num(*v)).collect();
        rec.push(opt(self.value));
        if let Some(k) = self.settle_sample {
            rec.push(k.map(|k| k.to_string()).unwrap_or_default());
        }
        rec.push(opt(self.gamma));
        rec.push(opt(self.gamma_tighter));
        rec.push(opt(self.gamma_looser));
        rec.push(self.binding.to_string());
        rec.push(self.lps.to_string());
        rec.push(self.verdict.to_string());
        rec.push(opt(self.gamma_limit));
        rec.push(opt(self.limit_value));
        rec.extend(self.reduced.cells());
        rec.extend(self.margins.cells());
        if let Some(t) = &self.then {
            rec.extend(t.cells());
        }
        rec
    }
}
