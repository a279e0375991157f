//! The proven lower bound (docs/conventions.md §7) against exact optima
//! computed in rational arithmetic, independently of the program's
//! numerics: a planted family with a near-null tap direction that the
//! optimum uses (closed form), and random small LPs (every vertex
//! enumerated exactly).

// dense rational elimination reads best with indices
#![allow(clippy::needless_range_loop)]

use num_bigint::BigInt;
use num_rational::BigRational;
use num_traits::{One, Signed, Zero};
use proptest::prelude::*;
use qsweep::core::lp::LpProblem;

mod common;

/// A float as the exact rational it is.
fn exact(v: f64) -> BigRational {
    BigRational::from_float(v).expect("finite")
}

/// The exact optimum of `min x_last s.t. A x <= b` (floats taken exactly)
/// by enumerating every vertex: each choice of n rows whose square system
/// is non-singular, solved by Gaussian elimination over the rationals,
/// kept when it satisfies every row. For LPs whose feasible set is
/// bounded in q and whose gamma is bounded below (then the optimum is at
/// a vertex).
fn exact_optimum(lp: &LpProblem) -> Option<BigRational> {
    let n = lp.n_var;
    let m = lp.n_rows();
    let a: Vec<Vec<BigRational>> = (0..m)
        .map(|i| lp.row(i).iter().map(|&v| exact(v)).collect())
        .collect();
    let b: Vec<BigRational> = lp.b.iter().map(|&v| exact(v)).collect();
    let mut best: Option<BigRational> = None;
    let mut rows: Vec<usize> = (0..n).collect();
    loop {
        if let Some(x) = solve_exact(&rows, &a, &b, n) {
            let feasible = (0..m).all(|i| {
                let ax: BigRational = (0..n).map(|j| &a[i][j] * &x[j]).sum();
                ax <= b[i]
            });
            if feasible && best.as_ref().is_none_or(|g| x[n - 1] < *g) {
                best = Some(x[n - 1].clone());
            }
        }
        // the next n-subset of 0..m in lexicographic order
        let mut t = n;
        while t > 0 && rows[t - 1] == m - n + t - 1 {
            t -= 1;
        }
        if t == 0 {
            return best;
        }
        rows[t - 1] += 1;
        for u in t..n {
            rows[u] = rows[u - 1] + 1;
        }
    }
}

/// The exact solution of the rows `rows` of A x = b, if the system is
/// non-singular.
fn solve_exact(
    rows: &[usize],
    a: &[Vec<BigRational>],
    b: &[BigRational],
    n: usize,
) -> Option<Vec<BigRational>> {
    let mut m: Vec<Vec<BigRational>> = rows
        .iter()
        .map(|&i| {
            let mut r = a[i].clone();
            r.push(b[i].clone());
            r
        })
        .collect();
    for c in 0..n {
        let p = (c..n).find(|&r| !m[r][c].is_zero())?;
        m.swap(c, p);
        for r in 0..n {
            if r != c && !m[r][c].is_zero() {
                let f = &m[r][c] / &m[c][c];
                for j in c..=n {
                    let v = &f * &m[c][j];
                    m[r][j] -= v;
                }
            }
        }
    }
    Some((0..n).map(|c| &m[c][n] / &m[c][c]).collect())
}

/// The bound of the estimate the proof replaced: `-b'z+ - |A'z+ +
/// e_gamma|inf |x|1` (the dual residual charged against the point's own
/// norm), in floating point as that code computed it.
fn norm_charged_estimate(lp: &LpProblem, x: &[f64], z: &[f64]) -> f64 {
    let n = lp.n_var;
    let mut r = vec![0.0; n];
    r[n - 1] = 1.0;
    for (i, zi) in z.iter().enumerate() {
        for (rj, a) in r.iter_mut().zip(lp.row(i)) {
            *rj += a * zi.max(0.0);
        }
    }
    let r_inf = r.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let x1: f64 = x.iter().map(|v| v.abs()).sum();
    -lp.b.iter().zip(z).map(|(b, z)| b * z.max(0.0)).sum::<f64>() - r_inf * x1
}

/// The planted LP over x = [q1, q2, gamma], `a = fl(1 + eps)`, `e =
/// fl(eps)`:
///   -q1 - a q2 - gamma <= -2,   q1 + q2 - gamma <= 0,   e q2 - gamma <= 0.
/// The columns of q1 and q2 differ by [-(a - 1), 0, e]: a direction of
/// size eps, which the optimum uses (q2* = gamma*/e). All three rows are
/// tight at the optimum: gamma* = 2 / (2 + (a - 1)/e), exactly, with the
/// duals y1 = y2 = gamma*/2, y3 = (a - 1) y1 / e.
fn planted(eps: f64) -> (LpProblem, BigRational) {
    let a = 1.0 + eps;
    let e = eps;
    let lp = LpProblem::from_dense(
        3,
        vec![-1.0, -a, -1.0, 1.0, 1.0, -1.0, 0.0, e, -1.0],
        vec![-2.0, 0.0, 0.0],
    );
    let two = BigRational::from_integer(BigInt::from(2));
    let ratio = (exact(a) - BigRational::one()) / exact(e);
    let gamma = &two / (&two + ratio);
    (lp, gamma)
}

#[test]
fn planted_optimum_is_the_exact_vertex() {
    // the closed form against the independent vertex enumeration
    for eps in [1e-3, 1e-6, 1e-9] {
        let (lp, gamma) = planted(eps);
        assert_eq!(exact_optimum(&lp), Some(gamma), "eps {eps}");
    }
}

#[test]
fn planted_duals_off_the_near_null_direction_are_not_a_bound() {
    // duals that satisfy every dual equation but the near-null one, and
    // that one within 3 eps t: -b'z = gamma* + 2t. Charged against the
    // norm of a point near the origin (gamma raised to 2), the estimate
    // claims a bound above the optimum; the proof must not.
    for eps in [1e-6, 1e-8, 1e-10] {
        for t in [1e-3, 1e-6] {
            let (lp, gamma) = planted(eps);
            let y1 = 1.0 / (2.0 + ((1.0 + eps) - 1.0) / eps);
            let z1 = y1 + t;
            let z = [z1, z1, 1.0 - 2.0 * z1];
            let x = [0.0, 0.0, 2.0];
            let estimate = norm_charged_estimate(&lp, &x, &z);
            assert!(
                exact(estimate) > gamma,
                "the planted case must defeat the norm charge (eps {eps}, t {t})"
            );
            let (xf, lower) = lp.certify(&x, &z).expect("x is feasible");
            assert!(
                exact(lower) <= gamma,
                "eps {eps}, t {t}: {lower} above the optimum"
            );
            assert!(exact(xf[2]) >= gamma);
            // the exact dual is 3 rows of 3 equations: the proof finds it
            let proof = lp.prove_lower_bound(Some(&x), &z).expect("proven");
            let rel = (gamma.clone() - exact(proof.lower)) / gamma.clone();
            assert!(
                rel.abs() < exact(1e-12),
                "eps {eps}: proven {} is far below the optimum",
                proof.lower
            );
        }
    }
}

#[test]
fn planted_solver_answers_are_proven_within_their_width() {
    // the solvers' own answers: primal above, proven bound below the
    // exact optimum, and the certified width as tight as the solve
    for eps in [1e-3, 1e-5, 1e-7] {
        let (lp, gamma) = planted(eps);
        let sol = lp.solve_to(1e-8);
        let mut x = sol.q.clone();
        x.push(sol.gamma.expect("solved"));
        let (xf, _) = lp.certify(&x, &sol.duals).expect("feasible");
        let lower = lp.proven_bound(&x, &sol.duals).expect("proven");
        assert!(exact(lower) <= gamma, "eps {eps}");
        assert!(exact(xf[2]) >= gamma, "eps {eps}");
        let width = (xf[2] - lower) / lower.abs().max(1.0);
        assert!(width <= 1e-8, "eps {eps}: width {width:e}");
    }
}

/// A random small LP of the design LPs' shape: nq taps, pairs of rows
/// bounding `a_i q` within `[d_i - w_i gamma, d_i' + w_i' gamma]`, and a
/// box |q_j| <= 10 (hard rows), so q is bounded and gamma bounded below.
fn random_lp() -> impl Strategy<Value = LpProblem> {
    (1usize..=3, 2usize..=4).prop_flat_map(|(nq, pairs)| {
        let coef = -4i32..=4;
        (
            proptest::collection::vec(coef, nq * pairs),
            proptest::collection::vec((-8i32..=8, 0i32..=8, 1i32..=8, 1i32..=8), pairs),
        )
            .prop_map(move |(a, rows)| {
                let n = nq + 1;
                let mut m = Vec::new();
                let mut b = Vec::new();
                for (p, (d, spread, wu, wl)) in rows.iter().enumerate() {
                    let ai: Vec<f64> = (0..nq).map(|j| a[p * nq + j] as f64 / 3.0).collect();
                    let (lo, hi) = (*d as f64 / 7.0, (*d + *spread) as f64 / 7.0);
                    // a q - wu/5 gamma <= hi;  -a q - wl/5 gamma <= -lo
                    m.extend(ai.iter().copied());
                    m.push(-(*wu as f64) / 5.0);
                    b.push(hi);
                    m.extend(ai.iter().map(|v| -v));
                    m.push(-(*wl as f64) / 5.0);
                    b.push(-lo);
                }
                for j in 0..nq {
                    for s in [1.0, -1.0] {
                        let mut row = vec![0.0; n];
                        row[j] = s;
                        m.extend(row);
                        b.push(10.0);
                    }
                }
                LpProblem::from_dense(n, m, b)
            })
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// proven bound <= exact optimum <= certified primal, on the answers
    /// of both solvers
    #[test]
    fn proven_bound_below_exact_optimum_below_primal(lp in random_lp()) {
        let gamma = exact_optimum(&lp).expect("bounded, with a vertex");
        let n = lp.n_var;
        for sol in [lp.solve_to(1e-8), lp.solve_fast(1e-8).unwrap_or(lp.solve_to(1e-8))] {
            let Some(g) = sol.gamma else { continue };
            let mut x = sol.q.clone();
            x.push(g);
            let (xf, _) = lp.certify(&x, &sol.duals).expect("feasible");
            let lower = lp.proven_bound(&x, &sol.duals).unwrap_or(f64::NEG_INFINITY);
            prop_assert!(exact(lower.max(-1e300)) <= gamma, "proven {} above optimum {}", lower, gamma);
            // the raised point satisfies every row that gamma loosens
            // exactly, and the hard rows (the box) within the 1e-12
            // relative that `certify` allows them (docs/conventions.md §7)
            for i in 0..lp.n_rows() {
                let row = lp.row(i);
                let ax: BigRational = row.iter().zip(&xf).map(|(a, v)| exact(*a) * exact(*v)).sum();
                let allowed = if row[n - 1] < 0.0 { 0.0 } else { 1e-12 * lp.b[i].abs().max(1.0) * 10.0 };
                prop_assert!(ax <= exact(lp.b[i]) + exact(allowed), "row {} violated", i);
            }
            prop_assert!(exact(xf[n - 1]) >= gamma);
            if lower.is_finite() {
                let width = (xf[n - 1] - lower) / lower.abs().max(1.0);
                prop_assert!(width <= 1e-6, "width {:e}", width);
            }
        }
    }
}

#[test]
fn the_design_printout_and_summary_state_the_proven_widths() {
    // the double tank's base design: its gamma and its limit, each with
    // the proven bound below it and the width between them
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("d");
    let o = common::design(&common::sweep("double_tank"), &out);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("of a proven lower bound"), "{text}");
    assert!(text.contains("; proven, within "), "{text}");
    let s = common::read_json(&out.join("summary.json"));
    let lp = &s["lp"];
    let gamma = s["gamma"].as_f64().unwrap();
    let lower = lp["gamma_lower"].as_f64().unwrap();
    assert!(lower <= gamma, "{lp}");
    let width = lp["certified_width"].as_f64().unwrap();
    assert!(
        (width - (gamma - lower) / lower.abs().max(1.0)).abs() <= 1e-15,
        "{lp}"
    );
    assert!(width <= 1e-8, "{lp}");
    assert!(
        lp["limit_certified_width"].as_f64().unwrap() <= 1e-8,
        "{lp}"
    );
    let limit = s["gamma_limit"].as_f64().unwrap();
    assert!(
        limit <= gamma,
        "the limit {limit} above the design's {gamma}"
    );
    assert!(lp["certificate"].as_str().unwrap().contains("§7"));
}
