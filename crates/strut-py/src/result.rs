//! `FuseResult`, what `fuse` returns: the estimate columns, the report and the filter's
//! scalars, with `to_pandas()`. Conversion only: the values are computed by
//! `strut_io::app::fuse_resolved` and `report_of_run`.

use pyo3::exceptions::{PyKeyError, PyTypeError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

/// The keys of a `FuseResult` that are not estimate columns (dict-style access, kept for one
/// release after `fuse` stopped returning a dict).
const SCALAR_KEYS: [&str; 5] = ["log_likelihood", "mean_nis", "counters", "config", "report"];

/// The result of `fuse`: one estimate per accelerometer sample (`estimates`, columns), and
/// the report of `strut fuse --json` (`report`: scalars, counters, configuration).
///
/// `to_pandas()` gives the estimates as a DataFrame. Dict-style access (`result["position_m"]`,
/// `result["report"]`, `list(result)`) works as it did when `fuse` returned a dict; it is
/// kept for one release, use `.estimates[...]` and `.report`.
#[pyclass(name = "FuseResult", module = "strut_kf._native", frozen)]
pub struct FuseResult {
    estimates: Py<PyDict>,
    report: Py<PyAny>,
    config: Py<PyAny>,
    counters: Py<PyDict>,
    log_likelihood: f64,
    mean_nis: f64,
    start_ns: Option<u64>,
}

impl FuseResult {
    /// A result of its parts (`fuse` builds it).
    pub fn new(
        estimates: Bound<'_, PyDict>,
        report: Bound<'_, PyAny>,
        config: Bound<'_, PyAny>,
        counters: Bound<'_, PyDict>,
        (log_likelihood, mean_nis): (f64, f64),
        start_ns: Option<u64>,
    ) -> Self {
        Self {
            estimates: estimates.unbind(),
            report: report.unbind(),
            config: config.unbind(),
            counters: counters.unbind(),
            log_likelihood,
            mean_nis,
            start_ns,
        }
    }
}

/// The estimate columns of `obj`: a `FuseResult`'s `estimates`, or a dict of columns (the
/// dict `fuse` returned before, or one built by hand).
pub fn estimates_of<'py>(obj: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
    if let Ok(r) = obj.cast::<FuseResult>() {
        return Ok(r.get().estimates.bind(obj.py()).clone());
    }
    obj.cast::<PyDict>().cloned().map_err(|_| {
        PyTypeError::new_err("estimates must be a fuse() result (FuseResult) or a dict of columns")
    })
}

#[pymethods]
impl FuseResult {
    /// The estimate columns as a dict of NumPy arrays, one entry per accelerometer sample:
    /// `t_ns` (int64 ns), `position_m`, `velocity_mps`, `accel_bias_mps2`,
    /// `sigma_position_m`, `sigma_velocity_mps`, `sigma_accel_bias_mps2`, `flags` (uint16,
    /// `FLAG_*` bits), `innovation_m`, `innovation_var_m2`, `nis` (NaN where no fix was
    /// applied since the previous sample), and with `smooth=True` the `smoothed_*` columns.
    #[getter]
    fn estimates<'py>(&self, py: Python<'py>) -> Bound<'py, PyDict> {
        self.estimates.bind(py).clone()
    }

    /// The report of `strut fuse --json` on the same run (a dict, `FuseReport`): the
    /// configuration's name and values, the tuning, the latency, the warnings, sample counts,
    /// the counters, the mean NIS, the log-likelihood and the accuracy against the reference
    /// (mm, mm/s).
    #[getter]
    fn report<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        self.report.bind(py).clone()
    }

    /// The configuration the filter ran with, as a configuration file's dict (`save_config`
    /// writes it).
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        self.config.bind(py).clone()
    }

    /// What the filter saw (`COUNTER_NAMES`), a dict of counts.
    #[getter]
    fn counters<'py>(&self, py: Python<'py>) -> Bound<'py, PyDict> {
        self.counters.bind(py).clone()
    }

    /// Sum of the log-likelihoods of the encoder innovations.
    #[getter]
    fn log_likelihood(&self) -> f64 {
        self.log_likelihood
    }

    /// Mean normalised innovation squared of the encoder fixes (1 for a consistent filter).
    #[getter]
    fn mean_nis(&self) -> f64 {
        self.mean_nis
    }

    /// The fused run's start, ns (the origin of the `to_pandas` index), or None.
    #[getter]
    fn start_ns(&self) -> Option<u64> {
        self.start_ns
    }

    /// The estimates as a pandas DataFrame (needs pandas: `strut_kf[pandas]`).
    ///
    /// Arguments:
    ///     absolute: index by `datetime64[ns]` absolute time (runs stamped in epoch time)
    ///         instead of `timedelta64[ns]` since the run's start.
    ///
    /// Returns:
    ///     DataFrame with one column per estimate column (`t_ns` stays an int64 column), and
    ///     `attrs` `start_ns` and `report`.
    ///
    /// Raises:
    ///     ImportError: pandas is not installed.
    #[pyo3(signature = (absolute = false))]
    fn to_pandas<'py>(slf: &Bound<'py, Self>, absolute: bool) -> PyResult<Bound<'py, PyAny>> {
        slf.py()
            .import("strut_kf._pandas")?
            .call_method1("result_to_pandas", (slf, absolute))
    }

    /// Everything as one plain dict, as `fuse` returned before this class: the estimate
    /// columns and `log_likelihood`, `mean_nis`, `counters`, `config`, `report`.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = self.estimates.bind(py).copy()?;
        for k in SCALAR_KEYS {
            d.set_item(k, self.scalar(py, k)?)?;
        }
        Ok(d)
    }

    /// The keys of dict-style access: the estimate columns, then the scalars.
    fn keys<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let l = self.estimates.bind(py).keys();
        for k in SCALAR_KEYS {
            l.append(k)?;
        }
        Ok(l)
    }

    /// `result[key]`: an estimate column or a scalar (dict-style access, kept for one release).
    fn __getitem__<'py>(&self, py: Python<'py>, key: &str) -> PyResult<Bound<'py, PyAny>> {
        if let Some(v) = self.estimates.bind(py).get_item(key)? {
            return Ok(v);
        }
        self.scalar(py, key)
    }

    /// `result.get(key, default=None)`.
    #[pyo3(signature = (key, default = None))]
    fn get<'py>(
        &self,
        py: Python<'py>,
        key: &str,
        default: Option<Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        match self.__getitem__(py, key) {
            Ok(v) => Ok(v),
            Err(e) if e.is_instance_of::<PyKeyError>(py) => {
                Ok(default.unwrap_or_else(|| py.None().into_bound(py)))
            }
            Err(e) => Err(e),
        }
    }

    fn __contains__(&self, py: Python<'_>, key: &str) -> PyResult<bool> {
        Ok(SCALAR_KEYS.contains(&key) || self.estimates.bind(py).contains(key)?)
    }

    fn __iter__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.keys(py)?.try_iter().map(Bound::into_any)
    }

    fn __len__(&self, py: Python<'_>) -> usize {
        self.estimates.bind(py).len() + SCALAR_KEYS.len()
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        let n = self
            .estimates
            .bind(py)
            .get_item("t_ns")
            .ok()
            .flatten()
            .and_then(|t| t.len().ok())
            .unwrap_or(0);
        let config = self
            .report
            .bind(py)
            .get_item("config")
            .ok()
            .and_then(|c| c.str().ok().map(|s| s.to_string()))
            .unwrap_or_default();
        let smoothed = self
            .estimates
            .bind(py)
            .contains("smoothed_position_m")
            .unwrap_or(false);
        format!(
            "FuseResult({n} estimates, config={config:?}, smoothed={}, mean_nis={:.3})",
            if smoothed { "True" } else { "False" },
            self.mean_nis
        )
    }
}

impl FuseResult {
    fn scalar<'py>(&self, py: Python<'py>, key: &str) -> PyResult<Bound<'py, PyAny>> {
        Ok(match key {
            "log_likelihood" => self.log_likelihood.into_pyobject(py)?.into_any(),
            "mean_nis" => self.mean_nis.into_pyobject(py)?.into_any(),
            "counters" => self.counters.bind(py).clone().into_any(),
            "config" => self.config.bind(py).clone(),
            "report" => self.report.bind(py).clone(),
            other => return Err(PyKeyError::new_err(other.to_owned())),
        })
    }
}
