//! Python values to TOML values and back (scenario dicts, overrides, behaviour keys).

use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use toml::Value;

/// A Python value as TOML: dicts, lists and tuples, bools, ints, floats (numpy scalars
/// too) and strings; `what` names it in the error.
pub fn to_toml(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Value> {
    if obj.is_instance_of::<PyBool>() {
        return Ok(Value::Boolean(obj.extract()?));
    }
    if obj.is_instance_of::<PyInt>() {
        let i: i64 = obj.extract().map_err(|_| PyTypeError::new_err(format!("{what}: integer out of range")))?;
        return Ok(Value::Integer(i));
    }
    if obj.is_instance_of::<PyFloat>() {
        return Ok(Value::Float(obj.extract()?));
    }
    if obj.is_instance_of::<PyString>() {
        return Ok(Value::String(obj.extract()?));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        return Ok(Value::Table(table_of(d, what)?));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let items = obj.try_iter()?.map(|x| to_toml(&x?, what)).collect::<PyResult<Vec<_>>>()?;
        return Ok(Value::Array(items));
    }
    // numpy scalars and arrays, pathlib paths.
    let py = obj.py();
    if obj.hasattr("tolist")? {
        return to_toml(&obj.call_method0("tolist")?, what);
    }
    if obj.is_instance(&py.import("os")?.getattr("PathLike")?)? {
        return Ok(Value::String(obj.call_method0("__fspath__")?.extract()?));
    }
    Err(PyTypeError::new_err(format!(
        "{what}: cannot write a {} in a scenario (expected a dict, list, bool, int, float or str)",
        obj.get_type().name()?
    )))
}

/// A Python dict as a TOML table.
pub fn table_of(d: &Bound<'_, PyDict>, what: &str) -> PyResult<toml::Table> {
    let mut t = toml::Table::new();
    for (k, v) in d.iter() {
        let key: String =
            k.extract().map_err(|_| PyTypeError::new_err(format!("{what}: keys must be strings, found {k}")))?;
        let inner = format!("{what}.{key}");
        t.insert(key, to_toml(&v, inner.trim_start_matches('.'))?);
    }
    Ok(t)
}

/// A TOML value as Python.
pub fn to_py<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::String(s) => s.into_pyobject(py)?.into_any(),
        Value::Integer(i) => i.into_pyobject(py)?.into_any(),
        Value::Float(x) => x.into_pyobject(py)?.into_any(),
        Value::Boolean(b) => PyBool::new(py, *b).to_owned().into_any(),
        Value::Datetime(d) => d.to_string().into_pyobject(py)?.into_any(),
        Value::Array(items) => {
            let list = PyList::empty(py);
            for x in items {
                list.append(to_py(py, x)?)?;
            }
            list.into_any()
        }
        Value::Table(t) => dict_of(py, t)?.into_any(),
    })
}

/// A TOML table as a Python dict.
pub fn dict_of<'py>(py: Python<'py>, t: &toml::Table) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (k, v) in t {
        d.set_item(k, to_py(py, v)?)?;
    }
    Ok(d)
}
