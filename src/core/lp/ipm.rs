//! A dense primal-dual interior-point method for the design LPs
//! `min gamma s.t. A x <= b` (x = [q; gamma], k = m + 2 columns, hundreds
//! to a few thousand dense rows): Mehrotra's predictor-corrector on the
//! k x k normal equations, the fast solver path.
//!
//! With slacks s = b - A x >= 0 and duals z >= 0 (stationarity
//! `A'z + c = 0`, c = e_gamma), each Newton step solves
//! `(A' W A) dx = -r_d - A' S^-1 (Z r_p - r_c)`, W = Z S^-1, then
//! `ds = -r_p - A dx`, `dz = S^-1 (Z r_p - r_c + Z A dx)`; the predictor
//! has `r_c = S Z e`, the corrector `r_c = S Z e + dS dZ e - sigma mu e`
//! with `sigma = (mu_aff / mu)^3`. Rows are scaled to unit infinity norm
//! first (the step coefficients of a row can be 1e4 times its gamma
//! coefficient); the duals are scaled back. Forming A'WA
//! ([`super::gram`]) costs g k^2 / 2 per iteration at most for g groups of
//! rows (a sample's two sides are one group: g is about m / 2 at m*), less
//! since a sample-k row's q entries end at min(k, m) (at m = m* the rows
//! are a lower-triangular band: about half); the Cholesky factorization
//! k^3 / 6. Once the mean complementarity is below 1e-7 |gamma|
//! (`REFINE_BELOW`), each Newton solve takes one step of iterative
//! refinement against A'WA applied as products (`N dx - rhs` from A and
//! A', then `dx -= N^-1 (N dx - rhs)`): the factor of a matrix whose
//! weights span 1e-30..1e30 is less accurate than the products, and
//! without the step the dual residual of the m* LPs stalled at
//! 1e-6..1e-5.
//!
//! What a run needs of the LP beyond A and b (row scales, band ends, twin
//! groups, the packed rows of A'WA) is built once ([`DenseLp::ipm_setup`])
//! and serves every run on it ([`IpmSetup::run`]: an early stop, then the
//! same run carried on). A run starts cold (q = 0, gamma just feasible,
//! slacks at least 1, duals 1), from an earlier run's iterate
//! ([`IpmState`]), or, for the next round of constraint generation (rows
//! appended), from the round before's ([`IpmState::extended_to`]).
//!
//! The answer is only a starting point: [`super::LpProblem::solve_fast`]
//! certifies it, or polishes it into an exact vertex, exactly like a
//! clarabel answer, and leaves every other case to clarabel.

use super::DenseLp;
use super::cholesky::Cholesky;
pub use super::gram::weighted_gram;
use super::gram::{PackedGroups, RowGroup, dot as dot4, twin_groups};

/// The outcome of [`DenseLp::interior_point`].
#[derive(Debug, Clone)]
pub struct IpmPoint {
    pub x: Vec<f64>,
    /// Row duals, in the LP's own (unscaled) rows.
    pub z: Vec<f64>,
    pub iterations: u32,
    /// Relative gap and residuals below the tolerance.
    pub converged: bool,
    /// Stopped because the normal equations lost positive definiteness to
    /// working precision (weights z/s spanning about 1e-30..1e30 near an
    /// optimum): the point is the last iterate, often near enough to an
    /// optimum for the certificate.
    pub stalled: bool,
    /// Where the method stopped (x, and slacks and duals of the scaled
    /// rows), to continue from with a smaller `mu_stop`.
    pub state: IpmState,
}

/// The iterate of [`DenseLp::interior_point`]: x, and the slacks s and
/// duals z of the rows scaled to unit infinity norm.
#[derive(Debug, Clone)]
pub struct IpmState {
    pub x: Vec<f64>,
    pub s: Vec<f64>,
    pub z: Vec<f64>,
}

impl IpmState {
    /// A start for `lp`, an LP of this state's rows plus rows appended
    /// after them (constraint generation's next round): x kept; each new
    /// row's slack its own at x (scaled) but at least the mean slack, its
    /// dual the mean dual; then every slack and dual raised to at least
    /// `floor` times its mean (an optimum's zero slacks and duals would
    /// stall the method). None when `lp` is not such an LP.
    ///
    /// Measured on every 29th design of the robustness sweep at m* (the
    /// rounds of `probes/peak_probe`): interior-point iterations 1070 ->
    /// 763 at floor 0.1 (0.01: 867, 0.3: 739).
    pub fn extended_to(&self, lp: &DenseLp<'_>, floor: f64) -> Option<IpmState> {
        let (k, m) = (lp.n_var, lp.n_rows());
        if self.x.len() != k || self.s.len() > m || self.s.is_empty() {
            return None;
        }
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let (ms, mz) = (mean(&self.s), mean(&self.z));
        let mut st = self.clone();
        for i in self.s.len()..m {
            let r = lp.row(i);
            let ax: f64 = r.iter().zip(&st.x).map(|(a, b)| a * b).sum();
            st.s.push(((lp.b[i] - ax) * row_scale(r)).max(ms));
            st.z.push(mz);
        }
        st.s.iter_mut().for_each(|v| *v = v.max(floor * ms));
        st.z.iter_mut().for_each(|v| *v = v.max(floor * mz));
        Some(st)
    }
}

impl<'a> DenseLp<'a> {
    /// Mehrotra's predictor-corrector (see the module), at most
    /// `max_iter` iterations, stopping when the relative duality gap and
    /// the scaled primal and dual residuals are below `tol`, or earlier,
    /// when the primal residual is below `tol` and the mean complementarity
    /// below `mu_stop |gamma|` (the active set is then clear enough for the
    /// polish).
    pub fn interior_point(&self, tol: f64, mu_stop: f64, max_iter: u32) -> Option<IpmPoint> {
        self.interior_point_from(tol, mu_stop, max_iter, None)
    }

    /// [`DenseLp::interior_point`], continued from an earlier stop's
    /// `state` (an early stop carried on to a smaller `mu_stop` costs the
    /// few iterations between the two, not a restart). A caller that runs
    /// the same LP more than once keeps its [`IpmSetup`] instead.
    pub fn interior_point_from(
        &self,
        tol: f64,
        mu_stop: f64,
        max_iter: u32,
        start: Option<&IpmState>,
    ) -> Option<IpmPoint> {
        self.ipm_setup()?.run(tol, mu_stop, max_iter, start)
    }

    /// What every interior-point run on this LP shares: the row scales
    /// (unit infinity norm), the scaled b, the rows' band ends, their twin
    /// groups and the groups packed for the normal equations. None for an
    /// LP without rows or columns.
    pub fn ipm_setup(&self) -> Option<IpmSetup<'a>> {
        let k = self.n_var;
        let m = self.n_rows();
        if m == 0 || k == 0 {
            return None;
        }
        let scale: Vec<f64> = (0..m).map(|i| row_scale(self.row(i))).collect();
        let b = self.b.iter().zip(&scale).map(|(b, s)| b * s).collect();
        // the rows are lower triangular in q (a sample-k row involves
        // q_0..q_min(k,m)) plus the gamma column: each row's q entries end
        // at ext[i], which halves the work at gamma_limit's m*
        let ext = band_ends(self.a, k);
        // a sample's two sides share their q entries (negated): one dot
        // product and one update serve both rows of a group
        let groups = twin_groups(self.a, k, &ext);
        let packed = PackedGroups::new(self.a, k, &ext, &groups);
        Some(IpmSetup {
            rows: ScaledRows {
                lp: *self,
                scale,
                ext,
                groups,
            },
            b,
            packed,
        })
    }
}

/// An LP prepared for the interior point ([`DenseLp::ipm_setup`]): built
/// once, run as often as needed (an early stop, then the same run carried
/// on: [`super::LpProblem::solve_fast`]'s two rounds).
#[derive(Debug, Clone)]
pub struct IpmSetup<'a> {
    rows: ScaledRows<'a>,
    /// b of the scaled rows.
    b: Vec<f64>,
    packed: PackedGroups,
}

/// The rows S A (S the row scales) as products: the scaled rows are never
/// formed (at m* they would double the working set past the L2 cache):
/// (S A) v = S (A v), (S A)' u = A' (S u), (S A)' W (S A) = A' (S W S) A.
/// Each product is one pass over the groups' first rows (a twin's q
/// entries are its first row's negated).
#[derive(Debug, Clone)]
struct ScaledRows<'a> {
    lp: DenseLp<'a>,
    scale: Vec<f64>,
    ext: Vec<usize>,
    groups: Vec<RowGroup>,
}

impl ScaledRows<'_> {
    fn row(&self, i: usize) -> &[f64] {
        self.lp.row(i)
    }

    /// Row j's gamma coefficient.
    fn gamma_of(&self, j: usize) -> f64 {
        self.lp.a[(j + 1) * self.lp.n_var - 1]
    }

    /// Row i of S A times v (in order, for the start).
    fn dot(&self, i: usize, v: &[f64]) -> f64 {
        let (r, e, g) = (self.row(i), self.ext[i], self.lp.n_var - 1);
        self.scale[i] * (r[..e].iter().zip(&v[..e]).map(|(p, q)| p * q).sum::<f64>() + r[g] * v[g])
    }

    /// Rows i (and its twin j) of S A times v, from the one q product.
    #[inline(always)]
    fn group_product(&self, grp: RowGroup, v: &[f64]) -> (f64, Option<f64>) {
        let (i, g) = (grp.first, self.lp.n_var - 1);
        let r = self.row(i);
        let qd = dot4(&r[..self.ext[i]], &v[..self.ext[i]]);
        let first = self.scale[i] * (qd + r[g] * v[g]);
        let second = grp
            .second
            .map(|j| self.scale[j] * (-qd + self.gamma_of(j) * v[g]));
        (first, second)
    }

    /// `out += (S A)'` restricted to group `grp`, with y_i, y_j its rows'
    /// entries of y.
    #[inline(always)]
    fn group_update(&self, grp: RowGroup, yi: f64, yj: f64, out: &mut [f64]) {
        let (i, g) = (grp.first, self.lp.n_var - 1);
        let r = self.row(i);
        let (mut c, mut cg) = (self.scale[i] * yi, r[g] * self.scale[i] * yi);
        if let Some(j) = grp.second {
            c -= self.scale[j] * yj;
            cg += self.gamma_of(j) * self.scale[j] * yj;
        }
        if c != 0.0 {
            for (d, v) in out[..self.ext[i]].iter_mut().zip(r) {
                *d += v * c;
            }
        }
        out[g] += cg;
    }

    /// out = (S A) v.
    fn mul(&self, v: &[f64], out: &mut [f64]) {
        for &grp in &self.groups {
            let (pi, pj) = self.group_product(grp, v);
            out[grp.first] = pi;
            if let (Some(j), Some(p)) = (grp.second, pj) {
                out[j] = p;
            }
        }
    }

    /// out += (S A)' y.
    fn mul_t(&self, y: &[f64], out: &mut [f64]) {
        for &grp in &self.groups {
            let yj = grp.second.map_or(0.0, |j| y[j]);
            self.group_update(grp, y[grp.first], yj, out);
        }
    }

    /// `av = (S A) v` and `out += (S A)' y` in one pass, where y_i =
    /// y(i, av_i) may read its own row's product: the same sums, in the same
    /// order, as [`ScaledRows::mul`] then [`ScaledRows::mul_t`].
    fn mul_then_mul_t(
        &self,
        v: &[f64],
        av: &mut [f64],
        y: impl Fn(usize, f64) -> f64,
        out: &mut [f64],
    ) {
        for &grp in &self.groups {
            let (pi, pj) = self.group_product(grp, v);
            av[grp.first] = pi;
            let yi = y(grp.first, pi);
            let yj = match (grp.second, pj) {
                (Some(j), Some(p)) => {
                    av[j] = p;
                    y(j, p)
                }
                _ => 0.0,
            };
            self.group_update(grp, yi, yj, out);
        }
    }
}

/// The step of one Newton solve (x, slacks, duals).
struct NewtonStep {
    dx: Vec<f64>,
    ds: Vec<f64>,
    dz: Vec<f64>,
}

impl NewtonStep {
    fn new(k: usize, m: usize) -> Self {
        Self {
            dx: vec![0.0; k],
            ds: vec![0.0; m],
            dz: vec![0.0; m],
        }
    }
}

/// Work vectors of a Newton solve (reused across iterations).
struct NewtonScratch {
    t: Vec<f64>,
    rhs: Vec<f64>,
    res: Vec<f64>,
    adx: Vec<f64>,
}

/// One iteration's Newton system: the normal equations A'WA (factorized,
/// W = Z S^-1 on the scaled rows) at the iterate (s, z) with residuals
/// r_p = A x + s - b and r_d = c + A'z.
struct NewtonSystem<'r, 'a> {
    rows: &'r ScaledRows<'a>,
    chol: &'r Cholesky,
    s: &'r [f64],
    z: &'r [f64],
    /// z_i / s_i.
    zs: &'r [f64],
    rp: &'r [f64],
    rd: &'r [f64],
    /// Steps of iterative refinement.
    refine: usize,
}

impl NewtonSystem<'_, '_> {
    /// The step for one complementarity right-hand side r_c into `out`:
    /// dx from (A'WA) dx = -r_d - (S A)' S^-1 (Z r_p - r_c), then
    /// ds = -r_p - A dx and dz = S^-1 (Z r_p - r_c + Z A dx).
    fn solve(&self, rc: &[f64], out: &mut NewtonStep, w: &mut NewtonScratch) {
        let (s, z, rp, rows) = (self.s, self.z, self.rp, self.rows);
        let m = s.len();
        for i in 0..m {
            w.t[i] = -(z[i] * rp[i] - rc[i]) / s[i];
        }
        w.rhs.iter_mut().zip(self.rd).for_each(|(h, v)| *h = -v);
        rows.mul_t(&w.t, &mut w.rhs);
        let dx = &mut out.dx;
        dx.copy_from_slice(&w.rhs);
        self.chol.solve_in_place(dx);
        // iterative refinement against A'WA applied as products
        // (the factor of a matrix whose weights span 1e-30..1e30 is
        // accurate to far less than the products are: without it
        // the dual residual stalls at 1e-6..1e-5 as mu -> 0):
        // res = N dx - rhs, dx -= N^-1 res
        for _ in 0..self.refine {
            w.res.iter_mut().zip(&w.rhs).for_each(|(r, h)| *r = -h);
            rows.mul_then_mul_t(dx, &mut w.adx, |i, p| self.zs[i] * p, &mut w.res);
            self.chol.solve_in_place(&mut w.res);
            dx.iter_mut().zip(&w.res).for_each(|(d, r)| *d -= r);
        }
        rows.mul(dx, &mut w.adx);
        for i in 0..m {
            out.ds[i] = -rp[i] - w.adx[i];
            out.dz[i] = (z[i] * rp[i] - rc[i] + z[i] * w.adx[i]) / s[i];
        }
    }
}

/// The largest step in (0, 1] that keeps v + t dv >= 0.
fn max_step(v: &[f64], dv: &[f64]) -> f64 {
    v.iter()
        .zip(dv)
        .filter(|(_, d)| **d < 0.0)
        .map(|(v, d)| -v / d)
        .fold(1.0f64, f64::min)
}

impl IpmSetup<'_> {
    /// The iterate to start from: `start` when it fits the LP, else q = 0
    /// with gamma just feasible where it can be, s and z positive.
    fn starting_point(&self, start: Option<&IpmState>) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let lp = self.rows.lp;
        let (k, m, a) = (lp.n_var, lp.n_rows(), lp.a);
        let g = k - 1;
        match start {
            Some(st) if st.x.len() == k && st.s.len() == m && st.z.len() == m => {
                (st.x.clone(), st.s.clone(), st.z.clone())
            }
            _ => {
                let mut x = vec![0.0; k];
                let g0 = (0..m)
                    .filter(|&i| a[i * k + g] < 0.0)
                    .map(|i| lp.b[i] / a[i * k + g])
                    .fold(f64::NEG_INFINITY, f64::max);
                x[g] = if g0.is_finite() { g0 + 1.0 } else { 1.0 };
                let s: Vec<f64> = (0..m)
                    .map(|i| (self.b[i] - self.rows.dot(i, &x)).max(1.0))
                    .collect();
                (x, s, vec![1.0; m])
            }
        }
    }

    /// [`DenseLp::interior_point_from`] on the prepared LP.
    pub fn run(
        &mut self,
        tol: f64,
        mu_stop: f64,
        max_iter: u32,
        start: Option<&IpmState>,
    ) -> Option<IpmPoint> {
        let (mut x, mut s, mut z) = self.starting_point(start);
        let lp = self.rows.lp;
        let (k, m, a) = (lp.n_var, lp.n_rows(), lp.a);
        let g = k - 1;
        let rows = &self.rows;
        let packed = &mut self.packed;
        let b = &self.b;
        let scale = &rows.scale;
        let bnorm = b.iter().fold(1.0f64, |a, v| a.max(v.abs()));
        let mut converged = false;
        let mut stalled = false;
        let mut iterations = 0;
        let mut rp = vec![0.0; m];
        let mut rd = vec![0.0; k];
        let mut ax = vec![0.0; m];
        // z_i / s_i, once per iteration (the weights and the refinement)
        let mut zs = vec![0.0; m];
        let mut rc = vec![0.0; m];
        let mut scratch = NewtonScratch {
            t: vec![0.0; m],
            rhs: vec![0.0; k],
            res: vec![0.0; k],
            adx: vec![0.0; m],
        };
        let mut affine = NewtonStep::new(k, m);
        let mut step_c = NewtonStep::new(k, m);
        for it in 0..max_iter {
            if super::cancel::cancelled() {
                return None;
            }
            iterations = it + 1;
            // A x and c + A'z in one pass
            rd.iter_mut().for_each(|v| *v = 0.0);
            rd[g] = 1.0;
            rows.mul_then_mul_t(&x, &mut ax, |i, _| z[i], &mut rd);
            for i in 0..m {
                rp[i] = ax[i] + s[i] - b[i];
            }
            let mu = s.iter().zip(&z).map(|(s, z)| s * z).sum::<f64>() / m as f64;
            let pobj = x[g];
            let dobj = -b.iter().zip(&z).map(|(b, z)| b * z).sum::<f64>();
            let rp_n = rp.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            let rd_n = rd.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            let gap = (pobj - dobj).abs() / pobj.abs().max(dobj.abs()).max(1.0);
            // converged; or the complementarity is spent while the dual
            // residual stalls (the normal equations' conditioning, W from
            // 1e-30 to 1e30): the active set is found, the polish finishes
            if (gap < tol && rp_n < tol * bnorm && rd_n < tol)
                || (rp_n < tol * bnorm && mu < mu_stop * pobj.abs().max(1.0))
            {
                converged = true;
                break;
            }
            if !(mu.is_finite() && pobj.is_finite()) {
                return None;
            }
            for i in 0..m {
                zs[i] = z[i] / s[i];
            }
            let nm = packed.gram(a, k, &rows.groups, |i| zs[i] * scale[i] * scale[i]);
            let Some(chol) = Cholesky::new(nm) else {
                if it == 0 {
                    return None;
                }
                stalled = true;
                break;
            };
            let refine = if mu < REFINE_BELOW * pobj.abs().max(1.0) {
                REFINE_STEPS
            } else {
                0
            };
            let system = NewtonSystem {
                rows,
                chol: &chol,
                s: &s,
                z: &z,
                zs: &zs,
                rp: &rp,
                rd: &rd,
                refine,
            };
            for i in 0..m {
                rc[i] = s[i] * z[i];
            }
            system.solve(&rc, &mut affine, &mut scratch);
            let (ds_a, dz_a) = (&affine.ds, &affine.dz);
            let (ap, ad) = (max_step(&s, ds_a), max_step(&z, dz_a));
            let mu_aff = s
                .iter()
                .zip(ds_a)
                .zip(z.iter().zip(dz_a))
                .map(|((s, ds), (z, dz))| (s + ap * ds) * (z + ad * dz))
                .sum::<f64>()
                / m as f64;
            let sigma = (mu_aff / mu).clamp(0.0, 1.0).powi(3);
            for i in 0..m {
                rc[i] = s[i] * z[i] + ds_a[i] * dz_a[i] - sigma * mu;
            }
            system.solve(&rc, &mut step_c, &mut scratch);
            let NewtonStep { dx, ds, dz } = &step_c;
            let (ap, ad) = (
                (0.99 * max_step(&s, ds)).min(1.0),
                (0.99 * max_step(&z, dz)).min(1.0),
            );
            for (x, d) in x.iter_mut().zip(dx) {
                *x += ap * d;
            }
            for i in 0..m {
                s[i] = (s[i] + ap * ds[i]).max(1e-300);
                z[i] = (z[i] + ad * dz[i]).max(1e-300);
            }
        }
        if !x.iter().chain(&s).chain(&z).all(|v| v.is_finite()) {
            return None;
        }
        Some(IpmPoint {
            x: x.clone(),
            z: z.iter().zip(scale).map(|(z, s)| z * s).collect(),
            iterations,
            converged,
            stalled,
            state: IpmState { x, s, z },
        })
    }
}

/// The scale that gives a row unit infinity norm (1 for a zero row): the
/// interior point works on the rows so scaled.
fn row_scale(row: &[f64]) -> f64 {
    let r = row.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    if r > 0.0 { 1.0 / r } else { 1.0 }
}

/// Where each row's q entries end (one past the last nonzero among the
/// first k - 1 columns) of a row-major m x k matrix whose last column is
/// gamma's: a sample-k row involves q_0..q_min(k,m) only, so at m = m* the
/// rows form a lower-triangular band.
pub fn band_ends(a: &[f64], k: usize) -> Vec<usize> {
    a.chunks_exact(k)
        .map(|r| {
            r[..k - 1]
                .iter()
                .rposition(|v| *v != 0.0)
                .map_or(0, |j| j + 1)
        })
        .collect()
}

/// Iterative refinement steps of each Newton solve ([`DenseLp::interior_point_from`]).
const REFINE_STEPS: usize = 1;

/// The refinement runs once the mean complementarity is below this,
/// relative to |gamma|: before, the steps are far from the optimum and a
/// factor's accuracy does not limit them.
const REFINE_BELOW: f64 = 1e-7;

/// A banded m x k matrix like an m* LP's (row i reaches column i / 7, the
/// last column, gamma's, negative) with its [`band_ends`]: pseudo-random,
/// the same every time. For the tests and the `normal_equations` bench.
#[doc(hidden)]
pub fn banded_example(m: usize, k: usize) -> (Vec<f64>, Vec<usize>) {
    let mut a = vec![0.0; m * k];
    let mut state = 12345u64;
    let mut rnd = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    for i in 0..m {
        let e = (i / 7 + 1).min(k - 1);
        for j in 0..e {
            a[i * k + j] = rnd();
        }
        a[i * k + k - 1] = -rnd().abs() - 0.1;
    }
    let ext = band_ends(&a, k);
    (a, ext)
}

#[cfg(test)]
mod gram_tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    fn banded(m: usize, k: usize) -> (Vec<f64>, Vec<usize>) {
        banded_example(m, k)
    }

    /// The blocked update against the plain sum over rows of w_i a_i a_i'.
    #[test]
    fn gram_equals_the_sum_of_weighted_outer_products() {
        for (m, k) in [(1043, 152), (61, 9), (5, 3)] {
            let (a, ext) = banded(m, k);
            let w = |i: usize| {
                if i % 11 == 3 {
                    0.0
                } else {
                    0.5 + (i % 13) as f64
                }
            };
            let g = weighted_gram(&a, k, &ext, w);
            let mut want = DMatrix::<f64>::zeros(k, k);
            for i in 0..m {
                let r = DVector::from_column_slice(&a[i * k..(i + 1) * k]);
                want += w(i) * &r * r.transpose();
            }
            let scale = want.iter().fold(0.0f64, |s, v| s.max(v.abs()));
            let diff = (&want - &g).iter().fold(0.0f64, |s, v| s.max(v.abs()));
            assert!(diff <= 1e-12 * scale, "{m} x {k}: {diff} vs {scale}");
            assert_eq!(g, g.transpose());
        }
    }

    /// Rows in twins (a sample's two sides: q entries negated, their own
    /// gamma coefficients), some single: the groups are found, and their
    /// one-update-per-group Gram equals the plain sum over rows.
    #[test]
    fn twin_rows_are_grouped_and_their_gram_is_the_plain_sum() {
        let (m0, k) = (301, 44);
        let (base, _) = banded(m0, k);
        let mut a = Vec::new();
        let mut want_groups = 0;
        for i in 0..m0 {
            let r = &base[i * k..(i + 1) * k];
            a.extend_from_slice(r);
            want_groups += 1;
            if i % 5 != 2 {
                // the other side: -q, a different (negative) gamma entry
                a.extend(r[..k - 1].iter().map(|v| -v));
                a.push(r[k - 1] * 0.7 - 0.05);
            }
        }
        let m = a.len() / k;
        let ext = band_ends(&a, k);
        let groups = twin_groups(&a, k, &ext);
        assert_eq!(groups.len(), want_groups);
        let covered: usize = groups.iter().map(|g| 1 + g.second.is_some() as usize).sum();
        assert_eq!(covered, m);
        let w = |i: usize| {
            if i % 17 == 4 {
                0.0
            } else {
                0.25 + (i % 7) as f64
            }
        };
        let got = weighted_gram(&a, k, &ext, w);
        let mut want = DMatrix::<f64>::zeros(k, k);
        for i in 0..m {
            let r = DVector::from_column_slice(&a[i * k..(i + 1) * k]);
            want += w(i) * &r * r.transpose();
        }
        let scale = want.iter().fold(0.0f64, |s, v| s.max(v.abs()));
        let diff = (&want - &got).iter().fold(0.0f64, |s, v| s.max(v.abs()));
        assert!(diff <= 1e-12 * scale, "{diff} vs {scale}");
        // rows that merely look alike are not twins
        let mut b = a.clone();
        b[k] += 1e-3;
        let ext_b = band_ends(&b, k);
        assert!(twin_groups(&b, k, &ext_b)[0].second.is_none());
    }
}
