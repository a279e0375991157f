//! Performance-limitation frontiers: for every combination of the other
//! axes, the smallest feasible value of one axis, found by bisection on the
//! monotonicity of gamma (docs/conventions.md §6) instead of the full grid.

use crate::records::format::{fmt_num, parse_cell};
use crate::records::run_dir::{FRONTIER_CSV, FRONTIER_PENDING};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use crate::core::lp::cancel::with_cancel;

use rayon::prelude::*;

use super::grid::{Grid, Target};
use super::grid_rows::GridRows;
use super::limits::LimitTable;
use super::plants::PreparedPlants;
use crate::core::bounds::{BoundSpec, Pair, PeakBound, settle_sample};
use crate::core::design::{
    DesignPoint, DesignResult, PreparedPlant, SolveOptions, Solver, solve_design,
};
use crate::core::lp::SolveStatus;
use crate::core::plant::ChannelNames;
use crate::spec::{DesignSpec, SpecError};

pub use crate::spec::frontier::LOOSENING_AXES;

/// How the frontier axis is searched.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Resolution {
    /// settle_time: every integer settle sample between the axis' smallest
    /// and largest value (candidate times k·h, h the sample time of the
    /// combination's plant value).
    SettleSamples,
    /// An integer axis (q_order): every integer in the range.
    Integers,
    /// A continuous axis: bisection down to this absolute tolerance.
    Tolerance(f64),
}

/// A `[frontier]` table, resolved against the grid.
#[derive(Debug, Clone)]
pub struct FrontierSpec {
    /// Index of the pushed axis in the grid.
    pub axis: usize,
    pub resolution: Resolution,
    pub lo: f64,
    pub hi: f64,
    /// `[frontier] peak = M`: M, and the pairs it bounds (every entry of
    /// the output sensitivity S_o, `then_minimize = "peak"`'s pairs): the
    /// robust frontier (frontier.csv's `robust_value`).
    pub robust: Option<(f64, Vec<Pair>)>,
}

impl FrontierSpec {
    /// Resolves the sweep's `[frontier]` request
    /// ([`DesignSpec::frontier_request`]) against the grid: the pushed axis
    /// must be one of its axes.
    pub fn new(spec: &DesignSpec, grid: &Grid) -> Result<Option<Self>, SpecError> {
        let Some(req) = spec.frontier_request()? else {
            return Ok(None);
        };
        let name = req.minimize.as_str();
        let axis = grid
            .axes
            .iter()
            .position(|a| a.name == name)
            .ok_or_else(|| {
                SpecError::new(
                    &spec.file,
                    "frontier.minimize",
                    format!("the [sweep] table has no axis `{name}`"),
                )
            })?;
        let a = &grid.axes[axis];
        let lo = a.values.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = a.values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let tolerance = req.tolerance;
        let resolution = if name == "settle_time" {
            Resolution::SettleSamples
        } else if a.integer || a.targets.iter().any(|t| matches!(t, Target::QOrder)) {
            Resolution::Integers
        } else {
            Resolution::Tolerance(tolerance.unwrap_or((hi - lo) / 1000.0).max(1e-12))
        };
        let robust = req.peak.map(|m| {
            let pairs = crate::spec::then::ThenMinimize::SensitivityPeak
                .pairs(spec.plant.actuators(), &spec.plant.measured);
            (m, pairs)
        });
        Ok(Some(Self {
            axis,
            resolution,
            lo,
            hi,
            robust,
        }))
    }

    /// Name of the pushed axis.
    pub fn name<'g>(&self, grid: &'g Grid) -> &'g str {
        &grid.axes[self.axis].name
    }
}

/// Where a combination's frontier lies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    Ok,
    /// Not feasible even at the loosest value.
    InfeasibleInRange,
    /// Already feasible at the tightest value.
    FeasibleAtMin,
}

impl Verdict {
    /// The verdict [`Verdict::as_str`] names.
    pub fn parse(s: &str) -> Option<Self> {
        [Self::Ok, Self::InfeasibleInRange, Self::FeasibleAtMin]
            .into_iter()
            .find(|v| v.as_str() == s)
    }

    pub fn as_str(&self) -> &'static str {
        match self {
            Self::Ok => "ok",
            Self::InfeasibleInRange => "infeasible_in_range",
            Self::FeasibleAtMin => "feasible_at_min",
        }
    }
}

/// One design evaluated for the frontier.
#[derive(Debug, Clone)]
struct Probe {
    feasible: bool,
    /// The LP gave no verdict (`numerical`, `max_iterations`, or an error
    /// of the numerics): neither feasible nor known infeasible.
    failed: bool,
    gamma: Option<f64>,
    binding: String,
    /// The design and its solution: the frontier design's margins and
    /// (with `design.reduce`) its reduced controller come from it.
    solved: Option<std::rc::Rc<(DesignPoint, DesignResult)>>,
    /// Read from the grid's row ([`GridRows`]) instead of solved: the
    /// row's reduced controller, margins and second-stage cells.
    from_grid: Option<(Reduced, MarginCells, Option<ThenCells>)>,
}

impl Probe {
    /// No answer: `failed` when there is no verdict (a stop, an error of
    /// the numerics), else infeasible by construction.
    fn unsolved(failed: bool) -> Self {
        Self {
            feasible: false,
            failed,
            gamma: None,
            binding: String::new(),
            solved: None,
            from_grid: None,
        }
    }

    /// The design LP of `point` (its first LP only: a verdict needs no
    /// second stage).
    fn solve(
        prep: &PreparedPlant,
        point: DesignPoint,
        solver: Solver,
        names: &ChannelNames,
    ) -> Self {
        match solve_design(prep, &point, &SolveOptions::new(solver)) {
            Ok(r) => Probe {
                feasible: r.feasible,
                failed: matches!(
                    r.status,
                    SolveStatus::Numerical | SolveStatus::MaxIterations
                ),
                gamma: r.gamma.filter(|_| r.status == SolveStatus::Solved),
                binding: r
                    .binding()
                    .iter()
                    .map(|p| p.label(names))
                    .collect::<Vec<_>>()
                    .join(";"),
                solved: Some(std::rc::Rc::new((point, r))),
                from_grid: None,
            },
            // a design that cannot be met by construction is infeasible;
            // any other error gives no verdict
            Err(e) => Probe::unsolved(!matches!(e, crate::core::CoreError::Spec(_))),
        }
    }

    /// The probe's verdict for [`bisect`]: feasible, infeasible, or none
    /// (a failed LP).
    fn verdict(&self) -> Option<bool> {
        if self.feasible {
            Some(true)
        } else if self.failed {
            None
        } else {
            Some(false)
        }
    }

    /// A grid design's answer from its row, as [`search`] reads a solve:
    /// gamma only when solved; a failure (`numerical`, `max_iterations`)
    /// gives no verdict, an `invalid_spec` row is infeasible.
    fn of_row(row: DesignRow) -> Self {
        Self {
            feasible: row.feasible,
            failed: matches!(
                row.status,
                SolveStatus::Numerical | SolveStatus::MaxIterations
            ),
            gamma: row.gamma.filter(|_| row.status == SolveStatus::Solved),
            binding: row.binding,
            solved: None,
            from_grid: Some((row.reduced, row.margins, row.then)),
        }
    }
}

/// One frontier row.
#[derive(Debug, Clone, PartialEq)]
pub struct FrontierRow {
    /// Values of the other axes, in grid order.
    pub others: Vec<f64>,
    /// The smallest feasible value (None when infeasible in range).
    pub value: Option<f64>,
    /// Its settle sample, for a settle_time frontier.
    pub settle_sample: Option<usize>,
    pub gamma: Option<f64>,
    pub gamma_tighter: Option<f64>,
    pub gamma_looser: Option<f64>,
    pub binding: String,
    /// Design LPs this row's search looked at: solved, or read from the
    /// grid's rows (its gamma_limit is one of the frontier's shared m*
    /// LPs, counted in `FrontierSummary::limit_lps`).
    pub lps: u64,
    /// Of `lps`, those answered by the grid's rows ([`GridRows`]).
    pub read_from_grid: u64,
    pub verdict: Verdict,
    /// gamma at m* with the bounds at the frontier value (at the loosest
    /// value when infeasible in range): what no controller can beat.
    pub gamma_limit: Option<f64>,
    /// The limit frontier: the smallest value for which gamma at m* <= 1,
    /// the same for every Q order (None: not even at the loosest value, or
    /// the pushed axis is q_order itself).
    pub limit_value: Option<f64>,
    /// The frontier design's controller reduced (`design.reduce`).
    pub reduced: Reduced,
    /// The frontier design's margins.
    pub margins: MarginCells,
    /// The frontier design's second stage (Some exactly when the sweep
    /// has one).
    pub then: Option<ThenCells>,
    /// With `[frontier] peak = M`: the smallest value whose design meets
    /// the bounds with |S| <= M too (None: not within the range).
    pub robust_value: Option<f64>,
    /// Candidate index of `value`.
    frontier_index: Option<i64>,
    /// `frontier_index - 1` when its LP found it infeasible (not when it
    /// failed): what a looser neighbour's search may take as infeasible.
    infeasible_below: Option<i64>,
    /// Where gamma_limit is wanted: the frontier value, or the loosest
    /// value when infeasible in range (filled in after every search, each
    /// distinct bound set once).
    limit_at: Option<f64>,
}

/// What every step of a frontier search needs: the plants, the grid, the
/// `[frontier]` request, the solver, the run's m* answers and the stop
/// flag (once set, no further LP is solved).
#[derive(Clone, Copy)]
pub struct FrontierRun<'a> {
    pub plants: &'a PreparedPlants,
    pub grid: &'a Grid,
    pub fs: &'a FrontierSpec,
    pub solver: Solver,
    pub limits: &'a LimitTable,
    pub stop: &'a AtomicBool,
}

/// The frontier of every combination of the other axes, in the grid's
/// row-major order (the pushed axis left out), computed in parallel, with
/// the limit frontier; returns the rows and the limit search's LPs.
pub fn compute(
    run: &FrontierRun<'_>,
    names: &ChannelNames,
    threads: usize,
    grid_rows: Option<&GridRows>,
) -> Option<(Vec<FrontierRow>, u64)> {
    compute_keeping(run, names, threads, grid_rows, &mut Vec::new(), None)
}

/// [`compute`], starting from the rows of `done` (by combination of the
/// other axes; a resumed frontier's finished rows) and filling it in wave
/// by wave: after a stop `done` holds every row of the waves finished, for
/// a resume to keep. The LPs run in `cancel`'s scope
/// ([`with_cancel`]): a stop cuts them short.
pub fn compute_keeping(
    run: &FrontierRun<'_>,
    names: &ChannelNames,
    threads: usize,
    grid_rows: Option<&GridRows>,
    done: &mut Vec<Option<FrontierRow>>,
    cancel: Option<&Arc<AtomicBool>>,
) -> Option<(Vec<FrontierRow>, u64)> {
    let FrontierRun {
        plants,
        grid,
        fs,
        solver,
        stop,
        ..
    } = *run;
    let others = others_of(grid, fs);
    let sizes: Vec<usize> = others.iter().map(|k| grid.axes[*k].values.len()).collect();
    let combos: usize = sizes.iter().product();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool");
    let values_of = |c: usize| -> (Vec<usize>, Vec<f64>) {
        let mut rest = c;
        let mut idx = vec![0usize; others.len()];
        for k in (0..others.len()).rev() {
            idx[k] = rest % sizes[k];
            rest /= sizes[k];
        }
        let v = others
            .iter()
            .zip(&idx)
            .map(|(a, i)| grid.axes[*a].values[*i])
            .collect();
        (idx, v)
    };
    // Brackets from the neighbours along every loosening axis among the
    // other axes (LOOSENING_AXES: larger values looser, so a frontier index
    // is non-increasing along each): an axis' sorted positions get levels
    // (its two ends 0, then midpoints, recursively), and the combinations
    // are searched in waves of equal level sum, each bounded by the
    // nearest already searched neighbours on each such axis — a tighter
    // one's frontier is feasible here, a looser one's minus one is not.
    let loosening: Vec<usize> = (0..others.len())
        .filter(|&k| LOOSENING_AXES.contains(&grid.axes[others[k]].name.as_str()))
        .collect();
    // per other axis: the sorted position of each value index, and back
    let sorted: Vec<(Vec<usize>, Vec<usize>)> = others
        .iter()
        .map(|&a| {
            let vals = &grid.axes[a].values;
            let mut ord: Vec<usize> = (0..vals.len()).collect();
            ord.sort_by(|x, y| vals[*x].total_cmp(&vals[*y]));
            let mut pos = vec![0; vals.len()];
            for (p, &i) in ord.iter().enumerate() {
                pos[i] = p;
            }
            (pos, ord)
        })
        .collect();
    let strides: Vec<usize> = (0..others.len())
        .map(|k| sizes[k + 1..].iter().product())
        .collect();
    let wave_of = |c: usize| -> usize {
        let (idx, _) = values_of(c);
        loosening
            .iter()
            .map(|&k| bisection_level(sorted[k].0[idx[k]], sizes[k]))
            .sum()
    };
    let waves: Vec<usize> = (0..combos).map(wave_of).collect();
    let last_wave = waves.iter().copied().max().unwrap_or(0);
    let ctx = SearchContext {
        plants,
        grid,
        fs,
        names,
        others: &others,
        solver,
        grid_rows,
        stop,
    };
    done.resize(combos, None);
    for wave in 0..=last_wave {
        let todo: Vec<usize> = (0..combos)
            .filter(|&c| waves[c] == wave && done[c].is_none())
            .collect();
        let found: Vec<(usize, FrontierRow)> = pool.install(|| {
            todo.par_iter()
                .map(|&c| {
                    let (idx, v) = values_of(c);
                    let mut hints = Hints::default();
                    for &k in &loosening {
                        let p = sorted[k].0[idx[k]];
                        let at = |q: usize| c - idx[k] * strides[k] + sorted[k].1[q] * strides[k];
                        // the nearest searched tighter and looser neighbours
                        if let Some(t) = (0..p).rev().find_map(|q| done[at(q)].as_ref())
                            && let Some(f) = t.frontier_index
                        {
                            hints.feasible_at = Some(hints.feasible_at.map_or(f, |h| h.min(f)));
                        }
                        if let Some(l) = (p + 1..sizes[k]).find_map(|q| done[at(q)].as_ref())
                            && let Some(i) = l.infeasible_below
                        {
                            hints.infeasible_at = Some(hints.infeasible_at.map_or(i, |h| h.max(i)));
                        }
                    }
                    (c, with_cancel(cancel, || search(&ctx, v, hints)))
                })
                .collect()
        });
        if stop.load(Ordering::SeqCst) {
            return None;
        }
        for (c, r) in found {
            done[c] = Some(r);
        }
    }
    let mut rows: Vec<FrontierRow> = done.iter().map(|r| r.clone().expect("searched")).collect();
    let limit_lps = limit_frontier(run, &others, &mut rows, &pool, cancel);
    if stop.load(Ordering::SeqCst) {
        return None;
    }
    Some((rows, limit_lps))
}

/// The wave of sorted position `p` of `n` in [`compute`]'s bisection
/// order: 0 for the two ends, then 1 for the midpoint, 2 for the
/// midpoints of the two halves, and so on.
fn bisection_level(p: usize, n: usize) -> usize {
    if n <= 2 || p == 0 || p == n - 1 {
        return 0;
    }
    let (mut a, mut b, mut level) = (0, n - 1, 1);
    loop {
        let m = (a + b) / 2;
        if p == m {
            return level;
        }
        if p < m {
            b = m;
        } else {
            a = m;
        }
        level += 1;
    }
}

/// The m* LPs of a frontier, after every row's search: each row's
/// `gamma_limit` (at its `limit_at`), each distinct bound set solved once
/// — gamma at m* does not depend on the Q order, so the rows of every Q
/// order of a combination share it; then `limit_value`: one
/// [`limit_search`] per combination of the other axes except the Q
/// order's, bounded above by the smallest frontier of any Q order in the
/// combination, reading the m* LPs already solved. Returns the m* LPs
/// solved. No limit frontier when the pushed axis sets the Q order.
/// Once `stop` is set, no further LP is solved (the rows are then not
/// used).
fn limit_frontier(
    run: &FrontierRun<'_>,
    others: &[usize],
    rows: &mut [FrontierRow],
    pool: &rayon::ThreadPool,
    cancel: Option<&Arc<AtomicBool>>,
) -> u64 {
    let FrontierRun {
        plants,
        grid,
        fs,
        solver,
        limits,
        stop,
    } = *run;
    let is_q = |k: usize| {
        grid.axes[k]
            .targets
            .iter()
            .all(|t| matches!(t, Target::QOrder))
    };
    let pushed_q = is_q(fs.axis);
    let key_of = |r: &FrontierRow| -> Vec<u64> {
        others
            .iter()
            .zip(&r.others)
            .filter(|(k, _)| !is_q(**k))
            .map(|(_, v)| v.to_bits())
            .collect()
    };
    // an m* LP is named by the other axes but the Q order and the value
    // of the pushed axis (none when that axis is the Q order)
    let value_key = |v: f64| if pushed_q { 0 } else { v.to_bits() };
    let mut wanted: Vec<(LimitKey, usize)> = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for (i, r) in rows.iter().enumerate() {
        if let Some(v) = r.limit_at {
            let key = (key_of(r), value_key(v));
            if seen.insert(key.clone()) {
                wanted.push((key, i));
            }
        }
    }
    let solved: Vec<(Option<f64>, bool)> = pool.install(|| {
        wanted
            .par_iter()
            .map(|(_, i)| {
                let r = &rows[*i];
                let v = r.limit_at.expect("wanted");
                if stop.load(Ordering::Relaxed) {
                    return (None, false);
                }
                let prep = plants.at(grid, &values_with(grid, fs, others, &r.others, v));
                with_cancel(cancel, || {
                    limits.gamma_limit(prep, point_with(grid, fs, others, &r.others, v), solver)
                })
            })
            .collect()
    });
    let row_lps = solved.iter().filter(|s| s.1).count() as u64;
    let solved: Vec<Option<f64>> = solved.into_iter().map(|s| s.0).collect();
    let known: std::collections::HashMap<LimitKey, Option<f64>> =
        wanted.into_iter().map(|(k, _)| k).zip(solved).collect();
    for r in rows.iter_mut() {
        if let Some(v) = r.limit_at {
            r.gamma_limit = known[&(key_of(r), value_key(v))];
        }
    }
    if pushed_q {
        return row_lps;
    }
    // groups in first-appearance order: (key, a row's other values, upper index)
    let mut groups: Vec<(Vec<u64>, Vec<f64>, Option<i64>)> = Vec::new();
    for r in rows.iter() {
        let key = key_of(r);
        // an index is a known-feasible upper end only if the m* LP agrees
        let upper = r
            .frontier_index
            .filter(|_| r.gamma_limit.is_some_and(|g| g <= 1.0));
        match groups.iter_mut().find(|g| g.0 == key) {
            Some(g) => {
                g.2 = match (g.2, upper) {
                    (Some(a), Some(b)) => Some(a.min(b)),
                    (a, b) => a.or(b),
                }
            }
            None => groups.push((key, r.others.clone(), upper)),
        }
    }
    let found: Vec<(Option<f64>, u64)> = pool.install(|| {
        groups
            .par_iter()
            .map(|(key, values, upper)| {
                let known_at = |v: f64| known.get(&(key.clone(), v.to_bits())).copied();
                limit_search(run, others, values, *upper, &known_at)
            })
            .collect()
    });
    for r in rows.iter_mut() {
        let key = key_of(r);
        let g = groups.iter().position(|g| g.0 == key).expect("grouped");
        r.limit_value = found[g].0;
    }
    row_lps + found.iter().map(|f| f.1).sum::<u64>()
}

/// Names one m* LP of a frontier: the bits of the other axes' values but
/// the Q order's, and of the pushed axis' value.
type LimitKey = (Vec<u64>, u64);

/// The candidate values of the pushed axis: a count and the value of each
/// index (monotone: a larger index is looser).
fn candidates(
    fs: &FrontierSpec,
    sample_time: f64,
    horizon: usize,
) -> (i64, Box<dyn Fn(i64) -> f64 + Send + Sync>) {
    match fs.resolution {
        Resolution::SettleSamples => {
            let k0 = settle_sample(fs.lo, sample_time) as i64;
            // a settle time past the horizon is no design (its steady band
            // would start after sample N): the candidates stop at N
            let k1 = (settle_sample(fs.hi, sample_time) as i64).min(horizon as i64);
            // k h rounded to the decimals of h, like the grid's axis values
            // (48 x 0.05 is 2.4, not 2.4000000000000004): a frontier point
            // that is a grid point is the same design, bit for bit
            let d = crate::spec::sweep::decimals(sample_time);
            (
                k1 - k0 + 1,
                Box::new(move |i| crate::spec::sweep::round_to((k0 + i) as f64 * sample_time, d)),
            )
        }
        Resolution::Integers => {
            let (a, b) = (fs.lo as i64, fs.hi as i64);
            (b - a + 1, Box::new(move |i| (a + i) as f64))
        }
        Resolution::Tolerance(tol) => {
            let steps = ((fs.hi - fs.lo) / tol).ceil().max(1.0) as i64;
            let (lo, hi) = (fs.lo, fs.hi);
            // printed like a range: lo + i tol rounded to their decimals
            let d = crate::spec::sweep::decimals(lo)
                .zip(crate::spec::sweep::decimals(tol))
                .map(|(a, b)| a.max(b));
            (
                steps + 1,
                Box::new(move |i| {
                    if i >= steps {
                        hi
                    } else {
                        crate::spec::sweep::round_to(lo + i as f64 * tol, d)
                    }
                }),
            )
        }
    }
}

/// The other axes (grid indices): all but the pushed one.
fn others_of(grid: &Grid, fs: &FrontierSpec) -> Vec<usize> {
    (0..grid.axes.len()).filter(|k| *k != fs.axis).collect()
}

/// Every axis' value (in grid order): the pushed axis at `v`, the other
/// axes at their values.
fn values_with(
    grid: &Grid,
    fs: &FrontierSpec,
    others: &[usize],
    other_values: &[f64],
    v: f64,
) -> Vec<f64> {
    let mut values = vec![0.0; grid.axes.len()];
    for (k, x) in others.iter().zip(other_values) {
        values[*k] = *x;
    }
    values[fs.axis] = v;
    values
}

/// The design point of the pushed axis at `v`, the other axes at their values.
fn point_with(
    grid: &Grid,
    fs: &FrontierSpec,
    others: &[usize],
    other_values: &[f64],
    v: f64,
) -> crate::core::design::DesignPoint {
    grid.point_at(&values_with(grid, fs, others, other_values, v))
}

/// The limit frontier of one combination of the other axes: the smallest
/// candidate value with gamma at m* <= 1, by bisection below `upper` (an
/// index already known feasible at m*, e.g. the smallest frontier index of
/// any Q order; None: search the whole range). `known` gives the m* LPs
/// already solved (by value). A failed limit LP gives no verdict
/// ([`bisect`]; at the loosest value: no limit frontier).
/// Returns (value, LPs solved here).
fn limit_search(
    run: &FrontierRun<'_>,
    others: &[usize],
    other_values: &[f64],
    upper: Option<i64>,
    known: &dyn Fn(f64) -> Option<Option<f64>>,
) -> (Option<f64>, u64) {
    let FrontierRun {
        plants,
        grid,
        fs,
        solver,
        limits,
        stop,
    } = *run;
    // the plant value is one of the other axes'
    let prep = plants.at(grid, &values_with(grid, fs, others, other_values, fs.lo));
    let horizon = point_with(grid, fs, others, other_values, fs.lo).horizon;
    let (n_idx, value_of) = candidates(fs, prep.plant.sample_time, horizon);
    if n_idx <= 0 {
        return (None, 0);
    }
    let mut lps = 0u64;
    let mut feasible = |i: i64| {
        let v = value_of(i);
        known(v)
            .unwrap_or_else(|| {
                if stop.load(Ordering::Relaxed) {
                    return None;
                }
                let (g, solved) =
                    limits.gamma_limit(prep, point_with(grid, fs, others, other_values, v), solver);
                lps += solved as u64;
                g
            })
            // no certified optimum: no verdict
            .map(|g| g <= 1.0)
    };
    let hi = match upper {
        Some(u) => u,
        None => {
            if feasible(n_idx - 1) != Some(true) {
                return (None, lps);
            }
            n_idx - 1
        }
    };
    if hi == 0 || feasible(0) == Some(true) {
        return (Some(value_of(0)), lps);
    }
    // lo = 0 infeasible (or failed), hi feasible; failed LPs inside are
    // stepped around, as in the design search
    let hi = bisect(0, hi, feasible);
    (Some(value_of(hi)), lps)
}

/// What the neighbours of a combination along the loosening axes already
/// say about it (feasibility is monotone along each, so a frontier index
/// is non-increasing too).
#[derive(Debug, Clone, Copy, Default)]
struct Hints {
    /// Feasible here: the smallest frontier index of a tighter neighbour.
    feasible_at: Option<i64>,
    /// Infeasible here: one below the largest frontier index of a looser
    /// neighbour.
    infeasible_at: Option<i64>,
}

/// What every search of one frontier shares.
struct SearchContext<'a> {
    plants: &'a PreparedPlants,
    grid: &'a Grid,
    fs: &'a FrontierSpec,
    names: &'a ChannelNames,
    /// The other axes (grid indices).
    others: &'a [usize],
    solver: Solver,
    /// The run's finished grid, whose rows answer the candidates that are
    /// grid designs.
    grid_rows: Option<&'a GridRows>,
    /// Set: no further LP is solved (the search's answer is then unused).
    stop: &'a AtomicBool,
}

fn search(ctx: &SearchContext, other_values: Vec<f64>, hints: Hints) -> FrontierRow {
    let SearchContext {
        plants,
        grid,
        fs,
        names,
        others,
        solver,
        grid_rows,
        stop,
    } = *ctx;
    let point_of = |v: f64| point_with(grid, fs, others, &other_values, v);
    // the plant value is one of the other axes'
    let prep = plants.at(grid, &values_with(grid, fs, others, &other_values, fs.lo));
    let (n_idx, value_of) = candidates(fs, prep.plant.sample_time, point_of(fs.lo).horizon);
    let last = n_idx - 1;
    // every probe solved once (a probe is deterministic)
    let mut cache: std::collections::HashMap<i64, Probe> = std::collections::HashMap::new();
    let mut probe = |i: i64| -> Probe {
        cache
            .entry(i)
            .or_insert_with(|| {
                if stop.load(Ordering::Relaxed) {
                    return Probe::unsolved(true);
                }
                // a grid design: the grid's answer (the same LP, bit for
                // bit: the candidate's values are the grid's values)
                if let Some(row) = grid_rows.and_then(|rows| {
                    let values = values_with(grid, fs, others, &other_values, value_of(i));
                    rows.row(grid.id_at(&values)?)
                }) {
                    return Probe::of_row(row);
                }
                // a verdict needs the first LP only: the frontier design's
                // second stage is solved once, below
                let mut point = point_of(value_of(i));
                point.then = None;
                Probe::solve(prep, point, solver, names)
            })
            .clone()
    };
    let mut row = FrontierRow {
        others: other_values.clone(),
        value: None,
        settle_sample: None,
        gamma: None,
        gamma_tighter: None,
        gamma_looser: None,
        binding: String::new(),
        lps: 0,
        read_from_grid: 0,
        verdict: Verdict::InfeasibleInRange,
        gamma_limit: None,
        limit_value: None,
        frontier_index: None,
        infeasible_below: None,
        limit_at: None,
        reduced: Reduced::default(),
        margins: MarginCells::default(),
        then: grid.base.then.as_ref().map(|_| ThenCells::default()),
        robust_value: None,
    };
    // hints that contradict each other (rounding at gamma ~ 1) are dropped
    let hints = match (hints.feasible_at, hints.infeasible_at) {
        (Some(f), Some(i)) if i >= f => Hints::default(),
        _ => hints,
    };
    if last < 0 {
        return row; // no candidate within the horizon
    }
    let hi = match hints.feasible_at.filter(|f| (0..=last).contains(f)) {
        Some(f) => f,
        None => {
            let top = probe(last);
            if !top.feasible {
                row.gamma = top.gamma;
                row.binding = top.binding;
                row.limit_at = Some(value_of(last));
                row.lps = cache.len() as u64;
                row.read_from_grid =
                    cache.values().filter(|p| p.from_grid.is_some()).count() as u64;
                return row;
            }
            last
        }
    };
    let lo = match hints.infeasible_at.filter(|i| (0..hi).contains(i)) {
        Some(i) => Some(i),
        None if hi == 0 || probe(0).feasible => None,
        None => Some(0),
    };
    let frontier = match lo {
        None => 0,
        Some(lo) => bisect(lo, hi, |i| probe(i).verdict()),
    };
    let at = probe(frontier);
    let tighter = (frontier > 0).then(|| probe(frontier - 1));
    // a looser neighbour may take frontier - 1 as infeasible only if its
    // LP said so
    row.infeasible_below = tighter
        .as_ref()
        .filter(|p| !p.failed && !p.feasible)
        .map(|_| frontier - 1);
    let looser = (frontier < last)
        .then(|| probe(frontier + 1).gamma)
        .flatten();
    let value = value_of(frontier);
    row.value = Some(value);
    row.frontier_index = Some(frontier);
    if fs.resolution == Resolution::SettleSamples {
        row.settle_sample = Some(settle_sample(value, prep.plant.sample_time));
    }
    row.gamma = at.gamma;
    row.binding = at.binding.clone();
    design_cells(&mut row, prep, grid, &at, || point_of(value), solver);
    let (robust, robust_lps) = fs.robust.as_ref().map_or((None, 0), |(m, pairs)| {
        robust_frontier(frontier, last, &mut |i| {
            let point = with_peak(point_of(value_of(i)), pairs, *m);
            match stop.load(Ordering::Relaxed) {
                true => Probe::unsolved(true),
                false => Probe::solve(prep, point, solver, names),
            }
        })
    });
    row.robust_value = robust.map(value_of);
    row.gamma_tighter = tighter.and_then(|p| p.gamma);
    row.gamma_looser = looser;
    row.verdict = if frontier == 0 {
        Verdict::FeasibleAtMin
    } else {
        Verdict::Ok
    };
    row.limit_at = Some(value);
    row.lps = cache.len() as u64 + robust_lps;
    row.read_from_grid = cache.values().filter(|p| p.from_grid.is_some()).count() as u64;
    row
}

/// `point` with |H| <= `m` on each of `pairs` too (docs/conventions.md
/// §10): a tighter existing peak bound is kept; a pair without a bound
/// gets one with no step-response rows ([`BoundSpec::Free`]). No second
/// stage: a verdict needs the first LP only.
fn with_peak(mut point: DesignPoint, pairs: &[Pair], m: f64) -> DesignPoint {
    point.then = None;
    for p in pairs {
        if let Some((_, b)) = point.peaks.iter_mut().find(|(q, _)| q == p) {
            b.peak = b.peak.min(m);
            continue;
        }
        if !point.bounds.iter().any(|(q, _)| q == p) {
            point.bounds.push((*p, BoundSpec::Free));
        }
        point.peaks.push((
            *p,
            PeakBound {
                peak: m,
                band: None,
            },
        ));
    }
    point
}

/// The robust frontier's index: the smallest candidate index, at or above
/// the nominal frontier `frontier` (a peak bound only tightens), whose
/// design `probe` finds feasible; None when not even `last` is. A failed
/// LP gives no verdict ([`bisect`]). With the LPs probed.
fn robust_frontier(
    frontier: i64,
    last: i64,
    probe: &mut dyn FnMut(i64) -> Probe,
) -> (Option<i64>, u64) {
    let mut lps = 0;
    let index = robust_index(frontier, last, &mut |i| {
        lps += 1;
        probe(i)
    });
    (index, lps)
}

/// [`robust_frontier`]'s search.
fn robust_index(frontier: i64, last: i64, probe: &mut dyn FnMut(i64) -> Probe) -> Option<i64> {
    let mut decide = |i: i64| probe(i).verdict();
    if decide(last) != Some(true) {
        return None;
    }
    if frontier >= last || decide(frontier) == Some(true) {
        return Some(frontier.min(last));
    }
    Some(bisect(frontier, last, decide))
}

/// The frontier design's reduction, margins and second stage into `row`:
/// solved here with its second stage (docs/conventions.md §13) when the
/// sweep has one and the probe's cells lack it (a probe solved here, or a
/// grid row without the default second stage, whose design is `point`),
/// else from its probe (a grid row's cells are already in).
fn design_cells(
    row: &mut FrontierRow,
    prep: &PreparedPlant,
    grid: &Grid,
    at: &Probe,
    point: impl FnOnce() -> DesignPoint,
    solver: Solver,
) {
    if let Some((reduced, margins, then)) = at.from_grid {
        row.reduced = reduced;
        row.margins = margins;
        if grid.rows_have_then() {
            row.then = then;
        }
    }
    let with_then = grid.base.then.as_ref().and_then(|then| {
        let design = match (&at.solved, &at.from_grid) {
            (Some(solved), _) => solved.0.clone(),
            (None, Some(_)) if !grid.rows_have_then() && at.feasible => point(),
            _ => return None,
        };
        let point = DesignPoint {
            then: Some(then.clone()),
            ..design
        };
        let r = solve_design(prep, &point, &SolveOptions::new(solver)).ok()?;
        Some(std::rc::Rc::new((point, r)))
    });
    if let Some(solved) = with_then.as_ref().or(at.solved.as_ref()) {
        let cells = ControllerCells::of(
            prep,
            &solved.0,
            &solved.1,
            grid.base.then.is_some(),
            grid.reduce,
            None,
        );
        row.then = cells.then;
        row.margins = cells.margins;
        row.reduced = cells.reduced;
    }
}

/// The smallest feasible index in (lo, hi], by bisection, given `lo`
/// infeasible and `hi` feasible. `decide(i)` is Some(feasible) or None when
/// index i's LP gave no verdict (numerical): such an index is neither
/// bound; the search then decides on the nearest other index of the
/// bracket (mid + 1, mid - 1, mid + 2, ..). When every index strictly inside the bracket
/// gave no verdict, it returns hi: the smallest index known feasible, an
/// upper bound of the frontier, with every index from the true frontier
/// to it undecided. A failed LP never moves the answer past a decided
/// feasible index, and never below the true frontier.
fn bisect(mut lo: i64, mut hi: i64, mut decide: impl FnMut(i64) -> Option<bool>) -> i64 {
    // invariant: lo infeasible, hi feasible; `failed` indices inside
    let mut failed = std::collections::HashSet::new();
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        // mid, then outwards from it (mid + 1, mid - 1, ..), skipping failures
        let mut verdict = None;
        'pick: for d in 0..hi - lo {
            for i in [mid + d, mid - d] {
                if i <= lo || i >= hi || failed.contains(&i) {
                    continue;
                }
                match decide(i) {
                    Some(v) => {
                        verdict = Some((i, v));
                        break 'pick;
                    }
                    None => {
                        failed.insert(i);
                    }
                }
            }
        }
        match verdict {
            None => return hi,
            Some((i, true)) => hi = i,
            Some((i, false)) => lo = i,
        }
    }
    hi
}

use super::evaluate::ControllerCells;
use crate::records::designs::{DesignRow, MarginCells, Reduced, ThenCells};
pub use crate::records::frontier::FRONTIER_COLUMNS;
use crate::records::frontier::{FrontierRecord, frontier_header};

/// frontier.csv: the other axes, the frontier value (and its settle
/// sample), gamma at the frontier and one step tighter and looser, the
/// binding pairs, the LPs solved and the verdict.
/// A row's frontier.csv record.
fn record_of(r: &FrontierRow, settle: bool, robust: bool) -> FrontierRecord<'_> {
    FrontierRecord {
        others: &r.others,
        value: r.value,
        settle_sample: settle.then_some(r.settle_sample),
        gamma: r.gamma,
        gamma_tighter: r.gamma_tighter,
        gamma_looser: r.gamma_looser,
        binding: &r.binding,
        lps: r.lps,
        verdict: r.verdict.as_str(),
        gamma_limit: r.gamma_limit,
        limit_value: r.limit_value,
        reduced: r.reduced,
        margins: r.margins,
        then: r.then,
        robust_value: robust.then_some(r.robust_value),
    }
}

/// The columns a frontier's finished rows file adds to frontier.csv's:
/// the search's state a resume needs (the brackets it hands on).
const PENDING_EXTRA: [&str; 4] = [
    "read_from_grid",
    "frontier_index",
    "infeasible_below",
    "limit_at",
];

/// The header of [`pending_rows`]' file.
fn pending_header(grid: &Grid, fs: &FrontierSpec) -> Vec<String> {
    let settle = fs.resolution == Resolution::SettleSamples;
    let others: Vec<String> = others_of(grid, fs)
        .iter()
        .map(|&k| grid.axes[k].name.clone())
        .collect();
    let mut header = vec!["combo".to_string()];
    header.extend(frontier_header(
        &others,
        fs.name(grid),
        settle,
        grid.base.then.is_some(),
        fs.robust.is_some(),
    ));
    header.extend(PENDING_EXTRA.map(String::from));
    header
}

/// The finished rows of a stopped frontier (`done`, by combination) as
/// their file: `combo`, frontier.csv's columns, [`PENDING_EXTRA`].
fn pending_rows(grid: &Grid, fs: &FrontierSpec, done: &[Option<FrontierRow>]) -> Vec<u8> {
    let settle = fs.resolution == Resolution::SettleSamples;
    let header = pending_header(grid, fs);
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(&header).expect("in memory");
    let opt = |x: Option<i64>| x.map(|v| v.to_string()).unwrap_or_default();
    for (c, r) in done.iter().enumerate() {
        let Some(r) = r else { continue };
        let mut rec = vec![c.to_string()];
        rec.extend(record_of(r, settle, fs.robust.is_some()).to_record());
        rec.push(r.read_from_grid.to_string());
        rec.push(opt(r.frontier_index));
        rec.push(opt(r.infeasible_below));
        rec.push(r.limit_at.map(fmt_num).unwrap_or_default());
        w.write_record(&rec).expect("in memory");
    }
    w.into_inner().expect("in memory")
}

/// The rows [`pending_rows`] wrote, by combination; empty when the file
/// is missing or is not of this frontier (its header differs). A row that
/// does not read back is dropped: its combination is searched again.
fn read_pending_rows(
    path: &std::path::Path,
    grid: &Grid,
    fs: &FrontierSpec,
) -> Vec<Option<FrontierRow>> {
    let Ok(bytes) = std::fs::read(path) else {
        return Vec::new();
    };
    let Ok(mut table) = crate::records::table::TableStream::from_bytes(&bytes, "") else {
        return Vec::new();
    };
    if table.header != pending_header(grid, fs) {
        return Vec::new();
    }
    let n_others = others_of(grid, fs).len();
    let settle = fs.resolution == Resolution::SettleSamples;
    let then = grid.base.then.is_some();
    let mut done = Vec::new();
    for rec in table.records() {
        let Ok(rec) = rec else { break };
        let fields: Vec<&str> = rec.iter().collect();
        if let Some((c, row)) =
            parse_pending_row(&fields, n_others, (settle, then, fs.robust.is_some()))
        {
            if done.len() <= c {
                done.resize(c + 1, None);
            }
            done[c] = Some(row);
        }
    }
    done
}

/// One line of [`pending_rows`] back into its combination and row.
fn parse_pending_row(
    f: &[&str],
    n_others: usize,
    (settle, then, robust): (bool, bool, bool),
) -> Option<(usize, FrontierRow)> {
    let num = parse_cell::<f64>;
    let int = parse_cell::<i64>;
    let n =
        1 + n_others + 1 + settle as usize + 14 + if then { 3 } else { 0 } + robust as usize + 4;
    if f.len() != n {
        return None;
    }
    let combo = f[0].parse().ok()?;
    let others = f[1..=n_others]
        .iter()
        .map(|v| v.parse().ok())
        .collect::<Option<Vec<f64>>>()?;
    let mut i = n_others + 1;
    let mut next = || {
        i += 1;
        f[i - 1]
    };
    let value = num(next())?;
    let settle_sample = if settle {
        let k = next();
        if k.is_empty() {
            None
        } else {
            Some(k.parse().ok()?)
        }
    } else {
        None
    };
    let gamma = num(next())?;
    let gamma_tighter = num(next())?;
    let gamma_looser = num(next())?;
    let binding = next().to_string();
    let lps = next().parse().ok()?;
    let verdict = Verdict::parse(next())?;
    let gamma_limit = num(next())?;
    let limit_value = num(next())?;
    let reduced = Reduced::parse(next(), next())?;
    let margins = MarginCells::parse([next(), next(), next(), next()])?;
    let then = if then {
        Some(ThenCells::parse([next(), next(), next()])?)
    } else {
        None
    };
    let robust_value = if robust { num(next())? } else { None };
    let read_from_grid = next().parse().ok()?;
    let frontier_index = int(next())?;
    let infeasible_below = int(next())?;
    let limit_at = num(next())?;
    Some((
        combo,
        FrontierRow {
            others,
            value,
            settle_sample,
            gamma,
            gamma_tighter,
            gamma_looser,
            binding,
            lps,
            read_from_grid,
            verdict,
            gamma_limit,
            limit_value,
            reduced,
            margins,
            then,
            robust_value,
            frontier_index,
            infeasible_below,
            limit_at,
        },
    ))
}

pub fn to_csv(grid: &Grid, fs: &FrontierSpec, rows: &[FrontierRow]) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let others: Vec<String> = (0..grid.axes.len())
        .filter(|k| *k != fs.axis)
        .map(|k| grid.axes[k].name.clone())
        .collect();
    let settle = fs.resolution == Resolution::SettleSamples;
    w.write_record(frontier_header(
        &others,
        fs.name(grid),
        settle,
        grid.base.then.is_some(),
        fs.robust.is_some(),
    ))
    .expect("in memory");
    for r in rows {
        let rec = record_of(r, settle, fs.robust.is_some());
        w.write_record(rec.to_record()).expect("in memory");
    }
    w.into_inner().expect("in memory")
}

/// What a frontier run did.
#[derive(Debug, Clone)]
pub struct FrontierSummary {
    pub csv: std::path::PathBuf,
    pub rows: usize,
    /// Design LPs the searches looked at ([`FrontierRow::lps`]).
    pub lps: u64,
    /// Of `lps`, those the grid's rows answered ([`GridRows`]): the
    /// design LPs solved are `lps - read_from_grid`.
    pub read_from_grid: u64,
    /// LPs of the full grid the frontier replaces (combinations × listed
    /// values of the pushed axis).
    pub grid_lps: u64,
    /// LPs of a full grid at the frontier's own resolution (combinations ×
    /// candidate values: every settle sample, every integer, or the
    /// tolerance's steps between the axis' ends), which is what the
    /// frontier's answer is exact to.
    pub resolved_grid_lps: u64,
    /// LPs at m* solved: every row's gamma_limit (each distinct bound set
    /// once) and the limit frontier's search (`limit_value`), but not those
    /// the run's grid had already solved (read back from its
    /// [`LimitTable`]).
    pub limit_lps: u64,
    pub counts: Vec<(Verdict, usize)>,
    pub wall_seconds: f64,
    /// Content hash of the frontier.csv written.
    pub hash: String,
}

/// Computes the frontier and writes `frontier.csv` into `out_dir`
/// atomically (the caller, `app::run`, decides what may be
/// overwritten). None when `stop` was set before it finished (nothing is
/// written then).
/// `run.solver` is the run's (`cfg.solver`).
pub fn run_frontier(
    spec: &DesignSpec,
    run: &FrontierRun<'_>,
    cfg: &super::runner::RunConfig,
    grid_rows: Option<&GridRows>,
) -> Result<Option<FrontierSummary>, super::RunError> {
    let started = std::time::Instant::now();
    let (grid, fs, plants) = (run.grid, run.fs, run.plants);
    let out_dir = cfg.out_dir.as_path();
    let csv = out_dir.join(FRONTIER_CSV);
    let threads = super::runner::resolve_threads(cfg.threads);
    let pending = out_dir.join(FRONTIER_PENDING);
    // a resumed frontier keeps the rows its stopped run finished
    let mut done = if cfg.resume {
        read_pending_rows(&pending, grid, fs)
    } else {
        Vec::new()
    };
    let names = spec.channel_names();
    let found = super::progress::with_stop_token(run.stop, |token| {
        compute_keeping(run, &names, threads, grid_rows, &mut done, Some(token))
    });
    let Some((rows, limit_lps)) = found else {
        if done.iter().any(Option::is_some) {
            super::atomic_write(&pending, &pending_rows(grid, fs, &done))?;
        }
        return Ok(None);
    };
    std::fs::create_dir_all(out_dir).map_err(|source| super::RunError::Io {
        path: out_dir.display().to_string(),
        source,
    })?;
    let bytes = to_csv(grid, fs, &rows);
    super::atomic_write(&csv, &bytes)?;
    if pending.exists() {
        std::fs::remove_file(&pending).map_err(|source| super::RunError::Io {
            path: pending.display().to_string(),
            source,
        })?;
    }
    let lps = rows.iter().map(|r| r.lps).sum();
    let read_from_grid = rows.iter().map(|r| r.read_from_grid).sum();
    let combos = rows.len() as u64;
    let counts = [
        Verdict::Ok,
        Verdict::FeasibleAtMin,
        Verdict::InfeasibleInRange,
    ]
    .into_iter()
    .map(|v| (v, rows.iter().filter(|r| r.verdict == v).count()))
    .collect();
    Ok(Some(FrontierSummary {
        hash: super::content_hash(&bytes),
        csv,
        rows: rows.len(),
        lps,
        read_from_grid,
        grid_lps: combos * grid.axes[fs.axis].values.len() as u64,
        resolved_grid_lps: rows
            .iter()
            .map(|r| {
                let values = values_with(grid, fs, &others_of(grid, fs), &r.others, fs.lo);
                let horizon = grid.point_at(&values).horizon;
                candidates(fs, plants.at(grid, &values).plant.sample_time, horizon)
                    .0
                    .max(0) as u64
            })
            .sum(),
        limit_lps,
        counts,
        wall_seconds: started.elapsed().as_secs_f64(),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    proptest::proptest! {
        /// With LPs that fail (no verdict) at random indices, the bisection
        /// answers an index known feasible, never below the true frontier,
        /// and only past it over failed indices; without failures, the
        /// frontier itself.
        #[test]
        fn bisection_steps_around_failed_lps(
            n in 2i64..80,
            at in 0.0f64..1.0,
            fails in proptest::collection::vec(proptest::bool::weighted(0.3), 80),
        ) {
            let k = 1 + ((n - 1) as f64 * at) as i64; // in 1..=n-1 (n - 1: hi)
            let k = k.min(n - 1);
            let failed = |i: i64| i > 0 && i < n - 1 && fails[i as usize];
            let mut asked = std::collections::HashSet::new();
            let r = bisect(0, n - 1, |i| {
                assert!(i > 0 && i < n - 1, "asked outside the bracket: {i}");
                assert!(asked.insert(i), "asked twice: {i}");
                (!failed(i)).then_some(i >= k)
            });
            proptest::prop_assert!(r >= k, "{r} below the frontier {k}");
            proptest::prop_assert!(r == n - 1 || !failed(r));
            proptest::prop_assert!((k..r).all(failed), "{r}: a decided feasible index in {k}..{r} was skipped");
            let clean = bisect(0, n - 1, |i| Some(i >= k));
            proptest::prop_assert_eq!(clean, k);
        }
    }

    #[test]
    fn bisection_levels_bracket_every_position_by_lower_levels() {
        assert_eq!(
            (0..7).map(|p| bisection_level(p, 7)).collect::<Vec<_>>(),
            vec![0, 2, 3, 1, 2, 3, 0]
        );
        for n in 1..40 {
            for p in 0..n {
                let l = bisection_level(p, n);
                if l == 0 {
                    assert!(p == 0 || p == n - 1 || n <= 2, "n {n} p {p}");
                    continue;
                }
                // a position is searched after a lower-level neighbour on
                // each side: its bracket is known when its wave comes
                let below = (0..p).any(|q| bisection_level(q, n) < l);
                let above = (p + 1..n).any(|q| bisection_level(q, n) < l);
                assert!(below && above, "n {n} p {p} level {l}");
            }
        }
    }

    fn tank() -> (DesignSpec, Grid, PreparedPlants, FrontierSpec) {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps/double_tank.toml");
        let spec = DesignSpec::from_file(&path).unwrap();
        let grid = Grid::new(&spec, 10_000_000).unwrap();
        let prep = PreparedPlants::new(&spec, &grid).unwrap();
        let fs = FrontierSpec::new(&spec, &grid).unwrap().unwrap();
        (spec, grid, prep, fs)
    }

    #[test]
    fn hints_change_the_lps_solved_not_the_row() {
        let (spec, grid, prep, fs) = tank();
        let names = spec.channel_names();
        let others: Vec<usize> = (0..grid.axes.len()).filter(|k| *k != fs.axis).collect();
        let stop = AtomicBool::new(false);
        let ctx = SearchContext {
            plants: &prep,
            grid: &grid,
            fs: &fs,
            names: &names,
            others: &others,
            solver: Solver::Fast,
            grid_rows: None,
            stop: &stop,
        };
        // steady error 0.02, pump limit 2, Q order 15
        let values = vec![0.02, 2.0, 15.0];
        let plain = search(&ctx, values.clone(), Hints::default());
        let f = plain.frontier_index.expect("a frontier in range");
        assert_eq!(plain.verdict, Verdict::Ok);
        for hints in [
            // right: a tighter neighbour's frontier above, a looser one's below
            Hints {
                feasible_at: Some(f + 3),
                infeasible_at: Some(f - 2),
            },
            // contradictory (rounding at gamma ~ 1): dropped
            Hints {
                feasible_at: Some(f - 2),
                infeasible_at: Some(f + 3),
            },
            // out of range: ignored
            Hints {
                feasible_at: Some(1000),
                infeasible_at: Some(-5),
            },
        ] {
            let r = search(&ctx, values.clone(), hints);
            assert_eq!(r.frontier_index, plain.frontier_index, "{hints:?}");
            assert_eq!(r.value, plain.value);
            assert_eq!(r.gamma, plain.gamma);
            assert_eq!(r.gamma_tighter, plain.gamma_tighter);
            assert_eq!(r.gamma_looser, plain.gamma_looser);
            assert_eq!(r.binding, plain.binding);
        }
        let narrow = search(
            &ctx,
            values,
            Hints {
                feasible_at: Some(f + 1),
                infeasible_at: Some(f - 1),
            },
        );
        assert!(narrow.lps < plain.lps, "{} vs {}", narrow.lps, plain.lps);
    }

    #[test]
    fn a_raised_stop_flag_ends_the_frontier_without_rows() {
        let (spec, grid, prep, fs) = tank();
        let stop = AtomicBool::new(true);
        let limits = LimitTable::new(false);
        let run = FrontierRun {
            plants: &prep,
            grid: &grid,
            fs: &fs,
            solver: Solver::Fast,
            limits: &limits,
            stop: &stop,
        };
        let r = compute(&run, &spec.channel_names(), 1, None);
        assert!(r.is_none());
    }

    /// The finished rows of a stopped frontier read back from their file
    /// as they were, and a frontier resumed from the rows of its first
    /// wave (the combinations at the ends of every loosening axis, as a
    /// stop after that wave leaves them) ends as the uninterrupted one.
    #[test]
    fn a_resumed_frontier_keeps_its_finished_rows_and_ends_as_the_uninterrupted_one() {
        let (spec, grid, prep, fs) = tank();
        let stop = AtomicBool::new(false);
        let limits = LimitTable::new(false);
        let run = FrontierRun {
            plants: &prep,
            grid: &grid,
            fs: &fs,
            solver: Solver::Fast,
            limits: &limits,
            stop: &stop,
        };
        let names = spec.channel_names();
        let (rows, _) = compute(&run, &names, 1, None).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(FRONTIER_PENDING);
        let all: Vec<Option<FrontierRow>> = rows.iter().cloned().map(Some).collect();
        std::fs::write(&path, pending_rows(&grid, &fs, &all)).unwrap();
        assert_eq!(read_pending_rows(&path, &grid, &fs), all);
        // the first wave: every loosening axis at one of its ends
        let others = others_of(&grid, &fs);
        let at_ends = |r: &FrontierRow| {
            others.iter().zip(&r.others).all(|(&k, v)| {
                let a = &grid.axes[k];
                let lo = a.values.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = a.values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                !LOOSENING_AXES.contains(&a.name.as_str()) || *v == lo || *v == hi
            })
        };
        let first: Vec<Option<FrontierRow>> =
            rows.iter().map(|r| at_ends(r).then(|| r.clone())).collect();
        let kept = first.iter().flatten().count();
        assert!(kept > 0 && kept < rows.len(), "{kept} of {}", rows.len());
        std::fs::write(&path, pending_rows(&grid, &fs, &first)).unwrap();
        let mut done = read_pending_rows(&path, &grid, &fs);
        let (resumed, _) = compute_keeping(&run, &names, 1, None, &mut done, None).unwrap();
        assert_eq!(to_csv(&grid, &fs, &resumed), to_csv(&grid, &fs, &rows));
        // a file of another frontier is not read
        std::fs::write(&path, "combo,x\n0,1\n").unwrap();
        assert!(read_pending_rows(&path, &grid, &fs).is_empty());
    }
}
