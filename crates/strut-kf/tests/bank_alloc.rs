//! No heap allocation in the filter bank's per-step paths (`predict`, `predict_with_control`,
//! `update_unit`, `step`, `step_with_control`, `run`), counted by a global allocator; this test
//! crate alone needs `unsafe`.
#![allow(unsafe_code)]

use nalgebra::{Matrix3, Vector3};
use strut_kf::{bank::FilterBank, models};

mod counting;
use counting::{start_counting, stop_counting};

#[test]
fn bank_steps_do_not_allocate() {
    let dt = 1e-4;
    let f = models::paper_f(dt).unwrap();
    let q = models::paper_q(dt, 0.09).unwrap();
    let q2 = models::paper_q(2.0 * dt, 0.09).unwrap();
    let b = Vector3::new(0.5 * dt * dt, dt, 0.0);
    let p0 = Matrix3::from_diagonal(&Vector3::new(1e-6, 4e-5, 3e-4));
    let mut bank = FilterBank::<f64, 3>::new(6, &[Vector3::zeros()], &[p0]).unwrap();
    let mut zs = [0.0; 6];
    let us = [0.1, -0.2, 0.0, 0.3, 0.05, -0.1];
    let rs = [9e-12; 6];
    let zr = vec![1e-6; 6 * 20];
    let mut out = vec![0.0; 6 * 20 * 3];
    // The counter sees an allocation on this thread (else the zero below proves nothing).
    let probe = start_counting();
    std::hint::black_box(Vec::<u8>::with_capacity(8));
    assert_eq!(
        stop_counting(probe),
        1,
        "the counting allocator missed an allocation"
    );
    let before = start_counting();
    for k in 0..10_000u32 {
        for (i, z) in zs.iter_mut().enumerate() {
            *z = if (k as usize + i).is_multiple_of(9) {
                f64::NAN
            } else {
                1e-6 * f64::from(k)
            };
        }
        let qk = if k % 2 == 0 { &q } else { &q2 }; // exercises the Q validation path
        bank.step(&f, qk, 0, &zs, &[9e-12]).unwrap();
        bank.step_with_control(&f, &q, &b, &us, 0, &zs, &rs)
            .unwrap();
        bank.predict(&f, &q).unwrap();
        bank.predict_with_control(&f, &q, &b, &us).unwrap();
        bank.update_unit(0, &zs, &rs).unwrap();
        if k % 100 == 0 {
            bank.run(&f, &q, 0, &zr, &rs, &mut out).unwrap();
        }
    }
    let allocated = stop_counting(before);
    assert!(bank.all_finite());
    assert_eq!(allocated, 0, "the bank allocated on a per-step path");
}
