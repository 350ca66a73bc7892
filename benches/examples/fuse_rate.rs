//! `strut_io::pipeline::fuse_file` with `FusionConfig::paper()` on synthetic 10 kHz runs like the
//! `mcap` bench's (`--seconds S`, default 30: 300 000 accelerometer samples), as a plain binary: accelerometer
//! samples per second of wall time, and per second of CPU of the calling thread (the fusion
//! thread: read → **fuse + encode** → write, the reader and writer on their own threads) and of
//! the whole process. On a shared machine the wall-clock rate follows the load; the CPU figures
//! say what each thread costs a sample. Median of `--rounds N` (default 7) runs of each case.
//! Run: `cargo run --release -p strut-benches --example fuse_rate`.
#![allow(missing_docs)]

use std::path::Path;
use std::time::Instant;

use strut_io::pipeline::{PipelineOptions, fuse_file};
use strut_io::synthetic::{SyntheticRun, write_synthetic};
use strut_kf::strut::fusion::FusionConfig;

/// CPU seconds (user + system) of `/proc/<what>/stat`, at the kernel's 100 Hz tick.
fn cpu_s(what: &str) -> f64 {
    let s = std::fs::read_to_string(format!("/proc/{what}/stat")).unwrap_or_default();
    // Fields after the command name (which is in parentheses): utime is the 12th, stime the 13th.
    let rest = s.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<f64> = rest
        .split_whitespace()
        .skip(11)
        .take(2)
        .filter_map(|v| v.parse().ok())
        .collect();
    f.iter().sum::<f64>() / 100.0
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let rounds = std::env::args()
        .skip_while(|a| a != "--rounds")
        .nth(1)
        .and_then(|v| v.parse().ok())
        .unwrap_or(7usize);
    let seconds = std::env::args()
        .skip_while(|a| a != "--seconds")
        .nth(1)
        .and_then(|v| v.parse().ok())
        .unwrap_or(30.0_f64);
    let dir = std::env::temp_dir().join(format!("strut-fuse-rate-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temporary folder");
    let input = |name: &str, block: Option<usize>| {
        let path = dir.join(name);
        let run = SyntheticRun {
            duration_s: seconds,
            block,
            ..SyntheticRun::default()
        };
        let stats = write_synthetic(&path, &run, &mut |_| {}).expect("synthetic run");
        (path, stats.accel)
    };
    let (blocks, n) = input("blocks.mcap", None);
    let (samples, _) = input("samples.mcap", Some(0));
    let out = dir.join("out.mcap");
    println!(
        "fuse_file, FusionConfig::paper(), {n} samples, median of {rounds}; load average {}",
        std::fs::read_to_string("/proc/loadavg")
            .unwrap_or_default()
            .trim()
    );
    let cases: [(&str, &Path, u64, Option<usize>); 3] = [
        ("block topics, every estimate", &blocks, 1, None),
        ("block topics, --estimate-every 10", &blocks, 10, None),
        ("one-sample topics, every estimate", &samples, 1, Some(0)),
    ];
    for (name, path, every, block) in cases {
        let mut opts = PipelineOptions::new("strut", FusionConfig::paper(), 20_000_000);
        opts.estimate_every = every;
        opts.accel_block = block;
        opts.estimate_block = block;
        let (mut wall, mut fusion, mut total) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..rounds {
            let (t0, c0, p0) = (Instant::now(), cpu_s("thread-self"), cpu_s("self"));
            let r = fuse_file(path, &out, &opts).expect("fuse");
            assert_eq!(r.accel, n);
            let nf = n as f64;
            wall.push(nf / t0.elapsed().as_secs_f64());
            fusion.push(nf / (cpu_s("thread-self") - c0).max(0.01));
            total.push(nf / (cpu_s("self") - p0).max(0.01));
        }
        println!(
            "{name:<36} wall {:>5.2} M/s   fusion thread {:>5.2} M/CPU-s   process {:>5.2} M/CPU-s",
            median(wall) * 1e-6,
            median(fusion) * 1e-6,
            median(total) * 1e-6
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
