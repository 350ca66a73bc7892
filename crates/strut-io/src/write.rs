//! The writer: [`RunWriter`] (streaming) and the [`write_run`] / [`write_runs`] conveniences.
//!
//! This file holds the options; the writer's parts are one file each: `writer` (state, life
//! cycle, channels, `finish`), `samples` (the sensor streams), `estimates` (fusion estimates and
//! whole runs), `files` (one call a file) and `json` (the hand-written encoders of hot messages).

use std::collections::BTreeMap;

/// zstd level used when [`WriterOptions::compression_level`] is 0. On `strut fuse` output
/// (1 MiB chunks of this format's JSON) level 1 compressed at 490 MB/s to 4.28:1, level 3
/// (zstd's default) at 261 MB/s to 4.07:1.
const ZSTD_DEFAULT_LEVEL: i32 = 1;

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
    /// output), lz4's default. A negative level is one of zstd's fast levels (`zstd --fast=N`
    /// is −N: faster, larger, the same zstd frames); lz4 takes it as its default.
    pub compression_level: i32,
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

mod estimates;
mod extra;
mod files;
mod json;
mod samples;
mod writer;

pub use extra::JsonChannel;
pub use files::*;
pub use writer::*;
