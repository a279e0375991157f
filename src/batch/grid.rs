//! The sweep's grid: its axes (read by [`DesignSpec::sweep_axes`]) and
//! the row-major expansion into design points, the warm-start forest and
//! the bound sets of gamma_limit.

use crate::core::bounds::{BoundSpec, FrequencyGrid, PeakBound};
use crate::core::design::{DesignPoint, PreparedPlant};
use crate::core::lp::SteadyState;
use crate::core::second_stage::StageScope;
use crate::spec::sweep::DesignFields;
pub use crate::spec::sweep::{Axis, Target};
use crate::spec::{DesignSpec, MAX_SAMPLES, SpecError};

/// Grids larger than this are refused unless `--max-designs` says otherwise.
pub const DEFAULT_MAX_DESIGNS: u64 = 10_000_000;

/// Consecutive values of a bound axis in one warm-start tree
/// ([`Grid::warm_parent`]): a tree has at most WARM_BLOCK^(bound axes)
/// designs, and a design is at most (WARM_BLOCK - 1) x (bound axes) warm
/// starts from its root.
pub const WARM_BLOCK: usize = 8;

/// The largest stride (designs per step) of an axis along which
/// [`Grid::warm_predecessors`] offers a second start: the run's smallest
/// batch, whose bases the next batch keeps.
pub const WARM_ALTERNATIVE_STRIDE: u64 = 64;

/// The expanded sweep: a base design and its axes, first axis outermost.
#[derive(Debug, Clone)]
pub struct Grid {
    pub base: DesignPoint,
    /// `design.tail_samples` as written (None: 3N per design).
    pub tail_samples: Option<usize>,
    /// `design.reduce_tolerance` when `design.reduce` is on: every solved
    /// design's controller is reduced (docs/conventions.md §8).
    pub reduce: Option<f64>,
    pub axes: Vec<Axis>,
    /// `strides[k]`: designs per step of axis k (row-major).
    strides: Vec<u64>,
    pub count: u64,
}

impl Grid {
    /// Reads the `[sweep]` table of `spec` (a missing table is a grid of
    /// one design) and checks every axis value against the base design.
    pub fn new(spec: &DesignSpec, max_designs: u64) -> Result<Self, SpecError> {
        let axes = spec.sweep_axes(max_designs)?;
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
            reduce: spec.reduce.then_some(spec.reduce_tolerance),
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
        let plants = self.plant_count();
        let (shared, one) = if plants == 1 {
            ("every design".to_string(), "1")
        } else {
            (
                format!("the designs of each of the {plants} plant values"),
                "a",
            )
        };
        s += &format!(
            "  shared by {shared}: {one} generalized plant (n = {}), {one} stabilizer ({}), Markov data of {} pairs to sample {}\n",
            spec.plant.sys.order(),
            spec.stabilizer.name(),
            spec.bounds.len(),
            self.samples_needed() - 1
        );
        let peaks: Vec<&str> = spec
            .bounds
            .iter()
            .filter(|b| b.peak.is_some())
            .map(|b| b.label.as_str())
            .collect();
        if !peaks.is_empty() {
            let g = spec.frequency_grid;
            s += &format!(
                "  peak bounds on {}: up to {} frequencies x {} polygon sides each, W and R computed once, rows generated as violated\n",
                peaks.join(", "),
                g.frequencies + 1,
                g.polygon_sides
            );
        }
        s += "  per design: bound rows, one LP (--solver; from a neighbour's basis where it can), the tail check\n";
        s += if !spec.gamma_limit {
            "  no LP at the Q order m* (design.gamma_limit = false: no gamma_limit, no limit frontier)\n"
        } else if peaks.is_empty() {
            "  per distinct bound set: one LP at the Q order m* (gamma_limit)\n"
        } else {
            "  per distinct bound set: one LP at the Q order m* (gamma_limit: with peak bounds an upper bound of the limit)\n"
        };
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

    /// The design whose axis values are `values` (in axis order), each
    /// one of its axis' listed values bit for bit; None when some value is
    /// not listed (a point off the grid).
    pub fn id_at(&self, values: &[f64]) -> Option<u64> {
        if values.len() != self.axes.len() {
            return None;
        }
        self.axes
            .iter()
            .zip(values)
            .zip(&self.strides)
            .try_fold(0u64, |id, ((a, v), s)| {
                let i = a.values.iter().position(|x| x.to_bits() == v.to_bits())?;
                Some(id + i as u64 * s)
            })
    }

    /// The design point of `id`.
    pub fn point(&self, id: u64) -> DesignPoint {
        self.point_at(&self.values(id))
    }

    /// Whether axis `k` sets plant values (`plant.NAME`): its designs have
    /// their own prepared plant ([`Grid::plant_index`]).
    pub fn is_plant_axis(&self, k: usize) -> bool {
        self.axes[k]
            .targets
            .iter()
            .any(|t| matches!(t, Target::Plant { .. }))
    }

    /// The number of plant values: the product of the plant axes' value
    /// counts (1 without plant axes).
    pub fn plant_count(&self) -> usize {
        (0..self.axes.len())
            .filter(|&k| self.is_plant_axis(k))
            .map(|k| self.axes[k].values.len())
            .product()
    }

    /// The plant value of the design with these axis values (in axis
    /// order; a plant axis' value must be one of its listed values): the
    /// row-major index over the plant axes alone, so that designs are
    /// grouped by plant value in design_id order's nesting.
    pub fn plant_index_at(&self, values: &[f64]) -> usize {
        let mut index = 0;
        for (k, (a, v)) in self.axes.iter().zip(values).enumerate() {
            if self.is_plant_axis(k) {
                let i = a
                    .values
                    .iter()
                    .position(|x| x.to_bits() == v.to_bits())
                    .expect("a plant axis takes its listed values only");
                index = index * a.values.len() + i;
            }
        }
        index
    }

    /// The plant value of design `id` ([`Grid::plant_index_at`]).
    pub fn plant_index(&self, id: u64) -> usize {
        self.plant_index_at(&self.values(id))
    }

    /// What plant value `index` writes into the `[plant]` table: every
    /// plant axis' targets at its value.
    pub fn plant_values(&self, mut index: usize) -> Vec<(&crate::spec::PlantKey, f64)> {
        let mut at = vec![0usize; self.axes.len()];
        for k in (0..self.axes.len()).rev() {
            if self.is_plant_axis(k) {
                let n = self.axes[k].values.len();
                at[k] = index % n;
                index /= n;
            }
        }
        let mut out = Vec::new();
        for (k, a) in self.axes.iter().enumerate() {
            for t in &a.targets {
                if let Target::Plant { key, scale } = t {
                    out.push((key, scale * a.values[at[k]]));
                }
            }
        }
        out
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

    /// The first design of each distinct bound set ([`Grid::limit_key`]),
    /// in design order: one design per m* LP of the whole grid.
    pub fn limit_representatives(&self) -> Vec<u64> {
        let mut seen = std::collections::HashSet::new();
        (0..self.count)
            .filter(|&id| seen.insert(self.limit_key(id)))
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

    /// The designs whose optimal bases may start the fast solver on `id`,
    /// in the order they are tried ([`crate::core::design::WarmStart::FromFirst`]):
    /// its [`Grid::warm_parent`], then one step back along each other bound
    /// axis whose index is not the first of its block and whose stride is
    /// at most [`WARM_ALTERNATIVE_STRIDE`], innermost first. All are in
    /// `id`'s warm-start tree and come before it, at most one batch of the
    /// run back (so their bases are at hand, not solved again). A second
    /// candidate pays where steps along one axis move the optimum far: on
    /// the mass-spring grid every warm start that stalls at the pivot limit
    /// (420 of 2710) is a step along the actuator limit, and the step along
    /// the steady error starts 307 of 309 of them (`probes/stall_probe`).
    pub fn warm_predecessors(&self, id: u64) -> Vec<u64> {
        let Some(parent) = self.warm_parent(id) else {
            return Vec::new();
        };
        let idx = self.indices(id);
        let mut out = vec![parent];
        out.extend(
            (0..self.axes.len())
                .rev()
                .filter(|&k| self.is_warm_axis(k) && !idx[k].is_multiple_of(WARM_BLOCK))
                .filter(|&k| self.strides[k] <= WARM_ALTERNATIVE_STRIDE)
                .map(|k| id - self.strides[k])
                .filter(|&p| p != parent),
        );
        out
    }

    /// The warm-start tree of `id` ([`Grid::warm_parent`]): its root's
    /// position among the roots, in row-major order. Shards are whole
    /// trees.
    pub fn warm_tree(&self, id: u64) -> u64 {
        let idx = self.indices(id);
        let mut tree = 0u64;
        for (k, &i) in idx.iter().enumerate() {
            let digit = if self.is_warm_axis(k) {
                i / WARM_BLOCK
            } else {
                i
            };
            tree = tree * self.tree_radix(k) + digit as u64;
        }
        tree
    }

    /// The number of warm-start trees ([`Grid::warm_tree`]).
    pub fn tree_count(&self) -> u64 {
        (0..self.axes.len()).map(|k| self.tree_radix(k)).product()
    }

    /// The tree index's digit count along axis k: blocks of [`WARM_BLOCK`]
    /// values along a bound axis, every value along the others.
    fn tree_radix(&self, k: usize) -> u64 {
        let n = self.axes[k].values.len();
        if self.is_warm_axis(k) {
            n.div_ceil(WARM_BLOCK) as u64
        } else {
            n as u64
        }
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
        p.steady_state = p.steady_state.for_horizon(p.horizon, tail);
        if !self.rows_have_then() {
            // the default second stage is the frontier's (and `design`'s)
            p.then = None;
        }
        p
    }

    /// Whether the grid's own designs run the second stage (a sweep that
    /// names `then_minimize`): designs.csv then has its columns. The
    /// default second stage (docs/conventions.md §13) runs on the
    /// frontier's designs alone ([`StageScope::WhereMet`]).
    pub fn rows_have_then(&self) -> bool {
        self.base
            .then
            .as_ref()
            .is_some_and(|t| t.scope == StageScope::Every)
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

/// A grid point being built: the design point and its tail as written.
struct PointFields<'a> {
    point: &'a mut DesignPoint,
    tail: &'a mut Option<usize>,
}

impl DesignFields for PointFields<'_> {
    fn q_order(&mut self) -> &mut usize {
        &mut self.point.q_order
    }
    fn horizon(&mut self) -> &mut usize {
        &mut self.point.horizon
    }
    fn tail_samples(&mut self) -> &mut Option<usize> {
        self.tail
    }
    fn bound(&mut self, index: usize) -> &mut BoundSpec {
        &mut self.point.bounds[index].1
    }
    fn peak(&mut self, index: usize) -> Option<&mut PeakBound> {
        let pair = self.point.bounds[index].0;
        self.point
            .peaks
            .iter_mut()
            .find(|(p, _)| *p == pair)
            .map(|(_, pk)| pk)
    }
    fn frequency_grid(&mut self) -> &mut FrequencyGrid {
        &mut self.point.frequency_grid
    }
    fn then_cap(&mut self) -> Option<&mut crate::core::second_stage::GammaCap> {
        self.point.then.as_mut().map(|t| &mut t.cap)
    }
}

fn apply(p: &mut DesignPoint, tail: &mut Option<usize>, a: &Axis, v: f64) {
    let mut d = PointFields { point: p, tail };
    for t in &a.targets {
        t.apply(v, &mut d);
    }
}
