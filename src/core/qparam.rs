//! The Q-parameterization: stabilizer (L, K), the closed-loop matrices
//! T11, T12, T21 of (2-11), and the step-response data of R = T12 T21 and
//! W = T11 per (output, input) pair that every LP row is built from.

use nalgebra::{Complex, DMatrix};

use super::CoreError;
use super::lti::{StateSpace, convolve, cumulative, is_schur, spectral_radius};
use super::plant::GeneralizedPlant;
use super::riccati::{ackermann, dlqr};

/// How the stabilizing state feedback L and observer gain K are chosen.
#[derive(Debug, Clone, PartialEq)]
pub enum StabilizerKind {
    /// `L = dlqr(A, Bu, I_n, I_nu)`, `K = dlqr(A', Cy', I_n, I_ny)'` (the
    /// default).
    Dlqr,
    /// `L = K = 0`: only for Schur-stable A (the thesis `senslp` path).
    None,
    /// Pole placement by Ackermann's formula: eig(A - Bu L) = `state`,
    /// eig(A - K Cy) = `observer` (n poles each, complex in conjugate pairs);
    /// one actuator and one measurement only.
    Place {
        state: Vec<Complex<f64>>,
        observer: Vec<Complex<f64>>,
    },
}

impl StabilizerKind {
    /// Short name for reports: `dlqr`, `none` or `place`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Dlqr => "dlqr",
            Self::None => "none",
            Self::Place { .. } => "place",
        }
    }
}

/// A stabilizer: L (nu×n) with A - Bu L Schur and K (n×ny) with A - K Cy
/// Schur.
#[derive(Debug, Clone, PartialEq)]
pub struct Stabilizer {
    pub kind: StabilizerKind,
    pub l: DMatrix<f64>,
    pub k: DMatrix<f64>,
}

impl Stabilizer {
    /// Computes L and K for `plant` and checks that both loops are Schur.
    ///
    /// Errors: (A, Bu) not stabilizable, (A, Cy) not detectable, `none` on
    /// a plant that is not Schur stable, a wrong number of poles, or poles
    /// outside the unit circle.
    pub fn new(plant: &GeneralizedPlant, kind: StabilizerKind) -> Result<Self, CoreError> {
        let n = plant.order();
        let a = &plant.a;
        let (l, k) = match &kind {
            StabilizerKind::Dlqr => {
                let q = DMatrix::identity(n, n);
                let r = DMatrix::identity(plant.nu, plant.nu);
                let r_obs = DMatrix::identity(plant.ny, plant.ny);
                let l = dlqr(a, &plant.bu, &q, &r).map_err(|e| match e {
                    CoreError::NotStabilizable(m) => CoreError::NotStabilizable(format!(
                        "(A, B) is not stabilizable: {}",
                        m.replace(
                            "is not reached by the second matrix (PBH test)",
                            "cannot be moved by the input"
                        )
                    )),
                    e => e,
                })?;
                let kt =
                    dlqr(&a.transpose(), &plant.cy.transpose(), &q, &r_obs).map_err(
                        |e| match e {
                            CoreError::NotStabilizable(m) => CoreError::NotStabilizable(format!(
                                "(A, C) is not detectable from the measured output: {}",
                                m.replace(
                                    "is not reached by the second matrix (PBH test)",
                                    "is not seen by the measured output"
                                )
                            )),
                            e => e,
                        },
                    )?;
                (l, kt.transpose())
            }
            StabilizerKind::None => {
                if !is_schur(a) {
                    return Err(CoreError::Spec(format!(
                        "stabilizer `none` needs a Schur-stable plant, but the spectral radius of A is {:.6}",
                        spectral_radius(a)
                    )));
                }
                (DMatrix::zeros(plant.nu, n), DMatrix::zeros(n, plant.ny))
            }
            StabilizerKind::Place { state, observer } => {
                if !plant.is_siso() {
                    return Err(CoreError::Spec(format!(
                        "pole placement is for one actuator and one measured output; this plant has {} and {}: use dlqr",
                        plant.nu, plant.ny
                    )));
                }
                for p in state.iter().chain(observer) {
                    if p.norm() >= 1.0 {
                        return Err(CoreError::Spec(format!(
                            "pole {}{:+}i lies outside the unit circle",
                            p.re, p.im
                        )));
                    }
                }
                let l = ackermann(a, &plant.bu, state).map_err(|e| match e {
                    CoreError::NotStabilizable(_) => {
                        CoreError::NotStabilizable("(A, B) is not controllable".into())
                    }
                    e => e,
                })?;
                let kt = ackermann(&a.transpose(), &plant.cy.transpose(), observer).map_err(
                    |e| match e {
                        CoreError::NotStabilizable(_) => CoreError::NotStabilizable(
                            "(A, C) is not observable from the measured output".into(),
                        ),
                        e => e,
                    },
                )?;
                (l, kt.transpose())
            }
        };
        let s = Self { kind, l, k };
        if !is_schur(&s.state_loop(plant)) || !is_schur(&s.observer_loop(plant)) {
            return Err(CoreError::Numerical(
                "the stabilizer does not stabilize the plant (A - Bu L or A - K Cy not Schur)"
                    .into(),
            ));
        }
        Ok(s)
    }

    /// `A - Bu L`.
    pub fn state_loop(&self, p: &GeneralizedPlant) -> DMatrix<f64> {
        &p.a - &p.bu * &self.l
    }

    /// `A - K Cy`.
    pub fn observer_loop(&self, p: &GeneralizedPlant) -> DMatrix<f64> {
        &p.a - &self.k * &p.cy
    }
}

/// The realization (2-11) of `[[T11, T12], [T21, 0]]`, with states
/// `[x; x - x_hat]` (2n), inputs `[w; r]` (nw + nu), outputs `[z; e]`
/// (nz + ny):
///
/// ```text
/// A_T = [A - Bu L, Bu L; 0, A - K Cy]
/// B_T = [Bw, Bu; Bw - K Dyw, 0]      (the thesis prints Bu - K Dyw: a typo)
/// C_T = [Cz - Dzu L, Dzu L; 0, Cy]
/// D_T = [Dzw, Dzu; Dyw, 0]
/// ```
#[derive(Debug, Clone)]
pub struct QParameterization {
    pub t: StateSpace,
    /// Performance outputs nz (T's outputs are z, then e).
    pub nz: usize,
    /// Exogenous inputs nw (T's inputs are w, then r).
    pub nw: usize,
    /// Actuators nu (Q's outputs, T12's columns).
    pub nu: usize,
    /// Measurements ny (Q's inputs, T21's rows).
    pub ny: usize,
}

impl QParameterization {
    pub fn new(p: &GeneralizedPlant, s: &Stabilizer) -> Self {
        let n = p.order();
        let nz = p.nz();
        let (nw, nu, ny) = (p.nw(), p.nu, p.ny);
        let mut at = DMatrix::zeros(2 * n, 2 * n);
        at.view_mut((0, 0), (n, n)).copy_from(&s.state_loop(p));
        at.view_mut((0, n), (n, n)).copy_from(&(&p.bu * &s.l));
        at.view_mut((n, n), (n, n)).copy_from(&s.observer_loop(p));
        let mut bt = DMatrix::zeros(2 * n, nw + nu);
        bt.view_mut((0, 0), (n, nw)).copy_from(&p.bw);
        bt.view_mut((0, nw), (n, nu)).copy_from(&p.bu);
        bt.view_mut((n, 0), (n, nw))
            .copy_from(&(&p.bw - &s.k * &p.dyw));
        let mut ct = DMatrix::zeros(nz + ny, 2 * n);
        ct.view_mut((0, 0), (nz, n))
            .copy_from(&(&p.cz - &p.dzu * &s.l));
        ct.view_mut((0, n), (nz, n)).copy_from(&(&p.dzu * &s.l));
        ct.view_mut((nz, n), (ny, n)).copy_from(&p.cy);
        let mut dt = DMatrix::zeros(nz + ny, nw + nu);
        dt.view_mut((0, 0), (nz, nw)).copy_from(&p.dzw);
        dt.view_mut((0, nw), (nz, nu)).copy_from(&p.dzu);
        dt.view_mut((nz, 0), (ny, nw)).copy_from(&p.dyw);
        let t = StateSpace::new(at, bt, ct, dt).expect("sizes of (2-11) fit by construction");
        Self { t, nz, nw, nu, ny }
    }
}

/// Step-response data of one (output i, input j) pair:
/// `H_ij = W_ij + Σ_{a,b} R_ij^ab Q[a,b]` with `R_ij^ab = T12[i,a] T21[b,j]`
/// and `W_ij = T11_ij` (docs/conventions.md §3, §11). The entries (a, b) of a Q tap
/// are indexed `e = a·ny + b` (row-major, the LP's column order); one
/// actuator and one measurement have the single entry e = 0.
#[derive(Debug, Clone, PartialEq)]
pub struct PairMarkov {
    /// `step_r[e][k] = sum_{t<=k} r^e_t`, k = 0..len, per entry e of Q.
    pub step_r: Vec<Vec<f64>>,
    /// `stepW(k) = sum_{t<=k} w_t`, k = 0..len.
    pub step_w: Vec<f64>,
    /// `R_ij^e(1)`: the DC gains of R, per entry e.
    pub r_dc: Vec<f64>,
    /// `W_ij(1)`: the DC gain of W.
    pub w_dc: f64,
}

impl PairMarkov {
    /// Entries per Q tap (nu·ny).
    pub fn q_entries(&self) -> usize {
        self.step_r.len()
    }

    /// The closed loop's step response at sample k for the FIR taps q
    /// (2-11, T11 + T12 Q T21; q row-major per tap, taps in order, as the
    /// LP's columns): `stepW(k) + Σ_{l <= min(k, m)} Σ_e
    /// stepR^e(k - l) q[l·nq + e]`, what the LP row at sample k
    /// constrains. k < len.
    pub fn step_response(&self, q: &[f64], k: usize) -> f64 {
        let nq = self.q_entries();
        let taps = q.len() / nq;
        (0..=k.min(taps.saturating_sub(1)))
            .take(taps)
            .flat_map(|l| (0..nq).map(move |e| (l, e)))
            .map(|(l, e)| self.step_r[e][k - l] * q[l * nq + e])
            .sum::<f64>()
            + self.step_w[k]
    }

    /// The closed loop's final value for the FIR taps q:
    /// `W(1) + Σ_e R^e(1) Q_e(1)`.
    pub fn final_value(&self, q: &[f64]) -> f64 {
        let nq = self.q_entries();
        self.w_dc
            + (0..nq)
                .map(|e| self.r_dc[e] * q.iter().skip(e).step_by(nq).sum::<f64>())
                .sum::<f64>()
    }
}

/// Markov data of every pair up to a number of samples: built once per
/// (plant, stabilizer, length) and shared read-only by any number of LPs.
#[derive(Debug, Clone)]
pub struct MarkovData {
    /// Samples 0..len are available.
    pub len: usize,
    pub nz: usize,
    /// Exogenous inputs nw.
    pub nw: usize,
    /// Indexed `i * nw + j`.
    pub pairs: Vec<PairMarkov>,
}

impl MarkovData {
    /// Markov parameters of T11, T12, T21 from the realization (2-11),
    /// `R_ij^ab` by convolution of T12\[i,a\] with T21\[b,j\] (series
    /// connection), DC values from `T(1) = C_T (I - A_T)^-1 B_T + D_T`
    /// (A_T is Schur, so I - A_T is invertible).
    pub fn new(qp: &QParameterization, len: usize) -> Result<Self, CoreError> {
        let (nz, nw, nu, ny) = (qp.nz, qp.nw, qp.nu, qp.ny);
        let h = qp.t.markov(len);
        let dc = qp.t.dc_gain()?;
        let mut pairs = Vec::with_capacity(nz * nw);
        for i in 0..nz {
            let t12: Vec<Vec<f64>> = (0..nu)
                .map(|a| h.iter().map(|m| m[(i, nw + a)]).collect())
                .collect();
            for j in 0..nw {
                let t21: Vec<Vec<f64>> = (0..ny)
                    .map(|b| h.iter().map(|m| m[(nz + b, j)]).collect())
                    .collect();
                let w: Vec<f64> = h.iter().map(|m| m[(i, j)]).collect();
                let mut step_r = Vec::with_capacity(nu * ny);
                let mut r_dc = Vec::with_capacity(nu * ny);
                for a in 0..nu {
                    for b in 0..ny {
                        step_r.push(cumulative(&convolve(&t12[a], &t21[b], len)));
                        r_dc.push(dc[(i, nw + a)] * dc[(nz + b, j)]);
                    }
                }
                pairs.push(PairMarkov {
                    step_r,
                    step_w: cumulative(&w),
                    r_dc,
                    w_dc: dc[(i, j)],
                });
            }
        }
        Ok(Self { len, nz, nw, pairs })
    }

    pub fn pair(&self, output: usize, input: usize) -> &PairMarkov {
        &self.pairs[output * self.nw + input]
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;
    use crate::core::lti::TransferFunction;
    use crate::core::plant::{Plant, TimeDomain};

    fn tank() -> GeneralizedPlant {
        crate::core::plant::thesis_tank()
    }

    /// With L = K = 0 on a stable plant, (2-9) holds: u = Q P d + Q n, so
    /// R_{u,d} = P (T12_u = 1, T21_d = P) and W_{u,d} = 0, and the pair
    /// (y, n) has W = 1 and R = -P.
    #[test]
    fn none_stabilizer_reproduces_2_9() {
        let g = tank();
        let s = Stabilizer::new(&g, StabilizerKind::None).unwrap();
        let md = MarkovData::new(&QParameterization::new(&g, &s), 30).unwrap();
        let p = TransferFunction {
            num: vec![0.030, 0.026],
            den: vec![1.0, -1.65, 0.68],
        }
        .to_state_space()
        .unwrap();
        let sp: Vec<f64> = p.step(30).iter().map(|m| m[(0, 0)]).collect();
        let ud = md.pair(0, 0);
        let yn = md.pair(1, 1);
        for k in 0..30 {
            assert!((ud.step_r[0][k] - sp[k]).abs() < 1e-12);
            assert_eq!(ud.step_w[k], 0.0);
            assert!((yn.step_r[0][k] + sp[k]).abs() < 1e-12);
            assert!((yn.step_w[k] - 1.0).abs() < 1e-15);
        }
        assert!((ud.r_dc[0] - 0.056 / 0.03).abs() < 1e-12);
    }

    #[test]
    fn none_refused_on_unstable_plant() {
        let tf = TransferFunction {
            num: vec![1.0],
            den: vec![1.0, -1.2],
        };
        let g = GeneralizedPlant::rejection(
            &Plant::from_transfer_function(&tf, TimeDomain::Discrete, 1.0, "y".into()).unwrap(),
        );
        assert!(Stabilizer::new(&g, StabilizerKind::None).is_err());
        assert!(Stabilizer::new(&g, StabilizerKind::Dlqr).is_ok());
    }

    /// The DC values agree with the step responses of a stable system at a
    /// long horizon.
    #[test]
    fn dc_values_match_long_step() {
        let g = tank();
        let s = Stabilizer::new(&g, StabilizerKind::Dlqr).unwrap();
        let md = MarkovData::new(&QParameterization::new(&g, &s), 400).unwrap();
        for p in &md.pairs {
            assert!((p.step_r[0][399] - p.r_dc[0]).abs() < 1e-9 * (1.0 + p.r_dc[0].abs()));
            assert!((p.step_w[399] - p.w_dc).abs() < 1e-9 * (1.0 + p.w_dc.abs()));
        }
    }

    #[test]
    fn undetectable_plant_is_a_clear_error() {
        use crate::core::lti::StateSpace;
        // the unstable mode 1.5 does not reach the measured output
        let sys = StateSpace::new(
            DMatrix::from_row_slice(2, 2, &[1.5, 0.0, 0.0, 0.5]),
            DMatrix::from_row_slice(2, 1, &[1.0, 1.0]),
            DMatrix::from_row_slice(1, 2, &[0.0, 1.0]),
            DMatrix::zeros(1, 1),
        )
        .unwrap();
        let p = Plant::from_state_space(sys, TimeDomain::Discrete, 1.0, vec!["y".into()], vec![0])
            .unwrap();
        let g = GeneralizedPlant::rejection(&p);
        let e = Stabilizer::new(&g, StabilizerKind::Dlqr).unwrap_err();
        assert!(e.to_string().contains("not detectable"), "{e}");
        assert!(
            e.to_string().contains("not seen by the measured output"),
            "{e}"
        );
        assert!(!e.to_string().contains("input"), "{e}");
    }

    /// A continuous transfer function b/(s + a) discretized by ZOH is
    /// b (1 - e^{-ah}) / a / (z - e^{-ah}): its step response at sample k is
    /// b/a (1 - e^{-a h k}).
    #[test]
    fn continuous_transfer_function_zoh_step() {
        let (a, b, h) = (0.7, 2.0, 0.5);
        let tf = TransferFunction {
            num: vec![b],
            den: vec![1.0, a],
        };
        let p = Plant::from_transfer_function(&tf, TimeDomain::Continuous, h, "y".into()).unwrap();
        let st = p.sys.step(10);
        for (k, s) in st.iter().enumerate() {
            let want = b / a * (1.0 - (-a * h * k as f64).exp());
            assert!((s[(0, 0)] - want).abs() < 1e-14, "k {k}");
        }
    }
}
