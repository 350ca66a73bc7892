//! The per-step cost of the paths users call, timed from **outside** the crate: a plain binary
//! (no criterion) that uses strut-kf as its documentation shows, beside the anchors, all in one
//! process and one run, so every ratio compares figures of the same moment on the same CPU.
//!
//! - the general path `KalmanFilter::predict` + `update` (matrices `F`, `Q`, `H`, `R` passed
//!   every step, as in the crate-level example) against adskalman 0.16 (Joseph) and a
//!   hand-written nalgebra step without checks;
//! - `FixedModel` + `step_unit` (the `FixedModel` example) against the same anchors;
//! - the 6- and 9-state models of the benches (`ca6`, `ca9`): `predict` + `update_unit` and
//!   `step_unit`;
//! - `StrutFusion` (`step_accel` + `fix_encoder` every sample, 10 kHz) in the paper's
//!   configuration and in the compliant measurement form, against `step_unit` of 3 and 5 states.
//!
//! Method: every path runs `ROUNDS` rounds of `STEPS` steps, the rounds of all paths
//! interleaved (a noisy neighbour slows every path alike); the figure is the median over the
//! rounds of the time a step. Nothing is asserted. Run:
//! `cargo run --release -p strut-benches --example paths` (`-- --rounds N` to change `ROUNDS`,
//! `-- --only TEXT` for the paths whose name contains `TEXT`, beside the two anchors).
#![allow(missing_docs, non_snake_case, clippy::too_many_lines)]

use std::hint::black_box;
use std::time::Instant;

use nalgebra::{SMatrix, SVector};
use strut_benches::{
    NaiveKf, Z_LEN, multi_axis_model, multi_axis_p0, paper_model, paper_p0, z_stream,
};
use strut_kf::filter::kalman::{FixedModel, KalmanFilter};
use strut_kf::strut::fusion::{FusionConfig, ProcessNoise, StrutFusion};

const STEPS: usize = 100_000;
const ROUNDS: usize = 15;
const MASK: usize = Z_LEN - 1;

/// One timed path: a name and a closure that runs `n` steps.
struct Path<'a> {
    name: &'static str,
    run: Box<dyn FnMut(usize) + 'a>,
    ns: Vec<f64>,
}

fn path<'a>(name: &'static str, run: impl FnMut(usize) + 'a) -> Path<'a> {
    Path {
        name,
        run: Box::new(run),
        ns: Vec::new(),
    }
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

fn adskalman_step() -> impl FnMut(usize) {
    let mut ads = strut_benches::ads::Paper::new();
    let zs = z_stream::<f64>();
    let mut k = 0usize;
    move |n| {
        let mut x = 0.0;
        for _ in 0..n {
            x = ads.step(black_box(zs[k & MASK]));
            k = k.wrapping_add(1);
        }
        black_box(x);
    }
}

/// The fusion filter fed one accelerometer sample and one encoder fix a step at 10 kHz.
fn fusion_step(cfg: FusionConfig<f64>) -> impl FnMut(usize) {
    let mut f = StrutFusion::<f64>::new(cfg).expect("valid configuration");
    let zs = z_stream::<f64>();
    let mut k = 0u64;
    f.fix_encoder(0, 0.1).expect("first fix");
    move |n| {
        for _ in 0..n {
            k += 1;
            let t_ns = k * 100_000;
            let z = zs[(k as usize) & MASK];
            let e = f.step_accel(t_ns, black_box(0.02 + 1e3 * z));
            let _ = black_box(e);
            let _ = black_box(f.fix_encoder(t_ns, black_box(0.1 + z)));
        }
    }
}

fn step_unit_path<const N: usize>(
    f: SMatrix<f64, N, N>,
    q: SMatrix<f64, N, N>,
    axes: usize,
) -> impl FnMut(usize) {
    let (_, _, _, r) = paper_model::<f64>();
    let zs = z_stream::<f64>();
    let model = FixedModel::new(f, q).expect("valid model");
    let mut kf =
        KalmanFilter::<f64, N, 1>::new(SVector::zeros(), multi_axis_p0()).expect("valid P0");
    let mut k = 0usize;
    move |n| {
        for _ in 0..n {
            let z = zs[k & MASK];
            let idx = 3 * (k % axes);
            k = k.wrapping_add(1);
            let _ = black_box(kf.step_unit(&model, black_box(z), idx, r));
        }
    }
}

fn general_path<const N: usize>(
    f: SMatrix<f64, N, N>,
    q: SMatrix<f64, N, N>,
    axes: usize,
) -> impl FnMut(usize) {
    let (_, _, _, r) = paper_model::<f64>();
    let zs = z_stream::<f64>();
    let R = SMatrix::<f64, 1, 1>::new(r);
    let mut kf =
        KalmanFilter::<f64, N, 1>::new(SVector::zeros(), multi_axis_p0()).expect("valid P0");
    let mut k = 0usize;
    move |n| {
        for _ in 0..n {
            let z = SVector::<f64, 1>::new(zs[k & MASK]);
            let idx = 3 * (k % axes);
            let H = SMatrix::<f64, 1, N>::from_fn(|_, j| if j == idx { 1.0 } else { 0.0 });
            k = k.wrapping_add(1);
            let _ = black_box(kf.predict(black_box(&f), black_box(&q)));
            let _ = black_box(kf.update(black_box(&z), black_box(&H), black_box(&R)));
        }
    }
}

/// A compliant drive in the measurement form (5 states, the accelerometer a measurement):
/// the heaviest per-sample configuration.
fn measurement_form() -> FusionConfig<f64> {
    let mut cfg = FusionConfig::paper();
    cfg.process_noise = ProcessNoise::Physical {
        accel_white_psd_m2ps3: 1e-5,
        bias_rw_psd_m2ps5: 1e-8,
    };
    cfg.jerk_psd_m2ps5 = 1e2;
    cfg.compliance_s2 = 1e-5;
    cfg.compliance_tau_s = 2e-3;
    cfg.gate_chi2 = Some(25.0);
    cfg.reacquire_after = 20;
    cfg
}

fn main() {
    let rounds = std::env::args()
        .skip_while(|a| a != "--rounds")
        .nth(1)
        .and_then(|v| v.parse().ok())
        .unwrap_or(ROUNDS);
    let (F, Q, H, r) = paper_model::<f64>();
    let R = SMatrix::<f64, 1, 1>::new(r);
    let zs = z_stream::<f64>();
    let (f6, q6) = multi_axis_model::<f64, 6>();
    let (f9, q9) = multi_axis_model::<f64, 9>();
    let mut f5 = SMatrix::<f64, 5, 5>::identity();
    f5.fixed_view_mut::<3, 3>(0, 0).copy_from(&F);
    let mut q5 = SMatrix::<f64, 5, 5>::zeros();
    q5.fixed_view_mut::<3, 3>(0, 0).copy_from(&Q);

    let mut paths = vec![
        path("adskalman 0.16 (Joseph), paper model", adskalman_step()),
        path("hand-written nalgebra step, no checks", {
            let mut naive = NaiveKf {
                x: SVector::zeros(),
                p: paper_p0(),
            };
            let mut k = 0usize;
            move |n| {
                for _ in 0..n {
                    let z = zs[k & MASK];
                    k = k.wrapping_add(1);
                    naive.step(
                        black_box(&F),
                        black_box(&Q),
                        black_box(&H),
                        black_box(r),
                        black_box(z),
                    );
                }
                black_box(&naive.x);
            }
        }),
        path("KalmanFilter::predict + update (general path)", {
            let mut kf = KalmanFilter::<f64, 3, 1>::new(SVector::zeros(), paper_p0()).expect("P0");
            let mut k = 0usize;
            move |n| {
                for _ in 0..n {
                    let z = SVector::<f64, 1>::new(zs[k & MASK]);
                    k = k.wrapping_add(1);
                    let _ = black_box(kf.predict(black_box(&F), black_box(&Q)));
                    let _ = black_box(kf.update(black_box(&z), black_box(&H), black_box(&R)));
                }
            }
        }),
        path("KalmanFilter::predict + update_unit", {
            let mut kf = KalmanFilter::<f64, 3, 1>::new(SVector::zeros(), paper_p0()).expect("P0");
            let mut k = 0usize;
            move |n| {
                for _ in 0..n {
                    let z = zs[k & MASK];
                    k = k.wrapping_add(1);
                    let _ = black_box(kf.predict(black_box(&F), black_box(&Q)));
                    let _ = black_box(kf.update_unit(black_box(z), 0, black_box(r)));
                }
            }
        }),
        path(
            "FixedModel + step_unit, N = 3",
            step_unit_path::<3>(F, Q, 1),
        ),
        path(
            "FixedModel + step_unit, N = 5 (paper model + 2 idle states)",
            step_unit_path::<5>(f5, q5, 1),
        ),
        path(
            "ca6: predict + update (general path)",
            general_path::<6>(f6, q6, 2),
        ),
        path(
            "ca6: FixedModel + step_unit",
            step_unit_path::<6>(f6, q6, 2),
        ),
        path(
            "ca9: predict + update (general path)",
            general_path::<9>(f9, q9, 3),
        ),
        path(
            "ca9: FixedModel + step_unit",
            step_unit_path::<9>(f9, q9, 3),
        ),
        path(
            "StrutFusion, paper config: step_accel + fix_encoder",
            fusion_step(FusionConfig::paper()),
        ),
        path(
            "StrutFusion, measurement form + compliance + gate",
            fusion_step(measurement_form()),
        ),
    ];
    // `--only TEXT`: the paths whose name contains TEXT (the anchors always run).
    if let Some(only) = std::env::args().skip_while(|a| a != "--only").nth(1) {
        let mut i = 0;
        paths.retain(|p| {
            i += 1;
            i <= 2 || p.name.contains(only.as_str())
        });
    }
    // Warm-up: one round of each.
    for p in &mut paths {
        (p.run)(STEPS);
    }
    for _ in 0..rounds {
        for p in &mut paths {
            let t0 = Instant::now();
            (p.run)(STEPS);
            p.ns.push(t0.elapsed().as_secs_f64() * 1e9 / STEPS as f64);
        }
    }
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_owned())
        })
        .unwrap_or_else(|| "unknown".to_owned());
    println!("CPU: {cpu}; {rounds} rounds × {STEPS} steps, median ns/step (min–max)");
    let ads = median(&paths[0].ns);
    let naive = median(&paths[1].ns);
    for p in &paths {
        let m = median(&p.ns);
        let lo = p.ns.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = p.ns.iter().copied().fold(0.0, f64::max);
        println!(
            "{:<62} {:>8.1} ns ({:.1}–{:.1})  adskalman/this {:>5.2}×  naive/this {:>5.2}×",
            p.name,
            m,
            lo,
            hi,
            ads / m,
            naive / m
        );
    }
}
