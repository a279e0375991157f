//! One design from end to end: the shared, axis-independent part
//! ([`PreparedPlant`]), a [`DesignPoint`] solved into a [`DesignResult`],
//! and its [`Verification`] by time simulation.

use super::CoreError;
use super::bounds::{BoundIssue, BoundSpec, FrequencyGrid, Pair, PairBounds, PeakBound, Side};
use super::controller::{
    ClosedLoopPoles, Controller, closed_loop_dc, closed_loop_poles, simulate_steps,
};
use super::frequency::PeakFrequencyCache;
use super::lp::ipm::IpmState;
use super::lp::peak::PeakRows;
use super::lp::{LpProblem, LpSolution, RowKind, SolveStatus, SteadyState};
use super::margins::LoopFrequencyData;
use super::plant::{GeneralizedPlant, Plant};
use super::qparam::{MarkovData, QParameterization, Stabilizer, StabilizerKind};
use super::reduction::{Reduction, ReductionCriterion, reduce};
use super::second_stage::{
    SecondStage, SecondStageResult, StageScope, capped_lp, gamma_of, least_t, peak_variable_rows,
    pull_within,
};

/// Slack allowed on gamma <= 1 for a design to count as feasible.
pub const FEASIBILITY_TOL: f64 = 1e-7;

/// Everything that does not depend on a design's bounds or Q order: the
/// generalized plant, the stabilizer and the Markov data up to `samples`.
/// Built once, shared read-only.
#[derive(Debug, Clone)]
pub struct PreparedPlant {
    pub plant: GeneralizedPlant,
    pub stabilizer: Stabilizer,
    pub qparam: QParameterization,
    pub markov: MarkovData,
    /// S's W and R on the margins' frequency grid (docs/conventions.md §9).
    pub frequency: LoopFrequencyData,
    /// W and R of every peak-bounded pair on its grid, computed once
    /// (shared by clones).
    pub peak_cache: PeakFrequencyCache,
}

impl PreparedPlant {
    pub fn new(plant: &Plant, kind: StabilizerKind, samples: usize) -> Result<Self, CoreError> {
        let g = GeneralizedPlant::rejection(plant);
        let stabilizer = Stabilizer::new(&g, kind)?;
        let qparam = QParameterization::new(&g, &stabilizer);
        let markov = MarkovData::new(&qparam, samples)?;
        let frequency = LoopFrequencyData::new(&g, &qparam);
        Ok(Self {
            plant: g,
            stabilizer,
            qparam,
            markov,
            frequency,
            peak_cache: PeakFrequencyCache::default(),
        })
    }

    /// The rows of a design's peak bounds ([`PeakRows`], docs/conventions.md §10):
    /// each bound's pair located in the design's bound list, its W and R
    /// from the cache.
    pub fn peak_rows(&self, point: &DesignPoint) -> Vec<PeakRows> {
        let h = self.plant.sample_time;
        point
            .peaks
            .iter()
            .map(|(pair, pk)| PeakRows {
                pair: point
                    .bounds
                    .iter()
                    .position(|(p, _)| p == pair)
                    .expect("a peak-bounded pair is in the bound list"),
                peak: pk.peak,
                sides: point.frequency_grid.polygon_sides,
                data: self.peak_cache.get(
                    &self.qparam,
                    h,
                    *pair,
                    point.frequency_grid,
                    pk.band_or_default(h),
                ),
                outer: false,
                variable: false,
            })
            .collect()
    }

    /// Markov samples a design needs: 0..=max(last constrained sample,
    /// 3N) (the LP, and the tail check of [`verify_tail`]).
    pub fn samples_needed(horizon: usize, mode: SteadyState) -> usize {
        mode.last_sample(horizon).max(3 * horizon.max(1)) + 1
    }
}

/// What varies between designs: horizon N, Q order m, steady-state mode,
/// and the bound on each constrained pair.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignPoint {
    pub horizon: usize,
    pub q_order: usize,
    pub steady_state: SteadyState,
    /// Step-response bounds per pair ([`BoundSpec::Free`] for a pair with
    /// a peak bound only).
    pub bounds: Vec<(Pair, BoundSpec)>,
    /// Peak bounds (docs/conventions.md §10), each on a pair of `bounds`.
    pub peaks: Vec<(Pair, PeakBound)>,
    /// F and p of the peak rows.
    pub frequency_grid: FrequencyGrid,
    /// The second LP (docs/conventions.md §13), if any.
    pub then: Option<SecondStage>,
}

impl DesignPoint {
    /// The design at the Q order m* of its steady-state mode, where the LP
    /// is exact over every stable Q of any order (docs/conventions.md §6):
    /// its gamma is gamma_limit.
    pub fn at_limit_order(mut self) -> Self {
        self.q_order = self.steady_state.limit_order(self.horizon);
        // gamma_limit is the first LP's optimum: no second stage
        self.then = None;
        self
    }

    /// Names the LP this point assembles on `plant`: two points with the
    /// same fingerprint on plants with the same fingerprint have the same
    /// LP, hence the same answer. A settle time enters the LP only through
    /// its settle sample `floor(t_s / h + 1e-9)` (docs/conventions.md §4), so it is
    /// replaced by that sample first (0.3 and 0.30000000000000004 s at
    /// h = 0.05 are one LP); every other field, and every number of the
    /// plant (its matrices, sample time, outputs), counts bit for bit (its
    /// shortest round-trip decimal, `Debug`): the designs of two plant
    /// values never share an LP. 128 bits of two independent SipHash runs
    /// over that text: a collision among 10^6 points has probability about
    /// 10^-27.
    pub fn lp_fingerprint(&self, plant: &GeneralizedPlant) -> u128 {
        use std::hash::{DefaultHasher, Hasher};
        let sample_time = plant.sample_time;
        let mut p = self.clone();
        for (_, b) in p.bounds.iter_mut() {
            if let BoundSpec::Reject {
                settling: Some(s), ..
            } = b
            {
                s.settle_time = super::bounds::settle_sample(s.settle_time, sample_time) as f64;
            }
        }
        let text = format!("{p:?} on {plant:?}");
        let hash = |salt: u8| {
            let mut h = DefaultHasher::new();
            h.write_u8(salt);
            h.write(text.as_bytes());
            h.finish()
        };
        ((hash(1) as u128) << 64) | hash(2) as u128
    }
}

/// gamma_limit: gamma at m* ([`DesignPoint::at_limit_order`]) with the
/// design's bounds, certified to [`CERTIFIED`] like every design's gamma
/// and reported as the certificate's dual bound: a lower bound on what any
/// stable Q of any order achieves, hence never above the gamma of any
/// design with the same bounds (whose gamma is a feasible point's). None
/// when its LP gives no certified optimum.
pub fn limit_gamma(prep: &PreparedPlant, point: DesignPoint, solver: Solver) -> Option<f64> {
    limit_bounds(prep, point, solver).map(|(lower, _)| lower)
}

/// [`limit_gamma`] with the m* LP's gamma (a feasible point's): the
/// proven bound and the upper side of its certificate.
pub fn limit_bounds(
    prep: &PreparedPlant,
    point: DesignPoint,
    solver: Solver,
) -> Option<(f64, f64)> {
    let opts = SolveOptions::new(solver).with_dual_bound();
    let r = solve_design(prep, &point.at_limit_order(), &opts).ok()?;
    (r.status == SolveStatus::Solved).then_some((r.gamma_lower?, r.gamma?))
}

/// A pair's part in the optimum.
#[derive(Debug, Clone, PartialEq)]
pub struct PairDual {
    pub pair: Pair,
    /// Sum of the dual variables of the pair's rows.
    pub dual_mass: f64,
    /// `sum z_i |b_i - d_i|` over the pair's rows: the shares of all pairs
    /// add up to 1 at an optimum (dual feasibility for the gamma column).
    pub dual_share: f64,
    /// The pair limits gamma (the thesis's "critical bounds").
    pub binding: bool,
    /// The pair's peak rows (docs/conventions.md §6) limit gamma: some of
    /// them carry a dual above 1e-6 of the duals' total. False without
    /// peak rows in the LP (none generated, or no peak bound).
    pub peak_binding: bool,
}

/// The solved LP of one design.
#[derive(Debug, Clone)]
pub struct DesignResult {
    pub status: SolveStatus,
    pub gamma: Option<f64>,
    /// solved and gamma <= 1 + FEASIBILITY_TOL.
    pub feasible: bool,
    pub q: Vec<f64>,
    pub iterations: u32,
    /// Rows of the LP: every step row and every peak row (docs/conventions.md §10).
    pub lp_rows: usize,
    /// The design's peak bounds as LP rows (docs/conventions.md §10), in the order of
    /// [`DesignPoint::peaks`].
    pub peak_rows: Vec<PeakRows>,
    /// Peak rows in the last round of constraint generation, and the LPs
    /// it solved (0 and 0 without peak bounds).
    pub peak_rows_used: usize,
    pub peak_rounds: usize,
    pub lp_variables: usize,
    pub pairs: Vec<PairDual>,
    /// Expanded bounds, in the order of [`DesignPoint::bounds`].
    pub expanded: Vec<PairBounds>,
    pub notes: Vec<String>,
    /// Set when the status is `invalid_spec`.
    pub invalid: Option<(Pair, BoundIssue)>,
    /// Which solver path answered.
    pub solved_by: SolvedBy,
    /// An optimal basis of the LP (row indices), when asked for
    /// ([`WarmStart`]) and found: it starts the design's neighbours.
    pub basis: Option<Vec<usize>>,
    /// The certificate's dual bound on the LP's optimum (weak duality, at
    /// most `gamma`, within the certified width of it), when asked for
    /// ([`SolveOptions::dual_bound`]) and solved.
    pub gamma_lower: Option<f64>,
    /// The second LP's answer (docs/conventions.md §13), when the point
    /// asks for one and the first LP is solved. When it is solved, `q` is
    /// its controller (gamma stays the first LP's optimum).
    pub then: Option<SecondStageResult>,
}

impl DesignResult {
    /// A design not solved (yet): no LP answer, status `invalid_spec`
    /// until one is; `n_var` LP variables (the taps and gamma).
    fn unsolved(n_var: usize) -> Self {
        Self {
            status: SolveStatus::InvalidSpec,
            gamma: None,
            feasible: false,
            q: Vec::new(),
            iterations: 0,
            lp_rows: 0,
            peak_rows: Vec::new(),
            peak_rows_used: 0,
            peak_rounds: 0,
            lp_variables: n_var,
            pairs: Vec::new(),
            expanded: Vec::new(),
            notes: Vec::new(),
            invalid: None,
            solved_by: SolvedBy::Clarabel,
            basis: None,
            gamma_lower: None,
            then: None,
        }
    }

    pub fn binding(&self) -> Vec<Pair> {
        self.pairs
            .iter()
            .filter(|p| p.binding)
            .map(|p| p.pair)
            .collect()
    }
}

/// Checks a design point's bounds, and that each settle time falls within
/// the horizon at `sample_time`; the first problem found, with its pair.
pub fn check_bounds(point: &DesignPoint, sample_time: f64) -> Result<(), (Pair, BoundIssue)> {
    for (pair, spec) in &point.bounds {
        spec.validate(point.horizon).map_err(|e| (*pair, e))?;
        spec.validate_settling(point.horizon, sample_time)
            .map_err(|e| (*pair, e))?;
    }
    Ok(())
}

/// Checks a design point's peak bounds for sample time h and its
/// frequency grid (F >= 2, p >= 3; field `frequencies`,
/// `polygon_sides`); the first problem found, with its pair.
pub fn check_peaks(point: &DesignPoint, h: f64) -> Result<(), (Pair, BoundIssue)> {
    for (pair, pk) in &point.peaks {
        pk.validate(h).map_err(|e| (*pair, e))?;
        let grid = point.frequency_grid;
        let bad = |field, message: String| {
            Err((
                *pair,
                BoundIssue {
                    field,
                    message,
                    invalid_spec: false,
                },
            ))
        };
        if grid.frequencies < 2 {
            return bad(
                "frequencies",
                format!("expected at least 2, got {}", grid.frequencies),
            );
        }
        if grid.polygon_sides < 3 {
            return bad(
                "polygon_sides",
                format!("expected at least 3, got {}", grid.polygon_sides),
            );
        }
    }
    Ok(())
}

/// The certificate width (relative, [`LpProblem::solve_to`]) every design
/// LP and every m* LP (gamma_limit) is solved to.
pub use super::lp::CERTIFIED;
pub use super::lp::solve::{LpAnswer, LpRequest, LpStart, SolvedBy, Solver, WarmStart};

/// A solved design's optimal bases, for its warm-start children: its
/// design LP's ([`DesignResult::basis`]) and its second LP's
/// ([`SecondStageResult::basis`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DesignBases {
    pub design: Option<Vec<usize>>,
    pub then: Option<Vec<usize>>,
}

impl DesignResult {
    /// The design's optimal bases, taken out of the result.
    pub fn take_bases(&mut self) -> DesignBases {
        DesignBases {
            design: self.basis.take(),
            then: self.then.as_mut().and_then(|t| t.basis.take()),
        }
    }
}

/// The bases that start one design: its warm predecessors' (in order),
/// for the design LP and for the second stage.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct WarmBases {
    pub design: Vec<Vec<usize>>,
    pub then: Vec<Vec<usize>>,
}

/// How one design's LP is solved ([`solve_design`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveOptions<'a> {
    /// The certificate width accepted (relative): [`CERTIFIED`].
    pub certified: f64,
    pub solver: Solver,
    /// Where the fast solver starts (clarabel ignores it).
    pub warm: WarmStart<'a>,
    /// Where the fast solver starts the second stage (docs/conventions.md
    /// §13): the first of these optimal bases of neighbouring designs'
    /// second LPs ([`SecondStageResult::basis`]); cold when empty or when
    /// it fails.
    pub then_warm: &'a [Vec<usize>],
    /// Also the LP's dual bound ([`DesignResult::gamma_lower`]).
    pub dual_bound: bool,
}

impl Default for SolveOptions<'_> {
    fn default() -> Self {
        Self::new(Solver::default())
    }
}

impl<'a> SolveOptions<'a> {
    /// `solver`, certified to [`CERTIFIED`], cold, no dual bound.
    pub fn new(solver: Solver) -> Self {
        Self {
            certified: CERTIFIED,
            solver,
            warm: WarmStart::Off,
            then_warm: &[],
            dual_bound: false,
        }
    }

    /// clarabel, the reference.
    pub fn reference() -> Self {
        Self::new(Solver::Clarabel)
    }

    /// Starting from `warm`.
    pub fn warm<'b>(self, warm: WarmStart<'b>) -> SolveOptions<'b>
    where
        'a: 'b,
    {
        SolveOptions {
            certified: self.certified,
            solver: self.solver,
            warm,
            then_warm: self.then_warm,
            dual_bound: self.dual_bound,
        }
    }

    /// The first LP from `warm`'s first basis that works and the second
    /// stage from `warm.then`'s ([`WarmBases`]), on the fast path.
    pub fn warm_from<'b>(self, warm: &'b WarmBases) -> SolveOptions<'b>
    where
        'a: 'b,
    {
        let from = match (self.solver, warm.design.is_empty()) {
            (Solver::Clarabel, _) => WarmStart::Off,
            (Solver::Fast, false) => WarmStart::FromFirst(&warm.design),
            (Solver::Fast, true) => WarmStart::Root,
        };
        SolveOptions {
            then_warm: &warm.then,
            ..self.warm(from)
        }
    }

    /// With the dual bound.
    pub fn with_dual_bound(self) -> Self {
        Self {
            dual_bound: true,
            ..self
        }
    }
}

impl Solver {
    pub fn name(&self) -> &'static str {
        match self {
            Self::Clarabel => "clarabel",
            Self::Fast => "fast",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "clarabel" => Some(Self::Clarabel),
            "fast" => Some(Self::Fast),
            _ => None,
        }
    }
}

/// The most LP columns (Q order + 2) for which the fast solver starts from
/// a neighbour's basis; above, its pivots (O(m k) each, more of them on the
/// larger, more degenerate LPs) cost more than the interior point. Measured
/// on the shipped grids (design_lp thread-seconds, one thread; 2.4 s on
/// the tank without warm starts): no limit 3.5 s (tank), 24: 1.7 s, 16:
/// 1.9 s; the mass-spring's LPs have at most 21 columns.
pub const WARM_COLUMNS: usize = 24;

/// The floor, relative to their means, of the slacks and duals that start
/// a wide LP's constraint-generation round from the round before
/// ([`IpmState::extended_to`]).
pub const ROUND_START_FLOOR: f64 = 0.1;

/// The step LP of a design point, without peak rows (2-19..2-21): its
/// bounds expanded over the horizon and assembled at its Q order, as
/// [`solve_design`] assembles it (for probes and tests that examine one
/// LP). Errors as [`LpProblem::assemble`].
pub fn step_lp(prep: &PreparedPlant, point: &DesignPoint) -> Result<LpProblem, CoreError> {
    let expanded: Vec<PairBounds> = point
        .bounds
        .iter()
        .map(|(p, s)| s.expand(*p, point.horizon, prep.plant.sample_time))
        .collect();
    LpProblem::assemble(
        &prep.markov,
        &expanded,
        point.q_order,
        point.horizon,
        point.steady_state,
    )
}

/// Solves one design on a prepared plant (whose Markov data must reach the
/// design's last constrained sample): the bound rows (2-19..2-21), the LP
/// over [q; gamma] (2-22), solved and certified as `opts` says. The answer
/// is a function of (design, options) alone.
pub fn solve_design(
    prep: &PreparedPlant,
    point: &DesignPoint,
    opts: &SolveOptions<'_>,
) -> Result<DesignResult, CoreError> {
    let SolveOptions {
        certified,
        solver,
        warm,
        then_warm,
        dual_bound,
    } = *opts;
    let n_var = prep.plant.q_entries() * (point.q_order + 1) + 1;
    let mut result = DesignResult::unsolved(n_var);
    if let Err(e) = check_bounds(point, prep.plant.sample_time) {
        if !e.1.invalid_spec {
            return Err(CoreError::Spec(format!(
                "{}: {}: {}",
                e.0.label(&prep.plant.names),
                e.1.field,
                e.1.message
            )));
        }
        result.invalid = Some(e);
        return Ok(result);
    }
    let h = prep.plant.sample_time;
    check_peaks(point, h).map_err(|(pair, e)| {
        CoreError::Spec(format!(
            "{}: {}: {}",
            pair.label(&prep.plant.names),
            e.field,
            e.message
        ))
    })?;
    result.expanded = point
        .bounds
        .iter()
        .map(|(p, s)| s.expand(*p, point.horizon, h))
        .collect();
    for pb in &result.expanded {
        for note in &pb.notes {
            result
                .notes
                .push(format!("{}: {note}", pb.pair.label(&prep.plant.names)));
        }
    }
    let lp = LpProblem::assemble(
        &prep.markov,
        &result.expanded,
        point.q_order,
        point.horizon,
        point.steady_state,
    )?;
    let peaks = prep.peak_rows(point);
    // the second stage starts from the step rows and the peak rows the
    // first LP needed
    let step = point.then.as_ref().map(|_| lp.clone());
    let mut first_rows: Vec<usize> = Vec::new();
    let warm = if n_var > WARM_COLUMNS {
        WarmStart::Off
    } else {
        warm
    };
    let (lp, sol) = if peaks.is_empty() {
        result.lp_rows = lp.n_rows();
        let a = lp.solve(LpRequest::warm(solver, certified, warm));
        result.solved_by = a.solved_by;
        result.basis = a.basis;
        (lp, a.solution)
    } else {
        let (lp, sol, rows) = solve_with_peak_rows(
            prep,
            point,
            lp,
            peaks,
            (solver, certified, warm),
            &mut result,
        )?;
        first_rows = rows;
        (lp, sol)
    };
    result.status = sol.status;
    result.iterations = sol.iterations;
    result.gamma = sol.gamma;
    result.feasible =
        sol.status == SolveStatus::Solved && sol.gamma.is_some_and(|g| g <= 1.0 + FEASIBILITY_TOL);
    if dual_bound && sol.status == SolveStatus::Solved {
        result.gamma_lower = dual_lower_bound(&lp, &sol, certified);
    }
    result.q = sol.q.clone();
    if sol.status == SolveStatus::Solved {
        result.pairs = pair_duals(point, &lp, &sol);
    }
    if let (Some(then), Some(step), Some(gamma)) = (&point.then, &step, result.gamma)
        && result.status == SolveStatus::Solved
        && (then.scope == StageScope::Every || result.feasible)
    {
        let first = FirstLp {
            result: &result,
            gamma,
            rows: &first_rows,
            duals: &sol.duals,
        };
        let (stage, q) = solve_second_stage(
            prep,
            point,
            then,
            step,
            &first,
            then_warm.first().map(Vec::as_slice),
            (solver, certified),
        );
        if let Some(q) = q {
            result.q = q;
        }
        result.then = Some(stage);
    }
    Ok(result)
}

/// The first LP of a design with peak rows, by constraint generation
/// (docs/conventions.md §6): each round from the previous round's optimal
/// basis where the fast path keeps one (up to WARM_COLUMNS; above, rounds
/// of interior points: at m* each from the round before's iterate,
/// otherwise cold). Fills `result`'s row counts, rounds, peak rows, basis
/// and the path of the round that answered; returns the last round's LP,
/// its solution and the peak rows it kept.
fn solve_with_peak_rows(
    prep: &PreparedPlant,
    point: &DesignPoint,
    lp: LpProblem,
    peaks: Vec<PeakRows>,
    (solver, certified, warm): (Solver, f64, WarmStart<'_>),
    result: &mut DesignResult,
) -> Result<(LpProblem, LpSolution, Vec<usize>), CoreError> {
    let n_var = result.lp_variables;
    // previous round's optimal basis where the fast path keeps one
    // (up to WARM_COLUMNS; above, rounds of interior points: at m*
    // each from the round before's iterate, otherwise cold)
    let mut last_by = SolvedBy::default();
    // the rounds of an LP with more taps than the horizon has samples
    // (gamma_limit's m*: no tail to screen) on the fast path: interior
    // points, each from the previous round's last iterate
    // (IpmState::extended_to)
    let mut interior: Option<IpmState> = None;
    let mut round = |l: &LpProblem, basis: Option<&[usize]>| {
        if solver == Solver::Fast
            && l.n_var > WARM_COLUMNS
            && l.n_var - 2 > l.horizon
            && basis.is_none()
        {
            let start = interior
                .as_ref()
                .and_then(|st| st.extended_to(&l.dense(), ROUND_START_FLOOR));
            let a = l.solve(LpRequest {
                solver,
                certified,
                start: LpStart::Iterate(start),
            });
            interior = a.iterate;
            last_by = a.solved_by;
            return (a.solution, None);
        }
        let from = match basis {
            Some(b) => WarmStart::From(b),
            None if l.n_var > WARM_COLUMNS => WarmStart::Off,
            None => WarmStart::Root,
        };
        let a = l.solve(LpRequest::warm(solver, certified, from));
        last_by = a.solved_by;
        (a.solution, a.basis)
    };
    let start = match warm {
        WarmStart::From(b) => Some(b),
        WarmStart::FromFirst(bases) => bases.first().map(Vec::as_slice),
        _ => None,
    };
    // a wide LP (above WARM_COLUMNS, e.g. gamma_limit's m*) starts with
    // the peak rows that the same bounds at Q order WARM_COLUMNS - 2
    // needed (on the fast path, rounds of the dual simplex): the active
    // frequencies move little with the order. Measured on every 7th
    // robustness cell's m* LP (probes/peak_probe, two alternating
    // runs): rounds median 7 -> 4, time 219 and 210 ms -> 190 and 127 ms
    let rows = if n_var > WARM_COLUMNS && start.is_none() {
        LpProblem::assemble(
            &prep.markov,
            &result.expanded,
            WARM_COLUMNS - 2,
            point.horizon,
            point.steady_state,
        )?
        .solve_generated(&peaks, None, &mut round)
        .rows
    } else {
        Vec::new()
    };
    let generated = lp.solve_generated_with(&peaks, start, &rows, &mut round);
    if warm != WarmStart::Off {
        result.basis = generated.basis.clone();
    }
    result.lp_rows = generated.full_rows;
    result.peak_rounds = generated.rounds;
    result.peak_rows_used = generated.lp.n_rows() - lp.n_rows();
    // the path of the round that answered
    result.solved_by = last_by;
    result.peak_rows = peaks;
    Ok((generated.lp, generated.solution, generated.rows))
}

/// The proven lower bound of a solved first LP's gamma (docs/conventions.md
/// §7), capped at gamma, or None where none is proven: from the solution's
/// duals; where that is wider than `certified`, the best of it, its
/// polished vertex's basis duals, the dense interior point's corrected
/// duals and an answer certified by its own duals
/// ([`LpProblem::solve_bound`]).
fn dual_lower_bound(lp: &LpProblem, sol: &LpSolution, certified: f64) -> Option<f64> {
    let bound = |sol: &LpSolution| {
        let mut x = sol.q.clone();
        x.extend(sol.gamma);
        lp.proven_bound(&x, &sol.duals)
            .zip(sol.gamma)
            .map(|(lower, g)| lower.min(g))
    };
    let mut lower = bound(sol);
    let wide = |lower: Option<f64>| match (lower, sol.gamma) {
        (Some(lo), Some(g)) => (g - lo) > certified * lo.abs().max(1.0),
        _ => true,
    };
    // the polished vertex's basis duals: a basis the proof can use as it
    // is, where the answer's duals (an interior point's) give none or a
    // wide one
    if wide(lower)
        && let Some(g) = sol.gamma
    {
        let mut x = sol.q.clone();
        x.push(g);
        if let Some(lo) = lp
            .polished_vertex(&x, &sol.duals)
            .and_then(|v| lp.proven_bound(&v.x, &v.z))
            && lower.is_none_or(|l| lo > l)
        {
            lower = Some(lo.min(g));
        }
    }
    // multipliers from the dense interior point, corrected to
    // stationarity: another basis for the proof where the answer's (a
    // clarabel run's) order their rows badly
    if wide(lower)
        && let Some(g) = sol.gamma
        && let Some(p) = lp.dense().interior_point(1e-9, 1e-14, 80)
    {
        let z = lp.correct_duals(&p.z).unwrap_or(p.z);
        if let Some(lo) = lp.proven_bound(&p.x, &z)
            && lower.is_none_or(|l| lo > l)
        {
            lower = Some(lo.min(g));
        }
    }
    if wide(lower) {
        let again = lp
            .solve(LpRequest {
                solver: Solver::Clarabel,
                certified,
                start: LpStart::DualBound,
            })
            .solution;
        if again.status == SolveStatus::Solved
            && let Some(lo) = bound(&again)
            && lower.is_none_or(|l| lo > l)
        {
            lower = Some(lo.min(sol.gamma.unwrap_or(lo)));
        }
    }
    lower
}

/// Each bounded pair's share of a solved LP's duals, and whether its
/// bounds bind (summary.json's `binding`, designs.csv's `binding`).
fn pair_duals(point: &DesignPoint, lp: &LpProblem, sol: &LpSolution) -> Vec<PairDual> {
    let mut mass = vec![0.0; point.bounds.len()];
    let mut share = vec![0.0; point.bounds.len()];
    let mut hard = vec![0.0f64; point.bounds.len()];
    let mut peak = vec![0.0f64; point.bounds.len()];
    for (meta, z) in lp.meta.iter().zip(&sol.duals) {
        let z = z.max(0.0);
        if let RowKind::Peak { .. } = meta.kind {
            peak[meta.pair] = peak[meta.pair].max(z);
        }
        let width = (meta.bound.bound - meta.bound.desired).abs();
        mass[meta.pair] += z;
        share[meta.pair] += z * width;
        if width == 0.0 {
            hard[meta.pair] = hard[meta.pair].max(z);
        }
    }
    let total: f64 = mass.iter().sum::<f64>().max(1.0);
    point
        .bounds
        .iter()
        .enumerate()
        .map(|(i, (pair, _))| PairDual {
            pair: *pair,
            dual_mass: mass[i],
            dual_share: share[i],
            binding: share[i] > 1e-6 || hard[i] > 1e-6 * total,
            peak_binding: peak[i] > 1e-6 * total,
        })
        .collect()
}

/// The first LP's answer, as the second stage starts from it: the design,
/// its gamma*, the peak rows its last round kept and its duals.
#[derive(Clone, Copy)]
struct FirstLp<'a> {
    result: &'a DesignResult,
    gamma: f64,
    rows: &'a [usize],
    duals: &'a [f64],
}

/// The second LP of a solved design (docs/conventions.md §13): the step
/// LP `step` with gamma fixed at the cap ([`capped_lp`]), the first LP's
/// peak bounds, and the t rows of every pair of `then`, by constraint
/// generation from the peak rows the first LP needed (`first_rows`) and
/// every side at the frequency where each pair's |H| of the first
/// answer is largest (which bounds t from the first round). Returns the
/// stage's record and, when solved, its taps.
fn solve_second_stage(
    prep: &PreparedPlant,
    point: &DesignPoint,
    then: &SecondStage,
    step: &LpProblem,
    first_lp: &FirstLp<'_>,
    start: Option<&[usize]>,
    (solver, certified): (Solver, f64),
) -> (SecondStageResult, Option<Vec<f64>>) {
    let FirstLp {
        result: first,
        gamma,
        rows: first_rows,
        duals: first_duals,
    } = *first_lp;
    let h = prep.plant.sample_time;
    let cap = then.cap.cap(gamma);
    let lp = capped_lp(step, cap);
    let mut peaks = first.peak_rows.clone();
    let n_fixed = peaks.len();
    for (j, pair) in then.pairs.iter().enumerate() {
        let index = point
            .bounds
            .iter()
            .position(|(p, _)| p == pair)
            .unwrap_or(point.bounds.len() + j);
        let data = prep.peak_cache.get(
            &prep.qparam,
            h,
            *pair,
            point.frequency_grid,
            (0.0, std::f64::consts::PI / h),
        );
        peaks.push(peak_variable_rows(
            index,
            point.frequency_grid.polygon_sides,
            data,
        ));
    }
    let n_step = lp.n_rows();
    let mut rows = first_rows.to_vec();
    for (k, pk) in peaks.iter().enumerate().skip(n_fixed) {
        let hq = pk.data.h_all(&first.q);
        let nf = hq.len();
        let f = (0..nf)
            .max_by(|&a, &b| hq[a].norm().total_cmp(&hq[b].norm()))
            .unwrap_or(0);
        for i in 0..pk.sides {
            rows.push(super::lp::peak::full_row_index(&peaks, n_step, (k, f, i)));
        }
    }
    let first_q = &first.q;
    let mut first_round = true;
    let start = start.filter(|_| solver == Solver::Fast);
    let generated = lp.solve_generated_with(&peaks, start, &rows, |l, basis| {
        let first = std::mem::take(&mut first_round);
        // the fast path: each round by the simplex method, the first from
        // the first LP's optimum (q*, t at q*) whose duals pick the basis,
        // the others from the round before's basis (dual feasible: rows
        // only join); a round without a basis by clarabel, with the
        // polish's basis for the next. The fast path's interior point
        // stalls on these LPs (a thin interior where the cap is near
        // gamma*; a first round whose t* = 0 lies on a face of optima).
        let point =
            (solver == Solver::Fast && first).then(|| first_stage_start(l, first_q, first_duals));
        let a = l.solve(LpRequest {
            solver,
            certified,
            start: LpStart::Simplex {
                basis,
                point: point.as_ref().map(|(x, z)| (x.as_slice(), z.as_slice())),
                pivots: 8 * l.n_var + 100,
            },
        });
        (a.solution, a.basis)
    });
    let sol = generated.solution;
    let solved = sol.status == SolveStatus::Solved;
    // a cap within the bounds keeps them: the reported taps meet the step
    // rows at 1 (docs/conventions.md §13), pulled toward the first LP's
    // where the answer misses by its tolerance
    let mut taps = solved.then(|| sol.q.clone());
    let mut peak = if solved { sol.gamma } else { None };
    let mut pull = 0.0;
    if let Some((q, l)) = taps
        .as_deref()
        .filter(|_| cap <= 1.0)
        .and_then(|q| pull_within(step, q, first_q, 1.0))
        .filter(|(_, l)| *l > 0.0)
    {
        peak = peaks[n_fixed..]
            .iter()
            .map(|pk| least_t(pk, &q))
            .reduce(f64::max);
        taps = Some(q);
        pull = l;
    }
    let stage = SecondStageResult {
        // the first LP's answer meets every row at the cap: a second LP
        // said infeasible is a solver's failure at its tolerance (seen at
        // gamma* = 1537, where the cap's room is 1.5e-6), not a fact
        status: match sol.status {
            SolveStatus::Infeasible => SolveStatus::Numerical,
            s => s,
        },
        cap,
        peak,
        gamma: taps.as_deref().and_then(|q| gamma_of(step, q)),
        pull,
        first_q: first.q.clone(),
        rows: generated.lp.n_rows() - n_step,
        full_rows: generated.full_rows - n_step,
        rounds: generated.rounds,
        basis: generated.basis.clone(),
    };
    (stage, taps)
}

/// A start for the second LP `l` at the first LP's optimum: x = (q*, t)
/// with t the least that meets `l`'s t rows at q*; z the first LP's duals
/// on the rows the two LPs share (the step rows and the first LP's peak
/// rows, in the same order), 0 on the t rows.
fn first_stage_start(l: &LpProblem, q: &[f64], duals: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let n = l.n_var;
    let t = (0..l.n_rows())
        .filter_map(|i| {
            let r = l.row(i);
            (r[n - 1] < 0.0).then(|| {
                let ax: f64 = r[..n - 1].iter().zip(q).map(|(a, v)| a * v).sum();
                (ax - l.b[i]) / -r[n - 1]
            })
        })
        .fold(0.0f64, f64::max);
    let mut x = q.to_vec();
    x.push(t);
    let mut z = duals.to_vec();
    z.resize(l.n_rows(), 0.0);
    (x, z)
}

/// One pair's behaviour beyond the horizon.
#[derive(Debug, Clone, PartialEq)]
pub struct PairTail {
    pub pair: Pair,
    /// Closed-loop DC gain of the pair (its final value for a unit step).
    pub final_value: f64,
    /// The desired value at N, if the pair has one.
    pub desired: Option<f64>,
    /// Final value within the bounds in force at N.
    pub final_in_bounds: bool,
    /// Largest excursion outside the bounds in force at N over samples
    /// N+1 ..= 3N and at the final value (0 when inside).
    pub tail_max_violation: f64,
}

/// Independent check of a solved design by time simulation.
#[derive(Debug, Clone)]
pub struct Verification {
    pub controller: Controller,
    /// Samples simulated: 0 ..= max(3N, last constrained sample).
    pub samples: usize,
    /// Simulated responses `[pair index in DesignPoint::bounds][k]`.
    pub responses: Vec<Vec<f64>>,
    /// max |simulated - LP-predicted| over every pair (constrained or not)
    /// and every sample the LP sees (0..=N, or ..=tail in `held`).
    pub max_prediction_error: f64,
    pub poles: ClosedLoopPoles,
    pub tails: Vec<PairTail>,
    /// Every constrained pair stays in the bounds in force at N over
    /// N+1 ..= 3N and at its final value.
    pub tail_ok: bool,
}

/// Whether the response value `s` keeps a pair's bounds in force at N,
/// to 1e-6 relative (the tail check of [`verify`] and [`verify_tail`]).
pub fn within_at_horizon(pb: &PairBounds, s: f64) -> bool {
    pb.at_horizon.iter().all(|b| {
        let over = match b.side {
            Side::Upper => s - b.bound,
            Side::Lower => b.bound - s,
        };
        over <= 1e-6 * b.bound.abs().max(1.0)
    })
}

/// What a sweep row reports of [`verify`], from the closed-loop Markov
/// data instead of a simulation: `(tail_ok, controller_order)`.
///
/// The responses beyond the horizon are `step_w(k) + sum_l step_r(k-l) q_l`
/// (2-11: T11 + T12 Q T21, whose Markov data the LP was built from) on
/// N+1 ..= 3N, the final values `W(1) + R(1) Q(1)`; `tail_ok` and the
/// tolerance ([`within_at_horizon`]) are [`verify`]'s, the controller
/// order is the recovered controller's (plant order + ny·m, 2-14). The two
/// agree on every cell of the shipped grids (tests/warm_start.rs); the
/// simulation itself (and the poles) stay with `qsweep design`.
/// O(pairs N m) per design. None when the design is unsolved, or when the
/// Markov data stops before 3N (the caller simulates).
pub fn verify_tail(
    prep: &PreparedPlant,
    point: &DesignPoint,
    result: &DesignResult,
) -> Option<(bool, usize)> {
    let q = &result.q;
    let n = point.horizon;
    if q.is_empty() || prep.markov.len <= 3 * n.max(1) {
        return None;
    }
    let ok = result.expanded.iter().all(|pb| {
        let pm = prep.markov.pair(pb.pair.output, pb.pair.input);
        let final_value = pm.final_value(q);
        final_value.is_finite()
            && within_at_horizon(pb, final_value)
            && (n + 1..=3 * n.max(1)).all(|k| within_at_horizon(pb, pm.step_response(q, k)))
    });
    let nq = prep.plant.q_entries();
    Some((ok, prep.plant.order() + prep.plant.ny * (q.len() / nq - 1)))
}

/// docs/conventions.md §8's criterion for a solved design: its own LP rows (the
/// expanded bounds, the mode's final and held rows, the peak rows), its
/// gamma and the
/// tolerance. None without a gamma.
pub fn reduction_criterion<'a>(
    prep: &'a PreparedPlant,
    point: &DesignPoint,
    result: &'a DesignResult,
    tolerance: f64,
) -> Option<ReductionCriterion<'a>> {
    Some(ReductionCriterion {
        plant: &prep.plant,
        bounds: &result.expanded,
        horizon: point.horizon,
        mode: point.steady_state,
        peaks: &result.peak_rows,
        // the optimum gamma*, also for a second stage's controller (whose
        // own gamma sits at the cap: docs/conventions.md §13): a reduced
        // controller is measured against the optimum, not the cap
        gamma: result.gamma?,
        tolerance,
        every_pole: false,
    })
}

/// The controller of a solved design (2-14) reduced by docs/conventions.md §8
/// ([`reduce`]): None when the design has no Q or gamma. `every_pole`:
/// [`ReductionCriterion::every_pole`].
pub fn reduce_design(
    prep: &PreparedPlant,
    point: &DesignPoint,
    result: &DesignResult,
    tolerance: f64,
    every_pole: bool,
) -> Option<Result<Reduction, CoreError>> {
    if result.q.is_empty() || result.status != SolveStatus::Solved {
        return None;
    }
    let criterion = ReductionCriterion {
        every_pole,
        ..reduction_criterion(prep, point, result, tolerance)?
    };
    let c = Controller::recover(&prep.plant, &prep.stabilizer, &result.q);
    Some(reduce(&c.sys, &criterion))
}

/// Recovers the controller of a solved design and simulates the closed loop.
pub fn verify(
    prep: &PreparedPlant,
    point: &DesignPoint,
    result: &DesignResult,
) -> Option<Verification> {
    if result.q.is_empty() {
        return None;
    }
    let g = &prep.plant;
    let controller = Controller::recover(g, &prep.stabilizer, &result.q);
    let n = point.horizon;
    let last = point.steady_state.last_sample(n);
    let samples = (3 * n).max(last) + 1;
    let sim = simulate_steps(g, &controller, samples);
    let q = &result.q;
    let mut max_err: f64 = 0.0;
    #[allow(clippy::needless_range_loop)] // k, i, j index three structures at once
    for i in 0..g.nz() {
        for j in 0..g.nw() {
            let pm = prep.markov.pair(i, j);
            for k in 0..=last.min(prep.markov.len - 1) {
                max_err = max_err.max((sim[j][k][i] - pm.step_response(q, k)).abs());
            }
        }
    }
    let dc = closed_loop_dc(g, &controller);
    let responses: Vec<Vec<f64>> = point
        .bounds
        .iter()
        .map(|(p, _)| sim[p.input].iter().map(|z| z[p.output]).collect())
        .collect();
    let mut tails = Vec::new();
    for (pb, resp) in result.expanded.iter().zip(&responses) {
        let p = pb.pair;
        let final_value = dc.as_ref().map_or(f64::NAN, |d| d[(p.output, p.input)]);
        let excess = |s: f64| -> f64 {
            pb.at_horizon
                .iter()
                .map(|b| match b.side {
                    Side::Upper => s - b.bound,
                    Side::Lower => b.bound - s,
                })
                .fold(0.0, f64::max)
        };
        let tol = |s: f64| within_at_horizon(pb, s);
        let final_excess = if final_value.is_finite() {
            excess(final_value)
        } else {
            f64::INFINITY
        };
        let tail_excess = resp[n + 1..=3 * n.max(1)]
            .iter()
            .map(|s| excess(*s))
            .fold(0.0, f64::max);
        let in_tail = resp[n + 1..=3 * n.max(1)].iter().all(|s| tol(*s));
        tails.push((
            PairTail {
                pair: p,
                final_value,
                desired: pb.desired,
                final_in_bounds: final_value.is_finite() && tol(final_value),
                tail_max_violation: tail_excess.max(final_excess),
            },
            in_tail,
        ));
    }
    let tail_ok = tails
        .iter()
        .all(|(t, in_tail)| *in_tail && t.final_in_bounds);
    Some(Verification {
        poles: closed_loop_poles(g, &controller),
        controller,
        samples,
        responses,
        max_prediction_error: max_err,
        tails: tails.into_iter().map(|(t, _)| t).collect(),
        tail_ok,
    })
}

/// The bounds an LP constrains at one sample of one pair.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ConstrainedBound {
    pub lower: Option<f64>,
    pub upper: Option<f64>,
    pub desired: Option<f64>,
}

/// Which rows a design's LP holds, for reports: per pair (in the order of
/// [`DesignPoint::bounds`]) and sample the tightest lower and upper bound the
/// LP constrains, including the held tail.
pub fn constrained_bounds(
    result: &DesignResult,
    point: &DesignPoint,
    samples: usize,
) -> Vec<Vec<ConstrainedBound>> {
    let last = point.steady_state.last_sample(point.horizon);
    result
        .expanded
        .iter()
        .map(|pb| {
            let mut v = vec![ConstrainedBound::default(); samples];
            let mut put = |k: usize, side: Side, b: f64, d: f64| {
                if let Some(e) = v.get_mut(k) {
                    match side {
                        Side::Upper => e.upper = Some(e.upper.map_or(b, |u| u.min(b))),
                        Side::Lower => e.lower = Some(e.lower.map_or(b, |l| l.max(b))),
                    }
                    e.desired = Some(d);
                }
            };
            for r in &pb.rows {
                put(r.k, r.side, r.bound, r.desired);
            }
            if matches!(point.steady_state, SteadyState::Held { .. }) {
                for k in point.horizon + 1..=last {
                    for r in &pb.at_horizon {
                        put(k, r.side, r.bound, r.desired);
                    }
                }
            }
            v
        })
        .collect()
}
