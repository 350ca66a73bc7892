//! The fast path `KalmanFilter::step_unit` with a `FixedModel` against the reference path
//! `predict` + `update_unit` (Joseph form): same numbers to rounding, same errors, same state
//! after every error. And the steady-state batch `filter_into` against its per-sample `step`.

use nalgebra::{Matrix1, Matrix1x3, SMatrix, SVector, Vector1, Vector3};
use strut_kf::Error;
use strut_kf::filter::kalman::{FixedModel, KalmanFilter};
use strut_kf::filter::models;
use strut_kf::filter::steady_state::SteadyStateFilter;

fn p0() -> SMatrix<f64, 3, 3> {
    SMatrix::from_diagonal(&Vector3::new(1e-6, 4e-5, 3e-4))
}

/// Largest |a − b| relative to the largest |b| of the matrix.
fn rel<const R: usize, const C: usize>(a: &SMatrix<f64, R, C>, b: &SMatrix<f64, R, C>) -> f64 {
    let scale = b.amax().max(f64::MIN_POSITIVE);
    (a - b).amax() / scale
}

/// A deterministic encoder-like stream: a smooth move plus quantisation-sized wiggle, m.
fn z(k: u32) -> f64 {
    let t = f64::from(k) * 1e-3;
    0.1 * (1.0 - (t * 2.0).cos()) + 1e-6 * (f64::from(k) * 0.37).sin()
}

/// The worst of the scaled differences between the two paths: < 1e-12 means x within 1e-10
/// relative, P/K/s within 1e-12 relative, y within 1e-9 σ, NIS and log-likelihood within 1e-6.
fn compare_paths(f: SMatrix<f64, 3, 3>, q: SMatrix<f64, 3, 3>, index: usize, steps: u32) -> f64 {
    let model = FixedModel::new(f, q).unwrap();
    let mut fast = KalmanFilter::<f64, 3, 1>::new(Vector3::zeros(), p0()).unwrap();
    let mut slow = fast.clone();
    let mut worst = 0.0_f64;
    for k in 0..steps {
        let zk = z(k);
        let a = fast.step_unit(&model, zk, index, 9e-12).unwrap();
        slow.predict(&f, &q).unwrap();
        let b = slow.update_unit(zk, index, 9e-12).unwrap();
        // The state to rounding (its third entry, an acceleration, amplifies the rounding of
        // the innovation by its large gain); covariance, gain and s to 1e-12; the innovation
        // in units of its σ; NIS and log-likelihood absolutely (they are O(1)).
        worst = worst
            .max(rel(fast.x(), slow.x()) * 1e-2)
            .max(rel(fast.p(), slow.p()))
            .max(rel(fast.last_gain(), slow.last_gain()))
            .max((a.y - b.y[0]).abs() / b.s[(0, 0)].sqrt() * 1e-3)
            .max((a.s - b.s[(0, 0)]).abs() / b.s[(0, 0)])
            .max((a.nis - b.nis).abs() * 1e-6)
            .max((a.log_likelihood() - b.log_likelihood).abs() * 1e-6);
        assert_eq!(fast.p(), &fast.p().transpose(), "P stays exactly symmetric");
    }
    worst
}

#[test]
fn fast_path_matches_the_reference_on_the_paper_model() {
    let f = models::paper_f(1e-3).unwrap();
    let q = models::paper_q(1e-3, 0.09).unwrap();
    assert!(FixedModel::new(f, q).unwrap().is_unit_upper_triangular());
    let worst = compare_paths(f, q, 0, 100_000);
    assert!(worst < 1e-12, "scaled difference {worst:e}");
}

#[test]
fn fast_path_matches_the_reference_with_a_dense_f_and_other_indices() {
    // A dense, non-triangular F (a slightly rotated kinematic model): the general kernel.
    let mut f = models::paper_f(1e-3).unwrap();
    f[(1, 0)] = -2e-4;
    f[(2, 1)] = 1e-3;
    f[(0, 0)] = 0.9999;
    let q = models::paper_q(1e-3, 0.09).unwrap();
    let model = FixedModel::new(f, q).unwrap();
    assert!(!model.is_unit_upper_triangular());
    for index in 0..3 {
        let worst = compare_paths(f, q, index, 20_000);
        assert!(worst < 1e-12, "index {index}: scaled difference {worst:e}");
    }
}

/// A unit upper-triangular Taylor model of `N` states (`F_ij = dtʲ⁻ⁱ / (j − i)!`) with a
/// symmetric positive definite `Q`: the kernel that forms `P⁻` from `P` with precomputed
/// weights for `N ≤ 4`, the two-level one above.
fn taylor<const N: usize>(dt: f64) -> (SMatrix<f64, N, N>, SMatrix<f64, N, N>) {
    let f = SMatrix::<f64, N, N>::from_fn(|i, j| {
        if j < i {
            0.0
        } else {
            let n = (j - i) as i32;
            dt.powi(n) / (1..=n).map(f64::from).product::<f64>()
        }
    });
    let g = SVector::<f64, N>::from_fn(|i, _| dt.powi((N - i) as i32));
    let q = g * g.transpose() * 0.09 + SMatrix::<f64, N, N>::identity() * 1e-18;
    (f, q)
}

/// [`compare_paths`] for any `N` (every measured index), from `P0 = diag(1e-6 · 10ⁱ)`.
fn compare_paths_n<const N: usize>(index: usize, steps: u32) -> f64 {
    let (f, q) = taylor::<N>(1e-3);
    let model = FixedModel::new(f, q).unwrap();
    assert!(model.is_unit_upper_triangular());
    let p0 = SMatrix::<f64, N, N>::from_fn(|i, j| {
        if i == j {
            1e-6 * 10f64.powi(i as i32)
        } else {
            0.0
        }
    });
    compare_model(&f, &q, p0, index, steps, 10f64.powi(index as i32))
}

/// `step_unit` with the model `(f, q)` from `(0, p0)` against `predict` + `update_unit`, the
/// encoder-like stream scaled by `z_scale`: the worst scaled difference of `P`, the gain, `x`,
/// `s`, the NIS and the log-likelihood (as [`compare_paths`]).
fn compare_model<const N: usize>(
    f: &SMatrix<f64, N, N>,
    q: &SMatrix<f64, N, N>,
    p0: SMatrix<f64, N, N>,
    index: usize,
    steps: u32,
    z_scale: f64,
) -> f64 {
    let model = FixedModel::new(*f, *q).unwrap();
    let mut fast = KalmanFilter::<f64, N, 1>::new(SVector::zeros(), p0).unwrap();
    let mut slow = fast.clone();
    let mut worst = 0.0_f64;
    for k in 0..steps {
        let zk = z(k) * z_scale;
        let a = fast.step_unit(&model, zk, index, 9e-12).unwrap();
        slow.predict(f, q).unwrap();
        let b = slow.update_unit(zk, index, 9e-12).unwrap();
        worst = worst
            .max(rel(fast.p(), slow.p()))
            .max(rel(fast.last_gain(), slow.last_gain()))
            .max((fast.x() - slow.x()).amax() / slow.x().amax().max(1e-300) * 1e-2)
            .max((a.s - b.s[(0, 0)]).abs() / b.s[(0, 0)])
            .max((a.nis - b.nis).abs() * 1e-6)
            .max((a.log_likelihood() - b.log_likelihood).abs() * 1e-6);
        assert_eq!(fast.p(), &fast.p().transpose(), "P stays exactly symmetric");
    }
    worst
}

#[test]
fn fast_path_matches_the_reference_for_every_size_and_index() {
    // N ≤ 4: the prediction straight from P (precomputed weights); N = 5: the two-level
    // unit upper-triangular kernel. Every measured state.
    fn all<const N: usize>() {
        for index in 0..N {
            let worst = compare_paths_n::<N>(index, 5_000);
            // Measured: ≤ 1.1e-12 for N ≤ 4, 2.4e-11 for N = 5 (a fifth-order Taylor model
            // at dt = 1 ms spans 15 decades of P; the two-level kernel).
            let tol = if N <= 4 { 1e-11 } else { 1e-10 };
            assert!(
                worst < tol,
                "N {N}, index {index}: scaled difference {worst:e}"
            );
        }
    }
    all::<1>();
    all::<2>();
    all::<3>();
    all::<4>();
    all::<5>();
}

/// A block-diagonal model of `N / B` axes, each block a unit upper-triangular Taylor model of
/// `B` states with its own step (so the blocks differ), and a `Q` and `P0` that couple the
/// axes (the block kernel must not assume they are block diagonal).
fn blocks<const N: usize, const B: usize>()
-> (SMatrix<f64, N, N>, SMatrix<f64, N, N>, SMatrix<f64, N, N>) {
    let f = SMatrix::<f64, N, N>::from_fn(|i, j| {
        if i / B != j / B || j < i {
            0.0
        } else {
            let dt = 1e-3 * (1.0 + (i / B) as f64);
            let n = (j - i) as i32;
            dt.powi(n) / (1..=n).map(f64::from).product::<f64>()
        }
    });
    let g = SVector::<f64, N>::from_fn(|i, _| {
        1e-3f64.powi((B - i % B) as i32) * (1.0 + 0.1 * i as f64)
    });
    let q = g * g.transpose() * 0.09 + SMatrix::<f64, N, N>::identity() * 1e-18;
    let d = SVector::<f64, N>::from_fn(|i, _| 1e-6 * 10f64.powi((i % B) as i32));
    let p0 = SMatrix::<f64, N, N>::from_fn(|i, j| {
        if i == j {
            d[i]
        } else {
            0.3 * (d[i] * d[j]).sqrt() // correlated axes
        }
    });
    (f, q, p0)
}

/// `step_unit` on a block-diagonal model (its block kernel, `N > 4`) against `predict` +
/// `update_unit`: the same sums in the same order without the zero terms, so the same numbers.
fn compare_blocks<const N: usize, const B: usize>(index: usize, steps: u32) -> f64 {
    let (f, q, p0) = blocks::<N, B>();
    compare_model(&f, &q, p0, index, steps, 10f64.powi((index % B) as i32))
}

#[test]
fn fast_path_matches_the_reference_on_block_diagonal_models() {
    for index in 0..9 {
        let w6 = if index < 6 {
            compare_blocks::<6, 3>(index, 3_000)
        } else {
            0.0
        };
        let w9 = compare_blocks::<9, 3>(index, 3_000);
        let w8 = if index < 8 {
            compare_blocks::<8, 2>(index, 3_000)
        } else {
            0.0
        };
        // Measured: 0 (the same operations on the same values).
        for (n, w) in [(6, w6), (9, w9), (8, w8)] {
            assert!(w <= 1e-15, "N {n}, index {index}: scaled difference {w:e}");
        }
    }
}

#[test]
fn fast_path_in_f32_is_as_accurate_as_the_joseph_path() {
    // 10 kHz, r = (1 µm)²: both f32 paths against the f64 filter, position error in m.
    let f = models::paper_f(1e-4_f32).unwrap();
    let q = models::paper_q(1e-4_f32, 0.09).unwrap();
    let model = FixedModel::new(f, q).unwrap();
    let p0 = SMatrix::<f32, 3, 3>::from_diagonal(&SVector::<f32, 3>::new(1e-6, 4e-5, 3e-4));
    let mut fast = KalmanFilter::<f32, 3, 1>::new(SVector::zeros(), p0).unwrap();
    let mut slow = fast.clone();
    let f64m = models::paper_f(1e-4).unwrap();
    let q64 = models::paper_q(1e-4, 0.09).unwrap();
    let mut truth = KalmanFilter::<f64, 3, 1>::new(Vector3::zeros(), p0.cast()).unwrap();
    let (mut e_fast, mut e_slow) = (0.0_f64, 0.0_f64);
    for k in 0..200_000_u32 {
        let zk = z(k);
        fast.step_unit(&model, zk as f32, 0, 1e-12).unwrap();
        slow.predict(&f, &q).unwrap();
        slow.update_unit(zk as f32, 0, 1e-12).unwrap();
        truth
            .predict_update_unit(&f64m, &q64, f64::from(zk as f32), 0, 1e-12)
            .unwrap();
        e_fast = e_fast.max((f64::from(fast.x()[0]) - truth.x()[0]).abs());
        e_slow = e_slow.max((f64::from(slow.x()[0]) - truth.x()[0]).abs());
        for i in 0..3 {
            assert!(fast.p()[(i, i)] > 0.0, "variance {i} at step {k}");
        }
    }
    assert!(
        e_fast <= 2.0 * e_slow + 1e-8,
        "fast {e_fast:e} m, Joseph {e_slow:e} m"
    );
    assert!(e_fast < 1e-6, "f32 position error {e_fast:e} m");
}

#[test]
fn errors_and_state_afterwards_are_those_of_predict_update_unit() {
    let f = models::paper_f(1e-3).unwrap();
    let q = models::paper_q(1e-3, 0.09).unwrap();
    let model = FixedModel::new(f, q).unwrap();
    let start = KalmanFilter::<f64, 3, 1>::new(Vector3::new(1e-3, 0.0, 0.0), p0()).unwrap();
    // (z, index, r, gate): each must fail the same way on both paths.
    let cases: [(f64, usize, f64, Option<f64>); 7] = [
        (f64::NAN, 0, 9e-12, None),
        (f64::INFINITY, 0, 9e-12, None),
        (0.0, 3, 9e-12, None),
        (0.0, 0, 0.0, None),
        (0.0, 0, -1.0, None),
        (0.0, 0, f64::NAN, None),
        (1.0, 0, 9e-12, Some(9.0)), // 1 m off: gated
    ];
    for (zk, index, r, gate) in cases {
        let mut a = start.clone();
        let mut b = start.clone();
        a.set_gate(gate).unwrap();
        b.set_gate(gate).unwrap();
        let ea = a.step_unit(&model, zk, index, r).unwrap_err();
        let eb = b.predict_update_unit(&f, &q, zk, index, r).unwrap_err();
        assert_eq!(ea, eb, "z {zk}, index {index}, r {r}");
        assert_eq!((a.x(), a.p()), (b.x(), b.p()), "state after {ea:?}");
        // The prediction was kept, as after the two separate calls.
        assert_ne!(a.p(), start.p());
    }
    // A prediction that overflows changes nothing.
    let huge = KalmanFilter::<f64, 3, 1>::new(
        Vector3::zeros(),
        SMatrix::from_diagonal(&Vector3::new(1e300, 1e300, 1e300)),
    )
    .unwrap();
    let big_f = FixedModel::new(f * 1e10, q).unwrap();
    let mut a = huge.clone();
    let err = a.step_unit(&big_f, 0.0, 0, 1.0).unwrap_err();
    assert!(matches!(err, Error::NonFinite { .. }), "{err:?}");
    assert_eq!((a.x(), a.p()), (huge.x(), huge.p()));
}

#[test]
fn a_good_step_after_an_error_continues_normally() {
    let f = models::paper_f(1e-3).unwrap();
    let q = models::paper_q(1e-3, 0.09).unwrap();
    let model = FixedModel::new(f, q).unwrap();
    let mut a = KalmanFilter::<f64, 3, 1>::new(Vector3::zeros(), p0()).unwrap();
    let mut b = a.clone();
    for k in 0..1000 {
        // Every 7th fix is missing (NaN): the filter predicts through it.
        let zk = if k % 7 == 3 { f64::NAN } else { z(k) };
        let ra = a.step_unit(&model, zk, 0, 9e-12);
        let rb = b.predict_update_unit(&f, &q, zk, 0, 9e-12);
        assert_eq!(ra.is_ok(), rb.is_ok());
    }
    assert!(rel(a.x(), b.x()) < 1e-10 && rel(a.p(), b.p()) < 1e-12);
}

#[test]
fn fixed_model_refuses_bad_matrices() {
    let f = models::paper_f(1e-3).unwrap();
    let q = models::paper_q(1e-3, 0.09).unwrap();
    let mut bad_f = f;
    bad_f[(0, 2)] = f64::NAN;
    assert!(matches!(
        FixedModel::new(bad_f, q),
        Err(Error::NonFinite { .. })
    ));
    let mut asym = q;
    asym[(0, 1)] *= 2.0;
    assert!(matches!(
        FixedModel::new(f, asym),
        Err(Error::NotSymmetric { .. })
    ));
    let indefinite = SMatrix::<f64, 3, 3>::from_diagonal(&Vector3::new(1.0, -1.0, 1.0));
    assert!(matches!(
        FixedModel::new(f, indefinite),
        Err(Error::NotPositiveDefinite { .. })
    ));
    let model = FixedModel::new(f, q).unwrap();
    assert_eq!(model.f(), &f);
    assert_eq!(model.q(), &q);
}

#[test]
fn steady_state_batch_equals_the_per_sample_step() {
    let f = models::paper_f(1e-3).unwrap();
    let q = models::paper_q(1e-3, 0.09).unwrap();
    let h = Matrix1x3::new(1.0, 0.0, 0.0);
    let r = Matrix1::new(9e-12);
    let mut one = SteadyStateFilter::new(&f, &q, &h, &r, Vector3::zeros()).unwrap();
    let mut batch = one.clone();
    // An odd length: pairs and the single last sample.
    let zs: Vec<_> = (0..10_001).map(|k| Vector1::new(z(k))).collect();
    let mut xs = vec![Vector3::zeros(); zs.len()];
    batch.filter_into(&zs, &mut xs).unwrap();
    // Position to 1e-12 of the 0.2 m move; the whole state (its acceleration entry amplifies
    // rounding by the large gain) to 1e-9 relative.
    let (mut worst_p, mut worst) = (0.0_f64, 0.0_f64);
    for (zk, xk) in zs.iter().zip(&xs) {
        one.step(zk).unwrap();
        worst_p = worst_p.max((xk[0] - one.x()[0]).abs() / 0.2);
        worst = worst.max(rel(xk, one.x()));
    }
    assert!(worst_p < 1e-12, "position: relative difference {worst_p:e}");
    assert!(worst < 1e-9, "state: relative difference {worst:e}");
    assert!(rel(batch.x(), one.x()) < 1e-9);
    // Split into chunks of any length: the same estimates.
    let mut chunked = SteadyStateFilter::new(&f, &q, &h, &r, Vector3::zeros()).unwrap();
    let mut xs2 = vec![Vector3::zeros(); zs.len()];
    let mut at = 0;
    for len in [1, 2, 3, 7, 1000, 8988] {
        chunked
            .filter_into(&zs[at..at + len], &mut xs2[at..at + len])
            .unwrap();
        at += len;
    }
    assert_eq!(at, zs.len());
    for (a, b) in xs.iter().zip(&xs2) {
        assert!(rel(a, b) < 1e-9);
    }
    // Bad input: nothing written, nothing changed.
    let before = *batch.x();
    let mut bad = zs.clone();
    bad[5000] = Vector1::new(f64::NAN);
    let mut out = vec![Vector3::new(7.0, 7.0, 7.0); zs.len()];
    assert!(matches!(
        batch.filter_into(&bad, &mut out),
        Err(Error::NonFinite { .. })
    ));
    assert!(matches!(
        batch.filter_into(&zs, &mut out[..10]),
        Err(Error::LengthMismatch { .. })
    ));
    assert_eq!(batch.x(), &before);
    assert!(out.iter().all(|x| x == &Vector3::new(7.0, 7.0, 7.0)));
}
