//! The integration tests of strut-kf in one test binary (one link instead of eighteen); the
//! allocation-counting tests (`kalman_alloc`, `bank_alloc`) stay binaries of their own, since
//! each installs a global allocator and counts what every thread allocates.

mod accel_model;
mod allan_fit;
mod allan_golden;
mod bank_equivalence;
mod calibrate_roundtrip;
mod fault_numerics;
mod fusion_golden;
mod hexapod;
mod integrate_drift;
mod kalman_errors;
mod kalman_f32;
mod kalman_fixed;
mod kalman_golden;
mod kalman_models;
mod kalman_props;
mod old_paths;
mod sensors_quantise;
mod soak_fusion;
