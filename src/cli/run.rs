use std::path::PathBuf;

use clap::Args;
use sans::Scenario;
use sans::run::{Record, RunError, run_to_dir};

use super::Failure;
use super::output;

/// `sans run SCENARIO [--out DIR] [--force]`.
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
    /// Worker threads (default: all cores); results are the same for any number.
    #[arg(long)]
    threads: Option<usize>,
}

pub fn run(args: &RunArgs) -> Result<(), Failure> {
    let scenario = Scenario::load(&args.scenario).map_err(|e| Failure::Input(e.to_string()))?;
    let dir = output::prepare(args.out.as_deref(), &scenario.name, args.force)?;
    let job = || run_to_dir(&scenario, &dir, args.record);
    let result = match args.threads {
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n.max(1))
            .build()
            .map_err(|e| Failure::Input(format!("cannot start {n} threads: {e}")))?
            .install(job),
        None => job(),
    };
    match result {
        Ok(out) => {
            print!("{}", output::metrics_table(&out.metrics));
            println!("wrote {}", dir.display());
            for f in &out.files {
                println!("  {}", f.display());
            }
            Ok(())
        }
        Err(RunError::Engine(e)) => {
            Err(Failure::Run(format!("{}: {e} (partial outputs in {})", args.scenario.display(), dir.display())))
        }
        Err(e @ RunError::Record(_)) => Err(Failure::Run(e.to_string())),
    }
}
