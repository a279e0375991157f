//! The proven dual bound (`LpProblem::prove_lower_bound`, docs/conventions.md
//! §7) on one LP of a sweep: the step LP of the sweep's base design with
//! `KEY=VALUE` sets, solved by the fast path and by clarabel; per answer its
//! gamma, the proven bound, the relative width, rho, delta and the time.
//! `cargo run --release --example proof_probe -- sweeps/quadruple_tank_nmp.toml
//! q_order=121 settle_time=300 actuator_limit=2`.

use qsweep::batch::grid::Grid;
use qsweep::batch::runner::prepare;
use qsweep::core::design::step_lp;
use qsweep::core::lp::LpProblem;
use qsweep::spec::DesignSpec;
use std::time::Instant;

fn report(lp: &LpProblem, who: &str, x: &[f64], z: &[f64], t_solve: f64) {
    let n = lp.n_var;
    let t = Instant::now();
    let proof = lp.prove_lower_bound(Some(x), z);
    let t_proof = t.elapsed().as_secs_f64();
    let old = lp.certify(x, z).map(|(xf, lo)| (xf[n - 1], lo));
    match proof {
        Ok(p) => {
            let g = old.map(|o| o.0).unwrap_or(f64::NAN);
            println!(
                "{who}: solve {t_solve:.3} s; primal {g:.13}, proven {:.13}, width {:.2e}, rho {:.1e}, delta {:.1e}, proof {t_proof:.3} s (old estimate {:.13})",
                p.lower,
                (g - p.lower) / p.lower.abs().max(1.0),
                p.rho,
                p.delta,
                old.map(|o| o.1).unwrap_or(f64::NAN)
            );
        }
        Err(e) => println!("{who}: solve {t_solve:.3} s; no proof: {e:?} ({t_proof:.3} s)"),
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut spec = DesignSpec::from_file(std::path::Path::new(&args[0])).unwrap();
    spec.set_all(&args[1..]).unwrap();
    let grid = Grid::new(&spec, 10_000_000).unwrap();
    let prep = prepare(&spec, &grid).unwrap();
    let lp = step_lp(&prep, &spec.point()).unwrap();
    println!("{} rows x {} columns", lp.n_rows(), lp.n_var);
    if std::env::var("PROBE_SVD").is_ok() {
        conditioning(&lp);
        near_duplicates(&lp);
        null_directions(&lp);
    }
    let t = Instant::now();
    if let Some(s) = lp.solve_fast(1e-8) {
        let mut x = s.q.clone();
        x.extend(s.gamma);
        report(&lp, "fast", &x, &s.duals, t.elapsed().as_secs_f64());
    } else {
        println!("fast: no answer ({:.3} s)", t.elapsed().as_secs_f64());
    }
    let t = Instant::now();
    let p = lp.dense().interior_point(1e-9, 1e-12, 80);
    if let Some(p) = p {
        let z = lp.correct_duals(&p.z).unwrap_or(p.z.clone());
        report(
            &lp,
            "interior point (duals corrected)",
            &p.x,
            &z,
            t.elapsed().as_secs_f64(),
        );
    }
    let t = Instant::now();
    let s = lp.solve_to(1e-8);
    if s.gamma.is_some() {
        let mut x = s.q.clone();
        x.extend(s.gamma);
        report(&lp, "clarabel", &x, &s.duals, t.elapsed().as_secs_f64());
    } else {
        println!("clarabel: {:?}", s.status);
    }
}

#[allow(dead_code)]
fn conditioning(lp: &LpProblem) {
    let n = lp.n_var;
    let m = lp.n_rows();
    let used = lp.dense().used_columns();
    let mut a = nalgebra::DMatrix::from_fn(m, used.len(), |i, j| lp.row(i)[used[j]]);
    for j in 0..used.len() {
        let c = a.column(j).norm();
        if c > 0.0 {
            a.column_mut(j).scale_mut(1.0 / c);
        }
    }
    let s = a.singular_values();
    let mut v: Vec<f64> = s.iter().copied().collect();
    v.sort_by(|a, b| b.total_cmp(a));
    println!(
        "A (column-scaled, {} used of {n}): sigma max {:.3e}, sigma min {:.3e}; smallest 8: {:?}",
        used.len(),
        v[0],
        v[v.len() - 1],
        &v[v.len().saturating_sub(8)..]
    );
}

#[allow(dead_code)]
fn near_duplicates(lp: &LpProblem) {
    let m = lp.n_rows();
    let used = lp.dense().used_columns();
    let col = |j: usize| (0..m).map(move |i| lp.row(i)[j]);
    for (p, &j) in used.iter().enumerate() {
        let nj = col(j).fold(0.0f64, |a, v| a.max(v.abs()));
        for &l in &used[p + 1..] {
            let d = col(j)
                .zip(col(l))
                .fold(0.0f64, |a, (u, v)| a.max((u - v).abs()));
            if d <= 1e-9 * nj {
                let nz = col(j).zip(col(l)).filter(|(u, v)| u != v).count();
                let nnz = col(j).filter(|u| *u != 0.0).count();
                println!(
                    "columns {j} {l}: max diff {d:.2e} of {nj:.2e}, {nz} entries differ of {nnz} nonzero"
                );
            }
        }
    }
}

#[allow(dead_code)]
fn null_directions(lp: &LpProblem) {
    let m = lp.n_rows();
    let used = lp.dense().used_columns();
    let used: Vec<usize> = used
        .into_iter()
        .filter(|&j| !(484..=487).contains(&j))
        .collect();
    let a = nalgebra::DMatrix::from_fn(m, used.len(), |i, j| lp.row(i)[used[j]]);
    let svd = a.clone().svd(false, true);
    let vt = svd.v_t.unwrap();
    let s = &svd.singular_values;
    let mut idx: Vec<usize> = (0..s.len()).collect();
    idx.sort_by(|&i, &j| s[i].total_cmp(&s[j]));
    for &t in &idx[..3] {
        let v = vt.row(t);
        let mut comps: Vec<(usize, f64)> = (0..used.len())
            .map(|j| (used[j], v[j]))
            .filter(|c| c.1.abs() > 1e-3)
            .collect();
        comps.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
        let av = &a * v.transpose();
        let nz = av.iter().filter(|x| x.abs() > 1e-14).count();
        println!(
            "sigma {:.2e}: |Av| max {:.2e} ({nz} rows > 1e-14); components {:?}",
            s[t],
            av.amax(),
            &comps[..comps.len().min(16)]
        );
    }
}
