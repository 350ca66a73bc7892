//! `strut simulate` (the twin) and the hidden `strut bench-gen` (a long synthetic run, streamed).

use std::path::PathBuf;
use std::time::Instant;

use clap::Args;
use strut_io::{AccelSample, EncoderSample, ReferenceSample, RunWriter, TruthSample};
use strut_sim::SimConfig;
use strut_sim::motion::{Segment, Trajectory};

use crate::WriteArgs;
use crate::common::{CliError, CmdResult, Outcome, preset_parser, progress, writer_options};

/// Arguments of `strut simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Preset of the twin.
    #[arg(long, default_value = "gao2007", value_parser = preset_parser())]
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
    #[command(flatten)]
    pub write: WriteArgs,
}

/// Runs `simulate`.
pub fn run(a: &SimulateArgs) -> CmdResult {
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
            .map_or(0, strut_kf::run::PositionStream::len),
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

/// xorshift64* with a Box–Muller normal: fast, deterministic, good enough for a benchmark.
struct Noise(u64, Option<f64>);

impl Noise {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        ((self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        if let Some(z) = self.1.take() {
            return z;
        }
        let (u, v) = (self.uniform(), self.uniform());
        let r = (-2.0 * u.ln()).sqrt();
        let th = std::f64::consts::TAU * v;
        self.1 = Some(r * th.sin());
        r * th.cos()
    }
}

/// Runs `bench-gen`: a sinusoidal stroke (0.2 Hz, ±100 mm about 150 mm), accelerometer with
/// white noise 0.3 m/s² and a 0.015 m/s² bias, encoder quantised to 3.3 µm, laser with 0.2 µm
/// noise — written sample by sample, never held in memory.
#[allow(clippy::too_many_lines)] // one generator loop
pub fn bench_gen(a: &BenchGenArgs) -> CmdResult {
    let ok = |v: f64| v.is_finite() && v > 0.0;
    if !ok(a.duration_s)
        || !ok(a.rate_hz)
        || !ok(a.encoder_hz)
        || !a.reference_hz.is_finite()
        || a.reference_hz < 0.0
    {
        return Err(CliError::usage(
            "--duration-s, --rate-hz and --encoder-hz must be > 0, --reference-hz >= 0",
        ));
    }
    let n = (a.duration_s * a.rate_hz).floor() as u64;
    let period = |hz: f64| (1e9 / hz).round() as u64;
    let (pa, pe) = (period(a.rate_hz), period(a.encoder_hz));
    let pr = if a.reference_hz > 0.0 {
        period(a.reference_hz)
    } else {
        u64::MAX
    };
    let step = 3.3e-6;
    let opts = writer_options(a.write.compression.into(), a.write.block, Some(a.rate_hz));
    let mut w = RunWriter::create(&a.output, &opts)?;
    let s = "strut";
    w.add_strut(s)?;
    w.set_metadata("sim.preset", "bench-gen")?;
    w.set_metadata("sim.seed", &a.seed.to_string())?;
    w.set_metadata("accel.timing.rate_hz", &format!("{:?}", a.rate_hz))?;
    w.set_metadata("encoder.step_m", &format!("{step:?}"))?;
    let mut noise = Noise(a.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1, None);
    let om = std::f64::consts::TAU * 0.2;
    let motion = |t: f64| {
        (
            0.15 + 0.1 * (om * t).sin(),
            0.1 * om * (om * t).cos(),
            -0.1 * om * om * (om * t).sin(),
        )
    };
    let pb = progress("generating");
    let t_end = n * pa;
    let (mut ka, mut ke, mut kr) = (0u64, 0u64, 0u64);
    let t0 = Instant::now();
    loop {
        let (ta, te, tr) = (ka * pa, ke * pe, kr.saturating_mul(pr));
        let t = ta.min(te).min(tr);
        if t >= t_end {
            break;
        }
        let ts = t as f64 * 1e-9;
        let (p, v, acc) = motion(ts);
        if t == ta {
            let sample = AccelSample {
                accel_mps2: acc + 0.015 + 0.3 * noise.normal(),
                cross_y_mps2: None,
                cross_z_mps2: None,
                temperature_c: None,
                valid: true,
            };
            w.write_accel(s, t, &sample)?;
            if a.truth {
                w.write_truth(
                    s,
                    t,
                    &TruthSample {
                        position_m: p,
                        velocity_mps: v,
                        accel_mps2: acc,
                    },
                )?;
            }
            ka += 1;
            if ka.is_multiple_of(1 << 16) {
                pb.set_position(ka);
            }
        } else if t == te {
            let count = (p / step).round() as i64;
            w.write_encoder(
                s,
                t,
                &EncoderSample {
                    position_m: count as f64 * step,
                    count: Some(count),
                    valid: true,
                },
            )?;
            ke += 1;
        } else {
            w.write_reference(
                s,
                t,
                &ReferenceSample {
                    position_m: p + 0.2e-6 * noise.normal(),
                    valid: true,
                },
            )?;
            kr += 1;
        }
    }
    let stats = w.finish()?;
    pb.finish_and_clear();
    eprintln!(
        "wrote {}: {ka} accelerometer, {ke} encoder, {kr} reference samples ({} messages) in {:.1} s",
        a.output.display(),
        stats.messages,
        t0.elapsed().as_secs_f64()
    );
    Ok(Outcome::Ok)
}
