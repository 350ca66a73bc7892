//! Shared harnesses of the strut-kf fuzz targets (`fuzz_targets/*.rs`).
//!
//! - [`exercise_file`]: every reader entry point of `strut-io` on one file; each must return
//!   `Ok`/`Err` and never panic, hang or allocate without bound. What comes back `Ok` is
//!   checked against the run model's own invariants.
//! - [`fusion::run_ops`]: an arbitrary sequence of filter operations with arbitrary floats and
//!   timestamps through `StrutFusion` (f32 and f64), `RunDriver` and `KalmanFilter`.

use std::io::Write;
use std::path::PathBuf;

use strut_io::{
    Event, ReadOptions, events, inspect, read_estimates, read_recording, read_run_with,
};

pub mod fusion;

/// A per-process scratch file (the reader API takes paths). In `/dev/shm` where there is one.
pub fn scratch_path(tag: &str) -> PathBuf {
    let dir = if std::path::Path::new("/dev/shm").is_dir() {
        PathBuf::from("/dev/shm")
    } else {
        std::env::temp_dir()
    };
    dir.join(format!("strut-fuzz-{tag}-{}.mcap", std::process::id()))
}

/// Writes `bytes` to the scratch file of `tag` and returns its path.
pub fn write_scratch(tag: &str, bytes: &[u8]) -> PathBuf {
    let path = scratch_path(tag);
    let mut f = std::fs::File::create(&path).expect("scratch file");
    f.write_all(bytes).expect("scratch write");
    path
}

/// The struts a reader may find in the fuzzed files (the seeds use `strut` and `leg1`).
pub const STRUTS: [&str; 2] = ["strut", "leg1"];

fn opts(allow_truncated: bool, crcs: bool) -> ReadOptions {
    let mut o = ReadOptions::default();
    o.allow_truncated = allow_truncated;
    o.validate_crcs = crcs;
    o
}

/// Runs every reader entry point on the file at `path`: `read_recording` (all struts and one),
/// `read_run_with` (strict and `allow_truncated`), `read_estimates`, the merged `events`
/// iterator, and `inspect` (with its `Display`). `crcs` = validate CRCs (false lets mutated
/// bytes reach the decoders behind the chunk CRC).
///
/// Invariants on what comes back `Ok`: every run passes `Run::validate` (the offline driver
/// would refuse it otherwise — with an error, so a violation is a finding, not a crash of a
/// user) and the merged events come out in non-decreasing time.
pub fn exercise_file(path: &std::path::Path, crcs: bool) {
    for allow_truncated in [false, true] {
        let o = opts(allow_truncated, crcs);
        if let Ok(rec) = read_recording(path, None, &o) {
            for run in &rec.runs {
                run.validate().unwrap_or_else(|e| {
                    panic!("reader returned an invalid run {:?}: {e}", run.strut)
                });
            }
        }
        for strut in STRUTS {
            if let Ok((run, _)) = read_run_with(path, strut, &o) {
                assert_eq!(run.strut, strut);
                run.validate()
                    .unwrap_or_else(|e| panic!("read_run_with returned an invalid run: {e}"));
            }
            if let Ok(ev) = events(path, strut, &o) {
                let mut last = [0u64; 4];
                for e in ev {
                    let Ok(e) = e else { break };
                    let k = match e {
                        Event::Accel { .. } => 0,
                        Event::Encoder { .. } => 1,
                        Event::Reference { .. } => 2,
                        _ => 3,
                    };
                    let t = e.t_ns();
                    // Each stream is in time order (the merge across streams is best effort
                    // for files whose summary lies; see docs/reliability.md).
                    assert!(
                        t >= last[k],
                        "events: stream {k} went back {} -> {t}",
                        last[k]
                    );
                    last[k] = t;
                }
            }
        }
    }
    for strut in STRUTS {
        let _ = read_estimates(path, strut);
    }
    if let Ok(i) = inspect(path) {
        let _ = i.to_string();
        let _ = (i.complete(), i.duration_ns(), i.start_ns(), i.end_ns());
        for t in &i.topics {
            let _ = (t.rate_hz(), t.duration_ns());
        }
    }
}
