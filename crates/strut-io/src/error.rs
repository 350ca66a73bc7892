//! [`IoError`]: every failure of the reader and the writer, naming the file and, where it
//! applies, the topic, the message sequence and the time.

use std::fmt;
use std::path::PathBuf;

/// Where in a file reading stopped: bytes consumed, and the last message that was read intact.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Location {
    /// Bytes of the file the reader had consumed when it stopped.
    pub bytes_read: u64,
    /// The last message read intact: topic, sequence, `log_time` in ns.
    pub last_message: Option<(String, u32, u64)>,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "after {} bytes", self.bytes_read)?;
        match &self.last_message {
            Some((topic, seq, t)) => {
                write!(f, "; last intact message: {topic} sequence {seq} at {t} ns")
            }
            None => write!(f, "; no message was read intact"),
        }
    }
}

/// An error of the MCAP run format's reader or writer.
#[derive(Debug)]
#[non_exhaustive]
pub enum IoError {
    /// The path could not be opened or created (missing, no permission, …).
    Open {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The path names a directory or something else that is not a regular file.
    NotAFile {
        /// The path.
        path: PathBuf,
    },
    /// The file has no bytes at all.
    Empty {
        /// The file.
        path: PathBuf,
    },
    /// Reading, writing or syncing failed.
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The file ends before its end magic: it was cut (a recorder killed mid-write, a partial
    /// copy). What comes before [`Location`] is intact; `allow_truncated` returns it.
    Truncated {
        /// The file.
        path: PathBuf,
        /// Where the intact part ends.
        at: Location,
        /// What the MCAP layer saw at the cut.
        source: mcap::McapError,
    },
    /// The file is not well-formed MCAP (bad magic, CRC mismatch, bad record).
    Mcap {
        /// The file.
        path: PathBuf,
        /// Where the reader was.
        at: Location,
        /// The MCAP library's error.
        source: mcap::McapError,
    },
    /// A strut topic's channel does not have the format's schema or encodings.
    Schema {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// What is wrong.
        detail: String,
    },
    /// A message does not match its schema (missing field, wrong type, inconsistent columns).
    Decode {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// The message's sequence number.
        sequence: u32,
        /// The message's `log_time`, ns.
        log_time: u64,
        /// What is wrong.
        detail: String,
    },
    /// A topic's time went backwards (a sample earlier than the one before it).
    TimeWentBack {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// The offending message's sequence number.
        sequence: u32,
        /// Time of the sample before, ns.
        previous_ns: u64,
        /// Time of the offending sample, ns.
        t_ns: u64,
    },
    /// Two samples of a topic share a timestamp, and [`crate::ReadOptions::duplicates`] is
    /// [`crate::DuplicatePolicy::Reject`].
    DuplicateTime {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// The second message's sequence number.
        sequence: u32,
        /// The shared time, ns.
        t_ns: u64,
    },
    /// The file holds no strut topic at all (a foreign MCAP).
    NoStrut {
        /// The file.
        path: PathBuf,
        /// What it holds: `topic (schema)` for every channel.
        topics: Vec<String>,
    },
    /// The requested strut is not in the file.
    StrutNotFound {
        /// The file.
        path: PathBuf,
        /// The strut asked for.
        strut: String,
        /// The struts the file has.
        available: Vec<String>,
    },
    /// A strut has samples both on an unmarked `/S/accel` and on `/S/accel_block`, so the reader
    /// cannot tell which to fuse.
    AmbiguousAccel {
        /// The file.
        path: PathBuf,
        /// The strut.
        strut: String,
    },
    /// A strut has estimates both on an unmarked `/S/estimate` and on `/S/estimate_block`, so
    /// the reader cannot tell which is the full series.
    AmbiguousEstimate {
        /// The file.
        path: PathBuf,
        /// The strut.
        strut: String,
    },
    /// The writer was given something it cannot write (bad strut name, unknown strut, time
    /// going backwards, reserved metadata key, non-finite truth, mismatched block columns, use
    /// after `finish`).
    InvalidInput {
        /// The file being written.
        path: PathBuf,
        /// What is wrong.
        detail: String,
    },
    /// A ROS 2 bag (or a directory) cannot be read as a run with the mapping given: not a
    /// bag, a topic or joint that is not there (the message lists what is), a bad mapping.
    Ros2 {
        /// The bag, its file or the mapping file.
        path: PathBuf,
        /// What is wrong.
        detail: String,
    },
}

impl fmt::Display for IoError {
    #[allow(clippy::too_many_lines)] // one arm a variant
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            IoError::Open { path, source } => {
                write!(f, "{}: cannot open: {source}", path.display())
            }
            IoError::NotAFile { path } => {
                write!(f, "{}: not a regular file (a directory?)", path.display())
            }
            IoError::Empty { path } => write!(f, "{}: empty file (0 bytes)", path.display()),
            IoError::Io { path, source } => write!(f, "{}: I/O error: {source}", path.display()),
            IoError::Truncated { path, at, source } => write!(
                f,
                "{}: truncated MCAP file, broken {at} ({source})",
                path.display()
            ),
            IoError::Mcap { path, at, source } => {
                if matches!(source, mcap::McapError::BadMagic) {
                    write!(
                        f,
                        "{}: not an MCAP file (it does not start with the MCAP magic)",
                        path.display()
                    )
                } else {
                    write!(f, "{}: invalid MCAP {at}: {source}", path.display())
                }
            }
            IoError::Schema {
                path,
                topic,
                detail,
            } => write!(f, "{}: topic {topic}: {detail}", path.display()),
            IoError::Decode {
                path,
                topic,
                sequence,
                log_time,
                detail,
            } => write!(
                f,
                "{}: topic {topic} sequence {sequence} (log_time {log_time} ns): message does not match its schema: {detail}",
                path.display()
            ),
            IoError::TimeWentBack {
                path,
                topic,
                sequence,
                previous_ns,
                t_ns,
            } => write!(
                f,
                "{}: topic {topic} sequence {sequence}: time went backwards from {previous_ns} ns to {t_ns} ns",
                path.display()
            ),
            IoError::DuplicateTime {
                path,
                topic,
                sequence,
                t_ns,
            } => write!(
                f,
                "{}: topic {topic} sequence {sequence}: duplicate timestamp {t_ns} ns",
                path.display()
            ),
            IoError::NoStrut { path, topics } => {
                write!(
                    f,
                    "{}: no strut topics (/<strut>/accel, /<strut>/encoder, …); the file has ",
                    path.display()
                )?;
                if topics.is_empty() {
                    write!(f, "no channels")
                } else {
                    write!(f, "{}", topics.join(", "))
                }
            }
            IoError::StrutNotFound {
                path,
                strut,
                available,
            } => write!(
                f,
                "{}: no strut named {strut:?}; the file has: {}",
                path.display(),
                if available.is_empty() {
                    "none".to_owned()
                } else {
                    available.join(", ")
                }
            ),
            IoError::AmbiguousAccel { path, strut } => write!(
                f,
                "{}: strut {strut}: samples on both /{strut}/accel (not marked {}={}) and /{strut}/accel_block",
                path.display(),
                crate::schema::CHANNEL_ROLE_KEY,
                crate::schema::ROLE_DECIMATED
            ),
            IoError::AmbiguousEstimate { path, strut } => write!(
                f,
                "{}: strut {strut}: estimates on both /{strut}/estimate (not marked {}={}) and /{strut}/estimate_block",
                path.display(),
                crate::schema::CHANNEL_ROLE_KEY,
                crate::schema::ROLE_DECIMATED
            ),
            IoError::InvalidInput { path, detail } | IoError::Ros2 { path, detail } => {
                write!(f, "{}: {detail}", path.display())
            }
        }
    }
}

impl std::error::Error for IoError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            IoError::Open { source, .. } | IoError::Io { source, .. } => Some(source),
            IoError::Truncated { source, .. } | IoError::Mcap { source, .. } => Some(source),
            _ => None,
        }
    }
}

impl IoError {
    /// The file the error is about.
    pub fn path(&self) -> &std::path::Path {
        match self {
            IoError::Open { path, .. }
            | IoError::NotAFile { path }
            | IoError::Empty { path }
            | IoError::Io { path, .. }
            | IoError::Truncated { path, .. }
            | IoError::Mcap { path, .. }
            | IoError::Schema { path, .. }
            | IoError::Decode { path, .. }
            | IoError::TimeWentBack { path, .. }
            | IoError::DuplicateTime { path, .. }
            | IoError::NoStrut { path, .. }
            | IoError::StrutNotFound { path, .. }
            | IoError::AmbiguousAccel { path, .. }
            | IoError::AmbiguousEstimate { path, .. }
            | IoError::InvalidInput { path, .. }
            | IoError::Ros2 { path, .. } => path,
        }
    }
}
