//! One design of a grid, evaluated: the per-design chain (solve, verify
//! the tail, then the cells that depend on its controller: second stage,
//! margins, reduction) in one place, for the grid run and the frontier
//! alike, with the thread time of each stage.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use super::grid::Grid;
use crate::core::design::{
    DesignBases, DesignPoint, DesignResult, PreparedPlant, SolveOptions, SolvedBy, reduce_design,
    solve_design, verify, verify_tail,
};
use crate::core::lp::SolveStatus;
use crate::core::plant::ChannelNames;
use crate::records::designs::{DesignRow, MarginCells, Reduced, ThenCells};
use crate::records::format::fmt_num;
use crate::records::manifest::StageSeconds;

/// The cells of a designs.csv or frontier.csv row that depend on a solved
/// design's controller (its optimal Q): the second stage
/// (docs/conventions.md §13), the margins (§9) and the reduced controller
/// (§8). Empty where the design has none.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ControllerCells {
    /// Some (possibly empty cells) when the sweep has a second stage.
    pub then: Option<ThenCells>,
    pub margins: MarginCells,
    pub reduced: Reduced,
}

impl ControllerCells {
    /// The cells of a design with no answer: all empty (the second stage's
    /// present, empty, when the sweep has one).
    pub fn empty(with_then: bool) -> Self {
        Self {
            then: with_then.then(ThenCells::default),
            ..Self::default()
        }
    }

    /// The cells of `result` (the design at `point`): its second stage's
    /// when `with_then` (the sweep has one); its margins when solved with
    /// a controller; its reduction with `reduce` (the sweep's
    /// `design.reduce` tolerance). The margins' and reduction's thread time
    /// go to `times`.
    pub fn of(
        prep: &PreparedPlant,
        point: &DesignPoint,
        result: &DesignResult,
        with_then: bool,
        reduce: Option<f64>,
        times: Option<&StageTimes>,
    ) -> Self {
        let mut cells = Self::empty(with_then);
        if cells.then.is_some() {
            cells.then = Some(ThenCells::of(result));
        }
        if result.status == SolveStatus::Solved && !result.q.is_empty() {
            let t = Instant::now();
            cells.margins = MarginCells::of(&prep.frequency.margins(&result.q));
            if let Some(times) = times {
                StageTimes::add(&times.margins, t);
            }
        }
        if let Some(tol) = reduce {
            let t = Instant::now();
            cells.reduced = reduced_cells(prep, point, result, tol);
            if let Some(times) = times {
                StageTimes::add(&times.reduction, t);
            }
        }
        cells
    }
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
    /// Controller reduction (`design.reduce`): split, balancing and the
    /// closed loops of the orders tried.
    pub reduction: AtomicU64,
    /// The margins (ms, mt, gm, pm) from the shared S data.
    pub margins: AtomicU64,
    /// Row formatting.
    pub format: AtomicU64,
    /// Wall time of the batches' parallel passes, and the thread time
    /// their jobs took: `busy / (threads * wall)` is run.json's
    /// `parallel_efficiency` (what the barrier at each batch's end costs).
    pub pass_wall: AtomicU64,
    pub pass_busy: AtomicU64,
    /// Designs where the fast solver gave no certified optimum and
    /// clarabel answered.
    pub fallbacks: AtomicU64,
    /// Designs the simplex method solved from their warm-start parent's
    /// basis.
    pub warm: AtomicU64,
    /// Thread time per design from grid point to CSV row (warm-start basis
    /// look-up, bound rows, LP, solve, verification, margins, reduction,
    /// formatting; not gamma_limit, which is per bound set).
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
    pub(crate) fn add(counter: &AtomicU64, since: Instant) {
        counter.fetch_add(since.elapsed().as_nanos() as u64, Ordering::Relaxed);
    }

    /// Thread time of the parallel passes over `threads` times their wall
    /// time: 1 when no worker waits at a batch's end. None before a pass.
    pub fn parallel_efficiency(&self, threads: usize) -> Option<f64> {
        let wall = self.pass_wall.load(Ordering::Relaxed) as f64;
        let busy = self.pass_busy.load(Ordering::Relaxed) as f64;
        (wall > 0.0).then(|| busy / (threads as f64 * wall))
    }

    /// Thread-seconds per stage, for run.json.
    pub fn seconds(&self) -> StageSeconds {
        let s = |c: &AtomicU64| c.load(Ordering::Relaxed) as f64 * 1e-9;
        StageSeconds {
            design_lp: s(&self.design_lp),
            verification: s(&self.verification),
            gamma_limit: s(&self.gamma_limit),
            reduction: s(&self.reduction),
            margins: s(&self.margins),
            format: s(&self.format),
        }
    }
}

/// One design's row, without its gamma_limit column (see [`Evaluated`]).
pub struct Evaluated {
    /// The row (its status and feasibility among them); its gamma_limit is filled in by the run (per bound set).
    pub row: DesignRow,
    /// The LPs' optimal bases, for the design's warm-start children.
    pub bases: DesignBases,
}

/// One row: solved with `opts` (its solver and warm starts:
/// [`warm_bases`]), verified and formatted. Never fails: any trouble is
/// the row's status.
pub fn evaluate(
    prep: &PreparedPlant,
    grid: &Grid,
    names: &ChannelNames,
    id: u64,
    times: &StageTimes,
    opts: SolveOptions<'_>,
) -> Evaluated {
    let t0 = Instant::now();
    let point = grid.point(id);
    let solved = solve_design(prep, &point, &opts);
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
    let axis_values = grid.values(id).iter().map(|v| fmt_num(*v)).collect();
    let mut bases = DesignBases::default();
    let mut cells = ControllerCells::empty(point.then.is_some());
    let (status, gamma, feasible, tail_ok, binding, order) = match solved {
        Ok(mut r) => {
            bases = r.take_bases();
            let t1 = Instant::now();
            // from the Markov data; a simulation when they stop before 3N
            let v = if r.status == SolveStatus::Solved {
                verify_tail(prep, &point, &r)
                    .or_else(|| verify(prep, &point, &r).map(|v| (v.tail_ok, v.controller.order())))
            } else {
                None
            };
            StageTimes::add(&times.verification, t1);
            cells = ControllerCells::of(
                prep,
                &point,
                &r,
                point.then.is_some(),
                grid.reduce,
                Some(times),
            );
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
    Evaluated {
        row: DesignRow {
            design_id: id,
            axis_values,
            status,
            gamma,
            feasible,
            tail_ok,
            binding,
            controller_order: order,
            gamma_limit: None,
            reduced: cells.reduced,
            margins: cells.margins,
            then: cells.then,
        },
        bases,
    }
}

/// A solved design's `reduced_order` and `reduced_gamma` cells
/// ([`reduce_design`]); empty when it has no controller or a step of the
/// reduction fails numerically.
pub fn reduced_cells(
    prep: &PreparedPlant,
    point: &DesignPoint,
    result: &DesignResult,
    tolerance: f64,
) -> Reduced {
    match reduce_design(prep, point, result, tolerance, false) {
        Some(Ok(r)) => Reduced {
            order: Some(r.reduced_order),
            gamma: r.reduced_gamma,
        },
        _ => Reduced::default(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_histogram_median_is_within_its_bin() {
        let h = Histogram::default();
        assert_eq!(h.median(), None);
        for us in [10u64, 20, 30, 40, 1000] {
            h.record(std::time::Duration::from_micros(us));
        }
        let m = h.median().unwrap();
        assert!((m / 30e-6 - 1.0).abs() < 0.025, "{m}");
    }
}
