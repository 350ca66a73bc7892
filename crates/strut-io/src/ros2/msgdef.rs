//! The `ros2msg` schema of a channel — the message's `.msg` text followed by the definitions it
//! depends on, each after a line of `=` and a `MSG: pkg/Type` line — read into field lists and
//! compared with what the decoder expects ([`super::msgs::MsgType::fields`]).
//!
//! Types are compared normalised: the package is dropped (`std_msgs/msg/Header`, `std_msgs/Header`
//! and `Header` are one type), ROS 1's `time`/`duration` are `Time`/`Duration` (the `rosbags`
//! writer spells the header's stamp so), and bounds (`string<=8`, `float64[<=3]`) are kept as
//! written. Comments, constants (`uint8 FOO=1`) and default values (`float64 w 1`) are ignored.

use super::msgs::{Fields, MsgType, NESTED};

/// One field: `(normalised type, name)`.
type Field = (String, String);

/// The normalised form of a field type (see the module docs).
pub fn normalise_type(t: &str) -> String {
    let (base, array) = match t.find('[') {
        Some(i) => t.split_at(i),
        None => (t, ""),
    };
    let base = base.rsplit('/').next().unwrap_or(base);
    let base = match base {
        "time" => "Time",
        "duration" => "Duration",
        b => b,
    };
    format!("{base}{array}")
}

/// The fields of one `.msg` section.
fn parse_fields(text: &str) -> Vec<Field> {
    let mut out = Vec::new();
    for line in text.lines() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let mut tok = line.split_whitespace();
        let (Some(ty), Some(name)) = (tok.next(), tok.next()) else {
            continue;
        };
        // A constant: `TYPE NAME=VALUE` or `TYPE NAME = VALUE`.
        if name.contains('=') || tok.next().is_some_and(|t| t.starts_with('=')) {
            continue;
        }
        out.push((normalise_type(ty), name.to_owned()));
    }
    out
}

/// A schema split into its top-level fields and its dependencies' `(type, fields)`.
pub struct MsgDef {
    /// The top-level message's fields.
    pub fields: Vec<Field>,
    /// Each `MSG: pkg/Type` section: normalised type name and fields.
    pub nested: Vec<(String, Vec<Field>)>,
}

/// Splits a `ros2msg` schema text into its sections.
pub fn parse(text: &str) -> MsgDef {
    let mut sections: Vec<(Option<String>, String)> = vec![(None, String::new())];
    for line in text.lines() {
        let t = line.trim();
        if t.len() >= 3 && t.chars().all(|c| c == '=') {
            sections.push((None, String::new()));
            continue;
        }
        let dependency = sections.len() > 1;
        let Some(last) = sections.last_mut() else {
            continue;
        };
        if let Some(name) = t.strip_prefix("MSG:")
            && dependency
            && last.0.is_none()
            && last.1.trim().is_empty()
        {
            last.0 = Some(normalise_type(name.trim()));
            continue;
        }
        last.1.push_str(line);
        last.1.push('\n');
    }
    let mut it = sections.into_iter();
    let fields = it.next().map(|(_, t)| parse_fields(&t)).unwrap_or_default();
    let nested = it
        .filter_map(|(name, t)| name.map(|n| (n, parse_fields(&t))))
        .collect();
    MsgDef { fields, nested }
}

/// `type name, type name, …` of a field list.
fn show<T: AsRef<str>, N: AsRef<str>>(fields: &[(T, N)]) -> String {
    fields
        .iter()
        .map(|(t, n)| format!("{} {}", t.as_ref(), n.as_ref()))
        .collect::<Vec<_>>()
        .join(", ")
}

fn same(got: &[Field], want: Fields) -> bool {
    got.len() == want.len()
        && got
            .iter()
            .zip(want)
            .all(|((gt, gn), (wt, wn))| gt == wt && gn == wn)
}

/// Checks a channel's schema text against the type the decoder expects: the top-level field
/// list, and every dependency the decoder relies on that the text defines. `Err` says what
/// differs, naming both lists.
pub fn check(ty: MsgType, schema_text: &str) -> Result<(), String> {
    let def = parse(schema_text);
    if def.fields.is_empty() {
        return Err(format!(
            "the schema record has no message definition; the decoder expects {} with fields ({})",
            ty.name(),
            show(ty.fields())
        ));
    }
    if !same(&def.fields, ty.fields()) {
        return Err(format!(
            "the schema's fields ({}) are not those the decoder expects of {} ({})",
            show(&def.fields),
            ty.name(),
            show(ty.fields())
        ));
    }
    for (name, fields) in &def.nested {
        if let Some((_, want)) = NESTED.iter().find(|(n, _)| n == name)
            && !same(fields, want)
        {
            return Err(format!(
                "the schema's {name} has fields ({}), the decoder expects ({})",
                show(fields),
                show(want)
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// As `ros2 bag record` writes it (rclcpp's definitions, with comments and defaults).
    const IMU_ROS: &str = "# This is a message to hold data from an IMU
std_msgs/Header header # stamp

geometry_msgs/Quaternion orientation
float64[9] orientation_covariance # Row major about x, y, z axes
geometry_msgs/Vector3 angular_velocity
float64[9] angular_velocity_covariance
geometry_msgs/Vector3 linear_acceleration
float64[9] linear_acceleration_covariance
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
================================================================================
MSG: geometry_msgs/Quaternion
float64 x 0
float64 y 0
float64 z 0
float64 w 1
================================================================================
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z
";

    #[test]
    fn the_recorded_imu_definition_passes() {
        assert_eq!(check(MsgType::Imu, IMU_ROS), Ok(()));
    }

    #[test]
    fn a_joint_state_definition_is_not_an_imu() {
        let js = "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n";
        assert_eq!(check(MsgType::JointState, js), Ok(()));
        let e = check(MsgType::Imu, js).unwrap_err();
        assert!(
            e.contains("string[] name") && e.contains("Vector3 linear_acceleration"),
            "{e}"
        );
    }

    #[test]
    fn a_changed_dependency_is_refused() {
        let bad = IMU_ROS.replace("uint32 nanosec", "uint32 nsec");
        let e = check(MsgType::Imu, &bad).unwrap_err();
        assert!(e.contains("Time") && e.contains("nsec"), "{e}");
    }

    #[test]
    fn constants_comments_and_empty_text() {
        let f = parse("uint8 KIND=3\nint32 FOO = 2\nfloat64 data # value\n");
        assert_eq!(f.fields, vec![("float64".to_owned(), "data".to_owned())]);
        assert!(check(MsgType::Float64, "").is_err());
    }

    #[test]
    fn types_normalise() {
        assert_eq!(normalise_type("builtin_interfaces/msg/Time"), "Time");
        assert_eq!(normalise_type("time"), "Time");
        assert_eq!(
            normalise_type("std_msgs/MultiArrayDimension[]"),
            "MultiArrayDimension[]"
        );
        assert_eq!(normalise_type("float64[9]"), "float64[9]");
    }
}
