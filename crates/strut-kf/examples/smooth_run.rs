//! Offline smoothing of a recorded run: the whole run through the forward filter and the RTS
//! smoother (`strut_kf::strut::offline::fuse_run`), which `strut fuse --smooth` and
//! `strut_kf.fuse(run, smooth=True)` call.
//!
//! `cargo run --release -p strut-kf --example smooth_run`
//!
//! A recording would come from `strut_io::read_run`; here the run is built in memory (a
//! 300 mm move, 1 kHz accelerometer with a bias, 100 Hz encoder with 1 µm steps).
use strut_kf::strut::fusion::{FusionConfig, ProcessNoise};
use strut_kf::strut::offline::{FuseOptions, fuse_run};
use strut_kf::strut::run::{AccelStream, PositionStream, Run};

fn main() -> Result<(), strut_kf::Error> {
    let seconds = 3.0;
    let w = core::f64::consts::PI / seconds;
    let pos = |t: f64| 0.15 * (1.0 - (w * t).cos());
    let t_ns: Vec<u64> = (0..3000u64).map(|i| i * 1_000_000).collect();
    let t_s = |t: u64| t as f64 * 1e-9;
    let enc_t: Vec<u64> = t_ns.iter().copied().step_by(10).collect();
    let run = Run {
        strut: "strut".into(),
        accel: AccelStream {
            accel_mps2: t_ns
                .iter()
                .map(|&t| 0.15 * w * w * (w * t_s(t)).cos() + 0.02)
                .collect(),
            valid: vec![true; t_ns.len()],
            t_ns: t_ns.clone(),
            ..AccelStream::default()
        },
        encoder: PositionStream {
            position_m: enc_t
                .iter()
                .map(|&t| (pos(t_s(t)) / 1e-6).round() * 1e-6)
                .collect(),
            valid: vec![true; enc_t.len()],
            t_ns: enc_t,
            count: None,
        },
        ..Run::default()
    };
    let mut cfg = FusionConfig::paper();
    cfg.process_noise = ProcessNoise::Physical {
        accel_white_psd_m2ps3: 1e-6,
        bias_rw_psd_m2ps5: 1e-6,
    };
    cfg.r_encoder_m2 = 1e-12 / 12.0;
    let out = fuse_run(
        &run,
        &cfg,
        &FuseOptions {
            smooth: true,
            ..FuseOptions::default()
        },
    )?;
    let rms = |es: &[strut_kf::strut::fusion::Estimate<f64>]| {
        let s: f64 = es
            .iter()
            .skip(200)
            .map(|e| (e.position_m - pos(t_s(e.t_ns))).powi(2))
            .sum();
        (s / (es.len() - 200) as f64).sqrt()
    };
    let smoothed = out.smoothed.as_deref().unwrap_or(&out.estimates);
    println!(
        "RMS position error: forward {:.3} µm, smoothed {:.3} µm ({} fixes, mean NIS {:.2})",
        rms(&out.estimates) * 1e6,
        rms(smoothed) * 1e6,
        out.counters.fixes,
        out.mean_nis
    );
    Ok(())
}
