//! gamma_limit's m* LPs, each solved once per run: the grid's batches and
//! the frontier's searches ask one [`LimitTable`], keyed by the LP itself
//! ([`DesignPoint::lp_fingerprint`] at m*), not by axis values — a frontier
//! candidate and a grid row with the same bounds are one LP even when their
//! settle times differ in their last bits.

use std::collections::HashMap;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

use crate::core::design::{DesignPoint, PreparedPlant, Solver, limit_gamma};

/// Entries kept at most (16 bytes of key and 16 of value each, plus the
/// map's overhead: a few MiB), so that memory stays flat in the grid's
/// size; beyond it an m* LP is solved again when asked again (correct, only
/// slower).
pub const LIMIT_TABLE_CAPACITY: usize = 1 << 17;

/// The m* LPs solved so far in a run, by fingerprint. Shared by threads:
/// two threads asking for the same LP at once may both solve it (the
/// answers are equal: the solve is deterministic).
#[derive(Debug)]
pub struct LimitTable {
    solved: Mutex<HashMap<u128, Option<f64>>>,
    /// Whether answers are kept (a grid without a frontier asks each of
    /// its bound sets once: nothing to keep).
    keep: bool,
    /// false: no m* LP is solved, every answer is None (`design.gamma_limit
    /// = false`).
    enabled: bool,
    /// LPs solved and answers read back.
    solves: AtomicU64,
    reads: AtomicU64,
}

impl LimitTable {
    /// A table that keeps its answers when `keep` (a run with a frontier
    /// after its grid), else one that only solves.
    pub fn new(keep: bool) -> Self {
        Self {
            solved: Mutex::new(HashMap::new()),
            keep,
            enabled: true,
            solves: AtomicU64::new(0),
            reads: AtomicU64::new(0),
        }
    }

    /// gamma_limit of `point`'s bounds ([`limit_gamma`]): read back when
    /// this run has solved the same m* LP, else solved (and kept). Returns
    /// the answer and whether an LP was solved for it.
    pub fn gamma_limit(
        &self,
        prep: &PreparedPlant,
        point: DesignPoint,
        solver: Solver,
    ) -> (Option<f64>, bool) {
        if !self.enabled {
            return (None, false);
        }
        let point = point.at_limit_order();
        let key = point.lp_fingerprint(&prep.plant);
        if self.keep
            && let Some(g) = self.solved.lock().expect("limit table").get(&key)
        {
            self.reads.fetch_add(1, Ordering::Relaxed);
            return (*g, false);
        }
        let g = limit_gamma(prep, point, solver);
        self.solves.fetch_add(1, Ordering::Relaxed);
        if self.keep {
            let mut t = self.solved.lock().expect("limit table");
            if t.len() < LIMIT_TABLE_CAPACITY {
                t.insert(key, g);
            }
        }
        (g, true)
    }

    /// m* LPs solved through this table.
    /// A table that solves no m* LP: every gamma_limit is None
    /// (`design.gamma_limit = false`).
    pub fn disabled() -> Self {
        Self {
            enabled: false,
            ..Self::new(false)
        }
    }

    pub fn solves(&self) -> u64 {
        self.solves.load(Ordering::Relaxed)
    }

    /// Answers read back instead of solved.
    pub fn reads(&self) -> u64 {
        self.reads.load(Ordering::Relaxed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::batch::grid::Grid;
    use crate::batch::runner::prepare;
    use crate::core::bounds::BoundSpec;
    use crate::spec::DesignSpec;

    fn tank() -> (Grid, PreparedPlant) {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps/double_tank.toml");
        let spec = DesignSpec::from_file(&path).unwrap();
        let grid = Grid::new(&spec, 10_000_000).unwrap();
        let prep = prepare(&spec, &grid).unwrap();
        (grid, prep)
    }

    /// Sets every settle time of `p`; the number of settlings set.
    fn set_settle(p: &mut DesignPoint, t: f64) -> usize {
        let mut n = 0;
        for (_, b) in p.bounds.iter_mut() {
            if let BoundSpec::Reject {
                settling: Some(s), ..
            } = b
            {
                s.settle_time = t;
                n += 1;
            }
        }
        n
    }

    #[test]
    fn the_fingerprint_sees_settle_samples_not_settle_time_bits() {
        let (grid, prep) = tank();
        assert_eq!(prep.plant.sample_time, 1.0);
        let h = &prep.plant;
        let base = grid.point(0);
        let with = |t: f64| {
            let mut p = base.clone();
            assert!(set_settle(&mut p, t) > 0);
            p.lp_fingerprint(h)
        };
        // 25, 25 + 1 ulp and 25.7 s all start the band at sample 25
        assert_eq!(with(25.0), with(25.000000000000004));
        assert_eq!(with(25.0), with(25.7));
        assert_ne!(with(25.0), with(26.0));
        assert_ne!(with(25.0), with(24.999));
        // any other field counts: the Q order, a bound's value
        let mut q = base.clone();
        q.q_order += 1;
        assert_ne!(q.lp_fingerprint(h), base.lp_fingerprint(h));
        let other = (0..grid.count)
            .map(|id| grid.point(id))
            .find(|p| p.q_order == base.q_order && p.bounds != base.bounds)
            .expect("another bound set");
        assert_ne!(other.lp_fingerprint(h), base.lp_fingerprint(h));
        // and the Q order alone is what at_limit_order sets
        assert_eq!(
            q.clone().at_limit_order().lp_fingerprint(h),
            base.clone().at_limit_order().lp_fingerprint(h)
        );
    }

    #[test]
    fn a_kept_answer_is_the_solved_one_and_costs_no_lp() {
        let (grid, prep) = tank();
        let keep = LimitTable::new(true);
        let plain = LimitTable::new(false);
        // two designs of one bound set (different Q orders), and one more
        let a = grid.point(0);
        let b = (0..grid.count)
            .map(|id| grid.point(id))
            .find(|p| p.q_order != a.q_order && p.bounds == a.bounds)
            .expect("the same bounds at another Q order");
        let (ga, solved_a) = keep.gamma_limit(&prep, a.clone(), Solver::Fast);
        let (gb, solved_b) = keep.gamma_limit(&prep, b.clone(), Solver::Fast);
        assert!(solved_a && !solved_b);
        assert!(ga.is_some());
        assert_eq!(ga.map(f64::to_bits), gb.map(f64::to_bits));
        // the same as a fresh solve, bit for bit
        let (gp, solved_p) = plain.gamma_limit(&prep, b, Solver::Fast);
        assert!(solved_p);
        assert_eq!(gp.map(f64::to_bits), ga.map(f64::to_bits));
        assert_eq!((keep.solves(), keep.reads()), (1, 1));
        // a table that does not keep solves every time
        plain.gamma_limit(&prep, a, Solver::Fast);
        assert_eq!((plain.solves(), plain.reads()), (2, 0));
    }
}
