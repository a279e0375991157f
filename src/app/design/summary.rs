//! summary.json of a design, as the typed record of records::summary.

use super::*;
use crate::records::run_dir::design::{
    BASELINES, CONTROLLER_REDUCED_JSON, REDUCED_RESPONSES_CSV, RESPONSES_CSV,
};

impl DesignOutcome {
    /// summary.json's `then` (null without a second stage): what was
    /// minimized, the cap, t*, the second LP's gamma, its rows and rounds,
    /// and the first LP's controller's largest |H| of each pair on the
    /// grid (what t* improves on).
    pub(super) fn then_summary(&self) -> Option<ThenSummary> {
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
            pull: t.pull,
            rows: t.rows,
            full_rows: t.full_rows,
            rounds: t.rounds,
            first_stage_margins: self.first_margins.as_ref().map(MarginsSummary::from),
        })
    }

    /// The labels of the pairs the second stage minimizes.
    pub(super) fn then_pair_labels(&self) -> Vec<String> {
        let names = self.names();
        self.point
            .then
            .iter()
            .flat_map(|s| s.pairs.iter().map(|p| p.label(&names)))
            .collect()
    }

    /// The first LP's controller's largest |H| over the second stage's
    /// pairs on the grid: the value t* is compared with.
    pub(super) fn first_stage_peak(&self) -> Option<f64> {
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
                gamma_lower: r.gamma_lower,
                certified_width: r
                    .gamma
                    .zip(r.gamma_lower)
                    .map(|(g, lo)| certificate_width(g, lo)),
                limit_certified_width: self.limit_width,
                certificate: CERTIFICATE_METHOD.to_string(),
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
                fragile: fragility(m.ms, m.gm, m.pm),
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
                    responses: format!("{BASELINES}/{dir}/{RESPONSES_CSV}"),
                    stable: b.stable,
                    closed_loop_pole_max: b.pole_max,
                    gamma_equivalent: b.gamma_equivalent,
                    gamma_equivalent_markov: b.gamma_equivalent_markov,
                })
                .collect(),
            from: self.source.clone(),
        }
    }

    /// summary.json's `peaks`: per peak bound (docs/conventions.md §10) its grid and
    /// rows, and at the design's Q the largest |H| on the LP's grid and
    /// on a grid 16 times denser (where |H| may exceed M between grid
    /// points by the grid's gap). Empty without peak bounds.
    pub(super) fn peak_summaries(&self) -> Vec<PeakSummary> {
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
                    binding: self.result.pairs.get(pk.pair).map(|d| d.peak_binding),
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
    pub(super) fn reduction_summary(&self) -> Option<ReductionSummary> {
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
            method: "balanced residualization of the stable part (docs/conventions.md §8)".into(),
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
            controller: CONTROLLER_REDUCED_JSON.into(),
            responses: REDUCED_RESPONSES_CSV.into(),
        })))
    }
}
