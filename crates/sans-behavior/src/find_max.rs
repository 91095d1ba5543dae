use sans_config::{ConfigError, TableReader};

use crate::behavior::{Behavior, Decide, Describe, Goal, SwarmView, Weighting, block_records, gradient_sum};
use crate::records::gradient_sums;

/// Find max, thesis Eq. 10: `sum over j in N_i of (s_j - s_i) * u_ij`, which points
/// up the swarm's estimate of the gradient.
#[derive(Debug, Clone, Copy, Default)]
pub struct FindMax;

impl Decide for FindMax {
    fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2] {
        gradient_sum(i, view)
    }

    fn add_weighted(&self, view: &SwarmView<'_>, weighting: Weighting, sums: &mut [[f64; 2]]) {
        let r = block_records(view);
        gradient_sums(r, view, |k, v| weighting.add_to(&mut sums[k], v));
    }
}

impl Describe for FindMax {
    fn goal(&self) -> Goal {
        Goal::Maximum
    }
}

/// `kind = "find_max"`: no keys of its own.
pub fn build(_: &mut TableReader<'_>, _: Weighting) -> Result<Box<dyn Behavior>, ConfigError> {
    Ok(Box::new(FindMax))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::behavior::testing::{assert_block_agrees, assert_close, view};
    use crate::{FindMin, Neighbors};

    #[test]
    fn find_max_weights_each_unit_vector_by_the_reading_difference() {
        // Readings rise to the east: robot 0 sees +2 east, -1 north.
        let positions = [[0.0, 0.0], [2.0, 0.0], [0.0, 3.0]];
        let readings = [1.0, 3.0, 0.0];
        let n = Neighbors::all_pairs(3);
        let v = view(&positions, &readings, &n, 1.0);
        assert_close(FindMax.vector(0, &v), [2.0, -1.0]);
        // find_min is its opposite.
        let m = FindMin.vector(0, &v);
        assert_close(m, [-2.0, 1.0]);
        // Equal readings give nothing.
        let flat = view(&positions, &[5.0; 3], &n, 1.0);
        assert_eq!(FindMax.vector(2, &flat), [0.0, 0.0]);
        assert_eq!(FindMax.goal(), Goal::Maximum);
        assert_block_agrees(&FindMax, &v, Weighting { gain: 8.0, normalize: true });
        assert_block_agrees(&FindMin, &v, Weighting::default());
    }
}
