//! The SANS engine: scenarios, swarm state, neighbour search and the deterministic
//! stepper of `spec/model.md`.
//!
//! A [`Scenario`] is read from TOML and checked; a [`Simulation`] steps it, handing
//! each recorded [`Sample`] to the [`Observer`]s (metrics, writers) as it goes, so a run
//! that records nothing keeps no samples. Results never depend on the thread count:
//! every sum over robots runs in an order fixed by the state.

mod controller;
mod error;
pub mod exec;
mod initial;
pub mod measures;
pub mod mission;
mod neighbors;
mod observer;
pub mod obstacles;
mod pairs;
pub mod real_world;
pub mod resources;
mod rng;
mod scenario;
pub mod schedule;
mod stages;
mod state;
mod stepper;

pub use controller::{Commands, ControlError, Controller};
pub use error::{EngineError, ErrorKind, ScenarioError};
pub use initial::Initial;
pub use neighbors::{GRID_MIN_ROBOTS, MAX_NEIGHBOR_ENTRIES, NeighborSearch};
pub use observer::{Observer, OutputError, Sample, permute, permute_in_place};
pub use rng::{STREAM_INITIAL, STREAM_SWEEP_DRAWS, UnitStream};
pub use scenario::{FieldCache, Held, MetricsParams, Scenario, SwarmParams, Testbed};
pub use schedule::{Measured, Profile, Schedule, Source, Stage, StageKind, Step};
pub use state::{Clock, SwarmState, Workspace};
pub use stepper::{BLOCK_ROBOTS, PARALLEL_MIN_ROBOTS, RunSummary, Simulation};

/// Threads per core a run or a sweep may ask for: more only waits on the cores.
pub const MAX_THREADS_PER_CORE: usize = 8;

/// A number of worker threads asked for (`--threads`, `--jobs`), checked: at least 1,
/// and at most [`MAX_THREADS_PER_CORE`] per core of this machine (starting a million
/// threads is never what is meant, and takes the machine down).
pub fn check_thread_count(n: usize) -> Result<usize, String> {
    let cores = std::thread::available_parallelism().map_or(1, std::num::NonZero::get);
    let most = MAX_THREADS_PER_CORE * cores;
    match n {
        0 => Err("expected at least 1 thread, found 0".to_string()),
        n if n > most => Err(format!(
            "expected at most {most} threads ({MAX_THREADS_PER_CORE} per core on this machine's {cores}), found {n}"
        )),
        n => Ok(n),
    }
}
