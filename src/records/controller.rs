//! controller.json, controller_reduced.json and plant.json: the design's
//! controller and the discrete plant it was designed for, as typed serde
//! records (written through a `serde_json::Value`, so keys are sorted).
//! Matrices are lists of rows. Together they close the loop of
//! docs/conventions.md §1: the plant's input is d - u, the controller's
//! input the measured outputs plus sensor noise.

use serde::{Deserialize, Serialize};

/// A matrix as a list of rows.
pub type Rows = Vec<Vec<f64>>;

/// One channel name (one input or output) or a list of them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Channels {
    One(String),
    Many(Vec<String>),
}

/// Q's FIR taps: scalars with one actuator and one measurement, else one
/// nu x ny matrix per tap.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Taps {
    Scalar(Vec<f64>),
    Matrices(Vec<Rows>),
}

/// The stabilizer of the Q-parameterization: state feedback L and
/// observer gain K (docs/conventions.md §3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StabilizerRecord {
    /// `dlqr`, `place`, `none`.
    pub kind: String,
    /// L (nu x n).
    pub l: Rows,
    /// K (n x ny).
    pub k: Rows,
}

/// controller.json (and controller_reduced.json): the discrete controller
/// x(k+1) = a x(k) + b y(k), u(k) = c x(k) + d y(k), where y is the
/// measured outputs plus noise (in `input` order) and u the compensating
/// action (the plant input is d - u).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControllerRecord {
    /// h [s].
    pub sample_time: f64,
    /// The controller's state dimension.
    pub order: usize,
    /// What the controller reads: `y1 + n` (one) or `y1 + n1`, ... (several).
    pub input: Channels,
    /// What it writes: `u` (one) or `u1 (actuator input d1 - u1)`, ...
    pub output: Channels,
    pub a: Rows,
    pub b: Rows,
    pub c: Rows,
    pub d: Rows,
    /// Q's taps (the full controller only: a reduced one is not of the
    /// form of conventions §4 any more).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub q: Option<Taps>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stabilizer: Option<StabilizerRecord>,
    /// controller_reduced.json's: what it was reduced from.
    #[serde(flatten, default, skip_serializing_if = "Option::is_none")]
    pub reduced: Option<ReducedFrom>,
}

/// controller_reduced.json's keys beyond controller.json's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReducedFrom {
    /// The full controller's order.
    pub reduced_from: usize,
    /// The reduced loop's gamma-equivalent (docs/conventions.md §8; null
    /// when its loop is unstable).
    pub gamma_equivalent: Option<f64>,
}

/// plant.json: the discrete plant the design used (after the zero-order
/// hold of a continuous model), x(k+1) = a x(k) + b v(k),
/// y(k) = c x(k) + d v(k), with v = d_load - u the actuator input.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlantRecord {
    /// h [s].
    pub sample_time: f64,
    /// The plant's state dimension n.
    pub order: usize,
    /// The actuators, one per column of b: `u` or `u1`, `u2`, ...; each
    /// receives its load input minus the controller's output (d - u).
    pub inputs: Vec<String>,
    /// The outputs, one per row of c, in the sweep file's order.
    pub outputs: Vec<String>,
    /// The measured outputs, in the order of the controller's inputs (and
    /// of the noises n1, n2, ...).
    pub measured: Vec<String>,
    pub a: Rows,
    pub b: Rows,
    pub c: Rows,
    pub d: Rows,
}

/// A matrix's rows.
pub fn rows(m: &nalgebra::DMatrix<f64>) -> Rows {
    (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
        .collect()
}
