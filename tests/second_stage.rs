//! The second stage (docs/conventions.md §13): on random plants the fast
//! path and clarabel find the same t*, the inscribed polygon's t* sandwiches
//! the exact cones' (a clarabel SOCP) with the circumscribed one's, t* is
//! non-increasing as the cap loosens, and the second stage's controller
//! meets every row at its cap (by simulation) with its exact peak of |S|
//! between t* cos(pi/p) and t*; on the shipped sweep, both solvers agree on
//! every cell, t* is monotone along the loosening axes and the results and
//! goldens are reproduced; bad input is refused.

mod common;

use std::path::Path;

use proptest::prelude::*;

use common::{
    assert_bad_design_input, ok, plant, pole, qsweep, read_text, root, run, step_lp, sweep,
};
use qsweep::core::bounds::{BoundSpec, FrequencyGrid, Pair, Settling};
use qsweep::core::design::{
    DesignPoint, DesignResult, PreparedPlant, SolveOptions, Solver, solve_design, verify,
};
use qsweep::core::lp::{SolveStatus, SteadyState};
use qsweep::core::qparam::StabilizerKind;
use qsweep::core::second_stage::{
    GammaCap, SecondStage, StageScope, capped_lp, gamma_of, peak_variable_rows,
};

const N: usize = 12;
const SIDES: usize = 16;

/// S = n -> y of the random plants (outputs u, y; inputs d, n).
const S: Pair = Pair {
    output: 1,
    input: 1,
};

/// A design on a random plant (h = 1): action bounds on u, rejection
/// bounds on y, settle time `settle`, and a second stage on S capped by
/// `cap`.
fn then_point(m: usize, mode: SteadyState, settle: f64, cap: GammaCap) -> DesignPoint {
    let rej = BoundSpec::Reject {
        desired: 0.0,
        limit: 2.0,
        settling: Some(Settling {
            settle_time: settle,
            steady_error: 0.05,
        }),
    };
    let act = |d: f64| BoundSpec::Action {
        desired: d,
        upper: Some(3.0),
        lower: Some(-3.0),
    };
    let p = |output, input| Pair { output, input };
    DesignPoint {
        horizon: N,
        q_order: m,
        steady_state: mode,
        then: Some(SecondStage {
            pairs: vec![S],
            cap,
            scope: StageScope::Every,
        }),
        bounds: vec![
            (p(0, 0), act(1.0)),
            (p(0, 1), act(0.0)),
            (p(1, 0), rej.clone()),
            (p(1, 1), rej),
        ],
        peaks: Vec::new(),
        frequency_grid: FrequencyGrid {
            frequencies: 200,
            polygon_sides: SIDES,
        },
    }
}

/// t* with the exact cones |S| <= t (clarabel SOCP), with the
/// circumscribed polygon, and with the inscribed one given to clarabel at
/// once (every row), over the same capped rows as the design's.
fn at_cap(prep: &PreparedPlant, point: &DesignPoint, r: &DesignResult) -> (f64, f64, f64) {
    let t = r.then.as_ref().unwrap();
    let lp = capped_lp(&step_lp(prep, point, r), t.cap);
    let h = prep.plant.sample_time;
    let data = prep.peak_cache.get(
        &prep.qparam,
        h,
        S,
        point.frequency_grid,
        (0.0, std::f64::consts::PI / h),
    );
    let inner = peak_variable_rows(point.bounds.len(), SIDES, data);
    let soc = lp.solve_with_peak_cones(std::slice::from_ref(&inner));
    let outer = lp.solve_generated(&[inner.outer()], None, |l, _| (l.solve_clarabel(), None));
    let full = lp
        .with_every_peak_row(std::slice::from_ref(&inner))
        .solve_clarabel();
    (
        soc.gamma.expect("the SOCP is solved where the inner LP is"),
        outer.solution.gamma.expect("the outer LP is a relaxation"),
        full.gamma
            .expect("the full LP is solved where the design's is"),
    )
}

/// The largest |S| over a grid 16 times denser than the design's.
fn dense_peak(prep: &PreparedPlant, point: &DesignPoint, q: &[f64]) -> f64 {
    let h = prep.plant.sample_time;
    let grid = FrequencyGrid {
        frequencies: 16 * point.frequency_grid.frequencies,
        polygon_sides: SIDES,
    };
    let data = prep
        .peak_cache
        .get(&prep.qparam, h, S, grid, (0.0, std::f64::consts::PI / h));
    data.h_all(q).iter().map(|v| v.norm()).fold(0.0, f64::max)
}

proptest! {
    #![proptest_config(common::seeded(12))]
    /// On random stable and unstable plants: the fast path and clarabel
    /// give the same t* (1e-7); the inscribed polygon's t* >= the cones' >=
    /// the circumscribed polygon's; t* is non-increasing as the cap
    /// loosens (optimal, 1.05, bounds); the second stage's controller,
    /// simulated, meets the rows at the cap and its LP prediction, and its
    /// peak of |S| on a 16 times denser grid is between t* cos(pi/p) and
    /// t* (1 + 1 %).
    #[test]
    fn second_stages_on_random_plants(
        poles in proptest::collection::vec(pole(), 1..3),
        zero in -0.9f64..0.9,
        gain in 0.2f64..3.0,
        held in proptest::bool::ANY,
        m in 2usize..14,
    ) {
        let p = plant(&poles, zero, gain);
        let mode = if held { SteadyState::Held { tail_samples: 3 * N } } else { SteadyState::Horizon };
        let prep = PreparedPlant::new(&p, StabilizerKind::Dlqr, PreparedPlant::samples_needed(N, mode));
        prop_assume!(prep.is_ok());
        let prep = prep.unwrap();
        // the caps in increasing order at this plant's gamma*
        let first = solve_design(&prep, &then_point(m, mode, 6.0, GammaCap::Optimal), &SolveOptions::new(Solver::Fast)).unwrap();
        let mut caps = vec![GammaCap::Optimal, GammaCap::Ratio(1.05), GammaCap::Bounds];
        if let Some(g) = first.gamma {
            caps.sort_by(|a, b| a.cap(g).total_cmp(&b.cap(g)));
        }
        let mut last: Option<f64> = None;
        for cap in caps {
            let point = then_point(m, mode, 6.0, cap);
            let fast = solve_design(&prep, &point, &SolveOptions::new(Solver::Fast)).unwrap();
            let reference = solve_design(&prep, &point, &SolveOptions::reference()).unwrap();
            prop_assert_eq!(fast.status, reference.status);
            if fast.status != SolveStatus::Solved {
                break;
            }
            let (a, b) = (fast.then.as_ref().unwrap(), reference.then.as_ref().unwrap());
            prop_assert_eq!(a.status, SolveStatus::Solved, "{:?}: fast", cap);
            prop_assert_eq!(b.status, SolveStatus::Solved, "{:?}: clarabel", cap);
            let (ta, tb) = (a.peak.unwrap(), b.peak.unwrap());
            // the same second LP (the fast path's cap) by clarabel, every
            // peak row at once
            let (_, _, full) = at_cap(&prep, &point, &fast);
            prop_assert!((ta - full).abs() <= 1e-7 * full.max(1.0), "{:?}: fast {} vs clarabel's full LP {}", cap, ta, full);
            // each solver's own design: its cap from its own gamma*, which
            // the two certify to 1e-8; t* is steep in the cap just above
            // gamma* (docs/conventions.md §13)
            let tol = if a.cap == b.cap { 1e-7 } else { 1e-5 };
            prop_assert!((ta - tb).abs() <= tol * tb.max(1.0), "{:?}: fast {} vs clarabel {}", cap, ta, tb);
            // the cap is the rule's
            prop_assert!((a.cap - cap.cap(fast.gamma.unwrap())).abs() <= 1e-15 * a.cap.abs().max(1.0));
            if let Some(t) = last {
                prop_assert!(ta <= t + 1e-7 * t.max(1.0), "{:?}: t* {} after {}", cap, ta, t);
            }
            last = Some(ta);
            let (soc, outer, _) = at_cap(&prep, &point, &fast);
            let slack = 1e-6 * ta.max(1.0);
            prop_assert!(ta >= soc - slack, "{:?}: inner {} < cones {}", cap, ta, soc);
            prop_assert!(soc >= outer - slack, "{:?}: cones {} < outer {}", cap, soc, outer);
            for r in [&fast, &reference] {
                // the controller's own gamma on the first LP's rows, from its
                // taps and from its simulated loop, within the cap
                let step = step_lp(&prep, &point, r);
                let g = gamma_of(&step, &r.q).unwrap();
                prop_assert!(g <= a.cap + 1e-7 * a.cap.abs().max(1.0), "{:?}: gamma {} above the cap {}", cap, g, a.cap);
                let v = verify(&prep, &point, r).unwrap();
                let scale = v.responses.iter().flatten().fold(1.0f64, |m, x| m.max(x.abs()));
                prop_assert!(v.max_prediction_error <= 1e-7 * scale, "{:?}: simulation off the LP by {}", cap, v.max_prediction_error);
                let dense = dense_peak(&prep, &point, &r.q);
                let t = r.then.as_ref().unwrap().peak.unwrap();
                let apothem = (std::f64::consts::PI / SIDES as f64).cos();
                prop_assert!(dense >= t * apothem * (1.0 - 1e-7), "{:?}: dense peak {} below t* cos(pi/p) = {}", cap, dense, t * apothem);
                prop_assert!(dense <= t * 1.01, "{:?}: dense peak {} above t* (1 + 1 %) = {}", cap, dense, t * 1.01);
            }
        }
    }
}

/// t* is non-increasing as a bound loosens: a longer settle time at the
/// same cap rule (both designs meeting their bounds, so the cap is 1 for
/// both).
#[test]
fn loosening_a_bound_never_raises_the_peak() {
    let p = plant(&[(0.9, 0.0), (1.2, 0.0)], 0.3, 1.0);
    let mode = SteadyState::Held {
        tail_samples: 3 * N,
    };
    let prep = PreparedPlant::new(
        &p,
        StabilizerKind::Dlqr,
        PreparedPlant::samples_needed(N, mode),
    )
    .unwrap();
    let mut last: Option<f64> = None;
    let mut compared = 0;
    for settle in [4.0, 5.0, 6.0, 8.0, 10.0] {
        let point = then_point(10, mode, settle, GammaCap::Bounds);
        let r = solve_design(&prep, &point, &SolveOptions::new(Solver::Fast)).unwrap();
        if !r.feasible {
            assert!(
                last.is_none(),
                "settle {settle}: infeasible after a feasible tighter one"
            );
            continue;
        }
        let t = r.then.as_ref().unwrap().peak.unwrap();
        if let Some(l) = last {
            assert!(t <= l + 1e-7 * l, "settle {settle}: t* {t} after {l}");
            compared += 1;
        }
        last = Some(t);
    }
    assert!(compared >= 2, "too few feasible designs to compare");
}

/// One column of a designs.csv, by name.
fn column(header: &[String], rows: &[Vec<String>], name: &str) -> Vec<Option<f64>> {
    let j = header.iter().position(|h| h == name).unwrap();
    rows.iter().map(|r| r[j].parse().ok()).collect()
}

fn table(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = read_text(path);
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

/// The shipped sweep with the second stage: every cell's second LP solved
/// by both solvers with the same t* (1e-7); t* non-increasing along every
/// loosening axis between designs that meet their bounds (cap 1 for both);
/// every second-stage controller's exact ms within [t* cos(pi/p), 1.01 t*];
/// the same rows at one thread and merged from shards; and the committed
/// results and golden baselines reproduced.
#[test]
fn the_shipped_second_stage_sweep() {
    let dir = tempfile::tempdir().unwrap();
    let name = "mass_spring_then";
    let (fast, reference) = (dir.path().join("fast"), dir.path().join("clarabel"));
    ok(&run(&["--threads", "2", "--quiet"], &sweep(name), &fast));
    ok(&run(
        &["--threads", "2", "--quiet", "--solver", "clarabel"],
        &sweep(name),
        &reference,
    ));
    let (header, a) = table(&fast.join("designs.csv"));
    let (_, b) = table(&reference.join("designs.csv"));
    assert_eq!(a.len(), b.len());
    let st = header.iter().position(|h| h == "then_status").unwrap();
    let (ta, tb) = (
        column(&header, &a, "then_peak"),
        column(&header, &b, "then_peak"),
    );
    let fe = header.iter().position(|h| h == "feasible").unwrap();
    let mut exact = 0;
    for i in 0..a.len() {
        assert_eq!(a[i][st], "solved", "design {i}: fast");
        assert_eq!(b[i][st], "solved", "design {i}: clarabel");
        let (x, y) = (ta[i].unwrap(), tb[i].unwrap());
        // a design that meets its bounds has the cap 1 (+ room) with
        // either solver; one that does not has the cap gamma* (+ room),
        // gamma* certified to 1e-8 by each, and t* is steep in the cap
        // just above gamma* (docs/conventions.md §13)
        // (a clarabel answer whose rows miss by its tolerance is pulled
        // toward the first LP's taps, which raises t by up to 1e-7)
        let tol = if a[i][fe] == "true" {
            exact += 1;
            1e-6
        } else {
            1e-5
        };
        assert!(
            (x - y).abs() <= tol * y.max(1.0),
            "design {i}: t* fast {x} vs clarabel {y}"
        );
    }
    assert!(exact > 100, "{exact} designs meet their bounds");
    // the exact peak of |S| of the reported controller against t*
    let apothem = (std::f64::consts::PI / 16.0).cos();
    for (i, (ms, t)) in column(&header, &a, "ms").iter().zip(&ta).enumerate() {
        let (ms, t) = (ms.unwrap(), t.unwrap());
        assert!(
            ms >= t * apothem * (1.0 - 1e-9) && ms <= 1.01 * t,
            "design {i}: ms {ms} against t* {t}"
        );
    }
    // monotone along the loosening axes (settle_time, actuator_limit,
    // q_order: row-major 14 x 7 x 7), between designs meeting their bounds
    let feasible: Vec<bool> = a
        .iter()
        .map(|r| r[header.iter().position(|h| h == "feasible").unwrap()] == "true")
        .collect();
    let dims = [14usize, 7, 7];
    let strides = [49usize, 7, 1];
    let mut compared = 0;
    for id in 0..a.len() {
        for (axis, (&n, &s)) in dims.iter().zip(&strides).enumerate() {
            if (id / s) % n + 1 < n && feasible[id] && feasible[id + s] {
                let (t0, t1) = (ta[id].unwrap(), ta[id + s].unwrap());
                assert!(
                    t1 <= t0 + 1e-7 * t0,
                    "designs {id} -> {} along axis {axis}: t* {t0} -> {t1}",
                    id + s
                );
                compared += 1;
            }
        }
    }
    assert!(compared > 100, "{compared} comparisons");
    // then_peak.svg: the settle x actuator slice at the largest Q order,
    // each cell's value the row's t*
    let text = read_text(&fast.join("then_peak.svg"));
    let doc = roxmltree::Document::parse(&text).expect("well-formed SVG");
    let cells: Vec<_> = doc
        .descendants()
        .filter(|d| {
            d.attribute("class").is_some_and(|c| c.starts_with("cell"))
                && d.has_attribute("data-design")
        })
        .collect();
    assert_eq!(cells.len(), 14 * 7);
    for c in cells {
        let id: usize = c.attribute("data-design").unwrap().parse().unwrap();
        assert_eq!(id % 7, 6, "design {id}: the largest Q order");
        let v: f64 = c.attribute("data-value").unwrap().parse().unwrap();
        assert!((v - ta[id].unwrap()).abs() <= 1e-12 * v, "design {id}: {v}");
    }
    // each second stage starts from its warm-start parent's basis: the
    // rows are the same at one thread and in shards
    let (one, parts, merged) = (
        dir.path().join("one"),
        dir.path().join("parts"),
        dir.path().join("merged"),
    );
    ok(&run(&["--threads", "1", "--quiet"], &sweep(name), &one));
    for k in ["1/3", "2/3", "3/3"] {
        ok(&run(&["--shard", k, "--quiet"], &sweep(name), &parts));
    }
    ok(&common::merge(&parts, &merged));
    for d in [&one, &merged] {
        assert_eq!(
            read_text(&d.join("designs.csv")),
            read_text(&fast.join("designs.csv")),
            "{}",
            d.display()
        );
    }
    for table in ["designs.csv", "frontier.csv"] {
        for (what, against) in [
            (
                "golden",
                root().join("results/golden").join(name).join(table),
            ),
            ("committed", root().join("results").join(name).join(table)),
        ] {
            let o = qsweep()
                .arg("compare")
                .arg(&against)
                .arg(fast.join(table))
                .output()
                .unwrap();
            assert_eq!(
                o.status.code(),
                Some(0),
                "{name}/{table} against its {what}: {}",
                String::from_utf8_lossy(&o.stdout)
            );
        }
    }
}

/// The design report says what the second stage minimized and bought, and
/// summary.json carries it.
#[test]
fn the_design_report_states_the_second_stage() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("d");
    let o = common::design_output(&sweep("mass_spring_then"), &out);
    ok(&o);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("then minimized the peak of n->y1")
            && text.contains("with every bound still met")
            && text.contains("margins of the first LP's controller -> this one: ms "),
        "{text}"
    );
    let s = common::read_json(&out.join("summary.json"));
    let t = &s["then"];
    assert_eq!(t["objective"], "peak");
    assert_eq!(t["pairs"][0], "n->y1");
    assert_eq!(t["status"], "solved");
    let (value, first) = (
        t["value"].as_f64().unwrap(),
        t["first_stage_value"].as_f64().unwrap(),
    );
    assert!(value < first, "{t}");
    // the reported margins are the second stage's controller's
    let ms = s["margins"]["ms"].as_f64().unwrap();
    assert!(ms <= 1.01 * value && ms < t["first_stage_margins"]["ms"].as_f64().unwrap());
    assert!(t["gamma"].as_f64().unwrap() <= t["cap"].as_f64().unwrap() * (1.0 + 1e-9));
    assert!(
        s["gamma"].as_f64().unwrap() < 1.0,
        "gamma stays the first LP's"
    );
}

#[test]
fn bad_second_stage_input_is_refused_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(sweep("mass_spring")).unwrap();
    let with = |lines: &str| base.replace("reduce = true", &format!("reduce = true\n{lines}"));
    for (lines, key) in [
        ("then_minimize = \"fastest\"", "design.then_minimize"),
        ("then_minimize = \"n->y7.peak\"", "design.then_minimize"),
        ("then_minimize = \"n->y1\"", "design.then_minimize"),
        ("then_minimize = 3", "design.then_minimize"),
        (
            "then_minimize = \"peak\"\nthen_gamma = 0.9",
            "design.then_gamma",
        ),
        (
            "then_minimize = \"peak\"\nthen_gamma = nan",
            "design.then_gamma",
        ),
        (
            "then_minimize = \"peak\"\nthen_gamma = inf",
            "design.then_gamma",
        ),
        (
            "then_minimize = \"peak\"\nthen_gamma = \"best\"",
            "design.then_gamma",
        ),
        // a cap with no second stage (the default one has one on this
        // single-loop plant: "none" turns it off)
        (
            "then_minimize = \"none\"\nthen_gamma = 1.05",
            "design.then_gamma",
        ),
    ] {
        assert_bad_design_input(dir.path(), lines, &with(lines), key);
    }
}

/// `then_gamma` as a sweep axis: t* non-increasing as the cap ratio grows,
/// every second-stage controller's gamma within its cap; an axis value
/// below 1, or the axis without `then_minimize`, is refused.
#[test]
fn the_cap_is_a_sweep_axis() {
    let dir = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(sweep("mass_spring_then")).unwrap();
    let grid = |axis: &str| {
        let mut lines: Vec<String> = Vec::new();
        let mut in_sweep = false;
        for l in base.lines() {
            if l.starts_with('[') {
                in_sweep = l.starts_with("[sweep]");
                if in_sweep {
                    lines.push(l.into());
                    lines.push("actuator_limit = [2, 4]".into());
                    lines.push(axis.into());
                    continue;
                }
            }
            if !in_sweep && !l.starts_with("[frontier]") && !l.starts_with("minimize") {
                lines.push(l.into());
            }
        }
        lines.join("\n")
    };
    let file = dir.path().join("cap.toml");
    std::fs::write(&file, grid("then_gamma = [1.0, 1.02, 1.1, 1.5]")).unwrap();
    let out = dir.path().join("out");
    ok(&run(&["--quiet"], &file, &out));
    let (header, rows) = table(&out.join("designs.csv"));
    let (t, g, r, g0) = (
        column(&header, &rows, "then_peak"),
        column(&header, &rows, "then_controller_gamma"),
        column(&header, &rows, "then_gamma"),
        column(&header, &rows, "gamma"),
    );
    assert_eq!(rows.len(), 8);
    for i in 0..rows.len() {
        let (r, g0, g) = (r[i].unwrap(), g0[i].unwrap(), g[i].unwrap());
        assert!(
            g <= r * g0 * (1.0 + 1e-8),
            "design {i}: gamma {g} above {r} x {g0}"
        );
        if i % 4 > 0 {
            assert!(
                t[i].unwrap() <= t[i - 1].unwrap() * (1.0 + 1e-7),
                "design {i}: t* {:?} after {:?}",
                t[i],
                t[i - 1]
            );
        }
    }
    for (what, axis, bad) in [
        ("below 1", "then_gamma = [1.0, 0.5]", String::new()),
        (
            "with then_minimize = \"none\"",
            "then_gamma = [1.0, 1.1]",
            base.replace("then_minimize = \"peak\"", "then_minimize = \"none\"")
                .replace("then_gamma = \"bounds\"", ""),
        ),
    ] {
        let text = if what == "below 1" {
            grid(axis)
        } else {
            bad.replace("[sweep]", &format!("[sweep]\n{axis}"))
        };
        let file = dir.path().join("bad.toml");
        std::fs::write(&file, text).unwrap();
        let out = dir.path().join("bad_out");
        let err = common::input_error(&run(&["--quiet"], &file, &out));
        assert!(err.contains("sweep.then_gamma"), "{what}: {err}");
        assert!(!out.exists(), "{what}: output written");
    }
}

/// `"peak"` on a plant with two measurements minimizes every entry of
/// S_o: the four pairs, and the reported σ_max(S_o) within ny t* of the
/// grid (max entry <= σ_max <= ny max entry), below the first LP's.
#[test]
fn the_mimo_peak_is_every_entry_of_the_output_sensitivity() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("d");
    let o = qsweep()
        .arg("design")
        .arg(sweep("quadruple_tank"))
        .args(["--set", "then_minimize=peak", "--quiet", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    ok(&o);
    let s = common::read_json(&out.join("summary.json"));
    let t = &s["then"];
    let pairs: Vec<&str> = t["pairs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p.as_str().unwrap())
        .collect();
    assert_eq!(pairs, ["n1->y1", "n2->y2", "n2->y1", "n1->y2"]);
    let value = t["value"].as_f64().unwrap();
    let ms = s["margins"]["ms"].as_f64().unwrap();
    assert!(ms <= 2.0 * value * 1.01, "σ_max {ms} against t* {value}");
    assert!(ms >= value * (std::f64::consts::PI / 16.0).cos() * (1.0 - 1e-9));
    assert!(ms < t["first_stage_margins"]["ms"].as_f64().unwrap());
}
