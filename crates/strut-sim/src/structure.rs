//! The strut's structure: what lies between the motor (where the encoder is) and the strut end
//! (where the accelerometer is and what the laser measures) — the errors an encoder cannot see.
//!
//! The chain, from the motor outwards:
//!
//! 1. **Motor** position `x_m(t)`: the commanded motion ([`crate::motion`]); the servo is taken
//!    as ideal, so the motor-side encoder reads exactly this (quantised, see [`crate::sensors`]).
//! 2. **Ball-screw pitch error** (periodic): the nut is at `s = x_m + e_p(x_m)` with
//!    `e_p(x) = A·(sin(2πx/P + φ) − sin φ)` (zero at home), period `P` = the screw pitch.
//! 3. **Backlash** between screw and nut, a play (dead-band) of width `b`: the nut position
//!    `u` obeys `u ← clamp(u, s, s + b)` and starts at `u = s`. Moving out, `u = s`; after a
//!    reversal the screw travels `b` back before the nut follows, then `u = s + b`. So the
//!    strut end stays `b` further out than the motor says on every inward move.
//! 4. **Drive-train compliance** (belt, screw, bearings, strut): the strut end of mass `m` hangs
//!    on the nut through a spring–damper of natural frequency `f_n` and damping ratio `ζ`:
//!    `ẍ_e = ω_n²·(u − x_e) + 2ζω_n·(u̇ − ẋ_e)`, `ω_n = 2πf_n`. Under a steady acceleration
//!    `a` the end lags the nut by `a/ω_n²` (the elastic lag, proportional to the driving force
//!    `m·a`; for `m = 5 kg` and `f_n = 40 Hz` the stiffness is `k = m·ω_n² = 0.32 N/µm`);
//!    every change of acceleration rings the mode. A constant load (gravity on an inclined
//!    strut) only shifts the equilibrium, which the home position absorbs; the state is the
//!    deflection from that equilibrium.
//! 5. **Thermal growth** of the strut: the length grows by `α·L·(T(t) − T(0))` with the strut
//!    temperature `T(t) = T₀ + ΔT·(1 − e^(−t/τ))` (a warm-up, [`Environment`]).
//!
//! True strut length (the laser's and the truth's position) `x = x_e + α·L·(T(t) − T(0))`.
//!
//! **Integration.** With compliance off, the nut-to-end link is rigid and position, velocity
//! and acceleration are closed forms. With compliance on (and for the accelerometer's
//! anti-alias filter, [`crate::sensors`]) the linear ODE is integrated by classical RK4 with a
//! fixed step of at most `1/(100·f)` for the highest mode/filter frequency `f` (and ≤ 100 µs),
//! shortened to land exactly on every sample time. At 100 steps a period the RK4 amplitude and
//! phase errors of the oscillator are below 1e-8 a period. The backlash state is advanced at
//! step ends (exact while the motion does not reverse inside a step).

use core::f64::consts::{PI, SQRT_2};

use crate::SimError;
use crate::motion::{MotionState, Plan};

/// Drive-train compliance: one mass–spring–damper mode between nut and strut end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Compliance {
    /// Switch.
    pub enabled: bool,
    /// Natural frequency `f_n` of the axial mode, Hz (> 0).
    pub natural_freq_hz: f64,
    /// Damping ratio `ζ`, dimensionless (≥ 0).
    pub damping_ratio: f64,
}

/// Backlash (play) between ball screw and nut.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Backlash {
    /// Switch.
    pub enabled: bool,
    /// Width of the play `b`, m (≥ 0).
    pub width_m: f64,
}

/// Periodic ball-screw lead (pitch) error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PitchError {
    /// Switch.
    pub enabled: bool,
    /// Amplitude `A`, m (≥ 0).
    pub amplitude_m: f64,
    /// Period `P`, m (> 0; the screw pitch, one error cycle a screw revolution).
    pub period_m: f64,
    /// Phase `φ`, rad.
    pub phase_rad: f64,
}

/// Thermal growth of the strut.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThermalGrowth {
    /// Switch.
    pub enabled: bool,
    /// Length of the strut that heats up, m (> 0).
    pub strut_length_m: f64,
    /// Linear expansion coefficient `α`, 1/K (steel ≈ 11.5e-6).
    pub expansion_coeff_per_k: f64,
}

/// The temperature history of strut and sensor: a first-order warm-up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Environment {
    /// Temperature at t = 0, °C.
    pub start_temp_c: f64,
    /// Total rise `ΔT` approached as t → ∞, K (may be negative: cooling).
    pub temp_rise_k: f64,
    /// Time constant `τ` of the warm-up, s (> 0).
    pub warmup_time_constant_s: f64,
}

/// Every structural error, each switchable.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Structure {
    /// Drive-train compliance.
    pub compliance: Compliance,
    /// Screw–nut backlash.
    pub backlash: Backlash,
    /// Periodic pitch error.
    pub pitch_error: PitchError,
    /// Thermal growth.
    pub thermal: ThermalGrowth,
}

impl Default for Compliance {
    /// 40 Hz, ζ = 0.05: a belt-and-ball-screw strut of a few kg (see the module docs).
    fn default() -> Self {
        Self {
            enabled: true,
            natural_freq_hz: 40.0,
            damping_ratio: 0.05,
        }
    }
}

impl Default for Backlash {
    /// 5 µm: an unpreloaded rolled ball screw.
    fn default() -> Self {
        Self {
            enabled: true,
            width_m: 5e-6,
        }
    }
}

impl Default for PitchError {
    /// 2 µm amplitude a 5 mm revolution (the paper's screw pitch).
    fn default() -> Self {
        Self {
            enabled: true,
            amplitude_m: 2e-6,
            period_m: 5e-3,
            phase_rad: 0.0,
        }
    }
}

impl Default for ThermalGrowth {
    /// A 0.6 m steel strut.
    fn default() -> Self {
        Self {
            enabled: true,
            strut_length_m: 0.6,
            expansion_coeff_per_k: 11.5e-6,
        }
    }
}

impl Default for Environment {
    /// 20 °C, rising 0.5 K with a 10 min time constant (motor heat soaking into the strut).
    fn default() -> Self {
        Self {
            start_temp_c: 20.0,
            temp_rise_k: 0.5,
            warmup_time_constant_s: 600.0,
        }
    }
}

impl Structure {
    /// Every structural error off: the strut end follows the motor exactly.
    pub fn rigid() -> Self {
        Self {
            compliance: Compliance {
                enabled: false,
                ..Compliance::default()
            },
            backlash: Backlash {
                enabled: false,
                ..Backlash::default()
            },
            pitch_error: PitchError {
                enabled: false,
                ..PitchError::default()
            },
            thermal: ThermalGrowth {
                enabled: false,
                ..ThermalGrowth::default()
            },
        }
    }

    /// Checks every parameter (also of the switched-off errors, so a config stays valid when
    /// one is switched on).
    pub fn validate(&self) -> Result<(), SimError> {
        pos(
            self.compliance.natural_freq_hz,
            "structure.compliance.natural_freq_hz",
        )?;
        nonneg(
            self.compliance.damping_ratio,
            "structure.compliance.damping_ratio",
        )?;
        nonneg(self.backlash.width_m, "structure.backlash.width_m")?;
        nonneg(
            self.pitch_error.amplitude_m,
            "structure.pitch_error.amplitude_m",
        )?;
        pos(self.pitch_error.period_m, "structure.pitch_error.period_m")?;
        fin(
            self.pitch_error.phase_rad,
            "structure.pitch_error.phase_rad",
        )?;
        pos(
            self.thermal.strut_length_m,
            "structure.thermal.strut_length_m",
        )?;
        fin(
            self.thermal.expansion_coeff_per_k,
            "structure.thermal.expansion_coeff_per_k",
        )?;
        Ok(())
    }
}

impl Environment {
    /// Checks the parameters.
    pub fn validate(&self) -> Result<(), SimError> {
        fin(self.start_temp_c, "environment.start_temp_c")?;
        if self.start_temp_c < -273.15 {
            return Err(SimError::InvalidParameter {
                what: "environment.start_temp_c",
                reason: "must be above absolute zero",
            });
        }
        fin(self.temp_rise_k, "environment.temp_rise_k")?;
        pos(
            self.warmup_time_constant_s,
            "environment.warmup_time_constant_s",
        )?;
        Ok(())
    }

    /// Temperature rise since t = 0 and its first two derivatives (K, K/s, K/s²).
    pub fn rise_k(&self, t_s: f64) -> (f64, f64, f64) {
        let tau = self.warmup_time_constant_s;
        let e = (-t_s.max(0.0) / tau).exp();
        let d = self.temp_rise_k;
        (d * (1.0 - e), d * e / tau, -d * e / (tau * tau))
    }

    /// Temperature at `t_s`, °C.
    pub fn temp_c(&self, t_s: f64) -> f64 {
        self.start_temp_c + self.rise_k(t_s).0
    }
}

pub(crate) fn fin(x: f64, what: &'static str) -> Result<f64, SimError> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(SimError::InvalidParameter {
            what,
            reason: "must be finite",
        })
    }
}

pub(crate) fn pos(x: f64, what: &'static str) -> Result<f64, SimError> {
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err(SimError::InvalidParameter {
            what,
            reason: "must be finite and > 0",
        })
    }
}

pub(crate) fn nonneg(x: f64, what: &'static str) -> Result<f64, SimError> {
    if x.is_finite() && x >= 0.0 {
        Ok(x)
    } else {
        Err(SimError::InvalidParameter {
            what,
            reason: "must be finite and >= 0",
        })
    }
}

/// Kinematic state of the strut end at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EndState {
    /// True strut extension from home (incl. thermal growth), m.
    pub position_m: f64,
    /// True strut-end velocity, m/s.
    pub velocity_mps: f64,
    /// True strut-end acceleration along the strut, m/s².
    pub accel_mps2: f64,
    /// Strut-end acceleration after the accelerometer's anti-alias filter, m/s² (equal to
    /// `accel_mps2` when the filter is off).
    pub filtered_accel_mps2: f64,
    /// Motor (commanded) position, m.
    pub motor_m: f64,
    /// Strut temperature, °C.
    pub temp_c: f64,
}

/// Screw (nut-side before backlash) position, velocity and acceleration for a motor state.
#[derive(Debug, Clone, Copy)]
struct Drive {
    s: f64,
    sd: f64,
    sdd: f64,
}

/// What drives the motor: a commanded motion evaluable at any time (a strut's [`Plan`], or a
/// hexapod leg's length from inverse kinematics, [`crate::hexapod`]).
pub trait MotorMotion {
    /// Commanded motor state (extension from home) at `t_s`.
    fn state_at(&self, t_s: f64) -> MotionState;
}

impl MotorMotion for Plan {
    fn state_at(&self, t_s: f64) -> MotionState {
        Plan::state_at(self, t_s)
    }
}

/// The time-stepped plant: structure ODE plus the accelerometer's analog anti-alias filter.
pub(crate) struct Plant<'a, M: MotorMotion + ?Sized = Plan> {
    plan: &'a M,
    st: Structure,
    env: Environment,
    /// ω of the 2nd-order Butterworth anti-alias filter, rad/s, if on.
    aa_omega: Option<f64>,
    h_max_s: f64,
    t_s: f64,
    /// Backlash nut state `u` at `t_s`.
    nut_m: f64,
    /// Strut-end position and velocity (compliance on).
    xe: f64,
    ve: f64,
    /// Anti-alias filter states: q = LPF(velocity), qd = LPF(acceleration).
    q: f64,
    qd: f64,
}

impl<'a, M: MotorMotion + ?Sized> Plant<'a, M> {
    pub(crate) fn new(
        plan: &'a M,
        st: Structure,
        env: Environment,
        aa_cutoff_hz: Option<f64>,
    ) -> Self {
        let mut f_max: f64 = 100.0;
        if st.compliance.enabled {
            f_max = f_max.max(st.compliance.natural_freq_hz);
        }
        if let Some(fc) = aa_cutoff_hz {
            f_max = f_max.max(fc);
        }
        let m0 = plan.state_at(0.0);
        let mut p = Self {
            plan,
            st,
            env,
            aa_omega: aa_cutoff_hz.map(|f| 2.0 * PI * f),
            h_max_s: 1.0 / (100.0 * f_max),
            t_s: 0.0,
            nut_m: 0.0,
            xe: 0.0,
            ve: 0.0,
            q: 0.0,
            qd: 0.0,
        };
        let d = p.drive(m0.position_m, m0.velocity_mps, m0.accel_mps2);
        p.nut_m = d.s;
        p.xe = d.s;
        p.ve = d.sd;
        p.q = d.sd;
        p
    }

    fn drive(&self, x: f64, v: f64, a: f64) -> Drive {
        let pe = &self.st.pitch_error;
        if pe.enabled && pe.amplitude_m > 0.0 {
            let k = 2.0 * PI / pe.period_m;
            let (sn, cs) = (k * x + pe.phase_rad).sin_cos();
            let e = pe.amplitude_m * (sn - pe.phase_rad.sin());
            let e1 = pe.amplitude_m * k * cs;
            let e2 = -pe.amplitude_m * k * k * sn;
            Drive {
                s: x + e,
                sd: v * (1.0 + e1),
                sdd: a * (1.0 + e1) + e2 * v * v,
            }
        } else {
            Drive {
                s: x,
                sd: v,
                sdd: a,
            }
        }
    }

    /// Nut position, velocity, acceleration at time t given the nut state at the step start.
    fn nut(&self, t: f64, nut_ref: f64) -> (f64, f64, f64) {
        let m = self.plan.state_at(t);
        let d = self.drive(m.position_m, m.velocity_mps, m.accel_mps2);
        if !self.st.backlash.enabled {
            return (d.s, d.sd, d.sdd);
        }
        let b = self.st.backlash.width_m;
        let (lo, hi) = (d.s, d.s + b);
        if nut_ref <= lo {
            // Pushed outward (or exactly engaged on the outward flank).
            if d.sd > 0.0 || nut_ref < lo {
                (lo, d.sd.max(0.0), if d.sd > 0.0 { d.sdd } else { 0.0 })
            } else {
                (lo, 0.0, 0.0)
            }
        } else if nut_ref >= hi {
            if d.sd < 0.0 || nut_ref > hi {
                (hi, d.sd.min(0.0), if d.sd < 0.0 { d.sdd } else { 0.0 })
            } else {
                (hi, 0.0, 0.0)
            }
        } else {
            (nut_ref, 0.0, 0.0)
        }
    }

    fn thermal(&self, t: f64) -> (f64, f64, f64) {
        let th = &self.st.thermal;
        if th.enabled {
            let k = th.expansion_coeff_per_k * th.strut_length_m;
            let (r, rd, rdd) = self.env.rise_k(t);
            (k * r, k * rd, k * rdd)
        } else {
            (0.0, 0.0, 0.0)
        }
    }

    /// End velocity and acceleration (without thermal) from state (xe, ve) at t.
    fn end_va(&self, t: f64, nut_ref: f64, xe: f64, ve: f64) -> (f64, f64, f64, f64) {
        let (u, ud, udd) = self.nut(t, nut_ref);
        if self.st.compliance.enabled {
            let w = 2.0 * PI * self.st.compliance.natural_freq_hz;
            let z = self.st.compliance.damping_ratio;
            (xe, ve, w * w * (u - xe) + 2.0 * z * w * (ud - ve), u)
        } else {
            (u, ud, udd, u)
        }
    }

    /// Derivative of the ODE state [xe, ve, q, qd].
    fn rhs(&self, t: f64, nut_ref: f64, y: [f64; 4]) -> [f64; 4] {
        let (_, ve, ae, _) = self.end_va(t, nut_ref, y[0], y[1]);
        let (_, thd, _) = self.thermal(t);
        let v_in = ve + thd;
        let (dq, dqd) = match self.aa_omega {
            Some(w) => (y[3], w * w * (v_in - y[2]) - SQRT_2 * w * y[3]),
            None => (0.0, 0.0),
        };
        [ve, ae, dq, dqd]
    }

    fn step(&mut self, h: f64) {
        let t = self.t_s;
        let u0 = self.nut_m;
        let y = [self.xe, self.ve, self.q, self.qd];
        let add = |a: [f64; 4], b: [f64; 4], s: f64| {
            [
                a[0] + s * b[0],
                a[1] + s * b[1],
                a[2] + s * b[2],
                a[3] + s * b[3],
            ]
        };
        let k1 = self.rhs(t, u0, y);
        let k2 = self.rhs(t + 0.5 * h, u0, add(y, k1, 0.5 * h));
        let k3 = self.rhs(t + 0.5 * h, u0, add(y, k2, 0.5 * h));
        let k4 = self.rhs(t + h, u0, add(y, k3, h));
        let mut yn = [0.0; 4];
        for i in 0..4 {
            yn[i] = y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        self.t_s = t + h;
        self.nut_m = self.nut(self.t_s, u0).0;
        if self.st.compliance.enabled {
            self.xe = yn[0];
            self.ve = yn[1];
        }
        if self.aa_omega.is_some() {
            self.q = yn[2];
            self.qd = yn[3];
        }
    }

    /// Advances the plant to `t_s` (no-op if `t_s` is not later than the current time) and
    /// returns the strut-end state there.
    pub(crate) fn advance_to(&mut self, t_s: f64) -> EndState {
        let needs_ode = self.st.compliance.enabled || self.aa_omega.is_some();
        if t_s > self.t_s {
            if needs_ode {
                while self.t_s < t_s {
                    let h = (t_s - self.t_s).min(self.h_max_s);
                    // Avoid a sliver step: land exactly on t_s.
                    let h = if t_s - self.t_s - h < 1e-3 * self.h_max_s {
                        t_s - self.t_s
                    } else {
                        h
                    };
                    self.step(h);
                }
            } else {
                // Rigid and unfiltered: only the backlash state needs stepping, at step ends.
                while self.t_s < t_s {
                    let h = (t_s - self.t_s).min(self.h_max_s);
                    self.t_s += h;
                    if t_s - self.t_s < 1e-3 * self.h_max_s {
                        self.t_s = t_s;
                    }
                    self.nut_m = self.nut(self.t_s, self.nut_m).0;
                }
            }
            self.t_s = t_s;
        }
        let t = self.t_s;
        let (xe, ve, ae, _) = self.end_va(t, self.nut_m, self.xe, self.ve);
        let (th, thd, thdd) = self.thermal(t);
        let accel = ae + thdd;
        EndState {
            position_m: xe + th,
            velocity_mps: ve + thd,
            accel_mps2: accel,
            filtered_accel_mps2: if self.aa_omega.is_some() {
                self.qd
            } else {
                accel
            },
            motor_m: self.plan.state_at(t).position_m,
            temp_c: self.env.temp_c(t),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::{Move, ProfileKind, Segment, Trajectory};

    fn plan(profile: ProfileKind, a: f64) -> Plan {
        Trajectory::new()
            .then(Segment::Dwell { duration_s: 0.1 })
            .then(Segment::Move(Move {
                length_m: 0.3,
                v_max_mps: 0.3,
                a_max_mps2: a,
                j_max_mps3: 50.0,
                profile,
            }))
            .then(Segment::Dwell { duration_s: 0.5 })
            .plan()
            .unwrap()
    }

    #[test]
    fn elastic_lag_is_a_over_omega_squared() {
        let p = plan(ProfileKind::Trapezoidal, 0.5);
        let mut st = Structure::rigid();
        st.compliance = Compliance {
            enabled: true,
            natural_freq_hz: 30.0,
            damping_ratio: 0.7,
        };
        let mut plant = Plant::new(&p, st, Environment::default(), None);
        // Accel phase is 0.6 s long, starting at 0.1 s; after 0.5 s the transient has decayed
        // (e^{-ζω t} = e^{-66}).
        let s = plant.advance_to(0.6);
        let w = 2.0 * PI * 30.0;
        let lag = s.motor_m - s.position_m;
        assert!((lag - 0.5 / (w * w)).abs() < 1e-3 * 0.5 / (w * w), "{lag}");
        assert!((s.accel_mps2 - 0.5).abs() < 1e-6);
        // At the end (rest), the end has settled on the motor.
        let s = plant.advance_to(p.duration_s());
        assert!((s.position_m - 0.3).abs() < 1e-9);
    }

    #[test]
    fn undamped_mode_rings_with_exact_amplitude() {
        // A step of acceleration a excites an undamped oscillation of amplitude a/ω² about the lag.
        let p = plan(ProfileKind::Trapezoidal, 0.5);
        let mut st = Structure::rigid();
        st.compliance = Compliance {
            enabled: true,
            natural_freq_hz: 20.0,
            damping_ratio: 0.0,
        };
        let mut plant = Plant::new(&p, st, Environment::default(), None);
        let w = 2.0 * PI * 20.0;
        let mut max_lag = 0.0_f64;
        let mut min_lag = f64::MAX;
        for i in 0..2000 {
            let t = 0.2 + f64::from(i) * 1e-4;
            let s = plant.advance_to(t);
            let lag = s.motor_m - s.position_m;
            max_lag = max_lag.max(lag);
            min_lag = min_lag.min(lag);
        }
        let static_lag = 0.5 / (w * w);
        assert!((max_lag - 2.0 * static_lag).abs() < 1e-3 * static_lag);
        assert!(min_lag.abs() < 1e-3 * static_lag);
    }

    #[test]
    fn butterworth_step_response_settles_with_known_overshoot() {
        // 2nd-order Butterworth: step overshoot exp(-π) = 4.32 %.
        let p = plan(ProfileKind::Trapezoidal, 1.0);
        let mut plant = Plant::new(&p, Structure::rigid(), Environment::default(), Some(50.0));
        let mut peak = 0.0_f64;
        for i in 1..=1000 {
            let s = plant.advance_to(0.1 + f64::from(i) * 1e-4);
            peak = peak.max(s.filtered_accel_mps2);
        }
        assert!((peak - (1.0 + (-PI).exp())).abs() < 1e-4, "{peak}");
    }
}
