//! ROS 2 bags written by independent tools (`tools/ros2_fixtures/generate.py`: the Python
//! `mcap-ros2-support` and `rosbags` packages) read as runs, against the values the generator
//! wrote (`tests/data/ros2/expected.json`).

use std::path::{Path, PathBuf};

use serde_json::Value;
use strut_io::ros2::{MappingOverrides, Ros2Mapping, Ros2Options, Stamping, read_ros2};
use strut_io::{Event, Input, IoError, ReadOptions};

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
