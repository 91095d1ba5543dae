use sans_config::{ConfigError, TableReader};

use crate::behavior::{Behavior, Goal, SwarmView, Weighting, gradient_sum};

/// Find min (thesis 3.3.2): `-find_max`, down the estimated gradient.
#[derive(Debug, Clone, Copy, Default)]
pub struct FindMin;

impl Behavior for FindMin {
    fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2] {
        let v = gradient_sum(i, view);
        [-v[0], -v[1]]
    }

    fn goal(&self) -> Goal {
        Goal::Minimum
    }
}

/// `kind = "find_min"`: no keys of its own.
pub fn build(_: &mut TableReader<'_>, _: Weighting) -> Result<Box<dyn Behavior>, ConfigError> {
    Ok(Box::new(FindMin))
}
