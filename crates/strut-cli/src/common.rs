//! What the commands share: errors with exit codes, the progress bar, the estimate-flag
//! mapping, presets, the accelerometer layout of written files.

use std::fmt;
use std::io::IsTerminal;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use strut_io::{AccelLayout, EstimateLayout, EstimateSample, WriterOptions};
use strut_kf::fusion::{Estimate, FixOutcome, flags};

/// A failed command: the message for stderr and the process exit code (1 data/runtime error,
/// 2 usage error).
#[derive(Debug)]
pub struct CliError {
    /// Exit code.
    pub code: u8,
    /// Human-readable message (names the file, topic, sequence where it applies).
    pub msg: String,
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.msg)
    }
}

impl CliError {
    /// A runtime or data error (exit code 1).
    pub fn data(msg: impl fmt::Display) -> Self {
        CliError {
            code: 1,
            msg: msg.to_string(),
        }
    }
    /// A usage error (exit code 2).
    pub fn usage(msg: impl fmt::Display) -> Self {
        CliError {
            code: 2,
            msg: msg.to_string(),
        }
    }
}

impl From<strut_io::IoError> for CliError {
    fn from(e: strut_io::IoError) -> Self {
        CliError::data(e)
    }
}

impl From<strut_io::config::ConfigError> for CliError {
    fn from(e: strut_io::config::ConfigError) -> Self {
        CliError::data(e)
    }
}

impl From<strut_eval::EvalError> for CliError {
    fn from(e: strut_eval::EvalError) -> Self {
        CliError::data(e)
    }
}

impl From<strut_sim::SimError> for CliError {
    fn from(e: strut_sim::SimError) -> Self {
        CliError::data(format!("simulator: {e}"))
    }
}

/// A core error during `what`.
pub fn core(what: &'static str) -> impl FnOnce(strut_kf::Error) -> CliError {
    move |e| CliError::data(format!("{what}: {e}"))
}

/// An I/O error on `path` during `what`.
pub fn io(path: &std::path::Path, what: &'static str) -> impl FnOnce(std::io::Error) -> CliError {
    let p = path.display().to_string();
    move |e| CliError::data(format!("{p}: {what}: {e}"))
}

/// How a command that did its work ended.
#[derive(Debug)]
pub enum Outcome {
    /// Everything went well (exit 0).
    Ok,
    /// The input was truncated: the intact part was used (exit 3).
    Truncated(String),
}

/// Result of a command.
pub type CmdResult = Result<Outcome, CliError>;

/// The truncation outcome: a warning always, exit 3 unless `allow`.
pub fn truncation(msg: Option<String>, allow: bool) -> Outcome {
    match msg {
        Some(m) if !allow => Outcome::Truncated(m),
        Some(m) => {
            eprintln!("strut: warning: {m} (the intact part was used: --allow-truncated)");
            Outcome::Ok
        }
        None => Outcome::Ok,
    }
}

/// A spinner on stderr counting samples, hidden when stderr is not a terminal.
pub fn progress(what: &str) -> ProgressBar {
    let pb = if std::io::stderr().is_terminal() {
        ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr_with_hz(4))
    } else {
        ProgressBar::hidden()
    };
    pb.set_style(
        ProgressStyle::with_template("{spinner} {msg} {human_pos} samples ({per_sec}, {elapsed})")
            .unwrap_or_else(|_| ProgressStyle::default_spinner()),
    );
    pb.set_message(what.to_owned());
    pb
}

/// The preset names, for clap.
pub fn preset_parser() -> clap::builder::PossibleValuesParser {
    clap::builder::PossibleValuesParser::new(strut_sim::presets::NAMES)
}

/// The MCAP flag name of each bit of the core's [`flags`], in bit order (`docs/cli.md`,
/// `docs/mcap-schema.md`): `invalid_input` is the format's name for an invalid accelerometer
/// sample; the others are the core's names ([`flags::NAMES`]).
pub const FLAG_NAMES: [&str; 8] = [
    "fix",             // flags::FIX
    "gated",           // flags::GATED (format name)
    "dropout",         // flags::DROPOUT (format name)
    "invalid_input",   // flags::ACCEL_INVALID (format name)
    "encoder_invalid", // flags::ENCODER_INVALID
    "out_of_order",    // flags::OUT_OF_ORDER
    "uninitialised",   // flags::UNINITIALISED
    "reinitialised",   // flags::REINITIALISED
];

const _: () = {
    assert!(flags::FIX == 1 && flags::UNINITIALISED == 1 << 6 && flags::REINITIALISED == 1 << 7);
    assert!(FLAG_NAMES.len() == flags::NAMES.len());
};

/// Converts estimates into MCAP estimate samples, reusing the flag strings of each bit mask.
#[derive(Debug, Default)]
pub struct EstimateEncoder {
    cache: std::collections::HashMap<u16, Vec<String>>,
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

/// Writer options: `compression`, and the accelerometer layout for `rate_hz` (or as `block`
/// asks: 0 = one sample a message).
pub fn writer_options(
    compression: strut_io::Compression,
    block: Option<usize>,
    rate_hz: Option<f64>,
) -> WriterOptions {
    let block_len = block.unwrap_or(if rate_hz.is_some_and(|r| r > 2000.0) {
        1000
    } else {
        0
    });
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

/// The estimate layout of `fuse`'s output: blocks of `block` estimates on `/S/estimate_block`
/// (0 = one estimate a message on `/S/estimate`); by default blocks of 1000 when the
/// accelerometer runs above 2 kHz (the rule of the accelerometer's blocks), with a decimated
/// `/S/estimate` of about 100 Hz for plotting. `every` is `--estimate-every`.
pub fn estimate_layout(block: Option<usize>, rate_hz: Option<f64>, every: u64) -> EstimateLayout {
    let block_len = block.unwrap_or(if rate_hz.is_some_and(|r| r > 2000.0) {
        1000
    } else {
        0
    });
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

/// Statistics in mm (or mm/s) as JSON.
pub fn stats_json(s: &strut_kf::metrics::ErrorStats) -> serde_json::Value {
    serde_json::json!({
        "n": s.n,
        "skipped": s.skipped,
        "mean": s.mean * 1e3,
        "std": s.std * 1e3,
        "rms": s.rms * 1e3,
        "max_abs": s.max_abs * 1e3,
    })
}

/// A finite float, or JSON null.
pub fn num(v: f64) -> serde_json::Value {
    if v.is_finite() {
        serde_json::json!(v)
    } else {
        serde_json::Value::Null
    }
}
