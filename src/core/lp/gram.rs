//! The interior point's normal equations `A' W A` (see [`super::ipm`]):
//! the rows grouped into twins (a sample's two sides), the groups packed
//! by band length, and the q block computed tile by tile.
//!
//! For A (m x k, row-major, last column gamma's, row i's q entries ending
//! at `ext[i]`, [`super::ipm::band_ends`]) and weights w_i:
//! `A'WA = sum_i w_i a_i a_i'`. A group of rows i, j whose q entries are a
//! and -a (gamma coefficients g_i, g_j) adds `(w_i + w_j) a a'` to the q
//! block, `a (w_i g_i - w_j g_j)` to the gamma column and
//! `w_i g_i^2 + w_j g_j^2` to its diagonal: one rank-one update for two
//! rows. The q block is computed in 4 x 8 tiles of the upper triangle,
//! each accumulated in registers over the groups that reach it (sorted by
//! band end, longest first, those are a prefix): `n_u k^2 / 2`
//! multiply-adds at most for n_u groups, each tile entry written once.
//! The sums run in the same order whatever the instruction set (the AVX2
//! build of the tile loop only widens it), so the result is the same bit
//! for bit on every x86-64 machine.

// dense linear algebra over rows and columns reads best with indices
#![allow(clippy::needless_range_loop)]

use nalgebra::DMatrix;

/// One row of A, or two whose q entries are negatives of each other (a
/// sample's upper and lower bound: `sigma r` and `-sigma r`, bit for bit,
/// docs/conventions.md §4's two sides): `first`'s q entries serve both, `second`'s
/// only its gamma coefficient differs. At m* every two-sided bound's rows
/// come in such pairs, which halves the normal equations' and the
/// products' work on them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RowGroup {
    pub first: usize,
    /// The twin row (q entries `-a_first`), if any.
    pub second: Option<usize>,
}

/// The rows of a row-major m x k matrix (last column gamma's, q entries
/// ending at `ext[i]`) grouped into twins ([`RowGroup`]): row i + 1 joins
/// row i when its q entries are exactly row i's negated. Every row is in
/// exactly one group, in row order.
pub fn twin_groups(a: &[f64], k: usize, ext: &[usize]) -> Vec<RowGroup> {
    let m = ext.len();
    let q = |i: usize| &a[i * k..i * k + ext[i]];
    let mut groups = Vec::with_capacity(m);
    let mut i = 0;
    while i < m {
        let twin =
            i + 1 < m && ext[i + 1] == ext[i] && q(i).iter().zip(q(i + 1)).all(|(x, y)| *x == -*y);
        groups.push(RowGroup {
            first: i,
            second: twin.then_some(i + 1),
        });
        i += 1 + twin as usize;
    }
    groups
}

/// Tile of the q block: P rows by Q columns, P x Q accumulators (8
/// AVX2 registers: enough independent chains to hide the adder's latency).
const P: usize = 4;
const Q: usize = 8;

/// The groups' q entries packed for the tiles: one row per group (its
/// first row's q entries), sorted by band end, longest first (ties in
/// group order), zero-padded to `kp` columns (k - 1 rounded up to a
/// whole tile) and stored in panels of P columns (panel c holds columns
/// cP..cP+P of every row, row after row), so that a tile streams two
/// contiguous panels. Built once per LP; [`PackedGroups::gram`] once per
/// interior-point iteration.
#[derive(Debug, Clone)]
pub struct PackedGroups {
    /// q columns (k - 1) and the padded row length.
    kq: usize,
    kp: usize,
    /// Group index of each packed row.
    order: Vec<usize>,
    /// Band end of each packed row (non-increasing).
    ext: Vec<usize>,
    /// Panel-major: entry (row u, column c P + i) at (c n + u) P + i.
    data: Vec<f64>,
    /// The same, each row times its weight (per call of `gram`).
    weighted: Vec<f64>,
}

impl PackedGroups {
    pub fn new(a: &[f64], k: usize, ext: &[usize], groups: &[RowGroup]) -> Self {
        let kq = k - 1;
        let kp = kq.div_ceil(Q) * Q;
        let mut order: Vec<usize> = (0..groups.len()).collect();
        order.sort_by_key(|&g| std::cmp::Reverse(ext[groups[g].first]));
        let n = order.len();
        let mut data = vec![0.0; n * kp];
        let mut ends = Vec::with_capacity(n);
        for (u, &g) in order.iter().enumerate() {
            let i = groups[g].first;
            let e = ext[i];
            for (col, v) in a[i * k..i * k + e].iter().enumerate() {
                data[((col / P) * n + u) * P + col % P] = *v;
            }
            ends.push(e);
        }
        Self {
            kq,
            kp,
            order,
            ext: ends,
            weighted: vec![0.0; data.len()],
            data,
        }
    }

    /// `A' W A` (see the module) for the weights w(i) of A's rows, plus
    /// 1e-15 of the mean diagonal on the diagonal so that Cholesky succeeds
    /// on a column no weighted row involves.
    pub fn gram(
        &mut self,
        a: &[f64],
        k: usize,
        groups: &[RowGroup],
        w: impl Fn(usize) -> f64,
    ) -> DMatrix<f64> {
        let (kq, kp, g) = (self.kq, self.kp, k - 1);
        let n = self.order.len();
        // per packed row: the q block's weight and the gamma column's
        let mut wq = vec![0.0; n];
        let mut cross = vec![0.0; n];
        let mut gg = 0.0;
        for (u, &gi) in self.order.iter().enumerate() {
            let grp = groups[gi];
            let (i, wi) = (grp.first, w(grp.first));
            let g_i = a[i * k + g];
            wq[u] = wi;
            cross[u] = wi * g_i;
            gg += wi * g_i * g_i;
            if let Some(j) = grp.second {
                let (wj, g_j) = (w(j), a[j * k + g]);
                wq[u] += wj;
                cross[u] -= wj * g_j;
                gg += wj * g_j * g_j;
            }
        }
        for (c, panel) in self.weighted.chunks_exact_mut(n * P).enumerate() {
            let src = &self.data[c * n * P..(c + 1) * n * P];
            for (u, (d, s)) in panel
                .chunks_exact_mut(P)
                .zip(src.chunks_exact(P))
                .enumerate()
            {
                for i in 0..P {
                    d[i] = wq[u] * s[i];
                }
            }
        }
        let mut upper = vec![0.0; kp * kp];
        self.tiles(&mut upper);
        let mut nm = DMatrix::<f64>::zeros(k, k);
        for p in 0..kq {
            for q in p..kq {
                let v = upper[p * kp + q];
                nm[(p, q)] = v;
                nm[(q, p)] = v;
            }
        }
        // the gamma column, panel by panel over the rows that reach it
        let mut col = vec![0.0; kp];
        for (c, pan) in self.data.chunks_exact(n * P).enumerate() {
            let reach = self.ext.partition_point(|e| *e > c * P);
            let out: &mut [f64; P] = (&mut col[c * P..c * P + P]).try_into().expect("panel");
            for (u, x) in pan[..reach * P].chunks_exact(P).enumerate() {
                for i in 0..P {
                    out[i] += cross[u] * x[i];
                }
            }
        }
        for p in 0..kq {
            nm[(p, g)] = col[p];
            nm[(g, p)] = col[p];
        }
        nm[(g, g)] = gg;
        let tr = (0..k).map(|p| nm[(p, p)]).sum::<f64>().max(1e-300);
        for p in 0..k {
            nm[(p, p)] += 1e-15 * tr / k as f64;
        }
        nm
    }

    /// The upper triangle's tiles (row-major kp x kp), by the widest
    /// instruction set the machine has (the same sums in the same order).
    fn tiles(&self, upper: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above
            unsafe { self.tiles_avx2(upper) };
            return;
        }
        self.tiles_body(upper);
    }

    /// [`PackedGroups::tiles_body`] compiled for AVX2.
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn tiles_avx2(&self, upper: &mut [f64]) {
        self.tiles_body(upper);
    }

    /// Each P x Q tile (p0.., q0..) that meets the upper triangle: the sum
    /// over the packed rows that reach column q0 (a prefix) of
    /// `wq_u a_u[p] a_u[q]`, in row order.
    #[inline(always)]
    fn tiles_body(&self, upper: &mut [f64]) {
        let (kp, n) = (self.kp, self.order.len());
        let mut reach = n;
        for q0 in (0..kp).step_by(Q) {
            // rows whose band ends after q0: entries (p, q >= q0) need them
            while reach > 0 && self.ext[reach - 1] <= q0 {
                reach -= 1;
            }
            let (qa, qb) = (
                panel(&self.data, n, q0 / P),
                panel(&self.data, n, q0 / P + 1),
            );
            for p0 in (0..q0 + Q).step_by(P) {
                let pw = panel(&self.weighted, n, p0 / P);
                let mut acc = [[0.0f64; Q]; P];
                for u in 0..reach {
                    let a: &[f64; P] = pw[u * P..u * P + P].try_into().expect("panel");
                    let b0: &[f64; P] = qa[u * P..u * P + P].try_into().expect("panel");
                    let b1: &[f64; P] = qb[u * P..u * P + P].try_into().expect("panel");
                    for i in 0..P {
                        for j in 0..P {
                            acc[i][j] += a[i] * b0[j];
                            acc[i][P + j] += a[i] * b1[j];
                        }
                    }
                }
                for i in 0..P {
                    let row = &mut upper[(p0 + i) * kp + q0..(p0 + i) * kp + q0 + Q];
                    row.copy_from_slice(&acc[i]);
                }
            }
        }
    }
}

/// Panel c (columns cP..cP+P of the n packed rows) of a panel-major array.
fn panel(v: &[f64], n: usize, c: usize) -> &[f64] {
    &v[c * n * P..(c + 1) * n * P]
}

/// `A' W A` for a row-major m x k matrix A (last column gamma's, row i's q
/// entries ending at `ext[i]`, see [`super::ipm::band_ends`]) and row
/// weights w(i): [`PackedGroups::gram`] over the rows' [`twin_groups`],
/// packed for this one call (the interior point packs once per LP).
pub fn weighted_gram(a: &[f64], k: usize, ext: &[usize], w: impl Fn(usize) -> f64) -> DMatrix<f64> {
    let groups = twin_groups(a, k, ext);
    PackedGroups::new(a, k, ext, &groups).gram(a, k, &groups, w)
}

/// `sum a_i b_i` over the shorter of the two, in four interleaved partial
/// sums (`(s0 + s1) + (s2 + s3)`, then the tail in order): independent
/// chains that the compiler can keep in one vector register, and the same
/// sum, bit for bit, whatever the instruction set.
#[inline(always)]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut s = [0.0f64; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for j in 0..4 {
            s[j] += x[j] * y[j];
        }
    }
    let mut t = (s[0] + s[1]) + (s[2] + s[3]);
    for (x, y) in ra.iter().zip(rb) {
        t += x * y;
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The dispatched tile loop (AVX2 where the CPU has it) equals the
    /// plain one bit for bit: results do not depend on the machine.
    #[test]
    fn the_tiles_are_the_same_bits_with_and_without_avx2() {
        let k = 37;
        let (a, ext) = super::super::ipm::banded_example(203, k);
        let groups = twin_groups(&a, k, &ext);
        let mut p = PackedGroups::new(&a, k, &ext, &groups);
        p.gram(&a, k, &groups, |i| 1.0 + (i % 5) as f64 * 1e3);
        let mut fast = vec![0.0; p.kp * p.kp];
        let mut plain = fast.clone();
        p.tiles(&mut fast);
        p.tiles_body(&mut plain);
        assert!(
            fast.iter()
                .zip(&plain)
                .all(|(x, y)| x.to_bits() == y.to_bits())
        );
        assert!(fast.iter().any(|v| *v != 0.0));
    }

    #[test]
    fn dot_is_the_sum_of_products() {
        for n in [0, 1, 3, 4, 5, 17] {
            let a: Vec<f64> = (0..n).map(|i| i as f64 + 0.5).collect();
            let b: Vec<f64> = (0..n).map(|i| 2.0 - i as f64).collect();
            let want: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
            assert!((dot(&a, &b) - want).abs() <= 1e-12 * want.abs().max(1.0));
        }
    }
}
