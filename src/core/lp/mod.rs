//! The design LP `minimize gamma s.t. A x <= b` over x = [q; gamma]: the
//! problem data and its outcome here, and in the submodules, one concern
//! each (as in Clarabel.rs):
//! - [`assemble`]: the rows from the Markov data and the bounds
//!   (docs/conventions.md §3-§5, thesis 2-17..2-21, plus the steady-state
//!   rows);
//! - [`clarabel`]: the reference solver's driver;
//! - [`certificate`]: an answer made trustworthy (weak duality, dual
//!   correction, the polish);
//! - [`cholesky`]: the dense factorization of the normal equations;
//! - [`fast`]: the fast path (interior point, simplex from a neighbour's
//!   basis, the screened tail);
//! - [`ipm`]: the dense interior-point method on the normal equations;
//! - [`peak`]: peak bounds' rows (docs/conventions.md §10) and constraint generation;
//! - [`simplex`]: the dense simplex method;
//! - [`solve`]: the one entry, [`LpProblem::solve`], that chooses among them;
//! - [`cancel`]: a stop flag over the LPs under way ([`cancel::with_cancel`]).

// dense linear algebra over rows and columns reads best with indices
#![allow(clippy::needless_range_loop)]

use super::bounds::{SampleBound, Side};

pub mod assemble;
pub mod cancel;
pub mod certificate;
pub mod cholesky;
pub mod clarabel;
pub mod fast;
pub mod gram;
pub mod ipm;
pub mod peak;
pub mod proof;
pub mod simplex;
pub mod solve;

/// What the LP enforces beyond the horizon N (docs/conventions.md §5), with the
/// bounds in force at sample N.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SteadyState {
    /// Nothing beyond N (the thesis).
    Horizon,
    /// The final value `W(1) + R(1) Q(1)` within the bounds at N.
    Final,
    /// `Final`, and the bounds at N on every sample N+1 ..= tail_samples.
    Held { tail_samples: usize },
}

impl SteadyState {
    pub fn name(&self) -> &'static str {
        match self {
            Self::Horizon => "horizon",
            Self::Final => "final",
            Self::Held { .. } => "held",
        }
    }

    /// The mode named `name` (`horizon`, `final`, `held`), for a horizon N
    /// and a held tail as written (None: 3N).
    pub fn parse(name: &str, horizon: usize, tail_samples: Option<usize>) -> Option<Self> {
        let mode = match name {
            "horizon" => Self::Horizon,
            "final" => Self::Final,
            "held" => Self::Held { tail_samples: 0 },
            _ => return None,
        };
        Some(mode.for_horizon(horizon, tail_samples))
    }

    /// The same mode for another horizon N (or tail as written): `held`'s
    /// tail is `tail_samples`, else 3N.
    pub fn for_horizon(self, horizon: usize, tail_samples: Option<usize>) -> Self {
        match self {
            Self::Held { .. } => Self::Held {
                tail_samples: tail_samples.unwrap_or(3 * horizon),
            },
            other => other,
        }
    }

    /// The last sample the LP constrains: N, or tail_samples in `held`.
    pub fn last_sample(&self, horizon: usize) -> usize {
        match self {
            Self::Held { tail_samples } => (*tail_samples).max(horizon),
            _ => horizon,
        }
    }

    /// The Q order m* at which the LP over every stable Q is solved exactly:
    /// N (`horizon`), N + 1 (`final`), tail_samples + 1 (`held`).
    pub fn limit_order(&self, horizon: usize) -> usize {
        match self {
            Self::Horizon => horizon,
            Self::Final => horizon + 1,
            Self::Held { tail_samples } => (*tail_samples).max(horizon) + 1,
        }
    }
}

/// Where an LP row comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RowKind {
    /// A bound at sample k (k > N only in `held`).
    Sample(usize),
    /// The final value.
    Final,
    /// A peak bound's row at grid frequency `frequency` and polygon side
    /// `side` ([`peak`]).
    Peak { frequency: usize, side: usize },
}

/// Origin of one LP row: the pair (index into the design's bound list),
/// the bound, and where it applies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RowMeta {
    pub pair: usize,
    pub kind: RowKind,
    pub bound: SampleBound,
}

/// `minimize gamma  s.t.  A x <= b`, x = [q_0 .. q_m, gamma] (m + 2
/// variables; with nu actuators and ny measurements each q_l is the tap
/// Q_l's nq = nu·ny entries row-major, nq (m + 1) + 1 variables).
///
/// Row for a bound b with desired d at sample k, sign σ = +1 (upper) or
/// −1 (lower) (2-19..2-21):
/// `σ sum_{l<=min(k,m)} stepR(k-l) q_l − σ (b − d) gamma <= σ (d − stepW(k))`;
/// for the final value stepR(k−l) is replaced by R(1) for every l and
/// stepW(k) by W(1).
#[derive(Debug, Clone)]
pub struct LpProblem {
    pub n_var: usize,
    /// Row-major, `rows.len() == meta.len() * n_var`.
    pub a: Vec<f64>,
    pub b: Vec<f64>,
    pub meta: Vec<RowMeta>,
    /// N: rows of samples beyond it are the `held` tail.
    pub horizon: usize,
    /// nq: the entries of one tap (column j is entry j mod nq of tap
    /// j / nq).
    pub tap_entries: usize,
}

/// The LP `minimize x_last s.t. A x <= b` as the dense methods see it
/// ([`ipm`], [`simplex`]): A row-major, m x `n_var`, its last column
/// gamma's. They know nothing of pairs, samples or modes.
#[derive(Debug, Clone, Copy)]
pub struct DenseLp<'a> {
    pub n_var: usize,
    pub a: &'a [f64],
    pub b: &'a [f64],
}

impl<'a> DenseLp<'a> {
    pub fn n_rows(&self) -> usize {
        self.b.len()
    }

    /// Row i of A.
    pub fn row(&self, i: usize) -> &'a [f64] {
        &self.a[i * self.n_var..(i + 1) * self.n_var]
    }
}

impl LpProblem {
    /// The LP's rows as the dense methods see them.
    pub fn dense(&self) -> DenseLp<'_> {
        DenseLp {
            n_var: self.n_var,
            a: &self.a,
            b: &self.b,
        }
    }

    pub fn n_rows(&self) -> usize {
        self.meta.len()
    }

    /// Row i of A.
    pub fn row(&self, i: usize) -> &[f64] {
        &self.a[i * self.n_var..(i + 1) * self.n_var]
    }

    /// `minimize x_last s.t. A x <= b` from dense row-major rows (m x
    /// `n_var`, the last column gamma's), with no pairs or samples behind
    /// them (every row's meta is a placeholder), one entry per tap: an LP
    /// of any origin for the solvers and the proof (tests, probes).
    pub fn from_dense(n_var: usize, a: Vec<f64>, b: Vec<f64>) -> LpProblem {
        assert_eq!(a.len(), b.len() * n_var, "A is m x n_var");
        let meta = RowMeta {
            pair: 0,
            kind: RowKind::Sample(0),
            bound: SampleBound {
                k: 0,
                side: Side::Upper,
                bound: 1.0,
                desired: 0.0,
            },
        };
        LpProblem {
            n_var,
            meta: vec![meta; b.len()],
            a,
            b,
            horizon: 0,
            tap_entries: 1,
        }
    }

    /// The LP of the given rows only (in that order).
    pub fn subset(&self, rows: &[usize]) -> LpProblem {
        LpProblem {
            n_var: self.n_var,
            a: rows
                .iter()
                .flat_map(|&i| self.row(i).iter().copied())
                .collect(),
            b: rows.iter().map(|&i| self.b[i]).collect(),
            meta: rows.iter().map(|&i| self.meta[i]).collect(),
            horizon: self.horizon,
            tap_entries: self.tap_entries,
        }
    }
}

/// A certificate narrower than this (relative) makes an answer final:
/// every design LP and every m* LP (gamma_limit) is solved to it.
pub const CERTIFIED: f64 = 1e-8;

/// The first round of [`LpProblem::solve_fast_screened`] keeps every
/// TAIL_STRIDE-th sample of the `held` tail (and its last). Measured on
/// the shipped grids (design_lp thread-seconds, one thread; unscreened
/// 4.1 s mass-spring, 7.8 s tank): stride 2: 4.6 and 5.1 s, 4: 4.1 and
/// 3.7, 8: 3.4 and 3.0, 16: 3.3 and 2.7, only the last sample: 3.5 and
/// 2.5.
pub const TAIL_STRIDE: usize = 16;

/// The most columns for which [`LpProblem::solve_fast`] polishes its
/// early-stopped point; above, carrying the interior point on to full
/// accuracy is cheaper than the pivots. Measured on the shipped grids
/// (design LPs of 6 to 51 columns, one thread, design_lp thread-seconds):
/// 32 columns 5.3 s (mass-spring) and 13.4 s (tank), 16: 4.2 s and 8.0 s,
/// 12: 4.3 and 8.1, 8: 4.5 and 7.9.
pub const POLISH_EARLY_COLUMNS: usize = 16;

pub(crate) fn sign(side: Side) -> f64 {
    match side {
        Side::Upper => 1.0,
        Side::Lower => -1.0,
    }
}

/// Outcome of a design's LP. Solver outcomes are data, never errors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SolveStatus {
    /// An optimum was found (gamma may still exceed 1: bounds not met).
    Solved,
    /// No q meets the rows (possible with hard rows, b = d).
    Infeasible,
    /// gamma is unbounded below (only one-sided rows).
    Unbounded,
    /// The spec cannot be met by construction (desired outside [lower, upper]);
    /// the LP is not solved.
    InvalidSpec,
    /// The solver's iteration limit.
    MaxIterations,
    /// The solver reported a numerical failure.
    Numerical,
}

impl SolveStatus {
    pub const ALL: [SolveStatus; 6] = [
        Self::Solved,
        Self::Infeasible,
        Self::Unbounded,
        Self::InvalidSpec,
        Self::MaxIterations,
        Self::Numerical,
    ];

    pub fn as_str(&self) -> &'static str {
        match self {
            Self::Solved => "solved",
            Self::Infeasible => "infeasible",
            Self::Unbounded => "unbounded",
            Self::InvalidSpec => "invalid_spec",
            Self::MaxIterations => "max_iterations",
            Self::Numerical => "numerical",
        }
    }
}

impl std::fmt::Display for SolveStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The LP's answer.
#[derive(Debug, Clone, PartialEq)]
pub struct LpSolution {
    pub status: SolveStatus,
    pub gamma: Option<f64>,
    /// Taps q_0 .. q_m (empty unless solved).
    pub q: Vec<f64>,
    /// Dual variables of the rows (empty unless solved).
    pub duals: Vec<f64>,
    pub iterations: u32,
}

impl LpSolution {
    /// A solved answer from the full variable vector x = [q; gamma].
    pub fn solved(mut x: Vec<f64>, duals: Vec<f64>, iterations: u32) -> Self {
        let gamma = x.pop();
        Self {
            status: SolveStatus::Solved,
            gamma,
            q: x,
            duals,
            iterations,
        }
    }

    pub fn unsolved(status: SolveStatus) -> Self {
        Self {
            status,
            gamma: None,
            q: Vec::new(),
            duals: Vec::new(),
            iterations: 0,
        }
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::certificate::certificate_width;
    use super::*;
    use crate::core::bounds::{BoundSpec, Pair, PairBounds, RawBound};
    use crate::core::lti::TransferFunction;
    use crate::core::qparam::MarkovData;
    use crate::core::qparam::PairMarkov;

    /// Section 2.5: Y(z) = Q(z)/(z - 0.5) · z/(z - 1), Q of order 3, so
    /// stepR is the step response of 1/(z - 0.5) and W = 0.
    fn section_2_5() -> (MarkovData, Vec<PairBounds>) {
        let r = TransferFunction {
            num: vec![1.0],
            den: vec![1.0, -0.5],
        }
        .to_state_space()
        .unwrap();
        let step_r: Vec<f64> = r.step(5).iter().map(|m| m[(0, 0)]).collect();
        let pm = PairMarkov {
            step_r: vec![step_r],
            step_w: vec![0.0; 5],
            r_dc: vec![2.0],
            w_dc: 0.0,
        };
        let md = MarkovData {
            len: 5,
            nz: 1,
            nw: 2,
            pairs: vec![pm.clone(), pm],
        };
        // Y(1..4) in [1,2], [3,4], [1,2], [0,1]; desired the midpoints
        let lo = [1.0, 3.0, 1.0, 0.0];
        let mut raw = Vec::new();
        for (i, l) in lo.iter().enumerate() {
            let mid = l + 0.5;
            raw.push(RawBound {
                t: i + 1,
                bound: l + 1.0,
                desired: mid,
            });
            raw.push(RawBound {
                t: i + 1,
                bound: *l,
                desired: mid,
            });
        }
        let spec = BoundSpec::Samples(raw);
        spec.validate(4).unwrap();
        let pb = spec.expand(
            Pair {
                output: 0,
                input: 0,
            },
            4,
            1.0,
        );
        (md, vec![pb])
    }

    #[test]
    fn section_2_5_coefficient_matrix_and_feasibility() {
        let (md, pb) = section_2_5();
        let lp = LpProblem::assemble(&md, &pb, 3, 4, SteadyState::Horizon).unwrap();
        assert_eq!(lp.n_rows(), 8);
        let au = [
            [1.0, 0.0, 0.0, 0.0],
            [1.5, 1.0, 0.0, 0.0],
            [1.75, 1.5, 1.0, 0.0],
            [1.875, 1.75, 1.5, 1.0],
        ];
        // rows come per sample: upper then lower (2-23 stacked per sample)
        for k in 0..4 {
            let up = lp.row(2 * k);
            let lo = lp.row(2 * k + 1);
            for l in 0..4 {
                assert_eq!(up[l], au[k][l], "upper row {k} col {l}");
                assert_eq!(lo[l], -au[k][l], "lower row {k} col {l}");
            }
            // thesis right-hand sides with gamma = 1: 2 4 2 1 | -1 -3 -1 0
            let ub = [2.0, 4.0, 2.0, 1.0][k];
            let lb = [1.0, 3.0, 1.0, 0.0][k];
            assert!((lp.b[2 * k] - up[4] - ub).abs() < 1e-15);
            assert!((lp.b[2 * k + 1] - lo[4] + lb).abs() < 1e-15);
        }
        let sol = lp.solve_clarabel();
        assert_eq!(sol.status, SolveStatus::Solved);
        // four equations, four unknowns: the midpoints are reachable, gamma = 0
        let g = sol.gamma.unwrap();
        assert!(g.abs() < 1e-8, "gamma {g}");
        let want = [1.5, 1.25, -3.0, 0.0];
        for (q, w) in sol.q.iter().zip(want) {
            assert!((q - w).abs() < 1e-7, "q {:?}", sol.q);
        }
    }

    #[test]
    fn hard_conflicting_rows_are_infeasible_and_one_sided_unbounded() {
        let (md, _) = section_2_5();
        // s(1) >= 2 hard (raw, desired = bound) and s <= 1 hard (action, upper = desired)
        let p = Pair {
            output: 0,
            input: 0,
        };
        let low = BoundSpec::Samples(vec![RawBound {
            t: 1,
            bound: 2.0,
            desired: 2.0,
        }])
        .expand(p, 4, 1.0);
        let high = BoundSpec::Action {
            desired: 1.0,
            upper: Some(1.0),
            lower: Some(-1.0),
        }
        .expand(p, 4, 1.0);
        let lp =
            LpProblem::assemble(&md, &[low.clone(), high], 3, 4, SteadyState::Horizon).unwrap();
        assert_eq!(lp.solve_clarabel().status, SolveStatus::Infeasible);
        // the fast path gives no answer: the design falls back to clarabel
        assert!(lp.solve_fast(1e-8).is_none());
        let upper_only = BoundSpec::Samples(vec![RawBound {
            t: 2,
            bound: 1.0,
            desired: 0.0,
        }])
        .expand(
            Pair {
                output: 0,
                input: 0,
            },
            4,
            1.0,
        );
        let lp = LpProblem::assemble(&md, &[upper_only], 3, 4, SteadyState::Horizon).unwrap();
        assert_eq!(lp.solve_clarabel().status, SolveStatus::Unbounded);
        assert!(lp.solve_fast(1e-8).is_none());
    }

    /// The thesis mass-spring LP (3.2.3 bounds, N = 19) at Q order m.
    fn mass_spring_lp(mode: SteadyState, q_order: usize) -> LpProblem {
        use crate::core::bounds::Settling;
        use crate::core::design::PreparedPlant;
        use crate::core::plant::{MassSpringParameters, Plant};
        use crate::core::qparam::StabilizerKind;
        let plant = Plant::mass_spring(&MassSpringParameters::thesis(), 0.05).unwrap();
        let rej = |d: f64| BoundSpec::Reject {
            desired: d,
            limit: 3.0,
            settling: Some(Settling {
                settle_time: 0.8,
                steady_error: 0.01,
            }),
        };
        let specs = [
            (
                Pair {
                    output: 0,
                    input: 0,
                },
                BoundSpec::Action {
                    desired: 1.0,
                    upper: Some(4.0),
                    lower: Some(-4.0),
                },
            ),
            (
                Pair {
                    output: 0,
                    input: 1,
                },
                BoundSpec::Action {
                    desired: 0.0,
                    upper: Some(4.0),
                    lower: Some(-4.0),
                },
            ),
            (
                Pair {
                    output: 1,
                    input: 0,
                },
                rej(0.0),
            ),
            (
                Pair {
                    output: 1,
                    input: 1,
                },
                rej(-1.0),
            ),
            (
                Pair {
                    output: 2,
                    input: 0,
                },
                rej(0.0),
            ),
            (
                Pair {
                    output: 2,
                    input: 1,
                },
                rej(0.0),
            ),
        ];
        let prep =
            PreparedPlant::new(&plant, StabilizerKind::Dlqr, mode.last_sample(19) + 1).unwrap();
        let pbs: Vec<PairBounds> = specs.iter().map(|(p, s)| s.expand(*p, 19, 0.05)).collect();
        LpProblem::assemble(&prep.markov, &pbs, q_order, 19, mode).unwrap()
    }

    /// Optimality of clarabel's answer checked by the KKT conditions of
    /// `min c'x s.t. Ax <= b` (dual: `A'z + c = 0, z >= 0`, zero gap
    /// `c'x + b'z`), independently of the solver's own status, on the
    /// thesis mass-spring LP in every steady-state mode.
    #[test]
    fn clarabel_optimum_satisfies_kkt_on_the_mass_spring_lp() {
        for mode in [
            SteadyState::Horizon,
            SteadyState::Final,
            SteadyState::Held { tail_samples: 57 },
        ] {
            let lp = mass_spring_lp(mode, 8);
            let reference = lp.solve_clarabel();
            // the fast path (dense interior point + certificate/polish) must
            // satisfy the same conditions and agree with clarabel
            let fast = lp.solve_fast(1e-8).expect("a certified fast optimum");
            let (g0, g1) = (reference.gamma.unwrap(), fast.gamma.unwrap());
            assert!(
                (g0 - g1).abs() <= 1e-8 * g0.abs().max(1.0),
                "{mode:?}: {g0} vs {g1}"
            );
            for sol in [reference, fast] {
                assert_eq!(sol.status, SolveStatus::Solved);
                let mut x = sol.q.clone();
                x.push(sol.gamma.unwrap());
                let n = lp.n_var;
                let bnorm = lp.b.iter().fold(1.0f64, |m, v| m.max(v.abs()));
                let mut dual = vec![0.0; n];
                dual[n - 1] = 1.0; // c
                let mut gap = x[n - 1];
                for i in 0..lp.n_rows() {
                    let row = lp.row(i);
                    let ax: f64 = row.iter().zip(&x).map(|(a, v)| a * v).sum();
                    assert!(
                        ax - lp.b[i] <= 1e-8 * bnorm,
                        "{mode:?} row {i} violated by {}",
                        ax - lp.b[i]
                    );
                    let z = sol.duals[i];
                    assert!(z >= -1e-12);
                    for j in 0..n {
                        dual[j] += row[j] * z;
                    }
                    gap += lp.b[i] * z;
                }
                let dres = dual.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                assert!(dres < 1e-8, "{mode:?}: dual residual {dres}");
                assert!(gap.abs() < 1e-8, "{mode:?}: duality gap {gap}");
            }
        }
    }

    /// The dual correction at gamma_limit's m* (58 taps, 708 rows): the
    /// interior point's own duals leave a residual |A'z + c|; the
    /// corrected duals are stationary to rounding, non-negative, and their
    /// proven bound certifies the same x to the duality gap.
    #[test]
    fn corrected_duals_certify_the_limit_lp() {
        let mode = SteadyState::Held { tail_samples: 57 };
        let lp = mass_spring_lp(mode, mode.limit_order(19));
        let n = lp.n_var;
        let p = lp
            .dense()
            .interior_point(1e-10, 1e-16, 80)
            .expect("an interior point");
        let residual = |z: &[f64]| {
            let mut r = vec![0.0; n];
            r[n - 1] = 1.0;
            for (i, zi) in z.iter().enumerate() {
                for (rj, a) in r.iter_mut().zip(lp.row(i)) {
                    *rj += a * zi.max(0.0);
                }
            }
            r.iter().fold(0.0f64, |m, v| m.max(v.abs()))
        };
        let zc = lp.correct_duals(&p.z).expect("corrected duals");
        assert!(zc.iter().all(|v| *v >= 0.0));
        let (before, after) = (residual(&p.z), residual(&zc));
        assert!(after < 1e-12 && after < before, "{before} -> {after}");
        let width = |z: &[f64]| {
            let (xf, lower) = lp.certify(&p.x, z).expect("x feasible up to gamma");
            certificate_width(xf[n - 1], lower)
        };
        assert!(width(&zc) < 1e-9, "{} -> {}", width(&p.z), width(&zc));
        // the fast path and clarabel at gamma_limit's accuracy agree
        let fast = lp.solve_fast(1e-6).expect("a certified fast optimum");
        let reference = lp.solve_to(1e-6);
        let (g0, g1) = (reference.gamma.unwrap(), fast.gamma.unwrap());
        assert!((g0 - g1).abs() <= 2e-6 * g0.abs(), "{g0} vs {g1}");
        // and at m* no Q of order 8 does better
        let g8 = mass_spring_lp(mode, 8).solve_clarabel().gamma.unwrap();
        assert!(g1 <= g8 * (1.0 + 1e-8), "{g1} vs m = 8: {g8}");
    }

    /// A constraint-generation round started from the round before's last
    /// iterate ([`ipm::IpmState::extended_to`]; the earlier round's rows a
    /// prefix of this one's, here the m* LP without its last pair's rows):
    /// the same certified optimum as a cold start and as clarabel, in
    /// fewer interior-point iterations; no start for an LP whose rows do
    /// not extend the earlier one's.
    #[test]
    fn a_round_from_the_round_befores_iterate_gives_the_cold_optimum() {
        let mode = SteadyState::Held { tail_samples: 57 };
        let lp = mass_spring_lp(mode, mode.limit_order(19));
        let m = lp.n_rows();
        let last_pair = lp.meta[m - 1].pair;
        let prefix: Vec<usize> = (0..m)
            .take_while(|&i| lp.meta[i].pair != last_pair)
            .collect();
        assert!(!prefix.is_empty() && prefix.len() < m);
        let earlier = lp.subset(&prefix);
        let (solved, state) = earlier.solve_fast_from(1e-8, None);
        assert!(solved.is_some());
        let state = state.expect("the earlier round's iterate");
        let start = state.extended_to(&lp.dense(), 0.1).expect("rows appended");
        assert_eq!(
            (start.x.len(), start.s.len(), start.z.len()),
            (lp.n_var, m, m)
        );
        assert!(start.s.iter().chain(&start.z).all(|v| *v > 0.0));
        let (warm, _) = lp.solve_fast_from(1e-8, Some(start));
        let warm = warm.expect("certified from the warm start");
        let cold = lp.solve_fast(1e-8).expect("certified cold");
        let reference = lp.solve_clarabel().gamma.expect("clarabel solves it");
        for g in [warm.gamma.unwrap(), cold.gamma.unwrap()] {
            assert!(
                (g - reference).abs() <= 2e-8 * reference.abs().max(1.0),
                "{g} vs {reference}"
            );
        }
        assert!(
            warm.iterations < cold.iterations,
            "{} vs {}",
            warm.iterations,
            cold.iterations
        );
        // fewer rows than the iterate has, or other columns: no start
        assert!(
            state
                .extended_to(&lp.subset(&prefix[..10]).dense(), 0.1)
                .is_none()
        );
        let narrower = mass_spring_lp(mode, 8);
        assert!(state.extended_to(&narrower.dense(), 0.1).is_none());
    }

    /// The screened tail ([`LpProblem::solve_fast_screened`]) gives the
    /// full LP's optimum: gamma equal to clarabel's on the full LP, and a
    /// point that satisfies every row, the tail rows left out included.
    #[test]
    fn screened_tail_gives_the_full_lps_optimum() {
        let mode = SteadyState::Held { tail_samples: 57 };
        for m in [4, 8, 12, 19] {
            let lp = mass_spring_lp(mode, m);
            let reference = lp.solve_clarabel().gamma.expect("clarabel solves it");
            let screened = lp.solve_fast_screened(1e-8).expect("certified");
            let g = screened.gamma.unwrap();
            assert!(
                (g - reference).abs() <= 2e-8 * reference.abs().max(1.0),
                "m = {m}: {g} vs {reference}"
            );
            let mut x = screened.q.clone();
            x.push(g);
            for i in 0..lp.n_rows() {
                let ax: f64 = lp.row(i).iter().zip(&x).map(|(a, v)| a * v).sum();
                assert!(
                    ax - lp.b[i] <= 1e-9 * lp.b[i].abs().max(1.0),
                    "m = {m}: row {i}"
                );
            }
            assert!(screened.duals.iter().all(|z| *z >= 0.0));
        }
    }

    /// An LP solved in a raised cancellation scope stops at once, on
    /// either solver, without a solution and without falling back; the
    /// same LP outside the scope (or with the flag down) is solved.
    #[test]
    fn a_raised_cancellation_stops_the_lp_and_a_lowered_one_does_not() {
        use super::cancel::with_cancel;
        use super::solve::{LpRequest, Solver, WarmStart};
        use std::sync::Arc;
        use std::sync::atomic::AtomicBool;
        let lp = mass_spring_lp(SteadyState::Final, 12);
        for solver in [Solver::Fast, Solver::Clarabel] {
            let solve = || lp.solve(LpRequest::warm(solver, CERTIFIED, WarmStart::Off));
            let raised = Arc::new(AtomicBool::new(true));
            let cut = with_cancel(Some(&raised), solve);
            assert_ne!(cut.solution.status, SolveStatus::Solved, "{solver:?}");
            assert_eq!(cut.solution.iterations, 0, "{solver:?}");
            let lowered = Arc::new(AtomicBool::new(false));
            let whole = with_cancel(Some(&lowered), solve);
            assert_eq!(whole.solution.status, SolveStatus::Solved, "{solver:?}");
            // the scope ends with the call
            assert_eq!(solve().solution.gamma, whole.solution.gamma);
        }
    }
}
