//! Runs from Python: every sample as numpy arrays, or an MCAP recording.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use numpy::IntoPyArray;
use numpy::ndarray::{Array1, Array2, Array3};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use sans_metrics::Metrics;
use sans_record::{McapRecorder, TraceRecorder};
use sans_run::{RunError as SansRunError, RunOptions};

use crate::behavior::{panic_error, run_error};
use crate::errors::RunError;
use crate::interrupt::interruptible;
use crate::scenario::PyScenario;

/// A run's outcome on the worker thread: the run's error, or a caught panic.
type Outcome<T> = Result<Result<T, SansRunError>, Box<dyn std::any::Any + Send>>;

/// Runs `go` on a worker thread, stopping on Ctrl-C; errors become Python's.
fn guarded<T: Send + 'static>(
    py: Python<'_>,
    go: impl FnOnce(&AtomicBool) -> Result<T, SansRunError> + Send + 'static,
) -> PyResult<T> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    let outcome: Outcome<T> =
        interruptible(py, &stop, move || std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| go(&flag))))?;
    match outcome {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(run_error(py, &e)),
        Err(payload) => Err(panic_error(payload.as_ref())),
    }
}

/// The metrics as a dict: floats, bools, an int for `collisions`, `None` where undefined.
pub fn metrics_dict<'py>(py: Python<'py>, m: &Metrics) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, value) in m.entries() {
        match value {
            sans_metrics::Value::Number(x) => d.set_item(name, x)?,
            sans_metrics::Value::Flag(b) => d.set_item(name, b)?,
            sans_metrics::Value::Count(n) => d.set_item(name, n)?,
        }
    }
    debug_assert_eq!(d.len(), Metrics::NAMES.len());
    Ok(d)
}

/// Runs a scenario keeping every `every`-th sample: a dict of numpy arrays `t` [S],
/// `positions` [S, N, 2], `heading`, `values`, `bearing` [S, N], and `metrics`.
/// `sans.run` wraps it in a `Run`.
#[pyfunction]
#[pyo3(signature = (scenario, every = 1))]
pub fn run_arrays<'py>(py: Python<'py>, scenario: &Bound<'py, PyAny>, every: usize) -> PyResult<Bound<'py, PyDict>> {
    if every == 0 {
        return Err(PyValueError::new_err("every: expected a whole number of at least 1"));
    }
    let scenario = PyScenario::from_any(py, scenario)?;
    let robots = scenario.swarm.count;
    let s = Arc::clone(&scenario);
    let (trace, metrics) = guarded(py, move |stop| {
        let mut recorder = TraceRecorder::new(every);
        let out = sans_run::run(&s, RunOptions::new().stop(Some(stop)).observer(&mut recorder))?;
        Ok((recorder.trace, out.metrics))
    })?;
    let (samples, n) = (trace.samples(), robots);
    let shape_err = |e: numpy::ndarray::ShapeError| RunError::new_err(e.to_string());
    let d = PyDict::new(py);
    let flat = |rows: Vec<Vec<f64>>| Array2::from_shape_vec((samples, n), rows.concat()).map_err(shape_err);
    let positions: Vec<f64> = trace.positions.concat().into_flattened();
    d.set_item("t", Array1::from_vec(trace.times).into_pyarray(py))?;
    d.set_item("positions", Array3::from_shape_vec((samples, n, 2), positions).map_err(shape_err)?.into_pyarray(py))?;
    d.set_item("heading", flat(trace.headings)?.into_pyarray(py))?;
    d.set_item("values", flat(trace.values)?.into_pyarray(py))?;
    d.set_item("bearing", flat(trace.bearings)?.into_pyarray(py))?;
    d.set_item("readings", flat(trace.readings)?.into_pyarray(py))?;
    let working = Array2::from_shape_vec((samples, n), trace.working.concat()).map_err(shape_err)?;
    d.set_item("working", working.into_pyarray(py))?;
    if !scenario.mission.is_empty() {
        let phases: Vec<i64> = trace.phases.iter().map(|&p| p as i64).collect();
        d.set_item("phase", Array1::from_vec(phases).into_pyarray(py))?;
        let name = |p: usize| scenario.mission.phases[p].name.clone();
        let changes = PyList::empty(py);
        for c in &trace.changes {
            let change = PyDict::new(py);
            change.set_item("t_s", c.time_s)?;
            change.set_item("from", name(c.from))?;
            change.set_item("to", name(c.to))?;
            change.set_item("mark", c.mark.map(|m| (m[0], m[1])))?;
            changes.append(change)?;
        }
        d.set_item("changes", changes)?;
    }
    d.set_item("metrics", metrics_dict(py, &metrics)?)?;
    Ok(d)
}

/// Runs a scenario again into an MCAP file at `path` (the same file `sans run` writes
/// as `run.mcap` with `--record every=<every>`), returning its metrics.
#[pyfunction]
#[pyo3(signature = (scenario, path, every = 1))]
pub fn write_mcap<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
    path: PathBuf,
    every: usize,
) -> PyResult<Bound<'py, PyDict>> {
    if every == 0 {
        return Err(PyValueError::new_err("every: expected a whole number of at least 1"));
    }
    let scenario = PyScenario::from_any(py, scenario)?;
    let s = Arc::clone(&scenario);
    let result = guarded(py, move |stop| {
        let mut mcap = match McapRecorder::create(&sans_record::files::partial(&path), &*s, every) {
            Ok(m) => m,
            Err(e) => return Ok(Err(e.to_string())),
        };
        let metrics = sans_run::run(&s, RunOptions::new().stop(Some(stop)).observer(&mut mcap))?.metrics;
        let written =
            mcap.finish(&metrics).and_then(|()| sans_record::files::publish(&path)).map_err(|e| e.to_string());
        Ok(written.map(|_| metrics))
    })?;
    let metrics = result.map_err(crate::errors::SansError::new_err)?;
    metrics_dict(py, &metrics)
}
