//! Scratch: a calibration's transfer in one line a machine: its accelerometer noise against
//! the twin's, its drive and play against the twin's, its error on its own calibration run and on the two evaluation runs (blind),
//! with their 2σ coverage.
//!
//! `cargo run --release -p strut-eval --example calib_check -- FAMILY_SEED M1 [M2 ...]`
//! (environment: `BUDGET=N` sets `CalibrateOptions::budget_samples`).
use std::fmt::Write as _;

use strut_eval::family::score;
use strut_kf::strut::calibration::{CalibrateOptions, calibrate};
use strut_kf::strut::fusion::ProcessNoise;
use strut_kf::strut::offline::fuse_run;

fn main() {
    let Some((fam, a)) = strut_eval::family::diagnostic_args() else {
        eprintln!("usage: calib_check FAMILY_SEED M1 [M2 ...]");
        return;
    };
    let mut evals = Vec::new();
    for &i in &a {
        let m = fam.machine(i as usize);
        let p = m.params;
        let cal_run = m.calibration_run(0).unwrap();
        let mut copts = CalibrateOptions::default();
        if let Some(b) = std::env::var("BUDGET").ok().and_then(|s| s.parse().ok()) {
            copts.budget_samples = b;
        }
        let cal = calibrate(&cal_run.run, &copts).unwrap();
        let (w, k) = match cal.config.process_noise {
            ProcessNoise::Physical {
                accel_white_psd_m2ps3,
                bias_rw_psd_m2ps5,
            } => (accel_white_psd_m2ps3, bias_rw_psd_m2ps5),
            ProcessNoise::Paper { q0_m2ps4 } => (q0_m2ps4, f64::NAN),
        };
        let f = fuse_run(&cal_run.run, &cal.config, &cal.fuse_options(false)).unwrap();
        let s = score(&cal_run.run, &cal_run.config.encoder_outages, &f, false).unwrap();
        let mut line = format!(
            "m{i:<2} W/N² {:8.2e} K/Krw² {:8.2e} scale {:6.2} f {:5.1}/{:5.1} Hz b {:4.1}/{:4.1} um | cal {:6.1}",
            w / (p.white_density * p.white_density),
            k / (p.bias_random_walk * p.bias_random_walk).max(1e-30),
            cal.noise_scale,
            cal.config.drive_frequency_hz(),
            p.drive_hz,
            cal.config.backlash_m * 1e6,
            p.backlash_um,
            s.std_m * 1e6
        );
        for k in 0..2 {
            let ev = m.evaluation_run(k).unwrap();
            let mut blind = ev.run.clone();
            blind.reference = None;
            let fc = fuse_run(&blind, &cal.config, &cal.fuse_options(false)).unwrap();
            let sc = score(&blind, &ev.config.encoder_outages, &fc, false).unwrap();
            evals.push(sc.std_m);
            let _ = write!(
                line,
                " | ev{k} {:6.1} cov {:.2} nis {:.2}",
                sc.std_m * 1e6,
                sc.covered as f64 / sc.compared.max(1) as f64,
                fc.mean_nis
            );
        }
        println!("{line}");
    }
    evals.sort_by(f64::total_cmp);
    println!(
        "median eval STD {:.1} um, max {:.1} um",
        evals[evals.len() / 2] * 1e6,
        evals.last().unwrap() * 1e6
    );
}
