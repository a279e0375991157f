//! The command line (clap): what `qsweep --help` says. `main.rs` resolves
//! these options into the library's typed requests.

use std::path::PathBuf;

use clap::builder::TypedValueParser as _;
use clap::{Args, Parser, Subcommand};
use qsweep::app::run::RunOptions;
use qsweep::batch::grid::DEFAULT_MAX_DESIGNS;
use qsweep::batch::runner::Shard;
use qsweep::core::design::Solver;

#[derive(Parser)]
#[command(
    name = "qsweep",
    version,
    about = "Limits of performance of feedback controllers by LP synthesis (Q-parameterization, FIR Q)"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand)]
pub enum Command {
    /// Solve every design of a sweep file's grid, in parallel, into
    /// designs.csv and run.json (default directory results/<name>).
    Run(RunArgs),
    /// Print a sweep's axes, design count and the work shared between designs.
    Plan {
        sweep: PathBuf,
        #[arg(long, value_name = "N", default_value_t = DEFAULT_MAX_DESIGNS)]
        max_designs: u64,
    },
    /// Join shard part files (designs.part-K-of-N.csv) into one designs.csv.
    Merge {
        /// Directories holding the parts.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Output directory (default: the first DIR).
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Overwrite an existing designs.csv.
        #[arg(long)]
        force: bool,
    },
    /// Compare two designs.csv or two frontier.csv tables keyed by their
    /// axis values: exit 0 when they agree, 1 on a regression, 2 on
    /// unusable input.
    Compare {
        baseline: PathBuf,
        new: PathBuf,
        /// Relative tolerance on gamma and frontier values.
        #[arg(long, default_value_t = 1e-6)]
        rtol: f64,
        /// Absolute tolerance on gamma and frontier values.
        #[arg(long, default_value_t = 1e-9)]
        atol: f64,
        /// Leave the columns of the design's controller out
        /// (reduced_order, reduced_gamma, ms, mt, gm, pm): for tables of
        /// two solvers, whose optimal Q (and so its reduction and margins)
        /// may differ where the optimum is not unique.
        #[arg(long)]
        ignore_controller: bool,
    },
    /// A run on one screen, as markdown: its designs by status, the
    /// frontier as a table (rounded, with units), the limit, where the
    /// time went. Reads run.json and frontier.csv; solves nothing.
    Summary {
        /// A run directory (with run.json).
        dir: PathBuf,
    },
    /// Redraw frontier.svg, gamma.svg (and then_peak.svg) of a results directory from its
    /// CSV tables, without solving.
    Plot {
        /// A results directory (with designs.csv and/or frontier.csv).
        dir: PathBuf,
        /// Where to write the SVGs (default: the results directory).
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// frontier.svg: the horizontal axis (default actuator_limit).
        #[arg(long, value_name = "AXIS")]
        x: Option<String>,
        /// frontier.svg: one line per value of this axis, or "none"
        /// (default q_order).
        #[arg(long, value_name = "AXIS")]
        series: Option<String>,
        /// gamma.svg: the horizontal axis (default: the frontier's axis).
        #[arg(long, value_name = "AXIS")]
        heat_x: Option<String>,
        /// gamma.svg: the vertical axis (default actuator_limit).
        #[arg(long, value_name = "AXIS")]
        heat_y: Option<String>,
        /// gamma.svg: hold another axis at a grid value (default: its
        /// largest value). Repeatable.
        #[arg(long = "at", value_name = "AXIS=VALUE")]
        at: Vec<String>,
    },
    /// Solve and verify one design in full detail: a sweep file's base
    /// design, or one row of a finished run (`--from RUN_DIR --id N`).
    ///
    /// Writes into the output directory summary.json, responses.csv and
    /// responses.svg, controller.json and plant.json, frequency.csv,
    /// controller_reduced.json and reduced/responses.csv (with a reduced
    /// controller), and baselines/<name>/responses.csv and .svg per
    /// [[baseline]].
    Design(DesignArgs),
}

/// `qsweep design`'s options.
#[derive(Args)]
#[command(group(clap::ArgGroup::new("row").args(["id", "frontier_row"])))]
pub struct DesignArgs {
    /// The sweep file (TOML); not with --from.
    #[arg(required_unless_present = "from", conflicts_with = "from")]
    pub sweep: Option<PathBuf>,
    /// A run directory: design one of its rows (--id or --frontier-row),
    /// from the sweep file its run.json names, whose hash must still
    /// match. Default output directory: RUN_DIR/design-N (or
    /// RUN_DIR/frontier-row-K).
    #[arg(long, value_name = "RUN_DIR", requires = "row")]
    pub from: Option<PathBuf>,
    /// With --from: the row of designs.csv with this design_id.
    #[arg(long, value_name = "N", requires = "from")]
    pub id: Option<u64>,
    /// With --from: the K-th row of frontier.csv (from 1), its pushed
    /// axis at the frontier value.
    #[arg(long, value_name = "K", requires = "from")]
    pub frontier_row: Option<usize>,
    /// Override a field: a sweep-axis name (settle_time, steady_error,
    /// actuator_limit, peak, q_order, horizon, tail_samples, frequencies,
    /// polygon_sides, PAIR.FIELD such as d->u.upper or n->y1.peak,
    /// plant.NAME), or a design field (steady_state, stabilizer, reduce,
    /// reduce_tolerance, gamma_limit, then_minimize, then_gamma); with
    /// --from, after the row's values. Quote pair keys: 'd->u.upper=2'.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Output directory (default results/<name>/design, or with --from
    /// RUN_DIR/design-N).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Overwrite an output directory that already holds files.
    #[arg(long)]
    pub force: bool,
    /// The LP solver: "fast" or "clarabel" (see `run --help`); default
    /// fast, or with --from the run's.
    #[arg(long, value_parser = solver_parser())]
    pub solver: Option<Solver>,
    /// Print nothing on success.
    #[arg(long, short)]
    pub quiet: bool,
}

/// `qsweep run`'s options.
#[derive(Args)]
pub struct RunArgs {
    /// The sweep file (TOML).
    pub sweep: PathBuf,
    /// Output directory.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Worker threads (default 0: all cores; at most 1024).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub threads: usize,
    /// Overwrite existing results.
    #[arg(long, conflicts_with = "resume")]
    pub force: bool,
    /// Continue an interrupted run: keep its finished rows.
    #[arg(long)]
    pub resume: bool,
    /// Run only shard K of N into a part file: the designs of the
    /// warm-start trees with tree % N == K-1 (whole trees, so that no
    /// shard needs another's bases; more shards than trees leave some
    /// empty); default from SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT,
    /// or JOB_COMPLETION_INDEX with QSWEEP_SHARD_COUNT, when set.
    #[arg(long, value_name = "K/N", value_parser = parse_shard)]
    pub shard: Option<Shard>,
    /// Refuse grids with more designs than this.
    #[arg(long, value_name = "N", default_value_t = DEFAULT_MAX_DESIGNS)]
    pub max_designs: u64,
    /// Print the plan and stop.
    #[arg(long)]
    pub dry_run: bool,
    /// Compute only the frontier of the [frontier] table, not the grid.
    #[arg(long)]
    pub frontier_only: bool,
    /// The LP solver of the designs and of gamma_limit: "fast" (the
    /// simplex method from a neighbouring design's optimal basis, else
    /// a dense interior point; certified; clarabel when it gives no
    /// certified optimum) or "clarabel" (the reference).
    #[arg(long, default_value = "fast", value_parser = solver_parser())]
    pub solver: Solver,
    /// No progress bar and no summary.
    #[arg(long, short)]
    pub quiet: bool,
}

impl RunArgs {
    /// The library's run options (the shard resolved by the caller).
    pub fn options(&self) -> RunOptions {
        RunOptions {
            out: self.out.clone(),
            threads: self.threads,
            force: self.force,
            resume: self.resume,
            shard: None,
            max_designs: self.max_designs,
            frontier_only: self.frontier_only,
            solver: self.solver,
        }
    }
}

/// `--solver`: one of the solvers' names, listed in `--help`.
fn solver_parser() -> impl clap::builder::TypedValueParser<Value = Solver> {
    clap::builder::PossibleValuesParser::new([Solver::Fast.name(), Solver::Clarabel.name()])
        .map(|name| Solver::parse(&name).expect("one of the listed names"))
}

/// `--shard K/N`.
fn parse_shard(s: &str) -> Result<Shard, String> {
    Shard::parse(s).ok_or_else(|| "expected K/N with 1 <= K <= N".to_string())
}
