//! Robustness margins (docs/conventions.md §9) of the shipped sweeps' designs: the
//! sweep's cells (from the shared S data) against the loop of the
//! recovered controller with the plant, and `qsweep design`'s report.

mod common;

use common::{design, read_json, read_text, sweep};
use qsweep::batch::grid::Grid;
use qsweep::batch::runner::prepare;
use qsweep::core::controller::Controller;
use qsweep::core::design::{SolveOptions, Solver, solve_design};
use qsweep::core::lp::SolveStatus;
use qsweep::core::margins::margins_of_loop;
use qsweep::spec::DesignSpec;

/// On every 7th cell of both shipped grids: the margins from the shared
/// data equal those of the recovered controller with the plant (1e-6),
/// and ms covers |S| at the crossovers the margins report (L = -1/gm at a
/// phase crossover, |1 + L| = 2 sin(|pm|/2) at a gain crossover).
#[test]
fn shipped_cells_agree_two_ways() {
    for name in ["mass_spring", "double_tank"] {
        let spec = DesignSpec::from_file(&sweep(name)).unwrap();
        let grid = Grid::new(&spec, 1 << 20).unwrap();
        let prep = prepare(&spec, &grid).unwrap();
        let mut checked = 0;
        for id in (0..grid.count).step_by(7) {
            let point = grid.point(id);
            let r = solve_design(&prep, &point, &SolveOptions::new(Solver::Fast)).unwrap();
            if r.status != SolveStatus::Solved {
                continue;
            }
            let a = prep.frequency.margins(&r.q);
            let c = Controller::recover(&prep.plant, &prep.stabilizer, &r.q);
            let b = margins_of_loop(&prep.plant, &c.sys);
            assert!(
                a.difference(&b) < 1e-6,
                "{name} design {id}: {a:?} vs {b:?}"
            );
            // |S| at 0 or at pi/h is on the grid: the peak is no lower
            assert!(
                a.ms >= 1.0 - 1e-12 || a.mt >= 1.0 - 1e-12,
                "{name} {id}: {a:?}"
            );
            // a phase crossover at gain margin gm puts L at -1/gm, where
            // |S| = 1/|1 - 1/gm|, which ms must cover
            if let Some(gm) = a.gm {
                assert!(
                    a.ms >= 1.0 / (1.0 - 1.0 / gm).abs() * (1.0 - 1e-9),
                    "{name} {id}: {a:?}"
                );
            }
            // a gain crossover at phase margin pm: |S| = 1/|1 + L| = 1/(2 sin(|pm|/2))
            if let Some(pm) = a.pm {
                let s = 1.0 / (2.0 * (pm.abs().to_radians() / 2.0).sin());
                assert!(a.ms >= s * (1.0 - 1e-9), "{name} {id}: {a:?}");
            }
            checked += 1;
        }
        assert!(checked > 300, "{name}: {checked}");
    }
}

/// `qsweep design`: summary.json's margins, the two ways' difference, the
/// committed designs.csv's base-design cells and the baselines' margins.
#[test]
fn the_design_reports_its_margins() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("tank");
    let o = design(&sweep("double_tank"), &out);
    let s = read_json(&out.join("summary.json"));
    let m = &s["margins"];
    assert!(m["two_way_difference"].as_f64().unwrap() < 1e-6);
    let ms = m["ms"].as_f64().unwrap();
    assert!((m["sm"].as_f64().unwrap() - 1.0 / ms).abs() < 1e-15);
    for k in ["ms", "mt", "gm", "pm"] {
        let (a, b) = (m[k].as_f64().unwrap(), m["direct"][k].as_f64().unwrap());
        assert!((a - b).abs() <= 1e-6 * a.abs().max(1.0), "{k}: {a} vs {b}");
    }
    // frequency.csv: |S| never above ms (its true maximum), close to it
    // near the peak; responses.svg draws |S| and |T| from it
    let f = read_text(&out.join("frequency.csv"));
    let mut rd = csv::Reader::from_reader(f.as_bytes());
    let peak = rd
        .records()
        .map(|r| r.unwrap()[1].parse::<f64>().unwrap())
        .fold(0.0, f64::max);
    assert!(
        peak <= ms * (1.0 + 1e-12) && peak >= 0.99 * ms,
        "{peak} vs ms {ms}"
    );
    let svg = read_text(&out.join("responses.svg"));
    let doc = roxmltree::Document::parse(&svg).unwrap();
    let curves: Vec<&str> = doc
        .descendants()
        .filter(|n| n.attribute("class") == Some("magnitude"))
        .filter_map(|n| n.attribute("data-curve"))
        .collect();
    assert_eq!(curves, ["S", "T"]);
    let pi = &s["baselines"][0]["margins"];
    assert!(pi["ms"].as_f64().unwrap() > 1.0, "{pi}");
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("margins: ms "), "{text}");
    // the mass-spring's base design is a grid cell (settle 0.8, steady
    // error 0.01, limit 4, m = 8): the committed designs.csv holds its
    // margins
    let out = dir.path().join("ms");
    design(&sweep("mass_spring"), &out);
    let s = read_json(&out.join("summary.json"));
    let csv = read_text(&common::root().join("results/mass_spring/designs.csv"));
    let mut rd = csv::Reader::from_reader(csv.as_bytes());
    let h: Vec<String> = rd.headers().unwrap().iter().map(String::from).collect();
    let col = |n: &str| h.iter().position(|c| c == n).unwrap();
    let row = rd
        .records()
        .map(|r| r.unwrap())
        .find(|r| {
            &r[col("settle_time")] == "0.8"
                && &r[col("steady_error")] == "0.01"
                && &r[col("actuator_limit")] == "4"
                && &r[col("q_order")] == "8"
        })
        .expect("the base design's cell");
    for k in ["ms", "mt", "gm", "pm"] {
        let cell: f64 = row[col(k)].parse().unwrap();
        let v = s["margins"][k].as_f64().unwrap();
        assert!(
            (cell - v).abs() <= 1e-6 * v.abs().max(1.0),
            "designs.csv {k} {cell} vs summary {v}"
        );
    }
}
