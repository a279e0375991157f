//! Controller order reduction (docs/conventions.md §8): the identity the criterion
//! rests on over every shipped cell, minimality and the Markov responses
//! against a simulation, and `qsweep design`'s reduced controller against
//! the plant as its own difference equation.

mod common;

use common::{
    check_tank_controller, derived_sweep, input_error, ok, qsweep, read_json, read_text, sweep,
};
use qsweep::batch::grid::Grid;
use qsweep::batch::runner::prepare;
use qsweep::core::baseline::evaluate;
use qsweep::core::controller::Controller;
use qsweep::core::design::{SolveOptions, Solver, reduction_criterion, solve_design};
use qsweep::core::lp::SolveStatus;
use qsweep::core::reduction::reduce;
use qsweep::spec::DesignSpec;

fn shipped(name: &str) -> DesignSpec {
    DesignSpec::from_file(&sweep(name)).expect("shipped sweep")
}

/// On every cell of both shipped grids: the unreduced controller's
/// gamma-equivalent (its closed loop's Markov parameters against the LP's
/// rows) equals the design's gamma to 1e-7 relative; the reduced
/// controller meets the criterion (the bounds when gamma <= 1, within tol
/// of gamma otherwise) and is no larger; and on every 9th cell
/// the order below the reduced one fails it when evaluated by simulation
/// (minimality), while the reduced loop's Markov responses equal the
/// simulated ones (1e-9).
#[test]
fn the_criterion_holds_on_every_shipped_cell() {
    for name in ["mass_spring", "double_tank"] {
        let spec = shipped(name);
        let grid = Grid::new(&spec, 1 << 20).unwrap();
        let prep = prepare(&spec, &grid).unwrap();
        let tol = spec.reduce_tolerance;
        let mut checked = 0;
        let mut minimal = 0;
        for id in 0..grid.count {
            let point = grid.point(id);
            let r = solve_design(&prep, &point, &SolveOptions::new(Solver::Fast)).unwrap();
            if r.status != SolveStatus::Solved {
                continue;
            }
            let gamma = r.gamma.unwrap();
            let criterion = reduction_criterion(&prep, &point, &r, tol).unwrap();
            let c = Controller::recover(&prep.plant, &prep.stabilizer, &r.q).sys;
            let (full, _) = criterion.trial(&c).unwrap();
            let ge = full
                .gamma_equivalent
                .expect("the LP's controller violates no hard row");
            assert!(
                (ge - gamma).abs() <= 1e-7 * gamma.abs().max(1.0),
                "{name} design {id}: gamma-equivalent {ge} vs gamma {gamma}"
            );
            assert_eq!(full.stable, Some(true), "{name} design {id}");
            let red = reduce(&c, &criterion).unwrap();
            assert!(red.reduced_order <= c.order());
            assert!(red.unstable_order() <= red.reduced_order);
            let met = red
                .reduced_gamma
                .is_some_and(|g| g <= criterion.threshold());
            assert!(met, "{name} design {id}: reduced {:?}", red.reduced_gamma);
            // a design that meets its bounds gets a reduced controller that
            // meets them too (docs/conventions.md §8), else one within tol
            // of its optimum
            let bound = if gamma <= 1.0 {
                1.0
            } else {
                (1.0 + tol) * gamma
            };
            assert!(
                red.reduced_gamma.is_some_and(|g| g <= bound),
                "{name} design {id}: gamma {gamma}, reduced {:?}",
                red.reduced_gamma
            );
            checked += 1;
            if id % 9 != 0 {
                continue;
            }
            // the reduced loop: Markov responses against the simulation
            let sim = evaluate(
                &prep.plant,
                &red.controller,
                &r.expanded,
                point.horizon,
                point.steady_state,
            )
            .unwrap();
            for (a, b) in red.responses.iter().zip(&sim.responses) {
                for (x, y) in a.iter().zip(b) {
                    assert!(
                        (x - y).abs() <= 1e-9 * y.abs().max(1.0),
                        "{name} {id}: {x} vs {y}"
                    );
                }
            }
            // one order less fails, by simulation
            if red.reduced_order > red.unstable_order() && red.reduced_order < c.order() {
                let below = red.prepared.at_order(red.reduced_order - 1).unwrap();
                assert_eq!(below.order(), red.reduced_order - 1);
                let e = evaluate(
                    &prep.plant,
                    &below,
                    &r.expanded,
                    point.horizon,
                    point.steady_state,
                )
                .unwrap();
                let meets = e.stable
                    && e.gamma_equivalent
                        .is_some_and(|g| g <= criterion.threshold());
                assert!(
                    !meets,
                    "{name} design {id}: order {} meets it too",
                    below.order()
                );
                minimal += 1;
            }
        }
        assert!(
            checked as u64 > grid.count * 9 / 10,
            "{name}: {checked} solved"
        );
        assert!(minimal > 20, "{name}: minimality checked {minimal} times");
    }
}

/// `qsweep design` on the tank: controller_reduced.json, simulated with
/// the plant as its own difference equation, reproduces
/// reduced/responses.csv; summary.json's reduction holds the identity
/// (full gamma-equivalent = gamma), its orders ascend with only the last
/// meeting the criterion, and the printed summary says what was reduced.
#[test]
fn the_design_reports_and_writes_its_reduced_controller() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("design");
    // the first LP's controller: the default second stage's most robust
    // one spends the room the bounds leave, and no lower order keeps them
    let o = qsweep()
        .arg("design")
        .arg(sweep("double_tank"))
        .args(["--set", "then_minimize=none", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    common::ok(&o);
    let stdout = String::from_utf8_lossy(&o.stdout);
    let s = read_json(&out.join("summary.json"));
    let red = &s["reduction"];
    // the full-order controller's gamma-equivalent is the gamma of its
    // taps: the first LP's gamma, or the second stage's (the default, here
    // a design that meets its bounds: conventions §13)
    let gamma = s["then"]["gamma"]
        .as_f64()
        .unwrap_or_else(|| s["gamma"].as_f64().unwrap());
    let full = red["full_gamma_equivalent"].as_f64().unwrap();
    assert!(
        (full - gamma).abs() <= 1e-7 * gamma.max(1.0),
        "{full} vs {gamma}"
    );
    let order = red["reduced_order"].as_u64().unwrap();
    assert!(order <= s["controller_order"].as_u64().unwrap());
    let orders = red["orders"].as_array().unwrap();
    for (i, t) in orders.iter().enumerate() {
        let last = i + 1 == orders.len();
        assert_eq!(t["meets"].as_bool().unwrap(), last, "{t}");
        if i > 0 {
            assert_eq!(
                t["order"].as_u64().unwrap(),
                orders[i - 1]["order"].as_u64().unwrap() + 1
            );
        }
    }
    assert_eq!(orders.last().unwrap()["order"].as_u64(), Some(order));
    assert!(
        stdout.contains(&format!(
            "controller order {} -> {order}",
            s["controller_order"]
        )),
        "{stdout}"
    );
    let k = read_json(&out.join("controller_reduced.json"));
    assert_eq!(k["order"].as_u64(), Some(order));
    assert_eq!(k["a"].as_array().unwrap().len() as u64, order);
    check_tank_controller(
        &out.join("controller_reduced.json"),
        &out.join("reduced/responses.csv"),
    );
    let svg = read_text(&out.join("responses.svg"));
    assert!(
        svg.contains("overlay-response"),
        "the reduced response is drawn"
    );
    assert!(svg.contains(&format!("reduced controller, order {order}")));
}

/// With `reduce` off the columns are there and empty; a bad tolerance is an
/// input error naming its key.
#[test]
fn reduce_is_opt_in_and_its_tolerance_is_checked() {
    let dir = tempfile::tempdir().unwrap();
    let off = derived_sweep(
        dir.path(),
        "off",
        "double_tank",
        &[
            ("reduce = true ", "reduce = false"),
            ("q_order        = [5, 10, 15, 20, 30, 49]", "q_order = [5]"),
        ],
    );
    let out = dir.path().join("off_out");
    ok(&common::run(&["--quiet", "--threads", "2"], &off, &out));
    let csv = read_text(&out.join("designs.csv"));
    let mut rd = csv::Reader::from_reader(csv.as_bytes());
    let h: Vec<String> = rd.headers().unwrap().iter().map(String::from).collect();
    let (ro, rg) = (
        h.iter().position(|c| c == "reduced_order").unwrap(),
        h.iter().position(|c| c == "reduced_gamma").unwrap(),
    );
    for r in rd.records() {
        let r = r.unwrap();
        assert_eq!((&r[ro], &r[rg]), ("", ""));
    }
    for (bad, what) in [
        ("reduce = true ", "reduce_tolerance = -0.1\nreduce = true "),
        ("reduce = true ", "reduce_tolerance = nan\nreduce = true "),
        (
            "reduce = true ",
            "reduce_tolerance = \"5%\"\nreduce = true ",
        ),
    ] {
        let p = derived_sweep(dir.path(), "bad", "double_tank", &[(bad, what)]);
        let o = qsweep()
            .arg("run")
            .arg(&p)
            .arg("--out")
            .arg(dir.path().join("never"))
            .output()
            .unwrap();
        let line = input_error(&o);
        assert!(line.contains("design.reduce_tolerance"), "{line}");
        assert!(line.contains("bad.toml"), "{line}");
        assert!(!dir.path().join("never").exists());
    }
    let p = derived_sweep(
        dir.path(),
        "bad2",
        "double_tank",
        &[("reduce = true ", "reduce = 1    ")],
    );
    let o = qsweep()
        .arg("design")
        .arg(&p)
        .arg("--out")
        .arg(dir.path().join("never2"))
        .output()
        .unwrap();
    assert!(input_error(&o).contains("design.reduce"));
    let o = qsweep()
        .arg("design")
        .arg(sweep("double_tank"))
        .args(["--set", "reduce_tolerance=-1", "--out"])
        .arg(dir.path().join("never3"))
        .output()
        .unwrap();
    assert!(input_error(&o).contains("reduce_tolerance"));
}

/// frontier.csv's `reduced_order`, `reduced_gamma` and margins are those of
/// the row's frontier design: solved again here at the row's values (the
/// frontier solves its probes cold, as here), reduced and its margins
/// computed, for every row with a frontier value of a small tank sweep.
#[test]
fn frontier_rows_carry_their_designs_reduction_and_margins() {
    let dir = tempfile::tempdir().unwrap();
    let path = common::small_frontier_sweep(dir.path());
    let out = dir.path().join("out");
    ok(&common::run(&["--quiet", "--threads", "2"], &path, &out));
    let spec = DesignSpec::from_file(&path).unwrap();
    let grid = Grid::new(&spec, 1 << 20).unwrap();
    let prep = prepare(&spec, &grid).unwrap();
    let text = read_text(&out.join("frontier.csv"));
    let mut rd = csv::Reader::from_reader(text.as_bytes());
    let h: Vec<String> = rd.headers().unwrap().iter().map(String::from).collect();
    let col = |n: &str| h.iter().position(|c| c == n).unwrap();
    let mut checked = 0;
    for r in rd.records() {
        let r = r.unwrap();
        if r[col("settle_time")].is_empty() {
            assert_eq!(&r[col("reduced_order")], "");
            assert_eq!(&r[col("ms")], "");
            continue;
        }
        let values: Vec<f64> = grid
            .axes
            .iter()
            .map(|a| r[col(&a.name)].parse().unwrap())
            .collect();
        // the frontier design with the sweep's second stage (the default:
        // its most robust controller that meets the bounds)
        let point = qsweep::core::design::DesignPoint {
            then: grid.base.then.clone(),
            ..grid.point_at(&values)
        };
        let d = solve_design(&prep, &point, &SolveOptions::new(Solver::Fast)).unwrap();
        let red =
            qsweep::core::design::reduce_design(&prep, &point, &d, spec.reduce_tolerance, false)
                .unwrap()
                .unwrap();
        assert_eq!(
            r[col("reduced_order")].parse::<usize>().unwrap(),
            red.reduced_order
        );
        let g: f64 = r[col("reduced_gamma")].parse().unwrap();
        let want = red.reduced_gamma.unwrap();
        assert!(
            (g - want).abs() <= 1e-12 * want.abs().max(1.0),
            "{g} vs {want}"
        );
        let m = prep.frequency.margins(&d.q);
        let ms: f64 = r[col("ms")].parse().unwrap();
        assert!((ms - m.ms).abs() <= 1e-12 * m.ms, "{ms} vs {}", m.ms);
        checked += 1;
    }
    assert!(checked >= 4, "{checked} frontier rows with a value");
}
