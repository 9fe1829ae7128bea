//! The exception tree: every error derives from `PyankleError` (itself a `ValueError`, so callers
//! that catch `ValueError` keep working). Each Rust error maps to one class; the message is the
//! Rust error's `Display`, unchanged.

use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

create_exception!(pyankle, PyankleError, PyValueError, "Base class of every pyankle error.");
create_exception!(pyankle, GaitDataError, PyankleError, "A gait CSV or gait scaling is invalid.");
create_exception!(pyankle, ParameterError, PyankleError, "A model parameter is out of range.");
create_exception!(
    pyankle,
    OutOfReachError,
    PyankleError,
    "A torque target is beyond the actuator's reach."
);
create_exception!(
    pyankle,
    SolverError,
    PyankleError,
    "An optimisation was infeasible, unbounded or failed."
);
create_exception!(
    pyankle,
    CamDesignError,
    PyankleError,
    "A cam has no real profile or fails its checks."
);

/// `Err(GaitDataError(msg))` from any displayable Rust error.
pub fn gait_err(e: impl std::fmt::Display) -> PyErr {
    GaitDataError::new_err(e.to_string())
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("PyankleError", py.get_type::<PyankleError>())?;
    m.add("GaitDataError", py.get_type::<GaitDataError>())?;
    m.add("ParameterError", py.get_type::<ParameterError>())?;
    m.add("OutOfReachError", py.get_type::<OutOfReachError>())?;
    m.add("SolverError", py.get_type::<SolverError>())?;
    m.add("CamDesignError", py.get_type::<CamDesignError>())?;
    Ok(())
}
