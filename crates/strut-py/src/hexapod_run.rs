//! The hexapod machine's run (`strut_kf::hexapod::run::HexapodRun`): the `HexapodRun` class,
//! `read_hexapod_run`, `fuse_hexapod` and `calibrate_hexapod`. Conversion only: every function
//! calls what `strut fuse HEX.mcap --config DIR` and `strut hexapod-calibrate` call
//! (`strut_io::hexapod`, `strut_kf::hexapod::run`) and copies the result into NumPy.

use std::path::PathBuf;

use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use strut_io::config::{ConfigFile, read_config_file};
use strut_io::hexapod as hio;
use strut_kf::hexapod::fusion::{PoseEstimate, pose_flags};
use strut_kf::hexapod::run::{
    HexapodRun as CoreRun, PoseStream, ScoredPose, ToolError, ToolErrors, encoder_only_poses,
    error_reference, tool_error_series_against,
};

use crate::convert::times_out;
use crate::error::{PyStrutErr, param_err};
use crate::hexapod::Hexapod;
use crate::run::Run;

type F64Array2<'py> = Bound<'py, PyArray2<f64>>;

/// A hexapod machine's recorded (or simulated) run: its six legs (each a strut `Run`), the
/// geometry, the 6-DoF tracker and the true pose when present (SI units; timestamps int64 ns
/// on the run clock; quaternions `[x, y, z, w]`, platform to base frame).
///
/// Made by `read_run` (or `read_hexapod_run`) of a hexapod file (`strut simulate --preset
/// hexapod-…`); `fuse_hexapod` fuses it, `calibrate_hexapod` calibrates its legs.
#[pyclass(name = "HexapodRun", module = "strut_kf._native", frozen)]
#[derive(Clone)]
pub struct HexapodRun {
    /// The core's run.
    pub inner: CoreRun,
}

/// `(n, N)` array of rows.
fn rows<'py, const N: usize>(py: Python<'py>, v: &[[f64; N]]) -> PyResult<F64Array2<'py>> {
    Array2::from_shape_vec((v.len(), N), v.concat())
        .map(|a| a.into_pyarray(py))
        .map_err(|e| param_err(e.to_string()))
}

/// A pose stream as a dict: `t_ns`, `position_m`, `quat_xyzw`, `valid`.
fn pose_stream<'py>(py: Python<'py>, s: &PoseStream) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("t_ns", times_out(py, &s.t_ns)?)?;
    d.set_item("position_m", rows(py, &s.position_m)?)?;
    d.set_item("quat_xyzw", rows(py, &s.quat_xyzw)?)?;
    d.set_item("valid", Array1::from(s.valid.clone()).into_pyarray(py))?;
    Ok(d)
}

#[pymethods]
impl HexapodRun {
    /// The six legs `leg1` … `leg6`, in leg order, each a strut `Run` (its encoder reads the
    /// leg's extension from its home length, m).
    #[getter]
    fn legs(&self) -> Vec<Run> {
        self.inner
            .legs
            .iter()
            .map(|leg| Run {
                inner: leg.clone(),
                sim: None,
            })
            .collect()
    }
    /// The geometry (the file's metadata): a dict of `name`, `base_m` `(6, 3)` base joints
    /// (base frame, m), `platform_m` `(6, 3)` platform joints (platform frame, m),
    /// `home_position_m` `(3,)`, `home_quat_xyzw` `(4,)`, `home_length_m` `(6,)`,
    /// `sensor_offset_m` `(6,)` (each accelerometer's distance from its platform joint along
    /// the leg) and `tool_offset_m` `(3,)` (the tool point in the platform frame).
    #[getter]
    fn geometry<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let g = &self.inner.geometry;
        let d = PyDict::new(py);
        let v = |x: &[f64]| Array1::from(x.to_vec()).into_pyarray(py);
        d.set_item("name", &g.name)?;
        d.set_item("base_m", rows(py, &g.base_m)?)?;
        d.set_item("platform_m", rows(py, &g.platform_m)?)?;
        d.set_item("home_position_m", v(&g.home_position_m))?;
        d.set_item("home_quat_xyzw", v(&g.home_quat_xyzw))?;
        d.set_item("home_length_m", v(&g.home_length_m))?;
        d.set_item("sensor_offset_m", v(&g.sensor_offset_m))?;
        d.set_item("tool_offset_m", v(&g.tool_offset_m))?;
        Ok(d)
    }
    /// The geometry's kinematics, a `Hexapod` (FK, IK, Jacobian, pose covariance).
    ///
    /// Raises:
    ///     InvalidParameterError, ArchitecturallySingularError: joints that make no hexapod.
    #[getter]
    fn kinematics(&self) -> PyResult<Hexapod> {
        Ok(Hexapod::from_core(
            &self.inner.geometry.kinematics().map_err(PyStrutErr)?,
        ))
    }
    /// The 6-DoF tracker's poses (`/hexapod/tracker`), or None: a dict of `t_ns` (int64),
    /// `position_m` `(n, 3)` (platform origin, base frame), `quat_xyzw` `(n, 4)` and `valid`.
    #[getter]
    fn tracker<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        self.inner
            .tracker
            .as_ref()
            .map(|s| pose_stream(py, s))
            .transpose()
    }
    /// The true platform pose (`/hexapod/truth`, simulated runs), or None: as `tracker`.
    #[getter]
    fn truth<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        self.inner
            .truth
            .as_ref()
            .map(|s| pose_stream(py, s))
            .transpose()
    }
    /// The file's metadata other than the geometry (dict of strings).
    #[getter]
    fn metadata<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (k, v) in &self.inner.metadata {
            d.set_item(k, v)?;
        }
        Ok(d)
    }
    fn __repr__(&self) -> String {
        let n = |s: Option<&PoseStream>| s.map_or(0, PoseStream::len);
        format!(
            "HexapodRun(geometry={:?}, legs=6, encoder_fixes={}, tracker_poses={}, truth_poses={})",
            self.inner.geometry.name,
            self.inner
                .legs
                .iter()
                .map(|l| l.encoder.len())
                .sum::<usize>(),
            n(self.inner.tracker.as_ref()),
            n(self.inner.truth.as_ref())
        )
    }
}

/// Reads a hexapod file (`strut_io::hexapod::read_hexapod`; `read_run` of a hexapod file does
/// the same).
///
/// Arguments:
///     path: the MCAP file (`strut simulate --preset hexapod-…`, `strut fuse` of one).
///
/// Returns:
///     HexapodRun.
///
/// Raises:
///     RunFileError: missing, not MCAP, without a leg `leg1` … `leg6` or without the geometry
///     in its metadata (the message names the missing key), a pose message that cannot be
///     decoded.
#[pyfunction]
#[allow(clippy::needless_pass_by_value)] // pyo3 extracts the path as an owned PathBuf
pub fn read_hexapod_run(py: Python<'_>, path: PathBuf) -> PyResult<HexapodRun> {
    let inner = py.detach(|| hio::read_hexapod(&path)).map_err(PyStrutErr)?;
    Ok(HexapodRun { inner })
}

/// `run=`: a `HexapodRun` or a hexapod file's path.
fn with_run<T: Send>(
    py: Python<'_>,
    run: &Bound<'_, PyAny>,
    what: &str,
    f: impl FnOnce(&CoreRun) -> PyResult<T> + Send,
) -> PyResult<T> {
    if let Ok(r) = run.cast::<HexapodRun>() {
        let r = r.get();
        return py.detach(|| f(&r.inner));
    }
    if run.cast::<Run>().is_ok() {
        return Err(pyo3::exceptions::PyTypeError::new_err(format!(
            "{what} takes a HexapodRun (read_run of a hexapod file), got a strut's Run: fuse one \
             strut with strut_kf.fuse"
        )));
    }
    if !run.is_instance_of::<PyString>() && run.extract::<PathBuf>().is_err() {
        return Err(pyo3::exceptions::PyTypeError::new_err(format!(
            "{what} takes a HexapodRun or a hexapod file's path, got {}",
            run.get_type().name()?
        )));
    }
    let path: PathBuf = run.extract()?;
    py.detach(|| {
        let r = hio::read_hexapod(&path).map_err(PyStrutErr)?;
        f(&r)
    })
}

/// `config=`: a folder of `leg1.json` … `leg6.json`, or a sequence of configurations (dicts
/// of the file's keys, or files' paths), one a leg.
fn leg_configs(config: &Bound<'_, PyAny>) -> PyResult<Vec<ConfigFile>> {
    if config.is_instance_of::<PyString>() || config.extract::<PathBuf>().is_ok() {
        let dir: PathBuf = config.extract()?;
        if !dir.is_dir() {
            return Err(param_err(format!(
                "config must be a folder with leg1.json … leg6.json (strut hexapod-calibrate \
                 CALIBRATION.mcap -o DIR, or save each dict of calibrate_hexapod), or a list of \
                 six configurations; {} is not a folder",
                dir.display()
            )));
        }
        return hio::read_leg_configs(&dir).map_err(|e| PyStrutErr(e).into());
    }
    if config.cast::<PyDict>().is_ok() {
        return Err(pyo3::exceptions::PyTypeError::new_err(
            "config is one configuration dict: a hexapod needs six, a list leg 1 first (or a \
             folder of leg1.json … leg6.json)",
        ));
    }
    let Ok(items) = config.try_iter() else {
        return Err(pyo3::exceptions::PyTypeError::new_err(format!(
            "config must be a folder of leg1.json … leg6.json or a list of six configurations \
             (dicts or paths), got {}",
            config.get_type().name()?
        )));
    };
    items
        .map(|item| {
            let item = item?;
            if let Ok(d) = item.cast::<PyDict>() {
                return crate::config::config_file_from_dict(d);
            }
            let p: PathBuf = item.extract().map_err(|_| {
                pyo3::exceptions::PyTypeError::new_err(
                    "each leg's configuration must be a dict of the file's keys or a path",
                )
            })?;
            read_config_file(&p).map_err(|e| PyStrutErr(e).into())
        })
        .collect()
}

/// A tool-error series as a dict of arrays.
fn tool_error_dict<'py>(py: Python<'py>, s: &[ToolError]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let t: Vec<u64> = s.iter().map(|e| e.t_ns).collect();
    let p: Vec<[f64; 3]> = s.iter().map(|e| e.position_m).collect();
    let r: Vec<[f64; 3]> = s.iter().map(|e| e.rotation_rad).collect();
    let m: Vec<f64> = s
        .iter()
        .map(|e| e.mahalanobis2.unwrap_or(f64::NAN))
        .collect();
    d.set_item("t_ns", times_out(py, &t)?)?;
    d.set_item("position_m", rows(py, &p)?)?;
    d.set_item("rotation_rad", rows(py, &r)?)?;
    d.set_item("mahalanobis2", Array1::from(m).into_pyarray(py))?;
    Ok(d)
}

fn tool_errors_dict<'py>(py: Python<'py>, e: Option<&ToolErrors>) -> PyResult<Bound<'py, PyAny>> {
    let Some(e) = e else {
        return Ok(py.None().into_bound(py));
    };
    let d = PyDict::new(py);
    d.set_item("poses", e.count)?;
    d.set_item("position_rms_m", e.position_rms_m)?;
    d.set_item("orientation_rms_rad", e.orientation_rms_rad)?;
    d.set_item("within_chi2_95", e.within_chi2_95)?;
    Ok(d.into_any())
}

/// What `fuse_hexapod` computes without the GIL.
struct FuseOutput {
    reference: Option<&'static str>,
    est: Vec<PoseEstimate<f64>>,
    report: hio::HexapodReport,
    fused_errors: Option<Vec<ToolError>>,
    encoder_errors: Option<Vec<ToolError>>,
}

fn fuse_core(run: &CoreRun, configs: &[ConfigFile]) -> PyResult<FuseOutput> {
    let est = hio::fuse_hexapod(run, configs).map_err(PyStrutErr)?;
    let latency = hio::report_latency_s(configs);
    let report = hio::hexapod_report(run, &est, latency);
    let reference = error_reference(run);
    let (fused_errors, encoder_errors) = if let Some((_, stream)) = reference {
        let tcp = &run.geometry.tool_offset_m;
        let fused: Vec<ScoredPose> = est
            .iter()
            .map(|p| (p.t_ns, p.pose, Some(p.covariance)))
            .collect();
        let enc: Vec<ScoredPose> = encoder_only_poses(run, latency)
            .map_err(PyStrutErr)?
            .into_iter()
            .filter_map(|(t, p)| p.map(|p| (t, p, None)))
            .collect();
        (
            Some(tool_error_series_against(stream, tcp, &fused, 0.0)),
            Some(tool_error_series_against(stream, tcp, &enc, 0.0)),
        )
    } else {
        (None, None)
    };
    Ok(FuseOutput {
        reference: reference.map(|(name, _)| name),
        est,
        report,
        fused_errors,
        encoder_errors,
    })
}

/// Fuses a hexapod run: six leg filters in lockstep, forward kinematics every step
/// (`strut_io::hexapod::fuse_hexapod`, what `strut fuse HEX.mcap --config DIR` runs).
///
/// Arguments:
///     run: a HexapodRun, or a hexapod file's path.
///     config: a folder holding `leg1.json` … `leg6.json` (`strut hexapod-calibrate RUN -o
///         DIR`), or a sequence of six leg configurations in leg order, each a dict of the
///         configuration file's keys (`calibrate_hexapod`'s) or a file's path.
///
/// Returns:
///     dict of NumPy arrays, one row a pose: `t_ns` (int64, ns), `position_m` `(n, 3)`
///     (platform origin, base frame, m), `quat_xyzw` `(n, 4)`, `twist` `(n, 6)` (`[v m/s,
///     ω rad/s]`, base frame), `covariance` `(n, 6, 6)` (of `[t m, δθ rad]`, base frame),
///     `position_sigma_m` `(n, 3)` (square roots of its position diagonal, m), `flags` (uint16,
///     bits of `flag_names`: `leg_degraded`, `leg_missing`, `fk_failed`), `flag_names`;
///     `legs`: each leg's estimate, dict of `(n, 6)` arrays `position_m` (extension from
///     home, m), `velocity_mps`, `sigma_position_m` (m), `flags` (uint16, the strut `FLAG_*`
///     bits); `report`: what `strut fuse --json` prints (`poses`, `flagged` per flag name,
///     `fused` and `encoder_only` tool-point errors against the truth after the first 0.5 s:
///     dicts of `poses`, `position_rms_m`, `orientation_rms_rad`, `within_chi2_95`, or None
///     without a truth); `tool_error`, `encoder_only_tool_error`: the tool-point error of each
///     fused pose and of FK of the encoders alone against the truth, else the tracker
///     (`tool_error_reference` says which: `"truth"`, `"tracker"`, or None without either;
///     dicts of `t_ns`, `position_m` `(n, 3)` m, `rotation_rad` `(n, 3)` rad, `mahalanobis2`
///     (NaN without a covariance)), or None without either.
///
/// Raises:
///     TypeError: `run` is a strut's `Run`; `config` is one dict or of another type.
///     InvalidParameterError: not six configurations, a folder that is not one, an invalid
///     configuration. RunFileError: a path that is not a hexapod file (the message says
///     which key it lacks), a missing or broken `legN.json`.
#[pyfunction]
#[pyo3(signature = (run, config))]
pub fn fuse_hexapod<'py>(
    py: Python<'py>,
    run: &Bound<'py, PyAny>,
    config: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyDict>> {
    let configs = leg_configs(config)?;
    let f = with_run(py, run, "fuse_hexapod", |r| fuse_core(r, &configs))?;
    let n = f.est.len();
    let d = PyDict::new(py);
    let t: Vec<u64> = f.est.iter().map(|e| e.t_ns).collect();
    d.set_item("t_ns", times_out(py, &t)?)?;
    let p: Vec<[f64; 3]> = f.est.iter().map(|e| e.pose.position_m()).collect();
    d.set_item("position_m", rows(py, &p)?)?;
    let q: Vec<[f64; 4]> = f.est.iter().map(|e| e.pose.quat_xyzw()).collect();
    d.set_item("quat_xyzw", rows(py, &q)?)?;
    let tw: Vec<[f64; 6]> = f.est.iter().map(|e| e.twist).collect();
    d.set_item("twist", rows(py, &tw)?)?;
    let mut cov = Vec::with_capacity(36 * n);
    for e in &f.est {
        let mut m = [0.0; 36];
        crate::convert::rows_of(&e.covariance, &mut m);
        cov.extend_from_slice(&m);
    }
    let cov = Array3::from_shape_vec((n, 6, 6), cov).map_err(|e| param_err(e.to_string()))?;
    d.set_item("covariance", cov.into_pyarray(py))?;
    let sig: Vec<[f64; 3]> = f
        .est
        .iter()
        .map(|e| core::array::from_fn(|i| e.covariance[(i, i)].max(0.0).sqrt()))
        .collect();
    d.set_item("position_sigma_m", rows(py, &sig)?)?;
    let fl: Vec<u16> = f.est.iter().map(|e| e.flags).collect();
    d.set_item("flags", Array1::from(fl).into_pyarray(py))?;
    d.set_item("flag_names", pose_flags::NAMES.to_vec())?;
    let legs = PyDict::new(py);
    let leg = |g: &dyn Fn(&strut_kf::strut::fusion::Estimate<f64>) -> f64| -> Vec<[f64; 6]> {
        f.est
            .iter()
            .map(|e| core::array::from_fn(|i| g(&e.legs[i])))
            .collect()
    };
    legs.set_item("position_m", rows(py, &leg(&|e| e.position_m))?)?;
    legs.set_item("velocity_mps", rows(py, &leg(&|e| e.velocity_mps))?)?;
    legs.set_item("sigma_position_m", rows(py, &leg(&|e| e.sigma_position_m))?)?;
    let lf: Vec<u16> = f
        .est
        .iter()
        .flat_map(|e| e.legs.iter().map(|l| l.flags))
        .collect();
    let lf = Array2::from_shape_vec((n, 6), lf).map_err(|e| param_err(e.to_string()))?;
    legs.set_item("flags", lf.into_pyarray(py))?;
    d.set_item("legs", legs)?;
    let report = PyDict::new(py);
    report.set_item("poses", f.report.poses)?;
    let flagged = PyDict::new(py);
    for (name, c) in pose_flags::NAMES.iter().zip(f.report.flagged) {
        flagged.set_item(*name, c)?;
    }
    report.set_item("flagged", flagged)?;
    report.set_item("fused", tool_errors_dict(py, f.report.fused.as_ref())?)?;
    report.set_item(
        "encoder_only",
        tool_errors_dict(py, f.report.encoder_only.as_ref())?,
    )?;
    d.set_item("report", report)?;
    let series = |s: Option<&Vec<ToolError>>| -> PyResult<Bound<'py, PyAny>> {
        s.map_or_else(
            || Ok(py.None().into_bound(py)),
            |s| tool_error_dict(py, s).map(Bound::into_any),
        )
    };
    d.set_item("tool_error_reference", f.reference)?;
    d.set_item("tool_error", series(f.fused_errors.as_ref())?)?;
    d.set_item(
        "encoder_only_tool_error",
        series(f.encoder_errors.as_ref())?,
    )?;
    Ok(d)
}

/// Calibrates each leg of a hexapod calibration run against its tracker-derived reference
/// (`strut_io::hexapod::calibrate_hexapod`, what `strut hexapod-calibrate RUN -o DIR` runs).
///
/// Arguments:
///     run: a HexapodRun with a tracker, or a hexapod file's path.
///     max_evaluations: most filter passes of each leg's search (`--max-evaluations`); None:
///         strut-io's default (`strut_io::hexapod::LEG_EVALUATIONS`, 120), as the CLI's.
///     progress: True for a bar over the six tunings' filter passes (tqdm when it is
///         installed, else a line on stderr every second), or a callable `progress(done,
///         total)` called after each pass (`done == total` once at the end). None or False:
///         silence.
///
/// Returns:
///     list of six configuration dicts (the file's keys), leg 1 first: `fuse_hexapod(run,
///     configs)` takes it, `save_config(configs[i], DIR / f"leg{i + 1}.json")` writes the
///     folder `strut fuse --config DIR` reads.
///
/// Raises:
///     TypeError: `run` is a strut's `Run`. NotFoundError: the run has no tracker.
///     RunFileError: a path that is not a hexapod file. NoConvergenceError, TooShortError,
///     InvalidParameterError: a leg that cannot be tuned.
#[pyfunction]
#[pyo3(signature = (run, max_evaluations = None, *, progress = None))]
pub fn calibrate_hexapod<'py>(
    py: Python<'py>,
    run: &Bound<'py, PyAny>,
    max_evaluations: Option<usize>,
    progress: Option<&Bound<'py, PyAny>>,
) -> PyResult<Vec<Bound<'py, PyAny>>> {
    let source = run
        .extract::<PathBuf>()
        .map_or_else(|_| "HexapodRun".to_owned(), |p| p.display().to_string());
    let bar = crate::app::tuning_bar(py, progress, "calibrate_hexapod")?;
    let configs = with_run(py, run, "calibrate_hexapod", |r| {
        let passes = max_evaluations.unwrap_or(hio::LEG_EVALUATIONS);
        hio::calibrate_hexapod_with_progress(r, &source, passes, &|d, t| {
            bar.report(d, t);
        })
        .map(|c| c.legs)
        .map_err(|e| PyStrutErr(e).into())
    });
    bar.close(py)?;
    let configs = configs?;
    configs
        .iter()
        .map(|c| crate::config::config_file_dict(py, c))
        .collect()
}
