//! qsweep: limits of performance of feedback controllers, by controller
//! synthesis as linear programs over the Q-(Youla-)parameterization with an
//! FIR Q (the method of the thesis "Controller Synthesis by Linear
//! Programming"; conventions in DESIGN.md).
//!
//! Layers: [`core`] holds the numerics and knows nothing of files;
//! [`spec`] reads sweep files; [`report`] writes the outputs of a design;
//! [`batch`] expands grids and runs them in parallel.

pub mod batch;
pub mod core;
pub mod report;
pub mod spec;
