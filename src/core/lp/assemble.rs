//! The LP's rows (thesis 2-17..2-21): per pair, side and sample the step
//! response affine in q against the bound scaled by gamma, plus the
//! steady-state rows of the mode (docs/conventions.md §4, §5).

// dense linear algebra over rows and columns reads best with indices
#![allow(clippy::needless_range_loop)]

use super::{LpProblem, RowKind, RowMeta, SteadyState, sign};
use crate::core::CoreError;
use crate::core::bounds::{PairBounds, SampleBound};
use crate::core::qparam::MarkovData;

impl LpProblem {
    /// Assembles the LP for Q order m from the Markov data and the pairs'
    /// bounds on 0..=N, plus the steady-state rows of `mode`: nq·(m+1) + 1
    /// columns, x = [Q_0 row-major, .., Q_m row-major, gamma] (docs/conventions.md
    /// §8; nq = nu·ny entries per tap, 1 for one actuator and one
    /// measurement).
    ///
    /// Errors when the Markov data is shorter than the last constrained
    /// sample.
    pub fn assemble(
        md: &MarkovData,
        bounds: &[PairBounds],
        q_order: usize,
        horizon: usize,
        mode: SteadyState,
    ) -> Result<Self, CoreError> {
        let last = mode.last_sample(horizon);
        if md.len <= last {
            return Err(CoreError::Dimension(format!(
                "Markov data has {} samples, the LP needs {}",
                md.len,
                last + 1
            )));
        }
        let nq = md.pairs.first().map_or(1, |p| p.q_entries());
        let n_var = nq * (q_order + 1) + 1;
        let mut lp = Self {
            n_var,
            a: Vec::new(),
            b: Vec::new(),
            meta: Vec::new(),
            horizon,
            tap_entries: nq,
        };
        for (pi, pb) in bounds.iter().enumerate() {
            let pm = md.pair(pb.pair.output, pb.pair.input);
            for sb in &pb.rows {
                lp.push_sample(pi, *sb, &pm.step_r, &pm.step_w, q_order);
            }
            if mode != SteadyState::Horizon {
                for sb in &pb.at_horizon {
                    let sigma = sign(sb.side);
                    let row_start = lp.a.len();
                    lp.a.resize(row_start + n_var, 0.0);
                    for (c, v) in lp.a[row_start..row_start + n_var - 1]
                        .iter_mut()
                        .enumerate()
                    {
                        *v = sigma * pm.r_dc[c % nq];
                    }
                    lp.a[row_start + n_var - 1] = -sigma * (sb.bound - sb.desired);
                    lp.b.push(sigma * (sb.desired - pm.w_dc));
                    lp.meta.push(RowMeta {
                        pair: pi,
                        kind: RowKind::Final,
                        bound: *sb,
                    });
                }
            }
            if let SteadyState::Held { .. } = mode {
                for k in horizon + 1..=last {
                    for sb in &pb.at_horizon {
                        let held = SampleBound { k, ..*sb };
                        lp.push_sample(pi, held, &pm.step_r, &pm.step_w, q_order);
                    }
                }
            }
        }
        Ok(lp)
    }

    pub(crate) fn push_sample(
        &mut self,
        pair: usize,
        sb: SampleBound,
        step_r: &[Vec<f64>],
        step_w: &[f64],
        m: usize,
    ) {
        let sigma = sign(sb.side);
        let k = sb.k;
        let nq = step_r.len();
        let row_start = self.a.len();
        self.a.resize(row_start + self.n_var, 0.0);
        for l in 0..=k.min(m) {
            for (e, r) in step_r.iter().enumerate() {
                self.a[row_start + l * nq + e] = sigma * r[k - l];
            }
        }
        self.a[row_start + self.n_var - 1] = -sigma * (sb.bound - sb.desired);
        self.b.push(sigma * (sb.desired - step_w[k]));
        self.meta.push(RowMeta {
            pair,
            kind: RowKind::Sample(k),
            bound: sb,
        });
    }
}
