//! `strut tune`: calibrate a machine once — tune the whole model against the laser reference
//! of a calibration run (or as `auto`, without a reference, when it has none) and write the
//! configuration file that `strut fuse --config FILE` applies to every later run.

use std::path::PathBuf;
use std::time::Instant;

use clap::Args;
use strut_io::ReadOptions;
use strut_io::config::{CalibrationRecord, ConfigFile, config_file_to_json, write_config_file};
use strut_kf::calibration::{CalibrateOptions, Method, calibrate};

use crate::common::{CliError, CmdResult, core, truncation};

/// Arguments of `strut tune`.
#[derive(Debug, Args)]
pub struct TuneArgs {
    /// The calibration run (MCAP), ideally with a laser reference (`/S/reference`).
    pub input: PathBuf,
    /// Configuration file to write (schema in docs/cli.md); without it the configuration is
    /// printed only.
    #[arg(short, long, value_name = "machine.json")]
    pub output: Option<PathBuf>,
    /// Strut to tune (default: `strut`, or the file's only strut).
    #[arg(long, value_name = "S")]
    pub strut: Option<String>,
    /// Encoder latency, s, when it is known (then it is not estimated). Default: the run's
    /// `encoder.latency_s` metadata, else estimated.
    #[arg(long, value_name = "L")]
    pub latency_s: Option<f64>,
    /// Most filter passes of the search (each is one pass over the run).
    #[arg(long, default_value_t = 300, value_name = "N")]
    pub max_evaluations: usize,
    /// Write the configuration even when the search did not converge.
    #[arg(long)]
    pub force: bool,
    /// Accept a truncated input (use its intact part) with exit code 0 instead of 3.
    #[arg(long)]
    pub allow_truncated: bool,
    /// Print the result as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Runs `tune`.
#[allow(clippy::too_many_lines)] // the text and JSON reports
pub fn run(a: &TuneArgs) -> CmdResult {
    if let Some(l) = a.latency_s
        && !(l.is_finite() && l >= 0.0)
    {
        return Err(CliError::usage(format!(
            "--latency-s must be a finite number >= 0, got {l}"
        )));
    }
    let strut = match &a.strut {
        Some(s) => s.clone(),
        None => strut_io::pipeline::default_strut(&a.input)?,
    };
    let (run, trunc) = strut_io::read_run_with(&a.input, &strut, &ReadOptions::allow_truncated())?;
    if run.accel.len() < 100 || run.encoder.len() < 10 {
        return Err(CliError::data(format!(
            "{}: strut {strut}: too short to tune on ({} accelerometer samples, {} encoder fixes; at least 100 and 10 needed)",
            a.input.display(),
            run.accel.len(),
            run.encoder.len()
        )));
    }
    let t0 = Instant::now();
    let opts = CalibrateOptions {
        encoder_latency_s: a.latency_s,
        max_evaluations: a.max_evaluations.max(10),
        ..CalibrateOptions::default()
    };
    let cal = calibrate(&run, &opts).map_err(core("tuning"))?;
    let elapsed = t0.elapsed().as_secs_f64();
    let method = match cal.method {
        Method::Reference => "minimum forward error against the reference",
        Method::Likelihood => {
            "the encoder's held-out error and the innovation likelihood (the run has no reference: the model error is the uncalibrated prior)"
        }
    };
    let record = CalibrationRecord {
        method: cal.method.name().to_owned(),
        source: Some(a.input.display().to_string()),
        accel_rate_hz: Some(cal.accel_rate_hz).filter(|v| v.is_finite()),
        encoder_rate_hz: Some(cal.encoder_rate_hz).filter(|v| v.is_finite()),
        position_std_m: cal.position_std_m,
        coverage_2sigma: cal.coverage_2sigma,
        mean_nis: Some(cal.mean_nis).filter(|v| v.is_finite()),
        evaluations: cal.evaluations,
        converged: cal.converged,
    };
    let file = ConfigFile {
        fusion: cal.config,
        accel_offset_mps2: None,
        notes: vec![format!(
            "strut tune {} --strut {strut}: {method}",
            a.input.display()
        )],
        encoder_latency_s: Some(cal.encoder_latency_s),
        calibration: Some(record),
    };
    if a.json {
        println!(
            "{}",
            serde_json::json!({
                "input": a.input.display().to_string(),
                "strut": strut,
                "method": cal.method.name(),
                "converged": cal.converged,
                "evaluations": cal.evaluations,
                "elapsed_s": elapsed,
                "position_std_m": cal.position_std_m,
                "coverage_2sigma": cal.coverage_2sigma,
                "mean_nis": cal.mean_nis,
                "noise_scale": cal.noise_scale,
                "encoder_latency_s": cal.encoder_latency_s,
                "latency_tuned": cal.latency_tuned,
                "config": serde_json::from_str::<serde_json::Value>(&config_file_to_json(&file)).unwrap_or_default(),
                "written": a.output.as_ref().map(|p| p.display().to_string()),
            })
        );
    } else {
        println!("{} (strut {strut}): tuned by {method}", a.input.display());
        println!(
            "  {} filter passes in {elapsed:.1} s{}",
            cal.evaluations,
            if cal.converged {
                ""
            } else {
                " — the search did not converge (budget spent)"
            }
        );
        if let Some(s) = cal.position_std_m {
            println!(
                "  position error STD against the reference: {:.2} µm",
                s * 1e6
            );
        }
        if let Some(c) = cal.coverage_2sigma {
            println!(
                "  2σ coverage of the error (less its mean): {:.1} %",
                c * 100.0
            );
        }
        println!(
            "  NIS mean {:.3} (noise scaled by {:.3}); model error {:.2} µm; encoder latency {:.3} ms{}",
            cal.mean_nis,
            cal.noise_scale,
            cal.config.model_error_m * 1e6,
            cal.encoder_latency_s * 1e3,
            if cal.latency_tuned {
                " (estimated)"
            } else {
                " (given)"
            }
        );
    }
    match &a.output {
        Some(out) if cal.converged || a.force => {
            write_config_file(out, &file)?;
            if !a.json {
                println!("wrote {}", out.display());
            }
        }
        Some(out) => {
            return Err(CliError::data(format!(
                "the search did not converge in {} passes: {} not written (raise --max-evaluations, or pass --force to write it anyway)",
                cal.evaluations,
                out.display()
            )));
        }
        None => {
            if !a.json {
                print!("{}", config_file_to_json(&file));
            }
        }
    }
    Ok(truncation(trunc.map(|e| e.to_string()), a.allow_truncated))
}
