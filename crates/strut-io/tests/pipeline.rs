//! `strut_io::pipeline::fuse_file`: the streaming pass gives the numbers of the in-memory
//! path (`offline::fuse_run` + `compare_to_reference` on the whole run), and bad input gives a
//! typed error without losing what was already written.

// Exact float comparisons are the point of these tests.
#![allow(clippy::float_cmp)]

mod common;

use std::path::PathBuf;

use strut_io::pipeline::{FLAG_NAMES, PipelineError, PipelineOptions, fuse_file};
use strut_io::synthetic::{SyntheticRun, write_synthetic};
use strut_io::{
    AccelSample, EncoderSample, IoError, ReferenceSample, RunWriter, TopicKind, WriterOptions,
    read_estimates, read_run, read_run_with,
};
use strut_kf::strut::fusion::FusionConfig;
use strut_kf::strut::metrics::compare_to_reference;
use strut_kf::strut::offline::{FuseOptions, fuse_run};

const GAP_NS: u64 = 20_000_000;
const MS: u64 = 1_000_000;

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("strut-io-pipeline-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn synthetic(name: &str, block: Option<usize>) -> PathBuf {
    let path = tmp(name);
    let run = SyntheticRun {
        duration_s: 2.0,
        truth: true,
        seed: 5,
        block,
        ..SyntheticRun::default()
    };
    let s = write_synthetic(&path, &run, &mut |_| {}).unwrap();
    assert_eq!((s.accel, s.encoder, s.reference), (20_000, 2000, 200));
    path
}

fn opts() -> PipelineOptions {
    PipelineOptions::new("strut", FusionConfig::paper(), GAP_NS)
}

#[test]
fn streaming_pass_gives_the_numbers_of_the_in_memory_path() {
    for (name, block) in [("blocks.mcap", None), ("samples.mcap", Some(0))] {
        let input = synthetic(name, block);
        let out = tmp(&format!("fused-{name}"));
        let mut o = opts();
        o.accel_block = block;
        o.estimate_block = block;
        let rep = fuse_file(&input, &out, &o).unwrap();

        let run = read_run(&input, "strut").unwrap();
        let fused = fuse_run(&run, &FusionConfig::paper(), &FuseOptions::default()).unwrap();
        assert_eq!(rep.accel, run.accel.len() as u64);
        assert_eq!(rep.encoder, run.encoder.len() as u64);
        assert_eq!(rep.reference, 200);
        assert_eq!(rep.truth, 20_000);
        assert_eq!(rep.counters, fused.counters);
        assert_eq!(rep.mean_nis.to_bits(), fused.mean_nis.to_bits());
        assert_eq!(rep.log_likelihood.to_bits(), fused.log_likelihood.to_bits());
        assert!(rep.truncated.is_none());

        let t: Vec<u64> = fused.estimates.iter().map(|e| e.t_ns).collect();
        let p: Vec<f64> = fused.estimates.iter().map(|e| e.position_m).collect();
        let v: Vec<f64> = fused.estimates.iter().map(|e| e.velocity_mps).collect();
        let r = run.reference.as_ref().unwrap();
        let pos =
            compare_to_reference(&t, &p, &r.t_ns, &r.position_m, Some(&r.valid), GAP_NS).unwrap();
        let tr = run.truth.as_ref().unwrap();
        let vel = compare_to_reference(&t, &v, &tr.t_ns, &tr.velocity_mps, None, GAP_NS).unwrap();
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1e-300);
        let (sp, sv) = (rep.position.unwrap(), rep.velocity.unwrap());
        assert_eq!((sp.n, sp.skipped), (pos.n, pos.skipped));
        assert_eq!((sv.n, sv.skipped), (vel.n, vel.skipped));
        assert!(
            close(sp.rms, pos.rms) && close(sp.max_abs, pos.max_abs),
            "{sp:?} {pos:?}"
        );
        assert!(
            close(sv.rms, vel.rms) && close(sv.max_abs, vel.max_abs),
            "{sv:?} {vel:?}"
        );

        // Every estimate is written, bit for bit, and the input's streams come through.
        let est = read_estimates(&out, "strut").unwrap();
        assert_eq!(est.len(), fused.estimates.len());
        for ((te, e), f) in est.iter().zip(&fused.estimates) {
            assert_eq!(*te, f.t_ns);
            assert_eq!(e.position_m.to_bits(), f.position_m.to_bits());
            assert_eq!(e.velocity_mps.to_bits(), f.velocity_mps.to_bits());
            assert_eq!(e.sigma_position_m.to_bits(), f.sigma_position_m.to_bits());
        }
        let back = read_run(&out, "strut").unwrap();
        assert_eq!(back.accel, run.accel);
        assert_eq!(back.encoder, run.encoder);
        assert_eq!(
            back.metadata
                .iter()
                .find(|(k, _)| k == "fuse.flags")
                .map(|(_, v)| v.as_str()),
            Some(FLAG_NAMES.join(",").as_str())
        );
    }
}

#[test]
fn estimate_every_writes_fewer_and_measures_the_same() {
    let input = synthetic("every.mcap", None);
    let all = fuse_file(&input, &tmp("every-1.mcap"), &opts()).unwrap();
    let mut o = opts();
    o.estimate_every = 10;
    let tenth = fuse_file(&input, &tmp("every-10.mcap"), &o).unwrap();
    assert_eq!(all.position, tenth.position);
    assert_eq!(all.counters, tenth.counters);
    let n = read_estimates(tmp("every-10.mcap"), "strut").unwrap().len();
    assert!((2000..=2100).contains(&n), "{n}");
}

#[test]
fn options_out_of_range_are_refused_before_anything_is_written() {
    let input = synthetic("opts.mcap", None);
    let out = tmp("opts-out.mcap");
    let mut o = opts();
    o.encoder_latency_s = f64::NAN;
    assert!(matches!(
        fuse_file(&input, &out, &o),
        Err(PipelineError::InvalidOptions(_))
    ));
    for offset in [f64::NAN, f64::INFINITY] {
        let mut o = opts();
        o.accel_offset_mps2 = offset;
        assert!(matches!(
            fuse_file(&input, &out, &o),
            Err(PipelineError::InvalidOptions(_))
        ));
    }
    let mut o = opts();
    o.estimate_every = 0;
    assert!(matches!(
        fuse_file(&input, &out, &o),
        Err(PipelineError::InvalidOptions(_))
    ));
    let mut o = opts();
    o.config.r_encoder_m2 = -1.0;
    assert!(matches!(
        fuse_file(&input, &out, &o),
        Err(PipelineError::Config(_))
    ));
    assert!(!out.exists());
}

#[test]
fn truncated_input_is_used_up_to_the_cut_and_reported() {
    let input = synthetic("trunc-full.mcap", None);
    let bytes = std::fs::read(&input).unwrap();
    let cut = tmp("trunc-cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 3 / 5 + 7]).unwrap();
    let out = tmp("trunc-out.mcap");
    let rep = fuse_file(&cut, &out, &opts()).unwrap();
    assert!(rep.truncated.as_deref().unwrap().contains("truncated"));
    let (intact, _) =
        read_run_with(&cut, "strut", &strut_io::ReadOptions::allow_truncated()).unwrap();
    assert_eq!(rep.accel, intact.accel.len() as u64);
    assert!(rep.accel > 5000, "{}", rep.accel);
    // Everything read is in the (finished, valid) output.
    assert_eq!(read_run(&out, "strut").unwrap().accel, intact.accel);
    assert_eq!(
        read_estimates(&out, "strut").unwrap().len() as u64,
        rep.accel
    );
}

fn accel_json(t: u64) -> String {
    format!(
        r#"{{"timestamp":{{"sec":{},"nsec":{}}},"accel_mps2":0.0,"valid":true}}"#,
        t / 1_000_000_000,
        t % 1_000_000_000
    )
}

#[test]
fn foreign_mcap_is_an_io_error_and_writes_nothing() {
    let path = tmp("foreign.mcap");
    common::raw_mcap(&path, &[("/camera/image", "sensor_msgs/Image", 1, "{}")]);
    let out = tmp("foreign-out.mcap");
    let err = fuse_file(&path, &out, &opts()).unwrap_err();
    assert!(
        matches!(err, PipelineError::Io(IoError::NoStrut { .. })),
        "{err:?}"
    );
    assert!(err.to_string().contains("/camera/image"), "{err}");
    assert!(!out.exists());
}

#[test]
fn time_going_backwards_ends_the_pass_with_what_came_before_written() {
    let accel = TopicKind::Accel.schema_name();
    let mut msgs: Vec<(&str, &str, u64, String)> = (0..50)
        .map(|k| ("/strut/accel", accel, k * MS, accel_json(k * MS)))
        .collect();
    msgs.push(("/strut/accel", accel, 10 * MS, accel_json(10 * MS)));
    let msgs: Vec<(&str, &str, u64, &str)> = msgs
        .iter()
        .map(|(a, b, t, j)| (*a, *b, *t, j.as_str()))
        .collect();
    let path = tmp("backwards.mcap");
    common::raw_mcap(&path, &msgs);
    let out = tmp("backwards-out.mcap");
    let err = fuse_file(&path, &out, &opts()).unwrap_err();
    let PipelineError::Input { error, report } = err else {
        panic!("{err:?}")
    };
    assert!(matches!(*error, IoError::TimeWentBack { .. }), "{error:?}");
    assert!(error.to_string().contains("time went backwards"), "{error}");
    assert_eq!(report.accel, 50);
    // The output is finished and holds all 50 samples and their estimates.
    let back = read_run(&out, "strut").unwrap();
    assert_eq!(back.accel.len(), 50);
    assert_eq!(read_estimates(&out, "strut").unwrap().len(), 50);
}

#[test]
fn nan_samples_are_fused_as_invalid_and_flagged() {
    let path = tmp("nan.mcap");
    let mut w = RunWriter::create(&path, &WriterOptions::default()).unwrap();
    w.add_strut("strut").unwrap();
    let mut n_nan = 0;
    for k in 0..2000u64 {
        let t = k * MS;
        let nan = k % 97 == 50;
        n_nan += u64::from(nan);
        let a = AccelSample {
            accel_mps2: if nan { f64::NAN } else { 0.01 },
            cross_y_mps2: None,
            cross_z_mps2: None,
            temperature_c: None,
            valid: true,
        };
        w.write_accel("strut", t, &a).unwrap();
        if k % 10 == 0 {
            let e = EncoderSample {
                position_m: if k == 500 { f64::NAN } else { 0.1 },
                count: None,
                valid: true,
            };
            w.write_encoder("strut", t, &e).unwrap();
            let r = ReferenceSample {
                position_m: 0.1,
                valid: true,
            };
            w.write_reference("strut", t, &r).unwrap();
        }
    }
    w.finish().unwrap();
    let out = tmp("nan-out.mcap");
    let mut o = opts();
    o.estimate_every = 100;
    let rep = fuse_file(&path, &out, &o).unwrap();
    assert_eq!(rep.accel, 2000);
    assert_eq!(rep.counters.accel_invalid, n_nan);
    assert_eq!(rep.counters.encoder_invalid, 1);
    // Every flagged estimate is written whatever estimate_every says.
    let est = read_estimates(&out, "strut").unwrap();
    let flagged = |f: &str| {
        est.iter()
            .filter(|(_, e)| e.flags.iter().any(|x| x == f))
            .count() as u64
    };
    assert_eq!(flagged("invalid_input"), n_nan);
    assert_eq!(flagged("encoder_invalid"), 1);
    assert!(est.iter().all(|(_, e)| e.position_m.is_finite()));
}

#[test]
fn reserved_keys_of_the_input_strut_record_are_not_copied() {
    let accel = TopicKind::Accel.schema_name();
    let msgs: Vec<(usize, u64, String)> =
        (0..20).map(|k| (0, k * MS, accel_json(k * MS))).collect();
    let path = tmp("reserved-key.mcap");
    common::raw_mcap_channels(
        &path,
        &[("/strut/accel", accel, false)],
        &[
            ("strut_kf.strut.strut", "strut_kf.layout", "x"),
            ("strut_kf.strut.strut", "site", "lab 2"),
        ],
        &msgs,
    );
    let out = tmp("reserved-key-out.mcap");
    let rep = fuse_file(&path, &out, &opts()).unwrap();
    assert_eq!(rep.accel, 20);
    let back = read_run(&out, "strut").unwrap();
    assert_eq!(back.accel.len(), 20);
    assert!(
        back.metadata
            .iter()
            .any(|(k, v)| k == "site" && v == "lab 2")
    );
    assert!(
        !back
            .metadata
            .iter()
            .any(|(k, _)| k.starts_with("strut_kf."))
    );
}

#[test]
fn synthetic_rates_above_one_sample_a_nanosecond_are_refused() {
    // A period that rounds to 0 ns never advances the clock: the generator would loop.
    let run = SyntheticRun {
        duration_s: 1e-3,
        encoder_hz: 1e10,
        ..SyntheticRun::default()
    };
    assert!(!run.is_valid());
    let path = tmp("synthetic-fast.mcap");
    let err = write_synthetic(&path, &run, &mut |_| {}).unwrap_err();
    assert!(matches!(err, IoError::InvalidInput { .. }), "{err:?}");
    assert!(!path.exists());
    for hz in [f64::INFINITY, 3e9] {
        let r = SyntheticRun {
            rate_hz: hz,
            ..SyntheticRun::default()
        };
        assert!(!r.is_valid(), "{hz}");
        let r = SyntheticRun {
            reference_hz: hz,
            ..SyntheticRun::default()
        };
        assert!(!r.is_valid(), "{hz}");
    }
    assert!(SyntheticRun::default().is_valid());
}
