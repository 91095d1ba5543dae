use sans_config::{ConfigError, TableReader};

use crate::behavior::{Behavior, SwarmView, Weighting, block_records, unit_sum};
use crate::records::{add_block_sums, unit_term};

/// Attract, thesis Eq. 5-8: `sum over j in N_i of u_ij` (each term of unit length).
#[derive(Debug, Clone, Copy, Default)]
pub struct Attract;

impl Behavior for Attract {
    fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2] {
        unit_sum(i, view)
    }

    fn add_weighted(&self, view: &SwarmView<'_>, weighting: Weighting, sums: &mut [[f64; 2]]) {
        let r = block_records(view);
        add_block_sums(r, sums, weighting, |_, m| unit_term(r, m));
    }
}

/// `kind = "attract"`: no keys of its own.
pub fn build(_: &mut TableReader<'_>, _: Weighting) -> Result<Box<dyn Behavior>, ConfigError> {
    Ok(Box::new(Attract))
}
