//! Peak bounds (docs/conventions.md §10): the rows hold at the LP's answer, the
//! inscribed and circumscribed polygons sandwich the exact second-order
//! cones, the constraint generation reaches the full LP's optimum, gamma
//! is non-increasing in the peak, the margins respect the bound, the peak
//! frontier, and bad input.

mod common;

use std::path::Path;

use proptest::prelude::*;

use common::{derived_sweep, input_error, ok, plant, pole, qsweep, run, step_lp, sweep};
use qsweep::batch::grid::Grid;
use qsweep::batch::runner::prepare;
use qsweep::core::bounds::{BoundSpec, FrequencyGrid, Pair, PeakBound, Settling};
use qsweep::core::design::{
    DesignPoint, DesignResult, PreparedPlant, SolveOptions, Solver, solve_design,
};
use qsweep::core::lp::{SolveStatus, SteadyState};
use qsweep::core::qparam::StabilizerKind;
use qsweep::spec::DesignSpec;

/// |H| <= M at every grid frequency of every peak bound (to 1e-9
/// relative), H = W + R Q at the design's taps, and every polygon row.
fn check_rows(r: &DesignResult, what: &str) {
    for pk in &r.peak_rows {
        let (max, at) = pk.max_magnitude(&r.q);
        assert!(
            max <= pk.peak * (1.0 + 1e-9),
            "{what}: |H| = {max} at {at} rad/s above M = {}",
            pk.peak
        );
        let ex = pk.max_excess(&r.q);
        assert!(
            ex <= 1e-9 * pk.peak,
            "{what}: a polygon row exceeded by {ex}"
        );
    }
}

/// gamma with the inscribed p-gon (the design's), with the exact cones
/// (clarabel SOCP) and with the circumscribed p-gon: inner >= soc >= outer.
fn sandwich(prep: &PreparedPlant, point: &DesignPoint, what: &str) -> Option<(f64, f64, f64)> {
    let inner = solve_design(prep, point, &SolveOptions::reference()).unwrap();
    if inner.status != SolveStatus::Solved {
        return None;
    }
    let lp = step_lp(prep, point, &inner);
    let soc = lp.solve_with_peak_cones(&inner.peak_rows);
    let outer_rows: Vec<_> = inner.peak_rows.iter().map(|p| p.outer()).collect();
    let outer = lp.solve_generated(&outer_rows, None, |l, _| (l.solve_clarabel(), None));
    let (gi, gs, go) = (
        inner.gamma.unwrap(),
        soc.gamma.expect("the SOCP is solved where the inner LP is"),
        outer.solution.gamma.expect("the outer LP is a relaxation"),
    );
    let slack = |g: f64| 1e-6 * g.abs().max(1.0);
    assert!(gi >= gs - slack(gs), "{what}: inner {gi} < soc {gs}");
    assert!(gs >= go - slack(go), "{what}: soc {gs} < outer {go}");
    Some((gi, gs, go))
}

const N: usize = 12;

/// A design on a random plant (h = 1): action bounds on u, rejection
/// bounds on y, and a peak bound `peak` on S = n -> y.
fn random_point(m: usize, mode: SteadyState, peak: f64, sides: usize) -> DesignPoint {
    let rej = BoundSpec::Reject {
        desired: 0.0,
        limit: 2.0,
        settling: Some(Settling {
            settle_time: 6.0,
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
        then: None,
        bounds: vec![
            (p(0, 0), act(1.0)),
            (p(0, 1), act(0.0)),
            (p(1, 0), rej.clone()),
            (p(1, 1), rej),
        ],
        peaks: vec![(p(1, 1), PeakBound { peak, band: None })],
        frequency_grid: FrequencyGrid {
            frequencies: 200,
            polygon_sides: sides,
        },
    }
}

proptest! {
    #![proptest_config(common::seeded(16))]
    /// On random stable and unstable plants with a peak bound on S: both
    /// solvers give the same status and gamma (1e-7), their answers meet
    /// every peak row, gamma is non-increasing in the peak, and the
    /// polygons sandwich the cones.
    #[test]
    fn peak_designs_on_random_plants(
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
        let mut last: Option<f64> = None;
        for peak in [1.6, 2.0, 3.0, 50.0] {
            let point = random_point(m, mode, peak, 8);
            let fast = solve_design(&prep, &point, &SolveOptions::new(Solver::Fast)).unwrap();
            let reference = solve_design(&prep, &point, &SolveOptions::reference()).unwrap();
            prop_assert_eq!(fast.status, reference.status, "peak {}", peak);
            if let (Some(a), Some(b)) = (fast.gamma, reference.gamma) {
                prop_assert!((a - b).abs() <= 1e-7 * b.abs().max(1.0),
                    "peak {}: fast {} vs clarabel {}", peak, a, b);
                check_rows(&fast, "fast");
                check_rows(&reference, "clarabel");
                if let Some(g) = last {
                    prop_assert!(a <= g + 1e-7 * g.abs().max(1.0), "peak {}: {} after {}", peak, a, g);
                }
                last = Some(a);
                sandwich(&prep, &point, &format!("peak {peak}"));
            } else {
                // infeasible at a tight peak: never feasible at a tighter one
                prop_assert!(last.is_none(), "peak {}: {:?} after a solved tighter peak", peak, fast.status);
            }
        }
    }
}

/// The robustness sweep's base design and a spread of its cells: the
/// inner >= SOC >= outer sandwich, and the generated LP's optimum equal to
/// the full LP's (every peak row given to clarabel at once).
#[test]
fn shipped_cells_sandwich_the_cones_and_generation_is_exact() {
    let spec = DesignSpec::from_file(&sweep("mass_spring_robust")).unwrap();
    let grid = Grid::new(&spec, 1 << 20).unwrap();
    let prep = prepare(&spec, &grid).unwrap();
    let mut gaps = Vec::new();
    for id in (0..grid.count).step_by(97) {
        let point = grid.point(id);
        if let Some((gi, gs, go)) = sandwich(&prep, &point, &format!("design {id}")) {
            gaps.push((gi - go) / gi.abs().max(1e-300));
            // the polygon is within cos(pi/16) of the circle
            assert!(gs <= gi && go <= gs + 1e-6 * gs.abs().max(1.0));
        }
    }
    assert!(gaps.len() >= 8, "{} cells compared", gaps.len());
    eprintln!("sandwich gaps {gaps:?}");
    // where the peak bound binds, the polygons differ: the sandwich is not
    // trivially met
    assert!(gaps.iter().any(|g| *g > 1e-3), "{gaps:?}");
    // every peak row at once (16,016 rows) against constraint generation,
    // on the base design: clarabel on the full LP
    let point = spec.point();
    let r = solve_design(&prep, &point, &SolveOptions::reference()).unwrap();
    assert!(
        r.peak_rounds >= 2,
        "the base design's relaxation violates a peak row"
    );
    let every = step_lp(&prep, &point, &r).with_every_peak_row(&r.peak_rows);
    assert_eq!(every.n_rows(), r.lp_rows);
    let g_all = every.solve_clarabel().gamma.unwrap();
    let g_gen = r.gamma.unwrap();
    assert!(
        (g_all - g_gen).abs() <= 1e-8 * g_all.abs().max(1.0),
        "every row {g_all} vs generated {g_gen}"
    );
    assert!(
        r.peak_rows_used * 20 < r.peak_rows[0].n_rows(),
        "generation kept {} rows",
        r.peak_rows_used
    );
}

/// On every 5th cell of the robustness sweep: the margins from the shared
/// S respect the peak bound on S up to the gap between grid points: ms is
/// at least the grid's max |S| and at most 1 % above M, and the grid's
/// |S| is within M.
#[test]
fn shipped_margins_respect_the_peak_bound() {
    let spec = DesignSpec::from_file(&sweep("mass_spring_robust")).unwrap();
    let grid = Grid::new(&spec, 1 << 20).unwrap();
    let prep = prepare(&spec, &grid).unwrap();
    let mut worst: f64 = 0.0;
    let mut checked = 0;
    for id in (0..grid.count).step_by(5) {
        let point = grid.point(id);
        let r = solve_design(&prep, &point, &SolveOptions::new(Solver::Fast)).unwrap();
        if r.status != SolveStatus::Solved {
            continue;
        }
        check_rows(&r, &format!("design {id}"));
        let pk = &r.peak_rows[0];
        let m = prep.frequency.margins(&r.q);
        let (grid_max, _) = pk.max_magnitude(&r.q);
        assert!(
            m.ms >= grid_max * (1.0 - 1e-9),
            "design {id}: ms {} < {grid_max}",
            m.ms
        );
        worst = worst.max(m.ms / pk.peak - 1.0);
        checked += 1;
    }
    assert!(checked > 150, "{checked}");
    assert!(worst < 0.01, "ms above M by {worst}");
}

fn robust_derived(dir: &Path, edits: &[(&str, &str)]) -> std::path::PathBuf {
    derived_sweep(dir, "robust", "mass_spring_robust", edits)
}

/// `[frontier] minimize = "peak"`: the smallest feasible peak by
/// bisection, consistent with the grid (the smallest feasible listed peak
/// is the first at or above the frontier value; one tolerance below it is
/// infeasible).
#[test]
fn the_peak_frontier_agrees_with_the_grid() {
    let dir = tempfile::tempdir().unwrap();
    let s = robust_derived(
        dir.path(),
        &[
            (
                "settle_time    = { start = 0.30, stop = 0.95, step = 0.05 }",
                "settle_time    = [0.8, 0.95]",
            ),
            (
                "peak           = [1.3, 1.5, 1.7, 2.0, 2.5, 3.0, 5.0, 20.0]",
                "peak           = [1.3, 1.5, 1.6, 1.7, 1.8, 2.0, 2.5, 3.0]",
            ),
            ("actuator_limit = [2, 4, 8]", "actuator_limit = [8]"),
            ("q_order        = [8, 12, 19]", "q_order        = [12, 19]"),
            (
                "minimize = \"settle_time\"",
                "minimize = \"peak\"\ntolerance = 0.001",
            ),
        ],
    );
    let out = dir.path().join("out");
    ok(&run(&["--threads", "2", "--quiet"], &s, &out));
    let mut grid = csv::Reader::from_path(out.join("designs.csv")).unwrap();
    let gh: Vec<String> = grid.headers().unwrap().iter().map(String::from).collect();
    let g: Vec<csv::StringRecord> = grid.records().map(|r| r.unwrap()).collect();
    let gc = |n: &str| gh.iter().position(|x| x == n).unwrap();
    let mut fr = csv::Reader::from_path(out.join("frontier.csv")).unwrap();
    let fh: Vec<String> = fr.headers().unwrap().iter().map(String::from).collect();
    let fc = |n: &str| fh.iter().position(|x| x == n).unwrap();
    let rows: Vec<csv::StringRecord> = fr.records().map(|r| r.unwrap()).collect();
    assert_eq!(rows.len(), 4);
    let mut found = 0;
    for f in &rows {
        let (st, q) = (&f[fc("settle_time")], &f[fc("q_order")]);
        let mut listed: Vec<(f64, bool)> = g
            .iter()
            .filter(|r| &r[gc("settle_time")] == st && &r[gc("q_order")] == q)
            .map(|r| (r[gc("peak")].parse().unwrap(), &r[gc("feasible")] == "true"))
            .collect();
        listed.sort_by(|a, b| a.0.total_cmp(&b.0));
        // feasibility is monotone in the peak on the grid
        let first = listed.iter().position(|x| x.1);
        if let Some(i) = first {
            assert!(listed[i..].iter().all(|x| x.1), "{st} {q}: {listed:?}");
        }
        match &f[fc("verdict")] {
            "ok" => {
                let v: f64 = f[fc("peak")].parse().unwrap();
                let want = listed.iter().find(|x| x.0 >= v - 1e-9).unwrap();
                assert!(want.1, "{st} {q}: frontier {v}, grid {listed:?}");
                let below = listed.iter().rev().find(|x| x.0 < v - 1e-3);
                assert!(
                    below.is_none_or(|x| !x.1),
                    "{st} {q}: frontier {v}, grid {listed:?}"
                );
                let gt: f64 = f[fc("gamma_tighter")].parse().unwrap();
                assert!(gt > 1.0 + 1e-7);
                found += 1;
            }
            "infeasible_in_range" => assert!(first.is_none()),
            "feasible_at_min" => assert_eq!(first, Some(0)),
            v => panic!("verdict {v}"),
        }
    }
    assert!(found >= 2, "{found} frontier values inside the range");
    // run.json labels gamma_limit an upper bound
    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("run.json")).unwrap()).unwrap();
    assert!(
        meta["gamma_limit"]
            .as_str()
            .unwrap()
            .starts_with("upper bound")
    );
}

/// Bad peak input: exit 2, one line naming the file and the key, no output.
#[test]
fn bad_peak_input_is_refused_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let line = "\"n->y1\" = { reject = { desired = 0.0,  limit = 3.0, settle_time = 0.8, steady_error = 0.02 }, peak = 2.0 }";
    let with = |new: &str| line.replace("peak = 2.0", new);
    let cases: Vec<(String, &str, &str)> = vec![
        (with("peak = 0.0"), "bounds.\"n->y1\".peak", "positive"),
        (with("peak = -1.0"), "bounds.\"n->y1\".peak", "positive"),
        (with("peak = inf"), "bounds.\"n->y1\".peak", "finite"),
        (with("peak = nan"), "bounds.\"n->y1\".peak", "finite"),
        (
            with("peak = 2.0, peak_band = [0.0, 70.0]"),
            "bounds.\"n->y1\".peak_band",
            "pi/h",
        ),
        (
            with("peak = 2.0, peak_band = [-1.0, 10.0]"),
            "bounds.\"n->y1\".peak_band",
            "pi/h",
        ),
        (
            with("peak = 2.0, peak_band = [20.0, 10.0]"),
            "bounds.\"n->y1\".peak_band",
            "lo <= hi",
        ),
        (
            with("peak = 2.0, peak_band = [1.0]"),
            "bounds.\"n->y1\".peak_band",
            "[lo, hi]",
        ),
        (
            with("peak_band = [1.0, 2.0]"),
            "bounds.\"n->y1\".peak_band",
            "needs a `peak`",
        ),
        (
            format!("{line}\n\"n->y3\" = {{ peak = 2.0 }}"),
            "bounds.\"n->y3\"",
            "unknown output",
        ),
    ];
    for (i, (new, key, what)) in cases.iter().enumerate() {
        let s = robust_derived(dir.path(), &[(line, new)]);
        let out = dir.path().join(format!("out{i}"));
        let err = input_error(&run(&["--quiet"], &s, &out));
        assert!(
            err.contains(&format!("{}: {key}:", s.display())) && err.contains(what),
            "{new}: {err}"
        );
        assert!(!out.exists(), "{new}: output written");
    }
    for (old, new, key) in [
        (
            "frequencies = 1000 ",
            "frequencies = 1 ",
            "design.frequencies",
        ),
        (
            "polygon_sides = 16 ",
            "polygon_sides = 2 ",
            "design.polygon_sides",
        ),
    ] {
        let s = robust_derived(dir.path(), &[(old, new)]);
        let err = input_error(&run(&["--quiet"], &s, &dir.path().join("o")));
        assert!(err.contains(&format!(": {key}: expected")), "{err}");
    }
    // a peak axis value and --set peak outside (0, inf)
    let s = robust_derived(
        dir.path(),
        &[(
            "peak           = [1.3, 1.5, 1.7, 2.0, 2.5, 3.0, 5.0, 20.0]",
            "peak           = [1.3, 0.0]",
        )],
    );
    let err = input_error(&run(&["--quiet"], &s, &dir.path().join("o")));
    assert!(
        err.contains(": sweep.peak: ") && err.contains("positive"),
        "{err}"
    );
    let o = qsweep()
        .arg("design")
        .arg(sweep("mass_spring_robust"))
        .args(["--set", "n->y1.peak=-2", "--out"])
        .arg(dir.path().join("d"))
        .output()
        .unwrap();
    let err = input_error(&o);
    assert!(err.contains("bounds.\"n->y1\".peak"), "{err}");
    // a value the file's field refuses: the message names the override
    // the user typed, and the field it wrote
    let o = qsweep()
        .arg("design")
        .arg(sweep("mass_spring_robust"))
        .args(["--set", "peak=0", "--out"])
        .arg(dir.path().join("d"))
        .output()
        .unwrap();
    let err = input_error(&o);
    assert!(
        err.contains("--set peak=0: bounds.\"n->y1\".peak") && err.contains("got 0"),
        "{err}"
    );
    // a peak on a pair that has none
    let o = qsweep()
        .arg("design")
        .arg(sweep("mass_spring_robust"))
        .args(["--set", "d->u.peak=2", "--out"])
        .arg(dir.path().join("d"))
        .output()
        .unwrap();
    let err = input_error(&o);
    assert!(
        err.contains("--set d->u.peak") && err.contains("no peak bound"),
        "{err}"
    );
}

/// A pair bounded by its peak alone (no step bound), through `qsweep
/// design`: its rows hold, summary.json reports the bound, and
/// frequency.csv and responses.svg carry its curve and bound line.
#[test]
fn a_peak_only_pair_is_designed_and_drawn() {
    let dir = tempfile::tempdir().unwrap();
    let s = robust_derived(
        dir.path(),
        &[
            (
                "\"n->u\"  = { action = { desired = 0.0, upper = 8.0, lower = -8.0 } }",
                "\"n->u\"  = { action = { desired = 0.0, upper = 8.0, lower = -8.0 } }\n\"d->y1\" = { peak = 4.0, peak_band = [0.0, 30.0] }",
            ),
            (
                "\"d->y1\" = { reject = { desired = 0.0,  limit = 3.0, settle_time = 0.8, steady_error = 0.02 } }\n",
                "",
            ),
        ],
    );
    let out = dir.path().join("d");
    let o = qsweep()
        .arg("design")
        .arg(&s)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    ok(&o);
    let summary = common::read_json(&out.join("summary.json"));
    let peaks = summary["peaks"].as_array().unwrap();
    assert_eq!(peaks.len(), 2);
    let p = peaks.iter().find(|p| p["pair"] == "d->y1").unwrap();
    assert_eq!(p["band"][1].as_f64().unwrap(), 30.0);
    assert!(p["grid_max"].as_f64().unwrap() <= 4.0 * (1.0 + 1e-9));
    assert!(p["row_excess"].as_f64().unwrap() <= 1e-9);
    let freq = common::read_text(&out.join("frequency.csv"));
    let header = freq.lines().next().unwrap();
    assert_eq!(
        header,
        "omega,S,T,d->y1,peak:d->y1,n->y1,peak:n->y1,L.re,L.im"
    );
    // the band ends at 30 rad/s: no bound beyond
    for line in freq.lines().skip(1) {
        let v: Vec<&str> = line.split(',').collect();
        let om: f64 = v[0].parse().unwrap();
        assert_eq!(v[4] == "nan", om > 30.0, "{line}");
    }
    let svg = common::read_text(&out.join("responses.svg"));
    let doc = roxmltree::Document::parse(&svg).unwrap();
    let bounds: Vec<_> = doc
        .descendants()
        .filter(|d| d.attribute("class") == Some("peak-bound"))
        .map(|d| d.attribute("data-curve").unwrap().to_string())
        .collect();
    assert_eq!(bounds, ["d->y1", "n->y1"]);
}

/// summary.json's `peaks[].binding` says whether the peak rows bind, not
/// the pair's step rows: a peak bound of 1e300 generates no row and binds
/// nothing while n->y1's step bounds bind; a tight peak (1.3, where the
/// sweep's frontier moves with M) binds.
#[test]
fn peak_binding_reports_the_peak_rows() {
    let dir = tempfile::tempdir().unwrap();
    let s = Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps/mass_spring_robust.toml");
    let design = |peak: &str| {
        let out = dir.path().join(format!("peak-{peak}"));
        let o = qsweep()
            .arg("design")
            .arg(&s)
            .args(["--set", &format!("peak={peak}"), "--out"])
            .arg(&out)
            .output()
            .unwrap();
        ok(&o);
        common::read_json(&out.join("summary.json"))
    };
    let loose = design("1e300");
    let p = &loose["peaks"][0];
    assert_eq!(p["pair"], "n->y1");
    assert_eq!(loose["lp"]["peak_rows_generated"], 0);
    let step_binds = loose["pairs"]
        .as_array()
        .unwrap()
        .iter()
        .any(|q| q["pair"] == "n->y1" && q["binding"] == true);
    assert!(step_binds, "n->y1's step rows bind: {}", loose["pairs"]);
    assert_eq!(p["binding"], false, "{p}");
    let tight = design("1.3");
    assert_eq!(tight["status"], "solved");
    assert_eq!(tight["peaks"][0]["binding"], true, "{}", tight["peaks"][0]);
}

/// Fast path against clarabel on every cell of the robustness sweep, each
/// design solved as the run solves it (from its warm-start parent's
/// basis): the same status and feasibility, gamma within 1e-7 relative,
/// and both answers meeting every peak row; and gamma_limit (the m* LPs,
/// dual bounds) of every 7th bound set within 1e-7 and never above the
/// design's gamma.
#[test]
fn shipped_robust_cells_agree_with_clarabel() {
    let spec = DesignSpec::from_file(&sweep("mass_spring_robust")).unwrap();
    let grid = Grid::new(&spec, 1 << 20).unwrap();
    let plants = qsweep::batch::plants::PreparedPlants::new(&spec, &grid).unwrap();
    let prep = plants.first();
    use rayon::prelude::*;
    let fast = common::solve_as_the_run_does(&plants, &grid);
    // clarabel, cell by cell in parallel
    let checked: Vec<bool> = (0..grid.count)
        .into_par_iter()
        .map(|id| {
            let point = grid.point(id);
            let fast = &fast[id as usize];
            let reference = solve_design(prep, &point, &SolveOptions::reference()).unwrap();
            assert_eq!(fast.status, reference.status, "design {id}");
            assert_eq!(fast.feasible, reference.feasible, "design {id}");
            let (g, h) = (fast.gamma.unwrap(), reference.gamma.unwrap());
            assert!(
                (g - h).abs() <= 1e-7 * h.abs().max(1.0),
                "design {id}: fast {g} vs clarabel {h}"
            );
            check_rows(fast, &format!("design {id} fast"));
            check_rows(&reference, &format!("design {id} clarabel"));
            let first_of_bound_set = id == 0 || grid.limit_key(id) != grid.limit_key(id - 1);
            if !(first_of_bound_set && id % 21 == 0) {
                return false;
            }
            let lim = |s: Solver| {
                qsweep::core::design::limit_gamma(prep, point.clone(), s).expect("an m* optimum")
            };
            let (a, b) = (lim(Solver::Fast), lim(Solver::Clarabel));
            assert!(
                (a - b).abs() <= 1e-7 * b.abs().max(1.0),
                "design {id}: gamma_limit fast {a} vs clarabel {b}"
            );
            assert!(
                a <= g && b <= g,
                "design {id}: gamma_limit {a} {b} above gamma {g}"
            );
            true
        })
        .collect();
    let limits = checked.iter().filter(|c| **c).count();
    assert!(limits >= 15, "{limits} m* LPs compared");
}
