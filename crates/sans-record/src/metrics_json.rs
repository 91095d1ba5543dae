use std::path::Path;

use sans_metrics::Metrics;
use serde::Serialize;

use crate::RecordError;

/// `metrics.json`: `{"scenario", "seed", "sans_version", "metrics": {...}}`.
#[derive(Debug, Clone, Serialize)]
pub struct MetricsFile<'a> {
    /// The scenario's name.
    pub scenario: &'a str,
    /// The run's seed.
    pub seed: u64,
    /// The SANS version that produced it.
    pub sans_version: &'a str,
    /// Every metric by name, `null` where undefined.
    pub metrics: &'a Metrics,
}

/// Writes `metrics.json` (pretty-printed, with a final newline).
pub fn write_metrics_json(path: &Path, file: &MetricsFile<'_>) -> Result<(), RecordError> {
    let mut text = serde_json::to_string_pretty(file).map_err(|e| RecordError::new(path, e))?;
    text.push('\n');
    std::fs::write(path, text).map_err(|e| RecordError::new(path, e))
}
