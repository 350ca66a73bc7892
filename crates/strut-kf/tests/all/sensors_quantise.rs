//! DAQ and encoder quantisers: exact count round trips, saturation, step/√12, presets.

use strut_kf::Error;
use strut_kf::sensor::quantisers::{Adc, Encoder};

#[test]
fn adc_counts_round_trip_exactly() {
    for bits in [1_u32, 8, 12, 16, 24] {
        let adc = Adc::<f64>::new(bits, 0.25, 10.0, 0.101_971_6).unwrap();
        let step = ((adc.code_max() - adc.code_min()) / 4093).max(1);
        let mut k = adc.code_min();
        while k <= adc.code_max() {
            let s = adc.quantise_mps2(adc.code_to_mps2(k)).unwrap();
            assert_eq!(s.code, k);
            assert!(!s.saturated);
            assert_eq!(adc.quantise_v(adc.code_to_v(k)).unwrap().code, k);
            k = match k.checked_add(step) {
                Some(n) => n,
                None => break,
            };
        }
        for k in [adc.code_min(), adc.code_max(), 0, -1, 1]
            .into_iter()
            .filter(|k| (adc.code_min()..=adc.code_max()).contains(k))
        {
            assert_eq!(adc.quantise_mps2(adc.code_to_mps2(k)).unwrap().code, k);
        }
    }
    // every code of a 16-bit ADC, in f32 too
    let adc = Adc::<f32>::paper_rig(0.1).unwrap();
    for k in adc.code_min()..=adc.code_max() {
        assert_eq!(adc.quantise_mps2(adc.code_to_mps2(k)).unwrap().code, k);
    }
}

#[test]
fn adc_saturates_and_flags() {
    let adc = Adc::<f64>::paper_rig(1.0 / 9.80665).unwrap(); // 1 V/g, ±10 V → ±10 g
    let (lo, hi) = adc.range_mps2();
    assert!((hi - 10.0 * 9.80665 * 32767.0 / 32768.0).abs() < 1e-9);
    assert!((lo + 10.0 * 9.80665).abs() < 1e-9);
    let s = adc.quantise_mps2(200.0).unwrap();
    assert!(s.saturated);
    assert_eq!(s.code, 32767);
    let s = adc.quantise_mps2(-1e30).unwrap();
    assert!(s.saturated);
    assert_eq!(s.code, -32768);
    let (v, sat) = adc.sample_mps2(1.0).unwrap();
    assert!(!sat);
    assert!((v - 1.0).abs() <= adc.step_mps2() / 2.0);
}

#[test]
fn adc_quantisation_noise_is_step_over_sqrt12() {
    let adc = Adc::<f64>::new(16, 0.0, 10.0, 0.1).unwrap();
    let step = 20.0 / 65536.0 / 0.1;
    assert!((adc.step_mps2() - step).abs() < 1e-15);
    assert!((adc.quantisation_noise_mps2() - step / 12f64.sqrt()).abs() < 1e-15);
    // empirically: error of a fine uniform ramp has σ ≈ step/√12
    let n = 100_000;
    let mut s2 = 0.0;
    for i in 0..n {
        let a = -3.0 + 6.0 * f64::from(i) / f64::from(n);
        let (q, _) = adc.sample_mps2(a).unwrap();
        s2 += (q - a) * (q - a);
    }
    let rms = (s2 / f64::from(n)).sqrt();
    assert!((rms / adc.quantisation_noise_mps2() - 1.0).abs() < 0.01);
}

#[test]
fn adc_inverted_sensitivity() {
    let adc = Adc::<f64>::new(12, 0.0, 5.0, -0.2).unwrap();
    let s = adc.quantise_mps2(1.0).unwrap();
    assert!(s.code < 0);
    assert!((adc.code_to_mps2(s.code) - 1.0).abs() <= adc.step_mps2() / 2.0);
    let (lo, hi) = adc.range_mps2();
    assert!(lo < hi);
}

#[test]
fn adc_bad_input() {
    assert!(Adc::<f64>::new(0, 0.0, 10.0, 0.1).is_err());
    assert!(Adc::<f64>::new(32, 0.0, 10.0, 0.1).is_err());
    assert!(Adc::<f64>::new(16, 0.0, -10.0, 0.1).is_err());
    assert!(Adc::<f64>::new(16, 0.0, 10.0, 0.0).is_err());
    assert!(Adc::<f64>::new(16, f64::NAN, 10.0, 0.1).is_err());
    let adc = Adc::<f64>::paper_rig(0.1).unwrap();
    assert_eq!(
        adc.quantise_mps2(f64::NAN),
        Err(Error::NonFinite { what: "accel_mps2" })
    );
    assert!(adc.quantise_v(f64::INFINITY).is_err());
}

#[test]
fn paper_encoder_is_3_333_um_a_count() {
    let e = Encoder::<f64>::paper_rig();
    assert_eq!(e.counts_per_rev(), 500);
    assert!((e.step_m() - 3.333_333_333_333e-6).abs() < 1e-15);
    assert!((e.quantisation_noise_m() - 5e-3 / 1500.0 / 12f64.sqrt()).abs() < 1e-18);
    // 300 mm move (Sec. IV) = 90 000 counts
    assert_eq!(e.count(0.3).unwrap(), 90_000);
    let q = Encoder::<f64>::new(500, true, 3.0, 5e-3).unwrap();
    assert_eq!(q.counts_per_rev(), 2000);
    assert!((q.step_m() - 5e-3 / 6000.0).abs() < 1e-18);
}

#[test]
fn encoder_counts_round_trip_exactly() {
    let e = Encoder::<f64>::paper_rig();
    for k in (-2_000_000_i64..=2_000_000)
        .step_by(997)
        .chain([i64::from(i32::MAX), -(1 << 40)])
    {
        assert_eq!(e.count(e.position_m(k)).unwrap(), k);
    }
    let e32 = Encoder::<f32>::paper_rig();
    for k in -(1_i64 << 21)..(1 << 21) {
        if k % 61 == 0 {
            assert_eq!(e32.count(e32.position_m(k)).unwrap(), k);
        }
    }
    let x = 0.123_456_7;
    assert!((e.sample_m(x).unwrap() - x).abs() <= e.step_m() / 2.0);
}

#[test]
fn encoder_bad_input() {
    assert!(Encoder::<f64>::new(0, false, 3.0, 5e-3).is_err());
    assert!(Encoder::<f64>::new(500, false, 0.0, 5e-3).is_err());
    assert!(Encoder::<f64>::new(500, false, 3.0, f64::NAN).is_err());
    let e = Encoder::<f64>::paper_rig();
    assert!(e.count(f64::NAN).is_err());
    assert!(e.count(1e300).is_err());
}
