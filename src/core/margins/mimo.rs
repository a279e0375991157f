//! Robustness margins of a loop with several actuators or measurements
//! (docs/conventions.md §11): `ms = max_ω σ_max(S_o)` and `mt = max_ω σ_max(T_o)`,
//! S_o the ny×ny output sensitivity (from the noises n1..n_ny to the
//! measured entries of z) and `T_o = I - S_o`. Loop-at-a-time gain and
//! phase margins are not defined here (left empty).
//!
//! Two sources of S_o, as for one loop ([`super::margins`]):
//! - a design's shared data, `S_o = W_o + T12_o Q T21_o` (2-10 restricted
//!   to those rows and columns: T12_o the measured rows of T12, T21_o
//!   T21's columns of the noises), W_o, T12_o, T21_o evaluated exactly
//!   from the T realization (2-11) on the margin grid once per plant
//!   ([`OutputSensitivity`]);
//! - any plant and controller: `S_o = (I + P C)^-1`, P = Cy (zI - A)^-1
//!   (-Bu) ([`output_margins_of_loop`]).
//!
//! Method: σ_max on [`margin_grid`], then Brent's method around the
//! largest grid values, as for one loop.

use nalgebra::{Complex, DMatrix};

use super::peak::{Margins, margin_grid, peak};
use crate::core::frequency::HessenbergResponse;
use crate::core::lti::StateSpace;
use crate::core::plant::GeneralizedPlant;
use crate::core::qparam::QParameterization;

type C64 = Complex<f64>;
type CMat = DMatrix<C64>;

/// The largest singular value of a complex matrix (NaN when it has
/// non-finite entries).
pub fn sigma_max(m: &CMat) -> f64 {
    if !m.iter().all(|v| v.re.is_finite() && v.im.is_finite()) {
        return f64::NAN;
    }
    m.singular_values().iter().copied().fold(0.0, f64::max)
}

/// The rows of z where the noises enter: row of the k-th measured output
/// for n_k (the 1 of `Dzw` in column nu + k).
pub fn measured_rows(plant: &GeneralizedPlant) -> Vec<usize> {
    (0..plant.ny)
        .map(|k| {
            (0..plant.nz())
                .find(|&i| plant.dzw[(i, plant.nu + k)] == 1.0)
                .expect("the rejection configuration has a row for every noise")
        })
        .collect()
}

/// `(W_o, T12_o, T21_o)` at one point of the unit circle.
#[derive(Debug, Clone)]
struct Parts {
    w: CMat,
    t12: CMat,
    t21: CMat,
}

/// S_o's parts on [`margin_grid`] for a design's FIR Q.
#[derive(Debug, Clone)]
pub struct OutputSensitivity {
    pub omega: Vec<f64>,
    parts: Vec<Parts>,
    t: StateSpace,
    rows: Vec<usize>,
    nz: usize,
    nw: usize,
    nu: usize,
    ny: usize,
    sample_time: f64,
}

impl OutputSensitivity {
    pub fn new(plant: &GeneralizedPlant, qp: &QParameterization) -> Self {
        let h = plant.sample_time;
        let mut s = Self {
            omega: margin_grid(h),
            parts: Vec::new(),
            t: qp.t.clone(),
            rows: measured_rows(plant),
            nz: qp.nz,
            nw: qp.nw,
            nu: qp.nu,
            ny: qp.ny,
            sample_time: h,
        };
        s.parts = s.omega.iter().map(|&om| s.parts_at(om)).collect();
        s
    }

    /// W_o, T12_o, T21_o at ω from one complex LU of `zI - A_T` with the
    /// columns of B_T of the noises and of r.
    fn parts_at(&self, omega: f64) -> Parts {
        let t = &self.t;
        let n = t.order();
        let (nu, ny, nw, nz) = (self.nu, self.ny, self.nw, self.nz);
        let z = C64::from_polar(1.0, omega * self.sample_time);
        let c = |v: f64| C64::new(v, 0.0);
        // columns: the noises nu..nu+ny, then r (nw..nw+nu)
        let col = |k: usize| if k < ny { nu + k } else { nw + k - ny };
        let x = if n == 0 {
            CMat::zeros(0, ny + nu)
        } else {
            let mut m = t.a.map(|v| c(-v));
            for k in 0..n {
                m[(k, k)] += z;
            }
            let rhs = CMat::from_fn(n, ny + nu, |i, k| c(t.b[(i, col(k))]));
            match m.lu().solve(&rhs) {
                Some(x) => x,
                None => {
                    let nan = C64::new(f64::NAN, f64::NAN);
                    return Parts {
                        w: CMat::from_element(ny, ny, nan),
                        t12: CMat::from_element(ny, nu, nan),
                        t21: CMat::from_element(ny, ny, nan),
                    };
                }
            }
        };
        let entry = |row: usize, k: usize| -> C64 {
            (0..n).fold(c(t.d[(row, col(k))]), |acc, i| {
                acc + x[(i, k)] * t.c[(row, i)]
            })
        };
        Parts {
            w: CMat::from_fn(ny, ny, |r, l| entry(self.rows[r], l)),
            t12: CMat::from_fn(ny, nu, |r, a| entry(self.rows[r], ny + a)),
            t21: CMat::from_fn(ny, ny, |b, l| entry(nz + b, l)),
        }
    }

    /// `Q(e^{jωh}) = Σ_l Q_l e^{-jωhl}` (nu×ny; q row-major per tap).
    fn q_at(&self, q: &[f64], omega: f64) -> CMat {
        let x = C64::from_polar(1.0, -omega * self.sample_time);
        let nq = self.nu * self.ny;
        let mut acc = CMat::zeros(self.nu, self.ny);
        // Horner in place, entry by entry (no matrix per tap)
        for tap in q.chunks(nq).rev() {
            for a in 0..self.nu {
                for b in 0..self.ny {
                    acc[(a, b)] = acc[(a, b)] * x + tap[a * self.ny + b];
                }
            }
        }
        acc
    }

    fn s_of(&self, p: &Parts, q: &[f64], omega: f64) -> CMat {
        &p.w + &p.t12 * self.q_at(q, omega) * &p.t21
    }

    /// S_o of the design with FIR taps q at any frequency (rad/s).
    pub fn s_at(&self, q: &[f64], omega: f64) -> CMat {
        self.s_of(&self.parts_at(omega), q, omega)
    }

    /// `(σ_max(S_o), σ_max(I - S_o))` at any frequency.
    pub fn norms_at(&self, q: &[f64], omega: f64) -> (f64, f64) {
        norms(&self.s_at(q, omega))
    }

    /// ms and mt of the design with FIR taps q (gm, pm empty).
    pub fn margins(&self, q: &[f64]) -> Margins {
        let (s, t): (Vec<f64>, Vec<f64>) = self
            .parts
            .iter()
            .zip(&self.omega)
            .map(|(p, &om)| norms(&self.s_of(p, q, om)))
            .unzip();
        margins_of(&self.omega, &s, &t, &|om| self.norms_at(q, om))
    }
}

fn norms(s: &CMat) -> (f64, f64) {
    let eye = CMat::identity(s.nrows(), s.ncols());
    (sigma_max(s), sigma_max(&(eye - s)))
}

fn margins_of(omega: &[f64], s: &[f64], t: &[f64], at: &dyn Fn(f64) -> (f64, f64)) -> Margins {
    let (ms_omega, ms) = peak(omega, s, &|w| at(w).0);
    let (mt_omega, mt) = peak(omega, t, &|w| at(w).1);
    Margins {
        ms,
        ms_omega,
        mt,
        mt_omega,
        gm: None,
        gm_omega: None,
        pm: None,
        pm_omega: None,
        loop_at_a_time: false,
    }
}

/// `S_o = (I + P C)^-1` of the plant's measured path P = Cy (zI - A)^-1
/// (-Bu) (ny×nu) and a controller C (nu×ny: input the measurements, output
/// u) at ω.
/// Both in Hessenberg form ([`HessenbergResponse::all`]: O(n^2) per
/// frequency).
fn loop_sensitivity(
    p: &HessenbergResponse,
    controller: &HessenbergResponse,
    omega: f64,
    h: f64,
) -> CMat {
    let z = C64::from_polar(1.0, omega * h);
    let l = p.matrix_at(z) * controller.matrix_at(z);
    let ny = l.nrows();
    (CMat::identity(ny, ny) + l)
        .try_inverse()
        .unwrap_or_else(|| CMat::from_element(ny, ny, C64::new(f64::NAN, f64::NAN)))
}

/// ms and mt of the loop of any controller with the plant, from
/// `S_o = (I + P C)^-1` on [`margin_grid`] (independent of T and Q).
pub fn output_margins_of_loop(plant: &GeneralizedPlant, controller: &StateSpace) -> Margins {
    let h = plant.sample_time;
    let omega = margin_grid(h);
    let p = StateSpace::new(
        plant.a.clone(),
        -&plant.bu,
        plant.cy.clone(),
        DMatrix::zeros(plant.ny, plant.nu),
    )
    .expect("plant sizes");
    let (p, c) = (
        HessenbergResponse::all(&p),
        HessenbergResponse::all(controller),
    );
    let at = |om: f64| norms(&loop_sensitivity(&p, &c, om, h));
    let (s, t): (Vec<f64>, Vec<f64>) = omega.iter().map(|&om| at(om)).unzip();
    margins_of(&omega, &s, &t, &at)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::controller::Controller;
    use crate::core::plant::{Plant, QuadrupleTankParameters};
    use crate::core::qparam::{Stabilizer, StabilizerKind};

    /// σ_max of a diagonal matrix is its largest modulus; of a rank-one
    /// matrix u v' the product of the norms.
    #[test]
    fn sigma_max_by_hand() {
        let m = CMat::from_row_slice(
            2,
            2,
            &[
                C64::new(0.0, 3.0),
                C64::new(0.0, 0.0),
                C64::new(0.0, 0.0),
                C64::new(-2.0, 0.0),
            ],
        );
        assert!((sigma_max(&m) - 3.0).abs() < 1e-14);
        let r = CMat::from_row_slice(
            2,
            2,
            &[
                C64::new(1.0, 0.0),
                C64::new(2.0, 0.0),
                C64::new(2.0, 0.0),
                C64::new(4.0, 0.0),
            ],
        );
        assert!((sigma_max(&r) - 5.0).abs() < 1e-13);
    }

    /// For a random FIR Q on the quadruple tank, S_o from W_o + T12_o Q
    /// T21_o equals (I + P C)^-1 of the recovered controller at every
    /// grid frequency, and the two margin routes agree.
    #[test]
    fn output_sensitivity_two_ways() {
        let g = GeneralizedPlant::rejection(
            &Plant::quadruple_tank(&QuadrupleTankParameters::non_minimum_phase(), 5.0).unwrap(),
        );
        let s = Stabilizer::new(&g, StabilizerKind::Dlqr).unwrap();
        let qp = QParameterization::new(&g, &s);
        let data = OutputSensitivity::new(&g, &qp);
        let q: Vec<f64> = (0..4 * 6)
            .map(|i| ((i * 37 % 11) as f64 - 5.0) / 7.0)
            .collect();
        let c = Controller::recover(&g, &s, &q);
        let p = StateSpace::new(g.a.clone(), -&g.bu, g.cy.clone(), DMatrix::zeros(2, 2)).unwrap();
        let (ph, ch) = (HessenbergResponse::all(&p), HessenbergResponse::all(&c.sys));
        for &om in data.omega.iter().step_by(97) {
            let a = data.s_at(&q, om);
            let b = loop_sensitivity(&ph, &ch, om, g.sample_time);
            // the Hessenberg route against one complex LU per system
            let z = C64::from_polar(1.0, om * g.sample_time);
            let lu = (CMat::identity(2, 2) + p.eval(z) * c.sys.eval(z))
                .try_inverse()
                .unwrap();
            let err_lu = (&lu - &b).iter().map(|v| v.norm()).fold(0.0, f64::max);
            assert!(
                err_lu < 1e-11 * (1.0 + sigma_max(&b)),
                "omega {om}: {err_lu}"
            );
            let err = (&a - &b).iter().map(|v| v.norm()).fold(0.0, f64::max);
            assert!(err < 1e-9 * (1.0 + sigma_max(&b)), "omega {om}: {err}");
        }
        let m1 = data.margins(&q);
        let m2 = output_margins_of_loop(&g, &c.sys);
        assert!((m1.ms - m2.ms).abs() < 1e-7 * m2.ms, "{} {}", m1.ms, m2.ms);
        assert!((m1.mt - m2.mt).abs() < 1e-7 * m2.mt, "{} {}", m1.mt, m2.mt);
        assert!(m1.gm.is_none() && m1.pm.is_none() && !m1.loop_at_a_time);
        // at ω = 0 with Q = 0 nothing is refined: S_o(1) = W_o(1) >= grid
        assert!(m1.ms >= sigma_max(&data.s_at(&q, 0.0)) - 1e-12);
    }
}
