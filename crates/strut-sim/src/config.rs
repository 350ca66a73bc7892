//! The complete configuration of one simulated run, and its record as run metadata.

use strut_kf::sensor::accel::AccelErrorModel;

use crate::SimError;
use crate::motion::{Move, Plan, ProfileKind, Segment, Trajectory};
use crate::sensors::{AccelSensor, EncoderSensor, LaserSensor, Outage};
use crate::structure::{Environment, Structure, nonneg, pos};

/// Most samples one stream may hold (a guard against a typo such as a 1e9 Hz rate).
pub const MAX_SAMPLES_PER_STREAM: usize = 50_000_000;

/// Everything a run depends on besides the seed. All fields are public; units are in the
/// names (SI). Start from [`SimConfig::preset`] and change what you need; [`SimConfig::validate`]
/// (called by [`crate::simulate`]) checks it.
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    /// Name recorded as `sim.preset` (the preset's name, or what the caller sets).
    pub name: String,
    /// Strut name of the run (MCAP topic prefix).
    pub strut_name: String,
    /// Usable travel of the strut from home, m (> 0): the motion must stay in `[0, travel_m]`.
    pub travel_m: f64,
    /// Commanded motion, from home at t = 0.
    pub trajectory: Trajectory,
    /// Recording time after the trajectory ends, s (≥ 0).
    pub settle_time_s: f64,
    /// Structural errors between motor and strut end.
    pub structure: Structure,
    /// Temperature history of strut and accelerometer.
    pub environment: Environment,
    /// Strut-end accelerometer.
    pub accel: AccelSensor,
    /// Motor-side encoder.
    pub encoder: EncoderSensor,
    /// Contiguous outages of the encoder (on top of its independent per-sample dropouts).
    pub encoder_outages: Vec<Outage>,
    /// Laser-interferometer reference.
    pub laser: LaserSensor,
}

impl SimConfig {
    /// The configuration of a named preset (see [`crate::presets::NAMES`]).
    pub fn preset(name: &str) -> Result<SimConfig, SimError> {
        crate::presets::Preset::by_name(name).map(crate::presets::Preset::config)
    }

    /// Plans the trajectory and checks every parameter: rates and limits > 0 and finite,
    /// probabilities in `[0, 1)`, anti-alias cut-off below Nyquist, the motion within the
    /// travel, the core's own checks of the error model, DAQ and encoder, and the sample counts.
    pub fn validate(&self) -> Result<Plan, SimError> {
        pos(self.travel_m, "travel_m")?;
        nonneg(self.settle_time_s, "settle_time_s")?;
        let plan = self.trajectory.plan()?;
        let (lo, hi) = plan.position_range_m();
        let tol = 1e-12 * self.travel_m;
        if lo < -tol || hi > self.travel_m + tol {
            return Err(SimError::OutOfTravel {
                min_m: lo,
                max_m: hi,
                travel_m: self.travel_m,
            });
        }
        self.structure.validate()?;
        self.environment.validate()?;
        self.accel.validate()?;
        self.encoder.validate()?;
        for o in &self.encoder_outages {
            o.validate()?;
        }
        self.laser.validate()?;
        let duration = self.duration_s(&plan);
        if !(duration.is_finite() && duration > 0.0) {
            return Err(SimError::InvalidParameter {
                what: "settle_time_s",
                reason: "the run (trajectory + settle time) must last > 0 s",
            });
        }
        for (stream, t) in [
            ("accel", &self.accel.timing),
            ("encoder", &self.encoder.timing),
            ("laser", &self.laser.timing),
        ] {
            let n = t.sample_count(duration);
            if n.is_nan() || n > MAX_SAMPLES_PER_STREAM as f64 {
                return Err(SimError::TooManySamples {
                    stream,
                    samples: n,
                    limit: MAX_SAMPLES_PER_STREAM,
                });
            }
        }
        Ok(plan)
    }

    /// Duration of the run for a planned trajectory, s.
    pub fn duration_s(&self, plan: &Plan) -> f64 {
        plan.duration_s() + self.settle_time_s
    }

    /// This configuration lengthened to a run of `duration_s` seconds: the motion (the
    /// trajectory, one cycle) is repeated as many whole times as fit before the settle time,
    /// and the rest of the run is recorded at rest after the last cycle (the settle time grows
    /// by what is left, less than one cycle). A motion that ends away from home (a single move
    /// out, as `gao2007`) alternates with its mirror image (the segments in reverse order,
    /// each move reversed), so the strut goes out and back and stays within its travel. A
    /// trajectory that is only rest becomes one rest of `duration_s`.
    ///
    /// # Errors
    /// [`SimError::InvalidParameter`] for a `duration_s` that is not finite and > 0,
    /// [`SimError::DurationTooShort`] below one cycle and the settle time, and the errors of
    /// [`Trajectory::plan`].
    pub fn with_duration_s(&self, duration_s: f64) -> Result<SimConfig, SimError> {
        pos(duration_s, "duration_s")?;
        let plan = self.trajectory.plan()?;
        let cycle_s = plan.duration_s();
        let min_s = cycle_s + self.settle_time_s;
        if duration_s < min_s {
            return Err(SimError::DurationTooShort { duration_s, min_s });
        }
        let mut out = self.clone();
        if cycle_s <= 0.0 {
            out.settle_time_s = duration_s;
            return Ok(out);
        }
        let returns_home = plan.final_position_m().abs() <= 1e-12 * self.travel_m.max(1.0);
        let mirror: Vec<Segment> = self
            .trajectory
            .segments
            .iter()
            .rev()
            .map(|seg| match *seg {
                Segment::Move(mv) => Segment::Move(Move {
                    length_m: -mv.length_m,
                    ..mv
                }),
                other => other,
            })
            .collect();
        // Whole cycles that fit before the settle time (at least one, checked above).
        let cycles = (((duration_s - self.settle_time_s) / cycle_s).floor() as usize).max(1);
        out.trajectory.segments = (0..cycles)
            .flat_map(|k| {
                if returns_home || k % 2 == 0 {
                    self.trajectory.segments.clone()
                } else {
                    mirror.clone()
                }
            })
            .collect();
        out.settle_time_s = (duration_s - out.trajectory.plan()?.duration_s()).max(0.0);
        Ok(out)
    }

    /// The configuration as `key=value` metadata (dotted keys, floats in Rust's shortest
    /// round-trip form, so the record reproduces the configuration exactly).
    pub fn to_metadata(&self) -> Vec<(String, String)> {
        let mut m = Meta::default();
        m.s("sim.name", &self.name);
        m.s("strut_name", &self.strut_name);
        m.f("travel_m", self.travel_m);
        m.f("settle_time_s", self.settle_time_s);
        m.u("trajectory.segments", self.trajectory.segments.len() as u64);
        for (i, seg) in self.trajectory.segments.iter().enumerate() {
            let v = match seg {
                Segment::Dwell { duration_s } => format!("dwell duration_s={duration_s:?}"),
                Segment::Move(mv) => format!(
                    "move profile={} length_m={:?} v_max_mps={:?} a_max_mps2={:?} j_max_mps3={:?}",
                    match mv.profile {
                        ProfileKind::Trapezoidal => "trapezoidal",
                        ProfileKind::SCurve => "s_curve",
                    },
                    mv.length_m,
                    mv.v_max_mps,
                    mv.a_max_mps2,
                    mv.j_max_mps3
                ),
                Segment::Sweep(sw) => format!(
                    "sweep amplitude_m={:?} f_start_hz={:?} f_end_hz={:?} duration_s={:?}",
                    sw.amplitude_m, sw.f_start_hz, sw.f_end_hz, sw.duration_s
                ),
            };
            m.s(&format!("trajectory.segment.{i}"), &v);
        }
        let st = &self.structure;
        m.b("structure.compliance.enabled", st.compliance.enabled);
        m.f(
            "structure.compliance.natural_freq_hz",
            st.compliance.natural_freq_hz,
        );
        m.f(
            "structure.compliance.damping_ratio",
            st.compliance.damping_ratio,
        );
        m.b("structure.backlash.enabled", st.backlash.enabled);
        m.f("structure.backlash.width_m", st.backlash.width_m);
        m.b("structure.pitch_error.enabled", st.pitch_error.enabled);
        m.f(
            "structure.pitch_error.amplitude_m",
            st.pitch_error.amplitude_m,
        );
        m.f("structure.pitch_error.period_m", st.pitch_error.period_m);
        m.f("structure.pitch_error.phase_rad", st.pitch_error.phase_rad);
        m.b("structure.thermal.enabled", st.thermal.enabled);
        m.f(
            "structure.thermal.strut_length_m",
            st.thermal.strut_length_m,
        );
        m.f(
            "structure.thermal.expansion_coeff_per_k",
            st.thermal.expansion_coeff_per_k,
        );
        let env = &self.environment;
        m.f("environment.start_temp_c", env.start_temp_c);
        m.f("environment.temp_rise_k", env.temp_rise_k);
        m.f(
            "environment.warmup_time_constant_s",
            env.warmup_time_constant_s,
        );
        let a = &self.accel;
        m.timing("accel.timing", &a.timing);
        model_meta(&mut m, &a.model);
        m.s(
            "accel.anti_alias_cutoff_hz",
            &a.anti_alias_cutoff_hz
                .map_or_else(|| "none".to_owned(), |f| format!("{f:?}")),
        );
        m.u("accel.daq_bits", u64::from(a.daq_bits));
        m.f("accel.daq_centre_v", a.daq_centre_v);
        m.f("accel.daq_half_range_v", a.daq_half_range_v);
        m.b("accel.record_temperature", a.record_temperature);
        let e = &self.encoder;
        m.timing("encoder.timing", &e.timing);
        m.u("encoder.lines_per_rev", u64::from(e.lines_per_rev));
        m.b("encoder.quadrature_x4", e.quadrature_x4);
        m.f("encoder.belt_ratio", e.belt_ratio);
        m.f("encoder.screw_pitch_m", e.screw_pitch_m);
        m.f("encoder.latency_s", e.latency_s);
        if let Ok(q) = e.quantiser() {
            m.f("encoder.step_m", q.step_m());
        }
        m.u("encoder_outages", self.encoder_outages.len() as u64);
        for (i, o) in self.encoder_outages.iter().enumerate() {
            m.s(
                &format!("encoder_outage.{i}"),
                &format!("start_s={:?} duration_s={:?}", o.start_s, o.duration_s),
            );
        }
        let l = &self.laser;
        m.b("laser.enabled", l.enabled);
        m.timing("laser.timing", &l.timing);
        m.f("laser.noise_sigma_m", l.noise_sigma_m);
        m.0
    }
}

fn model_meta(m: &mut Meta, model: &AccelErrorModel<f64>) {
    m.f("accel.model.scale_factor", model.scale_factor);
    m.f(
        "accel.model.sensitivity_nominal_v_per_mps2",
        model.sensitivity_nominal_v_per_mps2,
    );
    m.f("accel.model.bias_mps2", model.bias_mps2);
    m.f("accel.model.cross_coupling_y", model.cross_coupling_y);
    m.f("accel.model.cross_coupling_z", model.cross_coupling_z);
    m.f(
        "accel.model.temp_scale_coeff_per_k",
        model.temp_scale_coeff_per_k,
    );
    m.f(
        "accel.model.temp_bias_coeff_mps2_per_k",
        model.temp_bias_coeff_mps2_per_k,
    );
    m.f(
        "accel.model.reference_temperature_k",
        model.reference_temperature_k,
    );
    m.f("accel.model.inclination_rad", model.inclination_rad);
    m.f("accel.model.gravity_mps2", model.gravity_mps2);
    let n = &model.noise;
    m.f(
        "accel.model.noise.white_density_mps2_per_rthz",
        n.white_density_mps2_per_rthz,
    );
    m.f("accel.model.noise.bias_gm_sigma_mps2", n.bias_gm_sigma_mps2);
    m.f(
        "accel.model.noise.bias_gm_corr_time_s",
        n.bias_gm_corr_time_s,
    );
    m.f(
        "accel.model.noise.bias_random_walk_mps2_per_rts",
        n.bias_random_walk_mps2_per_rts,
    );
}

#[derive(Default)]
struct Meta(Vec<(String, String)>);

impl Meta {
    fn s(&mut self, k: &str, v: &str) {
        self.0.push((k.to_owned(), v.to_owned()));
    }
    fn f(&mut self, k: &str, v: f64) {
        self.0.push((k.to_owned(), format!("{v:?}")));
    }
    fn u(&mut self, k: &str, v: u64) {
        self.0.push((k.to_owned(), v.to_string()));
    }
    fn b(&mut self, k: &str, v: bool) {
        self.0.push((k.to_owned(), v.to_string()));
    }
    fn timing(&mut self, prefix: &str, t: &crate::sensors::Timing) {
        self.f(&format!("{prefix}.rate_hz"), t.rate_hz);
        self.f(&format!("{prefix}.start_offset_s"), t.start_offset_s);
        self.f(&format!("{prefix}.jitter_s"), t.jitter_s);
        self.f(
            &format!("{prefix}.dropout_probability"),
            t.dropout_probability,
        );
    }
}
