//! The margins of one loop (one actuator, one measurement): from a
//! design's shared data, `S = W + R Q` ([`SensitivityData`]), or from any
//! plant and controller, `S = 1/(1 + P C)` ([`siso_margins_of_loop`]);
//! ms, mt, gm and pm from S on the grid ([`margins_from`]).

use nalgebra::{Complex, DMatrix};

use super::peak::{Margins, local_maxima, margin_grid, peak_among, root};
use crate::core::bounds::Pair;
use crate::core::frequency::{HessenbergResponse, PairFrequency};
use crate::core::lti::StateSpace;
use crate::core::plant::GeneralizedPlant;
use crate::core::qparam::QParameterization;

type C64 = Complex<f64>;

/// W and R of S (the pair n -> measured output) on [`margin_grid`], and
/// the T realization's entries that give them at any other frequency.
#[derive(Debug, Clone)]
pub struct SensitivityData {
    /// W and R of S on [`margin_grid`].
    pub grid: PairFrequency,
    /// T's outputs (z_i, e) and inputs (n, r) in Hessenberg form: W =
    /// T11_in, T12_i and T21_n at any z from one elimination of order n_T
    /// (the refinements of the peaks and crossovers evaluate S at about a
    /// hundred frequencies per design).
    off_grid: HessenbergResponse,
}

impl SensitivityData {
    /// S's parts for one actuator and one measurement.
    pub fn new(plant: &GeneralizedPlant, qp: &QParameterization) -> Self {
        let h = plant.sample_time;
        let row = (0..plant.nz())
            .find(|&i| plant.dzw[(i, 1)] == 1.0 && plant.cz.row(i) == plant.cy.row(0))
            .expect("the rejection configuration has a measured row with n");
        let pair = Pair {
            output: row,
            input: 1,
        };
        Self {
            grid: PairFrequency::new(qp, pair, margin_grid(h), h),
            off_grid: HessenbergResponse::entries(&qp.t, &[row, qp.nz], &[pair.input, qp.nw]),
        }
    }

    /// S of the design with FIR taps q at one frequency (rad/s).
    pub fn s_at(&self, q: &[f64], omega: f64) -> C64 {
        let h = self.grid.sample_time;
        // [T11_in, T12_i, T21_n, (e <- r)]
        let g = self.off_grid.at_all(C64::from_polar(1.0, omega * h));
        let (w, r) = (g[0], g[1] * g[2]);
        let x = C64::from_polar(1.0, -omega * h);
        w + r * q
            .iter()
            .rev()
            .fold(C64::new(0.0, 0.0), |acc, &ql| acc * x + ql)
    }

    /// The margins of the design with FIR taps q.
    pub fn margins(&self, q: &[f64]) -> Margins {
        let s = self.grid.h_all(q);
        let at = |om: f64| self.s_at(q, om);
        margins_from(&self.grid.omega, &s, &at)
    }
}

/// The plant from its input to the measured output,
/// `P = Cy (zI - A)^-1 (-Bu)` (the plant input is d - u).
fn measured_path(plant: &GeneralizedPlant) -> StateSpace {
    StateSpace::new(
        plant.a.clone(),
        -&plant.bu,
        plant.cy.clone(),
        DMatrix::zeros(1, 1),
    )
    .expect("plant sizes")
}

/// `S = 1/(1 + P C)` at one frequency, P from [`measured_path`], C the
/// controller (input y + n, output u), both in Hessenberg form
/// ([`HessenbergResponse`]: O(n^2) per frequency, so that a controller of
/// order 4 + 2 m at m = 150 costs what the grid's points cost, not one
/// complex LU of its order at each).
fn sensitivity(p: &HessenbergResponse, controller: &HessenbergResponse, omega: f64, h: f64) -> C64 {
    let z = C64::from_polar(1.0, omega * h);
    let l = p.at(z) * controller.at(z);
    C64::new(1.0, 0.0) / (C64::new(1.0, 0.0) + l)
}

/// The margins of one loop (one actuator, one measurement) of `controller`
/// with the plant, from `S = 1/(1 + P C)` on [`margin_grid`].
pub fn siso_margins_of_loop(plant: &GeneralizedPlant, controller: &StateSpace) -> Margins {
    let h = plant.sample_time;
    let omega = margin_grid(h);
    let p = HessenbergResponse::new(&measured_path(plant), 0, 0);
    let c = HessenbergResponse::new(controller, 0, 0);
    let at = |om: f64| sensitivity(&p, &c, om, h);
    let s: Vec<C64> = omega.iter().map(|&om| at(om)).collect();
    margins_from(&omega, &s, &at)
}

/// docs/conventions.md §9's margins from S on a sorted grid `omega` (values `s`) and
/// at any frequency (`at`).
pub fn margins_from(omega: &[f64], s: &[C64], at: &dyn Fn(f64) -> C64) -> Margins {
    // the grid's local maxima of |S| and |T| = |1 - S| from the squared
    // magnitudes (hypot, which |.| is, costs more than the rest of the
    // scan); the magnitudes themselves only at those points
    let one = C64::new(1.0, 0.0);
    let sq_s: Vec<f64> = s.iter().map(|v| v.norm_sqr()).collect();
    let sq_t: Vec<f64> = s.iter().map(|v| (one - v).norm_sqr()).collect();
    let (ms_omega, ms) = peak_among(omega, local_maxima(&sq_s), &|k| s[k].norm(), &|w| {
        at(w).norm()
    });
    let (mt_omega, mt) = peak_among(omega, local_maxima(&sq_t), &|k| (one - s[k]).norm(), &|w| {
        (one - at(w)).norm()
    });
    // gain crossovers: |L| = 1  <=>  |1 - S| = |S|  <=>  Re S = 1/2
    let re = |w: f64| at(w).re - 0.5;
    let im = |w: f64| at(w).im;
    let mut pm: Option<(f64, f64)> = None;
    let mut gm: Option<(f64, f64)> = None;
    let phase_margin = |sv: C64| {
        let l = (C64::new(1.0, 0.0) - sv) / sv;
        l.arg().to_degrees().rem_euclid(360.0) - 180.0
    };
    let mut take_gm = |w: f64, sv: C64| {
        // L = (1 - S)/S real and negative: S real outside [0, 1]
        let l = (C64::new(1.0, 0.0) - sv) / sv;
        if l.re < 0.0 && l.re.is_finite() {
            let g = 1.0 / l.re.abs();
            if gm.is_none_or(|(_, best)| g.ln().abs() < best.ln().abs()) {
                gm = Some((w, g));
            }
        }
    };
    let n = omega.len();
    // the ends of the band, where S is real
    for k in [0, n - 1] {
        take_gm(omega[k], C64::new(s[k].re, 0.0));
    }
    // crossings between grid points, ranked by their margin estimated by
    // linear interpolation; the two best of each kind refined (a crossing
    // far worse than the best cannot overtake it in one grid step)
    let lerp = |k: usize, t: f64| s[k] + (s[k + 1] - s[k]) * t;
    let mut gains: Vec<(f64, usize)> = Vec::new();
    let mut phases: Vec<(f64, usize)> = Vec::new();
    for k in 0..n - 1 {
        let (r0, r1) = (s[k].re - 0.5, s[k + 1].re - 0.5);
        if r0 * r1 < 0.0 {
            let est = phase_margin(lerp(k, r0 / (r0 - r1)));
            gains.push((est.abs(), k));
        }
        let (i0, i1) = (s[k].im, s[k + 1].im);
        if i0 * i1 < 0.0 {
            let sv = lerp(k, i0 / (i0 - i1));
            let l = (C64::new(1.0, 0.0) - sv.re) / sv.re;
            if l.re < 0.0 || !l.re.is_finite() {
                phases.push(((1.0 / l.re.abs()).ln().abs(), k));
            } else {
                // a positive crossing: not a phase crossover, unless the
                // estimate is off near L = 0 or infinity
                phases.push((f64::INFINITY, k));
            }
        }
    }
    gains.sort_by(|a, b| a.0.total_cmp(&b.0));
    phases.sort_by(|a, b| a.0.total_cmp(&b.0));
    for &(_, k) in gains.iter().take(2) {
        let w = root(&re, omega[k], omega[k + 1]);
        let p = phase_margin(at(w));
        if pm.is_none_or(|(_, best)| p.abs() < best.abs()) {
            pm = Some((w, p));
        }
    }
    for &(_, k) in phases.iter().filter(|p| p.0.is_finite()).take(2) {
        let w = root(&im, omega[k], omega[k + 1]);
        let sv = at(w);
        take_gm(w, C64::new(sv.re, 0.0));
    }
    Margins {
        ms,
        ms_omega,
        mt,
        mt_omega,
        gm: gm.map(|g| g.1),
        gm_omega: gm.map(|g| g.0),
        pm: pm.map(|p| p.1),
        pm_omega: pm.map(|p| p.0),
        loop_at_a_time: true,
    }
}
