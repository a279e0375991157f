//! `qsweep design`: one design solved, verified and written out
//! (summary.json, responses.csv, controller.json).

mod files;
pub mod from;
mod summary;
mod text;

pub use text::margins_text;

use crate::records::files::write_temp;
use crate::records::format::fmt_num;
use std::path::{Path, PathBuf};

use thiserror::Error;

use crate::core::baseline::{BaselineResult, evaluate, pid, state_feedback, state_feedback_gains};
use crate::core::design::{
    DesignPoint, DesignResult, PreparedPlant, SolveOptions, SolvedBy, Solver, Verification,
    constrained_bounds, limit_bounds, reduce_design, reduction_criterion, solve_design, verify,
};
use crate::core::frequency::PairFrequency;
use crate::core::lp::SolveStatus;
use crate::core::lp::certificate::certificate_width;
use crate::core::margins::{Margins, fragility, margins_of_loop};
use crate::core::plant::ChannelNames;
use crate::core::qparam::StabilizerKind;
use crate::core::reduction::{OrderTrial, Reduction};
use crate::core::second_stage::CAP_ROOM;
use crate::plot::responses::ResponsesFigure;
use crate::records::manifest::GAMMA_LIMIT_UPPER_BOUND;
use crate::records::summary::{
    BaselineSummary, CERTIFICATE_METHOD, DesignSummary, LoopMargins, LpSummary, MarginsSummary,
    OrderSummary, PairSummary, PeakSummary, ReducedSummary, ReductionSummary, ThenSummary,
    VerificationSummary,
};
use crate::spec::{BaselineKind, DesignSpec, SpecError, core_error};

/// Errors of `qsweep design`: bad input (exit code 2) or failing output.
#[derive(Debug, Error)]
pub enum DesignError {
    #[error(transparent)]
    Spec(#[from] SpecError),
    /// The output folder holds files and `--force` was not given.
    #[error("{0}")]
    Exists(String),
    /// Said with its source (`path: os error`), once.
    #[error("{path}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
}

impl From<crate::records::RecordError> for DesignError {
    /// Keeps the kind: failing I/O is `Io` (a design writes records, it
    /// reads none, so nothing else arises).
    fn from(e: crate::records::RecordError) -> Self {
        match e {
            crate::records::RecordError::Io { path, source } => Self::Io { path, source },
            other => Self::Io {
                path: String::new(),
                source: std::io::Error::other(other.to_string()),
            },
        }
    }
}

/// A solved and verified design with what is needed to report it.
pub struct DesignOutcome {
    pub spec: DesignSpec,
    pub point: DesignPoint,
    pub prep: PreparedPlant,
    pub result: DesignResult,
    pub verification: Option<Verification>,
    /// The `[[baseline]]` controllers on the same bounds.
    pub baselines: Vec<(String, BaselineResult)>,
    /// Each baseline's margins (None when its loop is unstable).
    pub baseline_margins: Vec<Option<Margins>>,
    /// The design's margins two ways (docs/conventions.md §9): from the shared S
    /// data (as a sweep computes them), and from the plant and the
    /// recovered controller directly.
    pub margins: Option<(Margins, Margins)>,
    /// The first LP's controller's margins (from the shared S data), when
    /// a second stage replaced it (docs/conventions.md §13).
    pub first_margins: Option<Margins>,
    /// The recovered controller reduced (docs/conventions.md §8), when the design
    /// has one; an error message when a step of the reduction failed.
    pub reduction: Option<Result<ReducedDesign, String>>,
    /// gamma at the mode's m* with the design's bounds (the dual bound,
    /// [`limit_bounds`]): the limit over every stable Q, or with peak
    /// bounds an upper bound of it. None when the design is not solved.
    pub gamma_limit: Option<f64>,
    /// The certified relative width of gamma_limit: the m* LP's gamma
    /// against its proven bound (docs/conventions.md §7).
    pub limit_width: Option<f64>,
    /// The run row this design rebuilds (`design --from`).
    pub source: Option<crate::records::summary::RowSource>,
}

/// A design's controller reduction with its independent checks.
pub struct ReducedDesign {
    pub reduction: Reduction,
    /// The full controller on the criterion (its gamma-equivalent equals
    /// the design's gamma: the identity the criterion rests on).
    pub full: OrderTrial,
    /// The reduced controller's loop by time simulation (responses and the
    /// gamma-equivalent from them, beside the Markov one of `reduction`).
    pub simulated: BaselineResult,
    /// ms of each order tried (`reduction.orders`; None when its loop is
    /// unstable), and the reduced loop's margins (docs/conventions.md §9).
    pub order_ms: Vec<Option<f64>>,
    pub margins: Option<Margins>,
}

/// Reduces a verified design's controller (docs/conventions.md §8,
/// [`reduce_design`], as a sweep does) and checks the result: the full
/// controller on the same criterion, the reduced loop by simulation.
pub fn reduce_checked(
    prep: &PreparedPlant,
    point: &DesignPoint,
    result: &DesignResult,
    verification: &Verification,
    tolerance: f64,
) -> Option<Result<ReducedDesign, String>> {
    let reduction = reduce_design(prep, point, result, tolerance, true)?;
    let criterion = reduction_criterion(prep, point, result, tolerance)?;
    let run = || -> Result<ReducedDesign, crate::core::CoreError> {
        let reduction = reduction?;
        let (full, _) = criterion.trial(&verification.controller.sys)?;
        let simulated = evaluate(
            &prep.plant,
            &reduction.controller,
            &result.expanded,
            point.horizon,
            point.steady_state,
        )?;
        let sys = &verification.controller.sys;
        let mut order_ms = Vec::new();
        for t in &reduction.orders {
            let c = if t.order >= sys.order() {
                sys.clone()
            } else {
                reduction.prepared.at_order(t.order)?
            };
            order_ms.push((t.stable == Some(true)).then(|| margins_of_loop(&prep.plant, &c).ms));
        }
        let margins = simulated
            .stable
            .then(|| margins_of_loop(&prep.plant, &reduction.controller));
        Ok(ReducedDesign {
            reduction,
            full,
            simulated,
            order_ms,
            margins,
        })
    };
    Some(run().map_err(|e| e.to_string()))
}

impl DesignOutcome {
    /// Validates the base design (a desired value outside its bounds is an
    /// input error here), prepares the plant, solves and verifies.
    pub fn compute(spec: DesignSpec, solver: Solver) -> Result<Self, SpecError> {
        spec.validate(false)?;
        let point = spec.point();
        let samples = PreparedPlant::samples_needed(point.horizon, point.steady_state);
        let prep = PreparedPlant::new(&spec.plant, spec.stabilizer.clone(), samples)
            .map_err(|e| core_error(&spec, &e))?;
        // with its proven lower bound (summary.json's lp.certified_width)
        let result = solve_design(&prep, &point, &SolveOptions::new(solver).with_dual_bound())
            .map_err(|e| core_error(&spec, &e))?;
        let verification = verify(&prep, &point, &result);
        let mut baselines = Vec::new();
        let mut baseline_margins = Vec::new();
        if !result.expanded.is_empty() {
            for (i, b) in spec.baselines.iter().enumerate() {
                let key = format!("baseline[{i}]");
                let sys = match &b.kind {
                    BaselineKind::Pid { kp, ki, kd } => pid(*kp, *ki, *kd, spec.plant.sample_time),
                    BaselineKind::StateSpace(ss) => ss.clone(),
                    BaselineKind::StateFeedback {
                        state,
                        observer,
                        integral,
                    } => state_feedback_gains(&prep.plant, state, observer, *integral)
                        .map(|g| state_feedback(&prep.plant, &g))
                        .map_err(|e| {
                            SpecError::new(&spec.file, &key, format!("{}: {e}", b.name))
                        })?,
                };
                let r = evaluate(
                    &prep.plant,
                    &sys,
                    &result.expanded,
                    point.horizon,
                    point.steady_state,
                )
                .map_err(|e| SpecError::new(&spec.file, &key, format!("{}: {e}", b.name)))?;
                baseline_margins.push(r.stable.then(|| margins_of_loop(&prep.plant, &sys)));
                baselines.push((b.name.clone(), r));
            }
        }
        let reduction = verification
            .as_ref()
            .and_then(|v| reduce_checked(&prep, &point, &result, v, spec.reduce_tolerance));
        let margins = verification.as_ref().map(|v| {
            (
                prep.frequency.margins(&result.q),
                margins_of_loop(&prep.plant, &v.controller.sys),
            )
        });
        let first_margins = result
            .then
            .as_ref()
            .filter(|t| t.status == SolveStatus::Solved)
            .map(|t| prep.frequency.margins(&t.first_q));

        let limit = (result.status == SolveStatus::Solved && spec.gamma_limit)
            .then(|| limit_bounds(&prep, point.clone(), solver))
            .flatten();
        let gamma_limit = limit.map(|(lower, _)| lower);
        let limit_width = limit.map(|(lower, g)| certificate_width(g, lower));
        Ok(Self {
            spec,
            point,
            prep,
            result,
            verification,
            baselines,
            baseline_margins,
            margins,
            first_margins,
            reduction,
            gamma_limit,
            limit_width,
            source: None,
        })
    }

    /// What gamma_limit is: the exact limit, or with peak bounds an upper
    /// bound of it ([`GAMMA_LIMIT_UPPER_BOUND`]).
    pub(super) fn gamma_limit_kind(&self) -> String {
        if self.point.peaks.is_empty() {
            format!(
                "the limit over every stable Q: gamma at m* = {} (docs/conventions.md §6)",
                self.point.steady_state.limit_order(self.point.horizon)
            )
        } else {
            GAMMA_LIMIT_UPPER_BOUND.to_string()
        }
    }

    pub(super) fn labels(&self) -> Vec<String> {
        self.spec.bounds.iter().map(|b| b.label.clone()).collect()
    }

    pub(super) fn names(&self) -> ChannelNames {
        self.spec.channel_names()
    }
}

/// A baseline's name as a directory name: lowercase letters, digits and
/// single dashes ("PI kp = 2, ki = 0.2" -> "pi-kp-2-ki-0-2").
pub fn slug(name: &str) -> String {
    let mut s = String::new();
    for c in name.chars() {
        if c.is_ascii_alphanumeric() {
            s.push(c.to_ascii_lowercase());
        } else if !s.ends_with('-') && !s.is_empty() {
            s.push('-');
        }
    }
    let s = s.trim_end_matches('-').to_string();
    if s.is_empty() { "baseline".into() } else { s }
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}
