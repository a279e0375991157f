//! `qsweep run`: solves every design of a grid in parallel and streams one
//! CSV row per design, in design_id order, to disk. Resumable and shardable.

use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Instant;

use rayon::prelude::*;
use serde_json::{Value, json};

use super::grid::Grid;
use super::{RunError, atomic_write, content_hash};
use crate::core::design::{
    PreparedPlant, SolvedBy, Solver, WarmStart, solve_design_from, verify, verify_tail,
};
use crate::core::lp::SolveStatus;
use crate::report::fmt_num;
use crate::spec::{DesignSpec, core_error};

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
}

/// How a run is carried out.
#[derive(Debug, Clone)]
pub struct RunConfig {
    pub out_dir: PathBuf,
    /// 0: all cores.
    pub threads: usize,
    pub force: bool,
    pub resume: bool,
    pub shard: Option<Shard>,
    /// The LP solver of the designs and of gamma_limit's m* LPs.
    pub solver: Solver,
}

/// Progress reporting, implemented by the binary (indicatif) or not at all.
pub trait Progress: Sync {
    fn start(&self, _total: u64, _done: u64) {}
    fn advance(&self, _n: u64) {}
    fn finish(&self) {}
}

/// No progress output.
pub struct NoProgress;
impl Progress for NoProgress {}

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

/// designs.csv's columns after design_id and the axes.
pub const DESIGN_COLUMNS: [&str; 7] = [
    "status",
    "gamma",
    "feasible",
    "tail_ok",
    "binding",
    "controller_order",
    "gamma_limit",
];

/// designs.csv's header.
pub fn header(grid: &Grid) -> Vec<String> {
    let mut h = vec!["design_id".to_string()];
    h.extend(grid.axes.iter().map(|a| a.name.clone()));
    for c in DESIGN_COLUMNS {
        h.push(c.into());
    }
    h
}

/// gamma at m* for the design's bounds ([`Grid::limit_point`]): the best
/// any stable Q of any order can do; None unless solved.
pub fn gamma_limit(prep: &PreparedPlant, grid: &Grid, id: u64, solver: Solver) -> Option<f64> {
    super::frontier::limit_gamma(prep, grid.point(id), solver)
}

/// Thread-seconds spent per stage of a run (summed over the workers), for
/// run.json's `stage_seconds`.
#[derive(Debug, Default)]
pub struct StageTimes {
    /// Bound rows, LP assembly and solve (incl. certificate and polish),
    /// and the re-solves of warm-start ancestors whose basis a run does not
    /// have (after a resume).
    pub design_lp: AtomicU64,
    /// The tail check (from the Markov data, [`verify_tail`]; a simulation
    /// where they stop before 3N).
    pub verification: AtomicU64,
    /// The m* LPs of the gamma_limit column.
    pub gamma_limit: AtomicU64,
    /// Row formatting.
    pub format: AtomicU64,
    /// Designs where the fast solver gave no certified optimum and
    /// clarabel answered.
    pub fallbacks: AtomicU64,
    /// Designs the simplex method solved from their warm-start parent's
    /// basis.
    pub warm: AtomicU64,
    /// Thread time per design from grid point to CSV row (warm-start basis
    /// look-up, bound rows, LP, solve, verification, formatting; not
    /// gamma_limit, which is per bound set).
    pub per_design: Histogram,
}

/// A histogram of durations in bins of 1/32 octave (2.2 %) from 1 ns to
/// 2^40 ns: constant memory however many designs, for run.json's median.
#[derive(Debug)]
pub struct Histogram {
    bins: Vec<AtomicU64>,
}

impl Default for Histogram {
    fn default() -> Self {
        Self {
            bins: (0..Self::BINS).map(|_| AtomicU64::new(0)).collect(),
        }
    }
}

impl Histogram {
    const PER_OCTAVE: f64 = 32.0;
    const BINS: usize = 40 * 32;

    pub fn record(&self, d: std::time::Duration) {
        let ns = d.as_nanos().max(1) as f64;
        let bin = ((ns.log2() * Self::PER_OCTAVE) as usize).min(Self::BINS - 1);
        self.bins[bin].fetch_add(1, Ordering::Relaxed);
    }

    /// The median in seconds (the geometric centre of its bin), None when
    /// empty.
    pub fn median(&self) -> Option<f64> {
        let counts: Vec<u64> = self
            .bins
            .iter()
            .map(|b| b.load(Ordering::Relaxed))
            .collect();
        let total: u64 = counts.iter().sum();
        if total == 0 {
            return None;
        }
        let mut seen = 0;
        for (i, c) in counts.iter().enumerate() {
            seen += c;
            if 2 * seen >= total {
                return Some(((i as f64 + 0.5) / Self::PER_OCTAVE).exp2() * 1e-9);
            }
        }
        None
    }
}

impl StageTimes {
    fn add(counter: &AtomicU64, since: Instant) {
        counter.fetch_add(since.elapsed().as_nanos() as u64, Ordering::Relaxed);
    }

    /// Seconds per stage as JSON.
    pub fn to_json(&self) -> Value {
        let s = |c: &AtomicU64| c.load(Ordering::Relaxed) as f64 * 1e-9;
        json!({
            "design_lp": s(&self.design_lp),
            "verification": s(&self.verification),
            "gamma_limit": s(&self.gamma_limit),
            "format": s(&self.format),
        })
    }
}

/// One design's row, without its gamma_limit column (see [`Evaluated`]).
pub struct Evaluated {
    pub status: SolveStatus,
    pub feasible: bool,
    /// design_id, the axis values and the columns of [`DESIGN_COLUMNS`]
    /// but the last.
    pub record: Vec<String>,
    /// The LP's optimal basis, for the design's warm-start children.
    pub basis: Option<Vec<usize>>,
}

/// One row: solved from `warm` ([`basis_of`]), verified and formatted.
/// Never fails: any trouble is the row's status.
pub fn evaluate(
    prep: &PreparedPlant,
    grid: &Grid,
    names: &[String],
    id: u64,
    times: &StageTimes,
    solver: Solver,
    warm: WarmStart<'_>,
) -> Evaluated {
    let t0 = Instant::now();
    let point = grid.point(id);
    let solved = solve_design_from(prep, &point, 1e-8, solver, warm);
    if let Ok(r) = &solved {
        match r.solved_by {
            SolvedBy::Fallback => {
                times.fallbacks.fetch_add(1, Ordering::Relaxed);
            }
            SolvedBy::Warm => {
                times.warm.fetch_add(1, Ordering::Relaxed);
            }
            _ => {}
        }
    }
    StageTimes::add(&times.design_lp, t0);
    let mut rec = vec![id.to_string()];
    rec.extend(grid.values(id).iter().map(|v| fmt_num(*v)));
    let mut basis = None;
    let (status, gamma, feasible, tail_ok, binding, order) = match solved {
        Ok(mut r) => {
            basis = r.basis.take();
            let t1 = Instant::now();
            // from the Markov data; a simulation when they stop before 3N
            let v = if r.status == SolveStatus::Solved {
                verify_tail(prep, &point, &r)
                    .or_else(|| verify(prep, &point, &r).map(|v| (v.tail_ok, v.controller.order())))
            } else {
                None
            };
            StageTimes::add(&times.verification, t1);
            let binding: Vec<String> = r.binding().iter().map(|p| p.label(names)).collect();
            (
                r.status,
                r.gamma,
                r.feasible,
                v.map(|v| v.0),
                binding.join(";"),
                v.map(|v| v.1),
            )
        }
        Err(crate::core::CoreError::Spec(_)) => (
            SolveStatus::InvalidSpec,
            None,
            false,
            None,
            String::new(),
            None,
        ),
        Err(_) => (
            SolveStatus::Numerical,
            None,
            false,
            None,
            String::new(),
            None,
        ),
    };
    rec.push(status.as_str().into());
    rec.push(gamma.map(fmt_num).unwrap_or_default());
    rec.push(feasible.to_string());
    rec.push(tail_ok.map(|b| b.to_string()).unwrap_or_default());
    rec.push(binding);
    rec.push(order.map(|o| o.to_string()).unwrap_or_default());
    Evaluated {
        status,
        feasible,
        record: rec,
        basis,
    }
}

/// How design `id` starts ([`Grid::warm_parent`]), given its parent's
/// optimal basis: from it, or cold (a root, or a parent without one);
/// always cold (`Off`) on clarabel.
pub fn warm_start(solver: Solver, parent_basis: Option<&[usize]>) -> WarmStart<'_> {
    match (solver, parent_basis) {
        (Solver::Clarabel, _) => WarmStart::Off,
        (Solver::Fast, Some(b)) => WarmStart::From(b),
        (Solver::Fast, None) => WarmStart::Root,
    }
}

/// The optimal basis that design `id`'s own solve ends with, found by
/// solving its warm-start ancestors from the nearest whose basis `known`
/// holds (`Some(basis or None)`), or from its tree's root: exactly the
/// answers [`evaluate`] gets, so a design solved after a resume, in
/// another batch or another shard is solved from the same basis.
pub fn basis_of(
    prep: &PreparedPlant,
    grid: &Grid,
    id: u64,
    solver: Solver,
    known: &dyn Fn(u64) -> Option<Option<Vec<usize>>>,
) -> Option<Vec<usize>> {
    if solver == Solver::Clarabel {
        return None;
    }
    if let Some(b) = known(id) {
        return b;
    }
    let mut path = vec![id];
    let mut basis: Option<Vec<usize>> = None;
    while let Some(p) = grid.warm_parent(*path.last().expect("non-empty")) {
        match known(p) {
            Some(b) => {
                basis = b;
                break;
            }
            None => path.push(p),
        }
    }
    for &d in path.iter().rev() {
        let warm = warm_start(solver, basis.as_deref());
        basis = solve_design_from(prep, &grid.point(d), 1e-8, solver, warm)
            .ok()
            .and_then(|r| r.basis);
    }
    basis
}

/// One unit of a batch's parallel pass.
enum Job<'a> {
    /// gamma_limit of a bound set (its key, one design of it).
    Limit(&'a Vec<u64>, u64),
    /// The batch's designs of one warm-start tree, in id order.
    Tree(&'a [u64]),
}

enum JobDone {
    Limit(Vec<u64>, Option<f64>),
    /// Rows (None: not done, stopped) and the designs' bases.
    Rows(
        Vec<(u64, Option<(Evaluated, std::time::Duration)>)>,
        std::collections::HashMap<u64, Option<Vec<usize>>>,
    ),
}

fn csv_line(fields: &[String]) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(fields).expect("in-memory write");
    w.into_inner().expect("in-memory write")
}

/// Output file names for a run or a shard.
pub fn output_paths(dir: &Path, shard: Option<Shard>) -> (PathBuf, PathBuf) {
    match shard {
        None => (dir.join("designs.csv"), dir.join("run.json")),
        Some(s) => (
            dir.join(format!("designs.{}.csv", s.stem())),
            dir.join(format!("run.{}.json", s.stem())),
        ),
    }
}

/// Shares one generalized plant, stabilizer and Markov data (to the
/// grid's longest horizon) between the grid run and the frontier.
pub fn prepare(spec: &DesignSpec, grid: &Grid) -> Result<PreparedPlant, RunError> {
    PreparedPlant::new(&spec.plant, spec.stabilizer.clone(), grid.samples_needed())
        .map_err(|e| RunError::Spec(core_error(spec, &e)))
}

/// Runs the sweep. `stop` is polled between batches (Ctrl-C, SIGTERM): the
/// rows finished by then are on disk and `--resume` continues from them.
pub fn run_sweep(
    spec: &DesignSpec,
    spec_bytes: &[u8],
    grid: &Grid,
    prep: &PreparedPlant,
    cfg: &RunConfig,
    progress: &dyn Progress,
    stop: &AtomicBool,
) -> Result<RunSummary, RunError> {
    let started = Instant::now();
    let hash = content_hash(spec_bytes);
    let names = spec.output_names();
    let shard = cfg.shard.unwrap_or(Shard { index: 1, count: 1 });
    let total = shard.len(grid);
    let (csv_path, json_path) = output_paths(&cfg.out_dir, cfg.shard);
    let head = csv_line(&header(grid));
    let io = |p: &Path| {
        let path = p.display().to_string();
        move |source| RunError::Io { path, source }
    };

    let mut counts = std::collections::BTreeMap::<SolveStatus, u64>::new();
    let mut feasible = 0u64;
    let exists = csv_path.exists() || json_path.exists();
    let mut done = 0u64;
    if exists && !cfg.force && !cfg.resume {
        return Err(RunError::Exists(format!(
            "{} already holds results of a run: use --resume to continue it or --force to overwrite it",
            cfg.out_dir.display()
        )));
    }
    std::fs::create_dir_all(&cfg.out_dir).map_err(io(&cfg.out_dir))?;
    let resumed = if exists && cfg.resume {
        check_resume(&csv_path, &json_path, &hash, &head, shard, grid)?
    } else {
        None
    };
    if let Some((kept, c, f)) = resumed {
        done = kept;
        counts = c;
        feasible = f;
    } else {
        if exists {
            for p in [&csv_path, &json_path] {
                if p.exists() {
                    std::fs::remove_file(p).map_err(io(p))?;
                }
            }
        }
        let mut f = File::create(&csv_path).map_err(io(&csv_path))?;
        f.write_all(&head).map_err(io(&csv_path))?;
        f.sync_all().map_err(io(&csv_path))?;
    }
    let resumed_from = done;
    let threads = if cfg.threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        cfg.threads
    };
    let times = StageTimes::default();
    let meta = |complete: bool,
                finished: u64,
                counts: &std::collections::BTreeMap<SolveStatus, u64>,
                feasible: u64,
                wall: f64|
     -> Value {
        let solved_now = finished - resumed_from;
        json!({
            "tool": format!("qsweep {}", env!("CARGO_PKG_VERSION")),
            "sweep_file": spec.file,
            "sweep_hash": hash,
            "name": spec.name,
            "axes": grid.axes.iter().map(|a| json!({
                "name": a.name,
                "count": a.values.len(),
                "values": if a.values.len() <= 1000 { json!(a.values) } else { json!([a.values[0], a.values[a.values.len() - 1]]) },
                "sets": a.sets,
            })).collect::<Vec<_>>(),
            "grid_designs": grid.count,
            "shard": cfg.shard.map(|s| json!({"index": s.index, "count": s.count})),
            "designs": total,
            "complete": complete,
            "finished": finished,
            "resumed_from": resumed_from,
            "status_counts": SolveStatus::ALL.iter().map(|s| (s.as_str().to_string(), json!(counts.get(s).copied().unwrap_or(0)))).collect::<serde_json::Map<_, _>>(),
            "feasible": feasible,
            "wall_time_s": wall,
            "designs_per_second": if wall > 0.0 { solved_now as f64 / wall } else { 0.0 },
            "threads": threads,
            "solver": cfg.solver.name(),
            "fast_fallbacks": times.fallbacks.load(Ordering::Relaxed),
            "warm_started": times.warm.load(Ordering::Relaxed),
            "design_median_us": times.per_design.median().map(|s| s * 1e6),
            "stage_seconds": times.to_json(),
        })
    };
    atomic_write(
        &json_path,
        &pretty(&meta(false, done, &counts, feasible, 0.0)),
    )?;

    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| RunError::Io {
            path: "thread pool".into(),
            source: std::io::Error::other(e.to_string()),
        })?;
    let mut file = OpenOptions::new()
        .append(true)
        .open(&csv_path)
        .map_err(io(&csv_path))?;
    progress.start(total, done);
    let batch = (128 * threads).max(64) as u64;
    let mut ids = shard.ids(grid).skip(done as usize).peekable();
    let mut interrupted = false;
    let mut last_sync = Instant::now();
    // optimal bases of the last two batches' designs (fast solver)
    let mut bases: std::collections::HashMap<u64, Option<Vec<usize>>> =
        std::collections::HashMap::new();
    let mut previous_floor = 0u64;
    while ids.peek().is_some() {
        if stop.load(Ordering::SeqCst) {
            interrupted = true;
            break;
        }
        let chunk: Vec<u64> = ids.by_ref().take(batch as usize).collect();
        // gamma_limit once per distinct bound set of the batch, and the
        // designs tree by tree (each tree's in id order, parents first),
        // all as one parallel pass: no barrier between the two kinds
        let mut keys: Vec<(Vec<u64>, u64)> = Vec::new();
        let mut trees: Vec<(u64, Vec<u64>)> = Vec::new();
        let mut tree_slot = std::collections::HashMap::new();
        for &id in &chunk {
            let k = grid.limit_key(id);
            if keys.last().is_none_or(|(last, _)| *last != k) && !keys.iter().any(|(x, _)| *x == k)
            {
                keys.push((k, id));
            }
            let t = grid.warm_tree(id);
            let slot = *tree_slot.entry(t).or_insert_with(|| {
                trees.push((t, Vec::new()));
                trees.len() - 1
            });
            trees[slot].1.push(id);
        }
        // the longest jobs first, so that the pass does not end with one
        // thread on a long job: the trees (a chain of designs each, cold
        // above WARM_COLUMNS), largest first, then the m* LPs
        trees.sort_by_key(|(t, ids)| (std::cmp::Reverse(ids.len()), *t));
        let jobs: Vec<Job> = trees
            .iter()
            .map(|(_, ids)| Job::Tree(ids))
            .chain(keys.iter().map(|(k, id)| Job::Limit(k, *id)))
            .collect();
        let known_before = &bases;
        let done_jobs: Vec<JobDone> = pool.install(|| {
            jobs.par_iter()
                .with_max_len(1)
                .map(|job| match job {
                    Job::Limit(k, id) => {
                        let t = Instant::now();
                        let g = gamma_limit(prep, grid, *id, cfg.solver);
                        StageTimes::add(&times.gamma_limit, t);
                        JobDone::Limit((*k).clone(), g)
                    }
                    Job::Tree(ids) => {
                        let mut local: std::collections::HashMap<u64, Option<Vec<usize>>> =
                            std::collections::HashMap::new();
                        let mut rows = Vec::with_capacity(ids.len());
                        for &id in ids.iter() {
                            if stop.load(Ordering::Relaxed) {
                                rows.push((id, None));
                                continue;
                            }
                            let t = Instant::now();
                            let known =
                                |d: u64| local.get(&d).or_else(|| known_before.get(&d)).cloned();
                            let parent = grid
                                .warm_parent(id)
                                .and_then(|p| basis_of(prep, grid, p, cfg.solver, &known));
                            StageTimes::add(&times.design_lp, t);
                            let warm = warm_start(cfg.solver, parent.as_deref());
                            let mut e = evaluate(prep, grid, &names, id, &times, cfg.solver, warm);
                            if cfg.solver == Solver::Fast {
                                local.insert(id, e.basis.take());
                            }
                            progress.advance(1);
                            rows.push((id, Some((e, t.elapsed()))));
                        }
                        JobDone::Rows(rows, local)
                    }
                })
                .collect()
        });
        let mut limits = std::collections::HashMap::new();
        let mut evaluated = Vec::with_capacity(chunk.len());
        let mut new_bases = std::collections::HashMap::new();
        for d in done_jobs {
            match d {
                JobDone::Limit(k, g) => {
                    limits.insert(k, g);
                }
                JobDone::Rows(rows, local) => {
                    evaluated.extend(rows);
                    new_bases.extend(local);
                }
            }
        }
        evaluated.sort_unstable_by_key(|(id, _)| *id);
        // keep the bases of this batch and the one before (a parent is at
        // most one stride of an axis back)
        let floor = previous_floor;
        bases.retain(|id, _| *id >= floor);
        bases.extend(new_bases);
        previous_floor = chunk[0];
        let rows: Vec<Option<(SolveStatus, bool, Vec<u8>)>> = evaluated
            .into_iter()
            .map(|(id, e)| {
                e.map(|(mut e, spent)| {
                    let t = Instant::now();
                    let limit = limits.get(&grid.limit_key(id)).copied().flatten();
                    e.record.push(limit.map(fmt_num).unwrap_or_default());
                    let line = csv_line(&e.record);
                    StageTimes::add(&times.format, t);
                    times.per_design.record(spent + t.elapsed());
                    (e.status, e.feasible, line)
                })
            })
            .collect();
        let mut buf = Vec::new();
        for r in rows {
            let Some((s, f, line)) = r else {
                interrupted = true;
                break;
            };
            *counts.entry(s).or_default() += 1;
            feasible += f as u64;
            buf.extend_from_slice(&line);
            done += 1;
        }
        file.write_all(&buf).map_err(io(&csv_path))?;
        if last_sync.elapsed().as_secs_f64() > 2.0 {
            file.sync_data().map_err(io(&csv_path))?;
            last_sync = Instant::now();
        }
        if interrupted {
            break;
        }
    }
    file.sync_all().map_err(io(&csv_path))?;
    progress.finish();
    let wall = started.elapsed().as_secs_f64();
    let complete = done == total;
    atomic_write(
        &json_path,
        &pretty(&meta(complete, done, &counts, feasible, wall)),
    )?;
    Ok(RunSummary {
        csv: csv_path,
        json: json_path,
        total,
        finished: done,
        resumed_from,
        counts: counts.into_iter().collect(),
        feasible,
        wall_seconds: wall,
        threads,
        interrupted: interrupted && !complete,
    })
}

fn pretty(v: &Value) -> Vec<u8> {
    let mut b = serde_json::to_vec_pretty(v).expect("json");
    b.push(b'\n');
    b
}

type Counts = std::collections::BTreeMap<SolveStatus, u64>;

/// Checks an interrupted run's files and truncates designs.csv to its
/// complete rows (a torn last line is dropped). Returns the rows kept and
/// their status counts, or None when nothing was finished yet (no data
/// row, e.g. killed while writing the header): the run starts afresh.
fn check_resume(
    csv_path: &Path,
    json_path: &Path,
    hash: &str,
    head: &[u8],
    shard: Shard,
    grid: &Grid,
) -> Result<Option<(u64, Counts, u64)>, RunError> {
    let bad = |m: String| RunError::Resume(m);
    let existing = std::fs::read(csv_path).unwrap_or_default();
    let no_rows = existing.len() <= head.len() && head.starts_with(&existing);
    let meta: Option<Value> = std::fs::read(json_path)
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok());
    let meta = match meta {
        Some(m) => m,
        None if no_rows => return Ok(None),
        None => {
            return Err(bad(format!(
                "{}: missing or unreadable: cannot check what the rows belong to",
                json_path.display()
            )));
        }
    };
    if meta["sweep_hash"].as_str() != Some(hash) {
        return Err(bad(format!(
            "{}: the sweep file changed since the run started (hash {} vs {hash}): use --force to start over",
            json_path.display(),
            meta["sweep_hash"].as_str().unwrap_or("?")
        )));
    }
    let f = File::open(csv_path).map_err(|e| bad(format!("{}: {e}", csv_path.display())))?;
    let mut rd = BufReader::new(f);
    let mut line = Vec::new();
    rd.read_until(b'\n', &mut line)
        .map_err(|e| bad(format!("{}: {e}", csv_path.display())))?;
    if line != head {
        if no_rows {
            return Ok(None);
        }
        return Err(bad(format!(
            "{}: its header does not match this sweep's columns",
            csv_path.display()
        )));
    }
    let mut valid_len = line.len() as u64;
    let mut expected = shard.ids(grid);
    let mut kept = 0u64;
    let mut counts = Counts::new();
    let mut feasible = 0u64;
    let statuses: Vec<&str> = SolveStatus::ALL.iter().map(|s| s.as_str()).collect();
    let ncols = head.iter().filter(|b| **b == b',').count() + 1;
    loop {
        line.clear();
        let n = rd
            .read_until(b'\n', &mut line)
            .map_err(|e| bad(format!("{}: {e}", csv_path.display())))?;
        if n == 0 || line.last() != Some(&b'\n') {
            break; // end, or a torn last line: dropped
        }
        let text = String::from_utf8_lossy(&line[..line.len() - 1]).into_owned();
        let cols: Vec<&str> = text.split(',').collect();
        let want = expected.next();
        let ok = cols.len() == ncols
            && cols[0].parse::<u64>().ok() == want
            && statuses.contains(&cols[ncols - 7]);
        if !ok {
            // a row that is not what this run writes at this place: keep
            // everything before it, recompute from here
            break;
        }
        let s = SolveStatus::ALL[statuses
            .iter()
            .position(|x| *x == cols[ncols - 7])
            .expect("checked")];
        *counts.entry(s).or_default() += 1;
        feasible += (cols[ncols - 5] == "true") as u64;
        kept += 1;
        valid_len += line.len() as u64;
    }
    drop(rd);
    let f = OpenOptions::new()
        .write(true)
        .open(csv_path)
        .map_err(|e| bad(format!("{}: {e}", csv_path.display())))?;
    f.set_len(valid_len)
        .map_err(|e| bad(format!("{}: {e}", csv_path.display())))?;
    let mut f = f;
    f.seek(SeekFrom::End(0)).ok();
    f.sync_all().ok();
    Ok(Some((kept, counts, feasible)))
}
