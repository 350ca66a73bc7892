//! The record layer: a streaming reader of MCAP records over mcap's sans-io `LinearReader`, with the file's bounds checked (record lengths, the magic, truncation).

use super::ReadOptions;
use crate::error::IoError;
use crate::error::Location;
use crate::schema;
use crate::schema::TopicKind;
use mcap::McapError;
use mcap::records::Metadata;
use mcap::records::Record;
use mcap::records::op;
use mcap::sans_io::LinearReadEvent;
use mcap::sans_io::LinearReader;
use mcap::sans_io::LinearReaderOptions;
use std::collections::BTreeMap;
use std::collections::HashMap;
use std::fs::File;
use std::io::Read;
use std::path::Path;
use std::path::PathBuf;
use std::sync::Arc;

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
pub(super) const MCAP_MAGIC_LEN: u64 = 8;

pub(super) fn record_length_limit(file_len: u64) -> usize {
    const MIN: u64 = 64 << 20;
    const MAX: u64 = 4 << 30;
    usize::try_from(file_len.saturating_mul(64).clamp(MIN, MAX)).unwrap_or(usize::MAX)
}

/// The channel `id` of `channels` (indexed by id).
fn channel(channels: &[Option<Arc<ChannelInfo>>], id: u16) -> Option<&Arc<ChannelInfo>> {
    channels.get(usize::from(id))?.as_ref()
}

fn set_channel(channels: &mut Vec<Option<Arc<ChannelInfo>>>, id: u16, info: Arc<ChannelInfo>) {
    let i = usize::from(id);
    if channels.len() <= i {
        channels.resize(i + 1, None);
    }
    channels[i] = Some(info);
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
    /// Each channel by its id (a file has a few, numbered from 0 or 1: indexed, not hashed,
    /// as every message looks its channel up).
    channels: Vec<Option<Arc<ChannelInfo>>>,
    pub bytes_read: u64,
    /// Length of the file when opened: no read request is granted more than what is left,
    /// so a corrupt record length cannot make the reader allocate beyond the file's size.
    file_len: u64,
    eof: bool,
    done: bool,
    past_data_end: bool,
    /// The last message: its channel, sequence and log time (the topic is copied only into an
    /// error's [`Location`]).
    last: Option<(Arc<ChannelInfo>, u32, u64)>,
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
            channels: Vec::new(),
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
            last_message: self.last_message(),
        }
    }

    fn last_message(&self) -> Option<(String, u32, u64)> {
        self.last
            .as_ref()
            .map(|(c, seq, t)| (c.topic.clone(), *seq, *t))
    }

    pub(super) fn mcap_error(&self, source: McapError) -> IoError {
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

    pub(super) fn classify(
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
        // A ROS 2 channel (CDR messages or a `ros2msg` schema) is never a strut topic, whatever
        // its name: a bag may have a topic `/strut/accel` of type `sensor_msgs/msg/Imu`.
        let ros2 = message_encoding == crate::ros2::ROS2_MESSAGE_ENCODING
            || schema_encoding == crate::ros2::ROS2_SCHEMA_ENCODING;
        let role = schema::parse_topic(topic).filter(|_| !self.foreign && !ros2);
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

    pub(super) fn next_inner(&mut self, buf: &mut Vec<u8>) -> Option<Result<Raw, IoError>> {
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
                                    last_message: self.last_message(),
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
                            if channel(&self.channels, c.id).is_some() {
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
                            set_channel(&mut self.channels, c.id, info);
                        }
                        Record::Message { header, data } => {
                            let Some(chan) = channel(&self.channels, header.channel_id) else {
                                return Some(Err(self.mcap_error(McapError::UnknownChannel(
                                    header.sequence,
                                    header.channel_id,
                                ))));
                            };
                            let chan = Arc::clone(chan);
                            buf.clear();
                            buf.extend_from_slice(&data);
                            self.last = Some((Arc::clone(&chan), header.sequence, header.log_time));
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
