//! JSON configuration files of the fusion filter: [`FusionConfig<f64>`] (the core has no serde)
//! plus the pre-correction offset a calibration found, as `strut calibrate -o` writes them and
//! `strut fuse --config FILE` reads them.
//!
//! # Schema (format version 5; the full table is in docs/cli.md)
//!
//! ```json
//! {
//!   "format": "strut_kf.fusion_config",
//!   "version": 1,
//!   "process_noise": { "model": "paper", "q0_m2ps4": 0.09 },
//!   "r_encoder_m2": 9e-12,
//!   "p0_diag": [1e-6, 4e-5, 3e-4],
//!   "gate_chi2": null,
//!   "dropout_after_s": 0.05,
//!   "max_latency_s": 0.05,
//!   "compliance_s2": 0.0,
//!   "compliance_tau_s": 0.0,
//!   "max_gap_s": 60.0,
//!   "reacquire_after": 0,
//!   "accel_offset_mps2": 0.0149,
//!   "notes": ["free text"]
//! }
//! ```
//!
//! | key | unit | meaning ([`FusionConfig`] field) |
//! |---|---|---|
//! | `format`, `version` | – | optional; when present they must be `"strut_kf.fusion_config"` and 1 to 5 |
//! | `process_noise` | – | `{"model": "paper", "q0_m2ps4"}` ([`ProcessNoise::Paper`], m²/s⁴ per step) or `{"model": "physical", "accel_white_psd_m2ps3", "bias_rw_psd_m2ps5"}` ([`ProcessNoise::Physical`]) |
//! | `r_encoder_m2` | m² | variance of an encoder fix (`R`) |
//! | `p0_diag` | m², m²/s², m²/s⁴ | initial covariance diagonal |
//! | `gate_chi2` | – | χ² gate on the NIS (1 dof), `null` for none |
//! | `dropout_after_s` | s | dropout flag after this long without a fix |
//! | `max_latency_s` | s | oldest delayed fix still applied |
//! | `compliance_s2` | s² | drive compliance `1/ω_n²` (0 = rigid) |
//! | `compliance_tau_s` | s | low-pass of the compliance term's acceleration |
//! | `max_gap_s` | s | optional (default 60): a longer gap re-initialises the filter |
//! | `reacquire_after` | – | optional (default 0 = never): gated fixes in a row after which the next re-acquires the encoder |
//! | `backlash_m` | m | optional (default 0; version 3; negative from version 5: the play on the encoder's side): the play between screw and nut ([`FusionConfig::backlash_m`]) |
//! | `shared_model_error_m` | m | optional (default 0; version 4): the part of `model_error_m` shared with the machine's other struts ([`FusionConfig::shared_model_error_m`]; `strut hexapod-calibrate` writes it) |
//! | `accel_offset_mps2` | m/s² | optional: pre-correction δa_p subtracted from every accelerometer sample before fusion |
//! | `notes` | – | optional free text (where the values came from) |
//!
//! Every other [`FusionConfig`] key is required, unknown keys are refused (a typo must not fall back
//! to a default silently), and the result must pass [`FusionConfig::validate`].
//! Floats are written in the shortest form that parses back to the same `f64`.

use std::fmt;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use strut_kf::strut::fusion::{FusionConfig, ProcessNoise};

use crate::error::IoError;

/// The value of the `format` key.
pub const CONFIG_FORMAT: &str = "strut_kf.fusion_config";
/// The format version this module writes and reads.
pub const CONFIG_VERSION: u32 = 5;

/// A configuration file: the filter's configuration and what else a calibration found.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigFile {
    /// The filter's configuration.
    pub fusion: FusionConfig<f64>,
    /// Pre-correction offset δa_p (m/s²) to subtract from every accelerometer sample.
    pub accel_offset_mps2: Option<f64>,
    /// Free-text notes (provenance of the values).
    pub notes: Vec<String>,
    /// Encoder latency (s) that `strut tune` found or was given: the fuse removes it from the
    /// encoder's timestamps. `None`: the run's `encoder.latency_s` metadata, else 0.
    pub encoder_latency_s: Option<f64>,
    /// How the configuration was obtained and what it achieved on that run (written by
    /// `strut tune`; informational, except that a run whose rates differ is warned about).
    pub calibration: Option<CalibrationRecord>,
}

/// What a tuning found on the run it was tuned on (the `calibration` key).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationRecord {
    /// `"reference"` (minimum error against the run's reference) or `"likelihood"` (maximum
    /// innovation likelihood, no reference).
    pub method: String,
    /// The run it was tuned on (a path, for provenance).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
    /// Median accelerometer rate of that run, Hz.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub accel_rate_hz: Option<f64>,
    /// Median encoder rate of that run, Hz.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub encoder_rate_hz: Option<f64>,
    /// Position error STD against the reference on that run, m (method `reference`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub position_std_m: Option<f64>,
    /// Share of estimates whose error (less its mean) is within 2σ, on that run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coverage_2sigma: Option<f64>,
    /// Mean NIS of the encoder fixes on that run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean_nis: Option<f64>,
    /// Filter passes the tuning took.
    pub evaluations: usize,
    /// Whether the search converged (else its budget ran out).
    pub converged: bool,
}

impl CalibrationRecord {
    /// The streams whose median rate (Hz) differs from the calibration run's by more than
    /// 20 %: `(stream, now_hz, calibration_hz)` each, for a warning (the tuned noise model may
    /// not carry over).
    pub fn rate_mismatches(
        &self,
        accel_rate_hz: Option<f64>,
        encoder_rate_hz: Option<f64>,
    ) -> Vec<(&'static str, f64, f64)> {
        [
            ("accelerometer", accel_rate_hz, self.accel_rate_hz),
            ("encoder", encoder_rate_hz, self.encoder_rate_hz),
        ]
        .into_iter()
        .filter_map(|(what, now, cal)| match (now, cal) {
            (Some(y), Some(x)) if x.is_finite() && y.is_finite() && (y / x - 1.0).abs() > 0.2 => {
                Some((what, y, x))
            }
            _ => None,
        })
        .collect()
    }
}

impl From<FusionConfig<f64>> for ConfigFile {
    fn from(fusion: FusionConfig<f64>) -> Self {
        ConfigFile {
            fusion,
            accel_offset_mps2: None,
            notes: Vec::new(),
            encoder_latency_s: None,
            calibration: None,
        }
    }
}

/// An error reading or writing a configuration file.
#[derive(Debug)]
#[non_exhaustive]
pub enum ConfigError {
    /// The file could not be opened, read or written ([`IoError::Open`], [`IoError::NotAFile`],
    /// [`IoError::Empty`], [`IoError::Io`]).
    Io(IoError),
    /// The text is not JSON of this schema (syntax, missing or unknown key, wrong type).
    Json {
        /// The file, when the text came from one.
        path: Option<PathBuf>,
        /// Line of the error (1-based; 0 when unknown).
        line: usize,
        /// Column of the error (1-based; 0 when unknown).
        column: usize,
        /// What serde_json said.
        detail: String,
    },
    /// The values parse but do not make a valid configuration.
    Invalid {
        /// The file, when the text came from one.
        path: Option<PathBuf>,
        /// What is wrong.
        detail: String,
    },
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let name = |p: &Option<PathBuf>| {
            p.as_ref()
                .map_or_else(|| "configuration".to_owned(), |p| p.display().to_string())
        };
        match self {
            ConfigError::Io(e) => write!(f, "{e}"),
            ConfigError::Json {
                path,
                line,
                column,
                detail,
            } => write!(
                f,
                "{}: not a valid fusion configuration (line {line}, column {column}): {detail}",
                name(path)
            ),
            ConfigError::Invalid { path, detail } => {
                write!(f, "{}: invalid fusion configuration: {detail}", name(path))
            }
        }
    }
}

impl std::error::Error for ConfigError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            ConfigError::Io(e) => Some(e),
            _ => None,
        }
    }
}

impl ConfigError {
    fn with_path(self, p: &Path) -> Self {
        match self {
            ConfigError::Json {
                line,
                column,
                detail,
                ..
            } => ConfigError::Json {
                path: Some(p.to_path_buf()),
                line,
                column,
                detail,
            },
            ConfigError::Invalid { detail, .. } => ConfigError::Invalid {
                path: Some(p.to_path_buf()),
                detail,
            },
            e @ ConfigError::Io(_) => e,
        }
    }
}

#[derive(Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
enum NoiseJson {
    Paper {
        q0_m2ps4: f64,
    },
    Physical {
        accel_white_psd_m2ps3: f64,
        bias_rw_psd_m2ps5: f64,
    },
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ConfigJson {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    format: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    version: Option<u32>,
    process_noise: NoiseJson,
    r_encoder_m2: f64,
    p0_diag: [f64; 3],
    gate_chi2: Option<f64>,
    dropout_after_s: f64,
    max_latency_s: f64,
    compliance_s2: f64,
    compliance_tau_s: f64,
    #[serde(default = "default_max_gap_s")]
    max_gap_s: f64,
    #[serde(default = "default_reacquire_after")]
    reacquire_after: u32,
    #[serde(default)]
    jerk_psd_m2ps5: f64,
    #[serde(default)]
    backlash_m: f64,
    #[serde(default)]
    model_error_m: f64,
    #[serde(default)]
    shared_model_error_m: f64,
    #[serde(default = "default_full_scale")]
    accel_full_scale_mps2: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    accel_offset_mps2: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    encoder_latency_s: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    calibration: Option<CalibrationRecord>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    notes: Vec<String>,
}

/// The default of the optional `accel_full_scale_mps2` key (±16 g).
fn default_full_scale() -> f64 {
    strut_kf::strut::fusion::DEFAULT_ACCEL_FULL_SCALE_MPS2
}

/// The default of the optional `max_gap_s` key: that of [`FusionConfig::paper`].
fn default_max_gap_s() -> f64 {
    FusionConfig::<f64>::paper().max_gap_s
}

/// The default of the optional `reacquire_after` key: that of [`FusionConfig::paper`].
fn default_reacquire_after() -> u32 {
    FusionConfig::<f64>::paper().reacquire_after
}

fn to_json(cfg: &ConfigFile) -> ConfigJson {
    let c = &cfg.fusion;
    ConfigJson {
        format: Some(CONFIG_FORMAT.to_owned()),
        version: Some(CONFIG_VERSION),
        process_noise: match c.process_noise {
            ProcessNoise::Paper { q0_m2ps4 } => NoiseJson::Paper { q0_m2ps4 },
            ProcessNoise::Physical {
                accel_white_psd_m2ps3,
                bias_rw_psd_m2ps5,
            } => NoiseJson::Physical {
                accel_white_psd_m2ps3,
                bias_rw_psd_m2ps5,
            },
        },
        r_encoder_m2: c.r_encoder_m2,
        p0_diag: c.p0_diag,
        gate_chi2: c.gate_chi2,
        dropout_after_s: c.dropout_after_s,
        max_latency_s: c.max_latency_s,
        compliance_s2: c.compliance_s2,
        compliance_tau_s: c.compliance_tau_s,
        max_gap_s: c.max_gap_s,
        reacquire_after: c.reacquire_after,
        jerk_psd_m2ps5: c.jerk_psd_m2ps5,
        model_error_m: c.model_error_m,
        shared_model_error_m: c.shared_model_error_m,
        accel_full_scale_mps2: c.accel_full_scale_mps2,
        backlash_m: c.backlash_m,
        accel_offset_mps2: cfg.accel_offset_mps2,
        encoder_latency_s: cfg.encoder_latency_s,
        calibration: cfg.calibration.clone(),
        notes: cfg.notes.clone(),
    }
}

fn invalid(detail: String) -> ConfigError {
    ConfigError::Invalid { path: None, detail }
}

fn from_json(j: ConfigJson) -> Result<ConfigFile, ConfigError> {
    if let Some(f) = &j.format
        && f != CONFIG_FORMAT
    {
        return Err(invalid(format!(
            "format is {f:?}, expected {CONFIG_FORMAT:?}"
        )));
    }
    if let Some(v) = j.version
        && !(1..=CONFIG_VERSION).contains(&v)
    {
        return Err(invalid(format!(
            "version {v} is not supported (this build reads versions 1 to {CONFIG_VERSION})"
        )));
    }
    // A negative play (on the encoder's side) is version 5's: a reader of versions 3 and 4
    // refuses it, so a file that says it is one of theirs must not hold it.
    if j.backlash_m < 0.0 && j.version.is_some_and(|v| v < 5) {
        return Err(invalid(format!(
            "backlash_m < 0 (the play on the encoder's side) needs version 5, the file says {}",
            j.version.unwrap_or(CONFIG_VERSION)
        )));
    }
    let fusion = FusionConfig {
        process_noise: match j.process_noise {
            NoiseJson::Paper { q0_m2ps4 } => ProcessNoise::Paper { q0_m2ps4 },
            NoiseJson::Physical {
                accel_white_psd_m2ps3,
                bias_rw_psd_m2ps5,
            } => ProcessNoise::Physical {
                accel_white_psd_m2ps3,
                bias_rw_psd_m2ps5,
            },
        },
        r_encoder_m2: j.r_encoder_m2,
        p0_diag: j.p0_diag,
        gate_chi2: j.gate_chi2,
        dropout_after_s: j.dropout_after_s,
        max_latency_s: j.max_latency_s,
        compliance_s2: j.compliance_s2,
        compliance_tau_s: j.compliance_tau_s,
        max_gap_s: j.max_gap_s,
        reacquire_after: j.reacquire_after,
        model_error_m: j.model_error_m,
        shared_model_error_m: j.shared_model_error_m,
        accel_full_scale_mps2: j.accel_full_scale_mps2,
        jerk_psd_m2ps5: j.jerk_psd_m2ps5,
        backlash_m: j.backlash_m,
    };
    fusion.validate().map_err(|e| invalid(e.to_string()))?;
    if let Some(o) = j.accel_offset_mps2
        && !o.is_finite()
    {
        return Err(invalid("accel_offset_mps2 must be finite".to_owned()));
    }
    if let Some(l) = j.encoder_latency_s
        && !(l.is_finite() && l >= 0.0)
    {
        return Err(invalid(
            "encoder_latency_s must be finite and >= 0".to_owned(),
        ));
    }
    Ok(ConfigFile {
        fusion,
        accel_offset_mps2: j.accel_offset_mps2,
        notes: j.notes,
        encoder_latency_s: j.encoder_latency_s,
        calibration: j.calibration,
    })
}

/// Parses a whole configuration file's text (see the module docs for the schema).
pub fn config_file_from_json(text: &str) -> Result<ConfigFile, ConfigError> {
    let j: ConfigJson = serde_json::from_str(text).map_err(|e| ConfigError::Json {
        path: None,
        line: e.line(),
        column: e.column(),
        detail: e.to_string(),
    })?;
    from_json(j)
}

/// A configuration file built from `base` with the top-level keys of the JSON object
/// `overrides` replaced (Python's `config={"gate_chi2": 9.0}`): the same schema, names and
/// checks as a file, so an unknown key is refused by name and the result must validate. A key
/// given as `null` is set to `null` (`"gate_chi2": null` removes the gate).
pub fn config_file_with_overrides(
    base: &ConfigFile,
    overrides: &str,
) -> Result<ConfigFile, ConfigError> {
    let json_err = |e: serde_json::Error| ConfigError::Json {
        path: None,
        line: e.line(),
        column: e.column(),
        detail: e.to_string(),
    };
    let over: serde_json::Value = serde_json::from_str(overrides).map_err(json_err)?;
    let serde_json::Value::Object(over) = over else {
        return Err(invalid(
            "a configuration must be a JSON object (a dict of the file's keys)".to_owned(),
        ));
    };
    let mut merged = serde_json::to_value(to_json(base)).map_err(json_err)?;
    if let serde_json::Value::Object(m) = &mut merged {
        for (k, v) in over {
            m.insert(k, v);
        }
    }
    let j: ConfigJson = serde_json::from_value(merged).map_err(json_err)?;
    from_json(j)
}

/// Parses the fusion configuration of a configuration file's text (other keys are checked,
/// then dropped).
pub fn config_from_json(text: &str) -> Result<FusionConfig<f64>, ConfigError> {
    config_file_from_json(text).map(|c| c.fusion)
}

/// A configuration file as a JSON value (the file's object: what Python's dicts hold).
pub fn config_file_to_value(cfg: &ConfigFile) -> serde_json::Value {
    // Plain structs of floats and strings serialise; `Null` is unreachable.
    serde_json::to_value(to_json(cfg)).unwrap_or_default()
}

/// The JSON text of a configuration file (pretty-printed, with a final newline).
pub fn config_file_to_json(cfg: &ConfigFile) -> String {
    // Serialising plain structs of floats and strings cannot fail; non-finite floats (which a
    // valid configuration has none of) would be written as `null`.
    let mut s = serde_json::to_string_pretty(&to_json(cfg)).unwrap_or_default();
    s.push('\n');
    s
}

/// The JSON text of a fusion configuration.
pub fn config_to_json(cfg: &FusionConfig<f64>) -> String {
    config_file_to_json(&ConfigFile::from(*cfg))
}

fn read_text(path: &Path) -> Result<String, ConfigError> {
    let meta = std::fs::metadata(path).map_err(|source| {
        ConfigError::Io(IoError::Open {
            path: path.to_path_buf(),
            source,
        })
    })?;
    if !meta.is_file() {
        return Err(ConfigError::Io(IoError::NotAFile {
            path: path.to_path_buf(),
        }));
    }
    if meta.len() == 0 {
        return Err(ConfigError::Io(IoError::Empty {
            path: path.to_path_buf(),
        }));
    }
    std::fs::read_to_string(path).map_err(|source| {
        ConfigError::Io(IoError::Io {
            path: path.to_path_buf(),
            source,
        })
    })
}

/// Reads a whole configuration file.
pub fn read_config_file(path: impl AsRef<Path>) -> Result<ConfigFile, ConfigError> {
    let path = path.as_ref();
    config_file_from_json(&read_text(path)?).map_err(|e| e.with_path(path))
}

/// Reads the fusion configuration of a configuration file.
pub fn read_config(path: impl AsRef<Path>) -> Result<FusionConfig<f64>, ConfigError> {
    read_config_file(path).map(|c| c.fusion)
}

/// Writes a whole configuration file (the configuration is validated first).
pub fn write_config_file(path: impl AsRef<Path>, cfg: &ConfigFile) -> Result<(), ConfigError> {
    let path = path.as_ref();
    cfg.fusion
        .validate()
        .map_err(|e| invalid(e.to_string()).with_path(path))?;
    std::fs::write(path, config_file_to_json(cfg)).map_err(|source| {
        ConfigError::Io(IoError::Io {
            path: path.to_path_buf(),
            source,
        })
    })
}

/// Writes a fusion configuration as a configuration file.
pub fn write_config(path: impl AsRef<Path>, cfg: &FusionConfig<f64>) -> Result<(), ConfigError> {
    write_config_file(path, &ConfigFile::from(*cfg))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_bit_for_bit() {
        let mut cfg = FusionConfig::<f64>::paper();
        cfg.gate_chi2 = Some(16.0);
        cfg.compliance_s2 = 1.0 / 3.0 * 1e-4;
        let file = ConfigFile {
            fusion: cfg,
            accel_offset_mps2: Some(0.014_9),
            notes: vec!["test".into()],
            encoder_latency_s: Some(1e-3),
            calibration: Some(CalibrationRecord {
                method: "reference".into(),
                source: Some("cal.mcap".into()),
                accel_rate_hz: Some(1e4),
                encoder_rate_hz: None,
                position_std_m: Some(1.25e-5),
                coverage_2sigma: Some(0.951),
                mean_nis: Some(1.02),
                evaluations: 200,
                converged: true,
            }),
        };
        let text = config_file_to_json(&file);
        assert_eq!(config_file_from_json(&text).unwrap(), file);
        cfg.process_noise = ProcessNoise::Physical {
            accel_white_psd_m2ps3: 9e-4 / 3.0,
            bias_rw_psd_m2ps5: 1e-9,
        };
        assert_eq!(config_from_json(&config_to_json(&cfg)).unwrap(), cfg);
    }

    #[test]
    fn bad_text_names_line_and_field() {
        let good = config_to_json(&FusionConfig::paper());
        let e = config_from_json("{ \"r_encoder_m2\": ").unwrap_err();
        assert!(matches!(e, ConfigError::Json { line: 1, .. }), "{e}");
        let typo = good.replace("\"r_encoder_m2\"", "\"r_encoder\"");
        let e = config_from_json(&typo).unwrap_err();
        assert!(e.to_string().contains("r_encoder"), "{e}");
        let neg = good.replace("\"dropout_after_s\": 0.05", "\"dropout_after_s\": -1.0");
        let e = config_from_json(&neg).unwrap_err();
        assert!(
            matches!(e, ConfigError::Invalid { .. }) && e.to_string().contains("dropout"),
            "{e}"
        );
        let v6 = good.replace("\"version\": 5", "\"version\": 6");
        let e = config_from_json(&v6).unwrap_err();
        assert!(
            matches!(e, ConfigError::Invalid { .. }) && e.to_string().contains("version 6"),
            "{e}"
        );
        // A version-1 file (no model error, full scale, latency, play) still reads, with
        // defaults; so do a version-2 file (no play), a version-3 file (no shared term) and a
        // version-4 file (no negative play).
        let v4 = good.replace("\"version\": 5", "\"version\": 4");
        assert_eq!(config_from_json(&v4).unwrap(), FusionConfig::paper());
        let v3 = v4.replace("\"version\": 4", "\"version\": 3");
        let v3 = v3.replace("  \"shared_model_error_m\": 0.0,\n", "");
        assert!(!v3.contains("shared_model_error_m"), "{v3}");
        assert_eq!(config_from_json(&v3).unwrap(), FusionConfig::paper());
        let v2 = v3.replace("\"version\": 3", "\"version\": 2");
        let v2 = v2.replace("  \"backlash_m\": 0.0,\n", "");
        assert_eq!(config_from_json(&v2).unwrap(), FusionConfig::paper());
        let v1 = v2.replace("\"version\": 2", "\"version\": 1");
        let v1 = v1.replace("  \"model_error_m\": 0.0,\n", "");
        let v1 = v1.replace("  \"jerk_psd_m2ps5\": 0.0,\n", "");
        assert_eq!(config_from_json(&v1).unwrap(), FusionConfig::paper());
        // A shared part beyond the whole model error is refused, naming the key.
        let shared = good.replace(
            "\"shared_model_error_m\": 0.0",
            "\"shared_model_error_m\": 1e-6",
        );
        let e = config_from_json(&shared).unwrap_err();
        assert!(e.to_string().contains("shared_model_error_m"), "{e}");
        // A negative play (on the encoder's side) reads from version 5, and a version-4 file
        // holding one is refused, naming the key.
        let play = good.replace("\"backlash_m\": 0.0", "\"backlash_m\": -1e-6");
        let expected = FusionConfig {
            backlash_m: -1e-6,
            ..FusionConfig::paper()
        };
        assert_eq!(config_from_json(&play).unwrap(), expected);
        let e = config_from_json(&play.replace("\"version\": 5", "\"version\": 4")).unwrap_err();
        assert!(
            e.to_string().contains("backlash_m") && e.to_string().contains("version 5"),
            "{e}"
        );

        let unknown = good.replace("\"max_gap_s\"", "\"max_gapp_s\"");
        let e = config_from_json(&unknown).unwrap_err();
        assert!(e.to_string().contains("max_gapp_s"), "{e}");
    }

    #[test]
    fn rates_beyond_twenty_percent_of_the_calibration_run_are_named() {
        let rec = CalibrationRecord {
            method: "reference".into(),
            source: None,
            accel_rate_hz: Some(1e4),
            encoder_rate_hz: Some(1e3),
            position_std_m: None,
            coverage_2sigma: None,
            mean_nis: None,
            evaluations: 1,
            converged: true,
        };
        assert!(rec.rate_mismatches(Some(1.1e4), Some(1e3)).is_empty());
        let m = rec.rate_mismatches(Some(5e3), Some(1e3));
        assert_eq!(m, vec![("accelerometer", 5e3, 1e4)]);
        assert!(rec.rate_mismatches(None, None).is_empty());
    }
}
