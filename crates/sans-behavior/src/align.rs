use sans_config::{ConfigError, TableReader};

use crate::behavior::{Behavior, Decide, Describe, Needs, SwarmView, Weighting, block_records};
use crate::records::add_block_means_of;
use crate::sums::{NeighborSum, Reads, add_found};

/// Alignment (Reynolds 1987; krABMaga's Flockers calls it "consistency"): the mean over
/// `j in N_i` of `(cos phi_j, sin phi_j)`, the bearing each neighbour broadcast in the
/// previous step; zero for an empty `N_i` (model.md, "More behaviours").
#[derive(Debug, Clone, Copy, Default)]
pub struct Align;

/// The mean of the vectors `xs`, summed in their order, then divided by their count;
/// zero for none (model.md: align and cohere).
#[inline]
pub(crate) fn mean_over(xs: impl Iterator<Item = [f64; 2]>) -> [f64; 2] {
    let mut v = [0.0, 0.0];
    let mut n = 0usize;
    for x in xs {
        v[0] += x[0];
        v[1] += x[1];
        n += 1;
    }
    if n == 0 { v } else { [v[0] / n as f64, v[1] / n as f64] }
}

impl Decide for Align {
    fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2] {
        mean_over(view.neighbor_indices(i).iter().map(|&j| view.heard_bearings()[j as usize]))
    }

    fn add_weighted(&self, view: &SwarmView<'_>, weighting: Weighting, sums: &mut [[f64; 2]]) {
        if add_found(view, weighting, sums, NeighborSum::mean_bearing) {
            return;
        }
        add_block_means_of(block_records(view), view.heard_bearings(), sums, weighting);
    }
}

impl Describe for Align {
    fn needs(&self) -> Needs {
        Needs::NONE
    }

    fn reads(&self) -> Reads {
        Reads::MeanBearing
    }
}

/// `kind = "align"`: no keys of its own.
pub fn build(_: &mut TableReader<'_>, _: Weighting) -> Result<Box<dyn Behavior>, ConfigError> {
    Ok(Box::new(Align))
}
