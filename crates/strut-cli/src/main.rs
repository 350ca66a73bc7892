//! `strut`: the command line of strut-kf — simulate a run of the digital twin, fuse a recorded
//! run's accelerometer with its encoder, calibrate from a static recording, read its Allan
//! deviation, inspect a file, and reproduce the paper's table (`strut demo`).
//!
//! See `docs/cli.md` for every command, its flags and the exit codes.

mod allan_cmd;
mod calibrate_cmd;
mod common;
mod demo;
mod eval_family;
mod fuse;
mod fuse_batch;
mod hexapod_cmd;
mod import_cmd;
mod info;
mod input_args;
mod plot;
mod simulate;
mod tune_cmd;

use std::process::ExitCode;

use clap::{Args, Parser, Subcommand, ValueEnum};

pub use common::{CliError, Outcome};

const LONG_ABOUT: &str = "\
strut measures the true length of a machine strut by fusing a strut accelerometer with the \
strut's encoder in a Kalman filter (Gao et al.). Runs are MCAP files (docs/mcap-schema.md).

Start with `strut demo`: it reproduces the paper's accuracy table on the digital twin.";

const EXIT_CODES: &str = "\
EXIT CODES:
  0  success
  1  runtime or data error: missing/unreadable file, a directory, an empty file, not MCAP, a \
foreign MCAP without strut topics, a message that does not match its schema, time going \
backwards, a bad configuration file, a filter failure
  2  usage error: unknown command or flag, bad flag value (e.g. an unknown preset)
  3  the input file was truncated or corrupt at its end: its intact part was read and used \
(outputs were written) and the message says where it broke; --allow-truncated makes this 0
  4  `fuse` of a batch (several inputs, a directory or a pattern): some run did not fuse whole \
(each is listed with its error, and in summary.csv); the others were fused";

/// The command line.
#[derive(Debug, Parser)]
#[command(
    name = "strut",
    version,
    about = "Strut length from accelerometer + encoder fusion (Kalman filter)",
    long_about = LONG_ABOUT,
    after_long_help = EXIT_CODES,
    after_help = "Exit codes: 0 ok, 1 runtime/data error, 2 usage error, 3 truncated input, 4 some runs of a batch failed (see --help)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// Chunk compression of written MCAP files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CompressionArg {
    /// zstd (default).
    Zstd,
    /// LZ4 (faster, larger).
    Lz4,
    /// Uncompressed.
    None,
}

impl From<CompressionArg> for strut_io::Compression {
    fn from(c: CompressionArg) -> Self {
        match c {
            CompressionArg::Zstd => strut_io::Compression::Zstd,
            CompressionArg::Lz4 => strut_io::Compression::Lz4,
            CompressionArg::None => strut_io::Compression::None,
        }
    }
}

/// Output options shared by the commands that write MCAP.
#[derive(Debug, Clone, Args)]
pub struct WriteArgs {
    /// Chunk compression.
    #[arg(long, value_enum, default_value_t = CompressionArg::Zstd)]
    pub compression: CompressionArg,
    /// Accelerometer samples per `/S/accel_block` message (0 = one sample a message on
    /// `/S/accel`). Default: blocks of 1000 when the accelerometer runs above 2 kHz, else
    /// one sample a message.
    #[arg(long, value_name = "N")]
    pub block: Option<usize>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Simulate a run of the digital twin and write it as MCAP.
    #[command(after_long_help = EXIT_CODES)]
    Simulate(simulate::SimulateArgs),
    /// Fuse a run's accelerometer with its encoder; writes the input's streams plus
    /// `/S/estimate`, prints the accuracy against the reference when the file has one. Many
    /// runs: `strut fuse DIR_OR_GLOB... -o OUTDIR/ [--jobs N]`.
    #[command(after_long_help = EXIT_CODES)]
    Fuse(fuse::FuseArgs),
    /// Calibrate a machine once: tune the whole model (noise, drive compliance, latency, the
    /// uncertainty model) against a calibration run's laser reference and write the
    /// configuration file for `fuse --config FILE`.
    #[command(after_long_help = EXIT_CODES)]
    Tune(tune_cmd::TuneArgs),
    /// Calibrate from a recording at rest: δa_p (bias), Allan noise terms → physical Q, R from
    /// the encoder step; writes a configuration file for `fuse --config FILE`.
    #[command(after_long_help = EXIT_CODES)]
    Calibrate(calibrate_cmd::CalibrateArgs),
    /// Allan deviation of a recording at rest, and the noise terms read off it.
    #[command(after_long_help = EXIT_CODES)]
    Allan(allan_cmd::AllanArgs),
    /// Summarise any MCAP file: topics, rates, duration, gaps, invalid samples, struts.
    #[command(after_long_help = EXIT_CODES)]
    Info(info::InfoArgs),
    /// Import a recording of another format (CSV) into a strut run file.
    #[command(after_long_help = EXIT_CODES)]
    Import(import_cmd::ImportArgs),
    /// The main job: the paper's accuracy table on the digital twin (Monte-Carlo over seeds),
    /// the data and plots of its Fig. 6 and Fig. 7.
    #[command(after_long_help = EXIT_CODES)]
    Demo(demo::DemoArgs),
    /// Calibrate a hexapod's six legs on a calibration run against its 6-DoF tracker: writes
    /// `leg1.json` … `leg6.json` for `fuse HEXAPOD.mcap --config DIR`.
    #[command(after_long_help = EXIT_CODES)]
    HexapodCalibrate(hexapod_cmd::HexapodCalibrateArgs),
    /// Accuracy on runs never seen: calibrate and score over a randomised family of machines.
    #[command(long_about = eval_family::ABOUT, after_long_help = EXIT_CODES)]
    EvalFamily(eval_family::EvalFamilyArgs),
    /// Write a long synthetic run fast, streaming (for throughput measurements of `fuse`; not
    /// the twin's physics).
    #[command(hide = true)]
    BenchGen(simulate::BenchGenArgs),
}

/// No Rust backtrace reaches a user: a closed stdout (`strut … | head`) ends the process
/// quietly, and anything else is reported as the bug it is.
fn install_panic_hook() {
    std::panic::set_hook(Box::new(|info| {
        let msg = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| (*s).to_owned())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_default();
        if msg.contains("Broken pipe") {
            std::process::exit(141);
        }
        let at = info
            .location()
            .map(|l| format!(" at {}:{}", l.file(), l.line()))
            .unwrap_or_default();
        eprintln!("strut: internal error (a bug, please report it){at}: {msg}");
    }));
}

fn main() -> ExitCode {
    install_panic_hook();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Simulate(a) => simulate::run(&a),
        Command::Fuse(a) => fuse::run(&a),
        Command::Tune(a) => tune_cmd::run(&a),
        Command::Calibrate(a) => calibrate_cmd::calibrate(&a),
        Command::Allan(a) => allan_cmd::allan(&a),
        Command::Info(a) => info::run(&a),
        Command::Import(a) => import_cmd::run(&a),
        Command::Demo(a) => demo::run(&a),
        Command::HexapodCalibrate(a) => hexapod_cmd::calibrate(&a),
        Command::EvalFamily(a) => eval_family::run(&a),
        Command::BenchGen(a) => simulate::bench_gen(&a),
    };
    match result {
        Ok(Outcome::Ok) => ExitCode::SUCCESS,
        Ok(Outcome::Truncated(msg)) => {
            eprintln!("strut: warning: {msg}");
            eprintln!(
                "strut: the intact part was used; exit code 3 (pass --allow-truncated to accept)"
            );
            ExitCode::from(3)
        }
        Err(e) => {
            eprintln!("strut: error: {e}");
            ExitCode::from(e.code)
        }
    }
}
