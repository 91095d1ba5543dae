//! What a robot estimates of the field's shape from its neighbourhood (docs/primitives.md,
//! "The local fit"): a least-squares quadratic through its own reading and its
//! neighbours' (their heard positions and readings), `s(p_i + d) ~ a + g . d + d^T H d / 2`,
//! and, for fronts, a cubic along one direction. The feature primitives (ridge, trench,
//! saddle, front) steer by it.

use nalgebra::{SMatrix, SVector};

use crate::behavior::{SwarmView, Weighting};

/// The fewest robots (the robot itself included) a quadratic fit takes: six unknowns.
pub const MIN_ROBOTS: usize = 6;

/// A fit is refused when its normal equations' Cholesky factor has a pivot this much
/// smaller than its largest (the robots lie too near a line or a conic to tell the
/// curvatures apart).
const PIVOT_RATIO: f64 = 1e-4;

/// A robot's estimate of the field around it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quadratic {
    /// `g`, the gradient at the robot.
    pub gradient: [f64; 2],
    /// `H`, the Hessian.
    pub hessian: [[f64; 2]; 2],
}

/// The offsets `d_ij` (from robot `i` to each neighbour, as it hears them) and the
/// neighbours' readings, the robot itself first at `d = 0`.
pub(crate) fn neighbourhood(i: usize, view: &SwarmView<'_>) -> Vec<([f64; 2], f64)> {
    let heard = view.heard_readings();
    let mut out = vec![([0.0, 0.0], view.readings[i])];
    out.extend(
        view.neighbors_of(i).map(|n| ([n.distance_m * n.unit[0], n.distance_m * n.unit[1]], heard[n.index as usize])),
    );
    out
}

/// Whether the Cholesky factor's pivots are all within [`PIVOT_RATIO`] of the largest.
fn well_posed(diagonal: impl Iterator<Item = f64>) -> bool {
    let d: Vec<f64> = diagonal.collect();
    let largest = d.iter().copied().fold(0.0, f64::max);
    largest > 0.0 && d.iter().all(|x| *x > PIVOT_RATIO * largest)
}

/// The least-squares coefficients of `rows` (each a row of the design matrix, its
/// reading and its weight), by Cholesky on the normal equations; `None` when they are
/// not well posed. A weight of 1 leaves a row's terms as they are, bit for bit.
fn least_squares<const N: usize>(rows: impl Iterator<Item = ([f64; N], f64, f64)>) -> Option<SVector<f64, N>> {
    let mut m = SMatrix::<f64, N, N>::zeros();
    let mut r = SVector::<f64, N>::zeros();
    for (row, s, w) in rows {
        let phi = SVector::<f64, N>::from(row);
        m += phi * phi.transpose() * w;
        r += phi * (s * w);
    }
    let chol = m.cholesky()?;
    well_posed(chol.l_dirty().diagonal().iter().copied()).then(|| chol.solve(&r))
}

/// The least-squares quadratic through `points` (offsets from the robot and readings),
/// or `None` with fewer than [`MIN_ROBOTS`] points or when they do not pin it down.
#[must_use]
pub fn quadratic(points: &[([f64; 2], f64)]) -> Option<Quadratic> {
    quadratic_weighted(points, None)
}

/// The weight of a point at offset `d` under a Gaussian of width `sigma_m` around the
/// robot, `exp(-|d|^2 / (2 sigma^2))`; 1 for every point without one.
fn weight(d: [f64; 2], sigma_m: Option<f64>) -> f64 {
    sigma_m.map_or(1.0, |s| (-(d[0] * d[0] + d[1] * d[1]) / (2.0 * s * s)).exp())
}

/// [`quadratic`] with each point weighted by a Gaussian of width `sigma_m` around the
/// robot (`None`: unweighted), so a robot's own surroundings count most.
#[must_use]
pub fn quadratic_weighted(points: &[([f64; 2], f64)], sigma_m: Option<f64>) -> Option<Quadratic> {
    if points.len() < MIN_ROBOTS {
        return None;
    }
    // Offsets scaled by the farthest, so the unknowns are of one size.
    let scale = points.iter().map(|(d, _)| d[0].hypot(d[1])).fold(0.0, f64::max);
    if scale <= 0.0 || !scale.is_finite() {
        return None;
    }
    let c = least_squares(points.iter().map(|(d, s)| {
        let (x, y) = (d[0] / scale, d[1] / scale);
        ([1.0, x, y, 0.5 * x * x, x * y, 0.5 * y * y], *s, weight(*d, sigma_m))
    }))?;
    let (s1, s2) = (scale, scale * scale);
    let q = Quadratic { gradient: [c[1] / s1, c[2] / s1], hessian: [[c[3] / s2, c[4] / s2], [c[4] / s2, c[5] / s2]] };
    q.gradient.iter().chain(q.hessian.iter().flatten()).all(|v| v.is_finite()).then_some(q)
}

/// The fewest robots (the robot itself included) a plane takes: three unknowns.
pub const MIN_ROBOTS_PLANE: usize = 3;

/// The gradient of the least-squares plane `s ~ a + g . d` through `points` (offsets
/// from the robot and readings): with exactly three robots, the plane through their
/// three readings (Kitts et al.'s cluster estimate). `None` with fewer than
/// [`MIN_ROBOTS_PLANE`] points or when they lie too near a line to pin it down.
#[must_use]
pub fn plane(points: &[([f64; 2], f64)]) -> Option<[f64; 2]> {
    let scale = points.iter().map(|(d, _)| d[0].hypot(d[1])).fold(0.0, f64::max);
    if points.len() < MIN_ROBOTS_PLANE || scale <= 0.0 || !scale.is_finite() {
        return None;
    }
    let c = least_squares(points.iter().map(|(d, s)| ([1.0, d[0] / scale, d[1] / scale], *s, 1.0)))?;
    let g = [c[1] / scale, c[2] / scale];
    g.iter().all(|v| v.is_finite()).then_some(g)
}

/// The fewest robots (the robot itself included) a cubic along a direction takes:
/// seven unknowns.
pub const MIN_ROBOTS_CUBIC: usize = 7;

/// The least-squares fit `s ~ a + b u + c u^2 + e u^3 + f v + h v^2 + k u v` of the
/// readings against each point's offset `u` along `direction` (a unit vector) and `v`
/// across it: `[a, b, c, e]`, the cubic along, the quadratic terms across absorbing how
/// the feature curves. `None` with fewer than [`MIN_ROBOTS_CUBIC`] points or when they
/// do not pin it down.
#[must_use]
pub fn cubic_along(points: &[([f64; 2], f64)], direction: [f64; 2]) -> Option<[f64; 4]> {
    cubic_along_weighted(points, direction, None)
}

/// [`cubic_along`] with each point weighted by a Gaussian of width `sigma_m` around the
/// robot (`None`: unweighted).
#[must_use]
pub fn cubic_along_weighted(points: &[([f64; 2], f64)], direction: [f64; 2], sigma_m: Option<f64>) -> Option<[f64; 4]> {
    let uv: Vec<(f64, f64)> =
        points.iter().map(|(d, _)| (dot(*d, direction), d[1] * direction[0] - d[0] * direction[1])).collect();
    let scale = uv.iter().map(|(u, v)| u.hypot(*v)).fold(0.0, f64::max);
    if points.len() < MIN_ROBOTS_CUBIC || scale <= 0.0 || !scale.is_finite() {
        return None;
    }
    let c = least_squares(uv.iter().zip(points).map(|((u, v), (d, s))| {
        let (u, v) = (u / scale, v / scale);
        ([1.0, u, u * u, u * u * u, v, v * v, u * v], *s, weight(*d, sigma_m))
    }))?;
    let k = [c[0], c[1] / scale, c[2] / (scale * scale), c[3] / (scale * scale * scale)];
    k.iter().all(|v| v.is_finite()).then_some(k)
}

/// The eigen-decomposition of a symmetric 2x2 matrix, the one the field's features use.
pub use sans_field::features::principal;

/// The unit vector of `v`, or `None` when it is shorter than `1e-12`.
pub(crate) fn unit(v: [f64; 2]) -> Option<[f64; 2]> {
    let n = v[0].hypot(v[1]);
    (n >= 1e-12).then(|| [v[0] / n, v[1] / n])
}

pub(crate) fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// `v` turned by +90 degrees.
pub(crate) fn left(v: [f64; 2]) -> [f64; 2] {
    [-v[1], v[0]]
}

/// A fitted law's vector, weighted, and its state: the vector and the state from one
/// fit ([`crate::Decide::decision`] of the feature primitives).
#[must_use]
pub fn weighted_with_state((vector, state): ([f64; 2], i32), weighting: Weighting) -> ([f64; 2], Option<i32>) {
    (weighting.apply(vector), Some(state))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_quadratic_is_recovered_exactly_from_six_or_more_robots() {
        // s = 3 + 2x - y + (0.5 x^2 - 0.4 x y + 1.5 y^2) around the robot.
        let s = |d: [f64; 2]| 3.0 + 2.0 * d[0] - d[1] + 0.5 * d[0] * d[0] - 0.4 * d[0] * d[1] + 1.5 * d[1] * d[1];
        let offsets = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [-1.0, 0.5], [0.7, -0.8], [-0.3, -1.1], [1.2, 1.3]];
        let points: Vec<_> = offsets.iter().map(|d| (*d, s(*d))).collect();
        let q = quadratic(&points).unwrap();
        let close = |a: f64, b: f64| (a - b).abs() < 1e-9;
        assert!(close(q.gradient[0], 2.0) && close(q.gradient[1], -1.0), "{q:?}");
        assert!(close(q.hessian[0][0], 1.0) && close(q.hessian[0][1], -0.4) && close(q.hessian[1][1], 3.0), "{q:?}");
        assert!(quadratic(&points[..5]).is_none(), "five robots cannot pin six unknowns");
        // Robots on a line cannot tell the curvature across it.
        let line: Vec<_> = (0..8usize).map(|k| ([k as f64, 0.0], s([k as f64, 0.0]))).collect();
        assert!(quadratic(&line).is_none());
    }

    #[test]
    fn weighted_fits_recover_an_exact_field_and_favour_the_robots_surroundings() {
        let s = |d: [f64; 2]| 3.0 + 2.0 * d[0] - d[1] + 0.5 * d[0] * d[0] - 0.4 * d[0] * d[1] + 1.5 * d[1] * d[1];
        let offsets = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [-1.0, 0.5], [0.7, -0.8], [-0.3, -1.1], [9.0, 8.0]];
        let exact: Vec<_> = offsets.iter().map(|d| (*d, s(*d))).collect();
        let q = quadratic_weighted(&exact, Some(2.0)).unwrap();
        assert!((q.gradient[0] - 2.0).abs() < 1e-6 && (q.hessian[1][1] - 3.0).abs() < 1e-6, "{q:?}");
        // The far robot reads 50 too much: unweighted, the fit bends toward it; weighted
        // at 2 m, it barely counts.
        let mut off = exact.clone();
        off[6].1 += 50.0;
        let (plain, near) = (quadratic(&off).unwrap(), quadratic_weighted(&off, Some(2.0)).unwrap());
        assert!((plain.gradient[0] - 2.0).abs() > 10.0 * (near.gradient[0] - 2.0).abs(), "{plain:?} {near:?}");
        assert_eq!(quadratic_weighted(&off, None), quadratic(&off));
    }

    #[test]
    fn a_plane_is_recovered_from_three_robots_and_fitted_through_more() {
        let s = |d: [f64; 2]| 4.0 + 0.3 * d[0] - 1.2 * d[1];
        let three = [([0.0, 0.0], s([0.0, 0.0])), ([5.0, 1.0], s([5.0, 1.0])), ([-2.0, 4.0], s([-2.0, 4.0]))];
        let g = plane(&three).unwrap();
        assert!((g[0] - 0.3).abs() < 1e-12 && (g[1] + 1.2).abs() < 1e-12, "{g:?}");
        assert!(plane(&three[..2]).is_none(), "two robots cannot pin a plane");
        let line = [([0.0, 0.0], 1.0), ([1.0, 1.0], 2.0), ([2.0, 2.0], 3.0)];
        assert!(plane(&line).is_none(), "robots on a line cannot tell the slope across it");
        // More robots: the least-squares slope of a curved field at its centre.
        let curved = |d: [f64; 2]| 0.5 * d[0] + 0.1 * (d[0] * d[0] + d[1] * d[1]);
        let ring: Vec<_> =
            (0..8).map(|k| f64::from(k) * std::f64::consts::FRAC_PI_4).map(|a| [a.cos(), a.sin()]).collect();
        let g = plane(&ring.iter().map(|d| (*d, curved(*d))).collect::<Vec<_>>()).unwrap();
        assert!((g[0] - 0.5).abs() < 1e-12 && g[1].abs() < 1e-12, "{g:?}");
    }

    #[test]
    fn a_cubic_along_a_direction_is_recovered() {
        let dir = [0.6, 0.8];
        let s = |u: f64| 1.0 + 0.5 * u - 0.25 * u * u + 0.125 * u * u * u;
        // Offsets u along, v across; the readings curve across too (0.2 v^2 + 0.1 u v).
        let uv = [(-2.0, 0.3), (-1.0, -0.5), (0.0, 0.0), (0.5, 1.0), (1.5, -0.2), (3.0, 0.4), (-0.5, -1.2), (2.0, 0.8)];
        let points: Vec<_> = uv
            .iter()
            .map(|(u, v)| {
                ([u * dir[0] - v * dir[1], u * dir[1] + v * dir[0]], s(*u) + 0.2 * v * v + 0.1 * u * v - 0.3 * v)
            })
            .collect();
        let k = cubic_along(&points, dir).unwrap();
        for (a, b) in k.iter().zip([1.0, 0.5, -0.25, 0.125]) {
            assert!((a - b).abs() < 1e-9, "{k:?}");
        }
    }
}
