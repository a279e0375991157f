//! run.json: what a run directory holds ([`RunManifest`], serde), and
//! the content hash that ties it to its sweep file and designs.csv.

use std::collections::BTreeMap;

use crate::spec::plot::PlotRequest;
use serde::{Deserialize, Serialize};

/// FNV-1a, 64 bits, fed piece by piece: the content hash of sweep files
/// and of designs.csv, as `fnv1a64:<16 hex digits>`.
#[derive(Debug, Clone, Copy)]
pub struct Fnv64(u64);

impl Default for Fnv64 {
    fn default() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv64 {
    pub fn update(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 ^= u64::from(*b);
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
    }

    pub fn hex(&self) -> String {
        format!("fnv1a64:{:016x}", self.0)
    }
}

/// FNV-1a 64 of `bytes` ([`Fnv64`]).
pub fn content_hash(bytes: &[u8]) -> String {
    let mut h = Fnv64::default();
    h.update(bytes);
    h.hex()
}

/// The tool's name and version as run.json's `tool` records it.
pub fn tool_version() -> String {
    format!("qsweep {}", env!("CARGO_PKG_VERSION"))
}

/// One axis in run.json.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AxisRecord {
    pub name: String,
    pub count: usize,
    /// Every value, or the first and last of an axis of over 1000.
    pub values: Vec<f64>,
    pub sets: Vec<String>,
}

/// A shard in run.json.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ShardRecord {
    pub index: u64,
    pub count: u64,
}

/// Thread-seconds per stage of a grid run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StageSeconds {
    pub design_lp: f64,
    pub verification: f64,
    pub gamma_limit: f64,
    /// Controller reduction (`design.reduce`).
    #[serde(default)]
    pub reduction: f64,
    /// The margins (ms, mt, gm, pm) of every solved design.
    #[serde(default)]
    pub margins: f64,
    pub format: f64,
}

/// run.json's figures of the grid (absent in a frontier-only run).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GridManifest {
    pub axes: Vec<AxisRecord>,
    pub grid_designs: u64,
    pub shard: Option<ShardRecord>,
    /// Designs this run (or shard) covers.
    pub designs: u64,
    /// Rows on disk.
    pub finished: u64,
    pub resumed_from: u64,
    pub status_counts: BTreeMap<String, u64>,
    pub feasible: u64,
    pub wall_time_s: f64,
    pub designs_per_second: f64,
    pub threads: usize,
    pub fast_fallbacks: u64,
    pub warm_started: u64,
    pub design_median_us: Option<f64>,
    pub stage_seconds: StageSeconds,
    /// Thread time of the batches' parallel passes over threads x their
    /// wall time (1: no worker waited at a batch's end); absent in a merge.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub parallel_efficiency: Option<f64>,
    /// Content hash ([`Fnv64`]) of the designs.csv (or part file) on disk,
    /// once every row is there.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub designs_hash: Option<String>,
    /// The part files a `qsweep merge` joined.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub merged_from: Option<Vec<String>>,
}

/// run.json's figures of the frontier.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrontierManifest {
    pub minimize: String,
    pub combinations: usize,
    pub verdicts: BTreeMap<String, usize>,
    pub lps: u64,
    pub grid_lps: u64,
    pub lp_ratio: f64,
    pub resolved_grid_lps: u64,
    pub lp_ratio_resolved: f64,
    pub limit_lps: u64,
    /// Of `lps`, the design LPs the grid's rows answered (designs.csv read
    /// back: [`super::grid_rows::GridRows`]); absent in older manifests.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub read_from_grid: Option<u64>,
    pub wall_time_s: f64,
    /// Content hash of frontier.csv.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frontier_hash: Option<String>,
}

/// run.json's and summary.json's label of gamma_limit in a design with
/// peak bounds (docs/conventions.md §10).
pub const GAMMA_LIMIT_UPPER_BOUND: &str = "upper bound of the limit: gamma at m* with peak bounds, which involve every tap, so no finite Q order is exact (docs/conventions.md §10)";

/// The label of gamma_limit for a sweep (None: gamma_limit is the exact
/// limit over every stable Q).
pub fn gamma_limit_label(spec: &crate::spec::DesignSpec) -> Option<String> {
    spec.bounds
        .iter()
        .any(|b| b.peak.is_some())
        .then(|| GAMMA_LIMIT_UPPER_BOUND.to_string())
}

/// run.json (or run.part-K-of-N.json): what a run directory holds, of
/// which sweep, made by which tool and solver, and whether it is complete.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunManifest {
    /// `qsweep <version>`.
    pub tool: String,
    pub sweep_file: String,
    /// Content hash of the sweep file ([`content_hash`]).
    pub sweep_hash: String,
    pub name: String,
    /// The LP solver of every LP of the run (`fast`, `clarabel`).
    #[serde(default)]
    pub solver: Option<String>,
    /// True once every output of the run is on disk (the grid's rows, the
    /// frontier, the pictures).
    #[serde(default)]
    pub complete: bool,
    /// What gamma_limit is, when it is not the exact limit: with peak
    /// bounds, an upper bound of it ([`GAMMA_LIMIT_UPPER_BOUND`]; absent
    /// otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gamma_limit: Option<String>,
    /// The unit of each axis that has one (`unit = "..."`, or `s` for
    /// a time axis): for tables and pictures.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub units: BTreeMap<String, String>,
    /// `[frontier] peak = M`: the M of frontier.csv's `robust_value`
    /// (absent without one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frontier_peak: Option<f64>,
    /// The sweep file's `[plot]` table: the pictures' axes (absent when
    /// it sets none).
    #[serde(default, skip_serializing_if = "PlotRequest::is_empty")]
    pub plot: PlotRequest,
    #[serde(flatten)]
    pub grid: Option<GridManifest>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frontier: Option<FrontierManifest>,
}

impl RunManifest {
    /// The manifest of a run of `spec` (whose file hashes to `sweep_hash`)
    /// by this tool with `solver`: not complete, with no grid or frontier
    /// figures yet. Every run.json starts here.
    pub fn of_sweep(spec: &crate::spec::DesignSpec, sweep_hash: &str, solver: &str) -> Self {
        Self {
            tool: tool_version(),
            sweep_file: spec.file.clone(),
            sweep_hash: sweep_hash.to_string(),
            name: spec.name.clone(),
            solver: Some(solver.to_string()),
            gamma_limit: gamma_limit_label(spec),
            units: spec
                .sweep_axes(u64::MAX)
                .unwrap_or_default()
                .into_iter()
                .filter_map(|a| Some((a.name, a.unit?)))
                .collect(),
            frontier_peak: spec.frontier_request().ok().flatten().and_then(|f| f.peak),
            plot: spec.plot.clone(),
            complete: false,
            grid: None,
            frontier: None,
        }
    }

    /// The manifest as written: pretty JSON with sorted keys and a final
    /// newline.
    pub fn to_bytes(&self) -> Vec<u8> {
        super::format::json_bytes(self)
    }

    /// Reads a manifest; None when missing or not a qsweep run.json.
    pub fn read(path: &std::path::Path) -> Option<Self> {
        let b = std::fs::read(path).ok()?;
        serde_json::from_slice(&b).ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv_reference_values() {
        // FNV-1a 64 test vectors (Fowler/Noll/Vo): "" and "a"
        assert_eq!(content_hash(b""), "fnv1a64:cbf29ce484222325");
        assert_eq!(content_hash(b"a"), "fnv1a64:af63dc4c8601ec8c");
        let mut h = Fnv64::default();
        h.update(b"fo");
        h.update(b"obar");
        assert_eq!(h.hex(), content_hash(b"foobar"));
    }

    #[test]
    fn a_frontier_only_manifest_has_no_grid_fields() {
        let m = RunManifest {
            tool: tool_version(),
            sweep_file: "s.toml".into(),
            sweep_hash: content_hash(b"x"),
            name: "s".into(),
            solver: Some("fast".into()),
            gamma_limit: None,
            units: Default::default(),
            frontier_peak: None,
            plot: Default::default(),
            complete: false,
            grid: None,
            frontier: None,
        };
        let text = String::from_utf8(m.to_bytes()).unwrap();
        assert!(!text.contains("grid_designs"), "{text}");
        let back: RunManifest = serde_json::from_str(&text).unwrap();
        assert_eq!(back, m);
    }
}
