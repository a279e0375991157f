//! Sweep files: TOML in, a validated [`DesignSpec`] out. Every error names
//! the file and the key concerned.

use std::path::Path;

use thiserror::Error;
use toml::{Table, Value};

use crate::core::CoreError;
use crate::core::baseline::GainChoice;
use crate::core::bounds::{BoundSpec, FrequencyGrid, Pair, PeakBound};
use crate::core::design::DesignPoint;
use crate::core::lp::SteadyState;
use crate::core::lti::StateSpace;
use crate::core::plant::{ChannelNames, Plant};
use crate::core::qparam::StabilizerKind;
use crate::core::second_stage::{GammaCap, SecondStage};

mod baseline;
mod bounds;
pub mod frontier;
mod plant;
pub mod plot;
mod reader;
pub mod sweep;
pub mod then;

use baseline::read_baselines;
use bounds::{kind_key, read_bound};
pub use plant::PlantKey;
use plant::{read_plant, read_stabilizer};
use reader::parse_set_value;
use reader::{FromValue, Reader, expected, line_col};
pub(crate) use reader::{quote_key, type_name};

/// An input error: the file, the key (a dotted path, empty for syntax
/// errors) and what was expected.
#[derive(Debug, Clone, Error, PartialEq)]
#[error("{file}: {}{message}", key_prefix(.key))]
pub struct SpecError {
    pub file: String,
    pub key: String,
    pub message: String,
}

fn key_prefix(key: &str) -> String {
    if key.is_empty() {
        String::new()
    } else {
        format!("{key}: ")
    }
}

impl SpecError {
    /// The process exit code of an input error: 2.
    pub fn new(file: &str, key: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            file: file.to_string(),
            key: key.into(),
            message: message.into(),
        }
    }
}

/// The longest sweep name: it names the results folder, and file
/// systems refuse names over 255 bytes.
pub const MAX_NAME: usize = 100;

/// Largest horizon, Q order and tail length accepted: the LP holds a dense
/// row per pair, side and sample and a column per tap.
pub const MAX_SAMPLES: usize = 2000;

/// One bound of the file, with its label as written.
#[derive(Debug, Clone, PartialEq)]
pub struct PairSpec {
    pub label: String,
    pub pair: Pair,
    /// The step-response bound ([`BoundSpec::Free`] when the pair has a
    /// peak bound only).
    pub bound: BoundSpec,
    /// `peak` and `peak_band` (docs/conventions.md §10).
    pub peak: Option<PeakBound>,
}

/// The most frequencies (F) and polygon sides (p) accepted: the peak rows
/// are F p per bound.
pub const MAX_FREQUENCIES: usize = 100_000;
pub const MAX_POLYGON_SIDES: usize = 1024;

/// A sweep file's base design.
#[derive(Debug, Clone)]
pub struct DesignSpec {
    /// The file it came from (for error messages).
    pub file: String,
    pub name: String,
    pub plant: Plant,
    /// The `[plant]` table as read (with `--set plant.NAME` values written
    /// in): plant values are read from it ([`DesignSpec::plant_with`]).
    plant_table: Table,
    pub horizon: usize,
    pub q_order: usize,
    pub stabilizer: StabilizerKind,
    /// Resolved for `horizon` and `tail_samples` ([`SteadyState::for_horizon`]).
    pub steady_state: SteadyState,
    /// Last sample of the held tail as written; None means 3N.
    pub tail_samples: Option<usize>,
    /// `design.reduce`: every solved design of a sweep is also reduced
    /// (docs/conventions.md §8; `qsweep design` always reduces).
    pub reduce: bool,
    /// `design.reduce_tolerance` (default 0.05): a reduced controller
    /// meets the criterion at gamma-equivalent <= 1 when gamma <= 1, else
    /// <= (1 + tol) gamma.
    pub reduce_tolerance: f64,
    /// `design.gamma_limit` (default true): every row's gamma_limit (the
    /// m* LP, docs/conventions.md §6) and the limit frontier are computed; false
    /// leaves them empty (their LPs have nu·ny·(m* + 1) + 1 columns, the
    /// cost of a MIMO sweep, docs/conventions.md §11).
    pub gamma_limit: bool,
    /// `design.frequencies` and `design.polygon_sides` (docs/conventions.md §10).
    pub frequency_grid: FrequencyGrid,
    /// `design.then_minimize` (default: `"peak"` on the designs that meet
    /// their bounds, [`then::ThenMinimize::DefaultPeak`]): the second stage's
    /// objective (docs/conventions.md §13).
    pub then_minimize: then::ThenMinimize,
    /// `design.then_gamma` (default `"bounds"`): the second stage's cap.
    pub then_gamma: GammaCap,
    /// `then_gamma` was written (in the file or by `--set`): refused
    /// without a `then_minimize`.
    then_gamma_written: bool,
    /// In canonical channel order: by output (u first), then input (d, n).
    pub bounds: Vec<PairSpec>,
    /// The `[sweep]` table, read into typed axes by
    /// [`DesignSpec::sweep_axes`] (`qsweep run`, `plan`; `design` ignores it).
    sweep: Option<Table>,
    /// The `[frontier]` table, read by [`DesignSpec::frontier_request`].
    frontier: Option<Table>,
    /// `[plot]`: the axes of the run's pictures.
    pub plot: plot::PlotRequest,
    /// `[[baseline]]`: classical controllers evaluated on the same bounds.
    pub baselines: Vec<BaselineSpec>,
}

/// A classical controller to compare the LP design with.
#[derive(Debug, Clone, PartialEq)]
pub struct BaselineSpec {
    pub name: String,
    pub kind: BaselineKind,
}

/// How a baseline controller is given.
#[derive(Debug, Clone, PartialEq)]
pub enum BaselineKind {
    /// `kind = "pid"` (or `"pi"`): kp, ki, kd, integrator by forward Euler.
    Pid { kp: f64, ki: f64, kd: f64 },
    /// `kind = "ss"`: a discrete controller u = C(z) y given as a, b, c, d.
    StateSpace(StateSpace),
    /// `kind = "state_feedback"`: observer-based state feedback (thesis
    /// 3.2.2) with integral action unless `integral = false`; `poles` /
    /// `poles_s` place [L Li] (n + 1 poles with the integrator),
    /// `observer_poles` / `observer_poles_s` place K (n poles); dlqr for a
    /// gain whose poles are not given.
    StateFeedback {
        state: GainChoice,
        observer: GainChoice,
        integral: bool,
    },
}

impl DesignSpec {
    /// Reads and validates a sweep file.
    pub fn from_file(path: &Path) -> Result<Self, SpecError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| SpecError::new(&file, "", format!("cannot read: {e}")))?;
        Self::from_str(&text, &file)
    }

    /// Parses sweep-file text; `file` is used in error messages.
    pub fn from_str(text: &str, file: &str) -> Result<Self, SpecError> {
        let root: Table = text.parse::<Table>().map_err(|e| {
            let msg = e.message().trim().replace('\n', " ");
            let at = e.span().map(|s| line_col(text, s.start));
            match at {
                Some((l, c)) => SpecError::new(
                    file,
                    "",
                    format!("TOML syntax error at line {l}, column {c}: {msg}"),
                ),
                None => SpecError::new(file, "", format!("TOML syntax error: {msg}")),
            }
        })?;
        let mut top = Reader::new(file, "", &root);
        let name = read_name(&mut top)?;
        let plant = read_plant(&mut top.table("plant")?)?;
        let plant_table = root
            .get("plant")
            .and_then(Value::as_table)
            .cloned()
            .expect("read above");
        let mut dr = top.table("design")?;
        let horizon: usize = dr.req("horizon")?;
        if horizon == 0 {
            return Err(dr.err("horizon", "expected a positive number of samples, got 0"));
        }
        let q_order: usize = dr.req("q_order")?;
        let stabilizer = match dr.raw("stabilizer") {
            None => StabilizerKind::Dlqr,
            Some(v) => read_stabilizer(&dr, v)?,
        };
        let mode: String = dr.opt("steady_state")?.unwrap_or_else(|| "held".into());
        let tail_samples: Option<usize> = dr.opt("tail_samples")?;
        let reduce: bool = dr.opt("reduce")?.unwrap_or(false);
        let gamma_limit: bool = dr.opt("gamma_limit")?.unwrap_or(true);
        let reduce_tolerance: f64 = dr
            .opt("reduce_tolerance")?
            .unwrap_or(crate::core::reduction::DEFAULT_TOLERANCE);
        let frequency_grid = FrequencyGrid {
            frequencies: dr
                .opt("frequencies")?
                .unwrap_or(crate::core::bounds::DEFAULT_FREQUENCIES),
            polygon_sides: dr
                .opt("polygon_sides")?
                .unwrap_or(crate::core::bounds::DEFAULT_POLYGON_SIDES),
        };
        let steady_state = SteadyState::parse(&mode, horizon, tail_samples).ok_or_else(|| {
            dr.err(
                "steady_state",
                format!("expected \"horizon\", \"final\" or \"held\", got \"{mode}\""),
            )
        })?;
        let names =
            ChannelNames::rejection(plant.actuators(), plant.measured.len(), &plant.output_names);
        let then_minimize = match dr.raw("then_minimize") {
            None => then::ThenMinimize::DefaultPeak,
            Some(v) => then::read_minimize(v, &names).map_err(|m| dr.err("then_minimize", m))?,
        };
        let then_gamma_raw = dr.raw("then_gamma");
        let then_gamma = match then_gamma_raw {
            None => GammaCap::Bounds,
            Some(v) => then::read_gamma(v).map_err(|m| dr.err("then_gamma", m))?,
        };
        dr.finish()?;
        let bounds = read_bounds(file, &top.table("bounds")?, &names)?;
        let sweep = top.opt_table("sweep")?;
        let frontier = top.opt_table("frontier")?;
        let plot_table = top.opt_table("plot")?;
        let plot = plot::read_plot(file, plot_table.as_ref(), sweep.as_ref())?;
        let baselines = match top.raw("baseline") {
            None => Vec::new(),
            Some(v) => read_baselines(
                file,
                v,
                plant.sample_time,
                (plant.actuators(), plant.measured.len()),
            )?,
        };
        top.finish()?;
        let spec = Self {
            file: file.to_string(),
            name,
            plant,
            plant_table,
            horizon,
            q_order,
            stabilizer,
            steady_state,
            tail_samples,
            reduce,
            reduce_tolerance,
            gamma_limit,
            frequency_grid,
            then_minimize,
            then_gamma,
            then_gamma_written: then_gamma_raw.is_some(),
            bounds,
            sweep,
            frontier,
            plot,
            baselines,
        };
        spec.check_fields()?;
        Ok(spec)
    }

    /// Names of w and z (docs/conventions.md §11): `d`, `n`, `u` (or numbered when
    /// there are several actuators or measurements), then the plant
    /// outputs.
    pub fn channel_names(&self) -> ChannelNames {
        ChannelNames::rejection(
            self.plant.actuators(),
            self.plant.measured.len(),
            &self.plant.output_names,
        )
    }

    /// The plant with plant values written into the `[plant]` table
    /// ([`PlantKey`]: sample time, a named model's parameters), read and
    /// checked as the file's plant is. Errors name the plant key.
    pub fn plant_with(&self, values: &[(&PlantKey, f64)]) -> Result<Plant, SpecError> {
        let mut t = self.plant_table.clone();
        for (k, v) in values {
            k.write(&mut t, *v);
        }
        plant::read_plant_value(&self.file, &t, &self.plant)
    }

    /// Resolves `NAME` of `plant.NAME`.
    pub(crate) fn plant_key(&self, name: &str) -> Result<PlantKey, String> {
        PlantKey::resolve(&self.plant_table, name)
    }

    /// Writes one value into every field `targets` name, as a grid writes
    /// an axis value into its design point (a plant value re-reads the
    /// plant, as the grid's prepared plant of that value does); then the
    /// held tail follows the horizon. Serves `--set` and `design --from`.
    /// An error names the plant key a plant value failed on.
    pub fn apply_targets(&mut self, targets: &[sweep::Target], v: f64) -> Result<(), SpecError> {
        for t in targets {
            match t {
                sweep::Target::Plant { key, scale } => self.set_plant(key, scale * v)?,
                _ => t.apply(v, self),
            }
        }
        self.steady_state = self
            .steady_state
            .for_horizon(self.horizon, self.tail_samples);
        Ok(())
    }

    /// Writes a plant value into the design's plant (`--set plant.NAME`).
    fn set_plant(&mut self, key: &PlantKey, v: f64) -> Result<(), SpecError> {
        self.plant = self.plant_with(&[(key, v)])?;
        key.write(&mut self.plant_table, v);
        Ok(())
    }

    /// The design point the numerics solve.
    pub fn point(&self) -> DesignPoint {
        DesignPoint {
            horizon: self.horizon,
            q_order: self.q_order,
            steady_state: self.steady_state,
            bounds: self
                .bounds
                .iter()
                .map(|b| (b.pair, b.bound.clone()))
                .collect(),
            peaks: self
                .bounds
                .iter()
                .filter_map(|b| Some((b.pair, b.peak?)))
                .collect(),
            frequency_grid: self.frequency_grid,
            then: self.second_stage(),
        }
    }

    /// The second stage the design asks for (docs/conventions.md §13).
    pub fn second_stage(&self) -> Option<SecondStage> {
        let pairs = self
            .then_minimize
            .pairs(self.plant.actuators(), &self.plant.measured);
        (!pairs.is_empty()).then_some(SecondStage {
            pairs,
            cap: self.then_gamma,
            scope: self.then_minimize.scope(),
        })
    }

    /// Checks what can be checked without solving: every bound (errors that
    /// make a value unusable, and, with `allow_invalid_spec` false, a
    /// desired value outside [lower, upper]) and the tail length.
    pub fn validate(&self, allow_invalid_spec: bool) -> Result<(), SpecError> {
        self.check_fields()?;
        for b in &self.bounds {
            let checked = b.bound.validate(self.horizon).and_then(|()| {
                b.bound
                    .validate_settling(self.horizon, self.plant.sample_time)
            });
            if let Err(issue) = checked {
                if issue.invalid_spec && allow_invalid_spec {
                    continue;
                }
                return Err(self.bound_error(b, issue));
            }
        }
        Ok(())
    }

    pub(crate) fn bound_error(
        &self,
        b: &PairSpec,
        issue: crate::core::bounds::BoundIssue,
    ) -> SpecError {
        let key = format!(
            "bounds.{}.{}.{}",
            quote_key(&b.label),
            kind_key(&b.bound),
            issue.field
        );
        SpecError::new(&self.file, key, issue.message)
    }

    fn check_fields(&self) -> Result<(), SpecError> {
        for (key, v) in [
            ("design.horizon", Some(self.horizon)),
            ("design.q_order", Some(self.q_order)),
            ("design.tail_samples", self.tail_samples),
        ] {
            if let Some(v) = v
                && v > MAX_SAMPLES
            {
                return Err(SpecError::new(
                    &self.file,
                    key,
                    format!("expected at most {MAX_SAMPLES} (the LP is dense in it), got {v}"),
                ));
            }
        }
        if self.horizon == 0 {
            return Err(SpecError::new(
                &self.file,
                "design.horizon",
                "expected a positive number of samples, got 0",
            ));
        }
        if self.reduce_tolerance.is_nan() || self.reduce_tolerance < 0.0 {
            return Err(SpecError::new(
                &self.file,
                "design.reduce_tolerance",
                format!(
                    "expected a non-negative number, got {}",
                    self.reduce_tolerance
                ),
            ));
        }
        if let (SteadyState::Held { .. }, Some(t)) = (self.steady_state, self.tail_samples)
            && t <= self.horizon
        {
            return Err(SpecError::new(
                &self.file,
                "design.tail_samples",
                format!(
                    "expected a sample after the horizon {}, got {t}",
                    self.horizon
                ),
            ));
        }
        for b in &self.bounds {
            if let Err(issue) = b.bound.validate(self.horizon)
                && !issue.invalid_spec
            {
                return Err(self.bound_error(b, issue));
            }
            if let Some(Err(issue)) = b.peak.map(|p| p.validate(self.plant.sample_time)) {
                return Err(SpecError::new(
                    &self.file,
                    format!("bounds.{}.{}", quote_key(&b.label), issue.field),
                    issue.message,
                ));
            }
        }
        if self.then_gamma_written && self.second_stage().is_none() {
            return Err(SpecError::new(
                &self.file,
                "design.then_gamma",
                "a cap for the second stage needs design.then_minimize (\"peak\" or \"PAIR.peak\")",
            ));
        }
        let grid = self.frequency_grid;
        for (key, v, lo, hi) in [
            ("design.frequencies", grid.frequencies, 2, MAX_FREQUENCIES),
            (
                "design.polygon_sides",
                grid.polygon_sides,
                3,
                MAX_POLYGON_SIDES,
            ),
        ] {
            if v < lo || v > hi {
                return Err(SpecError::new(
                    &self.file,
                    key,
                    format!("expected an integer from {lo} to {hi}, got {v}"),
                ));
            }
        }
        Ok(())
    }

    /// Applies a `KEY=VALUE` override (`--set`): the design fields
    /// `steady_state`, `stabilizer`, `reduce` and `reduce_tolerance`, or any name a sweep axis may have
    /// without `sets` (`settle_time`, `steady_error`, `actuator_limit`,
    /// `q_order`, `horizon`, `tail_samples`, `PAIR.FIELD`): a one-value axis,
    /// written through the same targets ([`sweep::named_targets`]).
    /// [`DesignSpec::set`] for each `KEY=VALUE`, in order.
    pub fn set_all(&mut self, overrides: &[String]) -> Result<(), SpecError> {
        for kv in overrides {
            let (k, v) = kv.split_once('=').ok_or_else(|| {
                // `--set d->u.upper=6` unquoted: the shell took `>` as a redirect
                let hint = if kv.ends_with('-') {
                    ": quote it, --set 'PAIR.FIELD=VALUE' (unquoted, the shell reads `>` in `->` as a redirect)"
                } else {
                    ""
                };
                SpecError::new(&self.file, format!("--set {kv}"), format!("expected KEY=VALUE{hint}"))
            })?;
            self.set(k.trim(), v.trim())?;
        }
        Ok(())
    }

    /// VALUE is TOML (`19`, `0.5`, `"held"`); a bare word that is not
    /// TOML is taken as a string (`held`).
    pub fn set(&mut self, key: &str, value: &str) -> Result<(), SpecError> {
        let raw = value;
        let value = &parse_set_value(value);
        let k = format!("--set {key}");
        let file = self.file.clone();
        let err = |m: String| SpecError::new(&file, k.clone(), m);
        match key {
            "steady_state" => {
                let s = value
                    .as_str()
                    .ok_or_else(|| err(expected("a string", value)))?;
                self.steady_state = SteadyState::parse(s, self.horizon, self.tail_samples)
                    .ok_or_else(|| {
                        err(format!(
                            "expected \"horizon\", \"final\" or \"held\", got \"{s}\""
                        ))
                    })?;
            }
            "reduce" => self.reduce = bool::from_value(value).map_err(err)?,
            "then_minimize" => {
                self.then_minimize =
                    then::read_minimize(value, &self.channel_names()).map_err(err)?
            }
            "then_gamma" => {
                self.then_gamma = then::read_gamma(value).map_err(err)?;
                self.then_gamma_written = true;
            }
            "gamma_limit" => self.gamma_limit = bool::from_value(value).map_err(err)?,
            "reduce_tolerance" => self.reduce_tolerance = f64::from_value(value).map_err(err)?,
            "stabilizer" => match value.as_str() {
                Some("dlqr") => self.stabilizer = StabilizerKind::Dlqr,
                Some("none") => self.stabilizer = StabilizerKind::None,
                _ => return Err(err(expected("\"dlqr\" or \"none\"", value))),
            },
            _ => {
                let (targets, _) = sweep::named_targets(self, key).map_err(|m| {
                    err(if m.contains("names no field") {
                        format!(
                            "{m}, or a design field (steady_state, stabilizer, reduce, reduce_tolerance, gamma_limit, then_minimize, then_gamma)"
                        )
                    } else {
                        m
                    })
                })?;
                let integer = targets.iter().any(sweep::Target::is_integer);
                let v = if integer {
                    match value {
                        // digits that TOML could not hold in an integer
                        Value::String(s)
                            if !s.is_empty()
                                && s.trim_start_matches(['-', '+'])
                                    .chars()
                                    .all(|c| c.is_ascii_digit()) =>
                        {
                            return Err(err(format!(
                                "expected a non-negative integer, got {s}, which is too large"
                            )));
                        }
                        _ => usize::from_value(value).map_err(err)? as f64,
                    }
                } else {
                    f64::from_value(value).map_err(err)?
                };
                self.apply_targets(&targets, v)
                    .map_err(|e| err(format!("{}: {}", e.key, e.message)))?;
            }
        }
        // the file passed these checks: what fails now is this override's
        // doing, so the error names it (and the field it wrote)
        self.check_fields().map_err(|e| {
            SpecError::new(
                &self.file,
                format!("--set {key}={raw}"),
                format!("{}: {}", e.key, e.message),
            )
        })
    }
}

/// The sweep's `name`: letters, digits, `-` and `_`, at most
/// `MAX_NAME` characters (it names the results folder).
fn read_name(top: &mut Reader<'_>) -> Result<String, SpecError> {
    let name: String = top.req("name")?;
    if name.is_empty()
        || !name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
    {
        return Err(top.err(
            "name",
            format!("expected letters, digits, `-` or `_`, got \"{name}\""),
        ));
    }
    if name.len() > MAX_NAME {
        return Err(top.err(
            "name",
            format!(
                "expected at most {MAX_NAME} characters (it names the results folder), got {}",
                name.len()
            ),
        ));
    }
    Ok(name)
}

/// The `[bounds]` table: one entry per pair (each at most once), its step
/// bound and its peak bound, sorted by pair.
fn read_bounds(
    file: &str,
    br: &Reader<'_>,
    names: &ChannelNames,
) -> Result<Vec<PairSpec>, SpecError> {
    let mut bounds = Vec::new();
    for (label, v) in br.table.iter() {
        let key = br.path_of(label);
        let pair = Pair::parse(label, names).map_err(|m| SpecError::new(file, key.clone(), m))?;
        if bounds.iter().any(|b: &PairSpec| b.pair == pair) {
            return Err(SpecError::new(file, key, "the pair is bounded twice"));
        }
        let t = v
            .as_table()
            .ok_or_else(|| SpecError::new(file, key.clone(), expected("a table", v)))?;
        let mut pr = Reader::new(file, &key, t);
        let peak: Option<f64> = pr.opt("peak")?;
        let band: Option<Vec<f64>> = pr.opt("peak_band")?;
        let band = match band {
            None => None,
            Some(_) if peak.is_none() => {
                return Err(pr.err("peak_band", "a band needs a `peak` on the pair"));
            }
            Some(b) if b.len() == 2 => Some((b[0], b[1])),
            Some(b) => {
                return Err(pr.err(
                    "peak_band",
                    format!("expected [lo, hi] in rad/s, got {} numbers", b.len()),
                ));
            }
        };
        let stepless = ["action", "reject", "samples"]
            .iter()
            .all(|k| !t.contains_key(*k));
        let bound = if peak.is_some() && stepless {
            BoundSpec::Free
        } else {
            read_bound(&mut pr)?
        };
        pr.finish()?;
        bounds.push(PairSpec {
            label: label.to_string(),
            pair,
            bound,
            peak: peak.map(|peak| PeakBound { peak, band }),
        });
    }
    if bounds.is_empty() {
        return Err(SpecError::new(
            file,
            "bounds",
            "expected at least one bounded pair",
        ));
    }
    bounds.sort_by_key(|b| b.pair);
    Ok(bounds)
}

impl sweep::DesignFields for DesignSpec {
    fn q_order(&mut self) -> &mut usize {
        &mut self.q_order
    }
    fn horizon(&mut self) -> &mut usize {
        &mut self.horizon
    }
    fn tail_samples(&mut self) -> &mut Option<usize> {
        &mut self.tail_samples
    }
    fn bound(&mut self, index: usize) -> &mut BoundSpec {
        &mut self.bounds[index].bound
    }
    fn peak(&mut self, index: usize) -> Option<&mut PeakBound> {
        self.bounds[index].peak.as_mut()
    }
    fn frequency_grid(&mut self) -> &mut FrequencyGrid {
        &mut self.frequency_grid
    }
    fn then_cap(&mut self) -> Option<&mut GammaCap> {
        self.then_gamma_written = true;
        self.second_stage()
            .is_some()
            .then_some(&mut self.then_gamma)
    }
}

/// Maps an error of the numerics met while preparing a spec's plant to the
/// key it concerns.
pub fn core_error(spec: &DesignSpec, e: &CoreError) -> SpecError {
    match e {
        CoreError::NotStabilizable(m) => SpecError::new(&spec.file, "plant", m.clone()),
        CoreError::Spec(m) => SpecError::new(&spec.file, "design.stabilizer", m.clone()),
        CoreError::Dimension(m) | CoreError::Numerical(m) => {
            SpecError::new(&spec.file, "plant", m.clone())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Complex;

    const TANK: &str = r#"
name = "t"
[plant]
time = "discrete"
sample_time = 1.0
num = [0.030, 0.026]
den = [1.0, -1.65, 0.68]
[design]
horizon = 49
q_order = 15
steady_state = "horizon"
[bounds]
"d->u" = { action = { desired = 1.0, upper = 2.0 } }
"n->y" = { reject = { desired = 0.0, limit = 2.0, settle_time = 25.0, steady_error = 0.01 } }
"#;

    #[test]
    fn reads_a_transfer_function_design() {
        let s = DesignSpec::from_str(TANK, "t.toml").unwrap();
        assert_eq!(s.plant.output_names, vec!["y"]);
        assert_eq!(s.horizon, 49);
        assert_eq!(s.bounds.len(), 2);
        assert_eq!(s.bounds[0].label, "d->u");
        assert_eq!(s.steady_state, SteadyState::Horizon);
    }

    fn err_of(text: &str) -> SpecError {
        DesignSpec::from_str(text, "t.toml").unwrap_err()
    }

    #[test]
    fn axis_units_default_to_seconds_for_times_and_are_checked() {
        let text = format!(
            "{TANK}\n[sweep]\nsettle_time = [20, 25]\nq_order = [5, 10]\npump = {{ values = [1.5, 2], sets = [\"d->u.upper\"], unit = \"V\" }}\n[plot]\nx = \"pump\"\n"
        );
        let s = DesignSpec::from_str(&text, "t.toml").unwrap();
        let axes = s.sweep_axes(100).unwrap();
        let unit = |n: &str| axes.iter().find(|a| a.name == n).unwrap().unit.clone();
        assert_eq!(unit("settle_time").as_deref(), Some("s"));
        assert_eq!(unit("q_order"), None);
        assert_eq!(unit("pump").as_deref(), Some("V"));
        assert_eq!(s.plot.x.as_deref(), Some("pump"));
        let bad = text.replace("unit = \"V\"", "unit = 3");
        let e = DesignSpec::from_str(&bad, "t.toml")
            .unwrap()
            .sweep_axes(100)
            .unwrap_err();
        assert_eq!(e.key, "sweep.pump.unit");
        let e = err_of(&text.replace("x = \"pump\"", "x = \"gain\""));
        assert_eq!(e.key, "plot.x");
        assert!(e.message.contains("pump"), "{}", e.message);
    }

    #[test]
    fn errors_name_the_key() {
        let e = err_of(&TANK.replace("q_order = 15", "q_order = 15\nqorder = 3"));
        assert_eq!(e.key, "design.qorder");
        let e = err_of(&TANK.replace("\"d->u\"", "\"d->z\""));
        assert_eq!(e.key, "bounds.\"d->z\"");
        assert!(e.message.contains("unknown output `z`"));
        let e = err_of(&TANK.replace("upper = 2.0", "upper = \"2\""));
        assert_eq!(e.key, "bounds.\"d->u\".action.upper");
        let e = err_of(&TANK.replace("horizon = 49", "horizon = 0"));
        assert_eq!(e.key, "design.horizon");
        let e = err_of(&TANK.replace("sample_time = 1.0", "sample_time = -1.0"));
        assert_eq!(e.key, "plant.sample_time");
        let e = err_of(&TANK.replace("num = [0.030, 0.026]", "num = [1.0, 0.030, 0.026]"));
        assert_eq!(e.key, "plant.num");
        let e = err_of("name = [");
        assert!(
            e.to_string()
                .starts_with("t.toml: TOML syntax error at line 1")
        );
    }

    #[test]
    fn reads_state_feedback_baselines() {
        let text = format!(
            "{TANK}\n[[baseline]]\nname = \"sf\"\nkind = \"state_feedback\"\npoles_s = [[-0.5, 0.2], -0.4]\nobserver_poles = [0.3, 0.2]\n"
        );
        let s = DesignSpec::from_str(&text, "t.toml").unwrap();
        match &s.baselines[0].kind {
            BaselineKind::StateFeedback {
                state: GainChoice::Poles(p),
                observer: GainChoice::Poles(o),
                integral: true,
            } => {
                // z = e^{s h}, h = 1
                assert!((p[0] - Complex::new(-0.5, 0.2).exp()).norm() < 1e-15);
                assert_eq!(p.len(), 3);
                assert_eq!(o, &vec![Complex::new(0.3, 0.0), Complex::new(0.2, 0.0)]);
            }
            k => panic!("{k:?}"),
        }
        let dlqr = format!(
            "{TANK}\n[[baseline]]\nname = \"sf\"\nkind = \"state_feedback\"\nintegral = false\n"
        );
        let s = DesignSpec::from_str(&dlqr, "t.toml").unwrap();
        assert!(matches!(
            s.baselines[0].kind,
            BaselineKind::StateFeedback {
                state: GainChoice::Dlqr,
                observer: GainChoice::Dlqr,
                integral: false
            }
        ));
        let both = format!("{text}poles = [0.5]\n");
        let e = err_of(&both.replace("observer_poles = [0.3, 0.2]\n", ""));
        assert_eq!(e.key, "baseline[0].poles_s");
        let e = err_of(&dlqr.replace("integral = false", "integral = 1"));
        assert_eq!(e.key, "baseline[0].integral");
        let e = err_of(&dlqr.replace("state_feedback", "lqg"));
        assert!(e.message.contains("state_feedback"), "{}", e.message);
    }

    #[test]
    fn overrides() {
        let mut s = DesignSpec::from_str(TANK, "t.toml").unwrap();
        s.set("q_order", "19").unwrap();
        s.set("steady_state", "held").unwrap();
        s.set("settle_time", "30").unwrap();
        s.set("actuator_limit", "3").unwrap();
        s.set("n->y.limit", "1.5").unwrap();
        assert_eq!(s.q_order, 19);
        assert_eq!(s.steady_state, SteadyState::Held { tail_samples: 147 });
        match &s.bounds[1].bound {
            BoundSpec::Reject {
                limit, settling, ..
            } => {
                assert_eq!(*limit, 1.5);
                assert_eq!(settling.unwrap().settle_time, 30.0);
            }
            b => panic!("{b:?}"),
        }
        match &s.bounds[0].bound {
            BoundSpec::Action { upper, lower, .. } => {
                assert_eq!(*upper, Some(3.0));
                assert_eq!(*lower, None);
            }
            b => panic!("{b:?}"),
        }
        assert!(s.set("nonsense", "1").is_err());
        assert!(s.set("q_order", "-1").is_err());
        assert!(s.set("horizon", "0").is_err());
    }

    #[test]
    fn reads_samples_place_and_state_space() {
        let text = r#"
name = "ss"
[plant]
time = "continuous"
sample_time = 0.1
a = [[0.0, 1.0], [-2.0, -0.5]]
b = [0.0, 1.0]
outputs = { pos = [1.0, 0.0], vel = [0.0, 1.0] }
measured = "pos"
feedthrough = { vel = 0.25 }
[design]
horizon = 10
q_order = 4
stabilizer = { place = { state = [[0.5, 0.1]], observer = [0.2, 0.3] } }
steady_state = "final"
[bounds]
"d->vel" = { samples = [ { t = 3, bound = 1.0, desired = 0.0 }, { t = 3, bound = -1.0, desired = 0.0 } ] }
"n->u" = { action = { desired = 0.0, lower = -2.0 } }
"#;
        let s = DesignSpec::from_str(text, "ss.toml").unwrap();
        assert_eq!(s.channel_names().outputs, vec!["u", "pos", "vel"]);
        assert_eq!(s.plant.measured, vec![0]);
        assert_eq!(s.plant.sys.d[(1, 0)], 0.25);
        match &s.stabilizer {
            StabilizerKind::Place { state, observer } => {
                assert_eq!(state.len(), 2);
                assert_eq!(state[1], Complex::new(0.5, -0.1));
                assert_eq!(observer.len(), 2);
            }
            k => panic!("{k:?}"),
        }
        // canonical order: n->u (output 0) before d->vel (output 2)
        assert_eq!(s.bounds[0].label, "n->u");
        assert!(matches!(&s.bounds[1].bound, BoundSpec::Samples(v) if v.len() == 2));
        let e = DesignSpec::from_str(
            &text.replace("t = 3, bound = 1.0", "t = 11, bound = 1.0"),
            "ss.toml",
        )
        .unwrap_err();
        assert_eq!(e.key, "bounds.\"d->vel\".samples.t");
        let e = DesignSpec::from_str(
            &text.replace("feedthrough = { vel", "feedthrough = { pos"),
            "ss.toml",
        )
        .unwrap_err();
        assert_eq!(e.key, "plant.feedthrough.pos");
        let e = DesignSpec::from_str(&text.replace("[[0.5, 0.1]]", "[[0.5, 0.1, 3]]"), "ss.toml")
            .unwrap_err();
        assert_eq!(e.key, "design.stabilizer.place.state");
    }
}
