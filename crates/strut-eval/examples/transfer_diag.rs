//! Scratch: which tuned parameter fails to carry over from a machine's calibration run to its
//! evaluation runs. Calibrates on the calibration run (its laser) and on each evaluation
//! run's truth (the family oracle, from the generic start), prints both configurations, then
//! scores the calibrated configuration on the evaluation run with one parameter group at a
//! time taken from the oracle (both at unit noise scale, so that only ratios change).
//!
//! `cargo run --release -p strut-eval --example transfer_diag -- FAMILY_SEED M1 [M2 ...]`
use std::fmt::Write as _;

use strut_eval::family::{score, truth_as_reference};
use strut_kf::strut::calibration::{CalibrateOptions, Calibration, calibrate, scale_noise};
use strut_kf::strut::fusion::{FusionConfig, ProcessNoise};
use strut_kf::strut::offline::{FuseOptions, fuse_run};

/// Copies one parameter group from the second configuration into the first.
type Swap = fn(&mut FusionConfig<f64>, &FusionConfig<f64>);

fn wk(c: &FusionConfig<f64>) -> (f64, f64) {
    match c.process_noise {
        ProcessNoise::Physical {
            accel_white_psd_m2ps3,
            bias_rw_psd_m2ps5,
        } => (accel_white_psd_m2ps3, bias_rw_psd_m2ps5),
        ProcessNoise::Paper { q0_m2ps4 } => (q0_m2ps4, f64::NAN),
    }
}

fn describe(c: &Calibration) -> String {
    let cfg = &c.config;
    let (w, k) = wk(cfg);
    let f = cfg.drive_frequency_hz();
    format!(
        "W {w:9.2e} K {k:9.2e} jerk {:9.2e} R {:9.2e} f {f:6.1} tau {:9.2e} lat {:6.2} ms scale {:7.2} modelerr {:6.1} um",
        cfg.jerk_psd_m2ps5,
        cfg.r_encoder_m2,
        cfg.compliance_tau_s,
        c.encoder_latency_s * 1e3,
        c.noise_scale,
        cfg.model_error_m * 1e6
    )
}

fn unit(c: &Calibration) -> FusionConfig<f64> {
    let mut cfg = c.config;
    scale_noise(&mut cfg, 1.0 / c.noise_scale);
    cfg
}

fn main() {
    let Some((fam, a)) = strut_eval::family::diagnostic_args() else {
        eprintln!("usage: transfer_diag FAMILY_SEED M1 [M2 ...]");
        return;
    };
    let mut copts = CalibrateOptions::default();
    if let Some(b) = std::env::var("BUDGET").ok().and_then(|s| s.parse().ok()) {
        copts.budget_samples = b;
    }
    for &i in &a {
        let m = fam.machine(i as usize);
        let p = m.params;
        println!(
            "m{i}: drive {:.1} Hz zeta {:.3} backlash {:.1} um thermal {:.1} um W_true {:.2e} K_true {:.2e} drift {:.2e} tau {:.1}",
            p.drive_hz,
            p.damping,
            p.backlash_um,
            p.thermal_growth_um,
            p.white_density * p.white_density,
            p.bias_random_walk * p.bias_random_walk,
            p.bias_drift_mps2,
            p.bias_drift_tau_s
        );
        let cal_run = m.calibration_run(0).unwrap();
        let cal = calibrate(&cal_run.run, &copts).unwrap();
        println!("  cal ({}): {}", cal_run.profile.name(), describe(&cal));
        for k in 0..2 {
            let ev = m.evaluation_run(k).unwrap();
            let truth = truth_as_reference(&ev.run).unwrap();
            let mut blind = ev.run.clone();
            blind.reference = None;
            let orc = calibrate(&truth, &copts).unwrap();
            println!("  orc{k} ({}): {}", ev.profile.name(), describe(&orc));
            let std_of = |cfg: &FusionConfig<f64>, lat: f64| {
                let o = FuseOptions {
                    smooth: false,
                    encoder_latency_s: lat,
                };
                let f = fuse_run(&blind, cfg, &o).unwrap();
                score(&blind, &ev.config.encoder_outages, &f, false)
                    .unwrap()
                    .std_m
                    * 1e6
            };
            let (c, o) = (unit(&cal), unit(&orc));
            let (lc, lo) = (cal.encoder_latency_s, orc.encoder_latency_s);
            let mut line = format!(
                "    ev{k}: cal {:6.1} orc {:6.1} |",
                std_of(&c, lc),
                std_of(&o, lo)
            );
            let swaps: [(&str, Swap); 5] = [
                ("W", |x, y| {
                    let (_, k) = wk(x);
                    x.process_noise = ProcessNoise::Physical {
                        accel_white_psd_m2ps3: wk(y).0,
                        bias_rw_psd_m2ps5: k,
                    };
                }),
                ("K", |x, y| {
                    let (w, _) = wk(x);
                    x.process_noise = ProcessNoise::Physical {
                        accel_white_psd_m2ps3: w,
                        bias_rw_psd_m2ps5: wk(y).1,
                    };
                }),
                ("jerk", |x, y| x.jerk_psd_m2ps5 = y.jerk_psd_m2ps5),
                ("R", |x, y| x.r_encoder_m2 = y.r_encoder_m2),
                ("drive", |x, y| {
                    x.compliance_s2 = y.compliance_s2;
                    x.compliance_tau_s = y.compliance_tau_s;
                }),
            ];
            for (name, f) in swaps {
                let mut h = c;
                f(&mut h, &o);
                let _ = write!(line, " {name} {:6.1}", std_of(&h, lc));
            }
            let _ = write!(line, " lat {:6.1}", std_of(&c, lo));
            println!("{line}");
        }
    }
}
