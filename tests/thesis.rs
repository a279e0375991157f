//! The thesis cases through the library: solved designs verified by time
//! simulation, invariance of the limit of performance under a change of
//! stabilizer, monotonicity in the Q order, and the steady-state modes.

use nalgebra::Complex;
use qsweep::core::design::{
    DesignResult, PreparedPlant, SolveOptions, Verification, solve_design, verify,
};
use qsweep::core::lp::{SolveStatus, SteadyState};
use qsweep::core::qparam::StabilizerKind;
use qsweep::spec::DesignSpec;

fn load(name: &str) -> DesignSpec {
    let path = format!("{}/sweeps/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    DesignSpec::from_file(std::path::Path::new(&path)).unwrap()
}

fn with(mut s: DesignSpec, sets: &[(&str, &str)]) -> DesignSpec {
    for (k, v) in sets {
        s.set(k, v).unwrap();
    }
    s
}

fn solve(s: &DesignSpec) -> (DesignResult, Option<Verification>) {
    let point = s.point();
    let prep = PreparedPlant::new(
        &s.plant,
        s.stabilizer.clone(),
        PreparedPlant::samples_needed(point.horizon, point.steady_state),
    )
    .unwrap();
    let r = solve_design(&prep, &point, &SolveOptions::reference()).unwrap();
    let v = verify(&prep, &point, &r);
    (r, v)
}

fn gamma(s: &DesignSpec) -> f64 {
    let (r, _) = solve(s);
    assert_eq!(r.status, SolveStatus::Solved);
    r.gamma.unwrap()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs()).max(1e-300)
}

#[test]
fn thesis_cases_with_horizon_mode_solve_and_verify() {
    for (name, order) in [("double_tank", 17), ("mass_spring", 12)] {
        let s = with(load(name), &[("steady_state", "horizon")]);
        let (r, v) = solve(&s);
        let v = v.unwrap();
        assert_eq!(r.status, SolveStatus::Solved, "{name}");
        assert!(
            r.feasible && r.gamma.unwrap() <= 1.0,
            "{name}: gamma {:?}",
            r.gamma
        );
        assert_eq!(v.controller.order(), order, "{name}");
        assert!(
            v.max_prediction_error < 1e-8,
            "{name}: {}",
            v.max_prediction_error
        );
        assert!(v.poles.max_modulus < 1.0, "{name}");
        assert!(v.poles.structure_residual < 1e-12, "{name}");
        // the dual shares of the pairs add up to 1 (dual feasibility of the gamma column)
        let total: f64 = r.pairs.iter().map(|p| p.dual_share).sum();
        assert!(
            (total - 1.0).abs() < 1e-6,
            "{name}: dual shares sum to {total}"
        );
        assert!(!r.binding().is_empty());
    }
}

#[test]
fn mass_spring_thesis_point_binds_n_u_and_the_d_to_y_pairs() {
    // thesis 3.2.3: n->u, d->y1 and d->y2 reach their bounds
    let s = with(load("mass_spring"), &[("steady_state", "horizon")]);
    let (r, _) = solve(&s);
    let names = s.channel_names();
    let b: Vec<String> = r.binding().iter().map(|p| p.label(&names)).collect();
    for want in ["n->u", "d->y1", "d->y2"] {
        assert!(b.iter().any(|x| x == want), "{want} not in {b:?}");
    }
    assert!(!b.iter().any(|x| x == "d->u"), "d->u binds: {b:?}");
}

fn placed(name: &str) -> StabilizerKind {
    let c = |re: f64, im: f64| Complex::new(re, im);
    match name {
        "double_tank" => StabilizerKind::Place {
            state: vec![c(0.5, 0.0), c(0.6, 0.0)],
            observer: vec![c(0.3, 0.2), c(0.3, -0.2)],
        },
        _ => StabilizerKind::Place {
            state: vec![c(0.8, 0.1), c(0.8, -0.1), c(0.7, 0.2), c(0.7, -0.2)],
            observer: vec![c(0.5, 0.0), c(0.55, 0.0), c(0.6, 0.0), c(0.65, 0.0)],
        },
    }
}

/// At m = m* the LP is exact over every stable Q, so gamma cannot depend
/// on the stabilizer (docs/conventions.md §6); below m* it may.
#[test]
fn limit_of_performance_is_invariant_under_the_stabilizer() {
    for (name, mode) in [
        ("double_tank", "horizon"),
        ("mass_spring", "horizon"),
        ("mass_spring", "final"),
        ("double_tank", "final"),
    ] {
        let base = with(load(name), &[("steady_state", mode)]);
        let m_star = base.steady_state.limit_order(base.horizon);
        let s = with(base, &[("q_order", &m_star.to_string())]);
        let g_dlqr = gamma(&s);
        let mut p = s.clone();
        p.stabilizer = placed(name);
        let g_place = gamma(&p);
        assert!(
            rel(g_dlqr, g_place) < 1e-6,
            "{name}/{mode}: dlqr {g_dlqr} vs place {g_place}"
        );
        if name == "mass_spring" && mode == "horizon" {
            // the identity is not vacuous: below m* the stabilizer matters
            let low = with(s.clone(), &[("q_order", "4")]);
            let mut low_p = low.clone();
            low_p.stabilizer = placed(name);
            let (a, b) = (gamma(&low), gamma(&low_p));
            assert!(rel(a, b) > 1e-3, "m = 4: dlqr {a} vs place {b}");
        }
        if name == "double_tank" {
            let mut n = s.clone();
            n.stabilizer = StabilizerKind::None;
            let g_none = gamma(&n);
            assert!(rel(g_dlqr, g_none) < 1e-6, "{name}/{mode}: none {g_none}");
        }
    }
}

#[test]
fn held_limit_is_invariant_under_the_stabilizer() {
    let base = load("double_tank");
    let m_star = base.steady_state.limit_order(base.horizon);
    let s = with(base, &[("q_order", &m_star.to_string())]);
    let mut n = s.clone();
    n.stabilizer = StabilizerKind::None;
    let (a, b) = (gamma(&s), gamma(&n));
    assert!(rel(a, b) < 1e-6, "held tank: dlqr {a} vs none {b}");
}

#[test]
fn gamma_is_non_increasing_in_the_q_order() {
    for (name, orders) in [
        ("mass_spring", (0..=19).collect::<Vec<_>>()),
        ("double_tank", vec![0, 2, 5, 10, 15, 20, 30, 40, 49]),
    ] {
        let base = with(load(name), &[("steady_state", "horizon")]);
        let mut last = f64::INFINITY;
        for m in orders {
            let g = gamma(&with(base.clone(), &[("q_order", &m.to_string())]));
            assert!(
                g <= last * (1.0 + 1e-7) + 1e-9,
                "{name}: gamma({m}) = {g} > {last}"
            );
            last = g;
        }
    }
}

#[test]
fn thesis_points_solve_in_all_three_modes() {
    for name in ["double_tank", "mass_spring"] {
        for mode in ["horizon", "final", "held"] {
            let (r, v) = solve(&with(load(name), &[("steady_state", mode)]));
            assert_eq!(r.status, SolveStatus::Solved, "{name}/{mode}");
            assert!(v.unwrap().max_prediction_error < 1e-8, "{name}/{mode}");
        }
    }
}

/// `held` enforces the bounds at N on N+1..3N and the final value, so a
/// design with gamma <= 1 must have tail_ok; a failure is a bug.
#[test]
fn held_designs_that_meet_their_bounds_have_tail_ok() {
    for (name, m) in [
        ("double_tank", "15"),
        ("mass_spring", "19"),
        ("mass_spring", "30"),
    ] {
        let s = with(load(name), &[("q_order", m)]);
        assert!(matches!(s.steady_state, SteadyState::Held { .. }));
        let (r, v) = solve(&s);
        assert!(r.feasible, "{name} m={m}: gamma {:?}", r.gamma);
        let v = v.unwrap();
        assert!(v.tail_ok, "{name} m={m}: {:?}", v.tails);
    }
}

/// `final`: the final values (closed-loop DC gains, computed from the
/// recovered controller, not from the LP) lie in the bounds at N, and
/// `horizon` does not guarantee it for the mass-spring (docs/conventions.md §5).
#[test]
fn final_mode_puts_the_final_values_in_the_bounds() {
    let s = with(
        load("mass_spring"),
        &[("steady_state", "final"), ("q_order", "19")],
    );
    let (r, v) = solve(&s);
    assert!(r.feasible);
    for t in &v.unwrap().tails {
        assert!(t.final_in_bounds, "{t:?}");
    }
    let h = with(load("mass_spring"), &[("steady_state", "horizon")]);
    let (_, v) = solve(&h);
    assert!(v.unwrap().tails.iter().any(|t| !t.final_in_bounds));
}
