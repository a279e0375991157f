//! Classical controllers evaluated on the same plant and bounds as the LP
//! designs: closed-loop stability and the gamma-equivalent, the smallest
//! gamma for which the controller's responses meet d + gamma (b - d) on
//! every row the LP would hold.

use nalgebra::{Complex, DMatrix};

use super::CoreError;
use super::bounds::{PairBounds, SampleBound, Side};
use super::controller::{Controller, closed_loop_matrix, closed_loop_system, simulate_steps};
use super::lp::SteadyState;
use super::lti::{StateSpace, cumulative, spectral_radius};
use super::plant::GeneralizedPlant;
use super::riccati::{ackermann, dlqr};

/// How a gain of [`state_feedback`] is chosen.
#[derive(Debug, Clone, PartialEq)]
pub enum GainChoice {
    /// Pole placement (Ackermann) at these z-plane poles, complex ones in
    /// conjugate pairs.
    Poles(Vec<Complex<f64>>),
    /// dlqr with identity state weight and unit input weight.
    Dlqr,
}

/// The gains of an observer-based state feedback (thesis 3.2.2).
#[derive(Debug, Clone)]
pub struct StateFeedbackGains {
    /// State feedback L (1 x n).
    pub l: DMatrix<f64>,
    /// Integral gain Li (None without integral action).
    pub li: Option<f64>,
    /// Observer gain K (n x 1).
    pub k: DMatrix<f64>,
}

/// Gains of an observer-based state feedback with integral action, thesis
/// section 3.2.2, in discrete time at the plant's sample time h.
///
/// Plant `x+ = A x + B v, y = C x` (A n x n, B = -Bu the plant's own input
/// matrix, C = Cy). The thesis's integrator `dx_i/dt = -y` (3-11) becomes
/// `x_i+ = x_i - h y` (forward Euler), and `v = -L x̂ - Li x_i` (3-12). L
/// and Li are chosen together on the augmented pair
/// `A_a = [A 0; -h C 1]`, `B_a = [B; 0]` (n + 1 poles of `A_a - B_a [L Li]`)
/// — the thesis picks L by `place` and sets Li by hand; placing the
/// augmented loop fixes both at once. K places `A - K C` (n poles) by
/// duality. Without integral action L alone places `A - B L` (n poles).
pub fn state_feedback_gains(
    g: &GeneralizedPlant,
    state: &GainChoice,
    observer: &GainChoice,
    integral: bool,
) -> Result<StateFeedbackGains, CoreError> {
    let n = g.order();
    let b = -&g.bu;
    let (aa, ba) = if integral {
        let mut aa = DMatrix::zeros(n + 1, n + 1);
        aa.view_mut((0, 0), (n, n)).copy_from(&g.a);
        let hc = &g.cy * (-g.sample_time);
        aa.view_mut((n, 0), (1, n)).copy_from(&hc);
        aa[(n, n)] = 1.0;
        let mut ba = DMatrix::zeros(n + 1, 1);
        ba.view_mut((0, 0), (n, 1)).copy_from(&b);
        (aa, ba)
    } else {
        (g.a.clone(), b.clone())
    };
    let na = aa.nrows();
    let la = match state {
        GainChoice::Poles(p) => ackermann(&aa, &ba, p)?,
        GainChoice::Dlqr => dlqr(
            &aa,
            &ba,
            &DMatrix::identity(na, na),
            &DMatrix::identity(1, 1),
        )?,
    };
    let kt = match observer {
        GainChoice::Poles(p) => ackermann(&g.a.transpose(), &g.cy.transpose(), p)?,
        GainChoice::Dlqr => dlqr(
            &g.a.transpose(),
            &g.cy.transpose(),
            &DMatrix::identity(n, n),
            &DMatrix::identity(1, 1),
        )?,
    };
    Ok(StateFeedbackGains {
        l: la.columns(0, n).into_owned(),
        li: integral.then(|| la[(0, n)]),
        k: kt.transpose(),
    })
}

/// The controller of [`state_feedback_gains`] in this tool's convention
/// (input y_meas + n, output u, plant input d - u, so u = -v), thesis
/// (3-13)/(3-14) in discrete time: states [x̂; x_i],
///
/// `x̂+ = (A - B L - K C) x̂ - B Li x_i + K y`, `x_i+ = x_i - h y`,
/// `u = L x̂ + Li x_i`  (D = 0: the observer is a predictor).
pub fn state_feedback(g: &GeneralizedPlant, gains: &StateFeedbackGains) -> StateSpace {
    let n = g.order();
    let b = -&g.bu;
    let ni = usize::from(gains.li.is_some());
    let mut a = DMatrix::zeros(n + ni, n + ni);
    let ao = &g.a - &b * &gains.l - &gains.k * &g.cy;
    a.view_mut((0, 0), (n, n)).copy_from(&ao);
    let mut bc = DMatrix::zeros(n + ni, 1);
    bc.view_mut((0, 0), (n, 1)).copy_from(&gains.k);
    let mut c = DMatrix::zeros(1, n + ni);
    c.view_mut((0, 0), (1, n)).copy_from(&gains.l);
    if let Some(li) = gains.li {
        a.view_mut((0, n), (n, 1)).copy_from(&(&b * (-li)));
        a[(n, n)] = 1.0;
        bc[(n, 0)] = -g.sample_time;
        c[(0, n)] = li;
    }
    StateSpace::new(a, bc, c, DMatrix::zeros(1, 1)).expect("consistent sizes")
}

/// Continuous-time poles mapped to the z-plane at sample time h: z = e^{s h}.
pub fn poles_to_z(poles_s: &[Complex<f64>], h: f64) -> Vec<Complex<f64>> {
    poles_s.iter().map(|s| (s * h).exp()).collect()
}

/// A discrete PID controller `u = C(z) y` on the measured output, with the
/// integrator by forward Euler and the derivative by a backward difference
/// at the sample time h:
///
/// `u(k) = kp y(k) + ki I(k) + kd (y(k) - y(k-1)) / h`,
/// `I(k+1) = I(k) + h y(k)`, so `C(z) = kp + ki h / (z - 1) + kd (z - 1) / (h z)`.
///
/// The plant input is d - u (docs/conventions.md §1), so positive gains are negative
/// feedback. States: \[I\] for PI, \[I, y(k-1)\] with a derivative term.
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
    let markov = markov_performance(plant, sys, bounds, horizon, mode)?;
    let c = as_controller(plant, sys);
    let samples = (3 * horizon).max(mode.last_sample(horizon)) + 1;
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
    let gamma_equivalent = if markov.stable {
        gamma_equivalent(bounds, &responses, &markov.finals, horizon, mode)
    } else {
        None
    };
    Ok(BaselineResult {
        pole_max: markov.pole_max,
        stable: markov.stable,
        gamma_equivalent,
        gamma_equivalent_markov: markov.gamma_equivalent,
        responses,
    })
}

/// A loop's performance from the closed loop's own realization alone:
/// its Markov parameters (step responses) and DC gains, no simulation.
#[derive(Debug, Clone)]
pub struct LoopPerformance {
    /// Largest closed-loop pole modulus (eigenvalues of the full
    /// closed-loop matrix).
    pub pole_max: f64,
    /// `pole_max < 1 - 1e-10`.
    pub stable: bool,
    /// As [`BaselineResult::gamma_equivalent`]; None when unstable.
    pub gamma_equivalent: Option<f64>,
    /// Step responses `[pair index][k]`, k = 0 ..= max(3N, last sample).
    pub responses: Vec<Vec<f64>>,
    /// Final values (closed-loop DC gains) per pair.
    pub finals: Vec<Option<f64>>,
}

/// [`LoopPerformance`] of `sys` (input y_meas + n, output u) on the
/// generalized plant against a design's expanded bounds.
pub fn markov_performance(
    plant: &GeneralizedPlant,
    sys: &StateSpace,
    bounds: &[PairBounds],
    horizon: usize,
    mode: SteadyState,
) -> Result<LoopPerformance, CoreError> {
    let (responses, finals, raw) = markov_responses(plant, sys, bounds, horizon, mode)?;
    let pole_max = loop_pole_max(plant, sys);
    let stable = pole_max < 1.0 - 1e-10;
    Ok(LoopPerformance {
        pole_max,
        stable,
        gamma_equivalent: if stable { raw } else { None },
        responses,
        finals,
    })
}

/// The largest pole modulus of the loop of `sys` with the plant
/// (eigenvalues of the full closed-loop matrix).
pub fn loop_pole_max(plant: &GeneralizedPlant, sys: &StateSpace) -> f64 {
    spectral_radius(&closed_loop_matrix(plant, &as_controller(plant, sys)))
}

/// `sys` as the controller of the plant's loop (no FIR taps).
pub(crate) fn as_controller(plant: &GeneralizedPlant, sys: &StateSpace) -> Controller {
    Controller {
        sys: sys.clone(),
        sample_time: plant.sample_time,
        q: Vec::new(),
    }
}

/// Step responses and final values of the loop of `sys` with the plant
/// from its closed loop's Markov parameters and DC gains, and the
/// gamma-equivalent they give (None when a hard row is violated or a final
/// value is missing) — without the stability test, which the caller makes.
#[allow(clippy::type_complexity)]
pub fn markov_responses(
    plant: &GeneralizedPlant,
    sys: &StateSpace,
    bounds: &[PairBounds],
    horizon: usize,
    mode: SteadyState,
) -> Result<(Vec<Vec<f64>>, Vec<Option<f64>>, Option<f64>), CoreError> {
    if sys.b.ncols() != plant.ny || sys.c.nrows() != plant.nu {
        return Err(CoreError::Dimension(format!(
            "a controller here has {} inputs (the measured outputs) and {} outputs (the actuators), got {} and {}",
            plant.ny,
            plant.nu,
            sys.b.ncols(),
            sys.c.nrows()
        )));
    }
    let c = as_controller(plant, sys);
    let last = mode.last_sample(horizon);
    let samples = (3 * horizon).max(last) + 1;
    let cl = closed_loop_system(plant, &c);
    let markov = cl.markov(samples);
    let responses: Vec<Vec<f64>> = bounds
        .iter()
        .map(|pb| {
            let h: Vec<f64> = markov
                .iter()
                .map(|m| m[(pb.pair.output, pb.pair.input)])
                .collect();
            cumulative(&h)
        })
        .collect();
    let dc = cl.dc_gain().ok();
    let finals: Vec<Option<f64>> = bounds
        .iter()
        .map(|pb| dc.as_ref().map(|d| d[(pb.pair.output, pb.pair.input)]))
        .collect();
    let raw = gamma_equivalent(bounds, &responses, &finals, horizon, mode);
    Ok((responses, finals, raw))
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
pub(crate) fn hard_ok(s: f64, r: &SampleBound) -> bool {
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

    fn mass_spring() -> GeneralizedPlant {
        use crate::core::plant::{MassSpringParameters, Plant};
        let p = Plant::mass_spring(&MassSpringParameters::thesis(), 0.05).unwrap();
        GeneralizedPlant::rejection(&p)
    }

    fn s_poles(p: &[(f64, f64)]) -> Vec<Complex<f64>> {
        p.iter()
            .flat_map(|&(re, im)| {
                if im == 0.0 {
                    vec![Complex::new(re, 0.0)]
                } else {
                    vec![Complex::new(re, im), Complex::new(re, -im)]
                }
            })
            .collect()
    }

    /// Sorted by (re, im) for a set comparison.
    fn sorted(mut v: Vec<Complex<f64>>) -> Vec<Complex<f64>> {
        v.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
        v
    }

    /// Separation principle: the closed loop of plant and observer-based
    /// state feedback with integral action has exactly the placed poles of
    /// [L Li] (n + 1) and of the observer (n) — computed from the full
    /// closed-loop matrix, independently of the gains' construction.
    #[test]
    fn state_feedback_closed_loop_poles_are_the_placed_ones() {
        let g = mass_spring();
        let h = g.sample_time;
        let state = poles_to_z(&s_poles(&[(-4.9, 5.0), (-14.0, 14.3), (-14.0, 0.0)]), h);
        let obs = poles_to_z(&s_poles(&[(-7.35, 7.5), (-21.0, 21.45)]), h);
        let gains = state_feedback_gains(
            &g,
            &GainChoice::Poles(state.clone()),
            &GainChoice::Poles(obs.clone()),
            true,
        )
        .unwrap();
        let sys = state_feedback(&g, &gains);
        assert_eq!(sys.order(), 5);
        let c = Controller {
            sys,
            sample_time: h,
            q: Vec::new(),
        };
        let got = sorted(crate::core::lti::eigenvalues(&closed_loop_matrix(&g, &c)));
        let want = sorted(state.into_iter().chain(obs).collect());
        assert_eq!(got.len(), want.len());
        for (a, b) in got.iter().zip(&want) {
            assert!((a - b).norm() < 1e-6, "{a} vs {b}");
        }
    }

    /// Integral action: a load step d is rejected fully (d->u -> 1, every
    /// d->y -> 0); without the integrator the mass-spring keeps an offset.
    #[test]
    fn integral_action_removes_the_steady_error_to_a_load_step() {
        let g = mass_spring();
        let h = g.sample_time;
        let dc = |integral: bool| {
            let state = if integral {
                s_poles(&[(-4.9, 5.0), (-14.0, 14.3), (-14.0, 0.0)])
            } else {
                s_poles(&[(-4.9, 5.0), (-14.0, 14.3)])
            };
            let gains = state_feedback_gains(
                &g,
                &GainChoice::Poles(poles_to_z(&state, h)),
                &GainChoice::Dlqr,
                integral,
            )
            .unwrap();
            let c = Controller {
                sys: state_feedback(&g, &gains),
                sample_time: h,
                q: Vec::new(),
            };
            assert!(spectral_radius(&closed_loop_matrix(&g, &c)) < 1.0);
            crate::core::controller::closed_loop_dc(&g, &c).unwrap()
        };
        let with = dc(true);
        assert!((with[(0, 0)] - 1.0).abs() < 1e-9, "d->u {}", with[(0, 0)]);
        assert!(with[(1, 0)].abs() < 1e-9 && with[(2, 0)].abs() < 1e-9);
        let without = dc(false);
        assert!(without[(2, 0)].abs() > 1e-3, "d->y1 {}", without[(2, 0)]);
    }

    /// dlqr for both gains gives a stable loop on the tank too.
    #[test]
    fn dlqr_state_feedback_stabilizes_the_tank() {
        let g = tank();
        let gains = state_feedback_gains(&g, &GainChoice::Dlqr, &GainChoice::Dlqr, true).unwrap();
        let r = evaluate(
            &g,
            &state_feedback(&g, &gains),
            &tank_bounds(25.0),
            49,
            SteadyState::Horizon,
        )
        .unwrap();
        assert!(r.stable && r.gamma_equivalent.is_some());
        let (a, b) = (
            r.gamma_equivalent.unwrap(),
            r.gamma_equivalent_markov.unwrap(),
        );
        assert!((a - b).abs() <= 1e-9 * a.abs().max(1.0), "{a} vs {b}");
    }

    #[test]
    fn a_wrong_pole_count_is_an_error() {
        let g = mass_spring();
        let four = GainChoice::Poles(vec![Complex::new(0.5, 0.0); 4]);
        // with the integrator, [L Li] needs 5 poles
        assert!(state_feedback_gains(&g, &four, &GainChoice::Dlqr, true).is_err());
        assert!(state_feedback_gains(&g, &four, &GainChoice::Dlqr, false).is_ok());
    }
}
