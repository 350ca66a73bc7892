//! The hexapod's tool-point table on the twin (`strut demo --hexapod`, `docs/hexapod.md`):
//! each leg calibrated once on one run against its tracker-derived reference, then FK of the
//! encoders alone against FK of the fused legs, both against the true pose, over seeds and
//! over a second geometry the calibration never saw.

use strut_kf::hexapod::fusion::PoseEstimate;
use strut_kf::hexapod::run::{
    HexapodRun, LegCalibrations, PoseFit, ToolErrors, calibrate_legs, encoder_only_poses, fuse_run,
    leg_setups, tool_errors,
};
use strut_kf::strut::calibration::{CalibrateOptions, Calibration};
use strut_kf::strut::fusion::FusionConfig;
use strut_sim::hexapod::{preset, simulate_hexapod};

use crate::{EvalError, Result, Summary, core};

/// Seconds at the start of a run left out of the errors (the filters settle).
pub const SKIP_S: f64 = 0.5;

/// The per-leg configurations (filter, encoder latency s) of a calibration.
pub fn configs_of(cals: &[Calibration]) -> Vec<(FusionConfig<f64>, f64)> {
    cals.iter()
        .map(|c| (c.config, c.encoder_latency_s))
        .collect()
}

/// Calibrates the six legs on `preset_name`'s run of `seed` (search budget of
/// [`CalibrateOptions`], with `max_evaluations` passes per leg), their model errors fitted
/// together for the pose.
///
/// # Errors
/// The simulator's or the calibration's.
pub fn calibrate_preset(
    preset_name: &str,
    seed: u64,
    max_evaluations: usize,
) -> Result<LegCalibrations> {
    let run = simulate_hexapod(&preset(preset_name)?, seed)?;
    let opts = CalibrateOptions {
        max_evaluations,
        ..CalibrateOptions::default()
    };
    calibrate_legs(&run, &opts).map_err(core("calibrating the legs"))
}

/// One run's two rows: encoder-only FK and fused FK against the truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunErrors {
    /// FK of the encoders alone.
    pub encoder: ToolErrors,
    /// FK of the fused legs (with their pose covariance).
    pub fused: ToolErrors,
}

/// The fused poses of a run with per-leg configurations.
///
/// # Errors
/// The core's.
pub fn fuse(
    run: &HexapodRun,
    configs: &[(FusionConfig<f64>, f64)],
) -> Result<Vec<PoseEstimate<f64>>> {
    let setups = leg_setups(&run.geometry, configs).map_err(core("leg setups"))?;
    fuse_run(run, &setups).map_err(core("fusing the hexapod"))
}

/// Scores one run.
///
/// # Errors
/// The core's; [`EvalError::Missing`] without a truth.
pub fn score(run: &HexapodRun, configs: &[(FusionConfig<f64>, f64)]) -> Result<RunErrors> {
    if run.truth.is_none() {
        return Err(EvalError::Missing("true pose"));
    }
    let fused = fuse(run, configs)?;
    let fused: Vec<_> = fused
        .iter()
        .map(|p| (p.t_ns, p.pose, Some(p.covariance)))
        .collect();
    let latency = configs.first().map_or(0.0, |c| c.1);
    let enc: Vec<_> = encoder_only_poses(run, latency)
        .map_err(core("encoder-only FK"))?
        .into_iter()
        .filter_map(|(t, p)| p.map(|p| (t, p, None)))
        .collect();
    Ok(RunErrors {
        encoder: tool_errors(run, &enc, SKIP_S).map_err(core("encoder-only errors"))?,
        fused: tool_errors(run, &fused, SKIP_S).map_err(core("fused errors"))?,
    })
}

/// One line of the table: a preset over seeds.
#[derive(Debug, Clone, PartialEq)]
pub struct TableRow {
    /// The preset.
    pub preset: String,
    /// Seeds run.
    pub seeds: Vec<u64>,
    /// Each run's errors, in seed order.
    pub runs: Vec<RunErrors>,
    /// Encoder-only tool-point position RMS, m, over seeds.
    pub encoder_position_m: Summary,
    /// Fused tool-point position RMS, m.
    pub fused_position_m: Summary,
    /// Encoder-only orientation RMS, rad.
    pub encoder_orientation_rad: Summary,
    /// Fused orientation RMS, rad.
    pub fused_orientation_rad: Summary,
    /// Share of fused estimates within the χ²₃ 95 % bound, pooled over the seeds.
    pub within_chi2_95: f64,
}

/// The table: a calibration and rows of presets over seeds.
#[derive(Debug, Clone, PartialEq)]
pub struct HexapodTable {
    /// Preset and seed the legs were calibrated on.
    pub calibrated_on: (String, u64),
    /// The calibrations, leg by leg (model errors scaled by the pose fit).
    pub calibrations: Vec<Calibration>,
    /// The pose-level fit of the legs' model errors on the calibration run.
    pub pose_fit: PoseFit,
    /// One row per preset.
    pub rows: Vec<TableRow>,
}

/// The table of `presets` over `seeds`, calibrated on `calibration` (preset, seed); `progress`
/// is told each run as it ends.
///
/// # Errors
/// The simulator's and the core's.
pub fn hexapod_table(
    calibration: (&str, u64),
    presets: &[&str],
    seeds: &[u64],
    max_evaluations: usize,
    progress: &mut dyn FnMut(&str, u64, &RunErrors),
) -> Result<HexapodTable> {
    let cals = calibrate_preset(calibration.0, calibration.1, max_evaluations)?;
    let configs = configs_of(&cals.legs);
    let mut rows = Vec::new();
    for name in presets {
        let cfg = preset(name)?;
        let mut runs = Vec::new();
        let (mut inside, mut total) = (0.0, 0.0);
        for &seed in seeds {
            let run = simulate_hexapod(&cfg, seed)?;
            let r = score(&run, &configs)?;
            progress(name, seed, &r);
            inside += r.fused.within_chi2_95 * r.fused.count as f64;
            total += r.fused.count as f64;
            runs.push(r);
        }
        let of =
            |f: &dyn Fn(&RunErrors) -> f64| Summary::of(&runs.iter().map(f).collect::<Vec<_>>());
        rows.push(TableRow {
            preset: (*name).to_owned(),
            seeds: seeds.to_vec(),
            encoder_position_m: of(&|r| r.encoder.position_rms_m),
            fused_position_m: of(&|r| r.fused.position_rms_m),
            encoder_orientation_rad: of(&|r| r.encoder.orientation_rms_rad),
            fused_orientation_rad: of(&|r| r.fused.orientation_rms_rad),
            within_chi2_95: inside / total,
            runs,
        });
    }
    Ok(HexapodTable {
        calibrated_on: (calibration.0.to_owned(), calibration.1),
        calibrations: cals.legs,
        pose_fit: cals.pose_fit,
        rows,
    })
}
