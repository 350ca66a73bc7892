//! The hexapod twin against the core's lockstep fusion: the physics both sides share, and the
//! bad input the issue lists (a leg with no samples, a leg that drops out, FK that fails,
//! geometry missing from the metadata).

use strut_kf::Error;
use strut_kf::hexapod::fusion::{HexapodFusion, LegSetup, axial_accelerations, pose_flags};
use strut_kf::hexapod::run::{Geometry, HexapodRun, fuse_run, keys, twist_of_stream};
use strut_kf::sensor::accel::AccelErrorModel;
use strut_kf::strut::fusion::FusionConfig;
use strut_sim::hexapod::{HexapodSimConfig, PathSegment, preset, simulate_hexapod};
use strut_sim::sensors::Outage;

/// A 3.3 s run: a dwell and one 30 mm circle at 0.15 m/s with 3° of tilt.
fn short_config() -> HexapodSimConfig {
    let mut cfg = preset("hexapod-gough").unwrap();
    cfg.path = vec![
        PathSegment::Dwell { duration_s: 0.5 },
        PathSegment::Circle {
            radius_m: 0.03,
            speed_mps: 0.15,
            turns: 1,
            tilt_rad: 3f64.to_radians(),
            ramp_s: 0.4,
        },
    ];
    cfg
}

fn setups(run: &HexapodRun) -> [LegSetup<f64>; 6] {
    core::array::from_fn(|i| LegSetup {
        config: FusionConfig::paper(),
        encoder_latency_ns: 500_000,
        home_length_m: run.geometry.home_length_m[i],
        sensor_offset_m: run.geometry.sensor_offset_m[i],
    })
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// With an ideal accelerometer and the true pose and twist, the core's compensation
/// `f + u·g + (l − d)|u̇|²` gives back the twin's axial acceleration `l̈`: the swinging-leg
/// physics of the twin and of the filter agree (gravity's share alone is ~8.5 m/s²).
#[test]
fn compensation_recovers_axial_acceleration() {
    let mut cfg = short_config();
    cfg.accel.model = AccelErrorModel::ideal();
    cfg.accel.anti_alias_cutoff_hz = None;
    cfg.accel.daq_bits = 24;
    cfg.misalignment_rad = 0.0;
    cfg.leg_bias_mps2 = [0.0; 6];
    cfg.accel.timing.dropout_probability = 0.0;
    let run = simulate_hexapod(&cfg, 11).unwrap();
    let truth = run.truth.as_ref().unwrap();
    let kin = run.geometry.kinematics().unwrap();
    let mut worst = 0.0_f64;
    let mut worst_raw = 0.0_f64;
    let mut moving = 0;
    for k in (200..truth.len() - 200).step_by(7) {
        let pose = truth.pose(k).unwrap();
        let twist = twist_of_stream(truth, truth.t_ns[k], 1_000_000).unwrap();
        if twist.iter().map(|x| x * x).sum::<f64>() > 1e-4 {
            moving += 1;
        }
        let f: [f64; 6] = core::array::from_fn(|i| run.legs[i].accel.accel_mps2[k]);
        let a =
            axial_accelerations(&kin, &pose, &twist, &f, &run.geometry.sensor_offset_m).unwrap();
        for i in 0..6 {
            let t = run.legs[i].truth.as_ref().unwrap().accel_mps2[k];
            worst = worst.max((a[i] - t).abs());
            worst_raw = worst_raw.max((f[i] - t).abs());
        }
    }
    assert!(moving > 100, "the run must move");
    // 24-bit DAQ steps and the twist's 1 ms difference are the tolerance.
    assert!(worst < 2e-3, "compensated vs true l̈: {worst} m/s²");
    assert!(
        worst_raw > 5.0,
        "uncompensated is off by gravity's share: {worst_raw}"
    );
}

/// A leg whose encoder never reads: every pose is flagged `leg_missing` with a large σ along
/// it; the other legs are still fused (initialised), and nothing fails.
#[test]
fn leg_with_no_samples_flags_the_pose() {
    let mut run = simulate_hexapod(&short_config(), 5).unwrap();
    let healthy = fuse_run(&run, &setups(&run)).unwrap();
    let enc = &mut run.legs[2].encoder;
    enc.valid.iter_mut().for_each(|v| *v = false);
    enc.position_m.iter_mut().for_each(|p| *p = f64::NAN);
    let poses = fuse_run(&run, &setups(&run)).unwrap();
    assert_eq!(poses.len(), healthy.len());
    assert!(poses.iter().all(|p| p.flags & pose_flags::LEG_MISSING != 0));
    let trace = |ps: &[strut_kf::hexapod::fusion::PoseEstimate<f64>]| {
        median(ps.iter().map(|p| p.covariance.trace()).collect())
    };
    assert!(trace(&poses) > 100.0 * trace(&healthy), "σ must grow");
    let last = poses.last().unwrap();
    for (i, leg) in last.legs.iter().enumerate() {
        let uninit = leg.flags & strut_kf::strut::fusion::flags::UNINITIALISED != 0;
        assert_eq!(uninit, i == 2, "leg {}", i + 1);
    }
}

/// A leg that drops out for 0.3 s: the poses in the outage are flagged `leg_degraded` and
/// their σ grows; after it the flag clears and σ returns.
#[test]
fn leg_dropout_flags_and_grows_sigma() {
    let mut cfg = short_config();
    cfg.encoder.timing.dropout_probability = 0.0;
    cfg.encoder_outages = vec![(
        4,
        Outage {
            start_s: 1.5,
            duration_s: 0.3,
        },
    )];
    let run = simulate_hexapod(&cfg, 6).unwrap();
    let poses = fuse_run(&run, &setups(&run)).unwrap();
    let at = |t_s: f64| {
        poses
            .iter()
            .find(|p| p.t_ns as f64 * 1e-9 >= t_s)
            .copied()
            .unwrap()
    };
    let (before, inside, after) = (at(1.4), at(1.78), at(2.2));
    assert_eq!(before.flags & pose_flags::LEG_DEGRADED, 0);
    assert_ne!(inside.flags & pose_flags::LEG_DEGRADED, 0);
    assert_eq!(after.flags & pose_flags::LEG_DEGRADED, 0);
    assert!(inside.covariance.trace() > 10.0 * before.covariance.trace());
    assert!(after.covariance.trace() < 2.0 * before.covariance.trace());
}

/// Leg lengths no pose can have (one leg 5 m longer than the others): FK fails, the pose is
/// flagged `fk_failed` with an inflated covariance, and the fusion goes on.
#[test]
fn fk_failure_is_a_flag() {
    let run = simulate_hexapod(&short_config(), 7).unwrap();
    let mut legs = setups(&run);
    legs[0].home_length_m += 5.0;
    let poses = fuse_run(&run, &legs).unwrap();
    assert!(!poses.is_empty());
    assert!(poses.iter().any(|p| p.flags & pose_flags::FK_FAILED != 0));
    let failed = poses
        .iter()
        .find(|p| p.flags & pose_flags::FK_FAILED != 0)
        .unwrap();
    assert!(failed.covariance[(0, 0)] >= 1.0);
    assert!(failed.pose.position_m().iter().all(|x| x.is_finite()));
}

/// Bad setups and geometry: a missing metadata key is named; a wrong count is a length error.
#[test]
fn geometry_metadata_errors_are_clear() {
    let g = preset("hexapod-gough").unwrap().geometry;
    let meta = g.to_metadata();
    assert_eq!(Geometry::from_metadata(&meta).unwrap(), g);
    for key in keys::REQUIRED {
        let without: Vec<_> = meta.iter().filter(|(k, _)| k != key).cloned().collect();
        assert_eq!(
            Geometry::from_metadata(&without),
            Err(Error::NotFound { what: key }),
            "{key}"
        );
    }
    let mut short = meta.clone();
    for (k, v) in &mut short {
        if k == keys::HOME_LENGTH_M {
            *v = "0.8,0.8".to_owned();
        }
    }
    assert!(matches!(
        Geometry::from_metadata(&short),
        Err(Error::LengthMismatch {
            expected: 6,
            got: 2
        })
    ));
    let kin = g.kinematics().unwrap();
    let mut bad = setups(&simulate_hexapod(&short_config(), 1).unwrap());
    bad[3].home_length_m = f64::NAN;
    assert!(HexapodFusion::new(kin, &bad, g.home_pose().unwrap()).is_err());
}

/// Legs whose accelerometers are not on one clock (a leg shorter than the others) are refused
/// by the lockstep fusion and by the calibration's compensation, without a panic.
#[test]
fn legs_on_different_clocks_are_refused() {
    let mut run = simulate_hexapod(&short_config(), 8).unwrap();
    let a = &mut run.legs[5].accel;
    let n = a.len() - 10;
    a.t_ns.truncate(n);
    a.accel_mps2.truncate(n);
    a.valid.truncate(n);
    if let Some(tc) = a.temperature_c.as_mut() {
        tc.truncate(n);
    }
    let t = run.legs[5].truth.as_mut().unwrap();
    t.t_ns.truncate(n);
    t.position_m.truncate(n);
    t.velocity_mps.truncate(n);
    t.accel_mps2.truncate(n);
    let expected = Err(Error::InvalidParameter {
        what: "the six legs' accelerometer stamps must be the same (one DAQ clock)",
    });
    assert_eq!(fuse_run(&run, &setups(&run)).map(|_| ()), expected);
    assert_eq!(
        strut_kf::hexapod::run::tracker_compensated_legs(&run).map(|_| ()),
        expected
    );
}

#[test]
fn errors_are_taken_against_the_tracker_where_there_is_no_truth() {
    use strut_kf::hexapod::run::{
        ScoredPose, error_reference, tool_error_series, tool_error_series_against,
    };
    let mut run = simulate_hexapod(&short_config(), 3).unwrap();
    let poses: Vec<ScoredPose> = fuse_run(&run, &setups(&run))
        .unwrap()
        .iter()
        .map(|p| (p.t_ns, p.pose, Some(p.covariance)))
        .collect();
    let tcp = run.geometry.tool_offset_m;
    assert_eq!(error_reference(&run).map(|r| r.0), Some("truth"));
    let vs_truth = tool_error_series(&run, &poses, 0.0).unwrap();
    assert_eq!(
        tool_error_series_against(run.truth.as_ref().unwrap(), &tcp, &poses, 0.0),
        vs_truth
    );
    run.truth = None;
    assert!(tool_error_series(&run, &poses, 0.0).is_err());
    let (name, tracker) = error_reference(&run).unwrap();
    assert_eq!(name, "tracker");
    let vs_tracker = tool_error_series_against(tracker, &tcp, &poses, 0.0);
    assert!(vs_tracker.len() > poses.len() / 2, "{}", vs_tracker.len());
    // The tracker is the truth plus its noise (σ 5 µm, 5 µrad): the two error series differ
    // by that noise, not by the fusion's error.
    let (mut sq, mut n) = (0.0, 0_u32);
    for a in &vs_tracker {
        if let Some(b) = vs_truth.iter().find(|b| b.t_ns == a.t_ns) {
            sq += (0..3)
                .map(|i| (a.position_m[i] - b.position_m[i]).powi(2))
                .sum::<f64>();
            n += 1;
        }
    }
    let rms = (sq / f64::from(n)).sqrt();
    assert!(n > 0 && rms > 0.0 && rms < 50e-6, "{rms} over {n}");
    run.tracker = None;
    assert!(error_reference(&run).is_none());
}

/// Paper-configuration legs with a model error of `m` (m), `shared` of it shared.
fn setups_with(run: &HexapodRun, m: f64, shared: f64) -> [LegSetup<f64>; 6] {
    let mut s = setups(run);
    for leg in &mut s {
        leg.config.model_error_m = m;
        leg.config.shared_model_error_m = shared;
    }
    s
}

/// The shared part of the legs' model errors covaries them in the pose covariance,
/// `J⁻¹ (diag(σ² − s²) + s sᵀ) J⁻ᵀ`, and changes nothing else: the same poses, the same legs.
#[test]
fn shared_model_error_covaries_the_legs_in_the_pose_covariance() {
    let run = simulate_hexapod(&short_config(), 5).unwrap();
    let kin = run.geometry.kinematics().unwrap();
    let plain = fuse_run(&run, &setups_with(&run, 5e-6, 0.0)).unwrap();
    let shared = fuse_run(&run, &setups_with(&run, 5e-6, 4e-6)).unwrap();
    assert_eq!(plain.len(), shared.len());
    let mut checked = 0;
    for (a, b) in plain.iter().zip(&shared).skip(1000).step_by(500) {
        assert_eq!(a.pose, b.pose);
        assert_eq!(a.legs, b.legs);
        if a.flags != 0 {
            continue;
        }
        let var: [f64; 6] = core::array::from_fn(|i| a.legs[i].sigma_position_m.powi(2));
        let diag = kin.pose_covariance_diagonal(&a.pose, &var).unwrap();
        let s = nalgebra::Vector6::repeat(4e-6);
        let legs =
            nalgebra::Matrix6::from_diagonal(&nalgebra::Vector6::from_fn(|i, _| var[i] - 16e-12))
                + s * s.transpose();
        let full = kin.pose_covariance(&a.pose, &legs).unwrap();
        assert!(
            (a.covariance - diag).norm() <= 1e-9 * diag.norm(),
            "{}",
            a.t_ns
        );
        assert!(
            (b.covariance - full).norm() <= 1e-9 * full.norm(),
            "{}",
            b.t_ns
        );
        // The legs' common error moves the platform along z: its variance grows.
        assert!(
            b.covariance[(2, 2)] > 1.5 * a.covariance[(2, 2)],
            "{}",
            b.t_ns
        );
        checked += 1;
    }
    assert!(checked > 3, "{checked}");
}

/// The pose fit measures the legs' common error against the tracker as their shared model
/// error — the RMS of that common error against the *true* leg lengths, within 10 %, under
/// the tracker's 5 µm noise — and then covers the calibration run's poses against the truth.
#[test]
fn pose_fit_measures_the_legs_common_growth_and_covers_the_pose() {
    use strut_kf::hexapod::fusion::tool_point;
    use strut_kf::hexapod::run::{
        CHI2_3_95, POSE_FIT_SKIP_S, TRACKER_MAX_GAP_NS, fit_pose_model_error, interpolate_pose,
    };
    let mut cfg = short_config();
    // A strong common growth: 20 K with τ = 2 s, ≈ 0.1 mm of every leg by the end.
    cfg.environment.temp_rise_k = 20.0;
    cfg.environment.warmup_time_constant_s = 2.0;
    let run = simulate_hexapod(&cfg, 8).unwrap();
    let mut configs: Vec<_> = setups_with(&run, 5e-6, 0.0)
        .iter()
        .map(|s| (s.config, 0.5e-3))
        .collect();
    let fit = fit_pose_model_error(&run, &mut configs).unwrap();
    assert!((0.94..=0.96).contains(&fit.within_chi2_95), "{fit:?}");
    assert!(
        (fit.tracker_position_sigma_m - 5e-6).abs() < 1e-18,
        "{fit:?}"
    );
    // The common error against the truth, by the same weights (home length over the mean).
    let kin = run.geometry.kinematics().unwrap();
    let truth = run.truth.as_ref().unwrap();
    let fused = fuse_run(&run, &setups_with(&run, 5e-6, 0.0)).unwrap();
    let home = run.geometry.home_length_m;
    let mean_home = home.iter().sum::<f64>() / 6.0;
    let w = home.map(|h| h / mean_home);
    let ww: f64 = w.iter().map(|x| x * x).sum();
    let t0 = fused[0].t_ns + (POSE_FIT_SKIP_S * 1e9) as u64;
    let (mut sq, mut n) = (0.0, 0.0);
    for p in fused.iter().filter(|p| p.t_ns >= t0 && p.flags == 0) {
        let Some(tp) = interpolate_pose(truth, p.t_ns, TRACKER_MAX_GAP_NS) else {
            continue;
        };
        let r = kin.leg_lengths(&tp).unwrap();
        let c = (0..6)
            .map(|i| w[i] * (home[i] + p.legs[i].position_m - r[i]))
            .sum::<f64>()
            / ww;
        sq += c * c;
        n += 1.0;
    }
    let common = (sq / n).sqrt();
    assert!(
        common > 20e-6,
        "the growth is what the test is about: {common:e}"
    );
    for (s, wi) in fit.shared_m.iter().zip(&w) {
        assert!(
            (s / wi / common - 1.0).abs() < 0.1,
            "{s:e} against {common:e}"
        );
    }
    for (c, s) in configs.iter().zip(&fit.shared_m) {
        assert!((c.0.shared_model_error_m - s).abs() <= 0.0, "{s:e}");
        assert!(c.0.model_error_m >= *s && c.0.validate().is_ok());
    }
    // The fitted legs against the truth: the σ covers the pose, and is not blown up.
    let setups: [LegSetup<f64>; 6] = core::array::from_fn(|i| LegSetup {
        config: configs[i].0,
        ..setups(&run)[i]
    });
    let tcp = run.geometry.tool_offset_m;
    let zero = nalgebra::Matrix6::zeros();
    let (mut inside, mut total) = (0.0, 0.0);
    for p in fuse_run(&run, &setups)
        .unwrap()
        .iter()
        .filter(|p| p.t_ns >= t0)
    {
        let Some(tp) = interpolate_pose(truth, p.t_ns, TRACKER_MAX_GAP_NS) else {
            continue;
        };
        let (x, s3) = tool_point(&p.pose, &p.covariance, &tcp);
        let (y, _) = tool_point(&tp, &zero, &tcp);
        let e = nalgebra::Vector3::new(x[0] - y[0], x[1] - y[1], x[2] - y[2]);
        let d2 = (e.transpose() * s3.try_inverse().unwrap() * e)[0];
        inside += f64::from(u8::from(d2 <= CHI2_3_95));
        total += 1.0;
    }
    let cover = inside / total;
    assert!((0.90..=0.995).contains(&cover), "{cover} of {total}");
}

/// The pose fit needs a tracker, and a tracker noise in the metadata that is a number.
#[test]
fn pose_fit_refuses_a_run_without_tracker_or_with_a_bad_tracker_noise() {
    use strut_kf::hexapod::run::fit_pose_model_error;
    let mut run = simulate_hexapod(&short_config(), 9).unwrap();
    let mut configs: Vec<_> = setups(&run).iter().map(|s| (s.config, 0.5e-3)).collect();
    for (k, v) in &mut run.metadata {
        if k == keys::TRACKER_POSITION_SIGMA_M {
            *v = "five microns".to_owned();
        }
    }
    let e = fit_pose_model_error(&run, &mut configs).unwrap_err();
    assert!(matches!(e, Error::InvalidParameter { .. }), "{e}");
    assert!(
        e.to_string().contains("hexapod.tracker.position_sigma_m"),
        "{e}"
    );
    run.tracker = None;
    let e = fit_pose_model_error(&run, &mut configs).unwrap_err();
    assert!(matches!(e, Error::NotFound { .. }), "{e}");
}
