//! The one place where errors become Python exceptions.
//!
//! Every fallible core call is written `.map_err(PyStrutErr)?`; the single `From<PyStrutErr>
//! for PyErr` below picks the exception class. All classes derive from [`StrutError`], itself a
//! `ValueError`, so `except ValueError` keeps working for callers who do not care which.

use pyo3::create_exception;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use strut_kf::Error;
use strut_kf::filter::batch::StepError;

create_exception!(
    strut_kf._native,
    StrutError,
    PyValueError,
    "Base class of every error raised by strut_kf (a ValueError)."
);
create_exception!(
    strut_kf._native,
    NonFiniteError,
    StrutError,
    "An input held NaN or infinity where a finite value is required."
);
create_exception!(
    strut_kf._native,
    NotPositiveDefiniteError,
    StrutError,
    "A matrix that must be (semi-)definite was not (Cholesky failed)."
);
create_exception!(
    strut_kf._native,
    NotSymmetricError,
    StrutError,
    "A matrix that must be symmetric was not."
);
create_exception!(
    strut_kf._native,
    InvalidTimeStepError,
    StrutError,
    "A time step was zero, negative or not finite."
);
create_exception!(
    strut_kf._native,
    NonMonotonicTimeError,
    StrutError,
    "Timestamps went backwards."
);
create_exception!(
    strut_kf._native,
    InvalidParameterError,
    StrutError,
    "A parameter was outside its valid range."
);
create_exception!(
    strut_kf._native,
    GatedError,
    StrutError,
    "A measurement was rejected by the innovation gate (the state is unchanged)."
);
create_exception!(
    strut_kf._native,
    NoConvergenceError,
    StrutError,
    "An iteration did not converge."
);
create_exception!(
    strut_kf._native,
    LengthMismatchError,
    StrutError,
    "Inputs had inconsistent lengths."
);
create_exception!(
    strut_kf._native,
    TooShortError,
    StrutError,
    "A series was too short for the operation."
);
create_exception!(
    strut_kf._native,
    NotFoundError,
    StrutError,
    "Nothing to work with was found (e.g. no valid encoder fix)."
);
create_exception!(
    strut_kf._native,
    ShapeError,
    StrutError,
    "An array had the wrong shape (the message names the expected one)."
);
create_exception!(
    strut_kf._native,
    SingularJacobianError,
    StrutError,
    "A kinematic Jacobian was singular (its condition number is in `.condition`)."
);
create_exception!(
    strut_kf._native,
    ArchitecturallySingularError,
    StrutError,
    "A hexapod design is singular at every pose (e.g. similar base and platform hexagons)."
);

create_exception!(
    strut_kf._native,
    RunFileError,
    StrutError,
    "A run file could not be read or written (missing, not MCAP, truncated, bad message); \
     the message names the file and where."
);

/// An error of the Rust crates on its way to Python: `E` is the core's [`Error`], a batch
/// driver's [`StepError`], or the simulator's, MCAP layer's or evaluation's error. Call sites
/// write `.map_err(PyStrutErr)?` whatever the crate.
#[derive(Debug, Clone, Copy)]
pub struct PyStrutErr<E = Error>(pub E);

/// The exception for a core error, with `message` as its text.
fn exception(err: &Error, message: String) -> PyErr {
    match *err {
        Error::NonFinite { .. } => NonFiniteError::new_err(message),
        Error::NotPositiveDefinite { .. } => NotPositiveDefiniteError::new_err(message),
        Error::NotSymmetric { .. } => NotSymmetricError::new_err(message),
        Error::InvalidTimeStep => InvalidTimeStepError::new_err(message),
        Error::NonMonotonicTime { .. } => NonMonotonicTimeError::new_err(message),
        Error::InvalidParameter { .. } | Error::ImplausibleTimestamps { .. } => {
            InvalidParameterError::new_err(message)
        }
        Error::Gated { nis } => Python::attach(|py| {
            let e = GatedError::new_err(message);
            // The NIS of the rejected measurement, for callers who log it.
            let _ = e.value(py).setattr("nis", nis);
            e
        }),
        Error::NoConvergence { .. } => NoConvergenceError::new_err(message),
        Error::LengthMismatch { .. } => LengthMismatchError::new_err(message),
        Error::TooShort { .. } => TooShortError::new_err(message),
        Error::NotFound { .. } => NotFoundError::new_err(message),
        Error::SingularJacobian { condition } => Python::attach(|py| {
            let e = SingularJacobianError::new_err(message);
            let _ = e.value(py).setattr("condition", condition);
            e
        }),
        Error::ArchitecturallySingular { condition } => Python::attach(|py| {
            let e = ArchitecturallySingularError::new_err(message);
            let _ = e.value(py).setattr("condition", condition);
            e
        }),
        Error::KinematicsNotConverged {
            iterations,
            residual_m,
        } => Python::attach(|py| {
            let e = NoConvergenceError::new_err(message);
            let _ = e.value(py).setattr("iterations", iterations);
            let _ = e.value(py).setattr("residual_m", residual_m);
            e
        }),
        // `strut_kf::Error` is `#[non_exhaustive]`: a variant added later still raises the base
        // class until it gets its own.
        _ => StrutError::new_err(message),
    }
}

impl From<PyStrutErr> for PyErr {
    fn from(e: PyStrutErr) -> Self {
        exception(&e.0, e.0.to_string())
    }
}

impl From<PyStrutErr<strut_sim::SimError>> for PyErr {
    fn from(e: PyStrutErr<strut_sim::SimError>) -> Self {
        match &e.0 {
            strut_sim::SimError::Core(err) => exception(err, e.0.to_string()),
            // Unknown preset, a parameter out of range, motion out of travel, too many samples.
            _ => InvalidParameterError::new_err(e.0.to_string()),
        }
    }
}

impl From<PyStrutErr<strut_io::IoError>> for PyErr {
    fn from(e: PyStrutErr<strut_io::IoError>) -> Self {
        RunFileError::new_err(e.0.to_string())
    }
}

impl From<PyStrutErr<strut_io::config::ConfigError>> for PyErr {
    fn from(e: PyStrutErr<strut_io::config::ConfigError>) -> Self {
        match e.0 {
            strut_io::config::ConfigError::Io(io) => PyStrutErr(io).into(),
            // Not the schema (an unknown key, a wrong type) or not a valid configuration.
            other => InvalidParameterError::new_err(other.to_string()),
        }
    }
}

impl From<PyStrutErr<strut_io::app::AppError>> for PyErr {
    fn from(e: PyStrutErr<strut_io::app::AppError>) -> Self {
        use strut_io::app::AppError;
        let message = e.0.to_string();
        match e.0 {
            AppError::Usage(_) => InvalidParameterError::new_err(message),
            AppError::Config(c) => PyStrutErr(*c).into(),
            AppError::Io(io) => PyStrutErr(*io).into(),
            AppError::TooShort(_) => TooShortError::new_err(message),
            AppError::NotConverged { .. } => NoConvergenceError::new_err(message),
            AppError::Core { error, .. } => exception(&error, message),
            // The streaming pass and variants added later: a file problem.
            _ => RunFileError::new_err(message),
        }
    }
}

impl From<PyStrutErr<strut_io::fleet::FleetError>> for PyErr {
    fn from(e: PyStrutErr<strut_io::fleet::FleetError>) -> Self {
        match e.0 {
            strut_io::fleet::FleetError::Request(app) => PyStrutErr(*app).into(),
            other if other.is_usage() => InvalidParameterError::new_err(other.to_string()),
            other => RunFileError::new_err(other.to_string()),
        }
    }
}

impl From<PyStrutErr<strut_eval::EvalError>> for PyErr {
    fn from(e: PyStrutErr<strut_eval::EvalError>) -> Self {
        let message = e.0.to_string();
        match e.0 {
            strut_eval::EvalError::Sim(s) => PyStrutErr(s).into(),
            strut_eval::EvalError::Core { error, .. } => exception(&error, message),
            // The run lacks a reference, the truth, a segment at rest, …
            _ => NotFoundError::new_err(message),
        }
    }
}

impl From<PyStrutErr<StepError>> for PyErr {
    fn from(e: PyStrutErr<StepError>) -> Self {
        exception(&e.0.error, e.0.to_string())
    }
}

/// The exception for a core error at row `row` of an array argument: the message starts
/// with `row {row}:`.
pub fn at_row(row: usize, err: &Error) -> PyErr {
    exception(err, format!("row {row}: {err}"))
}

/// `ShapeError` naming the expected shape.
pub fn shape_err(name: &str, expected: &str, got: &[usize]) -> PyErr {
    ShapeError::new_err(format!(
        "{name} must have shape {expected}, got {}",
        fmt_shape(got)
    ))
}

/// A shape as Python prints it: `(3,)`, `(3, 3)`.
pub fn fmt_shape(shape: &[usize]) -> String {
    match shape {
        [] => "()".to_owned(),
        [a] => format!("({a},)"),
        _ => {
            let parts: Vec<String> = shape.iter().map(ToString::to_string).collect();
            format!("({})", parts.join(", "))
        }
    }
}

/// `TypeError` for an argument that is not a real numeric array.
pub fn dtype_err(name: &str, got: &str) -> PyErr {
    PyTypeError::new_err(format!(
        "{name} must be a real numeric array (float64; bool, int and float32 are converted), got {got}"
    ))
}

/// `InvalidParameterError` with a message of the binding (a size out of range etc.).
pub fn param_err(message: String) -> PyErr {
    InvalidParameterError::new_err(message)
}
