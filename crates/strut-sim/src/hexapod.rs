//! The hexapod twin: six strut rigs on one Gough–Stewart machine (`docs/hexapod.md`).
//!
//! A tool-point path (circles and figure-eights in the base's XY plane with a ±tilt, and
//! dwells) is turned by inverse kinematics into six commanded leg lengths. Each leg is a strut
//! rig of its own, with the single-strut twin's models: drive mode, backlash, pitch error and
//! thermal growth ([`crate::structure`], through the same plant), the motor-side encoder and the
//! accelerometer's error model, anti-alias filter and DAQ ([`crate::sensors`]). The legs'
//! modes are independent one-dimensional modes: the platform's inertia, which couples them, is
//! left out.
//!
//! **True pose** = forward kinematics of the six true (deflected) leg lengths; the true twist
//! is `J⁻¹ l̇`. **Each accelerometer** sits on its leg's moving tube a distance `d` from the
//! platform joint and reads the specific force along its sensing axis `s`,
//! `f = s·(a_s − g)` with `g = (0, 0, −9.80665) m/s²`. Along the leg (`s = u`),
//! `u·a_s = l̈ − (l − d)|u̇|²`, so `f = l̈ − (l − d)|u̇|² − u·g`: `l̈` is the plant's (filtered)
//! axial acceleration; the gravity and centripetal terms, which vary at the path's
//! frequencies, pass the anti-alias filter as its low-frequency group delay `√2/ω_c`. A
//! misalignment `δ` tilts `s` towards `w`, the unit vector normal to `u` in the leg's vertical
//! plane: `f = cos δ·f_u + sin δ·w·(a_s − g)`. The error model's cross-axis terms see the two
//! specific forces normal to `u`.
//!
//! **Tracker**: a 6-DoF laser tracker at its own rate measures the true pose with white noise
//! (position σ per axis, rotation σ per axis of the rotation vector). Its inverse kinematics is
//! each leg's reference length, so a calibration run calibrates every leg.
//!
//! The six accelerometers share one DAQ clock and the six encoders one controller clock (one
//! set of stamps each); noise, drift and dropouts are drawn per leg.

use core::f64::consts::{PI, SQRT_2};

use nalgebra::{Matrix3, Rotation3, Vector3};
use rand::rngs::StdRng;
use strut_kf::hexapod::run::{Geometry, HexapodRun, PoseStream};
use strut_kf::hexapod::{FkOptions, Hexapod, Pose};
use strut_kf::sensor::accel::{AxisConditions, BiasDrift};
use strut_kf::strut::run::{AccelStream, PositionStream, Run, Truth};

use crate::motion::MotionState;
use crate::sensors::{
    AccelSensor, EncoderSensor, Outage, Timing, ZERO_CELSIUS_K, accel_sample_in, dropped, normal,
};
use crate::structure::{EndState, Environment, MotorMotion, Plant, Structure, nonneg, pos};
use crate::{SimError, rng_for, s_of};

/// Standard gravity, m/s².
pub const GRAVITY_MPS2: f64 = 9.806_65;

/// One piece of the tool-point path. Every moving piece starts and ends at the tool's home
/// point at rest (whole turns), with a C² speed ramp (smootherstep) at each end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PathSegment {
    /// Rest at home, s.
    Dwell {
        /// Duration, s (> 0).
        duration_s: f64,
    },
    /// A circle through the home point, `p = r (cos φ − 1, sin φ, 0)`.
    Circle {
        /// Radius, m (> 0).
        radius_m: f64,
        /// Tool-point speed while cruising, m/s (> 0).
        speed_mps: f64,
        /// Whole turns (≥ 1).
        turns: u32,
        /// Tilt amplitude about x and y, rad (`θx = θ sin φ`, `θy = θ sin 2φ`).
        tilt_rad: f64,
        /// Duration of each speed ramp, s (> 0).
        ramp_s: f64,
    },
    /// A figure-eight through the home point, `p = a (sin φ, ½ sin 2φ, 0)`.
    FigureEight {
        /// Half width `a`, m (> 0).
        half_width_m: f64,
        /// Peak tool-point speed while cruising (`√2·a·φ̇`, at the crossing), m/s (> 0).
        speed_mps: f64,
        /// Whole turns (≥ 1).
        turns: u32,
        /// Tilt amplitude, rad (as for the circle).
        tilt_rad: f64,
        /// Duration of each speed ramp, s (> 0).
        ramp_s: f64,
    },
}

/// The 6-DoF tracker.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tracker {
    /// Switch.
    pub enabled: bool,
    /// Sample timing (1 kHz for a laser tracker's 6-DoF probe).
    pub timing: Timing,
    /// White position noise per axis, m.
    pub position_sigma_m: f64,
    /// White rotation noise per axis (rotation vector, base frame), rad.
    pub angle_sigma_rad: f64,
}

impl Default for Tracker {
    /// 1 kHz, σ 5 µm and 5 µrad.
    fn default() -> Self {
        Self {
            enabled: true,
            timing: Timing::regular(1000.0),
            position_sigma_m: 5e-6,
            angle_sigma_rad: 5e-6,
        }
    }
}

/// A hexapod twin's configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct HexapodSimConfig {
    /// Preset name.
    pub name: String,
    /// The machine (joints, home, tool point, sensor offsets).
    pub geometry: Geometry,
    /// The tool-point path.
    pub path: Vec<PathSegment>,
    /// Rest after the path, s.
    pub settle_time_s: f64,
    /// Each leg's structure (drive mode, backlash, pitch error, thermal growth).
    pub legs: [Structure; 6],
    /// Each leg's accelerometer bias, m/s² (added to the shared model's bias).
    pub leg_bias_mps2: [f64; 6],
    /// Temperature history (shared by the legs).
    pub environment: Environment,
    /// The accelerometer model and DAQ (shared; timing is the one DAQ clock). Its
    /// `inclination_rad` must be 0: the leg's gravity comes from the pose.
    pub accel: AccelSensor,
    /// Sensing-axis misalignment `δ` of every leg's accelerometer, rad.
    pub misalignment_rad: f64,
    /// The encoders (shared; timing is the controller clock).
    pub encoder: EncoderSensor,
    /// Encoder outages of single legs: `(leg index 0–5, outage)`.
    pub encoder_outages: Vec<(usize, Outage)>,
    /// The tracker.
    pub tracker: Tracker,
}

/// Smootherstep `S(x) = 6x⁵ − 15x⁴ + 10x³`, its derivative and its integral from 0.
fn smooth(x: f64) -> (f64, f64, f64) {
    let x = x.clamp(0.0, 1.0);
    let x2 = x * x;
    let s = x2 * x * (10.0 - 15.0 * x + 6.0 * x2);
    let ds = 30.0 * x2 * (1.0 - x) * (1.0 - x);
    let is = x2 * x2 * (2.5 - 3.0 * x + x2);
    (s, ds, is)
}

/// Phase `φ`, `φ̇`, `φ̈` at `tau` of a piece of total phase `total` at rate `omega`.
fn phase(tau: f64, total: f64, omega: f64, ramp: f64) -> (f64, f64, f64) {
    let dur = total / omega + ramp;
    if tau <= ramp {
        let (s, ds, is) = smooth(tau / ramp);
        (omega * ramp * is, omega * s, omega * ds / ramp)
    } else if tau >= dur - ramp {
        let (s, ds, is) = smooth((dur - tau) / ramp);
        (total - omega * ramp * is, omega * s, -omega * ds / ramp)
    } else {
        (omega * (0.5 * ramp + tau - ramp), omega, 0.0)
    }
}

/// The commanded rigid-body motion of the platform at one instant (base frame).
#[derive(Debug, Clone, Copy)]
struct Command {
    t: Vector3<f64>,
    v: Vector3<f64>,
    a: Vector3<f64>,
    rot: Matrix3<f64>,
    w: Vector3<f64>,
    alpha: Vector3<f64>,
}

impl PathSegment {
    fn duration_s(&self) -> f64 {
        match *self {
            PathSegment::Dwell { duration_s } => duration_s,
            PathSegment::Circle {
                radius_m,
                speed_mps,
                turns,
                ramp_s,
                ..
            } => 2.0 * PI * f64::from(turns) * radius_m / speed_mps + ramp_s,
            PathSegment::FigureEight {
                half_width_m,
                speed_mps,
                turns,
                ramp_s,
                ..
            } => 2.0 * PI * f64::from(turns) * SQRT_2 * half_width_m / speed_mps + ramp_s,
        }
    }

    fn validate(&self) -> Result<(), SimError> {
        match *self {
            PathSegment::Dwell { duration_s } => {
                pos(duration_s, "hexapod.path.dwell.duration_s")?;
            }
            PathSegment::Circle {
                radius_m: size,
                speed_mps,
                turns,
                tilt_rad,
                ramp_s,
            }
            | PathSegment::FigureEight {
                half_width_m: size,
                speed_mps,
                turns,
                tilt_rad,
                ramp_s,
            } => {
                pos(size, "hexapod.path.size_m")?;
                pos(speed_mps, "hexapod.path.speed_mps")?;
                pos(ramp_s, "hexapod.path.ramp_s")?;
                nonneg(tilt_rad.abs(), "hexapod.path.tilt_rad")?;
                if turns == 0 {
                    return Err(SimError::InvalidParameter {
                        what: "hexapod.path.turns",
                        reason: "must be >= 1",
                    });
                }
                if self.duration_s() < 2.0 * ramp_s {
                    return Err(SimError::InvalidParameter {
                        what: "hexapod.path.ramp_s",
                        reason: "must be at most the cruise time (turns / rate) of the piece",
                    });
                }
            }
        }
        Ok(())
    }

    /// Tool offset from home (p, ṗ, p̈) and tilt angles (θx, θy) with their rates.
    fn eval(&self, tau: f64) -> ([Vector3<f64>; 3], [[f64; 3]; 2]) {
        let zero = ([Vector3::zeros(); 3], [[0.0; 3]; 2]);
        let (size, speed, turns, tilt, ramp, eight) = match *self {
            PathSegment::Dwell { .. } => return zero,
            PathSegment::Circle {
                radius_m,
                speed_mps,
                turns,
                tilt_rad,
                ramp_s,
            } => (radius_m, speed_mps, turns, tilt_rad, ramp_s, false),
            PathSegment::FigureEight {
                half_width_m,
                speed_mps,
                turns,
                tilt_rad,
                ramp_s,
            } => (half_width_m, speed_mps, turns, tilt_rad, ramp_s, true),
        };
        let omega = if eight {
            speed / (SQRT_2 * size)
        } else {
            speed / size
        };
        let (ph, pd, pdd) = phase(tau, 2.0 * PI * f64::from(turns), omega, ramp);
        let (s1, c1) = ph.sin_cos();
        let (s2, c2) = (2.0 * ph).sin_cos();
        // p(φ), p'(φ), p''(φ).
        let (p, p1, p2) = if eight {
            (
                Vector3::new(size * s1, 0.5 * size * s2, 0.0),
                Vector3::new(size * c1, size * c2, 0.0),
                Vector3::new(-size * s1, -2.0 * size * s2, 0.0),
            )
        } else {
            (
                Vector3::new(size * (c1 - 1.0), size * s1, 0.0),
                Vector3::new(-size * s1, size * c1, 0.0),
                Vector3::new(-size * c1, -size * s1, 0.0),
            )
        };
        let v = p1 * pd;
        let a = p2 * pd * pd + p1 * pdd;
        // θx = θ sin φ, θy = θ sin 2φ.
        let tx = [tilt * s1, tilt * c1 * pd, tilt * (-s1 * pd * pd + c1 * pdd)];
        let ty = [
            tilt * s2,
            2.0 * tilt * c2 * pd,
            tilt * (-4.0 * s2 * pd * pd + 2.0 * c2 * pdd),
        ];
        ([p, v, a], [tx, ty])
    }
}

/// The commanded path on a machine: pose, twist and their rates at any time.
struct CommandedPath {
    starts_s: Vec<f64>,
    path: Vec<PathSegment>,
    home_t: Vector3<f64>,
    home_rot: Matrix3<f64>,
    tcp: Vector3<f64>,
}

impl CommandedPath {
    fn new(config: &HexapodSimConfig) -> Result<Self, SimError> {
        let mut starts_s = Vec::with_capacity(config.path.len());
        let mut t = 0.0;
        for seg in &config.path {
            seg.validate()?;
            starts_s.push(t);
            t += seg.duration_s();
        }
        let g = &config.geometry;
        let home = g.home_pose()?;
        Ok(Self {
            starts_s,
            path: config.path.clone(),
            home_t: Vector3::from(g.home_position_m),
            home_rot: home.orientation().to_rotation_matrix().into_inner(),
            tcp: Vector3::from(g.tool_offset_m),
        })
    }

    fn duration_s(&self) -> f64 {
        self.starts_s
            .last()
            .zip(self.path.last())
            .map_or(0.0, |(s, p)| s + p.duration_s())
    }

    fn command(&self, t_s: f64) -> Command {
        let idx = self
            .starts_s
            .partition_point(|s| *s <= t_s)
            .saturating_sub(1);
        let ([p, pv, pa], [tx, ty]) = match self.path.get(idx) {
            Some(seg) if t_s >= 0.0 && t_s <= self.starts_s[idx] + seg.duration_s() => {
                seg.eval(t_s - self.starts_s[idx])
            }
            _ => ([Vector3::zeros(); 3], [[0.0; 3]; 2]),
        };
        let ex = Vector3::x();
        let rx = *Rotation3::from_axis_angle(&Vector3::x_axis(), tx[0]).matrix();
        let ry = *Rotation3::from_axis_angle(&Vector3::y_axis(), ty[0]).matrix();
        let rot = rx * ry * self.home_rot;
        let ey = rx * Vector3::y();
        let w = ex * tx[1] + ey * ty[1];
        let alpha = ex * tx[2] + ey * ty[2] + ex.cross(&ey) * (tx[1] * ty[1]);
        // The tool point follows the path; the platform origin is t = p_tool − R·tcp.
        let c = rot * self.tcp;
        let tool_home = self.home_t + self.home_rot * self.tcp;
        let t = tool_home + p - c;
        let v = pv - w.cross(&c);
        let a = pa - alpha.cross(&c) - w.cross(&w.cross(&c));
        Command {
            t,
            v,
            a,
            rot,
            w,
            alpha,
        }
    }
}

/// One leg's commanded extension: the motor's motion.
struct LegMotion<'a> {
    path: &'a CommandedPath,
    base: Vector3<f64>,
    joint: Vector3<f64>,
    home_length_m: f64,
}

impl MotorMotion for LegMotion<'_> {
    fn state_at(&self, t_s: f64) -> MotionState {
        let c = self.path.command(t_s);
        let r = c.rot * self.joint;
        let leg = c.t + r - self.base;
        let l = leg.norm();
        let u = leg / l;
        let pv = c.v + c.w.cross(&r);
        let pa = c.a + c.alpha.cross(&r) + c.w.cross(&c.w.cross(&r));
        let ld = u.dot(&pv);
        MotionState {
            position_m: l - self.home_length_m,
            velocity_mps: ld,
            accel_mps2: u.dot(&pa) + (pv.norm_squared() - ld * ld) / l,
            jerk_mps3: 0.0,
        }
    }
}

/// Stream constants of the hexapod's generators (per leg, mixed with the leg's index).
mod stream {
    pub const ACCEL_TIMING: u64 = 0x6A11;
    pub const ACCEL_NOISE: u64 = 0x6A12;
    pub const ENCODER_TIMING: u64 = 0x6E11;
    pub const ENCODER_NOISE: u64 = 0x6E12;
    pub const TRACKER_TIMING: u64 = 0x6711;
    pub const TRACKER_NOISE: u64 = 0x6712;
    pub const LEG: u64 = 0x1_0000;
}

fn leg_rng(seed: u64, leg: usize, s: u64) -> StdRng {
    rng_for(seed, s + stream::LEG * (leg as u64 + 1))
}

impl HexapodSimConfig {
    /// Checks the configuration (path, sensors, structures, outages).
    ///
    /// # Errors
    /// [`SimError::InvalidParameter`] naming the key.
    pub fn validate(&self) -> Result<(), SimError> {
        if self.path.is_empty() {
            return Err(SimError::InvalidParameter {
                what: "hexapod.path",
                reason: "must hold at least one segment",
            });
        }
        for seg in &self.path {
            seg.validate()?;
        }
        nonneg(self.settle_time_s, "hexapod.settle_time_s")?;
        for s in &self.legs {
            s.validate()?;
        }
        self.environment.validate()?;
        self.accel.validate()?;
        if self.accel.model.inclination_rad != 0.0 {
            return Err(SimError::InvalidParameter {
                what: "accel.model.inclination_rad",
                reason: "must be 0 on a hexapod leg (gravity's share comes from the pose)",
            });
        }
        self.encoder.validate()?;
        if !(self.misalignment_rad.is_finite() && self.misalignment_rad.abs() < 0.1) {
            return Err(SimError::InvalidParameter {
                what: "hexapod.misalignment_rad",
                reason: "must be finite and below 0.1 rad in magnitude",
            });
        }
        for (leg, o) in &self.encoder_outages {
            if *leg >= 6 {
                return Err(SimError::InvalidParameter {
                    what: "hexapod.encoder_outages.leg",
                    reason: "must be 0..=5",
                });
            }
            o.validate()?;
        }
        if self.tracker.enabled {
            self.tracker.timing.validate([
                "tracker.timing.rate_hz",
                "tracker.timing.start_offset_s",
                "tracker.timing.jitter_s",
                "tracker.timing.dropout_probability",
            ])?;
            nonneg(self.tracker.position_sigma_m, "tracker.position_sigma_m")?;
            nonneg(self.tracker.angle_sigma_rad, "tracker.angle_sigma_rad")?;
        }
        self.geometry.kinematics()?;
        for (i, v) in self.leg_bias_mps2.iter().enumerate() {
            if !v.is_finite() {
                return Err(SimError::InvalidParameter {
                    what: if i == 0 {
                        "hexapod.leg_bias_mps2"
                    } else {
                        "hexapod.leg_bias_mps2[i]"
                    },
                    reason: "must be finite",
                });
            }
        }
        Ok(())
    }

    /// Duration of the run: the path and the settle time, s.
    ///
    /// # Errors
    /// As [`HexapodSimConfig::validate`].
    pub fn duration_s(&self) -> Result<f64, SimError> {
        Ok(CommandedPath::new(self)?.duration_s() + self.settle_time_s)
    }

    /// The configuration's key facts as metadata.
    pub fn to_metadata(&self) -> Vec<(String, String)> {
        let mut m = vec![
            ("hexapod.preset".to_owned(), self.name.clone()),
            (
                "hexapod.misalignment_rad".to_owned(),
                format!("{:?}", self.misalignment_rad),
            ),
            (
                strut_kf::hexapod::run::keys::TRACKER_POSITION_SIGMA_M.to_owned(),
                format!("{:?}", self.tracker.position_sigma_m),
            ),
            (
                strut_kf::hexapod::run::keys::TRACKER_ANGLE_SIGMA_RAD.to_owned(),
                format!("{:?}", self.tracker.angle_sigma_rad),
            ),
            (
                "hexapod.tracker.rate_hz".to_owned(),
                format!("{:?}", self.tracker.timing.rate_hz),
            ),
        ];
        for (i, s) in self.legs.iter().enumerate() {
            let k = |name: &str| format!("hexapod.leg{}.{name}", i + 1);
            m.push((
                k("natural_freq_hz"),
                format!("{:?}", s.compliance.natural_freq_hz),
            ));
            m.push((
                k("damping_ratio"),
                format!("{:?}", s.compliance.damping_ratio),
            ));
            m.push((k("backlash_m"), format!("{:?}", s.backlash.width_m)));
            m.push((
                k("pitch_error_m"),
                format!("{:?}", s.pitch_error.amplitude_m),
            ));
            m.push((k("bias_mps2"), format!("{:?}", self.leg_bias_mps2[i])));
        }
        m
    }
}

/// Per-leg simulation state.
struct LegSim<'a> {
    plant: Plant<'a, LegMotion<'a>>,
    accel: AccelSensor,
    drift: BiasDrift<f64>,
    rng: StdRng,
    /// Slow terms (`−(l−d)|u̇|² − u·g` along `u`) at the previous sample, for the filter delay.
    last_slow: Option<(f64, f64)>,
    /// Sensor velocity at the previous sample (for the normal component of `a_s`).
    last_vs: Option<(f64, Vector3<f64>)>,
}

/// The true platform at one instant.
struct TrueState {
    pose: Pose<f64>,
    ends: [EndState; 6],
    twist: [f64; 6],
}

/// Simulates one run of the hexapod twin with `seed`.
///
/// # Errors
/// [`HexapodSimConfig::validate`]'s; [`SimError::Core`] when forward kinematics of the true
/// legs fails (a path through a singularity) or a sensor model refuses a value.
#[allow(clippy::too_many_lines)]
pub fn simulate_hexapod(config: &HexapodSimConfig, seed: u64) -> Result<HexapodRun, SimError> {
    config.validate()?;
    let path = CommandedPath::new(config)?;
    let duration = path.duration_s() + config.settle_time_s;
    let g = &config.geometry;
    let kin = g.kinematics()?;
    let fk = FkOptions::default();
    let gvec = Vector3::new(0.0, 0.0, -GRAVITY_MPS2);

    let accel_t = config
        .accel
        .timing
        .stamps_ns(duration, &mut rng_for(seed, stream::ACCEL_TIMING));
    let enc_t = config
        .encoder
        .timing
        .stamps_ns(duration, &mut rng_for(seed, stream::ENCODER_TIMING));
    let tracker_t = if config.tracker.enabled {
        config
            .tracker
            .timing
            .stamps_ns(duration, &mut rng_for(seed, stream::TRACKER_TIMING))
    } else {
        Vec::new()
    };

    let motions: Vec<LegMotion<'_>> = (0..6)
        .map(|i| LegMotion {
            path: &path,
            base: Vector3::from(g.base_m[i]),
            joint: Vector3::from(g.platform_m[i]),
            home_length_m: g.home_length_m[i],
        })
        .collect();
    let mut legs: Vec<LegSim<'_>> = Vec::with_capacity(6);
    for (i, m) in motions.iter().enumerate() {
        let mut accel = config.accel;
        accel.model.bias_mps2 += config.leg_bias_mps2[i];
        let mut rng = leg_rng(seed, i, stream::ACCEL_NOISE);
        let drift = BiasDrift::stationary(&accel.model.noise, normal(&mut rng))?;
        legs.push(LegSim {
            plant: Plant::new(
                m,
                config.legs[i],
                config.environment,
                config.accel.anti_alias_cutoff_hz,
            ),
            accel,
            drift,
            rng,
            last_slow: None,
            last_vs: None,
        });
    }
    let adc = config.accel.adc()?;
    let aa_delay_s = config
        .accel
        .anti_alias_cutoff_hz
        .map_or(0.0, |fc| SQRT_2 / (2.0 * PI * fc));

    let mut guess = g.home_pose()?;
    let mut advance = |legs: &mut Vec<LegSim<'_>>, t_s: f64| -> Result<TrueState, SimError> {
        let ends: [EndState; 6] = core::array::from_fn(|i| legs[i].plant.advance_to(t_s));
        let lengths: [f64; 6] = core::array::from_fn(|i| g.home_length_m[i] + ends[i].position_m);
        let sol = kin.forward(&lengths, &guess, &fk)?;
        guess = sol.pose;
        let j = kin.jacobian(&sol.pose)?;
        let rates = nalgebra::Vector6::from_fn(|i, _| ends[i].velocity_mps);
        let tw = j
            .lu()
            .solve(&rates)
            .ok_or(SimError::Core(strut_kf::Error::SingularJacobian {
                condition: f64::INFINITY,
            }))?;
        Ok(TrueState {
            pose: sol.pose,
            ends,
            twist: [tw[0], tw[1], tw[2], tw[3], tw[4], tw[5]],
        })
    };

    // Accelerometer and tracker stamps in time order.
    let n = accel_t.len();
    let mut accel_streams: Vec<AccelStream> = (0..6)
        .map(|_| AccelStream {
            t_ns: accel_t.clone(),
            accel_mps2: Vec::with_capacity(n),
            cross_y_mps2: None,
            cross_z_mps2: None,
            temperature_c: config
                .accel
                .record_temperature
                .then(|| Vec::with_capacity(n)),
            valid: Vec::with_capacity(n),
        })
        .collect();
    let mut truths: Vec<Truth> = (0..6)
        .map(|_| Truth {
            t_ns: accel_t.clone(),
            position_m: Vec::with_capacity(n),
            velocity_mps: Vec::with_capacity(n),
            accel_mps2: Vec::with_capacity(n),
        })
        .collect();
    let mut truth_pose = PoseStream {
        t_ns: accel_t.clone(),
        position_m: Vec::with_capacity(n),
        quat_xyzw: Vec::with_capacity(n),
        valid: Vec::with_capacity(n),
    };
    let mut tracker = PoseStream {
        t_ns: tracker_t.clone(),
        ..PoseStream::default()
    };
    let mut trk_rng = rng_for(seed, stream::TRACKER_NOISE);
    let (mut i, mut j) = (0, 0);
    while i < n || j < tracker_t.len() {
        let take_accel = j >= tracker_t.len() || (i < n && accel_t[i] <= tracker_t[j]);
        if !take_accel {
            let st = advance(&mut legs, s_of(tracker_t[j]))?;
            let tr = &config.tracker;
            let dp: [f64; 3] = core::array::from_fn(|_| tr.position_sigma_m * normal(&mut trk_rng));
            let dth: [f64; 3] = core::array::from_fn(|_| tr.angle_sigma_rad * normal(&mut trk_rng));
            let drop = dropped(&mut trk_rng, tr.timing.dropout_probability);
            let p = st
                .pose
                .retract(&[dp[0], dp[1], dp[2], dth[0], dth[1], dth[2]]);
            tracker.position_m.push(p.position_m());
            tracker.quat_xyzw.push(p.quat_xyzw());
            tracker.valid.push(!drop);
            j += 1;
            continue;
        }
        let t_s = s_of(accel_t[i]);
        let st = advance(&mut legs, t_s)?;
        truth_pose.position_m.push(st.pose.position_m());
        truth_pose.quat_xyzw.push(st.pose.quat_xyzw());
        truth_pose.valid.push(true);
        let rot = st.pose.orientation().to_rotation_matrix().into_inner();
        let v = Vector3::new(st.twist[0], st.twist[1], st.twist[2]);
        let w = Vector3::new(st.twist[3], st.twist[4], st.twist[5]);
        let t_pos = Vector3::from(st.pose.position_m());
        for (k, leg) in legs.iter_mut().enumerate() {
            let e = st.ends[k];
            let r = rot * Vector3::from(g.platform_m[k]);
            let lv = t_pos + r - Vector3::from(g.base_m[k]);
            let l = lv.norm();
            let u = lv / l;
            let pj = v + w.cross(&r);
            let udot = (pj - u * e.velocity_mps) / l;
            let d = g.sensor_offset_m[k];
            let slow = -(l - d) * udot.norm_squared() - u.dot(&gvec);
            // The anti-alias filter delays the slow terms by its group delay.
            let slow_delayed = match leg.last_slow {
                Some((t0, s0)) if t_s > t0 => slow - (slow - s0) / (t_s - t0) * aa_delay_s,
                _ => slow,
            };
            leg.last_slow = Some((t_s, slow));
            let f_u = e.filtered_accel_mps2 + slow_delayed;
            // Specific force normal to u: the sensor's acceleration (difference of its
            // velocity) minus gravity, in the leg's vertical plane and across it.
            let vs = u * e.velocity_mps + udot * (l - d);
            let a_s = match leg.last_vs {
                Some((t0, v0)) if t_s > t0 => (vs - v0) / (t_s - t0),
                _ => Vector3::zeros(),
            };
            leg.last_vs = Some((t_s, vs));
            let z = Vector3::z();
            let wn = (z - u * u.dot(&z))
                .try_normalize(1e-12)
                .unwrap_or_else(Vector3::x);
            let yn = u.cross(&wn);
            let f_w = wn.dot(&(a_s - gvec));
            let f_y = yn.dot(&(a_s - gvec));
            let delta = config.misalignment_rad;
            let f = delta.cos() * f_u + delta.sin() * f_w;
            let dt = if i == 0 {
                0.0
            } else {
                t_s - s_of(accel_t[i - 1])
            };
            let cond = AxisConditions {
                cross_y_mps2: f_y,
                cross_z_mps2: f_w,
                temperature_k: e.temp_c + ZERO_CELSIUS_K,
            };
            let (value, saturated) =
                accel_sample_in(&leg.accel, &adc, f, &cond, dt, &mut leg.drift, &mut leg.rng)?;
            let drop = dropped(&mut leg.rng, config.accel.timing.dropout_probability);
            let s = &mut accel_streams[k];
            s.accel_mps2.push(if drop { f64::NAN } else { value });
            s.valid.push(!drop && !saturated);
            if let Some(tc) = s.temperature_c.as_mut() {
                tc.push(e.temp_c);
            }
            truths[k].position_m.push(e.position_m);
            truths[k].velocity_mps.push(e.velocity_mps);
            truths[k].accel_mps2.push(e.accel_mps2);
        }
        i += 1;
    }

    // Encoders: each leg's motor side, delayed by the latency, quantised.
    let quantiser = config.encoder.quantiser()?;
    let mut runs = Vec::with_capacity(6);
    for (k, (accel, truth)) in accel_streams.into_iter().zip(truths).enumerate() {
        let mut rng = leg_rng(seed, k, stream::ENCODER_NOISE);
        let m = enc_t.len();
        let mut enc = PositionStream {
            t_ns: enc_t.clone(),
            position_m: Vec::with_capacity(m),
            count: Some(Vec::with_capacity(m)),
            valid: Vec::with_capacity(m),
        };
        for &t in &enc_t {
            let motor_m = motions[k]
                .state_at(s_of(t) - config.encoder.latency_s)
                .position_m;
            let c = quantiser.count(motor_m)?;
            let drop = dropped(&mut rng, config.encoder.timing.dropout_probability)
                || config
                    .encoder_outages
                    .iter()
                    .any(|(leg, o)| *leg == k && o.contains(s_of(t)));
            enc.position_m.push(if drop {
                f64::NAN
            } else {
                quantiser.position_m(c)
            });
            if let Some(cs) = enc.count.as_mut() {
                cs.push(if drop { 0 } else { c });
            }
            enc.valid.push(!drop);
        }
        let reference = config.tracker.enabled.then(|| {
            let mut r = PositionStream {
                t_ns: tracker.t_ns.clone(),
                position_m: Vec::with_capacity(tracker.len()),
                count: None,
                valid: Vec::with_capacity(tracker.len()),
            };
            for q in 0..tracker.len() {
                let l = tracker
                    .pose(q)
                    .and_then(|p| kin.leg_lengths(&p).ok())
                    .map(|ls| ls[k] - g.home_length_m[k]);
                r.position_m.push(l.unwrap_or(f64::NAN));
                r.valid.push(l.is_some());
            }
            r
        });
        let leg_sim = crate::SimConfig {
            name: config.name.clone(),
            strut_name: format!("leg{}", k + 1),
            travel_m: 1.0,
            trajectory: crate::motion::Trajectory::new(),
            settle_time_s: config.settle_time_s,
            structure: config.legs[k],
            environment: config.environment,
            accel: legs[k].accel,
            encoder: config.encoder,
            encoder_outages: Vec::new(),
            laser: crate::sensors::LaserSensor {
                enabled: false,
                timing: config.tracker.timing,
                noise_sigma_m: 0.0,
            },
        };
        let mut metadata = vec![
            ("sim.preset".to_owned(), config.name.clone()),
            ("sim.seed".to_owned(), seed.to_string()),
            ("sim.truth_at".to_owned(), "accel timestamps".to_owned()),
            ("hexapod.leg".to_owned(), (k + 1).to_string()),
        ];
        metadata.extend(leg_sim.to_metadata());
        metadata.extend(g.to_metadata());
        let run = Run {
            strut: format!("leg{}", k + 1),
            accel,
            encoder: enc,
            reference,
            truth: Some(truth),
            metadata,
        };
        run.validate()?;
        runs.push(run);
    }
    let mut metadata = vec![
        ("sim.preset".to_owned(), config.name.clone()),
        ("sim.seed".to_owned(), seed.to_string()),
        (
            "sim.rng".to_owned(),
            "rand 0.9 StdRng (ChaCha12), seed_from_u64(splitmix64(seed ^ stream))".to_owned(),
        ),
        ("sim.duration_s".to_owned(), format!("{duration:?}")),
    ];
    metadata.extend(config.to_metadata());
    let run = HexapodRun {
        geometry: g.clone(),
        legs: runs,
        tracker: config.tracker.enabled.then_some(tracker),
        truth: Some(truth_pose),
        metadata,
    };
    run.validate()?;
    Ok(run)
}

/// A symmetric 6-6 machine: base joints on radius `rb` at 0°/120°/240° ± `half_b`, platform
/// joints on radius `rp` at 60°/180°/300° ∓ `half_p`, home `height` above the base, identity
/// orientation (all m and degrees).
///
/// # Errors
/// As [`Hexapod::new`] and [`Geometry`]'s constructors.
pub fn symmetric_geometry(
    name: &str,
    radii_m: [f64; 2],
    half_angles_deg: [f64; 2],
    height_m: f64,
    sensor_offset_m: f64,
    tool_offset_m: [f64; 3],
) -> Result<Geometry, SimError> {
    let mut base = [[0.0; 3]; 6];
    let mut plat = [[0.0; 3]; 6];
    for k in 0..3 {
        let cb = (120.0 * k as f64).to_radians();
        let cp = (120.0 * k as f64 + 60.0).to_radians();
        let hb = half_angles_deg[0].to_radians();
        let hp = half_angles_deg[1].to_radians();
        // Leg 2k and 2k+1 share a base pair; each goes to the nearer platform corner.
        for (s, idx) in [(-1.0, 2 * k), (1.0, 2 * k + 1)] {
            let ab = cb + s * hb;
            base[idx] = [radii_m[0] * ab.cos(), radii_m[0] * ab.sin(), 0.0];
            let pc = if s > 0.0 {
                cp
            } else {
                cp - (120.0_f64).to_radians()
            };
            let ap = pc - s * hp;
            plat[idx] = [radii_m[1] * ap.cos(), radii_m[1] * ap.sin(), 0.0];
        }
    }
    let kin = Hexapod::new(&base, &plat)?;
    let home = Pose::new([0.0, 0.0, height_m], [0.0, 0.0, 0.0, 1.0])?;
    let home_length_m = kin.leg_lengths(&home)?;
    Ok(Geometry {
        name: name.to_owned(),
        base_m: base,
        platform_m: plat,
        home_position_m: [0.0, 0.0, height_m],
        home_quat_xyzw: [0.0, 0.0, 0.0, 1.0],
        home_length_m,
        sensor_offset_m: [sensor_offset_m; 6],
        tool_offset_m,
    })
}

/// Names of the hexapod presets.
pub const PRESET_NAMES: [&str; 2] = ["hexapod-gough", "hexapod-gough-b"];

/// A hexapod preset by name (`docs/hexapod.md`: the error budget of each leg).
///
/// # Errors
/// [`SimError::UnknownPreset`].
pub fn preset(name: &str) -> Result<HexapodSimConfig, SimError> {
    let tool = [0.0, 0.0, 0.1];
    let offset = 0.05;
    let geometry = match name {
        "hexapod-gough" => {
            let p = strut_kf::hexapod::preset("gough_stewart_6_6")
                .ok_or(SimError::UnknownPreset("gough_stewart_6_6".to_owned()))?;
            Geometry::from_preset(p, [offset; 6], tool)?
        }
        "hexapod-gough-b" => symmetric_geometry(
            "gough-b (r 0.7 / 0.26 m, ±12° / ±20°, 0.75 m)",
            [0.7, 0.26],
            [12.0, 20.0],
            0.75,
            offset,
            tool,
        )?,
        _ => return Err(SimError::UnknownPreset(name.to_owned())),
    };
    Ok(hexapod_config(name, geometry))
}

/// The shared leg hardware and path of the presets on `geometry`.
fn hexapod_config(name: &str, geometry: Geometry) -> HexapodSimConfig {
    let base = crate::presets::Preset::InclinedCompliant.config();
    // The same six struts on both machines: drive modes 12–17 Hz (a long belt-driven leg),
    // 3 µm backlash, 2 µm pitch error, steel thermal growth of the whole leg.
    let freqs = [12.0, 13.5, 15.0, 16.5, 14.0, 17.0];
    let legs = core::array::from_fn(|i| {
        let mut s = base.structure;
        s.compliance.natural_freq_hz = freqs[i];
        s.compliance.damping_ratio = 0.03;
        s.backlash.width_m = 3e-6;
        s.pitch_error.amplitude_m = 2e-6;
        s.pitch_error.phase_rad = 0.7 + 1.1 * i as f64;
        s.thermal.strut_length_m = geometry.home_length_m[i];
        s
    });
    let mut accel = base.accel;
    accel.timing.rate_hz = 2000.0;
    accel.anti_alias_cutoff_hz = Some(400.0);
    accel.model.inclination_rad = 0.0;
    accel.model.bias_mps2 = 0.02;
    accel.model.cross_coupling_y = 0.002;
    accel.model.cross_coupling_z = 0.002;
    let encoder = EncoderSensor {
        timing: Timing {
            rate_hz: 1000.0,
            start_offset_s: 0.0003,
            jitter_s: 2e-6,
            dropout_probability: 1e-3,
        },
        latency_s: 0.5e-3,
        ..EncoderSensor::paper(1000.0)
    };
    let tilt = 5.0_f64.to_radians();
    HexapodSimConfig {
        name: name.to_owned(),
        geometry,
        path: vec![
            PathSegment::Dwell { duration_s: 0.5 },
            PathSegment::Circle {
                radius_m: 0.04,
                speed_mps: 0.1,
                turns: 2,
                tilt_rad: tilt,
                ramp_s: 0.5,
            },
            PathSegment::Dwell { duration_s: 0.5 },
            PathSegment::FigureEight {
                half_width_m: 0.04,
                speed_mps: 0.2,
                turns: 2,
                tilt_rad: tilt,
                ramp_s: 0.5,
            },
            PathSegment::Dwell { duration_s: 0.5 },
            PathSegment::Circle {
                radius_m: 0.03,
                speed_mps: 0.05,
                turns: 1,
                tilt_rad: tilt,
                ramp_s: 0.5,
            },
        ],
        settle_time_s: 0.5,
        legs,
        leg_bias_mps2: [0.01, -0.02, 0.03, -0.01, 0.02, -0.03],
        environment: Environment {
            start_temp_c: 22.0,
            temp_rise_k: 2.0,
            warmup_time_constant_s: 60.0,
        },
        accel,
        misalignment_rad: 2e-3,
        encoder,
        encoder_outages: Vec::new(),
        tracker: Tracker::default(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The commanded leg motion's velocity and acceleration are the derivatives of its
    /// position (central differences, which the closed forms must match).
    #[test]
    fn leg_motion_derivatives_match_differences() {
        let cfg = preset("hexapod-gough").unwrap();
        let path = CommandedPath::new(&cfg).unwrap();
        let g = &cfg.geometry;
        let h = 1e-4;
        for leg in 0..6 {
            let m = LegMotion {
                path: &path,
                base: Vector3::from(g.base_m[leg]),
                joint: Vector3::from(g.platform_m[leg]),
                home_length_m: g.home_length_m[leg],
            };
            for k in 0..200 {
                let t = 0.3 + f64::from(k) * 0.083;
                let (a, b, c) = (m.state_at(t - h), m.state_at(t), m.state_at(t + h));
                let v_fd = (c.position_m - a.position_m) / (2.0 * h);
                let a_fd = (c.position_m - 2.0 * b.position_m + a.position_m) / (h * h);
                assert!((v_fd - b.velocity_mps).abs() < 1e-7, "leg {leg} t {t}: v");
                assert!(
                    (a_fd - b.accel_mps2).abs() < 2e-3,
                    "leg {leg} t {t}: a {a_fd} vs {}",
                    b.accel_mps2
                );
            }
        }
    }

    /// The path hits its speeds and its tilt, and returns home.
    #[test]
    fn path_speed_tilt_and_home() {
        let cfg = preset("hexapod-gough").unwrap();
        let path = CommandedPath::new(&cfg).unwrap();
        let tcp = Vector3::from(cfg.geometry.tool_offset_m);
        let (mut vmax, mut tilt) = (0.0_f64, 0.0_f64);
        let mut t = 0.0;
        while t < path.duration_s() {
            let c = path.command(t);
            let tool_v = c.v + c.w.cross(&(c.rot * tcp));
            vmax = vmax.max(tool_v.norm());
            tilt = tilt.max((c.rot * Vector3::z()).angle(&Vector3::z()));
            t += 1e-3;
        }
        assert!((vmax - 0.2).abs() < 2e-3, "peak tool speed {vmax}");
        assert!(
            tilt > 4.9_f64.to_radians() && tilt < 7.1_f64.to_radians(),
            "tilt {tilt}"
        );
        let end = path.command(path.duration_s() + 0.1);
        let home = Vector3::from(cfg.geometry.home_position_m);
        assert!((end.t - home).norm() < 1e-12);
    }

    /// The true pose is FK of the true legs, the accelerometer reads gravity's share at rest,
    /// and the reference is the tracker's IK within its noise.
    #[test]
    fn short_run_is_consistent() {
        let mut cfg = preset("hexapod-gough").unwrap();
        cfg.path.truncate(2);
        cfg.path[1] = PathSegment::Circle {
            radius_m: 0.02,
            speed_mps: 0.1,
            turns: 1,
            tilt_rad: 0.05,
            ramp_s: 0.3,
        };
        let run = simulate_hexapod(&cfg, 3).unwrap();
        assert_eq!(run.legs.len(), 6);
        let kin = run.geometry.kinematics().unwrap();
        let truth = run.truth.as_ref().unwrap();
        for k in (0..truth.len()).step_by(97) {
            let pose = truth.pose(k).unwrap();
            let l = kin.leg_lengths(&pose).unwrap();
            for (i, li) in l.iter().enumerate() {
                let tl = run.geometry.home_length_m[i]
                    + run.legs[i].truth.as_ref().unwrap().position_m[k];
                assert!((li - tl).abs() < 1e-9, "FK of true legs");
            }
        }
        // At rest at home: f = −u·g (plus bias and noise, averaged).
        let home = run.geometry.home_pose().unwrap();
        let legs = kin.inverse(&home).unwrap();
        for i in 0..6 {
            let a = &run.legs[i].accel;
            let n = 400; // first 0.2 s at rest
            let mean: f64 = a.accel_mps2[..n]
                .iter()
                .zip(&a.valid)
                .filter(|(_, v)| **v)
                .map(|(x, _)| *x)
                .sum::<f64>()
                / a.valid[..n].iter().filter(|v| **v).count() as f64;
            // −u·g through the error model's scale factor and biases; the cross-axis and
            // misalignment terms (a few 0.01 m/s²) are the tolerance.
            let m = &cfg.accel.model;
            let expect = m.scale_factor * GRAVITY_MPS2 * legs.directions[i][2]
                + m.bias_mps2
                + cfg.leg_bias_mps2[i];
            assert!((mean - expect).abs() < 0.05, "leg {i}: {mean} vs {expect}");
        }
        let refs = run.legs[0].reference.as_ref().unwrap();
        let tr = run.legs[0].truth.as_ref().unwrap();
        let mut worst = 0.0_f64;
        for (t, p) in refs.t_ns.iter().zip(&refs.position_m) {
            let k = tr.t_ns.partition_point(|x| x <= t);
            if k == 0 || k >= tr.t_ns.len() {
                continue;
            }
            let (t0, t1) = (tr.t_ns[k - 1] as f64, tr.t_ns[k] as f64);
            let w = (*t as f64 - t0) / (t1 - t0);
            let x = tr.position_m[k - 1] * (1.0 - w) + tr.position_m[k] * w;
            worst = worst.max((x - p).abs());
        }
        assert!(worst > 1e-7 && worst < 60e-6, "reference error {worst}");
    }

    #[test]
    fn bad_configurations_are_refused() {
        let mut c = preset("hexapod-gough").unwrap();
        c.path.clear();
        assert!(matches!(
            c.validate(),
            Err(SimError::InvalidParameter {
                what: "hexapod.path",
                ..
            })
        ));
        let mut c = preset("hexapod-gough").unwrap();
        c.encoder_outages.push((
            6,
            Outage {
                start_s: 0.0,
                duration_s: 1.0,
            },
        ));
        assert!(c.validate().is_err());
        let mut c = preset("hexapod-gough").unwrap();
        c.accel.model.inclination_rad = 0.1;
        assert!(c.validate().is_err());
        assert!(matches!(preset("nope"), Err(SimError::UnknownPreset(_))));
    }
}
