//! Static obstacles (model.md, "The real world"): circles and simple polygons that robots
//! avoid (a term of `V_avoid` each) and cannot enter (a move that would is stopped
//! where its path first meets the boundary).

/// One obstacle.
#[derive(Debug, Clone, PartialEq)]
pub enum Obstacle {
    /// A disc.
    Circle {
        /// Its centre.
        center: [f64; 2],
        /// Its radius, metres (> 0).
        radius_m: f64,
    },
    /// A simple polygon, closed implicitly, its vertices counter-clockwise (a
    /// clockwise list is reversed when read).
    Polygon {
        /// The vertices.
        points: Vec<[f64; 2]>,
    },
}

fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

fn norm(a: [f64; 2]) -> f64 {
    (a[0] * a[0] + a[1] * a[1]).sqrt()
}

fn unit(a: [f64; 2]) -> [f64; 2] {
    let n = norm(a);
    if n > 0.0 { [a[0] / n, a[1] / n] } else { [1.0, 0.0] }
}

/// Twice the signed area of a polygon (positive when counter-clockwise).
#[must_use]
pub fn signed_area2(points: &[[f64; 2]]) -> f64 {
    let n = points.len();
    (0..n).map(|i| cross(points[i], points[(i + 1) % n])).sum()
}

/// Whether two segments `a-b` and `c-d` meet (touching counts).
fn segments_meet(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> bool {
    let o = |p: [f64; 2], q: [f64; 2], r: [f64; 2]| cross(sub(q, p), sub(r, p));
    let on = |p: [f64; 2], q: [f64; 2], r: [f64; 2]| {
        r[0] >= p[0].min(q[0]) && r[0] <= p[0].max(q[0]) && r[1] >= p[1].min(q[1]) && r[1] <= p[1].max(q[1])
    };
    let (d1, d2, d3, d4) = (o(c, d, a), o(c, d, b), o(a, b, c), o(a, b, d));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0)) && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0)) {
        return true;
    }
    (d1 == 0.0 && on(c, d, a)) || (d2 == 0.0 && on(c, d, b)) || (d3 == 0.0 && on(a, b, c)) || (d4 == 0.0 && on(a, b, d))
}

/// Why a polygon is not simple, if it is not: fewer than 3 vertices, no area, or two
/// edges that are not neighbours meeting.
#[must_use]
pub fn polygon_problem(points: &[[f64; 2]]) -> Option<String> {
    let n = points.len();
    if n < 3 {
        return Some(format!("expected at least 3 points, found {n}"));
    }
    if signed_area2(points).abs() <= 0.0 {
        return Some("the points enclose no area".to_string());
    }
    if n > MAX_POLYGON_POINTS {
        return Some(format!("expected at most {MAX_POLYGON_POINTS} points, found {n}"));
    }
    // Edges by their least x; each is tested only against those whose x-ranges overlap
    // its own (a sweep along x), not against every other.
    let edge = |i: usize| (points[i], points[(i + 1) % n]);
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &j| {
        let (a, b) = (edge(i), edge(j));
        a.0[0].min(a.1[0]).total_cmp(&b.0[0].min(b.1[0]))
    });
    for (k, &i) in order.iter().enumerate() {
        let (a, b) = edge(i);
        let right = a[0].max(b[0]);
        for &j in &order[k + 1..] {
            let (c, d) = edge(j);
            if c[0].min(d[0]) > right {
                break;
            }
            let (lo, hi) = (i.min(j), i.max(j));
            let neighbours = hi == lo + 1 || (lo == 0 && hi == n - 1);
            if !neighbours && segments_meet(a, b, c, d) {
                return Some(format!("edges {lo} and {hi} cross or touch: expected a simple polygon"));
            }
        }
    }
    None
}

/// The most vertices a polygon obstacle may have (each robot tests every edge each step).
pub const MAX_POLYGON_POINTS: usize = 10_000;

impl Obstacle {
    /// A polygon with its vertices counter-clockwise.
    #[must_use]
    pub fn polygon(mut points: Vec<[f64; 2]>) -> Self {
        if signed_area2(&points) < 0.0 {
            points.reverse();
        }
        Obstacle::Polygon { points }
    }

    /// Whether `p` is strictly inside.
    #[must_use]
    pub fn contains(&self, p: [f64; 2]) -> bool {
        match self {
            Obstacle::Circle { center, radius_m } => {
                let d = sub(p, *center);
                dot(d, d) < radius_m * radius_m
            }
            Obstacle::Polygon { points } => {
                // Even-odd rule; a point on the boundary is not inside.
                if self.on_boundary(p) {
                    return false;
                }
                let n = points.len();
                let mut inside = false;
                for i in 0..n {
                    let (a, b) = (points[i], points[(i + 1) % n]);
                    if (a[1] > p[1]) != (b[1] > p[1]) {
                        let x = a[0] + (p[1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1]);
                        if p[0] < x {
                            inside = !inside;
                        }
                    }
                }
                inside
            }
        }
    }

    fn on_boundary(&self, p: [f64; 2]) -> bool {
        match self {
            Obstacle::Circle { .. } => false,
            Obstacle::Polygon { points } => (0..points.len()).any(|i| {
                let (a, b) = (points[i], points[(i + 1) % points.len()]);
                cross(sub(b, a), sub(p, a)) == 0.0
                    && p[0] >= a[0].min(b[0])
                    && p[0] <= a[0].max(b[0])
                    && p[1] >= a[1].min(b[1])
                    && p[1] <= a[1].max(b[1])
            }),
        }
    }

    /// The nearest boundary point to `p` and the outward normal there (at a polygon's
    /// vertex, the bisector of its two edges' normals).
    #[must_use]
    pub fn nearest(&self, p: [f64; 2]) -> ([f64; 2], [f64; 2]) {
        match self {
            Obstacle::Circle { center, radius_m } => {
                let n = unit(sub(p, *center));
                ([center[0] + radius_m * n[0], center[1] + radius_m * n[1]], n)
            }
            Obstacle::Polygon { points } => {
                let k = points.len();
                // Counter-clockwise: the outward normal of edge a -> b is (dy, -dx) / |ab|.
                let normal = |i: usize| {
                    let e = sub(points[(i + 1) % k], points[i]);
                    unit([e[1], -e[0]])
                };
                let mut best = (f64::INFINITY, [0.0; 2], [1.0, 0.0]);
                for i in 0..k {
                    let (a, b) = (points[i], points[(i + 1) % k]);
                    let e = sub(b, a);
                    let t = (dot(sub(p, a), e) / dot(e, e)).clamp(0.0, 1.0);
                    let q = [a[0] + t * e[0], a[1] + t * e[1]];
                    let d = norm(sub(p, q));
                    if d < best.0 {
                        let n = if t <= 0.0 {
                            unit(sub_neg(normal((i + k - 1) % k), normal(i)))
                        } else if t >= 1.0 {
                            unit(sub_neg(normal(i), normal((i + 1) % k)))
                        } else {
                            normal(i)
                        };
                        best = (d, q, n);
                    }
                }
                (best.1, best.2)
            }
        }
    }

    /// Where on the straight path `from -> to` (as a fraction `t` of it) the path first
    /// enters the obstacle, if it does; `from` is outside (or on the boundary).
    #[must_use]
    pub fn entry(&self, from: [f64; 2], to: [f64; 2]) -> Option<f64> {
        let s = sub(to, from);
        if s == [0.0, 0.0] {
            return None;
        }
        match self {
            Obstacle::Circle { center, radius_m } => {
                let f = sub(from, *center);
                let (a, b, c) = (dot(s, s), 2.0 * dot(s, f), dot(f, f) - radius_m * radius_m);
                let disc = b * b - 4.0 * a * c;
                if disc <= 0.0 {
                    return None;
                }
                let root = disc.sqrt();
                let (t1, t2) = ((-b - root) / (2.0 * a), (-b + root) / (2.0 * a));
                // The interior along the path is (t1, t2).
                (t1 < 1.0 && t2 > 0.0).then_some(t1.max(0.0))
            }
            Obstacle::Polygon { points } => {
                // A path whose box misses the polygon's box meets no edge and has no
                // point inside (the full test below finds the same: none).
                let [lo, hi] = bounds(points);
                if from[0].max(to[0]) < lo[0]
                    || from[0].min(to[0]) > hi[0]
                    || from[1].max(to[1]) < lo[1]
                    || from[1].min(to[1]) > hi[1]
                {
                    return None;
                }
                self.polygon_entry(points, from, s)
            }
        }
    }

    /// [`Obstacle::entry`] of a polygon, every edge tested.
    fn polygon_entry(&self, points: &[[f64; 2]], from: [f64; 2], s: [f64; 2]) -> Option<f64> {
        let k = points.len();
        let mut ts = vec![0.0, 1.0];
        for i in 0..k {
            let (a, b) = (points[i], points[(i + 1) % k]);
            let e = sub(b, a);
            let den = cross(s, e);
            if den != 0.0 {
                let w = sub(a, from);
                let (t, u) = (cross(w, e) / den, cross(w, s) / den);
                if (0.0..=1.0).contains(&t) && (0.0..=1.0).contains(&u) {
                    ts.push(t);
                }
            }
        }
        ts.sort_by(f64::total_cmp);
        ts.windows(2).find_map(|w| {
            let m = 0.5 * (w[0] + w[1]);
            (w[1] > w[0] && self.contains([from[0] + m * s[0], from[1] + m * s[1]])).then_some(w[0])
        })
    }

    /// The obstacle's term of `V_avoid` at `p` (model.md): `(R_a / d)^4 n` when the
    /// nearest boundary point `q` is closer than `R_a`, with `d = max(|p - q|, 1e-9 R_a)`
    /// and `n` the unit vector from `q` to `p` (the outward normal within `1e-9 R_a`).
    #[must_use]
    pub fn avoidance(&self, p: [f64; 2], avoid_range_m: f64) -> Option<[f64; 2]> {
        if self.far_from(p, avoid_range_m) {
            return None;
        }
        self.avoidance_near(p, avoid_range_m)
    }

    /// Whether `p` is farther than `range` from the boundary by its box alone (a
    /// polygon's; a circle is never ruled out this way).
    fn far_from(&self, p: [f64; 2], range: f64) -> bool {
        if let Obstacle::Polygon { points } = self {
            // The boundary lies in the polygon's box: a robot farther from the box than
            // `R_a`, with a margin far above the rounding of the distance below, has no
            // term (the full test below finds the same).
            let [lo, hi] = bounds(points);
            let (dx, dy) = ((lo[0] - p[0]).max(p[0] - hi[0]).max(0.0), (lo[1] - p[1]).max(p[1] - hi[1]).max(0.0));
            let margin = 1e-6 * (range + p[0].abs() + p[1].abs());
            let far = range + margin;
            return dx * dx + dy * dy > far * far;
        }
        false
    }

    /// [`Obstacle::avoidance`] from the nearest boundary point.
    fn avoidance_near(&self, p: [f64; 2], avoid_range_m: f64) -> Option<[f64; 2]> {
        let (q, normal) = self.nearest(p);
        let away = sub(p, q);
        let dist = norm(away);
        if dist >= avoid_range_m {
            return None;
        }
        let floor = 1e-9 * avoid_range_m;
        let (d, n) = if dist < floor { (floor, normal) } else { (dist, [away[0] / dist, away[1] / dist]) };
        let r = avoid_range_m / d;
        let r2 = r * r;
        let w = r2 * r2;
        Some([w * n[0], w * n[1]])
    }
}

/// The least and greatest corners of the box around `points`.
fn bounds(points: &[[f64; 2]]) -> [[f64; 2]; 2] {
    let mut b = [[f64::INFINITY; 2], [f64::NEG_INFINITY; 2]];
    for p in points {
        b = [[b[0][0].min(p[0]), b[0][1].min(p[1])], [b[1][0].max(p[0]), b[1][1].max(p[1])]];
    }
    b
}

/// `a + b`, for the bisector of two normals.
fn sub_neg(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] + b[0], a[1] + b[1]]
}

/// The move `from -> to` stopped at the first obstacle its path enters: the point where
/// it stops, taken on the outside within rounding, or `None` when no obstacle is in
/// the way.
#[must_use]
pub fn stop(obstacles: &[Obstacle], from: [f64; 2], to: [f64; 2]) -> Option<[f64; 2]> {
    let t = obstacles.iter().filter_map(|o| o.entry(from, to)).reduce(f64::min)?;
    let s = sub(to, from);
    let at = |t: f64| [from[0] + t * s[0], from[1] + t * s[1]];
    let inside = |p: [f64; 2]| obstacles.iter().any(|o| o.contains(p));
    let mut p = at(t);
    if inside(p) {
        // Rounding put the boundary point inside: back along the path to the last
        // point outside (bisection between the start, outside, and `t`).
        let (mut lo, mut hi) = (0.0, t);
        for _ in 0..80 {
            let mid = 0.5 * (lo + hi);
            if inside(at(mid)) { hi = mid } else { lo = mid }
        }
        p = at(lo);
    }
    Some(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> Obstacle {
        Obstacle::polygon(vec![[0.0, 0.0], [0.0, 2.0], [2.0, 2.0], [2.0, 0.0]])
    }

    #[test]
    fn a_clockwise_polygon_is_turned_and_simple_polygons_are_told_apart() {
        let Obstacle::Polygon { points } = square() else { unreachable!() };
        assert!(signed_area2(&points) > 0.0);
        assert_eq!(polygon_problem(&points), None);
        let bow_tie = [[0.0, 0.0], [4.0, 4.0], [4.0, 0.0], [0.0, 2.0]];
        assert!(polygon_problem(&bow_tie).unwrap().contains("cross"));
        assert!(polygon_problem(&[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]).unwrap().contains("no area"));
        assert!(polygon_problem(&[[0.0, 0.0], [1.0, 1.0]]).is_some());
    }

    #[test]
    fn insides_nearest_points_and_normals() {
        let c = Obstacle::Circle { center: [0.0, 0.0], radius_m: 1.0 };
        assert!(c.contains([0.5, 0.5]) && !c.contains([1.0, 0.0]) && !c.contains([0.8, 0.8]));
        assert_eq!(c.nearest([3.0, 0.0]), ([1.0, 0.0], [1.0, 0.0]));
        let s = square();
        assert!(s.contains([1.0, 1.0]) && !s.contains([2.0, 1.0]) && !s.contains([3.0, 1.0]));
        assert_eq!(s.nearest([3.0, 1.0]), ([2.0, 1.0], [1.0, 0.0]));
        assert_eq!(s.nearest([1.0, -5.0]), ([1.0, 0.0], [0.0, -1.0]));
        // At a vertex, the bisector of the two edges' normals.
        let (q, n) = s.nearest([3.0, 3.0]);
        assert_eq!(q, [2.0, 2.0]);
        let h = std::f64::consts::FRAC_1_SQRT_2;
        assert!((n[0] - h).abs() < 1e-15 && (n[1] - h).abs() < 1e-15, "{n:?}");
    }

    #[test]
    fn the_avoidance_term_is_the_robots_law_from_the_boundary() {
        let c = Obstacle::Circle { center: [0.0, 0.0], radius_m: 1.0 };
        // 1 m from the boundary with R_a = 2: (2 / 1)^4 = 16, pointing away.
        assert_eq!(c.avoidance([2.0, 0.0], 2.0), Some([16.0, 0.0]));
        assert_eq!(c.avoidance([3.5, 0.0], 2.0), None);
        // On the boundary: d = 1e-9 R_a, along the outward normal.
        let on = c.avoidance([0.0, 1.0], 2.0).unwrap();
        assert_eq!(on[0], 0.0);
        assert!((on[1] - 1e36).abs() < 1e22, "{on:?}");
    }

    #[test]
    fn the_box_rules_out_only_what_the_full_tests_rule_out() {
        let shapes = [square(), Obstacle::polygon(vec![[250.0, 250.0], [251.0, 250.0], [251.0, 251.0]])];
        let mut x = 0.31_f64;
        let mut next = || {
            x = (x * 9301.0 + 0.49297).fract();
            x
        };
        let (mut near, mut entered) = (0, 0);
        for o in &shapes {
            let Obstacle::Polygon { points } = o else { unreachable!() };
            let [lo, hi] = bounds(points);
            for _ in 0..20_000 {
                // Points around the box, out to twice the range past it.
                let (range, r) = (0.5 + 2.0 * next(), 3.0);
                let p =
                    [lo[0] - r + (hi[0] - lo[0] + 2.0 * r) * next(), lo[1] - r + (hi[1] - lo[1] + 2.0 * r) * next()];
                let full = o.avoidance_near(p, range);
                assert_eq!(o.avoidance(p, range), full, "{p:?} {range}");
                near += usize::from(full.is_some());
                if o.contains(p) {
                    continue;
                }
                let to = [p[0] + 4.0 * (next() - 0.5), p[1] + 4.0 * (next() - 0.5)];
                let whole = o.polygon_entry(points, p, sub(to, p));
                assert_eq!(o.entry(p, to), whole, "{p:?} -> {to:?}");
                entered += usize::from(whole.is_some());
            }
        }
        assert!(near > 1000 && entered > 100, "both tests were met near the boundary: {near} {entered}");
    }

    #[test]
    fn a_move_into_an_obstacle_stops_outside_at_its_boundary() {
        let obstacles = [Obstacle::Circle { center: [0.0, 0.0], radius_m: 1.0 }, square()];
        assert_eq!(stop(&obstacles[..1], [-3.0, 0.0], [-2.0, 0.0]), None, "short of it");
        let p = stop(&obstacles[..1], [-3.0, 0.0], [3.0, 0.0]).unwrap();
        assert!((p[0] + 1.0).abs() < 1e-12 && p[1] == 0.0 && !obstacles[0].contains(p), "{p:?}");
        // A path that grazes the circle passes; one through the square's corner stops.
        assert_eq!(stop(&obstacles[..1], [-3.0, 1.0], [3.0, 1.0]), None);
        let p = stop(&obstacles[1..], [3.0, 1.0], [1.0, 1.0]).unwrap();
        assert_eq!(p, [2.0, 1.0]);
        // Leaving from the boundary is free; pressing on from it is not.
        assert_eq!(stop(&obstacles[1..], [2.0, 1.0], [3.0, 1.0]), None);
        assert_eq!(stop(&obstacles[1..], [2.0, 1.0], [1.5, 1.0]), Some([2.0, 1.0]));
        // Many random moves never end inside.
        let mut x = 0.123_f64;
        let mut next = || {
            x = (x * 9301.0 + 0.49297).fract();
            x
        };
        for _ in 0..20_000 {
            let from = [-4.0 + 8.0 * next(), -4.0 + 8.0 * next()];
            if obstacles.iter().any(|o| o.contains(from)) {
                continue;
            }
            let to = [from[0] + 6.0 * next() - 3.0, from[1] + 6.0 * next() - 3.0];
            let end = stop(&obstacles, from, to).unwrap_or(to);
            assert!(!obstacles.iter().any(|o| o.contains(end)), "{from:?} -> {to:?} ended at {end:?}");
        }
    }
}
