//! `qsweep summary RUN_DIR`: the markdown table agrees with frontier.csv
//! and run.json cell by cell.

mod common;

use common::*;

#[test]
fn the_summary_table_is_the_frontier_rounded_with_units() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    ok(&run(&["--quiet"], &small_frontier_sweep(tmp.path()), &out));
    let o = qsweep().arg("summary").arg(&out).output().unwrap();
    ok(&o);
    let text = String::from_utf8(o.stdout).unwrap();
    let manifest = read_json(&out.join("run.json"));
    let solved = manifest["status_counts"]["solved"].as_u64().unwrap();
    assert!(text.contains(&format!("| solved | {solved} |")), "{text}");
    assert!(text.contains("smallest feasible settle_time [s]"), "{text}");
    // the frontier table: one row per (steady_error, actuator_limit), one
    // column per q_order, then the limit over every order
    let lines: Vec<&str> = text
        .lines()
        .skip_while(|l| !l.starts_with("| steady_error"))
        .take_while(|l| l.starts_with('|'))
        .collect();
    assert_eq!(
        lines[0],
        "| steady_error | actuator_limit | q_order = 5 | q_order = 10 | any order |"
    );
    let body = &lines[2..];
    assert_eq!(body.len(), 4, "{text}");
    let mut r = csv::Reader::from_path(out.join("frontier.csv")).unwrap();
    let h: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    let col = |n: &str| h.iter().position(|x| x == n).unwrap();
    let mut checked = 0;
    for rec in r.records() {
        let rec = rec.unwrap();
        let line = body
            .iter()
            .find(|l| {
                l.starts_with(&format!(
                    "| {} | {} |",
                    &rec[col("steady_error")],
                    &rec[col("actuator_limit")]
                ))
            })
            .expect("a row per combination");
        let cells: Vec<&str> = line.trim_matches('|').split('|').map(str::trim).collect();
        let k = if &rec[col("q_order")] == "5" { 2 } else { 3 };
        match &rec[col("verdict")] {
            "ok" => {
                let want: f64 = rec[col("settle_time")].parse().unwrap();
                let got: f64 = cells[k].parse().unwrap();
                assert!((got - want).abs() <= 5e-4 * want, "{line}: {want}");
                checked += 1;
            }
            "infeasible_in_range" => assert_eq!(cells[k], "> 30", "{line}"),
            v => assert!(cells[k].starts_with("<="), "{v}: {line}"),
        }
        match rec[col("limit_value")].parse::<f64>() {
            Ok(l) => assert!((cells[4].parse::<f64>().unwrap() - l).abs() <= 5e-4 * l),
            Err(_) => assert_eq!(cells[4], "> 30"),
        }
    }
    assert!(checked > 0, "no frontier value checked:\n{text}");
    let e = input_error(&qsweep().arg("summary").arg(tmp.path()).output().unwrap());
    assert!(e.contains("run.json"), "{e}");
}
