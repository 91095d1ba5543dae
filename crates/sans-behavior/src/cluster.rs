//! `cluster`: the cluster-space baseline (docs/swarm-vs-cluster.md), a three-robot
//! controller after Kitts et al. 2018 for extrema finding and contour following.
//!
//! The three robots are one cluster, described by six cluster variables
//! `c = (x_c, y_c, theta_c, p, q, beta)`:
//!
//! - `(x_c, y_c)`, the centroid;
//! - `theta_c = atan2(y_1 - y_c, x_1 - x_c)`, the direction from the centroid to robot 1;
//! - `p = |r_2 - r_1|` and `q = |r_3 - r_1|`;
//! - `beta`, the angle at robot 1 from `r_2 - r_1` to `r_3 - r_1`.
//!
//! The controller commands the cluster, not the robots:
//!
//! - the centroid moves at `V_c` up (or down) the gradient the plane through the three
//!   readings gives, or along the contour, steered back toward it;
//! - the orientation is held (`theta_c' = 0`);
//! - the shape is driven to its set point (`p' = k_s (p* - p)`, and likewise `q` and
//!   `beta`).
//!
//! The robots' velocities are then `r' = J^-1 c'`, where `J = dc/dr` is the 6 x 6
//! Jacobian. Every member computes the same cluster command from what it hears and
//! moves on its own two rows.
//!
//! The commands are velocities in m/s, so a cluster scenario sets `swarm.command =
//! "velocity"` (the robot moves at `min(|V|, M_v)`) and `swarm.avoid_gain = 0`: the
//! shape keeps the robots apart.

use nalgebra::{SMatrix, SVector};
use sans_config::{ConfigError, TableReader};

use crate::behavior::{Behavior, Decide, Describe, Goal, SwarmFacts, SwarmView, Weighting};
use crate::contour::Turn;
use crate::fit;

/// What the cluster seeks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Task {
    /// Up the gradient.
    Maximum,
    /// Down it.
    Minimum,
    /// Along the contour `value` (`buffer` is what the metrics count as on it).
    Contour {
        /// `c`.
        value: f64,
        /// `b`, for the metrics.
        buffer: f64,
        /// Which way along it.
        turn: Turn,
        /// `k_c`: how hard the heading turns toward the contour, per field unit.
        gain: f64,
    },
}

/// The three-robot cluster controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cluster {
    /// What it seeks.
    pub task: Task,
    /// The robot numbers of robots 1, 2 and 3.
    pub members: [u32; 3],
    /// `V_c`, the centroid's speed, m/s.
    pub speed_mps: f64,
    /// The shape's set point `(p*, q*, beta*)`: metres, metres, radians.
    pub shape: [f64; 3],
    /// `k_s`, 1/s.
    pub shape_gain: f64,
}

/// The cluster variables of three positions.
#[must_use]
pub fn variables(r: [[f64; 2]; 3]) -> [f64; 6] {
    let c = [(r[0][0] + r[1][0] + r[2][0]) / 3.0, (r[0][1] + r[1][1] + r[2][1]) / 3.0];
    let a = [r[1][0] - r[0][0], r[1][1] - r[0][1]];
    let b = [r[2][0] - r[0][0], r[2][1] - r[0][1]];
    let theta = libm::atan2(r[0][1] - c[1], r[0][0] - c[0]);
    let beta = libm::atan2(a[0] * b[1] - a[1] * b[0], a[0] * b[0] + a[1] * b[1]);
    [c[0], c[1], theta, a[0].hypot(a[1]), b[0].hypot(b[1]), beta]
}

/// `J = dc/dr`: row `k` is cluster variable `k`, columns `(x_1, y_1, x_2, y_2, x_3, y_3)`.
#[must_use]
pub fn jacobian(r: [[f64; 2]; 3]) -> SMatrix<f64, 6, 6> {
    let mut j = SMatrix::<f64, 6, 6>::zeros();
    let third = 1.0 / 3.0;
    for m in 0..3 {
        j[(0, 2 * m)] = third;
        j[(1, 2 * m + 1)] = third;
    }
    // theta_c: the angle of e = r_1 - r_c = (2 r_1 - r_2 - r_3) / 3.
    let e = [(2.0 * r[0][0] - r[1][0] - r[2][0]) / 3.0, (2.0 * r[0][1] - r[1][1] - r[2][1]) / 3.0];
    let e2 = e[0] * e[0] + e[1] * e[1];
    for (m, w) in [(0, 2.0 * third), (1, -third), (2, -third)] {
        j[(2, 2 * m)] = -e[1] / e2 * w;
        j[(2, 2 * m + 1)] = e[0] / e2 * w;
    }
    // p = |a|, q = |b|, with a = r_2 - r_1, b = r_3 - r_1.
    let a = [r[1][0] - r[0][0], r[1][1] - r[0][1]];
    let b = [r[2][0] - r[0][0], r[2][1] - r[0][1]];
    let (p, q) = (a[0].hypot(a[1]), b[0].hypot(b[1]));
    for k in 0..2 {
        j[(3, 2 + k)] = a[k] / p;
        j[(3, k)] = -a[k] / p;
        j[(4, 4 + k)] = b[k] / q;
        j[(4, k)] = -b[k] / q;
    }
    // beta = angle(b) - angle(a); d angle(v) / dv = (-v_y, v_x) / |v|^2.
    let da = [-a[1] / (p * p), a[0] / (p * p)];
    let db = [-b[1] / (q * q), b[0] / (q * q)];
    for k in 0..2 {
        j[(5, 2 + k)] = -da[k];
        j[(5, 4 + k)] = db[k];
        j[(5, k)] = da[k] - db[k];
    }
    j
}

/// `a - b` wrapped into `(-pi, pi]`.
fn angle_difference(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(std::f64::consts::TAU);
    if d > std::f64::consts::PI { d - std::f64::consts::TAU } else { d }
}

/// What one member knows of the cluster: the members' positions, as member 1, 2, 3 (its
/// own exact, the others' as heard) and readings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Seen {
    /// Which member the robot deciding is (0, 1 or 2).
    pub me: usize,
    /// The members' positions.
    pub positions: [[f64; 2]; 3],
    /// The members' readings.
    pub readings: [f64; 3],
}

impl Cluster {
    /// What robot `i` knows of its cluster; `None` when it is not a member or does not
    /// hear both others.
    #[must_use]
    pub fn seen(&self, i: usize, view: &SwarmView<'_>) -> Option<Seen> {
        let me = self.members.iter().position(|&m| m == view.robot(i))?;
        let mut positions = [[0.0; 2]; 3];
        let mut readings = [0.0; 3];
        let mut found = [false; 3];
        let at = view.positions[i];
        positions[me] = at;
        readings[me] = view.readings[i];
        found[me] = true;
        let heard = view.heard_readings();
        for n in view.neighbors_of(i) {
            let j = n.index as usize;
            if let Some(m) = self.members.iter().position(|&m| m == view.robot(j)) {
                // The neighbour's position as this robot hears it (a minimum image on a
                // torus): its own position plus the offset.
                positions[m] = [at[0] + n.distance_m * n.unit[0], at[1] + n.distance_m * n.unit[1]];
                readings[m] = heard[j];
                found[m] = true;
            }
        }
        found.iter().all(|f| *f).then_some(Seen { me, positions, readings })
    }

    /// The cluster's gradient estimate: the plane through the three readings
    /// ([`fit::plane`] on the members' offsets from the centroid).
    #[must_use]
    pub fn gradient(seen: &Seen) -> Option<[f64; 2]> {
        Self::gradient_about(seen, variables(seen.positions))
    }

    /// [`Cluster::gradient`] with the cluster variables `c` already computed.
    fn gradient_about(seen: &Seen, c: [f64; 6]) -> Option<[f64; 2]> {
        let points: Vec<([f64; 2], f64)> =
            seen.positions.iter().zip(seen.readings).map(|(p, s)| ([p[0] - c[0], p[1] - c[1]], s)).collect();
        fit::plane(&points)
    }

    /// The commanded cluster velocities `c'`.
    #[must_use]
    pub fn command(&self, seen: &Seen) -> [f64; 6] {
        let c = variables(seen.positions);
        let mut out = [0.0; 6];
        if let Some(u) = Self::gradient_about(seen, c).and_then(fit::unit) {
            let heading = match self.task {
                Task::Maximum => Some(u),
                Task::Minimum => Some([-u[0], -u[1]]),
                Task::Contour { value, turn, gain, .. } => {
                    let along = match turn {
                        Turn::Left => [-u[1], u[0]],
                        Turn::Right => [u[1], -u[0]],
                    };
                    // The plane's value at the centroid is the readings' mean.
                    let level = seen.readings.iter().sum::<f64>() / 3.0;
                    let e = gain * (value - level);
                    fit::unit([along[0] + e * u[0], along[1] + e * u[1]])
                }
            };
            if let Some(h) = heading {
                out[0] = self.speed_mps * h[0];
                out[1] = self.speed_mps * h[1];
            }
        }
        out[3] = self.shape_gain * (self.shape[0] - c[3]);
        out[4] = self.shape_gain * (self.shape[1] - c[4]);
        out[5] = self.shape_gain * angle_difference(self.shape[2], c[5]);
        out
    }

    /// Every member's velocity `r' = J^-1 c'`, or `None` where `J` is singular (robot 1
    /// on the centroid, or two robots on one spot). Three on a line have no plane, so
    /// the centroid gets no command, but the shape law still acts.
    #[must_use]
    pub fn velocities(&self, seen: &Seen) -> Option<[[f64; 2]; 3]> {
        let j = jacobian(seen.positions);
        if !j.iter().all(|v| v.is_finite()) {
            return None;
        }
        let v = j.lu().solve(&SVector::<f64, 6>::from(self.command(seen)))?;
        let out = [[v[0], v[1]], [v[2], v[3]], [v[4], v[5]]];
        out.iter().flatten().all(|x| x.is_finite()).then_some(out)
    }
}

impl Decide for Cluster {
    fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2] {
        let Some(seen) = self.seen(i, view) else { return [0.0, 0.0] };
        self.velocities(&seen).map_or([0.0, 0.0], |v| v[seen.me])
    }
}

impl Describe for Cluster {
    fn check_swarm(&self, swarm: &SwarmFacts) -> Result<(), (&'static str, String)> {
        let robots = swarm.robots;
        if let Some(m) = self.members.iter().find(|&&m| m as usize >= robots) {
            return Err(("members", format!("robot {m} is not in the swarm (swarm.count = {robots})")));
        }
        if !swarm.velocity_command {
            return Err((
                "kind",
                "the cluster commands velocities: set `command = \"velocity\"` in [swarm]".to_string(),
            ));
        }
        Ok(())
    }

    fn goal(&self) -> Goal {
        match self.task {
            Task::Maximum => Goal::Maximum,
            Task::Minimum => Goal::Minimum,
            Task::Contour { value, buffer, .. } => Goal::Contour { value, buffer },
        }
    }
}

/// The largest `shape_gain`, per second: past it the shape's correction overflows.
pub const MAX_SHAPE_GAIN: f64 = 1e6;

/// The largest side of the cluster's triangle (m) and its speed (m/s).
pub const MAX_CLUSTER_VALUE: f64 = 1e6;

/// `kind = "cluster"`: `task` ("max", "min" or "contour"; for a contour `value`,
/// `buffer` (default 1), `turn` (default "left") and `contour_gain` (default 1)),
/// `members` (default `[0, 1, 2]`), `speed_mps` (required), `shape = [p, q, beta_deg]`
/// (default `[20, 20, 60]`, an equilateral triangle) and `shape_gain` (default 1).
pub fn build(r: &mut TableReader<'_>, _: Weighting) -> Result<Box<dyn Behavior>, ConfigError> {
    let task = match r.choice("task", &["max", "min", "contour"], "max")? {
        "max" => Task::Maximum,
        "min" => Task::Minimum,
        _ => Task::Contour {
            value: r.req_f64("value")?,
            buffer: r.positive("buffer", Some(1.0))?,
            turn: if r.choice("turn", &["left", "right"], "left")? == "left" { Turn::Left } else { Turn::Right },
            gain: r.non_negative("contour_gain", 1.0)?,
        },
    };
    let members = match r.list("members")? {
        None => [0, 1, 2],
        Some(l) => {
            let ok = l.len() == 3 && l.iter().all(|m| *m >= 0.0 && m.fract() == 0.0 && *m < f64::from(u32::MAX));
            if !ok || l[0] == l[1] || l[1] == l[2] || l[0] == l[2] {
                return Err(r.error("members", format!("expected three different robot numbers, found {l:?}")));
            }
            [l[0] as u32, l[1] as u32, l[2] as u32]
        }
    };
    let speed_mps = r.positive("speed_mps", None)?;
    if speed_mps > MAX_CLUSTER_VALUE {
        return Err(r.error(
            "speed_mps",
            format!("expected at most {MAX_CLUSTER_VALUE:e} m/s, found {}", sans_config::shown(speed_mps)),
        ));
    }
    let [p, q, beta_deg] = r.array::<3>("shape")?.unwrap_or([20.0, 20.0, 60.0]);
    // Past 1e6 m (and 1e6 m/s) the cluster's arithmetic overflows and it stands still; a
    // triangle wider than the communication range is allowed (its members do not hear
    // one another and stop, as when one falls silent: a case worth sweeping).
    if p > MAX_CLUSTER_VALUE || q > MAX_CLUSTER_VALUE {
        return Err(r.error(
            "shape",
            format!(
                "expected sides p, q of at most {MAX_CLUSTER_VALUE:e} m, found [{}, {}, {beta_deg}]",
                sans_config::shown(p),
                sans_config::shown(q)
            ),
        ));
    }
    if !(p > 0.0 && q > 0.0 && beta_deg.abs() > 0.0 && beta_deg.abs() < 180.0) {
        return Err(r.error(
            "shape",
            format!("expected [p, q, beta_deg] with p, q > 0 and 0 < |beta_deg| < 180 (a triangle), found [{p}, {q}, {beta_deg}]"),
        ));
    }
    let shape_gain = r.positive("shape_gain", Some(1.0))?;
    if shape_gain > MAX_SHAPE_GAIN {
        return Err(r.error(
            "shape_gain",
            format!("expected at most {MAX_SHAPE_GAIN:e} (per second), found {}", sans_config::shown(shape_gain)),
        ));
    }
    Ok(Box::new(Cluster { task, members, speed_mps, shape: [p, q, beta_deg.to_radians()], shape_gain }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Neighbors;
    use crate::behavior::testing::view;

    const TRIANGLE: [[f64; 2]; 3] = [[3.0, 1.0], [20.0, 4.0], [9.0, 17.0]];

    #[test]
    fn the_jacobian_is_the_derivative_of_the_cluster_variables() {
        let j = jacobian(TRIANGLE);
        let h = 1e-6;
        for col in 0..6 {
            let (mut up, mut down) = (TRIANGLE, TRIANGLE);
            up[col / 2][col % 2] += h;
            down[col / 2][col % 2] -= h;
            let (a, b) = (variables(up), variables(down));
            for row in 0..6 {
                let numeric = (a[row] - b[row]) / (2.0 * h);
                assert!((j[(row, col)] - numeric).abs() < 1e-6, "J[{row}][{col}] = {} vs {numeric}", j[(row, col)]);
            }
        }
        let c = variables(TRIANGLE);
        assert!((c[0] - 32.0 / 3.0).abs() < 1e-12 && (c[1] - 22.0 / 3.0).abs() < 1e-12);
        assert!((c[3] - 17f64.hypot(3.0)).abs() < 1e-12 && (c[4] - 6f64.hypot(16.0)).abs() < 1e-12);
    }

    #[test]
    fn the_cluster_estimate_is_the_plane_through_the_three_readings() {
        // A tilted plane: the estimate is its slope exactly, and equals fit::plane.
        let s = |p: [f64; 2]| 7.0 + 0.25 * p[0] - 0.5 * p[1];
        let seen = Seen { me: 0, positions: TRIANGLE, readings: TRIANGLE.map(s) };
        let g = Cluster::gradient(&seen).unwrap();
        assert!((g[0] - 0.25).abs() < 1e-12 && (g[1] + 0.5).abs() < 1e-12, "{g:?}");
        // On a curved field: the plane through the three points, whichever origin.
        let curved = |p: [f64; 2]| (0.01 * p[0] * p[0] - 0.03 * p[0] * p[1]).sin();
        let seen = Seen { me: 1, positions: TRIANGLE, readings: TRIANGLE.map(curved) };
        let from_robot_1: Vec<([f64; 2], f64)> =
            TRIANGLE.iter().map(|p| ([p[0] - TRIANGLE[0][0], p[1] - TRIANGLE[0][1]], curved(*p))).collect();
        let (a, b) = (Cluster::gradient(&seen).unwrap(), fit::plane(&from_robot_1).unwrap());
        assert!((a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12, "{a:?} vs {b:?}");
        // The plane passes through all three readings.
        for (p, v) in TRIANGLE.iter().zip(seen.readings) {
            let at = curved(TRIANGLE[0]) + b[0] * (p[0] - TRIANGLE[0][0]) + b[1] * (p[1] - TRIANGLE[0][1]);
            assert!((at - v).abs() < 1e-12);
        }
    }

    #[test]
    fn a_cluster_in_shape_translates_its_robots_together() {
        // An equilateral triangle of side 20, in its set shape: every robot moves with the
        // centroid, up the gradient at V_c.
        let h = 20.0 * 3f64.sqrt() / 2.0;
        let r = [[0.0, 0.0], [20.0, 0.0], [10.0, h]];
        let s = |p: [f64; 2]| 0.3 * p[0] + 0.4 * p[1];
        let cluster = Cluster {
            task: Task::Maximum,
            members: [0, 1, 2],
            speed_mps: 10.0,
            shape: [20.0, 20.0, 60f64.to_radians()],
            shape_gain: 1.0,
        };
        let v = cluster.velocities(&Seen { me: 0, positions: r, readings: r.map(s) }).unwrap();
        for w in v {
            assert!((w[0] - 6.0).abs() < 1e-9 && (w[1] - 8.0).abs() < 1e-9, "{v:?}");
        }
        // Stretched: the shape law pulls robot 2 back toward robot 1, on top of the move.
        let stretched = [[0.0, 0.0], [30.0, 0.0], [10.0, h]];
        let v = cluster.velocities(&Seen { me: 0, positions: stretched, readings: stretched.map(s) }).unwrap();
        assert!(v[1][0] < 6.0 - 1.0, "{v:?}");
        // Through the behaviour: each member takes its own row; others do nothing.
        let positions = [r[0], r[1], r[2], [100.0, 100.0]];
        let readings = positions.map(s);
        let n = Neighbors::all_pairs(4);
        let view = view(&positions, &readings, &n, 1.0);
        let all = cluster.velocities(&cluster.seen(2, &view).unwrap()).unwrap();
        assert_eq!(cluster.vector(2, &view), all[2]);
        assert_eq!(cluster.vector(3, &view), [0.0, 0.0]);
        // A member that does not hear both others does nothing.
        let alone = Neighbors::from_lists(&[vec![1], vec![0], vec![], vec![]]);
        assert_eq!(cluster.vector(0, &SwarmView { neighbors: &alone, ..view }), [0.0, 0.0]);
    }
}
