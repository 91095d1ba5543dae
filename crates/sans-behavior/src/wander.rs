use sans_config::{ConfigError, TableReader};

use crate::behavior::{Behavior, Decide, Describe, Needs, SwarmView, Weighting};
use crate::random::{purpose, uniforms};

/// Wander: a unit vector at an angle drawn uniformly in `[0, 2 pi)` per robot per
/// step (model.md, "More behaviours"), from the counter-based draws keyed by the run's
/// seed, [`purpose::WANDER`], the robot number and the step ([`crate::random`]): the
/// angle is `2 pi u` for the key's first uniform `u`.
#[derive(Debug, Clone, Copy, Default)]
pub struct Wander;

impl Decide for Wander {
    fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2] {
        let [u, _] = uniforms(view.seed, purpose::WANDER, view.robot(i) as usize, view.step, 0);
        let (s, c) = libm::sincos(std::f64::consts::TAU * u);
        [c, s]
    }
}

impl Describe for Wander {
    fn needs(&self) -> Needs {
        Needs::NONE
    }
}

/// `kind = "wander"`: no keys of its own.
pub fn build(_: &mut TableReader<'_>, _: Weighting) -> Result<Box<dyn Behavior>, ConfigError> {
    Ok(Box::new(Wander))
}
