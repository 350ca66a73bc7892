//! Automatic tuning of the fusion filter's `Q` and `R` on a recorded run (the project's
//! improvement (3): the paper tuned by hand, Fig. 7).
//!
//! Two objectives:
//!
//! - [`Objective::MaxLikelihood`] — needs nothing but the run itself: maximise the sum of the
//!   log-likelihoods of the encoder fixes' prior innovations (the prediction-error likelihood
//!   of the state-space model, Harvey 1989, §3.4). This is the right objective for a filter
//!   whose model is right; it cannot see errors the encoder shares with the model.
//! - [`Objective::MinReferenceError`] — when a laser reference is present: minimise the RMS
//!   position error of the estimate against it (resampled as in [`crate::strut::metrics`]).
//!
//! The search is Nelder–Mead (Lagarias et al. 1998 coefficients) over the natural logarithms of
//! the noise parameters, which keeps them positive and makes the problem scale-free. The
//! parameters searched are those of the base configuration's [`ProcessNoise`] model plus
//! `r_encoder_m2`, plus `compliance_s2` when the base configuration has one (> 0). The forward pass is [`fuse_run`] without smoothing.

use alloc::vec::Vec;

use nalgebra::ComplexField;

use crate::error::{Error, Result};
use crate::strut::fusion::{FusionConfig, ProcessNoise};
use crate::strut::metrics::{ErrorStats, compare_to_reference};
use crate::strut::offline::{FuseOptions, FusedRun, fuse_run};
use crate::strut::run::Run;

/// What the tuner optimises.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Objective {
    /// Maximise the innovation log-likelihood of the encoder fixes.
    MaxLikelihood,
    /// Minimise the RMS position error against the run's reference; reference samples more
    /// than `max_gap_s` apart are not bridged.
    MinReferenceError {
        /// Largest gap between valid reference samples that is interpolated across, s.
        max_gap_s: f64,
    },
}

/// Which parameters [`tune`] searches (the others keep the base configuration's values).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TuneParams {
    /// The process-noise parameters.
    pub process_noise: bool,
    /// `r_encoder_m2`.
    pub r: bool,
    /// `compliance_s2` (only when the base configuration's is > 0), and with it
    /// `compliance_tau_s` when the base configuration's is > 0 (the low-pass also stands in
    /// for the lag `2ζ/ω_n` of the drive's damping: `d ≈ −a(t − 2ζ/ω_n)/ω_n²`).
    pub compliance: bool,
}

impl Default for TuneParams {
    fn default() -> Self {
        Self {
            process_noise: true,
            r: true,
            compliance: true,
        }
    }
}

/// Settings of the search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TuneOptions {
    /// Objective.
    pub objective: Objective,
    /// Parameters searched.
    pub params: TuneParams,
    /// Options of the passes. With `smooth`, [`Objective::MinReferenceError`] scores the
    /// RTS-smoothed estimates (tuning the smoother); the likelihood is always the forward
    /// pass's.
    pub fuse: FuseOptions,
    /// Largest number of forward passes.
    pub max_evaluations: usize,
    /// Stop when the simplex spans less than this in every ln-parameter (1e-3 ≈ 0.1 %).
    pub tol_ln: f64,
    /// Size of the initial simplex in ln units (1.0 = a factor e each way).
    pub initial_step_ln: f64,
}

impl Default for TuneOptions {
    fn default() -> Self {
        Self {
            objective: Objective::MaxLikelihood,
            params: TuneParams::default(),
            fuse: FuseOptions::default(),
            max_evaluations: 300,
            tol_ln: 1e-3,
            initial_step_ln: 1.0,
        }
    }
}

/// The result of [`tune`].
#[derive(Debug, Clone, PartialEq)]
pub struct TuneResult {
    /// The best configuration found.
    pub config: FusionConfig<f64>,
    /// Its objective value (negative log-likelihood, or RMS error in m).
    pub objective: f64,
    /// Forward passes spent.
    pub evaluations: usize,
    /// Whether the simplex shrank below the tolerance (else the budget ran out).
    pub converged: bool,
}

/// The ln-parameters searched, in the order [process noise…, R, compliance, τ], as selected by
/// `sel`.
fn params(cfg: &FusionConfig<f64>, sel: TuneParams) -> Result<Vec<f64>> {
    let ln = |v: f64, what: &'static str| {
        if v > 0.0 && v.is_finite() {
            Ok(ComplexField::ln(v))
        } else {
            Err(Error::InvalidParameter { what })
        }
    };
    let mut p = Vec::with_capacity(4);
    if sel.process_noise {
        match cfg.process_noise {
            ProcessNoise::Paper { q0_m2ps4 } => {
                p.push(ln(q0_m2ps4, "tuning needs q0_m2ps4 > 0 to start from")?);
            }
            ProcessNoise::Physical {
                accel_white_psd_m2ps3,
                bias_rw_psd_m2ps5,
            } => {
                p.push(ln(
                    accel_white_psd_m2ps3,
                    "tuning needs accel_white_psd_m2ps3 > 0 to start from",
                )?);
                p.push(ln(
                    bias_rw_psd_m2ps5,
                    "tuning needs bias_rw_psd_m2ps5 > 0 to start from",
                )?);
            }
        }
    }
    if sel.r {
        p.push(ln(cfg.r_encoder_m2, "r_encoder_m2 must be > 0")?);
    }
    if sel.compliance && cfg.compliance_s2 > 0.0 {
        p.push(ln(cfg.compliance_s2, "compliance_s2")?);
        if cfg.compliance_tau_s > 0.0 {
            p.push(ln(cfg.compliance_tau_s, "compliance_tau_s")?);
        }
    }
    if p.is_empty() {
        return Err(Error::InvalidParameter {
            what: "nothing to tune: select at least one parameter",
        });
    }
    Ok(p)
}

fn with_params(base: &FusionConfig<f64>, sel: TuneParams, p: &[f64]) -> FusionConfig<f64> {
    let mut cfg = *base;
    let e = |v: f64| ComplexField::exp(v);
    let mut i = 0;
    let mut next = || {
        let v = e(p[i]);
        i += 1;
        v
    };
    if sel.process_noise {
        cfg.process_noise = match base.process_noise {
            ProcessNoise::Paper { .. } => ProcessNoise::Paper { q0_m2ps4: next() },
            ProcessNoise::Physical { .. } => ProcessNoise::Physical {
                accel_white_psd_m2ps3: next(),
                bias_rw_psd_m2ps5: next(),
            },
        };
    }
    if sel.r {
        cfg.r_encoder_m2 = next();
    }
    if sel.compliance && base.compliance_s2 > 0.0 {
        cfg.compliance_s2 = next();
        if base.compliance_tau_s > 0.0 {
            cfg.compliance_tau_s = next();
        }
    }
    cfg
}

/// RMS position error of `fused` (forward estimates) against the run's reference, m.
///
/// # Errors
/// [`Error::NotFound`] when the run has no reference; the errors of
/// [`compare_to_reference`].
/// The smoothed estimates are used when present.
pub fn reference_error(run: &Run, fused: &FusedRun, max_gap_s: f64) -> Result<ErrorStats> {
    let reference = run.reference.as_ref().ok_or(Error::NotFound {
        what: "a reference stream in the run",
    })?;
    let es = fused.smoothed.as_deref().unwrap_or(&fused.estimates);
    let t: Vec<u64> = es.iter().map(|e| e.t_ns).collect();
    let p: Vec<f64> = es.iter().map(|e| e.position_m).collect();
    compare_to_reference(
        &t,
        &p,
        &reference.t_ns,
        &reference.position_m,
        Some(&reference.valid),
        (max_gap_s * 1e9) as u64,
    )
}

/// The objective value of one configuration on `run` (lower is better): the negative
/// log-likelihood, or the RMS reference error in m. A configuration the filter refuses is an
/// error; a forward pass that fails numerically scores +∞.
pub fn evaluate(run: &Run, cfg: &FusionConfig<f64>, opts: &TuneOptions) -> Result<f64> {
    cfg.validate()?;
    let fo = FuseOptions {
        smooth: opts.fuse.smooth && matches!(opts.objective, Objective::MinReferenceError { .. }),
        ..opts.fuse
    };
    let Ok(fused) = fuse_run(run, cfg, &fo) else {
        return Ok(f64::INFINITY);
    };
    let v = match opts.objective {
        Objective::MaxLikelihood => -fused.log_likelihood,
        Objective::MinReferenceError { max_gap_s } => reference_error(run, &fused, max_gap_s)?.rms,
    };
    Ok(if v.is_finite() { v } else { f64::INFINITY })
}

/// Tunes the noise parameters of `base` on `run` (see the module docs).
///
/// # Errors
/// The run's or configuration's errors (as [`fuse_run`]), [`Error::NotFound`] for
/// [`Objective::MinReferenceError`] on a run without reference, [`Error::InvalidParameter`]
/// for unusable options or a zero noise parameter to start from.
#[allow(clippy::too_many_lines)] // one Nelder–Mead loop reads best in one piece
pub fn tune(run: &Run, base: &FusionConfig<f64>, opts: &TuneOptions) -> Result<TuneResult> {
    if opts.max_evaluations < 2
        || !(opts.tol_ln > 0.0 && opts.tol_ln.is_finite())
        || !(opts.initial_step_ln > 0.0 && opts.initial_step_ln.is_finite())
    {
        return Err(Error::InvalidParameter {
            what: "max_evaluations >= 2, tol_ln > 0 and initial_step_ln > 0 required",
        });
    }
    base.validate()?;
    if let Objective::MinReferenceError { .. } = opts.objective
        && run.reference.is_none()
    {
        return Err(Error::NotFound {
            what: "a reference stream in the run",
        });
    }
    // Check the run once, with a clear error, before searching.
    fuse_run(run, base, &opts.fuse)?;
    let x0 = params(base, opts.params)?;
    // The first error of an evaluation ends the search with it (the point scores ∞ meanwhile).
    let first_error = core::cell::RefCell::new(None);
    let f = |x: &[f64]| match evaluate(run, &with_params(base, opts.params, x), opts) {
        Ok(v) => v,
        Err(e) => {
            first_error.borrow_mut().get_or_insert(e);
            f64::INFINITY
        }
    };
    let steps = alloc::vec![opts.initial_step_ln; x0.len()];
    let tol = crate::strut::calibration::Tolerance {
        x: opts.tol_ln,
        f_abs: -1.0, // the simplex's span alone decides
        f_rel: 0.0,
    };
    let m = crate::strut::calibration::nelder_mead(&f, &x0, &steps, tol, opts.max_evaluations);
    if let Some(e) = first_error.into_inner() {
        return Err(e);
    }
    Ok(TuneResult {
        config: with_params(base, opts.params, &m.x),
        objective: m.value,
        evaluations: m.evaluations,
        converged: m.converged,
    })
}

/// Exhaustive search over a grid of parameter values (each axis a list of values, in the order
/// of the parameters [`TuneOptions::params`] selects): the "hand tuning" baseline that
/// [`tune`] is measured against. Returns the best configuration and its objective.
///
/// # Errors
/// As [`tune`]; [`Error::LengthMismatch`] when the number of axes does not match the model.
pub fn grid_search(
    run: &Run,
    base: &FusionConfig<f64>,
    axes: &[&[f64]],
    opts: &TuneOptions,
) -> Result<TuneResult> {
    let d = params(base, opts.params)?.len();
    if axes.len() != d {
        return Err(Error::LengthMismatch {
            expected: d,
            got: axes.len(),
        });
    }
    if axes
        .iter()
        .any(|a| a.is_empty() || a.iter().any(|&v| !(v > 0.0 && v.is_finite())))
    {
        return Err(Error::InvalidParameter {
            what: "grid axes must be non-empty lists of finite values > 0",
        });
    }
    let mut idx = alloc::vec![0usize; d];
    let mut best: Option<(f64, Vec<f64>)> = None;
    let mut evals = 0;
    loop {
        let x: Vec<f64> = (0..d).map(|k| ComplexField::ln(axes[k][idx[k]])).collect();
        let v = evaluate(run, &with_params(base, opts.params, &x), opts)?;
        evals += 1;
        if best.as_ref().is_none_or(|(b, _)| v < *b) {
            best = Some((v, x));
        }
        // next index (odometer)
        let mut k = 0;
        loop {
            if k == d {
                let (objective, x) = best.unwrap_or((f64::INFINITY, params(base, opts.params)?));
                return Ok(TuneResult {
                    config: with_params(base, opts.params, &x),
                    objective,
                    evaluations: evals,
                    converged: true,
                });
            }
            idx[k] += 1;
            if idx[k] < axes[k].len() {
                break;
            }
            idx[k] = 0;
            k += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::strut::run::{AccelStream, PositionStream};
    use alloc::vec;

    /// Deterministic pseudo-noise (xorshift + Box–Muller), for the test only.
    struct Rng(u64);
    impl Rng {
        fn uniform(&mut self) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
        fn normal(&mut self) -> f64 {
            let u1 = self.uniform().max(1e-300);
            let u2 = self.uniform();
            ComplexField::sqrt(-2.0 * ComplexField::ln(u1))
                * ComplexField::cos(2.0 * core::f64::consts::PI * u2)
        }
    }

    /// Random-walk trajectory driven by white acceleration noise, measured by an accelerometer
    /// with white noise and by an encoder with white noise of σ_r: the physical model with
    /// known parameters.
    fn run(sigma_r: f64) -> Run {
        let n = 4000;
        let dt = 1e-3;
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        let (mut p, mut v) = (0.1, 0.0);
        let mut acc = Vec::with_capacity(n);
        let mut enc = Vec::with_capacity(n);
        let mut truth = Vec::with_capacity(n);
        let sigma_a = 0.05; // accelerometer white noise per sample, m/s²
        for _ in 0..n {
            let a_true = 0.5 * ComplexField::sin(p * 40.0);
            truth.push(p);
            enc.push(p + sigma_r * rng.normal());
            acc.push(a_true + sigma_a * rng.normal());
            p += v * dt + 0.5 * a_true * dt * dt;
            v += a_true * dt;
        }
        let t: Vec<u64> = (0..n as u64).map(|k| k * 1_000_000).collect();
        Run {
            strut: "s".into(),
            accel: AccelStream {
                t_ns: t.clone(),
                accel_mps2: acc,
                valid: vec![true; n],
                ..Default::default()
            },
            encoder: PositionStream {
                t_ns: t.clone(),
                position_m: enc,
                valid: vec![true; n],
                count: None,
            },
            reference: Some(PositionStream {
                t_ns: t,
                position_m: truth,
                valid: vec![true; n],
                count: None,
            }),
            ..Default::default()
        }
    }

    fn base() -> FusionConfig<f64> {
        let mut c = FusionConfig::paper();
        c.process_noise = ProcessNoise::Physical {
            accel_white_psd_m2ps3: 1e-3,
            bias_rw_psd_m2ps5: 1e-6,
        };
        c.r_encoder_m2 = 1e-8;
        c
    }

    #[test]
    fn ml_recovers_encoder_noise_and_beats_start() {
        let sigma_r = 2e-5;
        let r = run(sigma_r);
        let opts = TuneOptions::default();
        let start = evaluate(&r, &base(), &opts).unwrap();
        let res = tune(&r, &base(), &opts).unwrap();
        assert!(res.objective < start);
        let r_hat = res.config.r_encoder_m2;
        let ratio = ComplexField::sqrt(r_hat) / sigma_r;
        assert!((0.8..1.25).contains(&ratio), "σ_r ratio {ratio}");
    }

    #[test]
    fn reference_tuning_is_at_least_as_good_as_a_grid() {
        let r = run(2e-5);
        let opts = TuneOptions {
            objective: Objective::MinReferenceError { max_gap_s: 0.01 },
            ..TuneOptions::default()
        };
        let axes: [&[f64]; 3] = [
            &[1e-7, 1e-6, 1e-5, 1e-4],
            &[1e-8, 1e-6, 1e-4],
            &[1e-11, 1e-10, 1e-9, 1e-8],
        ];
        let grid = grid_search(&r, &base(), &axes, &opts).unwrap();
        let res = tune(&r, &base(), &opts).unwrap();
        assert!(
            res.objective <= grid.objective * 1.1,
            "tuned {} vs grid {}",
            res.objective,
            grid.objective
        );
        assert_eq!(grid.evaluations, 48);
    }

    #[test]
    fn bad_input() {
        let mut r = run(1e-5);
        let opts = TuneOptions {
            objective: Objective::MinReferenceError { max_gap_s: 0.01 },
            ..TuneOptions::default()
        };
        r.reference = None;
        assert!(matches!(
            tune(&r, &base(), &opts),
            Err(Error::NotFound { .. })
        ));
        let r = run(1e-5);
        let mut b = base();
        b.process_noise = ProcessNoise::Physical {
            accel_white_psd_m2ps3: 0.0,
            bias_rw_psd_m2ps5: 1e-6,
        };
        assert!(matches!(
            tune(&r, &b, &TuneOptions::default()),
            Err(Error::InvalidParameter { .. })
        ));
        assert!(matches!(
            grid_search(&r, &base(), &[&[1.0]], &TuneOptions::default()),
            Err(Error::LengthMismatch { .. })
        ));
    }
}
