//! Quantisers of the rig's two sensors: the accelerometer's DAQ card (n-bit ADC) and the strut
//! encoder (counts → metres).
//!
//! Both are ideal **round-to-nearest** (mid-tread) quantisers: a value `x` becomes the integer
//! `round(x/step)`, whose reconstruction `count·step` is within `±step/2` of `x`. The error of
//! an ideal quantiser is uniform on `±step/2`, zero-mean, with σ = `step/√12`
//! ([`Adc::quantisation_noise_mps2`], [`Encoder::quantisation_noise_m`]). A real incremental
//! encoder truncates (counts edges), which adds a constant `step/2` offset to the position; the
//! offset is absorbed by the position zero (reference mark), so round-to-nearest is used.
//! Because reconstruction is `count·step` and quantisation is `round(·/step)`, a count
//! survives the round trip count → value → count exactly (as long as `|count|·ε ≪ ½`, i.e.
//! |count| < 2²² for `f32`, < 2⁵¹ for `f64`).
//!
//! Generic over `T: RealField + Copy`; no allocation; never panics on caller data.

use nalgebra::RealField;

use crate::error::{Error, Result};
use crate::sensor::accel::finite;

use crate::num::c;

/// `x` (already rounded to an integer value) as `i64`, if it fits.
#[inline]
fn to_i64<T: RealField + Copy>(x: T) -> Option<i64> {
    /// 2^63, exactly representable (i64::MAX as f64 rounds up to it).
    const TWO_POW_63: f64 = 9_223_372_036_854_775_808.0;
    let v: f64 = x.to_subset()?;
    if (-TWO_POW_63..TWO_POW_63).contains(&v) {
        Some(v as i64)
    } else {
        None
    }
}

/// One ADC conversion: the code and whether the input was beyond the range.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AdcSample {
    /// Two's-complement code in `[-2^(bits-1), 2^(bits-1) - 1]`.
    pub code: i32,
    /// `true` when the input was outside the representable range and the code was clamped.
    pub saturated: bool,
}

/// A bipolar n-bit ADC (the rig's 16-bit DAQ card) behind an accelerometer of nominal
/// sensitivity `S_nom` (V per m/s²).
///
/// Code `k` stands for the voltage `v_centre + k·step_v` with `step_v = 2·v_half_range/2^bits`,
/// i.e. `±v_half_range` is covered by `2^bits` codes (±10 V, 16 bit → 305.2 µV a code). An
/// acceleration `a` (m/s² at nominal sensitivity, the `a_Mx` of eq. (1)) is the voltage
/// `v_centre + S_nom·a`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Adc<T> {
    bits: u32,
    v_half_range_v: T,
    v_centre_v: T,
    sensitivity_v_per_mps2: T,
}

impl<T: RealField + Copy> Adc<T> {
    /// A bipolar ADC of `bits` (1..=31) over `v_centre_v ± v_half_range_v` (V), behind a
    /// sensor of sensitivity `sensitivity_v_per_mps2` (V per m/s², may be negative for an
    /// inverted axis, not zero).
    pub fn new(
        bits: u32,
        v_centre_v: T,
        v_half_range_v: T,
        sensitivity_v_per_mps2: T,
    ) -> Result<Self> {
        if !(1..=31).contains(&bits) {
            return Err(Error::InvalidParameter {
                what: "bits must be in 1..=31",
            });
        }
        let h = finite(v_half_range_v, "v_half_range_v")?;
        if h <= T::zero() {
            return Err(Error::InvalidParameter {
                what: "v_half_range_v must be > 0",
            });
        }
        let s = finite(sensitivity_v_per_mps2, "sensitivity_v_per_mps2")?;
        if s == T::zero() {
            return Err(Error::InvalidParameter {
                what: "sensitivity_v_per_mps2 must be non-zero",
            });
        }
        Ok(Self {
            bits,
            v_half_range_v: h,
            v_centre_v: finite(v_centre_v, "v_centre_v")?,
            sensitivity_v_per_mps2: s,
        })
    }

    /// The rig's DAQ as assumed here: 16 bit (paper, Sec. II), ±10 V (a common range of 16-bit
    /// DAQ cards; the paper does not state it), behind a sensor of `sensitivity_v_per_mps2`
    /// (e.g. [`AccelErrorModel::sensitivity_nominal_v_per_mps2`](crate::sensor::accel::AccelErrorModel)).
    pub fn paper_rig(sensitivity_v_per_mps2: T) -> Result<Self> {
        Self::new(16, T::zero(), c(10.0), sensitivity_v_per_mps2)
    }

    /// Number of bits.
    pub fn bits(&self) -> u32 {
        self.bits
    }

    /// Smallest code, `-2^(bits-1)`.
    pub fn code_min(&self) -> i32 {
        -(1_i32 << (self.bits - 1))
    }

    /// Largest code, `2^(bits-1) - 1`.
    pub fn code_max(&self) -> i32 {
        (1_i32 << (self.bits - 1)) - 1
    }

    /// One code in volts, `2·v_half_range/2^bits`.
    pub fn step_v(&self) -> T {
        let n: T = c((1_u64 << self.bits) as f64);
        (self.v_half_range_v + self.v_half_range_v) / n
    }

    /// One code in m/s² (`step_v / |S_nom|`).
    pub fn step_mps2(&self) -> T {
        self.step_v() / self.sensitivity_v_per_mps2.abs()
    }

    /// σ of the quantisation error in m/s², `step/√12`.
    pub fn quantisation_noise_mps2(&self) -> T {
        self.step_mps2() / c::<T>(12.0).sqrt()
    }

    /// Converts a voltage (V) to a code, clamping (and flagging) out-of-range inputs.
    pub fn quantise_v(&self, volts: T) -> Result<AdcSample> {
        let v = finite(volts, "volts")?;
        let k = ((v - self.v_centre_v) / self.step_v()).round();
        let (lo, hi) = (self.code_min(), self.code_max());
        if k < c(f64::from(lo)) {
            Ok(AdcSample {
                code: lo,
                saturated: true,
            })
        } else if k > c(f64::from(hi)) {
            Ok(AdcSample {
                code: hi,
                saturated: true,
            })
        } else {
            // In range, so it fits i32.
            let code = to_i64(k).map_or(0, |x| x as i32);
            Ok(AdcSample {
                code,
                saturated: false,
            })
        }
    }

    /// Converts an acceleration at nominal sensitivity (m/s²) to a code.
    pub fn quantise_mps2(&self, accel_mps2: T) -> Result<AdcSample> {
        let a = finite(accel_mps2, "accel_mps2")?;
        self.quantise_v(self.v_centre_v + self.sensitivity_v_per_mps2 * a)
    }

    /// The voltage a code stands for, V. Codes outside the range are accepted (no clamping).
    pub fn code_to_v(&self, code: i32) -> T {
        self.v_centre_v + c::<T>(f64::from(code)) * self.step_v()
    }

    /// The acceleration a code stands for, m/s² at nominal sensitivity.
    pub fn code_to_mps2(&self, code: i32) -> T {
        c::<T>(f64::from(code)) * self.step_v() / self.sensitivity_v_per_mps2
    }

    /// Quantises then reconstructs: the acceleration the DAQ reports for `accel_mps2`, and the
    /// saturation flag.
    pub fn sample_mps2(&self, accel_mps2: T) -> Result<(T, bool)> {
        let s = self.quantise_mps2(accel_mps2)?;
        Ok((self.code_to_mps2(s.code), s.saturated))
    }

    /// Range of acceleration that does not saturate, m/s² (lowest, highest).
    pub fn range_mps2(&self) -> (T, T) {
        let a = self.code_to_mps2(self.code_min());
        let b = self.code_to_mps2(self.code_max());
        if a <= b { (a, b) } else { (b, a) }
    }
}

/// An incremental encoder on the strut drive: `lines_per_rev` lines a motor revolution,
/// optionally decoded ×4 (quadrature), a transmission `ratio` motor revolutions per screw
/// revolution, and a ball screw of `pitch_m` metres a screw revolution.
///
/// One count is `pitch_m / (lines_per_rev·(4 if quadrature else 1)·ratio)` metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Encoder<T> {
    lines_per_rev: u32,
    quadrature_x4: bool,
    ratio: T,
    pitch_m: T,
}

impl<T: RealField + Copy> Encoder<T> {
    /// An encoder of `lines_per_rev` (≥ 1) lines, `quadrature_x4` decoding, `ratio` (> 0) motor
    /// revolutions per screw revolution and screw pitch `pitch_m` (> 0, m).
    pub fn new(lines_per_rev: u32, quadrature_x4: bool, ratio: T, pitch_m: T) -> Result<Self> {
        if lines_per_rev == 0 {
            return Err(Error::InvalidParameter {
                what: "lines_per_rev must be >= 1",
            });
        }
        let r = finite(ratio, "ratio")?;
        let p = finite(pitch_m, "pitch_m")?;
        if r <= T::zero() || p <= T::zero() {
            return Err(Error::InvalidParameter {
                what: "ratio and pitch_m must be > 0",
            });
        }
        Ok(Self {
            lines_per_rev,
            quadrature_x4,
            ratio: r,
            pitch_m: p,
        })
    }

    /// The paper's encoder (Sec. IV): 500 ppr, 3:1 belt, 5 mm pitch, counted without ×4
    /// decoding → 5 mm/1500 = 3.333 µm a count (the paper rounds to 0.003 mm).
    pub fn paper_rig() -> Self {
        Self {
            lines_per_rev: 500,
            quadrature_x4: false,
            ratio: c(3.0),
            pitch_m: c(5e-3),
        }
    }

    /// Counts a motor revolution (lines, ×4 with quadrature).
    pub fn counts_per_rev(&self) -> u64 {
        u64::from(self.lines_per_rev) * if self.quadrature_x4 { 4 } else { 1 }
    }

    /// Metres a count.
    pub fn step_m(&self) -> T {
        let n: T = c(self.counts_per_rev() as f64);
        self.pitch_m / (n * self.ratio)
    }

    /// σ of the quantisation error, m (`step/√12`; 0.962 µm for the paper's encoder).
    pub fn quantisation_noise_m(&self) -> T {
        self.step_m() / c::<T>(12.0).sqrt()
    }

    /// The count for a position (m): `round(position/step)`.
    pub fn count(&self, position_m: T) -> Result<i64> {
        let x = finite(position_m, "position_m")?;
        to_i64((x / self.step_m()).round()).ok_or(Error::InvalidParameter {
            what: "position_m out of the i64 count range",
        })
    }

    /// The position a count stands for, m (`count·step`).
    pub fn position_m(&self, count: i64) -> T {
        c::<T>(count as f64) * self.step_m()
    }

    /// Quantises then reconstructs a position, m.
    pub fn sample_m(&self, position_m: T) -> Result<T> {
        Ok(self.position_m(self.count(position_m)?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_encoder_step() {
        let e = Encoder::<f64>::paper_rig();
        assert!((e.step_m() - 5e-3 / 1500.0).abs() < 1e-18);
        assert!((e.step_m() * 1e6 - 3.333_333).abs() < 1e-6);
    }

    #[test]
    fn adc_code_range() {
        let a = Adc::<f64>::paper_rig(0.1).unwrap();
        assert_eq!(a.code_min(), -32768);
        assert_eq!(a.code_max(), 32767);
        assert!((a.step_v() - 20.0 / 65536.0).abs() < 1e-15);
    }
}
