//! frontier.csv: its columns and one row ([`FrontierRecord`]), and the
//! schema a reader finds them by ([`FrontierSchema`]): every reader of a
//! frontier table (compare, the frontier picture) decodes it here.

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

/// The last column of a frontier with `[frontier] peak = M`: per
/// combination, the smallest value meeting the bounds with |S| <= M too.
pub const ROBUST_COLUMN: &str = "robust_value";

/// frontier.csv's header: the other axes, the pushed axis, `settle_sample`
/// for a settle-time frontier, then [`FRONTIER_COLUMNS`] (and
/// [`THEN_COLUMNS`] with a second stage, [`ROBUST_COLUMN`] with
/// `[frontier] peak`).
pub fn frontier_header(
    others: &[String],
    pushed: &str,
    settle: bool,
    then: bool,
    robust: bool,
) -> Vec<String> {
    let mut h = others.to_vec();
    h.push(pushed.to_string());
    if settle {
        h.push("settle_sample".into());
    }
    h.extend(FRONTIER_COLUMNS.iter().map(|c| c.to_string()));
    if then {
        h.extend(THEN_COLUMNS.iter().map(|c| c.to_string()));
    }
    if robust {
        h.push(ROBUST_COLUMN.into());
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
    /// The frontier design's controller reduced (docs/conventions.md §8), with
    /// `design.reduce`.
    pub reduced: Reduced,
    /// The frontier design's margins (docs/conventions.md §9).
    pub margins: MarginCells,
    /// The frontier design's second stage, when the sweep has one.
    pub then: Option<ThenCells>,
    /// `Some` with `[frontier] peak` (the column exists): the robust
    /// frontier's value (None: not within the range).
    pub robust_value: Option<Option<f64>>,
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
        if let Some(v) = self.robust_value {
            rec.push(opt(v));
        }
        rec
    }
}

/// Where the columns of a frontier.csv are, from its header: the other
/// axes, the pushed axis (the frontier value), `settle_sample` for a
/// settle-time frontier, then [`FRONTIER_COLUMNS`] (and [`THEN_COLUMNS`]
/// with a second stage), as [`frontier_header`] writes them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FrontierSchema {
    /// The other axes, in column order (columns 0..others.len()).
    pub others: Vec<String>,
    /// The pushed axis; its column is `others.len()`.
    pub pushed: String,
    pub settle: bool,
    pub then: bool,
    /// The last column is [`ROBUST_COLUMN`].
    pub robust: bool,
}

impl FrontierSchema {
    /// The schema of `header`; None when it is not a frontier.csv's
    /// (the columns after the axes are not [`FRONTIER_COLUMNS`], or no
    /// frontier column precedes them).
    pub fn from_header(header: &[String]) -> Option<Self> {
        let ends_with = |h: &[String], tail: &[&str]| {
            h.len() >= tail.len()
                && h[h.len() - tail.len()..]
                    .iter()
                    .zip(tail)
                    .all(|(a, b)| a == b)
        };
        let robust = header.last().is_some_and(|c| c == ROBUST_COLUMN);
        let header = &header[..header.len() - usize::from(robust)];
        let then = ends_with(header, &THEN_COLUMNS);
        let head = &header[..header.len() - if then { THEN_COLUMNS.len() } else { 0 }];
        if !ends_with(head, &FRONTIER_COLUMNS) {
            return None;
        }
        let mut end = head.len() - FRONTIER_COLUMNS.len();
        let settle = end > 0 && head[end - 1] == "settle_sample";
        if settle {
            end -= 1;
        }
        let pushed = head[..end].last()?.clone();
        Some(Self {
            others: head[..end - 1].to_vec(),
            pushed,
            settle,
            then,
            robust,
        })
    }

    /// The pushed axis' column.
    pub fn value_column(&self) -> usize {
        self.others.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_written_header_reads_back_and_others_are_refused() {
        let others = vec!["actuator_limit".to_string(), "q_order".to_string()];
        for k in 0..8 {
            let (settle, then, robust) = (k & 1 == 1, k & 2 == 2, k & 4 == 4);
            let h = frontier_header(&others, "settle_time", settle, then, robust);
            let s = FrontierSchema::from_header(&h).expect("a frontier header");
            assert_eq!(s.others, others);
            assert_eq!(
                (s.pushed.as_str(), s.settle, s.then, s.robust),
                ("settle_time", settle, then, robust)
            );
            assert_eq!(s.value_column(), 2);
        }
        let mut h = frontier_header(&others, "settle_time", true, false, false);
        h.swap(4, 5); // gamma_tighter before gamma
        assert_eq!(FrontierSchema::from_header(&h), None);
        // no frontier column before the tail
        let tail: Vec<String> = FRONTIER_COLUMNS.iter().map(|c| c.to_string()).collect();
        assert_eq!(FrontierSchema::from_header(&tail), None);
        let designs: Vec<String> = ["design_id", "q_order", "status"]
            .map(String::from)
            .to_vec();
        assert_eq!(FrontierSchema::from_header(&designs), None);
    }
}
