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
