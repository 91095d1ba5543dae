//! Foxglove messages of a run: the field, the desired contour, the robots, their plots.
//!
//! Built once here and written by both the MCAP file and the live server, so what a
//! person sees live is what the file holds.

use std::collections::VecDeque;

use foxglove::messages::{
    ArrowPrimitive, Color, Grid, LinePrimitive, Log, PackedElementField, Point3, PointCloud, Pose, Quaternion,
    SceneEntity, SceneUpdate, SpherePrimitive, Timestamp, Vector2, Vector3, line_primitive, log, packed_element_field,
};
use sans_engine::{Sample, Scenario};
use sans_field::{Contours, Field, FieldKind};
use serde::Serialize;

/// The frame every message is in.
pub const FRAME: &str = "world";
/// Recorded positions kept in each robot's trail.
pub const TRAIL_SAMPLES: usize = 50;
/// Trails (entities `robot/<i>/trail`) are re-sent with every this-many-th robot
/// update: they change slowly, and they are most of a recording's bytes.
pub const TRAIL_EVERY: usize = 5;
/// Columns (and rows) of the field's grid message for an analytic field.
pub const FIELD_GRID_CELLS: usize = 120;

/// The largest swarm recorded robot by robot (`/robots` entities and `/robot/<i>`
/// channels); a larger one has only the `/swarm` point cloud, which holds every robot
/// in one message a sample (MCAP's channel ids are 16 bits, and a scene of a million
/// entities is more than a viewer draws).
pub const PER_ROBOT_MAX: usize = 1000;

/// Whether a swarm of `count` robots is recorded robot by robot ([`PER_ROBOT_MAX`]).
#[must_use]
pub fn per_robot(count: usize) -> bool {
    count <= PER_ROBOT_MAX
}

/// The topics SANS writes, with what each holds (the README lists them too).
pub const TOPICS: [(&str, &str); 8] = [
    ("/scenario", "foxglove.Log: the scenario file's text, at t = 0"),
    ("/field", "foxglove.Grid: the field's values (`value`), published once at t = 0"),
    ("/contour", "foxglove.SceneUpdate: the desired contour as lines, at t = 0 (contour runs)"),
    ("/obstacles", "foxglove.SceneUpdate: the obstacles' outlines, at t = 0 (runs with `[[obstacle]]`)"),
    (
        "/swarm",
        "foxglove.PointCloud: every robot, one point each (x, y, z, value, heading_rad, bearing_rad, robot, working), any swarm size",
    ),
    (
        "/robots",
        "foxglove.SceneUpdate: per robot `robot/<i>` (a sphere, heading and bearing arrows) and its trail `robot/<i>/trail` (swarms of up to 1000)",
    ),
    ("/robot/<i>", "JSON: robot i's t_s, x_m, y_m, heading_rad, value, bearing_rad, state (swarms of up to 1000)"),
    ("/metrics", "JSON: the final metrics, at the last sample's time"),
];

/// The fields of a `/swarm` point, in order: name, type, byte offset.
const SWARM_FIELDS: [(&str, packed_element_field::NumericType, u32); 8] = [
    ("x", packed_element_field::NumericType::Float32, 0),
    ("y", packed_element_field::NumericType::Float32, 4),
    ("z", packed_element_field::NumericType::Float32, 8),
    ("value", packed_element_field::NumericType::Float32, 12),
    ("heading_rad", packed_element_field::NumericType::Float32, 16),
    ("bearing_rad", packed_element_field::NumericType::Float32, 20),
    ("robot", packed_element_field::NumericType::Uint32, 24),
    ("working", packed_element_field::NumericType::Uint8, 28),
];

/// Bytes per `/swarm` point (the last three pad it to a multiple of four).
pub const SWARM_POINT_BYTES: usize = 32;

/// The `/swarm` point clouds: every robot at a sample as one cloud, in robot order:
/// positions, values and angles as 32-bit floats (for viewing; samples.csv keeps every
/// bit), the robot's number and whether it is working. Foxglove colours the points by
/// any field. The message's fields are made once, its data each sample.
pub struct SwarmCloud(PointCloud);

impl Default for SwarmCloud {
    fn default() -> Self {
        Self(PointCloud {
            timestamp: None,
            frame_id: FRAME.to_string(),
            pose: Some(pose([0.0, 0.0], 0.0)),
            point_stride: SWARM_POINT_BYTES as u32,
            fields: SWARM_FIELDS
                .iter()
                .map(|&(name, kind, offset)| PackedElementField { name: name.to_string(), offset, r#type: kind as i32 })
                .collect(),
            data: Vec::new().into(),
        })
    }
}

impl SwarmCloud {
    /// The cloud of this sample.
    pub fn at(&mut self, s: &Sample<'_>) -> &PointCloud {
        let mut data = Vec::with_capacity(SWARM_POINT_BYTES * s.len());
        for r in 0..s.len() {
            let i = s.slot(r);
            let [x, y] = s.positions[i];
            for v in [x, y, 0.0, s.values[i], s.headings[i], s.bearing(i)] {
                data.extend_from_slice(&(v as f32).to_le_bytes());
            }
            data.extend_from_slice(&(r as u32).to_le_bytes());
            data.extend_from_slice(&[u8::from(s.alive[i]), 0, 0, 0]);
        }
        self.0.timestamp = Some(timestamp(s.time_s));
        self.0.data = data.into();
        &self.0
    }
}

/// Simulation time in nanoseconds, the log time of every message.
pub fn nanos(time_s: f64) -> u64 {
    (time_s * 1e9).round() as u64
}

fn timestamp(time_s: f64) -> Timestamp {
    let ns = nanos(time_s);
    Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32)
}

fn point(p: [f64; 2]) -> Point3 {
    Point3 { x: p[0], y: p[1], z: 0.0 }
}

fn pose(p: [f64; 2], yaw: f64) -> Pose {
    let (s, c) = (0.5 * yaw).sin_cos();
    Pose {
        position: Some(Vector3 { x: p[0], y: p[1], z: 0.0 }),
        orientation: Some(Quaternion { x: 0.0, y: 0.0, z: s, w: c }),
    }
}

/// A colour for robot `i`, distinct for the first ten (the tab10 palette).
pub fn robot_color(i: usize) -> [f64; 3] {
    const TAB10: [[u8; 3]; 10] = [
        [31, 119, 180],
        [255, 127, 14],
        [44, 160, 44],
        [214, 39, 40],
        [148, 103, 189],
        [140, 86, 75],
        [227, 119, 194],
        [127, 127, 127],
        [188, 189, 34],
        [23, 190, 207],
    ];
    let c = TAB10[i % 10];
    [f64::from(c[0]) / 255.0, f64::from(c[1]) / 255.0, f64::from(c[2]) / 255.0]
}

fn color(rgb: [f64; 3], a: f64) -> Color {
    Color { r: rgb[0], g: rgb[1], b: rgb[2], a }
}

/// The scenario's text as a log message.
pub fn scenario_log(scenario: &Scenario) -> Log {
    Log {
        timestamp: Some(timestamp(0.0)),
        level: log::Level::Info as i32,
        message: scenario.source.text().to_string(),
        name: scenario.name.clone(),
        file: scenario.source.path().display().to_string(),
        line: 0,
    }
}

/// The field's values on a grid: the file's own nodes for a gridded field, else
/// [`FIELD_GRID_CELLS`] cells a side sampled at their centres; `FLOAT32` field `value`.
pub fn field_grid(field: &Field) -> Grid {
    field_grid_at(field, 0.0)
}

/// The field as a `foxglove.Grid` stamped `time_s` (a field that changes in time, as it
/// is then: the caller passes `field.at(time_s)`).
#[must_use]
pub fn field_grid_at(field: &Field, time_s: f64) -> Grid {
    let d = *field.domain();
    let (nx, ny, origin, cell) = match field.kind() {
        FieldKind::Grid(g) => {
            let (hx, hy) = (d.width() / (g.nx() - 1) as f64, d.height() / (g.ny() - 1) as f64);
            (g.nx(), g.ny(), [d.xmin - 0.5 * hx, d.ymin - 0.5 * hy], [hx, hy])
        }
        FieldKind::Terms(_) => {
            let n = FIELD_GRID_CELLS;
            (n, n, [d.xmin, d.ymin], [d.width() / n as f64, d.height() / n as f64])
        }
    };
    let mut data = Vec::with_capacity(nx * ny * 4);
    for r in 0..ny {
        for c in 0..nx {
            let p = [origin[0] + (c as f64 + 0.5) * cell[0], origin[1] + (r as f64 + 0.5) * cell[1]];
            data.extend_from_slice(&(field.value(p) as f32).to_le_bytes());
        }
    }
    Grid {
        timestamp: Some(timestamp(time_s)),
        frame_id: FRAME.to_string(),
        pose: Some(Pose {
            position: Some(Vector3 { x: origin[0], y: origin[1], z: -0.01 }),
            orientation: Some(Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 }),
        }),
        column_count: nx as u32,
        cell_size: Some(Vector2 { x: cell[0], y: cell[1] }),
        row_stride: (nx * 4) as u32,
        cell_stride: 4,
        fields: vec![PackedElementField {
            name: "value".to_string(),
            offset: 0,
            r#type: packed_element_field::NumericType::Float32 as i32,
        }],
        data: data.into(),
    }
}

/// A closed (`LineLoop`) or open line through `points`, `thickness` wide.
fn line(points: Vec<Point3>, closed: bool, thickness: f64, rgb: [f64; 3]) -> LinePrimitive {
    LinePrimitive {
        r#type: if closed { line_primitive::Type::LineLoop } else { line_primitive::Type::LineStrip } as i32,
        pose: Some(pose([0.0, 0.0], 0.0)),
        thickness,
        scale_invariant: false,
        points,
        color: Some(color(rgb, 1.0)),
        colors: Vec::new(),
        indices: Vec::new(),
    }
}

/// One entity of lines at `t = 0`, for what a run shows from its start.
fn lines_at_start(id: &str, lines: Vec<LinePrimitive>, metadata: Vec<foxglove::messages::KeyValuePair>) -> SceneUpdate {
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![SceneEntity {
            timestamp: Some(timestamp(0.0)),
            frame_id: FRAME.to_string(),
            id: id.to_string(),
            lines,
            metadata,
            ..SceneEntity::default()
        }],
    }
}

/// The desired contour's pieces as one scene entity of lines.
pub fn contour_scene(contours: &Contours, domain_width: f64) -> SceneUpdate {
    let lines = contours
        .components
        .iter()
        .map(|c| line(c.points.iter().map(|p| point(*p)).collect(), c.closed, domain_width / 300.0, [1.0, 0.0, 1.0]))
        .collect();
    let level = foxglove::messages::KeyValuePair { key: "level".to_string(), value: contours.level.to_string() };
    lines_at_start("desired_contour", lines, vec![level])
}

/// The obstacles as one scene entity: each outline a closed line, circles as 96-gons.
#[must_use]
pub fn obstacle_scene(obstacles: &[sans_engine::obstacles::Obstacle], domain_width: f64) -> SceneUpdate {
    use sans_engine::obstacles::Obstacle;
    let lines = obstacles
        .iter()
        .map(|o| {
            let points: Vec<Point3> = match o {
                Obstacle::Circle { center, radius_m } => (0..96)
                    .map(|k| {
                        let a = std::f64::consts::TAU * f64::from(k) / 96.0;
                        point([center[0] + radius_m * a.cos(), center[1] + radius_m * a.sin()])
                    })
                    .collect(),
                Obstacle::Polygon { points } => points.iter().map(|p| point(*p)).collect(),
            };
            line(points, true, domain_width / 200.0, [0.1, 0.1, 0.1])
        })
        .collect();
    lines_at_start("obstacles", lines, Vec::new())
}

/// A mission's first phase as a log line (`/mission`), at `time_s`.
#[must_use]
pub fn mission_start(scenario: &Scenario, time_s: f64, phase: usize) -> Log {
    mission_line(scenario, time_s, format!("phase `{}` at t = {time_s} s", phase_name(scenario, phase)))
}

/// A mission's change of phase as a log line (`/mission`), at `time_s`.
#[must_use]
pub fn mission_change(scenario: &Scenario, time_s: f64, c: sans_engine::mission::Change) -> Log {
    let mark = c.mark.map(|m| format!(", marked ({:.2}, {:.2})", m[0], m[1])).unwrap_or_default();
    let (from, to) = (phase_name(scenario, c.from), phase_name(scenario, c.to));
    mission_line(scenario, time_s, format!("phase `{from}` -> `{to}` at t = {time_s} s{mark}"))
}

fn phase_name(scenario: &Scenario, phase: usize) -> &str {
    scenario.mission.phases.get(phase).map_or("?", |p| p.name.as_str())
}

/// An info line from the scenario's file, named `mission`.
fn mission_line(scenario: &Scenario, time_s: f64, message: String) -> Log {
    Log {
        timestamp: Some(timestamp(time_s)),
        level: log::Level::Info as i32,
        message,
        name: "mission".to_string(),
        file: scenario.source.path().display().to_string(),
        line: 0,
    }
}

/// Every mark a mission has made so far, as spheres `size_m` across (`/marks`).
#[must_use]
pub fn marks_scene(marks: &[[f64; 2]], time_s: f64, size_m: f64) -> SceneUpdate {
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![SceneEntity {
            timestamp: Some(timestamp(time_s)),
            frame_id: FRAME.to_string(),
            id: "marks".to_string(),
            spheres: marks
                .iter()
                .map(|m| SpherePrimitive {
                    pose: Some(pose(*m, 0.0)),
                    size: Some(Vector3 { x: size_m, y: size_m, z: size_m }),
                    color: Some(color([0.85, 0.1, 0.1], 0.8)),
                })
                .collect(),
            ..SceneEntity::default()
        }],
    }
}

/// One robot's plottable state (`/robot/<i>`).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct RobotState {
    /// Simulation time.
    pub t_s: f64,
    /// Position.
    pub x_m: f64,
    /// Position.
    pub y_m: f64,
    /// Body heading.
    pub heading_rad: f64,
    /// True field value at the robot.
    pub value: f64,
    /// Bearing command.
    pub bearing_rad: f64,
    /// What the robot's behaviours read (the true value under a sensor model, delayed,
    /// noisy, lagged or quantised; held once it failed).
    pub reading: f64,
    /// 1 while the robot works, 0 once it failed.
    pub working: u8,
    /// The first behaviour state any behaviour reports (contour: -1 below, 0 on, 1 above), else 0.
    pub state: i32,
    /// The mission's phase (docs/missions.md), left out outside a mission.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub phase: Option<usize>,
}

/// Builds the per-sample messages, keeping each robot's recent trail.
pub struct SceneBuilder {
    trails: Vec<VecDeque<[f64; 2]>>,
    size_m: f64,
    updates: usize,
}

impl SceneBuilder {
    /// A builder for a swarm of `count` robots; markers are sized to stay visible on
    /// the field's domain.
    pub fn new(scenario: &Scenario) -> Self {
        let size_m = (2.0 * scenario.swarm.robot_radius_m).max(scenario.field.domain().width() / 150.0);
        Self { trails: vec![VecDeque::with_capacity(TRAIL_SAMPLES); scenario.swarm.count], size_m, updates: 0 }
    }

    /// The robots as scene entities at this sample; call once per recorded sample.
    pub fn robots(&mut self, s: &Sample<'_>) -> SceneUpdate {
        let ts = timestamp(s.time_s);
        let with_trails = self.updates.is_multiple_of(TRAIL_EVERY) || s.k == s.last;
        self.updates += 1;
        let mut entities = Vec::with_capacity(2 * s.len());
        for (r, trail) in self.trails.iter_mut().enumerate() {
            let i = s.slot(r);
            let p = &s.positions[i];
            if trail.len() == TRAIL_SAMPLES {
                trail.pop_front();
            }
            trail.push_back(*p);
            // A failed robot is drawn grey.
            let (rgb, alive) = if s.alive[i] { (robot_color(r), 1.0) } else { ([0.55, 0.55, 0.55], 0.6) };
            let arrow = |yaw: f64, length: f64, rgb: [f64; 3]| ArrowPrimitive {
                pose: Some(pose(*p, yaw)),
                shaft_length: length,
                shaft_diameter: 0.15 * self.size_m,
                head_length: 0.5 * self.size_m,
                head_diameter: 0.4 * self.size_m,
                color: Some(color(rgb, alive)),
            };
            entities.push(SceneEntity {
                timestamp: Some(ts),
                frame_id: FRAME.to_string(),
                id: format!("robot/{r}"),
                spheres: vec![SpherePrimitive {
                    pose: Some(pose(*p, s.headings[i])),
                    size: Some(Vector3 { x: self.size_m, y: self.size_m, z: self.size_m }),
                    color: Some(color(rgb, alive)),
                }],
                arrows: vec![
                    arrow(s.headings[i], 1.5 * self.size_m, [0.2, 0.2, 0.2]),
                    arrow(s.bearing(i), 2.5 * self.size_m, rgb),
                ],
                ..SceneEntity::default()
            });
        }
        if with_trails {
            for (r, trail) in self.trails.iter().enumerate() {
                let alive = if s.alive[s.slot(r)] { 1.0 } else { 0.3 };
                entities.push(SceneEntity {
                    timestamp: Some(ts),
                    frame_id: FRAME.to_string(),
                    id: format!("robot/{r}/trail"),
                    lines: vec![LinePrimitive {
                        r#type: line_primitive::Type::LineStrip as i32,
                        pose: Some(pose([0.0, 0.0], 0.0)),
                        thickness: 0.2 * self.size_m,
                        scale_invariant: false,
                        points: trail.iter().map(|q| point(*q)).collect(),
                        color: Some(color(robot_color(r), 0.6 * alive)),
                        colors: Vec::new(),
                        indices: Vec::new(),
                    }],
                    ..SceneEntity::default()
                });
            }
        }
        SceneUpdate { deletions: Vec::new(), entities }
    }
}

/// Robot `r`'s plottable state at this sample (`r` a robot number, not a slot).
pub fn robot_state(s: &Sample<'_>, r: usize) -> RobotState {
    let i = s.slot(r);
    let state = s.state(i);
    RobotState {
        t_s: s.time_s,
        x_m: s.positions[i][0],
        y_m: s.positions[i][1],
        heading_rad: s.headings[i],
        value: s.values[i],
        bearing_rad: s.bearing(i),
        reading: s.view.readings[i],
        working: u8::from(s.alive[i]),
        state,
        phase: s.phase,
    }
}

/// The JSON schema of [`RobotState`], for the `/robot/<i>` channels.
pub const ROBOT_STATE_SCHEMA: &str = r#"{"type":"object","title":"sans.RobotState","properties":{"t_s":{"type":"number"},"x_m":{"type":"number"},"y_m":{"type":"number"},"heading_rad":{"type":"number"},"value":{"type":"number"},"bearing_rad":{"type":"number"},"reading":{"type":"number","description":"what the behaviours read"},"working":{"type":"integer","description":"1 working, 0 failed"},"state":{"type":"integer","description":"contour branch: -1 below, 0 on, 1 above; 0 otherwise"},"phase":{"type":"integer","description":"the mission's phase, by its index in the scenario (missions only)"}}}"#;

/// The JSON schema of the `/metrics` message.
pub const METRICS_SCHEMA: &str =
    r#"{"type":"object","title":"sans.Metrics","description":"every metric by name, null where undefined"}"#;
