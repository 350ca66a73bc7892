//! `StrutFusion` (streaming), `fuse` (`strut_kf::strut::offline::fuse_run`) and `evaluate`
//! (`strut_kf::strut::metrics::compare_to_reference`).

use numpy::IntoPyArray;
use numpy::ndarray::Array1;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use strut_io::app::{ConfigChoice, fuse_resolved, report_json, report_of_run};
use strut_kf::strut::fusion;
use strut_kf::strut::metrics;
use strut_kf::strut::run::{AccelStream, PositionStream, Run};

use crate::config::{
    choice_from, config_dict, config_file_dict, config_from, json_value, resolved_file, warn_all,
};
use crate::convert::{array, mask, times_ns, times_out};
use crate::error::{PyStrutErr, param_err, shape_err};

/// One fused estimate of the strut (SI units): what `StrutFusion.step_accel` and
/// `estimate()` return. Attributes: `t_ns`, `position_m`, `velocity_mps`, `accel_bias_mps2`,
/// their σ (`sigma_*`) and `flags` (`FLAG_*` bits).
#[pyclass(name = "Estimate", module = "strut_kf._native", frozen, get_all)]
#[derive(Clone, Copy)]
pub struct Estimate {
    /// Time on the run clock, ns.
    t_ns: u64,
    /// Strut extension, m.
    position_m: f64,
    /// Velocity, m/s.
    velocity_mps: f64,
    /// Accelerometer bias estimate, m/s².
    accel_bias_mps2: f64,
    /// σ of position, m.
    sigma_position_m: f64,
    /// σ of velocity, m/s.
    sigma_velocity_mps: f64,
    /// σ of the bias, m/s².
    sigma_accel_bias_mps2: f64,
    /// Flag bits (`FLAG_*`).
    flags: u16,
}

impl From<fusion::Estimate<f64>> for Estimate {
    fn from(e: fusion::Estimate<f64>) -> Self {
        Self {
            t_ns: e.t_ns,
            position_m: e.position_m,
            velocity_mps: e.velocity_mps,
            accel_bias_mps2: e.accel_bias_mps2,
            sigma_position_m: e.sigma_position_m,
            sigma_velocity_mps: e.sigma_velocity_mps,
            sigma_accel_bias_mps2: e.sigma_accel_bias_mps2,
            flags: e.flags,
        }
    }
}

#[pymethods]
impl Estimate {
    fn __repr__(&self) -> String {
        format!(
            "Estimate(t_ns={}, position_m={}, velocity_mps={}, accel_bias_mps2={}, flags={})",
            self.t_ns, self.position_m, self.velocity_mps, self.accel_bias_mps2, self.flags
        )
    }
}

/// The outcome of an applied encoder fix: `innovation_m` (m), `innovation_var_m2` (m²),
/// `nis` (normalised innovation squared) and `log_likelihood` of the innovation.
#[pyclass(name = "FixOutcome", module = "strut_kf._native", frozen, get_all)]
#[derive(Clone, Copy)]
pub struct FixOutcome {
    /// Innovation, m.
    innovation_m: f64,
    /// Innovation variance, m².
    innovation_var_m2: f64,
    /// NIS.
    nis: f64,
    /// Log-likelihood of the innovation.
    log_likelihood: f64,
}

#[pymethods]
impl FixOutcome {
    fn __repr__(&self) -> String {
        format!(
            "FixOutcome(innovation_m={}, innovation_var_m2={}, nis={})",
            self.innovation_m, self.innovation_var_m2, self.nis
        )
    }
}

/// The paper's streaming inertial/encoder fusion filter (Sec. IV), closed loop, for one
/// sample at a time (`strut_kf::strut::fusion::StrutFusion`).
///
/// Arguments:
///     config: "paper" or None for the paper's configuration, a configuration file's path
///         (`strut tune -o`, `save_config`), or a dict of the file's keys overriding the
///         paper's (e.g. `{"gate_chi2": 9.0}`). "auto" needs a run: use `tune` or `fuse`.
///
/// A NaN or infinite input on either stream is a missing sample, never an exception: it is
/// counted (`counters`), flagged on the estimate and skipped (the core's one NaN policy).
///
/// Raises:
///     InvalidParameterError: an unknown key (named), an invalid value, "auto", "best".
///     TypeError: not a str, path or dict. RunFileError: the file cannot be read.
#[pyclass(name = "StrutFusion", module = "strut_kf._native")]
pub struct StrutFusion {
    inner: fusion::StrutFusion<f64>,
}

#[pymethods]
impl StrutFusion {
    #[new]
    #[pyo3(signature = (config = None))]
    fn new(config: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let cfg = config_from(config)?;
        Ok(Self {
            inner: fusion::StrutFusion::new(cfg).map_err(PyStrutErr)?,
        })
    }

    /// The configuration as a dict.
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        config_dict(py, self.inner.config())
    }

    /// One accelerometer sample at `t_ns` (int ns): `accel_mps2` along the strut, m/s².
    ///
    /// A NaN, infinite or beyond-full-scale sample is skipped (the last valid acceleration is
    /// held), counted in `accel_invalid` and flagged `FLAG_INVALID_INPUT` on the estimate.
    ///
    /// Returns:
    ///     Estimate after the sample.
    ///
    /// Raises:
    ///     NonMonotonicTimeError: time went backwards (nothing changed).
    fn step_accel(&mut self, t_ns: u64, accel_mps2: f64) -> PyResult<Estimate> {
        Ok(self
            .inner
            .step_accel(t_ns, accel_mps2)
            .map_err(PyStrutErr)?
            .into())
    }

    /// One encoder fix: the strut extension `position_m` (m) measured at `t_ns` (int ns).
    /// A fix earlier than the filter's time by at most `max_latency_s` is applied as a
    /// delayed fix.
    ///
    /// Returns:
    ///     FixOutcome of the applied fix, or None when `position_m` is NaN or infinite: the
    ///     fix is skipped, counted in `encoder_invalid` and flagged `FLAG_ENCODER_INVALID`,
    ///     as `step_accel` skips a non-finite sample (the core's one NaN policy).
    ///
    /// Raises:
    ///     GatedError: rejected by the innovation gate (its `nis` attached; state unchanged).
    ///     NonMonotonicTimeError: older than the latency limit.
    fn fix_encoder(&mut self, t_ns: u64, position_m: f64) -> PyResult<Option<FixOutcome>> {
        match self.inner.fix_encoder(t_ns, position_m) {
            Ok(o) => Ok(Some(FixOutcome {
                innovation_m: o.innovation_m,
                innovation_var_m2: o.innovation_var_m2,
                nis: o.nis,
                log_likelihood: o.log_likelihood(),
            })),
            // Skipped, counted and flagged by the core (its documented policy for NaN).
            Err(strut_kf::Error::NonFinite { .. }) => Ok(None),
            Err(e) => Err(PyStrutErr(e).into()),
        }
    }

    /// Advances the clock to `t_ns` (int ns) without a sample, integrating with the last
    /// acceleration held.
    ///
    /// Raises:
    ///     NonMonotonicTimeError: time went backwards (nothing changed).
    fn advance_to(&mut self, t_ns: u64) -> PyResult<()> {
        self.inner.advance_to(t_ns).map_err(PyStrutErr)?;
        Ok(())
    }

    /// The current estimate (Estimate).
    fn estimate(&self) -> Estimate {
        self.inner.estimate().into()
    }

    /// Back to the uninitialised state (configuration and counters kept).
    fn reset(&mut self) -> PyResult<()> {
        self.inner.reset().map_err(PyStrutErr)?;
        Ok(())
    }

    /// True once the first encoder fix set the position.
    #[getter]
    fn is_initialised(&self) -> bool {
        self.inner.is_initialised()
    }

    /// Filter time, ns (None before any sample).
    #[getter]
    fn time_ns(&self) -> Option<u64> {
        self.inner.time_ns()
    }

    /// Full state `[p, v, c, d, a]` (`c = −accel_bias`, `d` the drive's deflection, `a` the
    /// end's acceleration in the measurement form, else 0).
    #[getter]
    fn state<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        Array1::from(self.inner.state().as_slice().to_vec()).into_pyarray(py)
    }

    /// Full-state covariance, shape (5, 5), in the units of `state`.
    #[getter]
    fn covariance<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        const N: usize = fusion::STATES;
        let mut v = vec![0.0; N * N];
        crate::convert::rows_of(self.inner.covariance(), &mut v);
        numpy::ndarray::Array2::from_shape_vec((N, N), v)
            .map(|a| a.into_pyarray(py))
            .map_err(|e| param_err(e.to_string()))
    }

    /// What the filter has seen, as a dict of counts (`COUNTER_NAMES`).
    #[getter]
    fn counters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        counters_dict(py, self.inner.counters())
    }
}

pub fn counters_dict<'py>(
    py: Python<'py>,
    c: &fusion::FusionCounters,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, v) in c.named() {
        d.set_item(name, v)?;
    }
    Ok(d)
}

/// Columns of a series of estimates into `d`, each key prefixed with `prefix`.
fn estimate_columns(
    py: Python<'_>,
    d: &Bound<'_, PyDict>,
    prefix: &str,
    es: &[fusion::Estimate<f64>],
) -> PyResult<()> {
    let col = |f: fn(&fusion::Estimate<f64>) -> f64| -> Vec<f64> { es.iter().map(f).collect() };
    for (name, v) in [
        ("position_m", col(|e| e.position_m)),
        ("velocity_mps", col(|e| e.velocity_mps)),
        ("accel_bias_mps2", col(|e| e.accel_bias_mps2)),
        ("sigma_position_m", col(|e| e.sigma_position_m)),
        ("sigma_velocity_mps", col(|e| e.sigma_velocity_mps)),
        ("sigma_accel_bias_mps2", col(|e| e.sigma_accel_bias_mps2)),
    ] {
        d.set_item(format!("{prefix}{name}"), Array1::from(v).into_pyarray(py))?;
    }
    Ok(())
}

/// A run of the four arrays (`fuse(accel_t_ns, accel_mps2, encoder_t_ns, encoder_pos_m)`).
fn run_of_arrays(
    accel_t_ns: &Bound<'_, PyAny>,
    accel_mps2: Option<&Bound<'_, PyAny>>,
    encoder_t_ns: Option<&Bound<'_, PyAny>>,
    encoder_pos_m: Option<&Bound<'_, PyAny>>,
    accel_valid: Option<&Bound<'_, PyAny>>,
    encoder_valid: Option<&Bound<'_, PyAny>>,
) -> PyResult<Run> {
    let missing = |name: &str| {
        pyo3::exceptions::PyTypeError::new_err(format!(
            "fuse() needs a Run or the four arrays; {name} is missing"
        ))
    };
    let accel_mps2 = accel_mps2.ok_or_else(|| missing("accel_mps2"))?;
    let encoder_t_ns = encoder_t_ns.ok_or_else(|| missing("encoder_t_ns"))?;
    let encoder_pos_m = encoder_pos_m.ok_or_else(|| missing("encoder_pos_m"))?;
    let at = times_ns(accel_t_ns, "accel_t_ns")?;
    let a = array(accel_mps2, "accel_mps2")?;
    let av = a.series("accel_mps2")?;
    if av.len() != at.len() {
        return Err(shape_err(
            "accel_mps2",
            &format!("({},)", at.len()),
            &a.shape,
        ));
    }
    let et = times_ns(encoder_t_ns, "encoder_t_ns")?;
    let e = array(encoder_pos_m, "encoder_pos_m")?;
    let ev = e.series("encoder_pos_m")?;
    if ev.len() != et.len() {
        return Err(shape_err(
            "encoder_pos_m",
            &format!("({},)", et.len()),
            &e.shape,
        ));
    }
    Ok(Run {
        strut: "strut".to_owned(),
        accel: AccelStream {
            valid: mask(accel_valid, "accel_valid", at.len())?,
            t_ns: at,
            accel_mps2: av.to_vec(),
            ..AccelStream::default()
        },
        encoder: PositionStream {
            valid: mask(encoder_valid, "encoder_valid", et.len())?,
            t_ns: et,
            position_m: ev.to_vec(),
            ..PositionStream::default()
        },
        ..Run::default()
    })
}

/// Fuses a whole run in memory with the decisions of `strut fuse` on the same run
/// (`strut_io::app::resolve_for_run` + `fuse_resolved`): the same configuration, latency and
/// estimates, bit for bit. One estimate per accelerometer sample, encoder fixes merged in
/// time order, optionally RTS-smoothed with the same configuration.
///
/// Call it as `fuse(run)` with a Run, or `fuse(accel_t_ns, accel_mps2, encoder_t_ns,
/// encoder_pos_m)` with arrays (positionally, or `accel_t_ns=` by keyword).
///
/// Arguments:
///     run: a Run (its validity masks are used; then no arrays), or, positionally, the
///         accelerometer times (int ns, non-decreasing).
///     accel_mps2: accelerometer values, m/s² (array form).
///     encoder_t_ns, encoder_pos_m: encoder times (int ns) and positions, m (array form).
///     accel_t_ns: the accelerometer times by keyword (array form, instead of `run`).
///     config: "auto" (default: the project's model tuned on the run's first 60 s by
///         innovation likelihood; a run too short is fused with the paper's configuration and
///         a UserWarning), "paper", a configuration file's path (`tune`, `strut tune -o`), or
///         a dict of the file's keys.
///     accel_valid, encoder_valid: masks (nonzero = valid), array form.
///     encoder_latency_s: known encoder latency, s (default: the configuration file's, else
///         the run's `encoder.latency_s` metadata, else for "auto" the tuned one, else 0).
///     smooth: also compute RTS-smoothed estimates (`smoothed_*` columns).
///     max_gap_ns: longest reference gap the report's accuracy bridges, ns (default 20 ms).
///     progress: True for a bar over `auto`'s tuning (tqdm when it is installed, else a line
///         on stderr every second), or a callable `progress(done, total)` called after each
///         filter pass of it (`total` is the planned passes; `done == total` once at the
///         end). Nothing is reported for a configuration that needs no tuning. None or
///         False: silence.
///
/// Returns:
///     FuseResult: `.estimates` (columns), `.report` (the `strut fuse --json` report),
///     `.to_pandas()`; `result["position_m"]` still works for one release.
///
/// Raises:
///     ShapeError: lengths differ. TypeError: non-integer timestamps, or neither a Run nor
///     the four arrays. InvalidParameterError: timestamps that cannot be ns (median interval
///     below 1 µs: the message names the likely unit), an unknown configuration key, "best".
///     NonMonotonicTimeError, TooShortError, NotFoundError (no valid encoder fix),
///     RunFileError (a configuration file that cannot be read).
#[pyfunction]
#[pyo3(signature = (run = None, accel_mps2 = None, encoder_t_ns = None, encoder_pos_m = None, *,
                    accel_t_ns = None, config = None, accel_valid = None, encoder_valid = None,
                    encoder_latency_s = None, smooth = false, max_gap_ns = None,
                    progress = None))]
#[allow(clippy::too_many_arguments)] // two call forms (a Run, or the four arrays)
pub fn fuse<'py>(
    py: Python<'py>,
    run: Option<&Bound<'py, PyAny>>,
    accel_mps2: Option<&Bound<'py, PyAny>>,
    encoder_t_ns: Option<&Bound<'py, PyAny>>,
    encoder_pos_m: Option<&Bound<'py, PyAny>>,
    accel_t_ns: Option<&Bound<'py, PyAny>>,
    config: Option<&Bound<'py, PyAny>>,
    accel_valid: Option<&Bound<'py, PyAny>>,
    encoder_valid: Option<&Bound<'py, PyAny>>,
    encoder_latency_s: Option<f64>,
    smooth: bool,
    max_gap_ns: Option<u64>,
    progress: Option<&Bound<'py, PyAny>>,
) -> PyResult<crate::result::FuseResult> {
    let first = match (run, accel_t_ns) {
        (Some(r), None) => r,
        (None, Some(t)) => t,
        (Some(_), Some(_)) => {
            return Err(pyo3::exceptions::PyTypeError::new_err(
                "fuse() takes a Run or accel_t_ns, not both",
            ));
        }
        (None, None) => {
            return Err(pyo3::exceptions::PyTypeError::new_err(
                "fuse() needs a Run or the four arrays (accel_t_ns, accel_mps2, encoder_t_ns, \
                 encoder_pos_m)",
            ));
        }
    };
    let choice = choice_from(config, ConfigChoice::Auto)?;
    let gap_ns = max_gap_ns.unwrap_or(metrics::DEFAULT_MAX_REFERENCE_GAP_NS);
    // The run is borrowed, not copied (a 10 min, 10 kHz run is ~200 MB).
    let bound;
    let owned;
    let run: &Run = if let Ok(r) = first.cast::<crate::run::Run>() {
        if accel_mps2.is_some() || encoder_t_ns.is_some() || encoder_pos_m.is_some() {
            return Err(param_err(
                "fuse(run, ...) takes the run alone, no arrays after it".to_owned(),
            ));
        }
        bound = r;
        &bound.get().inner
    } else {
        owned = run_of_arrays(
            first,
            accel_mps2,
            encoder_t_ns,
            encoder_pos_m,
            accel_valid,
            encoder_valid,
        )?;
        &owned
    };
    let bar = crate::app::tuning_bar(py, progress, "fuse")?;
    let done = py.detach(|| {
        let resolved = strut_io::app::resolve_for_run_with_progress(
            run,
            &choice,
            encoder_latency_s,
            &|d, t| bar.report(d, t),
        )?;
        let out = fuse_resolved(run, &resolved, smooth)?;
        Ok::<_, strut_io::app::AppError>((resolved, out))
    });
    bar.close(py)?;
    let (resolved, out) = done.map_err(PyStrutErr)?;
    warn_all(py, &resolved.warnings)?;
    let d = PyDict::new(py);
    let t: Vec<u64> = out.estimates.iter().map(|e| e.t_ns).collect();
    d.set_item("t_ns", times_out(py, &t)?)?;
    estimate_columns(py, &d, "", &out.estimates)?;
    let flags: Vec<u16> = out.estimates.iter().map(|e| e.flags).collect();
    d.set_item("flags", Array1::from(flags).into_pyarray(py))?;
    let fix_col = |f: fn(&fusion::FixOutcome<f64>) -> f64| -> Vec<f64> {
        out.fixes
            .iter()
            .map(|o| o.as_ref().map_or(f64::NAN, f))
            .collect()
    };
    d.set_item(
        "innovation_m",
        Array1::from(fix_col(|o| o.innovation_m)).into_pyarray(py),
    )?;
    d.set_item(
        "innovation_var_m2",
        Array1::from(fix_col(|o| o.innovation_var_m2)).into_pyarray(py),
    )?;
    d.set_item("nis", Array1::from(fix_col(|o| o.nis)).into_pyarray(py))?;
    if let Some(s) = &out.smoothed {
        estimate_columns(py, &d, "smoothed_", s)?;
    }
    let report = report_of_run(run, &out, gap_ns);
    Ok(crate::result::FuseResult::new(
        d,
        json_value(py, &report_json(&report, &resolved, smooth))?,
        config_file_dict(py, &resolved_file(&resolved))?,
        counters_dict(py, &out.counters)?,
        (out.log_likelihood, out.mean_nis),
        run.start_ns(),
    ))
}

/// Error statistics of `est − reference`, the reference linearly interpolated to the
/// estimate times (`strut_kf::strut::metrics::compare_to_reference`); or, called as
/// `evaluate(result, run)` with a `fuse` result and its Run, the accuracy of the estimates:
/// position against the run's laser reference (gaps up to 20 ms bridged), velocity against
/// its truth when it has one (`strut_eval::accuracy`).
///
/// Arguments:
///     est_t_ns, est: estimate times (int ns) and values; or the `fuse` result and the Run.
///     ref_t_ns, ref_values: the reference (array form).
///     ref_valid: the reference's validity mask (array form).
///     max_gap_ns: longest gap between valid reference samples that is bridged, ns
///         (default 20 ms).
///     smoothed: with a Run, evaluate the `smoothed_*` columns (`fuse(smooth=True)`).
///
/// Returns:
///     dict `n`, `skipped`, `mean`, `std` (population, mean removed: the paper's "STD
///     error"), `rms`, `max_abs` (SI units); with a Run, `{"position": that dict,
///     "velocity": that dict or None}`.
///
/// Raises:
///     LengthMismatchError, NonMonotonicTimeError, TooShortError (nothing compared),
///     NotFoundError (the run has no laser reference), TypeError (neither form).
#[pyfunction]
#[pyo3(signature = (est_t_ns, est, ref_t_ns = None, ref_values = None, *, ref_valid = None,
                    max_gap_ns = None, smoothed = false))]
#[allow(clippy::too_many_arguments)]
pub fn evaluate<'py>(
    py: Python<'py>,
    est_t_ns: &Bound<'py, PyAny>,
    est: &Bound<'py, PyAny>,
    ref_t_ns: Option<&Bound<'py, PyAny>>,
    ref_values: Option<&Bound<'py, PyAny>>,
    ref_valid: Option<&Bound<'py, PyAny>>,
    max_gap_ns: Option<u64>,
    smoothed: bool,
) -> PyResult<Bound<'py, PyDict>> {
    if let Ok(run) = est.cast::<crate::run::Run>() {
        let estimates = crate::result::estimates_of(est_t_ns)?;
        return crate::accuracy::accuracy(py, &estimates, run.get(), smoothed);
    }
    let missing = |name: &str| {
        pyo3::exceptions::PyTypeError::new_err(format!(
            "evaluate() takes (estimates dict, Run) or four arrays; {name} is missing"
        ))
    };
    let ref_t_ns = ref_t_ns.ok_or_else(|| missing("ref_t_ns"))?;
    let ref_values = ref_values.ok_or_else(|| missing("ref_values"))?;
    let et = times_ns(est_t_ns, "est_t_ns")?;
    let ea = array(est, "est")?;
    let rt = times_ns(ref_t_ns, "ref_t_ns")?;
    let ra = array(ref_values, "ref_values")?;
    let rv = mask(ref_valid, "ref_valid", rt.len())?;
    let s = metrics::compare_to_reference(
        &et,
        ea.series("est")?,
        &rt,
        ra.series("ref_values")?,
        Some(&rv),
        max_gap_ns.unwrap_or(metrics::DEFAULT_MAX_REFERENCE_GAP_NS),
    )
    .map_err(PyStrutErr)?;
    crate::accuracy::stats_dict(py, &s)
}

/// `est − reference` at every estimate time, the reference linearly interpolated by the one
/// interpolator of every accuracy the project reports (`strut_kf::strut::metrics::
/// for_each_reference_error`, as `evaluate` and `strut fuse`).
///
/// Arguments:
///     est_t_ns, est: estimate times (int ns) and values.
///     ref_t_ns, ref_values, ref_valid: the reference's times (int ns), values and mask.
///     max_gap_ns: longest reference gap bridged, ns (default 20 ms).
///
/// Returns:
///     float64 array like `est`; NaN where the reference cannot be resampled (outside its
///     valid samples, or across a gap longer than `max_gap_ns`).
///
/// Raises:
///     LengthMismatchError, NonMonotonicTimeError, TypeError (non-integer times).
#[pyfunction]
#[pyo3(signature = (est_t_ns, est, ref_t_ns, ref_values, *, ref_valid = None, max_gap_ns = None))]
pub fn reference_errors<'py>(
    py: Python<'py>,
    est_t_ns: &Bound<'py, PyAny>,
    est: &Bound<'py, PyAny>,
    ref_t_ns: &Bound<'py, PyAny>,
    ref_values: &Bound<'py, PyAny>,
    ref_valid: Option<&Bound<'py, PyAny>>,
    max_gap_ns: Option<u64>,
) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
    let et = times_ns(est_t_ns, "est_t_ns")?;
    let ea = array(est, "est")?;
    let ev = ea.series("est")?;
    let rt = times_ns(ref_t_ns, "ref_t_ns")?;
    let ra = array(ref_values, "ref_values")?;
    let rv = ra.series("ref_values")?;
    let valid = mask(ref_valid, "ref_valid", rt.len())?;
    metrics::check_reference_inputs(&et, ev, &rt, rv, Some(&valid)).map_err(PyStrutErr)?;
    let mut out = vec![f64::NAN; et.len()];
    metrics::for_each_reference_error(
        &et,
        ev,
        &rt,
        rv,
        Some(&valid),
        max_gap_ns.unwrap_or(metrics::DEFAULT_MAX_REFERENCE_GAP_NS),
        |i, e| {
            if let Some(e) = e {
                out[i] = e;
            }
        },
    );
    Ok(Array1::from(out).into_pyarray(py))
}
