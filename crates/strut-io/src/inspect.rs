//! [`inspect`]: a one-pass summary of any MCAP file, for the `info` command.

use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::error::IoError;
use crate::read::{ChannelInfo, Item, Raw, RawReader, ReadOptions, decode};
use crate::schema::{self, TopicKind};

/// Number of intervals averaged before gaps are counted.
const GAP_WARMUP: u64 = 8;
/// An interval longer than this many running-mean periods is a gap.
const GAP_FACTOR: f64 = 2.0;

/// What [`inspect`] found on one topic.
#[derive(Debug, Clone, PartialEq, Default)]
#[non_exhaustive]
pub struct TopicInfo {
    /// The topic.
    pub topic: String,
    /// Its schema name (empty for a schemaless channel).
    pub schema_name: String,
    /// Its message encoding.
    pub message_encoding: String,
    /// `(strut, kind)` when it is a strut topic.
    pub role: Option<(String, TopicKind)>,
    /// A decimated plotting copy of `/S/accel_block` (not fused) or of `/S/estimate_block`.
    pub decimated: bool,
    /// Messages.
    pub messages: u64,
    /// Samples (messages, or the samples of the blocks on `/S/accel_block`).
    pub samples: u64,
    /// Samples with `valid: false` (strut topics).
    pub invalid_samples: u64,
    /// Time of the first sample, ns.
    pub first_ns: Option<u64>,
    /// Time of the last sample, ns.
    pub last_ns: Option<u64>,
    /// Samples whose time equals the one before.
    pub duplicates: u64,
    /// Samples earlier than the one before.
    pub backwards: u64,
    /// Intervals longer than twice the running mean period (after 8 intervals).
    pub gaps: u64,
    /// Longest interval between samples, ns.
    pub max_gap_ns: u64,
    /// Messages that did not match their schema.
    pub decode_errors: u64,
    /// The first of those errors.
    pub first_decode_error: Option<String>,
    mean_dt: f64,
    intervals: u64,
}

impl TopicInfo {
    /// Time from the first to the last sample, ns.
    pub fn duration_ns(&self) -> u64 {
        match (self.first_ns, self.last_ns) {
            (Some(a), Some(b)) => b.saturating_sub(a),
            _ => 0,
        }
    }

    /// Mean sample rate, Hz, when there are two samples or more over a non-zero duration.
    pub fn rate_hz(&self) -> Option<f64> {
        let d = self.duration_ns();
        (self.samples > 1 && d > 0).then(|| (self.samples - 1) as f64 / (d as f64 * 1e-9))
    }

    fn sample_at(&mut self, t: u64) {
        if let Some(prev) = self.last_ns {
            if t < prev {
                self.backwards += 1;
            } else {
                if t == prev {
                    self.duplicates += 1;
                }
                let dt = t - prev;
                self.max_gap_ns = self.max_gap_ns.max(dt);
                let dtf = dt as f64;
                if self.intervals >= GAP_WARMUP && dtf > GAP_FACTOR * self.mean_dt {
                    self.gaps += 1;
                } else {
                    self.intervals += 1;
                    let w = if self.intervals <= GAP_WARMUP {
                        1.0 / self.intervals as f64
                    } else {
                        0.05
                    };
                    self.mean_dt += w * (dtf - self.mean_dt);
                }
            }
        }
        if self.first_ns.is_none() {
            self.first_ns = Some(t);
        }
        self.samples += 1;
        self.last_ns = Some(self.last_ns.map_or(t, |p| p.max(t)));
    }
}

/// A summary of a file: topics, counts, rates, duration, gaps, invalid samples, struts.
#[derive(Debug, Default)]
#[non_exhaustive]
pub struct Inspection {
    /// The file.
    pub path: PathBuf,
    /// Its size, bytes.
    pub size_bytes: u64,
    /// The `library` field of its MCAP header.
    pub library: String,
    /// Strut names (the `strut_kf.struts` list, then any other strut with a channel).
    pub struts: Vec<String>,
    /// Every channel, in file order.
    pub topics: Vec<TopicInfo>,
    /// Every metadata record: `(name, key/values)`.
    pub metadata: Vec<(String, Vec<(String, String)>)>,
    /// What stopped the reading early (a cut, a CRC mismatch), if anything.
    pub problem: Option<IoError>,
}

impl Inspection {
    /// Earliest sample time of any topic, ns.
    pub fn start_ns(&self) -> Option<u64> {
        self.topics.iter().filter_map(|t| t.first_ns).min()
    }
    /// Latest sample time of any topic, ns.
    pub fn end_ns(&self) -> Option<u64> {
        self.topics.iter().filter_map(|t| t.last_ns).max()
    }
    /// From the first to the last sample of the file, ns.
    pub fn duration_ns(&self) -> u64 {
        match (self.start_ns(), self.end_ns()) {
            (Some(a), Some(b)) => b.saturating_sub(a),
            _ => 0,
        }
    }
    /// Whether the file was read to its end magic without a problem.
    pub fn complete(&self) -> bool {
        self.problem.is_none()
    }
    /// The topic named `topic`.
    pub fn topic(&self, topic: &str) -> Option<&TopicInfo> {
        self.topics.iter().find(|t| t.topic == topic)
    }
}

impl fmt::Display for Inspection {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "file:     {} ({} bytes)",
            self.path.display(),
            self.size_bytes
        )?;
        writeln!(f, "library:  {}", self.library)?;
        writeln!(
            f,
            "struts:   {}",
            if self.struts.is_empty() {
                "(none)".to_owned()
            } else {
                self.struts.join(", ")
            }
        )?;
        writeln!(f, "duration: {:.6} s", self.duration_ns() as f64 * 1e-9)?;
        writeln!(
            f,
            "{:<28} {:<26} {:>10} {:>10} {:>11} {:>8} {:>6} {:>5} {:>12}",
            "topic",
            "schema",
            "messages",
            "samples",
            "rate_hz",
            "invalid",
            "gaps",
            "dup",
            "max_gap_ms"
        )?;
        for t in &self.topics {
            let rate = t
                .rate_hz()
                .map_or_else(|| "-".to_owned(), |r| format!("{r:.3}"));
            let name = if t.decimated {
                format!("{} (decimated)", t.topic)
            } else {
                t.topic.clone()
            };
            writeln!(
                f,
                "{:<28} {:<26} {:>10} {:>10} {:>11} {:>8} {:>6} {:>5} {:>12.3}",
                name,
                t.schema_name,
                t.messages,
                t.samples,
                rate,
                t.invalid_samples,
                t.gaps,
                t.duplicates,
                t.max_gap_ns as f64 * 1e-6
            )?;
            if t.backwards > 0 {
                writeln!(f, "  {} samples go back in time", t.backwards)?;
            }
            if let Some(e) = &t.first_decode_error {
                writeln!(
                    f,
                    "  {} messages do not match the schema; first: {e}",
                    t.decode_errors
                )?;
            }
        }
        for (name, kv) in &self.metadata {
            writeln!(f, "metadata {name}:")?;
            for (k, v) in kv {
                writeln!(f, "  {k} = {v}")?;
            }
        }
        match &self.problem {
            Some(p) => writeln!(f, "problem:  {p}"),
            None => writeln!(f, "complete: yes"),
        }
    }
}

/// Reads a whole MCAP file once and summarises it. Works on any MCAP, strut file or not; a
/// truncated or corrupt file gives what was read before the problem, with
/// [`Inspection::problem`] set. Fails only when the file cannot be opened, is empty, is not
/// a file, or breaks before its first record.
pub fn inspect(path: impl AsRef<Path>) -> Result<Inspection, IoError> {
    let path = path.as_ref();
    let (_, size) = crate::read::open(path)?;
    let mut raw = RawReader::open(path, &ReadOptions::default())?;
    let mut out = Inspection {
        path: path.to_path_buf(),
        size_bytes: size,
        ..Inspection::default()
    };
    let mut infos: Vec<(Arc<ChannelInfo>, TopicInfo)> = Vec::new();
    let mut buf = Vec::new();
    let mut records = 0u64;
    let mut struts_list: Vec<String> = Vec::new();
    while let Some(r) = raw.next(&mut buf) {
        let raw_item = match r {
            Ok(x) => x,
            Err(e) => {
                if records == 0 && !matches!(e, IoError::Truncated { .. }) {
                    return Err(e);
                }
                out.problem = Some(e);
                break;
            }
        };
        records += 1;
        match raw_item {
            Raw::Header { library } => out.library = library,
            Raw::Metadata(m) => {
                if m.name == schema::RUN_METADATA
                    && let Some(l) = m.metadata.get(schema::KEY_STRUTS)
                {
                    struts_list.extend(l.split(',').filter(|s| !s.is_empty()).map(str::to_owned));
                }
                out.metadata
                    .push((m.name, m.metadata.into_iter().collect()));
            }
            Raw::Message {
                chan,
                sequence,
                log_time,
            } => {
                let i = if let Some(i) = infos.iter().position(|(c, _)| Arc::ptr_eq(c, &chan)) {
                    i
                } else {
                    infos.push((Arc::clone(&chan), TopicInfo::default()));
                    infos.len() - 1
                };
                let info = &mut infos[i].1;
                info.messages += 1;
                let Some((_, kind)) = &chan.role else {
                    info.sample_at(log_time);
                    continue;
                };
                match decode(path, *kind, &chan.topic, sequence, log_time, &buf) {
                    Ok(item) => count_item(info, &item),
                    Err(e) => {
                        info.decode_errors += 1;
                        if info.first_decode_error.is_none() {
                            info.first_decode_error = Some(e.to_string());
                        }
                        info.sample_at(log_time);
                    }
                }
            }
        }
    }
    for c in &raw.seen {
        if !infos.iter().any(|(x, _)| Arc::ptr_eq(x, c)) {
            infos.push((Arc::clone(c), TopicInfo::default()));
        }
    }
    // File order of the channel records.
    infos.sort_by_key(|(c, _)| {
        raw.seen
            .iter()
            .position(|x| Arc::ptr_eq(x, c))
            .unwrap_or(usize::MAX)
    });
    for (c, mut info) in infos {
        info.topic.clone_from(&c.topic);
        info.schema_name.clone_from(&c.schema_name);
        info.message_encoding.clone_from(&c.message_encoding);
        info.role.clone_from(&c.role);
        info.decimated = c.decimated;
        if let Some((s, _)) = &c.role
            && !struts_list.contains(s)
        {
            struts_list.push(s.clone());
        }
        out.topics.push(info);
    }
    let mut struts = Vec::new();
    for s in struts_list {
        if !struts.contains(&s) {
            struts.push(s);
        }
    }
    out.struts = struts;
    Ok(out)
}

fn count_item(info: &mut TopicInfo, item: &Item) {
    match item {
        Item::Accel(t, s) => {
            info.invalid_samples += u64::from(!s.valid);
            info.sample_at(*t);
        }
        Item::Block(b) => {
            for i in 0..b.len() {
                info.invalid_samples += u64::from(!b.valid[i]);
                info.sample_at(b.t_ns(i));
            }
        }
        Item::Encoder(t, s) => {
            info.invalid_samples += u64::from(!s.valid);
            info.sample_at(*t);
        }
        Item::Reference(t, s) => {
            info.invalid_samples += u64::from(!s.valid);
            info.sample_at(*t);
        }
        Item::Truth(t, _) | Item::Estimate(t, _) => info.sample_at(*t),
        Item::EstimateBlock(v) => {
            for (t, _) in v {
                info.sample_at(*t);
            }
        }
    }
}
