//! Peak bounds as LP rows (docs/conventions.md §10) and the LP with them solved by
//! constraint generation.
//!
//! A peak bound `|H_ij(e^{jωh})| <= M` on a pair becomes, at every grid
//! frequency ω_f and for θ_i = 2πi/p (i = 0..p-1), the inner-polygon row
//!
//! ```text
//! Re(e^{-jθ_i} H_ij(e^{jω_f h})) <= M cos(π/p),
//! H_ij = W_ij + R_ij Σ_l q_l e^{-jω_f h l}
//! ```
//!
//! hard (gamma coefficient 0): the p-gon inscribed in the circle of
//! radius M, so the rows imply `|H_ij| <= M` at every grid frequency.
//! With the defaults (F = 1000, p = 16) that is about 16,000 rows per
//! bound, nearly all inactive: the LP is solved over the step rows first,
//! and the violated peak rows join round by round
//! ([`LpProblem::solve_generated`]). Exact: each round's LP is a
//! relaxation of the full one, so its optimum, once it satisfies every
//! row, is the full LP's optimum, and its dual certificate (zero on the
//! rows left out) is one for the full LP too.

// dense linear algebra over rows and columns reads best with indices
#![allow(clippy::needless_range_loop)]

use std::collections::HashSet;
use std::f64::consts::PI;
use std::sync::Arc;

use super::{LpProblem, LpSolution, RowKind, RowMeta, SolveStatus};
use crate::core::bounds::{SampleBound, Side};
use crate::core::frequency::{C64, PairFrequency};

/// One peak bound's rows, given implicitly by its frequency data.
#[derive(Debug, Clone)]
pub struct PeakRows {
    /// The pair's index in the design's bound list ([`RowMeta::pair`]).
    pub pair: usize,
    /// M.
    pub peak: f64,
    /// p >= 3.
    pub sides: usize,
    /// W and R of the pair on the bound's grid Ω.
    pub data: Arc<PairFrequency>,
    /// The circumscribed p-gon instead (rows `<= M`: a relaxation of
    /// |H| <= M, for the sandwich test against the exact cones); false in
    /// every design.
    pub outer: bool,
    /// M is the LP's last variable t instead of a number (the second
    /// stage, docs/conventions.md §13): the rows read
    /// `Re(e^{-jθ_i} H) - t cos(π/p) <= 0`, and `peak` holds the value of t
    /// at which [`PeakRows::excess`] and the generation's checks evaluate
    /// them ([`PeakRows::at_peak`]).
    pub variable: bool,
}

/// A row of a peak bound: (bound index, frequency index f, side i).
type PeakRowId = (usize, usize, usize);

/// At most this many rounds of [`LpProblem::solve_generated`] before the
/// full LP (every peak row) is solved instead.
pub const MAX_ROUNDS: usize = 60;

impl PeakRows {
    /// `M cos(π/p)`: the right-hand side of every row before W (M for
    /// the [`PeakRows::outer`] p-gon).
    pub fn apothem(&self) -> f64 {
        if self.outer {
            self.peak
        } else {
            self.peak * (PI / self.sides as f64).cos()
        }
    }

    /// `cos(π/p)` (1 for the [`PeakRows::outer`] p-gon): the apothem of
    /// the polygon of circumradius 1.
    pub fn unit_apothem(&self) -> f64 {
        if self.outer {
            1.0
        } else {
            (PI / self.sides as f64).cos()
        }
    }

    /// The same rows evaluated at M = `peak` (for a variable peak, the
    /// value of t at an LP's answer).
    pub fn at_peak(&self, peak: f64) -> Self {
        Self {
            peak,
            ..self.clone()
        }
    }

    /// The same bound with the circumscribed p-gon's rows.
    pub fn outer(&self) -> Self {
        Self {
            outer: true,
            ..self.clone()
        }
    }

    /// p |Ω|: the rows of the bound.
    pub fn n_rows(&self) -> usize {
        self.data.omega.len() * self.sides
    }

    fn rotation(&self, i: usize) -> C64 {
        C64::from_polar(1.0, -2.0 * PI * i as f64 / self.sides as f64)
    }

    /// Appends row (f, i) to `lp`: coefficients `Re(e^{-jθ_i} R_f
    /// e^{-jω_f h l})` for l = 0..m (per entry of Q: `R^e_f` in column
    /// l·nu·ny + e), gamma's 0, right-hand side
    /// `M cos(π/p) - Re(e^{-jθ_i} W_f)`; for a [`PeakRows::variable`]
    /// peak the last column's coefficient is `-cos(π/p)` and the
    /// right-hand side `-Re(e^{-jθ_i} W_f)`.
    pub(crate) fn push_row(&self, lp: &mut LpProblem, f: usize, i: usize) {
        let n = lp.n_var;
        let rot = self.rotation(i);
        let x = self.data.delay[f];
        let start = lp.a.len();
        lp.a.resize(start + n, 0.0);
        // column k·ne + e: Re(e^{-jθ_i} R^e_f e^{-jω_f h k}) (docs/conventions.md §11)
        let ne = self.data.entries;
        for e in 0..ne {
            let mut c = rot * self.data.r[f * ne + e];
            for k in 0..(n - 1) / ne {
                lp.a[start + k * ne + e] = c.re;
                c *= x;
            }
        }
        let b = if self.variable {
            lp.a[start + n - 1] = -self.unit_apothem();
            -(rot * self.data.w[f]).re
        } else {
            self.apothem() - (rot * self.data.w[f]).re
        };
        lp.b.push(b);
        lp.meta.push(RowMeta {
            pair: self.pair,
            kind: RowKind::Peak {
                frequency: f,
                side: i,
            },
            bound: SampleBound {
                k: 0,
                side: Side::Upper,
                bound: self.apothem(),
                desired: self.apothem(),
            },
        });
    }

    /// The side whose row H violates most at f, with its excess
    /// `Re(e^{-jθ_i} H) - M cos(π/p)` (the side nearest to arg H), and the
    /// next nearest side.
    fn worst_sides(&self, h: C64) -> (usize, usize, f64) {
        let p = self.sides as f64;
        let step = 2.0 * PI / p;
        let t = h.arg().rem_euclid(2.0 * PI) / step;
        let i = (t.round() as usize) % self.sides;
        let j = if t >= t.round() {
            (i + 1) % self.sides
        } else {
            (i + self.sides - 1) % self.sides
        };
        (i, j, (self.rotation(i) * h).re - self.apothem())
    }

    /// The largest row excess of a value H of the pair:
    /// `max_i Re(e^{-jθ_i} H) - M cos(π/p)`.
    pub fn excess(&self, h: C64) -> f64 {
        self.worst_sides(h).2
    }

    /// The largest `|H_ij|` over the grid for taps q, and where (rad/s).
    pub fn max_magnitude(&self, q: &[f64]) -> (f64, f64) {
        let h = self.data.h_all(q);
        (0..self.data.omega.len())
            .map(|f| (h[f].norm(), self.data.omega[f]))
            .fold((0.0, 0.0), |a, b| if b.0 > a.0 { b } else { a })
    }

    /// The largest row excess over every row of the bound for taps q
    /// (negative when every row holds with room).
    pub fn max_excess(&self, q: &[f64]) -> f64 {
        self.data
            .h_all(q)
            .into_iter()
            .map(|h| self.worst_sides(h).2)
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

/// A peak bound checked at a design's answer (`qsweep design`'s report):
/// |H| on the LP's grid and on a grid `subdivisions` times denser.
#[derive(Debug, Clone, PartialEq)]
pub struct PeakCheck {
    /// max |H| over the LP's grid, and where (rad/s).
    pub grid_max: f64,
    pub grid_omega: f64,
    /// max over every row of `Re(e^{-jθ_i} H) - M cos(π/p)` (<= 0 up to
    /// rounding at the LP's answer).
    pub row_excess: f64,
    /// max |H| on the dense grid (the band, grid intervals subdivided),
    /// and where: it may exceed M between grid points by the grid's gap.
    pub dense_max: f64,
    pub dense_omega: f64,
}

impl PeakRows {
    /// [`PeakCheck`] for taps q; `dense` is W and R of the pair on the
    /// dense grid ([`PeakRows::dense_grid`]).
    pub fn check(&self, q: &[f64], dense: &PairFrequency) -> PeakCheck {
        let (grid_max, grid_omega) = self.max_magnitude(q);
        let h = dense.h_all(q);
        let (dense_max, dense_omega) = (0..dense.omega.len())
            .map(|f| (h[f].norm(), dense.omega[f]))
            .fold((0.0, 0.0), |a, b| if b.0 > a.0 { b } else { a });
        PeakCheck {
            grid_max,
            grid_omega,
            row_excess: self.max_excess(q),
            dense_max: dense_max.max(grid_max),
            dense_omega: if dense_max > grid_max {
                dense_omega
            } else {
                grid_omega
            },
        }
    }

    /// The LP grid's intervals each cut into `subdivisions` equal parts
    /// (the grid points included).
    pub fn dense_grid(&self, subdivisions: usize) -> Vec<f64> {
        let w = &self.data.omega;
        let mut out = Vec::with_capacity(w.len() * subdivisions);
        for k in 0..w.len() {
            out.push(w[k]);
            if k + 1 < w.len() {
                for s in 1..subdivisions {
                    out.push(w[k] + (w[k + 1] - w[k]) * s as f64 / subdivisions as f64);
                }
            }
        }
        out
    }
}

/// The answer of [`LpProblem::solve_generated`].
#[derive(Debug, Clone)]
pub struct GeneratedSolution {
    /// The last round's LP: the step rows, then the peak rows generated,
    /// in the order they joined (the solution's duals are its rows').
    pub lp: LpProblem,
    pub solution: LpSolution,
    /// LPs solved.
    pub rounds: usize,
    /// Rows of the full LP (step rows and every peak row).
    pub full_rows: usize,
    /// The last round's optimal basis, when `inner` returned one, as rows
    /// of the full LP ([`full_row_index`]): a start for a neighbouring
    /// design's generation.
    pub basis: Option<Vec<usize>>,
    /// The last round's peak rows as rows of the full LP, in its order.
    pub rows: Vec<usize>,
}

/// The index of peak row `id` = (bound k, frequency f, side i) in the full
/// LP: the step rows first (`n_step`), then every row of each bound in
/// (k, f, i) order. Shape-independent: a basis written in these indices
/// starts another design with the same bounds' grids.
pub fn full_row_index(peaks: &[PeakRows], n_step: usize, id: PeakRowId) -> usize {
    let before: usize = peaks[..id.0].iter().map(PeakRows::n_rows).sum();
    n_step + before + id.1 * peaks[id.0].sides + id.2
}

/// The inverse of [`full_row_index`] for a peak row; None out of range.
fn peak_row_of(peaks: &[PeakRows], n_step: usize, index: usize) -> Option<PeakRowId> {
    let mut g = index.checked_sub(n_step)?;
    for (k, pk) in peaks.iter().enumerate() {
        if g < pk.n_rows() {
            return Some((k, g / pk.sides, g % pk.sides));
        }
        g -= pk.n_rows();
    }
    None
}

impl LpProblem {
    /// This LP with every row of every peak bound appended (the full LP
    /// that [`LpProblem::solve_generated`] solves without forming).
    pub fn with_every_peak_row(&self, peaks: &[PeakRows]) -> LpProblem {
        let mut lp = self.clone();
        for pk in peaks {
            for f in 0..pk.data.omega.len() {
                for i in 0..pk.sides {
                    pk.push_row(&mut lp, f, i);
                }
            }
        }
        lp
    }

    /// Solves this LP (the step rows) with the peak rows of `peaks` by
    /// constraint generation: solve, evaluate every peak row at the
    /// answer (H = W + R Q at every grid frequency, the side nearest to
    /// arg H), add the violated ones, repeat. Per bound and round the rows
    /// added are the worst side and its neighbour at every local maximum
    /// of the excess over frequency, and the worst side at the other
    /// violated frequencies, the largest excess first, up to 2 (m + 2)
    /// rows. A row counts as violated above `1e-12 max(|b|, 1, |R| |x|inf)`
    /// (what [`LpProblem::certify`] allows a hard row).
    ///
    /// A relaxation that is unbounded (or fails numerically, or hits the
    /// iteration limit) gets every 64th frequency's rows (all sides: they
    /// bound Q at those frequencies), then every 16th, 4th, every one; one
    /// that is infeasible makes the full LP infeasible. After
    /// [`MAX_ROUNDS`] rounds the full LP is solved.
    ///
    /// `inner` solves one round's LP, given the previous round's optimal
    /// basis when it returned one (rows only join at the end, so it stays
    /// a basis, dual feasible: a start for the dual simplex method).
    /// `start`, a neighbouring design's final basis in full-LP rows
    /// ([`GeneratedSolution::basis`]), makes the first round's LP the step
    /// rows and that basis's peak rows, started from it (a basis that does
    /// not fit this LP is ignored: the first round is then cold).
    pub fn solve_generated<F>(
        &self,
        peaks: &[PeakRows],
        start: Option<&[usize]>,
        inner: F,
    ) -> GeneratedSolution
    where
        F: FnMut(&LpProblem, Option<&[usize]>) -> (LpSolution, Option<Vec<usize>>),
    {
        self.solve_generated_with(peaks, start, &[], inner)
    }

    /// [`LpProblem::solve_generated`] with the peak rows `rows` (full-LP
    /// indices, e.g. another Q order's [`GeneratedSolution::rows`]) in the
    /// first round's LP already.
    pub fn solve_generated_with<F>(
        &self,
        peaks: &[PeakRows],
        start: Option<&[usize]>,
        rows: &[usize],
        mut inner: F,
    ) -> GeneratedSolution
    where
        F: FnMut(&LpProblem, Option<&[usize]>) -> (LpSolution, Option<Vec<usize>>),
    {
        let mut generation = Generation::new(self, peaks);
        let n_step = generation.n_step;
        for id in rows.iter().filter_map(|&r| peak_row_of(peaks, n_step, r)) {
            generation.add(id);
        }
        let mut basis = start.and_then(|b| generation.local_basis(b));
        let mut stride = 64usize;
        for round in 1..=MAX_ROUNDS {
            let (sol, b) = inner(&generation.lp, basis.as_deref());
            basis = b;
            // a cancelled round ends the generation (super::cancel::with_cancel)
            if super::cancel::cancelled() {
                return generation.done(sol, round, None);
            }
            match sol.status {
                SolveStatus::Solved => {}
                // an unbounded relaxation may have a bounded full LP; one
                // that fails numerically (seen with clarabel on a round of
                // the robustness sweep whose full LP it solves) gets more
                // rows too
                SolveStatus::Unbounded | SolveStatus::Numerical | SolveStatus::MaxIterations
                    if stride > 0 && !peaks.is_empty() =>
                {
                    generation.add_every(stride);
                    stride = if stride == 1 { 0 } else { stride / 4 };
                    basis = None;
                    continue;
                }
                _ => return generation.done(sol, round, None),
            }
            if !generation.add_violated(&sol) {
                let basis = basis.as_deref().map(|b| generation.to_full(b));
                return generation.done(sol, round, basis);
            }
        }
        // the rounds ran out: every row
        let lp = self.with_every_peak_row(peaks);
        let (sol, basis) = inner(&lp, None);
        GeneratedSolution {
            lp,
            solution: sol,
            rounds: MAX_ROUNDS + 1,
            full_rows: generation.full_rows,
            // the full LP's rows are the full-LP indices
            basis,
            rows: (generation.n_step..generation.full_rows).collect(),
        }
    }
}

/// Constraint generation under way ([`LpProblem::solve_generated_with`]):
/// the step LP with the peak rows added so far, in the order they joined
/// (row `n_step + j` is `order[j]`).
struct Generation<'p> {
    peaks: &'p [PeakRows],
    lp: LpProblem,
    n_step: usize,
    /// The full LP's row count (every peak row).
    full_rows: usize,
    have: HashSet<PeakRowId>,
    order: Vec<PeakRowId>,
}

impl<'p> Generation<'p> {
    fn new(step: &LpProblem, peaks: &'p [PeakRows]) -> Self {
        Self {
            peaks,
            lp: step.clone(),
            n_step: step.n_rows(),
            full_rows: step.n_rows() + peaks.iter().map(PeakRows::n_rows).sum::<usize>(),
            have: HashSet::new(),
            order: Vec::new(),
        }
    }

    /// Adds peak row `id` unless it is in; whether it was added.
    fn add(&mut self, id: PeakRowId) -> bool {
        if self.have.insert(id) {
            self.peaks[id.0].push_row(&mut self.lp, id.1, id.2);
            self.order.push(id);
            true
        } else {
            false
        }
    }

    /// A basis of the full LP (`b`, full-LP row indices) in this LP's
    /// indices, adding the peak rows it holds; None when one is no peak
    /// row.
    fn local_basis(&mut self, b: &[usize]) -> Option<Vec<usize>> {
        let (peaks, n_step) = (self.peaks, self.n_step);
        let ids: Vec<Option<PeakRowId>> = b
            .iter()
            .map(|&r| {
                if r < n_step {
                    Some(None)
                } else {
                    peak_row_of(peaks, n_step, r).map(Some)
                }
            })
            .collect::<Option<_>>()?;
        let mut local = Vec::with_capacity(b.len());
        for (&r, id) in b.iter().zip(&ids) {
            match id {
                None => local.push(r),
                Some(id) => {
                    self.add(*id);
                    let j = self.order.iter().position(|o| o == id).expect("added");
                    local.push(n_step + j);
                }
            }
        }
        Some(local)
    }

    /// A basis of this LP in full-LP row indices.
    fn to_full(&self, b: &[usize]) -> Vec<usize> {
        b.iter()
            .map(|&r| {
                if r < self.n_step {
                    r
                } else {
                    full_row_index(self.peaks, self.n_step, self.order[r - self.n_step])
                }
            })
            .collect()
    }

    /// Every side at every `stride`-th frequency (and the last) of every
    /// peak bound.
    fn add_every(&mut self, stride: usize) {
        for (k, pk) in self.peaks.iter().enumerate() {
            let nf = pk.data.omega.len();
            for f in (0..nf).filter(|f| f % stride.max(1) == 0 || *f == nf - 1) {
                for i in 0..pk.sides {
                    self.add((k, f, i));
                }
            }
        }
    }

    /// The rows a solution violates, per peak bound at most 2 n_var: at
    /// each violated frequency its worst side (and at a local maximum of
    /// the excess the second worst), local maxima first, then by excess.
    /// Whether any row was added.
    fn add_violated(&mut self, sol: &LpSolution) -> bool {
        let mut x = sol.q.clone();
        x.extend(sol.gamma);
        let xnorm = x.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let cap = 2 * self.lp.n_var;
        let mut added = false;
        for (k, pk) in self.peaks.iter().enumerate() {
            let at_t;
            let pk = if pk.variable {
                at_t = pk.at_peak(sol.gamma.unwrap_or(f64::NAN));
                &at_t
            } else {
                pk
            };
            let nf = pk.data.omega.len();
            let ex: Vec<(usize, usize, f64)> = pk
                .data
                .h_all(&sol.q)
                .into_iter()
                .map(|h| pk.worst_sides(h))
                .collect();
            let tol = |f: usize| {
                let b = pk.apothem() + pk.data.w[f].norm();
                1e-12 * b.max(1.0).max(pk.data.r_norm(f) * xnorm)
            };
            if !(0..nf).any(|f| ex[f].2 > tol(f)) {
                continue;
            }
            let violated: Vec<usize> = (0..nf).filter(|&f| ex[f].2 > tol(f)).collect();
            let peak_at = |f: usize| {
                (f == 0 || ex[f].2 >= ex[f - 1].2) && (f + 1 == nf || ex[f].2 >= ex[f + 1].2)
            };
            let mut by_excess = violated;
            // local maxima first, then by excess
            by_excess.sort_by(|&a, &b| {
                peak_at(b)
                    .cmp(&peak_at(a))
                    .then(ex[b].2.total_cmp(&ex[a].2))
            });
            let mut n_added = 0;
            for f in by_excess {
                if n_added >= cap {
                    break;
                }
                let (i, j, _) = ex[f];
                if self.add((k, f, i)) {
                    n_added += 1;
                }
                if peak_at(f) && self.add((k, f, j)) {
                    n_added += 1;
                }
            }
            added |= n_added > 0;
        }
        added
    }

    /// The answer of the round that ended the generation.
    fn done(
        self,
        solution: LpSolution,
        rounds: usize,
        basis: Option<Vec<usize>>,
    ) -> GeneratedSolution {
        let rows = self
            .order
            .iter()
            .map(|id| full_row_index(self.peaks, self.n_step, *id))
            .collect();
        GeneratedSolution {
            lp: self.lp,
            solution,
            rounds,
            full_rows: self.full_rows,
            basis,
            rows,
        }
    }
}
