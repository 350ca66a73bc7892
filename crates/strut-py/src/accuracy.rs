//! The accuracy of estimates as Python dicts (`evaluate`'s two forms): error statistics
//! (`strut_kf::strut::metrics::ErrorStats`) and the accuracy of a `fuse` result on its run
//! (`strut_kf::strut::analysis::run_accuracy`, the one accuracy of every front end).
//! Conversion only. A module of its own so that `fusion.rs`
//! (`evaluate`) and the evaluation on the twin (`eval.rs`) share it without importing each
//! other.

use pyo3::prelude::*;
use pyo3::types::PyDict;
use strut_kf::strut::metrics::ErrorStats;

use crate::error::param_err;
use crate::run::Run;

/// Error statistics as a dict (`n`, `skipped`, `mean`, `std`, `rms`, `max_abs`).
pub fn stats_dict<'py>(py: Python<'py>, s: &ErrorStats) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("n", s.n)?;
    d.set_item("skipped", s.skipped)?;
    d.set_item("mean", s.mean)?;
    d.set_item("std", s.std)?;
    d.set_item("rms", s.rms)?;
    d.set_item("max_abs", s.max_abs)?;
    Ok(d)
}

/// The accuracy of a `fuse` result on its run: position against the laser reference,
/// velocity against the truth when the run has one (`run_accuracy`).
pub fn accuracy<'py>(
    py: Python<'py>,
    estimates: &Bound<'py, PyDict>,
    run: &Run,
    smoothed: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let prefix = if smoothed { "smoothed_" } else { "" };
    let get = |k: &str| -> PyResult<Bound<'py, PyAny>> {
        estimates.get_item(k)?.ok_or_else(|| {
            param_err(format!(
                "estimates has no {k:?} (pass the dict of fuse(){})",
                if smoothed { " with smooth=True" } else { "" }
            ))
        })
    };
    let t_ns = crate::convert::times_ns(&get("t_ns")?, "estimates['t_ns']")?;
    let pos = crate::convert::array(&get(&format!("{prefix}position_m"))?, "position_m")?;
    let vel = crate::convert::array(&get(&format!("{prefix}velocity_mps"))?, "velocity_mps")?;
    let (pos, vel) = (pos.series("position_m")?, vel.series("velocity_mps")?);
    let a = strut_kf::strut::analysis::run_accuracy(
        &run.inner,
        &t_ns,
        pos,
        vel,
        strut_kf::strut::metrics::DEFAULT_MAX_REFERENCE_GAP_NS,
    );
    let position = a.position.ok_or_else(|| {
        crate::error::NotFoundError::new_err(
            "the run has no laser reference over the estimates' time span",
        )
    })?;
    let d = PyDict::new(py);
    d.set_item("position", stats_dict(py, &position)?)?;
    match &a.velocity {
        Some(v) => d.set_item("velocity", stats_dict(py, v)?)?,
        None => d.set_item("velocity", py.None())?,
    }
    Ok(d)
}
