//! LP assembly (DESIGN.md §1, thesis 2-17..2-21, plus the steady-state
//! rows) and its solution with clarabel.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus,
};

use super::CoreError;
use super::bounds::{PairBounds, SampleBound, Side};
use super::qparam::MarkovData;

/// What the LP enforces beyond the horizon N (DESIGN.md §2), with the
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
}

/// Origin of one LP row: the pair (index into the design's bound list),
/// the bound, and where it applies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RowMeta {
    pub pair: usize,
    pub kind: RowKind,
    pub bound: SampleBound,
}

/// `minimize gamma  s.t.  A x <= b`, x = [q_0 .. q_m, gamma] (m + 2 variables).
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
}

impl LpProblem {
    /// Assembles the LP for Q order m from the Markov data and the pairs'
    /// bounds on 0..=N, plus the steady-state rows of `mode`.
    ///
    /// Errors when the Markov data is shorter than the last constrained
    /// sample.
    pub fn assemble(
        md: &MarkovData,
        bounds: &[PairBounds],
        q_order: usize,
        horizon: usize,
        mode: SteadyState,
    ) -> Result<Self, CoreError> {
        let last = mode.last_sample(horizon);
        if md.len <= last {
            return Err(CoreError::Dimension(format!(
                "Markov data has {} samples, the LP needs {}",
                md.len,
                last + 1
            )));
        }
        let n_var = q_order + 2;
        let mut lp = Self {
            n_var,
            a: Vec::new(),
            b: Vec::new(),
            meta: Vec::new(),
        };
        for (pi, pb) in bounds.iter().enumerate() {
            let pm = md.pair(pb.pair.output, pb.pair.input);
            for sb in &pb.rows {
                lp.push_sample(pi, *sb, &pm.step_r, &pm.step_w, q_order);
            }
            if mode != SteadyState::Horizon {
                for sb in &pb.at_horizon {
                    let sigma = sign(sb.side);
                    let row_start = lp.a.len();
                    lp.a.resize(row_start + n_var, sigma * pm.r_dc);
                    lp.a[row_start + n_var - 1] = -sigma * (sb.bound - sb.desired);
                    lp.b.push(sigma * (sb.desired - pm.w_dc));
                    lp.meta.push(RowMeta {
                        pair: pi,
                        kind: RowKind::Final,
                        bound: *sb,
                    });
                }
            }
            if let SteadyState::Held { .. } = mode {
                for k in horizon + 1..=last {
                    for sb in &pb.at_horizon {
                        let held = SampleBound { k, ..*sb };
                        lp.push_sample(pi, held, &pm.step_r, &pm.step_w, q_order);
                    }
                }
            }
        }
        Ok(lp)
    }

    fn push_sample(
        &mut self,
        pair: usize,
        sb: SampleBound,
        step_r: &[f64],
        step_w: &[f64],
        m: usize,
    ) {
        let sigma = sign(sb.side);
        let k = sb.k;
        let row_start = self.a.len();
        self.a.resize(row_start + self.n_var, 0.0);
        for l in 0..=k.min(m) {
            self.a[row_start + l] = sigma * step_r[k - l];
        }
        self.a[row_start + self.n_var - 1] = -sigma * (sb.bound - sb.desired);
        self.b.push(sigma * (sb.desired - step_w[k]));
        self.meta.push(RowMeta {
            pair,
            kind: RowKind::Sample(k),
            bound: sb,
        });
    }

    pub fn n_rows(&self) -> usize {
        self.meta.len()
    }

    /// Row i of A.
    pub fn row(&self, i: usize) -> &[f64] {
        &self.a[i * self.n_var..(i + 1) * self.n_var]
    }

    /// Solves the LP with clarabel (P = 0, nonnegative cone, verbose off,
    /// gap and feasibility tolerances 1e-10).
    pub fn solve(&self) -> LpSolution {
        let n = self.n_var;
        let m = self.n_rows();
        if m == 0 {
            return LpSolution::unsolved(SolveStatus::Unbounded);
        }
        // CSC from the dense row-major rows, dropping exact zeros
        let mut colptr = Vec::with_capacity(n + 1);
        let mut rowval = Vec::new();
        let mut nzval = Vec::new();
        colptr.push(0);
        for j in 0..n {
            for i in 0..m {
                let v = self.a[i * n + j];
                if v != 0.0 {
                    rowval.push(i);
                    nzval.push(v);
                }
            }
            colptr.push(rowval.len());
        }
        let a = CscMatrix::new(m, n, colptr, rowval, nzval);
        let p = CscMatrix::<f64>::zeros((n, n));
        let mut c = vec![0.0; n];
        c[n - 1] = 1.0;
        let cones = [NonnegativeConeT(m)];
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .max_iter(200)
            .tol_gap_abs(1e-10)
            .tol_gap_rel(1e-10)
            .tol_feas(1e-10)
            .build()
            .expect("valid clarabel settings");
        let mut solver = match DefaultSolver::new(&p, &c, &a, &self.b, &cones, settings) {
            Ok(s) => s,
            Err(_) => return LpSolution::unsolved(SolveStatus::Numerical),
        };
        solver.solve();
        let sol = &solver.solution;
        let status = match sol.status {
            SolverStatus::Solved => SolveStatus::Solved,
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                SolveStatus::Infeasible
            }
            SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible => {
                SolveStatus::Unbounded
            }
            SolverStatus::MaxIterations | SolverStatus::MaxTime => SolveStatus::MaxIterations,
            _ => SolveStatus::Numerical,
        };
        if status != SolveStatus::Solved {
            return LpSolution {
                iterations: sol.iterations,
                ..LpSolution::unsolved(status)
            };
        }
        LpSolution {
            status,
            gamma: Some(sol.x[n - 1]),
            q: sol.x[..n - 1].to_vec(),
            duals: sol.z.clone(),
            iterations: sol.iterations,
        }
    }
}

fn sign(side: Side) -> f64 {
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
    use super::*;
    use crate::core::bounds::{BoundSpec, Pair, RawBound};
    use crate::core::lti::TransferFunction;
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
            step_r,
            step_w: vec![0.0; 5],
            r_dc: 2.0,
            w_dc: 0.0,
        };
        let md = MarkovData {
            len: 5,
            nz: 1,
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
        let sol = lp.solve();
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
        assert_eq!(lp.solve().status, SolveStatus::Infeasible);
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
        assert_eq!(lp.solve().status, SolveStatus::Unbounded);
    }

    /// Optimality of clarabel's answer checked by the KKT conditions of
    /// `min c'x s.t. Ax <= b` (dual: `A'z + c = 0, z >= 0`, zero gap
    /// `c'x + b'z`), independently of the solver's own status, on the
    /// thesis mass-spring LP in every steady-state mode.
    #[test]
    fn clarabel_optimum_satisfies_kkt_on_the_mass_spring_lp() {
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
        for mode in [
            SteadyState::Horizon,
            SteadyState::Final,
            SteadyState::Held { tail_samples: 57 },
        ] {
            let prep =
                PreparedPlant::new(&plant, StabilizerKind::Dlqr, mode.last_sample(19) + 1).unwrap();
            let pbs: Vec<PairBounds> = specs.iter().map(|(p, s)| s.expand(*p, 19, 0.05)).collect();
            let lp = LpProblem::assemble(&prep.markov, &pbs, 8, 19, mode).unwrap();
            let sol = lp.solve();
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
