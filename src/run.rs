//! Running one scenario and writing its outputs.

use std::path::{Path, PathBuf};

use sans_engine::{EngineError, Scenario, Simulation};
use sans_metrics::{Accumulator, Metrics};
use sans_record::{MetricsFile, RecordError, SamplesCsv, write_metrics_json};

/// Why a run produced no complete outputs.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The simulation failed (non-finite state, interrupted).
    #[error("run failed: {0}")]
    Engine(#[from] EngineError),
    /// An output could not be written.
    #[error(transparent)]
    Record(#[from] RecordError),
}

/// What a run wrote.
#[derive(Debug, Clone)]
pub struct RunOutput {
    /// The run's metrics.
    pub metrics: Metrics,
    /// The files written.
    pub files: Vec<PathBuf>,
}

/// How a run records.
#[derive(Debug, Clone, Copy)]
pub struct RecordOptions {
    /// Keep every `every`-th sample in what is written (never in what metrics see).
    pub every: usize,
}

impl Default for RecordOptions {
    fn default() -> Self {
        Self { every: 1 }
    }
}

/// Runs the scenario, writing `samples.csv` and `metrics.json` into `dir` (which must exist).
pub fn run_to_dir(scenario: &Scenario, dir: &Path, options: RecordOptions) -> Result<RunOutput, RunError> {
    let samples_path = dir.join("samples.csv");
    let mut samples = SamplesCsv::create(&samples_path, options.every)?;
    let mut metrics = Accumulator::new(scenario);
    Simulation::new(scenario).run(&mut (&mut metrics, &mut samples))?;
    samples.finish()?;
    let metrics = metrics.finish();
    let metrics_path = dir.join("metrics.json");
    write_metrics_json(
        &metrics_path,
        &MetricsFile { scenario: &scenario.name, seed: scenario.seed, sans_version: crate::VERSION, metrics: &metrics },
    )?;
    Ok(RunOutput { metrics, files: vec![samples_path, metrics_path] })
}

/// Runs the scenario keeping nothing but its metrics.
pub fn metrics_only(scenario: &Scenario) -> Result<Metrics, EngineError> {
    let mut metrics = Accumulator::new(scenario);
    Simulation::new(scenario).run(&mut metrics)?;
    Ok(metrics.finish())
}
