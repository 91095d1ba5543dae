//! The block helpers the built-in behaviours' fast path uses, for a behaviour written
//! outside SANS: the engine decides 64 robots at a time, and a behaviour that overrides
//! [`crate::Decide::add_weighted`] sums each robot's terms over the block's neighbour
//! records ([`crate::Records`]), four robots a row in one `f64x4`, with these.
//!
//! A sum from them has the bits of the plain loop over the robot's list (a lane past its
//! robot's last record adds `+0`), so a behaviour's block path and its per-robot
//! [`crate::Decide::vector`] agree bit for bit. The sums of two of the records' columns
//! ([`add_block_sums_of_rows`], [`add_block_means_of_rows`], [`block_sums_of_rows`]) and the means of values
//! gathered at the neighbours ([`add_block_means_of`]) run in AVX2 where the CPU has it,
//! with the same bits; [`add_block_sums`] takes any term.
//!
//! ```
//! use sans_behavior::blocks::{add_block_sums_of_rows, block_records, unit_sum};
//! use sans_behavior::{Decide, Describe, SwarmView, Weighting};
//!
//! /// Toward the neighbours (thesis Eq. 5-8), written as the built-in `attract` is.
//! struct Gather;
//!
//! impl Decide for Gather {
//!     fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2] {
//!         unit_sum(i, view)
//!     }
//!
//!     fn add_weighted(&self, view: &SwarmView<'_>, weighting: Weighting, sums: &mut [[f64; 2]]) {
//!         let r = block_records(view);
//!         // The sum of `u_ij`; `add_block_sums(r, sums, weighting, |_, row| unit_term(r, row))`
//!         // gives the same bits, by a term that could be any other.
//!         add_block_sums_of_rows(r, &r.ux, &r.uy, sums, weighting);
//!     }
//! }
//!
//! impl Describe for Gather {}
//! ```

pub use wide::f64x4;

pub use crate::behavior::{Decide, Describe, block_records, gradient_sum, negated, unit_sum};
pub use crate::records::{
    add_block_means, add_block_means_of, add_block_means_of_rows, add_block_sums, add_block_sums_of_rows, block_sums,
    block_sums_of_rows, block_sums_where, block_sums_with, gradient_sums, unit_term,
};
