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
/// Odd, so the domain's centre lines are on it; a field is checked on it at load.
pub(crate) const COARSE: usize = 241;

/// Node `(i, j)` of the coarse grid over `d` (`0..COARSE` each; the last is the edge).
pub(crate) fn coarse_node(d: &crate::field::Domain, i: usize, j: usize) -> [f64; 2] {
    let n = COARSE - 1;
    [d.xmin + d.width() * i as f64 / n as f64, d.ymin + d.height() * j as f64 / n as f64]
}
/// Candidates refined after the coarse pass.
const CANDIDATES: usize = 12;
/// The refinement stops once its step is below this, metres.
const TOLERANCE_M: f64 = 1e-10;
/// The compass search stops here and hands over to Newton's method, metres.
const COMPASS_TOLERANCE_M: f64 = 1e-7;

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
    let pos = |i: usize, j: usize| coarse_node(&d, i, j);
    let values: Vec<f64> = match field.coarse_values() {
        Some(kept) => kept.iter().map(|v| sign * v).collect(),
        None => (0..n * n).map(|k| sign * field.value(pos(k % n, k / n))).collect(),
    };
    let mut candidates = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let v = values[j * n + i];
            let mut is_peak = true;
            for (di, dj) in [(-1i64, -1i64), (0, -1), (1, -1), (-1, 0), (1, 0), (-1, 1), (0, 1), (1, 1)] {
                let (ni, nj) = (i as i64 + di, j as i64 + dj);
                if ni >= 0
                    && nj >= 0
                    && (ni as usize) < n
                    && (nj as usize) < n
                    && values[nj as usize * n + ni as usize] > v
                {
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
        let c = [
            f64::midpoint(field.domain().xmin, field.domain().xmax),
            f64::midpoint(field.domain().ymin, field.domain().ymax),
        ];
        Extremum { value: field.value(c), at: c }
    })
}

/// The extremum nearest `from` uphill (`sign = 1`) or downhill (`-1`): the same local
/// refinement as the global search's, started at `from` (where the extremum was a moment
/// before, for a field that changes in time: docs/fields-in-time.md).
#[must_use]
pub fn track_extremum(field: &Field, sign: f64, from: [f64; 2]) -> Extremum {
    let d = field.domain();
    let step = d.width().max(d.height()) / (COARSE - 1) as f64;
    refine(field, sign, d.clamp(from), step)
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
    while h > COMPASS_TOLERANCE_M && iterations < 200_000 {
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
    // A value-based search cannot resolve a smooth peak past ~1e-6 m (the values
    // differ by less than their rounding there); Newton's method on the gradient can.
    if !matches!(field.kind(), FieldKind::Grid(_)) {
        let want = if sign > 0.0 { CriticalKind::Maximum } else { CriticalKind::Minimum };
        if let Some(c) = newton(field, at, step)
            && c.kind == want
            && (c.at[0] - at[0]).hypot(c.at[1] - at[1]) < 1e-3
        {
            return Extremum { value: c.value, at: c.at };
        }
    }
    Extremum { value: field.value(at), at }
}

/// What kind of critical point (`grad F = 0`) a point is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum CriticalKind {
    /// A local maximum.
    Maximum,
    /// A local minimum.
    Minimum,
    /// A saddle.
    Saddle,
}

/// A critical point of a field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Critical {
    /// Maximum, minimum or saddle.
    pub kind: CriticalKind,
    /// `F` there.
    pub value: f64,
    /// Where it lies.
    pub at: [f64; 2],
}

/// Every critical point of an analytic field inside its domain: local minima of
/// `|grad F|^2` on the coarse grid, refined by Newton's method on `grad F = 0` (the
/// Hessian of [`crate::features::hessian`]), classified by the Hessian's signs.
/// A gridded field has no smooth critical points; it gives none.
pub fn critical_points(field: &Field) -> Vec<Critical> {
    if matches!(field.kind(), FieldKind::Grid(_)) {
        return Vec::new();
    }
    let d = *field.domain();
    let n = COARSE;
    let pos = |i: usize, j: usize| coarse_node(&d, i, j);
    let g2: Vec<f64> = (0..n * n)
        .map(|k| {
            let g = field.gradient(pos(k % n, k / n));
            g[0] * g[0] + g[1] * g[1]
        })
        .collect();
    let cell = d.width().max(d.height()) / (n - 1) as f64;
    let mut out: Vec<Critical> = Vec::new();
    for j in 1..n - 1 {
        for i in 1..n - 1 {
            let v = g2[j * n + i];
            let lowest = (-1i64..=1)
                .all(|dj| (-1i64..=1).all(|di| g2[(j as i64 + dj) as usize * n + (i as i64 + di) as usize] >= v));
            if !lowest {
                continue;
            }
            if let Some(c) = newton(field, pos(i, j), cell)
                && !out.iter().any(|o| (o.at[0] - c.at[0]).hypot(o.at[1] - c.at[1]) < 1e-3)
            {
                out.push(c);
            }
        }
    }
    out.sort_by(|a, b| a.kind.cmp(&b.kind).then(b.value.total_cmp(&a.value)));
    out
}

fn newton(field: &Field, start: [f64; 2], cell: f64) -> Option<Critical> {
    let d = field.domain();
    let h = 1e-4 * cell;
    let mut p = start;
    for _ in 0..60 {
        let g = field.gradient(p);
        let [[hxx, hxy], [_, hyy]] = crate::features::hessian(field, p, h);
        let det = hxx * hyy - hxy * hxy;
        if det == 0.0 || !det.is_finite() {
            return None;
        }
        let step = [(hyy * g[0] - hxy * g[1]) / det, (-hxy * g[0] + hxx * g[1]) / det];
        p = [p[0] - step[0], p[1] - step[1]];
        if !d.contains(p) || (step[0].hypot(step[1])) > 2.0 * cell {
            return None;
        }
        if step[0].hypot(step[1]) < TOLERANCE_M {
            let kind = if det < 0.0 {
                CriticalKind::Saddle
            } else if hxx < 0.0 {
                CriticalKind::Maximum
            } else {
                CriticalKind::Minimum
            };
            return Some(Critical { kind, value: field.value(p), at: p });
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_values_kept_at_load_are_the_fields_and_give_the_same_extrema() {
        let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../fields");
        for name in ["complex.toml", "ridge.toml", "saddle.toml", "single_source.toml", "drifting_source.toml"] {
            let field = Field::load(format!("{root}/{name}").as_ref()).expect("a shipped field");
            let d = *field.domain();
            let kept = field.coarse_values().expect("a field of terms keeps its coarse values");
            assert_eq!(kept.len(), COARSE * COARSE);
            for (k, v) in kept.iter().enumerate() {
                let p = coarse_node(&d, k % COARSE, k / COARSE);
                assert_eq!(v.to_bits(), field.value(p).to_bits(), "{name} at {p:?}");
            }
            // The same field without them (these files' offsets are 0) searches its own
            // coarse grid.
            let FieldKind::Terms(terms) = field.kind() else { unreachable!() };
            let bare = Field::new("bare", d, 0.0, FieldKind::Terms(terms.clone()));
            assert!(bare.coarse_values().is_none());
            let mid = coarse_node(&d, COARSE / 3, COARSE / 2);
            assert_eq!(bare.value(mid).to_bits(), field.value(mid).to_bits(), "{name}: the same field");
            for sign in [1.0, -1.0] {
                let (a, b) = (local(&field, sign), local(&bare, sign));
                let bits =
                    |e: &[Extremum]| e.iter().map(|e| (e.value.to_bits(), e.at.map(f64::to_bits))).collect::<Vec<_>>();
                assert_eq!(bits(&a), bits(&b), "{name}, sign {sign}");
            }
        }
        // A grid keeps none: its extrema lie on its nodes.
        let grid = Field::load(format!("{root}/hill_grid.toml").as_ref()).expect("a shipped grid");
        assert!(grid.coarse_values().is_none());
    }
}
