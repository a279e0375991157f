//! Shared by the integration tests: the binary, the repository's files,
//! small sweeps derived from the shipped ones, and a fixed proptest seed
//! (so that `cargo test`, and CI, is reproducible;
//! `QSWEEP_PROPTEST_SEED=<u64>` explores others).
#![allow(dead_code)] // each test crate uses its own part of this

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The qsweep binary under test.
pub fn qsweep() -> Command {
    Command::new(env!("CARGO_BIN_EXE_qsweep"))
}

/// The repository's root.
pub fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// A shipped sweep file.
pub fn sweep(name: &str) -> PathBuf {
    root().join("sweeps").join(format!("{name}.toml"))
}

/// A file's bytes.
pub fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// A text file's contents.
pub fn read_text(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// A JSON file's value.
pub fn read_json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&read_text(p)).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// A CSV table as rows of (column, cell) maps.
pub fn table_rows(p: &Path) -> Vec<std::collections::HashMap<String, String>> {
    let mut r = csv::Reader::from_path(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let header: Vec<String> = r.headers().unwrap().iter().map(str::to_string).collect();
    r.records()
        .map(|rec| {
            header
                .iter()
                .cloned()
                .zip(rec.unwrap().iter().map(str::to_string))
                .collect()
        })
        .collect()
}

/// The command `qsweep run SWEEP --out OUT ARGS...`.
pub fn run_command(args: &[&str], sweep: &Path, out: &Path) -> Command {
    let mut c = qsweep();
    c.arg("run").arg(sweep).arg("--out").arg(out).args(args);
    c
}

/// `qsweep run SWEEP --out OUT ARGS...`, run to its end.
pub fn run(args: &[&str], sweep: &Path, out: &Path) -> Output {
    run_command(args, sweep, out).output().unwrap()
}

/// `qsweep design SWEEP --out OUT`, run to its end.
pub fn design_output(sweep: &Path, out: &Path) -> Output {
    qsweep()
        .arg("design")
        .arg(sweep)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

/// `qsweep design SWEEP --out OUT`, asserted to succeed; its output.
pub fn design(sweep: &Path, out: &Path) -> Output {
    let o = design_output(sweep, out);
    ok(&o);
    o
}

/// Asserts a zero exit code, showing stderr otherwise.
pub fn ok(o: &Output) {
    assert!(
        o.status.success(),
        "exit {:?}: {}",
        o.status.code(),
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Asserts exit code 2 and one line on stderr; returns that line.
pub fn input_error(o: &Output) -> String {
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(2), "stderr: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    err
}

/// A shipped sweep's text with replacements, written into `dir`.
pub fn derived_sweep(dir: &Path, name: &str, from: &str, edits: &[(&str, &str)]) -> PathBuf {
    let mut text = std::fs::read_to_string(sweep(from)).unwrap();
    for (a, b) in edits {
        assert!(text.contains(a), "{from}.toml has no {a:?}");
        text = text.replace(a, b);
    }
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

/// A small tank sweep (24 designs: 3 settle times, 2 steady errors, 2 pump
/// limits, 2 Q orders), with a settle-time `[frontier]` or without.
fn small_tank(dir: &Path, frontier: bool) -> PathBuf {
    let text = std::fs::read_to_string(sweep("double_tank")).unwrap();
    let base = &text[..text.find("[sweep]").unwrap()];
    let tail = if frontier {
        "\n[frontier]\nminimize = \"settle_time\"\n"
    } else {
        ""
    };
    let p = dir.join(if frontier {
        "small_frontier.toml"
    } else {
        "small.toml"
    });
    std::fs::write(
        &p,
        format!(
            "{base}[sweep]\nsettle_time = [20, 25, 30]\nsteady_error = [0.01, 0.02]\nactuator_limit = {{ values = [1.5, 2], sets = [\"d->u.upper\", \"n->u.upper\"] }}\nq_order = [5, 10]\n{tail}"
        ),
    )
    .unwrap();
    p
}

/// [`small_tank`] without a frontier.
pub fn small_sweep(dir: &Path) -> PathBuf {
    small_tank(dir, false)
}

/// [`small_tank`] with a settle-time frontier.
pub fn small_frontier_sweep(dir: &Path) -> PathBuf {
    small_tank(dir, true)
}

/// `qsweep merge PARTS --out OUT`.
pub fn merge(parts: &Path, out: &Path) -> Output {
    qsweep()
        .arg("merge")
        .arg(parts)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

/// A proptest configuration with `cases` cases and a fixed seed.
pub fn seeded(cases: u32) -> proptest::test_runner::Config {
    let seed = std::env::var("QSWEEP_PROPTEST_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20_261_213);
    proptest::test_runner::Config {
        cases,
        rng_seed: proptest::test_runner::RngSeed::Fixed(seed),
        ..proptest::test_runner::Config::default()
    }
}

/// A JSON array of rows as a matrix.
pub fn matrix(v: &serde_json::Value) -> Vec<Vec<f64>> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|r| {
            r.as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect()
        })
        .collect()
}

pub fn mat_vec(m: &[Vec<f64>], x: &[f64]) -> Vec<f64> {
    m.iter()
        .map(|r| r.iter().zip(x).map(|(a, b)| a * b).sum())
        .collect()
}

/// The controller of a controller.json-format file (`a, b, c, d`),
/// simulated against the shipped double tank written as its own
/// difference equation (not the library's realization), with the plant
/// input d - u, reproduces the `d->u`, `d->y`, `n->u`, `n->y` columns of a
/// responses.csv (1e-9).
pub fn check_tank_controller(controller: &Path, responses: &Path) {
    let c = read_json(controller);
    let (a, b, cc, d) = (
        matrix(&c["a"]),
        matrix(&c["b"]),
        matrix(&c["c"]),
        matrix(&c["d"]),
    );
    let nk = a.len();
    let mut rdr = csv::Reader::from_path(responses).unwrap();
    let header: Vec<String> = rdr.headers().unwrap().iter().map(String::from).collect();
    let rows: Vec<Vec<String>> = rdr
        .records()
        .map(|r| r.unwrap().iter().map(String::from).collect())
        .collect();
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    for (input, (du, yn)) in [("d", (1.0, 0.0)), ("n", (0.0, 1.0))] {
        // y(k) = 1.65 y(k-1) - 0.68 y(k-2) + 0.030 v(k-1) + 0.026 v(k-2), v = d - u
        let (mut y1, mut y2, mut v1, mut v2) = (0.0, 0.0, 0.0, 0.0);
        let mut xc = vec![0.0; nk];
        for (k, row) in rows.iter().enumerate() {
            let y = 1.65 * y1 - 0.68 * y2 + 0.030 * v1 + 0.026 * v2;
            let meas = y + yn;
            let u = mat_vec(&cc, &xc)[0] + d[0][0] * meas;
            let bx = mat_vec(&a, &xc);
            for i in 0..nk {
                xc[i] = bx[i] + b[i][0] * meas;
            }
            let got_u: f64 = row[col(&format!("{input}->u"))].parse().unwrap();
            let got_y: f64 = row[col(&format!("{input}->y"))].parse().unwrap();
            assert!(
                (got_u - u).abs() < 1e-9 * u.abs().max(1.0),
                "{input}->u at {k}: {got_u} vs {u}"
            );
            assert!(
                (got_y - meas).abs() < 1e-9 * meas.abs().max(1.0),
                "{input}->y at {k}: {got_y} vs {meas}"
            );
            let v = du - u;
            y2 = y1;
            y1 = y;
            v2 = v1;
            v1 = v;
        }
    }
}

/// num and den of the random plant: poles (re, im), im != 0 giving the
/// pair re ± im i; a zero only when the denominator has degree >= 2
/// (strictly proper).
pub fn num_den(poles: &[(f64, f64)], zero: f64, gain: f64) -> (Vec<f64>, Vec<f64>) {
    let mut roots = Vec::new();
    for (re, im) in poles {
        roots.push(nalgebra::Complex::new(*re, *im));
        if *im != 0.0 {
            roots.push(nalgebra::Complex::new(*re, -*im));
        }
    }
    let den = qsweep::core::riccati::poly_from_roots(&roots);
    let num = if den.len() > 2 {
        vec![gain, -gain * zero]
    } else {
        vec![gain]
    };
    (num, den)
}

/// The discrete plant (h = 1) of [`num_den`], output `y`.
pub fn plant(poles: &[(f64, f64)], zero: f64, gain: f64) -> qsweep::core::plant::Plant {
    let (num, den) = num_den(poles, zero, gain);
    qsweep::core::plant::Plant::from_transfer_function(
        &qsweep::core::lti::TransferFunction { num, den },
        qsweep::core::plant::TimeDomain::Discrete,
        1.0,
        "y".into(),
    )
    .unwrap()
}

/// A random pole of [`plant`]: real in (-1.3, 1.3) (stable or not), or a
/// complex pair inside the unit circle.
pub fn pole() -> impl proptest::strategy::Strategy<Value = (f64, f64)> {
    use proptest::strategy::Strategy;
    proptest::prop_oneof![
        (-1.3f64..1.3).prop_map(|r| (r, 0.0)),
        (-0.9f64..0.9, 0.05f64..0.8).prop_map(|(r, i)| (r, i)),
    ]
}

/// Every design of a grid solved by the fast path as the run solves it:
/// row-major, each from the first of its warm predecessors' optimal bases
/// that reaches its optimum (`Grid::warm_predecessors`: the root of a
/// warm-start tree cold, keeping its basis for its children), on its
/// plant value's prepared plant.
pub fn solve_as_the_run_does(
    plants: &qsweep::batch::plants::PreparedPlants,
    grid: &qsweep::batch::grid::Grid,
) -> Vec<qsweep::core::design::DesignResult> {
    use qsweep::batch::runner::{warm_bases, warm_start};
    use qsweep::core::design::{SolveOptions, Solver, solve_design};
    let mut bases: std::collections::HashMap<u64, qsweep::core::design::DesignBases> =
        Default::default();
    let mut out = Vec::with_capacity(grid.count as usize);
    for id in 0..grid.count {
        let point = grid.point(id);
        let prep = plants.of(grid, id);
        let starts = warm_bases(prep, grid, id, Solver::Fast, &|p| bases.get(&p).cloned());
        let start = warm_start(Solver::Fast, &starts);
        let mut r =
            solve_design(prep, &point, &SolveOptions::new(Solver::Fast).warm(start)).unwrap();
        bases.insert(id, r.take_bases());
        out.push(r);
    }
    out
}

/// `qsweep design` of a sweep file with `text` in `dir`: exit code 2, one
/// line on stderr naming the file and containing `key`, nothing written.
/// `what` names the case in failures.
pub fn assert_bad_design_input(dir: &Path, what: &str, text: &str, key: &str) {
    let file = dir.join("bad.toml");
    std::fs::write(&file, text).unwrap();
    let out = dir.join("out");
    let o = design_output(&file, &out);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{what}: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{what}: {err}");
    assert!(err.contains(&file.display().to_string()), "{what}: {err}");
    assert!(err.contains(key), "{what}: expected `{key}` in {err}");
    assert!(!out.exists(), "{what}: output written");
}

/// A solved design's step LP: its rows without peak rows (nor a second
/// stage's), as `solve_design` assembles them.
pub fn step_lp(
    prep: &qsweep::core::design::PreparedPlant,
    point: &qsweep::core::design::DesignPoint,
    r: &qsweep::core::design::DesignResult,
) -> qsweep::core::lp::LpProblem {
    qsweep::core::lp::LpProblem::assemble(
        &prep.markov,
        &r.expanded,
        point.q_order,
        point.horizon,
        point.steady_state,
    )
    .unwrap()
}
