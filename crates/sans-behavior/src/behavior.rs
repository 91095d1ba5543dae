//! The `Behavior` trait and the read-only view of the swarm it decides from.

/// A robot `j` in robot `i`'s communication range, as seen from `i`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Neighbor {
    /// `j`.
    pub index: u32,
    /// `d_ij`, metres (never below `1e-9 * R_a`: coincident robots are pushed apart).
    pub distance_m: f64,
    /// `u_ij`, the unit vector from `i` toward `j`.
    pub unit: [f64; 2],
}

impl Neighbor {
    /// `j` as seen from `i`: `d_ij = sqrt(dx^2 + dy^2)` and `u_ij = (dx, dy) / d_ij`,
    /// where robots closer than `min_distance_m` count as if the higher index sat just
    /// to the right, at `min_distance_m` (model.md).
    #[inline]
    #[must_use]
    pub fn between(i: usize, pi: [f64; 2], j: usize, pj: [f64; 2], min_distance_m: f64) -> Self {
        let dx = pj[0] - pi[0];
        let dy = pj[1] - pi[1];
        let d = (dx * dx + dy * dy).sqrt();
        if d < min_distance_m {
            Neighbor { index: j as u32, distance_m: min_distance_m, unit: if i < j { [1.0, 0.0] } else { [-1.0, 0.0] } }
        } else {
            Neighbor { index: j as u32, distance_m: d, unit: [dx / d, dy / d] }
        }
    }
}

/// Robots per chunk of neighbour lists: chunks are filled in parallel, each into its
/// own buffer, and their layout depends on the swarm size alone.
pub const CHUNK_ROBOTS: usize = 256;

/// One chunk's neighbour lists: robots `start..start + offsets.len() - 1`.
#[derive(Debug, Clone, Default)]
pub struct NeighborChunk {
    /// The chunk's first robot.
    pub start: usize,
    /// Start of each robot's list in `items`, one more entry than robots.
    pub offsets: Vec<u32>,
    /// The lists' robot indices, one list after the other, each in the search's fixed
    /// order: 4 bytes a pair, the distances and unit vectors computed when read.
    pub items: Vec<u32>,
}

/// Every robot's neighbour list, in chunks of [`CHUNK_ROBOTS`] robots.
#[derive(Debug, Clone, Default)]
pub struct Neighbors {
    /// The chunks, in robot order.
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
                NeighborChunk { start, offsets: vec![0; n + 1], items: Vec::new() }
            })
            .collect();
        Self { chunks }
    }

    /// Robot `i`'s neighbours' indices, in the search's order.
    #[must_use]
    pub fn of(&self, i: usize) -> &[u32] {
        let chunk = &self.chunks[i / CHUNK_ROBOTS];
        let local = i - chunk.start;
        &chunk.items[chunk.offsets[local] as usize..chunk.offsets[local + 1] as usize]
    }
}

/// Robot `i`'s neighbours in their list's order, each with its distance and unit
/// vector: computed from the positions as it is read, or read from the records the
/// engine computed once for the robot deciding (the same numbers either way).
#[derive(Debug, Clone)]
pub struct NeighborIter<'a>(Source<'a>);

#[derive(Debug, Clone)]
enum Source<'a> {
    Computed {
        i: usize,
        pi: [f64; 2],
        positions: &'a [[f64; 2]],
        min_distance_m: f64,
        indices: std::slice::Iter<'a, u32>,
    },
    Records(std::slice::Iter<'a, Neighbor>),
}

impl Iterator for NeighborIter<'_> {
    type Item = Neighbor;

    #[inline]
    fn next(&mut self) -> Option<Neighbor> {
        match &mut self.0 {
            Source::Records(it) => it.next().copied(),
            Source::Computed { i, pi, positions, min_distance_m, indices } => {
                let j = *indices.next()? as usize;
                Some(Neighbor::between(*i, *pi, j, positions[j], *min_distance_m))
            }
        }
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        match &self.0 {
            Source::Records(it) => it.size_hint(),
            Source::Computed { indices, .. } => indices.size_hint(),
        }
    }
}

impl ExactSizeIterator for NeighborIter<'_> {}

/// What every robot knows at one step: the snapshot all robots decide from.
///
/// Each neighbour list is in an order fixed by the positions alone: ascending index
/// from the all-pairs search (model.md's reference order), the cells row by row from the
/// grid (ascending index within a cell). Sums over a list agree with the reference to
/// rounding, and never depend on the thread count.
#[derive(Debug, Clone, Copy)]
pub struct SwarmView<'a> {
    /// Positions of all robots.
    pub positions: &'a [[f64; 2]],
    /// Headings of all robots.
    pub headings: &'a [f64],
    /// The readings behaviours use (the true value plus any sensor model).
    pub readings: &'a [f64],
    /// Every robot's neighbour list.
    pub neighbors: &'a Neighbors,
    /// `R_a`, the obstacle avoidance range, metres.
    pub avoid_range_m: f64,
    /// `R_s`, the communication range, metres.
    pub comm_range_m: f64,
    /// The time of this step, seconds.
    pub time_s: f64,
    /// Robot `i`'s neighbour records, computed once while robot `i` decides (`None`
    /// elsewhere): [`SwarmView::neighbors_of`] reads them instead of recomputing.
    pub current: Option<(usize, &'a [Neighbor])>,
}

impl<'a> SwarmView<'a> {
    /// Robot `i`'s neighbours, in their list's order, with `d_ij` and `u_ij`.
    #[must_use]
    pub fn neighbors_of(&self, i: usize) -> NeighborIter<'a> {
        if let Some((c, records)) = self.current
            && c == i
        {
            return NeighborIter(Source::Records(records.iter()));
        }
        NeighborIter(Source::Computed {
            i,
            pi: self.positions[i],
            positions: self.positions,
            min_distance_m: self.min_distance_m(),
            indices: self.neighbors.of(i).iter(),
        })
    }

    /// This view with robot `i`'s neighbour records computed into `scratch` once, for
    /// the behaviours of robot `i` to read.
    #[must_use]
    pub fn deciding<'b>(&self, i: usize, scratch: &'b mut Vec<Neighbor>) -> SwarmView<'b>
    where
        'a: 'b,
    {
        let (pi, min_d) = (self.positions[i], self.min_distance_m());
        let indices = self.neighbors.of(i);
        scratch.clear();
        let positions = self.positions;
        scratch.extend(indices.iter().map(|&j| Neighbor::between(i, pi, j as usize, positions[j as usize], min_d)));
        SwarmView { current: Some((i, scratch.as_slice())), ..*self }
    }

    /// Robot `i`'s neighbours' indices, in their list's order.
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
    #[must_use]
    pub fn apply(&self, v: [f64; 2]) -> [f64; 2] {
        let v = if self.normalize { normalized(v) } else { v };
        [self.gain * v[0], self.gain * v[1]]
    }
}

/// `v / |v|`, or zero when `|v| < 1e-12` (model.md: "left at zero when shorter").
#[must_use]
pub fn normalized(v: [f64; 2]) -> [f64; 2] {
    let n = (v[0] * v[0] + v[1] * v[1]).sqrt();
    if n < 1e-12 { [0.0, 0.0] } else { [v[0] / n, v[1] / n] }
}

/// One behaviour: a world-frame vector for each robot from what it can sense.
pub trait Behavior: Send + Sync {
    /// `V_m,i`, before weighting.
    fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2];

    /// `K_m * V_m,i` as the engine adds it. Override when the weighting itself
    /// depends on the robot's situation (the contour's seeking branches).
    fn weighted(&self, i: usize, view: &SwarmView<'_>, weighting: Weighting) -> [f64; 2] {
        weighting.apply(self.vector(i, view))
    }

    /// What the behaviour steers toward, for the metrics.
    fn goal(&self) -> Goal {
        Goal::None
    }

    /// Robot `i`'s discrete state under this behaviour, for recordings (the contour's
    /// branch: `-1` below, `0` on, `1` above); `None` for a behaviour without states.
    fn state(&self, _i: usize, _view: &SwarmView<'_>) -> Option<i32> {
        None
    }
}

/// `sum over j in N_i of (s_j - s_i) * u_ij`, thesis Eq. 10 read as the text says
/// (find-max ascends; see model.md).
pub(crate) fn gradient_sum(i: usize, view: &SwarmView<'_>) -> [f64; 2] {
    let si = view.readings[i];
    let mut v = [0.0, 0.0];
    for n in view.neighbors_of(i) {
        let ds = view.readings[n.index as usize] - si;
        v[0] += ds * n.unit[0];
        v[1] += ds * n.unit[1];
    }
    v
}

/// `sum over j in N_i of u_ij`, thesis Eq. 5-8.
pub(crate) fn unit_sum(i: usize, view: &SwarmView<'_>) -> [f64; 2] {
    let mut v = [0.0, 0.0];
    for n in view.neighbors_of(i) {
        v[0] += n.unit[0];
        v[1] += n.unit[1];
    }
    v
}
