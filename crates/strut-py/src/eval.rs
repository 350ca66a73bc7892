//! `paper_table`, `q_sweep`, `twin_best`, `inertial_only`, `precorrect` (`strut_eval`: the
//! paper's evaluation on the twin). Conversion only.

use std::sync::Mutex;

use numpy::IntoPyArray;
use numpy::ndarray::{Array1, Array2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use strut_eval::{PaperTable as CorePaperTable, Summary};
use strut_kf::strut::fusion::FusionConfig;
use strut_sim::SimConfig;

use crate::config::config_dict;
use crate::error::{PyStrutErr, param_err};
use crate::run::{Run, sim_config};

/// The best configurations already tuned in this process, by simulator configuration and
/// calibration seed (tuning takes seconds; the result depends on nothing else).
static TWIN_BEST: Mutex<Vec<(SimConfig, u64, FusionConfig<f64>)>> = Mutex::new(Vec::new());

/// The simulator-tuned filter of the paper's table (`strut_eval::twin_best`) for a
/// simulated run: tuned on the twin that made it, not on the run. For a real machine's runs
/// use `tune` or `fuse`'s default `"auto"`. Cached per process.
///
/// Raises:
///     InvalidParameterError: the run is not simulated (no `sim.name` metadata).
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

fn summary(py: Python<'_>, s: Summary) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("mean", s.mean)?;
    d.set_item("ci95", s.ci95)?;
    Ok(d)
}

/// The paper's accuracy table on the twin (`strut_eval::paper_table`); `str()` is the
/// markdown table (with the paper's published figures for `gao2007`).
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
    /// One dict a method: `name`, `paper_std_mm` (or None) and `pos_std_mm`,
    /// `pos_rms_mm`, `pos_max_mm`, `vel_std_mmps`, `vel_rms_mmps`, `vel_max_mmps`,
    /// each `{"mean", "ci95"}` over the seeds (mm, mm/s).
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
    /// The twin-tuned forward configuration (`twin_best`), every field.
    #[getter]
    fn best<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        config_dict(py, &self.inner.best)
    }
    /// The twin-tuned smoothing configuration of the table's smoothed row.
    #[getter]
    fn best_smooth<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        config_dict(py, &self.inner.best_smooth)
    }
    /// Everything above as one dict.
    ///
    /// Returns:
    ///     `preset`, `seeds`, `calibration_seed`, `rows`, `best`, `best_smooth`.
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

/// The paper's table (Sec. IV) on the twin: raw / pre-corrected inertial, encoder only,
/// the paper's KF on raw and pre-corrected data, the project's best forward and smoothed
/// filters, each over many seeds (mean ± 95 % CI). Runs on all cores.
///
/// Arguments:
///     preset: the twin's preset.
///     seeds: a number `N` (seeds `0..N-1`, default 20) or the list of seeds.
///     calibration_seed: seed of the run the best filters are tuned on (not evaluated).
///     progress: True for a progress bar over the seeds (tqdm when it is installed, else a
///         line on stderr every second), or a callable `progress(done, total)` called after
///         each seed (from worker threads); None or False for silence.
///
/// Returns:
///     The table.
///
/// Raises:
///     InvalidParameterError: unknown preset. NotFoundError: no seed.
#[pyfunction]
#[pyo3(signature = (preset = "gao2007", seeds = None, *, calibration_seed = 1000,
                    progress = None))]
pub fn paper_table(
    py: Python<'_>,
    preset: &str,
    seeds: Option<&Bound<'_, PyAny>>,
    calibration_seed: u64,
    progress: Option<&Bound<'_, PyAny>>,
) -> PyResult<PaperTable> {
    let seeds: Vec<u64> = match seeds {
        None => (0..20).collect(),
        Some(s) => match s.extract::<u64>() {
            Ok(n) => (0..n).collect(),
            Err(_) => s.extract::<Vec<u64>>()?,
        },
    };
    let sim = sim_config(preset, None)?;
    let bar = crate::progress::Bar::new(py, progress, seeds.len(), "paper table", "seed")?;
    let report = |done: usize, total: usize| bar.report(done, total);
    let result = py
        .detach(|| strut_eval::paper_table_with_progress(&sim, &seeds, calibration_seed, &report));
    bar.close(py)?;
    Ok(PaperTable {
        inner: result.map_err(PyStrutErr)?,
    })
}

/// The data of the paper's Fig. 7 (`strut_eval::q_sweep`): the paper's filter on the
/// pre-corrected run for each `Q(0)`.
///
/// Arguments:
///     run: a run with truth.
///     q0s: the `Q(0)` values, m²/s⁴ (default the paper's 100², 1², 0.01²).
///
/// Returns:
///     dict `q0s` `(k,)`, `t_ns` `(n,)`, `true_velocity_mps` `(n,)` and
///     `velocity_mps` `(k, n)`.
///
/// Raises:
///     NotFoundError: the run has no truth or no rest segment.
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
    d.set_item("t_ns", crate::convert::times_out(py, &sw.t_ns)?)?;
    d.set_item(
        "true_velocity_mps",
        Array1::from(sw.true_velocity_mps).into_pyarray(py),
    )?;
    d.set_item("velocity_mps", v.into_pyarray(py))?;
    Ok(d)
}

/// Pure inertial position and velocity (eq. 4–5; `strut_eval::inertial_only`):
/// trapezoidal double integration from rest at the first valid encoder position.
///
/// Arguments:
///     run: the run.
///
/// Returns:
///     dict `t_ns` (uint64), `position_m`, `velocity_mps`.
///
/// Raises:
///     NotFoundError: no valid accelerometer or encoder sample.
#[pyfunction]
pub fn inertial_only<'py>(py: Python<'py>, run: &Run) -> PyResult<Bound<'py, PyDict>> {
    let tr = strut_eval::inertial_only(&run.inner).map_err(PyStrutErr)?;
    let d = PyDict::new(py);
    d.set_item("t_ns", crate::convert::times_out(py, &tr.t_ns)?)?;
    d.set_item("position_m", Array1::from(tr.position_m).into_pyarray(py))?;
    d.set_item(
        "velocity_mps",
        Array1::from(tr.velocity_mps).into_pyarray(py),
    )?;
    Ok(d)
}

/// The run with δa_p of eq. (3), estimated from the accelerometer at rest, removed
/// (`strut_eval::precorrect`).
///
/// Arguments:
///     run: the run.
///
/// Returns:
///     `(corrected_run, (delta_a_p_mps2, std_unc_mps2))`.
///
/// Raises:
///     NotFoundError: the run has no segment at rest.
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

/// The accelerometer samples taken while the strut stood still (`strut_eval::rest_segments`,
/// what `strut calibrate` and the pre-correction use): the encoder moved by at most
/// `tolerance_m` within `±window_s` of the sample, and the sample is valid.
///
/// Arguments:
///     run: the Run.
///     window_s: half-width of the window the encoder must be still in, s.
///     tolerance_m: most encoder movement that counts as still, m.
///     min_len: fewest accelerometer samples a segment must hold.
///
/// Returns:
///     list of `(start, end)` index ranges `[start, end)` of the accelerometer stream, in
///     time order (empty when the run never rests).
#[pyfunction]
#[pyo3(signature = (run, window_s = 0.05, tolerance_m = 1e-6, min_len = 100))]
pub fn rest_segments(
    run: &Run,
    window_s: f64,
    tolerance_m: f64,
    min_len: usize,
) -> Vec<(usize, usize)> {
    let opts = strut_kf::strut::analysis::RestOptions {
        window_s,
        tolerance_m,
        min_samples: min_len,
    };
    strut_kf::strut::analysis::rest_segments(&run.inner, &opts)
        .into_iter()
        .map(|s| (s.start, s.end))
        .collect()
}
