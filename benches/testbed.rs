//! Testbed mode's loop latency: pose in to command out. A Zenoh peer in this process
//! plays the robots (as `python -m sans.testbed` does, or a ROS 2 graph on
//! `rmw_zenohd`); `sans drive`'s own link connects to it over TCP on loopback. Each
//! iteration the robots publish every pose and reading, the link takes them as they
//! arrive, one control step runs the moment the last has arrived, and the iteration ends
//! when the robots have every command back. `sans drive` runs that step at its fixed
//! rate, so a pose waits up to one control period more before it is used.
//!
//! `cargo bench --bench testbed`; figures in BENCHMARKS.md.

use std::hint::black_box;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use sans::behavior::Registry;
use sans::sweep::plan::set_key;
use sans::{Controller, Scenario};
use sans_testbed::cdr::{self, PoseStamped};
use sans_testbed::drive::{DriveReport, Link, connect};
use sans_testbed::ros::{self, FLOAT64, POSE_STAMPED, TWIST};
use zenoh::Wait;

/// `scenarios/testbed_min.toml` with `n` robots on a grid around the sink, their
/// positions and their readings (the scenario's field there).
fn scenario(n: usize) -> (Scenario, Vec<[f64; 2]>, Vec<f64>) {
    let path = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/testbed_min.toml"));
    let base = Scenario::load(path).expect("the shipped scenario loads");
    let mut table = base.source.table().expect("its table");
    let side = (n as f64).sqrt().ceil() as usize;
    let positions: Vec<[f64; 2]> =
        (0..n).map(|i| [-3.0 + 0.8 * (i % side) as f64, -3.0 + 0.8 * (i / side) as f64]).collect();
    let points = positions.iter().map(|p| toml::Value::Array(vec![p[0].into(), p[1].into()])).collect();
    let robots = (0..n).map(|r| toml::Value::String(format!("r{r}"))).collect();
    for (key, value) in [
        ("swarm.count", toml::Value::Integer(n as i64)),
        ("initial.positions", toml::Value::Array(points)),
        ("testbed.robots", toml::Value::Array(robots)),
    ] {
        set_key(&mut table, key, value).expect("a key of the scenario");
    }
    let scenario = Scenario::from_table(base.source, &table, &Registry::builtin()).expect("the bench scenario");
    let readings = positions.iter().map(|p| scenario.field.value(*p)).collect();
    (scenario, positions, readings)
}

/// A loopback port no one holds now.
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").and_then(|l| l.local_addr()).expect("a free port").port()
}

/// The robots' side: a Zenoh peer listening on `endpoint`, a publisher per robot's pose
/// and reading, and a count of the commands that came back.
struct Robots {
    _session: zenoh::Session,
    poses: Vec<zenoh::pubsub::Publisher<'static>>,
    readings: Vec<zenoh::pubsub::Publisher<'static>>,
    commands: Arc<AtomicU64>,
    _subscriber: zenoh::pubsub::Subscriber<()>,
}

impl Robots {
    fn open(endpoint: &str, n: usize) -> Robots {
        let mut config = zenoh::Config::default();
        for (key, value) in [
            ("mode", "\"peer\"".to_string()),
            ("listen/endpoints", format!("[\"{endpoint}\"]")),
            ("scouting/multicast/enabled", "false".to_string()),
        ] {
            config.insert_json5(key, &value).expect("a valid Zenoh setting");
        }
        let session = zenoh::open(config).wait().expect("the robots' peer opens");
        let publisher =
            |topic: String, ty| session.declare_publisher(ros::topic_key(0, &topic, ty)).wait().expect("a publisher");
        let poses = (0..n).map(|r| publisher(format!("/r{r}/pose"), &POSE_STAMPED)).collect();
        let readings = (0..n).map(|r| publisher(format!("/r{r}/reading"), &FLOAT64)).collect();
        let commands = Arc::new(AtomicU64::new(0));
        let count = Arc::clone(&commands);
        let subscriber = session
            .declare_subscriber(ros::topic_key(0, "/*/cmd_vel", &TWIST))
            .callback(move |sample: zenoh::sample::Sample| {
                if cdr::decode_twist(&sample.payload().to_bytes()).is_ok() {
                    count.fetch_add(1, Ordering::Relaxed);
                }
            })
            .wait()
            .expect("a subscriber");
        Robots { _session: session, poses, readings, commands, _subscriber: subscriber }
    }

    /// Publishes every robot's pose (stamped `stamp` seconds) and reading, each with
    /// `rmw_zenoh`'s attachment (sequence number `stamp`; a robot's two publishers have
    /// GIDs of their own).
    fn publish(&self, positions: &[[f64; 2]], readings: &[f64], stamp: i32) {
        let attachment = |gid: u8| ros::attachment(i64::from(stamp), 0, &[gid; 16]).to_vec();
        for (r, (p, reading)) in positions.iter().zip(readings).enumerate() {
            let pose = PoseStamped::planar((stamp, 0), "world", p[0], p[1], 0.0);
            self.poses[r].put(cdr::encode_pose(&pose)).attachment(attachment(0)).wait().expect("a pose sent");
            let reading = cdr::encode_float64(*reading);
            self.readings[r].put(reading).attachment(attachment(1)).wait().expect("a reading sent");
        }
    }
}

/// Spins until `done` holds, or panics after 10 s (a lost message: the bench is wrong).
fn wait_for(what: &str, done: impl Fn() -> bool) {
    let give_up = Instant::now() + Duration::from_secs(10);
    while !done() {
        assert!(Instant::now() < give_up, "no {what} within 10 s");
        std::thread::yield_now();
    }
}

fn latency(c: &mut Criterion) {
    let mut group = c.benchmark_group("testbed/pose_in_to_command_out");
    group.measurement_time(Duration::from_secs(5));
    for n in [4, 16, 64] {
        let (scenario, positions, readings) = scenario(n);
        let endpoint = format!("tcp/127.0.0.1:{}", free_port());
        let robots = Robots::open(&endpoint, n);
        let session = connect(&endpoint, 10.0, &AtomicBool::new(false)).expect("the link connects");
        let link = Link::open(&session, &scenario).expect("the link opens");
        let mut controller = Controller::new(&scenario);
        let mut report = DriveReport::default();
        // Until the routes are up, messages may be lost: publish until one round arrives whole.
        let mut stamp = 1;
        loop {
            let before = link.accepted();
            robots.publish(&positions, &readings, stamp);
            stamp += 1;
            std::thread::sleep(Duration::from_millis(50));
            if link.accepted() == before + 2 * n as u64 {
                break;
            }
        }
        let mut k = 0;
        group.bench_function(BenchmarkId::from_parameter(n), |b| {
            b.iter_custom(|iterations| {
                let mut total = Duration::ZERO;
                for _ in 0..iterations {
                    let (accepted, commands) = (link.accepted(), robots.commands.load(Ordering::Relaxed));
                    let start = Instant::now();
                    robots.publish(&positions, &readings, stamp);
                    wait_for("poses", || link.accepted() == accepted + 2 * n as u64);
                    link.step(k, &mut controller, &mut (), &mut report).expect("a control step");
                    wait_for("commands", || robots.commands.load(Ordering::Relaxed) == commands + n as u64);
                    total += start.elapsed();
                    (stamp, k) = (stamp + 1, k + 1);
                }
                total
            });
        });
        assert_eq!(report.stale, 0, "every robot had fresh data at every step");
        black_box(report);
    }
    group.finish();
}

/// The decision alone: the controller's step on `n` robots' poses and readings.
fn decision(c: &mut Criterion) {
    let mut group = c.benchmark_group("testbed/controller_step");
    for n in [4, 16, 64] {
        let (scenario, positions, readings) = scenario(n);
        let poses: Vec<[f64; 3]> = positions.iter().map(|p| [p[0], p[1], 0.0]).collect();
        let mut controller = Controller::new(&scenario);
        let mut t = 0.0;
        group.bench_function(BenchmarkId::from_parameter(n), |b| {
            b.iter(|| {
                t += 0.1;
                black_box(controller.command(t, &poses, &readings).expect("a command"))
            });
        });
    }
    group.finish();
}

criterion_group!(benches, latency, decision);
criterion_main!(benches);
