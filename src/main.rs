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
use qsweep::batch::compare::{TableKind, compare};
use qsweep::batch::frontier::{FrontierSpec, run_frontier};
use qsweep::batch::grid::{DEFAULT_MAX_DESIGNS, Grid};
use qsweep::batch::merge::merge;
use qsweep::batch::runner::{Progress, RunConfig, Shard, prepare, run_sweep};
use qsweep::batch::{RunError, atomic_write, content_hash};
use qsweep::core::design::Solver;
use qsweep::plot::{PlotError, PlotOptions, plot_dir};
use qsweep::report::{DesignError, DesignOutcome};
use qsweep::spec::{DesignSpec, SpecError, parse_set_value};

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
        /// Worker threads (default: all cores).
        #[arg(long, value_name = "N", default_value_t = 0)]
        threads: usize,
        /// Overwrite existing results.
        #[arg(long, conflicts_with = "resume")]
        force: bool,
        /// Continue an interrupted run: keep its finished rows.
        #[arg(long)]
        resume: bool,
        /// Run only shard K of N (designs with design_id % N == K-1) into
        /// a part file; default from SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT,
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

/// Writes to stdout, ignoring a closed pipe (`qsweep ... | head`).
fn say(text: &str) {
    use std::io::Write;
    let _ = std::io::stdout().write_all(text.as_bytes());
}

macro_rules! sayln {
    ($($arg:tt)*) => {
        say(&format!("{}\n", format!($($arg)*)))
    };
}

/// An error with its exit code.
struct Failure {
    code: u8,
    error: anyhow::Error,
}

impl From<RunError> for Failure {
    fn from(e: RunError) -> Self {
        Self {
            code: e.exit_code(),
            error: e.into(),
        }
    }
}

impl From<SpecError> for Failure {
    fn from(e: SpecError) -> Self {
        Self {
            code: 2,
            error: e.into(),
        }
    }
}

impl From<DesignError> for Failure {
    fn from(e: DesignError) -> Self {
        let code = match e {
            DesignError::Spec(_) => 2,
            DesignError::Io { .. } => 1,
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
            PlotError::Io { .. } => 1,
            _ => 2,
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
        Ok(code) => ExitCode::from(code),
        Err(f) => {
            eprintln!("qsweep: error: {:#}", f.error);
            ExitCode::from(f.code)
        }
    }
}

struct Bar(ProgressBar);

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

/// Adds the frontier's figures to run.json (written atomically), creating
/// a minimal one for a frontier-only run.
fn add_to_run_json(
    path: &std::path::Path,
    spec: &DesignSpec,
    bytes: &[u8],
    frontier: serde_json::Value,
) -> Result<(), RunError> {
    let mut meta: serde_json::Value = std::fs::read(path)
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok())
        .unwrap_or_else(|| {
            serde_json::json!({
                "tool": format!("qsweep {}", env!("CARGO_PKG_VERSION")),
                "sweep_file": spec.file,
                "sweep_hash": content_hash(bytes),
                "name": spec.name,
            })
        });
    meta["frontier"] = frontier;
    let mut b = serde_json::to_vec_pretty(&meta).expect("json");
    b.push(b'\n');
    atomic_write(path, &b)
}

fn shard_from_env() -> Result<Option<Shard>, Failure> {
    let var = |k: &str| {
        std::env::var(k)
            .ok()
            .and_then(|v| v.trim().parse::<u64>().ok())
    };
    let input = |m: String| Failure {
        code: 2,
        error: anyhow::anyhow!(m),
    };
    if let (Some(id), Some(count)) = (var("SLURM_ARRAY_TASK_ID"), var("SLURM_ARRAY_TASK_COUNT")) {
        let min = var("SLURM_ARRAY_TASK_MIN").unwrap_or(0);
        let index = id.checked_sub(min).map(|k| k + 1);
        return match index.filter(|k| *k <= count) {
            Some(index) => Ok(Some(Shard { index, count })),
            None => Err(input(format!(
                "SLURM_ARRAY_TASK_ID {id} does not fit SLURM_ARRAY_TASK_MIN {min} and SLURM_ARRAY_TASK_COUNT {count}: use --shard K/N"
            ))),
        };
    }
    if let Some(idx) = var("JOB_COMPLETION_INDEX") {
        let count = var("QSWEEP_SHARD_COUNT").ok_or_else(|| {
            input("JOB_COMPLETION_INDEX is set but QSWEEP_SHARD_COUNT is not: give the number of shards, or --shard K/N".into())
        })?;
        if idx >= count {
            return Err(input(format!(
                "JOB_COMPLETION_INDEX {idx} >= QSWEEP_SHARD_COUNT {count}"
            )));
        }
        return Ok(Some(Shard {
            index: idx + 1,
            count,
        }));
    }
    Ok(None)
}

fn run(cli: Cli) -> Result<u8, Failure> {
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
            solver,
            quiet,
        } => {
            let solver = Solver::parse(&solver).expect("clap checked the value");
            let bytes = std::fs::read(&sweep).map_err(|e| {
                SpecError::new(
                    &sweep.display().to_string(),
                    "",
                    format!("cannot read: {e}"),
                )
            })?;
            let text = String::from_utf8_lossy(&bytes);
            let spec = DesignSpec::from_str(&text, &sweep.display().to_string())?;
            spec.validate(true)?;
            let grid = Grid::new(&spec, max_designs)?;
            let frontier = FrontierSpec::new(&spec, &grid)?;
            if frontier_only && frontier.is_none() {
                return Err(SpecError::new(
                    &spec.file,
                    "frontier",
                    "--frontier-only needs a [frontier] table",
                )
                .into());
            }
            let shard = match shard {
                Some(s) => Some(Shard::parse(&s).ok_or_else(|| Failure {
                    code: 2,
                    error: anyhow::anyhow!("--shard {s}: expected K/N with 1 <= K <= N"),
                })?),
                None => shard_from_env()?,
            };
            if dry_run {
                say(&grid.describe(&spec, shard.map(|s| (s.index, s.count))));
                return Ok(0);
            }
            if let Some(s) = shard
                && !quiet
            {
                eprintln!("qsweep: running shard {}/{}", s.index, s.count);
            }
            let cfg = RunConfig {
                out_dir: out.unwrap_or_else(|| PathBuf::from("results").join(&spec.name)),
                threads,
                force,
                resume,
                shard,
                solver,
            };
            ctrlc::set_handler(|| {
                if STOP.swap(true, Ordering::SeqCst) {
                    std::process::exit(130);
                }
            })
            .context("installing the Ctrl-C handler")
            .map_err(|error| Failure { code: 1, error })?;
            let bar = if quiet || !std::io::stderr().is_terminal() {
                ProgressBar::hidden()
            } else {
                let b = ProgressBar::with_draw_target(Some(0), ProgressDrawTarget::stderr());
                b.set_style(
                    ProgressStyle::with_template(
                        "{pos}/{len} designs [{bar:30}] {per_sec} ETA {eta}",
                    )
                    .expect("valid template")
                    .progress_chars("=> "),
                );
                b
            };
            let prep = prepare(&spec, &grid)?;
            if !frontier_only {
                let summary = run_sweep(&spec, &bytes, &grid, &prep, &cfg, &Bar(bar), &STOP)?;
                if !quiet {
                    let counts: Vec<String> = summary
                        .counts
                        .iter()
                        .map(|(s, n)| format!("{n} {s}"))
                        .collect();
                    let now = summary.finished - summary.resumed_from;
                    sayln!(
                        "{}: {} of {} designs ({}), {} feasible; {} solved now in {:.2} s ({:.0} designs/s, {} threads)",
                        spec.name,
                        summary.finished,
                        summary.total,
                        counts.join(", "),
                        summary.feasible,
                        now,
                        summary.wall_seconds,
                        now as f64 / summary.wall_seconds.max(1e-9),
                        summary.threads
                    );
                    sayln!(
                        "  wrote {} and {}",
                        summary.csv.display(),
                        summary.json.display()
                    );
                }
                if summary.interrupted {
                    eprintln!(
                        "qsweep: interrupted after {} of {} designs; continue with --resume",
                        summary.finished, summary.total
                    );
                    return Ok(130);
                }
            }
            if let Some(fs) = frontier {
                if shard.is_some() {
                    if !quiet {
                        eprintln!(
                            "qsweep: a shard does not compute the frontier; run with --frontier-only once"
                        );
                    }
                    return Ok(0);
                }
                let f = run_frontier(
                    &spec,
                    &grid,
                    &prep,
                    &fs,
                    &cfg,
                    force || resume || !frontier_only,
                )?;
                let counts: Vec<String> = f
                    .counts
                    .iter()
                    .map(|(v, n)| format!("{n} {}", v.as_str()))
                    .collect();
                let info = serde_json::json!({
                    "minimize": fs.name(&grid),
                    "combinations": f.rows,
                    "verdicts": f.counts.iter().map(|(v, n)| (v.as_str().to_string(), serde_json::json!(n))).collect::<serde_json::Map<_, _>>(),
                    "lps": f.lps,
                    "grid_lps": f.grid_lps,
                    "lp_ratio": f.lps as f64 / f.grid_lps.max(1) as f64,
                    "resolved_grid_lps": f.resolved_grid_lps,
                    "lp_ratio_resolved": f.lps as f64 / f.resolved_grid_lps.max(1) as f64,
                    "limit_lps": f.limit_lps,
                    "wall_time_s": f.wall_seconds,
                });
                add_to_run_json(&cfg.out_dir.join("run.json"), &spec, &bytes, info)?;
                if !quiet {
                    sayln!(
                        "  frontier of {} over {} combinations: {}; {} design LPs ({:.0} % of the {} of the full grid) and {} at m = m* (gamma_limit, limit frontier) in {:.2} s",
                        fs.name(&grid),
                        f.rows,
                        counts.join(", "),
                        f.lps,
                        100.0 * f.lps as f64 / f.grid_lps.max(1) as f64,
                        f.grid_lps,
                        f.limit_lps,
                        f.wall_seconds
                    );
                    sayln!("  wrote {}", f.csv.display());
                }
            }
            if shard.is_none() {
                // pictures of what was just written; a failure here is a bug
                // in the plots, not in the results: warn, keep exit 0
                let opts = PlotOptions {
                    skip_frontier: spec.frontier.is_none(),
                    skip_heatmap: frontier_only,
                    lenient: true,
                    ..PlotOptions::default()
                };
                match plot_dir(&cfg.out_dir, &cfg.out_dir, &opts) {
                    Ok(files) if !quiet && !files.is_empty() => {
                        let names: Vec<String> =
                            files.iter().map(|f| f.display().to_string()).collect();
                        sayln!("  wrote {}", names.join(", "));
                    }
                    Ok(_) => {}
                    Err(e) => eprintln!("qsweep: warning: plots not drawn: {e}"),
                }
            }
            Ok(0)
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
                    v.trim()
                        .parse::<f64>()
                        .ok()
                        .map(|v| (k.trim().to_string(), v))
                });
                match parsed {
                    Some(p) => opts.heat.at.push(p),
                    None => {
                        return Err(Failure {
                            code: 2,
                            error: anyhow::anyhow!("--at: expected AXIS=NUMBER, got \"{a}\""),
                        });
                    }
                }
            }
            let out = out.unwrap_or_else(|| dir.clone());
            let files = plot_dir(&dir, &out, &opts)?;
            let names: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
            sayln!("wrote {}", names.join(", "));
            Ok(0)
        }
        Command::Plan { sweep, max_designs } => {
            let spec = DesignSpec::from_file(&sweep)?;
            spec.validate(true)?;
            let grid = Grid::new(&spec, max_designs)?;
            say(&grid.describe(&spec, None));
            Ok(0)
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
                sayln!("{f}");
            }
            if c.findings.len() > 100 {
                sayln!("... and {} more", c.findings.len() - 100);
            }
            if c.regressed() {
                sayln!(
                    "REGRESSION: {} findings over {} {kind} rows (rtol {rtol}, atol {atol})",
                    c.findings.len(),
                    c.rows_compared
                );
                Ok(1)
            } else {
                sayln!(
                    "ok: {} {kind} rows agree (rtol {rtol}, atol {atol}), monotone",
                    c.rows_compared
                );
                Ok(0)
            }
        }
        Command::Merge { dirs, out, force } => {
            let out = out.unwrap_or_else(|| dirs[0].clone());
            let s = merge(&dirs, &out, force)?;
            sayln!(
                "merged {} parts, {} designs into {}",
                s.parts,
                s.rows,
                s.csv.display()
            );
            Ok(0)
        }
        Command::Design {
            sweep,
            set,
            out,
            solver,
            quiet,
        } => {
            let solver = Solver::parse(&solver).expect("clap checked the value");
            let mut spec = DesignSpec::from_file(&sweep)?;
            for kv in &set {
                let (k, v) = kv.split_once('=').ok_or_else(|| {
                    SpecError::new(&spec.file, format!("--set {kv}"), "expected KEY=VALUE")
                })?;
                spec.set(k.trim(), &parse_set_value(v.trim()))?;
            }
            let dir =
                out.unwrap_or_else(|| PathBuf::from("results").join(&spec.name).join("design"));
            let outcome = DesignOutcome::compute(spec, solver)?;
            let written = outcome.write(&dir)?;
            if !quiet {
                say(&outcome.human_summary());
                let names: Vec<String> = written
                    .iter()
                    .map(|p| p.strip_prefix(&dir).unwrap_or(p).display().to_string())
                    .collect();
                sayln!("  wrote {} into {}", names.join(", "), dir.display());
            }
            Ok(0)
        }
    }
}
