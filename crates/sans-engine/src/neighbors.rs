//! Out-of-range determination (thesis 3.1.1): who is in each robot's communication range.
//!
//! Two searches give the same neighbour sets. **All pairs** (small swarms) tests every
//! pair each step; robots stay in robot order and each list is ascending (model.md's
//! reference order). **The grid** (large swarms) keeps the robots' state *in cell
//! order*: when it rebuilds, it bins the robots by counting sort into square cells of
//! at least `(R_s + skin) / reach` and hands the stepper the permutation that sorts the
//! slots by cell (stable, so robots within a cell keep their order), so a cell is a run
//! of consecutive slots and a robot's candidates are the runs of its `2 reach + 1`
//! rows of cells. With a skin (slow swarms), each robot keeps its candidates within
//! `R_s + skin` until any robot may have moved `skin / 2` (the sum of each step's
//! longest move, a bound on every displacement), and the exact test runs over them
//! every step; without one (fast swarms) the grid is rebuilt every step and the scan is
//! the exact test. Either way a list is in the grid's own fixed order (cells row by row,
//! slot order within a cell), fixed by the positions alone, so neither search depends
//! on the thread count, and sums over a grid list agree with the reference to rounding,
//! as model.md allows. The exact test is the same everywhere, so the sets never change.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

mod sums;
pub(crate) use sums::AvoidRange;

use crate::exec::{Exec, zip};
use sans_behavior::{NeighborChunk, Neighbors, Space, minimum_image, sqrt_below};

/// Which neighbour search a simulation uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum NeighborSearch {
    /// The grid when it pays (more than [`GRID_MIN_ROBOTS`] robots), all pairs otherwise.
    #[default]
    Auto,
    /// Every pair, `O(N^2)`.
    AllPairs,
    /// The uniform grid, `O(N)` for a bounded density.
    Grid,
}

/// Where the swarm is dense (more than this many robots per `R_c` by `R_c` square, `R_c
/// = R_s + skin`, on average over its extent) the grid's reach is 2: 5 by 5 cells of
/// `R_c / 2` cover `6.25 R_c^2` around the `pi R_c^2` that hold the candidates, where 3
/// by 3 cells of `R_c` cover `9 R_c^2`. Sparser swarms keep 3 by 3 cells: fewer cells
/// to bin and fewer runs of memory to read, which is what costs when cells hold few robots.
const DENSE_ROBOTS_PER_CELL: f64 = 6.0;

/// Below this many robots all pairs are cheaper than building a grid.
pub const GRID_MIN_ROBOTS: usize = 64;

/// The skins a grid considers, as fractions of `R_s` (0: rebuild every step).
const SKINS: [f64; 7] = [0.0, 0.05, 0.1, 0.15, 0.2, 0.3, 0.5];

/// A rebuild's fixed cost per robot (binning, the permutation of every state array), in
/// units of one candidate's distance test: measured on W2 and the flocking workload.
const REBUILD_PER_ROBOT: f64 = 12.0;

/// The search's reusable buffers (no allocation per step once warm).
#[derive(Debug, Default)]
pub(crate) struct Searcher {
    mode: NeighborSearch,
    ranges: Ranges,
    /// The thresholds every fill tests against, found once.
    limits: Limits,
    space: Space,
    /// The longest a step can move a robot, metres (to choose the skin).
    step_m: f64,
    /// The skin of the current candidates, metres.
    skin_m: f64,
    /// `d^2 < candidate_below` exactly when a pair is within `R_s + skin`.
    candidate_below: f64,
    /// Bound on how far any robot has moved since the candidates were built.
    drift_m: f64,
    /// Whether the grid (and the candidates, with a skin) are valid.
    built: bool,
    /// Whether the grid was rebuilt since the last fill (the candidates are due).
    fresh: bool,
    /// Each slot's candidates, when the skin is not 0.
    candidates: Neighbors,
    /// The chunks' candidate buffers.
    buffers: Vec<Candidates>,
    /// The most entries one fill may list ([`MAX_NEIGHBOR_ENTRIES`]; less in tests).
    max_entries: usize,
    /// The entries the last fill listed (0 before the first).
    last_entries: usize,
    grid: GridShape,
    /// The cell of each slot, while sorting.
    cell_of: Vec<u32>,
    /// The first slot of each cell, one more entry than cells.
    cell_start: Vec<u32>,
    /// The permutation of the last rebuild: `order[new] = old`.
    order: Vec<u32>,
    /// The positions' x and y as columns, while a fill runs (kept allocated).
    xs: Vec<f64>,
    ys: Vec<f64>,
    /// The most robots for which a fill makes the columns ([`COLUMNS_MAX_ROBOTS`]; other
    /// values in tests).
    columns_max: usize,
    /// Whether [`Searcher::fill_sums`] takes its portable path even where the CPU has
    /// AVX2 (the tests compare both).
    portable: bool,
}

#[derive(Debug, Default, Clone, Copy)]
struct GridShape {
    x0: f64,
    y0: f64,
    /// Cell width and height.
    cw: f64,
    ch: f64,
    nx: usize,
    ny: usize,
    /// Cells scanned on each side of a robot's own.
    reach: usize,
    /// Whether columns and rows wrap around (a torus).
    wrap: bool,
}

/// A search's squared-distance threshold.
#[derive(Debug, Default, Clone, Copy)]
struct Limits {
    /// `d^2 < in_range_below` exactly when `sqrt(d^2) < R_s`.
    in_range_below: f64,
}

/// The distance a search needs: `R_s`.
#[derive(Debug, Default, Clone, Copy)]
pub(crate) struct Ranges {
    /// `R_s`, metres.
    pub comm: f64,
}

/// The most entries the neighbour lists of one step may hold together (each pair twice):
/// 2^29, 2 GiB of lists. A swarm that would list more fails its run, it is not left to
/// exhaust the memory.
pub const MAX_NEIGHBOR_ENTRIES: usize = 1 << 29;

/// A chunk's fill takes its entries from the step's budget once it has listed at least
/// this many since its last take (and
/// what is left at its end), not robot by robot: one atomic update per 4,096 entries.
const TAKE_ENTRIES: usize = 1 << 12;

/// On a torus, while the last fill's lists held at most this many entries, a search
/// keeps each entry's offset `p_j - p_i` (the minimum image) beside its slot
/// ([`NeighborChunk::found_offsets`]: 16 bytes an entry more, about 8 MiB at this
/// bound, each chunk within its share of it), so the decision reads them instead of
/// finding them again. Larger lists keep the slots alone (4 bytes an entry): the
/// offsets would no longer be in the caches when read (boids at 32,000 and 128,000
/// birds ran 12% and 10% slower with them kept, BENCHMARKS.md).
pub const OFFSETS_MAX_ENTRIES: usize = 1 << 19;

/// Where a fill writes a chunk's lists: the slots, and (while the chunk keeps them)
/// their offsets, each column at least as long as the entries written.
struct Lists {
    slots: Vec<u32>,
    offsets: Option<(Vec<f64>, Vec<f64>)>,
}

/// Lengthens `column` to at least `need`: kept long enough rather than resized per
/// robot (which would clear it each time); it grows by an eighth, not doubled: the
/// lists are most of a large swarm's memory, and their total changes little from step
/// to step.
fn lengthen<T: Copy + Default>(column: &mut Vec<T>, need: usize) {
    if column.len() < need {
        if column.capacity() < need {
            column.reserve_exact(need + need / 8 - column.len());
        }
        column.resize(need, T::default());
    }
}

/// The positions' x and y as two columns, where a fill made them ([`COLUMNS_MAX_ROBOTS`]).
type Columns<'a> = Option<(&'a [f64], &'a [f64])>;

/// Up to this many robots a grid fill first copies the positions into an x and a y
/// column, so a cell's candidates are gathered by copies of runs (boids at 1,000 birds:
/// 2.5% fewer instructions, the gather's 15% fewer). Past it the 16 bytes a robot are left out: a swarm of 10^6
/// robots stays within 200 bytes a robot.
const COLUMNS_MAX_ROBOTS: usize = 1 << 17;

/// Everything a chunk fill reads.
struct Inputs<'a> {
    positions: &'a [[f64; 2]],
    /// The positions as columns, where the fill made them.
    columns: Columns<'a>,
    alive: &'a [bool],
    space: Space,
    /// Entries the lists may still take this step (of [`MAX_NEIGHBOR_ENTRIES`]).
    left: &'a AtomicUsize,
    /// Set once a chunk's take of its entries would pass what is left.
    over: &'a AtomicBool,
}

/// `xs` and `ys` emptied and filled with the positions' x and y.
fn refill_columns(xs: &mut Vec<f64>, ys: &mut Vec<f64>, positions: &[[f64; 2]]) {
    xs.clear();
    ys.clear();
    xs.extend(positions.iter().map(|p| p[0]));
    ys.extend(positions.iter().map(|p| p[1]));
}

/// Entries past a candidate buffer's last ([`Candidates::seal`]): the vector scan reads
/// its last four whole and masks them.
const PAD_CANDIDATES: usize = 3;

/// Candidates gathered into contiguous columns (their slots and coordinates), so the
/// distance test is one loop over contiguous memory that vectorises. The robots of one
/// grid cell share their candidates: the buffer is kept while they are scanned.
#[derive(Debug)]
struct Candidates {
    /// What the buffer holds: a grid cell, or [`Candidates::NONE`].
    key: usize,
    slots: Vec<u32>,
    xs: Vec<f64>,
    ys: Vec<f64>,
    /// Whether no difference between a candidate and a robot the buffer is for can
    /// wrap around a torus ([`GridShape::unwrapped_around`]): each is then its own
    /// minimum image, and the scan skips the reduction, which would leave it as it is.
    unwrapped: bool,
}

impl Default for Candidates {
    /// An empty buffer that holds no cell.
    fn default() -> Self {
        Self { key: Self::NONE, slots: Vec::new(), xs: Vec::new(), ys: Vec::new(), unwrapped: false }
    }
}

impl Candidates {
    /// A key no grid cell has.
    const NONE: usize = usize::MAX;

    fn start(&mut self, key: usize) {
        self.key = key;
        self.unwrapped = false;
        self.slots.clear();
        self.xs.clear();
        self.ys.clear();
    }

    /// Ends the buffer with [`PAD_CANDIDATES`] entries that are never in range (so a
    /// four-wide load from any candidate stays within the columns).
    fn seal(&mut self) {
        self.slots.extend([u32::MAX; PAD_CANDIDATES]);
        self.xs.extend([f64::NAN; PAD_CANDIDATES]);
        self.ys.extend([f64::NAN; PAD_CANDIDATES]);
    }

    /// The candidates of a sealed buffer.
    fn count(&self) -> usize {
        self.slots.len() - PAD_CANDIDATES
    }

    /// Appends the consecutive slots `from..to`: two copies of runs of `columns` (the
    /// positions' x and y, where the fill made them), else split from the positions.
    fn push_run(&mut self, positions: &[[f64; 2]], columns: Columns<'_>, from: u32, to: u32) {
        let range = from as usize..to as usize;
        self.slots.extend(from..to);
        if let Some((xs, ys)) = columns {
            self.xs.extend_from_slice(&xs[range.clone()]);
            self.ys.extend_from_slice(&ys[range]);
        } else {
            let run = &positions[range];
            self.xs.extend(run.iter().map(|p| p[0]));
            self.ys.extend(run.iter().map(|p| p[1]));
        }
    }

    /// Appends every slot that is alive.
    fn push_alive(&mut self, positions: &[[f64; 2]], alive: &[bool]) {
        for (j, (p, _)) in positions.iter().zip(alive).enumerate().filter(|(_, (_, a))| **a) {
            self.slots.push(j as u32);
            self.xs.push(p[0]);
            self.ys.push(p[1]);
        }
    }

    /// Appends the slots of `list` that are alive.
    fn push_list(&mut self, positions: &[[f64; 2]], list: &[u32], alive: &[bool]) {
        for &j in list.iter().filter(|&&j| alive[j as usize]) {
            self.slots.push(j);
            self.xs.push(positions[j as usize][0]);
            self.ys.push(positions[j as usize][1]);
        }
    }
}

impl Inputs<'_> {
    /// Robot `i`'s candidates `c` tested against `below` (exactly `sqrt(d^2) < R` for
    /// the range `R` they were gathered for): those inside appended to the lists from
    /// entry `*len` (advancing `*len`; the columns grow as needed, and are longer than
    /// `*len`), with their offsets where the lists keep them.
    fn scan(&self, i: usize, c: &Candidates, below: f64, out: &mut Lists, len: &mut usize) {
        let count = c.count();
        // Past the budget nothing more is listed (the fill then fails the step).
        if self.over.load(Ordering::Relaxed) {
            return;
        }
        // Room for the last four-wide store of the candidates' last four.
        let (at, need) = (*len, *len + count + PAD_CANDIDATES);
        lengthen(&mut out.slots, need);
        // One loop of a fixed length for all the robots of a cell (so its end is
        // predicted), with no branch on the unpredictable range test: every candidate
        // is written and the length advanced by the test. Every candidate is alive
        // (the buffers hold no other).
        let pi = self.positions[i];
        // Away from a torus's seams the plane's test gives the torus's bits.
        let space = if c.unwrapped { Space::Plane } else { self.space };
        let slots_out = &mut out.slots[at..need];
        let offsets = out.offsets.as_mut().map(|(dx, dy)| {
            lengthen(dx, need);
            lengthen(dy, need);
            (&mut dx[at..need], &mut dy[at..need])
        });
        let probe = Probe { space, pi, me: i as u32, below };
        let n = compact_in(probe, Candidate { slots: &c.slots, xs: &c.xs, ys: &c.ys, count }, slots_out, offsets);
        *len = at + n;
    }

    /// Takes `entries` from what the lists may still take this step: past it, marks the
    /// fill over (nothing more is then listed).
    fn take(&self, entries: usize) {
        if self.left.fetch_update(Ordering::Relaxed, Ordering::Relaxed, |left| left.checked_sub(entries)).is_err() {
            self.over.store(true, Ordering::Relaxed);
        }
    }
}

/// A robot's candidates: the first `count` entries of its columns, which are of one
/// length and, as a sealed buffer's, [`PAD_CANDIDATES`] longer (those entries are never
/// listed).
#[derive(Clone, Copy)]
struct Candidate<'a> {
    slots: &'a [u32],
    xs: &'a [f64],
    ys: &'a [f64],
    count: usize,
}

/// The robot a scan is for: its position, its slot (never its own neighbour), the
/// squared range its candidates are tested against, and the space they are in.
#[derive(Clone, Copy)]
struct Probe {
    space: Space,
    pi: [f64; 2],
    me: u32,
    below: f64,
}

/// Where a scan writes the offsets of the candidates it keeps (x, then y), when it does.
type OffsetsOut<'a> = Option<(&'a mut [f64], &'a mut [f64])>;

/// The candidates of `c` within `below` of `pi` (squared distance, the minimum image on
/// a torus), but `me`, written to `out` from 0 in candidate order, and with `offsets`
/// their offsets `p_j - p_i` to its columns; returns how many. `out` and the offsets'
/// columns hold `c.count + PAD_CANDIDATES` entries.
///
/// Where the CPU has AVX2 (found at run time) four candidates are tested at once: the
/// same subtractions, products and sum in the same order (no fused multiply-add), so
/// each squared distance and offset, and so each list, is the portable loop's bit for
/// bit (a unit test compares both paths on planes and tori).
#[inline]
#[allow(unsafe_code, reason = "the AVX2 path is called only where the CPU has AVX2")]
fn compact_in(probe: Probe, c: Candidate<'_>, out: &mut [u32], offsets: OffsetsOut<'_>) -> usize {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe {
            match offsets {
                None => avx2::compact::<false>(probe, c, out, &mut [], &mut []),
                Some((dx, dy)) => avx2::compact::<true>(probe, c, out, dx, dy),
            }
        };
    }
    compact_portable(probe, c, out, offsets)
}

/// [`compact_in`] one candidate at a time (any CPU; the columns need no padding).
#[inline]
fn compact_portable(probe: Probe, c: Candidate<'_>, out: &mut [u32], offsets: OffsetsOut<'_>) -> usize {
    let (Probe { space, pi, me, below }, Candidate { slots, xs, ys, count }) = (probe, c);
    let slots = &slots[..count];
    match space {
        Space::Plane => compact(slots, me, below, out, offsets, |k| (xs[k] - pi[0], ys[k] - pi[1])),
        Space::Torus { width, height, .. } => compact(slots, me, below, out, offsets, |k| {
            (minimum_image(xs[k] - pi[0], width), minimum_image(ys[k] - pi[1], height))
        }),
    }
}

/// [`compact_in`] four candidates an instruction: the four tests' mask picks, from a
/// table, the shuffle that packs the slots inside to the front of one 16-byte store
/// (and the permutation that packs their offsets to the front of a 32-byte store).
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code, reason = "unaligned loads and stores within the columns and `out`")]
mod avx2 {
    use std::arch::x86_64::{
        __m256d, _CMP_GE_OQ, _CMP_LT_OQ, _mm_castsi128_ps, _mm_cmpeq_epi32, _mm_loadu_si128, _mm_movemask_ps,
        _mm_set1_epi32, _mm_shuffle_epi8, _mm_storeu_si128, _mm256_add_pd, _mm256_blendv_pd, _mm256_castpd_si256,
        _mm256_castsi256_pd, _mm256_cmp_pd, _mm256_loadu_pd, _mm256_loadu_si256, _mm256_movemask_pd, _mm256_mul_pd,
        _mm256_permutevar8x32_epi32, _mm256_set1_pd, _mm256_storeu_pd, _mm256_sub_pd,
    };

    use super::{Candidate, PAD_CANDIDATES, Probe, Space};

    /// For each mask of four lanes, the byte shuffle that moves the lanes set (4 bytes
    /// each, in order) to the front.
    const PACK: [[u8; 16]; 16] = {
        let mut table = [[0x80u8; 16]; 16];
        let mut mask = 0;
        while mask < 16 {
            let (mut lane, mut to) = (0, 0);
            while lane < 4 {
                if mask & (1 << lane) != 0 {
                    let mut b = 0;
                    while b < 4 {
                        table[mask][4 * to + b] = (4 * lane + b) as u8;
                        b += 1;
                    }
                    to += 1;
                }
                lane += 1;
            }
            mask += 1;
        }
        table
    };

    /// For each mask of four lanes, the permutation of eight 4-byte words that moves
    /// the lanes set (8 bytes each, in order) to the front.
    const PACK_WIDE: [[i32; 8]; 16] = {
        let mut table = [[0i32; 8]; 16];
        let mut mask = 0;
        while mask < 16 {
            let (mut lane, mut to) = (0, 0);
            while lane < 4 {
                if mask & (1 << lane) != 0 {
                    table[mask][2 * to] = 2 * lane;
                    table[mask][2 * to + 1] = 2 * lane + 1;
                    to += 1;
                }
                lane += 1;
            }
            mask += 1;
        }
        table
    };

    /// [`super::minimum_image`] of four differences: `d - w` where `d >= w / 2`, `d + w`
    /// where `d < -w / 2`, else `d`, each the scalar function's operation.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub(super) fn minimum_image(d: __m256d, w: __m256d, half: __m256d, minus_half: __m256d) -> __m256d {
        let below = _mm256_blendv_pd(d, _mm256_add_pd(d, w), _mm256_cmp_pd::<_CMP_LT_OQ>(d, minus_half));
        _mm256_blendv_pd(below, _mm256_sub_pd(d, w), _mm256_cmp_pd::<_CMP_GE_OQ>(d, half))
    }

    /// With `OFFSETS`, the kept candidates' offsets go to `ox` and `oy` (as long as
    /// `out`); without, those two are not read. The columns and the outputs hold
    /// [`PAD_CANDIDATES`] entries past the candidates: the last one to three are read and
    /// stored four-wide, masked.
    #[target_feature(enable = "avx2")]
    pub(super) fn compact<const OFFSETS: bool>(
        probe: Probe,
        c: Candidate<'_>,
        out: &mut [u32],
        ox: &mut [f64],
        oy: &mut [f64],
    ) -> usize {
        let (Probe { space, pi, me, below }, count) = (probe, c.count);
        let room = count + PAD_CANDIDATES;
        assert!(c.slots.len() >= room && c.xs.len() >= room && c.ys.len() >= room && out.len() >= room);
        assert!(!OFFSETS || (ox.len() >= room && oy.len() >= room));
        let (px, py, limit) = (_mm256_set1_pd(pi[0]), _mm256_set1_pd(pi[1]), _mm256_set1_pd(below));
        let torus = match space {
            Space::Plane => None,
            Space::Torus { width, height, .. } => Some((width, height)),
        };
        let (w, h) = torus.unwrap_or((0.0, 0.0));
        let (ww, wh) = (_mm256_set1_pd(w), _mm256_set1_pd(h));
        let (hw, hh) = (_mm256_set1_pd(0.5 * w), _mm256_set1_pd(0.5 * h));
        let (mhw, mhh) = (_mm256_set1_pd(-(0.5 * w)), _mm256_set1_pd(-(0.5 * h)));
        let mine = _mm_set1_epi32(me.cast_signed());
        // The four candidates from `k`, of which the lanes of `valid` count: those
        // inside and not the robot itself stored from `n`, four lanes whole.
        // SAFETY (of each call): lanes `k..k + 4` are within the columns and the stores'
        // `n..n + 4` within `out` (and `ox`, `oy`), since `n <= k < count` and each is
        // `count + 3` long (asserted).
        let keep = |k: usize, valid: i32, n: usize, out: &mut [u32], ox: &mut [f64], oy: &mut [f64]| unsafe {
            let mut dx = _mm256_sub_pd(_mm256_loadu_pd(c.xs.as_ptr().add(k)), px);
            let mut dy = _mm256_sub_pd(_mm256_loadu_pd(c.ys.as_ptr().add(k)), py);
            if torus.is_some() {
                dx = minimum_image(dx, ww, hw, mhw);
                dy = minimum_image(dy, wh, hh, mhh);
            }
            let d2 = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
            let inside = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(d2, limit));
            let slots = _mm_loadu_si128(c.slots.as_ptr().add(k).cast());
            let me_lane = _mm_movemask_ps(_mm_castsi128_ps(_mm_cmpeq_epi32(slots, mine)));
            let keep = (inside & valid & !me_lane) as usize;
            let pack = _mm_loadu_si128(PACK[keep].as_ptr().cast());
            _mm_storeu_si128(out.as_mut_ptr().add(n).cast(), _mm_shuffle_epi8(slots, pack));
            if OFFSETS {
                let wide = _mm256_loadu_si256(PACK_WIDE[keep].as_ptr().cast());
                let packed = |v| _mm256_castsi256_pd(_mm256_permutevar8x32_epi32(_mm256_castpd_si256(v), wide));
                _mm256_storeu_pd(ox.as_mut_ptr().add(n), packed(dx));
                _mm256_storeu_pd(oy.as_mut_ptr().add(n), packed(dy));
            }
            keep.count_ones() as usize
        };
        let mut n = 0;
        let mut k = 0;
        while k + 4 <= count {
            n += keep(k, 0b1111, n, out, ox, oy);
            k += 4;
        }
        if k < count {
            // The last one to three, masked.
            n += keep(k, (1 << (count - k)) - 1, n, out, ox, oy);
        }
        n
    }
}

/// The loop of [`compact_in`]: candidate `k` is slot `slots[k]` at offset `d(k)`; those
/// within `below` (squared) but `me` are written to `out` from 0, with their offsets to
/// `offsets`' columns. Returns how many.
#[inline]
#[allow(clippy::needless_bitwise_bool, reason = "`&` keeps the unpredictable range test free of branches")]
fn compact(
    slots: &[u32],
    me: u32,
    below: f64,
    out: &mut [u32],
    offsets: OffsetsOut<'_>,
    d: impl Fn(usize) -> (f64, f64),
) -> usize {
    let mut n = 0;
    match offsets {
        None => {
            for (k, &j) in slots.iter().enumerate() {
                let (dx, dy) = d(k);
                out[n] = j;
                n += usize::from((dx * dx + dy * dy < below) & (j != me));
            }
        }
        Some((ox, oy)) => {
            for (k, &j) in slots.iter().enumerate() {
                let (dx, dy) = d(k);
                (out[n], ox[n], oy[n]) = (j, dx, dy);
                n += usize::from((dx * dx + dy * dy < below) & (j != me));
            }
        }
    }
    n
}

impl Searcher {
    /// A search for robots that move at most `step_m` metres a step.
    pub(crate) fn new(mode: NeighborSearch, ranges: Ranges, space: Space, step_m: f64) -> Self {
        let limits = Limits { in_range_below: sqrt_below(ranges.comm) };
        let (max_entries, columns_max) = (MAX_NEIGHBOR_ENTRIES, COLUMNS_MAX_ROBOTS);
        Self { mode, ranges, limits, space, step_m, max_entries, columns_max, ..Self::default() }
    }

    /// Whether this search keeps the robots in cell order (the grid) for `count` robots.
    pub(crate) fn uses_grid(&self, count: usize) -> bool {
        match self.mode {
            NeighborSearch::Auto => count > GRID_MIN_ROBOTS,
            NeighborSearch::AllPairs => false,
            NeighborSearch::Grid => true,
        }
    }

    /// Records that every robot moved at most `m` metres in the last step.
    pub(crate) fn moved(&mut self, m: f64) {
        self.drift_m += m;
    }

    /// Rebuilds the grid when it is due (grid searches only): bins the robots, chooses
    /// the skin and returns the permutation that puts the slots in cell order (`order[new]
    /// = old`), which the caller applies to every per-robot array before the next
    /// [`Searcher::fill`].
    pub(crate) fn rebuild(&mut self, positions: &[[f64; 2]], alive: &[bool], exec: Exec) -> Option<&[u32]> {
        if !self.uses_grid(positions.len()) {
            return None;
        }
        // `2 * drift <= skin`: no two robots came more than the skin closer.
        if self.built && 2.0 * self.drift_m <= self.skin_m {
            return None;
        }
        self.drift_m = 0.0;
        let (extent, n_alive) = self.extent(positions, alive);
        self.skin_m = self.choose_skin(extent, n_alive);
        let reach_range = self.ranges.comm + self.skin_m;
        self.candidate_below = if self.skin_m > 0.0 {
            // Far enough out that rounding never drops a pair within `R_s + skin`.
            reach_range * reach_range * (1.0 + 1e-12)
        } else {
            self.limits.in_range_below
        };
        self.grid = GridShape::new(extent, n_alive, reach_range, self.space);
        self.sort(positions, alive, exec);
        self.built = true;
        self.fresh = true;
        Some(&self.order)
    }

    /// The permutation of the last rebuild: `order[new slot] = old slot`.
    pub(crate) fn order(&self) -> &[u32] {
        &self.order
    }

    /// The rectangle the grid covers (the domain on a torus, else the alive robots'
    /// bounding box) and the number of alive robots.
    fn extent(&self, positions: &[[f64; 2]], alive: &[bool]) -> ([f64; 4], usize) {
        let n_alive = alive.iter().filter(|a| **a).count();
        if let Space::Torus { x0, y0, width, height } = self.space {
            return ([x0, x0 + width, y0, y0 + height], n_alive);
        }
        let mut e = [f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY];
        for (p, a) in positions.iter().zip(alive) {
            if *a {
                e = [e[0].min(p[0]), e[1].max(p[0]), e[2].min(p[1]), e[3].max(p[1])];
            }
        }
        if n_alive == 0 {
            e = [0.0; 4];
        }
        (e, n_alive)
    }

    /// The skin that minimises the expected scan cost per step, in candidate tests per
    /// robot: each step's exact test over `pi (R_s + s)^2 rho` candidates, and every
    /// `floor(s / 2 m)` steps (`m` the longest step) a rebuild costing
    /// [`REBUILD_PER_ROBOT`] plus its scan of the cells. Without a skin the rebuild's
    /// scan is the exact test.
    fn choose_skin(&self, extent: [f64; 4], n_alive: usize) -> f64 {
        let area = ((extent[1] - extent[0]).max(self.ranges.comm) * (extent[3] - extent[2]).max(self.ranges.comm))
            .max(f64::MIN_POSITIVE);
        let rho = n_alive as f64 / area;
        let cells_area = |r: f64| if rho * r * r > DENSE_ROBOTS_PER_CELL { 6.25 * r * r } else { 9.0 * r * r };
        let rs = self.ranges.comm;
        let cost = |f: f64| {
            let r = rs * (1.0 + f);
            if f == 0.0 {
                return REBUILD_PER_ROBOT + rho * cells_area(r);
            }
            let period = (f * rs / (2.0 * self.step_m)).floor();
            if period.is_nan() || period < 2.0 {
                return f64::INFINITY;
            }
            rho * std::f64::consts::PI * r * r + (REBUILD_PER_ROBOT + rho * cells_area(r)) / period
        };
        let best = SKINS.iter().copied().min_by(|a, b| cost(*a).total_cmp(&cost(*b))).unwrap_or(0.0);
        best * rs
    }

    /// Bins the slots by cell (counting sort, stable) into `order` and `cell_start`.
    fn sort(&mut self, positions: &[[f64; 2]], alive: &[bool], exec: Exec) {
        let grid = self.grid;
        let cells = grid.nx * grid.ny;
        // Robots that are not alive go after every cell, in slot order.
        let cell_of = |_, (p, a): (&[f64; 2], &bool)| if *a { grid.cell_index(*p) as u32 } else { cells as u32 };
        exec.map_collect(zip(positions, alive), cell_of, &mut self.cell_of);
        self.cell_start.clear();
        self.cell_start.resize(cells + 2, 0);
        for &c in &self.cell_of {
            self.cell_start[c as usize + 1] += 1;
        }
        for c in 0..=cells {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.order.clear();
        self.order.resize(positions.len(), 0);
        // `cell_start[c]` is used as a cursor, then restored by shifting back.
        for (slot, &c) in self.cell_of.iter().enumerate() {
            let cursor = &mut self.cell_start[c as usize];
            self.order[*cursor as usize] = slot as u32;
            *cursor += 1;
        }
        for c in (1..=cells + 1).rev() {
            self.cell_start[c] = self.cell_start[c - 1];
        }
        self.cell_start[0] = 0;
        self.cell_start.truncate(cells + 1);
        // Not kept between rebuilds: 4 bytes a robot.
        self.cell_of = Vec::new();
    }

    /// Fills every robot's neighbour list for the current positions (in the order the
    /// last rebuild left the slots in).
    ///
    /// Fails with the number of entries allowed when the lists would hold more than
    /// [`MAX_NEIGHBOR_ENTRIES`] together (scanning stops there: the lists pass the bound
    /// by at most [`TAKE_ENTRIES`] and one robot's candidates a chunk).
    pub(crate) fn fill(
        &mut self,
        positions: &[[f64; 2]],
        alive: &[bool],
        neighbors: &mut Neighbors,
        exec: Exec,
    ) -> Result<(), usize> {
        let left = AtomicUsize::new(self.max_entries);
        let over = AtomicBool::new(false);
        let grid = self.uses_grid(positions.len());
        // The positions as columns, for the cells' runs (made again each fill, kept
        // allocated).
        let (mut xs, mut ys) = (std::mem::take(&mut self.xs), std::mem::take(&mut self.ys));
        // (Not with a skin but just after a rebuild: the candidates' lists are read then.)
        let columns = grid && (self.skin_m == 0.0 || self.fresh) && positions.len() <= self.columns_max;
        if columns {
            refill_columns(&mut xs, &mut ys, positions);
        }
        let columns = columns.then_some((&xs[..], &ys[..]));
        let inputs = Inputs { positions, columns, alive, space: self.space, left: &left, over: &over };
        // One candidate buffer per chunk, kept from step to step.
        let mut buffers = std::mem::take(&mut self.buffers);
        buffers.resize_with(neighbors.chunks.len(), Candidates::default);
        if grid && self.skin_m > 0.0 && self.fresh {
            // Just rebuilt: the candidates within `R_s + skin`, from the cells.
            let mut candidates = std::mem::take(&mut self.candidates);
            let (this, below) = (&*self, self.candidate_below);
            // The candidates have a budget of their own, as large.
            let (left, over) = (AtomicUsize::new(self.max_entries), &over);
            let inputs = Inputs { left: &left, over, ..inputs };
            if candidates.chunks.len() != neighbors.chunks.len() {
                candidates = Neighbors::new(positions.len());
            }
            let build = |_, (chunk, c): (&mut NeighborChunk, &mut Candidates)| {
                c.key = Candidates::NONE;
                fill_chunk(chunk, &inputs, None, |i, out, len| this.grid_scan(i, &inputs, below, out, len, c));
            };
            exec.for_each(zip(&mut candidates.chunks[..], &mut buffers[..]), build);
            self.candidates = candidates;
        }
        self.fresh = false;
        let this = &*self;
        let below = self.limits.in_range_below;
        // On the plane an offset is two subtractions, which cost less to do again than
        // the scan's stores of them (W2 at 10^4 robots: 4.6% more instructions with them).
        // Each chunk within its share of the bound, which so holds for a first fill too,
        // or where the lists grow at once.
        let offsets = (self.space.is_torus() && self.last_entries <= OFFSETS_MAX_ENTRIES)
            .then(|| OFFSETS_MAX_ENTRIES / neighbors.chunks.len().max(1));
        let fill = |_, (chunk, c): (&mut NeighborChunk, &mut Candidates)| {
            c.key = Candidates::NONE;
            if !grid {
                // All pairs: every robot alive is every robot's candidate.
                c.start(0);
                c.push_alive(positions, alive);
                c.seal();
            }
            fill_chunk(chunk, &inputs, offsets, |i, out, len| {
                if !grid {
                    inputs.scan(i, c, below, out, len);
                } else if this.skin_m > 0.0 {
                    c.start(Candidates::NONE);
                    c.push_list(positions, this.candidates.of(i), alive);
                    c.seal();
                    inputs.scan(i, c, below, out, len);
                } else {
                    this.grid_scan(i, &inputs, below, out, len, c);
                }
            });
        };
        exec.for_each(zip(&mut neighbors.chunks[..], &mut buffers[..]), fill);
        self.buffers = buffers;
        (self.xs, self.ys) = (xs, ys);
        self.last_entries = neighbors.total();
        if over.load(Ordering::Relaxed) { Err(self.max_entries) } else { Ok(()) }
    }

    /// Robot `i`'s candidates from the cells around its own (each row of cells is one
    /// or, wrapping around a torus, two runs of consecutive slots), gathered once for
    /// all the robots of a cell.
    fn grid_scan(
        &self,
        i: usize,
        inputs: &Inputs<'_>,
        below: f64,
        out: &mut Lists,
        len: &mut usize,
        c: &mut Candidates,
    ) {
        let g = &self.grid;
        let (cx, cy) = g.cell_xy(inputs.positions[i]);
        if c.key != cy * g.nx + cx {
            self.gather(cx, cy, inputs.positions, inputs.columns, c);
        }
        inputs.scan(i, c, below, out, len);
    }

    /// Cell `(cx, cy)`'s candidates into `c` (sealed): the runs of the cells around it.
    fn gather(&self, cx: usize, cy: usize, positions: &[[f64; 2]], columns: Columns<'_>, c: &mut Candidates) {
        let g = &self.grid;
        c.start(cy * g.nx + cx);
        for row in g.rows(cy) {
            for (x0, x1) in g.columns(cx) {
                let (from, to) = (self.cell_start[row * g.nx + x0], self.cell_start[row * g.nx + x1 + 1]);
                c.push_run(positions, columns, from, to);
            }
        }
        c.unwrapped = g.unwrapped_around(cx, cy);
        c.seal();
    }
}

impl GridShape {
    /// Cells of at least `range / reach` over `extent` (the robots' bounding box, or a
    /// torus's domain), and no more cells than about 2 per robot.
    fn new(extent: [f64; 4], n_alive: usize, range: f64, space: Space) -> Self {
        let (w, h) = ((extent[1] - extent[0]).max(0.0), (extent[3] - extent[2]).max(0.0));
        let per_cell = n_alive as f64 / ((w / range + 1.0) * (h / range + 1.0));
        let reach = if per_cell > DENSE_ROBOTS_PER_CELL { 2 } else { 1 };
        // The 1e-6 is far more than the rounding of a cell index (about 1e-16 of the
        // index): two robots less than `range` apart are never more than `reach` cells apart.
        let mut cell = range / reach as f64 * (1.0 + 1e-6);
        let max_cells = (2 * n_alive + 16) as f64;
        if (w / cell + 1.0) * (h / cell + 1.0) > max_cells {
            cell = cell.max(((w * h) / max_cells).sqrt()).max(w.max(h) / max_cells);
        }
        if space.is_torus() {
            // Whole cells tile the domain; each at least `cell` wide.
            let nx = ((w / cell).floor() as usize).max(1);
            let ny = ((h / cell).floor() as usize).max(1);
            return GridShape {
                x0: extent[0],
                y0: extent[2],
                cw: w / nx as f64,
                ch: h / ny as f64,
                nx,
                ny,
                reach,
                wrap: true,
            };
        }
        let nx = ((w / cell).floor() as usize + 1).max(1);
        let ny = ((h / cell).floor() as usize + 1).max(1);
        GridShape { x0: extent[0], y0: extent[2], cw: cell, ch: cell, nx, ny, reach, wrap: false }
    }

    fn cell_xy(&self, p: [f64; 2]) -> (usize, usize) {
        // Truncation is the floor here: the offsets are clamped to `>= 0` first (and a
        // NaN becomes 0 either way).
        let cx = (((p[0] - self.x0) / self.cw).max(0.0) as usize).min(self.nx - 1);
        let cy = (((p[1] - self.y0) / self.ch).max(0.0) as usize).min(self.ny - 1);
        (cx, cy)
    }

    fn cell_index(&self, p: [f64; 2]) -> usize {
        let (cx, cy) = self.cell_xy(p);
        cy * self.nx + cx
    }

    /// Whether the cells within `reach` of cell `(cx, cy)` on a torus hold no
    /// candidate whose difference from one of the cell's robots wraps: the cells do not
    /// cross a seam, and the domain is at least `2 reach + 3` cells across, so each
    /// difference is within `(reach + 1)` cells, half a cell short of the half width,
    /// where `minimum_image` returns its argument (the half cell is some 10^15 times
    /// the rounding of a cell index). Not on the plane, where nothing wraps anyway.
    fn unwrapped_around(&self, cx: usize, cy: usize) -> bool {
        let r = self.reach;
        let inside = |c: usize, n: usize| n >= 2 * r + 3 && c >= r && c + r < n;
        self.wrap && inside(cx, self.nx) && inside(cy, self.ny)
    }

    /// The rows of cells to scan around row `cy`, each once.
    fn rows(&self, cy: usize) -> impl Iterator<Item = usize> {
        let (n, r) = (self.ny, self.reach);
        let (first, count) = if !self.wrap {
            let lo = cy.saturating_sub(r);
            (lo, (cy + r).min(n - 1) - lo + 1)
        } else if n <= 2 * r {
            (0, n)
        } else {
            (cy + n - r, 2 * r + 1)
        };
        // `first + k` is below `2 n` (`count <= n`): one subtraction, not a division.
        let first = first % n;
        (0..count).map(move |k| if first + k >= n { first + k - n } else { first + k })
    }

    /// The runs of columns to scan around column `cx`, as inclusive `(first, last)`:
    /// one run, or two where it wraps around a torus's edge.
    fn columns(&self, cx: usize) -> impl Iterator<Item = (usize, usize)> {
        let (n, r) = (self.nx, self.reach);
        let runs: [Option<(usize, usize)>; 2] = if !self.wrap {
            [Some((cx.saturating_sub(r), (cx + r).min(n - 1))), None]
        } else if n <= 2 * r {
            [Some((0, n - 1)), None]
        } else if cx < r {
            [Some((0, cx + r)), Some((n + cx - r, n - 1))]
        } else if cx + r >= n {
            [Some((0, cx + r - n)), Some((cx - r, n - 1))]
        } else {
            [Some((cx - r, cx + r)), None]
        };
        runs.into_iter().flatten()
    }
}

/// A chunk's lists, robot by robot: `candidates(i, lists, len)` appends robot `i`'s.
/// With `offsets`, each entry's offset too, while the chunk's lists hold at most that
/// many entries.
fn fill_chunk(
    chunk: &mut NeighborChunk,
    inputs: &Inputs<'_>,
    offsets: Option<usize>,
    mut candidates: impl FnMut(usize, &mut Lists, &mut usize),
) {
    let n = chunk.offsets.len() - 1;
    let (dx, dy) = chunk.take_offsets();
    let mut lists = Lists { slots: std::mem::take(&mut chunk.items), offsets: offsets.map(|_| (dx, dy)) };
    let most = offsets.unwrap_or(0);
    let (mut len, mut taken) = (0, 0);
    for local in 0..n {
        chunk.offsets[local] = len as u32;
        let i = chunk.start + local;
        if inputs.alive[i] {
            candidates(i, &mut lists, &mut len);
        }
        if len > most && lists.offsets.is_some() {
            lists.offsets = None;
        }
        if len - taken >= TAKE_ENTRIES {
            inputs.take(len - taken);
            taken = len;
        }
    }
    inputs.take(len - taken);
    chunk.offsets[n] = len as u32;
    lists.slots.truncate(len);
    chunk.items = lists.slots;
    let found = lists.offsets.is_some();
    let (dx, dy) = lists.offsets.unwrap_or_default();
    chunk.put_offsets(dx, dy, found);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Uniform draws in `[0, 1)` from a linear congruential generator seeded with `seed`
    /// (the tests' clumped swarms).
    pub(super) fn uniforms(mut state: u64) -> impl FnMut() -> f64 {
        move || {
            state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// Each robot's neighbours as robot numbers, in the search's order: the positions
    /// are put in the order the search asks for (as the stepper does), then searched.
    fn lists(mode: NeighborSearch, positions: &[[f64; 2]], comm: f64, space: Space) -> Vec<Vec<u32>> {
        let n = positions.len();
        let alive = vec![true; n];
        let mut searcher = Searcher::new(mode, Ranges { comm }, space, 0.0);
        let mut slots: Vec<[f64; 2]> = positions.to_vec();
        let mut robots: Vec<u32> = (0..n as u32).collect();
        if let Some(order) = searcher.rebuild(&slots, &alive, Exec::Serial) {
            slots = order.iter().map(|&o| positions[o as usize]).collect();
            robots = order.to_vec();
        }
        let mut neighbors = Neighbors::new(n);
        searcher.fill(&slots, &alive, &mut neighbors, Exec::Serial).expect("within the bound");
        let mut by_robot = vec![Vec::new(); n];
        for (slot, &r) in robots.iter().enumerate() {
            by_robot[r as usize] = neighbors.of(slot).iter().map(|&j| robots[j as usize]).collect();
        }
        by_robot
    }

    #[test]
    fn the_vector_scan_lists_what_the_portable_scan_lists() {
        // Candidates on and either side of the range and of each half-width (where the
        // minimum image switches), the robot itself, and every length from 0 to 4 x 4 + 3
        // (whole groups of four and each remainder).
        let pi = [3.0, -2.0];
        let r2 = 2.0f64;
        let below = r2 * r2;
        let (width, height) = (10.0, 8.0);
        let mut xs = vec![];
        let mut ys = vec![];
        for (dx, dy) in [(2.0, 0.0), (0.0, -2.0), (1.999_999_999, 0.0), (2.000_000_001, 0.0), (1.2, 1.6)] {
            for (sx, sy) in [(1.0, 1.0), (-1.0, 1.0), (1.0, -1.0)] {
                xs.push(pi[0] + sx * dx);
                ys.push(pi[1] + sy * dy);
            }
        }
        for d in [5.0, -5.0, 5.0 - 1e-12, -5.0 - 1e-12, 8.5, -8.5, 9.0, -9.9] {
            xs.push(pi[0] + d);
            ys.push(pi[1] + 0.5 * d);
        }
        xs.extend([pi[0], f64::NAN, pi[0] + 0.5]);
        ys.extend([pi[1], 0.0, f64::INFINITY]);
        let slots: Vec<u32> = (0..xs.len() as u32).map(|k| (k * 7) % 31).collect();
        let me = slots[xs.len() - 3];
        #[cfg(target_arch = "x86_64")]
        eprintln!("the scan's AVX2 path: {}", std::arch::is_x86_feature_detected!("avx2"));
        for space in [Space::Plane, Space::Torus { x0: -5.0, y0: -4.0, width, height }] {
            let probe = Probe { space, pi, me, below };
            for start in 0..4 {
                for len in 0..=xs.len() - start {
                    let r = start..start + len;
                    let c = Candidate { slots: &slots[r.clone()], xs: &xs[r.clone()], ys: &ys[r], count: len };
                    let mut a = vec![u32::MAX; len];
                    let na = compact_portable(probe, c, &mut a, None);
                    let (b, _, _) = sealed(probe, c, false);
                    assert_eq!(a[..na], b[..], "{space:?} from {start}, {len} candidates");
                    // With the offsets: the same lists, and each kept entry's offset
                    // is `Space::offset`'s bit for bit on either path.
                    let (mut a2, mut ax, mut ay) = (vec![u32::MAX; len], vec![0.0; len], vec![0.0; len]);
                    assert_eq!(compact_portable(probe, c, &mut a2, Some((&mut ax, &mut ay))), na);
                    let (b2, bx, by) = sealed(probe, c, true);
                    assert_eq!((&a2[..na], &b2), (&a[..na], &b));
                    for (e, &j) in b.iter().enumerate() {
                        let k = (start..start + len).find(|&k| slots[k] == j).expect("a candidate");
                        let o = space.offset(pi, [xs[k], ys[k]]);
                        let bits = |v: [f64; 2]| v.map(f64::to_bits);
                        assert_eq!(bits([ax[e], ay[e]]), bits(o), "{space:?}: portable offset of slot {j}");
                        assert_eq!(bits([bx[e], by[e]]), bits(o), "{space:?}: vector offset of slot {j}");
                    }
                }
            }
            // Some candidates are in and some out, on either path.
            let (out, _, _) = sealed(probe, Candidate { slots: &slots, xs: &xs, ys: &ys, count: xs.len() }, false);
            assert!(out.len() >= 3 && out.len() < xs.len() - 4, "{} of {}", out.len(), xs.len());
            assert!(!out.contains(&me));
        }
    }

    /// [`compact_in`] on `c`'s columns sealed as a buffer is (here with entries in range
    /// and not the robot: listed only if the mask failed), with or without offsets: the
    /// list, and the offsets kept.
    fn sealed(probe: Probe, c: Candidate<'_>, offsets: bool) -> (Vec<u32>, Vec<f64>, Vec<f64>) {
        let count = c.count;
        let (mut slots, mut xs, mut ys) = (c.slots[..count].to_vec(), c.xs[..count].to_vec(), c.ys[..count].to_vec());
        slots.extend([1000; PAD_CANDIDATES]);
        xs.extend([probe.pi[0]; PAD_CANDIDATES]);
        ys.extend([probe.pi[1]; PAD_CANDIDATES]);
        let room = count + PAD_CANDIDATES;
        let (mut out, mut ox, mut oy) = (vec![u32::MAX; room], vec![0.0; room], vec![0.0; room]);
        let padded = Candidate { slots: &slots, xs: &xs, ys: &ys, count };
        let n = compact_in(probe, padded, &mut out, offsets.then_some((&mut ox[..], &mut oy[..])));
        out.truncate(n);
        ox.truncate(if offsets { n } else { 0 });
        oy.truncate(if offsets { n } else { 0 });
        (out, ox, oy)
    }

    #[test]
    fn records_read_from_the_kept_offsets_are_the_records_found_again() {
        use sans_behavior::{Records, SwarmView};
        // 700 robots (three chunks) in clumps, some coincident, on a torus and a plane.
        let mut uniform = uniforms(0x9e37_79b9_7f4a_7c15u64);
        let mut positions: Vec<[f64; 2]> = (0..700)
            .map(|k| {
                let clump = [f64::from(k % 7) * 5.5, f64::from(k % 5) * 6.0];
                [clump[0] + 4.0 * uniform(), clump[1] + 4.0 * uniform()]
            })
            .collect();
        positions[11] = positions[10];
        let alive = vec![true; positions.len()];
        let torus = Space::Torus { x0: 0.0, y0: 0.0, width: 40.0, height: 30.0 };
        // A still swarm keeps candidates within a skin; one that moves 10 m a step
        // rebuilds the grid at every step and scans the cells (boids' path).
        let cases = [
            (torus, NeighborSearch::Grid, 0.0),
            (torus, NeighborSearch::Grid, 10.0),
            (Space::Plane, NeighborSearch::Grid, 10.0),
            (torus, NeighborSearch::AllPairs, 0.0),
        ];
        for (space, mode, step_m) in cases {
            let mut searcher = Searcher::new(mode, Ranges { comm: 3.0 }, space, step_m);
            let mut slots = positions.clone();
            if let Some(order) = searcher.rebuild(&slots, &alive, Exec::Serial) {
                slots = order.iter().map(|&o| positions[o as usize]).collect();
            }
            assert_eq!(searcher.skin_m > 0.0, mode == NeighborSearch::Grid && step_m == 0.0);
            let mut kept = Neighbors::new(slots.len());
            searcher.fill(&slots, &alive, &mut kept, Exec::Serial).expect("within the bound");
            // Kept on a torus only (on the plane the records subtract again).
            let found = kept.chunks.iter().map(|c| c.found_offsets().is_some()).collect::<Vec<_>>();
            assert_eq!(found, vec![space.is_torus(); 3], "{space:?}: where the offsets are kept");
            let mut forgotten = kept.clone();
            forgotten.chunks.iter_mut().for_each(NeighborChunk::forget_offsets);
            // Offsets a metre off: records that read them differ.
            let mut poisoned = kept.clone();
            for chunk in &mut poisoned.chunks {
                let (dx, dy) = chunk.take_offsets();
                chunk.put_offsets(dx.iter().map(|x| x + 1.0).collect(), dy, space.is_torus());
            }
            let readings = vec![0.0; slots.len()];
            let view = |n| SwarmView {
                space,
                avoid_range_m: 2.0,
                offsets_found: true,
                ..SwarmView::new(&slots, &readings, n)
            };
            let bits = |c: &[_]| (0..4 * c.len()).map(|m| Records::at(c, m).to_bits()).collect::<Vec<u64>>();
            // Whole blocks, blocks that start or end mid-group and one across two chunks.
            for block in [0..64, 64..128, 640..700, 13..77, 12..74, 128..131, 250..270] {
                let mut read = Records::default();
                read.fill(&view(&poisoned), block.clone(), false);
                let mut found_again = Records::default();
                found_again.fill(&view(&forgotten), block.clone(), false);
                let across = block.start / sans_behavior::CHUNK_ROBOTS != (block.end - 1) / sans_behavior::CHUNK_ROBOTS;
                assert_eq!(bits(&read.dx) != bits(&found_again.dx), space.is_torus() && !across, "{space:?} {block:?}");
                // Nor does a view that does not say the offsets are its positions' read them.
                let unsaid = SwarmView { offsets_found: false, ..view(&poisoned) };
                read.fill(&unsaid, block.clone(), false);
                assert_eq!(bits(&read.dx), bits(&found_again.dx));
                for units in [false, true] {
                    let (mut a, mut b) = (Records::default(), Records::default());
                    a.fill(&view(&kept), block.clone(), units);
                    b.fill(&view(&forgotten), block.clone(), units);
                    assert_eq!(a.index(), b.index(), "{space:?} {block:?}");
                    let columns = |r: &Records| {
                        let mut all = vec![bits(&r.dx), bits(&r.dy), bits(&r.d2)];
                        if units {
                            all.extend([bits(&r.distance), bits(&r.inverse), bits(&r.ux), bits(&r.uy)]);
                        }
                        all
                    };
                    assert_eq!(columns(&a), columns(&b), "{space:?} {block:?} units {units}");
                    assert!(a.index().len() > 2 * block.len(), "several neighbours a robot");
                }
            }
        }
    }

    #[test]
    fn the_offsets_are_kept_within_their_bound_and_the_records_agree_either_way() {
        use sans_behavior::{Records, SwarmView};
        // 800 robots within range of one another: 639,200 entries, 204,544 in each
        // full chunk, past a chunk's share of the bound (2^19 / 4 chunks).
        let positions: Vec<[f64; 2]> =
            (0..800).map(|k| [5.0 + f64::from(k % 29) * 0.01, 5.0 + f64::from(k / 29) * 0.01]).collect();
        let alive = vec![true; positions.len()];
        let space = Space::Torus { x0: 0.0, y0: 0.0, width: 40.0, height: 30.0 };
        let mut searcher = Searcher::new(NeighborSearch::Grid, Ranges { comm: 3.0 }, space, 0.0);
        let mut slots = positions.clone();
        if let Some(order) = searcher.rebuild(&slots, &alive, Exec::Serial) {
            slots = order.iter().map(|&o| positions[o as usize]).collect();
        }
        let readings = vec![0.0; slots.len()];
        let mut neighbors = Neighbors::new(slots.len());
        // The first fill: the last chunk (32 robots) within its share, the others not;
        // the second: the first's lists passed the whole bound, so none is kept.
        for expected in [vec![false, false, false, true], vec![false; 4]] {
            searcher.fill(&slots, &alive, &mut neighbors, Exec::Serial).expect("within the bound");
            assert_eq!(neighbors.total(), 800 * 799);
            let found = neighbors.chunks.iter().map(|c| c.found_offsets().is_some()).collect::<Vec<_>>();
            assert_eq!(found, expected);
            let mut forgotten = neighbors.clone();
            forgotten.chunks.iter_mut().for_each(NeighborChunk::forget_offsets);
            let view = |n| SwarmView {
                space,
                avoid_range_m: 2.0,
                offsets_found: true,
                ..SwarmView::new(&slots, &readings, n)
            };
            for block in [0..64, 768..800] {
                let (mut a, mut b) = (Records::default(), Records::default());
                a.fill(&view(&neighbors), block.clone(), true);
                b.fill(&view(&forgotten), block, true);
                let bits = |c: &[_]| (0..4 * c.len()).map(|m| Records::at(c, m).to_bits()).collect::<Vec<u64>>();
                assert_eq!((a.index(), bits(&a.dx), bits(&a.ux)), (b.index(), bits(&b.dx), bits(&b.ux)));
            }
        }
    }

    #[test]
    fn a_fill_past_the_entry_budget_fails_and_one_within_it_does_not() {
        // 40 robots within range of each other: 40 * 39 = 1560 entries; 100: 9,900, in
        // takes from the budget of 4,096 and more.
        for robots in [40u32, 100] {
            let all = robots as usize * (robots as usize - 1);
            let positions: Vec<[f64; 2]> = (0..robots).map(|i| [f64::from(i) * 0.05, 0.0]).collect();
            let cases =
                [(all, true, 0.0), (all, true, 0.5), (all - 1, false, 0.0), (1000, false, 0.0), (0, false, 0.5)];
            fill_within(&positions, &cases, robots as usize - 1);
        }
    }

    /// Fills the lists of `positions` (every robot within range of every other) with each
    /// budget of `cases`, on either search and thread count: `fits`, each robot lists
    /// `each`; else the fill fails with the budget.
    fn fill_within(positions: &[[f64; 2]], cases: &[(usize, bool, f64)], each: usize) {
        let alive = vec![true; positions.len()];
        for mode in [NeighborSearch::AllPairs, NeighborSearch::Grid] {
            for exec in [Exec::Serial, Exec::Parallel] {
                for &(budget, fits, step_m) in cases {
                    let mut searcher = Searcher::new(mode, Ranges { comm: 10.0 }, Space::Plane, step_m);
                    searcher.max_entries = budget;
                    let mut slots = positions.to_vec();
                    if let Some(order) = searcher.rebuild(&slots, &alive, exec) {
                        slots = order.iter().map(|&o| positions[o as usize]).collect();
                    }
                    let mut neighbors = Neighbors::new(slots.len());
                    let got = searcher.fill(&slots, &alive, &mut neighbors, exec);
                    assert_eq!(got.is_ok(), fits, "{mode:?} {exec:?} budget {budget} step {step_m}");
                    if fits {
                        assert!((0..slots.len()).all(|i| neighbors.of(i).len() == each));
                    } else {
                        assert_eq!(got, Err(budget));
                    }
                }
            }
        }
    }

    fn sorted(mut lists: Vec<Vec<u32>>) -> Vec<Vec<u32>> {
        for l in &mut lists {
            l.sort_unstable();
        }
        lists
    }

    #[test]
    fn the_grid_finds_the_sets_all_pairs_finds() {
        let mut s = crate::rng::UnitStream::new(3, 9, 0);
        let positions: Vec<[f64; 2]> = (0..700).map(|_| [100.0 * s.next_unit(), 60.0 * s.next_unit()]).collect();
        let torus = Space::Torus { x0: 0.0, y0: 0.0, width: 100.0, height: 60.0 };
        for space in [Space::Plane, torus] {
            for range in [0.5, 3.0, 7.5, 29.0, 200.0] {
                let all = lists(NeighborSearch::AllPairs, &positions, range, space);
                assert!(all.iter().all(|l| l.is_sorted()), "all pairs lists ascending");
                assert_eq!(
                    sorted(lists(NeighborSearch::Grid, &positions, range, space)),
                    all,
                    "{space:?} range {range}"
                );
                // Against the definition, pair by pair.
                for (i, l) in all.iter().enumerate() {
                    let want: Vec<u32> = (0..700u32)
                        .filter(|&j| {
                            let o = space.offset(positions[i], positions[j as usize]);
                            j as usize != i && (o[0] * o[0] + o[1] * o[1]).sqrt() < range
                        })
                        .collect();
                    assert_eq!(l, &want, "{space:?} range {range} robot {i}");
                }
            }
        }
    }

    #[test]
    fn the_grid_misses_no_neighbour_at_the_edge_of_the_range() {
        // Robots around a centre one, one ulp inside and outside R_s in 720 directions,
        // the centre moved across a cell: every inside one is found.
        let r = 5.0_f64;
        for shift in 0..12 {
            let centre = [37.0 + 0.21 * f64::from(shift), -12.0 + 0.17 * f64::from(shift)];
            let mut positions = vec![centre];
            for k in 0..720 {
                let (s, c) = (f64::from(k) * std::f64::consts::TAU / 720.0).sin_cos();
                for d in [r.next_down(), r.next_up(), r * (1.0 - 1e-15)] {
                    positions.push([centre[0] + d * c, centre[1] + d * s]);
                }
            }
            let grid = sorted(lists(NeighborSearch::Grid, &positions, r, Space::Plane));
            let all = lists(NeighborSearch::AllPairs, &positions, r, Space::Plane);
            assert_eq!(grid, all, "shift {shift}");
            assert!(all[0].len() > 700, "{}", all[0].len());
        }
    }

    #[test]
    fn a_grid_list_is_in_cell_order() {
        // Robot 0 in the middle, 1 in its cell, 2 in the row of cells below: the grid
        // lists 2 first (ascending order would list 1 first).
        let mut positions = vec![[10.0, 10.0], [11.0, 10.5], [10.5, 7.0]];
        positions.extend((0..80).map(|k| [f64::from(k % 9) * 2.5, f64::from(k / 9) * 2.5]));
        let l = &lists(NeighborSearch::Grid, &positions, 5.0, Space::Plane)[0];
        let (p1, p2) = (l.iter().position(|&j| j == 1), l.iter().position(|&j| j == 2));
        assert!(p2.unwrap() < p1.unwrap(), "{l:?}");
    }

    #[test]
    fn away_from_the_seams_every_difference_is_its_own_minimum_image() {
        // Tori from 3 to 40 cells across, reach 1 and 2; robots at every cell's edges
        // (one ulp either side), corners and middle, and at the domain's ends. Where
        // `unwrapped_around` says so, every candidate's difference from every robot of
        // the cell is `minimum_image`'s own argument, and it says so for some cells.
        let (mut unwrapped, mut wrapped) = (0, 0);
        for (width, height, range, per_cell) in
            [(35.0, 45.0, 10.0, 1.0), (50.0, 35.0, 5.0, 9.0), (120.0, 100.0, 10.0, 9.0), (41.3, 97.1, 7.7, 1.0)]
        {
            let (x0, y0) = (-0.37 * width, 5.5);
            let space = Space::Torus { x0, y0, width, height };
            let n_alive = (per_cell * width * height / (range * range)) as usize;
            let g = GridShape::new([x0, x0 + width, y0, y0 + height], n_alive, range, space);
            let edges = |lo: f64, w: f64, n: usize, c: f64| {
                let mut v = vec![lo, lo + w - (lo + w) * f64::EPSILON];
                for k in 0..=n {
                    let e = lo + k as f64 * c;
                    v.extend([e, e.next_up(), e.next_down(), e + 0.5 * c]);
                }
                v.retain(|&x| x >= lo && x < lo + w);
                // The domain's far end, which a wrap can round to (its cell clamped).
                v.push(lo + w);
                v
            };
            let (xs, ys) = (edges(x0, width, g.nx, g.cw), edges(y0, height, g.ny, g.ch));
            let points: Vec<[f64; 2]> = xs.iter().flat_map(|&x| ys.iter().map(move |&y| [x, y])).collect();
            for &p in &points {
                let (cx, cy) = g.cell_xy(p);
                if !g.unwrapped_around(cx, cy) {
                    wrapped += 1;
                    continue;
                }
                unwrapped += 1;
                let rows: Vec<usize> = g.rows(cy).collect();
                let columns: Vec<(usize, usize)> = g.columns(cx).collect();
                for &q in &points {
                    let (qx, qy) = g.cell_xy(q);
                    if rows.contains(&qy) && columns.iter().any(|&(a, b)| (a..=b).contains(&qx)) {
                        let d = [q[0] - p[0], q[1] - p[1]];
                        let image = [minimum_image(d[0], width), minimum_image(d[1], height)];
                        assert_eq!(image.map(f64::to_bits), d.map(f64::to_bits), "{p:?} to {q:?}, {:?}", (g.nx, g.ny));
                    }
                }
            }
        }
        assert!(unwrapped > 100 && wrapped > 100, "{unwrapped} unwrapped, {wrapped} wrapped");
    }

    #[test]
    fn the_cells_gathered_from_columns_or_from_the_positions_list_the_same() {
        // 3,000 robots in clumps on a torus and a plane, without a skin: the candidates
        // copied from the positions' columns, or split from the positions (past
        // `COLUMNS_MAX_ROBOTS`), give the same lists and kept offsets, bit for bit.
        let mut uniform = uniforms(0x2545_f491_4f6c_dd1du64);
        let positions: Vec<[f64; 2]> = (0..3000)
            .map(|k| [f64::from(k % 7) * 5.0 + 4.0 * uniform(), f64::from(k % 5) * 6.0 + 5.0 * uniform()])
            .collect();
        for space in [Space::Plane, Space::Torus { x0: 0.0, y0: 0.0, width: 40.0, height: 30.0 }] {
            let found = |columns_max: usize| {
                let alive = vec![true; positions.len()];
                let mut searcher = Searcher::new(NeighborSearch::Grid, Ranges { comm: 3.0 }, space, 0.0);
                searcher.columns_max = columns_max;
                let order = searcher.rebuild(&positions, &alive, Exec::Serial).expect("a grid").to_vec();
                let slots: Vec<[f64; 2]> = order.iter().map(|&o| positions[o as usize]).collect();
                let mut neighbors = Neighbors::new(slots.len());
                searcher.fill(&slots, &alive, &mut neighbors, Exec::Serial).expect("within the bound");
                let lists: Vec<Vec<u32>> = (0..slots.len()).map(|i| neighbors.of(i).to_vec()).collect();
                let offsets: Vec<Option<Vec<u64>>> = neighbors
                    .chunks
                    .iter()
                    .map(|c| c.found_offsets().map(|(dx, dy)| dx.iter().chain(dy).map(|v| v.to_bits()).collect()))
                    .collect();
                (lists, offsets)
            };
            let (with, without) = (found(COLUMNS_MAX_ROBOTS), found(0));
            assert_eq!(with, without, "{space:?}");
            assert!(with.0.iter().map(Vec::len).sum::<usize>() > 30_000, "{space:?}: dense enough");
        }
    }

    #[test]
    fn a_small_torus_lists_each_neighbour_once() {
        // A torus narrower than the cells scanned around a robot: every column and row
        // is scanned once, not twice.
        let positions: Vec<[f64; 2]> =
            (0..90).map(|k| [f64::from(k % 10) * 0.9 + 0.05, f64::from(k / 10) * 1.1]).collect();
        let torus = Space::Torus { x0: 0.0, y0: 0.0, width: 9.0, height: 9.9 };
        let grid = lists(NeighborSearch::Grid, &positions, 4.0, torus);
        for l in &grid {
            let mut d = l.clone();
            d.sort_unstable();
            d.dedup();
            assert_eq!(d.len(), l.len(), "{l:?}");
        }
        assert_eq!(sorted(grid), lists(NeighborSearch::AllPairs, &positions, 4.0, torus));
    }

    #[test]
    fn the_range_test_is_sqrt_d_below_r_exactly() {
        // Points straddling R_s by one ulp of the distance either way.
        let r = 5.0_f64;
        let below = sqrt_below(r);
        for k in 0..2000 {
            let a = 0.0007 * f64::from(k);
            let (c, s) = a.sin_cos();
            for d in [r, r.next_down(), r.next_up(), r * (1.0 - 1e-10), r * (1.0 + 1e-10)] {
                let (dx, dy) = (d * c, d * s);
                let d2 = dx * dx + dy * dy;
                assert_eq!(d2 < below, d2.sqrt() < r, "{k} {d}");
            }
        }
    }

    #[test]
    fn a_slow_swarm_keeps_candidates_within_a_skin() {
        // Robots that move 0.05 m a step with R_s = 12: a skin pays, and the lists are
        // still exactly the robots within R_s.
        let mut s = crate::rng::UnitStream::new(1, 9, 0);
        let positions: Vec<[f64; 2]> = (0..600).map(|_| [200.0 * s.next_unit(), 200.0 * s.next_unit()]).collect();
        let mut searcher = Searcher::new(NeighborSearch::Grid, Ranges { comm: 12.0 }, Space::Plane, 0.05);
        let alive = vec![true; 600];
        assert!(searcher.rebuild(&positions, &alive, Exec::Serial).is_some());
        assert!(searcher.skin_m > 0.0, "{}", searcher.skin_m);
        // Not due again until the robots may have moved half the skin.
        searcher.moved(0.05);
        assert!(searcher.rebuild(&positions, &alive, Exec::Serial).is_none());
        searcher.moved(searcher.skin_m);
        assert!(searcher.rebuild(&positions, &alive, Exec::Serial).is_some());
    }
}
