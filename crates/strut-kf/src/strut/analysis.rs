//! Run analysis: what a recorded run says about its sensors, before and besides fusion.
//!
//! These functions analyse real recordings as well as the twin's, so they live in the core
//! (behind `alloc`) and every front end calls the same code: the encoder's step and the sample
//! period are [`Run::encoder_step_m`] and [`Run::accel_period_s`]; this module adds
//!
//! - the accelerometer with invalid samples held ([`held_accel`]), which the integrators and
//!   the Allan deviation need;
//! - pure inertial integration (eq. 4–5, [`inertial_only`]) and the encoder alone
//!   ([`encoder_only`]), the paper's reference rows;
//! - the segments at rest ([`rest_segments`]) and the pre-correction of δa_p (eq. 3, Fig. 5,
//!   [`precorrect`]);
//! - the accuracy of estimates on their run ([`run_accuracy`]: against the reference and, on a
//!   twin's run, the truth);
//! - calibration at rest ([`calibrate_at_rest`]): the offset at rest, the Allan deviation of the
//!   longest rest segment, the physical `Q` from its noise terms with the documented fallback
//!   ([`process_noise_from_allan`]), and `R` from the encoder's step.

use alloc::vec;
use alloc::vec::Vec;
use core::ops::Range;

use crate::error::{Error, Result};
use crate::num::sqrt;
use crate::sensor::allan::{self, AdevPoint, NoiseTerms, Taus};
use crate::sensor::calibrate::{Estimate as MeanEstimate, Segment, static_mean};
use crate::sensor::integrate::{Grid, Rule, double_integrate};

use super::config::{FusionConfig, ProcessNoise};
use super::fusion::Estimate;
use super::metrics::{ErrorStats, compare_to_reference};
use super::run::{AccelStream, Run};

/// A time series of position and velocity (any method's output).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trace {
    /// Times, ns.
    pub t_ns: Vec<u64>,
    /// Position, m.
    pub position_m: Vec<f64>,
    /// Velocity, m/s.
    pub velocity_mps: Vec<f64>,
}

impl Trace {
    /// The positions and velocities of fused estimates.
    pub fn from_estimates(es: &[Estimate<f64>]) -> Self {
        Self {
            t_ns: es.iter().map(|e| e.t_ns).collect(),
            position_m: es.iter().map(|e| e.position_m).collect(),
            velocity_mps: es.iter().map(|e| e.velocity_mps).collect(),
        }
    }
}

/// The accelerometer samples of `range` with every invalid or non-finite one replaced by the
/// previous valid value (the first valid one of the range at its start), m/s². `None` when the
/// range holds no valid sample or lies outside the stream.
pub fn held_accel(accel: &AccelStream, range: Range<usize>) -> Option<Vec<f64>> {
    let xs = accel.accel_mps2.get(range.clone())?;
    let vs = accel.valid.get(range)?;
    let ok = |x: f64, v: bool| v && x.is_finite();
    let mut last = *xs.iter().zip(vs).find(|(x, v)| ok(**x, **v))?.0;
    Some(
        xs.iter()
            .zip(vs)
            .map(|(&x, &v)| {
                if ok(x, v) {
                    last = x;
                }
                last
            })
            .collect(),
    )
}

fn held_all(run: &Run) -> Result<Vec<f64>> {
    held_accel(&run.accel, 0..run.accel.len()).ok_or(Error::NotFound {
        what: "valid accelerometer sample",
    })
}

/// The first valid, finite encoder position, m.
pub fn first_encoder_position_m(run: &Run) -> Option<f64> {
    run.encoder
        .valid
        .iter()
        .zip(&run.encoder.position_m)
        .find(|(v, p)| **v && p.is_finite())
        .map(|(_, p)| *p)
}

/// Pure inertial position and velocity (eq. 4–5): trapezoidal double integration of the run's
/// accelerometer (invalid samples held) from rest at the first valid encoder position.
///
/// # Errors
/// [`Error::NotFound`] without a valid accelerometer sample or encoder position; the
/// integrator's errors (timestamps out of order).
pub fn inertial_only(run: &Run) -> Result<Trace> {
    let a = held_all(run)?;
    let p0 = first_encoder_position_m(run).ok_or(Error::NotFound {
        what: "valid encoder sample",
    })?;
    let t_s: Vec<f64> = run.accel.t_ns.iter().map(|&t| t as f64 * 1e-9).collect();
    let mut v = vec![0.0; a.len()];
    let mut p = vec![0.0; a.len()];
    double_integrate(
        &a,
        Grid::Timed(&t_s),
        0.0,
        p0,
        Rule::Trapezoid,
        &mut v,
        &mut p,
    )?;
    Ok(Trace {
        t_ns: run.accel.t_ns.clone(),
        position_m: p,
        velocity_mps: v,
    })
}

/// The encoder alone: its valid positions, velocity by central differences of valid
/// neighbours (one-sided at the ends, 0 where two stamps coincide).
pub fn encoder_only(run: &Run) -> Trace {
    let e = &run.encoder;
    let idx: Vec<usize> = (0..e.len())
        .filter(|&i| e.valid[i] && e.position_m[i].is_finite())
        .collect();
    let mut tr = Trace::default();
    for (k, &i) in idx.iter().enumerate() {
        let (a, b) = (idx[k.saturating_sub(1)], idx[(k + 1).min(idx.len() - 1)]);
        let dt = (e.t_ns[b] as f64 - e.t_ns[a] as f64) * 1e-9;
        let v = if dt > 0.0 {
            (e.position_m[b] - e.position_m[a]) / dt
        } else {
            0.0
        };
        tr.t_ns.push(e.t_ns[i]);
        tr.position_m.push(e.position_m[i]);
        tr.velocity_mps.push(v);
    }
    tr
}

/// The accuracy of a trace on its run ([`run_accuracy`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunAccuracy {
    /// Position error against the run's laser reference, m; `None` when the run has none, or
    /// nothing could be compared.
    pub position: Option<ErrorStats>,
    /// Velocity error against the run's truth (a twin's), m/s; `None` when the run has none (a
    /// real recording), or nothing could be compared.
    pub velocity: Option<ErrorStats>,
}

/// The accuracy of estimates `(t_ns, position_m, velocity_mps)` on `run`: position against the
/// laser reference (its valid samples) and velocity against the truth, each resampled by the
/// one interpolator ([`compare_to_reference`]) across gaps of at most `max_reference_gap_ns`.
/// Every front end's accuracy is this function: the fuse report, Python's `evaluate` and the
/// paper's table.
pub fn run_accuracy(
    run: &Run,
    t_ns: &[u64],
    position_m: &[f64],
    velocity_mps: &[f64],
    max_reference_gap_ns: u64,
) -> RunAccuracy {
    let position = run
        .reference
        .as_ref()
        .filter(|r| !r.is_empty())
        .and_then(|r| {
            compare_to_reference(
                t_ns,
                position_m,
                &r.t_ns,
                &r.position_m,
                Some(&r.valid),
                max_reference_gap_ns,
            )
            .ok()
        });
    let velocity = run
        .truth
        .as_ref()
        .filter(|tr| !tr.t_ns.is_empty())
        .and_then(|tr| {
            compare_to_reference(
                t_ns,
                velocity_mps,
                &tr.t_ns,
                &tr.velocity_mps,
                None,
                max_reference_gap_ns,
            )
            .ok()
        });
    RunAccuracy { position, velocity }
}

/// When a strut counts as standing still ([`rest_segments`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RestOptions {
    /// Half-width of the window around each accelerometer sample, s.
    pub window_s: f64,
    /// The most the valid encoder positions may spread within the window, m.
    pub tolerance_m: f64,
    /// The fewest accelerometer samples a segment may hold.
    pub min_samples: usize,
}

impl Default for RestOptions {
    /// Still within 1 µm for ±50 ms, at least 100 samples a segment (the pre-correction's and
    /// `strut calibrate`'s rule).
    fn default() -> Self {
        Self {
            window_s: 0.05,
            tolerance_m: 1e-6,
            min_samples: 100,
        }
    }
}

/// The accelerometer samples taken while the strut stood still: valid samples around which
/// the valid encoder positions within `±window_s` spread by at most `tolerance_m`. Returns
/// index segments of the accelerometer stream of at least `min_samples` samples, in order.
pub fn rest_segments(run: &Run, opts: &RestOptions) -> Vec<Segment> {
    let e = &run.encoder;
    let w = if opts.window_s.is_finite() && opts.window_s > 0.0 {
        (opts.window_s * 1e9) as u64
    } else {
        0
    };
    let mut segs = Vec::new();
    let mut start: Option<usize> = None;
    let mut j0 = 0usize;
    for (i, &t) in run.accel.t_ns.iter().enumerate() {
        while j0 < e.len() && e.t_ns[j0].saturating_add(w) < t {
            j0 += 1;
        }
        let (mut lo, mut hi, mut any) = (f64::INFINITY, f64::NEG_INFINITY, false);
        let mut j = j0;
        while j < e.len() && e.t_ns[j] <= t.saturating_add(w) {
            if e.valid[j] && e.position_m[j].is_finite() {
                lo = lo.min(e.position_m[j]);
                hi = hi.max(e.position_m[j]);
                any = true;
            }
            j += 1;
        }
        let still = any
            && hi - lo <= opts.tolerance_m
            && run.accel.valid[i]
            && run.accel.accel_mps2[i].is_finite();
        match (still, start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                if i - s >= opts.min_samples {
                    segs.push(Segment { start: s, end: i });
                }
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start
        && run.accel.len() - s >= opts.min_samples
    {
        segs.push(Segment {
            start: s,
            end: run.accel.len(),
        });
    }
    segs
}

const NO_REST: Error = Error::NotFound {
    what: "segment at rest (encoder still within 1 µm for ±50 ms, ≥ 100 samples): record the rig standing still",
};

/// The offset at rest, m/s²: the mean accelerometer output over `segments` (the predictable
/// error `K_sf·δa_p` of eq. 3 at nominal scale, with gravity's share), with its uncertainty.
///
/// # Errors
/// [`Error::NotFound`] without a valid sample; [`static_mean`]'s errors.
pub fn offset_at_rest(run: &Run, segments: &[Segment]) -> Result<MeanEstimate> {
    static_mean(&held_all(run)?, segments)
}

/// Pre-correction (the paper's "pre-corrected inertial data", Fig. 5): the predictable error
/// δa_p (bias, gravity and cross-axis offsets, at nominal scale) estimated as the mean output at
/// rest ([`RestOptions::default`]) and subtracted from every sample. Returns the corrected run
/// and the estimate (m/s², with its standard uncertainty).
///
/// # Errors
/// [`Error::NotFound`] when the run has no segment at rest.
pub fn precorrect(run: &Run) -> Result<(Run, MeanEstimate)> {
    let segs = rest_segments(run, &RestOptions::default());
    if segs.is_empty() {
        return Err(NO_REST);
    }
    let est = offset_at_rest(run, &segs)?;
    let mut out = run.clone();
    for x in &mut out.accel.accel_mps2 {
        *x -= est.value;
    }
    Ok((out, est))
}

/// The overlapping Allan deviation (octave τ) of a run's accelerometer and its noise terms.
#[derive(Debug, Clone, PartialEq)]
pub struct AllanSummary {
    /// The sample rate, Hz (1 / the median interval).
    pub rate_hz: f64,
    /// The samples analysed.
    pub samples: usize,
    /// The curve.
    pub points: Vec<AdevPoint>,
    /// The IEEE noise terms read off it, from its first `points_used` points: those with at
    /// least [`allan::MIN_INDEPENDENT_CLUSTERS`] independent clusters (Python's
    /// `allan_analysis` applies the same rule).
    pub terms: NoiseTerms,
    /// The points the terms were read from (a prefix of `points`).
    pub points_used: usize,
}

/// The Allan deviation of the accelerometer over `segment` (the whole run with `None`), with
/// invalid samples held.
///
/// # Errors
/// [`Error::TooShort`] with fewer than two distinct stamps; [`Error::NotFound`] without a
/// valid sample in the segment; the Allan fit's errors.
pub fn allan_of(run: &Run, segment: Option<Segment>) -> Result<AllanSummary> {
    let dt = run.accel_period_s().ok_or(Error::TooShort {
        needed: 2,
        got: run.accel.len(),
    })?;
    let rate_hz = 1.0 / dt;
    let range = segment.map_or(0..run.accel.len(), |s| s.start..s.end);
    let a = held_accel(&run.accel, range).ok_or(Error::NotFound {
        what: "valid accelerometer sample",
    })?;
    let points = allan::oadev(&a, rate_hz, Taus::Octave)?;
    let (terms, points_used) =
        allan::fit_noise_terms_min_clusters(&points, a.len(), allan::MIN_INDEPENDENT_CLUSTERS)?;
    Ok(AllanSummary {
        rate_hz,
        samples: a.len(),
        points,
        terms,
        points_used,
    })
}

/// Where the physical `Q` of [`process_noise_from_allan`] came from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NoiseSource {
    /// The Allan noise terms `N` and `K` (or `B`) ([`ProcessNoise::from_noise_terms`]).
    AllanTerms,
    /// The curve shows white noise only: `N` from it, and the bias drift bounded by the last
    /// point, `K = σ(τ_max)·√(3/τ_max)` (the drift cannot exceed it), read at `tau_s`.
    BoundedByLastPoint {
        /// τ of the last point, s.
        tau_s: f64,
    },
}

/// The physical process noise from an Allan curve and its terms: [`ProcessNoise::from_noise_terms`],
/// or, when white noise hides the bias drift over the whole record (no bias-instability or
/// rate-random-walk region), `K` bounded by the last point ([`NoiseSource::BoundedByLastPoint`]).
///
/// # Errors
/// [`ProcessNoise::from_noise_terms`]'s, when the curve has no velocity random walk either.
pub fn process_noise_from_allan(
    points: &[AdevPoint],
    terms: &NoiseTerms,
) -> Result<(ProcessNoise<f64>, NoiseSource)> {
    match ProcessNoise::from_noise_terms(terms) {
        Ok(n) => Ok((n, NoiseSource::AllanTerms)),
        Err(Error::NotFound { .. }) if terms.velocity_random_walk.is_some() => {
            let last = points.last().ok_or(Error::NotFound {
                what: "Allan deviation points",
            })?;
            let n = terms.velocity_random_walk.map_or(0.0, |t| t.value);
            let k = last.adev * sqrt(3.0 / last.tau_s);
            Ok((
                ProcessNoise::Physical {
                    accel_white_psd_m2ps3: n * n,
                    bias_rw_psd_m2ps5: k * k,
                },
                NoiseSource::BoundedByLastPoint { tau_s: last.tau_s },
            ))
        }
        Err(e) => Err(e),
    }
}

/// What [`calibrate_at_rest`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct RestCalibration {
    /// The segments at rest ([`RestOptions::default`]).
    pub segments: Vec<Segment>,
    /// The offset at rest over all of them, m/s² ([`offset_at_rest`]).
    pub offset: MeanEstimate,
    /// The Allan deviation of the longest segment.
    pub allan: AllanSummary,
    /// `Q` from it.
    pub process_noise: ProcessNoise<f64>,
    /// How `Q` was found.
    pub noise_source: NoiseSource,
    /// The encoder's step, m ([`Run::encoder_step_m`]), if any.
    pub encoder_step_m: Option<f64>,
    /// `true` when the step came from the metadata `encoder.step_m`.
    pub step_from_metadata: bool,
    /// The paper's configuration with this `Q` and `R = step²/12` (the paper's `R` without a
    /// step), validated.
    pub config: FusionConfig<f64>,
}

/// Calibration at rest (`strut calibrate`): the offset δa_p at rest, the physical `Q` from the
/// Allan deviation of the longest segment at rest, and the encoder's `R = step²/12` (the
/// variance of a uniform quantisation error).
///
/// # Errors
/// [`Error::NotFound`] without a segment at rest; the Allan analysis's errors.
pub fn calibrate_at_rest(run: &Run) -> Result<RestCalibration> {
    let segments = rest_segments(run, &RestOptions::default());
    if segments.is_empty() {
        return Err(NO_REST);
    }
    let offset = offset_at_rest(run, &segments)?;
    let longest = segments.iter().copied().max_by_key(Segment::len);
    let allan = allan_of(run, longest)?;
    let (process_noise, noise_source) =
        process_noise_from_allan(&allan.points[..allan.points_used], &allan.terms)?;
    let encoder_step_m = run.encoder_step_m();
    let step_from_metadata = run.meta("encoder.step_m").is_some();
    let mut config = FusionConfig::<f64>::paper();
    config.process_noise = process_noise;
    if let Some(s) = encoder_step_m {
        config.r_encoder_m2 = s * s / 12.0;
    }
    config.validate()?;
    Ok(RestCalibration {
        segments,
        offset,
        allan,
        process_noise,
        noise_source,
        encoder_step_m,
        step_from_metadata,
        config,
    })
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact values are the point
mod tests {
    use super::*;
    use crate::strut::run::PositionStream;

    /// 1 kHz accelerometer with `offset + noise` (a deterministic ±σ pattern) and a 100 Hz
    /// encoder that stands still for `rest_s`, then moves 1 mm/s.
    fn run(n: usize, rest_s: f64, offset: f64) -> Run {
        let t: Vec<u64> = (0..n as u64).map(|i| i * 1_000_000).collect();
        let a: Vec<f64> = (0..n)
            .map(|i| offset + if (i * 7919) % 13 < 6 { 0.01 } else { -0.01 })
            .collect();
        let et: Vec<u64> = t.iter().copied().step_by(10).collect();
        let ep: Vec<f64> = et
            .iter()
            .map(|&t| {
                let s = t as f64 * 1e-9;
                if s < rest_s {
                    0.1
                } else {
                    0.1 + 1e-3 * (s - rest_s)
                }
            })
            .collect();
        Run {
            strut: "strut".into(),
            accel: AccelStream {
                valid: vec![true; n],
                t_ns: t,
                accel_mps2: a,
                ..AccelStream::default()
            },
            encoder: PositionStream {
                valid: vec![true; et.len()],
                t_ns: et,
                position_m: ep,
                count: None,
            },
            ..Run::default()
        }
    }

    #[test]
    fn held_accel_holds_the_last_valid_sample_and_seeds_with_the_first() {
        let mut r = run(6, 1.0, 0.0);
        r.accel.accel_mps2 = vec![9.0, 1.0, f64::NAN, 3.0, 4.0, 5.0];
        r.accel.valid = vec![false, true, true, true, false, true];
        assert_eq!(
            held_accel(&r.accel, 0..6).unwrap(),
            [1.0, 1.0, 1.0, 3.0, 3.0, 5.0]
        );
        assert_eq!(held_accel(&r.accel, 4..6).unwrap(), [5.0, 5.0]);
        assert_eq!(held_accel(&r.accel, 0..1), None, "no valid sample");
        assert_eq!(held_accel(&r.accel, 5..9), None, "outside the stream");
    }

    #[test]
    fn rest_segments_end_where_the_encoder_moves() {
        let r = run(3000, 1.0, 0.02);
        let segs = rest_segments(&r, &RestOptions::default());
        assert_eq!(segs.len(), 1, "{segs:?}");
        // Still while no position within ±50 ms differs: the first moved fix is at 1.010 s
        // (10 µm), which enters the window of the sample at 0.960 s.
        assert_eq!(segs[0], Segment { start: 0, end: 960 });
        // An invalid sample splits a segment.
        let mut r2 = r.clone();
        r2.accel.valid[500] = false;
        let segs = rest_segments(&r2, &RestOptions::default());
        assert_eq!(segs.len(), 2, "{segs:?}");
        assert_eq!((segs[0].end, segs[1].start), (500, 501));
    }

    #[test]
    fn precorrect_removes_the_offset_at_rest() {
        let r = run(3000, 1.0, 0.02);
        let (pre, est) = precorrect(&r).unwrap();
        assert!((est.value - 0.02).abs() < 1e-3, "{est:?}");
        for (a, b) in pre.accel.accel_mps2.iter().zip(&r.accel.accel_mps2) {
            assert_eq!(*a, *b - est.value);
        }
    }

    #[test]
    fn a_run_that_never_stands_still_has_no_rest() {
        let r = run(3000, 0.0, 0.02);
        assert!(rest_segments(&r, &RestOptions::default()).is_empty());
        assert_eq!(precorrect(&r).unwrap_err(), NO_REST);
        assert_eq!(calibrate_at_rest(&r).unwrap_err(), NO_REST);
    }

    #[test]
    fn white_noise_only_bounds_the_drift_by_the_last_point() {
        // The ±0.01 pattern is white-like: the curve falls with slope −½ throughout, so the
        // fallback bounds K by the last point.
        let r = run(20_000, 30.0, 0.0);
        let cal = calibrate_at_rest(&r).unwrap();
        let last = &cal.allan.points[cal.allan.points_used - 1];
        match cal.noise_source {
            NoiseSource::BoundedByLastPoint { tau_s } => assert_eq!(tau_s, last.tau_s),
            NoiseSource::AllanTerms => {
                // A curve that shows a drift term is fine too, but then Q is from the terms.
                assert!(
                    cal.allan.terms.rate_random_walk.is_some()
                        || cal.allan.terms.bias_instability.is_some()
                );
            }
        }
        let ProcessNoise::Physical {
            accel_white_psd_m2ps3,
            bias_rw_psd_m2ps5,
        } = cal.process_noise
        else {
            panic!("physical Q expected");
        };
        assert!(accel_white_psd_m2ps3 > 0.0 && bias_rw_psd_m2ps5 > 0.0);
        // The encoder never moves within 20 s: no step, so the paper's R.
        assert_eq!(cal.encoder_step_m, None);
        assert_eq!(
            cal.config.r_encoder_m2,
            FusionConfig::<f64>::paper().r_encoder_m2
        );
    }

    #[test]
    fn inertial_only_starts_at_the_first_encoder_position() {
        let mut r = run(1000, 10.0, 0.0);
        r.accel.accel_mps2 = vec![2.0; 1000];
        let tr = inertial_only(&r).unwrap();
        assert_eq!(tr.position_m[0], 0.1);
        let t = 0.999;
        assert!((tr.position_m[999] - (0.1 + t * t)).abs() < 1e-9);
        assert!((tr.velocity_mps[999] - 2.0 * t).abs() < 1e-9);
        let enc = encoder_only(&r);
        assert_eq!(enc.t_ns.len(), 100);
        assert!(enc.velocity_mps.iter().all(|v| *v == 0.0));
    }
}
