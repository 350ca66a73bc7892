//! The ROS 2 reader: CDR decoding of each message type the reader knows, the schema-text check,
//! and the whole `read_ros2` path on an MCAP file that carries the fuzzer's bytes as messages.
//!
//! Input: `[selector][payload]`. The selector's low two bits pick the type (Imu, JointState,
//! Float64, Float64MultiArray); the payload is one CDR message (with its encapsulation
//! header); an Imu is decoded both whole and by the reader's `decode_imu`, which must agree.
//! Bit 2: the payload is also checked as a `ros2msg` schema text. Seeds:
//! `fuzz/seeds/ros2_cdr/` (messages of the committed bags, `tools/ros2_fixtures/generate.py`).
#![no_main]

use libfuzzer_sys::fuzz_target;
use strut_io::ros2::msgs::{
    Float64, Float64MultiArray, Imu, JointState, MsgType, decode, decode_imu,
};
use strut_io::ros2::{Ros2Mapping, Ros2Options, check_schema, read_ros2};

const DEFS: [&str; 4] = [
    "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\ngeometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\ngeometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance\n",
    "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n",
    "float64 data\n",
    "std_msgs/MultiArrayLayout layout\nfloat64[] data\n",
];
const TOPICS: [&str; 4] = ["/imu", "/js", "/f64", "/arr"];

fn mcap_with(ty: MsgType, k: usize, payload: &[u8]) -> Option<Vec<u8>> {
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .create(std::io::Cursor::new(Vec::new()))
        .ok()?;
    let schema = w.add_schema(ty.name(), "ros2msg", DEFS[k].as_bytes()).ok()?;
    let ch = w
        .add_channel(schema, TOPICS[k], "cdr", &Default::default())
        .ok()?;
    for i in 0..2u64 {
        let header = mcap::records::MessageHeader {
            channel_id: ch,
            sequence: i as u32,
            log_time: 1_000 + i,
            publish_time: 1_000 + i,
        };
        w.write_to_known_channel(&header, payload).ok()?;
    }
    w.finish().ok()?;
    Some(w.into_inner().into_inner())
}

fuzz_target!(|data: &[u8]| {
    let Some((&sel, payload)) = data.split_first() else {
        return;
    };
    let k = usize::from(sel & 3);
    let ty = MsgType::ALL[k];
    match ty {
        MsgType::Imu => {
            // The reader's decoder of the fields it uses takes and refuses what the whole
            // message's does, with the same values.
            let (whole, fast) = (decode::<Imu>(payload), decode_imu(payload));
            assert_eq!(whole.is_ok(), fast.is_ok(), "{whole:?} / {fast:?}");
            if let (Ok(w), Ok(f)) = (whole, fast) {
                let a = w.linear_acceleration;
                let b = f.linear_acceleration;
                assert_eq!(w.header.stamp, f.stamp);
                assert_eq!(
                    [a.x, a.y, a.z].map(f64::to_bits),
                    [b.x, b.y, b.z].map(f64::to_bits)
                );
            }
        }
        MsgType::JointState => drop(decode::<JointState>(payload)),
        MsgType::Float64 => drop(decode::<Float64>(payload)),
        MsgType::Float64MultiArray => drop(decode::<Float64MultiArray>(payload)),
    }
    if sel & 4 != 0 {
        let text = String::from_utf8_lossy(payload);
        for t in MsgType::ALL {
            let _ = check_schema(t, &text);
        }
    }
    let Some(bytes) = mcap_with(ty, k, payload) else {
        return;
    };
    let path = strut_fuzz::write_scratch("ros2", &bytes);
    let encoder = match ty {
        MsgType::JointState => r#"{"topic": "/js", "joint": "strut1"}"#,
        MsgType::Float64MultiArray => r#"{"topic": "/arr", "index": 1}"#,
        _ => r#"{"topic": "/f64"}"#,
    };
    let mapping: Ros2Mapping = serde_json::from_str(&format!(
        r#"{{"accel": {{"topic": "/imu", "axis": [0.6, 0.8, 0]}}, "encoder": {encoder}}}"#
    ))
    .expect("a valid mapping");
    for strict in [false, true] {
        let mut o = Ros2Options::default();
        o.strict = strict;
        if let Ok(r) = read_ros2(&path, &mapping, &o) {
            r.run
                .validate()
                .unwrap_or_else(|e| panic!("read_ros2 returned an invalid run: {e}"));
        }
    }
});
