//! The run directory's tables and manifest as typed records: the schemas
//! of designs.csv and frontier.csv, a designs.csv
//! row ([`DesignRow`], read back by column name through a [`DesignSchema`]),
//! and run.json ([`RunManifest`], serde). Every writer and reader of a run
//! directory (runner, resume, merge, compare, plot) goes through these.

use crate::core::lp::SolveStatus;
use crate::records::format::{fmt_num, parse_cell};

/// designs.csv's columns after design_id and the axes.
pub const DESIGN_COLUMNS: [&str; 13] = concat(
    [
        "status",
        "gamma",
        "feasible",
        "tail_ok",
        "binding",
        "controller_order",
        "gamma_limit",
    ],
    CONTROLLER_COLUMNS,
);

/// The last columns of designs.csv and frontier.csv: what depends on the
/// design's controller (its optimal Q) beyond gamma — the reduction
/// (docs/conventions.md §8) and the margins (§9). All numbers (`inf` for an infinite
/// one) or empty.
pub const CONTROLLER_COLUMNS: [&str; 6] =
    ["reduced_order", "reduced_gamma", "ms", "mt", "gm", "pm"];

/// The columns after [`CONTROLLER_COLUMNS`] of a sweep whose designs have a
/// second stage (`design.then_minimize`, docs/conventions.md §13): its
/// status, t* and the gamma of its controller (`then_controller_gamma`: not
/// `then_gamma`, the cap's field, which may be an axis). Absent otherwise.
pub const THEN_COLUMNS: [&str; 3] = ["then_status", "then_peak", "then_controller_gamma"];

/// A design's second-stage cells ([`THEN_COLUMNS`]): the second LP's
/// status (empty when the first LP was not solved, so that no second LP
/// ran), t* and the second stage's gamma (empty unless solved).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ThenCells {
    pub status: Option<SolveStatus>,
    pub peak: Option<f64>,
    pub gamma: Option<f64>,
}

impl ThenCells {
    /// The cells of a solved design's second stage (empty cells when it
    /// did not run).
    pub fn of(result: &crate::core::design::DesignResult) -> Self {
        match &result.then {
            None => Self::default(),
            Some(t) => Self {
                status: Some(t.status),
                peak: t.peak,
                gamma: t.gamma,
            },
        }
    }

    pub(crate) fn cells(&self) -> [String; 3] {
        let opt = |x: Option<f64>| x.map(fmt_num).unwrap_or_default();
        [
            self.status
                .map(|s| s.as_str().to_string())
                .unwrap_or_default(),
            opt(self.peak),
            opt(self.gamma),
        ]
    }

    pub(crate) fn parse(cells: [&str; 3]) -> Option<Self> {
        let status = match cells[0] {
            "" => None,
            s => Some(SolveStatus::ALL.iter().copied().find(|v| v.as_str() == s)?),
        };
        let num = |s: &str| -> Option<Option<f64>> {
            if s.is_empty() {
                Some(None)
            } else {
                s.parse::<f64>().ok().filter(|v| v.is_finite()).map(Some)
            }
        };
        let (peak, gamma) = (num(cells[1])?, num(cells[2])?);
        // a t* and a gamma exactly when solved
        let solved = status == Some(SolveStatus::Solved);
        if peak.is_some() != solved || gamma.is_some() != solved {
            return None;
        }
        Some(Self {
            status,
            peak,
            gamma,
        })
    }
}

/// `a` then `b` (C = A + B, checked at compile time).
pub(crate) const fn concat<const A: usize, const B: usize, const C: usize>(
    a: [&'static str; A],
    b: [&'static str; B],
) -> [&'static str; C] {
    assert!(A + B == C);
    let mut out = [""; C];
    let mut i = 0;
    while i < A {
        out[i] = a[i];
        i += 1;
    }
    while i < C {
        out[i] = b[i - A];
        i += 1;
    }
    out
}

/// A design's `reduced_order` and `reduced_gamma` cells (docs/conventions.md §8):
/// empty when `design.reduce` is off or the design has no controller;
/// a reduced_gamma of None with an order is infinite (`inf`).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Reduced {
    pub order: Option<usize>,
    pub gamma: Option<f64>,
}

impl Reduced {
    pub(crate) fn cells(&self) -> [String; 2] {
        match self.order {
            None => [String::new(), String::new()],
            Some(o) => [
                o.to_string(),
                self.gamma.map(fmt_num).unwrap_or_else(|| "inf".into()),
            ],
        }
    }

    pub(crate) fn parse(order: &str, gamma: &str) -> Option<Self> {
        if order.is_empty() {
            return gamma.is_empty().then_some(Self::default());
        }
        Some(Self {
            order: Some(order.parse().ok()?),
            gamma: match gamma {
                "inf" => None,
                g => Some(g.parse().ok()?),
            },
        })
    }
}

/// A design's `ms`, `mt`, `gm`, `pm` cells (docs/conventions.md §9): empty when the
/// design has no controller; `inf` for a margin without a crossover.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MarginCells {
    /// (ms, mt, gm, pm), gm and pm None when infinite.
    pub values: Option<(f64, f64, Option<f64>, Option<f64>)>,
    /// gm and pm are not defined (several actuators or measurements,
    /// docs/conventions.md §11): their cells are empty.
    pub no_loop_margins: bool,
}

impl MarginCells {
    pub fn of(m: &crate::core::margins::Margins) -> Self {
        Self {
            values: Some((m.ms, m.mt, m.gm, m.pm)),
            no_loop_margins: !m.loop_at_a_time,
        }
    }

    pub(crate) fn cells(&self) -> [String; 4] {
        let inf = |x: Option<f64>| x.map(fmt_num).unwrap_or_else(|| "inf".into());
        match self.values {
            None => Default::default(),
            Some((ms, mt, _, _)) if self.no_loop_margins => {
                [fmt_num(ms), fmt_num(mt), String::new(), String::new()]
            }
            Some((ms, mt, gm, pm)) => [fmt_num(ms), fmt_num(mt), inf(gm), inf(pm)],
        }
    }

    pub(crate) fn parse(cells: [&str; 4]) -> Option<Self> {
        if cells.iter().all(|c| c.is_empty()) {
            return Some(Self::default());
        }
        if cells[2].is_empty() && cells[3].is_empty() {
            let num = |s: &str| s.parse::<f64>().ok().filter(|v| v.is_finite());
            return Some(Self {
                values: Some((num(cells[0])?, num(cells[1])?, None, None)),
                no_loop_margins: true,
            });
        }
        let num = |s: &str| s.parse::<f64>().ok().filter(|v| v.is_finite());
        let inf = |s: &str| -> Option<Option<f64>> {
            if s == "inf" {
                Some(None)
            } else {
                num(s).map(Some)
            }
        };
        Some(Self {
            values: Some((
                num(cells[0])?,
                num(cells[1])?,
                inf(cells[2])?,
                inf(cells[3])?,
            )),
            no_loop_margins: false,
        })
    }
}

/// One designs.csv row.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignRow {
    pub design_id: u64,
    /// The axis values, formatted ([`fmt_num`]), in axis order.
    pub axis_values: Vec<String>,
    pub status: SolveStatus,
    pub gamma: Option<f64>,
    /// Solved and gamma <= 1 + 1e-7.
    pub feasible: bool,
    pub tail_ok: Option<bool>,
    /// `;`-separated pair labels.
    pub binding: String,
    pub controller_order: Option<usize>,
    pub gamma_limit: Option<f64>,
    pub reduced: Reduced,
    pub margins: MarginCells,
    /// The second stage's cells: Some exactly in a sweep with one (its
    /// designs.csv has [`THEN_COLUMNS`]).
    pub then: Option<ThenCells>,
}

impl DesignRow {
    /// The row's fields in designs.csv's column order.
    pub fn to_record(&self) -> Vec<String> {
        let mut rec = Vec::with_capacity(self.axis_values.len() + 1 + DESIGN_COLUMNS.len());
        rec.push(self.design_id.to_string());
        rec.extend(self.axis_values.iter().cloned());
        rec.push(self.status.as_str().into());
        rec.push(self.gamma.map(fmt_num).unwrap_or_default());
        rec.push(self.feasible.to_string());
        rec.push(self.tail_ok.map(|b| b.to_string()).unwrap_or_default());
        rec.push(self.binding.clone());
        rec.push(
            self.controller_order
                .map(|o| o.to_string())
                .unwrap_or_default(),
        );
        rec.push(self.gamma_limit.map(fmt_num).unwrap_or_default());
        rec.extend(self.reduced.cells());
        rec.extend(self.margins.cells());
        if let Some(t) = &self.then {
            rec.extend(t.cells());
        }
        rec
    }

    /// The row as one CSV line (with its newline).
    pub fn to_line(&self) -> Vec<u8> {
        csv_line(&self.to_record())
    }
}

/// Fields as one CSV line (quoted where needed), with its newline.
pub fn csv_line(fields: &[String]) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(fields).expect("in-memory write");
    w.into_inner().expect("in-memory write")
}

/// Where each column of a designs.csv is, from its header: rows are read
/// by column name, never by offset.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignSchema {
    pub header: Vec<String>,
    /// The axis names, in order (the columns between design_id and status).
    pub axes: Vec<String>,
    columns: [usize; DESIGN_COLUMNS.len()],
    axis_columns: Vec<usize>,
    /// The header ends with [`THEN_COLUMNS`] (a second stage).
    pub then: bool,
}

impl DesignSchema {
    /// The schema of a grid with these axes (what the runner writes),
    /// with [`THEN_COLUMNS`] when its designs have a second stage.
    pub fn for_axes(axes: &[String], then: bool) -> Self {
        let mut header = vec!["design_id".to_string()];
        header.extend(axes.iter().cloned());
        header.extend(DESIGN_COLUMNS.iter().map(|c| c.to_string()));
        if then {
            header.extend(THEN_COLUMNS.iter().map(|c| c.to_string()));
        }
        Self::from_header(&header).expect("a designs header")
    }

    /// The schema of a header, or None when it is not a designs.csv header
    /// (design_id first, then the axes, then [`DESIGN_COLUMNS`], then
    /// perhaps [`THEN_COLUMNS`]).
    pub fn from_header(header: &[String]) -> Option<Self> {
        let full = header;
        let then = header.len() >= THEN_COLUMNS.len()
            && header[header.len() - THEN_COLUMNS.len()..]
                .iter()
                .zip(THEN_COLUMNS)
                .all(|(a, b)| a == b);
        let header = if then {
            &header[..header.len() - THEN_COLUMNS.len()]
        } else {
            header
        };
        let n = header.len();
        if n < 1 + DESIGN_COLUMNS.len() || header[0] != "design_id" {
            return None;
        }
        let tail = &header[n - DESIGN_COLUMNS.len()..];
        if tail.iter().zip(DESIGN_COLUMNS).any(|(a, b)| a != b) {
            return None;
        }
        let axes = header[1..n - DESIGN_COLUMNS.len()].to_vec();
        let find = |c: &str| header.iter().rposition(|h| h == c).expect("checked");
        let columns = DESIGN_COLUMNS.map(find);
        let axis_columns = (1..=axes.len()).collect();
        Some(Self {
            header: full.to_vec(),
            axes,
            columns,
            axis_columns,
            then,
        })
    }

    /// The column index of a named column (`design_id`, an axis, or one of
    /// [`DESIGN_COLUMNS`]).
    pub fn column(&self, name: &str) -> Option<usize> {
        if name == "design_id" {
            return Some(0);
        }
        if let Some(k) = DESIGN_COLUMNS.iter().position(|c| *c == name) {
            return Some(self.columns[k]);
        }
        if let Some(k) = THEN_COLUMNS.iter().position(|c| *c == name) {
            return self
                .then
                .then(|| self.header.len() - THEN_COLUMNS.len() + k);
        }
        self.axes
            .iter()
            .position(|a| a == name)
            .map(|k| self.axis_columns[k])
    }

    /// The header as one CSV line.
    pub fn header_line(&self) -> Vec<u8> {
        csv_line(&self.header)
    }

    /// Parses one row's fields, or None when they are not a row this
    /// schema writes (wrong field count, unknown status, bad number).
    pub fn parse(&self, fields: &[&str]) -> Option<DesignRow> {
        if fields.len() != self.header.len() {
            return None;
        }
        let col = |k: usize| fields[self.columns[k]];
        let opt_f64 = parse_cell::<f64>;
        let status = SolveStatus::ALL
            .iter()
            .copied()
            .find(|s| s.as_str() == col(0))?;
        let feasible = match col(2) {
            "true" => true,
            "false" => false,
            _ => return None,
        };
        let tail_ok = match col(3) {
            "" => None,
            "true" => Some(true),
            "false" => Some(false),
            _ => return None,
        };
        let controller_order = match col(5) {
            "" => None,
            s => Some(s.parse().ok()?),
        };
        Some(DesignRow {
            design_id: fields[0].parse().ok()?,
            axis_values: self
                .axis_columns
                .iter()
                .map(|c| fields[*c].to_string())
                .collect(),
            status,
            gamma: opt_f64(col(1))?,
            feasible,
            tail_ok,
            binding: col(4).to_string(),
            controller_order,
            gamma_limit: opt_f64(col(6))?,
            reduced: Reduced::parse(col(7), col(8))?,
            margins: MarginCells::parse([col(9), col(10), col(11), col(12)])?,
            then: if self.then {
                let k = self.header.len() - THEN_COLUMNS.len();
                Some(ThenCells::parse([fields[k], fields[k + 1], fields[k + 2]])?)
            } else {
                None
            },
        })
    }

    /// Parses one CSV line (without its newline). qsweep's rows quote no
    /// field (binding labels hold no comma), so a split on commas is the
    /// CSV reading of them; a quoted line is read by the csv crate.
    pub fn parse_line(&self, line: &str) -> Option<DesignRow> {
        if line.contains('"') {
            let mut r = csv::ReaderBuilder::new()
                .has_headers(false)
                .from_reader(line.as_bytes());
            let rec = r.records().next()?.ok()?;
            let fields: Vec<&str> = rec.iter().collect();
            return self.parse(&fields);
        }
        let fields: Vec<&str> = line.split(',').collect();
        self.parse(&fields)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row() -> DesignRow {
        DesignRow {
            design_id: 7,
            axis_values: vec!["0.35".into(), "4".into()],
            status: SolveStatus::Solved,
            gamma: Some(0.5),
            feasible: true,
            tail_ok: Some(false),
            binding: "n->u;d->y2".into(),
            controller_order: Some(12),
            gamma_limit: None,
            reduced: Reduced {
                order: Some(9),
                gamma: None,
            },
            margins: MarginCells {
                values: Some((1.5, 1.25, None, Some(45.5))),
                no_loop_margins: false,
            },
            then: None,
        }
    }

    /// Several actuators or measurements: gm and pm cells empty (not
    /// "inf"), and read back as such.
    #[test]
    fn output_margins_read_back_without_gm_pm() {
        let s = DesignSchema::for_axes(&["settle_time".into(), "q_order".into()], false);
        let mut r = row();
        r.margins = MarginCells {
            values: Some((2.5, 1.75, None, None)),
            no_loop_margins: true,
        };
        let line = String::from_utf8(r.to_line()).unwrap();
        assert!(line.trim_end().ends_with(",2.5,1.75,,"), "{line}");
        let back = s.parse_line(line.trim_end()).unwrap();
        assert_eq!(back.margins, r.margins);
    }

    #[test]
    fn a_row_reads_back_by_name_as_written() {
        let s = DesignSchema::for_axes(&["settle_time".into(), "q_order".into()], false);
        let line = String::from_utf8(row().to_line()).unwrap();
        assert_eq!(
            line,
            "7,0.35,4,solved,0.5,true,false,n->u;d->y2,12,,9,inf,1.5,1.25,inf,45.5\n"
        );
        assert_eq!(s.parse_line(line.trim_end()), Some(row()));
        assert_eq!(s.column("q_order"), Some(2));
        assert_eq!(s.column("gamma_limit"), Some(9));
    }

    /// A second stage's cells: written after the margins, read back; a
    /// t* without a solved status (or the reverse) is refused.
    #[test]
    fn second_stage_cells_read_back_and_must_agree_with_their_status() {
        let s = DesignSchema::for_axes(&["settle_time".into(), "q_order".into()], true);
        assert!(s.then);
        let mut r = row();
        r.then = Some(ThenCells {
            status: Some(SolveStatus::Solved),
            peak: Some(1.96),
            gamma: Some(1.0),
        });
        let line = String::from_utf8(r.to_line()).unwrap();
        assert!(line.ends_with(",45.5,solved,1.96,1\n"), "{line}");
        assert_eq!(s.parse_line(line.trim_end()), Some(r.clone()));
        assert_eq!(s.column("then_peak"), Some(s.header.len() - 2));
        // the schema of the header it wrote
        assert_eq!(DesignSchema::from_header(&s.header), Some(s.clone()));
        let bad = line.trim_end().replace(",solved,1.96,", ",numerical,1.96,");
        assert!(s.parse_line(&bad).is_none());
        let first_unsolved = line.trim_end().replace(",solved,1.96,1", ",,,");
        assert!(s.parse_line(&first_unsolved).is_some());
        // a schema without the columns neither writes nor finds them
        let plain = DesignSchema::for_axes(&["settle_time".into()], false);
        assert_eq!(plain.column("then_peak"), None);
    }

    #[test]
    fn rows_of_another_shape_are_refused() {
        let s = DesignSchema::for_axes(&["settle_time".into()], false);
        assert!(s.parse_line("7,0.35,solved,0.5,true,,,,,,,,,,").is_some());
        assert!(s.parse_line("7,0.35,solved,0.5,true,,,,,,,,,").is_none()); // short
        assert!(s.parse_line("7,0.35,done,0.5,true,,,,,,,,,,").is_none()); // status
        assert!(s.parse_line("7,0.35,solved,x,true,,,,,,,,,,").is_none()); // gamma
        assert!(s.parse_line("x,0.35,solved,0.5,true,,,,,,,,,,").is_none()); // id
        assert!(s.parse_line("7,0.35,solved,0.5,true,,,,,2.5,,,,").is_none()); // gamma, no order
        assert!(s.parse_line("7,0.35,solved,0.5,true,,,,x,,,,,").is_none()); // order
        assert!(
            s.parse_line("7,0.35,solved,0.5,true,,,,,,inf,1,2,3")
                .is_none()
        ); // ms
        assert!(s.parse_line("7,0.35,solved,0.5,true,,,,,,2,1,,3").is_none()); // gm
        assert!(DesignSchema::from_header(&["design_id".into(), "status".into()]).is_none());
    }
}
