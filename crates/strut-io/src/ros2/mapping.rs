//! Which topics of a ROS 2 bag make a strut run: the mapping file (JSON, `docs/ros2.md`) and the
//! command-line overrides of its fields.

use std::fmt;
use std::path::Path;
use std::str::FromStr;

use serde::Deserialize;

use crate::error::IoError;

/// `format` of a mapping file.
pub const MAPPING_FORMAT: &str = "strut_kf.ros2_mapping";
/// The mapping-file version this reader writes about and reads.
pub const MAPPING_VERSION: u32 = 1;

/// Which time a sample gets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stamping {
    /// The message's `header.stamp` (the sensor's time; default). Messages without a header
    /// (`std_msgs/Float64`, `Float64MultiArray`) are stamped by `log_time` whatever this says.
    #[default]
    Header,
    /// The MCAP `log_time` (when the recorder received the message).
    LogTime,
}

impl FromStr for Stamping {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "header" => Ok(Stamping::Header),
            "log_time" | "log-time" => Ok(Stamping::LogTime),
            _ => Err(format!("stamp {s:?}: expected header or log_time")),
        }
    }
}

impl fmt::Display for Stamping {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Stamping::Header => "header",
            Stamping::LogTime => "log_time",
        })
    }
}

/// The strut's sensing axis in the IMU frame: a unit vector (`x`, `y`, `z`, or three numbers).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AccelAxis(pub [f64; 3]);

/// How far from 1 the length of a given axis vector may be (it is then normalised).
const AXIS_NORM_TOLERANCE: f64 = 1e-3;

impl AccelAxis {
    /// A unit vector, or an error saying why `v` is not one.
    pub fn new(v: [f64; 3]) -> Result<AccelAxis, String> {
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if !n.is_finite() || (n - 1.0).abs() > AXIS_NORM_TOLERANCE {
            return Err(format!(
                "the accelerometer axis [{}, {}, {}] is not a unit vector (length {n})",
                v[0], v[1], v[2]
            ));
        }
        Ok(AccelAxis([v[0] / n, v[1] / n, v[2] / n]))
    }

    /// The component of `(x, y, z)` along the axis.
    pub fn project(&self, x: f64, y: f64, z: f64) -> f64 {
        let [a, b, c] = self.0;
        // A named axis is exact (no 0·NaN from the other components).
        match (a, b, c) {
            (1.0, 0.0, 0.0) => x,
            (0.0, 1.0, 0.0) => y,
            (0.0, 0.0, 1.0) => z,
            (-1.0, 0.0, 0.0) => -x,
            (0.0, -1.0, 0.0) => -y,
            (0.0, 0.0, -1.0) => -z,
            _ => a * x + b * y + c * z,
        }
    }
}

impl FromStr for AccelAxis {
    type Err = String;
    /// `x`, `y`, `z` (optionally with a sign, `-x`), or `a,b,c`.
    fn from_str(s: &str) -> Result<Self, String> {
        let s = s.trim();
        let named = match s {
            "x" | "+x" => Some([1.0, 0.0, 0.0]),
            "y" | "+y" => Some([0.0, 1.0, 0.0]),
            "z" | "+z" => Some([0.0, 0.0, 1.0]),
            "-x" => Some([-1.0, 0.0, 0.0]),
            "-y" => Some([0.0, -1.0, 0.0]),
            "-z" => Some([0.0, 0.0, -1.0]),
            _ => None,
        };
        if let Some(v) = named {
            return Ok(AccelAxis(v));
        }
        let parts: Vec<&str> = s
            .trim_start_matches('[')
            .trim_end_matches(']')
            .split(',')
            .collect();
        let nums: Result<Vec<f64>, _> = parts.iter().map(|p| p.trim().parse::<f64>()).collect();
        match nums.as_deref() {
            Ok([a, b, c]) => AccelAxis::new([*a, *b, *c]),
            _ => Err(format!(
                "accelerometer axis {s:?}: expected x, y, z, -x, -y, -z or three numbers a,b,c"
            )),
        }
    }
}

impl fmt::Display for AccelAxis {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let [a, b, c] = self.0;
        match (a, b, c) {
            (1.0, 0.0, 0.0) => f.write_str("x"),
            (0.0, 1.0, 0.0) => f.write_str("y"),
            (0.0, 0.0, 1.0) => f.write_str("z"),
            (-1.0, 0.0, 0.0) => f.write_str("-x"),
            (0.0, -1.0, 0.0) => f.write_str("-y"),
            (0.0, 0.0, -1.0) => f.write_str("-z"),
            _ => write!(f, "{a},{b},{c}"),
        }
    }
}

impl<'de> Deserialize<'de> for AccelAxis {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Raw {
            Name(String),
            Vector([f64; 3]),
        }
        match Raw::deserialize(d)? {
            Raw::Name(s) => s.parse(),
            Raw::Vector(v) => AccelAxis::new(v),
        }
        .map_err(serde::de::Error::custom)
    }
}

/// The accelerometer: an `Imu` topic and the axis along the strut.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AccelMapping {
    /// The `sensor_msgs/msg/Imu` topic.
    pub topic: String,
    /// The strut's axis in the IMU frame; `linear_acceleration` (m/s²) is projected on it.
    pub axis: AccelAxis,
}

/// A position stream (the encoder or the reference): a `JointState` topic and a joint, or a
/// `Float64` / `Float64MultiArray` topic (an element index).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PositionMapping {
    /// The topic.
    pub topic: String,
    /// The joint's name (`JointState` topics; required there, refused elsewhere).
    #[serde(default)]
    pub joint: Option<String>,
    /// The element of `data` (`Float64MultiArray` topics; default 0, after `layout.data_offset`).
    #[serde(default)]
    pub index: Option<usize>,
    /// Metres per unit of the recorded value (default 1: the joint reports metres).
    #[serde(default = "one", rename = "scale_m_per_unit")]
    pub scale_m_per_unit: f64,
}

fn one() -> f64 {
    1.0
}

fn default_strut() -> String {
    crate::schema::DEFAULT_STRUT.to_owned()
}

/// The mapping of a bag's topics onto one strut's run (the mapping file, `docs/ros2.md`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ros2Mapping {
    /// Optional: [`MAPPING_FORMAT`].
    #[serde(default)]
    pub format: Option<String>,
    /// Optional: [`MAPPING_VERSION`].
    #[serde(default)]
    pub version: Option<u32>,
    /// The strut's name in the run (default `strut`).
    #[serde(default = "default_strut")]
    pub strut: String,
    /// Which time samples get (default `header`).
    #[serde(default)]
    pub stamp: Stamping,
    /// The accelerometer.
    pub accel: AccelMapping,
    /// The encoder.
    pub encoder: PositionMapping,
    /// The laser reference, when the rig recorded one.
    #[serde(default)]
    pub reference: Option<PositionMapping>,
}

/// Command-line values that override (or, without a file, make up) a mapping.
#[derive(Debug, Clone, Default, PartialEq)]
#[non_exhaustive]
pub struct MappingOverrides {
    /// `--strut`.
    pub strut: Option<String>,
    /// `--stamp`.
    pub stamp: Option<Stamping>,
    /// `--accel-topic`.
    pub accel_topic: Option<String>,
    /// `--accel-axis`.
    pub accel_axis: Option<AccelAxis>,
    /// `--encoder-topic`.
    pub encoder_topic: Option<String>,
    /// `--joint`.
    pub joint: Option<String>,
    /// `--encoder-index`.
    pub encoder_index: Option<usize>,
    /// `--encoder-scale`, m per unit.
    pub encoder_scale_m_per_unit: Option<f64>,
    /// `--reference-topic`.
    pub reference_topic: Option<String>,
    /// `--reference-joint`.
    pub reference_joint: Option<String>,
    /// `--reference-index`.
    pub reference_index: Option<usize>,
    /// `--reference-scale`, m per unit.
    pub reference_scale_m_per_unit: Option<f64>,
}

impl MappingOverrides {
    /// Whether any ROS 2 field is set (`strut` alone is not a mapping).
    pub fn any(&self) -> bool {
        self.stamp.is_some()
            || self.accel_topic.is_some()
            || self.accel_axis.is_some()
            || self.encoder_topic.is_some()
            || self.joint.is_some()
            || self.encoder_index.is_some()
            || self.encoder_scale_m_per_unit.is_some()
            || self.reference_topic.is_some()
            || self.reference_joint.is_some()
            || self.reference_index.is_some()
            || self.reference_scale_m_per_unit.is_some()
    }
}

fn position(
    base: Option<PositionMapping>,
    topic: Option<&String>,
    joint: Option<&String>,
    index: Option<usize>,
    scale: Option<f64>,
) -> Option<PositionMapping> {
    let mut p = match (base, topic) {
        (_, Some(t)) => PositionMapping {
            topic: t.clone(),
            joint: None,
            index: None,
            scale_m_per_unit: 1.0,
        },
        (Some(b), None) => b,
        (None, None) => return None,
    };
    if let Some(j) = joint {
        p.joint = Some(j.clone());
    }
    if let Some(i) = index {
        p.index = Some(i);
    }
    if let Some(s) = scale {
        p.scale_m_per_unit = s;
    }
    Some(p)
}

impl Ros2Mapping {
    /// Reads a mapping file (JSON); errors name the file, line and column.
    pub fn from_file(path: &Path) -> Result<Ros2Mapping, IoError> {
        let text = std::fs::read_to_string(path).map_err(|source| IoError::Open {
            path: path.to_path_buf(),
            source,
        })?;
        let m: Ros2Mapping = serde_json::from_str(&text).map_err(|e| IoError::Ros2 {
            path: path.to_path_buf(),
            detail: format!("ROS 2 mapping file: {e}"),
        })?;
        m.validate().map_err(|detail| IoError::Ros2 {
            path: path.to_path_buf(),
            detail: format!("ROS 2 mapping file: {detail}"),
        })?;
        Ok(m)
    }

    /// The mapping of an optional file with the command line's overrides applied; `Ok(None)`
    /// when neither gives one. An incomplete mapping names the missing option.
    pub fn resolve(
        file: Option<&Path>,
        o: &MappingOverrides,
    ) -> Result<Option<Ros2Mapping>, String> {
        let base = match file {
            Some(p) => Some(Ros2Mapping::from_file(p).map_err(|e| e.to_string())?),
            None => None,
        };
        if base.is_none() && !o.any() {
            return Ok(None);
        }
        let (strut, stamp, accel, encoder, reference) = match base {
            Some(b) => (
                b.strut,
                b.stamp,
                Some(b.accel),
                Some(b.encoder),
                b.reference,
            ),
            None => (default_strut(), Stamping::default(), None, None, None),
        };
        let accel = match (accel, &o.accel_topic, o.accel_axis) {
            (_, Some(t), Some(axis)) => AccelMapping {
                topic: t.clone(),
                axis,
            },
            (Some(mut a), t, axis) => {
                if let Some(t) = t {
                    a.topic.clone_from(t);
                }
                if let Some(axis) = axis {
                    a.axis = axis;
                }
                a
            }
            (None, None, _) => {
                return Err(
                    "a ROS 2 mapping needs --accel-topic (the sensor_msgs/msg/Imu topic)".into(),
                );
            }
            (None, Some(_), None) => {
                return Err("a ROS 2 mapping needs --accel-axis (x, y, z or a unit vector a,b,c in the IMU frame)".into());
            }
        };
        let encoder = position(
            encoder,
            o.encoder_topic.as_ref(),
            o.joint.as_ref(),
            o.encoder_index,
            o.encoder_scale_m_per_unit,
        )
        .ok_or("a ROS 2 mapping needs --encoder-topic (a JointState, Float64 or Float64MultiArray topic)")?;
        let reference = position(
            reference,
            o.reference_topic.as_ref(),
            o.reference_joint.as_ref(),
            o.reference_index,
            o.reference_scale_m_per_unit,
        );
        if reference.is_none()
            && (o.reference_joint.is_some()
                || o.reference_index.is_some()
                || o.reference_scale_m_per_unit.is_some())
        {
            return Err(
                "--reference-joint/--reference-index/--reference-scale need --reference-topic"
                    .into(),
            );
        }
        let m = Ros2Mapping {
            format: None,
            version: None,
            strut: o.strut.clone().unwrap_or(strut),
            stamp: o.stamp.unwrap_or(stamp),
            accel,
            encoder,
            reference,
        };
        m.validate()?;
        Ok(Some(m))
    }

    /// Checks the values a file or the command line may get wrong.
    pub fn validate(&self) -> Result<(), String> {
        if let Some(f) = &self.format
            && f != MAPPING_FORMAT
        {
            return Err(format!("format is {f:?}, expected {MAPPING_FORMAT:?}"));
        }
        if let Some(v) = self.version
            && v != MAPPING_VERSION
        {
            return Err(format!(
                "version {v} is not read by this strut (it reads {MAPPING_VERSION})"
            ));
        }
        if self.strut.is_empty() || self.strut.contains('/') {
            return Err(format!("strut name {:?} is empty or has a '/'", self.strut));
        }
        for (what, p) in [
            ("encoder", Some(&self.encoder)),
            ("reference", self.reference.as_ref()),
        ] {
            let Some(p) = p else { continue };
            let s = p.scale_m_per_unit;
            if !(s.is_finite() && s != 0.0) {
                return Err(format!(
                    "the {what} scale must be a finite, nonzero number of m per unit, got {s}"
                ));
            }
        }
        Ok(())
    }
}
