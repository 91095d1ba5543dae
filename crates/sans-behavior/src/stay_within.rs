//! `stay_within`: keep to a rectangular search region (docs/missions.md).

use sans_config::{ConfigError, TableReader};

use crate::behavior::{Behavior, Decide, Describe, Needs, SwarmView, Weighting};
use crate::sums::Reads;

/// Stay within: `(q - p_i) / m`, where `q` is `p_i` clamped into the region shrunk by
/// the margin `m` on every side: nothing well inside, a pull back growing by 1 per
/// margin's depth past the inner edge.
#[derive(Debug, Clone, Copy)]
pub struct StayWithin {
    /// `[xmin, xmax, ymin, ymax]`, metres.
    pub region: [f64; 4],
    /// `m`, metres.
    pub margin_m: f64,
}

impl Decide for StayWithin {
    fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2] {
        let p = view.positions[i];
        let [x0, x1, y0, y1] = self.region;
        let m = self.margin_m;
        let q = [p[0].clamp(x0 + m, x1 - m), p[1].clamp(y0 + m, y1 - m)];
        [(q[0] - p[0]) / m, (q[1] - p[1]) / m]
    }
}

impl Describe for StayWithin {
    fn needs(&self) -> Needs {
        Needs::NONE
    }

    fn reads(&self) -> Reads {
        Reads::Nobody
    }
}

/// `kind = "stay_within"`: `region = [xmin, xmax, ymin, ymax]` (required), `margin_m`
/// (default 10; less than half the region's width and height).
pub fn build(r: &mut TableReader<'_>, _: Weighting) -> Result<Box<dyn Behavior>, ConfigError> {
    let region: [f64; 4] = r.req_array("region")?;
    if !(region[0] < region[1] && region[2] < region[3]) {
        return Err(r.error(
            "region",
            format!("expected [xmin, xmax, ymin, ymax] with xmin < xmax and ymin < ymax, found {region:?}"),
        ));
    }
    let margin_m = r.positive("margin_m", Some(10.0))?;
    let half = 0.5 * (region[1] - region[0]).min(region[3] - region[2]);
    if margin_m >= half {
        return Err(r.error(
            "margin_m",
            format!("expected less than half the region's narrower side ({half} m), found {margin_m}"),
        ));
    }
    Ok(Box::new(StayWithin { region, margin_m }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Neighbors;
    use crate::behavior::testing::assert_close;

    #[test]
    fn nothing_inside_and_a_pull_back_growing_past_the_margin() {
        let positions = [[0.0, 0.0], [95.0, 0.0], [130.0, -120.0]];
        let n = Neighbors::all_pairs(3);
        let v = SwarmView::new(&positions, &[0.0; 3], &n);
        let b = StayWithin { region: [-100.0, 100.0, -100.0, 100.0], margin_m: 10.0 };
        assert_eq!(b.vector(0, &v), [0.0, 0.0]);
        // 5 m past the inner edge at x = 90: half a unit back west.
        assert_close(b.vector(1, &v), [-0.5, 0.0]);
        // Outside on both axes: back on both.
        assert_close(b.vector(2, &v), [-4.0, 3.0]);
    }
}
