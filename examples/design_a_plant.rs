//! qsweep as a library: design the controllers of a plant written in Rust
//! code, no sweep file involved.
//!
//! The plant is a DC motor's position, `G(s) = 1/(s (s + 1))` (x = [angle,
//! speed], input the torque, output the angle, measured), sampled at
//! h = 0.1 s. The bounds: after a unit load step d on the motor's input
//! the angle stays within ±0.2 and settles to ±2 % within 0.6 s, while the
//! torque u takes over the load (to 1) within [-1.6, 1.6]; a unit step n on
//! the angle sensor is removed from the measured angle (within ±2, to ±2 %
//! within 0.6 s).
//! For each Q order the example prints gamma (<= 1: every bound met), and
//! then the limit of performance gamma_limit (no controller of any order
//! does better); for the last design it recovers the controller and checks
//! the LP's predicted response against a time simulation.
//!
//! `cargo run --release --example design_a_plant`

use nalgebra::DMatrix;

use qsweep::core::bounds::{BoundSpec, Pair, Settling};
use qsweep::core::design::{
    DesignPoint, PreparedPlant, SolveOptions, Solver, limit_gamma, solve_design, verify,
};
use qsweep::core::lp::SteadyState;
use qsweep::core::lti::StateSpace;
use qsweep::core::plant::{ChannelNames, Plant, TimeDomain};
use qsweep::core::qparam::StabilizerKind;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let motor = StateSpace::new(
        DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, -1.0]),
        DMatrix::from_row_slice(2, 1, &[0.0, 1.0]),
        DMatrix::from_row_slice(1, 2, &[1.0, 0.0]),
        DMatrix::zeros(1, 1),
    )?;
    let plant = Plant::from_state_space(
        motor,
        TimeDomain::Continuous,
        0.1,
        vec!["angle".into()],
        vec![0],
    )?;
    let (horizon, mode) = (30, SteadyState::Held { tail_samples: 90 });
    let prep = PreparedPlant::new(
        &plant,
        StabilizerKind::Dlqr,
        PreparedPlant::samples_needed(horizon, mode),
    )?;
    // channel names of the rejection configuration: inputs d, n; outputs u, angle
    let names = ChannelNames::rejection(1, 1, &["angle".to_string()]);
    let pair = |label: &str| Pair::parse(label, &names).expect("a pair of this plant");
    let settling = Some(Settling {
        settle_time: 0.6,
        steady_error: 0.02,
    });
    let mut bounds = vec![
        (
            pair("d->u"),
            BoundSpec::Action {
                desired: 1.0,
                upper: Some(1.6),
                lower: Some(-1.6),
            },
        ),
        (
            pair("d->angle"),
            BoundSpec::Reject {
                desired: 0.0,
                limit: 0.2,
                settling,
            },
        ),
        (
            pair("n->angle"),
            BoundSpec::Reject {
                desired: 0.0,
                limit: 2.0,
                settling,
            },
        ),
    ];
    bounds.sort_by_key(|b| b.0);
    let point = |q_order| DesignPoint {
        horizon,
        q_order,
        steady_state: mode,
        bounds: bounds.clone(),
        then: None,
        peaks: Vec::new(),
        frequency_grid: Default::default(),
    };
    let opts = SolveOptions::new(Solver::Fast);
    let mut last = None;
    for q_order in [2, 5, 10, 20] {
        let r = solve_design(&prep, &point(q_order), &opts)?;
        println!(
            "Q order {q_order:2}: {:?}, gamma = {:.6} (bounds {})",
            r.status,
            r.gamma.unwrap_or(f64::NAN),
            if r.feasible { "met" } else { "not met" }
        );
        last = Some((q_order, r));
    }
    let limit = limit_gamma(&prep, point(0), Solver::Fast);
    println!("gamma_limit = {limit:.6?} (no controller of any order does better)");
    let (q_order, r) = last.expect("a design");
    let v = verify(&prep, &point(q_order), &r).expect("a solved design");
    println!(
        "Q order {q_order}: controller order {}, closed-loop poles within |z| <= {:.4}, \
         simulation vs LP prediction: max |error| = {:.1e}",
        v.controller.order(),
        v.poles.max_modulus,
        v.max_prediction_error
    );
    Ok(())
}
