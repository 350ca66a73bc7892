//! `strut allan`: a recording at rest → the overlapping Allan deviation and its noise terms.
//! The analysis and the JSON report are `strut_io::app::rest`'s; this file parses and prints.

use std::path::{Path, PathBuf};

use clap::Args;
use strut_io::app::read_command_run;
use strut_io::app::rest::{allan_json, allan_run, named_terms};
use strut_kf::sensor::allan::NoiseTerms;
use strut_kf::strut::run::Run;

use crate::common::{CliError, CmdResult, truncation};
use crate::input_args::{RosArgs, print_notes};

/// Arguments of `strut allan`.
#[derive(Debug, Args)]
pub struct AllanArgs {
    /// A recording at rest (MCAP).
    pub input: PathBuf,
    /// Strut (default: `strut`, or the file's only strut).
    #[arg(long, value_name = "S")]
    pub strut: Option<String>,
    /// Print one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
    /// Accept a truncated input with exit code 0 instead of 3.
    #[arg(long)]
    pub allow_truncated: bool,
    #[command(flatten)]
    pub ros: RosArgs,
}

/// The run of `path` (an MCAP file, a ROS 2 bag or a CSV file) as every command reads it
/// ([`read_command_run`]), and where it broke.
pub fn load(
    path: &Path,
    strut: Option<&str>,
    ros: &RosArgs,
) -> Result<(Run, Option<String>), CliError> {
    let input = ros.open(path, strut)?;
    let (run, _, truncated) = read_command_run(&input, strut)?;
    print_notes(&input);
    Ok((run, truncated))
}

/// Prints the noise terms, one a line.
pub fn print_terms(t: &NoiseTerms) {
    for (_, name, term) in named_terms(t) {
        match term {
            Some(x) => println!(
                "{name:<24} {:.4e} {} (read at τ = {:.4} s; 68 % CI {:.4e}…{:.4e}, 95 % CI {:.4e}…{:.4e})",
                x.value, x.unit, x.tau_s, x.ci68.0, x.ci68.1, x.ci95.0, x.ci95.1
            ),
            None => println!("{name:<24} – (no region of that slope)"),
        }
    }
}

/// Runs `allan`.
pub fn allan(a: &AllanArgs) -> CmdResult {
    let (run, trunc) = load(&a.input, a.strut.as_deref(), &a.ros)?;
    let source = a.input.display().to_string();
    let r = allan_run(&run, &source)?;
    if a.json {
        println!("{}", allan_json(&source, &run.strut, &r, trunc.as_deref()));
    } else {
        println!(
            "Allan deviation (overlapping, octave τ) of {source} strut {}: {} samples at {:.3} Hz",
            run.strut, r.samples, r.rate_hz
        );
        println!(
            "{:>12} {:>14} {:>14} {:>10}",
            "tau (s)", "adev (m/s²)", "± 1σ (m/s²)", "n"
        );
        for p in &r.points {
            println!(
                "{:>12.5} {:>14.5e} {:>14.3e} {:>10}",
                p.tau_s, p.adev, p.adev_err, p.n
            );
        }
        println!();
        print_terms(&r.terms);
    }
    Ok(truncation(trunc, a.allow_truncated))
}
