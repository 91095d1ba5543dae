//! The neighbour search for the real world's two asymmetric cases: a robot's own (exact)
//! position against the positions others broadcast (the message model), and every
//! robot against every robot, failed ones too (the physical contacts). Each list is in
//! ascending slot order, as the plain model's all-pairs reference is.
//!
//! The candidates are binned by counting sort into cells at least `range` wide (kept
//! from step to step: nothing is allocated once the buffers have grown), so a query's
//! candidates are the runs of the 3 x 3 cells around it; the queries run in chunks of
//! [`sans_behavior::CHUNK_ROBOTS`] through [`Exec`], each chunk writing its own lists.
//! The stepper's own search (`neighbors`) stays the one for runs without these models.

use sans_behavior::{CHUNK_ROBOTS, NeighborChunk, Neighbors, Space, minimum_image, sqrt_below};

use crate::exec::Exec;

/// Below this many candidates, every pair; above, the grid.
const GRID_MIN: usize = 64;

/// Cells per part of [`PairSearch::fold_pairs`] across threads.
const CELL_CHUNK: usize = 256;

/// At most this many cells per candidate (a sparse swarm's cells grow instead).
const CELLS_PER_CANDIDATE: usize = 4;

/// The candidates binned by cell, reused from step to step.
#[derive(Debug, Default)]
pub(crate) struct PairSearch {
    /// Where each cell's run of candidates starts in `sorted` (one more than cells).
    starts: Vec<u32>,
    /// The candidates, by cell, ascending within a cell.
    sorted: Vec<u32>,
    /// Their coordinates, in the same order (the range test reads contiguous memory).
    xs: Vec<f64>,
    ys: Vec<f64>,
    /// Each candidate's cell (`u32::MAX`: not offered).
    cell_of: Vec<u32>,
    shape: Shape,
}

/// The grid's cells: origin, size, count, and whether they wrap (a torus).
#[derive(Debug, Default, Clone, Copy)]
struct Shape {
    origin: [f64; 2],
    size: [f64; 2],
    n: [i64; 2],
    wrap: bool,
    /// Every pair is tested (few candidates, or a torus too small for 3 cells a side).
    all: bool,
}

impl Shape {
    fn of(candidates: &[[f64; 2]], offers: &[bool], range: f64, space: Space) -> Shape {
        let offered = candidates.iter().zip(offers).filter(|(_, o)| **o).map(|(p, _)| *p);
        let count = offers.iter().filter(|o| **o).count();
        match space {
            Space::Torus { x0, y0, width, height } => {
                let (mut nx, mut ny) = ((width / range).floor(), (height / range).floor());
                // A sparse swarm's cells widen (fewer across) until there are few enough.
                let most = (CELLS_PER_CANDIDATE * count.max(1)) as f64;
                while nx * ny > most && (nx >= 6.0 || ny >= 6.0) {
                    (nx, ny) = (
                        if nx >= 6.0 { (nx / 2.0).floor() } else { nx },
                        if ny >= 6.0 { (ny / 2.0).floor() } else { ny },
                    );
                }
                let all = count < GRID_MIN || nx < 3.0 || ny < 3.0 || !range.is_finite() || nx * ny > most;
                let (nx, ny) = (nx.max(1.0), ny.max(1.0));
                Shape { origin: [x0, y0], size: [width / nx, height / ny], n: [nx as i64, ny as i64], wrap: true, all }
            }
            Space::Plane => {
                let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
                for p in offered {
                    lo = [lo[0].min(p[0]), lo[1].min(p[1])];
                    hi = [hi[0].max(p[0]), hi[1].max(p[1])];
                }
                let mut size = range;
                let cells =
                    |size: f64| [((hi[0] - lo[0]) / size).floor() + 1.0, ((hi[1] - lo[1]) / size).floor() + 1.0];
                let most = (CELLS_PER_CANDIDATE * count.max(1)) as f64;
                // A sparse swarm's cells widen until there are few enough of them.
                while size.is_finite() && cells(size)[0] * cells(size)[1] > most {
                    size *= 2.0;
                }
                let all = count < GRID_MIN || !range.is_finite() || !size.is_finite() || !lo[0].is_finite();
                let n = if all { [1.0, 1.0] } else { cells(size) };
                Shape { origin: lo, size: [size, size], n: [n[0] as i64, n[1] as i64], wrap: false, all }
            }
        }
    }

    /// The cell of `p`, not wrapped nor clamped.
    fn cell(&self, p: [f64; 2]) -> [i64; 2] {
        let c = |a: usize| ((p[a] - self.origin[a]) / self.size[a]).floor() as i64;
        let c = [c(0), c(1)];
        if self.wrap { [c[0].rem_euclid(self.n[0]), c[1].rem_euclid(self.n[1])] } else { c }
    }

    /// The index of cell `c`, wrapped on a torus; `None` outside the plane's grid.
    fn index(&self, c: [i64; 2]) -> Option<usize> {
        let c = if self.wrap { [c[0].rem_euclid(self.n[0]), c[1].rem_euclid(self.n[1])] } else { c };
        ((0..self.n[0]).contains(&c[0]) && (0..self.n[1]).contains(&c[1])).then(|| (c[1] * self.n[0] + c[0]) as usize)
    }
}

impl PairSearch {
    /// For each query `i` with `asks[i]`, the candidates `j != i` with `offers[j]` whose
    /// distance to `query[i]` is below `range` (`d^2 < sqrt_below(range)`, exactly `d <
    /// range`) and that `keep` keeps, in ascending `j`, into `out` (one list per query;
    /// the others left empty). `keep(i, js)` moves the slots of `js` it keeps to the
    /// front, in order, and returns how many (a filter that sees a query's candidates
    /// together can draw for them in batches). `out` keeps its buffers.
    #[allow(clippy::too_many_arguments, reason = "the two sides of the search and their filters")]
    pub(crate) fn fill(
        &mut self,
        query: &[[f64; 2]],
        asks: &[bool],
        candidates: &[[f64; 2]],
        offers: &[bool],
        range: f64,
        space: Space,
        keep: impl Fn(usize, &mut [u32]) -> usize + Sync,
        out: &mut Neighbors,
        exec: Exec,
    ) {
        let n = query.len();
        if out.chunks.iter().map(|c| c.offsets.len() - 1).sum::<usize>() != n {
            *out = Neighbors::new(n);
        }
        self.bin(candidates, offers, range, space);
        let below = sqrt_below(range);
        let this = &*self;
        exec.for_each(&mut out.chunks[..], |_, chunk: &mut NeighborChunk| {
            // The lists of what was heard: their offsets are read from the heard positions.
            chunk.forget_offsets();
            chunk.items.clear();
            let rows = chunk.offsets.len() - 1;
            for local in 0..rows {
                let i = chunk.start + local;
                chunk.offsets[local] = chunk.items.len() as u32;
                if !asks[i] {
                    continue;
                }
                let first = chunk.items.len();
                this.candidates_of((i, query[i]), candidates, offers, below, space, 0, &mut chunk.items);
                let kept = keep(i, &mut chunk.items[first..]);
                chunk.items.truncate(first + kept);
                if !this.shape.all {
                    chunk.items[first..].sort_unstable();
                }
            }
            chunk.offsets[rows] = chunk.items.len() as u32;
        });
    }

    /// The least `d^2` of the pairs of offered `points` (against themselves) closer
    /// than `range` (as [`PairSearch::fill`] tests; infinite when there are none), and
    /// how many of them are closer than `close_below` and pass `onset(i, j)` (`i < j`),
    /// each pair met once. Across `exec`'s threads (the least and the count do not
    /// depend on how they are split). Each cell meets its own pairs and the four cells
    /// after it (right, and the row above), so a pair is found once. Nothing is listed.
    #[allow(clippy::too_many_arguments, reason = "the search's inputs and the two measures")]
    pub(crate) fn closest_pairs(
        &mut self,
        points: &[[f64; 2]],
        offers: &[bool],
        range: f64,
        space: Space,
        close_below: f64,
        onset: impl Fn(usize, usize) -> bool + Sync + Send,
        exec: Exec,
    ) -> (f64, u64) {
        self.bin(points, offers, range, space);
        let below = sqrt_below(range);
        let d2 = |p: [f64; 2], q: [f64; 2]| {
            let o = space.offset(p, q);
            o[0] * o[0] + o[1] * o[1]
        };
        let both = |a: (f64, u64), b: (f64, u64)| (a.0.min(b.0), a.1 + b.1);
        let none = || (f64::INFINITY, 0);
        // One pair: the least only moves for a pair in range (no branch), and the rare
        // close pair is tested for its onset.
        let meet = |found: &mut (f64, u64), i: usize, j: usize, now: f64| {
            found.0 = found.0.min(if now < below { now } else { f64::INFINITY });
            if now < close_below && now < below && onset(i.min(j), i.max(j)) {
                found.1 += 1;
            }
        };
        if self.shape.all {
            let chunks = points.len().div_ceil(CHUNK_ROBOTS);
            let chunk = |(): &mut (), c: usize, (): &mut ()| {
                let mut found = none();
                for i in (c * CHUNK_ROBOTS..points.len().min((c + 1) * CHUNK_ROBOTS)).filter(|&i| offers[i]) {
                    for j in (i + 1..points.len()).filter(|&j| offers[j]) {
                        meet(&mut found, i, j, d2(points[i], points[j]));
                    }
                }
                found
            };
            return exec.map_reduce(&mut vec![(); chunks][..], &mut (), || (), chunk, none, both);
        }
        let this = &*self;
        let [nx, ny] = self.shape.n;
        let cells = (nx * ny) as usize;
        let run = |c: usize| this.starts[c] as usize..this.starts[c + 1] as usize;
        let chunk = |(): &mut (), c: usize, (): &mut ()| {
            let mut found = none();
            for cell in c * CELL_CHUNK..cells.min((c + 1) * CELL_CHUNK) {
                let own = run(cell);
                if own.is_empty() {
                    continue;
                }
                let (cx, cy) = ((cell as i64) % nx, (cell as i64) / nx);
                // Away from the edges of a plane, the cell on the right follows this one
                // in the binned order, and the three above are one run: two runs, the
                // same pairs (the least and the count do not depend on their order).
                let inside = !this.shape.wrap && cx + 1 < nx && cx >= 1;
                let runs: [Option<std::ops::Range<usize>>; 4] = if inside {
                    let above = (cy + 1 < ny).then(|| {
                        let left = cell + nx as usize - 1;
                        this.starts[left] as usize..this.starts[left + 3] as usize
                    });
                    [Some(own.end..this.starts[cell + 2] as usize), above, None, None]
                } else {
                    [(1, 0), (-1, 1), (0, 1), (1, 1)].map(|(dx, dy)| this.shape.index([cx + dx, cy + dy]).map(run))
                };
                for a in own.clone() {
                    let (i, p) = (this.sorted[a] as usize, [this.xs[a], this.ys[a]]);
                    let mut pass = |r: std::ops::Range<usize>| {
                        for b in r {
                            meet(&mut found, i, this.sorted[b] as usize, d2(p, [this.xs[b], this.ys[b]]));
                        }
                    };
                    pass(a + 1..own.end);
                    for r in runs.iter().flatten() {
                        pass(r.clone());
                    }
                }
            }
            found
        };
        exec.map_reduce(&mut vec![(); cells.div_ceil(CELL_CHUNK)][..], &mut (), || (), chunk, none, both)
    }

    /// Appends to `out` the offered candidates `j != i`, `j >= lowest`, within `below`
    /// of `q` (query `i`): in ascending `j` when every pair is tested, else cell by
    /// cell.
    #[allow(clippy::too_many_arguments, reason = "one query against the binned candidates")]
    #[allow(clippy::needless_bitwise_bool, reason = "`&` keeps the unpredictable range test free of branches")]
    fn candidates_of(
        &self,
        (i, q): (usize, [f64; 2]),
        candidates: &[[f64; 2]],
        offers: &[bool],
        below: f64,
        space: Space,
        lowest: usize,
        out: &mut Vec<u32>,
    ) {
        let (me, lowest) = (i as u32, lowest as u32);
        if self.shape.all {
            out.extend(
                (lowest as usize..candidates.len())
                    .filter(|&j| j != i && offers[j])
                    .filter(|&j| {
                        let o = space.offset(q, candidates[j]);
                        o[0] * o[0] + o[1] * o[1] < below
                    })
                    .map(|j| j as u32),
            );
            return;
        }
        let [cx, cy] = self.shape.cell(q);
        // The runs of the binned order to test: on a plane a row of the 3 by 3 cells
        // around `q` is one run (its cells follow each other); on a torus cell by cell.
        let mut runs: [std::ops::Range<usize>; 9] = std::array::from_fn(|_| 0..0);
        let mut k = 0;
        let [nx, ny] = self.shape.n;
        if self.shape.wrap {
            let mut cells = [usize::MAX; 9];
            for dy in -1..=1 {
                for dx in -1..=1 {
                    // A torus two or three cells wide meets a cell twice: once only.
                    if let Some(c) = self.shape.index([cx + dx, cy + dy])
                        && !cells[..k].contains(&c)
                    {
                        cells[k] = c;
                        runs[k] = self.starts[c] as usize..self.starts[c + 1] as usize;
                        k += 1;
                    }
                }
            }
        } else {
            let (x0, x1) = ((cx - 1).max(0), (cx + 1).min(nx - 1));
            for y in (cy - 1).max(0)..=(cy + 1).min(ny - 1) {
                if x0 <= x1 {
                    let (first, last) = ((y * nx + x0) as usize, (y * nx + x1) as usize);
                    runs[k] = self.starts[first] as usize..self.starts[last + 1] as usize;
                    k += 1;
                }
            }
        }
        // Room for every candidate of the cells at once; each is written and the
        // length advanced by the test: no branch on the unpredictable range test (the
        // binned candidates are all offered).
        let at = out.len();
        let room: usize = runs[..k].iter().map(ExactSizeIterator::len).sum();
        out.resize(at + room, 0);
        let within = &mut out[at..];
        let mut n = 0;
        for run in runs[..k].iter().cloned() {
            let (slots, xs, ys) = (&self.sorted[run.clone()], &self.xs[run.clone()], &self.ys[run]);
            let mut test = |k: usize, d2: f64| {
                within[n] = slots[k];
                n += usize::from((d2 < below) & (slots[k] >= lowest) & (slots[k] != me));
            };
            match space {
                Space::Plane => {
                    for k in 0..slots.len() {
                        let (dx, dy) = (xs[k] - q[0], ys[k] - q[1]);
                        test(k, dx * dx + dy * dy);
                    }
                }
                Space::Torus { width, height, .. } => {
                    for k in 0..slots.len() {
                        let (dx, dy) = (minimum_image(xs[k] - q[0], width), minimum_image(ys[k] - q[1], height));
                        test(k, dx * dx + dy * dy);
                    }
                }
            }
        }
        out.truncate(at + n);
    }

    /// Bins the offered candidates by cell (counting sort, ascending within a cell),
    /// their coordinates beside them.
    fn bin(&mut self, candidates: &[[f64; 2]], offers: &[bool], range: f64, space: Space) {
        self.shape = Shape::of(candidates, offers, range, space);
        if self.shape.all {
            return;
        }
        let cells = (self.shape.n[0] * self.shape.n[1]) as usize;
        self.starts.clear();
        self.starts.resize(cells + 1, 0);
        self.cell_of.clear();
        for (p, &o) in candidates.iter().zip(offers) {
            let c = if o { self.shape.index(self.shape.cell(*p)).map_or(u32::MAX, |c| c as u32) } else { u32::MAX };
            self.cell_of.push(c);
            if c != u32::MAX {
                self.starts[c as usize + 1] += 1;
            }
        }
        for c in 0..cells {
            self.starts[c + 1] += self.starts[c];
        }
        let binned = self.starts[cells] as usize;
        self.sorted.resize(binned, 0);
        self.xs.resize(binned, 0.0);
        self.ys.resize(binned, 0.0);
        // `starts[c]` moves along as cell `c` fills, then is put back.
        for (j, &c) in self.cell_of.iter().enumerate().filter(|(_, c)| **c != u32::MAX) {
            let at = &mut self.starts[c as usize];
            let k = *at as usize;
            (self.sorted[k], self.xs[k], self.ys[k]) = (j as u32, candidates[j][0], candidates[j][1]);
            *at += 1;
        }
        for c in (1..=cells).rev() {
            self.starts[c] = self.starts[c - 1];
        }
        self.starts[0] = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_grid_finds_what_every_pair_finds_in_ascending_order() {
        let mut x = 0.77_f64;
        let mut next = || {
            x = (x * 9301.0 + 0.49297).fract();
            x
        };
        let mut search = PairSearch::default();
        let mut grid = Neighbors::default();
        for space in [Space::Plane, Space::Torus { x0: 0.0, y0: 0.0, width: 50.0, height: 40.0 }] {
            for n in [30, 300, 2000] {
                let query: Vec<[f64; 2]> = (0..n).map(|_| [50.0 * next(), 40.0 * next()]).collect();
                let heard: Vec<[f64; 2]> = query.iter().map(|p| [p[0] + next() - 0.5, p[1] + next() - 0.5]).collect();
                let offers: Vec<bool> = (0..n).map(|j| j % 7 != 3).collect();
                let asks: Vec<bool> = (0..n).map(|i| i % 5 != 1).collect();
                let keep = |i: usize, j: usize| !(i * 31 + j).is_multiple_of(11);
                let retain = |i: usize, js: &mut [u32]| {
                    let mut n = 0;
                    for k in 0..js.len() {
                        js[n] = js[k];
                        n += usize::from(keep(i, js[k] as usize));
                    }
                    n
                };
                for exec in [Exec::Serial, Exec::Parallel] {
                    search.fill(&query, &asks, &heard, &offers, 4.0, space, retain, &mut grid, exec);
                    let below = sqrt_below(4.0);
                    for i in 0..n {
                        let expected: Vec<u32> = (0..n)
                            .filter(|&j| {
                                let o = space.offset(query[i], heard[j]);
                                asks[i] && j != i && offers[j] && o[0] * o[0] + o[1] * o[1] < below && keep(i, j)
                            })
                            .map(|j| j as u32)
                            .collect();
                        let chunk = &grid.chunks[i / sans_behavior::CHUNK_ROBOTS];
                        let local = i - chunk.start;
                        let got = &chunk.items[chunk.offsets[local] as usize..chunk.offsets[local + 1] as usize];
                        assert_eq!(got, &expected[..], "{space:?} {n} robot {i}");
                    }
                }
                let entries: usize = grid.chunks.iter().map(|c| c.items.len()).sum();
                assert!(n < 300 || entries > 1000, "the lists are not trivially empty");
            }
        }
    }

    #[test]
    fn the_closest_pairs_are_every_pair_met_once() {
        let mut x = 0.41_f64;
        let mut next = || {
            x = (x * 9301.0 + 0.49297).fract();
            x
        };
        let mut search = PairSearch::default();
        // A torus three cells wide too (its forward cells wrap onto the first column).
        let spaces = [
            Space::Plane,
            Space::Torus { x0: 0.0, y0: 0.0, width: 50.0, height: 40.0 },
            Space::Torus { x0: -6.0, y0: 0.0, width: 12.0, height: 13.0 },
        ];
        let range = 4.0;
        for space in spaces {
            for n in [30, 300, 2000] {
                let points: Vec<[f64; 2]> = (0..n).map(|_| space.wrap([50.0 * next(), 40.0 * next()])).collect();
                let offers: Vec<bool> = (0..n).map(|j| j % 7 != 3).collect();
                let (below, close) = (sqrt_below(range), 1.0);
                // Onsets: every close pair but those of a multiple of 3.
                let onset = |i: usize, j: usize| {
                    assert!(i < j);
                    !(i + j).is_multiple_of(3)
                };
                let (mut least, mut onsets) = (f64::INFINITY, 0);
                for i in (0..n).filter(|&i| offers[i]) {
                    for j in (i + 1..n).filter(|&j| offers[j]) {
                        let o = space.offset(points[i], points[j]);
                        let d2 = o[0] * o[0] + o[1] * o[1];
                        if d2 < below {
                            least = least.min(d2);
                            onsets += u64::from(d2 < close && onset(i, j));
                        }
                    }
                }
                for exec in [Exec::Serial, Exec::Parallel] {
                    let found = search.closest_pairs(&points, &offers, range, space, close, onset, exec);
                    assert_eq!((found.0.to_bits(), found.1), (least.to_bits(), onsets), "{space:?} {n}");
                }
                assert!(n < 300 || onsets > 10, "the onsets are not trivially none: {onsets}");
            }
        }
    }

    #[test]
    fn a_sparse_swarm_widens_its_cells_and_finds_the_same_pairs() {
        // Two clusters a kilometre apart: without widening, a million cells.
        let mut positions: Vec<[f64; 2]> = (0..100).map(|i| [f64::from(i) * 0.5, 0.0]).collect();
        positions.extend((0..100).map(|i| [1000.0 + f64::from(i) * 0.5, 1000.0]));
        let all = vec![true; positions.len()];
        let mut search = PairSearch::default();
        let mut out = Neighbors::default();
        search.fill(
            &positions,
            &all,
            &positions,
            &all,
            1.0,
            Space::Plane,
            |_, js: &mut [u32]| js.len(),
            &mut out,
            Exec::Serial,
        );
        assert!(search.starts.len() <= CELLS_PER_CANDIDATE * positions.len() + 1);
        let chunk = &out.chunks[0];
        assert_eq!(&chunk.items[chunk.offsets[5] as usize..chunk.offsets[6] as usize], &[4, 6]);
        // On a wide torus with a short range too: few cells, the same pairs.
        let torus = Space::Torus { x0: 0.0, y0: 0.0, width: 2000.0, height: 2000.0 };
        let wrapped: Vec<[f64; 2]> = positions.iter().map(|p| torus.wrap([p[0] - 0.2, p[1]])).collect();
        search.fill(&wrapped, &all, &wrapped, &all, 0.6, torus, |_, js: &mut [u32]| js.len(), &mut out, Exec::Serial);
        assert!(search.starts.len() <= CELLS_PER_CANDIDATE * positions.len() + 1, "{}", search.starts.len());
        let chunk = &out.chunks[0];
        assert_eq!(&chunk.items[chunk.offsets[0] as usize..chunk.offsets[1] as usize], &[1], "across the seam");
    }
}
