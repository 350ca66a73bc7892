//! # strut-eval — the paper's evaluation, on the digital twin
//!
//! The paper (Sec. IV) judges its filter by the STD of the position error against a laser
//! interferometer over a 300 mm move: 40 mm → 0.15 mm with raw inertial data, 16 mm → 0.12 mm
//! with pre-corrected data. This crate reproduces that table on the twin (`strut-sim`) with
//! the core's filters, adds the project's improvements and repeats it over many seeds
//! (Monte-Carlo, mean ± 95 % confidence interval), and makes the data of the paper's Fig. 6
//! and Fig. 7.
//!
//! It sits above the core and the simulator and below the CLI and the Python package, so
//! both print the same table from the same code.
//!
//! ## The rows
//!
//! | row | what |
//! |---|---|
//! | raw inertial | double integration (trapezoid, eq. 4–5) of the raw accelerometer from the first encoder position at rest |
//! | pre-corrected inertial | the same after removing δa_p of eq. (3), estimated from the samples at rest (encoder still) |
//! | encoder only | the encoder's positions; velocity by central differences |
//! | KF paper, raw / pre-corrected | [`FusionConfig::paper`] on raw / pre-corrected data |
//! | best forward | the project's filter: physical `Q` from the Allan deviation of a static recording, drive compliance and `R` tuned against the laser on a *separate* calibration run, pre-corrected data |
//! | best RTS-smoothed | the same model, tuned for and run through the RTS smoother |
//!
//! Position errors are against the laser reference (resampled to the estimate's times);
//! velocity errors against the twin's true velocity (a laser gives none).

use std::fmt;

use strut_kf::strut::analysis;
use strut_kf::strut::fusion::{FusionConfig, ProcessNoise};
use strut_kf::strut::metrics::ErrorStats;
use strut_kf::strut::offline::{FuseOptions, FusedRun, fuse_run};
use strut_kf::strut::run::Run;
use strut_kf::strut::tune::{Objective, TuneOptions, TuneParams, tune};
use strut_sim::SimConfig;
use strut_sim::motion::{Segment as MotionSegment, Trajectory};

pub mod family;
pub mod hexapod;

/// The run analysis of the table's reference rows lives in the core, for real recordings as well
/// as the twin's ([`strut_kf::strut::analysis`]).
pub use strut_kf::strut::analysis::{Trace, encoder_only, inertial_only, precorrect};

/// Errors of the evaluation.
#[derive(Debug)]
#[non_exhaustive]
pub enum EvalError {
    /// The simulator refused the configuration.
    Sim(strut_sim::SimError),
    /// A core routine failed; `during` says which step.
    Core {
        /// The step of the evaluation.
        during: &'static str,
        /// The core's error.
        error: strut_kf::Error,
    },
    /// The run lacks something the evaluation needs.
    Missing(&'static str),
    /// A scored workflow ([`family::workflows`]) failed; `during` says which.
    Workflow {
        /// The workflow or step.
        during: &'static str,
        /// Its error.
        error: String,
    },
}

impl fmt::Display for EvalError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EvalError::Sim(e) => write!(f, "simulator: {e}"),
            EvalError::Core { during, error } => write!(f, "{during}: {error}"),
            EvalError::Missing(what) => write!(f, "the run has no {what}"),
            EvalError::Workflow { during, error } => write!(f, "{during}: {error}"),
        }
    }
}

impl std::error::Error for EvalError {}

impl From<strut_sim::SimError> for EvalError {
    fn from(e: strut_sim::SimError) -> Self {
        EvalError::Sim(e)
    }
}

fn core(during: &'static str) -> impl FnOnce(strut_kf::Error) -> EvalError {
    move |error| EvalError::Core { during, error }
}

/// Result alias of the crate.
pub type Result<T> = std::result::Result<T, EvalError>;

/// Largest gap of the laser reference that is interpolated across, ns (20 ms): the core's
/// [`strut_kf::strut::metrics::DEFAULT_MAX_REFERENCE_GAP_NS`].
pub const REFERENCE_MAX_GAP_NS: u64 = strut_kf::strut::metrics::DEFAULT_MAX_REFERENCE_GAP_NS;

/// Position and velocity accuracy of one estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Accuracy {
    /// Position error against the laser reference, m.
    pub position: ErrorStats,
    /// Velocity error against the true velocity, m/s.
    pub velocity: ErrorStats,
}

/// Accuracy of `trace` on `run`: position against the laser, velocity against the truth.
///
/// # Errors
/// [`EvalError::Missing`] without a reference or truth; the metric's errors.
pub fn accuracy(run: &Run, trace: &Trace) -> Result<Accuracy> {
    let a = analysis::run_accuracy(
        run,
        &trace.t_ns,
        &trace.position_m,
        &trace.velocity_mps,
        REFERENCE_MAX_GAP_NS,
    );
    Ok(Accuracy {
        position: a
            .position
            .ok_or(EvalError::Missing("laser reference over the trace"))?,
        velocity: a
            .velocity
            .ok_or(EvalError::Missing("truth over the trace"))?,
    })
}

/// Q of the project's filter from the Allan deviation of a static recording (improvement
/// (4)): `duration_s` of the same rig at rest (same sensor, seed `seed`), octave τ. When the
/// white noise hides the bias drift over the whole recording (no bias-instability or
/// rate-random-walk region), the drift is bounded by the last Allan point.
///
/// # Errors
/// The simulator's and the Allan fit's errors.
pub fn process_noise_from_static(
    sim: &SimConfig,
    duration_s: f64,
    seed: u64,
) -> Result<ProcessNoise<f64>> {
    let mut cfg = sim.clone();
    cfg.trajectory = Trajectory::new().then(MotionSegment::Dwell { duration_s });
    cfg.settle_time_s = 0.0;
    let run = strut_sim::simulate(&cfg, seed)?;
    let allan = analysis::allan_of(&run, None).map_err(core("Allan deviation"))?;
    let (noise, _) =
        analysis::process_noise_from_allan(&allan.points[..allan.points_used], &allan.terms)
            .map_err(core("Q from Allan terms"))?;
    Ok(noise)
}

/// The twin-tuned configurations of the paper's table (forward, smoothed; formerly
/// `best_configs`), found on a calibration run of the twin: physical `Q` from a 600 s static recording, then `R` and the drive compliance tuned
/// against the laser on a moving run of seed `calibration_seed` (pre-corrected), the second
/// one scored on the smoothed output.
///
/// # Errors
/// As the steps.
pub fn twin_best(
    sim: &SimConfig,
    calibration_seed: u64,
) -> Result<(FusionConfig<f64>, FusionConfig<f64>)> {
    let noise = process_noise_from_static(sim, 600.0, calibration_seed)?;
    let run = strut_sim::simulate(sim, calibration_seed)?;
    let (run, _) = precorrect(&run).map_err(core("pre-correction"))?;
    let step_m = strut_kf::sensor::quantisers::Encoder::<f64>::new(
        sim.encoder.lines_per_rev,
        sim.encoder.quadrature_x4,
        sim.encoder.belt_ratio,
        sim.encoder.screw_pitch_m,
    )
    .map_err(core("encoder"))?
    .step_m();
    let mut base = FusionConfig::paper();
    base.process_noise = noise;
    base.r_encoder_m2 = step_m * step_m / 12.0;
    base.compliance_s2 = 1e-4;
    base.compliance_tau_s = 0.005;
    base.dropout_after_s = 0.05;
    let params = TuneParams {
        process_noise: false,
        r: true,
        compliance: true,
    };
    let objective = Objective::MinReferenceError {
        max_gap_s: REFERENCE_MAX_GAP_NS as f64 * 1e-9,
    };
    let forward = tune(
        &run,
        &base,
        &TuneOptions {
            objective,
            params,
            fuse: fuse_options(&run, false),
            ..TuneOptions::default()
        },
    )
    .map_err(core("tuning the forward filter"))?;
    // The smoother averages the accelerometer noise itself (both ways in time); the low-pass
    // stays, tuned, for the lag 2ζ/ω_n of the drive's damping it also stands in for.
    let smooth_base = FusionConfig {
        compliance_tau_s: 0.002,
        ..forward.config
    };
    let smoothed = tune(
        &run,
        &smooth_base,
        &TuneOptions {
            objective,
            params,
            fuse: fuse_options(&run, true),
            ..TuneOptions::default()
        },
    )
    .map_err(core("tuning the smoother"))?;
    Ok((forward.config, smoothed.config))
}

/// The methods of the table, in row order.
pub const ROWS: [&str; 7] = [
    "raw inertial",
    "pre-corrected inertial",
    "encoder only",
    "KF paper, raw",
    "KF paper, pre-corrected",
    "best forward (project)",
    "best RTS-smoothed (project)",
];

/// The paper's published STD position errors for the rows it has, mm.
pub const PAPER_STD_MM: [Option<f64>; 7] = [
    Some(40.0),
    Some(16.0),
    None,
    Some(0.15),
    Some(0.12),
    None,
    None,
];

/// Median accelerometer interval of `run`, s (`None` with fewer than two distinct stamps).
pub fn accel_dt_s(run: &Run) -> Option<f64> {
    run.accel_period_s()
}

/// Fusion options for `run`: the encoder latency from the run's metadata key
/// `encoder.latency_s` (written by the simulator and carried by the MCAP `strut_kf.run`
/// record) when present and valid, else none.
pub fn fuse_options(run: &Run, smooth: bool) -> FuseOptions {
    let encoder_latency_s = run.encoder_latency_s(None, None);
    FuseOptions {
        smooth,
        encoder_latency_s,
    }
}

fn fused(run: &Run, cfg: &FusionConfig<f64>, smooth: bool) -> Result<FusedRun> {
    fuse_run(run, cfg, &fuse_options(run, smooth)).map_err(core("fusion"))
}

/// The accuracy of every row on one run.
///
/// # Errors
/// As the methods.
pub fn evaluate_run(
    run: &Run,
    best: &FusionConfig<f64>,
    best_smooth: &FusionConfig<f64>,
) -> Result<[Accuracy; 7]> {
    let (pre, _) = precorrect(run).map_err(core("pre-correction"))?;
    let paper = FusionConfig::paper();
    let smoothed = fused(&pre, best_smooth, true)?;
    let sm = smoothed
        .smoothed
        .as_deref()
        .ok_or(EvalError::Missing("smoothed estimates"))?;
    Ok([
        accuracy(
            run,
            &inertial_only(run).map_err(core("inertial integration"))?,
        )?,
        accuracy(
            run,
            &inertial_only(&pre).map_err(core("inertial integration"))?,
        )?,
        accuracy(run, &encoder_only(run))?,
        accuracy(
            run,
            &Trace::from_estimates(&fused(run, &paper, false)?.estimates),
        )?,
        accuracy(
            run,
            &Trace::from_estimates(&fused(&pre, &paper, false)?.estimates),
        )?,
        accuracy(
            run,
            &Trace::from_estimates(&fused(&pre, best, false)?.estimates),
        )?,
        accuracy(run, &Trace::from_estimates(sm))?,
    ])
}

/// Mean and 95 % confidence half-width of a sample (Student t).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    /// Sample mean.
    pub mean: f64,
    /// Half-width of the 95 % confidence interval of the mean (0 for one sample).
    pub ci95: f64,
}

/// Two-sided 95 % Student-t quantile for `dof` degrees of freedom: exact (to 6 digits) for
/// dof ≤ 30, the Cornish–Fisher expansion about the normal quantile beyond (error < 1e-4).
pub fn t95(dof: usize) -> f64 {
    const TABLE: [f64; 30] = [
        12.706_205, 4.302_653, 3.182_446, 2.776_445, 2.570_582, 2.446_912, 2.364_624, 2.306_004,
        2.262_157, 2.228_139, 2.200_985, 2.178_813, 2.160_369, 2.144_787, 2.131_450, 2.119_905,
        2.109_816, 2.100_922, 2.093_024, 2.085_963, 2.079_614, 2.073_873, 2.068_658, 2.063_899,
        2.059_539, 2.055_529, 2.051_831, 2.048_407, 2.045_230, 2.042_272,
    ];
    if (1..=30).contains(&dof) {
        return TABLE[dof - 1];
    }
    let z: f64 = 1.959_963_984_540_054;
    let n = dof.max(1) as f64;
    let z3 = z * z * z;
    let z5 = z3 * z * z;
    let z7 = z5 * z * z;
    z + (z3 + z) / (4.0 * n)
        + (5.0 * z5 + 16.0 * z3 + 3.0 * z) / (96.0 * n * n)
        + (3.0 * z7 + 19.0 * z5 + 17.0 * z3 - 15.0 * z) / (384.0 * n * n * n)
}

impl Summary {
    /// Summary of `xs`.
    pub fn of(xs: &[f64]) -> Self {
        let n = xs.len();
        if n == 0 {
            return Self {
                mean: f64::NAN,
                ci95: f64::NAN,
            };
        }
        let mean = xs.iter().sum::<f64>() / n as f64;
        if n == 1 {
            return Self { mean, ci95: 0.0 };
        }
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        Self {
            mean,
            ci95: t95(n - 1) * (var / n as f64).sqrt(),
        }
    }
}

/// One row of the table: each statistic summarised over the seeds, in mm and mm/s.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Method.
    pub name: &'static str,
    /// The paper's STD position error for this row, mm, if it has one.
    pub paper_std_mm: Option<f64>,
    /// STD of the position error, mm.
    pub pos_std_mm: Summary,
    /// RMS position error, mm.
    pub pos_rms_mm: Summary,
    /// Largest position error, mm.
    pub pos_max_mm: Summary,
    /// STD of the velocity error, mm/s.
    pub vel_std_mmps: Summary,
    /// RMS velocity error, mm/s.
    pub vel_rms_mmps: Summary,
    /// Largest velocity error, mm/s.
    pub vel_max_mmps: Summary,
}

/// The paper's table over a set of seeds.
#[derive(Debug, Clone, PartialEq)]
pub struct PaperTable {
    /// Preset (or configuration) name.
    pub preset: String,
    /// Seeds of the evaluated runs.
    pub seeds: Vec<u64>,
    /// Seed of the calibration run the best configurations were tuned on (not evaluated).
    pub calibration_seed: u64,
    /// The rows, in [`ROWS`] order.
    pub rows: Vec<Row>,
    /// The best forward configuration.
    pub best: FusionConfig<f64>,
    /// The best smoothing configuration.
    pub best_smooth: FusionConfig<f64>,
}

/// Builds the table: best configurations from `calibration_seed`, then every row on every
/// seed of `seeds`. Seeds run on all available cores.
///
/// # Errors
/// As the steps; [`EvalError::Missing`] for an empty seed list.
pub fn paper_table(sim: &SimConfig, seeds: &[u64], calibration_seed: u64) -> Result<PaperTable> {
    paper_table_with_progress(sim, seeds, calibration_seed, &|_, _| {})
}

/// [`paper_table`], calling `progress(done, total)` from the worker threads after each seed is
/// evaluated (`total = seeds.len()`; the tuning of the best filters before them is not counted).
///
/// # Errors
/// As [`paper_table`].
pub fn paper_table_with_progress(
    sim: &SimConfig,
    seeds: &[u64],
    calibration_seed: u64,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<PaperTable> {
    if seeds.is_empty() {
        return Err(EvalError::Missing("seed to evaluate"));
    }
    let (best, best_smooth) = twin_best(sim, calibration_seed)?;
    let threads = std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get);
    let chunk = seeds.len().div_ceil(threads);
    let done = std::sync::atomic::AtomicUsize::new(0);
    let results: Vec<Result<[Accuracy; 7]>> = std::thread::scope(|s| {
        let handles: Vec<_> = seeds
            .chunks(chunk)
            .map(|part| {
                let done = &done;
                s.spawn(move || {
                    part.iter()
                        .map(|&seed| {
                            let run = strut_sim::simulate(sim, seed)?;
                            let acc = evaluate_run(&run, &best, &best_smooth);
                            let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                            progress(n, seeds.len());
                            acc
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| {
                h.join().unwrap_or_else(|_| {
                    vec![Err(EvalError::Missing(
                        "a worker thread's result (it panicked)",
                    ))]
                })
            })
            .collect()
    });
    let per_seed: Vec<[Accuracy; 7]> = results.into_iter().collect::<Result<_>>()?;
    let rows = (0..7)
        .map(|r| {
            let col = |f: &dyn Fn(&Accuracy) -> f64| {
                Summary::of(&per_seed.iter().map(|a| f(&a[r]) * 1e3).collect::<Vec<_>>())
            };
            Row {
                name: ROWS[r],
                // The paper's figures belong to its rig: shown for the `gao2007` preset only.
                paper_std_mm: if sim.name == "gao2007" {
                    PAPER_STD_MM[r]
                } else {
                    None
                },
                pos_std_mm: col(&|a| a.position.std),
                pos_rms_mm: col(&|a| a.position.rms),
                pos_max_mm: col(&|a| a.position.max_abs),
                vel_std_mmps: col(&|a| a.velocity.std),
                vel_rms_mmps: col(&|a| a.velocity.rms),
                vel_max_mmps: col(&|a| a.velocity.max_abs),
            }
        })
        .collect();
    Ok(PaperTable {
        preset: sim.name.clone(),
        seeds: seeds.to_vec(),
        calibration_seed,
        rows,
        best,
        best_smooth,
    })
}

fn fmt_summary(s: Summary) -> String {
    let digits = |v: f64| {
        if v.abs() >= 10.0 {
            1
        } else if v.abs() >= 1.0 {
            2
        } else if v.abs() >= 0.1 {
            3
        } else {
            4
        }
    };
    let d = digits(s.mean);
    format!("{:.d$} ± {:.d$}", s.mean, s.ci95)
}

impl fmt::Display for PaperTable {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "Position/velocity error against the laser reference / true velocity, preset `{}`,",
            self.preset
        )?;
        writeln!(
            f,
            "{} seeds ({}..={}), mean ± 95 % CI; best filters tuned on calibration seed {}.",
            self.seeds.len(),
            self.seeds.first().copied().unwrap_or(0),
            self.seeds.last().copied().unwrap_or(0),
            self.calibration_seed
        )?;
        writeln!(f)?;
        writeln!(
            f,
            "| method | paper STD (mm) | pos STD (mm) | pos RMS (mm) | pos max (mm) | vel STD (mm/s) | vel RMS (mm/s) | vel max (mm/s) |"
        )?;
        writeln!(f, "|---|---|---|---|---|---|---|---|")?;
        for r in &self.rows {
            writeln!(
                f,
                "| {} | {} | {} | {} | {} | {} | {} | {} |",
                r.name,
                r.paper_std_mm.map_or("–".to_owned(), |v| format!("{v}")),
                fmt_summary(r.pos_std_mm),
                fmt_summary(r.pos_rms_mm),
                fmt_summary(r.pos_max_mm),
                fmt_summary(r.vel_std_mmps),
                fmt_summary(r.vel_rms_mmps),
                fmt_summary(r.vel_max_mmps),
            )?;
        }
        let describe = |c: &FusionConfig<f64>| {
            let q = match c.process_noise {
                ProcessNoise::Paper { q0_m2ps4 } => format!("paper Q(0) = {q0_m2ps4:.3e} m²/s⁴"),
                ProcessNoise::Physical {
                    accel_white_psd_m2ps3,
                    bias_rw_psd_m2ps5,
                } => format!(
                    "accel white PSD {accel_white_psd_m2ps3:.3e} m²/s³, bias RW PSD {bias_rw_psd_m2ps5:.3e} m²/s⁵"
                ),
            };
            format!(
                "{q}, R = {:.3e} m² (σ {:.2} µm), compliance 1/ω² = {:.3e} s² ({:.2} Hz), τ = {:.2} ms",
                c.r_encoder_m2,
                c.r_encoder_m2.sqrt() * 1e6,
                c.compliance_s2,
                c.drive_frequency_hz(),
                c.compliance_tau_s * 1e3
            )
        };
        writeln!(f)?;
        writeln!(f, "best forward: {}", describe(&self.best))?;
        writeln!(f, "best smoothed: {}", describe(&self.best_smooth))
    }
}

/// The data of the paper's Fig. 7 ([`q_sweep`]).
#[derive(Debug, Clone, PartialEq)]
pub struct QSweep {
    /// The swept `Q(0)` values, m²/s⁴.
    pub q0s: Vec<f64>,
    /// Times of the estimates (the accelerometer's), ns.
    pub t_ns: Vec<u64>,
    /// True velocity, m/s.
    pub true_velocity_mps: Vec<f64>,
    /// Estimated velocity for each `q0s[i]`, m/s.
    pub velocity_mps: Vec<Vec<f64>>,
}

/// The data of the paper's Fig. 7: the velocity estimate of the paper's filter (on
/// pre-corrected data) for each `Q(0)` of `q0s` (m²/s⁴; the paper shows 100², 1², 0.01²), with
/// the true velocity.
///
/// # Errors
/// As the fusion.
pub fn q_sweep(run: &Run, q0s: &[f64]) -> Result<QSweep> {
    let truth = run.truth.as_ref().ok_or(EvalError::Missing("truth"))?;
    let (pre, _) = precorrect(run).map_err(core("pre-correction"))?;
    let mut velocity_mps = Vec::with_capacity(q0s.len());
    for &q0 in q0s {
        let mut cfg = FusionConfig::paper();
        cfg.process_noise = ProcessNoise::Paper { q0_m2ps4: q0 };
        let f = fused(&pre, &cfg, false)?;
        velocity_mps.push(f.estimates.iter().map(|e| e.velocity_mps).collect());
    }
    Ok(QSweep {
        q0s: q0s.to_vec(),
        t_ns: truth.t_ns.clone(),
        true_velocity_mps: truth.velocity_mps.clone(),
        velocity_mps,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn t_quantile_matches_tables() {
        // Exact two-sided 95 % quantiles.
        for (dof, exact) in [
            (3, 3.182_446),
            (9, 2.262_157),
            (19, 2.093_024),
            (100, 1.983_972),
        ] {
            assert!(
                (t95(dof) - exact).abs() / exact < 2e-3,
                "dof {dof}: {}",
                t95(dof)
            );
        }
    }

    #[test]
    fn summary_of_constant_has_zero_ci() {
        let s = Summary::of(&[2.0, 2.0, 2.0]);
        assert_eq!((s.mean, s.ci95), (2.0, 0.0));
        assert!(Summary::of(&[]).mean.is_nan());
    }

    #[test]
    fn precorrection_finds_the_rest_offset() {
        let sim = SimConfig::preset("gao2007").unwrap();
        let run = strut_sim::simulate(&sim, 3).unwrap();
        let (_, est) = precorrect(&run).unwrap();
        // δa_p of the preset ≈ K·(b/K + S_z g) ≈ 0.0149 m/s², plus the Gauss–Markov drift
        // (σ 0.003 m/s²); the mean of ~2000 samples of σ 0.3 m/s² is known to ±0.007.
        assert!(est.std_unc > 0.004 && est.std_unc < 0.01, "{est:?}");
        assert!(
            (est.value - 0.0149).abs() < 3.0 * est.std_unc + 0.006,
            "{est:?}"
        );
        let segs = analysis::rest_segments(&run, &analysis::RestOptions::default());
        assert!(segs.len() >= 2, "{segs:?}");
    }

    #[test]
    fn encoder_only_and_inertial_only_have_the_right_shape() {
        let sim = SimConfig::preset("gao2007").unwrap();
        let run = strut_sim::simulate(&sim, 4).unwrap();
        let enc = encoder_only(&run);
        let acc = accuracy(&run, &enc).unwrap();
        assert!(acc.position.std < 0.2e-3);
        let ins = accuracy(&run, &inertial_only(&run).unwrap()).unwrap();
        assert!(
            ins.position.std > 1e-3,
            "raw inertial drifts: {}",
            ins.position.std
        );
        assert!(matches!(
            accuracy(
                &Run {
                    reference: None,
                    ..run.clone()
                },
                &enc
            ),
            Err(EvalError::Missing(_))
        ));
    }
}
