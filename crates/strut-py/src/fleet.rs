//! The native half of `strut_kf.fleet` (`python/strut_kf/fleet.py`, which schedules the runs
//! on Dask or on threads): a batch's plan, one of its runs, its summary, each through
//! `strut_io::fleet` — the functions `strut fuse DIR_OR_GLOB... -o OUTDIR/` calls. Conversion
//! only.

use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::PyDict;
use strut_io::app::{ConfigChoice, FuseRequest};
use strut_io::fleet::{self, FleetError, FleetOptions, PlannedRun};

use crate::config::{choice_from, json_value};
use crate::error::PyStrutErr;

/// The runs of a batch (`strut fuse INPUTS... -o OUT_DIR/`'s rules), without fusing any.
///
/// Arguments:
///     inputs: run files, directories (walked for `*.mcap`) and patterns.
///     out_dir: the batch's output directory.
///
/// Returns:
///     one dict a run with `name`, `input`, `output` and `report` (paths as strings).
///
/// Raises:
///     RunFileError: a missing path, a pattern that matches nothing, a directory without a
///     `.mcap` file, an output directory that is a file. InvalidParameterError: two inputs
///     that would write the same output, an output that is an input.
#[pyfunction]
#[allow(clippy::needless_pass_by_value)] // pyo3 extracts owned paths
pub fn fleet_plan(
    py: Python<'_>,
    inputs: Vec<PathBuf>,
    out_dir: PathBuf,
) -> PyResult<Vec<Bound<'_, PyDict>>> {
    let plan = py
        .detach(|| fleet::plan(&inputs, &out_dir))
        .map_err(PyStrutErr)?;
    plan.runs
        .iter()
        .map(|r| {
            let d = PyDict::new(py);
            d.set_item("name", r.name.display().to_string())?;
            d.set_item("input", r.input.display().to_string())?;
            d.set_item("output", r.output.display().to_string())?;
            d.set_item("report", r.report.display().to_string())?;
            Ok(d)
        })
        .collect()
}

/// Fuses one run of a batch and writes its report file, without the GIL.
///
/// Arguments:
///     name, input, output, report: one run of `fleet_plan`.
///     config, strut, smooth, encoder_latency_s, estimate_every, compression: as `fuse_file`.
///
/// Returns:
///     the report of `fuse_file` with the run's `run`, `status`, `report` and `notes`. A run
///     that cannot be fused is a report with `status` `"failed"` and its `error`.
///
/// Raises:
///     InvalidParameterError: only a request that every run would fail (a bad option or
///     configuration).
#[pyfunction]
#[pyo3(signature = (name, input, output, report, *, config = None, strut = None,
                    smooth = false, encoder_latency_s = None, estimate_every = 1,
                    compression = "zstd"))]
#[allow(clippy::too_many_arguments)] // `strut fuse`'s options
pub fn fleet_fuse<'py>(
    py: Python<'py>,
    name: PathBuf,
    input: PathBuf,
    output: PathBuf,
    report: PathBuf,
    config: Option<&Bound<'py, PyAny>>,
    strut: Option<String>,
    smooth: bool,
    encoder_latency_s: Option<f64>,
    estimate_every: u64,
    compression: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let mut req = FuseRequest::new(&input, &output);
    req.config = choice_from(config, ConfigChoice::Auto)?;
    req.strut = strut;
    req.smooth = smooth;
    req.encoder_latency_s = encoder_latency_s;
    req.estimate_every = estimate_every;
    req.compression = crate::convert::compression(compression)?;
    let run = PlannedRun {
        input,
        name,
        output,
        report,
    };
    let opts = FleetOptions::new(req);
    let result = py
        .detach(|| fleet::fuse_one(&run, &opts))
        .map_err(PyStrutErr)?;
    json_value(py, &result.json)
}

/// Writes `OUT_DIR/summary.csv` of the reports `fleet_fuse` returned.
///
/// Arguments:
///     out_dir: the batch's output directory.
///     reports: the reports of `fleet_fuse`, in the plan's order.
///
/// Returns:
///     `(columns, rows)`: the values of the CSV, `None` where empty.
///
/// Raises:
///     RunFileError: the file cannot be written. ValueError: a report is not JSON.
#[pyfunction]
#[allow(clippy::needless_pass_by_value)] // pyo3 extracts owned values
pub fn fleet_summary<'py>(
    py: Python<'py>,
    out_dir: PathBuf,
    reports: Vec<Bound<'py, PyAny>>,
) -> PyResult<(Vec<String>, Bound<'py, PyAny>)> {
    let dumps = py.import("json")?.getattr("dumps")?;
    let values = reports
        .iter()
        .map(|r| {
            let text: String = dumps.call1((r,))?.extract()?;
            serde_json::from_str(&text).map_err(|e| {
                pyo3::exceptions::PyValueError::new_err(format!("a report is not JSON: {e}"))
            })
        })
        .collect::<PyResult<Vec<serde_json::Value>>>()?;
    let path = out_dir.join(fleet::SUMMARY_CSV);
    py.detach(|| fleet::write_summary_csv(&path, &values))
        .map_err(|error| PyStrutErr(FleetError::Io { path, error }))?;
    let rows: Vec<serde_json::Value> = values
        .iter()
        .map(|v| serde_json::Value::Array(fleet::summary_row(v)))
        .collect();
    Ok((
        fleet::summary_columns(),
        json_value(py, &serde_json::Value::Array(rows))?,
    ))
}
