//! The filter harness: arbitrary operations with arbitrary floats and timestamps.
//!
//! Input layout: a 64-byte configuration block, then 17-byte operations
//! `[op: u8][time: u64 le][value: u64 le]`. The value is used raw as `f64::from_bits` (so NaN,
//! ±∞, subnormals, ±0, huge and tiny values all occur) and as `f32::from_bits` of its low half
//! for the f32 filter. The op's high bits pick how the time is read: a small step (< 2²⁰ ns), a
//! medium step (< 2³² ns), an absolute `u64` (any time, backwards included) or a repeat.
//!
//! Invariants after every operation, whatever it returned: state and `P` finite, `P`
//! symmetric, its diagonal ≥ 0 and its correlations within [−1, 1] (up to rounding), the
//! estimate's σ finite and ≥ 0; an operation that errors on time or a bad sample leaves the
//! state as it was.

use std::sync::atomic::{AtomicBool, Ordering};

use nalgebra::{RealField, SMatrix, SVector};

/// Prints every operation and the state after it (the `replay` binary sets it).
pub static TRACE: AtomicBool = AtomicBool::new(false);
use strut_kf::strut::driver::RunDriver;
use strut_kf::strut::fusion::{FusionConfig, ProcessNoise, StrutFusion};
use strut_kf::filter::kalman::{FixedModel, KalmanFilter};

fn f64_at(b: &[u8], i: usize) -> f64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[i..i + 8]);
    f64::from_bits(u64::from_le_bytes(a))
}

fn u64_at(b: &[u8], i: usize) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[i..i + 8]);
    u64::from_le_bytes(a)
}

/// A configuration from 64 bytes: the paper's, with fields replaced by raw floats where the
/// control byte says so. Configurations the filter refuses fall back to the paper's.
fn config(b: &[u8; 64]) -> FusionConfig<f64> {
    let ctl = b[0];
    let mut c = FusionConfig::<f64>::paper();
    // Magnitudes drawn as 10^(byte/8 − 16): 1e-16 … 1e16, so most configurations are usable
    // while the raw-float cases reach the validation.
    let mag = |k: usize| 10f64.powf(f64::from(b[k]) / 8.0 - 16.0);
    if ctl & 1 != 0 {
        c.process_noise = ProcessNoise::Physical {
            accel_white_psd_m2ps3: mag(1),
            bias_rw_psd_m2ps5: mag(2),
        };
    } else if ctl & 2 != 0 {
        c.process_noise = ProcessNoise::Paper { q0_m2ps4: mag(1) };
    }
    if ctl & 4 != 0 {
        c.r_encoder_m2 = mag(3);
    }
    if ctl & 8 != 0 {
        c.gate_chi2 = Some(f64::from(b[4]) / 4.0 + 0.01);
    }
    if ctl & 16 != 0 {
        c.compliance_s2 = mag(5) * 1e-8;
        c.compliance_tau_s = f64::from(b[6]) * 1e-4;
    }
    if ctl & 32 != 0 {
        c.p0_diag = [mag(7), mag(8), mag(9)];
    }
    if ctl & 64 != 0 {
        c.max_latency_s = f64::from(b[10]) * 1e-3;
        c.dropout_after_s = f64::from(b[11]) * 1e-3 + 1e-6;
        c.max_gap_s = f64::from(b[12]) * 1e-2 + 1e-3;
        c.reacquire_after = u32::from(b[13] % 8);
    }
    if ctl & 128 != 0 {
        // Raw floats anywhere: exercises `validate`.
        c.r_encoder_m2 = f64_at(b, 16);
        c.compliance_s2 = f64_at(b, 24);
        c.gate_chi2 = Some(f64_at(b, 32));
        c.p0_diag[0] = f64_at(b, 40);
    }
    if StrutFusion::new(c).is_err() {
        return FusionConfig::paper();
    }
    c
}

fn to_f32(c: &FusionConfig<f64>) -> FusionConfig<f32> {
    let f = |v: f64| v as f32;
    FusionConfig {
        process_noise: match c.process_noise {
            ProcessNoise::Paper { q0_m2ps4 } => ProcessNoise::Paper {
                q0_m2ps4: f(q0_m2ps4),
            },
            ProcessNoise::Physical {
                accel_white_psd_m2ps3,
                bias_rw_psd_m2ps5,
            } => ProcessNoise::Physical {
                accel_white_psd_m2ps3: f(accel_white_psd_m2ps3),
                bias_rw_psd_m2ps5: f(bias_rw_psd_m2ps5),
            },
        },
        r_encoder_m2: f(c.r_encoder_m2),
        p0_diag: c.p0_diag.map(f),
        gate_chi2: c.gate_chi2.map(f),
        dropout_after_s: f(c.dropout_after_s),
        max_latency_s: f(c.max_latency_s),
        compliance_s2: f(c.compliance_s2),
        compliance_tau_s: f(c.compliance_tau_s),
        max_gap_s: f(c.max_gap_s),
        reacquire_after: c.reacquire_after,
        model_error_m: f(c.model_error_m),
        shared_model_error_m: f(c.shared_model_error_m),
        accel_full_scale_mps2: f(c.accel_full_scale_mps2),
        jerk_psd_m2ps5: f(c.jerk_psd_m2ps5),
        backlash_m: f(c.backlash_m),
    }
}

/// Relative rounding allowance of the covariance checks.
fn tol<T: RealField + Copy>() -> T {
    T::default_epsilon() * nalgebra::convert::<f64, T>(64.0)
}

/// Checks `x` and `P` (see the module docs); `what` names the filter in a failure.
pub fn check_state<T: RealField + Copy, const N: usize>(
    x: &SVector<T, N>,
    p: &SMatrix<T, N, N>,
    what: &str,
) {
    assert!(
        x.iter().all(|v| v.is_finite()),
        "{what}: x not finite: {x:?}"
    );
    assert!(
        p.iter().all(|v| v.is_finite()),
        "{what}: P not finite: {p:?}"
    );
    let scale = p.iter().fold(T::zero(), |m, v| m.max(v.abs()));
    for i in 0..N {
        assert!(p[(i, i)] >= T::zero(), "{what}: P[{i}{i}] < 0: {p:?}");
        for j in 0..i {
            assert!(
                (p[(i, j)] - p[(j, i)]).abs() <= tol::<T>() * scale,
                "{what}: P not symmetric: {p:?}"
            );
            // |P_ij|² ≤ P_ii P_jj (+ rounding of the largest entry).
            let lhs = p[(i, j)] * p[(i, j)];
            let rhs = p[(i, i)] * p[(j, j)];
            let slack = tol::<T>() * nalgebra::convert::<f64, T>(1e6) * scale * scale;
            assert!(
                lhs <= rhs + slack || !lhs.is_finite(),
                "{what}: P not PSD (|P_{i}{j}|² > P_{i}{i}·P_{j}{j}): {p:?}"
            );
        }
    }
}

fn check_fusion<T: RealField + Copy>(f: &StrutFusion<T>, what: &str) {
    check_state(f.state(), f.covariance(), what);
    let e = f.estimate();
    for s in [
        e.sigma_position_m,
        e.sigma_velocity_mps,
        e.sigma_accel_bias_mps2,
    ] {
        assert!(s.is_finite() && s >= T::zero(), "{what}: sigma {s:?}");
    }
}

/// A fusion filter of either precision with the same operations.
trait Fusion {
    fn accel(&mut self, t: u64, v: f64) -> bool;
    fn fix(&mut self, t: u64, v: f64) -> bool;
    fn advance(&mut self, t: u64) -> bool;
    fn reset(&mut self);
    fn snapshot(&self) -> (Vec<f64>, Option<u64>);
    fn check(&self, what: &str);
}

macro_rules! impl_fusion {
    ($t:ty, $conv:expr) => {
        impl Fusion for StrutFusion<$t> {
            fn accel(&mut self, t: u64, v: f64) -> bool {
                self.step_accel(t, $conv(v)).is_ok()
            }
            fn fix(&mut self, t: u64, v: f64) -> bool {
                self.fix_encoder(t, $conv(v)).is_ok()
            }
            fn advance(&mut self, t: u64) -> bool {
                self.advance_to(t).is_ok()
            }
            fn reset(&mut self) {
                StrutFusion::reset(self).expect("reset of a valid configuration");
            }
            fn snapshot(&self) -> (Vec<f64>, Option<u64>) {
                let mut v: Vec<f64> = self.state().iter().map(|&x| f64::from(x)).collect();
                v.extend(self.covariance().iter().map(|&x| f64::from(x)));
                (v, self.time_ns())
            }
            fn check(&self, what: &str) {
                check_fusion(self, what);
            }
        }
    };
}

impl_fusion!(f64, |v: f64| v);
impl_fusion!(f32, |v: f64| f32::from_bits(v.to_bits() as u32));

fn apply(f: &mut dyn Fusion, op: u8, t: u64, v: f64, what: &str) {
    let before = f.snapshot();
    match op % 8 {
        0..=2 => {
            if !f.accel(t, v) {
                // A refused sample (time backwards, overflow) changes nothing.
                assert_eq!(
                    before,
                    f.snapshot(),
                    "{what}: refused accel changed the state"
                );
            }
        }
        3 | 4 => {
            let ok = f.fix(t, v);
            if !ok && before.1.is_some_and(|now| t < now) {
                // A delayed fix that is refused leaves the state untouched.
                assert_eq!(
                    before,
                    f.snapshot(),
                    "{what}: refused delayed fix changed the state"
                );
            }
        }
        5 | 6 => {
            if !f.advance(t) {
                assert_eq!(
                    before,
                    f.snapshot(),
                    "{what}: refused advance changed the state"
                );
            }
        }
        _ => {
            if v.to_bits() % 16 == 0 {
                f.reset();
            }
        }
    }
    if TRACE.load(Ordering::Relaxed) {
        eprintln!("{what}: op {} t {t} v {v:e} -> {:?}", op % 8, f.snapshot());
    }
    f.check(what);
}

/// The direct `KalmanFilter<f64, 2, 1>` operations on values from the ring of recent inputs.
fn kalman_op(kf: &mut KalmanFilter<f64, 2, 1>, op: u8, ring: &[f64; 8]) {
    let before = (*kf.x(), *kf.p());
    let ok = match op % 4 {
        0 => {
            let f = SMatrix::<f64, 2, 2>::new(1.0, ring[0], ring[1], 1.0);
            let q = SMatrix::<f64, 2, 2>::new(ring[2], ring[3], ring[3], ring[4]);
            kf.predict(&f, &q).is_ok()
        }
        1 => {
            let h = SMatrix::<f64, 1, 2>::new(ring[0], ring[1]);
            let r = SMatrix::<f64, 1, 1>::new(ring[2]);
            kf.update(&SVector::<f64, 1>::new(ring[3]), &h, &r).is_ok()
        }
        2 => {
            let h = SMatrix::<f64, 1, 2>::new(ring[4], ring[5]);
            let r = SMatrix::<f64, 1, 1>::new(ring[6]);
            let mask = [ring[7].to_bits() & 1 == 0];
            kf.update_masked(&SVector::<f64, 1>::new(ring[0]), &mask, &h, &r)
                .is_ok()
        }
        _ if ring[7].to_bits() & 2 == 0 => kf.update_unit(ring[1], 0, ring[2]).is_ok(),
        _ => {
            // The fast path: a model validated once, predict + unit update in one call.
            let f = SMatrix::<f64, 2, 2>::new(1.0, ring[0], 0.0, 1.0);
            let q = SMatrix::<f64, 2, 2>::new(ring[3], ring[4], ring[4], ring[5]);
            if let Ok(m) = FixedModel::new(f, q) {
                // On an update error the prediction is kept (as after predict + update_unit);
                // on a prediction error nothing changes.
                let mut predicted = kf.clone();
                let predicted_ok = predicted.predict(&f, &q).is_ok();
                let index = (ring[6].to_bits() & 1) as usize;
                if kf.step_unit(&m, ring[1], index, ring[2]).is_err() {
                    let want = if predicted_ok {
                        (*predicted.x(), *predicted.p())
                    } else {
                        before
                    };
                    assert_eq!(want, (*kf.x(), *kf.p()), "step_unit: state after an error");
                }
            }
            true // checked above
        }
    };
    if !ok {
        assert_eq!(
            before,
            (*kf.x(), *kf.p()),
            "kalman: refused call changed the state"
        );
    }
    check_state(kf.x(), kf.p(), "kalman");
}

/// Runs the operations of `data` (see the module docs).
pub fn run_ops(data: &[u8]) {
    if data.len() < 64 {
        return;
    }
    let (head, ops) = data.split_at(64);
    let head: &[u8; 64] = head.try_into().expect("64 bytes");
    let cfg = config(head);
    let mut f64f = StrutFusion::<f64>::new(cfg).expect("checked config");
    let mut f32f = match StrutFusion::<f32>::new(to_f32(&cfg)) {
        Ok(f) => f,
        Err(_) => StrutFusion::<f32>::new(FusionConfig::paper()).expect("paper config"),
    };
    let mut drv = RunDriver::<f64>::new(cfg)
        .expect("checked config")
        .with_latency_ns(u64::from(head[12]) * 100_000);
    let mut kf = KalmanFilter::<f64, 2, 1>::new(SVector::zeros(), SMatrix::<f64, 2, 2>::identity())
        .expect("identity P");
    if head[13] & 1 != 0 {
        let _ = kf.set_gate(Some(f64::from(head[14]) + 0.5));
    }
    let mut ring = [0.0f64; 8];
    let mut t = 0u64;
    for (k, rec) in ops.chunks_exact(17).enumerate() {
        let op = rec[0];
        let raw_t = u64_at(rec, 1);
        let v = f64_at(rec, 9);
        ring[k % 8] = v;
        t = match op >> 6 {
            0 => t.saturating_add(raw_t & 0xF_FFFF),
            1 => t.saturating_add(raw_t & 0xFFFF_FFFF),
            2 => raw_t,
            _ => t,
        };
        let target = (op >> 3) & 7;
        match target {
            0..=2 => apply(&mut f64f, op, t, v, "f64 fusion"),
            3 | 4 => apply(&mut f32f, op, t, v, "f32 fusion"),
            5 | 6 => {
                let valid = op & 4 == 0;
                let out = if op & 1 == 0 {
                    drv.accel(t, v, valid, &mut ())
                } else {
                    drv.encoder(t, v, valid, &mut ())
                };
                if let Some(o) = out {
                    let e = o.estimate;
                    assert!(
                        e.position_m.is_finite() && e.sigma_position_m.is_finite(),
                        "driver: non-finite output {e:?}"
                    );
                }
                check_fusion(drv.filter(), "driver");
            }
            _ => kalman_op(&mut kf, op, &ring),
        }
    }
    if let Some(o) = drv.finish() {
        assert!(o.estimate.position_m.is_finite());
    }
}
