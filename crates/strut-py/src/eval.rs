//! `paper_table`, `q_sweep`, `twin_best` (`strut_eval`), and the `Run` form
//! configuration and of `evaluate`. Conversion only.

use std::sync::Mutex;

use numpy::IntoPyArray;
use numpy::ndarray::{Array1, Array2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use strut_eval::{PaperTable as CorePaperTable, Summary};
use strut_kf::fusion::FusionConfig;
use strut_kf::metrics::ErrorStats;
use strut_sim::SimConfig;

use crate::config::config_dict;
use crate::error::{PyStrutErr, param_err};
use crate::run::{Run, sim_config};

/// The best configurations already tuned in this process, by simulator configuration and
/// calibration seed (tuning takes seconds; the result depends on nothing else).
static TWIN_BEST: Mutex<Vec<(SimConfig, u64, FusionConfig<f64>)>> = Mutex::new(Vec::new());

/// The simulator-tuned filter of the paper's table (`strut_eval::twin_best`) for a simulated
/// run: tuned on the twin that made `run` (`simulate`, else the preset its `sim.name`
/// metadata names), not on the run itself. For runs of a real machine use `tune` (with a
/// reference) or `fuse`'s default `"auto"`. Returns the configuration as a dict.
#[pyfunction]
#[pyo3(signature = (run, calibration_seed = 1000))]
pub fn twin_best<'py>(
    py: Python<'py>,
    run: &Run,
    calibration_seed: u64,
) -> PyResult<Bound<'py, PyAny>> {
    let sim = if let Some(s) = &run.sim {
        s.clone()
    } else {
        let name = run.inner.meta("sim.name").ok_or_else(|| {
            param_err(
                "twin_best needs a simulated run (its simulator configuration is what the \
                 filter is tuned on); this run has no sim.name metadata"
                    .to_owned(),
            )
        })?;
        sim_config(name, None)?
    };
    let cached = TWIN_BEST.lock().ok().and_then(|cache| {
        cache
            .iter()
            .find(|(s, seed, _)| *s == sim && *seed == calibration_seed)
            .map(|(_, _, c)| *c)
    });
    let best = if let Some(c) = cached {
        c
    } else {
        let (fwd, _) = py
            .detach(|| strut_eval::twin_best(&sim, calibration_seed))
            .map_err(PyStrutErr)?;
        if let Ok(mut cache) = TWIN_BEST.lock() {
            cache.push((sim, calibration_seed, fwd));
        }
        fwd
    };
    config_dict(py, &best)
}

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

fn summary(py: Python<'_>, s: Summary) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("mean", s.mean)?;
    d.set_item("ci95", s.ci95)?;
    Ok(d)
}

/// The paper's accuracy table on the twin (`strut_eval::paper_table`).
#[pyclass(name = "PaperTable", module = "strut_kf._native", frozen)]
pub struct PaperTable {
    inner: CorePaperTable,
}

#[pymethods]
impl PaperTable {
    /// Preset of the twin.
    #[getter]
    fn preset(&self) -> &str {
        &self.inner.preset
    }
    /// Seeds evaluated.
    #[getter]
    fn seeds(&self) -> Vec<u64> {
        self.inner.seeds.clone()
    }
    /// Seed of the calibration run.
    #[getter]
    fn calibration_seed(&self) -> u64 {
        self.inner.calibration_seed
    }
    /// The rows as dicts (`name`, `paper_std_mm`, and `pos_std_mm`, `pos_rms_mm`,
    /// `pos_max_mm`, `vel_std_mmps`, `vel_rms_mmps`, `vel_max_mmps`, each `{mean, ci95}`).
    #[getter]
    fn rows<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        self.inner
            .rows
            .iter()
            .map(|r| {
                let d = PyDict::new(py);
                d.set_item("name", r.name)?;
                d.set_item("paper_std_mm", r.paper_std_mm)?;
                d.set_item("pos_std_mm", summary(py, r.pos_std_mm)?)?;
                d.set_item("pos_rms_mm", summary(py, r.pos_rms_mm)?)?;
                d.set_item("pos_max_mm", summary(py, r.pos_max_mm)?)?;
                d.set_item("vel_std_mmps", summary(py, r.vel_std_mmps)?)?;
                d.set_item("vel_rms_mmps", summary(py, r.vel_rms_mmps)?)?;
                d.set_item("vel_max_mmps", summary(py, r.vel_max_mmps)?)?;
                Ok(d)
            })
            .collect()
    }
    /// The best forward configuration (a `fuse` config dict).
    #[getter]
    fn best<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        config_dict(py, &self.inner.best)
    }
    /// The best smoothing configuration.
    #[getter]
    fn best_smooth<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        config_dict(py, &self.inner.best_smooth)
    }
    /// Everything as one dict.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("preset", self.preset())?;
        d.set_item("seeds", self.seeds())?;
        d.set_item("calibration_seed", self.calibration_seed())?;
        d.set_item("rows", self.rows(py)?)?;
        d.set_item("best", self.best(py)?)?;
        d.set_item("best_smooth", self.best_smooth(py)?)?;
        Ok(d)
    }
    /// The table as markdown.
    fn __str__(&self) -> String {
        self.inner.to_string()
    }
    fn __repr__(&self) -> String {
        format!(
            "PaperTable(preset={:?}, seeds={}, calibration_seed={})",
            self.inner.preset,
            self.inner.seeds.len(),
            self.inner.calibration_seed
        )
    }
}

/// The paper's table on the twin over seeds `0..seeds` (or the given list).
#[pyfunction]
#[pyo3(signature = (preset = "gao2007", seeds = None, *, calibration_seed = 1000))]
pub fn paper_table(
    py: Python<'_>,
    preset: &str,
    seeds: Option<&Bound<'_, PyAny>>,
    calibration_seed: u64,
) -> PyResult<PaperTable> {
    let seeds: Vec<u64> = match seeds {
        None => (0..20).collect(),
        Some(s) => match s.extract::<u64>() {
            Ok(n) => (0..n).collect(),
            Err(_) => s.extract::<Vec<u64>>()?,
        },
    };
    let sim = sim_config(preset, None)?;
    let inner = py
        .detach(|| strut_eval::paper_table(&sim, &seeds, calibration_seed))
        .map_err(PyStrutErr)?;
    Ok(PaperTable { inner })
}

/// The data of the paper's Fig. 7 (`strut_eval::q_sweep`).
#[pyfunction]
#[pyo3(signature = (run, q0s = None))]
pub fn q_sweep<'py>(
    py: Python<'py>,
    run: &Run,
    q0s: Option<Vec<f64>>,
) -> PyResult<Bound<'py, PyDict>> {
    let q0s = q0s.unwrap_or_else(|| vec![1e4, 1.0, 1e-4]);
    let sw = py
        .detach(|| strut_eval::q_sweep(&run.inner, &q0s))
        .map_err(PyStrutErr)?;
    let n = sw.velocity_mps.first().map_or(0, Vec::len);
    let mut v = Array2::<f64>::zeros((sw.q0s.len(), n));
    for (i, row) in sw.velocity_mps.iter().enumerate() {
        if row.len() != n {
            return Err(param_err("q_sweep rows differ in length".to_owned()));
        }
        v.row_mut(i).assign(&Array1::from(row.clone()));
    }
    let d = PyDict::new(py);
    d.set_item("q0s", Array1::from(sw.q0s).into_pyarray(py))?;
    d.set_item("t_ns", Array1::from(sw.t_ns).into_pyarray(py))?;
    d.set_item(
        "true_velocity_mps",
        Array1::from(sw.true_velocity_mps).into_pyarray(py),
    )?;
    d.set_item("velocity_mps", v.into_pyarray(py))?;
    Ok(d)
}

/// Pure inertial position and velocity of a run (`strut_eval::inertial_only`: trapezoidal
/// double integration from rest at the first encoder position).
#[pyfunction]
pub fn inertial_only<'py>(py: Python<'py>, run: &Run) -> PyResult<Bound<'py, PyDict>> {
    let tr = strut_eval::inertial_only(&run.inner).map_err(PyStrutErr)?;
    let d = PyDict::new(py);
    d.set_item("t_ns", Array1::from(tr.t_ns).into_pyarray(py))?;
    d.set_item("position_m", Array1::from(tr.position_m).into_pyarray(py))?;
    d.set_item(
        "velocity_mps",
        Array1::from(tr.velocity_mps).into_pyarray(py),
    )?;
    Ok(d)
}

/// The run with δa_p of eq. (3) (estimated at rest) removed from the accelerometer
/// (`strut_eval::precorrect`), and that estimate `(value_mps2, std_unc_mps2)`.
#[pyfunction]
pub fn precorrect(run: &Run) -> PyResult<(Run, (f64, f64))> {
    let (inner, est) = strut_eval::precorrect(&run.inner).map_err(PyStrutErr)?;
    Ok((
        Run {
            inner,
            sim: run.sim.clone(),
        },
        (est.value, est.std_unc),
    ))
}
