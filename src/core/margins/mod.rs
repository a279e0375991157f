//! Robustness margins of a loop (docs/conventions.md §9): the peaks of |S| and |T|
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

mod mimo;
mod peak;
mod siso;

pub use mimo::{OutputSensitivity, output_margins_of_loop};
pub use peak::{MARGIN_GRID_LINEAR, MARGIN_GRID_LOG, Margins, margin_grid};
pub use siso::{SensitivityData, margins_from, siso_margins_of_loop};

use nalgebra::Complex;

use super::lti::StateSpace;
use super::plant::GeneralizedPlant;
use super::qparam::QParameterization;

type C64 = Complex<f64>;

/// The robustness of a loop one would ship (docs/conventions.md §9):
/// ms <= 2, gm >= 2 and pm >= 30 degrees. ms <= 2 alone implies gm >= 2
/// and pm >= 29 degrees (`gm >= ms/(ms - 1)`, `pm >= 2 asin(1/(2 ms))`).
pub const SHIPPABLE_MS: f64 = 2.0;
pub const SHIPPABLE_GM: f64 = 2.0;
pub const SHIPPABLE_PM_DEG: f64 = 30.0;

/// Which of the shippable margins a loop misses, as `ms 12.99 > 2`
/// (empty: none). gm and pm are absent with several loops.
pub fn fragility(ms: f64, gm: Option<f64>, pm: Option<f64>) -> Vec<String> {
    let mut out = Vec::new();
    if ms.is_nan() || ms > SHIPPABLE_MS {
        out.push(format!("ms {ms:.4} > {SHIPPABLE_MS}"));
    }
    if let Some(g) = gm.filter(|g| g.is_nan() || *g < SHIPPABLE_GM) {
        out.push(format!("gm {g:.4} < {SHIPPABLE_GM}"));
    }
    if let Some(p) = pm.filter(|p| p.is_nan() || *p < SHIPPABLE_PM_DEG) {
        out.push(format!("pm {p:.2} deg < {SHIPPABLE_PM_DEG} deg"));
    }
    out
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
    /// Several actuators or measurements (docs/conventions.md §11): S_o's parts.
    Output(OutputSensitivity),
}

impl LoopFrequencyData {
    pub fn new(plant: &GeneralizedPlant, qp: &QParameterization) -> Self {
        if !plant.is_siso() {
            return Self::Output(OutputSensitivity::new(plant, qp));
        }
        Self::Loop(SensitivityData::new(plant, qp))
    }

    /// `(|S|, |T|)` at one frequency (rad/s) for FIR taps q; with several
    /// actuators or measurements the largest singular values of S_o and
    /// T_o (docs/conventions.md §11).
    pub fn norms_at(&self, q: &[f64], omega: f64) -> (f64, f64) {
        match self {
            Self::Output(o) => o.norms_at(q, omega),
            Self::Loop(l) => {
                let sv = l.s_at(q, omega);
                (sv.norm(), (C64::new(1.0, 0.0) - sv).norm())
            }
        }
    }

    /// The loop gain `L = P C` at one frequency (rad/s) for FIR taps q,
    /// from `S = 1/(1 + L)`: `L = (1 - S)/S` (docs/conventions.md §9; the
    /// loop of a standard negative feedback, conventions §1). None with
    /// several actuators or measurements (no scalar loop).
    pub fn loop_gain_at(&self, q: &[f64], omega: f64) -> Option<C64> {
        match self {
            Self::Output(_) => None,
            Self::Loop(l) => {
                let sv = l.s_at(q, omega);
                Some((C64::new(1.0, 0.0) - sv) / sv)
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

/// The margins of the loop of `controller` with the plant, from
/// `S = 1/(1 + P C)` on [`margin_grid`] (with several actuators or
/// measurements from `S_o = (I + P C)^-1`,
/// [`output_margins_of_loop`]).
pub fn margins_of_loop(plant: &GeneralizedPlant, controller: &StateSpace) -> Margins {
    if plant.is_siso() {
        siso_margins_of_loop(plant, controller)
    } else {
        output_margins_of_loop(plant, controller)
    }
}

#[cfg(test)]
mod tests {
    use super::peak::maximize;
    use super::*;
    use crate::core::controller::Controller;
    use crate::core::lti::TransferFunction;
    use crate::core::plant::{MassSpringParameters, Plant, TimeDomain, thesis_tank};
    use crate::core::qparam::{Stabilizer, StabilizerKind};
    use nalgebra::DMatrix;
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
