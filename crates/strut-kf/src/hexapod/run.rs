//! A recorded (or simulated) run of a hexapod: six leg runs, the geometry, the 6-DoF tracker
//! and, for a simulation, the true pose. The twin (`strut-sim`) fills it, `strut-io` writes
//! and reads it, and [`fuse_run`] fuses it with [`HexapodFusion`].

use core::fmt::Write as _;

use alloc::string::{String, ToString};
use alloc::vec::Vec;

use super::fusion::{HexapodFusion, LegSetup, PoseEstimate};
use super::{FkOptions, Hexapod, Pose};
use crate::error::{Error, Result};
use crate::strut::calibration;
use crate::strut::fusion::FusionConfig;
use crate::strut::run::Run;

/// Metadata keys of the geometry (the MCAP file's `strut_kf.hexapod` record).
pub mod keys {
    /// Base joints, 18 numbers `x,y,z` leg by leg, m.
    pub const BASE_M: &str = "hexapod.base_m";
    /// Platform joints, 18 numbers, m (platform frame).
    pub const PLATFORM_M: &str = "hexapod.platform_m";
    /// Home pose: 3 position numbers (m) then the quaternion `x,y,z,w`.
    pub const HOME_POSE: &str = "hexapod.home_pose";
    /// Leg lengths at encoder extension 0, 6 numbers, m.
    pub const HOME_LENGTH_M: &str = "hexapod.home_length_m";
    /// Accelerometer offsets from the platform joints towards the base, 6 numbers, m.
    pub const SENSOR_OFFSET_M: &str = "hexapod.sensor_offset_m";
    /// Tool point in the platform frame, 3 numbers, m.
    pub const TOOL_OFFSET_M: &str = "hexapod.tool_offset_m";
    /// Name of the geometry (a preset name or free text).
    pub const NAME: &str = "hexapod.geometry";
    /// The 6-DoF tracker's white position noise per axis, m (its specification; optional:
    /// the pose fit of [`super::fit_pose_model_error`] reads it).
    pub const TRACKER_POSITION_SIGMA_M: &str = "hexapod.tracker.position_sigma_m";
    /// The tracker's white rotation noise per axis (rotation vector, base frame), rad
    /// (optional, as [`TRACKER_POSITION_SIGMA_M`]).
    pub const TRACKER_ANGLE_SIGMA_RAD: &str = "hexapod.tracker.angle_sigma_rad";
    /// Every key [`super::Geometry::from_metadata`] needs.
    pub const REQUIRED: [&str; 6] = [
        BASE_M,
        PLATFORM_M,
        HOME_POSE,
        HOME_LENGTH_M,
        SENSOR_OFFSET_M,
        TOOL_OFFSET_M,
    ];
}

/// The machine: joints, home, leg zero lengths, sensor offsets, tool point (all m).
#[derive(Debug, Clone, PartialEq)]
pub struct Geometry {
    /// Name (preset name or free text).
    pub name: String,
    /// Base joints `b_i`, base frame, m.
    pub base_m: [[f64; 3]; 6],
    /// Platform joints `a_i`, platform frame, m.
    pub platform_m: [[f64; 3]; 6],
    /// Home position of the platform origin, m.
    pub home_position_m: [f64; 3],
    /// Home orientation `[x, y, z, w]`.
    pub home_quat_xyzw: [f64; 4],
    /// Leg length at encoder extension 0, m.
    pub home_length_m: [f64; 6],
    /// Accelerometer distance from the platform joint towards the base, m.
    pub sensor_offset_m: [f64; 6],
    /// Tool point in the platform frame, m.
    pub tool_offset_m: [f64; 3],
}

fn join(v: &[f64]) -> String {
    let mut s = String::new();
    for (i, x) in v.iter().enumerate() {
        if i > 0 {
            s.push(',');
        }
        let _ = write!(s, "{x:?}");
    }
    s
}

fn numbers<const N: usize>(meta: &[(String, String)], key: &'static str) -> Result<[f64; N]> {
    let text = meta
        .iter()
        .find(|(k, _)| k == key)
        .map(|(_, v)| v.as_str())
        .ok_or(Error::NotFound { what: key })?;
    let mut out = [0.0; N];
    let mut n = 0;
    for part in text.split(',') {
        let x: f64 = part.trim().parse().map_err(|_| Error::InvalidParameter {
            what: "hexapod geometry metadata: a value is not a number",
        })?;
        if !x.is_finite() {
            return Err(Error::NonFinite { what: key });
        }
        if n == N {
            return Err(Error::LengthMismatch {
                expected: N,
                got: n + 1,
            });
        }
        out[n] = x;
        n += 1;
    }
    if n == N {
        Ok(out)
    } else {
        Err(Error::LengthMismatch {
            expected: N,
            got: n,
        })
    }
}

fn rows(flat: &[f64; 18]) -> [[f64; 3]; 6] {
    core::array::from_fn(|i| [flat[3 * i], flat[3 * i + 1], flat[3 * i + 2]])
}

impl Geometry {
    /// A geometry from a kinematics preset: its joints and home, leg zero lengths at home,
    /// the given sensor offsets and tool point.
    ///
    /// # Errors
    /// As [`Hexapod::from_preset`] and [`Hexapod::leg_lengths`].
    pub fn from_preset(
        preset: &super::Preset,
        sensor_offset_m: [f64; 6],
        tool_offset_m: [f64; 3],
    ) -> Result<Self> {
        let h = Hexapod::<f64>::from_preset(preset)?;
        let home_length_m = h.leg_lengths(&preset.home_pose()?)?;
        Ok(Self {
            name: preset.name.to_string(),
            base_m: preset.base_m,
            platform_m: preset.platform_m,
            home_position_m: preset.home_position_m,
            home_quat_xyzw: preset.home_quat_xyzw,
            home_length_m,
            sensor_offset_m,
            tool_offset_m,
        })
    }

    /// The kinematics of the geometry.
    ///
    /// # Errors
    /// As [`Hexapod::new`].
    pub fn kinematics(&self) -> Result<Hexapod<f64>> {
        Hexapod::new(&self.base_m, &self.platform_m)
    }

    /// The home pose.
    ///
    /// # Errors
    /// As [`Pose::new`].
    pub fn home_pose(&self) -> Result<Pose<f64>> {
        Pose::new(self.home_position_m, self.home_quat_xyzw)
    }

    /// The geometry as metadata key/value strings ([`keys`]).
    pub fn to_metadata(&self) -> Vec<(String, String)> {
        let flat = |m: &[[f64; 3]; 6]| join(&m.concat());
        let mut home = self.home_position_m.to_vec();
        home.extend_from_slice(&self.home_quat_xyzw);
        [
            (keys::NAME, self.name.clone()),
            (keys::BASE_M, flat(&self.base_m)),
            (keys::PLATFORM_M, flat(&self.platform_m)),
            (keys::HOME_POSE, join(&home)),
            (keys::HOME_LENGTH_M, join(&self.home_length_m)),
            (keys::SENSOR_OFFSET_M, join(&self.sensor_offset_m)),
            (keys::TOOL_OFFSET_M, join(&self.tool_offset_m)),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect()
    }

    /// The geometry from metadata written by [`Geometry::to_metadata`], checked by building
    /// its kinematics.
    ///
    /// # Errors
    /// [`Error::NotFound`] naming the first missing key; [`Error::LengthMismatch`] for a
    /// value with the wrong count of numbers; [`Error::InvalidParameter`] for text that is not
    /// a number, or what [`Hexapod::new`] and [`Pose::new`] refuse.
    pub fn from_metadata(meta: &[(String, String)]) -> Result<Self> {
        let home: [f64; 7] = numbers(meta, keys::HOME_POSE)?;
        let g = Self {
            name: meta
                .iter()
                .find(|(k, _)| k == keys::NAME)
                .map_or_else(|| "unnamed".to_string(), |(_, v)| v.clone()),
            base_m: rows(&numbers(meta, keys::BASE_M)?),
            platform_m: rows(&numbers(meta, keys::PLATFORM_M)?),
            home_position_m: [home[0], home[1], home[2]],
            home_quat_xyzw: [home[3], home[4], home[5], home[6]],
            home_length_m: numbers(meta, keys::HOME_LENGTH_M)?,
            sensor_offset_m: numbers(meta, keys::SENSOR_OFFSET_M)?,
            tool_offset_m: numbers(meta, keys::TOOL_OFFSET_M)?,
        };
        g.kinematics()?;
        g.home_pose()?;
        if g.home_length_m.iter().any(|l| *l <= 0.0) {
            return Err(Error::InvalidParameter {
                what: "hexapod.home_length_m must be > 0",
            });
        }
        Ok(g)
    }
}

/// Poses over time: the tracker's measurements or the truth.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PoseStream {
    /// Times on the run clock, ns, non-decreasing.
    pub t_ns: Vec<u64>,
    /// Platform origin, base frame, m.
    pub position_m: Vec<[f64; 3]>,
    /// Orientation `[x, y, z, w]`.
    pub quat_xyzw: Vec<[f64; 4]>,
    /// False for samples the recorder marked invalid.
    pub valid: Vec<bool>,
}

impl PoseStream {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t_ns.len()
    }

    /// True when the stream holds no sample.
    pub fn is_empty(&self) -> bool {
        self.t_ns.is_empty()
    }

    /// Checks lengths and time order.
    ///
    /// # Errors
    /// [`Error::LengthMismatch`], [`Error::NonMonotonicTime`].
    pub fn validate(&self) -> Result<()> {
        let n = self.t_ns.len();
        for got in [
            self.position_m.len(),
            self.quat_xyzw.len(),
            self.valid.len(),
        ] {
            if got != n {
                return Err(Error::LengthMismatch { expected: n, got });
            }
        }
        for (i, w) in self.t_ns.windows(2).enumerate() {
            if w[1] < w[0] {
                return Err(Error::NonMonotonicTime { index: i + 1 });
            }
        }
        Ok(())
    }

    /// Sample `k` as a pose (`None` when invalid or not a pose).
    pub fn pose(&self, k: usize) -> Option<Pose<f64>> {
        if !*self.valid.get(k)? {
            return None;
        }
        Pose::new(*self.position_m.get(k)?, *self.quat_xyzw.get(k)?).ok()
    }
}

/// A hexapod run: six leg runs (`leg1` … `leg6`, extension from home), the geometry, the
/// tracker and the truth.
#[derive(Debug, Clone, PartialEq)]
pub struct HexapodRun {
    /// The machine.
    pub geometry: Geometry,
    /// The six legs, in order; each leg's reference is the tracker's IK.
    pub legs: Vec<Run>,
    /// The 6-DoF tracker's poses, when the run had one.
    pub tracker: Option<PoseStream>,
    /// The true pose (simulations), at the accelerometer stamps.
    pub truth: Option<PoseStream>,
    /// Free-form record of the run (preset, seed, …).
    pub metadata: Vec<(String, String)>,
}

impl HexapodRun {
    /// Checks the run: six valid legs, the streams.
    ///
    /// # Errors
    /// [`Error::LengthMismatch`] for a count of legs other than six; a leg's or stream's error.
    pub fn validate(&self) -> Result<()> {
        if self.legs.len() != 6 {
            return Err(Error::LengthMismatch {
                expected: 6,
                got: self.legs.len(),
            });
        }
        for leg in &self.legs {
            leg.validate()?;
        }
        if let Some(t) = &self.tracker {
            t.validate()?;
        }
        if let Some(t) = &self.truth {
            t.validate()?;
        }
        Ok(())
    }
}

/// One time-ordered event of the six legs ([`events`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Event {
    /// Accelerometer sample `k` of every leg (one DAQ clock).
    Accel(usize),
    /// Encoder fix `j` of leg `i`: `Encoder(i, j)`.
    Encoder(usize, usize),
}

/// The run's events in time order, as [`fuse_run`] feeds them: before each accelerometer
/// instant, every leg's encoder fixes up to it (earliest first; a tie goes to the lower leg).
/// The accelerometer stamps are leg 1's.
pub fn events(run: &HexapodRun) -> Vec<Event> {
    let Some(first) = run.legs.first() else {
        return Vec::new();
    };
    let t_accel = &first.accel.t_ns;
    let mut next_enc = [0_usize; 6];
    let mut events = Vec::new();
    for k in 0..=t_accel.len() {
        let t_a = t_accel.get(k).copied().unwrap_or(u64::MAX);
        loop {
            let mut best: Option<(u64, usize)> = None;
            for (i, leg) in run.legs.iter().enumerate().take(6) {
                if let Some(&t) = leg.encoder.t_ns.get(next_enc[i])
                    && t <= t_a
                    && best.is_none_or(|(tb, _)| t < tb)
                {
                    best = Some((t, i));
                }
            }
            let Some((_, i)) = best else { break };
            events.push(Event::Encoder(i, next_enc[i]));
            next_enc[i] += 1;
        }
        if k < t_accel.len() {
            events.push(Event::Accel(k));
        }
    }
    events
}

/// Fuses a whole run: every leg's events in time order through one [`HexapodFusion`]
/// (legs with the same stamps are fed together). Returns one [`PoseEstimate`] per
/// accelerometer instant of leg 1.
///
/// # Errors
/// [`HexapodRun::validate`]'s; [`Error::InvalidParameter`] when the legs' accelerometer
/// stamps differ (the lockstep filter needs one DAQ clock); [`HexapodFusion::new`]'s.
pub fn fuse_run(run: &HexapodRun, legs: &[LegSetup<f64>; 6]) -> Result<Vec<PoseEstimate<f64>>> {
    run.validate()?;
    let t_accel = &run.legs[0].accel.t_ns;
    if run.legs.iter().any(|l| &l.accel.t_ns != t_accel) {
        return Err(Error::InvalidParameter {
            what: "the six legs' accelerometer stamps must be the same (one DAQ clock)",
        });
    }
    let geometry = &run.geometry;
    let mut fusion = HexapodFusion::new(geometry.kinematics()?, legs, geometry.home_pose()?)?;
    let mut out = Vec::with_capacity(t_accel.len());
    // Merge: accel samples, and each leg's encoder fixes (each leg may have its own stamps).
    let events = events(run);
    let mut e = 0;
    while e < events.len() {
        match events[e] {
            Event::Accel(k) => {
                let f = core::array::from_fn(|i| run.legs[i].accel.accel_mps2[k]);
                let valid = core::array::from_fn(|i| run.legs[i].accel.valid[k]);
                if let Some(p) = fusion.accel(t_accel[k], &f, &valid) {
                    out.push(p);
                }
                e += 1;
            }
            Event::Encoder(i, j) => {
                let enc = &run.legs[i].encoder;
                if let Some(p) = fusion.encoder_leg(i, enc.t_ns[j], enc.position_m[j], enc.valid[j])
                {
                    out.push(p);
                }
                e += 1;
            }
        }
    }
    if let Some(p) = fusion.finish() {
        out.push(p);
    }
    Ok(out)
}

/// The pose of `stream` at `t_ns`, interpolated between the valid samples either side
/// (linear in position and in the rotation vector between them), or `None` outside the
/// stream, across a gap longer than `max_gap_ns` or next to an invalid sample.
pub fn interpolate_pose(stream: &PoseStream, t_ns: u64, max_gap_ns: u64) -> Option<Pose<f64>> {
    interpolate_pose_weighted(stream, t_ns, max_gap_ns).map(|(p, _)| p)
}

/// [`interpolate_pose`] and the weight `w` of the later sample (0 on a sample).
fn interpolate_pose_weighted(
    stream: &PoseStream,
    t_ns: u64,
    max_gap_ns: u64,
) -> Option<(Pose<f64>, f64)> {
    let k = stream.t_ns.partition_point(|t| *t <= t_ns);
    if k == 0 {
        return None;
    }
    let p0 = stream.pose(k - 1)?;
    let t0 = stream.t_ns[k - 1];
    if t0 == t_ns {
        return Some((p0, 0.0));
    }
    let t1 = *stream.t_ns.get(k)?;
    if t1.checked_sub(t0)? > max_gap_ns {
        return None;
    }
    let p1 = stream.pose(k)?;
    let w = (t_ns - t0) as f64 / (t1 - t0) as f64;
    Some((p0.retract(&p1.error_from(&p0).map(|x| x * w)), w))
}

/// The twist `[v, ω]` of `stream` at `t_ns` by the difference of the poses `half_window_ns`
/// before and after (m/s, rad/s, base frame).
pub fn twist_of_stream(stream: &PoseStream, t_ns: u64, half_window_ns: u64) -> Option<[f64; 6]> {
    let a = interpolate_pose(stream, t_ns.checked_sub(half_window_ns)?, half_window_ns)?;
    let b = interpolate_pose(stream, t_ns + half_window_ns, half_window_ns)?;
    let dt = 2.0 * half_window_ns as f64 * 1e-9;
    Some(b.error_from(&a).map(|x| x / dt))
}

/// Largest tracker gap interpolated across, ns (20 ms, as the leg reference's).
pub const TRACKER_MAX_GAP_NS: u64 = 20_000_000;

/// Half window of the tracker's twist difference, ns (10 ms: 5 µm noise gives 0.35 mm/s).
pub const TRACKER_TWIST_HALF_WINDOW_NS: u64 = 10_000_000;

/// The legs of a calibration run with their accelerometers compensated for gravity and the
/// centripetal term by the **tracker's** pose and twist
/// ([`axial_accelerations`](super::fusion::axial_accelerations)), so that each leg can be
/// calibrated like a strut against its tracker-derived reference. Samples where the tracker
/// gives no pose are marked invalid.
///
/// # Errors
/// [`Error::NotFound`] without a tracker; [`HexapodRun::validate`]'s and the geometry's.
pub fn tracker_compensated_legs(run: &HexapodRun) -> Result<Vec<Run>> {
    run.validate()?;
    let tracker = run.tracker.as_ref().ok_or(Error::NotFound {
        what: "the run's 6-DoF tracker (calibration needs it)",
    })?;
    if run
        .legs
        .iter()
        .any(|l| l.accel.t_ns != run.legs[0].accel.t_ns)
    {
        return Err(Error::InvalidParameter {
            what: "the six legs' accelerometer stamps must be the same (one DAQ clock)",
        });
    }
    let kin = run.geometry.kinematics()?;
    let offsets = run.geometry.sensor_offset_m;
    let mut legs = run.legs.clone();
    let n = run.legs[0].accel.len();
    for k in 0..n {
        let t = run.legs[0].accel.t_ns[k];
        let pose = interpolate_pose(tracker, t, TRACKER_MAX_GAP_NS);
        let twist = twist_of_stream(tracker, t, TRACKER_TWIST_HALF_WINDOW_NS);
        let f: [f64; 6] = core::array::from_fn(|i| run.legs[i].accel.accel_mps2[k]);
        let a = match (pose, twist) {
            (Some(p), Some(w)) => {
                super::fusion::axial_accelerations(&kin, &p, &w, &f, &offsets).ok()
            }
            _ => None,
        };
        for (i, leg) in legs.iter_mut().enumerate() {
            match a {
                Some(a) => leg.accel.accel_mps2[k] = a[i],
                None => leg.accel.valid[k] = false,
            }
        }
    }
    Ok(legs)
}

/// The six legs' calibrations of a hexapod run ([`calibrate_legs`]).
#[derive(Debug, Clone, PartialEq)]
pub struct LegCalibrations {
    /// Leg by leg, their `model_error_m` scaled by the pose fit.
    pub legs: Vec<calibration::Calibration>,
    /// The pose-level fit of the model errors.
    pub pose_fit: PoseFit,
}

/// Each leg calibrated like a strut ([`calibration::calibrate`]) on its tracker-compensated run
/// ([`tracker_compensated_legs`]) against its tracker-derived reference, then the legs' model
/// errors fitted together for the pose ([`fit_pose_model_error`]).
///
/// # Errors
/// [`tracker_compensated_legs`]'s, [`calibration::calibrate`]'s and
/// [`fit_pose_model_error`]'s.
pub fn calibrate_legs(
    run: &HexapodRun,
    opts: &calibration::CalibrateOptions,
) -> Result<LegCalibrations> {
    let mut legs = tracker_compensated_legs(run)?
        .iter()
        .map(|leg| calibration::calibrate(leg, opts))
        .collect::<Result<Vec<_>>>()?;
    let mut configs: Vec<_> = legs
        .iter()
        .map(|c| (c.config, c.encoder_latency_s))
        .collect();
    let pose_fit = fit_pose_model_error(run, &mut configs)?;
    for (c, (f, _)) in legs.iter_mut().zip(&configs) {
        c.config.model_error_m = f.model_error_m;
        c.config.shared_model_error_m = f.shared_model_error_m;
    }
    Ok(LegCalibrations { legs, pose_fit })
}

/// Share of a calibration run's poses the pose fit puts within the χ²₃ 95 % bound
/// ([`fit_pose_model_error`]).
pub const POSE_FIT_TARGET: f64 = 0.95;

/// Seconds at the start of the calibration run the pose fit leaves out (the filters settle).
pub const POSE_FIT_SKIP_S: f64 = 0.5;

/// What [`fit_pose_model_error`] found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseFit {
    /// Factor `s` on every leg's own model error (when every leg's was 0: the independent
    /// model error each leg got, µm); a leg's `model_error_m` becomes `√(s² m_i² + shared_i²)`.
    pub factor: f64,
    /// Each leg's shared model error ([`FusionConfig::shared_model_error_m`]), m.
    pub shared_m: [f64; 6],
    /// Share of the fitted poses within the χ²₃ 95 % bound after the fit, the tracker's noise
    /// included in the distance.
    pub within_chi2_95: f64,
    /// Poses fitted on.
    pub poses: usize,
    /// The tracker's position noise used, m (0 when the metadata does not state it).
    pub tracker_position_sigma_m: f64,
    /// The tracker's rotation noise used, rad (0 when the metadata does not state it).
    pub tracker_angle_sigma_rad: f64,
}

/// A tracker noise from the run's metadata: `Ok(0.0)` when the key is absent.
fn tracker_sigma(meta: &[(String, String)], key: &'static str) -> Result<f64> {
    let Some((_, v)) = meta.iter().find(|(k, _)| k == key) else {
        return Ok(0.0);
    };
    match v.trim().parse::<f64>() {
        Ok(x) if x.is_finite() && x >= 0.0 => Ok(x),
        _ => Err(Error::InvalidParameter {
            what: "the tracker's noise in the metadata (hexapod.tracker.position_sigma_m, \
                   hexapod.tracker.angle_sigma_rad) must be a finite number >= 0",
        }),
    }
}

/// The legs' model errors fitted **together, for the pose**, on a calibration run with its
/// 6-DoF tracker, in two steps:
///
/// 1. **What the legs share.** Their common error against the tracker's inverse kinematics
///    (thermal growth: one air, one temperature), measured over 0.1 s windows
///    ([`SHARED_WINDOW_NS`]), becomes each leg's [`FusionConfig::shared_model_error_m`]: the
///    pose covariance then covaries the legs by it, where six independent errors would
///    average it down.
/// 2. **One factor `s`** on every leg's own model error `m_i` (the legs' fits keep their
///    proportions), chosen so that [`POSE_FIT_TARGET`] of the run's fused poses (from
///    [`POSE_FIT_SKIP_S`] on, those with every leg and FK) have their tool-point error
///    against the tracker within the χ²₃ 95 % bound, the tracker's noise in the distance:
///
///    `d² = eᵀ (Σ_filter + Σ_shared + s² Σ_own + Σ_tracker)⁻¹ e ≤ 7.81`,
///
///    with `Σ_filter` the legs' filter variances, `Σ_shared = J⁻¹ s sᵀ J⁻ᵀ` and
///    `Σ_own = J⁻¹ diag(m_i²) J⁻ᵀ` at the tool point, and `Σ_tracker` the tracker's white
///    noise ([`keys::TRACKER_POSITION_SIGMA_M`], [`keys::TRACKER_ANGLE_SIGMA_RAD`]; on the
///    interpolated pose `(1−w)² + w²` of it) at the tool point. Each leg's `model_error_m`
///    becomes `√(s² m_i² + shared_i²)`.
///
/// Why: each leg's own fit covers its one-dimensional error less its mean, but the pose is
/// scored against the truth as it is, and the six legs' errors are not independent. On the
/// twin the legs' common thermal growth (≈ 4.6 µm over a run) put a −5 µm bias on the tool
/// point's `z` against a σ_z of 2.7 µm, while σ_x, σ_y were 1.6× the errors: 82–85 % within
/// the bound (docs/hexapod.md). And the tracker's noise (5 µm on the twin) is of the fused
/// pose's size: a fit that left it out of `d²` grew the σ by it (100 % coverage against the
/// truth). A run whose metadata does not state the tracker's noise is fitted with none, which
/// errs on the wide side. When every leg's own model error is 0, the legs get `s` µm each.
///
/// Sets `configs`' `model_error_m` and `shared_model_error_m` in place.
///
/// # Errors
/// [`Error::NotFound`] without a tracker or a pose it covers; [`Error::InvalidParameter`] for
/// a tracker noise in the metadata that is not a number ≥ 0; [`fuse_run`]'s.
pub fn fit_pose_model_error(
    run: &HexapodRun,
    configs: &mut [(FusionConfig<f64>, f64)],
) -> Result<PoseFit> {
    let tracker = run.tracker.as_ref().ok_or(Error::NotFound {
        what: "the run's 6-DoF tracker (the pose fit needs it)",
    })?;
    let sp = tracker_sigma(&run.metadata, keys::TRACKER_POSITION_SIGMA_M)?;
    let sa = tracker_sigma(&run.metadata, keys::TRACKER_ANGLE_SIGMA_RAD)?;
    for c in configs.iter_mut() {
        c.0.shared_model_error_m = 0.0;
    }
    let setups = leg_setups(&run.geometry, configs)?;
    let poses = fuse_run(run, &setups)?;
    let kin = run.geometry.kinematics()?;
    let tcp = run.geometry.tool_offset_m;
    let m2: [f64; 6] = core::array::from_fn(|i| configs[i].0.model_error_m.powi(2));
    let unit = m2.iter().all(|&x| x <= 0.0);
    let shape = if unit { [1e-12; 6] } else { m2 };
    let skip_ns = (POSE_FIT_SKIP_S * 1e9) as u64;
    let t0 = poses.first().map_or(0, |p| p.t_ns);
    let skipped = super::fusion::pose_flags::LEG_MISSING | super::fusion::pose_flags::FK_FAILED;
    // The poses fitted on, with the tracker's pose there and its interpolation weight.
    let fitted: Vec<_> = poses
        .iter()
        .filter(|p| p.t_ns >= t0.saturating_add(skip_ns) && p.flags & skipped == 0)
        .filter_map(|p| {
            interpolate_pose_weighted(tracker, p.t_ns, TRACKER_MAX_GAP_NS).map(|(tp, w)| (p, tp, w))
        })
        .collect();
    let shared = shared_model_error(
        &run.geometry,
        &kin,
        fitted.iter().map(|(p, tp, _)| (*p, tp)),
    );
    let sv = nalgebra::Vector6::from_column_slice(&shared);
    let mut needs = Vec::with_capacity(fitted.len());
    for (p, tp, w) in &fitted {
        let v: [f64; 6] =
            core::array::from_fn(|i| (p.legs[i].sigma_position_m.powi(2) - m2[i]).max(0.0));
        let a_legs = nalgebra::Matrix6::from_diagonal(&nalgebra::Vector6::from_column_slice(&v))
            + sv * sv.transpose();
        let (Ok(a6), Ok(b6)) = (
            kin.pose_covariance(&p.pose, &a_legs),
            kin.pose_covariance_diagonal(&p.pose, &shape),
        ) else {
            continue;
        };
        let f = (1.0 - w).powi(2) + w * w;
        let (vp, va) = (sp * sp * f, sa * sa * f);
        let t6 = nalgebra::Matrix6::from_diagonal(&nalgebra::Vector6::new(vp, vp, vp, va, va, va));
        let (x, a3) = super::fusion::tool_point(&p.pose, &a6, &tcp);
        let (_, b3) = super::fusion::tool_point(&p.pose, &b6, &tcp);
        let (y, t3) = super::fusion::tool_point(tp, &t6, &tcp);
        let e = nalgebra::Vector3::new(x[0] - y[0], x[1] - y[1], x[2] - y[2]);
        needs.push(scale_needed(&e, &(a3 + t3), &b3));
    }
    if needs.is_empty() {
        return Err(Error::NotFound {
            what: "a fused pose the tracker covers (the pose fit needs one)",
        });
    }
    let n = needs.len();
    let k = ((POSE_FIT_TARGET * n as f64).ceil() as usize).clamp(1, n) - 1;
    let (_, s2, _) = needs.select_nth_unstable_by(k, f64::total_cmp);
    // No finite scale covers the target (Σ_model singular along the errors): leave the legs'.
    let s2 = if s2.is_finite() {
        *s2
    } else if unit {
        0.0
    } else {
        1.0
    };
    let inside = needs.iter().filter(|&&x| x <= s2).count();
    let s = s2.sqrt();
    for ((c, sh), sd) in configs.iter_mut().zip(&shape).zip(&shared) {
        c.0.model_error_m = (s2 * sh + sd * sd).sqrt();
        c.0.shared_model_error_m = *sd;
    }
    Ok(PoseFit {
        factor: s,
        shared_m: shared,
        within_chi2_95: inside as f64 / n as f64,
        poses: n,
        tracker_position_sigma_m: sp,
        tracker_angle_sigma_rad: sa,
    })
}

/// Window over which [`fit_pose_model_error`] averages the legs' common error, ns (0.1 s: the
/// tracker's white noise, 1 kHz, falls to a tenth of its σ, while a thermal growth stands).
pub const SHARED_WINDOW_NS: u64 = 100_000_000;

/// The legs' shared model error `s_i = w_i · m_c` (m), `w_i` each leg's home length over their
/// mean (a thermal growth is proportional to the length): `c(t)`, the least-squares common
/// error `Σ w_i e_i / Σ w_i²` of the legs' errors `e_i` against the tracker's inverse
/// kinematics, averaged over each [`SHARED_WINDOW_NS`] window, and `m_c` the RMS of those
/// window means (uncentred: a common offset is an error of the pose). What is left of the
/// tracker's noise in a window mean (≈ its σ/10) errs on the wide side.
fn shared_model_error<'a>(
    geometry: &Geometry,
    kin: &Hexapod<f64>,
    poses: impl Iterator<Item = (&'a PoseEstimate<f64>, &'a Pose<f64>)>,
) -> [f64; 6] {
    let mean_home = geometry.home_length_m.iter().sum::<f64>() / 6.0;
    let w: [f64; 6] = core::array::from_fn(|i| geometry.home_length_m[i] / mean_home);
    let ww: f64 = w.iter().map(|x| x * x).sum();
    let (mut window, mut sum, mut count) = (None::<u64>, 0.0, 0_usize);
    let (mut sq, mut windows) = (0.0, 0_usize);
    let mut close = |sum: f64, count: usize| {
        if count >= 10 {
            let m = sum / count as f64;
            sq += m * m;
            windows += 1;
        }
    };
    for (p, tp) in poses {
        let Ok(r) = kin.leg_lengths(tp) else {
            continue;
        };
        let c = (0..6)
            .map(|i| w[i] * (geometry.home_length_m[i] + p.legs[i].position_m - r[i]))
            .sum::<f64>()
            / ww;
        if !c.is_finite() {
            continue;
        }
        let k = p.t_ns / SHARED_WINDOW_NS;
        if window != Some(k) {
            close(sum, count);
            (window, sum, count) = (Some(k), 0.0, 0);
        }
        sum += c;
        count += 1;
    }
    close(sum, count);
    let mc = if windows > 0 {
        (sq / windows as f64).sqrt()
    } else {
        0.0
    };
    w.map(|x| x * mc)
}

/// The smallest `s² ≥ 0` with `eᵀ (c + s² b)⁻¹ e ≤ χ²₃ 95 %` (the distance falls as `s²`
/// grows), found by bracketing and bisection to 10⁻⁶ relative; `∞` when none up to 10¹².
fn scale_needed(
    e: &nalgebra::Vector3<f64>,
    c: &nalgebra::Matrix3<f64>,
    b: &nalgebra::Matrix3<f64>,
) -> f64 {
    let within = |s2: f64| {
        (c + b * s2)
            .try_inverse()
            .is_some_and(|inv| (e.transpose() * inv * e)[0] <= CHI2_3_95)
    };
    if within(0.0) {
        return 0.0;
    }
    let mut hi = 1e-3;
    while !within(hi) {
        hi *= 4.0;
        if hi > 1e12 {
            return f64::INFINITY;
        }
    }
    let mut lo = if hi > 1e-3 { hi / 4.0 } else { 0.0 };
    while hi - lo > 1e-6 * hi {
        let mid = 0.5 * (lo + hi);
        if within(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
}

/// The lockstep filter's setup of each leg from its configuration and encoder latency (s)
/// and the run's geometry.
///
/// # Errors
/// [`Error::LengthMismatch`] unless six configurations are given.
pub fn leg_setups(
    geometry: &Geometry,
    configs: &[(FusionConfig<f64>, f64)],
) -> Result<[LegSetup<f64>; 6]> {
    if configs.len() != 6 {
        return Err(Error::LengthMismatch {
            expected: 6,
            got: configs.len(),
        });
    }
    Ok(core::array::from_fn(|i| LegSetup {
        config: configs[i].0,
        encoder_latency_ns: (configs[i].1.max(0.0) * 1e9).round() as u64,
        home_length_m: geometry.home_length_m[i],
        sensor_offset_m: geometry.sensor_offset_m[i],
    }))
}

/// FK of the encoders alone at each encoder stamp of leg 1: each leg's last valid reading
/// (latency removed from its stamp), from the last pose found. `None` before every leg has
/// read once or where FK fails.
///
/// # Errors
/// [`HexapodRun::validate`]'s and the geometry's.
pub fn encoder_only_poses(
    run: &HexapodRun,
    encoder_latency_s: f64,
) -> Result<Vec<(u64, Option<Pose<f64>>)>> {
    run.validate()?;
    let kin = run.geometry.kinematics()?;
    let fk = FkOptions::default();
    let mut guess = run.geometry.home_pose()?;
    let lat = (encoder_latency_s.max(0.0) * 1e9).round() as u64;
    let mut last: [Option<f64>; 6] = [None; 6];
    let mut idx = [0_usize; 6];
    let stamps = &run.legs[0].encoder.t_ns;
    let mut out = Vec::with_capacity(stamps.len());
    for &t in stamps {
        for (i, leg) in run.legs.iter().enumerate() {
            let e = &leg.encoder;
            while idx[i] < e.len() && e.t_ns[idx[i]] <= t {
                let j = idx[i];
                if e.valid[j] && e.position_m[j].is_finite() {
                    last[i] = Some(run.geometry.home_length_m[i] + e.position_m[j]);
                }
                idx[i] += 1;
            }
        }
        let pose = if last.iter().all(Option::is_some) {
            let l = last.map(|x| x.unwrap_or(0.0));
            kin.forward(&l, &guess, &fk).ok().map(|s| s.pose)
        } else {
            None
        };
        if let Some(p) = pose {
            guess = p;
        }
        out.push((t.saturating_sub(lat), pose));
    }
    Ok(out)
}

/// Tool-point errors of a pose series against the truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToolErrors {
    /// Poses compared.
    pub count: usize,
    /// RMS of the tool-point position error `|p − p_true|`, m.
    pub position_rms_m: f64,
    /// RMS of the orientation error `|log(R R_trueᵀ)|`, rad.
    pub orientation_rms_rad: f64,
    /// Share of the estimates whose position-error Mahalanobis distance `eᵀ Σ⁻¹ e` is within
    /// the χ²₃ 95 % bound 7.81 (NaN when no covariance was given).
    pub within_chi2_95: f64,
}

/// χ²₃ 95 % quantile.
pub const CHI2_3_95: f64 = 7.814_727_903_251_178;

/// A pose series to score: time (ns), pose, and its 6×6 covariance when it has one.
pub type ScoredPose = (u64, Pose<f64>, Option<nalgebra::Matrix6<f64>>);

/// One pose's tool-point error against the truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToolError {
    /// Time, ns.
    pub t_ns: u64,
    /// Tool-point position error `p − p_true`, base frame, m.
    pub position_m: [f64; 3],
    /// Orientation error `log(R R_trueᵀ)`, base frame, rad.
    pub rotation_rad: [f64; 3],
    /// Mahalanobis distance squared `eᵀ Σ⁻¹ e` of the position error (when a covariance was
    /// given and is invertible).
    pub mahalanobis2: Option<f64>,
}

/// Each pose's tool-point error against the run's truth (interpolated), from `skip_s` on.
///
/// # Errors
/// [`Error::NotFound`] without a truth.
pub fn tool_error_series(
    run: &HexapodRun,
    poses: &[ScoredPose],
    skip_s: f64,
) -> Result<Vec<ToolError>> {
    let truth = run.truth.as_ref().ok_or(Error::NotFound {
        what: "the run's true pose",
    })?;
    Ok(tool_error_series_against(
        truth,
        &run.geometry.tool_offset_m,
        poses,
        skip_s,
    ))
}

/// The pose a run's errors are best taken against: its truth (`"truth"`, a simulated run),
/// else its 6-DoF tracker (`"tracker"`, a recorded run); `None` without either.
pub fn error_reference(run: &HexapodRun) -> Option<(&'static str, &PoseStream)> {
    run.truth
        .as_ref()
        .map(|t| ("truth", t))
        .or_else(|| run.tracker.as_ref().map(|t| ("tracker", t)))
}

/// Each pose's tool-point error (tool point `tool_offset_m` in the platform frame) against
/// `reference` (a truth or a tracker's poses, interpolated), from `skip_s` on; poses the
/// reference does not cover are left out.
pub fn tool_error_series_against(
    reference: &PoseStream,
    tool_offset_m: &[f64; 3],
    poses: &[ScoredPose],
    skip_s: f64,
) -> Vec<ToolError> {
    let tcp = *tool_offset_m;
    let skip_ns = (skip_s.max(0.0) * 1e9) as u64;
    let zero = nalgebra::Matrix6::zeros();
    let mut out = Vec::with_capacity(poses.len());
    for (t, pose, cov) in poses {
        if *t < skip_ns {
            continue;
        }
        let Some(tp) = interpolate_pose(reference, *t, TRACKER_MAX_GAP_NS) else {
            continue;
        };
        let (p, s3) = super::fusion::tool_point(pose, cov.as_ref().unwrap_or(&zero), &tcp);
        let (q, _) = super::fusion::tool_point(&tp, &zero, &tcp);
        let e = nalgebra::Vector3::new(p[0] - q[0], p[1] - q[1], p[2] - q[2]);
        let de = pose.error_from(&tp);
        let mahalanobis2 = cov
            .as_ref()
            .and_then(|_| s3.try_inverse())
            .map(|inv| (e.transpose() * inv * e)[0]);
        out.push(ToolError {
            t_ns: *t,
            position_m: [e.x, e.y, e.z],
            rotation_rad: [de[3], de[4], de[5]],
            mahalanobis2,
        });
    }
    out
}

/// Tool-point errors of `poses` (time, pose, optional 6×6 pose covariance) against the run's
/// truth (interpolated), after skipping the first `skip_s` seconds.
///
/// # Errors
/// [`Error::NotFound`] without a truth or without a pose that overlaps it.
pub fn tool_errors(run: &HexapodRun, poses: &[ScoredPose], skip_s: f64) -> Result<ToolErrors> {
    let series = tool_error_series(run, poses, skip_s)?;
    let n = series.len();
    if n == 0 {
        return Err(Error::NotFound {
            what: "a pose that overlaps the truth",
        });
    }
    let sq = |v: &[f64; 3]| v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
    let sp: f64 = series.iter().map(|e| sq(&e.position_m)).sum();
    let so: f64 = series.iter().map(|e| sq(&e.rotation_rad)).sum();
    let with_cov = poses.iter().any(|p| p.2.is_some());
    let inside = series
        .iter()
        .filter(|e| e.mahalanobis2.is_some_and(|d| d <= CHI2_3_95))
        .count();
    Ok(ToolErrors {
        count: n,
        position_rms_m: (sp / n as f64).sqrt(),
        orientation_rms_rad: (so / n as f64).sqrt(),
        within_chi2_95: if with_cov {
            inside as f64 / n as f64
        } else {
            f64::NAN
        },
    })
}
