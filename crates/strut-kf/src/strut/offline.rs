//! The offline fusion driver: a whole recorded [`Run`] through [`StrutFusion`], optionally
//! followed by RTS smoothing (the project's improvement (2)), with owned outputs (`alloc`).
//!
//! The driver merges the accelerometer and encoder streams in time order. At each
//! accelerometer sample it first applies every encoder fix stamped before the sample (stopping
//! the filter at the fix's time), then the sample, then the fixes stamped exactly at the
//! sample's time, and records one [`Estimate`] — so there is one estimate per accelerometer
//! sample, with the [`flags`] and the innovation of every fix since the previous sample.
//! Encoder samples marked invalid, non-finite or rejected by the gate are counted and flagged,
//! never fatal. A known encoder latency is removed from the encoder's timestamps.
//!
//! Smoothing keeps one node (prior and posterior state and covariance, ~200 bytes) per filter
//! stop, so it holds the run in memory; the forward pass alone allocates only its outputs.

use alloc::vec::Vec;

use nalgebra::{ComplexField, SMatrix, SVector};

use crate::error::{Error, Result};
use crate::filter::smoother::rts_smooth;
use crate::strut::driver::{Observer, Output, RunDriver};
use crate::strut::fusion::{
    Estimate, FixOutcome, FusionConfig, FusionCounters, STATES, StrutFusion, flags, model,
};
use crate::strut::run::Run;

/// Options of [`fuse_run`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FuseOptions {
    /// Run the RTS smoother after the forward pass.
    pub smooth: bool,
    /// Encoder latency (s): a fix stamped `t` measured the strut at `t − latency`.
    pub encoder_latency_s: f64,
}

impl Default for FuseOptions {
    fn default() -> Self {
        Self {
            smooth: false,
            encoder_latency_s: 0.0,
        }
    }
}

/// The result of [`fuse_run`].
#[derive(Debug, Clone, PartialEq)]
pub struct FusedRun {
    /// One forward (filtered) estimate per accelerometer sample.
    pub estimates: Vec<Estimate<f64>>,
    /// The last accepted encoder fix since the previous estimate, if any.
    pub fixes: Vec<Option<FixOutcome<f64>>>,
    /// RTS-smoothed estimates at the same times, when smoothing was asked for.
    pub smoothed: Option<Vec<Estimate<f64>>>,
    /// What the filter saw.
    pub counters: FusionCounters,
    /// Sum of the log-likelihoods of the accepted fixes' prior innovations.
    pub log_likelihood: f64,
    /// Mean NIS of the accepted fixes (≈ 1 for a consistent filter); NaN without fixes.
    pub mean_nis: f64,
}

struct Node {
    t_ns: u64,
    x_prior: SVector<f64, STATES>,
    p_prior: SMatrix<f64, STATES, STATES>,
    x_post: SVector<f64, STATES>,
    p_post: SMatrix<f64, STATES, STATES>,
}

/// Records one node per filter stop (prior) and its posterior after fixes, for RTS; records
/// nothing when disabled (a forward pass only).
struct NodeRecorder(Vec<Node>, bool);

impl Observer<f64> for NodeRecorder {
    fn stopped(&mut self, f: &StrutFusion<f64>) {
        if !self.1 {
            return;
        }
        let (x, p) = (*f.state(), *f.covariance());
        let t_ns = f.time_ns().unwrap_or(0);
        // The measurement form updated on the accelerometer sample: its prior is the node's.
        let (x_prior, p_prior) = match f.accel_prior() {
            Some((t, xp, pp)) if *t == t_ns => (*xp, *pp),
            _ => (x, p),
        };
        self.0.push(Node {
            t_ns,
            x_prior,
            p_prior,
            x_post: x,
            p_post: p,
        });
    }
    fn updated(&mut self, f: &StrutFusion<f64>) {
        if !self.1 {
            return;
        }
        let (x, p) = (*f.state(), *f.covariance());
        let t = f.time_ns().unwrap_or(0);
        match self.0.last_mut() {
            Some(last) if last.t_ns == t => {
                last.x_post = x;
                last.p_post = p;
            }
            // The initialising fix (or a delayed fix before any stop): a node of its own.
            _ => self.0.push(Node {
                t_ns: t,
                x_prior: x,
                p_prior: p,
                x_post: x,
                p_post: p,
            }),
        }
    }
}

/// Runs the fusion filter over `run` (see the module docs for the event order).
///
/// # Errors
/// The run's own inconsistencies ([`Run::validate`]), an invalid configuration, an empty
/// accelerometer stream ([`Error::TooShort`]), a run without a single valid encoder fix
/// ([`Error::NotFound`]: the filter would never be initialised), and a failing smoother.
pub fn fuse_run(run: &Run, cfg: &FusionConfig<f64>, opts: &FuseOptions) -> Result<FusedRun> {
    let latency_ns = checked(run, opts)?;
    let mut d = RunDriver::new(*cfg)?;
    let mut rec = NodeRecorder(Vec::new(), opts.smooth);
    let n = run.accel.len();
    let mut estimates = Vec::with_capacity(n);
    let mut fixes = Vec::with_capacity(n);
    let mut node_of: Vec<usize> = Vec::with_capacity(if opts.smooth { n } else { 0 });
    drive(run, &mut d, latency_ns, &mut rec, |o, nodes| {
        if let Some(o) = o {
            estimates.push(o.estimate);
            fixes.push(o.fix);
            if opts.smooth {
                node_of.push(nodes.saturating_sub(1));
            }
        }
    });
    let counters = d.counters();
    let smoothed = if opts.smooth && !rec.0.is_empty() {
        Some(smooth(cfg, &rec.0, &node_of, &estimates)?)
    } else {
        None
    };
    Ok(FusedRun {
        estimates,
        fixes,
        smoothed,
        counters,
        log_likelihood: d.log_likelihood(),
        mean_nis: d.mean_nis(),
    })
}

/// The mean NIS of the accepted fixes (NaN without any) of a forward pass of `run`, as
/// [`fuse_run`] would report it, without keeping the estimates: what a noise scale needs,
/// in the memory of one filter (a 60 s, 10 kHz window kept 600 000 estimates).
///
/// # Errors
/// As [`fuse_run`].
pub fn mean_nis_of(run: &Run, cfg: &FusionConfig<f64>, opts: &FuseOptions) -> Result<f64> {
    let latency_ns = checked(run, opts)?;
    let mut d = RunDriver::new(*cfg)?;
    let mut rec = NodeRecorder(Vec::new(), false);
    drive(run, &mut d, latency_ns, &mut rec, |_, _| {});
    Ok(d.mean_nis())
}

/// Checks what [`fuse_run`] needs of `run` and `opts`; the latency in ns.
fn checked(run: &Run, opts: &FuseOptions) -> Result<u64> {
    run.validate()?;
    if run.accel.is_empty() {
        return Err(Error::TooShort { needed: 1, got: 0 });
    }
    if !(opts.encoder_latency_s.is_finite() && opts.encoder_latency_s >= 0.0) {
        return Err(Error::InvalidParameter {
            what: "encoder_latency_s must be finite and >= 0",
        });
    }
    if !run
        .encoder
        .valid
        .iter()
        .zip(&run.encoder.position_m)
        .any(|(&v, p)| v && p.is_finite())
    {
        return Err(Error::NotFound {
            what: "a valid encoder fix in the run",
        });
    }
    Ok(ComplexField::round(opts.encoder_latency_s * 1e9) as u64)
}

/// Feeds `run` to the driver `d` in time order (each encoder fix before the accelerometer
/// sample it precedes, after one at its time), handing every output to `out` with the number
/// of nodes recorded before the call that produced it (an output belongs to those nodes), and
/// the last one at the end.
fn drive(
    run: &Run,
    d: &mut RunDriver<f64>,
    latency_ns: u64,
    rec: &mut NodeRecorder,
    mut out: impl FnMut(Option<Output<f64>>, usize),
) {
    let enc = &run.encoder;
    let enc_t = |j: usize| enc.t_ns[j].saturating_sub(latency_ns);
    let mut j = 0usize;
    for i in 0..run.accel.len() {
        let t = run.accel.t_ns[i];
        while j < enc.len() && enc_t(j) < t {
            let before = rec.0.len();
            let o = d.encoder(enc_t(j), enc.position_m[j], enc.valid[j], rec);
            out(o, before);
            j += 1;
        }
        let before = rec.0.len();
        let o = d.accel(t, run.accel.accel_mps2[i], run.accel.valid[i], rec);
        out(o, before);
        while j < enc.len() && enc_t(j) == t {
            let before = rec.0.len();
            let o = d.encoder(enc_t(j), enc.position_m[j], enc.valid[j], rec);
            out(o, before);
            j += 1;
        }
    }
    out(d.finish(), rec.0.len());
}

fn smooth(
    cfg: &FusionConfig<f64>,
    nodes: &[Node],
    node_of: &[usize],
    forward: &[Estimate<f64>],
) -> Result<Vec<Estimate<f64>>> {
    // The states the form uses: the control form leaves `a`, and a rigid drive `d`,
    // identically 0 with no variance, which RTS cannot invert, so it smooths the others.
    let compliant = cfg.compliance_s2 > 0.0;
    if cfg.jerk_psd_m2ps5 > 0.0 && compliant {
        smooth_block::<5>(cfg, nodes, node_of, forward, [0, 1, 2, 3, 4])
    } else if cfg.jerk_psd_m2ps5 > 0.0 {
        smooth_block::<4>(cfg, nodes, node_of, forward, [0, 1, 2, 4])
    } else if cfg.compliance_s2 > 0.0 {
        smooth_block::<4>(cfg, nodes, node_of, forward, [0, 1, 2, 3])
    } else {
        smooth_block::<3>(cfg, nodes, node_of, forward, [0, 1, 2])
    }
}

/// RTS over the states `idx` of the filter's (the others are constant and left as the
/// forward pass had them).
fn smooth_block<const M: usize>(
    cfg: &FusionConfig<f64>,
    nodes: &[Node],
    node_of: &[usize],
    forward: &[Estimate<f64>],
    idx: [usize; M],
) -> Result<Vec<Estimate<f64>>> {
    let m = nodes.len();
    let vec_of = |x: &SVector<f64, STATES>| SVector::<f64, M>::from_fn(|i, _| x[idx[i]]);
    let mat_of = |p: &SMatrix<f64, STATES, STATES>| {
        SMatrix::<f64, M, M>::from_fn(|i, j| p[(idx[i], idx[j])])
    };
    let mut fs = Vec::with_capacity(m);
    for w in nodes.windows(2) {
        let dt_s = (w[1].t_ns - w[0].t_ns) as f64 * 1e-9;
        fs.push(mat_of(&model(cfg, dt_s)?.0));
    }
    let xp: Vec<_> = nodes.iter().map(|n| vec_of(&n.x_prior)).collect();
    let pp: Vec<_> = nodes.iter().map(|n| mat_of(&n.p_prior)).collect();
    let xu: Vec<_> = nodes.iter().map(|n| vec_of(&n.x_post)).collect();
    let pu: Vec<_> = nodes.iter().map(|n| mat_of(&n.p_post)).collect();
    let mut xs = alloc::vec![SVector::<f64, M>::zeros(); m];
    let mut ps = alloc::vec![SMatrix::<f64, M, M>::zeros(); m];
    rts_smooth(&fs, &xp, &pp, &xu, &pu, &mut xs, &mut ps)?;
    Ok(forward
        .iter()
        .zip(node_of)
        .map(|(e, &k)| {
            if e.flags & flags::UNINITIALISED != 0 {
                return *e;
            }
            let mut x = nodes[k].x_post;
            let mut p = nodes[k].p_post;
            for (i, &si) in idx.iter().enumerate() {
                x[si] = xs[k][i];
                for (j, &sj) in idx.iter().enumerate() {
                    p[(si, sj)] = ps[k][(i, j)];
                }
            }
            Estimate::from_state(e.t_ns, &x, &p, e.flags, cfg.model_error_m)
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::strut::fusion::ProcessNoise;
    use crate::strut::run::{AccelStream, PositionStream};
    use alloc::vec;

    /// A 2 s run: 1 kHz accelerometer (exact acceleration + a constant bias), 100 Hz encoder
    /// (exact position, quantised to 1 µm), reference = truth.
    fn run() -> (Run, Vec<f64>) {
        let n = 2001;
        let t: Vec<u64> = (0..n).map(|k| k as u64 * 1_000_000).collect();
        let pos = |s: f64| 0.1 + 0.05 * (1.0 - (2.0 * s).cos());
        let acc = |s: f64| 0.05 * 4.0 * (2.0 * s).cos();
        let accel = AccelStream {
            t_ns: t.clone(),
            accel_mps2: t.iter().map(|&x| acc(x as f64 * 1e-9) + 0.02).collect(),
            valid: vec![true; n],
            ..Default::default()
        };
        let et: Vec<u64> = t.iter().copied().step_by(10).collect();
        let encoder = PositionStream {
            position_m: et
                .iter()
                .map(|&x| (pos(x as f64 * 1e-9) * 1e6).round() / 1e6)
                .collect(),
            valid: vec![true; et.len()],
            t_ns: et,
            count: None,
        };
        let truth: Vec<f64> = t.iter().map(|&x| pos(x as f64 * 1e-9)).collect();
        (
            Run {
                strut: "strut".into(),
                accel,
                encoder,
                ..Default::default()
            },
            truth,
        )
    }

    fn cfg() -> FusionConfig<f64> {
        let mut c = FusionConfig::paper();
        c.process_noise = ProcessNoise::Physical {
            accel_white_psd_m2ps3: 1e-6,
            bias_rw_psd_m2ps5: 1e-6,
        };
        c.r_encoder_m2 = 1e-12 / 12.0;
        c
    }

    #[test]
    fn the_mean_nis_without_the_estimates_is_the_fuses_bit_for_bit() {
        let (r, _) = run();
        for latency in [0.0, 2e-3] {
            let opts = FuseOptions {
                smooth: false,
                encoder_latency_s: latency,
            };
            let mut c = cfg();
            c.backlash_m = 3e-6;
            let full = fuse_run(&r, &c, &opts).unwrap();
            let nis = mean_nis_of(&r, &c, &opts).unwrap();
            assert!(nis.is_finite() && nis > 0.0);
            assert_eq!(nis.to_bits(), full.mean_nis.to_bits());
        }
        let bad = FuseOptions {
            smooth: false,
            encoder_latency_s: -1.0,
        };
        assert!(mean_nis_of(&r, &cfg(), &bad).is_err());
    }

    #[test]
    fn the_measurement_form_on_a_rigid_drive_smooths() {
        // d stays 0 with no variance there; RTS used to invert it (NotPositiveDefinite).
        let (r, truth) = run();
        let mut c = cfg();
        c.jerk_psd_m2ps5 = 10.0;
        c.compliance_s2 = 0.0;
        c.compliance_tau_s = 0.0;
        let opts = FuseOptions {
            smooth: true,
            ..Default::default()
        };
        let out = fuse_run(&r, &c, &opts).unwrap();
        let sm = out.smoothed.as_ref().unwrap();
        let worst = sm
            .iter()
            .zip(&truth)
            .skip(200)
            .map(|(e, t)| (e.position_m - t).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-4, "smoothed error {worst}");
    }

    #[test]
    fn forward_and_smoothed_track_truth_and_smoothing_helps() {
        let (r, truth) = run();
        let out = fuse_run(
            &r,
            &cfg(),
            &FuseOptions {
                smooth: true,
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(out.estimates.len(), r.accel.len());
        let sm = out.smoothed.as_ref().unwrap();
        let err = |es: &[Estimate<f64>]| {
            es.iter()
                .zip(&truth)
                .skip(200)
                .map(|(e, t)| (e.position_m - t).powi(2))
                .sum::<f64>()
                .sqrt()
        };
        let (ef, es) = (err(&out.estimates), err(sm));
        assert!(ef < 1e-4, "forward error {ef}");
        assert!(es < ef, "smoothed {es} vs forward {ef}");
        assert_eq!(out.counters.fixes, 201);
        assert_eq!(out.fixes.iter().filter(|f| f.is_some()).count(), 201);
        assert!(out.mean_nis.is_finite());
    }

    #[test]
    fn run_without_encoder_fix_is_refused_and_invalid_samples_are_flagged() {
        let (mut r, _) = run();
        r.encoder.valid.iter_mut().for_each(|v| *v = false);
        assert!(matches!(
            fuse_run(&r, &cfg(), &FuseOptions::default()),
            Err(Error::NotFound { .. })
        ));
        let (mut r, _) = run();
        r.accel.valid[500] = false;
        r.accel.accel_mps2[500] = f64::NAN;
        r.encoder.valid[30] = false;
        let out = fuse_run(&r, &cfg(), &FuseOptions::default()).unwrap();
        assert!(out.estimates[500].flags & flags::ACCEL_INVALID != 0);
        assert!(out.estimates[300].flags & flags::ENCODER_INVALID != 0);
        assert_eq!(out.counters.accel_invalid, 1);
        assert_eq!(out.counters.encoder_invalid, 1);
        assert!(out.estimates.iter().all(|e| e.position_m.is_finite()));
        // Time going backwards is refused before anything runs.
        let (mut r, _) = run();
        r.accel.t_ns.swap(10, 11);
        assert!(matches!(
            fuse_run(&r, &cfg(), &FuseOptions::default()),
            Err(Error::NonMonotonicTime { .. })
        ));
    }
}
