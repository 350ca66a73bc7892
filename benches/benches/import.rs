//! Throughput of the other recordings' readers (issue 18):
//!
//! - `ros2/read`: `strut_io::ros2::read_ros2` of a ROS 2 bag (one MCAP file, zstd chunks as
//!   `ros2 bag record -s mcap` writes by default), 10 s of a 10 kHz `sensor_msgs/msg/Imu` topic
//!   and a 1 kHz `sensor_msgs/msg/JointState` topic, into a run, in accelerometer samples/s;
//! - `ros2/read_fuse`: the same bag through `strut fuse`'s streaming pass
//!   (`fuse_input_with_progress`: read into memory, fuse, write the estimates in blocks,
//!   `estimate_every = 10`), in accelerometer samples/s;
//! - `csv/import`: `strut_io::csv_import::import_csv` of a DAQ CSV (`time,accel,position`,
//!   10 kHz, the position in every 10th row), 200 k rows, in rows/s.
//!
//! The inputs are written once, in a temporary folder, before the timing: the bag with the
//! `mcap` crate and CDR messages serialised by the `cdr` crate from bench-local serde structs
//! (the reader's own structs only deserialise). Run: `cargo bench -p strut-benches --bench
//! import`.
#![allow(missing_docs)]

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use serde::Serialize;
use strut_io::Input;
use strut_io::csv_import::{CsvImport, import_csv};
use strut_io::pipeline::{PipelineOptions, fuse_input_with_progress};
use strut_io::ros2::{Ros2Mapping, Ros2Options, read_ros2};
use strut_kf::strut::fusion::FusionConfig;

const IMU_HZ: u64 = 10_000;
const JOINT_HZ: u64 = 1_000;
const DURATION_S: u64 = 10;
const CSV_ROWS: u64 = 200_000;

struct TempDir(PathBuf);

impl TempDir {
    fn new() -> Self {
        let p = std::env::temp_dir().join(format!("strut-bench-import-{}", std::process::id()));
        std::fs::create_dir_all(&p).expect("temporary folder");
        TempDir(p)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

#[derive(Serialize)]
struct Time {
    sec: i32,
    nanosec: u32,
}
#[derive(Serialize)]
struct Header {
    stamp: Time,
    frame_id: String,
}
#[derive(Serialize)]
struct V3 {
    x: f64,
    y: f64,
    z: f64,
}
#[derive(Serialize)]
struct Quat {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}
#[derive(Serialize)]
struct Imu {
    header: Header,
    orientation: Quat,
    orientation_covariance: [f64; 9],
    angular_velocity: V3,
    angular_velocity_covariance: [f64; 9],
    linear_acceleration: V3,
    linear_acceleration_covariance: [f64; 9],
}
#[derive(Serialize)]
struct JointState {
    header: Header,
    name: Vec<String>,
    position: Vec<f64>,
    velocity: Vec<f64>,
    effort: Vec<f64>,
}

const HEADER_DEPS: &str = "================================================================================\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n================================================================================\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";

fn header(t_ns: u64) -> Header {
    Header {
        stamp: Time {
            sec: (t_ns / 1_000_000_000) as i32,
            nanosec: (t_ns % 1_000_000_000) as u32,
        },
        frame_id: "imu".into(),
    }
}

fn write_bag(path: &Path) -> u64 {
    let file = std::io::BufWriter::new(std::fs::File::create(path).expect("bag"));
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .compression(Some(mcap::Compression::Zstd))
        .create(file)
        .expect("writer");
    let imu_def = format!(
        "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\ngeometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\ngeometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance\n{HEADER_DEPS}"
    );
    let js_def = format!(
        "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n{HEADER_DEPS}"
    );
    let s_imu = w
        .add_schema("sensor_msgs/msg/Imu", "ros2msg", imu_def.as_bytes())
        .expect("schema");
    let s_js = w
        .add_schema("sensor_msgs/msg/JointState", "ros2msg", js_def.as_bytes())
        .expect("schema");
    let c_imu = w
        .add_channel(s_imu, "/imu", "cdr", &BTreeMap::new())
        .expect("channel");
    let c_js = w
        .add_channel(s_js, "/joint_states", "cdr", &BTreeMap::new())
        .expect("channel");
    let t0 = 1_700_000_000_000_000_000u64;
    let n = IMU_HZ * DURATION_S;
    let every = IMU_HZ / JOINT_HZ;
    for i in 0..n {
        let t = t0 + i * (1_000_000_000 / IMU_HZ);
        let s = i as f64 / IMU_HZ as f64;
        let a =
            -0.005 * 4.0 * std::f64::consts::PI.powi(2) * (2.0 * std::f64::consts::PI * s).sin();
        let msg = Imu {
            header: header(t),
            orientation: Quat {
                x: 0.0,
                y: 0.0,
                z: 0.0,
                w: 1.0,
            },
            orientation_covariance: [0.0; 9],
            angular_velocity: V3 {
                x: 0.0,
                y: 0.0,
                z: 0.0,
            },
            angular_velocity_covariance: [0.0; 9],
            linear_acceleration: V3 {
                x: a + 0.01 * ((i * 7919 % 1000) as f64 / 500.0 - 1.0),
                y: 0.0,
                z: 9.80665,
            },
            linear_acceleration_covariance: [0.0; 9],
        };
        let data = cdr::serialize::<_, _, cdr::CdrLe>(&msg, cdr::Infinite).expect("cdr");
        let h = mcap::records::MessageHeader {
            channel_id: c_imu,
            sequence: i as u32,
            log_time: t,
            publish_time: t,
        };
        w.write_to_known_channel(&h, &data).expect("message");
        if i % every == 0 {
            let p = 0.005 * (2.0 * std::f64::consts::PI * s).sin();
            let js = JointState {
                header: header(t),
                name: vec!["strut1".into()],
                position: vec![(p / 3.33e-6).round() * 3.33e-6],
                velocity: vec![],
                effort: vec![],
            };
            let data = cdr::serialize::<_, _, cdr::CdrLe>(&js, cdr::Infinite).expect("cdr");
            let h = mcap::records::MessageHeader {
                channel_id: c_js,
                sequence: (i / every) as u32,
                log_time: t,
                publish_time: t,
            };
            w.write_to_known_channel(&h, &data).expect("message");
        }
    }
    w.finish().expect("finish");
    n
}

fn write_csv(path: &Path) {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).expect("csv"));
    writeln!(f, "time,accel,position").expect("write");
    for i in 0..CSV_ROWS {
        let t = i as f64 * 1e-4;
        let a = (t * std::f64::consts::TAU).sin() * 0.2;
        if i % 10 == 0 {
            writeln!(
                f,
                "{t:.4},{a:.6},{:.7}",
                0.001 * (t * std::f64::consts::TAU).sin()
            )
            .expect("write");
        } else {
            writeln!(f, "{t:.4},{a:.6},").expect("write");
        }
    }
}

fn mapping() -> Ros2Mapping {
    serde_json::from_str(
        r#"{"accel": {"topic": "/imu", "axis": "x"},
            "encoder": {"topic": "/joint_states", "joint": "strut1"}}"#,
    )
    .expect("mapping")
}

fn import(c: &mut Criterion) {
    let dir = TempDir::new();
    let bag = dir.0.join("bag.mcap");
    let n = write_bag(&bag);
    let out = dir.0.join("out.mcap");
    let m = mapping();
    let mut g = c.benchmark_group("import");
    g.throughput(Throughput::Elements(n));
    g.bench_function(BenchmarkId::new("ros2", "read"), |b| {
        b.iter(|| {
            let r = read_ros2(&bag, &m, &Ros2Options::default()).expect("read");
            assert_eq!(r.run.accel.len() as u64, n);
            r.run.encoder.len()
        });
    });
    let mut opts = PipelineOptions::new("strut", FusionConfig::paper(), 20_000_000);
    opts.estimate_every = 10;
    g.bench_function(BenchmarkId::new("ros2", "read_fuse"), |b| {
        b.iter(|| {
            let input = Input::open(&bag, Some(m.clone()), Ros2Options::default()).expect("open");
            let r = fuse_input_with_progress(&input, &out, &opts, &mut |_| {}).expect("fuse");
            assert_eq!(r.accel, n);
            r.messages
        });
    });
    let csv = dir.0.join("daq.csv");
    write_csv(&csv);
    let mut o = CsvImport::new(&csv);
    o.position_column = Some("position".into());
    g.throughput(Throughput::Elements(CSV_ROWS));
    g.bench_function(BenchmarkId::new("csv", "import"), |b| {
        b.iter(|| {
            let r = import_csv(&o, &out).expect("import");
            assert_eq!(r.rows, CSV_ROWS);
            r.messages
        });
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(5));
    targets = import
}
criterion_main!(benches);
