use sans_config::{ConfigError, TableReader};

use crate::behavior::{Behavior, Decide, Describe, Needs, SwarmView, Weighting};
use crate::sums::Reads;

/// Momentum: `(cos phi_i, sin phi_i)`, the robot's own bearing from the previous step
/// (initially its heading's), so a robot keeps going the way it went (model.md, "More
/// behaviours").
#[derive(Debug, Clone, Copy, Default)]
pub struct Momentum;

impl Decide for Momentum {
    fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2] {
        view.bearings[i]
    }
}

impl Describe for Momentum {
    fn needs(&self) -> Needs {
        Needs::NONE
    }

    fn reads(&self) -> Reads {
        Reads::Nobody
    }
}

/// `kind = "momentum"`: no keys of its own.
pub fn build(_: &mut TableReader<'_>, _: Weighting) -> Result<Box<dyn Behavior>, ConfigError> {
    Ok(Box::new(Momentum))
}
