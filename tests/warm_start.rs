//! The fast path's warm starts: the forest they follow, the shards built
//! from it, the simplex from a neighbour's basis against clarabel, and the
//! row's verification from the Markov data against the simulation.

mod common;

use std::collections::HashSet;
use std::path::Path;

use qsweep::batch::grid::{Grid, WARM_ALTERNATIVE_STRIDE, WARM_BLOCK};
use qsweep::batch::runner::{Shard, prepare, warm_bases, warm_start};
use qsweep::core::design::{
    SolveOptions, SolvedBy, Solver, WarmStart, solve_design, verify, verify_tail,
};
use qsweep::core::lp::SolveStatus;
use qsweep::spec::DesignSpec;

fn shipped(name: &str) -> DesignSpec {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("sweeps")
        .join(format!("{name}.toml"));
    DesignSpec::from_file(&path).expect("shipped sweep")
}

/// The mass-spring sweep with the Q order between the bound axes and an
/// actuator axis longer than a block: 3 x 4 x 2 x 19 designs.
fn reordered() -> DesignSpec {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps/mass_spring.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let start = text.find("[sweep]").unwrap();
    let end = text.find("[frontier]").unwrap();
    let sweep = "[sweep]\nsettle_time = [0.5, 0.7, 0.9]\nsteady_error = [0.005, 0.01, 0.02, 0.05]\nq_order = [6, 10]\nactuator_limit = { start = 1.0, stop = 10.0, step = 0.5 }\n\n";
    let text = format!("{}{sweep}{}", &text[..start], &text[end..]);
    DesignSpec::from_str(&text, "reordered.toml").unwrap()
}

/// Every design's parent is one step back along one bound axis, in the
/// same tree, at a smaller id; every chain reaches a root (all bound axes
/// at a block start) within (WARM_BLOCK - 1) x (bound axes) steps.
#[test]
fn the_warm_start_forest_steps_back_along_bound_axes_only() {
    for spec in [shipped("mass_spring"), shipped("double_tank"), reordered()] {
        let grid = Grid::new(&spec, 10_000_000).unwrap();
        let bound_axes: Vec<usize> = (0..grid.axes.len())
            .filter(|&k| grid.is_warm_axis(k))
            .collect();
        assert!(!bound_axes.is_empty());
        assert!(!grid.is_warm_axis(grid.axes.iter().position(|a| a.name == "q_order").unwrap()));
        for id in 0..grid.count {
            let idx = grid.indices(id);
            let mut steps = 0;
            let mut cur = id;
            while let Some(p) = grid.warm_parent(cur) {
                assert!(p < cur);
                assert_eq!(grid.warm_tree(p), grid.warm_tree(id));
                let (a, b) = (grid.indices(p), grid.indices(cur));
                let moved: Vec<usize> = (0..a.len()).filter(|&k| a[k] != b[k]).collect();
                assert_eq!(moved.len(), 1, "design {cur}");
                assert!(grid.is_warm_axis(moved[0]));
                assert_eq!(a[moved[0]] + 1, b[moved[0]]);
                steps += 1;
                cur = p;
            }
            assert!(steps <= (WARM_BLOCK - 1) * bound_axes.len());
            let root = grid.indices(cur);
            for &k in &bound_axes {
                assert_eq!(root[k] % WARM_BLOCK, 0);
                assert_eq!(root[k] / WARM_BLOCK, idx[k] / WARM_BLOCK);
            }
        }
    }
}

/// A design's warm predecessors: its parent first, then designs one step
/// back along one other bound axis each (at most one per axis, within
/// WARM_ALTERNATIVE_STRIDE designs), all in its tree at smaller ids; a
/// root has none. On the mass-spring grid the steady error's step (49
/// designs) is a second start and the settle time's (196) is not.
#[test]
fn warm_predecessors_are_the_parent_then_near_steps_in_the_same_tree() {
    for spec in [shipped("mass_spring"), shipped("double_tank"), reordered()] {
        let grid = Grid::new(&spec, 10_000_000).unwrap();
        let mut seconds = 0;
        for id in 0..grid.count {
            let pre = grid.warm_predecessors(id);
            assert_eq!(pre.first().copied(), grid.warm_parent(id), "design {id}");
            let mut axes_moved = HashSet::new();
            for &p in &pre {
                assert!(p < id && id - p <= WARM_ALTERNATIVE_STRIDE.max(id - pre[0]));
                assert_eq!(grid.warm_tree(p), grid.warm_tree(id));
                let (a, b) = (grid.indices(p), grid.indices(id));
                let moved: Vec<usize> = (0..a.len()).filter(|&k| a[k] != b[k]).collect();
                assert_eq!(moved.len(), 1, "design {id} from {p}");
                assert!(grid.is_warm_axis(moved[0]));
                assert_eq!(a[moved[0]] + 1, b[moved[0]]);
                assert!(axes_moved.insert(moved[0]), "two starts along one axis");
            }
            seconds += pre.len().saturating_sub(1);
        }
        assert!(seconds > 0, "no second start on {}", spec.name);
    }
    let grid = Grid::new(&shipped("mass_spring"), 10_000_000).unwrap();
    let names = |id: u64| -> Vec<String> {
        let pre = grid.warm_predecessors(id);
        pre.iter()
            .map(|&p| {
                let (a, b) = (grid.indices(p), grid.indices(id));
                let k = (0..a.len()).find(|&k| a[k] != b[k]).unwrap();
                grid.axes[k].name.clone()
            })
            .collect()
    };
    // settle 2, steady 1, actuator 3, Q order 0
    let id = grid.id_at(&[0.4, 0.01, 2.0, 4.0]).unwrap();
    assert_eq!(names(id), ["actuator_limit", "steady_error"]);
}

/// Shards partition the grid into whole trees, each in increasing id
/// order.
#[test]
fn shards_partition_the_grid_into_whole_trees() {
    let spec = reordered();
    let grid = Grid::new(&spec, 10_000_000).unwrap();
    // one block of the 3 settle times and of the 4 steady errors, 2 Q
    // orders, 3 blocks of the 19 actuator limits
    let trees: HashSet<u64> = (0..grid.count).map(|id| grid.warm_tree(id)).collect();
    assert_eq!(trees.len(), 6);
    for count in [1u64, 2, 5, 6, 40] {
        let mut seen = vec![0u32; grid.count as usize];
        let mut owner = std::collections::HashMap::new();
        for index in 1..=count {
            let ids: Vec<u64> = Shard { index, count }.ids(&grid).collect();
            assert!(ids.windows(2).all(|w| w[0] < w[1]));
            for id in ids {
                seen[id as usize] += 1;
                let o = owner.entry(grid.warm_tree(id)).or_insert(index);
                assert_eq!(*o, index, "tree of design {id} split between shards");
            }
        }
        assert!(seen.iter().all(|&n| n == 1), "{count} shards");
    }
}

/// The simplex from the warm predecessors' optimal bases (as the run
/// starts it) gives the optimum clarabel gives (status, gamma within 1e-7
/// relative) along every chain of a few trees, including long ones (19 actuator values); a basis of the wrong
/// size or with a repeated row falls back to a cold solve, and among
/// several starts the first that works is taken.
#[test]
fn warm_starts_reach_the_reference_optimum() {
    let spec = reordered();
    let grid = Grid::new(&spec, 10_000_000).unwrap();
    let prep = prepare(&spec, &grid).unwrap();
    let mut bases: std::collections::HashMap<u64, qsweep::core::design::DesignBases> =
        Default::default();
    let mut warm = 0;
    for id in 0..grid.count {
        let point = grid.point(id);
        let starts = warm_bases(&prep, &grid, id, Solver::Fast, &|p| bases.get(&p).cloned());
        let start = warm_start(Solver::Fast, &starts);
        let mut r =
            solve_design(&prep, &point, &SolveOptions::new(Solver::Fast).warm(start)).unwrap();
        let c = solve_design(&prep, &point, &SolveOptions::reference()).unwrap();
        assert_eq!(r.status, c.status, "design {id}");
        let (g, gc) = (r.gamma.unwrap(), c.gamma.unwrap());
        assert!(
            (g - gc).abs() <= 1e-7 * gc.abs().max(1.0),
            "design {id}: {g} vs {gc}"
        );
        assert_eq!(r.feasible, c.feasible);
        warm += (r.solved_by == SolvedBy::Warm) as usize;
        bases.insert(id, r.take_bases());
    }
    // most designs are solved from their parent's basis
    assert!(warm * 2 > grid.count as usize, "{warm} of {}", grid.count);

    let point = grid.point(5);
    let cold = solve_design(
        &prep,
        &point,
        &SolveOptions::new(Solver::Fast).warm(WarmStart::Root),
    )
    .unwrap();
    let basis = cold.basis.clone().unwrap();
    let mut repeated = basis.clone();
    repeated[1] = repeated[0];
    for bad in [&basis[1..], &repeated[..]] {
        let r = solve_design(
            &prep,
            &point,
            &SolveOptions::new(Solver::Fast).warm(WarmStart::From(bad)),
        )
        .unwrap();
        assert_ne!(r.solved_by, SolvedBy::Warm);
        assert_eq!(r.gamma, cold.gamma);
    }
    // several starts: the first that works (a bad one is passed over), or
    // cold when none does
    let bad = [basis[1..].to_vec(), repeated.clone()];
    let some_good = [bad[0].clone(), bad[1].clone(), basis.clone()];
    let opts = |w| SolveOptions::new(Solver::Fast).warm(w);
    let r = solve_design(&prep, &point, &opts(WarmStart::FromFirst(&some_good))).unwrap();
    assert_eq!(r.solved_by, SolvedBy::Warm);
    let g = cold.gamma.unwrap();
    assert!((r.gamma.unwrap() - g).abs() <= 1e-9 * g.abs().max(1.0));
    let r = solve_design(&prep, &point, &opts(WarmStart::FromFirst(&bad))).unwrap();
    assert_ne!(r.solved_by, SolvedBy::Warm);
    assert_eq!(r.gamma, cold.gamma);
}

/// The row's tail_ok and controller order from the Markov data equal
/// those of the recovered controller's simulation on every cell of both
/// shipped grids, for the Q the run reports (each design solved as the
/// run solves it: from its warm-start parent's basis).
#[test]
fn verification_from_markov_data_matches_the_simulation() {
    for name in ["mass_spring", "double_tank"] {
        let spec = shipped(name);
        let grid = Grid::new(&spec, 10_000_000).unwrap();
        let plants = qsweep::batch::plants::PreparedPlants::new(&spec, &grid).unwrap();
        let prep = plants.first();
        let (mut ok, mut not_ok) = (0, 0);
        for (id, r) in common::solve_as_the_run_does(&plants, &grid)
            .into_iter()
            .enumerate()
        {
            let point = grid.point(id as u64);
            assert_eq!(r.status, SolveStatus::Solved);
            let light = verify_tail(prep, &point, &r).expect("Markov data to 3N");
            let full = verify(prep, &point, &r).unwrap();
            assert_eq!(
                light,
                (full.tail_ok, full.controller.order()),
                "{name} design {id}"
            );
            if light.0 { ok += 1 } else { not_ok += 1 }
        }
        // both outcomes occur: the comparison is not vacuous
        assert!(ok > 0 && not_ok > 0, "{name}: {ok} tail_ok, {not_ok} not");
    }
}
