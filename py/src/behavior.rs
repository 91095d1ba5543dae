//! Behaviours written in Python (thesis section 2.6: prototype a law without Rust).
//!
//! `register_behavior(name, cls)` adds `name` to the registry every scenario is read
//! with. A scenario's `[[behavior]]` table of that kind builds `cls(**keys)` from its
//! own keys (`kind`, `gain` and `normalize` are SANS's, as for any behaviour); each
//! step the engine calls `obj.vector(i, view)` for every robot, with the GIL taken for
//! the call. A Python error, or a result that is not two finite numbers, stops the run
//! with `BehaviorError`.

use std::sync::{Arc, Mutex};

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use sans_behavior::{Behavior, Cause, Decide, Describe, Failure, Registry, SwarmView, Weighting};
use sans_config::{ConfigError, TableReader};
use sans_engine::EngineError;

use crate::convert::to_py;
use crate::errors::BehaviorError;

/// The registered Python behaviours, in registration order.
static PYTHON_BEHAVIORS: Mutex<Vec<(String, Py<PyAny>)>> = Mutex::new(Vec::new());

/// Marks a panic payload as a Python behaviour's failure.
pub const FAILURE_PREFIX: &str = "Python behaviour ";

fn registered() -> std::sync::MutexGuard<'static, Vec<(String, Py<PyAny>)>> {
    PYTHON_BEHAVIORS.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Registers a Python behaviour under `name` (replacing one of that name).
///
/// Parameters
/// ----------
/// name : str
///     The `kind` scenarios name it by; not a built-in kind.
/// cls : type
///     Called with the behaviour table's own keys as keyword arguments; the object it
///     returns has `vector(i, view) -> (vx, vy)`. One object serves every run of the
///     Scenario that built it, so keep it stateless (state it keeps carries from run to
///     run, and its calls' order across robots is not fixed on many threads).
///
/// Examples
/// --------
/// >>> import sans
/// >>> class Toward:
/// ...     def __init__(self, x=0.0, y=0.0):
/// ...         self.goal = (x, y)
/// ...     def vector(self, i, view):
/// ...         return (self.goal[0] - view.position[0], self.goal[1] - view.position[1])
/// >>> sans.register_behavior("toward", Toward)
/// >>> "toward" in sans.behavior_kinds()
/// True
#[pyfunction]
pub fn register_behavior(name: &str, cls: &Bound<'_, PyAny>) -> PyResult<()> {
    if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
        return Err(PyValueError::new_err(format!(
            "behaviour name `{name}`: expected letters, digits and underscores"
        )));
    }
    if Registry::builtin().kinds().any(|k| k == name) {
        return Err(PyValueError::new_err(format!("`{name}` is a built-in behaviour; choose another name")));
    }
    if !cls.is_callable() {
        return Err(PyTypeError::new_err(format!(
            "register_behavior(`{name}`, ...): expected a class (called with the behaviour's keys), found a {}",
            cls.get_type().name()?
        )));
    }
    let mut all = registered();
    all.retain(|(n, _)| n != name);
    all.push((name.to_string(), cls.clone().unbind()));
    Ok(())
}

/// The registered Python behaviours, `{name: cls}` (what a distributed sweep ships to
/// its workers).
#[pyfunction]
pub fn registered_behaviors(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    for (name, cls) in registered().iter() {
        d.set_item(name, cls.bind(py))?;
    }
    Ok(d)
}

/// Every behaviour kind a scenario may name: the built-in ones, then the registered
/// Python ones.
#[pyfunction]
pub fn behavior_kinds() -> Vec<String> {
    registry().kinds().map(str::to_string).collect()
}

/// The built-in behaviours and the registered Python ones.
pub fn registry() -> Registry {
    let mut r = Registry::builtin();
    Python::attach(|py| {
        for (name, cls) in registered().iter() {
            let cls = cls.clone_ref(py);
            let kind = name.clone();
            r.register(name, move |t: &mut TableReader<'_>, _: Weighting| build(&kind, &cls, t));
        }
    });
    r
}

/// `cls(**keys)` for one `[[behavior]]` table.
fn build(kind: &str, cls: &Py<PyAny>, t: &mut TableReader<'_>) -> Result<Box<dyn Behavior>, ConfigError> {
    Python::attach(|py| {
        let kwargs = PyDict::new(py);
        for key in t.keys() {
            if matches!(key.as_str(), "kind" | "gain" | "normalize") {
                continue;
            }
            let Some(value) = t.raw(&key) else { continue };
            let value = to_py(py, value).map_err(|e| t.error(&key, e.to_string()))?;
            kwargs.set_item(&key, value).map_err(|e| t.error(&key, e.to_string()))?;
        }
        let obj = cls
            .bind(py)
            .call((), Some(&kwargs))
            .map_err(|e| t.error("kind", format!("Python behaviour `{kind}` could not be built: {e}")))?;
        if !obj.hasattr(intern!(py, "vector")).unwrap_or(false) {
            return Err(
                t.error("kind", format!("Python behaviour `{kind}`: its object has no `vector(i, view)` method"))
            );
        }
        Ok(Box::new(PythonBehavior { kind: kind.to_string(), obj: obj.unbind() }) as Box<dyn Behavior>)
    })
}

/// A behaviour object built by a registered Python class.
struct PythonBehavior {
    kind: String,
    obj: Py<PyAny>,
}

impl PythonBehavior {
    fn call(&self, py: Python<'_>, i: usize, view: &SwarmView<'_>) -> PyResult<[f64; 2]> {
        // Python sees robot numbers, never the engine's storage slots.
        let v = Py::new(py, PyView::new(py, i, view))?;
        let out = self.obj.bind(py).call_method1(intern!(py, "vector"), (view.robot(i), v))?;
        let bad = || {
            BehaviorError::new_err(format!(
                "vector() returned {}: expected two finite numbers (vx, vy)",
                out.repr().map_or_else(|_| "?".to_string(), |r| r.to_string())
            ))
        };
        if out.len().map_err(|_| bad())? != 2 {
            return Err(bad());
        }
        let x: f64 = out.get_item(0)?.extract().map_err(|_| bad())?;
        let y: f64 = out.get_item(1)?.extract().map_err(|_| bad())?;
        if !(x.is_finite() && y.is_finite()) {
            return Err(bad());
        }
        Ok([x, y])
    }
}

impl Decide for PythonBehavior {
    fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2] {
        Python::attach(|py| match self.call(py, i, view) {
            Ok(v) => v,
            Err(e) => {
                let message = e.to_string();
                // The run stops after this step with the failure as its error, the
                // Python exception kept as its cause (each run has its own report).
                let failure =
                    Failure { kind: self.kind.clone(), robot: view.robot(i), message, cause: Some(Cause(Arc::new(e))) };
                if view.fail(failure) {
                    return [0.0, 0.0];
                }
                // A view made outside a run has nowhere to report: unwind to the caller
                // without the panic hook's noise.
                std::panic::resume_unwind(Box::new(format!(
                    "{FAILURE_PREFIX}`{}` failed at robot {}, t = {} s",
                    self.kind,
                    view.robot(i),
                    view.time_s
                )))
            }
        })
    }
}

impl Describe for PythonBehavior {}

/// The Python error a run's failure raises: a `BehaviorError` with the Python exception
/// as its `__cause__` for a Python behaviour's failure, else `RunError`.
pub fn engine_error(py: Python<'_>, e: &EngineError) -> PyErr {
    let EngineError::Behavior { failure, .. } = e else { return crate::errors::engine(e) };
    let err = BehaviorError::new_err(format!("{FAILURE_PREFIX}{}", e.to_string().trim_start_matches("behaviour ")));
    let cause =
        failure.cause.as_ref().and_then(|c| (&*c.0 as &(dyn std::error::Error + 'static)).downcast_ref::<PyErr>());
    if let Some(cause) = cause {
        err.set_cause(py, Some(cause.clone_ref(py)));
    }
    err
}

/// The Python exception of a run's error, by its kind: a behaviour's failure, a failed
/// run, an unusable input, an unwritten output, an interrupted run.
pub fn run_error(py: Python<'_>, e: &sans_run::RunError) -> PyErr {
    use sans_engine::ErrorKind;
    match (e, e.kind()) {
        (sans_run::RunError::Engine(engine), _) if matches!(engine, EngineError::Behavior { .. }) => {
            engine_error(py, engine)
        }
        (_, ErrorKind::Input) => crate::errors::ConfigError::new_err(e.to_string()),
        (_, ErrorKind::Output) => crate::errors::OutputError::new_err(e.to_string()),
        (_, ErrorKind::Interrupted) => pyo3::exceptions::PyKeyboardInterrupt::new_err(e.to_string()),
        (_, ErrorKind::Run) => crate::errors::RunError::new_err(e.to_string()),
    }
}

/// The error a run raises for a caught panic: an internal error (a Python behaviour's
/// failure is a value, [`engine_error`], never a panic inside a run).
pub fn panic_error(payload: &(dyn std::any::Any + Send)) -> PyErr {
    let message = sans_sweep::execute::panic_message(payload);
    let message = message.trim_start_matches("panic: ").to_string();
    if message.starts_with(FAILURE_PREFIX) {
        return BehaviorError::new_err(message);
    }
    crate::errors::SansError::new_err(format!("internal error: {message}"))
}

/// What robot `i` knows at this step, as a Python behaviour's `vector(i, view)` sees it.
///
/// Attributes
/// ----------
/// index : int
///     `i`, the robot number.
/// robots : int
///     `N`, the swarm's size.
/// position : numpy.ndarray
///     `p_i`, shape (2,), metres.
/// heading : float
///     The robot's heading, radians.
/// reading : float
///     `s_i`, its field reading.
/// time_s : float
///     The time of this step.
/// avoid_range_m, comm_range_m : float
///     `R_a` and `R_s`.
/// neighbors : numpy.ndarray
///     The robot numbers of the robots within `R_s`, shape (k,), int64: ascending up to
///     64 robots (all pairs), in the grid's cell order above; the arrays below follow it.
/// neighbor_positions : numpy.ndarray
///     Their positions, shape (k, 2).
/// neighbor_readings : numpy.ndarray
///     Their readings `s_j`, shape (k,).
/// neighbor_distances : numpy.ndarray
///     `d_ij`, shape (k,).
/// neighbor_units : numpy.ndarray
///     `u_ij`, the unit vectors from `i` toward each neighbour, shape (k, 2).
#[pyclass(name = "View", module = "sans", frozen)]
pub struct PyView {
    #[pyo3(get)]
    index: usize,
    #[pyo3(get)]
    robots: usize,
    #[pyo3(get)]
    position: Py<PyArray1<f64>>,
    #[pyo3(get)]
    heading: f64,
    #[pyo3(get)]
    reading: f64,
    #[pyo3(get)]
    time_s: f64,
    #[pyo3(get)]
    avoid_range_m: f64,
    #[pyo3(get)]
    comm_range_m: f64,
    #[pyo3(get)]
    neighbors: Py<PyArray1<i64>>,
    #[pyo3(get)]
    neighbor_positions: Py<PyArray2<f64>>,
    #[pyo3(get)]
    neighbor_readings: Py<PyArray1<f64>>,
    #[pyo3(get)]
    neighbor_distances: Py<PyArray1<f64>>,
    #[pyo3(get)]
    neighbor_units: Py<PyArray2<f64>>,
}

impl PyView {
    fn new(py: Python<'_>, i: usize, view: &SwarmView<'_>) -> Self {
        let list: Vec<sans_behavior::Neighbor> = view.neighbors_of(i).collect();
        let k = list.len();
        let mut positions = Vec::with_capacity(2 * k);
        let mut units = Vec::with_capacity(2 * k);
        for n in &list {
            positions.extend(view.heard_positions()[n.index as usize]);
            units.extend(n.unit);
        }
        let pairs = |v: Vec<f64>| Array2::from_shape_vec((k, 2), v).unwrap_or_else(|_| Array2::zeros((k, 2)));
        Self {
            index: view.robot(i) as usize,
            robots: view.len(),
            position: PyArray1::from_slice(py, &view.positions[i]).unbind(),
            heading: view.headings[i],
            reading: view.readings[i],
            time_s: view.time_s,
            avoid_range_m: view.avoid_range_m,
            comm_range_m: view.comm_range_m,
            neighbors: PyArray1::from_iter(py, list.iter().map(|n| i64::from(view.robot(n.index as usize)))).unbind(),
            neighbor_positions: pairs(positions).into_pyarray(py).unbind(),
            neighbor_readings: PyArray1::from_iter(py, list.iter().map(|n| view.heard_readings()[n.index as usize]))
                .unbind(),
            neighbor_distances: PyArray1::from_iter(py, list.iter().map(|n| n.distance_m)).unbind(),
            neighbor_units: pairs(units).into_pyarray(py).unbind(),
        }
    }
}

#[pymethods]
impl PyView {
    fn __repr__(&self) -> String {
        format!("View(index={}, robots={}, t={} s)", self.index, self.robots, self.time_s)
    }
}
