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
    median_interval_ns(t).map(|m| m as f64 * 1e-9)
}

/// Median of the positive intervals, ns (`None` with fewer than two distinct stamps).
fn median_interval_ns(t: &[u64]) -> Option<u64> {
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
    Some(*m)
}

/// The smallest median interval that nanosecond timestamps of a strut's sensors may have,
/// ns: 1 µs (a 1 MHz stream). Below it the stamps are taken for another unit
/// ([`Run::check_time_unit`]).
pub const MIN_PLAUSIBLE_INTERVAL_NS: u64 = 1_000;

fn check_time_unit(stream: &'static str, t_ns: &[u64]) -> Result<()> {
    if t_ns.len() < 2 {
        return Ok(());
    }
    let median_interval_ns = match median_interval_ns(t_ns) {
        Some(m) => m,
        // Every stamp the same: a run inside one nanosecond. Stamps that only go back are
        // left to the time-order check.
        None if t_ns.first() == t_ns.last() => 0,
        None => return Ok(()),
    };
    if median_interval_ns < MIN_PLAUSIBLE_INTERVAL_NS {
        return Err(Error::ImplausibleTimestamps {
            stream,
            median_interval_ns,
        });
    }
    Ok(())
}

/// `a` and `b` hold the same bits where `valid` (the values of invalid samples are not
/// compared: a run file does not keep them).
fn same_where_valid(valid: &[bool], a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len()
        && valid.len() == a.len()
        && valid
            .iter()
            .zip(a.iter().zip(b))
            .all(|(v, (x, y))| !*v || x.to_bits() == y.to_bits())
}

fn same_opt_where_valid(valid: &[bool], a: Option<&Vec<f64>>, b: Option<&Vec<f64>>) -> bool {
    match (a, b) {
        (None, None) => true,
        (Some(a), Some(b)) => same_where_valid(valid, a, b),
        _ => false,
    }
}

fn same_position_stream(a: &PositionStream, b: &PositionStream) -> bool {
    a.t_ns == b.t_ns
        && a.valid == b.valid
        && a.count == b.count
        && same_where_valid(&a.valid, &a.position_m, &b.position_m)
}

impl Run {
    /// The run's start, ns: the earliest first timestamp of its streams (`None` when every
    /// stream is empty).
    pub fn start_ns(&self) -> Option<u64> {
        [
            self.accel.t_ns.first(),
            self.encoder.t_ns.first(),
            self.reference.as_ref().and_then(|r| r.t_ns.first()),
            self.truth.as_ref().and_then(|t| t.t_ns.first()),
        ]
        .into_iter()
        .flatten()
        .min()
        .copied()
    }

    /// Refuses timestamps that cannot be nanoseconds: a stream (accelerometer, encoder,
    /// reference) whose median positive interval is below [`MIN_PLAUSIBLE_INTERVAL_NS`], or
    /// whose stamps (two or more) are all the same, is [`Error::ImplausibleTimestamps`], whose message names the
    /// unit the stamps look like (integer milliseconds give a median interval of 1 ns at
    /// 1 kHz). Every front end checks a run with this before fusing or tuning it.
    pub fn check_time_unit(&self) -> Result<()> {
        check_time_unit("accel", &self.accel.t_ns)?;
        check_time_unit("encoder", &self.encoder.t_ns)?;
        if let Some(r) = &self.reference {
            check_time_unit("reference", &r.t_ns)?;
        }
        Ok(())
    }

    /// Marks every sample that holds a non-finite number invalid. This is the core's one
    /// policy for NaN and infinity in recorded data: a non-finite value is a missing sample,
    /// never a number (the fusion filter skips, counts and flags it, and the run file stores
    /// such a sample as invalid).
    pub fn invalidate_non_finite(&mut self) {
        let a = &mut self.accel;
        for (i, v) in a.valid.iter_mut().enumerate() {
            let finite = |c: &Option<Vec<f64>>| {
                c.as_ref()
                    .is_none_or(|c| c.get(i).is_some_and(|x| x.is_finite()))
            };
            if !(a.accel_mps2.get(i).is_some_and(|x| x.is_finite())
                && finite(&a.cross_y_mps2)
                && finite(&a.cross_z_mps2)
                && finite(&a.temperature_c))
            {
                *v = false;
            }
        }
        let streams = core::iter::once(&mut self.encoder).chain(self.reference.as_mut());
        for s in streams {
            for (v, p) in s.valid.iter_mut().zip(&s.position_m) {
                *v &= p.is_finite();
            }
        }
    }

    /// True when the two runs hold what a run file stores alike: the strut name, every
    /// timestamp, validity flag and count, the values of the valid samples bit for bit, the
    /// ground truth, and the metadata in any order (a file's metadata record is a map). The
    /// values of invalid samples are not compared: the file does not keep a non-finite one
    /// (it stores 0.0), so a run and its file round trip compare equal.
    pub fn eq_stored(&self, other: &Run) -> bool {
        fn sorted(m: &[(String, String)]) -> Vec<(&str, &str)> {
            let mut v: Vec<(&str, &str)> =
                m.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
            v.sort_unstable();
            v
        }
        let (a, b) = (&self.accel, &other.accel);
        let accel = a.t_ns == b.t_ns
            && a.valid == b.valid
            && same_where_valid(&a.valid, &a.accel_mps2, &b.accel_mps2)
            && same_opt_where_valid(&a.valid, a.cross_y_mps2.as_ref(), b.cross_y_mps2.as_ref())
            && same_opt_where_valid(&a.valid, a.cross_z_mps2.as_ref(), b.cross_z_mps2.as_ref())
            && same_opt_where_valid(&a.valid, a.temperature_c.as_ref(), b.temperature_c.as_ref());
        let reference = match (&self.reference, &other.reference) {
            (None, None) => true,
            (Some(a), Some(b)) => same_position_stream(a, b),
            _ => false,
        };
        self.strut == other.strut
            && accel
            && same_position_stream(&self.encoder, &other.encoder)
            && reference
            && self.truth == other.truth
            && sorted(&self.metadata) == sorted(&other.metadata)
    }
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

    fn stamped(step_ns: u64, n: u64) -> Run {
        let t: Vec<u64> = (0..n).map(|i| i * step_ns).collect();
        let k = t.len();
        Run {
            accel: AccelStream {
                t_ns: t.clone(),
                accel_mps2: vec![0.0; k],
                valid: vec![true; k],
                ..AccelStream::default()
            },
            encoder: PositionStream {
                t_ns: t,
                position_m: vec![0.0; k],
                valid: vec![true; k],
                count: None,
            },
            ..Run::default()
        }
    }

    #[test]
    fn time_unit_refuses_milliseconds_and_seconds_and_names_them() {
        use alloc::string::ToString;
        assert!(stamped(1_000_000, 100).check_time_unit().is_ok()); // 1 kHz in ns
        assert!(
            stamped(MIN_PLAUSIBLE_INTERVAL_NS, 100)
                .check_time_unit()
                .is_ok()
        );
        let ms = stamped(1, 100).check_time_unit().unwrap_err();
        assert!(matches!(
            ms,
            Error::ImplausibleTimestamps {
                stream: "accel",
                median_interval_ns: 1
            }
        ));
        assert!(ms.to_string().contains("milliseconds"));
        let us = stamped(100, 100).check_time_unit().unwrap_err(); // 10 kHz in µs
        assert!(us.to_string().contains("microseconds"), "{us}");
        let s = stamped(0, 100).check_time_unit().unwrap_err(); // all in one second
        assert!(s.to_string().contains("seconds"), "{s}");
        // Time that only goes back is the order check's business, one sample is nothing.
        let mut back = stamped(1_000_000, 3);
        back.accel.t_ns.reverse();
        assert!(back.check_time_unit().is_ok());
        assert!(stamped(1, 1).check_time_unit().is_ok());
    }

    #[test]
    fn non_finite_samples_become_invalid_and_stored_equality_ignores_their_values() {
        let mut r = stamped(1_000_000, 5);
        r.accel.accel_mps2[1] = f64::NAN;
        r.encoder.position_m[2] = f64::INFINITY;
        r.accel.temperature_c = Some(vec![20.0, 20.0, 20.0, f64::NAN, 20.0]);
        r.invalidate_non_finite();
        assert_eq!(r.accel.valid, [true, false, true, false, true]);
        assert_eq!(r.encoder.valid, [true, true, false, true, true]);
        // What a file gives back: 0.0 for the non-finite values.
        let mut stored = r.clone();
        stored.accel.accel_mps2[1] = 0.0;
        stored.encoder.position_m[2] = 0.0;
        stored.accel.temperature_c.as_mut().unwrap()[3] = 0.0;
        assert!(r.eq_stored(&stored) && stored.eq_stored(&r));
        assert_ne!(r, stored);
        stored.accel.accel_mps2[0] = 1e-300; // a valid value differs
        assert!(!r.eq_stored(&stored));
        let mut meta = r.clone();
        meta.metadata = vec![("a".into(), "1".into()), ("b".into(), "2".into())];
        let mut swapped = meta.clone();
        swapped.metadata.reverse();
        assert!(meta.eq_stored(&swapped) && !meta.eq_stored(&r));
        assert_eq!(r.start_ns(), Some(0));
        assert_eq!(Run::default().start_ns(), None);
    }
}
