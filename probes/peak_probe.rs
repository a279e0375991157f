//! The cost of peak bounds (docs/conventions.md §10) on a sweep's grid: every design
//! solved cold by the fast path with its peak bounds and without them
//! (the same design, `peaks` emptied), and at m* (gamma_limit's LP): time
//! per design (medians), the constraint-generation rounds and the peak
//! rows the last round kept.
//! `cargo run --release --example peak_probe [SWEEP] [every] [nolimit]`
//! (default sweeps/mass_spring_robust.toml, every design; `nolimit`
//! skips the m* LPs).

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
        .unwrap_or("sweeps/mass_spring_robust.toml".into());
    let every: u64 = std::env::args()
        .nth(2)
        .map_or(1, |s| s.parse().expect("a step"));
    let spec = DesignSpec::from_file(std::path::Path::new(&path)).unwrap();
    let grid = Grid::new(&spec, 10_000_000).unwrap();
    let prep = prepare(&spec, &grid).unwrap();
    let opts = SolveOptions::new(Solver::Fast);
    let (mut with, mut without, mut limit) = (Vec::new(), Vec::new(), Vec::new());
    let (mut rounds, mut rows, mut limit_rounds) = (Vec::new(), Vec::new(), Vec::new());
    let mut by = std::collections::BTreeMap::new();
    for id in (0..grid.count).step_by(every as usize) {
        let point = grid.point(id);
        let mut bare = point.clone();
        bare.peaks.clear();
        let t = Instant::now();
        let r = solve_design(&prep, &point, &opts).unwrap();
        with.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        solve_design(&prep, &bare, &opts).unwrap();
        without.push(t.elapsed().as_secs_f64());
        rounds.push(r.peak_rounds as f64);
        rows.push(r.peak_rows_used as f64);
        *by.entry(format!("{:?}", r.solved_by)).or_insert(0) += 1;
        if id % (4 * every) == 0 && std::env::args().nth(3).as_deref() != Some("nolimit") {
            let t = Instant::now();
            let l = solve_design(&prep, &point.at_limit_order(), &opts.with_dual_bound()).unwrap();
            limit.push(t.elapsed().as_secs_f64());
            limit_rounds.push(l.peak_rounds as f64);
        }
    }
    let (a, b) = (median(&mut with), median(&mut without));
    println!(
        "{} designs: median {:.3} ms with the peak bounds, {:.3} ms without ({:.2}x); rounds median {}, max {}; peak rows kept median {}, max {}; answered by {by:?}",
        with.len(),
        1e3 * a,
        1e3 * b,
        a / b,
        median(&mut rounds),
        rounds.iter().cloned().fold(0.0, f64::max),
        median(&mut rows),
        rows.iter().cloned().fold(0.0, f64::max),
    );
    if limit.is_empty() {
        return;
    }
    println!(
        "{} m* LPs: median {:.2} ms, rounds median {}, max {}",
        limit.len(),
        1e3 * median(&mut limit),
        median(&mut limit_rounds),
        limit_rounds.iter().cloned().fold(0.0, f64::max),
    );
}
