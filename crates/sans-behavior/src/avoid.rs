use wide::f64x4;

use crate::behavior::{Decide, Describe, SwarmView, Weighting, block_records, sqrt_below};
use crate::records::{avoid_sums, avoid_sums_within};
use crate::sums::add_found;

/// Obstacle avoidance, thesis Eq. 3: `sum over j in N_i with d_ij < R_a of
/// (R_a / d_ij)^4 * (-u_ij)`. Always on, with gain `swarm.avoid_gain`.
#[derive(Debug, Clone, Copy, Default)]
pub struct Avoid;

/// One neighbour's term, `(R_a / d)^4` with `1 / d` given: `q = R_a * (1 / d); q2 = q *
/// q; q2 * q2` (model.md pins `q = R_a / d`; its rounding freedom allows the product).
#[inline]
pub(crate) fn magnitude(ra: f64, inverse: f64) -> f64 {
    let q = ra * inverse;
    let q2 = q * q;
    q2 * q2
}

/// Four lanes' terms of thesis Eq. 3 from their distances, inverses and unit vectors,
/// `ra4` being `R_a`: `-(w u)` with `w` the [`magnitude`] where `d < R_a`, else `0`. No
/// branch on the (unpredictable) range test: a term beyond `R_a` is 0, and `v - 0 * u`
/// is `v`, bit for bit; `v - w u` is `v + (-(w u))`.
#[inline]
pub(crate) fn push_term(ra4: f64x4, [d, inv, ux, uy]: [f64x4; 4]) -> (f64x4, f64x4) {
    let q = ra4 * inv;
    let q2 = q * q;
    let w = d.simd_lt(ra4).select(q2 * q2, f64x4::ZERO);
    (-(w * ux), -(w * uy))
}

/// Thesis Eq. 3 for robot `i` with range `ra`, neighbour by neighbour.
pub(crate) fn push_away(i: usize, view: &SwarmView<'_>, ra: f64) -> [f64; 2] {
    let mut v = [0.0, 0.0];
    for n in view.neighbors_of(i) {
        if n.distance_m < ra {
            let w = magnitude(ra, 1.0 / n.distance_m);
            v[0] -= w * n.unit[0];
            v[1] -= w * n.unit[1];
        }
    }
    v
}

impl Decide for Avoid {
    fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2] {
        push_away(i, view, view.avoid_range_m)
    }

    fn add_weighted(&self, view: &SwarmView<'_>, weighting: Weighting, sums: &mut [[f64; 2]]) {
        if add_found(view, weighting, sums, |s| s.push) {
            return;
        }
        let r = block_records(view);
        let ra4 = f64x4::splat(view.avoid_range_m);
        let add = |k: usize, v: [f64; 2]| weighting.add_to(&mut sums[k], v);
        if r.has_units() {
            avoid_sums(r, view.avoid_range_m, add);
        } else {
            // No other behaviour needs the unit vectors: they are computed for the rows
            // with a neighbour within `R_a` only (`d^2 < sqrt_below(R_a)` exactly when `d <
            // R_a`), as the records would have them; other rows add zeros, and are passed over.
            let within = sqrt_below(view.avoid_range_m);
            avoid_sums_within(r, within, |g, row| push_term(ra4, r.units_of_row(view, g, row)), add);
        }
    }
}

impl Describe for Avoid {}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::behavior::testing::{assert_block_agrees, assert_close, view};
    use crate::{Neighbors, Records};

    #[test]
    fn avoid_pushes_away_from_neighbours_inside_the_range_only() {
        // R_a = 2: robot 1 at 1 m (inside), robot 2 at 4 m (outside), robot 3 at 0.5 m.
        let positions = [[0.0, 0.0], [1.0, 0.0], [0.0, 4.0], [0.0, -0.5]];
        let n = Neighbors::all_pairs(positions.len());
        let v = view(&positions, &[0.0; 4], &n, 2.0);
        // (2/1)^4 = 16 away from robot 1 (west), (2/0.5)^4 = 256 away from robot 3 (north).
        assert_close(Avoid.vector(0, &v), [-16.0, 256.0]);
        // Robot 2 has no one within 2 m.
        assert_eq!(Avoid.vector(2, &v), [0.0, 0.0]);
        // The block path, with and without the unit vectors other behaviours need.
        assert_block_agrees(&Avoid, &v, Weighting { gain: 100.0, normalize: false });
    }

    #[test]
    fn the_rows_found_without_unit_vectors_sum_to_the_same_bits() {
        // Eleven robots (groups of four and a last of three), some pairs within R_a = 2
        // and most not, two coincident: the records without unit vectors (each row's
        // found only where a pair is within R_a) give the sums of the records with them.
        let positions: Vec<[f64; 2]> = (0..11)
            .map(|k| [f64::from(k % 4) * 1.7 + f64::from(k) * 0.05, f64::from(k / 4) * 2.6])
            .chain([[0.0, 0.0]])
            .collect();
        let lists: Vec<Vec<u32>> = (0..positions.len())
            .map(|i| {
                (0..positions.len() as u32)
                    .filter(|&j| j as usize != i && !(i + j as usize).is_multiple_of(5))
                    .collect()
            })
            .collect();
        let n = Neighbors::from_lists(&lists);
        let v = view(&positions, &[0.0; 12], &n, 2.0);
        let sums = |units: bool| {
            let mut records = Records::default();
            records.fill(&v, 0..positions.len(), units);
            let mut sums = vec![[0.5, -0.25]; positions.len()];
            Avoid.add_weighted(&v.with_records(&records), Weighting { gain: 3.0, normalize: false }, &mut sums);
            sums.iter().map(|s| s.map(f64::to_bits)).collect::<Vec<_>>()
        };
        let with = sums(true);
        assert_eq!(sums(false), with);
        assert!(with.iter().filter(|s| **s != [0.5f64.to_bits(), (-0.25f64).to_bits()]).count() >= 6, "pushes");
    }

    #[test]
    fn coincident_robots_are_pushed_apart_along_x() {
        let positions = [[1.0, 1.0], [1.0, 1.0]];
        let n = Neighbors::all_pairs(2);
        let v = view(&positions, &[0.0; 2], &n, 1.0);
        let (a, b) = (Avoid.vector(0, &v), Avoid.vector(1, &v));
        assert!(a[0] < 0.0 && b[0] > 0.0 && a[1] == 0.0 && b[1] == 0.0, "{a:?} {b:?}");
        assert!(a[0].is_finite() && b[0].is_finite());
    }
}
