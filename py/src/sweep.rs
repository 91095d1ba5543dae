//! `sans.Sweep`: a sweep file run here on all cores, or cut into tasks for any
//! `concurrent.futures`-like executor (dask.distributed, Ray) and joined back.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, OnceLock};

use pyo3::prelude::*;
use pyo3::types::PyDict;
use sans_config::Source;
use sans_engine::{FieldCache, Scenario};
use sans_sweep::execute::{finish_outputs, panic_message, run_failed, run_metrics};
use sans_sweep::output::runs_csv;
use sans_sweep::plan::scenario_of;
use sans_sweep::row::{Columns, Outcome, RunRow};
use sans_sweep::{SweepError, SweepOptions, SweepSpec, plan, run_sweep};

use crate::behavior::registry;
use crate::convert::to_toml;
use crate::errors::{self, ConfigError};
use crate::interrupt::interruptible;

/// One run as a task: `(plan index, base path, standalone scenario TOML, behaviour kinds)`.
type Task = (usize, String, Option<String>, Vec<String>);

/// A sweep file, read and checked as `sans sweep` reads it.
///
/// Examples
/// --------
/// >>> import sans
/// >>> sw = sans.Sweep.load("scenarios/avoid.toml", replicas=2)
/// >>> sw.runs
/// 30
#[pyclass(name = "Sweep", module = "sans", frozen)]
pub struct PySweep {
    spec: SweepSpec,
}

/// A sweep's error as Python's: a run's invalid scenario keeps the scenario's location
/// (`path`, `line`, `key` of the base file) under the sweep's message.
fn sweep_error(py: Python<'_>, e: &SweepError) -> PyErr {
    match e {
        SweepError::Config(c) => errors::config(py, c),
        SweepError::Interrupted { .. } => pyo3::exceptions::PyKeyboardInterrupt::new_err(e.to_string()),
        e if e.is_output() => errors::SweepError::new_err(e.to_string()),
        SweepError::Merge { .. } | SweepError::Row { .. } | SweepError::InUse { .. } => {
            errors::SweepError::new_err(e.to_string())
        }
        e => match e.scenario_error() {
            Some(s) => errors::scenario_with_message(py, s, e.to_string()),
            None => ConfigError::new_err(e.to_string()),
        },
    }
}

fn read_text(path: &Path) -> PyResult<String> {
    std::fs::read_to_string(path)
        .map_err(|e| errors::SweepError::new_err(format!("{}: cannot read: {e}", path.display())))
}

#[pymethods]
impl PySweep {
    /// Loads and checks a sweep file; `set` overrides keys of every base (as `--set`
    /// does) and `replicas` the runs per point (as `--replicas` does). Each run's
    /// scenario is checked, before any runs, by `run` or `tasks`.
    ///
    /// Raises
    /// ------
    /// ConfigError
    ///     The sweep file or a base file is malformed, with the file, line and key.
    #[staticmethod]
    #[pyo3(signature = (path, set = None, replicas = None))]
    fn load(py: Python<'_>, path: PathBuf, set: Option<&Bound<'_, PyDict>>, replicas: Option<usize>) -> PyResult<Self> {
        let mut spec = py.detach(|| SweepSpec::load(&path)).map_err(|e| sweep_error(py, &e))?;
        for (k, v) in set.into_iter().flat_map(PyDictMethods::iter) {
            let key: String = k.extract()?;
            let value = to_toml(&v, &key)?;
            spec.set_override(&key, value).map_err(|e| ConfigError::new_err(format!("set: {e}")))?;
        }
        if let Some(r) = replicas {
            spec.set_replicas(r).map_err(|e| ConfigError::new_err(format!("replicas: {e}")))?;
        }
        Ok(Self { spec })
    }

    /// `name`.
    #[getter]
    fn name(&self) -> String {
        self.spec.name.clone()
    }

    /// The number of runs.
    #[getter]
    fn runs(&self) -> usize {
        self.spec.bases.len() * self.spec.points() * self.spec.replicas
    }

    /// runs.csv's columns.
    #[getter]
    fn columns(&self) -> Vec<String> {
        Columns::of(&self.spec).header()
    }

    /// Runs every run here, on `jobs` threads (default all cores), into `out` (default a
    /// temporary folder) as `sans sweep --out` does; returns runs.csv's text. Stops on
    /// Ctrl-C; with `resume`, a later call carries on from the finished rows in `out`.
    #[pyo3(signature = (out = None, jobs = None, resume = false))]
    fn run(&self, py: Python<'_>, out: Option<PathBuf>, jobs: Option<usize>, resume: bool) -> PyResult<String> {
        let temp = match out {
            Some(_) => None,
            None => Some(tempfile::tempdir().map_err(|e| errors::SweepError::new_err(e.to_string()))?),
        };
        let dir = out.unwrap_or_else(|| temp.as_ref().map(|t| t.path().to_path_buf()).unwrap_or_default());
        let stop = Arc::new(AtomicBool::new(false));
        let options = SweepOptions { out: dir.clone(), jobs, resume, shard: None, stop: Some(Arc::clone(&stop)) };
        let spec = self.spec.clone();
        let registry = registry();
        let outcome = interruptible(py, &stop, move || run_sweep(&spec, &registry, &options, &()))?;
        outcome.map_err(|e| sweep_error(py, &e))?;
        read_text(&dir.join("runs.csv"))
    }

    /// The runs as self-contained tasks, in plan order: `(index, path, scenario_toml,
    /// kinds)`, where `scenario_toml` is the run's scenario as a standalone file (its
    /// overrides and seed applied, its field path absolute), `path` names it in errors
    /// and `kinds` are its behaviours' kinds (which Python behaviours it needs). A run
    /// whose overrides make it invalid has `scenario_toml` `None`: it is a failed row,
    /// which `finish` writes when given `None` for it. A sweep with no valid run is
    /// refused (`ConfigError`), as `run` refuses it.
    fn tasks(&self, py: Python<'_>) -> PyResult<Vec<Task>> {
        let registry = registry();
        let fields = FieldCache::default();
        let spec = &self.spec;
        py.detach(|| {
            let runs = plan(spec);
            let mut first_error = None;
            let tasks: Vec<Task> = runs
                .iter()
                .map(|run| {
                    let path = spec.bases[run.base].path.display().to_string();
                    match scenario_of(spec, run, &registry, &fields) {
                        Ok(scenario) => {
                            let kinds = scenario.behaviors.iter().map(|b| b.kind.clone()).collect();
                            (run.index, path, Some(scenario.to_standalone_toml()), kinds)
                        }
                        Err(e) => {
                            first_error.get_or_insert(e);
                            (run.index, path, None, Vec::new())
                        }
                    }
                })
                .collect();
            match first_error {
                Some(e) if tasks.iter().all(|t| t.2.is_none()) => Err(e),
                _ => Ok(tasks),
            }
        })
        .map_err(|e| sweep_error(py, &e))
    }

    /// Joins the tasks' results (`run_task`'s cells, in plan order; `None` for a task
    /// without a scenario, whose failure is written as a local sweep writes it) into
    /// runs.csv's text; with `out`, also writes runs.csv, summary.csv and the plots there.
    #[pyo3(signature = (results, out = None))]
    fn finish(&self, py: Python<'_>, results: Vec<Option<Vec<String>>>, out: Option<PathBuf>) -> PyResult<String> {
        let runs = plan(&self.spec);
        let (registry, fields) = (registry(), FieldCache::default());
        if results.len() != runs.len() {
            return Err(errors::SweepError::new_err(format!(
                "finish: expected {} results (one per run), found {}",
                runs.len(),
                results.len()
            )));
        }
        let mut rows = Vec::with_capacity(runs.len());
        for (run, cells) in runs.iter().zip(results) {
            let outcome = match cells {
                Some(cells) => {
                    let cells: Vec<&str> = cells.iter().map(String::as_str).collect();
                    Outcome::parse(&cells).map_err(|e| {
                        errors::SweepError::new_err(format!("finish: the result of run {}: {e}", run.id))
                    })?
                }
                None => Outcome::failed(
                    scenario_of(&self.spec, run, &registry, &fields)
                        .map_or_else(|e| e.to_string(), |_| "no result was given for this run".to_string()),
                ),
            };
            rows.push(RunRow::new(&self.spec, run, outcome));
        }
        let columns = Columns::of(&self.spec);
        if let Some(dir) = out {
            std::fs::create_dir_all(&dir)
                .map_err(|e| errors::SweepError::new_err(format!("{}: {e}", dir.display())))?;
            py.detach(|| finish_outputs(&dir, &columns, &mut rows)).map_err(|e| sweep_error(py, &e))?;
        }
        Ok(String::from_utf8_lossy(&runs_csv(&columns, &mut rows)).into_owned())
    }

    fn __repr__(&self) -> String {
        format!("Sweep({:?}, runs={})", self.spec.name, self.runs())
    }
}

/// Fields a worker process has loaded, shared by its tasks.
fn worker_fields() -> &'static FieldCache {
    static FIELDS: OnceLock<FieldCache> = OnceLock::new();
    FIELDS.get_or_init(FieldCache::default)
}

/// Runs one task of `Sweep.tasks()`: the cells runs.csv gives its result (`status`,
/// `error`, the metrics), exactly as a local sweep's row has them.
#[pyfunction]
pub fn run_task(py: Python<'_>, path: PathBuf, scenario_toml: String) -> Vec<String> {
    let registry = registry();
    py.detach(|| {
        let go = || -> Outcome {
            let source = Source::from_text(path.clone(), scenario_toml);
            let scenario = match source.table() {
                Ok(table) => Scenario::from_table_cached(source, &table, &registry, worker_fields()),
                Err(e) => return Outcome::failed(e),
            };
            match scenario.map(|s| run_metrics(&s, None)) {
                Ok(Ok(Some(metrics))) => Outcome::done(&metrics),
                Ok(Ok(None)) => Outcome::failed("interrupted"),
                Ok(Err(e)) => run_failed(&e),
                Err(e) => Outcome::failed(e),
            }
        };
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(go))
            .unwrap_or_else(|payload| Outcome::failed(panic_message(payload.as_ref())))
            .cells()
    })
}
