//! Invariants on random stable and unstable plants (proptest): gamma is
//! non-increasing in the Q order, constant from m* on, and at m* the same
//! for every stabilizer (docs/conventions.md §6).

use nalgebra::Complex;
mod common;

use common::{num_den, plant, pole};

use proptest::prelude::*;
use std::sync::atomic::AtomicBool;

use qsweep::batch::frontier::{self, FrontierSpec};
use qsweep::batch::grid::Grid;
use qsweep::core::bounds::{BoundSpec, FrequencyGrid, Pair, Settling};
use qsweep::core::design::{
    DesignPoint, PreparedPlant, SolveOptions, Solver, reduce_design, reduction_criterion,
    solve_design,
};
use qsweep::core::lp::{SolveStatus, SteadyState};
use qsweep::core::plant::Plant;
use qsweep::core::qparam::StabilizerKind;
use qsweep::spec::DesignSpec;

const N: usize = 12;

fn point(m: usize, mode: SteadyState) -> DesignPoint {
    point_with(m, mode, 6.0, 0.05, 3.0)
}

fn point_with(m: usize, mode: SteadyState, settle: f64, err: f64, act: f64) -> DesignPoint {
    let rej = |d: f64| BoundSpec::Reject {
        desired: d,
        limit: 2.0,
        settling: Some(Settling {
            settle_time: settle,
            steady_error: err,
        }),
    };
    DesignPoint {
        horizon: N,
        q_order: m,
        steady_state: mode,
        then: None,
        bounds: vec![
            (
                Pair {
                    output: 0,
                    input: 0,
                },
                BoundSpec::Action {
                    desired: 1.0,
                    upper: Some(act),
                    lower: Some(-act),
                },
            ),
            (
                Pair {
                    output: 0,
                    input: 1,
                },
                BoundSpec::Action {
                    desired: 0.0,
                    upper: Some(act),
                    lower: Some(-act),
                },
            ),
            (
                Pair {
                    output: 1,
                    input: 0,
                },
                rej(0.0),
            ),
            (
                Pair {
                    output: 1,
                    input: 1,
                },
                rej(0.0),
            ),
        ],
        peaks: Vec::new(),
        frequency_grid: FrequencyGrid::default(),
    }
}

fn gamma(p: &Plant, kind: &StabilizerKind, m: usize, mode: SteadyState) -> Option<f64> {
    let prep = PreparedPlant::new(p, kind.clone(), mode.last_sample(N) + 1).ok()?;
    let r = solve_design(&prep, &point(m, mode), &SolveOptions::reference()).ok()?;
    (r.status == SolveStatus::Solved).then_some(r.gamma?)
}

/// The steady-state modes by index: horizon, final, held (tail 3N).
fn mode_of(pick: usize) -> SteadyState {
    match pick {
        0 => SteadyState::Horizon,
        1 => SteadyState::Final,
        _ => SteadyState::Held {
            tail_samples: 3 * N,
        },
    }
}

proptest! {
    #![proptest_config(common::seeded(24))]
    /// The fast path (dense interior point, dual correction, polish, the
    /// screened `held` tail, clarabel on anything else) against clarabel on
    /// random stable and unstable plants, every steady-state mode and Q
    /// orders up to m* + 1: the same status, gamma within 1e-7.
    #[test]
    fn fast_path_agrees_with_clarabel(
        poles in proptest::collection::vec(pole(), 1..3),
        zero in -0.9f64..0.9,
        gain in 0.2f64..3.0,
        mode_pick in 0usize..3,
    ) {
        let p = plant(&poles, zero, gain);
        let mode = mode_of(mode_pick);
        for m in [1, 4, N / 2, N, mode.limit_order(N) + 1] {
            let prep = PreparedPlant::new(&p, StabilizerKind::Dlqr, mode.last_sample(N) + 1);
            prop_assume!(prep.is_ok());
            let prep = prep.unwrap();
            let reference = solve_design(&prep, &point(m, mode), &SolveOptions::reference()).unwrap();
            let fast = solve_design(&prep, &point(m, mode), &SolveOptions::new(Solver::Fast)).unwrap();
            prop_assert_eq!(fast.status, reference.status, "m = {}, {:?}", m, mode);
            if let (Some(a), Some(b)) = (fast.gamma, reference.gamma) {
                prop_assert!((a - b).abs() <= 1e-7 * b.abs().max(1.0),
                    "m = {}, {:?}: fast {} vs clarabel {}", m, mode, a, b);
            }
        }
    }

    #[test]
    fn gamma_monotone_in_q_order_and_invariant_at_the_limit(
        poles in proptest::collection::vec(pole(), 1..3),
        zero in -0.9f64..0.9,
        gain in 0.2f64..3.0,
        mode_pick in 0usize..2,
    ) {
        let p = plant(&poles, zero, gain);
        let mode = mode_of(mode_pick);
        let m_star = mode.limit_order(N);
        let g: Vec<Option<f64>> = (0..=m_star + 2).map(|m| gamma(&p, &StabilizerKind::Dlqr, m, mode)).collect();
        prop_assume!(g.iter().all(|x| x.is_some()));
        let g: Vec<f64> = g.into_iter().map(|x| x.unwrap()).collect();
        for m in 1..g.len() {
            prop_assert!(g[m] <= g[m - 1] + 1e-7 * g[m - 1].abs().max(1.0),
                "gamma rises from m = {} ({}) to {} ({})", m - 1, g[m - 1], m, g[m]);
        }
        for m in m_star..g.len() {
            prop_assert!((g[m] - g[m_star]).abs() <= 1e-6 * g[m_star].abs().max(1.0),
                "gamma({m}) = {} differs from gamma(m*) = {}", g[m], g[m_star]);
        }
        // another stabilizer: poles placed at random-but-fixed stable spots
        let n = p.sys.order();
        let place = StabilizerKind::Place {
            state: (0..n).map(|i| Complex::new(0.2 + 0.15 * i as f64, 0.0)).collect(),
            observer: (0..n).map(|i| Complex::new(-0.3 + 0.2 * i as f64, 0.0)).collect(),
        };
        if let Some(gp) = gamma(&p, &place, m_star, mode) {
            prop_assert!((gp - g[m_star]).abs() <= 1e-6 * g[m_star].abs().max(1.0),
                "gamma_limit: dlqr {} vs place {gp}", g[m_star]);
        }
        let stable = poles.iter().all(|(r, i)| (r * r + i * i).sqrt() < 0.999);
        if stable && let Some(gn) = gamma(&p, &StabilizerKind::None, m_star, mode) {
            prop_assert!((gn - g[m_star]).abs() <= 1e-6 * g[m_star].abs().max(1.0),
                "gamma_limit: dlqr {} vs none {gn}", g[m_star]);
        }
    }
}

/// The smallest feasible settle sample in 1..=N (None when none is), by
/// brute force over every sample.
fn frontier(p: &Plant, m: usize, err: f64, act: f64) -> Option<usize> {
    let mode = SteadyState::Horizon;
    let prep = PreparedPlant::new(p, StabilizerKind::Dlqr, N + 1).ok()?;
    (1..=N).find(|k| {
        solve_design(
            &prep,
            &point_with(m, mode, *k as f64, err, act),
            &SolveOptions::reference(),
        )
        .map(|r| r.feasible)
        .unwrap_or(false)
    })
}

/// The sweep file of `plant(poles, zero, gain)` with `point_with`'s bounds,
/// a grid over steady error {0.1, 0.3}, actuator limit {2, 4}, Q order
/// {4, 10} and every settle time 1..=N, and a settle-time [frontier].
fn frontier_sweep(poles: &[(f64, f64)], zero: f64, gain: f64) -> DesignSpec {
    let (num, den) = num_den(poles, zero, gain);
    let list = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:?}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let text = format!(
        r#"name = "random"
[plant]
time = "discrete"
sample_time = 1.0
num = [{}]
den = [{}]
[design]
horizon = {N}
q_order = 4
stabilizer = "dlqr"
steady_state = "horizon"
[bounds]
"d->u" = {{ action = {{ desired = 1.0, upper = 2.0, lower = -2.0 }} }}
"n->u" = {{ action = {{ desired = 0.0, upper = 2.0, lower = -2.0 }} }}
"d->y" = {{ reject = {{ desired = 0.0, limit = 2.0, settle_time = 6.0, steady_error = 0.1 }} }}
"n->y" = {{ reject = {{ desired = 0.0, limit = 2.0, settle_time = 6.0, steady_error = 0.1 }} }}
[sweep]
settle_time = {{ start = 1, stop = {N}, step = 1 }}
steady_error = [0.1, 0.3]
actuator_limit = [2, 4]
q_order = [4, 10]
[frontier]
minimize = "settle_time"
"#,
        list(&num),
        list(&den)
    );
    DesignSpec::from_str(&text, "random.toml").unwrap()
}

proptest! {
    #![proptest_config(common::seeded(16))]
    /// The frontier code (brackets from the neighbours, bisection) finds
    /// what a brute force over every settle sample finds, and a looser
    /// actuator limit, a larger steady error or a higher Q order never
    /// needs a longer settling time.
    #[test]
    fn frontier_is_monotone_in_the_other_axes(
        poles in proptest::collection::vec(pole(), 1..3),
        zero in -0.9f64..0.9,
        gain in 0.2f64..3.0,
    ) {
        let p = plant(&poles, zero, gain);
        let spec = frontier_sweep(&poles, zero, gain);
        let grid = Grid::new(&spec, 1000).unwrap();
        let fs = FrontierSpec::new(&spec, &grid).unwrap().unwrap();
        let Ok(prep) = qsweep::batch::plants::PreparedPlants::new(&spec, &grid) else {
            return Ok(()); // an undetectable random plant: no design at all
        };
        let stop = AtomicBool::new(false);
        let limits = qsweep::batch::limits::LimitTable::new(false);
        let run = frontier::FrontierRun {
            plants: &prep, grid: &grid, fs: &fs, solver: Solver::Clarabel,
            limits: &limits, stop: &stop,
        };
        let (rows, _) = frontier::compute(&run, &spec.channel_names(), 1, None).unwrap();
        // the other axes in grid order: steady_error, actuator_limit, q_order
        let found = |err: f64, act: f64, m: f64| -> Option<usize> {
            let r = rows.iter().find(|r| r.others == [err, act, m]).expect("a row");
            r.settle_sample
        };
        for r in &rows {
            let (err, act, m) = (r.others[0], r.others[1], r.others[2] as usize);
            prop_assert_eq!(r.settle_sample, frontier(&p, m, err, act), "{:?}", r.others);
        }
        let base = found(0.1, 2.0, 4.0);
        let later = |a: Option<usize>, b: Option<usize>| match (a, b) {
            (Some(x), Some(y)) => y <= x,
            (Some(_), None) => false,
            (None, _) => true,
        };
        let act = found(0.1, 4.0, 4.0);
        let err = found(0.3, 2.0, 4.0);
        let ord = found(0.1, 2.0, 10.0);
        prop_assert!(later(base, act), "actuator 2 -> 4: {base:?} -> {act:?}");
        prop_assert!(later(base, err), "steady error 0.1 -> 0.3: {base:?} -> {err:?}");
        prop_assert!(later(base, ord), "q order 4 -> 10: {base:?} -> {ord:?}");
    }
}

proptest! {
    #![proptest_config(common::seeded(24))]
    /// docs/conventions.md §8 on random plants, modes and Q orders: the recovered
    /// controller's gamma-equivalent over the design's own rows equals its
    /// gamma (1e-7 relative), and the reduced controller is no larger,
    /// stable in the loop and meets max(1, 1.05 gamma).
    #[test]
    fn reduction_criterion_holds_on_random_plants(
        poles in proptest::collection::vec(pole(), 1..3),
        zero in -0.9f64..0.9,
        gain in 0.2f64..3.0,
        m in 1usize..14,
        mode in 0usize..3,
    ) {
        let mode = [SteadyState::Horizon, SteadyState::Final, SteadyState::Held { tail_samples: 3 * N }][mode];
        let p = plant(&poles, zero, gain);
        let Ok(prep) = PreparedPlant::new(&p, StabilizerKind::Dlqr, 3 * N + 2) else {
            return Ok(());
        };
        let point = point(m, mode);
        let r = solve_design(&prep, &point, &SolveOptions::new(Solver::Fast)).unwrap();
        if r.status != SolveStatus::Solved {
            return Ok(());
        }
        let gamma = r.gamma.unwrap();
        let criterion = reduction_criterion(&prep, &point, &r, 0.05).unwrap();
        let c = qsweep::core::controller::Controller::recover(&prep.plant, &prep.stabilizer, &r.q).sys;
        let (full, _) = criterion.trial(&c).unwrap();
        let ge = full.gamma_equivalent.unwrap();
        prop_assert!((ge - gamma).abs() <= 1e-7 * gamma.abs().max(1.0), "{ge} vs {gamma}");
        let red = reduce_design(&prep, &point, &r, 0.05, true).unwrap().unwrap();
        prop_assert!(red.reduced_order <= c.order());
        let last = red.orders.last().unwrap();
        prop_assert!(last.meets || red.reduced_order == c.order());
        prop_assert!(red.reduced_gamma.is_some_and(|g| g <= criterion.threshold() * (1.0 + 1e-12)));
        for t in &red.orders[..red.orders.len() - 1] {
            prop_assert!(!t.meets, "order {} meets it before {}", t.order, red.reduced_order);
        }
    }
}
