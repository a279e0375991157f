//! The m* LPs of a shipped grid whose interior-point duals, as given and
//! corrected to stationarity, do not certify the answer within
//! `CERTIFIED`: per LP, the widths of those two certificates, of
//! `correct_duals` repeated (ten passes, unweighted) and of the
//! complementary duals (`stationary_complementary_duals`), and who answers
//! it in a run (fast path or the clarabel fallback), with the time.
//! `cargo run --release --example fallback_probe [mass_spring|double_tank]`.

#[path = "common/mod.rs"]
mod common;

use qsweep::core::design::{SolveOptions, SolvedBy, Solver, solve_design, step_lp};
use qsweep::core::lp::CERTIFIED;
use qsweep::core::lp::certificate::certificate_width;

fn main() {
    let (grid, prep, ids) = common::limit_lps_of_named_sweep();
    let (mut hard, mut repeated_ok, mut complementary_ok, mut fallbacks) = (0, 0, 0, 0);
    for &id in &ids {
        let point = grid.point(id).at_limit_order();
        let lp = step_lp(&prep, &point).unwrap();
        let Some(p) = lp.dense().interior_point(1e-9, 1e-14, 80) else {
            continue;
        };
        let width = |z: &[f64]| {
            lp.certify(&p.x, z).map_or(f64::INFINITY, |(xf, lo)| {
                certificate_width(xf[lp.n_var - 1], lo)
            })
        };
        let given = width(&p.z);
        let corrected = lp.correct_duals(&p.z).map_or(f64::INFINITY, |z| width(&z));
        if given <= CERTIFIED || corrected <= CERTIFIED {
            continue;
        }
        hard += 1;
        let mut z = p.z.clone();
        let mut repeated = f64::INFINITY;
        for _ in 0..5 {
            let Some(zc) = lp.correct_duals(&z) else {
                break;
            };
            repeated = repeated.min(width(&zc));
            z = zc;
        }
        let complementary = lp
            .stationary_complementary_duals(&p.x, &p.z, CERTIFIED)
            .map_or(f64::INFINITY, |c| c.2);
        repeated_ok += (repeated <= CERTIFIED) as usize;
        complementary_ok += (complementary <= CERTIFIED) as usize;
        let t = std::time::Instant::now();
        let o = SolveOptions::new(Solver::Fast).with_dual_bound();
        let r = solve_design(&prep, &point, &o).unwrap();
        let ms = t.elapsed().as_secs_f64() * 1e3;
        fallbacks += (r.solved_by == SolvedBy::Fallback) as usize;
        println!(
            "design {id}: widths given {given:.1e} corrected {corrected:.1e} \
             repeated {repeated:.1e} complementary {complementary:.1e}; \
             the run: {:?} in {ms:.1} ms",
            r.solved_by
        );
    }
    println!(
        "{} m* LPs, {hard} not certified by their duals as given or corrected: \
         repeated correction certifies {repeated_ok}, complementary duals \
         {complementary_ok}; {fallbacks} left to clarabel in a run",
        ids.len()
    );
}
