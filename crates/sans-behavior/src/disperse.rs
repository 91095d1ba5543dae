use sans_config::{ConfigError, TableReader};

use crate::behavior::{Behavior, SwarmView, Weighting, block_records, negated, unit_sum};
use crate::records::{block_sums, unit_term};

/// Disperse (thesis 3.2.3): the opposite of attract, `-sum over j in N_i of u_ij`.
#[derive(Debug, Clone, Copy, Default)]
pub struct Disperse;

impl Behavior for Disperse {
    fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2] {
        negated(unit_sum(i, view))
    }

    fn add_weighted(&self, view: &SwarmView<'_>, weighting: Weighting, sums: &mut [[f64; 2]]) {
        let r = block_records(view);
        block_sums(r, |_, m| unit_term(r, m), |k, v| weighting.add_to(&mut sums[k], negated(v)));
    }
}

/// `kind = "disperse"`: no keys of its own.
pub fn build(_: &mut TableReader<'_>, _: Weighting) -> Result<Box<dyn Behavior>, ConfigError> {
    Ok(Box::new(Disperse))
}
