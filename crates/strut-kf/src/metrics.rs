//! Accuracy of an estimate against a reference (the paper's evaluation against the laser
//! interferometer, Sec. IV): STD, RMS and maximum error, allocation-free.
//!
//! The reference is resampled to the estimate's timestamps by linear interpolation between its
//! two neighbouring **valid** samples. Estimate times outside the reference's span, or inside a
//! gap longer than `max_gap_ns` between valid reference samples, are not compared (and counted
//! in [`ErrorStats::skipped`]), so a reference with holes neither fails nor lies.
//!
//! "STD error" is the standard deviation of the error (its mean removed), as the paper reports;
//! RMS keeps the mean. Units are those of the inputs (m, or m/s for velocity).

use nalgebra::ComplexField;

use crate::error::{Error, Result};

/// Summary statistics of an error series.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ErrorStats {
    /// Number of compared samples.
    pub n: usize,
    /// Number of estimate samples not compared (outside the reference, in a gap, non-finite).
    pub skipped: usize,
    /// Mean error (estimate − reference).
    pub mean: f64,
    /// Standard deviation of the error (population, mean removed): the paper's "STD error".
    pub std: f64,
    /// Root mean square error.
    pub rms: f64,
    /// Largest absolute error.
    pub max_abs: f64,
}

/// Streaming accumulator of [`ErrorStats`] (Welford's algorithm).
#[derive(Debug, Clone, Copy, Default)]
pub struct ErrorAccumulator {
    n: usize,
    skipped: usize,
    mean: f64,
    m2: f64,
    sum_sq: f64,
    max_abs: f64,
}

impl ErrorAccumulator {
    /// An empty accumulator.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds one error value; a non-finite one is counted as skipped.
    pub fn push(&mut self, e: f64) {
        if !e.is_finite() {
            self.skipped += 1;
            return;
        }
        self.n += 1;
        let d = e - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (e - self.mean);
        self.sum_sq += e * e;
        self.max_abs = self.max_abs.max(e.abs());
    }

    /// Counts one sample that could not be compared.
    pub fn skip(&mut self) {
        self.skipped += 1;
    }

    /// The statistics so far. [`Error::TooShort`] when nothing was compared.
    pub fn finish(&self) -> Result<ErrorStats> {
        if self.n == 0 {
            return Err(Error::TooShort { needed: 1, got: 0 });
        }
        let n = self.n as f64;
        Ok(ErrorStats {
            n: self.n,
            skipped: self.skipped,
            mean: self.mean,
            std: ComplexField::sqrt((self.m2 / n).max(0.0)),
            rms: ComplexField::sqrt(self.sum_sq / n),
            max_abs: self.max_abs,
        })
    }
}

/// Statistics of `estimate − reference` with the reference linearly interpolated to the
/// estimate's times.
///
/// `est_t_ns`/`est` and `ref_t_ns`/`ref_v` are time series (ns, non-decreasing); `ref_valid`
/// marks usable reference samples (`None`: all). Interpolation only bridges valid reference
/// samples at most `max_gap_ns` apart.
///
/// # Errors
/// [`Error::LengthMismatch`] for inconsistent lengths, [`Error::NonMonotonicTime`] when either
/// time series goes backwards, [`Error::TooShort`] when no sample could be compared.
pub fn compare_to_reference(
    est_t_ns: &[u64],
    est: &[f64],
    ref_t_ns: &[u64],
    ref_v: &[f64],
    ref_valid: Option<&[bool]>,
    max_gap_ns: u64,
) -> Result<ErrorStats> {
    if est.len() != est_t_ns.len() {
        return Err(Error::LengthMismatch {
            expected: est_t_ns.len(),
            got: est.len(),
        });
    }
    if ref_v.len() != ref_t_ns.len() {
        return Err(Error::LengthMismatch {
            expected: ref_t_ns.len(),
            got: ref_v.len(),
        });
    }
    if let Some(v) = ref_valid
        && v.len() != ref_t_ns.len()
    {
        return Err(Error::LengthMismatch {
            expected: ref_t_ns.len(),
            got: v.len(),
        });
    }
    for (name_idx, t) in [est_t_ns, ref_t_ns].into_iter().enumerate() {
        if let Some(i) = t.windows(2).position(|w| w[1] < w[0]) {
            let _ = name_idx;
            return Err(Error::NonMonotonicTime { index: i + 1 });
        }
    }
    let usable = |j: usize| ref_valid.is_none_or(|v| v[j]) && ref_v[j].is_finite();
    let mut acc = ErrorAccumulator::new();
    // `lo` is the last usable reference sample at or before the estimate's time.
    let mut lo: Option<usize> = None;
    let mut j = 0usize; // next reference sample to consider
    for (&t, &e) in est_t_ns.iter().zip(est) {
        while j < ref_t_ns.len() && ref_t_ns[j] <= t {
            if usable(j) {
                lo = Some(j);
            }
            j += 1;
        }
        let Some(a) = lo else {
            acc.skip();
            continue;
        };
        let r = if ref_t_ns[a] == t {
            ref_v[a]
        } else {
            // next usable sample after t
            let mut b = j;
            while b < ref_t_ns.len() && !usable(b) {
                b += 1;
            }
            if b >= ref_t_ns.len() || ref_t_ns[b] - ref_t_ns[a] > max_gap_ns {
                acc.skip();
                continue;
            }
            let w = (t - ref_t_ns[a]) as f64 / (ref_t_ns[b] - ref_t_ns[a]) as f64;
            ref_v[a] + w * (ref_v[b] - ref_v[a])
        };
        acc.push(e - r);
    }
    acc.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolated_reference_gives_exact_stats() {
        // Reference: a line sampled every 10 ns; estimate: the line + alternating ±1 at 5 ns.
        let ref_t: [u64; 11] = core::array::from_fn(|i| 10 * i as u64);
        let ref_v: [f64; 11] = core::array::from_fn(|i| 2.0 * i as f64);
        let est_t: [u64; 20] = core::array::from_fn(|i| 5 * i as u64);
        let est: [f64; 20] =
            core::array::from_fn(|i| i as f64 + if i % 2 == 0 { 1.0 } else { -1.0 });
        let s = compare_to_reference(&est_t, &est, &ref_t, &ref_v, None, 10).unwrap();
        assert_eq!(s.n, 20);
        assert!(s.mean.abs() < 1e-12);
        assert!((s.std - 1.0).abs() < 1e-12);
        assert!((s.rms - 1.0).abs() < 1e-12);
        assert!((s.max_abs - 1.0).abs() < 1e-12);
    }

    #[test]
    fn gaps_and_outside_span_are_skipped() {
        let ref_t = [0u64, 10, 20, 30, 40];
        let ref_v = [0.0, 1.0, 2.0, 3.0, 4.0];
        let valid = [true, true, false, true, true];
        let est_t = [5u64, 15, 25, 35, 45];
        let est = [0.5, 1.5, 2.5, 3.5, 4.5];
        // 10 → 30 is a 20 ns gap: with max_gap 10 the samples at 15 and 25 are skipped.
        let s = compare_to_reference(&est_t, &est, &ref_t, &ref_v, Some(&valid), 10).unwrap();
        assert_eq!((s.n, s.skipped), (2, 3));
        let s = compare_to_reference(&est_t, &est, &ref_t, &ref_v, Some(&valid), 20).unwrap();
        assert_eq!((s.n, s.skipped), (4, 1));
        assert!(s.max_abs < 1e-12);
    }

    #[test]
    fn bad_input() {
        assert!(matches!(
            compare_to_reference(&[0, 1], &[0.0], &[0], &[0.0], None, 1),
            Err(Error::LengthMismatch { .. })
        ));
        assert!(matches!(
            compare_to_reference(&[1, 0], &[0.0, 0.0], &[0], &[0.0], None, 1),
            Err(Error::NonMonotonicTime { index: 1 })
        ));
        assert!(matches!(
            compare_to_reference(&[0], &[0.0], &[5], &[0.0], None, 1),
            Err(Error::TooShort { .. })
        ));
    }
}
