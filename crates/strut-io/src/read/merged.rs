//! Merged events: [`StrutEvents`], one strut's streams merged in time order with bounded memory ([`events`]).

use super::ReadOptions;
use super::decoding::Decoder;
use super::decoding::Item;
use super::feed::Source;
use super::records::ChannelInfo;
use super::records::record_length_limit;
use crate::error::IoError;
use crate::schema;
use crate::schema::AccelSample;
use crate::schema::EncoderSample;
use crate::schema::ReferenceSample;
use crate::schema::TopicKind;
use crate::schema::TruthSample;
use std::collections::HashMap;
use std::collections::VecDeque;
use std::fs::File;
use std::io::Read;
use std::io::Seek;
use std::path::Path;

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
    /// A sample its reader dropped because its stamp went back on its stream (a ROS 2 bag's
    /// stamps, `docs/ros2.md`; a strut run file has none): not a sample of the run, nothing to
    /// write. It comes right after the last sample kept on its stream, whose time `t_ns` is.
    /// The streaming fuse counts it in `out_of_order` and flags the estimate that the core's
    /// driver flags when it drops an out-of-order event (`flags::OUT_OF_ORDER`).
    OutOfOrder {
        /// The time of the last sample kept on the stream, ns.
        t_ns: u64,
        /// Its stream: [`TopicKind::Accel`], [`TopicKind::Encoder`] or
        /// [`TopicKind::Reference`].
        stream: TopicKind,
    },
}

impl Event {
    /// The event's time, ns.
    pub fn t_ns(&self) -> u64 {
        match self {
            Event::Accel { t_ns, .. }
            | Event::Encoder { t_ns, .. }
            | Event::Reference { t_ns, .. }
            | Event::Truth { t_ns, .. }
            | Event::OutOfOrder { t_ns, .. } => *t_ns,
        }
    }
}

pub(super) const STREAMS: usize = 4;

pub(super) fn stream_of(kind: TopicKind) -> Option<usize> {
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
/// order). Estimates are not events (read them with [`read_estimates`](super::read_estimates)).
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

pub(super) fn read_summary(path: &Path) -> Option<mcap::Summary> {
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

    pub(super) fn finished(&self, k: usize) -> bool {
        match &self.remaining {
            None => false,
            Some(rem) => self.stream_topics[k]
                .iter()
                .all(|t| rem.get(t).copied().unwrap_or(0) == 0),
        }
    }

    pub(super) fn try_emit(&mut self) -> Option<Event> {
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

    pub(super) fn push(&mut self, chan: &ChannelInfo, item: Item) {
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
