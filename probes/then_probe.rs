//! The cost of the second stage (docs/conventions.md §13) on a sweep's
//! grid: every `every`-th design solved cold by the fast path with its
//! second stage and without it (the same design, `then` removed): time
//! per design (medians, one thread), the second LP's rounds and rows.
//! `cargo run --release --example then_probe [SWEEP] [every] [clarabel]`
//! (default sweeps/mass_spring_then.toml, every design).

use std::time::Instant;

use qsweep::batch::grid::Grid;
use qsweep::batch::runner::prepare;
use qsweep::core::design::{SolveOptions, Solver, solve_design};
use qsweep::spec::DesignSpec;

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let path = std::env::args()
        .nth(1)
        .unwrap_or("sweeps/mass_spring_then.toml".into());
    let every: u64 = std::env::args()
        .nth(2)
        .map_or(1, |s| s.parse().expect("a step"));
    let solver = match std::env::args().nth(3).as_deref() {
        Some("clarabel") => Solver::Clarabel,
        _ => Solver::Fast,
    };
    let spec = DesignSpec::from_file(std::path::Path::new(&path)).unwrap();
    let grid = Grid::new(&spec, 10_000_000).unwrap();
    let prep = prepare(&spec, &grid).unwrap();
    let opts = SolveOptions::new(solver);
    let (mut with, mut without) = (Vec::new(), Vec::new());
    let (mut rounds, mut rows) = (Vec::new(), Vec::new());
    let mut status = std::collections::BTreeMap::new();
    for id in (0..grid.count).step_by(every as usize) {
        let point = grid.point(id);
        let mut bare = point.clone();
        bare.then = None;
        let t = Instant::now();
        let r = solve_design(&prep, &point, &opts).unwrap();
        with.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        solve_design(&prep, &bare, &opts).unwrap();
        without.push(t.elapsed().as_secs_f64());
        if let Some(t) = &r.then {
            rounds.push(t.rounds as f64);
            rows.push(t.rows as f64);
            *status.entry(t.status.as_str()).or_insert(0) += 1;
        }
    }
    let (sum_with, sum_without) = (with.iter().sum::<f64>(), without.iter().sum::<f64>());
    let (a, b) = (median(&mut with), median(&mut without));
    println!(
        "{} designs ({}): median {:.3} ms with the second stage, {:.3} ms without: the second LP {:.2}x the first; rounds median {}, max {}; rows median {}, max {}; second LP status {status:?}; total {:.3} s with, {:.3} s without ({:.2}x)",
        with.len(),
        solver.name(),
        1e3 * a,
        1e3 * b,
        (a - b) / b,
        median(&mut rounds),
        rounds.last().unwrap_or(&0.0),
        median(&mut rows),
        rows.last().unwrap_or(&0.0),
        sum_with,
        sum_without,
        sum_with / sum_without,
    );
}
