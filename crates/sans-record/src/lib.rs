//! Writers of a run's outputs (spec/files.md): `samples.csv`, `metrics.json`, and
//! `run.mcap`, the recording Foxglove opens with no setup.

mod error;
pub mod live;
mod mcap_file;
mod metrics_json;
pub mod plot;
pub mod run;
mod samples;
pub mod scene;
mod trace;

pub use error::RecordError;
pub use mcap_file::McapRecorder;
pub use metrics_json::{MetricsFile, write_metrics_json};
pub use samples::SamplesCsv;
pub use trace::{Trace, TraceRecorder};
