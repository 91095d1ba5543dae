//! The deterministic stepper: one step of spec/model.md, stage by stage.

use std::sync::atomic::{AtomicBool, Ordering};

use rayon::prelude::*;
use sans_behavior::{Avoid, Behavior, Neighbor, Neighbors, SwarmView, Weighting};
use sans_robot::RobotModel;

use crate::error::EngineError;
use crate::neighbors::{NeighborSearch, Pairs, Ranges, Searcher};
use crate::observer::{Observer, Sample};
use crate::scenario::Scenario;

/// From this many robots on, stages run across rayon's threads; below it the
/// per-stage hand-off costs more than it saves. Either way every robot's result is
/// computed by the same code from the same snapshot, so the thread count never
/// changes a bit of the result.
pub const PARALLEL_MIN_ROBOTS: usize = 512;

/// Up to this many robots, readings and gradients come from one pass over the field
/// when an observer wants gradients.
pub const FUSED_GRADIENT_MAX_ROBOTS: usize = 65_536;

/// The read-only snapshot every robot decides from.
fn snapshot<'a>(
    scenario: &Scenario,
    positions: &'a [[f64; 2]],
    headings: &'a [f64],
    readings: &'a [f64],
    neighbors: &'a Neighbors,
    time_s: f64,
) -> SwarmView<'a> {
    SwarmView {
        positions,
        headings,
        readings,
        neighbors,
        avoid_range_m: scenario.swarm.avoid_range_m,
        comm_range_m: scenario.swarm.comm_range_m,
        time_s,
        current: None,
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

/// A swarm being stepped through one scenario.
///
/// One call of [`Simulation::step`] runs the stages of spec/model.md in this order:
///
/// 1. **sense**: `s_i = F(p_i)` (`sense`);
/// 2. **neighbours**: `N_i`, the robots within `R_s` (`find_neighbors`);
/// 3. **behaviours** and 4. **conversion**: `V_i = K_o V_avoid,i + sum K_m V_m,i`, then
///    `phi_i = atan2(V_i)` (`decide`);
///
///    sample `k` is recorded here, before the robots move;
/// 5. **robot**: the bearing becomes a velocity through the robot model;
/// 6. **integrate**: explicit Euler on that velocity (`actuate` does 5 and 6).
pub struct Simulation<'s> {
    scenario: &'s Scenario,
    k: usize,
    steps: usize,
    positions: Vec<[f64; 2]>,
    headings: Vec<f64>,
    bearings: Vec<f64>,
    wheels: Vec<[f64; 3]>,
    alive: Vec<bool>,
    values: Vec<f64>,
    /// `grad F(p_i)`, filled with the readings only when an observer wants it.
    gradients: Vec<[f64; 2]>,
    neighbors: Neighbors,
    /// What the search found about pairs (for the metrics).
    pairs: Pairs,
    searcher: Searcher,
    parallel: bool,
    decay: f64,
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
        let n = scenario.swarm.count;
        let (positions, headings) = scenario.initial.place(n, scenario.seed, scenario.field.domain());
        let decay = match &scenario.robot {
            RobotModel::Omnibot(bot) => bot.decay(scenario.dt_s),
            RobotModel::Point => 0.0,
        };
        Self {
            scenario,
            k: 0,
            steps: scenario.steps(),
            bearings: headings.clone(),
            positions,
            headings,
            // Wheel states only for a robot model that has wheels.
            wheels: if matches!(scenario.robot, RobotModel::Point) { Vec::new() } else { vec![[0.0; 3]; n] },
            alive: vec![true; n],
            values: vec![0.0; n],
            gradients: Vec::new(),
            neighbors: Neighbors::new(n),
            pairs: Pairs::default(),
            searcher: Searcher::new(
                search,
                Ranges {
                    comm: scenario.swarm.comm_range_m,
                    close: 2.0 * scenario.swarm.robot_radius_m,
                    coincident: 1e-9 * scenario.swarm.avoid_range_m,
                },
            ),
            parallel: n >= PARALLEL_MIN_ROBOTS,
            decay,
            stop: None,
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
        // Large swarms let the metrics evaluate the gradient themselves (in parallel)
        // rather than keep 16 more bytes per robot: the same numbers either way.
        if self.k == 0 && self.positions.len() < FUSED_GRADIENT_MAX_ROBOTS && observer.wants_gradients() {
            self.gradients = vec![[0.0; 2]; self.positions.len()];
        }
        self.sense()?;
        self.find_neighbors();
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

    fn non_finite(&self, robot: usize, what: &'static str) -> EngineError {
        EngineError::NonFinite { step: self.k, robot, time_s: self.time(), what }
    }

    /// Stage 1: `s_i = F(p_i)`, the true value (behaviours read it as it is: no
    /// sensor model is configured).
    fn sense(&mut self) -> Result<(), EngineError> {
        let field = &*self.scenario.field;
        if self.gradients.is_empty() {
            let f = |(v, p): (&mut f64, &[f64; 2])| *v = field.value(*p);
            if self.parallel {
                self.values.par_iter_mut().zip(self.positions.par_iter()).for_each(f);
            } else {
                self.values.iter_mut().zip(self.positions.iter()).for_each(f);
            }
        } else {
            let f = |((v, g), p): ((&mut f64, &mut [f64; 2]), &[f64; 2])| (*v, *g) = field.value_and_gradient(*p);
            if self.parallel {
                self.values
                    .par_iter_mut()
                    .zip(self.gradients.par_iter_mut())
                    .zip(self.positions.par_iter())
                    .for_each(f);
            } else {
                self.values.iter_mut().zip(self.gradients.iter_mut()).zip(self.positions.iter()).for_each(f);
            }
        }
        match self.values.iter().position(|v| !v.is_finite()) {
            Some(i) => Err(self.non_finite(i, "reading")),
            None => Ok(()),
        }
    }

    /// Stage 2: neighbours within `R_s`, each list in the search's fixed order.
    fn find_neighbors(&mut self) {
        self.searcher.fill(&self.positions, &self.alive, &mut self.neighbors, &mut self.pairs, self.parallel);
    }

    fn view(&self) -> SwarmView<'_> {
        snapshot(self.scenario, &self.positions, &self.headings, &self.values, &self.neighbors, self.time())
    }

    /// Stages 3 and 4: each behaviour's weighted vector, summed avoidance first and then
    /// in scenario order; the bearing keeps its previous value when the sum vanishes.
    fn decide(&mut self) -> Result<(), EngineError> {
        // The view borrows the state the decision reads; the bearings it writes are apart.
        let time_s = self.time();
        let view = snapshot(self.scenario, &self.positions, &self.headings, &self.values, &self.neighbors, time_s);
        let behaviors = &self.scenario.behaviors;
        let avoid = Weighting { gain: self.scenario.swarm.avoid_gain, normalize: false };
        let alive = &self.alive;
        // Each robot's neighbour records are computed once, into a per-task scratch
        // buffer, and every behaviour of that robot reads them.
        let decide_one = |scratch: &mut Vec<Neighbor>, (i, phi): (usize, &mut f64)| {
            if !alive[i] {
                return;
            }
            let view = view.deciding(i, scratch);
            let mut v = avoid.apply(Avoid.vector(i, &view));
            for b in behaviors {
                let w = b.behavior.weighted(i, &view, b.weighting);
                v[0] += w[0];
                v[1] += w[1];
            }
            if (v[0] * v[0] + v[1] * v[1]).sqrt() > 1e-12 {
                *phi = v[1].atan2(v[0]);
            }
        };
        if self.parallel {
            self.bearings.par_iter_mut().enumerate().for_each_init(Vec::new, decide_one);
        } else {
            let mut scratch = Vec::new();
            self.bearings.iter_mut().enumerate().for_each(|item| decide_one(&mut scratch, item));
        }
        match self.bearings.iter().position(|v| !v.is_finite()) {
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
            headings: &self.headings,
            values: &self.values,
            bearings: &self.bearings,
            gradients: (!self.gradients.is_empty()).then_some(self.gradients.as_slice()),
            alive: &self.alive,
            closest_pair_m: self.pairs.least_m,
            touching_pairs: self.pairs.close(),
            view: self.view(),
        }
    }

    /// Stages 5 and 6: desired velocity `M_v (cos phi, sin phi)`, through the robot
    /// model, then `p += dt v`, `theta += dt omega`.
    fn actuate(&mut self) -> Result<(), EngineError> {
        let dt = self.scenario.dt_s;
        let speed = self.scenario.swarm.speed_mps;
        let robot = &self.scenario.robot;
        let decay = self.decay;
        let first = self.k == 0;
        let alive = &self.alive;
        let bearings = &self.bearings;
        // A point robot has no wheel state (`wheels` is empty): `v = v*`, `omega = 0`.
        let move_one = |i: usize, p: &mut [f64; 2], theta: &mut f64, wheel: Option<&mut [f64; 3]>| {
            if !alive[i] {
                return;
            }
            let (s, c) = bearings[i].sin_cos();
            let v_star = [speed * c, speed * s];
            let (v, omega) = match (robot, wheel) {
                (RobotModel::Omnibot(bot), Some(w)) => bot.step(*theta, v_star, w, decay, first),
                _ => (v_star, 0.0),
            };
            p[0] += dt * v[0];
            p[1] += dt * v[1];
            *theta += dt * omega;
        };
        let (positions, headings) = (&mut self.positions, &mut self.headings);
        match (self.wheels.is_empty(), self.parallel) {
            (true, true) => {
                positions.par_iter_mut().zip(headings).enumerate().for_each(|(i, (p, th))| move_one(i, p, th, None));
            }
            (true, false) => {
                for (i, (p, th)) in positions.iter_mut().zip(headings).enumerate() {
                    move_one(i, p, th, None);
                }
            }
            (false, true) => {
                let robots = positions.par_iter_mut().zip(headings).zip(&mut self.wheels);
                robots.enumerate().for_each(|(i, ((p, th), w))| move_one(i, p, th, Some(w)));
            }
            (false, false) => {
                for (i, ((p, th), w)) in positions.iter_mut().zip(headings).zip(&mut self.wheels).enumerate() {
                    move_one(i, p, th, Some(w));
                }
            }
        }
        match self.positions.iter().position(|p| !(p[0].is_finite() && p[1].is_finite())) {
            Some(i) => Err(self.non_finite(i, "position")),
            None => Ok(()),
        }
    }

    /// Current positions.
    #[must_use]
    pub fn positions(&self) -> &[[f64; 2]] {
        &self.positions
    }

    /// Current headings.
    #[must_use]
    pub fn headings(&self) -> &[f64] {
        &self.headings
    }

    /// The next sample's index.
    #[must_use]
    pub fn k(&self) -> usize {
        self.k
    }
}
