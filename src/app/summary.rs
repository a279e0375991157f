//! `qsweep summary RUN_DIR`: a run on one screen, as markdown to paste
//! into a report: what ran, the designs by status, the frontier as a table
//! (the pushed axis' smallest feasible value per combination of the other
//! axes, one column per Q order and one for the limit over every
//! controller), and where the time went. Reads run.json and frontier.csv;
//! solves nothing.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use crate::core::margins::SHIPPABLE_MS;
use crate::records::RecordError;
use crate::records::format::{axis_label, parse_cell, round_sig, shortest};
use crate::records::frontier::{FrontierSchema, ROBUST_COLUMN};
use crate::records::manifest::{GridManifest, RunManifest};
use crate::records::run_dir::{FRONTIER_CSV, RUN_JSON};
use crate::records::table::Table;

/// A number rounded for a reader: 4 significant digits in the tables'
/// shortest form, plain notation from 1e-4 to 1e6.
pub fn rounded(x: f64) -> String {
    shortest(round_sig(x, 4), 1e-4..1e6)
}

/// The smallest and largest of an axis' values.
fn span(values: &[f64]) -> (f64, f64) {
    let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (lo, hi)
}

/// The summary of the run in `dir`, as markdown.
pub fn summarize(dir: &Path) -> Result<String, RecordError> {
    let path = dir.join(RUN_JSON);
    let m = RunManifest::read(&path).ok_or_else(|| RecordError::Input {
        file: path.display().to_string(),
        message: "expected a qsweep run.json (is this a run directory?)".into(),
    })?;
    let mut s = format!("# {}\n\n", m.name);
    let _ = writeln!(
        s,
        "{}: `{}` by {}, solver {}{}.\n",
        dir.display(),
        m.sweep_file,
        m.tool,
        m.solver.as_deref().unwrap_or("?"),
        if m.complete {
            ""
        } else {
            " (incomplete: `qsweep run --resume` continues it)"
        }
    );
    if let Some(g) = &m.grid {
        s += &designs_section(g, &m.units);
    }
    let frontier = dir.join(FRONTIER_CSV);
    if frontier.is_file() {
        s += &frontier_section(&Table::read(&frontier)?, &m)?;
    }
    if let Some(label) = &m.gamma_limit {
        let _ = writeln!(s, "gamma_limit here is an {label}.\n");
    }
    s += &time_section(&m);
    Ok(s)
}

/// The grid: its axes and its designs by status.
fn designs_section(g: &GridManifest, units: &BTreeMap<String, String>) -> String {
    let mut s = "## Designs\n\n".to_string();
    let axes: Vec<String> = g
        .axes
        .iter()
        .map(|a| {
            let (lo, hi) = span(&a.values);
            let span = if a.count == 1 {
                rounded(lo)
            } else {
                format!("{} values, {} to {}", a.count, rounded(lo), rounded(hi))
            };
            format!("{} ({span})", axis_label(&a.name, units))
        })
        .collect();
    let _ = writeln!(s, "Axes: {}.\n", axes.join("; "));
    let scope = if g.designs == g.grid_designs {
        format!("{} designs", g.designs)
    } else {
        format!(
            "{} of the grid's {} designs (a shard)",
            g.designs, g.grid_designs
        )
    };
    let _ = writeln!(
        s,
        "{scope}, {} finished; {} feasible (gamma <= 1).\n",
        g.finished, g.feasible
    );
    s += "| status | designs |\n|---|---:|\n";
    for (status, n) in &g.status_counts {
        if *n > 0 {
            let _ = writeln!(s, "| {status} | {n} |");
        }
    }
    s + "\n"
}

/// How a frontier cell reads: the value, `> hi` (infeasible at the
/// loosest value), `<= lo` (feasible at the tightest), or empty.
fn cell(value: Option<f64>, verdict: &str, range: Option<(f64, f64)>) -> String {
    match (value, verdict, range) {
        (Some(v), "ok", _) => rounded(v),
        (_, "infeasible_in_range", Some((_, hi))) => format!("> {}", rounded(hi)),
        (_, "infeasible_in_range", None) => "infeasible".into(),
        (Some(v), "feasible_at_min", _) => format!("<= {}", rounded(v)),
        (_, "feasible_at_min", Some((lo, _))) => format!("<= {}", rounded(lo)),
        (Some(v), _, _) => rounded(v),
        _ => String::new(),
    }
}

/// A frontier laid out for tables: one row per combination of the other
/// axes but the pivot (q_order when it is one, else the last), one column
/// per pivot value.
struct PivotGrid {
    /// The non-pivot values of each table row (as written), in file order.
    keys: Vec<Vec<String>>,
    /// The pivot's values, in file order.
    pivots: Vec<String>,
    /// (table row, pivot column) of each frontier.csv row.
    place: Vec<(usize, usize)>,
}

impl PivotGrid {
    fn of(t: &Table, others: &[String], pivot: Option<usize>) -> Self {
        let mut g = Self {
            keys: Vec::new(),
            pivots: Vec::new(),
            place: Vec::new(),
        };
        for r in &t.rows {
            let key: Vec<String> = (0..others.len())
                .filter(|k| Some(*k) != pivot)
                .map(|k| r[k].clone())
                .collect();
            let ki = g.keys.iter().position(|k| *k == key).unwrap_or_else(|| {
                g.keys.push(key);
                g.keys.len() - 1
            });
            let p = pivot.map_or(String::new(), |p| r[p].clone());
            let pi = g.pivots.iter().position(|x| *x == p).unwrap_or_else(|| {
                g.pivots.push(p);
                g.pivots.len() - 1
            });
            g.place.push((ki, pi));
        }
        g
    }

    /// The markdown table: `head` (the key columns' and pivot columns'
    /// labels, then `extra`'s), each row's cells from `cells` (by table
    /// row and pivot column), then `extra`'s cell of the table row.
    fn table(
        &self,
        head: &[String],
        cells: &BTreeMap<(usize, usize), String>,
        extra: Option<(&str, &dyn Fn(usize) -> String)>,
    ) -> String {
        let mut head = head.to_vec();
        let fixed = head.len() - self.pivots.len();
        if let Some((label, _)) = extra {
            head.push(label.into());
        }
        let mut s = format!("| {} |\n", head.join(" | "));
        let align: Vec<&str> = (0..head.len())
            .map(|i| if i < fixed { "---" } else { "---:" })
            .collect();
        let _ = writeln!(s, "|{}|", align.join("|"));
        for (ki, key) in self.keys.iter().enumerate() {
            let mut row = key.clone();
            row.extend(
                (0..self.pivots.len()).map(|pi| cells.get(&(ki, pi)).cloned().unwrap_or_default()),
            );
            if let Some((_, f)) = extra {
                row.push(f(ki));
            }
            let _ = writeln!(s, "| {} |", row.join(" | "));
        }
        s + "\n"
    }
}

/// The frontier as markdown tables: the values (one column per pivot
/// value, and the limit frontier's column when the run computed it),
/// then how robust each frontier design is (ms and gm).
fn frontier_section(t: &Table, m: &RunManifest) -> Result<String, RecordError> {
    let input = |message: String| RecordError::Input {
        file: t.file.clone(),
        message,
    };
    let schema = FrontierSchema::from_header(&t.header)
        .ok_or_else(|| input("expected a qsweep frontier.csv header".into()))?;
    let num = |r: &[String], c: usize| -> Result<Option<f64>, RecordError> {
        parse_cell::<f64>(&r[c]).ok_or_else(|| input(format!("not a number: {}", r[c])))
    };
    let (vc, verdict_c, limit_c) = (
        schema.value_column(),
        t.need("verdict")?,
        t.need("limit_value")?,
    );
    let (ms_c, gm_c) = (t.need("ms")?, t.need("gm")?);
    let range = m.grid.as_ref().and_then(|g| {
        let a = g.axes.iter().find(|a| a.name == schema.pushed)?;
        Some(span(&a.values))
    });
    let others = &schema.others;
    let pivot = others
        .iter()
        .position(|o| o == "q_order")
        .or(others.len().checked_sub(1));
    if let Some(r) = t.rows.iter().find(|r| r.len() != t.header.len()) {
        return Err(input(format!(
            "a row of {} fields, expected {}",
            r.len(),
            t.header.len()
        )));
    }
    let grid = PivotGrid::of(t, others, pivot);
    let robust_c = t.col(ROBUST_COLUMN);
    let mut cells = BTreeMap::new();
    let mut robust_cells = BTreeMap::new();
    let mut robustness = BTreeMap::new();
    let mut limits: BTreeMap<usize, String> = BTreeMap::new();
    let (mut designs, mut fragile) = (0, 0);
    for (r, &(ki, pi)) in t.rows.iter().zip(&grid.place) {
        cells.insert((ki, pi), cell(num(r, vc)?, &r[verdict_c], range));
        if let Some(c) = robust_c {
            let v = num(r, c)?;
            let verdict = match v {
                Some(_) => "ok",
                None => "infeasible_in_range",
            };
            robust_cells.insert((ki, pi), cell(v, verdict, range));
        }
        if let Some(l) = num(r, limit_c)? {
            limits.entry(ki).or_insert_with(|| rounded(l));
        }
        if let Some(ms) = num(r, ms_c)? {
            designs += 1;
            fragile += usize::from(ms > SHIPPABLE_MS);
            // several loops have no gain margin (conventions §9)
            let gm = num(r, gm_c)?.map_or("-".into(), rounded);
            robustness.insert((ki, pi), format!("{} / {gm}", rounded(ms)));
        }
    }
    let mut s = format!(
        "## Frontier: the smallest feasible {}\n\n",
        axis_label(&schema.pushed, &m.units)
    );
    if let Some(range) = range {
        let _ = writeln!(
            s,
            "Searched from {} to {}: `> {}` is infeasible even at the loosest value, `<= {}` feasible at the tightest.",
            rounded(range.0),
            rounded(range.1),
            rounded(range.1),
            rounded(range.0)
        );
    }
    if !limits.is_empty() {
        s += "`any order`: the limit over every controller (gamma at m* <= 1).\n";
    }
    s += "\n";
    let mut head: Vec<String> = (0..others.len())
        .filter(|k| Some(*k) != pivot)
        .map(|k| axis_label(&others[k], &m.units))
        .collect();
    head.extend(grid.pivots.iter().map(|p| match pivot {
        Some(k) => format!("{} = {p}", others[k]),
        None => axis_label(&schema.pushed, &m.units),
    }));
    // no limit value: not even m* meets the bounds at the loosest value
    let none = cell(None, "infeasible_in_range", range);
    let limit_cell = |ki: usize| limits.get(&ki).cloned().unwrap_or(none.clone());
    let extra: Option<(&str, &dyn Fn(usize) -> String)> =
        (!limits.is_empty()).then_some(("any order", &limit_cell));
    s += &grid.table(&head, &cells, extra);
    if robust_c.is_some() {
        let m_text = m.frontier_peak.map_or("M".into(), rounded);
        let _ = writeln!(
            s,
            "### Frontier at a robustness one would ship: the smallest feasible {} with |S| <= {m_text}\n\n\
             The same bounds with a peak bound on every entry of the output sensitivity S (`[frontier] peak`); \
             |S| <= {m_text} holds on the peak rows' frequency grid (docs/conventions.md §10).\n",
            axis_label(&schema.pushed, &m.units)
        );
        s += &grid.table(&head, &robust_cells, None);
    }
    if designs > 0 {
        let controller = if schema.then {
            "each its most robust controller that meets the bounds (the second stage)"
        } else {
            "each the first LP's controller (no second stage)"
        };
        let _ = writeln!(
            s,
            "### Robustness of the frontier designs: ms / gm\n\n\
             ms: the peak of |S| (at most {SHIPPABLE_MS} for a loop one would ship); gm: the gain \
             margin; {controller}. {fragile} of {designs} frontier designs are fragile \
             (ms > {SHIPPABLE_MS}): `[frontier] peak = M` gives the frontier at a robustness \
             one would ship, a peak bound on S (`peak = M` in the `n->y` bound) such designs.\n"
        );
        s += &grid.table(&head, &robustness, None);
    }
    Ok(s)
}

/// Seconds as the time table writes them: three decimals (0.000 for less
/// than half a millisecond), one number format down the column.
fn seconds(x: f64) -> String {
    format!("{x:.3}")
}

/// Where the time went: wall times, and the grid's thread-seconds by stage.
fn time_section(m: &RunManifest) -> String {
    let mut s = "## Time\n\n| stage | seconds |\n|---|---:|\n".to_string();
    if let Some(g) = &m.grid {
        let _ = writeln!(
            s,
            "| grid, wall ({} threads, {:.0} designs/s) | {} |",
            g.threads,
            g.designs_per_second,
            seconds(g.wall_time_s)
        );
        let st = &g.stage_seconds;
        for (name, x) in [
            ("design LPs", st.design_lp),
            ("verification", st.verification),
            ("gamma_limit (m* LPs)", st.gamma_limit),
            ("reduction", st.reduction),
            ("margins", st.margins),
            ("formatting", st.format),
        ] {
            if x > 0.0 {
                let _ = writeln!(s, "| {name}, thread time | {} |", seconds(x));
            }
        }
    }
    if let Some(f) = &m.frontier {
        let _ = writeln!(
            s,
            "| frontier, wall ({} LPs, {} read from the grid) | {} |",
            f.lps,
            f.read_from_grid.unwrap_or(0),
            seconds(f.wall_time_s)
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_rounded_to_four_significant_digits() {
        assert_eq!(rounded(0.35000000000000003), "0.35");
        assert_eq!(rounded(3074.1803950831613), "3074");
        assert_eq!(rounded(1203.7856), "1204");
        assert_eq!(rounded(0.488071147), "0.4881");
        assert_eq!(rounded(105.0), "105");
        assert_eq!(rounded(2.5e-7), "2.5e-7");
        assert_eq!(rounded(-1.5), "-1.5");
    }

    #[test]
    fn a_frontier_cell_says_which_side_of_the_range() {
        assert_eq!(cell(Some(0.65), "ok", Some((0.3, 0.95))), "0.65");
        assert_eq!(
            cell(None, "infeasible_in_range", Some((0.3, 0.95))),
            "> 0.95"
        );
        assert_eq!(
            cell(Some(0.3), "feasible_at_min", Some((0.3, 0.95))),
            "<= 0.3"
        );
        assert_eq!(cell(None, "infeasible_in_range", None), "infeasible");
    }
}
