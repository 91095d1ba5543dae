//! `run.mcap`: an indexed, LZ4-chunked MCAP recording Foxglove opens with no setup.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use foxglove::Encode;
use mcap::records::MessageHeader;
use sans_engine::{Held, Observer, OutputError, Sample};
use sans_metrics::Metrics;

use crate::RecordError;
use crate::scene::{self, SceneBuilder};

/// Writes one run's recording as samples arrive (every `every`-th sample).
pub struct McapRecorder<'s> {
    path: PathBuf,
    scenario: Held<'s>,
    every: usize,
    writer: Option<mcap::Writer<BufWriter<File>>>,
    swarm: u16,
    cloud: scene::SwarmCloud,
    /// `/robots` and `/robot/<i>`, with the scene's trails, for swarms recorded robot
    /// by robot ([`scene::per_robot`]).
    per_robot: Option<(u16, Vec<u16>, SceneBuilder)>,
    metrics_channel: u16,
    /// A mission's `/mission` (its changes of phase, as log lines) and `/marks`.
    mission: Option<(u16, u16)>,
    sequence: u32,
    buf: Vec<u8>,
    last_time_ns: u64,
    error: Option<RecordError>,
    field_channel: u16,
    /// When `/field` is next written (a field that changes in time), seconds.
    next_field_s: Option<f64>,
}

/// The channels a recording opens: `/swarm`, the per-robot ones (`/robots` and
/// `/robot/<i>`) where the swarm is small, `/metrics`, a mission's `/mission` and
/// `/marks`; the last sequence number; and `/field`.
type Opened = (u16, Option<(u16, Vec<u16>)>, u16, Option<(u16, u16)>, u32, u16);

fn schema_of<T: Encode>(w: &mut mcap::Writer<BufWriter<File>>) -> Result<u16, mcap::McapError> {
    let s = T::get_schema().unwrap_or_else(|| foxglove::Schema::new("unknown", "protobuf", Vec::new()));
    w.add_schema(&s.name, &s.encoding, &s.data)
}

/// Encodes a Foxglove message into `buf` (cleared first).
fn encode<T: Encode>(message: &T, buf: &mut Vec<u8>) -> Result<(), mcap::McapError> {
    buf.clear();
    message.encode(buf).map_err(|e| mcap::McapError::Io(std::io::Error::other(e.to_string())))
}

impl<'s> McapRecorder<'s> {
    /// Creates the file and writes what is known before the run: the scenario, the
    /// field and the desired contour, all at `t = 0`.
    pub fn create(path: &Path, scenario: impl Into<Held<'s>>, every: usize) -> Result<Self, RecordError> {
        let held = scenario.into();
        let scenario: &sans_engine::Scenario = &held;
        let err = |e: &dyn std::fmt::Display| RecordError::new(path, e);
        let file = File::create(path).map_err(|e| err(&e))?;
        let options = mcap::WriteOptions::new()
            // LZ4 compresses on the writing thread: the bytes do not depend on the cores.
            .compression(Some(mcap::Compression::Lz4))
            // Level 1: recordings compress well at the fastest level.
            .compression_level(1)
            .profile("")
            .library(format!("sans {}", env!("CARGO_PKG_VERSION")));
        let mut w = options.create(BufWriter::new(file)).map_err(|e| err(&e))?;
        let none = BTreeMap::new();
        let mut open = || -> Result<Opened, mcap::McapError> {
            let log_schema = schema_of::<foxglove::messages::Log>(&mut w)?;
            let grid_schema = schema_of::<foxglove::messages::Grid>(&mut w)?;
            let scene_schema = schema_of::<foxglove::messages::SceneUpdate>(&mut w)?;
            let cloud_schema = schema_of::<foxglove::messages::PointCloud>(&mut w)?;
            let state_schema = w.add_schema("sans.RobotState", "jsonschema", scene::ROBOT_STATE_SCHEMA.as_bytes())?;
            let metrics_schema = w.add_schema("sans.Metrics", "jsonschema", scene::METRICS_SCHEMA.as_bytes())?;
            let scenario_ch = w.add_channel(log_schema, "/scenario", "protobuf", &none)?;
            let field_ch = w.add_channel(grid_schema, "/field", "protobuf", &none)?;
            let contour = scenario.contour_goal().map(|(value, _)| value);
            let contour_ch = match contour {
                Some(_) => Some(w.add_channel(scene_schema, "/contour", "protobuf", &none)?),
                None => None,
            };
            let obstacles = &scenario.world.obstacles;
            let obstacles_ch = if obstacles.is_empty() {
                None
            } else {
                Some(w.add_channel(scene_schema, "/obstacles", "protobuf", &none)?)
            };
            let swarm = w.add_channel(cloud_schema, "/swarm", "protobuf", &none)?;
            let per_robot = if scene::per_robot(scenario.swarm.count) {
                let robots = w.add_channel(scene_schema, "/robots", "protobuf", &none)?;
                let channels = (0..scenario.swarm.count)
                    .map(|i| w.add_channel(state_schema, &format!("/robot/{i}"), "json", &none))
                    .collect::<Result<Vec<_>, _>>()?;
                Some((robots, channels))
            } else {
                None
            };
            let metrics_channel = w.add_channel(metrics_schema, "/metrics", "json", &none)?;
            let mission = if scenario.mission.is_empty() {
                None
            } else {
                Some((
                    w.add_channel(log_schema, "/mission", "protobuf", &none)?,
                    w.add_channel(scene_schema, "/marks", "protobuf", &none)?,
                ))
            };
            let mut seq = 0;
            let mut put = |w: &mut mcap::Writer<BufWriter<File>>, channel_id: u16, data: &[u8]| {
                seq += 1;
                w.write_to_known_channel(
                    &MessageHeader { channel_id, sequence: seq, log_time: 0, publish_time: 0 },
                    data,
                )
            };
            let mut buf = Vec::new();
            encode(&scene::scenario_log(scenario), &mut buf)?;
            put(&mut w, scenario_ch, &buf)?;
            encode(&scene::field_grid(&scenario.field), &mut buf)?;
            put(&mut w, field_ch, &buf)?;
            if let (Some(level), Some(ch)) = (contour, contour_ch) {
                let lines = scenario.field.contours(level);
                encode(&scene::contour_scene(&lines, scenario.field.domain().width()), &mut buf)?;
                put(&mut w, ch, &buf)?;
            }
            if let Some(ch) = obstacles_ch {
                encode(&scene::obstacle_scene(obstacles, scenario.field.domain().width()), &mut buf)?;
                put(&mut w, ch, &buf)?;
            }
            Ok((swarm, per_robot, metrics_channel, mission, seq, field_ch))
        };
        let (swarm, per_robot, metrics_channel, mission, sequence, field_channel) = open().map_err(|e| err(&e))?;
        Ok(Self {
            path: path.to_path_buf(),
            every: every.max(1),
            writer: Some(w),
            swarm,
            cloud: scene::SwarmCloud::default(),
            per_robot: per_robot.map(|(robots, channels)| (robots, channels, SceneBuilder::new(scenario))),
            scenario: held.clone(),
            metrics_channel,
            mission,
            sequence,
            buf: Vec::new(),
            last_time_ns: 0,
            error: None,
            field_channel,
            next_field_s: if scenario.field.changes_in_time() { Some(scenario.field_record_every_s) } else { None },
        })
    }

    fn put(&mut self, channel_id: u16, log_time: u64) {
        let Some(w) = self.writer.as_mut() else { return };
        self.sequence += 1;
        let header = MessageHeader { channel_id, sequence: self.sequence, log_time, publish_time: log_time };
        if let Err(e) = w.write_to_known_channel(&header, &self.buf) {
            self.error = Some(RecordError::new(&self.path, e));
            self.writer = None;
        }
    }

    /// Writes the final metrics and the summary; reports the first write error, if any.
    pub fn finish(mut self, metrics: &Metrics) -> Result<(), RecordError> {
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, metrics).map_err(|e| RecordError::new(&self.path, e))?;
        self.put(self.metrics_channel, self.last_time_ns);
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        let mut w = self.writer.take().ok_or_else(|| RecordError::new(&self.path, "the recording was closed"))?;
        w.finish().map_err(|e| RecordError::new(&self.path, e))?;
        Ok(())
    }
}

impl McapRecorder<'_> {
    /// A mission's start and every change of phase, whatever samples are kept: the log
    /// line, and the marks when the change made one.
    fn observe_mission(&mut self, s: &Sample<'_>) {
        let Some((log_channel, marks_channel)) = self.mission else { return };
        let t = scene::nanos(s.time_s);
        // The start, then the change (a phase may end at the step it starts).
        if s.k == 0 {
            let first = s.change.map_or(s.phase.unwrap_or(0), |c| c.from);
            if !self.send(log_channel, t, &scene::mission_start(&self.scenario, s.time_s, first)) {
                return;
            }
        }
        let Some(c) = s.change else { return };
        if self.send(log_channel, t, &scene::mission_change(&self.scenario, s.time_s, c)) && c.mark.is_some() {
            let size = self.scenario.metrics.success_radius_m;
            self.send(marks_channel, t, &scene::marks_scene(s.view.marks, s.time_s, size));
        }
    }

    /// A field that changes in time: on `/field` as it is then, every `[field]
    /// record_every_s` (the first at `t = 0`, written with the scenario).
    fn observe_field(&mut self, s: &Sample<'_>) {
        let Some(next) = self.next_field_s else { return };
        // Within a hundredth of a step of the mark counts as at it (times are k * dt).
        if s.time_s + 1e-2 * self.scenario.dt_s < next {
            return;
        }
        let every = self.scenario.field_record_every_s;
        // The next mark `m * every` after this sample.
        self.next_field_s = Some(((s.time_s / every + 1e-9).floor() + 1.0) * every);
        let now = self.scenario.field.at(s.time_s);
        self.send(self.field_channel, scene::nanos(s.time_s), &scene::field_grid_at(&now, s.time_s));
    }

    /// Encodes `message` and writes it to `channel_id` at `log_time`; false (the error
    /// kept) when it could not be encoded.
    fn send<T: Encode>(&mut self, channel_id: u16, log_time: u64, message: &T) -> bool {
        if let Err(e) = encode(message, &mut self.buf) {
            self.error = Some(RecordError::new(&self.path, e));
            return false;
        }
        self.put(channel_id, log_time);
        true
    }
}

impl McapRecorder<'_> {
    fn record(&mut self, s: &Sample<'_>) {
        if self.writer.is_none() {
            return;
        }
        self.observe_mission(s);
        self.observe_field(s);
        if !s.k.is_multiple_of(self.every) {
            return;
        }
        let t = scene::nanos(s.time_s);
        self.last_time_ns = t;
        if let Err(e) = encode(self.cloud.at(s), &mut self.buf) {
            self.error = Some(RecordError::new(&self.path, e));
            return;
        }
        self.put(self.swarm, t);
        let Some((robots, channels, builder)) = self.per_robot.as_mut() else { return };
        let (robots, channels, update) = (*robots, channels.clone(), builder.robots(s));
        if !self.send(robots, t, &update) {
            return;
        }
        for (r, channel) in channels.into_iter().enumerate() {
            self.buf.clear();
            let state = scene::robot_state(s, r);
            if let Err(e) = serde_json::to_writer(&mut self.buf, &state) {
                self.error = Some(RecordError::new(&self.path, e));
                return;
            }
            self.put(channel, t);
        }
    }

    /// The first write error, which stops the run.
    fn status(&self) -> Result<(), OutputError> {
        self.error.as_ref().map_or(Ok(()), |e| Err(OutputError(e.to_string())))
    }
}

impl Observer for McapRecorder<'_> {
    fn observe(&mut self, s: &Sample<'_>) -> Result<(), OutputError> {
        self.record(s);
        self.status()
    }

    /// It never reads the neighbour lists.
    fn reads_neighbor_lists(&self) -> bool {
        false
    }
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use sans_engine::Simulation;
    use sans_metrics::Accumulator;

    use super::*;
    use crate::testing::{dispersing_with, folder};

    /// Messages per topic, and each topic's schema name.
    fn topics(path: &Path) -> BTreeMap<String, (usize, String)> {
        let bytes = std::fs::read(path).unwrap();
        let mut out: BTreeMap<String, (usize, String)> = BTreeMap::new();
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            let schema = m.channel.schema.as_ref().map_or_else(String::new, |s| s.name.clone());
            out.entry(m.channel.topic.clone()).or_insert((0, schema)).0 += 1;
        }
        out
    }

    fn record(count: usize, every: usize, name: &str) -> BTreeMap<String, (usize, String)> {
        record_with(count, every, name, "").0
    }

    /// Records a run; returns its topics and the JSON of `/robot/0`'s messages.
    fn record_with(
        count: usize,
        every: usize,
        name: &str,
        extra: &str,
    ) -> (BTreeMap<String, (usize, String)>, Vec<serde_json::Value>) {
        let scenario = dispersing_with(count, extra);
        let dir = folder(name);
        let path = dir.join("run.mcap");
        let mut mcap = McapRecorder::create(&path, &scenario, every).unwrap();
        let mut metrics = Accumulator::new(&scenario);
        Simulation::new(&scenario).run(&mut (&mut metrics, &mut mcap)).unwrap();
        mcap.finish(&metrics.finish()).unwrap();
        let t = topics(&path);
        let bytes = std::fs::read(&path).unwrap();
        let robot0 = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(Result::unwrap)
            .filter(|m| m.channel.topic == "/robot/0")
            .map(|m| serde_json::from_slice(&m.data).unwrap())
            .collect();
        let _ = std::fs::remove_dir_all(&dir);
        (t, robot0)
    }

    #[test]
    fn a_field_that_changes_is_recorded_as_it_changes() {
        let drifting = concat!(env!("CARGO_MANIFEST_DIR"), "/../../fields/drifting_source.toml");
        let text = format!(
            "name = \"unit\"\nduration_s = 2.0\ndt_s = 0.1\n[field]\npath = \"{drifting}\"\nrecord_every_s = 0.5\n\
             [swarm]\ncount = 3\nspeed_mps = 1.0\ncomm_range_m = 5.0\navoid_range_m = 2.0\n[[behavior]]\nkind = \"disperse\"\n"
        );
        let scenario =
            sans_engine::Scenario::from_text("unit.toml".as_ref(), &text, &sans_behavior::Registry::builtin()).unwrap();
        let dir = folder("mcap-field-in-time");
        let path = dir.join("run.mcap");
        let mut mcap = McapRecorder::create(&path, &scenario, 1).unwrap();
        let mut metrics = Accumulator::new(&scenario);
        Simulation::new(&scenario).run(&mut (&mut metrics, &mut mcap)).unwrap();
        mcap.finish(&metrics.finish()).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let fields: Vec<(u64, Vec<u8>)> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(Result::unwrap)
            .filter(|m| m.channel.topic == "/field")
            .map(|m| (m.log_time, m.data.to_vec()))
            .collect();
        // At t = 0 with the scenario, then every 0.5 s: 0.5, 1, 1.5 and 2.
        let times: Vec<u64> = fields.iter().map(|(t, _)| *t).collect();
        assert_eq!(times, [0, 500_000_000, 1_000_000_000, 1_500_000_000, 2_000_000_000]);
        // Each is the field as it is then: the source has moved, so the grids differ.
        assert_ne!(fields[0].1, fields[4].1);
        let mut want = Vec::new();
        encode(&scene::field_grid_at(&scenario.field.at(1.0), 1.0), &mut want).unwrap();
        assert_eq!(fields[2].1, want);
        let _ = std::fs::remove_dir_all(&dir);
        // A field that does not change is written once.
        assert_eq!(record(3, 1, "mcap-field-once")["/field"].0, 1);
    }

    #[test]
    fn the_real_world_is_in_the_recording() {
        let extra = "[sensor]\nnoise_sd = 0.5\n[failures]\nscheduled = [{ robot = 0, at_s = 0.5 }]\n\
                     [[obstacle]]\ncenter = [10.0, 10.0]\nradius_m = 2.0\n";
        let (t, robot0) = record_with(3, 1, "mcap-real", extra);
        assert_eq!(t["/obstacles"], (1, "foxglove.SceneUpdate".to_string()));
        assert_eq!(robot0.len(), 11);
        for (k, m) in robot0.iter().enumerate() {
            assert_eq!(m["working"], u8::from(k < 5), "sample {k}: {m}");
            assert_ne!(m["reading"], m["value"], "the reading is noisy: {m}");
        }
        let (plain, _) = record_with(3, 1, "mcap-plain", "");
        assert!(!plain.contains_key("/obstacles"));
    }

    #[test]
    fn a_small_swarm_is_recorded_as_a_cloud_and_robot_by_robot() {
        let t = record(3, 2, "mcap-small");
        // Samples 0, 2, 4, 6, 8, 10 of 11.
        assert_eq!(t["/swarm"], (6, "foxglove.PointCloud".to_string()));
        assert_eq!(t["/robots"].0, 6);
        for r in 0..3 {
            assert_eq!(t[&format!("/robot/{r}")].0, 6, "robot {r}");
        }
        assert!(!t.contains_key("/robot/3"));
        assert_eq!(t["/metrics"].0, 1);
        assert!(t.contains_key("/field"), "{:?}", t.keys().collect::<Vec<_>>());
    }

    #[test]
    fn a_swarm_past_the_per_robot_limit_is_recorded_as_one_cloud() {
        let t = record(scene::PER_ROBOT_MAX + 1, 5, "mcap-large");
        assert_eq!(t["/swarm"].0, 3);
        assert!(!t.contains_key("/robots") && !t.keys().any(|k| k.starts_with("/robot/")), "{:?}", t.keys());
        assert_eq!(t["/metrics"].0, 1);
    }
}
