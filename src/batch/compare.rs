//! `qsweep compare`: two designs.csv or two frontier.csv tables, keyed by
//! their axis values, checked for regressions.

use std::collections::BTreeMap;
use std::path::Path;

use super::RunError;

/// Axes along which a larger value is looser (gamma and frontiers must not
/// get worse along them).
use super::frontier::LOOSENING_AXES as LOOSENING;
use crate::records::RecordError;
use crate::records::designs::DesignSchema;
use crate::records::designs::{CONTROLLER_COLUMNS, THEN_COLUMNS};
use crate::records::frontier::FrontierSchema;
use crate::records::table::TableStream;

/// The columns of each table kind that hold a number or nothing (and
/// every one of [`CONTROLLER_COLUMNS`]).
const NUMERIC: [&str; 6] = [
    "gamma",
    "gamma_limit",
    "gamma_tighter",
    "gamma_looser",
    "limit_value",
    "settle_sample",
];

/// Which qsweep table a file is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TableKind {
    Designs,
    Frontier,
}

struct Table {
    kind: TableKind,
    axes: Vec<String>,
    /// frontier tables: the pushed axis' column.
    value_col: Option<usize>,
    header: Vec<String>,
    rows: BTreeMap<Vec<u64>, Vec<String>>,
}

fn read_table(path: &Path) -> Result<Table, RunError> {
    let bad = |m: String| RunError::Compare(format!("{}: {m}", path.display()));
    // a compare refuses what it cannot read (exit 2), naming the file
    let record = |e: RecordError| match e {
        RecordError::Io { source, .. } => bad(source.to_string()),
        RecordError::Input { message, .. } => bad(message),
        RecordError::Busy(m) => bad(m),
    };
    let mut r = TableStream::open(path).map_err(record)?;
    let header = r.header.clone();
    let (kind, axes, value_col) = if let Some(s) = DesignSchema::from_header(&header) {
        (TableKind::Designs, s.axes, None)
    } else if let Some(f) = FrontierSchema::from_header(&header) {
        let col = f.value_column();
        (TableKind::Frontier, f.others, Some(col))
    } else {
        return Err(bad(
            "not a qsweep designs.csv or frontier.csv (unknown columns)".into(),
        ));
    };
    let key_cols: Vec<usize> = axes
        .iter()
        .map(|a| header.iter().position(|h| h == a).expect("axis"))
        .collect();
    let mut rows = BTreeMap::new();
    for rec in r.records() {
        let rec = rec.map_err(record)?;
        let fields: Vec<String> = rec.iter().map(String::from).collect();
        if fields.len() != header.len() {
            return Err(bad("a row with the wrong number of fields".into()));
        }
        let key: Result<Vec<u64>, _> = key_cols
            .iter()
            .map(|c| fields[*c].parse::<f64>().map(|v| v.to_bits()))
            .collect();
        let key = key.map_err(|_| bad("an axis value that is not a number".into()))?;
        for (c, h) in header.iter().enumerate() {
            let numeric = NUMERIC.contains(&h.as_str())
                || CONTROLLER_COLUMNS.contains(&h.as_str())
                || THEN_COLUMNS[1..].contains(&h.as_str())
                || Some(c) == value_col;
            if numeric && !fields[c].is_empty() && num(&fields[c]).is_none() {
                return Err(bad(format!(
                    "column {h}: expected a number or an empty cell, got \"{}\"",
                    fields[c]
                )));
            }
        }
        if rows.insert(key, fields).is_some() {
            return Err(bad("two rows with the same axis values".into()));
        }
    }
    Ok(Table {
        kind,
        axes,
        value_col,
        header,
        rows,
    })
}

/// The outcome of a comparison: readable findings, and whether any is a
/// regression.
#[derive(Debug, Clone, Default)]
pub struct Comparison {
    pub kind: Option<TableKind>,
    pub rows_compared: usize,
    pub findings: Vec<String>,
}

impl Comparison {
    pub fn regressed(&self) -> bool {
        !self.findings.is_empty()
    }

    /// The report `qsweep compare` prints: the first 100 findings and a
    /// verdict line.
    pub fn report(&self, rtol: f64, atol: f64) -> String {
        let kind = match self.kind {
            Some(TableKind::Frontier) => "frontier",
            _ => "designs",
        };
        let mut s = String::new();
        for f in self.findings.iter().take(100) {
            s += &format!("{f}\n");
        }
        if self.findings.len() > 100 {
            s += &format!("... and {} more\n", self.findings.len() - 100);
        }
        let n = self.rows_compared;
        if self.regressed() {
            let k = self.findings.len();
            s += &format!(
                "REGRESSION: {k} findings over {n} {kind} rows (rtol {rtol}, atol {atol})\n"
            );
        } else {
            s += &format!("ok: {n} {kind} rows agree (rtol {rtol}, atol {atol}), monotone\n");
        }
        s
    }
}

/// A cell's number: anything Rust reads as f64 but NaN (`nan` is not a
/// value qsweep writes, and it compares unequal to itself).
fn num(s: &str) -> Option<f64> {
    s.parse().ok().filter(|v: &f64| !v.is_nan())
}

fn close(a: f64, b: f64, rtol: f64, atol: f64) -> bool {
    a == b || (a - b).abs() <= atol + rtol * a.abs().max(b.abs())
}

fn key_text(axes: &[String], key: &[u64]) -> String {
    axes.iter()
        .zip(key)
        .map(|(a, k)| format!("{a}={}", f64::from_bits(*k)))
        .collect::<Vec<_>>()
        .join(" ")
}

/// Compares NEW against BASELINE. Errors (exit code 2) when a file is not
/// a qsweep table or the two have different kinds or axes.
pub fn compare(baseline: &Path, new: &Path, rtol: f64, atol: f64) -> Result<Comparison, RunError> {
    compare_with(baseline, new, rtol, atol, true)
}

/// [`compare`], with the columns of the design's controller
/// (`reduced_order`, `reduced_gamma`, `ms`, `mt`, `gm`, `pm`) compared or
/// not: tables of two solvers may differ there legitimately, since at a
/// degenerate optimum (many Q with the same gamma, common at high Q order)
/// each returns its own optimal Q, with its own margins and reduction.
pub fn compare_with(
    baseline: &Path,
    new: &Path,
    rtol: f64,
    atol: f64,
    controller: bool,
) -> Result<Comparison, RunError> {
    for (flag, x) in [("--rtol", rtol), ("--atol", atol)] {
        if !(x.is_finite() && x >= 0.0) {
            return Err(RunError::Usage(format!(
                "{flag} {x}: expected a finite number >= 0"
            )));
        }
    }
    let old = read_table(baseline)?;
    let cur = read_table(new)?;
    if old.kind != cur.kind {
        return Err(RunError::Compare(format!(
            "{} is a {:?} table, {} a {:?} table",
            baseline.display(),
            old.kind,
            new.display(),
            cur.kind
        )));
    }
    if old.axes != cur.axes || old.header != cur.header {
        return Err(RunError::Compare(format!(
            "the tables have different columns: [{}] vs [{}]",
            old.header.join(","),
            cur.header.join(",")
        )));
    }
    let col = |n: &str| {
        cur.header
            .iter()
            .position(|h| h == n)
            .expect("known column")
    };
    let mut out = Comparison {
        kind: Some(cur.kind),
        ..Default::default()
    };
    let axes = &cur.axes;
    for key in old.rows.keys().filter(|k| !cur.rows.contains_key(*k)) {
        out.findings
            .push(format!("only in the baseline: {}", key_text(axes, key)));
    }
    for key in cur.rows.keys().filter(|k| !old.rows.contains_key(*k)) {
        out.findings
            .push(format!("only in the new table: {}", key_text(axes, key)));
    }
    let gamma = col("gamma");
    for (key, a) in &old.rows {
        let Some(b) = cur.rows.get(key) else { continue };
        out.rows_compared += 1;
        let at = key_text(axes, key);
        match cur.kind {
            TableKind::Designs => {
                for c in ["status", "feasible"] {
                    if a[col(c)] != b[col(c)] {
                        out.findings
                            .push(format!("{at}: {c} {} -> {}", a[col(c)], b[col(c)]));
                    }
                }
            }
            TableKind::Frontier => {
                let v = cur.value_col.expect("frontier");
                if a[col("verdict")] != b[col("verdict")] {
                    out.findings.push(format!(
                        "{at}: verdict {} -> {}",
                        a[col("verdict")],
                        b[col("verdict")]
                    ));
                }
                for (c, what) in [(v, "frontier"), (col("limit_value"), "limit frontier")] {
                    match (num(&a[c]), num(&b[c])) {
                        (Some(x), Some(y)) if !close(x, y, rtol, atol) => out
                            .findings
                            .push(format!("{at}: {what} {} moved {x} -> {y}", cur.header[v])),
                        (Some(_), None) | (None, Some(_)) => out.findings.push(format!(
                            "{at}: {what} {} '{}' -> '{}'",
                            cur.header[v], a[c], b[c]
                        )),
                        _ => {}
                    }
                }
            }
        }
        // the reduced controller's order is an integer: it must not move
        let ro = col("reduced_order");
        if controller && a[ro] != b[ro] {
            out.findings
                .push(format!("{at}: reduced_order '{}' -> '{}'", a[ro], b[ro]));
        }
        let mut numbers = vec![gamma, col("gamma_limit")];
        if controller {
            // reduced_order is compared exactly above
            numbers.extend(CONTROLLER_COLUMNS[1..].iter().map(|c| col(c)));
        }
        // a second stage's status and t* (unique, whichever solver ran);
        // its gamma is its controller's
        let has = |c: &str| cur.header.iter().position(|h| h == c);
        if let Some(st) = has(THEN_COLUMNS[0])
            && a[st] != b[st]
        {
            out.findings
                .push(format!("{at}: then_status '{}' -> '{}'", a[st], b[st]));
        }
        numbers.extend(has(THEN_COLUMNS[1]));
        if controller {
            numbers.extend(has(THEN_COLUMNS[2]));
        }
        for g in numbers {
            match (num(&a[g]), num(&b[g])) {
                (Some(x), Some(y)) if !close(x, y, rtol, atol) => out
                    .findings
                    .push(format!("{at}: {} {x} -> {y}", cur.header[g])),
                (Some(_), None) | (None, Some(_)) => out
                    .findings
                    .push(format!("{at}: {} '{}' -> '{}'", cur.header[g], a[g], b[g])),
                _ => {}
            }
        }
    }
    out.findings.extend(monotonicity(&cur, rtol, atol));
    Ok(out)
}

/// Monotonicity broken in a table: along each loosening axis (others
/// fixed), gamma (designs) or the frontier value (frontier) must not
/// increase.
fn monotonicity(t: &Table, rtol: f64, atol: f64) -> Vec<String> {
    let mut found = Vec::new();
    let target = match t.kind {
        TableKind::Designs => t.header.iter().position(|h| h == "gamma").expect("gamma"),
        TableKind::Frontier => t.value_col.expect("frontier"),
    };
    for (k, axis) in t.axes.iter().enumerate() {
        if !LOOSENING.contains(&axis.as_str()) {
            continue;
        }
        // group the rows by the other axes; the map is ordered by key, but
        // the key's order is by bits, so sort by value within each group
        let mut groups: BTreeMap<Vec<u64>, Vec<(f64, f64)>> = BTreeMap::new();
        for (key, row) in &t.rows {
            let Some(y) = num(&row[target]) else { continue };
            let mut g = key.clone();
            g.remove(k);
            groups
                .entry(g)
                .or_default()
                .push((f64::from_bits(key[k]), y));
        }
        for (g, mut pts) in groups {
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            for w in pts.windows(2) {
                let ((x0, y0), (x1, y1)) = (w[0], w[1]);
                if y1 > y0 && !close(y0, y1, rtol, atol) {
                    let others: Vec<String> = t
                        .axes
                        .iter()
                        .enumerate()
                        .filter(|(i, _)| *i != k)
                        .zip(&g)
                        .map(|((_, a), v)| format!("{a}={}", f64::from_bits(*v)))
                        .collect();
                    found.push(format!(
                        "monotonicity broken in the new table along {axis} ({}): {} {y0} at {x0} -> {y1} at {x1}",
                        others.join(" "),
                        t.header[target]
                    ));
                }
            }
        }
    }
    found
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEAD: &str = "design_id,settle_time,q_order,status,gamma,feasible,tail_ok,binding,controller_order,gamma_limit,reduced_order,reduced_gamma,ms,mt,gm,pm\n";

    fn table(dir: &Path, name: &str, rows: &[&str]) -> std::path::PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, format!("{HEAD}{}\n", rows.join("\n"))).unwrap();
        p
    }

    const BASE: [&str; 4] = [
        "0,1,4,solved,2,false,,n->u,6,0.5,5,2.05,1.5,1.2,inf,40",
        "1,1,8,solved,1.5,false,,n->u,10,0.5,8,inf,1.5,1.2,3,40",
        "2,2,4,solved,0.9,true,true,n->u,6,0.4,,,1.5,1.2,3,inf",
        "3,2,8,solved,0.8,true,true,n->u,10,0.4,7,0.95,1.5,1.2,3,40",
    ];

    #[test]
    fn identical_tables_agree_and_a_moved_gamma_is_a_finding() {
        let d = tempfile::tempdir().unwrap();
        let a = table(d.path(), "a.csv", &BASE);
        let c = compare(&a, &a, 1e-6, 1e-9).unwrap();
        assert_eq!(c.kind, Some(TableKind::Designs));
        assert_eq!(c.rows_compared, 4);
        assert!(!c.regressed(), "{:?}", c.findings);
        let mut moved = BASE;
        moved[2] = "2,2,4,solved,1.1,false,false,n->u,6,0.4,,,1.5,1.2,3,inf";
        moved[3] = "3,2,8,solved,0.8,true,true,n->u,10,0.4,6,0.99,1.6,1.2,3,40";
        let b = table(d.path(), "b.csv", &moved);
        let c = compare(&a, &b, 1e-6, 1e-9).unwrap();
        let text = c.findings.join("\n");
        assert!(text.contains("feasible true -> false"), "{text}");
        assert!(text.contains("gamma 0.9 -> 1.1"), "{text}");
        assert!(text.contains("reduced_order '7' -> '6'"), "{text}");
        assert!(text.contains("reduced_gamma 0.95 -> 0.99"), "{text}");
        assert!(text.contains("ms 1.5 -> 1.6"), "{text}");
        // within the tolerance: no finding
        let c = compare(&a, &b, 0.5, 0.0).unwrap();
        assert!(
            !c.findings.iter().any(|f| f.contains("gamma 0.9")),
            "{:?}",
            c.findings
        );
    }

    #[test]
    fn gamma_rising_along_a_loosening_axis_is_a_monotonicity_finding() {
        let d = tempfile::tempdir().unwrap();
        let a = table(d.path(), "a.csv", &BASE);
        let mut worse = BASE;
        // a higher Q order does worse than a lower one
        worse[3] = "3,2,8,solved,0.95,true,true,n->u,10,0.4,7,0.95,1.5,1.2,3,40";
        let b = table(d.path(), "b.csv", &worse);
        let c = compare(&a, &b, 1e-6, 1e-9).unwrap();
        assert!(
            c.findings
                .iter()
                .any(|f| f.contains("monotonicity broken") && f.contains("q_order")),
            "{:?}",
            c.findings
        );
    }

    /// A `nan` gamma cell is bad input (an error, exit 2), not a
    /// regression (docs/guide.md: exit 2 on unusable input, a cell that is not a number).
    #[test]
    fn a_nan_cell_is_an_input_error() {
        let dir = tempfile::tempdir().unwrap();
        let a = table(
            dir.path(),
            "a.csv",
            &["0,0.5,4,solved,0.9,true,true,,6,0.8,5,0.95,2,1.5,3,40"],
        );
        let b = table(
            dir.path(),
            "b.csv",
            &["0,0.5,4,solved,nan,true,true,,6,0.8,5,0.95,2,1.5,3,40"],
        );
        assert!(
            matches!(compare(&a, &b, 1e-6, 1e-9), Err(RunError::Compare(m)) if m.contains("nan"))
        );
    }

    #[test]
    fn rows_on_one_side_only_are_findings_and_other_columns_are_errors() {
        let d = tempfile::tempdir().unwrap();
        let a = table(d.path(), "a.csv", &BASE);
        let b = table(d.path(), "b.csv", &BASE[..3]);
        let c = compare(&a, &b, 1e-6, 1e-9).unwrap();
        assert!(
            c.findings
                .iter()
                .any(|f| f.contains("only in the baseline"))
        );
        let other = d.path().join("other.csv");
        std::fs::write(&other, "a,b\n1,2\n").unwrap();
        assert!(matches!(
            compare(&a, &other, 1e-6, 1e-9),
            Err(RunError::Compare(_))
        ));
        let twice = table(d.path(), "twice.csv", &[BASE[0], BASE[0]]);
        assert!(compare(&a, &twice, 1e-6, 1e-9).is_err());
    }
}
