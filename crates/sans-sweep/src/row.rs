//! runs.csv's rows, typed: every writer and reader of a row (the journal, runs.csv,
//! summary.csv, the plots, `sans merge`, Python's tasks) goes through [`RunRow`].

use sans_metrics::{Metrics, Value as Metric};
use toml::Value;

use crate::plan::RunPlan;
use crate::spec::SweepSpec;

/// A row's metrics, typed as `metrics.json` types them, in [`Metrics::NAMES`]' order.
pub type MetricValues = [Metric; Metrics::NAMES.len()];

/// The columns before the varied keys.
const LEAD: [&str; 2] = ["run_id", "base"];
/// The columns between the varied keys and the metrics.
const MIDDLE: [&str; 4] = ["replica", "seed", "status", "error"];

/// runs.csv's columns: `run_id,base,<varied keys>,replica,seed,status,error,<metrics>`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Columns {
    /// The varied keys: the grid keys, then the draw keys.
    pub varied: Vec<String>,
    /// How many of `varied` are grid keys (a point is a base and its grid values).
    pub grid: usize,
}

impl Columns {
    /// A sweep's columns.
    #[must_use]
    pub fn of(spec: &SweepSpec) -> Self {
        Self { varied: spec.varied_keys(), grid: spec.grid.len() }
    }

    /// The header, one name a column.
    #[must_use]
    pub fn header(&self) -> Vec<String> {
        let mut h: Vec<String> = LEAD.map(str::to_string).to_vec();
        h.extend(self.varied.iter().cloned());
        h.extend(MIDDLE.map(str::to_string));
        h.extend(Metrics::NAMES.map(str::to_string));
        h
    }

    /// The number of columns.
    #[must_use]
    pub fn len(&self) -> usize {
        LEAD.len() + self.varied.len() + MIDDLE.len() + Metrics::NAMES.len()
    }

    /// Always false: a row has at least its fixed columns.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The grid keys.
    #[must_use]
    pub fn grid_keys(&self) -> &[String] {
        &self.varied[..self.grid]
    }

    /// The columns a runs.csv header names, `grid` of its varied keys being grid keys.
    pub fn from_header(header: &[String], grid: usize) -> Result<Self, RowError> {
        let fixed = LEAD.len() + MIDDLE.len() + Metrics::NAMES.len();
        let expected = || RowError::Header { found: header.join(",") };
        if header.len() < fixed + grid {
            return Err(expected());
        }
        let columns = Self { varied: header[LEAD.len()..header.len() + LEAD.len() - fixed].to_vec(), grid };
        if columns.header() != header {
            return Err(expected());
        }
        Ok(columns)
    }
}

/// How a run ended, as its row records it.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// It ran to its end: its metrics (boxed: they are many, a failure's message small).
    Ok(Box<MetricValues>),
    /// It failed (a scenario made invalid by an override, a non-finite state, a
    /// behaviour's failure, a panic): why, on one line.
    Failed(String),
}

impl Outcome {
    /// A finished run's outcome.
    #[must_use]
    pub fn done(metrics: &Metrics) -> Self {
        Outcome::Ok(Box::new(metrics.entries().map(|(_, v)| v)))
    }

    /// A failed run's outcome; line breaks become spaces, so a row is one line.
    #[must_use]
    pub fn failed(message: impl std::fmt::Display) -> Self {
        Outcome::Failed(message.to_string().replace(['\n', '\r'], " "))
    }

    /// Whether the run failed.
    #[must_use]
    pub fn is_failed(&self) -> bool {
        matches!(self, Outcome::Failed(_))
    }

    /// The metrics, `None` for a failed run.
    #[must_use]
    pub fn metrics(&self) -> Option<&MetricValues> {
        match self {
            Outcome::Ok(m) => Some(m),
            Outcome::Failed(_) => None,
        }
    }

    /// The cells of `status`, `error` and the metrics: numbers in shortest round-trip
    /// form, flags as `true`/`false`, counts as integers, undefined metrics empty.
    #[must_use]
    pub fn cells(&self) -> Vec<String> {
        let mut r = Vec::with_capacity(MIDDLE.len() - 2 + Metrics::NAMES.len());
        match self {
            Outcome::Ok(metrics) => {
                r.extend(["ok".to_string(), String::new()]);
                r.extend(metrics.iter().map(|m| match *m {
                    Metric::Number(Some(x)) => format!("{x}"),
                    Metric::Flag(Some(b)) => format!("{b}"),
                    Metric::Count(n) => format!("{n}"),
                    Metric::Number(None) | Metric::Flag(None) => String::new(),
                }));
            }
            Outcome::Failed(message) => {
                r.extend(["failed".to_string(), message.clone()]);
                r.extend(Metrics::NAMES.iter().map(|_| String::new()));
            }
        }
        r
    }

    /// Reads the cells [`Outcome::cells`] writes.
    pub fn parse(cells: &[&str]) -> Result<Self, RowError> {
        let n = 2 + Metrics::NAMES.len();
        if cells.len() != n {
            return Err(RowError::Cells { expected: n, found: cells.len() });
        }
        match cells[0] {
            "failed" => Ok(Outcome::Failed(cells[1].to_string())),
            "ok" => {
                let kinds = Metrics::default().entries();
                let mut values = kinds.map(|(_, v)| v);
                for (k, ((name, kind), cell)) in kinds.iter().zip(&cells[2..]).enumerate() {
                    let bad =
                        |expected| RowError::Cell { column: (*name).to_string(), found: (*cell).to_string(), expected };
                    values[k] = match (kind, *cell) {
                        (Metric::Number(_), "") => Metric::Number(None),
                        (Metric::Number(_), x) => {
                            Metric::Number(Some(x.parse().map_err(|_| bad("a number or nothing"))?))
                        }
                        (Metric::Flag(_), "") => Metric::Flag(None),
                        (Metric::Flag(_), x) => {
                            Metric::Flag(Some(x.parse().map_err(|_| bad("true, false or nothing"))?))
                        }
                        (Metric::Count(_), x) => Metric::Count(x.parse().map_err(|_| bad("a count"))?),
                    };
                }
                Ok(Outcome::Ok(Box::new(values)))
            }
            other => {
                Err(RowError::Cell { column: "status".to_string(), found: other.to_string(), expected: "ok or failed" })
            }
        }
    }
}

/// One row of runs.csv: which run, and how it ended.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRow {
    /// The run's id (`<base>-p<point>-r<replica>`); rows sort by it.
    pub run_id: String,
    /// The base's name.
    pub base: String,
    /// The varied keys' values, as cells, in [`Columns::varied`]' order.
    pub varied: Vec<String>,
    /// The replica.
    pub replica: usize,
    /// The run's derived seed.
    pub seed: u64,
    /// How it ended.
    pub outcome: Outcome,
}

/// A value as a runs.csv cell: numbers in shortest round-trip form, lists as JSON.
#[must_use]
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

impl RunRow {
    /// The row of a planned run.
    #[must_use]
    pub fn new(spec: &SweepSpec, run: &RunPlan, outcome: Outcome) -> Self {
        Self {
            run_id: run.id.clone(),
            base: spec.bases[run.base].name.clone(),
            varied: run.grid.iter().chain(&run.draws).map(cell).collect(),
            replica: run.replica,
            seed: run.seed,
            outcome,
        }
    }

    /// The row's cells, in [`Columns::header`]'s order.
    #[must_use]
    pub fn cells(&self) -> Vec<String> {
        let mut r = vec![self.run_id.clone(), self.base.clone()];
        r.extend(self.varied.iter().cloned());
        r.extend([self.replica.to_string(), self.seed.to_string()]);
        r.extend(self.outcome.cells());
        r
    }

    /// The row as one CSV line, with its newline.
    #[must_use]
    pub fn line(&self) -> Vec<u8> {
        csv_line(&self.cells())
    }

    /// Reads a row of `columns`.
    pub fn parse(columns: &Columns, cells: &[&str]) -> Result<Self, RowError> {
        if cells.len() != columns.len() {
            return Err(RowError::Cells { expected: columns.len(), found: cells.len() });
        }
        let v = 2 + columns.varied.len();
        Ok(Self {
            run_id: cells[0].to_string(),
            base: cells[1].to_string(),
            varied: cells[2..v].iter().map(|s| (*s).to_string()).collect(),
            replica: number("replica", cells[v])?,
            seed: number("seed", cells[v + 1])?,
            outcome: Outcome::parse(&cells[v + 2..])?,
        })
    }

    /// The point the row belongs to: its base, then its grid keys' cells.
    #[must_use]
    pub fn point(&self, columns: &Columns) -> Vec<String> {
        std::iter::once(&self.base).chain(&self.varied[..columns.grid]).cloned().collect()
    }
}

/// A whole-number cell.
fn number<T: std::str::FromStr>(column: &str, cell: &str) -> Result<T, RowError> {
    cell.parse().map_err(|_| RowError::Cell {
        column: column.to_string(),
        found: cell.to_string(),
        expected: "a whole number",
    })
}

/// Cells as one CSV line, with its newline.
#[must_use]
pub fn csv_line(cells: &[String]) -> Vec<u8> {
    let mut w = csv::WriterBuilder::new().from_writer(Vec::new());
    // Writing to memory cannot fail.
    let _ = w.write_record(cells);
    w.into_inner().unwrap_or_default()
}

/// A row or header that is not what SANS writes.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RowError {
    /// A header other than runs.csv's.
    #[error("not a runs.csv header: `{found}`")]
    Header {
        /// The header found.
        found: String,
    },
    /// A row with too many or too few cells.
    #[error("expected {expected} cells, found {found}")]
    Cells {
        /// The cells of a row.
        expected: usize,
        /// The cells found.
        found: usize,
    },
    /// A cell that does not read as its column's values.
    #[error("column `{column}`: expected {expected}, found `{found}`")]
    Cell {
        /// The column.
        column: String,
        /// The cell.
        found: String,
        /// What the column holds.
        expected: &'static str,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    fn columns() -> Columns {
        Columns { varied: vec!["swarm.count".to_string(), "swarm.start.center".to_string()], grid: 1 }
    }

    #[test]
    fn rows_read_back_as_written() {
        let metrics = Metrics {
            rise_time_s: Some(0.1 + 0.2),
            success: Some(true),
            collisions: 7,
            connected_at_end: Some(false),
            path_length_m: Some(1e-300),
            ..Metrics::default()
        };
        for outcome in [Outcome::done(&metrics), Outcome::failed("run failed:\nnon-finite position")] {
            let row = RunRow {
                run_id: "max-p0001-r002".to_string(),
                base: "max".to_string(),
                varied: vec!["20".to_string(), "[1.5,-2]".to_string()],
                replica: 2,
                seed: u64::MAX >> 1,
                outcome,
            };
            let cells = row.cells();
            assert_eq!(cells.len(), columns().len());
            let cells: Vec<&str> = cells.iter().map(String::as_str).collect();
            assert_eq!(RunRow::parse(&columns(), &cells).unwrap(), row);
            assert_eq!(row.point(&columns()), ["max", "20"]);
        }
        let cells = Outcome::done(&metrics).cells();
        assert_eq!(&cells[..3], ["ok", "", "0.30000000000000004"]);
        assert_eq!(cells[2 + 5], "true");
        assert_eq!(cells[2 + 7], "7");
        assert_eq!(Outcome::failed("a\nb").cells()[1], "a b");
    }

    #[test]
    fn headers_and_cells_that_are_not_sans_are_refused() {
        const CELLS: usize = 2 + Metrics::NAMES.len();
        let header = columns().header();
        assert_eq!(Columns::from_header(&header, 1).unwrap(), columns());
        assert!(Columns::from_header(&header[1..], 1).is_err());
        let mut renamed = header.clone();
        renamed[4] = "seeds".to_string();
        assert!(matches!(Columns::from_header(&renamed, 1), Err(RowError::Header { .. })));
        let mut cells: Vec<String> = Outcome::done(&Metrics::default()).cells();
        cells[2 + 7] = "1.5".to_string();
        let cells: Vec<&str> = cells.iter().map(String::as_str).collect();
        let err = Outcome::parse(&cells).unwrap_err().to_string();
        assert!(err.contains("`collisions`") && err.contains("a count"), "{err}");
        assert!(Outcome::parse(&["maybe"; CELLS]).is_err());
        assert!(matches!(Outcome::parse(&["ok"]), Err(RowError::Cells { expected: CELLS, found: 1 })));
    }
}
