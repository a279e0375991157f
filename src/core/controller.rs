//! Controller recovery from Q (2-14) and its independent verification by
//! time simulation of the generalized plant closed by the controller.

use nalgebra::{DMatrix, DVector};

use super::lti::{StateSpace, eigenvalues, spectral_radius};
use super::plant::GeneralizedPlant;
use super::qparam::Stabilizer;

/// The controller `u = C(z) y` (input the measured outputs including
/// their noises, output u; the plant receives d - u), order n + ny·m.
#[derive(Debug, Clone)]
pub struct Controller {
    pub sys: StateSpace,
    pub sample_time: f64,
    /// The FIR taps Q_0 .. Q_m it was built from, each nu×ny row-major
    /// (the LP's column order; one number per tap for one actuator and
    /// one measurement).
    pub q: Vec<f64>,
}

impl Controller {
    /// (2-14) with the FIR Q as a block shift register (docs/conventions.md §11:
    /// x_Q = [e(k-1) .. e(k-m)], ny states per tap, A_Q the block
    /// down-shift, B_Q = [I; 0; ..], C_Q = [Q_1 .. Q_m], D_Q = Q_0):
    ///
    /// ```text
    /// A_k = [A - Bu L - K Cy - Bu Q0 Cy,  Bu CQ ;  -BQ Cy,  AQ]
    /// B_k = [K + Bu Q0 ;  BQ]
    /// C_k = [-L - Q0 Cy,  CQ],   D_k = Q0
    /// ```
    /// States: the observer's x_hat (n), then x_Q (ny·m). `q` has
    /// nu·ny·(m + 1) entries.
    pub fn recover(p: &GeneralizedPlant, s: &Stabilizer, q: &[f64]) -> Self {
        let n = p.order();
        let (nu, ny) = (p.nu, p.ny);
        let nq = nu * ny;
        let m = q.len() / nq - 1;
        let tap = |l: usize| DMatrix::from_row_slice(nu, ny, &q[l * nq..(l + 1) * nq]);
        let q0 = tap(0);
        let nk = n + ny * m;
        let mut ak = DMatrix::zeros(nk, nk);
        let top = if nq == 1 {
            // one entry: the thesis's scalar product, bit for bit as before
            &p.a - &p.bu * &s.l - &s.k * &p.cy - &p.bu * &p.cy * q[0]
        } else {
            &p.a - &p.bu * &s.l - &s.k * &p.cy - &p.bu * &q0 * &p.cy
        };
        ak.view_mut((0, 0), (n, n)).copy_from(&top);
        for l in 0..m {
            let block = if nq == 1 {
                &p.bu * q[l + 1]
            } else {
                &p.bu * tap(l + 1)
            };
            ak.view_mut((0, n + l * ny), (n, ny)).copy_from(&block);
        }
        // -BQ Cy: only the first Q block sees e
        if m > 0 {
            ak.view_mut((n, 0), (ny, n)).copy_from(&(-&p.cy));
        }
        for i in ny..ny * m {
            ak[(n + i, n + i - ny)] = 1.0;
        }
        let mut bk = DMatrix::zeros(nk, ny);
        let kb = if nq == 1 {
            &s.k + &p.bu * q[0]
        } else {
            &s.k + &p.bu * &q0
        };
        bk.view_mut((0, 0), (n, ny)).copy_from(&kb);
        if m > 0 {
            for b in 0..ny {
                bk[(n + b, b)] = 1.0;
            }
        }
        let mut ck = DMatrix::zeros(nu, nk);
        let cl = if nq == 1 {
            -&s.l - &p.cy * q[0]
        } else {
            -&s.l - &q0 * &p.cy
        };
        ck.view_mut((0, 0), (nu, n)).copy_from(&cl);
        for l in 0..m {
            ck.view_mut((0, n + l * ny), (nu, ny))
                .copy_from(&tap(l + 1));
        }
        Self {
            sys: StateSpace::new(ak, bk, ck, q0).expect("sizes of (2-14) fit by construction"),
            sample_time: p.sample_time,
            q: q.to_vec(),
        }
    }

    pub fn order(&self) -> usize {
        self.sys.order()
    }
}

/// Closed-loop step responses by time simulation of the interconnection
/// `y = Cy x + Dyw w`, `u = Ck xc + Dk y`, `x+ = A x + Bw w + Bu u`,
/// `xc+ = Ak xc + Bk y`, `z = Cz x + Dzw w + Dzu u`, from zero state, for a
/// unit step in each exogenous input. Returns `[input][sample] -> z` (nz).
pub fn simulate_steps(
    p: &GeneralizedPlant,
    c: &Controller,
    samples: usize,
) -> Vec<Vec<DVector<f64>>> {
    let n = p.order();
    let k = &c.sys;
    let nw = p.nw();
    (0..nw)
        .map(|j| {
            let mut w = DVector::zeros(nw);
            w[j] = 1.0;
            let mut x = DVector::zeros(n);
            let mut xc = DVector::zeros(k.order());
            let mut out = Vec::with_capacity(samples);
            for _ in 0..samples {
                let y = &p.cy * &x + &p.dyw * &w;
                let u = &k.c * &xc + &k.d * &y;
                let z = &p.cz * &x + &p.dzw * &w + &p.dzu * &u;
                let x_next = &p.a * &x + &p.bw * &w + &p.bu * &u;
                xc = &k.a * &xc + &k.b * &y;
                x = x_next;
                out.push(z);
            }
            out
        })
        .collect()
}

/// The closed-loop state matrix of plant and controller, states [x; xc]:
/// `[[A + Bu Dk Cy, Bu Ck], [Bk Cy, Ak]]`.
pub fn closed_loop_matrix(p: &GeneralizedPlant, c: &Controller) -> DMatrix<f64> {
    let n = p.order();
    let k = &c.sys;
    let nk = k.order();
    let mut a = DMatrix::zeros(n + nk, n + nk);
    a.view_mut((0, 0), (n, n))
        .copy_from(&(&p.a + &p.bu * &k.d * &p.cy));
    a.view_mut((0, n), (n, nk)).copy_from(&(&p.bu * &k.c));
    a.view_mut((n, 0), (nk, n)).copy_from(&(&k.b * &p.cy));
    a.view_mut((n, n), (nk, nk)).copy_from(&k.a);
    a
}

/// Closed-loop poles through the block-triangular structure.
///
/// In the coordinates `(e = x - x_hat, x_Q, x)` the closed-loop matrix is
/// block lower triangular with diagonal blocks `A - K Cy`, `A_Q`
/// (nilpotent: ny·m poles exactly at 0) and `A - Bu L`. Computing the
/// eigenvalues of the full matrix would smear the m-fold pole at 0 into a
/// circle of radius ~eps^(1/m); the blocks give them exactly.
#[derive(Debug, Clone, PartialEq)]
pub struct ClosedLoopPoles {
    /// Largest pole modulus.
    pub max_modulus: f64,
    /// `max |off-triangular block entry| / max(1, ||A_cl||)`: ~1e-16 when
    /// the controller has the structure of (2-14).
    pub structure_residual: f64,
    /// Whether the x_Q block is the exact (block) shift (nilpotent).
    pub q_block_nilpotent: bool,
}

pub fn closed_loop_poles(p: &GeneralizedPlant, c: &Controller) -> ClosedLoopPoles {
    let n = p.order();
    let nk = c.order();
    let m = nk - n;
    let acl = closed_loop_matrix(p, c);
    // ξ = S [x; x_hat; x_Q] with S = [[I, -I, 0], [0, 0, I], [I, 0, 0]]
    let dim = n + nk;
    let mut s = DMatrix::<f64>::zeros(dim, dim);
    let mut s_inv = DMatrix::<f64>::zeros(dim, dim);
    for i in 0..n {
        s[(i, i)] = 1.0;
        s[(i, n + i)] = -1.0;
        s[(n + m + i, i)] = 1.0;
        // x = ξ3, x_hat = ξ3 - ξ1, x_Q = ξ2
        s_inv[(i, n + m + i)] = 1.0;
        s_inv[(n + i, n + m + i)] = 1.0;
        s_inv[(n + i, i)] = -1.0;
    }
    for i in 0..m {
        s[(n + i, 2 * n + i)] = 1.0;
        s_inv[(2 * n + i, n + i)] = 1.0;
    }
    let t = &s * &acl * &s_inv;
    let scale = acl.norm().max(1.0);
    // above the block diagonal of blocks (n, m, n) must vanish
    let bounds = [0, n, n + m, dim];
    let mut off: f64 = 0.0;
    for bi in 0..3 {
        for bj in bi + 1..3 {
            for i in bounds[bi]..bounds[bi + 1] {
                for j in bounds[bj]..bounds[bj + 1] {
                    off = off.max(t[(i, j)].abs());
                }
            }
        }
    }
    let aq = t.view((n, n), (m, m)).into_owned();
    let nilpotent =
        (0..m).all(|i| (0..m).all(|j| aq[(i, j)] == if i == j + p.ny { 1.0 } else { 0.0 }));
    let structure_residual = off / scale;
    let max_modulus = if structure_residual < 1e-9 {
        let e = spectral_radius(&t.view((0, 0), (n, n)).into_owned());
        let x = spectral_radius(&t.view((n + m, n + m), (n, n)).into_owned());
        let q = if nilpotent { 0.0 } else { spectral_radius(&aq) };
        e.max(x).max(q)
    } else {
        eigenvalues(&acl)
            .iter()
            .map(|l| l.norm())
            .fold(0.0, f64::max)
    };
    ClosedLoopPoles {
        max_modulus,
        structure_residual,
        q_block_nilpotent: nilpotent,
    }
}

/// The closed loop w -> z of plant and controller as a state space,
/// states [x; xc]: `A_cl` from [`closed_loop_matrix`],
/// `B_cl = [Bw + Bu Dk Dyw; Bk Dyw]`, `C_cl = [Cz + Dzu Dk Cy, Dzu Ck]`,
/// `D_cl = Dzw + Dzu Dk Dyw`.
pub fn closed_loop_system(p: &GeneralizedPlant, c: &Controller) -> StateSpace {
    let n = p.order();
    let k = &c.sys;
    let nk = k.order();
    let nw = p.nw();
    let mut bcl = DMatrix::zeros(n + nk, nw);
    bcl.view_mut((0, 0), (n, nw))
        .copy_from(&(&p.bw + &p.bu * &k.d * &p.dyw));
    bcl.view_mut((n, 0), (nk, nw)).copy_from(&(&k.b * &p.dyw));
    let mut ccl = DMatrix::zeros(p.nz(), n + nk);
    ccl.view_mut((0, 0), (p.nz(), n))
        .copy_from(&(&p.cz + &p.dzu * &k.d * &p.cy));
    ccl.view_mut((0, n), (p.nz(), nk))
        .copy_from(&(&p.dzu * &k.c));
    let dcl = &p.dzw + &p.dzu * &k.d * &p.dyw;
    StateSpace::new(closed_loop_matrix(p, c), bcl, ccl, dcl)
        .expect("closed-loop sizes fit by construction")
}

/// DC gains of the closed loop w -> z, `C_cl (I - A_cl)^-1 B_cl + D_cl`,
/// independent of the LP's `W(1) + R(1) Q(1)`. None when the loop has a
/// pole at 1.
pub fn closed_loop_dc(p: &GeneralizedPlant, c: &Controller) -> Option<DMatrix<f64>> {
    closed_loop_system(p, c).dc_gain().ok()
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;
    use crate::core::lp::SteadyState;
    use crate::core::plant::{MassSpringParameters, Plant};
    use crate::core::qparam::{MarkovData, QParameterization, StabilizerKind};
    use proptest::prelude::*;

    fn mass_spring() -> GeneralizedPlant {
        GeneralizedPlant::rejection(
            &Plant::mass_spring(&MassSpringParameters::thesis(), 0.05).unwrap(),
        )
    }

    proptest! {
        #![proptest_config(crate::testing::seeded(24))]
        /// For random FIR Q: T11 + T12 Q T21 (from the Markov data) equals
        /// the closed loop of the recovered controller, by time
        /// simulation, to 1e-8.
        #[test]
        fn q_parameterization_matches_simulation(q in proptest::collection::vec(-1.0f64..1.0, 1..12)) {
            let _ = SteadyState::Horizon;
            let g = mass_spring();
            let s = Stabilizer::new(&g, StabilizerKind::Dlqr).unwrap();
            let len = 40;
            let md = MarkovData::new(&QParameterization::new(&g, &s), len).unwrap();
            let c = Controller::recover(&g, &s, &q);
            prop_assert_eq!(c.order(), 4 + q.len() - 1);
            let sim = simulate_steps(&g, &c, len);
            for i in 0..g.nz() {
                for j in 0..g.nw() {
                    let pm = md.pair(i, j);
                    for k in 0..len {
                        let pred = pm.step_response(&q, k);
                        let err = (sim[j][k][i] - pred).abs();
                        prop_assert!(err < 1e-8 * (1.0 + pred.abs()), "pair ({i},{j}) k {k}: {err}");
                    }
                }
            }
            let poles = closed_loop_poles(&g, &c);
            prop_assert!(poles.structure_residual < 1e-12);
            prop_assert!(poles.q_block_nilpotent);
            prop_assert!(poles.max_modulus < 1.0);
        }
    }
}
