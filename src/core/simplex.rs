//! A dense simplex method for the design LPs `min gamma s.t. A x <= b`
//! (x = [q; gamma], k <= a few hundred columns, hundreds to thousands of
//! rows): the engine of [`LpProblem::polish`], started from an
//! interior-point answer's active rows.
//!
//! A basis is k linearly independent rows B; its vertex solves
//! `A_B x = b_B` and its duals `A_B' z_B = -e_gamma`. It is optimal when x
//! satisfies every row (primal feasible, to 1e-12 relative) and z_B >= 0
//! (dual feasible): then (x, z) is an exact certificate of optimality up to
//! rounding, however ill-conditioned the LP.

use nalgebra::{DMatrix, DVector};

use super::lp::LpProblem;

/// Why the simplex method stopped without an optimum.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SimplexStop {
    /// A dual ray: no x satisfies the rows.
    Infeasible,
    /// A primal ray: gamma decreases without bound.
    Unbounded,
    /// Fewer than k independent rows, or a singular basis matrix.
    Singular,
    /// The pivot limit.
    PivotLimit,
}

/// An optimal vertex.
#[derive(Debug, Clone)]
pub struct Vertex {
    /// The full variable vector (unused columns 0).
    pub x: Vec<f64>,
    /// Row duals (0 off the basis).
    pub z: Vec<f64>,
    /// The optimal basis (row indices).
    pub basis: Vec<usize>,
    pub pivots: u32,
}

impl LpProblem {
    /// Columns that some row involves (the others are fixed at 0).
    pub fn used_columns(&self) -> Vec<usize> {
        let n = self.n_var;
        let m = self.n_rows();
        (0..n)
            .filter(|&j| (0..m).any(|i| self.a[i * n + j] != 0.0))
            .collect()
    }

    /// A starting basis of k = cols.len() linearly independent rows: the
    /// rows with the largest duals `z` first (active at an interior-point
    /// optimum by complementarity), then the smallest normalized slacks at
    /// `x`, each kept when independent of those before (Gram-Schmidt twice,
    /// threshold 1e-8). None when fewer than k are independent.
    pub fn start_basis(&self, cols: &[usize], x: &[f64], z: &[f64]) -> Option<Vec<usize>> {
        let n = self.n_var;
        let m = self.n_rows();
        let k = cols.len();
        let rnorm: Vec<f64> = (0..m)
            .map(|i| self.row(i).iter().map(|v| v * v).sum::<f64>().sqrt())
            .collect();
        let slack0: Vec<f64> = (0..m)
            .map(|i| {
                let ax: f64 = self.row(i).iter().zip(x).map(|(a, v)| a * v).sum();
                (self.b[i] - ax) / rnorm[i].max(1e-300)
            })
            .collect();
        let zmax = z.iter().fold(0.0f64, |a, v| a.max(*v));
        let weight = |i: usize| z[i] * rnorm[i];
        let wmax = (0..m).map(weight).fold(0.0f64, f64::max).max(1e-300);
        let strong = |i: usize| weight(i) > 1e-7 * wmax && zmax > 0.0;
        let mut order: Vec<usize> = (0..m).filter(|i| rnorm[*i] > 0.0).collect();
        order.sort_by(|&i, &j| {
            match (strong(i), strong(j)) {
                (true, true) => weight(j).total_cmp(&weight(i)),
                (true, false) => std::cmp::Ordering::Less,
                (false, true) => std::cmp::Ordering::Greater,
                (false, false) => slack0[i].total_cmp(&slack0[j]),
            }
            .then(i.cmp(&j))
        });
        let mut ortho: Vec<Vec<f64>> = Vec::with_capacity(k);
        let mut basis = Vec::with_capacity(k);
        for i in order {
            let mut v: Vec<f64> = cols.iter().map(|&j| self.a[i * n + j] / rnorm[i]).collect();
            for _ in 0..2 {
                for q in &ortho {
                    let d: f64 = q.iter().zip(&v).map(|(a, b)| a * b).sum();
                    v.iter_mut().zip(q).for_each(|(vi, qi)| *vi -= d * qi);
                }
            }
            let norm = v.iter().map(|a| a * a).sum::<f64>().sqrt();
            if norm > 1e-8 {
                v.iter_mut().for_each(|a| *a /= norm);
                ortho.push(v);
                basis.push(i);
                if basis.len() == k {
                    return Some(basis);
                }
            }
        }
        None
    }

    /// The simplex method on `min gamma s.t. A x <= b` over the columns
    /// `cols` from `basis` (k row indices).
    ///
    /// While a row is violated and z_B >= 0, a dual simplex step (the most
    /// violated row enters, the ratio test on `z_B - t A_B'^-1 a_j` picks
    /// the row that leaves); while x is feasible and some z_B < 0, a primal
    /// simplex step; when both fail, the cost is shifted (c~ = -A_B'|z_B|)
    /// until x is feasible. Bland's rule after 2 k pivots, against cycling;
    /// at most `max_pivots`. The basis matrix is factorized afresh at every
    /// pivot (k is small): O(k^3 + m k) per pivot.
    pub fn simplex(
        &self,
        cols: &[usize],
        mut basis: Vec<usize>,
        max_pivots: usize,
    ) -> Result<Vertex, SimplexStop> {
        let b = &self.b;
        let n = self.n_var;
        let m = self.n_rows();
        let k = cols.len();
        let g = cols
            .iter()
            .position(|&j| j == n - 1)
            .ok_or(SimplexStop::Unbounded)?;
        if basis.len() != k {
            return Err(SimplexStop::Singular);
        }
        // the rows restricted to the columns in use, row-major m x k
        let restricted: Vec<f64>;
        let ar: &[f64] = if k == n {
            &self.a
        } else {
            restricted = (0..m)
                .flat_map(|i| cols.iter().map(move |&j| (i, j)))
                .map(|(i, j)| self.a[i * n + j])
                .collect();
            &restricted
        };
        let row = |i: usize| -> &[f64] { &ar[i * k..(i + 1) * k] };
        let rnorm: Vec<f64> = (0..m)
            .map(|i| row(i).iter().map(|v| v * v).sum::<f64>().sqrt())
            .collect();
        let mut in_basis = vec![false; m];
        for &i in &basis {
            in_basis[i] = true;
        }
        let mut cvec = DVector::zeros(k);
        cvec[g] = -1.0;
        let mut slack = vec![0.0; m];
        // phase A: a shifted cost for which the start is dual feasible,
        // until primal feasible; phase B: the true cost (None)
        let mut shifted: Option<DVector<f64>> = None;
        let mut pivots = 0u32;
        for iter in 0..max_pivots {
            let bland = iter >= 2 * k;
            let ab = DMatrix::from_fn(k, k, |r, c| ar[basis[r] * k + c]);
            let bb = DVector::from_iterator(k, basis.iter().map(|i| b[*i]));
            let ab_lu = ab.clone().lu();
            let xv = ab_lu.solve(&bb).ok_or(SimplexStop::Singular)?;
            let abt = ab.transpose().lu();
            let zb = abt
                .solve(shifted.as_ref().unwrap_or(&cvec))
                .ok_or(SimplexStop::Singular)?;
            let zb_max = zb.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            let xnorm = xv.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            // most violated row (Bland: the first violated one, late on)
            let mut enter: Option<(usize, f64)> = None;
            for i in 0..m {
                if rnorm[i] == 0.0 {
                    continue;
                }
                let ax: f64 = row(i).iter().zip(xv.iter()).map(|(a, v)| a * v).sum();
                slack[i] = b[i] - ax;
                let viol = -slack[i] / b[i].abs().max(1.0).max(rnorm[i] * xnorm);
                if viol > 1e-12 && enter.is_none_or(|(_, w)| viol > w && !bland) {
                    enter = Some((i, viol));
                }
            }
            // most negative basis dual (Bland: the first)
            let mut negative: Option<(usize, f64)> = None;
            #[allow(clippy::needless_range_loop)]
            for r in 0..k {
                if zb[r] < -1e-9 * zb_max && negative.is_none_or(|(_, v)| zb[r] < v && !bland) {
                    negative = Some((r, zb[r]));
                }
            }
            if shifted.is_some() {
                if enter.is_none() {
                    shifted = None; // primal feasible: back to the true cost
                    continue;
                }
                negative = None; // dual feasible for c~ by construction
            } else if enter.is_some() && negative.is_some() {
                // c~ = -A_B' |z_B|: the basis is dual feasible for c~
                let zabs = zb.map(|v| v.abs().max(1e-12 * zb_max));
                shifted = Some(-(ab.transpose() * zabs));
                continue;
            }
            match (enter, negative) {
                (None, None) => {
                    let mut x = vec![0.0; n];
                    for (c, &col) in cols.iter().enumerate() {
                        x[col] = xv[c];
                    }
                    let mut z = vec![0.0; m];
                    for (r, &i) in basis.iter().enumerate() {
                        z[i] = zb[r].max(0.0);
                    }
                    return Ok(Vertex {
                        x,
                        z,
                        basis,
                        pivots,
                    });
                }
                (Some((j, _)), None) => {
                    // dual simplex: row j enters; the ratio test on
                    // z_B - t w, A_B' w = a_j, picks the row that leaves
                    let w = abt
                        .solve(&DVector::from_column_slice(row(j)))
                        .ok_or(SimplexStop::Singular)?;
                    let wmax_abs = w.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                    let mut leave: Option<(usize, f64)> = None;
                    for r in 0..k {
                        if w[r] > 1e-12 * wmax_abs {
                            let t = zb[r].max(0.0) / w[r];
                            if leave
                                .is_none_or(|(lr, lt)| t < lt || (t == lt && basis[r] < basis[lr]))
                            {
                                leave = Some((r, t));
                            }
                        }
                    }
                    let (r, _) = leave.ok_or(SimplexStop::Infeasible)?;
                    in_basis[basis[r]] = false;
                    in_basis[j] = true;
                    basis[r] = j;
                }
                (None, Some((r, _))) => {
                    // primal simplex: row r leaves along A_B d = -e_r;
                    // the ratio test on the slacks picks the row that enters
                    let mut er = DVector::zeros(k);
                    er[r] = -1.0;
                    let d = ab_lu.solve(&er).ok_or(SimplexStop::Singular)?;
                    let dnorm = d.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                    let mut enter: Option<(usize, f64)> = None;
                    for i in 0..m {
                        if rnorm[i] == 0.0 || in_basis[i] {
                            continue;
                        }
                        let ad: f64 = row(i).iter().zip(d.iter()).map(|(a, v)| a * v).sum();
                        if ad > 1e-12 * rnorm[i] * dnorm {
                            let t = slack[i].max(0.0) / ad;
                            if enter.is_none_or(|(ei, et)| t < et || (t == et && i < ei)) {
                                enter = Some((i, t));
                            }
                        }
                    }
                    let (i, _) = enter.ok_or(SimplexStop::Unbounded)?;
                    in_basis[basis[r]] = false;
                    in_basis[i] = true;
                    basis[r] = i;
                }
                (Some(_), Some(_)) => unreachable!("shifted above"),
            }
            pivots += 1;
        }
        Err(SimplexStop::PivotLimit)
    }
}
