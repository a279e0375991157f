//! `qsweep design`: one design solved, verified and written out
//! (summary.json, responses.csv, controller.json).

use crate::records::files::write_temp;
use crate::records::format::fmt_num;
use std::path::{Path, PathBuf};

use nalgebra::DMatrix;
use serde_json::{Value, json};
use thiserror::Error;

use crate::core::baseline::{BaselineResult, evaluate, pid, state_feedback, state_feedback_gains};
use crate::core::design::{
    DesignPoint, DesignResult, PreparedPlant, SolveOptions, SolvedBy, Solver, Verification,
    constrained_bounds, limit_gamma, reduce_design, reduction_criterion, solve_design, verify,
};
use crate::core::frequency::PairFrequency;
use crate::core::lp::SolveStatus;
use crate::core::margins::{Margins, margins_of_loop};
use crate::core::plant::ChannelNames;
use crate::core::qparam::StabilizerKind;
use crate::core::reduction::{OrderTrial, Reduction};
use crate::core::second_stage::CAP_ROOM;
use crate::plot::responses::ResponsesFigure;
use crate::records::manifest::GAMMA_LIMIT_UPPER_BOUND;
use crate::records::summary::{
    BaselineSummary, DesignSummary, LoopMargins, LpSummary, MarginsSummary, OrderSummary,
    PairSummary, PeakSummary, ReducedSummary, ReductionSummary, ThenSummary, VerificationSummary,
};
use crate::spec::{BaselineKind, DesignSpec, SpecError, core_error};

/// Errors of `qsweep design`: bad input (exit code 2) or failing output.
#[derive(Debug, Error)]
pub enum DesignError {
    #[error(transparent)]
    Spec(#[from] SpecError),
    /// Said with its source (`path: os error`), once.
    #[error("{path}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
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
    /// The design's margins two ways (DESIGN.md §6): from the shared S
    /// data (as a sweep computes them), and from the plant and the
    /// recovered controller directly.
    pub margins: Option<(Margins, Margins)>,
    /// The first LP's controller's margins (from the shared S data), when
    /// a second stage replaced it (docs/conventions.md §13).
    pub first_margins: Option<Margins>,
    /// The recovered controller reduced (DESIGN.md §7), when the design
    /// has one; an error message when a step of the reduction failed.
    pub reduction: Option<Result<ReducedDesign, String>>,
    /// gamma at the mode's m* with the design's bounds (the dual bound,
    /// [`limit_gamma`]): the limit over every stable Q, or with peak
    /// bounds an upper bound of it. None when the design is not solved.
    pub gamma_limit: Option<f64>,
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
    /// unstable), and the reduced loop's margins (DESIGN.md §6).
    pub order_ms: Vec<Option<f64>>,
    pub margins: Option<Margins>,
}

/// Reduces a verified design's controller (DESIGN.md §7,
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
        let result = solve_design(&prep, &point, &SolveOptions::new(solver))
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

        let gamma_limit = (result.status == SolveStatus::Solved && spec.gamma_limit)
            .then(|| limit_gamma(&prep, point.clone(), solver))
            .flatten();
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
        })
    }

    /// summary.json's `then` (null without a second stage): what was
    /// minimized, the cap, t*, the second LP's gamma, its rows and rounds,
    /// and the first LP's controller's largest |H| of each pair on the
    /// grid (what t* improves on).
    fn then_summary(&self) -> Option<ThenSummary> {
        let t = self.result.then.as_ref()?;
        let names = self.names();
        Some(ThenSummary {
            objective: self.spec.then_minimize.name(&names).to_string(),
            pairs: self.then_pair_labels(),
            gamma_cap: self.spec.then_gamma.name().to_string(),
            cap: t.cap,
            status: t.status.as_str().to_string(),
            value: t.peak,
            first_stage_value: self.first_stage_peak(),
            gamma: t.gamma,
            rows: t.rows,
            full_rows: t.full_rows,
            rounds: t.rounds,
            first_stage_margins: self.first_margins.as_ref().map(MarginsSummary::from),
        })
    }

    /// The labels of the pairs the second stage minimizes.
    fn then_pair_labels(&self) -> Vec<String> {
        let names = self.names();
        self.point
            .then
            .iter()
            .flat_map(|s| s.pairs.iter().map(|p| p.label(&names)))
            .collect()
    }

    /// The first LP's controller's largest |H| over the second stage's
    /// pairs on the grid: the value t* is compared with.
    fn first_stage_peak(&self) -> Option<f64> {
        let t = self.result.then.as_ref()?;
        let stage = self.point.then.as_ref()?;
        let h = self.prep.plant.sample_time;
        stage
            .pairs
            .iter()
            .map(|p| {
                let data = self.prep.peak_cache.get(
                    &self.prep.qparam,
                    h,
                    *p,
                    self.point.frequency_grid,
                    (0.0, std::f64::consts::PI / h),
                );
                data.h_all(&t.first_q)
                    .iter()
                    .map(|v| v.norm())
                    .fold(0.0f64, f64::max)
            })
            .reduce(f64::max)
    }

    /// "then minimized the peak of n->y1: 6.7699 -> 1.9774 with every bound
    /// still met" and the margins before and after, and the like.
    fn then_line(&self) -> String {
        let Some(t) = &self.result.then else {
            return String::new();
        };
        let pairs = self.then_pair_labels();
        let what = format!("the peak of {}", pairs.join(", "));
        let Some(value) = t.peak else {
            return format!(
                "  then ({what}): the second LP {}; the first LP's controller is kept\n",
                t.status.as_str()
            );
        };
        // a cap of 1 (plus its room) keeps every bound
        let kept = if t.cap <= 1.0 + 2.0 * CAP_ROOM {
            "every bound still met".to_string()
        } else {
            format!("gamma <= {:.6}", t.cap)
        };
        let mut s = format!(
            "  then minimized {what}: {} -> {value:.4} with {kept} ({} rounds, {} of {} rows)\n",
            self.first_stage_peak()
                .map_or("?".into(), |v| format!("{v:.4}")),
            t.rounds,
            t.rows,
            t.full_rows
        );
        if let (Some(a), Some((b, _))) = (&self.first_margins, &self.margins) {
            let f = |v: Option<f64>, d: usize| v.map_or("inf".into(), |v| format!("{v:.d$}"));
            s += &if a.loop_at_a_time {
                format!(
                    "    margins of the first LP's controller -> this one: ms {:.2} -> {:.2}, gm {} -> {}, pm {} -> {} deg\n",
                    a.ms,
                    b.ms,
                    f(a.gm, 2),
                    f(b.gm, 2),
                    f(a.pm, 1),
                    f(b.pm, 1)
                )
            } else {
                format!(
                    "    margins of the first LP's controller -> this one: ms {:.2} -> {:.2}, mt {:.2} -> {:.2}\n",
                    a.ms, b.ms, a.mt, b.mt
                )
            };
        }
        s
    }

    /// What gamma_limit is: the exact limit, or with peak bounds an upper
    /// bound of it ([`GAMMA_LIMIT_UPPER_BOUND`]).
    fn gamma_limit_kind(&self) -> String {
        if self.point.peaks.is_empty() {
            format!(
                "the limit over every stable Q: gamma at m* = {} (docs/conventions.md §6)",
                self.point.steady_state.limit_order(self.point.horizon)
            )
        } else {
            GAMMA_LIMIT_UPPER_BOUND.to_string()
        }
    }

    fn labels(&self) -> Vec<String> {
        self.spec.bounds.iter().map(|b| b.label.clone()).collect()
    }

    fn names(&self) -> ChannelNames {
        self.spec.channel_names()
    }

    /// summary.json.
    pub fn summary_json(&self) -> Value {
        serde_json::to_value(self.summary()).expect("serializable")
    }

    /// summary.json as a typed record.
    pub fn summary(&self) -> DesignSummary {
        let r = &self.result;
        let names = self.names();
        let binding: Vec<String> = r.binding().iter().map(|p| p.label(&names)).collect();
        let pairs = self
            .spec
            .bounds
            .iter()
            .enumerate()
            .map(|(i, b)| {
                let dual = r.pairs.get(i);
                let tail = self.verification.as_ref().and_then(|v| v.tails.get(i));
                PairSummary {
                    pair: b.label.clone(),
                    dual_mass: dual.map(|d| d.dual_mass),
                    dual_share: dual.map(|d| d.dual_share),
                    binding: dual.map(|d| d.binding),
                    desired: tail.and_then(|t| t.desired),
                    final_value: tail.and_then(|t| finite(t.final_value)),
                    final_in_bounds: tail.map(|t| t.final_in_bounds),
                    tail_max_violation: tail.and_then(|t| finite(t.tail_max_violation)),
                }
            })
            .collect();
        let verification = self.verification.as_ref().map(|v| VerificationSummary {
            simulated_samples: v.samples,
            max_prediction_error: v.max_prediction_error,
            closed_loop_pole_max: v.poles.max_modulus,
            closed_loop_stable: v.poles.max_modulus < 1.0,
            structure_residual: v.poles.structure_residual,
            q_block_nilpotent: v.poles.q_block_nilpotent,
            tail_ok: v.tail_ok,
        });
        let solver = match r.solved_by {
            SolvedBy::Clarabel => "clarabel",
            SolvedBy::Fast => "fast",
            SolvedBy::Fallback => "fast, fell back to clarabel",
            SolvedBy::Warm if !r.peak_rows.is_empty() => {
                "fast, each round of the constraint generation from the previous round's basis"
            }
            SolvedBy::Warm => "fast, simplex from a neighbour's basis",
        };
        DesignSummary {
            tool: format!("qsweep {}", env!("CARGO_PKG_VERSION")),
            sweep_file: self.spec.file.clone(),
            name: self.spec.name.clone(),
            status: r.status.as_str().to_string(),
            gamma: r.gamma,
            feasible: r.feasible,
            gamma_limit: self.gamma_limit,
            gamma_limit_is: self.gamma_limit_kind(),
            binding,
            controller_order: self.verification.as_ref().map(|v| v.controller.order()),
            plant_order: self.prep.plant.order(),
            q_order: self.point.q_order,
            horizon: self.point.horizon,
            sample_time: self.prep.plant.sample_time,
            steady_state: self.point.steady_state.name().to_string(),
            last_constrained_sample: self.point.steady_state.last_sample(self.point.horizon),
            stabilizer: self.spec.stabilizer.name().to_string(),
            lp: LpSummary {
                solver: solver.to_string(),
                rows: r.lp_rows,
                peak_rows_generated: (!r.peak_rows.is_empty()).then_some(r.peak_rows_used),
                peak_rounds: (!r.peak_rows.is_empty()).then_some(r.peak_rounds),
                variables: r.lp_variables,
                iterations: r.iterations,
            },
            peaks: self.peak_summaries(),
            invalid_spec: r
                .invalid
                .as_ref()
                .map(|(p, i)| format!("{}: {}: {}", p.label(&names), i.field, i.message)),
            notes: r.notes.clone(),
            pairs,
            verification,
            margins: self.margins.as_ref().map(|(m, direct)| LoopMargins {
                margins: m.into(),
                direct: direct.into(),
                two_way_difference: m.difference(direct),
            }),
            reduction: self.reduction_summary(),
            then: self.then_summary(),
            baselines: self
                .baselines
                .iter()
                .zip(self.baseline_dirs())
                .zip(&self.baseline_margins)
                .map(|(((name, b), dir), m)| BaselineSummary {
                    name: name.clone(),
                    margins: m.as_ref().map(MarginsSummary::from),
                    responses: format!("baselines/{dir}/responses.csv"),
                    stable: b.stable,
                    closed_loop_pole_max: b.pole_max,
                    gamma_equivalent: b.gamma_equivalent,
                    gamma_equivalent_markov: b.gamma_equivalent_markov,
                })
                .collect(),
        }
    }

    /// summary.json's `peaks`: per peak bound (DESIGN.md §6) its grid and
    /// rows, and at the design's Q the largest |H| on the LP's grid and
    /// on a grid 16 times denser (where |H| may exceed M between grid
    /// points by the grid's gap). Empty without peak bounds.
    fn peak_summaries(&self) -> Vec<PeakSummary> {
        let names = self.names();
        let h = self.prep.plant.sample_time;
        let q = &self.result.q;
        self.result
            .peak_rows
            .iter()
            .zip(&self.point.peaks)
            .map(|(pk, (pair, bound))| {
                let (lo, hi) = bound.band_or_default(h);
                let check = (!q.is_empty()).then(|| {
                    let dense = PairFrequency::new(&self.prep.qparam, *pair, pk.dense_grid(16), h);
                    pk.check(q, &dense)
                });
                PeakSummary {
                    pair: pair.label(&names),
                    peak: pk.peak,
                    band: [lo, hi],
                    frequencies: pk.data.omega.len(),
                    polygon_sides: pk.sides,
                    rows: pk.n_rows(),
                    binding: self.result.pairs.get(pk.pair).map(|d| d.binding),
                    grid_max: check.as_ref().map(|c| c.grid_max),
                    grid_max_omega: check.as_ref().map(|c| c.grid_omega),
                    row_excess: check.as_ref().map(|c| c.row_excess),
                    dense_max: check.as_ref().map(|c| c.dense_max),
                    dense_max_omega: check.as_ref().map(|c| c.dense_omega),
                    dense_excess: check
                        .as_ref()
                        .map(|c| (c.dense_max / pk.peak - 1.0).max(0.0)),
                }
            })
            .collect()
    }

    /// summary.json's `reduction`: null without a controller, `{"error"}`
    /// when it failed; a gamma-equivalent of null is infinite (unstable,
    /// or a hard row violated).
    fn reduction_summary(&self) -> Option<ReductionSummary> {
        let d = match self.reduction.as_ref()? {
            Ok(d) => d,
            Err(e) => return Some(ReductionSummary::Failed { error: e.clone() }),
        };
        let red = &d.reduction;
        let trial = |(t, ms): (&OrderTrial, &Option<f64>)| OrderSummary {
            order: t.order,
            stable: t.stable,
            closed_loop_pole_max: t.pole_max,
            gamma_equivalent: t.gamma_equivalent,
            ms: *ms,
            meets: t.meets,
        };
        Some(ReductionSummary::Reduced(Box::new(ReducedSummary {
            method: "balanced residualization of the stable part (DESIGN.md §7)".into(),
            tolerance: self.spec.reduce_tolerance,
            threshold: red.threshold,
            hankel_singular_values: red.hankel_singular_values().to_vec(),
            lyapunov_residual: red.lyapunov_residual(),
            unstable_order: red.unstable_order(),
            full_order: red.full_order,
            full_gamma_equivalent: d.full.gamma_equivalent,
            orders: red.orders.iter().zip(&d.order_ms).map(trial).collect(),
            reduced_order: red.reduced_order,
            reduced_gamma: red.reduced_gamma,
            reduced_gamma_simulated: d.simulated.gamma_equivalent,
            margins: d.margins.as_ref().map(MarginsSummary::from),
            controller: "controller_reduced.json".into(),
            responses: "reduced/responses.csv".into(),
        })))
    }

    /// controller_reduced.json: the reduced controller in controller.json's
    /// format (no FIR taps: it is not of the form 2-14 any more).
    pub fn reduced_controller_json(&self) -> Option<Value> {
        let d = self.reduction.as_ref()?.as_ref().ok()?;
        let mut v = self.controller_json()?;
        let sys = &d.reduction.controller;
        let o = v.as_object_mut()?;
        o.insert("order".into(), json!(sys.order()));
        o.insert("a".into(), json!(rows(&sys.a)));
        o.insert("b".into(), json!(rows(&sys.b)));
        o.insert("c".into(), json!(rows(&sys.c)));
        o.insert("d".into(), json!(rows(&sys.d)));
        o.remove("q");
        o.remove("stabilizer");
        o.insert("reduced_from".into(), json!(d.reduction.full_order));
        o.insert("gamma_equivalent".into(), json!(d.reduction.reduced_gamma));
        Some(v)
    }

    /// reduced/responses.csv: the reduced loop's simulated responses
    /// against the bounds, tightened with its gamma-equivalent.
    pub fn reduced_responses_csv(&self) -> Option<Vec<u8>> {
        let d = self.reduction.as_ref()?.as_ref().ok()?;
        self.responses_table(&d.simulated.responses, d.reduction.reduced_gamma)
    }

    /// controller.json, or None when the LP gave no Q.
    pub fn controller_json(&self) -> Option<Value> {
        let v = self.verification.as_ref()?;
        let c = &v.controller;
        let plant = &self.spec.plant;
        let names = self.names();
        let (nu, ny) = (plant.actuators(), plant.measured.len());
        let (input, output, q) = if nu == 1 && ny == 1 {
            let meas = &plant.output_names[plant.measured[0]];
            (
                json!(format!(
                    "{meas} + n (the measured output, including sensor noise)"
                )),
                json!("u (the plant input is d - u: u is the compensating action)"),
                json!(c.q),
            )
        } else {
            // several channels: one entry per controller input and output,
            // and Q's taps as nu x ny matrices (DESIGN.md §8)
            let inputs: Vec<String> = plant
                .measured
                .iter()
                .zip(&names.inputs[nu..])
                .map(|(&m, n)| format!("{} + {n}", plant.output_names[m]))
                .collect();
            let outputs: Vec<String> = names.outputs[..nu]
                .iter()
                .zip(&names.inputs[..nu])
                .map(|(u, d)| format!("{u} (actuator input {d} - {u})"))
                .collect();
            let taps: Vec<Vec<Vec<f64>>> =
                c.q.chunks(nu * ny)
                    .map(|t| t.chunks(ny).map(|r| r.to_vec()).collect())
                    .collect();
            (json!(inputs), json!(outputs), json!(taps))
        };
        Some(json!({
            "sample_time": c.sample_time,
            "order": c.order(),
            "input": input,
            "output": output,
            "a": rows(&c.sys.a),
            "b": rows(&c.sys.b),
            "c": rows(&c.sys.c),
            "d": rows(&c.sys.d),
            "q": q,
            "stabilizer": {
                "kind": self.spec.stabilizer.name(),
                "l": rows(&self.prep.stabilizer.l),
                "k": rows(&self.prep.stabilizer.k),
            },
        }))
    }

    /// responses.csv: one row per simulated sample; per pair the simulated
    /// response, the constrained lower/upper bounds and desired value at
    /// that sample, and the tightened bounds d + gamma (b - d).
    pub fn responses_csv(&self) -> Option<Vec<u8>> {
        let v = self.verification.as_ref()?;
        self.responses_table(&v.responses, self.result.gamma)
    }

    /// A responses table for `responses` (`[pair][k]`), with the bounds
    /// tightened by `gamma` (empty tight columns without one).
    fn responses_table(&self, responses: &[Vec<f64>], gamma: Option<f64>) -> Option<Vec<u8>> {
        let samples = responses.first()?.len();
        let cons = constrained_bounds(&self.result, &self.point, samples);
        let mut w = csv::Writer::from_writer(Vec::new());
        let mut header = vec!["sample".to_string(), "time".to_string()];
        for l in self.labels() {
            for suffix in [
                "",
                ".lower",
                ".upper",
                ".desired",
                ".lower_tight",
                ".upper_tight",
            ] {
                header.push(format!("{l}{suffix}"));
            }
        }
        w.write_record(&header).ok()?;
        let h = self.prep.plant.sample_time;
        let opt = |x: Option<f64>| x.map(fmt_num).unwrap_or_default();
        for k in 0..samples {
            let mut rec = vec![k.to_string(), fmt_num(k as f64 * h)];
            for (pi, resp) in responses.iter().enumerate() {
                let cb = cons[pi][k];
                let (lo, up, d) = (cb.lower, cb.upper, cb.desired);
                let tight = |b: Option<f64>| b.zip(d).zip(gamma).map(|((b, d), g)| d + g * (b - d));
                rec.push(fmt_num(resp[k]));
                rec.push(opt(lo));
                rec.push(opt(up));
                rec.push(opt(d));
                rec.push(opt(tight(lo)));
                rec.push(opt(tight(up)));
            }
            w.write_record(&rec).ok()?;
        }
        w.into_inner().ok()
    }

    /// frequency.csv: |S| and |T| = |1 - S| of the design's loop at 500
    /// log-spaced frequencies from 1e-3 pi/h to pi/h (rad/s), from the
    /// shared data, then per peak bound |H| of its pair (column `PAIR`)
    /// and its bound M within its band (column `peak:PAIR`, `nan`
    /// outside); None without a controller.
    pub fn frequency_csv(&self) -> Option<Vec<u8>> {
        self.verification.as_ref()?;
        let h = self.prep.plant.sample_time;
        let nyq = std::f64::consts::PI / h;
        let omega: Vec<f64> = (0..500)
            .map(|k| nyq * 10f64.powf(-3.0 + 3.0 * k as f64 / 499.0))
            .collect();
        let names = self.names();
        let mut header = vec!["omega".to_string(), "S".into(), "T".into()];
        let mut peaks = Vec::new();
        for (pair, bound) in &self.point.peaks {
            let label = pair.label(&names);
            header.push(label.clone());
            header.push(format!("peak:{label}"));
            let data = PairFrequency::new(&self.prep.qparam, *pair, omega.clone(), h);
            peaks.push((data, *bound));
        }
        let mut w = csv::Writer::from_writer(Vec::new());
        w.write_record(&header).ok()?;
        for (k, &om) in omega.iter().enumerate() {
            let (s, t) = self.prep.frequency.norms_at(&self.result.q, om);
            let mut rec = vec![fmt_num(om), fmt_num(s), fmt_num(t)];
            for (data, bound) in &peaks {
                rec.push(fmt_num(data.h_at(&self.result.q, k).norm()));
                let (lo, hi) = bound.band_or_default(h);
                let inside = om >= lo * (1.0 - 1e-12) && om <= hi * (1.0 + 1e-12);
                rec.push(if inside {
                    fmt_num(bound.peak)
                } else {
                    "nan".into()
                });
            }
            w.write_record(&rec).ok()?;
        }
        w.into_inner().ok()
    }

    /// The baselines' directory names under `baselines/`: their names as
    /// slugs, made unique by their position.
    pub fn baseline_dirs(&self) -> Vec<String> {
        let mut dirs: Vec<String> = Vec::new();
        for (i, (name, _)) in self.baselines.iter().enumerate() {
            let mut d = slug(name);
            if dirs.contains(&d) {
                d = format!("{d}-{}", i + 1);
            }
            dirs.push(d);
        }
        dirs
    }

    /// Per baseline: its directory name under `baselines/`, responses.csv
    /// (tightened with its gamma-equivalent) and responses.svg.
    pub fn baseline_files(&self) -> Vec<(String, Vec<u8>, String)> {
        let mut out = Vec::new();
        let dirs = self.baseline_dirs();
        for (i, (name, b)) in self.baselines.iter().enumerate() {
            let Some(csv) = self.responses_table(&b.responses, b.gamma_equivalent) else {
                continue;
            };
            let verdict = match (b.stable, b.gamma_equivalent) {
                (false, _) => format!("UNSTABLE closed loop, |z|max = {:.4}", b.pole_max),
                (true, Some(g)) => format!("gamma-equivalent = {g:.6}"),
                (true, None) => "violates a hard bound".into(),
            };
            let title = format!(
                "{}: baseline {name}: {verdict} (optimized gamma {})",
                self.spec.name,
                self.result
                    .gamma
                    .map(|g| format!("{g:.6}"))
                    .unwrap_or("-".into())
            );
            let svg = ResponsesFigure::from_csv(
                &csv,
                "responses.csv",
                title,
                self.point.horizon,
                &[],
                "gamma-equivalent",
            )
            .map(|f| f.render())
            .unwrap_or_default();
            out.push((dirs[i].clone(), csv, svg));
        }
        out
    }

    /// responses.svg, drawn from the responses.csv just written (the same
    /// path as `qsweep plot`).
    pub fn responses_svg(
        &self,
        csv: &[u8],
        reduced: Option<&[u8]>,
        frequency: Option<&[u8]>,
    ) -> Option<String> {
        let names = self.names();
        let binding: Vec<String> = self
            .result
            .binding()
            .iter()
            .map(|p| p.label(&names))
            .collect();
        let title = format!(
            "{}: gamma = {} ({}, m = {}, N = {}, {})",
            self.spec.name,
            self.result
                .gamma
                .map(|g| format!("{g:.6}"))
                .unwrap_or_default(),
            if self.result.feasible {
                "bounds met"
            } else {
                "bounds NOT met"
            },
            self.point.q_order,
            self.point.horizon,
            self.point.steady_state.name()
        );
        let fig = ResponsesFigure::from_csv(
            csv,
            "responses.csv",
            title,
            self.point.horizon,
            &binding,
            "gamma",
        )
        .ok()?;
        let fig = match (reduced, self.reduced_label()) {
            (Some(r), Some(label)) => fig
                .clone()
                .with_overlay(r, "reduced/responses.csv", &label)
                .unwrap_or(fig),
            _ => fig,
        };
        let fig = match frequency {
            Some(f) => fig
                .clone()
                .with_magnitudes(f, "frequency.csv")
                .unwrap_or(fig),
            None => fig,
        };
        Some(fig.render())
    }

    /// The legend entry of the reduced controller's responses.
    fn reduced_label(&self) -> Option<String> {
        let d = self.reduction.as_ref()?.as_ref().ok()?;
        Some(format!(
            "reduced controller, order {}",
            d.reduction.reduced_order
        ))
    }

    /// Writes the files into `dir` (created if needed): each to a
    /// temporary name first, then all renamed, so a failure leaves no
    /// partial file under the final names.
    pub fn write(&self, dir: &Path) -> Result<Vec<PathBuf>, DesignError> {
        let io = |p: &Path| {
            let path = p.display().to_string();
            move |source| DesignError::Io { path, source }
        };
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let mut files: Vec<(&str, Vec<u8>)> = Vec::new();
        let mut summary = serde_json::to_vec_pretty(&self.summary_json()).expect("json");
        summary.push(b'\n');
        files.push(("summary.json", summary));
        if let Some(c) = self.controller_json() {
            let mut b = serde_json::to_vec_pretty(&c).expect("json");
            b.push(b'\n');
            files.push(("controller.json", b));
        }
        if let Some(c) = self.reduced_controller_json() {
            let mut b = serde_json::to_vec_pretty(&c).expect("json");
            b.push(b'\n');
            files.push(("controller_reduced.json", b));
        }
        let reduced = self.reduced_responses_csv();
        let frequency = self.frequency_csv();
        if let Some(csv) = self.responses_csv() {
            let svg = self.responses_svg(&csv, reduced.as_deref(), frequency.as_deref());
            files.push(("responses.csv", csv));
            files.extend(svg.map(|s| ("responses.svg", s.into_bytes())));
        }
        if let Some(f) = frequency {
            files.push(("frequency.csv", f));
        }
        if let Some(csv) = reduced {
            std::fs::create_dir_all(dir.join("reduced")).map_err(io(&dir.join("reduced")))?;
            files.push(("reduced/responses.csv", csv));
        }
        let mut tmps = Vec::new();
        for (name, bytes) in &files {
            let dest = dir.join(name);
            let tmp = write_temp(&dest, bytes).map_err(|(p, e)| io(&p)(e))?;
            tmps.push((tmp, dest));
        }
        // stale outputs of an earlier design with a Q must not survive
        for stale in [
            "controller.json",
            "controller_reduced.json",
            "frequency.csv",
            "responses.csv",
            "responses.svg",
            "reduced/responses.csv",
        ] {
            if !files.iter().any(|(n, _)| *n == stale) {
                let p = dir.join(stale);
                if p.exists() {
                    std::fs::remove_file(&p).map_err(io(&p))?;
                }
            }
        }
        // baselines/<name>/: replaced as a whole
        let bdir = dir.join("baselines");
        if bdir.exists() {
            std::fs::remove_dir_all(&bdir).map_err(io(&bdir))?;
        }
        for (slug, csv, svg) in self.baseline_files() {
            let d = bdir.join(slug);
            std::fs::create_dir_all(&d).map_err(io(&d))?;
            for (name, bytes) in [("responses.csv", csv), ("responses.svg", svg.into_bytes())] {
                let dest = d.join(name);
                let tmp = write_temp(&dest, &bytes).map_err(|(p, e)| io(&p)(e))?;
                tmps.push((tmp, dest));
            }
        }
        let mut out = Vec::new();
        for (tmp, dest) in tmps {
            std::fs::rename(&tmp, &dest).map_err(io(&dest))?;
            out.push(dest);
        }
        Ok(out)
    }

    /// A few lines for the terminal.
    pub fn human_summary(&self) -> String {
        let r = &self.result;
        let names = self.names();
        let mut s = String::new();
        let gamma = r
            .gamma
            .map(|g| format!(", gamma = {g:.6}"))
            .unwrap_or_default();
        let verdict = match (r.status, r.feasible) {
            (SolveStatus::Solved, true) => " (bounds met)",
            (SolveStatus::Solved, false) => " (bounds NOT met: gamma > 1)",
            _ => "",
        };
        s += &format!("{}: {}{gamma}{verdict}\n", self.spec.name, r.status);
        let stab = match &self.spec.stabilizer {
            StabilizerKind::Place { .. } => "pole placement".to_string(),
            k => k.name().to_string(),
        };
        s += &format!(
            "  N = {} (samples 0..{}), m = {}, steady_state = {}, stabilizer = {stab}, LP {} rows x {} variables, {} iterations\n",
            self.point.horizon,
            self.point.horizon,
            self.point.q_order,
            self.point.steady_state.name(),
            r.lp_rows,
            r.lp_variables,
            r.iterations
        );
        if let Some((p, i)) = &r.invalid {
            s += &format!("  invalid spec: {}: {}\n", p.label(&names), i.message);
        }
        if let Some(g) = self.gamma_limit {
            let m = self.point.steady_state.limit_order(self.point.horizon);
            s += &format!(
                "  gamma_limit = {g:.6} (m* = {m}: {})\n",
                if self.point.peaks.is_empty() {
                    "no controller of any order does better"
                } else {
                    "with peak bounds an upper bound of the limit"
                }
            );
        } else if !self.spec.gamma_limit {
            s += "  gamma_limit: not computed (design.gamma_limit = false)\n";
        }
        if !r.pairs.is_empty() {
            let b: Vec<String> = r.binding().iter().map(|p| p.label(&names)).collect();
            s += &format!(
                "  binding pairs: {}\n",
                if b.is_empty() {
                    "none".into()
                } else {
                    b.join(", ")
                }
            );
        }
        for n in &r.notes {
            s += &format!("  note: {n}\n");
        }
        for (name, b) in &self.baselines {
            s += &format!(
                "  baseline {name}: {}\n",
                match (b.stable, b.gamma_equivalent) {
                    (false, _) => format!("UNSTABLE closed loop (|z|max = {:.6})", b.pole_max),
                    (true, Some(g)) => format!(
                        "stable, gamma-equivalent {g:.6}{}",
                        r.gamma
                            .map(|o| format!(" (optimized: {o:.6})"))
                            .unwrap_or_default()
                    ),
                    (true, None) => "stable, violates a hard bound".to_string(),
                }
            );
        }
        if let Some(v) = &self.verification {
            let ny = self.prep.plant.ny;
            s += &format!(
                "  controller order {} (n = {} + {}m = {}); closed loop |z|max = {:.6} ({})\n",
                v.controller.order(),
                self.prep.plant.order(),
                if ny == 1 {
                    String::new()
                } else {
                    format!("ny {ny} x ")
                },
                self.point.q_order,
                v.poles.max_modulus,
                if v.poles.max_modulus < 1.0 {
                    "stable"
                } else {
                    "UNSTABLE"
                }
            );
            if let Some((m, direct)) = &self.margins {
                s += &format!(
                    "  margins: {} (from the plant and controller directly: within {:.1e})\n",
                    margins_text(m),
                    m.difference(direct)
                );
            }
            s += &self.then_line();
            s += &self.reduction_line();
            s += &format!(
                "  simulation vs LP prediction: max |error| = {:.1e}; tail to sample {}: {}\n",
                v.max_prediction_error,
                v.samples - 1,
                if v.tail_ok {
                    "stays in the bounds in force at N".to_string()
                } else {
                    let worst: Vec<String> = v
                        .tails
                        .iter()
                        .filter(|t| t.tail_max_violation > 1e-6)
                        .map(|t| format!("{} by {:.3}", t.pair.label(&names), t.tail_max_violation))
                        .collect();
                    format!("LEAVES the bounds in force at N ({})", worst.join(", "))
                }
            );
        }
        s
    }
}

impl DesignOutcome {
    /// "controller order 12 -> 9 still meets the bounds (gamma-equivalent
    /// 0.71)" and the like.
    fn reduction_line(&self) -> String {
        let d = match &self.reduction {
            None => return String::new(),
            Some(Err(e)) => return format!("  reduction failed: {e}\n"),
            Some(Ok(d)) => d,
        };
        let r = &d.reduction;
        let ge = r
            .reduced_gamma
            .map(|g| format!("{g:.6}"))
            .unwrap_or_else(|| "inf".into());
        let tol = fmt_num(100.0 * self.spec.reduce_tolerance);
        // a design that misses its bounds (threshold (1 + tol) gamma) can
        // still get a reduced controller that meets them
        let what = match r.reduced_gamma {
            Some(g) if g <= 1.0 + crate::core::design::FEASIBILITY_TOL => {
                "still meets the bounds".to_string()
            }
            _ => format!("stays within {tol}% of the optimum, the bounds not met"),
        };
        if r.reduced_order < r.full_order {
            format!(
                "  controller order {} -> {} {what} (gamma-equivalent {ge}; {} unstable or slow modes kept)\n",
                r.full_order,
                r.reduced_order,
                r.unstable_order()
            )
        } else {
            format!(
                "  controller order {}: no lower order meets the reduction criterion (tried {} .. {})\n",
                r.full_order,
                r.unstable_order(),
                r.full_order.saturating_sub(1)
            )
        }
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

/// "ms 1.73 at 0.362 rad/s, mt 1.17, gm 2.91 at 0.464 rad/s, pm 50.5 deg
/// at 0.208 rad/s".
pub fn margins_text(m: &Margins) -> String {
    let at = |w: Option<f64>| w.map(|w| format!(" at {w:.4} rad/s")).unwrap_or_default();
    if !m.loop_at_a_time {
        return format!(
            "ms {:.4}{} (sm {:.4}), mt {:.4}{} (largest singular values of S_o, T_o; no loop-at-a-time gm, pm)",
            m.ms,
            at(Some(m.ms_omega)),
            m.sm(),
            m.mt,
            at(Some(m.mt_omega)),
        );
    }
    format!(
        "ms {:.4}{} (sm {:.4}), mt {:.4}, gm {}{}, pm {}{}",
        m.ms,
        at(Some(m.ms_omega)),
        m.sm(),
        m.mt,
        m.gm.map(|g| format!("{g:.4}")).unwrap_or("inf".into()),
        at(m.gm_omega),
        m.pm.map(|p| format!("{p:.2} deg")).unwrap_or("inf".into()),
        at(m.pm_omega)
    )
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
        .collect()
}
