//! The run model: the recorded streams of one strut run, owned (behind the `alloc` feature).
//!
//! This is the common language of the layers above the core: the simulator (`strut-sim`) fills
//! a [`Run`], the MCAP reader (`strut-io`) fills one, the writer writes one, and the offline
//! fusion driver consumes one. Nothing here does I/O.
//!
//! Time is kept as integer nanoseconds on the run clock (`u64`, as MCAP's `log_time`), so a
//! run survives a file round trip bit for bit, and an hour at 10 kHz loses no resolution.
//! Positions are the strut's extension from its home position, in metres.

use alloc::string::String;
use alloc::vec::Vec;

use crate::{Error, Result};

/// Nanoseconds per second, for converting run-clock timestamps.
pub const NS_PER_S: f64 = 1e9;

/// Converts a run-clock timestamp in ns to seconds.
#[inline]
pub fn ns_to_s(t_ns: u64) -> f64 {
    t_ns as f64 / NS_PER_S
}

/// Accelerometer samples along the strut's sensing axis.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct AccelStream {
    /// Sample times on the run clock, ns, non-decreasing.
    pub t_ns: Vec<u64>,
    /// Output along the sensing axis, m/s², scaled at the nominal sensitivity (eq. 1's a_Mx/K_sf
    /// with the nominal K_sf). Meaningless where `valid` is false (may be NaN).
    pub accel_mps2: Vec<f64>,
    /// Cross-axis acceleration along y, m/s², when recorded (same length as `t_ns`).
    pub cross_y_mps2: Option<Vec<f64>>,
    /// Cross-axis acceleration along z, m/s², when recorded.
    pub cross_z_mps2: Option<Vec<f64>>,
    /// Sensor temperature, °C, when recorded.
    pub temperature_c: Option<Vec<f64>>,
    /// False for samples the recorder marked invalid (saturated, dropped, NaN).
    pub valid: Vec<bool>,
}

/// A position stream: the encoder's fixes or the laser reference.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PositionStream {
    /// Sample times on the run clock, ns, non-decreasing.
    pub t_ns: Vec<u64>,
    /// Strut extension from home, m. Meaningless where `valid` is false.
    pub position_m: Vec<f64>,
    /// Raw encoder counts, when the stream is an encoder that recorded them.
    pub count: Option<Vec<i64>>,
    /// False for samples the recorder marked invalid (dropout, glitch).
    pub valid: Vec<bool>,
}

/// Ground truth of a simulated run (never present in a recording).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Truth {
    /// Times on the run clock, ns.
    pub t_ns: Vec<u64>,
    /// True strut extension, m.
    pub position_m: Vec<f64>,
    /// True strut-end velocity, m/s.
    pub velocity_mps: Vec<f64>,
    /// True strut-end acceleration along the sensing axis, m/s².
    pub accel_mps2: Vec<f64>,
}

/// One strut's recorded run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Run {
    /// Name of the strut (MCAP topic prefix `/<name>/…`), e.g. `strut` or `leg1`.
    pub strut: String,
    /// Accelerometer stream.
    pub accel: AccelStream,
    /// Encoder stream.
    pub encoder: PositionStream,
    /// Laser-interferometer reference, when the rig had one.
    pub reference: Option<PositionStream>,
    /// Ground truth, for simulated runs.
    pub truth: Option<Truth>,
    /// Free-form configuration record (sensor parameters, calibration, preset, seed) as
    /// key/value strings, written to MCAP as the `strut_kf.run` metadata record.
    pub metadata: Vec<(String, String)>,
}

fn check_times(t_ns: &[u64]) -> Result<()> {
    for (i, w) in t_ns.windows(2).enumerate() {
        if w[1] < w[0] {
            return Err(Error::NonMonotonicTime { index: i + 1 });
        }
    }
    Ok(())
}

fn check_len(expected: usize, got: usize) -> Result<()> {
    if expected == got {
        Ok(())
    } else {
        Err(Error::LengthMismatch { expected, got })
    }
}

impl AccelStream {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t_ns.len()
    }
    /// True when the stream holds no sample.
    pub fn is_empty(&self) -> bool {
        self.t_ns.is_empty()
    }
    /// Checks that every column has one value per timestamp and that time does not go back.
    pub fn validate(&self) -> Result<()> {
        let n = self.t_ns.len();
        check_len(n, self.accel_mps2.len())?;
        check_len(n, self.valid.len())?;
        for col in [&self.cross_y_mps2, &self.cross_z_mps2, &self.temperature_c]
            .into_iter()
            .flatten()
        {
            check_len(n, col.len())?;
        }
        check_times(&self.t_ns)
    }
}

impl PositionStream {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t_ns.len()
    }
    /// True when the stream holds no sample.
    pub fn is_empty(&self) -> bool {
        self.t_ns.is_empty()
    }
    /// Checks that every column has one value per timestamp and that time does not go back.
    pub fn validate(&self) -> Result<()> {
        let n = self.t_ns.len();
        check_len(n, self.position_m.len())?;
        check_len(n, self.valid.len())?;
        if let Some(c) = &self.count {
            check_len(n, c.len())?;
        }
        check_times(&self.t_ns)
    }
}

impl Truth {
    /// Checks column lengths and time order.
    pub fn validate(&self) -> Result<()> {
        let n = self.t_ns.len();
        check_len(n, self.position_m.len())?;
        check_len(n, self.velocity_mps.len())?;
        check_len(n, self.accel_mps2.len())?;
        check_times(&self.t_ns)
    }
}

impl Run {
    /// Checks every stream (lengths, time order).
    pub fn validate(&self) -> Result<()> {
        self.accel.validate()?;
        self.encoder.validate()?;
        if let Some(r) = &self.reference {
            r.validate()?;
        }
        if let Some(t) = &self.truth {
            t.validate()?;
        }
        Ok(())
    }

    /// Looks up a metadata value by key.
    pub fn meta(&self, key: &str) -> Option<&str> {
        self.metadata
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    /// A metadata value that parses as a finite number.
    fn meta_f64(&self, key: &str) -> Option<f64> {
        self.meta(key)
            .and_then(|v| v.trim().parse::<f64>().ok())
            .filter(|v| v.is_finite())
    }

    /// Median accelerometer sample interval, s (`None` with fewer than two distinct stamps).
    pub fn accel_period_s(&self) -> Option<f64> {
        median_interval_s(&self.accel.t_ns)
    }

    /// Median encoder interval, s (`None` with fewer than two distinct stamps).
    pub fn encoder_period_s(&self) -> Option<f64> {
        median_interval_s(&self.encoder.t_ns)
    }

    /// The encoder's latency, s, from the metadata `encoder.latency_s` when it is there and a
    /// finite number ≥ 0 (the one default of every front end; a flag overrides it).
    pub fn encoder_latency_meta_s(&self) -> Option<f64> {
        self.meta_f64("encoder.latency_s").filter(|v| *v >= 0.0)
    }

    /// The encoder latency a fuse of this run removes, s — the one precedence of every front
    /// end: `given` (a flag or argument), else `configured` (the configuration file's
    /// `encoder_latency_s`), else the metadata's ([`Self::encoder_latency_meta_s`]), else 0.
    pub fn encoder_latency_s(&self, given: Option<f64>, configured: Option<f64>) -> f64 {
        given
            .or(configured)
            .or_else(|| self.encoder_latency_meta_s())
            .unwrap_or(0.0)
    }

    /// The accelerometer's full scale, m/s², from the metadata `accel.full_scale_mps2` when
    /// it is there and a finite number > 0.
    pub fn accel_full_scale_meta_mps2(&self) -> Option<f64> {
        self.meta_f64("accel.full_scale_mps2").filter(|v| *v > 0.0)
    }

    /// The step of the encoder, m: the metadata `encoder.step_m`, else the smallest nonzero
    /// difference (above 1 nm, which is float noise of a quantised position) of consecutive
    /// valid positions.
    pub fn encoder_step_m(&self) -> Option<f64> {
        if let Some(s) = self.meta_f64("encoder.step_m").filter(|s| *s > 0.0) {
            return Some(s);
        }
        let e = &self.encoder;
        let mut prev: Option<f64> = None;
        let mut best = f64::INFINITY;
        for (p, v) in e.position_m.iter().zip(&e.valid) {
            if !*v || !p.is_finite() {
                continue;
            }
            if let Some(q) = prev {
                let d = (p - q).abs();
                if d > 1e-9 && d < best {
                    best = d;
                }
            }
            prev = Some(*p);
        }
        best.is_finite().then_some(best)
    }

    /// The run's samples stamped before `end_ns` (every stream cut at the same time; the
    /// metadata is kept): a window to tune on.
    #[must_use]
    pub fn window(&self, end_ns: u64) -> Run {
        let cut = |t: &[u64]| t.partition_point(|&x| x < end_ns);
        let opt = |c: &Option<Vec<f64>>, n: usize| c.as_ref().map(|v| v[..n.min(v.len())].to_vec());
        let pos = |s: &PositionStream| {
            let n = cut(&s.t_ns);
            PositionStream {
                t_ns: s.t_ns[..n].to_vec(),
                position_m: s.position_m[..n].to_vec(),
                count: s.count.as_ref().map(|c| c[..n.min(c.len())].to_vec()),
                valid: s.valid[..n].to_vec(),
            }
        };
        let n = cut(&self.accel.t_ns);
        let a = &self.accel;
        Run {
            strut: self.strut.clone(),
            accel: AccelStream {
                t_ns: a.t_ns[..n].to_vec(),
                accel_mps2: a.accel_mps2[..n].to_vec(),
                cross_y_mps2: opt(&a.cross_y_mps2, n),
                cross_z_mps2: opt(&a.cross_z_mps2, n),
                temperature_c: opt(&a.temperature_c, n),
                valid: a.valid[..n].to_vec(),
            },
            encoder: pos(&self.encoder),
            reference: self.reference.as_ref().map(pos),
            truth: self.truth.as_ref().map(|t| {
                let n = cut(&t.t_ns);
                Truth {
                    t_ns: t.t_ns[..n].to_vec(),
                    position_m: t.position_m[..n].to_vec(),
                    velocity_mps: t.velocity_mps[..n].to_vec(),
                    accel_mps2: t.accel_mps2[..n].to_vec(),
                }
            }),
            metadata: self.metadata.clone(),
        }
    }
}

/// Median positive interval of a non-decreasing time series, s.
fn median_interval_s(t: &[u64]) -> Option<f64> {
    let mut d: Vec<u64> = t
        .windows(2)
        .map(|w| w[1].saturating_sub(w[0]))
        .filter(|&d| d > 0)
        .collect();
    if d.is_empty() {
        return None;
    }
    let mid = d.len() / 2;
    let (_, m, _) = d.select_nth_unstable(mid);
    Some(*m as f64 * 1e-9)
}

#[cfg(test)]
mod tests {
    use super::*;
    use alloc::vec;

    #[test]
    fn validate_catches_length_and_order() {
        let mut s = PositionStream {
            t_ns: vec![0, 10, 20],
            position_m: vec![0.0, 0.1, 0.2],
            count: None,
            valid: vec![true; 3],
        };
        assert_eq!(s.validate(), Ok(()));
        s.t_ns[2] = 5;
        assert_eq!(s.validate(), Err(Error::NonMonotonicTime { index: 2 }));
        s.t_ns[2] = 20;
        s.valid.pop();
        assert_eq!(
            s.validate(),
            Err(Error::LengthMismatch {
                expected: 3,
                got: 2
            })
        );
    }

    #[test]
    fn ns_to_s_converts() {
        assert!((ns_to_s(1_500_000_000) - 1.5).abs() < 1e-15);
    }
}
