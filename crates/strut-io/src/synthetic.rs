//! A long synthetic run written sample by sample in bounded memory, for throughput
//! measurements of the reader, the writer and [`crate::pipeline`] (`strut bench-gen`, the
//! `mcap` bench). Not the twin's physics (that is strut-sim, which holds a whole run in memory
//! and knows no file format): a sinusoidal stroke (0.2 Hz, ±100 mm about 150 mm), an
//! accelerometer with white noise of 0.3 m/s² and a 0.015 m/s² bias, an encoder quantised to
//! 3.3 µm, a laser reference with 0.2 µm noise. The same options give the same file.

use std::path::Path;

use crate::pipeline::writer_options;
use crate::{
    AccelSample, Compression, EncoderSample, IoError, ReferenceSample, RunWriter, TruthSample,
};

/// Highest rate of any stream, Hz: one sample a nanosecond (a faster stream's period would
/// round to 0 ns and never advance the run clock).
pub const MAX_RATE_HZ: f64 = 1e9;

/// What [`write_synthetic`] writes.
#[derive(Debug, Clone, PartialEq)]
pub struct SyntheticRun {
    /// Length of the run, s (> 0).
    pub duration_s: f64,
    /// Accelerometer rate, Hz (> 0).
    pub rate_hz: f64,
    /// Encoder rate, Hz (> 0).
    pub encoder_hz: f64,
    /// Laser-reference rate, Hz (0 = none).
    pub reference_hz: f64,
    /// Also write `/S/truth` at the accelerometer stamps.
    pub truth: bool,
    /// Seed of the noise.
    pub seed: u64,
    /// Chunk compression.
    pub compression: Compression,
    /// Accelerometer samples per block message (`None` = the rule of
    /// [`crate::pipeline::writer_options`], 0 = one a message).
    pub block: Option<usize>,
}

impl Default for SyntheticRun {
    /// 60 s at 10 kHz, encoder 1 kHz, reference 100 Hz, no truth, seed 0, zstd, default blocks
    /// (`strut bench-gen`'s defaults).
    fn default() -> Self {
        SyntheticRun {
            duration_s: 60.0,
            rate_hz: 10_000.0,
            encoder_hz: 1000.0,
            reference_hz: 100.0,
            truth: false,
            seed: 0,
            compression: Compression::Zstd,
            block: None,
        }
    }
}

impl SyntheticRun {
    /// Whether the duration is finite and > 0, the accelerometer and encoder rates > 0 and
    /// the reference rate >= 0, each at most [`MAX_RATE_HZ`] (a period of at least 1 ns on the
    /// integer-nanosecond clock) ([`write_synthetic`] refuses anything else).
    pub fn is_valid(&self) -> bool {
        let rate = |v: f64| v.is_finite() && v <= MAX_RATE_HZ;
        self.duration_s.is_finite()
            && self.duration_s > 0.0
            && rate(self.rate_hz)
            && self.rate_hz > 0.0
            && rate(self.encoder_hz)
            && self.encoder_hz > 0.0
            && rate(self.reference_hz)
            && self.reference_hz >= 0.0
    }
}

/// Samples and messages [`write_synthetic`] wrote.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SyntheticStats {
    /// Accelerometer samples.
    pub accel: u64,
    /// Encoder samples.
    pub encoder: u64,
    /// Reference samples.
    pub reference: u64,
    /// MCAP messages.
    pub messages: u64,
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

/// Writes the synthetic run `a` to `path` (strut `strut`), calling `progress` with the
/// accelerometer samples written so far every 65 536 samples. Rates or a duration out of range
/// are [`IoError::InvalidInput`] (nothing written).
#[allow(clippy::too_many_lines)] // one generator loop
pub fn write_synthetic(
    path: &Path,
    a: &SyntheticRun,
    progress: &mut dyn FnMut(u64),
) -> Result<SyntheticStats, IoError> {
    if !a.is_valid() {
        return Err(IoError::InvalidInput {
            path: path.to_owned(),
            detail:
                "the duration, accelerometer and encoder rates must be > 0, the reference rate >= 0, \
                 every rate at most 1e9 Hz"
                    .to_owned(),
        });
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
    let opts = writer_options(a.compression, a.block, Some(a.rate_hz));
    let mut w = RunWriter::create(path, &opts)?;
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
    let t_end = n.saturating_mul(pa);
    let (mut ka, mut ke, mut kr) = (0u64, 0u64, 0u64);
    loop {
        let (ta, te, tr) = (
            ka.saturating_mul(pa),
            ke.saturating_mul(pe),
            kr.saturating_mul(pr),
        );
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
                progress(ka);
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
    Ok(SyntheticStats {
        accel: ka,
        encoder: ke,
        reference: kr,
        messages: stats.messages,
    })
}
