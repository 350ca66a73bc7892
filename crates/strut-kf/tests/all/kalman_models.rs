//! Closed-form `F` and `Q` of `models` against Van Loan's matrix exponential, and the paper's
//! eq. (8) as printed (asymmetric) against the corrected matrix (symmetric PSD).

use nalgebra::{Matrix3, SMatrix, SymmetricEigen, Vector3};
use strut_kf::{Error, kalman::KalmanFilter, models};

/// Largest accepted entrywise relative difference between closed form and Van Loan.
const VAN_LOAN_REL: f64 = 1e-12;
/// Jerk / acceleration PSD used in the comparisons (arbitrary, not 1).
const Q_PSD: f64 = 2.7;

/// Time steps from 1e-5 s to 1 s, log-spaced (21 values).
fn dts() -> impl Iterator<Item = f64> {
    (0..=20).map(|i| 10f64.powf(-5.0 + 5.0 * f64::from(i) / 20.0))
}

/// exp(C) by scaling and squaring with a 30-term Taylor series (f64).
fn expm<const K: usize>(c: &SMatrix<f64, K, K>) -> SMatrix<f64, K, K> {
    let norm = (0..K)
        .map(|j| c.column(j).iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let mut s = 0;
    while norm / f64::from(1u32 << s) > 0.5 {
        s += 1;
    }
    let a = c / f64::from(1u32 << s);
    let mut term = SMatrix::<f64, K, K>::identity();
    let mut sum = term;
    for k in 1..30 {
        term = term * a / f64::from(k);
        sum += term;
    }
    for _ in 0..s {
        sum = sum * sum;
    }
    sum
}

/// Van Loan (1978): for dx = A x dt + G dw, E[dw dwᵀ] = q dt, returns (F, Q) over `dt`.
fn van_loan<const N: usize, const K: usize>(
    a: &SMatrix<f64, N, N>,
    g: &SMatrix<f64, N, 1>,
    q: f64,
    dt: f64,
) -> (SMatrix<f64, N, N>, SMatrix<f64, N, N>) {
    assert_eq!(K, 2 * N);
    let gqg = g * g.transpose() * q;
    let mut c = SMatrix::<f64, K, K>::zeros();
    for i in 0..N {
        for j in 0..N {
            c[(i, j)] = -a[(i, j)] * dt;
            c[(i, N + j)] = gqg[(i, j)] * dt;
            c[(N + i, N + j)] = a[(j, i)] * dt;
        }
    }
    let e = expm(&c);
    let f = SMatrix::<f64, N, N>::from_fn(|i, j| e[(N + j, N + i)]); // E22ᵀ
    let e12 = SMatrix::<f64, N, N>::from_fn(|i, j| e[(i, N + j)]);
    (f, f * e12)
}

fn max_entry_rel<const N: usize>(a: &SMatrix<f64, N, N>, b: &SMatrix<f64, N, N>) -> f64 {
    a.iter()
        .zip(b.iter())
        .map(|(x, y)| {
            if *y == 0.0 {
                x.abs()
            } else {
                ((x - y) / y).abs()
            }
        })
        .fold(0.0, f64::max)
}

#[test]
fn constant_acceleration_q_equals_van_loan() {
    let a = Matrix3::new(0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0);
    let g = Vector3::new(0.0, 0.0, 1.0);
    let mut worst = 0.0_f64;
    for dt in dts() {
        let (f, q) = models::constant_acceleration(dt, Q_PSD).unwrap();
        let (fv, qv) = van_loan::<3, 6>(&a, &g, Q_PSD, dt);
        let (ef, eq) = (max_entry_rel(&f, &fv), max_entry_rel(&q, &qv));
        worst = worst.max(ef).max(eq);
        assert!(ef <= VAN_LOAN_REL, "dt {dt}: F rel {ef:e}");
        assert!(eq <= VAN_LOAN_REL, "dt {dt}: Q rel {eq:e}");
    }
    println!("constant_acceleration vs Van Loan: worst entrywise rel {worst:.2e}");
}

#[test]
fn constant_velocity_q_equals_van_loan() {
    let a = SMatrix::<f64, 2, 2>::new(0.0, 1.0, 0.0, 0.0);
    let g = SMatrix::<f64, 2, 1>::new(0.0, 1.0);
    let mut worst = 0.0_f64;
    for dt in dts() {
        let (f, q) = models::constant_velocity(dt, Q_PSD).unwrap();
        let (fv, qv) = van_loan::<2, 4>(&a, &g, Q_PSD, dt);
        let (ef, eq) = (max_entry_rel(&f, &fv), max_entry_rel(&q, &qv));
        worst = worst.max(ef).max(eq);
        assert!(ef <= VAN_LOAN_REL, "dt {dt}: F rel {ef:e}");
        assert!(eq <= VAN_LOAN_REL, "dt {dt}: Q rel {eq:e}");
    }
    println!("constant_velocity vs Van Loan: worst entrywise rel {worst:.2e}");
}

#[test]
fn paper_q_is_van_loan_with_psd_sigma_over_dt() {
    let a = Matrix3::new(0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0);
    let g = Vector3::new(0.0, 0.0, 1.0);
    let sigma = 0.3 * 0.3; // the paper's Q(0), m²/s⁴
    for dt in dts() {
        let q = models::paper_q(dt, sigma).unwrap();
        let (_, qv) = van_loan::<3, 6>(&a, &g, sigma / dt, dt);
        assert!(max_entry_rel(&q, &qv) <= VAN_LOAN_REL, "dt {dt}");
        // The printed (3,3) entry is σ itself.
        assert!((q[(2, 2)] - sigma).abs() <= 1e-15 * sigma);
        assert_eq!(
            models::paper_f(dt).unwrap(),
            models::constant_acceleration(dt, 1.0).unwrap().0
        );
    }
}

#[test]
fn discrete_forms_are_sigma2_gamma_gammat() {
    for dt in dts() {
        let s = 0.7;
        let (f3, q3) = models::constant_acceleration_discrete(dt, s).unwrap();
        let g3 = Vector3::new(dt * dt / 2.0, dt, 1.0);
        assert!(max_entry_rel(&q3, &(g3 * g3.transpose() * s * s)) <= 1e-15);
        assert_eq!(f3, models::paper_f(dt).unwrap());
        let (f2, q2) = models::constant_velocity_discrete(dt, s).unwrap();
        let g2 = SMatrix::<f64, 2, 1>::new(dt * dt / 2.0, dt);
        assert!(max_entry_rel(&q2, &(g2 * g2.transpose() * s * s)) <= 1e-15);
        assert_eq!(f2, SMatrix::<f64, 2, 2>::new(1.0, dt, 0.0, 1.0));
    }
    // filterpy Q_discrete_white_noise(dim=3, dt=0.1, var=2.0), printed by filterpy 2.0.
    let (_, q) = models::constant_acceleration_discrete(0.1_f64, 2.0_f64.sqrt()).unwrap();
    let expect = Matrix3::new(
        5e-5, 1e-3, 1e-2, //
        1e-3, 2e-2, 2e-1, //
        1e-2, 2e-1, 2.0,
    );
    assert!(max_entry_rel(&q, &expect) <= 1e-14);
}

#[test]
fn printed_paper_q_is_asymmetric_and_rejected() {
    let dt = 1e-3_f64;
    let qp = models::paper_q_printed(dt, 0.09).unwrap();
    assert_ne!(qp, qp.transpose());
    // (1,3) = t²/8, (3,1) = t²/6 (1-based, as in the paper).
    assert!((qp[(0, 2)] / qp[(2, 0)] - 0.75).abs() < 1e-12);
    let mut kf = KalmanFilter::<f64, 3, 1>::new(Vector3::zeros(), Matrix3::identity()).unwrap();
    let f = models::paper_f(dt).unwrap();
    assert_eq!(kf.predict(&f, &qp), Err(Error::NotSymmetric { what: "Q" }));
    assert_eq!(*kf.p(), Matrix3::identity());
}

#[test]
fn corrected_paper_q_is_symmetric_positive_definite() {
    for dt in dts() {
        let q = models::paper_q(dt, 0.09_f64).unwrap();
        assert_eq!(q, q.transpose());
        // Q = σ/T · T · D K D with D = diag(T², T, 1): PD exactly when the constant K is.
        let d = Matrix3::from_diagonal(&Vector3::new(1.0 / (dt * dt), 1.0 / dt, 1.0));
        let k = d * q * d / 0.09;
        let eig = SymmetricEigen::new(k).eigenvalues;
        assert!(eig.min() > 1e-4, "dt {dt}: eigenvalues {eig}");
        // And the filter accepts it, in f64 and f32.
        let mut kf = KalmanFilter::<f64, 3, 1>::new(Vector3::zeros(), Matrix3::identity()).unwrap();
        kf.predict(&models::paper_f(dt).unwrap(), &q).unwrap();
        let mut k32 =
            KalmanFilter::<f32, 3, 1>::new(Vector3::zeros(), Matrix3::identity()).unwrap();
        let dt32 = dt as f32;
        k32.predict(
            &models::paper_f(dt32).unwrap(),
            &models::paper_q(dt32, 0.09).unwrap(),
        )
        .unwrap();
    }
    // The constant matrix K = [[1/20, 1/8, 1/6], [1/8, 1/3, 1/2], [1/6, 1/2, 1]].
    let k = Matrix3::<f64>::new(
        1.0 / 20.0,
        1.0 / 8.0,
        1.0 / 6.0, //
        1.0 / 8.0,
        1.0 / 3.0,
        1.0 / 2.0, //
        1.0 / 6.0,
        1.0 / 2.0,
        1.0,
    );
    assert!(k.cholesky().is_some());
    assert!((k.determinant() - 1.0_f64 / 8640.0).abs() < 1e-15);
}
