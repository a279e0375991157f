//! A frontier an engineer can deploy: the most robust admissible
//! controller by default (docs/conventions.md §13), the frontier at a
//! shippable robustness (`[frontier] peak`), and what a newcomer trips on.

mod common;

use std::collections::HashMap;

use common::{derived_sweep, input_error, ok, qsweep, run, table_rows};

/// The mass-spring over a few settle times at one steady error and Q order
/// 19, with `[frontier]` edits: 14 settle times x 2 actuator limits.
fn small_mass_spring(
    dir: &std::path::Path,
    name: &str,
    extra: &[(&str, &str)],
) -> std::path::PathBuf {
    let mut edits = vec![
        (
            "steady_error   = [0.005, 0.01, 0.02, 0.05]                    # every rejection bound",
            "",
        ),
        (
            "actuator_limit = [1, 1.5, 2, 3, 4, 6, 8]",
            "actuator_limit = [4, 8]",
        ),
        (
            "q_order        = [4, 6, 8, 10, 12, 15, 19]",
            "q_order        = [19]",
        ),
        ("steady_error = 0.01 } }", "steady_error = 0.02 } }"),
    ];
    edits.extend_from_slice(extra);
    derived_sweep(dir, name, "mass_spring", &edits)
}

fn num(r: &HashMap<String, String>, c: &str) -> Option<f64> {
    r[c].parse().ok()
}

/// The robust frontier two ways: `[frontier] peak = 2` on the nominal
/// sweep, and the nominal frontier of the same sweep with `peak = 2` in
/// the n->y1 bound itself (an independent route: the bound's own peak
/// rows, no second search). They agree row by row, and the robust value
/// is never below the nominal one.
#[test]
fn the_robust_frontier_is_the_frontier_with_the_peak_bound() {
    let d = tempfile::tempdir().unwrap();
    // the shipped sweep has `[frontier] peak = 2.0`
    let frontier_peak = "peak = 2.0                   # and the same with |S| <= 2, a loop one would ship (robust_value)";
    let robust = small_mass_spring(d.path(), "robust", &[]);
    let bounded = small_mass_spring(
        d.path(),
        "bounded",
        &[
            (frontier_peak, ""),
            (
                "\"n->y1\" = { reject = { desired = 0.0,  limit = 3.0, settle_time = 0.8, steady_error = 0.02 } }",
                "\"n->y1\" = { reject = { desired = 0.0,  limit = 3.0, settle_time = 0.8, steady_error = 0.02 }, peak = 2.0 }",
            ),
        ],
    );
    assert!(common::read_text(&robust).contains(frontier_peak));
    // a bad `[frontier] peak` and a misspelt key are refused, naming them
    for (edit, key) in [
        ("peak = 0.5", "frontier.peak"),
        (
            "peek = 2.0",
            "frontier.peek: unknown key (did you mean `peak`?",
        ),
    ] {
        let bad = small_mass_spring(d.path(), "bad", &[(frontier_peak, edit)]);
        let err = input_error(&run(&["--dry-run"], &bad, &d.path().join("bad")));
        assert!(err.contains(key), "{err}");
    }
    let (a, b) = (d.path().join("a"), d.path().join("b"));
    ok(&run(&["--quiet"], &robust, &a));
    ok(&run(&["--quiet"], &bounded, &b));
    let (ra, rb) = (
        table_rows(&a.join("frontier.csv")),
        table_rows(&b.join("frontier.csv")),
    );
    assert_eq!(ra.len(), rb.len());
    let mut found = 0;
    for (x, y) in ra.iter().zip(&rb) {
        assert_eq!(x["actuator_limit"], y["actuator_limit"]);
        assert_eq!(
            num(x, "robust_value"),
            num(y, "settle_time"),
            "actuator_limit {}",
            x["actuator_limit"]
        );
        if let (Some(r), Some(n)) = (num(x, "robust_value"), num(x, "settle_time")) {
            assert!(r >= n, "robust {r} below nominal {n}");
            found += 1;
        }
    }
    assert!(found >= 1, "no robust frontier value to compare");
    let m = common::read_json(&a.join("run.json"));
    assert_eq!(m["frontier_peak"], 2.0);
    let summary = qsweep().arg("summary").arg(&a).output().unwrap();
    ok(&summary);
    let text = String::from_utf8_lossy(&summary.stdout);
    assert!(text.contains("with |S| <= 2"), "{text}");
    assert!(
        text.contains("Robustness of the frontier designs"),
        "{text}"
    );
    let svg = common::read_text(&a.join("frontier.svg"));
    assert!(svg.contains("class=\"robust\""), "no dotted robust line");
}

/// The default second stage: designs.csv keeps the first LP's controllers
/// (no then columns), and each frontier design reports the most robust
/// controller that meets the same bounds: never less robust than the grid
/// row's first-LP controller at the same point, meeting the bounds
/// (gamma-equivalent <= 1) and reducing like it.
#[test]
fn frontier_designs_report_their_most_robust_controller() {
    let d = tempfile::tempdir().unwrap();
    let sweep = small_mass_spring(d.path(), "default", &[]);
    let out = d.path().join("out");
    ok(&run(&["--quiet"], &sweep, &out));
    let grid = table_rows(&out.join("designs.csv"));
    assert!(
        !grid[0].contains_key("then_status"),
        "grid rows have no second stage"
    );
    let frontier = table_rows(&out.join("frontier.csv"));
    let mut checked = 0;
    for f in frontier.iter().filter(|f| f["verdict"] == "ok") {
        let g = grid
            .iter()
            .find(|g| {
                g["actuator_limit"] == f["actuator_limit"] && g["settle_time"] == f["settle_time"]
            })
            .expect("the frontier design is a grid design");
        assert_eq!(f["then_status"], "solved");
        let (ms_then, ms_first) = (num(f, "ms").unwrap(), num(g, "ms").unwrap());
        assert!(
            ms_then <= ms_first * (1.0 + 1e-6),
            "{ms_then} vs {ms_first}"
        );
        let then_gamma = num(f, "then_controller_gamma").unwrap();
        assert!(then_gamma <= 1.0, "then_controller_gamma {then_gamma}");
        let reduced = num(f, "reduced_gamma").unwrap();
        assert!(reduced <= 1.0, "reduced_gamma {reduced}");
        checked += 1;
    }
    assert!(checked >= 1);
}

/// An explicit second stage that meets its bounds reduces: the cap below 1
/// and the pull toward the first LP's taps keep its controller within the
/// bounds, so the reduction's threshold 1 passes at full order at least
/// (with the former cap 1 + 1e-9 every such row was `inf`).
#[test]
fn a_second_stage_controller_meets_the_bounds_and_reduces() {
    let d = tempfile::tempdir().unwrap();
    let sweep = small_mass_spring(
        d.path(),
        "then",
        &[(
            "reduce = true                # every design's controller also reduced (docs/conventions.md §8)",
            "reduce = true\nthen_minimize = \"peak\"",
        )],
    );
    let out = d.path().join("out");
    ok(&run(&["--quiet"], &sweep, &out));
    let rows = table_rows(&out.join("designs.csv"));
    let feasible: Vec<_> = rows.iter().filter(|r| r["feasible"] == "true").collect();
    assert!(feasible.len() >= 3);
    for r in feasible {
        let g = num(r, "then_controller_gamma").unwrap();
        assert!(
            g <= 1.0,
            "design {}: then_controller_gamma {g}",
            r["design_id"]
        );
        let red = num(r, "reduced_gamma").unwrap();
        assert!(red <= 1.0, "design {}: reduced_gamma {red}", r["design_id"]);
    }
}

/// The design printout warns about a fragile loop and names the remedies;
/// a second `design` into the same folder is refused without --force.
#[test]
fn design_warns_of_a_fragile_loop_and_keeps_an_earlier_folder() {
    let d = tempfile::tempdir().unwrap();
    let sweep = common::sweep("mass_spring");
    let out = d.path().join("design");
    let o = common::design(&sweep, &out);
    let text = String::from_utf8_lossy(&o.stdout);
    let summary = common::read_json(&out.join("summary.json"));
    let ms = summary["margins"]["ms"].as_f64().unwrap();
    let fragile = summary["margins"]["fragile"].as_array().unwrap();
    assert_eq!(fragile.is_empty(), ms <= 2.0, "{ms}: {fragile:?}");
    assert_eq!(text.contains("WARNING: a fragile loop"), ms > 2.0, "{text}");
    if ms > 2.0 {
        assert!(text.contains("peak = M"), "{text}");
    }
    let before = common::read(&out.join("summary.json"));
    let again = common::design_output(&sweep, &out);
    let err = input_error(&again);
    assert!(err.contains("--force"), "{err}");
    assert_eq!(common::read(&out.join("summary.json")), before);
    let forced = qsweep()
        .arg("design")
        .arg(&sweep)
        .arg("--out")
        .arg(&out)
        .arg("--force")
        .arg("--quiet")
        .output()
        .unwrap();
    ok(&forced);
}

/// The mass-spring model's parameters default to the thesis values, each
/// alone; a misspelt key is named with the key it stands for.
#[test]
fn mass_spring_parameters_default_and_misspellings_are_named() {
    let d = tempfile::tempdir().unwrap();
    let full = "parameters = { m1 = 2.29, m2 = 2.044, d1 = 3.12, d2 = 3.73, k = 400.0, km = 2.96, ky1 = 280.0, ky2 = 280.0 }";
    let none = derived_sweep(d.path(), "none", "mass_spring", &[(full, "")]);
    let one = derived_sweep(
        d.path(),
        "one",
        "mass_spring",
        &[(full, "parameters = { m2 = 2.4 }")],
    );
    let plant = |sweep: &std::path::Path, name: &str| {
        let out = d.path().join(name);
        common::design(sweep, &out);
        common::read_json(&out.join("plant.json"))
    };
    let shipped = plant(&common::sweep("mass_spring"), "shipped");
    assert_eq!(
        plant(&none, "none"),
        shipped,
        "the defaults are the thesis values"
    );
    assert_ne!(plant(&one, "one"), shipped, "m2 = 2.4 changes the plant");
    let bad = derived_sweep(
        d.path(),
        "bad",
        "mass_spring",
        &[("steady_error = 0.01 } }", "steady_eror = 0.01 } }")],
    );
    let o = common::design_output(&bad, &d.path().join("bad_out"));
    let err = input_error(&o);
    assert!(
        err.contains("steady_eror") && err.contains("did you mean `steady_error`"),
        "{err}"
    );
    let o = qsweep()
        .args(["design", "--set", "d-"])
        .arg(common::sweep("mass_spring"))
        .arg("--out")
        .arg(d.path().join("x"))
        .output()
        .unwrap();
    assert!(input_error(&o).contains("redirect"));
    // --from a design's folder points to its run directory
    let o = qsweep()
        .args(["design", "--from"])
        .arg(common::root().join("results/mass_spring/design"))
        .args(["--id", "3", "--out"])
        .arg(d.path().join("from"))
        .output()
        .unwrap();
    let err = input_error(&o);
    assert!(
        err.contains("a design's folder") && err.contains("--from takes its run directory"),
        "{err}"
    );
}
