//! The reference solver: clarabel (P = 0, nonnegative cone), tried in
//! several settings (`ATTEMPTS`), each answer certified.

// dense linear algebra over rows and columns reads best with indices
#![allow(clippy::needless_range_loop)]

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SecondOrderConeT,
    SolverStatus, SupportedConeT,
};

use super::peak::PeakRows;
use super::{CERTIFIED, LpProblem, LpSolution, SolveStatus};

impl LpProblem {
    /// Solves the LP with clarabel (P = 0, nonnegative cone, verbose off)
    /// and makes the answer trustworthy.
    ///
    /// Each attempt (`ATTEMPTS`: tolerances 1e-10 on the rows as
    /// assembled, then rows scaled to unit norm, no equilibration, a shorter
    /// step, and clarabel's default 1e-8) gives a verdict or not. Infeasible
    /// and unbounded are taken as clarabel reports them. A (possibly
    /// "almost") solved point is certified ([`LpProblem::certify`]): gamma
    /// is raised just enough to make x feasible and kept when within 1e-8
    /// (relative) of the dual bound; otherwise it is polished into an exact
    /// optimal vertex by the simplex method ([`LpProblem::polish`]). These
    /// LPs can be so ill-conditioned that a residual of 1e-10 moves gamma
    /// by 1e-4 (seen on the shipped mass-spring grid at gamma ~ 2500, and
    /// by 7e-5 at gamma = 0.467). When no attempt is certified, the
    /// narrowest certificate is accepted if below 1e-6, else the status is
    /// `numerical`.
    pub fn solve_clarabel(&self) -> LpSolution {
        self.solve_to(CERTIFIED)
    }

    /// [`LpProblem::solve_clarabel`], stopping at the first answer certified to
    /// `certified` (relative): 1e-8 for designs; looser where a few digits
    /// suffice and the LP is large (gamma_limit at m*).
    pub fn solve_to(&self, certified: f64) -> LpSolution {
        self.solve_attempts(certified, true)
    }

    /// [`LpProblem::solve_to`] where a polished vertex must be certified
    /// by its own duals like any answer (not taken as exact): for a dual
    /// bound as tight as `certified` (gamma_limit), when the first answer's
    /// is not.
    pub fn solve_bound(&self, certified: f64) -> LpSolution {
        self.solve_attempts(certified, false)
    }

    fn solve_attempts(&self, certified: f64, trust_vertex: bool) -> LpSolution {
        let mut iterations = 0;
        let mut last = LpSolution::unsolved(SolveStatus::Numerical);
        let mut best: Option<(LpSolution, f64)> = None;
        for attempt in ATTEMPTS {
            if super::cancel::cancelled() {
                return LpSolution::unsolved(SolveStatus::Numerical);
            }
            let (sol, width) = self.solve_with(attempt, certified, trust_vertex);
            iterations += sol.iterations;
            match sol.status {
                SolveStatus::Infeasible | SolveStatus::Unbounded => {
                    return LpSolution { iterations, ..sol };
                }
                SolveStatus::Solved if width <= certified => {
                    return LpSolution { iterations, ..sol };
                }
                SolveStatus::Solved => {
                    if best.as_ref().is_none_or(|(_, w)| width < *w) {
                        best = Some((sol, width));
                    }
                }
                _ => last = sol,
            }
        }
        match best {
            // a feasible design whose gamma is within 1e-6 of the optimum
            Some((sol, width)) if width <= 1e-6 => LpSolution { iterations, ..sol },
            _ => LpSolution {
                iterations,
                ..LpSolution::unsolved(if last.status == SolveStatus::Solved {
                    SolveStatus::Numerical
                } else {
                    last.status
                })
            },
        }
    }

    /// One clarabel attempt; a solved answer comes with the relative width
    /// of its certificate (0 for a polished vertex).
    pub(crate) fn solve_with(
        &self,
        attempt: Attempt,
        certified: f64,
        trust_vertex: bool,
    ) -> (LpSolution, f64) {
        let tol = attempt.tol;
        let n = self.n_var;
        let m = self.n_rows();
        if m == 0 {
            return (LpSolution::unsolved(SolveStatus::Unbounded), f64::INFINITY);
        }
        // Rows scaled to unit infinity norm (the solution is unchanged; the
        // duals are scaled back below): the step coefficients of a row can
        // be 1e4 times its gamma coefficient, which stalls the interior
        // point method otherwise.
        let scale: Vec<f64> = (0..m)
            .map(|i| {
                let r = self.row(i).iter().fold(0.0f64, |acc, v| acc.max(v.abs()));
                if r > 0.0 && attempt.scale_rows {
                    1.0 / r
                } else {
                    1.0
                }
            })
            .collect();
        let b: Vec<f64> = self.b.iter().zip(&scale).map(|(b, s)| b * s).collect();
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
                    nzval.push(v * scale[i]);
                }
            }
            colptr.push(rowval.len());
        }
        let a = CscMatrix::new(m, n, colptr, rowval, nzval);
        let p = CscMatrix::<f64>::zeros((n, n));
        let mut c = vec![0.0; n];
        c[n - 1] = 1.0;
        let cones = [NonnegativeConeT(m)];
        let mut bld = DefaultSettingsBuilder::default();
        bld.verbose(false)
            .max_iter(200)
            .tol_gap_abs(tol)
            .tol_gap_rel(tol)
            .tol_feas(tol);
        if !attempt.equilibrate {
            bld.equilibrate_enable(false);
        }
        if attempt.short_step {
            bld.max_step_fraction(0.95);
        }
        let settings = bld.build().expect("valid clarabel settings");
        let mut solver = match DefaultSolver::new(&p, &c, &a, &b, &cones, settings) {
            Ok(s) => s,
            Err(_) => return (LpSolution::unsolved(SolveStatus::Numerical), f64::INFINITY),
        };
        // a cancellation in scope stops clarabel at its next iteration
        // (super::cancel::with_cancel)
        if let Some(flag) = super::cancel::cancel_flag() {
            solver
                .set_termination_callback(move |_| flag.load(std::sync::atomic::Ordering::Relaxed));
        }
        solver.solve();
        let sol = &solver.solution;
        let unscaled_z: Vec<f64> = sol.z.iter().zip(&scale).map(|(z, s)| z * s).collect();
        let status = match sol.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => SolveStatus::Solved,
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
            let unsolved = LpSolution {
                iterations: sol.iterations,
                ..LpSolution::unsolved(status)
            };
            return (unsolved, f64::INFINITY);
        }
        // (x, z): certified near the dual bound, else an exact vertex, else
        // the feasible point with the width of its certificate
        let (x, duals, w) = self
            .finish_with(&sol.x, &unscaled_z, certified, true, trust_vertex)
            .unwrap_or_else(|| (sol.x.clone(), unscaled_z, f64::INFINITY));
        (LpSolution::solved(x, duals, sol.iterations), w)
    }
}

impl LpProblem {
    /// The step rows of this LP with each peak bound as exact second-order
    /// cones instead of polygon rows: `|H(e^{jω_f h})| <= M` at every grid
    /// frequency, i.e. `(M, Re H, Im H)` (`(t, Re H, Im H)` for a
    /// [`PeakRows::variable`] peak) in the cone of dimension 3 with
    /// `H = W + R Q` affine in q (docs/conventions.md §10's rows are an inner
    /// approximation of it). clarabel at 1e-10, no certificate or polish
    /// (an SOCP has no vertex): the reference of the polygon's gap,
    /// `gamma(inner p-gon) >= gamma_soc >= gamma(outer p-gon)`.
    pub fn solve_with_peak_cones(&self, peaks: &[PeakRows]) -> LpSolution {
        let n = self.n_var;
        let m = self.n_rows();
        // rows of [A; cone rows] as (dense row, b)
        let mut rows: Vec<(Vec<f64>, f64)> =
            (0..m).map(|i| (self.row(i).to_vec(), self.b[i])).collect();
        let mut cones: Vec<SupportedConeT<f64>> = vec![NonnegativeConeT(m)];
        for pk in peaks {
            let d = &pk.data;
            for f in 0..d.omega.len() {
                // s = b - A x: s0 = M, s1 = Re H, s2 = Im H
                let mut re = vec![0.0; n];
                let mut im = vec![0.0; n];
                let ne = d.entries;
                for e in 0..ne {
                    let mut c = d.r[f * ne + e];
                    for k in 0..(n - 1) / ne {
                        re[k * ne + e] = -c.re;
                        im[k * ne + e] = -c.im;
                        c *= d.delay[f];
                    }
                }
                // s0 = M, or t (the last variable) for a variable peak
                if pk.variable {
                    let mut t = vec![0.0; n];
                    t[n - 1] = -1.0;
                    rows.push((t, 0.0));
                } else {
                    rows.push((vec![0.0; n], pk.peak));
                }
                rows.push((re, d.w[f].re));
                rows.push((im, d.w[f].im));
                cones.push(SecondOrderConeT(3));
            }
        }
        let total = rows.len();
        let mut colptr = vec![0];
        let (mut rowval, mut nzval) = (Vec::new(), Vec::new());
        for j in 0..n {
            for (i, (r, _)) in rows.iter().enumerate() {
                if r[j] != 0.0 {
                    rowval.push(i);
                    nzval.push(r[j]);
                }
            }
            colptr.push(rowval.len());
        }
        let a = CscMatrix::new(total, n, colptr, rowval, nzval);
        let b: Vec<f64> = rows.iter().map(|(_, b)| *b).collect();
        let p = CscMatrix::<f64>::zeros((n, n));
        let mut c = vec![0.0; n];
        c[n - 1] = 1.0;
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .max_iter(400)
            .tol_gap_abs(1e-10)
            .tol_gap_rel(1e-10)
            .tol_feas(1e-10)
            .build()
            .expect("valid clarabel settings");
        let Ok(mut solver) = DefaultSolver::new(&p, &c, &a, &b, &cones, settings) else {
            return LpSolution::unsolved(SolveStatus::Numerical);
        };
        solver.solve();
        let sol = &solver.solution;
        match sol.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {
                LpSolution::solved(sol.x.clone(), sol.z[..m].to_vec(), sol.iterations)
            }
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                LpSolution::unsolved(SolveStatus::Infeasible)
            }
            SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible => {
                LpSolution::unsolved(SolveStatus::Unbounded)
            }
            _ => LpSolution::unsolved(SolveStatus::Numerical),
        }
    }
}

/// One way of calling clarabel.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Attempt {
    pub(crate) tol: f64,
    pub(crate) scale_rows: bool,
    pub(crate) equilibrate: bool,
    pub(crate) short_step: bool,
}

/// The attempts of [`LpProblem::solve_clarabel`], in order: the rows as assembled
/// (fastest on the shipped grids), rows scaled to unit norm, no
/// equilibration, a shorter step, and clarabel's default tolerance.
pub(crate) const ATTEMPTS: [Attempt; 5] = [
    Attempt {
        tol: 1e-10,
        scale_rows: false,
        equilibrate: true,
        short_step: false,
    },
    Attempt {
        tol: 1e-10,
        scale_rows: true,
        equilibrate: true,
        short_step: false,
    },
    Attempt {
        tol: 1e-10,
        scale_rows: false,
        equilibrate: false,
        short_step: false,
    },
    Attempt {
        tol: 1e-10,
        scale_rows: true,
        equilibrate: true,
        short_step: true,
    },
    Attempt {
        tol: 1e-8,
        scale_rows: false,
        equilibrate: true,
        short_step: false,
    },
];
