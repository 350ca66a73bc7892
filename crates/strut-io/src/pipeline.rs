//! The streaming fusion pass: a run file read, fused and written in one pass with bounded
//! memory (`strut fuse` without `--smooth`, the `mcap` bench, any program that wants the same
//! output).
//!
//! ```text
//! input.mcap ──reader thread──▶ StrutEvents ──▶ RunDriver (fusion) ──▶ RunWriter ──writer thread──▶ output.mcap
//!   (zstd/lz4 decompression,      (merge of the       (filter, accuracy      (JSON encoding)   (MCAP framing,
//!    JSON decoding)                streams in time)     on the fly)                              compression, file)
//! ```
//!
//! [`fuse_file`] writes the input's streams of one strut plus its estimates (`/S/estimate`, or
//! `/S/estimate_block` with a decimated `/S/estimate` above 2 kHz, see [`estimate_layout`]) and
//! returns a [`PipelineReport`]: sample counts, the filter's counters, NIS, log-likelihood and the
//! accuracy against the file's reference (`/S/reference`, interpolated across gaps up to
//! [`PipelineOptions::max_reference_gap_ns`]) and truth (`/S/truth`), computed on every estimate
//! by [`strut_kf::strut::metrics::ReferenceComparator`] (the numbers of
//! [`strut_kf::strut::metrics::compare_to_reference`] on the whole run).
//!
//! Errors are a [`PipelineError`]. An input that breaks in the middle (a message that does not
//! match its schema, time going backwards, a foreign or corrupt record) is
//! [`PipelineError::Input`]: everything before it was fused and written, the output file is
//! finished and valid, and the error carries the report of that part. A truncated input (cut
//! at its end) is not an error: its intact part is used and [`PipelineReport::truncated`] says
//! where it broke.
//!
//! ```
//! use strut_io::pipeline::{PipelineOptions, fuse_file};
//! use strut_io::synthetic::{SyntheticRun, write_synthetic};
//! use strut_kf::strut::fusion::FusionConfig;
//!
//! let dir = std::env::temp_dir().join(format!("strut-io-pipeline-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir).unwrap();
//! let (input, output) = (dir.join("run.mcap"), dir.join("fused.mcap"));
//! write_synthetic(&input, &SyntheticRun { duration_s: 0.5, ..SyntheticRun::default() }, &mut |_| {})
//!     .unwrap();
//! // 20 ms: the reference gap the paper's evaluation interpolates across.
//! let opts = PipelineOptions::new("strut", FusionConfig::paper(), 20_000_000);
//! let report = fuse_file(&input, &output, &opts).unwrap();
//! assert_eq!(report.accel, 5000);
//! assert!(report.position.unwrap().rms < 1e-3);
//! # std::fs::remove_dir_all(&dir).unwrap();
//! ```

use std::collections::{HashMap, HashSet, VecDeque};
use std::fmt;
use std::path::Path;

use strut_kf::strut::driver::{Output, RunDriver};
use strut_kf::strut::fusion::{Estimate, FixOutcome, FusionConfig, FusionCounters, flags};
use strut_kf::strut::metrics::{ErrorStats, ReferenceComparator};
use strut_kf::strut::run::{PositionStream, Run};

use crate::config::config_to_json;
use crate::{
    AccelLayout, Compression, EstimateLayout, EstimateSample, Event, IoError, ReadOptions,
    RunWriter, TopicKind, WriterOptions,
};

/// Estimates a streaming comparator holds while it waits for the next reference sample; the
/// estimates beyond it between two reference samples are not compared
/// ([`PipelineReport::comparator_overflow`]).
pub const COMPARATOR_PENDING: usize = 8192;

/// Events read ahead, at most, to find the second accelerometer sample (its rate chooses the
/// output's layout).
const LOOKAHEAD: usize = 100_000;

/// Accelerometer samples between two calls of the progress callback.
const PROGRESS_EVERY: u64 = 1 << 16;

/// The MCAP flag name of each bit of the core's [`flags`], in bit order (`docs/cli.md`,
/// `docs/mcap-schema.md`): the core's own list, [`flags::NAMES`] (kept under this name for
/// one release).
pub const FLAG_NAMES: [&str; 8] = flags::NAMES;

/// Converts estimates into MCAP estimate samples, reusing the flag strings of each bit mask.
#[derive(Debug, Default)]
pub struct EstimateEncoder {
    cache: HashMap<u16, Vec<String>>,
    sample: EstimateSample,
}

impl EstimateEncoder {
    /// The MCAP sample of `e` (with the innovation and NIS of `fix`, when the step had one).
    pub fn sample(&mut self, e: &Estimate<f64>, fix: Option<&FixOutcome<f64>>) -> &EstimateSample {
        let names = self.cache.entry(e.flags).or_insert_with(|| {
            FLAG_NAMES
                .iter()
                .enumerate()
                .filter(|(i, _)| e.flags & (1 << i) != 0)
                .map(|(_, n)| (*n).to_owned())
                .collect()
        });
        let s = &mut self.sample;
        s.position_m = e.position_m;
        s.velocity_mps = e.velocity_mps;
        s.accel_bias_mps2 = e.accel_bias_mps2;
        s.sigma_position_m = e.sigma_position_m;
        s.sigma_velocity_mps = e.sigma_velocity_mps;
        s.innovation_m = fix.map(|f| f.innovation_m);
        s.nis = fix.map(|f| f.nis);
        s.flags.clone_from(names);
        s
    }
}

/// Block messages by default above this accelerometer rate, Hz (`docs/cli.md`).
const BLOCK_ABOVE_HZ: f64 = 2000.0;
/// Samples (or estimates) per block message by default.
const DEFAULT_BLOCK: usize = 1000;

fn block_len(block: Option<usize>, rate_hz: Option<f64>) -> usize {
    block.unwrap_or(if rate_hz.is_some_and(|r| r > BLOCK_ABOVE_HZ) {
        DEFAULT_BLOCK
    } else {
        0
    })
}

/// The zstd level of a fused output (`strut fuse`, streaming or smoothed): zstd's fast level 3
/// (`zstd --fast=3`), the same zstd frames as level 1, written with about half its CPU and
/// about 1.75 times larger (docs/bench-log.md, issue 18: the writer's compression was the largest
/// cost of a fuse beside the reading).
pub const FUSED_ZSTD_LEVEL: i32 = -3;

/// The writer options of a fused output: [`writer_options`] with `estimates` as the estimate
/// layout and zstd at [`FUSED_ZSTD_LEVEL`].
pub fn fused_writer_options(
    compression: Compression,
    block: Option<usize>,
    rate_hz: Option<f64>,
    estimates: EstimateLayout,
) -> WriterOptions {
    let mut o = writer_options(compression, block, rate_hz).estimate_layout(estimates);
    if compression == Compression::Zstd {
        o.compression_level = FUSED_ZSTD_LEVEL;
    }
    o
}

/// Writer options of the project's commands: `compression`, and the accelerometer layout for
/// `rate_hz` (or as `block` asks: 0 = one sample a message). By default blocks of 1000 (with a
/// plotting copy at about 1 kHz) when the accelerometer runs above 2 kHz, else one sample a
/// message; compression on a second thread.
pub fn writer_options(
    compression: Compression,
    block: Option<usize>,
    rate_hz: Option<f64>,
) -> WriterOptions {
    let block_len = block_len(block, rate_hz);
    let layout = if block_len == 0 {
        AccelLayout::Samples
    } else {
        // A plotting copy at about 1 kHz.
        let dec = rate_hz.map_or(10, |r| (r / 1000.0).round().max(1.0) as usize);
        AccelLayout::Blocks {
            block_len,
            plot_decimation: dec,
        }
    };
    // Compression on a second thread: the fusion thread only encodes JSON.
    WriterOptions::with_compression(compression)
        .accel_layout(layout)
        .background(true)
}

/// The estimate layout of a fused output: blocks of `block` estimates on `/S/estimate_block`
/// (0 = one estimate a message on `/S/estimate`); by default blocks of 1000 when the
/// accelerometer runs above 2 kHz (the rule of the accelerometer's blocks), with a decimated
/// `/S/estimate` of about 100 Hz for plotting. `every` is [`PipelineOptions::estimate_every`].
pub fn estimate_layout(block: Option<usize>, rate_hz: Option<f64>, every: u64) -> EstimateLayout {
    let block_len = block_len(block, rate_hz);
    if block_len == 0 {
        return EstimateLayout::Samples;
    }
    let written_hz = rate_hz.map(|r| r / every.max(1) as f64);
    let dec = written_hz.map_or(10, |r| (r / 100.0).round().max(1.0) as usize);
    EstimateLayout::Blocks {
        block_len,
        plot_decimation: dec,
    }
}

/// What a fused file's metadata says about the pass (the `fuse.*` keys, `docs/cli.md`).
#[derive(Debug, Clone, Copy)]
pub struct FuseMetadata<'a> {
    /// `fuse.input`: the input as the user named it.
    pub input: &'a str,
    /// `fuse.config`: the configuration's name (`paper`, a file name, …).
    pub config_label: &'a str,
    /// `fuse.config_json`: the configuration itself.
    pub config: &'a FusionConfig<f64>,
    /// `fuse.smooth`: whether the estimates are RTS-smoothed.
    pub smooth: bool,
    /// `fuse.accel_offset_mps2`.
    pub accel_offset_mps2: f64,
    /// `fuse.encoder_latency_s`.
    pub encoder_latency_s: f64,
    /// `fuse.estimate_every`.
    pub estimate_every: u64,
}

/// Writes the input's user metadata `input_meta` (without its own `fuse.*` keys and the
/// format's reserved `strut_kf.*` ones, which a writer refuses; the first of each key) and then
/// the `fuse.*` keys of `m`.
pub fn write_fuse_metadata(
    w: &mut RunWriter,
    input_meta: &[(String, String)],
    m: &FuseMetadata<'_>,
) -> Result<(), IoError> {
    let mut seen = HashSet::new();
    for (k, v) in input_meta {
        if k.starts_with("fuse.")
            || k.starts_with(crate::schema::RESERVED_KEY_PREFIX)
            || !seen.insert(k.as_str())
        {
            continue;
        }
        w.set_metadata(k, v)?;
    }
    w.set_metadata("fuse.input", m.input)?;
    w.set_metadata("fuse.config", m.config_label)?;
    w.set_metadata("fuse.config_json", &config_to_json(m.config))?;
    w.set_metadata("fuse.smooth", if m.smooth { "true" } else { "false" })?;
    w.set_metadata(
        "fuse.accel_offset_mps2",
        &format!("{:?}", m.accel_offset_mps2),
    )?;
    w.set_metadata(
        "fuse.encoder_latency_s",
        &format!("{:?}", m.encoder_latency_s),
    )?;
    w.set_metadata("fuse.flags", &FLAG_NAMES.join(","))?;
    w.set_metadata("fuse.estimate_every", &m.estimate_every.to_string())?;
    Ok(())
}

/// The strut [`fuse_file`] should fuse when the caller names none: `strut` when the file has
/// it, else the file's only strut; else `strut` (and the pass reports the struts it has).
pub fn default_strut(path: &Path) -> Result<String, IoError> {
    let default = crate::schema::DEFAULT_STRUT;
    // The strut list comes from the first records; a one-event peek is enough.
    match crate::events(path, default, &ReadOptions::allow_truncated()) {
        Ok(mut ev) => match ev.next() {
            Some(Err(IoError::StrutNotFound { available, .. })) if available.len() == 1 => {
                Ok(available[0].clone())
            }
            Some(Err(e)) => Err(e),
            _ => Ok(default.to_owned()),
        },
        Err(IoError::StrutNotFound { available, .. }) if available.len() == 1 => {
            Ok(available[0].clone())
        }
        Err(e) => Err(e),
    }
}

/// Options of [`fuse_file`].
///
/// There is no `Default`: the reference gap the accuracy interpolates across is the caller's
/// choice (the paper's evaluation uses 20 ms, `strut_eval::REFERENCE_MAX_GAP_NS`, which this
/// crate does not know: strut-eval sits beside it, not below).
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct PipelineOptions {
    /// The strut to fuse ([`default_strut`] picks one).
    pub strut: String,
    /// The filter configuration.
    pub config: FusionConfig<f64>,
    /// Subtracted from every accelerometer sample before fusion, m/s² (finite; the written
    /// accelerometer stream is the input's, unchanged). Default 0.
    pub accel_offset_mps2: f64,
    /// Encoder latency removed from the encoder's timestamps, s (finite, ≥ 0). Default 0.
    pub encoder_latency_s: f64,
    /// Write every N-th estimate (N ≥ 1; and every estimate flagged gated, dropout, invalid
    /// or out of order); the accuracy uses all of them. Default 1.
    pub estimate_every: u64,
    /// Estimates per `/S/estimate_block` message (0 = one a message on `/S/estimate`); `None`
    /// = the rule of [`estimate_layout`].
    pub estimate_block: Option<usize>,
    /// Accelerometer samples per `/S/accel_block` message (0 = one a message); `None` = the
    /// rule of [`writer_options`].
    pub accel_block: Option<usize>,
    /// Chunk compression of the output. Default zstd.
    pub compression: Compression,
    /// Largest reference gap the accuracy interpolates across, ns.
    pub max_reference_gap_ns: u64,
    /// `fuse.input` of the output's metadata; `None` = the input path as given.
    pub input_label: Option<String>,
    /// `fuse.config` of the output's metadata. Default `custom`.
    pub config_label: String,
}

impl PipelineOptions {
    /// Options for fusing `strut` with `config`, comparing against the reference across gaps of
    /// at most `max_reference_gap_ns`; everything else at its default.
    pub fn new(
        strut: impl Into<String>,
        config: FusionConfig<f64>,
        max_reference_gap_ns: u64,
    ) -> Self {
        PipelineOptions {
            strut: strut.into(),
            config,
            accel_offset_mps2: 0.0,
            encoder_latency_s: 0.0,
            estimate_every: 1,
            estimate_block: None,
            accel_block: None,
            compression: Compression::Zstd,
            max_reference_gap_ns,
            input_label: None,
            config_label: "custom".to_owned(),
        }
    }
}

/// What a fusion pass reports.
#[derive(Debug, Clone, Default, PartialEq)]
#[non_exhaustive]
pub struct PipelineReport {
    /// The strut fused.
    pub strut: String,
    /// Accelerometer samples read (and written).
    pub accel: u64,
    /// Encoder samples read.
    pub encoder: u64,
    /// Reference samples read.
    pub reference: u64,
    /// Truth samples read.
    pub truth: u64,
    /// Accelerometer samples that share a timestamp with the one before (kept, in file order).
    pub duplicate_accel_times: u64,
    /// The filter's counters.
    pub counters: FusionCounters,
    /// Mean normalised innovation squared of the fixes (NaN without one).
    pub mean_nis: f64,
    /// Gaussian log-likelihood of the innovations.
    pub log_likelihood: f64,
    /// Position error against `/S/reference`, m (`None` without reference samples).
    pub position: Option<ErrorStats>,
    /// Velocity error against `/S/truth`, m/s (`None` without truth samples).
    pub velocity: Option<ErrorStats>,
    /// Estimates not compared: more than [`COMPARATOR_PENDING`] between two reference samples.
    pub comparator_overflow: usize,
    /// Messages written.
    pub messages: u64,
    /// The input was cut at its end: where (its intact part was used). Held as the error's
    /// message.
    pub truncated: Option<String>,
}

/// Why a fusion pass failed.
#[derive(Debug)]
#[non_exhaustive]
pub enum PipelineError {
    /// An option is out of range (nothing was read or written).
    InvalidOptions(String),
    /// The filter configuration was refused (nothing was written).
    Config(strut_kf::Error),
    /// Opening or starting to read the input (not an MCAP file, no strut, unreadable before its
    /// first sample), or creating or writing the output, failed. When the input could not be
    /// opened or started nothing was written; when writing failed the output is closed best
    /// effort.
    Io(IoError),
    /// The input broke in the middle. Everything before the break was fused and written; the
    /// output is finished and valid, and `report` is the report of that part.
    Input {
        /// Why the input could not be read further.
        error: Box<IoError>,
        /// The report of the part before the break.
        report: Box<PipelineReport>,
    },
}

impl fmt::Display for PipelineError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PipelineError::InvalidOptions(m) => f.write_str(m),
            PipelineError::Config(e) => write!(f, "fusion configuration: {e}"),
            PipelineError::Io(e) => e.fmt(f),
            PipelineError::Input { error, .. } => error.fmt(f),
        }
    }
}

impl std::error::Error for PipelineError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            PipelineError::InvalidOptions(_) => None,
            PipelineError::Config(e) => Some(e),
            PipelineError::Io(e) => Some(e),
            PipelineError::Input { error, .. } => Some(&**error),
        }
    }
}

impl From<IoError> for PipelineError {
    fn from(e: IoError) -> Self {
        PipelineError::Io(e)
    }
}

/// The streaming state of one pass.
struct Pass<'a> {
    strut: &'a str,
    w: RunWriter,
    driver: RunDriver<f64>,
    enc: EstimateEncoder,
    pos: Box<ReferenceComparator<COMPARATOR_PENDING>>,
    vel: Box<ReferenceComparator<COMPARATOR_PENDING>>,
    ref_q: VecDeque<(u64, f64, bool)>,
    truth_q: VecDeque<(u64, f64)>,
    every: u64,
    k: u64,
    /// Accelerometer samples held back by the encoder latency `L`: a sample at `t` is fused
    /// once no encoder message stamped before `t + L` can still come, so fixes are applied at
    /// their corrected time in order, exactly as the offline driver does (bounded: `L` times
    /// the rate).
    held: VecDeque<(u64, f64, bool)>,
    latency_ns: u64,
    /// The estimates to flag [`flags::OUT_OF_ORDER`] for the samples the reader dropped
    /// ([`Event::OutOfOrder`]; a bag's backwards stamps, rare).
    out_of_order: Vec<FlagAt>,
    /// Samples the reader dropped, counted in the report's `out_of_order`.
    dropped: u64,
}

/// Which estimate a dropped sample flags, as the core's driver flags an event it drops
/// (`RunDriver::accel`, `RunDriver::encoder`).
#[derive(Debug, Clone, Copy)]
enum FlagAt {
    /// An accelerometer sample: the estimate of the next one, the `i`-th of the input (from 0).
    Sample(u64),
    /// An encoder fix: the first estimate at or after the previous fix's corrected time `t`
    /// (the estimate of that instant, else the next one).
    From(u64),
}

impl FlagAt {
    fn due(self, k: u64, t_ns: u64) -> bool {
        match self {
            FlagAt::Sample(i) => k >= i,
            FlagAt::From(t) => t_ns >= t,
        }
    }
}

/// Flags [`flags::OUT_OF_ORDER`] on the estimates of a run's accelerometer samples (one each,
/// in order) where a bag's reader dropped samples for a backwards stamp, as the streaming pass
/// does ([`FlagAt`]); `latency_ns` is the encoder latency the fuse removed.
pub(crate) fn flag_dropped(
    estimates: &mut [Estimate<f64>],
    at: &crate::ros2::DroppedAt,
    latency_ns: u64,
) {
    let accel = at.accel_before.iter().copied();
    let encoder = at.encoder_after_ns.iter().map(|&t| {
        let t = t.saturating_sub(latency_ns);
        estimates.partition_point(|e| e.t_ns < t)
    });
    let marks: Vec<usize> = accel.chain(encoder).collect();
    for i in marks {
        if let Some(e) = estimates.get_mut(i) {
            e.flags |= flags::OUT_OF_ORDER;
        }
    }
}

/// Flags that make an estimate written whatever `estimate_every` says.
const EVENT_FLAGS: u16 = flags::GATED
    | flags::DROPOUT
    | flags::ACCEL_INVALID
    | flags::ENCODER_INVALID
    | flags::OUT_OF_ORDER;

impl Pass<'_> {
    fn output(&mut self, o: Option<Output<f64>>) -> Result<(), IoError> {
        let Some(mut o) = o else { return Ok(()) };
        let t = o.estimate.t_ns;
        if !self.out_of_order.is_empty() {
            let n = self.out_of_order.len();
            let k = self.k;
            self.out_of_order.retain(|f| !f.due(k, t));
            if self.out_of_order.len() < n {
                o.estimate.flags |= flags::OUT_OF_ORDER;
            }
        }
        // Reference samples up to the estimate's time first (the comparator's order).
        while let Some(&(tr, v, ok)) = self.ref_q.front() {
            if tr > t {
                break;
            }
            self.pos.push_reference(tr, v, ok);
            self.ref_q.pop_front();
        }
        while let Some(&(tr, v)) = self.truth_q.front() {
            if tr > t {
                break;
            }
            self.vel.push_reference(tr, v, true);
            self.truth_q.pop_front();
        }
        self.pos.push_estimate(t, o.estimate.position_m);
        self.vel.push_estimate(t, o.estimate.velocity_mps);
        let k = self.k;
        self.k += 1;
        if k.is_multiple_of(self.every) || o.estimate.flags & EVENT_FLAGS != 0 {
            let s = self.enc.sample(&o.estimate, o.fix.as_ref());
            self.w.write_estimate(self.strut, t, s)?;
        }
        Ok(())
    }

    /// Fuses the held accelerometer samples stamped at or before `t_ns`.
    fn release(&mut self, t_ns: u64) -> Result<(), IoError> {
        while let Some(&(t, a, ok)) = self.held.front() {
            if t > t_ns {
                break;
            }
            self.held.pop_front();
            let o = self.driver.accel(t, a, ok, &mut ());
            self.output(o)?;
        }
        Ok(())
    }

    /// A message at `now_ns` has arrived: every encoder message stamped before it has been
    /// seen, so held samples whose time plus the latency lies before it are safe to fuse.
    fn release_before(&mut self, now_ns: u64) -> Result<(), IoError> {
        match now_ns.checked_sub(self.latency_ns) {
            Some(t) if t > 0 => self.release(t - 1),
            _ => Ok(()),
        }
    }

    fn flush_refs(&mut self) {
        for (t, v, ok) in self.ref_q.drain(..) {
            self.pos.push_reference(t, v, ok);
        }
        for (t, v) in self.truth_q.drain(..) {
            self.vel.push_reference(t, v, true);
        }
    }

    /// Feeds one event: written to the output, and the sensors' samples to the filter.
    fn event(&mut self, e: &Event, rep: &mut PipelineReport, offset: f64) -> Result<(), IoError> {
        let strut = self.strut;
        match *e {
            Event::Accel { t_ns, sample } => {
                self.w.write_accel(strut, t_ns, &sample)?;
                self.release_before(t_ns)?;
                self.held
                    .push_back((t_ns, sample.accel_mps2 - offset, sample.valid));
                if self.latency_ns == 0 {
                    self.release(u64::MAX)?;
                }
            }
            Event::Encoder { t_ns, sample } => {
                rep.encoder += 1;
                self.w.write_encoder(strut, t_ns, &sample)?;
                // Samples at or before the fix's corrected time go first (the offline order).
                self.release(t_ns.saturating_sub(self.latency_ns))?;
                let o = self
                    .driver
                    .encoder(t_ns, sample.position_m, sample.valid, &mut ());
                self.output(o)?;
            }
            Event::Reference { t_ns, sample } => {
                rep.reference += 1;
                self.w.write_reference(strut, t_ns, &sample)?;
                self.ref_q
                    .push_back((t_ns, sample.position_m, sample.valid));
            }
            Event::Truth { t_ns, sample } => {
                rep.truth += 1;
                self.w.write_truth(strut, t_ns, &sample)?;
                self.truth_q.push_back((t_ns, sample.velocity_mps));
            }
            // Not a sample: nothing is written; flagged where the driver flags what it drops
            // (a reference sample is not fused: counted only).
            Event::OutOfOrder { t_ns, stream } => {
                self.dropped += 1;
                match stream {
                    TopicKind::Accel => self.out_of_order.push(FlagAt::Sample(rep.accel)),
                    TopicKind::Encoder => self
                        .out_of_order
                        .push(FlagAt::From(t_ns.saturating_sub(self.latency_ns))),
                    _ => {}
                }
            }
        }
        Ok(())
    }
}

/// Fuses one strut of the run `input` into `output` in one streaming pass ([module
/// docs](self)). Memory does not grow with the file.
pub fn fuse_file(
    input: &Path,
    output: &Path,
    opts: &PipelineOptions,
) -> Result<PipelineReport, PipelineError> {
    fuse_file_with_progress(input, output, opts, &mut |_| {})
}

/// [`fuse_file`], calling `progress` with the accelerometer samples done so far every 65 536
/// samples.
pub fn fuse_file_with_progress(
    input: &Path,
    output: &Path,
    opts: &PipelineOptions,
    progress: &mut dyn FnMut(u64),
) -> Result<PipelineReport, PipelineError> {
    fuse_input_with_progress(&crate::Input::run_file(input), output, opts, progress)
}

/// [`fuse_file_with_progress`] of any [`crate::Input`]: a strut run file (streamed) or a ROS 2
/// bag (read into memory once, then the same pass over its merged events).
#[allow(clippy::too_many_lines)] // one event loop
pub fn fuse_input_with_progress(
    input: &crate::Input,
    output: &Path,
    opts: &PipelineOptions,
    progress: &mut dyn FnMut(u64),
) -> Result<PipelineReport, PipelineError> {
    let latency = opts.encoder_latency_s;
    if !(latency.is_finite() && latency >= 0.0) {
        return Err(PipelineError::InvalidOptions(format!(
            "the encoder latency must be a finite number >= 0 s, got {latency}"
        )));
    }
    let offset = opts.accel_offset_mps2;
    if !offset.is_finite() {
        return Err(PipelineError::InvalidOptions(format!(
            "the accelerometer offset must be a finite number of m/s², got {offset}"
        )));
    }
    if opts.estimate_every == 0 {
        return Err(PipelineError::InvalidOptions(
            "estimate_every must be at least 1".to_owned(),
        ));
    }
    let driver = RunDriver::new(opts.config)
        .map_err(PipelineError::Config)?
        .with_latency_ns((latency * 1e9).round() as u64);
    let strut = opts.strut.as_str();
    // Decompression and decoding on a second thread (compression on a third).
    let mut ev = input.events(strut, &ReadOptions::allow_truncated().background(true))?;
    // Look ahead to the second accelerometer sample for the rate (the output's layout).
    let mut head: Vec<Event> = Vec::new();
    let mut accel_seen = Vec::new();
    let mut first_err = None;
    while accel_seen.len() < 2 && head.len() < LOOKAHEAD {
        match ev.next() {
            Some(Ok(e)) => {
                if let Event::Accel { t_ns, .. } = &e {
                    accel_seen.push(*t_ns);
                }
                head.push(e);
            }
            Some(Err(e)) => {
                first_err = Some(e);
                break;
            }
            None => break,
        }
    }
    if head.is_empty()
        && let Some(e) = first_err
    {
        return Err(PipelineError::Io(e));
    }
    let rate = match accel_seen.as_slice() {
        [a0, a1, ..] if a1 > a0 => Some(1e9 / (a1 - a0) as f64),
        _ => None,
    };
    let wopts = fused_writer_options(
        opts.compression,
        opts.accel_block,
        rate,
        estimate_layout(opts.estimate_block, rate, opts.estimate_every),
    );
    let mut w = RunWriter::create(output, &wopts)?;
    w.add_strut(strut)?;
    let input_label = opts
        .input_label
        .clone()
        .unwrap_or_else(|| input.path().display().to_string());
    write_fuse_metadata(
        &mut w,
        &ev.metadata(),
        &FuseMetadata {
            input: &input_label,
            config_label: &opts.config_label,
            config: &opts.config,
            smooth: false,
            accel_offset_mps2: opts.accel_offset_mps2,
            encoder_latency_s: latency,
            estimate_every: opts.estimate_every,
        },
    )?;
    let mut p = Pass {
        strut,
        w,
        driver,
        enc: EstimateEncoder::default(),
        pos: Box::new(ReferenceComparator::new(opts.max_reference_gap_ns)),
        vel: Box::new(ReferenceComparator::new(opts.max_reference_gap_ns)),
        ref_q: VecDeque::new(),
        truth_q: VecDeque::new(),
        every: opts.estimate_every,
        k: 0,
        held: VecDeque::new(),
        latency_ns: (latency * 1e9).round() as u64,
        out_of_order: Vec::new(),
        dropped: 0,
    };
    let mut rep = PipelineReport {
        strut: strut.to_owned(),
        ..PipelineReport::default()
    };
    let mut last_accel: Option<u64> = None;
    let mut error = first_err;
    let mut head = head.into_iter();
    loop {
        let e = match head.next() {
            Some(e) => e,
            None if error.is_some() => break,
            None => match ev.next() {
                Some(Ok(e)) => e,
                Some(Err(e)) => {
                    error = Some(e);
                    break;
                }
                None => break,
            },
        };
        if let Event::Accel { t_ns, .. } = &e {
            rep.accel += 1;
            if rep.accel.is_multiple_of(PROGRESS_EVERY) {
                progress(rep.accel);
            }
            if last_accel == Some(*t_ns) {
                rep.duplicate_accel_times += 1;
            }
            last_accel = Some(*t_ns);
        }
        p.event(&e, &mut rep, offset)?;
    }
    p.release(u64::MAX)?;
    let last = p.driver.finish();
    p.output(last)?;
    p.flush_refs();
    rep.truncated = ev.truncated();
    rep.counters = p.driver.counters();
    rep.counters.out_of_order += p.dropped;
    rep.mean_nis = p.driver.mean_nis();
    rep.log_likelihood = p.driver.log_likelihood();
    if rep.reference > 0 {
        rep.position = p.pos.finish().ok();
    }
    if rep.truth > 0 {
        rep.velocity = p.vel.finish().ok();
    }
    // A comparator without a single reference sample compares nothing; its backlog is not a
    // shortfall worth a note (the velocity one in every file without truth).
    rep.comparator_overflow = if rep.reference > 0 {
        p.pos.overflowed()
    } else {
        0
    } + if rep.truth > 0 { p.vel.overflowed() } else { 0 };
    rep.messages = p.w.finish()?.messages;
    match error {
        Some(error) => Err(PipelineError::Input {
            error: Box::new(error),
            report: Box::new(rep),
        }),
        None => Ok(rep),
    }
}

/// Reads the first `window_s` seconds (accelerometer time) of one strut of `input` as a
/// [`Run`], streaming: memory grows with the window, not with the file. What `strut fuse`'s
/// `auto` configuration tunes on before it streams the whole file. The window ends early,
/// without an error, at a truncated end; a read error inside the window ends it too and is
/// returned beside what came before it (the streaming pass reports it in its turn).
pub fn read_window(
    input: &Path,
    strut: &str,
    window_s: f64,
) -> Result<(Run, Option<IoError>), IoError> {
    let mut ev = crate::events(input, strut, &ReadOptions::allow_truncated())?;
    let mut run = Run {
        strut: strut.to_owned(),
        metadata: ev.metadata(),
        ..Run::default()
    };
    let window_ns = if window_s.is_finite() && window_s >= 0.0 {
        (window_s * 1e9) as u64
    } else {
        u64::MAX
    };
    let mut end: Option<u64> = None;
    let mut error = None;
    for e in ev.by_ref() {
        let e = match e {
            Ok(e) => e,
            Err(e) => {
                error = Some(e);
                break;
            }
        };
        let t = e.t_ns();
        if end.is_some_and(|end| t >= end) {
            break;
        }
        match e {
            Event::Accel { t_ns, sample } => {
                end.get_or_insert(t_ns.saturating_add(window_ns));
                let a = &mut run.accel;
                a.t_ns.push(t_ns);
                a.accel_mps2.push(sample.accel_mps2);
                a.valid.push(sample.valid);
            }
            Event::Encoder { t_ns, sample } => {
                let e = &mut run.encoder;
                e.t_ns.push(t_ns);
                e.position_m.push(sample.position_m);
                e.valid.push(sample.valid);
            }
            Event::Reference { t_ns, sample } => {
                let r = run.reference.get_or_insert_with(PositionStream::default);
                r.t_ns.push(t_ns);
                r.position_m.push(sample.position_m);
                r.valid.push(sample.valid);
            }
            Event::Truth { .. } | Event::OutOfOrder { .. } => {}
        }
    }
    if run.metadata.is_empty() {
        run.metadata = ev.metadata();
    }
    Ok((run, error))
}
