//! The error type of the simulator.

use core::fmt;

/// Everything that can go wrong when configuring or running the simulator.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum SimError {
    /// A configuration value is out of range, NaN or infinite.
    InvalidParameter {
        /// The configuration key (dotted, as in the run metadata), e.g. `accel.rate_hz`.
        what: &'static str,
        /// What the valid range is.
        reason: &'static str,
    },
    /// The commanded motion leaves the strut's travel `[0, travel_m]`.
    OutOfTravel {
        /// Smallest commanded position, m.
        min_m: f64,
        /// Largest commanded position, m.
        max_m: f64,
        /// The strut's travel, m.
        travel_m: f64,
    },
    /// A run would hold more samples in one stream than the simulator allows.
    TooManySamples {
        /// Which stream.
        stream: &'static str,
        /// Samples it would hold.
        samples: f64,
        /// The limit.
        limit: usize,
    },
    /// No preset of this name exists (see [`crate::presets::NAMES`]).
    UnknownPreset(String),
    /// The core reported an error (e.g. an invalid accelerometer error model).
    Core(strut_kf::Error),
    /// A run seed outside its role's range, or a seed used in both roles
    /// ([`crate::family::RunSeed`]).
    SeedRole {
        /// The seed.
        seed: u64,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// A requested run length is shorter than one cycle of the motion and its settle time
    /// ([`crate::SimConfig::with_duration_s`]).
    DurationTooShort {
        /// The requested length, s.
        duration_s: f64,
        /// One cycle of the motion plus the settle time, s.
        min_s: f64,
    },
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SimError::InvalidParameter { what, reason } => write!(f, "{what} {reason}"),
            SimError::OutOfTravel {
                min_m,
                max_m,
                travel_m,
            } => write!(
                f,
                "the motion spans [{min_m} m, {max_m} m], outside the strut's travel [0 m, {travel_m} m]"
            ),
            SimError::TooManySamples {
                stream,
                samples,
                limit,
            } => write!(
                f,
                "the {stream} stream would hold {samples:.0} samples, more than the limit of {limit}"
            ),
            SimError::UnknownPreset(name) => write!(
                f,
                "unknown preset `{name}` (known: {})",
                crate::presets::NAMES.join(", ")
            ),
            SimError::Core(e) => write!(f, "core: {e}"),
            SimError::SeedRole { seed, reason } => write!(f, "run seed {seed:#x}: {reason}"),
            SimError::DurationTooShort { duration_s, min_s } => write!(
                f,
                "a run of {duration_s} s is shorter than one cycle of the motion and its settle \
                 time ({min_s} s)"
            ),
        }
    }
}

impl std::error::Error for SimError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            SimError::Core(e) => Some(e),
            _ => None,
        }
    }
}

impl From<strut_kf::Error> for SimError {
    fn from(e: strut_kf::Error) -> Self {
        SimError::Core(e)
    }
}
