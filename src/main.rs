//! The `qsweep` binary: parses the command line, builds a run
//! configuration, calls the library, maps errors to exit codes
//! (2: bad input, 1: any other failure, 130: interrupted).

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context;
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use qsweep::batch::RunError;
use qsweep::batch::compare::{TableKind, compare};
use qsweep::batch::grid::{DEFAULT_MAX_DESIGNS, Grid};
use qsweep::batch::merge::merge;
use qsweep::batch::pipeline::{RunOptions, RunRequest, run_pipeline};
use qsweep::batch::runner::{Progress, Shard};
use qsweep::core::design::Solver;
use qsweep::plot::{PlotError, PlotOptions, plot_dir};
use qsweep::report::{DesignError, DesignOutcome};
use qsweep::spec::{DesignSpec, SpecError};

#[derive(Parser)]
#[command(
    name = "qsweep",
    version,
    about = "Limits of performance of feedback controllers by LP synthesis (Q-parameterization, FIR Q)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Solve every design of a sweep file's grid, in parallel, into
    /// designs.csv and run.json (default directory results/<name>).
    Run {
        /// The sweep file (TOML).
        sweep: PathBuf,
        /// Output directory.
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Worker threads (default 0: all cores; at most 1024).
        #[arg(long, value_name = "N", default_value_t = 0)]
        threads: usize,
        /// Overwrite existing results.
        #[arg(long, conflicts_with = "resume")]
        force: bool,
        /// Continue an interrupted run: keep its finished rows.
        #[arg(long)]
        resume: bool,
        /// Run only shard K of N into a part file: the designs of the
        /// warm-start trees with tree % N == K-1 (whole trees, so that no
        /// shard needs another's bases; more shards than trees leave some
        /// empty); default from SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT,
        /// or JOB_COMPLETION_INDEX with QSWEEP_SHARD_COUNT, when set.
        #[arg(long, value_name = "K/N")]
        shard: Option<String>,
        /// Refuse grids with more designs than this.
        #[arg(long, value_name = "N", default_value_t = DEFAULT_MAX_DESIGNS)]
        max_designs: u64,
        /// Print the plan and stop.
        #[arg(long)]
        dry_run: bool,
        /// Compute only the frontier of the [frontier] table, not the grid.
        #[arg(long)]
        frontier_only: bool,
        /// The LP solver of the designs and of gamma_limit: "fast" (the
        /// simplex method from a neighbouring design's optimal basis, else
        /// a dense interior point; certified; clarabel when it gives no
        /// certified optimum) or "clarabel" (the reference).
        #[arg(long, default_value = "fast", value_parser = ["fast", "clarabel"])]
        solver: String,
        /// No progress bar and no summary.
        #[arg(long, short)]
        quiet: bool,
    },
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
    },
    /// Redraw frontier.svg and gamma.svg of a results directory from its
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
    /// Solve and verify the base design of a sweep file in full detail.
    ///
    /// Writes summary.json, responses.csv/svg and controller.json (and
    /// baselines/<name>/responses.csv/svg per [[baseline]]) into the
    /// output directory (default results/<name>/design).
    Design {
        /// The sweep file (TOML).
        sweep: PathBuf,
        /// Override a field: sweep-axis names (settle_time, steady_error,
        /// actuator_limit, q_order), design fields (horizon, stabilizer,
        /// steady_state, tail_samples) or PAIR.FIELD (e.g. d->u.upper).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Output directory.
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// The LP solver: "fast" or "clarabel" (see `run --help`).
        #[arg(long, default_value = "fast", value_parser = ["fast", "clarabel"])]
        solver: String,
        /// Print nothing on success.
        #[arg(long, short)]
        quiet: bool,
    },
}

static STOP: AtomicBool = AtomicBool::new(false);

/// The process exit codes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Exit {
    /// Done (a failed LP is a row status, not a failure).
    Success = 0,
    /// Any other failure (I/O), or `compare` found a regression.
    Failure = 1,
    /// Bad input: a one-line error naming the file and the key.
    Input = 2,
    /// Stopped by Ctrl-C or SIGTERM; `--resume` continues.
    Interrupted = 130,
}

/// Writes to stdout, ignoring a closed pipe (`qsweep ... | head`).
fn say(text: &str) {
    use std::io::Write;
    let _ = std::io::stdout().write_all(text.as_bytes());
}

/// An error with its exit code.
struct Failure {
    code: Exit,
    error: anyhow::Error,
}

impl Failure {
    fn input(message: String) -> Self {
        Self {
            code: Exit::Input,
            error: anyhow::anyhow!(message),
        }
    }
}

impl From<RunError> for Failure {
    fn from(e: RunError) -> Self {
        let code = if e.exit_code() == 1 {
            Exit::Failure
        } else {
            Exit::Input
        };
        Self {
            code,
            error: e.into(),
        }
    }
}

impl From<SpecError> for Failure {
    fn from(e: SpecError) -> Self {
        Self {
            code: Exit::Input,
            error: e.into(),
        }
    }
}

impl From<DesignError> for Failure {
    fn from(e: DesignError) -> Self {
        let code = match e {
            DesignError::Spec(_) => Exit::Input,
            DesignError::Io { .. } => Exit::Failure,
        };
        Self {
            code,
            error: e.into(),
        }
    }
}

impl From<PlotError> for Failure {
    fn from(e: PlotError) -> Self {
        let code = match e {
            PlotError::Io { .. } => Exit::Failure,
            _ => Exit::Input,
        };
        Self {
            code,
            error: e.into(),
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => ExitCode::from(code as u8),
        Err(f) => {
            eprintln!("qsweep: error: {:#}", f.error);
            ExitCode::from(f.code as u8)
        }
    }
}

/// The progress bar (indicatif) on a terminal, nothing otherwise.
struct Bar(ProgressBar);

impl Bar {
    fn new(quiet: bool) -> Self {
        if quiet || !std::io::stderr().is_terminal() {
            return Self(ProgressBar::hidden());
        }
        let b = ProgressBar::with_draw_target(Some(0), ProgressDrawTarget::stderr());
        b.set_style(
            ProgressStyle::with_template("{pos}/{len} designs [{bar:30}] {per_sec} ETA {eta}")
                .expect("valid template")
                .progress_chars("=> "),
        );
        Self(b)
    }
}

impl Progress for Bar {
    fn start(&self, total: u64, done: u64) {
        self.0.set_length(total);
        self.0.set_position(done);
        self.0.reset_eta();
    }
    fn advance(&self, n: u64) {
        self.0.inc(n);
    }
    fn finish(&self) {
        self.0.finish_and_clear();
    }
}

fn solver(name: &str) -> Solver {
    Solver::parse(name).expect("clap checked the value")
}

fn run_command(
    sweep: PathBuf,
    options: RunOptions,
    shard: Option<String>,
    dry_run: bool,
    quiet: bool,
) -> Result<Exit, Failure> {
    let mut options = options;
    options.shard = match shard {
        Some(s) => Some(Shard::parse(&s).ok_or_else(|| {
            Failure::input(format!("--shard {s}: expected K/N with 1 <= K <= N"))
        })?),
        None => Shard::from_env(&|k| std::env::var(k).ok())?,
    };
    let req = RunRequest::load(&sweep, options)?;
    if dry_run {
        say(&req.plan());
        return Ok(Exit::Success);
    }
    if let Some(s) = req.options.shard
        && !quiet
    {
        eprintln!("qsweep: running shard {}/{}", s.index, s.count);
    }
    ctrlc::set_handler(|| {
        if STOP.swap(true, Ordering::SeqCst) {
            std::process::exit(Exit::Interrupted as i32);
        }
    })
    .context("installing the Ctrl-C handler")
    .map_err(|error| Failure {
        code: Exit::Failure,
        error,
    })?;
    let outcome = run_pipeline(&req, &Bar::new(quiet), &STOP)?;
    if !quiet {
        say(&outcome.human_summary(&req.spec.name));
    }
    if let Some(w) = &outcome.plot_warning {
        eprintln!("qsweep: warning: plots not drawn: {w}");
    }
    if outcome.interrupted {
        match &outcome.grid {
            Some(g) if g.interrupted => eprintln!(
                "qsweep: interrupted after {} of {} designs; continue with --resume",
                g.finished, g.total
            ),
            _ => eprintln!("qsweep: interrupted in the frontier; continue with --resume"),
        }
        return Ok(Exit::Interrupted);
    }
    if outcome.frontier_skipped && !quiet {
        eprintln!("qsweep: a shard does not compute the frontier; run with --frontier-only once");
    }
    Ok(Exit::Success)
}

fn run(cli: Cli) -> Result<Exit, Failure> {
    match cli.command {
        Command::Run {
            sweep,
            out,
            threads,
            force,
            resume,
            shard,
            max_designs,
            dry_run,
            frontier_only,
            solver: name,
            quiet,
        } => {
            let options = RunOptions {
                out,
                threads,
                force,
                resume,
                shard: None,
                max_designs,
                frontier_only,
                solver: solver(&name),
            };
            run_command(sweep, options, shard, dry_run, quiet)
        }
        Command::Plot {
            dir,
            out,
            x,
            series,
            heat_x,
            heat_y,
            at,
        } => {
            let mut opts = PlotOptions::default();
            opts.frontier.x = x;
            opts.frontier.series = series;
            opts.heat.x = heat_x;
            opts.heat.y = heat_y;
            for a in &at {
                let parsed = a.split_once('=').and_then(|(k, v)| {
                    let v = v.trim().parse::<f64>().ok()?;
                    Some((k.trim().to_string(), v))
                });
                let p = parsed.ok_or_else(|| {
                    Failure::input(format!("--at: expected AXIS=NUMBER, got \"{a}\""))
                })?;
                opts.heat.at.push(p);
            }
            let out = out.unwrap_or_else(|| dir.clone());
            let files = plot_dir(&dir, &out, &opts)?;
            let names: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
            say(&format!("wrote {}\n", names.join(", ")));
            Ok(Exit::Success)
        }
        Command::Plan { sweep, max_designs } => {
            let spec = DesignSpec::from_file(&sweep)?;
            spec.validate(true)?;
            let grid = Grid::new(&spec, max_designs)?;
            say(&grid.describe(&spec, None));
            Ok(Exit::Success)
        }
        Command::Compare {
            baseline,
            new,
            rtol,
            atol,
        } => {
            let c = compare(&baseline, &new, rtol, atol)?;
            let kind = match c.kind {
                Some(TableKind::Frontier) => "frontier",
                _ => "designs",
            };
            for f in c.findings.iter().take(100) {
                say(&format!("{f}\n"));
            }
            if c.findings.len() > 100 {
                say(&format!("... and {} more\n", c.findings.len() - 100));
            }
            let n = c.rows_compared;
            if c.regressed() {
                let k = c.findings.len();
                say(&format!(
                    "REGRESSION: {k} findings over {n} {kind} rows (rtol {rtol}, atol {atol})\n"
                ));
                Ok(Exit::Failure)
            } else {
                say(&format!(
                    "ok: {n} {kind} rows agree (rtol {rtol}, atol {atol}), monotone\n"
                ));
                Ok(Exit::Success)
            }
        }
        Command::Merge { dirs, out, force } => {
            let out = out.unwrap_or_else(|| dirs[0].clone());
            let s = merge(&dirs, &out, force)?;
            say(&format!(
                "merged {} parts, {} designs into {}\n",
                s.parts,
                s.rows,
                s.csv.display()
            ));
            Ok(Exit::Success)
        }
        Command::Design {
            sweep,
            set,
            out,
            solver: name,
            quiet,
        } => {
            let mut spec = DesignSpec::from_file(&sweep)?;
            for kv in &set {
                let (k, v) = kv.split_once('=').ok_or_else(|| {
                    SpecError::new(&spec.file, format!("--set {kv}"), "expected KEY=VALUE")
                })?;
                spec.set(k.trim(), v.trim())?;
            }
            let dir =
                out.unwrap_or_else(|| PathBuf::from("results").join(&spec.name).join("design"));
            let outcome = DesignOutcome::compute(spec, solver(&name))?;
            let written = outcome.write(&dir)?;
            if !quiet {
                say(&outcome.human_summary());
                let names: Vec<String> = written
                    .iter()
                    .map(|p| p.strip_prefix(&dir).unwrap_or(p).display().to_string())
                    .collect();
                say(&format!(
                    "  wrote {} into {}\n",
                    names.join(", "),
                    dir.display()
                ));
            }
            Ok(Exit::Success)
        }
    }
}
