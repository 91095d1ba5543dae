//! `avoid_adaptive`: obstacle avoidance whose range adapts to the field the robot
//! estimates around it (docs/primitives.md, "Adaptive sizing"; the thesis's chapter 5,
//! item 2).

use sans_config::{ConfigError, TableReader};

use crate::avoid::push_away;
use crate::behavior::{Behavior, Decide, Describe, SwarmView, Weighting};
use crate::fit;

/// Adaptive avoidance: thesis Eq. 3 with robot `i`'s own range `R_i`, `sum over j in
/// N_i with d_ij < R_i of (R_i / d_ij)^4 (-u_ij)`. `R_i = clamp(R*, R_min, R_max)`,
/// where `R*` is the spacing over which the field the robot estimates changes by the
/// reading step `D`: `|g| R + k R^2 / 2 = D`, with `g` and `k` (the largest curvature,
/// `max |eigenvalue of H|`) from the local quadratic fit ([`fit::quadratic`], six robots
/// or more), else `R* = D / |g|` from the plane ([`fit::plane`]); `R_max` where neither
/// is pinned down or the field is flat.
///
/// Why: a swarm estimates the gradient from reading differences across its spacing.
/// Where the field is steep, a tight swarm already sees differences of `D`; where it is
/// shallow, it must spread out to see them above the sensor's noise. Near an extremum
/// the slope vanishes but the curvature does not, so the spacing stays finite there.
#[derive(Debug, Clone, Copy)]
pub struct AvoidAdaptive {
    /// `D`, the reading step.
    pub reading_step: f64,
    /// `R_min`, metres.
    pub min_m: f64,
    /// `R_max`, metres.
    pub max_m: f64,
}

impl AvoidAdaptive {
    /// `R_i` for robot `i`.
    #[must_use]
    pub fn range_of(&self, i: usize, view: &SwarmView<'_>) -> f64 {
        let points = fit::neighbourhood(i, view);
        let (g, k) = match fit::quadratic(&points) {
            Some(q) => {
                let (l1, _, l2, _) = fit::principal(q.hessian);
                (q.gradient[0].hypot(q.gradient[1]), l1.abs().max(l2.abs()))
            }
            None => match fit::plane(&points) {
                Some(g) => (g[0].hypot(g[1]), 0.0),
                None => return self.max_m,
            },
        };
        let d = self.reading_step;
        let r = if k > 1e-12 {
            (2.0 * d) / (g + (g * g + 2.0 * k * d).sqrt())
        } else if g > 0.0 {
            d / g
        } else {
            self.max_m
        };
        if r.is_finite() { r.clamp(self.min_m, self.max_m) } else { self.max_m }
    }
}

impl Decide for AvoidAdaptive {
    fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2] {
        push_away(i, view, self.range_of(i, view))
    }
}

impl Describe for AvoidAdaptive {}

/// `kind = "avoid_adaptive"`: `reading_step` (required), `min_m` (default 2) and
/// `max_m` (default 40). Set `swarm.avoid_gain = 0` to replace the fixed avoidance
/// with it; its `gain` is then `K_o`.
pub fn build(r: &mut TableReader<'_>, _: Weighting) -> Result<Box<dyn Behavior>, ConfigError> {
    let reading_step = r.positive("reading_step", None)?;
    let min_m = r.positive("min_m", Some(2.0))?;
    let max_m = r.positive("max_m", Some(40.0))?;
    if min_m > max_m {
        return Err(r.error("min_m", format!("expected at most max_m = {max_m}, found {min_m}")));
    }
    Ok(Box::new(AvoidAdaptive { reading_step, min_m, max_m }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Neighbors;
    use crate::behavior::testing::{assert_close, view};

    #[test]
    fn the_range_is_the_spacing_over_which_the_reading_changes_by_its_step() {
        let ring = |r: f64| -> Vec<[f64; 2]> {
            let mut p = vec![[0.0, 0.0]];
            p.extend((0..6).map(|k| f64::from(k) * std::f64::consts::PI / 3.0).map(|a| [r * a.cos(), r * a.sin()]));
            p
        };
        let n = Neighbors::all_pairs(7);
        let b = AvoidAdaptive { reading_step: 2.0, min_m: 1.0, max_m: 100.0 };
        // A plane rising 0.1 per metre: R = 2 / 0.1 = 20 m, whatever the spacing.
        let positions = ring(5.0);
        let plane: Vec<f64> = positions.iter().map(|p| 0.1 * p[0]).collect();
        let v = view(&positions, &plane, &n, 1.0);
        assert!((b.range_of(0, &v) - 20.0).abs() < 1e-9, "{}", b.range_of(0, &v));
        // The top of a paraboloid, s = -0.01 |p|^2: g = 0, k = 0.02, R = sqrt(2 D / k).
        let bowl: Vec<f64> = positions.iter().map(|p| -0.01 * (p[0] * p[0] + p[1] * p[1])).collect();
        let v = view(&positions, &bowl, &n, 1.0);
        assert!((b.range_of(0, &v) - 200f64.sqrt()).abs() < 1e-9, "{}", b.range_of(0, &v));
        // Flat: as wide as allowed; steep: as tight as allowed.
        let v = view(&positions, &[3.0; 7], &n, 1.0);
        assert_eq!(b.range_of(0, &v), 100.0);
        let steep: Vec<f64> = positions.iter().map(|p| 50.0 * p[1]).collect();
        assert_eq!(b.range_of(0, &view(&positions, &steep, &n, 1.0)), 1.0);
        // The push is thesis Eq. 3 with that range: the ring at 5 m on a 20 m range.
        let v = view(&positions, &plane, &n, 1.0);
        let lone = [[0.0, 0.0], [5.0, 0.0]];
        let two = Neighbors::all_pairs(2);
        let w = AvoidAdaptive { reading_step: 2.0, min_m: 20.0, max_m: 20.0 };
        assert_close(w.vector(0, &view(&lone, &[0.0, 0.0], &two, 1.0)), [-256.0, 0.0]);
        // A symmetric ring pushes nothing on its centre.
        let c = b.vector(0, &v);
        assert!(c[0].abs() < 1e-9 && c[1].abs() < 1e-9, "{c:?}");
    }
}
