//! `strut eval-family`: accuracy on runs never seen, over a randomised family of twin machines
//! (`strut_eval::family`).

use std::path::PathBuf;

use clap::Args;
use strut_eval::family::{FamilyOptions, FamilyReport, MachineResult, WORKFLOWS, evaluate_family};

use crate::common::{CliError, CmdResult, Outcome, io, num};

/// The long help, with the measured budget.
pub const ABOUT: &str = "\
Accuracy on runs never seen: for each machine of a randomised family of twin machines \
(strut_sim::family), calibrate on one calibration run (with its laser reference) and score \
on two evaluation runs without it, against the truth; two oracles tuned on each evaluation \
run's truth (the paper's filter on a grid, the project's model family by Nelder–Mead) set \
the scale. Prints a markdown table (or --json).

BUDGET: 30 machines with the default options take ≤ 30 min on 2 cores (release build, \
--jobs 2): measured 9 min 37 s wall and 1135 CPU-seconds on an otherwise idle 2-core \
machine, 15 min 37 s with the test suite running beside it (27 min 28 s, 1690 CPU-seconds, at a load average of ≈ 5.6 with \
the slower kernels of an earlier version); the time grows linearly with --machines. Per machine: 1 calibration run and 2 \
evaluation runs of 20 s, the default workflow's Nelder–Mead, the family oracle's two \
(≤ --oracle-evaluations passes each, from the generic start and from the calibrated configuration) and the paper oracle's 36-point grid on each evaluation run.";

/// Arguments of `strut eval-family`.
#[derive(Debug, Args)]
pub struct EvalFamilyArgs {
    /// Machines 0..N of the family.
    #[arg(long, default_value_t = 30, value_parser = clap::value_parser!(u64).range(1..=10_000))]
    pub machines: u64,
    /// Worker threads (machines run in parallel).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u64).range(1..=256))]
    pub jobs: u64,
    /// Seed of the family.
    #[arg(long, default_value_t = 1)]
    pub family_seed: u64,
    /// Nelder–Mead budget (forward passes) of the family oracle on each evaluation run.
    #[arg(long, default_value_t = 300, value_parser = clap::value_parser!(u64).range(10..=100_000))]
    pub oracle_evaluations: u64,
    /// Print the report as JSON instead of markdown.
    #[arg(long)]
    pub json: bool,
    /// Also write the markdown report to this file.
    #[arg(long, value_name = "FILE.md")]
    pub out: Option<PathBuf>,
}

impl EvalFamilyArgs {
    /// The harness options of these arguments.
    pub fn options(&self) -> FamilyOptions {
        FamilyOptions {
            family_seed: self.family_seed,
            machines: self.machines as usize,
            jobs: self.jobs as usize,
            oracle_evaluations: self.oracle_evaluations as usize,
            ..FamilyOptions::default()
        }
    }
}

fn pair(p: (f64, f64)) -> serde_json::Value {
    serde_json::json!({ "median": num(p.0), "p90": num(p.1) })
}

fn machine_json(m: &MachineResult) -> serde_json::Value {
    serde_json::json!({
        "index": m.index,
        "name": m.name,
        "parameters": m.params.summary(),
        "calibration_seed": m.calibration_seed.value(),
        "evaluation_seeds": m.evaluation_seeds.iter().map(strut_sim::family::RunSeed::value).collect::<Vec<_>>(),
        "evaluation_motion": m.evaluation_motion,
        "std_um": WORKFLOWS.iter().map(|&w| (w.key(), num(m.std_m(w) * 1e6)))
            .map(|(k, v)| (k.to_owned(), v)).collect::<serde_json::Map<_, _>>(),
        "elapsed_s": num(m.elapsed_s),
    })
}

/// The report as JSON (units in the keys).
pub fn report_json(r: &FamilyReport) -> serde_json::Value {
    serde_json::json!({
        "family_seed": r.options.family_seed,
        "machines": r.machines.len(),
        "run_s": r.options.run_s,
        "jobs": r.options.jobs,
        "oracle_evaluations": r.options.oracle_evaluations,
        "elapsed_s": num(r.elapsed_s),
        "statistic": "median and 90th percentile (nearest rank) over machines of the mean over their evaluation runs",
        "workflows": r.rows.iter().map(|row| serde_json::json!({
            "workflow": row.workflow.key(),
            "name": row.workflow.name(),
            "std_um": pair(row.std_um),
            "rms_um": pair(row.rms_um),
            "vs_family_oracle": pair(row.vs_family),
            "vs_paper_oracle": pair(row.vs_paper_oracle),
            "machines_worse_than_paper": row.worse_than_paper,
            "coverage_2sigma": num(row.coverage),
            "nis_mean": num(row.nis_mean),
            "coast_error_um_median": num(row.coast_error_um),
            "coast_sigma_um_median": num(row.coast_sigma_um),
            "coast_within_2sigma": num(row.coast_within_2sigma),
            "failed_runs": row.failed_runs,
        })).collect::<Vec<_>>(),
        "smoothed_over_forward_std": pair(r.smooth_ratio),
        "smoothed_over_forward_std_mean_thermal_le_10um": num(r.smooth_ratio_cool.0),
        "machines_thermal_le_10um": r.smooth_ratio_cool.1,
        "machines_smoothing_worse": r.smooth_worse,
        "per_machine": r.machines.iter().map(machine_json).collect::<Vec<_>>(),
    })
}

/// Runs the family evaluation with `opts`, reporting each machine on stderr.
pub fn evaluate(opts: &FamilyOptions) -> Result<FamilyReport, CliError> {
    let n = opts.machines;
    let done = std::sync::atomic::AtomicUsize::new(0);
    Ok(evaluate_family(opts, &|m| {
        let k = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        eprintln!(
            "  [{k}/{n}] machine {} ({:.0} s): calibrated STD {:.1} µm, family oracle {:.1} µm",
            m.index,
            m.elapsed_s,
            m.std_m(strut_eval::family::Workflow::Calibrated) * 1e6,
            m.std_m(strut_eval::family::Workflow::FamilyOracle) * 1e6,
        );
    })?)
}

/// Runs `eval-family`.
pub fn run(a: &EvalFamilyArgs) -> CmdResult {
    let opts = a.options();
    eprintln!(
        "strut eval-family: family {}, {} machines, {} jobs …",
        opts.family_seed, opts.machines, opts.jobs
    );
    let report = evaluate(&opts)?;
    let md = report.to_string();
    if a.json {
        let json = serde_json::to_string_pretty(&report_json(&report))
            .map_err(|e| CliError::data(format!("json: {e}")))?;
        println!("{json}");
    } else {
        println!("{md}");
    }
    if let Some(path) = &a.out {
        std::fs::write(path, &md).map_err(io(path, "cannot write"))?;
    }
    Ok(Outcome::Ok)
}
