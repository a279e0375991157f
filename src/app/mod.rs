//! The commands: `run` (the pipeline from a checked request to a run
//! directory: grid, frontier, run.json, pictures), `design` (one design
//! solved, verified and written in full detail), `plot` (the pictures
//! of a run directory redrawn) and `summary` (a run on one screen). Each resolves its inputs once and hands
//! them down to the batch layer and the pictures.

pub mod design;
pub mod plot;
pub mod run;
pub mod summary;
