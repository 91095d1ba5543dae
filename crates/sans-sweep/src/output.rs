//! `runs.csv` and `summary.csv`.

use std::collections::BTreeMap;
use std::path::Path;

use sans_metrics::Metrics;
use toml::Value;

use crate::SweepError;
use crate::plan::RunPlan;
use crate::spec::SweepSpec;
use crate::stats::summarize;

/// Metrics written as `true`/`false`.
const BOOLEAN_METRICS: [&str; 2] = ["success", "connected_at_end"];

/// A value as a runs.csv cell: numbers in shortest round-trip form, lists as JSON.
pub fn cell(v: &Value) -> String {
    match v {
        Value::Float(x) => format!("{x}"),
        Value::Integer(i) => format!("{i}"),
        Value::String(s) => s.clone(),
        Value::Boolean(b) => format!("{b}"),
        Value::Array(items) => format!("[{}]", items.iter().map(cell).collect::<Vec<_>>().join(",")),
        other => other.to_string(),
    }
}

/// The header of runs.csv: `run_id,base,<varied keys>,replica,seed,status,error,<metrics>`.
pub fn header(spec: &SweepSpec) -> Vec<String> {
    let mut h = vec!["run_id".to_string(), "base".to_string()];
    h.extend(spec.varied_keys());
    h.extend(["replica", "seed", "status", "error"].map(str::to_string));
    h.extend(Metrics::NAMES.iter().map(|s| (*s).to_string()));
    h
}

/// One run's row; `metrics` is `Err(message)` for a failed run.
pub fn row(spec: &SweepSpec, run: &RunPlan, result: &Result<Metrics, String>) -> Vec<String> {
    let mut r = row_head(spec, run);
    r.extend(result_cells(result));
    r
}

/// The cells of a row that the plan alone decides: `run_id`, `base`, the varied keys'
/// values, `replica`, `seed`.
pub fn row_head(spec: &SweepSpec, run: &RunPlan) -> Vec<String> {
    let mut r = vec![run.id.clone(), spec.bases[run.base].name.clone()];
    r.extend(run.grid.iter().chain(&run.draws).map(cell));
    r.push(run.replica.to_string());
    r.push(run.seed.to_string());
    r
}

/// The cells of a row that the run decides: `status`, `error`, then every metric.
pub fn result_cells(result: &Result<Metrics, String>) -> Vec<String> {
    let mut r = Vec::with_capacity(Metrics::NAMES.len() + 2);
    match result {
        Ok(m) => {
            r.push("ok".to_string());
            r.push(String::new());
            for (name, v) in Metrics::NAMES.iter().zip(m.values()) {
                r.push(match v {
                    None => String::new(),
                    Some(x) if BOOLEAN_METRICS.contains(name) => format!("{}", x > 0.5),
                    Some(x) => format!("{x}"),
                });
            }
        }
        Err(message) => {
            r.push("failed".to_string());
            r.push(message.replace(['\n', '\r'], " "));
            r.extend(Metrics::NAMES.iter().map(|_| String::new()));
        }
    }
    r
}

/// A row as one CSV line (with its newline).
pub fn line(cells: &[String]) -> Vec<u8> {
    let mut w = csv::WriterBuilder::new().from_writer(Vec::new());
    let _ = w.write_record(cells);
    w.into_inner().unwrap_or_default()
}

/// Writes under the `.partial` name, then renames: a crash never leaves a file that
/// looks complete (the same convention as a run's files).
fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), SweepError> {
    let tmp = sans_record::run::partial(path);
    std::fs::write(&tmp, bytes).map_err(|e| SweepError::output(&tmp, e))?;
    sans_record::run::publish(path).map(drop).map_err(|e| SweepError::output(path, e.message))
}

/// Writes runs.csv: the header, then the rows sorted by run id.
pub fn write_runs(path: &Path, header: &[String], rows: &mut [Vec<String>]) -> Result<(), SweepError> {
    write_atomically(path, &runs_csv(header, rows))
}

/// runs.csv's bytes: the header, then the rows sorted by run id.
pub fn runs_csv(header: &[String], rows: &mut [Vec<String>]) -> Vec<u8> {
    rows.sort_by(|a, b| a[0].cmp(&b[0]));
    let mut bytes = line(header);
    for r in rows.iter() {
        bytes.extend(line(r));
    }
    bytes
}

/// The grid point a row belongs to: its base and grid values.
fn point_key(row: &[String], grid_keys: usize) -> Vec<String> {
    row[1..2 + grid_keys].to_vec()
}

/// Writes summary.csv: per point (base and grid keys), each metric's n, mean, std,
/// 95% interval (nulls left out), and the success rate over all the point's runs.
pub fn write_summary(
    path: &Path,
    header: &[String],
    grid_keys: usize,
    rows: &[Vec<String>],
) -> Result<Vec<PointSummary>, SweepError> {
    let points = summarize_points(header, grid_keys, rows);
    let metric_names = &header[header.len() - Metrics::NAMES.len()..];
    let mut h: Vec<String> = header[1..2 + grid_keys].to_vec();
    h.extend(["runs", "failed"].map(str::to_string));
    for m in metric_names {
        for s in ["n", "mean", "std", "ci95_low", "ci95_high"] {
            h.push(format!("{m}_{s}"));
        }
    }
    h.push("success_rate".to_string());
    let mut bytes = line(&h);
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
        bytes.extend(line(&r));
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

/// Groups rows by point, in the order points first appear in the sorted rows.
pub fn summarize_points(header: &[String], grid_keys: usize, rows: &[Vec<String>]) -> Vec<PointSummary> {
    let first_metric = header.len() - Metrics::NAMES.len();
    let status = header.iter().position(|h| h == "status").unwrap_or(0);
    let mut order: Vec<Vec<String>> = Vec::new();
    let mut groups: BTreeMap<Vec<String>, Vec<&Vec<String>>> = BTreeMap::new();
    for r in rows {
        let k = point_key(r, grid_keys);
        if !groups.contains_key(&k) {
            order.push(k.clone());
        }
        groups.entry(k).or_default().push(r);
    }
    let parse = |s: &str| -> Option<f64> {
        match s {
            "" => None,
            "true" => Some(1.0),
            "false" => Some(0.0),
            x => x.parse().ok(),
        }
    };
    let success = first_metric + Metrics::NAMES.iter().position(|m| *m == "success").unwrap_or(0);
    order
        .into_iter()
        .map(|key| {
            let rs = &groups[&key];
            let ok: Vec<&&Vec<String>> = rs.iter().filter(|r| r[status] == "ok").collect();
            let metrics = (first_metric..header.len())
                .map(|c| summarize(&ok.iter().filter_map(|r| parse(&r[c])).collect::<Vec<_>>()))
                .collect();
            let defined = rs.iter().filter(|r| r[status] != "ok" || !r[success].is_empty()).count();
            let succeeded = ok.iter().filter(|r| r[success] == "true").count();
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
