//! qsweep: limits of performance of feedback controllers, by controller
//! synthesis as linear programs over the Q-(Youla-)parameterization with an
//! FIR Q (the method of the thesis "Controller Synthesis by Linear
//! Programming"; conventions in docs/conventions.md).
//!
//! Layers: [`core`] holds the numerics and knows nothing of files;
//! [`spec`] reads sweep files; [`report`] writes the outputs of a design;
//! [`plot`] draws them as SVG;
//! [`batch`] expands grids and runs them in parallel.

pub mod batch;
pub mod core;
pub mod error;
pub mod files;
pub mod format;
pub mod plot;
pub mod report;
pub mod run_dir;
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
