//! `sans.Controller`: testbed mode's decision half, for a lab's own control loop (an
//! rclpy node, a Crazyswarm2 or Robotarium script).

use std::path::PathBuf;
use std::sync::Mutex;

use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use sans_engine::{ControlError, Controller};
use sans_run::{Record, RunFolder};

use crate::behavior::run_error;
use crate::scenario::PyScenario;

/// The scenario's control architecture on measured poses and readings: neighbours,
/// behaviours, conversion, and its sensor and message models where it asks for them.
/// Fed a simulation's own states it returns exactly the simulation's commands.
///
/// Parameters
/// ----------
/// scenario : Scenario or str
///     The scenario (or its file): its robots, behaviours and models. Its `dt_s` is
///     the control period: the k-th call is step k.
/// out : str or path, optional
///     A run folder to write, as `sans drive` writes it: `scenario.toml`, then every
///     step's sample into `samples.csv` and `run.mcap` (its `value` the reading given),
///     and on `close()` `metrics.json`. The folder is made; one that is not empty is
///     refused.
///
/// Examples
/// --------
/// >>> import numpy as np, sans
/// >>> c = sans.Controller("scenarios/goto.toml")
/// >>> cmd = c.command(0.0, np.array([[-3.0, -3.0, 0.0], [-3.5, 2.0, 0.0], [3.0, -3.5, 0.0]]), np.zeros(3))
/// >>> cmd.velocity.shape, bool(cmd.valid.all())
/// ((3, 2), True)
#[pyclass(name = "Controller", module = "sans")]
pub struct PyController {
    inner: Mutex<Inner>,
    count: usize,
}

/// The controller and the run folder it writes, if any.
struct Inner {
    controller: Controller<'static>,
    folder: Option<RunFolder<'static>>,
}

/// One control step's commands, by robot.
///
/// Attributes
/// ----------
/// bearing_rad : numpy.ndarray
///     The bearing commands `phi`, shape (N,), radians.
/// velocity : numpy.ndarray
///     The desired world-frame velocities, shape (N, 2), m/s; zero where `valid` is false.
/// body_velocity : numpy.ndarray
///     The same in each robot's frame with the yaw rate, shape (N, 3): vx, vy, yaw rate
///     (0); zero where `valid` is false.
/// valid : numpy.ndarray
///     Whether each robot had fresh data (a finite pose and reading), shape (N,).
#[pyclass(name = "Commands", module = "sans", frozen)]
pub struct PyCommands {
    #[pyo3(get)]
    bearing_rad: Py<PyArray1<f64>>,
    #[pyo3(get)]
    velocity: Py<PyArray2<f64>>,
    #[pyo3(get)]
    body_velocity: Py<PyArray2<f64>>,
    #[pyo3(get)]
    valid: Py<PyArray1<bool>>,
}

#[pymethods]
impl PyController {
    #[new]
    #[pyo3(signature = (scenario, out = None))]
    fn new(py: Python<'_>, scenario: &Bound<'_, PyAny>, out: Option<PathBuf>) -> PyResult<Self> {
        let scenario = PyScenario::from_any(py, scenario)?;
        let count = scenario.swarm.count;
        let folder = match out {
            None => None,
            Some(dir) => {
                let os = |e: std::io::Error| crate::errors::SansError::new_err(format!("{}: {e}", dir.display()));
                std::fs::create_dir_all(&dir).map_err(os)?;
                if std::fs::read_dir(&dir).map_err(os)?.next().is_some() {
                    return Err(PyValueError::new_err(format!(
                        "out: {} exists and is not empty: give a new folder",
                        dir.display()
                    )));
                }
                let folder = RunFolder::create(std::sync::Arc::clone(&scenario), &dir, Record::Every(1))
                    .map_err(|e| crate::errors::SansError::new_err(e.to_string()))?;
                Some(folder)
            }
        };
        Ok(Self { inner: Mutex::new(Inner { controller: Controller::shared(scenario), folder }), count })
    }

    /// The commands at time `t` (seconds since the start, increasing) for robots at
    /// `poses` (N, 3: x, y, heading) reading `readings` (N,). A robot whose pose or
    /// reading is NaN has no fresh data: it is left out of the others' neighbours and
    /// gets a zero command.
    ///
    /// Raises
    /// ------
    /// ValueError
    ///     The arrays' shapes are not (N, 3) and (N,), or `t` did not increase.
    /// BehaviorError
    ///     A Python behaviour raised.
    fn command(
        &self,
        py: Python<'_>,
        t: f64,
        poses: PyReadonlyArray2<'_, f64>,
        readings: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<PyCommands> {
        let poses = poses.as_array();
        let shape = poses.shape();
        if shape[1] != 3 {
            return Err(PyValueError::new_err(format!("poses: expected shape ({}, 3), found {shape:?}", self.count)));
        }
        let poses: Vec<[f64; 3]> = poses.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect();
        let readings: Vec<f64> = readings.as_array().iter().copied().collect();
        let mut guard = self.inner.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        let Inner { controller, folder } = &mut *guard;
        let cmd = controller.command_observed(t, &poses, &readings, folder).map_err(|e| match e {
            ControlError::Engine(e) => run_error(py, &sans_run::RunError::Engine(e)),
            e => PyValueError::new_err(e.to_string()),
        })?;
        let n = cmd.valid.len();
        let flat = |rows: &[[f64; 2]]| rows.iter().flatten().copied().collect::<Vec<f64>>();
        let velocity =
            Array2::from_shape_vec((n, 2), flat(&cmd.velocity)).map_err(|e| PyValueError::new_err(e.to_string()))?;
        let body: Vec<f64> = cmd.body_velocity.iter().flatten().copied().collect();
        let body = Array2::from_shape_vec((n, 3), body).map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(PyCommands {
            bearing_rad: Array1::from(cmd.bearing_rad).into_pyarray(py).unbind(),
            velocity: velocity.into_pyarray(py).unbind(),
            body_velocity: body.into_pyarray(py).unbind(),
            valid: Array1::from(cmd.valid).into_pyarray(py).unbind(),
        })
    }

    /// Finishes the run folder given as `out`: its files put under their names and
    /// `metrics.json` written. Returns a dict of `metrics` (as `Run.metrics`) and
    /// `files` (the paths written); None without `out`, or when closed already.
    ///
    /// Raises
    /// ------
    /// SansError
    ///     A file could not be written, or a metric is not finite.
    fn close<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let folder = self.inner.lock().unwrap_or_else(std::sync::PoisonError::into_inner).folder.take();
        let Some(folder) = folder else { return Ok(None) };
        let out = folder.finish().map_err(|e| crate::errors::SansError::new_err(e.to_string()))?;
        let d = PyDict::new(py);
        d.set_item("metrics", crate::run::metrics_dict(py, &out.metrics)?)?;
        d.set_item("files", out.files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>())?;
        Ok(Some(d))
    }

    /// The number of robots.
    #[getter]
    fn count(&self) -> usize {
        self.count
    }

    fn __repr__(&self) -> String {
        format!("Controller(robots={})", self.count)
    }
}

#[pymethods]
impl PyCommands {
    fn __repr__(&self, py: Python<'_>) -> String {
        format!("Commands(robots={})", self.valid.bind(py).len().unwrap_or(0))
    }
}
