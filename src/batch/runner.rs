//! `qsweep run`: solves every design of a grid in parallel and streams one
//! CSV row per design, in design_id order, to disk. Resumable and shardable.

use crate::records::run_dir::{DESIGNS_CSV, RUN_JSON, pending_rows_path};
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use rayon::prelude::*;

use super::evaluate::{Evaluated, StageTimes, evaluate};
use super::grid::Grid;
use super::limits::LimitTable;
pub use super::plants::PreparedPlants;
use super::progress::{Progress, with_stop_token};
use super::{RunError, atomic_write, content_hash};
use crate::core::design::{
    DesignBases, PreparedPlant, SolveOptions, Solver, WarmBases, WarmStart, limit_gamma,
    solve_design,
};
use crate::core::lp::SolveStatus;
use crate::core::lp::cancel::with_cancel;
use crate::records::designs::{DesignRow, DesignSchema};
use crate::records::format::fmt_num;
use crate::records::manifest::{
    AxisRecord, Fnv64, GridManifest, RunManifest, ShardRecord, tool_version,
};
use crate::spec::{DesignSpec, core_error};

pub use crate::records::designs::DESIGN_COLUMNS;

/// A deterministic 1/count of the designs: the warm-start trees
/// ([`Grid::warm_tree`]) with `tree % count == index - 1`, so that no
/// design's answer depends on a design of another shard.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 1-based.
    pub index: u64,
    pub count: u64,
}

impl Shard {
    /// Parses `K/N` with 1 <= K <= N.
    pub fn parse(s: &str) -> Option<Self> {
        let (k, n) = s.split_once('/')?;
        let (index, count) = (k.trim().parse().ok()?, n.trim().parse().ok()?);
        (1..=count)
            .contains(&index)
            .then_some(Self { index, count })
    }

    /// The shard's design ids, in increasing order.
    pub fn ids<'g>(&self, grid: &'g Grid) -> impl Iterator<Item = u64> + use<'g> {
        let (k, n) = (self.index - 1, self.count);
        (0..grid.count).filter(move |&id| n == 1 || grid.warm_tree(id) % n == k)
    }

    fn len(&self, grid: &Grid) -> u64 {
        self.ids(grid).count() as u64
    }

    /// The part file's stem: `part-K-of-N`.
    pub fn stem(&self) -> String {
        format!("part-{}-of-{}", self.index, self.count)
    }

    /// The shard a job scheduler's environment names, through `var` (the
    /// process environment in the binary): `SLURM_ARRAY_TASK_ID` with
    /// `SLURM_ARRAY_TASK_COUNT` (relative to `SLURM_ARRAY_TASK_MIN`,
    /// default 0), or `JOB_COMPLETION_INDEX` (0-based, Kubernetes indexed
    /// jobs) with `QSWEEP_SHARD_COUNT`. None when neither is set; an error
    /// (exit code 2) when a value is not a number, an index comes without
    /// its count, or they do not fit together.
    pub fn from_env(var: &dyn Fn(&str) -> Option<String>) -> Result<Option<Self>, RunError> {
        let bad = |m: String| RunError::Usage(m);
        let num = |k: &str| -> Result<Option<u64>, RunError> {
            match var(k) {
                None => Ok(None),
                Some(v) => v.trim().parse::<u64>().map(Some).map_err(|_| {
                    bad(format!(
                        "{k}={v:?}: expected a non-negative integer (or give --shard K/N)"
                    ))
                }),
            }
        };
        let id = num("SLURM_ARRAY_TASK_ID")?;
        let count = num("SLURM_ARRAY_TASK_COUNT")?;
        match (id, count) {
            (Some(id), Some(count)) => {
                let min = num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
                let index = id.checked_sub(min).map(|k| k + 1);
                return match index.filter(|k| *k <= count && count > 0) {
                    Some(index) => Ok(Some(Self { index, count })),
                    None => Err(bad(format!(
                        "SLURM_ARRAY_TASK_ID {id} does not fit SLURM_ARRAY_TASK_MIN {min} and SLURM_ARRAY_TASK_COUNT {count}: use --shard K/N"
                    ))),
                };
            }
            (Some(_), None) => {
                return Err(bad(
                    "SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not: give --shard K/N".into(),
                ));
            }
            (None, Some(_)) => {
                return Err(bad(
                    "SLURM_ARRAY_TASK_COUNT is set but SLURM_ARRAY_TASK_ID is not: give --shard K/N".into(),
                ));
            }
            (None, None) => {}
        }
        if let Some(idx) = num("JOB_COMPLETION_INDEX")? {
            let count = num("QSWEEP_SHARD_COUNT")?.ok_or_else(|| {
                bad("JOB_COMPLETION_INDEX is set but QSWEEP_SHARD_COUNT is not: give the number of shards, or --shard K/N".into())
            })?;
            if idx >= count {
                return Err(bad(format!(
                    "JOB_COMPLETION_INDEX {idx} >= QSWEEP_SHARD_COUNT {count}"
                )));
            }
            return Ok(Some(Self {
                index: idx + 1,
                count,
            }));
        }
        Ok(None)
    }
}

/// How a run is carried out.
#[derive(Debug, Clone)]
pub struct RunConfig {
    pub out_dir: PathBuf,
    /// 0: all cores.
    pub threads: usize,
    /// Continue the rows on disk (else start afresh: the caller has
    /// decided that the directory's files may be overwritten).
    pub resume: bool,
    pub shard: Option<Shard>,
    /// The LP solver of the designs and of gamma_limit's m* LPs.
    pub solver: Solver,
    /// More outputs follow the grid (the frontier, the pictures): run.json
    /// then stays `complete: false` after the grid, until they are written.
    pub more_outputs: bool,
}

/// The most worker threads a run accepts (`--threads`): beyond this a
/// machine spends its time switching between them.
pub const MAX_THREADS: usize = 1024;

/// Worker threads for `threads` (0: every core).
pub fn resolve_threads(threads: usize) -> usize {
    if threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        threads
    }
}

/// What a run did.
#[derive(Debug, Clone)]
pub struct RunSummary {
    pub csv: PathBuf,
    pub json: PathBuf,
    /// Designs this run (or shard) covers.
    pub total: u64,
    /// Rows on disk at the end.
    pub finished: u64,
    /// Rows that were already on disk (resume).
    pub resumed_from: u64,
    pub counts: Vec<(SolveStatus, u64)>,
    pub feasible: u64,
    pub wall_seconds: f64,
    pub threads: usize,
    pub interrupted: bool,
}

/// designs.csv's schema for a grid.
pub fn schema(grid: &Grid) -> DesignSchema {
    let names: Vec<String> = grid.axes.iter().map(|a| a.name.clone()).collect();
    DesignSchema::for_axes(&names, grid.rows_have_then())
}

/// gamma at m* for the design's bounds ([`limit_gamma`]): the best
/// any stable Q of any order can do; None unless solved.
pub fn gamma_limit(prep: &PreparedPlant, grid: &Grid, id: u64, solver: Solver) -> Option<f64> {
    limit_gamma(prep, grid.point(id), solver)
}

/// How a design starts, given its warm predecessors' optimal bases
/// ([`warm_bases`]): from the first of them that reaches its optimum, or
/// cold (a root, or no predecessor has one); always cold (`Off`) on
/// clarabel. (The second stage's: [`SolveOptions::warm_from`].)
pub fn warm_start(solver: Solver, bases: &WarmBases) -> WarmStart<'_> {
    SolveOptions::new(solver).warm_from(bases).warm
}

/// The optimal bases that start design `id` ([`Grid::warm_predecessors`]
/// that have one, in that order), each found by [`basis_of`].
pub fn warm_bases(
    prep: &PreparedPlant,
    grid: &Grid,
    id: u64,
    solver: Solver,
    known: &dyn Fn(u64) -> Option<DesignBases>,
) -> WarmBases {
    if solver == Solver::Clarabel {
        return WarmBases::default();
    }
    let mut memo = std::collections::HashMap::new();
    let found: Vec<DesignBases> = grid
        .warm_predecessors(id)
        .into_iter()
        .map(|p| basis_with(prep, grid, p, solver, known, &mut memo))
        .collect();
    gather(found)
}

/// The predecessors' bases in order, each LP's that exist.
fn gather(found: Vec<DesignBases>) -> WarmBases {
    let mut w = WarmBases::default();
    for b in found {
        w.design.extend(b.design);
        w.then.extend(b.then);
    }
    w
}

/// The optimal basis that design `id`'s own solve ends with, found by
/// solving its warm-start ancestors (parents, and the other predecessors
/// their starts need: [`warm_bases`]) from the nearest whose basis `known`
/// holds (`Some(basis or None)`), or from its tree's root: exactly the
/// answers [`evaluate`] gets, so a design solved after a resume, in
/// another batch or another shard is solved from the same bases.
pub fn basis_of(
    prep: &PreparedPlant,
    grid: &Grid,
    id: u64,
    solver: Solver,
    known: &dyn Fn(u64) -> Option<DesignBases>,
) -> DesignBases {
    if solver == Solver::Clarabel {
        return DesignBases::default();
    }
    basis_with(
        prep,
        grid,
        id,
        solver,
        known,
        &mut std::collections::HashMap::new(),
    )
}

/// [`basis_of`], with the bases solved on the way in `memo`.
fn basis_with(
    prep: &PreparedPlant,
    grid: &Grid,
    id: u64,
    solver: Solver,
    known: &dyn Fn(u64) -> Option<DesignBases>,
    memo: &mut std::collections::HashMap<u64, DesignBases>,
) -> DesignBases {
    if let Some(b) = known(id).or_else(|| memo.get(&id).cloned()) {
        return b;
    }
    // up the parents to a design whose basis is at hand, then down, each
    // design from its predecessors' bases (the parent's just solved)
    let mut path = vec![id];
    while let Some(p) = grid.warm_parent(*path.last().expect("non-empty")) {
        if known(p).is_some() || memo.contains_key(&p) {
            break;
        }
        path.push(p);
    }
    for &d in path.iter().rev() {
        let found: Vec<DesignBases> = grid
            .warm_predecessors(d)
            .into_iter()
            .map(|p| basis_with(prep, grid, p, solver, known, memo))
            .collect();
        let bases = gather(found);
        let basis = solve_design(
            prep,
            &grid.point(d),
            &SolveOptions::new(solver).warm_from(&bases),
        )
        .map(|mut r| r.take_bases())
        .unwrap_or_default();
        memo.insert(d, basis);
    }
    memo.get(&id).cloned().unwrap_or_default()
}

/// Wall time a batch's parallel pass aims at ([`next_batch`]).
pub const BATCH_SECONDS: f64 = 1.0;

/// The smallest and largest batch (designs) at `threads` threads: 128 and
/// 512 per thread, at least [`super::grid::WARM_ALTERNATIVE_STRIDE`] (a
/// design's warm predecessors are then in its batch or the one before,
/// whose bases are kept).
pub fn batch_bounds(threads: usize) -> (u64, u64) {
    let floor = super::grid::WARM_ALTERNATIVE_STRIDE;
    (
        (128 * threads as u64).max(floor),
        (512 * threads as u64).max(floor),
    )
}

/// The next batch's size after a pass of `designs` took `wall`: the size
/// whose pass would take [`BATCH_SECONDS`] at that pace, within
/// `smallest..=largest`. A batch is one parallel pass, which waits for its
/// longest job (larger batches: fewer waits; the mass-spring at 2 threads
/// has a parallel efficiency of 0.98-1.00 with 512 designs per thread,
/// 0.96 with 128), and what a kill -9 can lose (smaller: at most about a
/// second, or one smallest batch, of work). The rows do not depend on it:
/// every design is solved from the same bases in any batch.
pub fn next_batch(designs: usize, wall: std::time::Duration, smallest: u64, largest: u64) -> u64 {
    let pace = designs as f64 / wall.as_secs_f64().max(1e-6);
    ((pace * BATCH_SECONDS) as u64).clamp(smallest, largest)
}

/// A batch's designs of one warm-start tree, weighed for the order of the
/// parallel pass (costliest first): a design's LP and its reduction grow
/// about quadratically in its Q order (the LP's columns, the controller's
/// order), plus a few columns and states it has at any Q order; the count
/// alone put a tree of 40 designs at Q order 49 behind one of 41 at Q order
/// 5, and the pass ended with one worker on it (double tank, 2 threads:
/// parallel efficiency 0.90-0.93 by count, 0.97-0.98 by this weight).
fn tree_cost(grid: &Grid, ids: &[u64]) -> u64 {
    let m = ids.first().map_or(0, |&id| grid.point(id).q_order) as u64 + 4;
    ids.len() as u64 * m * m
}

/// One unit of a batch's parallel pass.
enum Job<'a> {
    /// gamma_limit of a bound set (its key, one design of it).
    Limit(&'a Vec<u64>, u64),
    /// The batch's designs of one warm-start tree, in id order.
    Tree(&'a [u64]),
}

enum JobDone {
    /// A bound set's gamma_limit, with the design id it was solved at.
    Limit(Vec<u64>, u64, Option<f64>),
    /// A gamma_limit job a stop kept from starting.
    Skipped,
    /// Rows (None: not done, stopped) and the designs' bases.
    Rows(
        Vec<(u64, Option<(Evaluated, std::time::Duration)>)>,
        std::collections::HashMap<u64, DesignBases>,
    ),
}

/// Output file names for a run or a shard.
pub fn output_paths(dir: &Path, shard: Option<Shard>) -> (PathBuf, PathBuf) {
    match shard {
        None => (dir.join(DESIGNS_CSV), dir.join(RUN_JSON)),
        Some(s) => (
            dir.join(format!("designs.{}.csv", s.stem())),
            dir.join(format!("run.{}.json", s.stem())),
        ),
    }
}

/// The prepared plant of a grid with one plant value (no `plant.NAME`
/// axis): one generalized plant, stabilizer and Markov data (to the grid's
/// longest horizon) shared by the grid run and the frontier. A grid with
/// several plant values has one per value: [`PreparedPlants`].
pub fn prepare(spec: &DesignSpec, grid: &Grid) -> Result<PreparedPlant, RunError> {
    if grid.plant_count() != 1 {
        return Err(RunError::Usage(format!(
            "the grid has {} plant values: prepare them with PreparedPlants",
            grid.plant_count()
        )));
    }
    PreparedPlant::new(&spec.plant, spec.stabilizer.clone(), grid.samples_needed())
        .map_err(|e| RunError::Spec(core_error(spec, &e)))
}

/// What a grid run works on: the sweep and its file's bytes (hashed into
/// the manifest), its grid, its prepared plants and the run's m* answers.
#[derive(Clone, Copy)]
pub struct SweepInput<'a> {
    pub spec: &'a DesignSpec,
    pub spec_bytes: &'a [u8],
    pub grid: &'a Grid,
    pub plants: &'a PreparedPlants,
    pub limits: &'a LimitTable,
}

/// designs.csv and run.json of a grid run as they are written: the open
/// table, the rows finished (kept by a resume or solved now), their status
/// counts and the content hash of the bytes written so far.
struct GridOutput {
    csv_path: PathBuf,
    json_path: PathBuf,
    file: File,
    /// Rows finished after a design a stop skipped, by design id
    /// (status, feasibility, line): kept in [`pending_rows_path`]'s file
    /// until designs.csv reaches them.
    pending: std::collections::BTreeMap<u64, Finished>,
    /// gamma_limit values a stopped run finished for bound sets whose rows
    /// it did not finish, by bound set: kept in the pending
    /// file (`L,` lines) so that a resume does not solve them again.
    known_limits: LimitValues,
    done: u64,
    resumed_from: u64,
    counts: Counts,
    feasible: u64,
    csv_hash: Fnv64,
    last_sync: Instant,
}

impl GridOutput {
    /// Continues an interrupted run's designs.csv (`--resume`, checked by
    /// [`check_resume`]) or starts it afresh with its header (truncating
    /// an earlier file; what may be overwritten is the pipeline's decision,
    /// `app::run::run_pipeline`).
    fn open(input: &SweepInput<'_>, cfg: &RunConfig, hash: &str) -> Result<Self, RunError> {
        let shard = cfg.shard.unwrap_or(Shard { index: 1, count: 1 });
        let (csv_path, json_path) = output_paths(&cfg.out_dir, cfg.shard);
        let schema = schema(input.grid);
        let exists = csv_path.exists() || json_path.exists();
        let resumed = if exists && cfg.resume {
            check_resume(
                &csv_path, &json_path, hash, cfg.solver, &schema, shard, input.grid,
            )?
        } else {
            None
        };
        let io = io_error(&csv_path);
        // pending rows are kept only by a resume of a checked run
        let checked = resumed.is_some();
        let (done, counts, feasible, csv_hash) = match resumed {
            Some(r) => (r.kept, r.counts, r.feasible, r.hash),
            None => {
                let head = schema.header_line();
                let mut f = File::create(&csv_path).map_err(&io)?;
                f.write_all(&head).map_err(&io)?;
                f.sync_all().map_err(&io)?;
                let mut h = Fnv64::default();
                h.update(&head);
                (0, Counts::new(), 0, h)
            }
        };
        let file = OpenOptions::new()
            .append(true)
            .open(&csv_path)
            .map_err(&io)?;
        let pending_path = pending_rows_path(&csv_path);
        let (pending, known_limits) = if checked {
            read_pending(&pending_path, &schema, done)
        } else {
            Default::default()
        };
        if pending.is_empty() && known_limits.is_empty() && pending_path.exists() {
            std::fs::remove_file(&pending_path).map_err(io_error(&pending_path))?;
        }
        Ok(Self {
            csv_path,
            json_path,
            file,
            pending,
            known_limits: known_limits
                .into_iter()
                .map(|(id, g)| (input.grid.limit_key(id), (id, g)))
                .collect(),
            done,
            resumed_from: done,
            counts,
            feasible,
            csv_hash,
            last_sync: Instant::now(),
        })
    }

    /// Appends a batch's rows (by design id, in id order) to designs.csv,
    /// with the pending rows that fill in among them, up to the first
    /// design not finished (None: skipped after a stop); the rows finished
    /// after it go to the pending file, for `--resume`. Returns whether
    /// every row was written. Synced to disk at least every two seconds.
    fn append(&mut self, rows: Vec<(u64, Option<Finished>)>) -> Result<bool, RunError> {
        let mut buf = Vec::new();
        let mut later = Vec::new();
        let mut all = true;
        for (id, r) in rows {
            let r = r.or_else(|| self.pending.remove(&id));
            match r {
                Some(f) if all && f.limit_known => {
                    *self.counts.entry(f.row.status).or_default() += 1;
                    self.feasible += f.row.feasible as u64;
                    buf.extend_from_slice(&f.row.to_line());
                    self.done += 1;
                }
                Some(f) => {
                    all &= f.limit_known;
                    later.push((id, f));
                }
                None => all = false,
            }
        }
        self.csv_hash.update(&buf);
        let io = io_error(&self.csv_path);
        self.file.write_all(&buf).map_err(&io)?;
        if !later.is_empty() {
            self.pending.extend(later);
            self.write_pending()?;
        }
        if self.last_sync.elapsed().as_secs_f64() > 2.0 {
            self.file.sync_data().map_err(&io)?;
            self.last_sync = Instant::now();
        }
        Ok(all)
    }

    /// The pending rows' file, whole (or removed when none is left).
    fn write_pending(&self) -> Result<(), RunError> {
        let path = pending_rows_path(&self.csv_path);
        if self.pending.is_empty() && self.known_limits.is_empty() {
            if path.exists() {
                std::fs::remove_file(&path).map_err(io_error(&path))?;
            }
            return Ok(());
        }
        let mut bytes = Vec::new();
        for f in self.pending.values() {
            bytes.extend_from_slice(if f.limit_known { b"=," } else { b"?," });
            bytes.extend_from_slice(&f.row.to_line());
        }
        let mut known: Vec<&(u64, Option<f64>)> = self.known_limits.values().collect();
        known.sort_by_key(|(id, _)| *id);
        for (id, g) in known {
            let g = g.map(fmt_num).unwrap_or_default();
            bytes.extend_from_slice(format!("L,{id},{g}\n").as_bytes());
        }
        atomic_write(&path, &bytes)
    }

    /// run.json of the run so far: `complete` as given, the wall time and,
    /// at the run's end (`ended`) with every row in, designs.csv's content
    /// hash.
    fn manifest(
        &self,
        run: &GridRunContext<'_>,
        complete: bool,
        ended: bool,
        wall: f64,
    ) -> RunManifest {
        let RunSetting {
            input,
            cfg,
            hash,
            threads,
            total,
        } = *run.setting;
        let grid = input.grid;
        let times = run.times;
        let solved_now = self.done - self.resumed_from;
        let all_rows = self.done == total;
        RunManifest {
            complete,
            grid: Some(GridManifest {
                axes: grid
                    .axes
                    .iter()
                    .map(|a| AxisRecord {
                        name: a.name.clone(),
                        count: a.values.len(),
                        values: if a.values.len() <= 1000 {
                            a.values.clone()
                        } else {
                            vec![a.values[0], a.values[a.values.len() - 1]]
                        },
                        sets: a.sets.clone(),
                    })
                    .collect(),
                grid_designs: grid.count,
                shard: cfg.shard.map(|s| ShardRecord {
                    index: s.index,
                    count: s.count,
                }),
                designs: total,
                finished: self.done,
                resumed_from: self.resumed_from,
                status_counts: SolveStatus::ALL
                    .iter()
                    .map(|s| {
                        (
                            s.as_str().to_string(),
                            self.counts.get(s).copied().unwrap_or(0),
                        )
                    })
                    .collect(),
                feasible: self.feasible,
                wall_time_s: wall,
                designs_per_second: if wall > 0.0 {
                    solved_now as f64 / wall
                } else {
                    0.0
                },
                threads,
                fast_fallbacks: times.fallbacks.load(Ordering::Relaxed),
                warm_started: times.warm.load(Ordering::Relaxed),
                design_median_us: times.per_design.median().map(|s| s * 1e6),
                stage_seconds: times.seconds(),
                parallel_efficiency: times.parallel_efficiency(threads),
                designs_hash: (all_rows && ended).then(|| self.csv_hash.hex()),
                merged_from: None,
            }),
            ..RunManifest::of_sweep(input.spec, hash, cfg.solver.name())
        }
    }
}

/// The pending rows of a stopped run ([`pending_rows_path`]) after the
/// `done` rows designs.csv keeps, and its finished gamma_limit values.
/// A row line is `=,` (complete) or `?,` (its gamma_limit still to solve)
/// and a designs.csv row of `schema`; a value line is `L,<a design id of
/// the bound set>,<gamma_limit or empty>`. A torn or foreign line is
/// dropped (what it held is solved again).
fn read_pending(
    path: &Path,
    schema: &DesignSchema,
    done: u64,
) -> (
    std::collections::BTreeMap<u64, Finished>,
    std::collections::BTreeMap<u64, Option<f64>>,
) {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let mut rows = std::collections::BTreeMap::new();
    let mut limits = std::collections::BTreeMap::new();
    for l in text.split_inclusive('\n').filter(|l| l.ends_with('\n')) {
        let Some((tag, rest)) = l.split_at_checked(2) else {
            continue;
        };
        let rest = rest.trim_end_matches('\n');
        match tag {
            "=," | "?," => {
                if let Some(row) = schema.parse_line(rest)
                    && row.design_id >= done
                {
                    let limit_known = tag == "=,";
                    rows.insert(row.design_id, Finished { row, limit_known });
                }
            }
            "L," => {
                let Some((id, g)) = rest.split_once(',') else {
                    continue;
                };
                let g = if g.is_empty() {
                    Some(None)
                } else {
                    g.parse().ok().map(Some)
                };
                if let (Ok(id), Some(g)) = (id.parse(), g) {
                    limits.insert(id, g);
                }
            }
            _ => {}
        }
    }
    (rows, limits)
}

/// An I/O error on `path`.
fn io_error(path: &Path) -> impl Fn(std::io::Error) -> RunError + use<> {
    let path = path.display().to_string();
    move |source| RunError::Io {
        path: path.clone(),
        source,
    }
}

/// What stays fixed through a grid run.
#[derive(Clone, Copy)]
struct RunSetting<'a> {
    input: &'a SweepInput<'a>,
    cfg: &'a RunConfig,
    /// The sweep file's content hash.
    hash: &'a str,
    threads: usize,
    /// The designs of the run (of its shard).
    total: u64,
}

/// A grid run's setting with what its batches share: the stage times,
/// the stop flag and the progress display.
struct GridRunContext<'a> {
    setting: &'a RunSetting<'a>,
    times: &'a StageTimes,
    progress: &'a dyn Progress,
    stop: &'a AtomicBool,
}

/// gamma_limit values by bound set ([`Grid::limit_key`]), each with a
/// design id of its set (how the pending file names the set).
type LimitValues = std::collections::HashMap<Vec<u64>, (u64, Option<f64>)>;

/// A batch solved: its rows in design-id order (None: skipped after a
/// stop) with their time, its bound sets' gamma_limit and the designs'
/// optimal bases.
struct BatchDone {
    rows: Vec<(u64, Option<(Evaluated, std::time::Duration)>)>,
    limits: LimitValues,
    bases: std::collections::HashMap<u64, DesignBases>,
}

impl GridRunContext<'_> {
    /// Solves the designs `chunk` and the gamma_limit of each distinct
    /// bound set among them and among `limit_only` (pending rows whose
    /// gamma_limit a stop left unsolved), as one parallel pass on `pool`: no barrier
    /// between the two kinds. Designs go tree by tree (each tree's in id
    /// order, parents first, warm-started from `known` and from each
    /// other), the costliest trees first, then the m* LPs, so that the
    /// pass does not end with one thread on a long job.
    fn solve_batch(
        &self,
        pool: &rayon::ThreadPool,
        token: &Arc<AtomicBool>,
        chunk: &[u64],
        limit_only: &[u64],
        known_limits: &LimitValues,
        known_before: &std::collections::HashMap<u64, DesignBases>,
    ) -> BatchDone {
        let SweepInput {
            spec,
            grid,
            plants,
            limits,
            ..
        } = *self.setting.input;
        let solver = self.setting.cfg.solver;
        let times = self.times;
        let names = spec.channel_names();
        let mut keys: Vec<(Vec<u64>, u64)> = Vec::new();
        let mut trees: Vec<(u64, Vec<u64>)> = Vec::new();
        let mut tree_slot = std::collections::HashMap::new();
        let mut limits_known = std::collections::HashMap::new();
        for &id in chunk.iter().chain(limit_only) {
            let k = grid.limit_key(id);
            if let Some(known) = known_limits.get(&k) {
                limits_known.insert(k, *known);
                continue;
            }
            if keys.last().is_none_or(|(last, _)| *last != k) && !keys.iter().any(|(x, _)| *x == k)
            {
                keys.push((k, id));
            }
        }
        for &id in chunk {
            let t = grid.warm_tree(id);
            let slot = *tree_slot.entry(t).or_insert_with(|| {
                trees.push((t, Vec::new()));
                trees.len() - 1
            });
            trees[slot].1.push(id);
        }
        // trees: a chain of designs each, cold above WARM_COLUMNS
        trees.sort_by_cached_key(|(t, ids)| (std::cmp::Reverse(tree_cost(grid, ids)), *t));
        let jobs: Vec<Job> = trees
            .iter()
            .map(|(_, ids)| Job::Tree(ids))
            .chain(keys.iter().map(|(k, id)| Job::Limit(k, *id)))
            .collect();
        let run_job = |job: &Job| match job {
            Job::Limit(k, id) => {
                if self.stop.load(Ordering::Relaxed) {
                    // not started: its rows wait for a resume
                    return JobDone::Skipped;
                }
                let t = Instant::now();
                let prep = plants.of(grid, *id);
                let (g, _) = with_cancel(Some(token), || {
                    limits.gamma_limit(prep, grid.point(*id), solver)
                });
                StageTimes::add(&times.gamma_limit, t);
                if self.stop.load(Ordering::SeqCst) {
                    // cut short, or finished as the stop came: solved again
                    return JobDone::Skipped;
                }
                JobDone::Limit((*k).clone(), *id, g)
            }
            Job::Tree(ids) => {
                let mut local: std::collections::HashMap<u64, DesignBases> =
                    std::collections::HashMap::new();
                let mut rows = Vec::with_capacity(ids.len());
                for &id in ids.iter() {
                    if self.stop.load(Ordering::Relaxed) {
                        rows.push((id, None));
                        continue;
                    }
                    let t = Instant::now();
                    // a warm-start tree never crosses plant values
                    // (plant axes are no warm axes): one plant
                    let prep = plants.of(grid, id);
                    let known = |d: u64| local.get(&d).or_else(|| known_before.get(&d)).cloned();
                    let bases = warm_bases(prep, grid, id, solver, &known);
                    StageTimes::add(&times.design_lp, t);
                    let opts = SolveOptions::new(solver).warm_from(&bases);
                    let mut e = with_cancel(Some(token), || {
                        evaluate(prep, grid, &names, id, times, opts)
                    });
                    if self.stop.load(Ordering::SeqCst) {
                        // cut short, or finished as the stop came: solved again
                        rows.push((id, None));
                        continue;
                    }
                    if solver == Solver::Fast {
                        local.insert(id, std::mem::take(&mut e.bases));
                    }
                    self.progress.advance(1);
                    rows.push((id, Some((e, t.elapsed()))));
                }
                JobDone::Rows(rows, local)
            }
        };
        let pass = Instant::now();
        let done_jobs: Vec<JobDone> = pool.install(|| {
            jobs.par_iter()
                .with_max_len(1)
                .map(|job| {
                    let busy = Instant::now();
                    let done = run_job(job);
                    StageTimes::add(&times.pass_busy, busy);
                    done
                })
                .collect()
        });
        StageTimes::add(&times.pass_wall, pass);
        let mut done = BatchDone {
            rows: Vec::with_capacity(chunk.len()),
            limits: limits_known,
            bases: std::collections::HashMap::new(),
        };
        for d in done_jobs {
            match d {
                JobDone::Limit(k, id, g) => {
                    done.limits.insert(k, (id, g));
                }
                JobDone::Skipped => {}
                JobDone::Rows(rows, local) => {
                    done.rows.extend(rows);
                    done.bases.extend(local);
                }
            }
        }
        done.rows.sort_unstable_by_key(|(id, _)| *id);
        done
    }

    /// A solved batch's rows, each with its bound set's gamma_limit when a
    /// stop did not keep it from being solved, in design-id order; None
    /// for a design skipped after a stop.
    fn format_rows(
        &self,
        rows: Vec<(u64, Option<(Evaluated, std::time::Duration)>)>,
        limits: &LimitValues,
    ) -> Vec<(u64, Option<Finished>)> {
        let grid = self.setting.input.grid;
        let times = self.times;
        rows.into_iter()
            .map(|(id, e)| {
                let limit = limits.get(&grid.limit_key(id)).map(|(_, g)| *g);
                let row = e.map(|(mut e, spent)| {
                    let t = Instant::now();
                    e.row.gamma_limit = limit.flatten();
                    times.per_design.record(spent + t.elapsed());
                    StageTimes::add(&times.format, t);
                    Finished {
                        row: e.row,
                        limit_known: limit.is_some(),
                    }
                });
                (id, row)
            })
            .collect()
    }
}

/// Runs the sweep. `stop` is polled between batches (Ctrl-C, SIGTERM): the
/// rows finished by then are on disk and `--resume` continues from them.
pub fn run_sweep(
    input: &SweepInput<'_>,
    cfg: &RunConfig,
    progress: &dyn Progress,
    stop: &AtomicBool,
) -> Result<RunSummary, RunError> {
    let started = Instant::now();
    let hash = content_hash(input.spec_bytes);
    let shard = cfg.shard.unwrap_or(Shard { index: 1, count: 1 });
    let setting = RunSetting {
        input,
        cfg,
        hash: &hash,
        threads: resolve_threads(cfg.threads),
        total: shard.len(input.grid),
    };
    let times = StageTimes::default();
    let run = GridRunContext {
        setting: &setting,
        times: &times,
        progress,
        stop,
    };
    let mut out = GridOutput::open(input, cfg, &hash)?;
    atomic_write(
        &out.json_path,
        &out.manifest(&run, false, false, 0.0).to_bytes(),
    )?;

    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(setting.threads)
        .build()
        .map_err(|e| RunError::Io {
            path: "thread pool".into(),
            source: std::io::Error::other(e.to_string()),
        })?;
    progress.start(setting.total, out.done + out.pending.len() as u64);
    // designs per batch ([`next_batch`]), from the smallest up
    let (smallest, largest) = batch_bounds(setting.threads);
    let mut batch = smallest;
    let mut ids = shard.ids(input.grid).skip(out.done as usize).peekable();
    // the LPs under way stop with the run (with_stop_token)
    let interrupted = with_stop_token(stop, |token| -> Result<bool, RunError> {
        let mut interrupted = false;
        // optimal bases of the last two batches' designs (fast solver)
        let mut bases: std::collections::HashMap<u64, DesignBases> =
            std::collections::HashMap::new();
        let mut previous_floor = 0u64;
        while ids.peek().is_some() {
            if stop.load(Ordering::SeqCst) {
                interrupted = true;
                break;
            }
            let chunk: Vec<u64> = ids.by_ref().take(batch as usize).collect();
            // the pending rows of a stopped run are not solved again
            let to_solve: Vec<u64> = chunk
                .iter()
                .copied()
                .filter(|id| !out.pending.contains_key(id))
                .collect();
            let limit_only: Vec<u64> = chunk
                .iter()
                .copied()
                .filter(|id| out.pending.get(id).is_some_and(|f| !f.limit_known))
                .collect();
            let pass = Instant::now();
            let mut solved = run.solve_batch(
                &pool,
                token,
                &to_solve,
                &limit_only,
                &out.known_limits,
                &bases,
            );
            for id in &limit_only {
                if let Some((_, g)) = solved.limits.get(&input.grid.limit_key(*id)) {
                    let f = out.pending.get_mut(id).expect("pending");
                    f.row.gamma_limit = *g;
                    f.limit_known = true;
                }
            }
            batch = next_batch(chunk.len(), pass.elapsed(), smallest, largest);
            // keep the bases of this batch and the one before (a parent is at
            // most one stride of an axis back)
            let floor = previous_floor;
            bases.retain(|id, _| *id >= floor);
            bases.extend(std::mem::take(&mut solved.bases));
            previous_floor = chunk[0];
            // the bound sets' values, kept should the stop leave rows out
            let finished_limits = std::mem::take(&mut solved.limits);
            let mut rows = run
                .format_rows(solved.rows, &finished_limits)
                .into_iter()
                .peekable();
            let in_order: Vec<_> = chunk
                .iter()
                .map(|&id| match rows.peek() {
                    Some((r, _)) if *r == id => rows.next().expect("peeked"),
                    _ => (id, None), // pending: append fills it in
                })
                .collect();
            if !out.append(in_order)? {
                // what a resume would solve again for the rows left out
                out.known_limits.extend(finished_limits);
                interrupted = true;
                break;
            }
        }
        Ok(interrupted)
    })?;
    if out.done == setting.total {
        out.known_limits.clear();
    }
    out.write_pending()?;
    out.file.sync_all().map_err(io_error(&out.csv_path))?;
    progress.finish();
    let wall = started.elapsed().as_secs_f64();
    let all_rows = out.done == setting.total;
    atomic_write(
        &out.json_path,
        &out.manifest(&run, all_rows && !cfg.more_outputs, true, wall)
            .to_bytes(),
    )?;
    Ok(RunSummary {
        csv: out.csv_path,
        json: out.json_path,
        total: setting.total,
        finished: out.done,
        resumed_from: out.resumed_from,
        counts: out.counts.into_iter().collect(),
        feasible: out.feasible,
        wall_seconds: wall,
        threads: setting.threads,
        interrupted: interrupted && !all_rows,
    })
}

type Counts = std::collections::BTreeMap<SolveStatus, u64>;

/// A design finished by a grid run: its row, and whether its gamma_limit
/// is in (a stop can keep its bound set's m* LP from being solved; a
/// resume solves it and fills the cell in).
#[derive(Debug, Clone)]
struct Finished {
    row: DesignRow,
    limit_known: bool,
}

/// What `--resume` keeps of an interrupted run.
struct Resumed {
    kept: u64,
    counts: Counts,
    feasible: u64,
    /// The content hash of the kept header and rows.
    hash: Fnv64,
}

/// Checks an interrupted run's files and truncates designs.csv to its
/// complete rows (a torn last line is dropped). Returns the rows kept and
/// their status counts, or None when nothing was finished yet (no data
/// row, e.g. killed while writing the header): the run starts afresh.
/// Refuses a run of another sweep file, another solver or another version
/// of qsweep (their rows would not be the rows of this run).
fn check_resume(
    csv_path: &Path,
    json_path: &Path,
    hash: &str,
    solver: Solver,
    schema: &DesignSchema,
    shard: Shard,
    grid: &Grid,
) -> Result<Option<Resumed>, RunError> {
    let bad = |m: String| RunError::Resume(m);
    // reading or truncating designs.csv failed: an I/O error (exit 1), not
    // a refusal
    let io = |source: std::io::Error| RunError::Io {
        path: csv_path.display().to_string(),
        source,
    };
    let head = schema.header_line();
    // only the header (or part of it) on disk: nothing finished yet
    let size = std::fs::metadata(csv_path).map_or(0, |m| m.len());
    let no_rows = size <= head.len() as u64 && {
        let existing = std::fs::read(csv_path).unwrap_or_default();
        head.starts_with(&existing)
    };
    let meta = match RunManifest::read(json_path) {
        Some(m) => m,
        None if no_rows => return Ok(None),
        None => {
            return Err(bad(format!(
                "{}: missing or unreadable: cannot check what the rows belong to",
                json_path.display()
            )));
        }
    };
    if meta.sweep_hash != hash {
        return Err(bad(format!(
            "{}: the sweep file changed since the run started (hash {} vs {hash}): use --force to start over",
            json_path.display(),
            meta.sweep_hash
        )));
    }
    if meta.tool != tool_version() {
        return Err(bad(format!(
            "{}: the run was made by {}, this is {}: use --force to start over",
            json_path.display(),
            meta.tool,
            tool_version()
        )));
    }
    if meta.solver.as_deref() != Some(solver.name()) {
        let recorded = meta.solver.as_deref().unwrap_or("(unrecorded)");
        return Err(bad(format!(
            "{}: the run's rows were solved with --solver {recorded}, not {}: resume with --solver {recorded}, or use --force to start over",
            json_path.display(),
            solver.name()
        )));
    }
    let f = File::open(csv_path).map_err(io)?;
    let mut rd = BufReader::new(f);
    let mut line = Vec::new();
    rd.read_until(b'\n', &mut line).map_err(io)?;
    if line != head {
        if no_rows {
            return Ok(None);
        }
        return Err(bad(format!(
            "{}: its header does not match this sweep's columns",
            csv_path.display()
        )));
    }
    let mut csv_hash = Fnv64::default();
    csv_hash.update(&line);
    let mut valid_len = line.len() as u64;
    let mut expected = shard.ids(grid);
    let mut kept = 0u64;
    let mut counts = Counts::new();
    let mut feasible = 0u64;
    loop {
        line.clear();
        let n = rd.read_until(b'\n', &mut line).map_err(io)?;
        if n == 0 || line.last() != Some(&b'\n') {
            break; // end, or a torn last line: dropped
        }
        let text = String::from_utf8_lossy(&line[..line.len() - 1]);
        let want = expected.next();
        // a row that is not what this run writes at this place: keep
        // everything before it, recompute from here
        let Some(row) = schema
            .parse_line(&text)
            .filter(|r| Some(r.design_id) == want)
        else {
            break;
        };
        *counts.entry(row.status).or_default() += 1;
        feasible += row.feasible as u64;
        kept += 1;
        valid_len += line.len() as u64;
        csv_hash.update(&line);
    }
    drop(rd);
    let f = OpenOptions::new().write(true).open(csv_path).map_err(io)?;
    f.set_len(valid_len).map_err(io)?;
    let mut f = f;
    f.seek(SeekFrom::End(0)).ok();
    f.sync_all().ok();
    Ok(Some(Resumed {
        kept,
        counts,
        feasible,
        hash: csv_hash,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env<'a>(vars: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<String> + 'a {
        move |k| {
            vars.iter()
                .find(|(n, _)| *n == k)
                .map(|(_, v)| v.to_string())
        }
    }

    #[test]
    fn scheduler_variables_name_a_shard_or_are_refused() {
        let s = |vars: &[(&str, &str)]| Shard::from_env(&env(vars));
        assert_eq!(s(&[]).unwrap(), None);
        let slurm = [
            ("SLURM_ARRAY_TASK_ID", "5"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
            ("SLURM_ARRAY_TASK_MIN", "2"),
        ];
        assert_eq!(s(&slurm).unwrap(), Some(Shard { index: 4, count: 4 }));
        let k8s = [("JOB_COMPLETION_INDEX", "0"), ("QSWEEP_SHARD_COUNT", "3")];
        assert_eq!(s(&k8s).unwrap(), Some(Shard { index: 1, count: 3 }));
        for bad in [
            &[
                ("SLURM_ARRAY_TASK_ID", "x"),
                ("SLURM_ARRAY_TASK_COUNT", "4"),
            ][..],
            &[("SLURM_ARRAY_TASK_ID", "1")],
            &[("SLURM_ARRAY_TASK_COUNT", "4")],
            &[
                ("SLURM_ARRAY_TASK_ID", "9"),
                ("SLURM_ARRAY_TASK_COUNT", "4"),
            ],
            &[("JOB_COMPLETION_INDEX", "0")],
            &[("JOB_COMPLETION_INDEX", "3"), ("QSWEEP_SHARD_COUNT", "3")],
        ] {
            assert!(matches!(s(bad), Err(RunError::Usage(_))), "{bad:?}");
        }
        assert_eq!(Shard::parse("2/3"), Some(Shard { index: 2, count: 3 }));
        for bad in ["0/3", "4/3", "1", "a/b", "1/0"] {
            assert_eq!(Shard::parse(bad), None, "{bad}");
        }
    }

    #[test]
    fn batches_aim_at_a_second_of_work_within_their_bounds() {
        let (lo, hi) = batch_bounds(2);
        assert_eq!((lo, hi), (256, 1024));
        assert_eq!(
            batch_bounds(0).0,
            crate::batch::grid::WARM_ALTERNATIVE_STRIDE
        );
        let s = std::time::Duration::from_secs_f64;
        // 256 designs in 0.5 s: 512 per second
        assert_eq!(next_batch(256, s(0.5), lo, hi), 512);
        // fast (mass-spring) and slow (robustness) passes hit the bounds
        assert_eq!(next_batch(1024, s(0.2), lo, hi), hi);
        assert_eq!(next_batch(1024, s(12.0), lo, hi), lo);
        assert_eq!(next_batch(0, s(0.0), lo, hi), lo);
    }

    #[test]
    fn resume_keeps_the_complete_rows_and_drops_a_torn_line() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps/double_tank.toml");
        let spec = DesignSpec::from_file(&path).unwrap();
        let grid = Grid::new(&spec, 10_000_000).unwrap();
        let schema = schema(&grid);
        let d = tempfile::tempdir().unwrap();
        let (csv, json) = output_paths(d.path(), None);
        let row = |id: u64| {
            let mut values: Vec<String> = grid.values(id).iter().map(|v| fmt_num(*v)).collect();
            let mut r = vec![id.to_string()];
            r.append(&mut values);
            r.extend(
                [
                    "solved", "0.5", "true", "true", "n->u", "7", "0.25", "", "", "", "", "", "",
                ]
                .map(String::from),
            );
            crate::records::designs::csv_line(&r)
        };
        let mut bytes = schema.header_line();
        bytes.extend(row(0));
        bytes.extend(row(1));
        let kept = bytes.len() as u64;
        bytes.extend(&row(2)[..10]); // torn
        std::fs::write(&csv, &bytes).unwrap();
        let hash = content_hash(b"sweep");
        let manifest = RunManifest {
            tool: tool_version(),
            sweep_file: "s".into(),
            sweep_hash: hash.clone(),
            name: "s".into(),
            solver: Some("fast".into()),
            gamma_limit: None,
            units: Default::default(),
            frontier_peak: None,
            plot: Default::default(),
            complete: false,
            grid: None,
            frontier: None,
        };
        std::fs::write(&json, manifest.to_bytes()).unwrap();
        let whole = Shard { index: 1, count: 1 };
        let r = check_resume(&csv, &json, &hash, Solver::Fast, &schema, whole, &grid)
            .unwrap()
            .unwrap();
        assert_eq!((r.kept, r.feasible), (2, 2));
        assert_eq!(std::fs::metadata(&csv).unwrap().len(), kept);
        assert_eq!(r.hash.hex(), content_hash(&bytes[..kept as usize]));
        // another solver's rows are refused, and left alone
        let e = check_resume(&csv, &json, &hash, Solver::Clarabel, &schema, whole, &grid);
        assert!(matches!(e, Err(RunError::Resume(_))));
        assert_eq!(std::fs::metadata(&csv).unwrap().len(), kept);
    }
}
