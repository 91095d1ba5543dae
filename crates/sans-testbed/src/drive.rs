//! `sans drive`: a real-time loop at a fixed control rate that reads each robot's pose
//! and reading from ROS 2 topics, runs the scenario's controller on them and sends each
//! robot a body-frame `Twist`, over Zenoh as `rmw_zenoh` lays ROS 2 out.
//!
//! Safety: data older than the timeout (by when it was received, on a monotonic clock)
//! is not fresh and the robot is left out; a robot with no fresh data gets a zero
//! command; every command is held to the speed limit; on the end of the run, Ctrl-C, an
//! error or a panic of the loop, every robot gets a zero command. Malformed messages,
//! unknown robots, messages without `rmw_zenoh`'s attachment (which `rmw_zenoh` itself
//! drops: its subscription logs "Unable to obtain attachment" and delivers nothing),
//! non-finite or absurd poses and readings, replays (a stamp or sequence number not
//! newer than the last) and floods (more than [`FLOOD_PER_STEP`] messages of a kind from
//! one robot in one control period) are counted and dropped.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime};

use sans_engine::{ControlError, Controller, Observer, Scenario, Testbed};
use zenoh::Wait;

use crate::cdr::{self, Twist};
use crate::ros::{self, Entity, FLOAT64, Node, POSE_STAMPED, TWIST};

/// Messages of one kind from one robot accepted per control period.
pub const FLOOD_PER_STEP: u32 = 20;

/// Positions beyond this (metres) are absurd for a testbed.
pub const MAX_POSITION_M: f64 = 1e6;

/// How to drive.
#[derive(Debug, Clone)]
pub struct DriveOptions {
    /// The Zenoh endpoint to connect to (a router, such as `rmw_zenoh`'s `rmw_zenohd`).
    pub endpoint: String,
    /// How long to wait for the endpoint, seconds.
    pub wait_s: f64,
    /// Set by Ctrl-C: the loop stops at its next period.
    pub stop: Arc<AtomicBool>,
}

/// What a drive counted.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct DriveReport {
    /// Control steps run.
    pub steps: usize,
    /// Periods the loop started late by more than a period.
    pub missed_deadlines: u64,
    /// Robot-steps without fresh data (nothing received within the timeout).
    pub stale: u64,
    /// Messages that were not the CDR they should be.
    pub malformed: u64,
    /// Messages for robots the scenario does not name.
    pub unknown: u64,
    /// Messages without `rmw_zenoh`'s 33-byte attachment.
    pub unattached: u64,
    /// Poses or readings that were not finite, or absurd.
    pub rejected: u64,
    /// Messages not newer than the last of their kind from their robot.
    pub replays: u64,
    /// Messages past the per-period budget.
    pub floods: u64,
    /// Commands the speed limit cut down.
    pub limited: u64,
}

/// Why a drive could not run.
#[derive(Debug, thiserror::Error)]
pub enum DriveError {
    /// The scenario has no `[testbed]` table.
    #[error("{0}: no [testbed] table: name the robots (`robots = [...]`) and their topics there")]
    NoTestbed(String),
    /// Nothing answered at the endpoint.
    #[error(
        "no Zenoh router answered at {endpoint} within {wait_s} s ({error}): start it (rmw_zenoh's `ros2 run rmw_zenoh_cpp rmw_zenohd`, or `python -m sans.testbed`), or give its address with --endpoint"
    )]
    NoRouter {
        /// The endpoint.
        endpoint: String,
        /// The wait.
        wait_s: f64,
        /// Zenoh's last error.
        error: String,
    },
    /// Zenoh refused a declaration or a publication.
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// The controller refused a step (its decision failed: a behaviour's error, a
    /// non-finite bearing).
    #[error(transparent)]
    Control(#[from] ControlError),
}

fn zerr(e: impl std::fmt::Display) -> DriveError {
    DriveError::Zenoh(e.to_string())
}

/// One robot's latest data, by when it was received.
#[derive(Debug, Default)]
struct Latest {
    pose: Option<([f64; 3], Instant)>,
    reading: Option<(f64, Instant)>,
    pose_stamp: Option<(i32, u32)>,
    reading_seq: Option<([u8; 16], i64)>,
    poses_this_step: u32,
    readings_this_step: u32,
}

#[derive(Default)]
struct Counters {
    accepted: AtomicU64,
    malformed: AtomicU64,
    unknown: AtomicU64,
    unattached: AtomicU64,
    rejected: AtomicU64,
    replays: AtomicU64,
    floods: AtomicU64,
}

impl Counters {
    /// Copies the counts into `report`.
    fn copy_into(&self, report: &mut DriveReport) {
        let get = |c: &AtomicU64| c.load(Ordering::Relaxed);
        (report.malformed, report.unknown, report.rejected) =
            (get(&self.malformed), get(&self.unknown), get(&self.rejected));
        (report.unattached, report.replays, report.floods) =
            (get(&self.unattached), get(&self.replays), get(&self.floods));
    }
}

/// Keeps a message as a robot's latest pose (`pose`) or reading, or says which counter
/// it goes to instead.
fn take<'c>(
    l: &mut Latest,
    sample: &zenoh::sample::Sample,
    pose: bool,
    counters: &'c Counters,
) -> Result<(), &'c AtomicU64> {
    let received = Instant::now();
    // As `rmw_zenoh`'s subscription: no attachment, nothing delivered.
    let attachment = sample.attachment().and_then(|a| ros::parse_attachment(&a.to_bytes()));
    let Some((sequence, _, gid)) = attachment else {
        return Err(&counters.unattached);
    };
    let bytes = sample.payload().to_bytes();
    if pose {
        l.poses_this_step += 1;
        if l.poses_this_step > FLOOD_PER_STEP {
            return Err(&counters.floods);
        }
        let p = cdr::decode_pose(&bytes).map_err(|_| &counters.malformed)?;
        let pose = [p.position[0], p.position[1], p.yaw()];
        if !pose.iter().all(|x| x.is_finite()) || pose[0].abs().max(pose[1].abs()) > MAX_POSITION_M {
            return Err(&counters.rejected);
        }
        if l.pose_stamp.is_some_and(|s| p.stamp <= s) {
            return Err(&counters.replays);
        }
        l.pose_stamp = Some(p.stamp);
        l.pose = Some((pose, received));
    } else {
        l.readings_this_step += 1;
        if l.readings_this_step > FLOOD_PER_STEP {
            return Err(&counters.floods);
        }
        let x = cdr::decode_float64(&bytes).map_err(|_| &counters.malformed)?;
        if !x.is_finite() || x.abs() > 1e300 {
            return Err(&counters.rejected);
        }
        if l.reading_seq.is_some_and(|(g, last)| g == gid && sequence <= last) {
            return Err(&counters.replays);
        }
        l.reading_seq = Some((gid, sequence));
        l.reading = Some((x, received));
    }
    Ok(())
}

/// The robot a key expression names, by the topic pattern (`/{robot}/pose`).
fn robot_of(key: &str, domain: u32, pattern: &str, robots: &[String]) -> Option<usize> {
    let (before, after) = pattern.trim_matches('/').split_once("{robot}")?;
    let rest = key.strip_prefix(&format!("{domain}/"))?;
    let name = rest.strip_prefix(before)?.split('/').next()?;
    let tail = &rest[before.len() + name.len()..];
    if !tail.starts_with(after) {
        return None;
    }
    robots.iter().position(|r| r == name)
}

fn now_ns() -> i64 {
    SystemTime::now().duration_since(SystemTime::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as i64)
}

/// Publishes zero commands to every robot of a link when dropped: on the end of the
/// run, an error, or a panic of the loop.
struct StopAll<'a>(&'a Link);

impl Drop for StopAll<'_> {
    fn drop(&mut self) {
        self.0.stop_all();
    }
}

/// The scenario's `[testbed]` table, or the error that says it has none.
fn testbed_of(scenario: &Scenario) -> Result<&Testbed, DriveError> {
    scenario.testbed.as_ref().ok_or_else(|| DriveError::NoTestbed(scenario.source.path().display().to_string()))
}

/// Why an endpoint is not a Zenoh locator SANS can connect to, if it is not: it must be
/// `tcp/HOST:PORT`, `udp/HOST:PORT`, `tls/HOST:PORT`, `quic/HOST:PORT`, `ws/HOST:PORT`
/// or `unixsock-stream/PATH`.
#[must_use]
pub fn endpoint_problem(endpoint: &str) -> Option<String> {
    let expected = "expected PROTOCOL/ADDRESS, such as tcp/127.0.0.1:7447 (tcp, udp, tls, quic, ws or unixsock-stream)";
    let Some((protocol, address)) = endpoint.split_once('/') else {
        return Some(expected.to_string());
    };
    match protocol {
        "unixsock-stream" if !address.is_empty() => None,
        "tcp" | "udp" | "tls" | "quic" | "ws" => {
            let port = address.rsplit_once(':').map(|(host, port)| (host, port.parse::<u16>()));
            match port {
                Some((host, Ok(p))) if !host.is_empty() && p > 0 => None,
                _ => Some(format!("expected HOST:PORT after `{protocol}/`, with a port from 1 to 65535")),
            }
        }
        _ => Some(expected.to_string()),
    }
}

/// Zenoh's error, its first line without the source location Zenoh appends (a path in
/// the build machine's cargo registry means nothing to a user).
fn zenoh_message(e: &impl std::fmt::Display) -> String {
    let text = e.to_string();
    let first = text.lines().next().unwrap_or("").trim();
    match first.find(" at /").or_else(|| first.find(" at ")).filter(|&i| first[i..].contains(".rs:")) {
        Some(i) => first[..i].trim_end().to_string(),
        None => first.to_string(),
    }
}

/// Opens a Zenoh client session on `endpoint`, trying until `wait_s` has passed or
/// `stop` is set.
///
/// # Errors
/// [`DriveError::NoRouter`] when nothing answered in time.
pub fn connect(endpoint: &str, wait_s: f64, stop: &AtomicBool) -> Result<zenoh::Session, DriveError> {
    // A wait too long for the clock (`--wait 1e19`) has no deadline: until `stop`.
    let until = Duration::try_from_secs_f64(wait_s).ok().and_then(|d| Instant::now().checked_add(d));
    loop {
        let mut config = zenoh::Config::default();
        for (key, value) in [
            ("mode", "\"client\"".to_string()),
            ("connect/endpoints", format!("[\"{endpoint}\"]")),
            ("scouting/multicast/enabled", "false".to_string()),
        ] {
            config.insert_json5(key, &value).map_err(zerr)?;
        }
        let last = match zenoh::open(config).wait() {
            Ok(s) => return Ok(s),
            Err(e) => zenoh_message(&e),
        };
        if until.is_some_and(|u| Instant::now() >= u) || stop.load(Ordering::Relaxed) {
            return Err(DriveError::NoRouter { endpoint: endpoint.to_string(), wait_s, error: last });
        }
        std::thread::sleep(Duration::from_millis(500));
    }
}

/// The wire of a drive: the scenario's robots' topics declared on a Zenoh session (as
/// a ROS 2 node, `sans_drive`, with its liveliness tokens), their latest poses and
/// readings kept as they arrive, and one control step ([`Link::step`]) that turns them
/// into commands. [`drive`] runs it at the testbed's rate; a bench can step it at will.
pub struct Link {
    testbed: Testbed,
    /// Each robot's command publisher, its GID and its sequence number (`rmw_zenoh`
    /// numbers each publisher's messages from 1).
    publishers: Vec<(zenoh::pubsub::Publisher<'static>, [u8; 16], AtomicU64)>,
    latest: Arc<Mutex<Vec<Latest>>>,
    counters: Arc<Counters>,
    timeout: Duration,
    limit: f64,
    _subscribers: [zenoh::pubsub::Subscriber<()>; 2],
    _tokens: Vec<zenoh::liveliness::LivelinessToken>,
}

impl Link {
    /// Declares the scenario's testbed topics on `session`.
    ///
    /// # Errors
    /// [`DriveError::NoTestbed`] without a `[testbed]` table; [`DriveError::Zenoh`] when
    /// Zenoh refuses a declaration.
    pub fn open(session: &zenoh::Session, scenario: &Scenario) -> Result<Self, DriveError> {
        let testbed = testbed_of(scenario)?.clone();
        let n = scenario.swarm.count;
        let node =
            Node { domain: testbed.domain_id, zid: session.zid().to_string(), id: 0, name: "sans_drive".to_string() };
        let mut tokens = vec![session.liveliness().declare_token(node.token()).wait().map_err(zerr)?];
        let topic = |pattern: &str, r: usize| pattern.replace("{robot}", &testbed.robots[r]);
        let mut publishers = Vec::with_capacity(n);
        let mut entity = 1;
        for r in 0..n {
            let t = topic(&testbed.command_topic, r);
            let token = node.entity_token(entity, Entity::Publisher, &t, &TWIST);
            entity += 1;
            let publisher =
                session.declare_publisher(ros::topic_key(testbed.domain_id, &t, &TWIST)).wait().map_err(zerr)?;
            publishers.push((publisher, ros::gid(&token), AtomicU64::new(1)));
            tokens.push(session.liveliness().declare_token(token).wait().map_err(zerr)?);
            for (pattern, ty) in [(&testbed.pose_topic, &POSE_STAMPED), (&testbed.reading_topic, &FLOAT64)] {
                let token = node.entity_token(entity, Entity::Subscription, &topic(pattern, r), ty);
                entity += 1;
                tokens.push(session.liveliness().declare_token(token).wait().map_err(zerr)?);
            }
        }
        let latest: Arc<Mutex<Vec<Latest>>> = Arc::new(Mutex::new((0..n).map(|_| Latest::default()).collect()));
        let counters = Arc::new(Counters::default());
        let wildcard = |pattern: &str, ty| ros::topic_key(testbed.domain_id, &pattern.replace("{robot}", "*"), ty);
        let subscribe = |pattern: &str, ty: &'static ros::RosType, pose: bool| {
            let (latest, counters, robots) = (Arc::clone(&latest), Arc::clone(&counters), testbed.robots.clone());
            let (domain, pattern) = (testbed.domain_id, pattern.to_string());
            session
                .declare_subscriber(wildcard(&pattern, ty))
                .callback(move |sample: zenoh::sample::Sample| {
                    let Some(r) = robot_of(sample.key_expr().as_str(), domain, &pattern, &robots) else {
                        counters.unknown.fetch_add(1, Ordering::Relaxed);
                        return;
                    };
                    let mut all = latest.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
                    match take(&mut all[r], &sample, pose, &counters) {
                        Ok(()) => counters.accepted.fetch_add(1, Ordering::Relaxed),
                        Err(c) => c.fetch_add(1, Ordering::Relaxed),
                    };
                })
                .wait()
                .map_err(zerr)
        };
        let subscribers =
            [subscribe(&testbed.pose_topic, &POSE_STAMPED, true)?, subscribe(&testbed.reading_topic, &FLOAT64, false)?];
        Ok(Link {
            timeout: Duration::from_secs_f64(testbed.timeout_s),
            limit: testbed.max_speed_mps.unwrap_or(scenario.swarm.speed_mps),
            testbed,
            publishers,
            latest,
            counters,
            _subscribers: subscribers,
            _tokens: tokens,
        })
    }

    /// Poses and readings accepted so far (every message not counted as bad).
    pub fn accepted(&self) -> u64 {
        self.counters.accepted.load(Ordering::Relaxed)
    }

    fn send(&self, r: usize, twist: &Twist) -> Result<(), DriveError> {
        let (p, gid, sequence) = &self.publishers[r];
        let seq = sequence.fetch_add(1, Ordering::SeqCst) as i64;
        p.put(cdr::encode_twist(twist)).attachment(ros::attachment(seq, now_ns(), gid).to_vec()).wait().map_err(zerr)
    }

    /// Sends every robot a zero command, three times over (a lost message must not
    /// leave a robot moving).
    pub fn stop_all(&self) {
        for _ in 0..3 {
            for r in 0..self.publishers.len() {
                let _ = self.send(r, &Twist::default());
            }
        }
    }

    /// Control step `k`: takes each robot's latest pose and reading (a robot without
    /// fresh ones is left out and counted stale), runs the controller on them (the
    /// sample handed to `observer`) and sends each robot its command, held to the speed
    /// limit. The counters go into `report`.
    ///
    /// # Errors
    /// The controller's refusal, or Zenoh's refusal to publish.
    pub fn step(
        &self,
        k: usize,
        controller: &mut Controller,
        observer: &mut dyn Observer,
        report: &mut DriveReport,
    ) -> Result<(), DriveError> {
        let n = self.publishers.len();
        let now = Instant::now();
        let (mut poses, mut readings) = (vec![[f64::NAN; 3]; n], vec![f64::NAN; n]);
        {
            let mut all = self.latest.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
            for (r, l) in all.iter_mut().enumerate() {
                let fresh = |at: Instant| now.duration_since(at) <= self.timeout;
                match (l.pose, l.reading) {
                    (Some((p, a)), Some((s, b))) if fresh(a) && fresh(b) => (poses[r], readings[r]) = (p, s),
                    _ => report.stale += 1,
                }
                (l.poses_this_step, l.readings_this_step) = (0, 0);
            }
        }
        let t = k as f64 / self.testbed.rate_hz;
        let commands = controller.command_observed(t, &poses, &readings, observer)?;
        for r in 0..n {
            let [mut vx, mut vy, wz] = commands.body_velocity[r];
            let speed = (vx * vx + vy * vy).sqrt();
            if speed > self.limit {
                (vx, vy) = (vx * self.limit / speed, vy * self.limit / speed);
                report.limited += 1;
            }
            self.send(r, &Twist { linear: [vx, vy, 0.0], angular: [0.0, 0.0, wz] })?;
        }
        report.steps += 1;
        self.counters.copy_into(report);
        Ok(())
    }
}

/// Drives the scenario's robots for its duration (`K + 1` control steps at the
/// testbed's rate), each step's sample handed to `observer`.
///
/// # Errors
/// See [`DriveError`]; every robot has been sent a zero command before it returns.
pub fn drive(
    scenario: &Scenario,
    options: &DriveOptions,
    observer: &mut dyn Observer,
) -> Result<DriveReport, DriveError> {
    // Refused before the wait for a router, not after it.
    let testbed = testbed_of(scenario)?;
    let session = connect(&options.endpoint, options.wait_s, &options.stop)?;
    let link = Link::open(&session, scenario)?;
    let stop_all = StopAll(&link);
    let mut controller = Controller::new(scenario);
    let period = Duration::from_secs_f64(1.0 / testbed.rate_hz);
    let mut report = DriveReport::default();
    let start = Instant::now();
    for k in 0..=scenario.steps() {
        if options.stop.load(Ordering::Relaxed) {
            break;
        }
        let deadline = start + period * k as u32;
        match deadline.checked_duration_since(Instant::now()) {
            Some(wait) => std::thread::sleep(wait),
            None if Instant::now() > deadline + period => report.missed_deadlines += 1,
            None => {}
        }
        link.step(k, &mut controller, observer, &mut report)?;
    }
    drop(stop_all);
    link.counters.copy_into(&mut report);
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_are_checked_and_zenohs_errors_lose_their_source_paths() {
        for good in ["tcp/127.0.0.1:7447", "udp/localhost:1", "tcp/[::1]:7447", "unixsock-stream//tmp/z.sock"] {
            assert_eq!(endpoint_problem(good), None, "{good}");
        }
        for bad in ["127.0.0.1:7447", "tcp/127.0.0.1", "tcp/:7447", "tcp/h:0", "tcp/h:70000", "http/h:80", ""] {
            assert!(endpoint_problem(bad).is_some(), "{bad}");
        }
        let e = "Unable to connect to any of [tcp/127.0.0.1:1]!  at /root/.cargo/registry/src/index/zenoh-1.10.2/src/net/runtime/orchestrator.rs:400.";
        assert_eq!(zenoh_message(&e), "Unable to connect to any of [tcp/127.0.0.1:1]!");
        assert_eq!(zenoh_message(&"plain"), "plain");
    }

    #[test]
    fn robots_are_found_by_their_topics_and_strangers_are_not() {
        let robots = vec!["r0".to_string(), "r1".to_string()];
        let key = |t: &str| ros::topic_key(0, t, &POSE_STAMPED);
        assert_eq!(robot_of(&key("/r1/pose"), 0, "/{robot}/pose", &robots), Some(1));
        assert_eq!(robot_of(&key("/r9/pose"), 0, "/{robot}/pose", &robots), None);
        assert_eq!(robot_of(&key("/r1/pose"), 1, "/{robot}/pose", &robots), None, "another domain");
        assert_eq!(robot_of(&key("/lab/r0/odom"), 0, "/lab/{robot}/odom", &robots), Some(0));
        assert_eq!(robot_of(&key("/lab/r0/pose"), 0, "/lab/{robot}/odom", &robots), None);
    }
}
