//! Writes the fixture files of the format tests into a folder and prints a JSON manifest
//! (`{file: {topic: messages}}`) on stdout.
//!
//! `cargo run -p strut-io --example write_fixture -- OUT_DIR`

#[path = "../tests/common/mod.rs"]
mod common;

use std::collections::BTreeMap;
use std::path::Path;

use strut_io::{
    AccelLayout, AccelSample, Compression, EncoderSample, EstimateLayout, IoError, RunWriter,
    WriteStats, WriterOptions, write_run_with_estimates, write_runs,
};

fn nan_file(path: &Path) -> Result<WriteStats, IoError> {
    let mut w = RunWriter::create(path, &WriterOptions::default())?;
    w.add_strut("strut")?;
    w.set_metadata("note", "NaN and infinity given to the writer")?;
    for i in 0..20u64 {
        let v = match i % 4 {
            1 => f64::NAN,
            2 => f64::INFINITY,
            _ => i as f64 * 0.25,
        };
        let sample = AccelSample {
            accel_mps2: v,
            valid: true,
            ..AccelSample::default()
        };
        w.write_accel("strut", i * 1_000_000, &sample)?;
        let fix = EncoderSample {
            position_m: if i % 5 == 3 {
                f64::NAN
            } else {
                1e-3 * i as f64
            },
            count: Some(i as i64),
            valid: true,
        };
        w.write_encoder("strut", i * 1_000_000, &fix)?;
    }
    w.finish()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::env::args()
        .nth(1)
        .ok_or("usage: write_fixture OUT_DIR")?;
    let out = Path::new(&out);
    std::fs::create_dir_all(out)?;
    let run = common::make_run("strut", 600, 1000, 11);
    let est = common::make_estimates(&run);
    let mut manifest: BTreeMap<String, BTreeMap<String, u64>> = BTreeMap::new();
    let blocks = AccelLayout::Blocks {
        block_len: 100,
        plot_decimation: 10,
    };
    for (name, opts) in [
        (
            "run_zstd.mcap",
            WriterOptions::with_compression(Compression::Zstd),
        ),
        (
            "run_lz4.mcap",
            WriterOptions::with_compression(Compression::Lz4),
        ),
        (
            "run_none.mcap",
            WriterOptions::with_compression(Compression::None),
        ),
        (
            "run_blocks.mcap",
            WriterOptions::default()
                .accel_layout(blocks)
                .estimate_layout(EstimateLayout::Blocks {
                    block_len: 25,
                    plot_decimation: 4,
                }),
        ),
    ] {
        let stats = write_run_with_estimates(out.join(name), &run, &est, &opts)?;
        manifest.insert(name.into(), stats.per_topic);
    }
    let legs: Vec<_> = (1..=6)
        .map(|i| common::make_run(&format!("leg{i}"), 120, 1000, i))
        .collect();
    let stats = write_runs(
        out.join("legs.mcap"),
        &legs,
        &WriterOptions::default().accel_layout(blocks),
    )?;
    manifest.insert("legs.mcap".into(), stats.per_topic);
    let stats = nan_file(&out.join("nan.mcap"))?;
    manifest.insert("nan.mcap".into(), stats.per_topic);
    println!("{}", serde_json::to_string_pretty(&manifest)?);
    Ok(())
}
