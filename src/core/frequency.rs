//! Closed-loop pairs on the unit circle for peak bounds (docs/conventions.md §10):
//! the peak rows' frequency grid, and `W_ij`, `R_ij = T12_i T21_j`
//! evaluated exactly from the T realization (2-11) at those frequencies.

use std::sync::{Arc, Mutex};

use nalgebra::{Complex, DMatrix};

use super::bounds::{FrequencyGrid, Pair};
use super::controller::closed_loop_system;
use super::lti::StateSpace;
use super::plant::GeneralizedPlant;
use super::qparam::QParameterization;

pub type C64 = Complex<f64>;

/// docs/conventions.md §10's grid Ω in rad/s for sample time h, F = `frequencies`
/// and the band [lo, hi]: {0} ∪ {(π/h)·10^(-3 + 3k/(F-1)) : k = 0..F-1}
/// restricted to [lo, hi], plus lo and hi themselves when not already in
/// it (equal within 1e-12 relative), ascending.
pub fn peak_grid(h: f64, frequencies: usize, band: (f64, f64)) -> Vec<f64> {
    let nyq = std::f64::consts::PI / h;
    let (lo, hi) = band;
    let f = frequencies.max(2);
    let mut w: Vec<f64> = std::iter::once(0.0)
        .chain((0..f).map(|k| nyq * 10f64.powf(-3.0 + 3.0 * k as f64 / (f - 1) as f64)))
        .filter(|&om| om >= lo && om <= hi)
        .collect();
    let same = |a: f64, b: f64| (a - b).abs() <= 1e-12 * a.abs().max(b.abs());
    for end in [lo, hi] {
        if !w.iter().any(|&om| same(om, end)) {
            w.push(end);
        }
    }
    w.sort_by(f64::total_cmp);
    w
}

/// `W_ij(e^{jωh})` and `R_ij^ab(e^{jωh})` of one pair at the frequencies
/// `omega` (rad/s): `H_ij = W_ij + Σ_ab R_ij^ab Q_ab` at each (one
/// actuator and one measurement: `W + R Q`). docs/conventions.md §11: `R_ij^ab =
/// T12[i,a] T21[b,j]`, entry e = a·ny + b of Q.
#[derive(Debug, Clone, PartialEq)]
pub struct PairFrequency {
    pub pair: Pair,
    pub omega: Vec<f64>,
    pub w: Vec<C64>,
    /// `R^e` at grid point f is `r[f * entries + e]`.
    pub r: Vec<C64>,
    /// Entries of Q, nu·ny (the LP's columns per tap).
    pub entries: usize,
    /// `e^{-jωh}` at each ω (Q's delay).
    pub delay: Vec<C64>,
    pub sample_time: f64,
}

impl PairFrequency {
    /// W and R of `pair` from the T realization (2-11) at every ω: one
    /// complex LU of `zI - A_T` per frequency, with the columns of B_T of
    /// input j and of r: `W = C_i x_j + D_ij`, `T12_i = C_i x_r + D_ir`,
    /// `T21_j = C_e x_j + D_ej` (e the last output of T).
    pub fn new(qp: &QParameterization, pair: Pair, omega: Vec<f64>, h: f64) -> Self {
        let t = &qp.t;
        let entries = qp.nu * qp.ny;
        let mut w = Vec::with_capacity(omega.len());
        let mut r = Vec::with_capacity(omega.len() * entries);
        for &om in &omega {
            let (wf, rf) = w_r_entries(
                t,
                (qp.nz, qp.nw),
                (qp.nu, qp.ny),
                pair,
                C64::from_polar(1.0, om * h),
            );
            w.push(wf);
            r.extend(rf);
        }
        let delay = omega
            .iter()
            .map(|&om| C64::from_polar(1.0, -om * h))
            .collect();
        Self {
            pair,
            omega,
            w,
            r,
            entries,
            delay,
            sample_time: h,
        }
    }

    /// `Σ_e |R^e|` at grid point f (the scale of H's dependence on Q).
    pub fn r_norm(&self, f: usize) -> f64 {
        let ne = self.entries;
        self.r[f * ne..(f + 1) * ne].iter().map(|c| c.norm()).sum()
    }

    /// `Q(e^{jωh}) = Σ_l q_l e^{-jωhl}` at grid point f (Horner).
    pub fn q_at(&self, q: &[f64], f: usize) -> C64 {
        let x = self.delay[f];
        q.iter()
            .rev()
            .fold(C64::new(0.0, 0.0), |acc, &ql| acc * x + ql)
    }

    /// `H(e^{jωh}) = W + Σ_e R^e Q_e` at grid point f for the LP's q
    /// (tap-major, entries row-major within a tap; one entry: `W + R Q`).
    pub fn h_at(&self, q: &[f64], f: usize) -> C64 {
        let ne = self.entries;
        if ne == 1 {
            return self.w[f] + self.r[f] * self.q_at(q, f);
        }
        let x = self.delay[f];
        let taps = q.len() / ne;
        (0..ne).fold(self.w[f], |h, e| {
            let qe = (0..taps)
                .rev()
                .fold(C64::new(0.0, 0.0), |acc, k| acc * x + q[k * ne + e]);
            h + self.r[f * ne + e] * qe
        })
    }
}

impl PairFrequency {
    /// [`PairFrequency::h_at`] at every grid point, the same numbers bit
    /// for bit. With one entry, Horner's rule runs on `LANES` grid points
    /// at once: the same multiplications and additions per point in the same
    /// order, interleaved, so that one point's chain of dependent complex
    /// products no longer waits on the last (the scalar loop is latency
    /// bound: a tap costs a multiply and an add in sequence).
    pub fn h_all(&self, q: &[f64]) -> Vec<C64> {
        let n = self.omega.len();
        if self.entries != 1 {
            return (0..n).map(|f| self.h_at(q, f)).collect();
        }
        let mut out = Vec::with_capacity(n);
        let mut f = 0;
        while f + LANES <= n {
            let (mut ar, mut ai) = ([0.0f64; LANES], [0.0f64; LANES]);
            let (mut xr, mut xi) = ([0.0f64; LANES], [0.0f64; LANES]);
            for t in 0..LANES {
                xr[t] = self.delay[f + t].re;
                xi[t] = self.delay[f + t].im;
            }
            for &ql in q.iter().rev() {
                for t in 0..LANES {
                    // (acc * x) + ql, as num_complex computes it
                    let re = ar[t] * xr[t] - ai[t] * xi[t];
                    let im = ar[t] * xi[t] + ai[t] * xr[t];
                    ar[t] = re + ql;
                    ai[t] = im;
                }
            }
            for t in 0..LANES {
                out.push(self.w[f + t] + self.r[f + t] * C64::new(ar[t], ai[t]));
            }
            f += LANES;
        }
        out.extend((f..n).map(|f| self.h_at(q, f)));
        out
    }
}

/// Grid points per pass of [`PairFrequency::h_all`].
const LANES: usize = 8;

/// W of a pair and `R^ab = T12[i,a] T21[b,j]` for every entry e = a·ny + b
/// of Q (docs/conventions.md §11) at one point z of the unit circle: one complex LU of
/// `zI - A_T` with the columns of B_T of input j and of r_1..r_nu; T's
/// outputs nz..nz + ny are e.
pub(crate) fn w_r_entries(
    t: &StateSpace,
    (nz, nw): (usize, usize),
    (nu, ny): (usize, usize),
    pair: Pair,
    z: C64,
) -> (C64, Vec<C64>) {
    let n = t.order();
    let (i, j) = (pair.output, pair.input);
    let products = |t12: &dyn Fn(usize) -> C64, t21: &dyn Fn(usize) -> C64| -> Vec<C64> {
        (0..nu * ny).map(|e| t12(e / ny) * t21(e % ny)).collect()
    };
    if n == 0 {
        let d = |r: usize, c: usize| C64::new(t.d[(r, c)], 0.0);
        return (d(i, j), products(&|a| d(i, nw + a), &|b| d(nz + b, j)));
    }
    let mut m = t.a.map(|v| C64::new(-v, 0.0));
    for k in 0..n {
        m[(k, k)] += z;
    }
    let rhs = DMatrix::from_fn(n, 1 + nu, |k, c| {
        C64::new(t.b[(k, if c == 0 { j } else { nw + c - 1 })], 0.0)
    });
    let Some(x) = m.lu().solve(&rhs) else {
        let nan = C64::new(f64::NAN, f64::NAN);
        return (nan, vec![nan; nu * ny]);
    };
    let dot = |row: usize, col: usize| -> C64 {
        (0..n).fold(C64::new(0.0, 0.0), |acc, k| {
            acc + x[(k, col)] * t.c[(row, k)]
        })
    };
    let w = dot(i, 0) + t.d[(i, j)];
    let t12 = |a: usize| dot(i, 1 + a) + t.d[(i, nw + a)];
    let t21 = |b: usize| dot(nz + b, 0) + t.d[(nz + b, j)];
    (w, products(&t12, &t21))
}

/// `H_ij(e^{jωh})` of the loop of the generalized plant and any
/// controller u = C y (state space, input y, output u) at each ω: the
/// closed loop w -> z ([`closed_loop_system`], states [x; x_c]) evaluated
/// by [`HessenbergResponse`] — independent of T and Q (the route of a
/// reduced controller, and a check of `W + R Q`). The loop must have no
/// pole on the unit circle (NaN there).
pub fn loop_response(
    plant: &GeneralizedPlant,
    controller: &StateSpace,
    pair: Pair,
    omega: &[f64],
) -> Vec<C64> {
    let cl = closed_loop_system(plant, &super::baseline::as_controller(plant, controller));
    let eval = HessenbergResponse::new(&cl, pair.output, pair.input);
    let h = plant.sample_time;
    omega
        .iter()
        .map(|&om| eval.at(C64::from_polar(1.0, om * h)))
        .collect()
}

/// Entries `G_ij(z) = c_i' (zI - A)^-1 b_j + d_ij` of a state space, for
/// many z: A reduced once to upper Hessenberg form `H = U' A U` (O(n^3)),
/// then each z costs one O(n^2) elimination of `zI - H` (partial pivoting
/// between the two rows that hold each column's subdiagonal), shared by
/// every input column asked for.
#[derive(Debug, Clone)]
pub struct HessenbergResponse {
    /// Its order n.
    n: usize,
    /// `H = U' A U`, row-major, only the Hessenberg part (row r from
    /// column r - 1 on) filled.
    h: Vec<f64>,
    /// `U' b_j` of each input j asked for, one after the other.
    b: Vec<f64>,
    /// `c_i' U` of each output i asked for, one after the other.
    c: Vec<f64>,
    /// `d_ij`, output-major.
    d: Vec<f64>,
    inputs: usize,
}

impl HessenbergResponse {
    /// Entry (output i, input j) of `sys`.
    pub fn new(sys: &StateSpace, i: usize, j: usize) -> Self {
        Self::entries(sys, &[i], &[j])
    }

    /// Every entry of `sys` ([`Self::matrix_at`]): the transfer matrix of
    /// a system of high order (a controller of order 4 + 2 m) at many
    /// frequencies for O(n^2) each after one O(n^3) reduction, where
    /// [`StateSpace::eval`] factors `zI - A` at every z.
    pub fn all(sys: &StateSpace) -> Self {
        let outputs: Vec<usize> = (0..sys.c.nrows()).collect();
        let inputs: Vec<usize> = (0..sys.b.ncols()).collect();
        Self::entries(sys, &outputs, &inputs)
    }

    /// The entries of [`Self::at_all`] as a matrix (outputs x inputs).
    pub fn matrix_at(&self, z: C64) -> DMatrix<C64> {
        let v = self.at_all(z);
        let outputs = v.len() / self.inputs.max(1);
        DMatrix::from_row_slice(outputs, self.inputs, &v)
    }

    /// The entries (output i, input j) of `sys` for every i of `outputs`
    /// and j of `inputs` ([`Self::at_all`]).
    pub fn entries(sys: &StateSpace, outputs: &[usize], inputs: &[usize]) -> Self {
        let n = sys.order();
        let d = outputs
            .iter()
            .flat_map(|&i| inputs.iter().map(move |&j| sys.d[(i, j)]))
            .collect();
        if n == 0 {
            return Self {
                n: 0,
                h: Vec::new(),
                b: Vec::new(),
                c: Vec::new(),
                d,
                inputs: inputs.len(),
            };
        }
        let (u, h) = nalgebra::linalg::Hessenberg::new(sys.a.clone()).unpack();
        let ut = u.transpose();
        let b = inputs
            .iter()
            .flat_map(|&j| (&ut * sys.b.column(j)).iter().copied().collect::<Vec<_>>())
            .collect();
        let c = outputs
            .iter()
            .flat_map(|&i| (sys.c.row(i) * &u).iter().copied().collect::<Vec<_>>())
            .collect();
        let h = (0..n * n)
            .map(|k| {
                let (r, c) = (k / n, k % n);
                if c + 1 >= r { h[(r, c)] } else { 0.0 }
            })
            .collect();
        Self {
            n,
            h,
            b,
            c,
            d,
            inputs: inputs.len(),
        }
    }

    /// `G_ij(z)` of the one entry ([`Self::new`]); NaN when `zI - A` is
    /// singular.
    pub fn at(&self, z: C64) -> C64 {
        self.at_all(z)[0]
    }

    /// Every entry asked for at z, output-major; NaN when `zI - A` is
    /// singular.
    pub fn at_all(&self, z: C64) -> Vec<C64> {
        let n = self.n;
        let nin = self.inputs;
        if n == 0 {
            return self.d.iter().map(|v| C64::new(*v, 0.0)).collect();
        }
        let nan = || vec![C64::new(f64::NAN, f64::NAN); self.d.len()];
        // M = zI - H (upper Hessenberg), rhs X = U'B (column t at t n)
        // (below the subdiagonal M stays 0 and is never read)
        let mut m = vec![C64::new(0.0, 0.0); n * n];
        for r in 0..n {
            let from = r.saturating_sub(1);
            for (mc, hc) in m[r * n + from..(r + 1) * n]
                .iter_mut()
                .zip(&self.h[r * n + from..(r + 1) * n])
            {
                *mc = C64::new(-hc, 0.0);
            }
            m[r * n + r] += z;
        }
        let mut x: Vec<C64> = self.b.iter().map(|v| C64::new(*v, 0.0)).collect();
        for k in 0..n - 1 {
            // rows k and k+1 hold column k's nonzeros at and below the diagonal
            if m[(k + 1) * n + k].norm_sqr() > m[k * n + k].norm_sqr() {
                for c in k..n {
                    m.swap(k * n + c, (k + 1) * n + c);
                }
                for t in 0..nin {
                    x.swap(t * n + k, t * n + k + 1);
                }
            }
            let piv = m[k * n + k];
            if piv == C64::new(0.0, 0.0) {
                return nan();
            }
            let f = m[(k + 1) * n + k] / piv;
            if f != C64::new(0.0, 0.0) {
                for c in k..n {
                    let v = m[k * n + c];
                    m[(k + 1) * n + c] -= f * v;
                }
                for t in 0..nin {
                    let v = x[t * n + k];
                    x[t * n + k + 1] -= f * v;
                }
            }
        }
        for t in 0..nin {
            let x = &mut x[t * n..(t + 1) * n];
            for k in (0..n).rev() {
                let mut acc = x[k];
                for c in k + 1..n {
                    acc -= m[k * n + c] * x[c];
                }
                let piv = m[k * n + k];
                if piv == C64::new(0.0, 0.0) {
                    return nan();
                }
                x[k] = acc / piv;
            }
        }
        let mut out = Vec::with_capacity(self.d.len());
        for (o, c) in self.c.chunks_exact(n).enumerate() {
            for t in 0..nin {
                out.push(
                    x[t * n..(t + 1) * n]
                        .iter()
                        .zip(c)
                        .fold(C64::new(self.d[o * nin + t], 0.0), |acc, (xk, ck)| {
                            acc + xk * *ck
                        }),
                );
            }
        }
        out
    }
}

/// What a peak bound's frequency data depends on besides the plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct PeakKey {
    pair: Pair,
    frequencies: usize,
    lo: u64,
    hi: u64,
}

type CacheEntry = (PeakKey, Arc<PairFrequency>);

/// [`PairFrequency`] of every (pair, F, band) asked for, computed once per
/// plant and shared by every design (and thread) that uses it.
#[derive(Debug, Clone, Default)]
pub struct PeakFrequencyCache {
    entries: Arc<Mutex<Vec<CacheEntry>>>,
}

impl PeakFrequencyCache {
    /// The data of `pair` on [`peak_grid`] for (F, band), from the cache
    /// or computed (outside the lock) and kept.
    pub fn get(
        &self,
        qp: &QParameterization,
        h: f64,
        pair: Pair,
        grid: FrequencyGrid,
        band: (f64, f64),
    ) -> Arc<PairFrequency> {
        let key = PeakKey {
            pair,
            frequencies: grid.frequencies,
            lo: band.0.to_bits(),
            hi: band.1.to_bits(),
        };
        let lookup =
            |e: &Vec<CacheEntry>| e.iter().find(|(k, _)| *k == key).map(|(_, d)| d.clone());
        if let Some(d) = lookup(&self.entries.lock().expect("cache lock")) {
            return d;
        }
        let data = Arc::new(PairFrequency::new(
            qp,
            pair,
            peak_grid(h, grid.frequencies, band),
            h,
        ));
        let mut e = self.entries.lock().expect("cache lock");
        if let Some(d) = lookup(&e) {
            return d;
        }
        e.push((key, data.clone()));
        data
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::lti::TransferFunction;
    use crate::core::plant::{GeneralizedPlant, Plant, TimeDomain};
    use crate::core::qparam::{Stabilizer, StabilizerKind};

    #[test]
    fn grid_has_zero_f_points_and_the_band_ends() {
        let h = 0.05;
        let nyq = std::f64::consts::PI / h;
        let g = peak_grid(h, 1000, (0.0, nyq));
        assert_eq!(g.len(), 1001);
        assert_eq!(g[0], 0.0);
        assert!((g[1] - nyq * 1e-3).abs() < 1e-15 * nyq);
        assert!((g[1000] - nyq).abs() < 1e-12 * nyq);
        assert!(g.windows(2).all(|w| w[0] < w[1]));
        // a band: the grid points inside plus both ends
        let b = peak_grid(h, 100, (1.0, 30.0));
        assert_eq!(b[0], 1.0);
        assert_eq!(*b.last().unwrap(), 30.0);
        let inside = (0..100)
            .map(|k| nyq * 10f64.powf(-3.0 + 3.0 * k as f64 / 99.0))
            .filter(|w| (1.0..=30.0).contains(w))
            .count();
        assert_eq!(b.len(), inside + 2);
        // a single frequency
        assert_eq!(peak_grid(h, 10, (5.0, 5.0)), vec![5.0]);
    }

    /// `W + R Q` from T (2-11) equals the loop of the plant closed by the
    /// recovered controller (2-14), its own closed loop evaluated through
    /// a Hessenberg form: two routes (the mass-spring's plant has a pole
    /// at z = 1, the closed loop none).
    #[test]
    fn w_plus_r_q_equals_the_loop_of_the_recovered_controller() {
        let plant =
            Plant::mass_spring(&crate::core::plant::MassSpringParameters::thesis(), 0.05).unwrap();
        let g = GeneralizedPlant::rejection(&plant);
        let s = Stabilizer::new(&g, StabilizerKind::Dlqr).unwrap();
        let qp = QParameterization::new(&g, &s);
        let q = [0.3, -0.1, 0.2, 0.05, -0.02];
        let c = crate::core::controller::Controller::recover(&g, &s, &q);
        let omega: Vec<f64> = peak_grid(0.05, 50, (0.0, std::f64::consts::PI / 0.05));
        for output in 0..g.nz() {
            for input in 0..g.nw() {
                let pair = Pair { output, input };
                let data = PairFrequency::new(&qp, pair, omega.clone(), 0.05);
                let direct = loop_response(&g, &c.sys, pair, &omega);
                for f in 0..omega.len() {
                    let a = data.h_at(&q, f);
                    assert!(
                        (a - direct[f]).norm() < 1e-9 * a.norm().max(1.0),
                        "{pair:?} at {}: {a} vs {}",
                        omega[f],
                        direct[f]
                    );
                }
            }
        }
    }

    /// The Hessenberg route equals a dense complex solve on a random
    /// system, at points on and off the unit circle.
    #[test]
    fn hessenberg_response_equals_a_dense_solve() {
        let n = 7;
        let a = DMatrix::from_fn(n, n, |i, j| ((i * 7 + j * 3) % 11) as f64 / 11.0 - 0.4);
        let b = DMatrix::from_fn(n, 2, |i, j| (i + 2 * j) as f64 / 5.0 - 0.3);
        let c = DMatrix::from_fn(3, n, |i, j| ((i + j) % 4) as f64 - 1.5);
        let d = DMatrix::from_fn(3, 2, |i, j| (i * 2 + j) as f64);
        let sys = StateSpace::new(a.clone(), b.clone(), c.clone(), d.clone()).unwrap();
        for (i, j) in [(0, 0), (2, 1), (1, 0)] {
            let e = HessenbergResponse::new(&sys, i, j);
            for z in [
                C64::from_polar(1.0, 0.3),
                C64::new(-1.0, 0.0),
                C64::new(0.2, 1.7),
            ] {
                let mut m = a.map(|v| C64::new(-v, 0.0));
                for k in 0..n {
                    m[(k, k)] += z;
                }
                let rhs = DMatrix::from_fn(n, 1, |k, _| C64::new(b[(k, j)], 0.0));
                let x = m.lu().solve(&rhs).unwrap();
                let want = (0..n).fold(C64::new(d[(i, j)], 0.0), |acc, k| {
                    acc + x[(k, 0)] * c[(i, k)]
                });
                let got = e.at(z);
                assert!(
                    (got - want).norm() < 1e-12 * want.norm().max(1.0),
                    "{got} vs {want}"
                );
            }
        }
    }

    /// The Q-parameterization of a second-order tank (h = 1, dlqr).
    fn tank_qparam() -> QParameterization {
        let tank = TransferFunction {
            num: vec![0.030, 0.026],
            den: vec![1.0, -1.65, 0.68],
        };
        let plant =
            Plant::from_transfer_function(&tank, TimeDomain::Discrete, 1.0, "y".into()).unwrap();
        let g = GeneralizedPlant::rejection(&plant);
        let s = Stabilizer::new(&g, StabilizerKind::Dlqr).unwrap();
        QParameterization::new(&g, &s)
    }

    /// W + R Q on the unit circle equals the transform of the pair's
    /// Markov parameters (a truncated sum, for a stable T whose terms
    /// decay), two independent routes to the same H.
    #[test]
    fn pair_response_equals_the_transform_of_the_markov_parameters() {
        let qp = tank_qparam();
        let q = [0.7, -0.2, 0.05, 0.3];
        let markov = qp.t.markov(4000);
        for pair in [
            Pair {
                output: 0,
                input: 0,
            },
            Pair {
                output: 1,
                input: 1,
            },
        ] {
            let data = PairFrequency::new(&qp, pair, vec![0.0, 0.1, 1.0, 3.0], 1.0);
            for (f, &om) in data.omega.iter().enumerate() {
                let x = C64::from_polar(1.0, -om);
                // W: T11_ij; R: T12_i T21_j; with Q, H = W + R Q
                let mut w = C64::new(0.0, 0.0);
                let (mut t12, mut t21) = (C64::new(0.0, 0.0), C64::new(0.0, 0.0));
                let mut xk = C64::new(1.0, 0.0);
                for m in &markov {
                    w += xk * m[(pair.output, pair.input)];
                    t12 += xk * m[(pair.output, qp.nw)];
                    t21 += xk * m[(qp.nz, pair.input)];
                    xk *= x;
                }
                let qz = q
                    .iter()
                    .enumerate()
                    .fold(C64::new(0.0, 0.0), |a, (l, v)| a + x.powi(l as i32) * *v);
                let want = w + t12 * t21 * qz;
                let got = data.h_at(&q, f);
                assert!(
                    (got - want).norm() < 1e-9 * want.norm().max(1.0),
                    "{pair:?} at {om}: {got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn every_grid_point_at_once_is_each_point_bit_for_bit() {
        let qp = tank_qparam();
        let pair = Pair {
            output: 1,
            input: 1,
        };
        // grid sizes around the lane count: a partial last pass, none, one
        for n in [1, 7, 8, 9, 16, 61] {
            let omega: Vec<f64> = (0..n).map(|k| 3.0 * k as f64 / n as f64).collect();
            let data = PairFrequency::new(&qp, pair, omega, 1.0);
            for taps in [0, 1, 5, 33] {
                let q: Vec<f64> = (0..taps)
                    .map(|l| ((l * 37 % 11) as f64 - 5.0) / 7.0)
                    .collect();
                let all = data.h_all(&q);
                assert_eq!(all.len(), n);
                for (f, h) in all.iter().enumerate() {
                    let one = data.h_at(&q, f);
                    assert!(
                        h.re.to_bits() == one.re.to_bits() && h.im.to_bits() == one.im.to_bits(),
                        "n {n} taps {taps} f {f}: {h} vs {one}"
                    );
                }
            }
        }
    }

    /// Several entries from one elimination equal the dense complex LU's W,
    /// T12 and T21 (`w_r_entries`), and one entry alone gives the same bits.
    #[test]
    fn hessenberg_entries_equal_the_dense_solve() {
        let qp = tank_qparam();
        let pair = Pair {
            output: 1,
            input: 1,
        };
        let ev = HessenbergResponse::entries(&qp.t, &[pair.output, qp.nz], &[pair.input, qp.nw]);
        let one = HessenbergResponse::new(&qp.t, pair.output, qp.nw);
        for th in [0.0, 0.01, 0.4, 1.3, 3.0, std::f64::consts::PI] {
            let z = C64::from_polar(1.0, th);
            let g = ev.at_all(z);
            assert_eq!(g.len(), 4);
            let (w, r) = w_r_entries(&qp.t, (qp.nz, qp.nw), (1, 1), pair, z);
            let close = |a: C64, b: C64| (a - b).norm() <= 1e-12 * b.norm().max(1.0);
            assert!(close(g[0], w), "W at {th}: {} vs {w}", g[0]);
            assert!(
                close(g[1] * g[2], r[0]),
                "R at {th}: {} vs {}",
                g[1] * g[2],
                r[0]
            );
            let t12 = one.at(z);
            assert_eq!(
                (t12.re.to_bits(), t12.im.to_bits()),
                (g[1].re.to_bits(), g[1].im.to_bits())
            );
        }
    }
}
