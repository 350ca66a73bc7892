//! The one error type of the core.

use core::fmt;

/// Everything that can go wrong in the core.
///
/// Every fallible function of the crate returns this type. When an operation fails, the
/// object it was called on is left exactly as it was (no partial update).
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum Error {
    /// An input value was NaN or infinite. `what` names the argument.
    NonFinite {
        /// Which argument held the non-finite value.
        what: &'static str,
    },
    /// A matrix that must be symmetric positive definite was not (Cholesky failed).
    NotPositiveDefinite {
        /// Which matrix.
        what: &'static str,
    },
    /// A matrix that must be symmetric was not, beyond the tolerance.
    NotSymmetric {
        /// Which matrix.
        what: &'static str,
    },
    /// A time step or interval was zero, negative or not finite.
    InvalidTimeStep,
    /// Timestamps were not strictly increasing (or not non-decreasing where documented).
    NonMonotonicTime {
        /// Index of the first offending sample.
        index: usize,
    },
    /// A parameter was outside its valid range. `what` names it.
    InvalidParameter {
        /// Which parameter, with its valid range.
        what: &'static str,
    },
    /// The innovation failed the chi-square gate; the measurement was rejected and the
    /// state left unchanged.
    Gated {
        /// Normalised innovation squared of the rejected measurement.
        nis: f64,
    },
    /// An iteration (e.g. the Riccati solver) did not converge within its limit.
    NoConvergence {
        /// Iterations spent.
        iterations: usize,
    },
    /// Input slices had inconsistent lengths, or an output buffer was too short.
    LengthMismatch {
        /// Length that was expected.
        expected: usize,
        /// Length that was given.
        got: usize,
    },
    /// A series was too short for the requested operation.
    TooShort {
        /// Samples needed.
        needed: usize,
        /// Samples given.
        got: usize,
    },
    /// A detector or search found nothing to work with (e.g. no static segment in a run).
    NotFound {
        /// What was looked for.
        what: &'static str,
    },
    /// A kinematic Jacobian was singular: its condition number (largest over smallest
    /// singular value) is above the documented limit (`hexapod::COND_LIMIT_F64` or
    /// `COND_LIMIT_F32`), or infinite.
    SingularJacobian {
        /// Condition number of the Jacobian (`inf` when a singular value is zero).
        condition: f64,
    },
    /// A hexapod design is architecturally singular: its Jacobian is singular at every probe
    /// pose (e.g. similar base and platform hexagons), so no pose of it can be controlled.
    ArchitecturallySingular {
        /// Smallest condition number found over the probe poses.
        condition: f64,
    },
    /// Forward kinematics did not reach its tolerance.
    KinematicsNotConverged {
        /// Iterations spent.
        iterations: usize,
        /// Largest leg-length residual `max |l_i(pose) − l_i|` at the last pose, in m.
        residual_m: f64,
    },
    /// A stream's timestamps cannot be nanoseconds: their median interval is below 1 µs
    /// (a rate above 1 MHz), or the whole stream lies inside one nanosecond. Integer
    /// milliseconds or seconds passed as nanoseconds look like this.
    ImplausibleTimestamps {
        /// Which stream (`"accel"`, `"encoder"`, `"reference"`).
        stream: &'static str,
        /// Median of the positive intervals, ns (0 when every stamp is the same).
        median_interval_ns: u64,
    },
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::NonFinite { what } => write!(f, "{what} contains NaN or infinity"),
            Error::NotPositiveDefinite { what } => {
                write!(f, "{what} is not symmetric positive definite")
            }
            Error::NotSymmetric { what } => write!(f, "{what} is not symmetric"),
            Error::InvalidTimeStep => write!(f, "time step must be finite and > 0 s"),
            Error::NonMonotonicTime { index } => {
                write!(f, "timestamps are not increasing at sample {index}")
            }
            Error::InvalidParameter { what } => write!(f, "invalid parameter: {what}"),
            Error::Gated { nis } => {
                write!(
                    f,
                    "measurement rejected by the innovation gate (NIS = {nis})"
                )
            }
            Error::NoConvergence { iterations } => {
                write!(f, "no convergence after {iterations} iterations")
            }
            Error::LengthMismatch { expected, got } => {
                write!(f, "length mismatch: expected {expected}, got {got}")
            }
            Error::TooShort { needed, got } => {
                write!(
                    f,
                    "series too short: need at least {needed} samples, got {got}"
                )
            }
            Error::NotFound { what } => write!(f, "not found: {what}"),
            Error::SingularJacobian { condition } => write!(
                f,
                "kinematic Jacobian is singular (condition number {condition:.3e} above the limit)"
            ),
            Error::ArchitecturallySingular { condition } => write!(
                f,
                "hexapod design is architecturally singular (Jacobian condition number at least \
                 {condition:.3e} at every probe pose)"
            ),
            Error::KinematicsNotConverged {
                iterations,
                residual_m,
            } => write!(
                f,
                "forward kinematics did not converge: {iterations} iterations, leg residual \
                 {residual_m:.3e} m"
            ),
            Error::ImplausibleTimestamps {
                stream,
                median_interval_ns,
            } => {
                write!(
                    f,
                    "{stream} timestamps are not plausible nanoseconds: their median interval \
                     is {median_interval_ns} ns (a sampling rate above 1 MHz)"
                )?;
                // The first unit in which the interval is at least 10 µs (≤ 100 kHz).
                let unit = [(1_000_u64, "microseconds"), (1_000_000, "milliseconds")]
                    .into_iter()
                    .find(|(ns, _)| median_interval_ns.saturating_mul(*ns) >= 10_000);
                match unit {
                    Some((ns, name)) => write!(
                        f,
                        "; they look like {name}: multiply them by {ns} to give nanoseconds"
                    ),
                    None => f.write_str(
                        "; they look like whole seconds: multiply them by 1000000000 to give \
                         nanoseconds",
                    ),
                }
            }
        }
    }
}

impl core::error::Error for Error {}

/// Result alias of the crate.
pub type Result<T> = core::result::Result<T, Error>;
