//! Out-of-range determination (thesis 3.1.1): who is in each robot's communication range.
//!
//! Two searches give the same neighbour sets, each list in ascending index order: all
//! pairs, and a uniform grid rebuilt by counting sort each step (cells of at least the
//! communication range, so the 3 by 3 cells around a robot hold all its neighbours).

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

/// Below this many robots all pairs are cheaper than building a grid.
pub const GRID_MIN_ROBOTS: usize = 64;

/// The search's reusable buffers (no allocation per step once warm).
#[derive(Debug, Default)]
pub(crate) struct Searcher {
    mode: NeighborSearch,
    cell_of: Vec<u32>,
    cell_start: Vec<u32>,
    order: Vec<u32>,
    /// `positions[order[k]]`: the robots' positions in cell order, so scanning a cell
    /// reads memory in sequence.
    sorted: Vec<[f64; 2]>,
    grid: GridShape,
}

#[derive(Debug, Default, Clone, Copy)]
struct GridShape {
    x0: f64,
    y0: f64,
    cell: f64,
    nx: usize,
    ny: usize,
}

/// Everything a chunk fill reads.
struct Inputs<'a> {
    positions: &'a [[f64; 2]],
    alive: &'a [bool],
    comm_range_m: f64,
    /// Squared distances below this are surely inside `R_s`.
    surely_in: f64,
    /// Squared distances above this are surely outside `R_s`.
    surely_out: f64,
}

impl Inputs<'_> {
    fn new<'a>(positions: &'a [[f64; 2]], alive: &'a [bool], comm_range_m: f64) -> Inputs<'a> {
        let r2 = comm_range_m * comm_range_m;
        Inputs { positions, alive, comm_range_m, surely_in: r2 * (1.0 - 1e-9), surely_out: r2 * (1.0 + 1e-9) }
    }

    /// Whether `j` is in `i`'s range: `d_ij < R_s` exactly as `sqrt(dx^2 + dy^2) < R_s`
    /// decides it, taking the square root only near the boundary (`NaN` is out).
    #[inline]
    fn in_range(&self, i: usize, j: usize) -> bool {
        self.points_in_range(self.positions[i], self.positions[j])
    }

    /// [`Inputs::in_range`] for two positions.
    #[inline]
    fn points_in_range(&self, pi: [f64; 2], pj: [f64; 2]) -> bool {
        let dx = pj[0] - pi[0];
        let dy = pj[1] - pi[1];
        let d2 = dx * dx + dy * dy;
        if d2 < self.surely_in {
            true
        } else if d2 > self.surely_out {
            false
        } else {
            d2.sqrt() < self.comm_range_m
        }
    }
}

impl Searcher {
    pub(crate) fn new(mode: NeighborSearch) -> Self {
        Self { mode, ..Self::default() }
    }

    fn uses_grid(&self, count: usize) -> bool {
        match self.mode {
            NeighborSearch::Auto => count > GRID_MIN_ROBOTS,
            NeighborSearch::AllPairs => false,
            NeighborSearch::Grid => true,
        }
    }

    /// Fills every robot's neighbour list for the current positions.
    pub(crate) fn fill(
        &mut self,
        positions: &[[f64; 2]],
        alive: &[bool],
        comm_range_m: f64,
        neighbors: &mut Neighbors,
        parallel: bool,
    ) {
        let inputs = Inputs::new(positions, alive, comm_range_m);
        if self.uses_grid(positions.len()) {
            self.build_grid(positions, alive, comm_range_m, parallel);
            let this = &*self;
            let fill =
                |chunk: &mut NeighborChunk| fill_chunk(chunk, &inputs, |i, out| this.grid_candidates(i, &inputs, out));
            if parallel {
                neighbors.chunks.par_iter_mut().for_each(fill);
            } else {
                neighbors.chunks.iter_mut().for_each(fill);
            }
        } else {
            let fill = |chunk: &mut NeighborChunk| {
                fill_chunk(chunk, &inputs, |i, out| {
                    for j in 0..inputs.positions.len() {
                        if j != i && inputs.alive[j] && inputs.in_range(i, j) {
                            out.push(j as u32);
                        }
                    }
                });
            };
            if parallel {
                neighbors.chunks.par_iter_mut().for_each(fill);
            } else {
                neighbors.chunks.iter_mut().for_each(fill);
            }
        }
    }

    /// Bins the alive robots by counting sort; within a cell, robots stay ascending.
    fn build_grid(&mut self, positions: &[[f64; 2]], alive: &[bool], comm_range_m: f64, parallel: bool) {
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
        // Cells at least R_s wide, and no more cells than about 2 per robot.
        let max_cells = (2 * n_alive + 16) as f64;
        let (w, h) = ((xmax - xmin).max(0.0), (ymax - ymin).max(0.0));
        let mut cell = comm_range_m;
        if (w / cell + 1.0) * (h / cell + 1.0) > max_cells {
            cell = cell.max(((w * h) / max_cells).sqrt()).max(w.max(h) / max_cells);
        }
        let nx = ((w / cell).floor() as usize + 1).max(1);
        let ny = ((h / cell).floor() as usize + 1).max(1);
        self.grid = GridShape { x0: xmin, y0: ymin, cell, nx, ny };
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
        self.order.clear();
        self.order.resize(self.cell_start[cells] as usize, 0);
        // `cell_start[c]` is used as a cursor, then restored by shifting back.
        for (i, &c) in self.cell_of.iter().enumerate() {
            if c != u32::MAX {
                let slot = &mut self.cell_start[c as usize];
                self.order[*slot as usize] = i as u32;
                *slot += 1;
            }
        }
        for c in (1..=cells).rev() {
            self.cell_start[c] = self.cell_start[c - 1];
        }
        self.cell_start[0] = 0;
        self.sorted.clear();
        self.sorted.extend(self.order.iter().map(|&j| positions[j as usize]));
    }

    fn grid_candidates(&self, i: usize, inputs: &Inputs<'_>, out: &mut Vec<u32>) {
        let g = &self.grid;
        let pi = inputs.positions[i];
        let (cx, cy) = g.cell_xy(pi);
        let start = out.len();
        let (x0, x1) = (cx.saturating_sub(1), (cx + 1).min(g.nx - 1));
        for ny in cy.saturating_sub(1)..=(cy + 1).min(g.ny - 1) {
            // A row's three cells are adjacent in cell order: one run of robots.
            let from = self.cell_start[ny * g.nx + x0] as usize;
            let to = self.cell_start[ny * g.nx + x1 + 1] as usize;
            for (&j, &pj) in self.order[from..to].iter().zip(&self.sorted[from..to]) {
                if j as usize != i && inputs.points_in_range(pi, pj) {
                    out.push(j);
                }
            }
        }
        // The same ascending order as all pairs, so every sum is the same sum.
        out[start..].sort_unstable();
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

fn fill_chunk(chunk: &mut NeighborChunk, inputs: &Inputs<'_>, mut candidates: impl FnMut(usize, &mut Vec<u32>)) {
    chunk.items.clear();
    let n = chunk.offsets.len() - 1;
    for local in 0..n {
        chunk.offsets[local] = chunk.items.len() as u32;
        let i = chunk.start + local;
        if inputs.alive[i] {
            candidates(i, &mut chunk.items);
        }
    }
    chunk.offsets[n] = chunk.items.len() as u32;
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lists(mode: NeighborSearch, positions: &[[f64; 2]], range: f64) -> Vec<Vec<u32>> {
        let alive = vec![true; positions.len()];
        let mut n = Neighbors::new(positions.len());
        Searcher::new(mode).fill(positions, &alive, range, &mut n, false);
        (0..positions.len()).map(|i| n.of(i).to_vec()).collect()
    }

    #[test]
    fn grid_equals_all_pairs() {
        let mut s = crate::rng::UnitStream::new(3, 9, 0);
        let positions: Vec<[f64; 2]> = (0..700).map(|_| [100.0 * s.next_unit(), 60.0 * s.next_unit()]).collect();
        for range in [0.5, 3.0, 7.5, 200.0] {
            assert_eq!(
                lists(NeighborSearch::Grid, &positions, range),
                lists(NeighborSearch::AllPairs, &positions, range),
                "range {range}"
            );
        }
    }

    #[test]
    fn coincident_robots_are_pushed_apart_by_index() {
        let alive = vec![true; 2];
        let positions = [[1.0, 1.0], [1.0, 1.0]];
        let mut n = Neighbors::new(2);
        Searcher::new(NeighborSearch::AllPairs).fill(&positions, &alive, 5.0, &mut n, false);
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
                let inputs = Inputs::new(&positions, &[true, true], r);
                let dx = positions[1][0] - positions[0][0];
                let dy = positions[1][1] - positions[0][1];
                assert_eq!(inputs.in_range(0, 1), (dx * dx + dy * dy).sqrt() < r, "{k} {d}");
            }
        }
    }
}
