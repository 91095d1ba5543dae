use sans_config::{ConfigError, TableReader};

use crate::behavior::{Behavior, SwarmView, Weighting, unit_sum};

/// Disperse (thesis 3.2.3): the opposite of attract, `-sum over j in N_i of u_ij`.
#[derive(Debug, Clone, Copy, Default)]
pub struct Disperse;

impl Behavior for Disperse {
    fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2] {
        let v = unit_sum(i, view);
        [-v[0], -v[1]]
    }
}

/// `kind = "disperse"`: no keys of its own.
pub fn build(_: &mut TableReader<'_>, _: Weighting) -> Result<Box<dyn Behavior>, ConfigError> {
    Ok(Box::new(Disperse))
}
