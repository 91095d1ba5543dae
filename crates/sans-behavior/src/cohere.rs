use sans_config::{ConfigError, TableReader};

use crate::align::mean_over;
use crate::behavior::{Behavior, Decide, Describe, Needs, SwarmView, Weighting, block_records};
use crate::records::add_block_means_of_rows;
use crate::sums::{NeighborSum, Reads, add_found};

/// Cohesion (Reynolds 1987; krABMaga's Flockers' "cohesion"): the mean over `j in N_i`
/// of `p_j - p_i`, the offset to the neighbours' centroid (not unit vectors, unlike
/// `attract`); zero for an empty `N_i` (model.md, "More behaviours").
#[derive(Debug, Clone, Copy, Default)]
pub struct Cohere;

impl Decide for Cohere {
    fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2] {
        let pi = view.positions[i];
        mean_over(view.neighbor_indices(i).iter().map(|&j| view.space.offset(pi, view.heard_positions()[j as usize])))
    }

    fn add_weighted(&self, view: &SwarmView<'_>, weighting: Weighting, sums: &mut [[f64; 2]]) {
        if add_found(view, weighting, sums, NeighborSum::mean_offset) {
            return;
        }
        let r = block_records(view);
        add_block_means_of_rows(r, &r.dx, &r.dy, sums, weighting);
    }
}

impl Describe for Cohere {
    fn needs(&self) -> Needs {
        Needs::NONE
    }

    fn reads(&self) -> Reads {
        Reads::MeanOffset
    }
}

/// `kind = "cohere"`: no keys of its own.
pub fn build(_: &mut TableReader<'_>, _: Weighting) -> Result<Box<dyn Behavior>, ConfigError> {
    Ok(Box::new(Cohere))
}
