//! A randomised family of twin machines, for accuracy on runs never seen.
//!
//! [`Family::new`]`(family_seed)` is an endless, deterministic list of machines;
//! [`Family::machine`]`(index)` draws every parameter of one machine from the ranges of
//! [`ranges`] (log-uniform where a range spans a decade or more). A [`Machine`] keeps its drawn
//! parameters ([`MachineParams`], for reports) and the [`SimConfig`] they make. Its runs all
//! share those parameters; what changes from run to run is drawn from the run's seed: the
//! motion ([`MotionProfile`]: point-to-point moves, sine sweeps or back-and-forth moves, always
//! with dwells, always starting with a rest of [`ranges::INITIAL_REST_S`] for calibration at
//! rest), the times of the encoder's outages (some always during a move) and every noise draw.
//!
//! Calibration and evaluation runs take their seeds from disjoint ranges
//! ([`CALIBRATION_SEEDS`], [`EVALUATION_SEEDS`]), carried by [`RunSeed`], whose role is part of
//! its type: a calibration seed cannot be passed where an evaluation run is made, and
//! [`check_disjoint`] refuses any seed used in both roles.
//!
//! What the twin cannot express is listed in `docs/twin.md` (section "A randomised family").

use core::f64::consts::PI;
use core::ops::Range as SeedRange;

use rand::Rng;
use rand::rngs::StdRng;
use strut_kf::sensor::accel::{AccelErrorModel, AccelNoise, STANDARD_GRAVITY_MPS2};
use strut_kf::strut::run::Run;

use crate::motion::{Move, ProfileKind, Segment, SineSweep, Trajectory};
use crate::sensors::{AccelSensor, EncoderSensor, Outage, Timing};
use crate::structure::{Backlash, Compliance, Environment, PitchError, Structure, ThermalGrowth};
use crate::{Preset, SimConfig, SimError, rng_for, simulate, splitmix64};

/// Seeds of calibration runs: `[2⁴⁰, 2·2⁴⁰)`.
pub const CALIBRATION_SEEDS: SeedRange<u64> = (1 << 40)..(2 << 40);
/// Seeds of evaluation runs: `[2·2⁴⁰, 3·2⁴⁰)`, disjoint from [`CALIBRATION_SEEDS`].
pub const EVALUATION_SEEDS: SeedRange<u64> = (2 << 40)..(3 << 40);

/// Length of a family run, s.
pub const RUN_S: f64 = 20.0;

/// A parameter range: `[lo, hi]`, drawn uniformly, or log-uniformly when `log`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
    /// Draw `ln x` uniformly (the range spans decades).
    pub log: bool,
}

impl Range {
    const fn lin(lo: f64, hi: f64) -> Self {
        Self { lo, hi, log: false }
    }

    const fn log(lo: f64, hi: f64) -> Self {
        Self { lo, hi, log: true }
    }

    /// One draw.
    pub fn draw(&self, rng: &mut StdRng) -> f64 {
        let u: f64 = rng.random();
        let x = if self.log {
            (self.lo.ln() + u * (self.hi.ln() - self.lo.ln())).exp()
        } else {
            self.lo + u * (self.hi - self.lo)
        };
        x.clamp(self.lo, self.hi)
    }

    /// Whether `x` lies in the range (to rounding).
    pub fn contains(&self, x: f64) -> bool {
        let tol = 1e-9 * self.hi.abs().max(self.lo.abs());
        x >= self.lo - tol && x <= self.hi + tol
    }
}

/// The ranges every machine and run is drawn from (SI units in the names).
pub mod ranges {
    use super::Range;

    /// Drive-train mode frequency, Hz (log-uniform).
    pub const DRIVE_HZ: Range = Range::log(5.0, 60.0);
    /// Damping ratio of the drive mode (log-uniform: it spans 1.5 decades).
    pub const DAMPING: Range = Range::log(0.01, 0.3);
    /// Backlash width, m.
    pub const BACKLASH_M: Range = Range::lin(0.0, 20e-6);
    /// Thermal growth of the strut over one run, m.
    pub const THERMAL_GROWTH_M: Range = Range::lin(0.0, 60e-6);
    /// Strut inclination, degrees.
    pub const INCLINE_DEG: Range = Range::lin(0.0, 45.0);
    /// Encoder step (count), m (log-uniform).
    pub const ENCODER_STEP_M: Range = Range::log(0.5e-6, 10e-6);
    /// Encoder sample rate, Hz (log-uniform).
    pub const ENCODER_RATE_HZ: Range = Range::log(100.0, 2000.0);
    /// Encoder latency, s.
    pub const ENCODER_LATENCY_S: Range = Range::lin(0.0, 2e-3);
    /// Length of one encoder outage, s.
    pub const OUTAGE_S: Range = Range::lin(0.05, 0.3);
    /// Accelerometer sample rate, Hz (log-uniform).
    pub const ACCEL_RATE_HZ: Range = Range::log(1000.0, 20_000.0);
    /// |Accelerometer bias|, m/s² (log-uniform; 0.1–30 mg, trimmed industrial to consumer MEMS;
    /// the sign is drawn too).
    pub const ACCEL_BIAS_MPS2: Range = Range::log(1e-3, 0.3);
    /// Scale-factor error `K_sf − 1`.
    pub const SCALE_FACTOR_ERROR: Range = Range::lin(-0.02, 0.02);
    /// White-noise density, m/s²/√Hz (log-uniform; 20 µg/√Hz to 1 mg/√Hz).
    pub const WHITE_DENSITY: Range = Range::log(2e-4, 1e-2);
    /// σ of the Gauss–Markov bias drift, m/s² (log-uniform).
    pub const BIAS_DRIFT_MPS2: Range = Range::log(1e-4, 1e-2);
    /// Correlation time of the Gauss–Markov bias drift, s (log-uniform).
    pub const BIAS_DRIFT_TAU_S: Range = Range::log(1.0, 100.0);
    /// Bias random walk, m/s²/√s (log-uniform).
    pub const BIAS_RANDOM_WALK: Range = Range::log(1e-5, 1e-3);
    /// |Bias temperature coefficient|, m/s²/K (log-uniform; sign drawn).
    pub const TEMP_BIAS_COEFF: Range = Range::log(1e-4, 5e-3);
    /// Scale-factor temperature coefficient, 1/K.
    pub const TEMP_SCALE_COEFF: Range = Range::lin(-3e-4, 3e-4);
    /// Cross-axis coupling `S_z` (and `S_y`).
    pub const CROSS_COUPLING: Range = Range::lin(-0.01, 0.01);
    /// Ball-screw pitch-error amplitude, m.
    pub const PITCH_ERROR_M: Range = Range::lin(0.0, 5e-6);
    /// Heated strut length, m.
    pub const STRUT_LENGTH_M: Range = Range::lin(0.5, 1.0);
    /// Warm-up time constant, s (log-uniform).
    pub const WARMUP_TAU_S: Range = Range::log(20.0, 200.0);
    /// Velocity limit of the machine, m/s (log-uniform).
    pub const V_MAX_MPS: Range = Range::log(0.05, 0.5);
    /// Acceleration limit of the machine, m/s² (log-uniform).
    pub const A_MAX_MPS2: Range = Range::log(0.5, 10.0);
    /// Jerk limit of the machine, m/s³ (log-uniform).
    pub const J_MAX_MPS3: Range = Range::log(20.0, 500.0);
    /// The rest at the start of every run (calibration at rest), s.
    pub const INITIAL_REST_S: Range = Range::lin(1.5, 2.5);
    /// A dwell between motions, s.
    pub const DWELL_S: Range = Range::lin(0.2, 1.0);
}

/// Strut travel of every machine, m.
const TRAVEL_M: f64 = 0.4;
/// Lines a revolution of every family encoder (belt 1:1; the pitch sets the step).
const ENCODER_LINES: u32 = 1000;
/// Steel, 1/K.
const STEEL_ALPHA_PER_K: f64 = 11.5e-6;
/// Highest anti-alias cut-off, Hz (a MEMS part's bandwidth; the cut-off is `rate/5` below).
const MAX_ANTI_ALIAS_HZ: f64 = 1000.0;
/// Shortest final dwell of a run, s.
const MIN_FINAL_DWELL_S: f64 = 0.5;
/// Stream constant of the per-run motion generator.
const MOTION_STREAM: u64 = 0x0F0F;

/// What a run seed is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RunRole {
    /// A run with a reference, to calibrate on.
    Calibration,
    /// A run to score on (its reference is never shown to the workflow).
    Evaluation,
}

impl RunRole {
    /// The seeds of this role.
    pub fn seeds(self) -> SeedRange<u64> {
        match self {
            RunRole::Calibration => CALIBRATION_SEEDS,
            RunRole::Evaluation => EVALUATION_SEEDS,
        }
    }
}

/// The seed of one family run, with its role: constructed only inside the role's range.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct RunSeed {
    role: RunRole,
    value: u64,
}

impl RunSeed {
    /// A seed of `role`; an error when `value` lies outside the role's range.
    pub fn new(role: RunRole, value: u64) -> Result<Self, SimError> {
        if role.seeds().contains(&value) {
            Ok(Self { role, value })
        } else {
            Err(SimError::SeedRole {
                seed: value,
                reason: match role {
                    RunRole::Calibration => "not in the calibration range [1<<40, 2<<40)",
                    RunRole::Evaluation => "not in the evaluation range [2<<40, 3<<40)",
                },
            })
        }
    }

    /// Seed `k` of `role` for machine `index` of family `family_seed`.
    fn derive(role: RunRole, family_seed: u64, index: usize, k: u32) -> Self {
        let r = role.seeds();
        let tag = match role {
            RunRole::Calibration => 0xCA11,
            RunRole::Evaluation => 0xE7A1,
        };
        let h = splitmix64(
            family_seed ^ splitmix64(((index as u64) << 32) ^ u64::from(k) ^ (tag << 48)),
        );
        Self {
            role,
            value: r.start + h % (r.end - r.start),
        }
    }

    /// The role.
    pub fn role(&self) -> RunRole {
        self.role
    }

    /// The raw seed passed to [`simulate`].
    pub fn value(&self) -> u64 {
        self.value
    }
}

/// Refuses calibration and evaluation seed lists that share a seed (or hold a seed of the
/// wrong role).
pub fn check_disjoint(calibration: &[RunSeed], evaluation: &[RunSeed]) -> Result<(), SimError> {
    for (list, role) in [
        (calibration, RunRole::Calibration),
        (evaluation, RunRole::Evaluation),
    ] {
        if let Some(s) = list.iter().find(|s| s.role != role) {
            return Err(SimError::SeedRole {
                seed: s.value,
                reason: "listed in the other role",
            });
        }
    }
    if let Some(s) = calibration
        .iter()
        .find(|c| evaluation.iter().any(|e| e.value == c.value))
    {
        return Err(SimError::SeedRole {
            seed: s.value,
            reason: "used for calibration and for evaluation",
        });
    }
    Ok(())
}

/// The randomised family: machine `i` is a pure function of `(family_seed, i)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Family {
    /// Seed of the family.
    pub family_seed: u64,
    /// Length of every run, s ([`RUN_S`]; shorter for quick tests, at least 8 s).
    pub run_s: f64,
}

/// The drawn parameters of one machine (natural units in the names, for reports).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MachineParams {
    /// Drive mode, Hz.
    pub drive_hz: f64,
    /// Its damping ratio.
    pub damping: f64,
    /// Backlash, µm.
    pub backlash_um: f64,
    /// Thermal growth over a run, µm.
    pub thermal_growth_um: f64,
    /// Inclination, degrees.
    pub incline_deg: f64,
    /// Pitch-error amplitude, µm.
    pub pitch_error_um: f64,
    /// Encoder step, µm.
    pub encoder_step_um: f64,
    /// Encoder rate, Hz.
    pub encoder_rate_hz: f64,
    /// Encoder latency, ms.
    pub encoder_latency_ms: f64,
    /// Accelerometer rate, Hz.
    pub accel_rate_hz: f64,
    /// Accelerometer bias, m/s².
    pub accel_bias_mps2: f64,
    /// Scale factor `K_sf`.
    pub scale_factor: f64,
    /// White-noise density, m/s²/√Hz.
    pub white_density: f64,
    /// Gauss–Markov bias drift σ, m/s².
    pub bias_drift_mps2: f64,
    /// Its correlation time, s.
    pub bias_drift_tau_s: f64,
    /// Bias random walk, m/s²/√s.
    pub bias_random_walk: f64,
    /// Bias temperature coefficient, m/s²/K.
    pub temp_bias_coeff: f64,
    /// Scale-factor temperature coefficient, 1/K.
    pub temp_scale_coeff: f64,
    /// Velocity limit, m/s.
    pub v_max_mps: f64,
    /// Acceleration limit, m/s².
    pub a_max_mps2: f64,
    /// Jerk limit, m/s³.
    pub j_max_mps3: f64,
}

impl MachineParams {
    /// A one-line summary of the parameters that matter most.
    pub fn summary(&self) -> String {
        format!(
            "drive {:.1} Hz ζ {:.3}, backlash {:.1} µm, thermal {:.1} µm, incline {:.0}°, \
             encoder {:.2} µm @ {:.0} Hz +{:.2} ms, accel {:.0} Hz N {:.1e} bias {:+.1e}",
            self.drive_hz,
            self.damping,
            self.backlash_um,
            self.thermal_growth_um,
            self.incline_deg,
            self.encoder_step_um,
            self.encoder_rate_hz,
            self.encoder_latency_ms,
            self.accel_rate_hz,
            self.white_density,
            self.accel_bias_mps2
        )
    }
}

/// The kind of motion of one run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MotionProfile {
    /// Point-to-point moves (trapezoidal or S-curve) between random targets, with dwells.
    PointToPoint,
    /// Sine sweeps about a random position, with dwells.
    SineSweeps,
    /// Back-and-forth moves of one length, with dwells.
    BackAndForth,
}

impl MotionProfile {
    /// Every profile.
    pub const ALL: [MotionProfile; 3] = [
        MotionProfile::PointToPoint,
        MotionProfile::SineSweeps,
        MotionProfile::BackAndForth,
    ];

    /// Its name.
    pub fn name(self) -> &'static str {
        match self {
            MotionProfile::PointToPoint => "point_to_point",
            MotionProfile::SineSweeps => "sine_sweeps",
            MotionProfile::BackAndForth => "back_and_forth",
        }
    }
}

/// One machine of the family.
#[derive(Debug, Clone, PartialEq)]
pub struct Machine {
    /// Index in the family.
    pub index: usize,
    /// Name (`family-<seed>-m<index>`).
    pub name: String,
    /// The family it belongs to.
    pub family: Family,
    /// The drawn parameters.
    pub params: MachineParams,
    /// The machine's configuration without motion or outages (every run adds its own).
    pub base: SimConfig,
}

/// One simulated run of a machine, with what the run was made from.
#[derive(Debug, Clone, PartialEq)]
pub struct FamilyRun {
    /// Its seed (and role).
    pub seed: RunSeed,
    /// Its motion.
    pub profile: MotionProfile,
    /// The complete configuration (motion and encoder outages included).
    pub config: SimConfig,
    /// Time intervals of the commanded moves and sweeps, s.
    pub moving_s: Vec<(f64, f64)>,
    /// The simulated run (with truth and laser reference).
    pub run: Run,
}

impl Family {
    /// The family of `family_seed`, runs of [`RUN_S`].
    pub fn new(family_seed: u64) -> Self {
        Self {
            family_seed,
            run_s: RUN_S,
        }
    }

    /// The same family with runs of `run_s` seconds (clamped to ≥ 8 s).
    #[must_use]
    pub fn with_run_s(self, run_s: f64) -> Self {
        Self {
            run_s: run_s.max(8.0),
            ..self
        }
    }

    /// Machine `index`: every parameter drawn from [`ranges`].
    pub fn machine(&self, index: usize) -> Machine {
        use ranges as r;
        let mut rng = rng_for(
            self.family_seed ^ splitmix64(index as u64),
            0xFA_4117 ^ (index as u64),
        );
        let g = &mut rng;
        let sign = |g: &mut StdRng| if g.random::<bool>() { 1.0 } else { -1.0 };
        let p = MachineParams {
            drive_hz: r::DRIVE_HZ.draw(g),
            damping: r::DAMPING.draw(g),
            backlash_um: r::BACKLASH_M.draw(g) * 1e6,
            thermal_growth_um: r::THERMAL_GROWTH_M.draw(g) * 1e6,
            incline_deg: r::INCLINE_DEG.draw(g),
            pitch_error_um: r::PITCH_ERROR_M.draw(g) * 1e6,
            encoder_step_um: r::ENCODER_STEP_M.draw(g) * 1e6,
            encoder_rate_hz: r::ENCODER_RATE_HZ.draw(g),
            encoder_latency_ms: r::ENCODER_LATENCY_S.draw(g) * 1e3,
            accel_rate_hz: r::ACCEL_RATE_HZ.draw(g),
            accel_bias_mps2: sign(g) * r::ACCEL_BIAS_MPS2.draw(g),
            scale_factor: 1.0 + r::SCALE_FACTOR_ERROR.draw(g),
            white_density: r::WHITE_DENSITY.draw(g),
            bias_drift_mps2: r::BIAS_DRIFT_MPS2.draw(g),
            bias_drift_tau_s: r::BIAS_DRIFT_TAU_S.draw(g),
            bias_random_walk: r::BIAS_RANDOM_WALK.draw(g),
            temp_bias_coeff: sign(g) * r::TEMP_BIAS_COEFF.draw(g),
            temp_scale_coeff: r::TEMP_SCALE_COEFF.draw(g),
            v_max_mps: r::V_MAX_MPS.draw(g),
            a_max_mps2: r::A_MAX_MPS2.draw(g),
            j_max_mps3: r::J_MAX_MPS3.draw(g),
        };
        let strut_length_m = r::STRUT_LENGTH_M.draw(g);
        let tau_s = r::WARMUP_TAU_S.draw(g);
        let cross = [r::CROSS_COUPLING.draw(g), r::CROSS_COUPLING.draw(g)];
        let base = self.base_config(index, &p, strut_length_m, tau_s, cross, g);
        Machine {
            index,
            name: format!("family-{}-m{index}", self.family_seed),
            family: *self,
            params: p,
            base,
        }
    }

    fn base_config(
        &self,
        index: usize,
        p: &MachineParams,
        strut_length_m: f64,
        tau_s: f64,
        cross: [f64; 2],
        g: &mut StdRng,
    ) -> SimConfig {
        // Thermal growth G over the run T of a warm-up αL·ΔT·(1 − e^(−t/τ)): ΔT = G/(αL(1 − e^(−T/τ))).
        let alpha_l = STEEL_ALPHA_PER_K * strut_length_m;
        let temp_rise_k =
            p.thermal_growth_um * 1e-6 / (alpha_l * (1.0 - (-self.run_s / tau_s).exp()));
        let pitch_m = p.encoder_step_um * 1e-6 * f64::from(ENCODER_LINES);
        let accel_rate = p.accel_rate_hz;
        SimConfig {
            name: format!("family-{}-m{index}", self.family_seed),
            strut_name: "strut".to_owned(),
            travel_m: TRAVEL_M,
            trajectory: Trajectory::new(),
            settle_time_s: self.run_s,
            structure: Structure {
                compliance: Compliance {
                    enabled: true,
                    natural_freq_hz: p.drive_hz,
                    damping_ratio: p.damping,
                },
                backlash: Backlash {
                    enabled: true,
                    width_m: p.backlash_um * 1e-6,
                },
                pitch_error: PitchError {
                    enabled: true,
                    amplitude_m: p.pitch_error_um * 1e-6,
                    period_m: pitch_m,
                    phase_rad: 2.0 * PI * g.random::<f64>(),
                },
                thermal: ThermalGrowth {
                    enabled: true,
                    strut_length_m,
                    expansion_coeff_per_k: STEEL_ALPHA_PER_K,
                },
            },
            environment: Environment {
                start_temp_c: 18.0 + 6.0 * g.random::<f64>(),
                temp_rise_k,
                warmup_time_constant_s: tau_s,
            },
            accel: AccelSensor {
                timing: Timing {
                    rate_hz: accel_rate,
                    start_offset_s: 0.0,
                    jitter_s: 2e-6 * g.random::<f64>(),
                    dropout_probability: 1e-4 * g.random::<f64>(),
                },
                model: AccelErrorModel {
                    scale_factor: p.scale_factor,
                    bias_mps2: p.accel_bias_mps2,
                    cross_coupling_y: cross[0],
                    cross_coupling_z: cross[1],
                    temp_scale_coeff_per_k: p.temp_scale_coeff,
                    temp_bias_coeff_mps2_per_k: p.temp_bias_coeff,
                    inclination_rad: p.incline_deg.to_radians(),
                    gravity_mps2: STANDARD_GRAVITY_MPS2,
                    noise: AccelNoise {
                        white_density_mps2_per_rthz: p.white_density,
                        bias_gm_sigma_mps2: p.bias_drift_mps2,
                        bias_gm_corr_time_s: p.bias_drift_tau_s,
                        bias_random_walk_mps2_per_rts: p.bias_random_walk,
                    },
                    ..AccelErrorModel::ideal()
                },
                anti_alias_cutoff_hz: Some((accel_rate / 5.0).min(MAX_ANTI_ALIAS_HZ)),
                daq_bits: 16,
                daq_centre_v: 0.0,
                daq_half_range_v: 10.0,
                record_temperature: false,
            },
            encoder: EncoderSensor {
                timing: Timing {
                    rate_hz: p.encoder_rate_hz,
                    start_offset_s: 0.5 * g.random::<f64>() / p.encoder_rate_hz,
                    jitter_s: 5e-6 * g.random::<f64>(),
                    dropout_probability: 1e-3 * g.random::<f64>(),
                },
                lines_per_rev: ENCODER_LINES,
                quadrature_x4: false,
                belt_ratio: 1.0,
                screw_pitch_m: pitch_m,
                latency_s: p.encoder_latency_ms * 1e-3,
            },
            encoder_outages: Vec::new(),
            // The laser of the `inclined_compliant` preset: 1 kHz, σ 0.2 µm, 0.1 % dropouts.
            laser: Preset::InclinedCompliant.config().laser,
        }
    }
}

/// What a run is made from ([`Machine::run_config`]).
#[derive(Debug, Clone, PartialEq)]
pub struct RunPlan {
    /// The complete configuration (motion and encoder outages included).
    pub config: SimConfig,
    /// Its motion.
    pub profile: MotionProfile,
    /// Time intervals of the commanded moves and sweeps, s.
    pub moving_s: Vec<(f64, f64)>,
}

/// The motion of one run and the intervals it moves in.
struct Motion {
    trajectory: Trajectory,
    moving_s: Vec<(f64, f64)>,
}

/// Duration of one segment played alone, s.
fn segment_s(seg: Segment) -> Result<f64, SimError> {
    Ok(Trajectory::new().then(seg).plan()?.duration_s())
}

impl Machine {
    /// Calibration run `k` (seed from [`CALIBRATION_SEEDS`]).
    pub fn calibration_run(&self, k: u32) -> Result<FamilyRun, SimError> {
        self.run(self.seed(RunRole::Calibration, k))
    }

    /// Evaluation run `k` (seed from [`EVALUATION_SEEDS`]).
    pub fn evaluation_run(&self, k: u32) -> Result<FamilyRun, SimError> {
        self.run(self.seed(RunRole::Evaluation, k))
    }

    /// Seed `k` of `role` of this machine.
    pub fn seed(&self, role: RunRole, k: u32) -> RunSeed {
        RunSeed::derive(role, self.family.family_seed, self.index, k)
    }

    /// The run of `seed`: the machine's parameters, the seed's motion, outages and noise.
    pub fn run(&self, seed: RunSeed) -> Result<FamilyRun, SimError> {
        let RunPlan {
            config,
            profile,
            moving_s,
        } = self.run_config(seed)?;
        let mut run = simulate(&config, seed.value())?;
        run.metadata
            .push(("family.machine".to_owned(), self.name.clone()));
        run.metadata.push((
            "family.run_role".to_owned(),
            format!("{:?}", seed.role()).to_lowercase(),
        ));
        run.metadata
            .push(("family.motion".to_owned(), profile.name().to_owned()));
        Ok(FamilyRun {
            seed,
            profile,
            config,
            moving_s,
            run,
        })
    }

    /// The configuration of the run of `seed` (motion, outages), its profile and moving
    /// intervals, without simulating it.
    pub fn run_config(&self, seed: RunSeed) -> Result<RunPlan, SimError> {
        let mut rng = rng_for(seed.value(), MOTION_STREAM);
        let profile = MotionProfile::ALL[rng.random_range(0..MotionProfile::ALL.len())];
        let motion = self.motion(profile, &mut rng)?;
        let run_s = self.family.run_s;
        let mut config = self.base.clone();
        config.settle_time_s = (run_s - motion.trajectory.plan()?.duration_s()).max(0.0);
        config.trajectory = motion.trajectory;
        config.encoder_outages = outages(&motion.moving_s, run_s, &mut rng);
        Ok(RunPlan {
            config,
            profile,
            moving_s: motion.moving_s,
        })
    }

    /// Draws the motion: an initial rest, then blocks of the profile (each a motion and a
    /// dwell) while they fit before the final dwell.
    fn motion(&self, profile: MotionProfile, rng: &mut StdRng) -> Result<Motion, SimError> {
        let p = &self.params;
        let limit = self.family.run_s - MIN_FINAL_DWELL_S;
        let rest = ranges::INITIAL_REST_S.draw(rng);
        let mut segments = vec![Segment::Dwell { duration_s: rest }];
        let mut moving_s = Vec::new();
        let (mut t, mut x) = (rest, 0.0_f64);
        let back_forth_length = 0.05 + 0.25 * rng.random::<f64>();
        let mut failures = 0;
        while failures < 8 {
            let scale = 0.4 + 0.6 * rng.random::<f64>();
            let mv = |length_m: f64, rng: &mut StdRng| Move {
                length_m,
                v_max_mps: p.v_max_mps * scale,
                a_max_mps2: p.a_max_mps2 * scale,
                j_max_mps3: p.j_max_mps3 * scale,
                profile: if rng.random::<bool>() {
                    ProfileKind::SCurve
                } else {
                    ProfileKind::Trapezoidal
                },
            };
            let motion = match profile {
                MotionProfile::PointToPoint => {
                    let target = 0.02 + 0.36 * rng.random::<f64>();
                    Segment::Move(mv(target - x, rng))
                }
                MotionProfile::BackAndForth => {
                    let length = if x > 0.0 { -x } else { back_forth_length };
                    Segment::Move(mv(length, rng))
                }
                MotionProfile::SineSweeps if x == 0.0 => {
                    // First out to where the sweeps run.
                    Segment::Move(mv(0.05 + 0.25 * rng.random::<f64>(), rng))
                }
                MotionProfile::SineSweeps => {
                    let f_start_hz = 0.5 + 1.5 * rng.random::<f64>();
                    let f_end_hz =
                        (3.0_f64.ln() + rng.random::<f64>() * (20.0_f64 / 3.0).ln()).exp();
                    // Peak acceleration A·(2πf)² within the machine's limit.
                    let a_cap = p.a_max_mps2 * scale / (2.0 * PI * f_end_hz).powi(2);
                    let amplitude_m = (0.2e-3 * 10.0_f64.powf(rng.random::<f64>())).min(a_cap);
                    Segment::Sweep(SineSweep {
                        amplitude_m: amplitude_m.min(0.5 * (TRAVEL_M - x)),
                        f_start_hz,
                        f_end_hz,
                        duration_s: 1.5 + 2.5 * rng.random::<f64>(),
                    })
                }
            };
            let dwell = ranges::DWELL_S.draw(rng);
            let dt = segment_s(motion)?;
            if t + dt + dwell > limit {
                failures += 1;
                continue;
            }
            moving_s.push((t, t + dt));
            if let Segment::Move(m) = motion {
                x += m.length_m;
            }
            segments.push(motion);
            segments.push(Segment::Dwell { duration_s: dwell });
            t += dt + dwell;
        }
        if moving_s.is_empty() {
            return Err(SimError::InvalidParameter {
                what: "family.run_s",
                reason: "too short for a single motion after the initial rest",
            });
        }
        Ok(Motion {
            trajectory: Trajectory { segments },
            moving_s,
        })
    }
}

/// Two to four encoder outages of [`ranges::OUTAGE_S`]: the first inside a random motion
/// interval, the others anywhere after the initial rest.
fn outages(moving_s: &[(f64, f64)], run_s: f64, rng: &mut StdRng) -> Vec<Outage> {
    let n = rng.random_range(2..=4);
    let mut out = Vec::with_capacity(n);
    let after_rest = moving_s.first().map_or(0.0, |m| m.0);
    for i in 0..n {
        let duration_s = ranges::OUTAGE_S.draw(rng);
        let (lo, hi) = if i == 0 {
            let (a, b) = moving_s[rng.random_range(0..moving_s.len())];
            (a, (b - duration_s).max(a))
        } else {
            (after_rest, run_s - duration_s - 0.2)
        };
        out.push(Outage {
            start_s: lo + (hi - lo).max(0.0) * rng.random::<f64>(),
            duration_s,
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(r: Range, x: f64, what: &str) {
        assert!(r.contains(x), "{what} = {x} outside [{}, {}]", r.lo, r.hi);
    }

    #[test]
    fn every_drawn_parameter_is_within_its_range_over_200_machines() {
        use ranges as r;
        let fam = Family::new(7);
        let mut lo_hi = [(f64::MAX, f64::MIN); 3];
        for i in 0..200 {
            let m = fam.machine(i);
            let p = m.params;
            check(r::DRIVE_HZ, p.drive_hz, "drive");
            check(r::DAMPING, p.damping, "damping");
            check(r::BACKLASH_M, p.backlash_um * 1e-6, "backlash");
            check(r::THERMAL_GROWTH_M, p.thermal_growth_um * 1e-6, "thermal");
            check(r::INCLINE_DEG, p.incline_deg, "incline");
            check(r::PITCH_ERROR_M, p.pitch_error_um * 1e-6, "pitch");
            check(r::ENCODER_STEP_M, p.encoder_step_um * 1e-6, "step");
            check(r::ENCODER_RATE_HZ, p.encoder_rate_hz, "encoder rate");
            check(r::ENCODER_LATENCY_S, p.encoder_latency_ms * 1e-3, "latency");
            check(r::ACCEL_RATE_HZ, p.accel_rate_hz, "accel rate");
            check(r::ACCEL_BIAS_MPS2, p.accel_bias_mps2.abs(), "bias");
            check(r::SCALE_FACTOR_ERROR, p.scale_factor - 1.0, "scale");
            check(r::WHITE_DENSITY, p.white_density, "white");
            check(r::BIAS_DRIFT_MPS2, p.bias_drift_mps2, "drift");
            check(r::BIAS_DRIFT_TAU_S, p.bias_drift_tau_s, "drift tau");
            check(r::BIAS_RANDOM_WALK, p.bias_random_walk, "rw");
            check(r::TEMP_BIAS_COEFF, p.temp_bias_coeff.abs(), "tc bias");
            check(r::TEMP_SCALE_COEFF, p.temp_scale_coeff, "tc scale");
            // The configuration says what the parameters say.
            let c = &m.base;
            c.validate().unwrap();
            let step = c.encoder.quantiser().unwrap().step_m();
            check(r::ENCODER_STEP_M, step, "quantiser step");
            assert!((step * 1e6 - p.encoder_step_um).abs() < 1e-9);
            let env = &c.environment;
            let th = &c.structure.thermal;
            let growth = th.expansion_coeff_per_k * th.strut_length_m * env.rise_k(RUN_S).0;
            assert!(
                (growth * 1e6 - p.thermal_growth_um).abs() < 1e-9,
                "{growth}"
            );
            assert!((c.accel.model.inclination_rad.to_degrees() - p.incline_deg).abs() < 1e-9);
            for (k, v) in [p.drive_hz, p.encoder_rate_hz, p.accel_rate_hz]
                .into_iter()
                .enumerate()
            {
                lo_hi[k] = (lo_hi[k].0.min(v), lo_hi[k].1.max(v));
            }
        }
        // The draws cover their ranges (log-uniform: each end decade is hit).
        assert!(lo_hi[0].0 < 7.0 && lo_hi[0].1 > 45.0, "{lo_hi:?}");
        assert!(lo_hi[1].0 < 150.0 && lo_hi[1].1 > 1500.0, "{lo_hi:?}");
        assert!(lo_hi[2].0 < 1500.0 && lo_hi[2].1 > 15_000.0, "{lo_hi:?}");
    }

    #[test]
    fn runs_have_rest_dwells_motion_and_outages_in_range() {
        let fam = Family::new(3);
        let mut during_move = 0;
        let mut profiles = std::collections::HashSet::new();
        for i in 0..40 {
            let m = fam.machine(i);
            for role in [RunRole::Calibration, RunRole::Evaluation] {
                let seed = m.seed(role, 0);
                let RunPlan {
                    config: c,
                    profile,
                    moving_s: moving,
                } = m.run_config(seed).unwrap();
                profiles.insert(profile);
                c.validate().unwrap();
                let plan = c.trajectory.plan().unwrap();
                assert!((c.duration_s(&plan) - RUN_S).abs() < 1e-9);
                assert!(c.settle_time_s >= MIN_FINAL_DWELL_S - 1e-9);
                let Segment::Dwell { duration_s } = c.trajectory.segments[0] else {
                    panic!("a run starts at rest");
                };
                assert!(ranges::INITIAL_REST_S.contains(duration_s));
                assert!(!moving.is_empty());
                // Every motion is followed by a dwell.
                for w in c.trajectory.segments.windows(2) {
                    if !matches!(w[0], Segment::Dwell { .. }) {
                        assert!(matches!(w[1], Segment::Dwell { .. }));
                    }
                }
                assert!((2..=4).contains(&c.encoder_outages.len()));
                for o in &c.encoder_outages {
                    assert!(ranges::OUTAGE_S.contains(o.duration_s));
                    assert!(o.end_s() <= RUN_S);
                }
                let first = c.encoder_outages[0];
                if moving
                    .iter()
                    .any(|&(a, b)| first.start_s >= a && first.start_s < b)
                {
                    during_move += 1;
                }
            }
        }
        assert_eq!(during_move, 80, "the first outage starts during a motion");
        assert_eq!(profiles.len(), 3);
    }

    #[test]
    fn same_seed_same_run_and_runs_of_a_machine_differ() {
        let fam = Family::new(11).with_run_s(8.0);
        let m = fam.machine(2);
        let a = m.evaluation_run(0).unwrap();
        let b = fam.machine(2).evaluation_run(0).unwrap();
        // Bit-identical (NaN marks dropped samples, so compare bits, not values).
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert!(a.config == b.config && a.seed == b.seed && a.moving_s == b.moving_s);
        assert!(bits(&a.run.accel.accel_mps2) == bits(&b.run.accel.accel_mps2));
        assert!(bits(&a.run.encoder.position_m) == bits(&b.run.encoder.position_m));
        let truth = |r: &FamilyRun| bits(&r.run.truth.as_ref().unwrap().position_m);
        assert!(truth(&a) == truth(&b));
        assert!(a.run.metadata == b.run.metadata);
        let c = m.evaluation_run(1).unwrap();
        assert_ne!(a.run.accel.accel_mps2, c.run.accel.accel_mps2);
        // Same machine parameters in every run.
        assert_eq!(a.config.structure, c.config.structure);
        assert_eq!(a.config.accel, c.config.accel);
        assert_eq!(a.run.meta("family.run_role"), Some("evaluation"));
        // Encoder samples in an outage are dropped.
        let o = a.config.encoder_outages[0];
        let e = &a.run.encoder;
        let inside: Vec<bool> = (0..e.len())
            .filter(|&j| o.contains(e.t_ns[j] as f64 * 1e-9))
            .map(|j| e.valid[j])
            .collect();
        assert!(!inside.is_empty() && inside.iter().all(|v| !v));
    }

    #[test]
    fn calibration_and_evaluation_seeds_are_disjoint_and_checked() {
        let fam = Family::new(5);
        let mut cal = Vec::new();
        let mut ev = Vec::new();
        for i in 0..50 {
            let m = fam.machine(i);
            for k in 0..3 {
                cal.push(m.seed(RunRole::Calibration, k));
                ev.push(m.seed(RunRole::Evaluation, k));
            }
        }
        assert!(cal.iter().all(|s| CALIBRATION_SEEDS.contains(&s.value())));
        assert!(ev.iter().all(|s| EVALUATION_SEEDS.contains(&s.value())));
        check_disjoint(&cal, &ev).unwrap();
        // The wrong range, the wrong list, a shared seed: refused.
        assert!(RunSeed::new(RunRole::Evaluation, cal[0].value()).is_err());
        assert!(RunSeed::new(RunRole::Calibration, 42).is_err());
        assert!(matches!(
            check_disjoint(&ev, &ev),
            Err(SimError::SeedRole { .. })
        ));
        let forged = RunSeed {
            role: RunRole::Evaluation,
            value: cal[3].value(),
        };
        assert!(matches!(
            check_disjoint(&cal, &[forged]),
            Err(SimError::SeedRole { .. })
        ));
        // Different machines and k give different seeds.
        let mut all: Vec<u64> = cal.iter().chain(&ev).map(RunSeed::value).collect();
        all.sort_unstable();
        all.dedup();
        assert_eq!(all.len(), 300);
    }
}
