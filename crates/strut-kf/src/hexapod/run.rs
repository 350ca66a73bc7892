//! A recorded (or simulated) run of a hexapod: six leg runs, the geometry, the 6-DoF tracker
//! and, for a simulation, the true pose. The twin (`strut-sim`) fills it, `strut-io` writes
//! and reads it, and [`fuse_run`] fuses it with [`HexapodFusion`].

use alloc::format;
use alloc::string::{String, ToString};
use alloc::vec::Vec;

use super::fusion::{HexapodFusion, LegSetup, PoseEstimate};
use super::{Hexapod, Pose};
use crate::error::{Error, Result};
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
        s.push_str(&format!("{x:?}"));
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

/// One time-ordered event of the six legs.
enum Event {
    Accel(usize),
    Encoder(usize, usize),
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
    let mut next_enc = [0_usize; 6];
    let mut events = Vec::new();
    for k in 0..=t_accel.len() {
        let t_a = t_accel.get(k).copied().unwrap_or(u64::MAX);
        loop {
            let mut best: Option<(u64, usize)> = None;
            for (i, leg) in run.legs.iter().enumerate() {
                if let Some(&t) = leg.encoder.t_ns.get(next_enc[i]) {
                    if t <= t_a && best.is_none_or(|(tb, _)| t < tb) {
                        best = Some((t, i));
                    }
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
