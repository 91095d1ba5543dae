//! Command-line parsing and dispatch. Errors end here: one clear message on stderr,
//! exit status 1 for a failed run, 2 for unusable input, never a panic.

#[cfg(feature = "testbed")]
mod drive;
mod field;
mod output;
mod plot;
mod run;
mod studio;
mod sweep;
mod validate;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// SANS, the Swarm Adaptive Navigation Simulator.
///
/// Robots that know only their neighbours' positions and field readings find a
/// scalar field's extrema and follow its contours by stacking simple behaviours.
#[derive(Debug, Parser)]
#[command(name = "sans", version, about, long_about = None, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run one scenario: writes samples.csv and metrics.json, prints the metrics.
    Run(run::RunArgs),
    /// Run a Monte Carlo sweep: runs.csv, summary.csv, plots, recordings.
    Sweep(sweep::SweepArgs),
    /// Drive real robots with the scenario's behaviours through ROS 2 over Zenoh
    /// (testbed mode): poses and readings in, a body-frame Twist per robot out.
    #[cfg(feature = "testbed")]
    Drive(drive::DriveArgs),
    /// Join the outputs of `sans sweep --shard` into one sweep's outputs.
    Merge {
        /// The shard folders.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Where to write the merged outputs.
        #[arg(long)]
        out: PathBuf,
        /// Replace --out if it exists and is not empty.
        #[arg(long)]
        force: bool,
    },
    /// Draw a run folder's pictures: trajectories.png, values.png and run.gif.
    Plot {
        /// A folder `sans run` wrote (with scenario.toml and samples.csv).
        run_dir: PathBuf,
        /// Where to write the pictures (default: the run folder).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Check a scenario file (and the field it names), or a sweep file and its bases,
    /// without running anything.
    Validate {
        /// The scenario or sweep file.
        scenario: PathBuf,
    },
    /// Serve the studio, a page on 127.0.0.1 to set up, watch, replay and sweep runs.
    Studio(studio::StudioArgs),
    /// Inspect field files.
    Field {
        #[command(subcommand)]
        command: FieldCommand,
    },
}

#[derive(Debug, Subcommand)]
enum FieldCommand {
    /// Print a field's domain, its extrema and where they are.
    Info {
        /// The field file.
        field: PathBuf,
        /// The time, seconds: a field that changes in time is reported as it is then.
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
        at: f64,
    },
}

/// How a command failed, which decides the exit status.
pub enum Failure {
    /// Unusable input: nothing was run (exit 2).
    Input(String),
    /// The run started and failed (exit 1).
    Run(String),
    /// An output could not be written, a full disk say (exit 3): for a sweep, the runs
    /// not in its journal are redone by `--resume`.
    Output(String),
}

impl Failure {
    /// The failure of an error of `kind` (an interrupted run is a failed one).
    pub fn of(kind: sans::engine::ErrorKind, message: String) -> Failure {
        use sans::engine::ErrorKind;
        match kind {
            ErrorKind::Input => Failure::Input(message),
            ErrorKind::Run | ErrorKind::Interrupted => Failure::Run(message),
            ErrorKind::Output => Failure::Output(message),
        }
    }
}

pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run(args) => run::run(&args),
        Command::Sweep(args) => sweep::sweep(&args),
        #[cfg(feature = "testbed")]
        Command::Drive(args) => drive::drive(&args),
        Command::Merge { dirs, out, force } => sweep::merge(&dirs, &out, force),
        Command::Plot { run_dir, out } => plot::plot(&run_dir, out.as_deref()),
        Command::Validate { scenario } => validate::validate(&scenario),
        Command::Studio(args) => studio::studio(&args),
        Command::Field { command: FieldCommand::Info { field, at } } => field::info(&field, at),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Input(message)) => {
            eprintln!("error: {}", sans::config::one_line(&message));
            ExitCode::from(2)
        }
        Err(Failure::Run(message)) => {
            eprintln!("error: {}", sans::config::one_line(&message));
            ExitCode::from(1)
        }
        Err(Failure::Output(message)) => {
            eprintln!("error: {}", sans::config::one_line(&message));
            ExitCode::from(3)
        }
    }
}
