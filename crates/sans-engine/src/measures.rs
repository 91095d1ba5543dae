//! Swarm measures, in one place for the metrics (`sans-metrics`) and a mission's exits
//! ([`crate::mission`]): the working robots' centroid, their spread, the centroid's
//! speed, distances to a feature or a mark, and means over the working robots.
//!
//! On the plane the centroid is the mean position (the mean offset from the first
//! working robot, added to it). On a wrapped world (a torus) a mean
//! of coordinates means nothing (it depends on where the domain is cut), so the centroid
//! is the *circular* mean of each coordinate: `x` is read as an angle
//! `2 pi (x - x0) / W`, the angles' unit vectors are averaged, and the centroid is the
//! mean vector's angle read back as a coordinate. It does not depend on where the domain
//! is cut, on which robot is first or on the slot layout, and it is undefined (`None`)
//! when the mean vector vanishes along an axis (a swarm spread evenly around the torus).
//! Every distance is the minimum image.

use sans_behavior::Space;

/// The distance from `a` to `b` (the minimum image on a torus).
#[must_use]
pub fn distance(a: [f64; 2], b: [f64; 2], space: Space) -> f64 {
    let o = space.offset(a, b);
    (o[0] * o[0] + o[1] * o[1]).sqrt()
}

/// Below this length (per axis) a torus's mean unit vector is taken as vanished: the
/// swarm has no centroid along that axis.
pub const VANISHED: f64 = 1e-9;

/// The mean of `of(i)` over the working robots (`None` when none works).
pub fn mean_over(working: &[bool], of: impl Fn(usize) -> f64) -> Option<f64> {
    let (mut sum, mut n) = (0.0, 0.0);
    for i in (0..working.len()).filter(|&i| working[i]) {
        sum += of(i);
        n += 1.0;
    }
    (n > 0.0).then(|| sum / n)
}

/// The working robots' centroid (see the module's notes for a torus); `None` when no
/// robot works, or on a torus when it is undefined.
#[must_use]
pub fn centroid(positions: &[[f64; 2]], working: &[bool], space: Space) -> Option<[f64; 2]> {
    let n = working.iter().filter(|w| **w).count();
    if n == 0 {
        return None;
    }
    let at = |axis: usize| positions.iter().zip(working).filter(|(_, w)| **w).map(move |(p, _)| p[axis]);
    match space {
        Space::Plane => {
            // The mean offset from the first working robot: the mean position, without
            // the cancellation of summing large coordinates.
            let first = working.iter().position(|w| *w)?;
            let origin = positions[first];
            let mut sum = [0.0, 0.0];
            for (p, _) in positions.iter().zip(working).filter(|(_, w)| **w) {
                sum = [sum[0] + (p[0] - origin[0]), sum[1] + (p[1] - origin[1])];
            }
            let n = n as f64;
            Some([origin[0] + sum[0] / n, origin[1] + sum[1] / n])
        }
        Space::Torus { x0, y0, width, height } => {
            let circular = |values: &mut dyn Iterator<Item = f64>, origin: f64, size: f64| {
                let (mut c, mut s) = (0.0, 0.0);
                for v in values {
                    let (sin, cos) = libm::sincos(std::f64::consts::TAU * (v - origin) / size);
                    (c, s) = (c + cos, s + sin);
                }
                let (c, s) = (c / n as f64, s / n as f64);
                (c.hypot(s) >= VANISHED).then(|| {
                    let turn = libm::atan2(s, c) / std::f64::consts::TAU;
                    origin + size * (turn - turn.floor())
                })
            };
            let x = circular(&mut at(0), x0, width)?;
            let y = circular(&mut at(1), y0, height)?;
            Some(space.wrap([x, y]))
        }
    }
}

/// The working robots' mean distance from `c`.
#[must_use]
pub fn spread(positions: &[[f64; 2]], working: &[bool], space: Space, c: [f64; 2]) -> Option<f64> {
    mean_over(working, |i| distance(c, positions[i], space))
}

/// How fast a centroid moved from `a` to `b` over `dt_s`.
#[must_use]
pub fn speed(a: Option<[f64; 2]>, b: Option<[f64; 2]>, space: Space, dt_s: f64) -> Option<f64> {
    Some(distance(a?, b?, space) / dt_s)
}

/// The distance from `at` to the nearest of `points` (`None` when there are none).
pub fn nearest<'a>(points: impl IntoIterator<Item = &'a [f64; 2]>, at: [f64; 2], space: Space) -> Option<f64> {
    points.into_iter().map(|q| distance(at, *q, space)).reduce(f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_torus_centroid_does_not_depend_on_where_the_domain_is_cut_or_who_is_first() {
        let torus = Space::Torus { x0: 0.0, y0: 0.0, width: 100.0, height: 50.0 };
        // A swarm astride the seam at x = 0 (= 100): its centroid is on the seam.
        let positions = [[99.0, 10.0], [1.0, 12.0], [98.0, 11.0], [2.0, 11.0]];
        let working = [true; 4];
        let c = centroid(&positions, &working, torus).unwrap();
        assert!(c[0] < 1e-9 || c[0] > 100.0 - 1e-9, "{c:?}");
        assert!((c[1] - 11.0).abs() < 1e-9, "{c:?}");
        // The same swarm in another order, and shifted by a whole domain: the same point.
        let reordered = [positions[2], positions[3], positions[0], positions[1]];
        let c2 = centroid(&reordered, &working, torus).unwrap();
        assert!(distance(c, c2, torus) < 1e-9, "{c:?} {c2:?}");
        // The plane's mean of the same coordinates is on the far side of the domain.
        let plane = centroid(&positions, &working, Space::Plane).unwrap();
        assert_eq!(plane, [50.0, 11.0]);
        // Spread evenly around the torus, a swarm has no centroid; with no robot working
        // neither.
        let ring: Vec<[f64; 2]> = (0..4).map(|i| [25.0 * f64::from(i), 10.0]).collect();
        assert_eq!(centroid(&ring, &working, torus), None);
        assert_eq!(centroid(&positions, &[false; 4], torus), None);
        // Failed robots do not count.
        let c3 = centroid(&positions, &[true, true, false, false], torus).unwrap();
        assert!(distance(c3, [0.0, 11.0], torus) < 1e-9, "{c3:?}");
        let expected = (2.0 * 2f64.sqrt() + 4.0) / 4.0;
        assert!((spread(&positions, &working, torus, c).unwrap() - expected).abs() < 1e-9);
    }
}
