//! The dense Cholesky factorization `N = L L'` of the interior point's
//! normal equations and of the certificate's corrections (k x k, k the
//! LP's columns: up to a few hundred).
//!
//! Method: the left-looking column algorithm (Golub & Van Loan, Matrix
//! Computations, 4th ed., Alg. 4.2.2), the order of operations of
//! nalgebra's `Cholesky::new`: column j gets `-L[j,k] L[j.., k]` for k =
//! 0..j in turn, then its diagonal is square-rooted and the rest divided
//! by it. The same arithmetic on contiguous slices instead of matrix
//! views: nalgebra's per-column overhead made its factorization as costly
//! as forming N itself (12 % of the double tank's run, `perf`).

use nalgebra::{DMatrix, DVector};

/// `N = L L'` for a symmetric positive definite N.
#[derive(Debug, Clone)]
pub struct Cholesky {
    n: usize,
    /// L, column-major; the strict upper triangle holds N's entries.
    l: Vec<f64>,
}

impl Cholesky {
    /// Factors `n` (its lower triangle is read). None when a pivot is not
    /// positive (N not positive definite to working precision) or not a
    /// number.
    pub fn new(n: DMatrix<f64>) -> Option<Self> {
        let k = n.nrows();
        assert_eq!(k, n.ncols(), "the normal matrix is square");
        let mut l: Vec<f64> = n.data.into();
        factor_in_place(&mut l, k)?;
        Some(Self { n: k, l })
    }

    /// `N^-1 b`: `L y = b` forward, then `L' x = y` backward.
    pub fn solve(&self, b: &DVector<f64>) -> DVector<f64> {
        let mut x: Vec<f64> = b.iter().copied().collect();
        self.solve_in_place(&mut x);
        DVector::from_vec(x)
    }

    /// [`Cholesky::solve`] overwriting `x` (b on entry, `N^-1 b` on exit),
    /// without allocating; the same operations, bit for bit.
    pub fn solve_in_place(&self, x: &mut [f64]) {
        let n = self.n;
        assert_eq!(x.len(), n, "right-hand side of the factored size");
        for j in 0..n {
            let col = &self.l[j * n..(j + 1) * n];
            let v = x[j] / col[j];
            x[j] = v;
            for (xi, lij) in x[j + 1..].iter_mut().zip(&col[j + 1..]) {
                *xi -= v * lij;
            }
        }
        for j in (0..n).rev() {
            let col = &self.l[j * n..(j + 1) * n];
            x[j] = (x[j] - dot8(&col[j + 1..], &x[j + 1..])) / col[j];
        }
    }
}

/// `a . b` summed as nalgebra's `dot` on dynamic vectors: eight partial
/// sums over blocks of eight, joined as (0+4) (1+5) (2+6) (3+7), then the
/// remainder in order (so that [`Cholesky::solve`] equals nalgebra's bit
/// for bit, as the factor does).
fn dot8(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let mut acc = [0.0f64; 8];
    let mut i = 0;
    while n - i >= 8 {
        for t in 0..8 {
            acc[t] += a[i + t] * b[i + t];
        }
        i += 8;
    }
    let mut res = 0.0;
    res += acc[0] + acc[4];
    res += acc[1] + acc[5];
    res += acc[2] + acc[6];
    res += acc[3] + acc[7];
    for k in i..n {
        res += a[k] * b[k];
    }
    res
}

/// The left-looking factorization of the column-major k x k `a` in place
/// (lower triangle); None at a pivot that is not positive. By the widest
/// instruction set the machine has (the same sums in the same order).
fn factor_in_place(a: &mut [f64], k: usize) -> Option<()> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above
        return unsafe { factor_avx2(a, k) };
    }
    factor_body(a, k)
}

/// [`factor_body`] compiled for AVX2.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn factor_avx2(a: &mut [f64], k: usize) -> Option<()> {
    factor_body(a, k)
}

/// Column j: `a[i, j] += -L[j, c] L[i, c]` for c = 0..j in turn (i >= j),
/// four columns c per pass over the rows (register blocking: column j is
/// read and written once per four, each entry's sum still in the order
/// of c), then the square root of the pivot and the division.
#[inline(always)]
fn factor_body(a: &mut [f64], k: usize) -> Option<()> {
    for j in 0..k {
        let (done, rest) = a.split_at_mut(j * k);
        let col_j = &mut rest[j..k];
        let col = |c: usize| &done[c * k + j..c * k + k];
        let mut c = 0;
        while c + 4 <= j {
            let (c0, c1, c2, c3) = (col(c), col(c + 1), col(c + 2), col(c + 3));
            let (f0, f1, f2, f3) = (-c0[0], -c1[0], -c2[0], -c3[0]);
            for (i, y) in col_j.iter_mut().enumerate() {
                *y = (((*y + f0 * c0[i]) + f1 * c1[i]) + f2 * c2[i]) + f3 * c3[i];
            }
            c += 4;
        }
        while c < j {
            let cc = col(c);
            let f = -cc[0];
            for (y, x) in col_j.iter_mut().zip(cc) {
                *y += f * x;
            }
            c += 1;
        }
        let d = col_j[0];
        if d.is_nan() || d <= 0.0 {
            return None;
        }
        let d = d.sqrt();
        col_j[0] = d;
        for v in &mut col_j[1..] {
            *v /= d;
        }
    }
    Some(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(crate::testing::seeded(32))]
        /// On random A'WA (weights spanning 1e-8..1e8): L L' = N and
        /// N x = b to 1e-9 relative (residuals), the factor and the
        /// solution equal to nalgebra's bit for bit (the same operations in
        /// the same order).
        #[test]
        fn factor_and_solve_residuals(
            seed in proptest::collection::vec(-1.0f64..1.0, 64..128),
            k in 1usize..40,
            logw in proptest::collection::vec(-8.0f64..8.0, 64..65),
        ) {
            let rows = 3 * k + 2;
            let a = DMatrix::from_fn(rows, k, |i, j| seed[(7 * i + 3 * j) % seed.len()] + if i == j { 2.0 } else { 0.0 });
            let w = DMatrix::from_fn(rows, rows, |i, j| if i == j { 10f64.powf(logw[i % logw.len()]) } else { 0.0 });
            let n = a.transpose() * w * &a;
            let c = Cholesky::new(n.clone()).unwrap();
            let l = DMatrix::from_fn(k, k, |i, j| if i >= j { c.l[i + k * j] } else { 0.0 });
            prop_assert!((&l * l.transpose() - &n).norm() <= 1e-12 * n.norm());
            let reference = n.clone().cholesky().unwrap().l();
            prop_assert_eq!(&l, &reference);
            let b = DVector::from_fn(k, |i, _| seed[(5 * i + 1) % seed.len()]);
            let x = c.solve(&b);
            let r = &n * &x - &b;
            prop_assert!(r.norm() <= 1e-9 * (n.norm() * x.norm() + b.norm()), "residual {}", r.norm());
            prop_assert_eq!(x, n.cholesky().unwrap().solve(&b));
        }
    }

    #[test]
    fn indefinite_and_nan_matrices_are_refused() {
        let m = |v: &[f64]| DMatrix::from_row_slice(2, 2, v);
        assert!(Cholesky::new(m(&[1.0, 2.0, 2.0, 1.0])).is_none());
        assert!(Cholesky::new(m(&[0.0, 0.0, 0.0, 1.0])).is_none());
        assert!(Cholesky::new(m(&[f64::NAN, 0.0, 0.0, 1.0])).is_none());
        assert!(Cholesky::new(m(&[4.0, 2.0, 2.0, 5.0])).is_some());
    }
}
