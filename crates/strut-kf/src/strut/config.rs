//! The configuration of the fusion filter ([`StrutFusion`](super::fusion::StrutFusion)): the
//! process-noise model `Q` (the paper's eq. 8, corrected, or the physical model from the Allan
//! deviation), the encoder's `R` (eq. 9), the drive's structure parameters and the filter's
//! guards. All quantities SI; [`FusionConfig::paper`] is the paper's filter.

use nalgebra::RealField;

use crate::error::{Error, Result};
use crate::num::c;

/// The process-noise model `Q` of the fusion filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ProcessNoise<T> {
    /// The paper's eq. (8), corrected ([`models::paper_q`](crate::filter::models::paper_q)): all noise enters the acceleration
    /// error `x_a`, with `q0_m2ps4` = the paper's `Q(0)`, the variance of the acceleration-error
    /// increment over one filter step (m²/s⁴; the paper uses 0.3² for σ = 0.3 m/s²).
    Paper {
        /// The paper's `Q(0)` (m²/s⁴ per step).
        q0_m2ps4: T,
    },
    /// A physical model: the accelerometer's white noise enters the velocity (PSD
    /// `accel_white_psd_m2ps3` in m²/s³ = (m/s²)²/Hz, the square of the velocity random walk) and the
    /// bias follows a random walk driven by white noise of PSD `bias_rw_psd_m2ps5` (m²/s⁵, the square
    /// of the Allan rate-random-walk coefficient K). Both are what an Allan deviation of a
    /// static recording measures ([`crate::sensor::allan`]).
    Physical {
        /// White acceleration-noise PSD, m²/s³.
        accel_white_psd_m2ps3: T,
        /// Bias random-walk PSD, m²/s⁵.
        bias_rw_psd_m2ps5: T,
    },
}

impl ProcessNoise<f64> {
    /// The physical process noise from the Allan-deviation noise terms of a static recording
    /// ([`crate::sensor::allan::fit_noise_terms`]; the project's improvement (4)):
    /// `accel_white_psd_m2ps3 = N²` from the velocity random walk `N` (m/s/√s), `bias_rw_psd_m2ps5 = K²`
    /// from the rate random walk `K` (m/s²/√s). Without a rate-random-walk region (a short
    /// recording), the bias is modelled as the random walk that reaches the bias instability
    /// `B` at the τ where it was read: `K = B·√(3/τ_B)` (the +½ line through that point).
    ///
    /// # Errors
    /// [`Error::NotFound`] when the curve gave no velocity random walk, or neither a rate
    /// random walk nor a bias instability.
    pub fn from_noise_terms(terms: &crate::sensor::allan::NoiseTerms) -> Result<Self> {
        let n = terms.velocity_random_walk.ok_or(Error::NotFound {
            what: "a velocity random walk (slope -1/2) on the Allan curve",
        })?;
        let k = match (terms.rate_random_walk, terms.bias_instability) {
            (Some(k), _) => k.value,
            (None, Some(b)) => b.value * nalgebra::ComplexField::sqrt(3.0 / b.tau_s),
            (None, None) => {
                return Err(Error::NotFound {
                    what: "a rate random walk or bias instability on the Allan curve",
                });
            }
        };
        Ok(Self::Physical {
            accel_white_psd_m2ps3: n.value * n.value,
            bias_rw_psd_m2ps5: k * k,
        })
    }
}

/// Configuration of [`StrutFusion`](super::fusion::StrutFusion). All quantities SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FusionConfig<T> {
    /// Process noise model.
    pub process_noise: ProcessNoise<T>,
    /// Variance of an encoder fix, m² (the paper's `R`).
    pub r_encoder_m2: T,
    /// Initial covariance diagonal: position m², velocity m²/s², acceleration (bias) m²/s⁴.
    pub p0_diag: [T; 3],
    /// χ² gate on the NIS of an encoder fix (1 degree of freedom), `None` for no gate.
    pub gate_chi2: Option<T>,
    /// After this long without an accepted fix (s), estimates are flagged [`flags::DROPOUT`](super::fusion::flags::DROPOUT).
    pub dropout_after_s: T,
    /// Oldest encoder fix, relative to the filter's time, that is still applied (s).
    pub max_latency_s: T,
    /// Drive-train compliance between the encoder and the strut end, `1/ω_n²` in s² (0 = a
    /// rigid drive, the paper's assumption).
    ///
    /// The encoder sits on the motor; a belt or screw of stiffness `k` between the motor and
    /// the strut end (mass `m`, `ω_n² = k/m`) deflects by `d = x_end − x_motor`, and the
    /// spring (and damper) force is what accelerates the end: `a_end = −ω_n² d − 2ζω_n ḋ`.
    /// The accelerometer therefore *measures* the deflection the encoder cannot see:
    /// `x_motor = x_end + a_end/ω_n² (+ 2ζ ḋ/ω_n)`. With `compliance_s2 > 0` the encoder fix
    /// is modelled as `z = p + compliance_s2·(a_M + c)`, i.e. `H = [1, 0, compliance_s2]`
    /// with the measured acceleration moved to the left side; the damping term (a fraction
    /// 2ζ of the ringing amplitude) is neglected. The accelerometer's sample noise enters
    /// that fix, so `R` grows by `compliance_s2²·σ_a²` (σ_a² from the process-noise model:
    /// `q0_m2ps4` for the paper's, `accel_white_psd_m2ps3/dt` for the physical one). The project's
    /// improvement (5); the value comes from the rig's drive mode or from [`crate::strut::tune`].
    pub compliance_s2: T,
    /// Time constant (s) of the first-order low-pass that smooths the measured acceleration
    /// used in the compliance term (0 = the latest sample). The deflection changes at the
    /// pace of the motion while the accelerometer's noise is white, so a few milliseconds cut
    /// the noise that `compliance_s2·a_M` brings into each fix by `√((2τ + dt)/dt)` at a lag of
    /// about τ. Ignored when `compliance_s2` is 0.
    pub compliance_tau_s: T,
    /// PSD of the white jerk that drives the strut end's true acceleration, m²/s⁵; `0` (the
    /// paper's form) feeds the measured acceleration into the integration as a control input.
    ///
    /// With `jerk_psd_m2ps5 > 0` the true acceleration `a` is a state of its own (white-jerk
    /// random walk) and each accelerometer sample is a *measurement* `a_M = a − c + n` with
    /// variance `accel_white_psd_m2ps3/T` (`T` the sample interval): the filter then smooths the
    /// accelerometer's white noise before it drives the deflection, instead of carrying every
    /// sample's noise into `d` (which makes a noisy accelerometer useless for the compliance
    /// term). Needs [`ProcessNoise::Physical`]. The project's improvement (6), the
    /// measurement-form model of `docs/fusion.md`.
    pub jerk_psd_m2ps5: T,
    /// A gap longer than this (s) between two steps of the filter re-initialises it: the
    /// inertial prediction across it is meaningless, and a covariance grown over hours or
    /// years loses its precision (a later fix could make it indefinite). The next fix sets the
    /// position (velocity zero, bias kept); estimates until then are flagged
    /// [`flags::UNINITIALISED`](super::fusion::flags::UNINITIALISED), the fix [`flags::REINITIALISED`](super::fusion::flags::REINITIALISED).
    pub max_gap_s: T,
    /// After this many encoder fixes in a row rejected by the gate, the next one is accepted by
    /// re-initialising the position from it, with the covariance inflated by P0 (flagged
    /// [`flags::REINITIALISED`](super::fusion::flags::REINITIALISED)): a gate must not lock the encoder out for good after a real
    /// jump. 0 = never (a gated encoder stays out: the right choice when a jump means lost
    /// counts or a stuck encoder, which re-acquisition would take for the truth; the estimate
    /// is flagged `gated` and `dropout` instead).
    pub reacquire_after: u32,
    /// Standard uncertainty of what neither sensor sees (m): thermal growth of the strut,
    /// backlash and structure the model leaves out. It is added in quadrature to the filter's
    /// own position variance in [`Estimate::sigma_position_m`](super::fusion::Estimate::sigma_position_m), so that σ is the *total*
    /// standard uncertainty of the reported position; it does not enter the filter (the NIS
    /// still tests the filter's own innovation covariance). 0 = the filter's P alone (the
    /// paper's σ). `calibration::calibrate` fits it against a reference.
    pub model_error_m: T,
    /// The part of [`FusionConfig::model_error_m`] that this strut shares with the other struts
    /// of one machine, m (0 ≤ it ≤ `model_error_m`; default 0): what grows or shifts in all of
    /// them together, above all a thermal growth, since the struts stand in one air. Only a
    /// machine of several struts reads it: [`HexapodFusion`](crate::hexapod::fusion::HexapodFusion)
    /// covaries legs `i` and `j` by `shared_i · shared_j` in the pose covariance, where six
    /// independent errors would average down. A single strut's σ is unchanged by it
    /// (`model_error_m` already includes it). `hexapod::run::fit_pose_model_error` measures it.
    pub shared_model_error_m: T,
    /// Full scale of the accelerometer, m/s² (> 0): a sample whose magnitude exceeds it is
    /// physically impossible for the part, so it is flagged [`flags::ACCEL_INVALID`](super::fusion::flags::ACCEL_INVALID) and
    /// skipped like a non-finite one (one spike of 1e6 m/s² must not wreck the run). The
    /// default is ±16 g = 156.9 m/s², the largest range of common MEMS parts.
    pub accel_full_scale_mps2: T,
    /// Width `b` of the play (backlash) between the screw the encoder reads and the nut that
    /// carries the strut, m (0 = none, the paper's assumption).
    ///
    /// A dragged nut trails the screw by the play: moving out it sits `b/2` behind the
    /// screw's centre of play, moving in `b/2` ahead, and across a reversal it stands while
    /// the screw crosses the play. So the nut's position follows from the encoder's readings
    /// `z` alone, `u ← clamp(u, z − b/2, z + b/2)` (starting at `u = z`), and every encoder fix
    /// applies `u` instead of `z` ([`StrutFusion::fix_encoder`](super::fusion::StrutFusion::fix_encoder)). Without it the
    /// encoder is wrong by `±b/2` after every reversal, and a tuned `R` grows to absorb that
    /// square wave, which then misweights the encoder against the accelerometer on runs that
    /// reverse more or less often than the one tuned on. `calibration::calibrate` measures it
    /// against a reference; the twin's backlash (`strut_sim::structure`) is this model.
    ///
    /// **Negative: the play on the encoder's side** (an encoder geared or belted to the
    /// screw, whose play the strut does not share): the reading trails the strut by `|b|/2`
    /// in the direction of travel and stands across a reversal while the strut moves on. The
    /// same clamp `u ← clamp(u, z − |b|/2, z + |b|/2)` then gives the strut at `2z − u`,
    /// `z ± |b|/2` while moving and at rest after; over the first `|b|` the reading moves
    /// after a reversal `2z − u` runs from one side to the other, an error of at most `|b|`
    /// there (the reading alone cannot tell when the strut crossed the play). `calibrate`
    /// tells the two sides apart by the sign of the error's step at rest across reversals.
    pub backlash_m: T,
}

/// The default accelerometer full scale, m/s²: ±16 g.
pub const DEFAULT_ACCEL_FULL_SCALE_MPS2: f64 = 16.0 * 9.806_65;

impl<T: RealField + Copy> FusionConfig<T> {
    /// The paper's configuration (Sec. IV), converted to SI:
    ///
    /// - `Q(0) = 0.30² m²/s⁴` ([`ProcessNoise::Paper`]);
    /// - `R(0) = 0.003² mm² = 9·10⁻¹² m²` (the paper's encoder resolution, 3 µm);
    /// - `P0 = diag(1, 40, 300)`: the paper states no units. Its `R` is in mm², so `P0` is read
    ///   in the same millimetre units as variances: 1 mm², 40 mm²/s², 300 mm²/s⁴, i.e.
    ///   `diag(1e-6 m², 4e-5 m²/s², 3e-4 m²/s⁴)`. (Read in metres it would claim an initial
    ///   position uncertainty of 1 m on a 300 mm strut.) The filter forgets `P0` within a few
    ///   fixes, so the choice hardly moves the results; the test
    ///   `paper_p0_choice_does_not_matter_after_convergence` shows it.
    /// - no gate (the paper has none), dropout flag after 50 ms, latency limit 50 ms;
    ///   re-initialisation after a 60 s gap, no re-acquisition after gated fixes.
    pub fn paper() -> Self {
        Self {
            process_noise: ProcessNoise::Paper { q0_m2ps4: c(0.09) },
            r_encoder_m2: c(9e-12),
            p0_diag: [c(1e-6), c(4e-5), c(3e-4)],
            gate_chi2: None,
            dropout_after_s: c(0.05),
            max_latency_s: c(0.05),
            compliance_s2: T::zero(),
            compliance_tau_s: T::zero(),
            max_gap_s: c(60.0),
            reacquire_after: 0,
            model_error_m: T::zero(),
            shared_model_error_m: T::zero(),
            accel_full_scale_mps2: c(DEFAULT_ACCEL_FULL_SCALE_MPS2),
            jerk_psd_m2ps5: T::zero(),
            backlash_m: T::zero(),
        }
    }

    /// The drive mode's natural frequency `1/(2π·√compliance_s2)`, Hz; +∞ for a rigid drive
    /// (`compliance_s2 = 0`).
    ///
    /// ```
    /// use strut_kf::strut::fusion::FusionConfig;
    /// let mut cfg = FusionConfig::<f64>::paper();
    /// assert!(cfg.drive_frequency_hz().is_infinite());
    /// cfg.compliance_s2 = 1.0 / (2.0 * core::f64::consts::PI * 40.0).powi(2);
    /// assert!((cfg.drive_frequency_hz() - 40.0).abs() < 1e-9);
    /// ```
    pub fn drive_frequency_hz(&self) -> T {
        if self.compliance_s2 > T::zero() {
            T::one() / (T::two_pi() * self.compliance_s2.sqrt())
        } else {
            c(f64::INFINITY)
        }
    }

    /// Checks every field (finite, positive where required).
    pub fn validate(&self) -> Result<()> {
        let ok = |v: T| v.is_finite() && v >= T::zero();
        match self.process_noise {
            ProcessNoise::Paper { q0_m2ps4 } => {
                if !ok(q0_m2ps4) {
                    return Err(Error::InvalidParameter {
                        what: "q0_m2ps4 must be finite and >= 0",
                    });
                }
            }
            ProcessNoise::Physical {
                accel_white_psd_m2ps3,
                bias_rw_psd_m2ps5,
            } => {
                if !ok(accel_white_psd_m2ps3) || !ok(bias_rw_psd_m2ps5) {
                    return Err(Error::InvalidParameter {
                        what: "accel_white_psd_m2ps3 and bias_rw_psd_m2ps5 must be finite and >= 0",
                    });
                }
            }
        }
        if !(self.r_encoder_m2.is_finite() && self.r_encoder_m2 > T::zero()) {
            return Err(Error::InvalidParameter {
                what: "r_encoder_m2 must be finite and > 0",
            });
        }
        if !self.p0_diag.iter().all(|&v| ok(v)) {
            return Err(Error::InvalidParameter {
                what: "p0_diag must be finite and >= 0",
            });
        }
        if let Some(g) = self.gate_chi2
            && !(g.is_finite() && g > T::zero())
        {
            return Err(Error::InvalidParameter {
                what: "gate_chi2 must be finite and > 0",
            });
        }
        if !(self.dropout_after_s.is_finite() && self.dropout_after_s > T::zero()) {
            return Err(Error::InvalidParameter {
                what: "dropout_after_s must be finite and > 0",
            });
        }
        if !(self.max_gap_s.is_finite() && self.max_gap_s > T::zero()) {
            return Err(Error::InvalidParameter {
                what: "max_gap_s must be finite and > 0",
            });
        }
        if !ok(self.compliance_tau_s) {
            return Err(Error::InvalidParameter {
                what: "compliance_tau_s must be finite and >= 0",
            });
        }
        if !ok(self.compliance_s2) {
            return Err(Error::InvalidParameter {
                what: "compliance_s2 must be finite and >= 0",
            });
        }
        if !ok(self.max_latency_s) {
            return Err(Error::InvalidParameter {
                what: "max_latency_s must be finite and >= 0",
            });
        }
        if !ok(self.jerk_psd_m2ps5) {
            return Err(Error::InvalidParameter {
                what: "jerk_psd_m2ps5 must be finite and >= 0",
            });
        }
        if self.jerk_psd_m2ps5 > T::zero()
            && matches!(self.process_noise, ProcessNoise::Paper { .. })
        {
            return Err(Error::InvalidParameter {
                what: "jerk_psd_m2ps5 > 0 needs the physical process-noise model",
            });
        }
        if !ok(self.model_error_m) {
            return Err(Error::InvalidParameter {
                what: "model_error_m must be finite and >= 0",
            });
        }
        if !(ok(self.shared_model_error_m) && self.shared_model_error_m <= self.model_error_m) {
            return Err(Error::InvalidParameter {
                what: "shared_model_error_m must be finite, >= 0 and <= model_error_m",
            });
        }
        if !self.backlash_m.is_finite() {
            return Err(Error::InvalidParameter {
                what: "backlash_m must be finite",
            });
        }
        if !(self.accel_full_scale_mps2.is_finite() && self.accel_full_scale_mps2 > T::zero()) {
            return Err(Error::InvalidParameter {
                what: "accel_full_scale_mps2 must be finite and > 0",
            });
        }
        Ok(())
    }
}
