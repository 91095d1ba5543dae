use std::sync::Arc;

use sans_behavior::Space;
use sans_behavior::msun::atan2_lanes;
use sans_behavior::{Feature, Goal};
use sans_engine::exec::{Exec, zip};
use sans_engine::{Observer, OutputError, Sample, Scenario, permute, permute_in_place};
use sans_field::{Contours, Polyline, nearest_projection};

use crate::Metrics;

/// Above this many robots, a sample with no pair in communication range does not
/// fall back to an all-pairs search for the minimum distance.
const ALL_PAIRS_MAX_ROBOTS: usize = 2048;

/// The extremum a run seeks: in a field that changes in time, as it is at the last
/// sample seen (tracked from sample to sample).
struct ExtremumGoal {
    /// `+1` for a maximum, `-1` for a minimum.
    sign: f64,
    value: f64,
    at: [f64; 2],
    /// Whether it moves (the field changes in time).
    moving: bool,
}

/// What the contour and the feature metrics keep of each robot (by robot number) about
/// a band it enters (a contour's buffer, a feature's): when it first entered, its
/// working samples since and those inside, whether it failed before entering (then it
/// is left out, model.md), and its net progress along a line.
struct Entries {
    first_s: Vec<Option<f64>>,
    since: Vec<u64>,
    inside: Vec<u64>,
    left_out: Vec<bool>,
    last_arc: Vec<Option<f64>>,
    /// Where each robot was at its last sample on the line (a line that moves measures
    /// both positions on itself as it is now).
    last_at: Vec<Option<[f64; 2]>>,
    progress: Vec<f64>,
}

impl Entries {
    fn new(n: usize) -> Self {
        Entries {
            first_s: vec![None; n],
            since: vec![0; n],
            inside: vec![0; n],
            left_out: vec![false; n],
            last_arc: vec![None; n],
            last_at: vec![None; n],
            progress: vec![0.0; n],
        }
    }

    /// Robot `r` at a sample at `time_s`, working or not, inside the band or not (a
    /// robot that is not working is never inside). A robot that failed after entering
    /// counts over the samples it worked in.
    fn observe(&mut self, r: usize, time_s: f64, working: bool, inside: bool) {
        if !working && self.first_s[r].is_none() {
            self.left_out[r] = true;
        }
        if inside && self.first_s[r].is_none() {
            self.first_s[r] = Some(time_s);
        }
        if self.first_s[r].is_some() && working {
            self.since[r] += 1;
            self.inside[r] += u64::from(inside);
        }
    }

    /// Robot `r` at arc length `arc` along `line`: its progress since the last.
    fn advance(&mut self, r: usize, arc: f64, line: &Polyline) {
        if let Some(prev) = self.last_arc[r] {
            self.progress[r] += unwrapped(arc - prev, line);
        }
        self.last_arc[r] = Some(arc);
    }

    /// Robot `r` at `p` by a line that moves, as it is at this sample: its progress
    /// since the last sample is the arc between the two positions' projections on the
    /// line as it is now (on a line that does not move, what [`Entries::advance`] gives).
    fn advance_on_moving(&mut self, r: usize, p: [f64; 2], arc: f64, line: &Polyline) {
        if let Some(prev) = self.last_at[r] {
            self.progress[r] += unwrapped(arc - line.project(prev).1, line);
        }
        self.last_at[r] = Some(p);
    }

    /// The robots that entered.
    fn entered(&self) -> Vec<usize> {
        (0..self.first_s.len()).filter(|&r| self.first_s[r].is_some()).collect()
    }

    /// The time by which every robot not left out had entered, if they all did.
    fn all_entered_s(&self, entered: &[usize]) -> Option<f64> {
        let counted = self.left_out.iter().filter(|l| !**l).count();
        if entered.len() == counted && counted > 0 {
            self.first_s.iter().flatten().copied().reduce(f64::max)
        } else {
            None
        }
    }

    /// The mean over `entered` of `f(robot)`.
    fn mean_over(entered: &[usize], f: impl Fn(usize) -> f64) -> Option<f64> {
        mean(&entered.iter().map(|&r| f(r)).collect::<Vec<_>>())
    }

    /// The mean share of samples inside since entering, percent.
    fn percent_inside(&self, entered: &[usize]) -> Option<f64> {
        Self::mean_over(entered, |r| 100.0 * self.inside[r] as f64 / self.since[r] as f64)
    }
}

/// The contour a run seeks.
struct ContourGoal {
    value: f64,
    buffer: f64,
    lines: Arc<Contours>,
    component: Option<usize>,
    entries: Entries,
    /// Whether the contour moves (the field changes in time): then it is traced again
    /// at each sample, and its component is the one nearest the centroid then.
    moving: bool,
}

/// What a feature is, for the metrics: lines (ridge, trench, front) or points (saddles).
enum Geometry {
    Lines(Arc<Vec<Polyline>>),
    Points(Arc<Vec<[f64; 2]>>),
}

/// The feature a run seeks (docs/primitives.md). A line (ridge, trench, front) is
/// measured robot by robot, as the contour is; a saddle point at the working robots'
/// centroid (a swarm cannot all stand on one point), as one "robot" 0.
struct FeatureGoal {
    buffer: f64,
    geometry: Geometry,
    /// Per robot (by number; one entry for the centroid of a saddle run).
    entries: Entries,
    /// Each robot's summed distance to the feature since it arrived.
    distance_sum: Vec<f64>,
    /// The line each robot reached first (in a field that changes in time, the line
    /// nearest it at the last sample: lines are found again at each).
    line: Vec<Option<usize>>,
    feature: Feature,
    /// Whether the feature moves (the field changes in time).
    moving: bool,
}

impl FeatureGoal {
    fn new(field: &sans_field::Field, feature: Feature, buffer: f64, robots: usize) -> Self {
        let moving = field.changes_in_time();
        let geometry = if moving { Self::geometry(&field.at(0.0), feature) } else { Self::geometry(field, feature) };
        let n = if matches!(geometry, Geometry::Points(_)) { 1 } else { robots };
        FeatureGoal {
            buffer,
            geometry,
            entries: Entries::new(n),
            distance_sum: vec![0.0; n],
            line: vec![None; n],
            feature,
            moving,
        }
    }

    /// The feature's lines or points in `field`.
    fn geometry(field: &sans_field::Field, feature: Feature) -> Geometry {
        match feature {
            Feature::Ridge => Geometry::Lines(field.crests(1.0)),
            Feature::Trench => Geometry::Lines(field.crests(-1.0)),
            Feature::Front => Geometry::Lines(field.fronts()),
            Feature::Saddle => Geometry::Points(field.saddles()),
        }
    }

    /// The distance from `p` to the feature, and the nearest line with `p`'s arc length
    /// along it.
    fn distance(&self, p: [f64; 2]) -> (f64, Option<(usize, f64)>) {
        match &self.geometry {
            Geometry::Lines(lines) => {
                nearest_projection(lines, p).map_or((f64::INFINITY, None), |(k, (d, arc))| (d, Some((k, arc))))
            }
            Geometry::Points(points) => (points.iter().map(|q| dist(p, *q)).fold(f64::INFINITY, f64::min), None),
        }
    }

    fn observe(&mut self, s: &Sample<'_>, now: Option<&Now>) {
        // A feature that moves: as it is at this sample.
        if let Some(now) = now.filter(|_| self.moving) {
            self.geometry = match self.feature {
                Feature::Ridge => Geometry::Lines(now.moment.crests(&now.field, 1.0)),
                Feature::Trench => Geometry::Lines(now.moment.crests(&now.field, -1.0)),
                Feature::Front => Geometry::Lines(now.moment.fronts(&now.field)),
                Feature::Saddle => Geometry::Points(now.moment.saddles(&now.field)),
            };
        }
        if matches!(self.geometry, Geometry::Points(_)) {
            if s.alive.iter().any(|a| *a) {
                self.observe_one(0, s.time_s, centroid(s));
            }
            return;
        }
        for i in 0..s.positions.len() {
            let r = s.robot(i);
            if s.alive[i] {
                self.observe_one(r, s.time_s, s.positions[i]);
            } else {
                self.entries.observe(r, s.time_s, false, false);
            }
        }
    }

    /// Working robot `r` (or the centroid) at `p`.
    fn observe_one(&mut self, r: usize, time_s: f64, p: [f64; 2]) {
        // Before it enters, a robot's distance only tells whether it is inside: one that no
        // line's segments can be within the band of is not (the lines' boxes tell).
        if let Geometry::Lines(lines) = &self.geometry
            && self.entries.first_s[r].is_none()
            && !lines.iter().any(|l| l.may_be_within(p, self.buffer))
        {
            self.entries.observe(r, time_s, true, false);
            return;
        }
        let (d, nearest) = self.distance(p);
        let had_arrived = self.entries.first_s[r].is_some();
        self.entries.observe(r, time_s, true, d <= self.buffer);
        if self.entries.first_s[r].is_none() {
            return;
        }
        if !had_arrived || self.moving {
            self.line[r] = nearest.map(|(k, _)| k);
        }
        self.distance_sum[r] += d;
        if self.moving {
            if let (Some((k, arc)), Geometry::Lines(lines)) = (nearest, &self.geometry) {
                self.entries.advance_on_moving(r, p, arc, &lines[k]);
            }
            return;
        }
        if let (Some(k), Geometry::Lines(lines)) = (self.line[r], &self.geometry) {
            // The nearest line's projection is already at hand when it is the robot's.
            let arc = match nearest {
                Some((j, arc)) if j == k => arc,
                _ => lines[k].project(p).1,
            };
            self.entries.advance(r, arc, &lines[k]);
        }
    }

    fn finish(&self, m: &mut Metrics) {
        let e = &self.entries;
        let arrived = e.entered();
        m.time_to_feature_s = e.all_entered_s(&arrived);
        if arrived.is_empty() {
            return;
        }
        m.mean_distance_to_feature_m = Entries::mean_over(&arrived, |r| self.distance_sum[r] / e.since[r] as f64);
        m.percent_time_on_feature = e.percent_inside(&arrived);
        if matches!(self.geometry, Geometry::Lines(_)) {
            m.distance_along_feature = Entries::mean_over(&arrived, |r| e.progress[r].abs());
        }
    }
}

/// An arc-length change along `line`, across the seam of a closed line the short way.
fn unwrapped(delta: f64, line: &Polyline) -> f64 {
    if !line.closed {
        delta
    } else if delta > 0.5 * line.length {
        delta - line.length
    } else if delta < -0.5 * line.length {
        delta + line.length
    } else {
        delta
    }
}

/// Accumulates [`Metrics`] from the samples of one run.
pub struct Accumulator {
    field: Arc<sans_field::Field>,
    extremum: Option<ExtremumGoal>,
    contour: Option<ContourGoal>,
    goto: Option<[f64; 2]>,
    feature: Option<FeatureGoal>,
    success_radius_m: f64,
    steady_fraction: f64,
    comm_range_m: f64,
    collision_distance_m: f64,
    m0: f64,
    rise_time_s: Option<f64>,
    tail_sum: f64,
    tail_count: u64,
    /// Whether a tail sample had no robot working (the steady-state error is null).
    tail_undefined: bool,
    alignment_sum: f64,
    alignment_count: u64,
    min_distance_m: Option<f64>,
    /// Contact onsets so far (model.md's collisions).
    collisions: u64,
    /// Each slot's robot's path so far, moved along when the slots change.
    path_m: Vec<f64>,
    /// Where `path_m` is moved to, up to [`GATHER_MAX_ROBOTS`] robots (then swapped).
    path_scratch: Vec<f64>,
    /// The alignment sum's chunks' first robots, and each chunk's sum and count, kept
    /// allocated from sample to sample.
    chunk_starts: Vec<usize>,
    chunk_parts: Vec<(f64, u64)>,
    space: Space,
    final_centroid: [f64; 2],
    connected_at_end: Option<bool>,
    /// Robots not working at the last sample seen.
    failed: u64,
    /// Robots working at the last sample seen, by slot then (at the end) robot.
    working_at_end: Vec<bool>,
    obstacle_contacts: u64,
    time_to_target_s: Option<f64>,
    /// The centroid's distances to the extremum since the first arrival, and how many.
    target_sum: f64,
    target_count: u64,
    /// In a field that changes in time, the sum over the tail of the extremum's value
    /// then less the mean reading then.
    tail_gap_sum: f64,
}

impl Accumulator {
    /// An accumulator for `scenario`: what it measures follows from the behaviours
    /// listed (the first `find_max` or `find_min`, the first contour, the first goto).
    #[must_use]
    pub fn new(scenario: &Scenario) -> Self {
        let field = Arc::clone(&scenario.field);
        let mut extremum = None;
        let mut contour = None;
        let mut goto = None;
        let mut feature = None;
        for goal in scenario.goals() {
            match goal {
                Goal::Maximum | Goal::Minimum if extremum.is_none() => {
                    // A field that changes in time: its extremum as it is at t = 0, then
                    // tracked sample by sample.
                    let moving = field.changes_in_time();
                    let start = moving.then(|| field.at(0.0));
                    let f = start.as_ref().unwrap_or(&field);
                    let (sign, e) = if goal == Goal::Maximum { (1.0, f.global_max()) } else { (-1.0, f.global_min()) };
                    extremum = Some(ExtremumGoal { sign, value: e.value, at: e.at, moving });
                }
                Goal::Contour { value, buffer } if contour.is_none() => {
                    let moving = field.changes_in_time();
                    contour = Some(ContourGoal {
                        value,
                        buffer,
                        lines: if moving { field.at(0.0).contours(value) } else { field.contours(value) },
                        component: None,
                        entries: Entries::new(scenario.swarm.count),
                        moving,
                    });
                }
                Goal::Point(p) if goto.is_none() => goto = Some(p),
                Goal::Feature { feature: f, buffer } if feature.is_none() => {
                    feature = Some(FeatureGoal::new(&field, f, buffer, scenario.swarm.count));
                }
                _ => {}
            }
        }
        Self {
            field,
            extremum,
            contour,
            goto,
            feature,
            success_radius_m: scenario.metrics.success_radius_m,
            steady_fraction: scenario.metrics.steady_state_fraction,
            comm_range_m: scenario.swarm.comm_range_m,
            collision_distance_m: 2.0 * scenario.swarm.robot_radius_m,
            m0: 0.0,
            rise_time_s: None,
            tail_sum: 0.0,
            tail_count: 0,
            tail_undefined: false,
            alignment_sum: 0.0,
            alignment_count: 0,
            min_distance_m: None,
            collisions: 0,
            path_m: vec![0.0; scenario.swarm.count],
            path_scratch: Vec::new(),
            chunk_starts: Vec::new(),
            chunk_parts: Vec::new(),
            space: scenario.space,
            final_centroid: [0.0, 0.0],
            connected_at_end: None,
            failed: 0,
            working_at_end: Vec::new(),
            obstacle_contacts: 0,
            time_to_target_s: None,
            target_sum: 0.0,
            target_count: 0,
            tail_gap_sum: 0.0,
        }
    }

    /// The metrics of the samples seen so far (the whole run, once it is over).
    #[must_use]
    pub fn finish(&self) -> Metrics {
        let mut m = Metrics {
            rise_time_s: self.rise_time_s,
            min_pairwise_distance_m: self.min_distance_m,
            collisions: self.collisions,
            connected_at_end: self.connected_at_end,
            path_length_m: self.path_length(),
            failed: self.failed,
            obstacle_contacts: self.obstacle_contacts,
            ..Metrics::default()
        };
        let mut success: Option<bool> = None;
        // A centroid means nothing on a torus (model.md, "A wrapped world").
        let torus = self.space.is_torus();
        // Where no robot works at the end there is no final centroid (model.md: "where
        // no robot works, m(t) and the metrics built on it are null").
        let anyone = self.working_at_end.iter().any(|w| *w);
        let near = |p: [f64; 2]| anyone.then(|| dist(self.final_centroid, p) <= self.success_radius_m);
        if let Some(e) = &self.extremum {
            if self.tail_count > 0 && !self.tail_undefined {
                m.steady_state_error = Some(if e.moving {
                    // Against the extremum as it was at each tail sample.
                    (self.tail_gap_sum / self.tail_count as f64).abs()
                } else {
                    (e.value - self.tail_sum / self.tail_count as f64).abs()
                });
            }
            if !torus {
                m.time_to_target_s = self.time_to_target_s;
                m.tracking_error_m = (self.target_count > 0).then(|| self.target_sum / self.target_count as f64);
            }
            if self.alignment_count > 0 {
                m.gradient_alignment_error_rad = Some(self.alignment_sum / self.alignment_count as f64);
            }
            success = if torus { None } else { near(e.at) };
        }
        if let Some(c) = &self.contour {
            let e = &c.entries;
            let entered = e.entered();
            m.time_to_contour_s = e.all_entered_s(&entered);
            if !entered.is_empty() {
                m.percent_time_in_buffer = e.percent_inside(&entered);
                if let Some(comp) = c.component.filter(|_| !torus) {
                    let len = c.lines.components[comp].length;
                    m.distance_along_contour = Entries::mean_over(&entered, |r| e.progress[r].abs() / len);
                }
            }
            let ok = m.time_to_contour_s.is_some() && m.percent_time_in_buffer.is_some_and(|p| p >= 50.0);
            // An extremum's part undefined (a torus, or no robot working at the end)
            // leaves the whole undefined.
            let undefined = (torus || !anyone) && self.extremum.is_some();
            success = if undefined { None } else { Some(success.unwrap_or(true) && ok) };
        }
        if let Some(f) = self.feature.as_ref().filter(|_| !torus) {
            f.finish(&mut m);
            // Every robot counted arrived, and was on the feature at least half the time since.
            let ok = m.time_to_feature_s.is_some() && m.percent_time_on_feature.is_some_and(|p| p >= 50.0);
            let undefined = !anyone && self.extremum.is_some();
            success = if undefined { None } else { Some(success.unwrap_or(true) && ok) };
        }
        if success.is_none() && !torus {
            success = self.goto.and_then(near);
        }
        m.success = success;
        m
    }

    /// `centroid` is the working robots' centroid, on a plane with a robot working.
    fn observe_extremum(&mut self, s: &Sample<'_>, m: f64, centroid: Option<[f64; 2]>, now: Option<&Now>) {
        let Some(e) = self.extremum.as_mut() else { return };
        // A field that changes in time, as it is at the sample's time: where its
        // extremum has gone, and (below) its gradient.
        let now = now.filter(|_| e.moving).map(|n| &n.field);
        if let Some(now) = now.filter(|_| s.k > 0) {
            let found = sans_field::track_extremum(now, e.sign, e.at);
            (e.value, e.at) = (found.value, found.at);
        }
        // The centroid's arrival at the extremum, and its distance to it since.
        if let Some(c) = centroid {
            let d = dist(c, e.at);
            if self.time_to_target_s.is_none() && d <= self.success_radius_m {
                self.time_to_target_s = Some(s.time_s);
            }
            if self.time_to_target_s.is_some() {
                self.target_sum += d;
                self.target_count += 1;
            }
        }
        let e = &*e;
        if s.k == 0 {
            self.m0 = m;
        }
        let threshold = self.m0 + 0.9 * (e.value - self.m0);
        let risen = if e.sign > 0.0 { m >= threshold } else { m <= threshold };
        if self.rise_time_s.is_none() && risen {
            self.rise_time_s = Some(s.time_s);
        }
        let samples = s.last + 1;
        let tail = ((self.steady_fraction * samples as f64).ceil() as usize).clamp(1, samples);
        if s.k + tail >= samples {
            // Where no robot works, m(t) is null, and so is the error built on it.
            if m.is_nan() {
                self.tail_undefined = true;
            } else {
                self.tail_sum += m;
                self.tail_gap_sum += e.value - m;
                self.tail_count += 1;
            }
        }
        let (sign, field) = (e.sign, now.unwrap_or(&self.field));
        // The angle between robot i's bearing `b` (a unit vector) and the gradient `g`,
        // when it has one: `atan2(|b x g|, b . g)` (model.md's rounding freedom: one
        // `atan2` instead of a sine, a cosine and an arc cosine).
        // Its arguments, `atan2`'s `(y, x)`.
        let angle = |i: usize| -> Option<(f64, f64)> {
            if !s.alive[i] {
                return None;
            }
            let g = s.gradients.map_or_else(|| field.gradient(s.positions[i]), |g| g[i]);
            let gn = (g[0] * g[0] + g[1] * g[1]).sqrt();
            (gn > 1e-12).then(|| {
                let b = s.directions[i];
                ((b[0] * g[1] - b[1] * g[0]).abs(), sign * (b[0] * g[0] + b[1] * g[1]))
            })
        };
        let n = s.positions.len();
        // Fixed chunks, summed in chunk order: the same sum on any number of threads.
        // Within a chunk the angles are added in robot order, found four at a time.
        self.chunk_starts.clear();
        self.chunk_starts.extend((0..n).step_by(CHUNK));
        let chunk_sum = |_, c: &usize| {
            let (mut sum, mut k) = (0.0, 0u64);
            let (mut y, mut x, mut held) = ([0.0; 4], [0.0; 4], 0);
            for (yi, xi) in (*c..(c + CHUNK).min(n)).filter_map(angle) {
                (y[held], x[held], held) = (yi, xi, held + 1);
                if held == 4 {
                    sum = atan2_lanes(y, x).iter().fold(sum, |sum, a| sum + a);
                    (k, held) = (k + 4, 0);
                }
            }
            // The last one to three one at a time (the same bits).
            let rest = (0..held).map(|l| libm::atan2(y[l], x[l]));
            (rest.fold(sum, |sum, a| sum + a), k + held as u64)
        };
        Exec::for_robots(n).map_collect(&self.chunk_starts[..], chunk_sum, &mut self.chunk_parts);
        for &(sum, k) in &self.chunk_parts {
            self.alignment_sum += sum;
            self.alignment_count += k;
        }
    }

    fn observe_contour(&mut self, s: &Sample<'_>, now: Option<&Now>) {
        let Some(c) = &mut self.contour else { return };
        let n = s.positions.len();
        if let Some(now) = now.filter(|_| c.moving) {
            c.lines = now.moment.contours(&now.field, c.value);
        }
        let mut any_in = false;
        for i in 0..n {
            let inside = s.alive[i] && (s.values[i] - c.value).abs() <= c.buffer;
            c.entries.observe(s.robot(i), s.time_s, s.alive[i], inside);
            any_in |= inside;
        }
        if (c.component.is_none() || c.moving) && (any_in || c.component.is_some()) {
            c.component = c.lines.nearest(centroid(s));
        }
        let Some(comp) = c.component else { return };
        let line: &Polyline = &c.lines.components[comp];
        for i in 0..n {
            let r = s.robot(i);
            if c.entries.first_s[r].is_some() {
                let p = s.positions[i];
                let arc = line.project(p).1;
                if c.moving {
                    c.entries.advance_on_moving(r, p, arc, line);
                } else {
                    c.entries.advance(r, arc, line);
                }
            }
        }
    }

    fn observe_pairs(&mut self, s: &Sample<'_>) {
        let n = s.positions.len();
        // Pairs within the communication range come with the sample (the search found
        // them): the least distance, and the contact onsets when 2 r is inside that range.
        let onsets_from_lists = self.collision_distance_m < self.comm_range_m;
        let mut least = s.closest_pair_m;
        if onsets_from_lists {
            self.collisions += s.contact_onsets;
        }
        // Farther pairs only matter when no pair is in range, or when contacts reach
        // beyond it: then every pair, for swarms small enough.
        if (least.is_none() || !onsets_from_lists) && n <= ALL_PAIRS_MAX_ROBOTS {
            let space = self.space;
            let d = |p: &[[f64; 2]], i: usize, j: usize| {
                let o = space.offset(p[i], p[j]);
                (o[0] * o[0] + o[1] * o[1]).sqrt()
            };
            for i in 0..n {
                for j in i + 1..n {
                    // Physical: every robot, failed or not.
                    {
                        let now = d(s.positions, i, j);
                        least = Some(least.map_or(now, |l: f64| l.min(now)));
                        let touching = |d: f64| d < self.collision_distance_m;
                        if !onsets_from_lists && touching(now) {
                            let before = s.previous_positions.is_some_and(|p| touching(d(p, i, j)));
                            self.collisions += u64::from(!before);
                        }
                    }
                }
            }
        }
        if let Some(l) = least {
            self.min_distance_m = Some(self.min_distance_m.map_or(l, |m| m.min(l)));
        }
    }

    /// `centroid` as for [`Self::observe_extremum`].
    fn observe_motion(&mut self, s: &Sample<'_>, centroid: Option<[f64; 2]>) {
        // Nothing is accumulated before sample 0, whose slots may be any order.
        if let Some(moved_from) = s.moved_from.filter(|_| s.k > 0) {
            if self.path_m.len() <= GATHER_MAX_ROBOTS {
                permute(&mut self.path_m, moved_from, &mut self.path_scratch);
            } else {
                permute_in_place(&mut self.path_m, moved_from);
            }
        }
        if let Some(previous) = s.previous_positions {
            let space = self.space;
            let step = |((path, last), p): ((&mut f64, &[f64; 2]), &[f64; 2])| {
                let o = space.offset(*last, *p);
                *path += (o[0] * o[0] + o[1] * o[1]).sqrt();
            };
            let walk = zip(zip(&mut self.path_m[..], previous), s.positions);
            Exec::for_robots(s.positions.len()).for_each(walk, |_, step_of| step(step_of));
        }
        self.obstacle_contacts += s.obstacle_stops;
        // The latest sample's centroid and working robots: the end's once the run is
        // over, and a run stopped early (a testbed's, a player's) ends at its latest.
        // Only an extremum's and a goto's success read the centroid, on a plane, and
        // only where a robot works (on a torus each of its robots costs a `sincos`).
        if let Some(c) = centroid {
            self.final_centroid = c;
        }
        self.failed = s.alive.iter().filter(|a| !**a).count() as u64;
        // The path length is a swarm metric: over the robots working at the end, in
        // slot order as the paths are.
        self.working_at_end.clear();
        self.working_at_end.extend_from_slice(s.alive);
        // The graph from the last planned sample's lists only (a union-find a sample
        // would cost every run a pass over its lists).
        if s.k == s.last {
            self.connected_at_end = s.alive.iter().any(|a| *a).then(|| connected(s));
        }
    }

    /// The mean path over the robots working at the end (over every robot when all
    /// work); `None` where none works then.
    fn path_length(&self) -> Option<f64> {
        if self.working_at_end.iter().all(|w| *w) {
            return mean(&self.path_m);
        }
        let kept: Vec<f64> =
            self.path_m.iter().zip(&self.working_at_end).filter(|(_, w)| **w).map(|(p, _)| *p).collect();
        mean(&kept)
    }
}

impl Observer for Accumulator {
    fn wants_gradients(&self) -> bool {
        self.extremum.is_some()
    }

    fn wants_samples(&self) -> bool {
        false
    }

    /// The lists of the last sample only (`connected_at_end`).
    fn reads_neighbor_lists(&self) -> bool {
        false
    }

    fn observe(&mut self, s: &Sample<'_>) -> Result<(), OutputError> {
        let m = sans_engine::measures::mean_over(s.alive, |i| s.values[i]).unwrap_or(f64::NAN);
        // A field that changes in time, as it is at this sample (once for every goal).
        let wanted = self.extremum.is_some() || self.contour.is_some() || self.feature.is_some();
        let now = (wanted && self.field.changes_in_time())
            .then(|| Now { field: self.field.at(s.time_s), moment: self.field.moment(s.time_s) });
        // The working robots' centroid, where a metric reads it: an extremum's or a
        // goto's, on a plane (a centroid means nothing on a torus), with a robot working.
        let middle =
            (!self.space.is_torus() && (self.extremum.is_some() || self.goto.is_some()) && s.alive.iter().any(|a| *a))
                .then(|| centroid(s));
        self.observe_extremum(s, m, middle, now.as_ref());
        self.observe_contour(s, now.as_ref());
        if let Some(f) = self.feature.as_mut().filter(|_| !self.space.is_torus()) {
            f.observe(s, now.as_ref());
        }
        self.observe_pairs(s);
        self.observe_motion(s, middle);
        Ok(())
    }
}

/// A field that changes in time as it is at a sample, and that moment's shared
/// feature lines.
struct Now {
    field: sans_field::Field,
    moment: Arc<sans_field::Moment>,
}

/// Up to this many robots the paths follow the slots through a second buffer (a
/// gather: boids at 1,000 birds, 29 instructions a robot in place against 4); past
/// it they are moved in place, without the 8 bytes a robot more.
const GATHER_MAX_ROBOTS: usize = 1 << 17;

/// Robots per chunk of the metrics' parallel passes (fixed, so sums do not depend on
/// the thread count).
const CHUNK: usize = 4096;

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    let dx = b[0] - a[0];
    let dy = b[1] - a[1];
    (dx * dx + dy * dy).sqrt()
}

fn mean(xs: &[f64]) -> Option<f64> {
    (!xs.is_empty()).then(|| xs.iter().sum::<f64>() / xs.len() as f64)
}

/// The working robots' centroid ([`sans_engine::measures::centroid`]; the origin when
/// none works or it is undefined).
fn centroid(s: &Sample<'_>) -> [f64; 2] {
    sans_engine::measures::centroid(s.positions, s.alive, s.space).unwrap_or([0.0, 0.0])
}

/// Union-find's root, halving the path on the way.
fn root(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        parent[i as usize] = parent[parent[i as usize] as usize];
        i = parent[i as usize];
    }
    i
}

/// Whether the alive robots form one connected communication graph (the forest in 4
/// bytes a robot: slots are `u32`).
fn connected(s: &Sample<'_>) -> bool {
    let n = s.positions.len();
    let mut parent: Vec<u32> = (0..n as u32).collect();
    for i in 0..n as u32 {
        for &j in s.view.neighbor_indices(i as usize) {
            let (a, b) = (root(&mut parent, i), root(&mut parent, j));
            if a != b {
                parent[a.max(b) as usize] = a.min(b);
            }
        }
    }
    let mut roots = (0..n).filter(|&i| s.alive[i]).map(|i| root(&mut parent, i as u32));
    let first = roots.next();
    roots.all(|r| Some(r) == first)
}
