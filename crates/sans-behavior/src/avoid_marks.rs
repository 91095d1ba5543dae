//! `avoid_marks`: keep away from the places a mission has marked (docs/missions.md).

use sans_config::{ConfigError, TableReader};

use crate::behavior::{Behavior, Decide, Describe, Needs, SwarmView, Weighting};

/// Avoid marks: `sum over marks m with d = |p_i - m| < R_m of (1 - d / R_m) (p_i - m) / d`,
/// a push straight away from each mark within `R_m`, 1 at the mark and fading to 0 at
/// `R_m`. A robot on a mark itself (`d < 1e-9 R_m`) is pushed east. Nothing outside a
/// mission, or before its first mark.
#[derive(Debug, Clone, Copy)]
pub struct AvoidMarks {
    /// `R_m`, metres.
    pub range_m: f64,
}

impl Decide for AvoidMarks {
    fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2] {
        let p = view.positions[i];
        let mut v = [0.0, 0.0];
        for &m in view.marks {
            let o = view.space.offset(m, p);
            let d = (o[0] * o[0] + o[1] * o[1]).sqrt();
            if d >= self.range_m {
                continue;
            }
            let w = 1.0 - d / self.range_m;
            if d < 1e-9 * self.range_m {
                v[0] += w;
            } else {
                v[0] += w * o[0] / d;
                v[1] += w * o[1] / d;
            }
        }
        v
    }
}

impl Describe for AvoidMarks {
    fn needs(&self) -> Needs {
        Needs::NONE
    }
}

/// `kind = "avoid_marks"`: `range_m` (default 100).
pub fn build(r: &mut TableReader<'_>, _: Weighting) -> Result<Box<dyn Behavior>, ConfigError> {
    Ok(Box::new(AvoidMarks { range_m: r.positive("range_m", Some(100.0))? }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Neighbors;
    use crate::behavior::testing::{assert_block_agrees, assert_close};

    #[test]
    fn a_mark_pushes_away_fading_to_nothing_at_its_range() {
        let positions = [[30.0, 40.0], [0.0, 0.0], [200.0, 0.0]];
        let n = Neighbors::all_pairs(3);
        let marks = [[0.0, 0.0]];
        let view = SwarmView { marks: &marks, ..SwarmView::new(&positions, &[0.0; 3], &n) };
        let b = AvoidMarks { range_m: 100.0 };
        // 50 m from the mark: half strength, along (0.6, 0.8).
        assert_close(b.vector(0, &view), [0.3, 0.4]);
        // On the mark: full strength, east.
        assert_close(b.vector(1, &view), [1.0, 0.0]);
        // Beyond the range, and with no marks: nothing.
        assert_eq!(b.vector(2, &view), [0.0, 0.0]);
        assert_eq!(b.vector(0, &SwarmView::new(&positions, &[0.0; 3], &n)), [0.0, 0.0]);
        assert_block_agrees(&b, &view, Weighting { gain: 3.0, normalize: true });
    }
}
