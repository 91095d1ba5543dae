use sans_config::{ConfigError, TableReader};

use crate::behavior::{Behavior, SwarmView, Weighting, unit_sum};

/// Attract, thesis Eq. 5-8: `sum over j in N_i of u_ij` (each term of unit length).
#[derive(Debug, Clone, Copy, Default)]
pub struct Attract;

impl Behavior for Attract {
    fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2] {
        unit_sum(i, view)
    }
}

/// `kind = "attract"`: no keys of its own.
pub fn build(_: &mut TableReader<'_>, _: Weighting) -> Result<Box<dyn Behavior>, ConfigError> {
    Ok(Box::new(Attract))
}
