//! The step as a schedule of stages (as rapier's `PhysicsPipeline` and bevy's
//! schedules are): one ordered list of named [`Stage`]s, each reading and writing the
//! [`SwarmState`] through a [`Step`], each doing nothing when its table is absent.
//!
//! The simulation and the testbed controller run the *same* list. Each stage says which
//! side of the loop it belongs to ([`StageKind`]): the plant's stages (the robots'
//! failures, the field's true values, the move) run only in a simulation; the
//! measurement stage (poses and readings from real robots) only in the controller; the
//! control stages (the sensor model, the mission's supervisor, the neighbours, the
//! decision, the contacts, the observers) in both. A stage added to a [`Schedule`] so
//! runs wherever the schedule does.
//!
//! The built-in stages, in order ([`Schedule::standard`]):
//!
//! | stage | kind | what it does |
//! |---|---|---|
//! | `measure` | measurement | the measured poses and readings become the state |
//! | `reorder` | control | the slots follow the neighbour grid's cell order when it is rebuilt |
//! | `fail` | plant | the robots that fail now stop working (`[failures]`) |
//! | `sense` | plant | `s_i = F(p_i)` (and `grad F` when an observer wants it) |
//! | `read` | control | the readings behaviours use, through the sensor model (`[sensor]`) |
//! | `supervise` | control | the mission's exits, on the sensed state (`[[phase]]`) |
//! | `hear` | control | `N_i`: the neighbours within `R_s`, through the message model (`[comm]`) |
//! | `decide` | control | the behaviours' sum and the bearing `V_i / |V_i|` |
//! | `contacts` | control | the physical pairs, when the lists leave robots out (`[comm]`, `[failures]`) |
//! | `observe` | control | sample `k` to the observers (metrics, writers) |
//! | `actuate` | plant | `v* = M_v V / |V|` through the robot model, Euler, obstacles, the torus |

use std::time::{Duration, Instant};

use crate::error::EngineError;
use crate::observer::{Observer, Sample};
use crate::scenario::Scenario;
use crate::state::{Clock, SwarmState, Workspace};

/// Which side of the control loop a stage belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StageKind {
    /// The robots and the world: run in a simulation only (the real robots are the
    /// plant in testbed mode).
    Plant,
    /// The measured state taken in: run by the testbed controller only.
    Measurement,
    /// The swarm's control: run by both.
    Control,
}

/// Where a step's state comes from: the plant's models, or measurements.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// A simulation: the plant's and the control stages.
    Simulated,
    /// The testbed controller: the measurement and the control stages.
    Measured,
}

impl Source {
    /// Whether a stage of `kind` runs from this source.
    #[must_use]
    pub fn runs(self, kind: StageKind) -> bool {
        matches!(
            (self, kind),
            (_, StageKind::Control)
                | (Source::Simulated, StageKind::Plant)
                | (Source::Measured, StageKind::Measurement)
        )
    }
}

/// One robot per entry, robot order: what the testbed measured this step.
#[derive(Debug, Clone, Copy)]
pub struct Measured<'a> {
    /// `(x, y, heading)`.
    pub poses: &'a [[f64; 3]],
    /// The sensor's readings.
    pub readings: &'a [f64],
    /// Whether the robot's pose and reading are fresh (finite); a robot without fresh
    /// data is left out, as a failed robot is, and keeps its last bearing.
    pub fresh: &'a [bool],
}

/// One named stage of the step.
pub trait Stage: Send {
    /// The stage's name (`sans run --profile` prints it).
    fn name(&self) -> &'static str;

    /// Which side of the loop it belongs to (default: control, run by both).
    fn kind(&self) -> StageKind {
        StageKind::Control
    }

    /// Runs the stage on the step's state.
    fn run(&mut self, step: &mut Step<'_>) -> Result<(), EngineError>;

    /// Whether the stage does anything in a run of `scenario` (default: yes). A stage
    /// that says no is left out of that run's steps: it must then change nothing in
    /// any of them (the built-in ones whose table is absent).
    fn is_active(&self, scenario: &crate::Scenario) -> bool {
        let _ = scenario;
        true
    }

    /// Whether the stage reads the neighbour lists ([`crate::SwarmState::neighbors`],
    /// [`Step::sample`]'s view) of its step (default: yes). Where no stage and no
    /// observer does, and the behaviours read only their neighbours' sums, the search
    /// finds those sums without writing lists ([`sans_behavior::sums`]).
    fn reads_neighbor_lists(&self) -> bool {
        true
    }
}

/// What a stage sees and changes: the scenario, the swarm's state, the step's scratch,
/// the observers and (in the controller) the measurements.
pub struct Step<'a> {
    pub(crate) scenario: &'a Scenario,
    pub(crate) state: &'a mut SwarmState,
    pub(crate) work: &'a mut Workspace,
    pub(crate) observer: &'a mut dyn Observer,
    pub(crate) measured: Option<Measured<'a>>,
}

impl Step<'_> {
    /// The scenario being stepped.
    #[must_use]
    pub fn scenario(&self) -> &Scenario {
        self.scenario
    }

    /// The swarm's state as the stages before this one left it.
    #[must_use]
    pub fn state(&self) -> &SwarmState {
        self.state
    }

    /// The step's clock.
    #[must_use]
    pub fn clock(&self) -> Clock {
        self.state.clock
    }

    /// The sample of this step as it stands (complete from `observe` on).
    #[must_use]
    pub fn sample(&self) -> Sample<'_> {
        crate::stages::sample(self.scenario, self.state, self.work)
    }

    /// The measurements of this step, in the controller.
    #[must_use]
    pub fn measured(&self) -> Option<Measured<'_>> {
        self.measured
    }
}

/// The time each stage took over a run (`sans run --profile`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Profile {
    /// `(stage, total time, steps it ran in)`, in schedule order.
    pub stages: Vec<(&'static str, Duration, usize)>,
}

impl Profile {
    /// The whole step's time.
    #[must_use]
    pub fn total(&self) -> Duration {
        self.stages.iter().map(|s| s.1).sum()
    }
}

impl std::fmt::Display for Profile {
    /// One line a stage: its name, its total, its share and its mean per step.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let total = self.total().as_secs_f64().max(f64::MIN_POSITIVE);
        for (name, time, runs) in &self.stages {
            let s = time.as_secs_f64();
            let per = if *runs > 0 { 1e6 * s / *runs as f64 } else { 0.0 };
            writeln!(f, "{name:<10} {s:>10.4} s {:>6.1}% {per:>12.2} us/step", 100.0 * s / total)?;
        }
        write!(f, "{:<10} {:>10.4} s", "total", self.total().as_secs_f64())
    }
}

/// The ordered stages of a step, and their timers when profiling.
pub struct Schedule {
    stages: Vec<Box<dyn Stage>>,
    timers: Option<Vec<(Duration, usize)>>,
    /// The stages a step runs, by index, for the source they were chosen for: those of
    /// the source's kinds that are active in the scenario, chosen at the first step.
    plan: Option<(Source, Vec<usize>)>,
}

impl std::fmt::Debug for Schedule {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.names()).finish()
    }
}

impl Default for Schedule {
    fn default() -> Self {
        Schedule::standard()
    }
}

impl Schedule {
    /// Every built-in stage, in order (see the module's table).
    #[must_use]
    pub fn standard() -> Schedule {
        Schedule { stages: crate::stages::standard(), timers: None, plan: None }
    }

    /// The stages' names, in order.
    #[must_use]
    pub fn names(&self) -> Vec<&'static str> {
        self.stages.iter().map(|s| s.name()).collect()
    }

    /// Whether a stage reads the neighbour lists ([`Stage::reads_neighbor_lists`]; the
    /// built-in stages read them only through the records, which the sums stand in
    /// for).
    #[must_use]
    pub fn reads_neighbor_lists(&self) -> bool {
        self.stages.iter().any(|s| s.reads_neighbor_lists())
    }

    /// The names of the stages that run from `source`, in order.
    #[must_use]
    pub fn names_for(&self, source: Source) -> Vec<&'static str> {
        self.stages.iter().filter(|s| source.runs(s.kind())).map(|s| s.name()).collect()
    }

    fn position(&self, name: &str) -> Result<usize, String> {
        self.stages
            .iter()
            .position(|s| s.name() == name)
            .ok_or_else(|| format!("expected one of the stages {}, found `{name}`", self.names().join(", ")))
    }

    /// `stage` run right after the stage named `after`.
    pub fn insert_after(&mut self, after: &str, stage: Box<dyn Stage>) -> Result<(), String> {
        let at = self.position(after)? + 1;
        self.insert(at, stage);
        Ok(())
    }

    /// `stage` run right before the stage named `before`.
    pub fn insert_before(&mut self, before: &str, stage: Box<dyn Stage>) -> Result<(), String> {
        let at = self.position(before)?;
        self.insert(at, stage);
        Ok(())
    }

    fn insert(&mut self, at: usize, stage: Box<dyn Stage>) {
        self.stages.insert(at, stage);
        self.plan = None;
        if let Some(timers) = &mut self.timers {
            timers.insert(at, (Duration::ZERO, 0));
        }
    }

    /// Times every stage from now on ([`Schedule::profile`] reads them).
    pub fn enable_profile(&mut self) {
        self.timers = Some(vec![(Duration::ZERO, 0); self.stages.len()]);
    }

    /// Each stage's time so far (`None` unless profiling).
    #[must_use]
    pub fn profile(&self) -> Option<Profile> {
        let timers = self.timers.as_ref()?;
        let stages = self.stages.iter().zip(timers).filter(|(_, t)| t.1 > 0).map(|(s, t)| (s.name(), t.0, t.1));
        Some(Profile { stages: stages.collect() })
    }

    /// Runs, in order, the stages that run from `source` and are active in the step's
    /// scenario.
    pub(crate) fn run(&mut self, source: Source, step: &mut Step<'_>) -> Result<(), EngineError> {
        if self.plan.as_ref().is_none_or(|(s, _)| *s != source) {
            let plan = (0..self.stages.len())
                .filter(|&i| source.runs(self.stages[i].kind()) && self.stages[i].is_active(step.scenario))
                .collect();
            self.plan = Some((source, plan));
        }
        let Some((_, plan)) = &self.plan else { return Ok(()) };
        match &mut self.timers {
            None => {
                for &i in plan {
                    self.stages[i].run(step)?;
                }
            }
            Some(timers) => {
                for &i in plan {
                    let started = Instant::now();
                    let done = self.stages[i].run(step);
                    timers[i].0 += started.elapsed();
                    timers[i].1 += 1;
                    done?;
                }
            }
        }
        Ok(())
    }
}
