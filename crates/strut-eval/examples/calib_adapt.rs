//! Scratch: does a calibrated configuration transfer better when the run-dependent part of
//! its model (the white-jerk PSD of the end's acceleration: the motion, not the machine) is
//! re-chosen on each new run without a reference, by innovation likelihood or by the held-out
//! error of the encoder?
//!
//! `cargo run --release -p strut-eval --example calib_adapt -- FAMILY_SEED M1 [M2 ...]`
use strut_eval::family::score;
use strut_kf::strut::calibration::{CalibrateOptions, calibrate, holdout_rms_m};
use strut_kf::strut::offline::fuse_run;

const FACTORS: [f64; 8] = [0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0, 300.0];

fn main() {
    let Some((fam, a)) = strut_eval::family::diagnostic_args() else {
        eprintln!("usage: calib_adapt FAMILY_SEED M1 [M2 ...]");
        return;
    };
    for &i in &a {
        let m = fam.machine(i as usize);
        let cal_run = m.calibration_run(0).unwrap();
        let cal = calibrate(&cal_run.run, &CalibrateOptions::default()).unwrap();
        println!(
            "== machine {i} (cal {}) jerk {:.2e}",
            cal_run.profile.name(),
            cal.config.jerk_psd_m2ps5
        );
        for k in 0..2 {
            let ev = m.evaluation_run(k).unwrap();
            let mut blind = ev.run.clone();
            blind.reference = None;
            let out = &ev.config.encoder_outages;
            let mut rows = Vec::new();
            for f in FACTORS {
                let mut c = cal.config;
                c.jerk_psd_m2ps5 *= f;
                let fused = fuse_run(&blind, &c, &cal.fuse_options(false)).unwrap();
                let s = score(&blind, out, &fused, false).unwrap();
                let h = holdout_rms_m(&blind, &c, cal.encoder_latency_s);
                rows.push((f, s.std_m, fused.log_likelihood, h, fused.mean_nis));
            }
            let base = rows.iter().find(|r| (r.0 - 1.0).abs() < 1e-12).unwrap().1;
            let by_ll = rows.iter().max_by(|x, y| x.2.total_cmp(&y.2)).unwrap();
            let by_h = rows.iter().min_by(|x, y| x.3.total_cmp(&y.3)).unwrap();
            let best = rows.iter().min_by(|x, y| x.1.total_cmp(&y.1)).unwrap();
            println!(
                "   eval {k} {:>14}: as calibrated {:7.1} | by LL x{:<5} {:7.1} | by holdout x{:<5} {:7.1} | best x{:<5} {:7.1} um",
                ev.profile.name(),
                base * 1e6,
                by_ll.0,
                by_ll.1 * 1e6,
                by_h.0,
                by_h.1 * 1e6,
                best.0,
                best.1 * 1e6
            );
            for r in &rows {
                println!(
                    "      x{:<5} std {:7.1} um  ll {:12.1}  holdout {:7.2} um  nis {:.2}",
                    r.0,
                    r.1 * 1e6,
                    r.2,
                    r.3 * 1e6,
                    r.4
                );
            }
        }
    }
}
