//! Throughput of the streaming MCAP pipeline (`strut_io::pipeline::fuse_file`, what `strut
//! fuse` runs without `--smooth`): read (decompress, decode) → fuse → write (encode, compress)
//! of a synthetic run (`strut_io::synthetic`, what `strut bench-gen` writes), 10 s of a 10 kHz
//! accelerometer with a 1 kHz encoder and a 100 Hz reference, in accelerometer samples/s:
//!
//! - `blocks/every_1`: block messages in and out (`/S/accel_block`, `/S/estimate_block`),
//!   every estimate written;
//! - `blocks/every_10`: the same, `estimate_every = 10`;
//! - `samples/every_1`: one sample a message in and out (`/S/accel`, `/S/estimate`).
//!
//! The input files are written once, in a temporary folder, before the timing. Run:
//! `cargo bench -p strut-benches --bench mcap`.
#![allow(missing_docs)]

use std::path::{Path, PathBuf};
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use strut_io::pipeline::{PipelineOptions, fuse_file};
use strut_io::synthetic::{SyntheticRun, write_synthetic};
use strut_kf::strut::fusion::FusionConfig;

/// Length of the synthetic runs, s (100 k accelerometer samples: ~50 ms a pass).
const DURATION_S: f64 = 10.0;
/// The reference gap the paper's evaluation interpolates across (strut-eval's 20 ms).
const MAX_GAP_NS: u64 = 20_000_000;

/// A temporary folder removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new() -> Self {
        let p = std::env::temp_dir().join(format!("strut-bench-mcap-{}", std::process::id()));
        std::fs::create_dir_all(&p).expect("temporary folder");
        TempDir(p)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn input(dir: &Path, name: &str, block: Option<usize>) -> (PathBuf, u64) {
    let path = dir.join(name);
    let run = SyntheticRun {
        duration_s: DURATION_S,
        block,
        ..SyntheticRun::default()
    };
    let stats = write_synthetic(&path, &run, &mut |_| {}).expect("synthetic run");
    (path, stats.accel)
}

fn pipeline(c: &mut Criterion) {
    let dir = TempDir::new();
    let (blocks, n_blocks) = input(&dir.0, "blocks.mcap", None);
    let (samples, n_samples) = input(&dir.0, "samples.mcap", Some(0));
    let out = dir.0.join("out.mcap");
    let mut g = c.benchmark_group("mcap_pipeline");
    let cases: [(&str, &Path, u64, u64, Option<usize>); 3] = [
        ("blocks", &blocks, n_blocks, 1, None),
        ("blocks", &blocks, n_blocks, 10, None),
        ("samples", &samples, n_samples, 1, Some(0)),
    ];
    for (layout, path, n, every, block) in cases {
        let mut opts = PipelineOptions::new("strut", FusionConfig::paper(), MAX_GAP_NS);
        opts.estimate_every = every;
        opts.accel_block = block;
        opts.estimate_block = block;
        g.throughput(Throughput::Elements(n));
        g.bench_function(BenchmarkId::new(layout, format!("every_{every}")), |b| {
            b.iter(|| {
                let r = fuse_file(path, &out, &opts).expect("fuse");
                assert_eq!(r.accel, n);
                r.messages
            });
        });
    }
    g.finish();
}

fn config() -> Criterion {
    Criterion::default()
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3))
        .noise_threshold(0.05)
}

criterion_group! {
    name = mcap;
    config = config();
    targets = pipeline
}
criterion_main!(mcap);
