//! # strut-kf — strut length from an accelerometer and an encoder
//!
//! The `no_std` core of the strut-kf project: the math of Gao, Webb & Gindy, *Evaluation of a
//! Low-cost Inertial Dynamic Measurement System* (the accelerometer error model, eq. 1–3;
//! double integration and its drift, eq. 4–5; the 3-state Kalman filter with encoder
//! correction, eq. 6–9) and the numerical machinery around it.
//!
//! ## Const generics
//!
//! [`KalmanFilter<T, N, M>`](kalman::KalmanFilter): `T` is the scalar (`f32` or `f64`), `N` is
//! the number of states and `M` the number of measurements of one update.
//!
//! ## Crate features
//!
//! - `std` (default): the standard library; implies `alloc`.
//! - `alloc`: owned run model and offline drivers, for targets with an allocator but no std.
//! - `libm`: software float math for bare-metal targets. One of `std` or `libm` is required.
//!
//! No function of the core performs I/O, draws random numbers, or allocates on a per-sample
//! path. Units are SI everywhere (m, m/s, m/s², s).
#![cfg_attr(not(feature = "std"), no_std)]
#![forbid(unsafe_code)]

#[cfg(not(any(feature = "std", feature = "libm")))]
compile_error!("strut-kf needs the `std` or the `libm` feature for floating-point math");

#[cfg(feature = "alloc")]
extern crate alloc;

pub mod accel;
pub mod allan;
pub mod bank;
pub mod batch;
pub mod calibrate;
#[cfg(feature = "alloc")]
pub mod calibration;
pub mod driver;
pub mod error;
pub mod fusion;
pub mod hexapod;
pub mod integrate;
pub mod kalman;
pub mod metrics;
pub mod models;
#[cfg(feature = "alloc")]
pub mod offline;
#[cfg(feature = "alloc")]
pub mod run;
pub mod sensors;
pub mod smoother;
pub mod steady_state;
#[cfg(feature = "alloc")]
pub mod tune;

pub use error::{Error, Result};
