//! `Run` (the core's run model, `strut_kf::run::Run`), `simulate` (`strut_sim`), `read_run` /
//! `write_run` (`strut_io`). Conversion only: every stream is copied to and from NumPy.

use numpy::ndarray::Array1;
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use strut_io::{EstimateSample, WriterOptions};
use strut_kf::fusion::flags;
use strut_kf::run::{AccelStream, PositionStream, Run as CoreRun, Truth};
use strut_sim::SimConfig;

use crate::convert::{array, mask, opt_array, times_ns};
use crate::error::{PyStrutErr, param_err, shape_err};

/// One strut's recorded (or simulated) run: accelerometer, encoder, optional laser reference
/// and ground truth, and the metadata record.
#[pyclass(name = "Run", module = "strut_kf._native", frozen)]
#[derive(Clone)]
pub struct Run {
    /// The core's run.
    pub inner: CoreRun,
    /// The simulator configuration, for a run made by `simulate` (used by `fuse(config="best")`).
    pub sim: Option<SimConfig>,
}

fn f64s<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyArray1<f64>> {
    Array1::from(v.to_vec()).into_pyarray(py)
}
fn u64s<'py>(py: Python<'py>, v: &[u64]) -> Bound<'py, PyArray1<u64>> {
    Array1::from(v.to_vec()).into_pyarray(py)
}
fn bools<'py>(py: Python<'py>, v: &[bool]) -> Bound<'py, PyArray1<bool>> {
    Array1::from(v.to_vec()).into_pyarray(py)
}

/// A float series of length `n` named `name`.
fn series(obj: &Bound<'_, PyAny>, name: &str, n: usize) -> PyResult<Vec<f64>> {
    let a = array(obj, name)?;
    let v = a.series(name)?;
    if v.len() == n {
        Ok(v.to_vec())
    } else {
        Err(shape_err(name, &format!("({n},)"), &a.shape))
    }
}

#[pymethods]
impl Run {
    /// A run from NumPy arrays (see the stub for the arguments).
    #[staticmethod]
    #[pyo3(signature = (accel_t_ns, accel_mps2, encoder_t_ns, encoder_position_m, *,
                        accel_valid = None, encoder_valid = None, encoder_count = None,
                        reference_t_ns = None, reference_position_m = None,
                        reference_valid = None, truth_t_ns = None, truth_position_m = None,
                        truth_velocity_mps = None, truth_accel_mps2 = None, metadata = None,
                        strut = "strut"))]
    #[allow(clippy::too_many_arguments)]
    fn from_arrays(
        accel_t_ns: &Bound<'_, PyAny>,
        accel_mps2: &Bound<'_, PyAny>,
        encoder_t_ns: &Bound<'_, PyAny>,
        encoder_position_m: &Bound<'_, PyAny>,
        accel_valid: Option<&Bound<'_, PyAny>>,
        encoder_valid: Option<&Bound<'_, PyAny>>,
        encoder_count: Option<&Bound<'_, PyAny>>,
        reference_t_ns: Option<&Bound<'_, PyAny>>,
        reference_position_m: Option<&Bound<'_, PyAny>>,
        reference_valid: Option<&Bound<'_, PyAny>>,
        truth_t_ns: Option<&Bound<'_, PyAny>>,
        truth_position_m: Option<&Bound<'_, PyAny>>,
        truth_velocity_mps: Option<&Bound<'_, PyAny>>,
        truth_accel_mps2: Option<&Bound<'_, PyAny>>,
        metadata: Option<&Bound<'_, PyDict>>,
        strut: &str,
    ) -> PyResult<Self> {
        let at = times_ns(accel_t_ns, "accel_t_ns")?;
        let et = times_ns(encoder_t_ns, "encoder_t_ns")?;
        let count = match opt_array(encoder_count, "encoder_count")? {
            None => None,
            Some(a) => {
                let v = a.series("encoder_count")?;
                if v.len() != et.len() {
                    return Err(shape_err(
                        "encoder_count",
                        &format!("({},)", et.len()),
                        &a.shape,
                    ));
                }
                Some(v.iter().map(|c| *c as i64).collect())
            }
        };
        let reference = match (reference_t_ns, reference_position_m) {
            (Some(t), Some(p)) if !t.is_none() && !p.is_none() => {
                let rt = times_ns(t, "reference_t_ns")?;
                Some(PositionStream {
                    position_m: series(p, "reference_position_m", rt.len())?,
                    valid: mask(reference_valid, "reference_valid", rt.len())?,
                    t_ns: rt,
                    count: None,
                })
            }
            (None, None) => None,
            _ => {
                return Err(param_err(
                    "reference_t_ns and reference_position_m must be given together".to_owned(),
                ));
            }
        };
        let truth = match truth_t_ns {
            Some(t) if !t.is_none() => {
                let tt = times_ns(t, "truth_t_ns")?;
                let n = tt.len();
                let col = |o: Option<&Bound<'_, PyAny>>, name: &str| -> PyResult<Vec<f64>> {
                    match o {
                        Some(o) if !o.is_none() => series(o, name, n),
                        _ => Err(param_err(format!("{name} is required with truth_t_ns"))),
                    }
                };
                Some(Truth {
                    position_m: col(truth_position_m, "truth_position_m")?,
                    velocity_mps: col(truth_velocity_mps, "truth_velocity_mps")?,
                    accel_mps2: col(truth_accel_mps2, "truth_accel_mps2")?,
                    t_ns: tt,
                })
            }
            _ => None,
        };
        let mut meta = Vec::new();
        if let Some(d) = metadata {
            for (k, v) in d.iter() {
                meta.push((k.extract::<String>()?, v.str()?.extract::<String>()?));
            }
        }
        let inner = CoreRun {
            strut: strut.to_owned(),
            accel: AccelStream {
                accel_mps2: series(accel_mps2, "accel_mps2", at.len())?,
                valid: mask(accel_valid, "accel_valid", at.len())?,
                t_ns: at,
                ..AccelStream::default()
            },
            encoder: PositionStream {
                position_m: series(encoder_position_m, "encoder_position_m", et.len())?,
                valid: mask(encoder_valid, "encoder_valid", et.len())?,
                t_ns: et,
                count,
            },
            reference,
            truth,
            metadata: meta,
        };
        inner.validate().map_err(PyStrutErr)?;
        Ok(Run { inner, sim: None })
    }

    /// Strut name (MCAP topic prefix).
    #[getter]
    fn strut(&self) -> &str {
        &self.inner.strut
    }
    /// Accelerometer times, ns (uint64).
    #[getter]
    fn accel_t_ns<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u64>> {
        u64s(py, &self.inner.accel.t_ns)
    }
    /// Accelerometer output, m/s².
    #[getter]
    fn accel_mps2<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        f64s(py, &self.inner.accel.accel_mps2)
    }
    /// Accelerometer validity (bool).
    #[getter]
    fn accel_valid<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        bools(py, &self.inner.accel.valid)
    }
    /// Sensor temperature, °C, when recorded.
    #[getter]
    fn accel_temperature_c<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.inner
            .accel
            .temperature_c
            .as_deref()
            .map(|v| f64s(py, v))
    }
    /// Encoder times, ns (uint64).
    #[getter]
    fn encoder_t_ns<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u64>> {
        u64s(py, &self.inner.encoder.t_ns)
    }
    /// Encoder positions, m.
    #[getter]
    fn encoder_position_m<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        f64s(py, &self.inner.encoder.position_m)
    }
    /// Encoder validity (bool).
    #[getter]
    fn encoder_valid<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        bools(py, &self.inner.encoder.valid)
    }
    /// Raw encoder counts (int64), when recorded.
    #[getter]
    fn encoder_count<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<i64>>> {
        self.inner
            .encoder
            .count
            .as_ref()
            .map(|c| Array1::from(c.clone()).into_pyarray(py))
    }
    /// Laser-reference times, ns, or None.
    #[getter]
    fn reference_t_ns<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<u64>>> {
        self.inner.reference.as_ref().map(|r| u64s(py, &r.t_ns))
    }
    /// Laser-reference positions, m, or None.
    #[getter]
    fn reference_position_m<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.inner
            .reference
            .as_ref()
            .map(|r| f64s(py, &r.position_m))
    }
    /// Laser-reference validity, or None.
    #[getter]
    fn reference_valid<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<bool>>> {
        self.inner.reference.as_ref().map(|r| bools(py, &r.valid))
    }
    /// Ground-truth times, ns, or None.
    #[getter]
    fn truth_t_ns<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<u64>>> {
        self.inner.truth.as_ref().map(|t| u64s(py, &t.t_ns))
    }
    /// True strut extension, m, or None.
    #[getter]
    fn truth_position_m<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.inner.truth.as_ref().map(|t| f64s(py, &t.position_m))
    }
    /// True strut-end velocity, m/s, or None.
    #[getter]
    fn truth_velocity_mps<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.inner.truth.as_ref().map(|t| f64s(py, &t.velocity_mps))
    }
    /// True strut-end acceleration, m/s², or None.
    #[getter]
    fn truth_accel_mps2<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.inner.truth.as_ref().map(|t| f64s(py, &t.accel_mps2))
    }
    /// The metadata record as a dict of strings.
    #[getter]
    fn metadata<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (k, v) in &self.inner.metadata {
            d.set_item(k, v)?;
        }
        Ok(d)
    }

    /// Equal streams (bit for bit, NaN ≠ NaN as in IEEE) and equal metadata in any order
    /// (an MCAP metadata record is a map).
    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        fn sorted(m: &[(String, String)]) -> Vec<(&str, &str)> {
            let mut v: Vec<(&str, &str)> =
                m.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
            v.sort_unstable();
            v
        }
        let Ok(o) = other.cast::<Run>() else {
            return false;
        };
        let o = &o.get().inner;
        let i = &self.inner;
        i.strut == o.strut
            && i.accel == o.accel
            && i.encoder == o.encoder
            && i.reference == o.reference
            && i.truth == o.truth
            && sorted(&i.metadata) == sorted(&o.metadata)
    }

    fn __repr__(&self) -> String {
        format!(
            "Run(strut={:?}, accel={} samples, encoder={} samples, reference={}, truth={})",
            self.inner.strut,
            self.inner.accel.len(),
            self.inner.encoder.len(),
            self.inner.reference.as_ref().map_or(0, PositionStream::len),
            self.inner.truth.is_some()
        )
    }
}

/// Applies one documented override to a simulator configuration.
fn apply_override(cfg: &mut SimConfig, key: &str, v: &Bound<'_, PyAny>) -> PyResult<()> {
    match key {
        "accel_rate_hz" => cfg.accel.timing.rate_hz = v.extract()?,
        "encoder_rate_hz" => cfg.encoder.timing.rate_hz = v.extract()?,
        "laser_rate_hz" => cfg.laser.timing.rate_hz = v.extract()?,
        "encoder_latency_s" => cfg.encoder.latency_s = v.extract()?,
        "accel_dropout_probability" => cfg.accel.timing.dropout_probability = v.extract()?,
        "encoder_dropout_probability" => cfg.encoder.timing.dropout_probability = v.extract()?,
        "compliance_hz" => {
            cfg.structure.compliance.enabled = true;
            cfg.structure.compliance.natural_freq_hz = v.extract()?;
        }
        "compliance" => cfg.structure.compliance.enabled = v.extract()?,
        "backlash_m" => {
            let w: f64 = v.extract()?;
            cfg.structure.backlash.enabled = w > 0.0;
            cfg.structure.backlash.width_m = w;
        }
        "laser" => cfg.laser.enabled = v.extract()?,
        "laser_noise_sigma_m" => cfg.laser.noise_sigma_m = v.extract()?,
        "accel_bias_mps2" => cfg.accel.model.bias_mps2 = v.extract()?,
        "accel_white_density" => {
            cfg.accel.model.noise.white_density_mps2_per_rthz = v.extract()?;
        }
        "settle_time_s" => cfg.settle_time_s = v.extract()?,
        "strut" => cfg.strut_name = v.extract()?,
        other => {
            return Err(param_err(format!(
                "unknown simulate() override {other:?} (known: {})",
                OVERRIDES.join(", ")
            )));
        }
    }
    Ok(())
}

/// The keys `simulate` accepts as overrides.
pub const OVERRIDES: [&str; 15] = [
    "accel_rate_hz",
    "encoder_rate_hz",
    "laser_rate_hz",
    "encoder_latency_s",
    "accel_dropout_probability",
    "encoder_dropout_probability",
    "compliance_hz",
    "compliance",
    "backlash_m",
    "laser",
    "laser_noise_sigma_m",
    "accel_bias_mps2",
    "accel_white_density",
    "settle_time_s",
    "strut",
];

/// The simulator configuration of `preset` with `overrides` applied.
pub fn sim_config(preset: &str, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<SimConfig> {
    let mut cfg = SimConfig::preset(preset).map_err(PyStrutErr)?;
    if let Some(d) = overrides {
        for (k, v) in d.iter() {
            let key: String = k.extract()?;
            apply_override(&mut cfg, &key, &v)?;
        }
    }
    Ok(cfg)
}

/// Runs the digital twin (`strut_sim::simulate`).
#[pyfunction]
#[pyo3(signature = (preset = "gao2007", seed = 0, **overrides))]
pub fn simulate(
    py: Python<'_>,
    preset: &str,
    seed: u64,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<Run> {
    let cfg = sim_config(preset, overrides)?;
    let inner = py
        .detach(|| strut_sim::simulate(&cfg, seed))
        .map_err(PyStrutErr)?;
    Ok(Run {
        inner,
        sim: Some(cfg),
    })
}

/// The names of the simulator presets.
#[pyfunction]
pub fn presets() -> Vec<&'static str> {
    strut_sim::presets::NAMES.to_vec()
}

/// Reads one strut's run from an MCAP file (`strut_io::read_run`).
#[pyfunction]
#[pyo3(signature = (path, strut = "strut"))]
#[allow(clippy::needless_pass_by_value)] // pyo3 extracts the path as an owned PathBuf
pub fn read_run(py: Python<'_>, path: std::path::PathBuf, strut: &str) -> PyResult<Run> {
    let inner = py
        .detach(|| strut_io::read_run(&path, strut))
        .map_err(PyStrutErr)?;
    Ok(Run { inner, sim: None })
}

/// The estimates dict of `fuse` as MCAP estimate samples.
fn estimate_samples(d: &Bound<'_, PyDict>) -> PyResult<Vec<(u64, EstimateSample)>> {
    let get = |k: &str| -> PyResult<Bound<'_, PyAny>> {
        d.get_item(k)?
            .ok_or_else(|| param_err(format!("estimates has no {k:?} (pass the dict of fuse())")))
    };
    let t = times_ns(&get("t_ns")?, "estimates['t_ns']")?;
    let n = t.len();
    let col = |k: &str| -> PyResult<Vec<f64>> { series(&get(k)?, k, n) };
    let opt = |k: &str| -> PyResult<Option<Vec<f64>>> {
        match d.get_item(k)? {
            Some(v) if !v.is_none() => series(&v, k, n).map(Some),
            _ => Ok(None),
        }
    };
    let (p, v, b) = (
        col("position_m")?,
        col("velocity_mps")?,
        col("accel_bias_mps2")?,
    );
    let (sp, sv) = (col("sigma_position_m")?, col("sigma_velocity_mps")?);
    let (inn, nis, fl) = (opt("innovation_m")?, opt("nis")?, opt("flags")?);
    let finite =
        |c: &Option<Vec<f64>>, i: usize| c.as_ref().map(|c| c[i]).filter(|x| x.is_finite());
    Ok((0..n)
        .map(|i| {
            let bits = fl.as_ref().map_or(0, |f| f[i] as u16);
            let names = flags::NAMES
                .iter()
                .enumerate()
                .filter(|(j, _)| bits & (1 << j) != 0)
                .map(|(_, s)| (*s).to_owned())
                .collect();
            (
                t[i],
                EstimateSample {
                    position_m: p[i],
                    velocity_mps: v[i],
                    accel_bias_mps2: b[i],
                    sigma_position_m: sp[i],
                    sigma_velocity_mps: sv[i],
                    innovation_m: finite(&inn, i),
                    nis: finite(&nis, i),
                    flags: names,
                },
            )
        })
        .collect())
}

/// Writes a run (and optionally the estimates of `fuse`) to a new MCAP file
/// (`strut_io::write_run` / `write_run_with_estimates`). Returns the number of messages.
#[pyfunction]
#[pyo3(signature = (path, run, estimates = None, compression = "zstd"))]
#[allow(clippy::needless_pass_by_value)] // pyo3 extracts the path as an owned PathBuf
pub fn write_run(
    py: Python<'_>,
    path: std::path::PathBuf,
    run: &Run,
    estimates: Option<&Bound<'_, PyDict>>,
    compression: &str,
) -> PyResult<u64> {
    let opts = WriterOptions::with_compression(crate::convert::compression(compression)?);
    let est = estimates.map(estimate_samples).transpose()?;
    let stats = py
        .detach(|| match &est {
            None => strut_io::write_run(&path, &run.inner, &opts),
            Some(e) => strut_io::write_run_with_estimates(&path, &run.inner, e, &opts),
        })
        .map_err(PyStrutErr)?;
    Ok(stats.messages)
}
