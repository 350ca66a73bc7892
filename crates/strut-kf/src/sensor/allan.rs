//! Overlapping Allan deviation of accelerometer data and the IEEE Std 952/1293 noise terms.
//!
//! # Semantics (allantools `oadev(data, rate, data_type="freq", taus)`)
//!
//! The input is a "frequency" series `y[0..N]` (here: acceleration samples, m/s²) taken at
//! `rate_hz`. As allantools does, it is integrated to a phase series of `N + 1` points,
//! `x[0] = 0`, `x[k] = Σ_{i<k} (y[i] − ȳ)/rate` (the mean is removed first for precision; the
//! second difference below is blind to it). For an averaging factor `m` (τ = m/rate),
//!
//! ```text
//! σ²(τ) = Σ_{j=0}^{n−1} (x[j+2m] − 2·x[j+m] + x[j])² / (2·τ²·n),   n = N + 1 − 2m
//! ```
//!
//! Given taus become `m = round_half_even(τ·rate)`; values with `m = 0` or `m ≥ N + 1` are
//! dropped, the rest sorted and de-duplicated, and points with `n ≤ 1` dropped (allantools
//! `tau_generator` + `remove_small_ns`). Automatic taus are octaves `m = 1, 2, 4, …`. The
//! reported error `adev_err = σ/√n` is allantools' `ade`.
//!
//! Differences from allantools, by design: NaN or infinite samples are an error
//! ([`Error::NonFinite`]) where allantools trims leading/trailing NaNs; a non-positive or NaN
//! tau is an error where allantools drops it.
//!
//! # Noise terms (IEEE Std 952 Annex C, 1293)
//!
//! For acceleration data in m/s²: quantisation `Q` (m/s, slope −1, `σ = √3·Q/τ`), velocity
//! random walk `N` (m/s/√s = m/s²/√Hz, slope −½, read at τ = 1 s), bias instability `B`
//! (m/s², flat, `B = σ_min/0.664`), rate random walk `K` (m/s²/√s, slope +½, read at τ = 3 s,
//! `σ = K·√(τ/3)`). See [`fit_noise_terms`].
//!
//! Everything here is `f64` (offline analysis); the core needs no allocation: outputs go to
//! caller slices, with `Vec`-returning helpers behind the `alloc` feature.

use crate::error::{Error, Result};
use crate::num::sqrt;

// f64 math through nalgebra's trait, so that it works with `std` and with `libm` alike.
fn ln(x: f64) -> f64 {
    <f64 as nalgebra::ComplexField>::ln(x)
}
fn floor(x: f64) -> f64 {
    <f64 as nalgebra::ComplexField>::floor(x)
}

/// Bias-instability factor of IEEE Std 952: `B = σ_min / 0.664` (√(2·ln 2/π)).
pub const BIAS_INSTABILITY_FACTOR: f64 = 0.664;

/// One point of an Allan-deviation curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdevPoint {
    /// Averaging time τ = m/rate, s.
    pub tau_s: f64,
    /// Averaging factor m (samples).
    pub m: usize,
    /// Overlapping Allan deviation, in the unit of the data (m/s² for acceleration).
    pub adev: f64,
    /// allantools' error estimate `adev/√n`, same unit.
    pub adev_err: f64,
    /// Number of second differences summed, `n = N + 1 − 2m`.
    pub n: usize,
}

/// Dominant noise type at a point, for the equivalent degrees of freedom ([`edf_oadev`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NoiseType {
    /// White frequency noise (slope −½: the accelerometer's velocity random walk).
    WhiteFm,
    /// Flicker frequency noise (flat: bias instability).
    FlickerFm,
    /// Random-walk frequency noise (slope +½: rate random walk).
    RandomWalkFm,
}

/// Round half to even (numpy's `round`), for the τ → m conversion.
fn round_half_even(x: f64) -> f64 {
    let r = floor(x);
    let d = x - r;
    let r_is_odd = floor(r * 0.5) * 2.0 < r;
    if d > 0.5 || (d >= 0.5 && r_is_odd) {
        r + 1.0
    } else {
        r
    }
}

fn check_rate(rate_hz: f64) -> Result<f64> {
    if rate_hz.is_finite() && rate_hz > 0.0 {
        Ok(rate_hz)
    } else {
        Err(Error::InvalidParameter {
            what: "rate_hz must be finite and > 0",
        })
    }
}

/// Integrates a frequency series to phase exactly as allantools `frequency2phase`:
/// `phase_out[0] = 0`, `phase_out[k+1] = phase_out[k] + (y[k] − ȳ)/rate`.
/// `phase_out.len()` must be `freq.len() + 1`.
pub fn freq_to_phase(freq: &[f64], rate_hz: f64, phase_out: &mut [f64]) -> Result<()> {
    let rate = check_rate(rate_hz)?;
    if phase_out.len() != freq.len() + 1 {
        return Err(Error::LengthMismatch {
            expected: freq.len() + 1,
            got: phase_out.len(),
        });
    }
    if freq.is_empty() {
        return Err(Error::TooShort { needed: 1, got: 0 });
    }
    if freq.iter().any(|v| !v.is_finite()) {
        return Err(Error::NonFinite { what: "freq" });
    }
    let mean = pairwise_sum(freq) / freq.len() as f64;
    let dt = 1.0 / rate;
    let mut acc = 0.0;
    phase_out[0] = 0.0;
    for (p, &y) in phase_out[1..].iter_mut().zip(freq) {
        acc += y - mean; // numpy cumsum of (y − mean), then × dt
        *p = acc * dt;
    }
    Ok(())
}

/// Pairwise summation (as numpy's `mean` uses), error O(log N·ε).
fn pairwise_sum(v: &[f64]) -> f64 {
    if v.len() <= 128 {
        v.iter().sum()
    } else {
        let h = v.len() / 2;
        pairwise_sum(&v[..h]) + pairwise_sum(&v[h..])
    }
}

/// Overlapping ADEV at one averaging factor `m` from a phase series (`N + 1` points, as made
/// by [`freq_to_phase`]). Needs `n = len − 2m ≥ 2`, else [`Error::TooShort`].
pub fn oadev_phase_m(phase: &[f64], rate_hz: f64, m: usize) -> Result<AdevPoint> {
    let rate = check_rate(rate_hz)?;
    if m == 0 {
        return Err(Error::InvalidParameter {
            what: "averaging factor m must be >= 1",
        });
    }
    let needed = m.saturating_mul(2).saturating_add(2);
    if phase.len() < needed {
        return Err(Error::TooShort {
            needed,
            got: phase.len(),
        });
    }
    let n = phase.len() - 2 * m;
    let mut s = 0.0;
    for j in 0..n {
        let v = phase[j + 2 * m] - 2.0 * phase[j + m] + phase[j];
        s += v * v;
    }
    let adev = sqrt(s / (2.0 * n as f64)) / m as f64 * rate;
    if !adev.is_finite() {
        return Err(Error::NonFinite { what: "phase" });
    }
    Ok(AdevPoint {
        tau_s: m as f64 / rate,
        m,
        adev,
        adev_err: adev / sqrt(n as f64),
        n,
    })
}

/// The octave averaging times `τ = 2^k/rate` with at least two second differences for a
/// series of `n_samples` frequency samples, written to `out`; returns how many were written
/// (at most `out.len()`; 64 always suffice).
pub fn octave_taus(n_samples: usize, rate_hz: f64, out: &mut [f64]) -> Result<usize> {
    let rate = check_rate(rate_hz)?;
    let mut k = 0;
    let mut m: usize = 1;
    while k < out.len() && n_samples + 1 >= 2 * m + 2 {
        out[k] = m as f64 / rate;
        k += 1;
        m = match m.checked_mul(2) {
            Some(v) => v,
            None => break,
        };
    }
    Ok(k)
}

/// Overlapping ADEV of a frequency series (acceleration, m/s²) at the given taus (s), with the
/// allantools semantics of the module docs. `phase_scratch` must hold `freq.len() + 1` values;
/// results go to `out` in increasing τ, and the count written is returned. Taus whose point
/// cannot be computed (m ≥ N + 1, or n ≤ 1) are skipped; if `out` is too short for all valid
/// taus, [`Error::LengthMismatch`] (nothing is lost silently).
pub fn oadev_freq_into(
    freq: &[f64],
    rate_hz: f64,
    taus_s: &[f64],
    phase_scratch: &mut [f64],
    out: &mut [AdevPoint],
) -> Result<usize> {
    let rate = check_rate(rate_hz)?;
    if freq.len() < 3 {
        return Err(Error::TooShort {
            needed: 3,
            got: freq.len(),
        });
    }
    if taus_s.iter().any(|t| !t.is_finite() || *t <= 0.0) {
        return Err(Error::InvalidParameter {
            what: "taus_s must be finite and > 0",
        });
    }
    freq_to_phase(freq, rate, phase_scratch)?;
    let n_phase = freq.len() + 1;
    // Collect valid m in `out` (unsorted), then sort and de-duplicate in place.
    let mut count = 0;
    let mut valid = 0;
    for &t in taus_s {
        let mf = round_half_even(t * rate);
        if mf < 1.0 || mf >= n_phase as f64 {
            continue;
        }
        let m = mf as usize;
        if 2 * m + 2 > n_phase {
            continue; // n = N + 1 − 2m ≤ 1: allantools' remove_small_ns
        }
        if out[..count].iter().any(|p| p.m == m) {
            continue;
        }
        valid += 1;
        if count < out.len() {
            out[count] = oadev_phase_m(phase_scratch, rate, m)?;
            count += 1;
        }
    }
    if valid > out.len() {
        return Err(Error::LengthMismatch {
            expected: valid,
            got: out.len(),
        });
    }
    // insertion sort by m (short lists)
    for i in 1..count {
        let mut j = i;
        while j > 0 && out[j - 1].m > out[j].m {
            out.swap(j - 1, j);
            j -= 1;
        }
    }
    Ok(count)
}

/// How the taus of [`oadev`] are chosen.
#[cfg(feature = "alloc")]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Taus<'a> {
    /// Octaves `m = 1, 2, 4, …` (allantools `taus="octave"`).
    Octave,
    /// These taus, s.
    Given(&'a [f64]),
}

/// Overlapping ADEV of a frequency series (allocating convenience over [`oadev_freq_into`]).
#[cfg(feature = "alloc")]
pub fn oadev(freq: &[f64], rate_hz: f64, taus: Taus<'_>) -> Result<alloc::vec::Vec<AdevPoint>> {
    use alloc::vec;
    let mut oct = [0.0; 64];
    let taus_s: &[f64] = match taus {
        Taus::Octave => {
            let k = octave_taus(freq.len(), rate_hz, &mut oct)?;
            &oct[..k]
        }
        Taus::Given(t) => t,
    };
    let mut phase = vec![0.0; freq.len() + 1];
    let blank = AdevPoint {
        tau_s: 0.0,
        m: 0,
        adev: 0.0,
        adev_err: 0.0,
        n: 0,
    };
    let mut out = vec![blank; taus_s.len()];
    let k = oadev_freq_into(freq, rate_hz, taus_s, &mut phase, &mut out)?;
    out.truncate(k);
    Ok(out)
}

/// Equivalent degrees of freedom of an overlapping Allan variance (Howe, Allan & Barnes 1981;
/// NIST SP 1065 Table 5), for `n_phase` phase points (`N + 1`) and averaging factor `m`.
pub fn edf_oadev(n_phase: usize, m: usize, noise: NoiseType) -> f64 {
    let n = n_phase as f64;
    let m = m.max(1) as f64;
    let e = match noise {
        NoiseType::WhiteFm => {
            (3.0 * (n - 1.0) / (2.0 * m) - 2.0 * (n - 2.0) / n) * 4.0 * m * m / (4.0 * m * m + 5.0)
        }
        NoiseType::FlickerFm => {
            if m <= 1.0 {
                2.0 * (n - 2.0) / (2.3 * n - 4.9)
            } else {
                5.0 * n * n / (4.0 * m * (n + 3.0 * m))
            }
        }
        NoiseType::RandomWalkFm => {
            (n - 2.0) / m * ((n - 1.0) * (n - 1.0) - 3.0 * m * (n - 1.0) + 4.0 * m * m)
                / ((n - 3.0) * (n - 3.0))
        }
    };
    e.max(1.0)
}

/// Confidence interval `(low, high)` of an Allan deviation `adev` with `edf` degrees of
/// freedom at `z` standard-normal σ (z = 1: 68.3 %, z = 1.96: 95 %): `adev·√(edf/χ²)` with the
/// χ² quantiles from the Wilson–Hilferty approximation (good to ~1 % for edf ≥ 3).
pub fn adev_ci(adev: f64, edf: f64, z: f64) -> (f64, f64) {
    let e = edf.max(1.0);
    let a = 2.0 / (9.0 * e);
    let q = |zz: f64| {
        let b = (1.0 - a + zz * sqrt(a)).max(1e-6);
        e * b * b * b
    };
    let chi_hi = q(z);
    let chi_lo = q(-z);
    (adev * sqrt(e / chi_hi), adev * sqrt(e / chi_lo))
}

/// One noise term read off an Allan curve, with where it was read and its interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseTerm {
    /// Value, in `unit`.
    pub value: f64,
    /// 1-σ (68.3 %) interval of `value` (low, high), same unit, from the edf of the point read.
    pub ci68: (f64, f64),
    /// 2-σ (95.4 %) interval of `value` (low, high), same unit.
    pub ci95: (f64, f64),
    /// τ of the Allan point the term was read from, s.
    pub tau_s: f64,
    /// Unit of `value` for acceleration data in m/s².
    pub unit: &'static str,
}

/// The IEEE noise terms of an accelerometer Allan curve ([`fit_noise_terms`]); `None` where
/// the curve shows no region of that slope.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseTerms {
    /// Quantisation noise `Q`, m/s (slope −1, `σ(τ) = √3·Q/τ`).
    pub quantisation: Option<NoiseTerm>,
    /// Velocity random walk `N`, m/s/√s (= m/s²/√Hz) (slope −½, `σ(1 s)`).
    pub velocity_random_walk: Option<NoiseTerm>,
    /// Bias instability `B = σ_min/0.664`, m/s² (minimum of the curve, if interior).
    pub bias_instability: Option<NoiseTerm>,
    /// Rate random walk `K`, m/s²/√s (slope +½, `σ(3 s)`).
    pub rate_random_walk: Option<NoiseTerm>,
}

/// Half-width of the slope window of [`fit_noise_terms`]: a log-log slope counts as −1, −½ or
/// +½ when within ±0.2 of it.
pub const SLOPE_TOLERANCE: f64 = 0.2;

/// Reads the IEEE Std 952 noise terms off an Allan curve (points in increasing τ, e.g. from
/// [`oadev_freq_into`] with octave taus), for a series of `n_samples` samples.
///
/// Method (documented so that it can be judged):
/// the local log-log slope at point `i` is taken between points `i` and `i+1` (the last point
/// uses its left neighbour). `Q` is read at the first point of slope `−1 ± 0.2`, `N` at the
/// first point of slope `−½ ± 0.2`, each by the line of that slope through the point
/// (`Q = σ·τ/√3`, `N = σ·√τ`, i.e. σ of the line at τ = 1 s); `B` is `σ_min/0.664` at the
/// minimum of the curve when the minimum is interior (not the first or last point); `K` is
/// read by the +½ line (`K = σ·√(3/τ)`, σ of the line at τ = 3 s) through the first point at
/// `τ ≥ 4·τ_min` whose left neighbour is lower (beyond the minimum the long-τ points are too
/// noisy for a local slope; 4·τ_min keeps the white part there small), or, when the curve has
/// no interior minimum, through the last point of slope `+½ ± 0.2`. Each term's interval is the 1-σ χ² interval of the point it was read from, with
/// the edf of the noise type of that slope ([`edf_oadev`]; quantisation uses white FM as a
/// conservative stand-in). The minimum of noisy points is biased low by a fraction of its
/// interval; a flat region is better served by a fit over it.
pub fn fit_noise_terms(points: &[AdevPoint], n_samples: usize) -> Result<NoiseTerms> {
    if points.len() < 2 {
        return Err(Error::TooShort {
            needed: 2,
            got: points.len(),
        });
    }
    for w in points.windows(2) {
        if w[1].tau_s <= w[0].tau_s || w[1].tau_s.is_nan() {
            return Err(Error::InvalidParameter {
                what: "points must be in strictly increasing tau",
            });
        }
    }
    if points.iter().any(|p| p.adev <= 0.0 || !p.adev.is_finite()) {
        return Err(Error::InvalidParameter {
            what: "adev values must be finite and > 0",
        });
    }
    let n_phase = n_samples + 1;
    let slope = |i: usize| {
        let (a, b) = if i + 1 < points.len() {
            (points[i], points[i + 1])
        } else {
            (points[i - 1], points[i])
        };
        ln(b.adev / a.adev) / ln(b.tau_s / a.tau_s)
    };
    let term = |i: usize, value_of: &dyn Fn(f64) -> f64, noise: NoiseType, unit| {
        let p = points[i];
        let edf = edf_oadev(n_phase, p.m, noise);
        let (lo, hi) = adev_ci(p.adev, edf, 1.0);
        let (lo2, hi2) = adev_ci(p.adev, edf, 2.0);
        NoiseTerm {
            value: value_of(p.adev),
            ci68: (value_of(lo), value_of(hi)),
            ci95: (value_of(lo2), value_of(hi2)),
            tau_s: p.tau_s,
            unit,
        }
    };
    let near = |i: usize, target: f64| (slope(i) - target).abs() <= SLOPE_TOLERANCE;
    let first = |target: f64| (0..points.len()).find(|&i| near(i, target));
    let last = |target: f64| (0..points.len()).rev().find(|&i| near(i, target));

    let quantisation = first(-1.0).map(|i| {
        let t = points[i].tau_s;
        term(i, &|s| s * t / sqrt(3.0), NoiseType::WhiteFm, "m/s")
    });
    let velocity_random_walk = first(-0.5).map(|i| {
        let t = points[i].tau_s;
        term(i, &|s| s * sqrt(t), NoiseType::WhiteFm, "m/s/sqrt(s)")
    });
    let (imin, _) = points
        .iter()
        .enumerate()
        .fold((0, f64::INFINITY), |(bi, bv), (i, p)| {
            if p.adev < bv { (i, p.adev) } else { (bi, bv) }
        });
    let interior = imin > 0 && imin + 1 < points.len();
    let bias_instability = interior.then(|| {
        term(
            imin,
            &|s| s / BIAS_INSTABILITY_FACTOR,
            NoiseType::FlickerFm,
            "m/s^2",
        )
    });
    // K: first point at τ ≥ 4·τ_min (the white/flicker part there is small) on a rising
    // curve; points further out have fewer degrees of freedom. Without a minimum (curve
    // rising from the start), the last point with slope +½ ± tolerance.
    let k_at = if interior {
        let t4 = 4.0 * points[imin].tau_s * (1.0 - 1e-12);
        (imin + 1..points.len()).find(|&i| points[i].tau_s >= t4 && slope(i - 1) > 0.0)
    } else {
        last(0.5)
    };
    let rate_random_walk = k_at.map(|i| {
        let t = points[i].tau_s;
        term(
            i,
            &|s| s * sqrt(3.0 / t),
            NoiseType::RandomWalkFm,
            "m/s^2/sqrt(s)",
        )
    });
    Ok(NoiseTerms {
        quantisation,
        velocity_random_walk,
        bias_instability,
        rate_random_walk,
    })
}

/// The fewest independent clusters `⌊n_samples / m⌋` an Allan point needs before
/// [`fit_noise_terms_min_clusters`] reads a term off it, by default (Python's
/// `allan_analysis`): with fewer, a point's σ is scattered by tens of percent (its 1-σ
/// interval widens as `1/√clusters`), and a slope between two such points is noise.
pub const MIN_INDEPENDENT_CLUSTERS: usize = 10;

/// The requested averaging times (s) that gave no point: a τ has a point when it rounds to
/// that point's cluster size `m` at `rate_hz`, as [`oadev`] rounds it (half to even); the
/// others were invalid or too long for the record and were dropped.
#[cfg(feature = "alloc")]
pub fn unused_taus(
    requested_s: &[f64],
    rate_hz: f64,
    points: &[AdevPoint],
) -> alloc::vec::Vec<f64> {
    requested_s
        .iter()
        .copied()
        .filter(|t| {
            !points
                .iter()
                .any(|p| (round_half_even(t * rate_hz) - p.m as f64).abs() < 0.5)
        })
        .collect()
}

/// [`fit_noise_terms`] on the points (a prefix of `points`, in increasing τ) that hold at least
/// `min_clusters` independent clusters `⌊n_samples / m⌋`; a term is never read off a point
/// with fewer. Returns the terms and how many points were used: the points from that index
/// on were dropped. With fewer than two points left every term is `None`.
///
/// # Errors
/// As [`fit_noise_terms`] for the points it uses.
pub fn fit_noise_terms_min_clusters(
    points: &[AdevPoint],
    n_samples: usize,
    min_clusters: usize,
) -> Result<(NoiseTerms, usize)> {
    let used = points
        .iter()
        .take_while(|p| n_samples / p.m.max(1) >= min_clusters)
        .count();
    if used < 2 {
        let none = NoiseTerms {
            quantisation: None,
            velocity_random_walk: None,
            bias_instability: None,
            rate_random_walk: None,
        };
        return Ok((none, used));
    }
    fit_noise_terms(&points[..used], n_samples).map(|t| (t, used))
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // rounding results are exact integers
mod tests {
    use super::*;

    #[test]
    fn rounding_matches_numpy() {
        assert_eq!(round_half_even(2.5), 2.0);
        assert_eq!(round_half_even(3.5), 4.0);
        assert_eq!(round_half_even(2.4999), 2.0);
        assert_eq!(round_half_even(0.5), 0.0);
        assert_eq!(round_half_even(1.5), 2.0);
    }
}
