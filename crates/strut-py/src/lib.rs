//! Python bindings of strut-kf: the extension module `strut_kf._native`.
//!
//! Bindings only — argument conversion (`convert`), GIL release, error mapping ([`error`]).
//! Every function calls the Rust API of `strut_kf` (the batch loops are
//! `strut_kf::filter::batch`); the binding holds no logic of its own.
//!
//! `KalmanFilter` supports `N` = 1…9 states and `M` = 1…6 measurement dimensions, each size
//! pair a monomorphised core filter chosen at run time (`dispatch`).

mod accuracy;
mod app;
mod config;
mod convert;
mod dispatch;
pub mod error;
mod eval;
mod fleet;
mod fusion;
mod hexapod;
mod hexapod_run;
mod kalman;
mod models;
mod pool;
mod progress;
mod result;
mod ros2;
mod run;
mod sensors;

use pyo3::prelude::*;

/// The native module; `strut_kf/__init__.py` re-exports it by name.
#[pymodule]
mod _native {
    use pyo3::prelude::*;

    #[pymodule_export]
    use crate::app::{calibrate, fuse_file, tune};
    #[pymodule_export]
    use crate::config::{load_config, save_config};
    #[pymodule_export]
    use crate::eval::{
        PaperTable, inertial_only, paper_table, precorrect, q_sweep, rest_segments, twin_best,
    };
    #[pymodule_export]
    use crate::fleet::{fleet_fuse, fleet_plan, fleet_summary};
    #[pymodule_export]
    use crate::fusion::{Estimate, FixOutcome, StrutFusion, evaluate, fuse, reference_errors};
    #[pymodule_export]
    use crate::hexapod::Hexapod;
    #[pymodule_export]
    use crate::hexapod_run::{HexapodRun, calibrate_hexapod, fuse_hexapod, read_hexapod_run};
    #[pymodule_export]
    use crate::kalman::{
        Innovation, KalmanFilter, batch_filter, batch_filter_ll, batch_filter_many, rts_smooth,
        steady_state_gain,
    };
    #[pymodule_export]
    use crate::models::{
        allan_analysis, allan_deviation, constant_acceleration, constant_acceleration_discrete,
        constant_velocity, constant_velocity_discrete, paper_f, paper_q, paper_q_printed,
    };
    #[pymodule_export]
    use crate::pool::{output_pool_info, release_output_pool, set_output_pool};
    #[pymodule_export]
    use crate::result::FuseResult;
    #[pymodule_export]
    use crate::run::{Run, presets, read_run, simulate, write_run};
    #[pymodule_export]
    use crate::sensors::{
        AccelErrorModel, Adc, Encoder, delta_a_p_from_static, detect_static, double_integrate,
        fit_against_encoder, fit_tumble, random_walk_sigma, static_mean,
    };

    #[pymodule_init]
    fn init(m: &Bound<'_, PyModule>) -> PyResult<()> {
        crate::pool::init_from_env(m.py())?;
        super::add_constants(m)
    }
}

fn add_constants(m: &Bound<'_, PyModule>) -> PyResult<()> {
    use error::{
        ArchitecturallySingularError, GatedError, InvalidParameterError, InvalidTimeStepError,
        LengthMismatchError, NoConvergenceError, NonFiniteError, NonMonotonicTimeError,
        NotFoundError, NotPositiveDefiniteError, NotSymmetricError, RunFileError, ShapeError,
        SingularJacobianError, StrutError, TooShortError,
    };
    use strut_kf::strut::fusion::flags;
    let py = m.py();
    m.add("StrutError", py.get_type::<StrutError>())?;
    m.add("NonFiniteError", py.get_type::<NonFiniteError>())?;
    m.add(
        "NotPositiveDefiniteError",
        py.get_type::<NotPositiveDefiniteError>(),
    )?;
    m.add("NotSymmetricError", py.get_type::<NotSymmetricError>())?;
    m.add(
        "InvalidTimeStepError",
        py.get_type::<InvalidTimeStepError>(),
    )?;
    m.add(
        "NonMonotonicTimeError",
        py.get_type::<NonMonotonicTimeError>(),
    )?;
    m.add(
        "InvalidParameterError",
        py.get_type::<InvalidParameterError>(),
    )?;
    m.add("GatedError", py.get_type::<GatedError>())?;
    m.add("NoConvergenceError", py.get_type::<NoConvergenceError>())?;
    m.add("LengthMismatchError", py.get_type::<LengthMismatchError>())?;
    m.add("TooShortError", py.get_type::<TooShortError>())?;
    m.add("NotFoundError", py.get_type::<NotFoundError>())?;
    m.add("ShapeError", py.get_type::<ShapeError>())?;
    m.add("RunFileError", py.get_type::<RunFileError>())?;
    m.add(
        "SingularJacobianError",
        py.get_type::<SingularJacobianError>(),
    )?;
    m.add(
        "ArchitecturallySingularError",
        py.get_type::<ArchitecturallySingularError>(),
    )?;
    // The flag constants come from the core's one list of bit names: `FLAG_<NAME>` is bit i
    // of `flags::NAMES[i]` (`FLAG_FIX`, …, `FLAG_INVALID_INPUT`, …, `FLAG_REINITIALISED`).
    for (i, name) in flags::NAMES.iter().enumerate() {
        m.add(format!("FLAG_{}", name.to_uppercase()), 1u16 << i)?;
    }
    // The core's name of bit 3, kept for scripts written before the names were unified.
    m.add("FLAG_ACCEL_INVALID", flags::ACCEL_INVALID)?;
    m.add(
        "COUNTER_NAMES",
        strut_kf::strut::fusion::FusionCounters::NAMES.to_vec(),
    )?;
    m.add("FLAG_NAMES", flags::NAMES.to_vec())?;
    m.add("MAX_STATES", convert::MAX_N)?;
    m.add("MAX_MEASUREMENTS", convert::MAX_M)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
