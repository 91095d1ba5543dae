use std::path::PathBuf;

use clap::Args;
use sans::Scenario;
use sans::engine::ErrorKind;
use sans::record::live::{LiveOptions, LiveServer};
use sans::run::{Record, RunError, RunOptions};

use super::Failure;
use super::output;

/// `sans run SCENARIO [--out DIR] [--force] ...`.
// Each flag is its own command-line switch; clap wants them as plain bools.
#[allow(clippy::struct_excessive_bools)]
#[derive(Debug, Args)]
pub struct RunArgs {
    /// The scenario file.
    scenario: PathBuf,
    /// Output folder (default: out/<name>-<YYYYmmdd-HHMMSS>/).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Replace --out if it exists and is not empty.
    #[arg(long)]
    force: bool,
    /// What to write besides metrics.json: `every=K` keeps every K-th sample in
    /// samples.csv and run.mcap (the metrics always see every sample), `none` neither.
    #[arg(long, default_value = "every=1", value_name = "every=K|none")]
    record: Record,
    /// Also draw trajectories.png, values.png and run.gif (as `sans plot` does).
    #[arg(long)]
    plot: bool,
    /// Serve the run live over Foxglove's WebSocket protocol on 127.0.0.1 (open
    /// Foxglove, "Open connection", ws://127.0.0.1:PORT); waits for a client first.
    #[arg(long)]
    live: bool,
    /// Port of the live server.
    #[arg(long, default_value_t = 8765, requires = "live")]
    live_port: u16,
    /// Simulated seconds per wall-clock second when live (1 = real time).
    #[arg(long, default_value_t = 1.0, requires = "live")]
    live_speed: f64,
    /// Start the live run at once instead of waiting for a client to subscribe.
    #[arg(long, requires = "live")]
    no_wait: bool,
    /// Worker threads (default: all cores); results are the same for any number.
    #[arg(long)]
    threads: Option<usize>,
    /// Print each stage's time (and the observers', in `observe`), one line a stage.
    #[arg(long)]
    profile: bool,
}

pub fn run(args: &RunArgs) -> Result<(), Failure> {
    let scenario = Scenario::load(&args.scenario).map_err(|e| Failure::Input(e.to_string()))?;
    // Every flag is checked before the output folder is touched (`--force` replaces it).
    if !(args.live_speed.is_finite() && (1e-6..=1e6).contains(&args.live_speed)) {
        return Err(Failure::Input(format!(
            "--live-speed must be a number from 1e-6 to 1e6 (times real time), found {}",
            args.live_speed
        )));
    }
    if args.plot && args.record == Record::None {
        return Err(Failure::Input("--plot needs the samples: drop --record none".to_string()));
    }
    if let Some(n) = args.threads {
        sans::engine::check_thread_count(n).map_err(|e| Failure::Input(format!("--threads: {e}")))?;
    }
    let checked = sans::engine::resources::check_keeping_start(&scenario)
        .map_err(|e| Failure::Input(format!("{}: {e}", args.scenario.display())))?;
    let dir = output::prepare(args.out.as_deref(), &scenario.name, args.force)?;
    let mut live = if args.live {
        let every = match args.record {
            Record::Every(k) => k,
            Record::None => 1,
        };
        let options =
            LiveOptions { port: args.live_port, speed: args.live_speed, wait_for_client: !args.no_wait, every };
        let server = LiveServer::start(&scenario, options, |port| {
            println!("serving live on ws://127.0.0.1:{port} (Foxglove: Open connection > Foxglove WebSocket)");
            if !args.no_wait {
                println!("waiting for a client to subscribe to /robots ...");
            }
        })
        .map_err(|e| Failure::Input(e.to_string()))?;
        Some(server)
    } else {
        None
    };
    let job = || {
        // The swarm was checked to fit above, before the folder was made.
        let options = RunOptions::new().out(&dir).record(args.record).profile(args.profile).checked(checked);
        match live.as_mut() {
            Some(server) => sans::run::run(&scenario, options.observer(server)),
            None => sans::run::run(&scenario, options),
        }
    };
    let result = match args.threads {
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map_err(|e| Failure::Input(format!("cannot start {n} threads: {e}")))?
            .install(job),
        None => job(),
    };
    if let Some(server) = live {
        server.stop();
    }
    match result {
        Ok(out) => {
            print!("{}", output::metrics_table(&out.metrics));
            if let Some(profile) = &out.profile {
                println!("stage times ({} steps):\n{profile}", scenario.steps());
            }
            let mut files = out.files;
            if args.plot {
                files.extend(
                    sans::record::plot::plot_run(&scenario, &dir, &dir).map_err(|e| Failure::Run(e.to_string()))?,
                );
            }
            println!("wrote {}", dir.display());
            for f in &files {
                println!("  {}", f.display());
            }
            Ok(())
        }
        Err(RunError::Engine(e)) if e.kind() != ErrorKind::Output => {
            Err(Failure::Run(format!("{}: {e} (partial outputs in {})", args.scenario.display(), dir.display())))
        }
        Err(e) => Err(Failure::of(e.kind(), e.to_string())),
    }
}
