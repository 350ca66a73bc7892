//! Scratch: calibrate on one seed of a machine, score on held-out seeds against the truth.
//! `cargo run --release -p strut-eval --example holdout`
use strut_kf::strut::calibration::{AutoOptions, CalibrateOptions, auto, calibrate};
use strut_kf::strut::fusion::FusionConfig;
use strut_kf::strut::offline::{FuseOptions, FusedRun, fuse_run};
use strut_kf::strut::run::Run;
use strut_sim::SimConfig;

fn score(run: &Run, f: &FusedRun, smoothed: bool) -> (f64, f64) {
    let t = run.truth.as_ref().unwrap();
    let es = if smoothed {
        f.smoothed.as_ref().unwrap()
    } else {
        &f.estimates
    };
    let mut errs = Vec::new();
    let mut j = 0;
    for e in es {
        if e.flags & strut_kf::strut::fusion::flags::UNINITIALISED != 0 {
            continue;
        }
        while j + 1 < t.t_ns.len() && t.t_ns[j] < e.t_ns {
            j += 1;
        }
        if t.t_ns[j] != e.t_ns {
            continue;
        }
        errs.push((e.position_m - t.position_m[j], e.sigma_position_m));
    }
    let n = errs.len() as f64;
    let mean = errs.iter().map(|x| x.0).sum::<f64>() / n;
    let std = (errs.iter().map(|x| (x.0 - mean).powi(2)).sum::<f64>() / n).sqrt();
    let cov = errs
        .iter()
        .filter(|x| (x.0 - mean).abs() <= 2.0 * x.1)
        .count() as f64
        / n;
    (std * 1e6, cov)
}

fn machine(name: &str) -> SimConfig {
    let mut c = match name {
        "stiff23" | "soft11" => SimConfig::preset("inclined_compliant").unwrap(),
        p => SimConfig::preset(p).unwrap(),
    };
    if name == "stiff23" {
        c.structure.compliance.natural_freq_hz = 23.0;
        c.structure.compliance.damping_ratio = 0.05;
        c.accel.model.inclination_rad = 0.0;
        c.encoder.latency_s = 0.0;
    }
    if name == "soft11" {
        c.structure.compliance.natural_freq_hz = 11.0;
        c.structure.compliance.damping_ratio = 0.2;
        c.accel.model.inclination_rad = 25f64.to_radians();
    }
    c
}

fn main() {
    let names: Vec<String> = std::env::args().skip(1).collect();
    let names = if names.is_empty() {
        vec![
            "gao2007".into(),
            "inclined_compliant".into(),
            "stiff23".into(),
            "soft11".into(),
        ]
    } else {
        names
    };
    for name in names {
        let cfg = machine(&name);
        let cal_run = strut_sim::simulate(&cfg, 1000).unwrap();
        let t0 = std::time::Instant::now();
        let me: usize = std::env::var("ME")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(300);
        let cal = calibrate(
            &cal_run,
            &CalibrateOptions {
                max_evaluations: me,
                ..CalibrateOptions::default()
            },
        )
        .unwrap();
        let t_cal = t0.elapsed().as_secs_f64();
        println!(
            "{name}: calibrate {t_cal:.1}s evals {} lat {:.2} ms (tuned {}) scale {:.3} m {:.1} µm cov {:?} std {:?} nis {:.2} k {:.3e} tau {:.2}ms R {:.2e} Q {:?} gate {:?}",
            cal.evaluations,
            cal.encoder_latency_s * 1e3,
            cal.latency_tuned,
            cal.noise_scale,
            cal.config.model_error_m * 1e6,
            cal.coverage_2sigma,
            cal.position_std_m.map(|x| x * 1e6),
            cal.mean_nis,
            cal.config.compliance_s2,
            cal.config.compliance_tau_s * 1e3,
            cal.config.r_encoder_m2,
            cal.config.process_noise,
            cal.config.gate_chi2
        );
        for seed in std::env::var("SEEDS")
            .ok()
            .map(|v| {
                v.split(',')
                    .map(|x| x.parse().unwrap())
                    .collect::<Vec<u64>>()
            })
            .unwrap_or(vec![1u64, 2])
        {
            let mut run = strut_sim::simulate(&cfg, seed).unwrap();
            run.reference = None;
            let paper = fuse_run(&run, &FusionConfig::paper(), &FuseOptions::default()).unwrap();
            let c = fuse_run(&run, &cal.config, &cal.fuse_options(true)).unwrap();
            let t1 = std::time::Instant::now();
            let a = auto(&run, &AutoOptions::default()).unwrap();
            let t_auto = t1.elapsed().as_secs_f64();
            let af = fuse_run(&run, &a.config, &a.fuse_options(true)).unwrap();
            let c_nosm = fuse_run(&run, &cal.config, &cal.fuse_options(false)).unwrap();
            let a_nosm = fuse_run(&run, &a.config, &a.fuse_options(false)).unwrap();
            println!(
                "  LL cal-config {:.1} auto-config {:.1} counters {:?}",
                c_nosm.log_likelihood, a_nosm.log_likelihood, c_nosm.counters
            );
            let (ps, pc) = score(&run, &paper, false);
            let (cs, cc) = score(&run, &c, false);
            let (css, csc) = score(&run, &c, true);
            let (as_, ac) = score(&run, &af, false);
            let (ass, asc) = score(&run, &af, true);
            println!(
                "  seed {seed}: paper {ps:.1}µm cov {pc:.2} | cal {cs:.1} cov {cc:.3} nis {:.2} | cal+smooth {css:.1} cov {csc:.3} | auto {as_:.1} cov {ac:.3} nis {:.2} ({t_auto:.1}s, lat {:.2}ms, k {:.2e}, m {:.1}µm) | auto+smooth {ass:.1} cov {asc:.3}",
                c.mean_nis,
                af.mean_nis,
                a.encoder_latency_s * 1e3,
                a.config.compliance_s2,
                a.config.model_error_m * 1e6
            );
        }
    }
}
