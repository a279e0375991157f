//! `qsweep design --from RUN_DIR --id N` and `--frontier-row K`: a row of a
//! run rebuilt as one design, from the sweep file its run.json names, with
//! the axis values written through each axis's own `sets`.
//!
//! Reproduction is checked against the committed runs of every shipped
//! sweep (results/): the row's status equal, gamma equal within a relative
//! 1e-6. The grid solved its row warm-started from a neighbour's basis (or
//! by an interior point stopped early and polished), the design solves it
//! cold: both are certified optima of the same LP, which agree to the
//! solver's precision, not bit for bit (measured on 147 rows of the seven
//! runs: at most 1.3e-8 relative).

mod common;

use common::*;
use std::path::Path;

/// The runs the repository ships, each with its designs.csv.
const SHIPPED: [&str; 7] = [
    "double_tank",
    "mass_spring",
    "mass_spring_robust",
    "mass_spring_then",
    "quadruple_tank",
    "quadruple_tank_nmp",
    "quadruple_tank_split",
];

/// A CSV table as rows of (column, cell) maps.
fn table(p: &Path) -> Vec<std::collections::HashMap<String, String>> {
    table_rows(p)
}

/// `qsweep design --from RUN --ARG VALUE --out OUT`, run from the
/// repository's root (run.json names the sweep file relative to it); its
/// summary.json.
fn design_from(run: &str, arg: &str, value: usize, out: &Path) -> serde_json::Value {
    let o = qsweep()
        .current_dir(root())
        .args(["design", "--quiet", "--from"])
        .arg(Path::new("results").join(run))
        .arg(format!("--{arg}"))
        .arg(value.to_string())
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    ok(&o);
    read_json(&out.join("summary.json"))
}

fn assert_same_gamma(what: &str, row: &str, design: &serde_json::Value) {
    match (row.parse::<f64>().ok(), design.as_f64()) {
        (None, None) => {}
        (Some(a), Some(b)) => assert!(
            (a - b).abs() <= 1e-6 * a.abs().max(1.0),
            "{what}: the row's gamma {a}, the design's {b}"
        ),
        (a, b) => panic!("{what}: the row's gamma {a:?}, the design's {b:?}"),
    }
}

#[test]
fn a_designed_row_reproduces_its_status_and_gamma_in_every_shipped_run() {
    let tmp = tempfile::tempdir().unwrap();
    for run in SHIPPED {
        let rows = table(&root().join("results").join(run).join("designs.csv"));
        let n = rows.len();
        for id in [0, n / 3, n / 2, 2 * n / 3, n - 1] {
            let row = &rows[id];
            assert_eq!(row["design_id"], id.to_string(), "{run}: rows in id order");
            let s = design_from(run, "id", id, &tmp.path().join(format!("{run}-{id}")));
            let what = format!("{run} design {id}");
            assert_eq!(s["status"], row["status"].as_str(), "{what}");
            assert_eq!(
                s["from"]["status"],
                row["status"].as_str(),
                "{what}: summary.json's from"
            );
            assert_same_gamma(&what, &row["gamma"], &s["gamma"]);
        }
    }
}

#[test]
fn a_designed_frontier_row_reproduces_its_gamma() {
    let tmp = tempfile::tempdir().unwrap();
    let mut checked = 0;
    for run in SHIPPED {
        let path = root().join("results").join(run).join("frontier.csv");
        if !path.exists() {
            continue;
        }
        let rows = table(&path);
        // the first and the last row with a frontier value
        let ok: Vec<usize> = (0..rows.len())
            .filter(|&k| rows[k]["verdict"] == "ok")
            .collect();
        for k in [ok[0], ok[ok.len() - 1]] {
            let s = design_from(
                run,
                "frontier-row",
                k + 1,
                &tmp.path().join(format!("{run}-f{k}")),
            );
            let what = format!("{run} frontier row {}", k + 1);
            assert_eq!(s["status"], "solved", "{what}");
            assert_eq!(
                s["feasible"], true,
                "{what}: a frontier design meets its bounds"
            );
            assert_same_gamma(&what, &rows[k]["gamma"], &s["gamma"]);
            checked += 1;
        }
    }
    assert!(checked >= 10, "only {checked} frontier rows checked");
}

#[test]
fn a_row_sets_what_its_axis_sets_where_set_would_not() {
    // double_tank's actuator_limit sets only the upper pump limits (n->u
    // keeps lower = -0.5); the bare name under --set writes both signs of
    // every action bound
    let tmp = tempfile::tempdir().unwrap();
    let rows = table(&root().join("results/double_tank/designs.csv"));
    let id = rows
        .iter()
        .position(|r| r["actuator_limit"] == "3")
        .expect("a row at actuator_limit 3");
    design_from("double_tank", "id", id, &tmp.path().join("from"));
    let set = tmp.path().join("set");
    ok(&qsweep()
        .args(["design", "--quiet", "--set", "actuator_limit=3", "--out"])
        .arg(&set)
        .arg(sweep("double_tank"))
        .output()
        .unwrap());
    // (lower, upper) of n->u at sample 0, from responses.csv's bound columns
    let bounds = |dir: &Path| {
        let r = &table(&dir.join("responses.csv"))[0];
        (r["n->u.lower"].clone(), r["n->u.upper"].clone())
    };
    assert_eq!(
        bounds(&tmp.path().join("from")),
        ("-0.5".into(), "3".into())
    );
    assert_eq!(bounds(&set), ("-3".into(), "3".into()));
}

#[test]
fn a_changed_sweep_file_or_a_missing_row_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let sweep = small_sweep(tmp.path());
    let out = tmp.path().join("run");
    ok(&qsweep()
        .current_dir(tmp.path())
        .args(["run", "small.toml", "--quiet", "--out", "run"])
        .output()
        .unwrap());
    let from = |args: &[&str]| {
        qsweep()
            .current_dir(tmp.path())
            .args(["design", "--from", "run", "--out", "d"])
            .args(args)
            .output()
            .unwrap()
    };
    ok(&from(&["--id", "23"]));
    let e = input_error(&from(&["--id", "24"]));
    assert!(e.contains("designs.csv") && e.contains("0 to 23"), "{e}");
    let e = input_error(&from(&["--frontier-row", "1"]));
    assert!(e.contains("frontier.csv"), "{e}");
    let mut text = read_text(&sweep);
    text.push_str("# edited\n");
    std::fs::write(&sweep, text).unwrap();
    let e = input_error(&from(&["--id", "0"]));
    assert!(
        e.contains("run.json") && e.contains("has changed since this run"),
        "{e}"
    );
    assert!(out.join("designs.csv").exists());
}
