//! The recorder hook: what each sample hands to metrics and writers.

use rayon::prelude::*;
use sans_behavior::{Space, SwarmView};

/// Sample `k`: the state before step `k` moves it, with the bearing step 4 computed.
///
/// Every per-robot slice is indexed by *slot*: in robot order for small swarms, in the
/// neighbour grid's cell order for large ones (see `sans_behavior`'s `SwarmView`).
/// [`Sample::robot`] and [`Sample::slot`] translate; [`Sample::moved_from`] says when
/// the slots changed, so an observer that keeps per-robot state in slot order can move
/// it along ([`permute`]).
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
    /// The positions at the previous sample, in the same slots (`None` at sample 0).
    pub previous_positions: Option<&'a [[f64; 2]]>,
    /// Headings.
    pub headings: &'a [f64],
    /// True field values `F(p_i)` (what metrics use).
    pub values: &'a [f64],
    /// `grad F(p_i)`, when an observer asked for it ([`Observer::wants_gradients`]).
    pub gradients: Option<&'a [[f64; 2]]>,
    /// Bearing commands as unit vectors `(cos phi_i, sin phi_i)`.
    pub directions: &'a [[f64; 2]],
    /// Bearing commands `phi_i`, radians, when an observer asked for them
    /// ([`Observer::wants_bearings`]); [`Sample::bearing`] reads them either way.
    pub bearings: Option<&'a [f64]>,
    /// Which robots are alive.
    pub alive: &'a [bool],
    /// The robot number in each slot; empty when slots are robot numbers.
    pub robots: &'a [u32],
    /// Each robot's slot; empty when slots are robot numbers.
    pub slots: &'a [u32],
    /// When the slots changed since the previous sample: for each slot, the slot its
    /// robot had at the previous sample.
    pub moved_from: Option<&'a [u32]>,
    /// The least distance `d_ij` between two neighbours (robots within `R_s` of each
    /// other), as `Neighbor::at` gives it; `None` when no robot has a neighbour.
    pub closest_pair_m: Option<f64>,
    /// Neighbour pairs closer than `2 r` (they touch) that were not at the previous
    /// sample: model.md's contact onsets among robots within `R_s`.
    pub contact_onsets: u64,
    /// The plane, or a torus (differences of positions are then minimum images).
    pub space: Space,
    /// The snapshot behaviours decided from (neighbour lists included).
    pub view: SwarmView<'a>,
}

impl Sample<'_> {
    /// The robot number in slot `i`.
    #[inline]
    #[must_use]
    pub fn robot(&self, i: usize) -> usize {
        if self.robots.is_empty() { i } else { self.robots[i] as usize }
    }

    /// Robot `r`'s slot.
    #[inline]
    #[must_use]
    pub fn slot(&self, r: usize) -> usize {
        if self.slots.is_empty() { r } else { self.slots[r] as usize }
    }

    /// `phi` of the robot in slot `i`, radians: the stepper's, or `atan2` of its
    /// direction when no observer asked for bearings.
    #[must_use]
    pub fn bearing(&self, i: usize) -> f64 {
        self.bearings.map_or_else(|| libm::atan2(self.directions[i][1], self.directions[i][0]), |b| b[i])
    }

    /// The number of robots.
    #[must_use]
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// Whether the swarm is empty.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }
}

/// Moves per-slot data along with the robots after the slots changed: `data[s]`
/// becomes `data[moved_from[s]]` (`scratch` is reused; from 512 robots, in parallel).
pub fn permute<T: Copy + Send + Sync>(data: &mut Vec<T>, moved_from: &[u32], scratch: &mut Vec<T>) {
    if data.is_empty() {
        return;
    }
    scratch.clear();
    if moved_from.len() >= crate::PARALLEL_MIN_ROBOTS {
        moved_from.par_iter().map(|&o| data[o as usize]).collect_into_vec(scratch);
    } else {
        scratch.extend(moved_from.iter().map(|&o| data[o as usize]));
    }
    std::mem::swap(data, scratch);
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

    /// Whether samples should carry the bearings `phi_i` in radians (one `atan2` per
    /// robot per step); the directions are always there. Asked once, before sample 0.
    fn wants_bearings(&self) -> bool {
        true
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

    fn wants_bearings(&self) -> bool {
        self.0.wants_bearings() || self.1.wants_bearings()
    }
}

/// An observer that keeps nothing (a run for its final state alone).
impl Observer for () {
    fn observe(&mut self, _: &Sample<'_>) {}

    fn wants_bearings(&self) -> bool {
        false
    }
}
