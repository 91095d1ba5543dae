//! Contour lines by marching squares (the `contour` crate), refined until their
//! length settles, split where they run off the domain.

use crate::field::{Domain, Field};

/// Nodes per side of the first sampling grid.
const START_NODES: usize = 129;
/// The most nodes per side the refinement goes to.
const MAX_NODES: usize = 4097;
/// Refinement stops when the total length changes by less than this fraction.
const LENGTH_TOLERANCE: f64 = 1e-3;
/// Consecutive segments a bounding box of [`Polyline::project`]'s index covers.
const RUN_SEGMENTS: usize = 8;
/// Consecutive runs a box of the index's upper level covers.
const GROUP_RUNS: usize = 8;

/// One connected piece of a contour.
#[derive(Debug, Clone)]
pub struct Polyline {
    /// The vertices; a closed line does not repeat its first vertex at the end.
    pub points: Vec<[f64; 2]>,
    /// Whether the line closes on itself (else the domain's edge cut it).
    pub closed: bool,
    /// `cumulative[k]`: arc length from the first vertex to vertex `k`.
    cumulative: Vec<f64>,
    /// Total length (closing segment included for a closed line).
    pub length: f64,
    /// Each run of [`RUN_SEGMENTS`] segments' bounding box `[xmin, xmax, ymin, ymax]`,
    /// widened by far more than a projection's rounding (`Polyline::run_boxes`).
    boxes: Vec<[f64; 4]>,
    /// The union of each [`GROUP_RUNS`] consecutive `boxes`.
    groups: Vec<[f64; 4]>,
    /// The union of `boxes`.
    extent: [f64; 4],
}

/// The contour lines of a field at one level.
#[derive(Debug, Clone)]
pub struct Contours {
    /// The level.
    pub level: f64,
    /// The connected pieces.
    pub components: Vec<Polyline>,
    /// Nodes per side of the grid the lines were traced on.
    pub nodes: usize,
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    let dx = b[0] - a[0];
    let dy = b[1] - a[1];
    (dx * dx + dy * dy).sqrt()
}

impl Polyline {
    /// A polyline through `points`, closed or open.
    #[must_use]
    pub fn new(points: Vec<[f64; 2]>, closed: bool) -> Self {
        let mut cumulative = Vec::with_capacity(points.len());
        let mut acc = 0.0;
        for (k, p) in points.iter().enumerate() {
            if k > 0 {
                acc += dist(points[k - 1], *p);
            }
            cumulative.push(acc);
        }
        if closed && points.len() > 1 {
            acc += dist(points[points.len() - 1], points[0]);
        }
        let mut line =
            Self { points, closed, cumulative, length: acc, boxes: vec![], groups: vec![], extent: [0.0; 4] };
        line.boxes = line.run_boxes();
        line.groups = line.boxes.chunks(GROUP_RUNS).map(union).collect();
        line.extent = union(&line.boxes);
        line
    }

    /// The bounding box of each run of segments, each axis widened by `1e-9 (1 + m)`, `m`
    /// the run's largest coordinate on it: a projected point is rounded by a few units in
    /// the last place of that, so it lies inside its segment's widened box.
    fn run_boxes(&self) -> Vec<[f64; 4]> {
        (0..self.segment_count().div_ceil(RUN_SEGMENTS))
            .map(|r| {
                let ends = self.segments(r * RUN_SEGMENTS..(r + 1) * RUN_SEGMENTS).flat_map(|(_, p, q)| [p, q]);
                let b = ends.fold(union(&[]), |b, p| [b[0].min(p[0]), b[1].max(p[0]), b[2].min(p[1]), b[3].max(p[1])]);
                // A projection `a + t (b - a)` is rounded by a few units in the last place
                // of the run's largest coordinate on that axis, wherever it lands.
                let wx = 1e-9 * (1.0 + b[0].abs().max(b[1].abs()));
                let wy = 1e-9 * (1.0 + b[2].abs().max(b[3].abs()));
                [b[0] - wx, b[1] + wx, b[2] - wy, b[3] + wy]
            })
            .collect()
    }

    /// Whether the line may come within `limit` of `p`: false only where every segment's
    /// projection, as [`Polyline::project`] computes it, is farther.
    #[must_use]
    pub fn may_be_within(&self, p: [f64; 2], limit: f64) -> bool {
        self.runs_within(p, limit).next().is_some()
    }

    /// The runs, in order, whose box's bound is not above `limit` (groups of runs, and
    /// the whole line, passed over by their own box).
    fn runs_within(&self, p: [f64; 2], limit: f64) -> impl Iterator<Item = usize> + '_ {
        // A NaN limit passes every run, as the plain loop tests them.
        let near = move |b: &[f64; 4]| box_within(*b, p, limit);
        let whole = near(&self.extent);
        let groups = self.groups.iter().enumerate().filter(move |(_, g)| whole && near(g));
        groups.flat_map(move |(g, _)| {
            let runs = g * GROUP_RUNS..((g + 1) * GROUP_RUNS).min(self.boxes.len());
            runs.filter(move |&r| near(&self.boxes[r]))
        })
    }

    /// The nearest point on run `r`'s segments to `p`, as `(distance, arc length)`, the
    /// first of them on a tie, or `best` where none is strictly nearer.
    fn project_run(&self, r: usize, p: [f64; 2], mut best: (f64, f64)) -> (f64, f64) {
        for (k, a, b) in self.segments(r * RUN_SEGMENTS..(r + 1) * RUN_SEGMENTS) {
            let ab = [b[0] - a[0], b[1] - a[1]];
            let len2 = ab[0] * ab[0] + ab[1] * ab[1];
            let t =
                if len2 > 0.0 { (((p[0] - a[0]) * ab[0] + (p[1] - a[1]) * ab[1]) / len2).clamp(0.0, 1.0) } else { 0.0 };
            let q = [a[0] + t * ab[0], a[1] + t * ab[1]];
            let d = dist(p, q);
            if d < best.0 {
                best = (d, self.cumulative[k] + t * len2.sqrt());
            }
        }
        best
    }

    /// How many segments the line has: one a vertex closed, one fewer open, and a lone
    /// point is one of no length (projected on, it is the point).
    fn segment_count(&self) -> usize {
        let n = self.points.len();
        if self.closed || n == 1 { n } else { n.saturating_sub(1) }
    }

    /// The segments numbered `range` (those the line has), in order, as `(k, from, to)`.
    fn segments(&self, range: std::ops::Range<usize>) -> impl Iterator<Item = (usize, [f64; 2], [f64; 2])> + '_ {
        let n = self.points.len();
        (range.start..range.end.min(self.segment_count())).map(move |k| (k, self.points[k], self.points[(k + 1) % n]))
    }

    /// The nearest point on the line to `p`: its distance and its arc length (of the
    /// first segment in the line's order, on a tie).
    ///
    /// The result is that of testing every segment in order; the runs of segments whose
    /// box is farther than a distance already found are passed over. The run with the
    /// nearest box gives that distance first, then the runs are tested in order, each
    /// unless its box's bound exceeds it (none of its segments can then be the nearest).
    #[must_use]
    pub fn project(&self, p: [f64; 2]) -> (f64, f64) {
        self.project_within(p, self.first_found(p))
    }

    /// A distance from `p` to the line, at least its least: that of the nearest segment
    /// of the run with the nearest box.
    fn first_found(&self, p: [f64; 2]) -> f64 {
        let least = |boxes: &[[f64; 4]]| {
            boxes
                .iter()
                .enumerate()
                .map(|(k, b)| (k, box_bound_squared(*b, p)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|m| m.0)
        };
        // The nearest run of the nearest group.
        let Some(g) = least(&self.groups) else { return f64::INFINITY };
        let runs = g * GROUP_RUNS..((g + 1) * GROUP_RUNS).min(self.boxes.len());
        let r = runs.start + least(&self.boxes[runs]).unwrap_or(0);
        self.project_run(r, p, (f64::INFINITY, 0.0)).0
    }

    /// [`Polyline::project`] where the nearest distance is at most `limit` (the runs
    /// whose box is farther are passed over); else a distance above `limit`, or infinity.
    fn project_within(&self, p: [f64; 2], limit: f64) -> (f64, f64) {
        // A lone point keeps its distance even when it is NaN (the loop would pass over it).
        if self.points.len() == 1 {
            return (dist(self.points[0], p), 0.0);
        }
        self.runs_within(p, limit).fold((f64::INFINITY, 0.0), |best, r| self.project_run(r, p, best))
    }

    /// [`Polyline::project`] by testing every segment in order (what it must equal).
    #[cfg(test)]
    fn project_every_segment(&self, p: [f64; 2]) -> (f64, f64) {
        if self.points.len() == 1 {
            return (dist(self.points[0], p), 0.0);
        }
        (0..self.boxes.len()).fold((f64::INFINITY, 0.0), |best, r| self.project_run(r, p, best))
    }
}

/// Whether `x` is not above `limit`: true where either is NaN.
fn not_above(x: f64, limit: f64) -> bool {
    x.partial_cmp(&limit) != Some(std::cmp::Ordering::Greater)
}

/// The smallest box holding every box of `boxes` (an empty one, of infinite bounds the
/// wrong way round, for none).
fn union(boxes: &[[f64; 4]]) -> [f64; 4] {
    let none = [f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY];
    boxes.iter().fold(none, |e, b| [e[0].min(b[0]), e[1].max(b[1]), e[2].min(b[2]), e[3].max(b[3])])
}

/// A squared lower bound on the distance from `p` to the projections on segments inside
/// box `b` (`[xmin, xmax, ymin, ymax]`, widened as [`Polyline`]'s boxes are): 0 inside the
/// box and for a NaN `p` (whose projections are then all tested, as the plain loop does).
fn box_bound_squared(b: [f64; 4], p: [f64; 2]) -> f64 {
    let ex = (b[0] - p[0]).max(p[0] - b[1]).max(0.0);
    let ey = (b[2] - p[1]).max(p[1] - b[3]).max(0.0);
    // The roundings of this distance, of a segment's and of the square of the limit it
    // is compared with are each a few parts in 10^16: 10^-12 leaves room to spare.
    (ex * ex + ey * ey) * (1.0 - 1e-12)
}

/// Whether a segment inside box `b` may project within `limit` of `p` (see
/// [`box_bound_squared`]): false only where every such projection is farther.
fn box_within(b: [f64; 4], p: [f64; 2], limit: f64) -> bool {
    not_above(box_bound_squared(b, p), limit * limit)
}

/// The line of `lines` nearest to `p`, with [`Polyline::project`]'s distance and arc
/// length on it: the first such line on a tie, `None` when there are no lines. The same
/// as projecting on every line in turn, with every line's runs of segments farther than
/// the distance first found on any of them passed over.
#[must_use]
pub fn nearest_projection(lines: &[Polyline], p: [f64; 2]) -> Option<(usize, (f64, f64))> {
    let limit = lines.iter().map(|l| l.first_found(p)).fold(f64::INFINITY, f64::min);
    let mut best: Option<(usize, (f64, f64))> = None;
    for (k, line) in lines.iter().enumerate() {
        let found = line.project_within(p, limit);
        if best.is_none_or(|(_, b)| found.0 < b.0) {
            best = Some((k, found));
        }
    }
    best
}

impl Contours {
    /// The total length of every piece.
    #[must_use]
    pub fn total_length(&self) -> f64 {
        self.components.iter().map(|c| c.length).sum()
    }

    /// The piece nearest to `p`, if there is any piece.
    #[must_use]
    pub fn nearest(&self, p: [f64; 2]) -> Option<usize> {
        nearest_projection(&self.components, p).map(|(i, _)| i)
    }
}

/// Traces the level set at ever finer grids until its length settles.
pub fn extract(field: &Field, level: f64) -> Contours {
    let mut nodes = START_NODES;
    let mut current = trace(field, level, nodes);
    while nodes < MAX_NODES {
        let finer_nodes = 2 * nodes - 1;
        let finer = trace(field, level, finer_nodes);
        let (a, b) = (current.total_length(), finer.total_length());
        current = finer;
        nodes = finer_nodes;
        if (b - a).abs() <= LENGTH_TOLERANCE * b.max(f64::MIN_POSITIVE) {
            break;
        }
    }
    current
}

pub(crate) fn trace(field: &Field, level: f64, n: usize) -> Contours {
    trace_values(field.domain(), &field.values_on_lattice(n), n, level)
}

/// The level-`level` lines of `values`, `n` x `n` nodes over `d` row by row from
/// `(xmin, ymin)`, the domain's edges on the first and last nodes.
pub(crate) fn trace_values(d: &Domain, values: &[f64], n: usize, level: f64) -> Contours {
    let d = *d;
    let hx = d.width() / (n - 1) as f64;
    let hy = d.height() / (n - 1) as f64;
    // The crate puts value (i, j) at (i + 0.5, j + 0.5) in its own units and pads the
    // grid with "below" outside, so rings close along the border, half a cell outside
    // the domain; those runs are cut away below, leaving the open pieces. Where a line
    // meets the border its vertex lies on the border itself (interpolated between two
    // border nodes) and is kept: dropping it lost a segment per end, an error of the
    // order of a cell that kept `extract` refining to 2049 nodes for a line that meets
    // the border at a slant (complex.toml's 20 contour).
    let origin = [d.xmin - 0.5 * hx, d.ymin - 0.5 * hy];
    let rings = rings_in_grid_units(values, n, level);
    let lines = rings.into_iter().map(|mut ring| {
        smooth_and_place(&mut ring, values, n, level, origin, [hx, hy]);
        ring
    });
    let tol_x = 1e-6 * hx;
    let tol_y = 1e-6 * hy;
    let outside =
        |p: [f64; 2]| p[0] < d.xmin - tol_x || p[0] > d.xmax + tol_x || p[1] < d.ymin - tol_y || p[1] > d.ymax + tol_y;
    let mut components = Vec::new();
    for mut pts in lines {
        if pts.len() > 1 && pts.first() == pts.last() {
            pts.pop();
        }
        split_at_border(&pts, &outside, &mut components);
    }
    Contours { level, components, nodes: n }
}

/// The rings of `contour::ContourBuilder::lines(values, &[level])` on an `n` x `n` grid,
/// before its smoothing and placing (in its units: node `(i, j)` at `(i + 0.5, j + 0.5)`),
/// found by the crate's marching squares on the smallest window of the grid that holds
/// every node at or above `level`.
///
/// Every node outside that window is below the level, as the crate's padding around the
/// window is, so the cells outside add no segment: the crate meets the window's
/// non-empty cells in the whole grid's order and stitches them alike (its key for a point,
/// `2 x + 4 (w + 1) y` on a grid `w` wide, is one to one on either grid's points), giving
/// the same rings moved by the window's corner, a whole number of cells, which is added
/// back exactly. A contour usually crosses a small part of the grid, and the crate's pass
/// over every cell was most of a contour's cost (a field that changes in time is traced
/// at every sample). An error of the crate (`Err`) gives no rings, as `unwrap_or_default`
/// on the whole grid's did. Unit test: `tracing_a_window_gives_the_whole_grids_lines_bit_for_bit`.
fn rings_in_grid_units(values: &[f64], n: usize, level: f64) -> Vec<Vec<[f64; 2]>> {
    if values.len() != n * n {
        return Vec::new();
    }
    let (mut lo, mut hi) = ([usize::MAX; 2], [0; 2]);
    for (j, row) in values.chunks_exact(n).enumerate() {
        if let (Some(first), Some(last)) = (row.iter().position(|v| *v >= level), row.iter().rposition(|v| *v >= level))
        {
            lo = [lo[0].min(first), lo[1].min(j)];
            hi = [hi[0].max(last), hi[1].max(j)];
        }
    }
    if lo[0] == usize::MAX {
        return Vec::new();
    }
    let (w, h) = (hi[0] - lo[0] + 1, hi[1] - lo[1] + 1);
    let window: Vec<f64> = (lo[1]..=hi[1]).flat_map(|j| &values[j * n + lo[0]..=j * n + hi[0]]).copied().collect();
    let shift = [lo[0] as f64, lo[1] as f64];
    contour::contour_rings(&window, level, w, h)
        .unwrap_or_default()
        .into_iter()
        .map(|ring| ring.into_iter().map(|c| [c.x + shift[0], c.y + shift[1]]).collect())
        .collect()
}

/// What `contour::ContourBuilder` (smooth, with origin `origin` and steps `step`) does to
/// each ring [`rings_in_grid_units`] gives, in the same operations: a point on a cell's
/// edge moves to where the values interpolate linearly to `level`, then the ring goes from
/// the crate's units to the domain's. (The builder does these itself only on the grid it
/// was given, not on a window of it.)
fn smooth_and_place(ring: &mut [[f64; 2]], values: &[f64], n: usize, level: f64, origin: [f64; 2], step: [f64; 2]) {
    let edge = n as f64;
    for p in ring.iter_mut() {
        let [x, y] = *p;
        let (xt, yt) = (x.trunc() as usize, y.trunc() as usize);
        let ix = yt * n + xt;
        if ix < values.len() {
            let v1 = values[ix];
            if x > 0.0 && x < edge && (xt as f64 - x).abs() < f64::EPSILON {
                let v0 = values[yt * n + xt - 1];
                p[0] = x + (level - v0) / (v1 - v0) - 0.5;
            }
            if y > 0.0 && y < edge && (yt as f64 - y).abs() < f64::EPSILON {
                let v0 = values[(yt - 1) * n + xt];
                p[1] = y + (level - v0) / (v1 - v0) - 0.5;
            }
        }
    }
    if origin != [0.0, 0.0] || step != [1.0, 1.0] {
        for p in ring.iter_mut() {
            *p = [p[0] * step[0] + origin[0], p[1] * step[1] + origin[1]];
        }
    }
}

/// Keeps the runs of a ring that lie inside the domain (its border included): the
/// whole ring when it never leaves it, otherwise each maximal inside run as an open
/// piece.
fn split_at_border(ring: &[[f64; 2]], outside: &dyn Fn([f64; 2]) -> bool, out: &mut Vec<Polyline>) {
    let n = ring.len();
    if n < 2 {
        return;
    }
    let Some(first_border) = (0..n).find(|&k| outside(ring[k])) else {
        out.push(Polyline::new(ring.to_vec(), true));
        return;
    };
    // Walk once around the ring starting at a border vertex.
    let mut run: Vec<[f64; 2]> = Vec::new();
    for step in 1..=n {
        let p = ring[(first_border + step) % n];
        if outside(p) {
            if run.len() >= 2 {
                out.push(Polyline::new(std::mem::take(&mut run), false));
            }
            run.clear();
        } else {
            run.push(p);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The crate's own lines on the whole grid, as `trace_values` took them before it
    /// traced a window: each ring's points, in the domain's units.
    fn whole_grid(values: &[f64], n: usize, level: f64, origin: [f64; 2], step: [f64; 2]) -> Vec<Vec<[f64; 2]>> {
        let builder = contour::ContourBuilder::new(n, n, true)
            .x_origin(origin[0])
            .y_origin(origin[1])
            .x_step(step[0])
            .y_step(step[1]);
        let lines = builder.lines(values, &[level]).unwrap_or_default();
        lines.iter().flat_map(|l| l.geometry().0.iter().map(|r| r.0.iter().map(|c| [c.x, c.y]).collect())).collect()
    }

    fn bits(rings: &[Vec<[f64; 2]>]) -> Vec<Vec<[u64; 2]>> {
        rings.iter().map(|r| r.iter().map(|p| [p[0].to_bits(), p[1].to_bits()]).collect()).collect()
    }

    #[test]
    fn tracing_a_window_gives_the_whole_grids_lines_bit_for_bit() {
        let mut unit = crate::test_uniforms(7);
        let mut checked = 0;
        let mut with_lines = 0;
        for case in 0..600 {
            let n = [3, 4, 5, 8, 17, 33, 64][case % 7];
            // A few bumps anywhere, corners and edges included, on a sloping floor;
            // every eighth grid quantised (ties with the level), every ninth with NaNs.
            let bumps: Vec<[f64; 4]> = (0..=case % 4)
                .map(|_| [unit() * 1.2 - 0.1, unit() * 1.2 - 0.1, 0.02 + 0.2 * unit(), unit() * 2.0 - 0.5])
                .collect();
            let slope = [unit() - 0.5, unit() - 0.5];
            let mut values: Vec<f64> = (0..n * n)
                .map(|k| {
                    let (x, y) = ((k % n) as f64 / (n - 1) as f64, (k / n) as f64 / (n - 1) as f64);
                    let v = slope[0] * x
                        + slope[1] * y
                        + bumps
                            .iter()
                            .map(|b| b[3] * (-((x - b[0]).powi(2) + (y - b[1]).powi(2)) / b[2]).exp())
                            .sum::<f64>();
                    if case % 8 == 0 { (v * 4.0).round() / 4.0 } else { v }
                })
                .collect();
            if case % 9 == 0 {
                for _ in 0..n {
                    let k = (unit() * (n * n) as f64) as usize;
                    values[k] = f64::NAN;
                }
            }
            let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
            let (lo, hi) = finite.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
            let levels = [lo + (hi - lo) * unit(), lo + (hi - lo) * 0.9, hi, lo, values[n * n / 2], hi + 1.0];
            let (origin, step) = if case % 5 == 0 {
                ([0.0, 0.0], [1.0, 1.0])
            } else {
                ([-3.0 - unit(), 2.0 * unit()], [0.1 + unit(), 0.1 + unit()])
            };
            for level in levels {
                let mut rings = rings_in_grid_units(&values, n, level);
                for r in &mut rings {
                    smooth_and_place(r, &values, n, level, origin, step);
                }
                let whole = whole_grid(&values, n, level, origin, step);
                assert_eq!(bits(&rings), bits(&whole), "case {case}, n {n}, level {level}");
                checked += 1;
                with_lines += usize::from(!whole.is_empty());
            }
        }
        // Not only empty lines: most levels cross their grid.
        assert!(with_lines > checked / 2, "{with_lines} of {checked} with lines");
        // Small shapes at every place, the grid's corners and edges included: one node,
        // a pair, an L and a ring of nodes above the level, each on its own.
        let shapes: [&[(usize, usize)]; 4] = [
            &[(0, 0)],
            &[(0, 0), (1, 0)],
            &[(0, 0), (0, 1), (1, 1)],
            &[(0, 0), (1, 0), (2, 0), (0, 1), (2, 1), (0, 2), (1, 2), (2, 2)],
        ];
        for n in [4, 6] {
            for shape in shapes {
                for at in 0..n * n {
                    let (ox, oy) = (at % n, at / n);
                    let mut values = vec![0.0; n * n];
                    for &(i, j) in shape {
                        if ox + i < n && oy + j < n {
                            values[(oy + j) * n + ox + i] = 1.0 + 0.1 * (i + 2 * j) as f64;
                        }
                    }
                    let mut rings = rings_in_grid_units(&values, n, 0.5);
                    for r in &mut rings {
                        smooth_and_place(r, &values, n, 0.5, [1.0, -2.0], [0.5, 0.25]);
                    }
                    assert_eq!(
                        bits(&rings),
                        bits(&whole_grid(&values, n, 0.5, [1.0, -2.0], [0.5, 0.25])),
                        "{shape:?} at {at}"
                    );
                }
            }
        }
    }

    #[test]
    fn a_line_cut_by_the_border_runs_to_it() {
        // F = x on [0, 10]^2: the level 4.3 is the segment x = 4.3 from y = 0 to 10.
        let n = 11;
        let d = Domain { xmin: 0.0, xmax: 10.0, ymin: 0.0, ymax: 10.0 };
        let values: Vec<f64> = (0..n * n).map(|k| (k % n) as f64).collect();
        let c = trace_values(&d, &values, n, 4.3);
        assert_eq!(c.components.len(), 1);
        let l = &c.components[0];
        assert!(!l.closed && (l.length - 10.0).abs() < 1e-9, "{l:?}");
        assert!(l.points.iter().all(|p| (p[0] - 4.3).abs() < 1e-9), "{l:?}");
    }

    #[test]
    fn a_long_segment_s_rounding_stays_inside_its_box() {
        // A segment from -10^10 to near 0, whose projections are rounded by about 10^-6 m,
        // far more than its near end's own coordinate; the run after it passes as close.
        for e in 1..200 {
            let end = f64::from(e) * 1.37e-5;
            let mut points = vec![[-1e10, 0.0], [end, 0.0]];
            points.extend((0..7).map(|k| [end, 50.0 * f64::from(k + 1)]));
            points.extend([[end, 400.0], [end - 1e-3, 6.01e-7], [end + 1e-3, 6.01e-7]]);
            let line = Polyline::new(points, false);
            // Where the long segment's far end is projected: `end` rounded to 2^-19 m.
            let rounded = ((end + 1e10) - 1e10) - end;
            for i in -20..=20 {
                let p = [end + rounded + f64::from(i) * 1e-8, 3e-7];
                let (a, b) = (line.project(p), line.project_every_segment(p));
                assert_eq!((a.0.to_bits(), a.1.to_bits()), (b.0.to_bits(), b.1.to_bits()), "{p:?}");
                assert!(line.may_be_within(p, b.0), "{p:?}");
            }
        }
    }

    #[test]
    fn projection_by_runs_is_projection_on_every_segment() {
        // A spiral of 2,000 vertices (63 runs, open and closed) and a line that doubles
        // back on itself (ties between runs), against points on, near, between and far
        // from them, on vertices, and not finite.
        let spiral: Vec<[f64; 2]> = (0..2000)
            .map(|k| {
                let a = f64::from(k) * 0.05;
                [(1.0 + 0.3 * a) * a.cos() + 100.0, (1.0 + 0.3 * a) * a.sin() - 50.0]
            })
            .collect();
        let back: Vec<[f64; 2]> = (0..200).map(|k| [f64::from(k % 100) * 0.5, 0.0]).collect();
        let mut points = vec![[f64::NAN, 0.0], [f64::INFINITY, 1.0], [0.0, f64::NEG_INFINITY]];
        points.extend(spiral.iter().step_by(97).copied());
        points.extend(back.iter().step_by(13).copied());
        for k in 0..400 {
            let a = f64::from(k) * 0.731;
            let r = f64::from(k % 40) * 0.9;
            points.push([100.0 + r * a.cos(), -50.0 + r * a.sin()]);
            points.push([f64::from(k) * 0.13 - 2.0, f64::from(k % 7) * 0.01 - 0.03]);
        }
        points.push([1e6, -1e6]);
        let lines = [
            Polyline::new(spiral.clone(), false),
            Polyline::new(spiral, true),
            Polyline::new(back.clone(), false),
            Polyline::new(vec![[3.0, 0.0]], false),
            Polyline::new(back, false),
        ];
        for &p in &points {
            let every = lines
                .iter()
                .enumerate()
                .map(|(k, l)| (k, l.project_every_segment(p)))
                .min_by(|a, b| a.1.0.total_cmp(&b.1.0))
                .map(|(k, (d, s))| (k, d.to_bits(), s.to_bits()));
            let by_runs = nearest_projection(&lines, p).map(|(k, (d, s))| (k, d.to_bits(), s.to_bits()));
            assert_eq!(by_runs, every, "{p:?}");
        }
        assert_eq!(nearest_projection(&[], [0.0, 0.0]), None);
        for line in &lines {
            for &p in &points {
                let d = line.project_every_segment(p).0;
                for limit in [0.0, 0.01, 0.5, 3.0, 40.0, f64::INFINITY] {
                    // Never false where the line is within the limit.
                    assert!(line.may_be_within(p, limit) || d > limit || d.is_nan(), "{p:?} {limit} {d}");
                }
            }
        }
        let far = [1e6, -1e6];
        assert!(!lines[0].may_be_within(far, 100.0) && lines[0].may_be_within(far, 2e6));
        for line in &lines[..3] {
            assert!(line.boxes.len() > 20 && line.groups.len() > 3);
            for &p in &points {
                let (a, b) = (line.project(p), line.project_every_segment(p));
                assert_eq!((a.0.to_bits(), a.1.to_bits()), (b.0.to_bits(), b.1.to_bits()), "{p:?}");
            }
        }
    }

    #[test]
    fn projection_on_a_closed_square() {
        let sq = Polyline::new(vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]], true);
        assert!((sq.length - 4.0).abs() < 1e-15);
        let (d, s) = sq.project([0.5, -0.2]);
        assert!((d - 0.2).abs() < 1e-12 && (s - 0.5).abs() < 1e-12);
        let (_, s) = sq.project([-0.1, 0.5]);
        assert!((s - 3.5).abs() < 1e-12);
    }
}
