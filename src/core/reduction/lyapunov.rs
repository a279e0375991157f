//! The discrete Lyapunov (Stein) equation `A X A' - X + Q = 0` and the
//! Gramians of a stable discrete system (docs/conventions.md §8).
//!
//! Two methods for the square-root factor: Hammarling's (IMA J. Numer.
//! Anal. 2, 1982, §6) when A is quasi-upper triangular and B one column
//! (the split's stable part of a SISO controller: one pass of triangular
//! solves, O(n^3 / 3)), Smith's doubling on the factor otherwise (about
//! log2(1 / (1 - rho)) + 6 steps of O(7 n^3) each).

// dense linear algebra over triangles reads best with indices
#![allow(clippy::needless_range_loop)]

use nalgebra::{Complex, DMatrix};

use crate::core::CoreError;

type C64 = Complex<f64>;

/// A factor from Hammarling's method is kept when its relative residual
/// ([`stein_factor`]'s) is at most this; else the doubling answers.
const TRIANGULAR_RESIDUAL: f64 = 1e-12;

/// Most doubling steps: A^(2^k) reaches eps for spectral radii up to
/// 1 - 1e-12 well within it.
const MAX_DOUBLINGS: usize = 80;

/// A square-root factor Z of the solution `X = Z Z'` of the discrete
/// Lyapunov (Stein) equation `A X A' - X + B B' = 0`: by Hammarling's
/// method (`hammarling_factor`) when A is quasi-upper triangular and B
/// one column and its residual is at most 1e-12, else by Smith's doubling
/// on the factor: `X = sum_k A^k B B' A'^k`, `Z <- [Z, A_k Z]`,
/// `A_k <- A_k^2`, each new factor compressed to at most n columns by a
/// QR factorization of its transpose (`[Z, A_k Z]' = Q R`, so
/// `Z_new = R'` has the same `Z Z'`). Working on the factor instead of X
/// keeps the small singular values of Z accurate (Hammarling's point,
/// IMA J. Numer. Anal. 2, 1982): a factor taken of a computed X afterwards
/// loses them to sqrt(eps |X|).
///
/// `a` n x n with spectral radius < 1, `b` n x p. Returns Z (n x k,
/// k <= n) and the relative residual of `X = Z Z'`:
/// `|A X A' - X + B B'|_F / (|A|_F^2 |X|_F + |X|_F + |B B'|_F)`.
/// Errors when the doubling does not converge (A not stable). Both
/// methods work on the factor, so both keep the small Hankel singular
/// values; their factors differ by an orthogonal right factor (Z Z' is
/// the same X), which the balancing does not see.
pub fn stein_factor(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Result<(DMatrix<f64>, f64), CoreError> {
    if b.ncols() == 1
        && is_quasi_upper_triangular(a)
        && let Some(z) = hammarling_factor(a, b.as_slice())
    {
        let res = residual(a, b, &z);
        if res <= TRIANGULAR_RESIDUAL {
            return Ok((z, res));
        }
    }
    doubling_factor(a, b)
}

/// The relative residual of `X = Z Z'` in `A X A' - X + B B' = 0`:
/// `|A X A' - X + B B'|_F / (|A|_F^2 |X|_F + |X|_F + |B B'|_F)`.
fn residual(a: &DMatrix<f64>, b: &DMatrix<f64>, z: &DMatrix<f64>) -> f64 {
    let x = z * z.transpose();
    let q = b * b.transpose();
    let res = (a * &x * a.transpose() - &x + &q).norm();
    let scale = a.norm_squared() * x.norm() + x.norm() + q.norm();
    if scale > 0.0 { res / scale } else { 0.0 }
}

/// Whether `a` is square and quasi-upper triangular: zero below the first
/// subdiagonal, and no two adjacent subdiagonal entries nonzero (diagonal
/// blocks of size 1 and 2, as a real Schur form).
pub fn is_quasi_upper_triangular(a: &DMatrix<f64>) -> bool {
    let n = a.nrows();
    a.ncols() == n
        && (0..n).all(|j| (j + 2..n).all(|i| a[(i, j)] == 0.0))
        && (0..n.saturating_sub(2)).all(|i| a[(i + 1, i)] == 0.0 || a[(i + 2, i + 1)] == 0.0)
}

/// Hammarling's method for `T X T' - X + b b' = 0`, T (n x n) quasi-upper
/// triangular with spectral radius < 1, b (n): a real factor Z (n x n) of X.
///
/// Each 2x2 diagonal block M of T is made triangular by the unitary
/// `G = [v, (-conj v2, conj v1)]`, v a unit eigenvector of M, so that
/// `T_c = W^H T W` (W block diagonal) is complex upper triangular and
/// `b_c = W^H b`. Then X_c = U U^H with U upper triangular, from the last
/// state up: with `T_c = [T1 t; 0 tau]`, `b_c = [c; beta]`,
/// `alpha = sqrt(1 - |tau|^2)`, `nu = |beta| / alpha`,
/// `s = alpha beta / |beta|` (alpha when beta = 0),
///
/// `(conj(tau) T1 - I) u = -conj(tau) nu t - conj(s) c`  (U's last column
/// [u; nu]), `w = T1 u + nu t`, and the rest of X_c solves the same
/// equation with T1 and `c~ = conj(s) w - (tau conj(s) / s) c` (the
/// identity `w w^H - u u^H + c c^H = c~ c~^H` follows from the column
/// equation `u = conj(tau) w + conj(s) c`). `L = W U` has `L L^H = X`
/// real, so `X = [Re L, Im L] [Re L, Im L]'`, compressed to n columns by a
/// QR factorization when T has complex pairs. None when a diagonal entry
/// has modulus >= 1 or a number is not finite.
fn hammarling_factor(t: &DMatrix<f64>, b: &[f64]) -> Option<DMatrix<f64>> {
    let n = t.nrows();
    // column-major complex copies
    let mut tc: Vec<C64> = t.iter().map(|&v| C64::new(v, 0.0)).collect();
    let mut c: Vec<C64> = b.iter().map(|&v| C64::new(v, 0.0)).collect();
    let at = |i: usize, j: usize| i + n * j;
    // the 2x2 blocks' unitary G = [[g00, g01], [g10, g11]]
    let mut rotations: Vec<(usize, [C64; 4])> = Vec::new();
    let mut k = 0;
    while k < n {
        if k + 1 < n && t[(k + 1, k)] != 0.0 {
            let g =
                block_triangularizer(t[(k, k)], t[(k, k + 1)], t[(k + 1, k)], t[(k + 1, k + 1)])?;
            let [g00, g01, g10, g11] = g;
            // rows k, k+1 <- G^H rows (columns k.. only: zero to the left)
            for j in k..n {
                let (r0, r1) = (tc[at(k, j)], tc[at(k + 1, j)]);
                tc[at(k, j)] = g00.conj() * r0 + g10.conj() * r1;
                tc[at(k + 1, j)] = g01.conj() * r0 + g11.conj() * r1;
            }
            // columns k, k+1 <- columns G (rows ..=k+1 only)
            for i in 0..=k + 1 {
                let (c0, c1) = (tc[at(i, k)], tc[at(i, k + 1)]);
                tc[at(i, k)] = c0 * g00 + c1 * g10;
                tc[at(i, k + 1)] = c0 * g01 + c1 * g11;
            }
            tc[at(k + 1, k)] = C64::new(0.0, 0.0);
            let (b0, b1) = (c[k], c[k + 1]);
            c[k] = g00.conj() * b0 + g10.conj() * b1;
            c[k + 1] = g01.conj() * b0 + g11.conj() * b1;
            rotations.push((k, g));
            k += 2;
        } else {
            k += 1;
        }
    }
    let mut u = vec![C64::new(0.0, 0.0); n * n];
    let mut col = vec![C64::new(0.0, 0.0); n];
    let mut w = vec![C64::new(0.0, 0.0); n];
    for k in (0..n).rev() {
        let tau = tc[at(k, k)];
        let rho2 = tau.norm_sqr();
        if rho2 >= 1.0 {
            return None;
        }
        let alpha = (1.0 - rho2).sqrt();
        let beta = c[k];
        let nb = beta.norm();
        let nu = nb / alpha;
        let s = if nb > 0.0 {
            beta * (alpha / nb)
        } else {
            C64::new(alpha, 0.0)
        };
        let tau_c = tau.conj();
        let s_c = s.conj();
        // (conj(tau) T1 - I) u = -conj(tau) nu t - conj(s) c, back substitution
        for i in (0..k).rev() {
            let mut sum = -tau_c * nu * tc[at(i, k)] - s_c * c[i];
            for j in i + 1..k {
                sum -= tau_c * tc[at(i, j)] * col[j];
            }
            col[i] = sum / (tau_c * tc[at(i, i)] - 1.0);
        }
        for i in 0..k {
            let mut sum = nu * tc[at(i, k)];
            for j in i..k {
                sum += tc[at(i, j)] * col[j];
            }
            w[i] = sum;
        }
        let b_next = tau * s_c / s;
        for i in 0..k {
            c[i] = s_c * w[i] - b_next * c[i];
            u[at(i, k)] = col[i];
        }
        u[at(k, k)] = C64::new(nu, 0.0);
    }
    // L = W U
    for &(k, [g00, g01, g10, g11]) in &rotations {
        for j in 0..n {
            let (r0, r1) = (u[at(k, j)], u[at(k + 1, j)]);
            u[at(k, j)] = g00 * r0 + g01 * r1;
            u[at(k + 1, j)] = g10 * r0 + g11 * r1;
        }
    }
    if !u.iter().all(|v| v.re.is_finite() && v.im.is_finite()) {
        return None;
    }
    let re = DMatrix::from_fn(n, n, |i, j| u[at(i, j)].re);
    if rotations.is_empty() {
        return Some(re);
    }
    let mut both = DMatrix::zeros(n, 2 * n);
    both.columns_mut(0, n).copy_from(&re);
    both.columns_mut(n, n)
        .copy_from(&DMatrix::from_fn(n, n, |i, j| u[at(i, j)].im));
    Some(both.transpose().qr().r().transpose())
}

/// The unitary `[v, (-conj v2, conj v1)]` with v a unit eigenvector of
/// `[[a, b], [c, d]]` (either eigenvalue): its first column spans an
/// invariant subspace, so `G^H M G` is upper triangular. From
/// `(a - l) v1 + b v2 = 0` or `c v1 + (d - l) v2 = 0`, whichever gives
/// the longer vector. None for a zero vector (M a multiple of I, which a
/// 2x2 Schur block is not).
fn block_triangularizer(a: f64, b: f64, c: f64, d: f64) -> Option<[C64; 4]> {
    let half = 0.5 * (a - d);
    let disc = C64::new(half * half + b * c, 0.0).sqrt();
    let l = C64::new(0.5 * (a + d), 0.0) + disc;
    let v1 = [C64::new(b, 0.0), l - a];
    let v2 = [l - d, C64::new(c, 0.0)];
    let n1 = (v1[0].norm_sqr() + v1[1].norm_sqr()).sqrt();
    let n2 = (v2[0].norm_sqr() + v2[1].norm_sqr()).sqrt();
    let (v, nv) = if n1 >= n2 { (v1, n1) } else { (v2, n2) };
    if nv == 0.0 || !nv.is_finite() {
        return None;
    }
    let (x, y) = (v[0] / nv, v[1] / nv);
    Some([x, -y.conj(), y, x.conj()])
}

/// Smith's doubling on the factor (see [`stein_factor`]).
fn doubling_factor(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Result<(DMatrix<f64>, f64), CoreError> {
    let n = a.nrows();
    let mut z = b.clone();
    let mut ak = a.clone();
    let mut converged = false;
    for _ in 0..MAX_DOUBLINGS {
        let step = &ak * &z;
        let done = step.norm() <= 1e-2 * f64::EPSILON * z.norm();
        let mut both = DMatrix::zeros(n, 2 * z.ncols());
        both.columns_mut(0, z.ncols()).copy_from(&z);
        both.columns_mut(z.ncols(), z.ncols()).copy_from(&step);
        z = both.transpose().qr().r().transpose();
        if !z.iter().all(|v| v.is_finite()) {
            break;
        }
        if done {
            converged = true;
            break;
        }
        ak = &ak * &ak;
    }
    if !converged {
        return Err(CoreError::Numerical(
            "Lyapunov equation: the doubling did not converge (is A stable?)".into(),
        ));
    }
    let res = residual(a, b, &z);
    Ok((z, res))
}

/// Square-root factors of the controllability and observability Gramians
/// of a stable discrete system, `P = Zp Zp'` with `A P A' - P + B B' = 0`
/// and `Q = Zq Zq'` with `A' Q A - Q + C' C = 0`, and the larger of their
/// relative residuals ([`stein_factor`]).
pub fn gramian_factors(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
) -> Result<(DMatrix<f64>, DMatrix<f64>, f64), CoreError> {
    let (zp, rp) = stein_factor(a, b)?;
    let (zq, rq) = if c.nrows() == 1 && is_quasi_upper_triangular(a) {
        // A' is lower triangular: J A' J (J the flip) is quasi-upper
        // triangular, its Gramian J Q J, so Zq = J Z
        let n = a.nrows();
        let flipped = DMatrix::from_fn(n, n, |i, j| a[(n - 1 - j, n - 1 - i)]);
        let ct = DMatrix::from_fn(n, c.nrows(), |i, j| c[(j, n - 1 - i)]);
        let (z, r) = stein_factor(&flipped, &ct)?;
        (DMatrix::from_fn(n, z.ncols(), |i, j| z[(n - 1 - i, j)]), r)
    } else {
        stein_factor(&a.transpose(), &c.transpose())?
    };
    Ok((zp, zq, rp.max(rq)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(crate::testing::seeded(32))]
        /// Residual below 1e-10 relative for random stable A (spectral
        /// radius up to 0.999), and X = Z Z' against the Kronecker
        /// solution.
        #[test]
        fn stein_residual_and_kronecker(
            seed in proptest::collection::vec(-1.0f64..1.0, 40..80),
            n in 1usize..7,
            rho in 0.1f64..0.999,
        ) {
            let raw = DMatrix::from_fn(n, n, |i, j| seed[(i * n + j) % seed.len()]);
            let r = crate::core::lti::spectral_radius(&raw).max(1e-3);
            let a = raw * (rho / r);
            let b = DMatrix::from_fn(n, 2, |i, j| seed[(i + 5 * j + 7) % seed.len()]);
            let (z, res) = stein_factor(&a, &b).unwrap();
            let x = &z * z.transpose();
            prop_assert!(res < 1e-10, "residual {res}");
            let xk = kronecker(&a, &b);
            prop_assert!((&x - &xk).norm() <= 1e-8 * xk.norm().max(1e-300));
        }
    }

    /// The Kronecker solution of `A X A' - X + B B' = 0`:
    /// `(I - A ⊗ A) vec X = vec(B B')`.
    fn kronecker(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
        let n = a.nrows();
        let q = b * b.transpose();
        let nn = n * n;
        let mut k = DMatrix::identity(nn, nn);
        for i in 0..n {
            for j in 0..n {
                for p in 0..n {
                    for s in 0..n {
                        k[(i + n * j, p + n * s)] -= a[(i, p)] * a[(j, s)];
                    }
                }
            }
        }
        let v = k
            .lu()
            .solve(&nalgebra::DVector::from_column_slice(q.as_slice()))
            .unwrap();
        DMatrix::from_column_slice(n, n, v.as_slice())
    }

    /// A quasi-upper triangular matrix: diagonal blocks of size 1 and 2
    /// (`[[p, q], [-r, p]]`, q r > 0: a complex pair of modulus
    /// sqrt(p^2 + q r)) with moduli below `rho`, random entries above.
    fn quasi_triangular(sizes: &[bool], seed: &[f64], rho: f64) -> DMatrix<f64> {
        let n: usize = sizes.iter().map(|&two| 1 + two as usize).sum();
        let at = |k: usize| seed[k % seed.len()];
        let mut t = DMatrix::from_fn(n, n, |i, j| if j > i { at(3 * i + 5 * j) } else { 0.0 });
        let mut k = 0;
        for (bi, &two) in sizes.iter().enumerate() {
            if two {
                // modulus^2 = p^2 + q r = rho^2 (0.2 + 0.8 |seed|)
                let m2 = rho * rho * (0.2 + 0.8 * at(bi).abs());
                let p = m2.sqrt() * 0.6 * at(bi + 7);
                let qr = m2 - p * p;
                let q = qr.sqrt() * (1.0 + at(bi + 3).abs());
                t[(k, k)] = p;
                t[(k + 1, k + 1)] = p;
                t[(k, k + 1)] = q;
                t[(k + 1, k)] = -qr / q;
                k += 2;
            } else {
                t[(k, k)] = rho * at(bi + 11);
                k += 1;
            }
        }
        t
    }

    proptest! {
        #![proptest_config(crate::testing::seeded(48))]
        /// Hammarling's method on quasi-upper triangular A (complex pairs
        /// and real modes, moduli up to 0.999): its factor is taken (residual
        /// <= 1e-12), X = Z Z' equals the Kronecker solution and the
        /// doubling's (1e-9 relative), and the observability factor by the
        /// flip equals the doubling's on A'.
        #[test]
        fn hammarling_agrees_with_kronecker_and_doubling(
            sizes in proptest::collection::vec(any::<bool>(), 1..7),
            seed in proptest::collection::vec(-1.0f64..1.0, 30..60),
            rho in 0.1f64..0.999,
        ) {
            let a = quasi_triangular(&sizes, &seed, rho);
            let n = a.nrows();
            prop_assert!(is_quasi_upper_triangular(&a));
            let b = DMatrix::from_fn(n, 1, |i, _| seed[(2 * i + 1) % seed.len()]);
            let c = DMatrix::from_fn(1, n, |_, j| seed[(3 * j + 2) % seed.len()]);
            let z = hammarling_factor(&a, b.as_slice()).unwrap();
            let res = residual(&a, &b, &z);
            prop_assert!(res <= TRIANGULAR_RESIDUAL, "residual {res}");
            let x = &z * z.transpose();
            let xk = kronecker(&a, &b);
            let (zd, _) = doubling_factor(&a, &b).unwrap();
            let scale = xk.norm().max(1e-300);
            prop_assert!((&x - &xk).norm() <= 1e-9 * scale, "vs Kronecker");
            prop_assert!((&x - &zd * zd.transpose()).norm() <= 1e-9 * scale, "vs doubling");
            let (_, zq, _) = gramian_factors(&a, &b, &c).unwrap();
            let (zqd, _) = doubling_factor(&a.transpose(), &c.transpose()).unwrap();
            let q = &zq * zq.transpose();
            let qd = &zqd * zqd.transpose();
            prop_assert!((&q - &qd).norm() <= 1e-9 * qd.norm().max(1e-300), "observability");
        }
    }

    #[test]
    fn quasi_triangular_shapes_are_recognized() {
        let m = |v: &[f64]| DMatrix::from_row_slice(3, 3, v);
        assert!(is_quasi_upper_triangular(&m(&[
            1., 2., 3., 4., 5., 6., 0., 0., 9.
        ])));
        assert!(is_quasi_upper_triangular(&m(&[
            1., 2., 3., 0., 5., 6., 0., 8., 9.
        ])));
        // two adjacent subdiagonal entries: a 3x3 block
        assert!(!is_quasi_upper_triangular(&m(&[
            1., 2., 3., 4., 5., 6., 0., 8., 9.
        ])));
        // below the subdiagonal
        assert!(!is_quasi_upper_triangular(&m(&[
            1., 2., 3., 0., 5., 6., 7., 0., 9.
        ])));
    }

    #[test]
    fn unstable_a_is_an_error() {
        let a = DMatrix::from_element(1, 1, 1.01);
        assert!(stein_factor(&a, &DMatrix::from_element(1, 1, 1.0)).is_err());
    }
}
