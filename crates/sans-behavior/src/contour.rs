use sans_config::{ConfigError, TableReader};

use crate::behavior::{Behavior, Goal, SwarmView, Weighting, block_records, gradient_sum};
use crate::records::gradient_sums;

/// Which way a robot on the contour turns from the estimated gradient.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Turn {
    /// `+pi/2` (the thesis's `+`): higher values on the robot's right, counter-clockwise
    /// around a maximum.
    Left,
    /// `-pi/2`: higher values on the robot's left.
    Right,
}

/// Find and follow a contour, thesis Eq. 11 and Table 3. With `e = s_i - c`: above the
/// buffer (`e > b`) descend (`-find_max`), below it (`e < -b`) ascend (`find_max`), in
/// it (`|e| <= b`) move along it (`find_max` turned by `+-pi/2`).
#[derive(Debug, Clone, Copy)]
pub struct Contour {
    /// `c`, the desired value.
    pub value: f64,
    /// `b`, the half-width of the band counted as "on" the contour.
    pub buffer: f64,
    /// The turn on the contour.
    pub turn: Turn,
    /// How the seeking branches (above, below) are weighted; `None`: like the "on" branch.
    pub seek: Option<Weighting>,
}

impl Contour {
    /// The branch's vector for the reading error `e = s_i - c` and the find-max sum `g`.
    fn branch(&self, e: f64, g: [f64; 2]) -> [f64; 2] {
        if e > self.buffer {
            [-g[0], -g[1]]
        } else if e < -self.buffer {
            g
        } else {
            match self.turn {
                Turn::Left => [-g[1], g[0]],
                Turn::Right => [g[1], -g[0]],
            }
        }
    }

    /// The weighting of the branch for `e`: the seeking branches may have their own.
    fn weighting(&self, e: f64, on_contour: Weighting) -> Weighting {
        if e.abs() <= self.buffer { on_contour } else { self.seek.unwrap_or(on_contour) }
    }
}

impl Behavior for Contour {
    fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2] {
        self.branch(view.readings[i] - self.value, gradient_sum(i, view))
    }

    fn weighted(&self, i: usize, view: &SwarmView<'_>, weighting: Weighting) -> [f64; 2] {
        let e = view.readings[i] - self.value;
        self.weighting(e, weighting).apply(self.vector(i, view))
    }

    fn add_weighted(&self, view: &SwarmView<'_>, weighting: Weighting, sums: &mut [[f64; 2]]) {
        let r = block_records(view);
        let start = view.block().start;
        gradient_sums(r, view, |k, g| {
            let e = view.readings[start + k] - self.value;
            self.weighting(e, weighting).add_to(&mut sums[k], self.branch(e, g));
        });
    }

    fn goal(&self) -> Goal {
        Goal::Contour { value: self.value, buffer: self.buffer }
    }

    fn state(&self, i: usize, view: &SwarmView<'_>) -> Option<i32> {
        let e = view.readings[i] - self.value;
        Some(if e > self.buffer {
            1
        } else if e < -self.buffer {
            -1
        } else {
            0
        })
    }
}

/// `kind = "contour"`: `value` (required), `buffer` (default 1), `turn` ("left" or
/// "right", default "left"), `seek_gain` and `seek_normalize` (default: the
/// behaviour's own `gain` and `normalize`).
pub fn build(r: &mut TableReader<'_>, base: Weighting) -> Result<Box<dyn Behavior>, ConfigError> {
    let value = r.req_f64("value")?;
    let buffer = r.non_negative("buffer", 1.0)?;
    let turn = match r.choice("turn", &["left", "right"], "left")? {
        "left" => Turn::Left,
        _ => Turn::Right,
    };
    let seek =
        Weighting { gain: r.f64_or("seek_gain", base.gain)?, normalize: r.bool_or("seek_normalize", base.normalize)? };
    Ok(Box::new(Contour { value, buffer, turn, seek: Some(seek) }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Neighbors;
    use crate::behavior::testing::{assert_block_agrees, assert_close, view};

    #[test]
    fn contour_descends_ascends_or_turns_by_its_branch() {
        // Find-max points east (+2, 0) for every robot: readings rise with x.
        let positions = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]];
        let n = Neighbors::from_lists(&[vec![1], vec![2], vec![1]]);
        let readings = [10.0, 12.0, 14.0];
        let v = view(&positions, &readings, &n, 1.0);
        let c = |value: f64, turn: Turn| Contour { value, buffer: 1.0, turn, seek: None };
        // Below the buffer (e = 10 - 20 < -1): up the gradient.
        assert_close(c(20.0, Turn::Left).vector(0, &v), [2.0, 0.0]);
        // Above it (e = 10 - 5 > 1): down.
        assert_close(c(5.0, Turn::Left).vector(0, &v), [-2.0, 0.0]);
        // In it: along the contour, +pi/2 (north) for left, -pi/2 for right.
        assert_close(c(10.5, Turn::Left).vector(0, &v), [0.0, 2.0]);
        assert_close(c(10.5, Turn::Right).vector(0, &v), [0.0, -2.0]);
        assert_eq!(
            [c(20.0, Turn::Left).state(0, &v), c(5.0, Turn::Left).state(0, &v), c(10.5, Turn::Left).state(0, &v)],
            [Some(-1), Some(1), Some(0)]
        );
        // The seeking branches may be weighted apart from the "on" branch.
        let seek = Contour { seek: Some(Weighting { gain: 3.0, normalize: true }), ..c(20.0, Turn::Left) };
        assert_close(seek.weighted(0, &v, Weighting::default()), [3.0, 0.0]);
        assert_close(
            seek.weighted(0, &view(&positions, &[19.5, 21.0, 23.0], &n, 1.0), Weighting::default()),
            [0.0, 1.5],
        );
        for b in [c(12.0, Turn::Left), c(12.0, Turn::Right), seek] {
            assert_block_agrees(&b, &v, Weighting { gain: 2.0, normalize: false });
        }
    }
}
