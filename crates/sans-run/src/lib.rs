//! SANS's drive loop: one scenario run to its end, every sample handed to its metrics
//! ([`sans_metrics::Accumulator`]), the recorders it asks for (`samples.csv`,
//! `run.mcap`, [`sans_record`]) and any other [`Observer`] (a live server).
//!
//! The step itself is [`Simulation::step`] (sans-engine); this crate decides what
//! watches it and what is written: `scenario.toml`, then the samples and the recording
//! as [`Record`] says, then `metrics.json`, each under a `.partial` name until complete
//! ([`sans_record::files`]). `sans run`, every run of a sweep and Python's `sans.run`
//! come through [`run`] with their [`RunOptions`]; [`metrics_only`] is `run` keeping
//! nothing but the metrics, and [`record_into`] writes a folder from samples another
//! loop hands it (the testbed's).
//!
//! ```
//! let scenario = sans_engine::Scenario::load("../../scenarios/find_max_source.toml".as_ref()).unwrap();
//! let metrics = sans_run::metrics_only(&scenario).unwrap();
//! assert_eq!(metrics.success, Some(true));
//! ```

mod player;

use std::path::{Path, PathBuf};

use std::sync::atomic::AtomicBool;

use sans_engine::{
    EngineError, ErrorKind, Held, Observer, OutputError, Profile, Scenario, Schedule, Simulation, Source,
};
use sans_metrics::{Accumulator, Metrics};
use sans_record::files::{partial, publish};
use sans_record::{McapRecorder, MetricsFile, MissionCsv, RecordError, SamplesCsv, write_metrics_json};

pub use player::{Player, Snapshot};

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

impl RunError {
    /// What kind of failure this is (the CLI's exit status, a sweep's failed row or
    /// unwritten output, Python's exception class read it).
    #[must_use]
    pub fn kind(&self) -> ErrorKind {
        match self {
            RunError::Engine(e) => e.kind(),
            RunError::Record(_) => ErrorKind::Output,
            RunError::Source(_) => ErrorKind::Run,
        }
    }
}

/// What a run wrote.
#[derive(Debug, Clone)]
pub struct RunOutput {
    /// The run's metrics.
    pub metrics: Metrics,
    /// The files written.
    pub files: Vec<PathBuf>,
    /// Each stage's time, when [`RunOptions::profile`] asked for it.
    pub profile: Option<Profile>,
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

/// How to run a scenario: where its folder goes and what it keeps, who else watches
/// the samples, when to stop, whether to time the stages. [`run`] takes it.
///
/// ```
/// # let scenario = sans_engine::Scenario::load("../../scenarios/find_max_source.toml".as_ref()).unwrap();
/// let dir = tempfile::tempdir().unwrap();
/// let out = sans_run::run(&scenario, sans_run::RunOptions::new().out(dir.path()).record(sans_run::Record::Every(10)))
///     .unwrap();
/// assert!(out.files.iter().any(|f| f.ends_with("samples.csv")));
/// ```
#[derive(Default)]
pub struct RunOptions<'a> {
    out: Option<PathBuf>,
    record: Record,
    observers: Vec<&'a mut dyn Observer>,
    stop: Option<&'a AtomicBool>,
    profile: bool,
    schedule: Option<Schedule>,
    checked: Option<sans_engine::resources::Checked>,
}

impl<'a> RunOptions<'a> {
    /// A run that keeps its metrics and nothing else.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Writes the run folder into `dir` (which must exist): `scenario.toml`,
    /// `samples.csv` and `run.mcap` as [`RunOptions::record`] says, a mission's
    /// `mission.csv`, `metrics.json`.
    #[must_use]
    pub fn out(mut self, dir: impl Into<PathBuf>) -> Self {
        self.out = Some(dir.into());
        self
    }

    /// What the folder keeps besides `metrics.json` (default every sample).
    #[must_use]
    pub fn record(mut self, record: Record) -> Self {
        self.record = record;
        self
    }

    /// Also hands every sample to `observer` (a live server), after the run's own.
    #[must_use]
    pub fn observer(mut self, observer: &'a mut dyn Observer) -> Self {
        self.observers.push(observer);
        self
    }

    /// Stops with [`EngineError::Interrupted`] once `flag` is set (the files of a run
    /// stopped early are left `.partial`).
    #[must_use]
    pub fn stop(mut self, flag: Option<&'a AtomicBool>) -> Self {
        self.stop = flag;
        self
    }

    /// Times each stage ([`RunOutput::profile`]).
    #[must_use]
    pub fn profile(mut self, on: bool) -> Self {
        self.profile = on;
        self
    }

    /// Hands [`run`] the resource check that passed for this very scenario (the CLI
    /// checks before it makes the output folder), so that it neither checks again nor
    /// draws the start a second time.
    #[must_use]
    pub fn checked(mut self, checked: sans_engine::resources::Checked) -> Self {
        self.checked = Some(checked);
        self
    }

    /// Steps through `schedule` instead of the standard one (a stage of one's own).
    #[must_use]
    pub fn schedule(mut self, schedule: Schedule) -> Self {
        self.schedule = Some(schedule);
        self
    }
}

/// The one way to run a scenario to its end: checks what the run needs, then steps it,
/// every sample handed to its metrics, the folder's writers ([`RunOptions::out`]) and
/// the observers given, in that order; an output error stops it there.
///
/// ```
/// let scenario = sans_engine::Scenario::load("../../scenarios/find_max_source.toml".as_ref()).unwrap();
/// let out = sans_run::run(&scenario, sans_run::RunOptions::new()).unwrap();
/// assert_eq!(out.metrics.success, Some(true));
/// ```
pub fn run(scenario: &Scenario, options: RunOptions<'_>) -> Result<RunOutput, RunError> {
    let RunOptions { out, record, mut observers, stop, profile, schedule, checked } = options;
    let checked = match checked {
        Some(c) => c,
        None => sans_engine::resources::check_keeping_start(scenario).map_err(EngineError::TooLarge)?,
    };
    let mut sim = Simulation::checked(scenario, schedule.unwrap_or_default(), Source::Simulated, checked);
    if let Some(flag) = stop {
        sim = sim.with_stop_flag(flag);
    }
    if profile {
        sim = sim.with_profile();
    }
    let mut output = if let Some(dir) = out {
        record_into(scenario, &dir, record, &mut observers, |o| sim.run(o).map(drop).map_err(RunError::Engine))?
    } else {
        let mut metrics = Accumulator::new(scenario);
        sim.run(&mut (&mut metrics, &mut observers))?;
        RunOutput { metrics: metrics.finish().check_finite()?, files: Vec::new(), profile: None }
    };
    output.profile = sim.profile();
    Ok(output)
}

/// Runs the scenario keeping nothing but its metrics: `run(scenario, RunOptions::new())`.
pub fn metrics_only(scenario: &Scenario) -> Result<Metrics, RunError> {
    run(scenario, RunOptions::new()).map(|o| o.metrics)
}

/// Writes a run folder as [`run`] with [`RunOptions::out`] does (`scenario.toml`, `samples.csv` and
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
        Ok(RunOutput { metrics, files, profile: None })
    }
}

impl Observer for RunFolder<'_> {
    fn observe(&mut self, s: &sans_engine::Sample<'_>) -> Result<(), OutputError> {
        self.metrics.observe(s)?;
        if let Some((samples, mcap)) = &mut self.recorders {
            samples.observe(s)?;
            mcap.observe(s)?;
        }
        self.mission.observe(s)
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

    fn reads_neighbor_lists(&self) -> bool {
        self.metrics.reads_neighbor_lists()
            || self.recorders.as_ref().is_some_and(|(a, b)| a.reads_neighbor_lists() || b.reads_neighbor_lists())
            || self.mission.reads_neighbor_lists()
    }
}
