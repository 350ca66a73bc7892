//! Scratch: the default (`auto`) configuration against the paper's on held-out family
//! machines, scored against the truth (no reference is shown to `auto`).
//!
//! `cargo run --release -p strut-eval --example auto_family -- FAMILY_SEED FIRST COUNT [RUN_S]`
//! (defaults 2 0 8 20; evaluation runs 0 and 1 of each machine). Environment: `NOMETA=1`
//! strips the encoder-latency metadata (auto then tunes the latency).
use strut_eval::family::score;
use strut_kf::strut::calibration::{AutoOptions, auto};
use strut_kf::strut::fusion::FusionConfig;
use strut_kf::strut::offline::{FuseOptions, fuse_run};
use strut_sim::family::Family;

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let arg = |i: usize, d: f64| a.get(i).and_then(|s| s.parse().ok()).unwrap_or(d);
    let family_seed = arg(0, 2.0) as u64;
    let first = arg(1, 0.0) as usize;
    let count = arg(2, 8.0) as usize;
    let run_s = arg(3, 20.0);
    let fam = Family::new(family_seed).with_run_s(run_s);
    let (mut worse, mut cov_in, mut cov_n) = (0, 0usize, 0usize);
    let mut ratios = Vec::new();
    for i in first..first + count {
        let m = fam.machine(i);
        let p = m.params;
        for k in 0..2 {
            let fr = m.evaluation_run(k).unwrap();
            let mut run = fr.run.clone();
            run.reference = None;
            if std::env::var("NOMETA").is_ok() {
                run.metadata.retain(|(k, _)| k != "encoder.latency_s");
            }
            let outages = &fr.config.encoder_outages;
            let paper = fuse_run(&run, &FusionConfig::paper(), &FuseOptions::default()).unwrap();
            let ps = score(&run, outages, &paper, false).unwrap();
            let t0 = std::time::Instant::now();
            let cal = auto(&run, &AutoOptions::default()).unwrap();
            let t_auto = t0.elapsed().as_secs_f64();
            let af = fuse_run(&run, &cal.config, &cal.fuse_options(false)).unwrap();
            let s = score(&run, outages, &af, false).unwrap();
            cov_in += s.covered;
            cov_n += s.compared;
            if s.std_m > ps.std_m {
                worse += 1;
            }
            ratios.push(s.std_m / ps.std_m);
            let f_hz = cal.config.drive_frequency_hz();
            println!(
                "m{i} r{k} {:>14}: drive {:5.1} Hz ζ {:.3} lat {:.2} ms | paper {:8.1} µm | auto {:8.1} µm cov {:.3} nis {:5.2} | f {:6.1} Hz τ {:.2} ms lat {:.2} ms m {:6.1} µm {:.1} s",
                fr.profile.name(),
                p.drive_hz,
                p.damping,
                p.encoder_latency_ms,
                ps.std_m * 1e6,
                s.std_m * 1e6,
                s.covered as f64 / s.compared as f64,
                s.nis_mean,
                f_hz,
                cal.config.compliance_tau_s * 1e3,
                cal.encoder_latency_s * 1e3,
                cal.config.model_error_m * 1e6,
                t_auto
            );
        }
    }
    ratios.sort_by(f64::total_cmp);
    println!(
        "runs {} worse than paper {worse}, pooled coverage {:.3}, auto/paper median {:.3}, max {:.3}",
        ratios.len(),
        cov_in as f64 / cov_n as f64,
        ratios[ratios.len() / 2],
        ratios[ratios.len() - 1]
    );
}
