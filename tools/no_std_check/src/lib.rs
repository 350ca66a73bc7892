//! no_std proof of `strut-kf`: instantiates the public per-sample types and functions for
//! `f32` and `f64` and exports them as `extern "C"` entry points of a staticlib, so that a
//! build for `thumbv7em-none-eabihf` monomorphises and code-generates all of them.
//!
//! Every input passes through [`black_box`] and every result is folded into the returned
//! value, so the optimiser can neither constant-fold a call nor drop it. Errors are folded in
//! as NaN (nothing here may panic on data).
#![no_std]
// The same allowances as the workspace's lint table (this crate is outside it).
#![warn(missing_docs, clippy::pedantic)]
#![allow(
    clippy::many_single_char_names,
    clippy::similar_names,
    clippy::cast_precision_loss,
    clippy::doc_markdown,
    clippy::missing_errors_doc
)]

use core::hint::black_box;

use nalgebra::{RealField, SMatrix, SVector};
use strut_kf::sensor::accel::{AccelErrorModel, AccelNoise, AxisConditions, BiasDrift};
use strut_kf::sensor::allan::{self, AdevPoint, NoiseType};
use strut_kf::sensor::calibrate::{self, Segment, StaticDetector};
use strut_kf::strut::fusion::{FusionConfig, StrutFusion};
use strut_kf::hexapod::{self, FkOptions, FkSolution, Hexapod, Legs, Pose};
use strut_kf::sensor::integrate::{self, Grid, Rule, StreamingIntegrator};
use strut_kf::filter::kalman::{FixedModel, KalmanFilter};
use strut_kf::strut::metrics;
use strut_kf::sensor::quantisers::{Adc, Encoder};
use strut_kf::filter::steady_state::{SteadyStateFilter, solve_dare};
use strut_kf::{Result, models, smoother};

/// `f64` constant in the scalar of the filter.
fn c<T: RealField + Copy>(v: f64) -> T {
    nalgebra::convert(v)
}

/// The value of a result, or NaN for an error.
fn val<T: RealField + Copy>(r: Result<T>) -> T {
    r.unwrap_or_else(|_| c(f64::NAN))
}

/// The generic Kalman filter, the models and the steady-state filter.
#[allow(non_snake_case)]
fn exercise_filters<T: RealField + Copy>(z: T) -> Result<T> {
    let dt: T = black_box(c(1e-3));
    let F = models::paper_f(dt)?;
    let Q = models::paper_q(dt, black_box(c(0.09)))?;
    let _ = models::paper_q_printed(dt, c(0.09))?;
    let (f2, q2) = models::constant_velocity(dt, c(1.0))?;
    let (_, q2d) = models::constant_velocity_discrete(dt, c(1.0))?;
    let (f3, q3) = models::constant_acceleration(dt, c(1.0))?;
    let (_, q3d) = models::constant_acceleration_discrete(dt, c(1.0))?;
    let r: T = c(9e-12);
    let H = SMatrix::<T, 1, 3>::new(T::one(), T::zero(), T::zero());
    let R = SMatrix::<T, 1, 1>::new(r);
    let p0 = SMatrix::<T, 3, 3>::from_diagonal(&SVector::<T, 3>::new(c(1e-6), c(4e-5), c(3e-4)));

    let mut kf = KalmanFilter::<T, 3, 1>::new(SVector::zeros(), p0)?;
    kf.set_gate(Some(c(25.0)))?;
    kf.predict(&F, &Q)?;
    let inn = kf.update(&SVector::<T, 1>::new(z), &H, &R)?;
    kf.predict_with_control(
        &F,
        &Q,
        &SMatrix::<T, 3, 1>::new(dt * dt * c(0.5), dt, T::zero()),
        &SVector::<T, 1>::new(black_box(c(0.5))),
    )?;
    let inn_s = kf.update_scalar(z, &H, r)?;
    kf.predict(&F, &Q)?;
    let inn_u = kf.update_unit(z, 0, r)?;
    let inn_m = kf.update_masked(&SVector::<T, 1>::new(z), &[true], &H, &R)?;
    let mut acc = inn.nis + inn_s.log_likelihood + inn_u.y[0] + inn_m.s[(0, 0)];
    acc += kf.x()[0] + kf.p()[(0, 0)] + kf.last_gain()[0];

    // Two measurements per update (M = 2), other models.
    let mut kf2 = KalmanFilter::<T, 2, 2>::new(SVector::zeros(), SMatrix::identity())?;
    kf2.predict(&f2, &(q2 + q2d))?;
    let inn2 = kf2.update(
        &SVector::<T, 2>::new(z, -z),
        &SMatrix::identity(),
        &SMatrix::<T, 2, 2>::identity(),
    )?;
    let inn2m = kf2.update_masked(
        &SVector::<T, 2>::new(z, c(f64::NAN)),
        &[true, false],
        &SMatrix::identity(),
        &SMatrix::<T, 2, 2>::identity(),
    )?;
    acc += inn2.nis + inn2m.nis;
    let mut kf3 = KalmanFilter::<T, 3, 1>::new(SVector::zeros(), SMatrix::identity())?;
    kf3.predict(&f3, &(q3 + q3d))?;
    acc += kf3.update_unit(z, 1, c(1.0))?.nis;
    // The fast path with a model validated once.
    let model = FixedModel::new(F, Q)?;
    acc += kf.step_unit(&model, z, 0, r)?.log_likelihood();

    // Steady state.
    let (p_inf, k_inf) = solve_dare(&F, &Q, &H, &R, 10_000, c(1e-6))?;
    let mut ss = SteadyStateFilter::new(&F, &Q, &H, &R, SVector::zeros())?;
    let y = ss.step(&SVector::<T, 1>::new(z))?;
    ss.predict_only();
    ss.set_x(*ss.x())?;
    let zs = [SVector::<T, 1>::new(z); 3];
    let mut xs_ss = [SVector::<T, 3>::zeros(); 3];
    ss.filter_into(&zs, &mut xs_ss)?;
    acc += xs_ss[2][0];
    acc += y[0] + p_inf[(0, 0)] + k_inf[0] + ss.gain()[0] + ss.p_prior()[(1, 1)] + ss.x()[0];

    // RTS smoother over caller storage (3 nodes).
    let fs = [F; 2];
    let xp = [*kf.x(); 3];
    let pp = [*kf.p() + Q; 3];
    let xq = [*kf.x(); 3];
    let pq = [*kf.p(); 3];
    let mut xs = [SVector::<T, 3>::zeros(); 3];
    let mut ps = [SMatrix::<T, 3, 3>::zeros(); 3];
    smoother::rts_smooth(&fs, &xp, &pp, &xq, &pq, &mut xs, &mut ps)?;
    acc += xs[0][0] + ps[0][(0, 0)];
    Ok(acc)
}

/// The streaming fusion filter of the paper.
fn exercise_fusion<T: RealField + Copy>(z: T) -> Result<T> {
    let mut f = StrutFusion::<T>::new(FusionConfig::paper())?;
    f.fix_encoder(0, z)?;
    let mut acc = T::zero();
    for k in 1..=20u64 {
        let t = k * 1_000_000;
        let e = f.step_accel(t, black_box(z * c(0.1)))?;
        acc += e.position_m;
        if k % 5 == 0 {
            acc += f.fix_encoder(t, z)?.nis;
        }
    }
    f.advance_to(21_000_000)?;
    let e = f.estimate();
    acc += e.position_m + e.sigma_position_m + e.velocity_mps + e.accel_bias_mps2;
    acc += f.covariance()[(0, 0)] + f.state()[1];
    let _ = (f.config(), f.counters(), f.is_initialised(), f.time_ns());
    f.reset()?;
    Ok(acc)
}

/// Accelerometer error model, DAQ/encoder quantisers, integration.
fn exercise_sensors<T: RealField + Copy>(z: T) -> Result<T> {
    let dt: T = c(1e-3);
    let model = AccelErrorModel::<T>::paper_rig(dt)?;
    model.validate()?;
    let cond = AxisConditions::at_temperature(c(293.15));
    let noise = AccelNoise::<T>::white_from_sample_sigma(c(0.3), dt)?;
    let mut drift = BiasDrift::stationary(&noise, z)?;
    drift.step(&noise, dt, z, -z)?;
    let m = model.measure(z, &cond, T::zero())?;
    let mn = model.measure_noisy(z, &cond, dt, &mut drift, z, z, z)?;
    let corr = model.correct(m, &cond, T::zero())?;
    let mut buf_in = [z; 8];
    buf_in[3] = m;
    let mut buf_out = [T::zero(); 8];
    model.correct_slice(&buf_in, &cond, &mut buf_out)?;
    let mut acc = mn + corr + buf_out[3] + model.gravity_error_mps2();
    acc += model.delta_a_p_mps2(z, c(300.0)) + noise.white_mps2(dt, z)? + drift.total_mps2();
    let _ = AccelErrorModel::<T>::ideal();
    let _ = BiasDrift::<T>::new();

    let adc = Adc::<T>::paper_rig(c(0.1))?;
    let s = adc.quantise_mps2(z)?;
    let (a, _sat) = adc.sample_mps2(z)?;
    acc += adc.code_to_mps2(s.code) + a + adc.quantisation_noise_mps2();
    let enc = Encoder::<T>::paper_rig();
    let n = enc.count(z * c(0.01))?;
    acc += enc.position_m(n) + enc.sample_m(z * c(0.01))? + enc.quantisation_noise_m();

    let mut vel = [T::zero(); 8];
    let mut pos = [T::zero(); 8];
    let grid = Grid::Uniform { dt_s: dt };
    integrate::double_integrate(
        &buf_in,
        grid,
        T::zero(),
        T::zero(),
        Rule::Simpson,
        &mut vel,
        &mut pos,
    )?;
    integrate::cumulative(&buf_in, grid, T::zero(), Rule::Trapezoid, &mut vel)?;
    let mut si = StreamingIntegrator::new(Rule::Simpson, T::zero(), T::zero())?;
    for (k, &a) in buf_in.iter().enumerate() {
        let (v, p) = si.push(dt * c(k as f64), a)?;
        acc += v + p;
    }
    si.reset_velocity();
    let (sv, sp) = integrate::random_walk_sigma_velocity_position(z, c(1.0));
    Ok(acc + pos[7] + vel[7] + sv + sp + si.position_m() + si.velocity_mps())
}

/// The f64-only, allocation-free analysis functions (metrics, Allan, calibration).
fn exercise_analysis(z: f64) -> Result<f64> {
    let t = [0u64, 1_000_000, 2_000_000, 3_000_000];
    let est = [z, z + 1e-6, z - 1e-6, z];
    let stats = metrics::compare_to_reference(&t, &est, &t, &[z; 4], None, 10_000_000)?;
    let mut acc = stats.std + stats.rms;

    let mut freq = [0.0f64; 64];
    for (k, v) in freq.iter_mut().enumerate() {
        *v = z * ((k * 7 % 13) as f64 - 6.0);
    }
    let mut phase = [0.0f64; 65];
    allan::freq_to_phase(&freq, 1000.0, &mut phase)?;
    let p = allan::oadev_phase_m(&phase, 1000.0, 2)?;
    let mut taus = [0.0f64; 8];
    let nt = allan::octave_taus(freq.len(), 1000.0, &mut taus)?;
    let mut pts = [AdevPoint {
        tau_s: 0.0,
        m: 1,
        adev: 0.0,
        adev_err: 0.0,
        n: 0,
    }; 8];
    let np = allan::oadev_freq_into(&freq, 1000.0, &taus[..nt], &mut phase, &mut pts)?;
    let edf = allan::edf_oadev(phase.len(), 2, NoiseType::WhiteFm);
    let (lo, hi) = allan::adev_ci(p.adev, edf, 1.0);
    acc += p.adev + lo + hi + pts[np.saturating_sub(1)].adev;
    if let Ok(terms) = allan::fit_noise_terms(&pts[..np], freq.len()) {
        black_box(terms);
    }

    let det = StaticDetector {
        window: 4,
        threshold_mps2_sq: 1.0,
        min_len: 4,
    };
    let mut segs = [Segment::default(); 4];
    let ns = calibrate::detect_static(&freq, &det, &mut segs)?;
    let m = calibrate::static_mean(&freq, &segs[..ns])?;
    acc += m.value + calibrate::delta_a_p_from_static(&freq, &segs[..ns], 1.0)?.std_unc;
    Ok(acc)
}

/// Hexapod kinematics: presets, inverse and forward kinematics, Jacobian, pose covariance.
fn exercise_hexapod<T: RealField + Copy>(z: T) -> Result<T> {
    let preset =
        black_box(hexapod::preset("gough_stewart_6_6")).ok_or(strut_kf::Error::NotFound {
            what: "hexapod preset",
        })?;
    let hex = Hexapod::<T>::from_preset(preset)?;
    let _ = hexapod::PRESETS.len();
    let home = preset.home_pose::<T>()?;
    let pose = Pose::new(
        [z * c(0.01), T::zero(), c(0.7)],
        [T::zero(), T::zero(), T::zero(), T::one()],
    )?;
    let legs: Legs<T> = hex.inverse(&pose)?;
    let rates = hex.length_rates(
        &pose,
        &[z, T::zero(), T::zero()],
        &[T::zero(), z, T::zero()],
    )?;
    let sol: FkSolution<T> = hex.forward(&legs.lengths_m, &home, &FkOptions::default())?;
    let mut track = [Err(strut_kf::Error::InvalidTimeStep); 2];
    let opts = FkOptions::<T>::default();
    opts.validate()?;
    hex.forward_track(&[legs.lengths_m; 2], &home, &opts, &mut track)?;
    let tracked = track[1].map_or(c(f64::NAN), |s| s.residual_m);
    let j = hex.jacobian(&sol.pose)?;
    let cond = hexapod::condition_number(&j) + hex.condition_number(&pose)?;
    let cov = hex.pose_covariance(&sol.pose, &(j * j.transpose()))?;
    let cov_d = hex.pose_covariance_diagonal(&sol.pose, &[c(1e-12); 6])?;
    let range = preset.leg_range_m::<T>()?;
    let back = Hexapod::new(&hex.base_joints_m(), &hex.platform_joints_m())?;
    let e = sol.pose.retract(&[z; 6]).error_from(&sol.pose);
    let p = Pose::from_parts(nalgebra::Vector3::new(z, z, z), sol.pose.orientation())?;
    Ok(legs.directions[0][0]
        + rates[1]
        + sol.residual_m
        + sol.condition
        + cond
        + cov[(0, 0)]
        + cov_d[(5, 5)]
        + range[0][1]
        + back.leg_lengths(&home)?[2]
        + e[3]
        + p.position_m()[0]
        + p.quat_xyzw()[3]
        + hexapod::cond_limit::<T>()
        + tracked)
}

/// The hexapod's lockstep fusion: six leg filters, compensation, FK and pose covariance.
fn exercise_hexapod_fusion<T: RealField + Copy>(z: T) -> Result<T> {
    use strut_kf::hexapod::fusion::{HexapodFusion, LegSetup, axial_accelerations, tool_point};
    let preset =
        black_box(hexapod::preset("gough_stewart_6_6")).ok_or(strut_kf::Error::NotFound {
            what: "hexapod preset",
        })?;
    let hex = Hexapod::<T>::from_preset(preset)?;
    let home = preset.home_pose::<T>()?;
    let lengths = hex.leg_lengths(&home)?;
    let legs: [LegSetup<T>; 6] = core::array::from_fn(|i| LegSetup {
        config: FusionConfig::paper(),
        encoder_latency_ns: 0,
        home_length_m: lengths[i],
        sensor_offset_m: z,
    });
    let mut f = HexapodFusion::new(hex, &legs, home)?;
    let g: [T; 6] = core::array::from_fn(|_| c(8.5));
    let valid = [true; 6];
    let _ = f.encoder(0, &[z; 6], &valid);
    let _ = f.accel(1_000_000, &g, &valid);
    let _ = f.encoder(2_000_000, &[z; 6], &valid);
    let out = f.accel(2_000_000, &g, &valid).or_else(|| f.finish());
    let a = axial_accelerations(&hex, &home, &[z; 6], &g, &[z; 6])?;
    let (p, cov) = tool_point(&home, &nalgebra::Matrix6::identity(), &[z, z, c(0.1)]);
    Ok(a[0] + p[2] + cov[(0, 0)] + out.map_or(z, |e| e.covariance[(0, 0)] + e.twist[0]))
}

/// Runs every generic path for `T`.
fn exercise<T: RealField + Copy>(z: T) -> T {
    let z = black_box(z);
    black_box(
        val(exercise_filters(z))
            + val(exercise_fusion(z))
            + val(exercise_sensors(z))
            + val(exercise_hexapod(z))
            + val(exercise_hexapod_fusion(z)),
    )
}

/// Entry point: every generic path of strut-kf instantiated for `f32`.
#[unsafe(no_mangle)]
pub extern "C" fn strut_kf_check_f32(z: f32) -> f32 {
    exercise::<f32>(z)
}

/// Entry point: every generic path of strut-kf instantiated for `f64`, and the f64-only
/// analysis functions.
#[unsafe(no_mangle)]
pub extern "C" fn strut_kf_check_f64(z: f64) -> f64 {
    exercise::<f64>(z) + exercise_analysis(black_box(z)).unwrap_or(f64::NAN)
}

/// Entry point: one predict + encoder fix of a caller-owned `f32` filter (the controller's
/// per-sample path), returning the NIS or NaN on error. (Called from Rust firmware; the
/// filter is an opaque object to C.)
#[allow(improper_ctypes_definitions)]
#[unsafe(no_mangle)]
pub extern "C" fn strut_kf_step_f32(
    kf: &mut KalmanFilter<f32, 3, 1>,
    f: &SMatrix<f32, 3, 3>,
    q: &SMatrix<f32, 3, 3>,
    z_m: f32,
) -> f32 {
    match kf.predict(f, q) {
        Ok(()) => kf.update_unit(z_m, 0, 9e-12).map_or(f32::NAN, |i| i.nis),
        Err(_) => f32::NAN,
    }
}

/// Bare-metal targets have no unwinding runtime: stop here (nothing above panics on data).
#[cfg(not(test))]
#[panic_handler]
fn panic(_info: &core::panic::PanicInfo<'_>) -> ! {
    loop {
        core::hint::spin_loop();
    }
}
