//! `/S/estimate_block` (schema `strut_kf.StrutEstimateBlock`) and the background writer:
//! estimates round-trip bit for bit through blocks, blocks split where the spacing changes, the
//! decimated `/S/estimate` is marked and never read as estimates, bad blocks are refused, and
//! the background writer writes the very file the direct one does.

// Exact float comparisons are the point of these tests.
#![allow(clippy::float_cmp)]

mod common;

use common::{assert_runs_bit_identical, make_estimates, make_run};
use strut_io::{
    AccelLayout, Compression, EstimateLayout, EstimateSample, IoError, ReadOptions, RunWriter,
    WriterOptions, inspect, read_estimates, read_recording, read_run, write_run_with_estimates,
};

fn tmp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("strut-io-estblk-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

const EST_BLOCKS: EstimateLayout = EstimateLayout::Blocks {
    block_len: 64,
    plot_decimation: 5,
};

fn assert_same_estimates(a: &[(u64, EstimateSample)], b: &[(u64, EstimateSample)]) {
    assert_eq!(a.len(), b.len());
    for ((ta, x), (tb, y)) in a.iter().zip(b) {
        assert_eq!(ta, tb);
        for (p, q) in [
            (x.position_m, y.position_m),
            (x.velocity_mps, y.velocity_mps),
            (x.accel_bias_mps2, y.accel_bias_mps2),
            (x.sigma_position_m, y.sigma_position_m),
            (x.sigma_velocity_mps, y.sigma_velocity_mps),
        ] {
            assert_eq!(p.to_bits(), q.to_bits(), "at {ta} ns");
        }
        assert_eq!(
            x.innovation_m.map(f64::to_bits),
            y.innovation_m.map(f64::to_bits)
        );
        assert_eq!(x.nis.map(f64::to_bits), y.nis.map(f64::to_bits));
        assert_eq!(x.flags, y.flags);
    }
}

#[test]
fn estimates_round_trip_through_blocks_for_every_compression() {
    let run = make_run("strut", 3000, 1000, 7);
    let est = make_estimates(&run);
    for compression in [Compression::Zstd, Compression::Lz4, Compression::None] {
        let path = tmp(&format!("rt-{compression:?}.mcap"));
        let opts = WriterOptions::with_compression(compression)
            .accel_layout(AccelLayout::Blocks {
                block_len: 100,
                plot_decimation: 10,
            })
            .estimate_layout(EST_BLOCKS);
        let stats = write_run_with_estimates(&path, &run, &est, &opts).unwrap();
        // Every 5th estimate on the decimated one-estimate topic.
        assert_eq!(
            stats.per_topic["/strut/estimate"],
            est.len().div_ceil(5) as u64
        );
        let back = read_estimates(&path, "strut").unwrap();
        assert_same_estimates(&est, &back);
        assert_runs_bit_identical(&run, &read_run(&path, "strut").unwrap());
        let info = inspect(&path).unwrap();
        assert!(info.topic("/strut/estimate").unwrap().decimated);
        assert_eq!(
            info.topic("/strut/estimate_block").unwrap().samples,
            est.len() as u64
        );
    }
}

#[test]
fn blocks_split_where_the_spacing_changes_and_non_finite_becomes_zero_flagged() {
    let path = tmp("irregular.mcap");
    let opts = WriterOptions::default().estimate_layout(EstimateLayout::Blocks {
        block_len: 50,
        plot_decimation: 0,
    });
    let mut w = RunWriter::create(&path, &opts).unwrap();
    w.add_strut("s").unwrap();
    let mut t = 5u64;
    let mut expect = Vec::new();
    for i in 0..700u64 {
        t += match i % 41 {
            0 => 3000,
            7 => 0, // a duplicate time
            _ => 1000,
        };
        let e = EstimateSample {
            position_m: if i == 300 { f64::NAN } else { i as f64 * 1e-4 },
            velocity_mps: -(i as f64),
            accel_bias_mps2: 0.015,
            sigma_position_m: 1e-6,
            sigma_velocity_mps: 1e-3,
            innovation_m: (i % 10 == 0).then_some(1e-7 * i as f64),
            nis: (i % 10 == 0).then_some(0.5),
            flags: if i % 13 == 0 {
                vec!["fix".to_owned(), "gated".to_owned()]
            } else {
                Vec::new()
            },
        };
        w.write_estimate("s", t, &e).unwrap();
        let mut stored = e;
        if i == 300 {
            stored.position_m = 0.0;
            stored.flags.push("non_finite".to_owned());
        }
        expect.push((t, stored));
    }
    let stats = w.finish().unwrap();
    assert!(!stats.per_topic.contains_key("/s/estimate"));
    assert!(stats.per_topic["/s/estimate_block"] > 700 / 50);
    let back = read_estimates(&path, "s").unwrap();
    assert_same_estimates(&expect, &back);
}

#[test]
fn time_going_back_is_refused_by_the_writer() {
    let path = tmp("back.mcap");
    let opts = WriterOptions::default().estimate_layout(EST_BLOCKS);
    let mut w = RunWriter::create(&path, &opts).unwrap();
    w.add_strut("s").unwrap();
    w.write_estimate("s", 1000, &EstimateSample::default())
        .unwrap();
    let e = w
        .write_estimate("s", 999, &EstimateSample::default())
        .unwrap_err();
    assert!(e.to_string().contains("time went backwards"), "{e}");
    assert!(
        RunWriter::create(
            tmp("zero.mcap"),
            &WriterOptions::default().estimate_layout(EstimateLayout::Blocks {
                block_len: 0,
                plot_decimation: 1
            })
        )
        .is_err()
    );
}

/// Writes raw messages `(topic, schema name, decimated, log_time, json)` to a new temporary
/// file (`common::raw_mcap_marked`).
fn raw_file(name: &str, msgs: &[(&str, &str, bool, u64, &str)]) -> std::path::PathBuf {
    let path = tmp(name);
    common::raw_mcap_marked(&path, msgs);
    path
}

const BLOCK_SCHEMA: &str = "strut_kf.StrutEstimateBlock";
const ONE: &str = r#"{"timestamp":{"sec":0,"nsec":1000},"position_m":1.0,"velocity_mps":0.0,"accel_bias_mps2":0.0,"sigma_position_m":0.0,"sigma_velocity_mps":0.0,"flags":[]}"#;

fn block(arrays: &str) -> String {
    format!(r#"{{"timestamp":{{"sec":0,"nsec":1000}},"period_ns":10,{arrays}}}"#)
}

const GOOD: &str = r#""position_m":[1.0,2.0],"velocity_mps":[0,0],"accel_bias_mps2":[0,0],"sigma_position_m":[0,0],"sigma_velocity_mps":[0,0],"innovation_m":[null,1e-6],"nis":[null,0.5],"flags":[[],["fix"]]"#;

#[test]
fn a_hand_written_block_reads_back_and_a_decimated_estimate_is_not_an_estimate() {
    let good = block(GOOD);
    let path = raw_file(
        "good.mcap",
        &[
            ("/s/estimate", "strut_kf.StrutEstimate", true, 1000, ONE),
            ("/s/estimate_block", BLOCK_SCHEMA, false, 1000, &good),
        ],
    );
    let back = read_estimates(&path, "s").unwrap();
    assert_eq!(back.len(), 2);
    assert_eq!(back[0].0, 1000);
    assert_eq!(back[1].0, 1010);
    assert_eq!(back[1].1.position_m, 2.0);
    assert_eq!(back[0].1.innovation_m, None);
    assert_eq!(back[1].1.nis, Some(0.5));
    assert_eq!(back[1].1.flags, ["fix"]);
}

#[test]
fn bad_blocks_are_decode_errors_naming_the_topic() {
    let cases = [
        // Arrays of different lengths.
        block(&GOOD.replace(r#""nis":[null,0.5]"#, r#""nis":[0.5]"#)),
        // A missing array.
        block(&GOOD.replace(r#","flags":[[],["fix"]]"#, "")),
        // A flag that is not a string.
        block(&GOOD.replace(r#"["fix"]"#, "[1]")),
        // Empty block.
        block(
            r#""position_m":[],"velocity_mps":[],"accel_bias_mps2":[],"sigma_position_m":[],"sigma_velocity_mps":[],"innovation_m":[],"nis":[],"flags":[]"#,
        ),
        // Two estimates with period 0.
        block(GOOD).replace(r#""period_ns":10"#, r#""period_ns":0"#),
        // NaN is not JSON.
        block(&GOOD.replace("1e-6", "NaN")),
        // The timestamp differs from log_time.
        block(GOOD).replace(r#""nsec":1000"#, r#""nsec":999"#),
    ];
    for (i, json) in cases.iter().enumerate() {
        let path = raw_file(
            &format!("bad{i}.mcap"),
            &[("/s/estimate_block", BLOCK_SCHEMA, false, 1000, json)],
        );
        let e = read_recording(&path, Some("s"), &ReadOptions::default()).unwrap_err();
        assert!(
            matches!(&e, IoError::Decode { topic, .. } if topic == "/s/estimate_block"),
            "case {i}: {e}"
        );
    }
}

#[test]
fn unmarked_estimate_beside_a_block_topic_is_ambiguous() {
    let good = block(GOOD);
    let path = raw_file(
        "ambiguous.mcap",
        &[
            ("/s/estimate", "strut_kf.StrutEstimate", false, 1000, ONE),
            ("/s/estimate_block", BLOCK_SCHEMA, false, 1000, &good),
        ],
    );
    let e = read_estimates(&path, "s").unwrap_err();
    assert!(matches!(e, IoError::AmbiguousEstimate { .. }), "{e}");
}

#[test]
fn the_background_writer_writes_the_same_bytes() {
    let run = make_run("strut", 4000, 1000, 3);
    let est = make_estimates(&run);
    let base = WriterOptions::default()
        .accel_layout(AccelLayout::Blocks {
            block_len: 100,
            plot_decimation: 10,
        })
        .estimate_layout(EST_BLOCKS);
    let a = tmp("direct.mcap");
    let b = tmp("background.mcap");
    let sa = write_run_with_estimates(&a, &run, &est, &base).unwrap();
    let sb = write_run_with_estimates(&b, &run, &est, &base.clone().background(true)).unwrap();
    assert_eq!(sa, sb);
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    // A background writer dropped without finish still leaves a readable file.
    let c = tmp("dropped.mcap");
    {
        let mut w = RunWriter::create(&c, &base.clone().background(true)).unwrap();
        w.add_strut("strut").unwrap();
        for (k, v) in &run.metadata {
            w.set_metadata(k, v).unwrap();
        }
        w.write_run_with_estimates(&run, &est).unwrap();
    }
    assert_runs_bit_identical(&run, &read_run(&c, "strut").unwrap());
    assert_same_estimates(&est, &read_estimates(&c, "strut").unwrap());
}
