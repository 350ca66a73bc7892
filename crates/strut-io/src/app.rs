//! The application layer: every decision `strut fuse` and `strut_kf.fuse` make above the core,
//! made once, here. The CLI parses arguments and prints; the Python bindings convert; both call
//! these functions, so the same run gives the same configuration, latency, estimates and report
//! from either front end (`tests/test_parity.py` runs both).
//!
//! - **Which configuration** ([`ConfigChoice`], [`resolve_for_run`], [`resolve_for_file`]):
//!   `auto` tunes the project's model on the run's first ≤ 60 s by innovation likelihood
//!   ([`strut_kf::strut::calibration::auto`]); when too little precedes the end (or a broken
//!   message) to tune on, the paper's configuration runs instead, with a warning, so that
//!   nothing intact is lost. `paper` is the paper's filter; a file is read with
//!   [`crate::config::read_config_file`]. The name `best` is refused: it was renamed `auto`.
//! - **Which latency**: an explicit value, else the configuration file's, else the run's
//!   `encoder.latency_s` metadata, else (for `auto`) the tuned one, else 0
//!   ([`Run::encoder_latency_s`]).
//! - **Which reference gap**: 20 ms ([`DEFAULT_MAX_REFERENCE_GAP_NS`]) unless the caller says
//!   otherwise.
//! - **How a run is fused** ([`fuse_path`] for files, streaming or — with `smooth` — in
//!   memory; [`fuse_resolved`] for a run in memory) and **what the report says**
//!   ([`report_of_run`], [`report_json`]).

use std::fmt;
use std::path::{Path, PathBuf};
use std::time::Instant;

use strut_kf::strut::analysis::run_accuracy;
pub use strut_kf::strut::calibration::Progress;
use strut_kf::strut::calibration::{
    AutoOptions, CalibrateOptions, Calibration, DefaultConfig, Method, auto_or_paper_with_progress,
    calibrate_with_progress,
};
use strut_kf::strut::fusion::{FusionConfig, FusionCounters};
use strut_kf::strut::metrics::{DEFAULT_MAX_REFERENCE_GAP_NS, ErrorStats};
use strut_kf::strut::offline::{FuseOptions, FusedRun, fuse_run};
use strut_kf::strut::run::Run;

use crate::config::{
    CalibrationRecord, ConfigError, ConfigFile, config_file_to_value, config_to_json,
    read_config_file,
};
use crate::error::IoError;
use crate::pipeline::{
    EstimateEncoder, FuseMetadata, PipelineError, PipelineOptions, PipelineReport, estimate_layout,
    fused_writer_options, write_fuse_metadata,
};
use crate::{Compression, Input, ReadOptions, RunWriter};

pub mod rest;

/// Seconds of the run read to learn its rates and metadata when nothing is tuned.
const META_WINDOW_S: f64 = 1.0;

/// The configuration a fuse is asked for (`--config`, `config=`).
#[derive(Debug, Clone, PartialEq)]
pub enum ConfigChoice {
    /// Tune the project's model on the run by innovation likelihood (the default).
    Auto,
    /// The paper's configuration ([`FusionConfig::paper`]).
    Paper,
    /// A configuration file of `strut tune -o` / `strut calibrate -o`.
    File(PathBuf),
    /// A configuration given in memory (Python's dicts), with the name reports show.
    Given {
        /// The configuration.
        config: Box<ConfigFile>,
        /// Its name in reports and in the output's `fuse.config` metadata.
        label: String,
    },
}

impl ConfigChoice {
    /// `auto`, `paper`, or a file's path. `best` is refused with a message naming what
    /// replaced it.
    pub fn parse(s: &str) -> Result<Self, AppError> {
        match s {
            "auto" => Ok(ConfigChoice::Auto),
            "paper" => Ok(ConfigChoice::Paper),
            "best" => Err(AppError::Usage(
                "the configuration \"best\" was renamed: use \"auto\" (tuned on this run by \
                 innovation likelihood), or `strut tune CAL.mcap -o machine.json` and then that \
                 file (see CHANGELOG.md)"
                    .to_owned(),
            )),
            "" => Err(AppError::Usage(
                "the configuration is empty: give auto, paper or a configuration file".to_owned(),
            )),
            file => Ok(ConfigChoice::File(PathBuf::from(file))),
        }
    }

    /// How long a window of the run [`resolve_for_file`] reads before it decides.
    fn window_s(&self) -> f64 {
        match self {
            ConfigChoice::Auto => AutoOptions::default().window_s,
            _ => META_WINDOW_S,
        }
    }
}

/// The configuration a fuse runs with, and where it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct Resolved {
    /// The filter's configuration.
    pub config: FusionConfig<f64>,
    /// Pre-correction offset subtracted from every accelerometer sample, m/s².
    pub accel_offset_mps2: f64,
    /// `auto`, `paper`, `paper (auto could not tune)`, or the file's path / the given label.
    pub label: String,
    /// Encoder latency removed from the encoder's timestamps, s.
    pub encoder_latency_s: f64,
    /// The tuning of `auto` (`None` for every other choice, and when `auto` fell back).
    pub tuning: Option<Calibration>,
    /// Wall seconds the decision took (the tuning, for `auto`).
    pub tuning_s: f64,
    /// What the user should hear about the decision: a fallback, a rate that differs from the
    /// calibration run's.
    pub warnings: Vec<String>,
}

/// Why a fuse could not run.
#[derive(Debug)]
#[non_exhaustive]
pub enum AppError {
    /// The request itself is wrong (an unknown configuration name, a negative latency, an
    /// output that would overwrite the input). Nothing was read or written.
    Usage(String),
    /// A configuration file could not be read.
    Config(Box<ConfigError>),
    /// The input could not be opened or read before fusing began, or the output not written.
    Io(Box<IoError>),
    /// The streaming pass failed before it wrote anything useful.
    Pipeline(Box<PipelineError>),
    /// The run is too short for what was asked (the message says what is needed).
    TooShort(String),
    /// A tuning search did not converge and the caller did not force the write.
    NotConverged {
        /// Filter passes spent.
        evaluations: usize,
    },
    /// The core refused the run or the configuration.
    Core {
        /// What was being done.
        during: &'static str,
        /// The core's error.
        error: strut_kf::Error,
    },
}

impl fmt::Display for AppError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            AppError::Usage(m) | AppError::TooShort(m) => f.write_str(m),
            AppError::NotConverged { evaluations } => write!(
                f,
                "the search did not converge in {evaluations} passes: the configuration was \
                 not written (raise the most evaluations, or force the write)"
            ),
            AppError::Config(e) => e.fmt(f),
            AppError::Io(e) => e.fmt(f),
            AppError::Pipeline(e) => e.fmt(f),
            AppError::Core { during, error } => write!(f, "{during}: {error}"),
        }
    }
}

impl std::error::Error for AppError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            AppError::Usage(_) | AppError::TooShort(_) | AppError::NotConverged { .. } => None,
            AppError::Config(e) => Some(&**e),
            AppError::Io(e) => Some(&**e),
            AppError::Pipeline(e) => Some(&**e),
            AppError::Core { error, .. } => Some(error),
        }
    }
}

impl From<IoError> for AppError {
    fn from(e: IoError) -> Self {
        AppError::Io(Box::new(e))
    }
}

impl From<ConfigError> for AppError {
    fn from(e: ConfigError) -> Self {
        AppError::Config(Box::new(e))
    }
}

fn check_latency(latency_s: Option<f64>) -> Result<(), AppError> {
    match latency_s {
        Some(l) if !(l.is_finite() && l >= 0.0) => Err(AppError::Usage(format!(
            "the encoder latency must be a finite number >= 0 s, got {l}"
        ))),
        _ => Ok(()),
    }
}

/// The warnings for each stream of `run` whose rate differs from the calibration run's
/// ([`crate::config::CalibrationRecord::rate_mismatches`]).
fn rate_warnings(file: &ConfigFile, run: &Run, label: &str) -> Vec<String> {
    let Some(c) = &file.calibration else {
        return Vec::new();
    };
    let hz = |p: Option<f64>| p.map(|p| 1.0 / p);
    c.rate_mismatches(hz(run.accel_period_s()), hz(run.encoder_period_s()))
        .into_iter()
        .map(|(what, now, cal)| {
            format!(
                "the {what} runs at {now:.1} Hz, the calibration run of {label} at {cal:.1} Hz; \
                 the tuned noise model may not carry over"
            )
        })
        .collect()
}

fn from_file(file: &ConfigFile, label: String, run: &Run, latency_s: Option<f64>) -> Resolved {
    Resolved {
        config: file.fusion,
        accel_offset_mps2: file.accel_offset_mps2.unwrap_or(0.0),
        encoder_latency_s: run.encoder_latency_s(latency_s, file.encoder_latency_s),
        warnings: rate_warnings(file, run, &label),
        label,
        tuning: None,
        tuning_s: 0.0,
    }
}

/// The configuration, offset and latency to fuse `run` with (`run` may be the start of a
/// longer run: [`resolve_for_file`] passes a window). `latency_s` overrides every other source
/// of the encoder latency.
pub fn resolve_for_run(
    run: &Run,
    choice: &ConfigChoice,
    latency_s: Option<f64>,
) -> Result<Resolved, AppError> {
    resolve(run, choice, latency_s, None, &|_, _| {})
}

/// [`resolve_for_run`], reporting `auto`'s tuning to `tuning` (filter passes done and
/// planned, [`Progress`]; nothing is reported for a configuration that needs no tuning).
pub fn resolve_for_run_with_progress(
    run: &Run,
    choice: &ConfigChoice,
    latency_s: Option<f64>,
    tuning: Progress<'_>,
) -> Result<Resolved, AppError> {
    resolve(run, choice, latency_s, None, tuning)
}

/// Refuses a run whose timestamps cannot be nanoseconds (`Run::check_time_unit`): every
/// front end fuses and tunes through here, so `strut` and `strut_kf` refuse the same runs.
fn check_time_unit(run: &Run) -> Result<(), AppError> {
    run.check_time_unit().map_err(|error| AppError::Core {
        during: "checking the run's timestamps",
        error,
    })
}

fn resolve(
    run: &Run,
    choice: &ConfigChoice,
    latency_s: Option<f64>,
    read_error: Option<&str>,
    tuning: Progress<'_>,
) -> Result<Resolved, AppError> {
    check_latency(latency_s)?;
    check_time_unit(run)?;
    let t0 = Instant::now();
    match choice {
        ConfigChoice::Paper => Ok(Resolved {
            config: FusionConfig::paper(),
            accel_offset_mps2: 0.0,
            label: "paper".to_owned(),
            encoder_latency_s: run.encoder_latency_s(latency_s, None),
            tuning: None,
            tuning_s: 0.0,
            warnings: Vec::new(),
        }),
        ConfigChoice::File(path) => {
            let file = read_config_file(path)?;
            Ok(from_file(&file, path.display().to_string(), run, latency_s))
        }
        ConfigChoice::Given { config, label } => {
            config.fusion.validate().map_err(|error| AppError::Core {
                during: "the given configuration",
                error,
            })?;
            Ok(from_file(config, label.clone(), run, latency_s))
        }
        ConfigChoice::Auto => {
            let opts = AutoOptions {
                encoder_latency_s: latency_s,
                ..AutoOptions::default()
            };
            let (min_accel, min_fixes) = TUNE_MIN_SAMPLES;
            let too_short = if run.accel.len() < min_accel {
                Some((min_accel, run.accel.len()))
            } else if run.encoder.len() < min_fixes {
                Some((min_fixes, run.encoder.len()))
            } else {
                None
            };
            // The library's one decision (strut_kf::strut::calibration::auto_or_paper): auto, or the
            // paper's filter where auto cannot tune — too little to tune on (a short run, or a
            // broken message early on) — so that the run is still fused and nothing intact is
            // lost; a stream then reports any read error itself.
            let d = match too_short {
                Some((needed, got)) => DefaultConfig {
                    config: FusionConfig::paper(),
                    encoder_latency_s: run.encoder_latency_s(latency_s, None),
                    tuning: None,
                    fallback: Some(strut_kf::Error::TooShort { needed, got }),
                },
                None => auto_or_paper_with_progress(run, &opts, tuning),
            };
            let warnings = d.fallback.as_ref().map_or_else(Vec::new, |e| {
                let why = read_error.map_or_else(|| e.to_string(), str::to_owned);
                vec![format!(
                    "auto could not tune on this run: {why}; fusing with the paper's \
                     configuration"
                )]
            });
            Ok(Resolved {
                config: d.config,
                accel_offset_mps2: 0.0,
                label: if d.fallback.is_some() {
                    "paper (auto could not tune)"
                } else {
                    "auto"
                }
                .to_owned(),
                encoder_latency_s: d.encoder_latency_s,
                tuning: d.tuning,
                tuning_s: t0.elapsed().as_secs_f64(),
                warnings,
            })
        }
    }
}

/// [`resolve_for_run`] for a file: it reads only the window the decision needs (the first
/// ≤ 60 s for `auto`, one second otherwise), so memory stays bounded.
pub fn resolve_for_file(
    input: &Path,
    strut: &str,
    choice: &ConfigChoice,
    latency_s: Option<f64>,
) -> Result<Resolved, AppError> {
    resolve_for_input(&Input::run_file(input), strut, choice, latency_s)
}

/// [`resolve_for_file`] of any [`Input`] (a strut run file or a ROS 2 bag).
pub fn resolve_for_input(
    input: &Input,
    strut: &str,
    choice: &ConfigChoice,
    latency_s: Option<f64>,
) -> Result<Resolved, AppError> {
    resolve_for_input_with_progress(input, strut, choice, latency_s, &|_, _| {})
}

/// [`resolve_for_input`], reporting `auto`'s tuning as [`resolve_for_run_with_progress`].
pub fn resolve_for_input_with_progress(
    input: &Input,
    strut: &str,
    choice: &ConfigChoice,
    latency_s: Option<f64>,
    tuning: Progress<'_>,
) -> Result<Resolved, AppError> {
    check_latency(latency_s)?;
    let (window, read_error) = input.read_window(strut, choice.window_s())?;
    resolve(&window, choice, latency_s, read_error.as_deref(), tuning)
}

/// A request to fuse one strut of a file (`strut fuse`, `strut_kf.fuse_file`).
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct FuseRequest {
    /// The run to fuse (MCAP).
    pub input: PathBuf,
    /// The output MCAP (never the input itself).
    pub output: PathBuf,
    /// The strut (default: [`crate::pipeline::default_strut`]).
    pub strut: Option<String>,
    /// The configuration.
    pub config: ConfigChoice,
    /// RTS-smooth (the whole run in memory) instead of streaming forward.
    pub smooth: bool,
    /// Encoder latency, s, overriding every other source.
    pub encoder_latency_s: Option<f64>,
    /// Write every N-th estimate (streaming only; the smoothed output has every one).
    pub estimate_every: u64,
    /// Estimates per `/S/estimate_block` message (`None`: the rule of [`estimate_layout`]).
    pub estimate_block: Option<usize>,
    /// Accelerometer samples per `/S/accel_block` message (`None`: the rule of
    /// [`crate::pipeline::writer_options`]).
    pub accel_block: Option<usize>,
    /// Chunk compression of the output.
    pub compression: Compression,
    /// Largest reference gap the accuracy interpolates across, ns (default 20 ms).
    pub max_reference_gap_ns: u64,
}

impl FuseRequest {
    /// Fuse `input` into `output` with every other choice at its default: `auto`, forward
    /// streaming, every estimate written, the latency from the run.
    pub fn new(input: impl Into<PathBuf>, output: impl Into<PathBuf>) -> Self {
        FuseRequest {
            input: input.into(),
            output: output.into(),
            strut: None,
            config: ConfigChoice::Auto,
            smooth: false,
            encoder_latency_s: None,
            estimate_every: 1,
            estimate_block: None,
            accel_block: None,
            compression: Compression::Zstd,
            max_reference_gap_ns: DEFAULT_MAX_REFERENCE_GAP_NS,
        }
    }

    /// What the output records as `fuse.estimate_every`: the smoothed output has every
    /// estimate.
    fn written_every(&self) -> u64 {
        if self.smooth { 1 } else { self.estimate_every }
    }
}

/// What a fuse did.
#[derive(Debug, Clone)]
pub struct FuseOutcome {
    /// The pass's report.
    pub report: PipelineReport,
    /// The configuration it ran with.
    pub resolved: Resolved,
    /// The input broke in the middle: why. Everything before the break was fused and written.
    pub error: Option<String>,
    /// Wall seconds of the pass (the decision excluded: [`Resolved::tuning_s`]).
    pub elapsed_s: f64,
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

/// Fuses one strut of a file as `req` asks: decides the configuration ([`resolve_for_file`],
/// or on the whole run with `smooth`), then streams it through
/// [`crate::pipeline::fuse_file_with_progress`] or, with `smooth`, fuses and smooths it in
/// memory. `progress` gets the accelerometer samples done so far (streaming only).
pub fn fuse_path(
    req: &FuseRequest,
    progress: &mut dyn FnMut(u64),
) -> Result<FuseOutcome, AppError> {
    fuse_input(&Input::run_file(&req.input), req, progress)
}

/// [`fuse_path`], reporting `auto`'s tuning to `tuning` as well ([`Progress`]: filter passes
/// done and planned, before the first sample is streamed).
pub fn fuse_path_with_tuning(
    req: &FuseRequest,
    tuning: Progress<'_>,
    progress: &mut dyn FnMut(u64),
) -> Result<FuseOutcome, AppError> {
    fuse_input_with_tuning(&Input::run_file(&req.input), req, tuning, progress)
}

/// [`fuse_path`] of an opened [`Input`] (a strut run file, or a ROS 2 bag with its mapping);
/// `req.input` is then only the name the output's metadata and the messages give it.
pub fn fuse_input(
    input: &Input,
    req: &FuseRequest,
    progress: &mut dyn FnMut(u64),
) -> Result<FuseOutcome, AppError> {
    fuse_input_with_tuning(input, req, &|_, _| {}, progress)
}

/// [`fuse_input`], reporting `auto`'s tuning as [`fuse_path_with_tuning`].
pub fn fuse_input_with_tuning(
    input: &Input,
    req: &FuseRequest,
    tuning: Progress<'_>,
    progress: &mut dyn FnMut(u64),
) -> Result<FuseOutcome, AppError> {
    check_latency(req.encoder_latency_s)?;
    if req.estimate_every == 0 {
        return Err(AppError::Usage(
            "estimate_every must be at least 1".to_owned(),
        ));
    }
    if same_file(&req.input, &req.output) {
        return Err(AppError::Usage(format!(
            "{}: the output would overwrite the input; choose another output",
            req.output.display()
        )));
    }
    let strut = match &req.strut {
        Some(s) => s.clone(),
        None => input.default_strut()?,
    };
    if req.smooth {
        let (run, truncated) = input.read_run_with(&strut, &ReadOptions::allow_truncated())?;
        let resolved =
            resolve_for_run_with_progress(&run, &req.config, req.encoder_latency_s, tuning)?;
        let t0 = Instant::now();
        let mut fused = fuse_resolved(&run, &resolved, true)?;
        // A bag's samples whose stamp went backwards, dropped by its reader (docs/ros2.md):
        // flagged where the streaming pass flags them, and counted.
        let latency_ns = (resolved.encoder_latency_s * 1e9).round() as u64;
        input.flag_out_of_order(&mut fused.estimates, latency_ns);
        if let Some(s) = fused.smoothed.as_mut() {
            input.flag_out_of_order(s, latency_ns);
        }
        let mut report = report_of_run(&run, &fused, req.max_reference_gap_ns);
        report.counters.out_of_order += input.out_of_order();
        report.truncated = truncated;
        report.messages = write_smoothed(req, run, &fused, &resolved)?;
        return Ok(FuseOutcome {
            report,
            resolved,
            error: None,
            elapsed_s: t0.elapsed().as_secs_f64(),
        });
    }
    let resolved =
        resolve_for_input_with_progress(input, &strut, &req.config, req.encoder_latency_s, tuning)?;
    let mut opts = PipelineOptions::new(strut, resolved.config, req.max_reference_gap_ns);
    opts.accel_offset_mps2 = resolved.accel_offset_mps2;
    opts.encoder_latency_s = resolved.encoder_latency_s;
    opts.estimate_every = req.estimate_every;
    opts.estimate_block = req.estimate_block;
    opts.accel_block = req.accel_block;
    opts.compression = req.compression;
    opts.input_label = Some(req.input.display().to_string());
    opts.config_label.clone_from(&resolved.label);
    let t0 = Instant::now();
    let (report, error) =
        match crate::pipeline::fuse_input_with_progress(input, &req.output, &opts, progress) {
            Ok(rep) => (rep, None),
            Err(PipelineError::Input { error, report }) => (*report, Some(error.to_string())),
            Err(e) => return Err(AppError::Pipeline(Box::new(e))),
        };
    Ok(FuseOutcome {
        report,
        resolved,
        error,
        elapsed_s: t0.elapsed().as_secs_f64(),
    })
}

/// Fuses a run in memory as [`Resolved`] says (its offset subtracted from the accelerometer,
/// its latency removed from the encoder), forward and, with `smooth`, RTS-smoothed: the
/// estimates [`fuse_path`] writes for the same run, bit for bit.
pub fn fuse_resolved(run: &Run, resolved: &Resolved, smooth: bool) -> Result<FusedRun, AppError> {
    let opts = FuseOptions {
        smooth,
        encoder_latency_s: resolved.encoder_latency_s,
    };
    let during = if smooth {
        "fusion with smoothing"
    } else {
        "fusion"
    };
    let core = |error| AppError::Core { during, error };
    if resolved.accel_offset_mps2 == 0.0 {
        return fuse_run(run, &resolved.config, &opts).map_err(core);
    }
    let mut pre = run.clone();
    for x in &mut pre.accel.accel_mps2 {
        *x -= resolved.accel_offset_mps2;
    }
    fuse_run(&pre, &resolved.config, &opts).map_err(core)
}

/// The report of a run fused in memory, as the streaming pass would give it: the counts, the
/// filter's counters and NIS, and the accuracy of the smoothed estimates (else the forward
/// ones) against the reference (position) and the truth (velocity), across reference gaps of at
/// most `max_reference_gap_ns`. `messages` and `truncated` are the caller's to fill.
pub fn report_of_run(run: &Run, fused: &FusedRun, max_reference_gap_ns: u64) -> PipelineReport {
    let es = fused.smoothed.as_deref().unwrap_or(&fused.estimates);
    let t: Vec<u64> = es.iter().map(|e| e.t_ns).collect();
    let mut rep = PipelineReport {
        strut: run.strut.clone(),
        accel: run.accel.len() as u64,
        encoder: run.encoder.len() as u64,
        reference: run.reference.as_ref().map_or(0, |r| r.len() as u64),
        truth: run.truth.as_ref().map_or(0, |r| r.t_ns.len() as u64),
        duplicate_accel_times: run.accel.t_ns.windows(2).filter(|w| w[0] == w[1]).count() as u64,
        counters: fused.counters,
        mean_nis: fused.mean_nis,
        log_likelihood: fused.log_likelihood,
        ..PipelineReport::default()
    };
    let p: Vec<f64> = es.iter().map(|e| e.position_m).collect();
    let v: Vec<f64> = es.iter().map(|e| e.velocity_mps).collect();
    let acc = run_accuracy(run, &t, &p, &v, max_reference_gap_ns);
    rep.position = acc.position;
    rep.velocity = acc.velocity;
    rep
}

/// Writes the smoothed output of [`fuse_path`]; returns the messages written.
fn write_smoothed(
    req: &FuseRequest,
    mut run: Run,
    fused: &FusedRun,
    resolved: &Resolved,
) -> Result<u64, AppError> {
    let es = fused.smoothed.as_deref().unwrap_or(&fused.estimates);
    let mut enc = EstimateEncoder::default();
    let estimates: Vec<(u64, crate::EstimateSample)> = es
        .iter()
        .zip(&fused.fixes)
        .map(|(e, f)| (e.t_ns, enc.sample(e, f.as_ref()).clone()))
        .collect();
    let rate = run.accel_period_s().map(|d| 1.0 / d);
    let opts = fused_writer_options(
        req.compression,
        req.accel_block,
        rate,
        estimate_layout(req.estimate_block, rate, 1),
    );
    let mut w = RunWriter::create(&req.output, &opts)?;
    w.add_strut(&run.strut)?;
    let meta = std::mem::take(&mut run.metadata);
    let input = req.input.display().to_string();
    write_fuse_metadata(
        &mut w,
        &meta,
        &FuseMetadata {
            input: &input,
            config_label: &resolved.label,
            config: &resolved.config,
            smooth: true,
            accel_offset_mps2: resolved.accel_offset_mps2,
            encoder_latency_s: resolved.encoder_latency_s,
            estimate_every: req.written_every(),
        },
    )?;
    w.write_run_with_estimates(&run, &estimates)?;
    Ok(w.finish()?.messages)
}

/// Fewest accelerometer samples and encoder fixes [`tune_run`] tunes on.
pub const TUNE_MIN_SAMPLES: (usize, usize) = (100, 10);

/// Options of [`tune_run`] (`strut tune`, `strut_kf.tune`).
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct TuneOptions {
    /// Encoder latency, s, when it is known (then it is not estimated).
    pub encoder_latency_s: Option<f64>,
    /// Most filter passes of the search (at least 10 are used).
    pub max_evaluations: usize,
}

impl Default for TuneOptions {
    fn default() -> Self {
        TuneOptions {
            encoder_latency_s: None,
            max_evaluations: 300,
        }
    }
}

/// A calibration run tuned: the configuration file to write and what the tuning found.
#[derive(Debug, Clone, PartialEq)]
pub struct Tuned {
    /// The file `strut tune -o` writes (with its `calibration` record and provenance note).
    pub file: ConfigFile,
    /// The tuning.
    pub calibration: Calibration,
    /// Wall seconds of the tuning.
    pub elapsed_s: f64,
}

impl Tuned {
    /// Whether the file may be written: a search that did not converge is written only when
    /// `force` says so (the error says how to go on).
    pub fn check_writable(&self, force: bool) -> Result<(), AppError> {
        if self.calibration.converged || force {
            Ok(())
        } else {
            Err(AppError::NotConverged {
                evaluations: self.calibration.evaluations,
            })
        }
    }

    /// How the tuning went, in words (`strut tune`'s report).
    pub fn method_text(&self) -> &'static str {
        match self.calibration.method {
            Method::Reference => "minimum forward error against the reference",
            Method::Likelihood => {
                "the encoder's held-out error and the innovation likelihood (the run has no \
                 reference: the model error is the uncalibrated prior)"
            }
        }
    }

    /// The tuning as one JSON object (`strut tune --json`, `strut_kf.tune(..., report=True)`).
    pub fn to_json(&self) -> serde_json::Value {
        let cal = &self.calibration;
        serde_json::json!({
            "method": cal.method.name(),
            "converged": cal.converged,
            "evaluations": cal.evaluations,
            "elapsed_s": self.elapsed_s,
            "position_std_m": cal.position_std_m,
            "coverage_2sigma": cal.coverage_2sigma,
            "mean_nis": json_num(cal.mean_nis),
            "noise_scale": json_num(cal.noise_scale),
            "encoder_latency_s": cal.encoder_latency_s,
            "latency_tuned": cal.latency_tuned,
            "config": config_file_to_value(&self.file),
        })
    }
}

/// Tunes the whole model on a calibration run ([`strut_kf::strut::calibration::calibrate`]: against
/// its reference, else by innovation likelihood) and builds the configuration file, its
/// `calibration` record naming `source`.
pub fn tune_run(run: &Run, source: &str, opts: &TuneOptions) -> Result<Tuned, AppError> {
    tune_run_with_progress(run, source, opts, &|_, _| {})
}

/// [`tune_run`], reporting the tuning to `progress` ([`Progress`]: filter passes done and
/// planned).
pub fn tune_run_with_progress(
    run: &Run,
    source: &str,
    opts: &TuneOptions,
    progress: Progress<'_>,
) -> Result<Tuned, AppError> {
    check_latency(opts.encoder_latency_s)?;
    check_time_unit(run)?;
    let (min_accel, min_fixes) = TUNE_MIN_SAMPLES;
    if run.accel.len() < min_accel || run.encoder.len() < min_fixes {
        return Err(AppError::TooShort(format!(
            "{source}: strut {}: too short to tune on ({} accelerometer samples, {} encoder \
             fixes; at least {min_accel} and {min_fixes} needed)",
            run.strut,
            run.accel.len(),
            run.encoder.len()
        )));
    }
    let t0 = Instant::now();
    let copts = CalibrateOptions {
        encoder_latency_s: opts.encoder_latency_s,
        max_evaluations: opts.max_evaluations.max(10),
        ..CalibrateOptions::default()
    };
    let cal = calibrate_with_progress(run, &copts, progress).map_err(|error| AppError::Core {
        during: "tuning",
        error,
    })?;
    let elapsed_s = t0.elapsed().as_secs_f64();
    let record = CalibrationRecord {
        method: cal.method.name().to_owned(),
        source: Some(source.to_owned()),
        accel_rate_hz: Some(cal.accel_rate_hz).filter(|v| v.is_finite()),
        encoder_rate_hz: Some(cal.encoder_rate_hz).filter(|v| v.is_finite()),
        position_std_m: cal.position_std_m,
        coverage_2sigma: cal.coverage_2sigma,
        mean_nis: Some(cal.mean_nis).filter(|v| v.is_finite()),
        evaluations: cal.evaluations,
        converged: cal.converged,
    };
    let mut tuned = Tuned {
        file: ConfigFile {
            fusion: cal.config,
            accel_offset_mps2: None,
            notes: Vec::new(),
            encoder_latency_s: Some(cal.encoder_latency_s),
            calibration: Some(record),
        },
        calibration: cal,
        elapsed_s,
    };
    let note = format!(
        "strut tune {source} --strut {}: {}",
        run.strut,
        tuned.method_text()
    );
    tuned.file.notes.push(note);
    Ok(tuned)
}

/// A command's whole run of one strut, as `strut tune`, `strut calibrate` and `strut allan`
/// (and their Python functions) read it: the strut named, else the input's default
/// ([`Input::default_strut`]: `strut`, or the file's only strut, or a bag's mapped strut); a
/// truncated input gives its intact part. Returns the run, the strut and where the input broke.
///
/// # Errors
/// [`AppError::Io`] when the input cannot be read or has no such strut.
pub fn read_command_run(
    input: &Input,
    strut: Option<&str>,
) -> Result<(Run, String, Option<String>), AppError> {
    let strut = match strut {
        Some(s) => s.to_owned(),
        None => input.default_strut()?,
    };
    let (run, truncated) = input.read_run_with(&strut, &ReadOptions::allow_truncated())?;
    Ok((run, strut, truncated))
}

/// The name a run held in memory goes by in notes and reports: its `sim.name` metadata (a
/// twin's preset), else `run`. Files go by their path.
pub fn run_source_label(run: &Run) -> String {
    run.meta("sim.name").unwrap_or("run").to_owned()
}

/// A finite float, or JSON `null`.
pub fn json_num(v: f64) -> serde_json::Value {
    if v.is_finite() {
        serde_json::json!(v)
    } else {
        serde_json::Value::Null
    }
}

/// Error statistics as JSON, in `unit_scale` units of the SI value (1e3: mm or mm/s).
pub fn stats_json(s: &ErrorStats, unit_scale: f64) -> serde_json::Value {
    serde_json::json!({
        "n": s.n,
        "skipped": s.skipped,
        "mean": s.mean * unit_scale,
        "std": s.std * unit_scale,
        "rms": s.rms * unit_scale,
        "max_abs": s.max_abs * unit_scale,
    })
}

/// The counters as a JSON object, one key a counter ([`FusionCounters::NAMES`]).
pub fn counters_json(c: &FusionCounters) -> serde_json::Value {
    serde_json::Value::Object(
        c.named()
            .map(|(k, v)| (k.to_owned(), serde_json::json!(v)))
            .collect(),
    )
}

/// The report of a fuse as one JSON object (`strut fuse --json`, the `report` of
/// `strut_kf.fuse`): which configuration ran and how it was tuned, the counts, counters, NIS and
/// accuracy (mm, mm/s). Paths and timings are the caller's to add.
pub fn report_json(r: &PipelineReport, resolved: &Resolved, smooth: bool) -> serde_json::Value {
    serde_json::json!({
        "strut": r.strut,
        "config": resolved.label,
        "tuning": resolved.tuning.as_ref().map(|t| serde_json::json!({
            "method": t.method.name(),
            "window_s": t.window_s,
            "evaluations": t.evaluations,
            "converged": t.converged,
            "latency_tuned": t.latency_tuned,
        })),
        "encoder_latency_s": resolved.encoder_latency_s,
        "config_values": serde_json::from_str::<serde_json::Value>(&config_to_json(&resolved.config))
            .unwrap_or_default(),
        "accel_offset_mps2": resolved.accel_offset_mps2,
        "smooth": smooth,
        "warnings": resolved.warnings,
        "samples": {
            "accel": r.accel,
            "encoder": r.encoder,
            "reference": r.reference,
            "truth": r.truth,
            "duplicate_accel_times": r.duplicate_accel_times,
        },
        "counters": counters_json(&r.counters),
        "nis_mean": json_num(r.mean_nis),
        "log_likelihood": json_num(r.log_likelihood),
        "accuracy": {
            "position_mm": r.position.as_ref().map(|s| stats_json(s, 1e3)),
            "velocity_mmps": r.velocity.as_ref().map(|s| stats_json(s, 1e3)),
        },
        "truncated": r.truncated,
    })
}

/// How a tuning is described in a text report.
pub fn method_text(m: Method) -> &'static str {
    match m {
        Method::Reference => "minimum error against the reference",
        Method::Likelihood => {
            "the encoder's held-out error (drive) and the innovation likelihood (noise)"
        }
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // the latencies are copied, not computed
mod tests {
    use super::*;

    #[test]
    fn best_is_refused_with_the_names_that_replace_it() {
        let e = ConfigChoice::parse("best").unwrap_err();
        assert!(matches!(e, AppError::Usage(_)));
        let m = e.to_string();
        assert!(m.contains("auto") && m.contains("strut tune"), "{m}");
        assert_eq!(ConfigChoice::parse("auto").unwrap(), ConfigChoice::Auto);
        assert_eq!(
            ConfigChoice::parse("m.json").unwrap(),
            ConfigChoice::File("m.json".into())
        );
    }

    #[test]
    fn a_negative_latency_is_a_usage_error_before_anything_is_read() {
        let run = Run::default();
        let e = resolve_for_run(&run, &ConfigChoice::Paper, Some(-1e-3)).unwrap_err();
        assert!(matches!(e, AppError::Usage(_)), "{e}");
    }

    #[test]
    fn auto_on_too_short_a_run_falls_back_to_the_paper_with_a_warning() {
        let mut run = Run {
            strut: "strut".into(),
            ..Run::default()
        };
        // Fewer than TUNE_MIN_SAMPLES: 50 accelerometer samples, 5 fixes.
        run.accel.t_ns = (0..50).map(|i| i * 1_000_000).collect();
        run.accel.accel_mps2 = vec![0.0; 50];
        run.accel.valid = vec![true; 50];
        run.encoder.t_ns = (0..5).map(|i| i * 10_000_000).collect();
        run.encoder.position_m = vec![0.0; 5];
        run.encoder.valid = vec![true; 5];
        let r = resolve_for_run(&run, &ConfigChoice::Auto, None).unwrap();
        assert_eq!(r.config, FusionConfig::paper());
        assert!(r.label.starts_with("paper"), "{}", r.label);
        assert_eq!(r.warnings.len(), 1);
        assert!(r.tuning.is_none());
    }

    #[test]
    fn the_latency_given_wins_over_the_metadata() {
        let mut run = Run::default();
        run.metadata
            .push(("encoder.latency_s".to_owned(), "0.002".to_owned()));
        let r = resolve_for_run(&run, &ConfigChoice::Paper, None).unwrap();
        assert_eq!(r.encoder_latency_s, 0.002);
        let r = resolve_for_run(&run, &ConfigChoice::Paper, Some(0.0005)).unwrap();
        assert_eq!(r.encoder_latency_s, 0.0005);
    }

    #[test]
    fn the_counters_json_has_every_counter_under_the_cores_name() {
        let c = FusionCounters {
            accel_samples: 1,
            accel_invalid: 2,
            fixes: 3,
            gated: 4,
            encoder_invalid: 5,
            out_of_order: 6,
            reinitialised: 7,
        };
        let j = counters_json(&c);
        let o = j.as_object().unwrap();
        assert_eq!(o.len(), 7);
        for (i, k) in FusionCounters::NAMES.iter().enumerate() {
            assert_eq!(o[*k], serde_json::json!(i as u64 + 1), "{k}");
        }
    }
}
