//! Out-of-range determination (thesis 3.1.1): who is in each robot's communication range.
//!
//! Two searches give the same neighbour sets: all pairs, each list in ascending index
//! order (model.md's reference order), and a uniform grid rebuilt by counting sort each
//! step (cells of at least the communication range, or half of it where the swarm is
//! dense, so the 3 by 3 or 5 by 5 cells around a robot hold all its neighbours), each
//! list in the grid's own fixed order: the cells row by row, ascending index within a
//! cell. Both orders are fixed by the positions alone, so
//! neither depends on the thread count; sums over a grid list agree with the reference
//! to rounding, as model.md allows.
//!
//! While it tests distances the search also finds, for the metrics, the least distance
//! between neighbours and the pairs closer than the robots' diameter.

use rayon::prelude::*;
use sans_behavior::{NeighborChunk, Neighbors};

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

/// A grid's cells are at least `R_s / reach` wide, and a robot's candidates are the
/// `2 reach + 1` by `2 reach + 1` cells around its own. Where the swarm is dense (more
/// than this many robots per `R_s` by `R_s` square, on average over its bounding box)
/// the reach is 2: 5 by 5 cells cover `6.25 R_s^2` around the `pi R_s^2` that hold the
/// neighbours, where 3 by 3 cells of `R_s` cover `9 R_s^2`. Sparser swarms keep 3 by 3
/// cells: fewer cells to bin and fewer runs of memory to read, which is what costs
/// when there are few robots per cell.
const DENSE_ROBOTS_PER_CELL: f64 = 6.0;

/// Below this many robots all pairs are cheaper than building a grid.
pub const GRID_MIN_ROBOTS: usize = 64;

/// The search's reusable buffers (no allocation per step once warm).
#[derive(Debug, Default)]
pub(crate) struct Searcher {
    mode: NeighborSearch,
    /// `R_s`, metres (the grid's cell size follows it).
    comm_range_m: f64,
    /// The thresholds every fill tests against, found once.
    limits: Limits,
    cell_of: Vec<u32>,
    cell_start: Vec<u32>,
    /// The alive robots in cell order, each with its position: scanning a row of cells
    /// reads one run of memory.
    sorted: Vec<Binned>,
    grid: GridShape,
}

/// A robot in the grid's cell order.
#[derive(Debug, Default, Clone, Copy)]
struct Binned {
    position: [f64; 2],
    index: u32,
}

#[derive(Debug, Default, Clone, Copy)]
struct GridShape {
    x0: f64,
    y0: f64,
    cell: f64,
    nx: usize,
    ny: usize,
    /// Cells scanned on each side of a robot's own.
    reach: usize,
}

/// A search's squared-distance thresholds, from its [`Ranges`].
#[derive(Debug, Default, Clone, Copy)]
struct Limits {
    /// `d^2 < in_range_below` exactly when `sqrt(d^2) < R_s`.
    in_range_below: f64,
    /// `d^2 < close_below` exactly when the pair is close (see [`Ranges`]).
    close_below: f64,
    /// `1e-9 * R_a`, the least distance a pair can have.
    coincident: f64,
}

impl Limits {
    fn new(ranges: Ranges) -> Self {
        // A pair is close when `max(d, 1e-9 R_a) < 2 r` (`Neighbor::between`'s distance).
        let close_below = if ranges.coincident < ranges.close { sqrt_below(ranges.close) } else { f64::NEG_INFINITY };
        Limits { in_range_below: sqrt_below(ranges.comm), close_below, coincident: ranges.coincident }
    }
}

/// Everything a chunk fill reads.
struct Inputs<'a> {
    positions: &'a [[f64; 2]],
    alive: &'a [bool],
    limits: Limits,
}

impl Inputs<'_> {
    /// Whether a squared distance is inside `R_s`, exactly as `sqrt(d^2) < R_s` decides
    /// it (`NaN` is out), with one comparison.
    #[inline]
    fn within(&self, d2: f64) -> bool {
        d2 < self.limits.in_range_below
    }

    /// Robot `i`'s `count` candidates `(j, p_j)`: the neighbours written to `out` from
    /// `*len` on (advancing it; `out` grows as needed, and is longer than `*len`), and
    /// the pairs `i < j` among them folded into `scan`.
    #[inline]
    #[allow(clippy::needless_bitwise_bool, reason = "`&` keeps the unpredictable range test free of branches")]
    fn scan<'c>(
        &self,
        i: usize,
        candidates: impl Iterator<Item = (u32, &'c [f64; 2])>,
        count: usize,
        out: &mut Vec<u32>,
        len: &mut usize,
        scan: &mut PairScan,
    ) {
        let pi = self.positions[i];
        // Every candidate is written and the length advanced only for those in range:
        // no branch on the (unpredictable) range test. The buffer is kept long enough
        // rather than resized per robot (which would clear it each time).
        let need = *len + count;
        if out.len() < need {
            // Grown by an eighth, not doubled: the lists are most of a large swarm's
            // memory, and their total changes little from step to step.
            if out.capacity() < need {
                out.reserve_exact(need + need / 8 - out.len());
            }
            out.resize(need, 0);
        }
        let mut len_now = *len;
        let mut least_d2 = scan.least_d2;
        for (j, &pj) in candidates {
            let d2 = squared_distance(pi, pj);
            let inside = self.within(d2);
            out[len_now] = j;
            len_now += usize::from(inside & (j as usize != i));
            // Each pair once, from its lower index: `NaN` for any other candidate, which
            // no comparison below lets through (bit arithmetic, not a branch: the range
            // test is unpredictable).
            let upper = u64::from(inside & (j as usize > i)).wrapping_neg();
            let d2 = f64::from_bits(d2.to_bits() | (!upper & f64::NAN.to_bits()));
            if d2 < least_d2 {
                least_d2 = d2;
            }
            if d2 < self.limits.close_below {
                scan.close.push(pair_key(i, j as usize));
            }
        }
        *len = len_now;
        scan.least_d2 = least_d2;
    }
}

/// The least `x` with `sqrt(x) >= r`: for every `x`, `sqrt(x) < r` exactly when
/// `x < sqrt_below(r)` (the square root is correctly rounded, so monotone), which
/// decides a range test on squared distances without a square root.
fn sqrt_below(r: f64) -> f64 {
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

#[inline]
fn squared_distance(pi: [f64; 2], pj: [f64; 2]) -> f64 {
    let dx = pj[0] - pi[0];
    let dy = pj[1] - pi[1];
    dx * dx + dy * dy
}

/// The key of the pair `i < j`: `i << 32 | j` (ascending keys sort by `i`, then `j`).
#[must_use]
pub fn pair_key(i: usize, j: usize) -> u64 {
    ((i as u64) << 32) | j as u64
}

/// The distances a search needs: `R_s`, the distance under which a pair counts as
/// close (`2 r`: the robots touch), and `1e-9 * R_a` (coincident robots count as this
/// far apart, so a pair is close when `max(d, 1e-9 R_a) < 2 r`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Ranges {
    /// `R_s`, metres.
    pub comm: f64,
    /// `2 r`, metres.
    pub close: f64,
    /// `1e-9 * R_a`, metres.
    pub coincident: f64,
}

/// One chunk's pairs `i < j` of neighbours: the least squared distance, and the close
/// pairs' keys.
#[derive(Debug, Clone)]
pub(crate) struct PairScan {
    least_d2: f64,
    close: Vec<u64>,
}

impl Default for PairScan {
    fn default() -> Self {
        Self { least_d2: f64::INFINITY, close: Vec::new() }
    }
}

/// What the neighbour search found about pairs of neighbours, the whole swarm's: the
/// metrics read it (least pairwise distance, collisions) without a second pass.
#[derive(Debug, Clone, Default)]
pub(crate) struct Pairs {
    chunks: Vec<PairScan>,
    /// The least `d_ij` over neighbour pairs (`Neighbor::between`'s distance), `None`
    /// when no robot has a neighbour.
    pub least_m: Option<f64>,
}

impl Pairs {
    /// The neighbour pairs closer than the close distance.
    pub fn close(&self) -> PairKeys<'_> {
        PairKeys(&self.chunks)
    }
}

/// Pair keys ([`pair_key`]), ascending, as the search's chunks hold them (not copied
/// into one list: at a million robots they are megabytes).
#[derive(Debug, Clone, Copy, Default)]
pub struct PairKeys<'a>(&'a [PairScan]);

impl<'a> PairKeys<'a> {
    /// The keys, ascending.
    pub fn iter(&self) -> impl Iterator<Item = u64> + 'a {
        self.0.iter().flat_map(|c| c.close.iter().copied())
    }

    /// Whether there are none.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.0.iter().all(|c| c.close.is_empty())
    }
}

impl Searcher {
    pub(crate) fn new(mode: NeighborSearch, ranges: Ranges) -> Self {
        Self { mode, comm_range_m: ranges.comm, limits: Limits::new(ranges), ..Self::default() }
    }

    fn uses_grid(&self, count: usize) -> bool {
        match self.mode {
            NeighborSearch::Auto => count > GRID_MIN_ROBOTS,
            NeighborSearch::AllPairs => false,
            NeighborSearch::Grid => true,
        }
    }

    /// Fills every robot's neighbour list for the current positions, and `pairs`.
    pub(crate) fn fill(
        &mut self,
        positions: &[[f64; 2]],
        alive: &[bool],
        neighbors: &mut Neighbors,
        pairs: &mut Pairs,
        parallel: bool,
    ) {
        let inputs = Inputs { positions, alive, limits: self.limits };
        let grid = self.uses_grid(positions.len());
        if grid {
            self.build_grid(positions, alive, parallel);
        }
        let this = &*self;
        let fill = |(chunk, scan): (&mut NeighborChunk, &mut PairScan)| {
            fill_chunk(chunk, scan, &inputs, |i, out, len, scan| {
                if grid {
                    this.grid_candidates(i, &inputs, out, len, scan);
                } else {
                    let candidates = (0..positions.len()).filter(|&j| alive[j]).map(|j| (j as u32, &positions[j]));
                    inputs.scan(i, candidates, positions.len(), out, len, scan);
                }
            });
        };
        pairs.chunks.resize_with(neighbors.chunks.len(), PairScan::default);
        if parallel {
            neighbors.chunks.par_iter_mut().zip(pairs.chunks.par_iter_mut()).for_each(fill);
        } else {
            neighbors.chunks.iter_mut().zip(pairs.chunks.iter_mut()).for_each(fill);
        }
        // `sqrt` and the coincident robots' floor are monotone: the least distance is
        // the least squared distance's.
        let least_d2 = pairs.chunks.iter().map(|c| c.least_d2).fold(f64::INFINITY, f64::min);
        pairs.least_m = (least_d2 < f64::INFINITY).then(|| least_d2.sqrt().max(self.limits.coincident));
        debug_assert!(pairs.close().iter().is_sorted());
    }

    /// Bins the alive robots by counting sort; within a cell, robots stay ascending.
    fn build_grid(&mut self, positions: &[[f64; 2]], alive: &[bool], parallel: bool) {
        let comm_range_m = self.comm_range_m;
        let (mut xmin, mut xmax, mut ymin, mut ymax) =
            (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        let mut n_alive = 0usize;
        for (p, a) in positions.iter().zip(alive) {
            if *a {
                xmin = xmin.min(p[0]);
                xmax = xmax.max(p[0]);
                ymin = ymin.min(p[1]);
                ymax = ymax.max(p[1]);
                n_alive += 1;
            }
        }
        if n_alive == 0 {
            (xmin, xmax, ymin, ymax) = (0.0, 0.0, 0.0, 0.0);
        }
        // Cells a little wider than R_s / reach, and no more cells than about 2 per robot.
        // The 1e-6 is far more than the rounding of a cell index (about 1e-16 of the
        // index): two robots less than R_s apart are never more than `reach` cells apart.
        let max_cells = (2 * n_alive + 16) as f64;
        let (w, h) = ((xmax - xmin).max(0.0), (ymax - ymin).max(0.0));
        let per_cell = n_alive as f64 / ((w / comm_range_m + 1.0) * (h / comm_range_m + 1.0));
        let reach = if per_cell > DENSE_ROBOTS_PER_CELL { 2 } else { 1 };
        let mut cell = comm_range_m / reach as f64 * (1.0 + 1e-6);
        if (w / cell + 1.0) * (h / cell + 1.0) > max_cells {
            cell = cell.max(((w * h) / max_cells).sqrt()).max(w.max(h) / max_cells);
        }
        let nx = ((w / cell).floor() as usize + 1).max(1);
        let ny = ((h / cell).floor() as usize + 1).max(1);
        self.grid = GridShape { x0: xmin, y0: ymin, cell, nx, ny, reach };
        let cells = nx * ny;
        let grid = self.grid;
        let cell_of = |(p, a): (&[f64; 2], &bool)| if *a { grid.cell_index(*p) as u32 } else { u32::MAX };
        self.cell_of.clear();
        if parallel {
            positions.par_iter().zip(alive).map(cell_of).collect_into_vec(&mut self.cell_of);
        } else {
            self.cell_of.extend(positions.iter().zip(alive).map(cell_of));
        }
        self.cell_start.clear();
        self.cell_start.resize(cells + 1, 0);
        for &c in &self.cell_of {
            if c != u32::MAX {
                self.cell_start[c as usize + 1] += 1;
            }
        }
        for c in 0..cells {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.sorted.clear();
        self.sorted.resize(self.cell_start[cells] as usize, Binned::default());
        // `cell_start[c]` is used as a cursor, then restored by shifting back.
        for (i, &c) in self.cell_of.iter().enumerate() {
            if c != u32::MAX {
                let slot = &mut self.cell_start[c as usize];
                self.sorted[*slot as usize] = Binned { position: positions[i], index: i as u32 };
                *slot += 1;
            }
        }
        for c in (1..=cells).rev() {
            self.cell_start[c] = self.cell_start[c - 1];
        }
        self.cell_start[0] = 0;
    }

    fn grid_candidates(&self, i: usize, inputs: &Inputs<'_>, out: &mut Vec<u32>, len: &mut usize, scan: &mut PairScan) {
        let g = &self.grid;
        let (cx, cy) = g.cell_xy(inputs.positions[i]);
        let (x0, x1) = (cx.saturating_sub(g.reach), (cx + g.reach).min(g.nx - 1));
        for ny in cy.saturating_sub(g.reach)..=(cy + g.reach).min(g.ny - 1) {
            // A row's cells are adjacent in cell order: one run of robots.
            let from = self.cell_start[ny * g.nx + x0] as usize;
            let to = self.cell_start[ny * g.nx + x1 + 1] as usize;
            let candidates = self.sorted[from..to].iter().map(|b| (b.index, &b.position));
            inputs.scan(i, candidates, to - from, out, len, scan);
        }
    }
}

impl GridShape {
    fn cell_xy(&self, p: [f64; 2]) -> (usize, usize) {
        // Truncation is the floor here: the offsets are clamped to `>= 0` first (and a
        // NaN becomes 0 either way).
        let cx = (((p[0] - self.x0) / self.cell).max(0.0) as usize).min(self.nx - 1);
        let cy = (((p[1] - self.y0) / self.cell).max(0.0) as usize).min(self.ny - 1);
        (cx, cy)
    }

    fn cell_index(&self, p: [f64; 2]) -> usize {
        let (cx, cy) = self.cell_xy(p);
        cy * self.nx + cx
    }
}

fn fill_chunk(
    chunk: &mut NeighborChunk,
    scan: &mut PairScan,
    inputs: &Inputs<'_>,
    mut candidates: impl FnMut(usize, &mut Vec<u32>, &mut usize, &mut PairScan),
) {
    scan.least_d2 = f64::INFINITY;
    scan.close.clear();
    let n = chunk.offsets.len() - 1;
    let mut len = 0;
    for local in 0..n {
        chunk.offsets[local] = len as u32;
        let i = chunk.start + local;
        if inputs.alive[i] {
            let from = scan.close.len();
            candidates(i, &mut chunk.items, &mut len, scan);
            // Robot `i`'s close pairs (a few) sorted: the chunk's, and so the swarm's,
            // are then ascending.
            scan.close[from..].sort_unstable();
        }
    }
    chunk.offsets[n] = len as u32;
    chunk.items.truncate(len);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ranges(comm: f64) -> Ranges {
        Ranges { comm, close: 1.0, coincident: 2e-9 }
    }

    fn filled(mode: NeighborSearch, positions: &[[f64; 2]], r: Ranges) -> (Neighbors, Pairs) {
        let alive = vec![true; positions.len()];
        let (mut n, mut pairs) = (Neighbors::new(positions.len()), Pairs::default());
        Searcher::new(mode, r).fill(positions, &alive, &mut n, &mut pairs, false);
        (n, pairs)
    }

    fn search(mode: NeighborSearch, positions: &[[f64; 2]], r: Ranges) -> (Vec<Vec<u32>>, Pairs) {
        let (n, pairs) = filled(mode, positions, r);
        ((0..positions.len()).map(|i| n.of(i).to_vec()).collect(), pairs)
    }

    fn keys(pairs: &Pairs) -> Vec<u64> {
        pairs.close().iter().collect()
    }

    fn sorted(mut lists: Vec<Vec<u32>>) -> Vec<Vec<u32>> {
        for l in &mut lists {
            l.sort_unstable();
        }
        lists
    }

    #[test]
    fn grid_finds_the_sets_all_pairs_finds_and_the_same_pairs() {
        let mut s = crate::rng::UnitStream::new(3, 9, 0);
        let positions: Vec<[f64; 2]> = (0..700).map(|_| [100.0 * s.next_unit(), 60.0 * s.next_unit()]).collect();
        for range in [0.5, 3.0, 7.5, 200.0] {
            let (grid, grid_pairs) = search(NeighborSearch::Grid, &positions, ranges(range));
            let (all, all_pairs) = search(NeighborSearch::AllPairs, &positions, ranges(range));
            assert!(all.iter().all(|l| l.is_sorted()), "all pairs lists ascending");
            assert_eq!(sorted(grid), all, "range {range}");
            assert_eq!(grid_pairs.least_m, all_pairs.least_m);
            assert_eq!(keys(&grid_pairs), keys(&all_pairs));
            // Against the definitions, pair by pair.
            let mut least: Option<f64> = None;
            let mut close = Vec::new();
            for (i, l) in all.iter().enumerate() {
                for &j in l.iter().filter(|&&j| j as usize > i) {
                    let d = sans_behavior::Neighbor::between(i, positions[i], j as usize, positions[j as usize], 2e-9)
                        .distance_m;
                    least = Some(least.map_or(d, |m: f64| m.min(d)));
                    if d < 1.0 {
                        close.push(pair_key(i, j as usize));
                    }
                }
            }
            assert_eq!(all_pairs.least_m, least, "range {range}");
            assert_eq!(keys(&all_pairs), close, "range {range}");
            assert!(!close.is_empty(), "range {range}: some pairs are close");
        }
    }

    #[test]
    fn the_grid_misses_no_neighbour_at_the_edge_of_the_range() {
        // Robots around a centre one, at one ulp inside and outside R_s in 720
        // directions, the centre moved across a cell: every inside one is found.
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
            let (grid, _) = search(NeighborSearch::Grid, &positions, ranges(r));
            let (all, _) = search(NeighborSearch::AllPairs, &positions, ranges(r));
            assert_eq!(sorted(grid), all, "shift {shift}");
            assert!(all[0].len() > 700, "{}", all[0].len());
        }
    }

    #[test]
    fn a_grid_list_is_in_cell_order() {
        // Robot 0 in the middle, 1 in its cell, 2 in the row of cells below: the grid
        // lists 2 first (ascending order would list 1 first).
        let mut positions = vec![[10.0, 10.0], [11.0, 10.5], [10.5, 7.0]];
        positions.extend((0..80).map(|k| [f64::from(k % 9) * 2.5, f64::from(k / 9) * 2.5]));
        let (lists, _) = search(NeighborSearch::Grid, &positions, ranges(5.0));
        let l = &lists[0];
        let (p1, p2) = (l.iter().position(|&j| j == 1), l.iter().position(|&j| j == 2));
        assert!(p2.unwrap() < p1.unwrap(), "{l:?}");
    }

    #[test]
    fn coincident_robots_are_pushed_apart_by_index() {
        let positions = [[1.0, 1.0], [1.0, 1.0]];
        let (n, pairs) = filled(NeighborSearch::AllPairs, &positions, ranges(5.0));
        let view = sans_behavior::SwarmView {
            positions: &positions,
            headings: &[0.0; 2],
            readings: &[0.0; 2],
            neighbors: &n,
            avoid_range_m: 2.0,
            comm_range_m: 5.0,
            time_s: 0.0,
            current: None,
        };
        let (a, b) = (view.neighbors_of(0).next().unwrap(), view.neighbors_of(1).next().unwrap());
        assert_eq!((a.unit, b.unit), ([1.0, 0.0], [-1.0, 0.0]));
        assert_eq!(a.distance_m, 2e-9);
        assert_eq!(pairs.least_m, Some(2e-9));
        assert_eq!(keys(&pairs), vec![pair_key(0, 1)]);
    }

    #[test]
    fn the_range_test_is_sqrt_d_below_r_exactly() {
        // Points straddling R_s by one ulp of the distance either way.
        let r = 5.0_f64;
        for k in 0..2000 {
            let a = 0.0007 * f64::from(k);
            let (c, s) = a.sin_cos();
            for d in [r, r.next_down(), r.next_up(), r * (1.0 - 1e-10), r * (1.0 + 1e-10)] {
                let positions = [[0.3, -0.2], [0.3 + d * c, -0.2 + d * s]];
                let inputs = Inputs { positions: &positions, alive: &[true, true], limits: Limits::new(ranges(r)) };
                let d2 = squared_distance(positions[0], positions[1]);
                assert_eq!(inputs.within(d2), d2.sqrt() < r, "{k} {d}");
            }
        }
    }

    #[test]
    fn the_close_test_is_sqrt_d_below_2r_exactly() {
        let close = 1.0_f64;
        for k in 0..500 {
            let a = 0.003 * f64::from(k);
            let (c, s) = a.sin_cos();
            for d in [close, close.next_down(), close.next_up()] {
                let positions = [[0.3, -0.2], [0.3 + d * c, -0.2 + d * s]];
                let (_, pairs) = search(NeighborSearch::AllPairs, &positions, ranges(5.0));
                let d2 = squared_distance(positions[0], positions[1]);
                assert_eq!(!pairs.close().is_empty(), d2.sqrt() < close, "{k} {d}");
            }
        }
    }
}
