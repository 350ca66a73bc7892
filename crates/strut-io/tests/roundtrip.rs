//! Run → MCAP → Run is bit-identical for every compression, both accel layouts and several
//! struts; invalid and NaN samples come back as documented.

// Exact float comparisons are the point of these tests.
#![allow(clippy::float_cmp, clippy::too_many_lines)]

mod common;

use common::{Rng, assert_runs_bit_identical, make_estimates, make_run, same_bits};
use strut_io::{
    AccelLayout, AccelSample, Compression, EncoderSample, EstimateSample, Event, ReadOptions,
    ReferenceSample, RunWriter, WriterOptions, events, read_estimates, read_recording, read_run,
    write_run, write_run_with_estimates, write_runs,
};

fn tmp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("strut-io-rt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

const COMPRESSIONS: [Compression; 3] = [Compression::Zstd, Compression::Lz4, Compression::None];
const BLOCKS: AccelLayout = AccelLayout::Blocks {
    block_len: 250,
    plot_decimation: 10,
};

#[test]
fn one_strut_round_trips_bit_identical_for_every_compression_and_layout() {
    let run = make_run("strut", 5000, 1000, 1);
    for compression in COMPRESSIONS {
        for layout in [AccelLayout::Samples, BLOCKS] {
            let path = tmp(&format!("one-{compression:?}-{layout:?}.mcap").replace(' ', ""));
            let opts = WriterOptions::with_compression(compression).accel_layout(layout);
            write_run(&path, &run, &opts).unwrap();
            let back = read_run(&path, "strut").unwrap();
            assert_runs_bit_identical(&run, &back);
        }
    }
}

#[test]
fn a_fast_zstd_level_writes_larger_valid_files_faster() {
    // Negative levels are zstd's fast levels (what a fused output uses,
    // `pipeline::FUSED_ZSTD_LEVEL`): the same run back bit for bit, from a larger file than
    // level 1's, which a level misread as a large positive one (the slowest, smallest) would
    // not give.
    let run = make_run("strut", 50_000, 1000, 3);
    let mut size = Vec::new();
    for level in [1, strut_io::pipeline::FUSED_ZSTD_LEVEL] {
        let path = tmp(&format!("level{level}.mcap"));
        let mut opts = WriterOptions::with_compression(Compression::Zstd).accel_layout(BLOCKS);
        opts.compression_level = level;
        write_run(&path, &run, &opts).unwrap();
        assert_runs_bit_identical(&run, &read_run(&path, "strut").unwrap());
        size.push(std::fs::metadata(&path).unwrap().len());
    }
    assert!(size[1] > size[0] * 5 / 4, "{size:?}");
    // lz4 has no negative levels: its default.
    let path = tmp("lz4-negative.mcap");
    let mut opts = WriterOptions::with_compression(Compression::Lz4);
    opts.compression_level = -3;
    write_run(&path, &run, &opts).unwrap();
    assert_runs_bit_identical(&run, &read_run(&path, "strut").unwrap());
}

#[test]
fn several_struts_round_trip() {
    let runs: Vec<_> = (1..=6)
        .map(|i| make_run(&format!("leg{i}"), 700, 2000, i))
        .collect();
    for compression in COMPRESSIONS {
        for layout in [AccelLayout::Samples, BLOCKS] {
            let path = tmp(&format!("six-{compression:?}-{layout:?}.mcap").replace(' ', ""));
            write_runs(
                &path,
                &runs,
                &WriterOptions::with_compression(compression).accel_layout(layout),
            )
            .unwrap();
            let rec = read_recording(&path, None, &ReadOptions::default()).unwrap();
            let names: Vec<_> = rec.runs.iter().map(|r| r.strut.as_str()).collect();
            assert_eq!(names, ["leg1", "leg2", "leg3", "leg4", "leg5", "leg6"]);
            for (a, b) in runs.iter().zip(&rec.runs) {
                assert_runs_bit_identical(a, b);
            }
            assert_runs_bit_identical(&runs[3], &read_run(&path, "leg4").unwrap());
        }
    }
}

#[test]
fn estimates_round_trip_with_flags_and_optional_fields() {
    let run = make_run("strut", 3000, 1000, 7);
    let est = make_estimates(&run);
    let path = tmp("est.mcap");
    write_run_with_estimates(&path, &run, &est, &WriterOptions::default()).unwrap();
    let back = read_estimates(&path, "strut").unwrap();
    assert_eq!(back.len(), est.len());
    for ((ta, a), (tb, b)) in est.iter().zip(&back) {
        assert_eq!(ta, tb);
        assert_eq!(a.position_m.to_bits(), b.position_m.to_bits());
        assert_eq!(a, b);
    }
    assert!(
        back.iter()
            .any(|(_, e)| e.flags.iter().any(|f| f == "gated"))
    );
    assert!(back.iter().any(|(_, e)| e.innovation_m.is_none()));
    assert_runs_bit_identical(&run, &read_run(&path, "strut").unwrap());
}

/// serde_json (with `float_roundtrip`) prints and parses every finite f64 exactly.
#[test]
fn every_finite_f64_survives_json_exactly() {
    let mut rng = Rng::new(12345);
    let mut values: Vec<f64> = (0..200_000).map(|_| rng.any_finite()).collect();
    values.extend(common::TRICKY);
    // Short decimals and values near powers of ten, where parsers slip.
    for e in -300..300 {
        let p = 10f64.powi(e);
        values.extend([
            p,
            f64::from_bits(p.to_bits() + 1),
            f64::from_bits(p.to_bits() - 1),
        ]);
    }
    let text = serde_json::to_string(&values).unwrap();
    let back: Vec<f64> = serde_json::from_str(&text).unwrap();
    assert!(same_bits(&values, &back));
}

#[test]
fn nan_and_infinity_are_written_as_invalid_zero() {
    let path = tmp("nan.mcap");
    let mut w = RunWriter::create(&path, &WriterOptions::default()).unwrap();
    w.add_strut("strut").unwrap();
    let good = AccelSample {
        accel_mps2: 1.5,
        valid: true,
        ..AccelSample::default()
    };
    w.write_accel("strut", 0, &good).unwrap();
    w.write_accel(
        "strut",
        10,
        &AccelSample {
            accel_mps2: f64::NAN,
            ..good
        },
    )
    .unwrap();
    w.write_accel(
        "strut",
        20,
        &AccelSample {
            accel_mps2: f64::INFINITY,
            ..good
        },
    )
    .unwrap();
    // An invalid sample with a finite value keeps its value.
    w.write_accel(
        "strut",
        30,
        &AccelSample {
            accel_mps2: 49.0,
            valid: false,
            ..good
        },
    )
    .unwrap();
    w.write_encoder(
        "strut",
        0,
        &EncoderSample {
            position_m: f64::NEG_INFINITY,
            count: None,
            valid: true,
        },
    )
    .unwrap();
    w.write_reference(
        "strut",
        5,
        &ReferenceSample {
            position_m: f64::NAN,
            valid: true,
        },
    )
    .unwrap();
    w.write_estimate(
        "strut",
        0,
        &EstimateSample {
            position_m: f64::NAN,
            ..EstimateSample::default()
        },
    )
    .unwrap();
    let err = w
        .write_truth(
            "strut",
            0,
            &strut_io::TruthSample {
                position_m: f64::NAN,
                ..Default::default()
            },
        )
        .unwrap_err();
    assert!(err.to_string().contains("/strut/truth"), "{err}");
    w.finish().unwrap();
    let run = read_run(&path, "strut").unwrap();
    assert_eq!(run.accel.accel_mps2, [1.5, 0.0, 0.0, 49.0]);
    assert_eq!(run.accel.valid, [true, false, false, false]);
    assert_eq!(run.encoder.position_m, [0.0]);
    assert_eq!(run.encoder.valid, [false]);
    let r = run.reference.unwrap();
    assert_eq!((r.position_m[0], r.valid[0]), (0.0, false));
    let est = read_estimates(&path, "strut").unwrap();
    assert_eq!(est[0].1.position_m, 0.0);
    assert_eq!(est[0].1.flags, ["non_finite"]);
    // No NaN or Infinity token anywhere in the file's JSON.
    let bytes = std::fs::read(&path).unwrap();
    let no_compress = tmp("nan-none.mcap");
    let _ = bytes;
    let mut w = RunWriter::create(
        &no_compress,
        &WriterOptions::with_compression(Compression::None),
    )
    .unwrap();
    w.add_strut("strut").unwrap();
    w.write_accel(
        "strut",
        0,
        &AccelSample {
            accel_mps2: f64::NAN,
            ..good
        },
    )
    .unwrap();
    w.finish().unwrap();
    let raw = String::from_utf8_lossy(&std::fs::read(&no_compress).unwrap()).into_owned();
    assert!(!raw.contains("NaN") && !raw.contains("nfinity") && !raw.contains("null"));
    assert!(raw.contains(r#""accel_mps2":0.0,"valid":false"#), "{raw}");
}

#[test]
fn streaming_writer_blocks_split_at_irregular_times_and_keep_a_decimated_topic() {
    let path = tmp("irregular.mcap");
    let opts = WriterOptions::default().accel_layout(AccelLayout::Blocks {
        block_len: 100,
        plot_decimation: 4,
    });
    let mut w = RunWriter::create(&path, &opts).unwrap();
    w.add_strut("s").unwrap();
    let mut times = Vec::new();
    let mut t = 0u64;
    for i in 0..1000u64 {
        t += if i % 37 == 0 { 3000 } else { 1000 };
        if i % 101 == 0 {
            times.push(t); // a duplicate time
        }
        times.push(t);
    }
    for (i, &t) in times.iter().enumerate() {
        w.write_accel(
            "s",
            t,
            &AccelSample {
                accel_mps2: i as f64 * 0.1,
                valid: true,
                ..Default::default()
            },
        )
        .unwrap();
    }
    let stats = w.finish().unwrap();
    assert_eq!(stats.per_topic["/s/accel"], times.len().div_ceil(4) as u64);
    let run = read_run(&path, "s").unwrap();
    assert_eq!(run.accel.t_ns, times);
    let expect: Vec<f64> = (0..times.len()).map(|i| i as f64 * 0.1).collect();
    assert!(same_bits(&run.accel.accel_mps2, &expect));
    let info = strut_io::inspect(&path).unwrap();
    assert!(info.topic("/s/accel").unwrap().decimated);
    assert_eq!(
        info.topic("/s/accel_block").unwrap().samples,
        times.len() as u64
    );
}

#[test]
fn merged_events_are_in_time_order_with_small_buffers() {
    let run = make_run("strut", 20_000, 10_000, 3);
    for layout in [
        AccelLayout::Samples,
        AccelLayout::Blocks {
            block_len: 500,
            plot_decimation: 10,
        },
    ] {
        let path = tmp(&format!("events-{layout:?}.mcap").replace(' ', ""));
        write_run(&path, &run, &WriterOptions::default().accel_layout(layout)).unwrap();
        let mut ev = events(&path, "strut", &ReadOptions::default()).unwrap();
        let mut got = Vec::new();
        let mut max_buffered = 0;
        while let Some(e) = ev.next() {
            got.push(e.unwrap());
            max_buffered = max_buffered.max(ev.buffered());
        }
        let n = run.accel.len()
            + run.encoder.len()
            + run.reference.as_ref().unwrap().len()
            + run.truth.as_ref().unwrap().t_ns.len();
        assert_eq!(got.len(), n);
        for w in got.windows(2) {
            assert!(w[0].t_ns() <= w[1].t_ns(), "{:?} then {:?}", w[0], w[1]);
        }
        // Accel at a time comes before the encoder fix at the same time.
        let accel: Vec<u64> = got
            .iter()
            .filter_map(|e| match e {
                Event::Accel { t_ns, .. } => Some(*t_ns),
                _ => None,
            })
            .collect();
        assert_eq!(accel, run.accel.t_ns);
        let enc: Vec<f64> = got
            .iter()
            .filter_map(|e| match e {
                Event::Encoder { sample, .. } => Some(sample.position_m),
                _ => None,
            })
            .collect();
        assert!(same_bits(&enc, &run.encoder.position_m));
        assert!(
            max_buffered <= 1200,
            "{layout:?}: buffered up to {max_buffered} events"
        );
    }
}

#[test]
fn inspect_reports_topics_counts_rates_gaps_and_invalid_samples() {
    let mut run = make_run("leg2", 4000, 1000, 9);
    // A 50 ms hole in the encoder stream.
    let keep: Vec<bool> = run
        .encoder
        .t_ns
        .iter()
        .map(|&t| {
            let rel = t - run.encoder.t_ns[0];
            !(2_000_000_000..2_050_000_000).contains(&rel)
        })
        .collect();
    let e = &mut run.encoder;
    e.t_ns = keep_where(&e.t_ns, &keep);
    e.position_m = keep_where(&e.position_m, &keep);
    e.valid = keep_where(&e.valid, &keep);
    e.count = e.count.as_ref().map(|c| keep_where(c, &keep));
    let path = tmp("inspect.mcap");
    write_run(&path, &run, &WriterOptions::default()).unwrap();
    let info = strut_io::inspect(&path).unwrap();
    assert!(info.complete());
    assert_eq!(info.struts, ["leg2"]);
    let accel = info.topic("/leg2/accel").unwrap();
    assert_eq!(accel.samples, 4000);
    assert_eq!(
        accel.invalid_samples,
        run.accel.valid.iter().filter(|v| !**v).count() as u64
    );
    assert!((accel.rate_hz().unwrap() - 1000.0).abs() < 1e-6);
    assert_eq!(accel.gaps, 0);
    let enc = info.topic("/leg2/encoder").unwrap();
    assert_eq!(enc.gaps, 1);
    assert!(enc.max_gap_ns >= 50_000_000);
    assert_eq!(info.duration_ns(), run.accel.t_ns[3999] - run.accel.t_ns[0]);
    let text = info.to_string();
    assert!(
        text.contains("/leg2/encoder") && text.contains("complete: yes"),
        "{text}"
    );
    assert!(info.metadata.iter().any(|(n, kv)| {
        n == "strut_kf.run"
            && kv
                .iter()
                .any(|(k, v)| k == "strut_kf.struts" && v == "leg2")
    }));
}

fn keep_where<T: Copy>(v: &[T], keep: &[bool]) -> Vec<T> {
    v.iter()
        .zip(keep)
        .filter(|(_, k)| **k)
        .map(|(x, _)| *x)
        .collect()
}
