//! `qsweep run` as a library function: a [`RunRequest`] (the sweep file,
//! read and checked, and the run's options) goes through the grid, the
//! frontier, the manifest and the pictures ([`run_pipeline`]), with a
//! progress sink and a cancel flag, and comes back as a [`RunOutcome`] or a
//! [`RunError`].
//!
//! The run directory's rules live here:
//! - one process per directory ([`RunDirLock`]);
//! - without `--force` or `--resume`, no file this run writes is
//!   overwritten (whether or not a run.json is there);
//! - `--force` removes qsweep's own outputs that the run does not rewrite
//!   (and never any other file), so that run.json describes what is on disk;
//! - run.json says `complete: true` only once every output of the run is
//!   on disk; `--resume` finishes what is missing (grid rows, the frontier).

use crate::records::run_dir::{
    DESIGNS_CSV, FRONTIER_CSV, FRONTIER_SVG, GAMMA_SVG, RUN_JSON, RUN_OUTPUTS, THEN_PEAK_SVG,
};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use crate::app::plot::plot_dir;
use crate::batch::frontier::{FrontierRun, FrontierSpec, FrontierSummary, run_frontier};
use crate::batch::grid::Grid;
use crate::batch::grid_rows::GridRows;
use crate::batch::limits::LimitTable;
use crate::batch::plants::PreparedPlants;
use crate::batch::progress::{Phase, Progress};
use crate::batch::runner::{
    MAX_THREADS, RunConfig, RunSummary, Shard, SweepInput, output_paths, run_sweep, schema,
};
use crate::batch::{RunError, atomic_write};
use crate::core::design::Solver;
use crate::plot::{PlotError, PlotOptions};
use crate::records::files::{create_dir_clean, remove_created};
use crate::records::lock::RunDirLock;
use crate::records::manifest::{FrontierManifest, RunManifest, content_hash, tool_version};
use crate::spec::{DesignSpec, SpecError};

/// How a run is to be carried out (the command line's options, resolved).
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Output directory (None: `results/<name>`).
    pub out: Option<PathBuf>,
    /// Worker threads (0: every core; at most [`MAX_THREADS`]).
    pub threads: usize,
    pub force: bool,
    pub resume: bool,
    /// A shard (None: the whole grid).
    pub shard: Option<Shard>,
    pub max_designs: u64,
    /// Only the frontier of the `[frontier]` table, not the grid.
    pub frontier_only: bool,
    pub solver: Solver,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            out: None,
            threads: 0,
            force: false,
            resume: false,
            shard: None,
            max_designs: crate::batch::grid::DEFAULT_MAX_DESIGNS,
            frontier_only: false,
            solver: Solver::Fast,
        }
    }
}

/// A checked run: the sweep file, its grid and frontier, and where and how
/// to run it.
#[derive(Debug, Clone)]
pub struct RunRequest {
    pub spec: DesignSpec,
    /// The sweep file's bytes (their hash names the run).
    pub sweep_bytes: Vec<u8>,
    pub grid: Grid,
    pub frontier: Option<FrontierSpec>,
    pub options: RunOptions,
    pub out_dir: PathBuf,
}

impl RunRequest {
    /// Reads and checks the sweep file at `path` for a run with `options`:
    /// every input error (exit code 2) is found here, before any file is
    /// written.
    pub fn load(path: &Path, options: RunOptions) -> Result<Self, RunError> {
        let file = path.display().to_string();
        let bytes = std::fs::read(path)
            .map_err(|e| SpecError::new(&file, "", format!("cannot read: {e}")))?;
        let spec = DesignSpec::from_str(&String::from_utf8_lossy(&bytes), &file)?;
        Self::from_spec(spec, bytes, options)
    }

    /// [`RunRequest::load`] of a sweep already read.
    pub fn from_spec(
        spec: DesignSpec,
        sweep_bytes: Vec<u8>,
        options: RunOptions,
    ) -> Result<Self, RunError> {
        spec.validate(true)?;
        if options.threads > MAX_THREADS {
            return Err(RunError::Usage(format!(
                "--threads {}: expected 0 (every core) to {MAX_THREADS}",
                options.threads
            )));
        }
        let grid = Grid::new(&spec, options.max_designs)?;
        spec.check_unswept_bounds(&grid.axes)?;
        let frontier = FrontierSpec::new(&spec, &grid)?;
        if options.frontier_only && frontier.is_none() {
            return Err(SpecError::new(
                &spec.file,
                "frontier",
                "--frontier-only needs a [frontier] table",
            )
            .into());
        }
        let out_dir = options
            .out
            .clone()
            .unwrap_or_else(|| PathBuf::from("results").join(&spec.name));
        Ok(Self {
            spec,
            sweep_bytes,
            grid,
            frontier,
            options,
            out_dir,
        })
    }

    /// The plan `--dry-run` prints.
    pub fn plan(&self) -> String {
        self.grid
            .describe(&self.spec, self.options.shard.map(|s| (s.index, s.count)))
    }

    /// The files this run writes.
    fn written(&self) -> Vec<String> {
        let o = &self.options;
        if let Some(s) = o.shard {
            let (csv, json) = output_paths(Path::new(""), Some(s));
            let pending = crate::records::run_dir::pending_rows_path(&csv);
            return vec![
                csv.display().to_string(),
                json.display().to_string(),
                pending.display().to_string(),
            ];
        }
        let mut w = vec![RUN_JSON.to_string()];
        if !o.frontier_only {
            w.push(DESIGNS_CSV.into());
            w.push(GAMMA_SVG.into());
        }
        if self.frontier.is_some() {
            w.push(FRONTIER_CSV.into());
            w.push(FRONTIER_SVG.into());
        }
        w
    }
}

/// What a run did.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    pub out_dir: PathBuf,
    /// The grid phase (None under `--frontier-only`).
    pub grid: Option<RunSummary>,
    /// The frontier phase, with the pushed axis' name.
    pub frontier: Option<(String, FrontierSummary)>,
    /// The pictures drawn.
    pub pictures: Vec<PathBuf>,
    /// Why pictures were not drawn (a bug in the plots, not in the
    /// results: the run still succeeds).
    pub plot_warning: Option<String>,
    /// Stopped by the cancel flag: what finished is on disk, run.json says
    /// `complete: false`, `--resume` continues.
    pub interrupted: bool,
    /// A shard of a sweep with a `[frontier]`: the frontier is left to a
    /// `--frontier-only` run after the merge.
    pub frontier_skipped: bool,
    /// qsweep outputs of an earlier run removed under `--force`.
    pub removed: Vec<PathBuf>,
}

/// Runs a checked request: the grid (unless `--frontier-only`), the
/// frontier, run.json and the pictures. `stop` is polled between batches
/// of the grid and between bisection steps of the frontier.
pub fn run_pipeline(
    req: &RunRequest,
    progress: &dyn Progress,
    stop: &AtomicBool,
) -> Result<RunOutcome, RunError> {
    let created = create_dir_clean(&req.out_dir)?;
    let result = run_locked(req, progress, stop);
    if result.is_err() {
        remove_created(&created); // only what is still empty
    }
    result
}

fn run_locked(
    req: &RunRequest,
    progress: &dyn Progress,
    stop: &AtomicBool,
) -> Result<RunOutcome, RunError> {
    let o = &req.options;
    let dir = &req.out_dir;
    let _lock = RunDirLock::acquire(dir)?;
    let hash = content_hash(&req.sweep_bytes);
    let (_, json_path) = output_paths(dir, o.shard);
    let previous = Previous::of(req, &json_path, &hash);
    let removed = clear_or_refuse(req, &json_path, &previous)?;
    let Previous {
        same_run,
        keeps_grid,
        ..
    } = previous;

    let more_outputs = o.shard.is_none();
    let cfg = RunConfig {
        out_dir: dir.clone(),
        threads: o.threads,
        resume: o.resume,
        shard: o.shard,
        solver: o.solver,
        more_outputs,
    };
    let mut outcome = RunOutcome {
        out_dir: dir.clone(),
        grid: None,
        frontier: None,
        pictures: Vec::new(),
        plot_warning: None,
        interrupted: false,
        frontier_skipped: false,
        removed,
    };
    let plants = PreparedPlants::new(&req.spec, &req.grid)?;
    // the grid's m* LPs, read back by the frontier that follows it
    let limits = if req.spec.gamma_limit {
        LimitTable::new(req.frontier.is_some() && o.shard.is_none())
    } else {
        LimitTable::disabled()
    };
    if !o.frontier_only {
        progress.phase(Phase::Grid);
        let input = SweepInput {
            spec: &req.spec,
            spec_bytes: &req.sweep_bytes,
            grid: &req.grid,
            plants: &plants,
            limits: &limits,
        };
        let summary = match run_sweep(&input, &cfg, progress, stop) {
            Ok(s) => s,
            Err(e) => {
                discard_if_empty(dir, &cfg, &req.grid);
                return Err(e);
            }
        };
        let interrupted = summary.interrupted;
        outcome.grid = Some(summary);
        if interrupted {
            outcome.interrupted = true;
            return Ok(outcome);
        }
    }
    if o.shard.is_some() {
        outcome.frontier_skipped = req.frontier.is_some();
        return Ok(outcome);
    }
    // the manifest the frontier and the pictures complete: the grid's, or
    // under --frontier-only the same run's (with its grid figures) or a new one
    let mut manifest = RunManifest::read(&json_path)
        // (not when --force removed that run's grid)
        .filter(|_| !o.frontier_only || (same_run && (keeps_grid || !o.force)))
        .unwrap_or_else(|| RunManifest::of_sweep(&req.spec, &hash, o.solver.name()));
    if o.frontier_only {
        manifest.complete = false;
        manifest.frontier = None;
        manifest.solver = Some(o.solver.name().into());
        atomic_write(&json_path, &manifest.to_bytes())?;
    }
    if let Some(fs) = &req.frontier {
        progress.phase(Phase::Frontier);
        // deterministic: under --resume it is computed again and replaces
        // an older one (the overwrite rules were applied above)
        // the grid's rows answer the candidates that are grid designs,
        // when designs.csv is whole and the manifest's (GridRows::open)
        let grid_rows = whole_grid_rows(&manifest, req);
        let run = FrontierRun {
            plants: &plants,
            grid: &req.grid,
            fs,
            solver: cfg.solver,
            limits: &limits,
            stop,
        };
        let Some(f) = run_frontier(&req.spec, &run, &cfg, grid_rows.as_ref())? else {
            outcome.interrupted = true;
            return Ok(outcome);
        };
        let name = fs.name(&req.grid).to_string();
        manifest.frontier = Some(frontier_manifest(&name, &f));
        atomic_write(&json_path, &manifest.to_bytes())?;
        outcome.frontier = Some((name, f));
    }
    progress.phase(Phase::Pictures);
    // pictures of what was just written. A picture that cannot be drawn
    // from the tables is a bug in the plots, not in the results: a
    // warning, and the run still succeeds. One that cannot be written is
    // an I/O error: run.json stays incomplete (the data files are on
    // disk), and `--resume` draws the pictures
    let opts = PlotOptions {
        skip_frontier: req.frontier.is_none(),
        skip_heatmap: o.frontier_only,
        lenient: true,
        ..PlotOptions::default()
    };
    match plot_dir(dir, dir, &opts) {
        Ok(files) => outcome.pictures = files,
        Err(PlotError::Io { path, source }) => return Err(RunError::Io { path, source }),
        Err(e) => outcome.plot_warning = Some(e.to_string()),
    }
    manifest.complete = manifest
        .grid
        .as_ref()
        .is_none_or(|g| g.finished == g.designs);
    atomic_write(&json_path, &manifest.to_bytes())?;
    Ok(outcome)
}

/// After a grid run that failed (a write, most often): when it was not a
/// resume and designs.csv holds no row (its header at most), its
/// designs.csv, run.json and pending rows are removed: nothing of the run is on disk
/// that a next run would have to `--force` away. Rows already written
/// stay, for `--resume`.
fn discard_if_empty(dir: &Path, cfg: &RunConfig, grid: &Grid) {
    if cfg.resume {
        return;
    }
    let (csv_path, json_path) = output_paths(dir, cfg.shard);
    let header = schema(grid).header_line();
    let holds_rows = std::fs::read(&csv_path)
        .map(|b| b.len() > header.len() || !header.starts_with(&b))
        .unwrap_or(false);
    if !holds_rows {
        let pending = crate::records::run_dir::pending_rows_path(&csv_path);
        for p in [&csv_path, &json_path, &pending] {
            let _ = std::fs::remove_file(p);
        }
    }
}

/// What the directory holds of an earlier run, for the overwrite rules.
struct Previous {
    /// Its manifest.
    old: Option<RunManifest>,
    /// Of the same sweep, tool and solver: `--frontier-only` adds its
    /// frontier to that run's manifest.
    same_run: bool,
    /// Its finished grid, which `--frontier-only --force` keeps (it is
    /// what the sweep gives).
    keeps_grid: bool,
}

impl Previous {
    fn of(req: &RunRequest, json_path: &Path, hash: &str) -> Self {
        let o = &req.options;
        let old = RunManifest::read(json_path);
        // an earlier run of the same sweep, tool and solver: `--frontier-only`
        // adds its frontier to that run's manifest
        let same_run = old.as_ref().is_some_and(|m| {
            m.sweep_hash == hash
                && m.tool == tool_version()
                && m.solver.as_deref() == Some(o.solver.name())
        });
        // its finished grid, which `--frontier-only --force` keeps (it is what
        // the sweep gives)
        let keeps_grid = o.frontier_only
            && same_run
            && old.as_ref().is_some_and(|m| {
                m.grid
                    .as_ref()
                    .is_some_and(|g| g.shard.is_none() && g.finished == g.designs)
            });
        Self {
            old,
            same_run,
            keeps_grid,
        }
    }
}

/// The overwrite rules: under `--force` every qsweep output this run does
/// not rewrite (or rewrites later) removed, and returned; else a refusal
/// where outputs of a run are present (`--resume` continues them) or
/// belong to another sweep, solver or qsweep version.
fn clear_or_refuse(
    req: &RunRequest,
    json_path: &Path,
    previous: &Previous,
) -> Result<Vec<PathBuf>, RunError> {
    let (o, dir) = (&req.options, &req.out_dir);
    let written = req.written();
    let Previous {
        old,
        same_run,
        keeps_grid,
    } = previous;
    let (same_run, keeps_grid) = (*same_run, *keeps_grid);
    let mut removed = Vec::new();
    if o.force {
        // every qsweep output this run does not rewrite, or rewrites later:
        // nothing stale stays beside the new run's files
        let mine: Vec<String> = match o.shard {
            Some(_) => written.clone(),
            None => RUN_OUTPUTS
                .iter()
                // a kept grid keeps its run.json too: its figures and
                // designs.csv's hash describe the rows kept, and the new
                // frontier reads them
                .filter(|n| {
                    !(keeps_grid && [DESIGNS_CSV, GAMMA_SVG, THEN_PEAK_SVG, RUN_JSON].contains(n))
                })
                .map(|n| n.to_string())
                .collect(),
        };
        for n in mine {
            let p = dir.join(&n);
            if p.is_file() {
                std::fs::remove_file(&p).map_err(|source| RunError::Io {
                    path: p.display().to_string(),
                    source,
                })?;
                removed.push(p);
            }
        }
    } else if !o.resume {
        if o.frontier_only && old.is_some() && !same_run {
            return Err(RunError::Exists(format!(
                "{} holds the results of another sweep, solver or qsweep version: use --force to replace them",
                json_path.display()
            )));
        }
        let present: Vec<&String> = written
            .iter()
            .filter(|n| dir.join(n).exists())
            // a frontier-only run adds its frontier to its run's run.json
            .filter(|n| !(o.frontier_only && *n == RUN_JSON && same_run))
            .collect();
        if !present.is_empty() {
            let names: Vec<&str> = present.iter().map(|s| s.as_str()).collect();
            return Err(RunError::Exists(format!(
                "{} already holds {} of a run: use --resume to continue it or --force to overwrite it",
                dir.display(),
                names.join(", ")
            )));
        }
    } else if o.frontier_only && old.is_some() && !same_run {
        // as a grid's resume checks (runner::check_resume)
        return Err(RunError::Resume(format!(
            "{}: the run was made from another sweep file, solver or qsweep version: use --force to start over",
            json_path.display()
        )));
    }
    Ok(removed)
}

/// run.json's record of a finished frontier.
fn frontier_manifest(name: &str, f: &FrontierSummary) -> FrontierManifest {
    FrontierManifest {
        minimize: name.to_string(),
        combinations: f.rows,
        verdicts: f
            .counts
            .iter()
            .map(|(v, n)| (v.as_str().to_string(), *n))
            .collect(),
        lps: f.lps,
        grid_lps: f.grid_lps,
        lp_ratio: f.lps as f64 / f.grid_lps.max(1) as f64,
        resolved_grid_lps: f.resolved_grid_lps,
        lp_ratio_resolved: f.lps as f64 / f.resolved_grid_lps.max(1) as f64,
        limit_lps: f.limit_lps,
        read_from_grid: Some(f.read_from_grid),
        wall_time_s: f.wall_seconds,
        frontier_hash: Some(f.hash.clone()),
    }
}

/// The grid's rows, for the frontier candidates that are grid designs:
/// only when designs.csv is whole and the manifest's ([`GridRows::open`]).
fn whole_grid_rows(manifest: &RunManifest, req: &RunRequest) -> Option<GridRows> {
    let dir = &req.out_dir;
    manifest
        .grid
        .as_ref()
        .filter(|g| g.shard.is_none() && g.finished == g.designs)
        .filter(|g| g.designs == req.grid.count)
        .and_then(|g| g.designs_hash.as_deref())
        .and_then(|hash| {
            let (csv, _) = output_paths(dir, None);
            GridRows::open(&csv, hash, &schema(&req.grid), req.grid.count)
        })
}

impl RunOutcome {
    /// The summary `qsweep run` prints (without `--quiet`).
    pub fn human_summary(&self, name: &str) -> String {
        let mut s = String::new();
        if let Some(g) = &self.grid {
            let counts: Vec<String> = g.counts.iter().map(|(st, n)| format!("{n} {st}")).collect();
            let now = g.finished - g.resumed_from;
            s += &format!(
                "{name}: {} of {} designs ({}), {} feasible; {now} solved now in {:.2} s ({:.0} designs/s, {} threads)\n",
                g.finished,
                g.total,
                counts.join(", "),
                g.feasible,
                g.wall_seconds,
                now as f64 / g.wall_seconds.max(1e-9),
                g.threads
            );
            s += &format!("  wrote {} and {}\n", g.csv.display(), g.json.display());
        }
        if let Some((axis, f)) = &self.frontier {
            let counts: Vec<String> = f
                .counts
                .iter()
                .map(|(v, n)| format!("{n} {}", v.as_str()))
                .collect();
            s += &format!(
                "  frontier of {axis} over {} combinations: {}; {} design LPs ({:.0} % of the {} of the full grid; {} read from the grid's rows) and {} at m = m* (gamma_limit, limit frontier) in {:.2} s\n",
                f.rows,
                counts.join(", "),
                f.lps,
                100.0 * f.lps as f64 / f.grid_lps.max(1) as f64,
                f.grid_lps,
                f.read_from_grid,
                f.limit_lps,
                f.wall_seconds
            );
            s += &format!("  wrote {}\n", f.csv.display());
        }
        if !self.pictures.is_empty() {
            let names: Vec<String> = self
                .pictures
                .iter()
                .map(|f| f.display().to_string())
                .collect();
            s += &format!("  wrote {}\n", names.join(", "));
        }
        s
    }
}
