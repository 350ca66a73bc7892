//! [`read_ros2`]: a ROS 2 bag (one `.mcap` file or a `ros2 bag record` directory) read into the
//! core's run model through a [`Ros2Mapping`].

use std::path::{Path, PathBuf};
use std::sync::Arc;

use strut_kf::strut::run::{AccelStream, PositionStream, Run};

use super::mapping::{PositionMapping, Ros2Mapping};
use super::msgdef;
use super::msgs::MsgType;
use super::stream::{BagDecoder, Decoded};
use crate::error::IoError;
use crate::read::{ChannelInfo, Produce, Raw, RawReader, ReadOptions};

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
    /// Where the samples dropped for a backwards stamp were, in the run's terms.
    pub dropped: DroppedAt,
}

/// Where a bag's reader dropped samples because their stamp went backwards, in the terms of
/// the run read (the samples kept): the estimates a fuse of the run flags out of order, as the
/// streaming fuse does ([`crate::Event::OutOfOrder`]).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
#[non_exhaustive]
pub struct DroppedAt {
    /// For each accelerometer sample dropped, the index of the accelerometer sample kept after
    /// it (the run's length when none was).
    pub accel_before: Vec<usize>,
    /// For each encoder fix dropped, the run time of the fix kept before it, ns.
    pub encoder_after_ns: Vec<u64>,
}

/// A channel checked against the mapping: its type and the streams it feeds (accelerometer,
/// encoder, reference; one topic may feed the encoder and the reference with two joints).
pub(super) struct Plan {
    pub ty: MsgType,
    pub roles: [bool; 3],
    /// Last index of the joint of each position role in `name[]`.
    pub joint_at: [Option<usize>; 3],
}

struct Streams {
    t: [Vec<u64>; 3],
    v: [Vec<f64>; 3],
    ok: [Vec<bool>; 3],
    /// [`DroppedAt`], the encoder's stamps absolute.
    dropped: DroppedAt,
}

pub(super) fn decode_err(
    path: &Path,
    chan: &ChannelInfo,
    sequence: u32,
    log_time: u64,
    d: String,
) -> IoError {
    IoError::Decode {
        path: path.to_path_buf(),
        topic: chan.topic.clone(),
        sequence,
        log_time,
        detail: d,
    }
}

pub(super) fn position_mappings(m: &Ros2Mapping) -> [Option<&PositionMapping>; 3] {
    [None, Some(&m.encoder), m.reference.as_ref()]
}

/// Checks a channel that the mapping names against what its role needs.
pub(super) fn plan(
    path: &Path,
    m: &Ros2Mapping,
    chan: &ChannelInfo,
) -> Result<Option<Plan>, IoError> {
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
pub(super) fn topic_list(seen: &[Arc<ChannelInfo>]) -> String {
    if seen.is_empty() {
        return "no topics".to_owned();
    }
    seen.iter()
        .map(|c| format!("{} ({})", c.topic, c.schema_name))
        .collect::<Vec<_>>()
        .join(", ")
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
    read_bag(path, mapping, *opts, None)
}

/// [`read_ros2`], or with `window_ns` only the samples before the first accelerometer sample's
/// stamp plus `window_ns` (read until every stream is past it: memory grows with the window,
/// not with the bag).
pub(crate) fn read_bag(
    path: &Path,
    mapping: &Ros2Mapping,
    opts: Ros2Options,
    window_ns: Option<u64>,
) -> Result<Ros2Run, IoError> {
    let mut dec = BagDecoder::open(path, mapping, opts)?;
    let mut s = Streams {
        t: Default::default(),
        v: Default::default(),
        ok: Default::default(),
        dropped: DroppedAt::default(),
    };
    let mut finished = [false, false, mapping.reference.is_none()];
    let mut out = Vec::new();
    let end = loop {
        dec.produce(&mut out);
        let mut end = None;
        for d in out.drain(..) {
            match d {
                Decoded::Sample {
                    k,
                    t_ns,
                    value,
                    valid,
                } => {
                    s.t[k].push(t_ns);
                    s.v[k].push(value);
                    s.ok[k].push(valid);
                }
                // The run holds the samples kept; where the others were is kept aside.
                Decoded::Dropped { k: 0, .. } => s.dropped.accel_before.push(s.t[0].len()),
                Decoded::Dropped { k: 1, t_ns } => s.dropped.encoder_after_ns.push(t_ns),
                Decoded::Dropped { .. } => {}
                Decoded::Finished(k) => finished[k] = true,
                Decoded::Done(e) => end = Some(*e),
            }
        }
        if let Some(e) = end {
            break Some(e);
        }
        let cut = window_ns.and_then(|w| Some(s.t[0].first()?.saturating_add(w)));
        if let Some(cut) = cut
            && (0..3).all(|k| finished[k] || s.t[k].last().is_some_and(|&t| t >= cut))
        {
            for k in 0..3 {
                let n = s.t[k].partition_point(|&t| t < cut);
                s.t[k].truncate(n);
                s.v[k].truncate(n);
                s.ok[k].truncate(n);
            }
            let n = s.t[0].len();
            s.dropped.accel_before.retain(|&i| i < n);
            s.dropped.encoder_after_ns.retain(|&t| t < cut);
            break None;
        }
    };
    let (report, cut) = match end {
        Some(end) => {
            if let Some(e) = end.error {
                return Err(e);
            }
            (end.report, end.cut)
        }
        None => (dec.report().clone(), None),
    };
    Ok(assemble(path, mapping, s, report, cut))
}

/// The run metadata of a bag read through `m` (`ros2.*`), without the time origin (inserted at
/// index 2 once known) and the counts.
pub(super) fn mapping_metadata(path: &Path, m: &Ros2Mapping) -> Vec<(String, String)> {
    let mut metadata = vec![
        ("ros2.source".to_owned(), path.display().to_string()),
        ("ros2.stamp".to_owned(), m.stamp.to_string()),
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
    metadata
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
    let Streams {
        t,
        v,
        ok,
        mut dropped,
    } = s;
    for t in &mut dropped.encoder_after_ns {
        *t = t.saturating_sub(origin);
    }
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
    let mut metadata = mapping_metadata(path, m);
    metadata.insert(2, ("ros2.time_origin_ns".to_owned(), origin.to_string()));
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
        dropped,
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
