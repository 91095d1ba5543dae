//! `sans.Player`: a run stepped on demand (play, pause, step, reset), over the engine's
//! stepping handle (`sans_run::Player`).

use std::sync::Mutex;

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, ToPyArray};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::behavior::run_error;
use crate::run::metrics_dict;
use crate::scenario::PyScenario;

/// Steps between two looks for Ctrl-C in `run_until`.
const SIGNAL_STEPS: usize = 64;

/// A scenario's run, stepped on demand: `step()` takes the next sample (the robots then
/// move), `run_until(k)` plays on to sample `k`, `reset()` goes back to the start. The
/// last sample's arrays are attributes; the samples and metrics are those of
/// `sans.run`, bit for bit.
///
/// Parameters
/// ----------
/// scenario : Scenario or str
///     The scenario (or its file).
///
/// Examples
/// --------
/// >>> import sans
/// >>> p = sans.Player("scenarios/goto.toml")
/// >>> p.step(), p.k, p.positions.shape
/// (True, 0, (3, 2))
/// >>> p.run_until(10); p.k
/// 10
#[pyclass(name = "Player", module = "sans")]
pub struct PyPlayer {
    inner: Mutex<sans_run::Player>,
}

impl PyPlayer {
    fn with<T>(&self, f: impl FnOnce(&mut sans_run::Player) -> T) -> T {
        f(&mut self.inner.lock().unwrap_or_else(std::sync::PoisonError::into_inner))
    }
}

fn pairs(py: Python<'_>, rows: &[[f64; 2]]) -> Py<PyArray2<f64>> {
    let flat: Vec<f64> = rows.iter().flatten().copied().collect();
    Array2::from_shape_vec((rows.len(), 2), flat)
        .map_or_else(|_| Array2::zeros((0, 2)).into_pyarray(py).unbind(), |a| a.into_pyarray(py).unbind())
}

#[pymethods]
impl PyPlayer {
    #[new]
    fn new(py: Python<'_>, scenario: &Bound<'_, PyAny>) -> PyResult<Self> {
        let scenario = PyScenario::from_any(py, scenario)?;
        let player = sans_run::Player::new(scenario).map_err(|e| run_error(py, &e))?;
        Ok(Self { inner: Mutex::new(player) })
    }

    /// Takes `n` more samples (fewer at the run's end); returns whether one was taken.
    /// The GIL is released while it runs (Python behaviours take it from the engine's
    /// threads), and Ctrl-C stops it between steps (`KeyboardInterrupt`).
    #[pyo3(signature = (n = 1))]
    fn step(&self, py: Python<'_>, n: usize) -> PyResult<bool> {
        let mut any = false;
        for _ in 0..n {
            py.check_signals()?;
            if !py.detach(|| self.with(sans_run::Player::step)).map_err(|e| run_error(py, &e))? {
                break;
            }
            any = true;
        }
        Ok(any)
    }

    /// Steps until sample `k` was taken (the last one if `k` is past it), with the GIL
    /// released, stopping on Ctrl-C between steps.
    fn run_until(&self, py: Python<'_>, k: usize) -> PyResult<()> {
        loop {
            py.check_signals()?;
            let more = py
                .detach(|| {
                    self.with(|p| {
                        // A few steps at a time, then a look for signals.
                        let next = p.last().k.map_or(0, |last| last + 1);
                        p.run_until(k.min(next.saturating_add(SIGNAL_STEPS - 1)))?;
                        Ok::<_, sans_run::RunError>(!p.is_done() && p.last().k.is_some_and(|last| last < k))
                    })
                })
                .map_err(|e| run_error(py, &e))?;
            if !more {
                return Ok(());
            }
        }
    }

    /// Back to the initial conditions, no sample taken.
    fn reset(&self) {
        self.with(sans_run::Player::reset);
    }

    /// The last sample's index (None before the first step).
    #[getter]
    fn k(&self) -> Option<usize> {
        self.with(|p| p.last().k)
    }

    /// The last sample's time, seconds.
    #[getter]
    fn t(&self) -> f64 {
        self.with(|p| p.last().time_s)
    }

    /// Whether every sample was taken.
    #[getter]
    fn done(&self) -> bool {
        self.with(|p| p.is_done())
    }

    /// The last sample's positions, shape (N, 2), metres (empty before the first step).
    #[getter]
    fn positions(&self, py: Python<'_>) -> Py<PyArray2<f64>> {
        self.with(|p| pairs(py, &p.last().positions))
    }

    /// The last sample's headings, shape (N,), radians.
    #[getter]
    fn heading(&self, py: Python<'_>) -> Py<PyArray1<f64>> {
        self.with(|p| p.last().headings.to_pyarray(py).unbind())
    }

    /// The last sample's true field values, shape (N,).
    #[getter]
    fn values(&self, py: Python<'_>) -> Py<PyArray1<f64>> {
        self.with(|p| p.last().values.to_pyarray(py).unbind())
    }

    /// The last sample's readings (through the sensor model), shape (N,).
    #[getter]
    fn readings(&self, py: Python<'_>) -> Py<PyArray1<f64>> {
        self.with(|p| p.last().readings.to_pyarray(py).unbind())
    }

    /// The last sample's bearing commands, shape (N,), radians.
    #[getter]
    fn bearing(&self, py: Python<'_>) -> Py<PyArray1<f64>> {
        self.with(|p| p.last().bearings.to_pyarray(py).unbind())
    }

    /// Whether each robot works, shape (N,), bool.
    #[getter]
    fn working(&self, py: Python<'_>) -> Py<PyArray1<bool>> {
        self.with(|p| p.last().working.to_pyarray(py).unbind())
    }

    /// A mission's phase at the last sample (None outside a mission).
    #[getter]
    fn phase(&self) -> Option<usize> {
        self.with(|p| p.last().phase)
    }

    /// The stages each step runs, in order.
    #[getter]
    fn stages(&self) -> Vec<&'static str> {
        self.with(|p| p.simulation().stages())
    }

    /// The metrics of the samples taken so far (the run's once `done`), as `Run.metrics`.
    fn metrics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let m = self.with(|p| p.metrics());
        metrics_dict(py, &m)
    }
}
