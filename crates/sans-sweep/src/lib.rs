//! Monte Carlo sweeps for SANS: the thesis's one-parameter-at-a-time tables, replayed
//! with many seeded runs per point (thesis chapter 5, future work item 3).
//!
//! A sweep file ([`SweepSpec`]) names base scenarios, the keys to vary (lists and
//! ranges form a cartesian grid; `uniform` and `normal` draws vary per run), replicas
//! and a seed. [`plan()`] lays out every run with a seed derived from the sweep seed,
//! the base, the point and the replica alone, so no result depends on thread count,
//! order, sharding or resumption. [`execute`] runs them across cores, journalling each
//! finished row so a killed sweep resumes where it stopped; [`output`] writes
//! `runs.csv`, `summary.csv` and the plots; [`merge`] joins shard outputs.

mod error;
pub mod execute;
pub mod merge;
pub mod output;
pub mod plan;
mod plot;
pub mod row;
pub mod spec;
mod stats;

pub use error::SweepError;
pub use execute::{Progress, SweepOptions, SweepOutcome, run_sweep};
pub use plan::{RunPlan, plan};
pub use spec::{Draw, RecordPolicy, SweepSpec, is_sweep_file, is_sweep_text};
