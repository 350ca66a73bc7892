//! Bad input: each case gives a clear error naming file/topic/sequence, never a panic, and
//! nothing intact is lost.

// Exact float comparisons are the point of these tests.
#![allow(clippy::float_cmp, clippy::too_many_lines)]

mod common;

use common::{assert_runs_bit_identical, make_run};
use strut_io::{
    AccelLayout, AccelSample, Compression, DuplicatePolicy, IoError, ReadOptions, RunWriter,
    WriterOptions, events, inspect, read_recording, read_run, read_run_with, write_run,
};
use strut_kf::strut::run::Run;

fn tmp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("strut-io-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Writes raw messages `(topic, schema name, log_time, json)` with the mcap crate itself.
fn raw_file(name: &str, msgs: &[(&str, &str, u64, &str)]) -> std::path::PathBuf {
    let path = tmp(name);
    common::raw_mcap(&path, msgs);
    path
}

fn enc(t: u64, p: f64) -> String {
    format!(
        r#"{{"timestamp":{{"sec":{},"nsec":{}}},"position_m":{p:?},"valid":true}}"#,
        t / 1_000_000_000,
        t % 1_000_000_000
    )
}

fn prefix_of(part: &Run, full: &Run) {
    let n = part.accel.len();
    assert_eq!(part.accel.t_ns[..], full.accel.t_ns[..n]);
    assert!(common::same_bits(
        &part.accel.accel_mps2,
        &full.accel.accel_mps2[..n]
    ));
    let m = part.encoder.len();
    assert_eq!(part.encoder.t_ns[..], full.encoder.t_ns[..m]);
    assert!(common::same_bits(
        &part.encoder.position_m,
        &full.encoder.position_m[..m]
    ));
    if let (Some(p), Some(f)) = (&part.truth, &full.truth) {
        let k = p.t_ns.len();
        assert_eq!(p.t_ns[..], f.t_ns[..k]);
    }
}

#[test]
fn truncated_files_error_strictly_and_give_their_intact_part_when_allowed() {
    let run = make_run("strut", 3000, 1000, 5);
    for (compression, layout) in [
        (Compression::Zstd, AccelLayout::Samples),
        (
            Compression::Lz4,
            AccelLayout::Blocks {
                block_len: 100,
                plot_decimation: 10,
            },
        ),
        (Compression::None, AccelLayout::Samples),
    ] {
        let full_path = tmp(&format!("full-{compression:?}.mcap"));
        let mut opts = WriterOptions::with_compression(compression).accel_layout(layout);
        opts.chunk_size = 16 * 1024; // many chunks in a small file
        write_run(&full_path, &run, &opts).unwrap();
        let bytes = std::fs::read(&full_path).unwrap();
        let cut_path = tmp(&format!("cut-{compression:?}.mcap"));
        let mut cuts: Vec<usize> = (1..bytes.len()).step_by(bytes.len() / 97 + 1).collect();
        cuts.extend([
            1,
            7,
            8,
            9,
            20,
            100,
            bytes.len() - 1,
            bytes.len() - 8,
            bytes.len() - 9,
        ]);
        cuts.sort_unstable();
        let mut last_count = 0;
        for cut in cuts {
            std::fs::write(&cut_path, &bytes[..cut]).unwrap();
            let strict = read_run(&cut_path, "strut").unwrap_err();
            let msg = strict.to_string();
            assert!(msg.contains(cut_path.to_str().unwrap()), "{msg}");
            match &strict {
                IoError::Truncated { at, .. } => {
                    assert!(msg.contains("truncated"), "{msg}");
                    assert!(at.bytes_read <= cut as u64);
                }
                // Cut before the first channel/metadata: nothing of a strut is there.
                IoError::NoStrut { .. } | IoError::StrutNotFound { .. } => {}
                // Shorter than the 8-byte magic: not an MCAP file at all.
                IoError::Mcap { .. } if cut < 8 => {
                    assert!(msg.contains("not an MCAP file"), "{msg}");
                }
                e => panic!("cut at {cut}: unexpected {e:?}"),
            }
            match read_run_with(&cut_path, "strut", &ReadOptions::allow_truncated()) {
                Ok((part, note)) => {
                    assert!(note.is_some(), "cut at {cut} reported no truncation");
                    prefix_of(&part, &run);
                    let count = part.accel.len() + part.encoder.len();
                    assert!(
                        count >= last_count,
                        "cut at {cut} recovered less than a shorter cut"
                    );
                    last_count = count;
                }
                Err(IoError::NoStrut { .. } | IoError::StrutNotFound { .. }) => assert!(cut < 4096),
                Err(IoError::Mcap { .. }) if cut < 8 => {}
                Err(e) => panic!("cut at {cut}: {e}"),
            }
            // inspect never panics and says what it saw.
            if let Ok(info) = inspect(&cut_path) {
                assert!(!info.complete());
            }
            // The merged iterator yields the intact events, then stops (allowed) or errors.
            if let Ok(ev) = events(&cut_path, "strut", &ReadOptions::allow_truncated()) {
                let mut prev = 0;
                for e in ev {
                    let t = match e {
                        Ok(e) => e.t_ns(),
                        Err(IoError::Mcap { .. }) if cut < 8 => break,
                        Err(e) => panic!("cut at {cut}: {e}"),
                    };
                    assert!(t >= prev);
                    prev = t;
                }
            }
        }
        // Most of the file is recovered from a cut near the end.
        assert!(
            last_count * 10 >= (run.accel.len() + run.encoder.len()) * 9,
            "{compression:?}: {last_count}"
        );
        assert_runs_bit_identical(&run, &read_run(&full_path, "strut").unwrap());
    }
}

#[test]
fn foreign_mcap_lists_its_topics() {
    let path = raw_file(
        "foreign.mcap",
        &[
            ("/camera/image", "sensor_msgs/Image", 1, "{}"),
            ("/imu", "foo.Imu", 2, "{}"),
        ],
    );
    let err = read_run(&path, "strut").unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, IoError::NoStrut { .. }), "{err:?}");
    assert!(
        msg.contains("/camera/image (sensor_msgs/Image)") && msg.contains("/imu (foo.Imu)"),
        "{msg}"
    );
    let info = inspect(&path).unwrap();
    assert!(info.struts.is_empty());
    assert_eq!(info.topics.len(), 2);
}

#[test]
fn missing_strut_lists_the_available_ones() {
    let path = tmp("legs.mcap");
    strut_io::write_runs(
        &path,
        &[make_run("leg1", 10, 1000, 1), make_run("leg2", 10, 1000, 2)],
        &WriterOptions::default(),
    )
    .unwrap();
    let err = read_run(&path, "strut").unwrap_err();
    assert!(err.to_string().contains("leg1, leg2"), "{err}");
    assert!(
        events(&path, "leg9", &ReadOptions::default())
            .unwrap()
            .next()
            .unwrap()
            .is_err()
    );
}

#[test]
fn a_message_that_does_not_match_its_schema_names_topic_and_sequence() {
    let good = enc(1_000, 0.5);
    let path = raw_file(
        "mismatch.mcap",
        &[
            ("/strut/encoder", "strut_kf.EncoderSample", 1_000, &good),
            (
                "/strut/encoder",
                "strut_kf.EncoderSample",
                2_000,
                r#"{"timestamp":{"sec":0,"nsec":2000},"position_m":"oops","valid":true}"#,
            ),
        ],
    );
    let err = read_run(&path, "strut").unwrap_err();
    let msg = err.to_string();
    assert!(
        matches!(err, IoError::Decode { sequence: 1, .. }),
        "{err:?}"
    );
    assert!(
        msg.contains("/strut/encoder")
            && msg.contains("sequence 1")
            && msg.contains("mismatch.mcap"),
        "{msg}"
    );
    // Missing field, and timestamp ≠ log_time.
    let path = raw_file(
        "missing.mcap",
        &[(
            "/strut/encoder",
            "strut_kf.EncoderSample",
            5,
            r#"{"timestamp":{"sec":0,"nsec":5},"valid":true}"#,
        )],
    );
    assert!(
        read_run(&path, "strut")
            .unwrap_err()
            .to_string()
            .contains("position_m")
    );
    let path = raw_file(
        "stamp.mcap",
        &[("/strut/encoder", "strut_kf.EncoderSample", 6, &enc(7, 0.0))],
    );
    assert!(
        read_run(&path, "strut")
            .unwrap_err()
            .to_string()
            .contains("differs from log_time")
    );
    // A strut topic with a foreign schema.
    let path = raw_file(
        "wrongschema.mcap",
        &[("/strut/accel", "sensor_msgs/Imu", 1, "{}")],
    );
    let err = read_run(&path, "strut").unwrap_err();
    assert!(
        matches!(err, IoError::Schema { .. }) && err.to_string().contains("strut_kf.AccelSample"),
        "{err}"
    );
    // inspect counts it instead of failing.
    let info = inspect(tmp("mismatch.mcap")).unwrap();
    assert_eq!(info.topic("/strut/encoder").unwrap().decode_errors, 1);
}

#[test]
fn time_going_backwards_is_an_error_duplicates_follow_the_policy() {
    let (a, b, c) = (enc(3_000, 0.1), enc(2_000, 0.2), enc(3_000, 0.3));
    let back = raw_file(
        "back.mcap",
        &[
            ("/strut/encoder", "strut_kf.EncoderSample", 3_000, &a),
            ("/strut/encoder", "strut_kf.EncoderSample", 2_000, &b),
        ],
    );
    let err = read_run(&back, "strut").unwrap_err();
    assert!(
        matches!(
            err,
            IoError::TimeWentBack {
                sequence: 1,
                previous_ns: 3_000,
                t_ns: 2_000,
                ..
            }
        ),
        "{err:?}"
    );
    assert!(
        err.to_string().contains("/strut/encoder sequence 1"),
        "{err}"
    );
    // The merged iterator yields the intact event first, then the error.
    let mut ev = events(&back, "strut", &ReadOptions::default()).unwrap();
    assert_eq!(ev.next().unwrap().unwrap().t_ns(), 3_000);
    assert!(ev.next().unwrap().is_err());
    assert!(ev.next().is_none());

    let dup = raw_file(
        "dup.mcap",
        &[
            ("/strut/encoder", "strut_kf.EncoderSample", 3_000, &a),
            ("/strut/encoder", "strut_kf.EncoderSample", 3_000, &c),
        ],
    );
    let run = read_run(&dup, "strut").unwrap();
    assert_eq!(run.encoder.position_m, [0.1, 0.3]);
    let err = read_run_with(
        &dup,
        "strut",
        &ReadOptions::default().duplicates(DuplicatePolicy::Reject),
    )
    .unwrap_err();
    assert!(
        matches!(
            err,
            IoError::DuplicateTime {
                sequence: 1,
                t_ns: 3_000,
                ..
            }
        ),
        "{err:?}"
    );
    assert_eq!(
        inspect(&dup)
            .unwrap()
            .topic("/strut/encoder")
            .unwrap()
            .duplicates,
        1
    );
    // The writer refuses time going backwards, and says where.
    let mut w = RunWriter::create(tmp("wback.mcap"), &WriterOptions::default()).unwrap();
    w.add_strut("strut").unwrap();
    w.write_accel("strut", 10, &AccelSample::default()).unwrap();
    let err = w
        .write_accel("strut", 5, &AccelSample::default())
        .unwrap_err();
    assert!(
        err.to_string()
            .contains("/strut/accel: time went backwards from 10 ns to 5 ns"),
        "{err}"
    );
}

#[test]
fn empty_directory_missing_and_garbage_paths() {
    let empty = tmp("empty.mcap");
    std::fs::write(&empty, b"").unwrap();
    assert!(matches!(
        read_run(&empty, "strut"),
        Err(IoError::Empty { .. })
    ));
    assert!(matches!(inspect(&empty), Err(IoError::Empty { .. })));
    let dir = std::env::temp_dir();
    let err = read_run(&dir, "strut").unwrap_err();
    assert!(
        matches!(err, IoError::NotAFile { .. }) && err.to_string().contains("not a regular file"),
        "{err}"
    );
    let missing = tmp("does-not-exist.mcap");
    let err = read_run(&missing, "strut").unwrap_err();
    assert!(
        matches!(err, IoError::Open { .. }) && err.to_string().contains("does-not-exist.mcap"),
        "{err}"
    );
    let garbage = tmp("garbage.mcap");
    std::fs::write(&garbage, b"this is not an mcap file at all").unwrap();
    let err = read_run(&garbage, "strut").unwrap_err();
    assert!(matches!(err, IoError::Mcap { .. }), "{err:?}");
    assert!(inspect(&garbage).is_err());
    // The writer cannot create a file in a missing directory.
    assert!(matches!(
        RunWriter::create(tmp("no/such/dir.mcap"), &WriterOptions::default()),
        Err(IoError::Open { .. })
    ));
}

#[test]
fn ambiguous_accel_topics_are_refused() {
    let sample = r#"{"timestamp":{"sec":0,"nsec":1},"accel_mps2":1.0,"valid":true}"#;
    let block =
        r#"{"timestamp":{"sec":0,"nsec":1},"period_ns":10,"accel_mps2":[1.0],"valid":[true]}"#;
    let path = raw_file(
        "ambiguous.mcap",
        &[
            ("/strut/accel", "strut_kf.AccelSample", 1, sample),
            ("/strut/accel_block", "strut_kf.AccelBlock", 1, block),
        ],
    );
    assert!(matches!(
        read_run(&path, "strut"),
        Err(IoError::AmbiguousAccel { .. })
    ));
    // A block alone is read (a foreign writer need not add the plotting topic).
    let path = raw_file(
        "block-only.mcap",
        &[("/strut/accel_block", "strut_kf.AccelBlock", 1, block)],
    );
    assert_eq!(read_run(&path, "strut").unwrap().accel.t_ns, [1]);
}

#[test]
fn writer_misuse_is_reported() {
    let path = tmp("misuse.mcap");
    let mut w = RunWriter::create(&path, &WriterOptions::default()).unwrap();
    assert!(w.add_strut("bad/name").is_err());
    assert!(w.add_strut("").is_err());
    w.add_strut("a").unwrap();
    assert!(w.add_strut("a").is_err());
    assert!(w.set_metadata("strut_kf.format_version", "9").is_err());
    w.set_metadata("k", "v").unwrap();
    assert!(w.set_metadata("k", "w").is_err());
    assert!(
        w.write_accel("nope", 0, &AccelSample::default())
            .unwrap_err()
            .to_string()
            .contains("unknown strut")
    );
    w.write_accel("a", 0, &AccelSample::default()).unwrap();
    assert!(w.add_strut("b").is_err());
    assert!(
        w.write_accel(
            "a",
            1,
            &AccelSample {
                cross_y_mps2: Some(0.0),
                ..Default::default()
            }
        )
        .is_err()
    );
    w.finish().unwrap();
    let rec = read_recording(&path, None, &ReadOptions::default()).unwrap();
    assert_eq!(rec.runs[0].metadata, [("k".to_owned(), "v".to_owned())]);
}

#[test]
fn a_file_shorter_than_the_mcap_magic_is_not_an_mcap_file_not_a_truncated_one() {
    for (name, bytes) in [
        ("three.bin", &b"abc"[..]),
        ("seven.bin", &b"\x89MCAP0\r"[..]),
    ] {
        let path = tmp(name);
        std::fs::write(&path, bytes).unwrap();
        for opts in [ReadOptions::default(), ReadOptions::allow_truncated()] {
            let e = strut_io::read_run_with(&path, "strut", &opts).unwrap_err();
            assert!(matches!(e, IoError::Mcap { .. }), "{name}: {e:?}");
            assert!(e.to_string().contains("not an MCAP file"), "{name}: {e}");
        }
    }
    // With the whole magic and then a cut, the file is an MCAP file that was truncated.
    let path = tmp("cut-after-magic.mcap");
    std::fs::write(&path, b"\x89MCAP0\r\nxx").unwrap();
    let e = strut_io::read_run(&path, "strut").unwrap_err();
    assert!(matches!(e, IoError::Truncated { .. }), "{e:?}");
}
