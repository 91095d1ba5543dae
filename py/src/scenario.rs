//! `sans.Scenario`: a checked run description (a `scenarios/*.toml` file or a dict).

use std::path::PathBuf;
use std::sync::Arc;

use pyo3::prelude::*;
use pyo3::types::PyDict;
use sans_config::Source;
use sans_engine::Scenario;

use crate::behavior::registry;
use crate::convert::{dict_of, table_of, to_toml};
use crate::errors::{self, ConfigError};
use crate::field::PyField;

/// A scenario, read and checked exactly as `sans run` reads it.
///
/// Examples
/// --------
/// >>> import sans
/// >>> s = sans.Scenario.load("scenarios/find_max_source.toml")
/// >>> s.count, s.steps
/// (5, 3000)
/// >>> s.replace(**{"swarm.count": 10}).count
/// 10
#[pyclass(name = "Scenario", module = "sans", frozen)]
pub struct PyScenario {
    pub inner: Arc<Scenario>,
}

impl PyScenario {
    /// A scenario from a path or a `Scenario` object.
    pub fn from_any(py: Python<'_>, obj: &Bound<'_, PyAny>) -> PyResult<Arc<Scenario>> {
        if let Ok(s) = obj.cast::<PyScenario>() {
            return Ok(Arc::clone(&s.get().inner));
        }
        let path: PathBuf = obj.extract().map_err(|_| {
            pyo3::exceptions::PyTypeError::new_err("expected a sans.Scenario or the path of a scenario file")
        })?;
        Ok(Self::load(py, path)?.inner)
    }
}

fn checked(py: Python<'_>, source: Source, table: &toml::Table) -> PyResult<PyScenario> {
    checked_overrides(py, source, table, &[])
}

/// [`checked`], where `added` are the keys overrides added to the file's: one the
/// scenario does not know is the override's error (the base "has no key" of that name).
fn checked_overrides(py: Python<'_>, source: Source, table: &toml::Table, added: &[&str]) -> PyResult<PyScenario> {
    let registry = registry();
    let path = source.path().display().to_string();
    let scenario = py.detach(|| Scenario::from_table(source, table, &registry)).map_err(|e| {
        let Some(m) = sans_sweep::plan::unknown_override(&e, added) else { return errors::scenario(py, &e) };
        let err = ConfigError::new_err(format!("{path}: {m}"));
        if let sans_sweep::plan::OverrideError::NoKey { key, .. } = &m {
            let _ = err.value(py).setattr("key", key.clone());
        }
        err
    })?;
    Ok(PyScenario { inner: Arc::new(scenario) })
}

#[pymethods]
impl PyScenario {
    /// Loads and checks a scenario file.
    ///
    /// Raises
    /// ------
    /// ConfigError
    ///     The file is malformed or a value is out of range: the message names the
    ///     file, line, key and what was expected, as the CLI's does.
    /// FieldError
    ///     The field it names is missing or corrupt.
    #[staticmethod]
    pub fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let source = Source::read(&path).map_err(|e| errors::config(py, &e))?;
        let table = source.table().map_err(|e| errors::config(py, &e))?;
        checked(py, source, &table)
    }

    /// A scenario from a dict laid out as the TOML file is (`{"name": ..., "swarm":
    /// {...}, "behavior": [{...}, ...]}`); relative paths are taken from `base_dir`
    /// (default: the working directory).
    ///
    /// Examples
    /// --------
    /// >>> d = sans.Scenario.load("scenarios/goto.toml").to_dict()
    /// >>> d["swarm"]["count"] = 2
    /// >>> sans.Scenario.from_dict(d).count
    /// 2
    #[staticmethod]
    #[pyo3(signature = (d, base_dir = None))]
    fn from_dict(py: Python<'_>, d: &Bound<'_, PyDict>, base_dir: Option<PathBuf>) -> PyResult<Self> {
        let table = table_of(d, "")?;
        let dir = match base_dir {
            Some(dir) => dir,
            None => std::env::current_dir().unwrap_or_else(|_| PathBuf::from(".")),
        };
        let text = toml::to_string(&table).map_err(|e| ConfigError::new_err(format!("<dict>: {e}")))?;
        let source = Source::from_text(dir.join("<dict>"), text);
        let table = source.table().map_err(|e| errors::config(py, &e))?;
        checked(py, source, &table)
    }

    /// A copy with dotted keys replaced (`swarm.count`, `behavior[1].buffer`, `seed`),
    /// checked again; errors point at the original file's lines.
    ///
    /// Examples
    /// --------
    /// >>> s = sans.Scenario.load("scenarios/goto.toml")
    /// >>> s.replace(**{"swarm.speed_mps": 2.5}).to_dict()["swarm"]["speed_mps"]
    /// 2.5
    /// >>> s.replace(**{"swarm.cuont": 3})
    /// Traceback (most recent call last):
    /// ...
    /// sans.ConfigError: ...the base scenario has no key `swarm.cuont`; did you mean `count`?...
    #[pyo3(signature = (**overrides))]
    fn replace(&self, py: Python<'_>, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let mut table = self.inner.table.clone();
        let path = self.inner.source.path().display().to_string();
        let mut added = Vec::new();
        for (k, v) in overrides.into_iter().flat_map(PyDictMethods::iter) {
            let key: String = k.extract()?;
            let value = to_toml(&v, &key)?;
            if !key.contains(['.', '[']) && !table.contains_key(&key) {
                table.insert(key, value);
                continue;
            }
            if sans_sweep::plan::set_key(&mut table, &key, value).map_err(|m| {
                let err = ConfigError::new_err(format!("{path}: {m}"));
                let _ = err.value(py).setattr("key", key.clone());
                err
            })? {
                added.push(key);
            }
        }
        let added: Vec<&str> = added.iter().map(String::as_str).collect();
        checked_overrides(py, self.inner.source.clone(), &table, &added)
    }

    /// The scenario as testbed mode runs it: `dt_s = 1 / rate` and `testbed.rate_hz =
    /// rate`, the rate `rate_hz` or else the `[testbed]` table's; `duration_s` replaced
    /// when given (what `sans drive` runs).
    ///
    /// Raises
    /// ------
    /// ConfigError
    ///     The rate or duration is out of range.
    #[pyo3(signature = (rate_hz = None, duration_s = None))]
    fn at_control_rate(&self, py: Python<'_>, rate_hz: Option<f64>, duration_s: Option<f64>) -> PyResult<Self> {
        let registry = registry();
        let scenario = py
            .detach(|| self.inner.at_control_rate(rate_hz, duration_s, &registry))
            .map_err(|e| errors::scenario(py, &e))?;
        Ok(PyScenario { inner: Arc::new(scenario) })
    }

    /// The scenario as a dict (the file's layout, with every override applied).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        dict_of(py, &self.inner.table)
    }

    /// The scenario as a TOML file that stands alone (its field path made absolute):
    /// `sans run` on it repeats this run.
    fn to_toml(&self) -> String {
        self.inner.to_standalone_toml()
    }

    /// `name`.
    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    /// `seed`.
    #[getter]
    fn seed(&self) -> u64 {
        self.inner.seed
    }

    /// `N`, the number of robots.
    #[getter]
    fn count(&self) -> usize {
        self.inner.swarm.count
    }

    /// `T_sim`, seconds.
    #[getter]
    fn duration_s(&self) -> f64 {
        self.inner.duration_s
    }

    /// `dt`, seconds.
    #[getter]
    fn dt_s(&self) -> f64 {
        self.inner.dt_s
    }

    /// `K`, the number of steps (a run has `K + 1` samples).
    #[getter]
    fn steps(&self) -> usize {
        self.inner.steps()
    }

    /// The behaviour kinds, in the order they are summed.
    #[getter]
    fn behaviors(&self) -> Vec<String> {
        self.inner.behaviors.iter().map(|b| b.kind.clone()).collect()
    }

    /// Every behaviour kind: the scenario's own, then each mission phase's.
    #[getter]
    fn all_behaviors(&self) -> Vec<String> {
        self.inner.all_behaviors().map(|b| b.kind.clone()).collect()
    }

    /// A mission's phase names, in file order (docs/missions.md); empty otherwise.
    #[getter]
    fn phases(&self) -> Vec<String> {
        self.inner.mission.phases.iter().map(|p| p.name.clone()).collect()
    }

    /// The file it was read from.
    #[getter]
    fn path(&self) -> String {
        self.inner.source.path().display().to_string()
    }

    /// The contour the first `contour` behaviour seeks, `(value, buffer)`, or `None`.
    #[getter]
    fn contour_goal(&self) -> Option<(f64, f64)> {
        self.inner.contour_goal()
    }

    /// The field it runs on.
    #[getter]
    fn field(&self) -> PyField {
        PyField { field: Arc::clone(&self.inner.field), path: self.inner.field_path.clone() }
    }

    fn __repr__(&self) -> String {
        format!("Scenario({:?}, robots={}, steps={})", self.inner.name, self.inner.swarm.count, self.inner.steps())
    }
}
