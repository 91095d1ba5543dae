use sans_config::{ConfigError, TableReader};

use crate::behavior::{Behavior, Decide, Describe, Needs, SwarmView, Weighting};
use crate::msun::sincos_lanes;
use crate::random::{LANES, lane_keys, purpose, uniform_lanes, uniforms};
use crate::sums::Reads;

/// Wander: a unit vector at an angle drawn uniformly in `[0, 2 pi)` per robot per
/// step (model.md, "More behaviours"), from the counter-based draws keyed by the run's
/// seed, [`purpose::WANDER`], the robot number and the step ([`crate::random`]): the
/// angle is `2 pi u` for the key's first uniform `u`.
#[derive(Debug, Clone, Copy, Default)]
pub struct Wander;

impl Decide for Wander {
    fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2] {
        let [u, _] = uniforms(view.seed, purpose::WANDER, view.robot(i) as usize, view.step, 0);
        let (s, c) = libm::sincos(std::f64::consts::TAU * u);
        [c, s]
    }

    /// The block's draws and directions [`LANES`] robots at a time ([`uniform_lanes`]
    /// and `msun::sincos_lanes`: the same bits as [`uniforms`] and `libm::sincos` one
    /// robot at a time, BENCHMARKS.md), each robot's vector then weighted and added as
    /// the default adds it, to the sums of the block's robots.
    fn add_weighted(&self, view: &SwarmView<'_>, weighting: Weighting, sums: &mut [[f64; 2]]) {
        let block = view.block();
        let n = sums.len().min(block.len());
        for (b, sums) in sums[..n].chunks_mut(LANES).enumerate() {
            let first = block.start + b * LANES;
            let robots = lane_keys(sums.len(), |l| view.robot(first + l));
            let [u, _] = uniform_lanes(view.seed, purpose::WANDER, view.step, robots, [0; LANES]);
            let (sines, cosines) = sincos_lanes(u.map(|u| std::f64::consts::TAU * u));
            for (l, sum) in sums.iter_mut().enumerate() {
                let w = weighting.apply([cosines[l], sines[l]]);
                sum[0] += w[0];
                sum[1] += w[1];
            }
        }
    }
}

impl Describe for Wander {
    fn needs(&self) -> Needs {
        Needs::NONE
    }

    fn reads(&self) -> Reads {
        Reads::Nobody
    }
}

/// `kind = "wander"`: no keys of its own.
pub fn build(_: &mut TableReader<'_>, _: Weighting) -> Result<Box<dyn Behavior>, ConfigError> {
    Ok(Box::new(Wander))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::behavior::Neighbors;
    use crate::records::Records;

    /// The block's draws, eight robots at a time, are each robot's own bit for bit: a
    /// block that starts past slot 0 and ends in a short batch, slots that are not robot
    /// numbers, and either weighting.
    #[test]
    fn the_blocks_draws_are_each_robots_own() {
        let n = 40;
        let positions: Vec<[f64; 2]> = (0..n).map(|i| [i as f64, 0.5 * i as f64]).collect();
        let readings = vec![0.0; n];
        let neighbors = Neighbors::new(n);
        let robots: Vec<u32> = (0..n as u32).map(|i| (i * 7 + 3) % n as u32).collect();
        for (seed, step) in [(0, 0), (1, 17), (u64::MAX - 5, 123_456)] {
            let view = SwarmView { robots: &robots, seed, step, ..SwarmView::new(&positions, &readings, &neighbors) };
            for weighting in [Weighting { gain: 0.055, normalize: false }, Weighting { gain: 2.0, normalize: true }] {
                let block = 3..24;
                let mut records = Records::default();
                records.fill(&view, block.clone(), false);
                let with = view.with_records(&records);
                let mut sums = vec![[0.25, -1.0]; block.len()];
                Wander.add_weighted(&with, weighting, &mut sums);
                for (k, i) in block.enumerate() {
                    let w = Wander.weighted(i, &view, weighting);
                    assert_eq!(sums[k], [0.25 + w[0], -1.0 + w[1]], "robot in slot {i}, seed {seed}, step {step}");
                }
            }
        }
    }
}
