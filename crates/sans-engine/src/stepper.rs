//! The simulation: a scenario's swarm stepped through the [`Schedule`] of stages, from
//! its initial conditions to its last sample.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};

use sans_behavior::Needs;

use crate::error::EngineError;
use crate::mission::MissionState;
use crate::neighbors::NeighborSearch;
use crate::observer::Observer;
use crate::scenario::{Held, Scenario};
use crate::schedule::{Measured, Profile, Schedule, Source, Step};
use crate::state::{Clock, SwarmState, Workspace};

pub use crate::stages::BLOCK_ROBOTS;

/// From this many robots on, stages run across rayon's threads; below it the
/// per-stage hand-off costs more than it saves. Either way every robot's result is
/// computed by the same code from the same snapshot, so the thread count never
/// changes a bit of the result.
pub const PARALLEL_MIN_ROBOTS: usize = 512;

/// Up to this many robots, readings and gradients come from one pass over the field
/// when an observer wants gradients.
pub const FUSED_GRADIENT_MAX_ROBOTS: usize = 65_536;

/// What a finished run reports besides its samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunSummary {
    /// Steps taken, `K`.
    pub steps: usize,
    /// Samples handed to observers, `K + 1`.
    pub samples: usize,
}

/// A swarm being stepped through one scenario: its [`SwarmState`], the step's
/// [`Workspace`] and the [`Schedule`] of stages that one call of [`Simulation::step`]
/// runs (see [`crate::schedule`] for the stages in order). Sample `k` goes to the
/// observers in the `observe` stage, after the robots decided and before they move.
pub struct Simulation<'s> {
    scenario: Held<'s>,
    state: SwarmState,
    work: Workspace,
    schedule: Schedule,
    source: Source,
    stop: Option<&'s AtomicBool>,
}

impl<'s> Simulation<'s> {
    /// The swarm at its initial conditions (sample 0 not yet taken).
    #[must_use]
    pub fn new(scenario: &'s Scenario) -> Self {
        Self::with_search(scenario, NeighborSearch::Auto)
    }

    /// Like [`Simulation::new`] with a chosen neighbour search.
    #[must_use]
    pub fn with_search(scenario: &'s Scenario, search: NeighborSearch) -> Self {
        Self::build(Held::Borrowed(scenario), search, Schedule::standard(), Source::Simulated)
    }

    /// A simulation that shares its scenario (it borrows nothing but the stop flag).
    #[must_use]
    pub fn shared(scenario: Arc<Scenario>) -> Simulation<'static> {
        Simulation::build(Held::Shared(scenario), NeighborSearch::Auto, Schedule::standard(), Source::Simulated)
    }

    /// The swarm of `scenario` stepped through `schedule`, its state from `source`
    /// (the testbed controller's is [`Source::Measured`]).
    #[must_use]
    pub fn with_schedule(scenario: impl Into<Held<'s>>, schedule: Schedule, source: Source) -> Self {
        Self::build(scenario.into(), NeighborSearch::Auto, schedule, source)
    }

    /// [`Simulation::with_schedule`] for a scenario that
    /// [`crate::resources::check_keeping_start`] passed, starting from the start the
    /// check drew instead of drawing it again (a large swarm's start is a tenth of a
    /// short run). A `checked` of another scenario is ignored where its start cannot be
    /// this one's.
    #[must_use]
    pub fn checked(
        scenario: impl Into<Held<'s>>,
        schedule: Schedule,
        source: Source,
        checked: crate::resources::Checked,
    ) -> Self {
        let held = scenario.into();
        let start = checked.start.filter(|s| s.is_of(&held));
        Self::build_from(held, NeighborSearch::Auto, schedule, source, start)
    }

    fn build(held: Held<'s>, search: NeighborSearch, schedule: Schedule, source: Source) -> Self {
        Self::build_from(held, search, schedule, source, None)
    }

    fn build_from(
        held: Held<'s>,
        search: NeighborSearch,
        schedule: Schedule,
        source: Source,
        start: Option<crate::resources::Start>,
    ) -> Self {
        let (state, work) = SwarmState::new(&held, search, start);
        Self { scenario: held, state, work, schedule, source, stop: None }
    }

    /// Stops the run (with [`EngineError::Interrupted`]) once `flag` is set.
    #[must_use]
    pub fn with_stop_flag(mut self, flag: &'s AtomicBool) -> Self {
        self.stop = Some(flag);
        self
    }

    /// Times each stage from now on ([`Simulation::profile`]).
    #[must_use]
    pub fn with_profile(mut self) -> Self {
        self.schedule.enable_profile();
        self
    }

    /// Runs every step, handing samples `0..=K` to `observer`.
    pub fn run(&mut self, observer: &mut dyn Observer) -> Result<RunSummary, EngineError> {
        let last = self.state.clock.last;
        self.run_until(last, observer)?;
        Ok(RunSummary { steps: last, samples: last + 1 })
    }

    /// Steps until sample `k` has been taken (or the run's last, if sooner): a
    /// stepping handle for players that pause and resume.
    pub fn run_until(&mut self, k: usize, observer: &mut dyn Observer) -> Result<(), EngineError> {
        while self.state.clock.k <= k.min(self.state.clock.last) {
            if self.stop.is_some_and(|f| f.load(Ordering::Relaxed)) {
                return Err(EngineError::Interrupted { step: self.state.clock.k });
            }
            self.step(observer)?;
        }
        Ok(())
    }

    /// Whether every sample has been taken.
    #[must_use]
    pub fn is_done(&self) -> bool {
        self.state.clock.k > self.state.clock.last
    }

    /// One step: the schedule's stages for this simulation's source, sample `k` to
    /// `observer` on the way.
    pub fn step(&mut self, observer: &mut dyn Observer) -> Result<(), EngineError> {
        let clock = self.state.clock;
        self.state.clock = Clock::at(clock.k, clock.dt_s, clock.last);
        self.take(observer, None)
    }

    /// The first step's set-up, then the schedule's stages; the clock moves on.
    fn take(&mut self, observer: &mut dyn Observer, measured: Option<Measured<'_>>) -> Result<(), EngineError> {
        if self.state.clock.k == 0 {
            self.prepare(observer);
        }
        let mut step =
            Step { scenario: &self.scenario, state: &mut self.state, work: &mut self.work, observer, measured };
        self.schedule.run(self.source, &mut step)?;
        self.state.clock.k += 1;
        Ok(())
    }

    /// What the observers asked for, before sample 0.
    fn prepare(&mut self, observer: &mut dyn Observer) {
        let state = &mut self.state;
        // Large swarms let the metrics evaluate the gradient themselves (in parallel)
        // rather than keep 16 more bytes per robot: the same numbers. Measured state has
        // no gradient.
        if self.source == Source::Simulated
            && state.positions.len() < FUSED_GRADIENT_MAX_ROBOTS
            && observer.wants_gradients()
        {
            state.gradients = vec![[0.0; 2]; state.positions.len()];
        }
        // The controller's commands need the bearings.
        state.wants_samples = self.source == Source::Measured || observer.wants_samples();
        let stateful = self.scenario.all_behaviors().any(|b| b.behavior.needs().contains(Needs::STATES));
        if state.wants_samples && stateful {
            state.states = (0..state.positions.len()).map(|_| AtomicI32::new(0)).collect();
        }
        // The neighbours' sums may stand in for their lists in this run (then at each
        // step whose observer reads no list either: `hear` asks it).
        self.work.sums_allowed = self.source == Source::Simulated
            && state.states.is_empty()
            && !self.schedule.reads_neighbor_lists()
            && crate::state::sums_suffice(&self.scenario);
        if state.wants_samples {
            state.bearings.clone_from(&state.headings);
            // Slots start as robot numbers: their inverse is the same list.
            state.slots.clone_from(&state.robots);
        }
    }

    /// One control step on measured state (testbed mode, [`crate::Controller`]), at
    /// time `time_s`: the schedule's measurement and control stages.
    pub(crate) fn step_measured(
        &mut self,
        time_s: f64,
        measured: Measured<'_>,
        observer: &mut dyn Observer,
    ) -> Result<(), EngineError> {
        self.state.clock.time_s = time_s;
        self.take(observer, Some(measured))
    }

    /// Each stage's time so far, when profiling ([`Simulation::with_profile`]).
    #[must_use]
    pub fn profile(&self) -> Option<Profile> {
        self.schedule.profile()
    }

    /// The schedule's stages that this simulation runs, in order.
    #[must_use]
    pub fn stages(&self) -> Vec<&'static str> {
        self.schedule.names_for(self.source)
    }

    /// The swarm's state (slot order).
    #[must_use]
    pub fn state(&self) -> &SwarmState {
        &self.state
    }

    /// The mission's state, when the scenario is a mission.
    #[must_use]
    pub fn mission(&self) -> Option<&MissionState> {
        self.state.mission.as_ref()
    }

    /// Each robot's speed at the last decision, robot order: `M_v`, or under
    /// `swarm.command = "velocity"` `min(|V_i|, M_v)`.
    #[must_use]
    pub fn speeds(&self) -> Vec<f64> {
        let speed = self.scenario.swarm.speed_mps;
        if self.state.throttles.is_empty() {
            return vec![speed; self.state.len()];
        }
        self.state.in_robot_order(&self.state.throttles).into_iter().map(|t| t.min(speed)).collect()
    }

    /// The scenario being stepped.
    #[must_use]
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// Current positions, in robot order.
    #[must_use]
    pub fn positions(&self) -> Vec<[f64; 2]> {
        self.state.in_robot_order(&self.state.positions)
    }

    /// Current headings, in robot order.
    #[must_use]
    pub fn headings(&self) -> Vec<f64> {
        self.state.in_robot_order(&self.state.headings)
    }

    /// Current unit bearings, in robot order.
    #[must_use]
    pub fn directions(&self) -> Vec<[f64; 2]> {
        self.state.in_robot_order(&self.state.directions)
    }

    /// Current bearings `phi`, radians, in robot order (`atan2` of the unit bearings
    /// when no observer asked for them).
    #[must_use]
    pub fn bearings(&self) -> Vec<f64> {
        if self.state.bearings.is_empty() {
            return self.directions().iter().map(|d| libm::atan2(d[1], d[0])).collect();
        }
        self.state.in_robot_order(&self.state.bearings)
    }

    /// The next sample's index.
    #[must_use]
    pub fn k(&self) -> usize {
        self.state.clock.k
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use sans_behavior::Registry;

    use super::*;
    use crate::observer::{OutputError, Sample};

    const FLAT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../fields/flat.toml");

    fn scenario(body: &str) -> Scenario {
        let text = format!("name = \"unit\"\n{body}\n[field]\npath = \"{FLAT}\"\n[robot]\nmodel = \"point\"\n");
        Scenario::from_text(Path::new("unit.toml"), &text, &Registry::builtin()).unwrap()
    }

    /// Every sample, in robot order.
    #[derive(Default)]
    struct Samples {
        positions: Vec<Vec<[f64; 2]>>,
        bearings: Vec<Vec<f64>>,
        onsets: Vec<u64>,
        /// Samples whose slots are not robot numbers.
        reordered: usize,
    }

    impl Observer for Samples {
        fn observe(&mut self, s: &Sample<'_>) -> Result<(), OutputError> {
            assert_eq!(s.k, self.positions.len(), "samples come in order");
            self.positions.push((0..s.len()).map(|r| s.positions[s.slot(r)]).collect());
            self.bearings.push((0..s.len()).map(|r| s.bearing(s.slot(r))).collect());
            self.onsets.push(s.contact_onsets);
            self.reordered += usize::from(s.robots.iter().enumerate().any(|(i, &r)| r as usize != i));
            Ok(())
        }
    }

    #[test]
    fn a_lone_point_robot_moves_its_speed_along_its_bearing() {
        let s = scenario(
            "duration_s = 1.0\ndt_s = 0.1\n[swarm]\ncount = 1\nspeed_mps = 2.0\ncomm_range_m = 5.0\n\
             [initial]\nkind = \"manual\"\npositions = [[10.0, 20.0]]\n\
             [[behavior]]\nkind = \"goto\"\ngoal = [90.0, 20.0]\n",
        );
        let mut samples = Samples::default();
        let summary = Simulation::new(&s).run(&mut samples).unwrap();
        assert_eq!((summary.steps, summary.samples), (10, 11));
        // Stage 6 by hand: p_{k+1} = p_k + dt * M_v * (1, 0).
        let mut x = 10.0_f64;
        for (k, p) in samples.positions.iter().enumerate() {
            assert_eq!(p[0], [x, 20.0], "sample {k}");
            x += 0.1 * (2.0 * 1.0);
            assert_eq!(samples.bearings[k][0], 0.0, "due east");
        }
    }

    #[test]
    fn a_run_stops_at_its_flag_and_names_the_step() {
        let s = scenario("duration_s = 1.0\ndt_s = 0.1\n[swarm]\ncount = 3\nspeed_mps = 1.0\n");
        let flag = AtomicBool::new(false);
        let mut sim = Simulation::new(&s).with_stop_flag(&flag);
        let mut samples = Samples::default();
        for _ in 0..4 {
            sim.step(&mut samples).unwrap();
        }
        flag.store(true, Ordering::Relaxed);
        assert_eq!(sim.run(&mut samples), Err(EngineError::Interrupted { step: 4 }));
        assert_eq!((sim.k(), samples.positions.len()), (4, 4));
    }

    #[test]
    fn samples_follow_each_robot_while_the_grid_reorders_its_slots() {
        // 300 robots (above the all-pairs limit) dispersing from a dense start: the
        // grid re-sorts the slots, and a sample still reads robot r as robot r.
        let s = scenario(
            "duration_s = 3.0\ndt_s = 0.1\n[swarm]\ncount = 300\nspeed_mps = 1.0\ncomm_range_m = 4.0\n\
             avoid_range_m = 1.0\n[initial]\nkind = \"random\"\nbox = [35.0, 65.0, 35.0, 65.0]\n\
             [[behavior]]\nkind = \"disperse\"\n",
        );
        let mut samples = Samples::default();
        let mut sim = Simulation::new(&s);
        sim.run(&mut samples).unwrap();
        assert!(samples.reordered > 10, "the slots were in cell order, not robot order");
        assert_eq!(samples.positions.last().unwrap(), &sim.positions(), "the last sample is the state, by robot");
        for k in 1..samples.positions.len() {
            for (r, (a, b)) in samples.positions[k - 1].iter().zip(&samples.positions[k]).enumerate() {
                let d = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
                assert!(d <= 0.1 * 1.0 + 1e-12, "robot {r} jumped {d} m between samples {} and {k}", k - 1);
            }
        }
        let moved = samples.positions[0].iter().zip(samples.positions.last().unwrap()).filter(|(a, b)| a != b);
        assert!(moved.count() > 200, "the swarm dispersed");
    }

    #[test]
    fn touching_robots_count_one_contact_onset_per_pair() {
        // Two robots 0.1 m apart (radius 0.1: touching) drive apart: one onset at
        // sample 0, none after, though they touch for a few samples.
        let s = scenario(
            "duration_s = 1.0\ndt_s = 0.01\n[swarm]\ncount = 2\nspeed_mps = 1.0\ncomm_range_m = 5.0\n\
             avoid_range_m = 1.0\nrobot_radius_m = 0.1\n[initial]\nkind = \"manual\"\n\
             positions = [[50.0, 50.0], [50.1, 50.0]]\n",
        );
        let mut samples = Samples::default();
        Simulation::new(&s).run(&mut samples).unwrap();
        assert_eq!(samples.onsets[0], 1);
        assert_eq!(samples.onsets[1..].iter().sum::<u64>(), 0);
        let last = samples.positions.last().unwrap();
        assert!(last[1][0] - last[0][0] > 0.9, "avoidance pushed them apart: {last:?}");
    }
}
