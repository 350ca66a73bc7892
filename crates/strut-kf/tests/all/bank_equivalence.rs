//! The filter bank gives the numbers of `K` separate core `KalmanFilter`s (Joseph update) over
//! long runs, for the paper's model (unit upper-triangular `F`), a dense `F`, other sizes and
//! measured states, a control input, missing measurements and `f32`; its batch and threaded
//! drivers give the numbers of its single step bit for bit; a failing call changes nothing.

use nalgebra::{RealField, SMatrix, SVector};
use strut_kf::filter::bank::FilterBank;
use strut_kf::filter::kalman::KalmanFilter;
use strut_kf::{Error, models};

/// Largest relative difference accepted between the bank and the core in `f64`.
const TOL_F64: f64 = 1e-12;
/// The same in `f32` (the two differ by rounding order only: a few ε_f32 after the transient).
const TOL_F32: f64 = 2e-4;

fn c<T: RealField + Copy>(v: f64) -> T {
    nalgebra::convert(v)
}

/// Deterministic uniform noise in `[-1, 1)`.
fn lcg(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6_364_136_223_846_793_005)
        .wrapping_add(1_442_695_040_888_963_407);
    ((*state >> 11) as f64 / (1u64 << 53) as f64).mul_add(2.0, -1.0)
}

/// Largest difference of the bank from the filters, relative: `|Δx_i| / (|x_i| + √P_ii)` and
/// `|ΔP_ij| / √(P_ii P_jj)`.
fn worst<T: RealField + Copy, const N: usize>(
    bank: &FilterBank<T, N>,
    kfs: &[KalmanFilter<T, N, 1>],
) -> f64 {
    let f = |v: T| nalgebra::try_convert::<T, f64>(v).unwrap();
    let mut w = 0.0_f64;
    for (k, kf) in kfs.iter().enumerate() {
        let (x, p) = (bank.x(k).unwrap(), bank.p(k).unwrap());
        let (xr, pr) = (kf.x(), kf.p());
        for i in 0..N {
            let scale = f(xr[i]).abs() + f(pr[(i, i)]).sqrt();
            w = w.max((f(x[i]) - f(xr[i])).abs() / scale);
            for j in 0..N {
                let scale = (f(pr[(i, i)]) * f(pr[(j, j)])).sqrt();
                w = w.max((f(p[(i, j)]) - f(pr[(i, j)])).abs() / scale);
                assert_eq!(p[(i, j)], p[(j, i)], "P of filter {k} not symmetric");
            }
        }
    }
    w
}

/// Runs `steps` steps of a bank of `k` filters and of `k` core filters side by side and returns
/// the worst relative difference seen at any step.
#[allow(non_snake_case, clippy::too_many_arguments)]
fn compare<T: RealField + Copy, const N: usize>(
    k: usize,
    steps: usize,
    F: &SMatrix<T, N, N>,
    Q: &SMatrix<T, N, N>,
    p0: &SMatrix<T, N, N>,
    index: usize,
    control: Option<SVector<T, N>>,
    missing_every: usize,
) -> f64 {
    let mut rng = 0x5eed_u64 + k as u64;
    let x0: Vec<SVector<T, N>> = (0..k)
        .map(|_| SVector::from_fn(|_, _| c(1e-4 * lcg(&mut rng))))
        .collect();
    let mut bank = FilterBank::<T, N>::new(k, &x0, &[*p0]).unwrap();
    let mut kfs: Vec<_> = x0
        .iter()
        .map(|x| KalmanFilter::<T, N, 1>::new(*x, *p0).unwrap())
        .collect();
    let rs: Vec<T> = (0..k).map(|i| c(9e-12 * (1.0 + i as f64))).collect();
    let mut zs = vec![T::zero(); k];
    let mut us = vec![T::zero(); k];
    let mut w = 0.0_f64;
    for t in 0..steps {
        for (i, z) in zs.iter_mut().enumerate() {
            let truth = 5e-4 * (2e-3 * (t + 37 * i) as f64).sin();
            *z = if missing_every > 0 && (t + i) % missing_every == 0 {
                c(f64::NAN)
            } else {
                c(truth + 3e-6 * lcg(&mut rng))
            };
        }
        for u in &mut us {
            *u = c(0.3 * lcg(&mut rng));
        }
        if let Some(b) = control {
            bank.step_with_control(F, Q, &b, &us, index, &zs, &rs)
                .unwrap();
            for (i, kf) in kfs.iter_mut().enumerate() {
                let bm = SMatrix::<T, N, 1>::from_column_slice(b.as_slice());
                kf.predict_with_control(F, Q, &bm, &SVector::<T, 1>::new(us[i]))
                    .unwrap();
            }
        } else {
            bank.step(F, Q, index, &zs, &rs).unwrap();
            for kf in &mut kfs {
                kf.predict(F, Q).unwrap();
            }
        }
        for (i, kf) in kfs.iter_mut().enumerate() {
            if zs[i].is_finite() {
                kf.update_unit(zs[i], index, rs[i]).unwrap();
            }
        }
        if t % 97 == 0 || t + 1 == steps {
            w = w.max(worst(&bank, &kfs));
        }
    }
    assert!(bank.all_finite());
    w
}

fn paper_p0<T: RealField + Copy>() -> SMatrix<T, 3, 3> {
    SMatrix::from_diagonal(&SVector::<T, 3>::new(c(1e-6), c(4e-5), c(3e-4)))
}

#[test]
fn paper_model_matches_separate_filters_over_a_long_run() {
    let f = models::paper_f(1e-3_f64).unwrap();
    let q = models::paper_q(1e-3_f64, 0.09).unwrap();
    // 13 filters: three full blocks and a padded one; every 7th fix missing.
    let w = compare(13, 100_000, &f, &q, &paper_p0(), 0, None, 7);
    println!("paper model, 1e5 steps: worst relative difference {w:.2e}");
    assert!(w <= TOL_F64, "{w:e}");
}

#[test]
fn control_input_matches_predict_with_control() {
    let dt = 1e-4;
    let f = models::paper_f(dt).unwrap();
    let q = models::paper_q(dt, 0.09).unwrap();
    let b = SVector::<f64, 3>::new(0.5 * dt * dt, dt, 0.0);
    let w = compare(6, 50_000, &f, &q, &paper_p0(), 0, Some(b), 0);
    println!("control input: worst relative difference {w:.2e}");
    assert!(w <= TOL_F64, "{w:e}");
}

#[test]
fn dense_f_other_sizes_and_measured_states() {
    // A dense, slightly rotating 2-state F (not unit upper triangular: the general kernel).
    let f2 = SMatrix::<f64, 2, 2>::new(0.999, 1e-3, -2e-3, 0.998);
    let q2 = SMatrix::<f64, 2, 2>::new(1e-9, 2e-10, 2e-10, 4e-8);
    let p2 = SMatrix::<f64, 2, 2>::new(1e-6, 0.0, 0.0, 1e-4);
    for index in 0..2 {
        let w = compare(5, 20_000, &f2, &q2, &p2, index, None, 5);
        println!("N = 2, dense F, index {index}: {w:.2e}");
        assert!(w <= TOL_F64, "{w:e}");
    }
    // Two axes of the paper's model side by side (N = 6, unit upper triangular), fix on axis 2.
    let f3 = models::paper_f(1e-3_f64).unwrap();
    let q3 = models::paper_q(1e-3_f64, 0.09).unwrap();
    let p3 = paper_p0::<f64>();
    let mut f6 = SMatrix::<f64, 6, 6>::zeros();
    let mut q6 = SMatrix::<f64, 6, 6>::zeros();
    let mut p6 = SMatrix::<f64, 6, 6>::zeros();
    for a in 0..2 {
        for i in 0..3 {
            for j in 0..3 {
                f6[(3 * a + i, 3 * a + j)] = f3[(i, j)];
                q6[(3 * a + i, 3 * a + j)] = q3[(i, j)];
                p6[(3 * a + i, 3 * a + j)] = p3[(i, j)];
            }
        }
    }
    let w = compare(9, 20_000, &f6, &q6, &p6, 3, None, 3);
    println!("N = 6, index 3: {w:.2e}");
    assert!(w <= TOL_F64, "{w:e}");
    // N = 9, dense (a coupling entry below the diagonal), measured state 8.
    let mut f9 = SMatrix::<f64, 9, 9>::identity();
    let mut q9 = SMatrix::<f64, 9, 9>::zeros();
    let mut p9 = SMatrix::<f64, 9, 9>::zeros();
    for a in 0..3 {
        for i in 0..3 {
            for j in 0..3 {
                f9[(3 * a + i, 3 * a + j)] = f3[(i, j)];
                q9[(3 * a + i, 3 * a + j)] = q3[(i, j)];
                p9[(3 * a + i, 3 * a + j)] = p3[(i, j)];
            }
        }
    }
    f9[(8, 5)] = 1e-3;
    let w = compare(4, 10_000, &f9, &q9, &p9, 8, None, 0);
    println!("N = 9, dense F, index 8: {w:.2e}");
    assert!(w <= TOL_F64, "{w:e}");
}

#[test]
fn f32_bank_matches_f32_filters() {
    let f = models::paper_f(1e-3_f32).unwrap();
    let q = models::paper_q(1e-3_f32, 0.09).unwrap();
    let w = compare(10, 20_000, &f, &q, &paper_p0(), 0, None, 11);
    println!("f32: worst relative difference {w:.2e}");
    assert!(w <= TOL_F32, "{w:e}");
}

/// A bank of `k` filters with distinct states, and `steps` rows of measurements for it.
fn fixture(k: usize, steps: usize) -> (FilterBank<f64, 3>, Vec<f64>, Vec<f64>) {
    let mut rng = 99u64;
    let x0: Vec<_> = (0..k)
        .map(|_| SVector::<f64, 3>::from_fn(|_, _| 1e-4 * lcg(&mut rng)))
        .collect();
    let bank = FilterBank::new(k, &x0, &[paper_p0()]).unwrap();
    let zs: Vec<f64> = (0..steps * k)
        .map(|i| {
            if i % 13 == 0 {
                f64::NAN
            } else {
                1e-4 * lcg(&mut rng)
            }
        })
        .collect();
    let rs: Vec<f64> = (0..k).map(|i| 9e-12 * (1.0 + 0.1 * i as f64)).collect();
    (bank, zs, rs)
}

fn same(a: &FilterBank<f64, 3>, b: &FilterBank<f64, 3>) -> bool {
    (0..a.len()).all(|k| a.x(k) == b.x(k) && a.p(k) == b.p(k))
}

#[test]
fn drivers_agree_bit_for_bit() {
    let f = models::paper_f(1e-3_f64).unwrap();
    let q = models::paper_q(1e-3_f64, 0.09).unwrap();
    // 1030 filters: several cache groups of `run`, a padded last block, uneven thread parts.
    for k in [1usize, 6, 1030] {
        let steps = 40;
        let (bank, zs, rs) = fixture(k, steps);
        let mut a = bank.clone();
        let mut b = bank.clone();
        let mut d = bank.clone();
        let mut expect = vec![0.0; steps * k * 3];
        for (t, row) in zs.chunks_exact(k).enumerate() {
            if t % 2 == 0 {
                a.step(&f, &q, 0, row, &rs).unwrap();
            } else {
                a.predict(&f, &q).unwrap();
                a.update_unit(0, row, &rs).unwrap();
            }
            b.step(&f, &q, 0, row, &rs).unwrap();
            for j in 0..k {
                let x = a.x(j).unwrap();
                expect[(t * k + j) * 3..(t * k + j) * 3 + 3].copy_from_slice(x.as_slice());
            }
            d.step_parallel(&f, &q, 0, row, &rs, 3).unwrap();
        }
        assert!(same(&a, &b), "predict + update_unit != step (k = {k})");
        assert!(same(&a, &d), "step_parallel != step (k = {k})");
        let mut c1 = bank.clone();
        let mut out = vec![0.0; steps * k * 3];
        assert_eq!(c1.run(&f, &q, 0, &zs, &rs, &mut out).unwrap(), steps);
        assert!(same(&a, &c1), "run != step (k = {k})");
        assert_eq!(
            out.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            expect.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
        for threads in [1, 2, 5] {
            let mut c2 = bank.clone();
            let mut out2 = vec![0.0; steps * k * 3];
            c2.run_parallel(&f, &q, 0, &zs, &rs, &mut out2, threads)
                .unwrap();
            assert!(same(&a, &c2), "run_parallel({threads}) != step (k = {k})");
            assert_eq!(
                out2.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                expect.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
            );
            let mut c3 = bank.clone();
            c3.run_parallel(&f, &q, 0, &zs, &rs[..1], &mut [], threads)
                .unwrap();
            let mut c4 = bank.clone();
            c4.run(&f, &q, 0, &zs, &rs[..1], &mut []).unwrap();
            assert!(same(&c3, &c4));
        }
    }
}

#[test]
fn missing_measurement_leaves_the_prediction() {
    let f = models::paper_f(1e-3_f64).unwrap();
    let q = models::paper_q(1e-3_f64, 0.09).unwrap();
    let (mut bank, _, rs) = fixture(5, 1);
    let mut predicted = bank.clone();
    predicted.predict(&f, &q).unwrap();
    let zs = [f64::NAN, 1e-5, f64::NAN, f64::NAN, 2e-5];
    bank.step(&f, &q, 0, &zs, &rs).unwrap();
    for k in [0, 2, 3] {
        assert_eq!(bank.x(k), predicted.x(k));
        assert_eq!(bank.p(k), predicted.p(k));
    }
    assert_ne!(bank.x(1), predicted.x(1));
    // A missing measurement may come with any variance.
    let rs_nan = [f64::NAN, 9e-12, -1.0, 0.0, 9e-12];
    bank.step(&f, &q, 0, &zs, &rs_nan).unwrap();
}

#[test]
fn a_failing_call_changes_nothing() {
    let f = models::paper_f(1e-3_f64).unwrap();
    let q = models::paper_q(1e-3_f64, 0.09).unwrap();
    let (mut bank, zs, rs) = fixture(6, 2);
    let before = bank.clone();
    let row = &zs[..6];
    let mut bad_z = row.to_vec();
    bad_z[3] = f64::INFINITY;
    assert!(matches!(
        bank.step(&f, &q, 0, &bad_z, &rs),
        Err(Error::NonFinite { what: "z" })
    ));
    let mut bad_r = rs.clone();
    bad_r[1] = 0.0;
    assert!(bank.step(&f, &q, 0, &[1e-5; 6], &bad_r).is_err());
    assert!(bank.update_unit(0, row, &[-1.0]).is_err());
    assert!(matches!(
        bank.step(&f, &q, 3, row, &rs),
        Err(Error::InvalidParameter { .. })
    ));
    assert!(matches!(
        bank.step(&f, &q, 0, &zs[..5], &rs),
        Err(Error::LengthMismatch {
            expected: 6,
            got: 5
        })
    ));
    assert!(bank.step(&f, &q, 0, row, &rs[..4]).is_err());
    let mut bad_f = f;
    bad_f[(0, 1)] = f64::NAN;
    assert!(bank.predict(&bad_f, &q).is_err());
    let mut bad_q = q;
    bad_q[(0, 1)] = -bad_q[(0, 1)] * 2.0;
    assert!(bank.step(&f, &bad_q, 0, row, &rs).is_err());
    assert!(bank.run(&f, &q, 0, &zs[..7], &rs, &mut []).is_err());
    assert!(bank.run(&f, &q, 0, &zs, &rs, &mut [0.0; 5]).is_err());
    assert!(bank.run(&f, &q, 0, &bad_z, &rs, &mut []).is_err());
    assert!(
        bank.step_parallel(&f, &q, 0, row, &rs, 0).is_err(),
        "0 threads"
    );
    let b = SVector::<f64, 3>::new(5e-7, 1e-3, 0.0);
    assert!(bank.predict_with_control(&f, &q, &b, &[0.0; 5]).is_err());
    assert!(
        bank.predict_with_control(&f, &q, &b, &[0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0])
            .is_err()
    );
    assert!(same(&bank, &before));
    assert!(bank.set_state(6, SVector::zeros(), paper_p0()).is_err());
    assert!(
        bank.set_state(0, SVector::zeros(), -paper_p0::<f64>())
            .is_err()
    );
    assert!(same(&bank, &before));
    assert!(bank.x(6).is_none() && bank.p(6).is_none());
    assert!(FilterBank::<f64, 3>::new(0, &[SVector::zeros()], &[paper_p0()]).is_err());
    assert!(FilterBank::<f64, 3>::new(3, &[SVector::zeros(); 2], &[paper_p0()]).is_err());
    assert!(FilterBank::<f64, 10>::new(1, &[SVector::zeros()], &[SMatrix::identity()]).is_err());
}
