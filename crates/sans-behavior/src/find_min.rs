use sans_config::{ConfigError, TableReader};

use crate::behavior::{Behavior, Decide, Describe, Goal, SwarmView, Weighting, block_records, gradient_sum, negated};
use crate::records::gradient_sums;

/// Find min (thesis 3.3.2): `-find_max`, down the estimated gradient.
#[derive(Debug, Clone, Copy, Default)]
pub struct FindMin;

impl Decide for FindMin {
    fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2] {
        negated(gradient_sum(i, view))
    }

    fn add_weighted(&self, view: &SwarmView<'_>, weighting: Weighting, sums: &mut [[f64; 2]]) {
        let r = block_records(view);
        gradient_sums(r, view, |k, v| weighting.add_to(&mut sums[k], negated(v)));
    }
}

impl Describe for FindMin {
    fn goal(&self) -> Goal {
        Goal::Minimum
    }
}

/// `kind = "find_min"`: no keys of its own.
pub fn build(_: &mut TableReader<'_>, _: Weighting) -> Result<Box<dyn Behavior>, ConfigError> {
    Ok(Box::new(FindMin))
}
