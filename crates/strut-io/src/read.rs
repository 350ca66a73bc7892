//! The reader: a streaming record layer over mcap's sans-io [`LinearReader`], typed decoding,
//! [`read_recording`] / [`read_run`] (whole streams) and [`StrutEvents`] (one strut's streams
//! merged in time order, bounded memory).

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::fs::File;
use std::io::{Read, Seek};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use mcap::McapError;
use mcap::records::{Metadata, Record, op};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use strut_kf::run::{AccelStream, PositionStream, Run, Truth};

use crate::error::{IoError, Location};
use crate::schema::{
    self, AccelBlock, AccelBlockIn, AccelMsg, AccelSample, EncoderMsg, EncoderSample,
    EstimateBlockIn, EstimateIn, EstimateSample, ReferenceMsg, ReferenceSample, Timestamp,
    TopicKind, TruthMsg, TruthSample,
};

/// What the reader does with two samples of one topic that share a timestamp.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum DuplicatePolicy {
    /// Keep both, in file order (the default; the core's run model allows non-decreasing time).
    #[default]
    Keep,
    /// Fail with [`IoError::DuplicateTime`].
    Reject,
}

/// Options of the readers.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub struct ReadOptions {
    /// Return the intact part of a truncated file instead of failing (the cut is reported in
    /// [`Recording::truncated`] / [`StrutEvents::truncated`]).
    pub allow_truncated: bool,
    /// Duplicate-timestamp policy.
    pub duplicates: DuplicatePolicy,
    /// Check chunk and data-section CRCs (default true).
    pub validate_crcs: bool,
    /// [`events`] only: decompress and decode on a second thread (default false), which hands
    /// the decoded messages over in batches through a bounded queue (at most a few times 8192
    /// samples in flight). Same events, same errors, in the same order.
    pub background: bool,
}

impl Default for ReadOptions {
    fn default() -> Self {
        ReadOptions {
            allow_truncated: false,
            duplicates: DuplicatePolicy::Keep,
            validate_crcs: true,
            background: false,
        }
    }
}

impl ReadOptions {
    /// Default options that return the intact part of a truncated file.
    pub fn allow_truncated() -> Self {
        ReadOptions {
            allow_truncated: true,
            ..ReadOptions::default()
        }
    }
    /// These options with (or without) decoding on a second thread ([`ReadOptions::background`]).
    #[must_use]
    pub fn background(mut self, background: bool) -> Self {
        self.background = background;
        self
    }
    /// These options with the given duplicate policy.
    #[must_use]
    pub fn duplicates(mut self, policy: DuplicatePolicy) -> Self {
        self.duplicates = policy;
        self
    }
}

// ---- record layer ----------------------------------------------------------------------------

/// A channel as the reader sees it.
#[derive(Debug)]
pub(crate) struct ChannelInfo {
    pub topic: String,
    pub schema_name: String,
    pub message_encoding: String,
    /// `(strut, kind)` for a strut topic.
    pub role: Option<(String, TopicKind)>,
    /// A `/S/accel` channel marked `strut_kf.role = "decimated"`.
    pub decimated: bool,
    /// The schema's encoding (empty for a schemaless channel).
    pub schema_encoding: String,
    /// The schema's data (a ROS 2 message definition, a JSON schema; empty without one).
    pub schema_data: Arc<[u8]>,
}

pub(crate) enum Raw {
    Header {
        library: String,
    },
    Message {
        chan: Arc<ChannelInfo>,
        sequence: u32,
        log_time: u64,
    },
    Metadata(Metadata),
}

/// Opens `path` as a non-empty regular file.
pub(crate) fn open(path: &Path) -> Result<(File, u64), IoError> {
    let meta = std::fs::metadata(path).map_err(|source| IoError::Open {
        path: path.to_path_buf(),
        source,
    })?;
    if !meta.is_file() {
        return Err(IoError::NotAFile {
            path: path.to_path_buf(),
        });
    }
    if meta.len() == 0 {
        return Err(IoError::Empty {
            path: path.to_path_buf(),
        });
    }
    let file = File::open(path).map_err(|source| IoError::Open {
        path: path.to_path_buf(),
        source,
    })?;
    Ok((file, meta.len()))
}

/// The largest record (or decompressed chunk) the readers accept, bytes: 64 times the file's
/// size (zstd on this format's JSON compresses well under 64:1), at least 64 MiB and at most
/// 4 GiB. A corrupt length field beyond it is an error (`RecordTooLarge`/`ChunkTooLarge`)
/// instead of an allocation of that size or an arithmetic overflow inside the mcap crate
/// (both found by the fuzzer, docs/reliability.md).
/// Length of the MCAP magic, bytes (`\x89MCAP0\r\n`).
const MCAP_MAGIC_LEN: u64 = 8;

fn record_length_limit(file_len: u64) -> usize {
    const MIN: u64 = 64 << 20;
    const MAX: u64 = 4 << 30;
    usize::try_from(file_len.saturating_mul(64).clamp(MIN, MAX)).unwrap_or(usize::MAX)
}

/// Streams the records of a file in file order; memory is bounded by the largest chunk.
#[allow(clippy::struct_excessive_bools)] // independent states of the reader
pub(crate) struct RawReader {
    pub path: PathBuf,
    src: File,
    lr: LinearReader,
    schemas: HashMap<u16, (String, String)>,
    /// The data of each schema (kept for readers of foreign formats: ROS 2 definitions).
    schema_data: HashMap<u16, Arc<[u8]>>,
    /// A reader of a foreign format (ROS 2): no topic is taken as a strut topic.
    foreign: bool,
    channels: HashMap<u16, Arc<ChannelInfo>>,
    pub bytes_read: u64,
    /// Length of the file when opened: no read request is granted more than what is left,
    /// so a corrupt record length cannot make the reader allocate beyond the file's size.
    file_len: u64,
    eof: bool,
    done: bool,
    past_data_end: bool,
    pub last: Option<(String, u32, u64)>,
    /// Every channel seen, in file order.
    pub seen: Vec<Arc<ChannelInfo>>,
}

impl RawReader {
    pub fn open(path: &Path, opts: &ReadOptions) -> Result<RawReader, IoError> {
        let (src, file_len) = open(path)?;
        let lr_opts = LinearReaderOptions::default()
            .with_record_length_limit(record_length_limit(file_len))
            .with_validate_chunk_crcs(opts.validate_crcs)
            .with_validate_data_section_crc(opts.validate_crcs)
            .with_validate_summary_section_crc(opts.validate_crcs);
        Ok(RawReader {
            path: path.to_path_buf(),
            src,
            lr: LinearReader::new_with_options(lr_opts),
            schemas: HashMap::new(),
            schema_data: HashMap::new(),
            foreign: false,
            channels: HashMap::new(),
            bytes_read: 0,
            file_len,
            eof: false,
            done: false,
            past_data_end: false,
            last: None,
            seen: Vec::new(),
        })
    }

    /// A reader that takes no topic as a strut topic (for foreign formats such as ROS 2 bags,
    /// whose topics may be named anything).
    pub fn open_foreign(path: &Path, opts: &ReadOptions) -> Result<RawReader, IoError> {
        let mut r = RawReader::open(path, opts)?;
        r.foreign = true;
        Ok(r)
    }

    pub fn location(&self) -> Location {
        Location {
            bytes_read: self.bytes_read,
            last_message: self.last.clone(),
        }
    }

    fn mcap_error(&self, source: McapError) -> IoError {
        // A file shorter than the 8-byte magic is not an MCAP file that was cut: it never was
        // one (an empty log, a text file, a download's error page).
        if self.file_len < MCAP_MAGIC_LEN {
            return IoError::Mcap {
                path: self.path.clone(),
                at: self.location(),
                source: McapError::BadMagic,
            };
        }
        let truncated = self.eof
            && !matches!(
                source,
                McapError::BadChunkCrc { .. }
                    | McapError::BadDataCrc { .. }
                    | McapError::BadSummaryCrc { .. }
                    | McapError::UnsupportedCompression(_)
            );
        if truncated {
            IoError::Truncated {
                path: self.path.clone(),
                at: self.location(),
                source,
            }
        } else {
            IoError::Mcap {
                path: self.path.clone(),
                at: self.location(),
                source,
            }
        }
    }

    fn classify(
        &self,
        id: u16,
        topic: &str,
        schema_id: u16,
        metadata: &BTreeMap<String, String>,
        message_encoding: &str,
    ) -> Result<ChannelInfo, IoError> {
        let (schema_name, schema_encoding) = if schema_id == 0 {
            (String::new(), String::new())
        } else {
            match self.schemas.get(&schema_id) {
                Some(s) => s.clone(),
                None => {
                    return Err(
                        self.mcap_error(McapError::UnknownSchema(topic.to_owned(), schema_id))
                    );
                }
            }
        };
        let _ = id;
        let role = schema::parse_topic(topic).filter(|_| !self.foreign);
        let mut info = ChannelInfo {
            topic: topic.to_owned(),
            schema_name,
            message_encoding: message_encoding.to_owned(),
            role: role.map(|(s, k)| (s.to_owned(), k)),
            decimated: false,
            schema_encoding: schema_encoding.clone(),
            schema_data: self
                .schema_data
                .get(&schema_id)
                .cloned()
                .unwrap_or_else(|| Arc::from(Vec::new())),
        };
        if let Some((_, kind)) = role {
            let problem = if info.schema_name != kind.schema_name() {
                Some(format!(
                    "schema is {:?}, the format needs {:?}",
                    info.schema_name,
                    kind.schema_name()
                ))
            } else if schema_encoding != schema::SCHEMA_ENCODING {
                Some(format!(
                    "schema encoding is {schema_encoding:?}, the format needs {:?}",
                    schema::SCHEMA_ENCODING
                ))
            } else if message_encoding != schema::MESSAGE_ENCODING {
                Some(format!(
                    "message encoding is {message_encoding:?}, the format needs {:?}",
                    schema::MESSAGE_ENCODING
                ))
            } else {
                None
            };
            if let Some(detail) = problem {
                return Err(IoError::Schema {
                    path: self.path.clone(),
                    topic: topic.to_owned(),
                    detail,
                });
            }
            info.decimated = matches!(kind, TopicKind::Accel | TopicKind::Estimate)
                && metadata.get(schema::CHANNEL_ROLE_KEY).map(String::as_str)
                    == Some(schema::ROLE_DECIMATED);
        }
        Ok(info)
    }

    /// The next record of interest; a message's payload is copied into `buf`.
    pub fn next(&mut self, buf: &mut Vec<u8>) -> Option<Result<Raw, IoError>> {
        if self.done {
            return None;
        }
        let r = self.next_inner(buf);
        if !matches!(r, Some(Ok(_))) {
            self.done = true;
        }
        r
    }

    fn next_inner(&mut self, buf: &mut Vec<u8>) -> Option<Result<Raw, IoError>> {
        loop {
            let event = match self.lr.next_event()? {
                Ok(e) => e,
                Err(e) => return Some(Err(self.mcap_error(e))),
            };
            match event {
                LinearReadEvent::ReadRequest(need) => {
                    // Never more than the file has left (at least one byte, to see the end).
                    let left = self.file_len.saturating_sub(self.bytes_read).max(1);
                    let grant = need.min(usize::try_from(left).unwrap_or(usize::MAX));
                    let n = loop {
                        match self.src.read(self.lr.insert(grant)) {
                            Ok(n) => break n,
                            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                            Err(source) => {
                                return Some(Err(IoError::Io {
                                    path: self.path.clone(),
                                    source,
                                }));
                            }
                        }
                    };
                    if n == 0 {
                        self.eof = true;
                    }
                    self.bytes_read += n as u64;
                    self.lr.notify_read(n);
                }
                LinearReadEvent::Record { opcode, data } => {
                    if opcode == op::DATA_END {
                        self.past_data_end = true;
                        continue;
                    }
                    if self.past_data_end {
                        // Summary records repeat what the data section said.
                        continue;
                    }
                    let record = match mcap::parse_record(opcode, data) {
                        Ok(r) => r,
                        Err(e) => {
                            let e = IoError::Mcap {
                                path: self.path.clone(),
                                at: Location {
                                    bytes_read: self.bytes_read,
                                    last_message: self.last.clone(),
                                },
                                source: e,
                            };
                            return Some(Err(e));
                        }
                    };
                    match record {
                        Record::Header(h) => return Some(Ok(Raw::Header { library: h.library })),
                        Record::Schema { header, data } => {
                            self.schema_data
                                .entry(header.id)
                                .or_insert_with(|| Arc::from(data.into_owned()));
                            self.schemas
                                .entry(header.id)
                                .or_insert((header.name, header.encoding));
                        }
                        Record::Channel(c) => {
                            if self.channels.contains_key(&c.id) {
                                continue;
                            }
                            let info = match self.classify(
                                c.id,
                                &c.topic,
                                c.schema_id,
                                &c.metadata,
                                &c.message_encoding,
                            ) {
                                Ok(i) => Arc::new(i),
                                Err(e) => return Some(Err(e)),
                            };
                            self.seen.push(Arc::clone(&info));
                            self.channels.insert(c.id, info);
                        }
                        Record::Message { header, data } => {
                            let Some(chan) = self.channels.get(&header.channel_id) else {
                                return Some(Err(self.mcap_error(McapError::UnknownChannel(
                                    header.sequence,
                                    header.channel_id,
                                ))));
                            };
                            let chan = Arc::clone(chan);
                            buf.clear();
                            buf.extend_from_slice(&data);
                            self.last =
                                Some((chan.topic.clone(), header.sequence, header.log_time));
                            return Some(Ok(Raw::Message {
                                chan,
                                sequence: header.sequence,
                                log_time: header.log_time,
                            }));
                        }
                        Record::Metadata(m) => return Some(Ok(Raw::Metadata(m))),
                        _ => {}
                    }
                }
            }
        }
    }
}

// ---- decoding --------------------------------------------------------------------------------

/// A decoded strut-topic message.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Item {
    Accel(u64, AccelSample),
    Block(AccelBlock),
    Encoder(u64, EncoderSample),
    Reference(u64, ReferenceSample),
    Truth(u64, TruthSample),
    Estimate(u64, EstimateSample),
    /// `/S/estimate_block`, expanded: `(t_ns, estimate)` of each estimate (one or more).
    EstimateBlock(Vec<(u64, EstimateSample)>),
}

fn decode_err(path: &Path, topic: &str, sequence: u32, log_time: u64, detail: String) -> IoError {
    IoError::Decode {
        path: path.to_path_buf(),
        topic: topic.to_owned(),
        sequence,
        log_time,
        detail,
    }
}

/// Decodes one message of a strut topic and checks its `timestamp` against `log_time`.
// One arm per topic kind; splitting it would only scatter the schema checks.
#[allow(clippy::too_many_lines)]
pub(crate) fn decode(
    path: &Path,
    kind: TopicKind,
    topic: &str,
    sequence: u32,
    log_time: u64,
    data: &[u8],
) -> Result<Item, IoError> {
    fn parse<'a, T: serde::Deserialize<'a>>(
        path: &Path,
        topic: &str,
        sequence: u32,
        log_time: u64,
        data: &'a [u8],
    ) -> Result<T, IoError> {
        serde_json::from_slice(data)
            .map_err(|e| decode_err(path, topic, sequence, log_time, e.to_string()))
    }
    let ts = |t: Timestamp| -> Result<u64, IoError> {
        let ns = t.to_ns().ok_or_else(|| {
            decode_err(
                path,
                topic,
                sequence,
                log_time,
                format!(
                    "timestamp {{sec: {}, nsec: {}}} out of range",
                    t.sec, t.nsec
                ),
            )
        })?;
        if ns != log_time {
            return Err(decode_err(
                path,
                topic,
                sequence,
                log_time,
                format!("timestamp ({ns} ns) differs from log_time"),
            ));
        }
        Ok(ns)
    };
    Ok(match kind {
        TopicKind::Accel => {
            let m: AccelMsg = match crate::fastjson::accel(data) {
                Some(m) => m,
                None => parse(path, topic, sequence, log_time, data)?,
            };
            Item::Accel(
                ts(m.timestamp)?,
                AccelSample {
                    accel_mps2: m.accel_mps2,
                    cross_y_mps2: m.cross_y_mps2,
                    cross_z_mps2: m.cross_z_mps2,
                    temperature_c: m.temperature_c,
                    valid: m.valid,
                },
            )
        }
        TopicKind::AccelBlock => {
            let m: AccelBlockIn = match crate::fastjson::accel_block(data) {
                Some(m) => m,
                None => parse(path, topic, sequence, log_time, data)?,
            };
            let t0_ns = ts(m.timestamp)?;
            let n = m.accel_mps2.len();
            let consistent = m.valid.len() == n
                && [&m.cross_y_mps2, &m.cross_z_mps2, &m.temperature_c]
                    .into_iter()
                    .flatten()
                    .all(|c| c.len() == n);
            if !consistent {
                return Err(decode_err(
                    path,
                    topic,
                    sequence,
                    log_time,
                    "block arrays differ in length".into(),
                ));
            }
            if n == 0 || (n > 1 && m.period_ns == 0) {
                return Err(decode_err(
                    path,
                    topic,
                    sequence,
                    log_time,
                    format!("block of {n} samples with period_ns {}", m.period_ns),
                ));
            }
            if m.period_ns
                .checked_mul(n as u64 - 1)
                .and_then(|d| d.checked_add(t0_ns))
                .is_none()
            {
                return Err(decode_err(
                    path,
                    topic,
                    sequence,
                    log_time,
                    "block's last sample time overflows u64 ns".into(),
                ));
            }
            Item::Block(AccelBlock {
                t0_ns,
                period_ns: m.period_ns,
                accel_mps2: m.accel_mps2,
                cross_y_mps2: m.cross_y_mps2,
                cross_z_mps2: m.cross_z_mps2,
                temperature_c: m.temperature_c,
                valid: m.valid,
            })
        }
        TopicKind::Encoder => {
            let m: EncoderMsg = match crate::fastjson::encoder(data) {
                Some(m) => m,
                None => parse(path, topic, sequence, log_time, data)?,
            };
            Item::Encoder(
                ts(m.timestamp)?,
                EncoderSample {
                    position_m: m.position_m,
                    count: m.count,
                    valid: m.valid,
                },
            )
        }
        TopicKind::Reference => {
            let m: ReferenceMsg = match crate::fastjson::reference(data) {
                Some(m) => m,
                None => parse(path, topic, sequence, log_time, data)?,
            };
            Item::Reference(
                ts(m.timestamp)?,
                ReferenceSample {
                    position_m: m.position_m,
                    valid: m.valid,
                },
            )
        }
        TopicKind::Truth => {
            let m: TruthMsg = parse(path, topic, sequence, log_time, data)?;
            Item::Truth(
                ts(m.timestamp)?,
                TruthSample {
                    position_m: m.position_m,
                    velocity_mps: m.velocity_mps,
                    accel_mps2: m.accel_mps2,
                },
            )
        }
        TopicKind::Estimate => {
            let m: EstimateIn = parse(path, topic, sequence, log_time, data)?;
            Item::Estimate(
                ts(m.timestamp)?,
                EstimateSample {
                    position_m: m.position_m,
                    velocity_mps: m.velocity_mps,
                    accel_bias_mps2: m.accel_bias_mps2,
                    sigma_position_m: m.sigma_position_m,
                    sigma_velocity_mps: m.sigma_velocity_mps,
                    innovation_m: m.innovation_m,
                    nis: m.nis,
                    flags: m.flags,
                },
            )
        }
        TopicKind::EstimateBlock => {
            let m: EstimateBlockIn = parse(path, topic, sequence, log_time, data)?;
            let t0_ns = ts(m.timestamp)?;
            let n = m.position_m.len();
            let consistent = [
                m.velocity_mps.len(),
                m.accel_bias_mps2.len(),
                m.sigma_position_m.len(),
                m.sigma_velocity_mps.len(),
                m.innovation_m.len(),
                m.nis.len(),
                m.flags.len(),
            ]
            .iter()
            .all(|&l| l == n);
            let err = |detail: String| decode_err(path, topic, sequence, log_time, detail);
            if !consistent {
                return Err(err("block arrays differ in length".into()));
            }
            if n == 0 || (n > 1 && m.period_ns == 0) {
                return Err(err(format!(
                    "block of {n} estimates with period_ns {}",
                    m.period_ns
                )));
            }
            if m.period_ns
                .checked_mul(n as u64 - 1)
                .and_then(|d| d.checked_add(t0_ns))
                .is_none()
            {
                return Err(err("block's last estimate time overflows u64 ns".into()));
            }
            let mut out = Vec::with_capacity(n);
            for (i, flags) in m.flags.into_iter().enumerate() {
                out.push((
                    t0_ns + m.period_ns * i as u64,
                    EstimateSample {
                        position_m: m.position_m[i],
                        velocity_mps: m.velocity_mps[i],
                        accel_bias_mps2: m.accel_bias_mps2[i],
                        sigma_position_m: m.sigma_position_m[i],
                        sigma_velocity_mps: m.sigma_velocity_mps[i],
                        innovation_m: m.innovation_m[i],
                        nis: m.nis[i],
                        flags,
                    },
                ));
            }
            Item::EstimateBlock(out)
        }
    })
}

impl Item {
    /// Time of the first and last sample.
    fn span(&self) -> (u64, u64) {
        match self {
            Item::Accel(t, _)
            | Item::Encoder(t, _)
            | Item::Reference(t, _)
            | Item::Truth(t, _)
            | Item::Estimate(t, _) => (*t, *t),
            Item::Block(b) => (b.t0_ns, b.t_ns(b.len().saturating_sub(1))),
            Item::EstimateBlock(v) => (v.first().map_or(0, |e| e.0), v.last().map_or(0, |e| e.0)),
        }
    }
    /// Presence of the optional columns.
    fn columns(&self) -> [bool; 3] {
        match self {
            Item::Accel(_, s) => [
                s.cross_y_mps2.is_some(),
                s.cross_z_mps2.is_some(),
                s.temperature_c.is_some(),
            ],
            Item::Block(b) => [
                b.cross_y_mps2.is_some(),
                b.cross_z_mps2.is_some(),
                b.temperature_c.is_some(),
            ],
            Item::Encoder(_, s) => [s.count.is_some(), false, false],
            _ => [false; 3],
        }
    }
}

#[derive(Default)]
struct ChanCheck {
    last_ns: Option<u64>,
    columns: Option<[bool; 3]>,
}

/// Which topics of a strut had accelerometer samples / estimates: one-sample, block.
#[derive(Default, Clone, Copy)]
struct Sources {
    samples: bool,
    blocks: bool,
}

#[derive(Default, Clone, Copy)]
struct AccelSources {
    accel: Sources,
    estimate: Sources,
}

/// Decodes the strut topics of the wanted struts, checking time order, duplicates, optional
/// columns and accel ambiguity. Yields `(channel, item)`; decimated accel is skipped.
pub(crate) struct Decoder {
    pub raw: RawReader,
    opts: ReadOptions,
    filter: Option<String>,
    checks: HashMap<usize, ChanCheck>,
    accel_sources: HashMap<String, AccelSources>,
    buf: Vec<u8>,
    pub metadata: Vec<Metadata>,
}

impl Decoder {
    pub fn open(path: &Path, filter: Option<&str>, opts: &ReadOptions) -> Result<Decoder, IoError> {
        Ok(Decoder {
            raw: RawReader::open(path, opts)?,
            opts: opts.clone(),
            filter: filter.map(str::to_owned),
            checks: HashMap::new(),
            accel_sources: HashMap::new(),
            buf: Vec::with_capacity(1024),
            metadata: Vec::new(),
        })
    }

    pub fn next(&mut self) -> Option<Result<(Arc<ChannelInfo>, Item), IoError>> {
        loop {
            let raw = match self.raw.next(&mut self.buf)? {
                Ok(r) => r,
                Err(e) => return Some(Err(e)),
            };
            let (chan, sequence, log_time) = match raw {
                Raw::Metadata(m) => {
                    self.metadata.push(m);
                    continue;
                }
                Raw::Header { .. } => continue,
                Raw::Message {
                    chan,
                    sequence,
                    log_time,
                } => (chan, sequence, log_time),
            };
            let Some((strut, kind)) = &chan.role else {
                continue;
            };
            if chan.decimated || self.filter.as_ref().is_some_and(|f| f != strut) {
                continue;
            }
            let path = &self.raw.path;
            let item = match decode(path, *kind, &chan.topic, sequence, log_time, &self.buf) {
                Ok(i) => i,
                Err(e) => return Some(Err(e)),
            };
            if let Err(e) = self.check(&chan, sequence, &item) {
                return Some(Err(e));
            }
            return Some(Ok((chan, item)));
        }
    }

    fn check(
        &mut self,
        chan: &Arc<ChannelInfo>,
        sequence: u32,
        item: &Item,
    ) -> Result<(), IoError> {
        let path = &self.raw.path;
        let (first, last) = item.span();
        let c = self.checks.entry(Arc::as_ptr(chan).addr()).or_default();
        if let Some(prev) = c.last_ns {
            if first < prev {
                return Err(IoError::TimeWentBack {
                    path: path.clone(),
                    topic: chan.topic.clone(),
                    sequence,
                    previous_ns: prev,
                    t_ns: first,
                });
            }
            if first == prev && self.opts.duplicates == DuplicatePolicy::Reject {
                return Err(IoError::DuplicateTime {
                    path: path.clone(),
                    topic: chan.topic.clone(),
                    sequence,
                    t_ns: first,
                });
            }
        }
        c.last_ns = Some(last);
        let cols = item.columns();
        match c.columns {
            None => c.columns = Some(cols),
            Some(prev) if prev != cols => {
                return Err(decode_err(
                    path,
                    &chan.topic,
                    sequence,
                    first,
                    "optional fields (cross_y_mps2, cross_z_mps2, temperature_c, count) must be present in every message of a topic or in none".into(),
                ));
            }
            Some(_) => {}
        }
        if let (Some((strut, _)), Item::Accel(..) | Item::Block(_)) = (&chan.role, item) {
            let src = &mut self.accel_sources.entry(strut.clone()).or_default().accel;
            if matches!(item, Item::Block(_)) {
                src.blocks = true;
            } else {
                src.samples = true;
            }
            if src.samples && src.blocks {
                return Err(IoError::AmbiguousAccel {
                    path: path.clone(),
                    strut: strut.clone(),
                });
            }
        }
        if let (Some((strut, _)), Item::Estimate(..) | Item::EstimateBlock(_)) = (&chan.role, item)
        {
            let src = &mut self
                .accel_sources
                .entry(strut.clone())
                .or_default()
                .estimate;
            if matches!(item, Item::EstimateBlock(_)) {
                src.blocks = true;
            } else {
                src.samples = true;
            }
            if src.samples && src.blocks {
                return Err(IoError::AmbiguousEstimate {
                    path: path.clone(),
                    strut: strut.clone(),
                });
            }
        }
        Ok(())
    }

    /// Strut names: the `strut_kf.struts` list of the run record first, then any other strut
    /// that has a channel, in file order.
    pub fn struts(&self) -> Vec<String> {
        struts_of(&self.metadata, &self.raw.seen)
    }

    fn not_found(&self, strut: Option<&str>) -> IoError {
        not_found_in(&self.raw.path, &self.metadata, &self.raw.seen, strut)
    }

    /// The user metadata of `strut`: the run record's keys, then its strut record's keys.
    fn strut_metadata(&self, strut: &str) -> Vec<(String, String)> {
        strut_metadata_of(&self.metadata, strut)
    }
}

fn struts_of(metadata: &[Metadata], seen: &[Arc<ChannelInfo>]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for m in metadata {
        if m.name == schema::RUN_METADATA
            && let Some(list) = m.metadata.get(schema::KEY_STRUTS)
        {
            for s in list.split(',').filter(|s| !s.is_empty()) {
                if !out.iter().any(|o| o == s) {
                    out.push(s.to_owned());
                }
            }
        }
    }
    for c in seen {
        if let Some((s, _)) = &c.role
            && !out.contains(s)
        {
            out.push(s.clone());
        }
    }
    out
}

fn not_found_in(
    path: &Path,
    metadata: &[Metadata],
    seen: &[Arc<ChannelInfo>],
    strut: Option<&str>,
) -> IoError {
    let available = struts_of(metadata, seen);
    if available.is_empty() {
        IoError::NoStrut {
            path: path.to_path_buf(),
            topics: seen
                .iter()
                .map(|c| format!("{} ({})", c.topic, c.schema_name))
                .collect(),
        }
    } else {
        IoError::StrutNotFound {
            path: path.to_path_buf(),
            strut: strut.unwrap_or_default().to_owned(),
            available,
        }
    }
}

fn strut_metadata_of(metadata: &[Metadata], strut: &str) -> Vec<(String, String)> {
    let per = format!("{}{strut}", schema::STRUT_METADATA_PREFIX);
    let mut out = Vec::new();
    for m in metadata.iter().filter(|m| m.name == schema::RUN_METADATA) {
        out.extend(
            m.metadata
                .iter()
                .filter(|(k, _)| !k.starts_with(schema::RESERVED_KEY_PREFIX))
                .map(|(k, v)| (k.clone(), v.clone())),
        );
    }
    for m in metadata.iter().filter(|m| m.name == per) {
        out.extend(m.metadata.iter().map(|(k, v)| (k.clone(), v.clone())));
    }
    out
}

// ---- a decoder on its own thread -------------------------------------------------------------

/// What the decoding thread hands over, in file order.
enum Fed {
    Item(Arc<ChannelInfo>, Item),
    Metadata(Metadata),
    Channel(Arc<ChannelInfo>),
    Err(IoError),
}

/// Decoded messages per batch at most, and samples per batch at most (a block counts its
/// samples), so that the queue holds a bounded number of samples.
const FEED_ITEMS: usize = 256;
const FEED_SAMPLES: usize = 8192;
/// Batches in flight.
const FEED_QUEUE: usize = 4;

fn feed(mut dec: Decoder, tx: &std::sync::mpsc::SyncSender<Vec<Fed>>) {
    let mut batch = Vec::with_capacity(FEED_ITEMS);
    let mut samples = 0usize;
    let (mut n_meta, mut n_seen) = (0usize, 0usize);
    loop {
        let r = dec.next();
        // Records read before this message go first.
        batch.extend(dec.metadata[n_meta..].iter().cloned().map(Fed::Metadata));
        n_meta = dec.metadata.len();
        batch.extend(dec.raw.seen[n_seen..].iter().cloned().map(Fed::Channel));
        n_seen = dec.raw.seen.len();
        let end = match r {
            None => true,
            Some(Err(e)) => {
                batch.push(Fed::Err(e));
                true
            }
            Some(Ok((chan, item))) => {
                samples += match &item {
                    Item::Block(b) => b.len(),
                    Item::EstimateBlock(v) => v.len(),
                    _ => 1,
                };
                batch.push(Fed::Item(chan, item));
                false
            }
        };
        if end || batch.len() >= FEED_ITEMS || samples >= FEED_SAMPLES {
            let full = std::mem::replace(&mut batch, Vec::with_capacity(FEED_ITEMS));
            samples = 0;
            // The reader went away: stop.
            if tx.send(full).is_err() {
                return;
            }
        }
        if end {
            return;
        }
    }
}

/// The caller's side of a decoder on its own thread.
struct Feed {
    path: PathBuf,
    rx: std::sync::mpsc::Receiver<Vec<Fed>>,
    batch: std::vec::IntoIter<Fed>,
    metadata: Vec<Metadata>,
    seen: Vec<Arc<ChannelInfo>>,
}

impl Feed {
    fn next(&mut self) -> Option<Result<(Arc<ChannelInfo>, Item), IoError>> {
        loop {
            match self.batch.next() {
                Some(Fed::Item(c, i)) => return Some(Ok((c, i))),
                Some(Fed::Err(e)) => return Some(Err(e)),
                Some(Fed::Metadata(m)) => self.metadata.push(m),
                Some(Fed::Channel(c)) => self.seen.push(c),
                None => match self.rx.recv() {
                    Ok(b) => self.batch = b.into_iter(),
                    Err(_) => return None,
                },
            }
        }
    }
}

/// Where [`StrutEvents`] gets its decoded messages.
enum Source {
    Direct(Box<Decoder>),
    Thread(Feed),
}

impl Source {
    fn new(dec: Decoder, background: bool) -> Result<Source, IoError> {
        if !background {
            return Ok(Source::Direct(Box::new(dec)));
        }
        let path = dec.raw.path.clone();
        let (tx, rx) = std::sync::mpsc::sync_channel(FEED_QUEUE);
        std::thread::Builder::new()
            .name("strut-io reader".into())
            .spawn(move || feed(dec, &tx))
            .map_err(|source| IoError::Io {
                path: path.clone(),
                source,
            })?;
        Ok(Source::Thread(Feed {
            path,
            rx,
            batch: Vec::new().into_iter(),
            metadata: Vec::new(),
            seen: Vec::new(),
        }))
    }

    fn next(&mut self) -> Option<Result<(Arc<ChannelInfo>, Item), IoError>> {
        match self {
            Source::Direct(d) => d.next(),
            Source::Thread(f) => f.next(),
        }
    }

    fn parts(&self) -> (&Path, &[Metadata], &[Arc<ChannelInfo>]) {
        match self {
            Source::Direct(d) => (&d.raw.path, &d.metadata, &d.raw.seen),
            Source::Thread(f) => (&f.path, &f.metadata, &f.seen),
        }
    }

    fn not_found(&self, strut: Option<&str>) -> IoError {
        let (p, m, s) = self.parts();
        not_found_in(p, m, s, strut)
    }

    fn strut_metadata(&self, strut: &str) -> Vec<(String, String)> {
        strut_metadata_of(self.parts().1, strut)
    }
}

// ---- whole-file reading ----------------------------------------------------------------------

/// Everything a file holds for its struts, read into memory.
#[derive(Debug, Default)]
#[non_exhaustive]
pub struct Recording {
    /// One run a strut, in the order of the file's `strut_kf.struts` list.
    pub runs: Vec<Run>,
    /// Estimates of each strut that has an `/S/estimate` topic: `(strut, [(t_ns, estimate)])`.
    pub estimates: Vec<(String, Vec<(u64, EstimateSample)>)>,
    /// Every metadata record: `(record name, key/values)`, reserved keys included.
    pub metadata: Vec<(String, Vec<(String, String)>)>,
    /// With [`ReadOptions::allow_truncated`]: the [`IoError::Truncated`] that ended reading.
    pub truncated: Option<IoError>,
}

impl Recording {
    /// The run of `strut`, if the file has it.
    pub fn run(&self, strut: &str) -> Option<&Run> {
        self.runs.iter().find(|r| r.strut == strut)
    }
}

#[derive(Default)]
struct Builder {
    accel: AccelStream,
    encoder: PositionStream,
    reference: Option<PositionStream>,
    truth: Option<Truth>,
    estimates: Option<Vec<(u64, EstimateSample)>>,
}

fn push_accel(a: &mut AccelStream, t: u64, s: &AccelSample) {
    if a.t_ns.is_empty() {
        a.cross_y_mps2 = s.cross_y_mps2.map(|_| Vec::new());
        a.cross_z_mps2 = s.cross_z_mps2.map(|_| Vec::new());
        a.temperature_c = s.temperature_c.map(|_| Vec::new());
    }
    a.t_ns.push(t);
    a.accel_mps2.push(s.accel_mps2);
    a.valid.push(s.valid);
    for (col, v) in [
        (&mut a.cross_y_mps2, s.cross_y_mps2),
        (&mut a.cross_z_mps2, s.cross_z_mps2),
        (&mut a.temperature_c, s.temperature_c),
    ] {
        if let (Some(c), Some(v)) = (col.as_mut(), v) {
            c.push(v);
        }
    }
}

fn push_position(p: &mut PositionStream, t: u64, position_m: f64, count: Option<i64>, valid: bool) {
    if p.t_ns.is_empty() {
        p.count = count.map(|_| Vec::new());
    }
    p.t_ns.push(t);
    p.position_m.push(position_m);
    p.valid.push(valid);
    if let (Some(c), Some(v)) = (p.count.as_mut(), count) {
        c.push(v);
    }
}

/// Reads every strut of a file (or only `strut`) into memory.
///
/// A strut's reference / truth is `Some` when the file has a `/S/reference` / `/S/truth`
/// channel, even an empty one. Samples come back exactly as stored: valid samples bit for bit as
/// written, invalid ones with the stored finite value (0.0 where the writer got NaN/∞).
#[allow(clippy::too_many_lines)] // one pass, then the assembly of the runs
pub fn read_recording(
    path: impl AsRef<Path>,
    strut: Option<&str>,
    opts: &ReadOptions,
) -> Result<Recording, IoError> {
    let mut dec = Decoder::open(path.as_ref(), strut, opts)?;
    let mut builders: HashMap<String, Builder> = HashMap::new();
    let mut truncated = None;
    while let Some(r) = dec.next() {
        let (chan, item) = match r {
            Ok(x) => x,
            Err(e @ IoError::Truncated { .. }) if opts.allow_truncated => {
                truncated = Some(e);
                break;
            }
            Err(e) => return Err(e),
        };
        let Some((s, _)) = &chan.role else { continue };
        let b = builders.entry(s.clone()).or_default();
        match item {
            Item::Accel(t, a) => push_accel(&mut b.accel, t, &a),
            Item::Block(blk) => {
                for i in 0..blk.len() {
                    if let Some(a) = blk.sample(i) {
                        push_accel(&mut b.accel, blk.t_ns(i), &a);
                    }
                }
            }
            Item::Encoder(t, e) => push_position(&mut b.encoder, t, e.position_m, e.count, e.valid),
            Item::Reference(t, r) => push_position(
                b.reference.get_or_insert_with(PositionStream::default),
                t,
                r.position_m,
                None,
                r.valid,
            ),
            Item::Truth(t, x) => {
                let tr = b.truth.get_or_insert_with(Truth::default);
                tr.t_ns.push(t);
                tr.position_m.push(x.position_m);
                tr.velocity_mps.push(x.velocity_mps);
                tr.accel_mps2.push(x.accel_mps2);
            }
            Item::Estimate(t, e) => b.estimates.get_or_insert_with(Vec::new).push((t, e)),
            Item::EstimateBlock(v) => b.estimates.get_or_insert_with(Vec::new).extend(v),
        }
    }
    // Channels without messages still say which streams a strut has.
    for c in &dec.raw.seen {
        if let Some((s, kind)) = &c.role {
            if strut.is_some_and(|f| f != s) {
                continue;
            }
            let b = builders.entry(s.clone()).or_default();
            match kind {
                TopicKind::Reference => {
                    b.reference.get_or_insert_with(PositionStream::default);
                }
                TopicKind::Truth => {
                    b.truth.get_or_insert_with(Truth::default);
                }
                TopicKind::Estimate | TopicKind::EstimateBlock => {
                    b.estimates.get_or_insert_with(Vec::new);
                }
                _ => {}
            }
        }
    }
    let mut names = dec.struts();
    if let Some(f) = strut {
        names.retain(|n| n == f);
        if names.is_empty() && !builders.contains_key(f) {
            return Err(dec.not_found(Some(f)));
        }
        if names.is_empty() {
            names.push(f.to_owned());
        }
    } else if names.is_empty() {
        return Err(dec.not_found(None));
    }
    let mut rec = Recording {
        truncated,
        metadata: dec
            .metadata
            .iter()
            .map(|m| {
                (
                    m.name.clone(),
                    m.metadata
                        .iter()
                        .map(|(k, v)| (k.clone(), v.clone()))
                        .collect(),
                )
            })
            .collect(),
        ..Recording::default()
    };
    for name in names {
        let b = builders.remove(&name).unwrap_or_default();
        if let Some(e) = b.estimates {
            rec.estimates.push((name.clone(), e));
        }
        rec.runs.push(Run {
            metadata: dec.strut_metadata(&name),
            strut: name,
            accel: b.accel,
            encoder: b.encoder,
            reference: b.reference,
            truth: b.truth,
        });
    }
    Ok(rec)
}

/// Reads the run of one strut (strict: a truncated file is an error).
pub fn read_run(path: impl AsRef<Path>, strut: &str) -> Result<Run, IoError> {
    read_run_with(path, strut, &ReadOptions::default()).map(|(run, _)| run)
}

/// Reads the run of one strut with options; the second value is the truncation, if
/// `allow_truncated` let one pass.
pub fn read_run_with(
    path: impl AsRef<Path>,
    strut: &str,
    opts: &ReadOptions,
) -> Result<(Run, Option<IoError>), IoError> {
    let path = path.as_ref();
    let mut rec = read_recording(path, Some(strut), opts)?;
    let i = rec.runs.iter().position(|r| r.strut == strut);
    match i {
        Some(i) => Ok((rec.runs.swap_remove(i), rec.truncated.take())),
        None => Err(IoError::StrutNotFound {
            path: path.to_path_buf(),
            strut: strut.to_owned(),
            available: rec.runs.iter().map(|r| r.strut.clone()).collect(),
        }),
    }
}

/// Reads the estimates of one strut (empty when the file has none).
pub fn read_estimates(
    path: impl AsRef<Path>,
    strut: &str,
) -> Result<Vec<(u64, EstimateSample)>, IoError> {
    let rec = read_recording(path, Some(strut), &ReadOptions::default())?;
    Ok(rec
        .estimates
        .into_iter()
        .find(|(s, _)| s == strut)
        .map(|(_, e)| e)
        .unwrap_or_default())
}

// ---- merged events ---------------------------------------------------------------------------

/// One sample of a strut, as [`StrutEvents`] yields them in time order.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Event {
    /// An accelerometer sample (from `/S/accel` or expanded from `/S/accel_block`).
    Accel {
        /// Sample time, ns.
        t_ns: u64,
        /// The sample.
        sample: AccelSample,
    },
    /// An encoder fix.
    Encoder {
        /// Sample time, ns.
        t_ns: u64,
        /// The fix.
        sample: EncoderSample,
    },
    /// A laser-reference reading.
    Reference {
        /// Sample time, ns.
        t_ns: u64,
        /// The reading.
        sample: ReferenceSample,
    },
    /// A ground-truth sample (simulated runs).
    Truth {
        /// Sample time, ns.
        t_ns: u64,
        /// The sample.
        sample: TruthSample,
    },
}

impl Event {
    /// The event's time, ns.
    pub fn t_ns(&self) -> u64 {
        match self {
            Event::Accel { t_ns, .. }
            | Event::Encoder { t_ns, .. }
            | Event::Reference { t_ns, .. }
            | Event::Truth { t_ns, .. } => *t_ns,
        }
    }
}

const STREAMS: usize = 4;

fn stream_of(kind: TopicKind) -> Option<usize> {
    match kind {
        TopicKind::Accel | TopicKind::AccelBlock => Some(0),
        TopicKind::Encoder => Some(1),
        TopicKind::Reference => Some(2),
        TopicKind::Truth => Some(3),
        TopicKind::Estimate | TopicKind::EstimateBlock => None,
    }
}

/// One strut's accel, encoder, reference and truth samples merged in time order, for a fusion
/// driver. Equal times come in the order accel, encoder, reference, truth (within a topic: file
/// order). Estimates are not events (read them with [`read_estimates`]).
///
/// Memory: the file is read in file order; an event is released as soon as no other stream can
/// still produce an earlier one. That is known from the summary's per-channel message counts
/// (complete files) and from each topic's monotonic time, so memory is bounded by how far the
/// file order strays from time order (one block, for files of [`crate::RunWriter`]). A file
/// without a summary (truncated, or from a writer that could not seek) only learns at its end
/// that a stream is over, so a stream that stops early makes the others wait in memory.
///
/// Errors end the iteration after every event read intact before them has been yielded.
pub struct StrutEvents {
    dec: Source,
    strut: String,
    queues: [VecDeque<Event>; STREAMS],
    last_t: [Option<u64>; STREAMS],
    /// Messages still to come per channel id (from the summary), keyed by topic.
    remaining: Option<HashMap<String, u64>>,
    /// Topics of each stream (from the summary).
    stream_topics: [Vec<String>; STREAMS],
    seen_strut: bool,
    ended: bool,
    pending_err: Option<IoError>,
    truncated: Option<IoError>,
    allow_truncated: bool,
}

fn read_summary(path: &Path) -> Option<mcap::Summary> {
    use mcap::sans_io::{SummaryReadEvent, SummaryReader};
    let mut file = File::open(path).ok()?;
    // A corrupt length cannot ask for more than the file holds.
    let len = usize::try_from(file.metadata().ok()?.len())
        .unwrap_or(usize::MAX)
        .max(1);
    let mut reader = SummaryReader::new_with_options(
        mcap::sans_io::summary_reader::SummaryReaderOptions::default()
            .with_file_size(len as u64)
            .with_record_length_limit(record_length_limit(len as u64)),
    );
    while let Some(event) = reader.next_event() {
        match event.ok()? {
            SummaryReadEvent::ReadRequest(need) => {
                let n = file.read(reader.insert(need.min(len))).ok()?;
                reader.notify_read(n);
            }
            SummaryReadEvent::SeekRequest(to) => {
                let pos = file.seek(to).ok()?;
                reader.notify_seeked(pos);
            }
        }
    }
    reader.finish()
}

/// Opens the merged event stream of `strut`.
pub fn events(
    path: impl AsRef<Path>,
    strut: &str,
    opts: &ReadOptions,
) -> Result<StrutEvents, IoError> {
    let path = path.as_ref();
    let dec = Decoder::open(path, Some(strut), opts)?;
    let mut remaining = None;
    let mut stream_topics: [Vec<String>; STREAMS] = Default::default();
    if let Some(summary) = read_summary(path)
        && let Some(stats) = &summary.stats
    {
        let mut rem = HashMap::new();
        for (id, ch) in &summary.channels {
            let Some((s, kind)) = schema::parse_topic(&ch.topic) else {
                continue;
            };
            let decimated = ch
                .metadata
                .get(schema::CHANNEL_ROLE_KEY)
                .map(String::as_str)
                == Some(schema::ROLE_DECIMATED);
            if s != strut || (kind == TopicKind::Accel && decimated) {
                continue;
            }
            if let Some(k) = stream_of(kind) {
                stream_topics[k].push(ch.topic.clone());
                let n = stats.channel_message_counts.get(id).copied().unwrap_or(0);
                *rem.entry(ch.topic.clone()).or_insert(0) += n;
            }
        }
        remaining = Some(rem);
    }
    Ok(StrutEvents {
        dec: Source::new(dec, opts.background)?,
        strut: strut.to_owned(),
        queues: Default::default(),
        last_t: [None; STREAMS],
        remaining,
        stream_topics,
        seen_strut: false,
        ended: false,
        pending_err: None,
        truncated: None,
        allow_truncated: opts.allow_truncated,
    })
}

impl StrutEvents {
    /// The strut whose events these are.
    pub fn strut(&self) -> &str {
        &self.strut
    }

    /// Events read from the file but not yet yielded (the merge's look-ahead).
    pub fn buffered(&self) -> usize {
        self.queues.iter().map(VecDeque::len).sum()
    }

    /// With `allow_truncated`: the truncation that ended reading, once the iterator is done.
    pub fn truncated(&self) -> Option<&IoError> {
        self.truncated.as_ref()
    }

    /// The strut's user metadata read so far (all of it once the first event is out, for files
    /// of [`crate::RunWriter`], which writes the records first).
    pub fn metadata(&self) -> Vec<(String, String)> {
        self.dec.strut_metadata(&self.strut)
    }

    fn finished(&self, k: usize) -> bool {
        match &self.remaining {
            None => false,
            Some(rem) => self.stream_topics[k]
                .iter()
                .all(|t| rem.get(t).copied().unwrap_or(0) == 0),
        }
    }

    fn try_emit(&mut self) -> Option<Event> {
        let mut best: Option<(u64, usize)> = None;
        for (k, q) in self.queues.iter().enumerate() {
            if let Some(e) = q.front() {
                let t = e.t_ns();
                if best.is_none_or(|(bt, _)| t < bt) {
                    best = Some((t, k));
                }
            }
        }
        let (t, k) = best?;
        if !self.ended {
            for j in 0..STREAMS {
                if j == k || !self.queues[j].is_empty() || self.finished(j) {
                    continue;
                }
                let safe = self.last_t[j].is_some_and(|lj| lj > t || (lj == t && j > k));
                if !safe {
                    return None;
                }
            }
        }
        self.queues[k].pop_front()
    }

    fn push(&mut self, chan: &ChannelInfo, item: Item) {
        let Some((_, kind)) = &chan.role else { return };
        let Some(k) = stream_of(*kind) else { return };
        if let Some(rem) = self.remaining.as_mut()
            && let Some(n) = rem.get_mut(&chan.topic)
        {
            *n = n.saturating_sub(1);
        }
        let q = &mut self.queues[k];
        match item {
            Item::Accel(t_ns, sample) => q.push_back(Event::Accel { t_ns, sample }),
            Item::Block(b) => {
                for i in 0..b.len() {
                    if let Some(sample) = b.sample(i) {
                        q.push_back(Event::Accel {
                            t_ns: b.t_ns(i),
                            sample,
                        });
                    }
                }
            }
            Item::Encoder(t_ns, sample) => q.push_back(Event::Encoder { t_ns, sample }),
            Item::Reference(t_ns, sample) => q.push_back(Event::Reference { t_ns, sample }),
            Item::Truth(t_ns, sample) => q.push_back(Event::Truth { t_ns, sample }),
            Item::Estimate(..) | Item::EstimateBlock(_) => return,
        }
        if let Some(e) = q.back() {
            self.last_t[k] = Some(e.t_ns());
        }
    }
}

impl Iterator for StrutEvents {
    type Item = Result<Event, IoError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(e) = self.try_emit() {
                return Some(Ok(e));
            }
            if self.ended {
                return self.pending_err.take().map(Err);
            }
            match self.dec.next() {
                None => {
                    self.ended = true;
                    let has_channel = self
                        .dec
                        .parts()
                        .2
                        .iter()
                        .any(|c| c.role.as_ref().is_some_and(|(s, _)| *s == self.strut));
                    if !self.seen_strut && !has_channel {
                        self.pending_err = Some(self.dec.not_found(Some(&self.strut)));
                    }
                }
                Some(Err(e)) => {
                    self.ended = true;
                    if self.allow_truncated && matches!(e, IoError::Truncated { .. }) {
                        self.truncated = Some(e);
                    } else {
                        self.pending_err = Some(e);
                    }
                }
                Some(Ok((chan, item))) => {
                    self.seen_strut = true;
                    self.push(&chan, item);
                }
            }
        }
    }
}
