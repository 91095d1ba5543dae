//! `sans merge`: shard outputs into the runs.csv and summary.csv one machine would write.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::SweepError;
use crate::execute::{JOURNAL, MANIFEST, finish_outputs};

/// Merges shard folders into `out`; every shard must come from the same sweep, and
/// together they must hold every run exactly once.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<Vec<PathBuf>, SweepError> {
    let mut fingerprint: Option<String> = None;
    let mut total = 0usize;
    let mut grid_keys = 0usize;
    let mut header: Option<Vec<String>> = None;
    let mut rows: BTreeMap<String, Vec<String>> = BTreeMap::new();
    for d in dirs {
        let mpath = d.join(MANIFEST);
        let m = std::fs::read_to_string(&mpath)
            .map_err(|e| SweepError::Input(format!("{}: not a sweep folder ({e})", d.display())))?;
        let m: serde_json::Value = serde_json::from_str(&m)
            .map_err(|e| SweepError::Input(format!("{}: not a sweep manifest ({e})", mpath.display())))?;
        let fp = m["fingerprint"].as_str().unwrap_or_default().to_string();
        match &fingerprint {
            None => fingerprint = Some(fp),
            Some(f) if *f != fp => {
                return Err(SweepError::Input(format!(
                    "{} comes from another sweep than {}",
                    d.display(),
                    dirs[0].display()
                )));
            }
            Some(_) => {}
        }
        total = m["total_runs"].as_u64().unwrap_or(0) as usize;
        grid_keys = m["grid_keys"].as_array().map_or(0, Vec::len);
        let runs = d.join("runs.csv");
        let source = if runs.exists() { runs } else { d.join(JOURNAL) };
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(source.ends_with("runs.csv"))
            .from_path(&source)
            .map_err(|e| SweepError::output(&source, e))?;
        let h: Vec<String> =
            reader.headers().map_err(|e| SweepError::output(&source, e))?.iter().map(str::to_string).collect();
        match &header {
            None => header = Some(h),
            Some(x) if *x != h => {
                return Err(SweepError::Input(format!(
                    "{}: its columns differ from {}",
                    source.display(),
                    dirs[0].display()
                )));
            }
            Some(_) => {}
        }
        for rec in reader.records() {
            let cells: Vec<String> =
                rec.map_err(|e| SweepError::output(&source, e))?.iter().map(str::to_string).collect();
            if let Some(old) = rows.insert(cells[0].clone(), cells.clone())
                && old != cells
            {
                return Err(SweepError::Input(format!("run {} differs between shards", cells[0])));
            }
        }
    }
    let header = header.ok_or_else(|| SweepError::Input("nothing to merge".to_string()))?;
    if rows.len() != total {
        return Err(SweepError::Input(format!(
            "the shards hold {} of the sweep's {total} runs: merge them all",
            rows.len()
        )));
    }
    std::fs::create_dir_all(out).map_err(|e| SweepError::output(out, e))?;
    let mut rows: Vec<Vec<String>> = rows.into_values().collect();
    finish_outputs(out, &header, grid_keys, &mut rows)
}
