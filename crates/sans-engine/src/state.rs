//! What a step reads and writes: the swarm's state ([`SwarmState`], per-robot arrays in
//! slot order and the tables' states) and the step's scratch ([`Workspace`]).
//!
//! The state is struct-of-arrays indexed by *slot*. Small swarms keep slots equal to
//! robot numbers; large ones (the grid search) keep them in the grid's cell order,
//! re-sorted whenever the grid is rebuilt, so that a robot's neighbours sit near it in
//! memory and a row of cells is one run of slots. Robot numbers travel with the state
//! (`robots`, and its inverse `slots`), so the coincident rule, the random draws and
//! every output stay in robot terms.

use std::sync::atomic::AtomicI32;

use sans_behavior::sums::{NeighborSums, Reads};
use sans_behavior::{Failures, Needs, Neighbors, Records, sqrt_below};
use sans_robot::RobotModel;

use crate::exec::Exec;
use crate::mission::MissionState;
use crate::neighbors::{AvoidRange, NeighborSearch, Ranges, Searcher};
use crate::real_world::State as WorldState;
use crate::scenario::Scenario;

/// The one clock of a step: its index and its time (the simulation's `k dt`, the
/// controller's measured `t`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clock {
    /// `k`, the step (and sample) being taken.
    pub k: usize,
    /// `t_k`, seconds since the start.
    pub time_s: f64,
    /// `dt`, seconds: the scenario's step, the testbed's control period.
    pub dt_s: f64,
    /// `K`, the last sample's index.
    pub last: usize,
}

impl Clock {
    /// Step `k` of a simulation: `t_k = k dt`.
    #[must_use]
    pub fn at(k: usize, dt_s: f64, last: usize) -> Clock {
        Clock { k, time_s: k as f64 * dt_s, dt_s, last }
    }
}

/// What a step found about pairs of neighbours, for the metrics (from the neighbour
/// records, so with no second pass over the lists).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Pairs {
    /// The least `d_ij` over neighbour pairs (`Neighbor::at`'s distance), infinite when
    /// no robot has a neighbour.
    pub least_m: f64,
    /// Neighbour pairs closer than `2 r` that were not at the previous sample (every
    /// such pair at sample 0): model.md's contact onsets.
    pub onsets: u64,
}

impl Pairs {
    pub const NONE: Pairs = Pairs { least_m: f64::INFINITY, onsets: 0 };

    pub fn and(self, other: Pairs) -> Pairs {
        Pairs { least_m: self.least_m.min(other.least_m), onsets: self.onsets + other.onsets }
    }
}

/// The swarm's state, slot by slot, and the state of the scenario's tables (the real
/// world's histories, the mission's phase). Everything a stage reads of the swarm is
/// here; nothing here is scratch.
#[allow(clippy::struct_excessive_bools, reason = "independent facts of one run")]
pub struct SwarmState {
    pub(crate) clock: Clock,
    pub(crate) positions: Vec<[f64; 2]>,
    /// The positions at the previous sample (from sample 1 on); the next move writes
    /// into it, and the two are swapped.
    pub(crate) previous: Vec<[f64; 2]>,
    pub(crate) headings: Vec<f64>,
    /// Bearings as unit vectors: this step's once `decide` ran, else the last step's.
    pub(crate) directions: Vec<[f64; 2]>,
    /// `phi_i`, radians, kept only when an observer wants it.
    pub(crate) bearings: Vec<f64>,
    /// Under `swarm.command = "velocity"`, each robot's `|V_i|` from this step's
    /// decision, m/s (its speed is that, at most `M_v`); empty otherwise.
    pub(crate) throttles: Vec<f64>,
    /// Whether samples carry the bearings and the slots (an observer asked).
    pub(crate) wants_samples: bool,
    /// The omnibot's wheel states; empty for a point robot.
    pub(crate) wheels: Vec<[f64; 3]>,
    /// Which robots work (sense, decide and move): all but the failed ones.
    pub(crate) alive: Vec<bool>,
    /// Which robots are heard: all but the silent failed ones; empty without failures
    /// (then `alive`).
    pub(crate) broadcasting: Vec<bool>,
    /// `s_i = F(p_i)`, the true values (the testbed's: the measured readings).
    pub(crate) values: Vec<f64>,
    /// The readings behaviours use and broadcast, when they can differ from the true
    /// values (a sensor model, failed robots); empty otherwise (then `values`).
    pub(crate) readings: Vec<f64>,
    /// `grad F(p_i)`, filled with the readings only when an observer wants it.
    pub(crate) gradients: Vec<[f64; 2]>,
    /// The robot number in each slot, and each robot's slot (empty while equal).
    pub(crate) robots: Vec<u32>,
    pub(crate) slots: Vec<u32>,
    /// Whether this step's reorder moved the slots.
    pub(crate) reordered: bool,
    /// This step's neighbour lists (the last ones written, where `lists_written` is
    /// false).
    pub(crate) neighbors: Neighbors,
    /// Whether this step's search wrote the lists (not only the sums).
    pub(crate) lists_written: bool,
    /// What the step found about pairs (for the metrics).
    pub(crate) pairs: Pairs,
    /// The real world's state, when any of its models is on.
    pub(crate) world: Option<Box<WorldState>>,
    /// The mission's phase and marks, when the scenario has `[[phase]]`s.
    pub(crate) mission: Option<MissionState>,
    /// Each robot's discrete state under the first deciding behaviour that has one
    /// ([`Needs::STATES`]), written by `decide` (each block its own slots) when a
    /// recorder reads them; empty otherwise.
    pub(crate) states: Vec<AtomicI32>,
}

/// A block's working memory in the decision stage.
#[derive(Debug, Default)]
pub(crate) struct BlockScratch {
    pub records: Records,
    pub sums: Vec<[f64; 2]>,
    /// The block's states, while its behaviours decide.
    pub states: Vec<Option<i32>>,
}

/// The step's scratch and fixed settings: buffers kept from step to step so that a step
/// allocates nothing, the neighbour search's own state, and constants of the run.
pub struct Workspace {
    /// The buffer `decide` writes into (then swapped with the state's `directions`).
    pub(crate) next_directions: Vec<[f64; 2]>,
    pub(crate) block: BlockScratch,
    pub(crate) searcher: Searcher,
    pub(crate) exec: Exec,
    /// Where this run's behaviours report a failure during a step.
    pub(crate) failures: Failures,
    /// `d^2 < close_below` exactly when `max(d, 1e-9 R_a) < 2 r` (the pair touches).
    pub(crate) close_below: f64,
    /// Whether a behaviour reads the neighbours' distances and unit vectors.
    pub(crate) units: bool,
    /// The omnibot's wheel decay over one step (0 for a point robot).
    pub(crate) decay: f64,
    /// Whether the search may find the robots' neighbour sums in place of their lists
    /// in this run ([`sans_behavior::sums`]): the scenario's behaviours read those sums
    /// alone ([`sums_suffice`]), and no stage reads the lists.
    pub(crate) sums_allowed: bool,
    /// Avoidance's constants for the sums (found once).
    pub(crate) avoid: AvoidRange,
    /// This step's neighbour sums, where the search wrote no lists
    /// (`SwarmState::lists_written`).
    pub(crate) sums: NeighborSums,
}

/// Whether `scenario`'s steps need no neighbour list but the robots' sums over them
/// ([`sans_behavior::sums`]): every behaviour reads its neighbours' mean offset, mean
/// bearing or nothing (avoidance, always on, its own sum), with no mission (whose
/// phases may read more), no message model (the others heard as they were), no
/// failures (every robot heard) and no contacts to count (robots without size).
pub(crate) fn sums_suffice(scenario: &Scenario) -> bool {
    let world = &scenario.world;
    scenario.mission.is_empty()
        && world.comm.is_none()
        && world.failures.is_none()
        && close_below(scenario) == f64::NEG_INFINITY
        && scenario.behaviors.iter().all(|b| b.behavior.reads() != Reads::Lists)
}

/// The robot number in slot `i` (`robots` empty: slots are robot numbers).
pub(crate) fn robot_in(robots: &[u32], i: usize) -> usize {
    if robots.is_empty() { i } else { robots[i] as usize }
}

/// `d^2 < close_below` exactly when `max(d, 1e-9 R_a) < 2 r`: the robots touch.
fn close_below(scenario: &Scenario) -> f64 {
    let (close, coincident) = (2.0 * scenario.swarm.robot_radius_m, 1e-9 * scenario.swarm.avoid_range_m);
    if coincident < close { sqrt_below(close) } else { f64::NEG_INFINITY }
}

impl SwarmState {
    /// The swarm of `scenario` at its initial conditions, and the workspace its steps use.
    /// `start`: the start already drawn for this scenario by the resource check, if any.
    pub(crate) fn new(
        scenario: &Scenario,
        search: NeighborSearch,
        start: Option<crate::resources::Start>,
    ) -> (SwarmState, Workspace) {
        let n = scenario.swarm.count;
        let (mut positions, headings) = match start {
            Some(s) => (s.positions, s.headings),
            None => scenario
                .initial
                .place_outside(n, scenario.seed, scenario.field.domain(), &scenario.world.obstacles)
                .unwrap_or_else(|_| scenario.initial.place(n, scenario.seed, scenario.field.domain())),
        };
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
        let robots = if searcher.uses_grid(n) { (0..n as u32).collect() } else { Vec::new() };
        let steps = scenario.steps();
        let world = (!scenario.world.is_off())
            .then(|| Box::new(WorldState::new(&scenario.world, n, scenario.dt_s, steps, scenario.seed)));
        let mission = (!scenario.mission.is_empty()).then(|| {
            MissionState::new(&scenario.mission, &scenario.field, scenario.metrics.success_radius_m, scenario.dt_s)
        });
        let state = SwarmState {
            clock: Clock::at(0, scenario.dt_s, steps),
            previous: positions.clone(),
            positions,
            directions: directions.clone(),
            bearings: Vec::new(),
            throttles: if scenario.swarm.velocity_command { vec![0.0; n] } else { Vec::new() },
            wants_samples: false,
            headings,
            // Wheel states only for a robot model that has wheels.
            wheels: if matches!(scenario.robot, RobotModel::Point) { Vec::new() } else { vec![[0.0; 3]; n] },
            alive: vec![true; n],
            broadcasting: if scenario.world.failures.is_some() { vec![true; n] } else { Vec::new() },
            values: vec![0.0; n],
            readings: if scenario.world.has_readings() { vec![0.0; n] } else { Vec::new() },
            gradients: Vec::new(),
            robots,
            slots: Vec::new(),
            reordered: false,
            neighbors: Neighbors::new(n),
            lists_written: true,
            pairs: Pairs::NONE,
            world,
            mission,
            states: Vec::new(),
        };
        let work = Workspace {
            next_directions: directions,
            block: BlockScratch::default(),
            searcher,
            exec: Exec::for_robots(n),
            failures: Failures::default(),
            close_below: close_below(scenario),
            units: scenario.all_behaviors().any(|b| b.behavior.needs().contains(Needs::UNIT_VECTORS)),
            decay,
            sums_allowed: false,
            avoid: AvoidRange::of(scenario.swarm.avoid_range_m),
            sums: NeighborSums::default(),
        };
        (state, work)
    }

    /// The clock of the step being taken (or, between steps, of the next one).
    #[must_use]
    pub fn clock(&self) -> Clock {
        self.clock
    }

    /// The number of robots.
    #[must_use]
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// Whether the swarm is empty.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// Positions, slot order.
    #[must_use]
    pub fn positions(&self) -> &[[f64; 2]] {
        &self.positions
    }

    /// Headings, slot order.
    #[must_use]
    pub fn headings(&self) -> &[f64] {
        &self.headings
    }

    /// The true values `F(p_i)` (the testbed's: the measured readings), slot order.
    #[must_use]
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// The readings behaviours use (the sensor model's), slot order.
    #[must_use]
    pub fn readings(&self) -> &[f64] {
        if self.readings.is_empty() { &self.values } else { &self.readings }
    }

    /// The unit bearings, slot order.
    #[must_use]
    pub fn directions(&self) -> &[[f64; 2]] {
        &self.directions
    }

    /// Which robots work, slot order.
    #[must_use]
    pub fn working(&self) -> &[bool] {
        &self.alive
    }

    /// This step's neighbour lists, slot order; `None` where the step's search found
    /// the robots' sums over their neighbours in their place (no stage, observer or
    /// behaviour read the lists: [`crate::Observer::reads_neighbor_lists`]).
    #[must_use]
    pub fn neighbors(&self) -> Option<&Neighbors> {
        self.lists_written.then_some(&self.neighbors)
    }

    /// The robot number in slot `i`.
    #[must_use]
    pub fn robot(&self, i: usize) -> usize {
        robot_in(&self.robots, i)
    }

    /// Robot `r`'s slot.
    #[must_use]
    pub fn slot(&self, r: usize) -> usize {
        crate::observer::slot_of(&self.robots, &self.slots, r)
    }

    /// The mission's state, when the scenario is a mission.
    #[must_use]
    pub fn mission(&self) -> Option<&MissionState> {
        self.mission.as_ref()
    }

    /// `data` (one entry per slot) in robot order.
    #[must_use]
    pub fn in_robot_order<T: Copy>(&self, data: &[T]) -> Vec<T> {
        if self.robots.is_empty() {
            return data.to_vec();
        }
        if !self.slots.is_empty() {
            return self.slots.iter().map(|&s| data[s as usize]).collect();
        }
        let mut out = data.to_vec();
        for (i, &r) in self.robots.iter().enumerate() {
            out[r as usize] = data[i];
        }
        out
    }
}
