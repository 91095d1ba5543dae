//! Writers of a run's outputs: `samples.csv` and `metrics.json` (spec/files.md).

mod error;
mod metrics_json;
mod samples;

pub use error::RecordError;
pub use metrics_json::{MetricsFile, write_metrics_json};
pub use samples::SamplesCsv;
