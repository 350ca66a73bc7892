//! The workflows scored on the family, kept thin so that they can be re-pointed at new
//! library calls: each is one call into `strut_kf` with the project's starting point.
//!
//! These are the **pre-change** workflows: calibration is [`tune`] against the laser of one
//! calibration run, the default is [`tune`] by maximum likelihood on the run itself (what
//! `strut fuse --config best` does without a reference), the paper's is the paper's filter.

use strut_kf::fusion::FusionConfig;
use strut_kf::offline::{FuseOptions, FusedRun, fuse_run};
use strut_kf::run::Run;
use strut_kf::tune::{Objective, TuneOptions, tune};

use super::model_family_base;
use crate::fuse_options;

/// A filter configuration and the options to run it with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Calibrated {
    /// The filter.
    pub config: FusionConfig<f64>,
    /// The options of [`fuse`] (`smooth` is set per call).
    pub options: FuseOptions,
}

fn tuned(run: &Run, objective: Objective) -> Result<Calibrated, String> {
    let options = fuse_options(run, false);
    let base = model_family_base(run)?;
    let r = tune(
        run,
        &base,
        &TuneOptions {
            objective,
            fuse: options,
            ..TuneOptions::default()
        },
    )
    .map_err(|e| format!("tuning: {e}"))?;
    Ok(Calibrated {
        config: r.config,
        options,
    })
}

/// Calibrates on a run with a laser reference: the project's model family tuned for the least
/// RMS error of the forward estimate against the reference.
pub fn calibrate(cal_run: &Run) -> Result<Calibrated, String> {
    tuned(cal_run, Objective::MinReferenceError { max_gap_s: 0.02 })
}

/// The configuration without any reference: the project's model family tuned on the run itself
/// by maximum innovation likelihood.
pub fn default_config(run: &Run) -> Result<Calibrated, String> {
    tuned(run, Objective::MaxLikelihood)
}

/// The paper's filter (Sec. IV), no latency compensation.
pub fn paper() -> Calibrated {
    Calibrated {
        config: FusionConfig::paper(),
        options: FuseOptions::default(),
    }
}

/// Fuses `run` with `c`, RTS-smoothed when `smooth`.
pub fn fuse(run: &Run, c: &Calibrated, smooth: bool) -> Result<FusedRun, String> {
    fuse_run(
        run,
        &c.config,
        &FuseOptions {
            smooth,
            ..c.options
        },
    )
    .map_err(|e| format!("fusion: {e}"))
}
