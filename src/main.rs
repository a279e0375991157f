//! The `qsweep` binary: parses the command line ([`cli`]), hands typed
//! requests to the library, prints what comes back, and maps errors to exit
//! codes ([`Exit`]). Ctrl-C and SIGTERM raise the library's cancel flag.

mod cli;

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};

use clap::Parser;
use cli::{Cli, Command, DesignArgs, RunArgs};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use qsweep::app::design::DesignOutcome;
use qsweep::app::design::from::{RowDesign, RunRow};
use qsweep::app::plot::plot_dir;
use qsweep::app::run::{RunOptions, RunRequest, run_pipeline};
use qsweep::batch::compare::compare_with;
use qsweep::batch::merge::merge;
use qsweep::batch::progress::Progress;
use qsweep::batch::runner::Shard;
use qsweep::error::Error;
use qsweep::plot::PlotOptions;
use qsweep::spec::DesignSpec;

/// Raised by Ctrl-C or SIGTERM; polled by the run between batches and
/// bisection steps.
static STOP: AtomicBool = AtomicBool::new(false);

/// The exit codes of a command that returns; an error exits with
/// [`Error::exit_code`] (1 a failure such as I/O, 2 bad input: a one-line
/// error naming the file and the key).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Exit {
    /// Done (a failed LP is a row status, not a failure).
    Success = 0,
    /// `compare` found a regression.
    Failure = 1,
    /// Stopped by Ctrl-C or SIGTERM; `--resume` continues.
    Interrupted = 130,
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(code) => ExitCode::from(code as u8),
        Err(e) => {
            eprintln!("qsweep: error: {}", chain(&e));
            ExitCode::from(e.exit_code())
        }
    }
}

/// An error and its sources, `error: source: source`.
fn chain(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut source = e.source();
    while let Some(c) = source {
        s.push_str(": ");
        s.push_str(&c.to_string());
        source = c.source();
    }
    s
}

/// Writes to stdout, ignoring a closed pipe (`qsweep ... | head`).
fn say(text: &str) {
    use std::io::Write;
    let _ = std::io::stdout().write_all(text.as_bytes());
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
            ProgressStyle::with_template("{pos}/{len} designs [{bar:30}] {rate} ETA {eta}")
                .expect("valid template")
                .with_key(
                    "rate",
                    |s: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
                        let _ = w.write_fmt(format_args!("{:.0} designs/s", s.per_sec()));
                    },
                )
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

fn run_command(args: RunArgs) -> Result<Exit, Error> {
    let mut options = args.options();
    options.shard = match args.shard {
        Some(s) => Some(s),
        None => Shard::from_env(&|k| std::env::var(k).ok())?,
    };
    let req = RunRequest::load(&args.sweep, options)?;
    if args.dry_run {
        say(&req.plan());
        return Ok(Exit::Success);
    }
    let quiet = args.quiet;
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
    .map_err(|e| Error::Other(format!("cannot handle Ctrl-C: {e}")))?;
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

fn design_command(args: DesignArgs) -> Result<Exit, Error> {
    let (mut spec, solver, source, default_dir) = match (&args.from, &args.sweep) {
        (Some(dir), _) => {
            let (row, sub) = match (args.id, args.frontier_row) {
                (Some(id), _) => (RunRow::Design(id), format!("design-{id}")),
                (None, Some(k)) => (RunRow::Frontier(k), format!("frontier-row-{k}")),
                (None, None) => unreachable!("clap requires --id or --frontier-row with --from"),
            };
            let row = RowDesign::load(dir, row)?;
            (row.spec, row.solver, Some(row.source), dir.join(sub))
        }
        (None, Some(sweep)) => {
            let spec = DesignSpec::from_file(sweep)?;
            let dir = PathBuf::from("results").join(&spec.name).join("design");
            (spec, None, None, dir)
        }
        (None, None) => unreachable!("clap requires a sweep file or --from"),
    };
    spec.set_all(&args.set)?;
    let dir = args.out.unwrap_or(default_dir);
    refuse_a_full_folder(&dir, args.force)?;
    let solver = args.solver.or(solver).unwrap_or_default();
    let mut outcome = DesignOutcome::compute(spec, solver)?;
    outcome.source = source;
    let written = outcome.write(&dir)?;
    if !args.quiet {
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

/// A design's output folder that already holds files is refused without
/// `--force`, as `run` refuses a run directory.
fn refuse_a_full_folder(dir: &std::path::Path, force: bool) -> Result<(), Error> {
    let full = std::fs::read_dir(dir).is_ok_and(|mut d| d.next().is_some());
    if full && !force {
        return Err(qsweep::app::design::DesignError::Exists(format!(
            "{} already holds files (an earlier design?): pass --force to overwrite it, or --out another folder",
            dir.display()
        ))
        .into());
    }
    Ok(())
}

fn run(cli: Cli) -> Result<Exit, Error> {
    match cli.command {
        Command::Run(args) => run_command(args),
        Command::Plan { sweep, max_designs } => {
            let options = RunOptions {
                max_designs,
                ..RunOptions::default()
            };
            say(&RunRequest::load(&sweep, options)?.plan());
            Ok(Exit::Success)
        }
        Command::Merge { dirs, out, force } => {
            let s = merge(&dirs, out.as_ref().unwrap_or(&dirs[0]), force)?;
            say(&format!("{s}\n"));
            Ok(Exit::Success)
        }
        Command::Compare {
            baseline,
            new,
            rtol,
            atol,
            ignore_controller,
        } => {
            let c = compare_with(&baseline, &new, rtol, atol, !ignore_controller)?;
            say(&c.report(rtol, atol));
            Ok(if c.regressed() {
                Exit::Failure
            } else {
                Exit::Success
            })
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
            (opts.frontier.x, opts.frontier.series) = (x, series);
            (opts.heat.x, opts.heat.y) = (heat_x, heat_y);
            opts.hold_at(&at)?;
            let files = plot_dir(&dir, out.as_ref().unwrap_or(&dir), &opts)?;
            let names: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
            say(&format!("wrote {}\n", names.join(", ")));
            Ok(Exit::Success)
        }
        Command::Design(args) => design_command(args),
        Command::Summary { dir } => {
            say(&qsweep::app::summary::summarize(&dir)?);
            Ok(Exit::Success)
        }
    }
}
