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

/// The largest reference gap an accuracy interpolates across by default, ns (20 ms): the
/// paper's evaluation, and every accuracy this project reports (`strut fuse`, `strut tune`,
/// `strut_kf.evaluate`, the plots). Each of them takes another gap as an option.
pub const DEFAULT_MAX_REFERENCE_GAP_NS: u64 = 20_000_000;

/// The checks of [`compare_to_reference`] on its inputs, for callers of
/// [`for_each_reference_error`] (which only reads within bounds and does not repeat them).
///
/// # Errors
/// [`Error::LengthMismatch`] for inconsistent lengths, [`Error::NonMonotonicTime`] when either
/// time series goes backwards.
pub fn check_reference_inputs(
    est_t_ns: &[u64],
    est: &[f64],
    ref_t_ns: &[u64],
    ref_v: &[f64],
    ref_valid: Option<&[bool]>,
) -> Result<()> {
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
    for t in [est_t_ns, ref_t_ns] {
        if let Some(i) = t.windows(2).position(|w| w[1] < w[0]) {
            return Err(Error::NonMonotonicTime { index: i + 1 });
        }
    }
    Ok(())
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
    check_reference_inputs(est_t_ns, est, ref_t_ns, ref_v, ref_valid)?;
    let mut acc = ErrorAccumulator::new();
    for_each_reference_error(
        est_t_ns,
        est,
        ref_t_ns,
        ref_v,
        ref_valid,
        max_gap_ns,
        |_, e| match e {
            Some(e) => acc.push(e),
            None => acc.skip(),
        },
    );
    acc.finish()
}

/// The one reference interpolator: calls `f(i, Some(est[i] − reference(t_i)))` for every
/// estimate with the reference linearly interpolated to its time (bridging valid, finite
/// samples at most `max_gap_ns` apart; a sample at the estimate's time is used as it is), and
/// `f(i, None)` for an estimate the reference cannot be resampled at. The inputs must be
/// checked as [`compare_to_reference`] checks them (equal lengths, non-decreasing times);
/// this function only reads within bounds.
pub fn for_each_reference_error(
    est_t_ns: &[u64],
    est: &[f64],
    ref_t_ns: &[u64],
    ref_v: &[f64],
    ref_valid: Option<&[bool]>,
    max_gap_ns: u64,
    mut f: impl FnMut(usize, Option<f64>),
) {
    let nr = ref_t_ns.len().min(ref_v.len());
    let usable = |j: usize| {
        ref_valid.is_none_or(|v| v.get(j).copied().unwrap_or(false)) && ref_v[j].is_finite()
    };
    // `lo` is the last usable reference sample at or before the estimate's time.
    let mut lo: Option<usize> = None;
    let mut j = 0usize; // next reference sample to consider
    for (i, (&t, &e)) in est_t_ns.iter().zip(est).enumerate() {
        while j < nr && ref_t_ns[j] <= t {
            if usable(j) {
                lo = Some(j);
            }
            j += 1;
        }
        let Some(a) = lo else {
            f(i, None);
            continue;
        };
        let r = if ref_t_ns[a] == t {
            ref_v[a]
        } else {
            // next usable sample after t
            let mut b = j;
            while b < nr && !usable(b) {
                b += 1;
            }
            if b >= nr || ref_t_ns[b].saturating_sub(ref_t_ns[a]) > max_gap_ns {
                f(i, None);
                continue;
            }
            let w = (t - ref_t_ns[a]) as f64 / (ref_t_ns[b] - ref_t_ns[a]) as f64;
            ref_v[a] + w * (ref_v[b] - ref_v[a])
        };
        f(i, Some(e - r));
    }
}

/// Streaming, allocation-free form of [`compare_to_reference`], for estimates and reference
/// samples that arrive as streams (the `strut fuse` pipeline).
///
/// It keeps the last usable reference sample (valid and finite) and up to `CAP` estimates that
/// wait for the next usable reference sample, then resamples the reference to each estimate's
/// time exactly as [`compare_to_reference`] does (linear interpolation between the two
/// neighbouring usable samples, bridging at most `max_gap_ns`; an estimate at the time of a
/// reference sample uses that sample) and feeds the errors into an [`ErrorAccumulator`].
///
/// **Order.** Estimates in non-decreasing time, reference samples in non-decreasing time, and
/// every estimate stamped *before* a reference sample pushed before that sample (estimates may
/// run ahead of the reference by up to `CAP` samples; an estimate at the same time as a
/// reference sample may come before or after it). A sample out of order is counted in
/// [`out_of_order`](Self::out_of_order) and ignored (an estimate is counted as skipped too).
/// An estimate that finds the queue full is skipped and counted in
/// [`overflowed`](Self::overflowed): choose `CAP` above the number of estimates between two
/// reference samples. With enough capacity the result equals [`compare_to_reference`]'s on
/// the same data (see the tests).
///
/// ```
/// use strut_kf::strut::metrics::ReferenceComparator;
///
/// let mut c = ReferenceComparator::<16>::new(10);
/// c.push_reference(0, 0.0, true);
/// c.push_estimate(5, 0.6); // the reference at 5 ns will be 0.5
/// c.push_reference(10, 1.0, true);
/// let s = c.finish().unwrap();
/// assert_eq!(s.n, 1);
/// assert!((s.mean - 0.1).abs() < 1e-12);
/// ```
#[derive(Debug, Clone)]
pub struct ReferenceComparator<const CAP: usize> {
    max_gap_ns: u64,
    /// The last usable reference sample (time, value).
    last_ref: Option<(u64, f64)>,
    /// The time of the last reference sample pushed (usable or not), for the order check.
    last_ref_t: Option<u64>,
    last_est_t: Option<u64>,
    /// Ring buffer of estimates waiting for the next usable reference sample.
    pending: [(u64, f64); CAP],
    head: usize,
    len: usize,
    acc: ErrorAccumulator,
    overflowed: usize,
    out_of_order: usize,
}

impl<const CAP: usize> ReferenceComparator<CAP> {
    /// An empty comparator that interpolates across at most `max_gap_ns` between usable
    /// reference samples.
    pub fn new(max_gap_ns: u64) -> Self {
        Self {
            max_gap_ns,
            last_ref: None,
            last_ref_t: None,
            last_est_t: None,
            pending: [(0, 0.0); CAP],
            head: 0,
            len: 0,
            acc: ErrorAccumulator::new(),
            overflowed: 0,
            out_of_order: 0,
        }
    }

    /// One estimate `value` at `t_ns`.
    pub fn push_estimate(&mut self, t_ns: u64, value: f64) {
        // Behind its own stream, or behind a reference sample it should have preceded.
        if self.last_est_t.is_some_and(|t| t_ns < t) || self.last_ref_t.is_some_and(|t| t_ns < t) {
            self.out_of_order += 1;
            self.acc.skip();
            return;
        }
        self.last_est_t = Some(t_ns);
        match self.last_ref {
            // At the time of a usable reference sample: that sample (nothing can be pending,
            // as pending estimates are later than the last usable reference sample).
            Some((ta, va)) if ta == t_ns => self.acc.push(value - va),
            _ => {
                if self.len == CAP {
                    self.overflowed += 1;
                    self.acc.skip();
                } else {
                    self.pending[(self.head + self.len) % CAP] = (t_ns, value);
                    self.len += 1;
                }
            }
        }
    }

    /// One reference sample `value` at `t_ns`, `valid` as recorded (a non-finite value is not
    /// usable either).
    pub fn push_reference(&mut self, t_ns: u64, value: f64, valid: bool) {
        if self.last_ref_t.is_some_and(|t| t_ns < t) {
            self.out_of_order += 1;
            return;
        }
        self.last_ref_t = Some(t_ns);
        if !(valid && value.is_finite()) {
            return;
        }
        while self.len > 0 {
            let (t, e) = self.pending[self.head];
            if t > t_ns {
                break;
            }
            self.head = (self.head + 1) % CAP;
            self.len -= 1;
            if t == t_ns {
                self.acc.push(e - value);
                continue;
            }
            match self.last_ref {
                Some((ta, va)) if t_ns - ta <= self.max_gap_ns => {
                    let w = (t - ta) as f64 / (t_ns - ta) as f64;
                    self.acc.push(e - (va + w * (value - va)));
                }
                _ => self.acc.skip(),
            }
        }
        self.last_ref = Some((t_ns, value));
    }

    /// Estimates still waiting for a reference sample.
    pub fn pending(&self) -> usize {
        self.len
    }

    /// Estimates skipped because the queue was full.
    pub fn overflowed(&self) -> usize {
        self.overflowed
    }

    /// Samples (of either stream) that went back in time and were ignored.
    pub fn out_of_order(&self) -> usize {
        self.out_of_order
    }

    /// The statistics: the estimates still pending have no reference sample after them and
    /// count as skipped. [`Error::TooShort`] when nothing was compared.
    pub fn finish(&self) -> Result<ErrorStats> {
        let mut acc = self.acc;
        for _ in 0..self.len {
            acc.skip();
        }
        acc.finish()
    }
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

    /// Feeds `est` and `ref` through the comparator in merged time order, with the estimates
    /// running `lead` samples ahead (estimates at equal times first when `est_first`).
    fn streamed<const CAP: usize>(
        est_t: &[u64],
        est: &[f64],
        ref_t: &[u64],
        ref_v: &[f64],
        valid: &[bool],
        max_gap: u64,
        est_first: bool,
    ) -> (Result<ErrorStats>, usize) {
        let mut c = ReferenceComparator::<CAP>::new(max_gap);
        let (mut i, mut j) = (0, 0);
        while i < est_t.len() || j < ref_t.len() {
            let take_est = j >= ref_t.len()
                || (i < est_t.len()
                    && (est_t[i] < ref_t[j] || (est_first && est_t[i] == ref_t[j])));
            if take_est {
                c.push_estimate(est_t[i], est[i]);
                i += 1;
            } else {
                c.push_reference(ref_t[j], ref_v[j], valid[j]);
                j += 1;
            }
        }
        (c.finish(), c.overflowed())
    }

    #[test]
    fn streaming_comparator_equals_batch() {
        // Irregular reference with invalid and non-finite samples and a long gap; estimates on
        // their own irregular grid, some at reference times, some before and after its span.
        let mut x = 12345u64;
        let mut rnd = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        let mut ref_t = [0u64; 200];
        let mut ref_v = [0.0; 200];
        let mut valid = [true; 200];
        let mut t = 1000;
        for k in 0..200 {
            t += 5 + rnd() % 20 + if k == 90 { 400 } else { 0 };
            ref_t[k] = t;
            ref_v[k] = (t as f64 * 1e-2).sin();
            valid[k] = rnd() % 10 != 0;
            if k == 50 {
                ref_v[k] = f64::NAN;
            }
        }
        let mut est_t = [0u64; 700];
        let mut est = [0.0; 700];
        let mut t = 900;
        for k in 0..700 {
            t += rnd() % 9;
            if k % 37 == 0 {
                t = t.max(ref_t[(k / 4).min(199)]);
            }
            est_t[k] = t;
            est[k] = (t as f64 * 1e-2).sin() + (rnd() % 1000) as f64 * 1e-4;
        }
        for max_gap in [10, 30, 1000] {
            let batch =
                compare_to_reference(&est_t, &est, &ref_t, &ref_v, Some(&valid), max_gap).unwrap();
            for est_first in [true, false] {
                let (s, over) =
                    streamed::<64>(&est_t, &est, &ref_t, &ref_v, &valid, max_gap, est_first);
                let s = s.unwrap();
                assert_eq!(over, 0);
                assert_eq!((s.n, s.skipped), (batch.n, batch.skipped), "gap {max_gap}");
                for (a, b) in [
                    (s.mean, batch.mean),
                    (s.std, batch.std),
                    (s.rms, batch.rms),
                    (s.max_abs, batch.max_abs),
                ] {
                    assert!((a - b).abs() <= 1e-12 * b.abs().max(1.0), "{s:?} {batch:?}");
                }
            }
        }
        // Too small a queue: counted, never wrong.
        let (s, over) = streamed::<2>(&est_t, &est, &ref_t, &ref_v, &valid, 1000, true);
        let s = s.unwrap();
        assert!(over > 0);
        assert_eq!(s.n + s.skipped, est_t.len());
    }

    #[test]
    fn streaming_comparator_matches_the_batch_unit_cases() {
        let ref_t = [0u64, 10, 20, 30, 40];
        let ref_v = [0.0, 1.0, 2.0, 3.0, 4.0];
        let valid = [true, true, false, true, true];
        let est_t = [5u64, 15, 25, 35, 45];
        let est = [0.5, 1.5, 2.5, 3.5, 4.5];
        for (gap, n, skipped) in [(10, 2, 3), (20, 4, 1)] {
            let (s, _) = streamed::<8>(&est_t, &est, &ref_t, &ref_v, &valid, gap, true);
            let s = s.unwrap();
            assert_eq!((s.n, s.skipped), (n, skipped));
        }
        let mut c = ReferenceComparator::<4>::new(1);
        c.push_estimate(0, 0.0);
        c.push_reference(5, 0.0, true);
        assert!(matches!(c.finish(), Err(Error::TooShort { .. })));
        c.push_reference(1, 0.0, true);
        c.push_estimate(6, 0.0);
        c.push_estimate(2, 0.0); // behind its stream
        c.push_reference(9, 0.0, false);
        c.push_estimate(8, 0.0); // behind a reference sample
        assert_eq!(c.out_of_order(), 3);
        assert_eq!(c.pending(), 1);
    }
}
