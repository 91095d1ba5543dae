use sans_config::{ConfigError, TableReader};

use crate::behavior::{Behavior, Decide, Describe, Feature, Goal, Needs, SwarmView, Weighting};
use crate::contour::Turn;
use crate::fit::{self, dot, left, unit};

/// The states of a front follower, for recordings (the contour's signs).
pub mod state {
    /// On the high side of the front: the front is down the slope.
    pub const ABOVE: i32 = 1;
    /// On the front: moving along it.
    pub const ON: i32 = 0;
    /// On the low side: the front is up the slope.
    pub const BELOW: i32 = -1;
    /// Too few robots to fit the field, or no slope: it keeps going the way it goes.
    pub const LOST: i32 = 5;
}

/// Find and follow a front, the line where the gradient's magnitude is greatest across
/// it, as at the edge of a plume (docs/primitives.md). From the local fit's gradient
/// direction `n = g / |g|`, a cubic of the readings along `n` ([`fit::cubic_along`],
/// with quadratic terms across) puts the front, its inflection, at `u* = -c / (3 e)`: within the buffer the robot moves along
/// the front (`n` turned by +-90 degrees) pulled by `u* / buffer` across; farther, it
/// heads across toward it. Where the cubic says nothing (no inflection, or one beyond the
/// robot's range), the curvature along `n` says which way the slope steepens.
#[derive(Debug, Clone, Copy)]
pub struct Front {
    /// The half-width counted as on the front, metres.
    pub buffer: f64,
    /// The turn on the front.
    pub turn: Turn,
    /// `fit_sigma_m`: the cubic's points weighted by a Gaussian of this width around the
    /// robot, the quadratic's by one twice as wide; `None`, unweighted.
    pub sigma_m: Option<f64>,
}

impl Front {
    fn decide(&self, i: usize, view: &SwarmView<'_>) -> ([f64; 2], i32) {
        let points = fit::neighbourhood(i, view);
        let lost = (crate::ridge::bearing(i, view).unwrap_or([0.0, 0.0]), state::LOST);
        let Some(q) = fit::quadratic_weighted(&points, self.sigma_m.map(|s| 2.0 * s)) else { return lost };
        let Some(n) = unit(q.gradient) else { return lost };
        let h = q.hessian;
        let hn = [h[0][0] * n[0] + h[0][1] * n[1], h[1][0] * n[0] + h[1][1] * n[1]];
        let steepening_uphill = dot(n, hn) > 0.0;
        let reach = points.iter().map(|(d, _)| d[0].hypot(d[1])).fold(0.0, f64::max);
        // The slope is greatest where the cubic's second derivative vanishes and its
        // third is negative (along n the slope is positive).
        let inflection = fit::cubic_along_weighted(&points, n, self.sigma_m)
            .filter(|k| k[3] < 0.0)
            .map(|k| -k[2] / (3.0 * k[3]))
            .filter(|u| u.abs() <= reach);
        let along = match self.turn {
            Turn::Left => left(n),
            Turn::Right => [n[1], -n[0]],
        };
        match inflection {
            Some(u) if u.abs() <= self.buffer => {
                let k = u / self.buffer;
                ([along[0] + k * n[0], along[1] + k * n[1]], state::ON)
            }
            Some(u) => ([u.signum() * n[0], u.signum() * n[1]], if u > 0.0 { state::BELOW } else { state::ABOVE }),
            None if steepening_uphill => (n, state::BELOW),
            None => ([-n[0], -n[1]], state::ABOVE),
        }
    }
}

impl Decide for Front {
    fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2] {
        self.decide(i, view).0
    }

    fn decision(&self, i: usize, view: &SwarmView<'_>, weighting: Weighting) -> ([f64; 2], Option<i32>) {
        fit::weighted_with_state(self.decide(i, view), weighting)
    }
}

impl Describe for Front {
    fn needs(&self) -> Needs {
        Needs::UNIT_VECTORS | Needs::STATES
    }

    fn goal(&self) -> Goal {
        Goal::Feature { feature: Feature::Front, buffer: self.buffer }
    }
}

/// `kind = "front"`: `buffer` (metres, default 5), `turn` ("left" or "right", default
/// "left": the high side on the robot's right, as for `contour`), `fit_sigma_m` (metres,
/// default 12; 0 fits unweighted).
pub fn build(r: &mut TableReader<'_>, _: Weighting) -> Result<Box<dyn Behavior>, ConfigError> {
    let buffer = r.positive("buffer", Some(5.0))?;
    let turn = match r.choice("turn", &["left", "right"], "left")? {
        "left" => Turn::Left,
        _ => Turn::Right,
    };
    let sigma = r.non_negative("fit_sigma_m", 12.0)?;
    let sigma_m = (sigma > 0.0).then_some(sigma);
    Ok(Box::new(Front { buffer, turn, sigma_m }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Neighbors;
    use crate::behavior::testing::view;

    /// `s = tanh(x / 10)`: the front is the y axis; a 3 x 3 grid 2 m apart around `(x0, 0)`,
    /// each robot but the centre one a little off its node (a lattice has too few
    /// distinct offsets along the slope to fit a cubic).
    fn grid(x0: f64) -> (Vec<[f64; 2]>, Vec<f64>) {
        let jitter = [0.3, -0.2, 0.1, -0.35, 0.0, 0.25, -0.15, 0.4, -0.05];
        let p: Vec<[f64; 2]> = (0..9usize)
            .map(|k| [x0 + 2.0 * (k % 3) as f64 - 2.0 + jitter[k], 2.0 * (k / 3) as f64 - 2.0 - jitter[8 - k]])
            .collect();
        let s = p.iter().map(|q| (q[0] / 10.0).tanh()).collect();
        (p, s)
    }

    #[test]
    fn a_follower_heads_for_the_front_and_runs_along_it() {
        let all = Neighbors::all_pairs(9);
        let front = Front { buffer: 1.0, turn: Turn::Left, sigma_m: None };
        let (p, s) = grid(0.0);
        let (d, st) = front.decide(4, &view(&p, &s, &all, 1.0));
        assert_eq!(st, state::ON);
        assert!(d[1] > 0.9 && d[0].abs() < 0.2, "left of uphill (east) is north: {d:?}");
        let (p, s) = grid(6.0);
        let (d, st) = front.decide(4, &view(&p, &s, &all, 1.0));
        assert_eq!(st, state::ABOVE, "up the slope of the front");
        assert!(d[0] < -0.99, "back west: {d:?}");
        let (p, s) = grid(-6.0);
        let (d, st) = front.decide(4, &view(&p, &s, &all, 1.0));
        assert_eq!(st, state::BELOW);
        assert!(d[0] > 0.99, "{d:?}");
    }
}
