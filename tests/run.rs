//! `qsweep run`, `plan` and `merge` through the binary, on temporary
//! directories.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{merge, ok, qsweep, read, root, run, small_sweep, sweep};
use qsweep::batch::frontier::LOOSENING_AXES;

/// A mass-spring sweep of 224 designs (all settle times and steady errors,
/// two actuator limits, two Q orders) with its frontier: a few seconds.
fn medium_sweep(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(sweep("mass_spring")).unwrap();
    let text = text
        .replace(
            "actuator_limit = [1, 1.5, 2, 3, 4, 6, 8]",
            "actuator_limit = [2, 4]",
        )
        .replace(
            "q_order        = [4, 6, 8, 10, 12, 15, 19]",
            "q_order = [8, 19]",
        );
    assert!(text.contains("q_order = [8, 19]") && text.contains("actuator_limit = [2, 4]"));
    let p = dir.join("medium.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// The mass-spring grid with two Q orders (784 designs, a few seconds on
/// one thread): long enough to be interrupted after its first batch.
fn signal_sweep(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(sweep("mass_spring"))
        .unwrap()
        .replace(
            "q_order        = [4, 6, 8, 10, 12, 15, 19]",
            "q_order = [8, 19]",
        );
    assert!(text.contains("q_order = [8, 19]"));
    let p = dir.join("signal.toml");
    std::fs::write(&p, text).unwrap();
    p
}

struct Row {
    values: Vec<f64>,
    status: String,
    gamma: Option<f64>,
    feasible: bool,
    gamma_limit: Option<f64>,
}

fn rows(csv_path: &Path) -> (Vec<String>, Vec<Row>) {
    let mut r = csv::Reader::from_path(csv_path).unwrap();
    let h: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    // the axes sit between design_id and status; the rest by name
    let naxes = h.iter().position(|c| c == "status").unwrap() - 1;
    let col = |name: &str| h.iter().position(|c| c == name).unwrap();
    let (status, gamma, feasible, limit) = (
        col("status"),
        col("gamma"),
        col("feasible"),
        col("gamma_limit"),
    );
    let mut out = Vec::new();
    for (i, rec) in r.records().enumerate() {
        let rec = rec.unwrap();
        assert_eq!(rec[0].parse::<usize>().unwrap(), i, "design_id order");
        out.push(Row {
            values: (1..=naxes).map(|k| rec[k].parse().unwrap()).collect(),
            status: rec[status].to_string(),
            gamma: rec[gamma].parse().ok(),
            feasible: &rec[feasible] == "true",
            gamma_limit: rec[limit].parse().ok(),
        });
    }
    (h[1..=naxes].to_vec(), out)
}

/// gamma is non-increasing along every loosening axis (a larger settle
/// time, steady error, actuator limit, Q order or peak bound: the others
/// are skipped), within 1e-7 relative,
/// and `feasible` agrees with gamma.
fn check_monotone(csv_path: &Path) {
    let (axes, rows) = rows(csv_path);
    let n = axes.len();
    let mut sizes = vec![0usize; n];
    for (k, size) in sizes.iter_mut().enumerate() {
        let mut v: Vec<f64> = rows.iter().map(|r| r.values[k]).collect();
        v.sort_by(f64::total_cmp);
        v.dedup();
        *size = v.len();
    }
    let mut strides = vec![1usize; n];
    for k in (0..n - 1).rev() {
        strides[k] = strides[k + 1] * sizes[k + 1];
    }
    assert_eq!(rows.len(), strides[0] * sizes[0]);
    let mut checked = 0;
    for (id, r) in rows.iter().enumerate() {
        if let Some(g) = r.gamma {
            assert_eq!(
                r.feasible,
                r.status == "solved" && g <= 1.0 + 1e-7,
                "design {id}"
            );
            // no Q of any order beats the limit
            if let Some(l) = r.gamma_limit {
                assert!(
                    l <= g + 1e-6 * g.abs().max(1.0),
                    "design {id}: gamma_limit {l} > gamma {g}"
                );
            }
        } else {
            assert!(!r.feasible);
        }
        for k in 0..n {
            let idx = (id / strides[k]) % sizes[k];
            // (a plant axis, say the flow split, is no loosening axis)
            if idx + 1 == sizes[k] || !LOOSENING_AXES.contains(&axes[k].as_str()) {
                continue;
            }
            let next = &rows[id + strides[k]];
            assert!(next.values[k] > r.values[k]);
            if let (Some(a), Some(b)) = (r.gamma, next.gamma) {
                assert!(
                    b <= a + 1e-7 * a.abs().max(1.0),
                    "{}: design {id} gamma {a} -> design {} gamma {b}",
                    axes[k],
                    id + strides[k]
                );
                checked += 1;
            }
        }
    }
    assert!(checked > rows.len(), "too few comparisons: {checked}");
}

/// The shipped sweeps: monotone, in agreement with the committed results
/// (status, feasibility, gamma) and with the golden baselines.
/// The shipped sweeps run once per test process (fast solver, 2 threads)
/// into the target's scratch directory, shared by the tests below.
fn shipped_run(name: &str) -> PathBuf {
    static RUNS: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    let dir = RUNS.get_or_init(|| {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("shipped_runs");
        for name in SHIPPED {
            let out = dir.join(name);
            ok(&run(
                &["--threads", "2", "--quiet", "--force"],
                &sweep(name),
                &out,
            ));
        }
        dir
    });
    dir.join(name)
}

const SHIPPED: [&str; 6] = [
    "mass_spring",
    "double_tank",
    "mass_spring_robust",
    "quadruple_tank",
    "quadruple_tank_nmp",
    "quadruple_tank_split",
];

/// The three quadruple-tank sweeps (docs/conventions.md §11): two actuators, two
/// measurements (the flow-split sweep: one plant value per split).
fn is_mimo(name: &str) -> bool {
    name.starts_with("quadruple_tank")
}

fn sample_time(name: &str) -> f64 {
    match name {
        "double_tank" => 1.0,
        n if is_mimo(n) => 15.0,
        _ => 0.05,
    }
}

#[test]
fn shipped_grids_are_monotone_along_every_loosening_axis() {
    for name in SHIPPED {
        check_monotone(&shipped_run(name).join("designs.csv"));
    }
}

#[test]
fn shipped_frontiers_agree_with_their_grids() {
    for name in SHIPPED {
        check_frontier_against_grid(&shipped_run(name), sample_time(name));
    }
}

#[test]
fn shipped_grids_agree_with_clarabel_on_every_cell() {
    let dir = tempfile::tempdir().unwrap();
    // the robustness sweep's cells are compared in tests/robustness.rs
    // (every design LP; a whole clarabel run of its m* LPs with peak rows
    // takes minutes)
    for name in ["mass_spring", "double_tank"] {
        check_fast_against_clarabel(&shipped_run(name), &dir.path().join(name), name);
    }
}

#[test]
fn shipped_runs_draw_both_pictures() {
    // their content is tested in tests/plots.rs
    for name in SHIPPED {
        // a frontier panel per value of the first axis but the pushed one
        // (steady_error's 4 values; the robust sweep draws against the
        // peak bound, its [plot] x: one panel per actuator limit, 3)
        // (the quadruple tanks' actuator limits are the horizontal axis:
        // one panel)
        let panels = match name {
            "mass_spring_robust" => 3,
            n if is_mimo(n) => 1,
            _ => 4,
        };
        for (svg, class, count) in [
            ("frontier.svg", "panel", panels),
            ("gamma.svg", "heatmap", 1),
        ] {
            let text = String::from_utf8(read(&shipped_run(name).join(svg))).unwrap();
            let doc = roxmltree::Document::parse(&text).expect("well-formed SVG");
            let n = doc
                .descendants()
                .filter(|d| d.attribute("class") == Some(class))
                .count();
            assert_eq!(n, count, "{name} {svg}");
        }
    }
}

#[test]
fn shipped_runs_match_their_golden_baselines() {
    // the golden baselines of the frontier shapes (and of the grids)
    for name in SHIPPED {
        for table in ["frontier.csv", "designs.csv"] {
            let o = qsweep()
                .arg("compare")
                .arg(root().join("results/golden").join(name).join(table))
                .arg(shipped_run(name).join(table))
                // gamma_limit was certified to 1e-6 only when the
                // goldens were made (now to 1e-8, as gamma)
                .args(["--rtol", "1e-5"])
                .output()
                .unwrap();
            assert_eq!(
                o.status.code(),
                Some(0),
                "{name}/{table} against its golden: {}",
                String::from_utf8_lossy(&o.stdout)
            );
        }
    }
}

#[test]
fn shipped_runs_reproduce_the_committed_results() {
    for name in SHIPPED {
        let (_, new) = rows(&shipped_run(name).join("designs.csv"));
        let (_, old) = rows(&root().join("results").join(name).join("designs.csv"));
        assert_eq!(new.len(), old.len());
        for (i, (a, b)) in new.iter().zip(&old).enumerate() {
            assert_eq!(a.status, b.status, "{name} design {i}");
            assert_eq!(a.feasible, b.feasible, "{name} design {i}");
            if let (Some(x), Some(y)) = (a.gamma, b.gamma) {
                assert!(
                    (x - y).abs() <= 1e-7 * y.abs().max(1.0),
                    "{name} design {i}: {x} vs {y}"
                );
            }
        }
    }
}

#[test]
fn shipped_run_json_reports_a_complete_run_and_its_lp_counts() {
    for name in SHIPPED {
        let meta: serde_json::Value =
            serde_json::from_slice(&read(&shipped_run(name).join("run.json"))).unwrap();
        assert_eq!(meta["complete"], true);
        assert_eq!(meta["finished"], meta["designs"]);
        // the frontier's design LPs against the grid's (an LP count, not a
        // timing: deterministic); the tank's settle axis is resolved to
        // every sample (39), finer than its grid (20 values)
        let f = &meta["frontier"];
        assert_eq!(
            f["lp_ratio"].as_f64().unwrap(),
            f["lps"].as_f64().unwrap() / f["grid_lps"].as_f64().unwrap()
        );
        if is_mimo(name) {
            // a coarse settle list (14 values, 15 combinations): the
            // bisection saves less; the P- frontier reads the m* answers of
            // the grid, P+ computes none (design.gamma_limit = false)
            // (the flow split is no loosening axis: its combinations get
            // hints along the Q order only, 2 values)
            let most = if name == "quadruple_tank_split" {
                0.6
            } else {
                0.4
            };
            assert!(f["lp_ratio"].as_f64().unwrap() <= most, "{name}: {f}");
            // (P-: the limit search may probe a settle sample the grid
            // does not list: fewer m* LPs than combinations)
            let limit_lps = f["limit_lps"].as_u64().unwrap();
            if name == "quadruple_tank" {
                assert!(limit_lps < 15, "{name}: {f}");
            } else {
                assert_eq!(limit_lps, 0, "{name}: {f}");
            }
            let rows = common::read_text(&shipped_run(name).join("designs.csv"));
            let limits = rows
                .lines()
                .skip(1)
                .filter(|l| !l.split(',').nth(10).unwrap_or("").is_empty())
                .count();
            if name == "quadruple_tank" {
                assert_eq!(limits as u64, meta["designs"].as_u64().unwrap());
            } else {
                assert_eq!(limits, 0, "{name}: gamma_limit = false");
            }
            continue;
        }
        // (the mass-spring's lps include its robust frontier's, about 1.4
        // per combination: conventions §14)
        let most = match name {
            "double_tank" => 0.17,
            "mass_spring" => 0.25,
            _ => 0.15,
        };
        assert!(f["lp_ratio"].as_f64().unwrap() <= most, "{name}: {f}");
        // the frontier reads the grid's m* answers (batch::limits): where
        // the grid lists every settle sample the frontier can ask for, it
        // solves no m* LP of its own; the tank's grid lists every other
        // sample, so some remain (133 when the frontier solved all its own)
        let limit_lps = f["limit_lps"].as_u64().unwrap();
        if name == "double_tank" {
            assert!(limit_lps > 0 && limit_lps < 133, "{name}: {f}");
        } else {
            assert_eq!(limit_lps, 0, "{name}: {f}");
        }
        // against a full grid at the frontier's resolution (every settle
        // sample: the mass-spring lists every one, the tank every other)
        let candidates = if name == "double_tank" { 39 } else { 14 };
        assert_eq!(
            f["resolved_grid_lps"].as_u64().unwrap(),
            f["combinations"].as_u64().unwrap() * candidates
        );
        assert!(
            f["lp_ratio_resolved"].as_f64().unwrap()
                <= if name == "mass_spring" { 0.25 } else { 0.15 },
            "{name}: {f}"
        );
        // the warm starts are used, and the per-design median is reported
        assert!(meta["warm_started"].as_u64().unwrap() * 2 > meta["designs"].as_u64().unwrap());
        assert!(meta["design_median_us"].as_f64().unwrap() > 0.0);
        // the workers' thread time fits in threads x the passes' wall time
        let e = meta["parallel_efficiency"].as_f64().unwrap();
        assert!(e > 0.0 && e <= 1.0, "{name}: parallel efficiency {e}");
        // the grid's content hash is the file's
        assert_eq!(
            meta["designs_hash"].as_str().unwrap(),
            qsweep::batch::content_hash(&read(&shipped_run(name).join("designs.csv")))
        );
    }
}

/// The fast solver (the default) against clarabel, the reference, on every
/// cell of a shipped grid: identical status and feasibility, gamma within
/// 1e-7 relative, gamma_limit (each solver's own m* LPs) within 2e-6 and
/// never above gamma; and the same frontier.
fn check_fast_against_clarabel(fast: &Path, reference: &Path, name: &str) {
    ok(&run(
        &["--threads", "2", "--quiet", "--solver", "clarabel"],
        &sweep(name),
        reference,
    ));
    let (_, a) = rows(&fast.join("designs.csv"));
    let (_, b) = rows(&reference.join("designs.csv"));
    assert_eq!(a.len(), b.len());
    let mut compared = 0;
    for (i, (x, y)) in a.iter().zip(&b).enumerate() {
        assert_eq!(x.status, y.status, "{name} design {i}: status");
        assert_eq!(x.feasible, y.feasible, "{name} design {i}: feasible");
        if let (Some(g), Some(h)) = (x.gamma, y.gamma) {
            assert!(
                (g - h).abs() <= 1e-7 * h.abs().max(1.0),
                "{name} design {i}: fast {g} vs clarabel {h}"
            );
            compared += 1;
        }
        // gamma_limit (m*) from the run's own solver: both proven lower
        // bounds (docs/conventions.md §7), within CERTIFIED = 1e-8 of the
        // m* optimum, or, where clarabel's answer certifies no tighter, up
        // to 1e-6 below it, and solved in every cell
        let (g, h) = (x.gamma_limit, y.gamma_limit);
        let (g, h) = (
            g.unwrap_or_else(|| panic!("{name} design {i}: fast gamma_limit missing")),
            h.unwrap_or_else(|| panic!("{name} design {i}: clarabel gamma_limit missing")),
        );
        assert!(
            (g - h).abs() <= 1e-6 * h.abs().max(1.0),
            "{name} design {i}: gamma_limit fast {g} vs clarabel {h}"
        );
        // and no Q order does better than the limit: a dual bound is never
        // above a feasible point's gamma, with no slack
        for (limit, row) in [(g, x), (h, y)] {
            assert!(
                limit <= row.gamma.unwrap(),
                "{name} design {i}: gamma_limit {limit} above gamma {:?}",
                row.gamma
            );
        }
    }
    assert_eq!(compared, a.len(), "{name}: every design solved");
    // the reductions and margins of the two solvers' optimal Q may differ
    // where the optimum is not unique: left out here
    let o = qsweep()
        .arg("compare")
        .arg("--ignore-controller")
        .arg(reference.join("frontier.csv"))
        .arg(fast.join("frontier.csv"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
    let meta: serde_json::Value = serde_json::from_slice(&read(&fast.join("run.json"))).unwrap();
    assert_eq!(meta["solver"], "fast");
}

/// The bisection frontier agrees with the frontier read off the full grid
/// at the listed values: for each combination of the other axes, the
/// smallest listed settle time that is feasible in designs.csv is the
/// smallest listed one whose settle sample is at or after the bisection's
/// frontier sample (feasibility depends on the settle time only through
/// its sample, monotonically).
fn check_frontier_against_grid(dir: &Path, h: f64) {
    let (axes, grid) = rows(&dir.join("designs.csv"));
    let st = axes.iter().position(|a| a == "settle_time").unwrap();
    let others: Vec<usize> = (0..axes.len()).filter(|k| *k != st).collect();
    let listed: Vec<f64> = {
        let mut v: Vec<f64> = grid.iter().map(|r| r.values[st]).collect();
        v.sort_by(f64::total_cmp);
        v.dedup();
        v
    };
    let per_combo = grid.len() / listed.len();
    let sample = |t: f64| (t / h + 1e-9).floor() as usize;
    let mut r = csv::Reader::from_path(dir.join("frontier.csv")).unwrap();
    let h_row: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    let col = |n: &str| h_row.iter().position(|x| x == n).unwrap();
    let fronts: Vec<csv::StringRecord> = r.records().map(|x| x.unwrap()).collect();
    assert_eq!(fronts.len(), per_combo);
    let mut ok = 0;
    let mut limits_checked = 0;
    let mut same_limit = 0;
    // the combinations of the other axes in the grid's order (row-major:
    // the frontier's row order)
    let mut combos: Vec<Vec<f64>> = Vec::new();
    for d in &grid {
        let v: Vec<f64> = others.iter().map(|k| d.values[*k]).collect();
        if !combos.contains(&v) {
            combos.push(v);
        }
    }
    assert_eq!(combos.len(), per_combo);
    for (c, f) in fronts.iter().enumerate() {
        for (k, v) in others.iter().zip(&combos[c]) {
            let name = &axes[*k];
            assert_eq!(
                f[col(name)].parse::<f64>().unwrap(),
                *v,
                "combination {c}: {name}"
            );
        }
        // the designs of this combination, by settle time
        let mut combo: Vec<&Row> = grid
            .iter()
            .filter(|d| {
                others
                    .iter()
                    .zip(&combos[c])
                    .all(|(k, v)| d.values[*k] == *v)
            })
            .collect();
        combo.sort_by(|a, b| a.values[st].total_cmp(&b.values[st]));
        assert_eq!(combo.len(), listed.len());
        let first_feasible = combo.iter().find(|d| d.feasible).map(|d| d.values[st]);
        match &f[col("verdict")] {
            "infeasible_in_range" => assert_eq!(first_feasible, None, "combination {c}"),
            verdict => {
                let ks: usize = f[col("settle_sample")].parse().unwrap();
                let want = listed.iter().copied().find(|t| sample(*t) >= ks);
                assert_eq!(
                    first_feasible, want,
                    "combination {c} ({verdict}, frontier sample {ks})"
                );
                let g: f64 = f[col("gamma")].parse().unwrap();
                assert!(g <= 1.0 + 1e-7);
                if let Ok(gt) = f[col("gamma_tighter")].parse::<f64>() {
                    assert!(
                        gt > 1.0 + 1e-7,
                        "combination {c}: one sample tighter is feasible"
                    );
                }
                ok += 1;
            }
        }
        // frontier values are printed like the grid's axis values (k h
        // rounded to the decimals of h), and at a listed settle sample the
        // frontier's design is the grid's: the same gamma_limit, bit for bit
        for c_name in ["settle_time", "limit_value"] {
            let text = &f[col(c_name)];
            let decimals = text.split_once('.').map_or(0, |(_, d)| d.len());
            assert!(
                decimals <= 6,
                "combination {c}: {c_name} {text} not rounded"
            );
        }
        if let (Ok(v), Ok(gl)) = (
            f[col("settle_time")].parse::<f64>(),
            f[col("gamma_limit")].parse::<f64>(),
        ) && let Some(i) = listed.iter().position(|t| sample(*t) == sample(v))
        {
            assert_eq!(v, listed[i], "combination {c}: the same settle time");
            let d = combo[i];
            assert_eq!(
                d.gamma_limit,
                Some(gl),
                "combination {c}: frontier.csv and designs.csv give different gamma_limit"
            );
            same_limit += 1;
        }
        // the limit frontier (m*), found by its own bisection: no Q order
        // beats it, and it agrees with the grid's gamma_limit column
        let limit: Option<f64> = f[col("limit_value")].parse().ok();
        if let (Some(l), Ok(v)) = (limit, f[col("settle_time")].parse::<f64>()) {
            assert!(
                l <= v + 1e-9,
                "combination {c}: limit {l} above the frontier {v}"
            );
        }
        let near_one = combo
            .iter()
            .any(|d| d.gamma_limit.is_none_or(|g| (g - 1.0).abs() < 1e-5));
        if !near_one {
            let first_limit = combo
                .iter()
                .find(|d| d.gamma_limit.is_some_and(|g| g <= 1.0))
                .map(|d| d.values[st]);
            let want = limit.and_then(|l| listed.iter().copied().find(|t| sample(*t) >= sample(l)));
            assert_eq!(
                first_limit, want,
                "combination {c}: limit frontier vs the grid"
            );
            limits_checked += 1;
        }
    }
    assert!(ok > 0, "no combination has a frontier in range");
    if grid.iter().all(|d| d.gamma_limit.is_none()) {
        // design.gamma_limit = false: no m* LP anywhere, and none reported
        for f in &fronts {
            assert!(f[col("gamma_limit")].is_empty() && f[col("limit_value")].is_empty());
        }
        return;
    }
    assert!(
        limits_checked > 0,
        "no limit frontier compared with the grid"
    );
    assert!(
        same_limit > 0,
        "no frontier gamma_limit compared with the grid"
    );
}

/// The regression check can fail: the mass-spring with a 20 % heavier load
/// mass moves frontier points, and `compare` says so and exits 1.
#[test]
fn a_heavier_load_mass_moves_the_frontier_and_compare_exits_1() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(sweep("mass_spring")).unwrap();
    assert!(text.contains("m2 = 2.044"));
    let heavy = dir.path().join("heavy.toml");
    std::fs::write(&heavy, text.replace("m2 = 2.044", "m2 = 2.4528")).unwrap();
    let out = dir.path().join("o");
    ok(&run(&["--quiet", "--frontier-only"], &heavy, &out));
    let o = qsweep()
        .arg("compare")
        .arg(root().join("results/golden/mass_spring/frontier.csv"))
        .arg(out.join("frontier.csv"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(1), "{stdout}");
    assert!(stdout.contains("frontier settle_time moved"), "{stdout}");
    assert!(stdout.contains("REGRESSION"), "{stdout}");
}

#[test]
fn compare_refuses_unusable_input_and_reports_monotonicity() {
    let dir = tempfile::tempdir().unwrap();
    let golden = root().join("results/golden/double_tank");
    let o = qsweep()
        .arg("compare")
        .arg(golden.join("designs.csv"))
        .arg(golden.join("frontier.csv"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let o = qsweep()
        .arg("compare")
        .arg(root().join("README.md"))
        .arg(golden.join("frontier.csv"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    // raise one gamma along q_order: a changed gamma and broken monotonicity
    let text = std::fs::read_to_string(golden.join("designs.csv")).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut f: Vec<String> = lines[2].split(',').map(String::from).collect();
    let g: f64 = f[6].parse().unwrap();
    f[6] = format!("{}", g * 2.0 + 1.0);
    lines[2] = f.join(",");
    let bad = dir.path().join("designs.csv");
    std::fs::write(&bad, lines.join("\n") + "\n").unwrap();
    let o = qsweep()
        .arg("compare")
        .arg(golden.join("designs.csv"))
        .arg(&bad)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(1), "{stdout}");
    assert!(stdout.contains("gamma"), "{stdout}");
    assert!(stdout.contains("monotonicity broken"), "{stdout}");
}

#[test]
fn plan_prints_axes_in_expansion_order_and_counts() {
    let o = qsweep()
        .arg("plan")
        .arg(sweep("mass_spring"))
        .output()
        .unwrap();
    ok(&o);
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.starts_with("mass_spring: 2744 designs"), "{s}");
    let order: Vec<usize> = ["settle_time", "steady_error", "actuator_limit", "q_order"]
        .iter()
        .map(|a| s.find(&format!("    {a} ")).unwrap())
        .collect();
    assert!(order.windows(2).all(|w| w[0] < w[1]), "{s}");
    assert!(s.contains("14 values: 0.3, 0.35, ..., 0.95"), "{s}");
    let o = qsweep()
        .arg("plan")
        .arg(sweep("double_tank"))
        .output()
        .unwrap();
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.starts_with("double_tank: 2400 designs"), "{s}");
    assert!(s.contains("sets d->u.upper, n->u.upper"), "{s}");
}

#[test]
fn designs_csv_is_identical_for_1_and_2_threads() {
    let dir = tempfile::tempdir().unwrap();
    let sw = medium_sweep(dir.path());
    let one = dir.path().join("one");
    let two = dir.path().join("two");
    ok(&run(&["--quiet", "--threads", "1"], &sw, &one));
    ok(&run(&["--quiet", "--threads", "2"], &sw, &two));
    assert!(read(&one.join("designs.csv")) == read(&two.join("designs.csv")));
    assert!(read(&one.join("frontier.csv")) == read(&two.join("frontier.csv")));
}

#[test]
fn rows_follow_row_major_order() {
    let dir = tempfile::tempdir().unwrap();
    let sw = small_sweep(dir.path());
    let out = dir.path().join("o");
    ok(&run(&["--quiet"], &sw, &out));
    let (axes, rows) = rows(&out.join("designs.csv"));
    assert_eq!(
        axes,
        ["settle_time", "steady_error", "actuator_limit", "q_order"]
    );
    assert_eq!(rows.len(), 24);
    // the last axis fastest
    assert_eq!(rows[0].values, [20.0, 0.01, 1.5, 5.0]);
    assert_eq!(rows[1].values, [20.0, 0.01, 1.5, 10.0]);
    assert_eq!(rows[2].values, [20.0, 0.01, 2.0, 5.0]);
    assert_eq!(rows[4].values, [20.0, 0.02, 1.5, 5.0]);
    assert_eq!(rows[8].values, [25.0, 0.01, 1.5, 5.0]);
    assert_eq!(rows[23].values, [30.0, 0.02, 2.0, 10.0]);
}

#[test]
fn existing_results_are_not_overwritten_without_force() {
    let dir = tempfile::tempdir().unwrap();
    let sw = small_sweep(dir.path());
    let out = dir.path().join("o");
    ok(&run(&["--quiet"], &sw, &out));
    let before = read(&out.join("designs.csv"));
    let o = run(&["--quiet"], &sw, &out);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--force"));
    assert_eq!(read(&out.join("designs.csv")), before);
    ok(&run(&["--quiet", "--force"], &sw, &out));
    assert_eq!(read(&out.join("designs.csv")), before);
}

/// An interrupted run, cut at any byte (a torn last line included), is
/// completed by --resume into the same bytes as an uninterrupted run.
#[test]
fn resume_after_a_cut_at_any_point_equals_the_uninterrupted_run() {
    let dir = tempfile::tempdir().unwrap();
    let sw = small_sweep(dir.path());
    let full = dir.path().join("full");
    ok(&run(&["--quiet"], &sw, &full));
    let want = read(&full.join("designs.csv"));
    let json = read(&full.join("run.json"));
    let header_len = want.iter().position(|b| *b == b'\n').unwrap() + 1;
    let cuts = [
        0,
        header_len - 3,
        header_len,
        header_len + 1,
        want.len() / 3,
        want.len() / 2 + 7,
        want.len() - 1,
        want.len(),
    ];
    for cut in cuts {
        let out = dir.path().join(format!("cut{cut}"));
        std::fs::create_dir_all(&out).unwrap();
        std::fs::write(out.join("designs.csv"), &want[..cut]).unwrap();
        let mut meta: serde_json::Value = serde_json::from_slice(&json).unwrap();
        meta["complete"] = serde_json::Value::Bool(false);
        std::fs::write(out.join("run.json"), serde_json::to_vec(&meta).unwrap()).unwrap();
        ok(&run(&["--quiet", "--resume"], &sw, &out));
        assert!(read(&out.join("designs.csv")) == want, "cut at byte {cut}");
    }
}

#[test]
fn resume_refuses_a_changed_sweep() {
    let dir = tempfile::tempdir().unwrap();
    let sw = small_sweep(dir.path());
    let out = dir.path().join("o");
    ok(&run(&["--quiet"], &sw, &out));
    let text = std::fs::read_to_string(&sw).unwrap();
    std::fs::write(&sw, text.replace("q_order = [5, 10]", "q_order = [5, 11]")).unwrap();
    let o = run(&["--quiet", "--resume"], &sw, &out);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("sweep file changed"));
}

/// The uninterrupted signal sweep.
fn full_signal_run() -> &'static [u8] {
    static FULL: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
    FULL.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let full = dir.path().join("full");
        ok(&run(&["--quiet"], &signal_sweep(dir.path()), &full));
        read(&full.join("designs.csv"))
    })
}

#[cfg(unix)]
fn interrupt_and_resume(signal: &str) {
    let dir = tempfile::tempdir().unwrap();
    let sw = signal_sweep(dir.path());
    let out = dir.path().join("cut");
    let mut child = qsweep()
        .arg("run")
        .arg(&sw)
        .arg("--out")
        .arg(&out)
        .args(["--quiet", "--threads", "1"])
        .spawn()
        .unwrap();
    // the signal arrives once the first batch is on disk (not after a
    // fixed time: a faster solver once finished the run before it)
    let csv = out.join("designs.csv");
    let started = std::time::Instant::now();
    while std::fs::read(&csv).map_or(0, |b| b.iter().filter(|c| **c == b'\n').count()) < 2 {
        assert!(
            started.elapsed() < std::time::Duration::from_secs(60),
            "no batch written in 60 s"
        );
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status()
        .unwrap();
    let status = child.wait().unwrap();
    if signal == "-INT" {
        assert_eq!(status.code(), Some(130), "Ctrl-C exits 130 after flushing");
        let meta: serde_json::Value = serde_json::from_slice(&read(&out.join("run.json"))).unwrap();
        assert_eq!(meta["complete"], false);
    }
    ok(&run(&["--quiet", "--resume"], &sw, &out));
    assert!(
        read(&out.join("designs.csv")) == full_signal_run(),
        "resumed run after {signal} differs"
    );
}

#[cfg(unix)]
#[test]
fn ctrl_c_then_resume_equals_the_uninterrupted_run() {
    interrupt_and_resume("-INT");
}

#[cfg(unix)]
#[test]
fn kill_9_then_resume_equals_the_uninterrupted_run() {
    interrupt_and_resume("-KILL");
}

#[test]
fn shards_merge_into_the_single_run() {
    let dir = tempfile::tempdir().unwrap();
    let sw = small_sweep(dir.path());
    let single = dir.path().join("single");
    ok(&run(&["--quiet"], &sw, &single));
    let parts = dir.path().join("parts");
    for k in 1..=3 {
        ok(&run(
            &["--quiet", "--shard", &format!("{k}/3")],
            &sw,
            &parts,
        ));
    }
    let merged = dir.path().join("merged");
    let o = merge(&parts, &merged);
    ok(&o);
    assert!(read(&merged.join("designs.csv")) == read(&single.join("designs.csv")));

    // a missing part
    let two = dir.path().join("two");
    std::fs::create_dir_all(&two).unwrap();
    for k in [1, 2] {
        for f in [
            format!("designs.part-{k}-of-3.csv"),
            format!("run.part-{k}-of-3.json"),
        ] {
            std::fs::copy(parts.join(&f), two.join(&f)).unwrap();
        }
    }
    let o = qsweep()
        .arg("merge")
        .arg(&two)
        .arg("--out")
        .arg(dir.path().join("m2"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("shard 3/3 is missing"));
    assert!(!dir.path().join("m2").join("designs.csv").exists());

    // a duplicated part (the same part in two directories)
    let o = qsweep()
        .arg("merge")
        .arg(&parts)
        .arg(&two)
        .arg("--out")
        .arg(dir.path().join("m3"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("given 2 times"));

    // a part file with a duplicated row
    let dup = dir.path().join("dup");
    std::fs::create_dir_all(&dup).unwrap();
    for k in 1..=3 {
        for f in [
            format!("designs.part-{k}-of-3.csv"),
            format!("run.part-{k}-of-3.json"),
        ] {
            std::fs::copy(parts.join(&f), dup.join(&f)).unwrap();
        }
    }
    let p1 = dup.join("designs.part-1-of-3.csv");
    let mut bytes = read(&p1);
    let last_line_start = bytes[..bytes.len() - 1]
        .iter()
        .rposition(|b| *b == b'\n')
        .unwrap()
        + 1;
    let last = bytes[last_line_start..].to_vec();
    bytes.extend_from_slice(&last);
    std::fs::write(&p1, bytes).unwrap();
    let o = qsweep()
        .arg("merge")
        .arg(&dup)
        .arg("--out")
        .arg(dir.path().join("m4"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("more than once"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );

    // a part of another sweep
    let other = dir.path().join("other.toml");
    let text = std::fs::read_to_string(&sw).unwrap();
    std::fs::write(&other, format!("{text}\n# another sweep\n")).unwrap();
    let mixed = dir.path().join("mixed");
    for k in [1, 2] {
        ok(&run(
            &["--quiet", "--shard", &format!("{k}/3")],
            &sw,
            &mixed,
        ));
    }
    ok(&run(&["--quiet", "--shard", "3/3"], &other, &mixed));
    let o = qsweep()
        .arg("merge")
        .arg(&mixed)
        .arg("--out")
        .arg(dir.path().join("m5"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("another sweep"));
}

#[test]
fn slurm_environment_selects_the_shard() {
    let dir = tempfile::tempdir().unwrap();
    let sw = small_sweep(dir.path());
    let out = dir.path().join("o");
    let o = qsweep()
        .arg("run")
        .arg(&sw)
        .arg("--out")
        .arg(&out)
        .arg("--quiet")
        .env("SLURM_ARRAY_TASK_ID", "2")
        .env("SLURM_ARRAY_TASK_COUNT", "3")
        .env("SLURM_ARRAY_TASK_MIN", "1")
        .output()
        .unwrap();
    ok(&o);
    let text = std::fs::read_to_string(out.join("designs.part-2-of-3.csv")).unwrap();
    let ids: Vec<u64> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    // shards are whole warm-start trees (tree % count == index - 1): on
    // this grid (every bound axis within one block of 8 values) a tree is
    // one Q order, the innermost axis, and shard 2 of 3 holds tree 1, the
    // designs of the second Q order: the odd ids
    assert_eq!(ids, (0..24).filter(|i| i % 2 == 1).collect::<Vec<u64>>());
}

/// Bad sweep input: exit code 2, one line naming the file and the key,
/// nothing written.
#[test]
fn bad_sweeps_are_one_line_errors_with_exit_code_2() {
    let dir = tempfile::tempdir().unwrap();
    let sw = small_sweep(dir.path());
    let text = std::fs::read_to_string(&sw).unwrap();
    let cases: Vec<(&str, String, &str)> = vec![
        (
            "unknown axis key",
            text.replace("values = [1.5, 2]", "vals = [1.5, 2]"),
            "sweep.actuator_limit.vals",
        ),
        (
            "wrong type",
            text.replace("q_order = [5, 10]", "q_order = \"5\""),
            "sweep.q_order",
        ),
        (
            "empty axis",
            text.replace("q_order = [5, 10]", "q_order = []"),
            "sweep.q_order",
        ),
        (
            "zero step",
            text.replace(
                "settle_time = [20, 25, 30]",
                "settle_time = { start = 20, stop = 30, step = 0 }",
            ),
            "sweep.settle_time.step",
        ),
        (
            "negative step",
            text.replace(
                "settle_time = [20, 25, 30]",
                "settle_time = { start = 20, stop = 30, step = -1 }",
            ),
            "sweep.settle_time.step",
        ),
        (
            "axis naming no field",
            text.replace("q_order = [5, 10]", "q_order = [5, 10]\nwidth = [1, 2]"),
            "sweep.width",
        ),
        (
            "field of no bound",
            text.replace(
                "sets = [\"d->u.upper\", \"n->u.upper\"]",
                "sets = [\"d->u.limit\"]",
            ),
            "sweep.actuator_limit.sets",
        ),
        (
            "fractional order",
            text.replace("q_order = [5, 10]", "q_order = [5, 10.5]"),
            "sweep.q_order",
        ),
        (
            "negative steady error",
            text.replace(
                "steady_error = [0.01, 0.02]",
                "steady_error = [-0.01, 0.02]",
            ),
            "sweep.steady_error",
        ),
        (
            "bad name",
            text.replace("name = \"double_tank\"", "name = \"../up\""),
            "name",
        ),
    ];
    for (what, t, key) in cases {
        let file = dir.path().join("bad.toml");
        std::fs::write(&file, &t).unwrap();
        let out = dir.path().join("out");
        let o = run(&["--quiet"], &file, &out);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{what}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{what}: {err}");
        assert!(err.contains("bad.toml"), "{what}: {err}");
        assert!(err.contains(key), "{what}: expected {key} in {err}");
        assert!(!out.exists(), "{what}: output written");
    }
    // the cap on the grid size names the count
    let out = dir.path().join("out");
    let o = run(&["--quiet", "--max-designs", "10"], &sw, &out);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("24 designs"));
    assert!(!out.exists());
}

/// A frontier on a continuous axis: bisection to the stated tolerance,
/// values printed like range values, and each ok row feasible at its
/// value and infeasible one tolerance below.
#[test]
fn continuous_axis_frontier_is_resolved_to_its_tolerance() {
    let dir = tempfile::tempdir().unwrap();
    let sw = small_sweep(dir.path());
    let text = std::fs::read_to_string(&sw).unwrap();
    let file = dir.path().join("act.toml");
    std::fs::write(
        &file,
        text.replace("values = [1.5, 2]", "values = [1.0, 3.0]")
            + "\n[frontier]\nminimize = \"actuator_limit\"\ntolerance = 0.01\n",
    )
    .unwrap();
    let out = dir.path().join("o");
    ok(&run(&["--quiet", "--frontier-only"], &file, &out));
    let mut r = csv::Reader::from_path(out.join("frontier.csv")).unwrap();
    let h: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    let col = |n: &str| h.iter().position(|x| x == n).unwrap();
    let mut oks = 0;
    for rec in r.records() {
        let rec = rec.unwrap();
        if &rec[col("verdict")] != "ok" {
            continue;
        }
        oks += 1;
        let text = &rec[col("actuator_limit")];
        let v: f64 = text.parse().unwrap();
        assert!((1.0..=3.0).contains(&v));
        assert!(text.len() <= 4, "{text} is not printed like a range value");
        let g: f64 = rec[col("gamma")].parse().unwrap();
        let gt: f64 = rec[col("gamma_tighter")].parse().unwrap();
        assert!(g <= 1.0 + 1e-7 && gt > 1.0 + 1e-7, "{g} / {gt}");
        let lps: u32 = rec[col("lps")].parse().unwrap();
        // ends, ~log2(200) bisections, one looser probe, gamma_limit
        assert!(lps <= 14, "{lps} LPs");
    }
    assert!(oks > 0);
}

/// frontier.csv's rows as (header, records).
fn frontier_rows(dir: &Path) -> (Vec<String>, Vec<csv::StringRecord>) {
    let mut r = csv::Reader::from_path(dir.join("frontier.csv")).unwrap();
    let h = r.headers().unwrap().iter().map(String::from).collect();
    (h, r.records().map(|x| x.unwrap()).collect())
}

/// run.json's frontier figures `lps` and `read_from_grid`.
fn frontier_reads(dir: &Path) -> (u64, u64) {
    let meta: serde_json::Value = serde_json::from_slice(&read(&dir.join("run.json"))).unwrap();
    let f = &meta["frontier"];
    (
        f["lps"].as_u64().unwrap(),
        f["read_from_grid"].as_u64().unwrap(),
    )
}

/// The frontier after its grid takes the grid's answer for every
/// candidate that is a grid design (designs.csv read back, never solved
/// twice): each frontier row on a grid design says what that design's
/// row says, bit for bit. Checked against a frontier computed alone (no
/// grid: every candidate solved cold, independently): the same frontier
/// values and verdicts, gammas within twice the certificate's width.
/// After merged shards `--frontier-only` reads the merged grid and writes
/// the single run's frontier.csv; an edited designs.csv (its hash no
/// longer run.json's) is not read.
#[test]
fn the_frontier_reads_its_grids_rows_and_agrees_with_a_frontier_alone() {
    let dir = tempfile::tempdir().unwrap();
    let sw = common::small_frontier_sweep(dir.path());
    let full = dir.path().join("full");
    ok(&run(&["--quiet"], &sw, &full));
    let (lps, read_back) = frontier_reads(&full);
    assert!(read_back > 0 && read_back < lps, "{read_back} of {lps}");

    // every frontier row on a grid design is that design's row
    let (dh, designs) = {
        let mut r = csv::Reader::from_path(full.join("designs.csv")).unwrap();
        let h: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
        (h, r.records().map(|x| x.unwrap()).collect::<Vec<_>>())
    };
    let (fh, fronts) = frontier_rows(&full);
    let dcol = |n: &str| dh.iter().position(|c| c == n).unwrap();
    let fcol = |n: &str| fh.iter().position(|c| c == n).unwrap();
    let axes = ["settle_time", "steady_error", "actuator_limit", "q_order"];
    let mut shared = 0;
    for f in &fronts {
        let Some(d) = designs
            .iter()
            .find(|d| axes.iter().all(|a| d[dcol(a)] == f[fcol(a)]))
        else {
            continue;
        };
        shared += 1;
        for c in ["gamma", "binding"] {
            assert_eq!(d[dcol(c)], f[fcol(c)], "{c} of {:?}", &f);
        }
        // the controller: the grid row's, or (the default second stage,
        // conventions §13) the most robust one that meets the same bounds
        if f[fcol("then_status")].is_empty() {
            for c in ["reduced_order", "reduced_gamma", "ms", "mt", "gm", "pm"] {
                assert_eq!(d[dcol(c)], f[fcol(c)], "{c} of {:?}", &f);
            }
        } else {
            let ms = |s: &str| s.parse::<f64>().unwrap();
            assert!(
                ms(&f[fcol("ms")]) <= ms(&d[dcol("ms")]) * (1.0 + 1e-9),
                "{:?}",
                &f
            );
        }
    }
    assert!(shared > 0, "no frontier row on a grid design");

    // a frontier alone: the same frontier, gammas to the certificate
    let alone = dir.path().join("alone");
    ok(&run(&["--quiet", "--frontier-only"], &sw, &alone));
    assert_eq!(frontier_reads(&alone), (lps, 0));
    let (_, lone) = frontier_rows(&alone);
    assert_eq!(lone.len(), fronts.len());
    let close = |a: &str, b: &str| match (a.parse::<f64>(), b.parse::<f64>()) {
        (Ok(x), Ok(y)) => (x - y).abs() <= 2e-8 * x.abs().max(y.abs()),
        _ => a == b,
    };
    for (a, b) in fronts.iter().zip(&lone) {
        for c in [
            "settle_time",
            "settle_sample",
            "verdict",
            "limit_value",
            "lps",
        ] {
            assert_eq!(a[fcol(c)], b[fcol(c)], "{c}");
        }
        for c in ["gamma", "gamma_tighter", "gamma_looser", "gamma_limit"] {
            assert!(
                close(&a[fcol(c)], &b[fcol(c)]),
                "{c}: {} vs {}",
                &a[fcol(c)],
                &b[fcol(c)]
            );
        }
    }

    // merged shards, then the frontier: the single run's frontier.csv
    let parts = dir.path().join("parts");
    for k in 1..=2 {
        ok(&run(
            &["--quiet", "--shard", &format!("{k}/2")],
            &sw,
            &parts,
        ));
    }
    let merged = dir.path().join("merged");
    ok(&merge(&parts, &merged));
    ok(&run(&["--quiet", "--frontier-only"], &sw, &merged));
    assert_eq!(frontier_reads(&merged), (lps, read_back));
    assert!(read(&merged.join("frontier.csv")) == read(&full.join("frontier.csv")));

    // an edited designs.csv is not read: the frontier is the one alone
    let text = String::from_utf8(read(&merged.join("designs.csv"))).unwrap();
    let edited = text.replacen(",solved,", ",solved,0", 1);
    assert_ne!(edited, text);
    std::fs::write(merged.join("designs.csv"), edited).unwrap();
    ok(&run(
        &["--quiet", "--frontier-only", "--force"],
        &sw,
        &merged,
    ));
    assert_eq!(frontier_reads(&merged), (lps, 0));
    assert!(read(&merged.join("frontier.csv")) == read(&alone.join("frontier.csv")));
}
