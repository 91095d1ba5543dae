//! `sans._sans`, the compiled half of SANS's Python package: fields, scenarios, runs,
//! sweeps and Python behaviours over the Rust crates. The Python half (`py/python/sans`)
//! wraps it in the public API; `py/tests` test the installed wheel.

// The doc comments of the `#[pyclass]`es and `#[pyfunction]`s are the Python
// docstrings, written numpy-style (`name : type` sections) and run as doctests.
#![allow(clippy::doc_markdown, clippy::doc_link_with_quotes)]
// PyO3 extracts a Python function's arguments into owned values.
#![allow(clippy::needless_pass_by_value)]

mod behavior;
mod controller;
mod convert;
mod errors;
mod field;
mod interrupt;
mod player;
mod run;
mod scenario;
mod sweep;

use pyo3::prelude::*;

/// SANS's compiled core; use it through `import sans`.
#[pymodule]
fn _sans(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    errors::register(m)?;
    m.add_class::<field::PyField>()?;
    m.add_class::<scenario::PyScenario>()?;
    m.add_class::<behavior::PyView>()?;
    m.add_class::<sweep::PySweep>()?;
    m.add_class::<controller::PyController>()?;
    m.add_class::<controller::PyCommands>()?;
    m.add_class::<player::PyPlayer>()?;
    m.add_function(wrap_pyfunction!(run::run_arrays, m)?)?;
    m.add_function(wrap_pyfunction!(run::write_mcap, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::run_task, m)?)?;
    m.add_function(wrap_pyfunction!(behavior::register_behavior, m)?)?;
    m.add_function(wrap_pyfunction!(behavior::registered_behaviors, m)?)?;
    m.add_function(wrap_pyfunction!(behavior::behavior_kinds, m)?)?;
    Ok(())
}
