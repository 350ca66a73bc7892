//! [`read_ros2`]: a ROS 2 bag (one `.mcap` file or a `ros2 bag record` directory) read into the
//! core's run model through a [`Ros2Mapping`].

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use strut_kf::strut::run::{AccelStream, PositionStream, Run};

use super::bag::recording_files;
use super::mapping::{PositionMapping, Ros2Mapping, Stamping};
use super::msgdef;
use super::msgs::{self, Float64, Float64MultiArray, Imu, JointState, MsgType};
use crate::error::IoError;
use crate::read::{ChannelInfo, Raw, RawReader, ReadOptions};

/// The schema encoding of ROS 2 message definitions.
pub const ROS2_SCHEMA_ENCODING: &str = "ros2msg";
/// The message encoding of ROS 2 messages.
pub const ROS2_MESSAGE_ENCODING: &str = "cdr";

/// Options of [`read_ros2`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub struct Ros2Options {
    /// A stamp that goes backwards on a stream is an error ([`IoError::TimeWentBack`]) instead
    /// of a dropped, counted sample.
    pub strict: bool,
    /// Return the intact part of a truncated file (the cut in [`Ros2Run::truncated`]; files
    /// of the bag after it are not read).
    pub allow_truncated: bool,
}

/// The streams of a run, in [`Ros2Report`]'s arrays.
pub const STREAM_NAMES: [&str; 3] = ["accelerometer", "encoder", "reference"];

/// What reading a bag found besides the run.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
#[non_exhaustive]
pub struct Ros2Report {
    /// The MCAP files read, in order.
    pub files: Vec<PathBuf>,
    /// Messages used per stream (accelerometer, encoder, reference).
    pub messages: [u64; 3],
    /// Samples dropped because their stamp was earlier than the stream's previous one (as the
    /// core's driver drops out-of-order events).
    pub backwards: [u64; 3],
    /// Samples kept but marked invalid (NaN or infinite values).
    pub non_finite: [u64; 3],
    /// `JointState` messages of the encoder / reference topic without the joint (skipped: a
    /// topic shared by several publishers carries other joints in some messages).
    pub without_joint: [u64; 3],
    /// The stamp subtracted from every sample, ns since the epoch (the run clock starts at the
    /// earliest sample).
    pub time_origin_ns: u64,
}

impl Ros2Report {
    /// One line a stream with dropped or invalid samples, for a command to print.
    pub fn notes(&self) -> Vec<String> {
        let mut out = Vec::new();
        for (k, name) in STREAM_NAMES.iter().enumerate() {
            if self.backwards[k] > 0 {
                out.push(format!(
                    "{} {name} samples dropped: their stamp went backwards (out of order; --strict makes this an error)",
                    self.backwards[k]
                ));
            }
            if self.non_finite[k] > 0 {
                out.push(format!(
                    "{} {name} samples are NaN or infinite (kept, marked invalid)",
                    self.non_finite[k]
                ));
            }
            if self.without_joint[k] > 0 {
                out.push(format!(
                    "{} {name} messages did not carry the joint (skipped)",
                    self.without_joint[k]
                ));
            }
        }
        out
    }
}

/// A bag read as a run.
#[derive(Debug)]
#[non_exhaustive]
pub struct Ros2Run {
    /// The run (time from [`Ros2Report::time_origin_ns`]).
    pub run: Run,
    /// What the reading found.
    pub report: Ros2Report,
    /// With [`Ros2Options::allow_truncated`]: the cut that ended reading.
    pub truncated: Option<IoError>,
}

/// A channel checked against the mapping: its type and the streams it feeds (accelerometer,
/// encoder, reference; one topic may feed the encoder and the reference with two joints).
struct Plan {
    ty: MsgType,
    roles: [bool; 3],
    /// Last index of the joint of each position role in `name[]`.
    joint_at: [Option<usize>; 3],
}

struct Streams {
    t: [Vec<u64>; 3],
    v: [Vec<f64>; 3],
    ok: [Vec<bool>; 3],
}

fn decode_err(path: &Path, chan: &ChannelInfo, sequence: u32, log_time: u64, d: String) -> IoError {
    IoError::Decode {
        path: path.to_path_buf(),
        topic: chan.topic.clone(),
        sequence,
        log_time,
        detail: d,
    }
}

fn position_mappings(m: &Ros2Mapping) -> [Option<&PositionMapping>; 3] {
    [None, Some(&m.encoder), m.reference.as_ref()]
}

/// Checks a channel that the mapping names against what its role needs.
fn plan(path: &Path, m: &Ros2Mapping, chan: &ChannelInfo) -> Result<Option<Plan>, IoError> {
    let mut roles = [chan.topic == m.accel.topic, false, false];
    for (k, p) in position_mappings(m).iter().enumerate() {
        if p.is_some_and(|p| p.topic == chan.topic) {
            roles[k] = true;
        }
    }
    if !roles.contains(&true) {
        return Ok(None);
    }
    let schema_err = |detail: String| IoError::Schema {
        path: path.to_path_buf(),
        topic: chan.topic.clone(),
        detail,
    };
    let found = MsgType::from_name(&chan.schema_name);
    for k in (0..3).filter(|&k| roles[k]) {
        let ok = if k == 0 {
            found == Some(MsgType::Imu)
        } else {
            matches!(
                found,
                Some(MsgType::JointState | MsgType::Float64 | MsgType::Float64MultiArray)
            )
        };
        if !ok {
            let wanted = if k == 0 {
                format!("{} (the accelerometer)", MsgType::Imu.name())
            } else {
                format!(
                    "{}, {} or {} (the {})",
                    MsgType::JointState.name(),
                    MsgType::Float64.name(),
                    MsgType::Float64MultiArray.name(),
                    STREAM_NAMES[k]
                )
            };
            return Err(schema_err(format!(
                "the message type is {:?}, the decoder expects {wanted}",
                chan.schema_name
            )));
        }
    }
    let ty = found.unwrap_or(MsgType::Imu);
    if chan.message_encoding != ROS2_MESSAGE_ENCODING {
        return Err(schema_err(format!(
            "message encoding is {:?}, the decoder expects {ROS2_MESSAGE_ENCODING:?}",
            chan.message_encoding
        )));
    }
    if chan.schema_encoding != ROS2_SCHEMA_ENCODING {
        return Err(schema_err(format!(
            "schema encoding is {:?}, the decoder expects {ROS2_SCHEMA_ENCODING:?}",
            chan.schema_encoding
        )));
    }
    let text = String::from_utf8_lossy(&chan.schema_data);
    msgdef::check(ty, &text).map_err(|d| schema_err(format!("{}: {d}", chan.schema_name)))?;
    for k in (1..3).filter(|&k| roles[k]) {
        let Some(p) = position_mappings(m)[k] else {
            continue;
        };
        let what = STREAM_NAMES[k];
        match ty {
            MsgType::JointState if p.joint.is_none() => {
                return Err(schema_err(format!(
                    "{} carries named joints: name the {what}'s joint (--joint / \"joint\")",
                    ty.name()
                )));
            }
            MsgType::Float64 | MsgType::Float64MultiArray if p.joint.is_some() => {
                return Err(schema_err(format!(
                    "a joint is named for the {what}, but {} has no joints",
                    ty.name()
                )));
            }
            MsgType::JointState | MsgType::Float64 if p.index.is_some() => {
                return Err(schema_err(format!(
                    "an element index is given for the {what}, but only {} has elements",
                    MsgType::Float64MultiArray.name()
                )));
            }
            _ => {}
        }
    }
    Ok(Some(Plan {
        ty,
        roles,
        joint_at: [None; 3],
    }))
}

/// Topics of a bag as `topic (type)`, for an error.
fn topic_list(seen: &[Arc<ChannelInfo>]) -> String {
    if seen.is_empty() {
        return "no topics".to_owned();
    }
    seen.iter()
        .map(|c| format!("{} ({})", c.topic, c.schema_name))
        .collect::<Vec<_>>()
        .join(", ")
}

struct Reading<'a> {
    m: &'a Ros2Mapping,
    opts: Ros2Options,
    plans: HashMap<usize, Option<Plan>>,
    s: Streams,
    rep: Ros2Report,
    /// Joint names seen on each position stream's topic (for the error when the joint is
    /// never there).
    joints_seen: [Vec<String>; 3],
    seen_topics: Vec<Arc<ChannelInfo>>,
}

impl Reading<'_> {
    fn push(
        &mut self,
        k: usize,
        t: u64,
        value: f64,
        at: (&Path, &ChannelInfo, u32),
    ) -> Result<(), IoError> {
        if let Some(&prev) = self.s.t[k].last()
            && t < prev
        {
            if self.opts.strict {
                return Err(IoError::TimeWentBack {
                    path: at.0.to_path_buf(),
                    topic: at.1.topic.clone(),
                    sequence: at.2,
                    previous_ns: prev,
                    t_ns: t,
                });
            }
            self.rep.backwards[k] += 1;
            return Ok(());
        }
        let ok = value.is_finite();
        if !ok {
            self.rep.non_finite[k] += 1;
        }
        self.rep.messages[k] += 1;
        self.s.t[k].push(t);
        self.s.v[k].push(value);
        self.s.ok[k].push(ok);
        Ok(())
    }

    fn stamp(
        &self,
        header: Option<&msgs::Header>,
        log_time: u64,
        at: (&Path, &ChannelInfo, u32),
    ) -> Result<u64, IoError> {
        match (self.m.stamp, header) {
            (Stamping::Header, Some(h)) => h.stamp.to_ns().ok_or_else(|| {
                decode_err(
                    at.0,
                    at.1,
                    at.2,
                    log_time,
                    format!(
                        "header stamp {{sec: {}, nanosec: {}}} is before the epoch or not a time",
                        h.stamp.sec, h.stamp.nanosec
                    ),
                )
            }),
            _ => Ok(log_time),
        }
    }

    /// One message of a mapped channel.
    fn message(
        &mut self,
        path: &Path,
        chan: &Arc<ChannelInfo>,
        sequence: u32,
        log_time: u64,
        data: &[u8],
    ) -> Result<(), IoError> {
        let key = Arc::as_ptr(chan).addr();
        if !self.plans.contains_key(&key) {
            let p = plan(path, self.m, chan)?;
            self.plans.insert(key, p);
        }
        let Some(plan) = self.plans.get(&key).and_then(Option::as_ref) else {
            return Ok(());
        };
        let (ty, roles) = (plan.ty, plan.roles);
        let at = (path, &**chan, sequence);
        let derr = |d: String| decode_err(path, chan, sequence, log_time, d);
        match ty {
            MsgType::Imu => {
                let msg: Imu = msgs::decode(data).map_err(derr)?;
                let t = self.stamp(Some(&msg.header), log_time, at)?;
                let la = msg.linear_acceleration;
                let a = self.m.accel.axis.project(la.x, la.y, la.z);
                self.push(0, t, a, at)?;
            }
            MsgType::JointState => {
                let msg: JointState = msgs::decode(data).map_err(derr)?;
                let t = self.stamp(Some(&msg.header), log_time, at)?;
                for k in (1..3).filter(|&k| roles[k]) {
                    let Some(p) = position_mappings(self.m)[k] else {
                        continue;
                    };
                    let joint = p.joint.as_deref().unwrap_or_default();
                    let cached = self.plans.get(&key).and_then(|p| p.as_ref()?.joint_at[k]);
                    let i = match cached {
                        Some(i) if msg.name.get(i).is_some_and(|n| n.0 == joint) => Some(i),
                        _ => msg.name.iter().position(|n| n.0 == joint),
                    };
                    let Some(i) = i else {
                        self.rep.without_joint[k] += 1;
                        for n in &msg.name {
                            if !self.joints_seen[k].contains(&n.0) {
                                self.joints_seen[k].push(n.0.clone());
                            }
                        }
                        continue;
                    };
                    if let Some(Some(plan)) = self.plans.get_mut(&key) {
                        plan.joint_at[k] = Some(i);
                    }
                    let Some(&raw) = msg.position.get(i) else {
                        return Err(derr(format!(
                            "joint {joint:?} is name[{i}] but position[] has {} values",
                            msg.position.len()
                        )));
                    };
                    self.push(k, t, raw * p.scale_m_per_unit, at)?;
                }
            }
            MsgType::Float64 | MsgType::Float64MultiArray => {
                let (one, array);
                let values: &[f64] = if ty == MsgType::Float64 {
                    one = [msgs::decode::<Float64>(data).map_err(derr)?.data];
                    &one
                } else {
                    array = msgs::decode::<Float64MultiArray>(data).map_err(derr)?;
                    let off = array.layout.data_offset as usize;
                    array.data.get(off..).unwrap_or_default()
                };
                let t = self.stamp(None, log_time, at)?;
                for k in (1..3).filter(|&k| roles[k]) {
                    let Some(p) = position_mappings(self.m)[k] else {
                        continue;
                    };
                    let i = p.index.unwrap_or(0);
                    let Some(&raw) = values.get(i) else {
                        return Err(derr(format!(
                            "element {i} asked for the {}, the message has {} (after data_offset)",
                            STREAM_NAMES[k],
                            values.len()
                        )));
                    };
                    self.push(k, t, raw * p.scale_m_per_unit, at)?;
                }
            }
        }
        Ok(())
    }

    /// Reads one file; `Ok(Some(cut))` when it was truncated and that was allowed.
    fn file(&mut self, path: &Path) -> Result<Option<IoError>, IoError> {
        let ropts = ReadOptions {
            allow_truncated: self.opts.allow_truncated,
            ..ReadOptions::default()
        };
        let mut raw = RawReader::open_foreign(path, &ropts)?;
        let mut buf = Vec::with_capacity(1024);
        let mut cut = None;
        while let Some(r) = raw.next(&mut buf) {
            let (chan, sequence, log_time) = match r {
                Ok(Raw::Message {
                    chan,
                    sequence,
                    log_time,
                }) => (chan, sequence, log_time),
                Ok(_) => continue,
                Err(e @ IoError::Truncated { .. }) if self.opts.allow_truncated => {
                    cut = Some(e);
                    break;
                }
                Err(e) => return Err(e),
            };
            self.message(path, &chan, sequence, log_time, &buf)?;
        }
        for c in &raw.seen {
            if !self.seen_topics.iter().any(|s| s.topic == c.topic) {
                self.seen_topics.push(Arc::clone(c));
            }
        }
        Ok(cut)
    }
}

/// Reads the bag at `path` (an `.mcap` file, or a `ros2 bag record` directory with its
/// `metadata.yaml`) as one strut's run, as `mapping` says (`docs/ros2.md`).
///
/// Each mapped channel's schema record is checked against the type the decoder expects (name,
/// encodings and field list); a mismatch names both. A topic the bag lacks, or a joint no
/// message carries, is an error that lists what the bag has. Stamps that go backwards on a
/// stream drop the sample and are counted ([`Ros2Report::backwards`]), or fail with
/// [`Ros2Options::strict`]. The run clock starts at the earliest sample
/// ([`Ros2Report::time_origin_ns`]).
pub fn read_ros2(
    path: &Path,
    mapping: &Ros2Mapping,
    opts: &Ros2Options,
) -> Result<Ros2Run, IoError> {
    mapping.validate().map_err(|detail| IoError::Ros2 {
        path: path.to_path_buf(),
        detail: format!("ROS 2 mapping: {detail}"),
    })?;
    let files = recording_files(path)?;
    let mut r = Reading {
        m: mapping,
        opts: *opts,
        plans: HashMap::new(),
        s: Streams {
            t: Default::default(),
            v: Default::default(),
            ok: Default::default(),
        },
        rep: Ros2Report {
            files: files.clone(),
            ..Ros2Report::default()
        },
        joints_seen: Default::default(),
        seen_topics: Vec::new(),
    };
    let mut truncated = None;
    for f in &files {
        r.plans.clear();
        if let Some(cut) = r.file(f)? {
            truncated = Some(cut);
            break;
        }
    }
    // Every mapped topic must be in the bag; every named joint on its topic.
    let mut wanted = vec![("accelerometer", &mapping.accel.topic, None)];
    for (k, p) in position_mappings(mapping).iter().enumerate() {
        if let Some(p) = p {
            wanted.push((STREAM_NAMES[k], &p.topic, p.joint.as_ref().map(|j| (k, j))));
        }
    }
    for (what, topic, joint) in wanted {
        if !r.seen_topics.iter().any(|c| &c.topic == topic) {
            return Err(IoError::Ros2 {
                path: path.to_path_buf(),
                detail: format!(
                    "the {what} topic {topic} is not in the bag; it has: {}",
                    topic_list(&r.seen_topics)
                ),
            });
        }
        if let Some((k, j)) = joint
            && r.s.t[k].is_empty()
            && r.rep.without_joint[k] > 0
        {
            return Err(IoError::Ros2 {
                path: path.to_path_buf(),
                detail: format!(
                    "topic {topic}: no message has the {what} joint {j:?}; the joints present: {}",
                    r.joints_seen[k].join(", ")
                ),
            });
        }
    }
    Ok(assemble(path, mapping, r.s, r.rep, truncated))
}

fn assemble(
    path: &Path,
    m: &Ros2Mapping,
    s: Streams,
    mut rep: Ros2Report,
    truncated: Option<IoError>,
) -> Ros2Run {
    let origin =
        s.t.iter()
            .filter_map(|t| t.first().copied())
            .min()
            .unwrap_or(0);
    rep.time_origin_ns = origin;
    let Streams { t, v, ok } = s;
    let [ta, te, tr] = t.map(|mut t| {
        for x in &mut t {
            *x -= origin;
        }
        t
    });
    let [va, ve, vr] = v;
    let [oa, oe, or] = ok;
    let pos = |t_ns, position_m, valid| PositionStream {
        t_ns,
        position_m,
        count: None,
        valid,
    };
    let mut metadata = vec![
        ("ros2.source".to_owned(), path.display().to_string()),
        ("ros2.stamp".to_owned(), m.stamp.to_string()),
        ("ros2.time_origin_ns".to_owned(), origin.to_string()),
        ("ros2.accel_topic".to_owned(), m.accel.topic.clone()),
        ("ros2.accel_axis".to_owned(), m.accel.axis.to_string()),
    ];
    for (name, p) in [
        ("encoder", Some(&m.encoder)),
        ("reference", m.reference.as_ref()),
    ] {
        let Some(p) = p else { continue };
        metadata.push((format!("ros2.{name}_topic"), p.topic.clone()));
        if let Some(j) = &p.joint {
            metadata.push((format!("ros2.{name}_joint"), j.clone()));
        }
        if let Some(i) = p.index {
            metadata.push((format!("ros2.{name}_index"), i.to_string()));
        }
        metadata.push((
            format!("ros2.{name}_scale_m_per_unit"),
            format!("{:?}", p.scale_m_per_unit),
        ));
    }
    for (k, name) in ["accel", "encoder", "reference"].iter().enumerate() {
        if rep.backwards[k] > 0 {
            metadata.push((
                format!("ros2.{name}_backwards_dropped"),
                rep.backwards[k].to_string(),
            ));
        }
    }
    let run = Run {
        strut: m.strut.clone(),
        accel: AccelStream {
            t_ns: ta,
            accel_mps2: va,
            cross_y_mps2: None,
            cross_z_mps2: None,
            temperature_c: None,
            valid: oa,
        },
        encoder: pos(te, ve, oe),
        reference: m.reference.as_ref().map(|_| pos(tr, vr, or)),
        truth: None,
        metadata,
    };
    Ros2Run {
        run,
        report: rep,
        truncated,
    }
}

/// Whether the MCAP file at `path` looks like a ROS 2 recording: its first channels use CDR
/// messages or `ros2msg` schemas (read up to the first message).
pub fn is_ros2_file(path: &Path) -> bool {
    let Ok(mut raw) = RawReader::open_foreign(path, &ReadOptions::allow_truncated()) else {
        return false;
    };
    let mut buf = Vec::new();
    while let Some(Ok(r)) = raw.next(&mut buf) {
        if matches!(r, Raw::Message { .. }) {
            break;
        }
    }
    raw.seen.iter().any(|c| {
        c.message_encoding == ROS2_MESSAGE_ENCODING || c.schema_encoding == ROS2_SCHEMA_ENCODING
    })
}
