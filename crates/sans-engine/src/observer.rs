//! The recorder hook: what each sample hands to metrics and writers.

use std::sync::atomic::{AtomicI32, Ordering};

use crate::exec::Exec;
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
    /// ([`Observer::wants_samples`]); [`Sample::bearing`] reads them either way.
    pub bearings: Option<&'a [f64]>,
    /// Which robots are working (model.md's `working`: all but the failed ones).
    pub alive: &'a [bool],
    /// The robot number in each slot; empty when slots are robot numbers.
    pub robots: &'a [u32],
    /// Each robot's slot; empty when slots are robot numbers, or when no observer asked
    /// for it ([`Observer::wants_samples`]; [`Sample::slot`] then searches `robots`).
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
    /// Moves an obstacle stopped in the step that led to this sample (model.md's
    /// obstacle contacts; 0 at sample 0).
    pub obstacle_stops: u64,
    /// The plane, or a torus (differences of positions are then minimum images).
    pub space: Space,
    /// The mission's phase whose behaviours decided this step (docs/missions.md);
    /// `None` outside a mission. The marks made so far are `view.marks`.
    pub phase: Option<usize>,
    /// The change of phase made at this step, if one was.
    pub change: Option<crate::mission::Change>,
    /// Each robot's discrete state under the first deciding behaviour that has one
    /// (the contour's branch, a feature primitive's), written as the robots decided,
    /// when an observer asked for samples ([`Observer::wants_samples`]) and a behaviour
    /// has states; [`Sample::state`] reads it.
    pub states: Option<&'a [AtomicI32]>,
    /// The snapshot behaviours decided from (neighbour lists included, this step's but
    /// where no observer reads them: [`Observer::reads_neighbor_lists`]).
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
        slot_of(self.robots, self.slots, r)
    }

    /// `phi` of the robot in slot `i`, radians: the stepper's, or `atan2` of its
    /// direction when no observer asked for bearings.
    #[must_use]
    pub fn bearing(&self, i: usize) -> f64 {
        self.bearings.map_or_else(|| libm::atan2(self.directions[i][1], self.directions[i][0]), |b| b[i])
    }

    /// The discrete state of the robot in slot `i` (0 without one).
    #[must_use]
    pub fn state(&self, i: usize) -> i32 {
        self.states.map_or(0, |s| s[i].load(Ordering::Relaxed))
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

/// Robot `r`'s slot, from the slot-to-robot list `robots` and its inverse `slots` (each
/// empty while slots are robot numbers; `slots` also when no observer asked for it).
#[inline]
pub(crate) fn slot_of(robots: &[u32], slots: &[u32], r: usize) -> usize {
    match (slots.is_empty(), robots.is_empty()) {
        (false, _) => slots[r] as usize,
        (true, true) => r,
        // Slots kept in cell order but their inverse not asked for: a search.
        (true, false) => robots.iter().position(|&x| x as usize == r).unwrap_or(r),
    }
}

/// Moves per-slot data along with the robots after the slots changed: `data[s]`
/// becomes `data[moved_from[s]]` (`scratch` is reused; from 512 robots, in parallel).
pub fn permute<T: Copy + Send + Sync>(data: &mut Vec<T>, moved_from: &[u32], scratch: &mut Vec<T>) {
    if data.is_empty() {
        return;
    }
    let source = &*data;
    Exec::for_robots(moved_from.len()).map_collect(moved_from, |_, &o| source[o as usize], scratch);
    std::mem::swap(data, scratch);
}

/// [`permute`] without a second buffer: the permutation's cycles are followed, one
/// bit per slot marking the slots done.
pub fn permute_in_place<T: Copy>(data: &mut [T], moved_from: &[u32]) {
    if data.is_empty() {
        return;
    }
    let mut done = vec![0u64; data.len().div_ceil(64)];
    for start in 0..data.len() {
        if done[start / 64] >> (start % 64) & 1 == 1 {
            continue;
        }
        // Slot `s` takes what slot `moved_from[s]` held: walk the cycle from `start`.
        let first = data[start];
        let mut s = start;
        loop {
            done[s / 64] |= 1 << (s % 64);
            let from = moved_from[s] as usize;
            if from == start {
                data[s] = first;
                break;
            }
            data[s] = data[from];
            s = from;
        }
    }
}

/// Why an observer could not take a sample (a write failed, a disk is full): the run
/// stops at that step with [`crate::EngineError::Output`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct OutputError(pub String);

impl From<std::io::Error> for OutputError {
    fn from(e: std::io::Error) -> Self {
        OutputError(e.to_string())
    }
}

/// Receives every sample of a run, in order.
pub trait Observer {
    /// Called for sample `k = 0, 1, ..., K`; an error stops the run at this step.
    fn observe(&mut self, sample: &Sample<'_>) -> Result<(), OutputError>;

    /// Whether samples should carry the field's gradient at each robot (computed with
    /// the reading, in one pass over the field's terms). Asked once, before sample 0.
    fn wants_gradients(&self) -> bool {
        false
    }

    /// Whether samples should carry what a writer of samples in robot order needs: the
    /// bearings `phi_i` in radians (one `atan2` per robot per step; the unit bearings
    /// are always there) and each robot's slot ([`Sample::slots`]). Asked once, before
    /// sample 0.
    fn wants_samples(&self) -> bool {
        true
    }

    /// Whether the observer reads the neighbour lists ([`Sample::view`]'s) at samples
    /// before the last: where none does and the behaviours read only their neighbours'
    /// sums, the search finds those sums without writing lists ([`sans_behavior::sums`]),
    /// and the lists are this step's at the last sample only. Asked at every step (a
    /// caller may hand each step another observer).
    fn reads_neighbor_lists(&self) -> bool {
        true
    }
}

/// Two observers fed the same samples, the first one first.
impl<A: Observer + ?Sized, B: Observer + ?Sized> Observer for (&mut A, &mut B) {
    fn observe(&mut self, sample: &Sample<'_>) -> Result<(), OutputError> {
        self.0.observe(sample)?;
        self.1.observe(sample)
    }

    fn wants_gradients(&self) -> bool {
        self.0.wants_gradients() || self.1.wants_gradients()
    }

    fn wants_samples(&self) -> bool {
        self.0.wants_samples() || self.1.wants_samples()
    }

    fn reads_neighbor_lists(&self) -> bool {
        self.0.reads_neighbor_lists() || self.1.reads_neighbor_lists()
    }
}

/// An observer that may be absent (a writer only some runs have).
impl<T: Observer> Observer for Option<T> {
    fn observe(&mut self, sample: &Sample<'_>) -> Result<(), OutputError> {
        match self {
            Some(o) => o.observe(sample),
            None => Ok(()),
        }
    }

    fn wants_gradients(&self) -> bool {
        self.as_ref().is_some_and(Observer::wants_gradients)
    }

    fn wants_samples(&self) -> bool {
        self.as_ref().is_some_and(Observer::wants_samples)
    }

    fn reads_neighbor_lists(&self) -> bool {
        self.as_ref().is_some_and(Observer::reads_neighbor_lists)
    }
}

/// An observer that keeps nothing (a run for its final state alone).
impl Observer for () {
    fn observe(&mut self, _: &Sample<'_>) -> Result<(), OutputError> {
        Ok(())
    }

    fn wants_samples(&self) -> bool {
        false
    }

    fn reads_neighbor_lists(&self) -> bool {
        false
    }
}

/// Observers in a list, fed the same samples in list order; the first error stops the
/// run (the rest do not see that sample).
impl Observer for Vec<&mut dyn Observer> {
    fn observe(&mut self, sample: &Sample<'_>) -> Result<(), OutputError> {
        self.iter_mut().try_for_each(|o| o.observe(sample))
    }

    fn wants_gradients(&self) -> bool {
        self.iter().any(|o| o.wants_gradients())
    }

    fn wants_samples(&self) -> bool {
        self.iter().any(|o| o.wants_samples())
    }

    fn reads_neighbor_lists(&self) -> bool {
        self.iter().any(|o| o.reads_neighbor_lists())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn permuting_in_place_moves_the_data_as_the_gather_does() {
        let mut s = crate::rng::UnitStream::new(4, 9, 0);
        for n in [1usize, 2, 7, 64, 1000, 5000] {
            // A random permutation (Fisher-Yates), and a nearly local one.
            let mut random: Vec<u32> = (0..n as u32).collect();
            for i in (1..n).rev() {
                random.swap(i, (s.next_unit() * (i + 1) as f64) as usize);
            }
            let mut local: Vec<u32> = (0..n as u32).collect();
            for i in (0..n.saturating_sub(1)).step_by(3) {
                local.swap(i, i + 1);
            }
            for order in [random, local] {
                let data: Vec<f64> = (0..n).map(|i| i as f64 * 1.5).collect();
                let (mut gathered, mut scratch) = (data.clone(), Vec::new());
                permute(&mut gathered, &order, &mut scratch);
                let mut in_place = data.clone();
                permute_in_place(&mut in_place, &order);
                assert_eq!(in_place, gathered, "{n}");
                assert!(gathered.iter().zip(&order).all(|(g, &o)| *g == data[o as usize]));
            }
        }
    }
}
