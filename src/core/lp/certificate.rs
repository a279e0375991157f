//! Making an LP answer trustworthy: the certificate (gamma raised until x
//! is feasible, against the dual bound of weak duality), the duals
//! corrected to stationarity, and the simplex polish into an exact vertex.

// dense linear algebra over rows and columns reads best with indices
#![allow(clippy::needless_range_loop)]

use nalgebra::DVector;

use super::LpProblem;
use super::cholesky::Cholesky;
use super::ipm::{band_ends, weighted_gram};

impl LpProblem {
    /// An interior-point answer (x, z), from clarabel or the fast path,
    /// made trustworthy: the certificate's feasible point when its width is
    /// within `certified`, with the duals as given or else corrected to
    /// stationarity ([`LpProblem::correct_duals`]), or made stationary and
    /// complementary ([`LpProblem::stationary_complementary_duals`]: before
    /// the polish on an LP of more than 24 columns, after a failed polish
    /// otherwise); else the simplex polish's exact vertex (width 0); else
    /// the narrowest of the certificates. None when x cannot be made
    /// feasible and the polish fails.
    pub fn finish(
        &self,
        x: &[f64],
        z: &[f64],
        certified: f64,
    ) -> Option<(Vec<f64>, Vec<f64>, f64)> {
        self.finish_with(x, z, certified, true, true)
    }

    /// [`LpProblem::finish`], with or without the polish; a polished
    /// vertex counts as exact (width 0) when `trust_vertex`, else with the
    /// width of its (corrected) basis duals' certificate (for a dual bound
    /// that must be as tight as the answer: [`LpProblem::solve_bound`]).
    pub(crate) fn finish_with(
        &self,
        x: &[f64],
        z: &[f64],
        certified: f64,
        polish: bool,
        trust_vertex: bool,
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
        // duals made complementary too: on a wide LP (gamma_limit's m*,
        // MIMO designs) before the polish, whose pivots cost more there
        // and mostly end at their limit; otherwise (where the polish's
        // vertex also gives the warm starts' basis) when the polish was
        // tried and failed
        let complementary = || {
            as_given
                .as_ref()
                .and_then(|_| self.stationary_complementary_duals(x, z, certified))
        };
        let wide = n > COMPLEMENTARY_FIRST_COLUMNS;
        let early = wide.then(complementary).flatten();
        if let Some(c) = early.as_ref().filter(|c| c.2 <= certified) {
            return Some(c.clone());
        }
        if let Some((xv, zv)) = polish.then(|| self.polish(x, z)).flatten() {
            // the vertex counts as exact for the answer (primal feasible
            // to 1e-12, basis duals non-negative); its proven bound
            // (docs/conventions.md §7) gives gamma_limit's, from the basis
            // duals or, when that narrows it, the duals corrected to
            // stationarity
            let at_vertex = |z: &[f64]| {
                self.certify(&xv, z)
                    .map(|(xf, lower)| certificate_width(xf[n - 1], lower))
            };
            let w = at_vertex(&zv).unwrap_or(f64::INFINITY);
            let (z, w) = match self
                .correct_duals(&zv)
                .and_then(|zc| Some((at_vertex(&zc)?, zc)))
            {
                Some((wc, zc)) if w > certified && wc < w => (zc, wc),
                _ => (zv, w),
            };
            return Some((xv, z, if trust_vertex { 0.0 } else { w }));
        }
        let late = (!wide && polish).then(complementary).flatten();
        [as_given, corrected, early.or(late)]
            .into_iter()
            .flatten()
            .min_by(|a, b| a.2.total_cmp(&b.2))
    }

    /// Duals made stationary: with r = e_gamma + A'z+ the dual residual of
    /// z+ = max(z, 0), the smallest correction in the z-weighted norm
    /// (min sum d_i^2 / z_i s.t. A'd = -r, d_i = 0 where z_i = 0):
    /// `d = Z A y`, `(A' Z A) y = -r` (Cholesky, twice for refinement),
    /// each z_i scaled by (1 + a_i'y), clipped at 0. An interior-point
    /// answer near the optimum keeps its residual in z, not in the
    /// objective (at gamma_limit's m*, 60 to 150 columns, 1e-5 relative
    /// where the gap is 1e-10); the correction removes most of it without
    /// moving a dual far, so that the proof (docs/conventions.md §7),
    /// which solves the rest exactly on a basis, starts close. O(m k^2) ([`weighted_gram`]); None when
    /// A'ZA is singular.
    pub fn correct_duals(&self, z: &[f64]) -> Option<Vec<f64>> {
        let mut zc: Vec<f64> = z.iter().map(|v| v.max(0.0)).collect();
        let ext = band_ends(&self.a, self.n_var);
        for _ in 0..2 {
            self.stationary_pass(&mut zc, &ext, |_| 1.0)?;
        }
        Some(zc)
    }

    /// One pass of the correction of [`LpProblem::correct_duals`] with
    /// the correction of z_i weighted by z_i t_i (t_i in (0, 1]): with
    /// r = e_gamma + A'z, D = diag(z_i t_i), `(A' D A) y = -r`
    /// (Cholesky), z_i <- max(z_i (1 + t_i a_i'y), 0). t = 1 is
    /// `correct_duals`'s pass. None when A'DA is singular or y is not
    /// finite.
    fn stationary_pass(
        &self,
        zc: &mut [f64],
        ext: &[usize],
        t: impl Fn(usize) -> f64,
    ) -> Option<()> {
        let n = self.n_var;
        let g = n - 1;
        let dot = |i: usize, v: &[f64]| -> f64 {
            let (row, e) = (self.row(i), ext[i]);
            row[..e]
                .iter()
                .zip(&v[..e])
                .map(|(a, v)| a * v)
                .sum::<f64>()
                + row[g] * v[g]
        };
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
        let nm = weighted_gram(&self.a, n, ext, |i| zc[i] * t(i));
        let y = Cholesky::new(nm)?.solve(&DVector::from_iterator(n, r.iter().map(|v| -v)));
        if !y.iter().all(|v| v.is_finite()) {
            return None;
        }
        for (i, zi) in zc.iter_mut().enumerate() {
            if *zi != 0.0 {
                *zi = (*zi * (1.0 + t(i) * dot(i, y.as_slice()))).max(0.0);
            }
        }
        Some(())
    }

    /// Duals made stationary and nearly complementary, for an answer
    /// (x, z) whose corrected duals ([`LpProblem::correct_duals`]) still
    /// certify it too loosely. For a stationary z (A'z = -e_gamma) the
    /// certificate's gap is `gamma + b'z = s'z` (s = b - A x): the
    /// z-weighted correction keeps z on rows with slack, and at
    /// gamma_limit's m*, whose optimal face is wide (degenerate), its
    /// fixed point leaves s'z at 1e-8..1e-6 of gamma. Each pass here
    /// weights the correction of row i by t_i = tau / (s~_i + tau), s~_i
    /// the slack of the row scaled to unit infinity norm, tau =
    /// `DUAL_SLACK_SCALE`: rows far from active hardly move, so the
    /// residual goes into the active rows' duals and s'z falls from pass
    /// to pass. At most `DUAL_PASSES` passes; returns the narrowest
    /// certificate met on the way (x made feasible, z, width), ending at
    /// the first within `certified`. Measured on the mass-spring grid's
    /// 392 m* LPs (`cargo run --release --example fallback_probe`): 26 are
    /// not certified within 1e-8 by their interior-point duals as given or
    /// corrected; these duals certify 24 of them, `correct_duals` repeated
    /// 13; in a run, the clarabel fallbacks went from 15 to 2. (tau = 1e-3
    /// certified fewer than 1e-2, and so did a schedule from 1e-1 to 1e-5.)
    pub fn stationary_complementary_duals(
        &self,
        x: &[f64],
        z: &[f64],
        certified: f64,
    ) -> Option<(Vec<f64>, Vec<f64>, f64)> {
        let n = self.n_var;
        let ext = band_ends(&self.a, n);
        let scaled_slack: Vec<f64> = (0..self.n_rows())
            .map(|i| {
                let row = self.row(i);
                let ax: f64 = row.iter().zip(x).map(|(a, v)| a * v).sum();
                let rnorm = row.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                let s = (self.b[i] - ax).max(0.0);
                if rnorm > 0.0 { s / rnorm } else { s }
            })
            .collect();
        let t = |i: usize| DUAL_SLACK_SCALE / (scaled_slack[i] + DUAL_SLACK_SCALE);
        let mut zc: Vec<f64> = z.iter().map(|v| v.max(0.0)).collect();
        let mut best: Option<(Vec<f64>, Vec<f64>, f64)> = None;
        for _ in 0..DUAL_PASSES {
            if self.stationary_pass(&mut zc, &ext, t).is_none() {
                break;
            }
            if let Some((xf, lower)) = self.certify(x, &zc) {
                let w = certificate_width(xf[n - 1], lower);
                if best.as_ref().is_none_or(|b| w < b.2) {
                    best = Some((xf, zc.clone(), w));
                }
                if w <= certified {
                    break;
                }
            }
        }
        best
    }

    /// The proven lower bound of an answer (x, z) with x feasible up to
    /// gamma ([`LpProblem::certify`]'s point), or None where no proof is
    /// reached: the only lower bound the tool reports (gamma_limit).
    pub fn proven_bound(&self, x: &[f64], z: &[f64]) -> Option<f64> {
        let xf = self.raised_point(x)?;
        self.prove_lower_bound(Some(&xf), z).ok().map(|p| p.lower)
    }

    /// `-b'z+ - |A'z+ + e_gamma|inf |x|1`: weak duality with the dual
    /// residual charged against x's norm, an estimate of an optimum's,
    /// not a bound (docs/conventions.md §7).
    fn charged_estimate(&self, x: &[f64], z: &[f64]) -> f64 {
        let n = self.n_var;
        let mut r = vec![0.0; n];
        r[n - 1] = 1.0;
        for (i, zi) in z.iter().enumerate() {
            let zi = zi.max(0.0);
            for (rj, a) in r.iter_mut().zip(self.row(i)) {
                *rj += a * zi;
            }
        }
        let r_inf = r.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let x1: f64 = x.iter().map(|v| v.abs()).sum();
        -self
            .b
            .iter()
            .zip(z)
            .map(|(b, z)| b * z.max(0.0))
            .sum::<f64>()
            - r_inf * x1
    }

    /// The primal side of [`LpProblem::certify`]: x with gamma raised
    /// until every row that gamma loosens holds exactly (checked in
    /// double-double), or None when a hard row is violated by more than
    /// 1e-12 relative.
    fn raised_point(&self, x: &[f64]) -> Option<Vec<f64>> {
        let n = self.n_var;
        if !x.iter().all(|v| v.is_finite()) {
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
        // and exactly: each row gamma loosens checked in double-double
        // (an upper bound on its exact excess), gamma raised further where
        // one is not proven to hold (raising gamma keeps the rows checked)
        for i in 0..self.n_rows() {
            let g = self.row(i)[n - 1];
            if g < 0.0 {
                let excess = self.row_excess(i, &xf);
                if excess > 0.0 {
                    xf[n - 1] = (xf[n - 1] + (excess / -g).next_up()).next_up();
                }
            }
        }
        if !xf[n - 1].is_finite() {
            return None;
        }
        Some(xf)
    }

    /// Bounds the optimum from an answer (x, z): returns a feasible point,
    /// x with gamma raised just enough to absorb every row violation (an
    /// upper bound on gamma*), and the proven lower bound of an exactly
    /// dual-feasible multiplier vector near z
    /// ([`LpProblem::prove_lower_bound`]), or where none is proven the
    /// residual-charged estimate (for accepting the answer, never
    /// reported as a bound).
    /// None when a hard row (gamma coefficient 0) is violated by more than
    /// 1e-12 relative, so that raising gamma cannot make x feasible.
    pub fn certify(&self, x: &[f64], z: &[f64]) -> Option<(Vec<f64>, f64)> {
        if !z.iter().all(|v| v.is_finite()) {
            return None;
        }
        let xf = self.raised_point(x)?;
        // the dual side: an exactly dual-feasible y near z, proven
        // (docs/conventions.md §7); where none is proven (a tap direction
        // null to rounding), the estimate with the dual residual charged
        // against the point's norm, for the answer's acceptance only: a
        // reported lower bound is always a proof (`proven_bound`)
        let lower = match self.prove_lower_bound(Some(&xf), z) {
            Ok(p) => p.lower,
            Err(_) => self.charged_estimate(&xf, z),
        };
        Some((xf, lower))
    }
}

/// The relative width of a certificate: a feasible point's gamma against a
/// dual bound. Infinite (never accepted) when either is not finite or the
/// bound exceeds the feasible value by more than rounding (1e-9 relative):
/// weak duality then says the pair is not a certificate at all (an
/// infeasible LP's diverging dual, or garbage), not a narrow one.
pub fn certificate_width(feasible: f64, lower: f64) -> f64 {
    let scale = lower.abs().max(feasible.abs()).max(1.0);
    if !(feasible.is_finite() && lower.is_finite()) || lower - feasible > 1e-9 * scale {
        return f64::INFINITY;
    }
    (feasible - lower).max(0.0) / lower.abs().max(1.0)
}

/// Passes of [`LpProblem::stationary_complementary_duals`] at most.
const DUAL_PASSES: usize = 10;

/// The slack scale tau of [`LpProblem::stationary_complementary_duals`]
/// (rows scaled to unit infinity norm). On the mass-spring's 15 m*
/// fallbacks of the earlier code, 1e-2 certified 13, 1e-3 11, and a
/// schedule from 1e-1 down to 1e-5 5.
const DUAL_SLACK_SCALE: f64 = 1e-2;

/// Above this many columns, [`LpProblem::finish`] tries
/// [`LpProblem::stationary_complementary_duals`] before the polish: the
/// LPs solved without warm starts (more than 24 columns, the design
/// layer's `WARM_COLUMNS`), whose polish is the costliest and mostly ends
/// at its pivot limit. At most this many, the polish comes first, so the
/// design LPs of the shipped grids keep their answers bit for bit.
const COMPLEMENTARY_FIRST_COLUMNS: usize = 24;
