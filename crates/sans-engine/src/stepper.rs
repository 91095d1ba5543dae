//! The deterministic stepper: one step of spec/model.md, stage by stage.
//!
//! The swarm's state is struct-of-arrays indexed by *slot*. Small swarms keep slots
//! equal to robot numbers; large ones (the grid search) keep them in the grid's cell
//! order, re-sorted whenever the grid is rebuilt, so that a robot's neighbours sit near
//! it in memory and a row of cells is one run of slots. Robot numbers travel with the
//! state (`robots`, and its inverse `slots`), so the coincident rule, the random draws
//! and every output stay in robot terms.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use crate::exec::{Exec, chunks, zip};
use sans_behavior::{Avoid, Behavior, Failures, Neighbors, Records, SwarmView, Weighting, sqrt_below};
use sans_robot::RobotModel;

use crate::error::EngineError;
use crate::mission::{MissionState, Seen};
use crate::neighbors::{NeighborSearch, Ranges, Searcher};
use crate::observer::{Observer, Sample, permute};
use crate::obstacles;
use crate::pairs;
use crate::real_world::{FailureMode, State};
use crate::scenario::{Held, Scenario};

/// From this many robots on, stages run across rayon's threads; below it the
/// per-stage hand-off costs more than it saves. Either way every robot's result is
/// computed by the same code from the same snapshot, so the thread count never
/// changes a bit of the result.
pub const PARALLEL_MIN_ROBOTS: usize = 512;

/// Up to this many robots, readings and gradients come from one pass over the field
/// when an observer wants gradients.
pub const FUSED_GRADIENT_MAX_ROBOTS: usize = 65_536;

/// Robots per block of the decision stage: a block's neighbour records are computed
/// together, column by column (a loop that vectorises), and each behaviour then runs
/// over the whole block ([`Behavior::add_weighted`]). A robot's result never depends on
/// its block.
pub const BLOCK_ROBOTS: usize = 64;

/// The read-only snapshot every robot decides from at step `k`.
#[allow(clippy::too_many_arguments, reason = "the state's arrays, borrowed one by one")]
fn snapshot<'a>(
    scenario: &Scenario,
    k: usize,
    positions: &'a [[f64; 2]],
    headings: &'a [f64],
    readings: &'a [f64],
    bearings: &'a [[f64; 2]],
    heard: (&'a [[f64; 2]], &'a [f64], &'a [[f64; 2]]),
    robots: &'a [u32],
    neighbors: &'a Neighbors,
) -> SwarmView<'a> {
    let s = &scenario.swarm;
    SwarmView {
        positions,
        headings,
        readings,
        bearings,
        heard_positions: heard.0,
        heard_readings: heard.1,
        heard_bearings: heard.2,
        robots,
        neighbors,
        space: scenario.space,
        avoid_range_m: s.avoid_range_m,
        comm_range_m: s.comm_range_m,
        step: k,
        time_s: k as f64 * scenario.dt_s,
        seed: scenario.seed,
        records: None,
        failures: None,
        marks: &[],
        phase_step: 0,
    }
}

/// What a finished run reports besides its samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunSummary {
    /// Steps taken, `K`.
    pub steps: usize,
    /// Samples handed to observers, `K + 1`.
    pub samples: usize,
}

/// What a step found about pairs of neighbours, for the metrics (from the neighbour
/// records, so with no second pass over the lists).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Pairs {
    /// The least `d_ij` over neighbour pairs (`Neighbor::at`'s distance), infinite when
    /// no robot has a neighbour.
    least_m: f64,
    /// Neighbour pairs closer than `2 r` that were not at the previous sample (every
    /// such pair at sample 0): model.md's contact onsets.
    onsets: u64,
}

impl Pairs {
    const NONE: Pairs = Pairs { least_m: f64::INFINITY, onsets: 0 };

    fn and(self, other: Pairs) -> Pairs {
        Pairs { least_m: self.least_m.min(other.least_m), onsets: self.onsets + other.onsets }
    }
}

/// The robot number in slot `i` (`robots` empty: slots are robot numbers).
fn robot_in(robots: &[u32], i: usize) -> usize {
    if robots.is_empty() { i } else { robots[i] as usize }
}

/// `buffer` emptied and filled from `items`, keeping its allocation.
fn refill<T>(buffer: &mut Vec<T>, items: impl Iterator<Item = T>) {
    buffer.clear();
    buffer.extend(items);
}

/// What a step's moves found: the longest (squared), and how many an obstacle stopped.
#[derive(Debug, Clone, Copy)]
struct Moves {
    longest2: f64,
    stops: u64,
}

impl Moves {
    const NONE: Moves = Moves { longest2: 0.0, stops: 0 };

    fn and(self, other: Moves) -> Moves {
        Moves { longest2: self.longest2.max(other.longest2), stops: self.stops + other.stops }
    }
}

/// `d^2 < close_below` exactly when `max(d, 1e-9 R_a) < 2 r`: the robots touch.
fn close_below(scenario: &Scenario) -> f64 {
    let (close, coincident) = (2.0 * scenario.swarm.robot_radius_m, 1e-9 * scenario.swarm.avoid_range_m);
    if coincident < close { sqrt_below(close) } else { f64::NEG_INFINITY }
}

/// A block's working memory in the decision stage.
#[derive(Debug, Default)]
struct BlockScratch {
    records: Records,
    sums: Vec<[f64; 2]>,
}

/// Buffers a reorder moves the state through (one per element type).
#[derive(Debug, Default)]
struct Scratch {
    pairs: Vec<[f64; 2]>,
    singles: Vec<f64>,
    wheels: Vec<[f64; 3]>,
    numbers: Vec<u32>,
    flags: Vec<bool>,
}

/// A swarm being stepped through one scenario.
///
/// One call of [`Simulation::step`] runs the stages of spec/model.md in this order:
///
/// 0. the slots are re-sorted into cell order when the neighbour grid is rebuilt
///    (large swarms; no result depends on it); then the robots that fail now stop
///    working (`fail`, model.md's real world);
/// 1. **sense**: `s_i = F(p_i)`, and the reading behaviours use through the sensor
///    model (`sense`, `read`);
/// 2. **neighbours**: `N_i`, the robots heard within `R_s` (`find_neighbors`; under
///    the message model what each robot heard, `hear`);
/// 3. **behaviours** and 4. **conversion**: `V_i = K_o V_avoid,i + sum K_m V_m,i`, then
///    the bearing `V_i / |V_i|` (and `phi_i = atan2(V_i)` when an observer wants it)
///    (`decide`);
///
///    sample `k` is recorded here, before the robots move;
/// 5. **robot**: the bearing becomes a velocity through the robot model, `v* = M_v V_i
///    / |V_i|` (model.md's rounding freedom: no sine or cosine), with the actuation
///    noise;
/// 6. **integrate**: explicit Euler on that velocity, stopped at an obstacle's
///    boundary, wrapped on a torus (`actuate` does 5 and 6).
#[allow(clippy::struct_excessive_bools, reason = "independent settings of one run, fixed at its start")]
pub struct Simulation<'s> {
    scenario: Held<'s>,
    /// Where this run's behaviours report a failure during a step.
    failures: Failures,
    k: usize,
    steps: usize,
    positions: Vec<[f64; 2]>,
    /// The positions at the previous sample (from sample 1 on); the next move writes
    /// into it, and the two are swapped.
    previous: Vec<[f64; 2]>,
    headings: Vec<f64>,
    /// Bearings as unit vectors: this step's once `decide` ran, else the last step's.
    directions: Vec<[f64; 2]>,
    /// The buffer `decide` writes into (then swapped with `directions`).
    next_directions: Vec<[f64; 2]>,
    /// `phi_i`, radians, kept only when an observer wants it.
    bearings: Vec<f64>,
    /// Under `swarm.command = "velocity"`, each robot's `|V_i|` from this step's
    /// decision, m/s (its speed is that, at most `M_v`); empty otherwise.
    throttles: Vec<f64>,
    wants_samples: bool,
    wheels: Vec<[f64; 3]>,
    /// Which robots work (sense, decide and move): all but the failed ones.
    alive: Vec<bool>,
    /// Which robots are heard: all but the silent failed ones; empty without failures
    /// (then `alive`).
    broadcasting: Vec<bool>,
    values: Vec<f64>,
    /// The readings behaviours use and broadcast, when they can differ from the true
    /// values (a sensor model, failed robots); empty otherwise (then `values`).
    readings: Vec<f64>,
    /// The real world's state, when any of its models is on.
    world: Option<Box<State>>,
    /// `grad F(p_i)`, filled with the readings only when an observer wants it.
    gradients: Vec<[f64; 2]>,
    /// The robot number in each slot, and each robot's slot (empty while equal).
    robots: Vec<u32>,
    slots: Vec<u32>,
    /// Whether this step's reorder moved the slots.
    reordered: bool,
    neighbors: Neighbors,
    /// What the step found about pairs (for the metrics).
    pairs: Pairs,
    /// `d^2 < close_below` exactly when `max(d, 1e-9 R_a) < 2 r` (the pair touches).
    close_below: f64,
    /// Whether a behaviour reads the neighbours' distances and unit vectors.
    units: bool,
    searcher: Searcher,
    exec: Exec,
    decay: f64,
    block: BlockScratch,
    stop: Option<&'s AtomicBool>,
    /// The mission's phase and marks, when the scenario has `[[phase]]`s.
    mission: Option<MissionState>,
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
        Self::build(Held::Borrowed(scenario), search)
    }

    /// A simulation that shares its scenario (it borrows nothing but the stop flag).
    #[must_use]
    pub fn shared(scenario: Arc<Scenario>) -> Simulation<'static> {
        Simulation::build(Held::Shared(scenario), NeighborSearch::Auto)
    }

    fn build(held: Held<'s>, search: NeighborSearch) -> Self {
        let scenario: &Scenario = &held;
        let n = scenario.swarm.count;
        let (mut positions, headings) = scenario
            .initial
            .place_outside(n, scenario.seed, scenario.field.domain(), &scenario.world.obstacles)
            .unwrap_or_else(|_| scenario.initial.place(n, scenario.seed, scenario.field.domain()));
        for p in &mut positions {
            *p = scenario.space.wrap(*p);
        }
        let decay = match &scenario.robot {
            RobotModel::Omnibot(bot) => bot.decay(scenario.dt_s),
            RobotModel::Point => 0.0,
        };
        let directions: Vec<[f64; 2]> = headings
            .iter()
            .map(|&h| {
                let (s, c) = libm::sincos(h);
                [c, s]
            })
            .collect();
        let searcher = Searcher::new(
            search,
            Ranges { comm: scenario.swarm.comm_range_m },
            scenario.space,
            scenario.swarm.speed_mps * scenario.dt_s,
        );
        let identity = || if searcher.uses_grid(n) { (0..n as u32).collect() } else { Vec::new() };
        let steps = scenario.steps();
        let world = (!scenario.world.is_off())
            .then(|| Box::new(State::new(&scenario.world, n, scenario.dt_s, steps, scenario.seed)));
        let broadcasting = if scenario.world.failures.is_some() { vec![true; n] } else { Vec::new() };
        let readings = if scenario.world.has_readings() { vec![0.0; n] } else { Vec::new() };
        let wheels = if matches!(scenario.robot, RobotModel::Point) { Vec::new() } else { vec![[0.0; 3]; n] };
        let close_below = close_below(scenario);
        let units = scenario.all_behaviors().any(|b| b.behavior.reads_unit_vectors());
        let throttles = if scenario.swarm.velocity_command { vec![0.0; n] } else { Vec::new() };
        let mission = (!scenario.mission.is_empty()).then(|| {
            MissionState::new(&scenario.mission, &scenario.field, scenario.metrics.success_radius_m, scenario.dt_s)
        });
        Self {
            scenario: held,
            k: 0,
            steps,
            previous: positions.clone(),
            positions,
            next_directions: directions.clone(),
            directions,
            bearings: Vec::new(),
            throttles,
            wants_samples: false,
            headings,
            // Wheel states only for a robot model that has wheels.
            wheels,
            alive: vec![true; n],
            broadcasting,
            values: vec![0.0; n],
            readings,
            world,
            gradients: Vec::new(),
            robots: identity(),
            slots: Vec::new(),
            reordered: false,
            neighbors: Neighbors::new(n),
            pairs: Pairs::NONE,
            close_below,
            units,
            searcher,
            exec: Exec::for_robots(n),
            decay,
            block: BlockScratch::default(),
            failures: Failures::default(),
            stop: None,
            mission,
        }
    }

    /// Stops the run (with [`EngineError::Interrupted`]) once `flag` is set.
    #[must_use]
    pub fn with_stop_flag(mut self, flag: &'s AtomicBool) -> Self {
        self.stop = Some(flag);
        self
    }

    /// Runs every step, handing samples `0..=K` to `observer`.
    pub fn run(&mut self, observer: &mut dyn Observer) -> Result<RunSummary, EngineError> {
        while self.k <= self.steps {
            if self.stop.is_some_and(|f| f.load(Ordering::Relaxed)) {
                return Err(EngineError::Interrupted { step: self.k });
            }
            self.step(observer)?;
        }
        Ok(RunSummary { steps: self.steps, samples: self.steps + 1 })
    }

    /// Stages 1-4, the sample, then (unless this was the last sample) stages 5-6.
    pub fn step(&mut self, observer: &mut dyn Observer) -> Result<(), EngineError> {
        if self.k == 0 {
            // Large swarms let the metrics evaluate the gradient themselves (in
            // parallel) rather than keep 16 more bytes per robot: the same numbers.
            if self.positions.len() < FUSED_GRADIENT_MAX_ROBOTS && observer.wants_gradients() {
                self.gradients = vec![[0.0; 2]; self.positions.len()];
            }
            self.wants_samples = observer.wants_samples();
            if self.wants_samples {
                self.bearings.clone_from(&self.headings);
                // Slots start as robot numbers: their inverse is the same list.
                self.slots.clone_from(&self.robots);
            }
        }
        self.reorder();
        self.fail();
        self.sense()?;
        self.supervise();
        self.find_neighbors()?;
        self.decide()?;
        observer.observe(&self.sample());
        if self.k < self.steps {
            self.actuate()?;
        }
        self.k += 1;
        Ok(())
    }

    fn time(&self) -> f64 {
        self.k as f64 * self.scenario.dt_s
    }

    /// An error naming robot number (not slot) of slot `i`.
    fn non_finite(&self, i: usize, what: &'static str) -> EngineError {
        let robot = robot_in(&self.robots, i);
        EngineError::NonFinite { step: self.k, robot, time_s: self.time(), what }
    }

    /// Stage 0: when the grid is rebuilt, every per-slot array follows the permutation
    /// that puts the slots in cell order.
    fn reorder(&mut self) {
        let heard = if self.broadcasting.is_empty() { &self.alive } else { &self.broadcasting };
        let Some(order) = self.searcher.rebuild(&self.positions, heard, self.exec) else {
            self.reordered = false;
            return;
        };
        // The buffers live for the reorder only: at a million robots they are tens of
        // megabytes, and the state is at its largest while they do.
        let s = &mut Scratch::default();
        permute(&mut self.positions, order, &mut s.pairs);
        permute(&mut self.previous, order, &mut s.pairs);
        permute(&mut self.directions, order, &mut s.pairs);
        permute(&mut self.headings, order, &mut s.singles);
        permute(&mut self.bearings, order, &mut s.singles);
        permute(&mut self.throttles, order, &mut s.singles);
        permute(&mut self.wheels, order, &mut s.wheels);
        permute(&mut self.alive, order, &mut s.flags);
        permute(&mut self.broadcasting, order, &mut s.flags);
        permute(&mut self.readings, order, &mut s.singles);
        permute(&mut self.robots, order, &mut s.numbers);
        if self.wants_samples {
            self.slots.resize(self.robots.len(), 0);
            for (slot, &r) in self.robots.iter().enumerate() {
                self.slots[r as usize] = slot as u32;
            }
        }
        self.reordered = true;
    }

    /// Stage 1: `s_i = F(p_i)`, the true value; then the readings behaviours use
    /// (`read`: the sensor model, or the true value).
    fn sense(&mut self) -> Result<(), EngineError> {
        let field = &*self.scenario.field;
        let values = zip(&mut self.values[..], &self.positions[..]);
        if self.gradients.is_empty() {
            self.exec.for_each(values, |_, (v, p)| *v = field.value(*p));
        } else {
            self.exec.for_each(zip(values, &mut self.gradients[..]), |_, ((v, p), g)| {
                (*v, *g) = field.value_and_gradient(*p);
            });
        }
        if let Some(i) = self.values.iter().position(|v| !v.is_finite()) {
            return Err(self.non_finite(i, "reading"));
        }
        self.read();
        match self.readings.iter().position(|v| !v.is_finite()) {
            Some(i) => Err(self.non_finite(i, "sensor reading")),
            None => Ok(()),
        }
    }

    /// At the start of the step: the robots that fail now stop working (and, silent,
    /// stop being heard). Nothing when no failures are configured.
    fn fail(&mut self) {
        let Some(state) = self.world.as_deref_mut() else { return };
        if self.scenario.world.failures.is_none() {
            return;
        }
        let (world, k, seed) = (&self.scenario.world, self.k, self.scenario.seed);
        for i in 0..self.alive.len() {
            if !self.alive[i] {
                continue;
            }
            let r = robot_in(&self.robots, i);
            if let Some(mode) = state.fails(world, r, k, seed) {
                self.alive[i] = false;
                self.broadcasting[i] = mode.broadcasts();
                state.failed[r] = Some(mode);
            }
        }
    }

    /// Stage 1's second half: the readings behaviours use, from the sensor model (or
    /// the true values); a failed robot keeps its last one (its first, failing at 0).
    fn read(&mut self) {
        if self.readings.is_empty() {
            return;
        }
        let Some(state) = self.world.as_deref_mut() else { return };
        let (k, seed) = (self.k, self.scenario.seed);
        for i in (0..self.readings.len()).filter(|&i| self.alive[i] || k == 0) {
            let r = robot_in(&self.robots, i);
            self.readings[i] = match &self.scenario.world.sensor {
                Some(sensor) => state.read(sensor, r, k, self.values[i], seed),
                None => self.values[i],
            };
        }
    }

    /// Stage 2: neighbours within `R_s`, each list in the search's fixed order.
    fn find_neighbors(&mut self) -> Result<(), EngineError> {
        if self.scenario.world.comm.is_some() {
            self.hear();
            return Ok(());
        }
        let heard = if self.broadcasting.is_empty() { &self.alive } else { &self.broadcasting };
        self.searcher
            .fill(&self.positions, heard, &mut self.neighbors, self.exec)
            .map_err(|limit| EngineError::TooManyNeighbors { step: self.k, time_s: self.time(), limit })
    }

    /// Stage 2 under the message model: every robot heard broadcasts (its position with
    /// the localisation error, its reading, its bearing held from the last step); each
    /// robot knows the others by what they sent `D` steps ago (at step 0 before that),
    /// less the messages lost, and its own state exactly.
    fn hear(&mut self) {
        let (Some(state), Some(comm)) = (self.world.as_deref_mut(), &self.scenario.world.comm) else { return };
        let (k, seed, n) = (self.k, self.scenario.seed, self.positions.len());
        let robot = |i: usize| robot_in(&self.robots, i);
        let readings = if self.readings.is_empty() { &self.values } else { &self.readings };
        let heard = if self.broadcasting.is_empty() { &self.alive } else { &self.broadcasting };
        let slot = k % state.sent.len();
        let sent = &mut state.sent[slot];
        for i in 0..n {
            let r = robot(i);
            sent.positions[r] = comm.broadcast_position(self.positions[i], r, k, seed);
            sent.readings[r] = readings[i];
            sent.bearings[r] = self.directions[i];
            sent.heard[r] = heard[i];
        }
        // What each slot's robot sent `D` steps ago, in the buffers of the last step.
        let from = &state.sent[k.saturating_sub(comm.delay_steps) % state.sent.len()];
        refill(&mut state.heard_positions, (0..n).map(|i| from.positions[robot(i)]));
        refill(&mut state.heard_readings, (0..n).map(|i| from.readings[robot(i)]));
        refill(&mut state.heard_bearings, (0..n).map(|i| from.bearings[robot(i)]));
        refill(&mut state.heard, (0..n).map(|i| from.heard[robot(i)]));
        let keep = |i: usize, j: usize| !comm.lost(robot(i), robot(j), k, seed);
        let (range, space) = (self.scenario.swarm.comm_range_m, self.scenario.space);
        pairs::within(
            &self.positions,
            &self.alive,
            &state.heard_positions,
            &state.heard,
            range,
            space,
            keep,
            &mut state.lists,
        );
        self.neighbors = Neighbors::from_lists(&state.lists);
    }

    /// The physical pairs (model.md: every robot, failed or not, by its true position):
    /// the least distance between two robots within `R_s` and the contact onsets, for
    /// runs whose neighbour lists leave robots out or hold what they heard.
    fn physical_pairs(&mut self) -> Pairs {
        let Some(state) = self.world.as_deref_mut() else { return self.pairs };
        let (everyone, lists) = (&state.everyone, &mut state.physical);
        let (range, space) = (self.scenario.swarm.comm_range_m, self.scenario.space);
        pairs::within(&self.positions, everyone, &self.positions, everyone, range, space, |_, _| true, lists);
        let min_d = 1e-9 * self.scenario.swarm.avoid_range_m;
        let d2 = |p: &[[f64; 2]], i: usize, j: usize| {
            let o = space.offset(p[i], p[j]);
            o[0] * o[0] + o[1] * o[1]
        };
        let mut found = Pairs::NONE;
        for (i, list) in lists.iter().enumerate() {
            for &j in list.iter().filter(|&&j| j as usize > i) {
                let now = d2(&self.positions, i, j as usize);
                found.least_m = found.least_m.min(now.sqrt().max(min_d));
                if now < self.close_below && (self.k == 0 || d2(&self.previous, i, j as usize) >= self.close_below) {
                    found.onsets += 1;
                }
            }
        }
        found
    }

    /// A mission's supervisor: the current phase's exit, checked on the sensed state
    /// before the robots decide (docs/missions.md).
    fn supervise(&mut self) {
        let Some(mission) = self.mission.as_mut() else { return };
        let readings = if self.readings.is_empty() { &self.values } else { &self.readings };
        let seen = Seen {
            positions: &self.positions,
            values: &self.values,
            readings,
            working: &self.alive,
            space: self.scenario.space,
        };
        mission.update(&self.scenario.mission, self.k, &seen);
    }

    /// The mission's state, when the scenario is a mission.
    #[must_use]
    pub fn mission(&self) -> Option<&MissionState> {
        self.mission.as_ref()
    }

    fn view(&self) -> SwarmView<'_> {
        let readings = if self.readings.is_empty() { &self.values } else { &self.readings };
        let heard = match self.world.as_deref() {
            Some(w) if self.scenario.world.comm.is_some() => {
                (&w.heard_positions[..], &w.heard_readings[..], &w.heard_bearings[..])
            }
            _ => (&[][..], &[][..], &[][..]),
        };
        let marks = self.mission.as_ref().map_or(&[][..], |m| &m.marks[..]);
        let phase_step = self.mission.as_ref().and_then(|m| m.changes.last()).map_or(0, |c| c.k);
        SwarmView {
            marks,
            phase_step,
            ..snapshot(
                &self.scenario,
                self.k,
                &self.positions,
                &self.headings,
                readings,
                &self.directions,
                heard,
                &self.robots,
                &self.neighbors,
            )
        }
    }

    /// Stages 3 and 4, block by block: each behaviour's weighted vectors, summed
    /// avoidance first and then in scenario order; a robot's bearing keeps its previous
    /// value when the sum vanishes.
    fn decide(&mut self) -> Result<(), EngineError> {
        // What the decision writes is taken out while the view borrows the rest.
        let (mut next, mut bearings) = (std::mem::take(&mut self.next_directions), std::mem::take(&mut self.bearings));
        let mut throttles = std::mem::take(&mut self.throttles);
        let mut scratch = std::mem::take(&mut self.block);
        let view = SwarmView { failures: Some(&self.failures), ..self.view() };
        let behaviors = &self.scenario.behaviors;
        let phase = self.mission.as_ref().map_or(&[][..], |m| &self.scenario.mission.phases[m.phase()].behaviors[..]);
        let avoid = Weighting { gain: self.scenario.swarm.avoid_gain, normalize: false };
        let obstacles = &self.scenario.world.obstacles[..];
        let (alive, last) = (&self.alive, &self.directions);
        let (close_below, min_d, space) = (self.close_below, view.min_distance_m(), view.space);
        let units = self.units;
        let previous = (self.k > 0).then_some(self.previous.as_slice());
        let decide_block =
            |scratch: &mut BlockScratch, b: usize, dirs: &mut [[f64; 2]], phis: &mut [f64], speeds: &mut [f64]| {
                let start = b * BLOCK_ROBOTS;
                let block = start..start + dirs.len();
                scratch.records.fill(&view, block.clone(), units);
                // The pairs, for the metrics: each close pair once, from its lower slot, new
                // when it was not close at the previous sample.
                let r = &scratch.records;
                let onsets = match previous {
                    // Robots without size never touch.
                    _ if close_below == f64::NEG_INFINITY => 0,
                    None => r.count_pairs_within(close_below, |_, _| true),
                    Some(p) => r.count_pairs_within(close_below, |i, j| {
                        let o = space.offset(p[i], p[j]);
                        o[0] * o[0] + o[1] * o[1] >= close_below
                    }),
                };
                let least = r.least_squared();
                let least_m = if least < f64::INFINITY { least.sqrt().max(min_d) } else { least };
                let pairs = Pairs { least_m, onsets };
                let view = view.with_records(&scratch.records);
                let sums = &mut scratch.sums;
                sums.clear();
                sums.resize(dirs.len(), [0.0; 2]);
                Avoid.add_weighted(&view, avoid, sums);
                // The obstacles' terms follow the robots' in V_avoid, in file order.
                if !obstacles.is_empty() {
                    for (k, i) in block.clone().enumerate() {
                        for o in obstacles {
                            if let Some(v) = o.avoidance(view.positions[i], view.avoid_range_m) {
                                avoid.add_to(&mut sums[k], v);
                            }
                        }
                    }
                }
                for b in behaviors.iter().chain(phase) {
                    b.behavior.add_weighted(&view, b.weighting, sums);
                }
                for ((k, i), (dir, v)) in block.enumerate().zip(dirs.iter_mut().zip(sums.iter())) {
                    *dir = last[i];
                    let n = (v[0] * v[0] + v[1] * v[1]).sqrt();
                    // A failed robot keeps its last speed (a stuck one moves on at it).
                    if alive[i]
                        && let Some(speed) = speeds.get_mut(k)
                    {
                        *speed = if n > 1e-12 { n } else { 0.0 };
                    }
                    if alive[i] && n > 1e-12 {
                        *dir = [v[0] / n, v[1] / n];
                        if let Some(phi) = phis.get_mut(k) {
                            *phi = libm::atan2(v[1], v[0]);
                        }
                    }
                }
                pairs
            };
        // The least distance and the onset count do not depend on the order blocks
        // are combined in.
        let blocks = chunks(&mut next, BLOCK_ROBOTS);
        let (init, none) = (BlockScratch::default, || Pairs::NONE);
        let pairs = match (self.wants_samples, throttles.is_empty()) {
            (true, true) => {
                let with_bearings = zip(blocks, chunks(&mut bearings, BLOCK_ROBOTS));
                let decide = |s: &mut BlockScratch, b, (dirs, phis)| decide_block(s, b, dirs, phis, &mut []);
                self.exec.map_reduce(with_bearings, &mut scratch, init, decide, none, Pairs::and)
            }
            (false, true) => {
                let decide = |s: &mut BlockScratch, b, dirs| decide_block(s, b, dirs, &mut [], &mut []);
                self.exec.map_reduce(blocks, &mut scratch, init, decide, none, Pairs::and)
            }
            (true, false) => {
                let lanes = zip(zip(blocks, chunks(&mut bearings, BLOCK_ROBOTS)), chunks(&mut throttles, BLOCK_ROBOTS));
                let decide = |s: &mut BlockScratch, b, ((dirs, phis), v)| decide_block(s, b, dirs, phis, v);
                self.exec.map_reduce(lanes, &mut scratch, init, decide, none, Pairs::and)
            }
            (false, false) => {
                let lanes = zip(blocks, chunks(&mut throttles, BLOCK_ROBOTS));
                let decide = |s: &mut BlockScratch, b, (dirs, v)| decide_block(s, b, dirs, &mut [], v);
                self.exec.map_reduce(lanes, &mut scratch, init, decide, none, Pairs::and)
            }
        };
        (self.pairs, self.block, self.bearings, self.throttles) = (pairs, scratch, bearings, throttles);
        if self.scenario.world.failures.is_some() || self.scenario.world.comm.is_some() {
            self.pairs = self.physical_pairs();
        }
        // A behaviour that could not decide (a Python exception) ends the run here.
        if let Some(failure) = self.failures.take() {
            self.next_directions = next;
            return Err(EngineError::Behavior { step: self.k, time_s: self.time(), failure });
        }
        // This step's bearings become the current ones; the last step's buffer is next.
        self.next_directions = std::mem::replace(&mut self.directions, next);
        match self.directions.iter().position(|d| !(d[0].is_finite() && d[1].is_finite())) {
            Some(i) => Err(self.non_finite(i, "bearing command")),
            None => Ok(()),
        }
    }

    /// The sample of the current step.
    fn sample(&self) -> Sample<'_> {
        Sample {
            k: self.k,
            last: self.steps,
            time_s: self.time(),
            positions: &self.positions,
            previous_positions: (self.k > 0).then_some(self.previous.as_slice()),
            headings: &self.headings,
            values: &self.values,
            gradients: (!self.gradients.is_empty()).then_some(self.gradients.as_slice()),
            directions: &self.directions,
            bearings: self.wants_samples.then_some(self.bearings.as_slice()),
            alive: &self.alive,
            robots: &self.robots,
            slots: &self.slots,
            moved_from: self.reordered.then(|| self.searcher.order()),
            closest_pair_m: (self.pairs.least_m < f64::INFINITY).then_some(self.pairs.least_m),
            contact_onsets: self.pairs.onsets,
            obstacle_stops: self.world.as_deref().map_or(0, |w| w.stops),
            space: self.scenario.space,
            phase: self.mission.as_ref().map(MissionState::phase),
            change: self.mission.as_ref().and_then(|m| m.changes.last().copied()).filter(|c| c.k == self.k),
            view: self.view(),
        }
    }

    /// Stages 5 and 6: desired velocity `v* = M_v V / |V|`, through the robot model,
    /// then `p += dt v` (wrapped on a torus), `theta += dt omega`. In the real world the
    /// bearing and speed carry the actuation noise, a robot stuck after failing moves on
    /// its last bearing, and a move into an obstacle stops at its boundary.
    fn actuate(&mut self) -> Result<(), EngineError> {
        let dt = self.scenario.dt_s;
        let speed = self.scenario.swarm.speed_mps;
        let space = self.scenario.space;
        let robot = &self.scenario.robot;
        let decay = self.decay;
        let first = self.k == 0;
        let (alive, directions) = (&self.alive, &self.directions);
        let world = &self.scenario.world;
        let failed = self.world.as_deref().map(|w| &w.failed[..]);
        let (robots, k, seed) = (&self.robots[..], self.k, self.scenario.seed);
        let throttles = &self.throttles[..];
        // The robot's bearing and speed this step, when it moves.
        let command = |i: usize| -> Option<([f64; 2], f64)> {
            let speed = throttles.get(i).map_or(speed, |t| t.min(speed));
            let Some(failed) = failed else { return alive[i].then_some((directions[i], speed)) };
            let r = robot_in(robots, i);
            if !alive[i] && !failed[r].is_some_and(FailureMode::moves) {
                return None;
            }
            let d = directions[i];
            match &world.actuation {
                None => Some((d, speed)),
                Some(a) => {
                    let (turn, factor) = a.draws(r, k, seed);
                    let (sin, cos) = libm::sincos(turn);
                    Some(([d[0] * cos - d[1] * sin, d[0] * sin + d[1] * cos], speed * factor))
                }
            }
        };
        let obstacles = &world.obstacles[..];
        // A point robot has no wheel state (`wheels` is empty): `v = v*`, `omega = 0`.
        // Returns the squared length of the move, and 1 if an obstacle stopped it.
        let move_one = |i: usize, p: &[f64; 2], next: &mut [f64; 2], theta: &mut f64, wheel: Option<&mut [f64; 3]>| {
            let Some((d, speed)) = command(i) else {
                *next = *p;
                return Moves::NONE;
            };
            let v_star = [speed * d[0], speed * d[1]];
            let (v, omega) = match (robot, wheel) {
                (RobotModel::Omnibot(bot), Some(w)) => bot.step(*theta, v_star, w, decay, first),
                _ => (v_star, 0.0),
            };
            let step = [dt * v[0], dt * v[1]];
            let mut to = [p[0] + step[0], p[1] + step[1]];
            let mut stops = 0;
            if !obstacles.is_empty()
                && let Some(at) = obstacles::stop(obstacles, *p, to)
            {
                to = at;
                stops = 1;
            }
            *next = space.wrap(to);
            *theta += dt * omega;
            Moves { longest2: step[0] * step[0] + step[1] * step[1], stops }
        };
        let (positions, next, headings) = (&self.positions, &mut self.previous, &mut self.headings);
        let moves = zip(&mut next[..], &mut headings[..]);
        let done = if self.wheels.is_empty() {
            let one = |(): &mut (), i, (n, th)| move_one(i, &positions[i], n, th, None);
            self.exec.map_reduce(moves, &mut (), || (), one, || Moves::NONE, Moves::and)
        } else {
            let one = |(): &mut (), i, ((n, th), w)| move_one(i, &positions[i], n, th, Some(w));
            self.exec.map_reduce(zip(moves, &mut self.wheels[..]), &mut (), || (), one, || Moves::NONE, Moves::and)
        };
        if let Some(w) = self.world.as_deref_mut() {
            w.stops = done.stops;
        }
        std::mem::swap(&mut self.positions, &mut self.previous);
        self.searcher.moved(done.longest2.sqrt());
        match self.positions.iter().position(|p| !(p[0].is_finite() && p[1].is_finite())) {
            Some(i) => Err(self.non_finite(i, "position")),
            None => Ok(()),
        }
    }

    /// The decision half of a step on measured state (testbed mode, [`crate::Controller`]):
    /// robot `r` is at `poses[r]` (x, y, heading) and its sensor reads `values[r]`, or it
    /// has no fresh data (`fresh[r]` false: it is left out, as a failed robot is, and
    /// keeps its last bearing). Runs the sensor model, the neighbours (and the message
    /// model), the behaviours and the conversion exactly as [`Simulation::step`] does;
    /// the robots do not move. The step's sample goes to `observer` (its `values` are
    /// the measured readings). Returns each robot's unit bearing and `phi`, robot order.
    pub(crate) fn decide_on(
        &mut self,
        poses: &[[f64; 3]],
        values: &[f64],
        fresh: &[bool],
        observer: &mut dyn Observer,
    ) -> Result<(Vec<[f64; 2]>, Vec<f64>), EngineError> {
        let n = self.positions.len();
        if self.k == 0 {
            // The bearings start at the measured headings, as a run's at its initial ones.
            self.wants_samples = true;
            // (A robot with no data yet keeps its scenario's start until it has some.)
            for (r, pose) in poses.iter().enumerate().filter(|(r, _)| fresh[*r]) {
                self.headings[r] = pose[2];
                let (sin, cos) = libm::sincos(pose[2]);
                self.directions[r] = [cos, sin];
            }
            self.bearings.clone_from(&self.headings);
            self.slots.clone_from(&self.robots);
        }
        // The measured state, slot by slot; the longest move tells the search when its
        // candidates may be stale (as the simulator's own moves do).
        let space = self.scenario.space;
        let mut longest = 0.0_f64;
        for r in 0..n {
            let i = if self.slots.is_empty() { r } else { self.slots[r] as usize };
            let p = space.wrap([poses[r][0], poses[r][1]]);
            if self.k > 0 && fresh[r] {
                let o = space.offset(self.positions[i], p);
                longest = longest.max((o[0] * o[0] + o[1] * o[1]).sqrt());
            }
            if fresh[r] {
                self.previous[i] = self.positions[i];
                self.positions[i] = p;
                self.headings[i] = poses[r][2];
                self.values[i] = values[r];
            }
            self.alive[i] = fresh[r];
            if let Some(b) = self.broadcasting.get_mut(i) {
                *b = fresh[r];
            }
        }
        if self.k > 0 {
            self.searcher.moved(longest);
        }
        self.reorder();
        self.read();
        self.supervise();
        self.find_neighbors()?;
        self.decide()?;
        observer.observe(&self.sample());
        let (directions, phis) = (self.in_robot_order(&self.directions), self.in_robot_order(&self.bearings));
        self.k += 1;
        Ok((directions, phis))
    }

    /// Each robot's speed at the last decision, robot order: `M_v`, or under
    /// `swarm.command = "velocity"` `min(|V_i|, M_v)`.
    #[must_use]
    pub fn speeds(&self) -> Vec<f64> {
        let speed = self.scenario.swarm.speed_mps;
        if self.throttles.is_empty() {
            return vec![speed; self.positions.len()];
        }
        self.in_robot_order(&self.throttles).into_iter().map(|t| t.min(speed)).collect()
    }

    /// The scenario being stepped.
    #[must_use]
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// Current positions, in robot order.
    #[must_use]
    pub fn positions(&self) -> Vec<[f64; 2]> {
        self.in_robot_order(&self.positions)
    }

    /// Current headings, in robot order.
    #[must_use]
    pub fn headings(&self) -> Vec<f64> {
        self.in_robot_order(&self.headings)
    }

    fn in_robot_order<T: Copy>(&self, data: &[T]) -> Vec<T> {
        if self.slots.is_empty() { data.to_vec() } else { self.slots.iter().map(|&s| data[s as usize]).collect() }
    }

    /// The next sample's index.
    #[must_use]
    pub fn k(&self) -> usize {
        self.k
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use sans_behavior::Registry;

    use super::*;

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
        fn observe(&mut self, s: &Sample<'_>) {
            assert_eq!(s.k, self.positions.len(), "samples come in order");
            self.positions.push((0..s.len()).map(|r| s.positions[s.slot(r)]).collect());
            self.bearings.push((0..s.len()).map(|r| s.bearing(s.slot(r))).collect());
            self.onsets.push(s.contact_onsets);
            self.reordered += usize::from(s.robots.iter().enumerate().any(|(i, &r)| r as usize != i));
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
