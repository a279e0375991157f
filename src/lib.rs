//! qsweep: limits of performance of feedback controllers, by controller
//! synthesis as linear programs over the Q-(Youla-)parameterization with an
//! FIR Q (the method of the thesis "Controller Synthesis by Linear
//! Programming"; conventions in docs/conventions.md).
//!
//! Layers, each importing only the ones below it: [`core`] holds the
//! numerics and knows nothing of files; [`spec`] reads sweep files into
//! designs; [`records`] owns the file formats and the run directory;
//! [`batch`] expands grids and solves them in parallel (frontier, shards,
//! merge, compare) and [`plot`] draws records as SVG; [`app`] holds the
//! commands; [`error`] maps any command's error to its exit code.

pub mod app;
pub mod batch;
pub mod core;
pub mod error;
pub mod plot;
pub mod records;
pub mod spec;

/// Test support: property tests run with a fixed seed, so that `cargo test`
/// (and CI) is reproducible; `QSWEEP_PROPTEST_SEED=<u64>` explores others.
#[cfg(test)]
pub(crate) mod testing {
    /// A proptest configuration with `cases` cases and a fixed seed.
    pub fn seeded(cases: u32) -> proptest::test_runner::Config {
        let seed = std::env::var("QSWEEP_PROPTEST_SEED")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(20_261_213);
        proptest::test_runner::Config {
            cases,
            rng_seed: proptest::test_runner::RngSeed::Fixed(seed),
            ..proptest::test_runner::Config::default()
        }
    }
}
