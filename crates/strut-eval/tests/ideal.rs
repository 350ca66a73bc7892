//! The fusion filter on the twin's `ideal` preset (perfect accelerometer up to its 16-bit DAQ,
//! rigid structure): the estimate equals the truth to within the encoder's quantisation, and
//! with the encoder dropped for a span the error grows as the drift law of eq. (5).

use strut_eval::Trace;
use strut_eval::accuracy;
use strut_kf::strut::fusion::{FusionConfig, ProcessNoise, flags};
use strut_kf::strut::offline::{FuseOptions, fuse_run};
use strut_sim::SimConfig;

/// The encoder step of the paper's rig: 5 mm / (500 · 3).
const STEP_M: f64 = 5e-3 / 1500.0;

fn config() -> FusionConfig<f64> {
    let mut c = FusionConfig::paper();
    // The accelerometer is perfect: tiny process noise, R = the quantisation noise.
    c.process_noise = ProcessNoise::Physical {
        accel_white_psd_m2ps3: 1e-9,
        bias_rw_psd_m2ps5: 1e-12,
    };
    c.r_encoder_m2 = STEP_M * STEP_M / 12.0;
    c
}

#[test]
fn perfect_sensors_give_truth_within_encoder_quantisation() {
    let sim = SimConfig::preset("ideal").unwrap();
    let run = strut_sim::simulate(&sim, 5).unwrap();
    let out = fuse_run(&run, &config(), &FuseOptions::default()).unwrap();
    let acc = accuracy(&run, &Trace::from_estimates(&out.estimates)).unwrap();
    // The encoder alone is within step/2; the fused estimate must not be worse.
    assert!(
        acc.position.max_abs <= STEP_M / 2.0,
        "max error {:.3} µm vs step/2 {:.3} µm",
        acc.position.max_abs * 1e6,
        STEP_M / 2.0 * 1e6
    );
    assert!(
        acc.position.std < STEP_M / 12f64.sqrt(),
        "{:?}",
        acc.position
    );
}

#[test]
fn error_during_an_encoder_dropout_follows_the_drift_law_of_eq5() {
    let sim = SimConfig::preset("ideal").unwrap();
    let mut run = strut_sim::simulate(&sim, 6).unwrap();
    // Drop the encoder for 1 s in the middle of the move and add an acceleration error δa
    // over that span (the filter converged to zero bias before it and cannot see it).
    let (t0, t1) = (1_000_000_000u64, 2_000_000_000u64);
    let delta_a = 0.02;
    for (t, v) in run.encoder.t_ns.iter().zip(run.encoder.valid.iter_mut()) {
        if (t0..t1).contains(t) {
            *v = false;
        }
    }
    for (t, a) in run.accel.t_ns.iter().zip(run.accel.accel_mps2.iter_mut()) {
        if (t0..t1).contains(t) {
            *a += delta_a;
        }
    }
    let out = fuse_run(&run, &config(), &FuseOptions::default()).unwrap();
    let truth = run.truth.as_ref().unwrap();
    let mut checked = 0;
    for (e, (&t, &p)) in out
        .estimates
        .iter()
        .zip(truth.t_ns.iter().zip(&truth.position_m))
    {
        if t > t0 + 100_000_000 && t < t1 {
            let dt = (t - t0) as f64 * 1e-9;
            let law = 0.5 * delta_a * dt * dt; // eq. (5): ½·δa_p·t²
            let err = e.position_m - p;
            assert!(
                (err - law).abs() <= 0.02 * law + 2.0 * STEP_M,
                "t = {dt:.3} s: error {err:e} m vs ½δa t² = {law:e} m"
            );
            assert!(e.flags & flags::DROPOUT != 0);
            checked += 1;
        }
    }
    assert!(checked > 800);
}
