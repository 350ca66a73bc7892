//! Named configurations of the rig. The reasoning behind every value the paper does not state is
//! in `docs/twin.md`.
//!
//! * [`Preset::Gao2007`] (`gao2007`) — the paper's rig as far as the paper states it: a 300 mm
//!   move, accelerometer noise σ = 0.3 m/s², 16-bit DAQ, encoder 500 ppr / 3:1 belt / 5 mm
//!   pitch (3.33 µm a count), laser reference; a level strut.
//! * [`Preset::InclinedCompliant`] (`inclined_compliant`) — harder: a 30° inclined strut (gravity
//!   enters eq. (1) as `g·sin θ`), 5 kHz accelerometer, a strong 15 Hz lightly damped drive
//!   mode, bigger backlash and pitch error, a warming strut, back-and-forth moves and a sine
//!   sweep, an encoder at 500 Hz (10× slower than the accelerometer) with 1 ms latency, jitter
//!   and dropouts on every stream.
//! * [`Preset::Ideal`] (`ideal`) — every error off (rigid strut, ideal noise-free accelerometer,
//!   noise-free laser); only the quantisers remain. For tests and demonstrations.

use strut_kf::sensor::accel::{AccelErrorModel, AccelNoise, STANDARD_GRAVITY_MPS2};

use crate::SimError;
use crate::config::SimConfig;
use crate::motion::{Move, ProfileKind, Segment, SineSweep, Trajectory};
use crate::sensors::{AccelSensor, EncoderSensor, LaserSensor, Timing};
use crate::structure::{Backlash, Compliance, Environment, PitchError, Structure, ThermalGrowth};

/// The names of all presets, in [`Preset::ALL`] order.
pub const NAMES: [&str; 3] = ["gao2007", "inclined_compliant", "ideal"];

/// A named configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Preset {
    /// The paper's rig (`gao2007`).
    Gao2007,
    /// Inclined, compliant, fast (`inclined_compliant`).
    InclinedCompliant,
    /// Every error off (`ideal`).
    Ideal,
}

impl Preset {
    /// Every preset.
    pub const ALL: [Preset; 3] = [Preset::Gao2007, Preset::InclinedCompliant, Preset::Ideal];

    /// The preset of a name (exact, lower case; see [`NAMES`]).
    pub fn by_name(name: &str) -> Result<Preset, SimError> {
        Self::ALL
            .into_iter()
            .find(|p| p.name() == name)
            .ok_or_else(|| SimError::UnknownPreset(name.to_owned()))
    }

    /// The preset's name.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Gao2007 => NAMES[0],
            Preset::InclinedCompliant => NAMES[1],
            Preset::Ideal => NAMES[2],
        }
    }

    /// The preset's configuration.
    pub fn config(self) -> SimConfig {
        match self {
            Preset::Gao2007 => gao2007(),
            Preset::InclinedCompliant => inclined_compliant(),
            Preset::Ideal => ideal(),
        }
    }
}

/// White-noise density giving the paper's measured σ = 0.3 m/s² at 1 kHz, m/s²/√Hz.
pub const GAO2007_WHITE_DENSITY_MPS2_PER_RTHZ: f64 = 0.3 * 0.031_622_776_601_683_79;

fn gao2007() -> SimConfig {
    let rate = 1000.0;
    SimConfig {
        name: "gao2007".to_owned(),
        strut_name: "strut".to_owned(),
        travel_m: 0.4,
        trajectory: Trajectory::new()
            .then(Segment::Dwell { duration_s: 0.5 })
            .then(Segment::Move(Move {
                length_m: 0.3,
                v_max_mps: 0.15,
                a_max_mps2: 0.5,
                j_max_mps3: 5.0,
                profile: ProfileKind::SCurve,
            }))
            .then(Segment::Dwell { duration_s: 1.0 }),
        settle_time_s: 0.5,
        structure: Structure {
            // The 3:1 belt stage between the motor (encoder) and the screw is the soft element.
            // 8 Hz makes the encoder–laser discrepancy ≈ 0.07 mm STD (0.24 mm max) over the move,
            // the order of the paper's KF error against its laser (0.12–0.15 mm): with
            // R = (3 µm)² the paper's filter follows the encoder, so that error *is* the rig's
            // encoder–strut discrepancy. See docs/twin.md.
            compliance: Compliance {
                enabled: true,
                natural_freq_hz: 8.0,
                damping_ratio: 0.05,
            },
            backlash: Backlash::default(),
            pitch_error: PitchError::default(),
            thermal: ThermalGrowth::default(),
        },
        environment: Environment::default(),
        accel: AccelSensor {
            timing: Timing::regular(rate),
            model: AccelErrorModel {
                scale_factor: 1.005,
                bias_mps2: 0.005,
                cross_coupling_y: 0.0,
                cross_coupling_z: 0.001,
                temp_scale_coeff_per_k: 1e-4,
                temp_bias_coeff_mps2_per_k: 1e-4,
                noise: AccelNoise {
                    white_density_mps2_per_rthz: GAO2007_WHITE_DENSITY_MPS2_PER_RTHZ,
                    bias_gm_sigma_mps2: 0.003,
                    bias_gm_corr_time_s: 5.0,
                    bias_random_walk_mps2_per_rts: 1e-4,
                },
                ..AccelErrorModel::ideal()
            },
            anti_alias_cutoff_hz: Some(200.0),
            daq_bits: 16,
            daq_centre_v: 0.0,
            daq_half_range_v: 10.0,
            record_temperature: false,
        },
        encoder: EncoderSensor::paper(rate),
        encoder_outages: Vec::new(),
        laser: LaserSensor {
            enabled: true,
            timing: Timing::regular(500.0),
            noise_sigma_m: 0.2e-6,
        },
    }
}

/// Back and forth twice (200 mm S-curves), out 100 mm, a 0.5–10 Hz sweep, back.
fn inclined_trajectory() -> Trajectory {
    let out = Move {
        length_m: 0.2,
        v_max_mps: 0.5,
        a_max_mps2: 5.0,
        j_max_mps3: 200.0,
        profile: ProfileKind::SCurve,
    };
    let mut trajectory = Trajectory::back_and_forth(out, 0.3, 2);
    trajectory.segments.push(Segment::Move(Move {
        length_m: 0.1,
        profile: ProfileKind::Trapezoidal,
        ..out
    }));
    trajectory.segments.push(Segment::Sweep(SineSweep {
        amplitude_m: 0.5e-3,
        f_start_hz: 0.5,
        f_end_hz: 10.0,
        duration_s: 4.0,
    }));
    trajectory.segments.push(Segment::Move(Move {
        length_m: -0.1,
        profile: ProfileKind::Trapezoidal,
        ..out
    }));
    trajectory.segments.push(Segment::Dwell { duration_s: 0.5 });
    trajectory
}

fn inclined_compliant() -> SimConfig {
    let rate = 5000.0;
    let trajectory = inclined_trajectory();
    SimConfig {
        name: "inclined_compliant".to_owned(),
        strut_name: "strut".to_owned(),
        travel_m: 0.4,
        trajectory,
        settle_time_s: 0.5,
        structure: Structure {
            compliance: Compliance {
                enabled: true,
                natural_freq_hz: 15.0,
                damping_ratio: 0.02,
            },
            backlash: Backlash {
                enabled: true,
                width_m: 20e-6,
            },
            pitch_error: PitchError {
                enabled: true,
                amplitude_m: 5e-6,
                period_m: 5e-3,
                phase_rad: 0.7,
            },
            thermal: ThermalGrowth::default(),
        },
        environment: Environment {
            start_temp_c: 22.0,
            temp_rise_k: 2.0,
            warmup_time_constant_s: 60.0,
        },
        accel: AccelSensor {
            timing: Timing {
                rate_hz: rate,
                start_offset_s: 0.0,
                jitter_s: 2e-6,
                dropout_probability: 1e-4,
            },
            model: AccelErrorModel {
                scale_factor: 1.01,
                bias_mps2: 0.05,
                cross_coupling_y: 0.005,
                cross_coupling_z: 0.01,
                temp_scale_coeff_per_k: 2e-4,
                temp_bias_coeff_mps2_per_k: 5e-4,
                inclination_rad: 30.0_f64.to_radians(),
                gravity_mps2: STANDARD_GRAVITY_MPS2,
                noise: AccelNoise {
                    white_density_mps2_per_rthz: GAO2007_WHITE_DENSITY_MPS2_PER_RTHZ,
                    bias_gm_sigma_mps2: 0.005,
                    bias_gm_corr_time_s: 10.0,
                    bias_random_walk_mps2_per_rts: 2e-4,
                },
                ..AccelErrorModel::ideal()
            },
            anti_alias_cutoff_hz: Some(1000.0),
            daq_bits: 16,
            daq_centre_v: 0.0,
            daq_half_range_v: 10.0,
            record_temperature: true,
        },
        encoder: EncoderSensor {
            timing: Timing {
                rate_hz: 500.0,
                start_offset_s: 0.0003,
                jitter_s: 5e-6,
                dropout_probability: 1e-3,
            },
            latency_s: 1e-3,
            ..EncoderSensor::paper(500.0)
        },
        encoder_outages: Vec::new(),
        laser: LaserSensor {
            enabled: true,
            timing: Timing {
                rate_hz: 1000.0,
                start_offset_s: 0.0,
                jitter_s: 1e-6,
                dropout_probability: 1e-3,
            },
            noise_sigma_m: 0.2e-6,
        },
    }
}

fn ideal() -> SimConfig {
    let base = gao2007();
    SimConfig {
        name: "ideal".to_owned(),
        structure: Structure::rigid(),
        environment: Environment {
            temp_rise_k: 0.0,
            ..Environment::default()
        },
        accel: AccelSensor {
            model: AccelErrorModel::ideal(),
            anti_alias_cutoff_hz: None,
            ..base.accel
        },
        laser: LaserSensor {
            noise_sigma_m: 0.0,
            ..base.laser
        },
        ..base
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_preset_by_name_and_valid() {
        for (p, n) in Preset::ALL.into_iter().zip(NAMES) {
            assert_eq!(Preset::by_name(n), Ok(p));
            assert_eq!(p.name(), n);
            let c = SimConfig::preset(n).unwrap();
            assert_eq!(c.name, n);
            c.validate().unwrap();
        }
        assert!(matches!(
            Preset::by_name("nope"),
            Err(SimError::UnknownPreset(_))
        ));
    }

    #[test]
    fn gao2007_density_is_paper_sigma() {
        let c = gao2007();
        let s = c
            .accel
            .model
            .noise
            .white_sigma_mps2(1.0 / c.accel.timing.rate_hz)
            .unwrap();
        assert!((s - 0.3).abs() < 1e-12);
    }
}
