//! A motion controller's loop: one strut at 10 kHz, the encoder at 1 kHz, the paper's filter.
//!
//! `cargo run --release -p strut-kf --example controller`
//!
//! The pattern a controller links: build the filter once, then per tick one
//! `step_accel` and, when the encoder has a reading, one `fix_encoder`. Nothing in the loop
//! allocates or panics: every call returns a `Result`, and a refused sample (non-finite, out
//! of order, gated) leaves the filter usable and is counted and flagged.
use strut_kf::strut::fusion::{FusionConfig, StrutFusion, flags};

/// The strut's true extension at `t_s`: a 40 mm move with a 1 s period, m.
fn truth_m(t_s: f64) -> f64 {
    0.02 * (1.0 - (core::f64::consts::TAU * t_s).cos())
}

fn main() -> Result<(), strut_kf::Error> {
    const ACCEL_HZ: u64 = 10_000;
    const ENCODER_EVERY: u64 = 10; // 1 kHz
    const STEP_M: f64 = 1e-6; // the encoder's resolution
    let dt_ns = 1_000_000_000 / ACCEL_HZ;
    let mut filter = StrutFusion::<f64>::new(FusionConfig::paper())?;
    let mut worst_m = 0.0_f64;
    for tick in 0..3 * ACCEL_HZ {
        let t_ns = tick * dt_ns;
        let t_s = t_ns as f64 * 1e-9;
        // What the sensors would read: the true acceleration plus a 0.05 m/s² bias, and the
        // position quantised to the encoder's step.
        let w = core::f64::consts::TAU;
        let accel_mps2 = 0.02 * w * w * (w * t_s).cos() + 0.05;
        let estimate = filter.step_accel(t_ns, accel_mps2)?;
        if tick % ENCODER_EVERY == 0 {
            let reading_m = (truth_m(t_s) / STEP_M).round() * STEP_M;
            // A gated or invalid fix is an `Err` the loop goes on from.
            let _ = filter.fix_encoder(t_ns, reading_m);
        }
        if estimate.flags & flags::UNINITIALISED == 0 && t_s > 0.5 {
            worst_m = worst_m.max((estimate.position_m - truth_m(t_s)).abs());
        }
    }
    let e = filter.estimate();
    println!(
        "after 3 s: position {:.4} mm (σ {:.2} µm), worst error after 0.5 s {:.1} µm",
        e.position_m * 1e3,
        e.sigma_position_m * 1e6,
        worst_m * 1e6
    );
    println!("counters: {:?}", filter.counters());
    Ok(())
}
