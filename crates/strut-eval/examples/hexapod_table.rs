//! The hexapod tool-point table on the twin (what `strut demo --hexapod` prints), with each
//! run's figures as they end: `cargo run -p strut-eval --example hexapod_table -- SEEDS...`.

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let seeds: Vec<u64> = std::env::args()
        .skip(1)
        .map(|s| s.parse())
        .collect::<Result<_, _>>()?;
    let seeds = if seeds.is_empty() {
        vec![2, 3, 4]
    } else {
        seeds
    };
    let t = strut_eval::hexapod::hexapod_table(
        ("hexapod-gough", 1),
        &strut_sim::hexapod::PRESET_NAMES,
        &seeds,
        120,
        &mut |p, s, r| {
            println!(
                "{p} seed {s}: encoder {:.2} µm {:.2} µrad, fused {:.2} µm {:.2} µrad, within 7.81: {:.3}",
                r.encoder.position_rms_m * 1e6,
                r.encoder.orientation_rms_rad * 1e6,
                r.fused.position_rms_m * 1e6,
                r.fused.orientation_rms_rad * 1e6,
                r.fused.within_chi2_95
            );
        },
    )?;
    let f = &t.pose_fit;
    println!(
        "pose fit: x{:.3}, {:.3} of {} poses within 7.81 (tracker {:.2} um, {:.2} urad)",
        f.factor,
        f.within_chi2_95,
        f.poses,
        f.tracker_position_sigma_m * 1e6,
        f.tracker_angle_sigma_rad * 1e6
    );
    for c in &t.calibrations {
        println!(
            "leg calibration: std {:?} µm, coverage {:?}, model error {:.2} µm, latency {:.2} ms",
            c.position_std_m.map(|x| x * 1e6),
            c.coverage_2sigma,
            c.config.model_error_m * 1e6,
            c.encoder_latency_s * 1e3
        );
    }
    Ok(())
}
