//! `sans drive SCENARIO --endpoint tcp/127.0.0.1:7447`: the scenario's behaviours drive
//! real robots through ROS 2 over Zenoh (testbed mode; `sans_testbed::drive`).

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use clap::Args;
use sans::Scenario;
use sans::behavior::Registry;
use sans::engine::ControlError;
use sans::run::{Record, RunError, record_into};
use sans_testbed::drive::{DriveError, DriveOptions, DriveReport, drive as drive_loop};

use super::Failure;
use super::output;

/// `sans drive SCENARIO --endpoint E [--duration S] [--rate HZ] [--out DIR] [--force]`.
#[derive(Debug, Args)]
pub struct DriveArgs {
    /// The scenario file; its `[testbed]` table names the robots and their topics.
    scenario: PathBuf,
    /// The Zenoh router to connect to (ROS 2's `rmw_zenohd`, or `python -m sans.testbed`).
    #[arg(long, default_value = "tcp/127.0.0.1:7447")]
    endpoint: String,
    /// How long to drive, seconds (default: the scenario's duration).
    #[arg(long)]
    duration: Option<f64>,
    /// The control rate, Hz (default: the `[testbed]` rate, else one step per `dt_s`).
    #[arg(long)]
    rate: Option<f64>,
    /// Output folder (default: out/<name>-<YYYYmmdd-HHMMSS>/).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Replace --out if it exists and is not empty.
    #[arg(long)]
    force: bool,
    /// How long to wait for the endpoint, seconds.
    #[arg(long, default_value_t = 30.0)]
    wait: f64,
}

/// The scenario with the drive's duration and rate: the control period is its `dt_s`.
fn scenario(args: &DriveArgs) -> Result<Scenario, Failure> {
    let input = |e: &dyn std::fmt::Display| Failure::Input(e.to_string());
    let first = Scenario::load(&args.scenario).map_err(|e| input(&e))?;
    if first.testbed.is_none() {
        return Err(Failure::Input(DriveError::NoTestbed(args.scenario.display().to_string()).to_string()));
    }
    for (flag, v) in [("--duration", args.duration), ("--rate", args.rate)] {
        if let Some(v) = v
            && !(v.is_finite() && v > 0.0)
        {
            return Err(Failure::Input(format!("{flag} must be a number greater than 0, found {v}")));
        }
    }
    first.at_control_rate(args.rate, args.duration, &Registry::builtin()).map_err(|e| input(&e))
}

pub fn drive(args: &DriveArgs) -> Result<(), Failure> {
    if !(args.wait.is_finite() && args.wait >= 0.0) {
        return Err(Failure::Input(format!("--wait must be a number of 0 or more, found {}", args.wait)));
    }
    if let Some(problem) = sans_testbed::drive::endpoint_problem(&args.endpoint) {
        return Err(Failure::Input(format!("--endpoint `{}`: {problem}", args.endpoint)));
    }
    let scenario = scenario(args)?;
    let dir = output::prepare(args.out.as_deref(), &scenario.name, args.force)?;
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    // Ctrl-C ends the loop at its next period; the loop then stops every robot.
    ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst))
        .map_err(|e| Failure::Input(format!("cannot catch Ctrl-C: {e}")))?;
    let options = DriveOptions { endpoint: args.endpoint.clone(), wait_s: args.wait, stop: Arc::clone(&stop) };
    let mut report = DriveReport::default();
    let out = record_into(&scenario, &dir, Record::Every(1), &mut (), |observer| {
        report = drive_loop(&scenario, &options, observer).map_err(|e| match e {
            DriveError::Control(ControlError::Engine(e)) => RunError::Engine(e),
            e => RunError::Source(Box::new(e)),
        })?;
        Ok(())
    });
    let out = match out {
        Ok(o) => o,
        Err(e @ RunError::Source(_)) => return Err(Failure::Input(e.to_string())),
        Err(e) => return Err(Failure::of(e.kind(), e.to_string())),
    };
    let r = &report;
    println!(
        "{}: {} control steps at {} Hz on {} ({} missed deadlines); dropped: {} stale robot-steps, {} malformed, {} unknown robot, {} without attachment, {} rejected, {} replayed, {} flooding; {} commands held to the speed limit{}",
        scenario.name,
        r.steps,
        scenario.testbed.as_ref().map_or(0.0, |t| t.rate_hz),
        args.endpoint,
        r.missed_deadlines,
        r.stale,
        r.malformed,
        r.unknown,
        r.unattached,
        r.rejected,
        r.replays,
        r.floods,
        r.limited,
        if stop.load(Ordering::SeqCst) { " (stopped by Ctrl-C)" } else { "" }
    );
    print!("{}", output::metrics_table(&out.metrics));
    println!("wrote {} (not reproducible: a drive run's samples are what the robots did)", dir.display());
    for f in &out.files {
        println!("  {}", f.display());
    }
    Ok(())
}
