//! Calibrate a machine once, fuse every run after: the tuning workflows behind `strut tune`,
//! the default (`auto`) configuration of `strut fuse`, and their Python twins.
//!
//! Both workflows fit the project's model family — the physical process noise
//! ([`ProcessNoise::Physical`]), the drive compliance `1/ω_n²` with its low-pass, the encoder
//! latency — and then the uncertainty model, in this order (the issue's "error and consistency
//! together"):
//!
//! 1. **Error.** A coarse scan of the drive's natural frequency and the latency, then
//!    Nelder–Mead in log space over every parameter, minimising
//!    - [`calibrate`], with a reference: the STD of the *forward* position error against the
//!      reference (never the smoothed error: `--smooth` uses the same configuration);
//!    - [`auto`], or [`calibrate`] without a reference, on a window at the start of the run
//!      (≤ 60 s, within a budget of filter steps, the accelerometer averaged to 1 kHz first,
//!      see `decimated`), in three stages: the drive (k, τ; the latency when unknown) by the
//!      **held-out error** of the encoder ([`holdout_rms_m`]: a third of the fixes, in
//!      stretches of 0.1 s, predicted from the accelerometer alone), scanned over 8
//!      frequencies × 3 dampings; then R and the jerk PSD by the innovation likelihood with the
//!      drive fixed, kept only if the held-out error grows by ≤ 10 %; then the drive again by
//!      the held-out error. The likelihood alone does not identify the drive: a one-step
//!      innovation hardly depends on it, and it picked a rigid drive with a fast bias, or a
//!      4 Hz drive for an 11 Hz one (docs/fusion.md).
//! 2. **Noise scale.** Q, R and P0 are scaled together by the mean NIS. Scaling all three by
//!    one factor leaves every gain, so every estimate, unchanged (to rounding) and divides the
//!    NIS by it: the NIS mean becomes 1 and the filter's own P its honest share of σ.
//! 3. **Model error.** [`FusionConfig::model_error_m`], added in quadrature to σ, covers what
//!    neither sensor sees (thermal growth, backlash, structure the model leaves out). With a
//!    reference it is the smallest value whose 2σ band covers [`CalibrateOptions::target_coverage`]
//!    of the errors (less their run mean) on the calibration run. Without one it cannot be
//!    measured, so [`auto`] takes the documented prior [`UNCALIBRATED_MODEL_ERROR_M`] plus a
//!    share of the deflection the model itself corrects ([`UNCALIBRATED_DEFLECTION_SHARE`]):
//!    an uncalibrated σ errs on the safe side.
//! 4. **No gate.** A tuned configuration has no χ² gate: impossible accelerometer samples are
//!    refused by the full scale ([`FusionConfig::accel_full_scale_mps2`]), and an ungated filter
//!    re-converges on the encoder after any spike or dropout (a gate set from the calibration
//!    run's NIS locked a held-out run's encoder out after a dropout; see `finish`).

use alloc::vec::Vec;
use core::cell::Cell;

use nalgebra::ComplexField;

use crate::error::{Error, Result};
use crate::strut::fusion::{FusionConfig, ProcessNoise, StrutFusion, flags};
use crate::strut::metrics::for_each_reference_error;
use crate::strut::offline::{FuseOptions, FusedRun, fuse_run, mean_nis_of};
use crate::strut::run::Run;

/// Prior standard uncertainty of what an uncalibrated machine's sensors cannot see, m: 20 µm,
/// the thermal growth of a 0.6 m steel strut over 3 K (11.5·10⁻⁶/K) or a worn screw's play.
/// Only [`auto`] uses it; [`calibrate`] measures the term instead.
pub const UNCALIBRATED_MODEL_ERROR_M: f64 = 20e-6;

/// Share of the RMS drive deflection the compliance term corrects that [`auto`] adds to σ:
/// without a reference the deflection model (quasi-static, its damping neglected) is trusted
/// to a quarter of what it corrects.
pub const UNCALIBRATED_DEFLECTION_SHARE: f64 = 0.25;

/// Largest encoder variance of a likelihood tuning, in quantisation variances `step²/12`.
pub const LIKELIHOOD_R_MAX_STEPS: f64 = 25.0;

/// Drive natural frequencies of the coarse scan, Hz (the largest stands for a rigid drive).
const SCAN_FREQ_HZ: [f64; 8] = [4.0, 6.5, 10.0, 16.0, 25.0, 40.0, 65.0, 150.0];
/// When a reference search has converged: its error STDs agree to 0.1 % (or 1 nm).
const REFERENCE_TOL: (f64, f64) = (1e-9, 1e-3);
/// When a likelihood search has converged: its log-likelihoods agree to 0.01 nats plus 10⁻⁴
/// of their size.
const LIKELIHOOD_TOL: (f64, f64) = (1e-2, 1e-4);
/// The coordinates of [`auto`]'s second stage: R and the jerk PSD, by likelihood.
const NOISE_FREE: [bool; N_LOG] = [false, false, true, false, false, true];
/// How much larger a held-out mean squared error the second stage may leave.
const HOLDOUT_SLACK: f64 = 1.1;
/// How much larger a held-out mean squared error a simpler model (rigid, or without a tuned
/// latency) may have and still be chosen over the tuned point where the motion cannot
/// identify a drive or a latency (2.25: 1.5× in RMS; see [`simplest_within`]).
const RIGID_PREFERENCE: f64 = 2.25;
/// [`motion_collinearity`] from which the motion is taken to be one sinusoid, whose
/// acceleration and velocity are fixed combinations of its position (bench-gen's run: 0.9999;
/// every other run measured: at most 0.29).
const COLLINEAR_MOTION: f64 = 0.9;
/// Most passes of that stage.
const NOISE_EVALUATIONS: usize = 40;
/// When a held-out search has converged: its mean squared errors agree to 0.1 % (or
/// 10⁻¹⁸ m²).
const HOLDOUT_TOL: (f64, f64) = (1e-18, 1e-3);
/// Damping ratio the scan assumes (τ = 2ζ/ω_n).
const SCAN_DAMPING: f64 = 0.05;
/// Damping ratios of the held-out scan: its error has a narrow, curved valley in (k, τ), and
/// a start at the wrong damping ends on the bound `ζ = 1` (631 against 136 µm of held-out
/// error on `soft11`, ζ = 0.2).
const HOLDOUT_SCAN_DAMPING: [f64; 3] = [0.02, 0.1, 0.4];
/// The coordinates of a reference tuning: every one.
const ALL_FREE: [bool; N_LOG] = [true; N_LOG];
/// The coordinates of a held-out tuning: the drive (k, τ) (and the latency, when unknown).
const HOLDOUT_FREE: [bool; N_LOG] = [false, false, false, true, true, false];
/// Encoder latencies of the coarse scan, s.
const SCAN_LATENCY_S: [f64; 4] = [0.0, 0.5e-3, 1.0e-3, 2.0e-3];
/// Largest latency the search considers, s.
const MAX_TUNED_LATENCY_S: f64 = 5e-3;

/// How the configuration was obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Minimum forward position error against the run's reference.
    Reference,
    /// Maximum innovation likelihood (no reference needed).
    Likelihood,
}

impl Method {
    /// The method's name in files and reports: `reference` or `likelihood`.
    pub fn name(self) -> &'static str {
        match self {
            Method::Reference => "reference",
            Method::Likelihood => "likelihood",
        }
    }
}

/// Options of [`calibrate`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrateOptions {
    /// Largest reference gap interpolated across, s (20 ms, as everywhere).
    pub max_gap_s: f64,
    /// The encoder latency, s, when it is known (then it is not tuned); `None`: the run's
    /// `encoder.latency_s` metadata if present, else estimated.
    pub encoder_latency_s: Option<f64>,
    /// Filter passes of the search; a reference search still unsettled at this budget
    /// restarts from its best point, as many passes at a time, up to three times, until a
    /// restart gains less than 1 % (`until_converged`).
    pub max_evaluations: usize,
    /// Share of the calibration run's errors (less their mean) the 2σ band must cover
    /// (0.975: see [`CalibrateOptions::default`]).
    pub target_coverage: f64,
    /// Budget of the search in accelerometer samples stepped, over all passes (5·10⁷, under a
    /// minute of one core): a long run is tuned on its start.
    pub budget_samples: f64,
}

impl Default for CalibrateOptions {
    fn default() -> Self {
        Self {
            max_gap_s: 0.02,
            encoder_latency_s: None,
            max_evaluations: 300,
            // 97.5 % on the calibration run is ≈ 95 % on runs it never saw: one run samples
            // the thermal growth and the unmodelled structure once, and the 2σ band fitted
            // to 95.5 % of it held 90.5 % of two other runs' errors on family 1 (pooled;
            // 97.5 %: 93.7 %, per machine a median of 96.1 %; docs/fusion.md, "The model
            // error's target").
            target_coverage: 0.975,
            budget_samples: 5e7,
        }
    }
}

/// Options of [`auto`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AutoOptions {
    /// Longest window at the start of the run that is tuned on, s.
    pub window_s: f64,
    /// Budget of the search in filter steps (accelerometer samples, averaged to 1 kHz, and
    /// encoder fixes), over all passes (1.2·10⁷: 2.5–3.3 s of one core on the shared 2-core
    /// machine, within the 5 s the accuracy issue allows); the window shrinks to fit it. It
    /// was 4·10⁶ until the eighth session; tripled, the window of a 20 s run grew from 6–13 s
    /// to all of it, and `auto`'s mean error over family 1's 60 evaluation runs fell from
    /// 41.1 to 36.2 µm (docs/fusion.md).
    pub budget_samples: f64,
    /// Most filter passes of the search.
    pub max_evaluations: usize,
    /// The encoder latency, s, when known (else the metadata's, else estimated).
    pub encoder_latency_s: Option<f64>,
}

impl Default for AutoOptions {
    fn default() -> Self {
        Self {
            window_s: 60.0,
            budget_samples: 1.2e7,
            max_evaluations: 100,
            encoder_latency_s: None,
        }
    }
}

/// A tuned configuration and what it achieved on the run it was tuned on.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// The filter's configuration (noise scale, model error and gate included).
    pub config: FusionConfig<f64>,
    /// Encoder latency to remove from the encoder's timestamps, s.
    pub encoder_latency_s: f64,
    /// Whether the latency was tuned (else it was given or read from the metadata).
    pub latency_tuned: bool,
    /// How it was tuned.
    pub method: Method,
    /// Length of the stretch tuned on, s.
    pub window_s: f64,
    /// Filter passes used.
    pub evaluations: usize,
    /// Whether the search converged (else its budget ran out first).
    pub converged: bool,
    /// The factor Q, R and P0 were scaled by (the mean NIS before scaling).
    pub noise_scale: f64,
    /// Forward position error STD against the reference on that stretch, m (method
    /// [`Method::Reference`]).
    pub position_std_m: Option<f64>,
    /// Share of estimates whose error (less its mean) lies within 2σ, on that stretch
    /// (method [`Method::Reference`]).
    pub coverage_2sigma: Option<f64>,
    /// Mean NIS of the encoder fixes with the final configuration.
    pub mean_nis: f64,
    /// Median accelerometer rate of the run, Hz.
    pub accel_rate_hz: f64,
    /// Median encoder rate of the run, Hz.
    pub encoder_rate_hz: f64,
}

impl Calibration {
    /// The options of [`fuse_run`] for this calibration.
    pub fn fuse_options(&self, smooth: bool) -> FuseOptions {
        FuseOptions {
            smooth,
            encoder_latency_s: self.encoder_latency_s,
        }
    }
}

/// Tunes the whole model against the run's reference (a calibration run with a laser), see
/// the module docs. Without a usable reference it tunes by innovation likelihood over the
/// whole run instead and says so in [`Calibration::method`].
///
/// # Errors
/// [`Error::TooShort`] or [`Error::NotFound`] for a run that cannot be fused (no
/// accelerometer samples, no valid fix); [`Error::InvalidParameter`] for bad options.
pub fn calibrate(run: &Run, opts: &CalibrateOptions) -> Result<Calibration> {
    calibrate_with_progress(run, opts, &|_, _| {})
}

/// A caller's view of a long tuning: called after every filter pass with `(passes done,
/// passes planned)`, and once more with `done == planned` when the tuning ends (on success
/// and on error alike). `done` stays below `planned` until then, even where a search takes a
/// few passes more than planned. Python's `progress=` (a tqdm bar) is one such caller.
pub type Progress<'a> = &'a dyn Fn(usize, usize);

/// [`calibrate`], reporting its progress to `progress` ([`Progress`]).
///
/// # Errors
/// As [`calibrate`].
pub fn calibrate_with_progress(
    run: &Run,
    opts: &CalibrateOptions,
    progress: Progress<'_>,
) -> Result<Calibration> {
    let scan = SCAN_FREQ_HZ.len()
        * REFERENCE_BOUNDS.scan_damping.len()
        * if opts.encoder_latency_s.is_some() {
            1
        } else {
            SCAN_LATENCY_S.len()
        };
    // The scan, the search's budget, the starts' selection, the start's check, the play's
    // estimate, its passes (the step added back, the two measures' fits) and refinement,
    // `finish`'s passes, and the model error's. A restart of an unsettled search
    // (`until_converged`, rare) runs past this plan; the meter holds at planned − 1 until
    // the end.
    let m = Meter::new(
        progress,
        scan.max(opts.max_evaluations)
            + REFERENCE_STARTS
            + 4
            + PLAY_ITERATIONS
            + 2
            + PLAY_EVALUATIONS
            + 3,
    );
    let out = calibrate_metered(run, opts, &m);
    m.end();
    out
}

fn calibrate_metered(run: &Run, opts: &CalibrateOptions, m: &Meter<'_>) -> Result<Calibration> {
    let gap_ok = opts.max_gap_s.is_finite() && opts.max_gap_s > 0.0;
    let coverage_ok = opts.target_coverage > 0.5 && opts.target_coverage < 1.0;
    if !gap_ok || !coverage_ok || opts.max_evaluations < 10 {
        return Err(Error::InvalidParameter {
            what: "max_gap_s > 0, target_coverage in (0.5, 1) and max_evaluations >= 10 required",
        });
    }
    let has_reference = run.reference.as_ref().is_some_and(|r| {
        r.valid
            .iter()
            .zip(&r.position_m)
            .any(|(v, p)| *v && p.is_finite())
    });
    if !has_reference {
        let auto_opts = AutoOptions {
            window_s: f64::INFINITY,
            budget_samples: opts.budget_samples,
            max_evaluations: opts.max_evaluations,
            encoder_latency_s: opts.encoder_latency_s,
        };
        return auto_metered(run, &auto_opts, m);
    }
    let max_gap_ns = (opts.max_gap_s * 1e9) as u64;
    let objective_w = |w: &Run, gap: u64| {
        let w = w.clone();
        move |fused: &FusedRun| reference_std(&w, fused, gap).unwrap_or(f64::INFINITY)
    };
    let latency = opts
        .encoder_latency_s
        .or_else(|| run.encoder_latency_meta_s());
    // Tune on the start of the run that the budget allows; the model error is then fitted on
    // the whole run.
    let w = budget_window(run, opts.budget_samples, opts.max_evaluations)?;
    // The window's objective, built once: each copy would clone the window.
    let on_window = objective_w(&w, max_gap_ns);
    // The starts' winner is chosen on the whole run: the window's error alone picked, on
    // family 1's machine 5, an over-damped 55 Hz drive (42 µm over the run) over the 44 Hz one.
    let whole = objective_w(run, max_gap_ns);
    let search = search(
        &w,
        latency,
        opts.max_evaluations,
        Objective::Fused(&on_window),
        REFERENCE_BOUNDS,
        REFERENCE_TOL,
        ALL_FREE,
        Some((run, Objective::Fused(&whole))),
        m,
    )?;
    let search = until_converged(
        &w,
        search,
        Objective::Fused(&on_window),
        opts.max_evaluations,
        m,
    );
    let search = with_play(run, &w, &search, &on_window, &whole, max_gap_ns, m)?;
    let span_s = span_s(&w);
    let mut cal = finish(run, search, Method::Reference, span_s, m)?;
    // Model error: the smallest term whose 2σ band covers the target share of the errors.
    let fused = m.pass(|| fuse_run(run, &cal.config, &cal.fuse_options(false)))?;
    let errs = centred_errors(run, &fused, max_gap_ns, 0.0);
    let m = model_error_for_coverage(&errs, opts.target_coverage);
    cal.config.model_error_m = m;
    cal.position_std_m = reference_std(run, &fused, max_gap_ns);
    cal.coverage_2sigma = Some(coverage(&errs, m));
    Ok(cal)
}

/// The default configuration of `strut fuse` (`auto`): the drive tuned by the held-out
/// error of the encoder, the noise by innovation likelihood, on a window at the start of the
/// run (see the module docs), with the uncalibrated model-error prior. Needs no reference; a
/// reference in the run is not used. [`Method::Likelihood`] names it (no reference).
///
/// # Errors
/// As [`calibrate`].
pub fn auto(run: &Run, opts: &AutoOptions) -> Result<Calibration> {
    auto_with_progress(run, opts, &|_, _| {})
}

/// [`auto`], reporting its progress to `progress` ([`Progress`]).
///
/// # Errors
/// As [`auto`].
pub fn auto_with_progress(
    run: &Run,
    opts: &AutoOptions,
    progress: Progress<'_>,
) -> Result<Calibration> {
    let m = Meter::new(progress, auto_passes(opts));
    let out = auto_metered(run, opts, &m);
    m.end();
    out
}

/// The filter passes [`auto`] plans: the scan and search within `max_evaluations`, the
/// start's check, two noise stages, four comparisons, the Occam step's candidates, `finish`'s
/// two passes and the structure spread's.
fn auto_passes(opts: &AutoOptions) -> usize {
    let scan = SCAN_FREQ_HZ.len()
        * HOLDOUT_SCAN_DAMPING.len()
        * if opts.encoder_latency_s.is_some() {
            1
        } else {
            SCAN_LATENCY_S.len()
        };
    scan.max(opts.max_evaluations)
        + 1
        + 2 * NOISE_EVALUATIONS
        + 4
        + 4
        + 2
        + 2
        + 2 * ALTERNATIVE_FREQ_HZ.len()
}

fn auto_metered(run: &Run, opts: &AutoOptions, m: &Meter<'_>) -> Result<Calibration> {
    let positive = |v: f64| v > 0.0; // false for NaN
    if !positive(opts.window_s) || !positive(opts.budget_samples) || opts.max_evaluations < 10 {
        return Err(Error::InvalidParameter {
            what: "window_s > 0, budget_samples > 0 and max_evaluations >= 10 required",
        });
    }
    let mut w = window(
        &decimated(run, LIKELIHOOD_RATE_HZ),
        opts.window_s,
        opts.budget_samples,
        opts.max_evaluations,
    )?;
    w.reference = None;
    let held = holdout_mask(&w);
    let latency = opts
        .encoder_latency_s
        .or_else(|| run.encoder_latency_meta_s());
    let step = run.encoder_step_m().unwrap_or(1e-6);
    let r_max = LIKELIHOOD_R_MAX_STEPS * step * step / 12.0;
    let search = search(
        &w,
        latency,
        opts.max_evaluations,
        Objective::HoldOut(&held),
        Bounds {
            r_max,
            max_damping: MAX_UNCALIBRATED_DAMPING,
            scan_damping: &HOLDOUT_SCAN_DAMPING,
            starts: 1,
        },
        HOLDOUT_TOL,
        HOLDOUT_FREE,
        None,
        m,
    )?;
    // The noise of the motion model and of the encoder (jerk PSD, R), the drive and the
    // latency now fixed: by innovation likelihood, which measures them (one-step prediction
    // is what they govern) where it cannot measure the drive.
    let objective = |fused: &FusedRun| -fused.log_likelihood;
    let o = Objective::Fused(&objective);
    let v0 = eval(&w, &search.point, o, m);
    let noise = refine(
        &w,
        (v0, search.point),
        false,
        NOISE_EVALUATIONS,
        o,
        LIKELIHOOD_TOL,
        NOISE_FREE,
        m,
    );
    // The held-out error has the last word: the likelihood's choice stands only where it
    // predicts the held-out fixes about as well (it may trade the drive's τ against the
    // noise, as it traded the drive against the bias).
    let h0 = eval(&w, &search.point, Objective::HoldOut(&held), m);
    let h1 = eval(&w, &noise.point, Objective::HoldOut(&held), m);
    let mut evaluations = search.evaluations + noise.evaluations + 4;
    let point = if h1 <= h0 * HOLDOUT_SLACK {
        // The drive again, by the held-out error, with the new noise: the best τ moves with
        // the jerk PSD (it sets how much of the accelerometer's noise reaches `d`).
        let again = refine(
            &w,
            (h1, noise.point),
            search.latency_tuned,
            NOISE_EVALUATIONS,
            Objective::HoldOut(&held),
            HOLDOUT_TOL,
            HOLDOUT_FREE,
            m,
        );
        evaluations += again.evaluations;
        again.point
    } else {
        search.point
    };
    let (point, tried) = simplest_within(&w, point, &held, search.latency_tuned, m);
    evaluations += tried;
    let search = Searched {
        point,
        value: f64::NAN,
        latency_tuned: search.latency_tuned,
        evaluations,
        converged: search.converged && noise.converged,
    };
    let span = span_s(&w);
    // The noise scale at the run's own rate (its NIS is what the fuse reports), over the
    // whole window the options allow rather than the search's budget-cut part: the scale is
    // one number that two passes fit, and on the family's runs the NIS of the search's
    // window (the first 6–13 s, often a rest and the first moves) did not hold over the
    // rest of the run (family 1, machines 0–9: 0.62–3.49 after the window; see
    // docs/fusion.md).
    let mut full = noise_window(run, opts.window_s, w.accel.t_ns.last().copied())?;
    full.reference = None;
    let mut cal = finish(&full, search, Method::Likelihood, span, m)?;
    let defl = UNCALIBRATED_DEFLECTION_SHARE * rms_deflection(&w, &cal.config);
    let (spread, passes) = structure_spread(&w, &cal, &held, m)?;
    cal.evaluations += passes;
    cal.config.model_error_m = ComplexField::sqrt(
        UNCALIBRATED_MODEL_ERROR_M * UNCALIBRATED_MODEL_ERROR_M + defl * defl + spread * spread,
    );
    cal.accel_rate_hz = rate_hz(run.accel_period_s());
    cal.encoder_rate_hz = rate_hz(run.encoder_period_s());
    Ok(cal)
}

/// What the default configuration of a fuse is for one run ([`auto_or_paper`]).
#[derive(Debug, Clone, PartialEq)]
pub struct DefaultConfig {
    /// The filter's configuration: [`auto`]'s, or [`FusionConfig::paper`] when it could not
    /// tune.
    pub config: FusionConfig<f64>,
    /// Encoder latency to remove from the encoder's timestamps, s.
    pub encoder_latency_s: f64,
    /// [`auto`]'s tuning, when it tuned.
    pub tuning: Option<Calibration>,
    /// Why [`auto`] could not tune, when the paper's configuration stands in.
    pub fallback: Option<Error>,
}

impl DefaultConfig {
    /// The options of [`fuse_run`] for this configuration.
    pub fn fuse_options(&self, smooth: bool) -> FuseOptions {
        FuseOptions {
            smooth,
            encoder_latency_s: self.encoder_latency_s,
        }
    }
}

/// The default configuration of every front end (`strut fuse`, Python's `fuse`): [`auto`]
/// tuned on `run`, or — when it cannot tune (too little to tune on: a short run, no valid
/// fix in the window, a broken message early on) — the paper's configuration, which needs no
/// tuning, so that the run is still fused. The latency is then `opts.encoder_latency_s`, else
/// the run's metadata, else 0 ([`Run::encoder_latency_s`]). The one place that decides, so
/// that every front end decides alike.
pub fn auto_or_paper(run: &Run, opts: &AutoOptions) -> DefaultConfig {
    auto_or_paper_with_progress(run, opts, &|_, _| {})
}

/// [`auto_or_paper`], reporting the tuning's progress to `progress` ([`Progress`]).
pub fn auto_or_paper_with_progress(
    run: &Run,
    opts: &AutoOptions,
    progress: Progress<'_>,
) -> DefaultConfig {
    match auto_with_progress(run, opts, progress) {
        Ok(cal) => DefaultConfig {
            config: cal.config,
            encoder_latency_s: cal.encoder_latency_s,
            tuning: Some(cal),
            fallback: None,
        },
        Err(e) => DefaultConfig {
            config: FusionConfig::paper(),
            encoder_latency_s: run.encoder_latency_s(opts.encoder_latency_s, None),
            tuning: None,
            fallback: Some(e),
        },
    }
}

/// The Occam step of [`auto`]: the simplest of the tuned `point`'s simpler variants whose
/// held-out error is no larger than its own (within [`RIGID_PREFERENCE`] where the motion is
/// collinear, [`motion_collinearity`] ≥ [`COLLINEAR_MOTION`]), and the filter passes it took.
fn simplest_within(
    w: &Run,
    point: Point,
    held: &[bool],
    latency_tuned: bool,
    m: &Meter<'_>,
) -> (Point, usize) {
    // Occam: a drive and a latency are believed only where the data can tell them from a
    // simpler model. On one slow sinusoid they cannot: the deflection `k·a = −kω²p` and a
    // latency's `−L·v` are then fixed combinations of position and velocity, which an
    // accelerometer scale factor and the lag of the filter's acceleration state mimic, and a
    // spurious `k` and latency lowered the held-out error by absorbing that lag (a rigid,
    // latency-free bench-gen sinusoid: 1.70× lower held-out MSE, 57.6–140 µm of true error
    // against the paper's 1.5 µm). There the margin is RIGID_PREFERENCE. Under any other
    // motion (moves with dwells, reversals, sweeps: collinearity 0.001–0.29 on the twin's
    // presets, family 1 and an outside simulator's runs) a real drive and latency often lower
    // the held-out error by only 1.2–1.7× at realistic encoder resolutions, as the fake one
    // did, so no margin separates them: a simpler model must then predict the held-out fixes
    // at least as well. With the margin everywhere, auto dropped a real drive or latency on 17
    // of the 20 runs of `tools/outside_sim.py` (median error 40.3 µm, against 23.7 µm
    // without; 8 runs under 90 % 2σ coverage, against 2); on family 1 it made no difference
    // (docs/fusion.md).
    // The candidates, simplest first: rigid without latency, rigid, without latency, the
    // tuned point; a given or recorded latency is never dropped.
    let h_final = eval(w, &point, Objective::HoldOut(held), m);
    let simpler = |rigid: bool, no_latency: bool| {
        let mut p = point;
        if rigid {
            p.cfg.compliance_s2 = 0.0;
            p.cfg.compliance_tau_s = 0.0;
        }
        if no_latency {
            p.latency_s = 0.0;
        }
        p
    };
    let mut candidates = Vec::with_capacity(3);
    for (rigid, no_latency) in [(true, true), (true, false), (false, true)] {
        if no_latency && !latency_tuned {
            continue;
        }
        candidates.push(simpler(rigid, no_latency));
    }
    // A simpler model must predict the held-out fixes as well as the tuned point, or, where
    // the motion cannot identify a drive or a latency at all, within RIGID_PREFERENCE.
    let collinearity = motion_collinearity(w);
    let margin = if collinearity < COLLINEAR_MOTION {
        1.0
    } else {
        // Also for NaN: too little motion to tell.
        RIGID_PREFERENCE
    };
    let mut chosen = point;
    let mut tried = 1;
    for c in candidates {
        tried += 1;
        if eval(w, &c, Objective::HoldOut(held), m) <= margin * h_final {
            chosen = c;
            break;
        }
    }
    (chosen, tried)
}

/// Spacing of the grid on which [`motion_collinearity`] differentiates the encoder, s.
const COLLINEARITY_GRID_S: f64 = 0.05;

/// How much of the motion's acceleration is a fixed combination of its position and
/// velocity: the R² of the least-squares fit `a ≈ c₀ + c₁·p + c₂·v` over the encoder
/// positions of `run` (valid fixes, linearly interpolated on a grid of
/// [`COLLINEARITY_GRID_S`], `v` and `a` their central differences). One sinusoid gives 1
/// (`a = −ω²p`); moves with dwells, sweeps and reversals give less. Where it is near 1 the
/// drive's deflection `k·a` and a latency's `−L·v` are combinations of `p` and `v` that an
/// accelerometer scale factor or the lag of the filter's acceleration state mimic just as
/// well, so the encoder's held-out fixes cannot tell them apart (see [`simplest_within`]).
/// NaN with fewer than 8 grid points or no motion.
fn motion_collinearity(run: &Run) -> f64 {
    let e = &run.encoder;
    let fixes: Vec<(f64, f64)> = e
        .t_ns
        .iter()
        .zip(&e.position_m)
        .zip(&e.valid)
        .filter(|((_, p), v)| **v && p.is_finite())
        .map(|((t, p), _)| (*t as f64 * 1e-9, *p))
        .collect();
    let (Some(first), Some(last)) = (fixes.first(), fixes.last()) else {
        return f64::NAN;
    };
    let h = COLLINEARITY_GRID_S;
    let n = ((last.0 - first.0) / h) as usize;
    if n < 8 {
        return f64::NAN;
    }
    let mut grid = Vec::with_capacity(n + 1);
    let mut j = 0;
    for i in 0..=n {
        let t = first.0 + i as f64 * h;
        while j + 2 < fixes.len() && fixes[j + 1].0 < t {
            j += 1;
        }
        let (a, b) = (fixes[j], fixes[(j + 1).min(fixes.len() - 1)]);
        let f = if b.0 > a.0 {
            ((t - a.0) / (b.0 - a.0)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        grid.push(a.1 + f * (b.1 - a.1));
    }
    // Normal equations of a ≈ c₀ + c₁ p + c₂ v, centred (so c₀ drops out).
    let rows: Vec<[f64; 3]> = grid
        .windows(3)
        .map(|w| {
            [
                w[1],
                (w[2] - w[0]) / (2.0 * h),
                (w[2] - 2.0 * w[1] + w[0]) / (h * h),
            ]
        })
        .collect();
    let k = rows.len() as f64;
    let mean = |c: usize| rows.iter().map(|r| r[c]).sum::<f64>() / k;
    let mu = [mean(0), mean(1), mean(2)];
    let cov = |a: usize, b: usize| {
        rows.iter()
            .map(|r| (r[a] - mu[a]) * (r[b] - mu[b]))
            .sum::<f64>()
    };
    let (spp, spv, svv, spa, sva, saa) = (
        cov(0, 0),
        cov(0, 1),
        cov(1, 1),
        cov(0, 2),
        cov(1, 2),
        cov(2, 2),
    );
    let det = spp * svv - spv * spv;
    let positive = |v: f64| v > 0.0; // false for NaN
    if !positive(saa) || !positive(det) {
        return f64::NAN;
    }
    let c1 = (spa * svv - sva * spv) / det;
    let c2 = (sva * spp - spa * spv) / det;
    ((c1 * spa + c2 * sva) / saa).clamp(0.0, 1.0)
}

/// The start of `run` that `budget_samples` allow for `max_evaluations` passes (plus the
/// scan), at most `window_s` long (the whole run when it fits).
fn window(run: &Run, window_s: f64, budget_samples: f64, max_evaluations: usize) -> Result<Run> {
    let passes = (max_evaluations
        + SCAN_FREQ_HZ.len() * HOLDOUT_SCAN_DAMPING.len() * SCAN_LATENCY_S.len()
        + 2 * NOISE_EVALUATIONS) as f64;
    let dt = run.accel_period_s().ok_or(Error::TooShort {
        needed: 2,
        got: run.accel.len(),
    })?;
    // Every encoder fix costs a filter step too.
    let steps_per_s = 1.0 / dt + run.encoder_period_s().map_or(0.0, |p| 1.0 / p);
    let budget_s = budget_samples / passes / steps_per_s;
    Ok(cut(run, window_s.min(budget_s)))
}

/// Most filter steps (accelerometer samples and encoder fixes) of the window [`auto`] fits
/// its noise scale on: two passes of 10⁶ steps, about a second of one core; 60 s of a 10 kHz
/// run fit in it.
const NOISE_SCALE_STEPS: f64 = 1e6;

/// The window [`auto`] fits its noise scale on: the first `window_s` of `run` within
/// [`NOISE_SCALE_STEPS`], and never shorter than the search's window (which ends at
/// `search_end_ns`).
fn noise_window(run: &Run, window_s: f64, search_end_ns: Option<u64>) -> Result<Run> {
    let dt = run.accel_period_s().ok_or(Error::TooShort {
        needed: 2,
        got: run.accel.len(),
    })?;
    let steps_per_s = 1.0 / dt + run.encoder_period_s().map_or(0.0, |p| 1.0 / p);
    let t0 = run.accel.t_ns.first().copied().unwrap_or(0);
    let searched_s = search_end_ns.map_or(0.0, |t| (t.saturating_sub(t0) + 1) as f64 * 1e-9);
    Ok(cut(
        run,
        window_s
            .min(NOISE_SCALE_STEPS / steps_per_s)
            .max(searched_s),
    ))
}

/// The first `window_s` of `run` (the whole run when it is not longer).
fn cut(run: &Run, window_s: f64) -> Run {
    let t0 = run.accel.t_ns.first().copied().unwrap_or(0);
    let end = t0.saturating_add(if window_s.is_finite() {
        (window_s * 1e9) as u64
    } else {
        u64::MAX - t0
    });
    if end >= run.accel.t_ns.last().copied().unwrap_or(0) {
        run.clone()
    } else {
        run.window(end)
    }
}

/// Accelerometer rate a likelihood tuning runs at, Hz: faster streams are averaged in blocks
/// down to it first (see [`decimated`]).
const LIKELIHOOD_RATE_HZ: f64 = 1000.0;

/// `run` with its accelerometer averaged in blocks of `⌊rate/rate_hz⌋` samples (the invalid
/// and the out-of-range ones left out), stamped at the mean time of the samples averaged; the
/// run itself when it is not faster than `rate_hz`. Every parameter a tuning fits is a
/// continuous-time one (PSDs, `1/ω_n²`, τ, latency) or the encoder's, and the average of `n`
/// white samples over `n·T` has the same PSD as one over `T`, so what is tuned on the averaged
/// run carries over to the full rate; the block's low-pass (sinc, −0.5 % at a tenth of the
/// block rate) leaves the drive modes worth modelling alone. At 20 kHz this makes a tuning
/// window of a budget 20× longer: a 2 s window (the rest at the start of a run) identifies
/// nothing.
fn decimated(run: &Run, rate_hz: f64) -> Run {
    let n = run
        .accel_period_s()
        .map_or(1, |dt| (1.0 / (dt * rate_hz)) as usize);
    if n < 2 {
        return run.clone();
    }
    let a = &run.accel;
    let blocks = a.len().div_ceil(n);
    let mut t_ns = Vec::with_capacity(blocks);
    let mut accel_mps2 = Vec::with_capacity(blocks);
    let mut valid = Vec::with_capacity(blocks);
    for (ts, (xs, vs)) in a
        .t_ns
        .chunks(n)
        .zip(a.accel_mps2.chunks(n).zip(a.valid.chunks(n)))
    {
        let t0 = ts[0];
        let (mut sx, mut st, mut k) = (0.0, 0.0, 0usize);
        for ((t, x), v) in ts.iter().zip(xs).zip(vs) {
            if *v && x.is_finite() && x.abs() <= crate::strut::fusion::DEFAULT_ACCEL_FULL_SCALE_MPS2
            {
                sx += x;
                st += (t - t0) as f64;
                k += 1;
            }
        }
        let t = if k > 0 {
            t0 + ComplexField::round(st / k as f64) as u64
        } else {
            ts[ts.len() / 2]
        };
        // Strictly after the previous block (its samples all lie before this one's).
        let t = t.max(t_ns.last().map_or(0, |p: &u64| p + 1));
        t_ns.push(t);
        accel_mps2.push(if k > 0 { sx / k as f64 } else { f64::NAN });
        valid.push(k > 0);
    }
    Run {
        strut: run.strut.clone(),
        accel: crate::strut::run::AccelStream {
            t_ns,
            accel_mps2,
            cross_y_mps2: None,
            cross_z_mps2: None,
            temperature_c: None,
            valid,
        },
        encoder: run.encoder.clone(),
        reference: run.reference.clone(),
        truth: None,
        metadata: run.metadata.clone(),
    }
}

/// The start of `run` a reference tuning's budget allows: `budget_samples` accelerometer
/// samples over `max_evaluations` passes plus its scan.
fn budget_window(run: &Run, budget_samples: f64, max_evaluations: usize) -> Result<Run> {
    let passes = (max_evaluations + SCAN_FREQ_HZ.len() * SCAN_LATENCY_S.len()) as f64;
    let dt = run.accel_period_s().ok_or(Error::TooShort {
        needed: 2,
        got: run.accel.len(),
    })?;
    Ok(cut(run, budget_samples / passes * dt))
}

/// Drive modes [`auto`] compares its choice with, Hz (damping ratio 0.1).
const ALTERNATIVE_FREQ_HZ: [f64; 4] = [6.5, 10.0, 16.0, 25.0];

/// How far the estimate would move under other plausible drives (m): the largest RMS
/// difference between the chosen configuration's positions and those with the drive mode
/// replaced by one of [`ALTERNATIVE_FREQ_HZ`] that the data do not rule out. Without a
/// reference the likelihood cannot always tell a soft drive from a rigid one (both predict the
/// encoder), so this spread is part of an uncalibrated σ: it is the error the choice may carry.
///
/// An alternative is plausible when it predicts the held-out encoder fixes (`held`) within
/// [`RIGID_PREFERENCE`] of the chosen configuration's mean squared error, the margin by which
/// [`simplest_within`] calls two models equally good. A drive the held-out fixes reject adds
/// nothing: counting every alternative made `auto`'s σ 1.2–1.6 mm on family 1's 6.3 Hz machine,
/// whose error is 15–30 µm (100 % coverage, σ 50× the error). Returns the spread and the filter
/// passes spent.
fn structure_spread(
    run: &Run,
    cal: &Calibration,
    held: &[bool],
    m: &Meter<'_>,
) -> Result<(f64, usize)> {
    let opts = cal.fuse_options(false);
    let base = m.pass(|| fuse_run(run, &cal.config, &opts))?;
    let lat = cal.encoder_latency_s;
    let h_chosen = m.pass(|| holdout_mse(run, &cal.config, lat, held));
    let mut passes = 2;
    let mut worst = 0.0_f64;
    for &f in &ALTERNATIVE_FREQ_HZ {
        let mut alt = cal.config;
        alt.compliance_s2 = k_of_hz(f);
        alt.compliance_tau_s = 0.2 / (2.0 * core::f64::consts::PI * f);
        passes += 1;
        let h_alt = m.pass(|| holdout_mse(run, &alt, lat, held));
        // NaN or ∞ on either side: not known to be ruled out, so counted.
        if h_alt > RIGID_PREFERENCE * h_chosen {
            continue;
        }
        passes += 1;
        let Ok(o) = m.pass(|| fuse_run(run, &alt, &opts)) else {
            continue;
        };
        let (mut s, mut n) = (0.0, 0usize);
        for (a, b) in base.estimates.iter().zip(&o.estimates) {
            if (a.flags | b.flags) & flags::UNINITIALISED == 0 {
                let d = a.position_m - b.position_m;
                if d.is_finite() {
                    s += d * d;
                    n += 1;
                }
            }
        }
        if n > 0 {
            worst = worst.max(ComplexField::sqrt(s / n as f64));
        }
    }
    Ok((worst, passes))
}

/// The parameters of the search, in log space except the latency (ms, clamped).
#[derive(Debug, Clone, Copy)]
struct Point {
    cfg: FusionConfig<f64>,
    latency_s: f64,
    bounds: Bounds,
}

/// Bounds of a search beyond those every search keeps (see [`from_vec`]).
#[derive(Debug, Clone, Copy)]
struct Bounds {
    /// Largest encoder variance the search may set, m² (without a reference the search
    /// would otherwise explain the deflection the encoder misses as encoder noise, and pick a
    /// rigid drive).
    r_max: f64,
    /// Largest damping ratio of the drive, `ζ = τ·ω_n/2`.
    max_damping: f64,
    /// Damping ratios of the coarse scan.
    scan_damping: &'static [f64],
    /// Starts of the Nelder–Mead refinement: the best scan point of this many distinct drive
    /// frequencies, each refined briefly, then the best of them (by the search's `select`
    /// objective where it has one) to the end of the budget.
    starts: usize,
}

/// The bounds of a reference tuning: none beyond the common ones.
const REFERENCE_BOUNDS: Bounds = Bounds {
    r_max: f64::INFINITY,
    max_damping: f64::INFINITY,
    scan_damping: &[SCAN_DAMPING],
    starts: REFERENCE_STARTS,
};

/// Starts of a reference tuning ([`Bounds::starts`]). With one start, the scan's best point
/// (with the start's noise) decided the drive's basin: on family 1's machine 6 (a 14.3 Hz
/// drive, a point-to-point calibration run) it was 40 Hz, and the search ended at 54.5 Hz with
/// 57 µm of error where the 14 Hz basin gives 10–13 µm.
const REFERENCE_STARTS: usize = 3;

/// Largest damping ratio of the drive a tuning without a reference considers: a critically
/// damped drive. A drive train is a lightly damped structure; without the bound the held-out
/// search can pair a stiff drive with τ of 0.1 s, a slow deflection that trades against the
/// velocity over a short gap and leaves millimetres of error.
const MAX_UNCALIBRATED_DAMPING: f64 = 1.0;

struct Searched {
    point: Point,
    /// The objective at `point`.
    value: f64,
    latency_tuned: bool,
    evaluations: usize,
    converged: bool,
}

fn rate_hz(period: Option<f64>) -> f64 {
    period.map_or(f64::NAN, |p| 1.0 / p)
}

fn span_s(run: &Run) -> f64 {
    match (run.accel.t_ns.first(), run.accel.t_ns.last()) {
        (Some(a), Some(b)) => (b - a) as f64 * 1e-9,
        _ => 0.0,
    }
}

/// The start of the search from the run itself: the accelerometer's white noise from the
/// spread of its first differences (robust: median absolute deviation), R from the encoder
/// step (a uniform quantiser's `step²/12`, at least (0.1 µm)²).
fn start_config(run: &Run) -> Result<FusionConfig<f64>> {
    let dt = run.accel_period_s().ok_or(Error::TooShort {
        needed: 2,
        got: run.accel.len(),
    })?;
    let a = &run.accel;
    let mut d: Vec<f64> = a
        .accel_mps2
        .windows(2)
        .zip(a.valid.windows(2))
        .filter(|(x, v)| v[0] && v[1] && x[0].is_finite() && x[1].is_finite())
        .map(|(x, _)| (x[1] - x[0]).abs())
        .collect();
    let sigma_a = if d.is_empty() {
        0.3
    } else {
        let mid = d.len() / 2;
        let (_, m, _) = d.select_nth_unstable_by(mid, f64::total_cmp);
        // MAD of a difference of two white samples: 0.6745·√2·σ.
        (*m / (0.6745 * core::f64::consts::SQRT_2)).clamp(1e-5, 10.0)
    };
    let step = run.encoder_step_m().unwrap_or(1e-6);
    let mut c = FusionConfig::<f64>::paper();
    c.process_noise = ProcessNoise::Physical {
        accel_white_psd_m2ps3: sigma_a * sigma_a * dt,
        bias_rw_psd_m2ps5: 1e-6,
    };
    c.r_encoder_m2 = (step * step / 12.0).max(1e-14);
    c.compliance_s2 = 1e-4;
    c.compliance_tau_s = 1e-3;
    // The measurement form, its acceleration tracking ~100 Hz: bandwidth √(q_j/q_a) rad/s.
    c.jerk_psd_m2ps5 = (4e5 * sigma_a * sigma_a * dt).clamp(MIN_JERK_PSD, MAX_JERK_PSD);
    c.gate_chi2 = None;
    c.reacquire_after = 0;
    c.model_error_m = 0.0;
    Ok(c)
}

fn k_of_hz(f: f64) -> f64 {
    let w = 2.0 * core::f64::consts::PI * f;
    1.0 / (w * w)
}

/// Counts a tuning's filter passes for its [`Progress`].
struct Meter<'a> {
    done: Cell<usize>,
    planned: usize,
    report: Progress<'a>,
}

impl<'a> Meter<'a> {
    fn new(report: Progress<'a>, planned: usize) -> Self {
        Meter {
            done: Cell::new(0),
            planned: planned.max(1),
            report,
        }
    }

    /// One filter pass begun.
    fn tick(&self) {
        let done = self.done.get() + 1;
        self.done.set(done);
        (self.report)(done.min(self.planned - 1), self.planned);
    }

    /// `f`, a filter pass, counted.
    fn pass<T>(&self, f: impl FnOnce() -> T) -> T {
        self.tick();
        f()
    }

    /// The tuning has ended.
    fn end(&self) {
        (self.report)(self.planned, self.planned);
    }
}

/// What a search minimises.
#[derive(Clone, Copy)]
enum Objective<'a> {
    /// A function of the forward pass over the run (reference error, −log-likelihood).
    Fused(&'a dyn Fn(&FusedRun) -> f64),
    /// The mean squared error of the encoder fixes held out of the run, predicted
    /// ([`holdout_mse`]).
    HoldOut(&'a [bool]),
}

/// Evaluates one point: the objective, ∞ where the filter fails.
fn eval(run: &Run, p: &Point, objective: Objective<'_>, m: &Meter<'_>) -> f64 {
    if p.cfg.validate().is_err() {
        return f64::INFINITY;
    }
    m.tick();
    let v = match objective {
        Objective::Fused(f) => {
            let opts = FuseOptions {
                smooth: false,
                encoder_latency_s: p.latency_s,
            };
            fuse_run(run, &p.cfg, &opts).map_or(f64::INFINITY, |fused| f(&fused))
        }
        Objective::HoldOut(held) => holdout_mse(run, &p.cfg, p.latency_s, held),
    };
    if v.is_finite() { v } else { f64::INFINITY }
}

/// The held-out criterion [`auto`] tunes the drive by, on a whole run: the RMS error (m) of
/// the encoder fixes held out (the last 0.1 s of every 0.3 s) as `cfg` predicts
/// them from the accelerometer (averaged to 1 kHz as `auto` does), with `latency_s` removed
/// from the encoder's stamps. ∞ where the filter fails.
pub fn holdout_rms_m(run: &Run, cfg: &FusionConfig<f64>, latency_s: f64) -> f64 {
    let d = decimated(run, LIKELIHOOD_RATE_HZ);
    ComplexField::sqrt(holdout_mse(&d, cfg, latency_s, &holdout_mask(&d)))
}

/// Length of one stretch of encoder fixes [`holdout_mse`] holds out, s.
const HOLDOUT_S: f64 = 0.1;
/// One stretch is held out every this many seconds.
const HOLDOUT_EVERY_S: f64 = 0.3;

/// Which of `run`'s encoder fixes [`holdout_mse`] holds out: those in the last
/// [`HOLDOUT_S`] of every [`HOLDOUT_EVERY_S`] (a third of the fixes, in both moves and
/// dwells).
fn holdout_mask(run: &Run) -> Vec<bool> {
    let t0 = run.encoder.t_ns.first().copied().unwrap_or(0);
    let every = (HOLDOUT_EVERY_S * 1e9) as u64;
    let keep = ((HOLDOUT_EVERY_S - HOLDOUT_S) * 1e9) as u64;
    run.encoder
        .t_ns
        .iter()
        .map(|&t| (t - t0) % every >= keep)
        .collect()
}

/// The mean squared error (m²) of the encoder's fixes marked in `held`, each predicted by the
/// filter from the accelerometer alone since the last fix it was given: `p + d` at the fix's
/// time (less `latency_s`), the motor's position the encoder reads. The other fixes are
/// applied as usual.
///
/// This is what identifies the drive without a reference. A one-step innovation hardly
/// depends on it (the deflection changes little in one encoder interval, and a fast bias can
/// follow what it leaves), so the innovation likelihood cannot tell a soft drive from a rigid
/// one. Over 0.1 s without the encoder, a drive model that is wrong by `Δk` mispredicts the
/// motor by `Δk` times the change of the end's acceleration, while the bias and the scale
/// factor move the prediction by only `Δc·t²/2` and `Δs·Δv·t` — the same criterion as a
/// calibration against a reference, with the motor standing in for the laser over short gaps.
fn holdout_mse(run: &Run, cfg: &FusionConfig<f64>, latency_s: f64, held: &[bool]) -> f64 {
    // The model's own predictions over the gaps: the coast test would switch a lagging
    // acceleration state to follow the accelerometer, and hide the lag of a wrong drive or
    // latency that this criterion is there to see (with it, outside machine 1's run 2 tuned
    // its latency to 0.60 ms for 1.18 ms and its error went 9.2 → 20.8 µm).
    let Ok(mut f) = StrutFusion::new(*cfg).map(StrutFusion::without_coast_test) else {
        return f64::INFINITY;
    };
    let latency_ns = ComplexField::round(latency_s * 1e9) as u64;
    let enc = &run.encoder;
    let compliant = cfg.compliance_s2 > 0.0;
    let (mut sse, mut n) = (0.0, 0usize);
    let mut fix = |f: &mut StrutFusion<f64>, j: usize| {
        let (z, t) = (enc.position_m[j], enc.t_ns[j].saturating_sub(latency_ns));
        if !enc.valid[j] || !z.is_finite() {
            return;
        }
        if held[j] {
            let z = f.take_up_play(z);
            if f.is_initialised()
                && f.time_ns().is_some_and(|now| t >= now)
                && f.advance_to(t).is_ok()
            {
                let x = f.state();
                let e = z - x[0] - if compliant { x[3] } else { 0.0 };
                sse += e * e;
                n += 1;
            }
        } else {
            let _ = f.fix_encoder(t, z);
        }
    };
    let enc_t = |j: usize| enc.t_ns[j].saturating_sub(latency_ns);
    let mut j = 0usize;
    for (i, &t) in run.accel.t_ns.iter().enumerate() {
        while j < enc.len() && enc_t(j) < t {
            fix(&mut f, j);
            j += 1;
        }
        let a = run.accel.accel_mps2[i];
        let _ = f.step_accel(t, if run.accel.valid[i] { a } else { f64::NAN });
        while j < enc.len() && enc_t(j) == t {
            fix(&mut f, j);
            j += 1;
        }
    }
    if n == 0 {
        f64::INFINITY
    } else {
        sse / n as f64
    }
}

const N_LOG: usize = 6;

fn to_vec(p: &Point, with_latency: bool) -> Vec<f64> {
    let (w, b) = match p.cfg.process_noise {
        ProcessNoise::Physical {
            accel_white_psd_m2ps3,
            bias_rw_psd_m2ps5,
        } => (accel_white_psd_m2ps3, bias_rw_psd_m2ps5),
        ProcessNoise::Paper { q0_m2ps4 } => (q0_m2ps4, 1e-6),
    };
    let mut v = alloc::vec![
        ComplexField::ln(w),
        ComplexField::ln(b),
        ComplexField::ln(p.cfg.r_encoder_m2),
        ComplexField::ln(p.cfg.compliance_s2),
        ComplexField::ln(p.cfg.compliance_tau_s),
        ComplexField::ln(p.cfg.jerk_psd_m2ps5),
    ];
    if with_latency {
        v.push(p.latency_s * 1e3);
    }
    v
}

/// Bounds of the search that keep the model physical (the reason is in the module docs).
/// The accelerometer's white noise stays within a decade of what the data show.
const WHITE_PSD_DECADES: f64 = 1.0;
/// Largest bias random-walk PSD, m²/s⁵: K = 10⁻² m/s²/√s, ten times the worst MEMS part.
const MAX_BIAS_RW_PSD: f64 = 1e-4;
/// Smallest bias random-walk PSD, m²/s⁵.
const MIN_BIAS_RW_PSD: f64 = 1e-12;
/// Range of the white-jerk PSD of the end's acceleration, m²/s⁵.
const MIN_JERK_PSD: f64 = 1e-6;
const MAX_JERK_PSD: f64 = 1e12;
/// Smallest encoder variance, m² ((10 nm)²).
const MIN_R_M2: f64 = 1e-16;

fn from_vec(base: &Point, v: &[f64], with_latency: bool) -> Point {
    let e = |x: f64| ComplexField::exp(x.clamp(-300.0, 300.0));
    let mut cfg = base.cfg;
    let w0 = match base.cfg.process_noise {
        ProcessNoise::Physical {
            accel_white_psd_m2ps3,
            ..
        } => accel_white_psd_m2ps3,
        ProcessNoise::Paper { q0_m2ps4 } => q0_m2ps4,
    };
    let span = WHITE_PSD_DECADES * core::f64::consts::LN_10;
    let lw0 = ComplexField::ln(w0);
    cfg.process_noise = ProcessNoise::Physical {
        accel_white_psd_m2ps3: e(v[0].clamp(lw0 - span, lw0 + span)),
        bias_rw_psd_m2ps5: e(v[1]).clamp(MIN_BIAS_RW_PSD, MAX_BIAS_RW_PSD),
    };
    cfg.r_encoder_m2 = e(v[2]).clamp(MIN_R_M2, base.bounds.r_max.max(MIN_R_M2));
    cfg.compliance_s2 = e(v[3]);
    // τ = 2ζ/ω_n = 2ζ·√k.
    let tau_max = 2.0 * base.bounds.max_damping * ComplexField::sqrt(cfg.compliance_s2);
    cfg.compliance_tau_s = e(v[4]).min(0.1).min(tau_max);
    cfg.jerk_psd_m2ps5 = e(v[5]).clamp(MIN_JERK_PSD, MAX_JERK_PSD);
    let latency_s = if with_latency {
        (v[N_LOG] * 1e-3).clamp(0.0, MAX_TUNED_LATENCY_S)
    } else {
        base.latency_s
    };
    Point {
        cfg,
        latency_s,
        bounds: base.bounds,
    }
}

/// Stage 1 of the module docs: coarse scan, then Nelder–Mead.
#[allow(clippy::too_many_arguments, clippy::too_many_lines)] // scan, starts, refinement
fn search(
    run: &Run,
    latency: Option<f64>,
    max_evaluations: usize,
    objective: Objective<'_>,
    bounds: Bounds,
    (f_abs_tol, f_rel_tol): (f64, f64),
    free: [bool; N_LOG],
    select: Option<(&Run, Objective<'_>)>,
    m: &Meter<'_>,
) -> Result<Searched> {
    let start = start_config(run)?;
    // The run must fuse at all with the start point (a clear error instead of ∞ everywhere).
    m.pass(|| {
        fuse_run(
            run,
            &start,
            &FuseOptions {
                smooth: false,
                encoder_latency_s: latency.unwrap_or(0.0),
            },
        )
    })?;
    let lat_scan: &[f64] = match latency {
        Some(_) => &[0.0],
        None => &SCAN_LATENCY_S,
    };
    let mut best = (
        f64::INFINITY,
        Point {
            cfg: start,
            latency_s: latency.unwrap_or(0.0),
            bounds,
        },
    );
    let mut evals = 0;
    // The best scan point of each drive frequency.
    let mut per_freq: Vec<(f64, Point)> = Vec::with_capacity(SCAN_FREQ_HZ.len());
    for &f in &SCAN_FREQ_HZ {
        let mut best_f = (f64::INFINITY, best.1);
        for &zeta in bounds.scan_damping {
            for &l in lat_scan {
                let mut cfg = start;
                cfg.compliance_s2 = k_of_hz(f);
                cfg.compliance_tau_s = 2.0 * zeta / (2.0 * core::f64::consts::PI * f);
                let p = Point {
                    cfg,
                    latency_s: latency.unwrap_or(l),
                    bounds,
                };
                let v = eval(run, &p, objective, m);
                evals += 1;
                if v < best_f.0 {
                    best_f = (v, p);
                }
            }
        }
        if best_f.0 < best.0 {
            best = best_f;
        }
        if best_f.0.is_finite() {
            per_freq.push(best_f);
        }
    }
    let budget = max_evaluations.saturating_sub(evals);
    let mut s = if bounds.starts > 1 && per_freq.len() > 1 {
        // Several basins: each of the best frequencies refined briefly, then the winner on.
        per_freq.sort_by(|a, b| a.0.total_cmp(&b.0));
        per_freq.truncate(bounds.starts);
        let pilot = budget / (2 * per_freq.len());
        let mut spent = 0;
        let mut winner: Option<(f64, Searched)> = None;
        for start in per_freq {
            let r = refine(
                run,
                start,
                latency.is_none(),
                pilot,
                objective,
                (f_abs_tol, f_rel_tol),
                free,
                m,
            );
            spent += r.evaluations;
            // The score that picks the winner: `select`'s (another run) where given.
            let score = match select {
                Some((sel_run, sel_obj)) => {
                    spent += 1;
                    eval(sel_run, &r.point, sel_obj, m)
                }
                None => r.value,
            };
            if winner.as_ref().is_none_or(|(ws, _)| score < *ws) {
                winner = Some((score, r));
            }
        }
        let (_, w) = winner.ok_or(Error::NotFound {
            what: "a start point of the search",
        })?;
        let mut r = refine(
            run,
            (w.value, w.point),
            latency.is_none(),
            budget.saturating_sub(spent),
            objective,
            (f_abs_tol, f_rel_tol),
            free,
            m,
        );
        r.evaluations += spent;
        r
    } else {
        refine(
            run,
            best,
            latency.is_none(),
            budget,
            objective,
            (f_abs_tol, f_rel_tol),
            free,
            m,
        )
    };
    s.evaluations += evals;
    Ok(s)
}

/// Nelder–Mead from `(value, base)` over the coordinates `free` (and the latency, in ms, when
/// `with_latency`), within `budget` passes.
#[allow(clippy::too_many_arguments)] // the search's state, passed down
fn refine(
    run: &Run,
    (base_value, base): (f64, Point),
    with_latency: bool,
    budget: usize,
    objective: Objective<'_>,
    (f_abs_tol, f_rel_tol): (f64, f64),
    free: [bool; N_LOG],
    m: &Meter<'_>,
) -> Searched {
    let full = to_vec(&base, with_latency);
    // The coordinates searched (the others stay at the start's values).
    let idx: Vec<usize> = (0..full.len()).filter(|&i| i >= N_LOG || free[i]).collect();
    let x0: Vec<f64> = idx.iter().map(|&i| full[i]).collect();
    let steps: Vec<f64> = idx
        .iter()
        .map(|&i| if i == N_LOG { 0.5 } else { 1.0 }) // latency in ms
        .collect();
    let expand = |x: &[f64]| {
        let mut v = full.clone();
        for (&i, &xi) in idx.iter().zip(x) {
            v[i] = xi;
        }
        v
    };
    let f = |x: &[f64]| {
        eval(
            run,
            &from_vec(&base, &expand(x), with_latency),
            objective,
            m,
        )
    };
    let budget = budget.max(x0.len() + 2);
    let tol = Tolerance {
        x: 2e-3,
        f_abs: f_abs_tol,
        f_rel: f_rel_tol,
    };
    let nm = nelder_mead(&f, &x0, &steps, tol, budget);
    let (point, value) = if nm.value <= base_value {
        (from_vec(&base, &expand(&nm.x), with_latency), nm.value)
    } else {
        (base, base_value)
    };
    Searched {
        point,
        value,
        latency_tuned: with_latency,
        evaluations: nm.evaluations,
        converged: nm.converged,
    }
}

/// Stages 2 and 4: the noise scale from the mean NIS, then no gate.
#[allow(clippy::needless_pass_by_value)] // consumes the search's outcome
fn finish(
    run: &Run,
    s: Searched,
    method: Method,
    window_s: f64,
    m: &Meter<'_>,
) -> Result<Calibration> {
    let mut cfg = s.point.cfg;
    let opts = FuseOptions {
        smooth: false,
        encoder_latency_s: s.point.latency_s,
    };
    let nis = m.pass(|| mean_nis_of(run, &cfg, &opts))?;
    let scale = if nis.is_finite() && nis > 0.0 {
        nis
    } else {
        1.0
    };
    scale_noise(&mut cfg, scale);
    // No gate: one χ² gate serves the encoder and the accelerometer updates alike, and on a
    // held-out run a gate tuned on the calibration run's largest NIS rejected the first fix
    // after a dropout, then the ones after it (820 of 4594 fixes gated, 164 re-acquisitions,
    // 3.4 mm of error on `inclined_compliant` seed 7). Impossible samples are caught by the
    // full scale instead, and an ungated filter always re-converges on the encoder.
    cfg.gate_chi2 = None;
    cfg.reacquire_after = 0;
    let mean_nis = m.pass(|| mean_nis_of(run, &cfg, &opts))?;
    Ok(Calibration {
        config: cfg,
        encoder_latency_s: s.point.latency_s,
        latency_tuned: s.latency_tuned,
        method,
        window_s,
        evaluations: s.evaluations + 3,
        converged: s.converged,
        noise_scale: scale,
        position_std_m: None,
        coverage_2sigma: None,
        mean_nis,
        accel_rate_hz: rate_hz(run.accel_period_s()),
        encoder_rate_hz: rate_hz(run.encoder_period_s()),
    })
}

/// Scales Q, R and P0 by `s` (every gain, hence every estimate, stays; the NIS is divided by
/// `s`).
pub fn scale_noise(cfg: &mut FusionConfig<f64>, s: f64) {
    cfg.process_noise = match cfg.process_noise {
        ProcessNoise::Paper { q0_m2ps4 } => ProcessNoise::Paper {
            q0_m2ps4: q0_m2ps4 * s,
        },
        ProcessNoise::Physical {
            accel_white_psd_m2ps3,
            bias_rw_psd_m2ps5,
        } => ProcessNoise::Physical {
            accel_white_psd_m2ps3: accel_white_psd_m2ps3 * s,
            bias_rw_psd_m2ps5: bias_rw_psd_m2ps5 * s,
        },
    };
    cfg.r_encoder_m2 *= s;
    cfg.jerk_psd_m2ps5 *= s;
    for p in &mut cfg.p0_diag {
        *p *= s;
    }
}

/// Largest play [`calibrate`] accepts from a reference, m.
const MAX_BACKLASH_M: f64 = 1e-3;

/// How long the strut must have stood before [`backlash_from_reference`] counts its error as
/// the play's (ns): the drive's ringing and a latency's error have died out by then.
const PLAY_SETTLE_NS: u64 = 100_000_000;
/// Errors a rest needs to count in [`backlash_from_reference`].
const PLAY_MIN_AT_REST: usize = 100;
/// Reversals between rests [`backlash_from_reference`] needs, else it measures moving.
const PLAY_MIN_REVERSALS: usize = 2;
/// Errors [`backlash_from_reference`] needs while moving each way.
const PLAY_MIN_MOVING: usize = 10;

/// Largest share of the estimates after the first fix that may be uninitialised (the filter
/// restarted) for a pass to be scored at all ([`reference_std`]).
const MAX_UNINITIALISED_SHARE: f64 = 0.01;

/// Most passes that add the step left over to the play measured at rest ([`with_play`]).
const PLAY_ITERATIONS: usize = 4;
/// A step left over within this share of the play ends those passes.
const PLAY_SETTLED: f64 = 0.05;

/// Passes of the refinement after the play is set.
const PLAY_EVALUATIONS: usize = 60;

/// The play (backlash, [`FusionConfig::backlash_m`]) that `fused` — a pass without it —
/// shows against the run's reference, m, signed, by two measures; [`with_play`] keeps the
/// one that fits the run better.
///
/// **At rest.** The play's error is a step at every reversal: a dragged nut stands `b/2` behind
/// the screw's reading after the strut moved out and `b/2` ahead after it moved in, so a
/// filter that takes the reading for the nut errs by `+b/2` and then `−b/2`. Where the
/// encoder is the one behind a play (a geared or belt-driven encoder; `b < 0`), the signs
/// swap. So the measure is the mean over reversals of the step between the mean errors of
/// two successive rests (each counted from [`PLAY_SETTLE_NS`] after the move, when the
/// drive's ringing and a latency's error have died out), signed by the direction of the
/// move between them. Differencing neighbouring rests keeps a slow drift (thermal growth,
/// whose error can correlate with the direction over a run) out: a mean over all rests
/// after moving out less all after moving in gave −5 µm of play on a machine of
/// `tools/outside_sim.py` with 0.8 µm and 40 µm of growth.
///
/// None with fewer than [`PLAY_MIN_REVERSALS`] reversals between rests (one sinusoid, say).
/// A drift that changes between neighbouring rests still swamps it: on family 1's machine
/// 22 (31.6 µm of thermal growth over 7 rests) it read −3.7 µm for 11.3 µm.
///
/// **Moving.** The mean error while the strut moves out less its mean while it moves in
/// (|v| above a tenth of its 95th percentile); the twin's family measures its play this way
/// (machine 22: 12.9 µm). It also sees a left-over latency's error `∝ v`: on machine 18 of
/// `tools/outside_sim.py` (14.2 µm of play, an encoder 1.3 ms late) it read −4.9 µm where
/// the rests read −14.3 µm. (A least-squares fit on `[1, sign(v), v]`, to keep that error
/// out, was tried: on runs that move at one speed `sign(v)` and `v` are collinear, and it
/// gave 0 where the difference gave 13.1 µm for 11.0 µm of play, family 2's machine 6.)
/// None without moves both ways.
fn backlash_from_reference(run: &Run, fused: &FusedRun, max_gap_ns: u64) -> Play {
    let es = &fused.estimates;
    let mut speeds: Vec<f64> = es
        .iter()
        .map(|e| e.velocity_mps.abs())
        .filter(|v| f64::is_finite(*v))
        .collect();
    if speeds.len() < 10 {
        return Play {
            at_rest: None,
            moving: None,
        };
    }
    let k = (speeds.len() * 95) / 100;
    let (_, p95, _) = speeds.select_nth_unstable_by(k, f64::total_cmp);
    let thr = 0.1 * *p95;
    // Moving: (sum, count) moving out and in. At rest: each rest's (sum, count, whether
    // the move before it was out).
    let mut moving = [(0.0, 0usize); 2];
    let mut rests: Vec<(f64, usize, bool)> = Vec::new();
    let (mut out, mut rest_since, mut resting) = (None::<bool>, None::<u64>, false);
    for_each_error(run, fused, max_gap_ns, |i, e| {
        let (v, t) = (es[i].velocity_mps, es[i].t_ns);
        if v.abs() > thr {
            out = Some(v > 0.0);
            rest_since = None;
            resting = false;
            let side = &mut moving[usize::from(v < 0.0)];
            side.0 += e;
            side.1 += 1;
        } else if let Some(was_out) = out {
            let t0 = *rest_since.get_or_insert(t);
            if t.saturating_sub(t0) >= PLAY_SETTLE_NS {
                if !resting {
                    rests.push((0.0, 0, was_out));
                    resting = true;
                }
                if let Some(r) = rests.last_mut() {
                    r.0 += e;
                    r.1 += 1;
                }
            }
        }
    });
    let rests: Vec<(f64, bool)> = rests
        .into_iter()
        .filter(|(_, n, _)| *n >= PLAY_MIN_AT_REST)
        .map(|(s, n, d)| (s / n as f64, d))
        .collect();
    // Each reversal between two rests: after moving out less after moving in.
    let (mut sum, mut n) = (0.0, 0usize);
    for w in rests.windows(2) {
        let ((e0, out0), (e1, out1)) = (w[0], w[1]);
        if out0 != out1 {
            sum += if out1 { e1 - e0 } else { e0 - e1 };
            n += 1;
        }
    }
    let [(so, no), (si, ni)] = moving;
    let play =
        |b: f64| (b.is_finite() && b != 0.0).then(|| b.clamp(-MAX_BACKLASH_M, MAX_BACKLASH_M));
    Play {
        at_rest: (n >= PLAY_MIN_REVERSALS)
            .then(|| sum / n as f64)
            .and_then(play),
        moving: (no >= PLAY_MIN_MOVING && ni >= PLAY_MIN_MOVING)
            .then(|| so / no as f64 - si / ni as f64)
            .and_then(play),
    }
}

/// The play's two measures ([`backlash_from_reference`]), m; None where a measure has too
/// few samples or reads 0.
#[derive(Debug, Clone, Copy)]
struct Play {
    at_rest: Option<f64>,
    moving: Option<f64>,
}

/// Most restarts of an unsettled reference search ([`until_converged`]).
const MAX_RESTARTS: usize = 3;
/// A restart that lowers the error by less than this share has found the search settled
/// ([`until_converged`]).
const SETTLED_GAIN: f64 = 0.01;

/// `s`, or where its Nelder–Mead ended on its budget, `s` refined on: restarted from its
/// best point with a fresh simplex, `budget` passes at a time, at most [`MAX_RESTARTS`]
/// times. It has converged when a restart's simplex converges, or when a whole restart
/// lowered the error by less than [`SETTLED_GAIN`] (1 %): the search has settled in value,
/// though its simplex may still drift along a flat valley (a PSD on its bound, say). A
/// search still improving by more after the last restart has not converged.
///
/// The search's budget (`max_evaluations`) also sets the window and the starts' pilots, so
/// raising it would change every calibration; this spends more only where the search has not
/// settled. Without any restart, 4 of family 2's 30 calibration runs (machines 7, 12, 15, 19)
/// and the `gao2007` preset's seed 11 ended their reference search on the budget, and `strut
/// tune` would have written nothing without `--force`; one restart settled all of them, in
/// 402–575 passes. One restart was not enough for machine 15 of `tools/outside_sim.py` (2 kHz
/// accelerometer, 2 kHz encoder 1.41 ms late): it lowered the error from 10.48 to 9.38 µm and
/// was still moving at 605 passes.
fn until_converged(
    w: &Run,
    s: Searched,
    objective: Objective<'_>,
    budget: usize,
    m: &Meter<'_>,
) -> Searched {
    let mut s = s;
    for _ in 0..MAX_RESTARTS {
        if s.converged {
            break;
        }
        let r = refine(
            w,
            (s.value, s.point),
            s.latency_tuned,
            budget,
            objective,
            REFERENCE_TOL,
            ALL_FREE,
            m,
        );
        // `refine` never returns a worse point than its start; NaN counts as unsettled.
        let settled = r.value >= s.value * (1.0 - SETTLED_GAIN);
        s = Searched {
            evaluations: s.evaluations + r.evaluations,
            converged: r.converged || settled,
            ..r
        };
    }
    s
}

/// The search's point with the play the reference shows ([`backlash_from_reference`]: of
/// its two measures, the one whose play gives the whole run the lower error; the measure at
/// rest with the step left over added back, up to [`PLAY_ITERATIONS`] passes) and the model
/// refined with it on the window `w` (the drive, the noise and the latency had absorbed what
/// they could of the play's square wave: `R` most of all). The refined point stands only
/// where it lowers the whole run's error (`whole`).
fn with_play(
    run: &Run,
    w: &Run,
    s: &Searched,
    objective: &dyn Fn(&FusedRun) -> f64,
    whole: &dyn Fn(&FusedRun) -> f64,
    max_gap_ns: u64,
    m: &Meter<'_>,
) -> Result<Searched> {
    let opts = FuseOptions {
        smooth: false,
        encoder_latency_s: s.point.latency_s,
    };
    let fused = m.pass(|| fuse_run(run, &s.point.cfg, &opts))?;
    let measured = backlash_from_reference(run, &fused, max_gap_ns);
    let before = whole(&fused);
    let mut passes = 0;
    let mut candidates: Vec<Point> = Vec::new();
    if let Some(b) = measured.moving {
        let mut p = s.point;
        p.cfg.backlash_m = b;
        candidates.push(p);
    }
    if let Some(b) = measured.at_rest {
        let mut p = s.point;
        p.cfg.backlash_m = b;
        // The step a filter tuned without the play shows is short of the play (0.45–0.97
        // of it on `tools/outside_sim.py`'s machines 1–20): its R, grown to absorb the
        // play's square wave, leaves the estimate at rest between the reading and the
        // truth. With the play applied the step left over is short by about the same
        // share, so adding it back converges on the play.
        for _ in 0..PLAY_ITERATIONS {
            let f = m.pass(|| fuse_run(run, &p.cfg, &opts))?;
            passes += 1;
            let Some(left) = backlash_from_reference(run, &f, max_gap_ns).at_rest else {
                break;
            };
            p.cfg.backlash_m = (p.cfg.backlash_m + left).clamp(-MAX_BACKLASH_M, MAX_BACKLASH_M);
            if left.abs() <= PLAY_SETTLED * p.cfg.backlash_m.abs() {
                break;
            }
        }
        candidates.push(p);
    }
    // The measure whose play fits the run better: at rest a drift of the error between
    // rests (the twin's thermal growth, 5–10 µm between the rests of family 1's machine 22)
    // can swamp the play's step, where moving a left-over latency's error can.
    let mut best: Option<(f64, Point)> = None;
    for p in candidates {
        let v = eval(run, &p, Objective::Fused(whole), m);
        passes += 1;
        if best.as_ref().is_none_or(|(bv, _)| v < *bv) {
            best = Some((v, p));
        }
    }
    let Some((_, p)) = best else {
        return Ok(Searched {
            evaluations: s.evaluations + 1,
            ..*s
        });
    };
    let v0 = eval(w, &p, Objective::Fused(objective), m);
    let r = refine(
        w,
        (v0, p),
        s.latency_tuned,
        PLAY_EVALUATIONS,
        Objective::Fused(objective),
        REFERENCE_TOL,
        ALL_FREE,
        m,
    );
    let after = eval(run, &r.point, Objective::Fused(whole), m);
    let evaluations = s.evaluations + r.evaluations + passes + 3;
    Ok(if after < before {
        Searched {
            point: r.point,
            value: after,
            latency_tuned: s.latency_tuned,
            evaluations,
            // The search's verdict: the refinement is a bounded polish of its converged
            // point, kept only where it lowers the run's error, so its budget running out
            // is no failure to converge (60 passes rarely settle 7 coordinates).
            converged: s.converged,
        }
    } else {
        Searched { evaluations, ..*s }
    })
}

/// Forward position error STD against the run's reference; None where fewer than 2
/// estimates compare, or where the filter fell back to uninitialised for more than
/// [`MAX_UNINITIALISED_SHARE`] of the estimates after its first fix.
///
/// The errors leave uninitialised estimates out, so without the second test a configuration
/// whose prediction loses definiteness after every fix (the filter restarting at each one)
/// scores only the few estimates at its fixes: on machine 27 of `tools/outside_sim.py` the
/// reference search ended at such a point (a 240 Hz drive in the measurement form, W 10⁶×
/// below the sensor's), 99.98 % of the estimates uninitialised, and reported 0.51 µm and
/// 100 % coverage for an error of 104 µm against the truth; its held-out runs gave 66–81 µm,
/// worse than the paper's filter.
fn reference_std(run: &Run, fused: &FusedRun, max_gap_ns: u64) -> Option<f64> {
    let es = &fused.estimates;
    let first = es
        .iter()
        .position(|e| e.flags & flags::UNINITIALISED == 0)?;
    let lost = es[first..]
        .iter()
        .filter(|e| e.flags & flags::UNINITIALISED != 0)
        .count();
    if lost as f64 > MAX_UNINITIALISED_SHARE * (es.len() - first) as f64 {
        return None;
    }
    let e = centred_errors(run, fused, max_gap_ns, 0.0);
    if e.len() < 2 {
        return None;
    }
    let v = e.iter().map(|(x, _)| x * x).sum::<f64>() / e.len() as f64;
    Some(ComplexField::sqrt(v))
}

/// Calls `f(i, error)` for every initialised estimate `i` of `fused` with a finite error
/// (estimate − reference) against `run`'s reference; nothing without a reference.
fn for_each_error(run: &Run, fused: &FusedRun, max_gap_ns: u64, mut f: impl FnMut(usize, f64)) {
    let Some(r) = run.reference.as_ref() else {
        return;
    };
    let es = &fused.estimates;
    let t: Vec<u64> = es.iter().map(|e| e.t_ns).collect();
    let p: Vec<f64> = es.iter().map(|e| e.position_m).collect();
    for_each_reference_error(
        &t,
        &p,
        &r.t_ns,
        &r.position_m,
        Some(&r.valid),
        max_gap_ns,
        |i, e| {
            if let Some(e) = e
                && es[i].flags & flags::UNINITIALISED == 0
                && e.is_finite()
            {
                f(i, e);
            }
        },
    );
}

/// The errors against the reference, less their mean, each with the filter's own position
/// variance (the σ² less the model-error term `model_error_m` the run was fused with).
/// Estimates before the filter is initialised are left out.
fn centred_errors(
    run: &Run,
    fused: &FusedRun,
    max_gap_ns: u64,
    model_error_m: f64,
) -> Vec<(f64, f64)> {
    let es = &fused.estimates;
    let m2 = model_error_m * model_error_m;
    let mut out = Vec::with_capacity(es.len());
    for_each_error(run, fused, max_gap_ns, |i, e| {
        let s = es[i].sigma_position_m;
        out.push((e, (s * s - m2).max(0.0)));
    });
    if out.is_empty() {
        return out;
    }
    let mean = out.iter().map(|(e, _)| e).sum::<f64>() / out.len() as f64;
    for (e, _) in &mut out {
        *e -= mean;
    }
    out
}

/// Share of `(error, filter variance)` pairs with `|error| ≤ 2·√(variance + m²)`.
pub fn coverage(errs: &[(f64, f64)], model_error_m: f64) -> f64 {
    if errs.is_empty() {
        return f64::NAN;
    }
    let m2 = model_error_m * model_error_m;
    let inside = errs.iter().filter(|(e, v)| e * e <= 4.0 * (v + m2)).count();
    inside as f64 / errs.len() as f64
}

/// The smallest model error (m) whose 2σ band covers `target` of the `(error, filter
/// variance)` pairs (m, m²): each error needs `m² ≥ e²/4 − v`, so it is the `target` quantile
/// of that need. [`calibrate`] fits [`FusionConfig::model_error_m`] with it; 0 for no pairs.
pub fn model_error_for_coverage(errs: &[(f64, f64)], target: f64) -> f64 {
    if errs.is_empty() {
        return 0.0;
    }
    let mut need: Vec<f64> = errs
        .iter()
        .map(|(e, v)| (e * e / 4.0 - v).max(0.0))
        .collect();
    let k = ((target * need.len() as f64).ceil() as usize).clamp(1, need.len()) - 1;
    let (_, m2, _) = need.select_nth_unstable_by(k, f64::total_cmp);
    ComplexField::sqrt(*m2)
}

/// RMS of the deflection the compliance term corrects, `compliance_s2 · a`, over the run's
/// valid accelerometer samples (m).
fn rms_deflection(run: &Run, cfg: &FusionConfig<f64>) -> f64 {
    let a = &run.accel;
    let (mut s, mut n) = (0.0, 0usize);
    for (x, v) in a.accel_mps2.iter().zip(&a.valid) {
        if *v && x.is_finite() && x.abs() <= cfg.accel_full_scale_mps2 {
            s += x * x;
            n += 1;
        }
    }
    if n == 0 {
        return 0.0;
    }
    // The accelerometer's mean (gravity on an incline, bias) deflects nothing that changes.
    let mean = a
        .accel_mps2
        .iter()
        .zip(&a.valid)
        .filter(|(x, v)| **v && x.is_finite() && x.abs() <= cfg.accel_full_scale_mps2)
        .map(|(x, _)| x)
        .sum::<f64>()
        / n as f64;
    let var = (s / n as f64 - mean * mean).max(0.0);
    cfg.compliance_s2 * ComplexField::sqrt(var)
}

/// When [`nelder_mead`] has converged: the simplex spans less than `x` in every coordinate,
/// or its values less than `f_abs + f_rel·|best|`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerance {
    /// Span of the simplex in every coordinate.
    pub x: f64,
    /// Absolute spread of the values.
    pub f_abs: f64,
    /// Spread of the values relative to the best.
    pub f_rel: f64,
}

/// The outcome of [`nelder_mead`].
#[derive(Debug, Clone, PartialEq)]
pub struct Minimum {
    /// The best point.
    pub x: Vec<f64>,
    /// Its value.
    pub value: f64,
    /// Function evaluations.
    pub evaluations: usize,
    /// Whether the simplex shrank below the tolerance (else the budget ran out).
    pub converged: bool,
}

/// Nelder–Mead minimisation of `f` from `x0` with initial steps `steps` (one per
/// coordinate), until the simplex spans less than `tol` in every coordinate or
/// `max_evaluations` have been spent. Standard coefficients (reflection 1, expansion 2,
/// contraction ½, shrink ½).
pub fn nelder_mead(
    f: &dyn Fn(&[f64]) -> f64,
    x0: &[f64],
    steps: &[f64],
    tol: Tolerance,
    max_evaluations: usize,
) -> Minimum {
    let d = x0.len();
    let mut simplex: Vec<Vec<f64>> = Vec::with_capacity(d + 1);
    simplex.push(x0.to_vec());
    for i in 0..d {
        let mut v = x0.to_vec();
        v[i] += steps.get(i).copied().unwrap_or(1.0);
        simplex.push(v);
    }
    let mut values: Vec<f64> = simplex.iter().map(|v| f(v)).collect();
    let mut evals = d + 1;
    let mut converged = false;
    while evals < max_evaluations {
        let mut idx: Vec<usize> = (0..=d).collect();
        idx.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
        simplex = idx.iter().map(|&i| simplex[i].clone()).collect();
        values = idx.iter().map(|&i| values[i]).collect();
        let spread = (0..d)
            .map(|k| {
                let (lo, hi) = simplex
                    .iter()
                    .map(|v| v[k])
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
                        (lo.min(x), hi.max(x))
                    });
                hi - lo
            })
            .fold(0.0_f64, f64::max);
        let f_spread = values[d] - values[0];
        if spread < tol.x
            || (f_spread.is_finite() && f_spread <= tol.f_abs + tol.f_rel * values[0].abs())
        {
            converged = true;
            break;
        }
        let centroid: Vec<f64> = (0..d)
            .map(|k| simplex[..d].iter().map(|v| v[k]).sum::<f64>() / d as f64)
            .collect();
        let along = |t: f64| -> Vec<f64> {
            centroid
                .iter()
                .zip(&simplex[d])
                .map(|(c, w)| c + t * (w - c))
                .collect()
        };
        let xr = along(-1.0);
        let fr = f(&xr);
        evals += 1;
        if fr < values[0] {
            let xe = along(-2.0);
            let fe = f(&xe);
            evals += 1;
            (simplex[d], values[d]) = if fe < fr { (xe, fe) } else { (xr, fr) };
            continue;
        }
        if fr < values[d - 1] {
            simplex[d] = xr;
            values[d] = fr;
            continue;
        }
        let xc = along(if fr < values[d] { -0.5 } else { 0.5 });
        let fc = f(&xc);
        evals += 1;
        if fc < values[d].min(fr) {
            simplex[d] = xc;
            values[d] = fc;
            continue;
        }
        for i in 1..=d {
            let v: Vec<f64> = simplex[0]
                .iter()
                .zip(&simplex[i])
                .map(|(b, x)| b + 0.5 * (x - b))
                .collect();
            values[i] = f(&v);
            simplex[i] = v;
            evals += 1;
        }
    }
    let best = (0..=d)
        .min_by(|&a, &b| values[a].total_cmp(&values[b]))
        .unwrap_or(0);
    Minimum {
        x: simplex[best].clone(),
        value: values[best],
        evaluations: evals,
        converged,
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // the latencies are copied through, never computed
mod tests {
    use super::*;
    use crate::strut::run::{AccelStream, PositionStream};

    /// `n` samples at 1 kHz of a strut at rest, with encoder fixes at 100 Hz (all invalid when
    /// `!valid_fixes`).
    fn rest_run(n: u64, valid_fixes: bool) -> Run {
        let t: Vec<u64> = (0..n).map(|i| i * 1_000_000).collect();
        let te: Vec<u64> = t.iter().copied().step_by(10).collect();
        Run {
            strut: "strut".into(),
            accel: AccelStream {
                // A deterministic sawtooth stands in for the noise.
                accel_mps2: (0..n).map(|i| ((i % 7) as f64 - 3.0) * 1e-3).collect(),
                valid: alloc::vec![true; t.len()],
                t_ns: t,
                ..AccelStream::default()
            },
            encoder: PositionStream {
                position_m: alloc::vec![0.1; te.len()],
                valid: alloc::vec![valid_fixes; te.len()],
                t_ns: te,
                count: None,
            },
            metadata: alloc::vec![("encoder.latency_s".into(), "0.0015".into())],
            ..Run::default()
        }
    }

    #[test]
    fn auto_or_paper_falls_back_to_the_paper_configuration_with_the_reason() {
        let opts = AutoOptions::default();
        for run in [Run::default(), rest_run(2000, false)] {
            let d = auto_or_paper(&run, &opts);
            assert_eq!(d.config, FusionConfig::paper());
            assert!(d.tuning.is_none());
            assert_eq!(d.fallback, Some(auto(&run, &opts).unwrap_err()));
        }
        // The latency of the fallback: given, else the metadata's.
        let run = rest_run(2000, false);
        assert_eq!(auto_or_paper(&run, &opts).encoder_latency_s, 0.0015);
        let given = AutoOptions {
            encoder_latency_s: Some(0.0002),
            ..opts
        };
        let d = auto_or_paper(&run, &given);
        assert_eq!(d.encoder_latency_s, 0.0002);
        assert_eq!(d.fuse_options(true).encoder_latency_s, 0.0002);
    }

    #[test]
    fn auto_or_paper_is_auto_where_auto_tunes() {
        let run = rest_run(3000, true);
        let opts = AutoOptions::default();
        let d = auto_or_paper(&run, &opts);
        let cal = auto(&run, &opts).unwrap();
        assert!(d.fallback.is_none());
        assert_eq!(d.config, cal.config);
        assert_ne!(d.config, FusionConfig::paper());
        assert_eq!(d.encoder_latency_s, cal.encoder_latency_s);
        assert_eq!(d.tuning, Some(cal));
    }

    /// A run whose encoder reads `pos(t)` at 1 kHz for `seconds` (some fixes invalid).
    fn encoder_run(seconds: f64, pos: impl Fn(f64) -> f64) -> Run {
        let n = (seconds * 1000.0) as u64;
        let te: Vec<u64> = (0..n).map(|i| i * 1_000_000).collect();
        Run {
            encoder: PositionStream {
                position_m: te.iter().map(|&t| pos(t as f64 * 1e-9)).collect(),
                valid: (0..n).map(|i| i % 97 != 5).collect(),
                t_ns: te,
                count: None,
            },
            ..Run::default()
        }
    }

    #[test]
    fn motion_collinearity_tells_one_sinusoid_from_moves_and_sweeps() {
        use core::f64::consts::PI;
        // One sinusoid, any phase and offset: a = −ω²(p − p₀) exactly.
        for (f_hz, phase) in [(0.2, 0.0), (1.5, 1.0), (3.0, 2.5)] {
            let run = encoder_run(20.0, |t| 0.1 + 0.02 * (2.0 * PI * f_hz * t + phase).sin());
            let c = motion_collinearity(&run);
            assert!(c > 0.99, "{f_hz} Hz: {c}");
        }
        // Smooth point-to-point moves with dwells (1 s cycle: 0.4 s out, 0.1 s dwell, 0.4 s
        // back, 0.1 s dwell).
        let moves = |t: f64| {
            let ph = t % 1.0;
            let s = |x: f64| x - (2.0 * PI * x).sin() / (2.0 * PI);
            0.02 * match ph {
                x if x < 0.4 => s(x / 0.4),
                x if x < 0.5 => 1.0,
                x if x < 0.9 => 1.0 - s((x - 0.5) / 0.4),
                _ => 0.0,
            }
        };
        // Strictly periodic and symmetric, this is the motion nearest a sinusoid of those
        // tried (0.58); the twin's and the outside simulator's runs gave at most 0.29.
        let c = motion_collinearity(&encoder_run(20.0, moves));
        assert!(c < 0.7, "moves: {c}");
        // A sweep from 0.5 to 3 Hz.
        let sweep = |t: f64| 0.02 * (2.0 * PI * (0.5 * t + 2.5 * t * t / 40.0)).sin();
        let c = motion_collinearity(&encoder_run(20.0, sweep));
        assert!(c < COLLINEAR_MOTION, "sweep: {c}");
        // No motion, no fixes or too short: NaN (the Occam step then keeps its margin).
        assert!(motion_collinearity(&encoder_run(20.0, |_| 0.1)).is_nan());
        assert!(motion_collinearity(&Run::default()).is_nan());
        assert!(motion_collinearity(&encoder_run(0.2, moves)).is_nan());
    }
}
