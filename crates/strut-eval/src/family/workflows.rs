//! The workflows scored on the family, kept thin so that they can be re-pointed at new
//! library calls: each is one call into `strut_kf` with the project's starting point.
//!
//! They are the library calls behind the command line: calibration is
//! [`strut_kf::strut::calibration::calibrate`] against the laser of one calibration run (`strut tune`),
//! the default is [`strut_kf::strut::calibration::auto`] on the run itself (plain `strut fuse`), the
//! paper's is the paper's filter (`strut fuse --config paper`).

use strut_kf::strut::calibration::{AutoOptions, CalibrateOptions};
use strut_kf::strut::fusion::FusionConfig;
use strut_kf::strut::offline::{FuseOptions, FusedRun, fuse_run};
use strut_kf::strut::run::Run;

/// A filter configuration and the options to run it with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Calibrated {
    /// The filter.
    pub config: FusionConfig<f64>,
    /// The options of [`fuse`] (`smooth` is set per call).
    pub options: FuseOptions,
}

fn from(c: &strut_kf::strut::calibration::Calibration) -> Calibrated {
    Calibrated {
        config: c.config,
        options: c.fuse_options(false),
    }
}

/// Calibrates on a run with a laser reference (`strut tune`).
pub fn calibrate(cal_run: &Run) -> Result<Calibrated, String> {
    strut_kf::strut::calibration::calibrate(cal_run, &CalibrateOptions::default())
        .map(|c| from(&c))
        .map_err(|e| format!("calibrate: {e}"))
}

/// The configuration without any reference (plain `strut fuse`, `--config auto`): the
/// library's decision, auto or the paper's filter where auto cannot tune.
pub fn default_config(run: &Run) -> Result<Calibrated, String> {
    let d = strut_kf::strut::calibration::auto_or_paper(run, &AutoOptions::default());
    Ok(Calibrated {
        config: d.config,
        options: d.fuse_options(false),
    })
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
