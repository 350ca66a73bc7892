//! Write and read throughput of the run format, one-sample vs block accel topic.
//!
//! `cargo run --release -p strut-io --example throughput [-- N_ACCEL]`

#[path = "../tests/common/mod.rs"]
mod common;

use std::time::Instant;

use strut_io::{AccelLayout, Compression, ReadOptions, WriterOptions, events, read_run, write_run};

fn best_of<T>(n: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut best = f64::INFINITY;
    let mut last = None;
    for _ in 0..n {
        let t = Instant::now();
        let v = f();
        best = best.min(t.elapsed().as_secs_f64());
        last = Some(v);
    }
    (best, last.expect("n >= 1"))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let n: usize = std::env::args()
        .nth(1)
        .map_or(Ok(1_000_000), |s| s.parse())?;
    // A recording: accel at 10 kHz, encoder at 1 kHz, reference at 100 Hz (no truth topic, so
    // the accel layout is what the figures compare).
    let mut run = common::make_run("strut", n, 10_000, 1);
    run.truth = None;
    let samples = run.accel.len()
        + run.encoder.len()
        + run
            .reference
            .as_ref()
            .map_or(0, strut_kf::strut::run::PositionStream::len)
        + run.truth.as_ref().map_or(0, |t| t.t_ns.len());
    let dir = std::env::temp_dir().join(format!("strut-io-tp-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    println!(
        "{n} accel samples at 10 kHz + encoder 1 kHz + reference 100 Hz = {samples} samples; best of 3"
    );
    println!(
        "{:<34} {:>9} {:>10} {:>13} {:>13} {:>13} {:>13}",
        "layout", "messages", "MiB", "write msg/s", "write samp/s", "read samp/s", "events samp/s"
    );
    for (label, compression, layout) in [
        ("one-sample, zstd", Compression::Zstd, AccelLayout::Samples),
        ("one-sample, lz4", Compression::Lz4, AccelLayout::Samples),
        ("one-sample, none", Compression::None, AccelLayout::Samples),
        (
            "block 1000 + decimated/10, zstd",
            Compression::Zstd,
            AccelLayout::Blocks {
                block_len: 1000,
                plot_decimation: 10,
            },
        ),
        (
            "block 1000, no plot copy, zstd",
            Compression::Zstd,
            AccelLayout::Blocks {
                block_len: 1000,
                plot_decimation: 0,
            },
        ),
    ] {
        let path = dir.join("tp.mcap");
        let opts = WriterOptions::with_compression(compression).accel_layout(layout);
        let (tw, stats) = best_of(3, || write_run(&path, &run, &opts).expect("write"));
        let size = std::fs::metadata(&path)?.len() as f64 / (1024.0 * 1024.0);
        let (tr, back) = best_of(3, || read_run(&path, "strut").expect("read"));
        assert_eq!(back.accel.len(), run.accel.len());
        let (te, count) = best_of(3, || {
            events(&path, "strut", &ReadOptions::default())
                .expect("open")
                .try_fold(0usize, |n, e| e.map(|_| n + 1))
                .expect("event")
        });
        assert_eq!(count, samples);
        let m = stats.messages as f64;
        println!(
            "{label:<34} {:>9} {size:>10.1} {:>13.0} {:>13.0} {:>13.0} {:>13.0}",
            stats.messages,
            m / tw,
            samples as f64 / tw,
            samples as f64 / tr,
            samples as f64 / te
        );
    }
    std::fs::remove_dir_all(&dir)?;
    Ok(())
}
