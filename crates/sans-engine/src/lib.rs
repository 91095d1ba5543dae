//! The SANS engine: scenarios, swarm state, neighbour search and the deterministic
//! stepper of `spec/model.md`.
//!
//! A [`Scenario`] is read from TOML and checked; a [`Simulation`] steps it, handing
//! each recorded [`Sample`] to the [`Observer`]s (metrics, writers) as it goes, so a run
//! that records nothing keeps no samples. Results never depend on the thread count:
//! every sum over robots runs in an order fixed by the state.

mod error;
mod initial;
mod neighbors;
mod observer;
mod rng;
mod scenario;
mod stepper;

pub use error::{EngineError, ScenarioError};
pub use initial::Initial;
pub use neighbors::{GRID_MIN_ROBOTS, NeighborSearch};
pub use observer::{Observer, Sample, permute, permute_in_place};
pub use rng::{STREAM_INITIAL, STREAM_SWEEP_DRAWS, UnitStream};
pub use scenario::{FieldCache, MetricsParams, Scenario, SwarmParams};
pub use stepper::{BLOCK_ROBOTS, PARALLEL_MIN_ROBOTS, RunSummary, Simulation};
