//! `strut simulate` (the twin) and the hidden `strut bench-gen` (a long synthetic run, streamed).

use std::path::PathBuf;
use std::time::Instant;

use clap::Args;
use strut_io::pipeline::writer_options;
use strut_io::synthetic::{SyntheticRun, write_synthetic};
use strut_sim::SimConfig;
use strut_sim::motion::{Segment, Trajectory};

use crate::WriteArgs;
use crate::common::{CliError, CmdResult, Outcome, progress};

/// Arguments of `strut simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Preset of the twin (`hexapod-…`: the six-legged machine, docs/hexapod.md).
    #[arg(long, default_value = "gao2007", value_parser = crate::hexapod_cmd::all_presets_parser())]
    pub preset: String,
    /// Seed of the run (the same seed gives the same file).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output MCAP file.
    #[arg(short, long, value_name = "RUN.mcap")]
    pub output: PathBuf,
    /// Record the rig at rest for this many seconds instead of the preset's motion (a static
    /// recording for `strut calibrate` / `strut allan`).
    #[arg(long, value_name = "SECONDS")]
    pub static_s: Option<f64>,
    /// Length of the run, s: the preset's motion cycle is repeated as many whole times as fit
    /// before its settle time, and the rest is recorded at rest (`SimConfig::with_duration_s`;
    /// Python's `simulate(duration_s=...)`).
    #[arg(long, value_name = "SECONDS", conflicts_with = "static_s")]
    pub duration_s: Option<f64>,
    #[command(flatten)]
    pub write: WriteArgs,
}

/// Runs `simulate`.
pub fn run(a: &SimulateArgs) -> CmdResult {
    if crate::hexapod_cmd::is_hexapod_preset(&a.preset) {
        return crate::hexapod_cmd::simulate(a);
    }
    let mut sim = SimConfig::preset(&a.preset)?;
    if let Some(d) = a.static_s {
        if !(d.is_finite() && d > 0.0) {
            return Err(CliError::usage(format!(
                "--static-s must be a positive number of seconds, got {d}"
            )));
        }
        sim.trajectory = Trajectory::new().then(Segment::Dwell { duration_s: d });
        sim.settle_time_s = 0.0;
    }
    if let Some(d) = a.duration_s {
        sim = sim.with_duration_s(d)?;
    }
    let t0 = Instant::now();
    let run = strut_sim::simulate(&sim, a.seed)?;
    let opts = writer_options(
        a.write.compression.into(),
        a.write.block,
        Some(sim.accel.timing.rate_hz),
    );
    let stats = strut_io::write_run(&a.output, &run, &opts)?;
    eprintln!(
        "wrote {} (preset {}, seed {}, strut {}, {:.2} s of run: {} accelerometer, {} encoder, {} reference samples; {} messages) in {:.2} s",
        a.output.display(),
        a.preset,
        a.seed,
        run.strut,
        run.accel.t_ns.last().copied().unwrap_or(0) as f64 * 1e-9,
        run.accel.len(),
        run.encoder.len(),
        run.reference
            .as_ref()
            .map_or(0, strut_kf::strut::run::PositionStream::len),
        stats.messages,
        t0.elapsed().as_secs_f64()
    );
    Ok(Outcome::Ok)
}

/// Arguments of `strut bench-gen` (hidden).
#[derive(Debug, Args)]
pub struct BenchGenArgs {
    /// Output MCAP file.
    #[arg(short, long, value_name = "RUN.mcap")]
    pub output: PathBuf,
    /// Length of the run, s.
    #[arg(long, default_value_t = 60.0)]
    pub duration_s: f64,
    /// Accelerometer rate, Hz.
    #[arg(long, default_value_t = 10_000.0)]
    pub rate_hz: f64,
    /// Encoder rate, Hz.
    #[arg(long, default_value_t = 1000.0)]
    pub encoder_hz: f64,
    /// Laser-reference rate, Hz (0 = none).
    #[arg(long, default_value_t = 100.0)]
    pub reference_hz: f64,
    /// Also write `/S/truth` at the accelerometer stamps.
    #[arg(long)]
    pub truth: bool,
    /// Seed of the noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[command(flatten)]
    pub write: WriteArgs,
}

/// Runs `bench-gen`: [`strut_io::synthetic::write_synthetic`] (a sinusoidal stroke, white
/// accelerometer noise and bias, quantised encoder, laser) — written sample by sample, never
/// held in memory.
pub fn bench_gen(a: &BenchGenArgs) -> CmdResult {
    let run = SyntheticRun {
        duration_s: a.duration_s,
        rate_hz: a.rate_hz,
        encoder_hz: a.encoder_hz,
        reference_hz: a.reference_hz,
        truth: a.truth,
        seed: a.seed,
        compression: a.write.compression.into(),
        block: a.write.block,
    };
    if !run.is_valid() {
        return Err(CliError::usage(
            "--duration-s, --rate-hz and --encoder-hz must be > 0, --reference-hz >= 0",
        ));
    }
    let pb = progress("generating");
    let t0 = Instant::now();
    let stats = write_synthetic(&a.output, &run, &mut |n| pb.set_position(n))?;
    pb.finish_and_clear();
    eprintln!(
        "wrote {}: {} accelerometer, {} encoder, {} reference samples ({} messages) in {:.1} s",
        a.output.display(),
        stats.accel,
        stats.encoder,
        stats.reference,
        stats.messages,
        t0.elapsed().as_secs_f64()
    );
    Ok(Outcome::Ok)
}
