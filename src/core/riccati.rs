//! Discrete algebraic Riccati equation, discrete LQR and Ackermann pole
//! placement: the ingredients of the stabilizer (L, K) of the
//! Q-parameterization.

use nalgebra::{Complex, DMatrix, DVector};

use super::CoreError;
use super::lti::{eigenvalues, is_schur};

/// Stabilizing solution X of the discrete algebraic Riccati equation
///
/// `X = A' X A - A' X B (R + B' X B)^-1 B' X A + Q`
///
/// Dimensions: A n×n, B n×p, Q n×n symmetric positive semidefinite with
/// (A, Q^1/2) detectable (always true for Q = I), R p×p positive definite.
///
/// Method: the structure-preserving doubling algorithm (Chu, Fan, Lin,
/// Wang 2004): with `A_0 = A, G_0 = B R^-1 B', H_0 = Q` and
/// `W_k = I + G_k H_k`,
/// `A_{k+1} = A_k W_k^-1 A_k`, `G_{k+1} = G_k + A_k W_k^-1 G_k A_k'`,
/// `H_{k+1} = H_k + A_k' H_k W_k^-1 A_k`, H_k converges quadratically to X.
/// Stabilizability of (A, B) is checked first by the PBH test, so that an
/// unstabilizable pair gets a clear error instead of a diverging iteration.
/// The doubling result is then refined by Newton (Hewer) steps until the
/// relative residual is below 1e-12 or stops improving (the doubling alone
/// left 1e-4 on some random 5-state systems), and the returned X has its
/// relative residual checked (< 1e-9).
pub fn dare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<DMatrix<f64>, CoreError> {
    let n = a.nrows();
    check_stabilizable(a, b)?;
    let r_inv = r
        .clone()
        .try_inverse()
        .ok_or_else(|| CoreError::Numerical("DARE: R is singular".into()))?;
    let eye = DMatrix::<f64>::identity(n, n);
    let mut ak = a.clone();
    let mut gk = b * &r_inv * b.transpose();
    let mut hk = q.clone();
    let mut converged = false;
    for _ in 0..100 {
        let w = &eye + &gk * &hk;
        let lu = w.lu();
        let wa = lu
            .solve(&ak)
            .ok_or_else(|| CoreError::Numerical("DARE: doubling step singular".into()))?;
        let wg = lu
            .solve(&gk)
            .ok_or_else(|| CoreError::Numerical("DARE: doubling step singular".into()))?;
        let a_next = &ak * &wa;
        let mut g_next = &gk + &ak * wg * ak.transpose();
        let mut h_next = &hk + ak.transpose() * &hk * &wa;
        symmetrize(&mut g_next);
        symmetrize(&mut h_next);
        let change = (&h_next - &hk).norm();
        let scale = h_next.norm().max(1.0);
        ak = a_next;
        gk = g_next;
        hk = h_next;
        if !hk.iter().all(|v| v.is_finite()) {
            break;
        }
        if change <= 1e-15 * scale {
            converged = true;
            break;
        }
    }
    if !converged {
        return Err(CoreError::Numerical(
            "DARE: the doubling iteration did not converge".into(),
        ));
    }
    // Newton (Hewer) refinement: X <- the solution of the Stein equation
    // X = Ac' X Ac + Q + L' R L with Ac = A - B L, L from the current X;
    // quadratic from a stabilizing L, it repairs what the doubling lost to
    // rounding on ill-conditioned problems.
    let mut x = hk;
    let mut res = dare_residual(a, b, q, r, &x);
    for _ in 0..8 {
        if res <= 1e-12 {
            break;
        }
        let Some(next) = newton_step(a, b, q, r, &x) else {
            break;
        };
        let next_res = dare_residual(a, b, q, r, &next);
        if next_res.is_nan() || next_res >= res {
            break;
        }
        x = next;
        res = next_res;
    }
    if res > 1e-9 {
        return Err(CoreError::Numerical(format!(
            "DARE: relative residual {res:e} exceeds 1e-9"
        )));
    }
    Ok(x)
}

/// One Newton step for the DARE: L = (R + B'XB)^-1 B'XA, then X+ solving
/// `X+ = Ac' X+ Ac + Q + L'RL` (Ac = A - BL) through its Kronecker form
/// `(I - Ac' (x) Ac') vec(X+) = vec(Q + L'RL)`; None when Ac is not Schur or
/// the system is singular.
fn newton_step(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    x: &DMatrix<f64>,
) -> Option<DMatrix<f64>> {
    let n = a.nrows();
    if n > 40 {
        return None; // n^2 x n^2 system: leave large problems to the doubling
    }
    let l = (r + b.transpose() * x * b)
        .lu()
        .solve(&(b.transpose() * x * a))?;
    let ac = a - b * &l;
    if !is_schur(&ac) {
        return None;
    }
    let rhs = q + l.transpose() * r * &l;
    let act = ac.transpose();
    let kron = DMatrix::from_fn(n * n, n * n, |i, j| {
        // vec is column-major: index = col * n + row
        let (ri, ci) = (i % n, i / n);
        let (rj, cj) = (j % n, j / n);
        let id = if i == j { 1.0 } else { 0.0 };
        id - act[(ri, rj)] * act[(ci, cj)]
    });
    let v = DVector::from_column_slice(rhs.as_slice());
    let sol = kron.lu().solve(&v)?;
    let mut xn = DMatrix::from_column_slice(n, n, sol.as_slice());
    symmetrize(&mut xn);
    Some(xn)
}

/// Relative residual `||A'XA - X - A'XB (R+B'XB)^-1 B'XA + Q||_F / max(1, ||X||_F)`.
pub fn dare_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    x: &DMatrix<f64>,
) -> f64 {
    let at = a.transpose();
    let s = r + b.transpose() * x * b;
    let bxa = b.transpose() * x * a;
    let k = s.lu().solve(&bxa).unwrap_or_else(|| bxa.map(|_| f64::NAN));
    let res = &at * x * a - x - &at * x * b * k + q;
    res.norm() / x.norm().max(1.0)
}

/// Discrete LQR gain `L = (R + B'XB)^-1 B'XA` with X from [`dare`], so that
/// `u = -L x` minimizes `sum x'Qx + u'Ru`. The closed loop `A - B L` is
/// checked to be Schur.
pub fn dlqr(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<DMatrix<f64>, CoreError> {
    let x = dare(a, b, q, r)?;
    let s = r + b.transpose() * &x * b;
    let l = s
        .lu()
        .solve(&(b.transpose() * &x * a))
        .ok_or_else(|| CoreError::Numerical("dlqr: R + B'XB singular".into()))?;
    if !is_schur(&(a - b * &l)) {
        return Err(CoreError::Numerical(
            "dlqr: A - B L is not Schur stable".into(),
        ));
    }
    Ok(l)
}

/// PBH stabilizability test: for every eigenvalue lambda of A with
/// |lambda| >= 1 - 1e-10, `[A - lambda I, B]` must have full row rank
/// (smallest singular value above 1e-9 · max(1, ||[A B]||)). The error
/// names the mode; the caller says what B is (an input, or C' of a
/// detectability test).
pub fn check_stabilizable(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Result<(), CoreError> {
    let n = a.nrows();
    if !a.iter().chain(b.iter()).all(|v| v.is_finite()) {
        return Err(CoreError::Numerical(
            "the system matrices have non-finite entries".into(),
        ));
    }
    let p = b.ncols();
    let scale = a.norm().max(b.norm()).max(1.0);
    for lam in eigenvalues(a) {
        if !lam.norm().is_finite() {
            return Err(CoreError::Numerical(
                "the eigenvalues of A could not be computed".into(),
            ));
        }
        if lam.norm() < 1.0 - 1e-10 {
            continue;
        }
        let m = DMatrix::<Complex<f64>>::from_fn(n, n + p, |i, j| {
            if j < n {
                let diag = if i == j { lam } else { Complex::new(0.0, 0.0) };
                Complex::new(a[(i, j)], 0.0) - diag
            } else {
                Complex::new(b[(i, j - n)], 0.0)
            }
        });
        let sv = m.svd(false, false).singular_values;
        let smin = sv.iter().copied().fold(f64::INFINITY, f64::min);
        if smin <= 1e-9 * scale {
            return Err(CoreError::NotStabilizable(format!(
                "the mode at {:.6}{:+.6}i (|z| = {:.6}) is not reached by the second matrix (PBH test)",
                lam.re,
                lam.im,
                lam.norm()
            )));
        }
    }
    Ok(())
}

/// Real monic polynomial with the given roots, descending powers:
/// `prod (x - p_i) = x^n + c_1 x^(n-1) + ... + c_n`, returned as
/// `[1, c_1, ..., c_n]`. Complex roots must come in conjugate pairs.
pub fn poly_from_roots(roots: &[Complex<f64>]) -> Vec<f64> {
    let mut c = vec![Complex::new(1.0, 0.0)];
    for r in roots {
        let mut next = vec![Complex::new(0.0, 0.0); c.len() + 1];
        for (i, ci) in c.iter().enumerate() {
            next[i] += ci;
            next[i + 1] -= ci * r;
        }
        c = next;
    }
    c.iter().map(|z| z.re).collect()
}

/// Ackermann's formula for a single-input pair (A n×n, B n×1): the gain
/// `L = e_n' [B, AB, .., A^(n-1)B]^-1 p(A)` (1×n) that gives `A - B L` the
/// characteristic polynomial `p` with roots `poles` (n of them, complex
/// ones in conjugate pairs). Errors when (A, B) is not controllable.
pub fn ackermann(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    poles: &[Complex<f64>],
) -> Result<DMatrix<f64>, CoreError> {
    let n = a.nrows();
    if b.ncols() != 1 {
        return Err(CoreError::Dimension(
            "Ackermann's formula needs a single input".into(),
        ));
    }
    if poles.len() != n {
        return Err(CoreError::Dimension(format!(
            "pole placement needs {n} poles, got {}",
            poles.len()
        )));
    }
    let mut ctrb = DMatrix::<f64>::zeros(n, n);
    let mut col = b.clone();
    for j in 0..n {
        ctrb.set_column(j, &col.column(0));
        col = a * col;
    }
    let coeffs = poly_from_roots(poles);
    // p(A) by Horner's rule
    let eye = DMatrix::<f64>::identity(n, n);
    let mut pa = eye.clone() * coeffs[0];
    for c in &coeffs[1..] {
        pa = &pa * a + &eye * *c;
    }
    let mut en = DMatrix::<f64>::zeros(1, n);
    en[(0, n - 1)] = 1.0;
    // row = e_n' Ctrb^-1  <=>  Ctrb' row' = e_n
    let row_t = ctrb
        .transpose()
        .lu()
        .solve(&en.transpose())
        .ok_or_else(|| {
            CoreError::NotStabilizable("pole placement: (A, B) is not controllable".into())
        })?;
    let rcond_guard = row_t.iter().all(|v| v.is_finite());
    if !rcond_guard {
        return Err(CoreError::NotStabilizable(
            "pole placement: (A, B) is not controllable".into(),
        ));
    }
    Ok(row_t.transpose() * pa)
}

fn symmetrize(m: &mut DMatrix<f64>) {
    let t = m.transpose();
    *m += t;
    *m *= 0.5;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::lti::spectral_radius;
    use proptest::prelude::*;

    #[test]
    fn scalar_dare_closed_form() {
        // x = a^2 x - a^2 x^2 b^2/(r + b^2 x) + q, a = 2, b = 1, q = r = 1:
        // x^2 - 4x - 1 = 0 => x = 2 + sqrt(5)
        let a = DMatrix::from_element(1, 1, 2.0);
        let b = DMatrix::from_element(1, 1, 1.0);
        let i = DMatrix::from_element(1, 1, 1.0);
        let x = dare(&a, &b, &i, &i).unwrap();
        assert!((x[(0, 0)] - (2.0 + 5f64.sqrt())).abs() < 1e-12);
    }

    #[test]
    fn unstabilizable_pair_is_a_clear_error() {
        // the unstable mode 1.5 is not reached by B
        let a = DMatrix::from_row_slice(2, 2, &[1.5, 0.0, 0.0, 0.5]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let i = DMatrix::identity(2, 2);
        let r = DMatrix::identity(1, 1);
        match dare(&a, &b, &i, &r) {
            Err(CoreError::NotStabilizable(msg)) => assert!(msg.contains("1.5")),
            other => panic!("expected NotStabilizable, got {other:?}"),
        }
        // an uncontrollable but stable mode is fine
        let a2 = DMatrix::from_row_slice(2, 2, &[0.5, 0.0, 0.0, 1.5]);
        assert!(dlqr(&a2, &b, &i, &r).is_ok());
    }

    #[test]
    fn ackermann_places_poles() {
        let a = DMatrix::from_row_slice(2, 2, &[1.65, -0.68, 1.0, 0.0]);
        let b = DMatrix::from_row_slice(2, 1, &[1.0, 0.0]);
        let poles = [Complex::new(0.3, 0.2), Complex::new(0.3, -0.2)];
        let l = ackermann(&a, &b, &poles).unwrap();
        let acl = &a - &b * &l;
        // characteristic polynomial z^2 - 0.6 z + 0.13: trace 0.6, det 0.13
        assert!((acl.trace() - 0.6).abs() < 1e-12);
        assert!((acl.determinant() - 0.13).abs() < 1e-12);
    }

    /// sigma_max / sigma_min of [B, AB, .., A^(n-1)B].
    fn ctrb_condition(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
        let n = a.nrows();
        let p = b.ncols();
        let mut c = DMatrix::zeros(n, n * p);
        let mut blk = b.clone();
        for j in 0..n {
            c.view_mut((0, j * p), (n, p)).copy_from(&blk);
            blk = a * blk;
        }
        let sv = c.svd(false, false).singular_values;
        let max = sv.iter().copied().fold(0.0f64, f64::max);
        let min = sv.iter().copied().fold(f64::INFINITY, f64::min);
        max / min
    }

    fn matrix(n: usize, m: usize) -> impl Strategy<Value = DMatrix<f64>> {
        proptest::collection::vec(-2.0f64..2.0, n * m)
            .prop_map(move |v| DMatrix::from_row_slice(n, m, &v))
    }

    proptest! {
        #![proptest_config(crate::testing::seeded(64))]
        /// Random systems (generically stabilizable, often unstable): the
        /// DARE residual is below 1e-9 relative and A - B L is Schur.
        #[test]
        fn dare_residual_and_stability(
            (a, b) in (1usize..6, 1usize..3).prop_flat_map(|(n, p)| (matrix(n, n), matrix(n, p)))
        ) {
            let n = a.nrows();
            let p = b.ncols();
            let q = DMatrix::identity(n, n);
            let r = DMatrix::identity(p, p);
            match dare(&a, &b, &q, &r) {
                Ok(x) => {
                    prop_assert!(dare_residual(&a, &b, &q, &r, &x) < 1e-9);
                    let l = dlqr(&a, &b, &q, &r).unwrap();
                    prop_assert!(spectral_radius(&(&a - &b * &l)) < 1.0);
                }
                // allowed only when the pair is (nearly) unstabilizable
                Err(CoreError::NotStabilizable(_)) => {}
                // a clear refusal is allowed only on an ill-conditioned
                // problem: a nearly singular controllability matrix (seen:
                // 5 unstable modes, one input, cond 1e5, residual 3e-7)
                Err(CoreError::Numerical(m)) if ctrb_condition(&a, &b) > 1e4 => {
                    prop_assert!(m.contains("residual") || m.contains("converge"), "{m}");
                }
                Err(e) => prop_assert!(false, "unexpected error {e} (ctrb condition {:e})", ctrb_condition(&a, &b)),
            }
        }
    }
}
