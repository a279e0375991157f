//! Plant-parameter axes (`plant.NAME`): a sweep over plant values gives,
//! for every value, the rows and frontier of the sweep with that value
//! written into the file, byte for byte (the designs of a plant value share
//! its own prepared plant, warm-start trees and m* LPs, and nothing of
//! another's); `--set plant.NAME` on `qsweep design` is the same as the
//! value in the file; shards merge to the whole run; bad plant axes are a
//! one-line exit-2 error that writes nothing.

mod common;

use std::path::{Path, PathBuf};

use common::{derived_sweep, input_error, merge, ok, qsweep, read, read_json, read_text, run};

/// The mass-spring sweep with its `[sweep]` and `[frontier]` tables
/// replaced by `sweep` (and a settle-time frontier), `edits` applied to
/// the rest first.
fn mass_spring(dir: &Path, name: &str, edits: &[(&str, &str)], sweep: &str) -> PathBuf {
    let mut text = std::fs::read_to_string(common::sweep("mass_spring")).unwrap();
    for (a, b) in edits {
        assert!(text.contains(a), "mass_spring.toml has no {a:?}");
        text = text.replace(a, b);
    }
    let base = &text[..text.find("[sweep]").unwrap()];
    let base = base.replace("name = \"mass_spring\"", &format!("name = \"{name}\""));
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(
        &p,
        format!("{base}[sweep]\n{sweep}\n[frontier]\nminimize = \"settle_time\"\n"),
    )
    .unwrap();
    p
}

/// A CSV file's header and rows.
fn csv_rows(p: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = read_text(p);
    let mut lines = text.lines();
    let head = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (head, rows)
}

/// The rows of `axis_dir`'s `file` whose column `column` holds `value`,
/// without that column (and, for designs.csv, without design_id), as the
/// run of one plant value writes them.
fn rows_of_value(axis_dir: &Path, file: &str, column: &str, value: &str) -> Vec<Vec<String>> {
    let (head, rows) = csv_rows(&axis_dir.join(file));
    let c = head
        .iter()
        .position(|h| h == column)
        .expect("the axis column");
    let skip_id = file == "designs.csv";
    rows.into_iter()
        .filter(|r| r[c] == value)
        .map(|r| {
            r.into_iter()
                .enumerate()
                .filter(|(i, _)| *i != c && !(skip_id && *i == 0))
                .map(|(_, x)| x)
                .collect()
        })
        .collect()
}

/// `dir`'s `file` as [`rows_of_value`] gives it (without design_id).
fn rows_alone(dir: &Path, file: &str) -> Vec<Vec<String>> {
    let (_, rows) = csv_rows(&dir.join(file));
    let skip_id = file == "designs.csv";
    rows.into_iter()
        .map(|r| r.into_iter().skip(skip_id as usize).collect())
        .collect()
}

const LOAD_AXES: &str = "settle_time = [0.4, 0.5, 0.6, 0.8]\nsteady_error = [0.05]\nactuator_limit = [2, 4]\nq_order = [4, 12]\n";

#[test]
fn a_load_mass_axis_gives_the_rows_of_each_load_run_alone() {
    let dir = tempfile::tempdir().unwrap();
    // the plant axis innermost: consecutive designs alternate plant values
    let axis = mass_spring(
        dir.path(),
        "load",
        &[],
        &format!("{LOAD_AXES}\"plant.m2\" = [2.044, 2.4528]\n"),
    );
    let out = dir.path().join("axis");
    ok(&run(&["--quiet"], &axis, &out));
    let (head, rows) = csv_rows(&out.join("designs.csv"));
    assert_eq!(rows.len(), 4 * 2 * 2 * 2);
    let m2 = head.iter().position(|h| h == "plant.m2").unwrap();
    let q = head.iter().position(|h| h == "q_order").unwrap();
    let st = head.iter().position(|h| h == "settle_time").unwrap();
    // design_id row-major: the last axis fastest
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(r[0], i.to_string());
        assert_eq!(r[m2], ["2.044", "2.4528"][i % 2]);
        assert_eq!(r[q], ["4", "12"][(i / 2) % 2]);
        assert_eq!(
            r[head.iter().position(|h| h == "actuator_limit").unwrap()],
            ["2", "4"][(i / 4) % 2]
        );
        assert_eq!(r[st], ["0.4", "0.5", "0.6", "0.8"][i / 8]);
    }
    let mut limits = Vec::new();
    for m in ["2.044", "2.4528"] {
        let alone = mass_spring(
            dir.path(),
            &format!("m{}", m.replace('.', "_")),
            &[("m2 = 2.044", &format!("m2 = {m}"))],
            LOAD_AXES,
        );
        let o = dir.path().join(format!("alone{m}"));
        ok(&run(&["--quiet"], &alone, &o));
        for file in ["designs.csv", "frontier.csv"] {
            let want = rows_alone(&o, file);
            assert!(!want.is_empty());
            assert_eq!(
                rows_of_value(&out, file, "plant.m2", m),
                want,
                "{file} at m2 = {m}"
            );
        }
        let (h, r) = csv_rows(&o.join("designs.csv"));
        let g = h.iter().position(|x| x == "gamma_limit").unwrap();
        limits.push(r.iter().map(|r| r[g].clone()).collect::<Vec<_>>());
        assert!(
            r.iter()
                .any(|r| r[h.iter().position(|x| x == "feasible").unwrap()] == "true")
        );
    }
    // the two loads' m* LPs differ: one shared limit table would mix them
    assert!(limits[0].iter().zip(&limits[1]).all(|(a, b)| a != b));
    // run.json lists the plant axis with what it sets
    let j = read_json(&out.join("run.json"));
    let a = &j["axes"][4];
    assert_eq!(a["name"], "plant.m2");
    assert_eq!(a["sets"][0], "plant.m2");
}

#[test]
fn a_sample_time_axis_resolves_each_frontier_in_its_own_samples() {
    let dir = tempfile::tempdir().unwrap();
    let axes = "settle_time = [0.4, 0.5, 0.6, 0.8, 1.1]\nsteady_error = [0.05]\nactuator_limit = [2, 4]\nq_order = [8]\n";
    // horizon 30: settle 1.1 s lies within it at both sample times (a
    // settle time past the horizon is no design)
    let horizon = ("horizon = 19 ", "horizon = 30 ");
    let axis = mass_spring(
        dir.path(),
        "h",
        &[horizon],
        &format!("\"plant.sample_time\" = [0.04, 0.05]\n{axes}"),
    );
    let out = dir.path().join("axis");
    ok(&run(&["--quiet"], &axis, &out));
    for h in ["0.04", "0.05"] {
        let alone = mass_spring(
            dir.path(),
            &format!("h{}", h.replace('.', "_")),
            &[
                horizon,
                ("sample_time = 0.05 ", &format!("sample_time = {h} ")),
            ],
            axes,
        );
        let o = dir.path().join(format!("alone{h}"));
        ok(&run(&["--quiet"], &alone, &o));
        for file in ["designs.csv", "frontier.csv"] {
            assert_eq!(
                rows_of_value(&out, file, "plant.sample_time", h),
                rows_alone(&o, file),
                "{file} at h = {h}"
            );
        }
    }
    // each frontier value is k h of its own h, k its settle sample
    let (head, rows) = csv_rows(&out.join("frontier.csv"));
    let col = |n: &str| head.iter().position(|h| h == n).unwrap();
    let mut found = 0;
    for r in &rows {
        let h: f64 = r[col("plant.sample_time")].parse().unwrap();
        if r[col("settle_time")].is_empty() {
            continue;
        }
        let t: f64 = r[col("settle_time")].parse().unwrap();
        let k: f64 = r[col("settle_sample")].parse().unwrap();
        assert!((t - k * h).abs() < 1e-12, "{r:?}");
        found += 1;
    }
    assert!(found >= 2, "frontier values at both sample times: {rows:?}");
}

/// A settle time past the horizon (its steady band would start after
/// sample N) is no design: `invalid_spec` in the grid, never a frontier
/// value, and refused by `qsweep design` (exit 2, naming the key).
#[test]
fn a_settle_time_past_the_horizon_is_invalid_and_no_frontier_reports_it() {
    let dir = tempfile::tempdir().unwrap();
    // horizon 19: N h = 0.76 s at h = 0.04, 0.95 s at 0.05
    let axes = "settle_time = [0.4, 0.6, 0.8]\nsteady_error = [0.05]\nactuator_limit = [2, 4]\nq_order = [8]\n";
    let file = mass_spring(
        dir.path(),
        "past",
        &[],
        &format!("\"plant.sample_time\" = [0.04, 0.05, 0.07]\n{axes}"),
    );
    let out = dir.path().join("past");
    ok(&run(&["--quiet"], &file, &out));
    let (head, rows) = csv_rows(&out.join("designs.csv"));
    let col = |n: &str| head.iter().position(|h| h == n).unwrap();
    let mut past = 0;
    for r in &rows {
        let h: f64 = r[col("plant.sample_time")].parse().unwrap();
        let t: f64 = r[col("settle_time")].parse().unwrap();
        let beyond = (t / h + 1e-9).floor() > 19.0;
        assert_eq!(r[col("status")] == "invalid_spec", beyond, "{r:?}");
        past += beyond as usize;
    }
    assert_eq!(past, 2, "settle 0.8 s at h = 0.04, both actuator limits");
    let (head, rows) = csv_rows(&out.join("frontier.csv"));
    let col = |n: &str| head.iter().position(|h| h == n).unwrap();
    for r in &rows {
        if let Ok(k) = r[col("settle_sample")].parse::<usize>() {
            assert!(k <= 19, "a frontier past the horizon: {r:?}");
        }
    }
    let o = qsweep()
        .arg("design")
        .arg(&file)
        .args([
            "--set",
            "plant.sample_time=0.04",
            "--set",
            "settle_time=0.8",
            "--out",
        ])
        .arg(dir.path().join("d"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("settle_time")
            && err.contains("after the horizon 19")
            && err.lines().count() == 1,
        "{err}"
    );
    assert!(!dir.path().join("d").exists());
}

/// `qsweep design FILE --out OUT --set ...`, asserted to succeed.
fn design_with(file: &Path, out: &Path, sets: &[&str]) {
    let mut c = qsweep();
    c.arg("design").arg(file).arg("--out").arg(out);
    for s in sets {
        c.arg("--set").arg(s);
    }
    ok(&c.output().unwrap());
}

#[test]
fn setting_the_paper_s_p_plus_values_on_p_minus_designs_the_p_plus_file() {
    // sweeps/quadruple_tank_nmp.toml is P- with P+'s levels, pump gains and
    // flow splits written in (and no m* LP): the same design from --set
    let dir = tempfile::tempdir().unwrap();
    let minus = dir.path().join("minus");
    design_with(
        &common::sweep("quadruple_tank"),
        &minus,
        &[
            "plant.h1=12.6",
            "plant.h2=13.0",
            "plant.h3=4.8",
            "plant.h4=4.9",
            "plant.k1=3.14",
            "plant.k2=3.29",
            "plant.gamma1=0.43",
            "plant.parameters.gamma2=0.34",
            "gamma_limit=false",
        ],
    );
    let plus = dir.path().join("plus");
    design_with(&common::sweep("quadruple_tank_nmp"), &plus, &[]);
    for f in ["controller.json", "responses.csv", "frequency.csv"] {
        assert_eq!(read(&minus.join(f)), read(&plus.join(f)), "{f}");
    }
    let strip = |p: &Path| {
        let mut j = read_json(&p.join("summary.json"));
        let o = j.as_object_mut().unwrap();
        o.remove("name");
        o.remove("sweep_file");
        j
    };
    assert_eq!(strip(&minus), strip(&plus));
}

#[test]
fn shards_of_a_plant_axis_sweep_merge_to_the_whole_run() {
    let dir = tempfile::tempdir().unwrap();
    let s = mass_spring(
        dir.path(),
        "load",
        &[],
        &format!("\"plant.m2\" = [2.044, 2.4528]\n{LOAD_AXES}"),
    );
    let whole = dir.path().join("whole");
    ok(&run(&["--quiet"], &s, &whole));
    let parts = dir.path().join("parts");
    ok(&run(&["--quiet", "--shard", "1/2"], &s, &parts));
    ok(&run(&["--quiet", "--shard", "2/2"], &s, &parts));
    let merged = dir.path().join("merged");
    ok(&merge(&parts, &merged));
    assert_eq!(
        read(&merged.join("designs.csv")),
        read(&whole.join("designs.csv"))
    );
}

/// `qsweep run` of `file`: exit 2, one line naming the file and `key`
/// (and `also`), nothing written.
fn assert_bad_run(dir: &Path, file: &Path, key: &str, also: &str) {
    let out = dir.join("out");
    let o = run(&["--quiet"], file, &out);
    let err = input_error(&o);
    assert!(err.contains(&file.display().to_string()), "{err}");
    assert!(err.contains(key), "expected `{key}` in {err}");
    assert!(err.contains(also), "expected `{also}` in {err}");
    assert!(!out.exists(), "{key}: output written");
}

#[test]
fn bad_plant_axes_are_one_line_errors_that_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cases: [(&str, &str, &str); 8] = [
        (
            "\"plant.mass\" = [1, 2]\n",
            "sweep.\"plant.mass\"",
            "unknown key",
        ),
        ("\"plant.m2\" = [2, -1]\n", "sweep.\"plant.m2\"", "value -1"),
        (
            "\"plant.sample_time\" = [0.05, 0]\n",
            "sweep.\"plant.sample_time\"",
            "positive sample time",
        ),
        (
            "mix = { values = [2, 3], sets = [\"plant.m2\", \"d->u.upper\"] }\n",
            "sweep.mix.sets",
            "plant values only",
        ),
        (
            "\"plant.m2\" = [2, 3]\nload = { values = [2.5], sets = [\"plant.parameters.m2\"] }\n",
            "sweep.load",
            "sets a field",
        ),
        (
            "mix = { values = [1, 2], sets = [\"plant.sample_time\", \"q_order\"] }\n",
            "sweep.mix.sets",
            "plant values only",
        ),
        // one axis writing one field twice: the last entry would win and
        // the axis' column would mislabel the rows
        (
            "twice = { values = [2, 3], sets = [\"plant.m2\", { field = \"plant.m2\", scale = 2 }] }\n",
            "sweep.twice.sets",
            "`plant.m2` and `2*plant.m2` set the same field",
        ),
        (
            "twice = { values = [2, 3], sets = [\"d->u.upper\", \"d->u.upper\"] }\n",
            "sweep.twice.sets",
            "set the same field",
        ),
    ];
    for (i, (axis, key, also)) in cases.iter().enumerate() {
        let f = mass_spring(d, &format!("bad{i}"), &[], &format!("{axis}{LOAD_AXES}"));
        assert_bad_run(d, &f, key, also);
    }
    // a flow split outside [0, 1] on the quadruple tank
    let f = derived_sweep(
        d,
        "tank",
        "quadruple_tank",
        &[(
            "q_order        = [2, 4, 8, 16, 24]",
            "\"plant.gamma1\" = [0.7, 1.2]",
        )],
    );
    assert_bad_run(d, &f, "sweep.\"plant.gamma1\"", "flow split");
    // a transfer function has no parameters to set
    let f = derived_sweep(
        d,
        "dt",
        "double_tank",
        &[("[sweep]", "[sweep]\n\"plant.gain\" = [1, 2]")],
    );
    assert_bad_run(d, &f, "sweep.\"plant.gain\"", "only plant.sample_time");
    // a peak band that a longer sample time puts beyond Nyquist (pi/h)
    let f = derived_sweep(
        d,
        "robust",
        "mass_spring_robust",
        &[
            ("peak = 2.0 }", "peak = 2.0, peak_band = [0.0, 60.0] }"),
            ("[sweep]", "[sweep]\n\"plant.sample_time\" = [0.05, 0.06]"),
        ],
    );
    assert_bad_run(d, &f, "sweep.\"plant.sample_time\"", "peak_band");
    // --set on qsweep design
    let out = d.join("out");
    let o = qsweep()
        .arg("design")
        .arg(common::sweep("mass_spring"))
        .arg("--out")
        .arg(&out)
        .args(["--set", "plant.k=-3"])
        .output()
        .unwrap();
    let err = input_error(&o);
    assert!(
        err.contains("--set plant.k") && err.contains("positive"),
        "{err}"
    );
    assert!(!out.exists());
}
