//! A run played step by step: the stepping handle behind Python's `sans.Player` and the
//! studio's play, pause and step buttons.

use std::sync::Arc;

use sans_engine::exec::refill;
use sans_engine::{EngineError, Observer, OutputError, Sample, Scenario, Schedule, Simulation, Source};
use sans_metrics::{Accumulator, Metrics};

use crate::RunError;

/// The last sample taken, robot by robot (robot order).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Snapshot {
    /// The sample's index `k` (`None` before the first step).
    pub k: Option<usize>,
    /// `t_k`, seconds.
    pub time_s: f64,
    /// Positions, metres.
    pub positions: Vec<[f64; 2]>,
    /// Headings, radians.
    pub headings: Vec<f64>,
    /// The true values `F(p_i)`.
    pub values: Vec<f64>,
    /// The readings the behaviours used.
    pub readings: Vec<f64>,
    /// The bearing commands `phi_i`, radians.
    pub bearings: Vec<f64>,
    /// Whether each robot works.
    pub working: Vec<bool>,
    /// A mission's phase.
    pub phase: Option<usize>,
    /// A mission's marks made so far, in the order they were made.
    pub marks: Vec<[f64; 2]>,
}

impl Observer for Snapshot {
    fn observe(&mut self, s: &Sample<'_>) -> Result<(), OutputError> {
        self.k = Some(s.k);
        self.time_s = s.time_s;
        // Robot order, into the buffers of the last sample.
        let slots = || (0..s.len()).map(|r| s.slot(r));
        refill(&mut self.positions, slots().map(|i| s.positions[i]));
        refill(&mut self.headings, slots().map(|i| s.headings[i]));
        refill(&mut self.values, slots().map(|i| s.values[i]));
        refill(&mut self.readings, slots().map(|i| s.view.readings[i]));
        refill(&mut self.bearings, slots().map(|i| s.bearing(i)));
        refill(&mut self.working, slots().map(|i| s.alive[i]));
        self.phase = s.phase;
        if self.marks.len() != s.view.marks.len() {
            self.marks.clear();
            self.marks.extend_from_slice(s.view.marks);
        }
        Ok(())
    }

    /// It never reads the neighbour lists.
    fn reads_neighbor_lists(&self) -> bool {
        false
    }
}

/// A scenario's run, stepped on demand: [`Player::step`] takes one sample (the robots
/// then move), [`Player::run_until`] plays on, [`Player::reset`] goes back to the
/// start. The samples and metrics are those of [`crate::run`], bit for bit.
pub struct Player {
    scenario: Arc<Scenario>,
    sim: Simulation<'static>,
    metrics: Accumulator,
    last: Snapshot,
    /// The error a step failed with: the run stays failed until [`Player::reset`].
    failed: Option<EngineError>,
}

impl Player {
    /// A run of `scenario` at its initial conditions, once what it needs is checked.
    pub fn new(scenario: Arc<Scenario>) -> Result<Player, RunError> {
        let checked = sans_engine::resources::check_keeping_start(&scenario).map_err(EngineError::TooLarge)?;
        let sim = Simulation::checked(Arc::clone(&scenario), Schedule::standard(), Source::Simulated, checked);
        let metrics = Accumulator::new(&scenario);
        Ok(Player { scenario, sim, metrics, last: Snapshot::default(), failed: None })
    }

    /// Takes the next sample (and, unless it was the last, moves the robots); `false`
    /// once every sample was taken.
    pub fn step(&mut self) -> Result<bool, RunError> {
        if let Some(e) = &self.failed {
            return Err(RunError::Engine(e.clone()));
        }
        if self.sim.is_done() {
            return Ok(false);
        }
        self.sim.step(&mut (&mut self.metrics, &mut self.last)).map_err(|e| self.fail(e))?;
        Ok(true)
    }

    /// Steps until sample `k` was taken (or the last one, if `k` is past it).
    pub fn run_until(&mut self, k: usize) -> Result<(), RunError> {
        if let Some(e) = &self.failed {
            return Err(RunError::Engine(e.clone()));
        }
        self.sim.run_until(k, &mut (&mut self.metrics, &mut self.last)).map_err(|e| self.fail(e))
    }

    /// A step's error, kept: a half-taken step is not taken again.
    fn fail(&mut self, e: EngineError) -> RunError {
        self.failed = Some(e.clone());
        RunError::Engine(e)
    }

    /// Back to the initial conditions, nothing taken.
    pub fn reset(&mut self) {
        self.sim = Simulation::shared(Arc::clone(&self.scenario));
        self.metrics = Accumulator::new(&self.scenario);
        self.last = Snapshot::default();
        self.failed = None;
    }

    /// Whether every sample was taken.
    #[must_use]
    pub fn is_done(&self) -> bool {
        self.sim.is_done()
    }

    /// The last sample taken.
    #[must_use]
    pub fn last(&self) -> &Snapshot {
        &self.last
    }

    /// The metrics of the samples taken so far (the run's, once it is done).
    #[must_use]
    pub fn metrics(&self) -> Metrics {
        self.metrics.finish()
    }

    /// The simulation being played (its state, its stages).
    #[must_use]
    pub fn simulation(&self) -> &Simulation<'static> {
        &self.sim
    }

    /// The scenario.
    #[must_use]
    pub fn scenario(&self) -> &Arc<Scenario> {
        &self.scenario
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn played_step_by_step_a_run_gives_the_runs_metrics_and_resets_to_its_start() {
        let scenario = Arc::new(Scenario::load("../../scenarios/find_max_source.toml".as_ref()).unwrap());
        let whole = crate::metrics_only(&scenario).unwrap();
        let mut player = Player::new(Arc::clone(&scenario)).unwrap();
        assert_eq!(player.last().k, None);
        assert!(player.step().unwrap());
        let first = player.last().clone();
        assert_eq!((first.k, first.positions.len()), (Some(0), scenario.swarm.count));
        player.run_until(100).unwrap();
        assert_eq!(player.last().k, Some(100));
        assert!(!player.is_done());
        player.run_until(usize::MAX).unwrap();
        assert!(player.is_done() && !player.step().unwrap());
        assert_eq!(player.last().k, Some(scenario.steps()));
        assert_eq!(player.metrics(), whole, "the whole run's metrics, bit for bit");
        player.reset();
        assert_eq!(player.last().k, None);
        player.step().unwrap();
        assert_eq!(player.last(), &first, "the same first sample after a reset");
    }
}
