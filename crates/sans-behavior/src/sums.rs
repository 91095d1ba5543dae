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

use crate::behavior::coincident_unit;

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

/// Avoidance's term of one neighbour `j` of robot `i` (thesis Eq. 3), at offset `(dx,
/// dy)` and squared distance `d2`, as the records and [`crate::Avoid`] find it: `d =
/// sqrt(d2)`, `u = (dx, dy) * (1 / d)`, the floor distance `min_d` and the direction
/// by robot number (of `robots()`, `i`'s and `j`'s) where `d < min_d`, then `-(w u)`
/// with `w = ((R_a (1 / d))^2)^2` where `d < R_a`, else `0`.
#[inline]
#[must_use]
pub fn push(ra: f64, min_d: f64, [dx, dy]: [f64; 2], d2: f64, robots: impl FnOnce() -> (u32, u32)) -> [f64; 2] {
    let mut d = d2.sqrt();
    let mut inv = 1.0 / d;
    let (mut ux, mut uy) = (dx * inv, dy * inv);
    if d < min_d {
        let (ri, rj) = robots();
        let u = coincident_unit(ri, rj);
        (d, inv, ux, uy) = (min_d, 1.0 / min_d, u[0], u[1]);
    }
    let q = ra * inv;
    let q2 = q * q;
    let w = if d < ra { q2 * q2 } else { 0.0 };
    [-(w * ux), -(w * uy)]
}
