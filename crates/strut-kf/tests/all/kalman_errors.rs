//! Bad input gives a clear error and leaves the filter bit-for-bit unchanged; the gate
//! rejects an outlier and nothing else.
#![allow(clippy::float_cmp, clippy::unreadable_literal)]

use nalgebra::{Matrix1x3, Matrix2, Matrix2x3, Matrix3, SMatrix, Vector2, Vector3};
use strut_kf::{Error, kalman::KalmanFilter, models};

type Kf = KalmanFilter<f64, 3, 2>;

fn bits(kf: &Kf) -> Vec<u64> {
    kf.x()
        .iter()
        .chain(kf.p().iter())
        .map(|v| v.to_bits())
        .collect()
}

fn filter() -> Kf {
    let mut kf = Kf::new(
        Vector3::new(0.1, -0.2, 0.3),
        Matrix3::new(2.0, 0.3, 0.1, 0.3, 1.5, 0.2, 0.1, 0.2, 1.0),
    )
    .unwrap();
    let (f, q) = models::constant_acceleration(0.01, 1.0).unwrap();
    kf.predict(&f, &q).unwrap();
    kf
}

fn h() -> Matrix2x3<f64> {
    Matrix2x3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0)
}

fn r() -> Matrix2<f64> {
    Matrix2::new(0.1, 0.01, 0.01, 0.2)
}

#[test]
fn non_finite_inputs_are_rejected_and_leave_state_untouched() {
    let (f, q) = models::constant_acceleration(0.01, 1.0).unwrap();
    let z = Vector2::new(0.5, 0.1);
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut kf = filter();
        let before = bits(&kf);
        let mut fb = f;
        fb[(1, 2)] = bad;
        assert_eq!(kf.predict(&fb, &q), Err(Error::NonFinite { what: "F" }));
        let mut qb = q;
        qb[(2, 2)] = bad;
        assert_eq!(kf.predict(&f, &qb), Err(Error::NonFinite { what: "Q" }));
        let b = SMatrix::<f64, 3, 1>::new(0.0, 0.0, 1.0);
        let mut bb = b;
        bb[0] = bad;
        assert_eq!(
            kf.predict_with_control(&f, &q, &bb, &nalgebra::Vector1::new(1.0)),
            Err(Error::NonFinite { what: "B" })
        );
        assert_eq!(
            kf.predict_with_control(&f, &q, &b, &nalgebra::Vector1::new(bad)),
            Err(Error::NonFinite { what: "u" })
        );
        let mut zb = z;
        zb[1] = bad;
        assert_eq!(
            kf.update(&zb, &h(), &r()),
            Err(Error::NonFinite { what: "z" })
        );
        let mut hb = h();
        hb[(1, 1)] = bad;
        assert_eq!(
            kf.update(&z, &hb, &r()),
            Err(Error::NonFinite { what: "H" })
        );
        let mut rb = r();
        rb[(0, 1)] = bad;
        assert_eq!(
            kf.update(&z, &h(), &rb),
            Err(Error::NonFinite { what: "R" })
        );
        assert_eq!(
            kf.update_masked(&zb, &[true, true], &h(), &r()),
            Err(Error::NonFinite { what: "z" })
        );
        assert_eq!(
            kf.set_state(Vector3::new(bad, 0.0, 0.0), Matrix3::identity()),
            Err(Error::NonFinite { what: "x" })
        );
        assert_eq!(before, bits(&kf));

        let mut k1 = KalmanFilter::<f64, 3, 1>::new(Vector3::zeros(), Matrix3::identity()).unwrap();
        let before1: Vec<u64> = k1.p().iter().map(|v| v.to_bits()).collect();
        assert_eq!(
            k1.update_unit(bad, 0, 1.0),
            Err(Error::NonFinite { what: "z" })
        );
        assert_eq!(
            k1.update_unit(1.0, 0, bad),
            Err(Error::NonFinite { what: "R" })
        );
        assert_eq!(
            k1.update_scalar(bad, &Matrix1x3::new(1.0, 0.0, 0.0), 1.0),
            Err(Error::NonFinite { what: "z" })
        );
        assert_eq!(
            k1.update_scalar(1.0, &Matrix1x3::new(1.0, bad, 0.0), 1.0),
            Err(Error::NonFinite { what: "H" })
        );
        assert_eq!(
            before1,
            k1.p().iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
        assert_eq!(*k1.x(), Vector3::zeros());
    }
}

#[test]
fn non_positive_definite_noise_is_rejected() {
    let (f, q) = models::constant_acceleration(0.01, 1.0).unwrap();
    let z = Vector2::new(0.5, 0.1);
    let mut kf = filter();
    let before = bits(&kf);
    // R indefinite (eigenvalues 3 and -1), R singular, R negative.
    for rb in [
        Matrix2::new(1.0, 2.0, 2.0, 1.0),
        Matrix2::new(1.0, 1.0, 1.0, 1.0),
        -r(),
    ] {
        assert_eq!(
            kf.update(&z, &h(), &rb),
            Err(Error::NotPositiveDefinite { what: "R" })
        );
    }
    assert_eq!(
        kf.update(&z, &h(), &Matrix2::new(1.0, 0.5, 0.0, 1.0)),
        Err(Error::NotSymmetric { what: "R" })
    );
    // Q indefinite but with a non-negative diagonal; Q asymmetric.
    let mut qb = q;
    qb[(0, 2)] = 1.0;
    qb[(2, 0)] = 1.0;
    assert_eq!(
        kf.predict(&f, &qb),
        Err(Error::NotPositiveDefinite { what: "Q" })
    );
    qb[(2, 0)] = 0.0;
    assert_eq!(kf.predict(&f, &qb), Err(Error::NotSymmetric { what: "Q" }));
    assert_eq!(before, bits(&kf));
    // Scalar paths.
    let mut k1 = KalmanFilter::<f64, 3, 1>::new(Vector3::zeros(), Matrix3::identity()).unwrap();
    for rb in [0.0, -1.0] {
        assert_eq!(
            k1.update_unit(1.0, 0, rb),
            Err(Error::NotPositiveDefinite { what: "R" })
        );
    }
    assert!(matches!(
        k1.update_unit(1.0, 3, 1.0),
        Err(Error::InvalidParameter { .. })
    ));
    assert_eq!(*k1.p(), Matrix3::identity());
    // Bad initial covariance.
    assert_eq!(
        Kf::new(
            Vector3::zeros(),
            Matrix3::new(1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0)
        )
        .err(),
        Some(Error::NotPositiveDefinite { what: "P" })
    );
    assert_eq!(
        Kf::new(
            Vector3::zeros(),
            Matrix3::new(1.0, 0.5, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
        )
        .err(),
        Some(Error::NotSymmetric { what: "P" })
    );
    // A singular PSD P0 is fine.
    assert!(Kf::new(Vector3::zeros(), Matrix3::zeros()).is_ok());
}

#[test]
fn bad_time_step_is_rejected() {
    for dt in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
        assert_eq!(
            models::constant_velocity(dt, 1.0).err(),
            Some(Error::InvalidTimeStep)
        );
        assert_eq!(
            models::constant_velocity_discrete(dt, 1.0).err(),
            Some(Error::InvalidTimeStep)
        );
        assert_eq!(
            models::constant_acceleration(dt, 1.0).err(),
            Some(Error::InvalidTimeStep)
        );
        assert_eq!(
            models::constant_acceleration_discrete(dt, 1.0).err(),
            Some(Error::InvalidTimeStep)
        );
        assert_eq!(models::paper_f(dt).err(), Some(Error::InvalidTimeStep));
        assert_eq!(
            models::paper_q(dt, 0.09).err(),
            Some(Error::InvalidTimeStep)
        );
        assert_eq!(
            models::paper_q_printed(dt, 0.09).err(),
            Some(Error::InvalidTimeStep)
        );
    }
}

#[test]
fn gate_rejects_the_outlier_and_only_it() {
    let dt = 1e-3;
    let f = models::paper_f(dt).unwrap();
    let q = models::paper_q(dt, 0.09).unwrap();
    let r_m2 = 1e-8; // 0.1 mm
    let mut kf = KalmanFilter::<f64, 3, 1>::new(
        Vector3::zeros(),
        Matrix3::from_diagonal(&Vector3::new(1e-8, 1e-6, 1e-2)),
    )
    .unwrap();
    assert!(kf.set_gate(Some(-1.0)).is_err());
    assert!(kf.set_gate(Some(f64::NAN)).is_err());
    kf.set_gate(Some(25.0)).unwrap();
    let mut rejected = Vec::new();
    // Deterministic pseudo-noise of σ = 0.1 mm (uniform, |v| ≤ √3 σ < 5 σ), outlier at 500.
    let mut state = 12345_u64;
    for k in 0..2000 {
        kf.predict(&f, &q).unwrap();
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let u = (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
        let mut z = u * 2.0 * 3f64.sqrt() * 1e-4;
        if k == 500 {
            z += 5e-3; // 5 mm spike = 50 σ
        }
        let before = (*kf.x(), *kf.p());
        match kf.update_unit(z, 0, r_m2) {
            Ok(_) => {}
            Err(Error::Gated { nis }) => {
                assert!(nis > 25.0);
                assert_eq!(before, (*kf.x(), *kf.p()));
                rejected.push(k);
            }
            Err(e) => panic!("{e}"),
        }
    }
    assert_eq!(rejected, vec![500]);
    // The general path gates the same way.
    let mut kf2 =
        KalmanFilter::<f64, 3, 1>::new(Vector3::zeros(), Matrix3::identity() * 1e-8).unwrap();
    kf2.set_gate(Some(9.0)).unwrap();
    let h = Matrix1x3::new(1.0, 0.0, 0.0);
    let r = nalgebra::Matrix1::new(r_m2);
    assert!(matches!(
        kf2.update(&nalgebra::Vector1::new(1.0), &h, &r),
        Err(Error::Gated { .. })
    ));
    assert!(kf2.update(&nalgebra::Vector1::new(1e-4), &h, &r).is_ok());
    kf2.set_gate(None).unwrap();
    assert!(kf2.update(&nalgebra::Vector1::new(1.0), &h, &r).is_ok());
}

#[test]
fn masked_update_uses_only_present_dimensions() {
    let mut a = filter();
    let mut b = KalmanFilter::<f64, 3, 1>::new(*a.x(), *a.p()).unwrap();
    let z = Vector2::new(0.5, f64::NAN);
    let mut rn = r();
    rn[(1, 1)] = f64::NAN;
    rn[(0, 1)] = f64::NAN;
    rn[(1, 0)] = f64::NAN;
    let inn = a.update_masked(&z, &[true, false], &h(), &rn).unwrap();
    let h1 = Matrix1x3::new(1.0, 0.0, 0.0);
    let inn1 = b.update_scalar(0.5, &h1, r()[(0, 0)]).unwrap();
    assert!((inn.nis - inn1.nis).abs() <= 1e-14 * inn1.nis.max(1.0));
    assert!((inn.log_likelihood - inn1.log_likelihood).abs() <= 1e-12);
    assert_eq!(inn.y[1], 0.0);
    assert!((a.x() - b.x()).amax() <= 1e-14);
    assert!((a.p() - b.p()).amax() <= 1e-14);
    assert_eq!(a.last_gain().column(1).amax(), 0.0);
    // Nothing present: no change.
    let before = bits(&a);
    let inn0 = a.update_masked(&z, &[false, false], &h(), &rn).unwrap();
    assert_eq!(inn0.nis, 0.0);
    assert_eq!(before, bits(&a));
}
