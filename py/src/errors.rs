//! The `SansError` hierarchy and the conversions from the crates' errors.

use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use sans_engine::{EngineError, ScenarioError};
use sans_field::FieldError as RustFieldError;

create_exception!(sans, SansError, PyException, "Every error SANS raises derives from this.");
create_exception!(
    sans,
    ConfigError,
    SansError,
    "A scenario, field or sweep (file or dict) is malformed or out of range; `path`, `line`, \
     `column`, `key` and `message` say where and what was expected."
);
create_exception!(
    sans,
    FieldError,
    ConfigError,
    "A field file, or the grid it names, is missing, malformed or corrupt."
);
create_exception!(sans, RunError, SansError, "A run stopped before its end (a robot's state became non-finite).");
create_exception!(
    sans,
    BehaviorError,
    RunError,
    "A Python behaviour raised, or returned something other than two finite numbers."
);
create_exception!(sans, SweepError, SansError, "A sweep could not run or write its outputs.");
create_exception!(sans, OutputError, SansError, "An output could not be written (a full disk): the run stopped there.");

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("SansError", py.get_type::<SansError>())?;
    m.add("ConfigError", py.get_type::<ConfigError>())?;
    m.add("FieldError", py.get_type::<FieldError>())?;
    m.add("RunError", py.get_type::<RunError>())?;
    m.add("BehaviorError", py.get_type::<BehaviorError>())?;
    m.add("SweepError", py.get_type::<SweepError>())?;
    m.add("OutputError", py.get_type::<OutputError>())?;
    Ok(())
}

/// An error with the location attributes set (`None` where unknown).
fn located(py: Python<'_>, err: PyErr, e: &sans_config::ConfigError) -> PyErr {
    let value = err.value(py);
    let _ = value.setattr("path", e.path.display().to_string());
    let _ = value.setattr("line", e.line);
    let _ = value.setattr("column", e.column);
    let _ = value.setattr("key", e.key.clone());
    let _ = value.setattr("message", e.message.clone());
    err
}

/// A configuration error, located.
pub fn config(py: Python<'_>, e: &sans_config::ConfigError) -> PyErr {
    located(py, ConfigError::new_err(e.to_string()), e)
}

/// A field error, located when it is about the field file itself.
pub fn field(py: Python<'_>, e: &RustFieldError) -> PyErr {
    field_with_message(py, e, e.to_string())
}

/// A field error under another message.
fn field_with_message(py: Python<'_>, e: &RustFieldError, message: String) -> PyErr {
    match e {
        RustFieldError::Config(c) => located(py, FieldError::new_err(message), c),
        RustFieldError::Grid { path, message: what } => {
            let err = FieldError::new_err(message);
            let value = err.value(py);
            let _ = value.setattr("path", path.display().to_string());
            let _ = value.setattr("line", py.None());
            let _ = value.setattr("column", py.None());
            let _ = value.setattr("key", py.None());
            let _ = value.setattr("message", what.clone());
            err
        }
    }
}

/// A scenario error as the CLI words it.
pub fn scenario(py: Python<'_>, e: &ScenarioError) -> PyErr {
    scenario_with_message(py, e, e.to_string())
}

/// A scenario error under another message (a sweep's, naming the run): the class and
/// the location attributes are the scenario error's.
pub fn scenario_with_message(py: Python<'_>, e: &ScenarioError, message: String) -> PyErr {
    match e {
        ScenarioError::Config(c) => located(py, ConfigError::new_err(message), c),
        ScenarioError::Field(f) => field_with_message(py, f, message),
        ScenarioError::Robot { .. } => ConfigError::new_err(message),
    }
}

/// A run's failure.
pub fn engine(e: &EngineError) -> PyErr {
    RunError::new_err(format!("run failed: {e}"))
}
