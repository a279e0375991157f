//! `qsweep design` through the binary, on temporary directories.

mod common;

use common::{check_tank_controller, design, matrix, qsweep, read_json, sweep};

#[test]
fn design_writes_the_three_files() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ms");
    let o = qsweep()
        .args(["design"])
        .arg(sweep("mass_spring"))
        .args(["--set", "steady_state=horizon", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("mass_spring: solved"), "{stdout}");
    let s = read_json(&out.join("summary.json"));
    assert_eq!(s["status"], "solved");
    assert_eq!(s["feasible"], true);
    assert_eq!(s["controller_order"], 12);
    assert_eq!(s["steady_state"], "horizon");
    assert!(s["verification"]["max_prediction_error"].as_f64().unwrap() < 1e-8);
    let c = read_json(&out.join("controller.json"));
    assert_eq!(matrix(&c["a"]).len(), 12);
    assert_eq!(c["q"].as_array().unwrap().len(), 9);
    let csv = std::fs::read_to_string(out.join("responses.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 58); // header + samples 0..=3N
}

/// The exported controller, simulated against the tank written as its own
/// difference equation (not the library's realization), with the plant
/// input d - u, reproduces the responses the tool reports.
#[test]
fn exported_controller_reproduces_reported_responses() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("tank");
    design(&sweep("double_tank"), &out);
    check_tank_controller(&out.join("controller.json"), &out.join("responses.csv"));
}

const TANK: &str = r#"name = "bad"
[plant]
time = "discrete"
sample_time = 1.0
num = [0.030, 0.026]
den = [1.0, -1.65, 0.68]
[design]
horizon = 49
q_order = 15
[bounds]
"d->u" = { action = { desired = 1.0, upper = 2.0 } }
"d->y" = { reject = { desired = 0.0, limit = 1.0, settle_time = 25.0, steady_error = 0.01 } }
"#;

const SS: &str = r#"name = "bad"
[plant]
time = "discrete"
sample_time = 1.0
a = [[1.5, 0.0], [0.0, 0.5]]
b = [0.0, 1.0]
outputs = { y = [1.0, 1.0] }
[design]
horizon = 10
q_order = 3
[bounds]
"d->y" = { reject = { desired = 0.0, limit = 1.0 } }
"#;

/// Each bad input: exit code 2, one line on stderr naming the file and the
/// key, nothing written.
#[test]
fn bad_input_is_a_one_line_error_with_exit_code_2() {
    let cases: Vec<(&str, String, &str)> = vec![
        (
            "malformed TOML",
            TANK.replace("horizon = 49", "horizon = = 49"),
            "line 8",
        ),
        (
            "unknown key",
            TANK.replace("q_order = 15", "q_order = 15\nqorder = 3"),
            "design.qorder",
        ),
        (
            "unknown output",
            TANK.replace("\"d->y\"", "\"d->y2\""),
            "bounds.\"d->y2\"",
        ),
        (
            "matrix sizes",
            SS.replace("b = [0.0, 1.0]", "b = [0.0, 1.0, 2.0]"),
            "plant.b",
        ),
        (
            "matrix sizes (C)",
            SS.replace("y = [1.0, 1.0]", "y = [1.0]"),
            "plant.outputs.y",
        ),
        (
            "non-strictly-proper",
            TANK.replace("num = [0.030, 0.026]", "num = [1.0, 0.030, 0.026]"),
            "plant.num",
        ),
        (
            "unstabilizable",
            SS.to_string(),
            "plant: (A, B) is not stabilizable",
        ),
        (
            "none on unstable",
            TANK.replace("den = [1.0, -1.65, 0.68]", "den = [1.0, -2.0, 0.68]")
                .replace("q_order = 15", "q_order = 15\nstabilizer = \"none\""),
            "design.stabilizer",
        ),
        (
            "horizon 0",
            TANK.replace("horizon = 49", "horizon = 0"),
            "design.horizon",
        ),
        (
            "negative sample time",
            TANK.replace("sample_time = 1.0", "sample_time = -1.0"),
            "plant.sample_time",
        ),
        (
            "desired outside bounds",
            TANK.replace("desired = 1.0, upper = 2.0", "desired = 1.0, upper = 0.8"),
            "bounds.\"d->u\".action.upper",
        ),
        (
            "bad name",
            TANK.replace("name = \"bad\"", "name = \"../x\""),
            "name",
        ),
        (
            "missing table",
            TANK.replace("[bounds]", "[bound]"),
            "bound",
        ),
        (
            "unknown baseline kind",
            format!("{TANK}[[baseline]]\nname = \"x\"\nkind = \"lqg\"\n"),
            "baseline[0].kind",
        ),
        (
            "baseline without kp",
            format!("{TANK}[[baseline]]\nname = \"x\"\nkind = \"pi\"\nki = 1.0\n"),
            "baseline[0].kp",
        ),
    ];
    let dir = tempfile::tempdir().unwrap();
    for (what, text, key) in cases {
        common::assert_bad_design_input(dir.path(), what, &text, key);
    }
}

#[test]
fn bad_overrides_are_input_errors() {
    let dir = tempfile::tempdir().unwrap();
    for set in [
        "q_order=-1",
        "nonsense=1",
        "steady_state=forever",
        "d->u.limit=2",
        "q_order",
    ] {
        let o = qsweep()
            .arg("design")
            .arg(sweep("double_tank"))
            .args(["--set", set, "--out"])
            .arg(dir.path().join("o"))
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{set}");
        assert!(
            String::from_utf8_lossy(&o.stderr).contains("--set"),
            "{set}"
        );
        assert!(!dir.path().join("o").exists());
    }
}

#[test]
fn infeasible_lp_is_a_status_not_a_crash() {
    // a hard zero steady band from sample 1 on d->y cannot be met
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("hard.toml");
    std::fs::write(
        &file,
        TANK.replace(
            "limit = 1.0, settle_time = 25.0, steady_error = 0.01",
            "limit = 1.0, settle_time = 1.0, steady_error = 0.0",
        ),
    )
    .unwrap();
    let out = dir.path().join("o");
    design(&file, &out);
    let s = read_json(&out.join("summary.json"));
    assert_eq!(s["status"], "infeasible");
    assert_eq!(s["feasible"], false);
    assert!(!out.join("controller.json").exists());
}

/// The tank's `[[baseline]]` (the thesis PI): reported stable, with its
/// gamma-equivalent from the simulation and from the closed loop's Markov
/// parameters in agreement, and worse than the optimized design's gamma.
#[test]
fn design_reports_the_pi_baseline_next_to_the_optimum() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("tank");
    let o = design(&sweep("double_tank"), &out);
    assert!(String::from_utf8_lossy(&o.stdout).contains("baseline PI"));
    let s = read_json(&out.join("summary.json"));
    let b = &s["baselines"][0];
    assert_eq!(b["stable"], true);
    let (g1, g2) = (
        b["gamma_equivalent"].as_f64().unwrap(),
        b["gamma_equivalent_markov"].as_f64().unwrap(),
    );
    assert!((g1 - g2).abs() <= 1e-9 * g1.abs().max(1.0), "{g1} vs {g2}");
    assert!(g1 > s["gamma"].as_f64().unwrap());
}
