//! The certificate of the m* LPs (gamma_limit) from duals made stationary
//! and complementary (`LpProblem::stationary_complementary_duals`): on
//! every m* LP of the mass-spring grid whose interior-point duals, as given
//! and corrected to stationarity, certify its answer only more loosely than
//! `CERTIFIED`, the complementary duals are non-negative, stationary, give
//! a bound below clarabel's optimum (weak duality: a bound above it would
//! be no certificate), and certify most of those LPs within `CERTIFIED`
//! (their bound proven, `LpProblem::prove_lower_bound`).

use qsweep::batch::grid::Grid;
use qsweep::batch::runner::prepare;
use qsweep::core::design::step_lp;
use qsweep::core::lp::certificate::certificate_width;
use qsweep::core::lp::{CERTIFIED, LpProblem, SolveStatus};
use qsweep::spec::DesignSpec;

mod common;

fn width(lp: &LpProblem, x: &[f64], z: &[f64]) -> f64 {
    let (xf, lower) = lp.certify(x, z).expect("x feasible up to gamma");
    certificate_width(xf[lp.n_var - 1], lower)
}

fn residual(lp: &LpProblem, z: &[f64]) -> f64 {
    let n = lp.n_var;
    let mut r = vec![0.0; n];
    r[n - 1] = 1.0;
    for (i, zi) in z.iter().enumerate() {
        for (rj, a) in r.iter_mut().zip(lp.row(i)) {
            *rj += a * zi;
        }
    }
    r.iter().fold(0.0f64, |m, v| m.max(v.abs()))
}

#[test]
fn complementary_duals_certify_the_m_star_lps_that_corrected_duals_cannot() {
    let spec = DesignSpec::from_file(&common::sweep("mass_spring")).unwrap();
    let grid = Grid::new(&spec, 10_000_000).unwrap();
    let prep = prepare(&spec, &grid).unwrap();
    let (mut hard, mut certified) = (0, 0);
    for id in grid.limit_representatives() {
        let point = grid.point(id).at_limit_order();
        let lp = step_lp(&prep, &point).unwrap();
        let Some(p) = lp.dense().interior_point(1e-9, 1e-14, 80) else {
            continue;
        };
        if lp.certify(&p.x, &p.z).is_none() {
            continue;
        }
        let corrected = lp
            .correct_duals(&p.z)
            .map_or(f64::INFINITY, |zc| width(&lp, &p.x, &zc));
        if width(&lp, &p.x, &p.z) <= CERTIFIED || corrected <= CERTIFIED {
            continue;
        }
        hard += 1;
        let (xf, z, w) = lp
            .stationary_complementary_duals(&p.x, &p.z, CERTIFIED)
            .expect("complementary duals");
        assert!(z.iter().all(|v| *v >= 0.0), "design {id}: a negative dual");
        // nearly stationary (the proof then moves them to exact
        // stationarity within its delta)
        assert!(
            residual(&lp, &z) < 1e-3,
            "design {id}: not stationary: {}",
            residual(&lp, &z)
        );
        let (g, lower) = lp.certify(&p.x, &z).unwrap();
        assert_eq!(g, xf);
        let reference = lp.solve_clarabel();
        assert_eq!(reference.status, SolveStatus::Solved);
        let optimum = reference.gamma.unwrap();
        assert!(
            lower <= optimum + 1e-12 * optimum.abs().max(1.0),
            "design {id}: bound {lower} above clarabel's optimum {optimum}"
        );
        assert!(
            xf[lp.n_var - 1] >= optimum - 1e-9 * optimum.abs().max(1.0),
            "design {id}: feasible gamma {} below the optimum {optimum}",
            xf[lp.n_var - 1]
        );
        if w <= CERTIFIED {
            certified += 1;
        }
    }
    // the interior point's duals, as given or corrected, leave some of
    // these LPs without a proof within CERTIFIED (8 of 392 when this was
    // written), and the complementary duals prove about half of them (5;
    // the polish's vertex proves the rest in a run)
    assert!(
        hard >= 4,
        "only {hard} m* LPs needed more than corrected duals"
    );
    assert!(
        certified * 2 >= hard,
        "complementary duals certified {certified} of {hard}"
    );
}
