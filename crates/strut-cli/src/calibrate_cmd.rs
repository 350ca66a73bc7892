//! `strut calibrate`: a recording at rest → δa_p, the physical `Q` and the encoder's `R`, as a
//! configuration file for `strut fuse --config`. The calibration, the file and the JSON report
//! are `strut_io::app::rest`'s (Python's `strut_kf.calibrate_file` calls the same); this file
//! parses and prints.

use std::path::PathBuf;

use clap::Args;
use strut_io::app::rest::calibrate_run;
use strut_io::config::write_config_file;

use crate::allan_cmd::{load, print_terms};
use crate::common::{CmdResult, truncation};
use crate::input_args::RosArgs;

/// Arguments of `strut calibrate`.
#[derive(Debug, Args)]
pub struct CalibrateArgs {
    /// A recording at rest (MCAP); a moving run works if it has rest phases.
    pub input: PathBuf,
    /// Strut (default: `strut`, or the file's only strut).
    #[arg(long, value_name = "S")]
    pub strut: Option<String>,
    /// Write the configuration file here (for `strut fuse --config FILE`).
    #[arg(short, long, value_name = "config.json")]
    pub output: Option<PathBuf>,
    /// Print one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
    /// Accept a truncated input with exit code 0 instead of 3.
    #[arg(long)]
    pub allow_truncated: bool,
    #[command(flatten)]
    pub ros: RosArgs,
}

/// Runs `calibrate`.
pub fn calibrate(a: &CalibrateArgs) -> CmdResult {
    let (run, trunc) = load(&a.input, a.strut.as_deref(), &a.ros)?;
    let source = a.input.display().to_string();
    let cal = calibrate_run(&run, &source)?;
    if let Some(out) = &a.output {
        write_config_file(out, &cal.file)?;
    }
    let out_name = a.output.as_ref().map(|p| p.display().to_string());
    if a.json {
        println!(
            "{}",
            cal.to_json(&source, &run.strut, out_name.as_deref(), trunc.as_deref())
        );
    } else {
        let rest = &cal.rest;
        let (wpsd, kpsd) = cal.psds();
        println!(
            "calibration of {source} strut {} ({} samples at rest in {} segments, {:.3} Hz)",
            run.strut,
            rest.offset.dof + 1,
            rest.segments.len(),
            rest.allan.rate_hz
        );
        println!(
            "δa_p (offset at rest):   {:.6e} m/s² ± {:.2e} (1σ)",
            rest.offset.value, rest.offset.std_unc
        );
        print_terms(&rest.allan.terms);
        println!(
            "Q (physical):            accel white PSD {wpsd:.4e} m²/s³, bias RW PSD {kpsd:.4e} m²/s⁵ ({})",
            cal.noise_note
        );
        println!(
            "R:                       {:.4e} m² (σ {:.3} µm; {})",
            rest.config.r_encoder_m2,
            rest.config.r_encoder_m2.sqrt() * 1e6,
            cal.r_note
        );
        match &out_name {
            Some(p) => println!("wrote {p} (use: strut fuse RUN.mcap --config {p})"),
            None => println!("(pass -o config.json to write it for `strut fuse --config`)"),
        }
    }
    Ok(truncation(trunc, a.allow_truncated))
}
