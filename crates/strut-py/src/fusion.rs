//! `StrutFusion` (streaming), `fuse` (`strut_kf::offline::fuse_run`) and `evaluate`
//! (`strut_kf::metrics::compare_to_reference`).

use numpy::IntoPyArray;
use numpy::ndarray::Array1;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use strut_kf::fusion::{self, FusionConfig, ProcessNoise};
use strut_kf::metrics;
use strut_kf::offline::{FuseOptions, fuse_run};
use strut_kf::run::{AccelStream, PositionStream, Run};

use crate::convert::{array, mask, times_ns};
use crate::error::{PyStrutErr, param_err, shape_err};

/// The keys a configuration dict may hold.
const CONFIG_KEYS: &str = "q0_m2ps4 | (accel_white_psd, bias_rw_psd), r_encoder_m2, p0_diag, \
                           gate_chi2, dropout_after_s, max_latency_s";

/// `"paper"`, a dict of overrides of the paper's configuration, or `None` (paper).
pub fn config_from(obj: Option<&Bound<'_, PyAny>>) -> PyResult<FusionConfig<f64>> {
    let mut cfg = FusionConfig::<f64>::paper();
    let Some(obj) = obj else { return Ok(cfg) };
    if obj.is_none() {
        return Ok(cfg);
    }
    if let Ok(s) = obj.cast::<PyString>() {
        let s: String = s.extract()?;
        return if s.as_str() == "paper" {
            Ok(cfg)
        } else {
            Err(param_err(format!(
                "unknown configuration {s:?} (known: \"paper\")"
            )))
        };
    }
    let d = obj.cast::<PyDict>().map_err(|_| {
        pyo3::exceptions::PyTypeError::new_err("config must be \"paper\" or a dict")
    })?;
    let mut white = None;
    let mut bias_rw = None;
    for (k, v) in d.iter() {
        let key: String = k.extract()?;
        match key.as_str() {
            "q0_m2ps4" => {
                cfg.process_noise = ProcessNoise::Paper {
                    q0_m2ps4: v.extract()?,
                };
            }
            "accel_white_psd" => white = Some(v.extract::<f64>()?),
            "bias_rw_psd" => bias_rw = Some(v.extract::<f64>()?),
            "r_encoder_m2" => cfg.r_encoder_m2 = v.extract()?,
            "p0_diag" => {
                let a = array(&v, "p0_diag")?;
                let p = a.vector("p0_diag", 3)?;
                cfg.p0_diag = [p[0], p[1], p[2]];
            }
            "gate_chi2" => cfg.gate_chi2 = v.extract()?,
            "dropout_after_s" => cfg.dropout_after_s = v.extract()?,
            "max_latency_s" => cfg.max_latency_s = v.extract()?,
            other => {
                return Err(param_err(format!(
                    "unknown configuration key {other:?} (known: {CONFIG_KEYS})"
                )));
            }
        }
    }
    match (white, bias_rw) {
        (None, None) => {}
        (Some(w), Some(b)) => {
            if d.contains("q0_m2ps4")? {
                return Err(param_err(
                    "give either q0_m2ps4 or (accel_white_psd, bias_rw_psd), not both".to_owned(),
                ));
            }
            cfg.process_noise = ProcessNoise::Physical {
                accel_white_psd: w,
                bias_rw_psd: b,
            };
        }
        _ => {
            return Err(param_err(
                "accel_white_psd and bias_rw_psd must be given together".to_owned(),
            ));
        }
    }
    cfg.validate().map_err(PyStrutErr)?;
    Ok(cfg)
}

/// The configuration as a dict (the keys `config_from` accepts).
pub fn config_dict<'py>(py: Python<'py>, cfg: &FusionConfig<f64>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    match cfg.process_noise {
        ProcessNoise::Paper { q0_m2ps4 } => d.set_item("q0_m2ps4", q0_m2ps4)?,
        ProcessNoise::Physical {
            accel_white_psd,
            bias_rw_psd,
        } => {
            d.set_item("accel_white_psd", accel_white_psd)?;
            d.set_item("bias_rw_psd", bias_rw_psd)?;
        }
    }
    d.set_item("r_encoder_m2", cfg.r_encoder_m2)?;
    d.set_item("p0_diag", cfg.p0_diag.to_vec())?;
    d.set_item("gate_chi2", cfg.gate_chi2)?;
    d.set_item("dropout_after_s", cfg.dropout_after_s)?;
    d.set_item("max_latency_s", cfg.max_latency_s)?;
    Ok(d)
}

/// One fused estimate of the strut.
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

/// The outcome of an accepted encoder fix.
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

/// The paper's streaming inertial/encoder fusion filter (closed loop).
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
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        config_dict(py, self.inner.config())
    }

    /// One accelerometer sample (m/s²) at `t_ns`; returns the estimate after it.
    fn step_accel(&mut self, t_ns: u64, accel_mps2: f64) -> PyResult<Estimate> {
        Ok(self
            .inner
            .step_accel(t_ns, accel_mps2)
            .map_err(PyStrutErr)?
            .into())
    }

    /// One encoder fix (m) at `t_ns`.
    fn fix_encoder(&mut self, t_ns: u64, position_m: f64) -> PyResult<FixOutcome> {
        let o = self
            .inner
            .fix_encoder(t_ns, position_m)
            .map_err(PyStrutErr)?;
        Ok(FixOutcome {
            innovation_m: o.innovation_m,
            innovation_var_m2: o.innovation_var_m2,
            nis: o.nis,
            log_likelihood: o.log_likelihood,
        })
    }

    /// Advances the clock to `t_ns` holding the last acceleration.
    fn advance_to(&mut self, t_ns: u64) -> PyResult<()> {
        self.inner.advance_to(t_ns).map_err(PyStrutErr)?;
        Ok(())
    }

    /// The current estimate.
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

    /// Filter time, ns (`None` before any sample).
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

    /// Full-state covariance, `(5, 5)`.
    #[getter]
    fn covariance<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        const N: usize = fusion::STATES;
        let mut v = vec![0.0; N * N];
        crate::convert::rows_of(self.inner.covariance(), &mut v);
        numpy::ndarray::Array2::from_shape_vec((N, N), v)
            .map(|a| a.into_pyarray(py))
            .map_err(|e| param_err(e.to_string()))
    }

    /// What the filter has seen, as a dict of counts.
    #[getter]
    fn counters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        counters_dict(py, self.inner.counters())
    }
}

fn counters_dict<'py>(py: Python<'py>, c: &fusion::FusionCounters) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("accel_samples", c.accel_samples)?;
    d.set_item("accel_invalid", c.accel_invalid)?;
    d.set_item("fixes", c.fixes)?;
    d.set_item("gated", c.gated)?;
    d.set_item("encoder_invalid", c.encoder_invalid)?;
    d.set_item("out_of_order", c.out_of_order)?;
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

/// The offline driver (`strut_kf::offline::fuse_run`) over a `Run` or whole arrays.
#[pyfunction]
#[pyo3(signature = (accel_t_ns, accel_mps2 = None, encoder_t_ns = None, encoder_pos_m = None, *,
                    config = None, accel_valid = None, encoder_valid = None,
                    encoder_latency_s = None, smooth = false,
                    calibration_seed = 1000))]
// Two call forms (a Run, or the four arrays) share one output builder.
#[allow(clippy::too_many_arguments, clippy::too_many_lines)]
pub fn fuse<'py>(
    py: Python<'py>,
    accel_t_ns: &Bound<'py, PyAny>,
    accel_mps2: Option<&Bound<'py, PyAny>>,
    encoder_t_ns: Option<&Bound<'py, PyAny>>,
    encoder_pos_m: Option<&Bound<'py, PyAny>>,
    config: Option<&Bound<'py, PyAny>>,
    accel_valid: Option<&Bound<'py, PyAny>>,
    encoder_valid: Option<&Bound<'py, PyAny>>,
    encoder_latency_s: Option<f64>,
    smooth: bool,
    calibration_seed: u64,
) -> PyResult<Bound<'py, PyDict>> {
    let best = config.is_some_and(|c| c.extract::<String>().is_ok_and(|s| s == "best"));
    let out = if let Ok(r) = accel_t_ns.cast::<crate::run::Run>() {
        if accel_mps2.is_some() || encoder_t_ns.is_some() || encoder_pos_m.is_some() {
            return Err(param_err(
                "fuse(run, ...) takes the run alone, no arrays after it".to_owned(),
            ));
        }
        let r = r.get();
        let cfg = if best {
            let (fwd, sm) = crate::eval::best_for(py, r, calibration_seed)?;
            if smooth { sm } else { fwd }
        } else {
            config_from(config)?
        };
        let mut opts = strut_eval::fuse_options(&r.inner, smooth);
        if let Some(l) = encoder_latency_s {
            opts.encoder_latency_s = l;
        }
        py.detach(|| fuse_run(&r.inner, &cfg, &opts))
            .map_err(PyStrutErr)?
    } else {
        if best {
            return Err(param_err(
                "config=\"best\" needs a Run (the best filter is tuned on its simulator \
                 configuration)"
                    .to_owned(),
            ));
        }
        let cfg = config_from(config)?;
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
        let run = Run {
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
        };
        let opts = FuseOptions {
            smooth,
            encoder_latency_s: encoder_latency_s.unwrap_or(0.0),
        };
        py.detach(|| fuse_run(&run, &cfg, &opts))
            .map_err(PyStrutErr)?
    };
    let d = PyDict::new(py);
    let t: Vec<u64> = out.estimates.iter().map(|e| e.t_ns).collect();
    d.set_item("t_ns", Array1::from(t).into_pyarray(py))?;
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
    d.set_item("log_likelihood", out.log_likelihood)?;
    d.set_item("mean_nis", out.mean_nis)?;
    d.set_item("counters", counters_dict(py, &out.counters)?)?;
    Ok(d)
}

/// Error statistics of `estimate − reference` (`strut_kf::metrics::compare_to_reference`),
/// or, given `(estimates, run)`, the accuracy of a `fuse` result on its run.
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
    if let (Ok(estimates), Ok(run)) = (est_t_ns.cast::<PyDict>(), est.cast::<crate::run::Run>()) {
        return crate::eval::accuracy(py, estimates, run.get(), smoothed);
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
        max_gap_ns.unwrap_or(u64::MAX),
    )
    .map_err(PyStrutErr)?;
    crate::eval::stats_dict(py, &s)
}
