//! Scratch: where a calibrated configuration's error on an evaluation run comes from. Per
//! machine: the accelerometer's white PSD measured from the calibration run by first and by
//! third differences against the twin's (`W/N²`), and the calibrated configuration; per
//! evaluation run (blind): the error STD, then every 0.25 s (every 10 ms inside
//! `FINE=T0,T1`, seconds) the error less its mean, σ, the true position, the velocity error,
//! the true acceleration and the estimated bias.
//!
//! `cargo run --release -p strut-eval --example err_trace -- FAMILY_SEED M1 [M2 ...]`
//! (environment: `QUIET=1` prints the STDs only; `WTRUE=X` replaces the calibrated white PSD
//! by `X` times the twin's, at the calibration's noise scale).
use strut_kf::strut::calibration::{CalibrateOptions, calibrate};
use strut_kf::strut::fusion::ProcessNoise;
use strut_kf::strut::offline::fuse_run;

/// The white PSD (m²/s³) from the median absolute `k`-th difference of the samples (the
/// `k`-th difference of white noise has variance `C(2k, k)·σ²`; `k = 1` is the search's start).
fn difference_psd(run: &strut_kf::strut::run::Run, dt: f64, k: usize) -> f64 {
    let mut d = run.accel.accel_mps2.clone();
    for _ in 0..k {
        d = d.windows(2).map(|w| w[1] - w[0]).collect();
    }
    let mut d: Vec<f64> = d
        .iter()
        .map(|x| x.abs())
        .filter(|x| x.is_finite())
        .collect();
    let mid = d.len() / 2;
    let (_, m, _) = d.select_nth_unstable_by(mid, f64::total_cmp);
    let c = if k == 1 { 2.0 } else { 20.0 };
    let s = *m / (0.6745 * f64::sqrt(c));
    s * s * dt
}

fn main() {
    let Some((fam, a)) = strut_eval::family::diagnostic_args() else {
        eprintln!("usage: err_trace FAMILY_SEED M1 [M2 ...]");
        return;
    };
    let quiet = std::env::var("QUIET").is_ok();
    let fine: Option<(f64, f64)> = std::env::var("FINE").ok().and_then(|v| {
        let (a, b) = v.split_once(',')?;
        Some((a.parse().ok()?, b.parse().ok()?))
    });
    for &i in &a {
        let m = fam.machine(i as usize);
        let cal_run = m.calibration_run(0).unwrap();
        let dt = cal_run.run.accel_period_s().unwrap();
        let n2 = m.params.white_density * m.params.white_density;
        println!(
            "m{i} measured W/N²: first differences {:.3}, third differences {:.3} ({:.0} Hz)",
            difference_psd(&cal_run.run, dt, 1) / n2,
            difference_psd(&cal_run.run, dt, 3) / n2,
            1.0 / dt
        );
        let mut cal = calibrate(&cal_run.run, &CalibrateOptions::default()).unwrap();
        if let (
            Some(x),
            ProcessNoise::Physical {
                accel_white_psd_m2ps3,
                ..
            },
        ) = (
            std::env::var("WTRUE")
                .ok()
                .and_then(|v| v.parse::<f64>().ok()),
            &mut cal.config.process_noise,
        ) {
            println!(
                "m{i} calibrated W/N² {:.3e} (noise scale {:.3e}) replaced",
                *accel_white_psd_m2ps3 / n2,
                cal.noise_scale
            );
            *accel_white_psd_m2ps3 = x * n2 * cal.noise_scale;
        }
        if !quiet {
            println!("m{i} {:?}", cal.config);
        }
        for k in 0..2 {
            let ev = m.evaluation_run(k).unwrap();
            let mut blind = ev.run.clone();
            blind.reference = None;
            let f = fuse_run(&blind, &cal.config, &cal.fuse_options(false)).unwrap();
            let truth = ev.run.truth.as_ref().unwrap();
            let errs: Vec<f64> = f
                .estimates
                .iter()
                .zip(&truth.position_m)
                .map(|(e, p)| e.position_m - p)
                .collect();
            let mean = errs.iter().sum::<f64>() / errs.len() as f64;
            let var = errs.iter().map(|e| (e - mean) * (e - mean)).sum::<f64>() / errs.len() as f64;
            println!("  ev{k} STD {:.1} um", var.sqrt() * 1e6);
            if quiet {
                continue;
            }
            println!("  ev{k} outages {:?}", ev.config.encoder_outages);
            let t0 = f.estimates[0].t_ns;
            let mut next = 0.0;
            for (j, e) in f.estimates.iter().enumerate() {
                let t = (e.t_ns - t0) as f64 * 1e-9;
                if t < next {
                    continue;
                }
                let step = if fine.is_some_and(|(a, b)| t >= a && t <= b) {
                    0.01
                } else {
                    0.25
                };
                next = t + step;
                println!(
                    "    t {t:6.2} err {:9.1} um  sigma {:8.1} um  true pos {:8.4} m  verr {:8.2} mm/s  a {:7.3}  bias {:7.4}",
                    (errs[j] - mean) * 1e6,
                    e.sigma_position_m * 1e6,
                    truth.position_m[j],
                    (e.velocity_mps - truth.velocity_mps[j]) * 1e3,
                    truth.accel_mps2[j],
                    e.accel_bias_mps2,
                );
            }
        }
    }
}
