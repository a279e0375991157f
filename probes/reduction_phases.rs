//! Where a sweep's controller reduction (docs/conventions.md §8) spends its time, per
//! Q order: the controller's recovery, its split and balancing
//! (`ReducibleController::new`: ordered Schur form, Sylvester equation,
//! Gramians, SVD) and the whole reduction (those plus the trials of each
//! order, lowest first, until one meets the threshold), on every EVERY-th
//! design solved cold.
//! `cargo run --release --example reduction_phases [SWEEP] [EVERY]`
//! (default double_tank, 5). Measured on the double tank: at Q order 49
//! (a controller of order 51) the split and balancing take 1.46 ms of the
//! reduction's 2.35 ms, 19.4 orders tried; at Q order 5, 33 of 143 us.
use qsweep::batch::grid::Grid;
use qsweep::batch::runner::prepare;
use qsweep::core::controller::Controller;
use qsweep::core::design::{SolveOptions, Solver, reduce_design, solve_design};
use qsweep::core::reduction::ReducibleController;
use qsweep::spec::DesignSpec;
use std::collections::BTreeMap;
use std::time::Instant;

fn main() {
    let name = std::env::args().nth(1).unwrap_or("double_tank".into());
    let every: u64 = std::env::args().nth(2).map_or(3, |s| s.parse().unwrap());
    let spec = DesignSpec::from_file(std::path::Path::new(&format!("sweeps/{name}.toml"))).unwrap();
    let grid = Grid::new(&spec, 10_000_000).unwrap();
    let prep = prepare(&spec, &grid).unwrap();
    let mut by: BTreeMap<usize, (u32, f64, f64, f64, usize)> = BTreeMap::new();
    for id in (0..grid.count).step_by(every as usize) {
        let p = grid.point(id);
        let r = solve_design(&prep, &p, &SolveOptions::new(Solver::Fast)).unwrap();
        if r.q.is_empty() {
            continue;
        }
        let t = Instant::now();
        let c = Controller::recover(&prep.plant, &prep.stabilizer, &r.q);
        let t_rec = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let _ = ReducibleController::new(&c.sys);
        let t_new = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let red = reduce_design(&prep, &p, &r, spec.reduce_tolerance, false);
        let t_all = t.elapsed().as_secs_f64();
        let tried = match red {
            Some(Ok(x)) => x.orders.len(),
            _ => 0,
        };
        let e = by.entry(p.q_order).or_default();
        e.0 += 1;
        e.1 += t_rec;
        e.2 += t_new;
        e.3 += t_all;
        e.4 += tried;
    }
    for (q, (n, rec, new, all, tried)) in by {
        println!(
            "Q {q}: {n} designs, per design: recover {:.0} us, split+balance {:.0} us, whole reduction {:.0} us, orders tried {:.1}",
            rec / n as f64 * 1e6,
            new / n as f64 * 1e6,
            all / n as f64 * 1e6,
            tried as f64 / n as f64
        );
    }
}
