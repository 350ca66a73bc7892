//! Six strut filters in lockstep and the platform pose they give (`docs/hexapod.md`).
//!
//! [`HexapodFusion`] owns one [`RunDriver`] (a [`StrutFusion`](crate::strut::fusion::StrutFusion)
//! with its event rules) per leg. All legs are sampled at the same instants (one DAQ for the six
//! accelerometers, one controller cycle for the six encoders), so one call feeds six samples.
//!
//! # The swinging leg's accelerometer
//!
//! With the leg vector `l·u` from base joint to platform joint (base frame, `z` up), an
//! accelerometer on the moving tube a distance `d` from the platform joint, sensing along the
//! leg, reads the specific force `f = u·(a_s − g)`, `g = (0, 0, −9.80665) m/s²`. Its position is
//! `b + (l − d)·u`, and with `u·u̇ = 0`, `u·ü = −|u̇|²`:
//!
//! ```text
//! l̈ = f + u·g + (l − d)·|u̇|²
//! ```
//!
//! so each leg's filter is fed `f + u·g + (l − d)|u̇|²`: gravity's share (which changes as the
//! leg tilts) and the centripetal term, from the current pose and twist estimate. The twist is
//! `[v; ω] = J⁻¹ l̇` from the legs' velocity estimates, `u̇ = (ṗ_j − l̇ u)/l` with
//! `ṗ_j = v + ω × (R a_i)`. The pose used is the last one computed, moved on by the twist to the
//! sample's time (the error of that is second order in the sample interval).
//!
//! # Pose and its covariance
//!
//! Every completed sample runs forward kinematics from the previous pose on the legs' lengths
//! `home_i + p̂_i` and propagates the legs' covariance to the pose, `J⁻¹ Σ_L J⁻ᵀ`
//! ([`Hexapod::pose_covariance`]). `Σ_L` is the legs' variances `σ_i²` on the diagonal, less the
//! shared part of each leg's model error `s_i` ([`FusionConfig::shared_model_error_m`]), plus
//! `s sᵀ`: the legs' filters and the rest of their model errors are independent, and what the
//! legs share (a thermal growth of them all) covaries them. With `s = 0` it is
//! [`Hexapod::pose_covariance_diagonal`].
//!
//! # Bad input
//!
//! A leg whose filter is not initialised (no valid encoder fix yet, or restarted) cannot give
//! a length: its last known length is used (home at the start) with σ = [`MISSING_LEG_SIGMA_M`],
//! and the pose is flagged [`pose_flags::LEG_MISSING`]; its σ is correspondingly large. A leg in
//! dropout ([`flags::DROPOUT`]) keeps its inertial estimate, whose σ grows, and the pose is
//! flagged [`pose_flags::LEG_DEGRADED`]. Forward kinematics that fails (a singular pose, no
//! convergence) keeps the last pose and flags [`pose_flags::FK_FAILED`], with an infinite-free
//! covariance inflated by [`FK_FAILED_SIGMA`]; nothing panics. Every function is O(1) and
//! allocation-free.

use nalgebra::{Matrix6, RealField, Vector3, Vector6};

use super::{FkOptions, Hexapod, Pose};
use crate::error::{Error, Result};
use crate::num::c;
use crate::strut::driver::{Output, RunDriver};
use crate::strut::fusion::{Estimate, FusionConfig, flags};

/// Standard gravity, m/s² (the base frame's `g = (0, 0, −9.80665)`).
pub const STANDARD_GRAVITY_MPS2: f64 = 9.806_65;

/// σ given to a leg whose filter has no length (uninitialised), m.
pub const MISSING_LEG_SIGMA_M: f64 = 0.05;

/// σ added to every pose coordinate when forward kinematics failed (m and rad).
pub const FK_FAILED_SIGMA: f64 = 1.0;

/// Bits of [`PoseEstimate::flags`].
pub mod pose_flags {
    /// A leg is in dropout, or was restarted, or had an invalid or gated sample.
    pub const LEG_DEGRADED: u16 = 1 << 0;
    /// A leg had no length (uninitialised): its last length stands in with a large σ.
    pub const LEG_MISSING: u16 = 1 << 1;
    /// Forward kinematics failed (singular or not converged): the last pose is repeated.
    pub const FK_FAILED: u16 = 1 << 2;
    /// The names of the bits, in bit order (files and reports).
    pub const NAMES: [&str; 3] = ["leg_degraded", "leg_missing", "fk_failed"];
}

/// Leg filter flags that make a pose [`pose_flags::LEG_DEGRADED`].
const DEGRADING: u16 = flags::DROPOUT
    | flags::ACCEL_INVALID
    | flags::ENCODER_INVALID
    | flags::GATED
    | flags::REINITIALISED
    | flags::OUT_OF_ORDER;

/// How one leg is fused.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegSetup<T> {
    /// The leg's filter configuration (calibrated per leg).
    pub config: FusionConfig<T>,
    /// Encoder latency removed from the leg's fix stamps, ns.
    pub encoder_latency_ns: u64,
    /// Leg length at encoder extension 0, m (`l = home + extension`).
    pub home_length_m: T,
    /// Distance of the accelerometer from the platform joint towards the base, m.
    pub sensor_offset_m: T,
}

/// The fused platform at one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseEstimate<T: RealField + Copy> {
    /// Time on the run clock, ns.
    pub t_ns: u64,
    /// Platform pose (FK of the fused leg lengths).
    pub pose: Pose<T>,
    /// Twist `[v (m/s), ω (rad/s)]` in the base frame, `J⁻¹ l̇`.
    pub twist: [T; 6],
    /// Covariance of `[t (m), δθ (rad)]`, base frame ([`Hexapod::pose_covariance`]).
    pub covariance: Matrix6<T>,
    /// Each leg's estimate (extension from home, m).
    pub legs: [Estimate<T>; 6],
    /// [`pose_flags`] bits.
    pub flags: u16,
}

/// Six leg filters in lockstep and forward kinematics (module docs).
#[derive(Debug, Clone)]
pub struct HexapodFusion<T: RealField + Copy> {
    kinematics: Hexapod<T>,
    drivers: [RunDriver<T>; 6],
    home_m: [T; 6],
    offset_m: [T; 6],
    /// Each leg's shared model error ([`FusionConfig::shared_model_error_m`]), m.
    shared_m: [T; 6],
    fk: FkOptions<T>,
    slots: [Option<Output<T>>; 6],
    /// Last length of each leg, m (home until the leg has one).
    last_length_m: [T; 6],
    pose: Pose<T>,
    twist: [T; 6],
    pose_t_ns: Option<u64>,
}

impl<T: RealField + Copy> HexapodFusion<T> {
    /// Six leg filters for `kinematics`, starting from `home` (the first FK guess).
    ///
    /// # Errors
    /// A leg's configuration error ([`FusionConfig::validate`]); [`Error::InvalidParameter`] for
    /// a home length that is not finite and positive or a non-finite sensor offset.
    pub fn new(kinematics: Hexapod<T>, legs: &[LegSetup<T>; 6], home: Pose<T>) -> Result<Self> {
        for leg in legs {
            if !(leg.home_length_m.is_finite() && leg.home_length_m > T::zero()) {
                return Err(Error::InvalidParameter {
                    what: "leg home_length_m must be finite and > 0",
                });
            }
            if !leg.sensor_offset_m.is_finite() {
                return Err(Error::InvalidParameter {
                    what: "leg sensor_offset_m must be finite",
                });
            }
        }
        let first = RunDriver::new(legs[0].config)?.with_latency_ns(legs[0].encoder_latency_ns);
        let mut drivers: [RunDriver<T>; 6] = core::array::from_fn(|_| first.clone());
        for (d, leg) in drivers.iter_mut().zip(legs).skip(1) {
            *d = RunDriver::new(leg.config)?.with_latency_ns(leg.encoder_latency_ns);
        }
        let home_m = legs.map(|l| l.home_length_m);
        Ok(Self {
            kinematics,
            drivers,
            home_m,
            offset_m: legs.map(|l| l.sensor_offset_m),
            shared_m: legs.map(|l| l.config.shared_model_error_m),
            fk: FkOptions::default(),
            slots: [None; 6],
            last_length_m: home_m,
            pose: home,
            twist: [T::zero(); 6],
            pose_t_ns: None,
        })
    }

    /// The leg drivers (counters, NIS, likelihood).
    pub fn drivers(&self) -> &[RunDriver<T>; 6] {
        &self.drivers
    }

    /// The last pose computed and its twist.
    pub fn pose(&self) -> (Pose<T>, [T; 6]) {
        (self.pose, self.twist)
    }

    /// The axial acceleration `f + u·g + (l − d)|u̇|²` of each leg at `t_ns` from the raw
    /// specific forces `f` (m/s²), with the last pose moved on to `t_ns` by its twist.
    /// Returns `f` unchanged where the geometry cannot be evaluated.
    pub fn compensate(&self, t_ns: u64, specific_force_mps2: &[T; 6]) -> [T; 6] {
        let dt: T = match self.pose_t_ns {
            Some(t0) if t_ns >= t0 => c((t_ns - t0) as f64 * 1e-9),
            _ => T::zero(),
        };
        let step = self.twist.map(|x| x * dt);
        let pose = self.pose.retract(&step);
        axial_accelerations(
            &self.kinematics,
            &pose,
            &self.twist,
            specific_force_mps2,
            &self.offset_m,
        )
        .unwrap_or(*specific_force_mps2)
    }

    /// Six accelerometer samples at `t_ns` (raw specific force along each leg, m/s², and the
    /// recorder's valid flags). Returns the pose of the previous sample once it is complete.
    pub fn accel(
        &mut self,
        t_ns: u64,
        specific_force_mps2: &[T; 6],
        valid: &[bool; 6],
    ) -> Option<PoseEstimate<T>> {
        let a = self.compensate(t_ns, specific_force_mps2);
        for i in 0..6 {
            if let Some(o) = self.drivers[i].accel(t_ns, a[i], valid[i], &mut ()) {
                self.slots[i] = Some(o);
            }
        }
        self.emit()
    }

    /// Six encoder fixes at `t_ns` (extension from home, m, before the latency is removed).
    /// Returns the pose of the previous sample if these fixes complete it.
    pub fn encoder(
        &mut self,
        t_ns: u64,
        position_m: &[T; 6],
        valid: &[bool; 6],
    ) -> Option<PoseEstimate<T>> {
        for i in 0..6 {
            if let Some(o) = self.drivers[i].encoder(t_ns, position_m[i], valid[i], &mut ()) {
                self.slots[i] = Some(o);
            }
        }
        self.emit()
    }

    /// One leg's encoder fix alone (a controller whose encoders are read at different
    /// instants). Returns a pose when this completes the previous sample on every leg.
    pub fn encoder_leg(
        &mut self,
        leg: usize,
        t_ns: u64,
        position_m: T,
        valid: bool,
    ) -> Option<PoseEstimate<T>> {
        let d = self.drivers.get_mut(leg)?;
        if let Some(o) = d.encoder(t_ns, position_m, valid, &mut ()) {
            self.slots[leg] = Some(o);
        }
        self.emit()
    }

    /// The last sample's pose, once the streams have ended.
    pub fn finish(&mut self) -> Option<PoseEstimate<T>> {
        for i in 0..6 {
            if let Some(o) = self.drivers[i].finish() {
                self.slots[i] = Some(o);
            }
        }
        self.emit()
    }

    /// When every leg has its output for one instant: FK, covariance, flags.
    fn emit(&mut self) -> Option<PoseEstimate<T>> {
        let t = self.slots[0].as_ref()?.estimate.t_ns;
        if self
            .slots
            .iter()
            .any(|s| s.as_ref().is_none_or(|o| o.estimate.t_ns != t))
        {
            return None;
        }
        let outs = self.slots.map(|s| s.map(|o| o.estimate));
        self.slots = [None; 6];
        let legs = outs.map(|o| o.unwrap_or_else(|| empty_estimate(t)));
        Some(self.pose_of(t, &legs))
    }

    /// The pose of six leg estimates at `t_ns` (module docs).
    fn pose_of(&mut self, t_ns: u64, legs: &[Estimate<T>; 6]) -> PoseEstimate<T> {
        let mut fl = 0_u16;
        let mut lengths = [T::zero(); 6];
        let mut rates = [T::zero(); 6];
        let mut var = [T::zero(); 6];
        // The shared part of each usable leg's model error (0 for a missing leg).
        let mut shared = [T::zero(); 6];
        let missing = c::<T>(MISSING_LEG_SIGMA_M);
        for i in 0..6 {
            let e = &legs[i];
            let usable = e.flags & flags::UNINITIALISED == 0
                && e.position_m.is_finite()
                && e.sigma_position_m.is_finite();
            if usable {
                lengths[i] = self.home_m[i] + e.position_m;
                rates[i] = if e.velocity_mps.is_finite() {
                    e.velocity_mps
                } else {
                    T::zero()
                };
                shared[i] = self.shared_m[i];
                // σ² includes the whole model error; its shared part goes off the diagonal.
                var[i] = (e.sigma_position_m * e.sigma_position_m - shared[i] * shared[i])
                    .max(T::zero());
                self.last_length_m[i] = lengths[i];
            } else {
                lengths[i] = self.last_length_m[i];
                var[i] = missing * missing;
                fl |= pose_flags::LEG_MISSING;
            }
            if e.flags & DEGRADING != 0 {
                fl |= pose_flags::LEG_DEGRADED;
            }
        }
        // FK, then the twist and the covariance from the Jacobian at the solution (computed
        // once; the SVD of the singularity test only near the limit): the numbers of
        // `forward`, `jacobian` + LU solve and `pose_covariance_diagonal` at the new pose.
        let solved = self
            .kinematics
            .forward_with_jacobian(&lengths, &self.pose, &self.fk);
        let covariance = if let Ok((pose, j, inv)) = solved {
            self.pose = pose;
            if let Some(tw) = twist_of(&j, &rates) {
                self.twist = tw;
            }
            let sv = Vector6::from_column_slice(&shared);
            let d = Matrix6::from_diagonal(&Vector6::from_column_slice(&var)) + sv * sv.transpose();
            Hexapod::check_leg_covariance(&d)
                .and_then(|()| Hexapod::pose_covariance_with(&j, inv.as_ref(), &d))
                .unwrap_or_else(|_| failed_covariance())
        } else {
            fl |= pose_flags::FK_FAILED;
            failed_covariance()
        };
        self.pose_t_ns = Some(t_ns);
        PoseEstimate {
            t_ns,
            pose: self.pose,
            twist: self.twist,
            covariance,
            legs: *legs,
            flags: fl,
        }
    }
}

/// `J⁻¹ l̇` with the Jacobian `j` at the current pose.
fn twist_of<T: RealField + Copy>(j: &Matrix6<T>, rates: &[T; 6]) -> Option<[T; 6]> {
    let x = j.lu().solve(&Vector6::from_column_slice(rates))?;
    let out = [x[0], x[1], x[2], x[3], x[4], x[5]];
    out.iter().all(|v| T::is_finite(v)).then_some(out)
}

/// Each leg's axial acceleration `l̈ = f + u·g + (l − d)|u̇|²` from its accelerometer's
/// specific force `f` (m/s²) at `pose` with `twist` `[v (m/s), ω (rad/s)]` (base frame) and
/// sensor offsets `d` (m) from the platform joints towards the base (module docs).
///
/// # Errors
/// As [`Hexapod::inverse`].
pub fn axial_accelerations<T: RealField + Copy>(
    kinematics: &Hexapod<T>,
    pose: &Pose<T>,
    twist: &[T; 6],
    specific_force_mps2: &[T; 6],
    sensor_offset_m: &[T; 6],
) -> Result<[T; 6]> {
    let legs = kinematics.inverse(pose)?;
    let rot = pose.orientation().to_rotation_matrix().into_inner();
    let v = Vector3::new(twist[0], twist[1], twist[2]);
    let w = Vector3::new(twist[3], twist[4], twist[5]);
    let g = Vector3::new(T::zero(), T::zero(), -c::<T>(STANDARD_GRAVITY_MPS2));
    let joints = kinematics.platform_joints_m();
    let mut out = *specific_force_mps2;
    for i in 0..6 {
        let d = legs.directions[i];
        let u = Vector3::new(d[0], d[1], d[2]);
        let l = legs.lengths_m[i];
        let a = joints[i];
        let ra = rot * Vector3::new(a[0], a[1], a[2]);
        let pj = v + w.cross(&ra);
        let udot = (pj - u * u.dot(&pj)) / l;
        out[i] =
            specific_force_mps2[i] + u.dot(&g) + (l - sensor_offset_m[i]) * udot.norm_squared();
    }
    Ok(out)
}

fn failed_covariance<T: RealField + Copy>() -> Matrix6<T> {
    let s = c::<T>(FK_FAILED_SIGMA);
    Matrix6::from_diagonal_element(s * s)
}

fn empty_estimate<T: RealField + Copy>(t_ns: u64) -> Estimate<T> {
    Estimate {
        t_ns,
        position_m: T::zero(),
        velocity_mps: T::zero(),
        accel_bias_mps2: T::zero(),
        sigma_position_m: c(MISSING_LEG_SIGMA_M),
        sigma_velocity_mps: T::zero(),
        sigma_accel_bias_mps2: T::zero(),
        flags: flags::UNINITIALISED,
    }
}

/// Tool point `p = t + R·tcp` of a pose and its 3×3 covariance `G Σ Gᵀ`,
/// `G = [I, −[R·tcp]×]` (position m, `tcp` in the platform frame, m).
pub fn tool_point<T: RealField + Copy>(
    pose: &Pose<T>,
    covariance: &Matrix6<T>,
    tcp_m: &[T; 3],
) -> ([T; 3], nalgebra::Matrix3<T>) {
    let r = pose.orientation() * Vector3::new(tcp_m[0], tcp_m[1], tcp_m[2]);
    let t = pose.position_m();
    let p = [t[0] + r.x, t[1] + r.y, t[2] + r.z];
    let mut g = nalgebra::SMatrix::<T, 3, 6>::zeros();
    for k in 0..3 {
        g[(k, k)] = T::one();
    }
    // δp = δt + δθ × r = δt − [r]× δθ.
    let skew = r.cross_matrix();
    for a in 0..3 {
        for b in 0..3 {
            g[(a, b + 3)] = -skew[(a, b)];
        }
    }
    (p, g * covariance * g.transpose())
}
