//! Numerical soak of the streaming fusion filter (`StrutFusion`), f64 and f32, at 10 kHz.
//!
//! A synthetic strut (0.5 Hz sine of 50 mm, drawn through the filter's own discrete model so
//! the filter is exactly consistent) is measured by an accelerometer with white noise
//! (0.05 m/s² per sample) and a random-walk bias, and by an encoder at 100 Hz with white noise
//! of variance `R` (1e-12 m², and 1e-14 m² — 0.1 µm — the hard case for f32). Checked at every
//! encoder fix:
//!
//! - `P` symmetric (the largest |Pᵢⱼ − Pⱼᵢ|) and positive semi-definite (smallest eigenvalue of
//!   the correlation matrix, scale-free, in f64);
//! - NIS consistency: the mean NIS over windows of [`WINDOW`] fixes stays inside the two-sided
//!   χ² band of a consistent filter, watched by [`NisMonitor`], the divergence detector;
//! - no drift: over each window the mean position error stays within its σ/√n band (5σ), and
//!   the normalised error `e/σ` has an RMS near 1.
//!
//! `cargo test --release -p strut-kf --test soak_fusion` runs 10⁶ steps per case;
//! `cargo test --release -p strut-kf --test soak_fusion -- --ignored soak --nocapture` runs
//! 10⁸ steps per case and prints the figures recorded in `docs/reliability.md`.

use nalgebra::{Matrix3, RealField, SymmetricEigen};
use strut_kf::strut::fusion::{FusionConfig, ProcessNoise, StrutFusion};

/// Accelerometer period, ns (10 kHz).
const DT_NS: u64 = 100_000;
/// Accelerometer samples per encoder fix (100 Hz encoder).
const FIX_EVERY: u64 = 100;
/// Fixes per NIS window.
const WINDOW: usize = 1000;
/// White accelerometer noise per sample, m/s².
const ACCEL_SIGMA: f64 = 0.05;
/// Bias random-walk PSD, m²/s⁵.
const BIAS_RW_PSD: f64 = 1e-8;

/// xorshift64* and Box–Muller: a deterministic Gaussian source without dependencies.
struct Gauss {
    s: u64,
    spare: Option<f64>,
}

impl Gauss {
    fn new(seed: u64) -> Self {
        Self {
            s: seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1,
            spare: None,
        }
    }
    fn uniform(&mut self) -> f64 {
        self.s ^= self.s >> 12;
        self.s ^= self.s << 25;
        self.s ^= self.s >> 27;
        let r = self.s.wrapping_mul(0x2545_F491_4F6C_DD1D);
        ((r >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn next(&mut self) -> f64 {
        if let Some(s) = self.spare.take() {
            return s;
        }
        let (u1, u2) = (self.uniform(), self.uniform());
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (core::f64::consts::TAU * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
    }
}

/// Wilson–Hilferty quantile of χ²ₖ/k at the standard-normal quantile `z`.
fn chi2_mean_quantile(k: usize, z: f64) -> f64 {
    let k = k as f64;
    let a = 2.0 / (9.0 * k);
    (1.0 - a + z * a.sqrt()).powi(3)
}

/// The divergence detector: the mean NIS over consecutive windows of `window` fixes, against
/// the two-sided χ² band of a consistent filter at `z` standard deviations. A window mean
/// above the band means the innovations are larger than the filter believes (diverging, a
/// fault, or `Q`/`R` too small); below it, the filter is pessimistic.
#[derive(Debug)]
struct NisMonitor {
    window: usize,
    lo: f64,
    hi: f64,
    sum: f64,
    n: usize,
    windows: usize,
    min_mean: f64,
    max_mean: f64,
    alarms_high: usize,
    alarms_low: usize,
    /// Index of the first window that alarmed high.
    first_high: Option<usize>,
}

impl NisMonitor {
    fn new(window: usize, z: f64) -> Self {
        Self {
            window,
            lo: chi2_mean_quantile(window, -z),
            hi: chi2_mean_quantile(window, z),
            sum: 0.0,
            n: 0,
            windows: 0,
            min_mean: f64::INFINITY,
            max_mean: 0.0,
            alarms_high: 0,
            alarms_low: 0,
            first_high: None,
        }
    }
    /// Adds one NIS; returns true when a window closes with a high alarm.
    fn push(&mut self, nis: f64) -> bool {
        self.sum += nis;
        self.n += 1;
        if self.n < self.window {
            return false;
        }
        let m = self.sum / self.n as f64;
        self.sum = 0.0;
        self.n = 0;
        self.windows += 1;
        self.min_mean = self.min_mean.min(m);
        self.max_mean = self.max_mean.max(m);
        if m < self.lo {
            self.alarms_low += 1;
        }
        let high = m > self.hi || m.is_nan();
        if high {
            self.alarms_high += 1;
            self.first_high.get_or_insert(self.windows - 1);
        }
        high
    }
}

/// A fault injected into the soak's encoder (to show the detector fires).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Fault {
    None,
    /// From this fix on, the encoder noise is `factor` times what the filter assumes.
    NoiseGrowth {
        from_fix: u64,
        factor: f64,
    },
}

/// What a soak measured (printed with `{:#?}`, so some fields are only read by `Debug`).
#[derive(Debug)]
#[allow(dead_code)]
struct Figures {
    steps: u64,
    fixes: u64,
    seconds: f64,
    max_asym: f64,
    min_corr_eig: f64,
    min_p_eig: f64,
    nis: NisMonitor,
    nis_mean: f64,
    /// RMS of e/σ (position), should be ≈ 1.
    nees_rms: f64,
    /// Largest |window mean error| / (window mean σ / √n).
    max_drift_z: f64,
    /// Largest |e|/σ at a single step.
    max_err_over_sigma: f64,
    final_sigma_m: f64,
}

fn p_f64<T: RealField + Copy>(
    p: &nalgebra::SMatrix<
        T,
        { strut_kf::strut::fusion::STATES },
        { strut_kf::strut::fusion::STATES },
    >,
) -> Matrix3<f64> {
    // The position, velocity and bias block (the deflection and acceleration states are
    // checked through the estimate).
    Matrix3::from_fn(|i, j| nalgebra::try_convert::<T, f64>(p[(i, j)]).unwrap_or(f64::NAN))
}

fn to_f64<T: RealField + Copy>(v: T) -> f64 {
    nalgebra::try_convert::<T, f64>(v).unwrap_or(f64::NAN)
}

#[allow(clippy::too_many_lines)]
fn soak<T: RealField + Copy>(steps: u64, r_m2: f64, seed: u64, fault: Fault) -> Figures {
    let conv = |v: f64| -> T { nalgebra::convert(v) };
    let dt = DT_NS as f64 * 1e-9;
    let accel_psd = ACCEL_SIGMA * ACCEL_SIGMA * dt;
    let mut cfg = FusionConfig::<T>::paper();
    cfg.process_noise = ProcessNoise::Physical {
        accel_white_psd_m2ps3: conv(accel_psd),
        bias_rw_psd_m2ps5: conv(BIAS_RW_PSD),
    };
    cfg.r_encoder_m2 = conv(r_m2);
    cfg.p0_diag = [conv(r_m2), conv(1e-6), conv(1e-4)];
    let mut f = StrutFusion::<T>::new(cfg).unwrap();
    let mut g = Gauss::new(seed);
    let (amp, w) = (0.05, core::f64::consts::TAU * 0.5);
    // Truth through the filter's discrete model (trapezoidal input), from rest at 0.1 m.
    let acc_true = |k: u64| amp * w * w * ((k as f64 * dt) * w).cos();
    let (mut p, mut v, mut bias) = (0.1, 0.0, 0.02);
    let mut a_prev_true = acc_true(0);
    let sigma_r = r_m2.sqrt();
    let bias_step = (BIAS_RW_PSD * dt).sqrt();

    f.fix_encoder(0, conv(p + sigma_r * g.next())).unwrap();
    f.step_accel(0, conv(a_prev_true + bias + ACCEL_SIGMA * g.next()))
        .unwrap();

    let mut figs = Figures {
        steps,
        fixes: 0,
        seconds: steps as f64 * dt,
        max_asym: 0.0,
        min_corr_eig: f64::INFINITY,
        min_p_eig: f64::INFINITY,
        nis: NisMonitor::new(WINDOW, 4.0),
        nis_mean: 0.0,
        nees_rms: 0.0,
        max_drift_z: 0.0,
        max_err_over_sigma: 0.0,
        final_sigma_m: 0.0,
    };
    let (mut nis_sum, mut nees_sum, mut nees_n) = (0.0, 0.0, 0u64);
    let (mut win_err, mut win_sigma, mut win_n) = (0.0, 0.0, 0u64);
    for k in 1..=steps {
        let a_true = acc_true(k);
        let u = 0.5 * (a_prev_true + a_true);
        p += v * dt + 0.5 * u * dt * dt;
        v += u * dt;
        a_prev_true = a_true;
        let a_meas = a_true + bias + ACCEL_SIGMA * g.next();
        bias += bias_step * g.next();
        let t = k * DT_NS;
        f.step_accel(t, conv(a_meas)).unwrap();
        if k % FIX_EVERY != 0 {
            continue;
        }
        let fix_no = k / FIX_EVERY;
        let noise = match fault {
            Fault::NoiseGrowth { from_fix, factor } if fix_no >= from_fix => factor,
            _ => 1.0,
        };
        let out = f
            .fix_encoder(t, conv(p + noise * sigma_r * g.next()))
            .unwrap();
        figs.fixes += 1;
        let nis = to_f64(out.nis);
        nis_sum += nis;
        figs.nis.push(nis);

        let pm = p_f64(f.covariance());
        for i in 0..3 {
            for j in 0..i {
                figs.max_asym = figs.max_asym.max((pm[(i, j)] - pm[(j, i)]).abs());
            }
        }
        let eig = SymmetricEigen::new(pm).eigenvalues;
        figs.min_p_eig = figs.min_p_eig.min(eig.min());
        let d: Vec<f64> = (0..3).map(|i| 1.0 / pm[(i, i)].sqrt()).collect();
        let corr = Matrix3::from_fn(|i, j| pm[(i, j)] * d[i] * d[j]);
        figs.min_corr_eig = figs
            .min_corr_eig
            .min(SymmetricEigen::new(corr).eigenvalues.min());

        let e = f.estimate();
        let err = to_f64(e.position_m) - p;
        let sig = to_f64(e.sigma_position_m);
        let z = err / sig;
        nees_sum += z * z;
        nees_n += 1;
        figs.max_err_over_sigma = figs.max_err_over_sigma.max(z.abs());
        win_err += err;
        win_sigma += sig;
        win_n += 1;
        if win_n as usize == WINDOW {
            // Posterior errors of consecutive fixes are correlated (the filter's memory is a
            // few fixes), so the window mean's spread is estimated conservatively: σ̄/√(n/10).
            let mean_err = win_err / win_n as f64;
            let band = (win_sigma / win_n as f64) / ((win_n as f64) / 10.0).sqrt();
            figs.max_drift_z = figs.max_drift_z.max(mean_err.abs() / band);
            (win_err, win_sigma, win_n) = (0.0, 0.0, 0);
        }
        figs.final_sigma_m = sig;
    }
    figs.nis_mean = nis_sum / figs.fixes as f64;
    figs.nees_rms = (nees_sum / nees_n as f64).sqrt();
    figs
}

fn assert_healthy(name: &str, f: &Figures) {
    println!("{name}: {f:#?}");
    assert!(f.max_asym.to_bits() == 0, "{name}: P not exactly symmetric");
    assert!(f.min_corr_eig > -1e-4, "{name}: P not PSD: {f:#?}");
    assert!(f.min_p_eig.is_finite(), "{name}");
    assert_eq!(f.nis.alarms_high, 0, "{name}: NIS divergence alarm: {f:#?}");
    assert!(
        (0.9..1.1).contains(&f.nis_mean),
        "{name}: mean NIS {} not ≈ 1",
        f.nis_mean
    );
    assert!(
        (0.8..1.25).contains(&f.nees_rms),
        "{name}: RMS e/σ {}",
        f.nees_rms
    );
    assert!(f.max_drift_z < 5.0, "{name}: error drifted: {f:#?}");
    assert!(f.max_err_over_sigma < 7.0, "{name}: {f:#?}");
}

const SHORT: u64 = 1_000_000;
const LONG: u64 = 100_000_000;

#[test]
fn soak_short_f64_r1e12() {
    assert_healthy(
        "f64 R=1e-12, 1e6 steps",
        &soak::<f64>(SHORT, 1e-12, 1, Fault::None),
    );
}

#[test]
fn soak_short_f32_r1e14() {
    assert_healthy(
        "f32 R=1e-14, 1e6 steps",
        &soak::<f32>(SHORT, 1e-14, 2, Fault::None),
    );
}

#[test]
fn soak_short_f32_r1e12() {
    assert_healthy(
        "f32 R=1e-12, 1e6 steps",
        &soak::<f32>(SHORT, 1e-12, 3, Fault::None),
    );
}

/// The detector is not vacuous: encoder noise 3× what the filter assumes from fix 5000 on
/// (mean NIS ≈ 9·R/(P+R) > 1) alarms in the first full window after the fault, and not before.
#[test]
fn soak_nis_detector_fires_on_an_inconsistent_encoder() {
    let f = soak::<f64>(
        SHORT,
        1e-12,
        4,
        Fault::NoiseGrowth {
            from_fix: 5000,
            factor: 3.0,
        },
    );
    assert!(f.nis.alarms_high >= 4, "{f:#?}");
    assert_eq!(f.nis.first_high, Some(5), "{f:#?}");
}

#[test]
#[ignore = "10⁸ steps per case (minutes): cargo test --release -- --ignored soak"]
fn soak_long_f64() {
    for (r, seed) in [(1e-12, 11), (1e-14, 12)] {
        let t0 = std::time::Instant::now();
        let f = soak::<f64>(LONG, r, seed, Fault::None);
        println!("f64 R={r:e}: {:.1} s wall", t0.elapsed().as_secs_f64());
        assert_healthy(&format!("f64 R={r:e}, 1e8 steps"), &f);
    }
}

#[test]
#[ignore = "10⁸ steps per case (minutes): cargo test --release -- --ignored soak"]
fn soak_long_f32() {
    for (r, seed) in [(1e-12, 21), (1e-14, 22)] {
        let t0 = std::time::Instant::now();
        let f = soak::<f32>(LONG, r, seed, Fault::None);
        println!("f32 R={r:e}: {:.1} s wall", t0.elapsed().as_secs_f64());
        assert_healthy(&format!("f32 R={r:e}, 1e8 steps"), &f);
    }
}
