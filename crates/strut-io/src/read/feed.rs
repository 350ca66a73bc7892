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
pub(super) const FEED_ITEMS: usize = 256;
pub(super) const FEED_SAMPLES: usize = 8192;
/// Batches in flight.
pub(super) const FEED_QUEUE: usize = 4;

pub(super) fn feed(mut dec: Decoder, tx: &std::sync::mpsc::SyncSender<Vec<Fed>>) {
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
pub(super) struct Feed {
    path: PathBuf,
    rx: std::sync::mpsc::Receiver<Vec<Fed>>,
    batch: std::vec::IntoIter<Fed>,
    metadata: Vec<Metadata>,
    seen: Vec<Arc<ChannelInfo>>,
}

impl Feed {
    pub(super) fn next(&mut self) -> Option<Result<(Arc<ChannelInfo>, Item), IoError>> {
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
