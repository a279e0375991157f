//! The plant as the user gives it, and the rejection-configuration
//! generalized plant built from it (docs/conventions.md §2).

use nalgebra::DMatrix;

use super::CoreError;
use super::lti::{StateSpace, TransferFunction, zoh};

/// A discrete plant `x+ = A x + B v, y = C x + D v` with nu actuator
/// inputs and named outputs, ny of them measured (docs/conventions.md §2, §11). v is
/// the plant input (= d - u in the rejection configuration).
///
/// Dimensions: A n×n, B n×nu, C p×n, D p×nu; `output_names.len() == p`.
#[derive(Debug, Clone, PartialEq)]
pub struct Plant {
    pub sys: StateSpace,
    pub output_names: Vec<String>,
    /// Indices into `output_names` of the measured outputs, in the order
    /// of the noises n1..n_ny (distinct, at least one).
    pub measured: Vec<usize>,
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
        measured: Vec<usize>,
    ) -> Result<Self, CoreError> {
        if !(sample_time.is_finite() && sample_time > 0.0) {
            return Err(CoreError::Dimension(format!(
                "sample time must be positive, got {sample_time}"
            )));
        }
        if sys.b.ncols() == 0 {
            return Err(CoreError::Dimension(
                "the plant must have at least one actuator input".into(),
            ));
        }
        if output_names.len() != sys.c.nrows()
            || measured.is_empty()
            || measured.iter().any(|&m| m >= output_names.len())
        {
            return Err(CoreError::Dimension("output names do not fit C".into()));
        }
        for (k, &m) in measured.iter().enumerate() {
            if measured[..k].contains(&m) {
                return Err(CoreError::Spec(format!(
                    "the output `{}` is measured twice",
                    output_names[m]
                )));
            }
            if let Some(d) = sys.d.row(m).iter().find(|v| **v != 0.0) {
                return Err(CoreError::Spec(format!(
                    "the measured output `{}` has a direct feedthrough D = {d}: the measured path must be strictly proper",
                    output_names[m],
                )));
            }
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
        Self::from_state_space(sys, domain, sample_time, vec![output_name], vec![0])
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
            vec![1],
        )
    }

    /// The quadruple-tank process (Johansson, IEEE TCST 8(3), 2000),
    /// linearized at the levels h1..h4 (docs/conventions.md §11): states the level
    /// deviations x1..x4 (cm), inputs the pump voltages v1, v2, outputs
    /// y1 = kc x1 and y2 = kc x2, both measured (in that order), with
    /// `T_i = (A_i / a_i) sqrt(2 h_i / g)`:
    ///
    /// ```text
    /// dx/dt = [[-1/T1, 0, A3/(A1 T3), 0], [0, -1/T2, 0, A4/(A2 T4)],
    ///          [0, 0, -1/T3, 0], [0, 0, 0, -1/T4]] x
    ///       + [[γ1 k1/A1, 0], [0, γ2 k2/A2], [0, (1-γ2) k2/A3], [(1-γ1) k1/A4, 0]] v
    /// ```
    ///
    /// discretized by ZOH at `sample_time`.
    pub fn quadruple_tank(
        p: &QuadrupleTankParameters,
        sample_time: f64,
    ) -> Result<Self, CoreError> {
        let t = |area: f64, outlet: f64, h: f64| area / outlet * (2.0 * h / p.g).sqrt();
        let t1 = t(p.area[0], p.outlet[0], p.level[0]);
        let t2 = t(p.area[1], p.outlet[1], p.level[1]);
        let t3 = t(p.area[2], p.outlet[2], p.level[2]);
        let t4 = t(p.area[3], p.outlet[3], p.level[3]);
        let [a1, a2, a3, a4] = p.area;
        let a = DMatrix::from_row_slice(
            4,
            4,
            &[
                -1.0 / t1,
                0.0,
                a3 / (a1 * t3),
                0.0,
                0.0,
                -1.0 / t2,
                0.0,
                a4 / (a2 * t4),
                0.0,
                0.0,
                -1.0 / t3,
                0.0,
                0.0,
                0.0,
                0.0,
                -1.0 / t4,
            ],
        );
        let (g1, g2) = (p.flow_split[0], p.flow_split[1]);
        let (k1, k2) = (p.pump_gain[0], p.pump_gain[1]);
        let b = DMatrix::from_row_slice(
            4,
            2,
            &[
                g1 * k1 / a1,
                0.0,
                0.0,
                g2 * k2 / a2,
                0.0,
                (1.0 - g2) * k2 / a3,
                (1.0 - g1) * k1 / a4,
                0.0,
            ],
        );
        let c = DMatrix::from_row_slice(2, 4, &[p.kc, 0.0, 0.0, 0.0, 0.0, p.kc, 0.0, 0.0]);
        let sys = StateSpace::new(a, b, c, DMatrix::zeros(2, 2))?;
        Self::from_state_space(
            sys,
            TimeDomain::Continuous,
            sample_time,
            vec!["y1".into(), "y2".into()],
            vec![0, 1],
        )
    }

    /// Number of actuators nu.
    pub fn actuators(&self) -> usize {
        self.sys.b.ncols()
    }
}

/// Parameters of the quadruple-tank process (Johansson 2000; docs/conventions.md §11):
/// tank areas A1..A4 (cm²), outlet areas a1..a4 (cm²), the level sensors'
/// gain kc (V/cm), g (cm/s²), the operating levels h1..h4 (cm), the pump
/// gains k1, k2 (cm³/Vs) and the flow splits γ1, γ2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuadrupleTankParameters {
    pub area: [f64; 4],
    pub outlet: [f64; 4],
    pub kc: f64,
    pub g: f64,
    pub level: [f64; 4],
    pub pump_gain: [f64; 2],
    pub flow_split: [f64; 2],
}

impl QuadrupleTankParameters {
    /// The paper's minimum-phase operating point P-: h = (12.4, 12.7, 1.8,
    /// 1.4) cm, (k1, k2) = (3.33, 3.35), (γ1, γ2) = (0.70, 0.60).
    pub fn minimum_phase() -> Self {
        Self {
            area: [28.0, 32.0, 28.0, 32.0],
            outlet: [0.071, 0.057, 0.071, 0.057],
            kc: 0.5,
            g: 981.0,
            level: [12.4, 12.7, 1.8, 1.4],
            pump_gain: [3.33, 3.35],
            flow_split: [0.70, 0.60],
        }
    }

    /// The paper's non-minimum-phase operating point P+: h = (12.6, 13.0,
    /// 4.8, 4.9) cm, (k1, k2) = (3.14, 3.29), (γ1, γ2) = (0.43, 0.34).
    // 3.14 cm³/Vs is the paper's pump gain, not an approximation of π
    #[allow(clippy::approx_constant)]
    pub fn non_minimum_phase() -> Self {
        Self {
            level: [12.6, 13.0, 4.8, 4.9],
            pump_gain: [3.14, 3.29],
            flow_split: [0.43, 0.34],
            ..Self::minimum_phase()
        }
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

/// Names of the closed loop's channels: the exogenous inputs w and the
/// performance outputs z (docs/conventions.md §1, §11). With one actuator the names
/// are `u` and `d`, with one measured output `n`; with several, u1..u_nu,
/// d1..d_nu and n1..n_ny.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelNames {
    /// w = [d1..d_nu, n1..n_ny].
    pub inputs: Vec<String>,
    /// z = [u1..u_nu, every plant output in declared order].
    pub outputs: Vec<String>,
}

impl ChannelNames {
    /// The rejection configuration's names for nu actuators, ny measured
    /// outputs and the plant's outputs.
    pub fn rejection(nu: usize, ny: usize, plant_outputs: &[String]) -> Self {
        let numbered = |base: &str, count: usize| -> Vec<String> {
            if count == 1 {
                vec![base.to_string()]
            } else {
                (1..=count).map(|k| format!("{base}{k}")).collect()
            }
        };
        let mut inputs = numbered("d", nu);
        inputs.extend(numbered("n", ny));
        let mut outputs = numbered("u", nu);
        outputs.extend(plant_outputs.iter().cloned());
        Self { inputs, outputs }
    }
}

/// The generalized plant of the rejection configuration (docs/conventions.md §2,
/// §8):
///
/// ```text
/// x+ = A x + Bw w + Bu u,   w = [d1..d_nu, n1..n_ny]
/// z  = Cz x + Dzw w + Dzu u, z = [u1..u_nu; y_1 (+n_k if measured k-th); ...]
/// y  = Cy x + Dyw w          (Dyu = 0)
/// ```
///
/// built minimally from the plant's own realization: `Bw = [B 0]`,
/// `Bu = -B` (plant input d - u), `Cz = [0; C]`, `Dzu = [I; -D]`,
/// `Dzw` carries D in the d columns and a 1 at (row of the k-th measured
/// output, column nu + k), `Cy = C_meas` (rows in `measured` order),
/// `Dyw = [0 I]`.
///
/// Dimensions: n states, nu actuators, ny measurements, nz = nu + p
/// performance outputs, nw = nu + ny exogenous inputs.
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
    /// Actuators nu.
    pub nu: usize,
    /// Measured outputs ny.
    pub ny: usize,
    /// Names of w and z.
    pub names: ChannelNames,
    pub sample_time: f64,
}

impl GeneralizedPlant {
    /// The rejection configuration of `plant` (docs/conventions.md §2, §11).
    pub fn rejection(plant: &Plant) -> Self {
        let s = &plant.sys;
        let n = s.order();
        let p = s.c.nrows();
        let nu = s.b.ncols();
        let ny = plant.measured.len();
        let nz = nu + p;
        let nw = nu + ny;
        let mut bw = DMatrix::zeros(n, nw);
        bw.view_mut((0, 0), (n, nu)).copy_from(&s.b);
        let bu = -&s.b;
        let mut cz = DMatrix::zeros(nz, n);
        cz.view_mut((nu, 0), (p, n)).copy_from(&s.c);
        let mut dzw = DMatrix::zeros(nz, nw);
        let mut dzu = DMatrix::zeros(nz, nu);
        for a in 0..nu {
            dzu[(a, a)] = 1.0;
        }
        for i in 0..p {
            for a in 0..nu {
                dzw[(nu + i, a)] = s.d[(i, a)];
                dzu[(nu + i, a)] = -s.d[(i, a)];
            }
        }
        let mut cy = DMatrix::zeros(ny, n);
        let mut dyw = DMatrix::zeros(ny, nw);
        for (k, &m) in plant.measured.iter().enumerate() {
            dzw[(nu + m, nu + k)] = 1.0;
            cy.set_row(k, &s.c.row(m));
            dyw[(k, nu + k)] = 1.0;
        }
        Self {
            a: s.a.clone(),
            bw,
            bu,
            cz,
            dzw,
            dzu,
            cy,
            dyw,
            nu,
            ny,
            names: ChannelNames::rejection(nu, ny, &plant.output_names),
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

    /// Number of exogenous inputs nw = nu + ny.
    pub fn nw(&self) -> usize {
        self.bw.ncols()
    }

    /// Entries of each Q tap, nu·ny.
    pub fn q_entries(&self) -> usize {
        self.nu * self.ny
    }

    /// Whether the plant has one actuator and one measurement (the
    /// thesis's case, where loop-at-a-time margins and the classical
    /// baselines are defined).
    pub fn is_siso(&self) -> bool {
        self.nu == 1 && self.ny == 1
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
        assert_eq!(plant.measured, vec![1]);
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
        assert_eq!(g.names.outputs, vec!["u", "y"]);
        assert_eq!(g.names.inputs, vec!["d", "n"]);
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
