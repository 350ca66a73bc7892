//! # strut-sim — a seeded digital twin of the PKM-strut rig
//!
//! The rig of Gao, Webb & Gindy (*Evaluation of a Low-cost Inertial Dynamic Measurement
//! System*) as a simulator: a commanded motion ([`motion`]) drives the motor; the structure
//! between motor and strut end adds what an encoder cannot see ([`structure`]: compliance,
//! backlash, pitch error, thermal growth); the strut-end accelerometer (the core's error model
//! of eq. (1), an anti-alias filter, the core's 16-bit DAQ quantiser), the motor-side encoder
//! (the core's encoder quantiser) and a laser interferometer on the true length record it
//! ([`sensors`]). The result is the core's run model, [`strut_kf::strut::run::Run`].
//!
//! ```
//! use strut_sim::{SimConfig, simulate};
//!
//! let config = SimConfig::preset("gao2007")?;
//! let run = simulate(&config, 42)?;
//! assert_eq!(run.meta("sim.seed"), Some("42"));
//! assert!(run.accel.len() > 3000);
//! # Ok::<(), strut_sim::SimError>(())
//! ```
//!
//! ## Determinism
//!
//! All randomness comes from `rand` 0.9's `StdRng` (ChaCha12) seeded with
//! `StdRng::seed_from_u64`. Each stream has its own generator, seeded with
//! `splitmix64(seed ⊕ stream constant)`, so the accelerometer noise does not change when, say,
//! the laser's rate does. The same seed and configuration give a bit-identical [`Run`] with the
//! same dependency versions (`StdRng`'s algorithm may change between `rand` releases).
//!
//! ## Truth
//!
//! [`Run::truth`] is sampled at the accelerometer's timestamps (including dropped samples):
//! true strut length (motor + pitch error + backlash + compliance deflection + thermal growth),
//! strut-end velocity and the unfiltered strut-end acceleration along the strut (without
//! gravity: the kinematic acceleration whose double integral is the length).

use rand::SeedableRng;
use rand::rngs::StdRng;
use strut_kf::sensor::accel::BiasDrift;
use strut_kf::strut::run::{AccelStream, PositionStream, Run, Truth};

pub mod config;
mod error;
pub mod family;
pub mod hexapod;
pub mod motion;
pub mod presets;
pub mod sensors;
pub mod structure;

pub use config::SimConfig;
pub use error::SimError;
pub use presets::Preset;

use sensors::{accel_sample, dropped, normal};
use structure::{EndState, Plant};

/// Stream constants of the per-stream generators.
mod stream {
    pub const ACCEL_TIMING: u64 = 0x0A11;
    pub const ACCEL_NOISE: u64 = 0x0A12;
    pub const ENCODER_TIMING: u64 = 0x0E11;
    pub const ENCODER_NOISE: u64 = 0x0E12;
    pub const LASER_TIMING: u64 = 0x0111;
    pub const LASER_NOISE: u64 = 0x0112;
}

/// SplitMix64 finaliser (Steele et al. 2014), used to derive the per-stream seeds.
fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn rng_for(seed: u64, stream: u64) -> StdRng {
    StdRng::seed_from_u64(splitmix64(
        seed ^ stream.wrapping_mul(0xD1B5_4A32_D192_ED03),
    ))
}

fn s_of(ns: u64) -> f64 {
    strut_kf::strut::run::ns_to_s(ns)
}

/// Simulates one run of the configured rig with the given seed.
///
/// Validates the configuration first ([`SimConfig::validate`]); the returned [`Run`] has an
/// accelerometer stream, an encoder stream (with counts), the laser reference when enabled,
/// the truth at the accelerometer stamps, and metadata: `sim.preset`, `sim.seed`, `sim.rng`,
/// `sim.crate_version`, `sim.duration_s`, `sim.truth_at` and the whole configuration
/// ([`SimConfig::to_metadata`]).
pub fn simulate(config: &SimConfig, seed: u64) -> Result<Run, SimError> {
    let plan = config.validate()?;
    let duration = config.duration_s(&plan);

    // Timestamps of every stream.
    let accel_t = config
        .accel
        .timing
        .stamps_ns(duration, &mut rng_for(seed, stream::ACCEL_TIMING));
    let laser_t = if config.laser.enabled {
        config
            .laser
            .timing
            .stamps_ns(duration, &mut rng_for(seed, stream::LASER_TIMING))
    } else {
        Vec::new()
    };
    let enc_t = config
        .encoder
        .timing
        .stamps_ns(duration, &mut rng_for(seed, stream::ENCODER_TIMING));

    // Physics at the accelerometer and laser stamps, in time order.
    let mut plant = Plant::new(
        &plan,
        config.structure,
        config.environment,
        config.accel.anti_alias_cutoff_hz,
    );
    let mut accel_states: Vec<EndState> = Vec::with_capacity(accel_t.len());
    let mut laser_states: Vec<EndState> = Vec::with_capacity(laser_t.len());
    let (mut i, mut j) = (0, 0);
    while i < accel_t.len() || j < laser_t.len() {
        let take_accel = j >= laser_t.len() || (i < accel_t.len() && accel_t[i] <= laser_t[j]);
        if take_accel {
            accel_states.push(plant.advance_to(s_of(accel_t[i])));
            i += 1;
        } else {
            laser_states.push(plant.advance_to(s_of(laser_t[j])));
            j += 1;
        }
    }

    let (accel, truth) = accel_stream(config, seed, accel_t, &accel_states)?;
    let encoder = encoder_stream(config, seed, &plan, enc_t)?;
    let reference = config
        .laser
        .enabled
        .then(|| laser_stream(config, seed, laser_t, &laser_states));

    let mut metadata = vec![
        ("sim.preset".to_owned(), config.name.clone()),
        ("sim.seed".to_owned(), seed.to_string()),
        (
            "sim.rng".to_owned(),
            "rand 0.9 StdRng (ChaCha12), seed_from_u64(splitmix64(seed ^ stream))".to_owned(),
        ),
        (
            "sim.crate_version".to_owned(),
            env!("CARGO_PKG_VERSION").to_owned(),
        ),
        ("sim.duration_s".to_owned(), format!("{duration:?}")),
        ("sim.truth_at".to_owned(), "accel timestamps".to_owned()),
    ];
    metadata.extend(config.to_metadata());
    let run = Run {
        strut: config.strut_name.clone(),
        accel,
        encoder,
        reference,
        truth: Some(truth),
        metadata,
    };
    run.validate()?;
    Ok(run)
}

/// The accelerometer stream and the truth, both at the accelerometer stamps.
fn accel_stream(
    config: &SimConfig,
    seed: u64,
    t_ns: Vec<u64>,
    states: &[EndState],
) -> Result<(AccelStream, Truth), SimError> {
    let adc = config.accel.adc()?;
    let n = t_ns.len();
    let mut rng = rng_for(seed, stream::ACCEL_NOISE);
    let mut drift = BiasDrift::stationary(&config.accel.model.noise, normal(&mut rng))?;
    let mut accel = AccelStream {
        t_ns,
        accel_mps2: Vec::with_capacity(n),
        cross_y_mps2: None,
        cross_z_mps2: None,
        temperature_c: config
            .accel
            .record_temperature
            .then(|| Vec::with_capacity(n)),
        valid: Vec::with_capacity(n),
    };
    let mut truth = Truth {
        t_ns: accel.t_ns.clone(),
        position_m: Vec::with_capacity(n),
        velocity_mps: Vec::with_capacity(n),
        accel_mps2: Vec::with_capacity(n),
    };
    for (k, st) in states.iter().enumerate() {
        let dt = if k == 0 {
            0.0
        } else {
            s_of(accel.t_ns[k]) - s_of(accel.t_ns[k - 1])
        };
        let (value, saturated) = accel_sample(
            &config.accel,
            &adc,
            st.filtered_accel_mps2,
            st.temp_c,
            dt,
            &mut drift,
            &mut rng,
        )?;
        let drop = dropped(&mut rng, config.accel.timing.dropout_probability);
        accel.accel_mps2.push(if drop { f64::NAN } else { value });
        accel.valid.push(!drop && !saturated);
        if let Some(tc) = accel.temperature_c.as_mut() {
            tc.push(st.temp_c);
        }
        truth.position_m.push(st.position_m);
        truth.velocity_mps.push(st.velocity_mps);
        truth.accel_mps2.push(st.accel_mps2);
    }
    Ok((accel, truth))
}

/// The encoder: motor side, delayed by its latency, quantised by the core.
fn encoder_stream(
    config: &SimConfig,
    seed: u64,
    plan: &motion::Plan,
    t_ns: Vec<u64>,
) -> Result<PositionStream, SimError> {
    let quantiser = config.encoder.quantiser()?;
    let mut rng = rng_for(seed, stream::ENCODER_NOISE);
    let m = t_ns.len();
    let mut position_m = Vec::with_capacity(m);
    let mut count = Vec::with_capacity(m);
    let mut valid = Vec::with_capacity(m);
    for &t in &t_ns {
        let motor_m = plan.state_at(s_of(t) - config.encoder.latency_s).position_m;
        let c = quantiser.count(motor_m)?;
        // Always draw, so the dropout sequence does not depend on the outages.
        let drop = dropped(&mut rng, config.encoder.timing.dropout_probability)
            || config.encoder_outages.iter().any(|o| o.contains(s_of(t)));
        position_m.push(if drop {
            f64::NAN
        } else {
            quantiser.position_m(c)
        });
        count.push(if drop { 0 } else { c });
        valid.push(!drop);
    }
    Ok(PositionStream {
        t_ns,
        position_m,
        count: Some(count),
        valid,
    })
}

/// The laser reference of the true length.
fn laser_stream(
    config: &SimConfig,
    seed: u64,
    t_ns: Vec<u64>,
    states: &[EndState],
) -> PositionStream {
    let mut rng = rng_for(seed, stream::LASER_NOISE);
    let l = t_ns.len();
    let mut position_m = Vec::with_capacity(l);
    let mut valid = Vec::with_capacity(l);
    for st in states {
        let noise = config.laser.noise_sigma_m * normal(&mut rng);
        let drop = dropped(&mut rng, config.laser.timing.dropout_probability);
        position_m.push(if drop {
            f64::NAN
        } else {
            st.position_m + noise
        });
        valid.push(!drop);
    }
    PositionStream {
        t_ns,
        position_m,
        count: None,
        valid,
    }
}
