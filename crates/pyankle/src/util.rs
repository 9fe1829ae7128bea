//! Conversions shared by the bindings.

use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;

/// A new read-only 1-D numpy array holding a copy of `v`.
pub fn readonly<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyArray1<f64>> {
    let a = PyArray1::from_slice(py, v);
    a.readwrite().make_nonwriteable();
    a
}

/// A new read-only 1-D numpy array owning `v`.
pub fn readonly_vec<'py>(py: Python<'py>, v: Vec<f64>) -> Bound<'py, PyArray1<f64>> {
    let a = PyArray1::from_vec(py, v);
    a.readwrite().make_nonwriteable();
    a
}

/// A new read-only boolean numpy array.
pub fn readonly_bool<'py>(py: Python<'py>, v: &[bool]) -> Bound<'py, PyArray1<bool>> {
    let a = PyArray1::from_slice(py, v);
    a.readwrite().make_nonwriteable();
    a
}
