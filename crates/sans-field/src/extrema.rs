//! Global extrema: a coarse grid, then local refinement to 1e-9 m.

use crate::field::Field;
use crate::field::FieldKind;

/// An extreme value of a field and where it lies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extremum {
    /// `F` at the point.
    pub value: f64,
    /// The point, metres.
    pub at: [f64; 2],
}

/// Nodes per side of the coarse grid: fine enough to put one node on each of the
/// thesis field's features (the narrowest, the trench, is ~30 m wide on a 600 m domain).
const COARSE: usize = 241;
/// Candidates refined after the coarse pass.
const CANDIDATES: usize = 12;
/// The refinement stops once its step is below this, metres.
const TOLERANCE_M: f64 = 1e-10;

/// Coarse-grid local extrema (a node no worse than its eight neighbours), refined,
/// best first and without duplicates.
pub fn local(field: &Field, sign: f64) -> Vec<Extremum> {
    let d = *field.domain();
    if let FieldKind::Grid(g) = field.kind() {
        // A bilinear surface takes its extrema on nodes.
        let mut best = Vec::new();
        for j in 0..g.ny() {
            for i in 0..g.nx() {
                let at = g.node_position(&d, i, j);
                best.push(Extremum { value: field.value(at), at });
            }
        }
        best.sort_by(|a, b| (sign * b.value).total_cmp(&(sign * a.value)));
        best.truncate(1);
        return best;
    }
    let n = COARSE;
    let pos = |i: usize, j: usize| [d.xmin + d.width() * i as f64 / (n - 1) as f64, d.ymin + d.height() * j as f64 / (n - 1) as f64];
    let values: Vec<f64> = (0..n * n).map(|k| sign * field.value(pos(k % n, k / n))).collect();
    let mut candidates = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let v = values[j * n + i];
            let mut is_peak = true;
            for (di, dj) in [(-1i64, -1i64), (0, -1), (1, -1), (-1, 0), (1, 0), (-1, 1), (0, 1), (1, 1)] {
                let (ni, nj) = (i as i64 + di, j as i64 + dj);
                if ni >= 0 && nj >= 0 && (ni as usize) < n && (nj as usize) < n && values[nj as usize * n + ni as usize] > v {
                    is_peak = false;
                    break;
                }
            }
            if is_peak {
                candidates.push((v, pos(i, j)));
            }
        }
    }
    candidates.sort_by(|a, b| b.0.total_cmp(&a.0));
    candidates.truncate(CANDIDATES);
    let step = d.width().max(d.height()) / (n - 1) as f64;
    let mut out: Vec<Extremum> = Vec::new();
    for (_, start) in candidates {
        let e = refine(field, sign, start, step);
        if !out.iter().any(|o| (o.at[0] - e.at[0]).hypot(o.at[1] - e.at[1]) < step) {
            out.push(e);
        }
    }
    out.sort_by(|a, b| (sign * b.value).total_cmp(&(sign * a.value)));
    out
}

/// The best of the refined local extrema.
pub fn search(field: &Field, sign: f64) -> Extremum {
    local(field, sign).into_iter().next().unwrap_or_else(|| {
        let c = [(field.domain().xmin + field.domain().xmax) / 2.0, (field.domain().ymin + field.domain().ymax) / 2.0];
        Extremum { value: field.value(c), at: c }
    })
}

/// Compass search (eight directions, step halving) kept inside the domain.
fn refine(field: &Field, sign: f64, start: [f64; 2], step: f64) -> Extremum {
    let d = field.domain();
    let mut at = start;
    let mut best = sign * field.value(at);
    let mut h = step;
    let dirs: [[f64; 2]; 8] = [
        [1.0, 0.0],
        [-1.0, 0.0],
        [0.0, 1.0],
        [0.0, -1.0],
        [std::f64::consts::FRAC_1_SQRT_2, std::f64::consts::FRAC_1_SQRT_2],
        [-std::f64::consts::FRAC_1_SQRT_2, std::f64::consts::FRAC_1_SQRT_2],
        [std::f64::consts::FRAC_1_SQRT_2, -std::f64::consts::FRAC_1_SQRT_2],
        [-std::f64::consts::FRAC_1_SQRT_2, -std::f64::consts::FRAC_1_SQRT_2],
    ];
    let mut iterations = 0;
    while h > TOLERANCE_M && iterations < 200_000 {
        iterations += 1;
        let mut moved = false;
        for dir in &dirs {
            let q = d.clamp([at[0] + h * dir[0], at[1] + h * dir[1]]);
            let v = sign * field.value(q);
            if v > best {
                best = v;
                at = q;
                moved = true;
            }
        }
        if !moved {
            h *= 0.5;
        }
    }
    Extremum { value: field.value(at), at }
}
