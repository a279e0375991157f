//! Probe of the simplex engine on a shipped grid's design LPs.
//!
//! `cargo run --release --example warm_start_probe -- SWEEP [LIMIT]`
//! (SWEEP: mass_spring or double_tank; LIMIT: designs, default all).
//! For each design: the interior point stopped early (as the fast path's
//! first round), then the polish from its active rows (pivots, time), and
//! the simplex started from the optimal basis of the design before it in
//! the grid's warm-start tree (pivots, time).

use std::path::Path;
use std::time::Instant;

use qsweep::batch::grid::Grid;
use qsweep::batch::runner::prepare;
use qsweep::core::lp::LpProblem;
use qsweep::spec::DesignSpec;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map_or("mass_spring", |s| s.as_str());
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("sweeps")
        .join(format!("{name}.toml"));
    let spec = DesignSpec::from_file(&path).expect("shipped sweep");
    let grid = Grid::new(&spec, 10_000_000).expect("grid");
    let prep = prepare(&spec, &grid).expect("prepared");
    let limit: u64 = args.get(2).map_or(grid.count, |s| s.parse().unwrap());
    let h = prep.plant.sample_time;
    // MSTAR=1: the m* LPs (gamma_limit) instead of the design LPs
    let limit_lps = std::env::var_os("MSTAR").is_some();
    let mu: f64 = std::env::var("MU")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1e-8);
    let pl: usize = std::env::var("PL")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(40);
    let lp_of = |id: u64| -> LpProblem {
        let mut p = grid.point(id);
        if limit_lps {
            p = Grid::limit_point(p);
        }
        let e: Vec<_> = p
            .bounds
            .iter()
            .map(|(pair, s)| s.expand(*pair, p.horizon, h))
            .collect();
        LpProblem::assemble(&prep.markov, &e, p.q_order, p.horizon, p.steady_state).unwrap()
    };
    let mut polish_t = Vec::new();
    let mut polish_p = Vec::new();
    let mut polish_fail = 0;
    let mut errs = std::collections::BTreeMap::new();
    let mut bases = std::collections::HashMap::new();
    for id in 0..limit.min(grid.count) {
        if limit_lps && grid.indices(id).last() != Some(&0) {
            continue;
        }
        let lp = lp_of(id);
        let cols = lp.used_columns();
        let Some(ip) = lp.interior_point(1e-9, mu, 80) else {
            continue;
        };
        let t = Instant::now();
        let v = lp
            .start_basis(&cols, &ip.x, &ip.z)
            .ok_or(qsweep::core::simplex::SimplexStop::Singular)
            .and_then(|b| lp.simplex(&cols, b, 4 * cols.len() + pl));
        polish_t.push(t.elapsed().as_secs_f64() * 1e6);
        match v {
            Ok(v) => {
                polish_p.push(v.pivots as f64);
                bases.insert(id, v.basis);
            }
            Err(e) => {
                polish_fail += 1;
                *errs.entry(format!("{e:?}")).or_insert(0) += 1;
            }
        }
    }
    let med = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        if v.is_empty() {
            f64::NAN
        } else {
            v[v.len() / 2]
        }
    };
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    println!(
        "polish from the early-stopped interior point: {} LPs, {} failed, pivots mean {:.1} median {}, time median {:.1} us mean {:.1} us",
        polish_t.len(),
        polish_fail,
        mean(&polish_p),
        med(&mut polish_p.clone()),
        med(&mut polish_t.clone()),
        mean(&polish_t)
    );
    println!("polish stops: {errs:?}");
    let mut warm_t = Vec::new();
    let mut warm_p = Vec::new();
    let mut warm_fail = 0;
    let mut werrs = std::collections::BTreeMap::new();
    for id in 0..limit.min(grid.count) {
        if limit_lps && grid.indices(id).last() != Some(&0) {
            continue;
        }
        let Some(parent) = grid.warm_parent(id) else {
            continue;
        };
        let Some(b) = bases.get(&parent) else {
            continue;
        };
        let lp = lp_of(id);
        let cols = lp.used_columns();
        let t = Instant::now();
        if std::env::var("QS_ID")
            .ok()
            .and_then(|s| s.parse::<u64>().ok())
            == Some(id)
        {
            unsafe { std::env::set_var("QS_TRACE", "1") };
        }
        let v = lp.simplex(&cols, b.clone(), 4 * cols.len() + pl);
        unsafe { std::env::remove_var("QS_TRACE") };
        if v.is_err() && std::env::var_os("QS_LIST").is_some() {
            println!("failed {id} (k = {}, m = {})", cols.len(), lp.n_rows());
        }
        warm_t.push(t.elapsed().as_secs_f64() * 1e6);
        match v {
            Ok(v) => warm_p.push(v.pivots as f64),
            Err(e) => {
                warm_fail += 1;
                *werrs.entry(format!("{e:?}")).or_insert(0) += 1;
            }
        }
    }
    println!(
        "simplex from the warm-start parent's basis: {} LPs, {} failed, pivots mean {:.1} median {}, time median {:.1} us mean {:.1} us",
        warm_t.len(),
        warm_fail,
        mean(&warm_p),
        med(&mut warm_p.clone()),
        med(&mut warm_t.clone()),
        mean(&warm_t)
    );
    println!("warm stops: {werrs:?}");
    let mut hist = [0usize; 8];
    for p in &warm_p {
        hist[match *p as usize {
            0 => 0,
            1 => 1,
            2..=3 => 2,
            4..=7 => 3,
            8..=15 => 4,
            16..=31 => 5,
            32..=63 => 6,
            _ => 7,
        }] += 1;
    }
    println!("warm pivots 0,1,2-3,4-7,8-15,16-31,32-63,64+: {hist:?}");
}
