//! The `strut` binary end to end: every command's help, the simulate → fuse round trip, the
//! JSON report, the demo's files, and each kind of bad input with its message and exit code.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

mod common;
use common::{code, dir, fails, s, strut, text};

fn simulated(d: &Path) -> PathBuf {
    let run = d.join("run.mcap");
    let o = strut(&["simulate", "--seed", "3", "-o", s(&run)]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    run
}

/// One channel of a hand-made MCAP: topic, schema name, schema, `(log_time, json)` messages.
type Channel<'a> = (&'a str, &'a str, &'a str, Vec<(u64, String)>);

/// A hand-made MCAP: `(topic, schema name, schema, [(log_time, json)])` per channel, written
/// channel after channel in the order given.
fn raw_mcap(path: &Path, channels: &[Channel<'_>]) {
    let f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = mcap::WriteOptions::new().create(f).unwrap();
    let mut msgs = Vec::new();
    for (topic, schema_name, schema, m) in channels {
        let sid = w
            .add_schema(schema_name, "jsonschema", schema.as_bytes())
            .unwrap();
        let cid = w.add_channel(sid, topic, "json", &BTreeMap::new()).unwrap();
        for (seq, (t, body)) in m.iter().enumerate() {
            msgs.push((*t, cid, seq as u32, body.clone()));
        }
    }
    // File order = the order given (a test of time going backwards needs it).
    for (t, cid, seq, body) in msgs {
        let h = mcap::records::MessageHeader {
            channel_id: cid,
            sequence: seq,
            log_time: t,
            publish_time: t,
        };
        w.write_to_known_channel(&h, body.as_bytes()).unwrap();
    }
    w.finish().unwrap();
}

fn accel_msg(t: u64, a: f64) -> (u64, String) {
    (
        t,
        format!(
            r#"{{"timestamp":{{"sec":{},"nsec":{}}},"accel_mps2":{a:?},"valid":true}}"#,
            t / 1_000_000_000,
            t % 1_000_000_000
        ),
    )
}

fn encoder_msg(t: u64, p: f64) -> (u64, String) {
    (
        t,
        format!(
            r#"{{"timestamp":{{"sec":{},"nsec":{}}},"position_m":{p:?},"valid":true}}"#,
            t / 1_000_000_000,
            t % 1_000_000_000
        ),
    )
}

fn strut_channels(accel: Vec<(u64, String)>, encoder: Vec<(u64, String)>) -> Vec<Channel<'static>> {
    use strut_io::TopicKind;
    vec![
        (
            "/strut/accel",
            TopicKind::Accel.schema_name(),
            TopicKind::Accel.schema(),
            accel,
        ),
        (
            "/strut/encoder",
            TopicKind::Encoder.schema_name(),
            TopicKind::Encoder.schema(),
            encoder,
        ),
    ]
}

const MS: u64 = 1_000_000;

#[test]
fn help_works_for_every_command() {
    let o = strut(&["--help"]);
    assert_eq!(code(&o), 0);
    let (out, _) = text(&o);
    for c in [
        "simulate",
        "fuse",
        "calibrate",
        "allan",
        "info",
        "demo",
        "eval-family",
        "EXIT CODES",
        "3  the input file was truncated",
    ] {
        assert!(out.contains(c), "--help lacks {c}:\n{out}");
    }
    for c in [
        "simulate",
        "fuse",
        "calibrate",
        "allan",
        "info",
        "demo",
        "eval-family",
    ] {
        let o = strut(&[c, "--help"]);
        assert_eq!(code(&o), 0, "{c} --help: {:?}", text(&o));
        assert!(text(&o).0.contains("Usage: strut"), "{c}");
    }
    // The family evaluation states its measured budget.
    assert!(
        text(&strut(&["eval-family", "--help"]))
            .0
            .contains("BUDGET: 30 machines")
    );
    fails(&strut(&["frobnicate"]), 2, &["frobnicate"]);
}

#[test]
fn simulate_fuse_round_trip_and_json_report() {
    let d = dir("roundtrip");
    let run = simulated(&d);
    let out = d.join("fused.mcap");
    let o = strut(&["fuse", s(&run), "-o", s(&out), "--json"]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    let v: serde_json::Value = serde_json::from_str(text(&o).0.trim()).expect("one JSON object");
    for k in [
        "input",
        "output",
        "strut",
        "config",
        "samples",
        "counters",
        "nis_mean",
        "accuracy",
        "truncated",
    ] {
        assert!(v.get(k).is_some(), "missing {k}: {v}");
    }
    let pos = &v["accuracy"]["position_mm"];
    assert!(pos["std"].as_f64().unwrap() < 1.0, "{pos}");
    assert!(v["accuracy"]["velocity_mmps"]["rms"].is_number());
    assert!(v["counters"]["fixes"].as_u64().unwrap() > 100);
    // The output holds the input's streams plus one estimate per accelerometer sample.
    let input = strut_io::read_run(&run, "strut").unwrap();
    let fused = strut_io::read_run(&out, "strut").unwrap();
    assert_eq!(
        fused,
        Run {
            metadata: fused.metadata.clone(),
            ..input.clone()
        }
    );
    let est = strut_io::read_estimates(&out, "strut").unwrap();
    assert_eq!(est.len(), input.accel.len());
    assert_eq!(
        v["samples"]["accel"].as_u64().unwrap() as usize,
        input.accel.len()
    );
    assert!(est.iter().any(|(_, e)| e.flags.iter().any(|f| f == "fix")));
    // The streaming accuracy equals the batch metric on the written estimates.
    let r = input.reference.as_ref().unwrap();
    let t: Vec<u64> = est.iter().map(|e| e.0).collect();
    let p: Vec<f64> = est.iter().map(|e| e.1.position_m).collect();
    let batch = strut_kf::strut::metrics::compare_to_reference(
        &t,
        &p,
        &r.t_ns,
        &r.position_m,
        Some(&r.valid),
        strut_eval::REFERENCE_MAX_GAP_NS,
    )
    .unwrap();
    assert!((pos["std"].as_f64().unwrap() - batch.std * 1e3).abs() < 1e-9);
    assert_eq!(pos["n"].as_u64().unwrap() as usize, batch.n);
    // Smoothed, and human-readable.
    let o = strut(&["fuse", s(&run), "-o", s(&d.join("smooth.mcap")), "--smooth"]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    assert!(text(&o).0.contains("position vs reference (mm)"));
    // Never over the input.
    fails(
        &strut(&["fuse", s(&run), "-o", s(&run)]),
        2,
        &["overwrite the input"],
    );
    assert_eq!(strut_io::read_run(&run, "strut").unwrap(), input);
}

use strut_kf::strut::run::Run;

#[test]
fn calibrate_writes_a_config_that_fuse_reads() {
    let d = dir("calibrate");
    let st = d.join("static.mcap");
    let o = strut(&["simulate", "--static-s", "60", "-o", s(&st)]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    let cfg = d.join("config.json");
    let o = strut(&["calibrate", s(&st), "-o", s(&cfg)]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    let file = strut_io::config::read_config_file(&cfg).unwrap();
    assert!(file.accel_offset_mps2.is_some());
    let o = strut(&["allan", s(&st), "--json"]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    let v: serde_json::Value = serde_json::from_str(text(&o).0.trim()).unwrap();
    assert!(v["points"].as_array().unwrap().len() > 5);
    assert!(v["terms"]["velocity_random_walk"]["value"].is_number());
    let run = simulated(&d);
    let o = strut(&[
        "fuse",
        s(&run),
        "-o",
        s(&d.join("f.mcap")),
        "--config",
        s(&cfg),
    ]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    assert!(text(&o).0.contains("pre-correction"));
}

#[test]
fn allan_and_calibrate_take_the_files_only_strut() {
    // As `strut fuse` and `strut tune` do: a file with one strut needs no `--strut` (before
    // 1d88c7c both commands assumed `strut` and failed on `leg3`).
    let d = dir("only-strut");
    let st = d.join("static.mcap");
    let o = strut(&["simulate", "--static-s", "20", "-o", s(&st)]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    let mut run = strut_io::read_run(&st, "strut").unwrap();
    run.strut = "leg3".into();
    let leg = d.join("leg3.mcap");
    strut_io::write_run(&leg, &run, &strut_io::WriterOptions::default()).unwrap();
    let (rep, _) = json_ok(&["calibrate", s(&leg), "--json"]);
    assert_eq!(rep["strut"], "leg3");
    let (rep, _) = json_ok(&["allan", s(&leg), "--json"]);
    assert_eq!(rep["strut"], "leg3");
    // Naming another strut still fails, with the struts the file has.
    fails(
        &strut(&["allan", s(&leg), "--strut", "leg9"]),
        1,
        &["leg9", "leg3"],
    );
}

#[test]
fn demo_writes_its_files() {
    let d = dir("demo");
    let o = strut(&["demo", "--seeds", "3", "--out", s(&d)]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    let (out, _) = text(&o);
    assert!(out.contains("| KF paper, raw | 0.15 |"), "{out}");
    for f in [
        "table.md",
        "table.json",
        "fig6.csv",
        "fig6.svg",
        "fig7.csv",
        "fig7.svg",
        "family.md",
    ] {
        let p = d.join(f);
        assert!(std::fs::metadata(&p).is_ok_and(|m| m.len() > 100), "{f}");
        assert!(out.contains(f), "not reported: {f}");
    }
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("table.json")).unwrap()).unwrap();
    assert_eq!(v["rows"].as_array().unwrap().len(), 7);
    let fig6 = std::fs::read_to_string(d.join("fig6.csv")).unwrap();
    assert!(
        fig6.starts_with(
            "t_s,laser_reference_mm,raw_inertial_mm,kf_paper_raw_mm,best_forward_mm\n"
        )
    );
    assert!(
        std::fs::read_to_string(d.join("fig7.svg"))
            .unwrap()
            .contains("<svg")
    );
}

#[test]
fn truncated_file_uses_the_intact_part_and_says_where() {
    let d = dir("truncated");
    let run = simulated(&d);
    let bytes = std::fs::read(&run).unwrap();
    let cut = d.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 3 / 5 + 7]).unwrap();
    let out = d.join("out.mcap");
    let o = strut(&["fuse", s(&cut), "-o", s(&out)]);
    fails(&o, 3, &["truncated", "bytes", "--allow-truncated"]);
    let est = strut_io::read_estimates(&out, "strut").unwrap();
    assert!(est.len() > 1000, "{}", est.len());
    let o = strut(&["fuse", s(&cut), "-o", s(&out), "--allow-truncated"]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    assert!(text(&o).1.contains("truncated"));
    // Whole-run paths and info say the same.
    fails(
        &strut(&["fuse", s(&cut), "-o", s(&out), "--smooth"]),
        3,
        &["truncated"],
    );
    fails(&strut(&["info", s(&cut)]), 3, &["truncated"]);
    assert!(text(&strut(&["info", s(&cut)])).0.contains("/strut/accel"));
}

#[test]
fn foreign_mcap_lists_what_it_has() {
    let d = dir("foreign");
    let f = d.join("foreign.mcap");
    raw_mcap(
        &f,
        &[(
            "/camera/image",
            "sensor_msgs/Image",
            "{}",
            vec![(0, "{}".into())],
        )],
    );
    fails(
        &strut(&["fuse", s(&f), "-o", s(&d.join("o.mcap"))]),
        1,
        &["/camera/image"],
    );
    let o = strut(&["info", s(&f)]);
    assert_eq!(code(&o), 0);
    assert!(text(&o).0.contains("not a strut-kf run"));
}

#[test]
fn message_not_matching_its_schema() {
    let d = dir("schema");
    let f = d.join("bad.mcap");
    let mut accel: Vec<_> = (0..10).map(|k| accel_msg(k * MS, 0.0)).collect();
    accel.push((
        10 * MS,
        r#"{"timestamp":{"sec":0,"nsec":10000000},"accel":"x"}"#.into(),
    ));
    let enc = (0..11).map(|k| encoder_msg(k * MS, 0.1)).collect();
    raw_mcap(&f, &strut_channels(accel, enc));
    let out = d.join("o.mcap");
    fails(
        &strut(&["fuse", s(&f), "-o", s(&out)]),
        1,
        &[
            "/strut/accel",
            "sequence 10",
            "does not match its schema",
            "were fused and written",
        ],
    );
    // Nothing intact lost: the samples before the bad message are in the output.
    assert!(strut_io::read_estimates(&out, "strut").unwrap().len() >= 9);
}

#[test]
fn time_going_backwards() {
    let d = dir("backwards");
    let f = d.join("back.mcap");
    let accel = vec![
        accel_msg(0, 0.0),
        accel_msg(2 * MS, 0.0),
        accel_msg(MS, 0.0),
    ];
    raw_mcap(&f, &strut_channels(accel, vec![encoder_msg(0, 0.1)]));
    fails(
        &strut(&["fuse", s(&f), "-o", s(&d.join("o.mcap"))]),
        1,
        &["/strut/accel", "time went backwards"],
    );
}

#[test]
fn duplicate_timestamps_are_kept_and_reported() {
    let d = dir("dup");
    let f = d.join("dup.mcap");
    let mut accel: Vec<_> = (0..20).map(|k| accel_msg(k * MS, 0.0)).collect();
    accel.insert(5, accel_msg(4 * MS, 0.0));
    let enc = (0..20).map(|k| encoder_msg(k * MS, 0.1)).collect();
    raw_mcap(&f, &strut_channels(accel, enc));
    let o = strut(&["fuse", s(&f), "-o", s(&d.join("o.mcap"))]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    assert!(
        text(&o)
            .0
            .contains("1 accelerometer samples share a timestamp"),
        "{:?}",
        text(&o)
    );
}

#[test]
fn empty_file_directory_and_missing_path() {
    let d = dir("paths");
    let empty = d.join("empty.mcap");
    std::fs::write(&empty, b"").unwrap();
    let out = d.join("o.mcap");
    for cmd in ["fuse", "info", "allan", "calibrate"] {
        let mut args = vec![cmd, s(&empty)];
        if cmd == "fuse" {
            args.extend(["-o", s(&out)]);
        }
        fails(&strut(&args), 1, &["empty.mcap", "empty"]);
        args[1] = s(&d);
        fails(&strut(&args), 1, &["not a regular file"]);
        let missing = d.join("missing.mcap");
        args[1] = s(&missing);
        fails(&strut(&args), 1, &["missing.mcap", "cannot open"]);
    }
}

#[test]
fn unknown_preset_is_a_usage_error() {
    let d = dir("preset");
    fails(
        &strut(&[
            "simulate",
            "--preset",
            "nonesuch",
            "-o",
            s(&d.join("x.mcap")),
        ]),
        2,
        &["nonesuch", "gao2007"],
    );
    fails(&strut(&["demo", "--preset", "nonesuch"]), 2, &["gao2007"]);
}

#[test]
fn bad_config_json() {
    let d = dir("config");
    let run = simulated(&d);
    let cfg = d.join("bad.json");
    std::fs::write(&cfg, "{ \"process_noise\": { \"model\": \"paper\", \"q0_m2ps4\": 0.09 },\n  \"r_encoder\": 1e-12 }").unwrap();
    fails(
        &strut(&[
            "fuse",
            s(&run),
            "-o",
            s(&d.join("o.mcap")),
            "--config",
            s(&cfg),
        ]),
        1,
        &["bad.json", "line 2", "r_encoder"],
    );
    std::fs::write(&cfg, "not json").unwrap();
    fails(
        &strut(&[
            "fuse",
            s(&run),
            "-o",
            s(&d.join("o.mcap")),
            "--config",
            s(&cfg),
        ]),
        1,
        &["bad.json", "not a valid fusion configuration"],
    );
}

#[test]
fn estimate_blocks_hold_the_same_estimates_as_one_estimate_messages() {
    let d = dir("estblocks");
    let run = d.join("bench.mcap");
    let o = strut(&["bench-gen", "--duration-s", "2", "-o", s(&run)]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    for every in ["1", "10"] {
        let blocks = d.join(format!("blocks{every}.mcap"));
        let samples = d.join(format!("samples{every}.mcap"));
        let o = strut(&["fuse", s(&run), "-o", s(&blocks), "--estimate-every", every]);
        assert_eq!(code(&o), 0, "{:?}", text(&o));
        let o = strut(&[
            "fuse",
            s(&run),
            "-o",
            s(&samples),
            "--estimate-every",
            every,
            "--estimate-block",
            "0",
        ]);
        assert_eq!(code(&o), 0, "{:?}", text(&o));
        let a = strut_io::read_estimates(&blocks, "strut").unwrap();
        let b = strut_io::read_estimates(&samples, "strut").unwrap();
        assert_eq!(a, b, "--estimate-every {every}");
        let n = if every == "1" { 20_000 } else { 2_000 };
        assert!(a.len() >= n, "{} estimates", a.len());
        // 10 kHz: blocks, and a marked ~100 Hz plotting copy.
        let info = strut_io::inspect(&blocks).unwrap();
        let plot = info.topic("/strut/estimate").unwrap();
        assert!(plot.decimated);
        assert!(
            plot.messages >= 200 && plot.messages < 260,
            "{}",
            plot.messages
        );
        assert_eq!(
            info.topic("/strut/estimate_block").unwrap().samples,
            a.len() as u64
        );
        assert!(
            strut_io::inspect(&samples)
                .unwrap()
                .topic("/strut/estimate_block")
                .is_none()
        );
    }
}

#[test]
fn tune_writes_a_configuration_that_fuse_applies_and_best_is_refused() {
    let d = dir("tune");
    let run = simulated(&d);
    let cfg = d.join("machine.json");
    let o = strut(&["tune", s(&run), "-o", s(&cfg), "--json"]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(report["method"], "reference");
    // At least the target (97.5 %); above it only where the filter's own σ covers more and
    // the model-error term is 0 (99.3 % on this run since the alignment at rest).
    let cov = report["coverage_2sigma"].as_f64().unwrap();
    assert!((0.97..=0.995).contains(&cov), "{cov}");
    let text_cfg = std::fs::read_to_string(&cfg).unwrap();
    assert!(text_cfg.contains("\"version\": 5") && text_cfg.contains("\"model_error_m\""));
    let out = d.join("fused.mcap");
    let o = strut(&[
        "fuse",
        s(&run),
        "--config",
        s(&cfg),
        "-o",
        s(&out),
        "--json",
    ]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    let rep: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(rep["config"], s(&cfg));
    // A tuning that did not converge writes nothing without --force.
    let unconverged = d.join("unconverged.json");
    let o = strut(&[
        "tune",
        s(&run),
        "-o",
        s(&unconverged),
        "--max-evaluations",
        "12",
    ]);
    if code(&o) != 0 {
        fails(&o, 1, &["did not converge", "--force"]);
        assert!(!unconverged.exists());
    }
    fails(
        &strut(&["fuse", s(&run), "--config", "best", "-o", s(&out)]),
        2,
        &["auto", "strut tune"],
    );
}

/// A committed test file of strut-io (ROS 2 bags, CSV files).
fn io_data(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../strut-io/tests/data")
        .join(rel)
}

/// The flags that map the ROS 2 fixtures onto a strut.
const ROS_MAP: [&str; 8] = [
    "--accel-topic",
    "/imu",
    "--accel-axis",
    "x",
    "--encoder-topic",
    "/joint_states",
    "--joint",
    "strut1",
];

/// Runs `args`, expects exit 0 and one JSON object on stdout; the object and stderr.
fn json_ok(args: &[&str]) -> (serde_json::Value, String) {
    let o = strut(args);
    let (stdout, err) = text(&o);
    assert_eq!(code(&o), 0, "{stdout}\n{err}");
    (serde_json::from_str(&stdout).unwrap(), err)
}

fn with_map<'a>(args: &[&'a str]) -> Vec<&'a str> {
    let mut v = args.to_vec();
    v.extend_from_slice(&ROS_MAP);
    v
}

#[test]
fn every_reading_command_reads_a_ros2_bag() {
    let d = dir("ros2");
    let bag = io_data("ros2/imu_joint.mcap");
    let rest = io_data("ros2/static.mcap");
    let out = d.join("fused.mcap");
    let (rep, err) = json_ok(&with_map(&[
        "fuse",
        s(&bag),
        "-o",
        s(&out),
        "--config",
        "paper",
        "--json",
        "--reference-topic",
        "/laser",
    ]));
    assert_eq!(rep["samples"]["accel"], 200);
    assert_eq!(rep["samples"]["encoder"], 40);
    assert_eq!(rep["samples"]["reference"], 20);
    assert!(rep["accuracy"]["position_mm"]["n"].as_u64().unwrap() > 100);
    assert!(
        err.contains("10 encoder messages did not carry the joint"),
        "{err}"
    );
    // The smoothed path reads the bag too.
    let o = strut(&with_map(&[
        "fuse",
        s(&bag),
        "-o",
        s(&out),
        "--config",
        "paper",
        "--smooth",
        "--json",
    ]));
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    let o = strut(&with_map(&[
        "tune",
        s(&bag),
        "--max-evaluations",
        "20",
        "--json",
    ]));
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    let cfg = d.join("cal.json");
    let o = strut(&with_map(&["calibrate", s(&rest), "-o", s(&cfg)]));
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    assert!(cfg.exists());
    let (rep, _) = json_ok(&with_map(&["allan", s(&rest), "--json"]));
    assert!(!rep["points"].as_array().unwrap().is_empty());
    let o = strut(&with_map(&["info", s(&io_data("ros2/split_bag"))]));
    let (stdout, _) = text(&o);
    assert_eq!(code(&o), 0, "{stdout}");
    assert!(stdout.contains("split_bag_1.mcap") && stdout.contains("accelerometer: 200 samples"));
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn ros2_bad_input_has_clear_messages() {
    let d = dir("ros2-bad");
    let bag = io_data("ros2/imu_joint.mcap");
    let out = d.join("o.mcap");
    // No mapping: the topics and the flags to map them.
    let o = strut(&["fuse", s(&bag), "-o", s(&out)]);
    fails(
        &o,
        1,
        &["ROS 2 bag", "--accel-topic", "/imu (sensor_msgs/msg/Imu)"],
    );
    // The wrong type on a topic.
    let mut args = with_map(&["allan", s(&bag)]);
    args[3] = "/joint_states";
    fails(
        &strut(&args),
        1,
        &[
            "sensor_msgs/msg/JointState",
            "the decoder expects sensor_msgs/msg/Imu",
        ],
    );
    // A missing joint lists the joints.
    let mut args = with_map(&["allan", s(&bag)]);
    let n = args.len();
    args[n - 1] = "strut7";
    fails(&strut(&args), 1, &["strut7", "base, strut1"]);
    // Stamps going backwards: counted, or an error with --strict.
    let odd = io_data("ros2/odd.mcap");
    let o = strut(&with_map(&["allan", s(&odd)]));
    let (_, err) = text(&o);
    assert_eq!(code(&o), 0, "{err}");
    assert!(err.contains("2 accelerometer samples dropped"), "{err}");
    fails(
        &strut(&with_map(&["allan", s(&odd), "--strict"])),
        1,
        &["/imu", "time went backwards"],
    );
    // A folder that is not a bag.
    fails(&strut(&["info", s(&d)]), 1, &["metadata.yaml"]);
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn import_csv_then_the_commands_read_the_run() {
    let d = dir("import");
    let out = d.join("adxl.mcap");
    let (rep, _) = json_ok(&[
        "import",
        "csv",
        s(&io_data("csv/klipper_adxl345.csv")),
        "-o",
        s(&out),
        "--format",
        "klipper",
        "--accel-column",
        "accel_z",
        "--encoder-csv",
        s(&io_data("csv/encoder_mm.csv")),
        "--position-unit",
        "mm",
        "--json",
    ]);
    assert_eq!(rep["samples"]["accel"], 320);
    assert_eq!(rep["samples"]["encoder"], 50);
    let o = strut(&["allan", s(&out), "--json"]);
    assert_eq!(code(&o), 0, "{:?}", text(&o));
    let o = strut(&["info", s(&out)]);
    let (stdout, _) = text(&o);
    assert!(
        stdout.contains("/strut/accel_block") && stdout.contains("import.accel_unit = mm/s2"),
        "{stdout}"
    );
    // Text where a number belongs: line and column named, the partial output removed.
    let bad = d.join("bad.mcap");
    fails(
        &strut(&[
            "import",
            "csv",
            s(&io_data("csv/daq_text.csv")),
            "-o",
            s(&bad),
        ]),
        1,
        &["line 4, column accel", "\"n/a\"", "was removed"],
    );
    assert!(!bad.exists());
    // The odd DAQ file: counted notes, and --strict refuses its out-of-order row.
    let odd = io_data("csv/daq_odd.csv");
    let o = strut(&[
        "import",
        "csv",
        s(&odd),
        "-o",
        s(&bad),
        "--position-column",
        "Position",
    ]);
    let (_, err) = text(&o);
    assert_eq!(code(&o), 0, "{err}");
    assert!(
        err.contains("2 NaN or infinite") && err.contains("1 rows dropped"),
        "{err}"
    );
    fails(
        &strut(&["import", "csv", s(&odd), "-o", s(&bad), "--strict"]),
        1,
        &["line 15", "went backwards"],
    );
    fails(
        &strut(&[
            "import",
            "csv",
            s(&odd),
            "-o",
            s(&bad),
            "--accel-column",
            "acc",
        ]),
        2,
        &["no column \"acc\"", "time, accel, position"],
    );
    std::fs::remove_dir_all(&d).unwrap();
}
