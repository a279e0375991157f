//! The margins' frequency grid, the margins themselves, and the search
//! for peaks and crossovers on the grid (Brent's method, regula falsi):
//! shared by one loop ([`super::siso`]) and several ([`super::mimo`]).

/// Log-spaced points of [`margin_grid`] (5 decades).
pub const MARGIN_GRID_LOG: usize = 2000;
/// Uniformly spaced points of [`margin_grid`].
pub const MARGIN_GRID_LINEAR: usize = 500;

/// The margins' frequency grid in rad/s on [0, pi/h]: 0, `MARGIN_GRID_LOG`
/// points log-spaced from 1e-5 pi/h to pi/h and the multiples of
/// pi/h / `MARGIN_GRID_LINEAR` between, sorted, duplicates dropped (2500
/// points).
pub fn margin_grid(h: f64) -> Vec<f64> {
    let nyq = std::f64::consts::PI / h;
    let mut w = vec![0.0, nyq];
    let n = MARGIN_GRID_LOG;
    for k in 0..n {
        w.push(nyq * 10f64.powf(-5.0 + 5.0 * k as f64 / (n - 1) as f64));
    }
    for k in 1..MARGIN_GRID_LINEAR {
        w.push(nyq * k as f64 / MARGIN_GRID_LINEAR as f64);
    }
    w.sort_by(f64::total_cmp);
    w.dedup_by(|a, b| (*a - *b).abs() <= 1e-12 * nyq);
    w
}

/// The margins of a stable loop. `None` for gm or pm: no crossover of that
/// kind (an infinite margin).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Margins {
    /// max |S| over [0, pi/h], and where (rad/s).
    pub ms: f64,
    pub ms_omega: f64,
    /// max |T| = max |1 - S|, and where.
    pub mt: f64,
    pub mt_omega: f64,
    /// Gain margin (a factor): over the phase crossovers the 1/|L|
    /// nearest to 1 in log scale (it can be below 1).
    pub gm: Option<f64>,
    pub gm_omega: Option<f64>,
    /// Phase margin in degrees: over the gain crossovers
    /// `(arg L mod 360) - 180` of the smallest magnitude.
    pub pm: Option<f64>,
    pub pm_omega: Option<f64>,
    /// Whether gm and pm are defined: one actuator and one measurement. With
    /// several (docs/conventions.md §11) ms and mt are the peaks of the largest
    /// singular value of S_o and T_o, and gm, pm are empty, not infinite.
    pub loop_at_a_time: bool,
}

impl Margins {
    /// The stability margin 1/ms.
    pub fn sm(&self) -> f64 {
        1.0 / self.ms
    }

    /// The largest relative difference between two margin sets (gm and
    /// pm: infinite when one side has a crossover the other has not; pm
    /// relative to 180 degrees).
    pub fn difference(&self, other: &Margins) -> f64 {
        let rel = |a: f64, b: f64| (a - b).abs() / a.abs().max(b.abs()).max(1e-300);
        let opt = |a: Option<f64>, b: Option<f64>, scale: f64| match (a, b) {
            (Some(x), Some(y)) => (x - y).abs() / scale.max(x.abs().max(y.abs())),
            (None, None) => 0.0,
            _ => f64::INFINITY,
        };
        rel(self.ms, other.ms)
            .max(rel(self.mt, other.mt))
            .max(opt(self.gm, other.gm, 1.0))
            .max(opt(self.pm, other.pm, 180.0))
    }
}

/// The maximum of f on [a, b] by Brent's method (R. P. Brent, Algorithms
/// for Minimization without Derivatives, 1973, ch. 5: parabolic
/// interpolation through the three best points, golden-section steps
/// where the parabola is not trusted), to x within 1e-7 relative (plus
/// 1e-12 of the bracket, for a maximum at 0): near a smooth maximum the
/// value is then exact to about 1e-14 relative, far below the 1e-6
/// docs/conventions.md §9 asks. A grid bracket of |S| or |T| takes about 8
/// evaluations of f, against about 25 by golden section alone.
pub(super) fn maximize(f: &dyn Fn(f64) -> f64, a: f64, b: f64) -> (f64, f64) {
    // (3 - sqrt 5) / 2
    const CGOLD: f64 = 0.381_966_011_250_105_1;
    let (mut a, mut b) = (a.min(b), a.max(b));
    let floor = 1e-12 * (b - a);
    // minimizes g = -f
    let g = |t: f64| -f(t);
    let mut x = a + CGOLD * (b - a);
    let (mut w, mut v) = (x, x);
    let mut gx = g(x);
    let (mut gw, mut gv) = (gx, gx);
    // the step before last (e) and the last (d)
    let (mut d, mut e) = (0.0f64, 0.0f64);
    for _ in 0..100 {
        let xm = 0.5 * (a + b);
        let tol1 = 0.5e-7 * x.abs() + floor;
        let tol2 = 2.0 * tol1;
        if (x - xm).abs() <= tol2 - 0.5 * (b - a) {
            break;
        }
        let mut golden = true;
        if e.abs() > tol1 {
            // the parabola through (x, gx), (w, gw), (v, gv)
            let r = (x - w) * (gx - gv);
            let mut q = (x - v) * (gx - gw);
            let mut p = (x - v) * q - (x - w) * r;
            q = 2.0 * (q - r);
            if q > 0.0 {
                p = -p;
            }
            q = q.abs();
            let e_before = e;
            e = d;
            // accepted when it falls inside the bracket and moves less
            // than half the step before last
            if p.abs() < (0.5 * q * e_before).abs() && p > q * (a - x) && p < q * (b - x) {
                d = p / q;
                let u = x + d;
                if u - a < tol2 || b - u < tol2 {
                    d = tol1.copysign(xm - x);
                }
                golden = false;
            }
        }
        if golden {
            e = if x >= xm { a - x } else { b - x };
            d = CGOLD * e;
        }
        let u = if d.abs() >= tol1 {
            x + d
        } else {
            x + tol1.copysign(d)
        };
        let gu = g(u);
        if gu <= gx {
            if u >= x {
                a = x;
            } else {
                b = x;
            }
            (v, gv, w, gw, x, gx) = (w, gw, x, gx, u, gu);
        } else {
            if u < x {
                a = u;
            } else {
                b = u;
            }
            if gu <= gw || w == x {
                (v, gv, w, gw) = (w, gw, u, gu);
            } else if gu <= gv || v == x || v == w {
                (v, gv) = (u, gu);
            }
        }
    }
    (x, -gx)
}

/// A root of f on [a, b] where f(a), f(b) have opposite signs: regula
/// falsi with the Illinois modification, to 1e-13 relative in the
/// frequency (or an exact zero).
pub(super) fn root(f: &dyn Fn(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
    let (mut fa, mut fb) = (f(a), f(b));
    let mut side = 0i8;
    for _ in 0..100 {
        if (b - a).abs() <= 1e-13 * b.abs().max(1e-300) {
            break;
        }
        let c = (a * fb - b * fa) / (fb - fa);
        let c = if c.is_finite() && c > a.min(b) && c < a.max(b) {
            c
        } else {
            0.5 * (a + b)
        };
        let fc = f(c);
        if fc == 0.0 {
            return c;
        }
        if (fc > 0.0) == (fb > 0.0) {
            b = c;
            fb = fc;
            if side == -1 {
                fa *= 0.5;
            }
            side = -1;
        } else {
            a = c;
            fa = fc;
            if side == 1 {
                fb *= 0.5;
            }
            side = 1;
        }
    }
    if fa.abs() < fb.abs() { a } else { b }
}

/// The refined maximum of `|g(S)|` over the grid: the largest local
/// maxima of the grid values (two at most, within 1 % of the largest), each refined between its neighbours (and
/// the grid's ends as they are).
pub(super) fn peak(omega: &[f64], vals: &[f64], f: &dyn Fn(f64) -> f64) -> (f64, f64) {
    peak_among(omega, local_maxima(vals), &|k| vals[k], f)
}

/// The grid points where `vals` is a local maximum (the ends count).
pub(super) fn local_maxima(vals: &[f64]) -> Vec<usize> {
    let n = vals.len();
    (0..n)
        .filter(|&k| (k == 0 || vals[k] >= vals[k - 1]) && (k + 1 == n || vals[k] >= vals[k + 1]))
        .collect()
}

/// [`peak`] given the grid's local maxima `local` and the grid value at
/// a point (`val`): only the local maxima's values are needed.
pub(super) fn peak_among(
    omega: &[f64],
    local: Vec<usize>,
    val: &dyn Fn(usize) -> f64,
    f: &dyn Fn(f64) -> f64,
) -> (f64, f64) {
    let n = omega.len();
    let mut vals: Vec<(usize, f64)> = local.into_iter().map(|k| (k, val(k))).collect();
    // stable: equal values keep the grid's order
    vals.sort_by(|a, b| b.1.total_cmp(&a.1));
    let mut best = (omega[vals[0].0], vals[0].1);
    let top = vals[0].1;
    // a maximum more than 1 % below the grid's largest cannot overtake it
    // between two grid points
    for &(k, vk) in vals.iter().take(2).filter(|&&(_, v)| v >= 0.99 * top) {
        let (lo, hi) = (omega[k.saturating_sub(1)], omega[(k + 1).min(n - 1)]);
        let (om, v) = if hi > lo {
            maximize(f, lo, hi)
        } else {
            (omega[k], vk)
        };
        let (om, v) = if v >= vk { (om, v) } else { (omega[k], vk) };
        if v > best.1 {
            best = (om, v);
        }
    }
    best
}
