//! JSON documents and CSV tables as Python values, numbers as numpy arrays.

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1};
use pyo3::IntoPyObjectExt;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use serde_json::Value;

/// Whether every element is a JSON number (and there is at least one).
fn all_numbers(v: &[Value]) -> bool {
    !v.is_empty() && v.iter().all(Value::is_number)
}

/// A JSON array of numbers as a 1-D numpy array: int64 if every element is an integer,
/// float64 otherwise.
fn numbers(py: Python<'_>, v: &[Value]) -> PyResult<Py<PyAny>> {
    if v.iter().all(|x| x.is_i64()) {
        let a: Vec<i64> = v.iter().filter_map(Value::as_i64).collect();
        return a.into_pyarray(py).into_py_any(py);
    }
    let a: Vec<f64> = v.iter().map(|x| x.as_f64().unwrap_or(f64::NAN)).collect();
    a.into_pyarray(py).into_py_any(py)
}

/// A JSON value as a Python one: objects as dicts, arrays of numbers as 1-D numpy arrays,
/// arrays of equal-length arrays of numbers as 2-D float64 arrays (a matrix's rows), other
/// arrays as lists, `null` as `None`. Floats are the JSON's (shortest round-trip) values, so
/// nothing is lost.
pub fn json_to_py(py: Python<'_>, v: &Value) -> PyResult<Py<PyAny>> {
    match v {
        Value::Null => Ok(py.None()),
        Value::Bool(b) => b.into_py_any(py),
        Value::Number(n) => match (n.as_i64(), n.as_u64()) {
            (Some(i), _) => i.into_py_any(py),
            (None, Some(u)) => u.into_py_any(py),
            _ => n.as_f64().unwrap_or(f64::NAN).into_py_any(py),
        },
        Value::String(s) => s.into_py_any(py),
        Value::Array(a) => {
            if all_numbers(a) {
                return numbers(py, a);
            }
            let rows: Option<Vec<&Vec<Value>>> = a
                .iter()
                .map(|r| r.as_array().filter(|r| all_numbers(r)))
                .collect();
            if let Some(rows) = rows
                && let Some(k) = rows.first().map(|r| r.len())
                && rows.iter().all(|r| r.len() == k)
            {
                let flat: Vec<f64> = rows
                    .iter()
                    .flat_map(|r| r.iter().map(|x| x.as_f64().unwrap_or(f64::NAN)))
                    .collect();
                let m = Array2::from_shape_vec((rows.len(), k), flat)
                    .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
                return m.into_pyarray(py).into_py_any(py);
            }
            let items: Vec<Py<PyAny>> = a
                .iter()
                .map(|x| json_to_py(py, x))
                .collect::<PyResult<_>>()?;
            PyList::new(py, items)?.into_py_any(py)
        }
        Value::Object(o) => {
            let d = PyDict::new(py);
            for (k, x) in o {
                d.set_item(k, json_to_py(py, x)?)?;
            }
            d.into_py_any(py)
        }
    }
}

/// Records (one JSON object per row, e.g. a run's steps) as columns: a dict of equal-length
/// numpy arrays, so that `pandas.DataFrame(d)` works. Numbers give float64 (a `null` is NaN)
/// or int64 columns, booleans bool columns, strings lists; a field holding a vector of `k`
/// numbers gives `k` columns `NAME_0` .. `NAME_{k-1}`.
pub fn records_to_columns(py: Python<'_>, rows: &[Value]) -> PyResult<Py<PyAny>> {
    let d = PyDict::new(py);
    let Some(first) = rows.first().and_then(Value::as_object) else {
        return d.into_py_any(py);
    };
    for key in first.keys() {
        let col: Vec<&Value> = rows
            .iter()
            .map(|r| r.get(key).unwrap_or(&Value::Null))
            .collect();
        if let Some(k) = col.first().and_then(|v| v.as_array()).map(Vec::len)
            && col
                .iter()
                .all(|v| v.as_array().is_some_and(|a| a.len() == k && all_numbers(a)))
        {
            for i in 0..k {
                let c: Vec<f64> = col
                    .iter()
                    .map(|v| v[i].as_f64().unwrap_or(f64::NAN))
                    .collect();
                d.set_item(format!("{key}_{i}"), c.into_pyarray(py))?;
            }
        } else if col.iter().all(|v| v.is_boolean()) {
            let c: Vec<bool> = col.iter().map(|v| v.as_bool().unwrap_or(false)).collect();
            d.set_item(key, c.into_pyarray(py))?;
        } else if col.iter().all(|v| v.is_i64()) {
            let c: Vec<i64> = col.iter().filter_map(|v| v.as_i64()).collect();
            d.set_item(key, c.into_pyarray(py))?;
        } else if col.iter().all(|v| v.is_number() || v.is_null()) {
            let c: Vec<f64> = col.iter().map(|v| v.as_f64().unwrap_or(f64::NAN)).collect();
            d.set_item(key, c.into_pyarray(py))?;
        } else {
            let items: Vec<Py<PyAny>> = col
                .iter()
                .map(|v| json_to_py(py, v))
                .collect::<PyResult<_>>()?;
            d.set_item(key, PyList::new(py, items)?)?;
        }
    }
    d.into_py_any(py)
}

/// A CSV table written by the CLI (a header naming each column with its unit, then rows) as a
/// dict of equal-length columns: float64 where every cell is a number or empty (NaN), int64
/// where every cell is an integer, a list of strings otherwise.
pub fn csv_to_columns(py: Python<'_>, text: &str) -> PyResult<Py<PyAny>> {
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let rows: Vec<Vec<&str>> = lines
        .filter(|l| !l.is_empty())
        .map(|l| l.split(',').collect())
        .collect();
    let d = PyDict::new(py);
    for (j, name) in header.iter().enumerate() {
        let cells: Vec<&str> = rows
            .iter()
            .map(|r| r.get(j).copied().unwrap_or(""))
            .collect();
        if let Some(ints) = cells
            .iter()
            .map(|c| c.parse::<i64>().ok())
            .collect::<Option<Vec<i64>>>()
        {
            d.set_item(*name, ints.into_pyarray(py))?;
        } else if let Some(f) = cells
            .iter()
            .map(|c| {
                if c.is_empty() {
                    Some(f64::NAN)
                } else {
                    c.parse::<f64>().ok()
                }
            })
            .collect::<Option<Vec<f64>>>()
        {
            d.set_item(*name, f.into_pyarray(py))?;
        } else {
            d.set_item(*name, PyList::new(py, cells)?)?;
        }
    }
    d.into_py_any(py)
}

/// A float64 array of shape `(n, k)` from `n` rows of `k`.
pub fn matrix(py: Python<'_>, rows: &[&[f64]], k: usize) -> PyResult<Py<PyAny>> {
    let flat: Vec<f64> = rows.iter().flat_map(|r| r.iter().copied()).collect();
    let m = Array2::from_shape_vec((rows.len(), k), flat)
        .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
    m.into_pyarray(py).into_py_any(py)
}

/// A float64 vector.
pub fn vector(py: Python<'_>, v: &[f64]) -> PyResult<Py<PyAny>> {
    PyArray1::from_slice(py, v).into_py_any(py)
}
