//! No heap allocation in a 6-leg step of `hexapod::fusion::HexapodFusion` (issue 17) and in
//! the block kernel of `step_unit` (a counting global allocator, `tests/counting`; a test
//! binary of its own, one test: the count is process-wide between `start_counting` and
//! `stop_counting`, so a second test running beside it would add its allocations).
#![allow(unsafe_code)]

use nalgebra::{SMatrix, SVector};
use strut_kf::kalman::{FixedModel, KalmanFilter};

mod counting;
use counting::{start_counting, stop_counting};

/// Six leg filters, forward kinematics, twist and pose covariance every sample; then the
/// block kernel of `step_unit` (`N = 9`, three 3-state axes).
#[test]
fn hexapod_fusion_step_does_not_allocate() {
    use strut_kf::hexapod::fusion::{HexapodFusion, LegSetup};
    use strut_kf::hexapod::{Hexapod, preset};
    use strut_kf::strut::fusion::FusionConfig;

    let p = preset("gough_stewart_6_6").unwrap();
    let hex = Hexapod::<f64>::from_preset(p).unwrap();
    let home = p.home_pose::<f64>().unwrap();
    let home_l = hex.leg_lengths(&home).unwrap();
    let legs: [LegSetup<f64>; 6] = core::array::from_fn(|i| LegSetup {
        config: FusionConfig::paper(),
        encoder_latency_ns: 0,
        home_length_m: home_l[i],
        sensor_offset_m: 0.05,
    });
    let mut fusion = HexapodFusion::new(hex, &legs, home).unwrap();
    // 10 kHz, a slow circle with a tilt: the lengths precomputed, the specific forces those of
    // the legs at rest against gravity (what the compensation removes again).
    let steps = 2000_usize;
    let lengths: Vec<[f64; 6]> = (0..steps)
        .map(|k| {
            let t = k as f64 * 1e-4;
            let pose = home.retract(&[
                0.02 * (6.0 * t).sin(),
                0.02 * (6.0 * t).cos() - 0.02,
                0.0,
                0.02 * t,
                0.0,
                0.0,
            ]);
            hex.leg_lengths(&pose).unwrap()
        })
        .collect();
    let valid = [true; 6];
    let before = start_counting();
    let mut poses = 0;
    for (k, l) in lengths.iter().enumerate() {
        let t_ns = k as u64 * 100_000;
        let ext: [f64; 6] = core::array::from_fn(|i| l[i] - home_l[i]);
        poses += usize::from(fusion.encoder(t_ns, &ext, &valid).is_some());
        poses += usize::from(fusion.accel(t_ns, &[-8.5; 6], &valid).is_some());
    }
    let allocated = stop_counting(before);
    assert!(poses >= steps - 1, "{poses} poses");
    assert_eq!(allocated, 0, "allocations in the hexapod step");

    let (f9, q9) = (
        SMatrix::<f64, 9, 9>::from_fn(|i, j| match (i / 3 == j / 3, j.checked_sub(i)) {
            (true, Some(0)) => 1.0,
            (true, Some(1)) => 1e-4,
            (true, Some(2)) => 5e-9,
            _ => 0.0,
        }),
        SMatrix::<f64, 9, 9>::identity() * 1e-12,
    );
    let model = FixedModel::new(f9, q9).unwrap();
    let mut kf =
        KalmanFilter::<f64, 9, 1>::new(SVector::zeros(), SMatrix::identity() * 1e-6).unwrap();
    let before = start_counting();
    let mut acc = 0.0;
    for k in 0..1000 {
        acc += kf
            .step_unit(&model, 1e-6 * f64::from(k), 3 * (k % 3) as usize, 9e-12)
            .unwrap()
            .nis;
    }
    assert_eq!(
        stop_counting(before),
        0,
        "allocations in the N = 9 fast path"
    );
    assert!(acc.is_finite());
}
