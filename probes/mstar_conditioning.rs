//! The conditioning of one design LP, and what each solver's answer and
//! certificate say about it: the smallest singular values of the tap
//! columns of A and the duplicate columns; the dense interior point's
//! point (its rows checked with compensated dot products, its |x|1) and
//! its certificate; clarabel's answer and its certificate.
//! For the P+ quadruple tank's m* LP (docs/performance.md "The m* LP of
//! the P+ quadruple tank"):
//! `cargo run --release --example mstar_conditioning -- sweeps/quadruple_tank_nmp.toml
//! q_order=121 settle_time=300 actuator_limit=2`.

use qsweep::batch::grid::Grid;
use qsweep::batch::runner::prepare;
use qsweep::core::design::step_lp;
use qsweep::core::lp::LpProblem;
use qsweep::core::lp::certificate::certificate_width;
use qsweep::spec::DesignSpec;

/// `a . x - b` with the products and the sum compensated (TwoProd by
/// fma, Neumaier's sum): exact to about one rounding of the result.
fn residual(a: &[f64], x: &[f64], b: f64) -> f64 {
    let (mut sum, mut c) = (-b, 0.0f64);
    for (a, x) in a.iter().zip(x) {
        let p = a * x;
        let pe = a.mul_add(*x, -p);
        let t = sum + p;
        c += if sum.abs() >= p.abs() {
            (sum - t) + p
        } else {
            (p - t) + sum
        } + pe;
        sum = t;
    }
    sum + c
}

/// gamma raised by the largest compensated row violation, and |x|1.
fn checked(lp: &LpProblem, x: &[f64]) -> (f64, f64) {
    let n = lp.n_var;
    let raise = (0..lp.n_rows())
        .map(|i| {
            let row = lp.row(i);
            let v = residual(row, x, lp.b[i]);
            if v <= 0.0 {
                0.0
            } else if row[n - 1] < 0.0 {
                v / -row[n - 1]
            } else {
                f64::INFINITY
            }
        })
        .fold(0.0, f64::max);
    (x[n - 1] + raise, x.iter().map(|v| v.abs()).sum())
}

fn report(lp: &LpProblem, who: &str, x: &[f64], z: &[f64]) {
    let (g, x1) = checked(lp, x);
    let (xf, lower) = lp.certify(x, z).expect("a certificate");
    let feasible = xf[lp.n_var - 1];
    println!(
        "{who}: gamma {g:.12} (rows checked exactly), |x|1 {x1:.3e}; certificate [{lower:.12}, {feasible:.12}], width {:.1e}",
        certificate_width(feasible, lower)
    );
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut spec = DesignSpec::from_file(std::path::Path::new(&args[0])).unwrap();
    spec.set_all(&args[1..]).unwrap();
    let grid = Grid::new(&spec, 10_000_000).unwrap();
    let prep = prepare(&spec, &grid).unwrap();
    let lp = step_lp(&prep, &spec.point()).unwrap();
    let (m, n) = (lp.n_rows(), lp.n_var);
    println!("{m} rows x {n} columns");
    let taps = nalgebra::DMatrix::from_fn(m, n - 1, |i, j| lp.row(i)[j]);
    let duplicates = (0..n - 1)
        .filter(|&j| (0..j).any(|k| taps.column(j) == taps.column(k)))
        .count();
    let mut sv: Vec<f64> = taps.singular_values().iter().copied().collect();
    sv.sort_by(|a, b| b.total_cmp(a));
    println!(
        "tap columns: {duplicates} duplicates; singular values max {:.3e}, smallest 6 {}",
        sv[0],
        sv[sv.len() - 6..]
            .iter()
            .map(|v| format!("{v:.2e}"))
            .collect::<Vec<_>>()
            .join(" ")
    );
    let p = lp
        .dense()
        .interior_point(1e-9, 1e-12, 80)
        .expect("an interior point");
    let z = lp.correct_duals(&p.z).unwrap_or(p.z.clone());
    report(&lp, "interior point (duals corrected)", &p.x, &z);
    let s = lp.solve_to(1e-8);
    let mut x = s.q.clone();
    x.extend(s.gamma);
    report(&lp, "clarabel (polished)", &x, &s.duals);
}
