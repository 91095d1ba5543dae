//! The folders the studio may touch: the project it was started in and the folders it
//! was given. A path from the page is resolved against the project, its links followed,
//! and refused unless it lands inside one of them.

use std::path::{Path, PathBuf};

/// How deep the listing looks below each folder.
const LIST_DEPTH: usize = 5;
/// The most entries the listing returns.
const LIST_MAX: usize = 2000;

/// The allowed folders, canonical.
#[derive(Debug, Clone)]
pub struct Roots {
    project: PathBuf,
    others: Vec<PathBuf>,
}

/// A file or folder the page can open.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Entry {
    /// Its path, relative to the project where it is inside it.
    pub path: String,
    /// `scenario`, `sweep` (a sweep file), `run` (a run folder) or `sweep_dir`.
    pub kind: &'static str,
}

impl Roots {
    /// The project folder and the folders (or files) given; each must exist. A file
    /// given allows that file alone, not its folder.
    pub fn new(project: &Path, given: &[PathBuf]) -> Result<Roots, String> {
        let canon = |p: &Path| std::fs::canonicalize(p).map_err(|e| format!("{}: {e}", p.display()));
        let project = canon(project)?;
        let mut others = Vec::new();
        for g in given {
            let g = canon(g)?;
            if !g.starts_with(&project) && !others.contains(&g) {
                others.push(g);
            }
        }
        Ok(Roots { project, others })
    }

    /// The project folder.
    #[must_use]
    pub fn project(&self) -> &Path {
        &self.project
    }

    fn inside(&self, p: &Path) -> bool {
        p.starts_with(&self.project) || self.others.iter().any(|o| p.starts_with(o))
    }

    /// An existing file or folder the page names, resolved and checked.
    pub fn existing(&self, written: &str) -> Result<PathBuf, String> {
        let joined = self.project.join(written);
        let real = std::fs::canonicalize(&joined).map_err(|e| format!("{written}: {e}"))?;
        if self.inside(&real) {
            Ok(real)
        } else {
            Err(format!("{written}: outside the project and the folders the studio was given"))
        }
    }

    /// The file `name` in the allowed folder `dir`, its links followed and checked (a
    /// link in a run folder to a file elsewhere is refused).
    pub fn file_in(&self, dir: &Path, name: &str) -> Result<PathBuf, String> {
        let path = dir.join(name);
        let real = std::fs::canonicalize(&path).map_err(|e| format!("{}: {e}", self.shown(&path)))?;
        if self.inside(&real) {
            Ok(real)
        } else {
            Err(format!("{}: outside the project and the folders the studio was given", self.shown(&path)))
        }
    }

    /// A file to write: its folder must exist inside the roots, its name a plain
    /// `.toml` name, and no part of it hidden (`.cargo/config.toml`).
    pub fn writable(&self, written: &str) -> Result<PathBuf, String> {
        let path = Path::new(written);
        let name =
            path.file_name().and_then(|n| n.to_str()).ok_or_else(|| format!("{written}: expected a file name"))?;
        if !Path::new(name).extension().is_some_and(|e| e.eq_ignore_ascii_case("toml")) {
            return Err(format!("{written}: expected a .toml file name"));
        }
        if path
            .components()
            .any(|c| c.as_os_str().to_string_lossy().starts_with('.') && c.as_os_str() != ".." && c.as_os_str() != ".")
        {
            return Err(format!("{written}: the studio writes no hidden file or folder"));
        }
        let parent = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        let dir =
            std::fs::canonicalize(self.project.join(parent)).map_err(|e| format!("{written}: its folder: {e}"))?;
        let target = dir.join(name);
        if !self.inside(&dir) {
            return Err(format!("{written}: outside the project and the folders the studio was given"));
        }
        // The folder as its links lead: a link to a hidden folder is one.
        let below = std::iter::once(&self.project).chain(&self.others).find_map(|r| dir.strip_prefix(r).ok());
        if below.is_some_and(|b| b.components().any(|c| c.as_os_str().to_string_lossy().starts_with('.'))) {
            return Err(format!("{written}: the studio writes no hidden file or folder"));
        }
        if let Ok(meta) = std::fs::symlink_metadata(&target)
            && meta.file_type().is_symlink()
        {
            return Err(format!("{written}: a link; the studio writes only plain files"));
        }
        Ok(target)
    }

    /// How the page shows `p`: relative to the project where it is inside it.
    #[must_use]
    pub fn shown(&self, p: &Path) -> String {
        p.strip_prefix(&self.project).map_or_else(|_| p.display().to_string(), |r| r.display().to_string())
    }

    /// The scenarios, sweep files, run folders and sweep folders in the roots.
    #[must_use]
    pub fn list(&self) -> Vec<Entry> {
        let mut out = Vec::new();
        for root in std::iter::once(&self.project).chain(&self.others) {
            if root.is_file() {
                if let Some(kind) = toml_kind(root) {
                    out.push(Entry { path: self.shown(root), kind });
                }
            } else {
                self.walk(root, 0, &mut out);
            }
        }
        out.sort_by(|a, b| a.path.cmp(&b.path));
        out.dedup();
        out
    }

    fn walk(&self, dir: &Path, depth: usize, out: &mut Vec<Entry>) {
        if depth > LIST_DEPTH || out.len() >= LIST_MAX {
            return;
        }
        let Ok(read) = std::fs::read_dir(dir) else { return };
        let mut entries: Vec<_> = read.filter_map(Result::ok).collect();
        // Outputs last: a project with thousands of runs still lists its scenarios.
        entries.sort_by_key(|e| (e.file_name() == "out", e.file_name()));
        for e in entries {
            let name = e.file_name();
            let name = name.to_string_lossy();
            if name.starts_with('.') || ["target", "node_modules", "__pycache__"].contains(&name.as_ref()) {
                continue;
            }
            let path = e.path();
            let Ok(kind) = e.file_type() else { continue };
            if kind.is_dir() {
                if path.join("summary.csv").is_file() {
                    out.push(Entry { path: self.shown(&path), kind: "sweep_dir" });
                } else if path.join("scenario.toml").is_file()
                    && (path.join("samples.csv").is_file() || path.join("run.mcap").is_file())
                {
                    out.push(Entry { path: self.shown(&path), kind: "run" });
                }
                self.walk(&path, depth + 1, out);
            } else if kind.is_file()
                && path.extension().is_some_and(|e| e == "toml")
                && name != "Cargo.toml"
                && let Some(kind) = toml_kind(&path)
            {
                out.push(Entry { path: self.shown(&path), kind });
            }
            if out.len() >= LIST_MAX {
                return;
            }
        }
    }
}

/// A TOML file's kind: a sweep file has `[sweep]`, a scenario `[swarm]`; anything else
/// (fields, manifests) is not listed.
fn toml_kind(path: &Path) -> Option<&'static str> {
    let text = std::fs::read_to_string(path).ok()?;
    let table: toml::Table = text.parse().ok()?;
    if table.contains_key("sweep") {
        Some("sweep")
    } else if table.contains_key("swarm") {
        Some("scenario")
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_outside_the_roots_are_refused() {
        let project = tempfile::tempdir().unwrap();
        let outside = tempfile::tempdir().unwrap();
        std::fs::write(project.path().join("a.toml"), "[swarm]\ncount = 1\n").unwrap();
        std::fs::write(outside.path().join("secret.toml"), "x = 1\n").unwrap();
        let roots = Roots::new(project.path(), &[]).unwrap();
        assert!(roots.existing("a.toml").is_ok());
        let secret = outside.path().join("secret.toml");
        assert!(roots.existing(&secret.display().to_string()).is_err(), "an absolute path outside");
        let up = format!("../{}/secret.toml", outside.path().file_name().unwrap().to_string_lossy());
        assert!(roots.existing(&up).is_err(), "a relative path climbing out");
        assert!(roots.writable("b.toml").is_ok());
        assert!(roots.writable("b.txt").is_err(), "only TOML files are written");
        assert!(roots.writable(&secret.display().to_string()).is_err());
        let given = Roots::new(project.path(), &[outside.path().to_path_buf()]).unwrap();
        assert!(given.existing(&secret.display().to_string()).is_ok(), "a folder given on the command line");
        assert_eq!(roots.list(), vec![Entry { path: "a.toml".to_string(), kind: "scenario" }]);
    }
}
