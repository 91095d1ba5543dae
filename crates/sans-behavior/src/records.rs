//! The neighbour records of a block of robots, laid out for four-wide arithmetic.
//!
//! The engine decides a block of consecutive slots at a time. Their records (each
//! neighbour's slot, offset, distance, `1 / d` and unit vector) are computed together
//! and stored *interleaved in groups of [`LANES`] robots*: row `r` of a group holds the
//! `r`-th neighbour of each of its four robots side by side, and is written once, its
//! squared distances, square roots and divisions four at a time. A behaviour then sums
//! one row at a time with one four-wide addition ([`block_sums`]): each lane adds its
//! own robot's terms in its list's order, so every sum has the bits of a plain loop over
//! that robot's list, and the four chains of additions run side by side instead of one
//! after the other.
//!
//! `wide`'s `f64x4` is four lanes on every target (two SSE2 halves, or one AVX
//! register when compiled for it); its additions, products, quotients and square
//! roots are correctly rounded in each lane, so the lane count changes no bit.

use std::ops::Range;

use wide::f64x4;

use crate::behavior::{CHUNK_ROBOTS, Neighbor, NeighborChunk, Space, SwarmView, Weighting, coincident_unit};

/// Robots per group: the lanes of the four-wide arithmetic.
pub const LANES: usize = 4;

/// Offsets in padding rows: far enough that the distance is never coincident, finite
/// so that every padded term stays finite (and is masked out).
const PAD: f64 = 1e150;

/// The neighbour records of a block of consecutive slots (see the module's text): each
/// column is a list of rows, a row the four lanes of a group. Record `m` (as
/// [`Records::of`] gives it) is lane `m % 4` of row `m / 4` ([`Records::at`]).
#[derive(Debug, Clone, Default)]
pub struct Records {
    start: usize,
    /// Records per robot of the block.
    counts: Vec<u32>,
    /// First row of each group, one more entry than groups.
    rows: Vec<u32>,
    /// `j`'s slot (in padding: the robot's own slot). Private, unlike the columns: the
    /// AVX2 gathers read at these slots unchecked, within the bound found when they were
    /// written ([`Records::index`] reads them).
    index: Vec<[u32; LANES]>,
    /// Every slot of `index` is below this, found when the records were filled and set
    /// once every row is written (0 where it was not found: then the AVX2 paths that
    /// gather at the slots are not taken).
    slots_below: usize,
    /// `p_j - p_i` (the minimum image on a torus), metres.
    pub dx: Vec<f64x4>,
    /// See `dx`.
    pub dy: Vec<f64x4>,
    /// `dx^2 + dy^2`.
    pub d2: Vec<f64x4>,
    /// Whether the columns below are computed (only when a behaviour reads them,
    /// [`crate::Describe::needs`] with [`crate::Needs::UNIT_VECTORS`]; else they are stale).
    units: bool,
    /// `d_ij`, metres (never below `1e-9 * R_a`).
    pub distance: Vec<f64x4>,
    /// `1 / d_ij`.
    pub inverse: Vec<f64x4>,
    /// `u_ij`, x component.
    pub ux: Vec<f64x4>,
    /// `u_ij`, y component.
    pub uy: Vec<f64x4>,
}

impl Records {
    /// No records, for the block of slots `robots`: where the engine's search found
    /// each robot's sums in place of its list ([`crate::sums`]), the behaviours read
    /// the block's slots here ([`SwarmView::block`]) and the sums there.
    pub fn empty(&mut self, robots: Range<usize>) {
        self.start = robots.start;
        self.units = false;
        self.slots_below = 0;
        self.counts.clear();
        self.counts.resize(robots.len(), 0);
        self.rows.clear();
        self.rows.resize(robots.len().div_ceil(LANES) + 1, 0);
        self.index.clear();
        for column in [&mut self.dx, &mut self.dy, &mut self.d2] {
            column.clear();
        }
    }

    /// The slots the records are of.
    #[must_use]
    pub fn robots(&self) -> Range<usize> {
        self.start..self.start + self.counts.len()
    }

    /// How many records the block's `k`-th robot (slot `start + k`) has.
    #[inline]
    #[must_use]
    pub fn count(&self, k: usize) -> usize {
        self.counts[k] as usize
    }

    /// Where the block's `k`-th robot's records are in the columns, in its list's order.
    #[inline]
    pub fn of(&self, k: usize) -> impl ExactSizeIterator<Item = usize> + Clone + use<> {
        let first = self.rows[k / LANES] as usize * LANES + k % LANES;
        (0..self.count(k)).map(move |r| first + r * LANES)
    }

    /// Record `m` of `column`.
    #[inline]
    #[must_use]
    pub fn at(column: &[f64x4], m: usize) -> f64 {
        column[m / LANES].as_array()[m % LANES]
    }

    /// Each row's four slots (`j`'s, or in padding the robot's own).
    #[inline]
    #[must_use]
    pub fn index(&self) -> &[[u32; LANES]] {
        &self.index
    }

    /// The block's `k`-th robot's mean of a sum `v` over its records: `v` divided by
    /// their count (`v` itself, zero, for none).
    #[inline]
    fn mean(&self, k: usize, v: [f64; 2]) -> [f64; 2] {
        let n = self.count(k);
        if n == 0 { v } else { [v[0] / n as f64, v[1] / n as f64] }
    }

    /// Record `m`'s neighbour slot.
    #[inline]
    #[must_use]
    pub fn slot(&self, m: usize) -> u32 {
        self.index[m / LANES][m % LANES]
    }

    fn set(column: &mut [f64x4], m: usize, x: f64) {
        column[m / LANES].as_mut_array()[m % LANES] = x;
    }

    /// Whether every slot of the records is below `n` (as found when they were filled;
    /// `false` where that was not found).
    #[inline]
    fn slots_within(&self, n: usize) -> bool {
        self.slots_below > 0 && self.slots_below <= n
    }

    /// Whether `distance`, `inverse`, `ux` and `uy` are computed.
    #[must_use]
    pub fn has_units(&self) -> bool {
        self.units
    }

    /// Computes the records of slots `robots` from the view's positions and lists: the
    /// slots, offsets and squared distances, and with `units` the distances, their
    /// inverses and the unit vectors.
    pub fn fill(&mut self, view: &SwarmView<'_>, robots: Range<usize>, units: bool) {
        self.fill_as(view, robots, units, has_avx2());
    }

    /// [`Records::fill`], with the AVX2 transposes of kept offsets or without (`vector`
    /// only where the CPU has AVX2).
    #[allow(unsafe_code, reason = "the AVX2 maximum is called only where the CPU has AVX2")]
    fn fill_as(&mut self, view: &SwarmView<'_>, robots: Range<usize>, units: bool, vector: bool) {
        self.units = units;
        self.start = robots.start;
        self.counts.clear();
        let chunk = chunk_holding(view, robots.clone());
        // Set once the rows are written (a fill that fails part way leaves 0).
        self.slots_below = 0;
        let mut bound = 0;
        match chunk {
            // A block within one chunk (as the engine's are): its lists' lengths are the
            // differences of the chunk's starts, and its lists one run of the chunk's
            // slots, whose greatest (with the padding's, the block's own slots and 0)
            // bounds every slot of the rows.
            Some(c) => {
                let starts = &c.offsets[robots.start - c.start..=robots.end - c.start];
                self.counts.extend(starts.windows(2).map(|w| w[1] - w[0]));
                #[cfg(target_arch = "x86_64")]
                if vector {
                    let items = &c.items[starts[0] as usize..starts[starts.len() - 1] as usize];
                    // SAFETY: the CPU has AVX2 (`vector`, the caller's promise).
                    let most = unsafe { avx2::most_of(items) } as usize;
                    bound = (most + 1).max(robots.end);
                }
            }
            None => self.counts.extend(robots.clone().map(|i| view.neighbors.of(i).len() as u32)),
        }
        self.rows.clear();
        self.rows.push(0);
        for group in self.counts.chunks(LANES) {
            let last = self.rows[self.rows.len() - 1];
            self.rows.push(last + group.iter().copied().max().unwrap_or(0));
        }
        let total = self.rows[self.rows.len() - 1] as usize;
        let columns = [
            &mut self.dx,
            &mut self.dy,
            &mut self.d2,
            &mut self.distance,
            &mut self.inverse,
            &mut self.ux,
            &mut self.uy,
        ];
        // Every row of every lane is written below: the columns are only made as long
        // (not cleared and zeroed first).
        for column in columns.into_iter().take(if units { 7 } else { 3 }) {
            column.truncate(total);
            column.resize(total, f64x4::ZERO);
        }
        self.index.truncate(total);
        self.index.resize(total, [0; LANES]);
        let space = view.space;
        if let Some(found) = chunk.and_then(|c| Self::found_offsets(view, c)) {
            self.copy_rows(robots, units, found, vector);
        } else if let Space::Plane = space {
            let plane = vector.then_some(bound);
            self.fill_rows(view, robots, units, plane, |pi, pj| [pj[0] - pi[0], pj[1] - pi[1]]);
        } else {
            self.fill_rows(view, robots, units, None, |pi, pj| space.offset(pi, pj));
        }
        self.slots_below = bound;
        if !units {
            return;
        }
        // Coincident robots (rare): the floor distance and the direction by robot number.
        let min_d = view.min_distance_m();
        let below = self.distance.iter().fold(f64x4::ZERO, |any, d| any | d.simd_lt(f64x4::splat(min_d)));
        if below.any() {
            for k in 0..self.counts.len() {
                let ri = view.robot(self.start + k);
                for m in self.of(k) {
                    if Self::at(&self.distance, m) < min_d {
                        let u = coincident_unit(ri, view.robot(self.slot(m) as usize));
                        Self::set(&mut self.distance, m, min_d);
                        Self::set(&mut self.inverse, m, 1.0 / min_d);
                        Self::set(&mut self.ux, m, u[0]);
                        Self::set(&mut self.uy, m, u[1]);
                    }
                }
            }
        }
    }

    /// Where the search kept the offsets of `chunk`'s lists (the chunk holding the
    /// block) and the view says they are its positions' ([`SwarmView::offsets_found`];
    /// each robot hears the others' true positions): the chunk and its offsets' columns.
    fn found_offsets<'v>(
        view: &SwarmView<'v>,
        chunk: &'v NeighborChunk,
    ) -> Option<(&'v NeighborChunk, &'v [f64], &'v [f64])> {
        if !view.offsets_found || !view.heard_positions.is_empty() {
            return None;
        }
        let (dx, dy) = chunk.found_offsets()?;
        Some((chunk, dx, dy))
    }

    /// [`Records::fill_rows`] from the offsets the search kept (`found`): the same
    /// rows, each entry's offset read where `fill_rows` computes it by the same
    /// subtractions. A lane's list is a run of the chunk's columns: with `vector` (and a CPU with AVX2), the
    /// rows up to the group's shortest list (in fours) are 4x4 transposes of the four
    /// lanes' runs; the rest of each run is copied into its lane (then its padding).
    /// The rows' squared distances (and units) are then found four at a time.
    #[allow(unsafe_code, reason = "the AVX2 transposes are called only where the CPU has AVX2")]
    fn copy_rows(
        &mut self,
        robots: Range<usize>,
        units: bool,
        (chunk, dx, dy): (&NeighborChunk, &[f64], &[f64]),
        vector: bool,
    ) {
        let count = robots.len();
        let vector = vector && has_avx2();
        for g in 0..count.div_ceil(LANES) {
            let (first, end) = (self.rows[g] as usize, self.rows[g + 1] as usize);
            let lanes = (count - g * LANES).min(LANES);
            // Each lane's run of the chunk's columns (none past the block's robots).
            let runs: [(usize, usize); LANES] = std::array::from_fn(|l| {
                let local = robots.start + g * LANES + l - chunk.start;
                if l < lanes { (chunk.offsets[local] as usize, chunk.offsets[local + 1] as usize) } else { (0, 0) }
            });
            // Where the CPU has AVX2, the rows up to the shortest list (in fours) are
            // the transposes of the four lanes' runs, four entries of each at a time.
            let every = runs.iter().map(|(from, to)| to - from).min().unwrap_or(0);
            let whole = if vector { every - every % LANES } else { 0 };
            #[cfg(target_arch = "x86_64")]
            if whole > 0 {
                let from = runs.map(|(from, _)| from);
                let rows = first..first + whole;
                // SAFETY: the CPU has AVX2 (`vector`, checked; `whole` is 0 without).
                unsafe {
                    avx2::transpose(&mut self.dx[rows.clone()], dx, from);
                    avx2::transpose(&mut self.dy[rows.clone()], dy, from);
                    avx2::transpose_slots(&mut self.index[rows], &chunk.items, from);
                }
            }
            for (l, &(from, to)) in runs.iter().enumerate() {
                // Past the block's robots: slot 0 and `PAD`; past a list: its own slot.
                let pad_slot = if l < lanes { (robots.start + g * LANES + l) as u32 } else { 0 };
                // `whole` is at most every lane's length (0 past the block's robots).
                let (first, from) = (first + whole, from + whole);
                let listed = first + (to - from);
                let lane = |column: &mut [f64x4], values: &[f64]| {
                    for (row, &v) in column[first..listed].iter_mut().zip(values) {
                        row.as_mut_array()[l] = v;
                    }
                    for row in &mut column[listed..end] {
                        row.as_mut_array()[l] = PAD;
                    }
                };
                lane(&mut self.dx, &dx[from..to]);
                lane(&mut self.dy, &dy[from..to]);
                for (row, &j) in self.index[first..listed].iter_mut().zip(&chunk.items[from..to]) {
                    row[l] = j;
                }
                for row in &mut self.index[listed..end] {
                    row[l] = pad_slot;
                }
            }
            #[cfg(target_arch = "x86_64")]
            if vector {
                // SAFETY: the CPU has AVX2 (`vector`, checked).
                unsafe { avx2::finish_rows(self, first..end, units) };
                continue;
            }
            for row in first..end {
                let (x, y) = (self.dx[row], self.dy[row]);
                self.d2[row] = x * x + y * y;
                if units {
                    self.write_units(row);
                }
            }
        }
    }

    /// Row `row`'s distances, inverses and unit vectors from its offsets and squared
    /// distances.
    #[inline]
    fn write_units(&mut self, row: usize) {
        let d = self.d2[row].sqrt();
        let inv = f64x4::ONE / d;
        (self.distance[row], self.inverse[row], self.ux[row], self.uy[row]) =
            (d, inv, self.dx[row] * inv, self.dy[row] * inv);
    }

    /// Row `row` from its slots and offsets: its squared distances and, with `units`,
    /// its distances, inverses and unit vectors.
    #[inline]
    fn write_row(&mut self, row: usize, index: [u32; LANES], x: [f64; LANES], y: [f64; LANES], units: bool) {
        let (x, y) = (f64x4::new(x), f64x4::new(y));
        (self.index[row], self.dx[row], self.dy[row], self.d2[row]) = (index, x, y, x * x + y * y);
        if units {
            self.write_units(row);
        }
    }

    /// The rows of [`Records::fill`], a group of four robots at a time: row `r` of a
    /// group is each lane's `r`-th neighbour (past a lane's list: its own slot and
    /// offsets of `PAD`; past the block's robots: slot 0 and `PAD`), written whole,
    /// with its squared distances and, with `units`, its distances, inverses and unit
    /// vectors (`offset(p_i, p_j)` is `p_j - p_i`, the minimum image on a torus).
    ///
    /// With `plane` (the plane's plain differences, a CPU with AVX2, and the bound on
    /// the block's slots, 0 where none was found), the rows of a group of four up to its
    /// shortest list read each lane's neighbour position by one 16-byte load and find
    /// the four offsets by two unpacks and two subtractions, the same subtractions as
    /// `offset`'s.
    #[allow(unsafe_code, reason = "the AVX2 rows are called only where the CPU has AVX2")]
    fn fill_rows(
        &mut self,
        view: &SwarmView<'_>,
        robots: Range<usize>,
        units: bool,
        plane: Option<usize>,
        offset: impl Fn([f64; 2], [f64; 2]) -> [f64; 2],
    ) {
        let (positions, heard) = (view.positions, view.heard_positions());
        let count = robots.len();
        for g in 0..count.div_ceil(LANES) {
            let (first, end) = (self.rows[g] as usize, self.rows[g + 1] as usize);
            let lanes = (count - g * LANES).min(LANES);
            let own: [usize; LANES] = std::array::from_fn(|l| robots.start + g * LANES + l.min(lanes - 1));
            let lists: [&[u32]; LANES] =
                std::array::from_fn(|l| if l < lanes { view.neighbors.of(own[l]) } else { &[] });
            let pi: [[f64; 2]; LANES] = own.map(|i| positions[i]);
            let every =
                if plane.is_some() && lanes == LANES { lists.iter().map(|l| l.len()).min().unwrap_or(0) } else { 0 };
            let done = self.plane_rows(first..first + every, lists, (heard, plane.unwrap_or(0)), pi, units);
            for (r, row) in (first..end).enumerate().skip(done) {
                let (mut index, mut x, mut y) = ([0; LANES], [PAD; LANES], [PAD; LANES]);
                for l in 0..LANES {
                    if let Some(&j) = lists[l].get(r) {
                        let o = offset(pi[l], heard[j as usize]);
                        (index[l], x[l], y[l]) = (j, o[0], o[1]);
                    } else if l < lanes {
                        index[l] = own[l] as u32;
                    }
                }
                self.write_row(row, index, x, y, units);
            }
        }
    }

    /// [`Records::fill_rows`]' rows `rows` of a group of four (each lane's list at least
    /// as long) in AVX2, on the plane: returns how many it wrote, all of them, or none
    /// where the CPU has no AVX2 or the block's slots are not all known to be within
    /// `heard` (`bound`, 0 for not known; the caller then writes them one lane at a time).
    #[allow(unsafe_code, reason = "called only where the CPU has AVX2")]
    fn plane_rows(
        &mut self,
        rows: Range<usize>,
        lists: [&[u32]; LANES],
        (heard, bound): (&[[f64; 2]], usize),
        pi: [[f64; 2]; LANES],
        units: bool,
    ) -> usize {
        #[cfg(target_arch = "x86_64")]
        if !rows.is_empty() && has_avx2() && bound > 0 && bound <= heard.len() {
            let runs = lists.map(|l| &l[..rows.len()]);
            // SAFETY: the CPU has AVX2, and every slot of the block is within `heard`
            // (checked just above).
            unsafe { avx2::plane_rows(self, rows.start, runs, heard, pi, units) };
            return rows.len();
        }
        let _ = (rows, lists, heard, bound, pi, units);
        0
    }

    /// Row `row`'s distances, inverses and unit vectors, computed from its offsets as
    /// [`Records::fill`] computes them with `units` (for a behaviour that needs them in
    /// a few rows only): the coincident lanes (rare) take the floor distance and the
    /// direction by robot number.
    #[must_use]
    pub fn units_of_row(&self, view: &SwarmView<'_>, group: usize, row: usize) -> [f64x4; 4] {
        let (x, y) = (self.dx[row], self.dy[row]);
        let mut d = self.d2[row].sqrt();
        let mut inv = f64x4::ONE / d;
        let (mut ux, mut uy) = (x * inv, y * inv);
        let min_d = view.min_distance_m();
        let coincident = d.simd_lt(f64x4::splat(min_d)).to_bitmask();
        if coincident != 0 {
            let (dd, ii, xx, yy) = (d.as_mut_array(), inv.as_mut_array(), ux.as_mut_array(), uy.as_mut_array());
            for lane in (0..LANES).filter(|l| coincident & (1 << l) != 0) {
                let k = group * LANES + lane;
                let ri = view.robot(self.start + k.min(self.counts.len() - 1));
                let u = coincident_unit(ri, view.robot(self.index[row][lane] as usize));
                (dd[lane], ii[lane], xx[lane], yy[lane]) = (min_d, 1.0 / min_d, u[0], u[1]);
            }
        }
        [d, inv, ux, uy]
    }

    /// The least `dx^2 + dy^2` over the block's records (infinite when there are
    /// none): with every block's, the least distance between two neighbours, squared.
    #[must_use]
    #[allow(unsafe_code, reason = "the AVX2 path is called only where the CPU has AVX2")]
    pub fn least_squared(&self) -> f64 {
        #[cfg(target_arch = "x86_64")]
        if has_avx2() {
            // SAFETY: the CPU has AVX2, checked just above.
            return unsafe { avx2::least_of(&self.d2) };
        }
        least_of(&self.d2)
    }

    /// Counts the pairs `(i, j)` with `i < j` (slots) among the records with `dx^2 +
    /// dy^2 < below` for which `new(i, j)` holds (each pair once: from its lower slot);
    /// `new` is asked of those pairs only.
    pub fn count_pairs_within(&self, below: f64, mut new: impl FnMut(usize, usize) -> bool) -> u64 {
        let b = f64x4::splat(below);
        // Padding is never a pair: a row past a robot's list holds its own slot, a lane
        // past the block's robots slot 0, neither above the lane's robot.
        let mut count = 0;
        for g in 0..self.counts.len().div_ceil(LANES) {
            let (first, end) = (self.rows[g] as usize, self.rows[g + 1] as usize);
            let base = self.start + g * LANES;
            for row in first..end {
                // Most rows hold no close pair: one test of four lanes passes them by.
                let mut mask = self.d2[row].simd_lt(b).to_bitmask();
                while mask != 0 {
                    let lane = mask.trailing_zeros() as usize;
                    mask &= mask - 1;
                    let (i, j) = (base + lane, self.index[row][lane] as usize);
                    count += u64::from(j > i && new(i, j));
                }
            }
        }
        count
    }

    /// The block's `k`-th robot's records as [`Neighbor`]s.
    pub(crate) fn neighbors(&self, k: usize) -> impl ExactSizeIterator<Item = Neighbor> + Clone + '_ {
        self.of(k).map(|m| Neighbor {
            index: self.slot(m),
            distance_m: Self::at(&self.distance, m),
            unit: [Self::at(&self.ux, m), Self::at(&self.uy, m)],
        })
    }

    /// Four lanes of `data` at row `row`'s neighbours (`data[index[row][l]]`).
    #[inline]
    #[must_use]
    pub fn gather(&self, data: &[f64], row: usize) -> f64x4 {
        let j = self.index[row];
        f64x4::new([data[j[0] as usize], data[j[1] as usize], data[j[2] as usize], data[j[3] as usize]])
    }

    /// Four lanes of `data` at the group's own robots (`data[start + 4 g + l]`; lanes
    /// past the block's end read its last robot's).
    #[inline]
    #[must_use]
    pub fn own(&self, data: &[f64], group: usize) -> f64x4 {
        let last = self.start + self.counts.len() - 1;
        let at = |l: usize| data[(self.start + group * LANES + l).min(last)];
        f64x4::new([at(0), at(1), at(2), at(3)])
    }
}

/// The least lane of `rows` (infinite for none): a squared distance is never NaN or
/// `-0`, so any order of the minima gives the same bits.
fn least_of(rows: &[f64x4]) -> f64 {
    let least = rows.iter().fold(f64x4::splat(f64::INFINITY), |m, d| m.fast_min(*d));
    least.to_array().into_iter().fold(f64::INFINITY, f64::min)
}

/// Whether the CPU has AVX2 (found at run time; `false` off x86-64).
fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::arch::is_x86_feature_detected!("avx2");
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// The chunk of the view's lists that holds every slot of `robots` (as the engine's
/// blocks are held), if one does and `robots` is not empty.
fn chunk_holding<'v>(view: &SwarmView<'v>, robots: Range<usize>) -> Option<&'v NeighborChunk> {
    let chunk = view.neighbors.chunks.get(robots.start / CHUNK_ROBOTS)?;
    // `Neighbors::of` finds a slot's list in chunk `slot / CHUNK_ROBOTS`: every slot of
    // the block in this chunk's range, and in this chunk by that rule too.
    let one = !robots.is_empty() && (robots.end - 1) / CHUNK_ROBOTS == robots.start / CHUNK_ROBOTS;
    (one && robots.start >= chunk.start && robots.end < chunk.start + chunk.offsets.len()).then_some(chunk)
}

/// The four-lane transposes of [`Records::fill`] where the CPU has AVX2.
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code, reason = "unaligned loads of the chunk's columns and stores of whole rows")]
mod avx2 {
    use std::arch::x86_64::{
        __m256d, _CMP_LT_OQ, _mm_loadu_pd, _mm_loadu_si128, _mm_storeu_si128, _mm_unpackhi_epi32, _mm_unpackhi_epi64,
        _mm_unpacklo_epi32, _mm_unpacklo_epi64, _mm256_add_pd, _mm256_and_pd, _mm256_castsi256_pd, _mm256_cmp_pd,
        _mm256_cmpgt_epi64, _mm256_div_pd, _mm256_loadu_pd, _mm256_min_pd, _mm256_movemask_pd, _mm256_mul_pd,
        _mm256_permute2f128_pd, _mm256_set_m128d, _mm256_set_pd, _mm256_set1_epi64x, _mm256_set1_pd,
        _mm256_setr_epi64x, _mm256_setr_pd, _mm256_setzero_pd, _mm256_sqrt_pd, _mm256_storeu_pd, _mm256_sub_pd,
        _mm256_unpackhi_pd, _mm256_unpacklo_pd, _mm256_xor_pd,
    };

    use std::ops::Range;

    use super::{LANES, Records};
    use wide::f64x4;

    /// Rows `rows` of `records`' squared distances and, with `units`, distances,
    /// inverses and unit vectors from their offsets, by `write_row`'s operations in the
    /// same order, four lanes an instruction.
    #[target_feature(enable = "avx2")]
    pub(super) fn finish_rows(records: &mut Records, rows: Range<usize>, units: bool) {
        assert!(rows.end <= records.dx.len() && rows.end <= records.dy.len() && rows.end <= records.d2.len());
        assert!(
            !units
                || [&records.distance, &records.inverse, &records.ux, &records.uy].iter().all(|c| rows.end <= c.len())
        );
        let load = |column: &[f64x4], row: usize| {
            // SAFETY: a row is four contiguous f64.
            unsafe { _mm256_loadu_pd(column[row].as_array().as_ptr()) }
        };
        for row in rows {
            let offsets = (load(&records.dx, row), load(&records.dy, row));
            finish_row(records, row, offsets, units);
        }
    }

    /// Row `row`'s squared distances from its offsets `(x, y)` and, with `units`, its
    /// distances, inverses and unit vectors, stored in `records`' columns
    /// (`Records::write_units`' operations in its order).
    #[inline]
    #[target_feature(enable = "avx2")]
    fn finish_row(records: &mut Records, row: usize, (x, y): (__m256d, __m256d), units: bool) {
        let d2 = _mm256_add_pd(_mm256_mul_pd(x, x), _mm256_mul_pd(y, y));
        store(&mut records.d2, row, d2);
        if units {
            let d = _mm256_sqrt_pd(d2);
            let inv = _mm256_div_pd(_mm256_set1_pd(1.0), d);
            store(&mut records.distance, row, d);
            store(&mut records.inverse, row, inv);
            store(&mut records.ux, row, _mm256_mul_pd(x, inv));
            store(&mut records.uy, row, _mm256_mul_pd(y, inv));
        }
    }

    /// `v` into row `row` of `column`.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn store(column: &mut [f64x4], row: usize, v: __m256d) {
        // SAFETY: a row is four contiguous f64.
        unsafe { _mm256_storeu_pd(column[row].as_mut_array().as_mut_ptr(), v) };
    }

    /// [`super::least_of`], four lanes an instruction.
    #[target_feature(enable = "avx2")]
    pub(super) fn least_of(rows: &[f64x4]) -> f64 {
        let mut least = _mm256_set1_pd(f64::INFINITY);
        for row in rows {
            // SAFETY: a row is four contiguous f64.
            least = _mm256_min_pd(least, unsafe { _mm256_loadu_pd(row.as_array().as_ptr()) });
        }
        // SAFETY: a register of four f64 is the array of them.
        let lanes = unsafe { std::mem::transmute::<__m256d, [f64; 4]>(least) };
        lanes.into_iter().fold(f64::INFINITY, f64::min)
    }

    /// The greatest slot of `slots` (0 for none), eight an instruction.
    #[target_feature(enable = "avx2")]
    pub(super) fn most_of(slots: &[u32]) -> u32 {
        slots.iter().copied().fold(0, u32::max)
    }

    /// [`super::Records::plane_rows`]: row `first + r` of `records` gets lane `l`'s slot
    /// `runs[l][r]`, its offset `heard[j] - pi[l]` (each position one 16-byte load),
    /// its squared distance and, with `units`, its distance, inverse and unit vector,
    /// by the operations of `write_row` in the same order.
    ///
    /// # Safety
    /// Every slot of `runs` is within `heard`.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn plane_rows(
        records: &mut Records,
        first: usize,
        runs: [&[u32]; LANES],
        heard: &[[f64; 2]],
        pi: [[f64; 2]; LANES],
        units: bool,
    ) {
        let rows = runs[0].len();
        assert!(runs.iter().all(|run| run.len() == rows) && first + rows <= records.index.len());
        assert!(!units || first + rows <= records.uy.len());
        let base = heard.as_ptr().cast::<f64>();
        let px = _mm256_setr_pd(pi[0][0], pi[1][0], pi[2][0], pi[3][0]);
        let py = _mm256_setr_pd(pi[0][1], pi[1][1], pi[2][1], pi[3][1]);
        for r in 0..rows {
            let row = first + r;
            let slots = runs.map(|run| run[r]);
            records.index[row] = slots;
            // SAFETY: every slot is within `heard` (the caller's promise), and a slot's
            // position is two contiguous f64.
            let [p0, p1, p2, p3] = slots.map(|j| unsafe { _mm_loadu_pd(base.add(2 * j as usize)) });
            let (a, b) = (_mm256_set_m128d(p2, p0), _mm256_set_m128d(p3, p1));
            let (x, y) = (_mm256_sub_pd(_mm256_unpacklo_pd(a, b), px), _mm256_sub_pd(_mm256_unpackhi_pd(a, b), py));
            store(&mut records.dx, row, x);
            store(&mut records.dy, row, y);
            finish_row(records, row, (x, y), units);
        }
    }

    /// [`super::block_sums`] of `data` at each record's slot, handed to `each(k, sum)`.
    ///
    /// # Safety
    /// Every slot of `r.index` is within `data`.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn block_sums_of(r: &Records, data: &[[f64; 2]], each: impl FnMut(usize, [f64; 2])) {
        let base = data.as_ptr().cast::<f64>();
        let gather = |_: usize, row: usize| {
            // SAFETY: every slot is within `data` (the caller's promise), and a slot's
            // pair is two contiguous f64.
            let [p0, p1, p2, p3] = r.index[row].map(|j| unsafe { _mm_loadu_pd(base.add(2 * j as usize)) });
            // (x0, y0, x2, y2) and (x1, y1, x3, y3), then unpacked.
            let (a, b) = (_mm256_set_m128d(p2, p0), _mm256_set_m128d(p3, p1));
            (_mm256_unpacklo_pd(a, b), _mm256_unpackhi_pd(a, b))
        };
        // SAFETY: the CPU has AVX2 (this function's feature).
        unsafe { sums(r, |_| true, gather, each) };
    }

    /// [`super::block_sums`] of the rows of two of the records' columns.
    #[target_feature(enable = "avx2")]
    pub(super) fn block_sums_of_rows(r: &Records, xs: &[f64x4], ys: &[f64x4], each: impl FnMut(usize, [f64; 2])) {
        let rows = r.rows.last().map_or(0, |&n| n as usize);
        assert!(xs.len() >= rows && ys.len() >= rows);
        let (x, y) = (xs.as_ptr().cast::<f64>(), ys.as_ptr().cast::<f64>());
        // SAFETY: every row is below `rows` (asserted within both columns), and a row
        // is four contiguous f64.
        let load = |_: usize, row: usize| unsafe { (_mm256_loadu_pd(x.add(4 * row)), _mm256_loadu_pd(y.add(4 * row))) };
        // SAFETY: the CPU has AVX2 (this function's feature).
        unsafe { sums(r, |_| true, load, each) };
    }

    /// [`super::gradient_sums`]: `(s_j - s_i) u_ij`, with `s_i` the group's own
    /// `readings` and `s_j` the records' slots in `heard`.
    ///
    /// # Safety
    /// Every slot of `r.index` is within `heard`.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn gradient_sums(
        r: &Records,
        readings: &[f64],
        heard: &[f64],
        each: impl FnMut(usize, [f64; 2]),
    ) {
        let rows = r.rows.last().map_or(0, |&n| n as usize);
        assert!(r.ux.len() >= rows && r.uy.len() >= rows);
        let (ux, uy, s) = (r.ux.as_ptr().cast::<f64>(), r.uy.as_ptr().cast::<f64>(), heard.as_ptr());
        let term = |g: usize, row: usize| {
            let si = r.own(readings, g).to_array();
            let j = r.index[row].map(|j| j as usize);
            // SAFETY: every slot is within `heard` (the caller's promise) and every row
            // below `rows` (asserted within both columns); a row is four contiguous f64.
            unsafe {
                let sj = _mm256_set_pd(*s.add(j[3]), *s.add(j[2]), *s.add(j[1]), *s.add(j[0]));
                let ds = _mm256_sub_pd(sj, _mm256_setr_pd(si[0], si[1], si[2], si[3]));
                (
                    _mm256_mul_pd(ds, _mm256_loadu_pd(ux.add(4 * row))),
                    _mm256_mul_pd(ds, _mm256_loadu_pd(uy.add(4 * row))),
                )
            }
        };
        // SAFETY: the CPU has AVX2 (this function's feature).
        unsafe { sums(r, |_| true, term, each) };
    }

    /// Avoidance's sums from the unit-vector columns: `-(w u_ij)` with `w = ((R_a (1 /
    /// d))^2)^2` where `d < R_a`, else `+0` ([`crate::avoid::push_term`], operation for
    /// operation), `ra` being `R_a`.
    #[target_feature(enable = "avx2")]
    pub(super) fn avoid_sums(r: &Records, ra: f64, each: impl FnMut(usize, [f64; 2])) {
        let rows = r.rows.last().map_or(0, |&n| n as usize);
        assert!([&r.distance, &r.inverse, &r.ux, &r.uy].iter().all(|c| c.len() >= rows));
        let column = |c: &[f64x4]| c.as_ptr().cast::<f64>();
        let (d, inv, ux, uy) = (column(&r.distance), column(&r.inverse), column(&r.ux), column(&r.uy));
        let (ra, minus_zero) = (_mm256_set1_pd(ra), _mm256_set1_pd(-0.0));
        let term = |_: usize, row: usize| {
            // SAFETY: every row is below `rows` (asserted within the four columns), and a
            // row is four contiguous f64.
            let [d, inv, ux, uy] = [d, inv, ux, uy].map(|c| unsafe { _mm256_loadu_pd(c.add(4 * row)) });
            let q = _mm256_mul_pd(ra, inv);
            let q2 = _mm256_mul_pd(q, q);
            let w = _mm256_and_pd(_mm256_mul_pd(q2, q2), _mm256_cmp_pd::<_CMP_LT_OQ>(d, ra));
            (_mm256_xor_pd(_mm256_mul_pd(w, ux), minus_zero), _mm256_xor_pd(_mm256_mul_pd(w, uy), minus_zero))
        };
        // SAFETY: the CPU has AVX2 (this function's feature).
        unsafe { sums(r, |_| true, term, each) };
    }

    /// Avoidance's sums without the unit-vector columns: the rows with a squared
    /// distance below `within` (`sqrt_below(R_a)`) take `term(group, row)` (the pushes
    /// from [`Records::units_of_row`]); the others, which add zeros, are passed over.
    #[target_feature(enable = "avx2")]
    pub(super) fn avoid_sums_within(
        r: &Records,
        within: f64,
        term: impl Fn(usize, usize) -> (f64x4, f64x4),
        each: impl FnMut(usize, [f64; 2]),
    ) {
        let rows = r.rows.last().map_or(0, |&n| n as usize);
        assert!(r.d2.len() >= rows);
        let (d2, within) = (r.d2.as_ptr().cast::<f64>(), _mm256_set1_pd(within));
        // SAFETY: every row is below `rows` (asserted within the column), and a row is
        // four contiguous f64.
        let active = |row: usize| {
            let below = _mm256_cmp_pd::<_CMP_LT_OQ>(unsafe { _mm256_loadu_pd(d2.add(4 * row)) }, within);
            _mm256_movemask_pd(below) != 0
        };
        let pushes = |g: usize, row: usize| {
            let (x, y) = term(g, row);
            // SAFETY: four lanes of f64 are a register of them.
            unsafe { (std::mem::transmute::<f64x4, __m256d>(x), std::mem::transmute::<f64x4, __m256d>(y)) }
        };
        // SAFETY: the CPU has AVX2 (this function's feature).
        unsafe { sums(r, active, pushes, each) };
    }

    /// Each block robot's sum of `term(group, row)`'s lanes over its records, handed to
    /// `each(k, sum)`: each lane adds its robot's terms in its list's order, `+0` past
    /// its list (as [`super::block_sums`] does, so with its bits). A row where
    /// `active(row)` is false is passed over: its terms must be zeros.
    ///
    /// # Safety
    /// The CPU has AVX2 (inlined into the functions above, which have it).
    #[inline(always)]
    #[allow(clippy::inline_always, reason = "its intrinsics are AVX2 only inlined into functions with the feature")]
    unsafe fn sums(
        r: &Records,
        active: impl Fn(usize) -> bool,
        term: impl Fn(usize, usize) -> (__m256d, __m256d),
        mut each: impl FnMut(usize, [f64; 2]),
    ) {
        for (g, counts) in r.counts.chunks(LANES).enumerate() {
            let (first, end) = (r.rows[g] as usize, r.rows[g + 1] as usize);
            // SAFETY (of the intrinsics): the CPU has AVX2 (the caller's promise).
            let (mut x, mut y) = unsafe { (_mm256_setzero_pd(), _mm256_setzero_pd()) };
            // Lane `l` is live at row `first + k` while `k < counts[l]`.
            let mut c = [0i64; LANES];
            for (c, &n) in c.iter_mut().zip(counts) {
                *c = i64::from(n);
            }
            let live_below = unsafe { _mm256_setr_epi64x(c[0], c[1], c[2], c[3]) };
            let every = if counts.len() == LANES { counts.iter().copied().min().unwrap_or(0) as usize } else { 0 };
            for row in (first..end).filter(|&row| active(row)) {
                let (mut xs, mut ys) = term(g, row);
                unsafe {
                    if row >= first + every {
                        let k = _mm256_set1_epi64x((row - first) as i64);
                        let live = _mm256_castsi256_pd(_mm256_cmpgt_epi64(live_below, k));
                        (xs, ys) = (_mm256_and_pd(xs, live), _mm256_and_pd(ys, live));
                    }
                    (x, y) = (_mm256_add_pd(x, xs), _mm256_add_pd(y, ys));
                }
            }
            // SAFETY: a register of four f64 is the array of them.
            let (x, y) =
                unsafe { (std::mem::transmute::<__m256d, [f64; 4]>(x), std::mem::transmute::<__m256d, [f64; 4]>(y)) };
            for l in 0..counts.len() {
                each(g * LANES + l, [x[l], y[l]]);
            }
        }
    }

    /// Row `r` of `rows` gets entry `from[l] + r` of `column` in lane `l`, four rows at
    /// a time (`rows.len()` a multiple of four).
    #[target_feature(enable = "avx2")]
    pub(super) fn transpose(rows: &mut [f64x4], column: &[f64], from: [usize; LANES]) {
        assert!(rows.len().is_multiple_of(LANES) && from.iter().all(|&f| f + rows.len() <= column.len()));
        for (q, four) in rows.chunks_exact_mut(LANES).enumerate() {
            let r = q * LANES;
            // SAFETY: entries `from[l] + r..from[l] + r + 4` are within `column` (asserted).
            let [a, b, c, d] = from.map(|f| unsafe { _mm256_loadu_pd(column.as_ptr().add(f + r)) });
            let (ab0, ab1, cd0, cd1) = (
                _mm256_unpacklo_pd(a, b),
                _mm256_unpackhi_pd(a, b),
                _mm256_unpacklo_pd(c, d),
                _mm256_unpackhi_pd(c, d),
            );
            let transposed = [
                _mm256_permute2f128_pd::<0x20>(ab0, cd0),
                _mm256_permute2f128_pd::<0x20>(ab1, cd1),
                _mm256_permute2f128_pd::<0x31>(ab0, cd0),
                _mm256_permute2f128_pd::<0x31>(ab1, cd1),
            ];
            for (row, v) in four.iter_mut().zip(transposed) {
                // SAFETY: a row is four contiguous f64 (`as_mut_array`).
                unsafe { _mm256_storeu_pd(row.as_mut_array().as_mut_ptr(), v) };
            }
        }
    }

    /// [`transpose`] of the slots' column.
    #[target_feature(enable = "avx2")]
    pub(super) fn transpose_slots(rows: &mut [[u32; LANES]], column: &[u32], from: [usize; LANES]) {
        assert!(rows.len().is_multiple_of(LANES) && from.iter().all(|&f| f + rows.len() <= column.len()));
        for (q, four) in rows.chunks_exact_mut(LANES).enumerate() {
            let r = q * LANES;
            // SAFETY: entries `from[l] + r..from[l] + r + 4` are within `column` (asserted).
            let [a, b, c, d] = from.map(|f| unsafe { _mm_loadu_si128(column.as_ptr().add(f + r).cast()) });
            let (ab0, cd0, ab1, cd1) = (
                _mm_unpacklo_epi32(a, b),
                _mm_unpacklo_epi32(c, d),
                _mm_unpackhi_epi32(a, b),
                _mm_unpackhi_epi32(c, d),
            );
            let transposed = [
                _mm_unpacklo_epi64(ab0, cd0),
                _mm_unpackhi_epi64(ab0, cd0),
                _mm_unpacklo_epi64(ab1, cd1),
                _mm_unpackhi_epi64(ab1, cd1),
            ];
            for (row, v) in four.iter_mut().zip(transposed) {
                // SAFETY: a row is four contiguous u32.
                unsafe { _mm_storeu_si128(row.as_mut_ptr().cast(), v) };
            }
        }
    }
}

/// For each robot `k` of the block, the sum over its records of `term`, in its list's
/// order, handed to `each(k, sum)`. `term(group, row)` gives the x and y parts of the
/// four lanes of row `row`; lanes past their robot's last
/// record add `+0` in its place, which leaves a sum as it is (a sum that starts at `+0`
/// is never `-0`), so each lane's sum is bit for bit a plain loop's.
#[inline]
pub fn block_sums(r: &Records, term: impl Fn(usize, usize) -> (f64x4, f64x4), each: impl FnMut(usize, [f64; 2])) {
    block_sums_with(r, |g| g, |&g, row| term(g, row), each);
}

/// [`block_sums`] with a value `group(g)` computed once per group and handed to
/// `term(&value, row)`.
#[inline]
pub fn block_sums_with<G>(
    r: &Records,
    group: impl Fn(usize) -> G,
    term: impl Fn(&G, usize) -> (f64x4, f64x4),
    each: impl FnMut(usize, [f64; 2]),
) {
    block_sums_where(r, group, |_| true, term, each);
}

/// [`block_sums_with`], passing over each row where `active(row)` is false, whose terms
/// must then be zeros (`+0` or `-0`) in every lane: a zero leaves a sum as it is (a sum
/// that starts at `+0` is never `-0`), so the sums are [`block_sums_with`]'s bit for bit.
#[inline]
pub fn block_sums_where<G>(
    r: &Records,
    group: impl Fn(usize) -> G,
    active: impl Fn(usize) -> bool,
    term: impl Fn(&G, usize) -> (f64x4, f64x4),
    mut each: impl FnMut(usize, [f64; 2]),
) {
    for (g, counts) in r.counts.chunks(LANES).enumerate() {
        let value = group(g);
        let mut c = [0.0; LANES];
        for (c, &n) in c.iter_mut().zip(counts) {
            *c = f64::from(n);
        }
        let counts4 = f64x4::new(c);
        let (mut x, mut y) = (f64x4::ZERO, f64x4::ZERO);
        let (first, end) = (r.rows[g] as usize, r.rows[g + 1] as usize);
        // The rows where every lane has a record add their terms whole; past the
        // shortest list, each lane's terms past its own are masked to `+0`.
        let every = if counts.len() == LANES { counts.iter().copied().min().unwrap_or(0) as usize } else { 0 };
        for row in (first..first + every).filter(|&row| active(row)) {
            let (tx, ty) = term(&value, row);
            x += tx;
            y += ty;
        }
        for row in (first + every..end).filter(|&row| active(row)) {
            let (tx, ty) = term(&value, row);
            let live = f64x4::splat((row - first) as f64).simd_lt(counts4);
            x += live.select(tx, f64x4::ZERO);
            y += live.select(ty, f64x4::ZERO);
        }
        let (x, y) = (x.to_array(), y.to_array());
        for l in 0..counts.len() {
            each(g * LANES + l, [x[l], y[l]]);
        }
    }
}

/// Adds `weighting` of each block robot's [`block_sums`] of `term` to `sums`.
#[inline]
pub fn add_block_sums(
    r: &Records,
    sums: &mut [[f64; 2]],
    weighting: Weighting,
    term: impl Fn(usize, usize) -> (f64x4, f64x4),
) {
    block_sums(r, term, |k, v| weighting.add_to(&mut sums[k], v));
}

/// Adds `weighting` of each block robot's mean of `term` over its records to `sums`:
/// the sum in list order ([`block_sums`]), then divided by the count (zero for none).
pub fn add_block_means(
    r: &Records,
    sums: &mut [[f64; 2]],
    weighting: Weighting,
    term: impl Fn(usize, usize) -> (f64x4, f64x4),
) {
    block_sums(r, term, |k, v| weighting.add_to(&mut sums[k], r.mean(k, v)));
}

/// Adds `weighting` of each block robot's mean of `data[j]` over its records' slots `j`
/// to `sums`: [`add_block_means`] of the gathered values, bit for bit (the same sums
/// in the same order). Where the CPU has AVX2, a row's four values are two 16-byte
/// loads into each half of two registers and two unpacks, with no bounds check per
/// lane (the records' slots are bounded when they are filled, and the bound is checked
/// against `data`).
pub fn add_block_means_of(r: &Records, data: &[[f64; 2]], sums: &mut [[f64; 2]], weighting: Weighting) {
    add_block_means_of_as(r, data, sums, weighting, has_avx2());
}

/// [`add_block_means_of`], in AVX2 or not (`vector` only where the CPU has AVX2).
#[allow(unsafe_code, reason = "the AVX2 path is called only where the CPU has AVX2")]
#[cfg_attr(not(target_arch = "x86_64"), allow(unused_variables))]
fn add_block_means_of_as(r: &Records, data: &[[f64; 2]], sums: &mut [[f64; 2]], weighting: Weighting, vector: bool) {
    let mean = |k: usize, v: [f64; 2]| r.mean(k, v);
    #[cfg(target_arch = "x86_64")]
    if vector && has_avx2() && r.slots_within(data.len()) {
        // SAFETY: the CPU has AVX2 (checked), and every slot of the records is within
        // `data` (checked).
        unsafe { avx2::block_sums_of(r, data, |k, v| weighting.add_to(&mut sums[k], mean(k, v))) };
        return;
    }
    block_sums(r, |_, row| gathered(data, r.index[row]), |k, v| weighting.add_to(&mut sums[k], mean(k, v)));
}

/// Adds `weighting` of each block robot's [`block_sums`] of the rows of `xs` and `ys`
/// (two of the records' columns, such as `ux` and `uy`) to `sums`, bit for bit, in AVX2
/// where the CPU has it.
pub fn add_block_sums_of_rows(r: &Records, xs: &[f64x4], ys: &[f64x4], sums: &mut [[f64; 2]], weighting: Weighting) {
    sums_of_rows(r, (xs, ys), |k, v| weighting.add_to(&mut sums[k], v), has_avx2());
}

/// Adds `weighting` of each block robot's mean over its records of the rows of `xs`
/// and `ys` (two of the records' columns, such as `dx` and `dy`) to `sums`:
/// [`add_block_means`] of them, bit for bit, in AVX2 where the CPU has it.
pub fn add_block_means_of_rows(r: &Records, xs: &[f64x4], ys: &[f64x4], sums: &mut [[f64; 2]], weighting: Weighting) {
    add_block_means_of_rows_as(r, (xs, ys), sums, weighting, has_avx2());
}

/// [`add_block_means_of_rows`], in AVX2 or not (`vector` only where the CPU has AVX2).
fn add_block_means_of_rows_as(
    r: &Records,
    columns: (&[f64x4], &[f64x4]),
    sums: &mut [[f64; 2]],
    weighting: Weighting,
    vector: bool,
) {
    sums_of_rows(r, columns, |k, v| weighting.add_to(&mut sums[k], r.mean(k, v)), vector);
}

/// For each block robot, [`block_sums`] of the rows of `xs` and `ys` (two of the
/// records' columns, such as `ux` and `uy`), handed to `each(k, sum)`, bit for bit, in
/// AVX2 where the CPU has it.
pub fn block_sums_of_rows(r: &Records, xs: &[f64x4], ys: &[f64x4], each: impl FnMut(usize, [f64; 2])) {
    sums_of_rows(r, (xs, ys), each, has_avx2());
}

/// [`block_sums`] of the rows of two of the records' columns, handed to `each(k, sum)`,
/// in AVX2 or not (`vector` only where the CPU has AVX2).
#[allow(unsafe_code, reason = "the AVX2 path is called only where the CPU has AVX2")]
#[cfg_attr(not(target_arch = "x86_64"), allow(unused_variables))]
fn sums_of_rows(r: &Records, (xs, ys): (&[f64x4], &[f64x4]), each: impl FnMut(usize, [f64; 2]), vector: bool) {
    #[cfg(target_arch = "x86_64")]
    if vector && has_avx2() {
        // SAFETY: the CPU has AVX2 (`vector`).
        unsafe { avx2::block_sums_of_rows(r, xs, ys, each) };
        return;
    }
    block_sums(r, |_, row| (xs[row], ys[row]), each);
}

/// For each block robot, avoidance's sum over its records (thesis Eq. 3, `crate::Avoid`'s
/// block path with the unit vectors, [`crate::avoid::push_term`]), handed to `each(k,
/// sum)`; `ra` is `R_a`. In AVX2 where the CPU has it, by the same operations in the
/// same order.
pub(crate) fn avoid_sums(r: &Records, ra: f64, each: impl FnMut(usize, [f64; 2])) {
    avoid_sums_as(r, ra, each, has_avx2());
}

/// Avoidance's sums without the unit-vector columns (`crate::Avoid`'s block path): the
/// rows with a squared distance below `within` (`sqrt_below(R_a)`) add `term(group,
/// row)`, the others (zeros) are passed over, in AVX2 where the CPU has it.
pub(crate) fn avoid_sums_within(
    r: &Records,
    within: f64,
    term: impl Fn(usize, usize) -> (f64x4, f64x4),
    each: impl FnMut(usize, [f64; 2]),
) {
    avoid_sums_within_as(r, within, term, each, has_avx2());
}

/// [`avoid_sums_within`], in AVX2 or not (`vector` only where the CPU has AVX2).
#[allow(unsafe_code, reason = "the AVX2 path is called only where the CPU has AVX2")]
#[cfg_attr(not(target_arch = "x86_64"), allow(unused_variables))]
fn avoid_sums_within_as(
    r: &Records,
    within: f64,
    term: impl Fn(usize, usize) -> (f64x4, f64x4),
    each: impl FnMut(usize, [f64; 2]),
    vector: bool,
) {
    #[cfg(target_arch = "x86_64")]
    if vector && has_avx2() {
        // SAFETY: the CPU has AVX2 (`vector`).
        unsafe { avx2::avoid_sums_within(r, within, term, each) };
        return;
    }
    let within = f64x4::splat(within);
    block_sums_where(r, |g| g, |row| r.d2[row].simd_lt(within).any(), |&g, row| term(g, row), each);
}

/// [`avoid_sums`], in AVX2 or not (`vector` only where the CPU has AVX2).
#[allow(unsafe_code, reason = "the AVX2 path is called only where the CPU has AVX2")]
#[cfg_attr(not(target_arch = "x86_64"), allow(unused_variables))]
fn avoid_sums_as(r: &Records, ra: f64, each: impl FnMut(usize, [f64; 2]), vector: bool) {
    #[cfg(target_arch = "x86_64")]
    if vector && has_avx2() {
        // SAFETY: the CPU has AVX2 (`vector`).
        unsafe { avx2::avoid_sums(r, ra, each) };
        return;
    }
    let ra4 = f64x4::splat(ra);
    block_sums(r, |_, m| crate::avoid::push_term(ra4, [r.distance[m], r.inverse[m], r.ux[m], r.uy[m]]), each);
}

/// The x and y parts of `data` at four slots, as four lanes each.
#[inline]
fn gathered(data: &[[f64; 2]], j: [u32; LANES]) -> (f64x4, f64x4) {
    let p = j.map(|j| data[j as usize]);
    (f64x4::new(p.map(|p| p[0])), f64x4::new(p.map(|p| p[1])))
}

/// The `u_ij` of a row.
#[inline]
pub fn unit_term(r: &Records, row: usize) -> (f64x4, f64x4) {
    (r.ux[row], r.uy[row])
}

/// For each robot of the block, `sum over j of (s_j - s_i) u_ij` ([`block_sums`]),
/// handed to `each(k, sum)`.
#[inline]
pub fn gradient_sums(r: &Records, view: &SwarmView<'_>, each: impl FnMut(usize, [f64; 2])) {
    gradient_sums_as(r, view, each, has_avx2());
}

/// [`gradient_sums`], in AVX2 or not (`vector` only where the CPU has AVX2): there the
/// rows are four-wide in one register, the readings gathered without a bounds check
/// per lane (the records' slots are bounded when they are filled, and the bound is
/// checked against the readings).
#[inline]
#[allow(unsafe_code, reason = "the AVX2 path is called only where the CPU has AVX2")]
#[cfg_attr(not(target_arch = "x86_64"), allow(unused_variables))]
fn gradient_sums_as(r: &Records, view: &SwarmView<'_>, each: impl FnMut(usize, [f64; 2]), vector: bool) {
    let (readings, heard) = (view.readings, view.heard_readings());
    #[cfg(target_arch = "x86_64")]
    if vector && has_avx2() && r.slots_within(heard.len()) {
        // SAFETY: the CPU has AVX2, and every slot is within `heard` (checked).
        unsafe { avx2::gradient_sums(r, readings, heard, each) };
        return;
    }
    block_sums_with(
        r,
        |g| r.own(readings, g),
        |si, row| {
            let ds = r.gather(heard, row) - *si;
            (ds * r.ux[row], ds * r.uy[row])
        },
        each,
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Neighbors;

    #[test]
    fn records_copied_from_kept_offsets_are_the_records_found_again_on_either_path() {
        // Lists of up to 40 on a torus (minimum images across both seams), kept
        // offsets as `Space::offset` gives them; blocks whole, mid-group and short.
        let space = Space::Torus { x0: 0.0, y0: 0.0, width: 20.0, height: 10.0 };
        let n = 300;
        let positions: Vec<[f64; 2]> =
            (0..n).map(|k| [(f64::from(k) * 7.31).rem_euclid(20.0), (f64::from(k) * 3.17).rem_euclid(10.0)]).collect();
        let lists: Vec<Vec<u32>> =
            (0..n).map(|i| (0..(i * 13) % 41).map(|r| ((i + 5 * r + 1) % n) as u32).collect()).collect();
        let mut kept = Neighbors::from_lists(&lists);
        for chunk in &mut kept.chunks {
            let (mut dx, mut dy) = (Vec::new(), Vec::new());
            for local in 0..chunk.offsets.len() - 1 {
                let i = chunk.start + local;
                for &j in &lists[i] {
                    let o = space.offset(positions[i], positions[j as usize]);
                    dx.push(o[0]);
                    dy.push(o[1]);
                }
            }
            chunk.put_offsets(dx, dy, true);
        }
        let view = |n, found| SwarmView {
            space,
            avoid_range_m: 2.0,
            offsets_found: found,
            ..SwarmView::new(&positions, &[], n)
        };
        let bits = |c: &[f64x4]| c.iter().flat_map(|v| v.to_array().map(f64::to_bits)).collect::<Vec<_>>();
        let columns = |r: &Records| [&r.dx, &r.dy, &r.d2, &r.distance, &r.inverse, &r.ux, &r.uy].map(|c| bits(c));
        // One kept from block to block (its columns hold the last block's values).
        let mut reused = Records::default();
        for block in [0..64, 64..128, 3..61, 250..256, 256..300, 17..18] {
            let mut again = Records::default();
            again.fill_as(&view(&kept, false), block.clone(), true, false);
            reused.fill(&view(&kept, true), block.clone(), true);
            assert_eq!(reused.index, again.index, "{block:?}, reused");
            assert_eq!(columns(&reused), columns(&again), "{block:?}, reused");
            for vector in [false, true] {
                if vector && !has_avx2() {
                    continue;
                }
                let mut copied = Records::default();
                copied.fill_as(&view(&kept, true), block.clone(), true, vector);
                assert_eq!(copied.index, again.index, "{block:?}, vector {vector}");
                assert_eq!(columns(&copied), columns(&again), "{block:?}, vector {vector}");
            }
        }
        // The copies did read the kept offsets: a metre off changes them.
        let mut off = kept.clone();
        for chunk in &mut off.chunks {
            let (dx, dy) = chunk.take_offsets();
            chunk.put_offsets(dx.iter().map(|x| x + 1.0).collect(), dy, true);
        }
        let (mut a, mut b) = (Records::default(), Records::default());
        a.fill(&view(&off, true), 0..64, false);
        b.fill(&view(&kept, true), 0..64, false);
        assert_ne!(bits(&a.dx), bits(&b.dx));
    }

    #[test]
    fn plane_rows_in_avx2_are_the_portable_rows() {
        // Lists of equal lengths (whole groups' rows in AVX2) and unequal ones, a
        // coincident pair, offsets of every magnitude; with and without unit vectors.
        let n: usize = 200;
        let mut positions: Vec<[f64; 2]> = (0..n)
            .map(|k| [(k as f64 * 0.731).sin() * 10f64.powi((k % 7) as i32 - 2), (k as f64 * 1.3).cos() * 40.0])
            .collect();
        positions[7] = positions[3];
        let lists: Vec<Vec<u32>> = (0..n)
            .map(|i| {
                let len = if i < 64 { 12 } else { (i * 7) % 23 };
                (0..len).map(|r| ((i + 3 * r + 1) % n) as u32).collect()
            })
            .collect();
        let neighbors = Neighbors::from_lists(&lists);
        let view = SwarmView { avoid_range_m: 2.0, ..SwarmView::new(&positions, &[], &neighbors) };
        let bits = |c: &[f64x4]| c.iter().flat_map(|v| v.to_array().map(f64::to_bits)).collect::<Vec<_>>();
        let columns = |r: &Records| [&r.dx, &r.dy, &r.d2, &r.distance, &r.inverse, &r.ux, &r.uy].map(|c| bits(c));
        // One more kept from block to block (its columns hold the last block's values).
        let mut reused = Records::default();
        for block in [0..64, 64..128, 3..61, 128..200, 17..18] {
            for units in [false, true] {
                let mut portable = Records::default();
                portable.fill_as(&view, block.clone(), units, false);
                reused.fill(&view, block.clone(), units);
                let take = if units { 7 } else { 3 };
                assert_eq!(reused.index, portable.index, "{block:?}, units {units}, reused");
                assert_eq!(columns(&reused)[..take], columns(&portable)[..take], "{block:?}, units {units}, reused");
                if !has_avx2() {
                    continue;
                }
                let mut vector = Records::default();
                vector.fill_as(&view, block.clone(), units, true);
                assert!(vector.slots_within(n), "{block:?}: the plane's rows in AVX2 run");
                assert_eq!(vector.index, portable.index, "{block:?}, units {units}");
                assert_eq!(columns(&vector)[..take], columns(&portable)[..take], "{block:?}, units {units}");
            }
        }
    }

    /// The least squared distance in AVX2 is the portable one's and every lane's least,
    /// bit for bit: no rows, one, a few and many, with zeros, subnormals, infinities and
    /// ordinary values in any lane.
    #[test]
    #[allow(unsafe_code, reason = "the AVX2 path, called where the CPU has it")]
    fn the_least_squared_distance_in_avx2_is_every_lanes_least() {
        let mut state = 29u64;
        let mut next = move || {
            state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            let u = (state >> 11) as f64 / (1u64 << 53) as f64;
            match state % 7 {
                0 => 0.0,
                1 => 5e-324 * u.mul_add(1e3, 1.0).floor(),
                2 => f64::INFINITY,
                3 => u * 1e-300,
                4 => u * 1e300,
                _ => u * 100.0,
            }
        };
        #[cfg_attr(not(target_arch = "x86_64"), allow(unused_mut))]
        let mut avx2_ran = 0;
        for rows in [0, 1, 2, 3, 7, 64] {
            for _ in 0..300 {
                let d2: Vec<f64x4> = (0..rows).map(|_| f64x4::new(std::array::from_fn(|_| next()))).collect();
                let want = d2.iter().flat_map(|r| r.to_array()).fold(f64::INFINITY, f64::min);
                assert_eq!(least_of(&d2).to_bits(), want.to_bits(), "{rows} rows");
                #[cfg(target_arch = "x86_64")]
                if has_avx2() {
                    // SAFETY: the CPU has AVX2, checked just above.
                    assert_eq!(unsafe { avx2::least_of(&d2) }.to_bits(), want.to_bits(), "{rows} rows");
                    avx2_ran += 1;
                }
            }
        }
        assert!(!has_avx2() || avx2_ran == 6 * 300);
    }

    #[test]
    fn the_avx2_sums_of_avoidance_gradients_and_rows_are_the_portable_sums() {
        // Lists of equal lengths (whole rows) and unequal ones, empty ones, a last group
        // of fewer than four, pairs within R_a and not, a coincident pair.
        let n: usize = 150;
        let mut positions: Vec<[f64; 2]> =
            (0..n).map(|k| [(k as f64 * 0.517).sin() * 6.0, (k as f64 * 0.29).cos() * 6.0 + (k % 5) as f64]).collect();
        positions[9] = positions[4];
        let readings: Vec<f64> = (0..n).map(|k| (k as f64 * 0.13).sin() * 10f64.powi((k % 5) as i32 - 2)).collect();
        let lists: Vec<Vec<u32>> = (0..n)
            .map(|i| {
                let len = if i < 40 { 9 } else { (i * 11) % 17 };
                (0..len).map(|r| ((i + 5 * r + 1) % n) as u32).collect()
            })
            .collect();
        let neighbors = Neighbors::from_lists(&lists);
        let view = SwarmView { avoid_range_m: 2.5, ..SwarmView::new(&positions, &readings, &neighbors) };
        if !has_avx2() {
            return;
        }
        let bits = |s: &[[f64; 2]]| s.iter().map(|v| v.map(f64::to_bits)).collect::<Vec<_>>();
        let weighting = Weighting { gain: 0.7, normalize: false };
        let (mut pushes, mut gradients) = (0, 0);
        for block in [0..64, 64..128, 5..47, 128..150, 40..41] {
            let mut r = Records::default();
            r.fill(&view, block.clone(), true);
            // The gathers' paths run: the slots were bounded when the records were filled.
            assert!(r.slots_within(n), "{block:?}");
            let sums = |f: &dyn Fn(bool, &mut Vec<[f64; 2]>)| {
                let (mut a, mut b) = (vec![[0.5, -0.5]; block.len()], vec![[0.5, -0.5]; block.len()]);
                f(false, &mut a);
                f(true, &mut b);
                assert_eq!(bits(&b), bits(&a), "{block:?}");
                a
            };
            let avoid = sums(&|vector, out| avoid_sums_as(&r, 2.5, |k, v| weighting.add_to(&mut out[k], v), vector));
            pushes += avoid.iter().filter(|v| **v != [0.5, -0.5]).count();
            let grad =
                sums(&|vector, out| gradient_sums_as(&r, &view, |k, v| weighting.add_to(&mut out[k], v), vector));
            gradients += grad.iter().filter(|v| **v != [0.5, -0.5]).count();
            sums(&|vector, out| sums_of_rows(&r, (&r.ux, &r.uy), |k, v| weighting.add_to(&mut out[k], v), vector));
            sums(&|vector, out| add_block_means_of_rows_as(&r, (&r.dx, &r.dy), out, weighting, vector));
            // Without the unit vectors: only the rows with a pair within R_a.
            let mut bare = Records::default();
            bare.fill(&view, block.clone(), false);
            let (ra4, within) = (f64x4::splat(2.5), crate::behavior::sqrt_below(2.5));
            let term = |g: usize, row: usize| crate::avoid::push_term(ra4, bare.units_of_row(&view, g, row));
            let pushed = sums(&|vector, out| {
                avoid_sums_within_as(&bare, within, term, |k, v| weighting.add_to(&mut out[k], v), vector);
            });
            assert_eq!(bits(&pushed), bits(&avoid), "{block:?}: the pushes with the unit vectors");
        }
        assert!(pushes > 20 && gradients > 100, "{pushes} pushes, {gradients} gradients");
        // Slots past the readings heard, or past the positions, are refused (a panic on
        // the portable path), not read.
        let mut r = Records::default();
        r.fill(&view, 0..64, true);
        let short = SwarmView { readings: &readings[..n / 2], ..view };
        assert!(std::panic::catch_unwind(|| gradient_sums(&r, &short, |_, _| ())).is_err());
        let few = SwarmView { positions: &positions[..n / 2], ..view };
        assert!(std::panic::catch_unwind(|| Records::default().fill(&few, 0..64, true)).is_err());
    }

    #[test]
    fn a_block_across_chunks_is_not_bounded_by_one_of_them() {
        // Chunk 0 made to claim the slots past 256 too: a block across the chunks'
        // boundary reads robots 256 on from chunk 1 (`Neighbors::of`), so chunk 0's
        // slots bound nothing, and the gathers' AVX2 paths are not taken.
        let n = 300;
        let positions: Vec<[f64; 2]> = (0..n).map(|k| [k as f64, 0.0]).collect();
        let lists: Vec<Vec<u32>> = (0..n).map(|i| vec![((i + 1) % n) as u32, ((i + 7) % n) as u32]).collect();
        let mut neighbors = Neighbors::from_lists(&lists);
        let last = *neighbors.chunks[0].offsets.last().expect("offsets");
        neighbors.chunks[0].offsets.extend((1..=n - CHUNK_ROBOTS).map(|k| last + k as u32));
        let view = SwarmView::new(&positions, &[], &neighbors);
        let mut records = Records::default();
        records.fill(&view, 250..260, false);
        assert!(!records.slots_within(n), "across chunks: no bound");
        records.fill(&view, 0..64, false);
        assert_eq!(records.slots_within(n), has_avx2(), "within one chunk: bounded");
    }

    #[test]
    fn means_of_gathered_values_are_a_plain_loops_on_either_path() {
        // Lists of equal and unequal lengths, empty ones, a last group of three, values
        // of every magnitude; then slots past the data (the bounds are checked).
        let lengths = [6usize, 6, 6, 6, 0, 11, 3, 4, 9, 9, 2, 9, 1, 5, 30];
        let n = lengths.len() + 40;
        let positions = vec![[0.0, 0.0]; n];
        let data: Vec<[f64; 2]> = (0..n)
            .map(|k| [(k as f64 * 0.37).cos() * 10f64.powi((k % 9) as i32 - 4), (k as f64).sqrt() - 3.0])
            .collect();
        let lists: Vec<Vec<u32>> = (0..n)
            .map(|i| (0..*lengths.get(i).unwrap_or(&0)).map(|r| ((i * 5 + 7 * r + 1) % n) as u32).collect())
            .collect();
        let neighbors = Neighbors::from_lists(&lists);
        let view = SwarmView::new(&positions, &[], &neighbors);
        let weighting = Weighting { gain: 1.7, normalize: false };
        for block in [0..lengths.len(), 1..12, 14..15] {
            let mut records = Records::default();
            records.fill(&view, block.clone(), false);
            assert_eq!(records.slots_within(n), has_avx2(), "{block:?}: bounded where the gathers use it");
            let mut plain = vec![[0.25, -1.0]; block.len()];
            for (k, i) in block.clone().enumerate() {
                let mut v = [0.0f64, 0.0];
                for &j in &lists[i] {
                    v = [v[0] + data[j as usize][0], v[1] + data[j as usize][1]];
                }
                let m = lists[i].len() as f64;
                weighting.add_to(&mut plain[k], if lists[i].is_empty() { v } else { [v[0] / m, v[1] / m] });
            }
            let bits = |s: &[[f64; 2]]| s.iter().map(|v| v.map(f64::to_bits)).collect::<Vec<_>>();
            for vector in [false, true] {
                if vector && !has_avx2() {
                    continue;
                }
                let mut sums = vec![[0.25, -1.0]; block.len()];
                add_block_means_of_as(&records, &data, &mut sums, weighting, vector);
                assert_eq!(bits(&sums), bits(&plain), "{block:?}, vector {vector}");
            }
        }
        // A slot past the data is refused (a panic on the portable path), not read.
        let mut records = Records::default();
        records.fill(&view, 0..8, false);
        // One entry short of the block's greatest slot.
        let most = lists[..8].iter().flatten().copied().max().expect("neighbours") as usize;
        let short = &data[..most];
        let out = std::panic::catch_unwind(|| add_block_means_of(&records, short, &mut [[0.0; 2]; 8], weighting));
        assert!(out.is_err());
    }

    #[test]
    fn block_sums_have_a_plain_loops_bits_in_whole_rows_and_past_the_shortest_list() {
        // Lists of equal lengths (every row whole), of unequal ones, empty ones and a
        // last group of fewer than four robots; offsets of every magnitude.
        let lengths = [5usize, 5, 5, 5, 3, 9, 0, 4, 7, 7, 7, 2, 1, 6];
        let n = lengths.len() + 20;
        let positions: Vec<[f64; 2]> =
            (0..n).map(|k| [(k as f64 * 0.731).sin() * 10f64.powi((k % 7) as i32 - 3), k as f64 * 0.1]).collect();
        let lists: Vec<Vec<u32>> = (0..n)
            .map(|i| (0..*lengths.get(i).unwrap_or(&0)).map(|r| ((i + 3 * r + 1) % n) as u32).collect())
            .collect();
        let neighbors = Neighbors::from_lists(&lists);
        let view = SwarmView::new(&positions, &[], &neighbors);
        let mut records = Records::default();
        records.fill(&view, 0..lengths.len(), false);
        let mut sums = vec![[f64::NAN; 2]; lengths.len()];
        block_sums(&records, |_, row| (records.dx[row], records.dy[row]), |k, v| sums[k] = v);
        for (k, list) in lists.iter().take(lengths.len()).enumerate() {
            let mut plain = [0.0f64, 0.0];
            for &j in list {
                plain[0] += positions[j as usize][0] - positions[k][0];
                plain[1] += positions[j as usize][1] - positions[k][1];
            }
            assert_eq!(sums[k].map(f64::to_bits), plain.map(f64::to_bits), "robot {k}");
        }
    }
}
