//! `Run` (the core's run model, `strut_kf::strut::run::Run`), `simulate` (`strut_sim`), `read_run` /
//! `write_run` (`strut_io`). Conversion only: every stream is copied to and from NumPy.

use numpy::ndarray::Array1;
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;

use crate::ros2::RosKwargs;
use pyo3::types::PyDict;
use strut_io::{EstimateSample, WriterOptions};
use strut_kf::strut::fusion::flags;
use strut_kf::strut::run::{AccelStream, PositionStream, Run as CoreRun, Truth};
use strut_sim::SimConfig;

use crate::convert::{array, mask, opt_array, times_ns, times_out};
use crate::error::{PyStrutErr, param_err, shape_err};

/// One strut's recorded (or simulated) run: accelerometer, encoder, optional laser reference
/// and ground truth, and the metadata record (SI units; timestamps int64 ns on the run clock).
///
/// Made by `simulate`, `read_run`, `Run.from_arrays` or `Run.from_pandas`; `write_run` writes
/// it, `fuse` fuses it, `to_pandas` gives one DataFrame per stream. `==` compares what a run
/// file stores (the values of invalid samples are not compared), so
/// `read_run(write_run(path, run) and path) == run` holds for every preset.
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
    /// A run from NumPy arrays.
    ///
    /// Arguments:
    ///     accel_t_ns, encoder_t_ns: integer timestamps, ns, non-decreasing.
    ///     accel_mps2: accelerometer output along the strut, m/s².
    ///     encoder_position_m: encoder positions, m.
    ///     accel_valid, encoder_valid, reference_valid: masks (nonzero = valid; default all).
    ///         A NaN or infinite sample is marked invalid whatever its mask says (the core's
    ///         one NaN policy: a non-finite value is a missing sample).
    ///     encoder_count: raw encoder counts. reference_t_ns, reference_position_m: the laser
    ///         reference (together).
    ///     truth_t_ns, truth_position_m, truth_velocity_mps, truth_accel_mps2: ground truth
    ///         (all four together; m, m/s, m/s²).
    ///     accel_temperature_c: sensor temperature, °C.
    ///     metadata: dict of strings. strut: the strut's name (MCAP topic prefix).
    ///
    /// Returns:
    ///     Run.
    ///
    /// Raises:
    ///     ShapeError: lengths differ. TypeError: non-integer timestamps.
    ///     NonMonotonicTimeError: time goes back. InvalidParameterError: negative times, or
    ///     timestamps whose median interval is below 1 µs (milliseconds or seconds passed
    ///     as nanoseconds; the message names the likely unit).
    #[staticmethod]
    #[pyo3(signature = (accel_t_ns, accel_mps2, encoder_t_ns, encoder_position_m, *,
                        accel_valid = None, encoder_valid = None, encoder_count = None,
                        reference_t_ns = None, reference_position_m = None,
                        reference_valid = None, truth_t_ns = None, truth_position_m = None,
                        truth_velocity_mps = None, truth_accel_mps2 = None,
                        accel_temperature_c = None, metadata = None, strut = "strut"))]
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
        accel_temperature_c: Option<&Bound<'_, PyAny>>,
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
                temperature_c: match accel_temperature_c {
                    Some(t) if !t.is_none() => Some(series(t, "accel_temperature_c", at.len())?),
                    _ => None,
                },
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
        let mut inner = inner;
        inner.validate().map_err(PyStrutErr)?;
        inner.check_time_unit().map_err(PyStrutErr)?;
        inner.invalidate_non_finite();
        Ok(Run { inner, sim: None })
    }

    /// Strut name (MCAP topic prefix).
    #[getter]
    fn strut(&self) -> &str {
        &self.inner.strut
    }
    /// Accelerometer times, ns (int64).
    #[getter]
    fn accel_t_ns<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<i64>>> {
        times_out(py, &self.inner.accel.t_ns)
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
    /// Encoder times, ns (int64).
    #[getter]
    fn encoder_t_ns<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<i64>>> {
        times_out(py, &self.inner.encoder.t_ns)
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
    /// Laser-reference times, ns (int64), or None.
    #[getter]
    fn reference_t_ns<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray1<i64>>>> {
        self.inner
            .reference
            .as_ref()
            .map(|r| times_out(py, &r.t_ns))
            .transpose()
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
    /// Ground-truth times, ns (int64), or None.
    #[getter]
    fn truth_t_ns<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray1<i64>>>> {
        self.inner
            .truth
            .as_ref()
            .map(|t| times_out(py, &t.t_ns))
            .transpose()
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

    /// The run's start, ns: the earliest first timestamp of its streams (the origin of the
    /// `to_pandas` index), or None for an empty run.
    #[getter]
    fn start_ns(&self) -> Option<u64> {
        self.inner.start_ns()
    }

    /// Equal when a run file would store the same (`strut_kf::strut::run::Run::eq_stored`): strut,
    /// timestamps, validity, counts, the values of valid samples bit for bit, the truth and
    /// the metadata in any order. The values of invalid samples are not compared (a file
    /// stores a non-finite one as 0.0).
    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<Run>()
            .is_ok_and(|o| self.inner.eq_stored(&o.get().inner))
    }
    /// The run as pandas DataFrames, one per stream (needs pandas: `strut_kf[pandas]`).
    ///
    /// Arguments:
    ///     absolute: index by `datetime64[ns]` absolute time (for runs stamped in epoch time,
    ///         e.g. ROS 2 bags) instead of `timedelta64[ns]` since the run's start.
    ///
    /// Returns:
    ///     dict `{"accel", "encoder"[, "reference"][, "truth"]}` of DataFrames. Each keeps
    ///     its timestamps as an int64 column `t_ns`, its values under their names
    ///     (`accel_mps2`, `position_m`, `valid`, ...), and `attrs` `start_ns`, `strut` and
    ///     `metadata`. `Run.from_pandas` reads it back.
    ///
    /// Raises:
    ///     ImportError: pandas is not installed.
    #[pyo3(signature = (absolute = false))]
    fn to_pandas<'py>(slf: &Bound<'py, Self>, absolute: bool) -> PyResult<Bound<'py, PyAny>> {
        let py = slf.py();
        py.import("strut_kf._pandas")?
            .call_method1("run_to_pandas", (slf, absolute))
    }
    /// A run from pandas DataFrames (the inverse of `to_pandas`), through `Run.from_arrays`.
    ///
    /// Arguments:
    ///     accel: the accelerometer DataFrame (columns `accel_mps2`, optional `valid`,
    ///         `temperature_c`), or the dict that `to_pandas` returns (then nothing else).
    ///     encoder: columns `position_m`, optional `valid`, `count`.
    ///     reference: columns `position_m`, optional `valid`.
    ///     truth: columns `position_m`, `velocity_mps`, `accel_mps2`.
    ///     metadata: dict of strings (default: `accel.attrs["metadata"]`).
    ///     strut: the strut's name (default: `accel.attrs["strut"]`, else "strut").
    ///
    /// Times come from an integer `t_ns` column when there is one, else from the index: a
    /// `datetime64` index as ns since the epoch, a `timedelta64` index as ns since
    /// `attrs["start_ns"]` (0 if absent).
    ///
    /// Returns:
    ///     Run.
    ///
    /// Raises:
    ///     As `Run.from_arrays`; KeyError: a required column is missing; ImportError: no
    ///     pandas.
    #[staticmethod]
    #[pyo3(signature = (accel, encoder = None, reference = None, truth = None, *,
                        metadata = None, strut = None))]
    fn from_pandas<'py>(
        py: Python<'py>,
        accel: &Bound<'py, PyAny>,
        encoder: Option<&Bound<'py, PyAny>>,
        reference: Option<&Bound<'py, PyAny>>,
        truth: Option<&Bound<'py, PyAny>>,
        metadata: Option<&Bound<'py, PyAny>>,
        strut: Option<&str>,
    ) -> PyResult<Bound<'py, PyAny>> {
        py.import("strut_kf._pandas")?.call_method1(
            "run_from_pandas",
            (accel, encoder, reference, truth, metadata, strut),
        )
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
/// Runs the digital twin (`strut_sim::simulate`): one simulated run of a preset's rig.
///
/// Arguments:
///     preset: one of `presets()`.
///     seed: the run's seed (the same seed gives the same run, bit for bit).
///     duration_s: length of the run, s: the preset's motion cycle is repeated as many whole
///         times as fit before its settle time, and the rest is recorded at rest
///         (`strut_sim::SimConfig::with_duration_s`; `strut simulate --duration-s`). Default:
///         one cycle and the preset's settle time.
///     overrides: simulator settings by name (`accel_rate_hz`, `encoder_rate_hz`,
///         `laser_rate_hz`, `encoder_latency_s`, `accel_dropout_probability`,
///         `encoder_dropout_probability`, `compliance_hz`, `compliance`, `backlash_m`,
///         `laser`, `laser_noise_sigma_m`, `accel_bias_mps2`, `accel_white_density`,
///         `settle_time_s`, `strut`), applied before `duration_s`.
///
/// Returns:
///     Run (with ground truth and, unless `laser=False`, a laser reference).
///
/// Raises:
///     InvalidParameterError: unknown preset or override, an invalid value, a duration
///     shorter than one cycle and the settle time.
#[pyfunction]
#[pyo3(signature = (preset = "gao2007", seed = 0, *, duration_s = None, **overrides))]
pub fn simulate(
    py: Python<'_>,
    preset: &str,
    seed: u64,
    duration_s: Option<f64>,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<Run> {
    let mut cfg = sim_config(preset, overrides)?;
    if let Some(d) = duration_s {
        cfg = cfg.with_duration_s(d).map_err(PyStrutErr)?;
    }
    let inner = py
        .detach(|| strut_sim::simulate(&cfg, seed))
        .map_err(PyStrutErr)?;
    Ok(Run {
        inner,
        sim: Some(cfg),
    })
}
/// The names of the simulator presets (`simulate(preset=...)`).
#[pyfunction]
pub fn presets() -> Vec<&'static str> {
    strut_sim::presets::NAMES.to_vec()
}
/// Reads one strut's run from an MCAP file (`strut_io::read_run_with`).
///
/// What survives a file round trip: timestamps, validity flags, counts and the values of
/// valid samples bit for bit, the truth and the metadata. An invalid sample keeps its value
/// if it was finite; a NaN or infinite one comes back as 0.0 (JSON has no NaN), so `Run ==`
/// does not compare the values of invalid samples.
///
/// Arguments:
///     path: the MCAP file.
///     strut: which strut of the file.
///     allow_truncated: for a file that breaks in the middle (a recorder that died), return
///         the intact part and issue a `UserWarning` that says where the file broke, as
///         `--allow-truncated` does on the command line. Default: raise.
///     ros2_map, accel_topic, accel_axis, encoder_topic, joint, encoder_index, encoder_scale,
///         reference_topic, reference_joint, reference_index, reference_scale, stamp, strict:
///         read a ROS 2 bag (an `.mcap` file or a `ros2 bag record` directory) through this
///         mapping, as `strut`'s `--ros2-map FILE`, `--accel-topic`, `--accel-axis`
///         (`"x"`, `"-y"`, `"a,b,c"`), `--encoder-topic`, `--joint`, `--encoder-index`,
///         `--encoder-scale` (m per unit), `--reference-*`, `--stamp` (`"header"` or
///         `"log_time"`) and `--strict` (a stamp that goes backwards is an error, else it is
///         dropped and counted) do (`docs/ros2.md`). Without any of them, `path` is a strut
///         run file.
///
/// Returns:
///     Run (a bag's: its metadata records the mapping under `ros2.*`; dropped or invalid
///     samples are said in a `UserWarning`); for a hexapod file (`strut simulate --preset
///     hexapod-…`) read without `strut`, a HexapodRun of its six legs, geometry, tracker and
///     truth (`strut="leg1"` … `"leg6"` reads one leg as a Run).
///
/// Raises:
///     RunFileError: missing, not MCAP, truncated (unless `allow_truncated`), a bad message,
///     no such strut, a hexapod file without a leg or its geometry; a bag topic of the wrong type, a topic or joint the bag lacks.
///     InvalidParameterError: a mapping that is incomplete or wrong.
#[pyfunction]
#[pyo3(signature = (path, strut = "strut", *, allow_truncated = false, ros2_map = None, accel_topic = None,
                    accel_axis = None, encoder_topic = None, joint = None, encoder_index = None,
                    encoder_scale = None, reference_topic = None, reference_joint = None,
                    reference_index = None, reference_scale = None, stamp = None, strict = false))]
#[allow(clippy::needless_pass_by_value, clippy::too_many_arguments)] // `strut`'s input options
pub fn read_run(
    py: Python<'_>,
    path: std::path::PathBuf,
    strut: &str,
    allow_truncated: bool,
    ros2_map: Option<std::path::PathBuf>,
    accel_topic: Option<String>,
    accel_axis: Option<String>,
    encoder_topic: Option<String>,
    joint: Option<String>,
    encoder_index: Option<usize>,
    encoder_scale: Option<f64>,
    reference_topic: Option<String>,
    reference_joint: Option<String>,
    reference_index: Option<usize>,
    reference_scale: Option<f64>,
    stamp: Option<String>,
    strict: bool,
) -> PyResult<RunOrHexapod> {
    // A hexapod file holds six struts (`leg1` … `leg6`): without a strut named, it is read
    // whole, as `read_hexapod_run` does (strut-io's detection, as `strut fuse` uses).
    if strut == "strut"
        && ros2_map.is_none()
        && strut_io::hexapod::is_hexapod_file(&path).unwrap_or(false)
    {
        return crate::hexapod_run::read_hexapod_run(py, path).map(RunOrHexapod::Hexapod);
    }
    let opts = if allow_truncated {
        strut_io::ReadOptions::allow_truncated()
    } else {
        strut_io::ReadOptions::default()
    };
    let kw = RosKwargs {
        ros2_map,
        accel_topic,
        accel_axis,
        encoder_topic,
        joint,
        encoder_index,
        encoder_scale,
        reference_topic,
        reference_joint,
        reference_index,
        reference_scale,
        stamp,
        strict,
    };
    let (inner, truncated, notes) = py.detach(|| {
        let input = kw.input(&path, Some(strut))?;
        let (r, t) = input.read_run_with(strut, &opts).map_err(PyStrutErr)?;
        Ok::<_, PyErr>((r, t, input.notes()))
    })?;
    crate::config::warn_all(py, &notes)?;
    if let Some(t) = truncated {
        crate::config::warn_all(
            py,
            &[format!(
                "{t} (the intact part was read: {} accelerometer samples, {} encoder fixes)",
                inner.accel.len(),
                inner.encoder.len()
            )],
        )?;
    }
    Ok(RunOrHexapod::Run(Run { inner, sim: None }))
}

/// What `read_run` returns: one strut's run, or a hexapod file's whole run.
// Made once a call and moved straight into a Python object: the size difference costs nothing.
#[allow(clippy::large_enum_variant)]
#[derive(IntoPyObject)]
pub enum RunOrHexapod {
    /// A strut run file (or a named strut of any file).
    Run(Run),
    /// A hexapod file read without a strut named.
    Hexapod(crate::hexapod_run::HexapodRun),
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
/// (`strut_io::write_run` / `write_run_with_estimates`).
///
/// Arguments:
///     path: the new file. run: the Run.
///     estimates: a `fuse` result (`FuseResult`, or its `estimates` dict) to write beside the
///         run (`/S/estimate`).
///     compression: "zstd", "lz4" or "none".
///
/// Returns:
///     the number of messages written.
///
/// Raises:
///     RunFileError: the file cannot be written. InvalidParameterError: a bad strut name or
///     compression.
#[pyfunction]
#[pyo3(signature = (path, run, estimates = None, compression = "zstd"))]
#[allow(clippy::needless_pass_by_value)] // pyo3 extracts the path as an owned PathBuf
pub fn write_run(
    py: Python<'_>,
    path: std::path::PathBuf,
    run: &Run,
    estimates: Option<&Bound<'_, PyAny>>,
    compression: &str,
) -> PyResult<u64> {
    let opts = WriterOptions::with_compression(crate::convert::compression(compression)?);
    let est = estimates
        .map(|e| crate::result::estimates_of(e).and_then(|d| estimate_samples(&d)))
        .transpose()?;
    let stats = py
        .detach(|| match &est {
            None => strut_io::write_run(&path, &run.inner, &opts),
            Some(e) => strut_io::write_run_with_estimates(&path, &run.inner, e, &opts),
        })
        .map_err(PyStrutErr)?;
    Ok(stats.messages)
}
