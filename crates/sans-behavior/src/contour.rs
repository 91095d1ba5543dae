use sans_config::{ConfigError, TableReader};

use crate::behavior::{Behavior, Decide, Describe, Goal, Needs, SwarmView, Weighting, block_records, gradient_sum};
use crate::fit;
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

/// The contour with an adaptive buffer (`band_m`): the same law, each robot's band
/// its own ([`Band`]).
#[derive(Debug, Clone, Copy)]
pub struct AdaptiveContour {
    /// The law, `buffer` the band where the plane is not pinned down (and what the
    /// metrics count as on the contour).
    pub contour: Contour,
    /// How the band adapts.
    pub band: Band,
}

/// An adaptive buffer (docs/primitives.md, "Adaptive sizing"): robot `i`'s band is
/// `b_i = clamp(|g_i| w, b_min, b_max)`, `g_i` the least-squares plane's slope through
/// its own and its neighbours' readings ([`fit::plane`]), so the band is about `w`
/// metres wide wherever the robot is; `b` itself where the plane is not pinned down.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Band {
    /// `w`, metres.
    pub width_m: f64,
    /// `b_min`.
    pub min: f64,
    /// `b_max`.
    pub max: f64,
}

impl AdaptiveContour {
    /// Robot `i`'s band half-width `b_i`.
    #[must_use]
    pub fn buffer_of(&self, i: usize, view: &SwarmView<'_>) -> f64 {
        match fit::plane(&fit::neighbourhood(i, view)) {
            Some(g) => (g[0].hypot(g[1]) * self.band.width_m).clamp(self.band.min, self.band.max),
            None => self.contour.buffer,
        }
    }
}

impl Decide for AdaptiveContour {
    fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2] {
        self.contour.branch(view.readings[i] - self.contour.value, gradient_sum(i, view), self.buffer_of(i, view))
    }

    fn weighted(&self, i: usize, view: &SwarmView<'_>, weighting: Weighting) -> [f64; 2] {
        let e = view.readings[i] - self.contour.value;
        self.contour.weighted_branch(e, gradient_sum(i, view), self.buffer_of(i, view), weighting)
    }

    fn decision(&self, i: usize, view: &SwarmView<'_>, weighting: Weighting) -> ([f64; 2], Option<i32>) {
        // The band and the state from one fit.
        let (e, b) = (view.readings[i] - self.contour.value, self.buffer_of(i, view));
        (self.contour.weighted_branch(e, gradient_sum(i, view), b, weighting), Some(Contour::state_for(e, b)))
    }
}

impl Describe for AdaptiveContour {
    fn needs(&self) -> Needs {
        Needs::UNIT_VECTORS | Needs::STATES
    }

    fn goal(&self) -> Goal {
        self.contour.goal()
    }
}

impl Contour {
    /// The branch index of the reading error `e` in band `b`: 1 above, -1 below, 0 on.
    fn state_for(e: f64, b: f64) -> i32 {
        if e > b {
            1
        } else if e < -b {
            -1
        } else {
            0
        }
    }

    /// The branch's vector for the reading error `e = s_i - c`, the find-max sum `g`
    /// and the band `b`.
    fn branch(&self, e: f64, g: [f64; 2], b: f64) -> [f64; 2] {
        if e > b {
            [-g[0], -g[1]]
        } else if e < -b {
            g
        } else {
            match self.turn {
                Turn::Left => [-g[1], g[0]],
                Turn::Right => [g[1], -g[0]],
            }
        }
    }

    /// The weighting of the branch for `e` and band `b`: the seeking branches may have
    /// their own.
    fn weighting(&self, e: f64, b: f64, on_contour: Weighting) -> Weighting {
        if e.abs() <= b { on_contour } else { self.seek.unwrap_or(on_contour) }
    }

    /// The block path: each robot's weighted branch added to `sums`, and its state to
    /// `states` (where none is yet) when asked, in one pass over the records.
    fn add_block(
        &self,
        view: &SwarmView<'_>,
        weighting: Weighting,
        sums: &mut [[f64; 2]],
        mut states: Option<&mut [Option<i32>]>,
    ) {
        let r = block_records(view);
        let start = view.block().start;
        gradient_sums(r, view, |k, g| {
            let e = view.readings[start + k] - self.value;
            self.weighting(e, self.buffer, weighting).add_to(&mut sums[k], self.branch(e, g, self.buffer));
            if let Some(s) = states.as_deref_mut().map(|s| &mut s[k]).filter(|s| s.is_none()) {
                *s = Some(Self::state_for(e, self.buffer));
            }
        });
    }

    /// The branch's vector, weighted as its branch is.
    fn weighted_branch(&self, e: f64, g: [f64; 2], b: f64, on_contour: Weighting) -> [f64; 2] {
        self.weighting(e, b, on_contour).apply(self.branch(e, g, b))
    }
}

impl Decide for Contour {
    fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2] {
        self.branch(view.readings[i] - self.value, gradient_sum(i, view), self.buffer)
    }

    fn weighted(&self, i: usize, view: &SwarmView<'_>, weighting: Weighting) -> [f64; 2] {
        let e = view.readings[i] - self.value;
        self.weighted_branch(e, gradient_sum(i, view), self.buffer, weighting)
    }

    fn add_weighted(&self, view: &SwarmView<'_>, weighting: Weighting, sums: &mut [[f64; 2]]) {
        self.add_block(view, weighting, sums, None);
    }

    fn decision(&self, i: usize, view: &SwarmView<'_>, weighting: Weighting) -> ([f64; 2], Option<i32>) {
        let e = view.readings[i] - self.value;
        (self.weighted_branch(e, gradient_sum(i, view), self.buffer, weighting), Some(Self::state_for(e, self.buffer)))
    }

    fn add_decided(
        &self,
        view: &SwarmView<'_>,
        weighting: Weighting,
        sums: &mut [[f64; 2]],
        states: &mut [Option<i32>],
    ) {
        self.add_block(view, weighting, sums, Some(states));
    }
}

impl Describe for Contour {
    fn needs(&self) -> Needs {
        Needs::UNIT_VECTORS | Needs::STATES
    }

    fn goal(&self) -> Goal {
        Goal::Contour { value: self.value, buffer: self.buffer }
    }
}

/// `kind = "contour"`: `value` (required), `buffer` (default 1), `turn` ("left" or
/// "right", default "left"), `seek_gain` and `seek_normalize` (default: the
/// behaviour's own `gain` and `normalize`); adaptive sizing with `band_m = w` (metres),
/// `buffer_min` (default `buffer / 4`) and `buffer_max` (default `4 buffer`).
pub fn build(r: &mut TableReader<'_>, base: Weighting) -> Result<Box<dyn Behavior>, ConfigError> {
    let value = r.req_f64("value")?;
    // An empty band: nothing would ever count as on the contour.
    let buffer = r.positive("buffer", Some(1.0))?;
    let turn = match r.choice("turn", &["left", "right"], "left")? {
        "left" => Turn::Left,
        _ => Turn::Right,
    };
    let seek =
        Weighting { gain: r.f64_or("seek_gain", base.gain)?, normalize: r.bool_or("seek_normalize", base.normalize)? };
    let band = match r.f64("band_m")? {
        None => None,
        Some(w) if !(w > 0.0 && w.is_finite()) => {
            return Err(r.error("band_m", format!("expected a width in metres greater than 0, found {w}")));
        }
        Some(width_m) => {
            let given_min = r.raw_value("buffer_min").is_some();
            let min = r.non_negative("buffer_min", 0.25 * buffer)?;
            let max = r.positive("buffer_max", Some(4.0 * buffer))?;
            if min > max {
                // Blame the key the user wrote: buffer_max below buffer_min's default, or
                // buffer_min above buffer_max.
                return Err(if given_min {
                    r.error("buffer_min", format!("expected at most buffer_max = {max}, found {min}"))
                } else {
                    r.error(
                        "buffer_max",
                        format!("expected at least buffer_min = {min} (its default, buffer / 4), found {max}"),
                    )
                });
            }
            Some(Band { width_m, min, max })
        }
    };
    let contour = Contour { value, buffer, turn, seek: Some(seek) };
    Ok(match band {
        None => Box::new(contour),
        Some(band) => Box::new(AdaptiveContour { contour, band }),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Neighbors;
    use crate::behavior::testing::{assert_block_agrees, assert_close, view};

    /// Robot 0's state, as the engine records it.
    fn state(b: &dyn Decide, v: &SwarmView<'_>) -> Option<i32> {
        b.decision(0, v, Weighting { gain: 1.0, normalize: false }).1
    }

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
            [state(&c(20.0, Turn::Left), &v), state(&c(5.0, Turn::Left), &v), state(&c(10.5, Turn::Left), &v)],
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

    #[test]
    fn an_adaptive_band_is_the_slope_times_its_width_within_its_bounds() {
        // Readings rise 2 per metre to the east: a 0.75 m band is 1.5 wide in readings.
        let positions = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]];
        let n = Neighbors::all_pairs(3);
        let v = view(&positions, &[10.0, 12.0, 10.0], &n, 1.0);
        let contour = Contour { value: 11.2, buffer: 1.0, turn: Turn::Left, seek: None };
        let band = |width_m: f64| AdaptiveContour { contour, band: Band { width_m, min: 0.25, max: 4.0 } };
        assert!((band(0.75).buffer_of(0, &v) - 1.5).abs() < 1e-12);
        assert_eq!(band(10.0).buffer_of(0, &v), 4.0);
        assert_eq!(band(0.01).buffer_of(0, &v), 0.25);
        // e = 10 - 11.2: on the contour in a 1.5 band (north, the left turn), below it in 0.5.
        assert_close(band(0.75).vector(0, &v), [0.0, 2.0]);
        assert_close(band(0.25).vector(0, &v), [2.0, 0.0]);
        assert_eq!((state(&band(0.75), &v), state(&band(0.25), &v)), (Some(0), Some(-1)));
        // Two robots cannot pin a plane: the fixed buffer.
        let two = Neighbors::all_pairs(2);
        let pair = view(&positions[..2], &[10.0, 12.0], &two, 1.0);
        assert_eq!(band(0.75).buffer_of(0, &pair), 1.0);
        assert_eq!(band(0.75).goal(), contour.goal());
    }
}
