//! The m* LPs of gamma_limit (one per distinct bound set of a shipped
//! grid), solved by the fast path at three certificate widths: time, who
//! answered (fast or the clarabel fallback) and interior-point iterations.
//! `cargo run --release --example limit_probe [mass_spring|double_tank]`.
//! Measured (mass_spring, one thread): 1e-6 1.74 s (2 fallbacks), 1e-7
//! 1.95 s (11), 1e-8 3.00 s (24): the runs certify at 1e-8 (`CERTIFIED`),
//! and the fallbacks to clarabel are what the tighter width costs. With the
//! twin rows, the refinement step and the tiled normal equations (least of
//! three to five runs): 1e-8 2.17 s (15 fallbacks); double_tank 1e-8
//! 3.56 s (6.06 s before).

#[path = "common/mod.rs"]
mod common;

use qsweep::core::design::{SolveOptions, Solver, solve_design};
fn main() {
    let (grid, prep, ids) = common::limit_lps_of_named_sweep();
    for tol in [1e-6, 1e-7, 1e-8] {
        let t = std::time::Instant::now();
        let mut by = std::collections::BTreeMap::new();
        let mut iters = 0;
        for &id in &ids {
            let mut o = SolveOptions::new(Solver::Fast).with_dual_bound();
            o.certified = tol;
            let r = solve_design(&prep, &grid.point(id).at_limit_order(), &o).unwrap();
            *by.entry(format!("{:?}", r.solved_by)).or_insert(0) += 1;
            iters += r.iterations;
        }
        println!(
            "{tol:e}: {} LPs {:.3} s {:?} iterations {}",
            ids.len(),
            t.elapsed().as_secs_f64(),
            by,
            iters
        );
    }
}
