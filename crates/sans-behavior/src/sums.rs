//! Each robot's sums over its neighbours, found by the neighbour search itself, for the
//! behaviours that read no more of their neighbours than those sums.
//!
//! A swarm whose behaviours read only the mean of their neighbours' offsets
//! ([`crate::Cohere`]), the mean of their bearings ([`crate::Align`]) and avoidance's
//! sum (always on) needs no neighbour list: the engine's search can add each
//! candidate found within range to its robot's sums as it tests it, in the list's
//! order, and never write the list ([`NeighborSums`]). The sums then have the bits of
//! the sums over the lists (model.md's rounding freedom allows a path chosen at run
//! time where the bits are equal): the same terms in the same order, each found by
//! the same operations, and a candidate outside the range adds `+0`, which leaves a
//! sum that starts at `+0` as it is (such a sum is never `-0`).

use crate::avoid::magnitude;
use crate::behavior::{Neighbor, SwarmView, Weighting};

/// What a behaviour reads of its neighbours ([`crate::Describe::reads`]). Where every
/// behaviour of a run says anything but [`Reads::Lists`], the engine may find the sums
/// in its search and hand them in [`crate::SwarmView::sums`]; the view's lists and
/// records are then not this step's, so a behaviour that says it reads a mean reads it
/// there when the sums are given.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reads {
    /// Nothing of them (`wander`, `momentum`, `goto`, `heading`, `stay_within`).
    Nobody,
    /// The mean of their offsets `p_j - p_i` ([`NeighborSum::mean_offset`], cohere).
    MeanOffset,
    /// The mean of their bearings as heard ([`NeighborSum::mean_bearing`], align).
    MeanBearing,
    /// Anything of the lists (the default).
    Lists,
}

/// One robot's sums over its neighbours, each in its list's order from `+0`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct NeighborSum {
    /// How many neighbours.
    pub count: u32,
    /// The sum of the offsets `p_j - p_i` (the minimum image on a torus).
    pub offset: [f64; 2],
    /// The sum of the neighbours' bearings.
    pub bearing: [f64; 2],
    /// Avoidance's sum (thesis Eq. 3), [`push`] of each neighbour within `R_a`.
    pub push: [f64; 2],
}

impl NeighborSum {
    /// `v / count`, or `v` where there is no neighbour (the records' mean).
    fn mean(&self, v: [f64; 2]) -> [f64; 2] {
        let n = self.count;
        if n == 0 { v } else { [v[0] / f64::from(n), v[1] / f64::from(n)] }
    }

    /// The mean offset to the neighbours (cohesion's vector).
    #[must_use]
    pub fn mean_offset(&self) -> [f64; 2] {
        self.mean(self.offset)
    }

    /// The neighbours' mean bearing (alignment's vector).
    #[must_use]
    pub fn mean_bearing(&self) -> [f64; 2] {
        self.mean(self.bearing)
    }
}

/// Every robot's [`NeighborSum`], by slot, and the least squared distance between two
/// neighbours (infinite where no robot has one), for the metrics.
#[derive(Debug, Clone)]
pub struct NeighborSums {
    /// By slot.
    pub robots: Vec<NeighborSum>,
    /// The least `dx^2 + dy^2` over every robot's neighbours.
    pub least_squared: f64,
}

impl Default for NeighborSums {
    /// No robot, so no neighbour: the least distance is infinite.
    fn default() -> Self {
        Self { robots: Vec::new(), least_squared: f64::INFINITY }
    }
}

/// Avoidance's term of neighbour `j` of robot `i` (thesis Eq. 3; robot numbers
/// `robots`) at `offset`, as the records and [`crate::Avoid`] find it: `d_ij` and
/// `u_ij` with the floor distance `min_d` ([`Neighbor::at`]), then `-(w u)` with
/// [`crate::Avoid`]'s magnitude `w = ((R_a (1 / d))^2)^2` where `d < R_a`, else `0`.
#[inline]
#[must_use]
pub fn push(ra: f64, min_d: f64, offset: [f64; 2], (robot_i, robot_j): (u32, u32)) -> [f64; 2] {
    let n = Neighbor::at(robot_i, robot_j, 0, offset, min_d);
    let w = if n.distance_m < ra { magnitude(ra, 1.0 / n.distance_m) } else { 0.0 };
    [-(w * n.unit[0]), -(w * n.unit[1])]
}

/// Adds `weighting` of `of` each block robot's [`NeighborSum`] to `sums`, where the
/// view holds the sums ([`crate::SwarmView::sums`]); returns whether it did.
pub(crate) fn add_found(
    view: &SwarmView<'_>,
    weighting: Weighting,
    sums: &mut [[f64; 2]],
    of: impl Fn(&NeighborSum) -> [f64; 2],
) -> bool {
    let Some(found) = view.sums else { return false };
    for (sum, i) in sums.iter_mut().zip(view.block()) {
        weighting.add_to(sum, of(&found.robots[i]));
    }
    true
}
