//! The plant as the user gives it, and the rejection-configuration
//! generalized plant built from it (docs/conventions.md §2).

use nalgebra::DMatrix;

use super::CoreError;
use super::lti::{StateSpace, TransferFunction, zoh};

/// A discrete single-input plant `x+ = A x + B v, y = C x + D v` with named
/// outputs, one of them measured. v is the plant input (= d - u in the
/// rejection configuration).
///
/// Dimensions: A n×n, B n×1, C p×n, D p×1; `output_names.len() == p`.
#[derive(Debug, Clone, PartialEq)]
pub struct Plant {
    pub sys: StateSpace,
    pub output_names: Vec<String>,
    /// Index into `output_names` of the measured output.
    pub measured: usize,
    /// Sample time h in seconds.
    pub sample_time: f64,
}

/// Whether a model is given in continuous time (discretized by ZOH) or
/// already discrete.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeDomain {
    Continuous,
    Discrete,
}

impl Plant {
    /// A plant from a state space in the user's coordinates (kept as
    /// written; continuous ones are discretized by [`zoh`] at `sample_time`).
    pub fn from_state_space(
        sys: StateSpace,
        domain: TimeDomain,
        sample_time: f64,
        output_names: Vec<String>,
        measured: usize,
    ) -> Result<Self, CoreError> {
        if !(sample_time.is_finite() && sample_time > 0.0) {
            return Err(CoreError::Dimension(format!(
                "sample time must be positive, got {sample_time}"
            )));
        }
        if sys.b.ncols() != 1 {
            return Err(CoreError::Dimension(format!(
                "the plant must have one actuator input, got {}",
                sys.b.ncols()
            )));
        }
        if output_names.len() != sys.c.nrows() || measured >= output_names.len() {
            return Err(CoreError::Dimension("output names do not fit C".into()));
        }
        if sys.d[(measured, 0)] != 0.0 {
            return Err(CoreError::Spec(format!(
                "the measured output `{}` has a direct feedthrough D = {}: the measured path must be strictly proper",
                output_names[measured],
                sys.d[(measured, 0)]
            )));
        }
        let sys = match domain {
            TimeDomain::Continuous => zoh(&sys, sample_time)?,
            TimeDomain::Discrete => sys,
        };
        let finite = |m: &nalgebra::DMatrix<f64>| m.iter().all(|v| v.is_finite());
        if !(finite(&sys.a) && finite(&sys.b) && finite(&sys.c) && finite(&sys.d)) {
            return Err(CoreError::Dimension(
                "the discrete model has non-finite entries (it overflows at this sample time)"
                    .into(),
            ));
        }
        Ok(Self {
            sys,
            output_names,
            measured,
            sample_time,
        })
    }

    /// A SISO plant from a transfer function, realized in the `tf2ss`
    /// controllable canonical form (then ZOH when continuous).
    pub fn from_transfer_function(
        tf: &TransferFunction,
        domain: TimeDomain,
        sample_time: f64,
        output_name: String,
    ) -> Result<Self, CoreError> {
        let sys = tf.to_state_space()?;
        Self::from_state_space(sys, domain, sample_time, vec![output_name], 0)
    }

    /// The two-mass spring system of thesis section 3.2 (3-5, 3-6), in
    /// continuous time with x = [p1, p1', p2, p2'], input the motor voltage,
    /// outputs y2 = ky2 p2 (controlled) and y1 = ky1 p1 (measured), in that
    /// order, discretized by ZOH at `sample_time`.
    pub fn mass_spring(p: &MassSpringParameters, sample_time: f64) -> Result<Self, CoreError> {
        let a = DMatrix::from_row_slice(
            4,
            4,
            &[
                0.0,
                1.0,
                0.0,
                0.0,
                -p.k / p.m1,
                -p.d1 / p.m1,
                p.k / p.m1,
                0.0,
                0.0,
                0.0,
                0.0,
                1.0,
                p.k / p.m2,
                0.0,
                -p.k / p.m2,
                -p.d2 / p.m2,
            ],
        );
        let b = DMatrix::from_row_slice(4, 1, &[0.0, p.km / p.m1, 0.0, 0.0]);
        let c = DMatrix::from_row_slice(2, 4, &[0.0, 0.0, p.ky2, 0.0, p.ky1, 0.0, 0.0, 0.0]);
        let sys = StateSpace::new(a, b, c, DMatrix::zeros(2, 1))?;
        Self::from_state_space(
            sys,
            TimeDomain::Continuous,
            sample_time,
            vec!["y2".into(), "y1".into()],
            1,
        )
    }
}

/// Physical parameters of the thesis mass-spring system (section 3.2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassSpringParameters {
    pub m1: f64,
    pub m2: f64,
    pub d1: f64,
    pub d2: f64,
    pub k: f64,
    pub km: f64,
    pub ky1: f64,
    pub ky2: f64,
}

impl MassSpringParameters {
    /// The thesis values: m1 = 2.29, m2 = 2.044, d1 = 3.12, d2 = 3.73,
    /// k = 400, km = 2.96, ky1 = ky2 = 280.
    pub fn thesis() -> Self {
        Self {
            m1: 2.29,
            m2: 2.044,
            d1: 3.12,
            d2: 3.73,
            k: 400.0,
            km: 2.96,
            ky1: 280.0,
            ky2: 280.0,
        }
    }
}

/// Number of exogenous inputs w = [d, n].
pub const NW: usize = 2;
/// Names of the exogenous inputs, in channel order.
pub const INPUT_NAMES: [&str; NW] = ["d", "n"];

/// The generalized plant of the rejection configuration (docs/conventions.md §1, §2):
///
/// ```text
/// x+ = A x + Bw w + Bu u,   w = [d, n]
/// z  = Cz x + Dzw w + Dzu u, z = [u; y_1 (+n if measured); ...]
/// y  = Cy x + Dyw w          (Dyu = 0)
/// ```
///
/// built minimally from the plant's own realization: `Bw = [B 0]`,
/// `Bu = -B` (plant input d - u), `Cz = [0; C]`, `Dzu = [1; -D]`,
/// `Dzw` carries D in the d column and the 1 of n in the measured row,
/// `Cy = C_meas`, `Dyw = [0 1]`.
///
/// Dimensions: n states, nz = 1 + p performance outputs, 2 exogenous inputs.
#[derive(Debug, Clone, PartialEq)]
pub struct GeneralizedPlant {
    pub a: DMatrix<f64>,
    pub bw: DMatrix<f64>,
    pub bu: DMatrix<f64>,
    pub cz: DMatrix<f64>,
    pub dzw: DMatrix<f64>,
    pub dzu: DMatrix<f64>,
    pub cy: DMatrix<f64>,
    pub dyw: DMatrix<f64>,
    /// Names of z: "u" then the plant outputs in declared order.
    pub output_names: Vec<String>,
    pub sample_time: f64,
}

impl GeneralizedPlant {
    /// The rejection configuration of `plant` (docs/conventions.md §2).
    pub fn rejection(plant: &Plant) -> Self {
        let s = &plant.sys;
        let n = s.order();
        let p = s.c.nrows();
        let nz = 1 + p;
        let mut bw = DMatrix::zeros(n, NW);
        bw.set_column(0, &s.b.column(0));
        let bu = -&s.b;
        let mut cz = DMatrix::zeros(nz, n);
        cz.view_mut((1, 0), (p, n)).copy_from(&s.c);
        let mut dzw = DMatrix::zeros(nz, NW);
        let mut dzu = DMatrix::zeros(nz, 1);
        dzu[(0, 0)] = 1.0;
        for i in 0..p {
            dzw[(1 + i, 0)] = s.d[(i, 0)];
            dzu[(1 + i, 0)] = -s.d[(i, 0)];
        }
        dzw[(1 + plant.measured, 1)] = 1.0;
        let cy = s.c.rows(plant.measured, 1).into_owned();
        let mut dyw = DMatrix::zeros(1, NW);
        dyw[(0, 1)] = 1.0;
        let mut output_names = vec!["u".to_string()];
        output_names.extend(plant.output_names.iter().cloned());
        Self {
            a: s.a.clone(),
            bw,
            bu,
            cz,
            dzw,
            dzu,
            cy,
            dyw,
            output_names,
            sample_time: plant.sample_time,
        }
    }

    /// Number of states n.
    pub fn order(&self) -> usize {
        self.a.nrows()
    }

    /// Number of performance outputs nz.
    pub fn nz(&self) -> usize {
        self.cz.nrows()
    }
}

/// The thesis double tank (3-2) in the rejection configuration, for tests.
#[cfg(test)]
pub(crate) fn thesis_tank() -> GeneralizedPlant {
    let tf = TransferFunction {
        num: vec![0.030, 0.026],
        den: vec![1.0, -1.65, 0.68],
    };
    GeneralizedPlant::rejection(
        &Plant::from_transfer_function(&tf, TimeDomain::Discrete, 1.0, "y".into()).unwrap(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mass_spring_continuous_matrices() {
        let p = MassSpringParameters::thesis();
        // the design notes' sketch's rounded entries
        assert!((-p.k / p.m1 - -174.672489).abs() < 1e-6);
        assert!((p.k / p.m2 - 195.694716).abs() < 1e-6);
        assert!((p.km / p.m1 - 1.292576).abs() < 1e-6);
        let plant = Plant::mass_spring(&p, 0.05).unwrap();
        assert_eq!(plant.output_names, vec!["y2", "y1"]);
        assert_eq!(plant.measured, 1);
        assert_eq!(plant.sys.order(), 4);
    }

    #[test]
    fn rejection_configuration_signs() {
        let tf = TransferFunction {
            num: vec![0.030, 0.026],
            den: vec![1.0, -1.65, 0.68],
        };
        let plant =
            Plant::from_transfer_function(&tf, TimeDomain::Discrete, 1.0, "y".into()).unwrap();
        let g = GeneralizedPlant::rejection(&plant);
        assert_eq!(g.output_names, vec!["u", "y"]);
        assert_eq!(g.bu, -&plant.sys.b);
        assert_eq!(g.bw.column(0), plant.sys.b.column(0));
        assert_eq!(g.dzw, DMatrix::from_row_slice(2, 2, &[0.0, 0.0, 0.0, 1.0]));
        assert_eq!(g.dzu, DMatrix::from_row_slice(2, 1, &[1.0, 0.0]));
        assert_eq!(g.dyw, DMatrix::from_row_slice(1, 2, &[0.0, 1.0]));
    }

    #[test]
    fn measured_feedthrough_is_refused() {
        let tf = TransferFunction {
            num: vec![1.0, 0.0],
            den: vec![1.0, -0.5],
        };
        let err =
            Plant::from_transfer_function(&tf, TimeDomain::Discrete, 1.0, "y".into()).unwrap_err();
        assert!(err.to_string().contains("strictly proper"));
    }
}
