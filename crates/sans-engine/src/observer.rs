//! The recorder hook: what each sample hands to metrics and writers.

use sans_behavior::SwarmView;

use crate::PairKeys;

#[cfg(doc)]
use crate::pair_key;

/// Sample `k`: the state before step `k` moves it, with the bearing step 4 computed.
#[derive(Debug, Clone, Copy)]
pub struct Sample<'a> {
    /// `k`, `0..=K`.
    pub k: usize,
    /// `K`, the last sample's index.
    pub last: usize,
    /// `t_k = k * dt`.
    pub time_s: f64,
    /// Positions.
    pub positions: &'a [[f64; 2]],
    /// Headings.
    pub headings: &'a [f64],
    /// True field values `F(p_i)` (what metrics use).
    pub values: &'a [f64],
    /// `grad F(p_i)`, when an observer asked for it ([`Observer::wants_gradients`]).
    pub gradients: Option<&'a [[f64; 2]]>,
    /// Bearing commands `phi_i`.
    pub bearings: &'a [f64],
    /// Which robots are alive.
    pub alive: &'a [bool],
    /// The least distance `d_ij` between two neighbours (robots within `R_s` of each
    /// other), as `Neighbor::between` gives it; `None` when no robot has a neighbour.
    pub closest_pair_m: Option<f64>,
    /// The neighbours closer than `2 r` (they touch), each pair `i < j` once as
    /// [`pair_key`]`(i, j)`, ascending.
    pub touching_pairs: PairKeys<'a>,
    /// The snapshot behaviours decided from (neighbour lists included).
    pub view: SwarmView<'a>,
}

/// Receives every sample of a run, in order.
pub trait Observer {
    /// Called for sample `k = 0, 1, ..., K`.
    fn observe(&mut self, sample: &Sample<'_>);

    /// Whether samples should carry the field's gradient at each robot (computed with
    /// the reading, in one pass over the field's terms). Asked once, before sample 0.
    fn wants_gradients(&self) -> bool {
        false
    }
}

/// Two observers fed the same samples, the first one first.
impl<A: Observer + ?Sized, B: Observer + ?Sized> Observer for (&mut A, &mut B) {
    fn observe(&mut self, sample: &Sample<'_>) {
        self.0.observe(sample);
        self.1.observe(sample);
    }

    fn wants_gradients(&self) -> bool {
        self.0.wants_gradients() || self.1.wants_gradients()
    }
}

/// An observer that keeps nothing (a run for its final state alone).
impl Observer for () {
    fn observe(&mut self, _: &Sample<'_>) {}
}
