//! Configurations between Python and the application layer: a configuration is a dict of
//! the configuration file's own keys (`docs/cli.md`), converted through its JSON text, so that
//! every field reaches Python from the one serde schema of `strut_io::config` and none from a
//! hand-kept list. `load_config` / `save_config` read and write the file itself.

use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use strut_io::app::{ConfigChoice, Resolved};
use strut_io::config::{
    ConfigFile, config_file_to_json, config_file_with_overrides, read_config_file,
    write_config_file,
};
use strut_kf::strut::fusion::FusionConfig;

use crate::error::{PyStrutErr, param_err};

/// A configuration dict as the file it stands for: the dict's keys are the configuration
/// file's (`docs/cli.md`), overriding those of the paper's configuration
/// ([`strut_io::config::config_file_with_overrides`]: unknown keys are refused by name).
pub fn config_file_from_dict(d: &Bound<'_, PyDict>) -> PyResult<ConfigFile> {
    let text = to_json_text(d)?;
    config_file_with_overrides(&ConfigFile::from(FusionConfig::paper()), &text)
        .map_err(|e| PyStrutErr(e).into())
}

/// `json.dumps(obj)`, NumPy arrays and scalars turned into lists and floats first.
fn to_json_text(obj: &Bound<'_, PyAny>) -> PyResult<String> {
    let py = obj.py();
    let json = py.import("json")?;
    let kwargs = PyDict::new(py);
    // `default` is called for what json cannot encode: NumPy arrays and scalars have `tolist`.
    let default = py
        .import("operator")?
        .getattr("methodcaller")?
        .call1(("tolist",))?;
    kwargs.set_item("default", default)?;
    kwargs.set_item("allow_nan", false)?;
    json.getattr("dumps")?
        .call((obj,), Some(&kwargs))
        .map_err(|e| {
            pyo3::exceptions::PyTypeError::new_err(format!(
                "a configuration dict must hold numbers, strings, lists and None ({e})"
            ))
        })?
        .extract()
}

/// The dict of a configuration file: `json.loads` of its text, so its keys are the file's.
pub fn config_file_dict<'py>(py: Python<'py>, f: &ConfigFile) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?
        .getattr("loads")?
        .call1((config_file_to_json(f),))
}

/// The dict of a fusion configuration (the file's keys).
pub fn config_dict<'py>(py: Python<'py>, cfg: &FusionConfig<f64>) -> PyResult<Bound<'py, PyAny>> {
    config_file_dict(py, &ConfigFile::from(*cfg))
}

/// A JSON value of the application layer as a Python object (`json.loads`).
pub fn json_value<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.getattr("loads")?.call1((v.to_string(),))
}

/// `config=`: `"auto"`, `"paper"`, a configuration file's path (`str` or `os.PathLike`), or a
/// dict of the file's keys ([`config_file_from_dict`]); `None` is `default`.
pub fn choice_from(
    obj: Option<&Bound<'_, PyAny>>,
    default: ConfigChoice,
) -> PyResult<ConfigChoice> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(default);
    };
    if let Ok(d) = obj.cast::<PyDict>() {
        return Ok(ConfigChoice::Given {
            config: Box::new(config_file_from_dict(d)?),
            label: "custom".to_owned(),
        });
    }
    if let Ok(s) = obj.cast::<PyString>() {
        let s: String = s.extract()?;
        return ConfigChoice::parse(&s).map_err(|e| PyStrutErr(e).into());
    }
    if let Ok(p) = obj.extract::<std::path::PathBuf>() {
        return Ok(ConfigChoice::File(p));
    }
    Err(pyo3::exceptions::PyTypeError::new_err(format!(
        "config must be \"auto\", \"paper\", a configuration file's path or a dict of its keys, \
         got {}",
        obj.get_type().name()?
    )))
}

/// The configuration of a streaming filter: `"paper"` (also `None`), a file's path or a dict.
/// `"auto"` needs a run to tune on, which a streaming filter does not have.
pub fn config_from(obj: Option<&Bound<'_, PyAny>>) -> PyResult<FusionConfig<f64>> {
    match choice_from(obj, ConfigChoice::Paper)? {
        ConfigChoice::Paper => Ok(FusionConfig::paper()),
        ConfigChoice::Given { config, .. } => Ok(config.fusion),
        ConfigChoice::File(p) => read_config_file(&p)
            .map(|f| f.fusion)
            .map_err(|e| PyStrutErr(e).into()),
        ConfigChoice::Auto => Err(param_err(
            "\"auto\" tunes on a run: use strut_kf.tune(run) (or fuse(run)) and pass its \
             configuration"
                .to_owned(),
        )),
    }
}

/// Python warnings (`UserWarning`) for what the application layer wants the user to hear.
pub fn warn_all(py: Python<'_>, warnings: &[String]) -> PyResult<()> {
    let category = py.get_type::<pyo3::exceptions::PyUserWarning>();
    for w in warnings {
        let msg =
            std::ffi::CString::new(w.replace('\0', " ")).map_err(|e| param_err(e.to_string()))?;
        PyErr::warn(py, &category, &msg, 1)?;
    }
    Ok(())
}

/// The configuration file a fuse ran with: its filter configuration, offset and latency, so
/// that `save_config(result["config"], path)` and a later `fuse(run, config=path)` repeat it.
pub fn resolved_file(r: &Resolved) -> ConfigFile {
    let mut f = ConfigFile::from(r.config);
    f.encoder_latency_s = Some(r.encoder_latency_s);
    f.accel_offset_mps2 = Some(r.accel_offset_mps2).filter(|o| *o != 0.0);
    f
}

/// Reads a configuration file (`strut tune -o`, `strut calibrate -o`,
/// `save_config`; format versions 1 and 2) as a dict of its keys.
///
/// Raises:
///     RunFileError: missing, empty or unreadable. InvalidParameterError: not the schema
///     (the message names the key, line and column), another version, an invalid value.
#[pyfunction]
#[allow(clippy::needless_pass_by_value)] // pyo3 extracts the path as an owned PathBuf
pub fn load_config(py: Python<'_>, path: PathBuf) -> PyResult<Bound<'_, PyAny>> {
    let f = read_config_file(&path).map_err(PyStrutErr)?;
    config_file_dict(py, &f)
}

/// Writes a configuration (missing keys take the paper's values) as a configuration file
/// that `strut fuse --config` and `load_config` read.
///
/// Raises:
///     InvalidParameterError: an unknown key (named) or an invalid value. RunFileError.
#[pyfunction]
#[allow(clippy::needless_pass_by_value)] // pyo3 extracts the path as an owned PathBuf
pub fn save_config(config: &Bound<'_, PyDict>, path: PathBuf) -> PyResult<()> {
    let f = config_file_from_dict(config)?;
    write_config_file(&path, &f).map_err(|e| PyStrutErr(e).into())
}
