//! The second stage (docs/conventions.md §13): after a design LP's optimum
//! gamma*, the most robust of the controllers that keep gamma under a cap.
//!
//! ```text
//! minimize t  over q, t
//! s.t.  every row of the design LP (step rows, tail, final value, peak
//!       bounds) at some gamma <= cap,
//!       Re(e^{-jθ_i} H_k(e^{jω_f h})) <= t cos(π/p)   for every named pair k,
//!       ω_f in the grid Ω of docs/conventions.md §10 over [0, π/h],
//!       θ_i = 2πi/p,
//! cap = 1 - 1e-9  ("bounds", gamma* <= 1 - 2e-9: room inside the bounds),
//!       max(1, gamma*), gamma* ("optimal"), r gamma* (r >= 1), each of
//!       these plus 1e-9 max(1, |gamma*|) of room.
//! ```
//!
//! Where the cap is at most 1 (the bounds kept), the answer's taps are
//! then pulled toward the first LP's on the segment between them
//! ([`pull_within`]) until they meet the step rows at 1: the rows are
//! linear in (q, gamma) jointly, so every point of the segment meets them
//! at the interpolated gamma. The controller a design that meets its
//! bounds reports therefore meets them, to the rounding of one row
//! evaluation, and its reduction (threshold 1, §8) starts from a
//! controller that passes.
//!
//! The inscribed p-gon makes `|H_k| <= t` at every grid frequency, and
//! `t* cos(π/p) <= max_f |H_k(q*)| <= t*` for the minimizer.
//!
//! Method: gamma's coefficient in a step row is `-σ (b - d) <= 0` (2-19..
//! 2-21, the desired value within its bounds), so a larger gamma only
//! loosens a row, and `{q : rows hold at some gamma <= cap}` is `{q : rows
//! hold at gamma = cap}`. The second LP is therefore the first's rows with
//! gamma fixed at the cap (moved to the right-hand side: `b - a_γ cap`,
//! the gamma column zeroed) and t in the last column: again `minimize
//! x_last s.t. A x <= b`, so both solvers, their certificates and the
//! constraint generation of the peak rows ([`LpProblem::solve_generated`])
//! apply as they are. The t rows are [`PeakRows`] with
//! [`PeakRows::variable`] set.
//!
//! The optimal t* is unique; the minimizing Q need not be (a face of
//! optima): two solvers may return different controllers with the same t*.

use super::bounds::Pair;
use super::lp::peak::PeakRows;
use super::lp::{LpProblem, SolveStatus};

/// The room every cap gets, relative to max(1, gamma*).
pub const CAP_ROOM: f64 = 1e-9;

/// The cap on gamma in the second LP (design field `then_gamma`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GammaCap {
    /// A design that meets its bounds keeps meeting them (`1 - 1e-9` when
    /// gamma* <= 1 - 2e-9, so that the room lies inside the bounds, else
    /// `max(1, gamma*)` plus room); one that does not stays at its best
    /// envelope (the default).
    Bounds,
    /// `gamma*`: only the optimal envelope.
    Optimal,
    /// `r gamma*` for r >= 1 (`gamma* + (r - 1) |gamma*|`, so that a
    /// ratio above 1 always loosens).
    Ratio(f64),
}

impl GammaCap {
    /// The cap for a first-stage optimum gamma*, room included.
    pub fn cap(&self, gamma: f64) -> f64 {
        if *self == Self::Bounds && gamma <= 1.0 - 2.0 * CAP_ROOM {
            return 1.0 - CAP_ROOM;
        }
        let base = match *self {
            Self::Bounds => gamma.max(1.0),
            Self::Optimal => gamma,
            Self::Ratio(r) => gamma + (r - 1.0) * gamma.abs(),
        };
        base + CAP_ROOM * gamma.abs().max(1.0)
    }

    /// As written in a sweep file: `bounds`, `optimal`, or the ratio.
    pub fn name(&self) -> String {
        match self {
            Self::Bounds => "bounds".into(),
            Self::Optimal => "optimal".into(),
            Self::Ratio(r) => format!("{r}"),
        }
    }
}

/// A design's second stage (design fields `then_minimize`, `then_gamma`).
#[derive(Debug, Clone, PartialEq)]
pub struct SecondStage {
    /// The pairs whose largest |H| over the band [0, π/h] is minimized
    /// (never empty; by default every entry of S_o: docs/conventions.md §13).
    pub pairs: Vec<Pair>,
    pub cap: GammaCap,
    pub scope: StageScope,
}

/// Which designs a second stage runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StageScope {
    /// Every solved design (`then_minimize` written in the sweep).
    Every,
    /// The solved designs that meet their bounds (`feasible`): the default
    /// when the sweep names no `then_minimize` (docs/conventions.md §13).
    WhereMet,
}

/// The answer of a design's second LP.
#[derive(Debug, Clone, PartialEq)]
pub struct SecondStageResult {
    /// The second LP's status; anything but solved keeps the first LP's
    /// controller.
    pub status: SolveStatus,
    /// The cap on gamma, room included ([`GammaCap::cap`]).
    pub cap: f64,
    /// t* (solved only).
    pub peak: Option<f64>,
    /// The smallest gamma at which the second stage's Q meets the step
    /// rows ([`gamma_of`]): at most the cap.
    pub gamma: Option<f64>,
    /// How far the answer's taps were pulled toward the first LP's
    /// ([`pull_within`]): 0 when the answer met the target itself.
    pub pull: f64,
    /// The first LP's taps (its controller, for comparison).
    pub first_q: Vec<f64>,
    /// Peak rows in the second LP's last round (t rows and peak bounds'),
    /// of `full_rows` peak rows in all.
    pub rows: usize,
    pub full_rows: usize,
    /// LPs the constraint generation solved.
    pub rounds: usize,
    /// The last round's optimal basis in full-LP rows (fast path), for
    /// the design's warm-start children.
    pub basis: Option<Vec<usize>>,
}

/// The design LP's rows with gamma fixed at `cap`: `b_i - a_iγ cap` on
/// the right, gamma's column 0 (it becomes t's). `step` is an LP over
/// [q; gamma] ([`LpProblem::assemble`]).
pub fn capped_lp(step: &LpProblem, cap: f64) -> LpProblem {
    let mut lp = step.clone();
    let n = lp.n_var;
    for i in 0..lp.n_rows() {
        let g = lp.a[i * n + n - 1];
        debug_assert!(g <= 0.0, "gamma loosens every row");
        lp.b[i] -= g * cap;
        lp.a[i * n + n - 1] = 0.0;
    }
    lp
}

/// The smallest gamma at which taps q meet the rows of `step` that
/// involve gamma: `max_i (a_iq q - b_i) / -a_iγ` over rows with
/// `a_iγ < 0` (hard rows are not counted). None without such a row.
pub fn gamma_of(step: &LpProblem, q: &[f64]) -> Option<f64> {
    let n = step.n_var;
    (0..step.n_rows())
        .filter_map(|i| {
            let row = step.row(i);
            let g = row[n - 1];
            (g < 0.0).then(|| {
                let ax: f64 = row[..n - 1].iter().zip(q).map(|(a, v)| a * v).sum();
                (ax - step.b[i]) / -g
            })
        })
        .reduce(f64::max)
}

/// Taps on the segment from `q` (the second LP's answer) to `first` (the
/// first LP's), as near q as found, that meet the step rows of `step` at
/// `target` ([`gamma_of`] <= target), with the fraction λ of the way
/// taken: `q + λ (first - q)`. The rows are linear in (q, gamma), so
/// `gamma_of(q + λ (first - q)) <= (1 - λ) gamma_of(q) + λ gamma_of(first)`,
/// and `λ = (g - target) / (g - g_first)` suffices in exact arithmetic;
/// it is grown until the float evaluation agrees. None when even `first`
/// misses the target. Hard rows (no gamma) hold at both ends, hence along
/// the segment.
pub fn pull_within(
    step: &LpProblem,
    q: &[f64],
    first: &[f64],
    target: f64,
) -> Option<(Vec<f64>, f64)> {
    let g = gamma_of(step, q)?;
    if g <= target {
        return Some((q.to_vec(), 0.0));
    }
    let g_first = gamma_of(step, first)?;
    if g_first > target {
        return None;
    }
    let exact = if g_first < target {
        (g - target) / (g - g_first)
    } else {
        1.0
    };
    let at = |l: f64| -> Vec<f64> { q.iter().zip(first).map(|(a, b)| a + l * (b - a)).collect() };
    for grow in [1.0 + 1e-6, 1.01, 2.0, 8.0] {
        let l = (exact * grow).min(1.0);
        let taps = at(l);
        if gamma_of(step, &taps).is_some_and(|v| v <= target) {
            return Some((taps, l));
        }
    }
    Some((first.to_vec(), 1.0))
}

/// The least t at which taps q meet t rows `rows` ([`PeakRows::variable`]):
/// `max_f max_i Re(e^{-jθ_i} H(q)) / cos(π/p)` over the rows' grid.
pub fn least_t(rows: &PeakRows, q: &[f64]) -> f64 {
    rows.at_peak(0.0).max_excess(q) / rows.unit_apothem()
}

/// The t rows of pair `pair` (its [`PeakRows`] with `variable` set): `index`
/// is its place in the row metadata (beyond the design's bound list when
/// the pair is not bounded), `data` its W and R over [0, π/h].
pub fn peak_variable_rows(
    index: usize,
    sides: usize,
    data: std::sync::Arc<super::frequency::PairFrequency>,
) -> PeakRows {
    PeakRows {
        pair: index,
        peak: 0.0,
        sides,
        data,
        outer: false,
        variable: true,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn caps_follow_their_rule_with_room() {
        let room = |g: f64| CAP_ROOM * g.abs().max(1.0);
        // below 1 the room lies inside the bounds; at 1 it cannot
        assert_eq!(GammaCap::Bounds.cap(0.5), 1.0 - CAP_ROOM);
        assert_eq!(GammaCap::Bounds.cap(1.0 - 1e-9), 1.0 + room(1.0));
        assert!(GammaCap::Bounds.cap(1.0 - 2e-9) < 1.0);
        assert_eq!(GammaCap::Bounds.cap(3.0), 3.0 + room(3.0));
        assert_eq!(GammaCap::Optimal.cap(0.5), 0.5 + room(0.5));
        assert!((GammaCap::Ratio(1.05).cap(2.0) - (2.1 + room(2.0))).abs() < 1e-15);
        // a ratio loosens a negative gamma* too
        assert!(GammaCap::Ratio(2.0).cap(-0.5) > -0.5);
        assert_eq!(GammaCap::Ratio(1.05).name(), "1.05");
    }
}
