//! A neighbour search for the real world's two asymmetric cases: a robot's own (exact)
//! position against the positions others broadcast (the message model), and every
//! robot against every robot, failed ones too (the physical metrics). Each list is in
//! ascending slot order. The stepper's own search (`neighbors`) stays the one for
//! runs without these models.

use sans_behavior::{Space, sqrt_below};

/// Above this many candidates, a grid of cells `range` wide; below, every pair.
const GRID_MIN: usize = 64;

/// The cell of a coordinate.
fn cell(v: f64, origin: f64, size: f64) -> i64 {
    ((v - origin) / size).floor() as i64
}

/// For each query `i` with `asks[i]`, the candidates `j != i` with `offers[j]` whose
/// distance to `query[i]` is below `range` (`d^2 < sqrt_below(range)`, exactly `d <
/// range`) and that `keep(i, j)` keeps, in ascending `j`, into `lists[i]` (others left
/// empty).
#[allow(clippy::too_many_arguments, reason = "the two sides of the search and their filters")]
pub(crate) fn within(
    query: &[[f64; 2]],
    asks: &[bool],
    candidates: &[[f64; 2]],
    offers: &[bool],
    range: f64,
    space: Space,
    mut keep: impl FnMut(usize, usize) -> bool,
    lists: &mut Vec<Vec<u32>>,
) {
    let n = query.len();
    lists.resize_with(n, Vec::new);
    for l in lists.iter_mut() {
        l.clear();
    }
    let below = sqrt_below(range);
    let mut test = |i: usize, j: usize, lists: &mut Vec<Vec<u32>>| {
        if j != i && offers[j] {
            let o = space.offset(query[i], candidates[j]);
            if o[0] * o[0] + o[1] * o[1] < below && keep(i, j) {
                lists[i].push(j as u32);
            }
        }
    };
    // A torus's cells wrap; with fewer than three across, every pair is as quick.
    let (origin, size, wrap) = match space {
        Space::Plane => ([0.0, 0.0], [range, range], None),
        Space::Torus { x0, y0, width, height } => {
            let (nx, ny) = ((width / range).floor(), (height / range).floor());
            ([x0, y0], [width / nx.max(1.0), height / ny.max(1.0)], Some([nx as i64, ny as i64]))
        }
    };
    let small = candidates.len() < GRID_MIN || wrap.is_some_and(|[nx, ny]| nx < 3 || ny < 3) || !range.is_finite();
    if small {
        for i in (0..n).filter(|&i| asks[i]) {
            for j in 0..candidates.len() {
                test(i, j, lists);
            }
        }
        return;
    }
    let key = |p: [f64; 2]| {
        let c = [cell(p[0], origin[0], size[0]), cell(p[1], origin[1], size[1])];
        match wrap {
            Some([nx, ny]) => [c[0].rem_euclid(nx), c[1].rem_euclid(ny)],
            None => c,
        }
    };
    // The candidates sorted by cell, then slot: a cell is a run of them.
    let mut order: Vec<(i64, i64, u32)> = (0..candidates.len())
        .filter(|&j| offers[j])
        .map(|j| {
            let [cx, cy] = key(candidates[j]);
            (cy, cx, j as u32)
        })
        .collect();
    order.sort_unstable();
    let run = |cx: i64, cy: i64| {
        let lo = order.partition_point(|&(y, x, _)| (y, x) < (cy, cx));
        let hi = order.partition_point(|&(y, x, _)| (y, x) <= (cy, cx));
        &order[lo..hi]
    };
    let (mut seen, mut cells): (Vec<u32>, Vec<[i64; 2]>) = (Vec::new(), Vec::with_capacity(9));
    for i in (0..n).filter(|&i| asks[i]) {
        let [cx, cy] = key(query[i]);
        seen.clear();
        cells.clear();
        for dy in -1..=1 {
            for dx in -1..=1 {
                let c = match wrap {
                    Some([nx, ny]) => [(cx + dx).rem_euclid(nx), (cy + dy).rem_euclid(ny)],
                    None => [cx + dx, cy + dy],
                };
                if !cells.contains(&c) {
                    cells.push(c);
                }
            }
        }
        for &[x, y] in &cells {
            seen.extend(run(x, y).iter().map(|&(_, _, j)| j));
        }
        seen.sort_unstable();
        for &j in &seen {
            test(i, j as usize, lists);
        }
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
        for space in [Space::Plane, Space::Torus { x0: 0.0, y0: 0.0, width: 50.0, height: 40.0 }] {
            let query: Vec<[f64; 2]> = (0..300).map(|_| [50.0 * next(), 40.0 * next()]).collect();
            let heard: Vec<[f64; 2]> = query.iter().map(|p| [p[0] + next() - 0.5, p[1] + next() - 0.5]).collect();
            let offers: Vec<bool> = (0..300).map(|j| j % 7 != 3).collect();
            let asks: Vec<bool> = (0..300).map(|i| i % 5 != 1).collect();
            let keep = |i: usize, j: usize| !(i * 31 + j).is_multiple_of(11);
            let mut grid = Vec::new();
            within(&query, &asks, &heard, &offers, 4.0, space, keep, &mut grid);
            let below = sqrt_below(4.0);
            for i in 0..300 {
                let expected: Vec<u32> = (0..300)
                    .filter(|&j| {
                        let o = space.offset(query[i], heard[j]);
                        asks[i] && j != i && offers[j] && o[0] * o[0] + o[1] * o[1] < below && keep(i, j)
                    })
                    .map(|j| j as u32)
                    .collect();
                assert_eq!(grid[i], expected, "{space:?} robot {i}");
            }
            assert!(grid.iter().map(Vec::len).sum::<usize>() > 1000, "the lists are not trivially empty");
        }
    }
}
