//! `sans.Field`: a scalar field, sampled on numpy arrays with the GIL released.

use std::path::PathBuf;
use std::sync::Arc;

use numpy::ndarray::{ArrayD, IxDyn};
use numpy::{IntoPyArray, PyArray2, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;
use sans_field::CriticalKind;
use sans_field::Field;

use crate::errors;

/// Points per rayon task when sampling arrays.
const SAMPLE_CHUNK: usize = 4096;

/// A scalar field `F(x, y)` (a `fields/*.toml` file).
///
/// Examples
/// --------
/// >>> import numpy as np, sans
/// >>> f = sans.Field.load("fields/single_source.toml")
/// >>> f.name
/// 'single-source'
/// >>> f.value(np.zeros((2, 3)), np.zeros((2, 3))).shape
/// (2, 3)
#[pyclass(name = "Field", module = "sans", frozen)]
pub struct PyField {
    pub field: Arc<Field>,
    pub path: PathBuf,
}

impl PyField {
    /// The field as it is at time `t`, when it changes in time (else `None`: itself).
    fn at_time(&self, t: f64) -> PyResult<Option<Field>> {
        if !t.is_finite() {
            return Err(PyValueError::new_err(format!("t: expected a finite time in seconds, found {t}")));
        }
        Ok(self.field.changes_in_time().then(|| self.field.at(t)))
    }
}

/// Sample points, flattened, with the shape to give the results.
struct Points {
    shape: Vec<usize>,
    xs: Vec<f64>,
    ys: Vec<f64>,
    /// Both inputs were scalars: return a float.
    scalar: bool,
}

/// `x` and `y` as float64 arrays broadcast to one shape.
fn broadcast<'py>(py: Python<'py>, x: &Bound<'py, PyAny>, y: &Bound<'py, PyAny>) -> PyResult<Points> {
    let np = py.import("numpy")?;
    let as_float = |a: &Bound<'py, PyAny>| -> PyResult<Bound<'py, PyAny>> {
        let kwargs = PyDict::new(py);
        kwargs.set_item("dtype", np.getattr("float64")?)?;
        np.call_method("asarray", (a,), Some(&kwargs))
    };
    let (xa, ya) = (as_float(x)?, as_float(y)?);
    let scalar = xa.getattr("ndim")?.extract::<usize>()? == 0 && ya.getattr("ndim")?.extract::<usize>()? == 0;
    let both = np
        .call_method1("broadcast_arrays", (xa, ya))
        // Only numpy's refusal of the shapes is that; anything else (a Ctrl-C landing in
        // the call, as a KeyboardInterrupt) goes on as it is.
        .map_err(|e| {
            if e.is_instance_of::<PyValueError>(py) {
                PyValueError::new_err(format!("x and y do not broadcast to one shape: {e}"))
            } else {
                e
            }
        })?;
    let xs = both.get_item(0)?.cast_into::<PyArrayDyn<f64>>()?;
    let ys = both.get_item(1)?.cast_into::<PyArrayDyn<f64>>()?;
    let shape = xs.shape().to_vec();
    let xv: Vec<f64> = xs.readonly().as_array().iter().copied().collect();
    let yv: Vec<f64> = ys.readonly().as_array().iter().copied().collect();
    Ok(Points { shape, xs: xv, ys: yv, scalar })
}

/// `f` at every point, in parallel over chunks (each point's value is independent, so
/// the result does not depend on the thread count).
fn sample<T: Send + Copy + Default>(xs: &[f64], ys: &[f64], f: impl Fn([f64; 2]) -> T + Sync) -> Vec<T> {
    let mut out = vec![T::default(); xs.len()];
    out.par_chunks_mut(SAMPLE_CHUNK).enumerate().for_each(|(c, chunk)| {
        for (k, o) in chunk.iter_mut().enumerate() {
            let i = c * SAMPLE_CHUNK + k;
            *o = f([xs[i], ys[i]]);
        }
    });
    out
}

fn shaped<'py>(py: Python<'py>, shape: &[usize], v: Vec<f64>, scalar: bool) -> PyResult<Bound<'py, PyAny>> {
    if scalar {
        return Ok(v[0].into_pyobject(py)?.into_any());
    }
    let a = ArrayD::from_shape_vec(IxDyn(shape), v).map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok(a.into_pyarray(py).into_any())
}

#[pymethods]
impl PyField {
    /// Loads a field file (`fields/*.toml`).
    ///
    /// Raises
    /// ------
    /// FieldError
    ///     The file or its grid is missing, malformed or corrupt (with `path`, `line`,
    ///     `key` and `message`).
    #[staticmethod]
    pub fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let field = py.detach(|| Field::load(&path)).map_err(|e| errors::field(py, &e))?;
        Ok(Self { field: Arc::new(field), path })
    }

    /// The field's `name`.
    #[getter]
    fn name(&self) -> String {
        self.field.name().to_string()
    }

    /// The file it was loaded from.
    #[getter]
    fn path(&self) -> String {
        self.path.display().to_string()
    }

    /// The domain `(xmin, xmax, ymin, ymax)`, metres.
    #[getter]
    fn domain(&self) -> (f64, f64, f64, f64) {
        let d = self.field.domain();
        (d.xmin, d.xmax, d.ymin, d.ymax)
    }

    /// `F(x, y, t)` on arrays of any (broadcastable) shape; a float for scalars. `t` is
    /// the time in seconds (default 0), for a field that changes in time
    /// (docs/fields-in-time.md); a field that does not is the same at every `t`.
    ///
    /// Examples
    /// --------
    /// >>> f = sans.Field.load("fields/single_source.toml")
    /// >>> x, y, v = f.global_max
    /// >>> abs(f.value(x, y) - v) < 1e-9
    /// True
    /// >>> d = sans.Field.load("fields/drifting_source.toml")
    /// >>> d.value(215.0 - 1.6 * 30, 150.0 - 1.2 * 30, t=30.0)
    /// 50.0
    #[pyo3(signature = (x, y, t = 0.0))]
    fn value<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        y: &Bound<'py, PyAny>,
        t: f64,
    ) -> PyResult<Bound<'py, PyAny>> {
        let Points { shape, xs, ys, scalar } = broadcast(py, x, y)?;
        let now = self.at_time(t)?;
        let field = now.as_ref().unwrap_or(&self.field);
        let v = py.detach(|| sample(&xs, &ys, |p| field.value(p)));
        shaped(py, &shape, v, scalar)
    }

    /// Whether the field changes in time (docs/fields-in-time.md).
    #[getter]
    fn changes_in_time(&self) -> bool {
        self.field.changes_in_time()
    }

    /// `(dF/dx, dF/dy)` at time `t` (seconds, default 0) on arrays of any
    /// (broadcastable) shape.
    ///
    /// Examples
    /// --------
    /// >>> f = sans.Field.load("fields/single_source.toml")
    /// >>> gx, gy = f.gradient([10.0, 20.0], [5.0, 5.0])
    /// >>> gx.shape
    /// (2,)
    #[pyo3(signature = (x, y, t = 0.0))]
    fn gradient<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        y: &Bound<'py, PyAny>,
        t: f64,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let Points { shape, xs, ys, scalar } = broadcast(py, x, y)?;
        let now = self.at_time(t)?;
        let field = now.as_ref().unwrap_or(&self.field);
        let g = py.detach(|| sample(&xs, &ys, |p| field.gradient(p)));
        let (gx, gy) = g.into_iter().map(|v| (v[0], v[1])).unzip();
        Ok((shaped(py, &shape, gx, scalar)?, shaped(py, &shape, gy, scalar)?))
    }

    /// The global maximum `(x, y, value)`.
    #[getter]
    fn global_max(&self, py: Python<'_>) -> (f64, f64, f64) {
        let e = py.detach(|| self.field.global_max());
        (e.at[0], e.at[1], e.value)
    }

    /// The global minimum `(x, y, value)`.
    #[getter]
    fn global_min(&self, py: Python<'_>) -> (f64, f64, f64) {
        let e = py.detach(|| self.field.global_min());
        (e.at[0], e.at[1], e.value)
    }

    /// Every critical point inside the domain, as `sans field info` lists them: dicts
    /// with `kind` (`"maximum"`, `"minimum"` or `"saddle"`), `x`, `y` and `value`. A
    /// gridded field has no smooth critical points; it gives its global extrema.
    ///
    /// Examples
    /// --------
    /// >>> f = sans.Field.load("fields/complex.toml")
    /// >>> top = max((e for e in f.extrema() if e["kind"] == "maximum"), key=lambda e: e["value"])
    /// >>> round(top["value"], 3)
    /// 69.213
    fn extrema<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        let field = &self.field;
        let (points, max, min) = py.detach(|| (field.critical_points(), field.global_max(), field.global_min()));
        let list: Vec<(&str, [f64; 2], f64)> = if points.is_empty() {
            vec![("maximum", max.at, max.value), ("minimum", min.at, min.value)]
        } else {
            points
                .iter()
                .map(|c| {
                    let kind = match c.kind {
                        CriticalKind::Maximum => "maximum",
                        CriticalKind::Minimum => "minimum",
                        CriticalKind::Saddle => "saddle",
                    };
                    (kind, c.at, c.value)
                })
                .collect()
        };
        list.into_iter()
            .map(|(kind, at, value)| {
                let d = PyDict::new(py);
                d.set_item("kind", kind)?;
                d.set_item("x", at[0])?;
                d.set_item("y", at[1])?;
                d.set_item("value", value)?;
                Ok(d)
            })
            .collect()
    }

    /// The contour `F = level`: one `(M, 2)` array per connected piece; a closed
    /// piece repeats its first point at the end.
    ///
    /// Examples
    /// --------
    /// >>> f = sans.Field.load("fields/single_source.toml")
    /// >>> pieces = f.contour(30.0)
    /// >>> pieces[0].shape[1]
    /// 2
    fn contour<'py>(&self, py: Python<'py>, level: f64) -> PyResult<Vec<Bound<'py, PyArray2<f64>>>> {
        if !level.is_finite() {
            return Err(PyValueError::new_err(format!("contour level: expected a finite number, found {level}")));
        }
        let contours = py.detach(|| self.field.contours(level));
        contours
            .components
            .iter()
            .map(|c| {
                let mut rows: Vec<Vec<f64>> = c.points.iter().map(|p| p.to_vec()).collect();
                if c.closed && !c.points.is_empty() {
                    rows.push(c.points[0].to_vec());
                }
                PyArray2::from_vec2(py, &rows).map_err(|e| PyValueError::new_err(e.to_string()))
            })
            .collect()
    }

    /// `(X, Y, Z)`, each `(ny, nx)`, over the domain: for `contourf` and `imshow`.
    ///
    /// Examples
    /// --------
    /// >>> f = sans.Field.load("fields/single_source.toml")
    /// >>> X, Y, Z = f.grid(4, 3)
    /// >>> Z.shape
    /// (3, 4)
    #[pyo3(signature = (nx = 200, ny = 200))]
    fn grid<'py>(&self, py: Python<'py>, nx: usize, ny: usize) -> PyResult<Bound<'py, pyo3::types::PyTuple>> {
        if nx < 2 || ny < 2 {
            return Err(PyValueError::new_err(format!("grid({nx}, {ny}): expected at least 2 points per side")));
        }
        let d = *self.field.domain();
        let mut xs = Vec::with_capacity(nx * ny);
        let mut ys = Vec::with_capacity(nx * ny);
        for j in 0..ny {
            for i in 0..nx {
                xs.push(d.xmin + d.width() * i as f64 / (nx - 1) as f64);
                ys.push(d.ymin + d.height() * j as f64 / (ny - 1) as f64);
            }
        }
        let field = &self.field;
        let zs = py.detach(|| sample(&xs, &ys, |p| field.value(p)));
        let shape = [ny, nx];
        pyo3::types::PyTuple::new(
            py,
            [shaped(py, &shape, xs, false)?, shaped(py, &shape, ys, false)?, shaped(py, &shape, zs, false)?],
        )
    }

    fn __repr__(&self) -> String {
        format!("Field({:?}, path={:?})", self.field.name(), self.path.display().to_string())
    }
}
