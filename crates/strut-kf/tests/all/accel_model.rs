//! Accelerometer error model, eq. (1)–(3): forward∘inverse identity, δa_p, noise plumbing,
//! bad input.
// Exact float equality is intended where the model must be transparent or copy a value.
#![allow(clippy::float_cmp)]

use strut_kf::Error;
use strut_kf::sensor::accel::{AccelErrorModel, AccelNoise, AxisConditions, BiasDrift};

/// Relative tolerance of forward-then-inverse for f64 ("identity to rounding").
const ROUND_TRIP_TOL_F64: f64 = 1e-13;
/// Same for f32.
const ROUND_TRIP_TOL_F32: f32 = 2e-6;

fn skewed() -> AccelErrorModel<f64> {
    AccelErrorModel {
        scale_factor: 0.97,
        bias_mps2: -0.12,
        cross_coupling_y: 0.015,
        cross_coupling_z: -0.008,
        temp_scale_coeff_per_k: 3e-4,
        temp_bias_coeff_mps2_per_k: -2e-3,
        inclination_rad: 0.02,
        ..AccelErrorModel::ideal()
    }
}

#[test]
fn forward_then_inverse_is_identity_f64() {
    let m = skewed();
    for &temperature_k in &[283.15, 293.15, 313.15] {
        for i in -40..=40 {
            let a = f64::from(i) * 0.49;
            let cond = AxisConditions {
                cross_y_mps2: 0.1 * f64::from(i),
                cross_z_mps2: -0.05 * f64::from(i),
                temperature_k,
            };
            let w = 1e-3 * f64::from(i % 7);
            let meas = m.measure(a, &cond, w).unwrap();
            let back = m.correct(meas, &cond, w).unwrap();
            assert!(
                (back - a).abs() <= ROUND_TRIP_TOL_F64 * (1.0 + a.abs()),
                "a={a} back={back}"
            );
        }
    }
}

#[test]
fn forward_then_inverse_is_identity_f32() {
    let m = AccelErrorModel::<f32> {
        scale_factor: 1.03,
        bias_mps2: 0.2,
        inclination_rad: -0.01,
        temp_scale_coeff_per_k: 1e-4,
        ..AccelErrorModel::ideal()
    };
    let cond = AxisConditions::at_temperature(300.0_f32);
    for i in -20..=20 {
        let a = i as f32 * 0.7;
        let back = m
            .correct(m.measure(a, &cond, 0.0).unwrap(), &cond, 0.0)
            .unwrap();
        assert!((back - a).abs() <= ROUND_TRIP_TOL_F32 * (1.0 + a.abs()));
    }
}

#[test]
fn ideal_sensor_is_transparent() {
    let m = AccelErrorModel::<f64>::ideal();
    let cond = AxisConditions::at_temperature(350.0);
    assert_eq!(m.measure(1.25, &cond, 0.0).unwrap(), 1.25);
    assert_eq!(m.correct(1.25, &cond, 0.0).unwrap(), 1.25);
    assert_eq!(m.delta_a_p_mps2(3.0, 350.0), 0.0);
}

#[test]
fn delta_a_p_at_rest_is_bias_plus_gravity() {
    let m = skewed();
    let t_ref = m.reference_temperature_k;
    let expect = m.bias_mps2 / m.scale_factor + 9.80665 * 0.02_f64.sin();
    assert!((m.delta_a_p_mps2(0.0, t_ref) - expect).abs() < 1e-15);
    // eq. (3) with the static reading: a_R = a_M/K − δa_p = 0
    let meas = m
        .measure(0.0, &AxisConditions::at_temperature(t_ref), 0.0)
        .unwrap();
    assert!((meas / m.scale_factor - m.delta_a_p_mps2(0.0, t_ref)).abs() < 1e-15);
}

#[test]
fn gravity_error_uses_local_g() {
    let m = AccelErrorModel::<f64> {
        inclination_rad: core::f64::consts::FRAC_PI_6,
        gravity_mps2: 9.81,
        ..AccelErrorModel::ideal()
    };
    assert!((m.gravity_error_mps2() - 4.905).abs() < 1e-12);
}

#[test]
fn paper_rig_preset_noise() {
    let dt = 1e-3;
    let m = AccelErrorModel::<f64>::paper_rig(dt).unwrap();
    let s = m.noise.white_sigma_mps2(dt).unwrap();
    assert!((s - 0.3).abs() < 1e-12);
    assert!((m.noise.white_mps2(dt, -2.0).unwrap() + 0.6).abs() < 1e-12);
}

#[test]
fn bias_drift_gauss_markov_and_random_walk() {
    let noise = AccelNoise {
        bias_gm_sigma_mps2: 0.01,
        bias_gm_corr_time_s: 10.0,
        bias_random_walk_mps2_per_rts: 1e-3,
        ..AccelNoise::zero()
    };
    let mut d = BiasDrift::new();
    d.gauss_markov_mps2 = 0.02;
    // zero draws: pure decay / hold
    d.step(&noise, 1.0, 0.0, 0.0).unwrap();
    assert!((d.gauss_markov_mps2 - 0.02 * (-0.1_f64).exp()).abs() < 1e-15);
    assert_eq!(d.random_walk_mps2, 0.0);
    // unit draw: RW grows by K·√dt, GM by σ·√(1−φ²)
    let before = d;
    d.step(&noise, 4.0, 1.0, 1.0).unwrap();
    let phi = (-0.4_f64).exp();
    assert!(
        (d.gauss_markov_mps2 - (phi * before.gauss_markov_mps2 + 0.01 * (1.0 - phi * phi).sqrt()))
            .abs()
            < 1e-15
    );
    assert!((d.random_walk_mps2 - 2e-3).abs() < 1e-15);
    // bad step leaves state unchanged
    let keep = d;
    assert_eq!(d.step(&noise, 0.0, 1.0, 1.0), Err(Error::InvalidTimeStep));
    assert_eq!(
        d.step(&noise, 1.0, f64::NAN, 1.0).unwrap_err(),
        Error::NonFinite { what: "noise draw" }
    );
    assert_eq!(d, keep);
}

#[test]
fn measure_noisy_composes_white_and_drift() {
    let m = AccelErrorModel::<f64> {
        noise: AccelNoise {
            white_density_mps2_per_rthz: 0.01,
            bias_random_walk_mps2_per_rts: 0.1,
            ..AccelNoise::zero()
        },
        ..skewed()
    };
    let cond = AxisConditions::at_temperature(293.15);
    let dt = 0.01;
    let mut drift = BiasDrift::new();
    let got = m
        .measure_noisy(1.0, &cond, dt, &mut drift, 1.0, 0.0, 1.0)
        .unwrap();
    let w = 0.01 / dt.sqrt() + 0.1 * dt.sqrt();
    assert!((got - m.measure(1.0, &cond, w).unwrap()).abs() < 1e-14);
    assert!((drift.random_walk_mps2 - 0.01).abs() < 1e-15);
    // a failing sample leaves drift alone
    let keep = drift;
    assert!(
        m.measure_noisy(f64::NAN, &cond, dt, &mut drift, 1.0, 1.0, 1.0)
            .is_err()
    );
    assert_eq!(drift, keep);
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let m = skewed();
    let cond = AxisConditions::at_temperature(293.15);
    assert_eq!(
        m.measure(f64::NAN, &cond, 0.0),
        Err(Error::NonFinite {
            what: "accel_true_mps2"
        })
    );
    assert!(
        m.measure(1.0, &AxisConditions::at_temperature(f64::INFINITY), 0.0)
            .is_err()
    );
    assert!(m.correct(1.0, &cond, f64::NAN).is_err());
    let bad = AccelErrorModel {
        scale_factor: -1.0,
        ..skewed()
    };
    assert!(matches!(
        bad.correct(1.0, &cond, 0.0),
        Err(Error::InvalidParameter { .. })
    ));
    let bad = AccelErrorModel {
        noise: AccelNoise {
            bias_gm_corr_time_s: 0.0,
            ..AccelNoise::zero()
        },
        ..skewed()
    };
    assert!(bad.validate().is_err());
    // temperature making 1 + κ·ΔT ≤ 0
    let hot = AccelErrorModel {
        temp_scale_coeff_per_k: -0.1,
        ..skewed()
    };
    assert!(
        hot.correct(1.0, &AxisConditions::at_temperature(400.0), 0.0)
            .is_err()
    );
    let mut out = [0.0; 2];
    assert_eq!(
        m.correct_slice(&[1.0, 2.0, 3.0], &cond, &mut out),
        Err(Error::LengthMismatch {
            expected: 3,
            got: 2
        })
    );
    assert!(m.correct_slice(&[1.0, f64::NAN], &cond, &mut out).is_err());
    m.correct_slice(&[1.0, 2.0], &cond, &mut out).unwrap();
    assert_eq!(out[1], m.correct(2.0, &cond, 0.0).unwrap());
    assert!(AccelNoise::white_from_sample_sigma(0.3, 0.0).is_err());
    assert!(AccelNoise::white_from_sample_sigma(-0.3, 1e-3).is_err());
}
