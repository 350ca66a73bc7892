//! Cost of the paper's fusion filter per accelerometer sample (`StrutFusion::step_accel`, an
//! encoder fix every k samples) and throughput of the offline driver (`offline::fuse_run`) on
//! a synthetic 30 s, 1 kHz run, with and without RTS smoothing.
#![allow(missing_docs)]

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use strut_benches::{Z_LEN, lcg_uniform, synthetic_run, z_stream};
use strut_kf::strut::fusion::{FusionConfig, StrutFusion};
use strut_kf::strut::offline::{FuseOptions, fuse_run};

const MASK: usize = Z_LEN - 1;

fn streaming<T: nalgebra::RealField + Copy>(c: &mut Criterion, ty: &str) {
    let zs = z_stream::<T>();
    let mut rng = 7u64;
    let accel: Vec<T> = (0..Z_LEN)
        .map(|_| strut_benches::c(0.3 * lcg_uniform(&mut rng)))
        .collect();
    let mut g = c.benchmark_group(format!("fusion_{ty}"));
    for every in [1u64, 10] {
        let mut f = StrutFusion::<T>::new(FusionConfig::paper()).unwrap();
        f.fix_encoder(0, zs[0]).unwrap();
        let mut k = 1u64;
        g.bench_function(BenchmarkId::new("step_accel_fix_every", every), |b| {
            b.iter(|| {
                let t_ns = k * 1_000_000;
                let i = (k as usize) & MASK;
                let e = f.step_accel(black_box(t_ns), black_box(accel[i]));
                if k.is_multiple_of(every) {
                    let _ = black_box(f.fix_encoder(t_ns, black_box(zs[i])));
                }
                k += 1;
                black_box(e)
            });
        });
    }
    g.finish();
}

fn offline(c: &mut Criterion) {
    let run = synthetic_run(30.0, 1000.0);
    let cfg = FusionConfig::<f64>::paper();
    let mut g = c.benchmark_group("fuse_run_30s_1kHz");
    g.throughput(Throughput::Elements(run.accel.len() as u64));
    g.sample_size(20);
    for smooth in [false, true] {
        let opts = FuseOptions {
            smooth,
            ..FuseOptions::default()
        };
        let name = if smooth { "smoothed" } else { "forward" };
        g.bench_function(name, |b| {
            b.iter(|| black_box(fuse_run(black_box(&run), &cfg, &opts).unwrap().mean_nis));
        });
    }
    g.finish();
}

fn benches(c: &mut Criterion) {
    streaming::<f64>(c, "f64");
    streaming::<f32>(c, "f32");
    offline(c);
}

fn config() -> Criterion {
    Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .noise_threshold(0.03)
}

criterion_group! {
    name = fusion;
    config = config();
    targets = benches
}
criterion_main!(fusion);
