//! What the commands share: errors with exit codes, the progress bar, presets.

use std::fmt;
use std::io::IsTerminal;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// A failed command: the message for stderr and the process exit code (1 data/runtime error,
/// 2 usage error, 4 some runs of a batch failed).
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

impl From<strut_io::pipeline::PipelineError> for CliError {
    fn from(e: strut_io::pipeline::PipelineError) -> Self {
        CliError::data(e)
    }
}

impl From<strut_io::app::AppError> for CliError {
    fn from(e: strut_io::app::AppError) -> Self {
        match e {
            strut_io::app::AppError::Usage(m) => CliError::usage(m),
            e => CliError::data(e),
        }
    }
}

impl From<strut_io::fleet::FleetError> for CliError {
    fn from(e: strut_io::fleet::FleetError) -> Self {
        if let strut_io::fleet::FleetError::Request(e) = e {
            CliError::from(*e)
        } else if e.is_usage() {
            CliError::usage(e)
        } else {
            CliError::data(e)
        }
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

/// A bar on stderr over a tuning's filter passes (`done` of the library's planned `total`,
/// [`strut_io::app::Progress`]), hidden when stderr is not a terminal.
pub fn tuning_progress(what: &str) -> ProgressBar {
    let pb = if std::io::stderr().is_terminal() {
        ProgressBar::with_draw_target(Some(0), ProgressDrawTarget::stderr_with_hz(4))
    } else {
        ProgressBar::hidden()
    };
    pb.set_style(
        ProgressStyle::with_template("{msg} {bar:30} {pos}/{len} filter passes ({elapsed})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    pb.set_message(what.to_owned());
    pb
}

/// The preset names, for clap.
pub fn preset_parser() -> clap::builder::PossibleValuesParser {
    clap::builder::PossibleValuesParser::new(strut_sim::presets::NAMES)
}

/// A finite float, or JSON null.
pub use strut_io::app::json_num as num;
