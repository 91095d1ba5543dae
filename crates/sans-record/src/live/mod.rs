//! `sans run --live`: the run served over Foxglove's WebSocket protocol on loopback,
//! paced to real time (or a multiple of it), with the same messages as `run.mcap`.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use foxglove::messages::{Grid, Log, PointCloud, SceneUpdate};
use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{Channel, Context, PartialMetadata, RawChannel, Schema, WebSocketServer, WebSocketServerHandle};
use sans_engine::{Observer, OutputError, Sample, Scenario};

use crate::scene::{self, SceneBuilder};

mod gateway;
pub use gateway::LEGACY_SUBPROTOCOL;

/// How the live server runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiveOptions {
    /// The loopback port (0: any free port).
    pub port: u16,
    /// Simulated seconds per wall-clock second (1: real time).
    pub speed: f64,
    /// Wait for a client to subscribe to `/robots` or `/swarm` before the run starts.
    pub wait_for_client: bool,
    /// Serve every `every`-th sample.
    pub every: usize,
}

/// Notes the first subscription to `/robots` or `/swarm`.
struct Subscribed(Arc<AtomicBool>);

impl ServerListener for Subscribed {
    fn on_subscribe(&self, _client: Client, channel: ChannelView) {
        if channel.topic() == "/robots" || channel.topic() == "/swarm" {
            self.0.store(true, Ordering::SeqCst);
        }
    }
}

/// Why the live server could not start.
#[derive(Debug, thiserror::Error)]
#[error("cannot serve on 127.0.0.1:{port}: {message}")]
pub struct LiveError {
    /// The port asked for.
    pub port: u16,
    /// What went wrong.
    pub message: String,
}

/// A running live server, fed samples as an [`Observer`].
pub struct LiveServer<'s> {
    scenario: &'s Scenario,
    handle: Option<WebSocketServerHandle>,
    /// The public port, in front of the SDK's server.
    gateway: Option<gateway::Gateway>,
    swarm: Channel<PointCloud>,
    cloud: scene::SwarmCloud,
    /// `/robots` and `/robot/<i>`, with the scene's trails, for swarms served robot by
    /// robot ([`scene::per_robot`]).
    per_robot: Option<(Channel<SceneUpdate>, Vec<Arc<RawChannel>>, SceneBuilder)>,
    field: Channel<Grid>,
    contour: Channel<SceneUpdate>,
    obstacles: Channel<SceneUpdate>,
    log: Channel<Log>,
    options: LiveOptions,
    start: Option<Instant>,
    next_static_s: f64,
    _context: Arc<Context>,
}

impl<'s> LiveServer<'s> {
    /// Starts the server on `127.0.0.1` and, if asked, waits for a client.
    pub fn start(
        scenario: &'s Scenario,
        options: LiveOptions,
        mut on_ready: impl FnMut(u16),
    ) -> Result<Self, LiveError> {
        let err = |message: String| LiveError { port: options.port, message };
        let context = Context::new();
        let subscribed = Arc::new(AtomicBool::new(false));
        let handle = WebSocketServer::new()
            .name(format!("sans {}", scenario.name))
            .bind("127.0.0.1", 0)
            .context(&context)
            .listener(Arc::new(Subscribed(Arc::clone(&subscribed))))
            .start_blocking()
            .map_err(|e| err(e.to_string()))?;
        let gateway = gateway::Gateway::start(options.port, handle.port()).map_err(|e| err(e.to_string()))?;
        let state_schema = Schema::new("sans.RobotState", "jsonschema", scene::ROBOT_STATE_SCHEMA.as_bytes().to_vec());
        let per_robot = if scene::per_robot(scenario.swarm.count) {
            let states = (0..scenario.swarm.count)
                .map(|i| {
                    context
                        .channel_builder(format!("/robot/{i}"))
                        .message_encoding("json")
                        .schema(state_schema.clone())
                        .build_raw()
                        .map_err(|e| err(e.to_string()))
                })
                .collect::<Result<Vec<_>, _>>()?;
            Some((context.channel_builder("/robots").build(), states, SceneBuilder::new(scenario)))
        } else {
            None
        };
        let server = Self {
            scenario,
            swarm: context.channel_builder("/swarm").build(),
            cloud: scene::SwarmCloud::default(),
            per_robot,
            field: context.channel_builder("/field").build(),
            contour: context.channel_builder("/contour").build(),
            obstacles: context.channel_builder("/obstacles").build(),
            log: context.channel_builder("/scenario").build(),
            handle: Some(handle),
            gateway: Some(gateway),
            options,
            start: None,
            next_static_s: 0.0,
            _context: context,
        };
        on_ready(server.port());
        if options.wait_for_client {
            while !subscribed.load(Ordering::SeqCst) {
                std::thread::sleep(Duration::from_millis(20));
            }
            // Give the client's other subscriptions a moment to arrive.
            std::thread::sleep(Duration::from_millis(300));
        }
        Ok(server)
    }

    /// The port the server listens on.
    pub fn port(&self) -> u16 {
        self.gateway.as_ref().map_or(0, gateway::Gateway::port)
    }

    /// The scenario, the field and the contour: sent at the start and every few
    /// simulated seconds, so a client that joins late still sees them (a field that
    /// changes in time, as it is then, every `[field] record_every_s`).
    fn publish_static(&self, time_s: f64) {
        let time_ns = scene::nanos(time_s);
        let now = self.scenario.field.changes_in_time().then(|| self.scenario.field.at(time_s));
        let field = now.as_ref().unwrap_or(&self.scenario.field);
        self.log.log_with_time(&scene::scenario_log(self.scenario), time_ns);
        self.field.log_with_time(&scene::field_grid_at(field, time_s), time_ns);
        if let Some((level, _)) = self.scenario.contour_goal() {
            let lines = field.contours(level);
            self.contour.log_with_time(&scene::contour_scene(&lines, field.domain().width()), time_ns);
        }
        if !self.scenario.world.obstacles.is_empty() {
            let width = self.scenario.field.domain().width();
            self.obstacles.log_with_time(&scene::obstacle_scene(&self.scenario.world.obstacles, width), time_ns);
        }
    }

    /// Stops the server.
    pub fn stop(mut self) {
        self.gateway.take();
        if let Some(h) = self.handle.take() {
            let _ = h.stop();
        }
    }
}

/// How often the scenario, the field and the contour are sent again, simulated seconds.
const STATIC_EVERY_S: f64 = 5.0;

impl LiveServer<'_> {
    fn record(&mut self, s: &Sample<'_>) {
        if !s.k.is_multiple_of(self.options.every.max(1)) {
            return;
        }
        let start = *self.start.get_or_insert_with(Instant::now);
        // A speed so slow the due time overflows the clock waits for ever, never panics.
        let due = Duration::try_from_secs_f64((s.time_s / self.options.speed).max(0.0)).unwrap_or(Duration::MAX);
        if let Some(wait) = due.checked_sub(start.elapsed()) {
            std::thread::sleep(wait);
        }
        let t = scene::nanos(s.time_s);
        if s.time_s >= self.next_static_s {
            self.publish_static(s.time_s);
            let every = if self.scenario.field.changes_in_time() {
                self.scenario.field_record_every_s.min(STATIC_EVERY_S)
            } else {
                STATIC_EVERY_S
            };
            self.next_static_s = s.time_s + every;
        }
        self.swarm.log_with_time(self.cloud.at(s), t);
        if let Some((robots, states, builder)) = self.per_robot.as_mut() {
            robots.log_with_time(&builder.robots(s), t);
            for (i, ch) in states.iter().enumerate() {
                if let Ok(json) = serde_json::to_vec(&scene::robot_state(s, i)) {
                    ch.log_with_meta(&json, PartialMetadata::with_log_time(t));
                }
            }
        }
        if let Some(h) = &self.handle {
            h.broadcast_time(t);
        }
    }
}

impl Observer for LiveServer<'_> {
    fn observe(&mut self, s: &Sample<'_>) -> Result<(), OutputError> {
        self.record(s);
        Ok(())
    }

    /// It never reads the neighbour lists.
    fn reads_neighbor_lists(&self) -> bool {
        false
    }
}
