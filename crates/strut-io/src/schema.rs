//! The run format's names, JSON schemas and message types (`docs/mcap-schema.md` is the contract).
//!
//! Public sample types ([`AccelSample`], [`EncoderSample`], …) carry no timestamp: the time of a
//! sample travels beside it (`t_ns`, the MCAP `log_time`). The wire structs that add the
//! `"timestamp": {"sec", "nsec"}` field are private to the crate.

use serde::{Deserialize, Serialize};

/// Version of the run format written into the `strut_kf.run` metadata record.
pub const FORMAT_VERSION: &str = "1";

/// Name of the file-wide metadata record.
pub const RUN_METADATA: &str = "strut_kf.run";
/// Prefix of the per-strut metadata records (`strut_kf.strut.<S>`), written by
/// [`crate::write_runs`] for the metadata of each run.
pub const STRUT_METADATA_PREFIX: &str = "strut_kf.strut.";
/// Reserved prefix of the keys the format itself writes into metadata records; user keys may not
/// start with it.
pub const RESERVED_KEY_PREFIX: &str = "strut_kf.";
/// Metadata key: the run format version ([`FORMAT_VERSION`]).
pub const KEY_FORMAT_VERSION: &str = "strut_kf.format_version";
/// Metadata key: the strut names of the file, comma-separated, in the order they were added.
pub const KEY_STRUTS: &str = "strut_kf.struts";
/// Metadata key: the library that wrote the file.
pub const KEY_WRITER: &str = "strut_kf.writer";

/// Channel-metadata key that marks the role of a channel.
pub const CHANNEL_ROLE_KEY: &str = "strut_kf.role";
/// Value of [`CHANNEL_ROLE_KEY`] on a `/S/accel` channel that only holds a decimated copy of
/// `/S/accel_block` for plotting. Readers never fuse such a channel.
pub const ROLE_DECIMATED: &str = "decimated";
/// Channel-metadata key on a decimated channel: the topic it was decimated from.
pub const CHANNEL_SOURCE_KEY: &str = "strut_kf.source";
/// Channel-metadata key on a decimated channel: the decimation factor (every n-th sample).
pub const CHANNEL_DECIMATION_KEY: &str = "strut_kf.decimation";

/// `message_encoding` of every channel of the format.
pub const MESSAGE_ENCODING: &str = "json";
/// Schema encoding of every schema of the format.
pub const SCHEMA_ENCODING: &str = "jsonschema";

/// The strut name used when a caller does not name one.
pub const DEFAULT_STRUT: &str = "strut";

/// The kinds of topics a strut has; `/S/<suffix>`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[non_exhaustive]
pub enum TopicKind {
    /// `/S/accel`, one accelerometer sample a message (or its decimated plotting copy).
    Accel,
    /// `/S/accel_block`, many accelerometer samples a message.
    AccelBlock,
    /// `/S/encoder`.
    Encoder,
    /// `/S/reference`, laser interferometer.
    Reference,
    /// `/S/truth`, simulated runs only.
    Truth,
    /// `/S/estimate`, fusion output (or its decimated plotting copy).
    Estimate,
    /// `/S/estimate_block`, many fusion estimates a message.
    EstimateBlock,
}

impl TopicKind {
    /// Every kind, in the order of the format's documentation.
    pub const ALL: [TopicKind; 7] = [
        TopicKind::Accel,
        TopicKind::AccelBlock,
        TopicKind::Encoder,
        TopicKind::Reference,
        TopicKind::Truth,
        TopicKind::Estimate,
        TopicKind::EstimateBlock,
    ];

    /// The topic suffix after `/S/`.
    pub fn suffix(self) -> &'static str {
        match self {
            TopicKind::Accel => "accel",
            TopicKind::AccelBlock => "accel_block",
            TopicKind::Encoder => "encoder",
            TopicKind::Reference => "reference",
            TopicKind::Truth => "truth",
            TopicKind::Estimate => "estimate",
            TopicKind::EstimateBlock => "estimate_block",
        }
    }

    /// The schema name of the topic.
    pub fn schema_name(self) -> &'static str {
        match self {
            TopicKind::Accel => "strut_kf.AccelSample",
            TopicKind::AccelBlock => "strut_kf.AccelBlock",
            TopicKind::Encoder => "strut_kf.EncoderSample",
            TopicKind::Reference => "strut_kf.ReferenceSample",
            TopicKind::Truth => "strut_kf.TruthSample",
            TopicKind::Estimate => "strut_kf.StrutEstimate",
            TopicKind::EstimateBlock => "strut_kf.StrutEstimateBlock",
        }
    }

    /// The JSON schema (`jsonschema` encoding) of the topic's messages.
    pub fn schema(self) -> &'static str {
        match self {
            TopicKind::Accel => ACCEL_SCHEMA,
            TopicKind::AccelBlock => ACCEL_BLOCK_SCHEMA,
            TopicKind::Encoder => ENCODER_SCHEMA,
            TopicKind::Reference => REFERENCE_SCHEMA,
            TopicKind::Truth => TRUTH_SCHEMA,
            TopicKind::Estimate => ESTIMATE_SCHEMA,
            TopicKind::EstimateBlock => ESTIMATE_BLOCK_SCHEMA,
        }
    }

    /// The topic of this kind for strut `strut`: `/<strut>/<suffix>`.
    pub fn topic(self, strut: &str) -> String {
        format!("/{strut}/{}", self.suffix())
    }

    fn from_suffix(s: &str) -> Option<TopicKind> {
        TopicKind::ALL.into_iter().find(|k| k.suffix() == s)
    }
}

/// Splits a topic `/S/<suffix>` into the strut name and the kind, if it is a strut topic.
pub fn parse_topic(topic: &str) -> Option<(&str, TopicKind)> {
    let rest = topic.strip_prefix('/')?;
    let (strut, suffix) = rest.split_once('/')?;
    if !is_valid_strut_name(strut) {
        return None;
    }
    TopicKind::from_suffix(suffix).map(|k| (strut, k))
}

/// True when `name` may name a strut: 1–64 characters of `A–Z a–z 0–9 _ - .`.
pub fn is_valid_strut_name(name: &str) -> bool {
    !name.is_empty()
        && name.len() <= 64
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'_' | b'-' | b'.'))
}

/// Flag names of [`EstimateSample::flags`]. Readers keep unknown names; writers may add names.
pub mod flags {
    /// The encoder fix of this step was rejected by the innovation gate (NIS above the gate).
    pub const GATED: &str = "gated";
    /// An encoder fix was due but missing or marked invalid; the filter coasted on inertial data.
    pub const DROPOUT: &str = "dropout";
    /// The accelerometer sample of this step was invalid; the prediction used no fresh input.
    pub const INVALID_INPUT: &str = "invalid_input";
    /// The estimate held a NaN or infinite number; the writer replaced it with 0.0.
    pub const NON_FINITE: &str = "non_finite";
    /// Every flag name the format defines, in documentation order.
    pub const ALL: [&str; 4] = [GATED, DROPOUT, INVALID_INPUT, NON_FINITE];
}

/// One accelerometer sample (`/S/accel`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AccelSample {
    /// Output along the sensing axis, m/s², at the nominal sensitivity.
    pub accel_mps2: f64,
    /// Cross-axis acceleration along y, m/s², when recorded.
    pub cross_y_mps2: Option<f64>,
    /// Cross-axis acceleration along z, m/s², when recorded.
    pub cross_z_mps2: Option<f64>,
    /// Sensor temperature, °C, when recorded.
    pub temperature_c: Option<f64>,
    /// False for a sample the recorder marked invalid (saturated, dropped, NaN).
    pub valid: bool,
}

/// One encoder fix (`/S/encoder`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EncoderSample {
    /// Strut extension from home, m.
    pub position_m: f64,
    /// Raw encoder count, when recorded.
    pub count: Option<i64>,
    /// False for a fix the recorder marked invalid (dropout, glitch).
    pub valid: bool,
}

/// One laser-interferometer reading (`/S/reference`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ReferenceSample {
    /// Strut extension from home, m.
    pub position_m: f64,
    /// False for a reading the recorder marked invalid (beam interrupted).
    pub valid: bool,
}

/// One ground-truth sample of a simulated run (`/S/truth`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TruthSample {
    /// True strut extension, m.
    pub position_m: f64,
    /// True strut-end velocity, m/s.
    pub velocity_mps: f64,
    /// True strut-end acceleration along the sensing axis, m/s².
    pub accel_mps2: f64,
}

/// Many accelerometer samples at a fixed period (`/S/accel_block`): sample `i` is at
/// `t0_ns + i·period_ns`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct AccelBlock {
    /// Time of the first sample on the run clock, ns (the message's `log_time`).
    pub t0_ns: u64,
    /// Sample period, ns (0 only for a one-sample block).
    pub period_ns: u64,
    /// Sensing-axis outputs, m/s².
    pub accel_mps2: Vec<f64>,
    /// Cross-axis y, m/s², when recorded (same length).
    pub cross_y_mps2: Option<Vec<f64>>,
    /// Cross-axis z, m/s², when recorded.
    pub cross_z_mps2: Option<Vec<f64>>,
    /// Temperatures, °C, when recorded.
    pub temperature_c: Option<Vec<f64>>,
    /// Valid flags (same length).
    pub valid: Vec<bool>,
}

impl AccelBlock {
    /// Number of samples in the block.
    pub fn len(&self) -> usize {
        self.accel_mps2.len()
    }
    /// True when the block holds no sample.
    pub fn is_empty(&self) -> bool {
        self.accel_mps2.is_empty()
    }
    /// Time of sample `i`, ns (saturating).
    pub fn t_ns(&self, i: usize) -> u64 {
        self.t0_ns
            .saturating_add(self.period_ns.saturating_mul(i as u64))
    }
    /// Sample `i` as a one-sample value, if it exists.
    pub fn sample(&self, i: usize) -> Option<AccelSample> {
        Some(AccelSample {
            accel_mps2: *self.accel_mps2.get(i)?,
            cross_y_mps2: self.cross_y_mps2.as_ref().and_then(|c| c.get(i).copied()),
            cross_z_mps2: self.cross_z_mps2.as_ref().and_then(|c| c.get(i).copied()),
            temperature_c: self.temperature_c.as_ref().and_then(|c| c.get(i).copied()),
            valid: *self.valid.get(i)?,
        })
    }
}

/// One fusion estimate (`/S/estimate`, schema `strut_kf.StrutEstimate`).
///
/// The fusion engineer converts the filter's output into this; its serde form is the message
/// body without the `timestamp` field.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct EstimateSample {
    /// Estimated strut extension from home, m.
    pub position_m: f64,
    /// Estimated strut-end velocity, m/s.
    pub velocity_mps: f64,
    /// Estimated accelerometer bias, m/s².
    pub accel_bias_mps2: f64,
    /// One-σ uncertainty of the position, m.
    pub sigma_position_m: f64,
    /// One-σ uncertainty of the velocity, m/s.
    pub sigma_velocity_mps: f64,
    /// Encoder innovation z = p_inertial − p_encoder (eq. 9), m, for a step with an encoder fix.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub innovation_m: Option<f64>,
    /// Normalised innovation squared of that fix (dimensionless).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nis: Option<f64>,
    /// Flag names ([`flags`]); empty when nothing happened.
    #[serde(default)]
    pub flags: Vec<String>,
}

// ---- wire structs --------------------------------------------------------------------------

/// `{"sec", "nsec"}` (JavaScript loses integers above 2⁵³, so ns are split).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub(crate) struct Timestamp {
    pub sec: u64,
    pub nsec: u32,
}

impl Timestamp {
    pub(crate) fn from_ns(t_ns: u64) -> Self {
        Timestamp {
            sec: t_ns / 1_000_000_000,
            nsec: (t_ns % 1_000_000_000) as u32,
        }
    }
    /// The time in ns, or `None` if `nsec` is out of range or the sum overflows.
    pub(crate) fn to_ns(self) -> Option<u64> {
        if self.nsec >= 1_000_000_000 {
            return None;
        }
        self.sec
            .checked_mul(1_000_000_000)?
            .checked_add(u64::from(self.nsec))
    }
}

#[derive(Debug, Serialize, Deserialize)]
pub(crate) struct AccelMsg {
    pub timestamp: Timestamp,
    pub accel_mps2: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cross_y_mps2: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cross_z_mps2: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub temperature_c: Option<f64>,
    pub valid: bool,
}

#[derive(Debug, Serialize, Deserialize)]
pub(crate) struct EncoderMsg {
    pub timestamp: Timestamp,
    pub position_m: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub count: Option<i64>,
    pub valid: bool,
}

#[derive(Debug, Serialize, Deserialize)]
pub(crate) struct ReferenceMsg {
    pub timestamp: Timestamp,
    pub position_m: f64,
    pub valid: bool,
}

#[derive(Debug, Serialize, Deserialize)]
pub(crate) struct TruthMsg {
    pub timestamp: Timestamp,
    pub position_m: f64,
    pub velocity_mps: f64,
    pub accel_mps2: f64,
}

#[derive(Debug, Serialize)]
pub(crate) struct AccelBlockOut<'a> {
    pub timestamp: Timestamp,
    pub period_ns: u64,
    pub accel_mps2: &'a [f64],
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cross_y_mps2: Option<&'a [f64]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cross_z_mps2: Option<&'a [f64]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub temperature_c: Option<&'a [f64]>,
    pub valid: &'a [bool],
}

#[derive(Debug, Deserialize)]
pub(crate) struct AccelBlockIn {
    pub timestamp: Timestamp,
    pub period_ns: u64,
    pub accel_mps2: Vec<f64>,
    #[serde(default)]
    pub cross_y_mps2: Option<Vec<f64>>,
    #[serde(default)]
    pub cross_z_mps2: Option<Vec<f64>>,
    #[serde(default)]
    pub temperature_c: Option<Vec<f64>>,
    pub valid: Vec<bool>,
}

#[derive(Debug, Serialize)]
pub(crate) struct EstimateOut<'a> {
    pub timestamp: Timestamp,
    pub position_m: f64,
    pub velocity_mps: f64,
    pub accel_bias_mps2: f64,
    pub sigma_position_m: f64,
    pub sigma_velocity_mps: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub innovation_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub nis: Option<f64>,
    pub flags: &'a [String],
}

/// `/S/estimate_block` as read (written by hand in `write.rs`).
#[derive(Debug, Deserialize)]
pub(crate) struct EstimateBlockIn {
    pub timestamp: Timestamp,
    pub period_ns: u64,
    pub position_m: Vec<f64>,
    pub velocity_mps: Vec<f64>,
    pub accel_bias_mps2: Vec<f64>,
    pub sigma_position_m: Vec<f64>,
    pub sigma_velocity_mps: Vec<f64>,
    pub innovation_m: Vec<Option<f64>>,
    pub nis: Vec<Option<f64>>,
    pub flags: Vec<Vec<String>>,
}

#[derive(Debug, Deserialize)]
pub(crate) struct EstimateIn {
    pub timestamp: Timestamp,
    pub position_m: f64,
    pub velocity_mps: f64,
    pub accel_bias_mps2: f64,
    pub sigma_position_m: f64,
    pub sigma_velocity_mps: f64,
    #[serde(default)]
    pub innovation_m: Option<f64>,
    #[serde(default)]
    pub nis: Option<f64>,
    #[serde(default)]
    pub flags: Vec<String>,
}

// ---- JSON schemas (kept verbatim in docs/mcap-schema.md; a test compares them) -------------

/// JSON schema of `strut_kf.AccelSample`.
pub const ACCEL_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "strut_kf.AccelSample",
  "description": "One accelerometer sample along the strut's sensing axis.",
  "type": "object",
  "properties": {
    "timestamp": {
      "type": "object",
      "description": "Sample time on the run clock (= log_time)",
      "properties": {
        "sec": { "type": "integer", "minimum": 0 },
        "nsec": { "type": "integer", "minimum": 0, "maximum": 999999999 }
      },
      "required": ["sec", "nsec"]
    },
    "accel_mps2": { "type": "number", "description": "Sensing-axis output at nominal sensitivity, m/s^2 (0.0 placeholder when invalid)" },
    "cross_y_mps2": { "type": "number", "description": "Cross-axis y, m/s^2 (optional)" },
    "cross_z_mps2": { "type": "number", "description": "Cross-axis z, m/s^2 (optional)" },
    "temperature_c": { "type": "number", "description": "Sensor temperature, degC (optional)" },
    "valid": { "type": "boolean", "description": "False for a sample marked invalid" }
  },
  "required": ["timestamp", "accel_mps2", "valid"]
}"#;

/// JSON schema of `strut_kf.AccelBlock`.
pub const ACCEL_BLOCK_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "strut_kf.AccelBlock",
  "description": "Accelerometer samples at a fixed period; sample i is at timestamp + i*period_ns.",
  "type": "object",
  "properties": {
    "timestamp": {
      "type": "object",
      "description": "Time of the first sample on the run clock (= log_time)",
      "properties": {
        "sec": { "type": "integer", "minimum": 0 },
        "nsec": { "type": "integer", "minimum": 0, "maximum": 999999999 }
      },
      "required": ["sec", "nsec"]
    },
    "period_ns": { "type": "integer", "minimum": 0, "description": "Sample period, ns" },
    "accel_mps2": { "type": "array", "items": { "type": "number" }, "description": "Sensing-axis outputs, m/s^2" },
    "cross_y_mps2": { "type": "array", "items": { "type": "number" }, "description": "Cross-axis y, m/s^2 (optional)" },
    "cross_z_mps2": { "type": "array", "items": { "type": "number" }, "description": "Cross-axis z, m/s^2 (optional)" },
    "temperature_c": { "type": "array", "items": { "type": "number" }, "description": "Temperatures, degC (optional)" },
    "valid": { "type": "array", "items": { "type": "boolean" }, "description": "Valid flag of each sample" }
  },
  "required": ["timestamp", "period_ns", "accel_mps2", "valid"]
}"#;

/// JSON schema of `strut_kf.EncoderSample`.
pub const ENCODER_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "strut_kf.EncoderSample",
  "description": "One strut-encoder fix.",
  "type": "object",
  "properties": {
    "timestamp": {
      "type": "object",
      "description": "Sample time on the run clock (= log_time)",
      "properties": {
        "sec": { "type": "integer", "minimum": 0 },
        "nsec": { "type": "integer", "minimum": 0, "maximum": 999999999 }
      },
      "required": ["sec", "nsec"]
    },
    "position_m": { "type": "number", "description": "Strut extension from home, m (0.0 placeholder when invalid)" },
    "count": { "type": "integer", "description": "Raw encoder count (optional)" },
    "valid": { "type": "boolean", "description": "False for a fix marked invalid" }
  },
  "required": ["timestamp", "position_m", "valid"]
}"#;

/// JSON schema of `strut_kf.ReferenceSample`.
pub const REFERENCE_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "strut_kf.ReferenceSample",
  "description": "One laser-interferometer reading of the strut extension.",
  "type": "object",
  "properties": {
    "timestamp": {
      "type": "object",
      "description": "Sample time on the run clock (= log_time)",
      "properties": {
        "sec": { "type": "integer", "minimum": 0 },
        "nsec": { "type": "integer", "minimum": 0, "maximum": 999999999 }
      },
      "required": ["sec", "nsec"]
    },
    "position_m": { "type": "number", "description": "Strut extension from home, m (0.0 placeholder when invalid)" },
    "valid": { "type": "boolean", "description": "False for a reading marked invalid" }
  },
  "required": ["timestamp", "position_m", "valid"]
}"#;

/// JSON schema of `strut_kf.TruthSample`.
pub const TRUTH_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "strut_kf.TruthSample",
  "description": "Ground truth of a simulated run (never in a recording).",
  "type": "object",
  "properties": {
    "timestamp": {
      "type": "object",
      "description": "Sample time on the run clock (= log_time)",
      "properties": {
        "sec": { "type": "integer", "minimum": 0 },
        "nsec": { "type": "integer", "minimum": 0, "maximum": 999999999 }
      },
      "required": ["sec", "nsec"]
    },
    "position_m": { "type": "number", "description": "True strut extension, m" },
    "velocity_mps": { "type": "number", "description": "True strut-end velocity, m/s" },
    "accel_mps2": { "type": "number", "description": "True strut-end acceleration along the sensing axis, m/s^2" }
  },
  "required": ["timestamp", "position_m", "velocity_mps", "accel_mps2"]
}"#;

/// JSON schema of `strut_kf.StrutEstimate`.
pub const ESTIMATE_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "strut_kf.StrutEstimate",
  "description": "One estimate of the inertial/encoder fusion filter.",
  "type": "object",
  "properties": {
    "timestamp": {
      "type": "object",
      "description": "Estimate time on the run clock (= log_time)",
      "properties": {
        "sec": { "type": "integer", "minimum": 0 },
        "nsec": { "type": "integer", "minimum": 0, "maximum": 999999999 }
      },
      "required": ["sec", "nsec"]
    },
    "position_m": { "type": "number", "description": "Estimated strut extension, m" },
    "velocity_mps": { "type": "number", "description": "Estimated velocity, m/s" },
    "accel_bias_mps2": { "type": "number", "description": "Estimated accelerometer bias, m/s^2" },
    "sigma_position_m": { "type": "number", "minimum": 0, "description": "1-sigma of position, m" },
    "sigma_velocity_mps": { "type": "number", "minimum": 0, "description": "1-sigma of velocity, m/s" },
    "innovation_m": { "type": "number", "description": "Encoder innovation p_inertial - p_encoder, m (steps with an encoder fix)" },
    "nis": { "type": "number", "minimum": 0, "description": "Normalised innovation squared (steps with an encoder fix)" },
    "flags": {
      "type": "array",
      "items": { "type": "string" },
      "description": "Event names: gated, dropout, invalid_input, non_finite (readers keep unknown names)"
    }
  },
  "required": ["timestamp", "position_m", "velocity_mps", "accel_bias_mps2", "sigma_position_m", "sigma_velocity_mps", "flags"]
}"#;

/// JSON schema of `strut_kf.StrutEstimateBlock`.
pub const ESTIMATE_BLOCK_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "strut_kf.StrutEstimateBlock",
  "description": "Estimates of the inertial/encoder fusion filter at a fixed period; estimate i is at timestamp + i*period_ns. Parallel arrays of one length.",
  "type": "object",
  "properties": {
    "timestamp": {
      "type": "object",
      "description": "Time of the first estimate on the run clock (= log_time)",
      "properties": {
        "sec": { "type": "integer", "minimum": 0 },
        "nsec": { "type": "integer", "minimum": 0, "maximum": 999999999 }
      },
      "required": ["sec", "nsec"]
    },
    "period_ns": { "type": "integer", "minimum": 0, "description": "Estimate period, ns (0 only in a one-estimate block)" },
    "position_m": { "type": "array", "items": { "type": "number" }, "description": "Estimated strut extension, m" },
    "velocity_mps": { "type": "array", "items": { "type": "number" }, "description": "Estimated velocity, m/s" },
    "accel_bias_mps2": { "type": "array", "items": { "type": "number" }, "description": "Estimated accelerometer bias, m/s^2" },
    "sigma_position_m": { "type": "array", "items": { "type": "number", "minimum": 0 }, "description": "1-sigma of position, m" },
    "sigma_velocity_mps": { "type": "array", "items": { "type": "number", "minimum": 0 }, "description": "1-sigma of velocity, m/s" },
    "innovation_m": { "type": "array", "items": { "type": ["number", "null"] }, "description": "Encoder innovation p_inertial - p_encoder, m; null for an estimate without an encoder fix" },
    "nis": { "type": "array", "items": { "type": ["number", "null"], "minimum": 0 }, "description": "Normalised innovation squared; null for an estimate without an encoder fix" },
    "flags": {
      "type": "array",
      "items": { "type": "array", "items": { "type": "string" } },
      "description": "Event names of each estimate, as strut_kf.StrutEstimate's flags (readers keep unknown names)"
    }
  },
  "required": ["timestamp", "period_ns", "position_m", "velocity_mps", "accel_bias_mps2", "sigma_position_m", "sigma_velocity_mps", "innovation_m", "nis", "flags"]
}"#;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schemas_are_json_with_the_right_title() {
        for kind in TopicKind::ALL {
            let v: serde_json::Value = serde_json::from_str(kind.schema()).expect("schema is JSON");
            assert_eq!(v["title"], kind.schema_name(), "{kind:?}");
            assert!(
                v["required"]
                    .as_array()
                    .is_some_and(|r| r.contains(&"timestamp".into()))
            );
        }
    }

    #[test]
    fn topics_parse_back() {
        for kind in TopicKind::ALL {
            assert_eq!(parse_topic(&kind.topic("leg3")), Some(("leg3", kind)));
        }
        assert_eq!(parse_topic("/a/b/accel"), None);
        assert_eq!(parse_topic("/camera"), None);
        assert_eq!(parse_topic("//accel"), None);
        assert_eq!(parse_topic("/leg1/imu"), None);
    }

    #[test]
    fn timestamp_splits_and_joins() {
        for t in [0, 1, 999_999_999, 1_000_000_000, u64::MAX] {
            assert_eq!(Timestamp::from_ns(t).to_ns(), Some(t));
        }
        assert_eq!(
            Timestamp {
                sec: 0,
                nsec: 1_000_000_000
            }
            .to_ns(),
            None
        );
        assert_eq!(
            Timestamp {
                sec: u64::MAX,
                nsec: 0
            }
            .to_ns(),
            None
        );
    }
}
