//! `sans merge`: shard outputs into the runs.csv and summary.csv one machine would write.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::SweepError;
use crate::error::MergeProblem;
use crate::execute::{JOURNAL, Manifest, finish_outputs};
use crate::row::{Columns, RunRow};

/// Merges shard folders into `out`; every shard must come from the same sweep, and
/// together they must hold every run exactly once.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<Vec<PathBuf>, SweepError> {
    let problem = |folder: &Path, problem| SweepError::Merge { folder: folder.to_path_buf(), problem };
    let first = dirs.first().ok_or_else(|| problem(out, MergeProblem::Nothing))?;
    let manifest = Manifest::read(first).map_err(|p| problem(first, p))?;
    let columns = manifest.columns();
    let mut rows: BTreeMap<String, RunRow> = BTreeMap::new();
    for d in dirs {
        let m = Manifest::read(d).map_err(|p| problem(d, p))?;
        if m.fingerprint != manifest.fingerprint || m.columns() != columns {
            return Err(problem(d, MergeProblem::OtherSweep { first: first.clone() }));
        }
        // A finished shard has runs.csv; one stopped early has only its journal.
        let runs = d.join("runs.csv");
        let finished = runs.exists();
        let source = if finished { runs } else { d.join(JOURNAL) };
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(false)
            .from_path(&source)
            .map_err(|e| SweepError::output(&source, e))?;
        let row_error = |line: u64, error| SweepError::Row { path: source.clone(), line, source: error };
        let mut records = reader.records();
        if finished {
            let header = records.next().transpose().map_err(|e| SweepError::output(&source, e))?.unwrap_or_default();
            let header: Vec<String> = header.iter().map(str::to_string).collect();
            if Columns::from_header(&header, columns.grid).map_err(|e| row_error(1, e))? != columns {
                return Err(problem(&source, MergeProblem::OtherSweep { first: first.clone() }));
            }
        }
        for rec in records {
            let rec = rec.map_err(|e| SweepError::output(&source, e))?;
            let line = rec.position().map_or(0, csv::Position::line);
            let cells: Vec<&str> = rec.iter().collect();
            let row = RunRow::parse(&columns, &cells).map_err(|e| row_error(line, e))?;
            if let Some(old) = rows.insert(row.run_id.clone(), row.clone())
                && old != row
            {
                return Err(problem(d, MergeProblem::RunDiffers(row.run_id)));
            }
        }
    }
    if rows.len() != manifest.total_runs {
        return Err(problem(first, MergeProblem::Incomplete { found: rows.len(), total: manifest.total_runs }));
    }
    std::fs::create_dir_all(out).map_err(|e| SweepError::output(out, e))?;
    let mut rows: Vec<RunRow> = rows.into_values().collect();
    finish_outputs(out, &columns, &mut rows)
}
