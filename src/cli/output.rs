//! Output folders and the metrics table.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use sans::Metrics;
use sans::metrics::Value;

use super::Failure;

/// `out/<name>-<YYYYmmdd-HHMMSS>/`, with `-2`, `-3`... when that exists already, so
/// running a command twice never fails.
pub fn default_dir(name: &str) -> PathBuf {
    let now = time::OffsetDateTime::now_local().unwrap_or_else(|_| time::OffsetDateTime::now_utc());
    let stamp = now
        .format(time::macros::format_description!("[year][month][day]-[hour][minute][second]"))
        .unwrap_or_else(|_| "run".to_string());
    let safe: String =
        name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '_' }).collect();
    let base = PathBuf::from("out").join(format!("{safe}-{stamp}"));
    let mut dir = base.clone();
    let mut n = 2;
    while dir.exists() {
        dir = PathBuf::from(format!("{}-{n}", base.display()));
        n += 1;
    }
    dir
}

/// `--out` names a folder: one that is a file (or a device) is refused, `--force` or
/// not, and never replaced.
pub fn not_a_file(d: &Path) -> Result<(), Failure> {
    if d.exists() && !d.is_dir() {
        return Err(Failure::Input(format!(
            "--out {}: expected a folder, found a file (or a device): name a folder to write the outputs in",
            d.display()
        )));
    }
    Ok(())
}

/// Makes the output folder: an explicit one that exists and is not empty is refused
/// unless `force`, which replaces it.
pub fn prepare(explicit: Option<&Path>, name: &str, force: bool) -> Result<PathBuf, Failure> {
    let dir = match explicit {
        Some(d) => {
            not_a_file(d)?;
            let used = d.exists() && std::fs::read_dir(d).map_or(true, |mut it| it.next().is_some());
            if used {
                if !force {
                    return Err(Failure::Input(format!(
                        "output folder {} exists and is not empty; pass --force to replace it",
                        d.display()
                    )));
                }
                if sans::sweep::execute::folder_in_use(d) {
                    return Err(Failure::Input(format!(
                        "output folder {} is in use by a sweep that is running: --force does not replace it",
                        d.display()
                    )));
                }
                std::fs::remove_dir_all(d)
                    .map_err(|e| Failure::Input(format!("cannot replace {}: {e}", d.display())))?;
            }
            d.to_path_buf()
        }
        None => default_dir(name),
    };
    std::fs::create_dir_all(&dir)
        .map_err(|e| Failure::Input(format!("cannot create output folder {}: {e}", dir.display())))?;
    Ok(dir)
}

/// The metrics as an aligned two-column table.
pub fn metrics_table(m: &Metrics) -> String {
    let mut out = String::new();
    let width = Metrics::NAMES.iter().map(|n| n.len()).max().unwrap_or(0);
    let _ = writeln!(out, "{:<width$}  value", "metric");
    let _ = writeln!(out, "{:-<width$}  {:-<12}", "", "");
    for (name, v) in m.entries() {
        let text = match v {
            Value::Number(None) | Value::Flag(None) => "-".to_string(),
            Value::Flag(Some(b)) => if b { "yes" } else { "no" }.to_string(),
            Value::Count(n) => format!("{n}"),
            Value::Number(Some(x)) => format!("{x:.4}"),
        };
        let _ = writeln!(out, "{name:<width$}  {text}");
    }
    out
}
