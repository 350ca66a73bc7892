//! The writer's state and life cycle: [`RunWriter::create`], struts and metadata, channels, the one `emit` every message goes through, [`RunWriter::finish`] and the best-effort `Drop`.

use super::AccelLayout;
use super::Compression;
use super::EstimateLayout;
use super::Stamp;
use super::WriteStats;
use super::WriterOptions;
use super::ZSTD_DEFAULT_LEVEL;
use crate::error::IoError;
use crate::schema;
use crate::schema::AccelBlock;
use crate::schema::AccelSample;
use crate::schema::EstimateSample;
use crate::schema::TopicKind;
use crate::sink::Sink;
use mcap::records::MessageHeader;
use mcap::records::Metadata;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;
use std::path::PathBuf;

pub(super) struct Chan {
    pub(super) id: u16,
    pub(super) topic: String,
    pub(super) seq: u32,
    pub(super) last_ns: Option<u64>,
    /// Presence of the optional columns, fixed by the first sample.
    pub(super) columns: Option<[bool; 4]>,
    /// Messages written (for [`WriteStats::per_topic`]).
    pub(super) messages: u64,
}

pub(super) struct Pending {
    pub(super) block: AccelBlock,
    pub(super) publish_ns: u64,
}

/// The estimates of the block being collected (sanitised; slots reused across blocks).
#[derive(Default)]
pub(super) struct EstPending {
    pub(super) t0_ns: u64,
    pub(super) period_ns: u64,
    pub(super) publish_ns: u64,
    pub(super) len: usize,
    pub(super) samples: Vec<EstimateSample>,
}

impl EstPending {
    pub(super) fn t_ns(&self, i: usize) -> u64 {
        self.t0_ns + self.period_ns * i as u64
    }
}

pub(super) struct StrutState {
    pub(super) name: String,
    pub(super) layout: AccelLayout,
    pub(super) chans: [Option<Chan>; 7],
    pub(super) pending: Option<Pending>,
    pub(super) est: EstPending,
    /// Estimates given so far (block layout: counts toward the decimation).
    pub(super) est_count: u64,
    pub(super) last_est_ns: Option<u64>,
    /// Samples written so far (block layout: counts toward the decimation).
    pub(super) accel_samples: u64,
    /// Time of the last accel sample given (both layouts).
    pub(super) last_accel_ns: Option<u64>,
    pub(super) accel_columns: Option<[bool; 3]>,
    pub(super) metadata: Vec<(String, String)>,
}

pub(super) fn kind_index(k: TopicKind) -> usize {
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
    pub(super) path: PathBuf,
    pub(super) mcap: Option<Sink>,
    pub(super) struts: Vec<StrutState>,
    pub(super) schema_ids: [Option<u16>; 7],
    pub(super) estimate_layout: EstimateLayout,
    /// Schemas and channels created so far (ids are assigned here, as mcap would).
    pub(super) n_schemas: u16,
    pub(super) n_channels: u16,
    pub(super) file_metadata: Vec<(String, String)>,
    pub(super) default_layout: AccelLayout,
    pub(super) started: bool,
    pub(super) finished: bool,
    pub(super) buf: Vec<u8>,
    pub(super) stats: WriteStats,
}

pub(super) fn sanitize(x: f64, valid: &mut bool) -> f64 {
    if x.is_finite() {
        x
    } else {
        *valid = false;
        0.0
    }
}

pub(super) fn sanitize_opt(x: Option<f64>, valid: &mut bool) -> Option<f64> {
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
                (Compression::Zstd, 0) => ZSTD_DEFAULT_LEVEL as u32,
                // mcap hands zstd its level as the i32 it was: a negative one is a fast level
                // (tested: `a_fast_zstd_level_writes_larger_valid_files_faster`).
                (Compression::Zstd, level) => level as u32,
                (_, level) => u32::try_from(level).unwrap_or(0),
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

    pub(super) fn invalid(&self, detail: String) -> IoError {
        IoError::InvalidInput {
            path: self.path.clone(),
            detail,
        }
    }

    pub(super) fn check_open(&self, what: &str) -> Result<(), IoError> {
        if self.finished || self.mcap.is_none() {
            return Err(self.invalid(format!("{what} after finish()")));
        }
        Ok(())
    }

    pub(super) fn check_not_started(&self, what: &str) -> Result<(), IoError> {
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

    pub(super) fn check_key(
        &self,
        key: &str,
        existing: &[(String, String)],
    ) -> Result<(), IoError> {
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

    pub(super) fn strut_index(&self, strut: &str) -> Result<usize, IoError> {
        self.struts
            .iter()
            .position(|s| s.name == strut)
            .ok_or_else(|| self.invalid(format!("unknown strut {strut:?}; call add_strut first")))
    }

    pub(super) fn mcap(&mut self) -> Result<&mut Sink, IoError> {
        match self.mcap.as_mut() {
            Some(m) => Ok(m),
            None => Err(IoError::InvalidInput {
                path: self.path.clone(),
                detail: "write after finish()".into(),
            }),
        }
    }

    pub(super) fn start(&mut self) -> Result<(), IoError> {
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
    pub(super) fn channel(&mut self, si: usize, kind: TopicKind) -> Result<(), IoError> {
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
    pub(super) fn emit(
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

    pub(super) fn encode<T: serde::Serialize>(&mut self, value: &T) -> Result<(), IoError> {
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, value).map_err(|e| IoError::InvalidInput {
            path: self.path.clone(),
            detail: format!("JSON encoding failed: {e}"),
        })
    }
}

impl RunWriter {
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

pub(super) fn push_sample(b: &mut AccelBlock, s: &AccelSample) {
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

pub(super) fn mcap_err(path: &Path, e: mcap::McapError) -> IoError {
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
