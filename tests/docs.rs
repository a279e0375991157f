//! The figures the documents quote from `results/` are read back from the
//! files they come from, so that a change of the results that the documents
//! do not follow fails here. Each quoted table is generated below from the
//! files, with the documents' formatting, and must appear in the document
//! verbatim; single figures in the README are looked up in their file.

mod common;

use common::{qsweep, read_json, read_text, root, table_rows};
use std::collections::HashMap;

/// A CSV table of the repository as rows of (column, cell) maps.
fn table(rel: &str) -> Vec<HashMap<String, String>> {
    table_rows(&root().join(rel))
}

/// The row of a frontier table with these values of the other axes.
fn row<'a>(
    rows: &'a [HashMap<String, String>],
    keys: &[(&str, &str)],
) -> &'a HashMap<String, String> {
    rows.iter()
        .find(|r| keys.iter().all(|(k, v)| r[*k] == *v))
        .unwrap_or_else(|| panic!("no row {keys:?}"))
}

fn assert_contains(doc: &str, text: &str, what: &str) {
    let body = read_text(&root().join(doc));
    assert!(
        body.contains(text),
        "{doc} does not contain {what}, as the results give it:\n{text}"
    );
}

/// A settle time cell: `90 s`, or `–` when infeasible in range.
fn settle(r: &HashMap<String, String>) -> String {
    match r["settle_time"].as_str() {
        "" => "–".into(),
        v => format!("{v} s"),
    }
}

#[test]
fn the_guide_shows_the_mass_spring_frontier_as_qsweep_summary_prints_it() {
    let o = qsweep()
        .arg("summary")
        .arg(root().join("results/mass_spring"))
        .output()
        .unwrap();
    assert!(o.status.success());
    let text = String::from_utf8(o.stdout).unwrap();
    let table: Vec<&str> = text
        .lines()
        .skip_while(|l| !l.starts_with("| steady_error"))
        .take_while(|l| l.starts_with('|'))
        .collect();
    assert!(table.len() > 10);
    assert_contains(
        "docs/guide.md",
        &table.join("\n"),
        "the summary's frontier table",
    );
}

#[test]
fn the_guides_reading_of_the_mass_spring_frontier_holds() {
    let rows = table("results/mass_spring/frontier.csv");
    for r in rows.iter().filter(|r| r["actuator_limit"] == "1") {
        assert_eq!(r["verdict"], "infeasible_in_range", "±1: no order settles");
        assert_eq!(r["limit_value"], "", "±1: no controller at all settles");
    }
    for e in ["0.005", "0.01", "0.02", "0.05"] {
        let at = |m: &str| {
            row(
                &rows,
                &[("steady_error", e), ("actuator_limit", "3"), ("q_order", m)],
            )
        };
        assert_eq!(
            at("12")["settle_time"],
            "0.65",
            "±3, m = 12, steady error {e}"
        );
        assert_eq!(
            at("12")["limit_value"],
            "0.65",
            "±3: the limit, steady error {e}"
        );
        let ten = &at("10")["settle_time"];
        assert!(
            ten.is_empty() || ten.parse::<f64>().unwrap() > 0.65,
            "m = 10 is slower"
        );
    }
    // no design of the grid that meets its bounds has ms below 3.2
    let designs = table("results/mass_spring/designs.csv");
    let least = designs
        .iter()
        .filter(|r| r["feasible"] == "true")
        .map(|r| r["ms"].parse::<f64>().unwrap())
        .fold(f64::INFINITY, f64::min);
    assert!(
        least >= 3.2,
        "the smallest ms of a feasible design is {least}"
    );
    // the mass-spring grid has 14 warm-start trees (the guide's Slurm array)
    let o = qsweep()
        .current_dir(root())
        .args([
            "run",
            "sweeps/mass_spring.toml",
            "--dry-run",
            "--shard",
            "1/14",
        ])
        .output()
        .unwrap();
    let plan = String::from_utf8(o.stdout).unwrap();
    assert!(plan.contains("of 14)"), "{plan}");
    assert_contains(
        "docs/guide.md",
        "#SBATCH --array=1-14",
        "the array over the 14 trees",
    );
}

#[test]
fn the_quadruple_tank_table_is_the_two_frontiers() {
    let minus = table("results/quadruple_tank/frontier.csv");
    let plus = table("results/quadruple_tank_nmp/frontier.csv");
    let mut lines = vec![
        "| A | Q order | P- | P+ | P+ / P- |".to_string(),
        "|---|---|---|---|---|".to_string(),
    ];
    for a in ["1", "1.5", "2"] {
        for m in ["2", "4", "8", "16", "24"] {
            let key = [("actuator_limit", a), ("q_order", m)];
            let (p, q) = (row(&minus, &key), row(&plus, &key));
            let ratio = match (
                p["settle_time"].parse::<f64>(),
                q["settle_time"].parse::<f64>(),
            ) {
                (Ok(x), Ok(y)) => format!("{:.1}", y / x),
                _ => String::new(),
            };
            lines.push(format!(
                "| {a} | {m} | {} | {} | {ratio} |",
                settle(p),
                settle(q)
            ));
        }
    }
    assert_contains(
        "docs/studies.md",
        &lines.join("\n"),
        "the quadruple-tank table",
    );
    // P-'s limit frontier is its grid frontier wherever that exists
    for r in minus.iter().filter(|r| !r["settle_time"].is_empty()) {
        assert_eq!(r["limit_value"], r["settle_time"], "P- {r:?}");
    }
}

#[test]
fn the_flow_split_table_is_its_frontier_and_the_zero_of_det_g() {
    let rows = table("results/quadruple_tank_split/frontier.csv");
    // T3, T4 at P-'s levels: T_i = (A_i / a_i) sqrt(2 h_i / g)
    let t = |area: f64, outlet: f64, level: f64| (area / outlet) * (2.0 * level / 981.0).sqrt();
    let (t3, t4) = (t(28.0, 0.071, 1.8), t(32.0, 0.057, 1.4));
    let mut lines = vec![
        "| flow split | zero of det G (rad/s) | frontier, m = 6 | m = 12 |".to_string(),
        "|---|---|---|---|".to_string(),
    ];
    let mut splits: Vec<String> = Vec::new();
    for r in &rows {
        if !splits.contains(&r["flow_split"]) {
            splits.push(r["flow_split"].clone());
        }
    }
    for g in &splits {
        // γ² (1 + s T3)(1 + s T4) = (1 − γ)²: the root nearest the origin
        let gv: f64 = g.parse().unwrap();
        let (a, b, c) = (
            gv * gv * t3 * t4,
            gv * gv * (t3 + t4),
            gv * gv - (1.0 - gv) * (1.0 - gv),
        );
        let d = (b * b - 4.0 * a * c).sqrt();
        let z = [(-b + d) / (2.0 * a), (-b - d) / (2.0 * a)]
            .into_iter()
            .min_by(|x, y| x.abs().total_cmp(&y.abs()))
            .unwrap();
        let cell = |m: &str| settle(row(&rows, &[("flow_split", g), ("q_order", m)]));
        lines.push(format!(
            "| {g} | {z:+.4} | {} | {} |",
            cell("6"),
            cell("12")
        ));
    }
    assert_contains("docs/studies.md", &lines.join("\n"), "the flow-split table");
}

#[test]
fn the_robustness_table_is_its_frontier_at_the_widest_actuator() {
    let rows = table("results/mass_spring_robust/frontier.csv");
    let mut lines = vec![
        "| M on \\|S\\| | m = 8 | m = 12 | m = 19 | any order (m*) | ms | gm | pm |".to_string(),
        "|---|---|---|---|---|---|---|---|".to_string(),
    ];
    for m in ["20", "5", "3", "2.5", "2", "1.7", "1.5", "1.3"] {
        let cell = |q: &str| {
            settle(row(
                &rows,
                &[("peak", m), ("actuator_limit", "8"), ("q_order", q)],
            ))
        };
        let r19 = row(
            &rows,
            &[("peak", m), ("actuator_limit", "8"), ("q_order", "19")],
        );
        let limit = match r19["limit_value"].as_str() {
            "" => "–".to_string(),
            v => format!("{v} s"),
        };
        let num = |k: &str, d: usize| {
            r19[k]
                .parse::<f64>()
                .map(|v| format!("{v:.d$}"))
                .unwrap_or_default()
        };
        let pm = match num("pm", 1) {
            s if s.is_empty() => s,
            s => format!("{s}°"),
        };
        lines.push(format!(
            "| {m} | {} | {} | {} | {limit} | {} | {} | {pm} |",
            cell("8"),
            cell("12"),
            cell("19"),
            num("ms", 2),
            num("gm", 2),
        ));
    }
    assert_contains("docs/studies.md", &lines.join("\n"), "the robustness table");
}

#[test]
fn the_baseline_table_is_the_shipped_designs_summaries() {
    let mut lines = vec![
        "| plant | design or baseline | gamma or gamma-equivalent | ms | gm | pm |".to_string(),
        "|---|---|---|---|---|---|".to_string(),
    ];
    for (name, label) in [
        ("double_tank", "double tank"),
        ("mass_spring", "mass-spring"),
    ] {
        let s = read_json(
            &root()
                .join("results")
                .join(name)
                .join("design/summary.json"),
        );
        let m = &s["margins"];
        let f = |v: &serde_json::Value, d: usize| format!("{:.d$}", v.as_f64().unwrap());
        lines.push(format!(
            "| {label} | LP design, m = {} | {} | {} | {} | {}° |",
            s["q_order"],
            f(&s["gamma"], 3),
            f(&m["ms"], 2),
            f(&m["gm"], 2),
            f(&m["pm"], 1)
        ));
        for b in s["baselines"].as_array().unwrap() {
            let bm = &b["margins"];
            lines.push(format!(
                "| {label} | {} | {} | {} | {} | {}° |",
                b["name"].as_str().unwrap(),
                f(&b["gamma_equivalent"], 3),
                f(&bm["ms"], 2),
                f(&bm["gm"], 2),
                f(&bm["pm"], 1)
            ));
        }
    }
    assert_contains("docs/studies.md", &lines.join("\n"), "the baseline table");
}

#[test]
fn the_readme_figures_are_the_mass_spring_run() {
    let m = read_json(&root().join("results/mass_spring/run.json"));
    let readme = read_text(&root().join("README.md"));
    let designs = m["grid_designs"].as_u64().unwrap();
    let feasible = m["feasible"].as_u64().unwrap();
    let combos = m["frontier"]["combinations"].as_u64().unwrap();
    for (what, figure) in [
        ("the designs", format!("{designs} designs")),
        ("the feasible designs", format!("{feasible} of them meet")),
        (
            "the frontier's combinations",
            format!("{combos} combinations"),
        ),
    ] {
        assert!(
            readme.contains(&figure),
            "README: {what}: expected \"{figure}\""
        );
    }
}

/// A heading's anchor as GitHub makes it: lower case, spaces to `-`, every
/// character but letters, digits, `-` and `_` dropped.
fn anchor(heading: &str) -> String {
    heading
        .trim_start_matches('#')
        .trim()
        .to_lowercase()
        .chars()
        .filter(|c| c.is_alphanumeric() || *c == '-' || *c == '_' || *c == ' ')
        .map(|c| if c == ' ' { '-' } else { c })
        .collect()
}

#[test]
fn every_link_between_the_documents_resolves() {
    let mut docs = vec!["README.md".to_string(), "ARCHITECTURE.md".to_string()];
    for e in std::fs::read_dir(root().join("docs")).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        if name.ends_with(".md") {
            docs.push(format!("docs/{name}"));
        }
    }
    let mut checked = 0;
    for doc in &docs {
        let text = read_text(&root().join(doc));
        let dir = std::path::Path::new(doc).parent().unwrap();
        for (i, _) in text.match_indices("](") {
            let rest = &text[i + 2..];
            let link = &rest[..rest.find(')').unwrap()];
            if link.starts_with("http") || link.contains(' ') {
                continue;
            }
            let (file, frag) = link.split_once('#').unwrap_or((link, ""));
            let target = if file.is_empty() {
                root().join(doc)
            } else {
                root().join(dir).join(file)
            };
            assert!(target.exists(), "{doc}: a link to {link}: no such file");
            if !frag.is_empty() {
                let body = read_text(&target);
                assert!(
                    body.lines()
                        .filter(|l| l.starts_with('#'))
                        .any(|l| anchor(l) == frag),
                    "{doc}: a link to {link}: no such heading"
                );
            }
            checked += 1;
        }
    }
    assert!(checked > 30, "{checked} links");
}

/// The README's caption and the guide's reading of the frontier's
/// robustness: every frontier design is fragile, the robust frontier of
/// the shipped `[frontier] peak = 2` lies above the nominal one.
#[test]
fn the_frontiers_robustness_claims_hold() {
    let rows = table("results/mass_spring/frontier.csv");
    let ok: Vec<_> = rows.iter().filter(|r| r["verdict"] == "ok").collect();
    assert_eq!(ok.len(), 85, "the guide's 85 frontier designs");
    let mut ms: Vec<f64> = ok.iter().map(|r| r["ms"].parse().unwrap()).collect();
    assert!(ms.iter().all(|m| *m > 2.0), "every frontier point hollow");
    ms.sort_by(f64::total_cmp);
    let median = (ms[42] * 10.0).round() / 10.0;
    assert_eq!(median, 6.4, "the guide's median ms");
    for r in &ok {
        let gm: f64 = r["gm"].parse().unwrap();
        assert!((1.05..1.75).contains(&gm), "gm {gm}: about 1.1 to 1.7");
        assert_eq!(r["then_status"], "solved", "its most robust controller");
        if let Ok(v) = r["robust_value"].parse::<f64>() {
            assert!(v >= r["settle_time"].parse::<f64>().unwrap());
        }
    }
    let r = row(
        &rows,
        &[
            ("steady_error", "0.005"),
            ("actuator_limit", "8"),
            ("q_order", "19"),
        ],
    );
    assert_eq!(r["settle_time"], "0.6");
    assert_eq!(format!("{:.1}", r["ms"].parse::<f64>().unwrap()), "8.1");
    assert_eq!(r["robust_value"], "0.85");
    assert_contains(
        "docs/guide.md",
        "settles in 0.6 s\nat ms 8.1, the fastest with ms <= 2 in 0.85 s",
        "the robust frontier's example",
    );
    assert_contains("README.md", "Every point is hollow", "the caption");
}
