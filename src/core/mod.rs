//! Numerics of qsweep: LTI systems, discretization, Riccati equations, the
//! generalized plant, the Q-parameterization, bound rows, LP assembly and
//! solution, controller recovery and its verification.
//!
//! Nothing here knows of files, threads or progress bars.

pub mod baseline;
pub mod bounds;
pub mod controller;
pub mod design;
pub mod frequency;
pub mod lp;
pub mod lti;
pub mod margins;
pub mod plant;
pub mod qparam;
pub mod reduction;
pub mod riccati;
pub mod second_stage;

use thiserror::Error;

/// Errors of the numerical layer. Solver outcomes (infeasible, unbounded)
/// are not errors: they are a [`lp::SolveStatus`].
#[derive(Debug, Clone, Error, PartialEq)]
pub enum CoreError {
    /// Matrix or vector sizes that do not fit together.
    #[error("{0}")]
    Dimension(String),
    /// (A, B) not stabilizable or (A, C) not detectable.
    #[error("{0}")]
    NotStabilizable(String),
    /// A numerical method failed (non-convergence, singular matrix).
    #[error("{0}")]
    Numerical(String),
    /// The specification cannot be used as written.
    #[error("{0}")]
    Spec(String),
}
