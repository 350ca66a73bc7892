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
    let k = stream.t_ns.partition_point(|t| *t <= t_ns);
    if k == 0 {
        return None;
    }
    let p0 = stream.pose(k - 1)?;
    let t0 = stream.t_ns[k - 1];
    if t0 == t_ns {
        return Some(p0);
    }
    let t1 = *stream.t_ns.get(k)?;
    if t1.checked_sub(t0)? > max_gap_ns {
        return None;
    }
    let p1 = stream.pose(k)?;
    let w = (t_ns - t0) as f64 / (t1 - t0) as f64;
    Some(p0.retract(&p1.error_from(&p0).map(|x| x * w)))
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

/// Each leg calibrated like a strut ([`calibration::calibrate`]) on its tracker-compensated run
/// ([`tracker_compensated_legs`]) against its tracker-derived reference.
///
/// # Errors
/// [`tracker_compensated_legs`]'s and [`calibration::calibrate`]'s.
pub fn calibrate_legs(
    run: &HexapodRun,
    opts: &calibration::CalibrateOptions,
) -> Result<Vec<calibration::Calibration>> {
    tracker_compensated_legs(run)?
        .iter()
        .map(|leg| calibration::calibrate(leg, opts))
        .collect()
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
