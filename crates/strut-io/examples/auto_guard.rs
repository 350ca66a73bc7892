//! Scratch: on a run file with a reference, the held-out encoder error and the true error of
//! auto's configuration against the paper's.
//! `cargo run --release -p strut-io --example auto_guard -- RUN.mcap`
use strut_kf::strut::calibration::{AutoOptions, auto, holdout_rms_m};
use strut_kf::strut::fusion::FusionConfig;
use strut_kf::strut::offline::{FuseOptions, fuse_run};

fn main() {
    let path = std::env::args().nth(1).expect("RUN.mcap");
    let run = strut_io::read_run(&path, "strut").expect("read");
    let cal = auto(&run, &AutoOptions::default()).expect("auto");
    let w = run.window(run.accel.t_ns[0] + 20_000_000_000);
    for (name, cfg, lat) in [
        ("auto", cal.config, cal.encoder_latency_s),
        ("paper", FusionConfig::paper(), 0.0),
    ] {
        let h = holdout_rms_m(&w, &cfg, lat);
        let f = fuse_run(
            &run,
            &cfg,
            &FuseOptions {
                smooth: false,
                encoder_latency_s: lat,
            },
        )
        .unwrap();
        let r = run.reference.as_ref().unwrap();
        let t: Vec<u64> = f.estimates.iter().map(|e| e.t_ns).collect();
        let p: Vec<f64> = f.estimates.iter().map(|e| e.position_m).collect();
        let s = strut_kf::strut::metrics::compare_to_reference(
            &t,
            &p,
            &r.t_ns,
            &r.position_m,
            Some(&r.valid),
            20_000_000,
        )
        .unwrap();
        println!(
            "{name}: held-out {:.2} um, true std {:.2} um",
            h * 1e6,
            s.std * 1e6
        );
    }
}
