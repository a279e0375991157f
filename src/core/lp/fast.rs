//! The fast solver path: the dense interior point, stopped early where the
//! certificate allows, the `held` tail screened, and the simplex method
//! from a neighbouring design's optimal basis (warm starts).

// dense linear algebra over rows and columns reads best with indices
#![allow(clippy::needless_range_loop)]

use super::certificate::certificate_width;
use super::ipm::IpmState;
use super::simplex::Vertex;
use super::{LpProblem, LpSolution, POLISH_EARLY_COLUMNS, RowKind, RowMeta, TAIL_STRIDE};

impl LpProblem {
    /// The fast solver path: the dense interior-point method
    /// ([`DenseLp::interior_point`](super::DenseLp::interior_point)), then [`LpProblem::finish`] exactly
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
        self.solve_fast_from(certified, None).0
    }

    /// [`LpProblem::solve_fast`] with the interior point's first round
    /// started from `start` (e.g. [`IpmState::extended_to`] from the
    /// previous constraint-generation round), cold without one; also the
    /// interior point's last iterate, to start the next round from.
    pub fn solve_fast_from(
        &self,
        certified: f64,
        start: Option<IpmState>,
    ) -> (Option<LpSolution>, Option<IpmState>) {
        let n = self.n_var;
        let mut iterations = 0;
        let mut state = start;
        // without the early polish, the first stop is where the gap term of
        // the certificate (about m mu relative) fits within `certified`
        let early = n <= POLISH_EARLY_COLUMNS;
        let first = if early {
            1e-8
        } else {
            (0.1 * certified / self.n_rows().max(1) as f64).clamp(1e-14, 1e-8)
        };
        // the set-up (row scales, groups, packed rows) serves both rounds
        let mut setup = self.dense().ipm_setup();
        // an interior-point answer finished and certified within `certified`
        let certify = |p: &super::ipm::IpmPoint, polish: bool| {
            self.finish_with(&p.x, &p.z, certified, polish, true)
                .filter(|(_, _, w)| *w <= certified)
                .map(|(x, z, _)| (x, z))
        };
        let mut stalled = Vec::new();
        for (mu_stop, polish) in [(first, early), (1e-14, true)] {
            let run = setup
                .as_mut()
                .and_then(|s| s.run(1e-9, mu_stop, 80, state.as_ref()));
            let p = match run {
                Some(p) if !p.stalled => p,
                other => {
                    stalled.extend(other);
                    state = None;
                    continue;
                }
            };
            iterations += p.iterations;
            state = Some(p.state.clone());
            if let Some((x, z)) = certify(&p, polish) {
                return (Some(LpSolution::solved(x, z, iterations)), state);
            }
        }
        // a round whose normal equations lost definiteness before its stop
        // ended at its last iterate: certified as it is (polished), before
        // the caller goes to clarabel (the P+ quadruple tank's design LPs at
        // Q order 16, ~1 s each by clarabel)
        for p in stalled {
            iterations += p.iterations;
            if let Some((x, z)) = certify(&p, true) {
                return (Some(LpSolution::solved(x, z, iterations)), None);
            }
        }
        (None, state)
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

    /// Solves the LP by the simplex method from `basis`, the optimal basis
    /// of a neighbouring LP of the same shape (a design one bound step
    /// away: only b and the gamma column differ): often optimal as it is,
    /// else a few pivots away ([`DenseLp::simplex`](super::DenseLp::simplex)). The vertex is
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
        let cols = self.dense().used_columns();
        self.solve_from_basis_within(basis, certified, 2 * cols.len() + 20)
    }

    /// [`LpProblem::solve_from_basis`] with at most `max_pivots` pivots.
    pub fn solve_from_basis_within(
        &self,
        basis: &[usize],
        certified: f64,
        max_pivots: usize,
    ) -> Option<(LpSolution, Vec<usize>)> {
        let cols = self.dense().used_columns();
        if basis.len() != cols.len() {
            return None;
        }
        self.simplex_certified(&cols, basis.to_vec(), max_pivots, certified)
    }

    /// The simplex method from the basis [`DenseLp::start_basis`](super::DenseLp::start_basis)
    /// picks at a point (x, z) near an optimum (the rows with the largest
    /// duals, then the smallest slacks), at most `max_pivots` pivots,
    /// certified as in [`LpProblem::solve_from_basis`]. For an LP whose
    /// interior is thin, where the interior point stalls: the second stage
    /// (docs/conventions.md §13) started from the first LP's optimum.
    pub fn solve_from_point(
        &self,
        x: &[f64],
        z: &[f64],
        certified: f64,
        max_pivots: usize,
    ) -> Option<(LpSolution, Vec<usize>)> {
        let lp = self.dense();
        let cols = lp.used_columns();
        let basis = lp.start_basis(&cols, x, z)?;
        self.simplex_certified(&cols, basis, max_pivots, certified)
    }

    /// The simplex method from `basis`, its vertex certified (gamma raised
    /// by any rounding-level violation) within `certified`.
    fn simplex_certified(
        &self,
        cols: &[usize],
        basis: Vec<usize>,
        max_pivots: usize,
        certified: f64,
    ) -> Option<(LpSolution, Vec<usize>)> {
        let v = self.dense().simplex(cols, basis, max_pivots).ok()?;
        let (xf, lower) = self.certify(&v.x, &v.z)?;
        (certificate_width(xf[self.n_var - 1], lower) <= certified)
            .then(|| (LpSolution::solved(xf, v.z, v.pivots), v.basis))
    }

    /// An optimal basis for an optimum (x, z), to start the simplex method
    /// on neighbouring LPs ([`LpProblem::solve_from_basis`]): the polish's
    /// vertex. None when the polish fails.
    pub fn optimal_basis(&self, x: &[f64], z: &[f64]) -> Option<Vec<usize>> {
        self.polished_vertex(x, z).map(|v| v.basis)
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
        self.polished_vertex(x, z).map(|v| (v.x, v.z))
    }

    /// The vertex of [`LpProblem::polish`].
    pub fn polished_vertex(&self, x: &[f64], z: &[f64]) -> Option<Vertex> {
        let lp = self.dense();
        let cols = lp.used_columns();
        let basis = lp.start_basis(&cols, x, z)?;
        lp.simplex(&cols, basis, 4 * cols.len() + 40).ok()
    }
}
