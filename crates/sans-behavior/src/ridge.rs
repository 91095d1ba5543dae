use sans_config::{ConfigError, TableReader};

use crate::behavior::{Behavior, Decide, Describe, Feature, Goal, Needs, SwarmView, Weighting, gradient_sum};
use crate::fit::{self, dot, left, unit};

/// The states of a ridge (or trench) follower, for recordings (SCUSANS's codes).
pub mod state {
    /// On the crest: moving along it.
    pub const ON: i32 = 1;
    /// Not on a ridge: climbing.
    pub const OFF: i32 = 2;
    /// Right of the crest (looking along the way it goes): shifting left.
    pub const OFF_RIGHT: i32 = 3;
    /// Left of the crest: shifting right.
    pub const OFF_LEFT: i32 = 4;
    /// Too few robots in range to tell: heading for the highest of them.
    pub const TOO_FEW: i32 = 5;
}

/// How a follower tells it is on a ridge (docs/primitives.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Law {
    /// The local quadratic fit: across the direction of most negative curvature, step
    /// to the crest; along the other, follow it.
    Hessian,
    /// After SCUSANS's `SwarmSimFollowRidge`: a line from the highest robot in range to
    /// the farthest with little drop, and a straight-line fit of the readings against
    /// the distance from it on either side.
    Test,
}

/// Which way along the crest a follower goes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Direction {
    /// The way the robot's last bearing points (it keeps going).
    Bearing,
    /// Up the crest (toward the peak it leads to).
    Uphill,
    /// Down it.
    Downhill,
    /// The way that makes an acute angle with this world-frame vector.
    Toward([f64; 2]),
}

/// Find and follow a ridge (`sign = 1`) or a trench (`sign = -1`: a ridge of `-s`).
#[derive(Debug, Clone, Copy)]
pub struct Ridge {
    /// `1` for a ridge, `-1` for a trench.
    pub sign: f64,
    /// How the crest is told.
    pub law: Law,
    /// The half-width, metres, counted as on the crest.
    pub buffer: f64,
    /// The fewest robots in range (the robot included) to judge by; fewer: head for the
    /// highest.
    pub min_robots: usize,
    /// Which way along.
    pub direction: Direction,
}

/// `v` or `-v`, whichever points the way `direction` asks, given the robot's last
/// bearing `bearing` and the uphill direction `up`.
pub(crate) fn oriented(v: [f64; 2], direction: Direction, bearing: Option<[f64; 2]>, up: [f64; 2]) -> [f64; 2] {
    let reference = match direction {
        Direction::Bearing => bearing.unwrap_or(v),
        Direction::Uphill => up,
        Direction::Downhill => [-up[0], -up[1]],
        Direction::Toward(w) => w,
    };
    if dot(v, reference) < 0.0 { [-v[0], -v[1]] } else { v }
}

/// Robot `i`'s last bearing, when the view has one.
pub(crate) fn bearing(i: usize, view: &SwarmView<'_>) -> Option<[f64; 2]> {
    view.bearings.get(i).copied()
}

/// Moving `toward` the crest, right or left of the way `along` the robot goes.
fn shift(toward: [f64; 2], along: [f64; 2]) -> ([f64; 2], i32) {
    let crest_on_the_right = along[0] * toward[1] - along[1] * toward[0] < 0.0;
    (toward, if crest_on_the_right { state::OFF_LEFT } else { state::OFF_RIGHT })
}

/// The slope and the R^2 of the straight-line fit of `f` against `y`.
fn line_fit(points: &[(f64, f64)]) -> Option<(f64, f64)> {
    let n = points.len() as f64;
    if points.len() < 2 {
        return None;
    }
    let (my, mf) = points.iter().fold((0.0, 0.0), |(a, b), (y, f)| (a + y / n, b + f / n));
    let (mut syy, mut sff, mut syf) = (0.0, 0.0, 0.0);
    for (y, f) in points {
        syy += (y - my) * (y - my);
        sff += (f - mf) * (f - mf);
        syf += (y - my) * (f - mf);
    }
    if syy <= 0.0 {
        return None;
    }
    let r2 = if sff > 0.0 { syf * syf / (syy * sff) } else { 0.0 };
    Some((syf / syy, r2))
}

impl Ridge {
    /// The vector and the state of robot `i`.
    fn decide(&self, i: usize, view: &SwarmView<'_>) -> ([f64; 2], i32) {
        let s = self.sign;
        let mut points = fit::neighbourhood(i, view);
        for p in &mut points {
            p.1 *= s;
        }
        let g = gradient_sum(i, view);
        let up = [s * g[0], s * g[1]];
        let top = points.iter().enumerate().max_by(|a, b| a.1.1.total_cmp(&b.1.1).then(b.0.cmp(&a.0))).map(|t| t.0);
        let toward_top = || (unit(points[top.unwrap_or(0)].0).unwrap_or([0.0, 0.0]), state::TOO_FEW);
        if points.len() < self.min_robots {
            return toward_top();
        }
        match self.law {
            Law::Hessian => {
                let Some(q) = fit::quadratic(&points) else { return toward_top() };
                let (l1, e1, l2, e2) = fit::principal(q.hessian);
                if !(l1 < 0.0 && -l1 > sans_field::features::CREST_RATIO * l2.abs()) {
                    return (q.gradient, state::OFF);
                }
                let offset = -dot(q.gradient, e1) / l1;
                let along = oriented(e2, self.direction, bearing(i, view), up);
                if offset.abs() <= self.buffer {
                    let k = offset / self.buffer.max(f64::MIN_POSITIVE);
                    ([along[0] + k * e1[0], along[1] + k * e1[1]], state::ON)
                } else {
                    shift([offset.signum() * e1[0], offset.signum() * e1[1]], along)
                }
            }
            Law::Test => self.test(&points, top.unwrap_or(0), i, view, up),
        }
    }

    /// SCUSANS's test, from robot `i`'s neighbourhood `points` (readings times `sign`).
    fn test(
        &self,
        points: &[([f64; 2], f64)],
        top: usize,
        i: usize,
        view: &SwarmView<'_>,
        up: [f64; 2],
    ) -> ([f64; 2], i32) {
        let (lo, hi) = points.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.1), b.max(p.1)));
        let least_drop = 0.1 * (hi - lo);
        let (pt, ft) = points[top];
        // The ridge robot: farthest from the top for the least drop.
        let candidate = points
            .iter()
            .enumerate()
            .filter(|(j, p)| *j != top && ft - p.1 >= least_drop && ft - p.1 > 0.0)
            .map(|(j, p)| {
                let d = [p.0[0] - pt[0], p.0[1] - pt[1]];
                (j, dot(d, d) / (ft - p.1))
            })
            .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0)));
        let climb = (up, state::OFF);
        let Some((r, _)) = candidate else { return climb };
        let Some(u) = unit([points[r].0[0] - pt[0], points[r].0[1] - pt[1]]) else { return climb };
        let along = oriented(u, self.direction, bearing(i, view), up);
        let n = left(along);
        let lateral: Vec<(f64, f64)> = points.iter().map(|(d, f)| (dot([d[0] - pt[0], d[1] - pt[1]], n), *f)).collect();
        // Each side's fit includes the robots on the line (SCUSANS's `>= 0`).
        let on_left: Vec<(f64, f64)> = lateral.iter().copied().filter(|(y, _)| *y >= 0.0).collect();
        let on_right: Vec<(f64, f64)> = lateral.iter().copied().filter(|(y, _)| *y <= 0.0).collect();
        let count = |side: &[(f64, f64)]| side.iter().filter(|(y, _)| *y != 0.0).count();
        let per_side = (points.len() / 4).max(2);
        let (to_left, to_right) = ((n, state::OFF_RIGHT), ([-n[0], -n[1]], state::OFF_LEFT));
        if count(&on_right) < per_side {
            return to_right;
        }
        if count(&on_left) < per_side {
            return to_left;
        }
        let (Some((sl, r2l)), Some((sr, r2r))) = (line_fit(&on_left), line_fit(&on_right)) else { return climb };
        // A crest: the readings fall away from the line on both sides.
        if !(sl < 0.0 && sr > 0.0) {
            return climb;
        }
        match (r2l >= 0.5, r2r >= 0.5) {
            (true, true) => (along, state::ON),
            (false, true) => to_left,
            (true, false) => to_right,
            (false, false) => climb,
        }
    }
}

impl Decide for Ridge {
    fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2] {
        self.decide(i, view).0
    }

    fn decision(&self, i: usize, view: &SwarmView<'_>, weighting: Weighting) -> ([f64; 2], Option<i32>) {
        fit::weighted_with_state(self.decide(i, view), weighting)
    }
}

impl Describe for Ridge {
    fn needs(&self) -> Needs {
        Needs::UNIT_VECTORS | Needs::STATES
    }

    fn goal(&self) -> Goal {
        Goal::Feature { feature: if self.sign > 0.0 { Feature::Ridge } else { Feature::Trench }, buffer: self.buffer }
    }
}

/// The keys a ridge and a trench share: `law` ("hessian" or "test", default
/// "hessian"), `buffer` (metres, default 5), `min_robots` (at least 6, default 6),
/// `direction` ("uphill", "downhill", "bearing" or a vector `[x, y]`, default "uphill").
pub(crate) fn read(r: &mut TableReader<'_>, sign: f64) -> Result<Ridge, ConfigError> {
    let law = match r.choice("law", &["hessian", "test"], "hessian")? {
        "hessian" => Law::Hessian,
        _ => Law::Test,
    };
    let buffer = r.positive("buffer", Some(5.0))?;
    let min_robots = r.count("min_robots", fit::MIN_ROBOTS as i64, Some(fit::MIN_ROBOTS as i64))? as usize;
    let direction = read_direction(r)?;
    Ok(Ridge { sign, law, buffer, min_robots, direction })
}

/// `direction`: "uphill" (default), "downhill", "bearing", or a vector `[x, y]`.
pub(crate) fn read_direction(r: &mut TableReader<'_>) -> Result<Direction, ConfigError> {
    if matches!(r.raw_value("direction"), Some(v) if v.is_array()) {
        let w = r.req_array::<2>("direction")?;
        if w[0].hypot(w[1]) == 0.0 {
            return Err(r.error("direction", "expected a vector [x, y] that is not zero"));
        }
        return Ok(Direction::Toward(w));
    }
    Ok(match r.choice("direction", &["uphill", "downhill", "bearing"], "uphill")? {
        "bearing" => Direction::Bearing,
        "uphill" => Direction::Uphill,
        _ => Direction::Downhill,
    })
}

/// `kind = "ridge"`: `law`, `buffer`, `min_robots`, `direction` (docs/primitives.md).
pub fn build(r: &mut TableReader<'_>, _: Weighting) -> Result<Box<dyn Behavior>, ConfigError> {
    Ok(Box::new(read(r, 1.0)?))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Neighbors;
    use crate::behavior::testing::view;

    /// Robots on a 3 x 3 grid, 2 m apart, centred at `(0, y0)`, reading the ridge
    /// `s = 10 + x / 2 - y^2` (its crest the x axis, rising east).
    fn grid(y0: f64) -> (Vec<[f64; 2]>, Vec<f64>) {
        let p: Vec<[f64; 2]> =
            (0..9usize).map(|k| [2.0 * (k % 3) as f64 - 2.0, y0 + 2.0 * (k / 3) as f64 - 2.0]).collect();
        let s = p.iter().map(|q| 10.0 + 0.5 * q[0] - q[1] * q[1]).collect();
        (p, s)
    }

    #[test]
    fn on_the_crest_a_follower_goes_along_it_and_off_it_steps_back() {
        let all = Neighbors::all_pairs(9);
        for law in [Law::Hessian, Law::Test] {
            let ridge = Ridge { sign: 1.0, law, buffer: 1.0, min_robots: 6, direction: Direction::Bearing };
            let (p, s) = grid(0.0);
            let v = view(&p, &s, &all, 1.0);
            // The centre robot (4) on the crest: along x, the way its bearing (east) points.
            let (d, st) = ridge.decide(4, &v);
            assert_eq!(st, state::ON, "{law:?}");
            assert!(d[0] > 0.9 && d[1].abs() < 1e-9, "{law:?}: {d:?}");
            // Asked to go downhill, it goes west.
            let down = Ridge { direction: Direction::Downhill, ..ridge };
            assert!(down.decide(4, &v).0[0] < -0.9);
            // The whole swarm above the crest (y in 4..8): every robot heads down to it.
            let (p, s) = grid(6.0);
            let v = view(&p, &s, &all, 1.0);
            let (d, st) = ridge.decide(4, &v);
            if law == Law::Hessian {
                assert!(d[1] < 0.0 && d[0].abs() < 1e-9, "{d:?}");
                assert_eq!(st, state::OFF_LEFT, "going east, the crest is on the right");
            } else {
                assert!(d[1] < 0.0, "{law:?}: {d:?} {st}");
            }
        }
    }

    #[test]
    fn a_trench_is_a_ridge_of_the_negated_field() {
        let all = Neighbors::all_pairs(9);
        let (p, s) = grid(0.0);
        let negated: Vec<f64> = s.iter().map(|x| -x).collect();
        let ridge = Ridge { sign: 1.0, law: Law::Hessian, buffer: 1.0, min_robots: 6, direction: Direction::Bearing };
        let trench = Ridge { sign: -1.0, ..ridge };
        for i in 0..9 {
            assert_eq!(ridge.decide(i, &view(&p, &s, &all, 1.0)), trench.decide(i, &view(&p, &negated, &all, 1.0)));
        }
        // Too few robots: head for the highest of them.
        let few = Neighbors::from_lists(&[vec![1], vec![0]]);
        let (d, st) = ridge.decide(0, &view(&[[0.0, 0.0], [3.0, 0.0]], &[1.0, 2.0], &few, 1.0));
        assert_eq!((d, st), ([1.0, 0.0], state::TOO_FEW));
    }
}
