//! Accelerometer error model of the paper, eq. (1)–(3), forward (truth → measurement) and
//! inverse (measurement → corrected acceleration).
//!
//! # The model as implemented
//!
//! The paper writes the measured signal `a_Mx` of the single sensing axis as
//!
//! ```text
//! a_Mx / K_sf = a_Rx + (b_a + w) / K_sf + S_y·a_y + S_z·a_z + e_SF + e_gx        eq. (1)
//! ```
//!
//! **Ambiguity of eq. (1).** Read literally, the left side divides the measurement by `K_sf`,
//! so `b_a` and `w` are in *measured* units (they are divided by `K_sf` to bring them to true
//! units) while the cross-coupling, temperature and gravity terms are in *true* units (they
//! are multiplied by `K_sf` on the way to the output). Eq. (2) and (3) follow from this
//! reading (`a_Rx = (a_Mx − b_a − w)/K_sf − e_SF − e_gx`), so this module adopts it exactly:
//!
//! ```text
//! a_Mx = K_sf·(a_Rx + S_y·a_y + S_z·a_z + e_SF + e_gx) + b_a + w              (forward)
//! a_Rx = (a_Mx − b_a − w)/K_sf − S_y·a_y − S_z·a_z − e_SF − e_gx             eq. (2)
//! a_Rx = (a_Mx − w)/K_sf − δa_p,   δa_p = b_a/K_sf + e_SF + e_gx             eq. (3)
//! ```
//!
//! (eq. (2) of the paper drops the cross-axis terms because the rig moves along x only; here they
//! are kept and removed when `a_y`, `a_z` are known, and vanish when they are zero.)
//!
//! * `K_sf` ([`AccelErrorModel::scale_factor`]) is **dimensionless**: the ratio of the true
//!   sensitivity to the nominal sensitivity `S_nom` (V per m/s²) with which the DAQ voltage is
//!   turned into "m/s² at nominal sensitivity" (`a_Mx = V / S_nom`). `K_sf = 1` is an ideal
//!   sensor. The nominal sensitivity itself is carried in
//!   [`AccelErrorModel::sensitivity_nominal_v_per_mps2`] for the DAQ (see [`crate::sensor::quantisers`]).
//! * `e_SF` (temperature-induced scale-factor error, in true m/s²): the paper gives no form.
//!   This module uses `e_SF = κ_SF·ΔT·a_Rx + κ_b·ΔT` with `ΔT = T − T_ref` (K): a relative
//!   scale-factor change `κ_SF` (1/K, multiplies the applied acceleration, so it is truly a
//!   *scale-factor* error) plus an optional bias temperature coefficient `κ_b` (m/s²/K).
//!   Because `e_SF` depends on `a_Rx`, the inverse divides by `1 + κ_SF·ΔT`; δa_p of eq. (3)
//!   is therefore reported for a given applied acceleration ([`AccelErrorModel::delta_a_p_mps2`]).
//! * `e_gx = g·sin θ` (true m/s²): the component of local gravity `g` along the sensing axis for
//!   an inclination `θ` (rad) of the sensing axis from the horizontal.
//! * `w` (measured m/s²): the random error. It is the sum of white noise and a slowly varying
//!   bias drift (first-order Gauss–Markov plus random walk). Its parameters live in
//!   [`AccelNoise`]; the core draws **no random numbers**: the caller (the simulator) passes
//!   standard-normal draws and the core turns them into `w` deterministically
//!   ([`AccelNoise::white_mps2`], [`BiasDrift::step`]).
//!
//! # Noise conventions
//!
//! White noise is given as a density `N` in m/s²/√Hz (the velocity random walk, VRW, in
//! m/s/√s). A sample taken every `dt_s` then has standard deviation `N/√dt_s`, which is the
//! convention under which the Allan deviation of the samples is `N/√τ` (IEEE Std 952/1293).
//! Bias instability is modelled by a first-order Gauss–Markov process of steady-state σ
//! (m/s²) and correlation time τ_c (s); this σ is **not** the IEEE bias instability `B` read off
//! an Allan plot (for a Gauss–Markov process the Allan deviation peaks at ≈ 0.62·σ near
//! τ ≈ 1.9·τ_c, so `B ≈ 0.62·σ/0.664 ≈ 0.93·σ`). Bias random walk `K` is in m/s²/√s (the rate
//! random walk of an accelerometer, Allan slope +½, `σ(τ) = K·√(τ/3)`).
//!
//! All functions are generic over `T: RealField + Copy` (use `f32` on a controller, `f64`
//! offline), allocate nothing and never panic on caller data.

use nalgebra::RealField;

use crate::error::{Error, Result};

/// Standard gravity, m/s² (ISO 80000-3; the default local `g`).
pub const STANDARD_GRAVITY_MPS2: f64 = 9.806_65;

/// Measured noise σ of the paper's rig accelerometer data, m/s² (Sec. IV: "σ is about 0.3 m/s²").
pub const PAPER_NOISE_SIGMA_MPS2: f64 = 0.3;

use crate::num::c;

/// Returns `Err(NonFinite)` unless `x` is finite.
#[inline]
pub(crate) fn finite<T: RealField + Copy>(x: T, what: &'static str) -> Result<T> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(Error::NonFinite { what })
    }
}

/// Noise parameters of the accelerometer (the random error `w` of eq. (1)), in measured units.
///
/// All values must be finite and ≥ 0 ([`AccelNoise::validate`]). A zero disables the term.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AccelNoise<T> {
    /// White-noise density `N`, m/s²/√Hz (equal to the velocity random walk in m/s/√s).
    pub white_density_mps2_per_rthz: T,
    /// Steady-state σ of the first-order Gauss–Markov bias drift, m/s².
    pub bias_gm_sigma_mps2: T,
    /// Correlation time τ_c of the Gauss–Markov bias drift, s (must be > 0 when its σ > 0).
    pub bias_gm_corr_time_s: T,
    /// Bias random walk `K`, m/s²/√s (accelerometer "rate random walk").
    pub bias_random_walk_mps2_per_rts: T,
}

impl<T: RealField + Copy> AccelNoise<T> {
    /// No noise at all.
    pub fn zero() -> Self {
        Self {
            white_density_mps2_per_rthz: T::zero(),
            bias_gm_sigma_mps2: T::zero(),
            bias_gm_corr_time_s: T::one(),
            bias_random_walk_mps2_per_rts: T::zero(),
        }
    }

    /// White noise only, given as the per-sample σ (m/s²) at sample interval `dt_s`
    /// (density `N = σ·√dt_s`).
    pub fn white_from_sample_sigma(sigma_mps2: T, dt_s: T) -> Result<Self> {
        let dt_s = check_dt(dt_s)?;
        let sigma = finite(sigma_mps2, "sigma_mps2")?;
        if sigma < T::zero() {
            return Err(Error::InvalidParameter {
                what: "sigma_mps2 must be >= 0",
            });
        }
        Ok(Self {
            white_density_mps2_per_rthz: sigma * dt_s.sqrt(),
            ..Self::zero()
        })
    }

    /// Checks that every parameter is finite and non-negative and that τ_c > 0.
    pub fn validate(&self) -> Result<()> {
        for (v, what) in [
            (
                self.white_density_mps2_per_rthz,
                "white_density_mps2_per_rthz must be finite and >= 0",
            ),
            (
                self.bias_gm_sigma_mps2,
                "bias_gm_sigma_mps2 must be finite and >= 0",
            ),
            (
                self.bias_random_walk_mps2_per_rts,
                "bias_random_walk_mps2_per_rts must be finite and >= 0",
            ),
        ] {
            if !v.is_finite() || v < T::zero() {
                return Err(Error::InvalidParameter { what });
            }
        }
        let tc = self.bias_gm_corr_time_s;
        if !tc.is_finite() || tc <= T::zero() {
            return Err(Error::InvalidParameter {
                what: "bias_gm_corr_time_s must be finite and > 0",
            });
        }
        Ok(())
    }

    /// σ of one white-noise sample at sample interval `dt_s`: `N/√dt_s`, m/s².
    pub fn white_sigma_mps2(&self, dt_s: T) -> Result<T> {
        let dt_s = check_dt(dt_s)?;
        Ok(self.white_density_mps2_per_rthz / dt_s.sqrt())
    }

    /// One white-noise sample, m/s², from a standard-normal draw `z`: `z·N/√dt_s`.
    pub fn white_mps2(&self, dt_s: T, z: T) -> Result<T> {
        let z = finite(z, "noise draw")?;
        Ok(z * self.white_sigma_mps2(dt_s)?)
    }
}

/// State of the slowly varying part of the random error `w` (bias drift), m/s².
///
/// Discrete propagation over `dt_s`, exact for both processes:
/// Gauss–Markov `b ← φ·b + σ·√(1−φ²)·z₁` with `φ = exp(−dt/τ_c)`; random walk
/// `r ← r + K·√dt·z₂`. `z₁`, `z₂` are standard-normal draws supplied by the caller.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BiasDrift<T> {
    /// Gauss–Markov component, m/s².
    pub gauss_markov_mps2: T,
    /// Random-walk component, m/s².
    pub random_walk_mps2: T,
}

impl<T: RealField + Copy> BiasDrift<T> {
    /// Zero drift.
    pub fn new() -> Self {
        Self {
            gauss_markov_mps2: T::zero(),
            random_walk_mps2: T::zero(),
        }
    }

    /// Starts the Gauss–Markov part in its stationary distribution from draw `z` (σ·z).
    pub fn stationary(noise: &AccelNoise<T>, z: T) -> Result<Self> {
        let z = finite(z, "noise draw")?;
        Ok(Self {
            gauss_markov_mps2: noise.bias_gm_sigma_mps2 * z,
            random_walk_mps2: T::zero(),
        })
    }

    /// Propagates the drift over `dt_s` with standard-normal draws `z_gm`, `z_rw`.
    /// On error the state is unchanged.
    pub fn step(&mut self, noise: &AccelNoise<T>, dt_s: T, z_gm: T, z_rw: T) -> Result<()> {
        let dt_s = check_dt(dt_s)?;
        let z_gm = finite(z_gm, "noise draw")?;
        let z_rw = finite(z_rw, "noise draw")?;
        noise.validate()?;
        let phi = (-dt_s / noise.bias_gm_corr_time_s).exp();
        let gm = phi * self.gauss_markov_mps2
            + noise.bias_gm_sigma_mps2 * (T::one() - phi * phi).max(T::zero()).sqrt() * z_gm;
        let rw = self.random_walk_mps2 + noise.bias_random_walk_mps2_per_rts * dt_s.sqrt() * z_rw;
        self.gauss_markov_mps2 = gm;
        self.random_walk_mps2 = rw;
        Ok(())
    }

    /// Total drift `b_GM + b_RW`, m/s² (measured units).
    pub fn total_mps2(&self) -> T {
        self.gauss_markov_mps2 + self.random_walk_mps2
    }
}

/// The conditions of one sample besides the sensing-axis acceleration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisConditions<T> {
    /// Acceleration applied along the first cross axis `a_y`, m/s².
    pub cross_y_mps2: T,
    /// Acceleration applied along the second cross axis `a_z`, m/s².
    pub cross_z_mps2: T,
    /// Sensor temperature, K.
    pub temperature_k: T,
}

impl<T: RealField + Copy> AxisConditions<T> {
    /// No cross-axis acceleration, at temperature `temperature_k` (K).
    pub fn at_temperature(temperature_k: T) -> Self {
        Self {
            cross_y_mps2: T::zero(),
            cross_z_mps2: T::zero(),
            temperature_k,
        }
    }

    fn check(&self) -> Result<()> {
        finite(self.cross_y_mps2, "cross_y_mps2")?;
        finite(self.cross_z_mps2, "cross_z_mps2")?;
        finite(self.temperature_k, "temperature_k")?;
        Ok(())
    }
}

/// The accelerometer error model of eq. (1)–(3) (see the module docs for the exact form).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AccelErrorModel<T> {
    /// Scale factor `K_sf`, dimensionless (true / nominal sensitivity; ideal 1). Must be > 0.
    pub scale_factor: T,
    /// Nominal sensitivity `S_nom`, V per m/s², used by the DAQ to turn volts into m/s².
    pub sensitivity_nominal_v_per_mps2: T,
    /// Zero bias `b_a`, m/s² (measured units).
    pub bias_mps2: T,
    /// Cross-coupling factor `S_y`, dimensionless (m/s² of output per m/s² along y).
    pub cross_coupling_y: T,
    /// Cross-coupling factor `S_z`, dimensionless.
    pub cross_coupling_z: T,
    /// Relative scale-factor temperature coefficient `κ_SF`, 1/K (`e_SF = κ_SF·ΔT·a_Rx + κ_b·ΔT`).
    pub temp_scale_coeff_per_k: T,
    /// Bias temperature coefficient `κ_b`, m/s² per K (true units).
    pub temp_bias_coeff_mps2_per_k: T,
    /// Reference temperature `T_ref` at which `e_SF = 0`, K.
    pub reference_temperature_k: T,
    /// Inclination θ of the sensing axis from the horizontal, rad (`e_gx = g·sin θ`).
    pub inclination_rad: T,
    /// Local gravity `g`, m/s² (default [`STANDARD_GRAVITY_MPS2`]).
    pub gravity_mps2: T,
    /// Parameters of the random error `w`.
    pub noise: AccelNoise<T>,
}

impl<T: RealField + Copy> Default for AccelErrorModel<T> {
    fn default() -> Self {
        Self::ideal()
    }
}

impl<T: RealField + Copy> AccelErrorModel<T> {
    /// An ideal sensor: `K_sf = 1`, no bias, no coupling, level, no noise, `T_ref = 293.15 K`,
    /// `S_nom = 1 V/g` (0.101 97 V per m/s²), `g` = [`STANDARD_GRAVITY_MPS2`].
    pub fn ideal() -> Self {
        Self {
            scale_factor: T::one(),
            sensitivity_nominal_v_per_mps2: c(1.0 / STANDARD_GRAVITY_MPS2),
            bias_mps2: T::zero(),
            cross_coupling_y: T::zero(),
            cross_coupling_z: T::zero(),
            temp_scale_coeff_per_k: T::zero(),
            temp_bias_coeff_mps2_per_k: T::zero(),
            reference_temperature_k: c(293.15),
            inclination_rad: T::zero(),
            gravity_mps2: c(STANDARD_GRAVITY_MPS2),
            noise: AccelNoise::zero(),
        }
    }

    /// The paper's rig, as far as the paper states it: white noise of σ = 0.3 m/s² per sample
    /// ([`PAPER_NOISE_SIGMA_MPS2`], Sec. IV) at the given sample interval `dt_s` (the paper does
    /// not state its rate). Everything else is ideal, because the paper gives no values for
    /// bias, scale factor or misalignment; `S_nom = 1 V/g` is the Kistler 8304B2 (±2 g K-Beam)
    /// nominal sensitivity as assumed here, not a figure from the paper.
    pub fn paper_rig(dt_s: T) -> Result<Self> {
        Ok(Self {
            noise: AccelNoise::white_from_sample_sigma(c(PAPER_NOISE_SIGMA_MPS2), dt_s)?,
            ..Self::ideal()
        })
    }

    /// Checks the parameters: all finite, `K_sf > 0`, `S_nom > 0`, `g ≥ 0`, valid noise, and
    /// `1 + κ_SF·ΔT` kept positive is checked per sample.
    pub fn validate(&self) -> Result<()> {
        let k = self.scale_factor;
        if !k.is_finite() || k <= T::zero() {
            return Err(Error::InvalidParameter {
                what: "scale_factor must be finite and > 0",
            });
        }
        let s = self.sensitivity_nominal_v_per_mps2;
        if !s.is_finite() || s <= T::zero() {
            return Err(Error::InvalidParameter {
                what: "sensitivity_nominal_v_per_mps2 must be finite and > 0",
            });
        }
        if !self.gravity_mps2.is_finite() || self.gravity_mps2 < T::zero() {
            return Err(Error::InvalidParameter {
                what: "gravity_mps2 must be finite and >= 0",
            });
        }
        for (v, what) in [
            (self.bias_mps2, "bias_mps2"),
            (self.cross_coupling_y, "cross_coupling_y"),
            (self.cross_coupling_z, "cross_coupling_z"),
            (self.temp_scale_coeff_per_k, "temp_scale_coeff_per_k"),
            (
                self.temp_bias_coeff_mps2_per_k,
                "temp_bias_coeff_mps2_per_k",
            ),
            (self.reference_temperature_k, "reference_temperature_k"),
            (self.inclination_rad, "inclination_rad"),
        ] {
            finite(v, what)?;
        }
        self.noise.validate()
    }

    /// Misalignment / inclination error `e_gx = g·sin θ`, m/s² (eq. (1)).
    pub fn gravity_error_mps2(&self) -> T {
        self.gravity_mps2 * self.inclination_rad.sin()
    }

    /// Relative scale-factor change `1 + κ_SF·ΔT` at `temperature_k`; error unless > 0.
    fn temp_scale(&self, temperature_k: T) -> Result<T> {
        let s =
            T::one() + self.temp_scale_coeff_per_k * (temperature_k - self.reference_temperature_k);
        if s > T::zero() && s.is_finite() {
            Ok(s)
        } else {
            Err(Error::InvalidParameter {
                what: "1 + temp_scale_coeff_per_k * (temperature_k - reference_temperature_k) must be > 0",
            })
        }
    }

    /// Temperature scale-factor error `e_SF = κ_SF·ΔT·a_Rx + κ_b·ΔT`, m/s², for applied
    /// acceleration `accel_true_mps2` at `temperature_k` (eq. (1)).
    pub fn temp_error_mps2(&self, accel_true_mps2: T, temperature_k: T) -> T {
        let dt = temperature_k - self.reference_temperature_k;
        self.temp_scale_coeff_per_k * dt * accel_true_mps2 + self.temp_bias_coeff_mps2_per_k * dt
    }

    /// The predictable error of eq. (3), `δa_p = b_a/K_sf + e_SF + e_gx`, m/s² (true units),
    /// at applied acceleration `accel_true_mps2` and `temperature_k`. At rest and `T = T_ref` it is
    /// `b_a/K_sf + g·sin θ`, the constant that drifts as `δa_p·t` and `½·δa_p·t²` (eq. (4)–(5)).
    pub fn delta_a_p_mps2(&self, accel_true_mps2: T, temperature_k: T) -> T {
        self.bias_mps2 / self.scale_factor
            + self.temp_error_mps2(accel_true_mps2, temperature_k)
            + self.gravity_error_mps2()
    }

    /// Forward model (eq. (1) solved for `a_Mx`): the measured acceleration at nominal
    /// sensitivity, m/s²,
    /// `a_Mx = K_sf·(a_Rx + S_y·a_y + S_z·a_z + e_SF + e_gx) + b_a + w`.
    ///
    /// `w_mps2` is the random error in measured units (e.g.
    /// `noise.white_mps2(dt, z) + drift.total_mps2()`); pass zero for the noise-free output.
    pub fn measure(&self, accel_true_mps2: T, cond: &AxisConditions<T>, w_mps2: T) -> Result<T> {
        let a = finite(accel_true_mps2, "accel_true_mps2")?;
        cond.check()?;
        let w = finite(w_mps2, "w_mps2")?;
        self.validate()?;
        let inner = a
            + self.cross_coupling_y * cond.cross_y_mps2
            + self.cross_coupling_z * cond.cross_z_mps2
            + self.temp_error_mps2(a, cond.temperature_k)
            + self.gravity_error_mps2();
        Ok(self.scale_factor * inner + self.bias_mps2 + w) // eq. (1)
    }

    /// One full noisy sample: propagates `drift` over `dt_s` with draws `z_gm`, `z_rw`, adds
    /// white noise from draw `z_white`, and returns [`measure`](Self::measure) of the result.
    /// This is the function a simulator calls once a sample with its own random draws.
    /// On error `drift` is unchanged.
    #[allow(clippy::too_many_arguments)]
    pub fn measure_noisy(
        &self,
        accel_true_mps2: T,
        cond: &AxisConditions<T>,
        dt_s: T,
        drift: &mut BiasDrift<T>,
        z_white: T,
        z_gm: T,
        z_rw: T,
    ) -> Result<T> {
        let mut d = *drift;
        d.step(&self.noise, dt_s, z_gm, z_rw)?;
        let w = self.noise.white_mps2(dt_s, z_white)? + d.total_mps2();
        let out = self.measure(accel_true_mps2, cond, w)?;
        *drift = d;
        Ok(out)
    }

    /// Inverse model (eq. (2)/(3)): the corrected acceleration, m/s², from a measurement
    /// `accel_meas_mps2` with the known random part `w_mps2` removed (pass zero when `w` is
    /// unknown — the usual case — to get the pre-corrected acceleration of the paper):
    /// `a_Rx = ((a_Mx − b_a − w)/K_sf − S_y·a_y − S_z·a_z − κ_b·ΔT − e_gx) / (1 + κ_SF·ΔT)`.
    pub fn correct(&self, accel_meas_mps2: T, cond: &AxisConditions<T>, w_mps2: T) -> Result<T> {
        let m = finite(accel_meas_mps2, "accel_meas_mps2")?;
        cond.check()?;
        let w = finite(w_mps2, "w_mps2")?;
        self.validate()?;
        let scale = self.temp_scale(cond.temperature_k)?;
        let dtemp = cond.temperature_k - self.reference_temperature_k;
        let num = (m - self.bias_mps2 - w) / self.scale_factor // eq. (2)
            - self.cross_coupling_y * cond.cross_y_mps2
            - self.cross_coupling_z * cond.cross_z_mps2
            - self.temp_bias_coeff_mps2_per_k * dtemp
            - self.gravity_error_mps2();
        Ok(num / scale)
    }

    /// Corrects a block of measurements in place of a caller slice (`out.len() == meas.len()`),
    /// all at the same conditions; `w` taken as zero. No allocation.
    pub fn correct_slice(
        &self,
        accel_meas_mps2: &[T],
        cond: &AxisConditions<T>,
        out_mps2: &mut [T],
    ) -> Result<()> {
        if out_mps2.len() != accel_meas_mps2.len() {
            return Err(Error::LengthMismatch {
                expected: accel_meas_mps2.len(),
                got: out_mps2.len(),
            });
        }
        if accel_meas_mps2.iter().any(|x| !x.is_finite()) {
            return Err(Error::NonFinite {
                what: "accel_meas_mps2",
            });
        }
        for (o, &m) in out_mps2.iter_mut().zip(accel_meas_mps2) {
            *o = self.correct(m, cond, T::zero())?;
        }
        Ok(())
    }
}

/// Returns `dt_s` if finite and > 0.
#[inline]
pub(crate) fn check_dt<T: RealField + Copy>(dt_s: T) -> Result<T> {
    if dt_s.is_finite() && dt_s > T::zero() {
        Ok(dt_s)
    } else {
        Err(Error::InvalidTimeStep)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TOL: f64 = 1e-12;

    fn model() -> AccelErrorModel<f64> {
        AccelErrorModel {
            scale_factor: 1.02,
            bias_mps2: 0.05,
            cross_coupling_y: 0.01,
            cross_coupling_z: -0.02,
            temp_scale_coeff_per_k: 2e-4,
            temp_bias_coeff_mps2_per_k: 1e-3,
            inclination_rad: 0.01,
            ..AccelErrorModel::ideal()
        }
    }

    #[test]
    fn forward_inverse_identity() {
        let m = model();
        let cond = AxisConditions {
            cross_y_mps2: 0.3,
            cross_z_mps2: -1.1,
            temperature_k: 300.0,
        };
        for a in [-20.0, -1.0, 0.0, 0.5, 3.0, 19.6] {
            let meas = m.measure(a, &cond, 0.01).unwrap();
            let back = m.correct(meas, &cond, 0.01).unwrap();
            assert!((back - a).abs() < TOL * (1.0 + a.abs()), "{a} {back}");
        }
    }

    #[test]
    fn delta_a_p_matches_eq3() {
        let m = model();
        let cond = AxisConditions::at_temperature(305.0);
        let a = 2.0;
        let meas = m.measure(a, &cond, 0.0).unwrap();
        // eq. (3): a_R = a_M/K − δa_p (no cross-axis accel, w = 0)
        let r = meas / m.scale_factor - m.delta_a_p_mps2(a, 305.0);
        assert!((r - a).abs() < TOL);
    }

    #[test]
    fn rejects_bad_input() {
        let m = model();
        let cond = AxisConditions::at_temperature(293.15);
        assert!(m.measure(f64::NAN, &cond, 0.0).is_err());
        assert!(m.correct(f64::INFINITY, &cond, 0.0).is_err());
        let bad = AccelErrorModel {
            scale_factor: 0.0,
            ..model()
        };
        assert!(bad.measure(1.0, &cond, 0.0).is_err());
    }
}
