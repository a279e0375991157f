//! A proven lower bound on the optimum of `minimize gamma s.t. A x <= b`
//! (x = [q; gamma] free): an exactly dual-feasible multiplier vector,
//! verified in extended precision (docs/conventions.md §7).
//!
//! Weak duality for free variables: every y >= 0 with `A'y = -e_gamma`
//! exactly gives `gamma = -y'A x >= -b'y` for every feasible x. No bound
//! on x enters, so the bound holds however large the optimum's taps are
//! (Jansson, "Rigorous lower and upper bounds in linear programming",
//! SIAM J. Optim. 14, 2004). Floating point cannot represent such a y; it
//! is proven to exist near a computed one:
//!
//! 1. **A basis** B of k rows (k = the columns some row uses, the others
//!    are 0 in every row): the rows in order of their multiplier (scaled
//!    by the row's norm), largest first, each kept when independent of
//!    those kept (Gaussian elimination with partial pivoting, threshold
//!    [`INDEPENDENT`]).
//! 2. **The rest fixed**: y_N = max(z_N, 0), floats and exact; the right
//!    side `g = -e_gamma - A_N' y_N` in double-double (Dot2, Ogita, Rump,
//!    Oishi, "Accurate sum and dot product", SIAM J. Sci. Comput. 26,
//!    2005), with a bound e_g on its error.
//! 3. **The square system** `M y_B = g`, M = A_B' (k x k), solved by LU and
//!    refined [`REFINEMENTS`] times against double-double residuals; y~
//!    is kept as double-double (hi + lo).
//! 4. **Verification** (Rump): R = the LU's inverse, `rho >=
//!    ||I - R M||inf` from the computed product and the a priori bound
//!    gamma_k |R| |M| of its rounding; the exact residual `r = g - M y~`
//!    satisfies |r| <= |r^| + e (its computed value and error bound). When
//!    rho < 1 the exact solution y_B* of `M y = g` exists (M is then
//!    nonsingular) and `||y_B* - y~||inf <= delta = || |R| (|r^| + e) ||inf
//!    / (1 - rho)`.
//! 5. **The bound**: when `y~ - delta >= 0` componentwise, y* = (y_B*, y_N)
//!    is non-negative and satisfies `A'y* = -e_gamma` exactly, and
//!    `L = -b_B' y~ - b_N' y_N - delta ||b_B||1`, rounded down, is a proven
//!    lower bound on gamma*.
//!
//! Every rounding is accounted for by the standard bounds (Higham,
//! "Accuracy and Stability of Numerical Algorithms", 2002, §3.1: a sum of
//! k products in floating point, in any order, is within gamma_k =
//! k u / (1 - k u) of its value relative to the sum of their magnitudes),
//! each result then moved one ulp outward (`f64::next_up` /
//! `f64::next_down`); products use Dekker's split, exact without
//! underflow, and an absolute [`UNDERFLOW`] per term covers underflow. The
//! bound is of the LP as assembled in floating point (its A and b as
//! stored), which is the LP every design solves.
//!
//! Cost: the basis search O(k^2) per candidate row, one k x k LU, its
//! inverse and the product R M (O(k^3)), and O(m k) for g: well under a
//! millisecond at the SISO design sizes, a fraction of a second at the
//! MIMO m* LPs (489 columns).

// dense linear algebra over rows and columns reads best with indices
#![allow(clippy::needless_range_loop)]

use nalgebra::DMatrix;

use super::LpProblem;

/// The unit roundoff of f64 (round to nearest).
const U: f64 = f64::EPSILON / 2.0;

/// Absolute error allowed per product or sum term for underflow (far
/// above the gradual-underflow error of one operation, 2^-1075).
const UNDERFLOW: f64 = 1e-300;

/// A candidate row joins the basis when, eliminated against the rows
/// kept, its largest remaining entry is at least this fraction of its
/// largest entry: one pass over the rows per threshold.
const INDEPENDENT: [f64; 4] = [1e-2, 1e-5, 1e-8, 1e-11];

/// Refinement steps of the basis duals.
const REFINEMENTS: usize = 3;

/// How the basis search orders the rows ([`DualSystem::basis`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum BasisOrder {
    /// By multiplier times row norm, then by slack.
    Weight,
    /// The rows whose weight exceeds [`SIGNIFICANT`] of the largest by
    /// weight, the others by slack (smallest first): where an interior
    /// point's tiny multipliers on inactive rows order them badly.
    SlackAfterSignificant,
}

/// See [`BasisOrder::SlackAfterSignificant`].
const SIGNIFICANT: f64 = 1e-6;

/// Times a basis is chosen again after a sign failure.
const SIGN_RETRIES: usize = 3;

/// The largest rho accepted: delta grows as 1 / (1 - rho).
const RHO_MAX: f64 = 0.5;

/// A lift of a row pair: (row, partner, eta) ([`LpProblem::lifted_bound`]).
type Lift = (usize, usize, f64);

/// A proven lower bound on an LP's optimum and what proved it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DualProof {
    /// L: gamma* >= L, proven.
    pub lower: f64,
    /// Rows in the verified basis (the columns the rows use).
    pub basis_rows: usize,
    /// The proven bound on ||I - R A_B'||inf.
    pub rho: f64,
    /// The proven distance of the exact basis duals from the computed ones.
    pub delta: f64,
}

/// Why no proof was reached (the bound is then not stated).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ProofFailure {
    /// A multiplier or coefficient is not finite.
    NotFinite,
    /// Fewer than k independent rows (or a singular basis matrix).
    Rank,
    /// The basis is too ill-conditioned for the f64 inverse: rho >= RHO_MAX.
    Conditioning { rho: f64 },
    /// A basis multiplier is within delta of 0: its sign is not proven.
    Sign { delta: f64, smallest: f64 },
}

/// `gamma_k = k u / (1 - k u)`, rounded up.
fn gamma(k: usize) -> f64 {
    let ku = k as f64 * U;
    (ku / (1.0 - ku)).next_up()
}

/// An upper bound of a non-negative quantity computed as `x` with at most
/// `ops` roundings (each at most a factor 1 + u).
fn up(x: f64, ops: usize) -> f64 {
    (x * (1.0 + gamma(ops + 2))).next_up()
}

/// `a + b = s + e` exactly (Knuth's TwoSum).
#[inline]
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    (s, (a - (s - bb)) + (b - bb))
}

/// Veltkamp's split: a = hi + lo with 26-bit halves.
#[inline]
fn split(a: f64) -> (f64, f64) {
    let c = 134_217_729.0 * a; // 2^27 + 1
    let hi = c - (c - a);
    (hi, a - hi)
}

/// `a b = p + e` exactly (Dekker's TwoProduct, without fma, so that it
/// stays fast on targets without a hardware fma; exact barring underflow
/// and |a|, |b| below 2^996).
#[inline]
fn two_prod(a: f64, b: f64) -> (f64, f64) {
    let p = a * b;
    let (ah, al) = split(a);
    let (bh, bl) = split(b);
    (p, al * bl - (((p - ah * bh) - al * bh) - ah * bl))
}

/// A double-double accumulator of a sum of products (Dot2): the exact
/// sum is within [`Dot2::error`] of `hi + lo`.
#[derive(Debug, Clone, Copy, Default)]
struct Dot2 {
    hi: f64,
    lo: f64,
    /// the computed sum of |a b| of the exactly split terms
    mag: f64,
    /// the computed sum of |a b| of the plain terms (`add_small`)
    small: f64,
    terms: usize,
}

impl Dot2 {
    fn start(hi: f64, lo: f64) -> Self {
        Self {
            hi,
            lo,
            mag: hi.abs() + lo.abs(),
            small: 0.0,
            terms: 2,
        }
    }

    #[inline]
    fn add_prod(&mut self, a: f64, b: f64) {
        let (p, pe) = two_prod(a, b);
        let (s, se) = two_sum(self.hi, p);
        self.hi = s;
        self.lo += pe + se;
        self.mag += p.abs();
        self.terms += 1;
    }

    /// A plain product term whose rounding is charged by `error` (for the
    /// low parts of double-double factors).
    #[inline]
    fn add_small(&mut self, a: f64, b: f64) {
        let p = a * b;
        self.lo += p;
        self.small += p.abs();
        self.terms += 1;
    }

    /// A bound on |exact sum - (hi + lo)|. The split terms' errors (TwoProduct
    /// and TwoSum, exact) add up to at most (gamma_t + u) of their magnitudes,
    /// and lo sums them and the plain terms (each rounded once) within
    /// gamma_{2t} of what it sums: at most gamma_{2t+2}^2 of the split
    /// terms' magnitudes plus (gamma_{2t} + u) of the plain terms', plus
    /// underflow per term.
    fn error(&self) -> f64 {
        let t = self.terms;
        let g = gamma(2 * t + 2);
        up(up(self.mag, t) * g * g, 2) + up(up(self.small, t) * (g + U), 2) + t as f64 * UNDERFLOW
    }

    fn value(&self) -> f64 {
        self.hi + self.lo
    }
}

impl LpProblem {
    /// A proven lower bound on the LP's optimum from multipliers `z`
    /// (any sign; negatives count as 0) near an optimal dual, following
    /// the module's method. `x`, when given, orders the rows that carry no
    /// multiplier by their slack (smallest first) for the basis search.
    pub fn prove_lower_bound(
        &self,
        x: Option<&[f64]>,
        z: &[f64],
    ) -> Result<DualProof, ProofFailure> {
        let m = self.n_rows();
        if z.len() != m
            || !z.iter().all(|v| v.is_finite())
            || !self.a.iter().chain(&self.b).all(|v| v.is_finite())
        {
            return Err(ProofFailure::NotFinite);
        }
        let sys = self.dual_system(x);
        if !sys.has_gamma {
            // gamma in no row: the LP is unbounded or has no rows
            return Err(ProofFailure::Rank);
        }
        // a basis row whose multiplier is not proven non-negative leaves
        // the basis (its multiplier 0) and the basis is chosen again
        let mut failure = ProofFailure::Rank;
        for order in [BasisOrder::Weight, BasisOrder::SlackAfterSignificant] {
            let mut excluded = vec![false; m];
            for _ in 0..=SIGN_RETRIES {
                match self.verify_basis(&sys, z, &excluded, order) {
                    Ok(proof) => return Ok(proof),
                    Err((f @ ProofFailure::Sign { .. }, negative)) if !negative.is_empty() => {
                        failure = f;
                        for i in negative {
                            excluded[i] = true;
                        }
                    }
                    Err((f, _)) => {
                        failure = f;
                        break;
                    }
                }
            }
        }
        Err(failure)
    }

    /// One verification (steps 1-5 of the module's method) with the rows
    /// `excluded` out of the basis and at multiplier 0; on a sign failure,
    /// the basis rows whose multipliers are not proven non-negative.
    fn verify_basis(
        &self,
        sys: &DualSystem,
        z: &[f64],
        excluded: &[bool],
        order: BasisOrder,
    ) -> Result<DualProof, (ProofFailure, Vec<usize>)> {
        let fail = |f: ProofFailure| (f, Vec::new());
        let m = self.n_rows();
        let k = sys.k;
        let y: Vec<f64> = z
            .iter()
            .zip(excluded)
            .zip(&sys.row_scale)
            .map(|((v, &e), r)| if e { 0.0 } else { v.max(0.0) / r })
            .collect();
        let basis = sys
            .basis(self, &y, excluded, order)
            .ok_or(fail(ProofFailure::Rank))?;
        let mut in_basis = vec![false; m];
        for &i in &basis {
            in_basis[i] = true;
        }
        // g = T'D (-e_gamma - A_N' y_N), double-double (T'D e_gamma = e_gamma)
        let mut g: Vec<Dot2> = (0..k)
            .map(|j| Dot2::start(if j == k - 1 { -1.0 } else { 0.0 }, 0.0))
            .collect();
        for i in (0..m).filter(|&i| !in_basis[i] && y[i] > 0.0) {
            let (hi, lo) = (sys.hi(i), sys.lo(i));
            for j in 0..k {
                if hi[j] != 0.0 {
                    g[j].add_prod(-hi[j], y[i]);
                    if lo[j] != 0.0 {
                        g[j].add_small(-lo[j], y[i]);
                    }
                }
            }
        }
        // M = (A T D)_B' = M_hi + M_lo exactly: M[(j, t)] = a~_{B_t, j}
        let mat = DMatrix::from_fn(k, k, |j, t| sys.hi(basis[t])[j]);
        let mat_lo = DMatrix::from_fn(k, k, |j, t| sys.lo(basis[t])[j]);
        let lu = mat.clone().lu();
        let gh: Vec<f64> = g.iter().map(|d| d.value()).collect();
        let mut yh = lu
            .solve(&nalgebra::DVector::from_vec(gh))
            .ok_or(fail(ProofFailure::Rank))?
            .as_slice()
            .to_vec();
        let mut yl = vec![0.0; k];
        if !yh.iter().all(|v| v.is_finite()) {
            return Err(fail(ProofFailure::Rank));
        }
        let residual = |yh: &[f64], yl: &[f64]| -> Vec<Dot2> {
            (0..k)
                .map(|j| {
                    let mut r = g[j];
                    for t in 0..k {
                        let a = mat[(j, t)];
                        if a != 0.0 {
                            r.add_prod(-a, yh[t]);
                            r.add_small(-a, yl[t]);
                            let al = mat_lo[(j, t)];
                            if al != 0.0 {
                                r.add_small(-al, yh[t]);
                                r.add_small(-al, yl[t]);
                            }
                        }
                    }
                    r
                })
                .collect()
        };
        for _ in 0..REFINEMENTS {
            let r: Vec<f64> = residual(&yh, &yl).iter().map(|d| d.value()).collect();
            let Some(dy) = lu.solve(&nalgebra::DVector::from_vec(r)) else {
                break;
            };
            if !dy.iter().all(|v| v.is_finite()) {
                break;
            }
            for t in 0..k {
                let (s, e) = two_sum(yh[t], dy[t]);
                let (h, l) = two_sum(s, yl[t] + e);
                yh[t] = h;
                yl[t] = l;
            }
        }
        // |exact residual| <= |r^| + e, per column (e_g is inside: the
        // accumulator started from g's and carries its terms)
        let bound_r: Vec<f64> = residual(&yh, &yl)
            .iter()
            .map(|d| {
                let v = d.value();
                up(v.abs() + d.error() + U * v.abs(), 3)
            })
            .collect();
        let rinv = lu.try_inverse().ok_or(fail(ProofFailure::Rank))?;
        let rho = rho_bound(&rinv, &mat, &mat_lo);
        if rho.is_nan() || rho >= RHO_MAX {
            return Err(fail(ProofFailure::Conditioning { rho }));
        }
        // delta = || |R| (|r^| + e) ||inf / (1 - rho)
        let mut worst = 0.0f64;
        for i in 0..k {
            let s: f64 = (0..k).map(|t| rinv[(i, t)].abs() * bound_r[t]).sum();
            worst = worst.max(up(s, k + 1) + k as f64 * UNDERFLOW);
        }
        let delta = (worst / (1.0 - rho).next_down()).next_up();
        let lifts = self.sign_lifts(sys, &basis, &yh, &yl, delta)?;
        // S = b_B' y~ + b_N' y_N; L = -S - e_S - delta ||b_B||1, rounded down
        let mut s = Dot2::default();
        let mut b1 = 0.0f64;
        for (t, &i) in basis.iter().enumerate() {
            let b = self.b[i] * sys.row_scale[i];
            s.add_prod(b, yh[t]);
            s.add_small(b, yl[t]);
            b1 += b.abs();
        }
        for i in (0..m).filter(|&i| !in_basis[i] && y[i] > 0.0) {
            s.add_prod(self.b[i] * sys.row_scale[i], y[i]);
        }
        let sv = s.value();
        let charge = up(s.error() + U * sv.abs() + up(up(b1, k) * delta, 1), 3);
        let mut lower = ((-sv).next_down() - charge).next_down();
        if !lifts.is_empty() {
            lower = self.lifted_bound(lower, &lifts);
        }
        if !lower.is_finite() {
            return Err(fail(ProofFailure::NotFinite));
        }
        Ok(DualProof {
            lower,
            basis_rows: k,
            rho,
            delta,
        })
    }

    /// Step 5's sign check: y~ - delta >= 0 for every basis row, or the
    /// lifts ([`LpProblem::lifted_bound`]) of those not proven
    /// non-negative that have a partner row; otherwise a sign failure
    /// with the rows that have none.
    fn sign_lifts(
        &self,
        sys: &DualSystem,
        basis: &[usize],
        yh: &[f64],
        yl: &[f64],
        delta: f64,
    ) -> Result<Vec<Lift>, (ProofFailure, Vec<usize>)> {
        let k = basis.len();
        // y~ - delta >= 0, componentwise; a basis row not proven
        // non-negative may be lifted with its partner (`lift`)
        let mut smallest = f64::INFINITY;
        let mut short: Vec<(usize, f64)> = Vec::new();
        for t in 0..k {
            let margin = (yh[t] - delta) + yl[t] - 4.0 * U * (yh[t].abs() + delta);
            smallest = smallest.min(margin);
            if margin.is_nan() || margin < 0.0 {
                // (in the units of the LP as assembled)
                short.push((t, (-margin).next_up() * sys.row_scale[basis[t]]));
            }
        }
        let mut lifts: Vec<Lift> = Vec::new();
        if !short.is_empty() {
            let partners = self.partner_rows();
            let mut negative = Vec::new();
            for &(t, eta) in &short {
                let i = basis[t];
                match partners[i] {
                    Some(p) if eta.is_finite() => {
                        // a partner in the basis must itself be proven
                        // non-negative after the lift: its margin plus eta
                        if let Some(&(_, eta_p)) = short.iter().find(|&&(tp, _)| basis[tp] == p) {
                            if eta < eta_p {
                                negative.push(i);
                            }
                            // (the pair is lifted once, by the larger)
                            if eta > eta_p || (eta == eta_p && i < p) {
                                lifts.push((i, p, eta.max(eta_p)));
                            }
                        } else {
                            lifts.push((i, p, eta));
                        }
                    }
                    _ => negative.push(i),
                }
            }
            if !negative.is_empty() {
                return Err((ProofFailure::Sign { delta, smallest }, negative));
            }
        }
        Ok(lifts)
    }

    /// An upper bound on the exact `a_i'x - b_i` (double-double, with its
    /// error bound), for the primal side of a certificate.
    pub(crate) fn row_excess(&self, i: usize, x: &[f64]) -> f64 {
        let mut d = Dot2::start(-self.b[i], 0.0);
        for (a, v) in self.row(i).iter().zip(x) {
            if *a != 0.0 && *v != 0.0 {
                d.add_prod(*a, *v);
            }
        }
        let v = d.value();
        up(v + d.error() + U * v.abs(), 2)
    }

    /// The lift of rows whose multipliers are not proven non-negative.
    /// For rows i and p whose coefficients of q are exact negatives
    /// (an upper and a lower bound of one sample), `a_i + a_p = (a_iγ +
    /// a_pγ) e_gamma`. If y* is exact (A'y* = -e_gamma) with y*_i >=
    /// -eta, then y' = y* + eta (e_i + e_p) is non-negative and `A'y' =
    /// -f e_gamma`, f = 1 - eta (a_iγ + a_pγ) (>= 1: gamma loosens both
    /// rows), so y'/f is dual feasible with the bound
    /// `-b'y'/f = (-b'y* - eta (b_i + b_p)) / f` (b_i + b_p = 0 for a
    /// sample's two bounds): from L <= -b'y*, the returned bound.
    fn lifted_bound(&self, lower: f64, lifts: &[Lift]) -> f64 {
        let n = self.n_var;
        let g = |i: usize| self.a[i * n + n - 1];
        let mut spread = 0.0f64;
        let mut shift = 0.0f64;
        for &(i, p, eta) in lifts {
            spread += eta * -(g(i) + g(p));
            shift += eta * (self.b[i] + self.b[p]).abs();
        }
        let t = 2 * lifts.len() + 2;
        let (spread, shift) = (up(spread.abs(), t), up(shift, t));
        if !(spread.is_finite() && shift.is_finite()) {
            return f64::NEG_INFINITY;
        }
        // f in [1 - spread, 1 + spread] (spread bounds |f - 1|)
        let numerator = (lower - shift).next_down();
        if numerator >= 0.0 {
            (numerator / (1.0 + spread).next_up()).next_down()
        } else {
            let f_low = (1.0 - spread).next_down();
            if f_low <= 0.0 {
                return f64::NEG_INFINITY;
            }
            (numerator / f_low).next_down()
        }
    }

    /// Each row's partner: the row whose coefficients of q are the exact
    /// negatives of its own (the other bound of the same sample), if any.
    fn partner_rows(&self) -> Vec<Option<usize>> {
        use std::collections::HashMap;
        let n = self.n_var;
        let m = self.n_rows();
        let q = |i: usize| &self.a[i * n..i * n + n - 1];
        // key: the q part, signed so that its first non-zero is positive
        let key = |i: usize, flip: bool| -> Vec<u64> {
            let first = q(i).iter().find(|v| **v != 0.0).copied().unwrap_or(0.0);
            let s = if (first < 0.0) != flip { -1.0 } else { 1.0 };
            q(i).iter().map(|v| (s * v + 0.0).to_bits()).collect()
        };
        let mut by_key: HashMap<Vec<u64>, Vec<usize>> = HashMap::new();
        for i in 0..m {
            if q(i).iter().any(|v| *v != 0.0) {
                by_key.entry(key(i, false)).or_default().push(i);
            }
        }
        let mut partner = vec![None; m];
        for rows in by_key.values() {
            for &i in rows {
                let first_i = q(i).iter().find(|v| **v != 0.0).copied().unwrap_or(0.0);
                partner[i] = rows.iter().copied().find(|&p| {
                    let first_p = q(p).iter().find(|v| **v != 0.0).copied().unwrap_or(0.0);
                    (first_p < 0.0) != (first_i < 0.0)
                });
            }
        }
        partner
    }

    /// The dual equations in the coordinates of the proof
    /// ([`DualSystem`]).
    fn dual_system(&self, x: Option<&[f64]>) -> DualSystem {
        let n = self.n_var;
        let m = self.n_rows();
        let stride = self.tap_entries.max(1);
        let gcol = n - 1;
        let mut hi_cols: Vec<Vec<f64>> = Vec::with_capacity(n);
        let mut lo_cols: Vec<Vec<f64>> = Vec::with_capacity(n);
        let a = |i: usize, j: usize| self.a[i * n + j];
        let mut seen = std::collections::HashSet::new();
        // per tap entry, the last column that some row uses
        let mut last_used: Vec<Option<usize>> = vec![None; stride];
        for j in 0..gcol {
            if (0..m).all(|i| a(i, j) == 0.0) {
                // in no row: the equation 0 = 0
                continue;
            }
            let before = last_used[j % stride].replace(j);
            let (mut hi, mut lo) = (vec![0.0; m], vec![0.0; m]);
            for i in 0..m {
                (hi[i], lo[i]) = match before {
                    Some(l) => two_sum(a(i, j), -a(i, l)),
                    None => (a(i, j), 0.0),
                };
            }
            let big = hi.iter().fold(0.0f64, |b, v| b.max(v.abs()));
            if big == 0.0 {
                // lo is 0 too: the equation is 0 = 0
                continue;
            }
            // a power of two, exact: the largest entry in [1, 2)
            let scale = 2f64.powi(-big.log2().floor() as i32);
            if (big * scale).is_finite()
                && hi.iter().chain(&lo).all(|v| {
                    let w = v * scale;
                    w == 0.0 && *v == 0.0 || w.is_normal()
                })
            {
                hi.iter_mut().chain(lo.iter_mut()).for_each(|v| *v *= scale);
            }
            // an equation equal to one kept (or its negative, bit for bit)
            // adds nothing: a_j'y = 0 holds when the other does
            let sign = hi.iter().find(|v| **v != 0.0).map_or(1.0, |v| v.signum());
            let key: Vec<u64> = hi
                .iter()
                .chain(&lo)
                .map(|v| (sign * v + 0.0).to_bits())
                .collect();
            if !seen.insert(key) {
                continue;
            }
            hi_cols.push(hi);
            lo_cols.push(lo);
        }
        let has_gamma = (0..m).any(|i| a(i, gcol) != 0.0);
        hi_cols.push((0..m).map(|i| a(i, gcol)).collect());
        lo_cols.push(vec![0.0; m]);
        let k = hi_cols.len();
        let mut hi = vec![0.0; m * k];
        let mut lo = vec![0.0; m * k];
        for j in 0..k {
            for i in 0..m {
                hi[i * k + j] = hi_cols[j][i];
                lo[i * k + j] = lo_cols[j][i];
            }
        }
        // each row (with its b) by a power of two to a largest entry in
        // [1, 2), where that is exact
        let mut row_scale = vec![1.0; m];
        for i in 0..m {
            let row = &mut hi[i * k..(i + 1) * k];
            let big = row.iter().fold(0.0f64, |b, v| b.max(v.abs()));
            if big == 0.0 {
                continue;
            }
            let r = 2f64.powi(-big.log2().floor() as i32);
            let exact = |v: f64| {
                let w = v * r;
                (w == 0.0 && v == 0.0) || w.is_normal()
            };
            if r.is_normal()
                && exact(self.b[i]) | (self.b[i] == 0.0)
                && row.iter().chain(&lo[i * k..(i + 1) * k]).all(|&v| exact(v))
            {
                row.iter_mut().for_each(|v| *v *= r);
                lo[i * k..(i + 1) * k].iter_mut().for_each(|v| *v *= r);
                row_scale[i] = r;
            }
        }
        // each row's slack at x, scaled to its largest entry (0 without x)
        let slack = (0..m)
            .map(|i| match x {
                Some(x) => {
                    let row = self.row(i);
                    let ax: f64 = row.iter().zip(x).map(|(a, v)| a * v).sum();
                    let scale = row.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                    (self.b[i] - ax) / scale.max(1e-300)
                }
                None => 0.0,
            })
            .collect();
        DualSystem {
            k,
            hi,
            lo,
            row_scale,
            slack,
            has_gamma,
        }
    }
}

/// The equations `A'y = -e_gamma` in the coordinates of the proof:
/// `(A T D)' y = -e_gamma`, exactly equivalent (T, D invertible, T'D
/// leaves e_gamma as it is), over the columns some row uses. T
/// differences each tap column with the same entry of the last tap
/// before it that some row uses (column j minus column j - nq, nq =
/// [`LpProblem::tap_entries`], where that one is used), so that the taps the optimum moves
/// together (late taps, whose step-response columns agree to rounding,
/// and the taps past the horizon, equal in the final-value rows) become
/// columns of their own scale; D scales each column by a power of two to
/// a largest entry in [1, 2). Each difference is held exactly as a
/// double-double (TwoSum); columns that vanish (equal taps) give the
/// equation 0 = 0 and are dropped. The gamma column, the last, is kept.
struct DualSystem {
    /// Columns kept (the gamma column last).
    k: usize,
    /// Row-major m x k: the high and low parts of A T D.
    hi: Vec<f64>,
    lo: Vec<f64>,
    /// r_i: row i of A T D and b_i are scaled by it (a power of two), so
    /// that the system's multipliers are y_i / r_i.
    row_scale: Vec<f64>,
    /// Each row's slack at the answer's x relative to the row's largest
    /// entry: the basis search's order among rows of equal weight.
    slack: Vec<f64>,
    /// Some row has a gamma coefficient.
    has_gamma: bool,
}

impl DualSystem {
    fn hi(&self, i: usize) -> &[f64] {
        &self.hi[i * self.k..(i + 1) * self.k]
    }

    fn lo(&self, i: usize) -> &[f64] {
        &self.lo[i * self.k..(i + 1) * self.k]
    }

    /// The rows of the proof's basis: by multiplier times row norm,
    /// largest first, then (rows without a multiplier) by the normalized
    /// slack at `x`, smallest first; each kept when, eliminated against
    /// those kept, an entry of at least [`INDEPENDENT`] of its largest
    /// remains (its pivot). None when fewer than k rows are independent.
    fn basis(
        &self,
        lp: &LpProblem,
        y: &[f64],
        excluded: &[bool],
        order_by: BasisOrder,
    ) -> Option<Vec<usize>> {
        let m = lp.n_rows();
        let k = self.k;
        let rnorm: Vec<f64> = (0..m)
            .map(|i| self.hi(i).iter().fold(0.0f64, |a, v| a.max(v.abs())))
            .collect();
        let mut weight: Vec<f64> = (0..m).map(|i| y[i] * rnorm[i]).collect();
        if order_by == BasisOrder::SlackAfterSignificant {
            let top = weight.iter().fold(0.0f64, |a, w| a.max(*w));
            for w in weight.iter_mut() {
                if *w <= SIGNIFICANT * top {
                    *w = 0.0;
                }
            }
        }
        let slack = &self.slack;
        let mut order: Vec<usize> = (0..m).filter(|&i| rnorm[i] > 0.0 && !excluded[i]).collect();
        order.sort_by(|&i, &j| {
            weight[j]
                .total_cmp(&weight[i])
                .then(slack[i].total_cmp(&slack[j]))
                .then(i.cmp(&j))
        });
        // in passes of falling thresholds, so that a row nearly dependent
        // on those kept waits for rows that are clearly independent
        // (threshold pivoting)
        let mut kept: Vec<(Vec<f64>, usize)> = Vec::with_capacity(k);
        let mut basis = Vec::with_capacity(k);
        let mut taken = vec![false; m];
        let eliminate = |v: &mut Vec<f64>, kept: &[(Vec<f64>, usize)]| {
            for (w, p) in kept {
                let f = v[*p] / w[*p];
                if f != 0.0 {
                    for (vi, wi) in v.iter_mut().zip(w) {
                        *vi -= f * wi;
                    }
                }
                v[*p] = 0.0;
            }
        };
        let largest = |v: &[f64]| {
            v.iter().enumerate().fold((0, 0.0f64), |(pb, b), (j, a)| {
                if a.abs() > b { (j, a.abs()) } else { (pb, b) }
            })
        };
        for &threshold in &INDEPENDENT {
            for &i in &order {
                if taken[i] {
                    continue;
                }
                let mut v = self.hi(i).to_vec();
                eliminate(&mut v, &kept);
                let (p, big) = largest(&v);
                if big > threshold * rnorm[i] {
                    kept.push((v, p));
                    basis.push(i);
                    taken[i] = true;
                    if basis.len() == k {
                        return Some(basis);
                    }
                }
            }
        }
        None
    }
}

/// A proven bound rho >= ||I - R M||inf for floats R, M (k x k): the
/// computed C = I - fl(R M) with |exact - computed| <= (1 + u) |C^| +
/// gamma_k |R| |M| entrywise, the row sums rounded up; `|| |R| |M| ||inf`
/// as `|| |R| (|M| 1) ||inf` (O(k^2)).
fn rho_bound(r: &DMatrix<f64>, m: &DMatrix<f64>, m_lo: &DMatrix<f64>) -> f64 {
    let k = r.nrows();
    let c = DMatrix::<f64>::identity(k, k) - r * m;
    let mut row_sum = vec![0.0f64; k];
    for j in 0..k {
        for i in 0..k {
            row_sum[i] += c[(i, j)].abs();
        }
    }
    let c_norm = row_sum.iter().fold(0.0f64, |a, v| a.max(*v));
    let rm_norm = abs_product_norm(r, m);
    // the low parts: ||R M_lo|| <= || |R| |M_lo| ||
    let lo_norm = abs_product_norm(r, m_lo);
    if !(c_norm.is_finite() && rm_norm.is_finite() && lo_norm.is_finite()) {
        return f64::INFINITY;
    }
    up(
        up(c_norm, k + 1) * (1.0 + U) + up(gamma(k) * rm_norm, 1) + lo_norm + k as f64 * UNDERFLOW,
        2,
    )
}

/// `|| |R| |M| ||inf` as `|| |R| (|M| 1) ||inf` (O(k^2)), rounded up.
fn abs_product_norm(r: &DMatrix<f64>, m: &DMatrix<f64>) -> f64 {
    let k = r.nrows();
    let m_rows: Vec<f64> = (0..k)
        .map(|i| up((0..k).map(|j| m[(i, j)].abs()).sum::<f64>(), k))
        .collect();
    (0..k)
        .map(|i| {
            let s: f64 = (0..k).map(|t| r[(i, t)].abs() * m_rows[t]).sum();
            up(s, k + 1)
        })
        .fold(0.0f64, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_prod_and_two_sum_are_exact() {
        let (a, b) = (0.1f64, 3.0f64.sqrt());
        let (p, e) = two_prod(a, b);
        assert_eq!(e, a.mul_add(b, -p));
        let (s, e) = two_sum(1e16, 1.0);
        assert_eq!((s, e), (1e16, 1.0));
    }
}
