//! summary.json, the record of one design (`qsweep design`), as typed
//! serde structs: every key with its meaning. Written through a
//! `serde_json::Value`, so its keys are sorted; an absent value (and a
//! non-finite number) is `null`.

use serde::Serialize;

use crate::core::margins::Margins;

/// summary.json's `lp.certificate`: how a lower bound is proven.
pub const CERTIFICATE_METHOD: &str =
    "exact dual feasibility on a basis, verified in double-double (Rump; docs/conventions.md §7)";

/// summary.json.
#[derive(Debug, Clone, Serialize)]
pub struct DesignSummary {
    /// `qsweep <version>`.
    pub tool: String,
    pub sweep_file: String,
    pub name: String,
    /// The LP's status (`solved`, `infeasible`, ...).
    pub status: String,
    /// The optimal gamma (None unless solved).
    pub gamma: Option<f64>,
    /// gamma <= 1 (within the feasibility tolerance).
    pub feasible: bool,
    /// gamma at m* (docs/conventions.md §6), with `design.gamma_limit`.
    pub gamma_limit: Option<f64>,
    /// What gamma_limit is: the limit, or an upper bound of it.
    pub gamma_limit_is: String,
    /// The pairs whose bounds bind.
    pub binding: Vec<String>,
    pub controller_order: Option<usize>,
    pub plant_order: usize,
    pub q_order: usize,
    pub horizon: usize,
    /// [s]
    pub sample_time: f64,
    pub steady_state: String,
    pub last_constrained_sample: usize,
    pub stabilizer: String,
    pub lp: LpSummary,
    pub peaks: Vec<PeakSummary>,
    /// Why the design is `invalid_spec`.
    pub invalid_spec: Option<String>,
    pub notes: Vec<String>,
    pub pairs: Vec<PairSummary>,
    pub verification: Option<VerificationSummary>,
    pub margins: Option<LoopMargins>,
    pub reduction: Option<ReductionSummary>,
    pub then: Option<ThenSummary>,
    pub baselines: Vec<BaselineSummary>,
    /// The run row this design rebuilds (`design --from`; absent otherwise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub from: Option<RowSource>,
}

/// summary.json's `from`: the run row a design rebuilds
/// (`qsweep design --from`) and what that row recorded.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RowSource {
    pub run_dir: String,
    /// `design_id N` or `frontier row K`.
    pub row: String,
    /// The axis values written, `name = value`, in axis order.
    pub values: Vec<(String, f64)>,
    /// The row's status (`solved`, ...; a frontier row's verdict).
    pub status: String,
    /// The row's gamma (None when empty).
    pub gamma: Option<f64>,
}

/// summary.json's `lp`: who solved the design's LP, and its size.
#[derive(Debug, Clone, Serialize)]
pub struct LpSummary {
    pub solver: String,
    pub rows: usize,
    /// With peak bounds: the peak rows the constraint generation added.
    pub peak_rows_generated: Option<usize>,
    pub peak_rounds: Option<usize>,
    pub variables: usize,
    pub iterations: u32,
    /// The proven lower bound on the LP's optimum (docs/conventions.md
    /// §7); null where none was reached.
    pub gamma_lower: Option<f64>,
    /// `(gamma - gamma_lower) / max(1, |gamma_lower|)`.
    pub certified_width: Option<f64>,
    /// The same for gamma_limit: the m* LP's gamma against its proven
    /// bound.
    pub limit_certified_width: Option<f64>,
    /// How the lower bounds are proven.
    pub certificate: String,
}

/// One peak bound's grid, rows and check at the design's Q.
#[derive(Debug, Clone, Serialize)]
pub struct PeakSummary {
    pub pair: String,
    pub peak: f64,
    /// [rad/s]
    pub band: [f64; 2],
    pub frequencies: usize,
    pub polygon_sides: usize,
    pub rows: usize,
    /// The peak rows bind (a dual above 1e-6 of the total on one of
    /// them); null when the LP was not solved.
    pub binding: Option<bool>,
    pub grid_max: Option<f64>,
    pub grid_max_omega: Option<f64>,
    pub row_excess: Option<f64>,
    pub dense_max: Option<f64>,
    pub dense_max_omega: Option<f64>,
    pub dense_excess: Option<f64>,
}

/// One bounded pair: its share of the duals and its behaviour beyond the
/// horizon.
#[derive(Debug, Clone, Serialize)]
pub struct PairSummary {
    pub pair: String,
    pub dual_mass: Option<f64>,
    pub dual_share: Option<f64>,
    pub binding: Option<bool>,
    pub desired: Option<f64>,
    pub final_value: Option<f64>,
    pub final_in_bounds: Option<bool>,
    pub tail_max_violation: Option<f64>,
}

/// The design checked by time simulation of the recovered controller.
#[derive(Debug, Clone, Serialize)]
pub struct VerificationSummary {
    pub simulated_samples: usize,
    pub max_prediction_error: f64,
    pub closed_loop_pole_max: f64,
    pub closed_loop_stable: bool,
    pub structure_residual: f64,
    pub q_block_nilpotent: bool,
    pub tail_ok: bool,
}

/// A loop's margins (docs/conventions.md §6): ms, mt, gm, pm (null:
/// infinite), sm and the frequencies [rad/s] of the peaks and crossovers.
/// With several actuators or measurements ms and mt are singular-value
/// peaks (of S_o, T_o) and gm, pm are not defined: absent, with
/// `"loop_at_a_time": false`.
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
pub enum MarginsSummary {
    LoopAtATime {
        ms: f64,
        mt: f64,
        gm: Option<f64>,
        pm: Option<f64>,
        sm: f64,
        ms_omega: f64,
        mt_omega: f64,
        gm_omega: Option<f64>,
        pm_omega: Option<f64>,
    },
    Sigma {
        ms: f64,
        mt: f64,
        sm: f64,
        ms_omega: f64,
        mt_omega: f64,
        loop_at_a_time: bool,
    },
}

impl From<&Margins> for MarginsSummary {
    fn from(m: &Margins) -> Self {
        if m.loop_at_a_time {
            Self::LoopAtATime {
                ms: m.ms,
                mt: m.mt,
                gm: m.gm,
                pm: m.pm,
                sm: m.sm(),
                ms_omega: m.ms_omega,
                mt_omega: m.mt_omega,
                gm_omega: m.gm_omega,
                pm_omega: m.pm_omega,
            }
        } else {
            Self::Sigma {
                ms: m.ms,
                mt: m.mt,
                sm: m.sm(),
                ms_omega: m.ms_omega,
                mt_omega: m.mt_omega,
                loop_at_a_time: false,
            }
        }
    }
}

/// The design's margins from the Q data, those of the loop closed with the
/// recovered controller (`direct`), and the largest difference of the two.
#[derive(Debug, Clone, Serialize)]
pub struct LoopMargins {
    #[serde(flatten)]
    pub margins: MarginsSummary,
    pub direct: MarginsSummary,
    pub two_way_difference: f64,
    /// The shippable margins the loop misses (docs/conventions.md §9: ms
    /// <= 2, gm >= 2, pm >= 30 deg), as `ms 12.9900 > 2`; empty when none.
    pub fragile: Vec<String>,
}

/// summary.json's `reduction`: the reduced controller, or why the
/// reduction failed.
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
pub enum ReductionSummary {
    Failed { error: String },
    Reduced(Box<ReducedSummary>),
}

/// A reduced controller (docs/conventions.md §7) and its checks.
#[derive(Debug, Clone, Serialize)]
pub struct ReducedSummary {
    pub method: String,
    pub tolerance: f64,
    pub threshold: f64,
    pub hankel_singular_values: Vec<f64>,
    pub lyapunov_residual: f64,
    pub unstable_order: usize,
    pub full_order: usize,
    pub full_gamma_equivalent: Option<f64>,
    pub orders: Vec<OrderSummary>,
    pub reduced_order: usize,
    /// None: infinite (unstable, or a hard row violated).
    pub reduced_gamma: Option<f64>,
    pub reduced_gamma_simulated: Option<f64>,
    pub margins: Option<MarginsSummary>,
    /// The reduced controller's file.
    pub controller: String,
    pub responses: String,
}

/// One order the reduction tried.
#[derive(Debug, Clone, Serialize)]
pub struct OrderSummary {
    pub order: usize,
    pub stable: Option<bool>,
    pub closed_loop_pole_max: Option<f64>,
    pub gamma_equivalent: Option<f64>,
    pub ms: Option<f64>,
    pub meets: bool,
}

/// summary.json's `then`: the second stage (docs/conventions.md §13).
#[derive(Debug, Clone, Serialize)]
pub struct ThenSummary {
    pub objective: String,
    pub pairs: Vec<String>,
    pub gamma_cap: String,
    pub cap: f64,
    pub status: String,
    /// t*.
    pub value: Option<f64>,
    /// The first LP's controller's largest |H| over the pairs.
    pub first_stage_value: Option<f64>,
    pub gamma: Option<f64>,
    /// How far the answer's taps were pulled toward the first LP's to
    /// meet the bounds (docs/conventions.md §13; 0: not at all).
    pub pull: f64,
    pub rows: usize,
    pub full_rows: usize,
    pub rounds: usize,
    pub first_stage_margins: Option<MarginsSummary>,
}

/// A baseline controller's loop on the same bounds.
#[derive(Debug, Clone, Serialize)]
pub struct BaselineSummary {
    pub name: String,
    pub margins: Option<MarginsSummary>,
    pub responses: String,
    pub stable: bool,
    pub closed_loop_pole_max: f64,
    pub gamma_equivalent: Option<f64>,
    pub gamma_equivalent_markov: Option<f64>,
}
