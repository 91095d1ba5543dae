//! The built-in stages of the step (spec/model.md's stages, in [`crate::Schedule`]'s
//! order), each a function of the [`Step`] it runs in.

use std::sync::atomic::{AtomicI32, Ordering};

use sans_behavior::random::{LANES, lane_keys, purpose, uniform_lanes};
use sans_behavior::{Avoid, Configured, Decide, Needs, Records, Space, SwarmView, Weighting};
use sans_robot::RobotModel;

use crate::error::EngineError;
use crate::exec::{chunks, refill, zip};
use crate::mission::Seen;
use crate::observer::{Sample, permute};
use crate::obstacles;
use crate::real_world::FailureMode;
use crate::scenario::Scenario;
use crate::schedule::{Stage, StageKind, Step};
use crate::state::{BlockScratch, Pairs, SwarmState, Workspace, robot_in};

/// Robots per block of the decision stage: a block's neighbour records are computed
/// together, column by column (a loop that vectorises), and each behaviour then runs
/// over the whole block ([`sans_behavior::Decide::add_weighted`]). A robot's result never depends on
/// its block.
pub const BLOCK_ROBOTS: usize = 64;

/// Robots per chunk of a per-robot draw across threads (each draw keyed by its robot,
/// so no result depends on the chunks).
const DRAW_ROBOTS: usize = 1024;

/// A built-in stage: its name, kind and function.
struct Builtin {
    name: &'static str,
    kind: StageKind,
    run: fn(&mut Step<'_>) -> Result<(), EngineError>,
    /// Whether it does anything in a run of the scenario (its table is there).
    active: fn(&Scenario) -> bool,
}

impl Stage for Builtin {
    fn name(&self) -> &'static str {
        self.name
    }

    fn kind(&self) -> StageKind {
        self.kind
    }

    fn run(&mut self, step: &mut Step<'_>) -> Result<(), EngineError> {
        (self.run)(step)
    }

    fn is_active(&self, scenario: &Scenario) -> bool {
        (self.active)(scenario)
    }

    /// `decide` reads the lists as records, and reads the sums instead where the
    /// search found them; `contacts` runs only where the sums do not stand in.
    fn reads_neighbor_lists(&self) -> bool {
        false
    }
}

/// The built-in stages, in order.
pub(crate) fn standard() -> Vec<Box<dyn Stage>> {
    use StageKind::{Control, Measurement, Plant};
    let stage = |name, kind, run, active| Box::new(Builtin { name, kind, run, active }) as Box<dyn Stage>;
    let always = |_: &Scenario| true;
    // A stage whose table is absent does nothing (its function's first lines say so):
    // at five robots the call and the check were a tenth of the step.
    vec![
        stage("measure", Measurement, measure, always),
        stage("reorder", Control, reorder, always),
        stage("fail", Plant, fail, |s| !s.world.is_off() && s.world.failures.is_some()),
        stage("sense", Plant, sense, always),
        stage("read", Control, read, |s| !s.world.is_off() && s.world.has_readings()),
        stage("supervise", Control, supervise, |s| !s.mission.is_empty()),
        stage("hear", Control, hear, always),
        stage("decide", Control, decide, always),
        stage("contacts", Control, contacts, |s| {
            !s.world.is_off() && (s.world.failures.is_some() || s.world.comm.is_some())
        }),
        stage("observe", Control, observe, always),
        stage("actuate", Plant, actuate, always),
    ]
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

/// An error naming robot number (not slot) of slot `i`.
fn non_finite(state: &SwarmState, i: usize, what: &'static str) -> EngineError {
    let robot = robot_in(&state.robots, i);
    EngineError::NonFinite { step: state.clock.k, robot, time_s: state.clock.time_s, what }
}

/// `measure`: the measured poses and readings become the state (a robot without fresh
/// data keeps its last ones and stops working for the step); the longest move tells
/// the search when its candidates may be stale, as the simulator's own moves do.
fn measure(step: &mut Step<'_>) -> Result<(), EngineError> {
    let Some(m) = step.measured else { return Ok(()) };
    let (state, space) = (&mut *step.state, step.scenario.space);
    let n = state.positions.len();
    if state.clock.k == 0 {
        // The bearings start at the measured headings, as a run's at its initial ones
        // (a robot with no data yet keeps its scenario's start until it has some).
        for (r, pose) in m.poses.iter().enumerate().filter(|(r, _)| m.fresh[*r]) {
            state.headings[r] = pose[2];
            let (sin, cos) = libm::sincos(pose[2]);
            state.directions[r] = [cos, sin];
        }
        state.bearings.clone_from(&state.headings);
    }
    let mut longest = 0.0_f64;
    for r in 0..n {
        let i = if state.slots.is_empty() { r } else { state.slots[r] as usize };
        let fresh = m.fresh[r];
        let p = space.wrap([m.poses[r][0], m.poses[r][1]]);
        if state.clock.k > 0 && fresh {
            let o = space.offset(state.positions[i], p);
            longest = longest.max((o[0] * o[0] + o[1] * o[1]).sqrt());
        }
        if fresh {
            state.previous[i] = state.positions[i];
            state.positions[i] = p;
            state.headings[i] = m.poses[r][2];
            state.values[i] = m.readings[r];
        }
        state.alive[i] = fresh;
        if let Some(b) = state.broadcasting.get_mut(i) {
            *b = fresh;
        }
    }
    if state.clock.k > 0 {
        step.work.searcher.moved(longest);
    }
    if let Some(w) = state.world.as_deref_mut() {
        w.moved_m = longest;
    }
    Ok(())
}

/// `reorder`: when the grid is rebuilt, every per-slot array follows the permutation
/// that puts the slots in cell order (large swarms; no result depends on it).
fn reorder(step: &mut Step<'_>) -> Result<(), EngineError> {
    let (state, work) = (&mut *step.state, &mut *step.work);
    let heard = if state.broadcasting.is_empty() { &state.alive } else { &state.broadcasting };
    let Some(order) = work.searcher.rebuild(&state.positions, heard, work.exec) else {
        state.reordered = false;
        return Ok(());
    };
    // The 16-byte arrays go through the buffer `decide` writes next, whose contents no
    // one reads before `decide` writes every slot: at a million robots that is 16 MB
    // the reorder does not allocate while the last step's lists are still held.
    for data in [&mut state.positions, &mut state.previous, &mut state.directions] {
        permute(data, order, &mut work.next_directions);
    }
    permute_each([&mut state.headings, &mut state.bearings, &mut state.throttles, &mut state.readings], order);
    permute_each([&mut state.wheels], order);
    permute_each([&mut state.alive, &mut state.broadcasting], order);
    permute_each([&mut state.robots], order);
    crate::resources::give_back_freed(state.positions.len());
    if state.wants_samples {
        state.slots.resize(state.robots.len(), 0);
        for (slot, &r) in state.robots.iter().enumerate() {
            state.slots[r as usize] = slot as u32;
        }
    }
    state.reordered = true;
    Ok(())
}

/// [`permute`] of each of `arrays` through one buffer of their own, freed on return: at a
/// million robots a buffer is up to 24 MB (the wheels), and a reorder comes when the
/// state (with the last step's lists) is at its largest, so one type's buffer is held at
/// a time.
fn permute_each<T: Copy + Send + Sync, const N: usize>(arrays: [&mut Vec<T>; N], order: &[u32]) {
    let mut buffer = Vec::new();
    for data in arrays {
        permute(data, order, &mut buffer);
    }
}

/// `fail`: at the start of the step the robots that fail now stop working (and,
/// silent, stop being heard). Nothing when no failures are configured.
fn fail(step: &mut Step<'_>) -> Result<(), EngineError> {
    let (scenario, state, exec) = (step.scenario, &mut *step.state, step.work.exec);
    let Some(world_state) = state.world.as_deref_mut() else { return Ok(()) };
    if scenario.world.failures.is_none() {
        return Ok(());
    }
    let (world, k, seed, robots) = (&scenario.world, state.clock.k, scenario.seed, &state.robots);
    // The draws across threads, each keyed by its robot's number, [`LANES`] at a time.
    let drawn = &*world_state;
    let lanes = zip(chunks(&mut state.alive[..], DRAW_ROBOTS), chunks(&mut state.broadcasting[..], DRAW_ROBOTS));
    exec.for_each(lanes, |c, (alive, heard): (&mut [bool], &mut [bool])| {
        let start = c * DRAW_ROBOTS;
        let n = alive.len().min(heard.len());
        for b in (0..n).step_by(LANES) {
            let m = LANES.min(n - b);
            let chances = if drawn.failure_chance > 0.0 {
                let lanes = lane_keys(m, |l| robot_in(robots, start + b + l) as u32);
                uniform_lanes(seed, purpose::FAILURE, k, lanes, [0; LANES])[0]
            } else {
                [0.0; LANES]
            };
            for (l, &chance) in chances.iter().enumerate().take(m) {
                let (i, r) = (b + l, robot_in(robots, start + b + l));
                if alive[i]
                    && let Some(mode) = drawn.fails_with(world, r, k, || chance)
                {
                    (alive[i], heard[i]) = (false, mode.broadcasts());
                }
            }
        }
    });
    // How the robots that failed now failed, by robot number (the same draw again).
    for i in (0..state.alive.len()).filter(|&i| !state.alive[i]) {
        let r = robot_in(robots, i);
        if world_state.failed[r].is_none() {
            world_state.failed[r] = world_state.fails(world, r, k, seed);
        }
    }
    Ok(())
}

/// `sense`: `s_i = F(p_i, t_k)`, the true value (with the gradient, in one pass over the
/// field's terms, when an observer wants it).
fn sense(step: &mut Step<'_>) -> Result<(), EngineError> {
    let (state, exec) = (&mut *step.state, step.work.exec);
    // A field that changes in time is read as it is at the step's time `t_k`.
    let now;
    let field = if step.scenario.field.changes_in_time() {
        now = step.scenario.field.at(state.clock.time_s);
        &now
    } else {
        &*step.scenario.field
    };
    let values = zip(&mut state.values[..], &state.positions[..]);
    if state.gradients.is_empty() {
        exec.for_each(values, |_, (v, p)| *v = field.value(*p));
    } else {
        exec.for_each(zip(values, &mut state.gradients[..]), |_, ((v, p), g)| {
            (*v, *g) = field.value_and_gradient(*p);
        });
    }
    match state.values.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(non_finite(state, i, "reading")),
        None => Ok(()),
    }
}

/// `read`: the readings behaviours use, from the sensor model (or the true values); a
/// failed robot keeps its last one (its first, failing at 0).
fn read(step: &mut Step<'_>) -> Result<(), EngineError> {
    let (scenario, state) = (step.scenario, &mut *step.state);
    if state.readings.is_empty() {
        return Ok(());
    }
    let Some(world) = state.world.as_deref_mut() else { return Ok(()) };
    let (k, seed, robots) = (state.clock.k, scenario.seed, &state.robots);
    // The sensor's noise across threads, keyed by robot number; then each robot's
    // delay, lag and quantisation, robot by robot.
    if let Some(sensor) = &scenario.world.sensor {
        world.noise.resize(state.values.len(), 0.0);
        step.work.exec.for_each(chunks(&mut world.noise[..], DRAW_ROBOTS), |c, out| {
            sensor.noises(|l| robot_in(robots, c * DRAW_ROBOTS + l), k, seed, out);
        });
    }
    for i in (0..state.readings.len()).filter(|&i| state.alive[i] || k == 0) {
        let r = robot_in(robots, i);
        state.readings[i] = match &scenario.world.sensor {
            Some(sensor) => world.read_with_noise(sensor, r, k, state.values[i], world.noise[i]),
            None => state.values[i],
        };
    }
    match state.readings.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(non_finite(state, i, "sensor reading")),
        None => Ok(()),
    }
}

/// `supervise`: a mission's current phase's exit, checked on the sensed state before
/// the robots decide (docs/missions.md).
fn supervise(step: &mut Step<'_>) -> Result<(), EngineError> {
    let (scenario, state) = (step.scenario, &mut *step.state);
    let Some(mission) = state.mission.as_mut() else { return Ok(()) };
    let readings = if state.readings.is_empty() { &state.values } else { &state.readings };
    let seen = Seen {
        positions: &state.positions,
        values: &state.values,
        readings,
        working: &state.alive,
        space: scenario.space,
    };
    mission.update(&scenario.mission, state.clock, &seen);
    Ok(())
}

/// `hear`: neighbours within `R_s`, each list in the search's fixed order; under the
/// message model what each robot heard; where nothing but the behaviours' sums over
/// the neighbours is read ([`sans_behavior::sums`]), those sums and no lists.
fn hear(step: &mut Step<'_>) -> Result<(), EngineError> {
    // Asked at every step: a caller may hand each step another observer.
    let observer_reads = step.observer.reads_neighbor_lists();
    let (scenario, state, work) = (step.scenario, &mut *step.state, &mut *step.work);
    let clock = state.clock;
    // The neighbours' sums without lists (the last sample's lists are the metrics').
    let sums = work.sums_allowed
        && !observer_reads
        && clock.k != clock.last
        && state.broadcasting.is_empty()
        && work.searcher.sums_in_scan(state.positions.len());
    state.lists_written = !sums;
    let heard = if scenario.world.comm.is_some() {
        hear_messages(scenario, state, work.exec);
        Ok(())
    } else if sums {
        work.searcher
            .fill_sums(&state.positions, &state.directions, &state.robots, work.avoid, &mut work.sums, work.exec)
            .map_err(|limit| EngineError::TooManyNeighbors { step: clock.k, time_s: clock.time_s, limit })
    } else {
        let heard = if state.broadcasting.is_empty() { &state.alive } else { &state.broadcasting };
        work.searcher
            .fill(&state.positions, heard, &mut state.neighbors, work.exec)
            .map_err(|limit| EngineError::TooManyNeighbors { step: clock.k, time_s: clock.time_s, limit })
    };
    // The lists grew into new blocks and freed the ones they outgrew.
    crate::resources::give_back_freed(state.positions.len());
    heard
}

/// `hear` under the message model: every robot heard broadcasts (its position with the
/// localisation error, its reading, its bearing held from the last step); each robot
/// knows the others by what they sent `D` steps ago (at step 0 before that), less the
/// messages lost, and its own state exactly.
fn hear_messages(scenario: &Scenario, state: &mut SwarmState, exec: crate::exec::Exec) {
    let (Some(world), Some(comm)) = (state.world.as_deref_mut(), &scenario.world.comm) else { return };
    let (k, seed, n) = (state.clock.k, scenario.seed, state.positions.len());
    let robots = &state.robots;
    let robot = |i: usize| robot_in(robots, i);
    let readings = if state.readings.is_empty() { &state.values } else { &state.readings };
    let heard = if state.broadcasting.is_empty() { &state.alive } else { &state.broadcasting };
    // The localisation error's draws across threads, keyed by robot number.
    world.broadcast.resize(n, [0.0; 2]);
    let positions = &state.positions;
    exec.for_each(chunks(&mut world.broadcast[..], DRAW_ROBOTS), |c, out| {
        let start = c * DRAW_ROBOTS;
        comm.broadcast_positions(&positions[start..], |l| robot(start + l), k, seed, out);
    });
    let slot = k % world.sent.len();
    let sent = &mut world.sent[slot];
    for i in 0..n {
        let r = robot(i);
        sent.positions[r] = world.broadcast[i];
        sent.readings[r] = readings[i];
        sent.bearings[r] = state.directions[i];
        sent.heard[r] = heard[i];
    }
    // What each slot's robot sent `D` steps ago, in the buffers of the last step.
    let from = &world.sent[k.saturating_sub(comm.delay_steps) % world.sent.len()];
    refill(&mut world.heard_positions, (0..n).map(|i| from.positions[robot(i)]));
    refill(&mut world.heard_readings, (0..n).map(|i| from.readings[robot(i)]));
    refill(&mut world.heard_bearings, (0..n).map(|i| from.bearings[robot(i)]));
    refill(&mut world.heard, (0..n).map(|i| from.heard[robot(i)]));
    let keep = |i: usize, js: &mut [u32]| comm.keep_heard(robot(i), js, |j| robot(j as usize) as u32, k, seed);
    let (range, space) = (scenario.swarm.comm_range_m, scenario.space);
    world.heard_search.fill(
        &state.positions,
        &state.alive,
        &world.heard_positions,
        &world.heard,
        range,
        space,
        keep,
        &mut state.neighbors,
        exec,
    );
}

/// The snapshot every robot decides from at this step.
pub(crate) fn view<'a>(scenario: &'a Scenario, state: &'a SwarmState) -> SwarmView<'a> {
    let s = &scenario.swarm;
    let readings = if state.readings.is_empty() { &state.values } else { &state.readings };
    let heard = match state.world.as_deref() {
        Some(w) if scenario.world.comm.is_some() => {
            (&w.heard_positions[..], &w.heard_readings[..], &w.heard_bearings[..])
        }
        _ => (&[][..], &[][..], &[][..]),
    };
    let mission = state.mission.as_ref();
    SwarmView {
        positions: &state.positions,
        headings: &state.headings,
        readings,
        bearings: &state.directions,
        heard_positions: heard.0,
        heard_readings: heard.1,
        heard_bearings: heard.2,
        robots: &state.robots,
        neighbors: &state.neighbors,
        // The lists are this step's, found from these positions; under the message
        // model the others are heard elsewhere.
        offsets_found: heard.0.is_empty(),
        space: scenario.space,
        avoid_range_m: s.avoid_range_m,
        comm_range_m: s.comm_range_m,
        step: state.clock.k,
        time_s: state.clock.time_s,
        seed: scenario.seed,
        records: None,
        sums: None,
        failures: None,
        marks: mission.map_or(&[][..], |m| &m.marks[..]),
        phase_step: mission.and_then(|m| m.changes.last()).map_or(0, |c| c.k),
    }
}

/// The deciding behaviours' weighted vectors added to a block's `sums`, in order; when a
/// recorder reads the states (`states` not empty), those that have states write them in
/// the same pass (the first one's counts), through `found`.
fn add_behaviors<'b>(
    behaviors: impl Iterator<Item = &'b Configured>,
    view: &SwarmView<'_>,
    sums: &mut [[f64; 2]],
    found: &mut Vec<Option<i32>>,
    states: &[AtomicI32],
) {
    if states.is_empty() {
        for b in behaviors {
            b.behavior.add_weighted(view, b.weighting, sums);
        }
        return;
    }
    found.clear();
    found.resize(sums.len(), None);
    for b in behaviors {
        if b.behavior.needs().contains(Needs::STATES) {
            b.behavior.add_decided(view, b.weighting, sums, found);
        } else {
            b.behavior.add_weighted(view, b.weighting, sums);
        }
    }
    let start = view.block().start;
    for (k, s) in found.iter().enumerate() {
        states[start + k].store(s.unwrap_or(0), Ordering::Relaxed);
    }
}

/// `decide`, block by block: each behaviour's weighted vectors, summed avoidance first
/// and then in scenario order, and the conversion to a bearing `V_i / |V_i|` (and
/// `phi_i = atan2(V_i)` when an observer wants it); a robot's bearing keeps its
/// previous value when the sum vanishes.
fn decide(step: &mut Step<'_>) -> Result<(), EngineError> {
    let (scenario, state, work) = (step.scenario, &mut *step.state, &mut *step.work);
    // What the decision writes is taken out while the view borrows the rest.
    let (mut next, mut bearings) = (std::mem::take(&mut work.next_directions), std::mem::take(&mut state.bearings));
    let mut throttles = std::mem::take(&mut state.throttles);
    let mut scratch = std::mem::take(&mut work.block);
    // Where the search found the neighbours' sums, the behaviours read those (and the
    // blocks have no records).
    let found = (!state.lists_written).then_some(&work.sums);
    let view = SwarmView { failures: Some(&work.failures), sums: found, ..view(scenario, state) };
    let behaviors = &scenario.behaviors;
    let phase = state.mission.as_ref().map_or(&[][..], |m| &scenario.mission.phases[m.phase()].behaviors[..]);
    let avoid = Weighting { gain: scenario.swarm.avoid_gain, normalize: false };
    let obstacles = &scenario.world.obstacles[..];
    let (alive, last) = (&state.alive, &state.directions);
    let (close_below, min_d, space) = (work.close_below, view.min_distance_m(), view.space);
    let units = work.units;
    let previous = (state.clock.k > 0).then_some(state.previous.as_slice());
    let states = &state.states[..];
    let decide_block =
        |scratch: &mut BlockScratch, b: usize, dirs: &mut [[f64; 2]], phis: &mut [f64], speeds: &mut [f64]| {
            let start = b * BLOCK_ROBOTS;
            let block = start..start + dirs.len();
            let pairs = if found.is_some() {
                // The least distance is the sums' (below); no robot has size.
                scratch.records.empty(block.clone());
                Pairs::NONE
            } else {
                scratch.records.fill(&view, block.clone(), units);
                block_pairs(&scratch.records, previous, close_below, space, min_d)
            };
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
            add_behaviors(behaviors.iter().chain(phase), &view, sums, &mut scratch.states, states);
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
    // The least distance and the onset count do not depend on the order blocks are
    // combined in.
    let blocks = chunks(&mut next, BLOCK_ROBOTS);
    let (init, none) = (BlockScratch::default, || Pairs::NONE);
    let exec = work.exec;
    let pairs = match (state.wants_samples, throttles.is_empty()) {
        (true, true) => {
            let with_bearings = zip(blocks, chunks(&mut bearings, BLOCK_ROBOTS));
            let decide = |s: &mut BlockScratch, b, (dirs, phis)| decide_block(s, b, dirs, phis, &mut []);
            exec.map_reduce(with_bearings, &mut scratch, init, decide, none, Pairs::and)
        }
        (false, true) => {
            let decide = |s: &mut BlockScratch, b, dirs| decide_block(s, b, dirs, &mut [], &mut []);
            exec.map_reduce(blocks, &mut scratch, init, decide, none, Pairs::and)
        }
        (true, false) => {
            let lanes = zip(zip(blocks, chunks(&mut bearings, BLOCK_ROBOTS)), chunks(&mut throttles, BLOCK_ROBOTS));
            let decide = |s: &mut BlockScratch, b, ((dirs, phis), v)| decide_block(s, b, dirs, phis, v);
            exec.map_reduce(lanes, &mut scratch, init, decide, none, Pairs::and)
        }
        (false, false) => {
            let lanes = zip(blocks, chunks(&mut throttles, BLOCK_ROBOTS));
            let decide = |s: &mut BlockScratch, b, (dirs, v)| decide_block(s, b, dirs, &mut [], v);
            exec.map_reduce(lanes, &mut scratch, init, decide, none, Pairs::and)
        }
    };
    // The least over every robot's neighbours is the least over the blocks'.
    let pairs = match found {
        Some(f) => pairs.and(Pairs { least_m: least_m(f.least_squared, min_d), onsets: 0 }),
        None => pairs,
    };
    (state.pairs, work.block, state.bearings, state.throttles) = (pairs, scratch, bearings, throttles);
    // A behaviour that could not decide (a Python exception) ends the run here.
    if let Some(failure) = work.failures.take() {
        work.next_directions = next;
        return Err(EngineError::Behavior { step: state.clock.k, time_s: state.clock.time_s, failure });
    }
    // This step's bearings become the current ones; the last step's buffer is next.
    work.next_directions = std::mem::replace(&mut state.directions, next);
    match state.directions.iter().position(|d| !(d[0].is_finite() && d[1].is_finite())) {
        Some(i) => Err(non_finite(state, i, "bearing command")),
        None => Ok(()),
    }
}

/// A block's pairs, for the metrics: the least distance between two neighbours, and
/// each close pair once, from its lower slot, new when it was not close at the previous
/// sample (`previous`).
fn block_pairs(r: &Records, previous: Option<&[[f64; 2]]>, close_below: f64, space: Space, min_d: f64) -> Pairs {
    let onsets = match previous {
        // Robots without size never touch.
        _ if close_below == f64::NEG_INFINITY => 0,
        None => r.count_pairs_within(close_below, |_, _| true),
        Some(p) => r.count_pairs_within(close_below, |i, j| {
            let o = space.offset(p[i], p[j]);
            o[0] * o[0] + o[1] * o[1] >= close_below
        }),
    };
    Pairs { least_m: least_m(r.least_squared(), min_d), onsets }
}

/// The least distance between two neighbours from its square `least` (infinite where
/// there is none), never below the floor `min_d`.
fn least_m(least: f64, min_d: f64) -> f64 {
    if least < f64::INFINITY { least.sqrt().max(min_d) } else { least }
}

/// `contacts`: the physical pairs (model.md: every robot, failed or not, by its true
/// position), the least distance between two robots within `R_s` and the contact
/// onsets, for runs whose neighbour lists leave robots out or hold what they heard.
fn contacts(step: &mut Step<'_>) -> Result<(), EngineError> {
    let (scenario, state, work) = (step.scenario, &mut *step.state, &*step.work);
    if scenario.world.failures.is_none() && scenario.world.comm.is_none() {
        return Ok(());
    }
    let Some(world) = state.world.as_deref_mut() else { return Ok(()) };
    let (range, space) = (scenario.swarm.comm_range_m, scenario.space);
    let (k, close_below, previous) = (state.clock.k, work.close_below, &state.previous);
    // The least squared distance (its root taken once: the root is monotone) and the
    // onsets, each pair once.
    let onset = |i: usize, j: usize| {
        k == 0 || {
            let o = space.offset(previous[i], previous[j]);
            o[0] * o[0] + o[1] * o[1] >= close_below
        }
    };
    let positions = &state.positions;
    // The closest pair of the last contacts is now at most its distance plus twice the
    // longest move (the triangle inequality, on a torus too), so no pair closer than
    // that bound is farther than it: the search needs only that far, with a margin
    // far above the distances' rounding (and as far as the close pairs, for their
    // onsets). The least and the onsets are those of the search to `R_s`, bit for bit.
    let bound = world.closest_d2.sqrt() + 2.0 * world.moved_m;
    let scale = work.exec.map_reduce(
        &positions[..],
        &mut (),
        || (),
        |(), _, p: &[f64; 2]| p[0].abs().max(p[1].abs()),
        || 0.0,
        f64::max,
    );
    let close_m = if close_below > 0.0 { close_below.sqrt() * (1.0 + 1e-6) } else { 0.0 };
    let reach = (bound * (1.0 + 1e-6) + 1e-9 * (1.0 + scale)).max(close_m).min(range);
    let (least, onsets) =
        world.physical_search.closest_pairs(positions, &world.everyone, reach, space, close_below, onset, work.exec);
    world.closest_d2 = least;
    let min_d = 1e-9 * scenario.swarm.avoid_range_m;
    let least_m = if least < f64::INFINITY { least.sqrt().max(min_d) } else { f64::INFINITY };
    state.pairs = Pairs { least_m, onsets };
    Ok(())
}

/// The sample of the current step.
pub(crate) fn sample<'a>(scenario: &'a Scenario, state: &'a SwarmState, work: &'a Workspace) -> Sample<'a> {
    let (clock, mission) = (state.clock, state.mission.as_ref());
    Sample {
        k: clock.k,
        last: clock.last,
        time_s: clock.time_s,
        positions: &state.positions,
        previous_positions: (clock.k > 0).then_some(state.previous.as_slice()),
        headings: &state.headings,
        values: &state.values,
        gradients: (!state.gradients.is_empty()).then_some(state.gradients.as_slice()),
        directions: &state.directions,
        bearings: state.wants_samples.then_some(state.bearings.as_slice()),
        alive: &state.alive,
        robots: &state.robots,
        slots: &state.slots,
        moved_from: state.reordered.then(|| work.searcher.order()),
        closest_pair_m: (state.pairs.least_m < f64::INFINITY).then_some(state.pairs.least_m),
        contact_onsets: state.pairs.onsets,
        obstacle_stops: state.world.as_deref().map_or(0, |w| w.stops),
        space: scenario.space,
        phase: mission.map(crate::mission::MissionState::phase),
        change: mission.and_then(|m| m.changes.last().copied()).filter(|c| c.k == clock.k),
        states: (!state.states.is_empty()).then_some(state.states.as_slice()),
        view: view(scenario, state),
    }
}

/// `observe`: sample `k` to the observers; an output error stops the run.
fn observe(step: &mut Step<'_>) -> Result<(), EngineError> {
    let sample = sample(step.scenario, step.state, step.work);
    step.observer.observe(&sample).map_err(|e| EngineError::Output { step: sample.k, message: e.to_string() })
}

/// `actuate` (unless this was the last sample): desired velocity `v* = M_v V / |V|`,
/// through the robot model, then `p += dt v` (wrapped on a torus), `theta += dt
/// omega`. In the real world the bearing and speed carry the actuation noise, a robot
/// stuck after failing moves on its last bearing, and a move into an obstacle stops at
/// its boundary.
fn actuate(step: &mut Step<'_>) -> Result<(), EngineError> {
    let (scenario, state, work) = (step.scenario, &mut *step.state, &mut *step.work);
    if state.clock.k >= state.clock.last {
        return Ok(());
    }
    // The actuation draws across threads, keyed by robot number, [`LANES`] at a time.
    if let (Some(a), Some(w)) = (&scenario.world.actuation, state.world.as_deref_mut()) {
        let (robots, k, seed) = (&state.robots[..], state.clock.k, scenario.seed);
        w.actuation.resize(state.positions.len(), (0.0, 1.0));
        work.exec.for_each(chunks(&mut w.actuation[..], DRAW_ROBOTS), |c, out| {
            a.draws_into(|l| robot_in(robots, c * DRAW_ROBOTS + l), k, seed, out);
        });
    }
    let dt = state.clock.dt_s;
    let speed = scenario.swarm.speed_mps;
    let space = scenario.space;
    let robot = &scenario.robot;
    let decay = work.decay;
    let first = state.clock.k == 0;
    let (alive, directions) = (&state.alive, &state.directions);
    let world = &scenario.world;
    let failed = state.world.as_deref().map(|w| &w.failed[..]);
    let drawn = state.world.as_deref().map_or(&[][..], |w| &w.actuation[..]);
    let robots = &state.robots[..];
    let throttles = &state.throttles[..];
    // The robot's bearing and speed this step, when it moves.
    let command = |i: usize| -> Option<([f64; 2], f64)> {
        let speed = throttles.get(i).map_or(speed, |t| t.min(speed));
        let Some(failed) = failed else { return alive[i].then_some((directions[i], speed)) };
        let r = robot_in(robots, i);
        if !alive[i] && !failed[r].is_some_and(FailureMode::moves) {
            return None;
        }
        let d = directions[i];
        if world.actuation.is_none() {
            return Some((d, speed));
        }
        let (turn, factor) = drawn[i];
        let (sin, cos) = libm::sincos(turn);
        Some(([d[0] * cos - d[1] * sin, d[0] * sin + d[1] * cos], speed * factor))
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
    let (positions, next, headings) = (&state.positions, &mut state.previous, &mut state.headings);
    let moves = zip(&mut next[..], &mut headings[..]);
    // Where only the bearing and the speed move a robot (no failures, actuation noise,
    // obstacles or wheels), `move_one`'s operations in a closure small enough to be
    // inlined into the pass (W2 at 10^4 robots: 1.0% fewer instructions, boids 0.5%).
    let plain = failed.is_none() && world.actuation.is_none() && obstacles.is_empty() && state.wheels.is_empty();
    let done = if plain {
        let one = |(): &mut (), i: usize, (n, th): (&mut [f64; 2], &mut f64)| {
            let p = positions[i];
            if !alive[i] {
                *n = p;
                return Moves::NONE;
            }
            let (d, speed) = (directions[i], throttles.get(i).map_or(speed, |t| t.min(speed)));
            let step = [dt * (speed * d[0]), dt * (speed * d[1])];
            *n = space.wrap([p[0] + step[0], p[1] + step[1]]);
            *th += dt * 0.0;
            Moves { longest2: step[0] * step[0] + step[1] * step[1], stops: 0 }
        };
        work.exec.map_reduce(moves, &mut (), || (), one, || Moves::NONE, Moves::and)
    } else if state.wheels.is_empty() {
        let one = |(): &mut (), i, (n, th)| move_one(i, &positions[i], n, th, None);
        work.exec.map_reduce(moves, &mut (), || (), one, || Moves::NONE, Moves::and)
    } else {
        let one = |(): &mut (), i, ((n, th), w)| move_one(i, &positions[i], n, th, Some(w));
        work.exec.map_reduce(zip(moves, &mut state.wheels[..]), &mut (), || (), one, || Moves::NONE, Moves::and)
    };
    if let Some(w) = state.world.as_deref_mut() {
        (w.stops, w.moved_m) = (done.stops, done.longest2.sqrt());
    }
    std::mem::swap(&mut state.positions, &mut state.previous);
    work.searcher.moved(done.longest2.sqrt());
    match state.positions.iter().position(|p| !(p[0].is_finite() && p[1].is_finite())) {
        Some(i) => Err(non_finite(state, i, "position")),
        None => Ok(()),
    }
}
