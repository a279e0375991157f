//! Shared by the property tests: a fixed seed, so that `cargo test` (and
//! CI) is reproducible; `QSWEEP_PROPTEST_SEED=<u64>` explores others.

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
