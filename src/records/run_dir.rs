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

/// Rows of a stopped grid run finished out of design-id order (after a
/// design the stop skipped): `--resume` writes them in their place
/// instead of solving them again ([`pending_rows_path`]).
pub const PENDING_CSV: &str = ".designs.csv.pending";

/// The pending rows' file beside a designs table (`designs.csv` or a
/// shard's part): `.NAME.pending`.
pub fn pending_rows_path(csv_path: &std::path::Path) -> std::path::PathBuf {
    let name = csv_path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    csv_path.with_file_name(format!(".{name}.pending"))
}

/// The frontier rows a stopped frontier finished (in waves of its
/// bisection order): `--resume` keeps them instead of searching again.
pub const FRONTIER_PENDING: &str = ".frontier.csv.pending";

/// The files a run writes into its directory (a shard writes its part
/// files instead): what `--force` clears, and nothing else.
pub const RUN_OUTPUTS: [&str; 8] = [
    DESIGNS_CSV,
    PENDING_CSV,
    FRONTIER_PENDING,
    RUN_JSON,
    FRONTIER_CSV,
    FRONTIER_SVG,
    GAMMA_SVG,
    THEN_PEAK_SVG,
];
/// The files of a design's directory (`qsweep design --out DIR`).
pub mod design {
    /// The design's record.
    pub const SUMMARY_JSON: &str = "summary.json";
    /// The recovered controller.
    pub const CONTROLLER_JSON: &str = "controller.json";
    /// The discrete plant the design used.
    pub const PLANT_JSON: &str = "plant.json";
    /// The reduced controller.
    pub const CONTROLLER_REDUCED_JSON: &str = "controller_reduced.json";
    /// The step responses, LP-predicted and simulated.
    pub const RESPONSES_CSV: &str = "responses.csv";
    /// Their picture.
    pub const RESPONSES_SVG: &str = "responses.svg";
    /// The magnitudes of the loop's transfer functions.
    pub const FREQUENCY_CSV: &str = "frequency.csv";
    /// The reduced controller's responses.
    pub const REDUCED_RESPONSES_CSV: &str = "reduced/responses.csv";
    /// One folder per baseline controller, each with responses.csv and
    /// responses.svg.
    pub const BASELINES: &str = "baselines";
    /// The outputs a design without a controller does not write, removed
    /// when an earlier design left them.
    pub const CONTROLLER_OUTPUTS: [&str; 7] = [
        CONTROLLER_JSON,
        PLANT_JSON,
        CONTROLLER_REDUCED_JSON,
        FREQUENCY_CSV,
        RESPONSES_CSV,
        RESPONSES_SVG,
        REDUCED_RESPONSES_CSV,
    ];
}
