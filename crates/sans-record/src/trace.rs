//! A run's samples kept in memory, robot by robot: recorded from a running simulation
//! ([`TraceRecorder`], what Python's `sans.run` returns) or read back from
//! `samples.csv` ([`Trace::read_csv`], what `sans plot` draws) or `run.mcap`
//! ([`Trace::read_mcap`], what the studio replays). One type for all three.

use std::path::Path;

use sans_engine::{Observer, OutputError, Sample};

use crate::MISSION_COLUMNS;
use crate::RecordError;
use crate::samples::{COLUMNS, PHASE_COLUMN};

/// Every kept sample of a run, per sample then robot (in robot order).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trace {
    /// `t_k` of each sample.
    pub times: Vec<f64>,
    /// Positions.
    pub positions: Vec<Vec<[f64; 2]>>,
    /// Headings, radians.
    pub headings: Vec<Vec<f64>>,
    /// True field values.
    pub values: Vec<Vec<f64>>,
    /// Bearings, radians.
    pub bearings: Vec<Vec<f64>>,
    /// What each robot's behaviours read.
    pub readings: Vec<Vec<f64>>,
    /// Whether each robot was working.
    pub working: Vec<Vec<bool>>,
    /// The mission's phase at each sample (docs/missions.md); empty outside a mission.
    pub phases: Vec<usize>,
    /// The mission's changes of phase, every one whatever samples were kept.
    pub changes: Vec<PhaseChange>,
}

/// A change of phase, for the pictures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseChange {
    /// When, seconds.
    pub time_s: f64,
    /// The phase left.
    pub from: usize,
    /// The phase entered.
    pub to: usize,
    /// The mark it made, if any.
    pub mark: Option<[f64; 2]>,
}

impl Trace {
    /// The robots in each sample.
    #[must_use]
    pub fn robots(&self) -> usize {
        self.positions.first().map_or(0, Vec::len)
    }

    /// The samples kept.
    #[must_use]
    pub fn samples(&self) -> usize {
        self.times.len()
    }

    /// Appends sample `s`, robot by robot.
    pub fn push(&mut self, s: &Sample<'_>) {
        let by_robot = |f: &dyn Fn(usize) -> f64| (0..s.len()).map(|r| f(s.slot(r))).collect::<Vec<f64>>();
        self.times.push(s.time_s);
        self.positions.push((0..s.len()).map(|r| s.positions[s.slot(r)]).collect());
        self.headings.push(by_robot(&|i| s.headings[i]));
        self.values.push(by_robot(&|i| s.values[i]));
        self.bearings.push(by_robot(&|i| s.bearing(i)));
        self.readings.push(by_robot(&|i| s.view.readings[i]));
        self.working.push((0..s.len()).map(|r| s.alive[s.slot(r)]).collect());
        self.phases.extend(s.phase);
    }

    /// Reads a run's `mission.csv` into [`Trace::changes`], naming phases by their
    /// index in `scenario`.
    pub fn read_mission_csv(&mut self, path: &Path, scenario: &sans_engine::Scenario) -> Result<(), RecordError> {
        let err = |e: &dyn std::fmt::Display| RecordError::reading(path, e);
        let mut reader = csv::Reader::from_path(path).map_err(|e| err(&e))?;
        let header = reader.headers().map_err(|e| err(&e))?.clone();
        let [t, _, from, to, x, y] = MISSION_COLUMNS.map(|name| column(&header, name, &MISSION_COLUMNS, path));
        let (t, from, to, x, y) = (t?, from?, to?, x?, y?);
        for (line, record) in reader.records().enumerate() {
            let record = record.map_err(|e| err(&e))?;
            let cell = |c: usize| record.get(c).unwrap_or("");
            if cell(from).is_empty() {
                continue; // the start
            }
            let bad = |what: &str| err(&format!("row {}: {what}", line + 2));
            let time_s: f64 = cell(t).parse().map_err(|_| bad("t_s is not a number"))?;
            let index = |name: &str| {
                scenario
                    .mission
                    .phases
                    .iter()
                    .position(|p| p.name == name)
                    .ok_or_else(|| bad(&format!("the scenario has no phase `{name}`")))
            };
            let (from, to) = (index(cell(from))?, index(cell(to))?);
            let mark = match (cell(x).parse::<f64>(), cell(y).parse::<f64>()) {
                (Ok(x), Ok(y)) => Some([x, y]),
                _ => None,
            };
            self.changes.push(PhaseChange { time_s, from, to, mark });
        }
        Ok(())
    }

    /// Reads `samples.csv`, finding its columns by name (spec/files.md: later columns
    /// may be added).
    pub fn read_csv(path: &Path) -> Result<Self, RecordError> {
        let err = |e: &dyn std::fmt::Display| RecordError::reading(path, e);
        let mut reader = csv::Reader::from_path(path).map_err(|e| err(&e))?;
        let header = reader.headers().map_err(|e| err(&e))?.clone();
        let [t, robot, x, y, heading, value, bearing, reading, working] =
            COLUMNS.map(|name| column(&header, name, &COLUMNS, path));
        let (t, robot, x, y, heading, value, bearing, reading, working) =
            (t?, robot?, x?, y?, heading?, value?, bearing?, reading?, working?);
        let phase = header.iter().position(|h| h == PHASE_COLUMN);
        let mut trace = Trace::default();
        for (line, record) in reader.records().enumerate() {
            let record = record.map_err(|e| err(&e))?;
            let num = |c: usize| -> Result<f64, RecordError> {
                record
                    .get(c)
                    .and_then(|s| s.parse().ok())
                    .ok_or_else(|| err(&format!("row {}: column {} is not a number", line + 2, c + 1)))
            };
            if num(robot)? == 0.0 {
                trace.times.push(num(t)?);
                trace.positions.push(Vec::new());
                trace.headings.push(Vec::new());
                trace.values.push(Vec::new());
                trace.bearings.push(Vec::new());
                trace.readings.push(Vec::new());
                trace.working.push(Vec::new());
                if let Some(c) = phase {
                    trace.phases.push(num(c)? as usize);
                }
            }
            let Some(ps) = trace.positions.last_mut() else { return Err(err(&"the first row is not robot 0")) };
            ps.push([num(x)?, num(y)?]);
            let last = trace.times.len() - 1;
            trace.headings[last].push(num(heading)?);
            trace.values[last].push(num(value)?);
            trace.bearings[last].push(num(bearing)?);
            trace.readings[last].push(num(reading)?);
            trace.working[last].push(num(working)? != 0.0);
        }
        if trace.times.is_empty() {
            return Err(err(&"no samples (was the run recorded with --record none?)"));
        }
        Ok(trace)
    }
}

impl Trace {
    /// Reads a recording's `/swarm` point clouds (robot order, 32-bit floats): every
    /// recorded sample's positions, headings, values, bearings and working flags. The
    /// readings are not recorded there, so they are the values; phases are left out.
    pub fn read_mcap(path: &Path) -> Result<Self, RecordError> {
        use prost::Message as _;
        let err = |e: &dyn std::fmt::Display| RecordError::reading(path, e);
        let bytes = std::fs::read(path).map_err(|e| err(&e))?;
        let mut trace = Trace::default();
        for message in mcap::MessageStream::new(&bytes).map_err(|e| err(&e))? {
            let message = message.map_err(|e| err(&e))?;
            if message.channel.topic != "/swarm" {
                continue;
            }
            let cloud = foxglove::messages::PointCloud::decode(&message.data[..]).map_err(|e| err(&e))?;
            let offset = |name: &str| {
                cloud
                    .fields
                    .iter()
                    .find(|f| f.name == name)
                    .map(|f| f.offset as usize)
                    .ok_or_else(|| err(&format!("/swarm has no field `{name}`")))
            };
            let [x, y, value, heading, bearing, working] =
                ["x", "y", "value", "heading_rad", "bearing_rad", "working"].map(offset);
            let (x, y, value, heading, bearing, working) = (x?, y?, value?, heading?, bearing?, working?);
            let stride = cloud.point_stride as usize;
            if stride == 0
                || cloud.data.len() % stride != 0
                || working >= stride
                || [x, y, value, heading, bearing].iter().any(|&o| o + 4 > stride)
            {
                return Err(err(&format!("/swarm point stride {stride} does not hold its fields")));
            }
            let points: Vec<&[u8]> = cloud.data.chunks_exact(stride).collect();
            let f32_at = |p: &[u8], o: usize| f64::from(f32::from_le_bytes([p[o], p[o + 1], p[o + 2], p[o + 3]]));
            trace.times.push(message.log_time as f64 * 1e-9);
            trace.positions.push(points.iter().map(|p| [f32_at(p, x), f32_at(p, y)]).collect());
            trace.headings.push(points.iter().map(|p| f32_at(p, heading)).collect());
            let values: Vec<f64> = points.iter().map(|p| f32_at(p, value)).collect();
            trace.readings.push(values.clone());
            trace.values.push(values);
            trace.bearings.push(points.iter().map(|p| f32_at(p, bearing)).collect());
            trace.working.push(points.iter().map(|p| p[working] != 0).collect());
        }
        if trace.times.is_empty() {
            return Err(err(&"no /swarm samples in the recording"));
        }
        Ok(trace)
    }
}

/// The index of the column `name` in a CSV file's `header`, found by name (spec/files.md:
/// later columns may be added), or an error naming the columns `expected`.
fn column(header: &csv::StringRecord, name: &str, expected: &[&str], path: &Path) -> Result<usize, RecordError> {
    header
        .iter()
        .position(|h| h == name)
        .ok_or_else(|| RecordError::reading(path, format!("no column `{name}` (expected {})", expected.join(","))))
}

/// Keeps every `every`-th sample of a run (the samples `--record every=K` keeps).
#[derive(Debug, Clone, Default)]
pub struct TraceRecorder {
    /// Keep samples `k` that are multiples of this (at least 1).
    pub every: usize,
    /// What was kept.
    pub trace: Trace,
}

impl TraceRecorder {
    /// A recorder of every `every`-th sample.
    #[must_use]
    pub fn new(every: usize) -> Self {
        Self { every: every.max(1), trace: Trace::default() }
    }
}

impl TraceRecorder {
    fn record(&mut self, s: &Sample<'_>) {
        if let Some(c) = s.change {
            self.trace.changes.push(PhaseChange { time_s: s.time_s, from: c.from, to: c.to, mark: c.mark });
        }
        if s.k.is_multiple_of(self.every) {
            self.trace.push(s);
        }
    }
}

impl Observer for TraceRecorder {
    fn observe(&mut self, s: &Sample<'_>) -> Result<(), OutputError> {
        self.record(s);
        Ok(())
    }

    /// It never reads the neighbour lists.
    fn reads_neighbor_lists(&self) -> bool {
        false
    }
}
