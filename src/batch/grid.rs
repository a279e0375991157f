//! The `[sweep]` table: axes, what each sets, and the row-major expansion
//! of the grid into design points.

use toml::{Table, Value};

use crate::core::bounds::{BoundField, BoundSpec};
use crate::core::design::{DesignPoint, PreparedPlant};
use crate::core::lp::SteadyState;
use crate::spec::{
    DesignSpec, MAX_SAMPLES, SpecError, SteadyStateMode, quote_key as quote, type_name,
};

/// Grids larger than this are refused unless `--max-designs` says otherwise.
pub const DEFAULT_MAX_DESIGNS: u64 = 10_000_000;

/// Consecutive values of a bound axis in one warm-start tree
/// ([`Grid::warm_parent`]): a tree has at most WARM_BLOCK^(bound axes)
/// designs, and a design is at most (WARM_BLOCK - 1) x (bound axes) warm
/// starts from its root.
pub const WARM_BLOCK: usize = 8;

/// What one axis value is written into.
#[derive(Debug, Clone, PartialEq)]
pub enum Target {
    QOrder,
    Horizon,
    TailSamples,
    /// `bounds[index].field = scale * value`.
    Bound {
        index: usize,
        field: BoundField,
        scale: f64,
    },
}

/// One sweep axis.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    pub name: String,
    pub values: Vec<f64>,
    /// q_order, horizon, tail_samples: values are non-negative integers.
    pub integer: bool,
    pub targets: Vec<Target>,
    /// Human description of the targets, e.g. `d->u.upper, n->u.upper`.
    pub sets: Vec<String>,
}

/// The expanded sweep: a base design and its axes, first axis outermost.
#[derive(Debug, Clone)]
pub struct Grid {
    pub base: DesignPoint,
    /// `design.tail_samples` as written (None: 3N per design).
    pub tail_samples: Option<usize>,
    pub mode: SteadyStateMode,
    pub axes: Vec<Axis>,
    /// `strides[k]`: designs per step of axis k (row-major).
    strides: Vec<u64>,
    pub count: u64,
}

impl Grid {
    /// Reads the `[sweep]` table of `spec` (a missing table is a grid of
    /// one design) and checks every axis value against the base design.
    pub fn new(spec: &DesignSpec, max_designs: u64) -> Result<Self, SpecError> {
        let empty = Table::new();
        let table = spec.sweep.as_ref().unwrap_or(&empty);
        let mut axes = Vec::new();
        for (name, v) in table {
            axes.push(parse_axis(spec, name, v, max_designs)?);
        }
        for (i, a) in axes.iter().enumerate() {
            for b in &axes[..i] {
                for t in &a.targets {
                    if b.targets.contains(t) {
                        return Err(SpecError::new(
                            &spec.file,
                            format!("sweep.{}", a.name),
                            format!("sets a field that axis `{}` sets too", b.name),
                        ));
                    }
                }
            }
        }
        let count = axes
            .iter()
            .try_fold(1u64, |n, a| n.checked_mul(a.values.len() as u64));
        let too_many = |count: String| {
            SpecError::new(
                &spec.file,
                "sweep",
                format!(
                    "the grid has {count} designs, more than the cap of {max_designs} (raise it with --max-designs)"
                ),
            )
        };
        let count = match count {
            None => return Err(too_many("more than 10^19".into())),
            Some(c) if c > max_designs => return Err(too_many(c.to_string())),
            Some(c) => c,
        };
        let mut strides = vec![1u64; axes.len()];
        for k in (0..axes.len().saturating_sub(1)).rev() {
            strides[k] = strides[k + 1] * axes[k + 1].values.len() as u64;
        }
        let grid = Self {
            base: spec.point(),
            tail_samples: spec.tail_samples,
            mode: spec.steady_state,
            axes,
            strides,
            count,
        };
        // every value of every axis, alone on the base design, must be usable
        for a in &grid.axes {
            for &v in &a.values {
                let mut p = grid.base.clone();
                let mut tail = grid.tail_samples;
                apply(&mut p, &mut tail, a, v);
                let p = grid.finish_point(p, tail);
                let err = |m: String| SpecError::new(&spec.file, format!("sweep.{}", a.name), m);
                if p.horizon == 0 || p.horizon > MAX_SAMPLES || p.q_order > MAX_SAMPLES {
                    return Err(err(format!(
                        "value {v} gives horizon {} and q_order {}: expected 1..={MAX_SAMPLES} and 0..={MAX_SAMPLES}",
                        p.horizon, p.q_order
                    )));
                }
                if let SteadyState::Held { tail_samples } = p.steady_state
                    && (tail_samples <= p.horizon || tail_samples > MAX_SAMPLES)
                {
                    return Err(err(format!(
                        "value {v} gives tail_samples {tail_samples}: expected a sample after the horizon {} and at most {MAX_SAMPLES}",
                        p.horizon
                    )));
                }
                for (pi, (_, b)) in p.bounds.iter().enumerate() {
                    if let Err(issue) = b.validate(p.horizon)
                        && !issue.invalid_spec
                    {
                        return Err(err(format!(
                            "value {v}: {}: {}: {}",
                            spec.bounds[pi].label, issue.field, issue.message
                        )));
                    }
                }
            }
        }
        Ok(grid)
    }

    /// A readable plan: the axes, the design count and the shared work.
    pub fn describe(&self, spec: &DesignSpec, shard: Option<(u64, u64)>) -> String {
        let mut s = format!("{}: {} designs", spec.name, self.count);
        if let Some((k, n)) = shard {
            // shards are whole warm-start trees (tree % n == k - 1)
            let trees = self.tree_count();
            let mine = (0..self.count)
                .filter(|&id| self.warm_tree(id) % n == k - 1)
                .count();
            let empty = if n > trees {
                ": more shards than trees leave some empty"
            } else {
                ""
            };
            s += &format!(
                " (shard {k}/{n}: {mine} designs, the warm-start trees t with t % {n} = {} of {trees}{empty})",
                k - 1
            );
        }
        s += "\n  axes, in expansion order (the first outermost):\n";
        for a in &self.axes {
            let shown: Vec<String> = if a.values.len() <= 12 {
                a.values.iter().map(|v| format!("{v}")).collect()
            } else {
                let n = a.values.len();
                vec![
                    format!("{}", a.values[0]),
                    format!("{}", a.values[1]),
                    "...".into(),
                    format!("{}", a.values[n - 1]),
                ]
            };
            s += &format!(
                "    {:<16} {:>4} values: {}   sets {}\n",
                a.name,
                a.values.len(),
                shown.join(", "),
                a.sets.join(", ")
            );
        }
        s += &format!(
            "  shared by every design: 1 generalized plant (n = {}), 1 stabilizer ({}), Markov data of {} pairs to sample {}\n",
            spec.plant.sys.order(),
            spec.stabilizer.name(),
            spec.bounds.len(),
            self.samples_needed() - 1
        );
        s += "  per design: bound rows, one LP (--solver; from a neighbour's basis where it can), the tail check\n";
        s += "  per distinct bound set: one LP at the Q order m* (gamma_limit)\n";
        s
    }

    /// Axis indices of a design (row-major: the last axis varies fastest).
    pub fn indices(&self, id: u64) -> Vec<usize> {
        self.axes
            .iter()
            .zip(&self.strides)
            .map(|(a, s)| ((id / s) % a.values.len() as u64) as usize)
            .collect()
    }

    /// Axis values of a design.
    pub fn values(&self, id: u64) -> Vec<f64> {
        self.indices(id)
            .iter()
            .zip(&self.axes)
            .map(|(i, a)| a.values[*i])
            .collect()
    }

    /// The design point of `id`.
    pub fn point(&self, id: u64) -> DesignPoint {
        self.point_at(&self.values(id))
    }

    /// The values of the axes that shape the bounds (all but those that set
    /// only q_order): designs with the same key share their gamma_limit.
    pub fn limit_key(&self, id: u64) -> Vec<u64> {
        self.values(id)
            .iter()
            .zip(&self.axes)
            .filter(|(_, a)| !a.targets.iter().all(|t| matches!(t, Target::QOrder)))
            .map(|(v, _)| v.to_bits())
            .collect()
    }

    /// Whether axis `k` only moves bounds: its designs share the LP's shape
    /// (rows and columns), so that one's optimal basis can start the
    /// simplex method on the other ([`Grid::warm_parent`]).
    pub fn is_warm_axis(&self, k: usize) -> bool {
        self.axes[k]
            .targets
            .iter()
            .all(|t| matches!(t, Target::Bound { .. }))
    }

    /// The design whose optimal basis starts the fast solver on `id`: the
    /// grid's warm-start forest. Along the bound axes (those that keep the
    /// LP's shape), blocks of [`WARM_BLOCK`] consecutive values: the
    /// parent is `id` one step back along the innermost bound axis whose
    /// index is not the first of its block. None at a tree's root (every
    /// bound axis at the start of a block: solved cold). The parent is a
    /// function of `id` alone, and has a smaller id, so a design's answer
    /// does not depend on which thread, shard or resumed run solves it.
    pub fn warm_parent(&self, id: u64) -> Option<u64> {
        let idx = self.indices(id);
        (0..self.axes.len())
            .rev()
            .find(|&k| self.is_warm_axis(k) && !idx[k].is_multiple_of(WARM_BLOCK))
            .map(|k| id - self.strides[k])
    }

    /// The warm-start tree of `id` ([`Grid::warm_parent`]): its root's
    /// position among the roots, in row-major order. Shards are whole
    /// trees.
    pub fn warm_tree(&self, id: u64) -> u64 {
        let idx = self.indices(id);
        let mut tree = 0u64;
        for (k, a) in self.axes.iter().enumerate() {
            let (digit, radix) = if self.is_warm_axis(k) {
                (idx[k] / WARM_BLOCK, a.values.len().div_ceil(WARM_BLOCK))
            } else {
                (idx[k], a.values.len())
            };
            tree = tree * radix as u64 + digit as u64;
        }
        tree
    }

    /// The number of warm-start trees ([`Grid::warm_tree`]).
    pub fn tree_count(&self) -> u64 {
        self.axes
            .iter()
            .enumerate()
            .map(|(k, a)| {
                if self.is_warm_axis(k) {
                    a.values.len().div_ceil(WARM_BLOCK) as u64
                } else {
                    a.values.len() as u64
                }
            })
            .product()
    }

    /// `point` at the Q order m* of its steady-state mode, where the LP is
    /// exact over every stable Q (docs/conventions.md §6): its gamma is gamma_limit.
    pub fn limit_point(mut point: DesignPoint) -> DesignPoint {
        point.q_order = point.steady_state.limit_order(point.horizon);
        point
    }

    /// The design point with the given value of every axis (in axis
    /// order), on or off the grid's listed values.
    pub fn point_at(&self, values: &[f64]) -> DesignPoint {
        let mut p = self.base.clone();
        let mut tail = self.tail_samples;
        for (a, v) in self.axes.iter().zip(values) {
            apply(&mut p, &mut tail, a, *v);
        }
        self.finish_point(p, tail)
    }

    fn finish_point(&self, mut p: DesignPoint, tail: Option<usize>) -> DesignPoint {
        p.steady_state = match self.mode {
            SteadyStateMode::Horizon => SteadyState::Horizon,
            SteadyStateMode::Final => SteadyState::Final,
            SteadyStateMode::Held => SteadyState::Held {
                tail_samples: tail.unwrap_or(3 * p.horizon),
            },
        };
        p
    }

    /// Markov samples the largest design of the grid needs.
    pub fn samples_needed(&self) -> usize {
        let mut horizons = vec![self.base.horizon];
        let mut tails = vec![self.tail_samples];
        for a in &self.axes {
            for t in &a.targets {
                match t {
                    Target::Horizon => horizons.extend(a.values.iter().map(|v| *v as usize)),
                    Target::TailSamples => tails.extend(a.values.iter().map(|v| Some(*v as usize))),
                    _ => {}
                }
            }
        }
        let mut need = 0;
        for &h in &horizons {
            for &t in &tails {
                let p = self.finish_point(
                    DesignPoint {
                        horizon: h,
                        ..self.base.clone()
                    },
                    t,
                );
                need = need.max(PreparedPlant::samples_needed(h, p.steady_state));
            }
        }
        need
    }
}

fn apply(p: &mut DesignPoint, tail: &mut Option<usize>, a: &Axis, v: f64) {
    for t in &a.targets {
        match t {
            Target::QOrder => p.q_order = v as usize,
            Target::Horizon => p.horizon = v as usize,
            Target::TailSamples => *tail = Some(v as usize),
            Target::Bound {
                index,
                field,
                scale,
            } => {
                let set = p.bounds[*index].1.set(*field, scale * v);
                debug_assert!(
                    set,
                    "targets are checked against the bound kind when parsed"
                );
            }
        }
    }
}

fn parse_axis(
    spec: &DesignSpec,
    name: &str,
    v: &Value,
    max_designs: u64,
) -> Result<Axis, SpecError> {
    let key = format!("sweep.{}", quote(name));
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
    let err = |k: &str, m: String| {
        let key = if k.is_empty() {
            key.clone()
        } else {
            format!("{key}.{k}")
        };
        SpecError::new(&spec.file, key, m)
    };
    let num = |k: &str, x: &Value| -> Result<f64, SpecError> {
        let f = match x {
            Value::Float(f) => *f,
            Value::Integer(i) => *i as f64,
            _ => return Err(err(k, format!("expected a number, got {}", type_name(x)))),
        };
        if !f.is_finite() {
            return Err(err(k, format!("expected a finite number, got {f}")));
        }
        Ok(f)
    };
    let list = |k: &str, x: &Value| -> Result<Vec<f64>, SpecError> {
        let a = x.as_array().ok_or_else(|| {
            err(
                k,
                format!("expected an array of numbers, got {}", type_name(x)),
            )
        })?;
        a.iter().map(|e| num(k, e)).collect()
    };
    let (values, sets_value) = match v {
        Value::Array(_) => (list("", v)?, None),
        Value::Table(t) => {
            for k in t.keys() {
                if !["values", "start", "stop", "step", "count", "sets"].contains(&k.as_str()) {
                    return Err(err(
                        k,
                        "unknown key (expected values, or start/stop with step or count; and optionally sets)".into(),
                    ));
                }
            }
            let values = if let Some(vs) = t.get("values") {
                if t.contains_key("start")
                    || t.contains_key("stop")
                    || t.contains_key("step")
                    || t.contains_key("count")
                {
                    return Err(err(
                        "values",
                        "give either values or a range (start, stop, step or count), not both"
                            .into(),
                    ));
                }
                list("values", vs)?
            } else {
                let start = num(
                    "start",
                    t.get("start").ok_or_else(|| {
                        err(
                            "start",
                            "missing: a range needs start, stop and step or count".into(),
                        )
                    })?,
                )?;
                let stop = num(
                    "stop",
                    t.get("stop").ok_or_else(|| {
                        err(
                            "stop",
                            "missing: a range needs start, stop and step or count".into(),
                        )
                    })?,
                )?;
                if stop < start {
                    return Err(err(
                        "stop",
                        format!("expected stop >= start ({start}), got {stop}"),
                    ));
                }
                match (t.get("step"), t.get("count")) {
                    (Some(s), None) => {
                        let step = num("step", s)?;
                        if step <= 0.0 {
                            return Err(err(
                                "step",
                                format!("expected a positive step, got {step}"),
                            ));
                        }
                        // counted before anything is allocated
                        let n = ((stop - start) / step + 1e-9).floor() + 1.0;
                        if n.is_nan() || n > max_designs as f64 {
                            return Err(err(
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
                        range_step(start, stop, step)
                    }
                    (None, Some(c)) => {
                        let c = match c {
                            Value::Integer(i) if *i >= 1 => *i as usize,
                            _ => return Err(err("count", "expected a positive integer".into())),
                        };
                        if c == 1 && stop != start {
                            return Err(err("count", "count = 1 needs start = stop".into()));
                        }
                        if c as u64 > max_designs {
                            return Err(err(
                                "count",
                                format!(
                                    "{c} values, more than the cap of {max_designs} designs (raise it with --max-designs)"
                                ),
                            ));
                        }
                        range_count(start, stop, c)
                    }
                    _ => return Err(err("", "a range needs exactly one of step or count".into())),
                }
            };
            (values, t.get("sets"))
        }
        _ => {
            return Err(err(
                "",
                format!(
                    "expected an array of values or a table, got {}",
                    type_name(v)
                ),
            ));
        }
    };
    if values.is_empty() {
        return Err(err("", "the axis has no values".into()));
    }
    if values.len() as u64 > max_designs {
        return Err(err(
            "",
            format!(
                "the axis has {} values, more than the cap of {max_designs} designs (raise it with --max-designs)",
                values.len()
            ),
        ));
    }
    // a value given twice would give two rows with the same key
    let mut sorted = values.clone();
    sorted.sort_by(f64::total_cmp);
    if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
        return Err(err(
            "",
            format!("the value {} appears more than once", w[0]),
        ));
    }
    let mut targets = Vec::new();
    let mut sets = Vec::new();
    match sets_value {
        Some(sv) => {
            let arr = sv.as_array().filter(|a| !a.is_empty()).ok_or_else(|| {
                err(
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
                            err(
                                "sets",
                                "expected { field = \"PAIR.FIELD\", scale = number }".into(),
                            )
                        })?;
                        let sc = match t.get("scale") {
                            None => 1.0,
                            Some(x) => num("sets", x)?,
                        };
                        if t.keys().any(|k| k != "field" && k != "scale") {
                            return Err(err(
                                "sets",
                                "expected only field and scale in a sets entry".into(),
                            ));
                        }
                        (f.to_string(), sc)
                    }
                    _ => {
                        return Err(err(
                            "sets",
                            format!("expected a string or a table, got {}", type_name(e)),
                        ));
                    }
                };
                let t = resolve_field(spec, &field, scale).map_err(|m| err("sets", m))?;
                sets.push(if scale == 1.0 {
                    field
                } else {
                    format!("{scale}*{field}")
                });
                targets.push(t);
            }
        }
        None => match name {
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
            "settle_time" | "steady_error" => {
                let f = BoundField::parse(name).expect("known");
                for (i, b) in spec.bounds.iter().enumerate() {
                    if let BoundSpec::Reject { settling, .. } = &b.bound {
                        if settling.is_none() {
                            return Err(err(
                                "",
                                format!(
                                    "the rejection bound {} has no steady band (settle_time, steady_error) to set; give `sets`",
                                    b.label
                                ),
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
                    return Err(err("", "the design has no rejection bound to set".into()));
                }
            }
            "actuator_limit" => {
                for (i, b) in spec.bounds.iter().enumerate() {
                    if let (0, BoundSpec::Action { lower, .. }) = (b.pair.output, &b.bound) {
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
                    return Err(err("", "the design has no action bound on u to set".into()));
                }
            }
            _ => {
                let t = resolve_field(spec, name, 1.0).map_err(|m| {
                    err("", format!("the axis names no field ({m}); name it settle_time, steady_error, actuator_limit, q_order, horizon, tail_samples or PAIR.FIELD, or give `sets`"))
                })?;
                targets.push(t);
                sets.push(name.to_string());
            }
        },
    }
    let integer = targets
        .iter()
        .any(|t| matches!(t, Target::QOrder | Target::Horizon | Target::TailSamples));
    if integer {
        if targets.iter().any(|t| matches!(t, Target::Bound { .. })) {
            return Err(err(
                "sets",
                "an axis cannot set both an integer design field and a bound".into(),
            ));
        }
        for x in &values {
            if *x < 0.0 || x.fract() != 0.0 {
                return Err(err("", format!("expected non-negative integers, got {x}")));
            }
        }
    }
    Ok(Axis {
        name: name.to_string(),
        values,
        integer,
        targets,
        sets,
    })
}

fn resolve_field(spec: &DesignSpec, field: &str, scale: f64) -> Result<Target, String> {
    match field {
        "q_order" | "design.q_order" => return Ok(Target::QOrder),
        "horizon" | "design.horizon" => return Ok(Target::Horizon),
        "tail_samples" | "design.tail_samples" => return Ok(Target::TailSamples),
        _ => {}
    }
    let (label, f) = field
        .rsplit_once('.')
        .ok_or_else(|| format!("`{field}` is not PAIR.FIELD"))?;
    let bf = BoundField::parse(f).ok_or_else(|| format!("`{f}` is not a bound field"))?;
    let index = spec
        .bounds
        .iter()
        .position(|b| b.label == label)
        .ok_or_else(|| format!("no bound on the pair `{label}`"))?;
    if !spec.bounds[index].bound.has(bf) {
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
pub(crate) fn decimals(x: f64) -> Option<i32> {
    let s = format!("{x}");
    if s.contains('e') {
        return None;
    }
    Some(s.split_once('.').map_or(0, |(_, f)| f.len() as i32))
}

/// Rounds `x` to `d` decimals when d is small enough for exact decimal
/// arithmetic, so that 0.3 + 3 * 0.05 is 0.45, not 0.45000000000000007.
pub(crate) fn round_to(x: f64, d: Option<i32>) -> f64 {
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
