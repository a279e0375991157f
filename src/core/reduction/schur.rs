//! Ordered real Schur form and the additive split of a system into its
//! slow/unstable and stable parts (docs/conventions.md §7; docs/conventions.md §8).
//!
//! Method: nalgebra's real Schur form `A = U T U'` (T quasi-upper
//! triangular, 1x1 and 2x2 diagonal blocks), 2x2 blocks with real
//! eigenvalues split by a rotation, then the selected blocks moved to the
//! top by swaps of adjacent blocks (Bai & Demmel, "On swapping diagonal
//! blocks in real Schur form", Linear Algebra Appl. 186, 1993: the small
//! Sylvester equation `T11 X - X T22 = T12` and an orthogonal basis of
//! `[-X; I]`, LAPACK `dtrexc`'s direct swap). The split itself is the
//! block diagonalization `[I X; 0 I]` with `T11 X - X T22 = -T12`, solved
//! column by column over T22's blocks (Bartels-Stewart).

// dense linear algebra over blocks reads best with indices
#![allow(clippy::needless_range_loop)]

use nalgebra::{Complex, DMatrix};

use crate::core::CoreError;
use crate::core::lti::StateSpace;

/// `A = U T U'` with T quasi-upper triangular and the first `leading`
/// states holding exactly the selected eigenvalues.
#[derive(Debug, Clone)]
pub struct OrderedSchur {
    /// Orthogonal, n x n.
    pub u: DMatrix<f64>,
    /// Quasi-upper triangular, n x n; entries below the block diagonal are
    /// exactly 0.
    pub t: DMatrix<f64>,
    /// Size of the leading block (the selected eigenvalues).
    pub leading: usize,
}

/// The diagonal blocks of a quasi-triangular T: (start, size) in order.
fn blocks(t: &DMatrix<f64>) -> Vec<(usize, usize)> {
    let n = t.nrows();
    let mut out = Vec::new();
    let mut i = 0;
    while i < n {
        let size = if i + 1 < n && t[(i + 1, i)] != 0.0 {
            2
        } else {
            1
        };
        out.push((i, size));
        i += size;
    }
    out
}

/// The eigenvalue(s) of the diagonal block at `j` of size `size`.
fn block_eigenvalue(t: &DMatrix<f64>, j: usize, size: usize) -> Complex<f64> {
    if size == 1 {
        return Complex::new(t[(j, j)], 0.0);
    }
    let (a, b, c, d) = (t[(j, j)], t[(j, j + 1)], t[(j + 1, j)], t[(j + 1, j + 1)]);
    let half = 0.5 * (a - d);
    let disc = half * half + b * c;
    // a complex pair (real pairs are split before): modulus sqrt(det)
    Complex::new(0.5 * (a + d), (-disc).max(0.0).sqrt())
}

/// Applies the orthogonal `g` ((k x k), acting on states j..j+k) as
/// `T <- G' T G`, `U <- U G`.
fn rotate(t: &mut DMatrix<f64>, u: &mut DMatrix<f64>, j: usize, g: &DMatrix<f64>) {
    let k = g.nrows();
    let n = t.nrows();
    let rows = g.transpose() * t.view((j, 0), (k, n));
    t.view_mut((j, 0), (k, n)).copy_from(&rows);
    let cols = t.view((0, j), (n, k)) * g;
    t.view_mut((0, j), (n, k)).copy_from(&cols);
    let ucols = u.view((0, j), (n, k)) * g;
    u.view_mut((0, j), (n, k)).copy_from(&ucols);
}

/// Orthonormal basis of `y`'s columns (full column rank, at most 4 rows),
/// completed to a square orthogonal matrix whose first columns span `y`.
fn completed_basis(y: &DMatrix<f64>) -> DMatrix<f64> {
    let k = y.nrows();
    let mut basis: Vec<nalgebra::DVector<f64>> = Vec::new();
    let candidates = (0..y.ncols())
        .map(|c| y.column(c).into_owned())
        .chain((0..k).map(|i| {
            let mut e = nalgebra::DVector::zeros(k);
            e[i] = 1.0;
            e
        }));
    for mut v in candidates {
        if basis.len() == k {
            break;
        }
        let scale = v.norm();
        // two rounds of Gram-Schmidt
        for _ in 0..2 {
            for b in &basis {
                let dot = b.dot(&v);
                v -= b * dot;
            }
        }
        let norm = v.norm();
        if norm > 1e-8 * scale.max(f64::MIN_POSITIVE) && norm > 0.0 {
            basis.push(v / norm);
        }
    }
    DMatrix::from_columns(&basis)
}

/// Solves `a x - x b = c` for x (p x q) with p, q small, by the Kronecker
/// form `(I_q ⊗ a - b' ⊗ I_p) vec(x) = vec(c)` and full-pivot LU.
fn small_sylvester(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
) -> Result<DMatrix<f64>, CoreError> {
    let (p, q) = (a.nrows(), b.nrows());
    if p == 0 || q == 0 {
        return Ok(DMatrix::zeros(p, q));
    }
    let mut k = DMatrix::zeros(p * q, p * q);
    for col in 0..q {
        for row in 0..p {
            let i = row + p * col;
            for r in 0..p {
                k[(i, r + p * col)] += a[(row, r)];
            }
            for r in 0..q {
                k[(i, row + p * r)] -= b[(r, col)];
            }
        }
    }
    let rhs = nalgebra::DVector::from_column_slice(c.as_slice());
    let x = k.full_piv_lu().solve(&rhs).ok_or_else(|| {
        CoreError::Numerical("Sylvester equation: the blocks share an eigenvalue".into())
    })?;
    Ok(DMatrix::from_column_slice(p, q, x.as_slice()))
}

/// Swaps the adjacent diagonal blocks at `j` (size p) and `j + p` (size q).
fn swap_blocks(
    t: &mut DMatrix<f64>,
    u: &mut DMatrix<f64>,
    j: usize,
    p: usize,
    q: usize,
) -> Result<(), CoreError> {
    let t11 = t.view((j, j), (p, p)).into_owned();
    let t12 = t.view((j, j + p), (p, q)).into_owned();
    let t22 = t.view((j + p, j + p), (q, q)).into_owned();
    let x = small_sylvester(&t11, &t22, &t12)?;
    // [-X; I] spans the invariant subspace of T22's eigenvalues
    let mut y = DMatrix::zeros(p + q, q);
    y.view_mut((0, 0), (p, q)).copy_from(&(-x));
    y.view_mut((p, 0), (q, q)).fill_with_identity();
    let g = completed_basis(&y);
    if g.ncols() != p + q {
        return Err(CoreError::Numerical(
            "Schur reordering: no orthogonal basis for a block swap".into(),
        ));
    }
    rotate(t, u, j, &g);
    // the block now below the diagonal must have vanished
    let scale = t.norm().max(f64::MIN_POSITIVE);
    let low = t.view((j + q, j), (p, q)).norm();
    if low > 1e3 * f64::EPSILON * scale {
        return Err(CoreError::Numerical(format!(
            "Schur reordering: a block swap left {low:.1e} below the diagonal"
        )));
    }
    t.view_mut((j + q, j), (p, q)).fill(0.0);
    Ok(())
}

/// Splits every 2x2 diagonal block with real eigenvalues into two 1x1
/// blocks by a rotation whose first column is an eigenvector.
fn split_real_pairs(t: &mut DMatrix<f64>, u: &mut DMatrix<f64>) {
    for (j, size) in blocks(t) {
        if size != 2 {
            continue;
        }
        let (a, b, c, d) = (t[(j, j)], t[(j, j + 1)], t[(j + 1, j)], t[(j + 1, j + 1)]);
        let half = 0.5 * (a - d);
        let disc = half * half + b * c;
        if disc < 0.0 {
            continue;
        }
        let lambda = 0.5 * (a + d) + half.signum() * disc.sqrt();
        // eigenvector of [[a, b], [c, d]] for lambda: the larger of two forms
        let v1 = (b, lambda - a);
        let v2 = (lambda - d, c);
        let (x, y) = if v1.0.hypot(v1.1) >= v2.0.hypot(v2.1) {
            v1
        } else {
            v2
        };
        let r = x.hypot(y);
        if r == 0.0 {
            t[(j + 1, j)] = 0.0;
            continue;
        }
        let g = DMatrix::from_row_slice(2, 2, &[x / r, -y / r, y / r, x / r]);
        rotate(t, u, j, &g);
        t[(j + 1, j)] = 0.0;
    }
}

/// The real Schur form of `a` with the eigenvalues for which `select` is
/// true moved to the leading block (their order within each group kept).
///
/// Errors when the Schur iteration does not converge or a swap is not
/// accurate (relative residual above 1e3 eps).
pub fn ordered_schur(
    a: &DMatrix<f64>,
    select: impl Fn(Complex<f64>) -> bool,
) -> Result<OrderedSchur, CoreError> {
    let n = a.nrows();
    if a.iter().any(|v| !v.is_finite()) {
        return Err(CoreError::Numerical(
            "Schur form of a non-finite matrix".into(),
        ));
    }
    let (mut u, mut t) = if n == 0 {
        (DMatrix::zeros(0, 0), DMatrix::zeros(0, 0))
    } else {
        nalgebra::linalg::Schur::try_new(a.clone(), f64::EPSILON, 10_000)
            .ok_or_else(|| CoreError::Numerical("Schur iteration did not converge".into()))?
            .unpack()
    };
    // exact zeros below the block diagonal, negligible subdiagonals dropped
    for j in 0..n {
        for i in j + 2..n {
            t[(i, j)] = 0.0;
        }
        if j + 1 < n {
            let s = t[(j, j)].abs() + t[(j + 1, j + 1)].abs();
            if t[(j + 1, j)].abs() <= f64::EPSILON * s {
                t[(j + 1, j)] = 0.0;
            }
        }
    }
    split_real_pairs(&mut t, &mut u);
    // move the selected blocks up, one adjacent swap at a time
    let mut leading = 0;
    let mut j = 0;
    while j < n {
        let size = if j + 1 < n && t[(j + 1, j)] != 0.0 {
            2
        } else {
            1
        };
        if select(block_eigenvalue(&t, j, size)) {
            let mut at = j;
            while at > leading {
                // the block just above `at`, which is not selected
                let above = if at >= 2 && t[(at - 1, at - 2)] != 0.0 {
                    2
                } else {
                    1
                };
                swap_blocks(&mut t, &mut u, at - above, above, size)?;
                at -= above;
            }
            leading += size;
        }
        j += size;
    }
    Ok(OrderedSchur { u, t, leading })
}

/// Solves `a x - x b = c` (a p x p, b q x q quasi-upper triangular with
/// disjoint spectra, c p x q) column by column over b's diagonal blocks
/// (Bartels-Stewart with a already triangular): for a 1x1 block at j,
/// `(a - b_jj I) x_j = c_j + sum_{i<j} x_i b_ij`; for a 2x2 block the two
/// columns together by their Kronecker form.
pub fn sylvester_quasi_triangular(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
) -> Result<DMatrix<f64>, CoreError> {
    let (p, q) = (a.nrows(), b.nrows());
    let mut x = DMatrix::zeros(p, q);
    for (j, size) in blocks(b) {
        let mut rhs = c.columns(j, size).into_owned();
        for col in 0..size {
            for i in 0..j {
                let bij = b[(i, j + col)];
                if bij != 0.0 {
                    for r in 0..p {
                        rhs[(r, col)] += x[(r, i)] * bij;
                    }
                }
            }
        }
        let bjj = b.view((j, j), (size, size)).into_owned();
        let xj = small_sylvester(a, &bjj, &rhs)?;
        x.columns_mut(j, size).copy_from(&xj);
    }
    Ok(x)
}

/// A system split additively, `G = G_slow + G_stable` (D in G_stable).
#[derive(Debug, Clone)]
pub struct AdditiveSplit {
    /// The modes with `|lambda| >= radius`, kept exactly (D = 0).
    pub slow: StateSpace,
    /// The modes with `|lambda| < radius`, and G's D.
    pub stable: StateSpace,
}

/// Splits `g` at the modulus `radius` (docs/conventions.md §8: `1 - 1e-6`): the
/// ordered Schur form puts the slow modes first, `x = U [I X; 0 I] eta`
/// with `T11 X - X T22 = -T12` makes the state matrix block diagonal, so
/// `G_slow = (T11, B1 - X B2, C1, 0)` and
/// `G_stable = (T22, B2, C1 X + C2, D)` with `[B1; B2] = U' B`,
/// `[C1 C2] = C U`.
pub fn additive_split(g: &StateSpace, radius: f64) -> Result<AdditiveSplit, CoreError> {
    let n = g.order();
    let s = ordered_schur(&g.a, |l| l.norm() >= radius)?;
    let nu = s.leading;
    let ns = n - nu;
    let bt = s.u.transpose() * &g.b;
    let ct = &g.c * &s.u;
    let t11 = s.t.view((0, 0), (nu, nu)).into_owned();
    let t12 = s.t.view((0, nu), (nu, ns)).into_owned();
    let t22 = s.t.view((nu, nu), (ns, ns)).into_owned();
    let x = sylvester_quasi_triangular(&t11, &t22, &(-t12))?;
    let b1 = bt.rows(0, nu).into_owned();
    let b2 = bt.rows(nu, ns).into_owned();
    let c1 = ct.columns(0, nu).into_owned();
    let c2 = ct.columns(nu, ns).into_owned();
    let slow = StateSpace::new(
        t11,
        &b1 - &x * &b2,
        c1.clone(),
        DMatrix::zeros(g.c.nrows(), g.b.ncols()),
    )?;
    let stable = StateSpace::new(t22, b2, &c1 * &x + c2, g.d.clone())?;
    Ok(AdditiveSplit { slow, stable })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::lti::eigenvalues;
    use proptest::prelude::*;

    fn random_matrix(n: usize, seed: &[f64]) -> DMatrix<f64> {
        DMatrix::from_fn(n, n, |i, j| {
            seed[(i * n + j) % seed.len()] * (1.0 + (i + 2 * j) as f64 * 0.1)
        })
    }

    proptest! {
        #![proptest_config(crate::testing::seeded(32))]
        /// The reordered form is still a Schur form of A (A = U T U',
        /// U orthogonal, to 1e-12 relative) and its leading block holds
        /// exactly the eigenvalues selected.
        #[test]
        fn reordered_schur_is_a_schur_form(
            seed in proptest::collection::vec(-1.5f64..1.5, 16..40),
            n in 1usize..14,
            radius in 0.3f64..1.5,
        ) {
            let a = random_matrix(n, &seed);
            let s = ordered_schur(&a, |l| l.norm() >= radius).unwrap();
            let scale = a.norm().max(1.0);
            let back = &s.u * &s.t * s.u.transpose();
            prop_assert!((back - &a).norm() < 1e-12 * scale * n as f64);
            let ortho = s.u.transpose() * &s.u - DMatrix::identity(n, n);
            prop_assert!(ortho.norm() < 1e-13 * n as f64);
            for j in 0..n {
                for i in j + 2..n {
                    prop_assert_eq!(s.t[(i, j)], 0.0);
                }
            }
            let lead = eigenvalues(&s.t.view((0, 0), (s.leading, s.leading)).into_owned());
            let rest = eigenvalues(&s.t.view((s.leading, s.leading), (n - s.leading, n - s.leading)).into_owned());
            // a margin for eigenvalues on the selection boundary
            prop_assert!(lead.iter().all(|l| l.norm() >= radius * (1.0 - 1e-9)));
            prop_assert!(rest.iter().all(|l| l.norm() < radius * (1.0 + 1e-9)));
            let selected = eigenvalues(&a).iter().filter(|l| l.norm() >= radius).count();
            prop_assert!(s.leading.abs_diff(selected) <= 1 || lead.iter().chain(&rest).any(|l| (l.norm() - radius).abs() < 1e-9));
        }

        /// sylvester_quasi_triangular solves a x - x b = c (residual 1e-10
        /// relative) on Schur forms of random matrices.
        #[test]
        fn sylvester_residual(
            seed in proptest::collection::vec(-1.5f64..1.5, 16..40),
            p in 1usize..6,
            q in 1usize..8,
        ) {
            let a = ordered_schur(&(random_matrix(p, &seed) * 0.1 + DMatrix::identity(p, p) * 3.0), |_| false).unwrap().t;
            let b = ordered_schur(&random_matrix(q, &seed[1..]), |_| false).unwrap().t;
            let c = DMatrix::from_fn(p, q, |i, j| seed[(i + 3 * j) % seed.len()]);
            let x = sylvester_quasi_triangular(&a, &b, &c).unwrap();
            let res = &a * &x - &x * &b - &c;
            prop_assert!(res.norm() < 1e-10 * (c.norm() + (a.norm() + b.norm()) * x.norm()));
        }
    }
}
