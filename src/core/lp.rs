//! LP assembly (docs/conventions.md §3-§4, thesis 2-17..2-21, plus the steady-state
//! rows) and its solution with clarabel.

// dense linear algebra over rows and columns reads best with indices
#![allow(clippy::needless_range_loop)]

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus,
};
use nalgebra::DVector;

use super::CoreError;
use super::bounds::{PairBounds, SampleBound, Side};
use super::ipm::{band_ends, weighted_gram};
use super::qparam::MarkovData;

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
    /// N: rows of samples beyond it are the `held` tail.
    pub horizon: usize,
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
            horizon,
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

    /// Solves the LP with clarabel (P = 0, nonnegative cone, verbose off)
    /// and makes the answer trustworthy.
    ///
    /// Each attempt ([`ATTEMPTS`]: tolerances 1e-10 on the rows as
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
    pub fn solve(&self) -> LpSolution {
        self.solve_to(CERTIFIED)
    }

    /// [`LpProblem::solve`], stopping at the first answer certified to
    /// `certified` (relative): 1e-8 for designs; looser where a few digits
    /// suffice and the LP is large (gamma_limit at m*).
    pub fn solve_to(&self, certified: f64) -> LpSolution {
        let mut iterations = 0;
        let mut last = LpSolution::unsolved(SolveStatus::Numerical);
        let mut best: Option<(LpSolution, f64)> = None;
        for attempt in ATTEMPTS {
            let (sol, width) = self.solve_with(attempt, certified);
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

    /// The fast solver path: the dense interior-point method
    /// ([`LpProblem::interior_point`]), then [`LpProblem::finish`] exactly
    /// like a clarabel answer, accepted when within `certified`. None for
    /// anything else — not converged, infeasible, unbounded, a certificate
    /// too wide: the caller asks clarabel.
    ///
    /// Two rounds: an early stop (mean complementarity 1e-8 relative, the
    /// active set clear enough for the polish; without the early polish,
    /// 0.1 `certified` / m, where the certificate's gap term fits: for
    /// gamma_limit's 1e-6 this halved the m* LPs' cost on the mass-spring),
    /// then the same run carried on to full accuracy (from a fresh start if
    /// the first round failed).
    /// In the first round the simplex polish runs only for at most
    /// [`POLISH_EARLY_COLUMNS`] columns: its pivots cost O(k^3 + m k) each,
    /// and on gamma_limit's m* LPs (60 to 150 columns, dual degenerate) it
    /// costs 45–90 ms and mostly ends at its pivot limit, where the
    /// full-accuracy point's corrected certificate is 1e-11 wide after a
    /// few more iterations.
    pub fn solve_fast(&self, certified: f64) -> Option<LpSolution> {
        let n = self.n_var;
        let mut iterations = 0;
        let mut state = None;
        // without the early polish, the first stop is where the gap term of
        // the certificate (about m mu relative) fits within `certified`
        let early = n <= POLISH_EARLY_COLUMNS;
        let first = if early {
            1e-8
        } else {
            (0.1 * certified / self.n_rows().max(1) as f64).clamp(1e-14, 1e-8)
        };
        for (mu_stop, polish) in [(first, early), (1e-14, true)] {
            let Some(p) = self.interior_point_from(1e-9, mu_stop, 80, state.as_ref()) else {
                state = None;
                continue;
            };
            iterations += p.iterations;
            state = Some(p.state.clone());
            let found = self
                .finish_with(&p.x, &p.z, certified, polish)
                .filter(|(_, _, w)| *w <= certified)
                .map(|(x, z, _)| (x, z));
            if let Some((x, z)) = found {
                return Some(LpSolution::solved(x, z, iterations));
            }
        }
        None
    }

    /// [`LpProblem::solve_fast`] with the `held` tail screened: the tail
    /// rows (samples N+1 ..= tail_samples, two thirds of the mass-spring's
    /// 708) are rarely active, so the first round keeps every
    /// [`TAIL_STRIDE`]-th tail sample and the last; the full LP then
    /// certifies the reduced LP's answer (its duals, zero on the rows left
    /// out, are dual feasible for the full LP, and its point is raised to
    /// feasibility as in [`LpProblem::certify`]); when the certificate is
    /// wider than `certified`, the violated rows join and the reduced LP is
    /// solved again (at most 4 rounds). Exact: the reduced LP is a
    /// relaxation, so an optimum of it that satisfies every row is an
    /// optimum of the full LP. None as for `solve_fast` (the caller asks
    /// clarabel, on the full LP).
    pub fn solve_fast_screened(&self, certified: f64) -> Option<LpSolution> {
        let n = self.n_var;
        let m = self.n_rows();
        let h = self.horizon;
        let tail_of = |r: &RowMeta| match r.kind {
            RowKind::Sample(k) if k > h => Some(k),
            _ => None,
        };
        // at m* (more taps than the horizon has samples) the tail rows are
        // what the extra taps shape: every one of them counts
        let Some(last) = self
            .meta
            .iter()
            .filter_map(tail_of)
            .max()
            .filter(|_| n - 2 <= h)
        else {
            return self.solve_fast(certified);
        };
        let mut keep: Vec<bool> = self
            .meta
            .iter()
            .map(|r| tail_of(r).is_none_or(|k| (k - h).is_multiple_of(TAIL_STRIDE) || k == last))
            .collect();
        let mut iterations = 0;
        for _ in 0..4 {
            let rows: Vec<usize> = (0..m).filter(|&i| keep[i]).collect();
            let sub = self.subset(&rows);
            let sol = sub.solve_fast(certified)?;
            iterations += sol.iterations;
            let mut x = sol.q.clone();
            x.push(sol.gamma?);
            let mut z = vec![0.0; m];
            for (j, &i) in rows.iter().enumerate() {
                z[i] = sol.duals[j];
            }
            if let Some((xf, lower)) = self.certify(&x, &z)
                && certificate_width(xf[n - 1], lower) <= certified
            {
                return Some(LpSolution::solved(xf, z, iterations));
            }
            let mut added = false;
            for i in 0..m {
                if !keep[i] {
                    let ax: f64 = self.row(i).iter().zip(&x).map(|(a, v)| a * v).sum();
                    if ax > self.b[i] {
                        keep[i] = true;
                        added = true;
                    }
                }
            }
            if !added {
                return None;
            }
        }
        None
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
        }
    }

    /// An interior-point answer (x, z), from clarabel or the fast path,
    /// made trustworthy: the certificate's feasible point when its width is
    /// within `certified`, with the duals as given or else corrected to
    /// stationarity ([`LpProblem::correct_duals`]); else the simplex
    /// polish's exact vertex (width 0); else the narrower of the two
    /// certificates. None when x cannot be made feasible and the polish
    /// fails.
    pub fn finish(
        &self,
        x: &[f64],
        z: &[f64],
        certified: f64,
    ) -> Option<(Vec<f64>, Vec<f64>, f64)> {
        self.finish_with(x, z, certified, true)
    }

    /// [`LpProblem::finish`], with or without the polish.
    fn finish_with(
        &self,
        x: &[f64],
        z: &[f64],
        certified: f64,
        polish: bool,
    ) -> Option<(Vec<f64>, Vec<f64>, f64)> {
        let n = self.n_var;
        let width_of = |z: &[f64]| {
            self.certify(x, z)
                .map(|(xf, lower)| (certificate_width(xf[n - 1], lower), xf))
        };
        let as_given = width_of(z).map(|(w, xf)| (xf, z.to_vec(), w));
        if let Some(c) = as_given.as_ref().filter(|c| c.2 <= certified) {
            return Some(c.clone());
        }
        // (when x is infeasible beyond what gamma absorbs, no z certifies it)
        let corrected = as_given
            .as_ref()
            .and_then(|_| self.correct_duals(z))
            .and_then(|zc| width_of(&zc).map(|(w, xf)| (xf, zc, w)));
        if let Some(c) = corrected.as_ref().filter(|c| c.2 <= certified) {
            return Some(c.clone());
        }
        if let Some((xv, zv)) = polish.then(|| self.polish(x, z)).flatten() {
            return Some((xv, zv, 0.0));
        }
        match (as_given, corrected) {
            (Some(g), Some(c)) if c.2 < g.2 => Some(c),
            (g, c) => g.or(c),
        }
    }

    /// Duals made stationary: with r = e_gamma + A'z+ the dual residual of
    /// z+ = max(z, 0), the smallest correction in the z-weighted norm
    /// (min sum d_i^2 / z_i s.t. A'd = -r, d_i = 0 where z_i = 0):
    /// `d = Z A y`, `(A' Z A) y = -r` (Cholesky, twice for refinement),
    /// each z_i scaled by (1 + a_i'y), clipped at 0. An interior-point
    /// answer near the optimum keeps its residual in z, not in the
    /// objective: at gamma_limit's m* (60 to 150 columns) the term
    /// |r|inf |x|1 of the certificate is 1e-5 relative where the gap is
    /// 1e-10, and the correction removes it without moving a dual far
    /// (a dual basis of k rows would: those LPs are dual degenerate and
    /// their bases ill-conditioned). O(m k^2) ([`weighted_gram`]); None when
    /// A'ZA is singular.
    pub fn correct_duals(&self, z: &[f64]) -> Option<Vec<f64>> {
        let n = self.n_var;
        let mut zc: Vec<f64> = z.iter().map(|v| v.max(0.0)).collect();
        let g = n - 1;
        let ext = band_ends(&self.a, n);
        let dot = |i: usize, v: &[f64]| -> f64 {
            let (row, e) = (self.row(i), ext[i]);
            row[..e]
                .iter()
                .zip(&v[..e])
                .map(|(a, v)| a * v)
                .sum::<f64>()
                + row[g] * v[g]
        };
        for _ in 0..2 {
            // r = c + A'z
            let mut r = vec![0.0; n];
            r[g] = 1.0;
            for (i, zi) in zc.iter().enumerate().filter(|(_, zi)| **zi != 0.0) {
                let row = self.row(i);
                for (rj, a) in r[..ext[i]].iter_mut().zip(row) {
                    *rj += a * zi;
                }
                r[g] += row[g] * zi;
            }
            let nm = weighted_gram(&self.a, n, &ext, |i| zc[i]);
            let y = nm
                .cholesky()?
                .solve(&DVector::from_iterator(n, r.iter().map(|v| -v)));
            if !y.iter().all(|v| v.is_finite()) {
                return None;
            }
            for (i, zi) in zc.iter_mut().enumerate() {
                if *zi != 0.0 {
                    *zi = (*zi * (1.0 + dot(i, y.as_slice()))).max(0.0);
                }
            }
        }
        Some(zc)
    }

    /// One clarabel attempt; a solved answer comes with the relative width
    /// of its certificate (0 for a polished vertex).
    fn solve_with(&self, attempt: Attempt, certified: f64) -> (LpSolution, f64) {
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
            .finish(&sol.x, &unscaled_z, certified)
            .unwrap_or_else(|| (sol.x.clone(), unscaled_z, f64::INFINITY));
        (LpSolution::solved(x, duals, sol.iterations), w)
    }

    /// Bounds the optimum from an interior-point answer (x, z): returns a
    /// feasible point, x with gamma raised just enough to absorb every row
    /// violation (an upper bound on gamma*), and the dual bound
    /// `-b'z - |A'z + e_gamma|inf |x|1` (weak duality, with the dual
    /// residual charged against an estimate of |x*|1).
    /// None when a hard row (gamma coefficient 0) is violated by more than
    /// 1e-12 relative, so that raising gamma cannot make x feasible.
    pub fn certify(&self, x: &[f64], z: &[f64]) -> Option<(Vec<f64>, f64)> {
        let n = self.n_var;
        if !x.iter().chain(z).all(|v| v.is_finite()) {
            return None;
        }
        let xnorm = x.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let mut raise: f64 = 0.0;
        for i in 0..self.n_rows() {
            let row = self.row(i);
            let ax: f64 = row.iter().zip(x).map(|(a, v)| a * v).sum();
            let viol = ax - self.b[i];
            if viol > 0.0 {
                let g = row[n - 1];
                if g < 0.0 {
                    raise = raise.max(viol / -g);
                } else {
                    let rnorm = row.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                    if viol > 1e-12 * self.b[i].abs().max(1.0).max(rnorm * xnorm) {
                        return None;
                    }
                }
            }
        }
        let mut xf = x.to_vec();
        // one ulp of slack on top, so that the raised point is feasible in
        // floating point too
        xf[n - 1] += raise * (1.0 + 1e-12) + f64::EPSILON * xf[n - 1].abs();
        // gamma* = c'x* >= -b'z + r'x* with r = c + A'z for z >= 0 and
        // any feasible x*; |r'x*| is bounded by |r|inf |x*|1, with |x*|1
        // estimated by the near-optimal point's
        let mut r = vec![0.0; n];
        r[n - 1] = 1.0;
        for (i, zi) in z.iter().enumerate() {
            let zi = zi.max(0.0);
            for (rj, a) in r.iter_mut().zip(self.row(i)) {
                *rj += a * zi;
            }
        }
        let r_inf = r.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let x1: f64 = xf.iter().map(|v| v.abs()).sum();
        let lower: f64 = -self
            .b
            .iter()
            .zip(z)
            .map(|(b, z)| b * z.max(0.0))
            .sum::<f64>()
            - r_inf * x1;
        Some((xf, lower))
    }

    /// Solves the LP by the simplex method from `basis`, the optimal basis
    /// of a neighbouring LP of the same shape (a design one bound step
    /// away: only b and the gamma column differ): often optimal as it is,
    /// else a few pivots away ([`LpProblem::simplex`]). The vertex is
    /// certified like any answer ([`LpProblem::certify`]: gamma raised by
    /// any rounding-level violation; its duals are exact). Returns the
    /// answer and its optimal basis, or None (pivot limit, singular basis,
    /// a certificate wider than `certified`): the caller solves cold. At
    /// most 2 k + 20 pivots: a budget of 4 k + 40 cost the tank grid's
    /// design LPs 7 % and 29 % more in two comparisons, the mass-spring's
    /// the same (stalled degenerate pivots, then the cold solve anyway).
    pub fn solve_from_basis(
        &self,
        basis: &[usize],
        certified: f64,
    ) -> Option<(LpSolution, Vec<usize>)> {
        let cols = self.used_columns();
        if basis.len() != cols.len() {
            return None;
        }
        let v = self
            .simplex(&cols, basis.to_vec(), 2 * cols.len() + 20)
            .ok()?;
        let (xf, lower) = self.certify(&v.x, &v.z)?;
        (certificate_width(xf[self.n_var - 1], lower) <= certified)
            .then(|| (LpSolution::solved(xf, v.z, v.pivots), v.basis))
    }

    /// An optimal basis for an optimum (x, z), to start the simplex method
    /// on neighbouring LPs ([`LpProblem::solve_from_basis`]): the polish's
    /// vertex. None when the polish fails.
    pub fn optimal_basis(&self, x: &[f64], z: &[f64]) -> Option<Vec<usize>> {
        let cols = self.used_columns();
        let k = cols.len();
        let basis = self.start_basis(&cols, x, z)?;
        self.simplex(&cols, basis, 4 * k + 40).ok().map(|v| v.basis)
    }

    /// Polishes an interior-point optimum into an exact optimal vertex.
    ///
    /// Method: a starting basis of k linearly independent rows (k = number
    /// of variables that some row involves; the others are set to 0), the
    /// rows with the largest duals first (active at the optimum by
    /// complementarity), then the smallest slacks; then the simplex method
    /// on `min gamma s.t. A x <= b` from that basis: the vertex `A_B x = b_B`
    /// with basis duals `A_B' z_B = -e_gamma`. While a row is violated and
    /// z_B >= 0, a dual simplex step (the most violated row enters, the
    /// ratio test on `z_B - t A_B'^-1 a_j` picks the row that leaves); while
    /// x is feasible and some z_B < 0, a primal simplex step; when both fail,
    /// the cost is shifted (c~ = -A_B'|z_B|) until x is feasible. Bland's
    /// rule after 2 k pivots, against cycling; at most 4 k + 40 pivots (an
    /// IPM start is near its vertex; a degenerate LP that needs more costs
    /// seconds and is left to the certificate). The result is a vertex that
    /// is primal feasible (to 1e-12 relative) with a non-negative dual
    /// certificate: an optimum to rounding, however ill-conditioned the LP.
    ///
    /// Returns (x, z) with z the basis duals, or None (rank too low, a
    /// singular basis, the pivot limit): the certificate decides then.
    pub fn polish(&self, x: &[f64], z: &[f64]) -> Option<(Vec<f64>, Vec<f64>)> {
        let cols = self.used_columns();
        let k = cols.len();
        let basis = self.start_basis(&cols, x, z)?;
        self.simplex(&cols, basis, 4 * k + 40)
            .ok()
            .map(|v| (v.x, v.z))
    }
}

/// The relative width of a certificate: a feasible point's gamma against a
/// dual bound. Infinite (never accepted) when either is not finite or the
/// bound exceeds the feasible value by more than rounding (1e-9 relative):
/// weak duality then says the pair is not a certificate at all (an
/// infeasible LP's diverging dual, or garbage), not a narrow one.
fn certificate_width(feasible: f64, lower: f64) -> f64 {
    let scale = lower.abs().max(feasible.abs()).max(1.0);
    if !(feasible.is_finite() && lower.is_finite()) || lower - feasible > 1e-9 * scale {
        return f64::INFINITY;
    }
    (feasible - lower).max(0.0) / lower.abs().max(1.0)
}

/// A certificate narrower than this (relative) makes an answer final.
const CERTIFIED: f64 = 1e-8;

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

/// One way of calling clarabel.
#[derive(Debug, Clone, Copy)]
struct Attempt {
    tol: f64,
    scale_rows: bool,
    equilibrate: bool,
    short_step: bool,
}

/// The attempts of [`LpProblem::solve`], in order: the rows as assembled
/// (fastest on the shipped grids), rows scaled to unit norm, no
/// equilibration, a shorter step, and clarabel's default tolerance.
const ATTEMPTS: [Attempt; 5] = [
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
        assert_eq!(lp.solve().status, SolveStatus::Unbounded);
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
            let reference = lp.solve();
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
    /// interior point's own duals leave a residual |A'z + c| that the
    /// certificate charges against |x|1; the corrected duals are stationary
    /// to rounding, non-negative, and certify the same x to the duality gap.
    #[test]
    fn corrected_duals_certify_the_limit_lp() {
        let mode = SteadyState::Held { tail_samples: 57 };
        let lp = mass_spring_lp(mode, mode.limit_order(19));
        let n = lp.n_var;
        let p = lp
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
        let g8 = mass_spring_lp(mode, 8).solve().gamma.unwrap();
        assert!(g1 <= g8 * (1.0 + 1e-8), "{g1} vs m = 8: {g8}");
    }

    /// The screened tail ([`LpProblem::solve_fast_screened`]) gives the
    /// full LP's optimum: gamma equal to clarabel's on the full LP, and a
    /// point that satisfies every row, the tail rows left out included.
    #[test]
    fn screened_tail_gives_the_full_lps_optimum() {
        let mode = SteadyState::Held { tail_samples: 57 };
        for m in [4, 8, 12, 19] {
            let lp = mass_spring_lp(mode, m);
            let reference = lp.solve().gamma.expect("clarabel solves it");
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
}
