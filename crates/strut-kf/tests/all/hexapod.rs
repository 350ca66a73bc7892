//! Hexapod kinematics: inverse against a hand computation, Jacobian and length rates against
//! finite differences, forward kinematics on a 10 kHz circle-and-tilt trajectory, typed
//! errors, and the pose covariance against a Monte Carlo of 1e5 forward solutions.

use nalgebra::{Matrix6, UnitQuaternion, Vector3, Vector6};
use strut_kf::Error;
use strut_kf::hexapod::{
    FK_TOLERANCE_F32_M, FkOptions, Hexapod, PRESETS, Pose, condition_number, preset,
};

/// Target of the issue: residual of forward kinematics from the previous pose (f64), m.
const FK_RESIDUAL_F64_M: f64 = 1e-12;
/// Iterations allowed from the previous pose of a 10 kHz trajectory.
const FK_ITERATIONS_10KHZ: usize = 3;
/// Pose error of a converged f64 solution against the truth (m and rad).
const POSE_F64: f64 = 1e-9;
/// Finite-difference agreement (central differences, step 1e-6).
const FD: f64 = 1e-7;
/// Monte Carlo: relative error of a variance, and absolute error of a correlation.
const MC_VARIANCE_REL: f64 = 0.03;
const MC_CORRELATION_ABS: f64 = 0.02;

fn generic() -> (Hexapod<f64>, Pose<f64>) {
    let p = preset("gough_stewart_6_6").unwrap();
    (Hexapod::from_preset(p).unwrap(), p.home_pose().unwrap())
}

/// A pose from position (m) and rotation vector (rad, base frame).
fn pose(t: [f64; 3], rotvec: [f64; 3]) -> Pose<f64> {
    let q = UnitQuaternion::from_scaled_axis(Vector3::from(rotvec));
    Pose::from_parts(Vector3::from(t), q).unwrap()
}

/// splitmix64 with Box–Muller: a small deterministic normal generator (no rand in the core).
struct Normal(u64);

impl Normal {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        ((z >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    fn sample(&mut self) -> f64 {
        let (u1, u2) = (self.uniform(), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (2.0 * core::f64::consts::PI * u2).cos()
    }
}

#[test]
fn inverse_kinematics_matches_a_hand_computation() {
    let (hex, _) = generic();
    let p = pose([0.01, -0.02, 0.72], [0.05, -0.03, 0.1]);
    let legs = hex.inverse(&p).unwrap();
    let r = p.orientation().to_rotation_matrix();
    let t = Vector3::from(p.position_m());
    for i in 0..6 {
        let b = Vector3::from(hex.base_joints_m()[i]);
        let a = Vector3::from(hex.platform_joints_m()[i]);
        let leg = t + r * a - b;
        assert!((legs.lengths_m[i] - leg.norm()).abs() < 1e-15);
        let u = Vector3::from(legs.directions[i]);
        assert!((u - leg / leg.norm()).norm() < 1e-15);
    }
}

#[test]
fn quaternion_order_is_x_y_z_w() {
    let h = core::f64::consts::FRAC_1_SQRT_2;
    // 90° about z: [x, y, z, w] = [0, 0, sin 45°, cos 45°] takes the platform x axis to base y.
    let p = Pose::new([0.0, 0.0, 0.7], [0.0, 0.0, h, h]).unwrap();
    let ex = p.orientation() * Vector3::x();
    assert!((ex - Vector3::y()).norm() < 1e-15, "{ex}");
    assert!((p.quat_xyzw()[3] - h).abs() < 1e-16);
}

#[test]
fn jacobian_and_length_rates_match_finite_differences() {
    let (hex, _) = generic();
    let p = pose([0.02, 0.01, 0.68], [0.04, 0.08, -0.12]);
    let j = hex.jacobian(&p).unwrap();
    let h = 1e-6;
    for k in 0..6 {
        let mut d = [0.0; 6];
        d[k] = h;
        let plus = hex.leg_lengths(&p.retract(&d)).unwrap();
        d[k] = -h;
        let minus = hex.leg_lengths(&p.retract(&d)).unwrap();
        for i in 0..6 {
            let fd = (plus[i] - minus[i]) / (2.0 * h);
            assert!(
                (fd - j[(i, k)]).abs() < FD,
                "J[{i},{k}] {} vs {fd}",
                j[(i, k)]
            );
        }
    }
    let (v, w) = ([0.1, -0.05, 0.02], [0.3, -0.2, 0.5]);
    let rates = hex.length_rates(&p, &v, &w).unwrap();
    let twist = Vector6::new(v[0], v[1], v[2], w[0], w[1], w[2]);
    let expect = j * twist;
    let dt = 1e-6;
    let scaled = twist * dt;
    let step = |s: f64| {
        let d: [f64; 6] = core::array::from_fn(|i| s * scaled[i]);
        hex.leg_lengths(&p.retract(&d)).unwrap()
    };
    let (plus, minus) = (step(1.0), step(-1.0));
    for i in 0..6 {
        assert!((rates[i] - expect[i]).abs() < 1e-14);
        let fd = (plus[i] - minus[i]) / (2.0 * dt);
        assert!((fd - rates[i]).abs() < FD, "rate {i}: {} vs {fd}", rates[i]);
    }
}

/// The true pose at `t_s` of a machine-tool path about `centre`: at `amp = 1` a circle of
/// 50 mm radius at 1 Hz (0.31 m/s), ±10 mm in z, a 0.1 rad tilt precessing at 0.5 Hz and a
/// ±0.05 rad yaw at 0.25 Hz; `amp` scales every excursion.
fn trajectory(centre: [f64; 3], amp: f64, t_s: f64) -> Pose<f64> {
    use core::f64::consts::TAU;
    let (r, f) = (0.05 * amp, 1.0);
    let pos = [
        centre[0] + r * (TAU * f * t_s).cos(),
        centre[1] + r * (TAU * f * t_s).sin(),
        centre[2] + 0.01 * amp * (TAU * 0.5 * t_s).sin(),
    ];
    let tilt = 0.1 * amp;
    let rv = [
        tilt * (TAU * 0.5 * t_s).sin(),
        tilt * (TAU * 0.5 * t_s).cos(),
        0.05 * amp * (TAU * 0.25 * t_s).sin(),
    ];
    pose(pos, rv)
}

/// Follows the trajectory at 10 kHz for 2 s, each FK from the previous solution; returns the
/// largest iteration count, residual (m) and pose error.
fn follow(hex: &Hexapod<f64>, centre: [f64; 3], amp: f64) -> (usize, f64, f64) {
    let opts = FkOptions::default();
    let mut guess = trajectory(centre, amp, 0.0);
    let (mut it_max, mut res_max, mut err_max) = (0, 0.0f64, 0.0f64);
    for k in 0..20_000 {
        let truth = trajectory(centre, amp, f64::from(k) * 1e-4);
        let lengths = hex.leg_lengths(&truth).unwrap();
        let sol = hex.forward(&lengths, &guess, &opts).unwrap();
        it_max = it_max.max(sol.iterations);
        res_max = res_max.max(sol.residual_m);
        let e = sol.pose.error_from(&truth);
        err_max = err_max.max(e.iter().fold(0.0, |a, v| a.max(v.abs())));
        guess = sol.pose;
    }
    (it_max, res_max, err_max)
}

#[test]
fn forward_kinematics_follows_a_10_khz_circle_and_tilt() {
    let (hex, home) = generic();
    let (it, res, err) = follow(&hex, home.position_m(), 1.0);
    println!(
        "gough_stewart_6_6 10 kHz: max iterations {it}, max residual {res:.3e} m, max pose error {err:.3e}"
    );
    assert!(it <= FK_ITERATIONS_10KHZ, "{it} iterations");
    assert!(res < FK_RESIDUAL_F64_M, "residual {res:e} m");
    assert!(err < POSE_F64, "pose error {err:e}");
    // The Rubin camera hexapod has a stroke of ±14 mm: a tenth of the excursion.
    let p = preset("rubin_camera").unwrap();
    let hex = Hexapod::from_preset(p).unwrap();
    let (it, res, err) = follow(&hex, [0.0; 3], 0.1);
    println!(
        "rubin_camera 10 kHz: max iterations {it}, max residual {res:.3e} m, max pose error {err:.3e}"
    );
    assert!(it <= FK_ITERATIONS_10KHZ && res < FK_RESIDUAL_F64_M && err < POSE_F64);
}

#[test]
fn forward_kinematics_recovers_large_rotations_from_home() {
    for p in &PRESETS {
        let hex = Hexapod::<f64>::from_preset(p).unwrap();
        let home = p.home_pose::<f64>().unwrap();
        // A pose 0.3 rad of yaw and 0.15 rad of tilt away from the guess, and 30 mm off.
        let scale = if p.name == "gough_stewart_6_6" {
            1.0
        } else {
            0.2
        };
        let truth = home.retract(&[0.03, -0.02, 0.01, 0.15, -0.1, 0.3].map(|v| v * scale));
        let lengths = hex.leg_lengths(&truth).unwrap();
        let sol = hex.forward(&lengths, &home, &FkOptions::default()).unwrap();
        let e = sol.pose.error_from(&truth);
        assert!(
            e.iter().all(|v| v.abs() < POSE_F64),
            "{}: {e:?} after {} iterations",
            p.name,
            sol.iterations
        );
        assert!(sol.iterations >= 2 && sol.residual_m < FK_RESIDUAL_F64_M);
    }
}

#[test]
fn forward_kinematics_in_f32_meets_its_looser_tolerance() {
    let p = preset("gough_stewart_6_6").unwrap();
    let hex = Hexapod::<f32>::from_preset(p).unwrap();
    let home = p.home_pose::<f32>().unwrap();
    let truth = home.retract(&[0.02, -0.01, 0.03, 0.05, -0.04, 0.1]);
    let lengths = hex.leg_lengths(&truth).unwrap();
    let sol = hex.forward(&lengths, &home, &FkOptions::default()).unwrap();
    assert!(f64::from(sol.residual_m) <= FK_TOLERANCE_F32_M);
    let e = sol.pose.error_from(&truth);
    assert!(e.iter().all(|v| v.abs() < 2e-4), "{e:?}");
    // From the previous sample of a 10 kHz path (31 µm away).
    let next = truth.retract(&[3.1e-5, 0.0, 0.0, 1e-5, 0.0, 0.0]);
    let sol = hex
        .forward(
            &hex.leg_lengths(&next).unwrap(),
            &sol.pose,
            &FkOptions::default(),
        )
        .unwrap();
    assert!(sol.iterations <= FK_ITERATIONS_10KHZ, "{}", sol.iterations);
}

#[test]
fn forward_kinematics_errors_are_typed() {
    let (hex, home) = generic();
    let opts = FkOptions::default();
    let good = hex.leg_lengths(&home).unwrap();
    let mut nan = good;
    nan[3] = f64::NAN;
    assert!(matches!(
        hex.forward(&nan, &home, &opts),
        Err(Error::NonFinite { .. })
    ));
    let mut zero = good;
    zero[0] = 0.0;
    assert!(matches!(
        hex.forward(&zero, &home, &opts),
        Err(Error::InvalidParameter { .. })
    ));
    // Lengths no pose has (legs of 0.1 m and 3 m side by side).
    let impossible = [0.1, 3.0, 0.1, 3.0, 0.1, 3.0];
    match hex.forward(&impossible, &home, &opts) {
        Err(Error::KinematicsNotConverged {
            iterations,
            residual_m,
        }) => {
            assert!((1..=opts.max_iterations).contains(&iterations));
            assert!(residual_m > 0.1, "{residual_m}");
        }
        other => panic!("{other:?}"),
    }
    let tight = FkOptions {
        max_iterations: 1,
        ..opts
    };
    let far = hex
        .leg_lengths(&home.retract(&[0.05, 0.0, 0.0, 0.0, 0.0, 0.2]))
        .unwrap();
    assert!(matches!(
        hex.forward(&far, &home, &tight),
        Err(Error::KinematicsNotConverged { iterations: 1, .. })
    ));
    // The platform in the base plane: every leg horizontal, J has rank 3.
    let flat = pose([0.0, 0.0, 0.0], [0.0, 0.0, 0.0]);
    let flat_lengths = hex.leg_lengths(&flat).unwrap();
    match hex.forward(&flat_lengths, &flat, &opts) {
        Err(Error::SingularJacobian { condition }) => assert!(condition > 1e10, "{condition}"),
        other => panic!("{other:?}"),
    }
    let bad = FkOptions {
        tolerance_m: f64::NAN,
        ..opts
    };
    assert!(matches!(
        hex.forward(&good, &home, &bad),
        Err(Error::InvalidParameter { .. })
    ));
}

#[test]
fn poses_and_twists_refuse_nan() {
    let (hex, home) = generic();
    assert!(matches!(
        Pose::new([f64::NAN, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]),
        Err(Error::NonFinite { .. })
    ));
    assert!(matches!(
        Pose::new([0.0; 3], [0.0, 0.0, 0.0, f64::INFINITY]),
        Err(Error::NonFinite { .. })
    ));
    assert!(matches!(
        Pose::new([0.0; 3], [0.0, 0.0, 0.0, 0.0]),
        Err(Error::InvalidParameter { .. })
    ));
    assert!(matches!(
        hex.length_rates(&home, &[0.0, f64::NAN, 0.0], &[0.0; 3]),
        Err(Error::NonFinite { .. })
    ));
    let huge = Pose::new([1e300, 1e300, 1e300], [0.0, 0.0, 0.0, 1.0]).unwrap();
    assert!(matches!(
        hex.leg_lengths(&huge),
        Err(Error::NonFinite { .. })
    ));
}

/// Semi-regular hexagon: pairs at 0° / 120° / 240° ± `half_deg`, radius `r`, height `z`.
fn hexagon(r: f64, half_deg: f64, shift_deg: f64, z: f64) -> [[f64; 3]; 6] {
    core::array::from_fn(|i| {
        let centre = 120.0 * (i / 2) as f64 + shift_deg;
        let sign = if i % 2 == 0 { -1.0 } else { 1.0 };
        let a = (centre + sign * half_deg).to_radians();
        [r * a.cos(), r * a.sin(), z]
    })
}

#[test]
fn designs_are_validated() {
    let base = hexagon(0.6, 10.0, 0.0, 0.0);
    // Similar base and platform hexagons, corresponding corners joined: singular everywhere.
    let similar = base.map(|p| [0.5 * p[0], 0.5 * p[1], 0.0]);
    match Hexapod::<f64>::new(&base, &similar) {
        Err(Error::ArchitecturallySingular { condition }) => {
            assert!(condition > 1e10, "{condition}");
        }
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        Hexapod::<f32>::new(
            &base.map(|p| p.map(|v| v as f32)),
            &similar.map(|p| p.map(|v| v as f32))
        ),
        Err(Error::ArchitecturallySingular { .. })
    ));
    // The same hexagons with the platform pairs turned by 60° (the usual design): fine, and
    // coplanar joints on each side are allowed.
    let platform = hexagon(0.3, 15.0, 60.0, 0.0);
    let mut turned = platform;
    turned.rotate_right(1);
    assert!(Hexapod::<f64>::new(&base, &turned).is_ok());
    let mut twin = base;
    twin[4] = twin[1];
    assert!(matches!(
        Hexapod::<f64>::new(&twin, &turned),
        Err(Error::InvalidParameter { .. })
    ));
    let mut twin = turned;
    twin[5] = twin[0];
    assert!(matches!(
        Hexapod::<f64>::new(&base, &twin),
        Err(Error::InvalidParameter { .. })
    ));
    let mut line = base;
    line[2] = [
        0.5 * (line[0][0] + line[1][0]),
        0.5 * (line[0][1] + line[1][1]),
        0.0,
    ];
    assert!(matches!(
        Hexapod::<f64>::new(&line, &turned),
        Err(Error::InvalidParameter { .. })
    ));
    let mut nan = base;
    nan[3][2] = f64::NAN;
    assert!(matches!(
        Hexapod::<f64>::new(&nan, &turned),
        Err(Error::NonFinite { .. })
    ));
}

#[test]
fn condition_number_of_known_matrices() {
    let d = Matrix6::<f64>::from_diagonal(&Vector6::new(1.0, 2.0, 3.0, 4.0, 5.0, 8.0));
    assert!((condition_number(&d) - 8.0).abs() < 1e-12);
    let mut s = d;
    s[(5, 5)] = 0.0;
    assert!(condition_number(&s).is_infinite());
    s[(0, 0)] = f64::NAN;
    assert!(condition_number(&s).is_infinite());
}

/// Empirical covariance of `[δt, δθ]` (base frame) over `n` forward solutions of lengths
/// perturbed by `chol · N(0, I)`.
fn monte_carlo(
    hex: &Hexapod<f64>,
    truth: &Pose<f64>,
    chol: &Matrix6<f64>,
    n: usize,
) -> Matrix6<f64> {
    let lengths = Vector6::from(hex.leg_lengths(truth).unwrap());
    let mut rng = Normal(0x5EED_0001);
    let mut sum = Matrix6::zeros();
    let mut mean = Vector6::zeros();
    let opts = FkOptions::default();
    for _ in 0..n {
        let z = Vector6::from_fn(|_, _| rng.sample());
        let l = lengths + chol * z;
        let sol = hex.forward(&l.into(), truth, &opts).unwrap();
        let e = Vector6::from(sol.pose.error_from(truth));
        mean += e;
        sum += e * e.transpose();
    }
    let nf = n as f64;
    mean /= nf;
    (sum - mean * mean.transpose() * nf) / (nf - 1.0)
}

/// Largest relative variance error and largest absolute correlation error of `emp` against
/// `lin`.
fn agreement(emp: &Matrix6<f64>, lin: &Matrix6<f64>) -> (f64, f64) {
    let (mut var, mut cor) = (0.0f64, 0.0f64);
    for i in 0..6 {
        var = var.max((emp[(i, i)] / lin[(i, i)] - 1.0).abs());
        for k in 0..i {
            let re = emp[(i, k)] / (emp[(i, i)] * emp[(k, k)]).sqrt();
            let rl = lin[(i, k)] / (lin[(i, i)] * lin[(k, k)]).sqrt();
            cor = cor.max((re - rl).abs());
        }
    }
    (var, cor)
}

#[test]
fn pose_covariance_matches_monte_carlo() {
    let (hex, _) = generic();
    let truth = pose([0.02, -0.01, 0.71], [0.05, -0.04, 0.2]);
    // Legs: 2 µm encoder noise, correlated 0.3 with the neighbours, one leg noisier.
    let sigma = [2e-6, 2e-6, 2e-6, 2e-6, 2e-6, 5e-6];
    let cov_l = Matrix6::from_fn(|i, k| {
        let rho = match i.abs_diff(k) {
            0 => 1.0,
            1 | 5 => 0.3,
            _ => 0.0,
        };
        rho * sigma[i] * sigma[k]
    });
    let lin = hex.pose_covariance(&truth, &cov_l).unwrap();
    let chol = cov_l.cholesky().unwrap().l();
    let emp = monte_carlo(&hex, &truth, &chol, 100_000);
    let (var, cor) = agreement(&emp, &lin);
    println!(
        "Monte Carlo 1e5, correlated legs: variance within {:.2} %, correlation within {cor:.4}",
        100.0 * var
    );
    assert!(var < MC_VARIANCE_REL, "variance off by {var}");
    assert!(cor < MC_CORRELATION_ABS, "correlation off by {cor}");
    // Independent legs, through the diagonal form.
    let var_l = sigma.map(|s| s * s);
    let lin_d = hex.pose_covariance_diagonal(&truth, &var_l).unwrap();
    let chol_d = Matrix6::from_diagonal(&Vector6::from(sigma));
    let emp_d = monte_carlo(&hex, &truth, &chol_d, 100_000);
    let (var, cor) = agreement(&emp_d, &lin_d);
    println!(
        "Monte Carlo 1e5, independent legs: variance within {:.2} %, correlation within {cor:.4}",
        100.0 * var
    );
    assert!(var < MC_VARIANCE_REL && cor < MC_CORRELATION_ABS);
}

#[test]
fn pose_covariance_refuses_bad_inputs() {
    let (hex, home) = generic();
    let mut asym = Matrix6::identity() * 1e-12;
    asym[(0, 1)] = 1e-13;
    assert!(matches!(
        hex.pose_covariance(&home, &asym),
        Err(Error::NotSymmetric { .. })
    ));
    assert!(matches!(
        hex.pose_covariance_diagonal(&home, &[1e-12, -1e-12, 1e-12, 1e-12, 1e-12, 1e-12]),
        Err(Error::NotPositiveDefinite { .. })
    ));
    assert!(matches!(
        hex.pose_covariance_diagonal(&home, &[1e-12, f64::NAN, 1e-12, 1e-12, 1e-12, 1e-12]),
        Err(Error::NonFinite { .. })
    ));
    let flat = pose([0.0; 3], [0.0; 3]);
    assert!(matches!(
        hex.pose_covariance_diagonal(&flat, &[1e-12; 6]),
        Err(Error::SingularJacobian { .. })
    ));
    // J⁻¹ Σ J⁻ᵀ with Σ = J Jᵀ gives the identity back.
    let j = hex.jacobian(&home).unwrap();
    let back = hex.pose_covariance(&home, &(j * j.transpose())).unwrap();
    assert!((back - Matrix6::identity()).amax() < 1e-12);
}

#[test]
fn forward_track_restarts_from_the_last_good_row() {
    let (hex, home) = generic();
    let poses: Vec<Pose<f64>> = (0..5)
        .map(|k| trajectory(home.position_m(), 1.0, f64::from(k) * 1e-3))
        .collect();
    let mut rows: Vec<[f64; 6]> = poses.iter().map(|p| hex.leg_lengths(p).unwrap()).collect();
    rows[2][1] = f64::NAN;
    let mut out = vec![Err(Error::InvalidTimeStep); rows.len()];
    hex.forward_track(&rows, &home, &FkOptions::default(), &mut out)
        .unwrap();
    assert!(matches!(out[2], Err(Error::NonFinite { .. })));
    for k in [0, 1, 3, 4] {
        let sol = out[k].as_ref().unwrap();
        let e = sol.pose.error_from(&poses[k]);
        assert!(e.iter().all(|v| v.abs() < POSE_F64), "row {k}: {e:?}");
    }
    // Row 3 started from row 1's pose (2 ms away), not from the failed row or from home.
    assert!(out[3].as_ref().unwrap().iterations <= FK_ITERATIONS_10KHZ);
    let bad = FkOptions {
        max_iterations: 0,
        ..FkOptions::default()
    };
    assert!(matches!(
        hex.forward_track(&rows, &home, &bad, &mut out),
        Err(Error::InvalidParameter { .. })
    ));
    let mut short = vec![Err(Error::InvalidTimeStep); 2];
    assert!(matches!(
        hex.forward_track(&rows, &home, &FkOptions::default(), &mut short),
        Err(Error::LengthMismatch {
            expected: 5,
            got: 2
        })
    ));
}

mod props {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(128))]

        /// Anywhere in a ±60 mm, ±0.25 rad box about home, on every preset scaled to its
        /// stroke: FK from home returns the pose, and the pose covariance is symmetric and
        /// positive definite.
        #[test]
        fn fk_round_trip_and_covariance_is_spd(
            d in prop::array::uniform6(-1.0..1.0_f64),
            which in 0..3usize,
            sigma_um in 0.1..20.0_f64,
        ) {
            let p = &PRESETS[which];
            let hex = Hexapod::<f64>::from_preset(p).unwrap();
            let home = p.home_pose::<f64>().unwrap();
            let scale = if p.name == "gough_stewart_6_6" { 1.0 } else { 0.15 };
            let delta: [f64; 6] = core::array::from_fn(|i| {
                scale * d[i] * if i < 3 { 0.06 } else { 0.25 }
            });
            let truth = home.retract(&delta);
            let lengths = hex.leg_lengths(&truth).unwrap();
            let sol = hex.forward(&lengths, &home, &FkOptions::default()).unwrap();
            let e = sol.pose.error_from(&truth);
            prop_assert!(e.iter().all(|v| v.abs() < POSE_F64), "{:?}", e);
            let var = (sigma_um * 1e-6).powi(2);
            let cov = hex.pose_covariance_diagonal(&truth, &[var; 6]).unwrap();
            prop_assert_eq!(cov, cov.transpose());
            prop_assert!(cov.cholesky().is_some());
        }
    }
}
