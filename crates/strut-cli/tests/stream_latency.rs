//! The streaming pass (`strut_io::pipeline::fuse_file`) against the offline driver on a run
//! with encoder latency: the hold-back buffer applies every fix at its corrected time in
//! order, so the two give the same estimates bit for bit (before it, the stream applied late
//! fixes through the delayed-fix approximation).

use strut_io::pipeline::{PipelineOptions, fuse_file};
use strut_kf::strut::calibration::{CalibrateOptions, calibrate};
use strut_kf::strut::offline::fuse_run;
use strut_sim::SimConfig;

#[test]
fn streaming_with_latency_equals_the_offline_driver() {
    let cfg = SimConfig::preset("inclined_compliant").unwrap();
    assert!(cfg.encoder.latency_s > 0.0);
    let run = strut_sim::simulate(&cfg, 3).unwrap();
    let dir = std::env::temp_dir().join(format!("strut-cli-stream-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let input = dir.join("in.mcap");
    strut_io::write_run(&input, &run, &strut_io::WriterOptions::default()).unwrap();
    let cal = calibrate(
        &run,
        &CalibrateOptions {
            max_evaluations: 30,
            ..CalibrateOptions::default()
        },
    )
    .unwrap();
    assert!(cal.encoder_latency_s > 0.0);
    let back = strut_io::read_run(&input, "strut").unwrap();
    let off = fuse_run(&back, &cal.config, &cal.fuse_options(false)).unwrap();
    let out = dir.join("out.mcap");
    let mut o = PipelineOptions::new("strut", cal.config, 20_000_000);
    o.encoder_latency_s = cal.encoder_latency_s;
    o.estimate_block = Some(0);
    let rep = fuse_file(&input, &out, &o).unwrap();
    assert_eq!(rep.counters, off.counters);
    assert_eq!(rep.mean_nis.to_bits(), off.mean_nis.to_bits());
    let est = strut_io::read_estimates(&out, "strut").unwrap();
    assert_eq!(est.len(), off.estimates.len());
    for ((t, e), o) in est.iter().zip(&off.estimates) {
        assert_eq!(*t, o.t_ns);
        assert_eq!(e.position_m.to_bits(), o.position_m.to_bits(), "at {t} ns");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
