//! Where the proven dual bound (docs/conventions.md §7) is not reached on
//! a shipped grid: every design LP (or, with `limit`, every m* LP), solved
//! by the dense interior point, its duals corrected to stationarity, then
//! proven; counts per outcome and the worst cases.
//! `cargo run --release --example proof_failures -- mass_spring [limit]`.

#[path = "common/mod.rs"]
mod common;

use qsweep::core::design::step_lp;
use qsweep::core::lp::proof::ProofFailure;

fn main() {
    let (grid, prep, reps) = common::limit_lps_of_named_sweep();
    let limit = std::env::args().nth(2).as_deref() == Some("limit");
    let ids: Vec<u64> = if limit {
        reps
    } else {
        (0..grid.count).collect()
    };
    let (mut ok, mut sign, mut cond, mut rank, mut other, mut wide) = (0, 0, 0, 0, 0, 0);
    let mut worst = 0.0f64;
    for &id in &ids {
        let mut point = grid.point(id);
        if limit {
            point = point.at_limit_order();
        }
        let Ok(lp) = step_lp(&prep, &point) else {
            continue;
        };
        let Some(p) = lp.dense().interior_point(1e-9, 1e-14, 80) else {
            continue;
        };
        let vertex = std::env::args().nth(3).as_deref() == Some("vertex");
        let (x, z) = if vertex {
            match lp.polished_vertex(&p.x, &p.z) {
                Some(v) => (v.x, v.z),
                None => {
                    other += 1;
                    continue;
                }
            }
        } else {
            (p.x.clone(), lp.correct_duals(&p.z).unwrap_or(p.z.clone()))
        };
        let g = x[lp.n_var - 1];
        match lp.prove_lower_bound(Some(&x), &z) {
            Ok(pr) => {
                ok += 1;
                let w = (g - pr.lower) / pr.lower.abs().max(1.0);
                worst = worst.max(w);
                if w > 1e-8 {
                    wide += 1;
                    if wide <= 5 {
                        println!(
                            "design {id}: width {w:.2e} (rho {:.1e}, delta {:.1e})",
                            pr.rho, pr.delta
                        );
                    }
                }
            }
            Err(ProofFailure::Sign { delta, smallest }) => {
                sign += 1;
                if sign <= 5 {
                    println!(
                        "design {id}: sign, delta {delta:.1e}, smallest {smallest:.1e}, gamma {g:.3e}"
                    );
                }
            }
            Err(ProofFailure::Conditioning { rho }) => {
                cond += 1;
                if cond <= 5 {
                    println!(
                        "design {id} {:?}: conditioning, rho {rho:.1e}",
                        grid.values(id)
                    );
                }
            }
            Err(ProofFailure::Rank) => {
                rank += 1;
                if rank <= 5 {
                    println!("design {id}: rank");
                }
            }
            Err(e) => {
                other += 1;
                println!("design {id}: {e:?}");
            }
        }
    }
    println!(
        "{} LPs: proven {ok} (worst width {worst:.2e}, {wide} above 1e-8), sign {sign}, conditioning {cond}, rank {rank}, other {other}",
        ids.len()
    );
}
