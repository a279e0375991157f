//! The commands: `run` (the pipeline from a checked request to a run
//! directory: grid, frontier, run.json, pictures), `design` (one design
//! solved, verified and written in full detail) and `plot` (the pictures
//! of a run directory redrawn). Each resolves its inputs once and hands
//! them down to the batch layer and the pictures.

pub mod design;
pub mod plot;
pub mod run;
