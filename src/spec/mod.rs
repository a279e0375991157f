//! Sweep files: TOML in, a validated [`DesignSpec`] out. Every error names
//! the file and the key concerned.

use std::collections::HashSet;
use std::path::Path;

use nalgebra::{Complex, DMatrix};

use crate::core::baseline::{GainChoice, poles_to_z};
use thiserror::Error;
use toml::{Table, Value};

use crate::core::CoreError;
use crate::core::bounds::{BoundSpec, Pair, RawBound, Settling};
use crate::core::design::DesignPoint;
use crate::core::lp::SteadyState;
use crate::core::lti::{StateSpace, TransferFunction};
use crate::core::plant::{MassSpringParameters, Plant, TimeDomain};
use crate::core::qparam::StabilizerKind;

pub mod frontier;
pub mod sweep;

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
    pub bound: BoundSpec,
}

/// A sweep file's base design.
#[derive(Debug, Clone)]
pub struct DesignSpec {
    /// The file it came from (for error messages).
    pub file: String,
    pub name: String,
    pub plant: Plant,
    pub horizon: usize,
    pub q_order: usize,
    pub stabilizer: StabilizerKind,
    /// Resolved for `horizon` and `tail_samples` ([`SteadyState::for_horizon`]).
    pub steady_state: SteadyState,
    /// Last sample of the held tail as written; None means 3N.
    pub tail_samples: Option<usize>,
    /// In canonical channel order: by output (u first), then input (d, n).
    pub bounds: Vec<PairSpec>,
    /// The `[sweep]` table, read into typed axes by
    /// [`DesignSpec::sweep_axes`] (`qsweep run`, `plan`; `design` ignores it).
    sweep: Option<Table>,
    /// The `[frontier]` table, read by [`DesignSpec::frontier_request`].
    frontier: Option<Table>,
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
        let plant = read_plant(&mut top.table("plant")?)?;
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
        let steady_state = SteadyState::parse(&mode, horizon, tail_samples).ok_or_else(|| {
            dr.err(
                "steady_state",
                format!("expected \"horizon\", \"final\" or \"held\", got \"{mode}\""),
            )
        })?;
        dr.finish()?;
        let mut z_names = vec!["u".to_string()];
        z_names.extend(plant.output_names.iter().cloned());
        let br = top.table("bounds")?;
        let mut bounds = Vec::new();
        for (label, v) in br.table.iter() {
            let key = br.path_of(label);
            let pair =
                Pair::parse(label, &z_names).map_err(|m| SpecError::new(file, key.clone(), m))?;
            if bounds.iter().any(|b: &PairSpec| b.pair == pair) {
                return Err(SpecError::new(file, key, "the pair is bounded twice"));
            }
            let t = v
                .as_table()
                .ok_or_else(|| SpecError::new(file, key.clone(), expected("a table", v)))?;
            let mut pr = Reader::new(file, &key, t);
            let bound = read_bound(&mut pr)?;
            pr.finish()?;
            bounds.push(PairSpec {
                label: label.to_string(),
                pair,
                bound,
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
        let sweep = top.opt_table("sweep")?;
        let frontier = top.opt_table("frontier")?;
        let baselines = match top.raw("baseline") {
            None => Vec::new(),
            Some(v) => read_baselines(file, v, plant.sample_time)?,
        };
        top.finish()?;
        let spec = Self {
            file: file.to_string(),
            name,
            plant,
            horizon,
            q_order,
            stabilizer,
            steady_state,
            tail_samples,
            bounds,
            sweep,
            frontier,
            baselines,
        };
        spec.check_fields()?;
        Ok(spec)
    }

    /// Names of z: "u" then the plant outputs.
    pub fn output_names(&self) -> Vec<String> {
        let mut v = vec!["u".to_string()];
        v.extend(self.plant.output_names.iter().cloned());
        v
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
        }
    }

    /// Checks what can be checked without solving: every bound (errors that
    /// make a value unusable, and, with `allow_invalid_spec` false, a
    /// desired value outside [lower, upper]) and the tail length.
    pub fn validate(&self, allow_invalid_spec: bool) -> Result<(), SpecError> {
        self.check_fields()?;
        for b in &self.bounds {
            if let Err(issue) = b.bound.validate(self.horizon) {
                if issue.invalid_spec && allow_invalid_spec {
                    continue;
                }
                return Err(self.bound_error(b, issue));
            }
        }
        Ok(())
    }

    fn bound_error(&self, b: &PairSpec, issue: crate::core::bounds::BoundIssue) -> SpecError {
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
        }
        Ok(())
    }

    /// Applies a `KEY=VALUE` override (`--set`): the design fields
    /// `steady_state` and `stabilizer`, or any name a sweep axis may have
    /// without `sets` (`settle_time`, `steady_error`, `actuator_limit`,
    /// `q_order`, `horizon`, `tail_samples`, `PAIR.FIELD`): a one-value axis,
    /// written through the same targets ([`sweep::named_targets`]).
    pub fn set(&mut self, key: &str, value: &Value) -> Result<(), SpecError> {
        let k = format!("--set {key}");
        let err = |m: String| SpecError::new(&self.file, k.clone(), m);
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
            "stabilizer" => match value.as_str() {
                Some("dlqr") => self.stabilizer = StabilizerKind::Dlqr,
                Some("none") => self.stabilizer = StabilizerKind::None,
                _ => return Err(err(expected("\"dlqr\" or \"none\"", value))),
            },
            _ => {
                let (targets, _) = sweep::named_targets(self, key).map_err(err)?;
                let integer = targets
                    .iter()
                    .any(|t| !matches!(t, sweep::Target::Bound { .. }));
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
                for t in &targets {
                    t.apply(v, self);
                }
                self.steady_state = self
                    .steady_state
                    .for_horizon(self.horizon, self.tail_samples);
            }
        }
        self.check_fields()
    }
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
}

fn kind_key(b: &BoundSpec) -> &'static str {
    match b {
        BoundSpec::Action { .. } => "action",
        BoundSpec::Reject { .. } => "reject",
        BoundSpec::Samples(_) => "samples",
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

fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
    (line, col)
}

/// A TOML key as written in a dotted path: bare when it can be, quoted
/// otherwise.
pub(crate) fn quote_key(k: &str) -> String {
    if !k.is_empty()
        && k.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    {
        k.to_string()
    } else {
        format!("\"{k}\"")
    }
}

/// "a string", "an integer", ... for error messages.
pub(crate) fn type_name(v: &Value) -> &'static str {
    match v {
        Value::String(_) => "a string",
        Value::Integer(_) => "an integer",
        Value::Float(_) => "a float",
        Value::Boolean(_) => "a boolean",
        Value::Datetime(_) => "a datetime",
        Value::Array(_) => "an array",
        Value::Table(_) => "a table",
    }
}

fn expected(what: &str, got: &Value) -> String {
    format!("expected {what}, got {}", type_name(got))
}

fn value_f64(v: &Value) -> Option<f64> {
    match v {
        Value::Float(f) => Some(*f),
        Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

fn value_usize(v: &Value) -> Option<usize> {
    match v {
        Value::Integer(i) if *i >= 0 => Some(*i as usize),
        _ => None,
    }
}

/// Conversion of a TOML value, with a description of what was expected.
trait FromValue: Sized {
    fn from_value(v: &Value) -> Result<Self, String>;
}

impl FromValue for f64 {
    fn from_value(v: &Value) -> Result<Self, String> {
        match value_f64(v) {
            Some(f) if f.is_finite() => Ok(f),
            Some(f) => Err(format!("expected a finite number, got {f}")),
            None => Err(expected("a number", v)),
        }
    }
}

impl FromValue for usize {
    fn from_value(v: &Value) -> Result<Self, String> {
        value_usize(v).ok_or_else(|| match v {
            Value::Integer(i) => format!("expected a non-negative integer, got {i}"),
            _ => expected("a non-negative integer", v),
        })
    }
}

impl FromValue for bool {
    fn from_value(v: &Value) -> Result<Self, String> {
        v.as_bool().ok_or_else(|| expected("true or false", v))
    }
}

impl FromValue for String {
    fn from_value(v: &Value) -> Result<Self, String> {
        v.as_str()
            .map(str::to_string)
            .ok_or_else(|| expected("a string", v))
    }
}

impl FromValue for Vec<f64> {
    fn from_value(v: &Value) -> Result<Self, String> {
        let a = v
            .as_array()
            .ok_or_else(|| expected("an array of numbers", v))?;
        a.iter()
            .enumerate()
            .map(|(i, x)| f64::from_value(x).map_err(|m| format!("entry {i}: {m}")))
            .collect()
    }
}

impl FromValue for Vec<Vec<f64>> {
    fn from_value(v: &Value) -> Result<Self, String> {
        let a = v
            .as_array()
            .ok_or_else(|| expected("an array of rows (arrays of numbers)", v))?;
        a.iter()
            .enumerate()
            .map(|(i, x)| Vec::<f64>::from_value(x).map_err(|m| format!("row {i}: {m}")))
            .collect()
    }
}

/// Reads a table's keys, remembering which were used, so that unknown keys
/// are reported by [`Reader::finish`].
struct Reader<'a> {
    file: &'a str,
    path: String,
    table: &'a Table,
    used: HashSet<String>,
}

impl<'a> Reader<'a> {
    fn new(file: &'a str, path: &str, table: &'a Table) -> Self {
        Self {
            file,
            path: path.to_string(),
            table,
            used: HashSet::new(),
        }
    }

    fn path_of(&self, key: &str) -> String {
        if self.path.is_empty() {
            quote_key(key)
        } else {
            format!("{}.{}", self.path, quote_key(key))
        }
    }

    fn err(&self, key: &str, msg: impl Into<String>) -> SpecError {
        SpecError::new(self.file, self.path_of(key), msg)
    }

    fn raw(&mut self, key: &str) -> Option<&'a Value> {
        self.used.insert(key.to_string());
        self.table.get(key)
    }

    fn opt<T: FromValue>(&mut self, key: &str) -> Result<Option<T>, SpecError> {
        match self.raw(key) {
            None => Ok(None),
            Some(v) => T::from_value(v).map(Some).map_err(|m| self.err(key, m)),
        }
    }

    fn req<T: FromValue>(&mut self, key: &str) -> Result<T, SpecError> {
        self.opt(key)?
            .ok_or_else(|| self.err(key, "missing (required)"))
    }

    fn opt_table(&mut self, key: &str) -> Result<Option<Table>, SpecError> {
        match self.raw(key) {
            None => Ok(None),
            Some(Value::Table(t)) => Ok(Some(t.clone())),
            Some(v) => Err(self.err(key, expected("a table", v))),
        }
    }

    fn table(&mut self, key: &str) -> Result<Reader<'a>, SpecError> {
        match self.raw(key) {
            None => Err(self.err(key, "missing (required table)")),
            Some(Value::Table(t)) => Ok(Reader::new(self.file, &self.path_of(key), t)),
            Some(v) => Err(self.err(key, expected("a table", v))),
        }
    }

    fn finish(&self) -> Result<(), SpecError> {
        for k in self.table.keys() {
            if !self.used.contains(k.as_str()) {
                let known: Vec<&String> = {
                    let mut v: Vec<&String> = self.used.iter().collect();
                    v.sort();
                    v
                };
                let known: Vec<&str> = known.iter().map(|s| s.as_str()).collect();
                return Err(self.err(
                    k,
                    format!("unknown key (expected one of: {})", known.join(", ")),
                ));
            }
        }
        Ok(())
    }
}

fn read_plant(r: &mut Reader) -> Result<Plant, SpecError> {
    let has = |k: &str| r.table.contains_key(k);
    let forms = [has("model"), has("a"), has("num")];
    if forms.iter().filter(|f| **f).count() != 1 {
        return Err(SpecError::new(
            r.file,
            r.path.clone(),
            "expected exactly one of `model` (named model), `a` (state space) or `num` (transfer function)",
        ));
    }
    let sample_time: f64 = r.req("sample_time")?;
    if sample_time <= 0.0 {
        return Err(r.err(
            "sample_time",
            format!("expected a positive sample time in seconds, got {sample_time}"),
        ));
    }
    let plant = if has("model") {
        let model: String = r.req("model")?;
        if model != "mass_spring" {
            return Err(r.err(
                "model",
                format!("unknown model \"{model}\" (known: mass_spring)"),
            ));
        }
        let mut pr = r.table("parameters")?;
        let mut get = |k: &str| -> Result<f64, SpecError> {
            let v: f64 = pr.req(k)?;
            if v <= 0.0 {
                return Err(pr.err(k, format!("expected a positive value, got {v}")));
            }
            Ok(v)
        };
        let p = MassSpringParameters {
            m1: get("m1")?,
            m2: get("m2")?,
            d1: get("d1")?,
            d2: get("d2")?,
            k: get("k")?,
            km: get("km")?,
            ky1: get("ky1")?,
            ky2: get("ky2")?,
        };
        pr.finish()?;
        Plant::mass_spring(&p, sample_time).map_err(|e| r.err("model", e.to_string()))?
    } else {
        let time: String = r.req("time")?;
        let domain = match time.as_str() {
            "continuous" => TimeDomain::Continuous,
            "discrete" => TimeDomain::Discrete,
            _ => {
                return Err(r.err(
                    "time",
                    format!("expected \"continuous\" or \"discrete\", got \"{time}\""),
                ));
            }
        };
        if has("a") {
            read_state_space(r, domain, sample_time)?
        } else {
            let num: Vec<f64> = r.req("num")?;
            if num.iter().all(|c| *c == 0.0) {
                return Err(r.err(
                    "num",
                    "expected at least one nonzero coefficient: a zero numerator is no plant (the input does not reach the output)",
                ));
            }
            let den: Vec<f64> = r.req("den")?;
            let output: String = r.opt("output")?.unwrap_or_else(|| "y".into());
            check_output_name(r, "output", &output)?;
            let tf = TransferFunction { num, den };
            let sys = tf
                .to_state_space()
                .map_err(|e| r.err("den", e.to_string()))?;
            if sys.d[(0, 0)] != 0.0 {
                return Err(r.err(
                    "num",
                    "the measured path must be strictly proper: the numerator degree must be below the denominator degree",
                ));
            }
            Plant::from_transfer_function(&tf, domain, sample_time, output)
                .map_err(|e| r.err("num", e.to_string()))?
        }
    };
    r.finish()?;
    Ok(plant)
}

fn check_output_name(r: &Reader, key: &str, name: &str) -> Result<(), SpecError> {
    if name.is_empty()
        || name == "u"
        || name == "d"
        || name == "n"
        || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
    {
        return Err(r.err(
            key,
            format!("output name \"{name}\" must be letters, digits or `_`, and not u, d or n"),
        ));
    }
    Ok(())
}

fn read_state_space(r: &mut Reader, domain: TimeDomain, h: f64) -> Result<Plant, SpecError> {
    let a: Vec<Vec<f64>> = r.req("a")?;
    let n = a.len();
    if n == 0 {
        return Err(r.err("a", "expected a non-empty square matrix"));
    }
    for (i, row) in a.iter().enumerate() {
        if row.len() != n {
            return Err(r.err(
                "a",
                format!(
                    "expected a square matrix: row {i} has {} entries, not {n}",
                    row.len()
                ),
            ));
        }
    }
    let b: Vec<f64> = r.req("b")?;
    if b.len() != n {
        return Err(r.err(
            "b",
            format!(
                "expected {n} entries (the order of plant.a), got {}",
                b.len()
            ),
        ));
    }
    let outputs = match r.raw("outputs") {
        None => {
            return Err(r.err(
                "outputs",
                "missing (required): a table of output name = C row",
            ));
        }
        Some(Value::Table(t)) => t,
        Some(v) => return Err(r.err("outputs", expected("a table of output name = C row", v))),
    };
    if outputs.is_empty() {
        return Err(r.err("outputs", "expected at least one output"));
    }
    let outputs_path = r.path_of("outputs");
    let mut names = Vec::new();
    let mut c = DMatrix::zeros(outputs.len(), n);
    for (i, (name, v)) in outputs.iter().enumerate() {
        let key = format!("{outputs_path}.{}", quote_key(name));
        check_output_name(r, "outputs", name)?;
        let row = Vec::<f64>::from_value(v).map_err(|m| SpecError::new(r.file, key.clone(), m))?;
        if row.len() != n {
            return Err(SpecError::new(
                r.file,
                key,
                format!(
                    "expected {n} entries (the order of plant.a), got {}",
                    row.len()
                ),
            ));
        }
        for (j, x) in row.iter().enumerate() {
            c[(i, j)] = *x;
        }
        names.push(name.clone());
    }
    let measured: String = match r.opt::<String>("measured")? {
        Some(m) => m,
        None if names.len() == 1 => names[0].clone(),
        None => {
            return Err(r.err(
                "measured",
                format!(
                    "missing: name the measured output (one of {})",
                    names.join(", ")
                ),
            ));
        }
    };
    let mi = names.iter().position(|x| *x == measured).ok_or_else(|| {
        r.err(
            "measured",
            format!(
                "unknown output \"{measured}\" (expected one of {})",
                names.join(", ")
            ),
        )
    })?;
    let mut d = DMatrix::zeros(names.len(), 1);
    if let Some(v) = r.raw("feedthrough") {
        let key = r.path_of("feedthrough");
        let t = v.as_table().ok_or_else(|| {
            SpecError::new(
                r.file,
                key.clone(),
                expected("a table of output name = D", v),
            )
        })?;
        for (name, x) in t {
            let k = format!("{key}.{}", quote_key(name));
            let i = names.iter().position(|o| o == name).ok_or_else(|| {
                SpecError::new(r.file, k.clone(), format!("unknown output \"{name}\""))
            })?;
            let val = f64::from_value(x).map_err(|m| SpecError::new(r.file, k.clone(), m))?;
            if i == mi && val != 0.0 {
                return Err(SpecError::new(
                    r.file,
                    k,
                    format!("the measured path must be strictly proper (D = 0), got {val}"),
                ));
            }
            d[(i, 0)] = val;
        }
    }
    let am = DMatrix::from_fn(n, n, |i, j| a[i][j]);
    let bm = DMatrix::from_column_slice(n, 1, &b);
    let sys = StateSpace::new(am, bm, c, d).map_err(|e| r.err("a", e.to_string()))?;
    Plant::from_state_space(sys, domain, h, names, mi).map_err(|e| r.err("a", e.to_string()))
}

fn read_poles(r: &Reader, key: &str, v: &Value) -> Result<Vec<Complex<f64>>, SpecError> {
    let a = v.as_array().ok_or_else(|| {
        r.err(
            key,
            expected(
                "an array of poles (numbers, or [re, im] for a pair re ± im·i)",
                v,
            ),
        )
    })?;
    let mut out = Vec::new();
    for (i, p) in a.iter().enumerate() {
        if let Some(x) = value_f64(p) {
            out.push(Complex::new(x, 0.0));
        } else {
            let pair = Vec::<f64>::from_value(p)
                .ok()
                .filter(|v| v.len() == 2)
                .ok_or_else(|| r.err(key, format!("entry {i}: expected a number or [re, im]")))?;
            out.push(Complex::new(pair[0], pair[1]));
            out.push(Complex::new(pair[0], -pair[1]));
        }
    }
    Ok(out)
}

/// A gain of a state-feedback baseline: `<key>` (z-plane poles) or
/// `<key>_s` (continuous-time poles, mapped by z = e^{s h}); dlqr when
/// neither is given.
fn read_gain_choice(r: &mut Reader, key: &str, h: f64) -> Result<GainChoice, SpecError> {
    let key_s = format!("{key}_s");
    match (r.raw(key), r.raw(&key_s)) {
        (Some(_), Some(_)) => Err(r.err(
            &key_s,
            format!("give either {key} (z-plane) or {key_s} (s-plane), not both"),
        )),
        (Some(v), None) => Ok(GainChoice::Poles(read_poles(r, key, v)?)),
        (None, Some(v)) => Ok(GainChoice::Poles(poles_to_z(&read_poles(r, &key_s, v)?, h))),
        (None, None) => Ok(GainChoice::Dlqr),
    }
}

fn read_baselines(file: &str, v: &Value, h: f64) -> Result<Vec<BaselineSpec>, SpecError> {
    let arr = v
        .as_array()
        .ok_or_else(|| SpecError::new(file, "baseline", "expected [[baseline]] tables"))?;
    let mut out = Vec::new();
    for (i, e) in arr.iter().enumerate() {
        let path = format!("baseline[{i}]");
        let t = e
            .as_table()
            .ok_or_else(|| SpecError::new(file, path.clone(), expected("a table", e)))?;
        let mut r = Reader::new(file, &path, t);
        let name: String = r.req("name")?;
        let kind: String = r.req("kind")?;
        let kind = match kind.as_str() {
            "pi" | "pid" => BaselineKind::Pid {
                kp: r.req("kp")?,
                ki: r.opt("ki")?.unwrap_or(0.0),
                kd: r.opt("kd")?.unwrap_or(0.0),
            },
            "state_feedback" => BaselineKind::StateFeedback {
                state: read_gain_choice(&mut r, "poles", h)?,
                observer: read_gain_choice(&mut r, "observer_poles", h)?,
                integral: r.opt("integral")?.unwrap_or(true),
            },
            "ss" => {
                let a: Vec<Vec<f64>> = r.req("a")?;
                let n = a.len();
                if a.iter().any(|row| row.len() != n) {
                    return Err(r.err("a", "expected a square matrix"));
                }
                let b: Vec<f64> = r.req("b")?;
                let c: Vec<f64> = r.req("c")?;
                let d: f64 = r.req("d")?;
                if b.len() != n || c.len() != n {
                    return Err(r.err(
                        "b",
                        format!("expected b and c of {n} entries (the order of a)"),
                    ));
                }
                StateSpace::new(
                    DMatrix::from_fn(n, n, |i, j| a[i][j]),
                    DMatrix::from_column_slice(n, 1, &b),
                    DMatrix::from_row_slice(1, n, &c),
                    DMatrix::from_element(1, 1, d),
                )
                .map(BaselineKind::StateSpace)
                .map_err(|e| r.err("a", e.to_string()))?
            }
            k => {
                return Err(r.err(
                    "kind",
                    format!("expected \"pi\", \"pid\", \"state_feedback\" or \"ss\", got \"{k}\""),
                ));
            }
        };
        r.finish()?;
        out.push(BaselineSpec { name, kind });
    }
    Ok(out)
}

fn read_stabilizer(r: &Reader, v: &Value) -> Result<StabilizerKind, SpecError> {
    match v {
        Value::String(s) if s == "dlqr" => Ok(StabilizerKind::Dlqr),
        Value::String(s) if s == "none" => Ok(StabilizerKind::None),
        Value::Table(t) => {
            let mut pr = Reader::new(r.file, &r.path_of("stabilizer"), t);
            let place = pr.table("place")?;
            let state = place
                .table
                .get("state")
                .ok_or_else(|| place.err("state", "missing: the poles of A - Bu L"))?;
            let observer = place
                .table
                .get("observer")
                .ok_or_else(|| place.err("observer", "missing: the poles of A - K Cy"))?;
            let kind = StabilizerKind::Place {
                state: read_poles(&place, "state", state)?,
                observer: read_poles(&place, "observer", observer)?,
            };
            for k in place.table.keys() {
                if k != "state" && k != "observer" {
                    return Err(place.err(k, "unknown key (expected one of: state, observer)"));
                }
            }
            pr.finish()?;
            Ok(kind)
        }
        _ => Err(r.err(
            "stabilizer",
            "expected \"dlqr\", \"none\" or { place = { state = [...], observer = [...] } }",
        )),
    }
}

fn read_bound(r: &mut Reader) -> Result<BoundSpec, SpecError> {
    let kinds: Vec<&str> = ["action", "reject", "samples"]
        .into_iter()
        .filter(|k| r.table.contains_key(*k))
        .collect();
    if kinds.len() != 1 {
        return Err(SpecError::new(
            r.file,
            r.path.clone(),
            "expected exactly one of `action`, `reject` or `samples`",
        ));
    }
    match kinds[0] {
        "action" => {
            let mut a = r.table("action")?;
            let b = BoundSpec::Action {
                desired: a.req("desired")?,
                upper: a.opt("upper")?,
                lower: a.opt("lower")?,
            };
            a.finish()?;
            Ok(b)
        }
        "reject" => {
            let mut a = r.table("reject")?;
            let desired = a.req("desired")?;
            let limit = a.req("limit")?;
            let st: Option<f64> = a.opt("settle_time")?;
            let se: Option<f64> = a.opt("steady_error")?;
            let settling = match (st, se) {
                (Some(settle_time), Some(steady_error)) => Some(Settling {
                    settle_time,
                    steady_error,
                }),
                (None, None) => None,
                (Some(_), None) => {
                    return Err(a.err("steady_error", "missing: settle_time needs steady_error"));
                }
                (None, Some(_)) => {
                    return Err(a.err("settle_time", "missing: steady_error needs settle_time"));
                }
            };
            a.finish()?;
            Ok(BoundSpec::Reject {
                desired,
                limit,
                settling,
            })
        }
        _ => {
            let key = r.path_of("samples");
            let v = r.raw("samples").expect("checked above");
            let list = v.as_array().ok_or_else(|| {
                SpecError::new(
                    r.file,
                    key.clone(),
                    expected("an array of { t, bound, desired }", v),
                )
            })?;
            let mut out = Vec::new();
            for (i, e) in list.iter().enumerate() {
                let ek = format!("{key}[{i}]");
                let t = e.as_table().ok_or_else(|| {
                    SpecError::new(
                        r.file,
                        ek.clone(),
                        expected("a table { t, bound, desired }", e),
                    )
                })?;
                let mut er = Reader::new(r.file, &ek, t);
                out.push(RawBound {
                    t: er.req("t")?,
                    bound: er.req("bound")?,
                    desired: er.req("desired")?,
                });
                er.finish()?;
            }
            Ok(BoundSpec::Samples(out))
        }
    }
}

/// Parses the VALUE of `--set KEY=VALUE` as a TOML value; a bare word
/// that is not valid TOML is taken as a string.
pub fn parse_set_value(text: &str) -> Value {
    let doc = format!("v = {text}");
    match doc.parse::<Table>() {
        Ok(mut t) => t.remove("v").unwrap_or(Value::String(text.to_string())),
        Err(_) => Value::String(text.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
        s.set("q_order", &parse_set_value("19")).unwrap();
        s.set("steady_state", &parse_set_value("held")).unwrap();
        s.set("settle_time", &parse_set_value("30")).unwrap();
        s.set("actuator_limit", &parse_set_value("3")).unwrap();
        s.set("n->y.limit", &parse_set_value("1.5")).unwrap();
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
        assert!(s.set("nonsense", &parse_set_value("1")).is_err());
        assert!(s.set("q_order", &parse_set_value("-1")).is_err());
        assert!(s.set("horizon", &parse_set_value("0")).is_err());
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
        assert_eq!(s.output_names(), vec!["u", "pos", "vel"]);
        assert_eq!(s.plant.measured, 0);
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
