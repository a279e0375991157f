//! Probe of the simplex engine on a shipped grid's design LPs.
//!
//! `cargo run --release --example warm_start_probe -- SWEEP [LIMIT]`
//! (SWEEP: mass_spring or double_tank; LIMIT: designs, default all).
//! For each design: the interior point stopped early (as the fast path's
//! first round), then the polish from its active rows (pivots, time), and
//! the simplex started from the optimal basis of the design before it in
//! the grid's warm-start tree (pivots, time).
//!
//! `MSTAR=1`: the m* LPs (gamma_limit) instead; `MU`, `PL`: the early
//! stop and the pivot allowance (4 k + PL). `IPMWARM=DELTA` (with
//! `MSTAR=1`): the m* interior point started from the parent's final
//! iterate, slacks and duals raised to DELTA times their mean, against a
//! cold start (measured on the mass-spring: 18.2 -> 15.0 iterations at
//! DELTA 0.1, 14.8 at 0.01, 16.8 at 0.001: not worth chaining the m* LPs).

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
            p = p.at_limit_order();
        }
        let e: Vec<_> = p
            .bounds
            .iter()
            .map(|(pair, s)| s.expand(*pair, p.horizon, h))
            .collect();
        LpProblem::assemble(&prep.markov, &e, p.q_order, p.horizon, p.steady_state).unwrap()
    };
    if let Some(delta) = std::env::var("IPMWARM")
        .ok()
        .and_then(|s| s.parse::<f64>().ok())
    {
        let mut states = std::collections::HashMap::new();
        let (mut cold_it, mut warm_it, mut cold_t, mut warm_t, mut n, mut bad) =
            (0u32, 0u32, 0.0, 0.0, 0, 0);
        for id in 0..limit.min(grid.count) {
            if grid.indices(id).last() != Some(&0) {
                continue;
            }
            let lp = lp_of(id);
            let t = Instant::now();
            let cold = lp.dense().interior_point(1e-9, 1e-12, 200);
            let tc = t.elapsed().as_secs_f64();
            let Some(cold) = cold else { continue };
            if let Some(st) = grid.warm_parent(id).and_then(|p| states.get(&p)) {
                let st: &qsweep::core::lp::ipm::IpmState = st;
                let mut st = st.clone();
                let ms = st.s.iter().sum::<f64>() / st.s.len() as f64;
                let mz = st.z.iter().sum::<f64>() / st.z.len() as f64;
                st.s.iter_mut().for_each(|v| *v = v.max(delta * ms));
                st.z.iter_mut().for_each(|v| *v = v.max(delta * mz));
                let t = Instant::now();
                let warm = lp.dense().interior_point_from(1e-9, 1e-12, 200, Some(&st));
                let tw = t.elapsed().as_secs_f64();
                match warm {
                    Some(w) => {
                        let gap = (w.x[w.x.len() - 1] - cold.x[cold.x.len() - 1]).abs();
                        if gap > 1e-6 {
                            bad += 1;
                        }
                        n += 1;
                        cold_it += cold.iterations;
                        warm_it += w.iterations;
                        cold_t += tc;
                        warm_t += tw;
                    }
                    None => bad += 1,
                }
            }
            states.insert(id, cold.state.clone());
        }
        println!(
            "m* IPM: {n} warm starts ({bad} off), iterations cold {} warm {}, time cold {:.1} ms warm {:.1} ms (means)",
            cold_it as f64 / n as f64,
            warm_it as f64 / n as f64,
            cold_t / n as f64 * 1e3,
            warm_t / n as f64 * 1e3
        );
        return;
    }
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
        let cols = lp.dense().used_columns();
        let Some(ip) = lp.dense().interior_point(1e-9, mu, 80) else {
            continue;
        };
        let t = Instant::now();
        let v = lp
            .dense()
            .start_basis(&cols, &ip.x, &ip.z)
            .ok_or(qsweep::core::lp::simplex::SimplexStop::Singular)
            .and_then(|b| lp.dense().simplex(&cols, b, 4 * cols.len() + pl));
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
        let cols = lp.dense().used_columns();
        let t = Instant::now();
        let v = lp.dense().simplex(&cols, b.clone(), 4 * cols.len() + pl);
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
