//! `strut fuse`: a run through the fusion filter, streaming (bounded memory) or, with
//! `--smooth`, whole in memory with RTS smoothing.

use std::path::{Path, PathBuf};

use clap::Args;
use strut_io::app::{ConfigChoice, FuseOutcome, FuseRequest, fuse_input, method_text};
use strut_io::fleet;
use strut_io::pipeline::COMPARATOR_PENDING;
use strut_kf::strut::fusion::{FusionConfig, ProcessNoise};
use strut_kf::strut::metrics::ErrorStats;

use crate::WriteArgs;
use crate::common::{CliError, CmdResult, progress, truncation};
use crate::input_args::{RosArgs, print_notes};

/// Arguments of `strut fuse`.
#[derive(Debug, Args)]
#[allow(clippy::struct_excessive_bools)] // independent command-line switches
pub struct FuseArgs {
    /// The run to fuse (MCAP); or, for a batch, run files, directories (walked recursively for
    /// `*.mcap`) and patterns (`'runs/**/*.mcap'`, expanded here when quoted).
    #[arg(required = true, num_args = 1.., value_name = "INPUT")]
    pub inputs: Vec<PathBuf>,
    /// Output MCAP: the input's streams of the strut plus `/S/estimate` (never the input
    /// itself). For a batch (several inputs, a directory or a pattern, or an output ending in
    /// `/`): the output directory, which gets `<name>.fused.mcap` and `<name>.report.json` for
    /// each run (its path relative to the directory or pattern given) and `summary.csv`.
    #[arg(short, long, value_name = "OUT.mcap|OUTDIR/")]
    pub output: PathBuf,
    /// Batch: runs fused at once, on threads (default: the available cores).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub jobs: Option<u64>,
    /// Batch: show progress on stderr even when it is not a terminal (one line a finished
    /// run); on a terminal a bar is shown anyway.
    #[arg(long)]
    pub progress: bool,
    /// Strut to fuse (default: `strut`, or the file's only strut).
    #[arg(long, value_name = "S")]
    pub strut: Option<String>,
    /// Filter configuration: `auto` (default: the project's model tuned by innovation
    /// likelihood on the first ≤ 60 s of this run, within a budget of a few seconds, then the
    /// whole file streamed; no reference needed or used), `paper` (the paper's Q, R, P0), or a
    /// JSON file of `strut tune -o` / `strut calibrate -o` (schema in docs/cli.md).
    #[arg(long, default_value = "auto", value_name = "auto|paper|FILE.json")]
    pub config: String,
    /// RTS-smooth the estimates (offline). Reads the whole run into memory (about 200 bytes
    /// per accelerometer sample on top of the samples); without it `fuse` streams with
    /// bounded memory.
    #[arg(long)]
    pub smooth: bool,
    /// Print the report as one JSON object on stdout (for scripts).
    #[arg(long)]
    pub json: bool,
    /// Encoder latency to remove from the encoder's timestamps, s. Default: the configuration
    /// file's `encoder_latency_s`, else the run's `encoder.latency_s` metadata, else (for
    /// `auto`) estimated, else 0.
    #[arg(long, value_name = "L")]
    pub latency_s: Option<f64>,
    /// Accept a truncated input (use its intact part) with exit code 0 instead of 3.
    #[arg(long)]
    pub allow_truncated: bool,
    /// Write every N-th estimate to `/S/estimate` (and every estimate flagged gated, dropout,
    /// invalid or out of order); the accuracy is computed on all of them. For high rates:
    /// the one-message-per-estimate JSON topic is most of the cost of `fuse`.
    #[arg(long, default_value_t = 1, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub estimate_every: u64,
    /// Estimates per `/S/estimate_block` message (0 = one estimate a message on
    /// `/S/estimate`). Default: blocks of 1000 when the accelerometer runs above 2 kHz, with
    /// a decimated `/S/estimate` of about 100 Hz for plotting; else one a message.
    #[arg(long, value_name = "N")]
    pub estimate_block: Option<usize>,
    #[command(flatten)]
    pub write: WriteArgs,
    #[command(flatten)]
    pub ros: RosArgs,
}

fn describe(c: &FusionConfig<f64>) -> String {
    let q = match c.process_noise {
        ProcessNoise::Paper { q0_m2ps4 } => format!("paper Q(0) = {q0_m2ps4:.4e} m²/s⁴"),
        ProcessNoise::Physical {
            accel_white_psd_m2ps3,
            bias_rw_psd_m2ps5,
        } => format!(
            "physical Q: accel white PSD {accel_white_psd_m2ps3:.4e} m²/s³, bias RW PSD {bias_rw_psd_m2ps5:.4e} m²/s⁵"
        ),
    };
    format!(
        "{q}, jerk PSD {:.3e} m²/s⁵, R = {:.4e} m² (σ {:.3} µm), compliance {:.4e} s², τ {:.2} ms, play {:.1} µm, model error {:.1} µm, gate {}",
        c.jerk_psd_m2ps5,
        c.r_encoder_m2,
        c.r_encoder_m2.sqrt() * 1e6,
        c.compliance_s2,
        c.compliance_tau_s * 1e3,
        c.backlash_m * 1e6,
        c.model_error_m * 1e6,
        c.gate_chi2
            .map_or_else(|| "none".to_owned(), |g| format!("χ² {g}"))
    )
}

/// The request every input gets (its paths are the caller's to set).
fn request(a: &FuseArgs, input: &Path, output: &Path) -> Result<FuseRequest, CliError> {
    let mut req = FuseRequest::new(input, output);
    req.strut.clone_from(&a.strut);
    req.config = ConfigChoice::parse(&a.config)?;
    req.smooth = a.smooth;
    req.encoder_latency_s = a.latency_s;
    req.estimate_every = a.estimate_every;
    req.estimate_block = a.estimate_block;
    req.accel_block = a.write.block;
    req.compression = a.write.compression.into();
    Ok(req)
}

/// Runs `fuse`: the decisions are [`strut_io::app::fuse_path`]'s (one run) and
/// [`strut_io::fleet`]'s (a batch); this parses and prints.
pub fn run(a: &FuseArgs) -> CmdResult {
    if fleet::is_batch(&a.inputs, &a.output) {
        return crate::fuse_batch::run(a, request(a, Path::new(""), Path::new(""))?);
    }
    let path = &a.inputs[0];
    if a.ros.ros2_map.is_none() && strut_io::hexapod::is_hexapod_file(path).unwrap_or(false) {
        return crate::hexapod_cmd::fuse_file(a, path);
    }
    let req = request(a, path, &a.output)?;
    let input = a.ros.open(path, a.strut.as_deref())?;
    let pb = progress(&format!("fusing {}", path.display()));
    let out = fuse_input(&input, &req, &mut |n| pb.set_position(n));
    pb.finish_and_clear();
    let out = out?;
    print_notes(&input);
    for w in &out.resolved.warnings {
        eprintln!("strut: warning: {}: {w}", path.display());
    }
    print_report(a, path, &out);
    if let Some(e) = &out.error {
        return Err(CliError::data(format!(
            "{e}\n(the {} samples before it were fused and written to {})",
            out.report.accel,
            a.output.display()
        )));
    }
    Ok(truncation(out.report.truncated.clone(), a.allow_truncated))
}

#[allow(clippy::too_many_lines)] // the text report
fn print_report(a: &FuseArgs, input: &Path, out: &FuseOutcome) {
    let (r, resolved, elapsed_s) = (&out.report, &out.resolved, out.elapsed_s);
    let (cfg, label, offset) = (
        &resolved.config,
        resolved.label.as_str(),
        resolved.accel_offset_mps2,
    );
    let rate = r.accel as f64 / elapsed_s.max(1e-9);
    let c = &r.counters;
    if a.json {
        println!("{}", fleet::outcome_json(out, input, &a.output, a.smooth));
        return;
    }
    println!(
        "{} → {} (strut {}, {})",
        input.display(),
        a.output.display(),
        r.strut,
        if a.smooth {
            "RTS-smoothed, in memory"
        } else {
            "forward, streaming"
        }
    );
    println!("config: {label}: {}", describe(cfg));
    if let Some(t) = &resolved.tuning {
        println!(
            "tuned by {} on the first {:.1} s in {} passes ({:.1} s){}; latency {:.3} ms{}",
            method_text(t.method),
            t.window_s,
            t.evaluations,
            resolved.tuning_s,
            if t.converged { "" } else { ", budget spent" },
            resolved.encoder_latency_s * 1e3,
            if t.latency_tuned { " (estimated)" } else { "" }
        );
    } else {
        println!(
            "encoder latency: {:.3} ms",
            resolved.encoder_latency_s * 1e3
        );
    }
    if offset != 0.0 {
        println!("pre-correction: {offset:.6} m/s² subtracted from the accelerometer");
    }
    println!(
        "samples: {} accelerometer, {} encoder, {} reference, {} truth",
        r.accel, r.encoder, r.reference, r.truth
    );
    if r.duplicate_accel_times > 0 {
        println!(
            "note: {} accelerometer samples share a timestamp with the one before (kept, in file order)",
            r.duplicate_accel_times
        );
    }
    if r.position.is_some() || r.velocity.is_some() {
        println!();
        println!("| error | n | mean | STD | RMS | max |");
        println!("|---|---|---|---|---|---|");
        let row = |name: &str, s: &ErrorStats| {
            println!(
                "| {name} | {} | {:.4} | {:.4} | {:.4} | {:.4} |",
                s.n,
                s.mean * 1e3,
                s.std * 1e3,
                s.rms * 1e3,
                s.max_abs * 1e3
            );
        };
        if let Some(s) = &r.position {
            row("position vs reference (mm)", s);
        }
        if let Some(s) = &r.velocity {
            row("velocity vs truth (mm/s)", s);
        }
        println!();
    } else if r.reference == 0 {
        println!("accuracy: the file has no reference (laser) samples");
    }
    if r.comparator_overflow > 0 {
        println!(
            "note: {} estimates were not compared (more than {COMPARATOR_PENDING} between two reference samples)",
            r.comparator_overflow
        );
    }
    println!(
        "NIS mean: {} (≈ 1 for a consistent filter); log-likelihood {:.1}",
        if r.mean_nis.is_finite() {
            format!("{:.3}", r.mean_nis)
        } else {
            "– (no fix)".to_owned()
        },
        r.log_likelihood
    );
    println!(
        "counters: {} fixes, {} gated, {} encoder invalid, {} accelerometer invalid, {} out of order, {} re-initialised",
        c.fixes, c.gated, c.encoder_invalid, c.accel_invalid, c.out_of_order, c.reinitialised
    );
    println!(
        "wrote {} messages in {elapsed_s:.2} s ({:.0} accelerometer samples/s)",
        r.messages, rate
    );
}
