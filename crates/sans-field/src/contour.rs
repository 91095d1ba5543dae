//! Contour lines by marching squares (the `contour` crate), refined until their
//! length settles, split where they run off the domain.

use crate::field::{Domain, Field};

/// Nodes per side of the first sampling grid.
const START_NODES: usize = 129;
/// The most nodes per side the refinement goes to.
const MAX_NODES: usize = 4097;
/// Refinement stops when the total length changes by less than this fraction.
const LENGTH_TOLERANCE: f64 = 1e-3;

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
        Self { points, closed, cumulative, length: acc }
    }

    fn segments(&self) -> impl Iterator<Item = (usize, [f64; 2], [f64; 2])> + '_ {
        let n = self.points.len();
        let count = if self.closed { n } else { n.saturating_sub(1) };
        (0..count).map(move |k| (k, self.points[k], self.points[(k + 1) % n]))
    }

    /// The nearest point on the line to `p`: its distance and its arc length.
    #[must_use]
    pub fn project(&self, p: [f64; 2]) -> (f64, f64) {
        if self.points.len() == 1 {
            return (dist(self.points[0], p), 0.0);
        }
        let mut best = (f64::INFINITY, 0.0);
        for (k, a, b) in self.segments() {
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
        self.components
            .iter()
            .enumerate()
            .map(|(i, c)| (i, c.project(p).0))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, _)| i)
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
    let d = *field.domain();
    let hx = d.width() / (n - 1) as f64;
    let hy = d.height() / (n - 1) as f64;
    let mut values = Vec::with_capacity(n * n);
    for j in 0..n {
        for i in 0..n {
            values.push(field.value([d.xmin + hx * i as f64, d.ymin + hy * j as f64]));
        }
    }
    trace_values(&d, &values, n, level)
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
    let builder = contour::ContourBuilder::new(n, n, true)
        .x_origin(d.xmin - 0.5 * hx)
        .y_origin(d.ymin - 0.5 * hy)
        .x_step(hx)
        .y_step(hy);
    let lines = builder.lines(values, &[level]).unwrap_or_default();
    let tol_x = 1e-6 * hx;
    let tol_y = 1e-6 * hy;
    let outside =
        |p: [f64; 2]| p[0] < d.xmin - tol_x || p[0] > d.xmax + tol_x || p[1] < d.ymin - tol_y || p[1] > d.ymax + tol_y;
    let mut components = Vec::new();
    for line in lines {
        for ring in &line.geometry().0 {
            let mut pts: Vec<[f64; 2]> = ring.0.iter().map(|c| [c.x, c.y]).collect();
            if pts.len() > 1 && pts.first() == pts.last() {
                pts.pop();
            }
            split_at_border(&pts, &outside, &mut components);
        }
    }
    Contours { level, components, nodes: n }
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
    fn projection_on_a_closed_square() {
        let sq = Polyline::new(vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]], true);
        assert!((sq.length - 4.0).abs() < 1e-15);
        let (d, s) = sq.project([0.5, -0.2]);
        assert!((d - 0.2).abs() < 1e-12 && (s - 0.5).abs() < 1e-12);
        let (_, s) = sq.project([-0.1, 0.5]);
        assert!((s - 3.5).abs() < 1e-12);
    }
}
