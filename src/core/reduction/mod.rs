//! Controller order reduction (docs/conventions.md §8, docs/conventions.md §8): the
//! smallest controller that still meets a design's bounds.
//!
//! The recovered controller C (2-14), order n + m, is split additively,
//! `C = C_u + C_s` ([`schur::additive_split`]): C_u holds the modes with
//! `|lambda| >= 1 - 1e-6` (unstable, marginal and near-integrators such as
//! the tank's 1.00025), kept exactly; C_s the rest and D. C_s is balanced
//! ([`balanced::balance`]: discrete Gramians, Hankel singular values,
//! square-root method) and residualized to r_s states
//! ([`balanced::residualize`]: matches C_s at z = 1). The controller of
//! order `r = n_u + r_s` is `C_u + C_s,r`; the criterion ([`reduce`]) takes
//! the smallest r whose loop with the plant is stable and whose
//! gamma-equivalent over the design's own LP rows is at most the
//! threshold: 1 when gamma <= 1 (the reduced controller meets the bounds
//! whenever the design does), else `(1 + tol) gamma` (within tol of the
//! optimum).

pub mod balanced;
pub mod lyapunov;
pub mod schur;

use nalgebra::DMatrix;

use super::CoreError;
use super::baseline::{loop_pole_max, markov_responses};
use super::bounds::PairBounds;
use super::frequency::{C64, HessenbergResponse};
use super::lp::SteadyState;
use super::lp::peak::PeakRows;
use super::lti::StateSpace;
use super::plant::GeneralizedPlant;
use balanced::{Balanced, balance, residualize};
use schur::{AdditiveSplit, additive_split};

/// Modes of at least this modulus are kept exactly (docs/conventions.md §8).
pub const SLOW_RADIUS: f64 = 1.0 - 1e-6;

/// The default `reduce_tolerance`: reduced controllers may be 5 % worse
/// than the optimum, or meet the bounds (gamma-equivalent <= 1).
pub const DEFAULT_TOLERANCE: f64 = 0.05;

/// A controller prepared for reduction to any order.
#[derive(Debug, Clone)]
pub struct ReducibleController {
    pub split: AdditiveSplit,
    pub balanced: Balanced,
    full_order: usize,
}

/// `G1 + G2` in parallel: `(diag(A1, A2), [B1; B2], [C1 C2], D1 + D2)`.
pub fn parallel(g1: &StateSpace, g2: &StateSpace) -> StateSpace {
    let (n1, n2) = (g1.order(), g2.order());
    let (ny, nu) = (g1.c.nrows(), g1.b.ncols());
    let mut a = DMatrix::zeros(n1 + n2, n1 + n2);
    a.view_mut((0, 0), (n1, n1)).copy_from(&g1.a);
    a.view_mut((n1, n1), (n2, n2)).copy_from(&g2.a);
    let mut b = DMatrix::zeros(n1 + n2, nu);
    b.view_mut((0, 0), (n1, nu)).copy_from(&g1.b);
    b.view_mut((n1, 0), (n2, nu)).copy_from(&g2.b);
    let mut c = DMatrix::zeros(ny, n1 + n2);
    c.view_mut((0, 0), (ny, n1)).copy_from(&g1.c);
    c.view_mut((0, n1), (ny, n2)).copy_from(&g2.c);
    StateSpace::new(a, b, c, &g1.d + &g2.d).expect("parallel sizes fit by construction")
}

impl ReducibleController {
    /// Splits and balances `c`. Errors when a step is numerically
    /// impossible (Schur iteration, a Sylvester equation with shared
    /// eigenvalues, a Lyapunov equation that does not converge).
    pub fn new(c: &StateSpace) -> Result<Self, CoreError> {
        let split = additive_split(c, SLOW_RADIUS)?;
        let balanced = balance(&split.stable)?;
        Ok(Self {
            split,
            balanced,
            full_order: c.order(),
        })
    }

    /// n_u: the modes kept exactly.
    pub fn unstable_order(&self) -> usize {
        self.split.slow.order()
    }

    /// The order of the controller given.
    pub fn full_order(&self) -> usize {
        self.full_order
    }

    /// n_u + k, k the Hankel singular values of C_s not zero to machine
    /// precision: the largest order [`Self::at_order`] builds, with C's
    /// transfer function.
    pub fn max_order(&self) -> usize {
        self.unstable_order() + self.balanced.sys.order()
    }

    /// `C_u + C_s,r` of order r (clamped to n_u ..= [`Self::max_order`]).
    pub fn at_order(&self, r: usize) -> Result<StateSpace, CoreError> {
        let rs = r.saturating_sub(self.unstable_order());
        Ok(parallel(
            &self.split.slow,
            &residualize(&self.balanced.sys, rs)?,
        ))
    }
}

/// What a reduced controller must meet: the design's own LP rows.
#[derive(Debug, Clone, Copy)]
pub struct ReductionCriterion<'a> {
    pub plant: &'a GeneralizedPlant,
    /// The design's expanded bounds (its LP rows on 0..=N).
    pub bounds: &'a [PairBounds],
    pub horizon: usize,
    /// The steady-state mode: its final-value rows and held tail count.
    pub mode: SteadyState,
    /// The design's peak rows (docs/conventions.md §10): hard, so a row violated by
    /// more than 1e-9 makes the gamma-equivalent infinite.
    pub peaks: &'a [PeakRows],
    /// The design's gamma.
    pub gamma: f64,
    /// `reduce_tolerance`.
    pub tolerance: f64,
    /// Test the stability of every order tried (`qsweep design`, for its
    /// report); otherwise only of an order whose gamma-equivalent meets
    /// the threshold (a sweep: the eigenvalues are most of a trial's cost,
    /// and a failing order's stability changes nothing).
    pub every_pole: bool,
}

impl ReductionCriterion<'_> {
    /// 1 when gamma <= 1, else `(1 + tol) gamma` (docs/conventions.md §8):
    /// a design that meets its bounds gets a reduced controller that meets
    /// them too; one that does not, a reduced controller within tol of its
    /// optimum.
    pub fn threshold(&self) -> f64 {
        if self.gamma <= 1.0 {
            1.0
        } else {
            (1.0 + self.tolerance) * self.gamma
        }
    }

    /// The loop of `sys` with the plant: its gamma-equivalent from its
    /// Markov parameters, and its stability (eigenvalues of the closed
    /// loop) when [`Self::every_pole`] or when the gamma-equivalent meets
    /// the threshold.
    pub fn trial(&self, sys: &StateSpace) -> Result<(OrderTrial, Vec<Vec<f64>>), CoreError> {
        self.trial_with(sys, &self.rows_by_sample())
    }

    /// [`Self::trial`] with the rows grouped once ([`Self::rows_by_sample`]).
    fn trial_with(
        &self,
        sys: &StateSpace,
        by_k: &RowsBySample,
    ) -> Result<(OrderTrial, Vec<Vec<f64>>), CoreError> {
        if !self.every_pole && self.fails_early_with(sys, by_k) {
            let trial = OrderTrial {
                order: sys.order(),
                stable: None,
                pole_max: None,
                gamma_equivalent: None,
                meets: false,
            };
            return Ok((trial, Vec::new()));
        }
        let (responses, _, raw) =
            markov_responses(self.plant, sys, self.bounds, self.horizon, self.mode)?;
        let raw = match raw {
            Some(g) if (self.every_pole || g <= self.threshold()) && !self.peaks_hold(sys) => None,
            r => r,
        };
        let within = raw.is_some_and(|g| g <= self.threshold());
        let pole_max = (self.every_pole || within).then(|| loop_pole_max(self.plant, sys));
        let stable = pole_max.map(|p| p < 1.0 - 1e-10);
        Ok((
            OrderTrial {
                order: sys.order(),
                stable,
                pole_max,
                gamma_equivalent: if stable == Some(false) { None } else { raw },
                meets: within && stable == Some(true),
            },
            responses,
        ))
    }
}

impl ReductionCriterion<'_> {
    /// Whether the loop of `sys` meets every peak row at the grid
    /// frequencies to 1e-9 (relative to max(1, M)): H of the closed loop
    /// of the plant and `sys` (as [`loop_response`](super::frequency::loop_response)),
    /// the row of the side nearest to arg H, stopping at the first
    /// violation.
    fn peaks_hold(&self, sys: &StateSpace) -> bool {
        if self.peaks.is_empty() {
            return true;
        }
        let c = super::baseline::as_controller(self.plant, sys);
        let cl = super::controller::closed_loop_system(self.plant, &c);
        let h = self.plant.sample_time;
        self.peaks.iter().all(|pk| {
            let pair = self.bounds[pk.pair].pair;
            let eval = HessenbergResponse::new(&cl, pair.output, pair.input);
            let tol = 1e-9 * pk.peak.max(1.0);
            // coarse to fine: a violation is a bump over many grid points,
            // found after a few evaluations
            coarse_to_fine(pk.data.omega.len()).all(|f| {
                let v = eval.at(C64::from_polar(1.0, pk.data.omega[f] * h));
                v.is_finite() && pk.excess(v) <= tol
            })
        })
    }

    /// The design's step rows grouped by sample on 0..=last (the held
    /// tail's rows in force at N repeated on N+1..=last), for
    /// [`Self::fails_early_with`]: the same for every order tried.
    fn rows_by_sample(&self) -> RowsBySample {
        let last = self.mode.last_sample(self.horizon);
        let held = matches!(self.mode, SteadyState::Held { .. });
        let mut by_k: Vec<Vec<(usize, super::bounds::SampleBound)>> = vec![Vec::new(); last + 1];
        for (pi, pb) in self.bounds.iter().enumerate() {
            for r in &pb.rows {
                if r.k <= last {
                    by_k[r.k].push((pi, *r));
                }
            }
            if held {
                for rows in &mut by_k[self.horizon + 1..=last] {
                    rows.extend(pb.at_horizon.iter().map(|r| (pi, *r)));
                }
            }
        }
        let mut start = Vec::with_capacity(last + 2);
        start.push(0);
        let mut rows = Vec::with_capacity(by_k.iter().map(Vec::len).sum());
        for r in by_k {
            rows.extend(r);
            start.push(rows.len());
        }
        RowsBySample { start, rows }
    }

    /// Whether the loop of `sys` certainly misses the threshold: a step row
    /// on 0..=last (the held tail included) with (s - d)/(b - d) above it,
    /// or a hard row violated (the tolerance of the gamma-equivalent), found
    /// sample by sample from the closed loop's Markov parameters and
    /// stopping at the first. Exact for the criterion: such an order's
    /// gamma-equivalent is above the threshold or infinite. Most orders
    /// below the reduced one fail early in the transient, which saves
    /// their Markov parameters after it, their DC gains and eigenvalues.
    /// The rows come grouped ([`Self::rows_by_sample`]), the Markov
    /// parameters `C A^(k-1) B` from two buffers (`A (A^(k-2) B)` into the
    /// other one): no allocation per sample.
    fn fails_early_with(&self, sys: &StateSpace, by_k: &RowsBySample) -> bool {
        let c = super::baseline::as_controller(self.plant, sys);
        let cl = super::controller::closed_loop_system(self.plant, &c);
        let threshold = self.threshold();
        let mut step = vec![0.0; self.bounds.len()];
        let mut m = cl.b.clone();
        let mut next = m.clone();
        for k in 0..by_k.start.len() - 1 {
            for (pi, pb) in self.bounds.iter().enumerate() {
                let (i, j) = (pb.pair.output, pb.pair.input);
                step[pi] += if k == 0 {
                    cl.d[(i, j)]
                } else {
                    cl.c.row(i)
                        .iter()
                        .zip(m.column(j).iter())
                        .map(|(a, b)| a * b)
                        .sum::<f64>()
                };
            }
            if k > 0 {
                cl.a.mul_to(&m, &mut next);
                std::mem::swap(&mut m, &mut next);
            }
            for (pi, r) in &by_k.rows[by_k.start[k]..by_k.start[k + 1]] {
                let s = step[*pi];
                let fails = if r.bound == r.desired {
                    !super::baseline::hard_ok(s, r)
                } else {
                    (s - r.desired) / (r.bound - r.desired) > threshold
                };
                if fails || !s.is_finite() {
                    return true;
                }
            }
        }
        false
    }
}

/// A design's step rows by sample k: `rows[start[k]..start[k + 1]]`,
/// each with its pair's index.
struct RowsBySample {
    start: Vec<usize>,
    rows: Vec<(usize, super::bounds::SampleBound)>,
}

/// 0..n in the order every 64th, then the rest of every 16th, of every
/// 4th, and the others: each index once.
fn coarse_to_fine(n: usize) -> impl Iterator<Item = usize> {
    [64usize, 16, 4, 1]
        .into_iter()
        .enumerate()
        .flat_map(move |(level, stride)| {
            (0..n).step_by(stride).filter(move |f| {
                // not visited at a coarser level
                [64usize, 16, 4][..level].iter().all(|s| f % s != 0)
            })
        })
}

/// One order tried.
#[derive(Debug, Clone, PartialEq)]
pub struct OrderTrial {
    pub order: usize,
    /// The loop with the plant is stable (pole modulus < 1 - 1e-10); None
    /// when not tested ([`ReductionCriterion::every_pole`]).
    pub stable: Option<bool>,
    pub pole_max: Option<f64>,
    /// max over the design's LP rows of (s - d)/(b - d); None (infinite)
    /// when unstable or a hard row is violated by more than 1e-9, or not
    /// computed (an order found failing early, without `every_pole`).
    pub gamma_equivalent: Option<f64>,
    /// stable and gamma_equivalent <= the criterion's threshold.
    pub meets: bool,
}

/// The outcome of [`reduce`].
#[derive(Debug, Clone)]
pub struct Reduction {
    /// The order of the controller reduced.
    pub full_order: usize,
    /// 1 when gamma <= 1, else `(1 + tol) gamma`.
    pub threshold: f64,
    /// Every order tried, ascending from n_u, up to the first that meets
    /// the criterion (the full controller last when no reduced one does).
    pub orders: Vec<OrderTrial>,
    /// The smallest order meeting the criterion; the full order when none
    /// does.
    pub reduced_order: usize,
    /// Its gamma-equivalent.
    pub reduced_gamma: Option<f64>,
    /// The reduced controller.
    pub controller: StateSpace,
    /// Its loop's step responses `[pair index][k]` (Markov parameters).
    pub responses: Vec<Vec<f64>>,
    /// The split and balanced controller every order was built from
    /// ([`ReducibleController::at_order`] gives any other).
    pub prepared: ReducibleController,
}

impl Reduction {
    /// Of C_s, descending, including the ones zero to machine precision.
    pub fn hankel_singular_values(&self) -> &[f64] {
        &self.prepared.balanced.hankel_singular_values
    }

    /// n_u: the modes kept exactly.
    pub fn unstable_order(&self) -> usize {
        self.prepared.unstable_order()
    }

    /// The relative residual of the two Lyapunov equations solved.
    pub fn lyapunov_residual(&self) -> f64 {
        self.prepared.balanced.lyapunov_residual
    }
}

/// docs/conventions.md §8's criterion: for r = n_u, n_u + 1, ... the first order
/// whose loop is stable with gamma-equivalent <= [`ReductionCriterion::threshold`].
/// Each order costs one closed loop of order n + r: its eigenvalues and
/// Markov parameters to max(3N, last constrained sample).
///
/// The full order is C itself, not its balanced realization: C_s
/// unreduced is C_s, and balancing it is ill-conditioned when its smallest
/// Hankel singular values are near the [`balanced::ZERO_HSV`] cut (a
/// transformation scaled by sigma^(-1/2)), which moved the full order's
/// gamma-equivalent by 1e-7 relative and could make a hard row miss its
/// 1e-9: the reported reduced_gamma then was not the returned controller's.
pub fn reduce(c: &StateSpace, criterion: &ReductionCriterion) -> Result<Reduction, CoreError> {
    let prepared = ReducibleController::new(c)?;
    let mut orders = Vec::new();
    let mut found = None;
    let below_full = prepared.max_order().min(c.order().saturating_sub(1));
    let by_k = criterion.rows_by_sample();
    for r in prepared.unstable_order()..=below_full {
        let sys = prepared.at_order(r)?;
        let (trial, responses) = criterion.trial_with(&sys, &by_k)?;
        let meets = trial.meets;
        orders.push(trial);
        if meets {
            found = Some((sys, responses));
            break;
        }
    }
    let (controller, responses) = match found {
        Some(f) => f,
        None => {
            // no reduced controller meets it: the full one is the answer
            let (trial, responses) = criterion.trial_with(c, &by_k)?;
            orders.push(trial);
            (c.clone(), responses)
        }
    };
    let last = orders.last().expect("at least one order is tried");
    Ok(Reduction {
        prepared,
        full_order: c.order(),
        threshold: criterion.threshold(),
        reduced_order: controller.order(),
        reduced_gamma: last.gamma_equivalent,
        orders,
        controller,
        responses,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::controller::Controller;
    use crate::core::plant::{MassSpringParameters, Plant, thesis_tank};
    use crate::core::qparam::{Stabilizer, StabilizerKind};
    use nalgebra::Complex;
    use proptest::prelude::*;

    #[test]
    fn coarse_to_fine_visits_every_index_once() {
        for n in [0, 1, 5, 64, 65, 1001] {
            let mut v: Vec<usize> = coarse_to_fine(n).collect();
            assert_eq!(v[..n.min(1)], [0][..n.min(1)]);
            v.sort();
            assert_eq!(v, (0..n).collect::<Vec<_>>());
        }
    }

    fn mass_spring() -> GeneralizedPlant {
        GeneralizedPlant::rejection(
            &Plant::mass_spring(&MassSpringParameters::thesis(), 0.05).unwrap(),
        )
    }

    /// An LP-shaped controller (2-14) on one of the thesis plants.
    fn controller(tank: bool, q: &[f64]) -> StateSpace {
        let g = if tank { thesis_tank() } else { mass_spring() };
        let s = Stabilizer::new(&g, StabilizerKind::Dlqr).unwrap();
        Controller::recover(&g, &s, q).sys
    }

    /// Points on and off the unit circle, away from z = 1.
    fn points() -> Vec<Complex<f64>> {
        let mut v = Vec::new();
        for (r, k) in [(1.0, 7), (0.6, 5), (1.7, 5)] {
            for i in 0..k {
                let th = 0.1 + 3.0 * i as f64 / k as f64;
                v.push(Complex::from_polar(r, th));
            }
        }
        v
    }

    fn rel(a: Complex<f64>, b: Complex<f64>) -> f64 {
        (a - b).norm() / b.norm().max(1.0)
    }

    proptest! {
        #![proptest_config(crate::testing::seeded(24))]
        /// C_u + C_s equals C at points on and off the unit circle (1e-9),
        /// the Gramians solve their Lyapunov equations (1e-10 relative),
        /// the reduced C_s at its full order equals C_s (1e-9) and every
        /// reduced C_s matches C_s at z = 1 (1e-9).
        #[test]
        fn split_balance_and_residualize(
            tank in any::<bool>(),
            q in proptest::collection::vec(-2.0f64..2.0, 1..20),
        ) {
            let c = controller(tank, &q);
            let prepared = ReducibleController::new(&c).unwrap();
            prop_assert!(prepared.balanced.lyapunov_residual < 1e-10,
                "residual {}", prepared.balanced.lyapunov_residual);
            let sum = parallel(&prepared.split.slow, &prepared.split.stable);
            for z in points() {
                prop_assert!(rel(sum.eval_siso(z), c.eval_siso(z)) < 1e-9, "split at {z}");
            }
            let cs = &prepared.split.stable;
            let bal = &prepared.balanced.sys;
            for z in points() {
                prop_assert!(rel(bal.eval_siso(z), cs.eval_siso(z)) < 1e-9, "balanced at {z}");
            }
            let one = Complex::new(1.0, 0.0);
            let dc = cs.eval_siso(one);
            for r in 0..=bal.order() {
                let red = balanced::residualize(bal, r).unwrap();
                prop_assert_eq!(red.order(), r);
                prop_assert!(rel(red.eval_siso(one), dc) < 1e-9, "order {r} at z = 1");
            }
            let full = prepared.at_order(prepared.max_order()).unwrap();
            for z in points() {
                prop_assert!(rel(full.eval_siso(z), c.eval_siso(z)) < 1e-9);
            }
        }

        /// Hankel singular values do not depend on the state coordinates
        /// (1e-8 of the largest).
        #[test]
        fn hankel_values_are_invariant(
            tank in any::<bool>(),
            q in proptest::collection::vec(-2.0f64..2.0, 1..12),
            t in proptest::collection::vec(-0.4f64..0.4, 64..65),
        ) {
            let c = controller(tank, &q);
            let n = c.order();
            let tm = DMatrix::from_fn(n, n, |i, j| t[(i * 7 + j * 3) % t.len()]) + DMatrix::identity(n, n);
            let ti = tm.clone().try_inverse().unwrap();
            let moved = StateSpace::new(&tm * &c.a * &ti, &tm * &c.b, &c.c * &ti, c.d.clone()).unwrap();
            let s1 = ReducibleController::new(&c).unwrap().balanced.hankel_singular_values;
            let s2 = ReducibleController::new(&moved).unwrap().balanced.hankel_singular_values;
            prop_assert_eq!(s1.len(), s2.len());
            let top = s1[0].max(1e-300);
            for (a, b) in s1.iter().zip(&s2) {
                prop_assert!((a - b).abs() <= 1e-8 * top, "{a} vs {b}");
            }
        }
    }

    /// Edge cases: every mode slow (C_s is D alone), and no input (no
    /// state reachable: C_s reduces to D at every order).
    #[test]
    fn empty_stable_parts_reduce_to_d() {
        let one = |v: f64| DMatrix::from_element(1, 1, v);
        let slow = StateSpace::new(one(1.0), one(0.5), one(2.0), one(0.1)).unwrap();
        let p = ReducibleController::new(&slow).unwrap();
        assert_eq!((p.unstable_order(), p.max_order()), (1, 1));
        assert!(p.balanced.hankel_singular_values.is_empty());
        let z = Complex::new(0.3, 0.8);
        assert!(rel(p.at_order(1).unwrap().eval_siso(z), slow.eval_siso(z)) < 1e-12);
        let unreachable = StateSpace::new(
            DMatrix::from_row_slice(2, 2, &[0.5, 0.1, 0.0, 0.2]),
            DMatrix::zeros(2, 1),
            DMatrix::from_row_slice(1, 2, &[1.0, 1.0]),
            one(0.7),
        )
        .unwrap();
        let p = ReducibleController::new(&unreachable).unwrap();
        assert_eq!(p.balanced.hankel_singular_values, vec![0.0, 0.0]);
        assert_eq!(p.max_order(), 0);
        assert!(rel(p.at_order(0).unwrap().eval_siso(z), Complex::new(0.7, 0.0)) < 1e-15);
    }

    /// A hand-made system with a known split: an integrator-like pole
    /// 1.00025 (kept exactly), a marginal one at -1 and stable ones.
    #[test]
    fn slow_modes_are_kept_exactly() {
        let a = DMatrix::from_row_slice(
            4,
            4,
            &[
                1.00025, 0.3, 0.0, 0.1, 0.0, 0.5, 0.2, 0.0, 0.0, 0.0, -1.0, 0.4, 0.0, 0.0, 0.0, 0.2,
            ],
        );
        let b = DMatrix::from_row_slice(4, 1, &[1.0, 0.5, -0.3, 1.0]);
        let c = DMatrix::from_row_slice(1, 4, &[0.7, 1.0, 0.2, -0.5]);
        let g = StateSpace::new(a, b, c, DMatrix::from_element(1, 1, 0.3)).unwrap();
        let p = ReducibleController::new(&g).unwrap();
        assert_eq!(p.unstable_order(), 2);
        let mut slow: Vec<f64> = crate::core::lti::eigenvalues(&p.split.slow.a)
            .iter()
            .map(|l| l.re)
            .collect();
        slow.sort_by(f64::total_cmp);
        assert!((slow[0] + 1.0).abs() < 1e-12 && (slow[1] - 1.00025).abs() < 1e-12);
        assert_eq!(p.split.slow.d[(0, 0)], 0.0);
        assert_eq!(p.split.stable.d[(0, 0)], 0.3);
    }
}
