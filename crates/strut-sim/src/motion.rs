//! Commanded motion of the strut: point-to-point moves (trapezoidal or jerk-limited S-curve),
//! dwells, sequences of them, and sine sweeps, with exact analytic position, velocity,
//! acceleration and jerk at any time.
//!
//! A [`Trajectory`] is a list of [`Segment`]s played one after the other from the strut's home
//! (extension 0 m) at t = 0 s. Every segment starts and ends at rest, so the sequence is
//! continuous in position and velocity. Internally each planned segment is a list of
//! constant-jerk pieces (a cubic in time), which makes position, velocity, acceleration and
//! jerk exact closed forms; a sine sweep is its own closed form.
//!
//! * **Trapezoidal** move: constant acceleration `±a_max` then cruise at `v_max` (triangular
//!   when the length is too short to reach `v_max`). The acceleration steps at the corners, so
//!   the jerk is a Dirac there; [`MotionState::jerk_mps3`] reports 0 inside every piece.
//! * **S-curve** (jerk-limited, 7 segments): jerk `±j_max` ramps the acceleration up to
//!   `a_max` (or to the largest value reachable when `v_max` or the length is small), cruise,
//!   and the mirror image. The peak velocity is the largest `≤ v_max` for which the
//!   profile's length equals the commanded length (closed form, no iteration).
//! * **Sine sweep**: `x(t) = A·(1 − cos φ(t))` with a linear chirp
//!   `φ(t) = 2π·(f₀·t + (f₁ − f₀)·t²/(2T))`. It starts at rest (x = v = 0, a = A·(2πf₀)²),
//!   stays within `[0, 2A]` of its start, and its duration `T` is lengthened to the next whole
//!   number of cycles (`T·(f₀ + f₁)/2 ∈ ℕ`) so that it also ends at rest at its start. Its
//!   acceleration steps by `A·(2πf₀)²` at the start and `A·(2πf₁)²` at the end, like the
//!   corners of a trapezoidal move.

use core::f64::consts::PI;

use crate::SimError;

/// Exact kinematic state of the commanded motion at one instant (SI units).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MotionState {
    /// Position (strut extension from home), m.
    pub position_m: f64,
    /// Velocity, m/s.
    pub velocity_mps: f64,
    /// Acceleration, m/s².
    pub accel_mps2: f64,
    /// Jerk, m/s³ (0 inside the pieces of a trapezoidal profile; its corner Diracs are not
    /// represented).
    pub jerk_mps3: f64,
}

/// Shape of a point-to-point move.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProfileKind {
    /// Constant-acceleration ramps (jerk unlimited).
    Trapezoidal,
    /// Jerk-limited 7-segment S-curve.
    SCurve,
}

/// A point-to-point move of signed length, starting and ending at rest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Move {
    /// Signed move length, m (positive extends the strut).
    pub length_m: f64,
    /// Velocity limit, m/s (> 0).
    pub v_max_mps: f64,
    /// Acceleration limit, m/s² (> 0).
    pub a_max_mps2: f64,
    /// Jerk limit, m/s³ (> 0; used by [`ProfileKind::SCurve`] only).
    pub j_max_mps3: f64,
    /// Profile shape.
    pub profile: ProfileKind,
}

/// A linear-chirp sine sweep about the position where it starts (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SineSweep {
    /// Amplitude `A`, m (≥ 0); the sweep spans `[0, 2A]` from its start.
    pub amplitude_m: f64,
    /// Start frequency `f₀`, Hz (> 0).
    pub f_start_hz: f64,
    /// End frequency `f₁`, Hz (> 0).
    pub f_end_hz: f64,
    /// Requested duration, s (> 0); lengthened to a whole number of cycles.
    pub duration_s: f64,
}

/// One element of a [`Trajectory`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Segment {
    /// Stand still for a time, s (≥ 0).
    Dwell {
        /// Dwell time, s.
        duration_s: f64,
    },
    /// A point-to-point move.
    Move(Move),
    /// A sine sweep.
    Sweep(SineSweep),
}

/// The commanded motion: segments played in order from home at t = 0.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trajectory {
    /// The segments, in order.
    pub segments: Vec<Segment>,
}

/// One constant-jerk piece: start time (relative to its segment), duration, start state, jerk.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Piece {
    t0_s: f64,
    dur_s: f64,
    p0: f64,
    v0: f64,
    a0: f64,
    j: f64,
}

impl Piece {
    fn eval(&self, tau: f64) -> MotionState {
        let t = tau.clamp(0.0, self.dur_s);
        MotionState {
            position_m: self.p0 + self.v0 * t + self.a0 * t * t / 2.0 + self.j * t * t * t / 6.0,
            velocity_mps: self.v0 + self.a0 * t + self.j * t * t / 2.0,
            accel_mps2: self.a0 + self.j * t,
            jerk_mps3: self.j,
        }
    }
}

/// A planned segment: absolute start time and position, duration and its closed form.
#[derive(Debug, Clone, PartialEq)]
enum PlannedKind {
    Rest,
    Pieces(Vec<Piece>),
    Sweep {
        amplitude_m: f64,
        f0_hz: f64,
        /// Chirp rate, Hz/s.
        k_hz_per_s: f64,
    },
}

#[derive(Debug, Clone, PartialEq)]
struct Planned {
    start_s: f64,
    start_m: f64,
    duration_s: f64,
    kind: PlannedKind,
}

/// A [`Trajectory`] planned into closed forms, evaluable at any time.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    planned: Vec<Planned>,
    duration_s: f64,
    final_m: f64,
    min_m: f64,
    max_m: f64,
}

fn positive(x: f64, what: &'static str) -> Result<f64, SimError> {
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err(SimError::InvalidParameter {
            what,
            reason: "must be finite and > 0",
        })
    }
}

fn non_negative(x: f64, what: &'static str) -> Result<f64, SimError> {
    if x.is_finite() && x >= 0.0 {
        Ok(x)
    } else {
        Err(SimError::InvalidParameter {
            what,
            reason: "must be finite and >= 0",
        })
    }
}

/// Builds the consecutive constant-jerk pieces from (duration, jerk, accel-jump) triples.
fn chain(spec: &[(f64, f64, Option<f64>)]) -> Vec<Piece> {
    let mut out = Vec::with_capacity(spec.len());
    let (mut t, mut p, mut v, mut a) = (0.0, 0.0, 0.0, 0.0);
    for &(dur, j, a_set) in spec {
        if let Some(a_new) = a_set {
            a = a_new;
        }
        let piece = Piece {
            t0_s: t,
            dur_s: dur,
            p0: p,
            v0: v,
            a0: a,
            j,
        };
        let end = piece.eval(dur);
        out.push(piece);
        t += dur;
        p = end.position_m;
        v = end.velocity_mps;
        a = end.accel_mps2;
    }
    out
}

impl Move {
    /// Checks the limits (finite, > 0) and the length (finite).
    pub fn validate(&self) -> Result<(), SimError> {
        if !self.length_m.is_finite() {
            return Err(SimError::InvalidParameter {
                what: "move.length_m",
                reason: "must be finite",
            });
        }
        positive(self.v_max_mps, "move.v_max_mps")?;
        positive(self.a_max_mps2, "move.a_max_mps2")?;
        if self.profile == ProfileKind::SCurve {
            positive(self.j_max_mps3, "move.j_max_mps3")?;
        }
        Ok(())
    }

    /// Plans the move into constant-jerk pieces for a positive length `d` (mirrored later).
    fn pieces(&self) -> Vec<Piece> {
        let d = self.length_m.abs();
        let (v, a) = (self.v_max_mps, self.a_max_mps2);
        if d == 0.0 {
            return Vec::new();
        }
        match self.profile {
            ProfileKind::Trapezoidal => {
                // Triangular when v_max is not reachable within d.
                let v_peak = if d >= v * v / a { v } else { (d * a).sqrt() };
                let ta = v_peak / a;
                let tv = (d - v_peak * ta) / v_peak;
                chain(&[
                    (ta, 0.0, Some(a)),
                    (tv.max(0.0), 0.0, Some(0.0)),
                    (ta, 0.0, Some(-a)),
                ])
            }
            ProfileKind::SCurve => {
                let j = self.j_max_mps3;
                // Accel phase time to reach velocity u from rest, and its (full-move) length u·Ta.
                let ta_of = |u: f64| {
                    if u * j >= a * a {
                        a / j + u / a
                    } else {
                        2.0 * (u / j).sqrt()
                    }
                };
                let v_peak = if d >= v * ta_of(v) {
                    v
                } else {
                    // a_max reached: u²/a + u·a/j − d = 0.
                    let u = 0.5 * a * (-(a / j) + ((a / j) * (a / j) + 4.0 * d / a).sqrt());
                    if u * j >= a * a {
                        u
                    } else {
                        // a_max not reached: d = 2·u^{3/2}/√j.
                        (d * j.sqrt() / 2.0).powf(2.0 / 3.0)
                    }
                };
                let (tj, tconst) = if v_peak * j >= a * a {
                    (a / j, v_peak / a - a / j)
                } else {
                    ((v_peak / j).sqrt(), 0.0)
                };
                let ta = 2.0 * tj + tconst;
                let tv = ((d - v_peak * ta) / v_peak).max(0.0);
                chain(&[
                    (tj, j, None),
                    (tconst, 0.0, None),
                    (tj, -j, None),
                    (tv, 0.0, Some(0.0)),
                    (tj, -j, None),
                    (tconst, 0.0, None),
                    (tj, j, None),
                ])
            }
        }
    }
}

impl SineSweep {
    /// Checks the parameters.
    pub fn validate(&self) -> Result<(), SimError> {
        non_negative(self.amplitude_m, "sweep.amplitude_m")?;
        positive(self.f_start_hz, "sweep.f_start_hz")?;
        positive(self.f_end_hz, "sweep.f_end_hz")?;
        positive(self.duration_s, "sweep.duration_s")?;
        Ok(())
    }

    /// Actual duration: the requested one lengthened to a whole number of cycles, s.
    pub fn actual_duration_s(&self) -> f64 {
        let mean_f = 0.5 * (self.f_start_hz + self.f_end_hz);
        let cycles = (self.duration_s * mean_f - 1e-9).ceil().max(1.0);
        cycles / mean_f
    }
}

fn eval_sweep(amplitude_m: f64, f0_hz: f64, k_hz_per_s: f64, t: f64) -> MotionState {
    let phi = 2.0 * PI * (f0_hz * t + 0.5 * k_hz_per_s * t * t);
    let w = 2.0 * PI * (f0_hz + k_hz_per_s * t); // φ'
    let wd = 2.0 * PI * k_hz_per_s; // φ''
    let (s, c) = phi.sin_cos();
    MotionState {
        position_m: amplitude_m * (1.0 - c),
        velocity_mps: amplitude_m * s * w,
        accel_mps2: amplitude_m * (c * w * w + s * wd),
        jerk_mps3: amplitude_m * (-s * w * w * w + 3.0 * c * w * wd),
    }
}

impl Trajectory {
    /// An empty trajectory (the strut stays at home).
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends a segment (builder style).
    #[must_use]
    pub fn then(mut self, segment: Segment) -> Self {
        self.segments.push(segment);
        self
    }

    /// `repeats` cycles of: `dwell_s`, move out by `mv.length_m`, `dwell_s`, move back — the
    /// back-and-forth sequence, ending with a final dwell.
    pub fn back_and_forth(mv: Move, dwell_s: f64, repeats: usize) -> Self {
        let mut t = Self::new();
        let back = Move {
            length_m: -mv.length_m,
            ..mv
        };
        for _ in 0..repeats {
            t.segments.push(Segment::Dwell {
                duration_s: dwell_s,
            });
            t.segments.push(Segment::Move(mv));
            t.segments.push(Segment::Dwell {
                duration_s: dwell_s,
            });
            t.segments.push(Segment::Move(back));
        }
        t.segments.push(Segment::Dwell {
            duration_s: dwell_s,
        });
        t
    }

    /// Validates every segment and plans the closed forms.
    pub fn plan(&self) -> Result<Plan, SimError> {
        let mut planned = Vec::with_capacity(self.segments.len());
        let (mut t, mut x) = (0.0_f64, 0.0_f64);
        let (mut lo, mut hi) = (0.0_f64, 0.0_f64);
        for seg in &self.segments {
            let (duration_s, kind, end_m, span) = match *seg {
                Segment::Dwell { duration_s } => {
                    non_negative(duration_s, "dwell.duration_s")?;
                    (duration_s, PlannedKind::Rest, x, (x, x))
                }
                Segment::Move(mv) => {
                    mv.validate()?;
                    let mut pieces = mv.pieces();
                    if mv.length_m < 0.0 {
                        for p in &mut pieces {
                            p.p0 = -p.p0;
                            p.v0 = -p.v0;
                            p.a0 = -p.a0;
                            p.j = -p.j;
                        }
                    }
                    let dur = pieces.last().map_or(0.0, |p| p.t0_s + p.dur_s);
                    let end = x + mv.length_m;
                    (
                        dur,
                        PlannedKind::Pieces(pieces),
                        end,
                        (x.min(end), x.max(end)),
                    )
                }
                Segment::Sweep(sw) => {
                    sw.validate()?;
                    let dur = sw.actual_duration_s();
                    let k = (sw.f_end_hz - sw.f_start_hz) / dur;
                    (
                        dur,
                        PlannedKind::Sweep {
                            amplitude_m: sw.amplitude_m,
                            f0_hz: sw.f_start_hz,
                            k_hz_per_s: k,
                        },
                        x,
                        (x, x + 2.0 * sw.amplitude_m),
                    )
                }
            };
            planned.push(Planned {
                start_s: t,
                start_m: x,
                duration_s,
                kind,
            });
            t += duration_s;
            x = end_m;
            lo = lo.min(span.0);
            hi = hi.max(span.1);
        }
        if !t.is_finite() {
            return Err(SimError::InvalidParameter {
                what: "trajectory",
                reason: "total duration is not finite",
            });
        }
        Ok(Plan {
            planned,
            duration_s: t,
            final_m: x,
            min_m: lo,
            max_m: hi,
        })
    }
}

impl Plan {
    /// Total duration of the trajectory, s.
    pub fn duration_s(&self) -> f64 {
        self.duration_s
    }

    /// Position at the end, m.
    pub fn final_position_m(&self) -> f64 {
        self.final_m
    }

    /// Smallest and largest commanded position over the trajectory, m.
    pub fn position_range_m(&self) -> (f64, f64) {
        (self.min_m, self.max_m)
    }

    /// Exact commanded state at time `t_s` (at rest at home before 0, at rest at the final
    /// position after the end).
    pub fn state_at(&self, t_s: f64) -> MotionState {
        // Binary search for the segment containing t.
        let idx = self
            .planned
            .partition_point(|p| p.start_s + p.duration_s <= t_s);
        let Some(seg) = self.planned.get(idx) else {
            return MotionState {
                position_m: self.final_m,
                ..MotionState::default()
            };
        };
        let tau = (t_s - seg.start_s).max(0.0);
        let mut s = match &seg.kind {
            PlannedKind::Rest => MotionState::default(),
            PlannedKind::Pieces(pieces) => {
                let i = pieces
                    .partition_point(|p| p.t0_s + p.dur_s <= tau)
                    .min(pieces.len().saturating_sub(1));
                pieces
                    .get(i)
                    .map_or_else(MotionState::default, |p| p.eval(tau - p.t0_s))
            }
            PlannedKind::Sweep {
                amplitude_m,
                f0_hz,
                k_hz_per_s,
            } => eval_sweep(*amplitude_m, *f0_hz, *k_hz_per_s, tau.min(seg.duration_s)),
        };
        s.position_m += seg.start_m;
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Relative tolerance on the limits and the length (closed forms: rounding only).
    const TOL_REL: f64 = 1e-9;

    fn mv(profile: ProfileKind, length_m: f64) -> Move {
        Move {
            length_m,
            v_max_mps: 0.15,
            a_max_mps2: 0.5,
            j_max_mps3: 5.0,
            profile,
        }
    }

    /// Samples a plan finely, returns the peak |v|, |a|, |j|.
    fn peaks(plan: &Plan, dt: f64) -> (f64, f64, f64) {
        let n = (plan.duration_s() / dt).ceil() as usize;
        let mut pk = (0.0_f64, 0.0_f64, 0.0_f64);
        for i in 0..=n {
            let s = plan.state_at(i as f64 * dt);
            pk.0 = pk.0.max(s.velocity_mps.abs());
            pk.1 = pk.1.max(s.accel_mps2.abs());
            pk.2 = pk.2.max(s.jerk_mps3.abs());
        }
        pk
    }

    #[test]
    fn profiles_hit_length_and_limits() {
        for profile in [ProfileKind::Trapezoidal, ProfileKind::SCurve] {
            // Long (cruise), short (v_max not reached), very short (a_max not reached for S).
            for length in [0.3, -0.3, 0.02, 0.001, -0.0005] {
                let m = mv(profile, length);
                let plan = Trajectory::new().then(Segment::Move(m)).plan().unwrap();
                let end = plan.state_at(plan.duration_s());
                assert!(
                    (end.position_m - length).abs() < TOL_REL * length.abs(),
                    "{profile:?} {length}: end {}",
                    end.position_m
                );
                assert!(end.velocity_mps.abs() < 1e-12 && end.accel_mps2.abs() < 1e-9);
                let (v, a, j) = peaks(&plan, plan.duration_s() / 20_000.0);
                assert!(v <= m.v_max_mps * (1.0 + TOL_REL), "v {v}");
                assert!(a <= m.a_max_mps2 * (1.0 + TOL_REL), "a {a}");
                if profile == ProfileKind::SCurve {
                    assert!(j <= m.j_max_mps3 * (1.0 + TOL_REL), "j {j}");
                }
                if length.abs() >= 0.3 {
                    // Long move: the limits are actually reached.
                    assert!((v - m.v_max_mps).abs() < 1e-9, "v {v}");
                    assert!((a - m.a_max_mps2).abs() < 1e-6, "a {a}");
                }
            }
        }
    }

    #[test]
    fn scurve_short_move_peak_is_largest_feasible() {
        // 20 mm: a_max reached, v_max not: peak velocity solves u²/a + u·a/j = d.
        let m = mv(ProfileKind::SCurve, 0.02);
        let plan = Trajectory::new().then(Segment::Move(m)).plan().unwrap();
        let (v, a, _) = peaks(&plan, plan.duration_s() / 50_000.0);
        let expect = 0.5 * 0.5 * (-0.1 + (0.01_f64 + 4.0 * 0.02 / 0.5).sqrt());
        assert!((v - expect).abs() < 1e-9, "{v} vs {expect}");
        assert!((a - 0.5).abs() < 1e-6);
    }

    /// Integrates the analytic acceleration (and jerk) of `plan` over `[0, t_end]` with the
    /// corrected trapezoid rule (Euler–Maclaurin, 4th order) and returns the worst position and
    /// velocity errors against the analytic state.
    fn integrate(plan: &Plan, t_end: f64, dt: f64) -> (f64, f64) {
        let n = (t_end / dt).floor() as usize;
        let (mut p, mut v) = (0.0, 0.0);
        let mut prev = plan.state_at(0.0);
        let (mut worst_p, mut worst_v) = (0.0_f64, 0.0_f64);
        for i in 1..=n {
            let s = plan.state_at(i as f64 * dt);
            let v_new = v
                + 0.5 * (prev.accel_mps2 + s.accel_mps2) * dt
                + dt * dt / 12.0 * (prev.jerk_mps3 - s.jerk_mps3);
            p += 0.5 * (v + v_new) * dt + dt * dt / 12.0 * (prev.accel_mps2 - s.accel_mps2);
            v = v_new;
            worst_p = worst_p.max((p - s.position_m).abs());
            worst_v = worst_v.max((v - s.velocity_mps).abs());
            prev = s;
        }
        (worst_p, worst_v)
    }

    #[test]
    fn integrated_acceleration_reproduces_position() {
        let dt = 1e-5;
        // S-curve back and forth (the jerk steps cost dt²/12·Δj each in velocity).
        let plan = Trajectory::back_and_forth(mv(ProfileKind::SCurve, 0.3), 0.2, 2)
            .plan()
            .unwrap();
        let (ep, ev) = integrate(&plan, plan.duration_s(), dt);
        assert!(ep < 1e-9 && ev < 1e-9, "s-curve: {ep} {ev}");
        assert!(plan.final_position_m().abs() < 1e-15);
        // Sweep: up to just before its end, where the acceleration steps back to 0.
        let sweep = Trajectory::new()
            .then(Segment::Sweep(SineSweep {
                amplitude_m: 0.001,
                f_start_hz: 0.5,
                f_end_hz: 8.0,
                duration_s: 2.0,
            }))
            .plan()
            .unwrap();
        let (ep, ev) = integrate(&sweep, sweep.duration_s() - 2.0 * dt, dt);
        assert!(ep < 1e-12 && ev < 1e-12, "sweep: {ep} {ev}");
    }

    #[test]
    fn trapezoid_integrates_too() {
        let plan = Trajectory::new()
            .then(Segment::Move(mv(ProfileKind::Trapezoidal, 0.3)))
            .plan()
            .unwrap();
        let dt = 1e-5;
        let n = (plan.duration_s() / dt).ceil() as usize;
        let (mut p, mut v) = (0.0, 0.0);
        for i in 0..n {
            // Midpoint of each step: exact for piecewise-constant acceleration away from corners.
            let a = plan.state_at((i as f64 + 0.5) * dt).accel_mps2;
            p += v * dt + 0.5 * a * dt * dt;
            v += a * dt;
        }
        let end = plan.state_at(n as f64 * dt);
        assert!((p - end.position_m).abs() < 1e-8, "{p}");
    }

    #[test]
    fn sweep_starts_and_ends_at_rest() {
        let sw = SineSweep {
            amplitude_m: 0.002,
            f_start_hz: 1.0,
            f_end_hz: 10.0,
            duration_s: 3.0,
        };
        let plan = Trajectory::new().then(Segment::Sweep(sw)).plan().unwrap();
        let t_end = plan.duration_s();
        assert!(t_end >= 3.0);
        let s0 = plan.state_at(0.0);
        let s1 = plan.state_at(t_end);
        assert!(s0.position_m.abs() < 1e-15 && s0.velocity_mps.abs() < 1e-15);
        assert!(s1.position_m.abs() < 1e-12 && s1.velocity_mps.abs() < 1e-9);
        assert_eq!(plan.position_range_m(), (0.0, 0.004));
    }

    #[test]
    fn bad_moves_are_rejected() {
        for bad in [
            Move {
                a_max_mps2: 0.0,
                ..mv(ProfileKind::Trapezoidal, 0.1)
            },
            Move {
                v_max_mps: -1.0,
                ..mv(ProfileKind::Trapezoidal, 0.1)
            },
            Move {
                j_max_mps3: f64::NAN,
                ..mv(ProfileKind::SCurve, 0.1)
            },
            Move {
                length_m: f64::INFINITY,
                ..mv(ProfileKind::SCurve, 0.1)
            },
        ] {
            assert!(Trajectory::new().then(Segment::Move(bad)).plan().is_err());
        }
    }
}
