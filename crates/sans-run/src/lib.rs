//! SANS's drive loop: one scenario run to its end, every sample handed to its metrics
//! ([`sans_metrics::Accumulator`]), the recorders it asks for (`samples.csv`,
//! `run.mcap`, [`sans_record`]) and any other [`Observer`] (a live server).
//!
//! The step itself is [`Simulation::step`] (sans-engine); this crate decides what
//! watches it and what is written: `scenario.toml`, then the samples and the recording
//! as [`Record`] says, then `metrics.json`, each under a `.partial` name until complete
//! ([`sans_record::files`]). `sans run`, every run of a sweep and Python's `sans.run`
//! with `out` come through [`run_to_dir`] and its variants; [`metrics_only`] keeps
//! nothing but the metrics.
//!
//! ```
//! let scenario = sans_engine::Scenario::load("../../scenarios/find_max_source.toml".as_ref()).unwrap();
//! let metrics = sans_run::metrics_only(&scenario).unwrap();
//! assert_eq!(metrics.success, Some(true));
//! ```

use std::path::{Path, PathBuf};

use sans_engine::{EngineError, Held, Observer, Scenario, Simulation};
use sans_metrics::{Accumulator, Metrics};
use sans_record::files::{partial, publish};
use sans_record::{McapRecorder, MetricsFile, MissionCsv, RecordError, SamplesCsv, write_metrics_json};

/// Why a run produced no complete outputs.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The simulation failed (non-finite state, interrupted).
    #[error("run failed: {0}")]
    Engine(#[from] EngineError),
    /// An output could not be written.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// The samples' source failed (a testbed's loop: `sans drive`).
    #[error(transparent)]
    Source(Box<dyn std::error::Error + Send + Sync>),
}

/// What a run wrote.
#[derive(Debug, Clone)]
pub struct RunOutput {
    /// The run's metrics.
    pub metrics: Metrics,
    /// The files written.
    pub files: Vec<PathBuf>,
}

/// What a run writes besides its metrics.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Record {
    /// Only `metrics.json` (and the scenario).
    None,
    /// `samples.csv` and `run.mcap` with every `K`-th sample (`K >= 1`); the metrics
    /// always see every sample.
    Every(usize),
}

impl Default for Record {
    fn default() -> Self {
        Record::Every(1)
    }
}

impl std::str::FromStr for Record {
    type Err = String;

    /// `none`, or `every=K` with `K` a whole number of at least 1.
    fn from_str(s: &str) -> Result<Self, String> {
        if s == "none" {
            return Ok(Record::None);
        }
        match s.strip_prefix("every=").map(str::parse::<usize>) {
            Some(Ok(k)) if k >= 1 => Ok(Record::Every(k)),
            _ => Err(format!("expected `none` or `every=K` with K a whole number of at least 1, found `{s}`")),
        }
    }
}

/// Runs the scenario, writing into `dir` (which must exist): `scenario.toml` (the run
/// as a standalone file), `samples.csv` and `run.mcap` as `record` says, a mission's
/// `mission.csv`, `metrics.json`.
pub fn run_to_dir(scenario: &Scenario, dir: &Path, record: Record) -> Result<RunOutput, RunError> {
    run_to_dir_observed(scenario, dir, record, &mut ())
}

/// Like [`run_to_dir`], also handing every sample to `extra` (a live server).
pub fn run_to_dir_observed(
    scenario: &Scenario,
    dir: &Path,
    record: Record,
    extra: &mut dyn Observer,
) -> Result<RunOutput, RunError> {
    run_in(scenario, dir, record, extra, None)
}

/// Like [`run_to_dir`], stopping with [`EngineError::Interrupted`] once `stop` is set
/// (the files of a run stopped early are left `.partial`).
pub fn run_to_dir_until(
    scenario: &Scenario,
    dir: &Path,
    record: Record,
    stop: Option<&std::sync::atomic::AtomicBool>,
) -> Result<RunOutput, RunError> {
    run_in(scenario, dir, record, &mut (), stop)
}

/// The simulation of `scenario`, stopping once `stop` is set.
fn simulation<'s>(scenario: &'s Scenario, stop: Option<&'s std::sync::atomic::AtomicBool>) -> Simulation<'s> {
    let sim = Simulation::new(scenario);
    match stop {
        Some(flag) => sim.with_stop_flag(flag),
        None => sim,
    }
}

/// The drive loop: checks what the run needs, then runs it into `dir`, every sample
/// handed to the metrics, the recorders `record` asks for and `extra`.
fn run_in(
    scenario: &Scenario,
    dir: &Path,
    record: Record,
    extra: &mut dyn Observer,
    stop: Option<&std::sync::atomic::AtomicBool>,
) -> Result<RunOutput, RunError> {
    sans_engine::resources::check(scenario).map_err(EngineError::TooLarge)?;
    record_into(scenario, dir, record, extra, |observer| {
        simulation(scenario, stop).run(observer).map(drop).map_err(RunError::Engine)
    })
}

/// Writes a run folder as [`run_to_dir`] does (`scenario.toml`, `samples.csv` and
/// `run.mcap` as `record` says, `metrics.json`) from samples that `source` hands to
/// the observer it is given: a simulation's, or a testbed's (`sans drive`).
pub fn record_into(
    scenario: &Scenario,
    dir: &Path,
    record: Record,
    extra: &mut dyn Observer,
    source: impl FnOnce(&mut dyn Observer) -> Result<(), RunError>,
) -> Result<RunOutput, RunError> {
    let mut folder = RunFolder::create(scenario, dir, record)?;
    source(&mut (&mut folder, extra))?;
    folder.finish()
}

/// A run folder being written, sample by sample: `scenario.toml` at once, then every
/// sample handed to the metrics, the recorders [`Record`] asks for and a mission's
/// `mission.csv` ([`Observer`]), then `metrics.json` and the files under their names
/// ([`RunFolder::finish`]). [`record_into`] is one; a loop that cannot be a closure (a
/// ROS 2 node's timer, through Python's `sans.Controller(..., out=DIR)`) keeps one.
pub struct RunFolder<'s> {
    dir: PathBuf,
    name: String,
    seed: u64,
    files: Vec<PathBuf>,
    metrics: Accumulator,
    recorders: Option<(SamplesCsv, McapRecorder<'s>)>,
    mission: Option<MissionCsv<'s>>,
}

impl<'s> RunFolder<'s> {
    /// Starts the run folder of `scenario` (borrowed, or shared) in `dir` (which must
    /// exist).
    ///
    /// # Errors
    /// An output that could not be written.
    pub fn create(scenario: impl Into<Held<'s>>, dir: &Path, record: Record) -> Result<Self, RunError> {
        let scenario: Held<'s> = scenario.into();
        let scenario_path = dir.join("scenario.toml");
        // A recording thinned to every k-th sample says how to repeat it.
        let note = match record {
            Record::Every(k) if k > 1 => format!(
                "# samples.csv and run.mcap keep every {k}th sample: `sans run scenario.toml --record every={k}` records the same samples\n"
            ),
            _ => String::new(),
        };
        std::fs::write(&scenario_path, note + &scenario.to_standalone_toml())
            .map_err(|e| RecordError::writing(&scenario_path, e))?;
        let is_mission = !scenario.mission.is_empty();
        let mission =
            is_mission.then(|| MissionCsv::create(&partial(&dir.join("mission.csv")), scenario.clone())).transpose()?;
        let recorders = match record {
            Record::None => None,
            Record::Every(every) => Some((
                SamplesCsv::create_for(&partial(&dir.join("samples.csv")), every, is_mission)?,
                McapRecorder::create(&partial(&dir.join("run.mcap")), scenario.clone(), every)?,
            )),
        };
        Ok(RunFolder {
            dir: dir.to_path_buf(),
            name: scenario.name.clone(),
            seed: scenario.seed,
            files: vec![scenario_path],
            metrics: Accumulator::new(&scenario),
            recorders,
            mission,
        })
    }

    /// The metrics so far, the files finished and put under their names, and
    /// `metrics.json` written.
    ///
    /// # Errors
    /// A metric that is not finite, or an output that could not be written.
    pub fn finish(self) -> Result<RunOutput, RunError> {
        let RunFolder { dir, name, seed, mut files, metrics, recorders, mission } = self;
        let metrics = metrics.finish().check_finite()?;
        if let Some((samples, mcap)) = recorders {
            samples.finish()?;
            mcap.finish(&metrics)?;
            files.push(publish(&dir.join("samples.csv"))?);
            files.push(publish(&dir.join("run.mcap"))?);
        }
        if let Some(m) = mission {
            m.finish()?;
            files.push(publish(&dir.join("mission.csv"))?);
        }
        let metrics_path = dir.join("metrics.json");
        write_metrics_json(
            &partial(&metrics_path),
            &MetricsFile { scenario: &name, seed, sans_version: env!("CARGO_PKG_VERSION"), metrics: &metrics },
        )?;
        files.push(publish(&metrics_path)?);
        Ok(RunOutput { metrics, files })
    }
}

impl Observer for RunFolder<'_> {
    fn observe(&mut self, s: &sans_engine::Sample<'_>) {
        self.metrics.observe(s);
        if let Some((samples, mcap)) = &mut self.recorders {
            samples.observe(s);
            mcap.observe(s);
        }
        self.mission.observe(s);
    }

    fn wants_gradients(&self) -> bool {
        self.metrics.wants_gradients()
            || self.recorders.as_ref().is_some_and(|(a, b)| a.wants_gradients() || b.wants_gradients())
            || self.mission.wants_gradients()
    }

    fn wants_samples(&self) -> bool {
        self.metrics.wants_samples()
            || self.recorders.as_ref().is_some_and(|(a, b)| a.wants_samples() || b.wants_samples())
            || self.mission.wants_samples()
    }
}

/// Runs the scenario keeping nothing but its metrics.
pub fn metrics_only(scenario: &Scenario) -> Result<Metrics, EngineError> {
    metrics_until(scenario, None)
}

/// Like [`metrics_only`], stopping with [`EngineError::Interrupted`] once `stop` is set.
pub fn metrics_until(
    scenario: &Scenario,
    stop: Option<&std::sync::atomic::AtomicBool>,
) -> Result<Metrics, EngineError> {
    sans_engine::resources::check(scenario).map_err(EngineError::TooLarge)?;
    let mut metrics = Accumulator::new(scenario);
    simulation(scenario, stop).run(&mut metrics)?;
    metrics.finish().check_finite()
}
