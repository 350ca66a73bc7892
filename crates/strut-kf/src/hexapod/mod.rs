//! Kinematics of a six-strut (Gough–Stewart) hexapod: one tool pose from six strut lengths,
//! and how uncertain that pose is.
//!
//! `no_std`, no allocation, generic over `f32` and `f64` (`T: RealField + Copy`); every
//! function checks its inputs and returns a typed [`Error`] instead of panicking.
//!
//! ## Frames and units
//!
//! - **Base frame**: fixed to the machine; its `z` axis points from the base towards the
//!   platform. Base joints `b_i` are given in it, in m.
//! - **Platform frame**: fixed to the moving platform (the tool). Platform joints `a_i` are
//!   given in it, in m.
//! - A [`Pose`] is the platform frame seen from the base frame: position `t` (m, base frame)
//!   of the platform origin and a unit quaternion `[x, y, z, w]` (ROS / Foxglove order) that
//!   rotates platform-frame vectors into the base frame (`R`).
//! - Leg `i` runs from `b_i` to `t + R a_i`; its length is `l_i = |t + R a_i − b_i|` and its
//!   unit vector `u_i = (t + R a_i − b_i) / l_i` (inverse kinematics, [`Hexapod::inverse`]).
//! - A **twist** is the linear velocity of the platform origin (m/s) and the angular velocity
//!   (rad/s), both in the base frame; `l̇_i = u_i · (v + ω × R a_i)`
//!   ([`Hexapod::length_rates`]).
//!
//! ## Jacobian
//!
//! [`Hexapod::jacobian`] is the 6×6 matrix of `∂l / ∂(t, δθ)`, where `δθ` is a small rotation
//! **in the base frame** (`R ← exp([δθ]×) R`): row `i` is `[u_iᵀ, ((R a_i) × u_i)ᵀ]`. Its
//! columns 0–2 are dimensionless, columns 3–5 in m/rad. The condition number
//! ([`condition_number`]) is the ratio of the largest to the smallest singular value
//! (nalgebra's SVD, which runs without std); a Jacobian is *singular* above
//! [`COND_LIMIT_F64`] (`1e10`, f64) or [`COND_LIMIT_F32`] (`1e5`, f32). Because the columns
//! carry different units the number depends on the unit of length; with metres and machines
//! of 0.1–10 m the limits are many decades away from a healthy pose (condition 5–100).
//!
//! ## Forward kinematics
//!
//! [`Hexapod::forward`]: six lengths and a guess → pose, by damped Newton iteration on the
//! residual `r = l − l(pose)`. Each iteration takes the Newton step `δ = J⁻¹ r` (LU); if that
//! does not reduce `|r|²` it falls back to Levenberg–Marquardt steps
//! `δ = (JᵀJ + λ I)⁻¹ Jᵀ r` with `λ` growing tenfold from `1e-6 · max diag(JᵀJ)`. The step
//! updates the position additively and the rotation on SO(3): the quaternion is
//! left-multiplied by the exact small-rotation quaternion `exp(δθ / 2)` and renormalised
//! (`R ← exp([δθ]×) R`), never by adding to roll/pitch/yaw. It stops when the residual
//! `max_i |l_i(pose) − l_i|` is at most the tolerance ([`FK_TOLERANCE_F64_M`] = 1e-12 m or
//! [`FK_TOLERANCE_F32_M`] = 2e-5 m by default), then refuses a pose whose Jacobian is
//! singular. From the previous pose of a 10 kHz trajectory it needs 1–2 iterations
//! (`tests/all/hexapod.rs`, `docs/hexapod.md`).
//!
//! ## Pose covariance
//!
//! [`Hexapod::pose_covariance`]: `Σ_pose = J⁻¹ Σ_L J⁻ᵀ` (first-order propagation of the legs'
//! covariance `Σ_L`, m²). `Σ_pose` is ordered `[x, y, z, θx, θy, θz]`: position in m, rotation
//! vector in rad, **both in the base frame** (the perturbation `R = exp([δθ]×) R_true`).
//!
//! ## Example
//!
//! ```
//! use strut_kf::hexapod::{FkOptions, Hexapod, Pose, preset};
//!
//! let p = preset("gough_stewart_6_6").unwrap();
//! let hex = Hexapod::<f64>::from_preset(p)?;
//! let home = p.home_pose::<f64>()?;
//! // 2 mm along x and a small yaw: the six lengths, then back to the pose.
//! let truth = home.retract(&[0.002, 0.0, 0.0, 0.0, 0.0, 0.01]);
//! let lengths = hex.leg_lengths(&truth)?;
//! let sol = hex.forward(&lengths, &home, &FkOptions::default())?;
//! assert!(sol.residual_m < 1e-12 && sol.iterations <= 4);
//! // 1 µm (σ) on every leg → pose covariance, [x, y, z, θx, θy, θz] in the base frame.
//! let cov = hex.pose_covariance_diagonal(&sol.pose, &[1e-12; 6])?;
//! assert!(cov[(0, 0)] > 0.0 && cov[(5, 5)] > 0.0);
//! # Ok::<(), strut_kf::Error>(())
//! ```
//!
//! ## Validation of a design
//!
//! [`Hexapod::new`] refuses non-finite joints, two joints of one side closer than `1e-6` of
//! the design's size, three collinear base joints, and an *architecturally singular* design:
//! one whose Jacobian is singular at every one of six probe poses (platform centroid
//! 0.5–1.5 base radii above the base centroid, shifted and rotated by up to 0.33 rad). A
//! design singular at all of them is singular everywhere in practice (similar base and
//! platform hexagons, legs joining corresponding corners, are the textbook case); a healthy
//! design is singular only on thin sets of poses, which six generic probes do not hit.
//! Coplanar joints (the usual design) are fine.

// `!(a <= b)` is written on purpose: it is true when `a` or `b` is NaN, so a NaN fails the check.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod fusion;
#[cfg(feature = "alloc")]
pub mod run;

use nalgebra::{Cholesky, Matrix3, Matrix6, Quaternion, RealField, SVD, UnitQuaternion, Vector3};

use crate::error::{Error, Result};
use crate::filter::kalman::to_f64;

/// Condition number above which an `f64` Jacobian counts as singular.
pub const COND_LIMIT_F64: f64 = 1e10;
/// Condition number above which an `f32` Jacobian counts as singular.
pub const COND_LIMIT_F32: f64 = 1e5;
/// Default forward-kinematics tolerance for `f64`: largest leg residual, m.
pub const FK_TOLERANCE_F64_M: f64 = 1e-12;
/// Default forward-kinematics tolerance for `f32`: largest leg residual, m (a leg of 1 m has
/// an ulp of 1.2e-7 m in `f32`; the residual stalls at a few of them times the condition).
pub const FK_TOLERANCE_F32_M: f64 = 2e-5;
/// Default iteration limit of forward kinematics.
pub const FK_MAX_ITERATIONS: usize = 50;
/// How far a quaternion's norm may be from one before it is refused (it is renormalised).
pub const QUAT_NORM_TOLERANCE: f64 = 1e-5;

/// Relative size below which two joints count as one, or three base joints as collinear
/// (relative to the largest distance between joints of the design).
const DEGENERATE_REL: f64 = 1e-6;
/// First Levenberg–Marquardt damping, relative to the largest diagonal entry of `JᵀJ`.
const LM_DAMPING0: f64 = 1e-6;
/// Damped retries within one iteration before forward kinematics gives up.
const LM_RETRIES: usize = 12;

/// Probe poses of the architectural-singularity test: platform-centroid offset from the base
/// centroid in base radii, and rotation vector in rad.
const PROBES: [([f64; 3], [f64; 3]); 6] = [
    ([0.0, 0.0, 0.8], [0.0, 0.0, 0.0]),
    ([0.05, 0.0, 0.8], [0.1, 0.0, 0.0]),
    ([0.0, 0.03, 1.2], [0.0, 0.1, 0.2]),
    ([0.0, 0.1, 0.5], [0.1, 0.1, 0.3]),
    ([-0.07, 0.02, 1.0], [0.0, 0.0, -0.3]),
    ([0.02, -0.05, 1.5], [-0.15, 0.05, 0.1]),
];

use crate::num::c;

/// Whether `T` has single precision (or less): picks the `f32` limits.
fn single<T: RealField + Copy>() -> bool {
    T::default_epsilon() > c(1e-10)
}

/// The singular-Jacobian limit for `T` ([`COND_LIMIT_F64`] or [`COND_LIMIT_F32`]).
pub fn cond_limit<T: RealField + Copy>() -> T {
    c(if single::<T>() {
        COND_LIMIT_F32
    } else {
        COND_LIMIT_F64
    })
}

fn vec3<T: RealField + Copy>(v: &[T; 3]) -> Vector3<T> {
    Vector3::new(v[0], v[1], v[2])
}

fn finite<T: RealField + Copy>(values: &[T]) -> bool {
    values.iter().all(|v| nalgebra::ComplexField::is_finite(v))
}

/// A pose of the platform frame in the base frame (see the module docs): position in m and
/// a unit quaternion. [`Pose::new`] and [`Pose::from_parts`] check their inputs, so a pose
/// built from data is finite with a unit quaternion; only [`Pose::retract`] by a non-finite
/// step can make a non-finite one, which every kinematic function then refuses
/// ([`Error::NonFinite`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose<T: RealField + Copy> {
    position_m: Vector3<T>,
    orientation: UnitQuaternion<T>,
}

impl<T: RealField + Copy> Pose<T> {
    /// The platform frame on the base frame (`t = 0`, `R = I`).
    pub fn identity() -> Self {
        Self {
            position_m: Vector3::zeros(),
            orientation: UnitQuaternion::identity(),
        }
    }

    /// A pose from position `t` (m, base frame) and quaternion `[x, y, z, w]`. The
    /// quaternion's norm must be within [`QUAT_NORM_TOLERANCE`] of one; it is renormalised.
    pub fn new(position_m: [T; 3], quat_xyzw: [T; 4]) -> Result<Self> {
        if !finite(&position_m) {
            return Err(Error::NonFinite { what: "position" });
        }
        if !finite(&quat_xyzw) {
            return Err(Error::NonFinite { what: "quaternion" });
        }
        let [x, y, z, w] = quat_xyzw;
        let q = Quaternion::new(w, x, y, z);
        let norm = q.norm();
        if !((norm - T::one()).abs() <= c(QUAT_NORM_TOLERANCE)) {
            return Err(Error::InvalidParameter {
                what: "quaternion must have unit norm (within 1e-5), order [x, y, z, w]",
            });
        }
        Ok(Self {
            position_m: vec3(&position_m),
            orientation: UnitQuaternion::new_normalize(q),
        })
    }

    /// A pose from nalgebra parts (position m; a finite unit quaternion).
    pub fn from_parts(position_m: Vector3<T>, orientation: UnitQuaternion<T>) -> Result<Self> {
        let q = orientation.quaternion();
        Self::new(
            [position_m.x, position_m.y, position_m.z],
            [q.i, q.j, q.k, q.w],
        )
    }

    /// Position of the platform origin in the base frame, m.
    pub fn position_m(&self) -> [T; 3] {
        [self.position_m.x, self.position_m.y, self.position_m.z]
    }

    /// Orientation as `[x, y, z, w]`.
    pub fn quat_xyzw(&self) -> [T; 4] {
        let q = self.orientation.quaternion();
        [q.i, q.j, q.k, q.w]
    }

    /// Orientation (platform → base rotation).
    pub fn orientation(&self) -> UnitQuaternion<T> {
        self.orientation
    }

    /// The pose moved by `delta = [δt (m), δθ (rad)]`, both in the base frame:
    /// `t ← t + δt`, `R ← exp([δθ]×) R` (quaternion product, renormalised).
    #[must_use]
    pub fn retract(&self, delta: &[T; 6]) -> Self {
        let dtheta = Vector3::new(delta[3], delta[4], delta[5]);
        let dq = UnitQuaternion::from_scaled_axis(dtheta);
        Self {
            position_m: self.position_m + Vector3::new(delta[0], delta[1], delta[2]),
            orientation: UnitQuaternion::new_normalize((dq * self.orientation).into_inner()),
        }
    }

    /// The error of this pose against `reference`: `[t − t_ref, log(R R_refᵀ)]`, position in
    /// m and rotation vector in rad, both in the base frame (inverse of [`Pose::retract`]).
    pub fn error_from(&self, reference: &Self) -> [T; 6] {
        let dt = self.position_m - reference.position_m;
        let dth = (self.orientation * reference.orientation.inverse()).scaled_axis();
        [dt.x, dt.y, dt.z, dth.x, dth.y, dth.z]
    }
}

/// Inverse kinematics of one pose: lengths (m) and unit vectors (base frame) of the legs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Legs<T: RealField + Copy> {
    /// `l_i = |t + R a_i − b_i|`, m.
    pub lengths_m: [T; 6],
    /// `u_i`, from base joint to platform joint, base frame.
    pub directions: [[T; 3]; 6],
}

/// Forward-kinematics settings; [`FkOptions::default`] picks the tolerance of `T`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FkOptions<T: RealField + Copy> {
    /// Iteration limit (≥ 1).
    pub max_iterations: usize,
    /// Largest leg residual `max |l_i(pose) − l_i|` accepted, m (> 0).
    pub tolerance_m: T,
    /// Condition number above which the solution's Jacobian counts as singular (> 1).
    pub condition_limit: T,
}

impl<T: RealField + Copy> FkOptions<T> {
    /// Checks the settings: `max_iterations ≥ 1`, `tolerance_m` finite and > 0,
    /// `condition_limit > 1` ([`Error::InvalidParameter`] otherwise).
    pub fn validate(&self) -> Result<()> {
        if self.max_iterations == 0
            || !(self.tolerance_m > T::zero())
            || !self.tolerance_m.is_finite()
            || !(self.condition_limit > T::one())
        {
            return Err(Error::InvalidParameter {
                what: "FK options: max_iterations >= 1, tolerance_m > 0 finite, condition_limit > 1",
            });
        }
        Ok(())
    }
}

impl<T: RealField + Copy> Default for FkOptions<T> {
    fn default() -> Self {
        Self {
            max_iterations: FK_MAX_ITERATIONS,
            tolerance_m: c(if single::<T>() {
                FK_TOLERANCE_F32_M
            } else {
                FK_TOLERANCE_F64_M
            }),
            condition_limit: cond_limit::<T>(),
        }
    }
}

/// What forward kinematics found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FkSolution<T: RealField + Copy> {
    /// The pose.
    pub pose: Pose<T>,
    /// Iterations spent (0 when the guess already met the tolerance).
    pub iterations: usize,
    /// `max |l_i(pose) − l_i|` at the pose, m.
    pub residual_m: T,
    /// Condition number of the Jacobian at the pose.
    pub condition: T,
}

/// Condition number of a 6×6 matrix: largest over smallest singular value (nalgebra SVD);
/// `inf` for a singular or non-finite matrix or when the SVD does not converge.
pub fn condition_number<T: RealField + Copy>(m: &Matrix6<T>) -> T {
    let inf = c::<T>(f64::INFINITY);
    if !finite(m.as_slice()) {
        return inf;
    }
    let Some(svd) = SVD::try_new_unordered(*m, false, false, T::default_epsilon(), 200) else {
        return inf;
    };
    let s = svd.singular_values;
    let (mut lo, mut hi) = (s[0], s[0]);
    for &v in s.iter() {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if lo > T::zero() { hi / lo } else { inf }
}

/// The singularity test `cond₂(J) ≤ limit` ([`condition_number`], the SVD) with `J⁻¹` at
/// hand (`None`: `J` could not be inverted): `‖J‖_F ‖J⁻¹‖_F ≥ cond₂(J)` (strictly, for a 6 × 6
/// matrix of rank > 1), so when that product is within the limit the test passes without the
/// SVD (≈ 3 µs, most of a forward solve at 10 kHz); otherwise the SVD decides, so the outcome
/// is the SVD's. [`Error::SingularJacobian`] with the SVD's condition number when it fails.
fn condition_within<T: RealField + Copy>(
    j: &Matrix6<T>,
    inv: Option<&Matrix6<T>>,
    limit: T,
) -> Result<()> {
    if let Some(inv) = inv
        && j.norm() * inv.norm() <= limit
    {
        return Ok(());
    }
    let condition = condition_number(j);
    if condition <= limit {
        Ok(())
    } else {
        Err(Error::SingularJacobian {
            condition: to_f64(condition),
        })
    }
}

/// A six-strut hexapod: six base joints and six platform joints (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hexapod<T: RealField + Copy> {
    base_m: [Vector3<T>; 6],
    platform_m: [Vector3<T>; 6],
}

/// The legs of one pose, with the platform joints in the base frame (`R a_i`, m).
struct LegGeometry<T: RealField + Copy> {
    lengths_m: [T; 6],
    directions: [Vector3<T>; 6],
    rotated_m: [Vector3<T>; 6],
}

impl<T: RealField + Copy> LegGeometry<T> {
    /// Row `i` of the Jacobian: `[u_iᵀ, ((R a_i) × u_i)ᵀ]`.
    fn jacobian(&self) -> Matrix6<T> {
        let mut j = Matrix6::zeros();
        for (i, (u, ra)) in self.directions.iter().zip(&self.rotated_m).enumerate() {
            let m = ra.cross(u);
            for k in 0..3 {
                j[(i, k)] = u[k];
                j[(i, k + 3)] = m[k];
            }
        }
        j
    }

    /// `target − l` and `max |target − l|`.
    fn residual(&self, target: &[T; 6]) -> ([T; 6], T) {
        let mut r = [T::zero(); 6];
        let mut worst = T::zero();
        for i in 0..6 {
            r[i] = target[i] - self.lengths_m[i];
            worst = worst.max(r[i].abs());
        }
        (r, worst)
    }
}

fn sum_sq<T: RealField + Copy>(r: &[T; 6]) -> T {
    r.iter().fold(T::zero(), |acc, v| acc + *v * *v)
}

/// Smallest distance between two of the points, and largest.
fn spread<T: RealField + Copy>(p: &[Vector3<T>; 6]) -> (T, T) {
    let (mut lo, mut hi) = (c::<T>(f64::INFINITY), T::zero());
    for i in 0..6 {
        for j in i + 1..6 {
            let d = (p[i] - p[j]).norm();
            lo = lo.min(d);
            hi = hi.max(d);
        }
    }
    (lo, hi)
}

fn centroid<T: RealField + Copy>(p: &[Vector3<T>; 6]) -> Vector3<T> {
    p.iter().fold(Vector3::zeros(), |acc, v| acc + v) / c::<T>(6.0)
}

impl<T: RealField + Copy> Hexapod<T> {
    /// A hexapod from base joints `b_i` (m, base frame) and platform joints `a_i` (m,
    /// platform frame); leg `i` joins `b_i` to `a_i`. Refuses the designs listed in the
    /// module docs ([`Error::NonFinite`], [`Error::InvalidParameter`],
    /// [`Error::ArchitecturallySingular`]).
    pub fn new(base_m: &[[T; 3]; 6], platform_m: &[[T; 3]; 6]) -> Result<Self> {
        if !base_m.iter().all(|p| finite(p)) {
            return Err(Error::NonFinite {
                what: "base joints",
            });
        }
        if !platform_m.iter().all(|p| finite(p)) {
            return Err(Error::NonFinite {
                what: "platform joints",
            });
        }
        let hex = Self {
            base_m: base_m.map(|p| vec3(&p)),
            platform_m: platform_m.map(|p| vec3(&p)),
        };
        let rel = c::<T>(DEGENERATE_REL);
        let (b_lo, b_hi) = spread(&hex.base_m);
        let (p_lo, p_hi) = spread(&hex.platform_m);
        if !(b_lo > rel * b_hi) || !b_hi.is_finite() {
            return Err(Error::InvalidParameter {
                what: "base joints must be six distinct points",
            });
        }
        if !(p_lo > rel * p_hi) || !p_hi.is_finite() {
            return Err(Error::InvalidParameter {
                what: "platform joints must be six distinct points",
            });
        }
        let b = &hex.base_m;
        for i in 0..6 {
            for j in i + 1..6 {
                for k in j + 1..6 {
                    let area2 = (b[j] - b[i]).cross(&(b[k] - b[i])).norm();
                    if !(area2 > rel * b_hi * b_hi) {
                        return Err(Error::InvalidParameter {
                            what: "no three base joints may be collinear",
                        });
                    }
                }
            }
        }
        let best = hex.probe_condition();
        if !(best <= cond_limit::<T>()) {
            return Err(Error::ArchitecturallySingular {
                condition: to_f64(best),
            });
        }
        Ok(hex)
    }

    /// A hexapod from a published design ([`PRESETS`]).
    pub fn from_preset(preset: &Preset) -> Result<Self> {
        let conv = |p: &[[f64; 3]; 6]| p.map(|v| v.map(c::<T>));
        Self::new(&conv(&preset.base_m), &conv(&preset.platform_m))
    }

    /// Smallest Jacobian condition number over the probe poses (module docs).
    fn probe_condition(&self) -> T {
        let cb = centroid(&self.base_m);
        let ca = centroid(&self.platform_m);
        let radius = self
            .base_m
            .iter()
            .fold(T::zero(), |acc, b| acc + (b - cb).norm())
            / c::<T>(6.0);
        let mut best = c::<T>(f64::INFINITY);
        for (offset, rotvec) in &PROBES {
            let rot = UnitQuaternion::from_scaled_axis(vec3(&rotvec.map(c::<T>)));
            let t = cb + vec3(&offset.map(c::<T>)) * radius - rot * ca;
            let pose = Pose {
                position_m: t,
                orientation: rot,
            };
            if let Ok(g) = self.geometry(&pose) {
                best = best.min(condition_number(&g.jacobian()));
            }
        }
        best
    }

    /// Base joints `b_i`, m, base frame.
    pub fn base_joints_m(&self) -> [[T; 3]; 6] {
        self.base_m.map(|v| [v.x, v.y, v.z])
    }

    /// Platform joints `a_i`, m, platform frame.
    pub fn platform_joints_m(&self) -> [[T; 3]; 6] {
        self.platform_m.map(|v| [v.x, v.y, v.z])
    }

    /// Legs of `pose`; refuses a zero-length leg and lengths that overflow.
    fn geometry(&self, pose: &Pose<T>) -> Result<LegGeometry<T>> {
        let rot: Matrix3<T> = pose.orientation.to_rotation_matrix().into_inner();
        let mut g = LegGeometry {
            lengths_m: [T::zero(); 6],
            directions: [Vector3::zeros(); 6],
            rotated_m: [Vector3::zeros(); 6],
        };
        for i in 0..6 {
            let ra = rot * self.platform_m[i];
            let leg = pose.position_m + ra - self.base_m[i];
            let l = leg.norm();
            if !l.is_finite() {
                return Err(Error::NonFinite {
                    what: "leg lengths (the pose is too far from the base)",
                });
            }
            if !(l > T::zero()) {
                return Err(Error::InvalidParameter {
                    what: "pose puts a platform joint on its base joint (zero leg length)",
                });
            }
            g.lengths_m[i] = l;
            g.directions[i] = leg / l;
            g.rotated_m[i] = ra;
        }
        Ok(g)
    }

    /// Inverse kinematics: leg lengths (m) and unit vectors (base frame) of `pose`.
    pub fn inverse(&self, pose: &Pose<T>) -> Result<Legs<T>> {
        let g = self.geometry(pose)?;
        Ok(Legs {
            lengths_m: g.lengths_m,
            directions: g.directions.map(|u| [u.x, u.y, u.z]),
        })
    }

    /// Leg lengths of `pose`, m.
    pub fn leg_lengths(&self, pose: &Pose<T>) -> Result<[T; 6]> {
        Ok(self.geometry(pose)?.lengths_m)
    }

    /// Length rates (m/s) at `pose` under the twist `velocity_mps` (platform origin) and
    /// `angular_velocity_radps`, both in the base frame: `l̇_i = u_i · (v + ω × R a_i)`.
    pub fn length_rates(
        &self,
        pose: &Pose<T>,
        velocity_mps: &[T; 3],
        angular_velocity_radps: &[T; 3],
    ) -> Result<[T; 6]> {
        if !finite(velocity_mps) || !finite(angular_velocity_radps) {
            return Err(Error::NonFinite { what: "twist" });
        }
        let g = self.geometry(pose)?;
        let v = vec3(velocity_mps);
        let w = vec3(angular_velocity_radps);
        let mut rates = [T::zero(); 6];
        for (rate, (u, ra)) in rates.iter_mut().zip(g.directions.iter().zip(&g.rotated_m)) {
            *rate = u.dot(&(v + w.cross(ra)));
        }
        Ok(rates)
    }

    /// The Jacobian `∂l / ∂(t, δθ)` at `pose` (module docs; `δθ` in the base frame).
    pub fn jacobian(&self, pose: &Pose<T>) -> Result<Matrix6<T>> {
        Ok(self.geometry(pose)?.jacobian())
    }

    /// Condition number of the Jacobian at `pose`.
    pub fn condition_number(&self, pose: &Pose<T>) -> Result<T> {
        Ok(condition_number(&self.jacobian(pose)?))
    }

    /// Forward kinematics: the pose whose legs have `lengths_m`, found from `guess` by damped
    /// Newton iteration on SO(3) (module docs). Errors: [`Error::NonFinite`] /
    /// [`Error::InvalidParameter`] for the inputs, [`Error::KinematicsNotConverged`] (with
    /// iterations and residual), [`Error::SingularJacobian`] (with the condition number).
    pub fn forward(
        &self,
        lengths_m: &[T; 6],
        guess: &Pose<T>,
        options: &FkOptions<T>,
    ) -> Result<FkSolution<T>> {
        let (pose, g, iterations, worst) = self.newton(lengths_m, guess, options)?;
        let condition = condition_number(&g.jacobian());
        if !(condition <= options.condition_limit) {
            return Err(Error::SingularJacobian {
                condition: to_f64(condition),
            });
        }
        Ok(FkSolution {
            pose,
            iterations,
            residual_m: worst,
            condition,
        })
    }

    /// [`Hexapod::forward`] for a caller that needs the Jacobian at the solution and its
    /// inverse (the lockstep fusion's twist and pose covariance) but not the condition number
    /// itself: the same pose and the same errors, with `(pose, J, J⁻¹)` (`J⁻¹` from
    /// `try_inverse`, `None` when it fails). The singularity test is
    /// [`condition_within`]: no SVD while `J` is well away from the limit.
    #[allow(clippy::type_complexity)]
    pub(crate) fn forward_with_jacobian(
        &self,
        lengths_m: &[T; 6],
        guess: &Pose<T>,
        options: &FkOptions<T>,
    ) -> Result<(Pose<T>, Matrix6<T>, Option<Matrix6<T>>)> {
        let (pose, g, _, _) = self.newton(lengths_m, guess, options)?;
        let j = g.jacobian();
        let inv = j.try_inverse();
        condition_within(&j, inv.as_ref(), options.condition_limit)?;
        Ok((pose, j, inv))
    }

    /// The Newton iteration of [`Hexapod::forward`]: the pose, its geometry, the iterations and
    /// the residual, before the singularity test.
    fn newton(
        &self,
        lengths_m: &[T; 6],
        guess: &Pose<T>,
        options: &FkOptions<T>,
    ) -> Result<(Pose<T>, LegGeometry<T>, usize, T)> {
        if !finite(lengths_m) {
            return Err(Error::NonFinite {
                what: "leg lengths",
            });
        }
        if !lengths_m.iter().all(|l| *l > T::zero()) {
            return Err(Error::InvalidParameter {
                what: "leg lengths must be > 0 m",
            });
        }
        options.validate()?;
        let mut pose = *guess;
        let mut g = self.geometry(&pose)?;
        let (mut r, mut worst) = g.residual(lengths_m);
        let mut iterations = 0;
        while worst > options.tolerance_m {
            if iterations == options.max_iterations {
                return Err(Error::KinematicsNotConverged {
                    iterations,
                    residual_m: to_f64(worst),
                });
            }
            iterations += 1;
            let Some(next) = self.step(&pose, &g, &r, lengths_m) else {
                return Err(Error::KinematicsNotConverged {
                    iterations,
                    residual_m: to_f64(worst),
                });
            };
            (pose, g) = next;
            (r, worst) = g.residual(lengths_m);
        }
        Ok((pose, g, iterations, worst))
    }

    /// Forward kinematics along a track of samples (a recorded trajectory): row `k` starts
    /// from the solution of the last row that succeeded (row 0 from `guess`), so one failed
    /// row does not derail the rows after it. `out[k]` receives row `k`'s result; the call
    /// itself fails, before any row, when `out` is shorter than `lengths_m`
    /// ([`Error::LengthMismatch`]) or the options are invalid ([`FkOptions::validate`]).
    pub fn forward_track(
        &self,
        lengths_m: &[[T; 6]],
        guess: &Pose<T>,
        options: &FkOptions<T>,
        out: &mut [Result<FkSolution<T>>],
    ) -> Result<()> {
        if out.len() < lengths_m.len() {
            return Err(Error::LengthMismatch {
                expected: lengths_m.len(),
                got: out.len(),
            });
        }
        options.validate()?;
        let mut last_good = *guess;
        for (row, slot) in lengths_m.iter().zip(out.iter_mut()) {
            *slot = self.forward(row, &last_good, options);
            if let Ok(sol) = slot {
                last_good = sol.pose;
            }
        }
        Ok(())
    }

    /// One iteration: the Newton step if it lowers `|r|²`, else damped steps with growing
    /// `λ`; `None` when no step lowers it.
    fn step(
        &self,
        pose: &Pose<T>,
        g: &LegGeometry<T>,
        r: &[T; 6],
        target: &[T; 6],
    ) -> Option<(Pose<T>, LegGeometry<T>)> {
        let now = sum_sq(r);
        let rv = nalgebra::Vector6::from_column_slice(r);
        let j = g.jacobian();
        let try_delta = |d: &nalgebra::Vector6<T>| {
            let delta = [d[0], d[1], d[2], d[3], d[4], d[5]];
            if !finite(&delta) {
                return None;
            }
            let cand = pose.retract(&delta);
            let cg = self.geometry(&cand).ok()?;
            (sum_sq(&cg.residual(target).0) < now).then_some((cand, cg))
        };
        if let Some(d) = j.lu().solve(&rv)
            && let Some(found) = try_delta(&d)
        {
            return Some(found);
        }
        let jtj = j.transpose() * j;
        let jtr = j.transpose() * rv;
        let scale = (0..6).fold(T::zero(), |acc, i| acc.max(jtj[(i, i)]));
        let mut lambda = scale * c::<T>(LM_DAMPING0);
        for _ in 0..LM_RETRIES {
            let mut damped = jtj;
            for i in 0..6 {
                damped[(i, i)] += lambda;
            }
            if let Some(ch) = Cholesky::new(damped)
                && let Some(found) = try_delta(&ch.solve(&jtr))
            {
                return Some(found);
            }
            lambda *= c::<T>(10.0);
        }
        None
    }

    /// Pose covariance `Σ_pose = J⁻¹ Σ_L J⁻ᵀ` at `pose` from the legs' covariance
    /// `leg_cov_m2` (m², symmetric, non-negative variances). Ordered `[x, y, z, θx, θy, θz]`:
    /// m² for position, rad² for the rotation vector, m·rad across; rotation in the base frame.
    pub fn pose_covariance(&self, pose: &Pose<T>, leg_cov_m2: &Matrix6<T>) -> Result<Matrix6<T>> {
        Self::check_leg_covariance(leg_cov_m2)?;
        let j = self.jacobian(pose)?;
        let inv = j.try_inverse();
        Self::pose_covariance_with(&j, inv.as_ref(), leg_cov_m2)
    }

    /// [`Hexapod::pose_covariance`] from the Jacobian at the pose and its inverse
    /// (`try_inverse`), the leg covariance checked: the singularity test
    /// ([`condition_within`], the default limit), then `J⁻¹ Σ_L J⁻ᵀ`, symmetrised.
    pub(crate) fn pose_covariance_with(
        j: &Matrix6<T>,
        inv: Option<&Matrix6<T>>,
        leg_cov_m2: &Matrix6<T>,
    ) -> Result<Matrix6<T>> {
        condition_within(j, inv, cond_limit::<T>())?;
        let Some(inv) = inv else {
            return Err(Error::SingularJacobian {
                condition: to_f64(condition_number(j)),
            });
        };
        let s = inv * leg_cov_m2 * inv.transpose();
        Ok((s + s.transpose()) * c::<T>(0.5))
    }

    /// The checks of [`Hexapod::pose_covariance`]'s leg covariance.
    pub(crate) fn check_leg_covariance(leg_cov_m2: &Matrix6<T>) -> Result<()> {
        if !finite(leg_cov_m2.as_slice()) {
            return Err(Error::NonFinite {
                what: "leg covariance",
            });
        }
        let scale = leg_cov_m2.amax();
        let tol = scale * T::default_epsilon().sqrt();
        for i in 0..6 {
            if leg_cov_m2[(i, i)] < T::zero() {
                return Err(Error::NotPositiveDefinite {
                    what: "leg covariance (a variance is negative)",
                });
            }
            for k in 0..i {
                if (leg_cov_m2[(i, k)] - leg_cov_m2[(k, i)]).abs() > tol {
                    return Err(Error::NotSymmetric {
                        what: "leg covariance",
                    });
                }
            }
        }
        Ok(())
    }

    /// [`Hexapod::pose_covariance`] for independent legs with variances `leg_var_m2` (m²).
    pub fn pose_covariance_diagonal(
        &self,
        pose: &Pose<T>,
        leg_var_m2: &[T; 6],
    ) -> Result<Matrix6<T>> {
        let d = Matrix6::from_diagonal(&nalgebra::Vector6::from_column_slice(leg_var_m2));
        self.pose_covariance(pose, &d)
    }
}

/// A published or reference hexapod design, in `f64` (convert with
/// [`Hexapod::from_preset`]). Every number's source is in [`Preset::source`] and beside the
/// numbers in [`PRESETS`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Preset {
    /// Name for [`preset`] (and `strut_kf.Hexapod.preset`).
    pub name: &'static str,
    /// Base joints `b_i`, m, base frame.
    pub base_m: [[f64; 3]; 6],
    /// Platform joints `a_i`, m, platform frame.
    pub platform_m: [[f64; 3]; 6],
    /// Home (neutral) pose: position, m.
    pub home_position_m: [f64; 3],
    /// Home (neutral) pose: quaternion `[x, y, z, w]`.
    pub home_quat_xyzw: [f64; 4],
    /// Strut stroke relative to each leg's length at home: `[min, max]`, m.
    pub stroke_m: [f64; 2],
    /// Where the numbers come from.
    pub source: &'static str,
}

impl Preset {
    /// The home pose.
    pub fn home_pose<T: RealField + Copy>(&self) -> Result<Pose<T>> {
        Pose::new(
            self.home_position_m.map(c::<T>),
            self.home_quat_xyzw.map(c::<T>),
        )
    }

    /// Allowed length of every leg, `[min, max]` in m: its home length plus [`Preset::stroke_m`].
    pub fn leg_range_m<T: RealField + Copy>(&self) -> Result<[[T; 2]; 6]> {
        let hex = Hexapod::<T>::from_preset(self)?;
        let home = hex.leg_lengths(&self.home_pose()?)?;
        Ok(home.map(|l| [l + c(self.stroke_m[0]), l + c(self.stroke_m[1])]))
    }
}

/// Stroke of both Rubin hexapods about their home lengths, m: `ACTUATOR_MIN_LENGTH` and
/// `ACTUATOR_MAX_LENGTH` (∓14100 µm) of lsst-ts/ts_mthexapod
/// @6dd773414a5e166ebb97b88d62736f6dd4e47bd4, python/lsst/ts/mthexapod/constants.py.
const RUBIN_STROKE_M: [f64; 2] = [-0.0141, 0.0141];
/// Home of the Rubin hexapods: the platform frame on the base frame (their mirror-end
/// positions are given at zero orientation in the base frame).
const RUBIN_HOME: ([f64; 3], [f64; 4]) = ([0.0; 3], [0.0, 0.0, 0.0, 1.0]);

/// The presets: a generic 6-6 machine-tool hexapod and the two hexapods of the Rubin
/// Observatory (camera, M2).
pub const PRESETS: [Preset; 3] = [
    // Project-defined reference design, not taken from a drawing: the semi-regular-hexagon
    // 6-6 Gough–Stewart layout. Base joints on a circle of r_B = 0.6 m at 0° / 120° / 240°
    // ± 10°; platform joints on r_P = 0.3 m at 60° / 180° / 300° ± 15°; leg i joins base
    // joint i to the platform joint across (angles in the order of the rows below). Home:
    // platform 0.7 m above the base (legs 0.8032 m); stroke ±0.15 m. Coordinates rounded
    // to 0.1 mm.
    Preset {
        name: "gough_stewart_6_6",
        base_m: [
            [0.5909, -0.1042, 0.0],  // −10°
            [0.5909, 0.1042, 0.0],   // +10°
            [-0.2052, 0.5638, 0.0],  // 110°
            [-0.3857, 0.4596, 0.0],  // 130°
            [-0.3857, -0.4596, 0.0], // 230°
            [-0.2052, -0.5638, 0.0], // 250°
        ],
        platform_m: [
            [0.2121, -0.2121, 0.0],  // −45°
            [0.2121, 0.2121, 0.0],   // 45°
            [0.0776, 0.2898, 0.0],   // 75°
            [-0.2898, 0.0776, 0.0],  // 165°
            [-0.2898, -0.0776, 0.0], // 195°
            [0.0776, -0.2898, 0.0],  // 285°
        ],
        home_position_m: [0.0, 0.0, 0.7],
        home_quat_xyzw: [0.0, 0.0, 0.0, 1.0],
        stroke_m: [-0.15, 0.15],
        source: "project-defined reference design (semi-regular hexagons, r_B = 0.6 m, \
                 r_P = 0.3 m, ±10° / ±15°, home height 0.7 m, stroke ±0.15 m); \
                 see docs/hexapod.md",
    },
    // Rubin Observatory camera hexapod. lsst-ts/ts_mthexapod at commit
    // 6dd773414a5e166ebb97b88d62736f6dd4e47bd4, python/lsst/ts/mthexapod/constants.py:
    // ACTUATOR_BASE_POSITIONS_CAMERA and ACTUATOR_MIRROR_POSITIONS_CAMERA (µm, "CAMERA
    // HEXAPOD STRUT FLEXURE COORDINATES.xlsx"), here in m. The mirror-end positions are
    // given at zero orientation in the base frame, so the platform frame coincides with
    // the base frame at home. Stroke: RUBIN_STROKE_M.
    Preset {
        name: "rubin_camera",
        base_m: [
            [0.2276, 0.6538, -0.525],
            [-0.2276, 0.6538, -0.525],
            [-0.68, -0.1297, -0.525],
            [-0.4523, -0.524, -0.525],
            [0.4523, -0.524, -0.525],
            [0.68, -0.1297, -0.525],
        ],
        platform_m: [
            [0.4728, 0.5122, -0.1214],
            [-0.4728, 0.5122, -0.1214],
            [-0.68, 0.1533, -0.1214],
            [-0.2072, -0.6655, -0.1214],
            [0.2072, -0.6655, -0.1214],
            [0.68, 0.1533, -0.1214],
        ],
        home_position_m: RUBIN_HOME.0,
        home_quat_xyzw: RUBIN_HOME.1,
        stroke_m: RUBIN_STROKE_M,
        source: "lsst-ts/ts_mthexapod@6dd773414a5e166ebb97b88d62736f6dd4e47bd4 \
                 python/lsst/ts/mthexapod/constants.py (ACTUATOR_BASE_POSITIONS_CAMERA, \
                 ACTUATOR_MIRROR_POSITIONS_CAMERA, ACTUATOR_MIN/MAX_LENGTH; µm → m)",
    },
    // Rubin Observatory M2 hexapod, same file and commit: ACTUATOR_BASE_POSITIONS_M2 and
    // ACTUATOR_MIRROR_POSITIONS_M2 (µm), here in m; three vertical and three horizontal
    // struts. Stroke as for the camera hexapod (the file gives one pair of limits).
    Preset {
        name: "rubin_m2",
        base_m: [
            [0.0, 1.7018, 0.1143],
            [-1.54235, -0.71921, 0.1143],
            [1.54235, -0.71921, 0.1143],
            [0.00079, 1.46049, 0.2286],
            [-1.50337, 0.00766, 0.2286],
            [1.50337, 0.00766, 0.2286],
        ],
        platform_m: [
            [0.0, 1.7018, 0.6073],
            [-1.54235, -0.71921, 0.6073],
            [1.54235, -0.71921, 0.6073],
            [0.49379, 1.46049, 0.2286],
            [-1.25687, -0.41929, 0.2286],
            [1.25687, -0.41929, 0.2286],
        ],
        home_position_m: RUBIN_HOME.0,
        home_quat_xyzw: RUBIN_HOME.1,
        stroke_m: RUBIN_STROKE_M,
        source: "lsst-ts/ts_mthexapod@6dd773414a5e166ebb97b88d62736f6dd4e47bd4 constants.py \
                 (ACTUATOR_*_POSITIONS_M2, ACTUATOR_MIN/MAX_LENGTH; µm → m)",
    },
];

/// The preset called `name`, if any.
pub fn preset(name: &str) -> Option<&'static Preset> {
    PRESETS.iter().find(|p| p.name == name)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Agreement of two evaluations of the same leg lengths, m.
    const SAME_M: f64 = 1e-12;

    #[test]
    fn every_preset_validates_and_sits_at_its_home() {
        for p in &PRESETS {
            let hex = Hexapod::<f64>::from_preset(p).expect(p.name);
            let home = p.home_pose::<f64>().unwrap();
            let cond = hex.condition_number(&home).unwrap();
            assert!(cond < 1e3, "{}: condition {cond} at home", p.name);
            let range = p.leg_range_m::<f64>().unwrap();
            for r in range {
                assert!(r[0] > 0.0 && r[1] > r[0], "{}: {r:?}", p.name);
            }
        }
    }

    #[test]
    fn generic_preset_home_legs_are_equal() {
        let p = preset("gough_stewart_6_6").unwrap();
        let hex = Hexapod::<f64>::from_preset(p).unwrap();
        let l = hex.leg_lengths(&p.home_pose().unwrap()).unwrap();
        for v in l {
            // Rounding the coordinates to 0.1 mm leaves the legs equal to about 0.1 mm.
            assert!((v - l[0]).abs() < 2e-4, "{l:?}");
            assert!((v - 0.8032).abs() < 1e-3, "{l:?}");
        }
    }

    /// The lockstep fusion's forward solve and covariance (Jacobian computed once, the SVD only
    /// near the limit) give `forward`'s and `pose_covariance_diagonal`'s numbers and errors,
    /// bit for bit: along a path, with limits on either side of the true condition number
    /// (the SVD fallback decides there) and on a pose that is too far to reach.
    #[test]
    fn forward_with_jacobian_equals_forward_and_covariance() {
        let p = preset("gough_stewart_6_6").unwrap();
        let hex = Hexapod::<f64>::from_preset(p).unwrap();
        let home = p.home_pose::<f64>().unwrap();
        let var = [4e-12, 9e-12, 1e-12, 2.5e-11, 4e-12, 1.6e-11];
        let d = Matrix6::from_diagonal(&nalgebra::Vector6::from_column_slice(&var));
        let mut guess = home;
        let (mut fallback, mut refused) = (0, 0);
        for k in 0..400 {
            let t = f64::from(k) * 0.02;
            let target = home.retract(&[
                0.05 * t.sin(),
                0.04 * t.cos() - 0.04,
                0.01 * t,
                0.3 * t.sin(),
                -0.2 * t,
                0.4 * t.cos(),
            ]);
            let lengths = hex.leg_lengths(&target).unwrap();
            let cond = hex.condition_number(&target).unwrap();
            for limit in [
                cond_limit::<f64>(),
                cond * (1.0 + 1e-9),
                cond * (1.0 - 1e-9),
            ] {
                let opts = FkOptions {
                    condition_limit: limit,
                    ..FkOptions::default()
                };
                let a = hex.forward(&lengths, &guess, &opts);
                let b = hex.forward_with_jacobian(&lengths, &guess, &opts);
                match (&a, &b) {
                    (Ok(sa), Ok((pose, j, inv))) => {
                        assert_eq!(sa.pose, *pose, "pose at {k}");
                        assert_eq!(*j, hex.jacobian(pose).unwrap());
                        let ca = hex.pose_covariance_diagonal(pose, &var);
                        let cb = Hexapod::pose_covariance_with(j, inv.as_ref(), &d);
                        assert_eq!(ca, cb, "covariance at {k}");
                        fallback += usize::from(j.norm() * inv.unwrap().norm() > limit);
                    }
                    (Err(ea), Err(eb)) => {
                        assert_eq!(ea, eb, "error at {k}");
                        refused += 1;
                    }
                    _ => panic!("at {k}, limit {limit}: {a:?} vs {b:?}"),
                }
            }
            guess = hex
                .forward(&lengths, &guess, &FkOptions::default())
                .unwrap()
                .pose;
        }
        // Both sides of the limit were exercised (the solution's condition is the target's to
        // about the tolerance, so a margin of 1e-9 does not always fall on the same side).
        assert!(fallback > 100 && refused > 100, "{fallback} {refused}");
        let far = [10.0; 6];
        let opts = FkOptions::default();
        assert_eq!(
            hex.forward(&far, &home, &opts).map(|_| ()),
            hex.forward_with_jacobian(&far, &home, &opts).map(|_| ())
        );
    }

    #[test]
    fn retract_then_error_is_identity() {
        let p = Pose::new([0.1, -0.2, 0.7], [0.1, 0.0, 0.05, 1.0f64]);
        assert!(p.is_err(), "a non-unit quaternion is refused");
        let n = (0.1f64 * 0.1 + 0.05 * 0.05 + 1.0).sqrt();
        let p = Pose::new([0.1, -0.2, 0.7], [0.1 / n, 0.0, 0.05 / n, 1.0 / n]).unwrap();
        let d = [1e-3, -2e-3, 3e-4, 0.02, -0.01, 0.03];
        let e = p.retract(&d).error_from(&p);
        for (a, b) in d.iter().zip(&e) {
            assert!((a - b).abs() < SAME_M, "{d:?} vs {e:?}");
        }
    }
}
