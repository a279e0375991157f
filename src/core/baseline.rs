//! Classical controllers evaluated on the same plant and bounds as the LP
//! designs: closed-loop stability and the gamma-equivalent, the smallest
//! gamma for which the controller's responses meet d + gamma (b - d) on
//! every row the LP would hold.

use nalgebra::DMatrix;

use super::CoreError;
use super::bounds::{PairBounds, SampleBound, Side};
use super::controller::{
    Controller, closed_loop_dc, closed_loop_matrix, closed_loop_system, simulate_steps,
};
use super::lp::SteadyState;
use super::lti::{StateSpace, cumulative, spectral_radius};
use super::plant::GeneralizedPlant;

/// A discrete PID controller `u = C(z) y` on the measured output, with the
/// integrator by forward Euler and the derivative by a backward difference
/// at the sample time h:
///
/// `u(k) = kp y(k) + ki I(k) + kd (y(k) - y(k-1)) / h`,
/// `I(k+1) = I(k) + h y(k)`, so `C(z) = kp + ki h / (z - 1) + kd (z - 1) / (h z)`.
///
/// The plant input is d - u (DESIGN.md §2), so positive gains are negative
/// feedback. States: [I] for PI, [I, y(k-1)] with a derivative term.
pub fn pid(kp: f64, ki: f64, kd: f64, h: f64) -> StateSpace {
    if kd == 0.0 {
        StateSpace::new(
            DMatrix::from_element(1, 1, 1.0),
            DMatrix::from_element(1, 1, h),
            DMatrix::from_element(1, 1, ki),
            DMatrix::from_element(1, 1, kp),
        )
        .expect("1x1 sizes")
    } else {
        StateSpace::new(
            DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 0.0]),
            DMatrix::from_row_slice(2, 1, &[h, 1.0]),
            DMatrix::from_row_slice(1, 2, &[ki, -kd / h]),
            DMatrix::from_element(1, 1, kp + kd / h),
        )
        .expect("2x2 sizes")
    }
}

/// A baseline controller's performance on a design's bounds.
#[derive(Debug, Clone)]
pub struct BaselineResult {
    /// Largest closed-loop pole modulus (the loop has no FIR shift register,
    /// so the full closed-loop matrix's eigenvalues are accurate).
    pub pole_max: f64,
    pub stable: bool,
    /// max over the LP's rows of (s - d) / (b - d); None when unstable (a
    /// number would mean nothing) or when a hard row (b = d) is violated.
    pub gamma_equivalent: Option<f64>,
    /// The same from the closed loop's Markov parameters instead of the
    /// time simulation (an independent computation of the responses).
    pub gamma_equivalent_markov: Option<f64>,
    /// Simulated responses `[pair index][k]`, k = 0 ..= samples - 1.
    pub responses: Vec<Vec<f64>>,
}

/// Evaluates `sys` (input y_meas + n, output u) on the generalized plant
/// against the expanded bounds of a design (`bounds`, horizon N, the
/// steady-state mode's tail and final rows included).
pub fn evaluate(
    plant: &GeneralizedPlant,
    sys: &StateSpace,
    bounds: &[PairBounds],
    horizon: usize,
    mode: SteadyState,
) -> Result<BaselineResult, CoreError> {
    if sys.b.ncols() != 1 || sys.c.nrows() != 1 {
        return Err(CoreError::Dimension(
            "a baseline controller has one input (y) and one output (u)".into(),
        ));
    }
    let c = Controller {
        sys: sys.clone(),
        sample_time: plant.sample_time,
        q: Vec::new(),
    };
    let acl = closed_loop_matrix(plant, &c);
    let pole_max = spectral_radius(&acl);
    let stable = pole_max < 1.0 - 1e-10;
    let last = mode.last_sample(horizon);
    let samples = (3 * horizon).max(last) + 1;
    let sim = simulate_steps(plant, &c, samples);
    let responses: Vec<Vec<f64>> = bounds
        .iter()
        .map(|pb| {
            sim[pb.pair.input]
                .iter()
                .map(|z| z[pb.pair.output])
                .collect()
        })
        .collect();
    // the closed loop's Markov parameters, from its own realization
    let cl = closed_loop_system(plant, &c);
    let markov = cl.markov(samples);
    let markov_steps: Vec<Vec<f64>> = bounds
        .iter()
        .map(|pb| {
            let h: Vec<f64> = markov
                .iter()
                .map(|m| m[(pb.pair.output, pb.pair.input)])
                .collect();
            cumulative(&h)
        })
        .collect();
    let dc = closed_loop_dc(plant, &c);
    let finals: Vec<Option<f64>> = bounds
        .iter()
        .map(|pb| dc.as_ref().map(|d| d[(pb.pair.output, pb.pair.input)]))
        .collect();
    let ge = |resp: &[Vec<f64>]| gamma_equivalent(bounds, resp, &finals, horizon, mode);
    Ok(BaselineResult {
        pole_max,
        stable,
        gamma_equivalent: if stable { ge(&responses) } else { None },
        gamma_equivalent_markov: if stable { ge(&markov_steps) } else { None },
        responses,
    })
}

/// max over rows of (s - d) / (b - d): the rows on 0..=N, and with
/// `final`/`held` the bounds at N on the final value and (held) on
/// N+1..=tail. None when a hard row is violated (by more than 1e-9).
fn gamma_equivalent(
    bounds: &[PairBounds],
    responses: &[Vec<f64>],
    finals: &[Option<f64>],
    horizon: usize,
    mode: SteadyState,
) -> Option<f64> {
    let mut worst = f64::NEG_INFINITY;
    // false when a hard row is violated
    let mut row = |s: f64, r: &SampleBound| -> bool {
        if r.bound == r.desired {
            return hard_ok(s, r);
        }
        worst = worst.max((s - r.desired) / (r.bound - r.desired));
        true
    };
    for ((pb, resp), fv) in bounds.iter().zip(responses).zip(finals) {
        for r in &pb.rows {
            if !row(resp[r.k], r) {
                return None;
            }
        }
        if mode != SteadyState::Horizon {
            let fv = (*fv)?;
            for r in &pb.at_horizon {
                if !row(fv, r) {
                    return None;
                }
            }
        }
        if let SteadyState::Held { .. } = mode {
            for &s in &resp[horizon + 1..=mode.last_sample(horizon)] {
                for r in &pb.at_horizon {
                    if !row(s, r) {
                        return None;
                    }
                }
            }
        }
    }
    worst.is_finite().then_some(worst)
}

/// A hard row (b = d) is met when the response is on its side of d.
fn hard_ok(s: f64, r: &SampleBound) -> bool {
    let tol = 1e-9 * r.desired.abs().max(1.0);
    match r.side {
        Side::Upper => s <= r.desired + tol,
        Side::Lower => s >= r.desired - tol,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::bounds::{BoundSpec, Pair, Settling};

    fn tank() -> GeneralizedPlant {
        crate::core::plant::thesis_tank()
    }

    fn tank_bounds(settle: f64) -> Vec<PairBounds> {
        let rej = |lim: f64| BoundSpec::Reject {
            desired: 0.0,
            limit: lim,
            settling: Some(Settling {
                settle_time: settle,
                steady_error: 0.01,
            }),
        };
        [
            (
                Pair {
                    output: 0,
                    input: 0,
                },
                BoundSpec::Action {
                    desired: 1.0,
                    upper: Some(2.0),
                    lower: None,
                },
            ),
            (
                Pair {
                    output: 0,
                    input: 1,
                },
                BoundSpec::Action {
                    desired: 0.5,
                    upper: Some(1.5),
                    lower: Some(-0.5),
                },
            ),
            (
                Pair {
                    output: 1,
                    input: 0,
                },
                rej(1.0),
            ),
            (
                Pair {
                    output: 1,
                    input: 1,
                },
                rej(2.0),
            ),
        ]
        .iter()
        .map(|(p, b)| b.expand(*p, 49, 1.0))
        .collect()
    }

    /// The thesis PI (kp = 2, ki = 0.2) on the tank: stable, and its
    /// gamma-equivalent from the simulation equals the one from the closed
    /// loop's Markov parameters. It settles in about 40 s (thesis 3.1.2):
    /// with the band from 25 s it misses the bounds, from 45 s it has a
    /// smaller gamma.
    #[test]
    fn thesis_pi_on_the_tank_is_stable_and_its_gamma_agrees_two_ways() {
        let g = tank();
        let pi = pid(2.0, 0.2, 0.0, 1.0);
        let r25 = evaluate(&g, &pi, &tank_bounds(25.0), 49, SteadyState::Horizon).unwrap();
        assert!(r25.stable, "pole {}", r25.pole_max);
        let (a, b) = (
            r25.gamma_equivalent.unwrap(),
            r25.gamma_equivalent_markov.unwrap(),
        );
        assert!((a - b).abs() <= 1e-9 * a.abs().max(1.0), "{a} vs {b}");
        let r45 = evaluate(&g, &pi, &tank_bounds(45.0), 49, SteadyState::Horizon).unwrap();
        let g45 = r45.gamma_equivalent.unwrap();
        assert!(a > 1.0, "the PI meets the 25 s specification: {a}");
        assert!(g45 < a, "a later band cannot be harder: {g45} vs {a}");
        // the integrator: the final value of d->y is 0, of d->u is 1
        let last = r25.responses[2].len() - 1;
        assert!(r25.responses[2][last].abs() < 0.05);
    }

    #[test]
    fn an_unstable_baseline_is_reported_as_such() {
        let g = tank();
        // a large negative gain destabilizes the loop
        let bad = pid(-40.0, 0.0, 0.0, 1.0);
        let r = evaluate(&g, &bad, &tank_bounds(25.0), 49, SteadyState::Horizon).unwrap();
        assert!(!r.stable && r.pole_max >= 1.0);
        assert_eq!(r.gamma_equivalent, None);
    }
}
