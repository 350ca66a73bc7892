//! A decoder on its own thread: decoded items handed over in batches through a bounded queue, so that decoding overlaps the caller's work.

use super::decoding::Decoder;
use super::decoding::Item;
use super::decoding::not_found_in;
use super::decoding::strut_metadata_of;
use super::records::ChannelInfo;
use crate::error::IoError;
use mcap::records::Metadata;
use std::path::Path;
use std::path::PathBuf;
use std::sync::Arc;

/// What the decoding thread hands over, in file order.
pub(super) enum Fed {
    Item(Arc<ChannelInfo>, Item),
    Metadata(Metadata),
    Channel(Arc<ChannelInfo>),
    Err(IoError),
}

/// Decoded messages per batch at most, and samples per batch at most (a block counts its
/// samples), so that the queue holds a bounded number of samples.
pub(crate) const FEED_ITEMS: usize = 256;
pub(crate) const FEED_SAMPLES: usize = 8192;
/// Batches in flight.
pub(crate) const FEED_QUEUE: usize = 4;

/// What a decoding thread runs: each call appends what comes next, in order, and says how
/// many samples that held (a block counts its samples) and whether it was the end.
pub(crate) trait Produce: Send + 'static {
    /// What it hands over.
    type Out: Send + 'static;
    /// Appends the next records to `out`: `(samples appended, done)`.
    fn produce(&mut self, out: &mut Vec<Self::Out>) -> (usize, bool);
}

/// Runs `p` to its end, sending its output in batches of at most [`FEED_ITEMS`] records and
/// [`FEED_SAMPLES`] samples; stops when the receiver has gone.
pub(crate) fn feed<P: Produce>(mut p: P, tx: &std::sync::mpsc::SyncSender<Vec<P::Out>>) {
    let mut batch = Vec::with_capacity(FEED_ITEMS);
    let mut samples = 0usize;
    loop {
        let (n, end) = p.produce(&mut batch);
        samples += n;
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

/// The receiving side of [`feed`] on its own thread: the records one by one.
pub(crate) struct Batches<T> {
    rx: std::sync::mpsc::Receiver<Vec<T>>,
    batch: std::vec::IntoIter<T>,
}

impl<T> Batches<T> {
    /// The next record; `None` once the thread is done.
    pub(crate) fn next(&mut self) -> Option<T> {
        loop {
            if let Some(x) = self.batch.next() {
                return Some(x);
            }
            self.batch = self.rx.recv().ok()?.into_iter();
        }
    }
}

/// Starts [`feed`] of `p` on a thread (at most [`FEED_QUEUE`] batches in flight); `path`
/// names the input in an error.
pub(crate) fn spawn<P: Produce>(p: P, path: &Path) -> Result<Batches<P::Out>, IoError> {
    let (tx, rx) = std::sync::mpsc::sync_channel(FEED_QUEUE);
    std::thread::Builder::new()
        .name("strut-io reader".into())
        .spawn(move || feed(p, &tx))
        .map_err(|source| IoError::Io {
            path: path.to_path_buf(),
            source,
        })?;
    Ok(Batches {
        rx,
        batch: Vec::new().into_iter(),
    })
}

/// The strut decoder as a [`Produce`]r: its metadata and channel records go before the
/// message that followed them.
struct StrutFeed {
    dec: Decoder,
    n_meta: usize,
    n_seen: usize,
}

impl Produce for StrutFeed {
    type Out = Fed;
    fn produce(&mut self, batch: &mut Vec<Fed>) -> (usize, bool) {
        let dec = &mut self.dec;
        let r = dec.next();
        // Records read before this message go first.
        batch.extend(
            dec.metadata[self.n_meta..]
                .iter()
                .cloned()
                .map(Fed::Metadata),
        );
        self.n_meta = dec.metadata.len();
        batch.extend(
            dec.raw.seen[self.n_seen..]
                .iter()
                .cloned()
                .map(Fed::Channel),
        );
        self.n_seen = dec.raw.seen.len();
        match r {
            None => (0, true),
            Some(Err(e)) => {
                batch.push(Fed::Err(e));
                (0, true)
            }
            Some(Ok((chan, item))) => {
                let samples = match &item {
                    Item::Block(b) => b.len(),
                    Item::EstimateBlock(v) => v.len(),
                    _ => 1,
                };
                batch.push(Fed::Item(chan, item));
                (samples, false)
            }
        }
    }
}

/// The caller's side of a decoder on its own thread.
pub(super) struct Feed {
    path: PathBuf,
    rx: Batches<Fed>,
    metadata: Vec<Metadata>,
    seen: Vec<Arc<ChannelInfo>>,
}

impl Feed {
    pub(super) fn next(&mut self) -> Option<Result<(Arc<ChannelInfo>, Item), IoError>> {
        loop {
            match self.rx.next()? {
                Fed::Item(c, i) => return Some(Ok((c, i))),
                Fed::Err(e) => return Some(Err(e)),
                Fed::Metadata(m) => self.metadata.push(m),
                Fed::Channel(c) => self.seen.push(c),
            }
        }
    }
}

/// Where [`StrutEvents`] gets its decoded messages.
pub(super) enum Source {
    Direct(Box<Decoder>),
    Thread(Feed),
}

impl Source {
    pub(super) fn new(dec: Decoder, background: bool) -> Result<Source, IoError> {
        if !background {
            return Ok(Source::Direct(Box::new(dec)));
        }
        let path = dec.raw.path.clone();
        let rx = spawn(
            StrutFeed {
                dec,
                n_meta: 0,
                n_seen: 0,
            },
            &path,
        )?;
        Ok(Source::Thread(Feed {
            path,
            rx,
            metadata: Vec::new(),
            seen: Vec::new(),
        }))
    }

    pub(super) fn next(&mut self) -> Option<Result<(Arc<ChannelInfo>, Item), IoError>> {
        match self {
            Source::Direct(d) => d.next(),
            Source::Thread(f) => f.next(),
        }
    }

    pub(super) fn parts(&self) -> (&Path, &[Metadata], &[Arc<ChannelInfo>]) {
        match self {
            Source::Direct(d) => (&d.raw.path, &d.metadata, &d.raw.seen),
            Source::Thread(f) => (&f.path, &f.metadata, &f.seen),
        }
    }

    pub(super) fn not_found(&self, strut: Option<&str>) -> IoError {
        let (p, m, s) = self.parts();
        not_found_in(p, m, s, strut)
    }

    pub(super) fn strut_metadata(&self, strut: &str) -> Vec<(String, String)> {
        strut_metadata_of(self.parts().1, strut)
    }
}
