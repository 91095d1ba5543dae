use sans_config::{ConfigError, TableReader};

use crate::behavior::{Behavior, Goal, SwarmView, Weighting, block_records, gradient_sum};
use crate::records::gradient_sums;

/// Find max, thesis Eq. 10: `sum over j in N_i of (s_j - s_i) * u_ij`, which points
/// up the swarm's estimate of the gradient.
#[derive(Debug, Clone, Copy, Default)]
pub struct FindMax;

impl Behavior for FindMax {
    fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2] {
        gradient_sum(i, view)
    }

    fn add_weighted(&self, view: &SwarmView<'_>, weighting: Weighting, sums: &mut [[f64; 2]]) {
        let r = block_records(view);
        gradient_sums(r, view.readings, |k, v| weighting.add_to(&mut sums[k], v));
    }

    fn goal(&self) -> Goal {
        Goal::Maximum
    }
}

/// `kind = "find_max"`: no keys of its own.
pub fn build(_: &mut TableReader<'_>, _: Weighting) -> Result<Box<dyn Behavior>, ConfigError> {
    Ok(Box::new(FindMax))
}
