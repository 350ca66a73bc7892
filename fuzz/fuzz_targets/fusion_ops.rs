//! The fusion filter fed arbitrary floats and timestamps: `StrutFusion` (f64 and f32),
//! `RunDriver` and `KalmanFilter` (see `src/fusion.rs` for the layout and the invariants).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| strut_fuzz::fusion::run_ops(data));
