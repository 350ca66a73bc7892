//! A bag streamed: [`BagDecoder`] decodes the mapped topics file after file (in the order of
//! the bag's `metadata.yaml`), and [`Ros2Events`] merges its three streams in time order with
//! bounded memory, as [`crate::StrutEvents`] merges a strut run file's. The decoder runs on
//! the reading thread of `crate::read::feed` (the native reader's) when asked to.

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use super::bag::recording_files;
use super::mapping::Ros2Mapping;
use super::msgs::{self, Float64, Float64MultiArray, JointState, MsgType};
use super::reader::{
    Plan, Ros2Options, Ros2Report, STREAM_NAMES, decode_err, mapping_metadata, plan,
    position_mappings, topic_list,
};
use crate::Event;
use crate::error::IoError;
use crate::read::{Batches, ChannelInfo, Produce, Raw, RawReader, ReadOptions, spawn};
use crate::schema::{AccelSample, EncoderSample, ReferenceSample, TopicKind};

/// What the decoder hands over, in file order.
pub(super) enum Decoded {
    /// A sample of stream `k` (accelerometer, encoder, reference) at its absolute stamp.
    Sample {
        k: usize,
        t_ns: u64,
        value: f64,
        valid: bool,
    },
    /// A sample of stream `k` dropped because its stamp went back; `t_ns` is the stamp of the
    /// last sample kept on the stream (the drop's place in the merged order).
    Dropped { k: usize, t_ns: u64 },
    /// No message of stream `k` is left in the bag (known from the files' summaries).
    Finished(usize),
    /// The end of the bag, or what stopped the reading.
    Done(Box<Ending>),
}

/// How the reading ended.
pub(super) struct Ending {
    /// The counts (its `time_origin_ns` is the merge's to set).
    pub report: Ros2Report,
    /// With [`Ros2Options::allow_truncated`]: the cut that ended the reading.
    pub cut: Option<IoError>,
    /// What stopped the reading.
    pub error: Option<IoError>,
    /// `error` is about the mapping (a topic's type or schema, a topic or joint the bag
    /// lacks): no sample of the bag is to be used.
    pub fatal: bool,
}

/// Decodes the mapped topics of a bag, file after file; one message at a time.
pub(super) struct BagDecoder {
    m: Ros2Mapping,
    opts: Ros2Options,
    path: PathBuf,
    files: std::vec::IntoIter<PathBuf>,
    raw: Option<RawReader>,
    buf: Vec<u8>,
    /// Each channel of the current file (by its `ChannelInfo`'s address; a bag has a few, a
    /// scan is cheaper than hashing every message's key).
    chans: Vec<(usize, Chan)>,
    /// The file being read.
    cur: Arc<Path>,
    /// Absolute stamp of the last sample kept on each stream.
    last: [Option<u64>; 3],
    /// Messages still to come per mapped topic, when every file has a summary.
    remaining: Option<Vec<(String, u64)>>,
    finished: [bool; 3],
    /// `Finished` of the streams without a message are sent first.
    started: bool,
    rep: Ros2Report,
    joints_seen: [Vec<String>; 3],
    seen_topics: Vec<Arc<ChannelInfo>>,
    cut: Option<IoError>,
    done: bool,
}

/// What stopped the decoding, and whether it is about the mapping (no sample is used then).
type Fail = Box<(IoError, bool)>;

// Boxed: it keeps the decoder's `Result`s small (`clippy::result_large_err`).
#[allow(clippy::unnecessary_box_returns)]
fn fail(e: IoError) -> Fail {
    Box::new((e, false))
}

#[allow(clippy::unnecessary_box_returns)]
fn fatal(e: IoError) -> Fail {
    Box::new((e, true))
}

/// A channel of the file being read: its plan (`None`: not mapped) and its entry in the
/// message counts.
struct Chan {
    plan: Option<Plan>,
    rem: Option<usize>,
}

impl BagDecoder {
    /// Opens the bag at `path`: its files, and from their summaries (when every file has one)
    /// the message counts of the mapped topics; a mapped topic none of the summaries has, or
    /// a mapped channel of the wrong type or schema, is an error before anything is read.
    pub(super) fn open(
        path: &Path,
        m: &Ros2Mapping,
        opts: Ros2Options,
    ) -> Result<BagDecoder, IoError> {
        m.validate().map_err(|detail| IoError::Ros2 {
            path: path.to_path_buf(),
            detail: format!("ROS 2 mapping: {detail}"),
        })?;
        let files = recording_files(path)?;
        let mut d = BagDecoder {
            m: m.clone(),
            opts,
            path: path.to_path_buf(),
            files: files.clone().into_iter(),
            raw: None,
            buf: Vec::with_capacity(1024),
            chans: Vec::new(),
            cur: Arc::from(Path::new("")),
            last: [None; 3],
            remaining: None,
            finished: [false, false, m.reference.is_none()],
            started: false,
            rep: Ros2Report {
                files: files.clone(),
                ..Ros2Report::default()
            },
            joints_seen: Default::default(),
            seen_topics: Vec::new(),
            cut: None,
            done: false,
        };
        let mut remaining: Vec<(String, u64)> = Vec::new();
        let mut channels: Vec<Arc<ChannelInfo>> = Vec::new();
        for f in &files {
            let Some((chans, counts)) = summary_counts(f) else {
                return Ok(d);
            };
            for (id, info) in chans {
                let info = Arc::new(info);
                if plan(f, m, &info)?.is_some() {
                    let n = counts.get(&id).copied().unwrap_or(0);
                    match remaining.iter_mut().find(|(t, _)| *t == info.topic) {
                        Some((_, c)) => *c += n,
                        None => remaining.push((info.topic.clone(), n)),
                    }
                }
                if !channels.iter().any(|c| c.topic == info.topic) {
                    channels.push(info);
                }
            }
        }
        for (what, topic) in d.wanted_topics() {
            if !channels.iter().any(|c| c.topic == topic) {
                return Err(missing_topic(path, what, &topic, &channels));
            }
        }
        d.remaining = Some(remaining);
        Ok(d)
    }

    /// The counts so far.
    pub(super) fn report(&self) -> &Ros2Report {
        &self.rep
    }

    /// The mapped topics: `(stream, topic)`.
    fn wanted_topics(&self) -> Vec<(&'static str, String)> {
        let mut out = vec![(STREAM_NAMES[0], self.m.accel.topic.clone())];
        for (k, p) in position_mappings(&self.m).iter().enumerate() {
            if let Some(p) = p {
                out.push((STREAM_NAMES[k], p.topic.clone()));
            }
        }
        out
    }

    /// Whether every message of stream `k` has been read (from the summaries' counts).
    fn all_read(&self, k: usize) -> bool {
        let Some(rem) = &self.remaining else {
            return false;
        };
        let topic = match k {
            0 => Some(&self.m.accel.topic),
            1 => Some(&self.m.encoder.topic),
            _ => self.m.reference.as_ref().map(|r| &r.topic),
        };
        topic.is_none_or(|t| rem.iter().all(|(r, n)| r != t || *n == 0))
    }

    /// Marks the streams whose messages have all been read, checking that a named joint was in
    /// one of them.
    fn mark_finished(&mut self, out: &mut Vec<Decoded>) -> Result<(), Fail> {
        for k in 0..3 {
            if self.finished[k] || !self.all_read(k) {
                continue;
            }
            self.missing_joint(k)?;
            self.finished[k] = true;
            out.push(Decoded::Finished(k));
        }
        Ok(())
    }

    /// The error of a named joint that no message of its topic carried.
    fn missing_joint(&self, k: usize) -> Result<(), Fail> {
        let Some(p) = position_mappings(&self.m)[k] else {
            return Ok(());
        };
        match &p.joint {
            Some(j) if self.rep.messages[k] == 0 && self.rep.without_joint[k] > 0 => {
                Err(fatal(IoError::Ros2 {
                    path: self.path.clone(),
                    detail: format!(
                        "topic {}: no message has the {} joint {j:?}; the joints present: {}",
                        p.topic,
                        STREAM_NAMES[k],
                        self.joints_seen[k].join(", ")
                    ),
                }))
            }
            _ => Ok(()),
        }
    }

    fn push(
        &mut self,
        out: &mut Vec<Decoded>,
        k: usize,
        t_ns: u64,
        value: f64,
        at: (&Path, &ChannelInfo, u32),
    ) -> Result<usize, Fail> {
        if let Some(prev) = self.last[k]
            && t_ns < prev
        {
            if self.opts.strict {
                return Err(fail(IoError::TimeWentBack {
                    path: at.0.to_path_buf(),
                    topic: at.1.topic.clone(),
                    sequence: at.2,
                    previous_ns: prev,
                    t_ns,
                }));
            }
            self.rep.backwards[k] += 1;
            out.push(Decoded::Dropped { k, t_ns: prev });
            return Ok(0);
        }
        let valid = value.is_finite();
        if !valid {
            self.rep.non_finite[k] += 1;
        }
        self.rep.messages[k] += 1;
        self.last[k] = Some(t_ns);
        out.push(Decoded::Sample {
            k,
            t_ns,
            value,
            valid,
        });
        Ok(1)
    }

    fn stamp(
        &self,
        stamp: Option<msgs::Time>,
        log_time: u64,
        at: (&Path, &ChannelInfo, u32),
    ) -> Result<u64, Fail> {
        match (self.m.stamp, stamp) {
            (super::mapping::Stamping::Header, Some(s)) => s.to_ns().ok_or_else(|| {
                fail(decode_err(
                    at.0,
                    at.1,
                    at.2,
                    log_time,
                    format!(
                        "header stamp {{sec: {}, nanosec: {}}} is before the epoch or not a time",
                        s.sec, s.nanosec
                    ),
                ))
            }),
            _ => Ok(log_time),
        }
    }

    /// One message: its samples pushed to `out`; how many.
    // One arm per message type.
    #[allow(clippy::too_many_lines)]
    fn message(
        &mut self,
        out: &mut Vec<Decoded>,
        path: &Path,
        chan: &Arc<ChannelInfo>,
        sequence: u32,
        log_time: u64,
    ) -> Result<usize, Fail> {
        let key = Arc::as_ptr(chan).addr();
        let ci = if let Some(i) = self.chans.iter().position(|(k, _)| *k == key) {
            i
        } else {
            let plan = plan(path, &self.m, chan).map_err(fatal)?;
            let rem = self
                .remaining
                .as_ref()
                .and_then(|r| r.iter().position(|(t, _)| *t == chan.topic));
            self.chans.push((key, Chan { plan, rem }));
            self.chans.len() - 1
        };
        let c = &self.chans[ci].1;
        let Some(plan) = &c.plan else {
            return Ok(0);
        };
        let (ty, roles, rem) = (plan.ty, plan.roles, c.rem);
        let at = (path, &**chan, sequence);
        let derr = |d: String| fail(decode_err(path, chan, sequence, log_time, d));
        let data = std::mem::take(&mut self.buf);
        let r = (|| {
            let mut n = 0;
            match ty {
                MsgType::Imu => {
                    let msg = msgs::decode_imu(&data).map_err(derr)?;
                    let t = self.stamp(Some(msg.stamp), log_time, at)?;
                    let la = msg.linear_acceleration;
                    let a = self.m.accel.axis.project(la.x, la.y, la.z);
                    n += self.push(out, 0, t, a, at)?;
                }
                MsgType::JointState => {
                    let msg: JointState = msgs::decode(&data).map_err(derr)?;
                    let t = self.stamp(Some(msg.header.stamp), log_time, at)?;
                    for k in (1..3).filter(|&k| roles[k]) {
                        let Some(p) = position_mappings(&self.m)[k] else {
                            continue;
                        };
                        let (joint, scale) =
                            (p.joint.as_deref().unwrap_or_default(), p.scale_m_per_unit);
                        let cached = self.chans[ci].1.plan.as_ref().and_then(|p| p.joint_at[k]);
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
                        if let Some(plan) = self.chans[ci].1.plan.as_mut() {
                            plan.joint_at[k] = Some(i);
                        }
                        let Some(&raw) = msg.position.get(i) else {
                            return Err(derr(format!(
                                "joint {joint:?} is name[{i}] but position[] has {} values",
                                msg.position.len()
                            )));
                        };
                        n += self.push(out, k, t, raw * scale, at)?;
                    }
                }
                MsgType::Float64 | MsgType::Float64MultiArray => {
                    let (one, array);
                    let values: &[f64] = if ty == MsgType::Float64 {
                        one = [msgs::decode::<Float64>(&data).map_err(derr)?.data];
                        &one
                    } else {
                        array = msgs::decode::<Float64MultiArray>(&data).map_err(derr)?;
                        let off = array.layout.data_offset as usize;
                        array.data.get(off..).unwrap_or_default()
                    };
                    let t = self.stamp(None, log_time, at)?;
                    for k in (1..3).filter(|&k| roles[k]) {
                        let Some(p) = position_mappings(&self.m)[k] else {
                            continue;
                        };
                        let i = p.index.unwrap_or(0);
                        let scale = p.scale_m_per_unit;
                        let Some(&raw) = values.get(i) else {
                            return Err(derr(format!(
                                "element {i} asked for the {}, the message has {} (after data_offset)",
                                STREAM_NAMES[k],
                                values.len()
                            )));
                        };
                        n += self.push(out, k, t, raw * scale, at)?;
                    }
                }
            }
            Ok(n)
        })();
        self.buf = data;
        if let (Some(r), Some(i)) = (self.remaining.as_mut(), rem) {
            r[i].1 = r[i].1.saturating_sub(1);
            if r[i].1 == 0 {
                self.mark_finished(out)?;
            }
        }
        r
    }

    /// The channels of the file just read, for the error of a topic the bag lacks.
    fn close_file(&mut self) {
        if let Some(raw) = self.raw.take() {
            for c in &raw.seen {
                if !self.seen_topics.iter().any(|s| s.topic == c.topic) {
                    self.seen_topics.push(Arc::clone(c));
                }
            }
        }
    }

    /// The end: the checks that need the whole bag (when nothing else stopped it), then
    /// [`Decoded::Done`].
    fn end(&mut self, out: &mut Vec<Decoded>, failed: Option<Fail>) -> (usize, bool) {
        self.close_file();
        self.done = true;
        let failed = failed.or_else(|| self.final_check().err());
        let (error, fatal) = match failed {
            Some(f) => {
                let (e, f) = *f;
                (Some(e), f)
            }
            None => (None, false),
        };
        out.push(Decoded::Done(Box::new(Ending {
            report: std::mem::take(&mut self.rep),
            cut: self.cut.take(),
            error,
            fatal,
        })));
        (0, true)
    }

    /// Every mapped topic in the bag, every named joint on its topic.
    fn final_check(&self) -> Result<(), Fail> {
        for (what, topic) in self.wanted_topics() {
            if !self.seen_topics.iter().any(|c| c.topic == topic) {
                return Err(fatal(missing_topic(
                    &self.path,
                    what,
                    &topic,
                    &self.seen_topics,
                )));
            }
        }
        (1..3).try_for_each(|k| self.missing_joint(k))
    }

    /// Decodes up to the next message that gives a sample: `Ok(None)` at the bag's end.
    fn step(&mut self, out: &mut Vec<Decoded>) -> Result<Option<usize>, Fail> {
        if !self.started {
            self.started = true;
            self.mark_finished(out)?;
        }
        loop {
            let Some(raw) = self.raw.as_mut() else {
                let Some(f) = self.files.next() else {
                    return Ok(None);
                };
                let ropts = ReadOptions {
                    allow_truncated: self.opts.allow_truncated,
                    ..ReadOptions::default()
                };
                self.raw = Some(RawReader::open_foreign(&f, &ropts).map_err(fail)?);
                self.cur = Arc::from(f.as_path());
                self.chans.clear();
                continue;
            };
            match raw.next(&mut self.buf) {
                None => self.close_file(),
                Some(Ok(Raw::Message {
                    chan,
                    sequence,
                    log_time,
                })) => {
                    let path = Arc::clone(&self.cur);
                    let n = self.message(out, &path, &chan, sequence, log_time)?;
                    if n > 0 {
                        return Ok(Some(n));
                    }
                }
                Some(Ok(_)) => {}
                Some(Err(e @ IoError::Truncated { .. })) if self.opts.allow_truncated => {
                    // Files after the cut are not read.
                    self.cut = Some(e);
                    self.close_file();
                    self.files = Vec::new().into_iter();
                }
                Some(Err(e)) => return Err(fail(e)),
            }
        }
    }
}

impl Produce for BagDecoder {
    type Out = Decoded;
    fn produce(&mut self, out: &mut Vec<Decoded>) -> (usize, bool) {
        if self.done {
            return (0, true);
        }
        match self.step(out) {
            Ok(None) => self.end(out, None),
            Ok(Some(n)) => (n, false),
            Err(f) => self.end(out, Some(f)),
        }
    }
}

/// A summary's channels by id.
type SummaryChannels = Vec<(u16, ChannelInfo)>;

/// The channels of the summary section of the MCAP file at `path` (as the reader sees them: no
/// topic of a bag is a strut topic) and its per-channel message counts; `None` without a
/// summary, its statistics, or a readable end (a cut file). Only the schema, channel and
/// statistics records are kept: a long recording's chunk and message indexes, most of its
/// summary, are skipped as they are read, so memory does not grow with the file.
fn summary_counts(path: &Path) -> Option<(SummaryChannels, BTreeMap<u16, u64>)> {
    use mcap::records::{Record, op};
    use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
    use std::io::{Read, Seek, SeekFrom};
    // The footer record (opcode, length, summary start, summary offset start, CRC), then the
    // magic.
    const TAIL: u64 = 1 + 8 + 8 + 8 + 4 + 8;
    let mut f = std::fs::File::open(path).ok()?;
    let len = f.metadata().ok()?.len();
    if len < TAIL + 8 {
        return None;
    }
    f.seek(SeekFrom::Start(len - TAIL)).ok()?;
    let mut tail = [0u8; TAIL as usize];
    f.read_exact(&mut tail).ok()?;
    if tail[0] != op::FOOTER || &tail[29..] != mcap::MAGIC {
        return None;
    }
    let start = u64::from_le_bytes(tail[9..17].try_into().ok()?);
    if start < 8 || start >= len - TAIL {
        return None;
    }
    f.seek(SeekFrom::Start(start)).ok()?;
    let mut src = f.take(len - start);
    let mut lr = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_start_magic(true)
            .with_record_length_limit(usize::try_from(len - start).ok()?),
    );
    let mut schemas: HashMap<u16, (String, String, Arc<[u8]>)> = HashMap::new();
    let mut chans = Vec::new();
    let mut counts = None;
    while let Some(event) = lr.next_event() {
        match event.ok()? {
            LinearReadEvent::ReadRequest(need) => {
                let n = src.read(lr.insert(need)).ok()?;
                lr.notify_read(n);
            }
            LinearReadEvent::Record { opcode, data } => {
                if !matches!(opcode, op::SCHEMA | op::CHANNEL | op::STATISTICS) {
                    continue;
                }
                match mcap::parse_record(opcode, data).ok()? {
                    Record::Schema { header, data } => {
                        schemas.insert(
                            header.id,
                            (header.name, header.encoding, Arc::from(data.into_owned())),
                        );
                    }
                    Record::Channel(c) => chans.push(c),
                    Record::Statistics(st) => counts = Some(st.channel_message_counts),
                    _ => {}
                }
            }
        }
    }
    let chans = chans
        .into_iter()
        .map(|c| {
            let (name, encoding, data) = schemas
                .get(&c.schema_id)
                .cloned()
                .unwrap_or_else(|| (String::new(), String::new(), Arc::from(Vec::new())));
            let info = ChannelInfo {
                topic: c.topic,
                schema_name: name,
                message_encoding: c.message_encoding,
                role: None,
                decimated: false,
                schema_encoding: encoding,
                schema_data: data,
            };
            (c.id, info)
        })
        .collect();
    Some((chans, counts?))
}

fn missing_topic(path: &Path, what: &str, topic: &str, seen: &[Arc<ChannelInfo>]) -> IoError {
    IoError::Ros2 {
        path: path.to_path_buf(),
        detail: format!(
            "the {what} topic {topic} is not in the bag; it has: {}",
            topic_list(seen)
        ),
    }
}

/// Where [`Ros2Events`] gets the decoded samples.
enum Source {
    Direct(Box<BagDecoder>, VecDeque<Decoded>),
    Thread(Batches<Decoded>),
}

impl Source {
    fn next(&mut self) -> Option<Decoded> {
        match self {
            Source::Thread(b) => b.next(),
            Source::Direct(d, q) => loop {
                if let Some(x) = q.pop_front() {
                    return Some(x);
                }
                if d.done {
                    return None;
                }
                let mut v = Vec::new();
                d.produce(&mut v);
                q.extend(v);
            },
        }
    }
}

/// A sample waiting in the merge: its absolute stamp, value and validity, or (`dropped`) the
/// place of a sample dropped after the one before it ([`Decoded::Dropped`], at that one's
/// stamp).
#[derive(Clone, Copy)]
struct Queued {
    t: u64,
    value: f64,
    valid: bool,
    dropped: bool,
}

/// Where a bag's reading report goes when its events are done: the [`crate::Input`] that
/// opened them.
pub(crate) type ReportSlot = Arc<Mutex<Option<Ros2Report>>>;

/// A bag's accelerometer, encoder and reference samples merged in time order (equal times:
/// accelerometer, encoder, reference), the run clock starting at the first (`docs/ros2.md`).
///
/// Memory: the bag is read file after file; a sample is released as soon as no other stream
/// can still produce an earlier one, which is known from each stream's monotonic stamps and
/// from the files' summaries (how many messages each topic has). Memory is therefore bounded
/// by how far the bag's file order strays from the order of the stamps, not by its length. A
/// bag with a file that has no summary (the recorder was killed) only learns at its end that a
/// stream is over, so a stream that stops early makes the others wait in memory.
///
/// A stamp that goes backwards on a stream drops the sample and counts it
/// ([`Ros2Report::backwards`]); the drop is yielded as [`Event::OutOfOrder`] right after the
/// stream's sample before it, so that the streaming fuse counts it in `out_of_order` and flags
/// the estimate the core's driver flags. Or it ends the iteration with
/// [`IoError::TimeWentBack`] under [`Ros2Options::strict`], after every sample before it.
/// A mapping error (a topic's type, a topic or a joint the bag lacks) yields no sample.
pub struct Ros2Events {
    src: Source,
    queues: [VecDeque<Queued>; 3],
    last_t: [Option<u64>; 3],
    finished: [bool; 3],
    origin: Option<u64>,
    ended: bool,
    pending_err: Option<IoError>,
    truncated: Option<IoError>,
    report: Option<Ros2Report>,
    slot: Option<ReportSlot>,
    metadata: Vec<(String, String)>,
}

impl Ros2Events {
    /// Opens the bag at `path` as `mapping` says; `background` decodes on a second thread
    /// (the native reader's, [`ReadOptions::background`]).
    pub fn open(
        path: &Path,
        mapping: &Ros2Mapping,
        opts: &Ros2Options,
        background: bool,
    ) -> Result<Ros2Events, IoError> {
        let dec = BagDecoder::open(path, mapping, *opts)?;
        let src = if background {
            Source::Thread(spawn(dec, path)?)
        } else {
            Source::Direct(Box::new(dec), VecDeque::new())
        };
        Ok(Ros2Events {
            src,
            queues: Default::default(),
            last_t: [None; 3],
            // Without a reference, its stream is over before it starts.
            finished: [false, false, mapping.reference.is_none()],
            origin: None,
            ended: false,
            pending_err: None,
            truncated: None,
            report: None,
            slot: None,
            metadata: mapping_metadata(path, mapping),
        })
    }

    pub(crate) fn report_to(mut self, slot: ReportSlot) -> Self {
        self.slot = Some(slot);
        self
    }

    /// The run's metadata (`ros2.*`: the mapping and, once the first sample is out, the time
    /// origin).
    pub fn metadata(&self) -> Vec<(String, String)> {
        let mut m = self.metadata.clone();
        if let Some(o) = self.origin {
            m.insert(2, ("ros2.time_origin_ns".to_owned(), o.to_string()));
        }
        m
    }

    /// The absolute stamp of the run's time 0 (ns since the epoch), once the first sample is
    /// out.
    pub fn time_origin_ns(&self) -> Option<u64> {
        self.origin
    }

    /// With `allow_truncated`: the cut that ended the reading, once the iteration is done.
    pub fn truncated(&self) -> Option<&IoError> {
        self.truncated.as_ref()
    }

    /// The reading report, once the iteration is done.
    pub fn report(&self) -> Option<&Ros2Report> {
        self.report.as_ref()
    }

    /// Samples decoded but not yet yielded (the merge's look-ahead).
    pub fn buffered(&self) -> usize {
        self.queues.iter().map(VecDeque::len).sum()
    }

    fn emit(&mut self) -> Option<Event> {
        let (t, k) = (0..3)
            .filter_map(|k| self.queues[k].front().map(|s| (s.t, k)))
            .min()?;
        // Another stream could still bring an earlier sample (or an equal one that goes first).
        let waits = |j: usize| {
            j != k
                && self.queues[j].is_empty()
                && !self.finished[j]
                && !self.last_t[j].is_some_and(|lj| lj > t || (lj == t && j > k))
        };
        if !self.ended && (0..3).any(waits) {
            return None;
        }
        let Queued {
            t: t_abs,
            value,
            valid,
            dropped,
        } = self.queues[k].pop_front()?;
        let origin = *self.origin.get_or_insert(t);
        let t_ns = t_abs - origin;
        if dropped {
            let stream = [TopicKind::Accel, TopicKind::Encoder, TopicKind::Reference][k];
            return Some(Event::OutOfOrder { t_ns, stream });
        }
        Some(match k {
            0 => Event::Accel {
                t_ns,
                sample: AccelSample {
                    accel_mps2: value,
                    cross_y_mps2: None,
                    cross_z_mps2: None,
                    temperature_c: None,
                    valid,
                },
            },
            1 => Event::Encoder {
                t_ns,
                sample: EncoderSample {
                    position_m: value,
                    count: None,
                    valid,
                },
            },
            _ => Event::Reference {
                t_ns,
                sample: ReferenceSample {
                    position_m: value,
                    valid,
                },
            },
        })
    }

    fn done(&mut self, end: Ending) {
        self.ended = true;
        if end.fatal {
            for q in &mut self.queues {
                q.clear();
            }
        }
        self.truncated = end.cut;
        self.pending_err = end.error;
        let mut rep = end.report;
        rep.time_origin_ns = self.origin.unwrap_or_else(|| {
            self.queues
                .iter()
                .filter_map(|q| q.front().map(|s| s.t))
                .min()
                .unwrap_or(0)
        });
        if let Some(slot) = &self.slot
            && let Ok(mut s) = slot.lock()
        {
            *s = Some(rep.clone());
        }
        self.report = Some(rep);
    }
}

impl Iterator for Ros2Events {
    type Item = Result<Event, IoError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(e) = self.emit() {
                return Some(Ok(e));
            }
            if self.ended {
                return self.pending_err.take().map(Err);
            }
            match self.src.next() {
                Some(Decoded::Sample {
                    k,
                    t_ns,
                    value,
                    valid,
                }) => {
                    self.queues[k].push_back(Queued {
                        t: t_ns,
                        value,
                        valid,
                        dropped: false,
                    });
                    self.last_t[k] = Some(t_ns);
                }
                Some(Decoded::Dropped { k, t_ns }) => self.queues[k].push_back(Queued {
                    t: t_ns,
                    value: f64::NAN,
                    valid: false,
                    dropped: true,
                }),
                Some(Decoded::Finished(k)) => self.finished[k] = true,
                Some(Decoded::Done(end)) => self.done(*end),
                // The decoding thread went away without its end (it panicked).
                None => self.ended = true,
            }
        }
    }
}
