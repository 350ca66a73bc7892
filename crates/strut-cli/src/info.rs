//! `strut info`: a summary of any MCAP file (each file of a ROS 2 bag directory), and of a ROS 2
//! bag read as a run when a mapping is given.

use std::path::PathBuf;

use clap::Args;
use strut_io::ReadOptions;

use crate::common::{CmdResult, Outcome, truncation};
use crate::input_args::{RosArgs, print_notes};

/// Arguments of `strut info`.
#[derive(Debug, Args)]
pub struct InfoArgs {
    /// The MCAP file (a strut run or any other MCAP), or a ROS 2 bag directory.
    pub file: PathBuf,
    /// A truncated or corrupt file still exits 0 (its intact part is summarised either way).
    #[arg(long)]
    pub allow_truncated: bool,
    /// With a ROS 2 mapping: the strut's name in the run (default `strut`).
    #[arg(long, value_name = "S")]
    pub strut: Option<String>,
    #[command(flatten)]
    pub ros: RosArgs,
}

/// Runs `info`.
pub fn run(a: &InfoArgs) -> CmdResult {
    let all = strut_io::inspect_recording(&a.file)?;
    for ins in &all {
        print!("{ins}");
    }
    let ros2 = strut_io::is_ros2(&a.file);
    let mut problem = all
        .iter()
        .find_map(|i| i.problem.as_ref().map(ToString::to_string));
    if a.ros.mapping(a.strut.as_deref())?.is_some() {
        let input = a.ros.open(&a.file, a.strut.as_deref())?;
        {
            let strut = input.default_strut()?;
            let (run, cut) = input.read_run_with(&strut, &ReadOptions::allow_truncated())?;
            let hz =
                |p: Option<f64>| p.map_or_else(|| "-".to_owned(), |p| format!("{:.3}", 1.0 / p));
            println!("as a run (strut {strut}):");
            println!(
                "  accelerometer: {} samples ({} Hz), {} invalid",
                run.accel.len(),
                hz(run.accel_period_s()),
                run.accel.valid.iter().filter(|v| !**v).count()
            );
            println!(
                "  encoder:       {} samples ({} Hz)",
                run.encoder.len(),
                hz(run.encoder_period_s())
            );
            if let Some(r) = &run.reference {
                println!("  reference:     {} samples", r.len());
            }
            for (k, v) in &run.metadata {
                println!("  {k} = {v}");
            }
            print_notes(&input);
            problem = problem.or(cut);
        }
    } else if ros2 {
        println!(
            "note: a ROS 2 bag: read it as a run with --accel-topic T --accel-axis x|y|z --encoder-topic T [--joint J], or --ros2-map FILE (docs/ros2.md)"
        );
    } else if all.iter().all(|i| i.struts.is_empty()) {
        println!("note: no strut topics (/S/accel, /S/encoder, …): not a strut-kf run");
    }
    Ok(match problem {
        Some(p) => truncation(Some(p), a.allow_truncated),
        None => Outcome::Ok,
    })
}
