//! The names of a run directory's files, in one place: every writer and
//! reader of a run (the runner, the frontier, the pipeline, merge, the
//! pictures) names them from here. The lock file is
//! [`crate::records::lock::LOCK_FILE`].

/// Every grid design's row.
pub const DESIGNS_CSV: &str = "designs.csv";
/// The run's manifest.
pub const RUN_JSON: &str = "run.json";
/// The frontier's rows.
pub const FRONTIER_CSV: &str = "frontier.csv";
/// The frontier picture.
pub const FRONTIER_SVG: &str = "frontier.svg";
/// The gamma heat map of the grid.
pub const GAMMA_SVG: &str = "gamma.svg";
/// The second stage's t* heat map.
pub const THEN_PEAK_SVG: &str = "then_peak.svg";

/// The files a run writes into its directory (a shard writes its part
/// files instead): what `--force` clears, and nothing else.
pub const RUN_OUTPUTS: [&str; 6] = [
    DESIGNS_CSV,
    RUN_JSON,
    FRONTIER_CSV,
    FRONTIER_SVG,
    GAMMA_SVG,
    THEN_PEAK_SVG,
];
