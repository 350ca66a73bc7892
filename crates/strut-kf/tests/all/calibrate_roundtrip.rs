//! Calibration round trip: simulate a sensor with the crate's own error model and quantisers
//! (known bias, scale factor, misalignment), estimate them back, and check that the truth
//! lies within 2 reported σ in at least `MIN_COVERAGE` of `SEEDS` seeds (nominal ≈ 95 % for
//! a normal estimate; the criterion leaves room for t-quantiles and the finite seed count).

use strut_kf::Error;
use strut_kf::sensor::accel::{AccelErrorModel, AxisConditions};
use strut_kf::sensor::calibrate::{
    Segment, StaticDetector, delta_a_p_from_static, detect_static, fit_against_encoder, fit_tumble,
    static_mean,
};
use strut_kf::sensor::quantisers::Encoder;

const SEEDS: u64 = 200;
const MIN_COVERAGE: f64 = 0.90;
const SIGMA_W: f64 = 0.3; // m/s², the paper's measured noise

struct Rng(u64);
impl Rng {
    fn new(seed: u64) -> Self {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0xD1B5_4A32_D192_ED03 | 1)
    }
    fn normal(&mut self) -> f64 {
        let mut u = [0.0; 2];
        for x in &mut u {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            *x = ((self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 + 0.5)
                / (1u64 << 53) as f64;
        }
        (-2.0 * u[0].ln()).sqrt() * (std::f64::consts::TAU * u[1]).cos()
    }
}

fn truth() -> AccelErrorModel<f64> {
    AccelErrorModel {
        scale_factor: 1.031,
        bias_mps2: 0.085,
        inclination_rad: 0.012,
        ..AccelErrorModel::ideal()
    }
}

fn within(est: f64, unc: f64, truth: f64) -> bool {
    (est - truth).abs() <= 2.0 * unc
}

#[test]
fn tumble_recovers_scale_bias_misalignment() {
    let t = truth();
    let cond = AxisConditions::at_temperature(t.reference_temperature_k);
    let samples = 500;
    let (mut hk, mut hb, mut hd) = (0, 0, 0);
    for seed in 0..SEEDS {
        let mut rng = Rng::new(seed);
        let angles: Vec<f64> = (0..36)
            .map(|i| (f64::from(i) * 10.0).to_radians())
            .collect();
        let means: Vec<f64> = angles
            .iter()
            .map(|&th| {
                let m = AccelErrorModel {
                    inclination_rad: th + t.inclination_rad,
                    ..t
                };
                let s: f64 = (0..samples)
                    .map(|_| m.measure(0.0, &cond, SIGMA_W * rng.normal()).unwrap())
                    .sum();
                s / f64::from(samples)
            })
            .collect();
        let f = fit_tumble(&angles, &means, t.gravity_mps2).unwrap();
        hk += usize::from(within(
            f.scale_factor.value,
            f.scale_factor.std_unc,
            t.scale_factor,
        ));
        hb += usize::from(within(f.bias_mps2.value, f.bias_mps2.std_unc, t.bias_mps2));
        hd += usize::from(within(
            f.misalignment_rad.value,
            f.misalignment_rad.std_unc,
            t.inclination_rad,
        ));
        assert_eq!(f.scale_factor.dof, 33);
    }
    let cov = |h: usize| h as f64 / SEEDS as f64;
    println!(
        "tumble 2-sigma coverage over {SEEDS} seeds: K {:.3}, b {:.3}, misalignment {:.3}",
        cov(hk),
        cov(hb),
        cov(hd)
    );
    assert!(cov(hk) >= MIN_COVERAGE && cov(hb) >= MIN_COVERAGE && cov(hd) >= MIN_COVERAGE);
}

/// A rest–move–rest run on the rig: 1 kHz, 2 s rest, 8 s of sinusoidal strut motion, 2 s
/// rest; the paper's encoder quantises the position.
fn moving_run(rng: &mut Rng, t: &AccelErrorModel<f64>) -> (Vec<f64>, Vec<f64>) {
    let dt = 1e-3;
    let enc = Encoder::<f64>::paper_rig();
    let cond = AxisConditions::at_temperature(t.reference_temperature_k);
    let (n_rest, n_move) = (2000_usize, 8000_usize);
    let w = std::f64::consts::TAU * 2.0; // 2 Hz, 16 full cycles
    let amp = 0.02; // m (40 mm stroke), peak acceleration 3.2 m/s²
    let mut acc = Vec::new();
    let mut pos = Vec::new();
    for i in 0..(2 * n_rest + n_move) {
        let (p, a) = if i < n_rest || i >= n_rest + n_move {
            (
                if i < n_rest {
                    0.0
                } else {
                    amp * (1.0 - (w * n_move as f64 * dt).cos())
                },
                0.0,
            )
        } else {
            let tm = (i - n_rest) as f64 * dt;
            (amp * (1.0 - (w * tm).cos()), amp * w * w * (w * tm).cos())
        };
        acc.push(t.measure(a, &cond, SIGMA_W * rng.normal()).unwrap());
        pos.push(enc.sample_m(p).unwrap());
    }
    (acc, pos)
}

#[test]
fn encoder_fit_and_static_bias_recover_truth() {
    let t = truth();
    let offset_true = t.bias_mps2 + t.scale_factor * t.gravity_error_mps2();
    let (mut hk, mut hc, mut hs) = (0, 0, 0);
    let det = StaticDetector {
        window: 100,
        threshold_mps2_sq: (1.5 * SIGMA_W).powi(2),
        min_len: 500,
    };
    for seed in 0..SEEDS {
        let mut rng = Rng::new(1000 + seed);
        let (acc, pos) = moving_run(&mut rng, &t);
        let f = fit_against_encoder(&acc, &pos, 1e-3, 50).unwrap();
        hk += usize::from(within(
            f.scale_factor.value,
            f.scale_factor.std_unc,
            t.scale_factor,
        ));
        hc += usize::from(within(
            f.offset_mps2.value,
            f.offset_mps2.std_unc,
            offset_true,
        ));
        let mut segs = [Segment::default(); 8];
        let k = detect_static(&acc, &det, &mut segs).unwrap();
        assert_eq!(k, 2, "seed {seed}: {:?}", &segs[..k]);
        assert!(segs[0].start == 0 && segs[0].end >= 1900 && segs[1].end == acc.len());
        let s = static_mean(&acc, &segs[..k]).unwrap();
        hs += usize::from(within(s.value, s.std_unc, offset_true));
        let d = delta_a_p_from_static(&acc, &segs[..k], t.scale_factor).unwrap();
        assert!((d.value - s.value / t.scale_factor).abs() < 1e-15);
    }
    let cov = |h: usize| h as f64 / SEEDS as f64;
    println!(
        "encoder/static 2-sigma coverage over {SEEDS} seeds: K {:.3}, offset {:.3}, static mean {:.3}",
        cov(hk),
        cov(hc),
        cov(hs)
    );
    assert!(cov(hk) >= MIN_COVERAGE && cov(hc) >= MIN_COVERAGE && cov(hs) >= MIN_COVERAGE);
}

#[test]
fn detector_without_static_segment_is_not_found() {
    let mut rng = Rng::new(7);
    let moving: Vec<f64> = (0..5000)
        .map(|i| 3.0 * (f64::from(i) * 0.01).sin() + SIGMA_W * rng.normal())
        .collect();
    let det = StaticDetector {
        window: 100,
        threshold_mps2_sq: (1.5 * SIGMA_W).powi(2),
        min_len: 500,
    };
    let mut segs = [Segment::default(); 4];
    assert_eq!(
        detect_static(&moving, &det, &mut segs),
        Err(Error::NotFound {
            what: "static segment"
        })
    );
    // bad parameters and data
    assert!(detect_static(&moving, &StaticDetector { window: 1, ..det }, &mut segs).is_err());
    assert!(detect_static(&moving[..50], &det, &mut segs).is_err());
    let mut bad = moving.clone();
    bad[10] = f64::NAN;
    assert!(detect_static(&bad, &det, &mut segs).is_err());
    assert!(
        static_mean(
            &moving,
            &[Segment {
                start: 10,
                end: 10_000
            }]
        )
        .is_err()
    );
    assert_eq!(
        static_mean(&moving, &[]),
        Err(Error::TooShort { needed: 2, got: 0 })
    );
}

#[test]
fn fits_reject_bad_input() {
    assert!(fit_tumble(&[0.0, 1.0, 2.0], &[0.0, 1.0, 2.0], 9.81).is_err());
    assert!(fit_tumble(&[0.0, 1.0, 2.0, 3.0], &[0.0, 1.0, 2.0], 9.81).is_err());
    assert!(fit_tumble(&[0.0; 5], &[1.0; 5], 9.81).is_err()); // one angle: singular
    assert!(fit_tumble(&[0.0, 1.0, 2.0, f64::NAN], &[0.0; 4], 9.81).is_err());
    let z = vec![0.0; 1000];
    assert!(fit_against_encoder(&z, &z, 1e-3, 10).is_err()); // no motion
    assert!(fit_against_encoder(&z, &z[..10], 1e-3, 10).is_err());
    assert!(fit_against_encoder(&z, &z, 0.0, 10).is_err());
    assert!(fit_against_encoder(&z, &z, 1e-3, 0).is_err());
    assert!(fit_against_encoder(&z[..20], &z[..20], 1e-3, 10).is_err());
}
