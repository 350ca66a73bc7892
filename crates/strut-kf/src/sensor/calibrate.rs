//! Pre-correction of the predictable errors (Fig. 5): bias from static segments, scale factor
//! and misalignment from a multi-position (tumble) set, and scale factor and offset from a
//! moving run against the encoder.
//!
//! All estimates come with their standard uncertainty (1 σ) from least squares, the residual
//! variance standing in for the unknown noise variance (`s² = RSS/(n − p)`, `dof = n − p`).
//! The uncertainties assume independent residuals: the static mean treats samples as white
//! (bias drift within a segment makes it optimistic), the encoder fit uses non-overlapping
//! windows so that its residuals are independent. For small `dof` use Student's t with
//! [`Estimate::dof`] rather than a normal quantile.
//!
//! Everything here is offline analysis on `f64` slices; nothing allocates.
//!
//! # Model (see [`crate::sensor::accel`])
//!
//! At rest with the sensing axis inclined by θ: `a_M = K_sf·g·sin θ + b_a + w`, so the static
//! mean is `b_a + K_sf·e_gx = K_sf·δa_p` (eq. (3), at `T_ref`). In a tumble the axis is set to
//! known angles `θ_i` and mounted with an unknown misalignment `δ`:
//! `m_i = K·g·sin(θ_i + δ) + b = α·g·sin θ_i + β·g·cos θ_i + b` with `α = K cos δ`,
//! `β = K sin δ`, solved linearly, then `K = √(α² + β²)`, `δ = atan2(β, α)` (uncertainty by
//! first-order propagation). In a moving run `a_M = K·a_R + c`, `c = b + K·g·sin θ` against the
//! encoder-derived `a_R`.

use nalgebra::{Matrix3, Vector3};

use crate::error::{Error, Result};

use crate::num::sqrt;

/// An estimate and its standard uncertainty.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Estimated value (unit given where it is returned).
    pub value: f64,
    /// Standard uncertainty (1 σ), same unit.
    pub std_unc: f64,
    /// Degrees of freedom of the residual variance behind `std_unc`.
    pub dof: usize,
}

/// A half-open sample range `[start, end)` in which the sensor was found (or declared) static.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Segment {
    /// First sample.
    pub start: usize,
    /// One past the last sample.
    pub end: usize,
}

impl Segment {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.end.saturating_sub(self.start)
    }
    /// `true` when empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Parameters of the moving-variance static detector ([`detect_static`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StaticDetector {
    /// Window length, samples (≥ 2). A window `[j, j + window)` is quiet when the sample
    /// variance of its acceleration is below `threshold_mps2_sq`.
    pub window: usize,
    /// Variance threshold, (m/s²)². A good choice is a few times the noise variance
    /// (e.g. `(2·σ_w)²`): white noise alone then passes, motion does not.
    pub threshold_mps2_sq: f64,
    /// Minimum length of a reported segment, samples.
    pub min_len: usize,
}

/// Finds the static segments of a run: the union of all quiet windows (see
/// [`StaticDetector`]), keeping the pieces of at least `min_len` samples. Writes them to `out`
/// in order and returns how many; [`Error::NotFound`] when there is none, and
/// [`Error::LengthMismatch`] when `out` is too short. O(N), running sums (shifted by the first
/// sample for precision).
pub fn detect_static(
    accel_mps2: &[f64],
    det: &StaticDetector,
    out: &mut [Segment],
) -> Result<usize> {
    let w = det.window;
    if w < 2 || !det.threshold_mps2_sq.is_finite() || det.threshold_mps2_sq <= 0.0 {
        return Err(Error::InvalidParameter {
            what: "detector: window >= 2 and threshold finite and > 0",
        });
    }
    if accel_mps2.len() < w {
        return Err(Error::TooShort {
            needed: w,
            got: accel_mps2.len(),
        });
    }
    if accel_mps2.iter().any(|v| !v.is_finite()) {
        return Err(Error::NonFinite { what: "accel_mps2" });
    }
    let shift = accel_mps2[0];
    let (mut s1, mut s2) = (0.0, 0.0);
    for &a in &accel_mps2[..w] {
        let d = a - shift;
        s1 += d;
        s2 += d * d;
    }
    let wf = w as f64;
    let mut count = 0;
    let mut total = 0;
    let mut cur: Option<Segment> = None;
    let mut emit = |seg: Segment, count: &mut usize, total: &mut usize| {
        if seg.len() >= det.min_len.max(1) {
            *total += 1;
            if *count < out.len() {
                out[*count] = seg;
                *count += 1;
            }
        }
    };
    for j in 0..=accel_mps2.len() - w {
        if j > 0 {
            let old = accel_mps2[j - 1] - shift;
            let new = accel_mps2[j + w - 1] - shift;
            s1 += new - old;
            s2 += new * new - old * old;
        }
        let var = ((s2 - s1 * s1 / wf) / (wf - 1.0)).max(0.0);
        if var < det.threshold_mps2_sq {
            cur = match cur {
                Some(seg) if j <= seg.end => Some(Segment {
                    start: seg.start,
                    end: j + w,
                }),
                Some(seg) => {
                    emit(seg, &mut count, &mut total);
                    Some(Segment {
                        start: j,
                        end: j + w,
                    })
                }
                None => Some(Segment {
                    start: j,
                    end: j + w,
                }),
            };
        }
    }
    if let Some(seg) = cur {
        emit(seg, &mut count, &mut total);
    }
    if total == 0 {
        return Err(Error::NotFound {
            what: "static segment",
        });
    }
    if total > out.len() {
        return Err(Error::LengthMismatch {
            expected: total,
            got: out.len(),
        });
    }
    Ok(count)
}

/// Mean of the measured acceleration over the given static segments, m/s², with its
/// standard uncertainty `s/√n` (white-noise assumption). This is `K_sf·δa_p` of eq. (3) at
/// rest; divide by `K_sf` (or use [`delta_a_p_from_static`]) for δa_p.
pub fn static_mean(accel_mps2: &[f64], segments: &[Segment]) -> Result<Estimate> {
    let (mut n, mut mean, mut m2) = (0_usize, 0.0, 0.0);
    for seg in segments {
        if seg.start > seg.end || seg.end > accel_mps2.len() {
            return Err(Error::InvalidParameter {
                what: "segment outside the series",
            });
        }
        for &a in &accel_mps2[seg.start..seg.end] {
            if !a.is_finite() {
                return Err(Error::NonFinite { what: "accel_mps2" });
            }
            n += 1;
            let d = a - mean;
            mean += d / n as f64;
            m2 += d * (a - mean);
        }
    }
    if n < 2 {
        return Err(Error::TooShort { needed: 2, got: n });
    }
    let s2 = m2 / (n - 1) as f64;
    Ok(Estimate {
        value: mean,
        std_unc: sqrt(s2 / n as f64),
        dof: n - 1,
    })
}

/// δa_p of eq. (3) from static segments: the static mean divided by `scale_factor` (K_sf),
/// m/s² (uncertainty of K_sf not included).
pub fn delta_a_p_from_static(
    accel_mps2: &[f64],
    segments: &[Segment],
    scale_factor: f64,
) -> Result<Estimate> {
    if !scale_factor.is_finite() || scale_factor <= 0.0 {
        return Err(Error::InvalidParameter {
            what: "scale_factor must be finite and > 0",
        });
    }
    let m = static_mean(accel_mps2, segments)?;
    Ok(Estimate {
        value: m.value / scale_factor,
        std_unc: m.std_unc / scale_factor,
        dof: m.dof,
    })
}

/// Result of a tumble (multi-position) calibration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TumbleFit {
    /// Scale factor K_sf (dimensionless).
    pub scale_factor: Estimate,
    /// Bias b_a, m/s² (measured units).
    pub bias_mps2: Estimate,
    /// Misalignment δ of the sensing axis, rad (added to the set angles).
    pub misalignment_rad: Estimate,
    /// RMS residual, m/s².
    pub rms_residual_mps2: f64,
}

/// Tumble calibration: `static_means_mps2[i]` measured with the sensing axis set to
/// `angles_rad[i]` from the horizontal, under local gravity `gravity_mps2`. Needs ≥ 4
/// positions (3 unknowns, ≥ 1 dof) spanning enough angle to separate the terms
/// ([`Error::NotPositiveDefinite`] otherwise).
pub fn fit_tumble(
    angles_rad: &[f64],
    static_means_mps2: &[f64],
    gravity_mps2: f64,
) -> Result<TumbleFit> {
    let n = angles_rad.len();
    if static_means_mps2.len() != n {
        return Err(Error::LengthMismatch {
            expected: n,
            got: static_means_mps2.len(),
        });
    }
    if n < 4 {
        return Err(Error::TooShort { needed: 4, got: n });
    }
    if !gravity_mps2.is_finite() || gravity_mps2 <= 0.0 {
        return Err(Error::InvalidParameter {
            what: "gravity_mps2 must be finite and > 0",
        });
    }
    if angles_rad
        .iter()
        .chain(static_means_mps2)
        .any(|v| !v.is_finite())
    {
        return Err(Error::NonFinite {
            what: "tumble data",
        });
    }
    let row = |th: f64| {
        Vector3::new(
            gravity_mps2 * <f64 as nalgebra::ComplexField>::sin(th),
            gravity_mps2 * <f64 as nalgebra::ComplexField>::cos(th),
            1.0,
        )
    };
    let mut ata = Matrix3::<f64>::zeros();
    let mut atb = Vector3::<f64>::zeros();
    for (&th, &m) in angles_rad.iter().zip(static_means_mps2) {
        let r = row(th);
        ata += r * r.transpose();
        atb += r * m;
    }
    let chol = ata.cholesky().ok_or(Error::NotPositiveDefinite {
        what: "tumble normal matrix (angles do not separate K, misalignment and bias)",
    })?;
    let x = chol.solve(&atb);
    let mut rss = 0.0;
    for (&th, &m) in angles_rad.iter().zip(static_means_mps2) {
        let e = m - row(th).dot(&x);
        rss += e * e;
    }
    let dof = n - 3;
    let s2 = rss / dof as f64;
    let cov = chol.inverse() * s2;
    let (a, b) = (x[0], x[1]);
    let k = sqrt(a * a + b * b);
    if k <= 0.0 || !k.is_finite() {
        return Err(Error::NotFound {
            what: "a scale factor (zero gravity response)",
        });
    }
    // Jacobians of K = √(a²+b²) and δ = atan2(b, a) with respect to (a, b).
    let jk = [a / k, b / k];
    let jd = [-b / (k * k), a / (k * k)];
    let var = |j: [f64; 2]| {
        j[0] * j[0] * cov[(0, 0)] + 2.0 * j[0] * j[1] * cov[(0, 1)] + j[1] * j[1] * cov[(1, 1)]
    };
    Ok(TumbleFit {
        scale_factor: Estimate {
            value: k,
            std_unc: sqrt(var(jk).max(0.0)),
            dof,
        },
        bias_mps2: Estimate {
            value: x[2],
            std_unc: sqrt(cov[(2, 2)].max(0.0)),
            dof,
        },
        misalignment_rad: Estimate {
            value: <f64 as nalgebra::RealField>::atan2(b, a),
            std_unc: sqrt(var(jd).max(0.0)),
            dof,
        },
        rms_residual_mps2: sqrt(rss / n as f64),
    })
}

/// Result of a scale-factor fit against the encoder.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EncoderFit {
    /// Scale factor K_sf (dimensionless).
    pub scale_factor: Estimate,
    /// Offset `c = b_a + K_sf·g·sin θ`, m/s² (measured units; `c/K_sf` is the static δa_p).
    pub offset_mps2: Estimate,
    /// Number of (non-overlapping) windows used.
    pub windows: usize,
}

/// Scale factor and offset from a moving run against the encoder, by least squares of
/// `a_M = K·a_R + c`. `accel_meas_mps2` and `encoder_pos_m` are sampled together every
/// `dt_s`. The reference acceleration is the stride-`k` second difference of the encoder
/// position, `a_R,i = (p_{i+k} − 2p_i + p_{i−k})/(k·dt)²`, which is the triangular-weighted
/// mean of the true acceleration over `[i−k, i+k]`; the measurement is averaged with the same
/// triangle (weights `(k − |j|)/k²`), so both sides see the same motion. Windows do not overlap
/// (centres `2k` apart) so residuals are independent. A larger `stride` suppresses the
/// encoder quantisation (σ ≈ `√6·step/(k·dt)²`) but keeps fewer windows.
pub fn fit_against_encoder(
    accel_meas_mps2: &[f64],
    encoder_pos_m: &[f64],
    dt_s: f64,
    stride: usize,
) -> Result<EncoderFit> {
    let n = accel_meas_mps2.len();
    if encoder_pos_m.len() != n {
        return Err(Error::LengthMismatch {
            expected: n,
            got: encoder_pos_m.len(),
        });
    }
    if !dt_s.is_finite() || dt_s <= 0.0 {
        return Err(Error::InvalidTimeStep);
    }
    if stride == 0 {
        return Err(Error::InvalidParameter {
            what: "stride must be >= 1",
        });
    }
    let needed = 2 * stride * 3 + 1;
    if n < needed {
        return Err(Error::TooShort { needed, got: n });
    }
    if accel_meas_mps2
        .iter()
        .chain(encoder_pos_m)
        .any(|v| !v.is_finite())
    {
        return Err(Error::NonFinite {
            what: "accel or encoder samples",
        });
    }
    let k = stride;
    let kf = k as f64;
    let denom = kf * dt_s * kf * dt_s;
    let (mut sx, mut sy, mut sxx, mut sxy, mut syy, mut m) = (0.0, 0.0, 0.0, 0.0, 0.0, 0_usize);
    let mut i = k;
    while i + k < n {
        let x = (encoder_pos_m[i + k] - 2.0 * encoder_pos_m[i] + encoder_pos_m[i - k]) / denom;
        let mut y = 0.0;
        for (j, &a) in accel_meas_mps2[(i + 1 - k)..(i + k)].iter().enumerate() {
            // offset from the centre: j − (k − 1), weight (k − |offset|)/k²
            let off = j as f64 - (kf - 1.0);
            y += (kf - off.abs()) / (kf * kf) * a;
        }
        sx += x;
        sy += y;
        sxx += x * x;
        sxy += x * y;
        syy += y * y;
        m += 1;
        i += 2 * k;
    }
    if m < 3 {
        return Err(Error::TooShort { needed: 3, got: m });
    }
    let mf = m as f64;
    let (mx, my) = (sx / mf, sy / mf);
    let cxx = sxx - mf * mx * mx;
    let cxy = sxy - mf * mx * my;
    let cyy = syy - mf * my * my;
    if cxx <= 0.0 || !cxx.is_finite() {
        return Err(Error::NotFound {
            what: "motion (the encoder shows no acceleration)",
        });
    }
    let slope = cxy / cxx;
    let icpt = my - slope * mx;
    let rss = (cyy - slope * cxy).max(0.0);
    let dof = m - 2;
    let s2 = rss / dof as f64;
    Ok(EncoderFit {
        scale_factor: Estimate {
            value: slope,
            std_unc: sqrt(s2 / cxx),
            dof,
        },
        offset_mps2: Estimate {
            value: icpt,
            std_unc: sqrt(s2 * (1.0 / mf + mx * mx / cxx)),
            dof,
        },
        windows: m,
    })
}
