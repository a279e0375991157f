//! `qsweep design --from RUN_DIR --id N` (or `--frontier-row K`): the
//! design of one row of a finished run, rebuilt from the sweep file its
//! run.json names (refused when the file's hash no longer matches) with
//! every axis value written through that axis's own `sets`
//! ([`DesignSpec::apply_targets`], as the grid writes them).

use std::path::{Path, PathBuf};

use crate::batch::frontier::FrontierSpec;
use crate::batch::grid::Grid;
use crate::core::lp::solve::Solver;
use crate::records::designs::DesignSchema;
use crate::records::format::parse_cell;
use crate::records::frontier::FrontierSchema;
use crate::records::manifest::{RunManifest, content_hash};
use crate::records::run_dir::{DESIGNS_CSV, FRONTIER_CSV, RUN_JSON};
use crate::records::summary::RowSource;
use crate::records::table::{Table, TableStream};
use crate::spec::{DesignSpec, SpecError};

/// Which row of a run directory to design.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunRow {
    /// designs.csv's row with this `design_id`.
    Design(u64),
    /// frontier.csv's K-th data row (1-based, as a spreadsheet counts).
    Frontier(usize),
}

/// A run row's design: the sweep spec with the row's values written in,
/// the run's solver, and what the row says (to check the design against).
#[derive(Debug, Clone)]
pub struct RowDesign {
    pub spec: DesignSpec,
    /// The solver run.json names (None: an older run.json without one).
    pub solver: Option<Solver>,
    pub source: RowSource,
}

impl RowDesign {
    /// Reads `run_dir`'s run.json, its sweep file (hash checked) and the
    /// row, and writes the row's axis values into the sweep's base design.
    /// Errors are input errors naming the file and what was expected.
    pub fn load(run_dir: &Path, row: RunRow) -> Result<Self, SpecError> {
        let manifest_path = run_dir.join(RUN_JSON);
        let shown = manifest_path.display().to_string();
        let manifest = RunManifest::read(&manifest_path).ok_or_else(|| {
            // a design's folder (its summary.json) inside a run directory
            let parent = run_dir
                .parent()
                .filter(|p| run_dir.join("summary.json").is_file() && p.join(RUN_JSON).is_file());
            let message = match parent {
                Some(p) => format!(
                    "expected a qsweep run.json: {} is a design's folder; --from takes its run directory, {}",
                    run_dir.display(),
                    p.display()
                ),
                None => "expected a qsweep run.json (is this a run directory?)".to_string(),
            };
            SpecError::new(&shown, "", message)
        })?;
        let sweep_path = PathBuf::from(&manifest.sweep_file);
        let bytes = std::fs::read(&sweep_path).map_err(|e| {
            SpecError::new(
                &shown,
                "sweep_file",
                format!(
                    "cannot read the sweep file `{}` it names ({e}); run from the directory the run was started in",
                    manifest.sweep_file
                ),
            )
        })?;
        let hash = content_hash(&bytes);
        if hash != manifest.sweep_hash {
            return Err(SpecError::new(
                &shown,
                "sweep_hash",
                format!(
                    "the sweep file `{}` has changed since this run (its hash is {}, the run's {}): its rows no longer describe it",
                    manifest.sweep_file, hash, manifest.sweep_hash
                ),
            ));
        }
        let mut spec = DesignSpec::from_file(&sweep_path)?;
        let grid = Grid::new(&spec, u64::MAX)?;
        let (values, status, gamma, label) = match row {
            RunRow::Design(id) => {
                let (status, gamma) = design_row(run_dir, id, grid.count)?;
                (grid.values(id), status, gamma, format!("design_id {id}"))
            }
            RunRow::Frontier(k) => {
                let (values, status, gamma) = frontier_row(run_dir, &spec, &grid, k)?;
                (values, status, gamma, format!("frontier row {k}"))
            }
        };
        for (axis, v) in grid.axes.iter().zip(&values) {
            spec.apply_targets(&axis.targets, *v).map_err(|e| {
                SpecError::new(
                    &spec.file,
                    format!("sweep.{}", axis.name),
                    format!("value {v}: {}: {}", e.key, e.message),
                )
            })?;
        }
        Ok(Self {
            spec,
            solver: manifest.solver.as_deref().and_then(Solver::parse),
            source: RowSource {
                run_dir: run_dir.display().to_string(),
                row: label,
                values: grid
                    .axes
                    .iter()
                    .map(|a| a.name.clone())
                    .zip(values)
                    .collect(),
                status,
                gamma,
            },
        })
    }
}

/// designs.csv's row `id`: its status and gamma.
fn design_row(run_dir: &Path, id: u64, count: u64) -> Result<(String, Option<f64>), SpecError> {
    let path = run_dir.join(DESIGNS_CSV);
    let file = path.display().to_string();
    let input = |m: String| SpecError::new(&file, "design_id", m);
    if id >= count {
        return Err(input(format!(
            "expected a design id from 0 to {}, got {id}",
            count - 1
        )));
    }
    let mut stream =
        TableStream::open(&path).map_err(|e| SpecError::new(&file, "", e.to_string()))?;
    let schema = DesignSchema::from_header(&stream.header)
        .ok_or_else(|| input("expected a qsweep designs.csv header".into()))?;
    for rec in stream.records() {
        let rec = rec.map_err(|e| SpecError::new(&file, "", e.to_string()))?;
        let fields: Vec<&str> = rec.iter().collect();
        if fields.first().and_then(|s| s.parse::<u64>().ok()) != Some(id) {
            continue;
        }
        let row = schema
            .parse(&fields)
            .ok_or_else(|| input(format!("row {id} is not a designs.csv row")))?;
        return Ok((row.status.as_str().to_string(), row.gamma));
    }
    Err(input(format!(
        "no row {id} (the run is not finished: `qsweep run --resume` completes it)"
    )))
}

/// frontier.csv's K-th row: every axis' value (the pushed one at the
/// frontier), the verdict and gamma.
fn frontier_row(
    run_dir: &Path,
    spec: &DesignSpec,
    grid: &Grid,
    k: usize,
) -> Result<(Vec<f64>, String, Option<f64>), SpecError> {
    let path = run_dir.join(FRONTIER_CSV);
    let file = path.display().to_string();
    let input = |m: String| SpecError::new(&file, "", m);
    let table = Table::read(&path).map_err(|e| input(e.to_string()))?;
    let schema = FrontierSchema::from_header(&table.header)
        .ok_or_else(|| input("expected a qsweep frontier.csv header".into()))?;
    let fs = FrontierSpec::new(spec, grid)?
        .ok_or_else(|| input("the sweep file has no [frontier] table".into()))?;
    if k == 0 || k > table.rows.len() {
        return Err(SpecError::new(
            &file,
            "frontier-row",
            format!("expected a row from 1 to {}, got {k}", table.rows.len()),
        ));
    }
    let row = &table.rows[k - 1];
    let cell = |c: usize| row.get(c).map(String::as_str).unwrap_or("");
    let number = |c: usize, name: &str| -> Result<Option<f64>, SpecError> {
        parse_cell::<f64>(cell(c))
            .ok_or_else(|| input(format!("row {k}: `{name}` is not a number: {}", cell(c))))
    };
    let verdict = cell(table.need("verdict").map_err(|e| input(e.to_string()))?).to_string();
    let gamma = number(
        table.need("gamma").map_err(|e| input(e.to_string()))?,
        "gamma",
    )?;
    let mut values = vec![f64::NAN; grid.axes.len()];
    let others = grid.axes.iter().enumerate().filter(|(i, _)| *i != fs.axis);
    for ((i, a), (c, name)) in others.zip(schema.others.iter().enumerate()) {
        if *name != a.name {
            return Err(input(format!(
                "expected the column `{}` where the file has `{name}`",
                a.name
            )));
        }
        values[i] = number(c, name)?.ok_or_else(|| input(format!("row {k}: `{name}` is empty")))?;
    }
    values[fs.axis] = number(schema.value_column(), &schema.pushed)?.ok_or_else(|| {
        input(format!(
            "row {k} has no frontier value of `{}` (verdict {verdict}): no design to rebuild",
            schema.pushed
        ))
    })?;
    Ok((values, verdict, gamma))
}
