//! Per-step cost of the Kalman-filter core on the paper's 3-state model (dt = 1 ms, encoder
//! fix `H = [1 0 0]`, `R = 9e-12 m²` every step), against the anchors timed in the same run:
//! a hand-written nalgebra step, adskalman 0.16 (Joseph), kfilter 0.5 and minikalman 0.7 (f32).
//!
//! One criterion iteration is one predict + one update with a new measurement; the filter's
//! state carries over from iteration to iteration, as in a controller loop.
#![allow(missing_docs, non_snake_case)]

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::{RealField, SMatrix, SVector};
use strut_benches::{
    NaiveKf, Z_LEN, multi_axis_model, multi_axis_p0, paper_model, paper_p0, z_stream,
};
use strut_kf::filter::kalman::{FixedModel, KalmanFilter};
use strut_kf::filter::steady_state::SteadyStateFilter;

const MASK: usize = Z_LEN - 1;

fn strut_kf_variants<T: RealField + Copy>(c: &mut Criterion, ty: &str) {
    let (F, Q, H, r) = paper_model::<T>();
    let R = SMatrix::<T, 1, 1>::new(r);
    let zs = z_stream::<T>();
    let mut g = c.benchmark_group(format!("paper3_{ty}"));

    let mut kf = KalmanFilter::<T, 3, 1>::new(SVector::zeros(), paper_p0()).unwrap();
    let mut k = 0usize;
    g.bench_function("strut_kf_update", |b| {
        b.iter(|| {
            let z = SVector::<T, 1>::new(zs[k & MASK]);
            k = k.wrapping_add(1);
            let _ = black_box(kf.predict(black_box(&F), black_box(&Q)));
            black_box(kf.update(black_box(&z), black_box(&H), black_box(&R)))
        });
    });

    let mut kf = KalmanFilter::<T, 3, 1>::new(SVector::zeros(), paper_p0()).unwrap();
    g.bench_function("strut_kf_update_scalar", |b| {
        b.iter(|| {
            let z = zs[k & MASK];
            k = k.wrapping_add(1);
            let _ = black_box(kf.predict(black_box(&F), black_box(&Q)));
            black_box(kf.update_scalar(black_box(z), black_box(&H), black_box(r)))
        });
    });

    let mut kf = KalmanFilter::<T, 3, 1>::new(SVector::zeros(), paper_p0()).unwrap();
    g.bench_function("strut_kf_update_unit", |b| {
        b.iter(|| {
            let z = zs[k & MASK];
            k = k.wrapping_add(1);
            let _ = black_box(kf.predict(black_box(&F), black_box(&Q)));
            black_box(kf.update_unit(black_box(z), 0, black_box(r)))
        });
    });

    let mut kf = KalmanFilter::<T, 3, 1>::new(SVector::zeros(), paper_p0()).unwrap();
    g.bench_function("strut_kf_predict_update_unit", |b| {
        b.iter(|| {
            let z = zs[k & MASK];
            k = k.wrapping_add(1);
            black_box(kf.predict_update_unit(
                black_box(&F),
                black_box(&Q),
                black_box(z),
                0,
                black_box(r),
            ))
        });
    });

    // The fast path: the model validated once, predict + encoder fix in one pass.
    let model = FixedModel::new(F, Q).unwrap();
    let mut kf = KalmanFilter::<T, 3, 1>::new(SVector::zeros(), paper_p0()).unwrap();
    g.bench_function("strut_kf_step_unit_fixed", |b| {
        b.iter(|| {
            let z = zs[k & MASK];
            k = k.wrapping_add(1);
            black_box(kf.step_unit(black_box(&model), black_box(z), 0, black_box(r)))
        });
    });

    let mut ss = SteadyStateFilter::new(&F, &Q, &H, &R, SVector::zeros()).unwrap();
    g.bench_function("strut_kf_steady_state", |b| {
        b.iter(|| {
            let z = SVector::<T, 1>::new(zs[k & MASK]);
            k = k.wrapping_add(1);
            black_box(ss.step(black_box(&z)))
        });
    });

    // The steady-state filter over a recording (state in registers): one iteration = one
    // block of Z_LEN samples; criterion's throughput gives the time a sample.
    let zv: Vec<SVector<T, 1>> = zs.iter().map(|&z| SVector::<T, 1>::new(z)).collect();
    let mut xs = vec![SVector::<T, 3>::zeros(); zv.len()];
    g.throughput(Throughput::Elements(zv.len() as u64));
    g.bench_function("strut_kf_steady_state_batch", |b| {
        b.iter(|| {
            ss.filter_into(black_box(&zv), &mut xs).unwrap();
            black_box(&xs);
        });
    });
    g.throughput(Throughput::Elements(1));

    let mut naive = NaiveKf {
        x: SVector::zeros(),
        p: paper_p0(),
    };
    g.bench_function("naive_smatrix", |b| {
        b.iter(|| {
            let z = zs[k & MASK];
            k = k.wrapping_add(1);
            naive.step(
                black_box(&F),
                black_box(&Q),
                black_box(&H),
                black_box(r),
                black_box(z),
            );
            black_box(&naive.x);
        });
    });
    g.finish();
}

fn anchors_f64(c: &mut Criterion) {
    let (F, Q, H, r) = paper_model::<f64>();
    let p0 = paper_p0::<f64>();
    let zs = z_stream::<f64>();
    let mut g = c.benchmark_group("paper3_f64");
    let mut k = 0usize;

    // adskalman 0.16 (nalgebra 0.33), Joseph-form update (its default `step`).
    {
        let mut ads = strut_benches::ads::Paper::new();
        g.bench_function("adskalman_joseph", |b| {
            b.iter(|| {
                let z = zs[k & MASK];
                k = k.wrapping_add(1);
                black_box(ads.step(black_box(z)))
            });
        });
    }

    // kfilter 0.5 (nalgebra 0.34): `Kalman1M`, textbook update with an explicit inverse of S.
    {
        use kfilter::{Kalman1M, KalmanFilter as _, KalmanPredict};
        use na34::{Matrix1, Matrix1x3, Matrix3, Vector3};
        let mut kf = Kalman1M::new(
            Matrix3::from_column_slice(F.as_slice()),
            Matrix3::from_column_slice(Q.as_slice()),
            Matrix1x3::from_column_slice(H.as_slice()),
            Matrix1::new(r),
            Vector3::zeros(),
        );
        *kf.covariance_mut() = Matrix3::from_column_slice(p0.as_slice());
        g.bench_function("kfilter", |b| {
            b.iter(|| {
                let z = Matrix1::new(zs[k & MASK]);
                k = k.wrapping_add(1);
                let _ = black_box(kf.predict());
                black_box(kf.update(black_box(z)).map(|x| x[0]))
            });
        });
    }
    g.finish();
}

fn anchors_f32(c: &mut Criterion) {
    use minikalman::BufferBuilder;
    use minikalman::buffers::types::{
        DirectProcessNoiseCovarianceMatrixBuffer, EstimateCovarianceMatrixBuffer,
        InnovationCovarianceMatrixBuffer, InnovationVectorBuffer, KalmanGainMatrixBuffer,
        MeasurementNoiseCovarianceMatrixBuffer, MeasurementVectorBuffer,
        ObservationMatrixMutBuffer, PredictedStateEstimateVectorBuffer,
        StateTransitionMatrixMutBuffer, StateVectorBuffer, TemporaryHPMatrixBuffer,
        TemporaryKHPMatrixBuffer, TemporaryPHTMatrixBuffer,
        TemporaryResidualCovarianceInvertedMatrixBuffer, TemporaryStateMatrixBuffer,
    };
    use minikalman::prelude::*;
    use minikalman::regular::{RegularKalmanBuilder, RegularObservationBuilder};

    let (F, Q, _, r) = paper_model::<f32>();
    let p0 = paper_p0::<f32>();
    let zs = z_stream::<f32>();
    let mut k = 0usize;

    let mut x = BufferBuilder::state_vector_x::<3>().new();
    let mut a = BufferBuilder::system_matrix_A::<3>().new();
    let mut p = BufferBuilder::estimate_covariance_P::<3>().new();
    let mut q = BufferBuilder::direct_process_noise_covariance_Q::<3>().new();
    let mut z = BufferBuilder::measurement_vector_z::<1>().new();
    let mut h = BufferBuilder::observation_matrix_H::<1, 3>().new();
    let mut rr = BufferBuilder::observation_covariance_R::<1>().new();
    let mut y = BufferBuilder::innovation_vector_y::<1>().new();
    let mut s = BufferBuilder::innovation_covariance_S::<1>().new();
    let mut kk = BufferBuilder::kalman_gain_K::<3, 1>().new();
    let mut tx = BufferBuilder::state_prediction_temp_x::<3>().new();
    let mut tp = BufferBuilder::temp_system_covariance_P::<3>().new();
    let mut tsi = BufferBuilder::temp_S_inv::<1>().new();
    let mut thp = BufferBuilder::temp_HP::<1, 3>().new();
    let mut tpht = BufferBuilder::temp_PHt::<3, 1>().new();
    let mut tkhp = BufferBuilder::temp_KHP::<3>().new();

    // Q is symmetric: row- and column-major storage agree.
    q.as_mut_slice().copy_from_slice(Q.as_slice());
    let mut filter = RegularKalmanBuilder::new::<3, f32>(
        StateTransitionMatrixMutBuffer::from(a.as_mut_slice()),
        StateVectorBuffer::from(x.as_mut_slice()),
        EstimateCovarianceMatrixBuffer::from(p.as_mut_slice()),
        DirectProcessNoiseCovarianceMatrixBuffer::from(q.as_mut_slice()),
        PredictedStateEstimateVectorBuffer::from(tx.as_mut_slice()),
        TemporaryStateMatrixBuffer::from(tp.as_mut_slice()),
    );
    let mut meas = RegularObservationBuilder::new::<3, 1, f32>(
        ObservationMatrixMutBuffer::from(h.as_mut_slice()),
        MeasurementVectorBuffer::from(z.as_mut_slice()),
        MeasurementNoiseCovarianceMatrixBuffer::from(rr.as_mut_slice()),
        InnovationVectorBuffer::from(y.as_mut_slice()),
        InnovationCovarianceMatrixBuffer::from(s.as_mut_slice()),
        KalmanGainMatrixBuffer::from(kk.as_mut_slice()),
        TemporaryResidualCovarianceInvertedMatrixBuffer::from(tsi.as_mut_slice()),
        TemporaryHPMatrixBuffer::from(thp.as_mut_slice()),
        TemporaryPHTMatrixBuffer::from(tpht.as_mut_slice()),
        TemporaryKHPMatrixBuffer::from(tkhp.as_mut_slice()),
    );
    filter.state_transition_mut().as_matrix_mut().apply(|m| {
        for i in 0..3 {
            for j in 0..3 {
                m.set_at(i, j, F[(i, j)]);
            }
        }
    });
    filter.estimate_covariance_mut().as_matrix_mut().apply(|m| {
        for i in 0..3 {
            for j in 0..3 {
                m.set_at(i, j, p0[(i, j)]);
            }
        }
    });
    meas.observation_matrix_mut().as_matrix_mut().apply(|m| {
        m.set_at(0, 0, 1.0);
        m.set_at(0, 1, 0.0);
        m.set_at(0, 2, 0.0);
    });
    meas.measurement_noise_covariance_mut()
        .as_matrix_mut()
        .apply(|m| m.set_at(0, 0, r));

    let mut g = c.benchmark_group("paper3_f32");
    g.bench_function("minikalman", |b| {
        b.iter(|| {
            let zk = zs[k & MASK];
            k = k.wrapping_add(1);
            filter.predict();
            meas.measurement_vector_mut()
                .as_matrix_mut()
                .apply(|m| m.set_at(0, 0, black_box(zk)));
            filter.correct(black_box(&mut meas));
            black_box(filter.state_vector().as_matrix().get_at(0, 0))
        });
    });
    g.finish();
}

fn multi_axis<const N: usize>(c: &mut Criterion) {
    let (F, Q) = multi_axis_model::<f64, N>();
    let (_, _, _, r) = paper_model::<f64>();
    let zs = z_stream::<f64>();
    let axes = N / 3;
    let mut g = c.benchmark_group(format!("ca{N}_f64"));
    let mut kf = KalmanFilter::<f64, N, 1>::new(SVector::zeros(), multi_axis_p0()).unwrap();
    let mut k = 0usize;
    g.bench_function("strut_kf_update_unit", |b| {
        b.iter(|| {
            let z = zs[k & MASK];
            let idx = 3 * (k % axes);
            k = k.wrapping_add(1);
            let _ = black_box(kf.predict(black_box(&F), black_box(&Q)));
            black_box(kf.update_unit(black_box(z), idx, black_box(r)))
        });
    });
    let mut kf = KalmanFilter::<f64, N, 1>::new(SVector::zeros(), multi_axis_p0()).unwrap();
    g.bench_function("strut_kf_predict_update_unit", |b| {
        b.iter(|| {
            let z = zs[k & MASK];
            let idx = 3 * (k % axes);
            k = k.wrapping_add(1);
            black_box(kf.predict_update_unit(
                black_box(&F),
                black_box(&Q),
                black_box(z),
                idx,
                black_box(r),
            ))
        });
    });
    // Block-diagonal chains of unit upper-triangular blocks: unit upper triangular too.
    let model = FixedModel::new(F, Q).unwrap();
    let mut kf = KalmanFilter::<f64, N, 1>::new(SVector::zeros(), multi_axis_p0()).unwrap();
    g.bench_function("strut_kf_step_unit_fixed", |b| {
        b.iter(|| {
            let z = zs[k & MASK];
            let idx = 3 * (k % axes);
            k = k.wrapping_add(1);
            black_box(kf.step_unit(black_box(&model), black_box(z), idx, black_box(r)))
        });
    });
    g.finish();
}

fn benches(c: &mut Criterion) {
    strut_kf_variants::<f64>(c, "f64");
    anchors_f64(c);
    strut_kf_variants::<f32>(c, "f32");
    anchors_f32(c);
    multi_axis::<6>(c);
    multi_axis::<9>(c);
}

fn config() -> Criterion {
    Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .noise_threshold(0.03)
}

criterion_group! {
    name = kalman;
    config = config();
    targets = benches
}
criterion_main!(kalman);
