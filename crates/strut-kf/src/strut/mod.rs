//! One strut: the fusion filter and its configuration, the event driver, accuracy against a
//! reference, and (behind `alloc`) the run model, run analysis, the offline driver, tuning and
//! calibration on a recorded run.

#[cfg(feature = "alloc")]
pub mod analysis;
#[cfg(feature = "alloc")]
pub mod calibration;
pub mod config;
pub mod driver;
pub mod fusion;
pub mod metrics;
#[cfg(feature = "alloc")]
pub mod offline;
#[cfg(feature = "alloc")]
pub mod run;
#[cfg(feature = "alloc")]
pub mod tune;
