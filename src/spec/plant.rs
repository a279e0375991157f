//! `[plant]` and `design.stabilizer`: a transfer function, a state space
//! (continuous ones by zero-order hold) or a named model, and the
//! stabilizer choice.

use nalgebra::{Complex, DMatrix};
use toml::Value;

use super::SpecError;
use super::reader::{FromValue, Reader, expected, quote_key, value_f64};
use crate::core::lti::{StateSpace, TransferFunction};
use crate::core::plant::{MassSpringParameters, Plant, QuadrupleTankParameters, TimeDomain};
use crate::core::qparam::StabilizerKind;

pub(crate) fn read_plant(r: &mut Reader) -> Result<Plant, SpecError> {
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
        match model.as_str() {
            "mass_spring" => read_mass_spring(r, sample_time)?,
            "quadruple_tank" => read_quadruple_tank(r, sample_time)?,
            _ => {
                return Err(r.err(
                    "model",
                    format!("unknown model \"{model}\" (known: mass_spring, quadruple_tank)"),
                ));
            }
        }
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

/// A named model's optional `parameters` table (`empty` when absent).
fn parameters<'a, 'b: 'a>(
    r: &mut Reader<'b>,
    empty: &'a toml::Table,
) -> Result<Reader<'a>, SpecError> {
    match r.raw("parameters") {
        None => Ok(Reader::new(r.file, &r.path_of("parameters"), empty)),
        Some(Value::Table(t)) => Ok(Reader::new(r.file, &r.path_of("parameters"), t)),
        Some(v) => Err(r.err("parameters", expected("a table", v))),
    }
}

/// `model = "mass_spring"` (the thesis section 3.2): `parameters` optional,
/// each key defaulting to the thesis value ([`MassSpringParameters::thesis`]).
fn read_mass_spring(r: &mut Reader, sample_time: f64) -> Result<Plant, SpecError> {
    let mut p = MassSpringParameters::thesis();
    let empty = toml::Table::new();
    let mut pr = parameters(r, &empty)?;
    for (k, slot) in [
        ("m1", &mut p.m1),
        ("m2", &mut p.m2),
        ("d1", &mut p.d1),
        ("d2", &mut p.d2),
        ("k", &mut p.k),
        ("km", &mut p.km),
        ("ky1", &mut p.ky1),
        ("ky2", &mut p.ky2),
    ] {
        if let Some(v) = pr.opt::<f64>(k)? {
            if !(v > 0.0 && v.is_finite()) {
                return Err(pr.err(k, format!("expected a positive value, got {v}")));
            }
            *slot = v;
        }
    }
    pr.finish()?;
    Plant::mass_spring(&p, sample_time).map_err(|e| r.err("model", e.to_string()))
}

/// `model = "quadruple_tank"` (docs/conventions.md §11): `parameters` optional, each
/// key defaulting to the paper's P- value; `measured` optional (both
/// levels by default), a name or a list of y1, y2.
fn read_quadruple_tank(r: &mut Reader, sample_time: f64) -> Result<Plant, SpecError> {
    let mut p = QuadrupleTankParameters::minimum_phase();
    let empty = toml::Table::new();
    let mut pr = parameters(r, &empty)?;
    {
        let mut get = |k: &str, slot: &mut f64, unit_interval: bool| -> Result<(), SpecError> {
            if let Some(v) = pr.opt::<f64>(k)? {
                let ok = if unit_interval {
                    (0.0..=1.0).contains(&v)
                } else {
                    v > 0.0 && v.is_finite()
                };
                if !ok {
                    return Err(pr.err(
                        k,
                        if unit_interval {
                            format!("expected a flow split in [0, 1], got {v}")
                        } else {
                            format!("expected a positive value, got {v}")
                        },
                    ));
                }
                *slot = v;
            }
            Ok(())
        };
        for (i, k) in ["A1", "A2", "A3", "A4"].iter().enumerate() {
            get(k, &mut p.area[i], false)?;
        }
        for (i, k) in ["a1", "a2", "a3", "a4"].iter().enumerate() {
            get(k, &mut p.outlet[i], false)?;
        }
        get("kc", &mut p.kc, false)?;
        get("g", &mut p.g, false)?;
        for (i, k) in ["h1", "h2", "h3", "h4"].iter().enumerate() {
            get(k, &mut p.level[i], false)?;
        }
        get("k1", &mut p.pump_gain[0], false)?;
        get("k2", &mut p.pump_gain[1], false)?;
        get("gamma1", &mut p.flow_split[0], true)?;
        get("gamma2", &mut p.flow_split[1], true)?;
    }
    pr.finish()?;
    let mut plant =
        Plant::quadruple_tank(&p, sample_time).map_err(|e| r.err("model", e.to_string()))?;
    if let Some(m) = read_measured(r, &plant.output_names)? {
        plant = Plant::from_state_space(
            plant.sys,
            TimeDomain::Discrete,
            sample_time,
            plant.output_names,
            m,
        )
        .map_err(|e| r.err("measured", e.to_string()))?;
    }
    Ok(plant)
}

/// `measured`: one output name, or a list of distinct output names (the
/// order of the noises n1..n_ny). None when absent.
fn read_measured(r: &mut Reader, names: &[String]) -> Result<Option<Vec<usize>>, SpecError> {
    let list: Vec<String> = match r.raw("measured") {
        None => return Ok(None),
        Some(Value::String(s)) => vec![s.clone()],
        Some(Value::Array(a)) => {
            let mut v = Vec::new();
            for (i, x) in a.iter().enumerate() {
                match x {
                    Value::String(s) => v.push(s.clone()),
                    other => {
                        return Err(r.err(
                            "measured",
                            format!("entry {i}: {}", expected("an output name", other)),
                        ));
                    }
                }
            }
            v
        }
        Some(v) => {
            return Err(r.err(
                "measured",
                expected("an output name or a list of output names", v),
            ));
        }
    };
    if list.is_empty() {
        return Err(r.err("measured", "expected at least one measured output"));
    }
    let mut out = Vec::new();
    for m in &list {
        let i = names.iter().position(|x| x == m).ok_or_else(|| {
            r.err(
                "measured",
                format!(
                    "unknown output \"{m}\" (expected one of {})",
                    names.join(", ")
                ),
            )
        })?;
        if out.contains(&i) {
            return Err(r.err("measured", format!("the output \"{m}\" is listed twice")));
        }
        out.push(i);
    }
    Ok(Some(out))
}

pub(crate) fn check_output_name(r: &Reader, key: &str, name: &str) -> Result<(), SpecError> {
    // u, d, n and u1, d2, n3, ..: the channel names (docs/conventions.md §11)
    let channel =
        name.starts_with(['u', 'd', 'n']) && name[1..].chars().all(|c| c.is_ascii_digit());
    if name.is_empty() || channel || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
        return Err(r.err(
            key,
            format!(
                "output name \"{name}\" must be letters, digits or `_`, and not u, d or n (nor those followed by digits)"
            ),
        ));
    }
    Ok(())
}

pub(crate) fn read_state_space(
    r: &mut Reader,
    domain: TimeDomain,
    h: f64,
) -> Result<Plant, SpecError> {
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
    let b = read_input_matrix(r, n)?;
    let nu = b.ncols();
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
    let measured = match read_measured(r, &names)? {
        Some(m) => m,
        None if names.len() == 1 => vec![0],
        None => {
            return Err(r.err(
                "measured",
                format!(
                    "missing: name the measured output or outputs (of {})",
                    names.join(", ")
                ),
            ));
        }
    };
    let mut d = DMatrix::zeros(names.len(), nu);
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
            // one actuator: a number; several: a list of nu numbers
            let row: Vec<f64> = if nu == 1 {
                vec![f64::from_value(x).map_err(|m| SpecError::new(r.file, k.clone(), m))?]
            } else {
                let row =
                    Vec::<f64>::from_value(x).map_err(|m| SpecError::new(r.file, k.clone(), m))?;
                if row.len() != nu {
                    return Err(SpecError::new(
                        r.file,
                        k,
                        format!(
                            "expected {nu} entries (one per actuator), got {}",
                            row.len()
                        ),
                    ));
                }
                row
            };
            if measured.contains(&i)
                && let Some(val) = row.iter().find(|v| **v != 0.0)
            {
                return Err(SpecError::new(
                    r.file,
                    k,
                    format!("the measured path must be strictly proper (D = 0), got {val}"),
                ));
            }
            for (a, val) in row.iter().enumerate() {
                d[(i, a)] = *val;
            }
        }
    }
    let am = DMatrix::from_fn(n, n, |i, j| a[i][j]);
    let sys = StateSpace::new(am, b, c, d).map_err(|e| r.err("a", e.to_string()))?;
    Plant::from_state_space(sys, domain, h, names, measured).map_err(|e| r.err("a", e.to_string()))
}

/// `b`: a list of n numbers (one actuator), or n rows of nu numbers each
/// (docs/conventions.md §11).
fn read_input_matrix(r: &mut Reader, n: usize) -> Result<DMatrix<f64>, SpecError> {
    let v = r.raw("b").ok_or_else(|| r.err("b", "missing (required)"))?;
    let shape = format!(
        "expected {n} entries (the order of plant.a), or {n} rows of one entry per actuator"
    );
    let arr = v
        .as_array()
        .ok_or_else(|| r.err("b", expected("an array of numbers or of rows", v)))?;
    if arr.iter().all(|x| x.is_array()) && !arr.is_empty() {
        let rows = Vec::<Vec<f64>>::from_value(v).map_err(|m| r.err("b", m))?;
        if rows.len() != n {
            return Err(r.err("b", format!("{shape}, got {} rows", rows.len())));
        }
        let nu = rows[0].len();
        if nu == 0 {
            return Err(r.err("b", format!("{shape}, got empty rows")));
        }
        if let Some((i, row)) = rows.iter().enumerate().find(|(_, row)| row.len() != nu) {
            return Err(r.err(
                "b",
                format!(
                    "expected every row to have {nu} entries (one per actuator): row {i} has {}",
                    row.len()
                ),
            ));
        }
        Ok(DMatrix::from_fn(n, nu, |i, j| rows[i][j]))
    } else {
        let b = Vec::<f64>::from_value(v).map_err(|m| r.err("b", m))?;
        if b.len() != n {
            return Err(r.err("b", format!("{shape}, got {} entries", b.len())));
        }
        Ok(DMatrix::from_column_slice(n, 1, &b))
    }
}

pub(crate) fn read_poles(r: &Reader, key: &str, v: &Value) -> Result<Vec<Complex<f64>>, SpecError> {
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

pub(crate) fn read_stabilizer(r: &Reader, v: &Value) -> Result<StabilizerKind, SpecError> {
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

/// A plant parameter that a sweep axis or `--set` changes (`plant.NAME`):
/// the sample time, or a key of a named model's `parameters` table. Every
/// plant value is read from the `[plant]` table with the value written in
/// (the same reader, so its checks and its errors apply), and keeps the
/// base plant's actuators, outputs and measurements.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum PlantKey {
    /// `plant.sample_time` (h, s): settle times stay in seconds, the
    /// horizon and Q order in samples.
    SampleTime,
    /// `plant.NAME` or `plant.parameters.NAME` of a named model.
    Parameter(String),
}

impl PlantKey {
    /// The key it writes, as a sweep file spells it.
    pub fn key(&self) -> String {
        match self {
            Self::SampleTime => "plant.sample_time".into(),
            Self::Parameter(p) => format!("plant.parameters.{p}"),
        }
    }

    /// Resolves `NAME` of `plant.NAME` (or `plant.parameters.NAME`) against
    /// the `[plant]` table: `sample_time`, or a parameter of a named model
    /// (the model's reader checks the name when the plant is built).
    pub(crate) fn resolve(plant_table: &toml::Table, name: &str) -> Result<Self, String> {
        if name == "sample_time" {
            return Ok(Self::SampleTime);
        }
        let p = name.strip_prefix("parameters.").unwrap_or(name);
        if !plant_table.contains_key("model") {
            return Err(format!(
                "`plant.{name}`: only plant.sample_time can be set on a plant given by `a` or `num` (a named model's `parameters` keys can be set too)"
            ));
        }
        if p.is_empty() || p.contains('.') {
            return Err(format!("`plant.{name}` is not plant.NAME"));
        }
        Ok(Self::Parameter(p.to_string()))
    }

    /// Writes `v` into a copy of the `[plant]` table.
    pub(crate) fn write(&self, table: &mut toml::Table, v: f64) {
        match self {
            Self::SampleTime => {
                table.insert("sample_time".into(), Value::Float(v));
            }
            Self::Parameter(p) => {
                let params = table
                    .entry("parameters")
                    .or_insert_with(|| Value::Table(toml::Table::new()));
                // (a `parameters` that is no table stays: the reader names it)
                if let Value::Table(t) = params {
                    t.insert(p.clone(), Value::Float(v));
                }
            }
        }
    }
}

/// Reads the plant of `table` (a `[plant]` table with values written in by
/// [`PlantKey::write`]), checking that it has the channels of `base`.
pub(crate) fn read_plant_value(
    file: &str,
    table: &toml::Table,
    base: &Plant,
) -> Result<Plant, SpecError> {
    let plant = read_plant(&mut Reader::new(file, "plant", table))?;
    if plant.actuators() != base.actuators()
        || plant.measured != base.measured
        || plant.output_names != base.output_names
    {
        return Err(SpecError::new(
            file,
            "plant",
            "a plant value must keep the actuators, outputs and measured outputs of the plant",
        ));
    }
    Ok(plant)
}
