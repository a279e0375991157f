//! Several actuators and measurements (docs/conventions.md §11): random MIMO plants
//! and the quadruple tank through the Q-parameterization, the LP, the
//! recovered controller and its time simulation; the limit invariants;
//! one actuator and one measurement written in the MIMO forms give the
//! same results byte for byte; bad MIMO input is a one-line exit-2 error.

#![allow(clippy::needless_range_loop)] // pairs, inputs and samples index three structures

mod common;

use common::{ok, read, run};
use nalgebra::DMatrix;
use proptest::prelude::*;

use qsweep::core::bounds::{BoundSpec, Pair, Settling};
use qsweep::core::controller::{Controller, closed_loop_dc, closed_loop_poles, simulate_steps};
use qsweep::core::design::{
    DesignPoint, PreparedPlant, SolveOptions, Solver, limit_gamma, solve_design,
};
use qsweep::core::lp::{SolveStatus, SteadyState};
use qsweep::core::lti::StateSpace;
use qsweep::core::plant::{GeneralizedPlant, Plant, QuadrupleTankParameters, TimeDomain};
use qsweep::core::qparam::{MarkovData, QParameterization, Stabilizer, StabilizerKind};

/// Uniform numbers in [-1, 1) from a seed (an LCG: the matrices of a case
/// are a function of its seed alone).
fn numbers(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

/// A random discrete plant with nu actuators, ny + 1 outputs of which the
/// first ny are measured in reverse order (n1 on the last of them), the
/// unmeasured one with a direct feedthrough.
fn random_plant(n: usize, nu: usize, ny: usize, seed: u64) -> Plant {
    let mut r = numbers(seed);
    let p = ny + 1;
    let a = DMatrix::from_fn(n, n, |_, _| 0.6 * r());
    let b = DMatrix::from_fn(n, nu, |_, _| r());
    let c = DMatrix::from_fn(p, n, |_, _| r());
    let d = DMatrix::from_fn(p, nu, |i, _| if i == ny { 0.5 * r() } else { 0.0 });
    let names = (1..=p).map(|k| format!("y{k}")).collect();
    let measured = (0..ny).rev().collect();
    Plant::from_state_space(
        StateSpace::new(a, b, c, d).unwrap(),
        TimeDomain::Discrete,
        1.0,
        names,
        measured,
    )
    .unwrap()
}

proptest! {
    #![proptest_config(common::seeded(24))]
    /// For random matrix FIR Q on random 2x2, 2x3 and 3x2 plants: the step
    /// responses T11 + T12 Q T21 (the LP's Markov data) equal the time
    /// simulation of the plant closed by the recovered controller (1e-8),
    /// and so do the final values; the controller has order n + ny·m and
    /// D = Q_0; the closed loop is block triangular with the blocks
    /// A - K Cy, the block shift register (nilpotent) and A - Bu L.
    #[test]
    fn random_matrix_q_matches_simulation(
        shape in prop_oneof![Just((2usize, 2usize)), Just((2, 3)), Just((3, 2))],
        n in 2usize..5,
        m in 0usize..5,
        seed in any::<u64>(),
    ) {
        let (nu, ny) = shape;
        let plant = random_plant(n, nu, ny, seed);
        let g = GeneralizedPlant::rejection(&plant);
        prop_assert_eq!((g.nu, g.ny, g.nw(), g.nz()), (nu, ny, nu + ny, nu + ny + 1));
        let Ok(s) = Stabilizer::new(&g, StabilizerKind::Dlqr) else {
            return Err(TestCaseError::reject("not stabilizable"));
        };
        let len = 30;
        let md = MarkovData::new(&QParameterization::new(&g, &s), len).unwrap();
        let mut r = numbers(seed ^ 0x5eed);
        let q: Vec<f64> = (0..nu * ny * (m + 1)).map(|_| r()).collect();
        let c = Controller::recover(&g, &s, &q);
        prop_assert_eq!(c.order(), n + ny * m);
        for a in 0..nu {
            for b in 0..ny {
                prop_assert_eq!(c.sys.d[(a, b)], q[a * ny + b]);
            }
        }
        let sim = simulate_steps(&g, &c, len);
        let dc = closed_loop_dc(&g, &c).unwrap();
        for i in 0..g.nz() {
            for j in 0..g.nw() {
                let pm = md.pair(i, j);
                for k in 0..len {
                    let pred = pm.step_response(&q, k);
                    let err = (sim[j][k][i] - pred).abs();
                    prop_assert!(err < 1e-8 * (1.0 + pred.abs()), "pair ({i},{j}) k {k}: {err}");
                }
                let fv = pm.final_value(&q);
                prop_assert!((dc[(i, j)] - fv).abs() < 1e-8 * (1.0 + fv.abs()), "final ({i},{j})");
            }
        }
        let poles = closed_loop_poles(&g, &c);
        prop_assert!(poles.structure_residual < 1e-10, "{}", poles.structure_residual);
        prop_assert!(poles.q_block_nilpotent);
        prop_assert!(poles.max_modulus < 1.0);
    }
}

/// The quadruple tank's channel conventions (docs/conventions.md §11): Bu = -B,
/// Cy the two levels, the noises entering the measured rows, and at P+ a
/// zero of the continuous plant near +0.0128 rad/s (det G(s) = 0 there,
/// Johansson's value), at P- none in the right half-plane.
#[test]
fn quadruple_tank_model_and_its_zero() {
    let det = |p: &QuadrupleTankParameters, s: f64| {
        // G(s) = C (sI - A)^-1 B of the continuous model
        let t = |i: usize| p.area[i] / p.outlet[i] * (2.0 * p.level[i] / p.g).sqrt();
        let (t1, t2, t3, t4) = (t(0), t(1), t(2), t(3));
        let (g1, g2) = (p.flow_split[0], p.flow_split[1]);
        let c1 = t1 * p.kc * p.pump_gain[0] / p.area[0];
        let c2 = t2 * p.kc * p.pump_gain[1] / p.area[1];
        // Johansson (2000), eq. (3)
        let g11 = g1 * c1 / (1.0 + s * t1);
        let g12 = (1.0 - g2) * c1 / ((1.0 + s * t3) * (1.0 + s * t1));
        let g21 = (1.0 - g1) * c2 / ((1.0 + s * t4) * (1.0 + s * t2));
        let g22 = g2 * c2 / (1.0 + s * t2);
        g11 * g22 - g12 * g21
    };
    let plus = QuadrupleTankParameters::non_minimum_phase();
    // a sign change of det G across the paper's zero
    assert!(det(&plus, 0.0120) * det(&plus, 0.0136) < 0.0);
    let minus = QuadrupleTankParameters::minimum_phase();
    for k in 0..200 {
        let s = 1e-4 * 1.05f64.powi(k);
        assert!(det(&minus, s) > 0.0, "P- has a zero near {s}");
    }
    // the state space gives the same G(s) (Johansson's G11 at s = 0.01)
    let plant = Plant::quadruple_tank(&plus, 1.0).unwrap();
    assert_eq!(plant.measured, vec![0, 1]);
    let g = GeneralizedPlant::rejection(&plant);
    assert_eq!(g.names.inputs, vec!["d1", "d2", "n1", "n2"]);
    assert_eq!(g.names.outputs, vec!["u1", "u2", "y1", "y2"]);
    assert_eq!(g.bu, -&plant.sys.b);
    assert_eq!(
        g.dyw,
        DMatrix::from_row_slice(2, 4, &[0., 0., 1., 0., 0., 0., 0., 1.])
    );
    assert_eq!(g.dzw[(2, 2)], 1.0);
    assert_eq!(g.dzw[(3, 3)], 1.0);
}

/// The rejection bounds of the shipped quadruple-tank sweeps with settle
/// time `settle` on a horizon of 12 samples at h = 10 s.
fn tank_point(q_order: usize, settle: f64) -> DesignPoint {
    let names = qsweep::core::plant::ChannelNames::rejection(2, 2, &["y1".into(), "y2".into()]);
    let mut bounds = Vec::new();
    for (label, desired) in [
        ("d1->u1", 1.0),
        ("d1->u2", 0.0),
        ("d2->u1", 0.0),
        ("d2->u2", 1.0),
    ] {
        bounds.push((
            Pair::parse(label, &names).unwrap(),
            BoundSpec::Action {
                desired,
                upper: Some(2.0),
                lower: Some(-2.0),
            },
        ));
    }
    for (label, limit) in [
        ("d1->y1", 0.5),
        ("d1->y2", 0.5),
        ("d2->y1", 0.5),
        ("d2->y2", 0.5),
        ("n1->y1", 1.5),
        ("n1->y2", 0.5),
        ("n2->y1", 0.5),
        ("n2->y2", 1.5),
    ] {
        bounds.push((
            Pair::parse(label, &names).unwrap(),
            BoundSpec::Reject {
                desired: 0.0,
                limit,
                settling: Some(Settling {
                    settle_time: settle,
                    steady_error: 0.05,
                }),
            },
        ));
    }
    bounds.sort_by_key(|b| b.0);
    DesignPoint {
        horizon: 12,
        q_order,
        steady_state: SteadyState::Held { tail_samples: 36 },
        bounds,
        then: None,
        peaks: Vec::new(),
        frequency_grid: Default::default(),
    }
}

fn tank_prep(p: &QuadrupleTankParameters, kind: StabilizerKind) -> PreparedPlant {
    let plant = Plant::quadruple_tank(p, 10.0).unwrap();
    PreparedPlant::new(
        &plant,
        kind,
        PreparedPlant::samples_needed(12, SteadyState::Held { tail_samples: 36 }),
    )
    .unwrap()
}

/// On the quadruple tank (stable, so `none` is a stabilizer too), at both
/// operating points: gamma at m* is the same for dlqr and L = K = 0
/// (docs/conventions.md §6: it does not depend on L, K), gamma is non-increasing in
/// m and never below gamma_limit, and the fast path agrees with clarabel.
#[test]
fn quadruple_tank_limit_invariants() {
    for (p, settle) in [
        (QuadrupleTankParameters::minimum_phase(), 30.0),
        (QuadrupleTankParameters::non_minimum_phase(), 100.0),
    ] {
        let dlqr = tank_prep(&p, StabilizerKind::Dlqr);
        let none = tank_prep(&p, StabilizerKind::None);
        assert_ne!(dlqr.stabilizer.l, none.stabilizer.l);
        let lim = |prep: &PreparedPlant| {
            limit_gamma(prep, tank_point(0, settle), Solver::Clarabel).expect("m* solved")
        };
        let (a, b) = (lim(&dlqr), lim(&none));
        assert!(
            (a - b).abs() <= 1e-7 * a.abs().max(1.0),
            "m*: dlqr {a}, none {b}"
        );
        let mut last = f64::INFINITY;
        for m in [0, 1, 2, 4, 8, 12] {
            let point = tank_point(m, settle);
            let fast = solve_design(&dlqr, &point, &SolveOptions::new(Solver::Fast)).unwrap();
            let cl = solve_design(&dlqr, &point, &SolveOptions::reference()).unwrap();
            assert_eq!(fast.status, SolveStatus::Solved);
            assert_eq!(cl.status, SolveStatus::Solved);
            let (gf, gc) = (fast.gamma.unwrap(), cl.gamma.unwrap());
            assert!(
                (gf - gc).abs() <= 1e-7 * gc.abs().max(1.0),
                "m {m}: {gf} vs {gc}"
            );
            assert_eq!(fast.lp_variables, 4 * (m + 1) + 1);
            assert!(
                gf <= last + 1e-7 * last.abs().max(1.0),
                "m {m}: {gf} after {last}"
            );
            assert!(
                gf >= a - 1e-7 * a.abs().max(1.0),
                "m {m}: {gf} below the limit {a}"
            );
            last = gf;
        }
    }
}

const SISO_LIST: &str = r#"name = "siso_forms"
[plant]
time = "discrete"
sample_time = 1.0
a = [[1.65, -0.68], [1.0, 0.0]]
b = [1.0, 0.0]
outputs = { y = [0.030, 0.026] }
measured = "y"
[design]
horizon = 20
q_order = 6
[bounds]
"d->u" = { action = { desired = 1.0, upper = 2.0 } }
"n->u" = { action = { desired = 0.5, upper = 1.5, lower = -0.5 } }
"d->y" = { reject = { desired = 0.0, limit = 1.0, settle_time = 12.0, steady_error = 0.02 } }
"n->y" = { reject = { desired = 0.0, limit = 2.0, settle_time = 12.0, steady_error = 0.02 } }
[sweep]
settle_time = [8, 10, 12, 16]
actuator_limit = { values = [1.5, 2], sets = ["d->u.upper", "n->u.upper"] }
q_order = [3, 6, 12]
"#;

/// One actuator and one measurement written in the MIMO forms (`b` as n
/// rows of one entry, `measured` as a list) give byte-identical
/// designs.csv to the plain forms.
#[test]
fn siso_in_the_mimo_forms_is_byte_identical() {
    let dir = tempfile::tempdir().unwrap();
    let plain = dir.path().join("plain.toml");
    std::fs::write(&plain, SISO_LIST).unwrap();
    let matrix = dir.path().join("matrix.toml");
    std::fs::write(
        &matrix,
        SISO_LIST
            .replace("b = [1.0, 0.0]", "b = [[1.0], [0.0]]")
            .replace("measured = \"y\"", "measured = [\"y\"]"),
    )
    .unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    ok(&run(&["--quiet"], &plain, &a));
    ok(&run(&["--quiet"], &matrix, &b));
    let (da, db) = (read(&a.join("designs.csv")), read(&b.join("designs.csv")));
    assert!(da.len() > 100);
    assert_eq!(da, db);
}

const MIMO: &str = r#"name = "mimo_bad"
[plant]
time = "discrete"
sample_time = 1.0
a = [[0.9, 0.1], [0.0, 0.8]]
b = [[1.0, 0.0], [0.0, 1.0]]
outputs = { y1 = [1.0, 0.0], y2 = [0.0, 1.0] }
measured = ["y1", "y2"]
[design]
horizon = 10
q_order = 3
[bounds]
"d1->y1" = { reject = { desired = 0.0, limit = 2.0, settle_time = 6.0, steady_error = 0.1 } }
"d2->u2" = { action = { desired = 1.0, upper = 3.0, lower = -3.0 } }
"#;

/// An `ss` baseline with 2 inputs and 2 outputs: u = 0.5 (y + n), a
/// proportional controller of both loops (its one state unused).
const SS_BASELINE: &str = "[[baseline]]\nname = \"P 0.5\"\nkind = \"ss\"\na = [[0.0]]\nb = [[0.0, 0.0]]\nc = [[0.0], [0.0]]\nd = [[0.5, 0.0], [0.0, 0.5]]\n";

/// The small MIMO sweep above designs, writes matrix taps and empty
/// gm, pm, and evaluates a 2x2 `ss` baseline; each bad MIMO input is a
/// one-line exit-2 error naming the key, with nothing written.
#[test]
fn mimo_design_and_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("good.toml");
    std::fs::write(&good, format!("{MIMO}{SS_BASELINE}")).unwrap();
    let out = dir.path().join("good");
    common::design(&good, &out);
    let c = common::read_json(&out.join("controller.json"));
    assert_eq!(c["order"], 2 + 2 * 3);
    let taps = c["q"].as_array().unwrap();
    assert_eq!(taps.len(), 4);
    assert_eq!(taps[0].as_array().unwrap().len(), 2);
    assert_eq!(taps[0][0].as_array().unwrap().len(), 2);
    let summary = common::read_json(&out.join("summary.json"));
    assert!(summary.to_string().contains("\"loop_at_a_time\":false"));
    // the baseline: stable (plant poles 0.9, 0.8 with a gain 0.5 loop:
    // eig([[0.9 - 0.5, 0.1], [0, 0.8 - 0.5]]) = 0.4, 0.3), with margins
    let b = &summary["baselines"][0];
    assert_eq!(b["stable"], true, "{b}");
    assert!(
        (b["closed_loop_pole_max"].as_f64().unwrap() - 0.4).abs() < 1e-9,
        "{b}"
    );
    assert!(b["gamma_equivalent"].as_f64().is_some(), "{b}");
    assert_eq!(b["margins"]["loop_at_a_time"], false, "{b}");
    // the exported controller (a, b, c, d: inputs y1 + n1, y2 + n2, outputs
    // u1, u2) closed with the plant as written reproduces responses.csv
    let m = |k: &str| {
        let rows = common::matrix(&c[k]);
        DMatrix::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j])
    };
    let sys = StateSpace::new(m("a"), m("b"), m("c"), m("d")).unwrap();
    assert_eq!((sys.b.ncols(), sys.c.nrows()), (2, 2));
    let plant = Plant::from_state_space(
        StateSpace::new(
            DMatrix::from_row_slice(2, 2, &[0.9, 0.1, 0.0, 0.8]),
            DMatrix::identity(2, 2),
            DMatrix::identity(2, 2),
            DMatrix::zeros(2, 2),
        )
        .unwrap(),
        TimeDomain::Discrete,
        1.0,
        vec!["y1".into(), "y2".into()],
        vec![0, 1],
    )
    .unwrap();
    let g = GeneralizedPlant::rejection(&plant);
    let exported = Controller {
        sys,
        sample_time: 1.0,
        q: Vec::new(),
    };
    let sim = simulate_steps(&g, &exported, 31);
    let mut table = csv::Reader::from_path(out.join("responses.csv")).unwrap();
    let header = table.headers().unwrap().clone();
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let (dy, du) = (col("d1->y1"), col("d2->u2"));
    let mut rows = 0;
    for (k, rec) in table.records().enumerate() {
        let rec = rec.unwrap();
        let want_y: f64 = rec[dy].parse().unwrap();
        let want_u: f64 = rec[du].parse().unwrap();
        // z = [u1, u2, y1, y2], w = [d1, d2, n1, n2]
        assert!((sim[0][k][2] - want_y).abs() < 1e-9, "d1->y1 at {k}");
        assert!((sim[1][k][1] - want_u).abs() < 1e-9, "d2->u2 at {k}");
        rows += 1;
    }
    assert_eq!(rows, 31);
    let cases: Vec<(&str, String, &str)> = vec![
        (
            "b rows of different lengths",
            MIMO.replace("b = [[1.0, 0.0], [0.0, 1.0]]", "b = [[1.0, 0.0], [0.0]]"),
            "plant.b",
        ),
        (
            "b with the wrong number of rows",
            MIMO.replace("b = [[1.0, 0.0], [0.0, 1.0]]", "b = [[1.0, 0.0]]"),
            "plant.b",
        ),
        (
            "a measured output that does not exist",
            MIMO.replace("measured = [\"y1\", \"y2\"]", "measured = [\"y1\", \"y3\"]"),
            "plant.measured",
        ),
        (
            "a measured output twice",
            MIMO.replace("measured = [\"y1\", \"y2\"]", "measured = [\"y1\", \"y1\"]"),
            "plant.measured",
        ),
        (
            "an actuator index out of range",
            MIMO.replace("\"d2->u2\"", "\"d3->u2\""),
            "bounds.\"d3->u2\"",
        ),
        (
            "an actuator output out of range",
            MIMO.replace("\"d2->u2\"", "\"d2->u3\""),
            "bounds.\"d2->u3\"",
        ),
        (
            "d->u on a two-actuator plant",
            MIMO.replace("\"d2->u2\"", "\"d->u\""),
            "bounds.\"d->u\"",
        ),
        (
            "an ss baseline of the wrong size",
            format!("{MIMO}{}", SS_BASELINE.replace("c = [[0.0], [0.0]]", "c = [[0.0]]")),
            "baseline[0].c",
        ),
        (
            "a PI baseline on a MIMO plant",
            format!("{MIMO}[[baseline]]\nname = \"pi\"\nkind = \"pi\"\nkp = 1.0\n"),
            "baseline[0].kind",
        ),
        (
            "a zero peak bound on a MIMO pair",
            MIMO.replace(
                "\"d1->y1\" = { reject",
                "\"n1->y1\" = { peak = 0.0 }\n\"d1->y1\" = { reject",
            ),
            "bounds.\"n1->y1\".peak",
        ),
        (
            "pole placement on a MIMO plant",
            MIMO.replace(
                "q_order = 3",
                "q_order = 3\nstabilizer = { place = { state = [0.1, 0.2], observer = [0.1, 0.2] } }",
            ),
            "pole placement",
        ),
        (
            "an output named like a channel",
            MIMO.replace("y2 = [0.0, 1.0] }", "u2 = [0.0, 1.0] }"),
            "plant.outputs",
        ),
    ];
    for (what, text, key) in cases {
        common::assert_bad_design_input(dir.path(), what, &text, key);
    }
}

/// Fast path against clarabel on every cell of the shipped MIMO sweeps
/// (docs/conventions.md §11; the flow-split sweep on each plant value's own plant), each design solved as the run solves it (from its
/// warm-start parent's basis; a cell it leaves to clarabel is clarabel's
/// answer already), and compared with the committed designs.csv: the same status and feasibility, gamma within 1e-7
/// relative; on the minimum-phase sweep gamma_limit of every 7th bound set
/// (the m* LPs, 489 columns) within 1e-7 and never above gamma.
#[test]
fn shipped_mimo_cells_agree_with_clarabel() {
    use qsweep::batch::grid::Grid;
    use qsweep::batch::plants::PreparedPlants;
    use qsweep::spec::DesignSpec;
    use rayon::prelude::*;
    for name in [
        "quadruple_tank",
        "quadruple_tank_nmp",
        "quadruple_tank_split",
    ] {
        let spec = DesignSpec::from_file(&common::sweep(name)).unwrap();
        let grid = Grid::new(&spec, 1 << 20).unwrap();
        let plants = PreparedPlants::new(&spec, &grid).unwrap();
        let committed = common::read_text(
            &common::root()
                .join("results")
                .join(name)
                .join("designs.csv"),
        );
        let committed: Vec<Vec<String>> = committed
            .lines()
            .skip(1)
            .map(|l| l.split(',').map(str::to_string).collect())
            .collect();
        assert_eq!(committed.len() as u64, grid.count);
        let fast = common::solve_as_the_run_does(&plants, &grid);
        let limits: usize = (0..grid.count)
            .into_par_iter()
            .map(|id| {
                let point = grid.point(id);
                let prep = plants.of(&grid, id);
                let fast = &fast[id as usize];
                // a cell the fast path left to clarabel is clarabel's answer
                let reference = if fast.solved_by == qsweep::core::design::SolvedBy::Fallback {
                    fast.clone()
                } else {
                    solve_design(prep, &point, &SolveOptions::reference()).unwrap()
                };
                assert_eq!(fast.status, reference.status, "{name} design {id}");
                assert_eq!(fast.feasible, reference.feasible, "{name} design {id}");
                // the committed row (status column 4, gamma 5)
                let row = &committed[id as usize];
                assert_eq!(row[4], fast.status.as_str(), "{name} design {id}");
                let Some(h) = reference.gamma else {
                    return 0;
                };
                let g = fast.gamma.unwrap();
                assert!(
                    (g - h).abs() <= 1e-7 * h.abs().max(1.0),
                    "{name} design {id}: fast {g} vs clarabel {h}"
                );
                let c: f64 = row[5].parse().unwrap();
                assert!(
                    (c - h).abs() <= 1e-7 * h.abs().max(1.0),
                    "{name} design {id}: committed {c}"
                );
                let first_of_bound_set = id == 0 || grid.limit_key(id) != grid.limit_key(id - 1);
                if !(spec.gamma_limit && first_of_bound_set && id % 7 == 0) {
                    return 0;
                }
                let lim = |s: Solver| limit_gamma(prep, point.clone(), s).expect("an m* optimum");
                let (a, b) = (lim(Solver::Fast), lim(Solver::Clarabel));
                assert!(
                    (a - b).abs() <= 1e-7 * b.abs().max(1.0),
                    "{name} design {id}: gamma_limit fast {a} vs clarabel {b}"
                );
                assert!(
                    a <= g + 1e-9 && b <= g + 1e-9,
                    "{name} design {id}: gamma_limit above gamma"
                );
                1
            })
            .sum();
        if spec.gamma_limit {
            assert!(limits >= 5, "{name}: {limits} m* LPs compared");
        }
    }
}

/// Peak bounds on single pairs of a MIMO plant (docs/conventions.md §11: §6 applies
/// to single pairs; H_ij = W_ij + Σ_ab R_ij^ab Q_ab): on the quadruple
/// tank at P+, bounds on both diagonal entries of S_o and on one load pair.
/// Both solvers agree, gamma grows as M tightens, and the plant closed by
/// the recovered controller — evaluated from the closed loop's own state
/// space, independent of W and R — has |H_ij| <= M at every grid frequency
/// and equals W + Σ R Q there.
#[test]
fn peak_bounds_on_mimo_pairs_hold_on_the_recovered_loop() {
    use qsweep::core::bounds::{FrequencyGrid, PeakBound};
    use qsweep::core::frequency::{PairFrequency, loop_response, peak_grid};
    let prep = tank_prep(
        &QuadrupleTankParameters::non_minimum_phase(),
        StabilizerKind::Dlqr,
    );
    let names = prep.plant.names.clone();
    let h = prep.plant.sample_time;
    let labels = ["n1->y1", "n2->y2", "d1->y2"];
    let pairs: Vec<Pair> = labels
        .iter()
        .map(|l| Pair::parse(l, &names).unwrap())
        .collect();
    let with = |m: Option<f64>| {
        let mut p = tank_point(8, 100.0);
        p.frequency_grid = FrequencyGrid {
            frequencies: 300,
            polygon_sides: 16,
        };
        if let Some(m) = m {
            p.peaks = pairs
                .iter()
                .map(|q| {
                    (
                        *q,
                        PeakBound {
                            peak: m,
                            band: None,
                        },
                    )
                })
                .collect();
        }
        p
    };
    let free = solve_design(&prep, &with(None), &SolveOptions::reference()).unwrap();
    let mut last = free.gamma.unwrap();
    let mut binding = 0;
    for m in [3.0, 2.0, 1.5, 1.2] {
        let point = with(Some(m));
        let fast = solve_design(&prep, &point, &SolveOptions::new(Solver::Fast)).unwrap();
        let reference = solve_design(&prep, &point, &SolveOptions::reference()).unwrap();
        assert_eq!(fast.status, SolveStatus::Solved, "M = {m}");
        assert_eq!(reference.status, SolveStatus::Solved, "M = {m}");
        let (g, r) = (fast.gamma.unwrap(), reference.gamma.unwrap());
        assert!(
            (g - r).abs() <= 1e-7 * r.max(1.0),
            "M = {m}: fast {g} vs clarabel {r}"
        );
        assert!(
            g >= last - 1e-8 * last,
            "M = {m}: gamma {g} below the looser {last}"
        );
        last = g;
        let c = Controller::recover(&prep.plant, &prep.stabilizer, &fast.q);
        for pair in &pairs {
            let omega = peak_grid(h, 300, (0.0, std::f64::consts::PI / h));
            let direct = loop_response(&prep.plant, &c.sys, *pair, &omega);
            let data = PairFrequency::new(&prep.qparam, *pair, omega.clone(), h);
            let mut top = 0.0f64;
            for (f, hd) in direct.iter().enumerate() {
                let hq = data.h_at(&fast.q, f);
                assert!(
                    (hd - hq).norm() <= 1e-9 * hd.norm().max(1.0),
                    "M = {m}, {}: closed loop {hd} vs W + R Q {hq} at {} rad/s",
                    pair.label(&names),
                    omega[f]
                );
                assert!(
                    hd.norm() <= m * (1.0 + 1e-7),
                    "M = {m}, {}: |H| = {} at {} rad/s",
                    pair.label(&names),
                    hd.norm(),
                    omega[f]
                );
                top = top.max(hd.norm());
            }
            // the inscribed 16-gon's rows bind: |H| reaches M cos(pi/16)
            if top >= m * (std::f64::consts::PI / 16.0).cos() - 1e-6 {
                binding += 1;
            }
        }
    }
    assert!(last > free.gamma.unwrap() + 0.1, "the bounds cost nothing");
    assert!(binding >= 4, "{binding} bounds reach M cos(pi/p)");
}

/// On the P+ tank's design LP at (settle 15 s, actuator 2, Q order 16)
/// the interior point's normal equations lose definiteness before its
/// stop (the point is `stalled`); the design is answered within
/// `CERTIFIED` of clarabel's polished vertex.
#[test]
fn a_stalled_interior_point_design_agrees_with_clarabel() {
    use qsweep::batch::grid::Grid;
    use qsweep::batch::runner::prepare;
    use qsweep::core::design::step_lp;
    use qsweep::core::lp::CERTIFIED;
    let mut spec =
        qsweep::spec::DesignSpec::from_file(&common::sweep("quadruple_tank_nmp")).unwrap();
    spec.set_all(&[
        "q_order=16".into(),
        "settle_time=15".into(),
        "actuator_limit=2".into(),
    ])
    .unwrap();
    let grid = Grid::new(&spec, 1 << 20).unwrap();
    let prep = prepare(&spec, &grid).unwrap();
    let lp = step_lp(&prep, &spec.point()).unwrap();
    let plain = lp.dense().interior_point(1e-9, 1e-14, 80).unwrap();
    assert!(plain.stalled && !plain.converged, "the case stalls");
    // the stalled iterate's proven bound is wider than CERTIFIED
    // (docs/conventions.md §7), so the design goes on to clarabel: the
    // design's gamma is clarabel's, within the width
    let reference = lp.solve_to(CERTIFIED).gamma.unwrap();
    let r = solve_design(&prep, &spec.point(), &SolveOptions::new(Solver::Fast)).unwrap();
    let g = r.gamma.unwrap();
    assert!(
        (g - reference).abs() <= 2.0 * CERTIFIED * reference.abs(),
        "{g} vs clarabel {reference}"
    );
}
