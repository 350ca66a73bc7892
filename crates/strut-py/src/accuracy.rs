//! The accuracy of estimates as Python dicts (`evaluate`'s two forms): error statistics
//! (`strut_kf::metrics::ErrorStats`) and the accuracy of a `fuse` result on its run
//! (`strut_eval::accuracy`). Conversion only. A module of its own so that `fusion.rs`
//! (`evaluate`) and the evaluation on the twin (`eval.rs`) share it without importing each
//! other.

use pyo3::prelude::*;
use pyo3::types::PyDict;
use strut_kf::metrics::ErrorStats;

use crate::error::{PyStrutErr, param_err};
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
/// velocity against the truth when the run has one (`strut_eval::accuracy`).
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
    let trace = strut_eval::Trace {
        t_ns,
        position_m: pos.series("position_m")?.to_vec(),
        velocity_mps: vel.series("velocity_mps")?.to_vec(),
    };
    let r = &run.inner;
    let d = PyDict::new(py);
    if r.truth.is_some() {
        let a = strut_eval::accuracy(r, &trace).map_err(PyStrutErr)?;
        d.set_item("position", stats_dict(py, &a.position)?)?;
        d.set_item("velocity", stats_dict(py, &a.velocity)?)?;
    } else {
        let reference = r.reference.as_ref().ok_or_else(|| {
            crate::error::NotFoundError::new_err("the run has no laser reference")
        })?;
        let s = strut_kf::metrics::compare_to_reference(
            &trace.t_ns,
            &trace.position_m,
            &reference.t_ns,
            &reference.position_m,
            Some(&reference.valid),
            strut_eval::REFERENCE_MAX_GAP_NS,
        )
        .map_err(PyStrutErr)?;
        d.set_item("position", stats_dict(py, &s)?)?;
        d.set_item("velocity", py.None())?;
    }
    Ok(d)
}
