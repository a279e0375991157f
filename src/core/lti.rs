//! Linear time-invariant systems on nalgebra: discrete state space, SISO
//! transfer functions in the `tf2ss` controllable canonical form, zero-order
//! hold discretization, Markov parameters, step responses, DC gains and Schur
//! stability.

use nalgebra::{Complex, DMatrix};

use super::CoreError;

/// A state-space system `x+ = A x + B u, y = C x + D u` (discrete) or
/// `x' = A x + B u, y = C x + D u` (continuous, before [`zoh`]).
///
/// Dimensions: `A` n×n, `B` n×p, `C` q×n, `D` q×p.
#[derive(Debug, Clone, PartialEq)]
pub struct StateSpace {
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    pub c: DMatrix<f64>,
    pub d: DMatrix<f64>,
}

impl StateSpace {
    /// Builds a system, checking that the four matrices have compatible sizes.
    pub fn new(
        a: DMatrix<f64>,
        b: DMatrix<f64>,
        c: DMatrix<f64>,
        d: DMatrix<f64>,
    ) -> Result<Self, CoreError> {
        let n = a.nrows();
        if a.ncols() != n {
            return Err(CoreError::Dimension(format!(
                "A must be square, got {}x{}",
                a.nrows(),
                a.ncols()
            )));
        }
        if b.nrows() != n || c.ncols() != n || d.nrows() != c.nrows() || d.ncols() != b.ncols() {
            return Err(CoreError::Dimension(format!(
                "A {}x{}, B {}x{}, C {}x{}, D {}x{} do not fit together",
                n,
                n,
                b.nrows(),
                b.ncols(),
                c.nrows(),
                c.ncols(),
                d.nrows(),
                d.ncols()
            )));
        }
        Ok(Self { a, b, c, d })
    }

    /// Number of states n.
    pub fn order(&self) -> usize {
        self.a.nrows()
    }

    /// Markov parameters `h_0 = D, h_t = C A^(t-1) B` for `t = 0..len`.
    ///
    /// Each entry is q×p. Method: forward iteration `M_t = A M_(t-1)`,
    /// `M_1 = B`, which is exact up to rounding for any (also unstable) A.
    pub fn markov(&self, len: usize) -> Vec<DMatrix<f64>> {
        let mut out = Vec::with_capacity(len);
        if len == 0 {
            return out;
        }
        out.push(self.d.clone());
        let mut m = self.b.clone();
        for _ in 1..len {
            out.push(&self.c * &m);
            m = &self.a * &m;
        }
        out
    }

    /// Step responses `s(k) = sum_{t<=k} h_t` for `k = 0..len` (the response
    /// at sample k to a unit step applied from sample 0, zero initial state).
    pub fn step(&self, len: usize) -> Vec<DMatrix<f64>> {
        let mut acc = DMatrix::zeros(self.d.nrows(), self.d.ncols());
        self.markov(len)
            .into_iter()
            .map(|h| {
                acc += h;
                acc.clone()
            })
            .collect()
    }

    /// The frequency response of a SISO system at a complex point z,
    /// `G(z) = C (z I - A)^-1 B + D` (one complex LU of order n). NaN when
    /// z is a pole.
    pub fn eval_siso(&self, z: Complex<f64>) -> Complex<f64> {
        let n = self.order();
        let d = Complex::new(self.d[(0, 0)], 0.0);
        if n == 0 {
            return d;
        }
        let m = DMatrix::<Complex<f64>>::from_fn(n, n, |i, j| {
            let diag = if i == j { z } else { Complex::new(0.0, 0.0) };
            diag - Complex::new(self.a[(i, j)], 0.0)
        });
        let b = DMatrix::<Complex<f64>>::from_fn(n, 1, |i, _| Complex::new(self.b[(i, 0)], 0.0));
        match m.lu().solve(&b) {
            Some(x) => (0..n).fold(d, |acc, i| {
                acc + Complex::new(self.c[(0, i)], 0.0) * x[(i, 0)]
            }),
            None => Complex::new(f64::NAN, f64::NAN),
        }
    }

    /// The frequency response of any system at a complex point z,
    /// `G(z) = C (z I - A)^-1 B + D` (p×m, one complex LU of order n; the
    /// MIMO counterpart of [`Self::eval_siso`]). NaN when z is a pole.
    pub fn eval(&self, z: Complex<f64>) -> DMatrix<Complex<f64>> {
        let c = |v: f64| Complex::new(v, 0.0);
        let d = self.d.map(c);
        let n = self.order();
        if n == 0 {
            return d;
        }
        let mut m = self.a.map(|v| c(-v));
        for k in 0..n {
            m[(k, k)] += z;
        }
        match m.lu().solve(&self.b.map(c)) {
            Some(x) => self.c.map(c) * x + d,
            None => DMatrix::from_element(d.nrows(), d.ncols(), Complex::new(f64::NAN, f64::NAN)),
        }
    }

    /// DC gain of a discrete system, `G(1) = C (I - A)^-1 B + D`.
    ///
    /// Errors when `I - A` is singular (a pole at z = 1).
    pub fn dc_gain(&self) -> Result<DMatrix<f64>, CoreError> {
        let n = self.order();
        let m = DMatrix::<f64>::identity(n, n) - &self.a;
        let x = m.lu().solve(&self.b).ok_or_else(|| {
            CoreError::Numerical("DC gain: the system has a pole at z = 1".into())
        })?;
        Ok(&self.c * x + &self.d)
    }
}

/// Eigenvalues of a real square matrix (real Schur decomposition, at most
/// 10 000 QR sweeps). NaN for every eigenvalue when the matrix has a
/// non-finite entry or the iteration does not converge (nalgebra's
/// unbounded `Schur::new` can spin forever on such input), so that a
/// spectral radius or a stability test on it is NaN / false, never a hang.
pub fn eigenvalues(a: &DMatrix<f64>) -> Vec<Complex<f64>> {
    let n = a.nrows();
    if n == 0 {
        return Vec::new();
    }
    let nan = || vec![Complex::new(f64::NAN, f64::NAN); n];
    if a.iter().any(|v| !v.is_finite()) {
        return nan();
    }
    match nalgebra::linalg::Schur::try_new(a.clone(), f64::EPSILON, 10_000) {
        Some(s) => s.complex_eigenvalues().iter().copied().collect(),
        None => nan(),
    }
}

/// Spectral radius `max |lambda_i(A)|`; 0 for an empty matrix.
pub fn spectral_radius(a: &DMatrix<f64>) -> f64 {
    eigenvalues(a).iter().map(|l| l.norm()).fold(0.0, f64::max)
}

/// Schur stability: every eigenvalue strictly inside the unit circle,
/// with a margin `1 - 1e-10` so that poles on the circle count as unstable.
pub fn is_schur(a: &DMatrix<f64>) -> bool {
    spectral_radius(a) < 1.0 - 1e-10
}

/// Zero-order-hold discretization of `x' = A x + B u` with sample time h:
/// `[[Ad, Bd], [0, I]] = expm([[A, B], [0, 0]] h)` (C and D unchanged).
///
/// Method: nalgebra's Padé scaling-and-squaring matrix exponential of the
/// (n+p)×(n+p) augmented matrix, which handles singular A (integrators).
pub fn zoh(sys: &StateSpace, h: f64) -> Result<StateSpace, CoreError> {
    if !(h.is_finite() && h > 0.0) {
        return Err(CoreError::Dimension(format!(
            "sample time must be positive, got {h}"
        )));
    }
    let n = sys.order();
    let p = sys.b.ncols();
    let mut m = DMatrix::<f64>::zeros(n + p, n + p);
    m.view_mut((0, 0), (n, n)).copy_from(&(&sys.a * h));
    m.view_mut((0, n), (n, p)).copy_from(&(&sys.b * h));
    let e = m.exp();
    let ad = e.view((0, 0), (n, n)).into_owned();
    let bd = e.view((0, n), (n, p)).into_owned();
    StateSpace::new(ad, bd, sys.c.clone(), sys.d.clone())
}

/// A SISO transfer function `num(x)/den(x)` in descending powers of x
/// (x = z for discrete, s for continuous).
#[derive(Debug, Clone, PartialEq)]
pub struct TransferFunction {
    pub num: Vec<f64>,
    pub den: Vec<f64>,
}

impl TransferFunction {
    /// Realization in the controllable canonical form of Matlab/SciPy
    /// `tf2ss`: den normalized monic of degree n, `A` has first row
    /// `-den[1..=n]` and ones on the subdiagonal, `B = e1`,
    /// `D = num_0` and `C = num[1..=n] - D den[1..=n]` with num left-padded
    /// to n+1 coefficients.
    ///
    /// Errors: empty or leading-zero denominator, degree 0 denominator,
    /// numerator of higher degree than the denominator (improper).
    pub fn to_state_space(&self) -> Result<StateSpace, CoreError> {
        let den = strip_leading_zeros(&self.den);
        let num = strip_leading_zeros(&self.num);
        if den.is_empty() {
            return Err(CoreError::Dimension("denominator is zero".into()));
        }
        let n = den.len() - 1;
        if n == 0 {
            return Err(CoreError::Dimension(
                "denominator has degree 0: a static gain has no state".into(),
            ));
        }
        if num.len() > den.len() {
            return Err(CoreError::Dimension(format!(
                "improper transfer function: numerator degree {} > denominator degree {}",
                num.len() - 1,
                n
            )));
        }
        let lead = den[0];
        let den: Vec<f64> = den.iter().map(|v| v / lead).collect();
        let mut numf = vec![0.0; n + 1 - num.len()];
        numf.extend(num.iter().map(|v| v / lead));
        let d = numf[0];
        let mut a = DMatrix::<f64>::zeros(n, n);
        for j in 0..n {
            a[(0, j)] = -den[j + 1];
        }
        for i in 1..n {
            a[(i, i - 1)] = 1.0;
        }
        let mut b = DMatrix::<f64>::zeros(n, 1);
        b[(0, 0)] = 1.0;
        let c = DMatrix::from_fn(1, n, |_, j| numf[j + 1] - d * den[j + 1]);
        StateSpace::new(a, b, c, DMatrix::from_element(1, 1, d))
    }
}

fn strip_leading_zeros(v: &[f64]) -> Vec<f64> {
    let first = v.iter().position(|x| *x != 0.0).unwrap_or(v.len());
    v[first..].to_vec()
}

/// Convolution of two scalar sequences truncated to `len` samples:
/// `(a*b)(t) = sum_{s=0..t} a(s) b(t-s)` — the Markov parameters of a
/// series connection of two SISO systems.
pub fn convolve(a: &[f64], b: &[f64], len: usize) -> Vec<f64> {
    (0..len)
        .map(|t| {
            (0..=t)
                .filter(|s| *s < a.len() && t - s < b.len())
                .map(|s| a[s] * b[t - s])
                .sum()
        })
        .collect()
}

/// Running sums `c(k) = sum_{t<=k} h(t)`: impulse to step response.
pub fn cumulative(h: &[f64]) -> Vec<f64> {
    let mut acc = 0.0;
    h.iter()
        .map(|v| {
            acc += v;
            acc
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ss(a: &[f64], n: usize, b: &[f64], c: &[f64], d: f64) -> StateSpace {
        StateSpace::new(
            DMatrix::from_row_slice(n, n, a),
            DMatrix::from_row_slice(n, 1, b),
            DMatrix::from_row_slice(1, n, c),
            DMatrix::from_element(1, 1, d),
        )
        .unwrap()
    }

    /// First-order lag x' = -a x + b u: Ad = e^{-ah}, Bd = b (1 - e^{-ah}) / a.
    #[test]
    fn zoh_first_order_lag_closed_form() {
        let (a, b, h) = (2.5, 1.7, 0.13);
        let d = zoh(&ss(&[-a], 1, &[b], &[1.0], 0.0), h).unwrap();
        let ad = (-a * h).exp();
        assert!((d.a[(0, 0)] - ad).abs() < 1e-15);
        assert!((d.b[(0, 0)] - b * (1.0 - ad) / a).abs() < 1e-15);
    }

    /// Double integrator: Ad = [[1, h], [0, 1]], Bd = [h^2/2, h].
    #[test]
    fn zoh_double_integrator_closed_form() {
        let h = 0.05;
        let d = zoh(
            &ss(&[0.0, 1.0, 0.0, 0.0], 2, &[0.0, 1.0], &[1.0, 0.0], 0.0),
            h,
        )
        .unwrap();
        let want_a = [1.0, h, 0.0, 1.0];
        for (i, w) in want_a.iter().enumerate() {
            assert!((d.a[(i / 2, i % 2)] - w).abs() < 1e-15);
        }
        assert!((d.b[(0, 0)] - h * h / 2.0).abs() < 1e-16);
        assert!((d.b[(1, 0)] - h).abs() < 1e-16);
    }

    #[test]
    fn zoh_rejects_bad_sample_time() {
        let s = ss(&[-1.0], 1, &[1.0], &[1.0], 0.0);
        assert!(zoh(&s, 0.0).is_err());
        assert!(zoh(&s, -1.0).is_err());
    }

    /// tf2ss of the thesis tank (3-2), as SciPy prints it:
    /// A = [[1.65, -0.68], [1, 0]], B = [1, 0]', C = [0.03, 0.026], D = 0.
    #[test]
    fn tf2ss_tank_matches_scipy_layout() {
        let tf = TransferFunction {
            num: vec![0.030, 0.026],
            den: vec![1.0, -1.65, 0.68],
        };
        let s = tf.to_state_space().unwrap();
        assert_eq!(s.a, DMatrix::from_row_slice(2, 2, &[1.65, -0.68, 1.0, 0.0]));
        assert_eq!(s.b, DMatrix::from_row_slice(2, 1, &[1.0, 0.0]));
        assert_eq!(s.c, DMatrix::from_row_slice(1, 2, &[0.030, 0.026]));
        assert_eq!(s.d[(0, 0)], 0.0);
        // DC gain H(1) = 0.056 / 0.03
        let g = s.dc_gain().unwrap()[(0, 0)];
        assert!((g - 0.056 / 0.03).abs() < 1e-13);
    }

    #[test]
    fn tf2ss_biproper_and_non_monic() {
        // (2z + 1)/(2z - 1) = 1 + 2/(2z - 1) = 1 + 1/(z - 0.5)
        let tf = TransferFunction {
            num: vec![2.0, 1.0],
            den: vec![2.0, -1.0],
        };
        let s = tf.to_state_space().unwrap();
        assert_eq!(s.d[(0, 0)], 1.0);
        assert_eq!(s.a[(0, 0)], 0.5);
        assert_eq!(s.c[(0, 0)], 1.0);
        assert!(
            TransferFunction {
                num: vec![1.0, 0.0, 0.0],
                den: vec![1.0, 0.5]
            }
            .to_state_space()
            .is_err()
        );
    }

    /// Markov parameters of 1/(z - 0.5): 0, 1, 0.5, 0.25, ...; its step
    /// response 0, 1, 1.5, 1.75, 1.875 (the coefficients of section 2.5).
    #[test]
    fn matrix_response_by_hand_and_as_siso() {
        // G(z) = [1/(z - 0.5); 2/(z - 0.5) + 1] (two outputs, one input)
        let g = StateSpace::new(
            DMatrix::from_element(1, 1, 0.5),
            DMatrix::from_element(1, 1, 1.0),
            DMatrix::from_column_slice(2, 1, &[1.0, 2.0]),
            DMatrix::from_column_slice(2, 1, &[0.0, 1.0]),
        )
        .unwrap();
        let z = Complex::from_polar(1.0, 0.7);
        let v = g.eval(z);
        let want = Complex::new(1.0, 0.0) / (z - 0.5);
        assert!((v[(0, 0)] - want).norm() < 1e-15);
        assert!((v[(1, 0)] - (want * 2.0 + 1.0)).norm() < 1e-15);
        let s = ss(&[0.5], 1, &[1.0], &[1.0], 0.0);
        assert!((s.eval(z)[(0, 0)] - s.eval_siso(z)).norm() < 1e-15);
    }

    #[test]
    fn markov_and_step_of_first_order() {
        let s = TransferFunction {
            num: vec![1.0],
            den: vec![1.0, -0.5],
        }
        .to_state_space()
        .unwrap();
        let h: Vec<f64> = s.markov(5).iter().map(|m| m[(0, 0)]).collect();
        assert_eq!(h, vec![0.0, 1.0, 0.5, 0.25, 0.125]);
        let st: Vec<f64> = s.step(5).iter().map(|m| m[(0, 0)]).collect();
        assert_eq!(st, vec![0.0, 1.0, 1.5, 1.75, 1.875]);
        assert_eq!(cumulative(&h), st);
    }

    #[test]
    fn convolution_is_series_connection() {
        let a = [1.0, 2.0, 3.0];
        let b = [0.0, 1.0, 0.5];
        assert_eq!(convolve(&a, &b, 4), vec![0.0, 1.0, 2.5, 4.0]);
    }

    #[test]
    fn schur_stability_margins() {
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -0.81, 0.0]); // poles ±0.9i
        assert!((spectral_radius(&a) - 0.9).abs() < 1e-12);
        assert!(is_schur(&a));
        let int = DMatrix::from_row_slice(1, 1, &[1.0]);
        assert!(!is_schur(&int));
    }
}
