//! Robustness margins of a loop (DESIGN.md §6): the peaks of |S| and |T|
//! and the gain and phase margins, from the sensitivity S on the unit
//! circle alone (`L = (1 - S)/S`, `T = 1 - S`).
//!
//! Method: S on a dense frequency grid ([`margin_grid`]), then local
//! refinement — Brent's method (parabolic interpolation, golden-section
//! steps) around the largest grid values of |S| and |1 - S|, regula
//! falsi on every sign change of `Re S - 1/2`
//! (|L| = 1, a gain crossover) and of `Im S` (L real; a phase crossover
//! where L < 0, i.e. S real outside [0, 1]).
//!
//! Two sources of S: a design's shared data, `S = W + R Q` for the pair
//! n -> measured output ([`LoopFrequencyData`], precomputed once per
//! plant), or any plant and controller, `S = 1/(1 + P C)`
//! ([`margins_of_loop`]; `qsweep design` computes both and reports the
//! difference).

use nalgebra::{Complex, DMatrix};

use super::bounds::Pair;
use super::frequency::{HessenbergResponse, PairFrequency};
use super::lti::StateSpace;
use super::output_margins::{OutputSensitivity, output_margins_of_loop};
use super::plant::GeneralizedPlant;
use super::qparam::QParameterization;

type C64 = Complex<f64>;

/// Log-spaced points of [`margin_grid`] (5 decades).
pub const MARGIN_GRID_LOG: usize = 2000;
/// Uniformly spaced points of [`margin_grid`].
pub const MARGIN_GRID_LINEAR: usize = 500;

/// The margins' frequency grid in rad/s on [0, pi/h]: 0, `MARGIN_GRID_LOG`
/// points log-spaced from 1e-5 pi/h to pi/h and the multiples of
/// pi/h / `MARGIN_GRID_LINEAR` between, sorted, duplicates dropped (2500
/// points).
pub fn margin_grid(h: f64) -> Vec<f64> {
    let nyq = std::f64::consts::PI / h;
    let mut w = vec![0.0, nyq];
    let n = MARGIN_GRID_LOG;
    for k in 0..n {
        w.push(nyq * 10f64.powf(-5.0 + 5.0 * k as f64 / (n - 1) as f64));
    }
    for k in 1..MARGIN_GRID_LINEAR {
        w.push(nyq * k as f64 / MARGIN_GRID_LINEAR as f64);
    }
    w.sort_by(f64::total_cmp);
    w.dedup_by(|a, b| (*a - *b).abs() <= 1e-12 * nyq);
    w
}

/// The margins of a stable loop. `None` for gm or pm: no crossover of that
/// kind (an infinite margin).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Margins {
    /// max |S| over [0, pi/h], and where (rad/s).
    pub ms: f64,
    pub ms_omega: f64,
    /// max |T| = max |1 - S|, and where.
    pub mt: f64,
    pub mt_omega: f64,
    /// Gain margin (a factor): over the phase crossovers the 1/|L|
    /// nearest to 1 in log scale (it can be below 1).
    pub gm: Option<f64>,
    pub gm_omega: Option<f64>,
    /// Phase margin in degrees: over the gain crossovers
    /// `(arg L mod 360) - 180` of the smallest magnitude.
    pub pm: Option<f64>,
    pub pm_omega: Option<f64>,
    /// Whether gm and pm are defined: one actuator and one measurement. With
    /// several (DESIGN.md §8) ms and mt are the peaks of the largest
    /// singular value of S_o and T_o, and gm, pm are empty, not infinite.
    pub loop_at_a_time: bool,
}

impl Margins {
    /// The stability margin 1/ms.
    pub fn sm(&self) -> f64 {
        1.0 / self.ms
    }

    /// The largest relative difference between two margin sets (gm and
    /// pm: infinite when one side has a crossover the other has not; pm
    /// relative to 180 degrees).
    pub fn difference(&self, other: &Margins) -> f64 {
        let rel = |a: f64, b: f64| (a - b).abs() / a.abs().max(b.abs()).max(1e-300);
        let opt = |a: Option<f64>, b: Option<f64>, scale: f64| match (a, b) {
            (Some(x), Some(y)) => (x - y).abs() / scale.max(x.abs().max(y.abs())),
            (None, None) => 0.0,
            _ => f64::INFINITY,
        };
        rel(self.ms, other.ms)
            .max(rel(self.mt, other.mt))
            .max(opt(self.gm, other.gm, 1.0))
            .max(opt(self.pm, other.pm, 180.0))
    }
}

/// S of a design from the shared data: `S(e^{jwh}) = W(e^{jwh}) +
/// R(e^{jwh}) Q(e^{jwh})` for the pair n -> measured output, with W and R
/// evaluated exactly from the T realization (2-11) on [`margin_grid`]
/// once per plant ([`PairFrequency`]) and at any other frequency on demand.
#[derive(Debug, Clone)]
pub enum LoopFrequencyData {
    /// One actuator and one measurement: S of the pair n -> measured
    /// output.
    Loop(SensitivityData),
    /// Several actuators or measurements (DESIGN.md §8): S_o's parts.
    Output(OutputSensitivity),
}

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

impl LoopFrequencyData {
    pub fn new(plant: &GeneralizedPlant, qp: &QParameterization) -> Self {
        if !plant.is_siso() {
            return Self::Output(OutputSensitivity::new(plant, qp));
        }
        let h = plant.sample_time;
        let row = (0..plant.nz())
            .find(|&i| plant.dzw[(i, 1)] == 1.0 && plant.cz.row(i) == plant.cy.row(0))
            .expect("the rejection configuration has a measured row with n");
        let pair = Pair {
            output: row,
            input: 1,
        };
        Self::Loop(SensitivityData {
            grid: PairFrequency::new(qp, pair, margin_grid(h), h),
            off_grid: HessenbergResponse::entries(&qp.t, &[row, qp.nz], &[pair.input, qp.nw]),
        })
    }

    /// `(|S|, |T|)` at one frequency (rad/s) for FIR taps q; with several
    /// actuators or measurements the largest singular values of S_o and
    /// T_o (DESIGN.md §8).
    pub fn norms_at(&self, q: &[f64], omega: f64) -> (f64, f64) {
        match self {
            Self::Output(o) => o.norms_at(q, omega),
            Self::Loop(l) => {
                let sv = l.s_at(q, omega);
                (sv.norm(), (C64::new(1.0, 0.0) - sv).norm())
            }
        }
    }

    /// The margins of the design with FIR taps q.
    pub fn margins(&self, q: &[f64]) -> Margins {
        match self {
            Self::Output(o) => o.margins(q),
            Self::Loop(l) => l.margins(q),
        }
    }
}

impl SensitivityData {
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

/// The margins of the loop of `controller` with the plant, from
/// `S = 1/(1 + P C)` on [`margin_grid`] (with several actuators or
/// measurements from `S_o = (I + P C)^-1`,
/// [`output_margins_of_loop`]).
pub fn margins_of_loop(plant: &GeneralizedPlant, controller: &StateSpace) -> Margins {
    if !plant.is_siso() {
        return output_margins_of_loop(plant, controller);
    }
    let h = plant.sample_time;
    let omega = margin_grid(h);
    let p = HessenbergResponse::new(&measured_path(plant), 0, 0);
    let c = HessenbergResponse::new(controller, 0, 0);
    let at = |om: f64| sensitivity(&p, &c, om, h);
    let s: Vec<C64> = omega.iter().map(|&om| at(om)).collect();
    margins_from(&omega, &s, &at)
}

/// The maximum of f on [a, b] by Brent's method (R. P. Brent, Algorithms
/// for Minimization without Derivatives, 1973, ch. 5: parabolic
/// interpolation through the three best points, golden-section steps
/// where the parabola is not trusted), to x within 1e-7 relative (plus
/// 1e-12 of the bracket, for a maximum at 0): near a smooth maximum the
/// value is then exact to about 1e-14 relative, far below the 1e-6
/// DESIGN.md §6 asks. A grid bracket of |S| or |T| takes about 8
/// evaluations of f, against about 25 by golden section alone.
fn maximize(f: &dyn Fn(f64) -> f64, a: f64, b: f64) -> (f64, f64) {
    // (3 - sqrt 5) / 2
    const CGOLD: f64 = 0.381_966_011_250_105_1;
    let (mut a, mut b) = (a.min(b), a.max(b));
    let floor = 1e-12 * (b - a);
    // minimizes g = -f
    let g = |t: f64| -f(t);
    let mut x = a + CGOLD * (b - a);
    let (mut w, mut v) = (x, x);
    let mut gx = g(x);
    let (mut gw, mut gv) = (gx, gx);
    // the step before last (e) and the last (d)
    let (mut d, mut e) = (0.0f64, 0.0f64);
    for _ in 0..100 {
        let xm = 0.5 * (a + b);
        let tol1 = 0.5e-7 * x.abs() + floor;
        let tol2 = 2.0 * tol1;
        if (x - xm).abs() <= tol2 - 0.5 * (b - a) {
            break;
        }
        let mut golden = true;
        if e.abs() > tol1 {
            // the parabola through (x, gx), (w, gw), (v, gv)
            let r = (x - w) * (gx - gv);
            let mut q = (x - v) * (gx - gw);
            let mut p = (x - v) * q - (x - w) * r;
            q = 2.0 * (q - r);
            if q > 0.0 {
                p = -p;
            }
            q = q.abs();
            let e_before = e;
            e = d;
            // accepted when it falls inside the bracket and moves less
            // than half the step before last
            if p.abs() < (0.5 * q * e_before).abs() && p > q * (a - x) && p < q * (b - x) {
                d = p / q;
                let u = x + d;
                if u - a < tol2 || b - u < tol2 {
                    d = tol1.copysign(xm - x);
                }
                golden = false;
            }
        }
        if golden {
            e = if x >= xm { a - x } else { b - x };
            d = CGOLD * e;
        }
        let u = if d.abs() >= tol1 {
            x + d
        } else {
            x + tol1.copysign(d)
        };
        let gu = g(u);
        if gu <= gx {
            if u >= x {
                a = x;
            } else {
                b = x;
            }
            (v, gv, w, gw, x, gx) = (w, gw, x, gx, u, gu);
        } else {
            if u < x {
                a = u;
            } else {
                b = u;
            }
            if gu <= gw || w == x {
                (v, gv, w, gw) = (w, gw, u, gu);
            } else if gu <= gv || v == x || v == w {
                (v, gv) = (u, gu);
            }
        }
    }
    (x, -gx)
}

/// A root of f on [a, b] where f(a), f(b) have opposite signs: regula
/// falsi with the Illinois modification, to 1e-13 relative in the
/// frequency (or an exact zero).
fn root(f: &dyn Fn(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
    let (mut fa, mut fb) = (f(a), f(b));
    let mut side = 0i8;
    for _ in 0..100 {
        if (b - a).abs() <= 1e-13 * b.abs().max(1e-300) {
            break;
        }
        let c = (a * fb - b * fa) / (fb - fa);
        let c = if c.is_finite() && c > a.min(b) && c < a.max(b) {
            c
        } else {
            0.5 * (a + b)
        };
        let fc = f(c);
        if fc == 0.0 {
            return c;
        }
        if (fc > 0.0) == (fb > 0.0) {
            b = c;
            fb = fc;
            if side == -1 {
                fa *= 0.5;
            }
            side = -1;
        } else {
            a = c;
            fa = fc;
            if side == 1 {
                fb *= 0.5;
            }
            side = 1;
        }
    }
    if fa.abs() < fb.abs() { a } else { b }
}

/// The refined maximum of `|g(S)|` over the grid: the largest local
/// maxima of the grid values (two at most, within 1 % of the largest), each refined between its neighbours (and
/// the grid's ends as they are).
pub(crate) fn peak(omega: &[f64], vals: &[f64], f: &dyn Fn(f64) -> f64) -> (f64, f64) {
    peak_among(omega, local_maxima(vals), &|k| vals[k], f)
}

/// The grid points where `vals` is a local maximum (the ends count).
fn local_maxima(vals: &[f64]) -> Vec<usize> {
    let n = vals.len();
    (0..n)
        .filter(|&k| (k == 0 || vals[k] >= vals[k - 1]) && (k + 1 == n || vals[k] >= vals[k + 1]))
        .collect()
}

/// [`peak`] given the grid's local maxima `local` and the grid value at
/// a point (`val`): only the local maxima's values are needed.
fn peak_among(
    omega: &[f64],
    local: Vec<usize>,
    val: &dyn Fn(usize) -> f64,
    f: &dyn Fn(f64) -> f64,
) -> (f64, f64) {
    let n = omega.len();
    let mut vals: Vec<(usize, f64)> = local.into_iter().map(|k| (k, val(k))).collect();
    // stable: equal values keep the grid's order
    vals.sort_by(|a, b| b.1.total_cmp(&a.1));
    let mut best = (omega[vals[0].0], vals[0].1);
    let top = vals[0].1;
    // a maximum more than 1 % below the grid's largest cannot overtake it
    // between two grid points
    for &(k, vk) in vals.iter().take(2).filter(|&&(_, v)| v >= 0.99 * top) {
        let (lo, hi) = (omega[k.saturating_sub(1)], omega[(k + 1).min(n - 1)]);
        let (om, v) = if hi > lo {
            maximize(f, lo, hi)
        } else {
            (omega[k], vk)
        };
        let (om, v) = if v >= vk { (om, v) } else { (omega[k], vk) };
        if v > best.1 {
            best = (om, v);
        }
    }
    best
}

/// DESIGN.md §6's margins from S on a sorted grid `omega` (values `s`) and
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::controller::Controller;
    use crate::core::lti::TransferFunction;
    use crate::core::plant::{MassSpringParameters, Plant, TimeDomain, thesis_tank};
    use crate::core::qparam::{Stabilizer, StabilizerKind};
    use proptest::prelude::*;

    /// Brent's method finds a smooth interior maximum to 1e-7 in x and
    /// about 1e-14 in value, a maximum at either end of the bracket, and
    /// a sharp peak on a narrow grid bracket, against a brute-force scan,
    /// each in a few evaluations (golden section alone took 25 or more).
    #[test]
    fn brent_maximizes_interior_and_end_maxima_in_few_evaluations() {
        let count = std::cell::Cell::new(0);
        let counted = |f: &dyn Fn(f64) -> f64, a: f64, b: f64| {
            count.set(0);
            let g = |x: f64| {
                count.set(count.get() + 1);
                f(x)
            };
            (maximize(&g, a, b), count.get())
        };
        let ((x, v), n) = counted(&|x| 2.0 - (x - 0.3).powi(2) * (1.0 + x), 0.0, 1.0);
        assert!((x - 0.3).abs() < 1e-7 && (v - 2.0).abs() < 1e-13, "{x} {v}");
        assert!(n <= 15, "{n} evaluations");
        // increasing: the upper end; decreasing from 0: the lower end
        let ((x, v), _) = counted(&|x| x.exp(), 0.5, 1.5);
        assert!(
            (x - 1.5).abs() < 1e-6 && (v - 1.5f64.exp()).abs() < 1e-5,
            "{x}"
        );
        let ((x, _), _) = counted(&|x| -x, 0.0, 1e-5);
        assert!(x < 1e-11, "{x}");
        // a sharp peak at w = 0.1 (height 1000, half width 1e-3) between
        // grid points 0.099 and 0.101
        let peak = |w: f64| 1.0 / ((w - 0.1).powi(2) + 1e-6).sqrt();
        let brute = (0..=20_000)
            .map(|i| peak(0.099 + 0.002 * i as f64 / 20_000.0))
            .fold(0.0f64, f64::max);
        let ((w, v), n) = counted(&peak, 0.099, 0.101);
        assert!(
            v >= brute * (1.0 - 1e-12) && (w - 0.1).abs() < 1e-8,
            "{w} {v} {brute}"
        );
        assert!(n <= 15, "{n} evaluations");
    }

    /// P = b/(z - a) with the static controller kp (h = 1): L = kp b/(z - a).
    /// Phase crossover at z = -1, gm = (1 + a)/(kp b); gain crossover where
    /// |e^{jw} - a| = kp b, pm = 180 + arg L there; |S| peaks at z = -1
    /// with 1/(1 - kp b/(1 + a)). The definitions, worked by hand.
    #[test]
    fn first_order_loop_by_hand() {
        let (a, b, kp) = (0.5, 1.0, 0.9);
        let plant = Plant::from_transfer_function(
            &TransferFunction {
                num: vec![b],
                den: vec![1.0, -a],
            },
            TimeDomain::Discrete,
            1.0,
            "y".into(),
        )
        .unwrap();
        let g = GeneralizedPlant::rejection(&plant);
        let z0 = DMatrix::zeros(0, 0);
        let c = StateSpace::new(
            z0.clone(),
            DMatrix::zeros(0, 1),
            DMatrix::zeros(1, 0),
            DMatrix::from_element(1, 1, kp),
        )
        .unwrap();
        let m = margins_of_loop(&g, &c);
        let k = kp * b;
        assert!((m.gm.unwrap() - (1.0 + a) / k).abs() < 1e-9, "{m:?}");
        assert!((m.gm_omega.unwrap() - std::f64::consts::PI).abs() < 1e-9);
        // |e^{jw} - a|^2 = 1 - 2 a cos w + a^2 = k^2
        let w = ((1.0 + a * a - k * k) / (2.0 * a)).acos();
        assert!((m.pm_omega.unwrap() - w).abs() < 1e-9, "{m:?} vs {w}");
        let l = C64::new(k, 0.0) / (C64::from_polar(1.0, w) - a);
        assert!((m.pm.unwrap() - (180.0 + l.arg().to_degrees())).abs() < 1e-7);
        let ms = 1.0 / (1.0 - k / (1.0 + a));
        assert!((m.ms - ms).abs() < 1e-9 * ms, "{} vs {ms}", m.ms);
        // T = L/(1 + L) also peaks at z = -1 here: |k/(-(1+a) + k)|
        let mt = k / ((1.0 + a) - k);
        assert!((m.mt - mt).abs() < 1e-9 * mt, "{} vs {mt}", m.mt);
        // a gain too small for any crossover of |L| = 1: pm infinite
        let small = StateSpace::new(
            z0,
            DMatrix::zeros(0, 1),
            DMatrix::zeros(1, 0),
            DMatrix::from_element(1, 1, 0.2),
        )
        .unwrap();
        let m = margins_of_loop(&g, &small);
        assert_eq!(m.pm, None);
        assert!((m.gm.unwrap() - (1.0 + a) / 0.2).abs() < 1e-9);
    }

    proptest! {
        #![proptest_config(crate::testing::seeded(16))]
        /// For random FIR Q on both thesis plants, the margins from the
        /// shared data (W + R Q) equal those of the recovered controller
        /// with the plant (1/(1 + P C)) to 1e-6.
        #[test]
        fn margins_agree_two_ways(
            tank in any::<bool>(),
            q in proptest::collection::vec(-1.0f64..1.0, 1..16),
        ) {
            let g = if tank {
                thesis_tank()
            } else {
                GeneralizedPlant::rejection(&Plant::mass_spring(&MassSpringParameters::thesis(), 0.05).unwrap())
            };
            let s = Stabilizer::new(&g, StabilizerKind::Dlqr).unwrap();
            let qp = QParameterization::new(&g, &s);
            let data = LoopFrequencyData::new(&g, &qp);
            let c = Controller::recover(&g, &s, &q);
            let a = data.margins(&q);
            let b = margins_of_loop(&g, &c.sys);
            prop_assert!(a.difference(&b) < 1e-6, "{a:?}\n{b:?}");
        }
    }
}
