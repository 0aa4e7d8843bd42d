//! Rust errors as Python exceptions, with the same message.

use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::PyErr;

create_exception!(
    spatialnav,
    SpatialNavError,
    PyValueError,
    "Bad input or a failed operation in spatialnav; the message names the file, record and field."
);

create_exception!(
    spatialnav,
    InvalidActionError,
    SpatialNavError,
    "An action outside the env's action space."
);

/// Converts any displayable Rust error into a `SpatialNavError`.
pub fn to_py<E: std::fmt::Display>(e: E) -> PyErr {
    SpatialNavError::new_err(e.to_string())
}
