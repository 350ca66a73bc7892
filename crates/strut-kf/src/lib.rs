//! # strut-kf — strut length from an accelerometer and an encoder
//!
//! The `no_std` core of the strut-kf project: the math of Gao, Webb & Gindy, *Evaluation of a
//! Low-cost Inertial Dynamic Measurement System* (the accelerometer error model, eq. 1–3;
//! double integration and its drift, eq. 4–5; the 3-state Kalman filter with encoder
//! correction, eq. 6–9) and the numerical machinery around it.
//!
//! ## In a controller
//!
//! One filter a strut, built once; per accelerometer sample one `step_accel`, per encoder
//! reading one `fix_encoder` (`examples/controller.rs` runs a 10 kHz loop; `examples/smooth_run.rs`
//! smooths a recorded run offline):
//!
//! ```
//! use strut_kf::strut::fusion::{FusionConfig, StrutFusion, flags};
//!
//! let mut f = StrutFusion::<f64>::new(FusionConfig::paper())?;
//! for i in 0..1000u64 {
//!     let t_ns = i * 100_000; // 10 kHz
//!     let e = f.step_accel(t_ns, 0.0)?; // m/s²
//!     if i % 10 == 0 {
//!         f.fix_encoder(t_ns, 0.0125)?; // m, 1 kHz
//!     }
//!     assert!(e.sigma_position_m.is_finite());
//! }
//! let e = f.estimate();
//! assert!((e.position_m - 0.0125).abs() < 1e-6);
//! assert_eq!(e.flags & flags::UNINITIALISED, 0);
//! # Ok::<(), strut_kf::Error>(())
//! ```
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

pub mod error;
pub mod filter;
pub mod hexapod;
mod num;
pub mod sensor;
pub mod strut;

// The paths before the modules were grouped into `filter`, `sensor` and `strut` (0.3): kept as
// re-exports for one release (CHANGELOG), hidden from the documentation.
#[cfg(feature = "alloc")]
#[doc(hidden)]
pub use filter::bank;
#[doc(hidden)]
pub use filter::{batch, kalman, models, smoother, steady_state};
#[doc(hidden)]
pub use sensor::{accel, allan, calibrate, integrate, quantisers as sensors};
#[cfg(feature = "alloc")]
#[doc(hidden)]
pub use strut::{calibration, offline, run, tune};
#[doc(hidden)]
pub use strut::{driver, fusion, metrics};

pub use error::{Error, Result};
