//! Probe (issue 14): the active rows of a sweep's m* LPs, and constraint
//! generation from a subset of their rows, against the full fast solve.
//!
//! `cargo run --release --example mstar_rows -- mass_spring` prints the
//! LPs' size, the full solve's time, the active rows (dual > 1e-9; those
//! past the horizon), then per variant of the starting subset (every row of
//! the pair with the largest |r(0)|, so that q is bounded, plus every 4th
//! or 16th tail row; `guardprev` adds the previous LP's active rows) the
//! time, the rounds (sub-LP, every violated row added, re-solve until the
//! sub-LP's duals certify the full LP) and the rows used. Measured on the
//! mass-spring (392 LPs of 708 rows x 60 columns): full 0.90 s; active rows
//! median 20, max 114; generation 1.4-3.1 s in 2-4 rounds, about 500 rows:
//! slower, because the optimal face is large (dual degenerate) and a
//! sub-LP's central solution violates many of the rows left out.

#[path = "common/mod.rs"]
mod common;
use qsweep::core::design::step_lp;
use qsweep::core::lp::certificate::certificate_width;
use qsweep::core::lp::{CERTIFIED, RowKind};
fn main() {
    let (grid, prep, ids) = common::limit_lps_of_named_sweep();
    let lps: Vec<_> = ids
        .iter()
        .map(|&id| step_lp(&prep, &grid.point(id).at_limit_order()).unwrap())
        .collect();
    println!(
        "{} LPs, rows {} cols {}",
        lps.len(),
        lps[0].n_rows(),
        lps[0].n_var
    );
    let t = std::time::Instant::now();
    let mut full = Vec::new();
    let mut nact = Vec::new();
    let mut ntail = Vec::new();
    for lp in &lps {
        let s = lp.solve_fast(CERTIFIED);
        if let Some(s) = &s {
            let act: Vec<usize> = (0..lp.n_rows()).filter(|&i| s.duals[i] > 1e-9).collect();
            ntail.push(
                act.iter()
                    .filter(|&&i| matches!(lp.meta[i].kind, RowKind::Sample(k) if k > lp.horizon))
                    .count(),
            );
            nact.push(act.len());
        }
        full.push(s);
    }
    println!(
        "full: {:.3} s, solved {}",
        t.elapsed().as_secs_f64(),
        full.iter().filter(|s| s.is_some()).count()
    );
    nact.sort();
    ntail.sort();
    println!(
        "active rows median {} max {}; tail median {} max {}",
        nact[nact.len() / 2],
        nact.last().unwrap(),
        ntail[ntail.len() / 2],
        ntail.last().unwrap()
    );
    // constraint generation: start from a subset, add violated rows
    for mode in ["guard", "guardprev", "guard16"] {
        let t = std::time::Instant::now();
        let mut rounds_total = 0;
        let mut ok = 0;
        let mut rows_used = 0;
        let mut prev_active: Option<Vec<bool>> = None;
        let mut maxdiff: f64 = 0.0;
        let mut fails = 0;
        for (li, lp) in lps.iter().enumerate() {
            let m = lp.n_rows();
            let n = lp.n_var;
            let h = lp.horizon;
            // the pair whose first coefficient is largest: its rows bound q
            let r0: Vec<f64> = (0..lp.meta.iter().map(|r| r.pair).max().unwrap() + 1)
                .map(|p| {
                    let i = lp
                        .meta
                        .iter()
                        .position(|r| r.pair == p && r.kind == RowKind::Sample(0))
                        .unwrap();
                    lp.row(i)[0].abs()
                })
                .collect();
            let gp = (0..r0.len())
                .max_by(|&a, &b| r0[a].total_cmp(&r0[b]))
                .unwrap();
            let stride = if mode == "guard16" { 16 } else { 4 };
            let mut keep: Vec<bool> = lp
                .meta
                .iter()
                .map(|r| {
                    r.pair == gp
                        || match r.kind {
                            RowKind::Sample(k) if k > h => (k - h) % stride == 0,
                            _ => true,
                        }
                })
                .collect();
            if mode == "guardprev"
                && let Some(p) = &prev_active
            {
                for (k, &a) in keep.iter_mut().zip(p) {
                    *k |= a;
                }
            }
            let mut done = None;
            for _round in 0..8 {
                rounds_total += 1;
                let rows: Vec<usize> = (0..m).filter(|&i| keep[i]).collect();
                let sub = lp.subset(&rows);
                let Some(sol) = sub.solve_fast(CERTIFIED) else {
                    fails += 1;
                    break;
                };
                let mut x = sol.q.clone();
                x.push(sol.gamma.unwrap());
                let mut z = vec![0.0; m];
                for (j, &i) in rows.iter().enumerate() {
                    z[i] = sol.duals[j];
                }
                if let Some((xf, lower)) = lp.certify(&x, &z)
                    && certificate_width(xf[n - 1], lower) <= CERTIFIED
                {
                    done = Some((lower, z));
                    rows_used += rows.len();
                    break;
                }
                let mut added = false;
                for (i, k) in keep.iter_mut().enumerate() {
                    if !*k {
                        let ax: f64 = lp.row(i).iter().zip(&x).map(|(a, v)| a * v).sum();
                        if ax > lp.b[i] {
                            *k = true;
                            added = true;
                        }
                    }
                }
                if !added {
                    break;
                }
            }
            if let Some((lower, z)) = done {
                ok += 1;
                if let Some(f) = &full[li] {
                    maxdiff = maxdiff.max(((lower - f.gamma.unwrap()) / f.gamma.unwrap()).abs());
                }
                prev_active = Some(z.iter().map(|&v| v > 1e-12).collect());
            }
        }
        println!(
            "{mode}: {:.3} s, ok {ok}, rounds {rounds_total}, rows used mean {:.0}, maxdiff {maxdiff:e} ipm fails {fails}",
            t.elapsed().as_secs_f64(),
            rows_used as f64 / ok.max(1) as f64
        );
    }
}
