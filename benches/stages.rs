//! Per-stage and per-design cost on the shipped sweeps (criterion).
//!
//! `cargo bench --bench stages` (add `-- STAGE` to run one group). The
//! whole-sweep figures are the documented `qsweep run` commands of
//! docs/performance.md "Whole sweeps", not a criterion bench (one
//! iteration is seconds).

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::DMatrix;
use qsweep::batch::evaluate::{StageTimes, evaluate};
use qsweep::batch::grid::Grid;
use qsweep::batch::runner::{gamma_limit, prepare, warm_bases, warm_start};
use qsweep::core::design::{
    PreparedPlant, SolveOptions, Solver, WarmBases, WarmStart, reduce_design, solve_design, verify,
    verify_tail,
};
use qsweep::core::lp::LpProblem;
use qsweep::core::lp::ipm::{banded_example, weighted_gram};
use qsweep::core::plant::{GeneralizedPlant, MassSpringParameters, Plant};
use qsweep::core::qparam::{MarkovData, QParameterization, Stabilizer, StabilizerKind};
use qsweep::core::riccati::dlqr;
use qsweep::spec::DesignSpec;

fn sweep(name: &str) -> (DesignSpec, Grid, PreparedPlant) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("sweeps")
        .join(format!("{name}.toml"));
    let spec = DesignSpec::from_file(&path).expect("shipped sweep");
    let grid = Grid::new(&spec, 10_000_000).expect("grid");
    let prep = prepare(&spec, &grid).expect("prepared");
    (spec, grid, prep)
}

/// `n` design ids spread over the grid: every `count / n`-th, shifted by
/// `i mod (values of the last axis)` so that every value of the innermost
/// axis (the Q order in both shipped sweeps) is sampled evenly.
fn spread(grid: &Grid, n: u64) -> Vec<u64> {
    let step = (grid.count / n).max(1);
    let last = grid.axes.last().map_or(1, |a| a.values.len() as u64);
    (0..n)
        .map(|i| (i * step - (i * step) % last + i % last).min(grid.count - 1))
        .collect()
}

fn shared_stages(c: &mut Criterion) {
    let p = MassSpringParameters::thesis();
    c.bench_function("zoh/mass_spring", |b| {
        b.iter(|| Plant::mass_spring(black_box(&p), 0.05).unwrap())
    });
    let plant = Plant::mass_spring(&p, 0.05).unwrap();
    let g = GeneralizedPlant::rejection(&plant);
    c.bench_function("dare/mass_spring_dlqr", |b| {
        b.iter(|| {
            dlqr(
                black_box(&g.a),
                &g.bu,
                &DMatrix::identity(4, 4),
                &DMatrix::identity(1, 1),
            )
            .unwrap()
        })
    });
    let stab = Stabilizer::new(&g, StabilizerKind::Dlqr).unwrap();
    let qp = QParameterization::new(&g, &stab);
    c.bench_function("markov/mass_spring_60", |b| {
        b.iter(|| MarkovData::new(black_box(&qp), 60).unwrap())
    });
}

fn per_design_stages(c: &mut Criterion) {
    for name in ["mass_spring", "double_tank"] {
        let (spec, grid, prep) = sweep(name);
        let ids = spread(&grid, 32);
        let points: Vec<_> = ids.iter().map(|id| grid.point(*id)).collect();
        let h = prep.plant.sample_time;
        let expand = |p: &qsweep::core::design::DesignPoint| -> Vec<_> {
            p.bounds
                .iter()
                .map(|(pair, s)| s.expand(*pair, p.horizon, h))
                .collect()
        };
        c.bench_function(&format!("bound_rows/{name}"), |b| {
            b.iter(|| {
                for p in &points {
                    black_box(expand(p));
                }
            })
        });
        let expanded: Vec<_> = points.iter().map(expand).collect();
        c.bench_function(&format!("lp_assembly/{name}"), |b| {
            b.iter(|| {
                for (p, e) in points.iter().zip(&expanded) {
                    black_box(
                        LpProblem::assemble(&prep.markov, e, p.q_order, p.horizon, p.steady_state)
                            .unwrap(),
                    );
                }
            })
        });
        let lps: Vec<LpProblem> = points
            .iter()
            .zip(&expanded)
            .map(|(p, e)| {
                LpProblem::assemble(&prep.markov, e, p.q_order, p.horizon, p.steady_state).unwrap()
            })
            .collect();
        let mut g = c.benchmark_group(format!("lp_solve/{name}"));
        g.sample_size(10);
        g.bench_function("clarabel_certified_32_designs", |b| {
            b.iter(|| {
                for lp in &lps {
                    black_box(lp.solve_clarabel());
                }
            })
        });
        g.bench_function("fast_certified_32_designs", |b| {
            b.iter(|| {
                for lp in &lps {
                    black_box(
                        lp.solve_fast_screened(1e-8)
                            .or_else(|| Some(lp.solve_clarabel())),
                    );
                }
            })
        });
        g.bench_function("fast_unscreened_certified_32_designs", |b| {
            b.iter(|| {
                for lp in &lps {
                    black_box(lp.solve_fast(1e-8).or_else(|| Some(lp.solve_clarabel())));
                }
            })
        });
        g.finish();
        let results: Vec<_> = points
            .iter()
            .map(|p| solve_design(&prep, p, &SolveOptions::reference()).unwrap())
            .collect();
        let mut g = c.benchmark_group(format!("verification/{name}"));
        g.sample_size(20);
        g.bench_function("32_designs", |b| {
            b.iter(|| {
                for (p, r) in points.iter().zip(&results) {
                    black_box(verify(&prep, p, r));
                }
            })
        });
        g.bench_function("tail_from_markov_32_designs", |b| {
            b.iter(|| {
                for (p, r) in points.iter().zip(&results) {
                    black_box(verify_tail(&prep, p, r));
                }
            })
        });
        g.finish();
        // docs/conventions.md §9 per design: ms, mt, gm, pm from the shared S data
        let mut g = c.benchmark_group(format!("margins/{name}"));
        g.sample_size(10);
        g.bench_function("32_designs", |b| {
            b.iter(|| {
                for r in &results {
                    black_box(prep.frequency.margins(&r.q));
                }
            })
        });
        g.finish();
        // docs/conventions.md §8 per design: recovery, split, balancing and the
        // closed loops of the orders tried (what `design.reduce` adds)
        let mut g = c.benchmark_group(format!("reduction/{name}"));
        g.sample_size(10);
        g.bench_function("32_designs", |b| {
            b.iter(|| {
                for (p, r) in points.iter().zip(&results) {
                    black_box(reduce_design(&prep, p, r, spec.reduce_tolerance, false));
                }
            })
        });
        g.finish();
        // one design solved as a run solves it: from its warm-start
        // parent's optimal basis (found as the run finds it), against cold
        let parents: Vec<WarmBases> = ids
            .iter()
            .map(|id| warm_bases(&prep, &grid, *id, Solver::Fast, &|_| None))
            .collect();
        let mut g = c.benchmark_group(format!("design_lp/{name}"));
        g.sample_size(10);
        g.bench_function("warm_from_parent_32_designs", |b| {
            b.iter(|| {
                for (p, bases) in points.iter().zip(&parents) {
                    let warm = warm_start(Solver::Fast, bases);
                    black_box(
                        solve_design(&prep, p, &SolveOptions::new(Solver::Fast).warm(warm))
                            .unwrap(),
                    );
                }
            })
        });
        g.bench_function("cold_32_designs", |b| {
            b.iter(|| {
                for p in &points {
                    black_box(solve_design(&prep, p, &SolveOptions::new(Solver::Fast)).unwrap());
                }
            })
        });
        g.finish();
        let names = spec.channel_names();
        let times = StageTimes::default();
        let mut g = c.benchmark_group(format!("design_end_to_end/{name}"));
        g.sample_size(10);
        for solver in [Solver::Fast, Solver::Clarabel] {
            g.bench_function(
                format!("32_designs_without_gamma_limit/{}", solver.name()),
                |b| {
                    b.iter(|| {
                        for id in &ids {
                            black_box(evaluate(
                                &prep,
                                &grid,
                                &names,
                                *id,
                                &times,
                                SolveOptions::new(solver),
                            ));
                        }
                    })
                },
            );
        }
        for solver in [Solver::Fast, Solver::Clarabel] {
            g.bench_function(
                format!("gamma_limit_one_bound_set/{}", solver.name()),
                |b| b.iter(|| black_box(gamma_limit(&prep, &grid, ids[ids.len() / 2], solver))),
            );
        }
        g.finish();
    }
}

/// docs/conventions.md §10: the robustness sweep's design LPs (32 spread over its
/// grid) with their peak bound and the same designs without it (`peaks`
/// emptied), cold and from the warm-start parent's basis, fast path: the
/// issue's "a design LP with one default peak bound at most 3x the same
/// design without it".
fn peak_bounds(c: &mut Criterion) {
    let (_, grid, prep) = sweep("mass_spring_robust");
    let ids = spread(&grid, 32);
    let with: Vec<_> = ids.iter().map(|id| grid.point(*id)).collect();
    let without: Vec<_> = with
        .iter()
        .map(|p| {
            let mut p = p.clone();
            p.peaks.clear();
            p
        })
        .collect();
    let fast = SolveOptions::new(Solver::Fast);
    let mut g = c.benchmark_group("peak/mass_spring_robust");
    g.sample_size(10);
    for (label, points) in [("with_peak", &with), ("without_peak", &without)] {
        g.bench_function(format!("cold_32_designs/{label}"), |b| {
            b.iter(|| {
                for p in points.iter() {
                    black_box(solve_design(&prep, p, &fast).unwrap());
                }
            })
        });
        // the parents' bases, found as the run finds them (with or without
        // the peak bound: each its own)
        let parents: Vec<WarmBases> = ids
            .iter()
            .map(|id| {
                let Some(parent) = grid.warm_parent(*id) else {
                    return WarmBases::default();
                };
                let mut p = grid.point(parent);
                if label == "without_peak" {
                    p.peaks.clear();
                }
                WarmBases {
                    design: solve_design(&prep, &p, &fast.warm(WarmStart::Root))
                        .ok()
                        .and_then(|r| r.basis)
                        .into_iter()
                        .collect(),
                    then: Vec::new(),
                }
            })
            .collect();
        g.bench_function(format!("warm_from_parent_32_designs/{label}"), |b| {
            b.iter(|| {
                for (p, bases) in points.iter().zip(&parents) {
                    let warm = warm_start(Solver::Fast, bases);
                    black_box(solve_design(&prep, p, &fast.warm(warm)).unwrap());
                }
            })
        });
    }
    // gamma_limit's m* LPs with the peak rows (constraint generation in
    // rounds of interior points): 8 bound sets spread over the grid
    let reps = grid.limit_representatives();
    let limit_ids: Vec<u64> = (0..8).map(|i| reps[i * reps.len() / 8]).collect();
    g.bench_function("gamma_limit_8_bound_sets", |b| {
        b.iter(|| {
            for &id in &limit_ids {
                black_box(gamma_limit(&prep, &grid, id, Solver::Fast));
            }
        })
    });
    g.finish();
}

/// The interior point's normal equations A'WA (`ipm::weighted_gram`) at
/// the sizes of the tank's m* LP (1043 x 152), the mass-spring's (708 x 62)
/// and a small design LP (300 x 12).
fn normal_equations(c: &mut Criterion) {
    let mut g = c.benchmark_group("normal_equations");
    for (m, k) in [(1043, 152), (708, 62), (300, 12)] {
        let (a, ext) = banded_example(m, k);
        let w = |i: usize| 0.5 + (i % 13) as f64;
        g.bench_function(format!("{m}x{k}"), |b| {
            b.iter(|| black_box(weighted_gram(&a, k, &ext, w)))
        });
    }
    g.finish();
}

criterion_group!(
    benches,
    shared_stages,
    per_design_stages,
    peak_bounds,
    normal_equations
);
criterion_main!(benches);
