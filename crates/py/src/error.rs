//! The one mapping from every handsynth crate's error to a Python exception.
//!
//! Rust's orphan rule forbids `impl From<handsynth_kinematics::Error> for PyErr` here (both
//! types are foreign), so the bindings return [`Error`], a local enum with one variant per
//! crate, and its single `From<Error> for PyErr` decides the Python class:
//!
//! * I/O failures (a file that cannot be read or written) become `FileNotFoundError`,
//!   `PermissionError` or `OSError`, with the path in the message;
//! * everything else the Rust code refuses (bad matrices, invalid models, malformed files,
//!   mismatched shapes) becomes `handsynth.HandsynthError`, a subclass of `ValueError`.
//!
//! The message is always the Rust error's `Display`, which names the file, line, frame or
//! branch at fault.

use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyPermissionError, PyValueError};
use pyo3::PyErr;

pyo3::create_exception!(
    handsynth,
    HandsynthError,
    PyValueError,
    "Raised when handsynth refuses an input: a matrix that is not a rigid transform, an invalid \
     model, a malformed file, arrays of the wrong shape. The message is the Rust library's, and \
     names the file, line, frame or branch at fault. A subclass of ValueError."
);

/// Every error the bindings can return.
#[derive(Debug)]
pub enum Error {
    /// From `handsynth-dualquat`.
    DualQuat(handsynth_dualquat::Error),
    /// From `handsynth-kinematics`.
    Kinematics(handsynth_kinematics::Error),
    /// From `handsynth-synth`.
    Synth(handsynth_synth::Error),
    /// From `handsynth-vision`.
    Vision(handsynth_vision::Error),
    /// A refusal by the bindings themselves (array shapes, argument values).
    Value(String),
    /// An error already raised on the Python side (a callback's exception), passed through.
    Python(PyErr),
}

impl Error {
    /// A [`Error::Value`] from anything printable.
    pub fn value(msg: impl Into<String>) -> Self {
        Error::Value(msg.into())
    }
}

impl From<handsynth_dualquat::Error> for Error {
    fn from(e: handsynth_dualquat::Error) -> Self {
        Error::DualQuat(e)
    }
}

impl From<handsynth_kinematics::Error> for Error {
    fn from(e: handsynth_kinematics::Error) -> Self {
        Error::Kinematics(e)
    }
}

impl From<handsynth_synth::Error> for Error {
    fn from(e: handsynth_synth::Error) -> Self {
        match e {
            // keep the kinematics mapping (I/O errors become OSError)
            handsynth_synth::Error::Kinematics(k) => Error::Kinematics(k),
            e => Error::Synth(e),
        }
    }
}

impl From<handsynth_vision::Error> for Error {
    fn from(e: handsynth_vision::Error) -> Self {
        Error::Vision(e)
    }
}

impl From<PyErr> for Error {
    fn from(e: PyErr) -> Self {
        Error::Python(e)
    }
}

fn io_to_py(message: String, source: &std::io::Error) -> PyErr {
    match source.kind() {
        std::io::ErrorKind::NotFound => PyFileNotFoundError::new_err(message),
        std::io::ErrorKind::PermissionDenied => PyPermissionError::new_err(message),
        _ => PyOSError::new_err(message),
    }
}

impl From<Error> for PyErr {
    fn from(e: Error) -> PyErr {
        match e {
            Error::DualQuat(e) => HandsynthError::new_err(e.to_string()),
            Error::Kinematics(e) => match &e {
                handsynth_kinematics::Error::Io { source, .. } => io_to_py(e.to_string(), source),
                _ => HandsynthError::new_err(e.to_string()),
            },
            Error::Synth(e) => HandsynthError::new_err(e.to_string()),
            Error::Vision(e) => match &e {
                handsynth_vision::Error::Io { source, .. } => io_to_py(e.to_string(), source),
                _ => HandsynthError::new_err(e.to_string()),
            },
            Error::Value(m) => HandsynthError::new_err(m),
            Error::Python(e) => e,
        }
    }
}

/// Results of the bindings.
pub type Result<T> = std::result::Result<T, Error>;
