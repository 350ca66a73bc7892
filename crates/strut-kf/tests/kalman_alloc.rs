//! No heap allocation in predict, update, update_unit, update_scalar, update_masked, the fast
//! `step_unit` and the steady-state step and batch (a counting global allocator; this test crate alone needs `unsafe`).
#![allow(unsafe_code)]

use nalgebra::{Matrix1, Matrix1x3, Matrix2, Matrix2x3, Matrix3, Vector1, Vector2, Vector3};
use strut_kf::{
    kalman::{FixedModel, KalmanFilter},
    models,
    steady_state::SteadyStateFilter,
};

mod counting;
use counting::{start_counting, stop_counting};

#[test]
fn hot_paths_do_not_allocate() {
    let dt = 1e-3;
    let f = models::paper_f(dt).unwrap();
    let q = models::paper_q(dt, 0.09).unwrap();
    let q2 = models::paper_q(2.0 * dt, 0.09).unwrap();
    let h = Matrix1x3::new(1.0, 0.0, 0.0);
    let r = Matrix1::new(9e-12);
    let mut kf =
        KalmanFilter::<f64, 3, 1>::new(Vector3::zeros(), Matrix3::identity() * 1e-6).unwrap();
    kf.set_gate(Some(1e6)).unwrap();
    let mut kf2 = KalmanFilter::<f64, 3, 2>::new(Vector3::zeros(), Matrix3::identity()).unwrap();
    let h2 = Matrix2x3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0);
    let r2 = Matrix2::new(1e-6, 0.0, 0.0, 1e-4);
    let mut ss = SteadyStateFilter::new(&f, &q, &h, &r, Vector3::zeros()).unwrap();
    let model = FixedModel::new(f, q).unwrap();
    let mut kf3 = kf.clone();
    let zs = [Vector1::new(1e-6); 16];
    let mut xs = [Vector3::zeros(); 16];
    // The counter sees an allocation on this thread (else the zero below proves nothing).
    let probe = start_counting();
    std::hint::black_box(Vec::<u8>::with_capacity(8));
    assert_eq!(
        stop_counting(probe),
        1,
        "the counting allocator missed an allocation"
    );
    let before = start_counting();
    let mut acc = 0.0;
    for k in 0..1000 {
        let z = 1e-6 * f64::from(k);
        let qk = if k % 2 == 0 { &q } else { &q2 }; // exercises the Q validation path
        kf.predict(&f, qk).unwrap();
        acc += kf.update_unit(z, 0, 9e-12).unwrap().nis;
        kf.predict(&f, &q).unwrap();
        acc += kf.update_scalar(z, &h, 9e-12).unwrap().nis;
        kf.predict(&f, &q).unwrap();
        acc += kf.update(&Vector1::new(z), &h, &r).unwrap().nis;
        kf2.predict_with_control(
            &f,
            &q,
            &nalgebra::Vector3::new(0.0, 0.0, 1.0),
            &Vector1::new(0.0),
        )
        .unwrap();
        acc += kf2.update(&Vector2::new(z, 0.0), &h2, &r2).unwrap().nis;
        acc += kf2
            .update_masked(&Vector2::new(z, f64::NAN), &[true, false], &h2, &r2)
            .unwrap()
            .nis;
        acc += ss.step(&Vector1::new(z)).unwrap()[0];
        ss.predict_only();
        let _ = kf.update_unit(f64::NAN, 0, 1.0); // error path too
        acc += kf3.step_unit(&model, z, 0, 9e-12).unwrap().nis;
        let _ = kf3.step_unit(&model, f64::NAN, 0, 9e-12); // its cold path
        ss.filter_into(&zs, &mut xs).unwrap();
        acc += xs[15][0];
    }
    let allocated = stop_counting(before);
    assert!(acc.is_finite());
    assert_eq!(allocated, 0, "allocations in the hot paths");
}
