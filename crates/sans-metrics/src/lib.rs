//! The thesis's metrics (4.1, 4.2) and a few beyond it, accumulated sample by sample.
//!
//! [`Accumulator`] is an [`Observer`](sans_engine::Observer): it sees every sample of a
//! run once, keeps a handful of running sums per robot, and never stores the samples.
//! [`Metrics`] is what it ends with; a metric that does not apply to the run (rise
//! time in a contour run) is `None`, written as `null`.

mod accumulator;
mod metrics;

pub use accumulator::Accumulator;
pub use metrics::{Metrics, Value};
