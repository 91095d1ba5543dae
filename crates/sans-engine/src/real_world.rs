//! The real world (model.md, "The real world"): the sensor, actuation noise, the
//! message model, robot failures and obstacles, each in the stage it belongs to, all
//! off by default. With every table absent (or every value at its default), a run is
//! the plain model's, bit for bit: nothing here is consulted.
//!
//! Every draw comes from [`sans_behavior::random`]'s counter-based generator keyed by
//! `(seed, purpose, robot, step, other)`, robot numbers, not slots (the purposes are
//! listed in [`sans_behavior::random::purpose`]), so no draw depends on the thread count,
//! on the order robots are stored in, on another robot or on another model.

use sans_behavior::random::{
    LANES, below_probability, first_unit_bits_lanes, lane_keys, normal, normal_lanes, normals_into, purpose, uniforms,
};
use sans_config::{ConfigError, TableReader};

use crate::obstacles::{Obstacle, polygon_problem};
use crate::pairs::PairSearch;

/// `[sensor]`: what behaviours read and broadcast,
/// `r_i(k) = quantise(lag(g_i s_i(k - d) + o_i + n_i(k)))`.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorModel {
    /// The white noise's standard deviation, field units.
    pub noise_sd: f64,
    /// `d`, steps.
    pub delay_steps: usize,
    /// The lag's time constant, seconds (0: none).
    pub tau_s: f64,
    /// The quantisation step (0: none).
    pub quantum: f64,
    /// The calibration gain's standard deviation (`g_i ~ N(1, gain_sd)`).
    pub gain_sd: f64,
    /// The calibration offset's standard deviation (`o_i ~ N(0, offset_sd)`).
    pub offset_sd: f64,
}

/// `[actuation]`: the bearing and speed the robot model receives.
#[derive(Debug, Clone, PartialEq)]
pub struct ActuationModel {
    /// Added to the bearing, radians: `N(0, bearing_sd_rad)`.
    pub bearing_sd_rad: f64,
    /// The speed is `M_v (1 + N(0, speed_sd))`.
    pub speed_sd: f64,
}

/// `[comm]`: the messages robots know each other by.
#[derive(Debug, Clone, PartialEq)]
pub struct CommModel {
    /// Each message (ordered pair, step) is lost with this probability.
    pub drop_probability: f64,
    /// What `i` knows of `j` in step `k` is what `j` sent in step `max(k - delay, 0)`.
    pub delay_steps: usize,
    /// Localisation error on each broadcast coordinate, metres.
    pub position_sd_m: f64,
}

/// How a failed robot behaves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FailureMode {
    /// Stops and broadcasts nothing.
    Silent,
    /// Stops and keeps broadcasting its last position, reading and bearing.
    Static,
    /// Keeps moving on its last bearing, broadcasting its current position.
    Stuck,
}

impl FailureMode {
    const WORDS: [&'static str; 3] = ["silent", "static", "stuck"];

    fn from_word(w: &str) -> Self {
        match w {
            "static" => FailureMode::Static,
            "stuck" => FailureMode::Stuck,
            _ => FailureMode::Silent,
        }
    }

    /// Whether a robot failed this way still moves.
    #[must_use]
    pub fn moves(self) -> bool {
        self == FailureMode::Stuck
    }

    /// Whether a robot failed this way is still heard.
    #[must_use]
    pub fn broadcasts(self) -> bool {
        self != FailureMode::Silent
    }
}

/// `[failures]`.
#[derive(Debug, Clone, PartialEq)]
pub struct FailureModel {
    /// Random failures per working robot-second.
    pub rate_per_s: f64,
    /// The mode of random and counted failures, and the default of scheduled ones.
    pub mode: FailureMode,
    /// This many robots (drawn from the run's stream, among those not scheduled) fail
    /// at `at_s`.
    pub count: usize,
    /// When the counted robots fail.
    pub at_s: f64,
    /// Robots that fail at given times: `(robot, at_s, mode)`.
    pub scheduled: Vec<(usize, f64, FailureMode)>,
}

/// Every real-world model of a scenario; `None` (or no obstacles) where off.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RealWorld {
    /// `[sensor]`, when any of its values is not the default.
    pub sensor: Option<SensorModel>,
    /// `[actuation]`, likewise.
    pub actuation: Option<ActuationModel>,
    /// `[comm]`, likewise.
    pub comm: Option<CommModel>,
    /// `[failures]`, likewise.
    pub failures: Option<FailureModel>,
    /// `[[obstacle]]`, in file order.
    pub obstacles: Vec<Obstacle>,
}

/// The widest spread (standard deviation), time constant or quantum a real-world key
/// may have: past it a reading's arithmetic overflows.
pub const MAX_SPREAD: f64 = 1e100;

/// The least non-zero quantum.
pub const MIN_QUANTUM: f64 = 1e-300;

/// The longest delay a sensor or the messages may have, steps (each keeps that many
/// past states per robot).
pub const MAX_DELAY_STEPS: i64 = 100_000;

impl RealWorld {
    /// Whether every model is off: the run is the plain model's.
    #[must_use]
    pub fn is_off(&self) -> bool {
        *self == RealWorld::default()
    }

    /// Whether readings can differ from the true values (a sensor model, or failed
    /// robots holding their last reading).
    #[must_use]
    pub fn has_readings(&self) -> bool {
        self.sensor.is_some() || self.failures.is_some()
    }

    /// The step in which robot `r` fails, and how, from the schedule and the count
    /// (random failures are drawn as the run goes): `dt` the step, `last` the last
    /// sample's index, `seed` the run's seed.
    #[must_use]
    pub fn planned_failures(&self, count: usize, dt: f64, last: usize, seed: u64) -> Vec<Option<(usize, FailureMode)>> {
        let mut plan = vec![None; count];
        let Some(f) = &self.failures else { return plan };
        let step_of = |at_s: f64| (at_s / dt).round() as usize;
        for &(r, at_s, mode) in &f.scheduled {
            plan[r] = Some((step_of(at_s), mode));
        }
        if f.count > 0 {
            // The `count` robots of least rank among the unscheduled, ties by number.
            let mut free: Vec<(f64, usize)> = (0..count)
                .filter(|&r| plan[r].is_none())
                .map(|r| (uniforms(seed, purpose::FAILURE_CHOICE, r, 0, 0)[0], r))
                .collect();
            free.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            for &(_, r) in free.iter().take(f.count) {
                plan[r] = Some((step_of(f.at_s), f.mode));
            }
        }
        // A failure past the last step never happens.
        for p in &mut plan {
            if p.is_some_and(|(k, _)| k > last) {
                *p = None;
            }
        }
        plan
    }
}

impl SensorModel {
    /// Robot `r`'s calibration `(g_r, o_r)`, drawn once per run.
    #[must_use]
    pub fn calibration(&self, r: usize, seed: u64) -> (f64, f64) {
        let g = if self.gain_sd > 0.0 {
            1.0 + self.gain_sd * normal(seed, purpose::SENSOR_CALIBRATION, r, 0, 0)
        } else {
            1.0
        };
        let o = if self.offset_sd > 0.0 {
            self.offset_sd * normal(seed, purpose::SENSOR_CALIBRATION, r, 0, 1)
        } else {
            0.0
        };
        (g, o)
    }

    /// The raw reading before the lag: `g s + o + n_r(k)`.
    #[must_use]
    pub fn raw(&self, s: f64, (g, o): (f64, f64), r: usize, k: usize, seed: u64) -> f64 {
        g * s + o + self.noise(r, k, seed)
    }

    /// `n_r(k)`, robot `r`'s white noise in step `k`.
    #[must_use]
    pub fn noise(&self, r: usize, k: usize, seed: u64) -> f64 {
        if self.noise_sd > 0.0 { self.noise_sd * normal(seed, purpose::SENSOR_NOISE, r, k, 0) } else { 0.0 }
    }

    /// `out[l]` = [`SensorModel::noise`] of robot `robot(l)` in step `k`, drawn
    /// [`LANES`] robots at a time.
    pub fn noises(&self, robot: impl Fn(usize) -> usize, k: usize, seed: u64, out: &mut [f64]) {
        if self.noise_sd > 0.0 {
            normals_into(seed, purpose::SENSOR_NOISE, k, 0, robot, out);
            for n in out {
                *n *= self.noise_sd;
            }
        } else {
            out.fill(0.0);
        }
    }

    /// The lag's `1 - exp(-dt / tau)` (1: no lag).
    #[must_use]
    pub fn lag_gain(&self, dt: f64) -> f64 {
        if self.tau_s > 0.0 { -libm::expm1(-dt / self.tau_s) } else { 1.0 }
    }

    /// To the nearest multiple of the quantum, halves away from zero.
    #[must_use]
    pub fn quantise(&self, y: f64) -> f64 {
        let n = y / self.quantum;
        // A reading so far past the quantum that `y / quantum` overflows stays as it is.
        if self.quantum > 0.0 && n.is_finite() { n.round() * self.quantum } else { y }
    }
}

impl ActuationModel {
    /// The bearing's rotation and the speed's factor for robot `r` in step `k`.
    #[must_use]
    pub fn draws(&self, r: usize, k: usize, seed: u64) -> (f64, f64) {
        let turn = if self.bearing_sd_rad > 0.0 {
            self.bearing_sd_rad * normal(seed, purpose::ACTUATION, r, k, 0)
        } else {
            0.0
        };
        let factor =
            if self.speed_sd > 0.0 { 1.0 + self.speed_sd * normal(seed, purpose::ACTUATION, r, k, 1) } else { 1.0 };
        (turn, factor)
    }
}

impl ActuationModel {
    /// `out[l]` = [`ActuationModel::draws`] of robot `robot(l)` in step `k`, drawn
    /// [`LANES`] robots at a time.
    pub fn draws_into(&self, robot: impl Fn(usize) -> usize, k: usize, seed: u64, out: &mut [(f64, f64)]) {
        for (b, out) in out.chunks_mut(LANES).enumerate() {
            let robots = lane_keys(out.len(), |l| robot(b * LANES + l) as u32);
            let turns =
                (self.bearing_sd_rad > 0.0).then(|| normal_lanes(seed, purpose::ACTUATION, k, robots, [0; LANES]));
            let factors = (self.speed_sd > 0.0).then(|| normal_lanes(seed, purpose::ACTUATION, k, robots, [1; LANES]));
            for (l, o) in out.iter_mut().enumerate() {
                *o = (
                    turns.map_or(0.0, |n| self.bearing_sd_rad * n[l]),
                    factors.map_or(1.0, |n| 1.0 + self.speed_sd * n[l]),
                );
            }
        }
    }
}

impl CommModel {
    /// Whether the message from `from` to `to` in step `k` is lost.
    #[must_use]
    pub fn lost(&self, to: usize, from: usize, k: usize, seed: u64) -> bool {
        self.drop_probability > 0.0
            && uniforms(seed, purpose::MESSAGE_DROP, to, k, from as u32)[0] < self.drop_probability
    }

    /// Keeps, of the messages to robot `to` in step `k` from the slots `from` (robot
    /// numbers `robot(j)`), those not lost ([`CommModel::lost`], drawn [`LANES`] at a
    /// time): moved to the front in order; returns how many.
    pub fn keep_heard(&self, to: usize, from: &mut [u32], robot: impl Fn(u32) -> u32, k: usize, seed: u64) -> usize {
        if self.drop_probability <= 0.0 {
            return from.len();
        }
        // `u < p` as the uniform's integer bits against `p`'s threshold: exactly the same.
        let lost_below = below_probability(self.drop_probability);
        let mut kept = 0;
        for b in (0..from.len()).step_by(LANES) {
            let m = LANES.min(from.len() - b);
            let others = lane_keys(m, |l| robot(from[b + l]));
            let bits = first_unit_bits_lanes(seed, purpose::MESSAGE_DROP, k, [to as u32; LANES], others);
            for (l, bits) in bits.iter().enumerate().take(m) {
                from[kept] = from[b + l];
                kept += usize::from(*bits >= lost_below);
            }
        }
        kept
    }

    /// `out[l]` = [`CommModel::broadcast_position`] of `positions[l]` by robot
    /// `robot(l)` in step `k`, drawn [`LANES`] robots at a time.
    pub fn broadcast_positions(
        &self,
        positions: &[[f64; 2]],
        robot: impl Fn(usize) -> usize,
        k: usize,
        seed: u64,
        out: &mut [[f64; 2]],
    ) {
        let sd = self.position_sd_m;
        if sd <= 0.0 {
            out.copy_from_slice(&positions[..out.len()]);
            return;
        }
        for (b, out) in out.chunks_mut(LANES).enumerate() {
            let robots = lane_keys(out.len(), |l| robot(b * LANES + l) as u32);
            let x = normal_lanes(seed, purpose::POSITION_NOISE, k, robots, [0; LANES]);
            let y = normal_lanes(seed, purpose::POSITION_NOISE, k, robots, [1; LANES]);
            for (l, o) in out.iter_mut().enumerate() {
                let p = positions[b * LANES + l];
                *o = [p[0] + sd * x[l], p[1] + sd * y[l]];
            }
        }
    }

    /// The position robot `r` broadcasts in step `k`: its own plus the localisation error.
    #[must_use]
    pub fn broadcast_position(&self, p: [f64; 2], r: usize, k: usize, seed: u64) -> [f64; 2] {
        if self.position_sd_m > 0.0 {
            let sd = self.position_sd_m;
            [
                p[0] + sd * normal(seed, purpose::POSITION_NOISE, r, k, 0),
                p[1] + sd * normal(seed, purpose::POSITION_NOISE, r, k, 1),
            ]
        } else {
            p
        }
    }
}

fn delay(t: &mut TableReader<'_>) -> Result<usize, ConfigError> {
    let d = t.count("delay_steps", 0, Some(0))?;
    if d > MAX_DELAY_STEPS {
        return Err(t.error("delay_steps", format!("expected at most {MAX_DELAY_STEPS} steps, found {d}")));
    }
    Ok(d as usize)
}

/// Reads the real-world tables of a scenario of `count` robots, `dt` seconds a step.
pub(crate) fn read(r: &mut TableReader<'_>, count: usize) -> Result<RealWorld, ConfigError> {
    let mut world = RealWorld::default();
    if let Some(mut t) = r.table("sensor")? {
        let s = SensorModel {
            noise_sd: t.up_to("noise_sd", 0.0, MAX_SPREAD)?,
            delay_steps: delay(&mut t)?,
            tau_s: t.up_to("tau_s", 0.0, MAX_SPREAD)?,
            quantum: t.up_to("quantum", 0.0, MAX_SPREAD)?,
            // A gain's spread past 100% of the gain means nothing (and g s overflows).
            gain_sd: t.up_to("gain_sd", 0.0, 1.0)?,
            offset_sd: t.up_to("offset_sd", 0.0, MAX_SPREAD)?,
        };
        // A quantum so small that `s / quantum` overflows rounds nothing.
        if s.quantum > 0.0 && s.quantum < MIN_QUANTUM {
            return Err(t.error(
                "quantum",
                format!("expected 0 (none) or at least {MIN_QUANTUM:e}, found {}", sans_config::shown(s.quantum)),
            ));
        }
        t.finish()?;
        let off = SensorModel { noise_sd: 0.0, delay_steps: 0, tau_s: 0.0, quantum: 0.0, gain_sd: 0.0, offset_sd: 0.0 };
        world.sensor = (s != off).then_some(s);
    }
    if let Some(mut t) = r.table("actuation")? {
        let a = ActuationModel {
            // Past a full turn a bearing's spread is no wider; past 100% of the speed, a
            // speed's is a robot driving backwards as often as not.
            bearing_sd_rad: t.up_to("bearing_sd_rad", 0.0, std::f64::consts::TAU)?,
            speed_sd: t.up_to("speed_sd", 0.0, 1.0)?,
        };
        t.finish()?;
        world.actuation = (a.bearing_sd_rad > 0.0 || a.speed_sd > 0.0).then_some(a);
    }
    if let Some(mut t) = r.table("comm")? {
        let drop_probability = t.non_negative("drop_probability", 0.0)?;
        if drop_probability > 1.0 {
            return Err(
                t.error("drop_probability", format!("expected a probability in [0, 1], found {drop_probability}"))
            );
        }
        let c = CommModel {
            drop_probability,
            delay_steps: delay(&mut t)?,
            position_sd_m: t.up_to("position_sd_m", 0.0, sans_field::MAX_COORDINATE_M)?,
        };
        t.finish()?;
        world.comm = (c.drop_probability > 0.0 || c.delay_steps > 0 || c.position_sd_m > 0.0).then_some(c);
    }
    if let Some(mut t) = r.table("failures")? {
        world.failures = read_failures(&mut t, count)?;
        t.finish()?;
    }
    for mut t in r.tables("obstacle")? {
        let o = if t.choice("kind", &["circle", "polygon"], "circle")? == "circle" {
            {
                let center = t.req_array::<2>("center")?;
                crate::scenario::within_world(&t, "center", &center)?;
                let radius_m = t.positive("radius_m", None)?;
                crate::scenario::within_world(
                    &t,
                    "radius_m",
                    &[center[0].abs() + radius_m, center[1].abs() + radius_m],
                )?;
                Obstacle::Circle { center, radius_m }
            }
        } else {
            {
                let points = t.points("points")?.ok_or_else(|| {
                    t.table_error(format!("missing key `{}`: expected [[x, y], ...], 3 or more", t.path_of("points")))
                })?;
                crate::scenario::within_world(&t, "points", &points.concat())?;
                if let Some(problem) = polygon_problem(&points) {
                    return Err(t.error("points", problem));
                }
                Obstacle::polygon(points)
            }
        };
        t.finish()?;
        world.obstacles.push(o);
    }
    Ok(world)
}

fn read_failures(t: &mut TableReader<'_>, count: usize) -> Result<Option<FailureModel>, ConfigError> {
    let rate_per_s = t.non_negative("rate_per_s", 0.0)?;
    let mode = FailureMode::from_word(t.choice("mode", &FailureMode::WORDS, "silent")?);
    let n = t.count("count", 0, Some(0))?;
    let at_s = t.non_negative("at_s", 0.0)?;
    let mut scheduled = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for mut s in t.tables("scheduled")? {
        let robot = s.count("robot", 0, None)?;
        if robot >= count as i64 {
            return Err(s.error("robot", format!("expected a robot number below swarm.count = {count}, found {robot}")));
        }
        let robot = robot as usize;
        if !seen.insert(robot) {
            return Err(s.error("robot", format!("robot {robot} is scheduled to fail twice")));
        }
        let at = s.req_f64("at_s")?;
        if at < 0.0 {
            return Err(s.error("at_s", format!("expected seconds of 0 or more, found {}", sans_config::shown(at))));
        }
        let m = s.choice("mode", &FailureMode::WORDS, "silent")?;
        let m = if s.raw_value("mode").is_some() { FailureMode::from_word(m) } else { mode };
        s.finish()?;
        scheduled.push((robot, at, m));
    }
    let free = count - scheduled.len();
    if n as usize > free {
        return Err(
            t.error("count", format!("expected at most {free} robots (swarm.count less those scheduled), found {n}"))
        );
    }
    let on = rate_per_s > 0.0 || n > 0 || !scheduled.is_empty();
    Ok(on.then_some(FailureModel { rate_per_s, mode, count: n as usize, at_s, scheduled }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counted_failures_pick_distinct_unscheduled_robots_and_late_ones_never_happen() {
        let world = RealWorld {
            failures: Some(FailureModel {
                rate_per_s: 0.0,
                mode: FailureMode::Static,
                count: 4,
                at_s: 0.25,
                scheduled: vec![(2, 0.5, FailureMode::Stuck), (5, 99.0, FailureMode::Silent)],
            }),
            ..RealWorld::default()
        };
        let plan = world.planned_failures(10, 0.1, 50, 7);
        assert_eq!(plan[2], Some((5, FailureMode::Stuck)));
        assert_eq!(plan[5], None, "past the last step");
        let counted: Vec<usize> = (0..10).filter(|&r| plan[r] == Some((3, FailureMode::Static))).collect();
        assert_eq!(counted.len(), 4, "round(0.25 / 0.1) = 3 (halves up): {plan:?}");
        assert!(!counted.contains(&2) && !counted.contains(&5));
        assert_eq!(world.planned_failures(10, 0.1, 50, 7), plan, "the same seed picks the same robots");
        assert_ne!(world.planned_failures(10, 0.1, 50, 8), plan, "another seed, others");
    }

    #[test]
    fn the_sensors_pieces_do_what_they_say() {
        let s = SensorModel { noise_sd: 0.0, delay_steps: 0, tau_s: 0.5, quantum: 0.25, gain_sd: 0.0, offset_sd: 0.0 };
        assert_eq!(s.quantise(0.375), 0.5, "halves away from zero");
        assert_eq!(s.quantise(-0.375), -0.5);
        assert_eq!(s.quantise(0.3), 0.25);
        assert!((s.lag_gain(0.1) - (1.0 - (-0.2_f64).exp())).abs() < 1e-15);
        assert_eq!(s.calibration(3, 1), (1.0, 0.0));
        assert_eq!(s.raw(2.0, (1.5, 0.25), 0, 0, 1), 3.25);
    }
}

/// What robots broadcast in one step, by robot number.
#[derive(Debug, Clone, Default)]
pub(crate) struct Sent {
    pub positions: Vec<[f64; 2]>,
    pub readings: Vec<f64>,
    pub bearings: Vec<[f64; 2]>,
    /// Whether the robot broadcast at all (not silent after failing).
    pub heard: Vec<bool>,
}

/// A run's real-world state. Per-robot state is kept by robot number, so it does not
/// move when the slots are re-sorted; what the step reads per slot is built from it.
#[derive(Debug, Default)]
pub(crate) struct State {
    /// When each robot fails, and how (scheduled and counted failures).
    pub plan: Vec<Option<(usize, FailureMode)>>,
    /// How each failed robot failed.
    pub failed: Vec<Option<FailureMode>>,
    /// Each robot's sensor calibration `(g, o)`.
    pub calibration: Vec<(f64, f64)>,
    /// Each robot's true value at sample 0 (the delayed reading before `d` steps).
    pub first: Vec<f64>,
    /// The true values of the last `d + 1` steps: step `k mod (d + 1)`, then robot.
    pub past: Vec<f64>,
    /// Each robot's lag state.
    pub lag: Vec<f64>,
    /// The messages of the last `D + 1` steps, step `k mod (D + 1)`.
    pub sent: Vec<Sent>,
    /// This step's heard positions, readings, bearings and flags, by slot.
    pub heard_positions: Vec<[f64; 2]>,
    pub heard_readings: Vec<f64>,
    pub heard_bearings: Vec<[f64; 2]>,
    pub heard: Vec<bool>,
    /// Per slot, this step's draws made across threads before the robot-numbered state
    /// takes them: the sensor's noise, the broadcast positions.
    pub noise: Vec<f64>,
    pub broadcast: Vec<[f64; 2]>,
    /// Per slot, this step's actuation draws `(turn, factor)`.
    pub actuation: Vec<(f64, f64)>,
    /// The search of what each robot heard (its binned candidates).
    pub heard_search: PairSearch,
    /// Moves stopped by an obstacle in the step before the current sample.
    pub stops: u64,
    /// The longest any robot moved in the step before the current sample, metres.
    pub moved_m: f64,
    /// The least squared distance between two robots within `R_s` at the last
    /// contacts (infinite before the first, or when none was).
    pub closest_d2: f64,
    /// The sensor lag's `1 - exp(-dt / tau)` (1: no lag), fixed for the run.
    pub lag_gain: f64,
    /// A working robot's chance to fail at random in one step, `1 - exp(-rate dt)`.
    pub failure_chance: f64,
    /// Every robot, for the physical pairs' search; that search (its binned robots).
    pub everyone: Vec<bool>,
    pub physical_search: PairSearch,
}

impl State {
    /// The state at the start of a run of `count` robots.
    pub fn new(world: &RealWorld, count: usize, dt: f64, last: usize, seed: u64) -> Self {
        let mut s = State {
            plan: world.planned_failures(count, dt, last, seed),
            failed: vec![None; count],
            lag_gain: world.sensor.as_ref().map_or(1.0, |s| s.lag_gain(dt)),
            failure_chance: world.failures.as_ref().map_or(0.0, |f| -libm::expm1(-f.rate_per_s * dt)),
            everyone: vec![true; count],
            closest_d2: f64::INFINITY,
            ..State::default()
        };
        if let Some(sensor) = &world.sensor {
            s.calibration = (0..count).map(|r| sensor.calibration(r, seed)).collect();
            s.first = vec![0.0; count];
            s.past = vec![0.0; (sensor.delay_steps + 1) * count];
            s.lag = vec![0.0; count];
        }
        if let Some(comm) = &world.comm {
            let sent = Sent {
                positions: vec![[0.0; 2]; count],
                readings: vec![0.0; count],
                bearings: vec![[1.0, 0.0]; count],
                heard: vec![false; count],
            };
            s.sent = vec![sent; comm.delay_steps + 1];
        }
        s
    }

    /// The mode robot `r` fails in at the start of step `k`, if it fails then.
    pub fn fails(&self, world: &RealWorld, r: usize, k: usize, seed: u64) -> Option<FailureMode> {
        let chance = || uniforms(seed, purpose::FAILURE, r, k, 0)[0];
        self.fails_with(world, r, k, chance)
    }

    /// [`State::fails`] with robot `r`'s draw for the step given by `chance` (called
    /// only when random failures are on and no failure is planned now).
    pub fn fails_with(
        &self,
        world: &RealWorld,
        r: usize,
        k: usize,
        chance: impl FnOnce() -> f64,
    ) -> Option<FailureMode> {
        match self.plan[r] {
            Some((at, mode)) if at == k => Some(mode),
            _ if self.failure_chance > 0.0 && chance() < self.failure_chance => world.failures.as_ref().map(|f| f.mode),
            _ => None,
        }
    }

    /// Robot `r`'s reading at step `k` from its true value `s` (the sensor model), with
    /// the step's noise `n_r(k)` drawn already ([`SensorModel::noise`]: the draws run
    /// across threads, keyed by robot number; this update is robot by robot).
    pub fn read_with_noise(&mut self, sensor: &SensorModel, r: usize, k: usize, s: f64, noise: f64) -> f64 {
        let n = self.calibration.len();
        let d = sensor.delay_steps;
        if k == 0 {
            self.first[r] = s;
        }
        self.past[(k % (d + 1)) * n + r] = s;
        let delayed = if k < d { self.first[r] } else { self.past[((k - d) % (d + 1)) * n + r] };
        let (g, o) = self.calibration[r];
        let x = g * delayed + o + noise;
        let y = if k == 0 { x } else { self.lag[r] + self.lag_gain * (x - self.lag[r]) };
        self.lag[r] = y;
        sensor.quantise(y)
    }
}
