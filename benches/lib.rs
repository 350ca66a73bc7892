//! Shared fixtures of the strut-kf benchmarks (the paper's 3-state model and inputs).
//!
//! Everything a bench needs besides the code under test: the paper's model (Sec. IV, eq. 7–9:
//! `dt = 1 ms`, [`models::paper_f`], [`models::paper_q`] with `Q(0) = 0.09 m²/s⁴`, encoder fix
//! `H = [1 0 0]`, `R = 9·10⁻¹² m²`), block-diagonal constant-acceleration models of 6 and 9
//! states, a deterministic stream of realistic encoder readings, the hand-written nalgebra
//! step that is the floor of a naive implementation, and a synthetic 30 s, 1 kHz run for the
//! offline driver. No benchmark here asserts a time.

use nalgebra::{RealField, SMatrix, SVector};
use strut_kf::filter::models;
use strut_kf::strut::run::{AccelStream, PositionStream, Run};

/// Filter step of the paper's rig, s (1 kHz).
pub const DT_S: f64 = 1e-3;
/// The paper's `Q(0)`, m²/s⁴ (σ = 0.3 m/s²).
pub const Q0_M2PS4: f64 = 0.09;
/// The paper's encoder variance `R(0) = (3 µm)²`, m².
pub const R_M2: f64 = 9e-12;
/// Length of the precomputed measurement stream (a power of two, indexed with a mask).
pub const Z_LEN: usize = 4096;

/// `f64` constant in the scalar type of the filter.
#[inline]
pub fn c<T: RealField + Copy>(v: f64) -> T {
    nalgebra::convert(v)
}

/// The paper's model: `(F, Q, H, R)` for `dt = 1 ms`.
///
/// # Panics
/// Never for these constants (the model functions only reject bad `dt`/noise).
#[allow(non_snake_case)]
pub fn paper_model<T: RealField + Copy>()
-> (SMatrix<T, 3, 3>, SMatrix<T, 3, 3>, SMatrix<T, 1, 3>, T) {
    let F = models::paper_f(c(DT_S)).expect("valid dt");
    let Q = models::paper_q(c(DT_S), c(Q0_M2PS4)).expect("valid noise");
    let H = SMatrix::<T, 1, 3>::new(T::one(), T::zero(), T::zero());
    (F, Q, H, c(R_M2))
}

/// The paper's initial covariance read in SI (`diag(1e-6 m², 4e-5 m²/s², 3e-4 m²/s⁴)`).
pub fn paper_p0<T: RealField + Copy>() -> SMatrix<T, 3, 3> {
    SMatrix::from_diagonal(&SVector::<T, 3>::new(c(1e-6), c(4e-5), c(3e-4)))
}

/// `A` axes of the paper's constant-acceleration model side by side (`N = 3 A` states,
/// block-diagonal `F` and `Q`): a multi-axis machine. Encoder fixes go round-robin to the
/// axes' positions (indices `0, 3, 6, …`).
///
/// # Panics
/// When `N` is not a multiple of 3.
#[allow(non_snake_case)]
pub fn multi_axis_model<T: RealField + Copy, const N: usize>()
-> (SMatrix<T, N, N>, SMatrix<T, N, N>) {
    assert!(N.is_multiple_of(3), "N must be 3 × axes");
    let (f3, q3, _, _) = paper_model::<T>();
    let mut F = SMatrix::<T, N, N>::zeros();
    let mut Q = SMatrix::<T, N, N>::zeros();
    for a in 0..N / 3 {
        for i in 0..3 {
            for j in 0..3 {
                F[(3 * a + i, 3 * a + j)] = f3[(i, j)];
                Q[(3 * a + i, 3 * a + j)] = q3[(i, j)];
            }
        }
    }
    (F, Q)
}

/// Initial covariance of [`multi_axis_model`]: [`paper_p0`] on every axis.
pub fn multi_axis_p0<T: RealField + Copy, const N: usize>() -> SMatrix<T, N, N> {
    let p3 = paper_p0::<T>();
    SMatrix::from_fn(|i, j| {
        if i / 3 == j / 3 {
            p3[(i % 3, j % 3)]
        } else {
            T::zero()
        }
    })
}

/// A uniform draw in `[-1, 1)` from a 64-bit LCG (Knuth's MMIX constants): deterministic,
/// dependency-free noise for the inputs.
#[inline]
pub fn lcg_uniform(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6_364_136_223_846_793_005)
        .wrapping_add(1_442_695_040_888_963_407);
    ((*state >> 11) as f64 / (1u64 << 53) as f64).mul_add(2.0, -1.0)
}

/// Encoder readings of a strut oscillating ±0.5 mm at 2 Hz, quantised to the encoder's 3.33 µm
/// step, as position errors `z` (m) around the filter's state: a new value every step, so no
/// bench can hoist the measurement out of its loop.
pub fn z_stream<T: RealField + Copy>() -> [T; Z_LEN] {
    let step = 5e-3 / 1500.0;
    let mut out = [T::zero(); Z_LEN];
    for (k, v) in out.iter_mut().enumerate() {
        let t = k as f64 * DT_S;
        let p = 5e-4 * (2.0 * core::f64::consts::PI * 2.0 * t).sin();
        *v = c((p / step).round() * step);
    }
    out
}

/// The hand-written nalgebra `SMatrix` step of the paper's model (predict, then the textbook
/// update `P ← (I − K H) P` with `K = P Hᵀ / S`): the floor of a naive implementation, no
/// checks, no Joseph form, no symmetry kept.
#[derive(Debug, Clone)]
pub struct NaiveKf<T: RealField + Copy> {
    /// State estimate.
    pub x: SVector<T, 3>,
    /// State covariance.
    pub p: SMatrix<T, 3, 3>,
}

impl<T: RealField + Copy> NaiveKf<T> {
    /// Predict with `(F, Q)`, then update with the scalar `z`, `H`, `R`.
    #[allow(non_snake_case)]
    #[inline]
    pub fn step(
        &mut self,
        F: &SMatrix<T, 3, 3>,
        Q: &SMatrix<T, 3, 3>,
        H: &SMatrix<T, 1, 3>,
        R: T,
        z: T,
    ) {
        self.x = F * self.x;
        self.p = F * self.p * F.transpose() + Q;
        let PHt = self.p * H.transpose();
        let s = (H * PHt)[0] + R;
        let K = PHt / s;
        let y = z - (H * self.x)[0];
        self.x += K * y;
        self.p = (SMatrix::<T, 3, 3>::identity() - K * H) * self.p;
    }
}

/// A synthetic 30 s run at 1 kHz (accelerometer and encoder at the same instants): the strut
/// moves 300 mm and back (a raised-cosine move, 6 s a cycle), the accelerometer has the
/// paper's σ = 0.3 m/s² white noise and a 20 mm/s² bias, the encoder quantises to 3.33 µm.
pub fn synthetic_run(seconds: f64, rate_hz: f64) -> Run {
    let n = (seconds * rate_hz).round() as usize;
    let dt = 1.0 / rate_hz;
    let w = 2.0 * core::f64::consts::PI / 6.0;
    let step = 5e-3 / 1500.0;
    let mut rng = 0x5eed_u64;
    let mut accel = AccelStream::default();
    let mut enc = PositionStream::default();
    for k in 0..n {
        let t = k as f64 * dt;
        let t_ns = (k as u64) * (1e9 / rate_hz).round() as u64;
        let p = 0.15 * (1.0 - (w * t).cos());
        let a = 0.15 * w * w * (w * t).cos();
        // Sum of 4 uniforms: near-Gaussian, variance 4/3; scale to σ = 0.3.
        let g: f64 =
            (0..4).map(|_| lcg_uniform(&mut rng)).sum::<f64>() * (0.3 / (4.0_f64 / 3.0).sqrt());
        accel.t_ns.push(t_ns);
        accel.accel_mps2.push(a + 0.02 + g);
        accel.valid.push(true);
        enc.t_ns.push(t_ns);
        enc.position_m.push((p / step).round() * step);
        enc.valid.push(true);
    }
    Run {
        strut: "strut".into(),
        accel,
        encoder: enc,
        ..Run::default()
    }
}

/// adskalman 0.16 (its Joseph-form `step`, nalgebra 0.33) on the paper's model, from
/// [`paper_p0`]: the anchor of the criterion bench `kalman` and of `examples/paths.rs`.
#[allow(non_snake_case, missing_debug_implementations)]
pub mod ads {
    use adskalman::{
        KalmanFilterNoControl, ObservationModel, StateAndCovariance, TransitionModelLinearNoControl,
    };
    use na33::{Matrix1, Matrix1x3, Matrix3, Matrix3x1, U1, U3, Vector1, Vector3};

    struct Motion {
        f: Matrix3<f64>,
        ft: Matrix3<f64>,
        q: Matrix3<f64>,
    }
    impl TransitionModelLinearNoControl<f64, U3> for Motion {
        fn F(&self) -> &Matrix3<f64> {
            &self.f
        }
        fn FT(&self) -> &Matrix3<f64> {
            &self.ft
        }
        fn Q(&self) -> &Matrix3<f64> {
            &self.q
        }
    }
    struct Encoder {
        h: Matrix1x3<f64>,
        ht: Matrix3x1<f64>,
        r: Matrix1<f64>,
    }
    impl ObservationModel<f64, U3, U1> for Encoder {
        fn H(&self) -> &Matrix1x3<f64> {
            &self.h
        }
        fn HT(&self) -> &Matrix3x1<f64> {
            &self.ht
        }
        fn R(&self) -> &Matrix1<f64> {
            &self.r
        }
    }

    /// The paper's filter in adskalman.
    pub struct Paper {
        motion: Motion,
        enc: Encoder,
        est: StateAndCovariance<f64, U3>,
    }

    impl Paper {
        /// The filter of [`super::paper_model`] from [`super::paper_p0`].
        pub fn new() -> Self {
            let (F, Q, H, r) = super::paper_model::<f64>();
            let f = Matrix3::from_column_slice(F.as_slice());
            let h = Matrix1x3::from_column_slice(H.as_slice());
            Self {
                motion: Motion {
                    f,
                    ft: f.transpose(),
                    q: Matrix3::from_column_slice(Q.as_slice()),
                },
                enc: Encoder {
                    h,
                    ht: h.transpose(),
                    r: Matrix1::new(r),
                },
                est: StateAndCovariance::new(
                    Vector3::zeros(),
                    Matrix3::from_column_slice(super::paper_p0::<f64>().as_slice()),
                ),
            }
        }

        /// One predict + Joseph update with the encoder reading `z` (a failed step keeps the
        /// estimate); returns the position.
        pub fn step(&mut self, z: f64) -> f64 {
            let kf = KalmanFilterNoControl::new(&self.motion, &self.enc);
            if let Ok(next) = kf.step(std::hint::black_box(&self.est), &Vector1::new(z)) {
                self.est = next;
            }
            self.est.state()[0]
        }
    }

    impl Default for Paper {
        fn default() -> Self {
            Self::new()
        }
    }
}
