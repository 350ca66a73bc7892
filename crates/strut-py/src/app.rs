//! `fuse_file`, `tune` and `calibrate`: the commands `strut fuse`, `strut tune` and
//! `strut calibrate` as Python functions,
//! through the same application layer (`strut_io::app`). Conversion only.

use std::path::PathBuf;

use pyo3::prelude::*;
use strut_io::Input;
use strut_io::app::rest::calibrate_run;
use strut_io::app::{
    AppError, ConfigChoice, FuseRequest, TuneOptions, fuse_input_with_tuning, read_command_run,
    report_json, run_source_label, tune_run_with_progress,
};

use crate::config::{choice_from, json_value, warn_all};
use crate::error::PyStrutErr;
use crate::ros2::RosKwargs;

/// `strut fuse INPUT -o OUTPUT` as a function: the same decisions and the same output
/// file (streaming with bounded memory; `smooth` reads the run into memory).
///
/// Arguments:
///     input: the run (MCAP). output: the fused MCAP (never the input).
///     config, encoder_latency_s, smooth, max_gap_ns: as `fuse`.
///     strut: the strut to fuse (default `strut`, or the file's only strut).
///     estimate_every: write every N-th estimate (streaming).
///     estimate_block, accel_block: samples per block message (`None`: blocks above 2 kHz).
///     compression: `"zstd"`, `"lz4"` or `"none"`.
///     progress: True for a bar over `auto`'s tuning (tqdm when it is installed, else a line
///         on stderr every second), or a callable `progress(done, total)` called after each
///         filter pass of it (`total` is the planned passes; `done == total` once at the
///         end). The streaming pass that follows is not counted (it runs at over a million
///         samples a second). None or False: silence.
///     ros2_map, accel_topic, accel_axis, encoder_topic, joint, encoder_index, encoder_scale,
///         reference_topic, reference_joint, reference_index, reference_scale, stamp, strict:
///         read a ROS 2 bag (an `.mcap` file or a `ros2 bag record` directory) through this
///         mapping, as `strut`'s `--ros2-map FILE`, `--accel-topic`, `--accel-axis`
///         (`"x"`, `"-y"`, `"a,b,c"`), `--encoder-topic`, `--joint`, `--encoder-index`,
///         `--encoder-scale` (m per unit), `--reference-*`, `--stamp` (`"header"` or
///         `"log_time"`) and `--strict` (a stamp that goes backwards is an error, else it is
///         dropped and counted) do (`docs/ros2.md`). Without any of them, `input` is a strut
///         run file. A bag's stamps that went backwards count in the report's
///         `out_of_order`.
///
/// Returns:
///     the report (`FuseReport`), with `messages_written` and `error` (why the
///     input broke in the middle, else `None`; a `UserWarning` says so too).
///
/// Raises:
///     RunFileError: the input cannot be opened or is not MCAP; a bag topic of the wrong
///     type, a topic or joint the bag lacks. InvalidParameterError: the output is the
///     input, a bad option, `"best"`, a mapping that is incomplete or wrong.
#[pyfunction]
#[pyo3(signature = (input, output, *, config = None, strut = None, smooth = false,
                    encoder_latency_s = None, estimate_every = 1, estimate_block = None,
                    accel_block = None, compression = "zstd", max_gap_ns = None,
                    progress = None, ros2_map = None, accel_topic = None,
                    accel_axis = None, encoder_topic = None, joint = None, encoder_index = None,
                    encoder_scale = None, reference_topic = None, reference_joint = None,
                    reference_index = None, reference_scale = None, stamp = None, strict = false))]
#[allow(clippy::too_many_arguments, clippy::needless_pass_by_value)] // `strut fuse`'s options
pub fn fuse_file<'py>(
    py: Python<'py>,
    input: PathBuf,
    output: PathBuf,
    config: Option<&Bound<'py, PyAny>>,
    strut: Option<String>,
    smooth: bool,
    encoder_latency_s: Option<f64>,
    estimate_every: u64,
    estimate_block: Option<usize>,
    accel_block: Option<usize>,
    compression: &str,
    max_gap_ns: Option<u64>,
    progress: Option<&Bound<'py, PyAny>>,
    ros2_map: Option<PathBuf>,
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
) -> PyResult<Bound<'py, PyAny>> {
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
    let opened = kw.input(&input, strut.as_deref())?;
    let mut req = FuseRequest::new(input, output);
    req.config = choice_from(config, ConfigChoice::Auto)?;
    req.strut = strut;
    req.smooth = smooth;
    req.encoder_latency_s = encoder_latency_s;
    req.estimate_every = estimate_every;
    req.estimate_block = estimate_block;
    req.accel_block = accel_block;
    req.compression = crate::convert::compression(compression)?;
    if let Some(g) = max_gap_ns {
        req.max_reference_gap_ns = g;
    }
    let bar = tuning_bar(py, progress, "fuse_file")?;
    let out =
        py.detach(|| fuse_input_with_tuning(&opened, &req, &|d, t| bar.report(d, t), &mut |_| {}));
    bar.close(py)?;
    let out = out.map_err(PyStrutErr)?;
    warn_all(py, &out.resolved.warnings)?;
    warn_all(py, &opened.notes())?;
    let mut report = report_json(&out.report, &out.resolved, smooth);
    if let Some(o) = report.as_object_mut() {
        o.insert("messages_written".into(), out.report.messages.into());
        o.insert("error".into(), out.error.clone().into());
    }
    if let Some(e) = &out.error {
        warn_all(
            py,
            &[format!(
                "{e} (the samples before it were fused and written to {})",
                req.output.display()
            )],
        )?;
    }
    json_value(py, &report)
}

/// Calibrates a machine once, as `strut tune`: tunes the whole model (Q, R, the drive's
/// mode, the encoder latency, the noise scale and the model error) against the run's laser
/// reference, else by innovation likelihood.
///
/// Arguments:
///     run: the calibration `Run`, or an MCAP file's path (`strut` picks the strut).
///     encoder_latency_s: known latency, s (then it is not estimated).
///     max_evaluations: filter passes of the search (a reference search still unsettled
///         restarts from its best point, as many passes at a time, up to three times, until
///         a restart gains less than 1 %).
///     force: return the configuration even when the search did not converge.
///     progress: True for a bar over the tuning's filter passes (tqdm when it is installed,
///         else a line on stderr every second), or a callable `progress(done, total)` called
///         after each pass (`total` is the planned passes; `done == total` once at the end).
///         None or False: silence.
///
/// Returns:
///     the configuration file as a dict (`save_config` writes it; `fuse(run,
///     config=...)` applies it), with the tuning's record under `"calibration"`.
///
/// Raises:
///     TooShortError: fewer than 100 accelerometer samples or 10 encoder fixes.
///     NoConvergenceError: the search did not converge (and not `force`).
#[pyfunction]
#[pyo3(signature = (run, *, strut = None, encoder_latency_s = None, max_evaluations = 300,
                    force = false, progress = None))]
#[allow(clippy::needless_pass_by_value)] // pyo3 extracts the strut as an owned String
pub fn tune<'py>(
    py: Python<'py>,
    run: &Bound<'py, PyAny>,
    strut: Option<String>,
    encoder_latency_s: Option<f64>,
    max_evaluations: usize,
    force: bool,
    progress: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let mut opts = TuneOptions::default();
    opts.encoder_latency_s = encoder_latency_s;
    opts.max_evaluations = max_evaluations;
    let bar = tuning_bar(py, progress, "tune")?;
    let tuned = with_run(py, run, strut.as_deref(), "tune", |r, source| {
        tune_run_with_progress(r, source, &opts, &|d, t| bar.report(d, t))
    });
    bar.close(py)?;
    let tuned = tuned?;
    tuned.check_writable(force).map_err(PyStrutErr)?;
    json_value(py, &tuned.to_json()["config"])
}

/// The bar of a tuning's `progress=`, over filter passes (the total is the library's plan,
/// sent with every update).
pub fn tuning_bar(
    py: Python<'_>,
    progress: Option<&Bound<'_, PyAny>>,
    desc: &str,
) -> PyResult<crate::progress::Bar> {
    crate::progress::Bar::new(py, progress, 0, desc, "pass")
}

/// `f(run, source)` on a `Run` (named by [`run_source_label`]) or on an MCAP file's path (read
/// as the CLI reads it, [`read_command_run`]; named by its path), without the GIL. A truncated
/// file's intact part is used, with a warning. `what` names the function in a type error.
fn with_run<T: Send>(
    py: Python<'_>,
    run: &Bound<'_, PyAny>,
    strut: Option<&str>,
    what: &str,
    f: impl FnOnce(&strut_kf::strut::run::Run, &str) -> Result<T, AppError> + Send,
) -> PyResult<T> {
    if let Ok(r) = run.cast::<crate::run::Run>() {
        let r = r.get();
        let source = run_source_label(&r.inner);
        return py
            .detach(|| f(&r.inner, &source))
            .map_err(|e| PyStrutErr(e).into());
    }
    let path: PathBuf = run.extract().map_err(|_| {
        pyo3::exceptions::PyTypeError::new_err(format!(
            "{what}() takes a Run or an MCAP file's path"
        ))
    })?;
    let (out, truncated) = py
        .detach(|| {
            let input = Input::run_file(&path);
            let (r, _, truncated) = read_command_run(&input, strut)?;
            Ok::<_, AppError>((f(&r, &path.display().to_string())?, truncated))
        })
        .map_err(PyStrutErr)?;
    if let Some(t) = truncated {
        warn_all(py, &[format!("{t} (the intact part was used)")])?;
    }
    Ok(out)
}

/// Calibration at rest, as `strut calibrate`: δa_p (the mean output at rest, m/s²), the
/// physical Q from the Allan deviation of the longest segment at rest (K bounded by the last
/// Allan point when white noise hides the drift), and R = step²/12 from the encoder's step.
///
/// Arguments:
///     run: a `Run`, or an MCAP file's path (a truncated file's intact part is used, with a
///         warning).
///     strut: the strut (default `strut`, or the file's only strut).
///
/// Returns:
///     `{"config": ..., "report": ...}`: the configuration file as a dict (`save_config`
///     writes the file `strut calibrate -o` writes) and the report of `strut calibrate --json`.
///
/// Raises:
///     TooShortError: no segment at rest (encoder still within 1 µm for ±50 ms, ≥ 100
///     samples). RunFileError: the file cannot be read.
#[pyfunction]
#[pyo3(signature = (run, *, strut = None))]
#[allow(clippy::needless_pass_by_value)] // pyo3 extracts the strut as an owned String
pub fn calibrate<'py>(
    py: Python<'py>,
    run: &Bound<'py, PyAny>,
    strut: Option<String>,
) -> PyResult<Bound<'py, PyAny>> {
    let (cal, source, strut) = with_run(py, run, strut.as_deref(), "calibrate", |r, source| {
        Ok((
            calibrate_run(r, source)?,
            source.to_owned(),
            r.strut.clone(),
        ))
    })?;
    let out = serde_json::json!({
        "config": strut_io::config::config_file_to_value(&cal.file),
        "report": cal.to_json(&source, &strut, None, None),
    });
    json_value(py, &out)
}
