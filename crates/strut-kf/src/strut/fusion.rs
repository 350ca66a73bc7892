//! The paper's inertial/encoder fusion filter (Sec. IV), streaming, for controllers.
//!
//! # The filter
//!
//! The paper estimates the error states `x = [x_p, x_v, x_a]` (eq. 6) of an inertial
//! integration: position, velocity and acceleration errors, propagated with the
//! constant-acceleration transition `F` of eq. (7) and the process noise `Q` of eq. (8)
//! (corrected, see [`models::paper_q`]), and corrected by the encoder through
//! `z = p_inertial − p_encoder = H x + v` with `H = [1 0 0]` (eq. 9).
//!
//! **Closed loop (feedback).** [`StrutFusion`] applies every correction back to the inertial
//! integration at once, so the error state is zero after each fix and the nominal trajectory
//! never drifts away (a feed-forward, open-loop filter would let the nominal position drift as
//! ½·δa_p·t², eq. 5, and lose precision over long runs, in f32 especially). For this linear
//! model the closed-loop error-state filter is algebraically the same as a Kalman filter on the
//! full state `s = [p, v, c]` — strut extension (m), velocity (m/s), and the acceleration
//! correction `c` (m/s²) that is added to the measured acceleration — with the measured
//! acceleration `a_M` as control input:
//!
//! ```text
//! s(k+1) = F s(k) + B a_M,   F = [[1, T, T²/2], [0, 1, T], [0, 0, 1]] (eq. 7),
//!                            B = [T²/2, T, 0]ᵀ                        (eq. 4–5: the integration)
//! z(k)   = p_encoder = [1 0 0] s(k) + v(k)                            (eq. 9)
//! ```
//!
//! The predict step *is* the inertial double integration of eq. (4)–(5) (with the trapezoidal
//! mean of consecutive samples as the acceleration over an interval), and the paper's error
//! state is `x = ŝ − s`. The paper's `x_a` is a random-walk acceleration error: fed back, it is an
//! **accelerometer-bias estimate**, `accel_bias = −c` (m/s²), which absorbs every predictable
//! error δa_p of eq. (3) that the pre-correction left (the project's improvement (1)). The test
//! `closed_loop_equals_open_loop_error_state_filter` checks the equivalence against a literal
//! open-loop error-state implementation.
//!
//! # Time
//!
//! Timestamps are integer nanoseconds on the run clock (`u64`), so an `f32` filter on a
//! controller keeps exact time over hours. Each stream may have its own rate and irregular
//! intervals: an encoder fix between two accelerometer samples propagates the filter to the
//! fix's time first. A fix stamped *earlier* than the filter's time (encoder latency) is applied
//! as a delayed measurement with `H = [1, −L, L²/2]` (the position `L` seconds ago), up to
//! [`FusionConfig::max_latency_s`].
//!
//! # Bad input: one policy for NaN
//!
//! A non-finite number on either stream is a missing sample, never a failure of the filter:
//! it is counted ([`FusionCounters::accel_invalid`], [`FusionCounters::encoder_invalid`]),
//! flagged on the estimate ([`flags::ACCEL_INVALID`], [`flags::ENCODER_INVALID`]) and not
//! applied, and the filter goes on. Nothing panics or stops on data. Each call says so in
//! its own return value: [`StrutFusion::step_accel`] returns the flagged estimate (`Ok`; the
//! last valid acceleration is held, as for a sample beyond the full scale
//! [`FusionConfig::accel_full_scale_mps2`]); [`StrutFusion::fix_encoder`] returns
//! `Err(`[`Error::NonFinite`]`)`, "this fix was not applied", already counted and flagged, as a
//! gated fix returns [`Error::Gated`]: a controller may ignore it (`let _ = f.fix_encoder(…)`).
//! The offline driver, `strut fuse` and the Python bindings follow the same policy (Python's
//! `StrutFusion.fix_encoder` returns `None` for a skipped non-finite fix, and
//! `Run.from_arrays` marks such samples invalid with
//! [`Run::invalidate_non_finite`](crate::run::Run::invalidate_non_finite)). Time going
//! backwards is [`Error::NonMonotonicTime`] and changes nothing. Every function is O(1) and
//! allocation-free.

use nalgebra::{RealField, SMatrix, SVector};

pub use super::config::{DEFAULT_ACCEL_FULL_SCALE_MPS2, FusionConfig, ProcessNoise};
use crate::error::{Error, Result};
use crate::filter::kalman::{FixedModel, KalmanFilter, ScalarInnovation, all_finite, fenced};
use crate::filter::models;

/// Bit flags of an [`Estimate`] (and of the MCAP `StrutEstimate.flags`).
pub mod flags {
    /// An encoder fix was applied at this estimate.
    pub const FIX: u16 = 1 << 0;
    /// An encoder fix was rejected by the innovation gate.
    pub const GATED: u16 = 1 << 1;
    /// No encoder fix for longer than [`FusionConfig::dropout_after_s`](super::FusionConfig):
    /// the estimate is inertial only and its σ grows.
    pub const DROPOUT: u16 = 1 << 2;
    /// The accelerometer sample was not finite (or marked invalid) and was skipped.
    pub const ACCEL_INVALID: u16 = 1 << 3;
    /// An encoder fix was not finite (or marked invalid) and was skipped.
    pub const ENCODER_INVALID: u16 = 1 << 4;
    /// A sample arrived with a timestamp before the filter's time and was skipped.
    pub const OUT_OF_ORDER: u16 = 1 << 5;
    /// The filter has not been initialised by an encoder fix yet.
    pub const UNINITIALISED: u16 = 1 << 6;
    /// The filter started again: after a gap longer than
    /// [`FusionConfig::max_gap_s`](super::FusionConfig) or a prediction that lost definiteness
    /// to rounding (position from the next fix), or when
    /// [`FusionConfig::reacquire_after`](super::FusionConfig) fixes in a row were gated (this
    /// fix re-acquired the encoder with the covariance inflated by P0).
    pub const REINITIALISED: u16 = 1 << 7;
    /// The names of the bits, in bit order: the one mapping from bits to names that files
    /// (`docs/mcap-schema.md`), reports and the Python bindings use. Bit 3 ([`ACCEL_INVALID`])
    /// is `invalid_input` in files, the name the format has had since its first version.
    pub const NAMES: [&str; 8] = [
        "fix",
        "gated",
        "dropout",
        "invalid_input",
        "encoder_invalid",
        "out_of_order",
        "uninitialised",
        "reinitialised",
    ];
}

/// The fused estimate of the strut at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate<T> {
    /// Time on the run clock, ns.
    pub t_ns: u64,
    /// Strut extension from home, m.
    pub position_m: T,
    /// Strut-end velocity, m/s.
    pub velocity_mps: T,
    /// Estimated accelerometer bias (the part of the measured acceleration that is error), m/s².
    pub accel_bias_mps2: T,
    /// Standard deviation of `position_m`, m.
    pub sigma_position_m: T,
    /// Standard deviation of `velocity_mps`, m/s.
    pub sigma_velocity_mps: T,
    /// Standard deviation of `accel_bias_mps2`, m/s².
    pub sigma_accel_bias_mps2: T,
    /// [`flags`] bits.
    pub flags: u16,
}

impl<T: RealField + Copy> Estimate<T> {
    /// The estimate of the full state `x = [p, v, c]` with covariance `p` (`accel_bias = −c`;
    /// σ of a variance rounded below zero is 0); `model_error_m` is added in quadrature to the
    /// position's σ ([`FusionConfig::model_error_m`]).
    pub(crate) fn from_state<const N: usize>(
        t_ns: u64,
        x: &SVector<T, N>,
        p: &SMatrix<T, N, N>,
        flags: u16,
        model_error_m: T,
    ) -> Self {
        let sigma = |i: usize| p[(i, i)].max(T::zero()).sqrt();
        Self {
            t_ns,
            position_m: x[0],
            velocity_mps: x[1],
            accel_bias_mps2: -x[2],
            sigma_position_m: (p[(0, 0)].max(T::zero()) + model_error_m * model_error_m).sqrt(),
            sigma_velocity_mps: sigma(1),
            sigma_accel_bias_mps2: sigma(2),
            flags,
        }
    }
}

/// The outcome of an accepted encoder fix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixOutcome<T> {
    /// Innovation `p_encoder − p_predicted`, m.
    pub innovation_m: T,
    /// Innovation variance, m².
    pub innovation_var_m2: T,
    /// Normalised innovation squared (χ², 1 degree of freedom).
    pub nis: T,
    /// Whether the fix was a filter update with a prior innovation (false for the fix that
    /// initialises the filter and for a re-acquisition, whose log-likelihood is 0).
    scored: bool,
}

impl<T: RealField + Copy> FixOutcome<T> {
    /// Log-likelihood of the prior innovation, `ln N(y; 0, s) = −½ (nis + ln s + ln 2π)`
    /// (0 for the fix that initialises the filter and for a re-acquisition). Computed when asked
    /// for (one `ln`): the per-sample path does not pay for it.
    pub fn log_likelihood(&self) -> T {
        if self.scored {
            ScalarInnovation {
                y: self.innovation_m,
                s: self.innovation_var_m2,
                nis: self.nis,
            }
            .log_likelihood()
        } else {
            T::zero()
        }
    }

    /// An outcome without a prior innovation (log-likelihood 0).
    fn unscored(innovation_m: T, innovation_var_m2: T, nis: T) -> Self {
        Self {
            innovation_m,
            innovation_var_m2,
            nis,
            scored: false,
        }
    }
}

impl<T: RealField + Copy> From<ScalarInnovation<T>> for FixOutcome<T> {
    fn from(i: ScalarInnovation<T>) -> Self {
        Self {
            innovation_m: i.y,
            innovation_var_m2: i.s,
            nis: i.nis,
            scored: true,
        }
    }
}

/// Counters of what the filter saw.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FusionCounters {
    /// Accelerometer samples processed (valid or not).
    pub accel_samples: u64,
    /// Accelerometer samples skipped as non-finite or invalid.
    pub accel_invalid: u64,
    /// Encoder fixes applied.
    pub fixes: u64,
    /// Encoder fixes rejected by the gate.
    pub gated: u64,
    /// Encoder fixes skipped as non-finite, invalid or too old.
    pub encoder_invalid: u64,
    /// Samples (either stream) refused because their time went backwards.
    pub out_of_order: u64,
    /// Re-initialisations (long gaps, re-acquisitions after the gate).
    pub reinitialised: u64,
}

impl FusionCounters {
    /// The names of the counters, in the order of [`FusionCounters::values`]: the one list
    /// that reports, files and the Python bindings take them from.
    pub const NAMES: [&'static str; 7] = [
        "accel_samples",
        "accel_invalid",
        "fixes",
        "gated",
        "encoder_invalid",
        "out_of_order",
        "reinitialised",
    ];

    /// The counters' values, in the order of [`FusionCounters::NAMES`].
    pub fn values(&self) -> [u64; 7] {
        [
            self.accel_samples,
            self.accel_invalid,
            self.fixes,
            self.gated,
            self.encoder_invalid,
            self.out_of_order,
            self.reinitialised,
        ]
    }

    /// `(name, value)` of every counter, in the order of [`FusionCounters::NAMES`].
    pub fn named(&self) -> impl Iterator<Item = (&'static str, u64)> {
        Self::NAMES.into_iter().zip(self.values())
    }
}

use crate::num::c;

/// Transition `F`, control input `B` and process noise `Q` of one interval.
pub(crate) type Model<T> = (
    SMatrix<T, STATES, STATES>,
    SMatrix<T, STATES, 1>,
    SMatrix<T, STATES, STATES>,
);

/// Number of states of the fusion filter: `[p, v, c, d, a]` (`a` is used only in the
/// measurement form, [`FusionConfig::jerk_psd_m2ps5`] > 0, and stays 0 otherwise).
pub const STATES: usize = 5;

/// Longest alignment at rest ([`StrutFusion::start_alignment`]), ns: 10 s.
const ALIGN_MAX_NS: u64 = 10_000_000_000;
/// Smallest band around the first fix within which the alignment takes the strut at rest, m
/// (2 µm: a quantised encoder at rest toggles by a step; a strut moving at 5 mm/s leaves it in
/// 0.4 ms).
const ALIGN_BAND_M: f64 = 2e-6;
/// Samples the alignment takes before it tests them against their own scatter.
const ALIGN_MIN_SAMPLES: u32 = 16;
/// NIS of an accelerometer sample beyond which the alignment takes the strut to be moving
/// (6σ: a false alarm once in 5·10⁸ samples of white noise).
const ALIGN_NIS_MAX: f64 = 36.0;
/// Measurement form: the filter coasts (see [`coast_jerk_psd`]) once no fix has been accepted
/// for this many of the encoder's usual intervals ([`StrutFusion::fix_gap_ns`]).
const COAST_AFTER_GAPS: u64 = 3;
/// Measurement form, coasting: the time constant (s) of the running mean of the
/// accelerometer's normalised innovations that tests the acceleration state for a lag
/// ([`StrutFusion::coast_test`]).
const COAST_WINDOW_S: f64 = 0.01;
/// Measurement form: the time constant (s) of the running mean square of the accelerometer's
/// innovations, the scale of [`StrutFusion::coast_test`].
const INNOVATION_SCALE_S: f64 = 1.0;
/// Measurement form: the accelerometer samples that [`StrutFusion::coast_test`] needs for its
/// scale before it tests.
const COAST_MIN_SAMPLES: u32 = 100;
/// Measurement form, coasting: the running mean's bound in its own standard deviations (4σ:
/// over a 0.3 s dropout, 30 windows, a false alarm about once in 500 dropouts).
const COAST_Z: f64 = 4.0;
/// Measurement form, coasting: the shortest time constant (s) within which the acceleration
/// state follows the accelerometer ([`coast_jerk_psd`]): 0.25 ms, under an accelerometer's own
/// anti-alias delay.
const COAST_TAU_S: f64 = 2.5e-4;

/// The jerk PSD (m²/s⁵) of the measurement form while it coasts and its acceleration state
/// lags the accelerometer ([`StrutFusion::coast_test`]): at least `r/τ²`, with `r` the
/// accelerometer's white PSD and `τ` the longer of [`COAST_TAU_S`] and the accelerometer's
/// sample interval `accel_gap_ns`, so that the acceleration state follows the accelerometer
/// within `τ`, as the control form integrates it. (`τ` below the sample interval would not
/// follow it faster, but the white jerk within each interval, which no sample sees, would add
/// `q_j T³/3` of velocity variance a sample, more than the accelerometer's noise `r T`.)
///
/// Why: the configured `jerk_psd_m2ps5` is tuned with the encoder present, where it trades the
/// acceleration state's lag `√(r/q_j)` against the accelerometer's noise and the next fix
/// takes out what the lag did. Without fixes the lag's error is integrated twice: on outside
/// machine 15 (`tools/outside_sim.py`) a calibration with an 18 ms lag coasted 15 mm through a
/// 0.2 s dropout in a 0.28 m/s move, with a σ of 2.2 mm at its end; the accelerometer's noise explains
/// 1 mm. Coasting, the accelerometer is the only sensor, and its samples are taken as they
/// are: the position's variance then grows as the control form's, `r T³/3`.
///
/// Not from the start of every coast: where the dropout falls in a slow move the configured
/// lag smooths the accelerometer's noise, and the coast is far better for it (machine 15's
/// calibration run: 95 µm at the end of its dropout, against 1.8 mm following the
/// accelerometer). So the filter switches only once the accelerometer's innovations show the
/// lag: their running mean leaves its [`COAST_Z`]σ band.
fn coast_jerk_psd<T: RealField + Copy>(cfg: &FusionConfig<T>, accel_gap_ns: u64) -> T {
    match cfg.process_noise {
        ProcessNoise::Physical {
            accel_white_psd_m2ps3: r,
            ..
        } => {
            let tau: T = c(COAST_TAU_S.max(accel_gap_ns as f64 * 1e-9));
            cfg.jerk_psd_m2ps5.max(r / (tau * tau))
        }
        ProcessNoise::Paper { .. } => cfg.jerk_psd_m2ps5,
    }
}

/// Transition, control and process noise of one interval of `dt_s` seconds for the state
/// `s = [p, v, c, d]` (position m, velocity m/s, acceleration correction m/s², drive
/// deflection m) with the measured acceleration `u` as control input.
///
/// Rows `p, v, c` are the paper's eq. (4)–(8): `F` of eq. (7), `B = [T²/2, T, 0]` (the double
/// integration), `Q` from the process-noise model. The deflection `d = x_motor − x_end`
/// obeys the end's equation of motion `a_end = ω_n² d + 2ζω_n ḋ`, i.e. the first-order
/// response `ḋ = (k·(u + c − w_a) − d)/τ` with `k = compliance_s2 = 1/ω_n²` and
/// `τ = compliance_tau_s = 2ζ/ω_n`; over an interval with the input held,
/// `d ← φ d + k(1 − φ)(u + c)` with `φ = e^{−T/τ}` (`τ = 0`: the quasi-static `d = k(u + c)`).
/// The accelerometer's white noise `w_a` (PSD `accel_white_psd_m2ps3`) drives the velocity *and*
/// the deflection, so `Q` carries their cross-covariance exactly; the bias random walk drives
/// `c` and, through it, `v`, `p` and `d`. So the noises the filter assumes independent are:
/// the encoder's, the accelerometer's and the bias's — as they are. `τ` below half a sample
/// interval is taken as half an interval (the sampled noise has no power above Nyquist).
#[allow(non_snake_case)]
pub(crate) fn model<T: RealField + Copy>(cfg: &FusionConfig<T>, dt_s: T) -> Result<Model<T>> {
    if cfg.jerk_psd_m2ps5 > T::zero() {
        return measurement_model(cfg, dt_s);
    }
    let f3 = models::paper_f(dt_s)?; // eq. (7)
    let t = dt_s;
    let half: T = c(0.5);
    let k = cfg.compliance_s2;
    let tau = cfg.compliance_tau_s.max(t * half);
    let phi = (-t / tau).exp();
    let g = T::one() - phi;
    let mut F = SMatrix::<T, STATES, STATES>::zeros();
    F.fixed_view_mut::<3, 3>(0, 0).copy_from(&f3);
    F[(3, 2)] = k * g;
    F[(3, 3)] = phi;
    F[(4, 4)] = T::one();
    let B = SMatrix::<T, STATES, 1>::new(t * t * half, t, T::zero(), k * g, T::zero()); // eq. (4)–(5)
    let mut Q = SMatrix::<T, STATES, STATES>::zeros();
    match cfg.process_noise {
        ProcessNoise::Paper { q0_m2ps4 } => {
            // eq. (8): all noise in the acceleration error; it reaches d through F.
            Q.fixed_view_mut::<3, 3>(0, 0)
                .copy_from(&models::paper_q(dt_s, q0_m2ps4)?);
        }
        ProcessNoise::Physical {
            accel_white_psd_m2ps3: qa,
            bias_rw_psd_m2ps5: qb,
        } => {
            if !(qa.is_finite() && qa >= T::zero() && qb.is_finite() && qb >= T::zero()) {
                return Err(Error::InvalidParameter {
                    what: "accel_white_psd_m2ps3 and bias_rw_psd_m2ps5 must be finite and >= 0",
                });
            }
            let (_, q_b) = models::constant_acceleration(dt_s, qb)?;
            let (_, q_a) = models::constant_velocity(dt_s, qa)?;
            Q.fixed_view_mut::<3, 3>(0, 0).copy_from(&q_b);
            for i in 0..2 {
                for j in 0..2 {
                    Q[(i, j)] += q_a[(i, j)];
                }
            }
            // ∫₀ᵀ of the impulse responses (r = time from impulse to the interval's end):
            // white acceleration noise  h_a(r) = [−r, −1, 0, −(k/τ)e^{−r/τ}],
            // bias random walk          h_b(r) = [r²/2, r, 1, k(1 − e^{−r/τ})].
            let w = DeflectionIntegrals::new(t, tau);
            let b = w.integrated_input(qb, k);
            let pd = qa * (k / tau) * w.i1 + b[0];
            let vd = qa * (k / tau) * w.e1 + b[1];
            let dd = qa * (k * k / (tau * tau)) * w.e2 + b[3];
            for (i, v) in [(0, pd), (1, vd), (2, b[2]), (3, dd)] {
                Q[(i, 3)] = v;
                Q[(3, i)] = v;
            }
        }
    }
    Ok((F, B, Q))
}

/// The integrals of the deflection's impulse responses over one interval `t` with time
/// constant `tau` (see [`model`]).
struct DeflectionIntegrals<T> {
    t: T,
    /// `∫₀ᵀ e^{−r/τ} dr`.
    e1: T,
    /// `∫₀ᵀ e^{−2r/τ} dr`.
    e2: T,
    /// `∫₀ᵀ r e^{−r/τ} dr`.
    i1: T,
    /// `∫₀ᵀ r² e^{−r/τ} dr`.
    i2: T,
}

impl<T: RealField + Copy> DeflectionIntegrals<T> {
    fn new(t: T, tau: T) -> Self {
        let phi = (-t / tau).exp();
        let two: T = c(2.0);
        Self {
            t,
            e1: tau * (T::one() - phi),
            e2: tau * c::<T>(0.5) * (T::one() - phi * phi),
            i1: tau * tau * (T::one() - phi * (T::one() + t / tau)),
            i2: tau * tau * tau * (two - phi * (t * t / (tau * tau) + two * t / tau + two)),
        }
    }

    /// The covariances with `d` of white noise of PSD `q` entering a state `x` that drives
    /// `v` (and `d` through `k`): impulse response `[r²/2, r, 1, k(1 − e^{−r/τ})]` on
    /// `[p, v, x, d]`; returns `[pd, vd, xd, dd]`.
    fn integrated_input(&self, q: T, k: T) -> [T; 4] {
        let (t, half, two) = (self.t, c::<T>(0.5), c::<T>(2.0));
        [
            q * k * (t * t * t / c(6.0) - half * self.i2),
            q * k * (t * t * half - self.i1),
            q * k * (t - self.e1),
            q * k * k * (t - two * self.e1 + self.e2),
        ]
    }
}

/// The measurement form ([`FusionConfig::jerk_psd_m2ps5`] > 0) on `[p, v, c, d, a]`: the
/// constant-acceleration model on `(p, v, a)` driven by white jerk (eq. (7)–(8) with the true
/// acceleration in place of the error), the bias `c` a random walk of its own, and the
/// deflection driven by `a`: `ḋ = (k a − d)/τ`. No control input.
#[allow(non_snake_case)]
fn measurement_model<T: RealField + Copy>(cfg: &FusionConfig<T>, dt_s: T) -> Result<Model<T>> {
    /// The indices of `p, v, a`: the constant-acceleration block.
    const PVA: [usize; 3] = [0, 1, 4];
    let ProcessNoise::Physical {
        bias_rw_psd_m2ps5: qb,
        ..
    } = cfg.process_noise
    else {
        return Err(Error::InvalidParameter {
            what: "jerk_psd_m2ps5 > 0 needs the physical process-noise model",
        });
    };
    let t = dt_s;
    let half: T = c(0.5);
    let k = cfg.compliance_s2;
    let tau = cfg.compliance_tau_s.max(t * half);
    let phi = (-t / tau).exp();
    let (f_ca, q_ca) = models::constant_acceleration(dt_s, cfg.jerk_psd_m2ps5)?;
    if !(qb.is_finite() && qb >= T::zero()) {
        return Err(Error::InvalidParameter {
            what: "bias_rw_psd_m2ps5 must be finite and >= 0",
        });
    }
    let mut F = SMatrix::<T, STATES, STATES>::zeros();
    let mut Q = SMatrix::<T, STATES, STATES>::zeros();
    for (i, &si) in PVA.iter().enumerate() {
        for (j, &sj) in PVA.iter().enumerate() {
            F[(si, sj)] = f_ca[(i, j)];
            Q[(si, sj)] = q_ca[(i, j)];
        }
    }
    F[(2, 2)] = T::one();
    Q[(2, 2)] = qb * t;
    // Deflection: d ← φ d + k(1 − φ)·a for a held over the interval (its change within the
    // interval is the jerk noise's, in Q).
    F[(3, 3)] = phi;
    F[(3, 4)] = k * (T::one() - phi);
    let w = DeflectionIntegrals::new(t, tau);
    let j = w.integrated_input(cfg.jerk_psd_m2ps5, k);
    for (i, v) in [(0, j[0]), (1, j[1]), (4, j[2]), (3, j[3])] {
        Q[(i, 3)] = v;
        Q[(3, i)] = v;
    }
    Ok((F, SMatrix::zeros(), Q))
}

/// `(x, P)` of a filter into the top-left of `(x_out, P_out)` (`N ≤ STATES`), entry by entry
/// with compiler fences between the reads (as the filter's `read_state`): the filter has just
/// stored these entries one by one, and the wide loads of `copy_from` or of a `memcpy` cannot
/// be served from those stores, so they waited for them to retire (perf: 30 % of
/// `fix_encoder`'s samples on one such load; 45 → 36 ns a paper-config sample, best rounds).
#[inline(always)]
#[allow(clippy::inline_always)] // on the per-sample path, like the filter's `read_state`
fn copy_state<T: RealField + Copy, const N: usize>(
    x: &SVector<T, N>,
    p: &SMatrix<T, N, N>,
    x_out: &mut SVector<T, STATES>,
    p_out: &mut SMatrix<T, STATES, STATES>,
) {
    for i in 0..N {
        x_out[i] = fenced(x[i]);
        for j in 0..N {
            p_out[(i, j)] = fenced(p[(i, j)]);
        }
    }
}

/// `(F, Q)` validated once for the per-sample prediction, when they and `B` pass the checks
/// (`None` otherwise: [`KalmanFilter::predict_with_control`] then runs and reports them).
#[allow(non_snake_case)]
fn fixed_model<T: RealField + Copy, const N: usize>(
    F: &SMatrix<T, N, N>,
    B: &SMatrix<T, N, 1>,
    Q: &SMatrix<T, N, N>,
) -> Option<FixedModel<T, N>> {
    if all_finite(B) {
        FixedModel::new(*F, *Q).ok()
    } else {
        None
    }
}

/// The Kalman filter behind [`StrutFusion`], its dimension chosen once from the configuration.
///
/// Without a compliant drive ([`FusionConfig::compliance_s2`] = 0) and in the control form
/// ([`FusionConfig::jerk_psd_m2ps5`] = 0) the deflection `d` and the acceleration `a` have no
/// input, no process noise and zero initial variance (see [`model`], [`StrutFusion::p0`]): they
/// stay exactly zero and every fix has `H = [h_p, h_v, h_c, 0, 0]`. The filter is then the
/// paper's 3-state one on `[p, v, c]` (eq. 6–9), which [`Core::Three`] runs instead of carrying
/// the two idle states through every product; it keeps a 5-state copy of its state (rows 3–4
/// zero) for [`StrutFusion::state`] and [`StrutFusion::covariance`], which lend references.
#[derive(Debug, Clone)]
enum Core<T: RealField + Copy> {
    Five {
        kf: KalmanFilter<T, STATES, 1>,
        /// `F` and `Q` of the model validated once (and `B`, finite), as for
        /// [`Core::Three`]; `None` when they fail the checks.
        fixed: Option<FixedModel<T, STATES>>,
    },
    Three {
        kf: KalmanFilter<T, 3, 1>,
        /// The top-left blocks of the 5-state model `(F, B, Q)`.
        model: (SMatrix<T, 3, 3>, SMatrix<T, 3, 1>, SMatrix<T, 3, 3>),
        /// The same `F` and `Q` validated once (and `B`, finite), for the per-sample
        /// prediction without the per-call checks of `F`, `B` and `Q`; `None` when they fail
        /// the checks (then [`KalmanFilter::predict_with_control`] runs and reports them).
        fixed: Option<FixedModel<T, 3>>,
        x: SVector<T, STATES>,
        p: SMatrix<T, STATES, STATES>,
    },
}

impl<T: RealField + Copy> Core<T> {
    fn new(cfg: &FusionConfig<T>, p0: &SMatrix<T, STATES, STATES>) -> Result<Self> {
        // The configuration is validated: both are finite and ≥ 0.
        let three = cfg.compliance_s2 <= T::zero() && cfg.jerk_psd_m2ps5 <= T::zero();
        let mut core = if three {
            Self::Three {
                kf: KalmanFilter::new(SVector::zeros(), p0.fixed_view::<3, 3>(0, 0).into_owned())?,
                model: (SMatrix::zeros(), SMatrix::zeros(), SMatrix::zeros()),
                fixed: None,
                x: SVector::zeros(),
                p: SMatrix::zeros(),
            }
        } else {
            Self::Five {
                kf: KalmanFilter::new(SVector::zeros(), *p0)?,
                fixed: None,
            }
        };
        core.set_state(SVector::zeros(), *p0)?;
        match &mut core {
            Self::Five { kf, .. } => kf.set_gate(cfg.gate_chi2)?,
            Self::Three { kf, .. } => kf.set_gate(cfg.gate_chi2)?,
        }
        Ok(core)
    }

    #[inline]
    fn x(&self) -> &SVector<T, STATES> {
        match self {
            Self::Five { kf, .. } => kf.x(),
            Self::Three { x, .. } => x,
        }
    }

    #[inline]
    fn p(&self) -> &SMatrix<T, STATES, STATES> {
        match self {
            Self::Five { kf, .. } => kf.p(),
            Self::Three { p, .. } => p,
        }
    }

    /// Copies the 3-state filter's state into the 5-state copy (rows 3–4 stay zero).
    #[inline]
    fn sync(
        kf: &KalmanFilter<T, 3, 1>,
        x: &mut SVector<T, STATES>,
        p: &mut SMatrix<T, STATES, STATES>,
    ) {
        copy_state(kf.x(), kf.p(), x, p);
    }

    /// [`KalmanFilter::set_state`]; the 3-state filter takes the top-left block (the idle
    /// states are zero in everything [`StrutFusion`] passes here).
    fn set_state(&mut self, x5: SVector<T, STATES>, p5: SMatrix<T, STATES, STATES>) -> Result<()> {
        match self {
            Self::Five { kf, .. } => kf.set_state(x5, p5),
            Self::Three { kf, x, p, .. } => {
                kf.set_state(
                    x5.fixed_rows::<3>(0).into_owned(),
                    p5.fixed_view::<3, 3>(0, 0).into_owned(),
                )?;
                Self::sync(kf, x, p);
                Ok(())
            }
        }
    }

    /// A new model of one interval (the 3-state filter keeps its top-left blocks).
    fn set_model(&mut self, m: &Model<T>) {
        match self {
            Self::Three { model, fixed, .. } => {
                *model = (
                    m.0.fixed_view::<3, 3>(0, 0).into_owned(),
                    m.1.fixed_view::<3, 1>(0, 0).into_owned(),
                    m.2.fixed_view::<3, 3>(0, 0).into_owned(),
                );
                *fixed = fixed_model(&model.0, &model.1, &model.2);
            }
            Self::Five { fixed, .. } => {
                *fixed = fixed_model(&m.0, &m.1, &m.2);
            }
        }
    }

    /// The time update with the acceleration as control input (eq. 4–8).
    #[inline]
    fn predict(&mut self, m: &Model<T>, u: T) -> Result<()> {
        let u = SVector::<T, 1>::new(u);
        match self {
            // `m` is the model `fixed` was made from (`set_model`): the same kernel as
            // `predict_with_control` (FixedModel keeps the structure of F) without comparing
            // F, B and Q every sample.
            Self::Five {
                kf,
                fixed: Some(fm),
            } => kf.predict_fixed(fm, &(m.1 * u[0])),
            Self::Five { kf, fixed: None } => kf.predict_with_control(&m.0, &m.2, &m.1, &u),
            Self::Three {
                kf,
                model,
                fixed,
                x,
                p,
            } => {
                let r = match fixed {
                    // `B u` as `predict_with_control` forms it; a non-finite `u` makes it
                    // non-finite (B is finite and nonzero in its first two rows).
                    Some(fm) => kf.predict_fixed(fm, &(model.1 * u[0])),
                    None => kf.predict_with_control(&model.0, &model.2, &model.1, &u),
                };
                Self::sync(kf, x, p);
                r
            }
        }
    }

    /// The encoder fix `H = e_0ᵀ` (eq. 9).
    #[inline]
    fn update_position(&mut self, z: T, r: T) -> Result<ScalarInnovation<T>> {
        match self {
            Self::Five { kf, .. } => kf.update_unit_fast(z, 0, r),
            Self::Three { kf, x, p, .. } => {
                let inn = kf.update_unit_fast(z, 0, r);
                Self::sync(kf, x, p);
                inn
            }
        }
    }

    /// A scalar fix with row `h` (for the 3-state filter, `h` is zero on the idle states).
    fn update_scalar(
        &mut self,
        z: T,
        h: &SMatrix<T, 1, STATES>,
        r: T,
    ) -> Result<ScalarInnovation<T>> {
        match self {
            Self::Five { kf, .. } => kf.update_scalar_lean(z, h, r),
            Self::Three { kf, x, p, .. } => {
                let inn = kf.update_scalar_lean(z, &h.fixed_columns::<3>(0).into_owned(), r);
                Self::sync(kf, x, p);
                inn
            }
        }
    }

    /// [`update_scalar`](Self::update_scalar) with the row `h = ±e_Iᵀ ± e_Jᵀ` (`neg`: the
    /// entries that are −1): the 5-state filter's sparse kernel, the same numbers.
    #[inline]
    fn update_pair<const I: usize, const J: usize>(
        &mut self,
        z: T,
        neg: [bool; 2],
        r: T,
    ) -> Result<ScalarInnovation<T>> {
        match self {
            Self::Five { kf, .. } => kf.update_pair_lean::<I, J>(z, neg, r),
            Self::Three { .. } => {
                let one = |n: bool| if n { -T::one() } else { T::one() };
                let mut h = SMatrix::<T, 1, STATES>::zeros();
                if let Some(v) = h.get_mut(I) {
                    *v = one(neg[0]);
                }
                if let Some(v) = h.get_mut(J) {
                    *v = one(neg[1]);
                }
                self.update_scalar(z, &h, r)
            }
        }
    }
}

/// The streaming inertial/encoder fusion filter of the paper (Sec. IV), closed loop.
///
/// Feed accelerometer samples with [`step_accel`](Self::step_accel) and encoder fixes with
/// [`fix_encoder`](Self::fix_encoder), in time order (ties: either order). The filter starts
/// uninitialised and takes its position from the first encoder fix (velocity 0, bias 0, P0 of
/// the configuration); accelerometer samples before that only set the clock.
///
/// ```
/// use strut_kf::strut::fusion::{FusionConfig, StrutFusion};
///
/// let mut f = StrutFusion::<f64>::new(FusionConfig::paper())?;
/// let mut t_ns = 0u64;
/// f.fix_encoder(t_ns, 0.100)?; // strut at 100 mm
/// for k in 1..=1000u64 {
///     t_ns = k * 1_000_000; // 1 kHz accelerometer
///     f.step_accel(t_ns, 0.0)?;
///     if k % 10 == 0 {
///         f.fix_encoder(t_ns, 0.100)?; // 100 Hz encoder
///     }
/// }
/// let e = f.estimate();
/// assert!((e.position_m - 0.100).abs() < 1e-5);
/// # Ok::<(), strut_kf::Error>(())
/// ```
#[derive(Debug, Clone)]
#[allow(clippy::struct_excessive_bools)] // independent conditions of the filter, not a mode
pub struct StrutFusion<T: RealField + Copy> {
    cfg: FusionConfig<T>,
    kf: Core<T>,
    /// Filter time, ns (None before the first sample of either stream).
    t_ns: Option<u64>,
    /// Last valid measured acceleration, m/s² (None before the first).
    a_held: Option<T>,
    /// Time of the last accepted fix, ns.
    last_fix_ns: Option<u64>,
    initialised: bool,
    gated_in_row: u32,
    counters: FusionCounters,
    /// Flags of the current estimate (reset by every accelerometer sample).
    flags: u16,
    /// The prior before the last accelerometer measurement (measurement form; for RTS), valid
    /// while `accel_prior_set`: kept in place, so that a sample writes its 30 entries once
    /// (an `Option` set anew each sample was zeroed first, then written).
    accel_prior: (u64, SVector<T, STATES>, SMatrix<T, STATES, STATES>),
    accel_prior_set: bool,
    cache_dt_ns: u64,
    /// 0 when `cache` is the configured model; when it is the coasting one
    /// ([`coast_jerk_psd`]), the accelerometer interval (ns) it was made with.
    cache_coast_key: u64,
    cache: Model<T>,
    /// The encoder's usual interval between accepted fixes, ns (0 before two fixes): the
    /// shortest seen, drawn up by the later ones within twice it (so a dropout or gated fixes
    /// do not count). The measurement form coasts after [`COAST_AFTER_GAPS`] of them.
    fix_gap_ns: u64,
    /// The time of the last accelerometer sample (ns) and the interval before it (ns, 0 before
    /// two samples), for [`coast_jerk_psd`].
    last_accel_ns: Option<u64>,
    accel_gap_ns: u64,
    /// Coasting: the running mean of the accelerometer's normalised innovations
    /// ([`Self::coast_test`]), and whether it has shown a lag (then the coasting model of
    /// [`coast_jerk_psd`] runs until the next accepted fix).
    coast_mean: T,
    coast_lag: bool,
    /// Whether [`Self::coast_test`] may switch the model (see [`Self::without_coast_test`]).
    coast_test_on: bool,
    /// The running mean square of the accelerometer's innovations, (m/s²)², over
    /// [`INNOVATION_SCALE_S`] (0 before the first), and the samples in it (the plain mean
    /// until the window is full): the scale of [`Self::coast_test`].
    innovation_ms: T,
    innovation_n: u32,
    /// Measurement form, before the first fix: the sum and count of the valid accelerometer
    /// samples, and the last sample interval (ns) — the strut at rest, their mean is the
    /// initial correction `c` (see [`Self::fix_encoder`]).
    pre_sum: T,
    pre_n: u32,
    pre_dt_ns: u64,
    /// Measurement form: the alignment at rest after the first fix (see
    /// [`Self::start_alignment`]) is on, and the first fix's position (m) and the time it ends
    /// at the latest (ns).
    aligning: bool,
    align_z0_m: T,
    align_until_ns: u64,
    /// The alignment's running mean (m/s²), sum of squared deviations and count of the
    /// accelerometer samples (Welford).
    align_mean: T,
    align_m2: T,
    align_n: u32,
    /// The sum of the samples' variances in the filter's own terms (`r`, m²/s⁴).
    align_r_sum: T,
    /// The encoder readings' running mean (m), sum of squared deviations and count.
    align_z_mean: T,
    align_z_m2: T,
    align_z_n: u32,
    /// The nut's position behind the play, m ([`FusionConfig::backlash_m`]; None before the
    /// first valid encoder reading).
    nut_m: Option<T>,
}

impl<T: RealField + Copy> StrutFusion<T> {
    /// A filter with the given configuration (validated).
    pub fn new(cfg: FusionConfig<T>) -> Result<Self> {
        cfg.validate()?;
        let kf = Core::new(&cfg, &Self::p0(&cfg))?;
        Ok(Self {
            cfg,
            kf,
            t_ns: None,
            a_held: None,
            last_fix_ns: None,
            initialised: false,
            gated_in_row: 0,
            counters: FusionCounters::default(),
            flags: flags::UNINITIALISED,
            accel_prior: (0, SVector::zeros(), SMatrix::zeros()),
            accel_prior_set: false,
            cache_dt_ns: 0,
            cache_coast_key: 0,
            cache: (SMatrix::zeros(), SMatrix::zeros(), SMatrix::zeros()),
            fix_gap_ns: 0,
            last_accel_ns: None,
            accel_gap_ns: 0,
            coast_mean: T::zero(),
            coast_lag: false,
            coast_test_on: true,
            innovation_ms: T::zero(),
            innovation_n: 0,
            pre_sum: T::zero(),
            pre_n: 0,
            pre_dt_ns: 0,
            aligning: false,
            align_z0_m: T::zero(),
            align_until_ns: 0,
            align_mean: T::zero(),
            align_m2: T::zero(),
            align_n: 0,
            align_r_sum: T::zero(),
            align_z_mean: T::zero(),
            align_z_m2: T::zero(),
            align_z_n: 0,
            nut_m: None,
        })
    }

    /// P0: the configured diagonal for `p, v, c`; the deflection starts at 0 (the strut at
    /// rest, or the drive rigid) with the position's variance when the drive is compliant.
    fn p0(cfg: &FusionConfig<T>) -> SMatrix<T, STATES, STATES> {
        let [pp, pv, pc] = cfg.p0_diag;
        let pd = if cfg.compliance_s2 > T::zero() {
            pp
        } else {
            T::zero()
        };
        let pa = if cfg.jerk_psd_m2ps5 > T::zero() {
            pc
        } else {
            T::zero()
        };
        SMatrix::<T, STATES, STATES>::from_diagonal(&SVector::<T, STATES>::new(pp, pv, pc, pd, pa))
    }

    /// The configuration.
    pub fn config(&self) -> &FusionConfig<T> {
        &self.cfg
    }

    /// What the filter has seen so far.
    pub fn counters(&self) -> &FusionCounters {
        &self.counters
    }

    /// True once the first encoder fix has set the position.
    pub fn is_initialised(&self) -> bool {
        self.initialised
    }

    /// The filter's time, ns (None before any sample).
    pub fn time_ns(&self) -> Option<u64> {
        self.t_ns
    }

    /// The full-state covariance `P` of `[p, v, c]` (m², m²/s², m²/s⁴).
    pub fn covariance(&self) -> &SMatrix<T, STATES, STATES> {
        self.kf.p()
    }

    /// The full state `[p m, v m/s, c m/s²]` (`c = −accel_bias`).
    pub fn state(&self) -> &SVector<T, STATES> {
        self.kf.x()
    }

    /// Starts again from the uninitialised state, keeping the configuration and counters.
    pub fn reset(&mut self) -> Result<()> {
        self.kf.set_state(SVector::zeros(), Self::p0(&self.cfg))?;
        self.t_ns = None;
        self.a_held = None;
        self.last_fix_ns = None;
        self.fix_gap_ns = 0;
        self.last_accel_ns = None;
        self.accel_gap_ns = 0;
        self.coast_mean = T::zero();
        self.coast_lag = false;
        self.innovation_ms = T::zero();
        self.innovation_n = 0;
        self.initialised = false;
        self.flags = flags::UNINITIALISED;
        self.pre_sum = T::zero();
        self.pre_n = 0;
        self.pre_dt_ns = 0;
        self.aligning = false;
        self.nut_m = None;
        Ok(())
    }

    /// The nut's position (m) that the encoder reading `screw_m` implies through the play
    /// [`FusionConfig::backlash_m`]: `u ← clamp(u, z − b/2, z + b/2)`, from `u = z` (the
    /// reading itself without play); for a negative play (on the encoder's side) `2z − u`
    /// with `|b|` in the clamp. Every [`Self::fix_encoder`] applies it; a caller that skips a
    /// fix (a held-out one, say) calls it to keep the play's state.
    pub fn take_up_play(&mut self, screw_m: T) -> T {
        let half = self.cfg.backlash_m.abs() * c(0.5);
        if half <= T::zero() || !screw_m.is_finite() {
            return screw_m;
        }
        let u = self
            .nut_m
            .map_or(screw_m, |u| u.max(screw_m - half).min(screw_m + half));
        self.nut_m = Some(u);
        if self.cfg.backlash_m < T::zero() {
            // The play on the encoder's side: the strut leads the reading by `|b|/2` in the
            // direction of travel, `2z − u` (reached once the reading has moved `|b|` past a
            // reversal; see `FusionConfig::backlash_m`).
            screw_m + screw_m - u
        } else {
            u
        }
    }

    /// The current estimate.
    pub fn estimate(&self) -> Estimate<T> {
        let x = self.kf.x();
        let p = self.kf.p();
        let mut fl = self.flags;
        if !self.initialised {
            fl |= flags::UNINITIALISED;
        } else if let (Some(t), Some(tf)) = (self.t_ns, self.last_fix_ns) {
            let since_s: T = c((t.saturating_sub(tf)) as f64 * 1e-9);
            if since_s > self.cfg.dropout_after_s {
                fl |= flags::DROPOUT;
            }
        }
        Estimate::from_state(self.t_ns.unwrap_or(0), x, p, fl, self.cfg.model_error_m)
    }

    /// Advances the compliance term's low-pass with a new valid sample.
    fn propagate(&mut self, t_ns: u64, u: T) -> Result<()> {
        let Some(t0) = self.t_ns else {
            self.t_ns = Some(t_ns);
            return Ok(());
        };
        let dt_ns = t_ns - t0;
        if dt_ns == 0 {
            return Ok(());
        }
        // The cached interval passed this test when it was cached (the configuration does not
        // change): only a new interval needs the conversion and the comparison.
        if dt_ns != self.cache_dt_ns && c::<T>(dt_ns as f64 * 1e-9) > self.cfg.max_gap_s {
            // Too long to predict across: start again from the next fix.
            self.initialised = false;
            self.t_ns = Some(t_ns);
            self.counters.reinitialised += 1;
            self.flags |= flags::UNINITIALISED;
            return Ok(());
        }
        let coast_key = if self.coast_lag && self.coasting(t_ns) {
            self.accel_gap_ns.max(1)
        } else {
            0
        };
        if dt_ns != self.cache_dt_ns || coast_key != self.cache_coast_key {
            let dt_s: T = c(dt_ns as f64 * 1e-9);
            self.cache = if coast_key > 0 {
                let mut cfg = self.cfg;
                cfg.jerk_psd_m2ps5 = coast_jerk_psd(&self.cfg, self.accel_gap_ns);
                model(&cfg, dt_s)?
            } else {
                model(&self.cfg, dt_s)?
            };
            self.kf.set_model(&self.cache);
            self.cache_dt_ns = dt_ns;
            self.cache_coast_key = coast_key;
        }
        match self.kf.predict(&self.cache, u) // eq. (4)–(8)
        {
            Ok(()) => {}
            // The prediction overflowed or lost definiteness to rounding (extreme covariances,
            // f32): nothing sensible can be carried forward, so start again from the next fix.
            Err(Error::NotPositiveDefinite { .. } | Error::NonFinite { .. }) => {
                self.initialised = false;
                self.counters.reinitialised += 1;
                self.flags |= flags::UNINITIALISED;
            }
            Err(e) => return Err(e),
        }
        self.t_ns = Some(t_ns);
        Ok(())
    }

    /// Whether the measurement form coasts at `t_ns`: no fix accepted for more than
    /// [`COAST_AFTER_GAPS`] of the encoder's usual intervals (see [`coast_jerk_psd`]).
    #[inline]
    fn coasting(&self, t_ns: u64) -> bool {
        self.fix_gap_ns > 0
            && self.measurement_form()
            && self.last_fix_ns.is_some_and(|tf| {
                t_ns.saturating_sub(tf) > self.fix_gap_ns.saturating_mul(COAST_AFTER_GAPS)
            })
    }

    /// Tests the accelerometer's innovation `y` (m/s²) of the sample at `t_ns` (ns), `dt_ns`
    /// after the one before, for a lag of the acceleration state while coasting.
    ///
    /// The scale is the innovations' own running mean square `σ²` over
    /// [`INNOVATION_SCALE_S`], kept at every sample, not the filter's innovation variance: a
    /// calibration fits the accelerometer's white PSD and the jerk PSD for their ratio (the
    /// lag) with the encoder present, and their level can be far from the sensor's (a twin
    /// machine's calibration took it 6600× the true PSD, and the filter's own variance hid a
    /// lag of 1 s). Coasting, the running mean `m` of `y/σ` over [`COAST_WINDOW_S`]
    /// (`m ← (1 − α)m + α·y/σ`, `α = dt/window`) has variance `α/(2 − α)` while the state
    /// follows the accelerometer; beyond [`COAST_Z`] of its standard deviations it lags, and the
    /// coasting model of [`coast_jerk_psd`] runs until the next accepted fix.
    fn coast_test(&mut self, t_ns: u64, dt_ns: u64, y: T) {
        let dt_s = dt_ns as f64 * 1e-9;
        if !y.is_finite() {
            return;
        }
        let scale = self.innovation_ms;
        self.innovation_n = self.innovation_n.saturating_add(1);
        let beta: T = c((dt_s / INNOVATION_SCALE_S).max(1.0 / f64::from(self.innovation_n)));
        self.innovation_ms = scale * (T::one() - beta) + beta * y * y;
        // The scale needs a few samples (a t-test on fewer would need a wider bound).
        if self.coast_lag
            || !self.coast_test_on
            || self.innovation_n < COAST_MIN_SAMPLES
            || !self.coasting(t_ns)
        {
            return;
        }
        let alpha: T = c((dt_s / COAST_WINDOW_S).min(1.0));
        self.coast_mean = self.coast_mean * (T::one() - alpha) + alpha * y / scale.sqrt();
        let z: T = c(COAST_Z);
        if self.coast_mean * self.coast_mean * (c::<T>(2.0) - alpha) > z * z * alpha {
            self.coast_lag = true;
        }
    }

    /// Turns [`Self::coast_test`] off: the filter coasts on its configured model throughout.
    /// For a criterion that identifies the model from its predictions over gaps
    /// (`calibration::holdout_rms_m`): the switch would hide the lag the criterion is there
    /// to see.
    pub(crate) fn without_coast_test(mut self) -> Self {
        self.coast_test_on = false;
        self
    }

    /// Records an accepted fix at `t_ns` (ns): the time of the last one, and the encoder's
    /// usual interval [`Self::fix_gap_ns`]; a coast ends.
    fn fix_accepted(&mut self, t_ns: u64) {
        self.coast_mean = T::zero();
        self.coast_lag = false;
        if let Some(tf) = self.last_fix_ns
            && t_ns > tf
        {
            let g = t_ns - tf;
            if self.fix_gap_ns == 0 || g < self.fix_gap_ns {
                self.fix_gap_ns = g;
            } else if g <= 2 * self.fix_gap_ns {
                self.fix_gap_ns += (g - self.fix_gap_ns) / 8;
            }
        }
        self.last_fix_ns = Some(self.last_fix_ns.map_or(t_ns, |t| t.max(t_ns)));
    }

    /// Accepts a fix the gate keeps rejecting: position from the fix, velocity and bias kept,
    /// covariance inflated by P0 (always PSD: a sum of PSD matrices).
    fn reacquire(&mut self, t_ns: u64, position_m: T, nis: f64) -> Result<FixOutcome<T>> {
        let x = self.kf.x();
        let innovation_m = position_m - x[0];
        let x_new = SVector::<T, STATES>::new(position_m - x[3], x[1], x[2], x[3], x[4]);
        let p_new = self.kf.p() + Self::p0(&self.cfg);
        self.kf.set_state(x_new, p_new)?;
        self.gated_in_row = 0;
        self.counters.fixes += 1;
        self.counters.reinitialised += 1;
        self.flags |= flags::FIX | flags::REINITIALISED;
        self.fix_accepted(t_ns);
        Ok(FixOutcome::unscored(innovation_m, p_new[(0, 0)], c(nis)))
    }

    /// Whether the accelerometer is a measurement ([`FusionConfig::jerk_psd_m2ps5`] > 0).
    #[inline]
    fn measurement_form(&self) -> bool {
        self.cfg.jerk_psd_m2ps5 > T::zero()
    }

    /// The prior `(t_ns, x, P)` before the last accelerometer update of the measurement
    /// form (for RTS smoothing); `None` in the control form or when the last sample was not a
    /// measurement.
    pub fn accel_prior(&self) -> Option<&(u64, SVector<T, STATES>, SMatrix<T, STATES, STATES>)> {
        self.accel_prior_set.then_some(&self.accel_prior)
    }

    /// The alignment at rest (measurement form): from the first fix until the strut moves,
    /// its acceleration is zero, so the correction `c` (the bias and gravity on an incline) is
    /// minus the mean of the accelerometer samples so far, as a navigation system's
    /// stationary alignment sets it. After each sample's update the filter's `c` is set to that
    /// mean and `a` to 0, and `c`'s variance to the mean's in the filter's own terms (`Σ r/n²`),
    /// with its correlations kept (dropping them made the RTS smoother's pass diverge on 14 of
    /// family 1's 30 machines). When the alignment ends the filter goes on from there.
    ///
    /// Without it `c` started from the first sample alone (one sample's noise: 0.37 m/s² on
    /// family 1's machine 25, whose noise is 0.19 m/s² a sample) and took tens of seconds to
    /// converge, with `a` carrying the opposite error; an outage 2.6 s into the run then
    /// coasted 8.9 mm in 0.26 s (its evaluation run 0: 480.6 µm of error STD, 71.6 µm with `c`
    /// right from the start). The filter's own updates did not average the samples: its
    /// tuned `r` was a tenth of the sensor's noise, so it trusted its first ones.
    ///
    /// It ends for good when the strut moves: when a sample lies beyond 6σ of the mean of the
    /// samples at rest ([`Self::still_at_rest`]), when the encoder leaves its first reading
    /// by more than `ALIGN_BAND_M` plus 6σ of the readings' scatter, or after `ALIGN_MAX_NS`.
    fn start_alignment(&mut self, t_ns: u64, position_m: T) {
        self.aligning = true;
        self.align_z0_m = position_m;
        self.align_until_ns = t_ns.saturating_add(ALIGN_MAX_NS);
        self.align_mean = T::zero();
        self.align_m2 = T::zero();
        self.align_n = 0;
        self.align_r_sum = T::zero();
        self.align_z_mean = position_m;
        self.align_z_m2 = T::zero();
        self.align_z_n = 1;
    }

    /// Ends the alignment when the encoder has left its readings at rest (the strut moves):
    /// by more than `ALIGN_BAND_M` plus 6σ of their own scatter from their mean, or from the
    /// first reading by more than `ALIGN_BAND_M` plus that; or when its time is up. The band
    /// is measured, not the filter's `R` (a tuned `R` scales with the noise scale, and the
    /// estimates must not).
    fn end_alignment_if_moved(&mut self, t_ns: u64, position_m: T) {
        let var = if self.align_z_n > 1 {
            self.align_z_m2 / c::<T>(f64::from(self.align_z_n - 1))
        } else {
            T::zero()
        };
        let band = c::<T>(ALIGN_BAND_M) + (c::<T>(ALIGN_NIS_MAX) * var).sqrt();
        let d = position_m - self.align_z_mean;
        let near = d.abs() <= band && (position_m - self.align_z0_m).abs() <= band;
        if !near || t_ns > self.align_until_ns {
            self.aligning = false;
            return;
        }
        self.align_z_n += 1;
        let n = c::<T>(f64::from(self.align_z_n));
        self.align_z_mean += d / n;
        self.align_z_m2 += d * (position_m - self.align_z_mean);
    }

    /// One step of the alignment (see above).
    fn align_at_rest(&mut self) {
        if self.align_n < 2 {
            return;
        }
        // The mean's variance in the filter's own terms, `Σ r_i/n²`: a tuned configuration's
        // Q, R and P0 are scaled together to its NIS, which must leave every estimate as it
        // is (`calibration::scale_noise`); the samples' measured scatter, put in instead, did
        // not scale with them and moved the estimates by 1.8 µm at a scale of 4.
        let n = c::<T>(f64::from(self.align_n));
        let var_mean = self.align_r_sum / (n * n);
        let mut x = *self.kf.x();
        let mut p = *self.kf.p();
        x[2] = -self.align_mean;
        x[4] = T::zero();
        // c's variance becomes the mean's, its correlations kept: P ← D P D with D = 1 but
        // for c's entry (a congruence: P stays positive semi-definite).
        let pcc = p[(2, 2)];
        if pcc > T::zero() && var_mean > T::zero() {
            let g = (var_mean / pcc).sqrt();
            for i in 0..STATES {
                p[(i, 2)] *= g;
                p[(2, i)] *= g;
            }
        }
        if self.kf.set_state(x, p).is_err() {
            self.aligning = false;
        }
    }

    /// Whether the alignment at rest goes on with this accelerometer sample (ending it if
    /// not): within `ALIGN_MAX_NS` of the first fix, and, once `ALIGN_MIN_SAMPLES` samples
    /// are in, within 6σ of the mean of the samples so far, σ their own scatter. The scatter
    /// is measured, not the filter's `r`: a tuned configuration's noise scale may put `r`
    /// well off the sensor's noise (a tenth of it on family 1's machine 25).
    fn still_at_rest(&mut self, t_ns: u64, accel_mps2: T, r: T) -> bool {
        if t_ns > self.align_until_ns {
            self.aligning = false;
            return false;
        }
        let d = accel_mps2 - self.align_mean;
        if self.align_n >= ALIGN_MIN_SAMPLES {
            let var = self.align_m2 / c::<T>(f64::from(self.align_n - 1));
            let near = d * d <= c::<T>(ALIGN_NIS_MAX) * var;
            if !near {
                self.aligning = false;
                return false;
            }
        }
        self.align_n += 1;
        self.align_r_sum += r;
        let n = c::<T>(f64::from(self.align_n));
        self.align_mean += d / n;
        self.align_m2 += d * (accel_mps2 - self.align_mean);
        true
    }

    /// The accelerometer sample at `t_ns` as a measurement `a_M = a − c + n` (measurement
    /// form), `n` of variance `accel_white_psd_m2ps3/T` with `T` the interval since the
    /// filter's previous stop `before` (a sample, or an encoder fix between two samples; a
    /// sample at a fix's own time is not measured). Known and kept: the sample interval would
    /// be the sensor's variance, but the tuned configurations are tuned with this one; with
    /// the sample interval family 1's default NIS went 1.23 → 3.68 and the calibrated median
    /// 20.0 → 22.9 µm (docs/fusion.md, tenth session). A sample the gate rejects (a spike
    /// within the full scale) is skipped and flagged like an invalid one.
    #[allow(non_snake_case)]
    fn measure_accel(&mut self, before: Option<u64>, t_ns: u64, accel_mps2: T) {
        let ProcessNoise::Physical {
            accel_white_psd_m2ps3,
            ..
        } = self.cfg.process_noise
        else {
            return;
        };
        let Some(dt_ns) = before.map(|b| t_ns.saturating_sub(b)).filter(|&d| d > 0) else {
            return;
        };
        let r = accel_white_psd_m2ps3 / c::<T>(dt_ns as f64 * 1e-9);
        if !(r > T::zero() && r.is_finite()) {
            return;
        }
        // Copied entry by entry (`copy_state`): `*self.kf.p()` is a `memcpy` whose wide loads
        // wait for the filter's scalar stores of the same entries to retire.
        // The alignment's test of this sample, on the prior (its update follows the sample's).
        let at_rest = self.aligning && self.still_at_rest(t_ns, accel_mps2, r);
        let slot = &mut self.accel_prior;
        slot.0 = t_ns;
        copy_state(self.kf.x(), self.kf.p(), &mut slot.1, &mut slot.2);
        self.accel_prior_set = true;
        // H = [0, 0, −1, 0, 1].
        if let Ok(inn) = self.kf.update_pair::<2, 4>(accel_mps2, [true, false], r) {
            self.coast_test(t_ns, dt_ns, inn.y);
        } else {
            self.accel_prior_set = false;
            self.counters.accel_invalid += 1;
            self.flags |= flags::ACCEL_INVALID;
            return;
        }
        if at_rest {
            self.align_at_rest();
        }
    }

    /// Advances the filter's clock to `t_ns` (ns) without a new sample, integrating with the
    /// last valid acceleration held. Offline drivers use it to stop at an encoder fix's time.
    /// Time going backwards is [`Error::NonMonotonicTime`] and changes nothing.
    pub fn advance_to(&mut self, t_ns: u64) -> Result<()> {
        if let Some(t0) = self.t_ns
            && t_ns < t0
        {
            return Err(Error::NonMonotonicTime { index: 0 });
        }
        if self.initialised {
            let u = self.a_held.unwrap_or_else(T::zero);
            self.propagate(t_ns, u)
        } else {
            self.t_ns = Some(t_ns);
            Ok(())
        }
    }

    /// Processes one accelerometer sample at `t_ns` (ns): `accel_mps2` is the measured
    /// acceleration along the strut (m/s², at nominal sensitivity, raw or pre-corrected).
    ///
    /// The interval since the previous sample is integrated with the mean of the previous and
    /// this sample (trapezoidal rule). A non-finite sample is skipped: the previous valid value
    /// is held and the estimate is flagged [`flags::ACCEL_INVALID`]. Before the first encoder
    /// fix only the clock advances. Time going backwards is [`Error::NonMonotonicTime`] and
    /// changes nothing.
    pub fn step_accel(&mut self, t_ns: u64, accel_mps2: T) -> Result<Estimate<T>> {
        if let Some(t0) = self.t_ns
            && t_ns < t0
        {
            self.counters.out_of_order += 1;
            return Err(Error::NonMonotonicTime { index: 0 });
        }
        self.counters.accel_samples += 1;
        if let Some(ta) = self.last_accel_ns
            && t_ns > ta
        {
            self.accel_gap_ns = t_ns - ta;
        }
        self.last_accel_ns = Some(t_ns);
        self.flags = 0;
        self.accel_prior_set = false;
        let valid = accel_mps2.is_finite() && accel_mps2.abs() <= self.cfg.accel_full_scale_mps2;
        if !valid {
            self.counters.accel_invalid += 1;
            self.flags |= flags::ACCEL_INVALID;
        }
        let a_new = if valid { Some(accel_mps2) } else { self.a_held };
        if self.initialised {
            let u = match (self.a_held, a_new) {
                (Some(a0), Some(a1)) => (a0 + a1) * c(0.5),
                (None, Some(a)) | (Some(a), None) => a,
                (None, None) => T::zero(),
            };
            let before = self.t_ns;
            if let Err(e) = self.propagate(t_ns, u) {
                self.flags |= flags::ACCEL_INVALID;
                return Err(e);
            }
            if valid && self.initialised && self.measurement_form() {
                self.measure_accel(before, t_ns, accel_mps2);
            }
        } else {
            if valid && self.measurement_form() && self.counters.fixes == 0 {
                self.pre_sum += accel_mps2;
                self.pre_n = self.pre_n.saturating_add(1);
                if let Some(t0) = self.t_ns {
                    self.pre_dt_ns = t_ns - t0;
                }
            }
            self.t_ns = Some(t_ns);
        }
        self.a_held = a_new;
        Ok(self.estimate())
    }

    /// The correction `c` the first fix starts from, and what to add to its P0 entry (see
    /// [`Self::fix_encoder`]).
    ///
    /// In the measurement form the strut is taken at rest (a = 0), so `c` starts as minus the
    /// mean of the samples before the fix, and P0 of `c` grows by that mean's variance,
    /// `accel_white_psd_m2ps3/(n·T)`. Taken as 0 with the tight P0 when the first fix came before
    /// the first sample, the error (gravity on the incline) stayed in `c` for seconds, `a`
    /// carried the opposite offset and the deflection `k·a` with it (250 µm on
    /// `inclined_compliant`, seed 2). Otherwise (the control form, a re-initialisation) `c` is
    /// kept.
    fn initial_correction(&self) -> (T, T) {
        if !(self.measurement_form() && self.counters.fixes == 0) {
            return (self.kf.x()[2], T::zero());
        }
        if self.pre_n == 0 {
            // No sample yet: `c` is unknown to the full scale, and the first sample measures it.
            let fs = self.cfg.accel_full_scale_mps2;
            return self
                .a_held
                .map_or((T::zero(), fs * fs), |a| (-a, T::zero()));
        }
        let n = c::<T>(f64::from(self.pre_n));
        let var = match self.cfg.process_noise {
            ProcessNoise::Physical {
                accel_white_psd_m2ps3,
                ..
            } if self.pre_dt_ns > 0 => {
                accel_white_psd_m2ps3 / (n * c::<T>(self.pre_dt_ns as f64 * 1e-9))
            }
            _ => T::zero(),
        };
        (-self.pre_sum / n, var)
    }

    /// Applies an encoder fix: the strut extension `position_m` (m) measured at `t_ns` (ns).
    ///
    /// A fix later than the filter's time propagates the filter to it first (holding the last
    /// acceleration); one earlier by at most [`FusionConfig::max_latency_s`] is applied as a
    /// delayed measurement. Non-finite positions ([`Error::NonFinite`]), fixes older than the
    /// latency limit ([`Error::NonMonotonicTime`]) and fixes rejected by the gate
    /// ([`Error::Gated`]) leave the filter's estimate untouched.
    #[allow(non_snake_case)]
    pub fn fix_encoder(&mut self, t_ns: u64, position_m: T) -> Result<FixOutcome<T>> {
        if !position_m.is_finite() {
            self.counters.encoder_invalid += 1;
            self.flags |= flags::ENCODER_INVALID;
            return Err(Error::NonFinite {
                what: "encoder position",
            });
        }
        let position_m = self.take_up_play(position_m);
        if !self.initialised {
            // First fix (or the first after a long gap): position from the encoder, velocity
            // zero, the bias kept (zero on a new filter; in the measurement form minus the mean
            // measured acceleration, gravity on an incline and the bias), P0.
            let (c0, pc_extra) = self.initial_correction();
            let x0 = SVector::<T, STATES>::new(position_m, T::zero(), c0, T::zero(), T::zero());
            if self.counters.fixes > 0 {
                self.flags |= flags::REINITIALISED;
            }
            let mut p0 = Self::p0(&self.cfg);
            if pc_extra.is_finite() {
                p0[(2, 2)] += pc_extra;
            }
            self.kf.set_state(x0, p0)?;
            if self.measurement_form() && self.counters.fixes == 0 {
                self.start_alignment(t_ns, position_m);
            }
            self.initialised = true;
            self.t_ns = Some(self.t_ns.map_or(t_ns, |t| t.max(t_ns)));
            self.last_fix_ns = Some(t_ns);
            self.counters.fixes += 1;
            self.flags = (self.flags & !flags::UNINITIALISED) | flags::FIX;
            return Ok(FixOutcome::unscored(
                T::zero(),
                self.cfg.p0_diag[0] + self.cfg.r_encoder_m2,
                T::zero(),
            ));
        }
        let now = self.t_ns.unwrap_or(t_ns);
        let r = self.cfg.r_encoder_m2;
        if self.aligning {
            self.end_alignment_if_moved(t_ns, position_m);
        }
        let a = self.a_held.unwrap_or_else(T::zero);
        let compliant = self.cfg.compliance_s2 > T::zero();
        let result = if t_ns >= now {
            self.propagate(t_ns, a)?;
            if compliant {
                // Compliant drive: the encoder sees the motor, z = p + d (improvement (5)),
                // H = [1, 0, 0, 1, 0].
                self.kf
                    .update_pair::<0, 3>(position_m, [false, false], r)
                    .map(FixOutcome::from)
            } else {
                self.kf.update_position(position_m, r).map(FixOutcome::from) // eq. (9)
            }
        } else {
            let lag_s: T = c((now - t_ns) as f64 * 1e-9);
            if lag_s > self.cfg.max_latency_s {
                self.counters.encoder_invalid += 1;
                self.flags |= flags::ENCODER_INVALID;
                return Err(Error::NonMonotonicTime { index: 0 });
            }
            // Delayed fix: p(t − L) = p − L v + ½ L² (c + a_M) for the held input a_M; the
            // deflection is taken as it is now (it changes at the pace of the motion). The
            // offline driver and `strut fuse` order fixes by their corrected time instead, so
            // this approximation only serves a controller that cannot wait.
            let half_l2 = lag_s * lag_s * c(0.5);
            let d = if compliant { T::one() } else { T::zero() };
            if self.measurement_form() {
                let H = SMatrix::<T, 1, STATES>::new(T::one(), -lag_s, T::zero(), d, half_l2);
                self.kf
                    .update_scalar(position_m, &H, r)
                    .map(FixOutcome::from)
            } else {
                let H = SMatrix::<T, 1, STATES>::new(T::one(), -lag_s, half_l2, d, T::zero());
                self.kf
                    .update_scalar(position_m - half_l2 * a, &H, r)
                    .map(FixOutcome::from)
            }
        };
        match result {
            Ok(outcome) => {
                self.gated_in_row = 0;
                self.counters.fixes += 1;
                self.flags |= flags::FIX;
                self.fix_accepted(t_ns);
                Ok(outcome)
            }
            Err(e) => {
                if let Error::Gated { nis } = e {
                    self.counters.gated += 1;
                    self.flags |= flags::GATED;
                    self.gated_in_row = self.gated_in_row.saturating_add(1);
                    if self.cfg.reacquire_after > 0 && self.gated_in_row >= self.cfg.reacquire_after
                    {
                        return self.reacquire(t_ns, position_m, nis);
                    }
                } else {
                    self.counters.encoder_invalid += 1;
                    self.flags |= flags::ENCODER_INVALID;
                }
                Err(e)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Vector3};

    const MS: u64 = 1_000_000;

    #[test]
    #[allow(clippy::float_cmp)] // the play passes readings on unchanged: exact copies
    fn the_play_follows_the_screw_a_half_width_behind_and_stands_across_a_reversal() {
        let mut cfg = FusionConfig::<f64>::paper();
        cfg.backlash_m = 10e-6;
        let mut f = StrutFusion::new(cfg).unwrap();
        let um = |x: f64| x * 1e-6;
        // From u = z, the nut stands until the screw has crossed half the play.
        assert_eq!(f.take_up_play(0.0), 0.0);
        assert_eq!(f.take_up_play(um(3.0)), 0.0);
        // Moving out it trails by b/2 ...
        assert!((f.take_up_play(um(20.0)) - um(15.0)).abs() < 1e-15);
        // ... stands while the screw reverses through the play ...
        assert!((f.take_up_play(um(12.0)) - um(15.0)).abs() < 1e-15);
        assert!((f.take_up_play(um(10.0)) - um(15.0)).abs() < 1e-15);
        // ... and moving in leads by b/2.
        assert!((f.take_up_play(um(0.0)) - um(5.0)).abs() < 1e-15);
        // A non-finite reading is passed on untouched, the state kept.
        assert!(f.take_up_play(f64::NAN).is_nan());
        assert!((f.take_up_play(um(1.0)) - um(5.0)).abs() < 1e-15);
        // reset() starts the play again from the next reading.
        f.reset().unwrap();
        assert_eq!(f.take_up_play(um(40.0)), um(40.0));
        // Without play the reading is the nut's position.
        let mut rigid = StrutFusion::new(FusionConfig::<f64>::paper()).unwrap();
        assert_eq!(rigid.take_up_play(um(3.0)), um(3.0));
        assert_eq!(rigid.take_up_play(um(-7.0)), um(-7.0));
        let mut bad = FusionConfig::<f64>::paper();
        bad.backlash_m = f64::NAN;
        assert!(StrutFusion::new(bad).is_err());
        bad.backlash_m = f64::INFINITY;
        assert!(StrutFusion::new(bad).is_err());
    }

    #[test]
    fn a_play_on_the_encoders_side_puts_the_strut_a_half_width_ahead_of_the_reading() {
        // The encoder behind a 10 µm play: it trails the strut by 5 µm moving either way.
        let mut cfg = FusionConfig::<f64>::paper();
        cfg.backlash_m = -10e-6;
        let mut f = StrutFusion::new(cfg).unwrap();
        let um = |x: f64| x * 1e-6;
        let near = |a: f64, b: f64| (a - b).abs() < 1e-15;
        // From u = z the first reading is taken as it is.
        assert!(near(f.take_up_play(0.0), 0.0));
        // Moving out, once the reading has moved the play, the strut is 5 µm ahead ...
        assert!(near(f.take_up_play(um(10.0)), um(15.0)));
        assert!(near(f.take_up_play(um(20.0)), um(25.0)));
        // ... and stays there at rest.
        assert!(near(f.take_up_play(um(20.0)), um(25.0)));
        // Across a reversal 2z − u runs over to the other side as the reading moves the play
        // back (the strut crossed it before the reading moved) ...
        assert!(near(f.take_up_play(um(15.0)), um(15.0)));
        // ... and moving in the strut is 5 µm behind the reading.
        assert!(near(f.take_up_play(um(10.0)), um(5.0)));
        assert!(near(f.take_up_play(um(0.0)), um(-5.0)));
        // A non-finite reading is passed on untouched.
        assert!(f.take_up_play(f64::NAN).is_nan());
        assert!(near(f.take_up_play(um(0.0)), um(-5.0)));
    }

    /// A literal open-loop (feed-forward) implementation of the paper's error-state filter: the
    /// inertial integration runs uncorrected, the filter estimates its error x = [x_p, x_v, x_a]
    /// (eq. 6–9), and the output is nominal − x.
    struct OpenLoop {
        p_nom: f64,
        v_nom: f64,
        a_prev: f64,
        x: Vector3<f64>,
        p: Matrix3<f64>,
    }

    impl OpenLoop {
        fn step(&mut self, dt: f64, a: f64, q0: f64) {
            let u = 0.5 * (self.a_prev + a);
            self.p_nom += self.v_nom * dt + 0.5 * u * dt * dt; // eq. (5)
            self.v_nom += u * dt; // eq. (4)
            self.a_prev = a;
            let f = models::paper_f(dt).unwrap();
            let q = models::paper_q(dt, q0).unwrap();
            self.x = f * self.x;
            self.p = f * self.p * f.transpose() + q;
        }
        fn fix(&mut self, p_enc: f64, r: f64) {
            let z = self.p_nom - p_enc; // eq. (9)
            let s = self.p[(0, 0)] + r;
            let k = self.p.column(0) / s;
            self.x += k * (z - self.x[0]);
            let ikh = Matrix3::identity() - k * Vector3::new(1.0, 0.0, 0.0).transpose();
            self.p = ikh * self.p * ikh.transpose() + k * r * k.transpose();
        }
        fn position(&self) -> f64 {
            self.p_nom - self.x[0]
        }
    }

    fn accel_profile(k: u64) -> f64 {
        let t = k as f64 * 1e-3;
        2.0 * (3.0 * t).sin() + 0.05 // a constant bias of 0.05 m/s²
    }

    fn truth_position(k: u64) -> f64 {
        let t = k as f64 * 1e-3;
        // ∫∫ 2 sin(3t) = −(2/9) sin(3t) + (2/3) t
        0.1 - (2.0 / 9.0) * (3.0 * t).sin() + (2.0 / 3.0) * t
    }

    #[test]
    fn closed_loop_equals_open_loop_error_state_filter() {
        let cfg = FusionConfig::<f64>::paper();
        let mut f = StrutFusion::new(cfg).unwrap();
        f.step_accel(0, accel_profile(0)).unwrap();
        f.fix_encoder(0, truth_position(0)).unwrap();
        let mut ol = OpenLoop {
            p_nom: truth_position(0),
            v_nom: 0.0,
            a_prev: accel_profile(0),
            x: Vector3::zeros(),
            p: Matrix3::from_diagonal(&Vector3::from(cfg.p0_diag)),
        };
        // The open loop's nominal velocity starts at 0 while the truth's is 2/3 − 2/3 = 0.
        let mut max_rel: f64 = 0.0;
        for k in 1..=3000u64 {
            let a = accel_profile(k);
            f.step_accel(k * MS, a).unwrap();
            ol.step(1e-3, a, 0.09);
            if k % 5 == 0 {
                let z = truth_position(k);
                f.fix_encoder(k * MS, z).unwrap();
                ol.fix(z, cfg.r_encoder_m2);
            }
            let d = (f.estimate().position_m - ol.position()).abs() / ol.position().abs();
            max_rel = max_rel.max(d);
        }
        assert!(
            max_rel < 1e-9,
            "closed vs open loop: max rel diff {max_rel}"
        );
    }

    #[test]
    fn bias_state_absorbs_constant_accel_bias() {
        let cfg = FusionConfig::<f64>::paper();
        let mut f = StrutFusion::new(cfg).unwrap();
        f.fix_encoder(0, truth_position(0)).unwrap();
        f.step_accel(0, accel_profile(0)).unwrap();
        for k in 1..=20_000u64 {
            f.step_accel(k * MS, accel_profile(k)).unwrap();
            f.fix_encoder(k * MS, truth_position(k)).unwrap();
        }
        let e = f.estimate();
        assert!(
            (e.accel_bias_mps2 - 0.05).abs() < 5e-3,
            "bias {}",
            e.accel_bias_mps2
        );
        assert!((e.position_m - truth_position(20_000)).abs() < 1e-6);
    }

    /// The 3-state core equals the 5-state filter it replaces (rows 3–4 idle) to rounding,
    /// through fixes, delayed fixes, gated fixes, re-acquisition, invalid samples and a long
    /// gap, in the paper's and the physical process-noise model.
    #[test]
    fn three_state_core_equals_the_five_state_filter() {
        let physical = FusionConfig {
            process_noise: ProcessNoise::Physical {
                accel_white_psd_m2ps3: 1e-4,
                bias_rw_psd_m2ps5: 1e-6,
            },
            gate_chi2: Some(9.0),
            reacquire_after: 3,
            ..FusionConfig::<f64>::paper()
        };
        for cfg in [FusionConfig::<f64>::paper(), physical] {
            let mut three = StrutFusion::new(cfg).unwrap();
            assert!(matches!(three.kf, Core::Three { .. }));
            let mut five = three.clone();
            let mut kf5 = KalmanFilter::new(SVector::zeros(), StrutFusion::p0(&cfg)).unwrap();
            kf5.set_gate(cfg.gate_chi2).unwrap();
            five.kf = Core::Five {
                kf: kf5,
                fixed: None,
            };
            let close = |a: &[f64], b: &[f64]| {
                let scale = a.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
                a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-9 * scale)
            };
            for k in 0..6000u64 {
                let t = if k > 4000 {
                    k * MS + 70_000_000_000
                } else {
                    k * MS
                };
                let a = if k == 100 { f64::NAN } else { accel_profile(k) };
                let z = match k {
                    2000..=2005 => truth_position(k) + 1e-3, // gated, then re-acquired
                    _ => truth_position(k),
                };
                for f in [&mut three, &mut five] {
                    let _ = f.step_accel(t, a);
                    let _ = if k % 7 == 3 {
                        f.fix_encoder(t.saturating_sub(2 * MS), z) // delayed fix
                    } else {
                        f.fix_encoder(t, z)
                    };
                }
                let (e3, e5) = (three.estimate(), five.estimate());
                assert_eq!(e3.flags, e5.flags, "flags at {k}");
                assert!(
                    close(five.state().as_slice(), three.state().as_slice()),
                    "x at {k}"
                );
                assert!(
                    close(five.covariance().as_slice(), three.covariance().as_slice()),
                    "P at {k}"
                );
            }
            assert_eq!(three.counters(), five.counters());
            assert!(three.counters().reinitialised > 0);
            assert_eq!(three.counters().gated > 0, cfg.gate_chi2.is_some());
        }
    }

    #[test]
    fn paper_p0_choice_does_not_matter_after_convergence() {
        let mut a = StrutFusion::new(FusionConfig::<f64>::paper()).unwrap();
        let mut cfg_b = FusionConfig::<f64>::paper();
        cfg_b.p0_diag = [1.0, 40.0, 300.0]; // the numbers read in metres
        let mut b = StrutFusion::new(cfg_b).unwrap();
        for f in [&mut a, &mut b] {
            f.fix_encoder(0, truth_position(0)).unwrap();
            f.step_accel(0, accel_profile(0)).unwrap();
            for k in 1..=5000u64 {
                f.step_accel(k * MS, accel_profile(k)).unwrap();
                f.fix_encoder(k * MS, truth_position(k)).unwrap();
            }
        }
        let (ea, eb) = (a.estimate(), b.estimate());
        assert!((ea.position_m - eb.position_m).abs() < 1e-7);
    }

    #[test]
    fn bad_input_leaves_state_untouched() {
        let mut f = StrutFusion::new(FusionConfig::<f64>::paper()).unwrap();
        f.fix_encoder(0, 0.1).unwrap();
        f.step_accel(MS, 0.0).unwrap();
        let (x, p) = (*f.state(), *f.covariance());
        assert!(matches!(
            f.fix_encoder(2 * MS, f64::NAN),
            Err(Error::NonFinite { .. })
        ));
        assert!(matches!(
            f.step_accel(0, 0.0),
            Err(Error::NonMonotonicTime { .. })
        ));
        assert_eq!((x, p), (*f.state(), *f.covariance()));
        // NaN accel: skipped, flagged, previous acceleration held, state finite.
        let e = f.step_accel(2 * MS, f64::INFINITY).unwrap();
        assert!(e.flags & flags::ACCEL_INVALID != 0);
        assert!(e.position_m.is_finite() && e.sigma_position_m.is_finite());
        assert_eq!(f.counters().accel_invalid, 1);
        assert_eq!(f.counters().out_of_order, 1);
        assert_eq!(f.counters().encoder_invalid, 1);
    }

    #[test]
    fn gate_rejects_outlier_and_counts_it() {
        let mut cfg = FusionConfig::<f64>::paper();
        cfg.gate_chi2 = Some(25.0);
        let mut f = StrutFusion::new(cfg).unwrap();
        f.fix_encoder(0, 0.1).unwrap();
        for k in 1..=100u64 {
            f.step_accel(k * MS, 0.0).unwrap();
            f.fix_encoder(k * MS, 0.1).unwrap();
        }
        let x = *f.state();
        f.step_accel(101 * MS, 0.0).unwrap();
        let x_pred = *f.state();
        assert!((x_pred[0] - x[0]).abs() < 1e-9);
        assert!(matches!(
            f.fix_encoder(101 * MS, 0.2),
            Err(Error::Gated { .. })
        ));
        assert_eq!(*f.state(), x_pred);
        assert_eq!(f.counters().gated, 1);
        assert!(f.estimate().flags & flags::GATED != 0);
    }

    #[test]
    fn dropout_is_flagged_and_sigma_grows() {
        let mut f = StrutFusion::new(FusionConfig::<f64>::paper()).unwrap();
        f.fix_encoder(0, 0.1).unwrap();
        for k in 1..=100u64 {
            f.step_accel(k * MS, 0.0).unwrap();
            f.fix_encoder(k * MS, 0.1).unwrap();
        }
        let s0 = f.estimate().sigma_position_m;
        let mut last = s0;
        for k in 101..=300u64 {
            let e = f.step_accel(k * MS, 0.0).unwrap();
            assert!(e.sigma_position_m >= last);
            last = e.sigma_position_m;
            if k > 151 {
                assert!(e.flags & flags::DROPOUT != 0, "k={k}");
            }
        }
        assert!(last > 10.0 * s0);
    }

    #[test]
    fn delayed_fix_equals_fix_at_its_time_for_constant_acceleration() {
        // Constant acceleration: the back-extrapolation of the delayed fix is exact up to the
        // process noise over the lag; compare with a filter that gets the fix on time.
        let mut cfg = FusionConfig::<f64>::paper();
        cfg.process_noise = ProcessNoise::Paper { q0_m2ps4: 1e-12 };
        let pos = |t: f64| 0.1 + 0.5 * 0.2 * t * t;
        let mut on_time = StrutFusion::new(cfg).unwrap();
        let mut late = StrutFusion::new(cfg).unwrap();
        for f in [&mut on_time, &mut late] {
            f.fix_encoder(0, 0.1).unwrap();
            f.step_accel(0, 0.2).unwrap();
        }
        for k in 1..=500u64 {
            on_time.step_accel(k * MS, 0.2).unwrap();
            if k % 10 == 0 {
                on_time.fix_encoder(k * MS, pos(k as f64 * 1e-3)).unwrap();
            }
            late.step_accel(k * MS, 0.2).unwrap();
            if k % 10 == 3 && k > 3 {
                // the fix of time k−3 ms arrives 3 ms late
                late.fix_encoder((k - 3) * MS, pos((k - 3) as f64 * 1e-3))
                    .unwrap();
            }
        }
        let (a, b) = (on_time.estimate(), late.estimate());
        assert!((a.position_m - pos(0.5)).abs() < 1e-7);
        assert!(
            (b.position_m - pos(0.5)).abs() < 1e-7,
            "{}",
            b.position_m - pos(0.5)
        );
        // Too old: refused.
        assert!(late.fix_encoder(0, 0.1).is_err());
    }

    #[test]
    fn f32_filter_runs() {
        let mut f = StrutFusion::<f32>::new(FusionConfig::paper()).unwrap();
        f.fix_encoder(0, 0.1).unwrap();
        for k in 1..=10_000u64 {
            f.step_accel(k * MS / 10, 0.0).unwrap();
            if k % 10 == 0 {
                f.fix_encoder(k * MS / 10, 0.1).unwrap();
            }
        }
        let e = f.estimate();
        assert!((e.position_m - 0.1).abs() < 1e-5);
        assert!(e.sigma_position_m.is_finite());
    }

    #[test]
    fn invalid_config_is_refused() {
        let mut cfg = FusionConfig::<f64>::paper();
        cfg.r_encoder_m2 = 0.0;
        assert!(StrutFusion::new(cfg).is_err());
        let mut cfg = FusionConfig::<f64>::paper();
        cfg.process_noise = ProcessNoise::Physical {
            accel_white_psd_m2ps3: f64::NAN,
            bias_rw_psd_m2ps5: 0.0,
        };
        assert!(StrutFusion::new(cfg).is_err());
    }

    #[test]
    fn process_noise_from_allan_terms() {
        use crate::sensor::allan::{NoiseTerm, NoiseTerms};
        let term = |value: f64, tau_s: f64| NoiseTerm {
            value,
            ci68: (value, value),
            ci95: (value, value),
            tau_s,
            unit: "",
        };
        let mut t = NoiseTerms {
            quantisation: None,
            velocity_random_walk: Some(term(0.01, 1.0)),
            bias_instability: Some(term(3e-3, 12.0)),
            rate_random_walk: Some(term(2e-3, 30.0)),
        };
        let ProcessNoise::Physical {
            accel_white_psd_m2ps3,
            bias_rw_psd_m2ps5,
        } = ProcessNoise::from_noise_terms(&t).unwrap()
        else {
            panic!("physical model expected")
        };
        assert!((accel_white_psd_m2ps3 - 1e-4).abs() < 1e-18);
        assert!((bias_rw_psd_m2ps5 - 4e-6).abs() < 1e-18);
        t.rate_random_walk = None;
        let ProcessNoise::Physical {
            bias_rw_psd_m2ps5, ..
        } = ProcessNoise::from_noise_terms(&t).unwrap()
        else {
            panic!("physical model expected")
        };
        assert!((bias_rw_psd_m2ps5 - 9e-6 * 3.0 / 12.0).abs() < 1e-18);
        t.velocity_random_walk = None;
        assert!(matches!(
            ProcessNoise::from_noise_terms(&t),
            Err(Error::NotFound { .. })
        ));
    }

    #[test]
    fn compliance_term_recovers_the_deflection_the_encoder_misses() {
        // The encoder reads the motor: strut-end truth + k·a (a compliant drive of 8 Hz).
        let k = 1.0 / (2.0 * core::f64::consts::PI * 8.0_f64).powi(2);
        let run_with = |compliance_s2: f64| {
            let mut cfg = FusionConfig::<f64>::paper();
            cfg.process_noise = ProcessNoise::Physical {
                accel_white_psd_m2ps3: 1e-8,
                bias_rw_psd_m2ps5: 1e-8,
            };
            cfg.r_encoder_m2 = 1e-12;
            cfg.compliance_s2 = compliance_s2;
            cfg.compliance_tau_s = 0.002;
            let mut f = StrutFusion::new(cfg).unwrap();
            f.fix_encoder(0, truth_position(0) + k * accel_profile(0))
                .unwrap();
            f.step_accel(0, accel_profile(0)).unwrap();
            let mut worst: f64 = 0.0;
            for i in 1..=4000u64 {
                let a_true = accel_profile(i) - 0.05;
                f.step_accel(i * MS, accel_profile(i)).unwrap();
                f.fix_encoder(i * MS, truth_position(i) + k * a_true)
                    .unwrap();
                if i > 2000 {
                    worst = worst.max((f.estimate().position_m - truth_position(i)).abs());
                }
            }
            worst
        };
        let (rigid, compliant) = (run_with(0.0), run_with(k));
        assert!(rigid > 5e-4, "the rigid model follows the encoder: {rigid}");
        assert!(
            compliant < 0.05 * rigid,
            "compliant {compliant} vs rigid {rigid}"
        );
        let mut cfg = FusionConfig::<f64>::paper();
        cfg.compliance_s2 = -1.0;
        assert!(StrutFusion::new(cfg).is_err());
    }

    /// White noise of unit variance, deterministic: the sum of 12 uniforms less 6.
    fn unit_noise(state: &mut u64) -> f64 {
        let mut s = 0.0;
        for _ in 0..12 {
            *state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            s += (*state >> 11) as f64 / (1u64 << 53) as f64;
        }
        s - 6.0
    }

    /// A tuned measurement-form configuration (family 1's machine 25, calibrated: its noise
    /// scale put the white PSD at a tenth of the sensor's).
    fn measurement_form_config() -> FusionConfig<f64> {
        let mut cfg = FusionConfig::<f64>::paper();
        cfg.process_noise = ProcessNoise::Physical {
            accel_white_psd_m2ps3: 7.0e-6,
            bias_rw_psd_m2ps5: 1.5e-8,
        };
        cfg.r_encoder_m2 = 3.0e-15;
        cfg.p0_diag = [2.1e-8, 8.4e-7, 6.3e-6];
        cfg.compliance_s2 = 6.1e-4;
        cfg.compliance_tau_s = 1.0e-3;
        cfg.jerk_psd_m2ps5 = 1.18;
        cfg.gate_chi2 = None;
        cfg
    }

    #[test]
    fn alignment_at_rest_takes_the_correction_from_the_mean_of_the_samples() {
        // At rest on an incline: 1.05 m/s² of gravity and bias under 0.19 m/s² of noise a
        // sample, accelerometer at 1 kHz, encoder at 1.5 kHz reading 0.
        let bias = 1.05;
        let mut noise = 7_u64;
        let mut f = StrutFusion::new(measurement_form_config()).unwrap();
        let mut sum = 0.0;
        let mut n = 0_u32;
        let mut first = None;
        for i in 0..3000u64 {
            // 3 kHz ticks: a fix every 2nd, an accelerometer sample every 3rd, 1 µs after
            // the tick (a sample at a fix's own time has no interval and is not measured).
            let t = i * MS / 3;
            if i % 2 == 0 {
                f.fix_encoder(t, 0.0).unwrap();
            }
            if i % 3 == 0 {
                let a = bias + 0.19 * unit_noise(&mut noise);
                sum += a;
                n += 1;
                let e = f.step_accel(t + 1000, a).unwrap();
                if n == 1 {
                    first = Some((a, e.accel_bias_mps2));
                }
            }
        }
        let e = f.estimate();
        let ((a1, first), mean) = (first.unwrap(), sum / f64::from(n));
        assert!(
            (first - a1).abs() < 1e-3 && (first - mean).abs() > 0.05,
            "the first estimate has one sample alone: {first} ({a1})"
        );
        assert!(f.aligning, "still at rest");
        assert!(
            (e.accel_bias_mps2 - mean).abs() < 0.01,
            "the correction is the samples' mean {mean}: {}",
            e.accel_bias_mps2
        );
    }

    #[test]
    fn alignment_ends_when_the_strut_moves() {
        let bias = 1.05;
        // Moved by the encoder: at rest for 0.5 s, then a ramp of 10 mm/s.
        let mut noise = 11_u64;
        let mut f = StrutFusion::new(measurement_form_config()).unwrap();
        let mut rest = (0.0, 0.0);
        for i in 0..1500u64 {
            let t = i * MS / 3;
            let moving = i >= 1500 / 2;
            if i % 2 == 0 {
                let z = if moving {
                    1e-2 * (t - 250 * MS) as f64 * 1e-9
                } else {
                    0.0
                };
                f.fix_encoder(t, z).unwrap();
            }
            if i % 3 == 0 {
                let a = bias + 0.19 * unit_noise(&mut noise);
                if !moving {
                    rest = (rest.0 + a, rest.1 + 1.0);
                }
                f.step_accel(t + 1000, a).unwrap();
            }
            if i == 747 {
                // The last sample at rest.
                assert!(f.aligning, "at rest");
                let mean = rest.0 / rest.1;
                let got = f.estimate().accel_bias_mps2;
                assert!((got - mean).abs() < 1e-9, "{got} against the mean {mean}");
            }
        }
        assert!(!f.aligning, "the encoder moved");
        // Moved by the accelerometer first (the encoder lags): a 2 m/s² start ends it at once,
        // and that sample does not reach the mean.
        let mut f = StrutFusion::new(measurement_form_config()).unwrap();
        let mut sum = 0.0;
        for i in 0..=200u64 {
            let a = if i == 200 {
                bias + 2.0
            } else {
                bias + 0.19 * unit_noise(&mut noise)
            };
            if i < 200 {
                sum += a;
            }
            f.fix_encoder(i * MS, 0.0).unwrap();
            f.step_accel(i * MS + 1000, a).unwrap();
            if i == 199 {
                assert!((f.estimate().accel_bias_mps2 - sum / 200.0).abs() < 1e-9);
            }
        }
        assert!(!f.aligning, "the accelerometer saw the move");
        // The control form (the paper's filter) has no alignment: its numbers are the paper's.
        let mut f = StrutFusion::new(FusionConfig::<f64>::paper()).unwrap();
        f.fix_encoder(0, 0.0).unwrap();
        f.step_accel(MS, bias).unwrap();
        assert!(!f.aligning);
    }

    #[test]
    fn gate_lockout_is_broken_by_reacquisition() {
        let mut cfg = FusionConfig::<f64>::paper();
        cfg.gate_chi2 = Some(25.0);
        cfg.reacquire_after = 5;
        let mut f = StrutFusion::new(cfg).unwrap();
        f.fix_encoder(0, 0.1).unwrap();
        for k in 1..=100u64 {
            f.step_accel(k * MS, 0.0).unwrap();
            f.fix_encoder(k * MS, 0.1).unwrap();
        }
        // The encoder jumps by 1 mm (lost counts) and stays there.
        let mut reacquired_at = None;
        for k in 101..=120u64 {
            f.step_accel(k * MS, 0.0).unwrap();
            if let Ok(o) = f.fix_encoder(k * MS, 0.101)
                && reacquired_at.is_none()
            {
                assert!(f.estimate().flags & flags::REINITIALISED != 0);
                assert!((o.innovation_m - 1e-3).abs() < 1e-6);
                reacquired_at = Some(k);
            }
        }
        assert_eq!(
            reacquired_at,
            Some(105),
            "the 5th gated fix in a row re-acquires"
        );
        assert!((f.estimate().position_m - 0.101).abs() < 1e-6);
        assert_eq!(f.counters().gated, 4 + 1);
        assert_eq!(f.counters().reinitialised, 1);
    }

    #[test]
    fn a_gap_of_years_reinitialises_instead_of_losing_definiteness() {
        let mut f = StrutFusion::new(FusionConfig::<f64>::paper()).unwrap();
        f.fix_encoder(0, 0.1).unwrap();
        for k in 1..=100u64 {
            f.step_accel(k * MS, 0.01).unwrap();
            f.fix_encoder(k * MS, 0.1).unwrap();
        }
        let bias = f.estimate().accel_bias_mps2;
        let years = 100 * MS + 3 * 365 * 24 * 3600 * 1_000_000_000;
        let e = f.step_accel(years, 0.01).unwrap();
        assert!(e.flags & flags::UNINITIALISED != 0);
        f.fix_encoder(years, 0.2).unwrap();
        let e = f.estimate();
        assert!((e.position_m - 0.2).abs() < 1e-12);
        assert!((e.accel_bias_mps2 - bias).abs() < 1e-12, "bias kept");
        assert!(e.flags & flags::REINITIALISED != 0 && e.flags & flags::FIX != 0);
        assert!(e.sigma_position_m > 0.0 && e.sigma_position_m.is_finite());
        assert_eq!(f.counters().reinitialised, 1);
    }

    /// A 30 mm, 0.3 s move (`A(s − sin 2πs / 2π)`) after a 0.5 s rest, sampled at 4 kHz with
    /// white noise of PSD `noise_psd` (m²/s³), the encoder at 1 kHz exact, and no fix over `dropout`
    /// (seconds from the move's start). Returns the position error (m) and σ (m) at the last
    /// estimate before the first fix after the dropout, the run's last error (m), and whether
    /// the coast test found the state lagging.
    fn coast_through_a_move(
        cfg: FusionConfig<f64>,
        noise_psd: f64,
        dropout: (f64, f64),
    ) -> (f64, f64, f64, bool) {
        let (amp, dur, t0) = (0.03, 0.3, 0.5);
        let tau = core::f64::consts::TAU;
        let truth = |t: f64| -> (f64, f64) {
            let s = ((t - t0) / dur).clamp(0.0, 1.0);
            let a = if (0.0..1.0).contains(&s) && t > t0 {
                amp * tau / (dur * dur) * (tau * s).sin()
            } else {
                0.0
            };
            (amp * (s - (tau * s).sin() / tau), a)
        };
        let sd = (noise_psd * 4000.0).sqrt();
        let mut f = StrutFusion::new(cfg).unwrap();
        let mut noise = 11_u64;
        let mut at_end = (f64::NAN, f64::NAN);
        let mut fired = false;
        for i in 0..4800u64 {
            let t_ns = i * 250_000; // 4 kHz
            let t = t_ns as f64 * 1e-9;
            let (p, a) = truth(t);
            let e = f.step_accel(t_ns, a + sd * unit_noise(&mut noise)).unwrap();
            fired |= f.coast_lag;
            let coasting = t > t0 + dropout.0 && t < t0 + dropout.1;
            if i % 4 == 0 && !coasting {
                if e.flags & flags::DROPOUT != 0 {
                    at_end = (e.position_m - p, e.sigma_position_m);
                }
                f.fix_encoder(t_ns, p).unwrap();
            }
        }
        let (p, _) = truth(1.2);
        (at_end.0, at_end.1, f.estimate().position_m - p, fired)
    }

    /// The measurement form with a white PSD `w` (m²/s³) and a jerk PSD `q` (m²/s⁵), rigid.
    fn coast_config(w: f64, q: f64) -> FusionConfig<f64> {
        let mut cfg = measurement_form_config();
        cfg.compliance_s2 = 0.0;
        cfg.process_noise = ProcessNoise::Physical {
            accel_white_psd_m2ps3: w,
            bias_rw_psd_m2ps5: 1e-8,
        };
        cfg.jerk_psd_m2ps5 = q;
        cfg
    }

    #[test]
    fn a_coast_through_a_fast_move_follows_the_accelerometer_once_the_state_lags() {
        // A calibration that fitted the white PSD at 1000× the sensor's (1e-4 m²/s³) and the
        // jerk PSD for the ratio: the acceleration state lags the samples by √(0.1/0.1) = 1 s,
        // harmless while fixes come (they correct it) and ruinous in a coast through a move
        // (as on the twin family's machine 16: 8 mm through a 0.19 s dropout, with σ 1 mm).
        // The coast test sees the lag in the accelerometer's innovations, on their own scale,
        // and the state follows the samples: the error at the end of a 0.15 s dropout stays
        // within what the sensor's noise explains (√(w T³/3) = 0.34 mm), and σ covers it.
        // (Coasting on the configured lag, before the test: 13.8 mm, σ 0.66 mm.)
        let (err, sigma, last, fired) =
            coast_through_a_move(coast_config(0.1, 0.1), 1e-4, (0.075, 0.225));
        assert!(fired);
        assert!(err.abs() < 1e-3, "error at the end of the dropout {err} m");
        assert!(err.abs() < 2.0 * sigma, "error {err} m, σ {sigma} m");
        assert!(last.abs() < 5e-6, "after the dropout {last} m");
        // A filter tuned to the sensor (a lag of 32 ms) coasts as well as its noise allows.
        let (err, sigma, _, _) =
            coast_through_a_move(coast_config(1e-4, 0.1), 1e-4, (0.075, 0.225));
        assert!(
            err.abs() < 1e-3 && err.abs() < 2.0 * sigma,
            "error {err} m, σ {sigma} m"
        );
    }

    #[test]
    fn a_coast_at_rest_keeps_the_configured_model() {
        // A dropout over the rest before the move: the state does not lag, the test does not
        // fire (its false alarms are rarer than 4σ), and the coast is the configured filter's.
        let (err, sigma, last, fired) =
            coast_through_a_move(coast_config(0.1, 0.1), 1e-4, (-0.4, -0.25));
        assert!(!fired);
        assert!(err.abs() < 2.0 * sigma, "error {err} m, σ {sigma} m");
        assert!(last.abs() < 5e-6, "at the end {last} m");
    }
}
