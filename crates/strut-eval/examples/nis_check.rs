//! Scratch: where the default (`auto`) fuse's NIS comes from on held-out family machines:
//! the tuning window's mean NIS against the rest of the run's, and the share of the mean that
//! the largest 1 % of fixes carry.
//!
//! `cargo run --release -p strut-eval --example nis_check -- FAMILY_SEED FIRST COUNT`
use strut_kf::strut::calibration::{AutoOptions, auto};
use strut_kf::strut::offline::fuse_run;

fn main() {
    let Some((fam, a)) = strut_eval::family::diagnostic_args() else {
        eprintln!("usage: nis_check FAMILY_SEED FIRST COUNT");
        return;
    };
    for i in a[0]..a[0] + a[1] {
        let m = fam.machine(i as usize);
        let fr = m.evaluation_run(0).unwrap();
        let mut run = fr.run.clone();
        run.reference = None;
        let cal = auto(&run, &AutoOptions::default()).unwrap();
        let f = fuse_run(&run, &cal.config, &cal.fuse_options(false)).unwrap();
        let t0 = run.accel.t_ns[0];
        let split = t0 + (cal.window_s * 1e9) as u64;
        let (mut inw, mut out) = (Vec::new(), Vec::new());
        for (e, fx) in f.estimates.iter().zip(&f.fixes) {
            if let Some(fx) = fx {
                if e.t_ns < split {
                    inw.push(fx.nis);
                } else {
                    out.push(fx.nis);
                }
            }
        }
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        let mut all: Vec<f64> = inw.iter().chain(&out).copied().collect();
        all.sort_by(f64::total_cmp);
        let n = all.len();
        let top: f64 = all[n - n / 100..].iter().sum::<f64>() / all.iter().sum::<f64>();
        println!(
            "m{i:<2} window {:5.1} s scale {:8.2} | nis window {:6.2} rest {:6.2} all {:6.2} | top1% share {:.2} median {:.2}",
            cal.window_s,
            cal.noise_scale,
            mean(&inw),
            mean(&out),
            f.mean_nis,
            top,
            all[n / 2]
        );
    }
}
