//! The SVG pictures through the binary: well-formed XML, the expected
//! panels, series and labels, and plotted coordinates that map back (via
//! the figure's own tick labels) to the values in the CSV tables, so a
//! plot that draws nothing, or draws the wrong numbers, fails.

mod common;

use std::path::Path;

use common::{qsweep, read_text, root};

use roxmltree::{Document, Node};

/// Whether `c` is one of the node's classes (`class="point robust"`).
fn class_is(n: &Node, c: &str) -> bool {
    n.attribute("class")
        .is_some_and(|a| a.split_whitespace().any(|k| k == c))
}

fn descendants_of_class<'a, 'i>(n: Node<'a, 'i>, c: &str) -> Vec<Node<'a, 'i>> {
    n.descendants().filter(|d| class_is(d, c)).collect()
}

fn f(n: &Node, attr: &str) -> f64 {
    n.attribute(attr).unwrap().parse().unwrap()
}

/// The linear data <- pixel map of one axis, fitted to the tick labels
/// (`xtick`/`ytick` texts at the pixel of their value): (slope, offset)
/// with value = slope * pixel + offset.
fn tick_map(panel: Node, class: &str, coord: &str) -> (f64, f64) {
    let ticks: Vec<(f64, f64)> = descendants_of_class(panel, class)
        .iter()
        .map(|t| (f(t, coord), t.text().unwrap().parse::<f64>().unwrap()))
        .collect();
    assert!(ticks.len() >= 2, "{class}: fewer than two ticks");
    let (p0, v0) = ticks[0];
    let (p1, v1) = ticks[ticks.len() - 1];
    let slope = (v1 - v0) / (p1 - p0);
    // every tick on the same line
    for (p, v) in &ticks {
        assert!(
            ((slope * p + v0 - slope * p0) - v).abs() <= 0.011 * slope.abs(),
            "{class} {v}"
        );
    }
    (slope, v0 - slope * p0)
}

fn points(n: &Node) -> Vec<(f64, f64)> {
    n.attribute("points")
        .unwrap()
        .split_whitespace()
        .map(|p| {
            let (x, y) = p.split_once(',').unwrap();
            (x.parse().unwrap(), y.parse().unwrap())
        })
        .collect()
}

fn csv_table(p: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut r = csv::Reader::from_path(p).unwrap();
    let h = r.headers().unwrap().iter().map(String::from).collect();
    let rows = r
        .records()
        .map(|x| x.unwrap().iter().map(String::from).collect())
        .collect();
    (h, rows)
}

#[test]
fn responses_svg_draws_every_pair_at_its_csv_values() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("design");
    let st = qsweep()
        .args(["design", "--quiet"])
        .arg(root().join("sweeps/double_tank.toml"))
        .arg("--out")
        .arg(&out)
        .status()
        .unwrap();
    assert!(st.success());
    let summary: serde_json::Value =
        serde_json::from_str(&read_text(&out.join("summary.json"))).unwrap();
    let binding: Vec<String> = summary["binding"]
        .as_array()
        .unwrap()
        .iter()
        .map(|b| b.as_str().unwrap().to_string())
        .collect();
    let text = read_text(&out.join("responses.svg"));
    let doc = Document::parse(&text).expect("well-formed XML");
    let panels = descendants_of_class(doc.root(), "panel");
    assert_eq!(panels.len(), 4, "one panel per pair of the tank");
    let (h, rows) = csv_table(&out.join("responses.csv"));
    let n = summary["horizon"].as_u64().unwrap() as usize;
    for p in &panels {
        let pair = p.attribute("data-pair").unwrap();
        assert_eq!(
            p.attribute("data-binding") == Some("true"),
            binding.iter().any(|b| b == pair),
            "{pair}: binding highlight"
        );
        let labels: Vec<&str> = descendants_of_class(*p, "xlabel")
            .iter()
            .map(|t| t.text().unwrap())
            .collect();
        assert_eq!(labels, vec!["time [s]"]);
        let (sx, ox) = tick_map(*p, "xtick", "x");
        let (sy, oy) = tick_map(*p, "ytick", "y");
        let col = h.iter().position(|c| c == pair).unwrap();
        let resp = descendants_of_class(*p, "response");
        assert_eq!(resp.len(), 1);
        // stairs: sample k is the corner 2k, each value held to the next
        // sample (the corner 2k - 1 is (t_k, v_{k-1}))
        let pts = points(&resp[0]);
        assert_eq!(
            pts.len(),
            2 * n + 1,
            "{pair}: samples 0..N in the solid line"
        );
        let tail = points(&descendants_of_class(*p, "response-tail")[0]);
        assert_eq!(
            tail.len(),
            2 * (rows.len() - n) - 1,
            "{pair}: the tail from N on"
        );
        // 0.01 px of rounding in the file
        let (tol_x, tol_y) = (0.011 * sx.abs(), 0.011 * sy.abs());
        let corners: Vec<&(f64, f64)> = pts.iter().chain(&tail[1..]).collect();
        assert_eq!(corners.len(), 2 * rows.len() - 1);
        for (i, (px, py)) in corners.iter().enumerate() {
            let (k, held) = (i.div_ceil(2), i % 2 == 1);
            let t: f64 = rows[k][1].parse().unwrap();
            let v: f64 = rows[if held { k - 1 } else { k }][col].parse().unwrap();
            assert!((sx * px + ox - t).abs() <= tol_x, "{pair} corner {i}: time");
            assert!(
                (sy * py + oy - v).abs() <= tol_y,
                "{pair} corner {i}: {} vs {v}",
                sy * py + oy
            );
        }
        assert_eq!(descendants_of_class(*p, "horizon").len(), 1);
        let sides =
            descendants_of_class(*p, "upper").len() + descendants_of_class(*p, "lower").len();
        assert!(sides > 0, "{pair}: its bounds drawn");
    }
    // the baseline's figure
    let b = out.join("baselines/pi-kp-2-ki-0-2/responses.svg");
    let text = read_text(&b);
    let doc = Document::parse(&text).expect("well-formed XML");
    assert_eq!(descendants_of_class(doc.root(), "panel").len(), 4);
    let title = descendants_of_class(doc.root(), "figure-title")[0]
        .text()
        .unwrap()
        .to_string();
    assert!(title.contains("gamma-equivalent"), "{title}");
    assert!(out.join("baselines/pi-kp-2-ki-0-2/responses.csv").is_file());
}

/// Plots of a shipped results directory (designs.csv and frontier.csv as
/// `qsweep run` wrote them), redrawn into a temporary directory.
fn plot_shipped(name: &str, extra: &[&str]) -> (tempfile::TempDir, std::process::Output) {
    let dir = tempfile::tempdir().unwrap();
    let out = qsweep()
        .arg("plot")
        .arg(root().join("results").join(name))
        .arg("--out")
        .arg(dir.path())
        .args(extra)
        .output()
        .unwrap();
    (dir, out)
}

/// frontier.svg of a shipped results directory, redrawn by `qsweep plot`.
fn shipped_frontier_svg(name: &str) -> String {
    let (dir, out) = plot_shipped(name, &[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    read_text(&dir.path().join("frontier.svg"))
}

#[test]
fn frontier_svg_has_a_panel_per_combination_and_its_points_are_the_frontier() {
    let (dir, out) = plot_shipped("mass_spring", &[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = read_text(&dir.path().join("frontier.svg"));
    let doc = Document::parse(&text).expect("well-formed XML");
    let (h, rows) = csv_table(&root().join("results/mass_spring/frontier.csv"));
    let col = |n: &str| h.iter().position(|c| c == n).unwrap();
    let panels = descendants_of_class(doc.root(), "panel");
    // x = actuator_limit, series = q_order, one panel per steady_error
    let mut errs: Vec<&str> = rows
        .iter()
        .map(|r| r[col("steady_error")].as_str())
        .collect();
    errs.dedup();
    assert_eq!(panels.len(), errs.len());
    let mut points_seen = 0;
    let mut crosses = 0;
    for p in &panels {
        let fixed = p.attribute("data-fixed").unwrap();
        let e = fixed.strip_prefix("steady_error = ").unwrap();
        let series = descendants_of_class(*p, "series");
        assert_eq!(series.len(), 7, "one line per q_order");
        assert_eq!(
            descendants_of_class(*p, "xlabel")[0].text(),
            Some("actuator_limit")
        );
        assert_eq!(
            descendants_of_class(*p, "ylabel")[0].text(),
            Some("settle_time [s]"),
            "a time axis in seconds (run.json's units)"
        );
        let (sx, ox) = tick_map(*p, "xtick", "x");
        let (sy, oy) = tick_map(*p, "ytick", "y");
        // the infeasible markers sit above the frame, outside the data
        let frame = descendants_of_class(*p, "frame")[0];
        let frame_top = f(&frame, "y");
        for c in descendants_of_class(*p, "infeasible") {
            // a path "Mx y Lx y Mx y Lx y": every second number is a y
            let nums: Vec<f64> = c
                .attribute("d")
                .unwrap()
                .replace(['M', 'L'], " ")
                .split_whitespace()
                .map(|v| v.parse().unwrap())
                .collect();
            let ys: Vec<f64> = nums.iter().skip(1).step_by(2).copied().collect();
            assert_eq!(ys.len(), 4);
            assert!(
                ys.iter().all(|y| *y < frame_top),
                "{fixed}: a marker inside the frame"
            );
        }
        for s in &series {
            let q = s
                .attribute("data-series")
                .unwrap()
                .strip_prefix("q_order=")
                .unwrap();
            for c in descendants_of_class(*s, "point") {
                let (x, v) = (sx * f(&c, "cx") + ox, sy * f(&c, "cy") + oy);
                let row = rows
                    .iter()
                    .find(|r| {
                        r[col("steady_error")].parse::<f64>().unwrap() == e.parse::<f64>().unwrap()
                            && r[col("q_order")] == q
                            && (r[col("actuator_limit")].parse::<f64>().unwrap() - x).abs()
                                < 0.011 * sx.abs()
                    })
                    .unwrap_or_else(|| panic!("no frontier row at {fixed}, q_order {q}, x {x}"));
                let want: f64 = row[col("settle_time")].parse().unwrap();
                assert!(
                    (v - want).abs() < 0.011 * sy.abs(),
                    "{fixed} q {q}: {v} vs {want}"
                );
                // filled exactly where the row's design has ms <= 2
                let ms: f64 = row[col("ms")].parse().unwrap();
                assert_eq!(class_is(&c, "robust"), ms <= 2.0, "{fixed} q {q}: ms {ms}");
                assert_eq!(class_is(&c, "fragile"), ms > 2.0, "{fixed} q {q}: ms {ms}");
                points_seen += 1;
            }
            crosses += descendants_of_class(*s, "infeasible").len();
        }
        assert!(
            !descendants_of_class(*p, "limit").is_empty(),
            "{fixed}: the limit line"
        );
    }
    let feasible = rows
        .iter()
        .filter(|r| !r[col("settle_time")].is_empty())
        .count();
    assert_eq!(points_seen, feasible);
    let infeasible = rows
        .iter()
        .filter(|r| r[col("verdict")] == "infeasible_in_range")
        .count();
    assert_eq!(crosses, infeasible);
}

#[test]
fn no_frontier_line_crosses_a_value_the_grid_leaves_out() {
    // the split sweep's flow_split skips 0.5 (where the zero crosses)
    let text = shipped_frontier_svg("quadruple_tank_split");
    let doc = Document::parse(&text).unwrap();
    let p = descendants_of_class(doc.root(), "panel")[0];
    let (sx, ox) = tick_map(p, "xtick", "x");
    let mut segments = 0;
    for line in descendants_of_class(p, "frontier") {
        for w in points(&line).windows(2) {
            let (a, b) = (sx * w[0].0 + ox, sx * w[1].0 + ox);
            assert!(!(a < 0.5 && b > 0.5), "a line from {a} to {b} across 0.5");
            segments += 1;
        }
    }
    assert!(segments >= 10, "{segments} segments drawn");
    // nothing is infeasible there: no marker, and no legend entry for one
    assert!(descendants_of_class(doc.root(), "infeasible").is_empty());
    assert!(
        !text.contains("infeasible in range"),
        "a legend entry for nothing"
    );
}

#[test]
fn the_robustness_frontier_is_drawn_against_the_peak_on_a_log_axis() {
    // sweeps/mass_spring_robust.toml's [plot] x = "peak", through run.json
    let text = shipped_frontier_svg("mass_spring_robust");
    let doc = Document::parse(&text).unwrap();
    let panels = descendants_of_class(doc.root(), "panel");
    assert_eq!(panels.len(), 3, "one panel per actuator_limit");
    for p in &panels {
        assert_eq!(descendants_of_class(*p, "xlabel")[0].text(), Some("peak"));
        // log scale: 2 -> 10 is log10(5) of the decade 2 -> 20
        let ticks: Vec<(f64, f64)> = descendants_of_class(*p, "xtick")
            .iter()
            .map(|t| (f(t, "x"), t.text().unwrap().parse::<f64>().unwrap()))
            .collect();
        let at = |v: f64| ticks.iter().find(|t| t.1 == v).unwrap().0;
        let decade = at(20.0) - at(2.0);
        assert!(((at(10.0) - at(2.0)) / decade - 5f64.log10()).abs() < 0.01);
    }
    // the figure is as wide as its title and legend need
    let root_el = doc.root_element();
    let width: f64 = root_el.attribute("width").unwrap().parse().unwrap();
    for t in descendants_of_class(doc.root(), "figure-title") {
        let chars = t.text().unwrap().chars().count() as f64;
        assert!(f(&t, "x") + chars * 0.6 * 14.0 <= width, "the title is cut");
    }
}

#[test]
fn siso_designs_draw_a_nyquist_panel_and_mimo_ones_label_the_singular_value() {
    let siso = read_text(&root().join("results/mass_spring/design/responses.svg"));
    let doc = Document::parse(&siso).unwrap();
    let nyq = descendants_of_class(doc.root(), "nyquist-panel");
    assert_eq!(nyq.len(), 1);
    assert_eq!(descendants_of_class(nyq[0], "nyquist").len(), 1);
    assert_eq!(descendants_of_class(nyq[0], "critical-point").len(), 1);
    let mimo = read_text(&root().join("results/quadruple_tank/design/responses.svg"));
    let doc = Document::parse(&mimo).unwrap();
    assert!(descendants_of_class(doc.root(), "nyquist-panel").is_empty());
    let mag = descendants_of_class(doc.root(), "magnitude-panel")[0];
    let title = descendants_of_class(mag, "panel-title")[0].text().unwrap();
    assert!(
        title.contains("singular value") && title.contains("S_o"),
        "{title}"
    );
}

#[test]
fn gamma_svg_cells_carry_the_grid_gamma_under_their_labels() {
    let (dir, out) = plot_shipped(
        "double_tank",
        &["--at", "q_order=15", "--at", "steady_error=0.01"],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = read_text(&dir.path().join("gamma.svg"));
    let doc = Document::parse(&text).expect("well-formed XML");
    let (h, rows) = csv_table(&root().join("results/double_tank/designs.csv"));
    let col = |n: &str| h.iter().position(|c| c == n).unwrap();
    let cells = descendants_of_class(doc.root(), "cell");
    // settle_time 10..48 step 2 (20) x 5 pump limits
    assert_eq!(cells.len(), 20 * 5);
    let xticks: Vec<(f64, String)> = descendants_of_class(doc.root(), "xtick")
        .iter()
        .map(|t| (f(t, "x"), t.text().unwrap().to_string()))
        .collect();
    for c in &cells {
        let id: usize = c.attribute("data-design").unwrap().parse().unwrap();
        let row = &rows[id];
        assert_eq!(row[col("q_order")], "15");
        assert_eq!(row[col("steady_error")], "0.01");
        let g: f64 = row[col("gamma")].parse().unwrap();
        assert_eq!(f(c, "data-gamma"), g, "design {id}");
        assert_eq!(
            c.attribute("fill").unwrap(),
            qsweep::plot::heatmap::gamma_color(g)
        );
        // the cell sits under the tick label of its settle_time
        let centre = f(c, "x") + f(c, "width") / 2.0;
        let (_, label) = xticks
            .iter()
            .min_by(|a, b| (a.0 - centre).abs().total_cmp(&(b.0 - centre).abs()))
            .unwrap();
        assert_eq!(
            label.parse::<f64>().unwrap(),
            row[col("settle_time")].parse::<f64>().unwrap()
        );
    }
    assert!(!descendants_of_class(doc.root(), "boundary-edge").is_empty());
}

#[test]
fn plot_options_are_checked() {
    let (_d, out) = plot_shipped("mass_spring", &["--x", "gain"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--x") && err.contains("actuator_limit"),
        "{err}"
    );
    // 7 x 7 panels is more than a figure holds
    let (_d, out) = plot_shipped("mass_spring", &["--x", "steady_error", "--series", "none"]);
    assert_eq!(
        out.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (_d, out) = plot_shipped("mass_spring", &["--at", "q_order=7"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not on the grid"));
    // other axis choices draw
    let (d, out) = plot_shipped(
        "mass_spring",
        &["--x", "q_order", "--series", "actuator_limit"],
    );
    assert!(out.status.success());
    let text = read_text(&d.path().join("frontier.svg"));
    let doc = Document::parse(&text).unwrap();
    assert_eq!(descendants_of_class(doc.root(), "panel").len(), 4);
    // a run with a header and no rows yet: said so, not "no values"
    let started = tempfile::tempdir().unwrap();
    let header = read_text(&root().join("results/mass_spring/designs.csv"));
    let header = header.lines().next().unwrap();
    std::fs::write(started.path().join("designs.csv"), format!("{header}\n")).unwrap();
    let out = qsweep().arg("plot").arg(started.path()).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("the run has no rows yet"), "{err}");
    // nothing to plot
    let empty = tempfile::tempdir().unwrap();
    let out = qsweep().arg("plot").arg(empty.path()).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(
        std::fs::read_dir(empty.path()).unwrap().next().is_none(),
        "no partial output"
    );
}

/// A sweep of one axis has no frontier picture and no heat map: `run`
/// draws nothing and still succeeds; `qsweep plot` says why (exit 2).
#[test]
fn a_one_axis_sweep_runs_without_pictures() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("one.toml");
    std::fs::write(
        &file,
        r#"name = "one"
[plant]
time = "discrete"
sample_time = 1.0
num = [0.030, 0.026]
den = [1.0, -1.65, 0.68]
[design]
horizon = 30
q_order = 10
[bounds]
"d->u" = { action = { desired = 1.0, upper = 2.0 } }
"d->y" = { reject = { desired = 0.0, limit = 1.0, settle_time = 25.0, steady_error = 0.01 } }
[sweep]
settle_time = [10, 15, 20, 25]
[frontier]
minimize = "settle_time"
"#,
    )
    .unwrap();
    let out = dir.path().join("o");
    let o = qsweep()
        .args(["run", "--quiet"])
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.join("frontier.csv").is_file() && out.join("designs.csv").is_file());
    assert!(!out.join("frontier.svg").exists() && !out.join("gamma.svg").exists());
    let o = qsweep().arg("plot").arg(&out).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no other axis"));
}

/// Coinciding frontier lines do not hide each other: within a panel each
/// series is drawn thinner than the one before (nested strokes), and the
/// robust frontier (`[frontier] peak`) is drawn dotted beside them.
#[test]
fn coinciding_series_nest_and_the_robust_frontier_is_drawn() {
    let text = shipped_frontier_svg("mass_spring");
    let doc = Document::parse(&text).unwrap();
    let p = descendants_of_class(doc.root(), "panel")[0];
    let widths: Vec<f64> = descendants_of_class(p, "series")
        .iter()
        .filter_map(|s| {
            descendants_of_class(*s, "frontier")
                .first()
                .map(|l| f(l, "stroke-width"))
        })
        .collect();
    assert!(widths.len() >= 2, "{widths:?}");
    assert!(widths.windows(2).all(|w| w[0] > w[1]), "{widths:?}");
    assert!(!descendants_of_class(doc.root(), "robust").is_empty());
    assert!(text.contains("dotted: with |S| &lt;= 2"));
}
