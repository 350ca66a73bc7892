//! The ROS 2 message types the reader decodes, as plain serde structs for the `cdr` crate, with
//! the field list each expects of its schema record (checked by `msgdef`).
//!
//! Decoding is bounded: [`decode`] gives `cdr` a size limit of the message's length, and every
//! `string` is read as a CDR sequence of octets ([`CdrString`]; the same bytes on the wire), so a
//! corrupt length field cannot make the decoder reserve more than serde's cautious
//! pre-allocation (at most 1 MiB) before the bytes run out. (`cdr` 0.2.4 reads a `string` by
//! resizing a buffer to its length field before it checks the limit: up to 4 GiB from four
//! bytes.)

use std::fmt;

use serde::Deserialize;
use serde::de::{self, Deserializer, SeqAccess, Visitor};

/// A CDR `string`, read as the sequence of octets it is on the wire (length including the
/// terminating NUL, then the bytes), with bounded pre-allocation; UTF-8.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct CdrString(pub String);

/// Bytes reserved up front for a string, at most; more grow as they are read.
const STRING_PREALLOC: usize = 256;

impl<'de> Deserialize<'de> for CdrString {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Octets;
        impl<'de> Visitor<'de> for Octets {
            type Value = CdrString;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a CDR string")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<CdrString, A::Error> {
                let hint = seq.size_hint().unwrap_or(0).min(STRING_PREALLOC);
                let mut bytes = Vec::with_capacity(hint);
                while let Some(b) = seq.next_element::<u8>()? {
                    bytes.push(b);
                }
                // The length counts a terminating NUL (absent in an empty, length-0 string).
                if bytes.last() == Some(&0) {
                    bytes.pop();
                }
                String::from_utf8(bytes)
                    .map(CdrString)
                    .map_err(|e| de::Error::custom(format!("string is not UTF-8: {e}")))
            }
        }
        d.deserialize_seq(Octets)
    }
}

/// `builtin_interfaces/msg/Time`.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
pub struct Time {
    /// Seconds since the epoch.
    pub sec: i32,
    /// Nanoseconds within the second.
    pub nanosec: u32,
}

impl Time {
    /// The time in ns since the epoch; `None` before it or with `nanosec` ≥ 10⁹.
    pub fn to_ns(self) -> Option<u64> {
        let sec = u64::try_from(self.sec).ok()?;
        (self.nanosec < 1_000_000_000).then(|| sec * 1_000_000_000 + u64::from(self.nanosec))
    }
}

/// `std_msgs/msg/Header`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
pub struct Header {
    /// Stamp.
    pub stamp: Time,
    /// Frame of the data.
    pub frame_id: CdrString,
}

/// `geometry_msgs/msg/Vector3`.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/msg/Quaternion`.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

/// `sensor_msgs/msg/Imu`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
pub struct Imu {
    /// Header (stamp, frame).
    pub header: Header,
    /// Orientation (unused here).
    pub orientation: Quaternion,
    /// Its covariance.
    pub orientation_covariance: [f64; 9],
    /// Angular velocity, rad/s (unused here).
    pub angular_velocity: Vector3,
    /// Its covariance.
    pub angular_velocity_covariance: [f64; 9],
    /// Linear acceleration in the IMU frame, m/s².
    pub linear_acceleration: Vector3,
    /// Its covariance.
    pub linear_acceleration_covariance: [f64; 9],
}

/// `sensor_msgs/msg/JointState`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
pub struct JointState {
    /// Header (stamp).
    pub header: Header,
    /// Joint names.
    pub name: Vec<CdrString>,
    /// Positions, in the joints' units (m for a prismatic joint).
    pub position: Vec<f64>,
    /// Velocities.
    pub velocity: Vec<f64>,
    /// Efforts.
    pub effort: Vec<f64>,
}

/// `std_msgs/msg/Float64`.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq)]
pub struct Float64 {
    /// The value.
    pub data: f64,
}

/// `std_msgs/msg/MultiArrayDimension`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
pub struct MultiArrayDimension {
    /// Label.
    pub label: CdrString,
    /// Size.
    pub size: u32,
    /// Stride.
    pub stride: u32,
}

/// `std_msgs/msg/MultiArrayLayout`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
pub struct MultiArrayLayout {
    /// Dimensions.
    pub dim: Vec<MultiArrayDimension>,
    /// Offset of the first element in `data`.
    pub data_offset: u32,
}

/// `std_msgs/msg/Float64MultiArray`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
pub struct Float64MultiArray {
    /// Layout.
    pub layout: MultiArrayLayout,
    /// Values.
    pub data: Vec<f64>,
}

/// `sensor_msgs/msg/Imu` as the reader uses it: the header's stamp and the linear
/// acceleration, decoded by [`decode_imu`] without an allocation or a copy of the fields it
/// does not keep. It reads the same bytes [`Imu`] does, with the same checks: the frame is
/// UTF-8, the orientation, the angular velocity and their covariances are there (read past),
/// and so is the trailing `linear_acceleration_covariance` (its length checked).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuAccel {
    /// The header's stamp.
    pub stamp: Time,
    /// Linear acceleration in the IMU frame, m/s².
    pub linear_acceleration: Vector3,
}

/// `N` float64 read past (a fixed array or a message of them).
struct Skip<const N: usize>;

impl<'de, const N: usize> Deserialize<'de> for Skip<N> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V<const N: usize>;
        impl<'de, const N: usize> Visitor<'de> for V<N> {
            type Value = Skip<N>;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, "{N} float64")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Skip<N>, A::Error> {
                for i in 0..N {
                    if seq.next_element::<f64>()?.is_none() {
                        return Err(de::Error::invalid_length(i, &self));
                    }
                }
                Ok(Skip)
            }
        }
        d.deserialize_tuple(N, V::<N>)
    }
}

/// A CDR `string` checked to be UTF-8 as [`CdrString`] reads it, without keeping it: its
/// octets are validated a window at a time.
struct SkipString;

impl<'de> Deserialize<'de> for SkipString {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = SkipString;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a CDR string")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<SkipString, A::Error> {
                let mut win = [0u8; 64];
                let mut n = 0;
                let mut at = 0usize;
                loop {
                    let b = seq.next_element::<u8>()?;
                    if let Some(b) = b {
                        win[n] = b;
                        n += 1;
                        if n < win.len() {
                            continue;
                        }
                    }
                    // A terminating NUL is valid UTF-8: the check is the same with it.
                    let keep = match std::str::from_utf8(&win[..n]) {
                        Ok(_) => 0,
                        // A character cut by the window's end: carried over (3 bytes at most).
                        Err(e) if e.error_len().is_none() && b.is_some() => n - e.valid_up_to(),
                        Err(e) => {
                            return Err(de::Error::custom(format!(
                                "string is not UTF-8: invalid utf-8 sequence from index {}",
                                at + e.valid_up_to()
                            )));
                        }
                    };
                    if b.is_none() {
                        return Ok(SkipString);
                    }
                    win.copy_within(n - keep..n, 0);
                    at += n - keep;
                    n = keep;
                }
            }
        }
        d.deserialize_seq(V)
    }
}

impl<'de> Deserialize<'de> for ImuAccel {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = ImuAccel;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a sensor_msgs/msg/Imu")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<ImuAccel, A::Error> {
                let short = |i| de::Error::invalid_length(i, &"a sensor_msgs/msg/Imu");
                // header: stamp, frame_id
                let stamp: Time = seq.next_element()?.ok_or_else(|| short(0))?;
                seq.next_element::<SkipString>()?.ok_or_else(|| short(1))?;
                // orientation, its covariance, angular velocity, its covariance
                seq.next_element::<Skip<4>>()?.ok_or_else(|| short(2))?;
                seq.next_element::<Skip<9>>()?.ok_or_else(|| short(3))?;
                seq.next_element::<Skip<3>>()?.ok_or_else(|| short(4))?;
                seq.next_element::<Skip<9>>()?.ok_or_else(|| short(5))?;
                let linear_acceleration = seq.next_element()?.ok_or_else(|| short(6))?;
                Ok(ImuAccel {
                    stamp,
                    linear_acceleration,
                })
            }
        }
        // The fields up to the linear acceleration, in wire order (`Header` is a struct of
        // two: read flat here, as CDR has no framing).
        d.deserialize_tuple(7, V)
    }
}

/// Bytes of the `float64[9]` covariance that ends an `Imu` (8-aligned after the acceleration).
const COVARIANCE_BYTES: usize = 9 * 8;

/// [`decode`] of a `sensor_msgs/msg/Imu` into [`ImuAccel`]: the same bytes read and the same
/// errors as `decode::<Imu>`, the trailing covariance's length checked rather than read.
pub fn decode_imu(data: &[u8]) -> Result<ImuAccel, String> {
    let mut rest = data;
    let m: ImuAccel = cdr::deserialize_from(&mut rest, cdr::Bounded(data.len() as u64))
        .map_err(|e| format!("CDR: {e}"))?;
    if rest.len() < COVARIANCE_BYTES {
        return Err(format!(
            "CDR: the message ends {} bytes into linear_acceleration_covariance (float64[9], {COVARIANCE_BYTES} bytes)",
            rest.len()
        ));
    }
    Ok(m)
}

/// Decodes one CDR message (with its 4-byte encapsulation header) into `T`, reading at most
/// the message's own length.
pub fn decode<'de, T: Deserialize<'de>>(data: &[u8]) -> Result<T, String> {
    cdr::deserialize_from::<_, T, _>(data, cdr::Bounded(data.len() as u64))
        .map_err(|e| format!("CDR: {e}"))
}

/// The message types the reader knows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MsgType {
    /// `sensor_msgs/msg/Imu`.
    Imu,
    /// `sensor_msgs/msg/JointState`.
    JointState,
    /// `std_msgs/msg/Float64`.
    Float64,
    /// `std_msgs/msg/Float64MultiArray`.
    Float64MultiArray,
}

/// A field list: `(type, name)` of each field, types as the reader normalises them
/// (`msgdef::normalise_type`).
pub type Fields = &'static [(&'static str, &'static str)];

const HEADER: Fields = &[("Time", "stamp"), ("string", "frame_id")];
const TIME: Fields = &[("int32", "sec"), ("uint32", "nanosec")];
const VECTOR3: Fields = &[("float64", "x"), ("float64", "y"), ("float64", "z")];
const QUATERNION: Fields = &[
    ("float64", "x"),
    ("float64", "y"),
    ("float64", "z"),
    ("float64", "w"),
];
const DIMENSION: Fields = &[
    ("string", "label"),
    ("uint32", "size"),
    ("uint32", "stride"),
];
const LAYOUT: Fields = &[("MultiArrayDimension[]", "dim"), ("uint32", "data_offset")];

/// The nested types the decoder relies on, by normalised name: when a schema carries a
/// definition of one of them, it must be this.
pub const NESTED: &[(&str, Fields)] = &[
    ("Header", HEADER),
    ("Time", TIME),
    ("Vector3", VECTOR3),
    ("Quaternion", QUATERNION),
    ("MultiArrayDimension", DIMENSION),
    ("MultiArrayLayout", LAYOUT),
];

impl MsgType {
    /// Every known type.
    pub const ALL: [MsgType; 4] = [
        MsgType::Imu,
        MsgType::JointState,
        MsgType::Float64,
        MsgType::Float64MultiArray,
    ];

    /// The ROS 2 type name (the schema record's name).
    pub fn name(self) -> &'static str {
        match self {
            MsgType::Imu => "sensor_msgs/msg/Imu",
            MsgType::JointState => "sensor_msgs/msg/JointState",
            MsgType::Float64 => "std_msgs/msg/Float64",
            MsgType::Float64MultiArray => "std_msgs/msg/Float64MultiArray",
        }
    }

    /// The type of a schema name (`pkg/msg/Type`, or the older `pkg/Type`).
    pub fn from_name(name: &str) -> Option<MsgType> {
        let canonical = name.replacen("/msg/", "/", 1);
        MsgType::ALL
            .into_iter()
            .find(|t| t.name().replacen("/msg/", "/", 1) == canonical)
    }

    /// The top-level fields the decoder expects.
    pub fn fields(self) -> Fields {
        match self {
            MsgType::Imu => &[
                ("Header", "header"),
                ("Quaternion", "orientation"),
                ("float64[9]", "orientation_covariance"),
                ("Vector3", "angular_velocity"),
                ("float64[9]", "angular_velocity_covariance"),
                ("Vector3", "linear_acceleration"),
                ("float64[9]", "linear_acceleration_covariance"),
            ],
            MsgType::JointState => &[
                ("Header", "header"),
                ("string[]", "name"),
                ("float64[]", "position"),
                ("float64[]", "velocity"),
                ("float64[]", "effort"),
            ],
            MsgType::Float64 => &[("float64", "data")],
            MsgType::Float64MultiArray => &[("MultiArrayLayout", "layout"), ("float64[]", "data")],
        }
    }

    /// Whether messages of this type carry a header stamp.
    pub fn has_header(self) -> bool {
        matches!(self, MsgType::Imu | MsgType::JointState)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_to_ns_refuses_negative_and_overfull() {
        assert_eq!(Time { sec: 2, nanosec: 5 }.to_ns(), Some(2_000_000_005));
        assert_eq!(
            Time {
                sec: -1,
                nanosec: 0
            }
            .to_ns(),
            None
        );
        assert_eq!(
            Time {
                sec: 0,
                nanosec: 1_000_000_000
            }
            .to_ns(),
            None
        );
    }

    #[test]
    fn a_huge_string_length_is_an_error_not_an_allocation() {
        // Encapsulation CDR_LE, then a Float64MultiArray whose first dimension's label claims
        // 0xFFFF_FFF0 bytes.
        let mut data = vec![0u8, 1, 0, 0];
        data.extend_from_slice(&1u32.to_le_bytes()); // dim: one element
        data.extend_from_slice(&0xFFFF_FFF0u32.to_le_bytes()); // label length
        data.extend_from_slice(b"abc");
        let r = decode::<Float64MultiArray>(&data);
        assert!(r.is_err(), "{r:?}");
    }

    /// An `Imu` as the `cdr` crate serialises it, little- or big-endian: the stamp, the frame
    /// (raw octets, possibly not UTF-8), then its 37 float64 in two arrays (the same bytes as
    /// the fields: every float64 is 8-aligned): orientation, its covariance, angular velocity,
    /// its covariance (25), then linear acceleration (0.25, -9.5, 9.81) and its covariance.
    fn imu_bytes(frame: &[u8], big: bool) -> Vec<u8> {
        /// A CDR string of raw octets: its length with the NUL, the octets, the NUL.
        struct Octets(Vec<u8>);
        impl serde::Serialize for Octets {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                use serde::ser::SerializeSeq;
                let mut q = s.serialize_seq(Some(self.0.len() + 1))?;
                for b in self.0.iter().chain([&0u8]) {
                    q.serialize_element(b)?;
                }
                q.end()
            }
        }
        #[derive(serde::Serialize)]
        struct Msg(i32, u32, Octets, [f64; 25], [f64; 12]);
        let mut tail = [0.5; 12];
        tail[..3].copy_from_slice(&[0.25, -9.5, 9.81]);
        let m = Msg(12, 345, Octets(frame.to_vec()), [1.5; 25], tail);
        if big {
            cdr::serialize::<_, _, cdr::CdrBe>(&m, cdr::Infinite).unwrap()
        } else {
            cdr::serialize::<_, _, cdr::CdrLe>(&m, cdr::Infinite).unwrap()
        }
    }

    #[test]
    fn decode_imu_reads_what_the_whole_imu_reads_and_refuses_what_it_refuses() {
        let long = "ü".repeat(40);
        for (frame, big) in [
            (&b"imu_link"[..], false),
            (b"", false),
            (b"a frame named at some length, longer than one window of sixty-four bytes \xc3\xa9", true),
            (long.as_bytes(), false),
        ] {
            let data = imu_bytes(frame, big);
            let whole = decode::<Imu>(&data).unwrap();
            let fast = decode_imu(&data).unwrap();
            assert_eq!(fast.stamp, whole.header.stamp);
            assert_eq!(fast.linear_acceleration, whole.linear_acceleration);
            assert_eq!(fast.linear_acceleration, Vector3 { x: 0.25, y: -9.5, z: 9.81 });
            // Cut anywhere: both refuse.
            for n in 0..data.len() {
                assert_eq!(
                    decode_imu(&data[..n]).is_ok(),
                    decode::<Imu>(&data[..n]).is_ok(),
                    "{n} of {} bytes",
                    data.len()
                );
                assert!(decode_imu(&data[..n]).is_err(), "{n}");
            }
        }
        // A frame that is not UTF-8, at the start, across a window's end, at the end.
        let across: Vec<u8> = [b'x'; 63].into_iter().chain([0xc3, 0x28]).collect();
        for frame in [&b"\xff imu"[..], &across[..], b"imu\xe2\x82"] {
            let data = imu_bytes(frame, false);
            assert!(decode::<Imu>(&data).is_err());
            let e = decode_imu(&data).unwrap_err();
            assert!(e.contains("UTF-8"), "{e}");
        }
        // A length field that claims more than the message: an error, not an allocation.
        let mut data = imu_bytes(b"imu", false);
        data[12..16].copy_from_slice(&0xFFFF_FFF0u32.to_le_bytes());
        assert!(decode_imu(&data).is_err());
    }

    #[test]
    fn names_match_with_or_without_msg() {
        assert_eq!(MsgType::from_name("sensor_msgs/Imu"), Some(MsgType::Imu));
        assert_eq!(
            MsgType::from_name("std_msgs/msg/Float64MultiArray"),
            Some(MsgType::Float64MultiArray)
        );
        assert_eq!(MsgType::from_name("std_msgs/msg/Float32"), None);
    }
}
