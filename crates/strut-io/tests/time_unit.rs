//! Timestamps in the wrong unit are refused by the one application layer, for a run in
//! memory (Python's `fuse`) and for a file (`strut fuse`) alike, with a message naming the
//! unit the stamps look like.

use strut_io::app::{AppError, ConfigChoice, FuseRequest, fuse_path, resolve_for_run};
use strut_io::{WriterOptions, write_run};
use strut_kf::strut::run::{AccelStream, PositionStream, Run};

/// A 1 kHz run of `n` samples stamped every `step` units.
fn run_stamped(n: u64, step: u64) -> Run {
    let t: Vec<u64> = (0..n).map(|i| i * step).collect();
    let len = t.len();
    Run {
        strut: "strut".to_owned(),
        accel: AccelStream {
            t_ns: t.clone(),
            accel_mps2: vec![0.0; len],
            valid: vec![true; len],
            ..AccelStream::default()
        },
        encoder: PositionStream {
            t_ns: t,
            position_m: vec![0.0; len],
            valid: vec![true; len],
            count: None,
        },
        ..Run::default()
    }
}

fn message(r: Result<impl Sized, AppError>) -> String {
    match r {
        Ok(_) => panic!("timestamps in ms were accepted"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn milliseconds_are_refused_in_memory_and_from_a_file() {
    let ms = run_stamped(2000, 1); // 1 kHz in integer milliseconds
    let m = message(resolve_for_run(&ms, &ConfigChoice::Paper, None));
    assert!(m.contains("milliseconds") && m.contains("1000000"), "{m}");

    let dir = std::env::temp_dir().join(format!("strut-io-time-unit-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let input = dir.join("ms.mcap");
    write_run(&input, &ms, &WriterOptions::default()).unwrap();
    let mut req = FuseRequest::new(input, dir.join("out.mcap"));
    req.config = ConfigChoice::Auto;
    let m = message(fuse_path(&req, &mut |_| {}));
    assert!(m.contains("milliseconds"), "{m}");
    // Nothing tuned: the window read for the rates and metadata is checked all the same.
    req.config = ConfigChoice::Paper;
    let m = message(fuse_path(&req, &mut |_| {}));
    assert!(m.contains("milliseconds"), "{m}");
    std::fs::remove_dir_all(&dir).ok();

    // Integer seconds: every stamp of a short run the same.
    let m = message(resolve_for_run(
        &run_stamped(500, 0),
        &ConfigChoice::Paper,
        None,
    ));
    assert!(m.contains("seconds"), "{m}");
    // Nanoseconds pass.
    assert!(resolve_for_run(&run_stamped(2000, 1_000_000), &ConfigChoice::Paper, None).is_ok());
}
