//! The rig's three sensors as configured for the simulator: the strut-end accelerometer (the
//! core's error model, an anti-alias filter and the core's DAQ quantiser), the motor-side
//! encoder (the core's encoder quantiser) and the laser interferometer reference.
//!
//! No sensor math is duplicated here: the accelerometer output is
//! [`AccelErrorModel::measure`](strut_kf::sensor::accel::AccelErrorModel::measure) of the (filtered)
//! true acceleration with the random error `w` built by the core from this crate's draws
//! ([`AccelNoise::white_mps2`](strut_kf::sensor::accel::AccelNoise::white_mps2),
//! [`BiasDrift`]), then [`Adc::sample_mps2`]; the encoder is [`Encoder::count`] /
//! [`Encoder::position_m`].
//!
//! # Timing
//!
//! Every stream has its own clock on the run's time axis: sample `k` is taken at
//! `t_k = start_offset_s + k/rate_hz + j_k`, with `j_k ~ N(0, jitter_s²)` clamped to
//! `±0.45/rate_hz` (so the stamps stay ordered), for every `t_k ≤` the run's duration, and is
//! stamped with `t_k` rounded to the nanosecond. The physics is evaluated at the stamp, so a
//! stamp is the true sampling instant (jitter makes the sampling irregular; it does not make the
//! stamps lie). A dropout (probability `dropout_probability` a sample, independent) keeps the
//! stamp and marks the sample `valid = false` with a NaN value (the encoder's count is 0).
//! A DAQ sample that saturates keeps the clamped value and is marked invalid too.
//!
//! # Accelerometer noise and the anti-alias filter
//!
//! The filter (2nd-order Butterworth at `anti_alias_cutoff_hz`, integrated with the structure
//! ODE) acts on the true strut-end acceleration, the deterministic part of the signal. Its DC
//! gain is 1 and the error model is affine in the acceleration, so filtering before the model
//! equals filtering the sensor's deterministic output. The random error `w` is drawn per sample
//! with the statistics the core's [`AccelNoise`](strut_kf::sensor::accel::AccelNoise) defines for
//! *samples* (white σ = `N/√dt` at the nominal interval, Gauss–Markov and random-walk drift
//! propagated over the actual interval), so the recorded noise has exactly the configured σ
//! and Allan deviation. The filter's group delay at low frequency is `√2/ω_c` (1.1 ms at
//! 200 Hz); the truth is not delayed.

use rand::Rng;
use rand::rngs::StdRng;
use rand_distr::StandardNormal;
use strut_kf::sensor::accel::{AccelErrorModel, AxisConditions, BiasDrift};
use strut_kf::sensor::quantisers::{Adc, Encoder};

use crate::SimError;
use crate::structure::{nonneg, pos};

/// Kelvin at 0 °C.
pub const ZERO_CELSIUS_K: f64 = 273.15;

/// Sample timing of one stream.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timing {
    /// Sample rate, Hz (> 0).
    pub rate_hz: f64,
    /// Time of the first nominal sample on the run clock, s (≥ 0).
    pub start_offset_s: f64,
    /// σ of the sampling-instant jitter, s (≥ 0; clamped to ±0.45 of a sample interval).
    pub jitter_s: f64,
    /// Probability that a sample is dropped (`valid = false`), in `[0, 1)`.
    pub dropout_probability: f64,
}

impl Timing {
    /// Regular sampling at `rate_hz` from t = 0, no jitter, no dropouts.
    pub fn regular(rate_hz: f64) -> Self {
        Self {
            rate_hz,
            start_offset_s: 0.0,
            jitter_s: 0.0,
            dropout_probability: 0.0,
        }
    }

    /// Checks the timing; `keys` are the configuration keys of rate, offset, jitter and
    /// dropout probability, named in the error.
    pub fn validate(&self, keys: [&'static str; 4]) -> Result<(), SimError> {
        pos(self.rate_hz, keys[0])?;
        nonneg(self.start_offset_s, keys[1])?;
        nonneg(self.jitter_s, keys[2])?;
        let p = self.dropout_probability;
        if !(p.is_finite() && (0.0..1.0).contains(&p)) {
            return Err(SimError::InvalidParameter {
                what: keys[3],
                reason: "must be in [0, 1)",
            });
        }
        Ok(())
    }

    /// Number of samples within `[0, duration_s]`.
    pub fn sample_count(&self, duration_s: f64) -> f64 {
        if duration_s < self.start_offset_s {
            0.0
        } else {
            ((duration_s - self.start_offset_s) * self.rate_hz + 1e-9).floor() + 1.0
        }
    }

    /// The sample stamps, ns, drawing jitter from `rng`.
    pub(crate) fn stamps_ns(&self, duration_s: f64, rng: &mut StdRng) -> Vec<u64> {
        let n = self.sample_count(duration_s) as usize;
        let dt = 1.0 / self.rate_hz;
        let clamp = 0.45 * dt;
        let mut out = Vec::with_capacity(n);
        let mut last = 0_u64;
        for k in 0..n {
            let mut t = self.start_offset_s + k as f64 * dt;
            if self.jitter_s > 0.0 {
                let z: f64 = rng.sample(StandardNormal);
                t += (z * self.jitter_s).clamp(-clamp, clamp);
            }
            let ns = (t.clamp(0.0, duration_s) * 1e9).round() as u64;
            // Rounding can never reorder samples 0.1 interval apart, but keep the guarantee.
            let ns = ns.max(last);
            last = ns;
            out.push(ns);
        }
        out
    }
}

/// The strut-end accelerometer and its DAQ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AccelSensor {
    /// Sample timing (rate, offset, jitter, dropouts).
    pub timing: Timing,
    /// The core's error model (bias, scale factor, cross-coupling, temperature, inclination /
    /// gravity, noise). Its `inclination_rad` is the strut's inclination.
    pub model: AccelErrorModel<f64>,
    /// Cut-off of the 2nd-order Butterworth anti-alias filter, Hz (`None`: no filter; must be
    /// below the Nyquist frequency `rate_hz/2`).
    pub anti_alias_cutoff_hz: Option<f64>,
    /// DAQ resolution, bits (1..=31; the paper: 16).
    pub daq_bits: u32,
    /// DAQ input range centre, V.
    pub daq_centre_v: f64,
    /// DAQ half range, V (±10 V typical).
    pub daq_half_range_v: f64,
    /// Record the sensor temperature column (`temperature_c`).
    pub record_temperature: bool,
}

/// The motor-side incremental encoder.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EncoderSensor {
    /// Sample timing.
    pub timing: Timing,
    /// Lines a motor revolution (the paper: 500).
    pub lines_per_rev: u32,
    /// ×4 quadrature decoding (the paper's 3.33 µm count implies none).
    pub quadrature_x4: bool,
    /// Belt ratio, motor revolutions a screw revolution (the paper: 3).
    pub belt_ratio: f64,
    /// Ball-screw pitch, m a revolution (the paper: 5 mm).
    pub screw_pitch_m: f64,
    /// Latency, s (≥ 0): the value stamped `t` is the motor position at `t − latency_s`.
    pub latency_s: f64,
}

/// A contiguous outage of a stream (a cable fault, a counter reset, a bus stall): every sample
/// stamped in `[start_s, start_s + duration_s)` is dropped (`valid = false`, NaN).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outage {
    /// Start on the run clock, s (≥ 0).
    pub start_s: f64,
    /// Length, s (> 0).
    pub duration_s: f64,
}

impl Outage {
    /// End on the run clock, s.
    pub fn end_s(&self) -> f64 {
        self.start_s + self.duration_s
    }

    /// Whether a sample stamped `t_s` falls inside the outage.
    pub fn contains(&self, t_s: f64) -> bool {
        t_s >= self.start_s && t_s < self.end_s()
    }

    /// Checks start (finite, ≥ 0) and duration (finite, > 0).
    pub fn validate(&self) -> Result<(), SimError> {
        nonneg(self.start_s, "encoder_outages.start_s")?;
        pos(self.duration_s, "encoder_outages.duration_s")?;
        Ok(())
    }
}

/// The laser-interferometer reference of the true strut length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaserSensor {
    /// Switch (no reference stream when off).
    pub enabled: bool,
    /// Sample timing.
    pub timing: Timing,
    /// σ of its white measurement noise, m (≥ 0).
    pub noise_sigma_m: f64,
}

impl AccelSensor {
    /// Checks the sensor, via the core for the error model and the DAQ.
    pub fn validate(&self) -> Result<(), SimError> {
        self.timing.validate([
            "accel.timing.rate_hz",
            "accel.timing.start_offset_s",
            "accel.timing.jitter_s",
            "accel.timing.dropout_probability",
        ])?;
        self.model.validate()?;
        if let Some(fc) = self.anti_alias_cutoff_hz {
            pos(fc, "accel.anti_alias_cutoff_hz")?;
            if fc >= 0.5 * self.timing.rate_hz {
                return Err(SimError::InvalidParameter {
                    what: "accel.anti_alias_cutoff_hz",
                    reason: "must be below the Nyquist frequency accel.timing.rate_hz/2",
                });
            }
        }
        self.adc()?;
        Ok(())
    }

    /// The core's DAQ model for this sensor.
    pub fn adc(&self) -> Result<Adc<f64>, SimError> {
        Ok(Adc::new(
            self.daq_bits,
            self.daq_centre_v,
            self.daq_half_range_v,
            self.model.sensitivity_nominal_v_per_mps2,
        )?)
    }

    /// The specific force of gravity across the sensing axis, m/s² (`a_z = g·cos θ`; `a_y = 0`).
    pub fn cross_z_mps2(&self) -> f64 {
        self.model.gravity_mps2 * self.model.inclination_rad.cos()
    }
}

impl EncoderSensor {
    /// The paper's encoder: 500 ppr, ×1, 3:1 belt, 5 mm pitch (3.333 µm a count), at `rate_hz`.
    pub fn paper(rate_hz: f64) -> Self {
        Self {
            timing: Timing::regular(rate_hz),
            lines_per_rev: 500,
            quadrature_x4: false,
            belt_ratio: 3.0,
            screw_pitch_m: 5e-3,
            latency_s: 0.0,
        }
    }

    /// Checks the sensor (the quantiser via the core).
    pub fn validate(&self) -> Result<(), SimError> {
        self.timing.validate([
            "encoder.timing.rate_hz",
            "encoder.timing.start_offset_s",
            "encoder.timing.jitter_s",
            "encoder.timing.dropout_probability",
        ])?;
        nonneg(self.latency_s, "encoder.latency_s")?;
        self.quantiser()?;
        Ok(())
    }

    /// The core's quantiser for this encoder.
    pub fn quantiser(&self) -> Result<Encoder<f64>, SimError> {
        Ok(Encoder::new(
            self.lines_per_rev,
            self.quadrature_x4,
            self.belt_ratio,
            self.screw_pitch_m,
        )?)
    }
}

impl LaserSensor {
    /// Checks the sensor.
    pub fn validate(&self) -> Result<(), SimError> {
        self.timing.validate([
            "laser.timing.rate_hz",
            "laser.timing.start_offset_s",
            "laser.timing.jitter_s",
            "laser.timing.dropout_probability",
        ])?;
        nonneg(self.noise_sigma_m, "laser.noise_sigma_m")?;
        Ok(())
    }
}

/// Per-sample conditions for the core's error model at temperature `temp_c`.
pub(crate) fn conditions(sensor: &AccelSensor, temp_c: f64) -> AxisConditions<f64> {
    AxisConditions {
        cross_y_mps2: 0.0,
        cross_z_mps2: sensor.cross_z_mps2(),
        temperature_k: temp_c + ZERO_CELSIUS_K,
    }
}

/// Draws one standard-normal value.
pub(crate) fn normal(rng: &mut StdRng) -> f64 {
    rng.sample(StandardNormal)
}

/// Accelerometer output for one sample: filtered true acceleration `a_f` through the core's
/// error model with this sample's random error, then the DAQ. Returns (value, saturated).
pub(crate) fn accel_sample(
    sensor: &AccelSensor,
    adc: &Adc<f64>,
    a_filtered_mps2: f64,
    temp_c: f64,
    dt_actual_s: f64,
    drift: &mut BiasDrift<f64>,
    rng: &mut StdRng,
) -> Result<(f64, bool), SimError> {
    let cond = conditions(sensor, temp_c);
    accel_sample_in(sensor, adc, a_filtered_mps2, &cond, dt_actual_s, drift, rng)
}

/// As [`accel_sample`] with the cross-axis accelerations given (a hexapod leg's sensor sees
/// them change as the leg swings): returns (value, saturated).
pub(crate) fn accel_sample_in(
    sensor: &AccelSensor,
    adc: &Adc<f64>,
    a_filtered_mps2: f64,
    cond: &AxisConditions<f64>,
    dt_actual_s: f64,
    drift: &mut BiasDrift<f64>,
    rng: &mut StdRng,
) -> Result<(f64, bool), SimError> {
    let noise = &sensor.model.noise;
    let (z_w, z_gm, z_rw) = (normal(rng), normal(rng), normal(rng));
    if dt_actual_s > 0.0 {
        drift.step(noise, dt_actual_s, z_gm, z_rw)?;
    }
    let w = noise.white_mps2(1.0 / sensor.timing.rate_hz, z_w)? + drift.total_mps2();
    let a_m = sensor.model.measure(a_filtered_mps2, cond, w)?; // eq. (1), forward
    Ok(adc.sample_mps2(a_m)?)
}

/// `true` with probability `p`.
pub(crate) fn dropped(rng: &mut StdRng, p: f64) -> bool {
    // Always draw, so the noise sequence does not depend on p.
    let u: f64 = rng.random();
    u < p
}
