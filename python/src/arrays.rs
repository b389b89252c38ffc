//! numpy in, numpy out: joint vectors of shape (7,) or (N, 7), checked (shape, dtype, NaN)
//! with the messages the CLI gives, and results as float64 / bool arrays.
use flashplan::robot::{JointVector, DOF};
use numpy::ndarray::{Array2, Array3};
use numpy::{
    AllowTypeChange, IntoPyArray, PyArray1, PyArrayDyn, PyArrayLikeDyn, PyArrayMethods, PyUntypedArrayMethods,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// A ValueError with the Rust error's message (the CLI prints the same text).
pub fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// Joint vectors from an array-like of shape (7,) or (N, 7): the rows and whether the input
/// was a single vector. Every entry must be finite.
pub fn joint_rows(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<(Vec<JointVector>, bool)> {
    // The common case, a C-contiguous float64 array, read in place without numpy's conversion
    // machinery (the check of one configuration from Python costs about as much as the check).
    if let Ok(a) = obj.cast::<PyArrayDyn<f64>>() {
        if a.is_c_contiguous() {
            // SAFETY: the slice is read, and copied, while the GIL is held: nothing else runs
            // Python code that could resize or write the array meanwhile.
            if let Ok(s) = unsafe { a.as_slice() } {
                return rows_of(s, a.shape(), name);
            }
        }
    }
    let arr: PyArrayLikeDyn<'_, f64, AllowTypeChange> = obj
        .extract()
        .map_err(|_| PyValueError::new_err(format!("{name}: expected an array of numbers of shape (7,) or (N, 7)")))?;
    let flat: Vec<f64> = arr.as_array().iter().copied().collect();
    rows_of(&flat, arr.shape(), name)
}

/// The rows of a row-major (7,) or (N, 7) buffer, every entry finite.
fn rows_of(s: &[f64], shape: &[usize], name: &str) -> PyResult<(Vec<JointVector>, bool)> {
    let single = match shape {
        [n] if *n == DOF => true,
        [_, m] if *m == DOF => false,
        shape => return Err(PyValueError::new_err(format!("{name}: expected shape (7,) or (N, 7), got {shape:?}"))),
    };
    if let Some(i) = s.iter().position(|v| !v.is_finite()) {
        let field = if single { name.to_string() } else { format!("{name}[{}]", i / DOF) };
        return Err(value_error(
            flashplan::robot::model::check_finite_vector(&field, &s[i / DOF * DOF..][..DOF]).unwrap_err(),
        ));
    }
    let rows = s.chunks_exact(DOF).map(|c| c.try_into().expect("7 values")).collect();
    Ok((rows, single))
}

/// One joint vector of shape (7,).
pub fn joint_one(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<JointVector> {
    match joint_rows(obj, name)? {
        (rows, true) => Ok(rows[0]),
        (rows, false) => Err(PyValueError::new_err(format!("{name}: expected shape (7,), got ({}, 7)", rows.len()))),
    }
}

/// A fixed-size float vector (a position, a size, a quaternion), finite.
pub fn fixed<const N: usize>(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<[f64; N]> {
    let arr: PyArrayLikeDyn<'_, f64, AllowTypeChange> =
        obj.extract().map_err(|_| PyValueError::new_err(format!("{name}: expected {N} numbers")))?;
    let v: Vec<f64> = arr.as_array().iter().copied().collect();
    if arr.shape() != [N] {
        return Err(PyValueError::new_err(format!("{name}: expected {N} numbers, got shape {:?}", arr.shape())));
    }
    if let Some(x) = v.iter().find(|x| !x.is_finite()) {
        return Err(PyValueError::new_err(format!("{name}: non-finite value {x}")));
    }
    Ok(std::array::from_fn(|i| v[i]))
}

/// A float array of any shape from a flat vector.
pub fn matrix<'py>(py: Python<'py>, rows: usize, cols: usize, flat: Vec<f64>) -> Bound<'py, PyAny> {
    Array2::from_shape_vec((rows, cols), flat).expect("shape matches").into_pyarray(py).into_any()
}

/// (N, R, C) floats from a flat vector.
pub fn stack<'py>(py: Python<'py>, n: usize, r: usize, c: usize, flat: Vec<f64>) -> Bound<'py, PyAny> {
    Array3::from_shape_vec((n, r, c), flat).expect("shape matches").into_pyarray(py).into_any()
}

/// Joint vectors as (N, 7), or (7,) when `single`.
pub fn joints_out<'py>(py: Python<'py>, rows: &[JointVector], single: bool) -> Bound<'py, PyAny> {
    if single {
        return PyArray1::from_slice(py, &rows[0]).into_any();
    }
    matrix(py, rows.len(), DOF, rows.iter().flatten().copied().collect())
}

/// Per-row matrices (R x C each, row-major) as (N, R, C), or (R, C) when `single`.
pub fn matrices_out<'py>(py: Python<'py>, r: usize, c: usize, flat: Vec<f64>, single: bool) -> Bound<'py, PyAny> {
    if single {
        return matrix(py, r, c, flat);
    }
    let n = flat.len() / (r * c);
    stack(py, n, r, c, flat)
}

/// Booleans as an (N,) array, or a bool when `single`.
pub fn bools_out<'py>(py: Python<'py>, v: Vec<bool>, single: bool) -> PyResult<Bound<'py, PyAny>> {
    if single {
        return Ok(pyo3::types::PyBool::new(py, v[0]).to_owned().into_any());
    }
    Ok(PyArray1::from_vec(py, v).into_any())
}
