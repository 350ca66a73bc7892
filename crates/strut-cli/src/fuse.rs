//! `strut fuse`: a run through the fusion filter, streaming (bounded memory) or, with
//! `--smooth`, whole in memory with RTS smoothing.

use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::Args;
use strut_io::config::{CalibrationRecord, ConfigFile, config_to_json, read_config_file};
use strut_io::pipeline::{
    COMPARATOR_PENDING, EstimateEncoder, FuseMetadata, PipelineError, PipelineOptions,
    PipelineReport, default_strut, estimate_layout, write_fuse_metadata, writer_options,
};
use strut_io::{ReadOptions, RunWriter};
use strut_kf::calibration::{AutoOptions, Calibration, Method, auto_or_paper};
use strut_kf::fusion::{FusionConfig, ProcessNoise};
use strut_kf::metrics::{ErrorStats, compare_to_reference};
use strut_kf::offline::{FuseOptions, fuse_run};
use strut_kf::run::Run;

use crate::WriteArgs;
use crate::common::{CliError, CmdResult, core, num, progress, stats_json, truncation};

/// Largest reference gap interpolated across (as the paper's evaluation, strut-eval).
const MAX_GAP_NS: u64 = strut_eval::REFERENCE_MAX_GAP_NS;

/// Arguments of `strut fuse`.
#[derive(Debug, Args)]
pub struct FuseArgs {
    /// The run to fuse (MCAP).
    pub input: PathBuf,
    /// Output MCAP: the input's streams of the strut plus `/S/estimate` (never the input
    /// itself).
    #[arg(short, long, value_name = "OUT.mcap")]
    pub output: PathBuf,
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
}

fn describe(c: &FusionConfig<f64>) -> String {
    let q = match c.process_noise {
        ProcessNoise::Paper { q0_m2ps4 } => format!("paper Q(0) = {q0_m2ps4:.4e} m²/s⁴"),
        ProcessNoise::Physical {
            accel_white_psd,
            bias_rw_psd,
        } => format!(
            "physical Q: accel white PSD {accel_white_psd:.4e} m²/s³, bias RW PSD {bias_rw_psd:.4e} m²/s⁵"
        ),
    };
    format!(
        "{q}, jerk PSD {:.3e} m²/s⁵, R = {:.4e} m² (σ {:.3} µm), compliance {:.4e} s², τ {:.2} ms, model error {:.1} µm, gate {}",
        c.jerk_psd_m2ps5,
        c.r_encoder_m2,
        c.r_encoder_m2.sqrt() * 1e6,
        c.compliance_s2,
        c.compliance_tau_s * 1e3,
        c.model_error_m * 1e6,
        c.gate_chi2
            .map_or_else(|| "none".to_owned(), |g| format!("χ² {g}"))
    )
}

fn read_whole(a: &FuseArgs, strut: &str) -> Result<(Run, Option<String>), CliError> {
    let (run, trunc) = strut_io::read_run_with(&a.input, strut, &ReadOptions::allow_truncated())?;
    Ok((run, trunc.map(|e| e.to_string())))
}

/// The configuration a fuse runs with, and where it came from.
pub struct Resolved {
    /// The filter's configuration.
    pub config: FusionConfig<f64>,
    /// Pre-correction offset, m/s².
    pub offset: f64,
    /// `auto`, `paper` or the file's path.
    pub label: String,
    /// Encoder latency removed from the encoder's timestamps, s.
    pub latency_s: f64,
    /// The tuning of `auto`.
    pub tuning: Option<Calibration>,
    /// CPU-wall seconds the tuning took.
    pub tuning_s: f64,
}

/// `--config auto|paper|FILE`: the configuration, with `auto` tuned on the run's start.
fn resolve_config(
    a: &FuseArgs,
    strut: &str,
    whole: &mut Option<(Run, Option<String>)>,
) -> Result<Resolved, CliError> {
    // The metadata only: a window of no time reads the first message's record.
    let meta_latency = || {
        strut_io::pipeline::read_window(&a.input, strut, 0.0)
            .map_or(a.latency_s.unwrap_or(0.0), |(r, _)| {
                r.encoder_latency_s(a.latency_s, None)
            })
    };
    match a.config.as_str() {
        "paper" => Ok(Resolved {
            config: FusionConfig::paper(),
            offset: 0.0,
            label: "paper".to_owned(),
            latency_s: meta_latency(),
            tuning: None,
            tuning_s: 0.0,
        }),
        "best" => Err(CliError::usage(
            "--config best was renamed: use --config auto (tuned on this run without a reference), \
             or `strut tune CAL.mcap -o machine.json` then --config machine.json (see CHANGELOG.md)",
        )),
        "auto" => {
            let t0 = Instant::now();
            let (run, read_error) = if a.smooth {
                let w = read_whole(a, strut)?;
                let r = w.0.clone();
                *whole = Some(w);
                (r, None)
            } else {
                strut_io::pipeline::read_window(&a.input, strut, AutoOptions::default().window_s)?
            };
            let opts = AutoOptions {
                encoder_latency_s: a.latency_s,
                ..AutoOptions::default()
            };
            // The library decides (as for Python): auto, or the paper's filter where auto
            // cannot tune, so that the run is still fused and nothing intact is lost; the
            // stream then reports any read error itself.
            let d = auto_or_paper(&run, &opts);
            let label = if let Some(e) = &d.fallback {
                let why = read_error.map_or_else(|| e.to_string(), |r| r.to_string());
                eprintln!(
                    "strut: warning: --config auto could not tune on {}: {why}; fusing with the paper's configuration",
                    a.input.display()
                );
                "paper (auto could not tune)"
            } else {
                "auto"
            };
            Ok(Resolved {
                config: d.config,
                offset: 0.0,
                label: label.to_owned(),
                latency_s: d.encoder_latency_s,
                tuning_s: t0.elapsed().as_secs_f64(),
                tuning: d.tuning,
            })
        }
        file => {
            let ConfigFile {
                fusion,
                accel_offset_mps2,
                encoder_latency_s,
                calibration,
                ..
            } = read_config_file(file)?;
            let (run, _) = strut_io::pipeline::read_window(&a.input, strut, 1.0)?;
            if let Some(c) = &calibration {
                warn_rates(c, &run, &a.input);
            }
            let latency_s = run.encoder_latency_s(a.latency_s, encoder_latency_s);
            Ok(Resolved {
                config: fusion,
                offset: accel_offset_mps2.unwrap_or(0.0),
                label: file.to_owned(),
                latency_s,
                tuning: None,
                tuning_s: 0.0,
            })
        }
    }
}

/// A warning for each stream whose rate differs from the calibration run's
/// ([`CalibrationRecord::rate_mismatches`]).
fn warn_rates(c: &CalibrationRecord, run: &Run, input: &Path) {
    let hz = |p: Option<f64>| p.map(|p| 1.0 / p);
    for (what, now, cal) in c.rate_mismatches(hz(run.accel_period_s()), hz(run.encoder_period_s()))
    {
        eprintln!(
            "strut: warning: {}: the {what} runs at {now:.1} Hz, the calibration run at {cal:.1} Hz; the tuned noise model may not carry over",
            input.display()
        );
    }
}

/// Runs `fuse`.
pub fn run(a: &FuseArgs) -> CmdResult {
    if let Some(l) = a.latency_s
        && !(l.is_finite() && l >= 0.0)
    {
        return Err(CliError::usage(format!(
            "--latency-s must be a finite number >= 0, got {l}"
        )));
    }
    if same_file(&a.input, &a.output) {
        return Err(CliError::usage(format!(
            "{}: the output would overwrite the input; choose another -o",
            a.output.display()
        )));
    }
    let strut = match &a.strut {
        Some(s) => s.clone(),
        None => default_strut(&a.input)?,
    };
    let mut whole: Option<(Run, Option<String>)> = None;
    let resolved = resolve_config(a, &strut, &mut whole)?;
    let (cfg, offset, label) = (resolved.config, resolved.offset, resolved.label.clone());
    let t0 = Instant::now();
    let (report, error) = if a.smooth {
        let (run, trunc) = match whole {
            Some(w) => w,
            None => read_whole(a, &strut)?,
        };
        (
            smooth(a, run, trunc, &cfg, offset, &label, resolved.latency_s)?,
            None,
        )
    } else {
        drop(whole);
        stream(a, strut, cfg, offset, label.clone(), resolved.latency_s)?
    };
    let elapsed = t0.elapsed().as_secs_f64();
    print_report(a, &report, error.as_deref(), &resolved, elapsed);
    if let Some(e) = &error {
        return Err(CliError::data(format!(
            "{e}\n(the {} samples before it were fused and written to {})",
            report.accel,
            a.output.display()
        )));
    }
    Ok(truncation(report.truncated.clone(), a.allow_truncated))
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

/// The `fuse.*` metadata of this command's output.
fn fuse_metadata<'a>(
    a: &FuseArgs,
    input: &'a str,
    cfg: &'a FusionConfig<f64>,
    label: &'a str,
    offset: f64,
    latency_s: f64,
) -> FuseMetadata<'a> {
    FuseMetadata {
        input,
        config_label: label,
        config: cfg,
        smooth: a.smooth,
        accel_offset_mps2: offset,
        encoder_latency_s: latency_s,
        estimate_every: if a.smooth { 1 } else { a.estimate_every },
    }
}

/// The streaming pass ([`strut_io::pipeline::fuse_file`]): its report, and the error that
/// ended it early (the output then holds everything before it).
fn stream(
    a: &FuseArgs,
    strut: String,
    cfg: FusionConfig<f64>,
    offset: f64,
    label: String,
    latency_s: f64,
) -> Result<(PipelineReport, Option<String>), CliError> {
    let mut opts = PipelineOptions::new(strut, cfg, MAX_GAP_NS);
    opts.accel_offset_mps2 = offset;
    opts.encoder_latency_s = latency_s;
    opts.estimate_every = a.estimate_every;
    opts.estimate_block = a.estimate_block;
    opts.accel_block = a.write.block;
    opts.compression = a.write.compression.into();
    opts.input_label = Some(a.input.display().to_string());
    opts.config_label = label;
    let pb = progress(&format!("fusing {}", a.input.display()));
    let r = strut_io::pipeline::fuse_file_with_progress(&a.input, &a.output, &opts, &mut |n| {
        pb.set_position(n);
    });
    pb.finish_and_clear();
    match r {
        Ok(rep) => Ok((rep, None)),
        Err(PipelineError::Input { error, report }) => Ok((*report, Some(error.to_string()))),
        Err(e) => Err(e.into()),
    }
}

/// The whole run in memory, forward filter + RTS smoother.
fn smooth(
    a: &FuseArgs,
    mut run: Run,
    truncated: Option<String>,
    cfg: &FusionConfig<f64>,
    offset: f64,
    label: &str,
    latency_s: f64,
) -> Result<PipelineReport, CliError> {
    let mut pre = run.clone();
    for x in &mut pre.accel.accel_mps2 {
        *x -= offset;
    }
    let fused = fuse_run(
        &pre,
        cfg,
        &FuseOptions {
            smooth: true,
            encoder_latency_s: latency_s,
        },
    )
    .map_err(core("fusion with smoothing"))?;
    drop(pre);
    let es = fused.smoothed.as_deref().unwrap_or(&fused.estimates);
    let mut enc = EstimateEncoder::default();
    let estimates: Vec<(u64, strut_io::EstimateSample)> = es
        .iter()
        .zip(&fused.fixes)
        .map(|(e, f)| (e.t_ns, enc.sample(e, f.as_ref()).clone()))
        .collect();
    let t: Vec<u64> = es.iter().map(|e| e.t_ns).collect();
    let mut rep = PipelineReport::default();
    rep.strut.clone_from(&run.strut);
    rep.accel = run.accel.len() as u64;
    rep.encoder = run.encoder.len() as u64;
    rep.reference = run.reference.as_ref().map_or(0, |r| r.len() as u64);
    rep.truth = run.truth.as_ref().map_or(0, |r| r.t_ns.len() as u64);
    rep.duplicate_accel_times = run.accel.t_ns.windows(2).filter(|w| w[0] == w[1]).count() as u64;
    rep.counters = fused.counters;
    rep.mean_nis = fused.mean_nis;
    rep.log_likelihood = fused.log_likelihood;
    rep.truncated = truncated;
    if let Some(r) = run.reference.as_ref().filter(|r| !r.is_empty()) {
        let p: Vec<f64> = es.iter().map(|e| e.position_m).collect();
        rep.position =
            compare_to_reference(&t, &p, &r.t_ns, &r.position_m, Some(&r.valid), MAX_GAP_NS).ok();
    }
    if let Some(tr) = run.truth.as_ref().filter(|r| !r.t_ns.is_empty()) {
        let v: Vec<f64> = es.iter().map(|e| e.velocity_mps).collect();
        rep.velocity =
            compare_to_reference(&t, &v, &tr.t_ns, &tr.velocity_mps, None, MAX_GAP_NS).ok();
    }
    let rate = run.accel_period_s().map(|d| 1.0 / d);
    let opts = writer_options(a.write.compression.into(), a.write.block, rate)
        .estimate_layout(estimate_layout(a.estimate_block, rate, 1));
    let mut w = RunWriter::create(&a.output, &opts)?;
    w.add_strut(&run.strut)?;
    let meta = std::mem::take(&mut run.metadata);
    let input = a.input.display().to_string();
    write_fuse_metadata(
        &mut w,
        &meta,
        &fuse_metadata(a, &input, cfg, label, offset, latency_s),
    )?;
    w.write_run_with_estimates(&run, &estimates)?;
    rep.messages = w.finish()?.messages;
    Ok(rep)
}

#[allow(clippy::too_many_lines)] // the JSON object and the text report
fn print_report(
    a: &FuseArgs,
    r: &PipelineReport,
    error: Option<&str>,
    resolved: &Resolved,
    elapsed_s: f64,
) {
    let (cfg, label, offset) = (&resolved.config, resolved.label.as_str(), resolved.offset);
    let rate = r.accel as f64 / elapsed_s.max(1e-9);
    let c = &r.counters;
    if a.json {
        let obj = serde_json::json!({
            "input": a.input.display().to_string(),
            "output": a.output.display().to_string(),
            "strut": r.strut,
            "config": label,
            "tuning": resolved.tuning.as_ref().map(|t| serde_json::json!({
                "method": t.method.name(),
                "window_s": t.window_s,
                "evaluations": t.evaluations,
                "converged": t.converged,
                "latency_tuned": t.latency_tuned,
                "elapsed_s": resolved.tuning_s,
            })),
            "encoder_latency_s": resolved.latency_s,
            "config_values": serde_json::from_str::<serde_json::Value>(&config_to_json(cfg)).unwrap_or_default(),
            "accel_offset_mps2": offset,
            "smooth": a.smooth,
            "samples": {
                "accel": r.accel,
                "encoder": r.encoder,
                "reference": r.reference,
                "truth": r.truth,
                "duplicate_accel_times": r.duplicate_accel_times,
            },
            "counters": {
                "accel_samples": c.accel_samples,
                "accel_invalid": c.accel_invalid,
                "fixes": c.fixes,
                "gated": c.gated,
                "encoder_invalid": c.encoder_invalid,
                "out_of_order": c.out_of_order,
                "reinitialised": c.reinitialised,
            },
            "nis_mean": num(r.mean_nis),
            "log_likelihood": num(r.log_likelihood),
            "accuracy": {
                "position_mm": r.position.as_ref().map(stats_json),
                "velocity_mmps": r.velocity.as_ref().map(stats_json),
            },
            "messages_written": r.messages,
            "truncated": r.truncated,
            "error": error,
            "elapsed_s": elapsed_s,
            "accel_samples_per_s": rate,
        });
        println!("{obj}");
        return;
    }
    println!(
        "{} → {} (strut {}, {})",
        a.input.display(),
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
            match t.method {
                Method::Reference => "minimum error against the reference",
                Method::Likelihood => {
                    "the encoder's held-out error (drive) and the innovation likelihood (noise)"
                }
            },
            t.window_s,
            t.evaluations,
            resolved.tuning_s,
            if t.converged { "" } else { ", budget spent" },
            resolved.latency_s * 1e3,
            if t.latency_tuned { " (estimated)" } else { "" }
        );
    } else {
        println!("encoder latency: {:.3} ms", resolved.latency_s * 1e3);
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
