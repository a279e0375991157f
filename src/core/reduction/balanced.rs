//! Balanced realization by the square-root method and balanced singular
//! perturbation (residualization) of a stable discrete system
//! (docs/conventions.md §8; Laub, Heath, Paige & Ward, IEEE TAC 32(2), 1987, for the
//! square-root balancing; Liu & Anderson, Int. J. Control 50(4), 1989, for
//! singular perturbation; its discrete form as in Matlab `balred`
//! 'MatchDC').

use nalgebra::DMatrix;

use super::lyapunov::gramian_factors;
use crate::core::CoreError;
use crate::core::lti::StateSpace;

/// Hankel singular values at most this fraction of the largest are zero
/// to machine precision (the states are uncontrollable or unobservable:
/// the FIR shift register makes such controllers common); they are
/// truncated from the balanced realization, which leaves the transfer
/// function unchanged to about this relative size.
pub const ZERO_HSV: f64 = 1e-12;

/// A stable system in balanced coordinates, with its Hankel singular
/// values.
#[derive(Debug, Clone)]
pub struct Balanced {
    /// `sigma_i = sqrt(eig(P Q))`, descending, one per state of the system
    /// given (including the ones zero to machine precision).
    pub hankel_singular_values: Vec<f64>,
    /// The balanced realization of the states with `sigma_i > ZERO_HSV
    /// sigma_1`: both Gramians equal `diag(sigma_1 .. sigma_k)`.
    pub sys: StateSpace,
    /// Relative residual of the two Lyapunov equations solved.
    pub lyapunov_residual: f64,
}

/// Balances the stable `g` (square-root method): with the Gramian factors
/// `P = Lp Lp'`, `Q = Lq Lq'` ([`gramian_factors`]) and the SVD
/// `Lq' Lp = U S V'`, the states `T = S^(-1/2) U' Lq'` (with
/// `T^-1 = Lp V S^(-1/2)`) restricted to the nonzero singular values give
/// `(T A T^-1, T B, C T^-1, D)`.
pub fn balance(g: &StateSpace) -> Result<Balanced, CoreError> {
    let n = g.order();
    let (ny, nu) = (g.c.nrows(), g.b.ncols());
    if n == 0 {
        return Ok(Balanced {
            hankel_singular_values: Vec::new(),
            sys: g.clone(),
            lyapunov_residual: 0.0,
        });
    }
    let (lp, lq, residual) = gramian_factors(&g.a, &g.b, &g.c)?;
    if lp.ncols() == 0 || lq.ncols() == 0 || lp.norm() == 0.0 || lq.norm() == 0.0 {
        // no state is both reachable and observable: G = D
        return Ok(Balanced {
            hankel_singular_values: vec![0.0; n],
            sys: StateSpace::new(
                DMatrix::zeros(0, 0),
                DMatrix::zeros(0, nu),
                DMatrix::zeros(ny, 0),
                g.d.clone(),
            )?,
            lyapunov_residual: residual,
        });
    }
    let svd = (lq.transpose() * &lp).svd(true, true);
    let mut order: Vec<usize> = (0..svd.singular_values.len()).collect();
    order.sort_by(|&i, &j| svd.singular_values[j].total_cmp(&svd.singular_values[i]));
    let mut sigma: Vec<f64> = order.iter().map(|&i| svd.singular_values[i]).collect();
    let top = sigma.first().copied().unwrap_or(0.0);
    let k = sigma.iter().filter(|s| **s > ZERO_HSV * top).count();
    // one value per state: the factors may have fewer columns than n
    sigma.resize(n, 0.0);
    let u = svd.u.as_ref().expect("U computed");
    let vt = svd.v_t.as_ref().expect("V' computed");
    let mut t = DMatrix::zeros(k, n);
    let mut ti = DMatrix::zeros(n, k);
    let lq_t = lq.transpose();
    for (r, &i) in order.iter().take(k).enumerate() {
        let w = 1.0 / sigma[r].sqrt();
        t.row_mut(r)
            .copy_from(&((u.column(i).transpose() * &lq_t) * w));
        ti.column_mut(r)
            .copy_from(&((&lp * vt.row(i).transpose()) * w));
    }
    let sys = StateSpace::new(&t * &g.a * &ti, &t * &g.b, &g.c * &ti, g.d.clone())?;
    Ok(Balanced {
        hankel_singular_values: sigma,
        sys,
        lyapunov_residual: residual,
    })
}

/// Balanced singular perturbation of a balanced stable system to `r`
/// states: with the partition of `(A, B, C, D)` after state r and
/// `E = (I - A22)^-1`,
///
/// `A_r = A11 + A12 E A21`, `B_r = B1 + A12 E B2`,
/// `C_r = C1 + C2 E A21`, `D_r = D + C2 E B2`,
///
/// the discrete residualization (the discarded states held at their
/// steady state x2 = A21 x1 + A22 x2 + B2 u), which keeps the DC gain:
/// `G_r(1) = G(1)`. `r >= order` returns the system itself.
pub fn residualize(b: &StateSpace, r: usize) -> Result<StateSpace, CoreError> {
    let n = b.order();
    if r >= n {
        return Ok(b.clone());
    }
    let s = n - r;
    let (ny, nu) = (b.c.nrows(), b.b.ncols());
    let a11 = b.a.view((0, 0), (r, r));
    let a12 = b.a.view((0, r), (r, s));
    let a21 = b.a.view((r, 0), (s, r));
    let a22 = b.a.view((r, r), (s, s));
    let b1 = b.b.view((0, 0), (r, nu));
    let b2 = b.b.view((r, 0), (s, nu));
    let c1 = b.c.view((0, 0), (ny, r));
    let c2 = b.c.view((0, r), (ny, s));
    let lu = (DMatrix::identity(s, s) - a22).lu();
    let singular = || CoreError::Numerical("residualization: I - A22 is singular".into());
    let ea21 = lu.solve(&a21.into_owned()).ok_or_else(singular)?;
    let eb2 = lu.solve(&b2.into_owned()).ok_or_else(singular)?;
    StateSpace::new(
        a11 + a12 * &ea21,
        b1 + a12 * &eb2,
        c1 + c2 * &ea21,
        &b.d + c2 * &eb2,
    )
}
