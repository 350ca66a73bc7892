//! f32 at 10 kHz with R = 1e-14 m² on the constant-acceleration model, 10⁶ steps: the Joseph
//! form keeps P symmetric positive semi-definite.

use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use strut_kf::{kalman::KalmanFilter, models};

const STEPS: u32 = 1_000_000;

#[test]
fn f32_tiny_r_stays_symmetric_psd_for_a_million_steps() {
    let dt = 1e-4_f32;
    let (f, q) = models::constant_acceleration(dt, 0.09_f32 / 1e-3).unwrap(); // paper Q(0) at 1 kHz
    let r = 1e-14_f32;
    let mut kf = KalmanFilter::<f32, 3, 1>::new(
        Vector3::zeros(),
        Matrix3::from_diagonal(&Vector3::new(1e-6, 4e-5, 0.09)),
    )
    .unwrap();
    let mut worst_corr_eig = f64::INFINITY;
    for k in 0..STEPS {
        kf.predict(&f, &q).unwrap();
        let t = k as f32 * dt;
        let z = 1e-3 * (core::f32::consts::TAU * t).sin();
        kf.update_unit(z, 0, r).unwrap();
        let p = kf.p();
        assert_eq!(*p, p.transpose(), "step {k}: P not symmetric");
        for i in 0..3 {
            assert!(p[(i, i)] > 0.0, "step {k}: P[{i},{i}] = {}", p[(i, i)]);
        }
        if k % 97 == 0 || k == STEPS - 1 {
            // Scale-free PSD check on the correlation matrix, in f64.
            let pd = p.cast::<f64>();
            let d = Vector3::from_fn(|i, _| 1.0 / pd[(i, i)].sqrt());
            let c = Matrix3::from_fn(|i, j| pd[(i, j)] * d[i] * d[j]);
            let e = SymmetricEigen::new(c).eigenvalues.min();
            worst_corr_eig = worst_corr_eig.min(e);
            assert!(e > -1e-4, "step {k}: correlation eigenvalue {e}");
        }
        assert!(kf.x().iter().all(|v| v.is_finite()));
    }
    println!(
        "f32 1e6 steps: smallest correlation-matrix eigenvalue {worst_corr_eig:e}, P = {}",
        kf.p()
    );
}
