//! Where [`crate::RunWriter`] puts its records: the mcap writer on the calling thread, or on a
//! second thread that frames, compresses and writes while the caller goes on.
//!
//! The background sink batches messages into 64 KiB buffers sent through a bounded channel
//! (at most [`QUEUE`] batches in flight, buffers recycled), so memory stays flat however fast
//! the caller writes; the caller blocks when the compressor falls behind. Schema and channel
//! ids are assigned by the caller (as `mcap::Writer::add_schema` / `add_channel` would), so no
//! operation waits for an answer, and the file is byte for byte the one the direct sink writes.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::thread::JoinHandle;

use mcap::McapError;
use mcap::records::{MessageHeader, Metadata};

/// The mcap writer of a run file.
pub(crate) type McapWriter = mcap::Writer<BufWriter<File>>;

/// Bytes of messages a batch collects before it is handed to the writer thread.
const BATCH: usize = 64 * 1024;
/// Batches in flight between the caller and the writer thread.
const QUEUE: usize = 4;
/// Per-message header in a batch: channel id, sequence, log time, publish time, length.
const MSG_HEADER: usize = 2 + 4 + 8 + 8 + 4;

enum Op {
    Schema {
        id: u16,
        name: &'static str,
        encoding: &'static str,
        data: &'static str,
    },
    Channel {
        id: u16,
        schema_id: u16,
        topic: String,
        encoding: &'static str,
        metadata: BTreeMap<String, String>,
    },
    Metadata(Metadata),
    Messages(Vec<u8>),
    Finish,
}

fn apply(w: &mut McapWriter, op: Op) -> Result<(), McapError> {
    match op {
        Op::Schema {
            id,
            name,
            encoding,
            data,
        } => w
            .add_schema_with_id(id, name, encoding, data.as_bytes())
            .map(drop),
        Op::Channel {
            id,
            schema_id,
            topic,
            encoding,
            metadata,
        } => w
            .add_channel_with_id(id, schema_id, &topic, encoding, &metadata)
            .map(drop),
        Op::Metadata(m) => w.write_metadata(&m),
        Op::Messages(buf) => write_batch(w, &buf),
        Op::Finish => w.finish().map(drop),
    }
}

fn push_message(batch: &mut Vec<u8>, header: &MessageHeader, data: &[u8]) {
    batch.extend_from_slice(&header.channel_id.to_le_bytes());
    batch.extend_from_slice(&header.sequence.to_le_bytes());
    batch.extend_from_slice(&header.log_time.to_le_bytes());
    batch.extend_from_slice(&header.publish_time.to_le_bytes());
    batch.extend_from_slice(&(data.len() as u32).to_le_bytes());
    batch.extend_from_slice(data);
}

fn write_batch(w: &mut McapWriter, mut buf: &[u8]) -> Result<(), McapError> {
    fn take<const N: usize>(b: &mut &[u8]) -> [u8; N] {
        let (head, rest) = b.split_at(N);
        *b = rest;
        head.try_into().unwrap_or([0; N])
    }
    while buf.len() >= MSG_HEADER {
        let header = MessageHeader {
            channel_id: u16::from_le_bytes(take(&mut buf)),
            sequence: u32::from_le_bytes(take(&mut buf)),
            log_time: u64::from_le_bytes(take(&mut buf)),
            publish_time: u64::from_le_bytes(take(&mut buf)),
        };
        let len = u32::from_le_bytes(take(&mut buf)) as usize;
        let (data, rest) = buf.split_at(len.min(buf.len()));
        buf = rest;
        w.write_to_known_channel(&header, data)?;
    }
    Ok(())
}

/// The writer thread: applies the operations in order; hands the writer back after `Finish`.
/// When the caller goes away without `Finish`, the writer is dropped here, and its `Drop`
/// writes the summary, best effort.
fn run(
    mut w: McapWriter,
    rx: &Receiver<Op>,
    free: &SyncSender<Vec<u8>>,
) -> Result<Option<McapWriter>, McapError> {
    while let Ok(op) = rx.recv() {
        match op {
            Op::Messages(mut buf) => {
                write_batch(&mut w, &buf)?;
                buf.clear();
                match free.try_send(buf) {
                    Ok(()) | Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => {}
                }
            }
            Op::Finish => {
                w.finish()?;
                return Ok(Some(w));
            }
            op => apply(&mut w, op)?,
        }
    }
    Ok(None)
}

type Joined = Result<Option<McapWriter>, McapError>;

pub(crate) struct Background {
    tx: Option<SyncSender<Op>>,
    free: Receiver<Vec<u8>>,
    batch: Vec<u8>,
    handle: Option<JoinHandle<Joined>>,
}

/// The sink of a [`crate::RunWriter`].
pub(crate) enum Sink {
    /// The mcap writer, on the calling thread.
    Direct(Box<McapWriter>),
    /// The mcap writer on its own thread.
    Background(Background),
}

impl Sink {
    pub fn new(w: McapWriter, background: bool) -> Result<Sink, McapError> {
        if !background {
            return Ok(Sink::Direct(Box::new(w)));
        }
        let (tx, rx) = sync_channel::<Op>(QUEUE);
        let (free_tx, free) = sync_channel::<Vec<u8>>(QUEUE + 2);
        let handle = std::thread::Builder::new()
            .name("strut-io writer".into())
            .spawn(move || run(w, &rx, &free_tx))
            .map_err(McapError::Io)?;
        Ok(Sink::Background(Background {
            tx: Some(tx),
            free,
            batch: Vec::with_capacity(BATCH + 4096),
            handle: Some(handle),
        }))
    }

    fn send(&mut self, op: Op) -> Result<(), McapError> {
        match self {
            Sink::Direct(w) => apply(w, op),
            Sink::Background(b) => b.send(op),
        }
    }

    pub fn add_schema(
        &mut self,
        id: u16,
        name: &'static str,
        encoding: &'static str,
        data: &'static str,
    ) -> Result<(), McapError> {
        self.send(Op::Schema {
            id,
            name,
            encoding,
            data,
        })
    }

    pub fn add_channel(
        &mut self,
        id: u16,
        schema_id: u16,
        topic: &str,
        encoding: &'static str,
        metadata: BTreeMap<String, String>,
    ) -> Result<(), McapError> {
        self.send(Op::Channel {
            id,
            schema_id,
            topic: topic.to_owned(),
            encoding,
            metadata,
        })
    }

    pub fn write_metadata(&mut self, m: &Metadata) -> Result<(), McapError> {
        match self {
            Sink::Direct(w) => w.write_metadata(m),
            Sink::Background(b) => b.send(Op::Metadata(m.clone())),
        }
    }

    pub fn write_message(&mut self, header: &MessageHeader, data: &[u8]) -> Result<(), McapError> {
        match self {
            Sink::Direct(w) => w.write_to_known_channel(header, data),
            Sink::Background(b) => {
                push_message(&mut b.batch, header, data);
                if b.batch.len() >= BATCH {
                    b.flush_batch()?;
                }
                Ok(())
            }
        }
    }

    /// Writes the summary and hands back the buffered file.
    pub fn finish(self) -> Result<BufWriter<File>, McapError> {
        match self {
            Sink::Direct(mut w) => {
                w.finish()?;
                Ok(w.into_inner())
            }
            Sink::Background(mut b) => {
                b.send(Op::Finish)?;
                b.tx = None;
                match b.join()? {
                    Some(w) => Ok(w.into_inner()),
                    None => Err(thread_gone()),
                }
            }
        }
    }
}

fn thread_gone() -> McapError {
    McapError::Io(std::io::Error::other("the MCAP writer thread stopped"))
}

impl Background {
    fn flush_batch(&mut self) -> Result<(), McapError> {
        if self.batch.is_empty() {
            return Ok(());
        }
        let next = self
            .free
            .try_recv()
            .unwrap_or_else(|_| Vec::with_capacity(BATCH + 4096));
        let full = std::mem::replace(&mut self.batch, next);
        self.send_raw(Op::Messages(full))
    }

    fn send(&mut self, op: Op) -> Result<(), McapError> {
        // Keep the order: messages batched so far go first.
        self.flush_batch()?;
        self.send_raw(op)
    }

    fn send_raw(&mut self, op: Op) -> Result<(), McapError> {
        let sent = self.tx.as_ref().is_some_and(|tx| tx.send(op).is_ok());
        if sent {
            return Ok(());
        }
        // The thread stopped: its error says why.
        self.tx = None;
        match self.join() {
            Err(e) => Err(e),
            Ok(_) => Err(thread_gone()),
        }
    }

    fn join(&mut self) -> Joined {
        let Some(h) = self.handle.take() else {
            return Err(thread_gone());
        };
        h.join().unwrap_or_else(|_| {
            Err(McapError::Io(std::io::Error::other(
                "the MCAP writer thread panicked",
            )))
        })
    }
}

impl Drop for Background {
    fn drop(&mut self) {
        // Best effort, as the direct writer's Drop: the batched messages, then the thread drops
        // its writer (which writes the summary) once the channel closes.
        if self.handle.is_some() {
            let _ = self.flush_batch();
            self.tx = None;
            let _ = self.join();
        }
    }
}
