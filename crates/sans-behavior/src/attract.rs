use sans_config::{ConfigError, TableReader};

use crate::behavior::{Behavior, Decide, Describe, SwarmView, Weighting, block_records, unit_sum};
use crate::records::add_block_sums_of_rows;

/// Attract, thesis Eq. 5-8: `sum over j in N_i of u_ij` (each term of unit length).
#[derive(Debug, Clone, Copy, Default)]
pub struct Attract;

impl Decide for Attract {
    fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2] {
        unit_sum(i, view)
    }

    fn add_weighted(&self, view: &SwarmView<'_>, weighting: Weighting, sums: &mut [[f64; 2]]) {
        let r = block_records(view);
        add_block_sums_of_rows(r, &r.ux, &r.uy, sums, weighting);
    }
}

impl Describe for Attract {}

/// `kind = "attract"`: no keys of its own.
pub fn build(_: &mut TableReader<'_>, _: Weighting) -> Result<Box<dyn Behavior>, ConfigError> {
    Ok(Box::new(Attract))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Neighbors;
    use crate::behavior::testing::{assert_block_agrees, assert_close, view};

    #[test]
    fn attract_sums_the_unit_vectors_toward_the_neighbours() {
        let positions = [[0.0, 0.0], [3.0, 0.0], [0.0, -2.0], [-1.0, -1.0], [5.0, 5.0]];
        let n = Neighbors::all_pairs(positions.len());
        let v = view(&positions, &[0.0; 5], &n, 1.0);
        // Robot 0: east, south, south-west and north-east unit vectors.
        let h = std::f64::consts::FRAC_1_SQRT_2;
        assert_close(Attract.vector(0, &v), [1.0 - h + h, -1.0 - h + h]);
        // Without neighbours it is zero.
        let alone = Neighbors::from_lists(&[vec![], vec![]]);
        assert_eq!(Attract.vector(0, &view(&positions[..2], &[0.0; 2], &alone, 1.0)), [0.0, 0.0]);
        for w in [Weighting::default(), Weighting { gain: 2.5, normalize: true }] {
            assert_block_agrees(&Attract, &v, w);
        }
    }
}
