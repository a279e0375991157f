//! The discrete Lyapunov (Stein) equation `A X A' - X + Q = 0` and the
//! Gramians of a stable discrete system (DESIGN.md §7).

use nalgebra::DMatrix;

use crate::core::CoreError;

/// Most doubling steps: A^(2^k) reaches eps for spectral radii up to
/// 1 - 1e-12 well within it.
const MAX_DOUBLINGS: usize = 80;

/// A square-root factor Z of the solution `X = Z Z'` of the discrete
/// Lyapunov (Stein) equation `A X A' - X + B B' = 0`, by Smith's doubling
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
/// Errors when the doubling does not converge (A not stable).
pub fn stein_factor(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Result<(DMatrix<f64>, f64), CoreError> {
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
    let x = &z * z.transpose();
    let q = b * b.transpose();
    let res = (a * &x * a.transpose() - &x + &q).norm();
    let scale = a.norm_squared() * x.norm() + x.norm() + q.norm();
    Ok((z, if scale > 0.0 { res / scale } else { 0.0 }))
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
    let (zq, rq) = stein_factor(&a.transpose(), &c.transpose())?;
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
            let q = &b * b.transpose();
            let (z, res) = stein_factor(&a, &b).unwrap();
            let x = &z * z.transpose();
            prop_assert!(res < 1e-10, "residual {res}");
            // (I - A ⊗ A) vec X = vec Q
            let nn = n * n;
            let mut k = DMatrix::identity(nn, nn);
            for i in 0..n { for j in 0..n { for p in 0..n { for s in 0..n {
                k[(i + n * j, p + n * s)] -= a[(i, p)] * a[(j, s)];
            }}}}
            let v = k.lu().solve(&nalgebra::DVector::from_column_slice(q.as_slice())).unwrap();
            let xk = DMatrix::from_column_slice(n, n, v.as_slice());
            prop_assert!((&x - &xk).norm() <= 1e-8 * xk.norm().max(1e-300));
        }
    }

    #[test]
    fn unstable_a_is_an_error() {
        let a = DMatrix::from_element(1, 1, 1.01);
        assert!(stein_factor(&a, &DMatrix::from_element(1, 1, 1.0)).is_err());
    }
}
