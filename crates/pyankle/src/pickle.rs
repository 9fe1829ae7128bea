//! Pickling of the result classes as themselves: `__reduce__` returns `(cls._from_state,
//! (bytes,))`, the bytes the Rust result CBOR-encoded (every f64 exact, NaN and ±∞ included), so
//! `pickle.loads(pickle.dumps(x))` is the same class with the same arrays and methods
//! (`multiprocessing`, `joblib`). Decoding re-validates what the cores validate on construction
//! (a spring's coefficients); bytes that are not a pickled result raise `PyankleError`.

use crate::errors::PyankleError;
use pyo3::prelude::*;
use pyo3::types::PyBytes;
use serde::Serialize;
use serde::de::DeserializeOwned;

/// `(type(slf)._from_state, (cbor(inner),))`.
pub fn reduce<'py, C: pyo3::PyClass, T: Serialize>(
    slf: &Bound<'py, C>,
    inner: &T,
) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyBytes>,))> {
    let mut buf = Vec::new();
    ciborium::into_writer(inner, &mut buf).map_err(|e| {
        PyankleError::new_err(format!("cannot pickle {}: {e}", std::any::type_name::<C>()))
    })?;
    let ctor = slf.as_any().get_type().getattr("_from_state")?;
    Ok((ctor, (PyBytes::new(slf.py(), &buf),)))
}

/// The Rust result back from [`reduce`]'s bytes; `kind` names the class in the error.
pub fn restore<T: DeserializeOwned>(state: &[u8], kind: &str) -> PyResult<T> {
    ciborium::from_reader(state).map_err(|e| {
        PyankleError::new_err(format!("{kind}._from_state: not a pickled {kind} ({e})"))
    })
}
