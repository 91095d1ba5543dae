//! Testbed mode's decision half (thesis 2.4 and 2.7): the control architecture of a
//! simulation, run on measured poses and readings instead of the models, its commands
//! sent to real robots. Fed a simulation's own states, it returns exactly the
//! simulation's commands.

use std::sync::Arc;

use crate::error::EngineError;
use crate::observer::Observer;
use crate::scenario::{Held, Scenario};
use crate::schedule::{Measured, Schedule, Source};
use crate::stepper::Simulation;

/// One control step's commands, by robot.
#[derive(Debug, Clone, PartialEq)]
pub struct Commands {
    /// `phi_i`, radians (the last one held where a robot had no fresh data).
    pub bearing_rad: Vec<f64>,
    /// The desired world-frame velocity `v* = M_v (cos phi, sin phi)`, m/s (under
    /// `swarm.command = "velocity"`, `min(|V_i|, M_v)` along it); zero where a robot had
    /// no fresh data.
    pub velocity: Vec<[f64; 2]>,
    /// The same in the robot's frame, with the yaw-rate command: `(R(theta)^T v*, 0)`
    /// (the omnibot's command before its inverse Jacobian, thesis 2.1); zero where a
    /// robot had no fresh data.
    pub body_velocity: Vec<[f64; 3]>,
    /// Whether the robot had fresh data (a finite pose and reading).
    pub valid: Vec<bool>,
}

/// Why a control step was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControlError {
    /// The arrays do not have one entry per robot.
    #[error("expected {expected} {what} (one per robot), found {found}")]
    Count {
        /// What was counted.
        what: &'static str,
        /// The scenario's robots.
        expected: usize,
        /// What was given.
        found: usize,
    },
    /// `t` is not finite, or went back.
    #[error("expected a finite time after the last one ({last} s), found {t}")]
    Time {
        /// The time given.
        t: f64,
        /// The last time given.
        last: f64,
    },
    /// The decision failed (a behaviour's error, a non-finite bearing).
    #[error(transparent)]
    Engine(#[from] EngineError),
}

/// The engine's decision half on measured state: the simulation's own [`Schedule`], run
/// with the measurements as its source and without the plant's stages (the robots'
/// failures, the field's true values, the move and its actuation noise: the robots are
/// real). The sensor and message models, a mission's supervisor, the neighbours, the
/// behaviours and the conversion run as they do in a simulation.
///
/// Step `k` of the scenario is the `k`-th call (the scenario's `dt_s` is the control
/// period); the step's time is the `t` given (checked to increase), and it is the time
/// the sample, the behaviours and a mission's exits see.
pub struct Controller<'s> {
    sim: Simulation<'s>,
    last_t: f64,
}

impl<'s> Controller<'s> {
    /// A controller for `scenario`'s robots.
    #[must_use]
    pub fn new(scenario: &'s Scenario) -> Self {
        Self::with_schedule(scenario, Schedule::standard())
    }

    /// A controller that runs `schedule`'s measurement and control stages (a stage
    /// added to it runs here as in a [`Simulation`] of the same schedule).
    #[must_use]
    pub fn with_schedule(scenario: impl Into<Held<'s>>, schedule: Schedule) -> Self {
        Self { sim: Simulation::with_schedule(scenario, schedule, Source::Measured), last_t: f64::NEG_INFINITY }
    }

    /// The stages each control step runs, in order.
    #[must_use]
    pub fn stages(&self) -> Vec<&'static str> {
        self.sim.stages()
    }

    /// The simulation the controller steps (its state is the measured swarm's).
    #[must_use]
    pub fn simulation(&self) -> &Simulation<'s> {
        &self.sim
    }

    /// A controller that shares its scenario (for a caller that cannot lend it, such as
    /// Python).
    #[must_use]
    pub fn shared(scenario: Arc<Scenario>) -> Controller<'static> {
        Controller::with_schedule(scenario, Schedule::standard())
    }

    /// The commands at time `t` (seconds since the start) for robots at `poses` (x, y,
    /// heading per robot) reading `readings`. A robot whose pose or reading is not
    /// finite has no fresh data: it is left out of the others' neighbours, keeps its
    /// last bearing, and gets a zero command.
    pub fn command(&mut self, t: f64, poses: &[[f64; 3]], readings: &[f64]) -> Result<Commands, ControlError> {
        self.command_observed(t, poses, readings, &mut ())
    }

    /// Like [`Controller::command`], handing the step's sample to `observer` (the
    /// writers of a run folder, the metrics): its `values` are the readings given.
    pub fn command_observed(
        &mut self,
        t: f64,
        poses: &[[f64; 3]],
        readings: &[f64],
        observer: &mut dyn Observer,
    ) -> Result<Commands, ControlError> {
        let count = self.sim.scenario().swarm.count;
        for (what, found) in [("poses", poses.len()), ("readings", readings.len())] {
            if found != count {
                return Err(ControlError::Count { what, expected: count, found });
            }
        }
        if !t.is_finite() || t <= self.last_t {
            return Err(ControlError::Time { t, last: self.last_t });
        }
        self.last_t = t;
        let fresh: Vec<bool> =
            poses.iter().zip(readings).map(|(p, s)| p.iter().all(|x| x.is_finite()) && s.is_finite()).collect();
        self.sim.step_measured(t, Measured { poses, readings, fresh: &fresh }, observer)?;
        let (directions, phis, speeds) = (self.sim.directions(), self.sim.bearings(), self.sim.speeds());
        let mut out = Commands {
            bearing_rad: phis,
            velocity: vec![[0.0; 2]; count],
            body_velocity: vec![[0.0; 3]; count],
            valid: fresh,
        };
        for r in (0..count).filter(|&r| out.valid[r]) {
            let (d, speed) = (directions[r], speeds[r]);
            let v = [speed * d[0], speed * d[1]];
            let (sin, cos) = libm::sincos(poses[r][2]);
            out.velocity[r] = v;
            out.body_velocity[r] = [cos * v[0] + sin * v[1], -sin * v[0] + cos * v[1], 0.0];
        }
        Ok(out)
    }
}
