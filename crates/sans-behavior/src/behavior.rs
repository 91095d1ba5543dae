//! The `Behavior` trait and the read-only view of the swarm it decides from.
//!
//! The engine stores robots in *slots*: in space order (the cells of its neighbour grid)
//! for large swarms, so that neighbours sit near each other in memory, and in robot
//! order for small ones. Every index a behaviour sees (`i`, a neighbour's `index`) is a
//! slot; [`SwarmView::robot`] gives the robot number behind it, which is what the
//! coincident rule and the random draws use, so no result depends on where a robot is
//! stored.

use std::ops::Range;

pub use crate::records::Records;
use crate::sums::{NeighborSums, Reads};

/// Where the robots live: the plane, or a torus (`[world] wrap = true`, model.md's "A
/// wrapped world") on which every difference of two positions is the minimum image.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Space {
    /// The plane.
    #[default]
    Plane,
    /// The field's domain with opposite edges joined.
    Torus {
        /// `xmin`.
        x0: f64,
        /// `ymin`.
        y0: f64,
        /// `W = xmax - xmin`.
        width: f64,
        /// `H = ymax - ymin`.
        height: f64,
    },
}

/// `d` reduced into `[-w/2, w/2)`, for `|d| < 1.5 w` (two positions in the domain): on
/// a torus of width `w`, the shortest of the differences `d + n w`.
#[inline]
#[must_use]
pub fn minimum_image(d: f64, w: f64) -> f64 {
    let h = 0.5 * w;
    if d >= h {
        d - w
    } else if d < -h {
        d + w
    } else {
        d
    }
}

/// `x` wrapped into `[lo, lo + w)`.
#[inline]
fn wrap_into(x: f64, lo: f64, w: f64) -> f64 {
    let d = x - lo;
    // Inside the domain (nearly every robot, every step) `d` is its own remainder:
    // `rem_euclid`'s `fmod` is exact and returns it, so it is not called there.
    let mut r = if (0.0..w).contains(&d) { d } else { d.rem_euclid(w) };
    // `rem_euclid` can round up to `w` itself for an `x` just below `lo`.
    if r >= w {
        r -= w;
    }
    lo + r
}

impl Space {
    /// `to - from`: on a torus the minimum image, each coordinate in `[-W/2, W/2)`.
    #[inline]
    #[must_use]
    pub fn offset(&self, from: [f64; 2], to: [f64; 2]) -> [f64; 2] {
        let d = [to[0] - from[0], to[1] - from[1]];
        match *self {
            Space::Plane => d,
            Space::Torus { width, height, .. } => [minimum_image(d[0], width), minimum_image(d[1], height)],
        }
    }

    /// `p` itself on the plane; on a torus, wrapped into the domain.
    #[inline]
    #[must_use]
    pub fn wrap(&self, p: [f64; 2]) -> [f64; 2] {
        match *self {
            Space::Plane => p,
            Space::Torus { x0, y0, width, height } => [wrap_into(p[0], x0, width), wrap_into(p[1], y0, height)],
        }
    }

    /// Whether this is a torus.
    #[must_use]
    pub fn is_torus(&self) -> bool {
        matches!(self, Space::Torus { .. })
    }
}

/// A robot `j` in robot `i`'s communication range, as seen from `i`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Neighbor {
    /// `j`'s slot.
    pub index: u32,
    /// `d_ij`, metres (never below `1e-9 * R_a`: coincident robots are pushed apart).
    pub distance_m: f64,
    /// `u_ij`, the unit vector from `i` toward `j`.
    pub unit: [f64; 2],
}

impl Neighbor {
    /// `j` at `offset = p_j - p_i` from `i`: `d_ij = sqrt(dx^2 + dy^2)` and `u_ij =
    /// (dx, dy) / d_ij` (as `dx * (1 / d)`, model.md's rounding freedom), where robots
    /// closer than `min_distance_m` count as if the higher robot number sat just to the
    /// right, at `min_distance_m` (model.md). `robot_i` and `robot_j` are robot numbers.
    #[inline]
    #[must_use]
    pub fn at(robot_i: u32, robot_j: u32, slot_j: u32, offset: [f64; 2], min_distance_m: f64) -> Self {
        let (d, ux, uy) = record(offset[0], offset[1]);
        if d < min_distance_m {
            Neighbor { index: slot_j, distance_m: min_distance_m, unit: coincident_unit(robot_i, robot_j) }
        } else {
            Neighbor { index: slot_j, distance_m: d, unit: [ux, uy] }
        }
    }
}

/// The least `x` with `sqrt(x) >= r`: for every `x`, `sqrt(x) < r` exactly when
/// `x < sqrt_below(r)` (the square root is correctly rounded, so monotone), which
/// decides a range test on squared distances without a square root.
#[must_use]
pub fn sqrt_below(r: f64) -> f64 {
    let mut x = r * r;
    if x.sqrt() >= r {
        while x.next_down().sqrt() >= r {
            x = x.next_down();
        }
    } else {
        while x.sqrt() < r {
            x = x.next_up();
        }
    }
    x
}

/// `(d, dx / d, dy / d)` as every path computes it.
#[inline]
pub(crate) fn record(dx: f64, dy: f64) -> (f64, f64, f64) {
    let d = (dx * dx + dy * dy).sqrt();
    let inv = 1.0 / d;
    (d, dx * inv, dy * inv)
}

/// The unit vector toward a coincident robot `j`: `(+1, 0)` when `i < j`, else `(-1, 0)`.
#[inline]
pub(crate) fn coincident_unit(robot_i: u32, robot_j: u32) -> [f64; 2] {
    if robot_i < robot_j { [1.0, 0.0] } else { [-1.0, 0.0] }
}

/// Robots per chunk of neighbour lists: chunks are filled in parallel, each into its
/// own buffer, and their layout depends on the swarm size alone.
pub const CHUNK_ROBOTS: usize = 256;

/// One chunk's neighbour lists: slots `start..start + offsets.len() - 1`.
#[derive(Debug, Clone, Default)]
pub struct NeighborChunk {
    /// The chunk's first slot.
    pub start: usize,
    /// Start of each robot's list in `items`, one more entry than robots.
    pub offsets: Vec<u32>,
    /// The lists' slots, one list after the other, each in the search's fixed order:
    /// 4 bytes a pair, the distances and unit vectors computed when read (a writer other
    /// than the search calls [`NeighborChunk::forget_offsets`]).
    pub items: Vec<u32>,
    /// Where [`NeighborChunk::found_offsets`] gives them: `p_j - p_i` of each entry of
    /// `items` (x, then y), at least as long as `items` (the rest is stale).
    dx: Vec<f64>,
    dy: Vec<f64>,
    /// Whether `dx` and `dy` hold the entries' offsets.
    found: bool,
}

impl NeighborChunk {
    /// The offsets `p_j - p_i` (the minimum image on a torus) of `items`' entries, from
    /// the positions the search found them from, where it kept them (x, then y; entry
    /// `e` of `items` is entry `e` of each): the search's own subtractions, so each is
    /// [`Space::offset`]'s bit for bit. `None` where lists were written otherwise.
    #[inline]
    #[must_use]
    pub fn found_offsets(&self) -> Option<(&[f64], &[f64])> {
        self.found.then(|| (&self.dx[..self.items.len()], &self.dy[..self.items.len()]))
    }

    /// Takes the offsets' columns out, for a search to write (they are then not found
    /// until [`NeighborChunk::put_offsets`]): their lengths are the search's own.
    pub fn take_offsets(&mut self) -> (Vec<f64>, Vec<f64>) {
        self.found = false;
        (std::mem::take(&mut self.dx), std::mem::take(&mut self.dy))
    }

    /// Puts the offsets' columns back; `found` says whether they hold the offset of
    /// every entry of `items` (see [`NeighborChunk::found_offsets`]), from the positions
    /// the search read.
    ///
    /// # Panics
    ///
    /// If `found` and a column is shorter than `items`.
    pub fn put_offsets(&mut self, dx: Vec<f64>, dy: Vec<f64>, found: bool) {
        assert!(!found || (dx.len() >= self.items.len() && dy.len() >= self.items.len()));
        (self.dx, self.dy, self.found) = (dx, dy, found);
    }

    /// Says that the offsets' columns no longer hold `items`' offsets: for a writer of
    /// `items` other than the search that kept them.
    pub fn forget_offsets(&mut self) {
        self.found = false;
    }
}

/// Every robot's neighbour list, in chunks of [`CHUNK_ROBOTS`] slots.
#[derive(Debug, Clone, Default)]
pub struct Neighbors {
    /// The chunks, in slot order.
    pub chunks: Vec<NeighborChunk>,
}

impl Neighbors {
    /// Empty lists for `count` robots, chunked.
    #[must_use]
    pub fn new(count: usize) -> Self {
        let chunks = (0..count.div_ceil(CHUNK_ROBOTS))
            .map(|c| {
                let start = c * CHUNK_ROBOTS;
                let n = CHUNK_ROBOTS.min(count - start);
                NeighborChunk { start, offsets: vec![0; n + 1], ..NeighborChunk::default() }
            })
            .collect();
        Self { chunks }
    }

    /// Lists given slot by slot (`lists[i]` is slot `i`'s neighbours, in the order a
    /// behaviour is to read them), laid out in chunks as a search lays them: for tests
    /// of a behaviour, and for callers with lists of their own.
    ///
    /// # Panics
    ///
    /// If a list names a slot out of range.
    #[must_use]
    pub fn from_lists(lists: &[Vec<u32>]) -> Self {
        let mut out = Self::new(lists.len());
        for chunk in &mut out.chunks {
            chunk.items.clear();
            for (local, list) in lists[chunk.start..chunk.start + chunk.offsets.len() - 1].iter().enumerate() {
                assert!(
                    list.iter().all(|&j| (j as usize) < lists.len()),
                    "slot {}: a neighbour out of range",
                    chunk.start + local
                );
                chunk.offsets[local] = chunk.items.len() as u32;
                chunk.items.extend_from_slice(list);
            }
            let n = chunk.offsets.len() - 1;
            chunk.offsets[n] = chunk.items.len() as u32;
        }
        out
    }

    /// Lists where every robot of `count` is every other's neighbour, in ascending order
    /// (the all-pairs search's order when all are in range).
    #[must_use]
    pub fn all_pairs(count: usize) -> Self {
        let lists: Vec<Vec<u32>> = (0..count as u32).map(|i| (0..count as u32).filter(|&j| j != i).collect()).collect();
        Self::from_lists(&lists)
    }

    /// The neighbours' slots of the robot in slot `i`, in the search's order.
    #[must_use]
    pub fn of(&self, i: usize) -> &[u32] {
        let chunk = &self.chunks[i / CHUNK_ROBOTS];
        let local = i - chunk.start;
        &chunk.items[chunk.offsets[local] as usize..chunk.offsets[local + 1] as usize]
    }

    /// The number of neighbour pairs listed (each pair twice, once from each end).
    #[must_use]
    pub fn total(&self) -> usize {
        self.chunks.iter().map(|c| c.items.len()).sum()
    }
}

/// Robot `i`'s neighbours in their list's order, each with its distance and unit
/// vector: read from the records of the block deciding, or computed from the positions
/// as they are read (the same numbers either way).
#[derive(Debug, Clone)]
pub struct NeighborIter<'a>(Source<'a>);

#[derive(Clone)]
enum Source<'a> {
    /// Computed from the positions: robot `robot` at `at`, its neighbours' slots.
    Computed {
        at: [f64; 2],
        robot: u32,
        heard: &'a [[f64; 2]],
        robots: &'a [u32],
        space: Space,
        min_d: f64,
        slots: std::slice::Iter<'a, u32>,
    },
    Records(Box<dyn RecordIter<'a> + 'a>),
}

impl std::fmt::Debug for Source<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Source::Computed { .. } => "Computed",
            Source::Records(_) => "Records",
        })
    }
}

/// A robot's records as [`Neighbor`]s (a boxed iterator, cloneable).
trait RecordIter<'a>: ExactSizeIterator<Item = Neighbor> {
    fn boxed_clone(&self) -> Box<dyn RecordIter<'a> + 'a>;
}

impl<'a, I: ExactSizeIterator<Item = Neighbor> + Clone + 'a> RecordIter<'a> for I {
    fn boxed_clone(&self) -> Box<dyn RecordIter<'a> + 'a> {
        Box::new(self.clone())
    }
}

impl<'a> Clone for Box<dyn RecordIter<'a> + 'a> {
    fn clone(&self) -> Self {
        self.boxed_clone()
    }
}

impl Iterator for NeighborIter<'_> {
    type Item = Neighbor;

    #[inline]
    fn next(&mut self) -> Option<Neighbor> {
        match &mut self.0 {
            Source::Records(it) => it.next(),
            Source::Computed { at, robot, heard, robots, space, min_d, slots } => {
                let j = *slots.next()?;
                let offset = space.offset(*at, heard[j as usize]);
                let other = if robots.is_empty() { j } else { robots[j as usize] };
                Some(Neighbor::at(*robot, other, j, offset, *min_d))
            }
        }
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        match &self.0 {
            Source::Records(it) => it.size_hint(),
            Source::Computed { slots, .. } => slots.size_hint(),
        }
    }
}

impl ExactSizeIterator for NeighborIter<'_> {}

/// Why a behaviour could not give robot `robot` a vector this step (a Python
/// behaviour's exception, say): reported through [`SwarmView::fail`], it ends the run
/// as a value, [`Failure`] in the engine's error.
#[derive(Debug, Clone, PartialEq)]
pub struct Failure {
    /// The behaviour's `kind`.
    pub kind: String,
    /// The robot number.
    pub robot: u32,
    /// What went wrong.
    pub message: String,
    /// The error behind it, for a caller that knows its type (Python's exception).
    pub cause: Option<Cause>,
}

/// The error behind a [`Failure`], shared; two causes are equal when they are the same
/// error.
#[derive(Clone)]
pub struct Cause(pub std::sync::Arc<dyn std::error::Error + Send + Sync>);

impl PartialEq for Cause {
    fn eq(&self, other: &Self) -> bool {
        std::sync::Arc::ptr_eq(&self.0, &other.0)
    }
}

impl std::fmt::Debug for Cause {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Cause({})", self.0)
    }
}

/// Where the behaviours of one run report failures during a step (each run has its
/// own); the first report stands.
#[derive(Debug, Default)]
pub struct Failures(std::sync::Mutex<Option<Failure>>);

impl Failures {
    /// Records `failure` unless one is recorded already.
    pub fn report(&self, failure: Failure) {
        self.0.lock().unwrap_or_else(std::sync::PoisonError::into_inner).get_or_insert(failure);
    }

    /// The failure recorded, if any, leaving none.
    pub fn take(&self) -> Option<Failure> {
        self.0.lock().unwrap_or_else(std::sync::PoisonError::into_inner).take()
    }
}

/// What every robot knows at one step: the snapshot all robots decide from, indexed by
/// slot.
///
/// Each neighbour list is in an order fixed by the positions alone: ascending from the
/// all-pairs search (model.md's reference order), the grid's cells row by row
/// otherwise. Sums over a list agree with the reference to rounding, and never depend
/// on the thread count.
#[derive(Debug, Clone, Copy)]
pub struct SwarmView<'a> {
    /// Positions of all robots.
    pub positions: &'a [[f64; 2]],
    /// Headings of all robots.
    pub headings: &'a [f64],
    /// The readings behaviours use (the true value plus any sensor model).
    pub readings: &'a [f64],
    /// Each robot's bearing from the previous step as a unit vector `(cos phi, sin
    /// phi)`: what it broadcast (initially its heading's).
    pub bearings: &'a [[f64; 2]],
    /// What the others heard of each robot this step (model.md's messages): the
    /// position it broadcast (with its localisation error), as late as the message
    /// delay makes it. What a behaviour reads of a neighbour `j`
    /// ([`SwarmView::heard_positions`]); its own state (`positions[i]`) is exact. Empty
    /// when no message model is configured: the others are heard as they are.
    pub heard_positions: &'a [[f64; 2]],
    /// The readings the others heard; empty without messages (then `readings`).
    pub heard_readings: &'a [f64],
    /// The bearings the others heard; empty without messages (then `bearings`).
    pub heard_bearings: &'a [[f64; 2]],
    /// The robot number in each slot; empty when slots are robot numbers.
    pub robots: &'a [u32],
    /// Every robot's neighbour list.
    pub neighbors: &'a Neighbors,
    /// Whether the offsets the lists kept ([`NeighborChunk::found_offsets`]) are those of
    /// `positions` on `space`, so that [`Records::fill`] may read them instead of
    /// finding them again: set by the engine for a step's decision (each robot then
    /// hears the others' true positions); `false` in [`SwarmView::new`].
    pub offsets_found: bool,
    /// The plane, or a torus.
    pub space: Space,
    /// `R_a`, the obstacle avoidance range, metres.
    pub avoid_range_m: f64,
    /// `R_s`, the communication range, metres.
    pub comm_range_m: f64,
    /// The step `k`.
    pub step: usize,
    /// The time of this step, seconds.
    pub time_s: f64,
    /// The run's seed (for per-step draws, [`crate::random`]).
    pub seed: u64,
    /// The neighbour records of the block of robots deciding (`None` elsewhere):
    /// [`SwarmView::neighbors_of`] reads them instead of recomputing.
    pub records: Option<&'a Records>,
    /// Every robot's sums over its neighbours, where the engine's search found them in
    /// place of the lists ([`crate::sums`]; then `neighbors` and the records' rows are
    /// not this step's, and only behaviours that read the sums alone run).
    pub sums: Option<&'a NeighborSums>,
    /// Where a behaviour reports that it failed ([`SwarmView::fail`]); `None` outside a
    /// run.
    pub failures: Option<&'a Failures>,
    /// The places a mission has marked so far (docs/missions.md), in the order marked;
    /// empty outside a mission.
    pub marks: &'a [[f64; 2]],
    /// The step the mission's current phase began at (0 outside a mission).
    pub phase_step: usize,
}

impl<'a> SwarmView<'a> {
    /// A view of `positions` and `readings` with the given neighbour lists, slots equal
    /// to robot numbers, on the plane, at step 0; the other fields at neutral values
    /// (headings and bearings empty, ranges infinite).
    #[must_use]
    pub fn new(positions: &'a [[f64; 2]], readings: &'a [f64], neighbors: &'a Neighbors) -> Self {
        SwarmView {
            positions,
            headings: &[],
            readings,
            bearings: &[],
            heard_positions: &[],
            heard_readings: &[],
            heard_bearings: &[],
            robots: &[],
            neighbors,
            offsets_found: false,
            space: Space::Plane,
            avoid_range_m: f64::INFINITY,
            comm_range_m: f64::INFINITY,
            step: 0,
            time_s: 0.0,
            seed: 0,
            records: None,
            sums: None,
            failures: None,
            marks: &[],
            phase_step: 0,
        }
    }

    /// The positions a behaviour reads its neighbours at: what they broadcast under a
    /// message model, else their positions.
    #[must_use]
    pub fn heard_positions(&self) -> &'a [[f64; 2]] {
        if self.heard_positions.is_empty() { self.positions } else { self.heard_positions }
    }

    /// The neighbours' readings as heard (else `readings`).
    #[must_use]
    pub fn heard_readings(&self) -> &'a [f64] {
        if self.heard_readings.is_empty() { self.readings } else { self.heard_readings }
    }

    /// The neighbours' bearings as heard (else `bearings`).
    #[must_use]
    pub fn heard_bearings(&self) -> &'a [[f64; 2]] {
        if self.heard_bearings.is_empty() { self.bearings } else { self.heard_bearings }
    }

    /// Reports that a behaviour failed at this step: the run stops after the step with
    /// `failure` as its error. Returns `false` where there is no run to stop (a view
    /// made by hand), and the caller must fail some other way.
    pub fn fail(&self, failure: Failure) -> bool {
        match self.failures {
            Some(f) => {
                f.report(failure);
                true
            }
            None => false,
        }
    }

    /// The robot number in slot `i`.
    #[inline]
    #[must_use]
    pub fn robot(&self, i: usize) -> u32 {
        if self.robots.is_empty() { i as u32 } else { self.robots[i] }
    }

    /// Robot `i`'s neighbours, in their list's order, with `d_ij` and `u_ij`.
    #[must_use]
    pub fn neighbors_of(&self, i: usize) -> NeighborIter<'a> {
        if let Some(r) = self.records
            && r.has_units()
            && r.robots().contains(&i)
        {
            return NeighborIter(Source::Records(Box::new(r.neighbors(i - r.robots().start))));
        }
        NeighborIter(Source::Computed {
            at: self.positions[i],
            robot: self.robot(i),
            heard: self.heard_positions(),
            robots: self.robots,
            space: self.space,
            min_d: self.min_distance_m(),
            slots: self.neighbors.of(i).iter(),
        })
    }

    /// This view with the neighbour records of `robots` in `records`.
    #[must_use]
    pub fn with_records<'b>(&self, records: &'b Records) -> SwarmView<'b>
    where
        'a: 'b,
    {
        SwarmView { records: Some(records), ..*self }
    }

    /// The block of robots deciding: the slots the records are of.
    #[must_use]
    pub fn block(&self) -> Range<usize> {
        self.records.map_or(0..0, Records::robots)
    }

    /// Robot `i`'s neighbours' slots, in their list's order.
    #[must_use]
    pub fn neighbor_indices(&self, i: usize) -> &'a [u32] {
        self.neighbors.of(i)
    }

    /// `1e-9 * R_a`: robots closer than this count as coincident (model.md).
    #[must_use]
    pub fn min_distance_m(&self) -> f64 {
        1e-9 * self.avoid_range_m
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

/// What a behaviour steers toward; the metrics use it to pick what to measure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Goal {
    /// Nothing measurable by itself (attract, disperse, user behaviours).
    None,
    /// The field's global maximum.
    Maximum,
    /// The field's global minimum.
    Minimum,
    /// The contour `value`, within `buffer`.
    Contour {
        /// `c`.
        value: f64,
        /// `b`.
        buffer: f64,
    },
    /// A point in the world.
    Point([f64; 2]),
    /// A feature of the field (docs/primitives.md), within `buffer` metres.
    Feature {
        /// Which.
        feature: Feature,
        /// How near counts as on it, metres.
        buffer: f64,
    },
}

/// The features the feature primitives seek.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Feature {
    /// A ridge's crest line.
    Ridge,
    /// A trench's floor line.
    Trench,
    /// A saddle point.
    Saddle,
    /// A front: the line where the gradient's magnitude is greatest across it.
    Front,
}

/// How a behaviour's vector is weighted before the sum (model.md step 4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weighting {
    /// `K_m`.
    pub gain: f64,
    /// Scale the vector to unit length before the gain.
    pub normalize: bool,
}

impl Default for Weighting {
    /// Gain 1, no normalisation: the thesis's equations as written.
    fn default() -> Self {
        Self { gain: 1.0, normalize: false }
    }
}

impl Weighting {
    /// `K * V`, or `K * V / |V|` when normalising.
    #[inline]
    #[must_use]
    pub fn apply(&self, v: [f64; 2]) -> [f64; 2] {
        let v = if self.normalize { normalized(v) } else { v };
        [self.gain * v[0], self.gain * v[1]]
    }

    /// Adds `K * V` (or `K * V / |V|`) to `sum`.
    #[inline]
    pub fn add_to(&self, sum: &mut [f64; 2], v: [f64; 2]) {
        let w = self.apply(v);
        sum[0] += w[0];
        sum[1] += w[1];
    }
}

/// `v / |v|`, or zero when `|v| < 1e-12` (model.md: "left at zero when shorter").
#[inline]
#[must_use]
pub fn normalized(v: [f64; 2]) -> [f64; 2] {
    let n = (v[0] * v[0] + v[1] * v[1]).sqrt();
    if n < 1e-12 { [0.0, 0.0] } else { [v[0] / n, v[1] / n] }
}

/// What a behaviour may check of the swarm that runs it ([`Describe::check_swarm`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwarmFacts {
    /// `swarm.count`.
    pub robots: usize,
    /// Whether the behaviours' sum is a velocity (`swarm.command = "velocity"`), not a
    /// bearing.
    pub velocity_command: bool,
    /// `R_s`, metres.
    pub comm_range_m: f64,
    /// `M_v`, m/s.
    pub speed_mps: f64,
}

/// What a behaviour needs of the engine, as one set of flags ([`Describe::needs`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Needs(u8);

impl Needs {
    /// Nothing beyond the view's positions, readings and neighbour slots.
    pub const NONE: Needs = Needs(0);
    /// The neighbours' distances and unit vectors (`d_ij`, `u_ij`): when no behaviour of
    /// a scenario needs them, the engine does not compute them (a square root and a
    /// division per neighbour).
    pub const UNIT_VECTORS: Needs = Needs(1);
    /// A discrete state per robot ([`Decide::decision`]), which recordings show: the
    /// engine asks for it when a recorder reads it.
    pub const STATES: Needs = Needs(2);

    /// Whether every flag of `other` is set here.
    #[must_use]
    pub fn contains(self, other: Needs) -> bool {
        self.0 & other.0 == other.0
    }
}

impl std::ops::BitOr for Needs {
    type Output = Needs;

    fn bitor(self, other: Needs) -> Needs {
        Needs(self.0 | other.0)
    }
}

/// What decides: a behaviour's world-frame vector for each robot from what it senses,
/// and (for a behaviour with states) the robot's state, in one pass.
pub trait Decide: Send + Sync {
    /// `V_m,i`, before weighting, for the robot in slot `i`.
    fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2];

    /// `K_m * V_m,i` as the engine adds it. Override when the weighting itself
    /// depends on the robot's situation (the contour's seeking branches).
    fn weighted(&self, i: usize, view: &SwarmView<'_>, weighting: Weighting) -> [f64; 2] {
        weighting.apply(self.vector(i, view))
    }

    /// `K_m * V_m,i` and robot `i`'s discrete state under this behaviour (the contour's
    /// branch: `-1` below, `0` on, `1` above), computed together: a behaviour with
    /// states ([`Needs::STATES`]) overrides it. The default is [`Decide::weighted`] and
    /// no state.
    fn decision(&self, i: usize, view: &SwarmView<'_>, weighting: Weighting) -> ([f64; 2], Option<i32>) {
        (self.weighted(i, view, weighting), None)
    }

    /// Adds `K_m * V_m,i` to `sums[k]` for every robot `i = block.start + k` of the
    /// block deciding (`view.block()`, whose neighbour records `view.records` holds).
    /// The default calls [`Decide::weighted`] robot by robot; the built-in behaviours
    /// loop over the records' columns instead ([`crate::blocks`] has their helpers).
    fn add_weighted(&self, view: &SwarmView<'_>, weighting: Weighting, sums: &mut [[f64; 2]]) {
        for (sum, i) in sums.iter_mut().zip(view.block()) {
            let w = self.weighted(i, view, weighting);
            sum[0] += w[0];
            sum[1] += w[1];
        }
    }

    /// Like [`Decide::add_weighted`], also writing each robot's state into `states[k]`
    /// where no behaviour before it in the scenario wrote one: what the engine calls,
    /// for a behaviour with [`Needs::STATES`], when a recorder reads the states. The
    /// default calls [`Decide::decision`] robot by robot. Its sums must be
    /// [`Decide::add_weighted`]'s bit for bit (a run must not depend on whether it is
    /// recorded): a behaviour with states that overrides one overrides both.
    fn add_decided(
        &self,
        view: &SwarmView<'_>,
        weighting: Weighting,
        sums: &mut [[f64; 2]],
        states: &mut [Option<i32>],
    ) {
        for ((sum, state), i) in sums.iter_mut().zip(states.iter_mut()).zip(view.block()) {
            let (w, s) = self.decision(i, view, weighting);
            sum[0] += w[0];
            sum[1] += w[1];
            if state.is_none() {
                *state = s;
            }
        }
    }
}

/// What describes a behaviour: its goal (for the metrics), what it needs of the engine,
/// and whether it can run on a swarm.
pub trait Describe {
    /// What the behaviour steers toward, for the metrics.
    fn goal(&self) -> Goal {
        Goal::None
    }

    /// What the behaviour needs of the engine. The default is
    /// [`Needs::UNIT_VECTORS`].
    fn needs(&self) -> Needs {
        Needs::UNIT_VECTORS
    }

    /// What the behaviour reads of its neighbours: the engine finds a swarm's sums in
    /// its search, without lists, where every behaviour reads those sums alone
    /// ([`crate::sums`]). The default is [`Reads::Lists`].
    fn reads(&self) -> Reads {
        Reads::Lists
    }

    /// Whether the behaviour can run on `swarm`: `Err((key, what is wrong))` names one
    /// of its own keys (the scenario names the table). The default accepts any swarm.
    fn check_swarm(&self, swarm: &SwarmFacts) -> Result<(), (&'static str, String)> {
        let _ = swarm;
        Ok(())
    }
}

/// One behaviour: what decides ([`Decide`]) and what describes it ([`Describe`]).
/// Implement those two; every type that does is a `Behavior`.
pub trait Behavior: Decide + Describe {}

impl<T: Decide + Describe + ?Sized> Behavior for T {}

/// The block's records, for a behaviour's [`Decide::add_weighted`].
///
/// # Panics
///
/// When the view holds no records (the engine always gives them).
pub fn block_records<'a>(view: &SwarmView<'a>) -> &'a Records {
    view.records.expect("the engine hands a block of records to add_weighted")
}

/// `sum over j in N_i of (s_j - s_i) * u_ij`, thesis Eq. 10 read as the text says
/// (find-max ascends; see model.md).
pub fn gradient_sum(i: usize, view: &SwarmView<'_>) -> [f64; 2] {
    let si = view.readings[i];
    let mut v = [0.0, 0.0];
    for n in view.neighbors_of(i) {
        let ds = view.heard_readings()[n.index as usize] - si;
        v[0] += ds * n.unit[0];
        v[1] += ds * n.unit[1];
    }
    v
}

/// `sum over j in N_i of u_ij`, thesis Eq. 5-8.
pub fn unit_sum(i: usize, view: &SwarmView<'_>) -> [f64; 2] {
    let mut v = [0.0, 0.0];
    for n in view.neighbors_of(i) {
        v[0] += n.unit[0];
        v[1] += n.unit[1];
    }
    v
}

/// `-v`.
#[inline]
#[must_use]
pub fn negated(v: [f64; 2]) -> [f64; 2] {
    [-v[0], -v[1]]
}

/// What the behaviours' unit tests share: a small swarm's view, and the check that a
/// behaviour's block path (the records, four robots wide, as the stepper runs it)
/// gives its per-robot vector.
#[cfg(test)]
pub(crate) mod testing {
    use super::{Behavior, Needs, Neighbors, SwarmView, Weighting};
    use crate::records::Records;

    /// A view of robots at `positions` reading `readings`, each in range of every other,
    /// with `R_a = avoid_range_m`; bearings east.
    pub(crate) fn view<'a>(
        positions: &'a [[f64; 2]],
        readings: &'a [f64],
        neighbors: &'a Neighbors,
        avoid_range_m: f64,
    ) -> SwarmView<'a> {
        static EAST: [[f64; 2]; 16] = [[1.0, 0.0]; 16];
        SwarmView {
            avoid_range_m,
            bearings: &EAST[..positions.len()],
            ..SwarmView::new(positions, readings, neighbors)
        }
    }

    /// Asserts that `b`'s block sums over every robot of `view` equal its `weighted`
    /// vectors to 1e-12 (the rounding model.md allows between the two).
    pub(crate) fn assert_block_agrees(b: &dyn Behavior, view: &SwarmView<'_>, weighting: Weighting) {
        let mut records = Records::default();
        records.fill(view, 0..view.len(), b.needs().contains(Needs::UNIT_VECTORS));
        let with = view.with_records(&records);
        let mut sums = vec![[0.0; 2]; view.len()];
        b.add_weighted(&with, weighting, &mut sums);
        // The one pass that also writes the states gives the same sums, and each robot's
        // state as `decision` does.
        let (mut decided, mut states) = (vec![[0.0; 2]; view.len()], vec![None; view.len()]);
        b.add_decided(&with, weighting, &mut decided, &mut states);
        assert_eq!(decided, sums, "add_decided's sums are add_weighted's");
        for (i, got) in sums.iter().enumerate() {
            let want = b.weighted(i, view, weighting);
            let close = (got[0] - want[0]).abs() <= 1e-12 * (1.0 + want[0].abs())
                && (got[1] - want[1]).abs() <= 1e-12 * (1.0 + want[1].abs());
            assert!(close, "robot {i}: block {got:?}, per robot {want:?}");
            let (v, state) = b.decision(i, view, weighting);
            assert_eq!(v, want, "robot {i}: decision's vector is weighted's");
            assert_eq!(states[i], state, "robot {i}: the block's state is decision's");
            assert_eq!(state.is_some(), b.needs().contains(Needs::STATES), "robot {i}: a state exactly when needed");
        }
    }

    /// Asserts `a` is `b` to 1e-12.
    pub(crate) fn assert_close(a: [f64; 2], b: [f64; 2]) {
        assert!((a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12, "{a:?} != {b:?}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimum_image_is_in_the_half_open_interval() {
        let t = Space::Torus { x0: 0.0, y0: -5.0, width: 10.0, height: 20.0 };
        assert_eq!(t.offset([1.0, 0.0], [9.0, 0.0]), [-2.0, 0.0]);
        assert_eq!(t.offset([9.0, 0.0], [1.0, 0.0]), [2.0, 0.0]);
        assert_eq!(t.offset([0.0, 0.0], [5.0, 10.0]), [-5.0, -10.0], "W/2 is -W/2");
        assert_eq!(t.offset([5.0, 10.0], [0.0, 0.0]), [-5.0, -10.0]);
        assert_eq!(Space::Plane.offset([1.0, 0.0], [9.0, 0.0]), [8.0, 0.0]);
    }

    #[test]
    fn wrapping_lands_in_the_domain() {
        let t = Space::Torus { x0: 0.0, y0: -5.0, width: 10.0, height: 20.0 };
        assert_eq!(t.wrap([10.5, 15.0]), [0.5, -5.0]);
        assert_eq!(t.wrap([-0.5, -5.5]), [9.5, 14.5]);
        let p = t.wrap([-1e-300, 3.0]);
        assert!(p[0] >= 0.0 && p[0] < 10.0, "{p:?}");
        assert_eq!(Space::Plane.wrap([-1.0, 99.0]), [-1.0, 99.0]);
        // Inside the domain `fmod` is not called: the same bits as with it, at the
        // edges of the half-open interval and beyond.
        let (lo, w) = (-5.0f64, 20.0f64);
        let with_fmod = |x: f64| {
            let mut r = (x - lo).rem_euclid(w);
            if r >= w {
                r -= w;
            }
            lo + r
        };
        let below = [f64::next_down(-5.0), -5.0 - 1e-15, -6.0, -24.9];
        let xs = [-5.0, -5.0 + 1e-15, -0.0, 0.0, 0.3, 15.0 - 1e-14, 15.0, 15.0 + 1e-14, 40.0, -30.0];
        let xs: Vec<f64> = xs.into_iter().chain(below).collect();
        for x in xs.into_iter().chain([f64::NAN, f64::INFINITY, -f64::INFINITY]) {
            assert_eq!(wrap_into(x, lo, w).to_bits(), with_fmod(x).to_bits(), "{x:e}");
        }
    }

    #[test]
    fn lists_given_by_hand_read_back_across_chunks() {
        let count = CHUNK_ROBOTS + 3;
        let lists: Vec<Vec<u32>> =
            (0..count as u32).map(|i| vec![(i + 1) % count as u32, (i + 7) % count as u32]).collect();
        let n = Neighbors::from_lists(&lists);
        assert_eq!(n.chunks.len(), 2);
        for (i, list) in lists.iter().enumerate() {
            assert_eq!(n.of(i), &list[..], "slot {i}");
        }
        assert_eq!(n.total(), 2 * count);
        let all = Neighbors::all_pairs(4);
        assert_eq!((all.of(0), all.of(3)), (&[1, 2, 3][..], &[0, 1, 2][..]));
    }

    #[test]
    fn records_and_computed_neighbours_agree_bit_for_bit() {
        let positions = [[0.0, 0.0], [1.0, 2.0], [1.0, 2.0], [-3.0, 0.5], [0.0, 1e-12]];
        let n = Neighbors::all_pairs(positions.len());
        let robots = [4, 2, 0, 1, 3];
        let view = SwarmView { robots: &robots, avoid_range_m: 2.0, ..SwarmView::new(&positions, &[0.0; 5], &n) };
        let mut records = Records::default();
        records.fill(&view, 1..4, true);
        let with = view.with_records(&records);
        for i in 0..positions.len() {
            let computed: Vec<Neighbor> = view.neighbors_of(i).collect();
            let read: Vec<Neighbor> = with.neighbors_of(i).collect();
            assert_eq!(computed, read, "slot {i}");
        }
        // Slots 1 and 2 coincide: robot 2 (slot 1) sees robot 0 (slot 2) to its left.
        let n12 = with.neighbors_of(1).find(|n| n.index == 2).unwrap();
        assert_eq!((n12.distance_m, n12.unit), (2e-9, [-1.0, 0.0]));
        let n21 = with.neighbors_of(2).find(|n| n.index == 1).unwrap();
        assert_eq!(n21.unit, [1.0, 0.0]);
    }

    #[test]
    fn close_pairs_are_counted_once_from_their_lower_slot() {
        // Seven robots (a group of four and one of three) with lists of unequal lengths,
        // so that rows hold padding; every pair closer than each threshold, by hand.
        let positions = [[0.0, 0.0], [0.5, 0.0], [0.0, 0.9], [3.0, 0.0], [3.2, 0.1], [9.0, 9.0], [0.3, 0.3]];
        let lists: Vec<Vec<u32>> = vec![vec![1, 2, 6, 3], vec![0, 6], vec![0], vec![4, 0], vec![3], vec![], vec![0, 1]];
        let n = Neighbors::from_lists(&lists);
        let view = SwarmView::new(&positions, &[0.0; 7], &n);
        let mut records = Records::default();
        records.fill(&view, 0..positions.len(), false);
        let d2 = |i: usize, j: usize| {
            let (dx, dy) = (positions[j][0] - positions[i][0], positions[j][1] - positions[i][1]);
            dx * dx + dy * dy
        };
        // At the largest thresholds the padding's offsets pass too.
        for below in [0.0, 0.2, 0.5, 1.0, 10.0, 1e301, f64::INFINITY] {
            let mut asked = vec![];
            let count = records.count_pairs_within(below, |i, j| {
                asked.push((i, j));
                i != 0
            });
            let mut close: Vec<(usize, usize)> = (0..positions.len())
                .flat_map(|i| lists[i].iter().map(move |&j| (i, j as usize)))
                .filter(|&(i, j)| i < j && d2(i, j) < below)
                .collect();
            asked.sort_unstable();
            close.sort_unstable();
            assert_eq!(asked, close, "below {below}");
            assert_eq!(count, close.iter().filter(|(i, _)| *i != 0).count() as u64, "below {below}");
        }
    }
}
