//! Scratch: how a calibrated configuration transfers from a machine's calibration run to its
//! evaluation runs, against `auto` on the run and the family oracle.
//!
//! `cargo run --release -p strut-eval --example calib_transfer -- FAMILY_SEED M1 [M2 ...]`
use strut_eval::family::{score, truth_as_reference};
use strut_kf::strut::calibration::{AutoOptions, CalibrateOptions, auto, calibrate};
use strut_kf::strut::fusion::{FusionConfig, ProcessNoise};
use strut_kf::strut::offline::fuse_run;

fn show(tag: &str, c: &FusionConfig<f64>, lat: f64) -> String {
    let (w, k) = match c.process_noise {
        ProcessNoise::Physical {
            accel_white_psd_m2ps3,
            bias_rw_psd_m2ps5,
        } => (accel_white_psd_m2ps3, bias_rw_psd_m2ps5),
        ProcessNoise::Paper { q0_m2ps4 } => (q0_m2ps4, f64::NAN),
    };
    let f = c.drive_frequency_hz();
    format!(
        "{tag}: f {f:6.1} Hz tau {:.2} ms jerk {:.2e} R {:.2e} W {:.2e} K {:.2e} lat {:.2} ms me {:.1} um",
        c.compliance_tau_s * 1e3,
        c.jerk_psd_m2ps5,
        c.r_encoder_m2,
        w,
        k,
        lat * 1e3,
        c.model_error_m * 1e6
    )
}

fn main() {
    let Some((fam, a)) = strut_eval::family::diagnostic_args() else {
        eprintln!("usage: calib_transfer FAMILY_SEED M1 [M2 ...]");
        return;
    };
    for &i in &a {
        let m = fam.machine(i as usize);
        let p = m.params;
        println!(
            "== machine {i}: drive {:.1} Hz zeta {:.3} lat {:.2} ms",
            p.drive_hz, p.damping, p.encoder_latency_ms
        );
        let cal_run = m.calibration_run(0).unwrap();
        let cal = calibrate(&cal_run.run, &CalibrateOptions::default()).unwrap();
        println!("   cal motion {}", cal_run.profile.name());
        println!(
            "   {}",
            show("calibrated", &cal.config, cal.encoder_latency_s)
        );
        // In-sample: the calibration run scored against its truth.
        let f = fuse_run(&cal_run.run, &cal.config, &cal.fuse_options(false)).unwrap();
        let s = score(&cal_run.run, &cal_run.config.encoder_outages, &f, false).unwrap();
        println!("   in-sample calibrated {:7.1} um", s.std_m * 1e6);
        for k in 0..2 {
            let ev = m.evaluation_run(k).unwrap();
            let mut blind = ev.run.clone();
            blind.reference = None;
            let out = &ev.config.encoder_outages;
            let fc = fuse_run(&blind, &cal.config, &cal.fuse_options(false)).unwrap();
            let sc = score(&blind, out, &fc, false).unwrap();
            let au = auto(&blind, &AutoOptions::default()).unwrap();
            let fa = fuse_run(&blind, &au.config, &au.fuse_options(false)).unwrap();
            let sa = score(&blind, out, &fa, false).unwrap();
            // Calibrating on this very run (its truth as the laser): the in-sample bound.
            let tr = truth_as_reference(&ev.run).unwrap();
            let own = calibrate(&tr, &CalibrateOptions::default()).unwrap();
            let fo = fuse_run(&blind, &own.config, &own.fuse_options(false)).unwrap();
            let so = score(&blind, out, &fo, false).unwrap();
            println!(
                "   eval {k} {:>14}: calibrated {:7.1} um cov {:.3} | auto {:7.1} um | own-cal {:7.1} um",
                ev.profile.name(),
                sc.std_m * 1e6,
                sc.covered as f64 / sc.compared.max(1) as f64,
                sa.std_m * 1e6,
                so.std_m * 1e6
            );
            println!("     {}", show("auto", &au.config, au.encoder_latency_s));
            println!("     {}", show("own ", &own.config, own.encoder_latency_s));
        }
    }
}
