//! What the page draws, made in the server: the field as a grid of values (binary), its
//! contour lines and features (JSON, once per field), and each frame of the swarm
//! (binary: positions, headings, working flags and the plotted measures).
//!
//! Binary messages are little-endian. A frame is a 64-byte head, then `x[n]`, `y[n]`,
//! `heading[n]` as 32-bit floats and `working[n]` as bytes:
//!
//! | bytes | what |
//! |---|---|
//! | 0 | 1 (a frame) |
//! | 1 | flags: 1 the run is done, 2 a replay |
//! | 4..8 | `n`, robots (u32) |
//! | 8..16 | `k`, the sample's index (f64; -1 before the first) |
//! | 16..24 | `t_k`, seconds (f64) |
//! | 24..28 | the mission's phase (i32; -1 outside a mission) |
//! | 28..32 | the replay's sample count (u32; 0 for a live run) |
//! | 32..64 | the mean reading, the goal's value, the spread, the distance to the goal (f64 each; NaN where undefined) |
//!
//! A field is kind 2: `nx`, `ny` (u32 at 4 and 8), then at 16 `xmin, xmax, ymin, ymax,
//! vmin, vmax, t` (f64), then at 72 `nx * ny` values (f32, rows of constant y from ymin).

use sans_behavior::{Feature, Goal};
use sans_engine::Scenario;
use sans_engine::measures;
use sans_engine::obstacles::Obstacle;
use sans_field::{Field, nearest_projection};
use serde_json::{Value, json};

/// Grid nodes along the field's longer side.
pub const FIELD_NODES: usize = 161;
/// Contour levels drawn over the heat map.
pub const CONTOUR_LEVELS: usize = 12;
/// The most robots whose distance to a line goal is averaged for the plot.
const DISTANCE_ROBOTS: usize = 1000;

/// One frame's robots (robot order).
#[derive(Debug, Clone, Copy)]
pub struct Swarm<'a> {
    /// The sample's index, `None` before the first.
    pub k: Option<usize>,
    /// `t_k`, seconds.
    pub time_s: f64,
    /// Positions, metres.
    pub positions: &'a [[f64; 2]],
    /// Headings, radians.
    pub headings: &'a [f64],
    /// What each robot read.
    pub readings: &'a [f64],
    /// Whether each robot works.
    pub working: &'a [bool],
    /// A mission's phase.
    pub phase: Option<usize>,
}

impl<'a> Swarm<'a> {
    /// Sample `i` of a recorded run.
    #[must_use]
    pub fn of_trace(t: &'a sans_record::Trace, i: usize) -> Swarm<'a> {
        Swarm {
            k: Some(i),
            time_s: t.times[i],
            positions: &t.positions[i],
            headings: &t.headings[i],
            readings: &t.readings[i],
            working: &t.working[i],
            phase: t.phases.get(i).copied(),
        }
    }
}

/// The measures plotted beside the arena.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measures {
    /// The working robots' mean reading.
    pub mean_reading: f64,
    /// The value the goal has: the field's extremum, or the contour's level.
    pub goal_value: f64,
    /// The working robots' spread about their centroid, metres.
    pub spread: f64,
    /// How far the swarm is from its goal, metres: its centroid from a point goal, its
    /// robots' mean distance from a line goal (a contour, a crest line, a front).
    pub distance: f64,
}

impl Measures {
    /// The measures of `swarm` in `scenario`.
    #[must_use]
    pub fn of(scenario: &Scenario, swarm: &Swarm<'_>) -> Measures {
        let space = scenario.space;
        let mean_reading = measures::mean_over(swarm.working, |i| swarm.readings[i]).unwrap_or(f64::NAN);
        let centroid = measures::centroid(swarm.positions, swarm.working, space);
        let spread =
            centroid.and_then(|c| measures::spread(swarm.positions, swarm.working, space, c)).unwrap_or(f64::NAN);
        let field = &scenario.field;
        let goal = scenario.goals().find(|g| !matches!(g, Goal::None)).unwrap_or(Goal::None);
        let to_point = |p: [f64; 2]| centroid.map_or(f64::NAN, |c| measures::distance(c, p, space));
        let to_lines = |lines: &[sans_field::Polyline]| {
            if lines.is_empty() {
                return f64::NAN;
            }
            let (sum, n) = (0..swarm.positions.len())
                .filter(|&i| swarm.working[i])
                .take(DISTANCE_ROBOTS)
                .map(|i| nearest_projection(lines, swarm.positions[i]).map_or(f64::INFINITY, |(_, (d, _))| d))
                .fold((0.0, 0_usize), |(s, n), d| (s + d, n + 1));
            if n == 0 { f64::NAN } else { sum / n as f64 }
        };
        let (goal_value, distance) = match goal {
            Goal::Maximum => (field.global_max().value, to_point(field.global_max().at)),
            Goal::Minimum => (field.global_min().value, to_point(field.global_min().at)),
            Goal::Point(p) => (f64::NAN, to_point(p)),
            Goal::Contour { value, .. } => (value, to_lines(&field.contours(value).components)),
            Goal::Feature { feature, .. } => {
                let d = match feature {
                    Feature::Ridge => to_lines(&field.crests(1.0)),
                    Feature::Trench => to_lines(&field.crests(-1.0)),
                    Feature::Front => to_lines(&field.fronts()),
                    Feature::Saddle => {
                        let saddles = field.saddles();
                        centroid.and_then(|c| measures::nearest(saddles.iter(), c, space)).unwrap_or(f64::NAN)
                    }
                };
                (f64::NAN, d)
            }
            Goal::None => (f64::NAN, f64::NAN),
        };
        Measures { mean_reading, goal_value, spread, distance }
    }
}

/// Flags of a frame.
pub const DONE: u8 = 1;
/// A frame of a replay.
pub const REPLAY: u8 = 2;

/// A frame as the page reads it.
#[must_use]
pub fn frame(swarm: &Swarm<'_>, m: &Measures, flags: u8, replay_samples: usize) -> Vec<u8> {
    let n = swarm.positions.len();
    let mut out = Vec::with_capacity(64 + 13 * n);
    out.extend_from_slice(&[1, flags, 0, 0]);
    out.extend_from_slice(&u32::try_from(n).unwrap_or(u32::MAX).to_le_bytes());
    out.extend_from_slice(&swarm.k.map_or(-1.0, |k| k as f64).to_le_bytes());
    out.extend_from_slice(&swarm.time_s.to_le_bytes());
    out.extend_from_slice(&swarm.phase.and_then(|p| i32::try_from(p).ok()).unwrap_or(-1).to_le_bytes());
    out.extend_from_slice(&u32::try_from(replay_samples).unwrap_or(u32::MAX).to_le_bytes());
    for v in [m.mean_reading, m.goal_value, m.spread, m.distance] {
        out.extend_from_slice(&v.to_le_bytes());
    }
    for axis in 0..2 {
        for p in swarm.positions {
            out.extend_from_slice(&(p[axis] as f32).to_le_bytes());
        }
    }
    for h in swarm.headings {
        out.extend_from_slice(&(*h as f32).to_le_bytes());
    }
    out.extend(swarm.working.iter().map(|&w| u8::from(w)));
    out
}

/// The field at `t` on a grid of [`FIELD_NODES`] along its longer side.
#[must_use]
pub fn field_grid(field: &Field, t: f64) -> Vec<u8> {
    let now;
    let f = if field.changes_in_time() {
        now = field.at(t);
        &now
    } else {
        field
    };
    let d = f.domain();
    let (w, h) = (d.width(), d.height());
    let long = w.max(h).max(f64::MIN_POSITIVE);
    let nx = ((FIELD_NODES - 1) as f64 * w / long).round().max(1.0) as usize + 1;
    let ny = ((FIELD_NODES - 1) as f64 * h / long).round().max(1.0) as usize + 1;
    let mut values = Vec::with_capacity(nx * ny);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for j in 0..ny {
        let y = d.ymin + h * j as f64 / (ny - 1) as f64;
        for i in 0..nx {
            let x = d.xmin + w * i as f64 / (nx - 1) as f64;
            let v = f.value([x, y]);
            if v.is_finite() {
                lo = lo.min(v);
                hi = hi.max(v);
            }
            values.push(v as f32);
        }
    }
    if lo > hi {
        (lo, hi) = (0.0, 0.0);
    }
    let mut out = Vec::with_capacity(72 + 4 * values.len());
    out.extend_from_slice(&[2, 0, 0, 0]);
    out.extend_from_slice(&u32::try_from(nx).unwrap_or(0).to_le_bytes());
    out.extend_from_slice(&u32::try_from(ny).unwrap_or(0).to_le_bytes());
    out.extend_from_slice(&[0; 4]);
    for v in [d.xmin, d.xmax, d.ymin, d.ymax, lo, hi, t] {
        out.extend_from_slice(&v.to_le_bytes());
    }
    for v in values {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

fn polylines(lines: &[sans_field::Polyline]) -> Value {
    Value::Array(
        lines
            .iter()
            .map(|l| json!({"closed": l.closed, "points": l.points.iter().flat_map(|p| [round(p[0]), round(p[1])]).collect::<Vec<_>>()}))
            .collect(),
    )
}

/// Metres to the millimetre: lines for drawing, not for measuring.
fn round(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

fn point(p: [f64; 2]) -> Value {
    json!([round(p[0]), round(p[1])])
}

/// What is drawn over the heat map: contour lines at even levels, the goal's contour,
/// the field's features (crest and trough lines, fronts, saddles, extrema) and the
/// obstacles.
#[must_use]
pub fn overlay(scenario: &Scenario) -> Value {
    let field = &scenario.field;
    let (lo, hi) = (field.global_min().value, field.global_max().value);
    let levels: Vec<Value> = (1..=CONTOUR_LEVELS)
        .map(|i| lo + (hi - lo) * i as f64 / (CONTOUR_LEVELS + 1) as f64)
        .filter(|l| l.is_finite())
        .map(
            |level| json!({"level": level, "lines": polylines(&field.contours_on_grid(level, FIELD_NODES).components)}),
        )
        .collect();
    let goal = scenario.contour_goal().map(|(value, buffer)| {
        json!({"value": value, "buffer": buffer, "lines": polylines(&field.contours(value).components)})
    });
    let extrema = |sign: f64| Value::Array(field.local_extrema(sign).iter().map(|e| point(e.at)).collect());
    let obstacles: Vec<Value> = scenario
        .world
        .obstacles
        .iter()
        .map(|o| match o {
            Obstacle::Circle { center, radius_m } => {
                json!({"kind": "circle", "center": point(*center), "radius_m": radius_m})
            }
            Obstacle::Polygon { points, .. } => {
                json!({"kind": "polygon", "points": points.iter().map(|p| point(*p)).collect::<Vec<_>>()})
            }
        })
        .collect();
    let d = field.domain();
    json!({
        "type": "overlay",
        "domain": [d.xmin, d.xmax, d.ymin, d.ymax],
        "range": [lo, hi],
        "contours": levels,
        "goal": goal,
        "crests": polylines(&field.crests(1.0)),
        "troughs": polylines(&field.crests(-1.0)),
        "fronts": polylines(&field.fronts()),
        "saddles": field.saddles().iter().map(|p| point(*p)).collect::<Vec<_>>(),
        "maxima": extrema(1.0),
        "minima": extrema(-1.0),
        "global_max": point(field.global_max().at),
        "global_min": point(field.global_min().at),
        "obstacles": obstacles,
        "changes_in_time": field.changes_in_time(),
        "record_every_s": scenario.field_record_every_s,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_holds_its_head_and_its_robots_where_the_page_reads_them() {
        let positions = [[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]];
        let swarm = Swarm {
            k: Some(7),
            time_s: 0.07,
            positions: &positions,
            headings: &[0.1, 0.2, 0.3],
            readings: &[1.0, 2.0, 3.0],
            working: &[true, false, true],
            phase: None,
        };
        let m = Measures { mean_reading: 2.0, goal_value: f64::NAN, spread: 1.0, distance: 3.0 };
        let b = frame(&swarm, &m, DONE, 0);
        assert_eq!(b.len(), 64 + 13 * 3);
        let f64_at = |o: usize| f64::from_le_bytes(b[o..o + 8].try_into().unwrap());
        let f32_at = |o: usize| f32::from_le_bytes(b[o..o + 4].try_into().unwrap());
        assert_eq!((b[0], b[1], u32::from_le_bytes(b[4..8].try_into().unwrap())), (1, DONE, 3));
        assert_eq!((f64_at(8), f64_at(16), i32::from_le_bytes(b[24..28].try_into().unwrap())), (7.0, 0.07, -1));
        assert_eq!((f64_at(32), f64_at(48), f64_at(56)), (2.0, 1.0, 3.0));
        assert!(f64_at(40).is_nan());
        assert_eq!((f32_at(64), f32_at(64 + 12), f32_at(64 + 24 + 8)), (1.0, 2.0, 0.3));
        assert_eq!(&b[64 + 36..], &[1, 0, 1]);
    }
}
