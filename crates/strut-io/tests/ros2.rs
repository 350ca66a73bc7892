//! ROS 2 bags written by independent tools (`tools/ros2_fixtures/generate.py`: the Python
//! `mcap-ros2-support` and `rosbags` packages) read as runs, against the values the generator
//! wrote (`tests/data/ros2/expected.json`). And: a bag streams (bounded look-ahead, file after
//! file of a bag directory), its backwards stamps reach the fused report's `out_of_order`, and
//! a ROS topic named like a strut topic stays a ROS topic; the long bags for those are written
//! here with the `mcap` crate and the `cdr` crate's serialiser (the reader only deserialises).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Serialize;
use serde_json::Value;
use strut_io::app::{ConfigChoice, FuseRequest, fuse_input};
use strut_io::ros2::{MappingOverrides, Ros2Events, Ros2Mapping, Ros2Options, Stamping, read_ros2};
use strut_io::{Event, Input, IoError, ReadOptions, inspect};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/ros2")
        .join(name)
}

fn expected() -> Value {
    let text = std::fs::read_to_string(data("expected.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn u64s(v: &Value) -> Vec<u64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap())
        .collect()
}

fn f64s(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn mapping(json: &str) -> Ros2Mapping {
    serde_json::from_str(json).unwrap()
}

/// The mapping of imu_joint.mcap: IMU x along the strut, joint strut1, laser reference.
fn imu_joint_mapping() -> Ros2Mapping {
    mapping(
        r#"{"accel": {"topic": "/imu", "axis": "x"},
            "encoder": {"topic": "/joint_states", "joint": "strut1"},
            "reference": {"topic": "/laser"}}"#,
    )
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("strut-io-ros2-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn mcap_ros2_support_file_reads_as_the_values_written() {
    let e = expected();
    let x = &e["imu_joint"];
    let r = read_ros2(
        &data("imu_joint.mcap"),
        &imu_joint_mapping(),
        &Ros2Options::default(),
    )
    .unwrap();
    let run = &r.run;
    assert_eq!(run.strut, "strut");
    assert_eq!(run.accel.t_ns, u64s(&x["accel_t_ns"]));
    // Bit for bit: CDR carries the float64 the writer was given.
    assert_eq!(run.accel.accel_mps2, f64s(&x["accel_x_mps2"]));
    assert!(run.accel.valid.iter().all(|v| *v));
    assert_eq!(run.encoder.t_ns, u64s(&x["encoder_t_ns"]));
    assert_eq!(run.encoder.position_m, f64s(&x["encoder_m"]));
    let reference = run.reference.as_ref().unwrap();
    // std_msgs/Float64 has no header: stamped by log_time (the stamp plus the recorder's
    // delay in this file) whatever `stamp` says.
    let delay = e["log_delay_ns"].as_u64().unwrap();
    let laser_t: Vec<u64> = u64s(&x["laser_t_ns"]).iter().map(|t| t + delay).collect();
    assert_eq!(reference.t_ns, laser_t);
    assert_eq!(reference.position_m, f64s(&x["laser_m"]));
    assert_eq!(
        r.report.without_joint[1],
        x["joint_messages_without_strut1"].as_u64().unwrap()
    );
    assert_eq!(
        r.report.time_origin_ns,
        e["time_origin_ns"].as_u64().unwrap()
    );
    assert_eq!(r.report.backwards, [0, 0, 0]);
    assert_eq!(run.validate(), Ok(()));
    assert_eq!(
        run.meta("ros2.time_origin_ns"),
        Some(e["time_origin_ns"].to_string().as_str())
    );
}

#[test]
fn log_time_stamping_uses_the_recorder_clock() {
    let e = expected();
    let mut m = imu_joint_mapping();
    m.stamp = Stamping::LogTime;
    let r = read_ros2(&data("imu_joint.mcap"), &m, &Ros2Options::default()).unwrap();
    let origin = e["time_origin_ns"].as_u64().unwrap() + e["log_delay_ns"].as_u64().unwrap();
    assert_eq!(r.report.time_origin_ns, origin);
    assert_eq!(r.run.accel.t_ns, u64s(&e["imu_joint"]["accel_t_ns"]));
}

#[test]
fn the_axis_is_projected_in_the_imu_frame() {
    let x = &expected()["imu_joint"];
    let (ax, ay, az) = (
        f64s(&x["accel_x_mps2"]),
        f64s(&x["accel_y_mps2"]),
        f64s(&x["accel_z_mps2"]),
    );
    let mut m = imu_joint_mapping();
    m.accel.axis = "z".parse().unwrap();
    let r = read_ros2(&data("imu_joint.mcap"), &m, &Ros2Options::default()).unwrap();
    assert_eq!(r.run.accel.accel_mps2, az);
    m.accel.axis = "0.6,0.8,0".parse().unwrap();
    let r = read_ros2(&data("imu_joint.mcap"), &m, &Ros2Options::default()).unwrap();
    for i in 0..ax.len() {
        let want = 0.6 * ax[i] + 0.8 * ay[i];
        assert!(
            (r.run.accel.accel_mps2[i] - want).abs() < 1e-12,
            "sample {i}"
        );
    }
    assert!("0.6,0.6,0".parse::<strut_io::ros2::AccelAxis>().is_err());
}

#[test]
fn flags_make_the_same_mapping_and_scale_the_encoder() {
    let mut o = MappingOverrides::default();
    o.accel_topic = Some("/imu".into());
    o.accel_axis = Some("x".parse().unwrap());
    o.encoder_topic = Some("/joint_states".into());
    o.joint = Some("strut1".into());
    o.encoder_scale_m_per_unit = Some(1e-3);
    let m = Ros2Mapping::resolve(None, &o).unwrap().unwrap();
    let r = read_ros2(&data("imu_joint.mcap"), &m, &Ros2Options::default()).unwrap();
    let want: Vec<f64> = f64s(&expected()["imu_joint"]["encoder_m"])
        .iter()
        .map(|p| p * 1e-3)
        .collect();
    assert_eq!(r.run.encoder.position_m, want);
    assert!(r.run.reference.is_none());
    // An incomplete mapping names what is missing.
    let mut o = MappingOverrides::default();
    o.accel_topic = Some("/imu".into());
    let e = Ros2Mapping::resolve(None, &o).unwrap_err();
    assert!(e.contains("--accel-axis"), "{e}");
    assert_eq!(
        Ros2Mapping::resolve(None, &MappingOverrides::default()),
        Ok(None)
    );
}

#[test]
fn a_mapping_file_is_read_and_overridden() {
    let d = scratch("mapfile");
    let f = d.join("map.json");
    std::fs::write(
        &f,
        r#"{"format": "strut_kf.ros2_mapping", "version": 1, "strut": "leg1", "stamp": "log_time",
            "accel": {"topic": "/imu", "axis": [1, 0, 0]},
            "encoder": {"topic": "/joint_states", "joint": "strut1", "scale_m_per_unit": 1.0}}"#,
    )
    .unwrap();
    let mut o = MappingOverrides::default();
    o.stamp = Some(Stamping::Header);
    let m = Ros2Mapping::resolve(Some(&f), &o).unwrap().unwrap();
    assert_eq!(m.strut, "leg1");
    assert_eq!(m.stamp, Stamping::Header);
    std::fs::write(
        &f,
        r#"{"accel": {"topic": "/imu", "axis": "x", "frame": "imu"},
            "encoder": {"topic": "/joint_states"}}"#,
    )
    .unwrap();
    let e = Ros2Mapping::from_file(&f).unwrap_err().to_string();
    assert!(e.contains("frame") && e.contains("line"), "{e}");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_topic_of_another_type_is_refused_naming_both() {
    let m = mapping(
        r#"{"accel": {"topic": "/joint_states", "axis": "x"},
            "encoder": {"topic": "/joint_states", "joint": "strut1"}}"#,
    );
    let e = read_ros2(&data("imu_joint.mcap"), &m, &Ros2Options::default()).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, IoError::Schema { .. }), "{msg}");
    assert!(
        msg.contains("sensor_msgs/msg/JointState") && msg.contains("sensor_msgs/msg/Imu"),
        "{msg}"
    );
    let m = mapping(
        r#"{"accel": {"topic": "/imu", "axis": "x"},
            "encoder": {"topic": "/laser", "joint": "strut1"}}"#,
    );
    let msg = read_ros2(&data("imu_joint.mcap"), &m, &Ros2Options::default())
        .unwrap_err()
        .to_string();
    assert!(msg.contains("std_msgs/msg/Float64 has no joints"), "{msg}");
}

#[test]
fn a_schema_with_other_fields_is_refused_naming_both_lists() {
    let msg = read_ros2(
        &data("bad_schema.mcap"),
        &imu_joint_mapping(),
        &Ros2Options::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(msg.contains("/imu"), "{msg}");
    assert!(
        msg.contains("float64[9] linear_acceleration_covariance")
            && msg.contains("Vector3 linear_acceleration"),
        "{msg}"
    );
}

#[test]
fn a_missing_joint_or_topic_lists_what_is_there() {
    let mut m = imu_joint_mapping();
    m.encoder.joint = Some("strut9".into());
    let msg = read_ros2(&data("imu_joint.mcap"), &m, &Ros2Options::default())
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("strut9") && msg.contains("base, strut1"),
        "{msg}"
    );
    let mut m = imu_joint_mapping();
    m.accel.topic = "/imu_raw".into();
    let msg = read_ros2(&data("imu_joint.mcap"), &m, &Ros2Options::default())
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("/imu_raw") && msg.contains("/imu (sensor_msgs/msg/Imu)"),
        "{msg}"
    );
}

#[test]
fn backwards_stamps_are_dropped_and_counted_or_refused_when_strict() {
    let e = expected();
    let odd = &e["odd"];
    let r = read_ros2(
        &data("odd.mcap"),
        &imu_joint_mapping(),
        &Ros2Options::default(),
    )
    .unwrap();
    let backwards = odd["backwards"].as_u64().unwrap();
    assert_eq!(r.report.backwards[0], backwards);
    assert_eq!(
        r.run.accel.len() as u64,
        odd["accel_messages"].as_u64().unwrap() - backwards
    );
    assert_eq!(r.run.validate(), Ok(()));
    assert_eq!(r.report.non_finite[0], odd["nan"].as_u64().unwrap());
    assert_eq!(r.run.accel.valid.iter().filter(|v| !**v).count(), 1);
    assert!(
        r.report
            .notes()
            .iter()
            .any(|n| n.contains("went backwards"))
    );
    assert_eq!(
        r.run.meta("ros2.accel_backwards_dropped"),
        Some(backwards.to_string().as_str())
    );
    let mut strict = Ros2Options::default();
    strict.strict = true;
    let err = read_ros2(&data("odd.mcap"), &imu_joint_mapping(), &strict).unwrap_err();
    assert!(
        matches!(err, IoError::TimeWentBack { ref topic, .. } if topic == "/imu"),
        "{err}"
    );
    // log_time is monotonic in that file: nothing goes back on the recorder's clock.
    let mut m = imu_joint_mapping();
    m.stamp = Stamping::LogTime;
    let r = read_ros2(&data("odd.mcap"), &m, &strict).unwrap();
    assert_eq!(r.report.backwards, [0, 0, 0]);
}

#[test]
fn a_rosbags_bag_directory_is_one_run() {
    let e = expected();
    let x = &e["rosbags_bag"];
    let m = mapping(
        r#"{"accel": {"topic": "/imu", "axis": "x"},
            "encoder": {"topic": "/strut/position", "index": 1, "scale_m_per_unit": 0.001},
            "reference": {"topic": "/joint_states", "joint": "strut1"}}"#,
    );
    let r = read_ros2(&data("rosbags_bag"), &m, &Ros2Options::default()).unwrap();
    assert_eq!(r.report.files.len(), 1);
    assert_eq!(
        r.report.time_origin_ns,
        x["time_origin_ns"].as_u64().unwrap()
    );
    assert_eq!(r.run.accel.accel_mps2, f64s(&x["accel_x_mps2"]));
    let want = f64s(&x["encoder_m"]);
    // Float64MultiArray has no header: log_time, 2 ms after the stamp in this bag.
    let delay = e["log_delay_ns"].as_u64().unwrap();
    let t: Vec<u64> = u64s(&x["encoder_t_ns"]).iter().map(|t| t + delay).collect();
    assert_eq!(r.run.encoder.t_ns, t);
    assert_eq!(
        r.run.reference.as_ref().unwrap().t_ns,
        u64s(&x["encoder_t_ns"])
    );
    for (got, want) in r.run.encoder.position_m.iter().zip(&want) {
        // mm × 0.001 against the metres the generator started from.
        assert!((got - want).abs() < 1e-15, "{got} vs {want}");
    }
    assert_eq!(r.run.reference.as_ref().unwrap().position_m, want);
}

#[test]
fn a_split_bag_reads_as_the_single_file() {
    let whole = read_ros2(
        &data("imu_joint.mcap"),
        &imu_joint_mapping(),
        &Ros2Options::default(),
    )
    .unwrap();
    let split = read_ros2(
        &data("split_bag"),
        &imu_joint_mapping(),
        &Ros2Options::default(),
    )
    .unwrap();
    assert_eq!(split.report.files.len(), 2);
    assert_eq!(split.run.accel, whole.run.accel);
    assert_eq!(split.run.encoder, whole.run.encoder);
    assert_eq!(split.run.reference, whole.run.reference);
}

#[test]
fn a_directory_without_metadata_is_not_a_recording() {
    let d = scratch("nometa");
    std::fs::copy(data("imu_joint.mcap"), d.join("a.mcap")).unwrap();
    let msg = read_ros2(&d, &imu_joint_mapping(), &Ros2Options::default())
        .unwrap_err()
        .to_string();
    assert!(msg.contains("metadata.yaml"), "{msg}");
    let msg = Input::open(&d, None, Ros2Options::default())
        .unwrap_err()
        .to_string();
    assert!(msg.contains("metadata.yaml"), "{msg}");
    // A bag directory without a mapping says how to map it.
    let msg = Input::open(data("rosbags_bag"), None, Ros2Options::default())
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("--accel-topic") && msg.contains("/imu"),
        "{msg}"
    );
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_truncated_bag_gives_its_intact_part() {
    let d = scratch("cut");
    let bytes = std::fs::read(data("imu_joint.mcap")).unwrap();
    let cut = d.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let mut opts = Ros2Options::default();
    opts.allow_truncated = true;
    let r = read_ros2(&cut, &imu_joint_mapping(), &opts).unwrap();
    assert!(r.truncated.is_some());
    let n = r.run.accel.len();
    assert!(n > 0 && n < 200, "{n} samples before the cut");
    let e = read_ros2(&cut, &imu_joint_mapping(), &Ros2Options::default()).unwrap_err();
    assert!(matches!(e, IoError::Truncated { .. }), "{e}");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn an_unmapped_ros2_file_says_how_to_map_it() {
    let input = Input::run_file(data("imu_joint.mcap"));
    let msg = input
        .read_run_with("strut", &ReadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("ROS 2 bag") && msg.contains("--accel-topic") && msg.contains("/joint_states"),
        "{msg}"
    );
    assert!(strut_io::is_ros2(&data("imu_joint.mcap")));
    assert!(strut_io::is_ros2(&data("rosbags_bag")));
}

#[test]
fn input_events_of_a_bag_are_merged_in_time_order() {
    let input = Input::open(
        data("imu_joint.mcap"),
        Some(imu_joint_mapping()),
        Ros2Options::default(),
    )
    .unwrap();
    let (run, cut) = input
        .read_run_with("strut", &ReadOptions::default())
        .unwrap();
    assert!(cut.is_none());
    let ev: Vec<Event> = input
        .events("strut", &ReadOptions::default())
        .unwrap()
        .map(Result::unwrap)
        .collect();
    let n = run.accel.len() + run.encoder.len() + run.reference.as_ref().unwrap().len();
    assert_eq!(ev.len(), n);
    assert!(ev.windows(2).all(|w| w[0].t_ns() <= w[1].t_ns()));
    let accel: Vec<u64> = ev
        .iter()
        .filter_map(|e| match e {
            Event::Accel { t_ns, .. } => Some(*t_ns),
            _ => None,
        })
        .collect();
    assert_eq!(accel, run.accel.t_ns);
    let msg = input
        .read_run_with("leg2", &ReadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(msg.contains("leg2") && msg.contains("strut"), "{msg}");
    // The window is the run cut at its start plus the window.
    let (w, _) = input.read_window("strut", 0.05).unwrap();
    assert_eq!(w.accel.len(), 50);
}

#[test]
fn the_streaming_fuse_reads_a_bag() {
    use strut_io::pipeline::{PipelineOptions, fuse_input_with_progress};
    use strut_kf::strut::fusion::FusionConfig;
    let d = scratch("fuse");
    let out = d.join("fused.mcap");
    let input = Input::open(
        data("rosbags_bag"),
        Some(mapping(
            r#"{"accel": {"topic": "/imu", "axis": "x"},
                "encoder": {"topic": "/joint_states", "joint": "strut1"}}"#,
        )),
        Ros2Options::default(),
    )
    .unwrap();
    let opts = PipelineOptions::new("strut", FusionConfig::paper(), 20_000_000);
    let rep = fuse_input_with_progress(&input, &out, &opts, &mut |_| {}).unwrap();
    assert_eq!(rep.accel, 50);
    assert_eq!(rep.encoder, 8);
    assert_eq!(rep.counters.fixes, 8);
    let fused = strut_io::read_run(&out, "strut").unwrap();
    assert_eq!(fused.accel.len(), 50);
    assert_eq!(
        fused.meta("ros2.accel_topic"),
        Some("/imu"),
        "the bag's mapping travels into the output's metadata"
    );
    let est = strut_io::read_estimates(&out, "strut").unwrap();
    assert_eq!(est.len(), 50);
    std::fs::remove_dir_all(&d).unwrap();
}

// The ROS 2 types as the `cdr` crate serialises them (field order is the wire order).
#[derive(Serialize)]
struct Stamp(i32, u32);
#[derive(Serialize)]
struct Hdr(Stamp, String);
#[derive(Serialize)]
struct ImuMsg(
    Hdr,
    [f64; 4],
    [f64; 9],
    [f64; 3],
    [f64; 9],
    [f64; 3],
    [f64; 9],
);
#[derive(Serialize)]
struct JointMsg(Hdr, Vec<String>, Vec<f64>, Vec<f64>, Vec<f64>);

const DEPS: &str = "\n================================================================================\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n================================================================================\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";
const IMU_DEF: &str = "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\ngeometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\ngeometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance";
const JOINT_DEF: &str = "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort";

fn hdr(t_ns: u64) -> Hdr {
    Hdr(
        Stamp(
            i32::try_from(t_ns / 1_000_000_000).unwrap(),
            u32::try_from(t_ns % 1_000_000_000).unwrap(),
        ),
        "base".into(),
    )
}

const T0: u64 = 1_700_000_000_000_000_000;

/// A bag of `n` IMU messages at 1 kHz on `imu_topic` and a JointState (joint `strut1`) every
/// 10th, whose header stamp lags its log_time by 3 ms (the file is in log_time order).
fn write_bag(path: &Path, imu_topic: &str, n: u64) {
    write_bag_with(path, imu_topic, n, &|_| 0);
}

/// [`write_bag`] with the header stamp of JointState message `j` moved back `back(j)` ns more.
fn write_bag_with(path: &Path, imu_topic: &str, n: u64, back: &dyn Fn(u64) -> u64) {
    let file = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .create(file)
        .unwrap();
    let s_imu = w
        .add_schema(
            "sensor_msgs/msg/Imu",
            "ros2msg",
            format!("{IMU_DEF}{DEPS}").as_bytes(),
        )
        .unwrap();
    let s_js = w
        .add_schema(
            "sensor_msgs/msg/JointState",
            "ros2msg",
            format!("{JOINT_DEF}{DEPS}").as_bytes(),
        )
        .unwrap();
    let c_imu = w
        .add_channel(s_imu, imu_topic, "cdr", &BTreeMap::new())
        .unwrap();
    let c_js = w
        .add_channel(s_js, "/joint_states", "cdr", &BTreeMap::new())
        .unwrap();
    for i in 0..n {
        let t = T0 + i * 1_000_000;
        let a = (i as f64 * 1e-3).sin();
        let msg = ImuMsg(
            hdr(t),
            [0.0, 0.0, 0.0, 1.0],
            [0.0; 9],
            [0.0; 3],
            [0.0; 9],
            [a, 0.0, 9.81],
            [0.0; 9],
        );
        let data = cdr::serialize::<_, _, cdr::CdrLe>(&msg, cdr::Infinite).unwrap();
        let h = mcap::records::MessageHeader {
            channel_id: c_imu,
            sequence: u32::try_from(i).unwrap(),
            log_time: t,
            publish_time: t,
        };
        w.write_to_known_channel(&h, &data).unwrap();
        if i % 10 == 0 {
            let js = JointMsg(
                hdr(t.saturating_sub(3_000_000 + back(i / 10))),
                vec!["strut1".into()],
                vec![1e-3 * a],
                vec![],
                vec![],
            );
            let data = cdr::serialize::<_, _, cdr::CdrLe>(&js, cdr::Infinite).unwrap();
            let h = mcap::records::MessageHeader {
                channel_id: c_js,
                sequence: u32::try_from(i / 10).unwrap(),
                log_time: t,
                publish_time: t,
            };
            w.write_to_known_channel(&h, &data).unwrap();
        }
    }
    w.finish().unwrap();
}

fn joint_mapping() -> Ros2Mapping {
    mapping(
        r#"{"accel": {"topic": "/imu", "axis": "x"},
            "encoder": {"topic": "/joint_states", "joint": "strut1"}}"#,
    )
}

/// Streams the bag through [`Ros2Events`]: (events, largest look-ahead).
fn stream(path: &Path, m: &Ros2Mapping, background: bool) -> (Vec<Event>, usize) {
    let mut ev = Ros2Events::open(path, m, &Ros2Options::default(), background).unwrap();
    let mut out = Vec::new();
    let mut most = 0;
    while let Some(e) = ev.next() {
        out.push(e.unwrap());
        most = most.max(ev.buffered());
    }
    (out, most)
}

#[test]
fn a_bag_streams_with_a_look_ahead_that_does_not_grow_with_its_length() {
    let d = scratch("bounded");
    let (short, long) = (d.join("short.mcap"), d.join("long.mcap"));
    write_bag(&short, "/imu", 2_000);
    write_bag(&long, "/imu", 20_000);
    let m = joint_mapping();
    let (es, most_short) = stream(&short, &m, true);
    let (el, most_long) = stream(&long, &m, true);
    assert_eq!(es.len(), 2_000 + 200);
    assert_eq!(el.len(), 20_000 + 2_000);
    for ev in [&es, &el] {
        assert!(ev.windows(2).all(|w| w[0].t_ns() <= w[1].t_ns()));
        // The run clock starts at the earliest stamp: the first joint's, 3 ms before the IMU's.
        assert_eq!(ev[0].t_ns(), 0);
        assert!(matches!(ev[0], Event::Encoder { .. }));
    }
    // The joint lags by 3 ms = 3 IMU messages of file order: that, not the length, is what
    // waits in memory.
    assert!(most_short <= 16, "{most_short}");
    assert_eq!(most_short, most_long);
    // The same events with or without the reading thread.
    assert_eq!(stream(&short, &m, false).0, es);
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_bag_directory_streams_file_after_file_as_the_single_file() {
    let m = imu_joint_mapping();
    let (whole, _) = stream(&data("imu_joint.mcap"), &m, true);
    let (split, _) = stream(&data("split_bag"), &m, true);
    assert!(!whole.is_empty());
    assert_eq!(split, whole);
    // And as the whole read of it.
    let input = Input::open(data("split_bag"), Some(m), Ros2Options::default()).unwrap();
    let (run, _) = input
        .read_run_with("strut", &ReadOptions::default())
        .unwrap();
    let accel: Vec<u64> = split
        .iter()
        .filter(|e| matches!(e, Event::Accel { .. }))
        .map(Event::t_ns)
        .collect();
    assert_eq!(accel, run.accel.t_ns);
    assert_eq!(
        input.ros2_report().unwrap().unwrap().files.len(),
        2,
        "both files were read"
    );
}

fn expected_backwards() -> u64 {
    expected()["odd"]["backwards"].as_u64().unwrap()
}

fn fuse_odd(m: Ros2Mapping, smooth: bool, out: &Path) -> strut_io::pipeline::PipelineReport {
    let input = Input::open(data("odd.mcap"), Some(m), Ros2Options::default()).unwrap();
    let mut req = FuseRequest::new(data("odd.mcap"), out);
    req.config = ConfigChoice::Paper;
    req.smooth = smooth;
    let o = fuse_input(&input, &req, &mut |_| {}).unwrap();
    assert!(o.error.is_none(), "{:?}", o.error);
    o.report
}

#[test]
fn backwards_stamps_are_counted_in_the_fused_report_out_of_order() {
    let d = scratch("out-of-order");
    let backwards = expected_backwards();
    assert!(backwards > 0);
    // On the recorder's clock (log_time) nothing goes back: the filter's own count.
    let mut log = imu_joint_mapping();
    log.stamp = Stamping::LogTime;
    let base = fuse_odd(log, false, &d.join("log.mcap"))
        .counters
        .out_of_order;
    for smooth in [false, true] {
        let rep = fuse_odd(imu_joint_mapping(), smooth, &d.join("hdr.mcap"));
        assert_eq!(
            rep.counters.out_of_order,
            base + backwards,
            "smooth {smooth}"
        );
        // The samples dropped are not fused.
        assert_eq!(
            rep.counters.accel_samples + backwards,
            50,
            "smooth {smooth}"
        );
    }
    std::fs::remove_dir_all(&d).unwrap();
}

/// The times of the estimates flagged `out_of_order` in a fused file.
fn out_of_order_times(out: &Path) -> Vec<u64> {
    strut_io::read_estimates(out, "strut")
        .unwrap()
        .into_iter()
        .filter(|(_, e)| e.flags.iter().any(|f| f == "out_of_order"))
        .map(|(t, _)| t)
        .collect()
}

/// The times of the estimates the core's driver flags `OUT_OF_ORDER` when it is given the
/// bag's events with each dropped sample itself (at a time before its stream's last one).
fn core_out_of_order_times(input: &Input) -> Vec<u64> {
    use strut_io::TopicKind;
    use strut_kf::strut::driver::{Output, RunDriver};
    use strut_kf::strut::fusion::{FusionConfig, flags};
    let mut d = RunDriver::new(FusionConfig::paper()).unwrap();
    let mut out = Vec::new();
    let mut take = |o: Option<Output<f64>>| {
        if let Some(o) = o
            && o.estimate.flags & flags::OUT_OF_ORDER != 0
        {
            out.push(o.estimate.t_ns);
        }
    };
    let mut dropped = 0;
    for e in input.events("strut", &ReadOptions::default()).unwrap() {
        match e.unwrap() {
            Event::Accel { t_ns, sample } => {
                take(d.accel(t_ns, sample.accel_mps2, sample.valid, &mut ()));
            }
            Event::Encoder { t_ns, sample } => {
                take(d.encoder(t_ns, sample.position_m, sample.valid, &mut ()));
            }
            Event::OutOfOrder { t_ns, stream } => {
                dropped += 1;
                if stream == TopicKind::Accel {
                    take(d.accel(t_ns - 1, 0.0, true, &mut ()));
                } else if stream == TopicKind::Encoder {
                    take(d.encoder(t_ns - 1, 0.0, true, &mut ()));
                }
            }
            _ => {}
        }
    }
    take(d.finish());
    assert_eq!(d.counters().out_of_order, dropped);
    out
}

#[test]
fn a_dropped_backwards_accel_sample_flags_the_next_estimate_as_the_core_does() {
    let d = scratch("flag-accel");
    let input = Input::open(
        data("odd.mcap"),
        Some(imu_joint_mapping()),
        Ros2Options::default(),
    )
    .unwrap();
    let core = core_out_of_order_times(&input);
    // The generator moved the stamps of IMU messages 10 and 30 (1 kHz) back 3 ms: the
    // estimates of messages 11 and 31 are the next ones.
    assert_eq!(core, [11_000_000, 31_000_000]);
    for smooth in [false, true] {
        let out = d.join(format!("o{smooth}.mcap"));
        fuse_odd(imu_joint_mapping(), smooth, &out);
        assert_eq!(out_of_order_times(&out), core, "smooth {smooth}");
    }
    // On the recorder's clock nothing went back: nothing flagged.
    let mut log = imu_joint_mapping();
    log.stamp = Stamping::LogTime;
    let out = d.join("log.mcap");
    fuse_odd(log, false, &out);
    assert_eq!(out_of_order_times(&out), Vec::<u64>::new());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_dropped_backwards_encoder_fix_flags_the_estimate_the_core_flags_and_is_written() {
    use strut_io::pipeline::{PipelineOptions, fuse_input_with_progress};
    use strut_kf::strut::fusion::FusionConfig;
    let d = scratch("flag-encoder");
    let bag = d.join("bag.mcap");
    // JointState 5 stamped 15 ms further back: 35 ms after the run's start, before
    // JointState 4's 40 ms (the run starts at JointState 0's stamp, 3 ms before the IMU's).
    write_bag_with(&bag, "/imu", 100, &|j| if j == 5 { 15_000_000 } else { 0 });
    let input = Input::open(&bag, Some(joint_mapping()), Ros2Options::default()).unwrap();
    let core = core_out_of_order_times(&input);
    // The driver flags the estimate at the last fix's time, 40 ms (IMU message 37).
    assert_eq!(core, [40_000_000]);
    let mut opts = PipelineOptions::new("strut", FusionConfig::paper(), 20_000_000);
    // Decimated output: the flagged estimate is written all the same.
    opts.estimate_every = 7;
    let out = d.join("o.mcap");
    let rep = fuse_input_with_progress(&input, &out, &opts, &mut |_| {}).unwrap();
    assert_eq!(rep.counters.out_of_order, 1);
    assert_eq!(rep.encoder, 9);
    assert_eq!(out_of_order_times(&out), core);
    let mut req = FuseRequest::new(&bag, d.join("s.mcap"));
    req.config = ConfigChoice::Paper;
    req.smooth = true;
    let o = fuse_input(&input, &req, &mut |_| {}).unwrap();
    assert_eq!(o.report.counters.out_of_order, 1);
    assert_eq!(out_of_order_times(&d.join("s.mcap")), core);
    // Strict: an error at the fix.
    let mut strict = Ros2Options::default();
    strict.strict = true;
    let input = Input::open(&bag, Some(joint_mapping()), strict).unwrap();
    let err = fuse_input_with_progress(&input, &out, &opts, &mut |_| {}).unwrap_err();
    assert!(err.to_string().contains("went backwards"), "{err}");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn strict_ends_a_streaming_fuse_at_the_first_backwards_stamp_with_what_came_before() {
    use strut_io::pipeline::{PipelineError, PipelineOptions, fuse_input_with_progress};
    use strut_kf::strut::fusion::FusionConfig;
    let d = scratch("strict");
    let out = d.join("o.mcap");
    let mut strict = Ros2Options::default();
    strict.strict = true;
    let input = Input::open(data("odd.mcap"), Some(imu_joint_mapping()), strict).unwrap();
    let opts = PipelineOptions::new("strut", FusionConfig::paper(), 20_000_000);
    let err = fuse_input_with_progress(&input, &out, &opts, &mut |_| {}).unwrap_err();
    let PipelineError::Input { error, report } = err else {
        panic!("{err}");
    };
    assert!(
        matches!(*error, IoError::TimeWentBack { ref topic, .. } if topic == "/imu"),
        "{error}"
    );
    assert!(report.accel > 0 && report.accel < 50, "{}", report.accel);
    let fused = strut_io::read_run(&out, "strut").unwrap();
    assert_eq!(fused.accel.len() as u64, report.accel);
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn mapping_errors_come_before_any_event() {
    // A joint no message carries: the error, not the accelerometer samples that waited.
    let m = mapping(
        r#"{"accel": {"topic": "/imu", "axis": "x"},
            "encoder": {"topic": "/joint_states", "joint": "strut7"}}"#,
    );
    let mut ev =
        Ros2Events::open(&data("imu_joint.mcap"), &m, &Ros2Options::default(), true).unwrap();
    let first = ev.next().unwrap().unwrap_err().to_string();
    assert!(
        first.contains("strut7") && first.contains("base, strut1"),
        "{first}"
    );
    assert!(ev.next().is_none());
    // A topic the bag lacks: when the file opens (its summary lists the channels).
    let mut m = joint_mapping();
    m.accel.topic = "/imu2".into();
    assert!(Ros2Events::open(&data("imu_joint.mcap"), &m, &Ros2Options::default(), true).is_err());
}

#[test]
fn a_ros_topic_named_like_a_strut_topic_is_a_ros_topic() {
    let d = scratch("strut-named");
    let bag = d.join("bag.mcap");
    write_bag(&bag, "/strut/accel", 100);
    let ins = inspect(&bag).unwrap();
    assert!(ins.complete(), "{:?}", ins.problem);
    let t = ins.topic("/strut/accel").unwrap();
    assert_eq!(t.role, None);
    assert_eq!(t.schema_name, "sensor_msgs/msg/Imu");
    assert_eq!(t.messages, 100);
    assert!(ins.struts.is_empty(), "{:?}", ins.struts);
    // Without a mapping, a command says it is a bag and how to map it.
    let input = Input::open(&bag, None, Ros2Options::default()).unwrap();
    let err = input
        .read_run_with("strut", &ReadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("ROS 2 bag") && err.contains("/strut/accel (sensor_msgs/msg/Imu)"),
        "{err}"
    );
    // With one, it is read as the accelerometer.
    let m = mapping(
        r#"{"accel": {"topic": "/strut/accel", "axis": "x"},
            "encoder": {"topic": "/joint_states", "joint": "strut1"}}"#,
    );
    let (ev, _) = stream(&bag, &m, false);
    assert_eq!(ev.len(), 110);
    std::fs::remove_dir_all(&d).unwrap();
}
