//! The features the feature primitives seek (docs/primitives.md): crest lines of ridges
//! and trenches, fronts, and ([`crate::Field::saddles`]) saddles, computed from the field.
//!
//! - A **crest** (ridge: `sign = 1`; trench: `sign = -1`, the ridge of `-F`) is where,
//!   across the direction of most negative curvature of `sign * F`, the field is at its
//!   maximum: the gradient has no component along that direction, the curvature there is
//!   negative and larger in size than the curvature along the line ([`CREST_RATIO`]
//!   times). Seeds are found on a grid, and each line is traced from a seed by steps
//!   along the line, each pulled back onto the crest by Newton's method across it.
//!   The zero of `g . e_1` must be a crossing, not an identity: across the line its
//!   slope, `lambda_1 + g . de_1/ds`, is at least [`CREST_TRANSVERSAL`] of `lambda_1`
//!   (the slope Newton's step assumes). On a round mound `e_1` is tangential and `g`
//!   radial, the two terms cancel and `g . e_1` is zero all over the band where the
//!   curvature ratio holds: its rounding noise is no crest.
//! - A **front** is where the gradient's magnitude is greatest across it: the zero
//!   level of `g^T H g` (the curvature along the gradient), traced by marching squares,
//!   kept where the gradient is at least [`FRONT_MIN_GRADIENT`] of its largest value over
//!   the domain.
//!
//! A gridded field has no smooth curvature; it gives no features.

use crate::contour::{self, Polyline};
use crate::field::{Field, FieldKind};

/// Nodes per side of the grid crest seeds are sought on.
const SEED_NODES: usize = 129;
/// Across-the-line curvature must exceed the along-the-line curvature this many times.
pub const CREST_RATIO: f64 = 1.5;
/// Across-the-line curvature must exceed this fraction of the largest over the domain.
const CREST_MIN_CURVATURE: f64 = 0.02;
/// Across the line, `g . e_1` must change at least this fraction of `lambda_1` per
/// metre (1 on a straight crest; 0 on a round mound, where it is zero everywhere).
pub const CREST_TRANSVERSAL: f64 = 0.5;
/// A front is kept where `|grad F|` is at least this fraction of its largest value.
pub const FRONT_MIN_GRADIENT: f64 = 0.2;
/// A front is at least this fraction of the domain's larger side long.
const FRONT_MIN_LENGTH: f64 = 0.05;
/// Nodes per side of the grid fronts are traced on.
const FRONT_NODES: usize = 513;
/// On a grid, a zero line of `g^T H g` whose steepest gradient is less than this share
/// of the field's steepest is not a front (it is where the field is flat).
const GRID_FRONT_MIN_SLOPE: f64 = 1e-2;

/// `F`'s Hessian at `p`: central differences of its gradient, step `h`.
#[must_use]
pub fn hessian(field: &Field, p: [f64; 2], h: f64) -> [[f64; 2]; 2] {
    let gx = [field.gradient([p[0] + h, p[1]]), field.gradient([p[0] - h, p[1]])];
    let gy = [field.gradient([p[0], p[1] + h]), field.gradient([p[0], p[1] - h])];
    let hxx = (gx[0][0] - gx[1][0]) / (2.0 * h);
    let hxy = 0.5 * ((gx[0][1] - gx[1][1]) + (gy[0][0] - gy[1][0])) / (2.0 * h);
    let hyy = (gy[0][1] - gy[1][1]) / (2.0 * h);
    [[hxx, hxy], [hxy, hyy]]
}

/// The eigen-decomposition of a symmetric 2x2 matrix: `(lambda_1, e_1, lambda_2, e_2)`
/// with `lambda_1 <= lambda_2` and unit eigenvectors (`e_2` is `e_1` turned by +90
/// degrees).
#[must_use]
pub fn principal(h: [[f64; 2]; 2]) -> (f64, [f64; 2], f64, [f64; 2]) {
    let (a, b, d) = (h[0][0], h[0][1], h[1][1]);
    let mean = 0.5 * (a + d);
    let radius = (0.25 * (a - d) * (a - d) + b * b).sqrt();
    let (l1, l2) = (mean - radius, mean + radius);
    // The direction of the smaller eigenvalue: angle theta with tan(2 theta) = 2b/(a-d)
    // for the larger; the smaller is at theta + 90 degrees.
    let theta = 0.5 * libm::atan2(2.0 * b, a - d);
    let e2 = [libm::cos(theta), libm::sin(theta)];
    let e1 = [e2[1], -e2[0]];
    (l1, e1, l2, [-e1[1], e1[0]])
}

fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// The local shape of `sign * F` at a point.
#[derive(Debug, Clone, Copy)]
struct Local {
    gradient: [f64; 2],
    across_curvature: f64,
    across: [f64; 2],
    along_curvature: f64,
    along: [f64; 2],
}

struct Crests<'a> {
    field: &'a Field,
    sign: f64,
    step: f64,
    min_curvature: f64,
}

impl Crests<'_> {
    fn local(&self, p: [f64; 2]) -> Local {
        let g = self.field.gradient(p);
        let h = hessian(self.field, p, self.step * 0.05);
        let s = self.sign;
        let (l1, e1, l2, e2) = principal([[s * h[0][0], s * h[0][1]], [s * h[1][0], s * h[1][1]]]);
        Local { gradient: [s * g[0], s * g[1]], across_curvature: l1, across: e1, along_curvature: l2, along: e2 }
    }

    fn crest_like(&self, l: &Local) -> bool {
        l.across_curvature < -self.min_curvature && -l.across_curvature > CREST_RATIO * l.along_curvature.abs()
    }

    /// Whether `g . e_1` crosses zero at `p` rather than being zero all around: its
    /// slope across, by central differences one step either side (`e_1` there turned
    /// to agree with `e_1` at `p`), is at least [`CREST_TRANSVERSAL`] of `lambda_1`.
    fn transversal(&self, p: [f64; 2], l: &Local) -> bool {
        let h = self.step;
        let across = |k: f64| {
            let m = self.local([p[0] + k * h * l.across[0], p[1] + k * h * l.across[1]]);
            let s = if dot(m.across, l.across) >= 0.0 { 1.0 } else { -1.0 };
            s * dot(m.gradient, m.across)
        };
        let slope = (across(1.0) - across(-1.0)) / (2.0 * h);
        // Both negative on a crest: lambda_1 < 0 and g . e_1 falls across it.
        slope <= CREST_TRANSVERSAL * l.across_curvature
    }

    /// `p` pulled onto the crest across it, or `None` when it is not near one.
    fn refine(&self, mut p: [f64; 2]) -> Option<[f64; 2]> {
        let start = p;
        for _ in 0..12 {
            let l = self.local(p);
            if !self.crest_like(&l) {
                return None;
            }
            let delta = -dot(l.gradient, l.across) / l.across_curvature;
            p = [p[0] + delta * l.across[0], p[1] + delta * l.across[1]];
            if (p[0] - start[0]).hypot(p[1] - start[1]) > 2.0 * self.step {
                return None;
            }
            if delta.abs() < 1e-9 * self.step {
                break;
            }
        }
        (self.field.domain().contains(p) && self.transversal(p, &self.local(p))).then_some(p)
    }

    /// The crest line through `seed`, traced both ways.
    fn trace(&self, seed: [f64; 2]) -> Polyline {
        let d = self.field.domain();
        let max_steps = (4.0 * (d.width() + d.height()) / self.step) as usize;
        let mut halves: [Vec<[f64; 2]>; 2] = [Vec::new(), Vec::new()];
        let mut closed = false;
        let first = self.local(seed).along;
        for (half, way) in [1.0, -1.0].into_iter().enumerate() {
            let mut t = [way * first[0], way * first[1]];
            let mut p = seed;
            for k in 0..max_steps {
                let Some(next) = self.refine([p[0] + self.step * t[0], p[1] + self.step * t[1]]) else { break };
                let moved = [next[0] - p[0], next[1] - p[1]];
                if dot(moved, t) <= 0.1 * self.step {
                    break;
                }
                if half == 0 && k > 8 && (next[0] - seed[0]).hypot(next[1] - seed[1]) < self.step {
                    closed = true;
                    break;
                }
                let along = self.local(next).along;
                let s = if dot(along, t) >= 0.0 { 1.0 } else { -1.0 };
                t = [s * along[0], s * along[1]];
                halves[half].push(next);
                p = next;
            }
            if closed {
                break;
            }
        }
        let [forward, backward] = halves;
        let mut points: Vec<[f64; 2]> = backward.into_iter().rev().collect();
        points.push(seed);
        points.extend(forward);
        Polyline::new(points, closed)
    }
}

/// The crest lines of a ridge (`sign = 1`) or a trench (`sign = -1`) of `field`.
#[must_use]
pub fn crest_lines(field: &Field, sign: f64) -> Vec<Polyline> {
    if matches!(field.kind(), FieldKind::Grid(_)) {
        return Vec::new();
    }
    let d = *field.domain();
    let n = SEED_NODES;
    let cell = d.width().max(d.height()) / (n - 1) as f64;
    let node = |i: usize, j: usize| {
        [d.xmin + d.width() * i as f64 / (n - 1) as f64, d.ymin + d.height() * j as f64 / (n - 1) as f64]
    };
    let mut crests = Crests { field, sign, step: 0.5 * cell, min_curvature: 0.0 };
    let locals: Vec<Local> = (0..n * n).map(|k| crests.local(node(k % n, k / n))).collect();
    let strongest = locals.iter().map(|l| -l.across_curvature).fold(0.0, f64::max);
    if strongest <= 0.0 {
        return Vec::new();
    }
    crests.min_curvature = CREST_MIN_CURVATURE * strongest;
    // Seeds: grid edges across which the gradient's across component changes sign,
    // the eigenvectors at the two ends oriented alike.
    let mut seeds = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let a = &locals[j * n + i];
            if !crests.crest_like(a) {
                continue;
            }
            for (ni, nj) in [(i + 1, j), (i, j + 1)] {
                if ni >= n || nj >= n {
                    continue;
                }
                let b = &locals[nj * n + ni];
                if !crests.crest_like(b) {
                    continue;
                }
                let flip = if dot(a.across, b.across) < 0.0 { -1.0 } else { 1.0 };
                let (ca, cb) = (dot(a.gradient, a.across), flip * dot(b.gradient, b.across));
                // A sign change, a node exactly on the crest counted with the negatives.
                if (ca <= 0.0) != (cb <= 0.0) {
                    let t = ca / (ca - cb);
                    let (pa, pb) = (node(i, j), node(ni, nj));
                    seeds.push([pa[0] + t * (pb[0] - pa[0]), pa[1] + t * (pb[1] - pa[1])]);
                }
            }
        }
    }
    let mut lines: Vec<Polyline> = Vec::new();
    for seed in seeds {
        if lines.iter().any(|l| l.project(seed).0 < 1.5 * cell) {
            continue;
        }
        let Some(seed) = crests.refine(seed) else { continue };
        if lines.iter().any(|l| l.project(seed).0 < 1.5 * cell) {
            continue;
        }
        let line = crests.trace(seed);
        if line.length >= 4.0 * cell {
            lines.push(line);
        }
    }
    lines
}

/// The fronts of `field`: where `|grad F|` is greatest across the line. On a grid,
/// whose bilinear cells have no second derivative, `g^T H g` comes from central
/// differences between the grid's nodes.
#[must_use]
pub fn front_lines(field: &Field) -> Vec<Polyline> {
    let d = *field.domain();
    let (n, curvature, strongest) = match field.kind() {
        FieldKind::Grid(g) => grid_curvature(field, g.nx().max(g.ny()).max(3)),
        FieldKind::Terms(_) => term_curvature(field),
    };
    let on_grid = matches!(field.kind(), FieldKind::Grid(_));
    if strongest <= 0.0 && on_grid {
        return Vec::new();
    }
    let traced = contour::trace_values(&d, &curvature, n, 0.0);
    let mut lines = Vec::new();
    for line in traced.components {
        // Each vertex's gradient, found once; its length (`hypot`) only where a
        // comparison needs it (`slope_at_least`, `largest_slope`).
        let gradients: Vec<[f64; 2]> = line.points.iter().map(|p| field.gradient(*p)).collect();
        // Steep against the field's steepest gradient; on a grid (a plume, whose
        // source is far steeper than its edges) against the line's own steepest, lines
        // of no slope (a hundredth of the field's steepest) left out.
        let bar = if on_grid {
            // The line's steepest is below `floor` exactly where none of its vertices
            // reaches it (`floor` is positive: the steepest is the largest of them, or 0).
            let floor = GRID_FRONT_MIN_SLOPE * strongest;
            if floor > 0.0 && !gradients.iter().any(|g| slope_at_least(*g, floor)) {
                continue;
            }
            largest_slope(&gradients)
        } else {
            strongest
        };
        let limit = FRONT_MIN_GRADIENT * bar;
        let steep: Vec<bool> = gradients.iter().map(|g| slope_at_least(*g, limit)).collect();
        // Keep the runs of steep vertices; a closed line kept whole stays closed.
        if steep.iter().all(|s| *s) {
            lines.push(line);
            continue;
        }
        let mut run = Vec::new();
        for (p, s) in line.points.into_iter().zip(steep) {
            if s {
                run.push(p);
            } else if run.len() >= 2 {
                lines.push(Polyline::new(std::mem::take(&mut run), false));
            } else {
                run.clear();
            }
        }
        if run.len() >= 2 {
            lines.push(Polyline::new(run, false));
        }
    }
    // Short closed loops are where `g^T H g` hovers about zero on a slope, not fronts.
    lines.retain(|l| l.length >= FRONT_MIN_LENGTH * d.width().max(d.height()));
    lines
}

/// `g^T H g` on a lattice of [`FRONT_NODES`] a side from the field's terms, and the
/// steepest gradient there.
fn term_curvature(field: &Field) -> (usize, Vec<f64>, f64) {
    let d = *field.domain();
    let n = FRONT_NODES;
    let (hx, hy) = (d.width() / (n - 1) as f64, d.height() / (n - 1) as f64);
    let step = 0.25 * hx.min(hy);
    let mut curvature = Vec::with_capacity(n * n);
    let mut strongest: f64 = 0.0;
    for j in 0..n {
        for i in 0..n {
            let p = [d.xmin + hx * i as f64, d.ymin + hy * j as f64];
            let g = field.gradient(p);
            let h = hessian(field, p, step);
            let hg = [h[0][0] * g[0] + h[0][1] * g[1], h[1][0] * g[0] + h[1][1] * g[1]];
            curvature.push(dot(g, hg));
            strongest = strongest.max(g[0].hypot(g[1]));
        }
    }
    (n, curvature, strongest)
}

/// `g^T H g` on a lattice of `n` a side over a gridded field, by central differences of
/// its values between lattice nodes (one-sided on the edges), and the steepest gradient.
fn grid_curvature(field: &Field, n: usize) -> (usize, Vec<f64>, f64) {
    let d = *field.domain();
    let (hx, hy) = (d.width() / (n - 1) as f64, d.height() / (n - 1) as f64);
    let v = field.values_on_lattice(n);
    let at = |i: usize, j: usize| v[j * n + i];
    let mut curvature = Vec::with_capacity(n * n);
    let mut gradients = Vec::with_capacity(n * n);
    for j in 0..n {
        // The nearest interior node's differences on the edges.
        let jc = j.clamp(1, n - 2);
        for i in 0..n {
            let ic = i.clamp(1, n - 2);
            let gx = (at(ic + 1, jc) - at(ic - 1, jc)) / (2.0 * hx);
            let gy = (at(ic, jc + 1) - at(ic, jc - 1)) / (2.0 * hy);
            let hxx = (at(ic + 1, jc) - 2.0 * at(ic, jc) + at(ic - 1, jc)) / (hx * hx);
            let hyy = (at(ic, jc + 1) - 2.0 * at(ic, jc) + at(ic, jc - 1)) / (hy * hy);
            let hxy =
                (at(ic + 1, jc + 1) - at(ic + 1, jc - 1) - at(ic - 1, jc + 1) + at(ic - 1, jc - 1)) / (4.0 * hx * hy);
            let g = [gx, gy];
            let hg = [hxx * gx + hxy * gy, hxy * gx + hyy * gy];
            curvature.push(dot(g, hg));
            gradients.push(g);
        }
    }
    (n, curvature, largest_slope(&gradients))
}

/// Squared lengths at least this and below [`SQUARED_MAX`] are within a few roundings of
/// the exact square of the length (neither square can underflow enough to matter, nor
/// overflow); outside that range every comparison below takes `hypot` itself.
const SQUARED_MIN: f64 = 1e-200;
/// See [`SQUARED_MIN`].
const SQUARED_MAX: f64 = 1e300;
/// Squared lengths this far apart, relatively, order their `hypot`s alike: a squared
/// length is a few parts in 10^16 from the exact square, `hypot` within one rounding of
/// the exact length.
const SQUARED_MARGIN: f64 = 1e-9;

/// `g[0].hypot(g[1]) >= limit`, decided by the squared length where that is clearly on
/// one side of `limit`'s square (`hypot` is a tenth of a front's cost otherwise).
fn slope_at_least(g: [f64; 2], limit: f64) -> bool {
    let (s, l) = (g[0] * g[0] + g[1] * g[1], limit * limit);
    let usable = |v: f64| (SQUARED_MIN..SQUARED_MAX).contains(&v);
    if limit > 0.0 && usable(s) && usable(l) {
        if s > l * (1.0 + SQUARED_MARGIN) {
            return true;
        }
        if s < l * (1.0 - SQUARED_MARGIN) {
            return false;
        }
    }
    g[0].hypot(g[1]) >= limit
}

/// `gradients.map(|g| g[0].hypot(g[1])).fold(0.0, f64::max)`, bit for bit, with `hypot`
/// taken only of the gradients whose squared length is within [`SQUARED_MARGIN`] of the
/// longest (the others' lengths are smaller than the longest's), and of any whose
/// squared length is not finite (`hypot` of an infinite and a NaN part is infinite).
fn largest_slope(gradients: &[[f64; 2]]) -> f64 {
    let squared = |g: &[f64; 2]| g[0] * g[0] + g[1] * g[1];
    let every = || gradients.iter().map(|g| g[0].hypot(g[1])).fold(0.0, f64::max);
    let longest = gradients.iter().map(squared).fold(0.0, f64::max);
    if !(SQUARED_MIN..SQUARED_MAX).contains(&longest) {
        return every();
    }
    let cut = longest * (1.0 - SQUARED_MARGIN);
    gradients
        .iter()
        .filter(|g| {
            let s = squared(g);
            s >= cut || !s.is_finite()
        })
        .map(|g| g[0].hypot(g[1]))
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field(terms: &str) -> Field {
        let text = format!("name = \"t\"\ndomain = [-300.0, 300.0, -300.0, 300.0]\n{terms}");
        Field::from_source(&sans_config::Source::from_text("t.toml", text)).unwrap()
    }

    #[test]
    fn slopes_compared_by_their_squares_are_compared_as_by_hypot() {
        let hypot = |g: [f64; 2]| g[0].hypot(g[1]);
        let plain_largest = |gs: &[[f64; 2]]| gs.iter().map(|g| hypot(*g)).fold(0.0, f64::max);
        let mut unit = crate::test_uniforms(11);
        let specials = [
            0.0,
            -0.0,
            1e-320,
            1e-170,
            1e-150,
            1e-100,
            0.3,
            -7.5,
            1e100,
            1e150,
            1e160,
            1e300,
            f64::MAX,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ];
        let (mut compared, mut near) = (0, 0);
        for case in 0..20_000 {
            let scale = 10f64.powf(unit() * 360.0 - 180.0);
            let mut g = [(unit() - 0.5) * scale, (unit() - 0.5) * scale];
            if case % 7 == 0 {
                g[case % 2] = specials[(unit() * specials.len() as f64) as usize];
            }
            let h = hypot(g);
            let other = specials[case % specials.len()];
            for limit in
                [h, h.next_up(), h.next_down(), h * (1.0 + 1e-10), h * (1.0 - 1e-10), h * 1.1, h * 0.9, -h, other]
            {
                assert_eq!(slope_at_least(g, limit), hypot(g) >= limit, "{g:?} against {limit}");
                compared += 1;
                near += usize::from((hypot(g) / limit - 1.0).abs() < 1e-9);
            }
        }
        // Sets of gradients of nearly one length (rotated, a few roundings to a
        // millionth apart), some with a zero, an infinite or a NaN part.
        for case in 0..4_000 {
            let length = 10f64.powf(unit() * 340.0 - 170.0);
            let spread = [1e-15, 1e-12, 1e-9, 1e-6][case % 4];
            let mut gs: Vec<[f64; 2]> = (0..=case % 40)
                .map(|_| {
                    let (a, l) = (unit() * std::f64::consts::TAU, length * (1.0 + (unit() - 0.5) * spread));
                    [l * a.cos(), l * a.sin()]
                })
                .collect();
            if case % 11 == 0 {
                let k = case % gs.len();
                gs[k][case % 2] = specials[(case / 11) % specials.len()];
            }
            assert_eq!(largest_slope(&gs).to_bits(), plain_largest(&gs).to_bits(), "{gs:?}");
        }
        assert!(largest_slope(&[]) == 0.0 && near > compared / 10, "{near} of {compared} within 1e-9 of the limit");
    }

    #[test]
    fn principal_directions_of_a_rotated_matrix() {
        // Eigenvalues -2 along (1, 1)/sqrt 2 and 1 along (-1, 1)/sqrt 2.
        let h = [[-0.5, -1.5], [-1.5, -0.5]];
        let (l1, e1, l2, e2) = principal(h);
        assert!((l1 + 2.0).abs() < 1e-12 && (l2 - 1.0).abs() < 1e-12, "{l1} {l2}");
        assert!((e1[0].abs() - e1[1].abs()).abs() < 1e-12 && e1[0] * e1[1] > 0.0, "{e1:?}");
        assert!(dot(e1, e2).abs() < 1e-12);
    }

    #[test]
    fn a_straight_ridge_is_found_on_its_line() {
        let f = field(
            "[[term]]\nkind = \"ridge\"\namplitude = 30.0\ncrest = { line = { point = [0.0, 0.0], normal = [0.0, 1.0] } }\nwidth_rolloff = 0.05\nenvelope = { axis = \"x\", center = 0.0, rolloff = 0.004 }\n",
        );
        let lines = crest_lines(&f, 1.0);
        assert_eq!(lines.len(), 1, "{lines:?}");
        let l = &lines[0];
        assert!(l.points.iter().all(|p| p[1].abs() < 1e-6), "every point on y = 0");
        assert!(l.length > 400.0, "most of the line: {}", l.length);
        assert!(crest_lines(&f, -1.0).is_empty(), "no trench");
    }

    #[test]
    fn round_mounds_and_pits_have_no_crest_lines() {
        // `g . e_1` is zero all over the band where the curvature ratio holds; no line.
        let plume =
            field("[[term]]\nkind = \"gaussian\"\namplitude = 50.0\ncenter = [0.0, 0.0]\nsigma_m = [100.0, 100.0]\n");
        assert!(crest_lines(&plume, 1.0).is_empty() && crest_lines(&plume, -1.0).is_empty());
        let pit = field("[[term]]\nkind = \"mound\"\namplitude = -25.0\nrolloff = 1e-4\ncenter = [-100.0, -150.0]\n");
        assert!(crest_lines(&pit, 1.0).is_empty() && crest_lines(&pit, -1.0).is_empty());
    }

    #[test]
    fn a_gaussian_plume_has_its_front_at_one_sigma() {
        let f = field("[[term]]\nkind = \"gaussian\"\namplitude = 50.0\ncenter = [0.0, 0.0]\nsigma_m = [80.0, 80.0]\n");
        let lines = front_lines(&f);
        assert_eq!(lines.len(), 1, "{:?}", lines.iter().map(|l| l.length).collect::<Vec<_>>());
        assert!(lines[0].closed);
        for p in &lines[0].points {
            assert!((p[0].hypot(p[1]) - 80.0).abs() < 0.2, "{p:?}");
        }
    }

    #[test]
    fn complex_has_its_straight_ridge_and_its_trench_where_the_formulas_put_them() {
        let f = Field::load("../../fields/complex.toml".as_ref()).unwrap();
        let ridges = crest_lines(&f, 1.0);
        let trenches = crest_lines(&f, -1.0);
        // R1: the line -3 (x - 150) + (y + 75) = 0, away from the mounds.
        let r1 = ridges.iter().max_by(|a, b| a.length.total_cmp(&b.length)).unwrap();
        let on_r1: Vec<_> = r1.points.iter().filter(|p| p[1] > -250.0 && p[1] < 0.0).collect();
        assert!(on_r1.len() > 20);
        for p in on_r1 {
            assert!((-3.0 * (p[0] - 150.0) + (p[1] + 75.0)).abs() / 10f64.sqrt() < 5.0, "{p:?}");
        }
        // R2: the circle of radius 200 around (-200, 250), where the envelope is flat.
        let r2 = ridges.iter().find(|l| l.points.iter().any(|p| p[0] < -250.0)).unwrap();
        // Its left part: further right, M2 draws the crest of the sum toward itself.
        let off = r2
            .points
            .iter()
            .filter(|p| p[0] < -150.0)
            .map(|p| ((p[0] + 200.0).hypot(p[1] - 250.0) - 200.0).abs())
            .fold(0.0, f64::max);
        assert!(off < 8.0, "{off}");
        // T: the line 300 x - 175 y + 3750 = 0 near the centre.
        let t = trenches.iter().max_by(|a, b| a.length.total_cmp(&b.length)).unwrap();
        let near: Vec<_> = t.points.iter().filter(|p| p[0].abs() < 40.0).collect();
        assert!(near.len() > 10);
        for p in near {
            assert!((300.0 * p[0] - 175.0 * p[1] + 3750.0).abs() / 300f64.hypot(175.0) < 4.0, "{p:?}");
        }
    }
}
