//! `auto` on a machine unlike the twin: the synthetic run of `strut bench-gen` (a rigid drive,
//! no latency, one slow sinusoid, a noisy accelerometer). Without a reference a quasi-static
//! deflection or a latency cannot be told from the filter's own lag there, and a drive or a
//! latency tuned anyway puts `k·a` or `v·latency` into the estimate: before the Occam step of
//! `strut_kf::strut::calibration::auto`, auto's error was 57.6 µm against the paper configuration's
//! 1.5 µm on this run. It must stay within 1.5× of the paper's.

use strut_io::synthetic::{SyntheticRun, write_synthetic};
use strut_kf::strut::calibration::{AutoOptions, auto};
use strut_kf::strut::fusion::FusionConfig;
use strut_kf::strut::metrics::{DEFAULT_MAX_REFERENCE_GAP_NS, compare_to_reference};
use strut_kf::strut::offline::{FuseOptions, fuse_run};
use strut_kf::strut::run::Run;

fn std_m(run: &Run, cfg: &FusionConfig<f64>, latency_s: f64) -> f64 {
    let opts = FuseOptions {
        smooth: false,
        encoder_latency_s: latency_s,
    };
    let f = fuse_run(run, cfg, &opts).unwrap();
    let r = run.reference.as_ref().unwrap();
    let t: Vec<u64> = f.estimates.iter().map(|e| e.t_ns).collect();
    let p: Vec<f64> = f.estimates.iter().map(|e| e.position_m).collect();
    compare_to_reference(
        &t,
        &p,
        &r.t_ns,
        &r.position_m,
        Some(&r.valid),
        DEFAULT_MAX_REFERENCE_GAP_NS,
    )
    .unwrap()
    .std
}

#[test]
fn auto_is_no_worse_than_the_paper_on_a_rigid_slow_sinusoid() {
    let dir = std::env::temp_dir().join(format!("strut-auto-rigid-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bench.mcap");
    let spec = SyntheticRun {
        duration_s: 20.0,
        ..SyntheticRun::default()
    };
    write_synthetic(&path, &spec, &mut |_| {}).unwrap();
    let run = strut_io::read_run(&path, "strut").unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    let cal = auto(&run, &AutoOptions::default()).unwrap();
    let auto_std = std_m(&run, &cal.config, cal.encoder_latency_s);
    let paper_std = std_m(&run, &FusionConfig::paper(), 0.0);
    assert!(
        auto_std <= 1.5 * paper_std,
        "auto {:.2} µm against the paper's {:.2} µm (k {:.3e} s², latency {:.3} ms)",
        auto_std * 1e6,
        paper_std * 1e6,
        cal.config.compliance_s2,
        cal.encoder_latency_s * 1e3
    );
}
