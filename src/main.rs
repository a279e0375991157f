//! The `qsweep` binary: parses the command line, calls the library, maps
//! errors to exit codes (2: bad input, 1: any other failure).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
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
    /// Solve and verify the base design of a sweep file in full detail.
    ///
    /// Writes summary.json, responses.csv and controller.json into the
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
        /// Print nothing on success.
        #[arg(long, short)]
        quiet: bool,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("qsweep: error: {e}");
            match e {
                DesignError::Spec(_) => ExitCode::from(2),
                DesignError::Io { .. } => ExitCode::from(1),
            }
        }
    }
}

fn run(cli: Cli) -> Result<(), DesignError> {
    match cli.command {
        Command::Design {
            sweep,
            set,
            out,
            quiet,
        } => {
            let mut spec = DesignSpec::from_file(&sweep)?;
            for kv in &set {
                let (k, v) = kv.split_once('=').ok_or_else(|| {
                    SpecError::new(&spec.file, format!("--set {kv}"), "expected KEY=VALUE")
                })?;
                spec.set(k.trim(), &parse_set_value(v.trim()))?;
            }
            let dir =
                out.unwrap_or_else(|| PathBuf::from("results").join(&spec.name).join("design"));
            let outcome = DesignOutcome::compute(spec)?;
            let written = outcome.write(&dir)?;
            if !quiet {
                print!("{}", outcome.human_summary());
                let names: Vec<String> = written
                    .iter()
                    .filter_map(|p| p.file_name().map(|f| f.to_string_lossy().into_owned()))
                    .collect();
                println!("  wrote {} into {}", names.join(", "), dir.display());
            }
            Ok(())
        }
    }
}
