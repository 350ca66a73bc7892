//! Hexapod kinematics (`strut_kf::hexapod`): forward kinematics from the previous pose of a
//! 10 kHz trajectory (the controller's per-sample case), inverse kinematics and the pose
//! covariance, for `f64` and `f32`, on the `gough_stewart_6_6` preset.
//!
//! The trajectory is the one of `crates/strut-kf/tests/hexapod.rs` (50 mm circle at 1 Hz,
//! 0.1 rad precessing tilt); the lengths of 256 consecutive samples are precomputed and each
//! iteration solves the next one from the previous solution. Nothing is asserted. Run:
//! `cargo bench -p strut-benches --bench hexapod`.
#![allow(missing_docs)]

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{RealField, UnitQuaternion, Vector3};
use strut_benches::c;
use strut_kf::hexapod::{FkOptions, Hexapod, Pose, preset};

const SAMPLES: usize = 256;

/// Pose at sample `k` of the 10 kHz path about the preset's home (0, 0, 0.7 m).
fn pose<T: RealField + Copy>(k: usize) -> Pose<T> {
    use std::f64::consts::TAU;
    let t = k as f64 * 1e-4;
    let pos = Vector3::new(
        0.05 * (TAU * t).cos(),
        0.05 * (TAU * t).sin(),
        0.7 + 0.01 * (TAU * 0.5 * t).sin(),
    );
    let rv = Vector3::new(
        0.1 * (TAU * 0.5 * t).sin(),
        0.1 * (TAU * 0.5 * t).cos(),
        0.0,
    );
    let q = UnitQuaternion::from_scaled_axis(rv.map(c::<T>));
    Pose::from_parts(pos.map(c::<T>), q).expect("finite pose")
}

fn kinematics<T: RealField + Copy>(cr: &mut Criterion, ty: &str) {
    let hex = Hexapod::<T>::from_preset(preset("gough_stewart_6_6").expect("preset"))
        .expect("valid preset");
    let poses: Vec<Pose<T>> = (0..SAMPLES).map(pose).collect();
    let lengths: Vec<[T; 6]> = poses
        .iter()
        .map(|p| hex.leg_lengths(p).expect("reachable"))
        .collect();
    let opts = FkOptions::default();
    let mut g = cr.benchmark_group(format!("hexapod_{ty}"));
    g.warm_up_time(Duration::from_millis(500));
    g.measurement_time(Duration::from_secs(2));

    let mut k = 0usize;
    let mut guess = poses[0];
    g.bench_function("forward_from_previous", |b| {
        b.iter(|| {
            k = (k + 1) % SAMPLES;
            if k == 0 {
                guess = poses[0];
            }
            let sol = hex
                .forward(black_box(&lengths[k]), &guess, &opts)
                .expect("converges");
            guess = sol.pose;
            black_box(sol.iterations)
        });
    });
    g.bench_function("inverse", |b| {
        b.iter(|| black_box(hex.leg_lengths(black_box(&poses[7]))));
    });
    let var = [c::<T>(4e-12); 6];
    g.bench_function("pose_covariance_diagonal", |b| {
        b.iter(|| black_box(hex.pose_covariance_diagonal(black_box(&poses[7]), &var)));
    });
    g.finish();
}

fn benches(cr: &mut Criterion) {
    kinematics::<f64>(cr, "f64");
    kinematics::<f32>(cr, "f32");
}

criterion_group!(hexapod_benches, benches);
criterion_main!(hexapod_benches);
