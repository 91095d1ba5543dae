//! `heading`: go one way, a fixed compass bearing or a random one drawn for each phase
//! of a mission (docs/missions.md).

use sans_config::{ConfigError, TableReader};

use crate::behavior::{Behavior, Decide, Describe, Needs, SwarmView, Weighting};
use crate::random::{purpose, uniforms};
use crate::sums::Reads;

/// Heading: the unit vector `(cos a, sin a)`, the same for every robot. `a` is
/// `bearing_deg` (counter-clockwise from east), or with `random = true` the angle `2 pi
/// u` for the first uniform `u` of the key `(seed, purpose::HEADING, robot 0, the step
/// the current phase began)`: one direction per phase, shared by the swarm, as if the
/// supervisor that changed the phase broadcast it.
#[derive(Debug, Clone, Copy)]
pub enum Heading {
    /// A fixed angle, radians.
    Fixed(f64),
    /// A random angle per phase.
    Random,
}

impl Decide for Heading {
    fn vector(&self, _: usize, view: &SwarmView<'_>) -> [f64; 2] {
        let a = match *self {
            Heading::Fixed(a) => a,
            Heading::Random => {
                let [u, _] = uniforms(view.seed, purpose::HEADING, 0, view.phase_step, 0);
                std::f64::consts::TAU * u
            }
        };
        let (s, c) = libm::sincos(a);
        [c, s]
    }
}

impl Describe for Heading {
    fn needs(&self) -> Needs {
        Needs::NONE
    }

    fn reads(&self) -> Reads {
        Reads::Nobody
    }
}

/// `kind = "heading"`: `bearing_deg`, or `random = true`; exactly one of the two.
pub fn build(r: &mut TableReader<'_>, _: Weighting) -> Result<Box<dyn Behavior>, ConfigError> {
    let bearing = r.f64("bearing_deg")?;
    let random = r.bool_or("random", false)?;
    match (bearing, random) {
        (Some(d), false) => Ok(Box::new(Heading::Fixed(d.to_radians()))),
        (None, true) => Ok(Box::new(Heading::Random)),
        _ => Err(r.table_error(format!(
            "expected exactly one of `{0}.bearing_deg = DEGREES` or `{0}.random = true`",
            r.prefix()
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Neighbors;
    use crate::behavior::testing::assert_close;

    #[test]
    fn a_heading_is_fixed_or_drawn_once_per_phase_for_the_whole_swarm() {
        let positions = [[0.0, 0.0], [50.0, 10.0]];
        let n = Neighbors::all_pairs(2);
        let v = SwarmView::new(&positions, &[0.0; 2], &n);
        assert_close(Heading::Fixed(90f64.to_radians()).vector(0, &v), [0.0, 1.0]);
        let at = |step: usize, phase_step: usize, seed: u64| SwarmView { step, seed, phase_step, ..v };
        let first = Heading::Random.vector(0, &at(10, 10, 3));
        // Every robot, every step of the phase: the same direction.
        assert_eq!(Heading::Random.vector(1, &at(500, 10, 3)), first);
        // Another phase, or another seed: another one.
        assert_ne!(Heading::Random.vector(0, &at(500, 400, 3)), first);
        assert_ne!(Heading::Random.vector(0, &at(10, 10, 4)), first);
        assert!((first[0].hypot(first[1]) - 1.0).abs() < 1e-12);
    }
}
