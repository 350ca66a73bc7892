//! Throughput of the filter bank (`strut_kf::filter::bank::FilterBank`, K filters of the paper's
//! 3-state model stepped together, vectorised across filters) in filter-steps per second, on
//! one thread and on two, against the anchor of K separate core `KalmanFilter`s stepped in a
//! loop (`predict_update_unit`), all in the same run.
//!
//! One filter-step = predict (eq. 7–8) + encoder fix `H = [1 0 0]` (eq. 9) of one filter.
//! criterion's `Throughput::Elements` is the number of filter-steps of one iteration, so its
//! "elem/s" column is filter-steps/s.
#![allow(missing_docs, non_snake_case)]

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::{RealField, SVector};
use strut_benches::{lcg_uniform, paper_model, paper_p0};
use strut_kf::filter::bank::FilterBank;
use strut_kf::filter::kalman::KalmanFilter;

const KS: [usize; 4] = [6, 64, 1024, 65536];
/// Rows of precomputed measurements the per-step benches cycle through.
const ROWS: usize = 16;

/// `rows × k` encoder readings (m): a ±0.5 mm wander per filter plus 3 µm noise.
fn measurements<T: RealField + Copy>(k: usize, rows: usize) -> Vec<T> {
    let mut rng = 11u64;
    (0..rows * k)
        .map(|i| {
            let (t, j) = ((i / k) as f64, (i % k) as f64);
            strut_benches::c(5e-4 * (1e-3 * t + j).sin() + 3e-6 * lcg_uniform(&mut rng))
        })
        .collect()
}

/// Steps of one `run` iteration: about 2^20 filter-steps, at most 4096 steps.
fn run_steps(k: usize) -> usize {
    ((1usize << 20) / k).clamp(1, 4096)
}

fn bank<T: RealField + Copy + Send + Sync>(c: &mut Criterion, ty: &str, with_anchor: bool) {
    let (F, Q, _, r) = paper_model::<T>();
    let p0 = paper_p0::<T>();
    let mut g = c.benchmark_group(format!("bank_{ty}"));
    g.warm_up_time(Duration::from_millis(500));
    g.measurement_time(Duration::from_secs(2));
    g.sample_size(20);
    for k in KS {
        let zs = measurements::<T>(k, ROWS);
        let fresh = || FilterBank::<T, 3>::new(k, &[SVector::zeros()], &[p0]).unwrap();
        g.throughput(Throughput::Elements(k as u64));

        let mut b1 = fresh();
        let mut t = 0usize;
        g.bench_function(BenchmarkId::new("step_1t", k), |b| {
            b.iter(|| {
                let row = &zs[(t % ROWS) * k..(t % ROWS + 1) * k];
                t += 1;
                black_box(b1.step(black_box(&F), black_box(&Q), 0, row, &[r]))
            });
        });
        if k >= 1024 {
            let mut b2 = fresh();
            g.bench_function(BenchmarkId::new("step_parallel_2t", k), |b| {
                b.iter(|| {
                    let row = &zs[(t % ROWS) * k..(t % ROWS + 1) * k];
                    t += 1;
                    black_box(b2.step_parallel(black_box(&F), black_box(&Q), 0, row, &[r], 2))
                });
            });
        }
        if with_anchor {
            let mut kfs: Vec<_> = (0..k)
                .map(|_| KalmanFilter::<T, 3, 1>::new(SVector::zeros(), p0).unwrap())
                .collect();
            g.bench_function(BenchmarkId::new("separate_filters", k), |b| {
                b.iter(|| {
                    let row = &zs[(t % ROWS) * k..(t % ROWS + 1) * k];
                    t += 1;
                    for (kf, &z) in kfs.iter_mut().zip(row) {
                        let _ = black_box(kf.predict_update_unit(&F, &Q, z, 0, r));
                    }
                });
            });
        }

        let steps = run_steps(k);
        let zr = measurements::<T>(k, steps);
        g.throughput(Throughput::Elements((k * steps) as u64));
        let mut b3 = fresh();
        g.bench_function(BenchmarkId::new("run_1t", k), |b| {
            b.iter(|| black_box(b3.run(black_box(&F), &Q, 0, &zr, &[r], &mut [])));
        });
        let mut b4 = fresh();
        g.bench_function(BenchmarkId::new("run_parallel_2t", k), |b| {
            b.iter(|| black_box(b4.run_parallel(black_box(&F), &Q, 0, &zr, &[r], &mut [], 2)));
        });
    }
    g.finish();
}

fn benches(c: &mut Criterion) {
    bank::<f64>(c, "f64", true);
    bank::<f32>(c, "f32", false);
}

criterion_group!(bank_benches, benches);
criterion_main!(bank_benches);
