//! The grid's scan adding each robot's neighbours to its sums ([`sans_behavior::sums`])
//! as it finds them, where the behaviours read no more than those sums: no list is
//! written, and the records and the behaviours' passes over them are left out.
//!
//! A robot's candidates are the runs of consecutive slots of the cells around its own
//! (the grid keeps the slots in cell order), read where they lie, in the lists' order;
//! the robots of a cell share them, and up to four consecutive slots of one cell are
//! the lanes of one pass over them. Each candidate is tested against each lane by the
//! list scan's operations (the same subtraction, minimum image, products and sum, no
//! fused multiply-add), and one found within range, and not the lane's own robot, is
//! added to the lane's sums; one that is not adds `+0` (leaving the sum as it is). So
//! every sum has the bits of the sum over the list, whichever path ran: the portable
//! one, a robot at a time, or four lanes in AVX2 where the CPU has it (a unit test
//! compares the three with sums over the lists).

use sans_behavior::sums::{NeighborSum, NeighborSums, push};
use sans_behavior::{CHUNK_ROBOTS, Space, minimum_image, sqrt_below};

use super::Searcher;
use crate::exec::{Exec, chunks};
use crate::state::robot_in;

/// Avoidance's constants for a scan's sums: `R_a`, the squared bound (`d^2 < within`
/// exactly when `d < R_a`) and the floor distance `1e-9 R_a`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct AvoidRange {
    pub ra: f64,
    pub within: f64,
    pub min_d: f64,
}

impl AvoidRange {
    /// The constants of `R_a = ra`.
    pub(crate) fn of(ra: f64) -> Self {
        Self { ra, within: sqrt_below(ra), min_d: 1e-9 * ra }
    }
}

/// The most runs of candidates a cell has: `2 reach + 1` rows (reach at most 2) of one
/// run, or two where a row wraps around a torus.
const MAX_RUNS: usize = 10;

/// A run of consecutive candidate slots `from..to` (a row's cells), and what its
/// differences lose to the minimum image on a torus where that is known from the run
/// alone ([`Searcher::runs`]): `shift`, subtracted from each difference (`W`, `-W`
/// or `0` on an axis; `d - 0` is `d` and `d - (-W)` is `d + W`, bit for bit).
#[derive(Debug, Clone, Copy, Default)]
struct Run {
    from: usize,
    to: usize,
    shift: [f64; 2],
}

/// What one pass of a group's lanes reads.
#[derive(Clone, Copy)]
struct Lanes<'a> {
    positions: &'a [[f64; 2]],
    bearings: &'a [[f64; 2]],
    /// The robot number in each slot (empty: slots are robot numbers).
    robots: &'a [u32],
    /// The space the differences are taken in (the runs' shifts stand for the minimum
    /// image in the AVX2 pass).
    space: Space,
    /// `d^2 < below` exactly when a pair is within `R_s`.
    below: f64,
    avoid: AvoidRange,
}

impl Lanes<'_> {
    fn robot(&self, slot: usize) -> u32 {
        robot_in(self.robots, slot) as u32
    }

    /// The offset from slot `i`'s robot to slot `j`'s, and its square.
    #[inline]
    fn offset(&self, i: usize, j: usize) -> ([f64; 2], f64) {
        let (pi, pj) = (self.positions[i], self.positions[j]);
        let (mut dx, mut dy) = (pj[0] - pi[0], pj[1] - pi[1]);
        if let Space::Torus { width, height, .. } = self.space {
            (dx, dy) = (minimum_image(dx, width), minimum_image(dy, height));
        }
        ([dx, dy], dx * dx + dy * dy)
    }

    /// Avoidance's term of slot `j` for slot `i`'s robot.
    #[inline]
    fn push(&self, i: usize, j: usize, offset: [f64; 2]) -> [f64; 2] {
        push(self.avoid.ra, self.avoid.min_d, offset, (self.robot(i), self.robot(j)))
    }
}

/// Slots `first..first + out.len()` (of one cell) over the candidates in `runs` (of
/// slots), one robot at a time: their sums to `out`, and the least squared distance to
/// a neighbour into `least`; returns the neighbours counted.
fn sums_portable(lanes: &Lanes<'_>, first: usize, runs: &[Run], out: &mut [NeighborSum], least: &mut f64) -> usize {
    let mut total = 0;
    for (l, sum) in out.iter_mut().enumerate() {
        let i = first + l;
        let mut s = NeighborSum::default();
        for j in runs.iter().flat_map(|r| r.from..r.to) {
            let (o, d2) = lanes.offset(i, j);
            if d2 < lanes.below && j != i {
                s.count += 1;
                s.offset = [s.offset[0] + o[0], s.offset[1] + o[1]];
                let b = lanes.bearings[j];
                s.bearing = [s.bearing[0] + b[0], s.bearing[1] + b[1]];
                *least = least.min(d2);
                if d2 < lanes.avoid.within {
                    let p = lanes.push(i, j, o);
                    s.push = [s.push[0] + p[0], s.push[1] + p[1]];
                }
            }
        }
        total += s.count as usize;
        *sum = s;
    }
    total
}

/// [`sums_portable`] in AVX2 where the CPU has it and `vector` asks for it (`events`:
/// its scratch), with the runs' shifts for the minimum image (or, `whole`, the whole
/// minimum image); the portable path takes the whole minimum image on a torus (the
/// same bits, [`Searcher::runs`]).
#[inline]
#[allow(unsafe_code, reason = "the AVX2 path is called only where the CPU has AVX2")]
fn sums_of(
    lanes: &Lanes<'_>,
    (first, runs, whole): (usize, &[Run], bool),
    out: &mut [NeighborSum],
    (least, events): (&mut f64, &mut Vec<(u32, u8)>),
    vector: bool,
) -> usize {
    #[cfg(target_arch = "x86_64")]
    if vector && std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe {
            if whole && lanes.space.is_torus() {
                avx2::sums::<true>(lanes, first, runs, out, least, events)
            } else {
                avx2::sums::<false>(lanes, first, runs, out, least, events)
            }
        };
    }
    let _ = (vector, events, whole);
    sums_portable(lanes, first, runs, out, least)
}

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code, reason = "unchecked loads of slots asserted within the positions")]
mod avx2 {
    use std::arch::x86_64::{
        __m256d, _CMP_LT_OQ, _mm256_add_pd, _mm256_and_pd, _mm256_castpd_si256, _mm256_cmp_pd, _mm256_loadu_pd,
        _mm256_movemask_pd, _mm256_mul_pd, _mm256_set1_pd, _mm256_setzero_pd, _mm256_setzero_si256, _mm256_storeu_pd,
        _mm256_storeu_si256, _mm256_sub_epi64, _mm256_sub_pd,
    };

    use super::super::avx2::minimum_image;
    use super::{Lanes, NeighborSum, Run, Space};

    /// For each lane, every lane but it as all ones (as f64 bits).
    const ALL_BUT: [[u64; 4]; 4] = {
        let mut table = [[u64::MAX; 4]; 4];
        let mut lane = 0;
        while lane < 4 {
            table[lane][lane] = 0;
            lane += 1;
        }
        table
    };

    /// [`super::sums_portable`] with the slots `first..first + out.len()` (at most
    /// four, of one cell, so within one of the runs) as the lanes of one pass; lanes
    /// past them hold NaN positions, never in range. Each lane's own robot is left out
    /// of it. The candidates within `R_a` of a lane, and those closer than the least
    /// found so far (`best`, updated; few after the first), are noted in `events`:
    /// the least found from them, and the avoidance terms added after the loop, which
    /// so makes no call (its sums stay in registers). `WRAP`: the minimum image of each
    /// difference (a narrow torus's); else each run's `shift` (none on the plane).
    /// Returns the neighbours counted.
    #[target_feature(enable = "avx2")]
    pub(super) fn sums<const WRAP: bool>(
        lanes: &Lanes<'_>,
        first: usize,
        runs: &[Run],
        out: &mut [NeighborSum],
        best: &mut f64,
        events: &mut Vec<(u32, u8)>,
    ) -> usize {
        let n = out.len();
        let slots = lanes.positions.len();
        assert!((1..=4).contains(&n) && first + n <= slots && lanes.bearings.len() == slots);
        assert!(runs.iter().all(|r| r.from <= r.to && r.to <= slots), "the runs are slots");
        let own = |r: &Run| r.from <= first && first + n <= r.to && r.shift == [0.0, 0.0];
        assert!(runs.iter().any(own), "the lanes' own run, unshifted");
        let lane_xy = |axis: usize| {
            let mut v = [f64::NAN; 4];
            for (l, v) in v.iter_mut().enumerate().take(n) {
                *v = lanes.positions[first + l][axis];
            }
            // SAFETY: four contiguous f64.
            unsafe { _mm256_loadu_pd(v.as_ptr()) }
        };
        let (px, py) = (lane_xy(0), lane_xy(1));
        let (w, h) = match lanes.space {
            Space::Torus { width, height, .. } if WRAP => (width, height),
            _ => (0.0, 0.0),
        };
        let (ww, wh) = (_mm256_set1_pd(w), _mm256_set1_pd(h));
        let (hw, hh) = (_mm256_set1_pd(0.5 * w), _mm256_set1_pd(0.5 * h));
        let (mhw, mhh) = (_mm256_set1_pd(-(0.5 * w)), _mm256_set1_pd(-(0.5 * h)));
        let below = _mm256_set1_pd(lanes.below);
        let within = lanes.avoid.within;
        let mut near = _mm256_set1_pd(within.max(*best));
        let zero = _mm256_setzero_pd();
        let (mut ox, mut oy, mut bx, mut by) = (zero, zero, zero, zero);
        let mut counts = _mm256_setzero_si256();
        let (positions, bearings) = (lanes.positions.as_ptr().cast::<f64>(), lanes.bearings.as_ptr().cast::<f64>());
        let candidates: usize = runs.iter().map(|r| r.to - r.from).sum();
        if events.len() < candidates {
            events.resize(candidates, (0, 0));
        }
        let mut found = 0;
        // Slot `j` added to the lanes of `allowed` (all but the lane whose own robot it
        // is, or every lane), its differences less `shift` where `$shifted`. A macro,
        // not a closure: a closure's state is not kept in registers here.
        let (mut sx, mut sy) = (zero, zero);
        macro_rules! add {
            ($j:expr, $allowed:expr, $shifted:literal) => {{
                let j: usize = $j;
                // SAFETY: `j` is a slot (of a run, asserted within the positions), and
                // there are as many bearings (asserted); each is two contiguous f64.
                let (xj, yj, bjx, bjy) = unsafe {
                    (*positions.add(2 * j), *positions.add(2 * j + 1), *bearings.add(2 * j), *bearings.add(2 * j + 1))
                };
                let mut dx = _mm256_sub_pd(_mm256_set1_pd(xj), px);
                let mut dy = _mm256_sub_pd(_mm256_set1_pd(yj), py);
                if WRAP {
                    dx = minimum_image(dx, ww, hw, mhw);
                    dy = minimum_image(dy, wh, hh, mhh);
                } else if $shifted {
                    (dx, dy) = (_mm256_sub_pd(dx, sx), _mm256_sub_pd(dy, sy));
                }
                let d2 = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
                let allowed: Option<__m256d> = $allowed;
                let mut inside = _mm256_cmp_pd::<_CMP_LT_OQ>(d2, below);
                if let Some(allowed) = allowed {
                    inside = _mm256_and_pd(inside, allowed);
                }
                let close = _mm256_movemask_pd(_mm256_and_pd(inside, _mm256_cmp_pd::<_CMP_LT_OQ>(d2, near)));
                if close != 0 {
                    let d2s = lanes_of(d2);
                    let mut lanes_in = close;
                    while lanes_in != 0 {
                        *best = best.min(d2s[lanes_in.trailing_zeros() as usize]);
                        lanes_in &= lanes_in - 1;
                    }
                    near = _mm256_set1_pd(within.max(*best));
                    events[found] = (j as u32, close as u8);
                    found += 1;
                }
                ox = _mm256_add_pd(ox, _mm256_and_pd(dx, inside));
                oy = _mm256_add_pd(oy, _mm256_and_pd(dy, inside));
                bx = _mm256_add_pd(bx, _mm256_and_pd(_mm256_set1_pd(bjx), inside));
                by = _mm256_add_pd(by, _mm256_and_pd(_mm256_set1_pd(bjy), inside));
                counts = _mm256_sub_epi64(counts, _mm256_castpd_si256(inside));
            }};
        }
        for run in runs {
            let (a, b) = (run.from, run.to);
            if own(run) {
                for j in a..first {
                    add!(j, None, false);
                }
                for (l, all_but) in ALL_BUT.iter().enumerate().take(n) {
                    // SAFETY: a row of the table is four contiguous u64.
                    add!(first + l, Some(unsafe { _mm256_loadu_pd(all_but.as_ptr().cast()) }), false);
                }
                for j in first + n..b {
                    add!(j, None, false);
                }
            } else if run.shift == [0.0, 0.0] {
                for j in a..b {
                    add!(j, None, false);
                }
            } else {
                (sx, sy) = (_mm256_set1_pd(run.shift[0]), _mm256_set1_pd(run.shift[1]));
                for j in a..b {
                    add!(j, None, true);
                }
            }
        }
        let mut tally = [0i64; 4];
        // SAFETY: four contiguous i64.
        unsafe { _mm256_storeu_si256(tally.as_mut_ptr().cast(), counts) };
        let sums = [lanes_of(ox), lanes_of(oy), lanes_of(bx), lanes_of(by)];
        finish(lanes, first, &events[..found], (tally, sums), out)
    }

    /// The lanes' sums to `out` (`tally`: their counts; `sums`: their offsets' and
    /// bearings' x and y), with each lane's avoidance terms of the candidates `close`
    /// to it, in candidate order: each offset and its square found again by the
    /// loop's operations. Returns the neighbours counted.
    fn finish(
        lanes: &Lanes<'_>,
        first: usize,
        close: &[(u32, u8)],
        (tally, [ox, oy, bx, by]): ([i64; 4], [[f64; 4]; 4]),
        out: &mut [NeighborSum],
    ) -> usize {
        let (mut push_x, mut push_y) = ([0.0f64; 4], [0.0f64; 4]);
        for &(j, lanes_close) in close {
            let j = j as usize;
            let mut lanes_in = u32::from(lanes_close);
            while lanes_in != 0 {
                let l = lanes_in.trailing_zeros() as usize;
                lanes_in &= lanes_in - 1;
                let (o, d2) = lanes.offset(first + l, j);
                if d2 < lanes.avoid.within {
                    let p = lanes.push(first + l, j, o);
                    (push_x[l], push_y[l]) = (push_x[l] + p[0], push_y[l] + p[1]);
                }
            }
        }
        let mut total = 0;
        for (l, sum) in out.iter_mut().enumerate() {
            let count = tally[l] as u32;
            total += count as usize;
            *sum = NeighborSum { count, offset: [ox[l], oy[l]], bearing: [bx[l], by[l]], push: [push_x[l], push_y[l]] };
        }
        total
    }

    /// A register's four lanes.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn lanes_of(v: __m256d) -> [f64; 4] {
        let mut a = [0.0; 4];
        // SAFETY: four contiguous f64.
        unsafe { _mm256_storeu_pd(a.as_mut_ptr(), v) };
        a
    }
}

impl Searcher {
    /// Whether [`Searcher::fill_sums`] can stand in for [`Searcher::fill`] over `count`
    /// robots: the grid, rebuilt every step (no skin: the scan is the exact test over
    /// the cells' candidates).
    pub(crate) fn sums_in_scan(&self, count: usize) -> bool {
        self.uses_grid(count) && self.skin_m == 0.0
    }

    /// Cell `(cx, cy)`'s candidates: the runs of slots of the cells around it, in the
    /// lists' order (as [`Searcher::gather`] gathers them), into `out`; returns how
    /// many, and whether the differences need the whole minimum image.
    ///
    /// On a torus at least `2 reach + 3` cells across an axis, a run's minimum image on
    /// that axis is known from the run alone: a candidate's difference from a robot of
    /// the cell is within `reach + 1` cells (half a cell short of half the width) of
    /// its minimum image, so a run reached without wrapping keeps its differences
    /// (`minimum_image` returns them), and one reached across the seam is more than
    /// half the width out and loses (or gains) the width. Narrower tori take the whole
    /// minimum image.
    fn runs(&self, cx: usize, cy: usize, out: &mut [Run; MAX_RUNS]) -> (usize, bool) {
        let g = &self.grid;
        let (width, height) = match self.space {
            Space::Torus { width, height, .. } => (width, height),
            Space::Plane => (0.0, 0.0),
        };
        let r = g.reach;
        let whole = g.wrap && (g.nx < 2 * r + 3 || g.ny < 2 * r + 3);
        // Past `c + r` (wrapped from below `c - r`): the candidates are a width up.
        let shift = |at: usize, c: usize, size: f64| {
            if !g.wrap {
                0.0
            } else if at > c + r {
                size
            } else if at + r < c {
                -size
            } else {
                0.0
            }
        };
        let mut columns = [(0, 0, 0.0); 2];
        let mut across = 0;
        for (c, (x0, x1)) in columns.iter_mut().zip(g.columns(cx)) {
            (*c, across) = ((x0, x1, shift(x0, cx, width)), across + 1);
        }
        let mut len = 0;
        for row in g.rows(cy) {
            let cells = &self.cell_start[row * g.nx..=(row + 1) * g.nx];
            let sy = shift(row, cy, height);
            for &(x0, x1, sx) in &columns[..across] {
                let shift = if whole { [0.0, 0.0] } else { [sx, sy] };
                out[len] = Run { from: cells[x0] as usize, to: cells[x1 + 1] as usize, shift };
                len += 1;
            }
        }
        (len, whole)
    }

    /// Every robot's sums over its neighbours within `R_s` of `positions` (every robot
    /// heard; [`Searcher::sums_in_scan`] holds), in each list's order, into `sums`:
    /// the neighbours' offsets, `bearings` and avoidance's terms (`avoid`), and the
    /// least squared distance, in AVX2 where the CPU has it (unless `portable`, for the
    /// tests). The same lists' budget as [`Searcher::fill`]: past it, `Err` with the
    /// budget.
    pub(crate) fn fill_sums(
        &mut self,
        positions: &[[f64; 2]],
        bearings: &[[f64; 2]],
        robots: &[u32],
        avoid: AvoidRange,
        sums: &mut NeighborSums,
        exec: Exec,
    ) -> Result<(), usize> {
        let vector = !self.portable;
        let n = positions.len();
        assert!(bearings.len() == n, "a bearing for every robot");
        assert!(self.grid.reach <= 2, "at most {MAX_RUNS} runs a cell");
        sums.robots.resize(n, NeighborSum::default());
        let this = &*self;
        let base = Lanes { positions, bearings, robots, space: self.space, below: self.limits.in_range_below, avoid };
        let chunk = |events: &mut Vec<(u32, u8)>, ch: usize, out: &mut [NeighborSum]| {
            let (start, end) = (ch * CHUNK_ROBOTS, ch * CHUNK_ROBOTS + out.len());
            let (g, cell_start) = (&this.grid, &this.cell_start);
            let (mut least, mut total) = (f64::INFINITY, 0);
            let mut runs = [Run::default(); MAX_RUNS];
            // The chunk's cells in order (the slots are in cell order, binned from these
            // positions: the grid is rebuilt every step, or no robot moved), each cell's
            // slots in groups of up to four.
            let mut cell = cell_start.partition_point(|&s| s as usize <= start) - 1;
            let mut i = start;
            while i < end {
                let cell_end = (cell_start[cell + 1] as usize).min(end);
                if i < cell_end {
                    let (cx, cy) = (cell % g.nx, cell / g.nx);
                    debug_assert_eq!(g.cell_xy(positions[i]), (cx, cy));
                    let (count, whole) = this.runs(cx, cy, &mut runs);
                    while i < cell_end {
                        let to = cell_end.min(i + 4);
                        let scratch = (&mut least, &mut *events);
                        let group = &mut out[i - start..to - start];
                        total += sums_of(&base, (i, &runs[..count], whole), group, scratch, vector);
                        i = to;
                    }
                }
                cell += 1;
            }
            (least, total)
        };
        let combine = |a: (f64, usize), b: (f64, usize)| (a.0.min(b.0), a.1 + b.1);
        let mut events = Vec::new();
        let lanes = chunks(&mut sums.robots[..], CHUNK_ROBOTS);
        let (least, total) = exec.map_reduce(lanes, &mut events, Vec::new, chunk, || (f64::INFINITY, 0), combine);
        sums.least_squared = least;
        self.fresh = false;
        self.last_entries = total;
        if total > self.max_entries { Err(self.max_entries) } else { Ok(()) }
    }
}

#[cfg(test)]
mod tests {
    use sans_behavior::{Align, Avoid, Cohere, Decide, Neighbors, Records, SwarmView, Weighting};

    use super::*;
    use crate::neighbors::{NeighborSearch, Ranges};

    /// Each slot's sums over its list, in the list's order, by the scalar operations
    /// of the records and the behaviours (the reference), and the least squared
    /// distance.
    fn from_lists(
        slots: &[[f64; 2]],
        bearings: &[[f64; 2]],
        robots: &[u32],
        lists: &Neighbors,
        space: Space,
        avoid: AvoidRange,
    ) -> (Vec<NeighborSum>, f64) {
        let mut least = f64::INFINITY;
        let sums = (0..slots.len())
            .map(|i| {
                let mut s = NeighborSum::default();
                for &j in lists.of(i) {
                    let j = j as usize;
                    let o = space.offset(slots[i], slots[j]);
                    let d2 = o[0] * o[0] + o[1] * o[1];
                    s.count += 1;
                    s.offset = [s.offset[0] + o[0], s.offset[1] + o[1]];
                    s.bearing = [s.bearing[0] + bearings[j][0], s.bearing[1] + bearings[j][1]];
                    least = least.min(d2);
                    if d2 < avoid.within {
                        let p = push(avoid.ra, avoid.min_d, o, (robots[i], robots[j]));
                        s.push = [s.push[0] + p[0], s.push[1] + p[1]];
                    }
                }
                s
            })
            .collect();
        (sums, least)
    }

    /// The list path's own behaviours (the records, block by block, and avoidance,
    /// cohesion and alignment summing them) against the same behaviours reading
    /// `sums`, bit for bit, from a start that is not zero; returns the blocks' least
    /// squared distance, by the records.
    fn behaviours_agree(view: &SwarmView<'_>, sums: &NeighborSums) -> f64 {
        let with_sums = SwarmView { sums: Some(sums), ..*view };
        let mut least = f64::INFINITY;
        for first in (0..view.len()).step_by(64) {
            let block = first..(first + 64).min(view.len());
            let (mut records, mut none) = (Records::default(), Records::default());
            records.fill(view, block.clone(), false);
            none.empty(block.clone());
            least = least.min(records.least_squared());
            let behaviours: [&dyn Decide; 3] = [&Avoid, &Cohere, &Align];
            for b in behaviours {
                let w = Weighting { gain: 0.7, normalize: false };
                let (mut by_lists, mut by_sums) = (vec![[0.5, -0.25]; block.len()], vec![[0.5, -0.25]; block.len()]);
                b.add_weighted(&view.with_records(&records), w, &mut by_lists);
                b.add_weighted(&with_sums.with_records(&none), w, &mut by_sums);
                let bits = |v: &[[f64; 2]]| v.iter().map(|p| p.map(f64::to_bits)).collect::<Vec<_>>();
                assert_eq!(bits(&by_lists), bits(&by_sums), "block from {first}");
            }
        }
        least
    }

    fn bits(s: &NeighborSum) -> [u64; 7] {
        let f = |v: [f64; 2]| v.map(f64::to_bits);
        let ([a, b], [c, d], [e, g]) = (f(s.offset), f(s.bearing), f(s.push));
        [u64::from(s.count), a, b, c, d, e, g]
    }

    #[test]
    fn the_scans_sums_are_the_lists_sums_bit_for_bit() {
        // Clumped swarms (so cells hold several robots and some pairs lie within R_a),
        // with coincident robots, pairs at exactly R_s on an axis, and robots on a
        // torus's seams; R_a below, above and at zero against R_s = 10; the positions'
        // columns made or not. The scan's sums, portable and in AVX2, on one thread and
        // on several, are the reference's over the grid's own lists.
        let mut uniform = crate::neighbors::tests::uniforms(0x9e37_79b9_7f4a_7c15);
        let (mut compared, mut pushed, mut coincident) = (0, 0, 0);
        let (mut wholes, mut shifted) = (0, 0);
        // The tori: 5 (reach 1) and 19 cells across (the runs' shifts), 7 (the least for
        // them at reach 2), and 6, 5 and 4 (the whole minimum image).
        let tori = [(400, 37.0), (350, 32.0), (320, 27.5), (300, 25.0)];
        let cases = [(70, 60.0, true), (1500, 100.0, true), (1500, 100.0, false)]
            .into_iter()
            .chain(tori.into_iter().map(|(n, side)| (n, side, true)));
        for (n, side, wrap) in cases {
            let mut positions: Vec<[f64; 2]> = (0..n)
                .map(|k| {
                    let c = [(k % 5) as f64 * 0.2 * side, (k % 3) as f64 * 0.3 * side];
                    [c[0] + 0.15 * side * uniform(), c[1] + 0.15 * side * uniform()]
                })
                .collect();
            // Coincident pairs, a pair exactly R_s apart, the seams.
            positions[1] = positions[0];
            positions[3] = positions[2];
            positions[5] = [positions[4][0] + 10.0, positions[4][1]];
            positions[6] = [0.0, 0.5 * side];
            positions[7] = [side - 1e-9, 0.5 * side];
            positions[8] = [0.5 * side, side - 3.0];
            let space = if wrap { Space::Torus { x0: 0.0, y0: 0.0, width: side, height: side } } else { Space::Plane };
            let positions: Vec<[f64; 2]> = positions.iter().map(|&p| space.wrap(p)).collect();
            let bearings: Vec<[f64; 2]> = (0..n)
                .map(|k| {
                    let a = 0.37 * k as f64;
                    [a.cos(), a.sin()]
                })
                .collect();
            for ra in [2.0, 12.0, 0.0] {
                let avoid = AvoidRange::of(ra);
                for columns_max in [usize::MAX, 0] {
                    let mut searcher = Searcher::new(NeighborSearch::Grid, Ranges { comm: 10.0 }, space, 1e9);
                    searcher.columns_max = columns_max;
                    let alive = vec![true; n];
                    let order = searcher.rebuild(&positions, &alive, Exec::Serial).expect("the grid").to_vec();
                    assert!(searcher.sums_in_scan(n), "no skin");
                    let slots: Vec<[f64; 2]> = order.iter().map(|&o| positions[o as usize]).collect();
                    let turned: Vec<[f64; 2]> = order.iter().map(|&o| bearings[o as usize]).collect();
                    let mut lists = Neighbors::new(n);
                    searcher.fill(&slots, &alive, &mut lists, Exec::Serial).expect("within the budget");
                    let (reference, least) = from_lists(&slots, &turned, &order, &lists, space, avoid);
                    for (vector, exec) in [(false, Exec::Serial), (true, Exec::Serial), (true, Exec::Parallel)] {
                        let mut sums = NeighborSums::default();
                        let pool = rayon::ThreadPoolBuilder::new().num_threads(3).build().expect("a pool");
                        searcher.portable = !vector;
                        pool.install(|| searcher.fill_sums(&slots, &turned, &order, avoid, &mut sums, exec))
                            .expect("within the budget");
                        assert_eq!(sums.least_squared.to_bits(), least.to_bits(), "n {n}, R_a {ra}");
                        for (i, (a, b)) in sums.robots.iter().zip(&reference).enumerate() {
                            assert_eq!(bits(a), bits(b), "slot {i} of {n} (wrap {wrap}, R_a {ra}, vector {vector})");
                        }
                        let view = SwarmView {
                            bearings: &turned,
                            robots: &order,
                            offsets_found: true,
                            space,
                            avoid_range_m: ra,
                            comm_range_m: 10.0,
                            ..SwarmView::new(&slots, &[], &lists)
                        };
                        assert_eq!(behaviours_agree(&view, &sums).to_bits(), least.to_bits());
                        compared += 1;
                    }
                    let mut runs = [Run::default(); MAX_RUNS];
                    let (_, whole) = searcher.runs(0, 0, &mut runs);
                    wholes += usize::from(whole);
                    shifted += usize::from(runs.iter().any(|r| r.shift != [0.0, 0.0]));
                    pushed += reference.iter().filter(|s| s.push != [0.0, 0.0]).count();
                    coincident += reference.iter().filter(|s| s.push[0].abs() > 1e30).count();
                }
            }
        }
        assert_eq!(compared, 126);
        assert!(pushed > 1000 && coincident >= 4, "{pushed} pushed, {coincident} coincident");
        // Corner cells: the three narrowest tori take the whole minimum image, the
        // other three tori their runs' shifts (each case six times: three R_a, two
        // ways to gather).
        assert_eq!((wholes, shifted), (18, 18));
    }

    #[test]
    fn the_scans_sums_keep_the_lists_budget() {
        // 200 robots within range of each other: 39,800 entries. A budget of fewer
        // fails the fill, as the lists' does, and one of as many does not.
        let positions: Vec<[f64; 2]> = (0..200).map(|k| [f64::from(k % 20) * 0.3, f64::from(k / 20) * 0.3]).collect();
        let bearings = vec![[1.0, 0.0]; 200];
        let avoid = AvoidRange::of(1.0);
        for (budget, ok) in [(39_799, false), (39_800, true)] {
            let mut searcher = Searcher::new(NeighborSearch::Grid, Ranges { comm: 10.0 }, Space::Plane, 1e9);
            searcher.max_entries = budget;
            let order = searcher.rebuild(&positions, &[true; 200], Exec::Serial).expect("the grid").to_vec();
            let slots: Vec<[f64; 2]> = order.iter().map(|&o| positions[o as usize]).collect();
            let mut sums = NeighborSums::default();
            let got = searcher.fill_sums(&slots, &bearings, &order, avoid, &mut sums, Exec::Serial);
            assert_eq!(got, if ok { Ok(()) } else { Err(budget) });
            let mut lists = Neighbors::new(200);
            assert_eq!(searcher.fill(&slots, &[true; 200], &mut lists, Exec::Serial).is_ok(), ok);
        }
    }
}
