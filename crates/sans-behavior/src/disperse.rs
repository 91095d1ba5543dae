use sans_config::{ConfigError, TableReader};

use crate::behavior::{Behavior, Decide, Describe, SwarmView, Weighting, block_records, negated, unit_sum};
use crate::records::block_sums_of_rows;

/// Disperse (thesis 3.2.3): the opposite of attract, `-sum over j in N_i of u_ij`.
#[derive(Debug, Clone, Copy, Default)]
pub struct Disperse;

impl Decide for Disperse {
    fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2] {
        negated(unit_sum(i, view))
    }

    fn add_weighted(&self, view: &SwarmView<'_>, weighting: Weighting, sums: &mut [[f64; 2]]) {
        let r = block_records(view);
        block_sums_of_rows(r, &r.ux, &r.uy, |k, v| weighting.add_to(&mut sums[k], negated(v)));
    }
}

impl Describe for Disperse {}

/// `kind = "disperse"`: no keys of its own.
pub fn build(_: &mut TableReader<'_>, _: Weighting) -> Result<Box<dyn Behavior>, ConfigError> {
    Ok(Box::new(Disperse))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::behavior::testing::{assert_block_agrees, assert_close, view};
    use crate::{Attract, Neighbors};

    #[test]
    fn disperse_is_attract_reversed() {
        let positions = [[0.0, 0.0], [3.0, 0.0], [0.0, -2.0], [-1.0, -1.0], [5.0, 5.0]];
        let n = Neighbors::all_pairs(positions.len());
        let v = view(&positions, &[0.0; 5], &n, 1.0);
        for i in 0..positions.len() {
            let a = Attract.vector(i, &v);
            assert_close(Disperse.vector(i, &v), [-a[0], -a[1]]);
        }
        assert_close(
            Disperse.vector(1, &v),
            [
                1.0 + 3.0 / 13f64.sqrt() + 4.0 / 17f64.sqrt() - 2.0 / 29f64.sqrt(),
                2.0 / 13f64.sqrt() + 1.0 / 17f64.sqrt() - 5.0 / 29f64.sqrt(),
            ],
        );
        assert_block_agrees(&Disperse, &v, Weighting { gain: 0.5, normalize: true });
    }
}
