use sans_config::{ConfigError, TableReader};

use crate::behavior::{Behavior, Decide, Describe, Feature, Goal, Needs, SwarmView, Weighting};
use crate::fit::{self, dot};

/// The states of a saddle seeker, for recordings.
pub mod state {
    /// Not yet at a saddle.
    pub const SEEKING: i32 = 0;
    /// The fit is a saddle, its point within the buffer.
    pub const AT: i32 = 1;
    /// Too few robots in range to fit the field: no vector.
    pub const TOO_FEW: i32 = 5;
}

/// Find a saddle point and keep station on it (docs/primitives.md): from the local
/// quadratic fit, with `lambda_1 <= lambda_2` and their directions `e_1`, `e_2`, ascend
/// along `e_1` and descend along `e_2`: `V = (g . e_1) e_1 - (g . e_2) e_2` (min-mode
/// following; at a saddle both terms point at it).
#[derive(Debug, Clone, Copy)]
pub struct Saddle {
    /// How near the fitted saddle point counts as on it, metres.
    pub buffer: f64,
}

impl Saddle {
    fn decide(self, i: usize, view: &SwarmView<'_>) -> ([f64; 2], i32) {
        let Some(q) = fit::quadratic(&fit::neighbourhood(i, view)) else { return ([0.0, 0.0], state::TOO_FEW) };
        let (l1, e1, l2, e2) = fit::principal(q.hessian);
        let (a, b) = (dot(q.gradient, e1), dot(q.gradient, e2));
        let v = [a * e1[0] - b * e2[0], a * e1[1] - b * e2[1]];
        // The fitted stationary point is `-(a / l1) e1 - (b / l2) e2` away.
        let at = l1 < 0.0 && l2 > 0.0 && (a / l1).hypot(b / l2) <= self.buffer;
        (v, if at { state::AT } else { state::SEEKING })
    }
}

impl Decide for Saddle {
    fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2] {
        self.decide(i, view).0
    }

    fn decision(&self, i: usize, view: &SwarmView<'_>, weighting: Weighting) -> ([f64; 2], Option<i32>) {
        fit::weighted_with_state(self.decide(i, view), weighting)
    }
}

impl Describe for Saddle {
    fn needs(&self) -> Needs {
        Needs::UNIT_VECTORS | Needs::STATES
    }

    fn goal(&self) -> Goal {
        Goal::Feature { feature: Feature::Saddle, buffer: self.buffer }
    }
}

/// `kind = "saddle"`: `buffer` (metres, default 5).
pub fn build(r: &mut TableReader<'_>, _: Weighting) -> Result<Box<dyn Behavior>, ConfigError> {
    Ok(Box::new(Saddle { buffer: r.positive("buffer", Some(5.0))? }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Neighbors;
    use crate::behavior::testing::view;

    #[test]
    fn every_robot_near_a_saddle_is_drawn_to_it() {
        // s = x^2 - y^2 has its saddle at the origin; a 3 x 3 grid around (3, 2).
        let all = Neighbors::all_pairs(9);
        let p: Vec<[f64; 2]> = (0..9usize).map(|k| [3.0 + (k % 3) as f64 - 1.0, 2.0 + (k / 3) as f64 - 1.0]).collect();
        let s: Vec<f64> = p.iter().map(|q| q[0] * q[0] - q[1] * q[1]).collect();
        let v = view(&p, &s, &all, 1.0);
        let saddle = Saddle { buffer: 1.0 };
        for (i, q) in p.iter().enumerate() {
            let (d, st) = saddle.decide(i, &v);
            // Toward the origin: -2 x along x, -2 y along y (the exact gradient's parts).
            assert!((d[0] + 2.0 * q[0]).abs() < 1e-9 && (d[1] + 2.0 * q[1]).abs() < 1e-9, "{i}: {d:?}");
            assert_eq!(st, state::SEEKING);
        }
        // Around the origin, the centre robot is at it.
        let p: Vec<[f64; 2]> = p.iter().map(|q| [q[0] - 3.0, q[1] - 2.0]).collect();
        let s: Vec<f64> = p.iter().map(|q| q[0] * q[0] - q[1] * q[1]).collect();
        assert_eq!(saddle.decide(4, &view(&p, &s, &all, 1.0)).1, state::AT);
    }
}
