//! The design LPs of a sweep's grid written out for another solver, with
//! qsweep's own answer: every `every`-th design's step LP (min gamma s.t.
//! A x <= b, x = [q; gamma], as `core::design::step_lp` assembles it),
//! solved cold by the fast path through `solve_design` (bound rows,
//! assembly, solve, certificate: grid point to answer), one JSON line per
//! design: `{"id", "n_var", "rows", "a" (row-major), "b", "gamma",
//! "seconds"}`. `probes/highs_compare.py` solves the same LPs with SciPy's
//! HiGHS and compares. Sweeps without peak bounds or a second stage.
//! `cargo run --release --example lp_export -- SWEEP EVERY OUT.jsonl`

use std::io::Write;
use std::time::Instant;

use qsweep::batch::grid::Grid;
use qsweep::batch::runner::prepare;
use qsweep::core::design::{SolveOptions, Solver, solve_design, step_lp};
use qsweep::spec::DesignSpec;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let path = args
        .get(1)
        .map_or("sweeps/mass_spring.toml", |s| s.as_str());
    let every: usize = args.get(2).map_or(1, |s| s.parse().expect("a step"));
    let out = args.get(3).map_or("/tmp/lps.jsonl", |s| s.as_str());
    let spec = DesignSpec::from_file(std::path::Path::new(path)).unwrap();
    let grid = Grid::new(&spec, 10_000_000).unwrap();
    let prep = prepare(&spec, &grid).unwrap();
    let opts = SolveOptions::new(Solver::Fast);
    let mut f = std::io::BufWriter::new(std::fs::File::create(out).unwrap());
    let mut n = 0;
    for id in (0..grid.count).step_by(every) {
        let point = grid.point(id);
        assert!(
            point.peaks.is_empty() && point.then.is_none(),
            "a step LP only"
        );
        let t = Instant::now();
        let r = solve_design(&prep, &point, &opts).unwrap();
        let seconds = t.elapsed().as_secs_f64();
        let lp = step_lp(&prep, &point).unwrap();
        let line = serde_json::json!({
            "id": id,
            "n_var": lp.n_var,
            "rows": lp.b.len(),
            "a": lp.a,
            "b": lp.b,
            "gamma": r.gamma,
            "seconds": seconds,
        });
        writeln!(f, "{line}").unwrap();
        n += 1;
    }
    eprintln!("{n} LPs of {path} written to {out}");
}
