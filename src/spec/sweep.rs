//! The `[sweep]` table as typed values: each axis with its values
//! (expanded and checked before anything large is allocated) and the fields
//! it sets ([`Target`], resolved against the base design's bounds). The
//! same targets serve `--set KEY=VALUE` ([`named_targets`],
//! [`Target::apply`]).

use crate::core::second_stage::GammaCap;
use toml::Value;

use super::{DesignSpec, PlantKey, SpecError, quote_key, type_name};
use crate::core::bounds::{BoundField, BoundSpec, FrequencyGrid, PeakBound};

/// What one axis value is written into.
#[derive(Debug, Clone, PartialEq)]
pub enum Target {
    QOrder,
    Horizon,
    TailSamples,
    /// `design.frequencies` (F of the peak rows).
    Frequencies,
    /// `design.polygon_sides` (p of the peak rows).
    PolygonSides,
    /// `bounds[index].field = scale * value` (the field `peak`: the pair's
    /// peak bound M).
    Bound {
        index: usize,
        field: BoundField,
        scale: f64,
    },
    /// `design.then_gamma` as a ratio r >= 1 (docs/conventions.md §13).
    ThenGamma,
    /// A plant value `plant.NAME = scale * value` ([`PlantKey`]): designs
    /// are grouped by plant value, each group with its own prepared plant
    /// (`batch::grid::Grid::plant_index`); a grid point's fields do not hold
    /// the plant, so [`Target::apply`] leaves them alone.
    Plant {
        key: PlantKey,
        scale: f64,
    },
}

/// One sweep axis.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    pub name: String,
    pub values: Vec<f64>,
    /// q_order, horizon, tail_samples, frequencies, polygon_sides: values
    /// are non-negative integers.
    pub integer: bool,
    pub targets: Vec<Target>,
    /// Human description of the targets, e.g. `d->u.upper, n->u.upper`.
    pub sets: Vec<String>,
    /// The unit of its values, for tables and pictures: `unit = "..."` as
    /// written, else `s` for an axis that sets only times (settle times,
    /// the sample time), else none.
    pub unit: Option<String>,
}

impl Target {
    /// Whether the field holds a non-negative integer.
    pub fn is_integer(&self) -> bool {
        matches!(
            self,
            Self::QOrder
                | Self::Horizon
                | Self::TailSamples
                | Self::Frequencies
                | Self::PolygonSides
        )
    }

    /// Whether two targets write the same field (whatever their scales).
    pub fn same_field(&self, other: &Self) -> bool {
        match (self, other) {
            (
                Self::Bound {
                    index: i, field: f, ..
                },
                Self::Bound {
                    index: j, field: g, ..
                },
            ) => i == j && f == g,
            (Self::Plant { key: a, .. }, Self::Plant { key: b, .. }) => a == b,
            _ => self == other,
        }
    }

    /// Writes `v` into the field this target names (a bound field as
    /// `scale * v`; an integer field as `v`, which the caller has checked
    /// to be a non-negative integer).
    pub fn apply(&self, v: f64, d: &mut impl DesignFields) {
        match self {
            Self::Plant { .. } => {}
            Self::QOrder => *d.q_order() = v as usize,
            Self::Horizon => *d.horizon() = v as usize,
            Self::TailSamples => *d.tail_samples() = Some(v as usize),
            Self::Frequencies => d.frequency_grid().frequencies = v as usize,
            Self::PolygonSides => d.frequency_grid().polygon_sides = v as usize,
            Self::ThenGamma => {
                if let Some(cap) = d.then_cap() {
                    *cap = GammaCap::Ratio(v);
                }
            }
            Self::Bound {
                index,
                field: BoundField::Peak,
                scale,
            } => {
                let pk = d.peak(*index);
                debug_assert!(pk.is_some(), "peak targets are resolved on peak bounds");
                if let Some(pk) = pk {
                    pk.peak = scale * v;
                }
            }
            Self::Bound {
                index,
                field,
                scale,
            } => {
                let set = d.bound(*index).set(*field, scale * v);
                debug_assert!(
                    set,
                    "targets are checked against the bound kind when resolved"
                );
            }
        }
    }
}

/// What a [`Target`] writes into: a sweep file's base design, or one grid
/// point of it.
pub trait DesignFields {
    fn q_order(&mut self) -> &mut usize;
    fn horizon(&mut self) -> &mut usize;
    /// The held tail's last sample as written (None: 3N).
    fn tail_samples(&mut self) -> &mut Option<usize>;
    /// Bound `index`, in the design's canonical pair order.
    fn bound(&mut self, index: usize) -> &mut BoundSpec;
    /// The peak bound on the pair of bound `index`, if it has one.
    fn peak(&mut self, index: usize) -> Option<&mut PeakBound>;
    /// F and p of the peak rows.
    fn frequency_grid(&mut self) -> &mut FrequencyGrid;
    /// The second stage's cap, if the design has a second stage.
    fn then_cap(&mut self) -> Option<&mut GammaCap>;
}

impl DesignSpec {
    /// A base design invalid in a field that no axis sets (nor the horizon)
    /// would give every row the status invalid_spec: refused, with the
    /// message `qsweep design` gives for that bound. A design invalid only
    /// at some grid points stays a row status.
    pub fn check_unswept_bounds(&self, axes: &[Axis]) -> Result<(), SpecError> {
        if axes.iter().any(|a| a.targets.contains(&Target::Horizon)) {
            return Ok(());
        }
        for (index, b) in self.bounds.iter().enumerate() {
            let Err(issue) = b.bound.validate(self.horizon) else {
                continue;
            };
            let field = BoundField::parse(issue.field);
            let swept = axes.iter().flat_map(|a| &a.targets).any(|t| {
                matches!(t, Target::Bound { index: i, field: f, .. }
                    if *i == index && (Some(*f) == field || *f == BoundField::Desired))
            });
            if !swept {
                return Err(self.bound_error(b, issue));
            }
        }
        Ok(())
    }

    /// The `[sweep]` table's axes, in the file's order (the first
    /// outermost), each expanded and checked: values counted before they
    /// are allocated (refused above `max_designs`), finite, distinct,
    /// non-negative integers for integer fields; no field set by two axes.
    /// No table: no axes (a grid of one design).
    pub fn sweep_axes(&self, max_designs: u64) -> Result<Vec<Axis>, SpecError> {
        let Some(table) = &self.sweep else {
            return Ok(Vec::new());
        };
        let mut axes: Vec<Axis> = Vec::new();
        for (name, v) in table {
            let a = read_axis(self, name, v, max_designs)?;
            for b in &axes {
                if a.targets
                    .iter()
                    .any(|t| b.targets.iter().any(|u| t.same_field(u)))
                {
                    return Err(SpecError::new(
                        &self.file,
                        format!("sweep.{}", quote_key(&a.name)),
                        format!("sets a field that axis `{}` sets too", b.name),
                    ));
                }
            }
            axes.push(a);
        }
        Ok(axes)
    }
}

/// Where an axis' errors point: the sweep file and `sweep.NAME`, with a
/// sub-key when there is one (`sweep.NAME.step`).
struct AxisKey<'a> {
    file: &'a str,
    key: String,
}

impl AxisKey<'_> {
    fn err(&self, k: &str, m: String) -> SpecError {
        let key = if k.is_empty() {
            self.key.clone()
        } else {
            format!("{}.{k}", self.key)
        };
        SpecError::new(self.file, key, m)
    }

    fn num(&self, k: &str, x: &Value) -> Result<f64, SpecError> {
        let f = match x {
            Value::Float(f) => *f,
            Value::Integer(i) => *i as f64,
            _ => return Err(self.err(k, format!("expected a number, got {}", type_name(x)))),
        };
        if !f.is_finite() {
            return Err(self.err(k, format!("expected a finite number, got {f}")));
        }
        Ok(f)
    }

    fn list(&self, k: &str, x: &Value) -> Result<Vec<f64>, SpecError> {
        let a = x.as_array().ok_or_else(|| {
            self.err(
                k,
                format!("expected an array of numbers, got {}", type_name(x)),
            )
        })?;
        a.iter().map(|e| self.num(k, e)).collect()
    }
}

/// One `[sweep]` entry: its values, what they set, and every check of
/// both against the sweep file.
fn read_axis(
    spec: &DesignSpec,
    name: &str,
    v: &Value,
    max_designs: u64,
) -> Result<Axis, SpecError> {
    let key = format!("sweep.{}", quote_key(name));
    if name.is_empty()
        || !name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "_-.>".contains(c))
    {
        return Err(SpecError::new(
            &spec.file,
            key,
            "an axis name may hold letters, digits and _ - . > only (it becomes a CSV column)",
        ));
    }
    let r = AxisKey {
        file: &spec.file,
        key,
    };
    let (values, sets_value) = axis_values(&r, v, max_designs)?;
    check_values(&r, &values, max_designs)?;
    let (targets, sets) = axis_targets(&r, spec, name, sets_value)?;
    let integer = check_targets(&r, spec, &targets, &values)?;
    let unit = match v.get("unit") {
        None => default_unit(&targets),
        Some(Value::String(u))
            if !u.trim().is_empty() && u.len() <= 24 && !u.contains(['\n', ',']) =>
        {
            Some(u.trim().to_string())
        }
        Some(x) => {
            return Err(r.err(
                "unit",
                format!(
                    "expected a short unit name (a string of 1 to 24 characters, no comma), got {}",
                    match x {
                        Value::String(s) => format!("\"{s}\""),
                        _ => type_name(x).to_string(),
                    }
                ),
            ));
        }
    };
    Ok(Axis {
        name: name.to_string(),
        values,
        integer,
        targets,
        sets,
        unit,
    })
}

/// `s` for an axis whose every target is a time in seconds (a settle
/// time, the sample time); None otherwise.
fn default_unit(targets: &[Target]) -> Option<String> {
    let time = |t: &Target| match t {
        Target::Bound { field, scale, .. } => *field == BoundField::SettleTime && *scale == 1.0,
        Target::Plant { key, scale } => *key == PlantKey::SampleTime && *scale == 1.0,
        _ => false,
    };
    (!targets.is_empty() && targets.iter().all(time)).then(|| "s".to_string())
}

/// An axis' values (a list, `values`, or a range by step or count, counted
/// before anything is allocated) and its `sets` entry, if any.
fn axis_values<'v>(
    r: &AxisKey<'_>,
    v: &'v Value,
    max_designs: u64,
) -> Result<(Vec<f64>, Option<&'v Value>), SpecError> {
    let t = match v {
        Value::Array(_) => return Ok((r.list("", v)?, None)),
        Value::Table(t) => t,
        _ => {
            return Err(r.err(
                "",
                format!(
                    "expected an array of values or a table, got {}",
                    type_name(v)
                ),
            ));
        }
    };
    for k in t.keys() {
        if !["values", "start", "stop", "step", "count", "sets", "unit"].contains(&k.as_str()) {
            return Err(r.err(
                k,
                "unknown key (expected values, or start/stop with step or count; and optionally sets, unit)".into(),
            ));
        }
    }
    let values = if let Some(vs) = t.get("values") {
        if t.contains_key("start")
            || t.contains_key("stop")
            || t.contains_key("step")
            || t.contains_key("count")
        {
            return Err(r.err(
                "values",
                "give either values or a range (start, stop, step or count), not both".into(),
            ));
        }
        r.list("values", vs)?
    } else {
        range_values(r, t, max_designs)?
    };
    Ok((values, t.get("sets")))
}

/// The values of a range: start, stop and one of step or count.
fn range_values(
    r: &AxisKey<'_>,
    t: &toml::map::Map<String, Value>,
    max_designs: u64,
) -> Result<Vec<f64>, SpecError> {
    let start = r.num(
        "start",
        t.get("start").ok_or_else(|| {
            r.err(
                "start",
                "missing: a range needs start, stop and step or count".into(),
            )
        })?,
    )?;
    let stop = r.num(
        "stop",
        t.get("stop").ok_or_else(|| {
            r.err(
                "stop",
                "missing: a range needs start, stop and step or count".into(),
            )
        })?,
    )?;
    if stop < start {
        return Err(r.err(
            "stop",
            format!("expected stop >= start ({start}), got {stop}"),
        ));
    }
    match (t.get("step"), t.get("count")) {
        (Some(s), None) => {
            let step = r.num("step", s)?;
            if step <= 0.0 {
                return Err(r.err("step", format!("expected a positive step, got {step}")));
            }
            // counted before anything is allocated
            let n = ((stop - start) / step + 1e-9).floor() + 1.0;
            if n.is_nan() || n > max_designs as f64 {
                return Err(r.err(
                    "step",
                    format!(
                        "the range has {} values, more than the cap of {max_designs} designs (raise it with --max-designs)",
                        if n.is_finite() && n < 1e19 {
                            format!("{n}")
                        } else {
                            "more than 10^19".into()
                        }
                    ),
                ));
            }
            Ok(range_step(start, stop, step))
        }
        (None, Some(c)) => {
            let c = match c {
                Value::Integer(i) if *i >= 1 => *i as usize,
                _ => return Err(r.err("count", "expected a positive integer".into())),
            };
            if c == 1 && stop != start {
                return Err(r.err("count", "count = 1 needs start = stop".into()));
            }
            if c as u64 > max_designs {
                return Err(r.err(
                    "count",
                    format!(
                        "{c} values, more than the cap of {max_designs} designs (raise it with --max-designs)"
                    ),
                ));
            }
            Ok(range_count(start, stop, c))
        }
        _ => Err(r.err("", "a range needs exactly one of step or count".into())),
    }
}

/// The values are not empty, within the cap, and each given once.
fn check_values(r: &AxisKey<'_>, values: &[f64], max_designs: u64) -> Result<(), SpecError> {
    if values.is_empty() {
        return Err(r.err("", "the axis has no values".into()));
    }
    if values.len() as u64 > max_designs {
        return Err(r.err(
            "",
            format!(
                "the axis has {} values, more than the cap of {max_designs} designs (raise it with --max-designs)",
                values.len()
            ),
        ));
    }
    // a value given twice would give two rows with the same key
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
        return Err(r.err("", format!("the value {} appears more than once", w[0])));
    }
    Ok(())
}

/// What an axis sets, and how each is written in run.json (`sets`): its
/// `sets` entries, or the fields its name sets by default.
fn axis_targets(
    r: &AxisKey<'_>,
    spec: &DesignSpec,
    name: &str,
    sets_value: Option<&Value>,
) -> Result<(Vec<Target>, Vec<String>), SpecError> {
    let mut targets = Vec::new();
    let mut sets = Vec::new();
    match sets_value {
        Some(sv) => {
            let arr = sv.as_array().filter(|a| !a.is_empty()).ok_or_else(|| {
                r.err(
                    "sets",
                    "expected a non-empty array of fields such as \"d->u.upper\"".into(),
                )
            })?;
            for e in arr {
                let (field, scale) = match e {
                    Value::String(s) => match s.strip_prefix('-') {
                        Some(rest) => (rest.to_string(), -1.0),
                        None => (s.clone(), 1.0),
                    },
                    Value::Table(t) => {
                        let f = t.get("field").and_then(Value::as_str).ok_or_else(|| {
                            r.err(
                                "sets",
                                "expected { field = \"PAIR.FIELD\", scale = number }".into(),
                            )
                        })?;
                        let sc = match t.get("scale") {
                            None => 1.0,
                            Some(x) => r.num("sets", x)?,
                        };
                        if t.keys().any(|k| k != "field" && k != "scale") {
                            return Err(r.err(
                                "sets",
                                "expected only field and scale in a sets entry".into(),
                            ));
                        }
                        (f.to_string(), sc)
                    }
                    _ => {
                        return Err(r.err(
                            "sets",
                            format!("expected a string or a table, got {}", type_name(e)),
                        ));
                    }
                };
                let t = resolve_field(spec, &field, scale).map_err(|m| r.err("sets", m))?;
                sets.push(if scale == 1.0 {
                    field
                } else {
                    format!("{scale}*{field}")
                });
                targets.push(t);
            }
        }
        None => {
            let (t, s) =
                named_targets(spec, name).map_err(|m| r.err("", format!("{m}; give `sets`")))?;
            targets = t;
            sets = s;
        }
    }
    // one field written twice by one axis: the last entry would win and
    // the axis' column would mislabel the rows
    for (k, t) in targets.iter().enumerate() {
        if let Some(u) = targets[..k].iter().position(|u| t.same_field(u)) {
            return Err(r.err(
                "sets",
                format!("`{}` and `{}` set the same field", sets[u], sets[k]),
            ));
        }
    }
    Ok((targets, sets))
}

/// The values against what they set: plant values alone and each giving a
/// plant, integers for integer fields, caps r >= 1, grid sizes in range,
/// positive peaks. Returns whether the axis is an integer axis.
fn check_targets(
    r: &AxisKey<'_>,
    spec: &DesignSpec,
    targets: &[Target],
    values: &[f64],
) -> Result<bool, SpecError> {
    let plant_keys: Vec<(&PlantKey, f64)> = targets
        .iter()
        .filter_map(|t| match t {
            Target::Plant { key, scale } => Some((key, *scale)),
            _ => None,
        })
        .collect();
    if !plant_keys.is_empty() {
        if plant_keys.len() != targets.len() {
            return Err(r.err(
                "sets",
                "an axis that sets a plant value (plant.NAME) sets plant values only".into(),
            ));
        }
        // every value, alone on the base plant, must give a plant
        for &v in values {
            let written: Vec<(&PlantKey, f64)> =
                plant_keys.iter().map(|(k, sc)| (*k, sc * v)).collect();
            spec.plant_with(&written)
                .map_err(|e| r.err("", format!("value {v}: {}: {}", e.key, e.message)))?;
            for (k, h) in &written {
                if **k != PlantKey::SampleTime {
                    continue;
                }
                for b in &spec.bounds {
                    if let Some(Err(issue)) = b.peak.map(|p| p.validate(*h)) {
                        return Err(r.err(
                            "",
                            format!(
                                "value {v}: sample time {h}: {}.{}: {}",
                                b.label, issue.field, issue.message
                            ),
                        ));
                    }
                }
            }
        }
    }
    let integer = targets.iter().any(Target::is_integer);
    if integer {
        if targets.iter().any(|t| matches!(t, Target::Bound { .. })) {
            return Err(r.err(
                "sets",
                "an axis cannot set both an integer design field and a bound".into(),
            ));
        }
        for x in values {
            if *x < 0.0 || x.fract() != 0.0 {
                return Err(r.err("", format!("expected non-negative integers, got {x}")));
            }
        }
    }
    if targets.contains(&Target::ThenGamma)
        && let Some(x) = values.iter().find(|x| !(x.is_finite() && **x >= 1.0))
    {
        return Err(r.err(
            "",
            format!("expected caps r >= 1 (gamma <= r gamma*), got {x}"),
        ));
    }
    for t in targets {
        let least = match t {
            Target::Frequencies => 2.0,
            Target::PolygonSides => 3.0,
            _ => continue,
        };
        if let Some(x) = values.iter().find(|x| **x < least) {
            return Err(r.err("", format!("expected at least {least}, got {x}")));
        }
        let most = match t {
            Target::Frequencies => super::MAX_FREQUENCIES,
            _ => super::MAX_POLYGON_SIDES,
        };
        if let Some(x) = values.iter().find(|x| **x > most as f64) {
            return Err(r.err("", format!("expected at most {most}, got {x}")));
        }
    }
    if let Some(Target::Bound { scale, .. }) = targets.iter().find(|t| {
        matches!(
            t,
            Target::Bound {
                field: BoundField::Peak,
                ..
            }
        )
    }) && let Some(x) = values
        .iter()
        .find(|x| (*scale * **x).is_nan() || *scale * **x <= 0.0)
    {
        return Err(r.err(
            "",
            format!("a peak bound must be positive, got {}", scale * x),
        ));
    }
    Ok(integer)
}

/// The fields a name sets by default (an axis without `sets`, or a
/// `--set KEY=VALUE`): `settle_time` and `steady_error` every rejection
/// bound's; `actuator_limit` every action bound on every actuator u_a
/// (docs/conventions.md §11), upper = +A and,
/// where a lower side exists, lower = -A; `q_order`, `horizon`,
/// `tail_samples` the design field; `PAIR.FIELD` that field. Returns the
/// targets and their descriptions, or what is wrong.
pub fn named_targets(spec: &DesignSpec, name: &str) -> Result<(Vec<Target>, Vec<String>), String> {
    let mut targets = Vec::new();
    let mut sets = Vec::new();
    match name {
        "q_order" => {
            targets.push(Target::QOrder);
            sets.push("design.q_order".into());
        }
        "horizon" => {
            targets.push(Target::Horizon);
            sets.push("design.horizon".into());
        }
        "tail_samples" => {
            targets.push(Target::TailSamples);
            sets.push("design.tail_samples".into());
        }
        "frequencies" => {
            targets.push(Target::Frequencies);
            sets.push("design.frequencies".into());
        }
        "polygon_sides" => {
            targets.push(Target::PolygonSides);
            sets.push("design.polygon_sides".into());
        }
        "then_gamma" => {
            if spec.second_stage().is_none() {
                return Err(
                    "a cap for the second stage needs design.then_minimize (\"peak\" or \"PAIR.peak\")"
                        .into(),
                );
            }
            targets.push(Target::ThenGamma);
            sets.push("design.then_gamma".into());
        }
        "peak" => {
            for (i, b) in spec.bounds.iter().enumerate() {
                if b.peak.is_some() {
                    targets.push(Target::Bound {
                        index: i,
                        field: BoundField::Peak,
                        scale: 1.0,
                    });
                    sets.push(format!("{}.peak", b.label));
                }
            }
            if targets.is_empty() {
                return Err("the design has no peak bound to set".into());
            }
        }
        "settle_time" | "steady_error" => {
            let f = BoundField::parse(name).expect("known");
            for (i, b) in spec.bounds.iter().enumerate() {
                if let BoundSpec::Reject { settling, .. } = &b.bound {
                    if settling.is_none() {
                        return Err(format!(
                            "the rejection bound {} has no steady band (settle_time, steady_error) to set",
                            b.label
                        ));
                    }
                    targets.push(Target::Bound {
                        index: i,
                        field: f,
                        scale: 1.0,
                    });
                    sets.push(format!("{}.{name}", b.label));
                }
            }
            if targets.is_empty() {
                return Err("the design has no rejection bound to set".into());
            }
        }
        "actuator_limit" => {
            // every actuator u1..u_nu (outputs 0..nu of z, docs/conventions.md §11)
            let nu = spec.plant.actuators();
            for (i, b) in spec.bounds.iter().enumerate() {
                if let (true, BoundSpec::Action { lower, .. }) = (b.pair.output < nu, &b.bound) {
                    targets.push(Target::Bound {
                        index: i,
                        field: BoundField::Upper,
                        scale: 1.0,
                    });
                    sets.push(format!("{}.upper", b.label));
                    if lower.is_some() {
                        targets.push(Target::Bound {
                            index: i,
                            field: BoundField::Lower,
                            scale: -1.0,
                        });
                        sets.push(format!("-{}.lower", b.label));
                    }
                }
            }
            if targets.is_empty() {
                return Err("the design has no action bound on u to set".into());
            }
        }
        _ if name.starts_with("plant.") => {
            targets.push(resolve_field(spec, name, 1.0)?);
            sets.push(name.to_string());
        }
        _ => {
            let t = resolve_field(spec, name, 1.0).map_err(|m| {
                if name.contains('.') && !name.starts_with("plant.") {
                    // a PAIR.FIELD whose pair or field is wrong: say which
                    return format!("`{name}`: {m}");
                }
                const NAMES: [&str; 9] = [
                    "settle_time",
                    "steady_error",
                    "actuator_limit",
                    "peak",
                    "q_order",
                    "horizon",
                    "tail_samples",
                    "frequencies",
                    "polygon_sides",
                ];
                let hint = super::reader::nearest(name, NAMES)
                    .map(|n| format!("did you mean `{n}`? "))
                    .unwrap_or_default();
                format!("`{name}` names no field ({m}): {hint}expected {}, plant.NAME (e.g. plant.sample_time) or PAIR.FIELD (e.g. d->u.upper)", NAMES.join(", "))
            })?;
            targets.push(t);
            sets.push(name.to_string());
        }
    }
    Ok((targets, sets))
}

pub(crate) fn resolve_field(spec: &DesignSpec, field: &str, scale: f64) -> Result<Target, String> {
    match field {
        "q_order" | "design.q_order" => return Ok(Target::QOrder),
        "horizon" | "design.horizon" => return Ok(Target::Horizon),
        "tail_samples" | "design.tail_samples" => return Ok(Target::TailSamples),
        "frequencies" | "design.frequencies" => return Ok(Target::Frequencies),
        "polygon_sides" | "design.polygon_sides" => return Ok(Target::PolygonSides),
        "then_gamma" | "design.then_gamma" if spec.second_stage().is_some() => {
            return Ok(Target::ThenGamma);
        }
        _ => {}
    }
    if let Some(name) = field.strip_prefix("plant.") {
        let key = spec.plant_key(name)?;
        return Ok(Target::Plant { key, scale });
    }
    let (label, f) = field
        .rsplit_once('.')
        .ok_or_else(|| format!("`{field}` is not PAIR.FIELD"))?;
    let bf = BoundField::parse(f).ok_or_else(|| {
        let fields = BoundField::ALL.map(|b| b.name());
        let hint = super::reader::nearest(f, fields)
            .map(|n| format!(" (did you mean `{label}.{n}`?)"))
            .unwrap_or_default();
        format!(
            "`{f}` is not a bound field{hint}; a bound's fields are {}",
            fields.join(", ")
        )
    })?;
    let index = spec
        .bounds
        .iter()
        .position(|b| b.label == label)
        .ok_or_else(|| format!("no bound on the pair `{label}`"))?;
    if bf == BoundField::Peak {
        if spec.bounds[index].peak.is_none() {
            return Err(format!("the pair {label} has no peak bound"));
        }
    } else if !spec.bounds[index].bound.has(bf) {
        return Err(format!("the bound on {label} has no field `{}`", bf.name()));
    }
    Ok(Target::Bound {
        index,
        field: bf,
        scale,
    })
}

/// Decimal places of a number's shortest round-trip form (None for
/// exponent notation).
pub fn decimals(x: f64) -> Option<i32> {
    let s = format!("{x}");
    if s.contains('e') {
        return None;
    }
    Some(s.split_once('.').map_or(0, |(_, f)| f.len() as i32))
}

/// Rounds `x` to `d` decimals when d is small enough for exact decimal
/// arithmetic, so that 0.3 + 3 * 0.05 is 0.45, not 0.45000000000000007.
pub fn round_to(x: f64, d: Option<i32>) -> f64 {
    match d {
        Some(d) if d <= 12 => {
            let s = 10f64.powi(d);
            let r = (x * s).round() / s;
            // keep the rounded value only if it is the same number up to rounding
            if (r - x).abs() <= 1e-9 * x.abs().max(1.0) {
                r
            } else {
                x
            }
        }
        _ => x,
    }
}

/// `start + i * step` for i = 0, 1, ... while <= stop (inclusive, with a
/// relative slack of 1e-9 of a step), computed from the index, rounded to
/// the decimals of start and step.
pub fn range_step(start: f64, stop: f64, step: f64) -> Vec<f64> {
    let n = ((stop - start) / step + 1e-9).floor() as u64 + 1;
    let d = decimals(start).zip(decimals(step)).map(|(a, b)| a.max(b));
    (0..n.min(100_000_001))
        .map(|i| round_to(start + i as f64 * step, d))
        .collect()
}

/// `count` values from start to stop inclusive, evenly spaced.
pub fn range_count(start: f64, stop: f64, count: usize) -> Vec<f64> {
    if count == 1 {
        return vec![start];
    }
    let d = decimals(start)
        .zip(decimals(stop))
        .map(|(a, b)| a.max(b) + 6);
    (0..count)
        .map(|i| {
            let x = start + (stop - start) * i as f64 / (count - 1) as f64;
            round_to(x, d)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn float_range_has_exactly_fourteen_values() {
        let v = range_step(0.30, 0.95, 0.05);
        assert_eq!(v.len(), 14);
        assert_eq!(v[0], 0.3);
        assert_eq!(v[3], 0.45);
        assert_eq!(v[13], 0.95);
        let s: Vec<String> = v.iter().map(|x| format!("{x}")).collect();
        assert_eq!(s[1..4], ["0.35", "0.4", "0.45"]);
        assert_eq!(range_step(10.0, 48.0, 2.0).len(), 20);
        assert_eq!(range_step(1.0, 1.0, 0.5), vec![1.0]);
        assert_eq!(range_count(0.0, 1.0, 5), vec![0.0, 0.25, 0.5, 0.75, 1.0]);
        // 0.1 + 0.2 style drift does not leak into values
        assert_eq!(range_step(0.1, 0.7, 0.1)[2], 0.3);
    }
}
