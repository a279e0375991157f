//! The design LPs whose warm start from their parent's basis fails (the
//! simplex stalls at its pivot limit, then a cold solve), by the axis of
//! the parent's step, and how many of them a start from one step back
//! along another bound axis (innermost first) reaches instead: what
//! `Grid::warm_predecessors` is built on. Each design starts from its
//! parent only, as before that rule.
//! `cargo run --release --example stall_probe [mass_spring|double_tank]`.
use qsweep::batch::grid::{Grid, WARM_BLOCK};
use qsweep::batch::runner::prepare;
use qsweep::core::design::{SolveOptions, SolvedBy, Solver, WarmStart, solve_design};
use qsweep::spec::DesignSpec;
use std::collections::HashMap;
use std::time::Instant;

fn main() {
    let name = std::env::args().nth(1).unwrap_or("mass_spring".into());
    let spec = DesignSpec::from_file(std::path::Path::new(&format!("sweeps/{name}.toml"))).unwrap();
    let grid = Grid::new(&spec, 10_000_000).unwrap();
    let prep = prepare(&spec, &grid).unwrap();
    let mut bases: HashMap<u64, Option<Vec<usize>>> = HashMap::new();
    let (mut stalls, mut rescued, mut t_stall_path, mut t_alt_ok, mut t_alt_fail, mut tries) =
        (0, 0, 0.0, 0.0, 0.0, 0);
    let mut t_cold_after = 0.0;
    let mut t_cold_all = 0.0;
    let mut by_axis: std::collections::BTreeMap<usize, (u32, u32)> = Default::default();
    let mut alt_axis: std::collections::BTreeMap<usize, (u32, u32)> = Default::default();
    for id in 0..grid.count {
        let point = grid.point(id);
        let parent = grid.warm_parent(id);
        let pb = parent.and_then(|p| bases.get(&p).cloned().flatten());
        let warm = match &pb {
            Some(b) => WarmStart::From(b),
            None => WarmStart::Root,
        };
        let t = Instant::now();
        let r = solve_design(&prep, &point, &SolveOptions::new(Solver::Fast).warm(warm)).unwrap();
        let dt = t.elapsed().as_secs_f64();
        bases.insert(id, r.basis.clone());
        if pb.is_some() {
            let pk = (0..grid.indices(id).len())
                .rev()
                .find(|&k| grid.is_warm_axis(k) && !grid.indices(id)[k].is_multiple_of(WARM_BLOCK))
                .unwrap();
            let e = by_axis.entry(pk).or_insert((0, 0));
            e.0 += 1;
            if r.solved_by != SolvedBy::Warm {
                e.1 += 1;
            }
        }
        if pb.is_some() && r.solved_by != SolvedBy::Warm {
            stalls += 1;
            // a cold solve of this design, timed
            let cold = || {
                let t = Instant::now();
                let opts = SolveOptions::new(Solver::Fast).warm(WarmStart::Root);
                solve_design(&prep, &point, &opts).unwrap();
                t.elapsed().as_secs_f64()
            };
            t_cold_all += cold();
            t_stall_path += dt;
            // alternatives
            let idx = grid.indices(id);
            let vals = grid.values(id);
            let mut ok = false;
            for k in (0..idx.len()).rev() {
                if !grid.is_warm_axis(k) || idx[k].is_multiple_of(WARM_BLOCK) {
                    continue;
                }
                let mut v = vals.clone();
                v[k] = grid.axes[k].values[idx[k] - 1];
                let alt = grid.id_at(&v).unwrap();
                if Some(alt) == parent {
                    continue;
                }
                let Some(Some(ab)) = bases.get(&alt) else {
                    continue;
                };
                tries += 1;
                let t = Instant::now();
                let r2 = solve_design(
                    &prep,
                    &point,
                    &SolveOptions::new(Solver::Fast).warm(WarmStart::From(ab)),
                )
                .unwrap();
                let d2 = t.elapsed().as_secs_f64();
                let e = alt_axis.entry(k).or_insert((0, 0));
                e.0 += 1;
                if r2.solved_by == SolvedBy::Warm {
                    e.1 += 1;
                }
                if r2.solved_by == SolvedBy::Warm {
                    ok = true;
                    t_alt_ok += d2;
                    break;
                } else {
                    t_alt_fail += d2;
                }
            }
            if ok {
                rescued += 1;
            } else {
                t_cold_after += cold();
            }
        }
    }
    println!(
        "by parent axis (warm tries, stalls): {by_axis:?}; alternatives by axis (tries, rescued): {alt_axis:?}; cold re-solves of all stalls {t_cold_all:.3} s"
    );
    println!(
        "{stalls} stalls (their warm+cold path {:.3} s); alternatives tried {tries}, rescued {rescued} ({:.3} s ok, {:.3} s failed tries); cold for the unrescued {:.3} s",
        t_stall_path, t_alt_ok, t_alt_fail, t_cold_after
    );
}
