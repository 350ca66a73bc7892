//! Property tests: P stays symmetric PSD under any valid sequence of predicts and updates;
//! `update_unit` equals the general `update` with H = e_i; the steady-state gain equals the
//! converged gain of the time-varying filter.

use nalgebra::{
    Matrix1, Matrix1x3, Matrix2, Matrix2x3, Matrix3, SMatrix, SymmetricEigen, Vector1, Vector2,
    Vector3,
};
use proptest::prelude::*;
use strut_kf::{kalman::KalmanFilter, models, steady_state::SteadyStateFilter};

/// Relative tolerance of the fast path against the general path.
const UNIT_REL: f64 = 1e-12;
/// Relative tolerance of K∞ against the converged time-varying gain.
const GAIN_REL: f64 = 1e-8;

fn spd3(l: &[f64], floor: f64) -> Matrix3<f64> {
    let l = Matrix3::new(l[0], 0.0, 0.0, l[1], l[2], 0.0, l[3], l[4], l[5]);
    l * l.transpose() + Matrix3::identity() * floor
}

fn assert_sym_psd(p: &Matrix3<f64>) {
    assert_eq!(*p, p.transpose(), "P not exactly symmetric");
    let eig = SymmetricEigen::new(*p).eigenvalues;
    let scale = eig.max().max(f64::MIN_POSITIVE);
    assert!(eig.min() >= -1e-12 * scale, "P not PSD: eigenvalues {eig}");
}

#[derive(Debug, Clone)]
enum Op {
    Predict(Vec<f64>, Vec<f64>),
    Update(f64, f64, Vec<f64>, Vec<f64>),
    Unit(f64, usize, f64),
    Masked(f64, f64, bool, bool),
}

fn op() -> impl Strategy<Value = Op> {
    prop_oneof![
        (
            prop::collection::vec(-1.0..1.0_f64, 9),
            prop::collection::vec(-1.0..1.0_f64, 6)
        )
            .prop_map(|(f, q)| Op::Predict(f, q)),
        (
            -10.0..10.0_f64,
            -10.0..10.0_f64,
            prop::collection::vec(-2.0..2.0_f64, 6),
            prop::collection::vec(-1.0..1.0_f64, 3)
        )
            .prop_map(|(a, b, h, r)| Op::Update(a, b, h, r)),
        (-10.0..10.0_f64, 0..3_usize, 1e-6..10.0_f64).prop_map(|(z, i, r)| Op::Unit(z, i, r)),
        (
            -10.0..10.0_f64,
            -10.0..10.0_f64,
            any::<bool>(),
            any::<bool>()
        )
            .prop_map(|(a, b, m0, m1)| Op::Masked(a, b, m0, m1)),
    ]
}

fn r2(v: &[f64]) -> Matrix2<f64> {
    let l = Matrix2::new(v[0], 0.0, v[1], v[2]);
    l * l.transpose() + Matrix2::identity() * 1e-3
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn covariance_stays_symmetric_psd(l0 in prop::collection::vec(-2.0..2.0_f64, 6), ops in prop::collection::vec(op(), 1..60)) {
        let mut kf = KalmanFilter::<f64, 3, 2>::new(Vector3::zeros(), spd3(&l0, 0.0)).unwrap();
        let mut k1 = KalmanFilter::<f64, 3, 1>::new(Vector3::zeros(), spd3(&l0, 0.0)).unwrap();
        for o in &ops {
            match o {
                Op::Predict(f, q) => {
                    let f = Matrix3::from_row_slice(f);
                    let q = spd3(q, 0.0);
                    kf.predict(&f, &q).unwrap();
                    k1.predict(&f, &q).unwrap();
                }
                Op::Update(a, b, h, r) => {
                    let h = Matrix2x3::from_row_slice(h);
                    kf.update(&Vector2::new(*a, *b), &h, &r2(r)).unwrap();
                    let h1 = Matrix1x3::new(h[(0, 0)], h[(0, 1)], h[(0, 2)]);
                    k1.update_scalar(*a, &h1, r2(r)[(0, 0)]).unwrap();
                }
                Op::Unit(z, i, r) => {
                    k1.update_unit(*z, *i, *r).unwrap();
                    let h = Matrix2x3::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
                    kf.update(&Vector2::new(*z, *z), &h, &Matrix2::new(*r, 0.0, 0.0, *r)).unwrap();
                }
                Op::Masked(a, b, m0, m1) => {
                    let h = Matrix2x3::new(1.0, 0.5, 0.0, 0.0, 1.0, -0.5);
                    kf.update_masked(&Vector2::new(*a, *b), &[*m0, *m1], &h, &Matrix2::new(0.1, 0.02, 0.02, 0.3)).unwrap();
                }
            }
            assert_sym_psd(kf.p());
            assert_sym_psd(k1.p());
        }
    }

    #[test]
    fn update_unit_equals_general_update(l0 in prop::collection::vec(-2.0..2.0_f64, 6),
                                        x0 in prop::collection::vec(-5.0..5.0_f64, 3),
                                        z in -10.0..10.0_f64, i in 0..3_usize, r in 1e-8..10.0_f64) {
        let p0 = spd3(&l0, 1e-3);
        let x0 = Vector3::from_column_slice(&x0);
        let mut a = KalmanFilter::<f64, 3, 1>::new(x0, p0).unwrap();
        let mut b = a.clone();
        let ia = a.update_unit(z, i, r).unwrap();
        let mut h = Matrix1x3::zeros();
        h[i] = 1.0;
        let ib = b.update(&Vector1::new(z), &h, &Matrix1::new(r)).unwrap();
        let scale_p = p0.amax();
        prop_assert!((a.p() - b.p()).amax() <= UNIT_REL * scale_p);
        prop_assert!((a.x() - b.x()).amax() <= UNIT_REL * (x0.amax() + z.abs()));
        prop_assert!((a.last_gain() - b.last_gain()).amax() <= UNIT_REL * b.last_gain().amax().max(1e-300));
        prop_assert!((ia.nis - ib.nis).abs() <= UNIT_REL * ib.nis.max(1e-12));
        prop_assert!((ia.log_likelihood - ib.log_likelihood).abs() <= UNIT_REL * ib.log_likelihood.abs().max(1.0));
        prop_assert!((ia.y[0] - ib.y[0]).abs() <= UNIT_REL * (ib.y[0].abs() + z.abs()));
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn steady_state_gain_is_converged_gain(log_dt in -3.0..-1.0_f64, log_q in -2.0..2.0_f64, log_r in -6.0..0.0_f64) {
        let dt = 10f64.powf(log_dt);
        let (f, q) = models::constant_acceleration(dt, 10f64.powf(log_q)).unwrap();
        let r = 10f64.powf(log_r);
        let h = Matrix1x3::new(1.0, 0.0, 0.0);
        let ss = SteadyStateFilter::new(&f, &q, &h, &Matrix1::new(r), Vector3::zeros()).unwrap();
        let mut kf = KalmanFilter::<f64, 3, 1>::new(Vector3::zeros(), Matrix3::identity()).unwrap();
        let mut prev = SMatrix::<f64, 3, 1>::zeros();
        let mut converged = false;
        for _ in 0..2_000_000 {
            kf.predict(&f, &q).unwrap();
            kf.update_unit(0.0, 0, r).unwrap();
            let k = *kf.last_gain();
            if (k - prev).amax() <= 1e-15 * k.amax() {
                converged = true;
                break;
            }
            prev = k;
        }
        prop_assert!(converged);
        let k = kf.last_gain();
        for j in 0..3 {
            let rel = (ss.gain()[j] - k[j]).abs() / k[j].abs();
            prop_assert!(rel <= GAIN_REL, "K[{}]: {} vs {} (rel {:e})", j, ss.gain()[j], k[j], rel);
        }
        // The DARE prior is the time-varying prior once converged.
        kf.predict(&f, &q).unwrap();
        let dp = (ss.p_prior() - kf.p()).amax() / kf.p().amax();
        prop_assert!(dp <= GAIN_REL, "P rel {:e}", dp);
    }
}

/// The steady-state filter's estimates equal the time-varying filter started at P∞.
#[test]
fn steady_state_step_matches_time_varying_filter_at_p_inf() {
    let dt = 1e-3;
    let f = models::paper_f(dt).unwrap();
    let q = models::paper_q(dt, 0.09).unwrap();
    let h = Matrix1x3::new(1.0, 0.0, 0.0);
    let r = 9e-12;
    let mut ss = SteadyStateFilter::new(&f, &q, &h, &Matrix1::new(r), Vector3::zeros()).unwrap();
    // A posterior covariance that predicts to P∞: run the time-varying filter from P∞'s update.
    let mut kf = KalmanFilter::<f64, 3, 1>::new(Vector3::zeros(), *ss.p_prior()).unwrap();
    kf.update_unit(0.0, 0, r).unwrap();
    let mut worst = 0.0_f64;
    for k in 0..5000 {
        let z = 1e-4 * (f64::from(k) * 0.01).sin();
        let y = ss.step(&Vector1::new(z)).unwrap();
        kf.predict(&f, &q).unwrap();
        let inn = kf.update_unit(z, 0, r).unwrap();
        worst = worst.max((ss.x() - kf.x()).amax() / kf.x().amax().max(1e-12));
        assert!((y[0] - inn.y[0]).abs() <= 1e-6 * inn.y[0].abs().max(1e-9));
    }
    assert!(worst <= 1e-6, "worst rel {worst:e}");
    let before = *ss.x();
    assert!(ss.step(&Vector1::new(f64::NAN)).is_err());
    assert_eq!(before, *ss.x());
    ss.predict_only();
    assert_eq!(*ss.x(), f * before);
}

#[test]
fn dare_rejects_bad_input_and_reports_no_convergence() {
    let (f, q) = models::constant_acceleration(1e-2, 1.0).unwrap();
    let h = Matrix1x3::new(1.0, 0.0, 0.0);
    let r = Matrix1::new(1e-4);
    assert!(strut_kf::filter::steady_state::solve_dare(&f, &q, &h, &r, 0, 1e-12).is_err());
    assert!(strut_kf::filter::steady_state::solve_dare(&f, &q, &h, &r, 10, -1.0).is_err());
    assert!(
        strut_kf::filter::steady_state::solve_dare(&f, &q, &h, &Matrix1::new(-1.0), 10, 1e-12)
            .is_err()
    );
    // Unobservable unstable mode (H sees only position, F doubles an unseen state): no solution.
    let f_bad = Matrix2::new(1.0, 0.0, 0.0, 2.0);
    let h_bad = nalgebra::Matrix1x2::new(1.0, 0.0);
    let res = strut_kf::filter::steady_state::solve_dare(
        &f_bad,
        &Matrix2::identity(),
        &h_bad,
        &Matrix1::new(1.0),
        1000,
        1e-12,
    );
    assert!(res.is_err(), "{res:?}");
}
