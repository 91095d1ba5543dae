//! `runs.csv` and `summary.csv`.

use std::collections::BTreeMap;
use std::path::Path;

use sans_metrics::{Metrics, Value as Metric};

use crate::SweepError;
use crate::row::{Columns, RunRow, csv_line};
use crate::stats::summarize;

/// Writes under the `.partial` name, then renames: a crash never leaves a file that
/// looks complete (the same convention as a run's files).
fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), SweepError> {
    let tmp = sans_record::files::partial(path);
    std::fs::write(&tmp, bytes).map_err(|e| SweepError::output(&tmp, e))?;
    sans_record::files::publish(path).map(drop).map_err(|e| SweepError::output(path, e.message))
}

/// Writes runs.csv: the header, then the rows sorted by run id.
pub fn write_runs(path: &Path, columns: &Columns, rows: &mut [RunRow]) -> Result<(), SweepError> {
    write_atomically(path, &runs_csv(columns, rows))
}

/// runs.csv's bytes: the header, then the rows sorted by run id.
pub fn runs_csv(columns: &Columns, rows: &mut [RunRow]) -> Vec<u8> {
    rows.sort_by(|a, b| a.run_id.cmp(&b.run_id));
    let mut bytes = csv_line(&columns.header());
    for r in rows.iter() {
        bytes.extend(r.line());
    }
    bytes
}

/// Writes summary.csv: per point (base and grid keys), each metric's n, mean, std,
/// 95% interval (nulls left out), and the success rate over all the point's runs.
pub fn write_summary(path: &Path, columns: &Columns, rows: &[RunRow]) -> Result<Vec<PointSummary>, SweepError> {
    let points = summarize_points(columns, rows);
    let mut h: Vec<String> = std::iter::once("base".to_string()).chain(columns.grid_keys().iter().cloned()).collect();
    h.extend(["runs", "failed"].map(str::to_string));
    for m in Metrics::NAMES {
        for s in ["n", "mean", "std", "ci95_low", "ci95_high"] {
            h.push(format!("{m}_{s}"));
        }
    }
    h.push("success_rate".to_string());
    let mut bytes = csv_line(&h);
    let f = |x: Option<f64>| x.map(|v| format!("{v}")).unwrap_or_default();
    for p in &points {
        let mut r = p.key.clone();
        r.push(p.runs.to_string());
        r.push(p.failed.to_string());
        for s in &p.metrics {
            match s {
                Some(s) => {
                    r.push(s.n.to_string());
                    r.push(format!("{}", s.mean));
                    r.push(f(s.std));
                    r.push(f(s.ci95.map(|c| c.0)));
                    r.push(f(s.ci95.map(|c| c.1)));
                }
                None => r.extend(["0", "", "", "", ""].map(str::to_string)),
            }
        }
        r.push(f(p.success_rate));
        bytes.extend(csv_line(&r));
    }
    write_atomically(path, &bytes)?;
    Ok(points)
}

/// One point's summary.
#[derive(Debug, Clone)]
pub struct PointSummary {
    /// Base, then the grid keys' cells.
    pub key: Vec<String>,
    /// Runs at the point.
    pub runs: usize,
    /// Failed runs.
    pub failed: usize,
    /// Per metric, in `Metrics::NAMES` order.
    pub metrics: Vec<Option<crate::stats::Summary>>,
    /// Share of the point's runs that succeeded.
    pub success_rate: Option<f64>,
}

/// Groups rows by point, in the order points first appear in the rows.
pub fn summarize_points(columns: &Columns, rows: &[RunRow]) -> Vec<PointSummary> {
    let mut order: Vec<Vec<String>> = Vec::new();
    let mut groups: BTreeMap<Vec<String>, Vec<&RunRow>> = BTreeMap::new();
    for r in rows {
        let k = r.point(columns);
        if !groups.contains_key(&k) {
            order.push(k.clone());
        }
        groups.entry(k).or_default().push(r);
    }
    let success = Metrics::NAMES.iter().position(|m| *m == "success").unwrap_or(0);
    order
        .into_iter()
        .map(|key| {
            let rs = &groups[&key];
            let ok: Vec<_> = rs.iter().filter_map(|r| r.outcome.metrics()).collect();
            let metrics = (0..Metrics::NAMES.len())
                .map(|m| summarize(&ok.iter().filter_map(|v| v[m].number()).collect::<Vec<_>>()))
                .collect();
            // The rate is undefined where no run defines success (and none failed).
            let defined = rs.len() - ok.len() + ok.iter().filter(|v| v[success] != Metric::Flag(None)).count();
            let succeeded = ok.iter().filter(|v| v[success] == Metric::Flag(Some(true))).count();
            PointSummary {
                runs: rs.len(),
                failed: rs.len() - ok.len(),
                metrics,
                success_rate: (defined > 0).then(|| succeeded as f64 / rs.len() as f64),
                key,
            }
        })
        .collect()
}
