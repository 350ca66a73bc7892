//! `strut tune`: calibrate a machine once — tune the whole model against the laser reference
//! of a calibration run (or by innovation likelihood when it has none) and write the
//! configuration file that `strut fuse --config FILE` applies to every later run.

use std::path::PathBuf;

use clap::Args;
use strut_io::app::{TuneOptions, read_command_run, tune_run_with_progress};
use strut_io::config::{config_file_to_json, write_config_file};

use crate::common::{CliError, CmdResult, truncation, tuning_progress};
use crate::input_args::{RosArgs, print_notes};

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
    /// Filter passes of the search (each is one pass over the run); a reference search still
    /// unsettled at this budget restarts from its best point, as many passes at a time, up to
    /// three times, until a restart gains less than 1 %.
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
    #[command(flatten)]
    pub ros: RosArgs,
}

/// Runs `tune`: the decisions are [`strut_io::app::tune_run`]'s; this reads, prints and writes.
pub fn run(a: &TuneArgs) -> CmdResult {
    if let Some(l) = a.latency_s
        && !(l.is_finite() && l >= 0.0)
    {
        return Err(CliError::usage(format!(
            "--latency-s must be a finite number >= 0, got {l}"
        )));
    }
    let input = a.ros.open(&a.input, a.strut.as_deref())?;
    let (run, strut, trunc) = read_command_run(&input, a.strut.as_deref())?;
    print_notes(&input);
    let mut opts = TuneOptions::default();
    opts.encoder_latency_s = a.latency_s;
    opts.max_evaluations = a.max_evaluations;
    let pb = tuning_progress(&format!("tuning {}", a.input.display()));
    let tuned = tune_run_with_progress(&run, &a.input.display().to_string(), &opts, &|d, t| {
        pb.set_length(t as u64);
        pb.set_position(d as u64);
    });
    pb.finish_and_clear();
    let tuned = tuned?;
    let cal = &tuned.calibration;
    if a.json {
        let mut obj = tuned.to_json();
        if let Some(o) = obj.as_object_mut() {
            o.insert("input".into(), a.input.display().to_string().into());
            o.insert("strut".into(), strut.clone().into());
            o.insert(
                "written".into(),
                a.output.as_ref().map(|p| p.display().to_string()).into(),
            );
        }
        println!("{obj}");
    } else {
        println!(
            "{} (strut {strut}): tuned by {}",
            a.input.display(),
            tuned.method_text()
        );
        println!(
            "  {} filter passes in {:.1} s{}",
            cal.evaluations,
            tuned.elapsed_s,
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
        if let Some(line) = play_line(cal.config.backlash_m) {
            println!("{line}");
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
        Some(out) => {
            tuned.check_writable(a.force).map_err(|e| {
                CliError::data(format!(
                    "{e}: {} not written (--max-evaluations raises the budget, --force writes it anyway)",
                    out.display()
                ))
            })?;
            write_config_file(out, &tuned.file)?;
            if !a.json {
                println!("wrote {}", out.display());
            }
        }
        None => {
            if !a.json {
                print!("{}", config_file_to_json(&tuned.file));
            }
        }
    }
    Ok(truncation(trunc, a.allow_truncated))
}

/// The report's line for a measured play (`backlash_m`, m; negative on the encoder's side),
/// None for none.
fn play_line(backlash_m: f64) -> Option<String> {
    if backlash_m > 0.0 {
        Some(format!(
            "  play (backlash) between screw and nut: {:.2} µm",
            backlash_m * 1e6
        ))
    } else if backlash_m < 0.0 {
        Some(format!(
            "  play (backlash) on the encoder's side: {:.2} µm (written as a negative backlash_m)",
            -backlash_m * 1e6
        ))
    } else {
        None
    }
}
