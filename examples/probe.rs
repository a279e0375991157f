use qsweep::core::bounds::*;
use qsweep::core::design::*;
use qsweep::core::lp::SteadyState;
use qsweep::core::lti::TransferFunction;
use qsweep::core::plant::*;
use qsweep::core::qparam::StabilizerKind;

fn rej(d: f64, lim: f64, ts: f64) -> BoundSpec {
    BoundSpec::Reject { desired: d, limit: lim, settling: Some(Settling { settle_time: ts, steady_error: 0.01 }) }
}
fn main() {
    let tf = TransferFunction { num: vec![0.030, 0.026], den: vec![1.0, -1.65, 0.68] };
    let tank = Plant::from_transfer_function(&tf, TimeDomain::Discrete, 1.0, "y".into()).unwrap();
    let ms = Plant::mass_spring(&MassSpringParameters::thesis(), 0.05).unwrap();
    for mode in [SteadyState::Horizon, SteadyState::Final, SteadyState::Held { tail_samples: 147 }] {
        for (m, stab) in [(15usize, StabilizerKind::Dlqr), (49, StabilizerKind::Dlqr), (49, StabilizerKind::None), (mode.limit_order(49), StabilizerKind::Dlqr), (mode.limit_order(49), StabilizerKind::None)] {
            let pt = DesignPoint { horizon: 49, q_order: m, steady_state: mode, bounds: vec![
                (Pair { output: 0, input: 0 }, BoundSpec::Action { desired: 1.0, upper: Some(2.0), lower: None }),
                (Pair { output: 0, input: 1 }, BoundSpec::Action { desired: 0.5, upper: Some(1.5), lower: Some(-0.5) }),
                (Pair { output: 1, input: 0 }, rej(0.0, 1.0, 25.0)),
                (Pair { output: 1, input: 1 }, rej(0.0, 2.0, 25.0)),
            ]};
            let prep = PreparedPlant::new(&tank, stab.clone(), PreparedPlant::samples_needed(49, mode)).unwrap();
            let r = solve_design(&prep, &pt).unwrap();
            let v = verify(&prep, &pt, &r).unwrap();
            println!("tank {:?} m={} {:?}: {} gamma={:?} it={} binding={:?} err={:e} pole={} tail_ok={} order={}", mode, m, stab.name(), r.status, r.gamma, r.iterations, r.binding(), v.max_prediction_error, v.poles.max_modulus, v.tail_ok, v.controller.order());
        }
    }
    for mode in [SteadyState::Horizon, SteadyState::Final, SteadyState::Held { tail_samples: 57 }] {
        for m in [8usize, 19, mode.limit_order(19)] {
            let pt = DesignPoint { horizon: 19, q_order: m, steady_state: mode, bounds: vec![
                (Pair { output: 0, input: 0 }, BoundSpec::Action { desired: 1.0, upper: Some(4.0), lower: Some(-4.0) }),
                (Pair { output: 0, input: 1 }, BoundSpec::Action { desired: 0.0, upper: Some(4.0), lower: Some(-4.0) }),
                (Pair { output: 1, input: 0 }, rej(0.0, 3.0, 0.8)),
                (Pair { output: 1, input: 1 }, rej(-1.0, 3.0, 0.8)),
                (Pair { output: 2, input: 0 }, rej(0.0, 3.0, 0.8)),
                (Pair { output: 2, input: 1 }, rej(0.0, 3.0, 0.8)),
            ]};
            let prep = PreparedPlant::new(&ms, StabilizerKind::Dlqr, PreparedPlant::samples_needed(19, mode)).unwrap();
            let t = std::time::Instant::now();
            let r = solve_design(&prep, &pt).unwrap();
            let el = t.elapsed();
            let v = verify(&prep, &pt, &r).unwrap();
            println!("mass {:?} m={}: {} gamma={:?} it={} {:?} binding={:?} err={:e} pole={} tail_ok={} order={}", mode, m, r.status, r.gamma, r.iterations, el, r.binding(), v.max_prediction_error, v.poles.max_modulus, v.tail_ok, v.controller.order());
        }
    }
}
