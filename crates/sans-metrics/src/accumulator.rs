use std::sync::Arc;

use rayon::prelude::*;
use sans_behavior::Goal;
use sans_engine::{Observer, PARALLEL_MIN_ROBOTS, Sample, Scenario, pair_key};
use sans_field::{Contours, Polyline};

use crate::Metrics;

/// Above this many robots, a sample with no pair in communication range does not
/// fall back to an all-pairs search for the minimum distance.
const ALL_PAIRS_MAX_ROBOTS: usize = 2048;

/// The extremum a run seeks.
struct ExtremumGoal {
    /// `+1` for a maximum, `-1` for a minimum.
    sign: f64,
    value: f64,
    at: [f64; 2],
}

/// The contour a run seeks, with per-robot running state.
struct ContourGoal {
    value: f64,
    buffer: f64,
    lines: Arc<Contours>,
    component: Option<usize>,
    first_entry_s: Vec<Option<f64>>,
    samples_since_entry: Vec<u64>,
    samples_in_buffer: Vec<u64>,
    last_arc: Vec<Option<f64>>,
    progress: Vec<f64>,
}

/// Accumulates [`Metrics`] from the samples of one run.
pub struct Accumulator {
    field: Arc<sans_field::Field>,
    extremum: Option<ExtremumGoal>,
    contour: Option<ContourGoal>,
    goto: Option<[f64; 2]>,
    success_radius_m: f64,
    steady_fraction: f64,
    comm_range_m: f64,
    collision_distance_m: f64,
    m0: f64,
    rise_time_s: Option<f64>,
    tail_sum: f64,
    tail_count: u64,
    alignment_sum: f64,
    alignment_count: u64,
    min_distance_m: Option<f64>,
    /// Pairs ever closer than `2 r`, as `i << 32 | j` with `i < j`, sorted.
    collided: Vec<u64>,
    /// This sample's colliding pairs from the all-pairs pass (ascending), merged into
    /// `collided`.
    colliding_now: Vec<u64>,
    /// The merge's output buffer, swapped with `collided`.
    merged: Vec<u64>,
    last_positions: Vec<[f64; 2]>,
    path_m: Vec<f64>,
    final_centroid: [f64; 2],
    connected_at_end: bool,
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
        for goal in scenario.goals() {
            match goal {
                Goal::Maximum | Goal::Minimum if extremum.is_none() => {
                    let (sign, e) =
                        if goal == Goal::Maximum { (1.0, field.global_max()) } else { (-1.0, field.global_min()) };
                    extremum = Some(ExtremumGoal { sign, value: e.value, at: e.at });
                }
                Goal::Contour { value, buffer } if contour.is_none() => {
                    let n = scenario.swarm.count;
                    contour = Some(ContourGoal {
                        value,
                        buffer,
                        lines: field.contours(value),
                        component: None,
                        first_entry_s: vec![None; n],
                        samples_since_entry: vec![0; n],
                        samples_in_buffer: vec![0; n],
                        last_arc: vec![None; n],
                        progress: vec![0.0; n],
                    });
                }
                Goal::Point(p) if goto.is_none() => goto = Some(p),
                _ => {}
            }
        }
        Self {
            field,
            extremum,
            contour,
            goto,
            success_radius_m: scenario.metrics.success_radius_m,
            steady_fraction: scenario.metrics.steady_state_fraction,
            comm_range_m: scenario.swarm.comm_range_m,
            collision_distance_m: 2.0 * scenario.swarm.robot_radius_m,
            m0: 0.0,
            rise_time_s: None,
            tail_sum: 0.0,
            tail_count: 0,
            alignment_sum: 0.0,
            alignment_count: 0,
            min_distance_m: None,
            collided: Vec::new(),
            colliding_now: Vec::new(),
            merged: Vec::new(),
            last_positions: Vec::new(),
            path_m: vec![0.0; scenario.swarm.count],
            final_centroid: [0.0, 0.0],
            connected_at_end: false,
        }
    }

    /// The metrics of the samples seen so far (the whole run, once it is over).
    #[must_use]
    pub fn finish(&self) -> Metrics {
        let mut m = Metrics {
            rise_time_s: self.rise_time_s,
            min_pairwise_distance_m: self.min_distance_m,
            collisions: self.collided.len() as u64,
            connected_at_end: self.connected_at_end,
            path_length_m: mean(&self.path_m).unwrap_or(0.0),
            ..Metrics::default()
        };
        let mut success: Option<bool> = None;
        let near = |p: [f64; 2]| dist(self.final_centroid, p) <= self.success_radius_m;
        if let Some(e) = &self.extremum {
            if self.tail_count > 0 {
                m.steady_state_error = Some((e.value - self.tail_sum / self.tail_count as f64).abs());
            }
            if self.alignment_count > 0 {
                m.gradient_alignment_error_rad = Some(self.alignment_sum / self.alignment_count as f64);
            }
            success = Some(near(e.at));
        }
        if let Some(c) = &self.contour {
            let entered: Vec<usize> = (0..c.first_entry_s.len()).filter(|&i| c.first_entry_s[i].is_some()).collect();
            let all_entered = entered.len() == c.first_entry_s.len();
            if all_entered {
                m.time_to_contour_s = c.first_entry_s.iter().flatten().copied().reduce(f64::max);
            }
            if !entered.is_empty() {
                let shares: Vec<f64> = entered
                    .iter()
                    .map(|&i| 100.0 * c.samples_in_buffer[i] as f64 / c.samples_since_entry[i] as f64)
                    .collect();
                m.percent_time_in_buffer = mean(&shares);
                if let Some(comp) = c.component {
                    let len = c.lines.components[comp].length;
                    let laps: Vec<f64> = entered.iter().map(|&i| c.progress[i].abs() / len).collect();
                    m.distance_along_contour = mean(&laps);
                }
            }
            let ok = all_entered && m.percent_time_in_buffer.is_some_and(|p| p >= 50.0);
            success = Some(success.unwrap_or(true) && ok);
        }
        if success.is_none() {
            success = self.goto.map(near);
        }
        m.success = success;
        m
    }

    fn observe_extremum(&mut self, s: &Sample<'_>, m: f64) {
        let Some(e) = &self.extremum else { return };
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
            self.tail_sum += m;
            self.tail_count += 1;
        }
        let (sign, field) = (e.sign, &self.field);
        // The angle between robot i's bearing and the gradient, when it has one.
        let angle = |i: usize| -> Option<f64> {
            if !s.alive[i] {
                return None;
            }
            let g = s.gradients.map_or_else(|| field.gradient(s.positions[i]), |g| g[i]);
            let gn = (g[0] * g[0] + g[1] * g[1]).sqrt();
            (gn > 1e-12).then(|| {
                let (sin, cos) = s.bearings[i].sin_cos();
                let dot = sign * (cos * g[0] + sin * g[1]) / gn;
                dot.clamp(-1.0, 1.0).acos()
            })
        };
        let n = s.positions.len();
        if n < PARALLEL_MIN_ROBOTS {
            for a in (0..n).filter_map(angle) {
                self.alignment_sum += a;
                self.alignment_count += 1;
            }
        } else {
            // Fixed chunks, summed in chunk order: the same sum on any number of threads.
            let parts: Vec<(f64, u64)> = chunk_starts(n)
                .into_par_iter()
                .map(|c| (c..(c + CHUNK).min(n)).filter_map(angle).fold((0.0, 0), |(sum, k), a| (sum + a, k + 1)))
                .collect();
            for (sum, k) in parts {
                self.alignment_sum += sum;
                self.alignment_count += k;
            }
        }
    }

    fn observe_contour(&mut self, s: &Sample<'_>) {
        let Some(c) = &mut self.contour else { return };
        let n = s.positions.len();
        let mut any_in = false;
        for i in 0..n {
            let inside = s.alive[i] && (s.values[i] - c.value).abs() <= c.buffer;
            if inside && c.first_entry_s[i].is_none() {
                c.first_entry_s[i] = Some(s.time_s);
            }
            any_in |= inside;
            if c.first_entry_s[i].is_some() {
                c.samples_since_entry[i] += 1;
                c.samples_in_buffer[i] += u64::from(inside);
            }
        }
        if c.component.is_none() && any_in {
            c.component = c.lines.nearest(centroid(s));
        }
        let Some(comp) = c.component else { return };
        let line: &Polyline = &c.lines.components[comp];
        for i in 0..n {
            if c.first_entry_s[i].is_none() {
                continue;
            }
            let (_, arc) = line.project(s.positions[i]);
            if let Some(prev) = c.last_arc[i] {
                let mut delta = arc - prev;
                if line.closed {
                    if delta > 0.5 * line.length {
                        delta -= line.length;
                    } else if delta < -0.5 * line.length {
                        delta += line.length;
                    }
                }
                c.progress[i] += delta;
            }
            c.last_arc[i] = Some(arc);
        }
    }

    fn observe_pairs(&mut self, s: &Sample<'_>) {
        let n = s.positions.len();
        // Pairs within the communication range come with the sample (the search found
        // them): the least distance, and collisions when 2 r is inside that range.
        let collisions_from_lists = self.collision_distance_m < self.comm_range_m;
        let mut least = s.closest_pair_m;
        if collisions_from_lists {
            Self::merge_collisions(&mut self.collided, &mut self.merged, s.touching_pairs.iter());
        }
        // Farther pairs only matter when no pair is in range, or when collisions reach
        // beyond it: then every pair, for swarms small enough.
        if (least.is_none() || !collisions_from_lists) && n <= ALL_PAIRS_MAX_ROBOTS {
            for i in 0..n {
                for j in i + 1..n {
                    if s.alive[i] && s.alive[j] {
                        let d = dist(s.positions[i], s.positions[j]);
                        least = Some(least.map_or(d, |l: f64| l.min(d)));
                        if d < self.collision_distance_m {
                            self.colliding_now.push(pair_key(i, j));
                        }
                    }
                }
            }
        }
        if let Some(l) = least {
            self.min_distance_m = Some(self.min_distance_m.map_or(l, |m| m.min(l)));
        }
        Self::merge_collisions(&mut self.collided, &mut self.merged, self.colliding_now.drain(..));
    }

    /// Adds a sample's colliding pairs (`now`, ascending) to the distinct pairs seen
    /// (`collided`, ascending): one streaming merge into `merged`, then swapped.
    fn merge_collisions(collided: &mut Vec<u64>, merged: &mut Vec<u64>, now: impl Iterator<Item = u64>) {
        let mut b = now.peekable();
        if b.peek().is_none() {
            return;
        }
        merged.clear();
        let mut a = collided.iter().copied().peekable();
        loop {
            let next = match (a.peek(), b.peek()) {
                (Some(&x), Some(&y)) if x < y => a.next(),
                (Some(&x), Some(&y)) if y < x => b.next(),
                (Some(_), Some(_)) => {
                    b.next();
                    a.next()
                }
                (Some(_), None) => a.next(),
                (None, Some(_)) => b.next(),
                (None, None) => break,
            };
            merged.extend(next);
        }
        debug_assert!(merged.is_sorted());
        std::mem::swap(collided, merged);
    }

    fn observe_motion(&mut self, s: &Sample<'_>) {
        if self.last_positions.is_empty() {
            self.last_positions = s.positions.to_vec();
        } else {
            let step = |((path, last), p): ((&mut f64, &mut [f64; 2]), &[f64; 2])| {
                *path += dist(*last, *p);
                *last = *p;
            };
            if s.positions.len() < PARALLEL_MIN_ROBOTS {
                self.path_m.iter_mut().zip(self.last_positions.iter_mut()).zip(s.positions).for_each(step);
            } else {
                self.path_m.par_iter_mut().zip(self.last_positions.par_iter_mut()).zip(s.positions).for_each(step);
            }
        }
        if s.k == s.last {
            self.final_centroid = centroid(s);
            self.connected_at_end = connected(s);
        }
    }
}

impl Observer for Accumulator {
    fn wants_gradients(&self) -> bool {
        self.extremum.is_some()
    }

    fn observe(&mut self, s: &Sample<'_>) {
        let (sum, count) =
            s.values.iter().zip(s.alive).filter(|(_, a)| **a).fold((0.0, 0usize), |(sum, n), (v, _)| (sum + v, n + 1));
        let m = if count > 0 { sum / count as f64 } else { f64::NAN };
        self.observe_extremum(s, m);
        self.observe_contour(s);
        self.observe_pairs(s);
        self.observe_motion(s);
    }
}

/// Robots per chunk of the metrics' parallel passes (fixed, so sums do not depend on
/// the thread count).
const CHUNK: usize = 4096;

/// The first robot of each chunk.
fn chunk_starts(n: usize) -> Vec<usize> {
    (0..n).step_by(CHUNK).collect()
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    let dx = b[0] - a[0];
    let dy = b[1] - a[1];
    (dx * dx + dy * dy).sqrt()
}

fn mean(xs: &[f64]) -> Option<f64> {
    (!xs.is_empty()).then(|| xs.iter().sum::<f64>() / xs.len() as f64)
}

fn centroid(s: &Sample<'_>) -> [f64; 2] {
    let mut c = [0.0, 0.0];
    let mut n = 0.0;
    for (p, a) in s.positions.iter().zip(s.alive) {
        if *a {
            c[0] += p[0];
            c[1] += p[1];
            n += 1.0;
        }
    }
    if n > 0.0 { [c[0] / n, c[1] / n] } else { c }
}

/// Union-find's root, halving the path on the way.
fn root(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

/// Whether the alive robots form one connected communication graph.
fn connected(s: &Sample<'_>) -> bool {
    let n = s.positions.len();
    let mut parent: Vec<usize> = (0..n).collect();
    for i in 0..n {
        for &j in s.view.neighbor_indices(i) {
            let (a, b) = (root(&mut parent, i), root(&mut parent, j as usize));
            if a != b {
                parent[a.max(b)] = a.min(b);
            }
        }
    }
    let mut roots = (0..n).filter(|&i| s.alive[i]).map(|i| root(&mut parent, i));
    let first = roots.next();
    roots.all(|r| Some(r) == first)
}
