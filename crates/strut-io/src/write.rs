//! The writer: [`RunWriter`] (streaming) and the [`write_run`] / [`write_runs`] conveniences.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata};
use strut_kf::run::Run;

use crate::error::IoError;
use crate::schema::{
    self, AccelBlock, AccelBlockOut, AccelMsg, AccelSample, EncoderMsg, EncoderSample, EstimateOut,
    EstimateSample, ReferenceMsg, ReferenceSample, Timestamp, TopicKind, TruthMsg, TruthSample,
};
use crate::sink::Sink;

/// zstd level used when [`WriterOptions::compression_level`] is 0. On `strut fuse` output
/// (1 MiB chunks of this format's JSON) level 1 compressed at 490 MB/s to 4.28:1, level 3
/// (zstd's default) at 261 MB/s to 4.07:1.
const ZSTD_DEFAULT_LEVEL: u32 = 1;

/// Chunk compression.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Compression {
    /// zstd (the default; what Foxglove and the `mcap` CLI write).
    #[default]
    Zstd,
    /// LZ4 frames (faster, larger).
    Lz4,
    /// Uncompressed chunks.
    None,
}

/// How a strut's accelerometer samples are laid out in the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum AccelLayout {
    /// One sample a message on `/S/accel` (fine up to a few kHz).
    #[default]
    Samples,
    /// Blocks of up to `block_len` equally spaced samples on `/S/accel_block`, plus every
    /// `plot_decimation`-th sample on a `/S/accel` channel marked
    /// `strut_kf.role = "decimated"` for plotting (0 = no plotting copy).
    Blocks {
        /// Most samples in one block message (≥ 1).
        block_len: usize,
        /// Keep every n-th sample on the decimated `/S/accel` (0 = none).
        plot_decimation: usize,
    },
}

/// How a strut's estimates are laid out in the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum EstimateLayout {
    /// One estimate a message on `/S/estimate`.
    #[default]
    Samples,
    /// Blocks of up to `block_len` equally spaced estimates on `/S/estimate_block`, plus every
    /// `plot_decimation`-th estimate on a `/S/estimate` channel marked
    /// `strut_kf.role = "decimated"` for plotting (0 = no plotting copy). A new block starts
    /// whenever the spacing changes, so any series of estimates is stored exactly.
    Blocks {
        /// Most estimates in one block message (≥ 1).
        block_len: usize,
        /// Keep every n-th estimate on the decimated `/S/estimate` (0 = none).
        plot_decimation: usize,
    },
}

/// Options of [`RunWriter::create`].
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub struct WriterOptions {
    /// Chunk compression (default zstd).
    pub compression: Compression,
    /// Target uncompressed chunk size, bytes (default 1 MiB).
    pub chunk_size: u64,
    /// Compression level; 0 = the format's default: zstd level 1 (about twice as fast as zstd's
    /// own default, level 3, and as small on this format's JSON, measured on `strut fuse`
    /// output), lz4's default.
    pub compression_level: u32,
    /// zstd worker threads; 0 (default) compresses on the calling thread, which keeps a
    /// controller's thread budget and makes the output deterministic.
    pub compression_threads: u32,
    /// Accelerometer layout of struts added with [`RunWriter::add_strut`].
    pub accel_layout: AccelLayout,
    /// Estimate layout of every strut (default one estimate a message).
    pub estimate_layout: EstimateLayout,
    /// Frame, compress and write on a second thread (default false). The calling thread only
    /// encodes JSON and hands 64 KiB batches of messages over a bounded queue, so memory stays
    /// flat; the file is byte for byte the same. An I/O error of the file then comes back from a
    /// later `write_*` call or from [`RunWriter::finish`] instead of the call that caused it.
    pub background: bool,
}

impl Default for WriterOptions {
    fn default() -> Self {
        WriterOptions {
            compression: Compression::Zstd,
            chunk_size: 1024 * 1024,
            compression_level: 0,
            compression_threads: 0,
            accel_layout: AccelLayout::Samples,
            estimate_layout: EstimateLayout::Samples,
            background: false,
        }
    }
}

impl WriterOptions {
    /// Default options with the given compression.
    pub fn with_compression(compression: Compression) -> Self {
        WriterOptions {
            compression,
            ..WriterOptions::default()
        }
    }
    /// These options with the given accelerometer layout.
    #[must_use]
    pub fn accel_layout(mut self, layout: AccelLayout) -> Self {
        self.accel_layout = layout;
        self
    }
    /// These options with the given estimate layout.
    #[must_use]
    pub fn estimate_layout(mut self, layout: EstimateLayout) -> Self {
        self.estimate_layout = layout;
        self
    }
    /// These options with (or without) the background writer thread
    /// ([`WriterOptions::background`]).
    #[must_use]
    pub fn background(mut self, background: bool) -> Self {
        self.background = background;
        self
    }
}

/// The two times of a message: `log_time` (the sample's time on the run clock) and
/// `publish_time` (when it was recorded). A plain `u64` converts into a stamp with both equal,
/// which is what a simulated run writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stamp {
    /// Sample time on the run clock, ns (MCAP `log_time`).
    pub log_ns: u64,
    /// Time the sample was recorded, ns (MCAP `publish_time`).
    pub publish_ns: u64,
}

impl From<u64> for Stamp {
    fn from(t_ns: u64) -> Self {
        Stamp {
            log_ns: t_ns,
            publish_ns: t_ns,
        }
    }
}

/// What [`RunWriter::finish`] reports.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct WriteStats {
    /// Messages written, all topics.
    pub messages: u64,
    /// Messages written per topic.
    pub per_topic: BTreeMap<String, u64>,
}

struct Chan {
    id: u16,
    topic: String,
    seq: u32,
    last_ns: Option<u64>,
    /// Presence of the optional columns, fixed by the first sample.
    columns: Option<[bool; 4]>,
    /// Messages written (for [`WriteStats::per_topic`]).
    messages: u64,
}

struct Pending {
    block: AccelBlock,
    publish_ns: u64,
}

/// The estimates of the block being collected (sanitised; slots reused across blocks).
#[derive(Default)]
struct EstPending {
    t0_ns: u64,
    period_ns: u64,
    publish_ns: u64,
    len: usize,
    samples: Vec<EstimateSample>,
}

impl EstPending {
    fn t_ns(&self, i: usize) -> u64 {
        self.t0_ns + self.period_ns * i as u64
    }
}

struct StrutState {
    name: String,
    layout: AccelLayout,
    chans: [Option<Chan>; 7],
    pending: Option<Pending>,
    est: EstPending,
    /// Estimates given so far (block layout: counts toward the decimation).
    est_count: u64,
    last_est_ns: Option<u64>,
    /// Samples written so far (block layout: counts toward the decimation).
    accel_samples: u64,
    /// Time of the last accel sample given (both layouts).
    last_accel_ns: Option<u64>,
    accel_columns: Option<[bool; 3]>,
    metadata: Vec<(String, String)>,
}

fn kind_index(k: TopicKind) -> usize {
    match k {
        TopicKind::Accel => 0,
        TopicKind::AccelBlock => 1,
        TopicKind::Encoder => 2,
        TopicKind::Reference => 3,
        TopicKind::Truth => 4,
        TopicKind::Estimate => 5,
        TopicKind::EstimateBlock => 6,
    }
}

/// Streaming writer of a run file: add struts, then write samples as they come, then
/// [`finish`](Self::finish).
///
/// Samples of one topic must come in non-decreasing time. The `strut_kf.run` metadata record is
/// written before the first message (so a file cut later still has it): add every strut and set
/// every metadata key before the first `write_*` call.
///
/// Dropping a writer without `finish` still writes the summary, best effort, but swallows any
/// error and does not sync: always call `finish`.
pub struct RunWriter {
    path: PathBuf,
    mcap: Option<Sink>,
    struts: Vec<StrutState>,
    schema_ids: [Option<u16>; 7],
    estimate_layout: EstimateLayout,
    /// Schemas and channels created so far (ids are assigned here, as mcap would).
    n_schemas: u16,
    n_channels: u16,
    file_metadata: Vec<(String, String)>,
    default_layout: AccelLayout,
    started: bool,
    finished: bool,
    buf: Vec<u8>,
    stats: WriteStats,
}

fn sanitize(x: f64, valid: &mut bool) -> f64 {
    if x.is_finite() {
        x
    } else {
        *valid = false;
        0.0
    }
}

fn sanitize_opt(x: Option<f64>, valid: &mut bool) -> Option<f64> {
    x.map(|v| sanitize(v, valid))
}

impl RunWriter {
    /// Creates (truncates) the file at `path`.
    pub fn create(path: impl AsRef<Path>, opts: &WriterOptions) -> Result<RunWriter, IoError> {
        let path = path.as_ref().to_path_buf();
        let file = File::create(&path).map_err(|source| IoError::Open {
            path: path.clone(),
            source,
        })?;
        let compression = match opts.compression {
            Compression::Zstd => Some(mcap::Compression::Zstd),
            Compression::Lz4 => Some(mcap::Compression::Lz4),
            Compression::None => None,
        };
        let mcap = mcap::WriteOptions::new()
            .compression(compression)
            .chunk_size(Some(opts.chunk_size.max(1)))
            .use_chunks(true)
            .emit_message_indexes(true)
            .emit_chunk_indexes(true)
            .compression_level(match (opts.compression, opts.compression_level) {
                (Compression::Zstd, 0) => ZSTD_DEFAULT_LEVEL,
                (_, level) => level,
            })
            .compression_threads(opts.compression_threads)
            .library(format!(
                "strut-io/{} ({})",
                env!("CARGO_PKG_VERSION"),
                mcap::LIBRARY_IDENTIFIER
            ))
            .create(BufWriter::with_capacity(1 << 16, file))
            .map_err(|e| mcap_err(&path, e))?;
        let mcap = Sink::new(mcap, opts.background).map_err(|e| mcap_err(&path, e))?;
        let layout = opts.accel_layout;
        let w = RunWriter {
            path,
            mcap: Some(mcap),
            struts: Vec::new(),
            schema_ids: [None; 7],
            estimate_layout: opts.estimate_layout,
            n_schemas: 0,
            n_channels: 0,
            file_metadata: Vec::new(),
            default_layout: layout,
            started: false,
            finished: false,
            buf: Vec::with_capacity(256),
            stats: WriteStats::default(),
        };
        if let AccelLayout::Blocks { block_len: 0, .. } = layout {
            return Err(w.invalid("AccelLayout::Blocks needs block_len >= 1".into()));
        }
        if let EstimateLayout::Blocks { block_len: 0, .. } = opts.estimate_layout {
            return Err(w.invalid("EstimateLayout::Blocks needs block_len >= 1".into()));
        }
        Ok(w)
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn invalid(&self, detail: String) -> IoError {
        IoError::InvalidInput {
            path: self.path.clone(),
            detail,
        }
    }

    fn check_open(&self, what: &str) -> Result<(), IoError> {
        if self.finished || self.mcap.is_none() {
            return Err(self.invalid(format!("{what} after finish()")));
        }
        Ok(())
    }

    fn check_not_started(&self, what: &str) -> Result<(), IoError> {
        self.check_open(what)?;
        if self.started {
            return Err(self.invalid(format!(
                "{what} after the first sample was written; add every strut and metadata key first"
            )));
        }
        Ok(())
    }

    /// Adds a strut with the options' accelerometer layout. Names are 1–64 characters of
    /// `A–Z a–z 0–9 _ - .`; adding a name twice is an error.
    pub fn add_strut(&mut self, name: &str) -> Result<(), IoError> {
        let layout = self.default_layout;
        self.add_strut_with_layout(name, layout)
    }

    /// Adds a strut with its own accelerometer layout.
    pub fn add_strut_with_layout(
        &mut self,
        name: &str,
        layout: AccelLayout,
    ) -> Result<(), IoError> {
        self.check_not_started("add_strut")?;
        if !schema::is_valid_strut_name(name) {
            return Err(self.invalid(format!(
                "invalid strut name {name:?} (1-64 characters of A-Z a-z 0-9 _ - .)"
            )));
        }
        if self.struts.iter().any(|s| s.name == name) {
            return Err(self.invalid(format!("strut {name:?} added twice")));
        }
        if let AccelLayout::Blocks { block_len: 0, .. } = layout {
            return Err(self.invalid("AccelLayout::Blocks needs block_len >= 1".into()));
        }
        self.struts.push(StrutState {
            name: name.to_owned(),
            layout,
            chans: [None, None, None, None, None, None, None],
            pending: None,
            est: EstPending::default(),
            est_count: 0,
            last_est_ns: None,
            accel_samples: 0,
            last_accel_ns: None,
            accel_columns: None,
            metadata: Vec::new(),
        });
        Ok(())
    }

    fn check_key(&self, key: &str, existing: &[(String, String)]) -> Result<(), IoError> {
        if key.starts_with(schema::RESERVED_KEY_PREFIX) {
            return Err(self.invalid(format!(
                "metadata key {key:?} uses the reserved prefix {:?}",
                schema::RESERVED_KEY_PREFIX
            )));
        }
        if existing.iter().any(|(k, _)| k == key) {
            return Err(self.invalid(format!("metadata key {key:?} set twice")));
        }
        Ok(())
    }

    /// Sets a file-wide metadata key (written into the `strut_kf.run` record).
    pub fn set_metadata(&mut self, key: &str, value: &str) -> Result<(), IoError> {
        self.check_not_started("set_metadata")?;
        self.check_key(key, &self.file_metadata)?;
        self.file_metadata.push((key.to_owned(), value.to_owned()));
        Ok(())
    }

    /// Sets a metadata key of one strut (written into its `strut_kf.strut.<S>` record).
    pub fn set_strut_metadata(
        &mut self,
        strut: &str,
        key: &str,
        value: &str,
    ) -> Result<(), IoError> {
        self.check_not_started("set_strut_metadata")?;
        let i = self.strut_index(strut)?;
        self.check_key(key, &self.struts[i].metadata)?;
        self.struts[i]
            .metadata
            .push((key.to_owned(), value.to_owned()));
        Ok(())
    }

    fn strut_index(&self, strut: &str) -> Result<usize, IoError> {
        self.struts
            .iter()
            .position(|s| s.name == strut)
            .ok_or_else(|| self.invalid(format!("unknown strut {strut:?}; call add_strut first")))
    }

    fn mcap(&mut self) -> Result<&mut Sink, IoError> {
        match self.mcap.as_mut() {
            Some(m) => Ok(m),
            None => Err(IoError::InvalidInput {
                path: self.path.clone(),
                detail: "write after finish()".into(),
            }),
        }
    }

    fn start(&mut self) -> Result<(), IoError> {
        if self.started {
            return Ok(());
        }
        self.check_open("write")?;
        self.started = true;
        let names: Vec<&str> = self.struts.iter().map(|s| s.name.as_str()).collect();
        let mut map = BTreeMap::new();
        map.insert(
            schema::KEY_FORMAT_VERSION.to_owned(),
            schema::FORMAT_VERSION.to_owned(),
        );
        map.insert(schema::KEY_STRUTS.to_owned(), names.join(","));
        map.insert(
            schema::KEY_WRITER.to_owned(),
            format!("strut-io {}", env!("CARGO_PKG_VERSION")),
        );
        for (k, v) in &self.file_metadata {
            map.insert(k.clone(), v.clone());
        }
        let mut records = vec![Metadata {
            name: schema::RUN_METADATA.to_owned(),
            metadata: map,
        }];
        for s in &self.struts {
            if !s.metadata.is_empty() {
                records.push(Metadata {
                    name: format!("{}{}", schema::STRUT_METADATA_PREFIX, s.name),
                    metadata: s.metadata.iter().cloned().collect(),
                });
            }
        }
        let path = self.path.clone();
        let m = self.mcap()?;
        for r in &records {
            m.write_metadata(r).map_err(|e| mcap_err(&path, e))?;
        }
        Ok(())
    }

    /// Creates the channel (and schema) of `kind` for strut `si` on first use.
    fn channel(&mut self, si: usize, kind: TopicKind) -> Result<(), IoError> {
        let ki = kind_index(kind);
        if self.struts[si].chans[ki].is_some() {
            return Ok(());
        }
        let path = self.path.clone();
        let schema_id = if let Some(id) = self.schema_ids[ki] {
            id
        } else {
            // mcap numbers schemas from 1.
            let id = self.n_schemas + 1;
            self.mcap()?
                .add_schema(
                    id,
                    kind.schema_name(),
                    schema::SCHEMA_ENCODING,
                    kind.schema(),
                )
                .map_err(|e| mcap_err(&path, e))?;
            self.n_schemas = id;
            self.schema_ids[ki] = Some(id);
            id
        };
        let name = self.struts[si].name.clone();
        let topic = kind.topic(&name);
        // A one-sample channel beside its block topic is marked as the decimated plotting copy.
        let decimated = match (kind, self.struts[si].layout, self.estimate_layout) {
            (
                TopicKind::Accel,
                AccelLayout::Blocks {
                    plot_decimation, ..
                },
                _,
            ) => Some((TopicKind::AccelBlock, plot_decimation)),
            (
                TopicKind::Estimate,
                _,
                EstimateLayout::Blocks {
                    plot_decimation, ..
                },
            ) => Some((TopicKind::EstimateBlock, plot_decimation)),
            _ => None,
        };
        let mut meta = BTreeMap::new();
        if let Some((source, plot_decimation)) = decimated {
            meta.insert(
                schema::CHANNEL_ROLE_KEY.to_owned(),
                schema::ROLE_DECIMATED.to_owned(),
            );
            meta.insert(schema::CHANNEL_SOURCE_KEY.to_owned(), source.topic(&name));
            meta.insert(
                schema::CHANNEL_DECIMATION_KEY.to_owned(),
                plot_decimation.to_string(),
            );
        }
        // mcap numbers channels from 0.
        let id = self.n_channels;
        if id == u16::MAX {
            return Err(self.invalid("too many channels".into()));
        }
        self.mcap()?
            .add_channel(id, schema_id, &topic, schema::MESSAGE_ENCODING, meta)
            .map_err(|e| mcap_err(&path, e))?;
        self.n_channels = id + 1;
        self.struts[si].chans[ki] = Some(Chan {
            id,
            topic,
            seq: 0,
            last_ns: None,
            columns: None,
            messages: 0,
        });
        Ok(())
    }

    /// Checks time order and optional-column consistency, then writes `self.buf` on the channel.
    fn emit(
        &mut self,
        si: usize,
        kind: TopicKind,
        stamp: Stamp,
        columns: [bool; 4],
    ) -> Result<(), IoError> {
        self.start()?;
        self.channel(si, kind)?;
        let ki = kind_index(kind);
        // Fields borrowed one by one: no per-message clone of the path or topic.
        let path = &self.path;
        let Some(chan) = self.struts[si].chans[ki].as_mut() else {
            return Err(IoError::InvalidInput {
                path: path.clone(),
                detail: "internal: channel missing".into(),
            });
        };
        if let Some(last) = chan.last_ns
            && stamp.log_ns < last
        {
            return Err(IoError::InvalidInput {
                path: path.clone(),
                detail: format!(
                    "topic {}: time went backwards from {last} ns to {} ns",
                    chan.topic, stamp.log_ns
                ),
            });
        }
        match chan.columns {
            None => chan.columns = Some(columns),
            Some(c) if c != columns => {
                return Err(IoError::InvalidInput {
                    path: path.clone(),
                    detail: format!(
                        "topic {}: optional fields must be present in every message or in none (sample at {} ns differs from the first)",
                        chan.topic, stamp.log_ns
                    ),
                });
            }
            Some(_) => {}
        }
        let header = MessageHeader {
            channel_id: chan.id,
            sequence: chan.seq,
            log_time: stamp.log_ns,
            publish_time: stamp.publish_ns,
        };
        chan.seq = chan.seq.wrapping_add(1);
        chan.last_ns = Some(stamp.log_ns);
        chan.messages += 1;
        self.stats.messages += 1;
        let Some(m) = self.mcap.as_mut() else {
            return Err(IoError::InvalidInput {
                path: path.clone(),
                detail: "write after finish()".into(),
            });
        };
        m.write_message(&header, &self.buf)
            .map_err(|e| mcap_err(path, e))
    }

    fn encode<T: serde::Serialize>(&mut self, value: &T) -> Result<(), IoError> {
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, value).map_err(|e| IoError::InvalidInput {
            path: self.path.clone(),
            detail: format!("JSON encoding failed: {e}"),
        })
    }

    /// Writes one accelerometer sample. A NaN or infinite number is written as 0.0 and the sample
    /// as `valid: false`. With the block layout the sample is buffered into the current block.
    pub fn write_accel(
        &mut self,
        strut: &str,
        t: impl Into<Stamp>,
        sample: &AccelSample,
    ) -> Result<(), IoError> {
        let stamp = t.into();
        let si = self.strut_index(strut)?;
        self.check_open("write_accel")?;
        let mut s = *sample;
        s.accel_mps2 = sanitize(s.accel_mps2, &mut s.valid);
        s.cross_y_mps2 = sanitize_opt(s.cross_y_mps2, &mut s.valid);
        s.cross_z_mps2 = sanitize_opt(s.cross_z_mps2, &mut s.valid);
        s.temperature_c = sanitize_opt(s.temperature_c, &mut s.valid);
        let cols = [
            s.cross_y_mps2.is_some(),
            s.cross_z_mps2.is_some(),
            s.temperature_c.is_some(),
        ];
        {
            let st = &self.struts[si];
            if let Some(last) = st.last_accel_ns
                && stamp.log_ns < last
            {
                return Err(self.invalid(format!(
                    "topic /{strut}/accel: time went backwards from {last} ns to {} ns",
                    stamp.log_ns
                )));
            }
            if st.accel_columns.is_some_and(|c| c != cols) {
                return Err(self.invalid(format!(
                    "topic /{strut}/accel: optional fields must be present in every sample or in none (sample at {} ns differs)",
                    stamp.log_ns
                )));
            }
        }
        self.struts[si].last_accel_ns = Some(stamp.log_ns);
        self.struts[si].accel_columns = Some(cols);
        match self.struts[si].layout {
            AccelLayout::Samples => self.write_accel_msg(si, TopicKind::Accel, stamp, &s),
            AccelLayout::Blocks { block_len, .. } => self.push_block(si, stamp, &s, block_len),
        }
    }

    fn write_accel_msg(
        &mut self,
        si: usize,
        kind: TopicKind,
        stamp: Stamp,
        s: &AccelSample,
    ) -> Result<(), IoError> {
        let msg = AccelMsg {
            timestamp: Timestamp::from_ns(stamp.log_ns),
            accel_mps2: s.accel_mps2,
            cross_y_mps2: s.cross_y_mps2,
            cross_z_mps2: s.cross_z_mps2,
            temperature_c: s.temperature_c,
            valid: s.valid,
        };
        self.encode(&msg)?;
        let cols = [
            s.cross_y_mps2.is_some(),
            s.cross_z_mps2.is_some(),
            s.temperature_c.is_some(),
            false,
        ];
        self.emit(si, kind, stamp, cols)
    }

    fn push_block(
        &mut self,
        si: usize,
        stamp: Stamp,
        s: &AccelSample,
        block_len: usize,
    ) -> Result<(), IoError> {
        let t = stamp.log_ns;
        let fits = match &self.struts[si].pending {
            None => None,
            Some(p) => {
                let b = &p.block;
                let n = b.len() as u64;
                if n == 1 {
                    (t > b.t0_ns).then(|| t - b.t0_ns)
                } else {
                    let next = b
                        .period_ns
                        .checked_mul(n)
                        .and_then(|d| d.checked_add(b.t0_ns));
                    (next == Some(t)).then_some(b.period_ns)
                }
            }
        };
        if let Some(period) = fits {
            if let Some(p) = self.struts[si].pending.as_mut() {
                p.block.period_ns = period;
                push_sample(&mut p.block, s);
            }
        } else {
            self.flush_block(si)?;
            let mut block = AccelBlock {
                t0_ns: t,
                period_ns: 0,
                cross_y_mps2: s.cross_y_mps2.map(|_| Vec::new()),
                cross_z_mps2: s.cross_z_mps2.map(|_| Vec::new()),
                temperature_c: s.temperature_c.map(|_| Vec::new()),
                ..AccelBlock::default()
            };
            push_sample(&mut block, s);
            self.struts[si].pending = Some(Pending {
                block,
                publish_ns: stamp.publish_ns,
            });
        }
        if self.struts[si]
            .pending
            .as_ref()
            .is_some_and(|p| p.block.len() >= block_len)
        {
            self.flush_block(si)?;
        }
        Ok(())
    }

    /// Writes the strut's buffered block (and its decimated plotting samples).
    fn flush_block(&mut self, si: usize) -> Result<(), IoError> {
        let Some(p) = self.struts[si].pending.take() else {
            return Ok(());
        };
        self.write_block_msg(si, &p.block, p.publish_ns)
    }

    fn write_block_msg(
        &mut self,
        si: usize,
        b: &AccelBlock,
        publish_ns: u64,
    ) -> Result<(), IoError> {
        let out = AccelBlockOut {
            timestamp: Timestamp::from_ns(b.t0_ns),
            period_ns: b.period_ns,
            accel_mps2: &b.accel_mps2,
            cross_y_mps2: b.cross_y_mps2.as_deref(),
            cross_z_mps2: b.cross_z_mps2.as_deref(),
            temperature_c: b.temperature_c.as_deref(),
            valid: &b.valid,
        };
        self.encode(&out)?;
        let cols = [
            b.cross_y_mps2.is_some(),
            b.cross_z_mps2.is_some(),
            b.temperature_c.is_some(),
            false,
        ];
        self.emit(
            si,
            TopicKind::AccelBlock,
            Stamp {
                log_ns: b.t0_ns,
                publish_ns,
            },
            cols,
        )?;
        let decimation = match self.struts[si].layout {
            AccelLayout::Blocks {
                plot_decimation, ..
            } => plot_decimation as u64,
            AccelLayout::Samples => 0,
        };
        for i in 0..b.len() {
            let k = self.struts[si].accel_samples;
            self.struts[si].accel_samples += 1;
            if decimation > 0
                && k.is_multiple_of(decimation)
                && let Some(s) = b.sample(i)
            {
                let t = b.t_ns(i);
                self.write_accel_msg(si, TopicKind::Accel, t.into(), &s)?;
            }
        }
        Ok(())
    }

    /// Writes a whole block on `/S/accel_block` (the strut must have the block layout; the
    /// current partial block is written first). Non-finite numbers become 0.0 and their sample
    /// `valid: false`.
    pub fn write_accel_block(&mut self, strut: &str, block: &AccelBlock) -> Result<(), IoError> {
        let si = self.strut_index(strut)?;
        self.check_open("write_accel_block")?;
        if self.struts[si].layout == AccelLayout::Samples {
            return Err(self.invalid(format!(
                "strut {strut}: write_accel_block needs AccelLayout::Blocks"
            )));
        }
        let n = block.len();
        let bad_len = block.valid.len() != n
            || [
                &block.cross_y_mps2,
                &block.cross_z_mps2,
                &block.temperature_c,
            ]
            .into_iter()
            .flatten()
            .any(|c| c.len() != n);
        if n == 0 || bad_len {
            return Err(self.invalid(format!(
                "strut {strut}: accel block at {} ns must have one or more samples and equal column lengths",
                block.t0_ns
            )));
        }
        if n > 1 && block.period_ns == 0 {
            return Err(self.invalid(format!(
                "strut {strut}: accel block at {} ns has {n} samples and period_ns 0",
                block.t0_ns
            )));
        }
        if block
            .period_ns
            .checked_mul(n as u64 - 1)
            .and_then(|d| d.checked_add(block.t0_ns))
            .is_none()
        {
            return Err(self.invalid(format!(
                "strut {strut}: accel block at {} ns overflows the u64 ns clock",
                block.t0_ns
            )));
        }
        self.flush_block(si)?;
        let cols = [
            block.cross_y_mps2.is_some(),
            block.cross_z_mps2.is_some(),
            block.temperature_c.is_some(),
        ];
        if let Some(last) = self.struts[si].last_accel_ns
            && block.t0_ns < last
        {
            return Err(self.invalid(format!(
                "topic /{strut}/accel_block: time went backwards from {last} ns to {} ns",
                block.t0_ns
            )));
        }
        if self.struts[si].accel_columns.is_some_and(|c| c != cols) {
            return Err(self.invalid(format!(
                "topic /{strut}/accel_block: optional fields must be present in every block or in none (block at {} ns differs)",
                block.t0_ns
            )));
        }
        let mut b = block.clone();
        for i in 0..n {
            let mut v = b.valid[i];
            b.accel_mps2[i] = sanitize(b.accel_mps2[i], &mut v);
            for c in [
                &mut b.cross_y_mps2,
                &mut b.cross_z_mps2,
                &mut b.temperature_c,
            ]
            .into_iter()
            .flatten()
            {
                c[i] = sanitize(c[i], &mut v);
            }
            b.valid[i] = v;
        }
        self.struts[si].last_accel_ns = Some(b.t_ns(n - 1));
        self.struts[si].accel_columns = Some(cols);
        self.write_block_msg(si, &b, b.t0_ns)
    }

    /// Writes one encoder fix. A non-finite position is written as 0.0 with `valid: false`.
    pub fn write_encoder(
        &mut self,
        strut: &str,
        t: impl Into<Stamp>,
        sample: &EncoderSample,
    ) -> Result<(), IoError> {
        let stamp = t.into();
        let si = self.strut_index(strut)?;
        let mut valid = sample.valid;
        let msg = EncoderMsg {
            timestamp: Timestamp::from_ns(stamp.log_ns),
            position_m: sanitize(sample.position_m, &mut valid),
            count: sample.count,
            valid,
        };
        self.encode(&msg)?;
        self.emit(
            si,
            TopicKind::Encoder,
            stamp,
            [sample.count.is_some(), false, false, false],
        )
    }

    /// Writes one laser-reference reading. A non-finite position is written as 0.0 with
    /// `valid: false`.
    pub fn write_reference(
        &mut self,
        strut: &str,
        t: impl Into<Stamp>,
        sample: &ReferenceSample,
    ) -> Result<(), IoError> {
        let stamp = t.into();
        let si = self.strut_index(strut)?;
        let mut valid = sample.valid;
        let msg = ReferenceMsg {
            timestamp: Timestamp::from_ns(stamp.log_ns),
            position_m: sanitize(sample.position_m, &mut valid),
            valid,
        };
        self.encode(&msg)?;
        self.emit(si, TopicKind::Reference, stamp, [false; 4])
    }

    /// Writes one ground-truth sample. Truth has no `valid` flag, so a non-finite number is an
    /// error ([`IoError::InvalidInput`]).
    pub fn write_truth(
        &mut self,
        strut: &str,
        t: impl Into<Stamp>,
        sample: &TruthSample,
    ) -> Result<(), IoError> {
        let stamp = t.into();
        let si = self.strut_index(strut)?;
        if ![sample.position_m, sample.velocity_mps, sample.accel_mps2]
            .iter()
            .all(|x| x.is_finite())
        {
            return Err(self.invalid(format!(
                "topic /{strut}/truth: non-finite truth at {} ns (truth has no valid flag)",
                stamp.log_ns
            )));
        }
        let msg = TruthMsg {
            timestamp: Timestamp::from_ns(stamp.log_ns),
            position_m: sample.position_m,
            velocity_mps: sample.velocity_mps,
            accel_mps2: sample.accel_mps2,
        };
        self.encode(&msg)?;
        self.emit(si, TopicKind::Truth, stamp, [false; 4])
    }

    /// Writes one fusion estimate. Non-finite numbers are written as 0.0 and the flag
    /// [`schema::flags::NON_FINITE`] is added.
    pub fn write_estimate(
        &mut self,
        strut: &str,
        t: impl Into<Stamp>,
        est: &EstimateSample,
    ) -> Result<(), IoError> {
        let stamp = t.into();
        let si = self.strut_index(strut)?;
        if let EstimateLayout::Blocks { block_len, .. } = self.estimate_layout {
            self.check_open("write_estimate")?;
            return self.push_estimate(si, stamp, est, block_len);
        }
        self.write_estimate_msg(si, stamp, est)
    }

    fn write_estimate_msg(
        &mut self,
        si: usize,
        stamp: Stamp,
        est: &EstimateSample,
    ) -> Result<(), IoError> {
        let mut ok = true;
        let position_m = sanitize(est.position_m, &mut ok);
        let velocity_mps = sanitize(est.velocity_mps, &mut ok);
        let accel_bias_mps2 = sanitize(est.accel_bias_mps2, &mut ok);
        let sigma_position_m = sanitize(est.sigma_position_m, &mut ok);
        let sigma_velocity_mps = sanitize(est.sigma_velocity_mps, &mut ok);
        let innovation_m = sanitize_opt(est.innovation_m, &mut ok);
        let nis = sanitize_opt(est.nis, &mut ok);
        let mut flags = std::borrow::Cow::Borrowed(est.flags.as_slice());
        if !ok && !est.flags.iter().any(|f| f == schema::flags::NON_FINITE) {
            flags.to_mut().push(schema::flags::NON_FINITE.to_owned());
        }
        let msg = EstimateOut {
            timestamp: Timestamp::from_ns(stamp.log_ns),
            position_m,
            velocity_mps,
            accel_bias_mps2,
            sigma_position_m,
            sigma_velocity_mps,
            innovation_m,
            nis,
            flags: &flags,
        };
        self.encode(&msg)?;
        self.emit(si, TopicKind::Estimate, stamp, [false; 4])
    }

    /// Adds an estimate to the strut's estimate block (a new block when the spacing changes).
    fn push_estimate(
        &mut self,
        si: usize,
        stamp: Stamp,
        est: &EstimateSample,
        block_len: usize,
    ) -> Result<(), IoError> {
        let t = stamp.log_ns;
        let st = &self.struts[si];
        if let Some(last) = st.last_est_ns
            && t < last
        {
            return Err(self.invalid(format!(
                "topic /{}/estimate_block: time went backwards from {last} ns to {t} ns",
                st.name
            )));
        }
        let p = &st.est;
        let fits = match p.len {
            0 => false,
            1 => t > p.t0_ns,
            n => {
                p.period_ns
                    .checked_mul(n as u64)
                    .and_then(|d| d.checked_add(p.t0_ns))
                    == Some(t)
            }
        };
        if !fits {
            self.flush_estimates(si)?;
        }
        let st = &mut self.struts[si];
        st.last_est_ns = Some(t);
        let p = &mut st.est;
        if p.len == 0 {
            p.t0_ns = t;
            p.period_ns = 0;
            p.publish_ns = stamp.publish_ns;
        } else if p.len == 1 {
            p.period_ns = t - p.t0_ns;
        }
        if p.samples.len() == p.len {
            p.samples.push(EstimateSample::default());
        }
        let slot = &mut p.samples[p.len];
        let mut ok = true;
        slot.position_m = sanitize(est.position_m, &mut ok);
        slot.velocity_mps = sanitize(est.velocity_mps, &mut ok);
        slot.accel_bias_mps2 = sanitize(est.accel_bias_mps2, &mut ok);
        slot.sigma_position_m = sanitize(est.sigma_position_m, &mut ok);
        slot.sigma_velocity_mps = sanitize(est.sigma_velocity_mps, &mut ok);
        slot.innovation_m = sanitize_opt(est.innovation_m, &mut ok);
        slot.nis = sanitize_opt(est.nis, &mut ok);
        slot.flags.clone_from(&est.flags);
        if !ok && !slot.flags.iter().any(|f| f == schema::flags::NON_FINITE) {
            slot.flags.push(schema::flags::NON_FINITE.to_owned());
        }
        p.len += 1;
        if p.len >= block_len {
            self.flush_estimates(si)?;
        }
        Ok(())
    }

    /// Writes the strut's collected estimate block (and its decimated plotting estimates).
    fn flush_estimates(&mut self, si: usize) -> Result<(), IoError> {
        let p = std::mem::take(&mut self.struts[si].est);
        if p.len == 0 {
            self.struts[si].est = p;
            return Ok(());
        }
        encode_estimate_block(&mut self.buf, &p);
        let r = self.emit(
            si,
            TopicKind::EstimateBlock,
            Stamp {
                log_ns: p.t0_ns,
                publish_ns: p.publish_ns,
            },
            [false; 4],
        );
        let decimation = match self.estimate_layout {
            EstimateLayout::Blocks {
                plot_decimation, ..
            } => plot_decimation as u64,
            EstimateLayout::Samples => 0,
        };
        let mut r2 = Ok(());
        if r.is_ok() {
            for i in 0..p.len {
                let k = self.struts[si].est_count;
                self.struts[si].est_count += 1;
                if decimation > 0 && k.is_multiple_of(decimation) {
                    let t = p.t_ns(i);
                    r2 = self.write_estimate_msg(si, t.into(), &p.samples[i]);
                    if r2.is_err() {
                        break;
                    }
                }
            }
        }
        // Keep the slots (their flag vectors) for the next block.
        let mut p = p;
        p.len = 0;
        self.struts[si].est = p;
        r.and(r2)
    }

    /// Writes a series of estimates of one strut.
    pub fn write_estimates<'a>(
        &mut self,
        strut: &str,
        estimates: impl IntoIterator<Item = &'a (u64, EstimateSample)>,
    ) -> Result<(), IoError> {
        for (t, e) in estimates {
            self.write_estimate(strut, *t, e)?;
        }
        Ok(())
    }

    /// Writes every stream of `run` (strut `run.strut`, which must have been added) interleaved
    /// in time order, so that a reader merging the streams needs little memory. Equal times go
    /// accel, encoder, reference, truth.
    pub fn write_run(&mut self, run: &Run) -> Result<(), IoError> {
        self.write_run_with_estimates(run, &[])
    }

    /// Like [`write_run`](Self::write_run), with the run's estimates interleaved too.
    pub fn write_run_with_estimates(
        &mut self,
        run: &Run,
        estimates: &[(u64, EstimateSample)],
    ) -> Result<(), IoError> {
        run.validate().map_err(|e| {
            self.invalid(format!("strut {}: run does not validate: {e}", run.strut))
        })?;
        let s = run.strut.as_str();
        self.strut_index(s)?;
        let a = &run.accel;
        let e = &run.encoder;
        let empty = strut_kf::run::PositionStream::default();
        let r = run.reference.as_ref().unwrap_or(&empty);
        let empty_truth = strut_kf::run::Truth::default();
        let tr = run.truth.as_ref().unwrap_or(&empty_truth);
        let mut idx = [0usize; 5];
        let lens = [a.len(), e.len(), r.len(), tr.t_ns.len(), estimates.len()];
        loop {
            let times = [
                a.t_ns.get(idx[0]),
                e.t_ns.get(idx[1]),
                r.t_ns.get(idx[2]),
                tr.t_ns.get(idx[3]),
                estimates.get(idx[4]).map(|(t, _)| t),
            ];
            let mut best: Option<(usize, u64)> = None;
            for (k, t) in times.iter().enumerate() {
                if let Some(t) = t.copied()
                    && best.is_none_or(|(_, bt)| t < bt)
                {
                    best = Some((k, t));
                }
            }
            let Some((k, t)) = best else { break };
            let i = idx[k];
            idx[k] += 1;
            match k {
                0 => {
                    let sample = AccelSample {
                        accel_mps2: a.accel_mps2[i],
                        cross_y_mps2: a.cross_y_mps2.as_ref().map(|c| c[i]),
                        cross_z_mps2: a.cross_z_mps2.as_ref().map(|c| c[i]),
                        temperature_c: a.temperature_c.as_ref().map(|c| c[i]),
                        valid: a.valid[i],
                    };
                    self.write_accel(s, t, &sample)?;
                }
                1 => {
                    let sample = EncoderSample {
                        position_m: e.position_m[i],
                        count: e.count.as_ref().map(|c| c[i]),
                        valid: e.valid[i],
                    };
                    self.write_encoder(s, t, &sample)?;
                }
                2 => {
                    let sample = ReferenceSample {
                        position_m: r.position_m[i],
                        valid: r.valid[i],
                    };
                    self.write_reference(s, t, &sample)?;
                }
                3 => {
                    let sample = TruthSample {
                        position_m: tr.position_m[i],
                        velocity_mps: tr.velocity_mps[i],
                        accel_mps2: tr.accel_mps2[i],
                    };
                    self.write_truth(s, t, &sample)?;
                }
                _ => self.write_estimate(s, t, &estimates[i].1)?,
            }
        }
        debug_assert_eq!(idx, lens);
        // A reference channel with no samples still marks that the run had a reference.
        if run.reference.is_some() && r.is_empty() {
            let si = self.strut_index(s)?;
            self.start()?;
            self.channel(si, TopicKind::Reference)?;
        }
        if run.truth.is_some() && tr.t_ns.is_empty() {
            let si = self.strut_index(s)?;
            self.start()?;
            self.channel(si, TopicKind::Truth)?;
        }
        Ok(())
    }

    /// Writes the buffered blocks, the summary (with message indexes, chunk indexes and
    /// statistics), flushes and syncs the file. Errors that `Drop` would swallow come back here.
    pub fn finish(mut self) -> Result<WriteStats, IoError> {
        self.check_open("finish")?;
        self.start()?;
        for si in 0..self.struts.len() {
            self.flush_block(si)?;
            self.flush_estimates(si)?;
        }
        self.finished = true;
        let path = self.path.clone();
        let Some(m) = self.mcap.take() else {
            return Err(self.invalid("finish() twice".into()));
        };
        let buffered = m.finish().map_err(|e| mcap_err(&path, e))?;
        let file = buffered.into_inner().map_err(|e| IoError::Io {
            path: path.clone(),
            source: e.into_error(),
        })?;
        file.sync_all().map_err(|source| IoError::Io {
            path: path.clone(),
            source,
        })?;
        let mut stats = std::mem::take(&mut self.stats);
        for c in self.struts.iter().flat_map(|s| s.chans.iter().flatten()) {
            if c.messages > 0 {
                stats.per_topic.insert(c.topic.clone(), c.messages);
            }
        }
        Ok(stats)
    }
}

impl Drop for RunWriter {
    fn drop(&mut self) {
        // Best effort for a writer dropped without `finish`: keep the buffered blocks; the mcap
        // writer's own Drop then writes the summary and swallows any error.
        if !self.finished && self.mcap.is_some() {
            for si in 0..self.struts.len() {
                if self.flush_block(si).is_err() || self.flush_estimates(si).is_err() {
                    break;
                }
            }
        }
    }
}

fn push_sample(b: &mut AccelBlock, s: &AccelSample) {
    b.accel_mps2.push(s.accel_mps2);
    b.valid.push(s.valid);
    for (col, v) in [
        (&mut b.cross_y_mps2, s.cross_y_mps2),
        (&mut b.cross_z_mps2, s.cross_z_mps2),
        (&mut b.temperature_c, s.temperature_c),
    ] {
        if let Some(c) = col {
            c.push(v.unwrap_or(0.0));
        }
    }
}

fn mcap_err(path: &Path, e: mcap::McapError) -> IoError {
    match e {
        mcap::McapError::Io(source) => IoError::Io {
            path: path.to_path_buf(),
            source,
        },
        source => IoError::Mcap {
            path: path.to_path_buf(),
            at: crate::error::Location::default(),
            source,
        },
    }
}

/// Writes one run to a new file at `path` (strut `run.strut`; its metadata goes into the
/// `strut_kf.run` record).
pub fn write_run(
    path: impl AsRef<Path>,
    run: &Run,
    opts: &WriterOptions,
) -> Result<WriteStats, IoError> {
    let mut w = RunWriter::create(path, opts)?;
    w.add_strut(&run.strut)?;
    for (k, v) in &run.metadata {
        w.set_metadata(k, v)?;
    }
    w.write_run(run)?;
    w.finish()
}

/// Writes one run and its estimates to a new file at `path`.
pub fn write_run_with_estimates(
    path: impl AsRef<Path>,
    run: &Run,
    estimates: &[(u64, EstimateSample)],
    opts: &WriterOptions,
) -> Result<WriteStats, IoError> {
    let mut w = RunWriter::create(path, opts)?;
    w.add_strut(&run.strut)?;
    for (k, v) in &run.metadata {
        w.set_metadata(k, v)?;
    }
    w.write_run_with_estimates(run, estimates)?;
    w.finish()
}

/// Writes several struts' runs into one file (e.g. `leg1`…`leg6`); each run's metadata goes into
/// its `strut_kf.strut.<S>` record. The runs are written one after the other.
pub fn write_runs(
    path: impl AsRef<Path>,
    runs: &[Run],
    opts: &WriterOptions,
) -> Result<WriteStats, IoError> {
    let mut w = RunWriter::create(path, opts)?;
    for run in runs {
        w.add_strut(&run.strut)?;
        for (k, v) in &run.metadata {
            w.set_strut_metadata(&run.strut, k, v)?;
        }
    }
    for run in runs {
        w.write_run(run)?;
    }
    w.finish()
}

fn push_f64_array(buf: &mut Vec<u8>, key: &str, xs: impl Iterator<Item = f64>) {
    use serde_json::ser::{CompactFormatter, Formatter};
    buf.extend_from_slice(b",\"");
    buf.extend_from_slice(key.as_bytes());
    buf.extend_from_slice(b"\":[");
    for (i, x) in xs.enumerate() {
        if i > 0 {
            buf.push(b',');
        }
        let _ = CompactFormatter.write_f64(buf, x);
    }
    buf.push(b']');
}

fn push_opt_array(buf: &mut Vec<u8>, key: &str, xs: impl Iterator<Item = Option<f64>>) {
    use serde_json::ser::{CompactFormatter, Formatter};
    buf.extend_from_slice(b",\"");
    buf.extend_from_slice(key.as_bytes());
    buf.extend_from_slice(b"\":[");
    for (i, x) in xs.enumerate() {
        if i > 0 {
            buf.push(b',');
        }
        match x {
            Some(x) => {
                let _ = CompactFormatter.write_f64(buf, x);
            }
            None => buf.extend_from_slice(b"null"),
        }
    }
    buf.push(b']');
}

/// The JSON of a `strut_kf.StrutEstimateBlock` message (every number finite).
fn encode_estimate_block(buf: &mut Vec<u8>, p: &EstPending) {
    use serde_json::ser::{CompactFormatter, Formatter};
    let ts = Timestamp::from_ns(p.t0_ns);
    let e = &p.samples[..p.len];
    buf.clear();
    buf.extend_from_slice(b"{\"timestamp\":{\"sec\":");
    let _ = CompactFormatter.write_u64(buf, ts.sec);
    buf.extend_from_slice(b",\"nsec\":");
    let _ = CompactFormatter.write_u32(buf, ts.nsec);
    buf.extend_from_slice(b"},\"period_ns\":");
    let _ = CompactFormatter.write_u64(buf, p.period_ns);
    push_f64_array(buf, "position_m", e.iter().map(|s| s.position_m));
    push_f64_array(buf, "velocity_mps", e.iter().map(|s| s.velocity_mps));
    push_f64_array(buf, "accel_bias_mps2", e.iter().map(|s| s.accel_bias_mps2));
    push_f64_array(
        buf,
        "sigma_position_m",
        e.iter().map(|s| s.sigma_position_m),
    );
    push_f64_array(
        buf,
        "sigma_velocity_mps",
        e.iter().map(|s| s.sigma_velocity_mps),
    );
    push_opt_array(buf, "innovation_m", e.iter().map(|s| s.innovation_m));
    push_opt_array(buf, "nis", e.iter().map(|s| s.nis));
    buf.extend_from_slice(b",\"flags\":[");
    for (i, s) in e.iter().enumerate() {
        if i > 0 {
            buf.push(b',');
        }
        // Flag names go through serde_json, which escapes whatever a caller put there.
        let _ = serde_json::to_writer(&mut *buf, &s.flags);
    }
    buf.extend_from_slice(b"]}");
}
